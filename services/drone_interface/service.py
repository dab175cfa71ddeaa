"""Bus adapter of the drone interface: a MAVLink link per vehicle, commands in, state out, flights recorded.

Per vehicle V it serves ``mds/vehicles/V/cmd`` (VehicleCommand -> VehicleCommandReply) and
``mds/vehicles/V/parameters`` (ParametersRequest -> VehicleParameters, the autopilot's own), publishes
VehicleStatus on ``mds/vehicles/V/state`` and VehiclePosition / VehicleAttitude / CameraCapture on
``mds/vehicles/V/telemetry/<kind>``, hands the measurement assignment to the onboard controller on
``mds/vehicles/V/measurement_plan``, and records each flight — from its upload to its landing — to one
MCAP file: every bus message of that vehicle and mission, the raw MAVLink stream and Foxglove positions.

A link that goes silent shows on the bus as the vehicle's ``lost`` state and its return as the phase it
had; the flight goes on being recorded (the silence is a gap in the file), nothing is uploaded again.

A drone interface that dies mid-flight takes the flight back when it is started again: each vehicle's
flight is kept in ``<state_dir>/drone_interface`` (:mod:`services.drone_interface.journal`); the
restarted process reads the mission back from the vehicle, follows the flight on, records it in the next
segment of the same recording and hands the onboard controller its assignment again (a controller that
still has it keeps its progress).
"""

from __future__ import annotations

import argparse
import datetime as dt
import logging
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from services.drone_interface.controller import VehicleController
from services.drone_interface.journal import FlightJournal, JournalStore
from services.drone_interface.link import LinkError, VehicleLink
from services.drone_interface.recording import FlightRecorder, RecordingError, read_messages, segment_path
from shared.bus import keys
from shared.bus.api import Bus, Handle
from shared.errors import InputError, MdsError
from shared.messages.base import MdsMessage
from shared.messages.measurement import AssignmentAck, Measurement, MeasurementDelivery, MeasurementReceipt
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import (
    CameraCapture,
    CapturesRequest,
    FlightCaptures,
    MeasurementAssignment,
    ParametersRequest,
    VehicleCommand,
    VehicleCommandReply,
    VehicleParameters,
)
from shared.runtime import ServiceContext, service_arg_parser

__all__ = ["SERVICE", "FlightSession", "attach", "build_parser", "describe", "parse_vehicles"]

SERVICE = "drone_interface"

_log = logging.getLogger(__name__)
_vehicles: dict[str, VehicleController] = {}

_MEASUREMENT_STALL_S = 30.0
"""After a landing, the recording waits for the onboard controller's trailing measurements while it says
more are coming, until none has come for this long (wall seconds: a render is far shorter)."""


def build_parser() -> argparse.ArgumentParser:
    parser = service_arg_parser(SERVICE)
    parser.description = "Run the drone interface: MAVLink links to vehicles, commands, telemetry, recordings"
    parser.add_argument("--vehicle", action="append", default=[], metavar="ID=URL",
                        help="a vehicle and its MAVLink connection (repeatable), e.g. "
                             "1=udpin:127.0.0.1:14541 (default: [drone_interface.vehicles] of the settings)")
    parser.add_argument("--recordings", default=None,
                        help="folder of flight recordings (default <state_dir>/recordings)")
    parser.add_argument("--position-rate-hz", type=float, default=None,
                        help="position and attitude samples per second of vehicle time "
                             "(default from settings)")
    parser.add_argument("--link-timeout-s", type=float, default=3.0,
                        help="seconds without heartbeat after which a vehicle's link counts as lost "
                             "(default 3)")
    parser.add_argument("--ready-timeout-s", type=float, default=10.0,
                        help="seconds a start waits for the vehicle's home position and GPS fix before "
                             "arming (default 10)")
    return parser


