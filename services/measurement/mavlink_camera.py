"""The onboard computer as the vehicle's MAVLink cameras: camera components on a link to the autopilot.

A real PX4 takes no photo itself: its navigator sends each mission camera item to the camera component the
item names (``IMAGE_START_CAPTURE`` param 1; a single shot, count 1, arrives as ``DO_DIGICAM_CONTROL``
with param 5 = 1), over every MAVLink link, and retransmits it until that component acknowledges it
(``MavlinkCommandSender``: 0.5 s, 3 retries, ``confirmation`` counting them). PX4 SITL's payload link for
this is UDP 127.0.0.1:14030+N (PX4 sends from 14280+N). Measured on PX4 v1.16 SITL with default
parameters: a count-1 item came as ``DO_DIGICAM_CONTROL`` to component 100, a count-3 item as
``IMAGE_START_CAPTURE`` to the component in its param 1.

:class:`CameraComponents` is the protocol without a socket: decoded messages in, ``(component, message)``
out. Each component (100, 101, ...) is a :class:`shared.mavlink.camera.Camera` with its own image indices
and storage. Captures are taken on the vehicle's clock and pose: the ``time_boot_ms``, position and
attitude of the autopilot's latest ``GLOBAL_POSITION_INT`` / ``LOCAL_POSITION_NED`` /
``ATTITUDE_QUATERNION``, stepped on each position, so they are geotagged as the vehicle's own estimate
had it. :class:`MavlinkCamera` runs them on a pymavlink connection in a thread, with a heartbeat per
component each second.
"""

from __future__ import annotations

import logging
import math
import struct
import threading
import time
from collections.abc import Sequence
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from shared.mavlink import camera_messages
from shared.mavlink.camera import (
    CAMERA_COMPONENTS,
    DO_DIGICAM_CONTROL,
    IMAGE_START_CAPTURE,
    IMAGE_STOP_CAPTURE,
    VIDEO_COMMANDS,
    Camera,
    CameraPose,
    capture_command,
)
from shared.mavlink.commands import MavCmd

__all__ = ["CAMERA_COMMANDS", "CameraComponents", "MavlinkCamera"]

_log = logging.getLogger(__name__)

_AUTOPILOT_COMPONENT = 1
_MAV_TYPE_GCS, _MAV_TYPE_CAMERA = 6, 30
_INFO, _SETTINGS, _STORAGE, _STATUS, _CAPTURED = 259, 260, 261, 262, 263
_LEGACY_REQUESTS: dict[int, int] = {  # command number (as it comes off the wire) -> message id
    MavCmd.REQUEST_CAMERA_INFORMATION: _INFO, MavCmd.REQUEST_CAMERA_SETTINGS: _SETTINGS,
    MavCmd.REQUEST_STORAGE_INFORMATION: _STORAGE, MavCmd.REQUEST_CAMERA_CAPTURE_STATUS: _STATUS,
}
_ACCEPTED, _DENIED, _UNSUPPORTED = 0, 2, 3

RETRANSMIT_WINDOW_S = 3.0
"""How long after doing a command (vehicle clock) a copy of it with ``confirmation`` > 0 is taken for PX4's
retransmission of it: ``MavlinkCommandSender`` retries 3 times, 0.5 s apart per channel, its channels
catching up with each other (seen 1.0 s after the original). A repeat later than that, or with
``confirmation`` 0, is a new command: every waypoint's sequence start has the same parameters."""

CAMERA_COMMANDS = frozenset({IMAGE_START_CAPTURE, IMAGE_STOP_CAPTURE, DO_DIGICAM_CONTROL,
                             MavCmd.DO_TRIGGER_CONTROL, *VIDEO_COMMANDS, MavCmd.REQUEST_MESSAGE,
                             *_LEGACY_REQUESTS})
"""Commands a camera answers when they are broadcast (target component 0)."""


