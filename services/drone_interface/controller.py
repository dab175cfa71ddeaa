"""One vehicle as the drone interface drives it: state from its MAVLink stream, upload, arm, start, follow.

Phases (:data:`shared.messages.vehicle.FlightPhase`)::

    disconnected --heartbeat--> idle --upload--> uploading --verified--> ready --start--> flying
        flying --mission finished, landed, disarmed--> landed --upload--> uploading ...
        any --no heartbeat for link_timeout_s--> lost --heartbeat--> (the phase it had)

The controller never decides a mission's state on its own: it uploads and starts only when asked,
and it refuses to overwrite a mission the vehicle is flying unless the request says ``force``.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Callable
from typing import Any

from services.drone_interface.link import LinkError, VehicleLink
from services.drone_interface.px4 import MAV_RESULT, mode_name
from services.drone_interface.transfer import upload_verified
from shared.geodesy import wrap_deg_360
from shared.messages.base import MdsMessage
from shared.messages.mavlink import MavMission
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import CameraCapture, FlightPhase, VehicleAttitude, VehicleStatus

__all__ = ["Publish", "VehicleController"]

_log = logging.getLogger(__name__)

Publish = Callable[[str, MdsMessage], None]
"""``publish(kind, message)``: kind is ``status``, ``position``, ``attitude`` or ``camera``."""

_CMD_COMPONENT_ARM_DISARM = 400
_CMD_MISSION_START = 300
_CMD_DO_SET_MODE = 176
_CMD_NAV_RETURN_TO_LAUNCH = 20
_CMD_NAV_LAND = 21
_MAV_MODE_FLAG_SAFETY_ARMED = 128
_MAV_LANDED_STATE_ON_GROUND = 1


class VehicleController:
    """State and operations of one vehicle on one :class:`VehicleLink`. Thread-safe."""

    def __init__(
        self,
        vehicle_id: str,
        link: VehicleLink,
        publish: Publish,
        *,
        position_rate_hz: float = 10.0,
        link_timeout_s: float = 3.0,
    ) -> None:
        self.vehicle_id = vehicle_id
        self.link = link
        self._publish = publish
        self._position_period_s = 1.0 / position_rate_hz
        self._link_timeout_s = link_timeout_s
        self._lock = threading.RLock()
        self._op_lock = threading.Lock()  # one upload/start at a time
        self._status_lock = threading.Lock()  # status numbering and publishing, in order
        self._seq = {"status": 0, "position": 0, "attitude": 0}  # next number of each published stream
        self._last_sent = {"position": -1.0, "attitude": -1.0}
        self.phase: FlightPhase = "disconnected"
        self._phase_before_loss: FlightPhase = "idle"
        self.armed = False
        self.mode = "UNKNOWN"
        self.landed: bool | None = None
        self.mission_id: str | None = None
        self.mission_items = 0
        self.current_seq: int | None = None
        self.reached_seq: int | None = None
        self.mission_finished = False
        self.battery_remaining: float | None = None
        self.battery_voltage_v: float | None = None
        self.recording: str | None = None
        self.detail = ""
        self.home_altitude_amsl_m: float | None = None
        self._was_airborne = False
        self._last_text: tuple[float, str] | None = None
        self.on_flight_end: Callable[[VehicleController], None] | None = None
        self._stop = threading.Event()
        link.add_listener(self._on_message)
        self._monitor = threading.Thread(target=self._monitor_loop, name=f"vehicle-{vehicle_id}", daemon=True)
        self._monitor.start()

    # -- state ------------------------------------------------------------------------------------
    def status(self, *, advance: bool = False) -> VehicleStatus:
        """The current status; ``advance`` numbers it as the next one of the published stream."""
        with self._lock:
            if advance:
                self._seq["status"] += 1
            seq = max(0, self._seq["status"] - 1)
            return VehicleStatus(
                vehicle_id=self.vehicle_id, seq=seq, ground_unix_ns=time.time_ns(), phase=self.phase,
                connected=self.phase not in ("disconnected", "lost"),
                system_id=self.link.target_system or None, armed=self.armed, mode=self.mode,
                landed=self.landed, mission_id=self.mission_id, mission_items=self.mission_items,
                current_seq=self.current_seq, reached_seq=self.reached_seq,
                mission_finished=self.mission_finished, battery_remaining=self.battery_remaining,
                battery_voltage_v=self.battery_voltage_v, heartbeat_age_s=self.link.heartbeat_age_s(),
                recording=self.recording, detail=self.detail,
            )

    def _publish_status(self) -> None:
        """Number and publish the status under one lock, so the stream's sequence never goes backwards."""
        with self._status_lock:
            self._publish("status", self.status(advance=True))

    def _set_phase(self, phase: FlightPhase, detail: str = "") -> None:
        with self._lock:
            changed = phase != self.phase
            self.phase = phase
            if detail:
                self.detail = detail
        if changed:
            _log.info("vehicle phase", extra={"vehicle": self.vehicle_id, "phase": phase, "detail": detail})
            self._publish_status()

    def _on_message(self, msg: Any) -> None:  # on the link's reader thread
        kind = msg.get_type()
        if msg.get_srcSystem() != self.link.target_system:
            return
        changed = False
        with self._lock:
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                armed = bool(msg.base_mode & _MAV_MODE_FLAG_SAFETY_ARMED)
                mode = mode_name(msg.custom_mode)
                changed = (armed, mode) != (self.armed, self.mode)
                self.armed, self.mode = armed, mode
                if self.phase == "disconnected":
                    self.phase = "idle"
                    changed = True
                elif self.phase == "lost":
                    self.phase = self._phase_before_loss
                    self.detail = "link restored; monitoring resumed"
                    changed = True
            elif kind == "MISSION_CURRENT":
                changed = msg.seq != self.current_seq
                self.current_seq = msg.seq
            elif kind == "MISSION_ITEM_REACHED":
                changed = msg.seq != self.reached_seq
                self.reached_seq = msg.seq
                if self.mission_items and msg.seq >= self.mission_items - 1:
                    self.mission_finished = True
            elif kind == "EXTENDED_SYS_STATE":
                landed = msg.landed_state == _MAV_LANDED_STATE_ON_GROUND
                changed = landed != self.landed
                self.landed = landed
                if not landed:
                    self._was_airborne = True
            elif kind == "BATTERY_STATUS":
                self.battery_remaining = None if msg.battery_remaining < 0 else msg.battery_remaining / 100.0
                cells = [v for v in msg.voltages if v not in (0, 65535)]
                self.battery_voltage_v = sum(cells) / 1000.0 if cells else None
            elif kind == "HOME_POSITION":
                self.home_altitude_amsl_m = msg.altitude / 1000.0
        if kind == "GLOBAL_POSITION_INT":
            self._position(msg)
        elif kind == "ATTITUDE":
            self._attitude(msg)
        elif kind == "CAMERA_IMAGE_CAPTURED":
            self._camera(msg)
        elif kind == "STATUSTEXT":
            _log.info("vehicle says: %s", msg.text, extra={"vehicle": self.vehicle_id})
            self._last_text = (time.monotonic(), str(msg.text))
        if changed:
            self._check_flight_end()
            self._publish_status()

    def _due(self, kind: str, time_boot_ms: int) -> bool:
        """Throttle on the vehicle's clock (simulated time under a speed factor), not the wall clock."""
        now = time_boot_ms / 1000.0
        last = self._last_sent[kind]
        if last <= now < last + self._position_period_s:
            return False
        self._last_sent[kind] = now
        return True

    def _position(self, msg: Any) -> None:
        if not self._due("position", msg.time_boot_ms):
            return
        heading = None if msg.hdg == 65535 else float(wrap_deg_360(msg.hdg / 100.0))
        with self._lock:
            seq = self._seq["position"]
            self._seq["position"] += 1
        self._publish("position", VehiclePosition(
            vehicle_id=self.vehicle_id, seq=seq, time_s=msg.time_boot_ms / 1000.0,
            latitude_deg=msg.lat / 1e7, longitude_deg=msg.lon / 1e7, altitude_amsl_m=msg.alt / 1000.0,
            altitude_above_home_m=msg.relative_alt / 1000.0,
            velocity_ned_m_s=(msg.vx / 100.0, msg.vy / 100.0, msg.vz / 100.0), heading_deg=heading,
        ))

    def _attitude(self, msg: Any) -> None:
        if not self._due("attitude", msg.time_boot_ms):
            return
        with self._lock:
            seq = self._seq["attitude"]
            self._seq["attitude"] += 1
        self._publish("attitude", VehicleAttitude(
            vehicle_id=self.vehicle_id, seq=seq, time_s=msg.time_boot_ms / 1000.0,
            roll_deg=math.degrees(msg.roll), pitch_deg=math.degrees(msg.pitch),
            yaw_deg=float(wrap_deg_360(math.degrees(msg.yaw))),
        ))

    def _camera(self, msg: Any) -> None:
        self._publish("camera", CameraCapture(
            vehicle_id=self.vehicle_id, camera_component=msg.get_srcComponent(), image_index=msg.image_index,
            time_s=msg.time_boot_ms / 1000.0, latitude_deg=msg.lat / 1e7, longitude_deg=msg.lon / 1e7,
            altitude_amsl_m=msg.alt / 1000.0,
            altitude_above_home_m=msg.relative_alt / 1000.0,
            success=msg.capture_result == 1,
        ))

    def _check_flight_end(self) -> None:
        with self._lock:
            ended = (self.phase == "flying" and self.mission_finished and self.landed is True
                     and not self.armed and self._was_airborne)
        if ended:
            self._set_phase("landed", "mission finished and the vehicle landed and disarmed")
            callback = self.on_flight_end
            if callback is not None:
                threading.Thread(target=callback, args=(self,), name="flight-end", daemon=True).start()

    def _monitor_loop(self) -> None:
        while not self._stop.wait(1.0):
            age = self.link.heartbeat_age_s()
            if age is not None and age > self._link_timeout_s and self.phase not in ("lost", "disconnected"):
                with self._lock:
                    self._phase_before_loss = self.phase
                self._set_phase("lost", f"no heartbeat for {age:.1f} s; waiting for the link to come back")
            self._publish_status()

    # -- operations -------------------------------------------------------------------------------
    def upload(self, mission: MavMission, *, force: bool = False) -> float:
        """Upload mission, fence and rally, read each back and compare. Returns the seconds taken."""
        if not self._op_lock.acquire(timeout=1.0):
            raise LinkError(f"vehicle {self.vehicle_id}: another upload or start is in progress")
        try:
            with self._lock:
                if self.phase in ("disconnected", "lost"):
                    raise LinkError(f"vehicle {self.vehicle_id} is not connected ({self.phase})")
                if self.armed and not force:
                    raise LinkError(
                        f"vehicle {self.vehicle_id} is armed ({self.mode}, mission {self.mission_id or 'unknown'}):"
                        " refusing to overwrite an active mission (use force)"
                    )
                previous = self.phase
            self._set_phase("uploading", f"uploading {len(mission.items)} items of {mission.mission_id}")
            try:
                took = upload_verified(self.link, mission.items, 0)
                if mission.fence:
                    took += upload_verified(self.link, mission.fence, 1)
                if mission.rally:
                    took += upload_verified(self.link, mission.rally, 2)
            except LinkError as exc:
                with self._lock:
                    self.mission_id = None
                    self.mission_items = 0
                self._set_phase("idle" if previous != "lost" else "lost", f"upload failed: {exc}")
                raise
            with self._lock:
                self.mission_id = mission.mission_id
                self.mission_items = len(mission.items)
                self.mission_finished = False
                self.reached_seq = None
                self._was_airborne = False
            self._set_phase("ready", f"{len(mission.items)} items verified in {took:.2f} s")
            return took
        finally:
            self._op_lock.release()

    def start(self, mission_id: str) -> None:
        """Arm and start the uploaded mission ``mission_id``."""
        with self._op_lock:
            with self._lock:
                if self.phase != "ready" or self.mission_id != mission_id:
                    raise LinkError(f"vehicle {self.vehicle_id}: cannot start {mission_id}: phase {self.phase}, "
                                    f"mission aboard {self.mission_id or 'none'}")
            self.command_long(_CMD_COMPONENT_ARM_DISARM, [1.0])
            with self._lock:  # the ack says armed now; the next heartbeat may come a second later
                self.armed = True
            self._publish_status()
            self.command_long(_CMD_MISSION_START, [0.0, 0.0])
            self._set_phase("flying", f"mission {mission_id} started")

    def rtl(self) -> None:
        self.command_long(_CMD_NAV_RETURN_TO_LAUNCH, [])

    def land(self) -> None:
        self.command_long(_CMD_NAV_LAND, [0.0, 0.0, 0.0, float("nan"), float("nan"), float("nan"), float("nan")])

    def pause(self) -> None:
        self.command_long(_CMD_DO_SET_MODE, [1.0, 4.0, 3.0])  # custom mode: AUTO.LOITER (hold)

    def resume(self) -> None:
        self.command_long(_CMD_DO_SET_MODE, [1.0, 4.0, 4.0])  # custom mode: AUTO.MISSION

    def command_long(self, command: int, params: list[float], *, timeout_s: float = 1.0, retries: int = 3) -> None:
        """Send COMMAND_LONG until acknowledged; :class:`LinkError` naming the result otherwise."""
        values = (list(params) + [0.0] * 7)[:7]
        for attempt in range(retries + 1):
            waiter = self.link.expect({"COMMAND_ACK"}, lambda m: m.command == command)
            try:
                self.link.send(self.link.mav.command_long_encode(
                    self.link.target_system, self.link.target_component, command, attempt, *values))
                ack = self.link.wait(waiter, timeout_s)
            finally:
                self.link.release(waiter)
            if ack is None:
                continue
            if ack.result == 5:  # IN_PROGRESS: the final ack follows
                ack = self.link.wait_for({"COMMAND_ACK"}, 5.0, lambda m: m.command == command)
                if ack is None:
                    break
            if ack.result == 0:
                return
            said = self._last_text
            reason = f" ({said[1]})" if said is not None and time.monotonic() - said[0] < 3.0 else ""
            raise LinkError(f"vehicle {self.vehicle_id} refused command {command}: "
                            f"{MAV_RESULT.get(ack.result, ack.result)}{reason}")
        raise LinkError(f"vehicle {self.vehicle_id} did not acknowledge command {command} "
                        f"within {retries + 1} tries of {timeout_s:g} s")

    def close(self) -> None:
        self._stop.set()
        self._monitor.join(2)