def parse_vehicles(specs: Sequence[str], defaults: dict[str, str] | None = None) -> dict[str, str]:
    """``["1=udpin:127.0.0.1:14541", ...]`` -> ``{"1": "udpin:127.0.0.1:14541"}``; InputError names a bad
    one."""
    vehicles: dict[str, str] = {}
    for spec in specs or [f"{k}={v}" for k, v in (defaults or {"1": "udpin:127.0.0.1:14541"}).items()]:
        vehicle_id, sep, url = spec.partition("=")
        if not sep or not url:
            raise InputError(f"--vehicle: expected ID=URL, got {spec!r}")
        try:
            keys.validate_id(vehicle_id, "vehicle id")
        except ValueError as exc:
            raise InputError(f"--vehicle: {exc}") from None
        if vehicle_id in vehicles:
            raise InputError(f"--vehicle: vehicle {vehicle_id!r} given twice")
        vehicles[vehicle_id] = url
    return vehicles


class FlightSession:
    """The recording of one vehicle's flight: bus messages of the vehicle and mission plus raw MAVLink."""

    def __init__(self, bus: Bus, link: VehicleLink, vehicle_id: str, folder: Path) -> None:
        self._bus = bus
        self._link = link
        self._vehicle_id = vehicle_id
        self._folder = folder
        self._lock = threading.Lock()
        self._recorder: FlightRecorder | None = None
        self._handles: list[Handle] = []
        self.path: Path | None = None
        self.mission_id: str | None = None
        self.last_measurement_monotonic = 0.0
        self.measurements_pending = 0  # what the onboard controller last said it still has to deliver
        self._measured: set[int] = set()  # sequence numbers of the measurements recorded this flight

    def start(self, mission_id: str, flight_index: int) -> Path:
        """Begin the recording of a new flight (its first segment)."""
        stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ")
        path = self._folder / f"{mission_id}__{self._vehicle_id}__flight{flight_index + 1}__{stamp}.mcap"
        return self._open(path, mission_id, {"flight_index": str(flight_index), "started_utc": stamp})

    def resume(self, journal: FlightJournal, measured: set[int] | None = None) -> Path | None:
        """Go on recording a flight taken back after a restart, in the next segment of its recording
        (``measured``: the measurement numbers its earlier segments hold); None if the journal names no
        recording."""
        if journal.recording_first is None:
            return None
        segment = journal.recording_segments + 1
        first = Path(journal.recording_first)
        stamp = dt.datetime.now(dt.UTC).strftime("%Y%m%dT%H%M%SZ")
        path = self._open(segment_path(first, segment), journal.mission_id, {
            "flight_index": str(journal.mission.flight_index), "segment": str(segment),
            "first_segment": first.name, "started_utc": stamp,
            "resumed": "the drone interface was restarted and took the flight back",
        })
        self._measured = set(measured or ())
        return path

    def _open(self, path: Path, mission_id: str, metadata: dict[str, str]) -> Path:
        self.stop()
        recorder = FlightRecorder(path, metadata={
            "mission_id": mission_id, "vehicle_id": self._vehicle_id, "link": self._link.url, **metadata,
        })
        with self._lock:
            self._recorder, self.path, self.mission_id = recorder, path, mission_id
            self._measured = set()
            self.measurements_pending = 0
        v = self._vehicle_id
        # measurements come by delivery (record_measurement), each once, not by subscription
        patterns = [keys.vehicle_state(v), keys.vehicle_telemetry(v), keys.vehicle_measurement_warnings(v),
                    keys.vehicle_measurement_plan(v), keys.sim_truth(v), keys.mission_state(mission_id)]
        self._handles = [self._bus.subscribe_any(p, self._on_message) for p in patterns]
        self._link.add_tap(self._on_frame)
        _log.info("recording", extra={"vehicle": v, "mission": mission_id, "path": str(path)})
        return path

    def record_measurement(self, delivery: MeasurementDelivery) -> MeasurementReceipt:
        """A measurement handed over by the onboard controller: recorded once, whatever the resends."""
        m = delivery.measurement
        with self._lock:
            receipt = MeasurementReceipt(mission_id=m.mission_id, vehicle_id=m.vehicle_id, seq=m.seq,
                                         recorded=False)
            if m.vehicle_id != self._vehicle_id:
                return receipt.model_copy(update={"detail": f"vehicle {m.vehicle_id}'s measurement sent to "
                                                            f"the recorder of vehicle {self._vehicle_id}"})
            if self._recorder is None or self.mission_id != m.mission_id:
                now = f"mission {self.mission_id}'s" if self._recorder is not None else "none"
                return receipt.model_copy(update={"detail": f"no recording of mission {m.mission_id} is open "
                                                            f"on vehicle {self._vehicle_id} (now: {now})"})
            self.last_measurement_monotonic = time.monotonic()
            self.measurements_pending = delivery.pending
            if m.seq in self._measured:
                return receipt.model_copy(update={"recorded": True, "duplicate": True})
            self._recorder.write_message(keys.vehicle_measurements(self._vehicle_id).expr, m, time.time_ns())
            self._recorder.flush()  # in the file before the receipt says so: a kill now loses nothing acked
            self._measured.add(m.seq)
        return receipt.model_copy(update={"recorded": True})

    def _on_message(self, key_expr: str, message: MdsMessage) -> None:
        now = time.time_ns()
        with self._lock:
            if self._recorder is None:
                return
            self._recorder.write_message(key_expr, message, now)
            if isinstance(message, VehiclePosition):
                self._recorder.write_location(message, now)

    def _on_frame(self, frame: bytes, direction: str) -> None:
        with self._lock:
            if self._recorder is not None:
                self._recorder.write_mavlink(frame, time.time_ns(), link=self._link_name(),
                                             direction=direction)

    def _link_name(self) -> str:
        return self._link.url.replace(":", "_").replace("/", "_")

    def stop(self) -> Path | None:
        self._link.remove_tap(self._on_frame)
        for handle in self._handles:
            handle.close()
        self._handles = []
        with self._lock:
            recorder, self._recorder = self._recorder, None
        if recorder is not None:
            recorder.close()
            _log.info("recording closed", extra={"path": str(recorder.path), "messages": recorder.messages})
            return recorder.path
        return None