class CameraComponents:
    """Camera components of one vehicle: :meth:`handle` a message of the autopilot's link -> what to send."""

    def __init__(self, components: Sequence[int] = CAMERA_COMPONENTS[:2]) -> None:
        bad = [c for c in components if c not in CAMERA_COMPONENTS]
        if bad or not components:
            raise ValueError(f"camera components must be among {CAMERA_COMPONENTS[0]}-"
                             f"{CAMERA_COMPONENTS[-1]}, got {list(components)}")
        self.cameras = {c: Camera() for c in components}
        self.system_id: int | None = None
        """The vehicle's MAVLink system id, from its autopilot's heartbeat; nothing is answered before."""
        self.time_s: float | None = None
        """The vehicle's clock (s since its boot) at its latest position."""
        self._ne = (0.0, 0.0)
        self._q = (1.0, 0.0, 0.0, 0.0)
        # (sender, component, command) -> (the parameters' bytes, vehicle time) of the last one done
        self._executed: dict[tuple[int, int, int], tuple[bytes, float]] = {}
        self.commands = 0
        self.repeats = 0

    @property
    def _ms(self) -> int:
        return round((self.time_s or 0.0) * 1000) & 0xFFFFFFFF

    def handle(self, msg: Any) -> list[tuple[int, Any]]:
        kind = msg.get_type()
        if kind == "HEARTBEAT":
            autopilot = msg.get_srcComponent() == _AUTOPILOT_COMPONENT
            if autopilot and msg.type not in (_MAV_TYPE_GCS, _MAV_TYPE_CAMERA) and self.system_id is None:
                self.system_id = msg.get_srcSystem()
            return []
        if self.system_id is None:
            return []
        if kind == "COMMAND_LONG":  # from the autopilot, or a ground station's that the autopilot forwards
            return self._command(msg)
        if (msg.get_srcSystem(), msg.get_srcComponent()) != (self.system_id, _AUTOPILOT_COMPONENT):
            return []
        if kind == "GLOBAL_POSITION_INT":
            return self._step(msg)
        if kind == "LOCAL_POSITION_NED":
            self._ne = (float(msg.x), float(msg.y))
        elif kind == "ATTITUDE_QUATERNION":
            self._q = (float(msg.q1), float(msg.q2), float(msg.q3), float(msg.q4))
        return []

    def _step(self, msg: Any) -> list[tuple[int, Any]]:
        self.time_s = msg.time_boot_ms / 1000.0
        pose = CameraPose(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0, msg.relative_alt / 1000.0,
                          self._ne[0], self._ne[1], self._q)
        return [(component, camera_messages.image_captured(capture))
                for component, camera in self.cameras.items() for capture in camera.step(self.time_s, pose)]

    def _command(self, msg: Any) -> list[tuple[int, Any]]:
        if msg.target_system not in (0, self.system_id):
            return []
        target = msg.target_component
        if target in self.cameras:
            addressed = [target]
        elif target == 0 and msg.command in CAMERA_COMMANDS:
            addressed = list(self.cameras)
        else:
            return []
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        source = (msg.get_srcSystem(), msg.get_srcComponent())
        # NaN (an unset parameter) is never equal to itself: compare the parameters' bytes
        key = struct.pack("<7f", *params)
        now = self.time_s or 0.0
        out: list[tuple[int, Any]] = []
        for component in addressed:
            # a retransmission (confirmation > 0) of what was done: our ack was lost or late, do not do it
            # again; kept per command, since PX4 may resend a sequence's start after its stop has come
            done = (source[0] * 256 + source[1], component, msg.command)
            last = self._executed.get(done)
            repeat = (msg.confirmation > 0 and last is not None and last[0] == key
                      and 0.0 <= now - last[1] <= RETRANSMIT_WINDOW_S)
            if repeat:
                self.repeats += 1
                result, replies = _ACCEPTED, list[Any]()
            else:
                self.commands += 1
                result, replies = self._execute(self.cameras[component], msg.command, params)
                if result == _ACCEPTED:
                    self._executed[done] = (key, now)
            ack = _ack(msg.command, result, *source)
            out.append((component, ack))
            out.extend((component, r) for r in replies)
        return out

    def _execute(self, cam: Camera, command: int, p: tuple[float, ...]) -> tuple[int, list[Any]]:
        now = self.time_s or 0.0
        done = capture_command(cam, command, p, now)  # one component, one sequence: camera id 0
        if done is not None:
            status = [camera_messages.capture_status(cam, self._ms, now)] if command in VIDEO_COMMANDS else []
            return (_ACCEPTED if done else _DENIED), status
        if command == MavCmd.DO_TRIGGER_CONTROL:
            return _ACCEPTED, []
        if command in _LEGACY_REQUESTS:
            return self._message(cam, _LEGACY_REQUESTS[command], p)
        if command == MavCmd.REQUEST_MESSAGE and math.isfinite(p[0]):
            return self._message(cam, int(p[0]), p)
        return _UNSUPPORTED, []

    def _message(self, cam: Camera, message_id: int, p: tuple[float, ...]) -> tuple[int, list[Any]]:
        now = self.time_s or 0.0
        if message_id == _CAPTURED:  # a re-request of captures the ground station missed
            captures = cam.recall(p[1], p[2])
            if captures is None:
                return _DENIED, []
            return _ACCEPTED, [camera_messages.image_captured(c) for c in captures]
        build = {_INFO: lambda: camera_messages.information(self._ms),
                 _SETTINGS: lambda: camera_messages.settings(self._ms),
                 _STORAGE: lambda: camera_messages.storage(self._ms),
                 _STATUS: lambda: camera_messages.capture_status(cam, self._ms, now)}.get(message_id)
        if build is None:
            return _UNSUPPORTED, []
        return _ACCEPTED, [build()]


