"""Bus adapter of the onboard measurement controller (the paper's NUC) for one vehicle.

Hears, for vehicle ``V``: the assignment (published on ``vehicle_measurement_plan(V)`` and served on
``measurement_assign(V)``, which answers an :class:`AssignmentAck`), position, attitude and camera
telemetry. Says: each :class:`Measurement` on ``vehicle_measurements(V)`` and each
:class:`MeasurementWarning` on ``vehicle_measurement_warnings(V)``.

Where the vehicle's autopilot has no camera of its own (``[measurement] mavlink_cameras``), the process also
acts as its MAVLink camera components (:mod:`services.measurement.mavlink_camera`): the autopilot's camera
items become captures it reports back over MAVLink, which reach this controller as camera telemetry.

Threads: bus callbacks only enqueue; one worker runs the controller in arrival order; one renderer
thread renders and saves images and publishes the measurements, so slow rendering never stalls the
navigation filter; one deliverer hands each measurement to the flight recorder
(``measurement_record(V)``, served by the drone interface) and sends it again until the recorder
acknowledges it, in order, however long the recorder or the bus is away (an outbox, as the definition
service's for notifications; the recorder keeps one copy per sequence number). A wall-clock watchdog (the
only place wall time is used: vehicle time flows only with the telemetry it watches) warns once when
navigation data stops and once when it resumes.

Autopilot captures heard by no one (this process down, the router down: telemetry events published
meanwhile are gone) are asked of the drone interface (``vehicle_captures(V)``: the flight's captures as
it published them) after a restart, when image numbers jump, when telemetry comes back after a silence,
and every ``RECONCILE_S`` while captures are pending; those not yet seen go through the controller as
if they had just come.

Nothing decided is lost when the process dies: the assignment and each capture the moment it is
decided are kept on disk (:mod:`services.measurement.journal`); started again, the controller reloads
the assignment, keeps what was done done, renders what was not rendered and delivers what was not
delivered.
"""

from __future__ import annotations

import argparse
import json
import logging
import queue
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TypeVar

from services.measurement.controller import CaptureOrder, MeasurementController, Notice, check_assignment
from services.measurement.journal import OnboardJournal
from services.measurement.sensors import SensorSuite
from shared.bus import keys
from shared.bus.api import Bus, Handle
from shared.errors import MdsError
from shared.mavlink.camera import still_camera_components
from shared.messages.measurement import (
    AssignmentAck,
    Measurement,
    MeasurementDelivery,
    MeasurementReceipt,
    MeasurementWarning,
)
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import (
    CameraCapture,
    CapturesRequest,
    FlightCaptures,
    MeasurementAssignment,
    VehicleAttitude,
)
from shared.runtime import ServiceContext, service_arg_parser

__all__ = ["RECONCILE_S", "SERVICE", "MeasurementNode", "attach", "build_parser", "describe"]

SERVICE = "measurement"

_log = logging.getLogger(__name__)
_described = {"text": "measurement: no assignment"}

_M = TypeVar("_M")

_SAMPLE_MODELS: dict[str, type[VehiclePosition | VehicleAttitude | CameraCapture]] = {
    "position": VehiclePosition, "attitude": VehicleAttitude, "camera": CameraCapture,
    "camera_replay": CameraCapture,
}
"""The model of each kind of message :meth:`MeasurementNode.offer` takes besides the assignment."""


def _expect(model: type[_M], message: object, kind: str) -> _M:
    """``message`` as the ``model`` its ``kind`` says it is; :class:`TypeError` if it is not."""
    if not isinstance(message, model):
        raise TypeError(f"a {kind} message is a {model.__name__}, not a {type(message).__name__}")
    return message


RECONCILE_S = 10.0
"""Wall seconds between two askings for the autopilot captures this controller may have missed."""


def build_parser() -> argparse.ArgumentParser:
    parser = service_arg_parser(SERVICE)
    parser.description = "Run the onboard measurement controller of one vehicle (filter, triggers, sensors)."
    parser.set_defaults(instance="1")
    parser.add_argument("--vehicle", default=None, help="vehicle id (default: the instance name)")
    parser.add_argument(
        "--out", type=Path, default=None, help="measurement directory (default <state_dir>/measurements)"
    )
    parser.add_argument(
        "--sensors",
        default=None,
        metavar="ID,ID",
        help="sensors aboard (default: the mission's vehicle sensors)",
    )
    parser.add_argument("--width", type=int, default=640, help="image width, px (default 640)")
    parser.add_argument("--height", type=int, default=480, help="image height, px (default 480)")
    parser.add_argument(
        "--nav-timeout-s",
        type=float,
        default=3.0,
        help="warn when no position arrives for this long (wall seconds, default 3)",
    )
    return parser