def _hand_assignment(bus: Bus, vehicle: str, assignment: MeasurementAssignment | None) -> str:
    """Hand the assignment to the onboard controller (published for the recording, then confirmed);
    what it said, for the command's reply."""
    if assignment is None:
        return ""
    bus.publish(keys.vehicle_measurement_plan(vehicle), assignment)
    try:
        ack = bus.request(keys.measurement_assign(vehicle), assignment, AssignmentAck, timeout_s=5.0)
    except MdsError as exc:
        if assignment.trigger == "controller":
            raise LinkError(f"the onboard measurement controller of vehicle {vehicle} did not take the "
                            f"assignment: {exc}") from exc
        return f"; onboard controller not reached ({exc})"
    if not ack.loaded:
        raise LinkError(f"the onboard measurement controller refused the assignment: {ack.detail}")
    if not ack.ok:
        return f"; onboard controller: {ack.detail}"
    if ack.already_loaded:
        return "; onboard controller already had it (progress kept)"
    return f"; onboard controller has {ack.planned_captures} planned captures"


def _serve_commands(bus: Bus, controller: VehicleController, session: FlightSession) -> Handle:

    def handle(command: VehicleCommand) -> VehicleCommandReply:
        upload_s = None
        try:
            if command.kind == "upload":
                if command.mission is None or command.mission_id is None:
                    raise InputError("upload: the command needs mission_id and mission")
                if command.mission.mission_id != command.mission_id:
                    raise InputError(f"upload: mission_id {command.mission_id!r} does not match the "
                                     f"mission's {command.mission.mission_id!r}")
                controller.check_upload(force=command.force)  # before the recording of another flight stops
                path = session.start(command.mission_id, command.mission.flight_index)
                controller.recording = str(path)
                keep = {"assignment": command.assignment, "recording_first": str(path),
                        "recording_segments": 1}
                try:
                    upload_s = controller.upload(command.mission, force=command.force, keep=keep)
                except MdsError:
                    session.stop()  # the file keeps the failed transfer, for the record
                    controller.recording = None
                    raise
                detail = (f"{len(command.mission.items)} items uploaded and verified in {upload_s:.2f} s"
                          + _hand_assignment(bus, controller.vehicle_id, command.assignment))
            elif command.kind == "start":
                if command.mission_id is None:
                    raise InputError("start: the command needs mission_id")
                controller.start(command.mission_id)
                detail = f"mission {command.mission_id} started"
            elif command.kind == "rtl":
                controller.rtl()
                detail = "returning to launch"
            elif command.kind == "land":
                controller.land()
                detail = "landing"
            elif command.kind == "pause":
                controller.pause()
                detail = "holding position"
            elif command.kind == "resume":
                controller.resume()
                detail = "mission resumed"
            else:
                detail = "status"
        except MdsError as exc:
            _log.warning("command refused", extra={"vehicle": controller.vehicle_id, "kind": command.kind,
                                                   "error": str(exc), "by": command.requested_by})
            return VehicleCommandReply(ok=False, detail=str(exc), status=controller.status())
        _log.info("command done", extra={"vehicle": controller.vehicle_id, "kind": command.kind,
                                         "by": command.requested_by, "detail": detail})
        return VehicleCommandReply(ok=True, detail=detail, status=controller.status(), upload_s=upload_s)

    return bus.serve(keys.vehicle_cmd(controller.vehicle_id), VehicleCommand, handle)


