"""One vehicle as the drone interface drives it: state from its MAVLink stream, upload, arm, start, follow.

Phases (:data:`shared.messages.vehicle.FlightPhase`)::

    disconnected --heartbeat--> idle --upload--> uploading --verified--> ready --start--> flying
        uploading --failed--> idle (the mission aboard is unknown: nothing can be started)
        flying --mission finished, landed, disarmed--> landed --upload--> uploading ...
        any --no heartbeat for link_timeout_s--> lost --heartbeat--> (the phase it had)

The controller never decides a mission's state on its own: it uploads and starts only when asked,
and it refuses to overwrite a mission the vehicle is flying unless the request says ``force``. A link
that comes back is only listened to again: the flight goes on, nothing is uploaded; the controller
checks at once that the vehicle still holds as many items as it uploaded, then reads the mission back
and compares it item by item with the upload. A mission changed while the link was lost (another ground
station, a failsafe) is said, and it no longer counts as verified: it cannot be started until uploaded.

A controller given a :class:`~services.drone_interface.journal.JournalStore` keeps the flight it is on
there (the mission verified aboard, ready or flying) and, created again after a crash, takes that flight
back: the vehicle's first heartbeat is handled as a link coming back (:meth:`resume`), the mission is
read back and compared with the kept one, the capture ledger restarts at the kept image counts (so the
images taken meanwhile are asked for again), and a flight that ended meanwhile (the vehicle landed and
disarmed) ends as it would have.

Start waits, bounded, for what a ground station waits for before arming
(:mod:`services.drone_interface.readiness`). Camera captures whose CAMERA_IMAGE_CAPTURED was lost are
asked for again (:mod:`services.drone_interface.captures`): at a gap in the image indices, after a
link loss, and against the camera's image count when the flight ends.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from services.drone_interface.captures import CaptureLedger
from services.drone_interface.journal import FlightJournal, JournalStore
from services.drone_interface.link import LinkError, VehicleLink
from services.drone_interface.parameters import ParameterTable, read_parameters
from services.drone_interface.px4 import MAV_RESULT, mode_name
from services.drone_interface.readiness import MAV_SYS_STATUS_PREARM_CHECK, VehicleReadiness, not_ready
from services.drone_interface.transfer import TransferError, clear, download, items_differ, upload_verified
from shared.geodesy import wrap_deg_360
from shared.mavlink.commands import MavCmd
from shared.messages.base import MdsMessage
from shared.messages.mavlink import MavItem, MavMission
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import (
    CameraCapture,
    FlightCaptures,
    FlightPhase,
    VehicleAttitude,
    VehicleParameters,
    VehicleStatus,
)

__all__ = ["CommandRefused", "Publish", "VehicleController"]

_log = logging.getLogger(__name__)

Publish = Callable[[str, MdsMessage], None]
"""``publish(kind, message)``: kind is ``status``, ``position``, ``attitude`` or ``camera``."""

_MSG_HOME_POSITION = 242
_MSG_MISSION_CURRENT = 42
_MAV_SEVERITY_WARNING = 4
_MAV_RESULT_TEMPORARILY_REJECTED = 1
_MSG_CAMERA_CAPTURE_STATUS = 262
_MSG_CAMERA_IMAGE_CAPTURED = 263
_MAV_MODE_FLAG_SAFETY_ARMED = 128
_MAV_LANDED_STATE_ON_GROUND = 1
_MAV_TYPE_CAMERA = 30
_AUTOPILOT = 1


class CommandRefused(LinkError):
    """The vehicle acknowledged a command with a result other than ACCEPTED (``result``: MAV_RESULT)."""

    def __init__(self, message: str, result: int) -> None:
        self.result = result
        super().__init__(message)


class VehicleController:
    """State and operations of one vehicle on one :class:`VehicleLink`. Thread-safe.

    Parameters
    ----------
    vehicle_id
        The MDS vehicle id (bus keys, messages).
    link
        The open MAVLink link to it.
    publish
        Where status, telemetry and camera events go.
    position_rate_hz
        Position and attitude samples published per second of vehicle time.
    link_timeout_s
        Wall seconds without autopilot heartbeat after which the link counts as lost.
    ready_timeout_s
        Wall seconds :meth:`start` waits for the vehicle to be ready to arm.
    parameters_timeout_s
        Wall seconds one read of the autopilot's parameter list may take (it is tried again, every
        ten seconds, until it succeeds).
    journal
        Where the flight under way is kept, to be taken back by a controller created after a crash
        (None: nothing kept).
    take_back
        The kept flight to take back (default: the one ``journal`` holds), and ``recorded_captures``
        the camera captures its recording holds already: only the others are asked for again. Both are
        in place before the first message from the vehicle is handled.
    """

    def __init__(
        self,
        vehicle_id: str,
        link: VehicleLink,
        publish: Publish,
        *,
        position_rate_hz: float = 10.0,
        link_timeout_s: float = 3.0,
        ready_timeout_s: float = 10.0,
        parameters_timeout_s: float = 60.0,
        journal: JournalStore | None = None,
        take_back: FlightJournal | None = None,
        recorded_captures: Sequence[CameraCapture] = (),
    ) -> None:
        self.vehicle_id = vehicle_id
        self.link = link
        self._publish = publish
        self._position_period_s = 1.0 / position_rate_hz
        self._link_timeout_s = link_timeout_s
        self._ready_timeout_s = ready_timeout_s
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
        self.gps_fix_type: int | None = None
        self.satellites: int | None = None
        self.prearm_ok: bool | None = None
        self.link_losses = 0
        self.last_outage_s: float | None = None
        self._lost_since: float | None = None
        self._check_mission_total = False
        self._uploaded: tuple[MavItem, ...] = ()  # the mission items last verified aboard
        self._aboard: MavMission | None = None  # the whole mission (items, fence, rally) they came with
        self._verify_aboard = 0  # read-backs still to try after a link loss
        self.cameras: set[int] = set()
        self.captures = CaptureLedger()
        self.flight_captures: list[CameraCapture] = []  # this flight's, as published (for the asking)
        self._want_capture_status = False
        self._was_airborne = False
        self._last_text: tuple[float, str] | None = None
        self._texts: deque[tuple[float, int, str]] = deque(maxlen=32)  # (monotonic, severity, text)
        self.mission_total: int | None = None  # MISSION_CURRENT.total
        self.parameters = ParameterTable()  # the autopilot's, read once the link is up
        self._parameters_timeout_s = parameters_timeout_s
        self.on_flight_end: Callable[[VehicleController], None] | None = None
        self.on_resumed: Callable[[VehicleController, bool], None] | None = None
        """Called once a flight taken back after a restart is verified aboard (True) or not (False)."""
        self._journal_store = journal
        self.journal: FlightJournal | None = None  # the flight being kept, as last written
        self._journal_extras: dict[str, Any] = {}  # assignment and recording, for the next write
        self._resuming = False  # taken back from the journal, mission not yet read back
        self._resumed = False  # this flight was taken back (its last item may have been reached unseen)
        if take_back is None and journal is not None:
            take_back = journal.load(vehicle_id)
        self._take_back(take_back)
        if take_back is not None:
            for capture in recorded_captures:
                if self.captures.add(capture.camera_component, capture.image_index):
                    self.flight_captures.append(capture)
        self._stop = threading.Event()
        self._recover = threading.Event()
        link.add_listener(self._on_message)
        self._monitor = threading.Thread(target=self._monitor_loop, name=f"vehicle-{vehicle_id}", daemon=True)
        self._recovery = threading.Thread(target=self._recovery_loop, name=f"camera-{vehicle_id}",
                                          daemon=True)
        self._params_reader = threading.Thread(target=self._parameters_loop, name=f"params-{vehicle_id}",
                                               daemon=True)
        self._monitor.start()
        self._recovery.start()
        self._params_reader.start()

    # -- state ------------------------------------------------------------------------------------
    def readiness(self) -> VehicleReadiness:
        with self._lock:
            return VehicleReadiness(home_position=self.home_altitude_amsl_m is not None,
                                    gps_fix_type=self.gps_fix_type, satellites=self.satellites,
                                    prearm_ok=self.prearm_ok)

    def status(self, *, advance: bool = False) -> VehicleStatus:
        """The current status; ``advance`` numbers it as the next one of the published stream."""
        problems = not_ready(self.readiness())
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
                recording=self.recording, ready_to_arm=not problems,
                not_ready="; ".join(p.text for p in problems) or None, link_losses=self.link_losses,
                last_outage_s=self.last_outage_s, camera_images=self.captures.seen(),
                camera_images_missing=self.captures.missing_count(), detail=self.detail,
            )

    def parameter_snapshot(self, names: tuple[str, ...] = (), *, wait_s: float = 0.0) -> VehicleParameters:
        """The autopilot's parameters as known now (``names``: only those), after waiting up to
        ``wait_s`` for a read of the list still under way to finish."""
        deadline = time.monotonic() + wait_s
        while not self.parameters.complete and time.monotonic() < deadline and self.phase not in (
                "disconnected", "lost"):
            time.sleep(0.05)
        values, types = self.parameters.values(), self.parameters.types()
        if names:
            values = {n: values[n] for n in names if n in values}
            types = {n: types[n] for n in values}
        return VehicleParameters(vehicle_id=self.vehicle_id, system_id=self.link.target_system or None,
                                 values=values, types=types, count=self.parameters.count,
                                 complete=self.parameters.complete, read_unix_ns=self.parameters.read_unix_ns)

    def _parameters_loop(self) -> None:
        """Read the parameter list once the autopilot is heard; again every 10 s until it is whole."""
        while not self._stop.is_set():
            # begun while nothing else is under way (an upload and the list are both bursts on the one
            # link), but never holding the operation lock: an upload may come at any time
            if self.phase in ("disconnected", "lost") or self._op_lock.locked():
                self._stop.wait(0.2)
                continue
            started = time.monotonic()
            try:
                read_parameters(self.link, self.parameters, timeout_s=self._parameters_timeout_s)
            except LinkError as exc:
                _log.warning("parameters not read", extra={"vehicle": self.vehicle_id, "error": str(exc)})
                self._stop.wait(10.0)
                continue
            _log.info("parameters read", extra={"vehicle": self.vehicle_id, "count": self.parameters.count,
                                                "took_s": round(time.monotonic() - started, 2)})
            return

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
        if changed or detail:
            _log.info("vehicle phase", extra={"vehicle": self.vehicle_id, "phase": phase, "detail": detail})
            self._publish_status()

    def _on_message(self, msg: Any) -> None:  # on the link's reader thread
        kind = msg.get_type()
        if msg.get_srcSystem() != self.link.target_system:
            return
        changed = False
        component = msg.get_srcComponent()
        with self._lock:
            if kind == "HEARTBEAT" and component == _AUTOPILOT:
                armed = bool(msg.base_mode & _MAV_MODE_FLAG_SAFETY_ARMED)
                mode = mode_name(msg.custom_mode)
                changed = (armed, mode) != (self.armed, self.mode)
                self.armed, self.mode = armed, mode
                if self.phase == "disconnected" and self._resuming:
                    self._resume_on_heartbeat()
                    changed = True
                elif self.phase == "disconnected":
                    self.phase = "idle"
                    changed = True
                elif self.phase == "lost":
                    self._link_restored()
                    changed = True
            elif kind == "HEARTBEAT" and msg.type == _MAV_TYPE_CAMERA:
                self.cameras.add(component)
            elif kind == "MISSION_CURRENT":
                changed = msg.seq != self.current_seq
                self.current_seq = msg.seq
                self.mission_total = int(getattr(msg, "total", 0))
                if self._check_mission_total:
                    self._check_mission_total = False
                    self._compare_mission_total(int(getattr(msg, "total", 0)))
                    changed = True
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
                changed = self.home_altitude_amsl_m is None
                self.home_altitude_amsl_m = msg.altitude / 1000.0
            elif kind == "GPS_RAW_INT":
                changed = (msg.fix_type >= 3) != ((self.gps_fix_type or 0) >= 3)
                self.gps_fix_type, self.satellites = int(msg.fix_type), int(msg.satellites_visible)
            elif kind == "SYS_STATUS" and component == _AUTOPILOT:
                prearm = None
                if msg.onboard_control_sensors_present & MAV_SYS_STATUS_PREARM_CHECK:
                    prearm = bool(msg.onboard_control_sensors_health & MAV_SYS_STATUS_PREARM_CHECK)
                changed = prearm != self.prearm_ok
                self.prearm_ok = prearm
            elif kind == "CAMERA_CAPTURE_STATUS":
                self.cameras.add(component)
                self.captures.note_count(component, int(msg.image_count))
                if self.captures.missing_count():
                    self._recover.set()
        if kind == "PARAM_VALUE" and component == self.link.target_component:
            self.parameters.note(msg)
        elif kind == "GLOBAL_POSITION_INT":
            self._position(msg)
        elif kind == "ATTITUDE":
            self._attitude(msg)
        elif kind == "CAMERA_IMAGE_CAPTURED":
            self._camera(msg)
        elif kind == "STATUSTEXT":
            _log.info("vehicle says: %s", msg.text, extra={"vehicle": self.vehicle_id})
            self._last_text = (time.monotonic(), str(msg.text))
            self._texts.append((self._last_text[0], int(msg.severity), str(msg.text)))
        if changed:
            self._check_flight_end()
            self._publish_status()

    def _link_restored(self) -> None:
        """The heartbeat is back (under ``_lock``): listen again, change nothing aboard."""
        outage = None if self._lost_since is None else time.monotonic() - self._lost_since
        self.last_outage_s = outage
        self._lost_since = None
        self.phase = self._phase_before_loss
        silent = "" if outage is None else f" after {outage:.1f} s without heartbeat"
        where = (f"; mission {self.mission_id} at item {self.current_seq}" if self.mission_id
                 else "; no verified mission aboard")
        self.detail = f"link restored{silent}; monitoring resumed{where}"
        self._check_mission_total = self.mission_items > 0
        self._verify_aboard = 3 if self.mission_id and self._uploaded else 0
        self._want_capture_status = True  # captures taken while the link was silent
        self._recover.set()
        _log.warning("link restored",
                     extra={"vehicle": self.vehicle_id, "outage_s": outage, "phase": self.phase})

    def _compare_mission_total(self, total: int) -> None:
        """After a link loss: does the vehicle still hold the mission uploaded (MISSION_CURRENT.total)?"""
        if total and total != self.mission_items:
            self.detail = (f"the vehicle now holds {total} mission items, not the {self.mission_items} of "
                           f"{self.mission_id}: its mission was changed while the link was lost")
            _log.warning("mission aboard changed", extra={"vehicle": self.vehicle_id, "total": total,
                                                          "uploaded": self.mission_items})

    def _verify_mission_aboard(self) -> None:
        """After a link loss: read the mission back and compare it with the upload (a failed read is
        tried again, up to three times in all; an upload in progress verifies itself)."""
        if not self._op_lock.acquire(blocking=False):
            return
        try:
            with self._lock:
                mission_id, uploaded = self.mission_id, self._uploaded
            if not mission_id or not uploaded:
                self._verify_aboard = 0
                return
            try:
                aboard = download(self.link, 0)
            except LinkError as exc:
                self._verify_aboard -= 1
                _log.warning("mission read-back after the outage failed",
                             extra={"vehicle": self.vehicle_id, "error": str(exc),
                                    "tries_left": self._verify_aboard})
                if not self._verify_aboard:
                    with self._lock:
                        resumed, self._resuming = self._resuming, False
                        after = "a restart" if resumed else "the link loss"
                        self.detail = (f"could not read the mission back after {after} ({exc}); "
                                       f"{mission_id} is still taken to be aboard")
                    self._publish_status()
                    if resumed and self.on_resumed is not None:
                        self.on_resumed(self, True)
                    if resumed:
                        self._check_flight_end()
                return
            self._verify_aboard = 0
            problems = items_differ(uploaded, aboard)
            with self._lock:
                if self.mission_id != mission_id:
                    return  # uploaded anew meanwhile
                resumed, self._resuming = self._resuming, False
                if problems:
                    self.mission_id = None
                    self.mission_items = len(aboard)
                    self._uploaded = ()
                    self._aboard = None
                    more = f" (+{len(problems) - 1} more)" if len(problems) > 1 else ""
                    while_ = "the drone interface was down" if resumed else "the link was lost"
                    self.detail = (f"the mission aboard is not {mission_id} any more (changed while "
                                   f"{while_}): {problems[0]}{more}; upload it again before starting")
                elif resumed:
                    self.detail = (f"flight of {mission_id} taken back after a restart: read back unchanged "
                                   f"({len(aboard)} items), {self.phase}, at item {self.current_seq}")
                else:
                    self.detail = f"link restored; {mission_id} read back unchanged ({len(aboard)} items)"
            if problems:
                self._forget_journal()
                _log.warning("mission aboard changed",
                             extra={"vehicle": self.vehicle_id, "mission_id": mission_id,
                                    "differences": len(problems), "first": problems[0]})
            elif resumed:
                _log.warning("flight taken back", extra={"vehicle": self.vehicle_id, "mission_id": mission_id,
                                                         "phase": self.phase, "item": self.current_seq})
            self._publish_status()
            if resumed:
                callback = self.on_resumed
                if callback is not None:
                    callback(self, not problems)
                self._check_flight_end()
        finally:
            self._op_lock.release()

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
        component = msg.get_srcComponent()
        with self._lock:
            self.cameras.add(component)
            new = self.captures.add(component, int(msg.image_index))
            gap = new and self.captures.missing_count() > 0
        if not new:
            return  # a repeat (answer to a request that crossed the original) or an earlier flight's image
        if gap:
            self._recover.set()
        capture = CameraCapture(
            vehicle_id=self.vehicle_id, camera_component=component, image_index=msg.image_index,
            time_s=msg.time_boot_ms / 1000.0, latitude_deg=msg.lat / 1e7, longitude_deg=msg.lon / 1e7,
            altitude_amsl_m=msg.alt / 1000.0,
            altitude_above_home_m=msg.relative_alt / 1000.0,
            success=msg.capture_result == 1,
        )
        with self._lock:
            self.flight_captures.append(capture)
        self._publish("camera", capture)

    def captures_after(self, after_index: dict[int, int]) -> FlightCaptures:
        """This flight's captures past ``after_index`` (per camera component; a camera not named: all)."""
        with self._lock:
            captures = tuple(c for c in self.flight_captures
                             if c.image_index > after_index.get(c.camera_component, -1))
            return FlightCaptures(vehicle_id=self.vehicle_id, mission_id=self.mission_id, captures=captures)

    def _check_flight_end(self) -> None:
        with self._lock:
            # a flight taken back may have reached its last item unseen: landed and disarmed ends it
            ended = (self.phase == "flying" and (self.mission_finished or self._resumed)
                     and self.landed is True and not self.armed and self._was_airborne
                     and not self._resuming)
            how = ("mission finished and the vehicle landed and disarmed" if self.mission_finished else
                   f"the vehicle landed and disarmed at item {self.current_seq} (the end of the mission was "
                   "not seen: it came while the drone interface was down)")
        if ended:
            self._set_phase("landed", how)
            threading.Thread(target=self._flight_ended, name="flight-end", daemon=True).start()

    def _flight_ended(self) -> None:
        try:
            missing = self.reconcile_captures()
        except LinkError as exc:  # closed under it (the controller is being shut down): nothing to ask
            _log.info("captures not reconciled", extra={"vehicle": self.vehicle_id, "error": str(exc)})
            missing = {}
        if missing:
            _log.warning("captures never reported", extra={"vehicle": self.vehicle_id, "missing": missing})
        callback = self.on_flight_end
        try:
            if callback is not None:
                callback(self)  # the recording closes: a restart before this takes the flight back again
        finally:
            with self._lock:
                if self.phase == "landed":  # not uploaded anew meanwhile
                    self._forget_journal()

    def _monitor_loop(self) -> None:
        last_published = 0.0
        while not self._stop.wait(0.25):
            age = self.link.heartbeat_age_s()
            lost = False
            with self._lock:
                silent = age is not None and age > self._link_timeout_s
                if silent and age is not None and self.phase not in ("lost", "disconnected"):
                    self._phase_before_loss = self.phase
                    self._lost_since = time.monotonic() - age
                    self.link_losses += 1
                    self.phase = "lost"
                    self.detail = f"no heartbeat for {age:.1f} s; waiting for the link to come back"
                    lost = True
            if lost:
                _log.warning("link lost", extra={"vehicle": self.vehicle_id, "heartbeat_age_s": age,
                                                 "phase_before": self._phase_before_loss})
            now = time.monotonic()
            if lost or now - last_published >= 1.0:
                last_published = now
                self._publish_status()

    # -- camera captures --------------------------------------------------------------------------
    def _capture_status(self, component: int, timeout_s: float = 0.5) -> int | None:
        """The image count of camera ``component`` (CAMERA_CAPTURE_STATUS on request), or None."""
        waiter = self.link.expect({"CAMERA_CAPTURE_STATUS"}, lambda m: m.get_srcComponent() == component)
        try:
            for _ in range(3):
                self._send_command(MavCmd.REQUEST_MESSAGE, [float(_MSG_CAMERA_CAPTURE_STATUS)], component)
                status = self.link.wait(waiter, timeout_s)
                if status is not None:
                    return int(status.image_count)
            return None
        finally:
            self.link.release(waiter)

    def _recovery_loop(self) -> None:
        """Ask the cameras again for the captures whose CAMERA_IMAGE_CAPTURED did not arrive."""
        while not self._stop.is_set():
            self._recover.wait(0.5)
            self._recover.clear()
            if self._stop.is_set() or self.phase in ("lost", "disconnected"):
                continue
            if self._verify_aboard:
                self._verify_mission_aboard()
            if self._want_capture_status:
                self._want_capture_status = False
                for component in sorted(self.cameras):
                    count = self._capture_status(component)
                    if count is not None:
                        with self._lock:
                            self.captures.note_count(component, count)
            with self._lock:
                before = self.captures.missing_count()
                requests = self.captures.due(time.monotonic())
            for component, first, last in requests:
                params = [float(_MSG_CAMERA_IMAGE_CAPTURED), float(first), float(last if last > first else 0)]
                try:
                    self.command_long(MavCmd.REQUEST_MESSAGE, params, target_component=component,
                                      timeout_s=0.5,
                                      retries=1)
                except LinkError as exc:
                    if isinstance(exc, CommandRefused):
                        with self._lock:
                            self.captures.refused(component, first, last)
                    _log.info("capture re-request failed",
                              extra={"vehicle": self.vehicle_id, "camera": component,
                                     "images": f"{first}-{last}", "error": str(exc)})
            if requests:
                _log.info("captures asked for again", extra={"vehicle": self.vehicle_id, "missing": before,
                                                             "requests": len(requests)})
                self._publish_status()

    def reconcile_captures(self, timeout_s: float = 8.0) -> dict[int, list[int]]:
        """After a flight: learn each camera's image count, ask for every missing capture, wait for them.

        Returns camera component -> image indices still missing after ``timeout_s`` (empty: complete).
        """
        deadline = time.monotonic() + timeout_s
        for component in sorted(self.cameras):
            count = self._capture_status(component)
            if count is not None:
                with self._lock:
                    self.captures.note_count(component, count)
        with self._lock:
            self.captures.ask_again()
        self._recover.set()
        while time.monotonic() < deadline:
            with self._lock:
                missing = self.captures.missing()
                given_up = self.captures.given_up()
            if not missing or missing == given_up:
                break
            time.sleep(0.05)
        self._publish_status()
        with self._lock:
            return self.captures.missing()

    def _begin_flight_captures(self) -> None:
        """Start this flight's capture ledger at each camera's current image count."""
        baselines = {component: self._capture_status(component) for component in sorted(self.cameras)}
        with self._lock:
            self.captures.start_flight(baselines)
            self.flight_captures = []

    # -- the journal: a flight kept across a restart -------------------------------------------------
    def remember(self, **fields: Any) -> None:
        """Change what the journal keeps with the flight (``recording_segments`` of a flight taken
        back), written at once if a flight is kept."""
        with self._lock:
            self._journal_extras.update(fields)
            journal = self.journal
            if journal is not None:
                self.journal = journal.model_copy(update=fields)
                self._write_journal()

    def _keep_journal(self, phase: str) -> None:
        """Write the flight aboard as ``phase`` (ready: verified aboard; flying: started)."""
        if self._journal_store is None:
            return
        with self._lock:
            if self._aboard is None or self.mission_id is None:
                return
            baselines = self.captures.baselines() if phase == "flying" else {}
            self.journal = FlightJournal(
                vehicle_id=self.vehicle_id, mission_id=self.mission_id, phase=phase,
                mission=self._aboard, camera_baselines=baselines,
                started_unix_ns=time.time_ns() if phase == "flying" else None, **self._journal_extras)
            self._write_journal()

    def _write_journal(self) -> None:
        assert self._journal_store is not None and self.journal is not None
        try:
            self._journal_store.save(self.journal)
        except OSError as exc:  # the flight goes on; only a restart would lose it
            _log.error("flight journal not written: a restart would not take this flight back",
                       extra={"vehicle": self.vehicle_id, "error": str(exc)})

    def _forget_journal(self) -> None:
        with self._lock:
            self.journal = None
            if self._journal_store is not None:
                self._journal_store.clear(self.vehicle_id)

    def _take_back(self, journal: FlightJournal | None) -> None:
        """At construction: hold the kept flight as a link loss holds one, until the vehicle is heard."""
        if journal is None:
            return
        self.journal = journal
        self._journal_extras = {k: getattr(journal, k) for k in
                                ("assignment", "recording_first", "recording_segments")}
        self.mission_id = journal.mission_id
        self.mission_items = len(journal.mission.items)
        self._uploaded = tuple(journal.mission.items)
        self._aboard = journal.mission
        self._phase_before_loss = journal.phase
        self._resuming = True
        self._resumed = True
        self._was_airborne = journal.phase == "flying"
        if journal.phase == "flying":
            self.captures.start_flight(journal.camera_baselines)
            self.cameras.update(journal.camera_baselines)
        self.detail = f"taking back the flight of {journal.mission_id} ({journal.phase}) after a restart"
        _log.warning("flight journal found: taking the flight back once the vehicle is heard",
                     extra={"vehicle": self.vehicle_id, "mission_id": journal.mission_id,
                            "phase": journal.phase})

    @property
    def resuming(self) -> bool:
        """A flight was taken back from the journal and its mission is not yet read back."""
        return self._resuming

    def _resume_on_heartbeat(self) -> None:
        """The vehicle's first heartbeat after a restart with a kept flight (under ``_lock``)."""
        phase = self._phase_before_loss
        if phase == "ready" and self.armed:
            phase = "flying"  # the restart came between the start and its journal entry
            self._was_airborne = True
        self.phase = phase
        self.detail = (f"vehicle heard after a restart ({'armed' if self.armed else 'disarmed'}, "
                       f"{self.mode}): reading {self.mission_id} back to take its flight back")
        self._check_mission_total = self.mission_items > 0
        self._verify_aboard = 3
        self._want_capture_status = True  # the images taken while nobody listened
        self._recover.set()

    # -- operations -------------------------------------------------------------------------------
    def check_upload(self, *, force: bool = False) -> None:
        """:class:`LinkError` if an upload must not start now: link down, or a mission being flown."""
        with self._lock:
            if self.armed and not force:  # also while the link is lost: it was flying when last heard
                raise LinkError(
                    f"vehicle {self.vehicle_id} is armed ({self.mode}, mission "
                    f"{self.mission_id or 'unknown'}): refusing to overwrite an active mission (use force)"
                )
            if self.phase in ("disconnected", "lost"):
                raise LinkError(f"vehicle {self.vehicle_id} is not connected ({self.phase})")

    def upload(self, mission: MavMission, *, force: bool = False,
               keep: dict[str, Any] | None = None) -> float:
        """Upload mission, fence and rally, read each back and compare. Returns the seconds taken.

        On failure the mission aboard counts as unknown (``mission_id`` None, nothing can be started)
        and the error names the vehicle and where the transfer stopped. ``keep``: what the journal keeps
        with this flight besides the mission (``assignment``, ``recording_first``, ``recording_segments``).
        """
        if not self._op_lock.acquire(timeout=1.0):
            raise LinkError(f"vehicle {self.vehicle_id}: another upload, start or mission read-back is in "
                            "progress")
        try:
            return self._upload(mission, force=force, keep=keep or {})
        finally:
            self._op_lock.release()

    def _upload(self, mission: MavMission, *, force: bool = False, fresh: bool = False,
                keep: dict[str, Any] | None = None) -> float:
        """:meth:`upload` under ``_op_lock``; ``fresh`` clears the list aboard first, so the vehicle
        checks the upload afresh even when it is the list it already has (:func:`transfer.clear`);
        ``keep`` None keeps what the journal was to keep with the last upload."""
        with self._lock:
            self.check_upload(force=force)
            if keep is not None:
                self._journal_extras = dict(keep)
            self.mission_id = None  # from the first item sent the list aboard is not known any more
            self.mission_items = 0
            self._uploaded = ()
            self._aboard = None
        self._set_phase("uploading", f"uploading {len(mission.items)} items of {mission.mission_id}")
        try:
            self._forget_journal()
            if fresh:
                clear(self.link, 0)
            took = upload_verified(self.link, mission.items, 0)
            if mission.fence:
                took += upload_verified(self.link, mission.fence, 1)
            if mission.rally:
                took += upload_verified(self.link, mission.rally, 2)
        except LinkError as exc:
            error = TransferError(f"vehicle {self.vehicle_id}: {exc}", getattr(exc, "code", None),
                                  getattr(exc, "seq", None))
            detail = f"upload of {mission.mission_id} failed: {exc}; no verified mission aboard"
            with self._lock:
                if self.phase == "lost":  # the link went down under the transfer: idle once it is back
                    self._phase_before_loss = "idle"
                    self.detail = detail
                    lost = True
                else:
                    lost = False
            if lost:
                self._publish_status()
            else:
                self._set_phase("idle", detail)
            raise error from exc
        with self._lock:
            self.mission_id = mission.mission_id
            self.mission_items = len(mission.items)
            self._uploaded = tuple(mission.items)
            self._aboard = mission
            self.mission_finished = False
            self.reached_seq = None
            self._was_airborne = False
            self._resumed = False
            lost = self.phase == "lost"
            if lost:
                self._phase_before_loss = "ready"
        self._keep_journal("ready")
        if not lost:
            self._set_phase("ready", f"{len(mission.items)} items verified in {took:.2f} s")
        return took

    def wait_ready(self, timeout_s: float | None = None) -> None:
        """Wait until the vehicle reported a home position and a 3D fix, asking for its home position
        meanwhile; :class:`LinkError` saying what is missing after ``timeout_s``. Failing pre-arm checks
        are not waited for: the arming attempt lets the vehicle say why."""
        timeout_s = self._ready_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        next_request = 0.0
        while True:
            problems = [p for p in not_ready(self.readiness()) if p.wait]
            if not problems:
                return
            now = time.monotonic()
            if self.phase in ("lost", "disconnected"):
                raise LinkError(f"vehicle {self.vehicle_id} is not connected ({self.phase}): not armed")
            if now >= deadline:
                said = self._last_text
                quote = f"; it last said: {said[1]!r}" if said is not None and now - said[0] < 10.0 else ""
                raise LinkError(f"vehicle {self.vehicle_id} not ready to arm within {timeout_s:g} s: "
                                + "; ".join(p.text for p in problems) + quote)
            if now >= next_request and any(p.code == "no_home_position" for p in problems):
                self._send_command(MavCmd.REQUEST_MESSAGE, [float(_MSG_HOME_POSITION)], _AUTOPILOT)
                next_request = now + 1.0
            time.sleep(0.05)

    def start(self, mission_id: str, *, ready_timeout_s: float | None = None) -> None:
        """Wait for readiness (at most ``ready_timeout_s``, default the controller's), arm and start the
        uploaded mission ``mission_id``.

        A mission start the vehicle refuses disarms it again, so a failed start leaves it as it was.
        """
        with self._op_lock:
            with self._lock:
                if self.phase != "ready" or self.mission_id != mission_id:
                    raise LinkError(f"vehicle {self.vehicle_id}: cannot start {mission_id}: phase "
                                    f"{self.phase}, mission aboard {self.mission_id or 'none'}")
            self.wait_ready(ready_timeout_s)
            self.wait_mission_total()
            self._begin_flight_captures()
            within_s = ready_timeout_s if ready_timeout_s is not None else self._ready_timeout_s
            try:
                self._arm_and_start(within_s)
            except CommandRefused as exc:
                aboard = self._aboard
                if "no valid mission" not in str(exc).lower() or aboard is None or self.armed:
                    raise
                # PX4 checks a list only when it changes; a check it lost (a dataman timeout under load:
                # "mission check failed") never comes back for the same list: clear it and upload again
                _log.warning("mission refused as invalid: uploading it afresh for a new check",
                             extra={"vehicle": self.vehicle_id, "mission": mission_id})
                self._upload(aboard, fresh=True)
                self.wait_mission_total()
                self._arm_and_start(within_s)
            self._keep_journal("flying")
            self._set_phase("flying", f"mission {mission_id} started")

    def _arm_and_start(self, within_s: float) -> None:
        """Arm, then start the mission; a start the vehicle refuses disarms it again."""
        try:
            self._arm(within_s)
        except CommandRefused:
            raise  # the vehicle said no: it is not armed
        except LinkError:
            self._disarm_after_failed_start()  # the ack may be what got lost
            raise
        with self._lock:  # the ack says armed now; the next heartbeat may come a second later
            self.armed = True
        self._publish_status()
        try:
            self._start_mission(valid_within_s=5.0)
        except LinkError:
            self._disarm_after_failed_start()
            raise

    def _disarm_after_failed_start(self) -> None:
        """Best effort: leave a vehicle still on the ground disarmed, as it was before the start."""
        if self.landed is not True:
            return  # never disarm what may be in the air (autopilots refuse it without force anyway)
        try:
            self.command_long(MavCmd.COMPONENT_ARM_DISARM, [0.0], retries=1)
            with self._lock:
                self.armed = False
        except LinkError as exc:
            _log.error("disarm after a failed start failed",
                       extra={"vehicle": self.vehicle_id, "error": str(exc)})
        self._publish_status()

    def rtl(self) -> None:
        self.command_long(MavCmd.NAV_RETURN_TO_LAUNCH, [])

    def land(self) -> None:
        nan = float("nan")
        self.command_long(MavCmd.NAV_LAND, [0.0, 0.0, 0.0, nan, nan, nan, nan])

    def pause(self) -> None:
        self.command_long(MavCmd.DO_SET_MODE, [1.0, 4.0, 3.0])  # custom mode: AUTO.LOITER (hold)

    def resume(self) -> None:
        self.command_long(MavCmd.DO_SET_MODE, [1.0, 4.0, 4.0])  # custom mode: AUTO.MISSION

    def _send_command(self, command: int, params: list[float], target_component: int,
                      confirmation: int = 0) -> None:
        values = (list(params) + [0.0] * 7)[:7]
        self.link.send(self.link.mav.command_long_encode(
            self.link.target_system, target_component, command, confirmation, *values))

    def command_long(self, command: int, params: list[float], *, target_component: int | None = None,
                     timeout_s: float = 1.0, retries: int = 3) -> None:
        """Send COMMAND_LONG until acknowledged; :class:`LinkError` naming the result otherwise.

        ``target_component`` defaults to the autopilot; the ack must come from the component addressed.
        """
        target = self.link.target_component if target_component is None else target_component

        def ours(m: Any) -> bool:
            return bool(m.command == command and m.get_srcComponent() == target)

        sent = time.monotonic()
        for attempt in range(retries + 1):
            waiter = self.link.expect({"COMMAND_ACK"}, ours)
            try:
                self._send_command(command, params, target, attempt)
                ack = self.link.wait(waiter, timeout_s)
            finally:
                self.link.release(waiter)
            if ack is None:
                continue
            if ack.result == 5:  # IN_PROGRESS: the final ack follows
                ack = self.link.wait_for({"COMMAND_ACK"}, 5.0, ours)
                if ack is None:
                    break
            if ack.result == 0:
                return
            said = self._refusal_texts(sent)
            reason = f" ({'; '.join(said)})" if said else ""
            raise CommandRefused(f"vehicle {self.vehicle_id} refused command {command}: "
                                 f"{MAV_RESULT.get(ack.result, ack.result)}{reason}", int(ack.result))
        raise LinkError(f"vehicle {self.vehicle_id} did not acknowledge command {command} "
                        f"within {retries + 1} tries of {timeout_s:g} s")

    def _refusal_texts(self, since: float, wait_s: float = 1.5) -> list[str]:
        """What the vehicle said about a refused command, in its own words: the warnings and errors
        (STATUSTEXT severity up to WARNING) since ``since``, waiting up to ``wait_s`` for one to come
        (PX4 queues its reason behind its other texts: just after boot a wait of 0.5 s missed it in 2 of 3
        runs); else the last thing it said, if recent."""
        deadline = time.monotonic() + wait_s
        while True:
            with self._lock:
                texts = [t for at, sev, t in self._texts if at >= since and sev <= _MAV_SEVERITY_WARNING]
                last = self._last_text
            if texts or time.monotonic() >= deadline:
                break
            time.sleep(0.02)
        if texts:
            return list(dict.fromkeys(texts))
        return [last[1]] if last is not None and time.monotonic() - last[0] < 3.0 else []

    def wait_mission_total(self, timeout_s: float = 5.0) -> None:
        """Wait until the vehicle reports holding as many mission items as were uploaded (MISSION_CURRENT
        ``total``, asked for meanwhile); :class:`LinkError` saying what it reported otherwise."""
        deadline = time.monotonic() + timeout_s
        next_request = 0.0
        while True:
            with self._lock:
                total = self.mission_total
            if total == self.mission_items:
                return
            now = time.monotonic()
            if now >= deadline:
                raise LinkError(f"vehicle {self.vehicle_id} reports {total} mission items within "
                                f"{timeout_s:g} s, {self.mission_items} were uploaded")
            if now >= next_request:
                self._send_command(MavCmd.REQUEST_MESSAGE, [float(_MSG_MISSION_CURRENT)], _AUTOPILOT)
                next_request = now + 0.3
            time.sleep(0.02)

    def _arm(self, within_s: float) -> None:
        """Arm, asking again while the vehicle answers TEMPORARILY_REJECTED (PX4 just after boot, its
        estimator still settling, at 1x real time) for up to ``within_s``; any other refusal is final."""
        deadline = time.monotonic() + within_s
        while True:
            try:
                self.command_long(MavCmd.COMPONENT_ARM_DISARM, [1.0])
                return
            except CommandRefused as exc:
                if exc.result != _MAV_RESULT_TEMPORARILY_REJECTED or time.monotonic() >= deadline:
                    raise
            time.sleep(0.5)

    def _start_mission(self, valid_within_s: float) -> None:
        """MISSION_START, repeated while the vehicle has not yet found the mission valid.

        PX4 checks an uploaded mission a little after the upload (0.1 s for 527 items) and until then
        answers DENIED, "Mission start denied! No valid mission". Nothing it sends says when the check is
        done (measured on v1.16.0 SITL: MISSION_CURRENT ``mission_state`` stays 0, and AVAILABLE_MODES
        reports Mission selectable with no mission at all), so the start is asked again for up to
        ``valid_within_s``; any other refusal, or this one after that, is the vehicle's answer."""
        deadline = time.monotonic() + valid_within_s
        while True:
            try:
                self.command_long(MavCmd.MISSION_START, [0.0, 0.0])
                return
            except CommandRefused as exc:
                if "no valid mission" not in str(exc).lower() or time.monotonic() >= deadline:
                    raise
            time.sleep(0.25)

    def close(self) -> None:
        self._stop.set()
        self._recover.set()
        self._monitor.join(2)
        self._recovery.join(2)
        self._params_reader.join(2)