class MeasurementNode:
    """The controller of one vehicle on a bus; :meth:`close` stops its threads."""

    def __init__(
        self,
        bus: Bus,
        vehicle_id: str,
        out_root: Path,
        *,
        carried_sensor_ids: Sequence[str] | None = None,
        width_px: int = 640,
        height_px: int = 480,
        nav_timeout_s: float = 3.0,
        camera_components: bool = False,
    ) -> None:
        """``camera_components``: this computer is the vehicle's MAVLink camera components (100 up, one per
        still camera as the mission's camera items address them), so a capture's component names its
        sensor; otherwise the vehicle's one camera component takes every sensor's photos."""
        self.bus = bus
        self.vehicle_id = vehicle_id
        self.camera_components = camera_components
        self.out_root = Path(out_root)
        self.carried = list(carried_sensor_ids) if carried_sensor_ids is not None else None
        self.size = (width_px, height_px)
        self.nav_timeout_s = nav_timeout_s
        self.controller: MeasurementController | None = None
        self.suite: SensorSuite | None = None
        self._inbox: queue.Queue[tuple[str, object]] = queue.Queue(maxsize=20000)
        self._orders: queue.Queue[tuple[CaptureOrder, int, str, SensorSuite] | None] = queue.Queue()
        self._outbox: queue.Queue[Measurement] = queue.Queue()
        self.journal = OnboardJournal(self.out_root, vehicle_id)
        self._next_seq = 0
        self._undelivered = 0  # captures decided and not yet acknowledged by the recorder
        self._count_lock = threading.Lock()
        self.delivered = 0
        self._stop = threading.Event()
        self._reconcile = threading.Event()
        self._images_lock = threading.Lock()
        self._images_seen: set[tuple[int, int]] = set()  # (camera component, image index), this assignment
        self.replayed = 0
        self._last_nav_wall: float | None = None
        self._nav_lost = False
        self._warned_no_assignment = False
        self.measurements = 0
        self.dropped = 0
        self._threads = [
            threading.Thread(target=self._work, name=f"measurement-{vehicle_id}", daemon=True),
            threading.Thread(target=self._render, name=f"measurement-render-{vehicle_id}", daemon=True),
            threading.Thread(target=self._deliver, name=f"measurement-deliver-{vehicle_id}", daemon=True),
            threading.Thread(target=self._reconciler, name=f"measurement-captures-{vehicle_id}", daemon=True),
        ]
        for t in self._threads:
            t.start()

    # ------------------------------------------------------------------------- bus callbacks

    def offer(self, kind: str, message: object) -> None:
        try:
            self._inbox.put_nowait((kind, message))
        except queue.Full:
            self.dropped += 1

    def serve_assignment(self, assignment: MeasurementAssignment) -> AssignmentAck:
        """The ack is computed from the assignment alone (pure), the load itself happens on the worker."""
        if assignment.vehicle_id != self.vehicle_id:
            raise ValueError(
                f"assignment for vehicle {assignment.vehicle_id!r} sent to the controller of "
                f"{self.vehicle_id!r}"
            )
        check = check_assignment(assignment, self.carried)
        current = self.controller
        same = current is not None and current.assignment == assignment
        self.offer("assignment", assignment)
        detail = "; ".join(n.detail for n in check.notices) or "loaded"
        return AssignmentAck(
            mission_id=assignment.mission_id,
            vehicle_id=self.vehicle_id,
            ok=check.ok,
            loaded=True,
            already_loaded=same,
            planned_captures=len(check.slots),
            unsupported_sensor_ids=check.unsupported_sensor_ids,
            detail="already loaded, progress kept" if same else detail,
        )

    # ------------------------------------------------------------------------------- worker

    def _warn(self, notice: Notice, mission_id: str | None = None) -> None:
        if mission_id is None and self.controller is not None:
            mission_id = self.controller.assignment.mission_id
        _log.warning("%s: %s", notice.code, notice.detail)
        self.bus.publish(
            keys.vehicle_measurement_warnings(self.vehicle_id),
            MeasurementWarning(
                vehicle_id=self.vehicle_id,
                mission_id=mission_id,
                code=notice.code,
                detail=notice.detail,
                time_s=notice.time_s or None,
            ),
        )

    def _load(self, assignment: MeasurementAssignment) -> None:
        if assignment.vehicle_id != self.vehicle_id:
            self._warn(
                Notice(
                    "invalid_assignment",
                    f"assignment for vehicle {assignment.vehicle_id!r} ignored by "
                    f"the controller of {self.vehicle_id!r}",
                    0.0,
                ),
                assignment.mission_id,
            )
            return
        if self.controller is not None and self.controller.assignment == assignment:
            return  # the same assignment again (publish and query both delivered it): keep the progress
        cameras = ({c: sensor
                    for sensor, c in still_camera_components(assignment.mission.vehicle.sensors).items()}
                   if self.camera_components else None)
        controller = MeasurementController(assignment, carried_sensor_ids=self.carried,
                                           camera_sensors=cameras)
        out = self.journal.folder(assignment.mission_id)
        self.suite = SensorSuite(
            assignment.mission, self.vehicle_id, out, width_px=self.size[0], height_px=self.size[1]
        )
        self.journal.begin(assignment)
        records = self.journal.captures(assignment.mission_id)  # kept from before a restart, if any
        controller.restore(records)
        self.controller = controller
        self._next_seq = max((int(r["seq"]) for r in records), default=-1) + 1
        with self._count_lock:
            self._undelivered = 0
        with self._images_lock:
            self._images_seen = {(int(r["camera_component"]), int(r["image_index"])) for r in records
                                 if r.get("camera_component") is not None
                                 and r.get("image_index") is not None}
        if assignment.trigger == "autopilot":
            self._reconcile.set()  # captures may have come before it (or while this process was down)
        if records:
            self._take_back(controller, records, self.suite)
        self._warned_no_assignment = False
        for notice in controller.check.notices:
            self._warn(notice, assignment.mission_id)
        _described["text"] = (
            f"measurement {self.vehicle_id}: mission {assignment.mission_id}, "
            f"{controller.planned_captures} captures ({assignment.trigger} trigger)"
        )
        _log.info(
            "assignment loaded",
            extra={
                "mission_id": assignment.mission_id,
                "captures": controller.planned_captures,
                "out": str(out),
            },
        )

    def _take_back(self, controller: MeasurementController, records: list[dict], suite: SensorSuite) -> None:
        """After a restart: render the captures decided and not rendered, deliver those not delivered."""
        mission_id = controller.assignment.mission_id
        delivered = self.journal.delivered(mission_id)
        rendered = redo = 0
        for record in records:
            seq = int(record["seq"])
            if seq in delivered:
                continue
            self._count(+1)
            order = controller.order_from_record(record)
            sidecar = suite.path_of(order, seq).with_suffix(".json")
            try:
                fields = json.loads(sidecar.read_text(encoding="utf-8"))
                measurement = Measurement.model_validate(
                    {k: v for k, v in fields.items() if k in Measurement.model_fields})
            except (OSError, ValueError):  # not rendered (or cut while written): render it again
                self._orders.put((order, seq, mission_id, suite))
                redo += 1
                continue
            self._outbox.put(measurement)
            rendered += 1
        _log.warning("assignment taken back after a restart",
                     extra={"mission_id": mission_id, "captures_decided": len(records),
                            "delivered": len(delivered), "to_deliver": rendered, "to_render": redo})

    def _handle(self, kind: str, message: object) -> None:
        if kind == "assignment":
            self._load(_expect(MeasurementAssignment, message, kind))
            return
        sample = _expect(_SAMPLE_MODELS.get(kind, CameraCapture), message, kind)
        if kind == "position":
            self._last_nav_wall = time.monotonic()
            if self._nav_lost:
                self._nav_lost = False
                self._reconcile.set()  # what was said meanwhile may not have reached this process
                self._warn(Notice("navigation_resumed", "position data is arriving again", sample.time_s))
        ctrl = self.controller
        if ctrl is None:
            if not self._warned_no_assignment and kind == "camera":
                self._warned_no_assignment = True
                self._warn(
                    Notice(
                        "no_assignment",
                        "an autopilot capture arrived before any measurement plan: ignored",
                        sample.time_s,
                    ),
                    None,
                )
            return
        if isinstance(sample, VehiclePosition):  # kind "position"
            step = ctrl.on_position(sample)
        elif isinstance(sample, VehicleAttitude):  # kind "attitude"
            step = ctrl.on_attitude(sample)
        else:
            image = (sample.camera_component, sample.image_index)
            with self._images_lock:
                known = image in self._images_seen
                jump = not known and not any((image[0], i) in self._images_seen
                                             for i in range(image[1] - 1, image[1]))
                self._images_seen.add(image)
            if known and kind == "camera_replay":
                return  # came live meanwhile
            if jump and len(self._images_seen) > 1:
                self._reconcile.set()  # the image before it was not heard
            if kind == "camera_replay":
                self.replayed += 1
            step = ctrl.on_camera(sample)
        for notice in step.notices:
            self._warn(notice)
        assert self.suite is not None
        mission_id = ctrl.assignment.mission_id
        component = sample.camera_component if isinstance(sample, CameraCapture) else None
        for order in step.orders:
            seq = self._next_seq
            self._next_seq += 1
            # kept before it is rendered: a capture decided is never decided again, even after a kill
            self.journal.note_capture(mission_id, ctrl.capture_record(order, seq, component))
            self._count(+1)
            self._orders.put((order, seq, mission_id, self.suite))

    def _watchdog(self) -> None:
        last = self._last_nav_wall
        if self.controller is None or last is None or self._nav_lost:
            return
        silent = time.monotonic() - last
        if silent > self.nav_timeout_s:
            self._nav_lost = True
            t = self.controller.filter.time_s
            self._warn(
                Notice(
                    "navigation_lost",
                    f"no position data for {silent:.1f} s (timeout "
                    f"{self.nav_timeout_s:g} s): captures wait for navigation",
                    t or 0.0,
                )
            )

    def _work(self) -> None:
        try:
            kept = self.journal.current()
            if kept is not None:  # started again after a stop or a kill: the flight goes on
                self._load(kept)
        except Exception:
            _log.exception("the kept assignment could not be taken back")
        while not self._stop.is_set():
            try:
                kind, message = self._inbox.get(timeout=0.2)
            except queue.Empty:
                kind, message = "", None
            try:
                if message is not None:
                    self._handle(kind, message)
                self._watchdog()
            except Exception as exc:  # bad input never stops the loop
                _log.exception("measurement controller failed on a %s message", kind or "watchdog")
                try:
                    self._warn(
                        Notice(
                            "invalid_assignment" if kind == "assignment" else "render_failed",
                            f"{kind or 'watchdog'}: {type(exc).__name__}: {exc}",
                            0.0,
                        )
                    )
                except Exception:
                    _log.exception("could not publish the warning")
            finally:
                if message is not None:
                    self._inbox.task_done()

    def _render(self) -> None:
        while True:
            item = self._orders.get()
            if item is None:
                self._orders.task_done()
                return
            order, seq, mission_id, suite = item
            try:
                measurement = suite.capture(order, mission_id, seq)
                self.bus.publish(keys.vehicle_measurements(self.vehicle_id), measurement)
                self.measurements += 1
                self._outbox.put(measurement)
            except Exception as exc:
                self._count(-1)  # never to be delivered: the recorder is not told to wait for it
                _log.exception("a simulated capture failed")
                try:
                    self._warn(
                        Notice(
                            "render_failed",
                            f"capture {order.slot.key}: {type(exc).__name__}: {exc}",
                            order.time_s,
                        ),
                        mission_id,
                    )
                except Exception:
                    _log.exception("could not publish the warning")
            finally:
                self._orders.task_done()

    def _reconciler(self) -> None:
        """Ask the drone interface for the flight's captures and pass on those this controller missed."""
        while not self._stop.is_set():
            asked = self._reconcile.wait(RECONCILE_S)
            self._reconcile.clear()
            ctrl = self.controller
            if self._stop.is_set() or ctrl is None or ctrl.assignment.trigger != "autopilot":
                continue
            if not asked and ctrl.finished:
                continue
            try:
                flight = self.bus.request(keys.vehicle_captures(self.vehicle_id), CapturesRequest(),
                                          FlightCaptures, timeout_s=5.0)
            except MdsError as exc:
                _log.info("flight captures not asked: %s", exc)
                continue
            if flight.mission_id not in (None, ctrl.assignment.mission_id):
                continue  # the vehicle flies another mission than the one assigned here
            with self._images_lock:
                missed = [c for c in flight.captures
                          if (c.camera_component, c.image_index) not in self._images_seen]
            for capture in sorted(missed, key=lambda c: (c.time_s, c.image_index)):
                self.offer("camera_replay", capture)
            if missed:
                _log.warning("autopilot captures not heard live, taken from the drone interface",
                             extra={"count": len(missed), "mission_id": ctrl.assignment.mission_id})

    def _count(self, change: int) -> None:
        with self._count_lock:
            self._undelivered = max(0, self._undelivered + change)

    def _deliver(self) -> None:
        """Hand each measurement to the flight recorder, in order, again and again until it answers."""
        key = keys.measurement_record(self.vehicle_id)
        while not self._stop.is_set():
            try:
                measurement = self._outbox.get(timeout=0.2)
            except queue.Empty:
                continue
            wait_s, failing = 0.2, False
            while not self._stop.is_set():
                delivery = MeasurementDelivery(measurement=measurement, pending=max(0, self._undelivered - 1))
                try:
                    receipt = self.bus.request(key, delivery, MeasurementReceipt, timeout_s=5.0)
                except MdsError as exc:
                    if not failing:
                        _log.warning("measurement not delivered to the flight recorder: trying again",
                                     extra={"seq": measurement.seq, "error": str(exc)})
                        failing = True
                    self._stop.wait(wait_s)
                    wait_s = min(5.0, wait_s * 2)
                    continue
                try:
                    self.journal.note_delivered(measurement.mission_id, measurement.seq)
                except OSError as exc:  # delivered all the same; a restart would deliver it once more
                    _log.error("delivery not kept", extra={"seq": measurement.seq, "error": str(exc)})
                self._count(-1)
                self.delivered += 1
                if failing:
                    _log.warning("the flight recorder has measurements again", extra={"seq": measurement.seq})
                if not receipt.recorded:
                    _log.warning("the flight recorder could not record a measurement",
                                 extra={"seq": measurement.seq, "detail": receipt.detail})
                break
            self._outbox.task_done()

    def drain(self, timeout_s: float = 10.0) -> bool:
        """Wait until every queued input and capture is processed (tests); False on timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self._inbox.unfinished_tasks == 0 and self._orders.unfinished_tasks == 0:
                return True
            time.sleep(0.02)
        return False

    def drain_deliveries(self, timeout_s: float = 10.0) -> bool:
        """Wait until every measurement is rendered and acknowledged by the recorder; False on timeout."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if self.drain(max(0.0, deadline - time.monotonic())) and self._outbox.unfinished_tasks == 0:
                return True
            time.sleep(0.02)
        return False

    def close(self) -> None:
        self._stop.set()
        self._reconcile.set()
        self._orders.put(None)
        for t in self._threads:
            t.join(10)


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Declare the controller's subscriptions and its assignment queryable for one vehicle."""
    args = ctx.args
    vehicle = getattr(args, "vehicle", None) or ctx.instance
    keys.validate_id(vehicle, "vehicle id")
    out = getattr(args, "out", None) or (ctx.settings.state_dir / "measurements")
    sensors = getattr(args, "sensors", None)
    node = MeasurementNode(
        ctx.bus,
        vehicle,
        out,
        carried_sensor_ids=[s.strip() for s in sensors.split(",") if s.strip()] if sensors else None,
        width_px=getattr(args, "width", 640),
        height_px=getattr(args, "height", 480),
        nav_timeout_s=getattr(args, "nav_timeout_s", 3.0),
        camera_components=ctx.settings.measurement.mavlink_cameras.get(vehicle) is not None,
    )
    _described["text"] = f"measurement {vehicle}: waiting for an assignment"
    bus = ctx.bus
    camera = None
    camera_url = ctx.settings.measurement.mavlink_cameras.get(vehicle)
    if camera_url is not None:  # the autopilot has no camera: this computer is its camera components
        from services.measurement.mavlink_camera import MavlinkCamera
        from shared.mavlink.camera import CAMERA_COMPONENTS

        camera = MavlinkCamera(camera_url, CAMERA_COMPONENTS[: ctx.settings.measurement.camera_components])
        _log.info("acting as camera components %s of vehicle %s on %s", list(camera.core.cameras), vehicle,
                  camera_url)

    class _NodeHandle:
        def close(self) -> None:
            if camera is not None:
                camera.close()
            node.close()

    return [
        _NodeHandle(),
        bus.subscribe(
            keys.vehicle_measurement_plan(vehicle),
            MeasurementAssignment,
            lambda _k, m: node.offer("assignment", m),
        ),
        bus.subscribe(
            keys.vehicle_telemetry(vehicle, "position"),
            VehiclePosition,
            lambda _k, m: node.offer("position", m),
        ),
        bus.subscribe(
            keys.vehicle_telemetry(vehicle, "attitude"),
            VehicleAttitude,
            lambda _k, m: node.offer("attitude", m),
        ),
        bus.subscribe(
            keys.vehicle_telemetry(vehicle, "camera"), CameraCapture, lambda _k, m: node.offer("camera", m)
        ),
        bus.serve(keys.measurement_assign(vehicle), MeasurementAssignment, node.serve_assignment),
    ]


def describe() -> str:
    """One line for the trace: the vehicle and its assignment."""
    return _described["text"]