def _recorded_so_far(journal: FlightJournal, vehicle_id: str) -> tuple[list[CameraCapture], set[int]]:
    """What the recording of a kept flight holds so far: every camera capture, and the sequence numbers
    of the measurements."""
    captures: list[CameraCapture] = []
    measured: set[int] = set()
    if journal.recording_first is None or not Path(journal.recording_first).is_file():
        return captures, measured
    camera = f"/bus/{keys.vehicle_telemetry(vehicle_id, 'camera')}"
    measurements = f"/bus/{keys.vehicle_measurements(vehicle_id)}"
    try:
        for message in read_messages(journal.recording_first):
            if message.topic == camera:
                captures.append(CameraCapture.model_validate_json(message.data))
            elif message.topic == measurements:
                measured.add(Measurement.model_validate_json(message.data).seq)
    except (RecordingError, ValueError) as exc:  # what could be read counts; the rest comes again
        _log.warning("recording of the kept flight not read whole",
                     extra={"vehicle": vehicle_id, "error": str(exc)[:300]})
    return captures, measured


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Open a link per vehicle, serve its commands, publish its state and telemetry."""
    cfg = ctx.settings.drone_interface
    vehicles = parse_vehicles(ctx.args.vehicle, cfg.vehicles)
    folder = Path(ctx.args.recordings or cfg.recordings_dir or ctx.settings.state_dir / "recordings")
    rate_hz = ctx.args.position_rate_hz or cfg.position_rate_hz
    journals = JournalStore(ctx.settings.state_dir / "drone_interface")
    handles: list[Handle] = []
    kinds = {"position": "position", "attitude": "attitude", "camera": "camera"}
    for vehicle_id, url in vehicles.items():
        link = VehicleLink(url)
        session = FlightSession(ctx.bus, link, vehicle_id, folder)

        def publish(kind: str, message: MdsMessage, v: str = vehicle_id) -> None:
            key = keys.vehicle_state(v) if kind == "status" else keys.vehicle_telemetry(v, kinds[kind])
            try:
                ctx.bus.publish(key, message)
            except MdsError as exc:  # the bus closing under a late message must not kill the reader
                _log.debug("not published: %s", exc)

        # a flight taken back after a restart: its next recording segment open before the vehicle is heard
        kept = journals.load(vehicle_id)
        recorded, measured = _recorded_so_far(kept, vehicle_id) if kept is not None else ([], set())
        resumed_path = session.resume(kept, measured) if kept is not None else None
        controller = VehicleController(vehicle_id, link, publish, position_rate_hz=rate_hz,
                                       link_timeout_s=getattr(ctx.args, "link_timeout_s", 3.0),
                                       ready_timeout_s=getattr(ctx.args, "ready_timeout_s", 10.0),
                                       journal=journals, take_back=kept, recorded_captures=recorded)
        if kept is not None and resumed_path is not None:
            controller.recording = str(resumed_path)
            controller.remember(recording_segments=kept.recording_segments + 1)

        def resumed(c: VehicleController, verified: bool, s: FlightSession = session) -> None:
            if not verified:  # the vehicle flies something else now: this flight is not ours any more
                s.stop()
                c.recording = None
                return
            kept = c.journal
            try:
                said = _hand_assignment(ctx.bus, c.vehicle_id, kept.assignment if kept else None)
            except MdsError as exc:
                said = f"; {exc}"
            _log.info("assignment handed again after the restart", extra={"vehicle": c.vehicle_id,
                                                                           "said": said.lstrip("; ")})

        controller.on_resumed = resumed

        def flight_ended(c: VehicleController, s: FlightSession = session) -> None:
            # the last state changes of the landing go into the file too, and the onboard controller's
            # measurements, which may trail the flight (rendering): while it says more are coming and
            # they keep coming, however long that takes; else until none came for 3 s
            time.sleep(2.0)
            while True:
                quiet_s = time.monotonic() - s.last_measurement_monotonic
                if quiet_s >= (_MEASUREMENT_STALL_S if s.measurements_pending else 3.0):
                    break
                time.sleep(0.25)
            if s.measurements_pending:
                _log.warning("recording closed with measurements still to come: none came for "
                             f"{_MEASUREMENT_STALL_S:g} s", extra={"vehicle": c.vehicle_id,
                                                                  "pending": s.measurements_pending})
            path = s.stop()
            _log.info("flight ended", extra={"vehicle": c.vehicle_id, "recording": str(path)})

        controller.on_flight_end = flight_ended
        _vehicles[vehicle_id] = controller
        handles.append(_serve_commands(ctx.bus, controller, session))
        def parameters(request: ParametersRequest, c: VehicleController = controller) -> VehicleParameters:
            return c.parameter_snapshot(request.names, wait_s=3.0)  # a read under way may finish first

        handles.append(ctx.bus.serve(keys.vehicle_parameters(vehicle_id), ParametersRequest, parameters))
        handles.append(ctx.bus.serve(keys.measurement_record(vehicle_id), MeasurementDelivery,
                                     session.record_measurement))
        def captures(request: CapturesRequest, c: VehicleController = controller) -> FlightCaptures:
            return c.captures_after(request.after_index)

        handles.append(ctx.bus.serve(keys.vehicle_captures(vehicle_id), CapturesRequest, captures))

        class _Closer:
            def __init__(self, c: VehicleController, s: FlightSession, lk: VehicleLink) -> None:
                self.c, self.s, self.lk = c, s, lk

            def close(self) -> None:
                self.s.stop()
                self.c.close()
                self.lk.close()

        handles.append(_Closer(controller, session, link))
        _log.info("vehicle link open", extra={"vehicle": vehicle_id, "url": url})
    return handles


def describe() -> str:
    """One line for the trace: the vehicles and their phases."""
    if not _vehicles:
        return "drone_interface: no vehicle"
    return "drone_interface: " + ", ".join(f"{v} {c.phase}" for v, c in sorted(_vehicles.items()))