def _ack(command: int, result: int, system: int, component: int) -> Any:
    return mavlink.MAVLink_command_ack_message(command, result, 0, 0, system, component)


class MavlinkCamera:
    """:class:`CameraComponents` on a pymavlink connection (``udpin:127.0.0.1:14036`` for PX4 SITL instance
    6), in a daemon thread; :meth:`close` stops it."""

    def __init__(self, url: str, components: Sequence[int] = CAMERA_COMPONENTS[:2], *,
                 heartbeat_s: float = 1.0) -> None:
        from pymavlink import mavutil

        self.url = url
        self.core = CameraComponents(components)
        self._conn = mavutil.mavlink_connection(url, source_system=1, source_component=components[0],
                                                dialect="common", autoreconnect=True)
        self._heartbeat_s = heartbeat_s
        self._stop = threading.Event()
        self.sent = 0
        self._thread = threading.Thread(target=self._run, name=f"mavlink-camera {url}", daemon=True)
        self._thread.start()

    def _send(self, component: int, message: Any) -> None:
        mav = self._conn.mav
        mav.srcSystem = self.core.system_id or 1
        mav.srcComponent = component
        try:
            mav.send(message)
            self.sent += 1
        except OSError as exc:  # no peer yet, or the autopilot went away: a camera keeps listening
            _log.debug("camera send failed: %s", exc)

    def _run(self) -> None:
        next_heartbeat = 0.0
        while not self._stop.is_set():
            now = time.monotonic()
            if self.core.system_id is not None and now >= next_heartbeat:
                for component in self.core.cameras:
                    self._send(component, camera_messages.heartbeat())
                next_heartbeat = now + self._heartbeat_s
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.1)
            except OSError as exc:
                _log.debug("camera receive failed: %s", exc)
                continue
            if msg is None or msg.get_type() == "BAD_DATA":
                continue
            for component, reply in self.core.handle(msg):
                self._send(component, reply)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(5.0)
        self._conn.close()
