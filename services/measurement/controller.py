"""Onboard measurement controller: decides when each planned capture is taken, each exactly once.

Two trigger paths (``MeasurementAssignment.trigger``, paper 3.5):

``controller`` (DJI/NUC)
    On every filtered navigation update the controller looks for an inspection waypoint whose
    conditions hold: within ``acceptance_radius_m`` of it, yaw within ``yaw_tolerance_deg`` of its yaw,
    and speed below ``steady_speed_m_s``. That waypoint becomes *active* and its arrival time is noted;
    each planned capture (sensor action ``a``, capture ``k``) is due at
    ``arrival + a.start_offset_s + k * a.period_s`` and fires on the first update at or after that time
    at which the conditions still hold. Leaving the waypoint suspends its remaining captures; they fire
    late if the vehicle comes back. A capture that fired is never fired again.

``autopilot`` (Bebop)
    The autopilot's camera items fire; each ``CameraCapture`` is matched to the first pending
    inspection waypoint within ``acceptance_radius_m`` plus three GPS sigmas, in flight order from the
    last matched one (the autopilot takes a waypoint's captures before flying on; close waypoints lie
    within the estimate's error of each other, so the nearest would often be the next one), and fills its
    next pending capture slot. When image numbers jump (images taken and not heard: this process or the
    bus was down, a report lost), the slots of the images in between are held for them. A capture
    older than the last matched one (asked for again, heard only later) was taken between the captures
    matched just before and just after it in time, so it goes to the first close waypoint between theirs
    with a held slot, else a free one (the nearest if there is none). Its image index is remembered, so a
    repeated report is a ``duplicate_capture``; a capture that fits no pending slot is an
    ``unplanned_capture``. Captures are attributed to the plan's sensors in plan order (by due offset, then
    action order), whichever camera component took them, unless the controller knows which sensor each
    component is (``camera_sensors``: this computer is the autopilot's camera components): then a photo
    fills only its own sensor's slots, and its camera's unheard images are held from that camera's own last
    match.

Waypoint states (per inspection waypoint with measurements)::

    pending --conditions hold--> active --all captures fired--> complete
                 ^                  |
                 +---conditions lost (remaining captures suspended)

Bad input never raises out of the ``on_*`` methods: it becomes a :class:`Notice` (warning code and
sentence) in the returned :class:`Step`.
"""

from __future__ import annotations

import bisect
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from services.calculation.planner import mission_frame
from services.measurement.navigation import FilterConfig, NavEvent, NavigationFilter, NavSolution
from shared.geodesy import as_xyz, wrap_deg_180
from shared.messages.measurement import sampling_point_id
from shared.messages.plan import SamplingTarget, Waypoint
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import CameraCapture, MeasurementAssignment, VehicleAttitude

__all__ = [
    "SIMULATED_KINDS",
    "AssignmentCheck",
    "CaptureOrder",
    "MeasurementController",
    "Notice",
    "Slot",
    "Step",
    "WaypointProgress",
    "check_assignment",
]

FloatArray = NDArray[np.float64]
Notice = NavEvent
"""A warning for the bus: ``code`` (see :data:`shared.messages.measurement.WARNING_CODES`), ``detail``,
``time_s``."""

SIMULATED_KINDS = ("optical", "thermal", "video")
"""Sensor kinds the simulated sensors can produce."""


@dataclass(frozen=True)
class Slot:
    """One planned capture: sensor action ``process_id`` of ``sensor_id`` at a waypoint, capture ``k``."""

    waypoint_index: int
    sensor_id: str
    sensor_kind: str
    process_id: str
    capture_index: int
    offset_s: float
    action_order: int

    @property
    def key(self) -> tuple[int, str, str, int]:
        return (self.waypoint_index, self.sensor_id, self.process_id, self.capture_index)


@dataclass(frozen=True)
class AssignmentCheck:
    """What the controller will do with an assignment: its capture slots and what it drops, and why."""

    slots: tuple[Slot, ...]
    unsupported_sensor_ids: tuple[str, ...]
    notices: tuple[Notice, ...]

    @property
    def ok(self) -> bool:
        return not self.notices


def check_assignment(
    assignment: MeasurementAssignment, carried_sensor_ids: Iterable[str] | None = None
) -> AssignmentCheck:
    """Expand an assignment into capture slots, dropping actions the vehicle cannot perform.

    ``carried_sensor_ids``: the sensors aboard (default: the mission's vehicle sensors). An action of
    a sensor not carried, or of a kind the simulation cannot produce (lidar, other), is dropped with an
    ``unknown_sensor`` notice; an item whose waypoint is not an inspection waypoint of the flight plan
    is dropped with an ``invalid_assignment`` notice.
    """
    specs = {s.id: s for s in assignment.mission.vehicle.sensors}
    carried = set(carried_sensor_ids) if carried_sensor_ids is not None else set(specs)
    waypoints = assignment.flight_plan.waypoints
    notices: list[Notice] = []
    unsupported: set[str] = set()
    slots: list[Slot] = []
    for item in assignment.measurement_plan.items:
        wi = item.waypoint_index
        if wi >= len(waypoints) or waypoints[wi].index != wi:
            notices.append(
                Notice(
                    "invalid_assignment",
                    f"measurement plan item for waypoint {wi}: the flight plan "
                    f"has {len(waypoints)} waypoints; item dropped",
                    0.0,
                )
            )
            continue
        for order, action in enumerate(item.actions):
            spec = specs.get(action.sensor_id)
            kind = spec.kind if spec is not None else None
            if action.sensor_id not in carried or kind not in SIMULATED_KINDS:
                if action.sensor_id not in unsupported:
                    why = (
                        "the vehicle does not carry it"
                        if action.sensor_id not in carried or spec is None
                        else f"its kind {kind!r} cannot be simulated"
                    )
                    notices.append(
                        Notice(
                            "unknown_sensor",
                            f"sensor {action.sensor_id!r} is in the plan but "
                            f"{why} (carried: {', '.join(sorted(carried)) or 'none'}); "
                            "its captures are dropped",
                            0.0,
                        )
                    )
                unsupported.add(action.sensor_id)
                continue
            for k in range(action.captures):
                slots.append(
                    Slot(
                        wi,
                        action.sensor_id,
                        str(kind),
                        action.process_id,
                        k,
                        action.start_offset_s + k * action.period_s,
                        order,
                    )
                )
    slots.sort(key=lambda s: (s.waypoint_index, s.offset_s, s.action_order, s.capture_index))
    return AssignmentCheck(tuple(slots), tuple(sorted(unsupported)), tuple(notices))


@dataclass(frozen=True)
class CaptureOrder:
    """A capture to take now: which slot, when (vehicle time) and the camera pose (ENU m, deg)."""

    slot: Slot
    trigger: str
    time_s: float
    position_enu_m: tuple[float, float, float]
    position_std_m: float | None
    yaw_deg: float
    tilt_deg: float
    roll_deg: float | None
    pitch_deg: float | None
    planned_targets: tuple[SamplingTarget, ...]
    image_index: int | None = None

    @property
    def planned_point_ids(self) -> tuple[str, ...]:
        return tuple(sampling_point_id(t) for t in self.planned_targets)


@dataclass
class Step:
    """What one input produced: captures to take and warnings to publish."""

    orders: list[CaptureOrder] = field(default_factory=list)
    notices: list[Notice] = field(default_factory=list)


@dataclass
class WaypointProgress:
    """What the controller saw of one inspection waypoint (for the coverage report)."""

    closest_m: float | None = None
    within_radius: bool = False
    yaw_coherent: bool = False
    steady: bool = False
    arrival_s: float | None = None


class MeasurementController:
    """The controller of one assignment (see the module docstring)."""

    def __init__(
        self,
        assignment: MeasurementAssignment,
        *,
        carried_sensor_ids: Iterable[str] | None = None,
        filter_config: FilterConfig | None = None,
        camera_sensors: Mapping[int, str] | None = None,
    ) -> None:
        """``camera_sensors``: camera component -> the sensor it is, where a capture's component says which
        camera took it (the onboard computer acting as the autopilot's camera components); without it a
        capture may fill any sensor's slot (a vehicle with one camera component for all its sensors)."""
        self.assignment = assignment
        self.camera_sensors = dict(camera_sensors or {})
        self.check = check_assignment(assignment, carried_sensor_ids)
        self.frame = mission_frame(assignment.mission)
        self.filter = NavigationFilter(self.frame, filter_config)
        self._waypoints: dict[int, Waypoint] = {w.index: w for w in assignment.flight_plan.waypoints}
        self._slots: dict[int, list[Slot]] = {}
        for s in self.check.slots:
            self._slots.setdefault(s.waypoint_index, []).append(s)
        self.indices = np.array(sorted(self._slots), dtype=np.int64)
        self._positions = np.array([self._waypoints[int(i)].position_enu_m for i in self.indices]).reshape(
            -1, 3
        )
        self._yaws = np.array([self._waypoints[int(i)].yaw_deg for i in self.indices])
        self.done: set[tuple[int, str, str, int]] = set()
        self.progress: dict[int, WaypointProgress] = {int(i): WaypointProgress() for i in self.indices}
        self.active: int | None = None
        self._cursor = 0
        self._last_capture_s = -math.inf
        self._matched: list[tuple[float, int]] = []  # (time, waypoint position in indices), time order
        self._last_image: dict[int, int] = {}  # camera component -> highest image index matched
        # camera component -> position (in indices) of its latest match
        self._camera_cursor: dict[int, int] = {}
        self._held_slots: set[tuple[int, str, str, int]] = set()  # kept for captures taken, not yet heard
        self._images: set[tuple[int, int]] = set()

    # ---------------------------------------------------------------------------------- queries

    @property
    def planned_captures(self) -> int:
        return len(self.check.slots)

    def pending(self, waypoint_index: int) -> list[Slot]:
        return [s for s in self._slots.get(waypoint_index, ()) if s.key not in self.done]

    @property
    def finished(self) -> bool:
        return len(self.done) == len(self.check.slots)

    def targets(self, waypoint_index: int, process_id: str) -> tuple[SamplingTarget, ...]:
        return tuple(t for t in self._waypoints[waypoint_index].targets if t.process_id == process_id)

    # ----------------------------------------------------------------------------------- inputs

    def on_attitude(self, sample: VehicleAttitude) -> Step:
        return Step(notices=list(self.filter.update_attitude(sample)))

    def on_position(self, sample: VehiclePosition) -> Step:
        step = Step(notices=list(self.filter.update_position(sample)))
        if any(n.code == "time_backwards" for n in step.notices):
            return step
        solution = self.filter.solution
        if solution is None or len(self.indices) == 0:
            return step
        ok = self._conditions(solution)
        if self.assignment.trigger == "controller":
            step.orders += self._trigger(solution, ok)
        return step

    def _conditions(self, sol: NavSolution) -> NDArray[np.bool_]:
        """Per inspection waypoint: do the trigger conditions hold now? Updates the progress record."""
        a = self.assignment
        dist = np.linalg.norm(self._positions - sol.position_enu_m, axis=1)
        within = dist <= a.acceptance_radius_m
        if sol.yaw_deg is None:
            yaw_ok = np.zeros(len(dist), dtype=bool)
        else:
            yaw_ok = np.abs(wrap_deg_180(sol.yaw_deg - self._yaws)) <= a.yaw_tolerance_deg
        steady = sol.speed_m_s <= a.steady_speed_m_s
        for k in np.flatnonzero(within | (dist < 50.0)):
            p = self.progress[int(self.indices[k])]
            d = float(dist[k])
            p.closest_m = d if p.closest_m is None else min(p.closest_m, d)
            if within[k]:
                p.within_radius = True
                p.yaw_coherent |= bool(yaw_ok[k])
                p.steady |= bool(yaw_ok[k] and steady)
        return within & yaw_ok & steady

    def _trigger(self, sol: NavSolution, ok: NDArray[np.bool_]) -> list[CaptureOrder]:
        by_index = {int(i): k for k, i in enumerate(self.indices)}
        if self.active is not None and not ok[by_index[self.active]]:
            self.active = None  # suspended: it stays pending
        if self.active is None:
            candidates = [k for k in np.flatnonzero(ok) if self.pending(int(self.indices[k]))]
            if not candidates:
                return []
            dist = np.linalg.norm(self._positions[candidates] - sol.position_enu_m, axis=1)
            self.active = int(self.indices[candidates[int(np.argmin(dist))]])
            progress = self.progress[self.active]
            if progress.arrival_s is None:
                progress.arrival_s = sol.time_s
        wi = self.active
        arrival = self.progress[wi].arrival_s
        assert arrival is not None
        orders = []
        for slot in self.pending(wi):
            if sol.time_s + 1e-9 >= arrival + slot.offset_s:
                orders.append(
                    self._order(
                        slot, "controller", sol.time_s, as_xyz(sol.position_enu_m), sol, None
                    )
                )
        if not self.pending(wi):
            self.active = None
        return orders

    def _order(
        self,
        slot: Slot,
        trigger: str,
        time_s: float,
        position: tuple[float, float, float],
        sol: NavSolution | None,
        image_index: int | None,
    ) -> CaptureOrder:
        self.done.add(slot.key)
        wp = self._waypoints[slot.waypoint_index]
        yaw = sol.yaw_deg if sol is not None and sol.yaw_deg is not None else wp.yaw_deg
        return CaptureOrder(
            slot=slot,
            trigger=trigger,
            time_s=time_s,
            position_enu_m=position,
            position_std_m=sol.horizontal_std_m if sol is not None else None,
            yaw_deg=float(yaw),
            tilt_deg=wp.tilt_deg,
            roll_deg=sol.roll_deg if sol is not None else None,
            pitch_deg=sol.pitch_deg if sol is not None else None,
            planned_targets=self.targets(slot.waypoint_index, slot.process_id),
            image_index=image_index,
        )

    def on_camera(self, capture: CameraCapture) -> Step:
        """An autopilot capture (Bebop path): match it to a pending slot, or say why not."""
        step = Step()
        t = capture.time_s
        key = (capture.camera_component, capture.image_index)
        if self.assignment.trigger != "autopilot":
            step.notices.append(
                Notice(
                    "unplanned_capture",
                    f"autopilot image {capture.image_index} arrived, but "
                    "this mission's captures are triggered by the controller: ignored",
                    t,
                )
            )
            return step
        if key in self._images:
            step.notices.append(
                Notice(
                    "duplicate_capture",
                    f"autopilot image {capture.image_index} of camera "
                    f"{capture.camera_component} was recorded already: ignored",
                    t,
                )
            )
            return step
        if not capture.success:
            self._images.add(key)
            step.notices.append(
                Notice("capture_failed", f"the autopilot reports image {capture.image_index} failed", t)
            )
            return step
        pos = self.frame.geodetic_to_enu(
            [capture.latitude_deg, capture.longitude_deg, capture.altitude_amsl_m]
        )
        radius = self.assignment.acceptance_radius_m + 3.0 * self.filter.config.gps_horizontal_std_m
        dist = np.linalg.norm(self._positions - pos, axis=1) if len(self.indices) else np.zeros(0)
        close = dist <= radius
        order = np.arange(len(self.indices))
        sensor = self.camera_sensors.get(capture.camera_component)  # None: any sensor's slot
        slot = None
        last = self._last_image.get(capture.camera_component)
        if t >= self._last_capture_s:
            # in flight order: the first close waypoint from the cursor on with a free slot, not the
            # nearest (close waypoints lie within the estimate's error of each other); when images before
            # this one were taken and not heard (yet), their slots are held for them first
            unheard = capture.image_index - last - 1 if last is not None else 0
            # a camera of its own sensor took the unheard ones after its own latest match, not after the
            # other cameras' (they move the cursor on meanwhile)
            since = (self._camera_cursor.get(capture.camera_component, 0) if sensor is not None
                     else self._cursor)
            target = self._hold(unheard, sensor, since) if unheard > 0 else None
            free = self._has(self._free, sensor)
            if target is not None and close[target] and free[target]:
                k = target
            else:
                ahead = np.flatnonzero(free & close & (order >= self._cursor))
                anywhere = np.flatnonzero(free & close)  # behind the cursor: the nearest
                k = (int(ahead[0]) if len(ahead) else
                     int(anywhere[np.argmin(dist[anywhere])]) if len(anywhere) else -1)
            if k >= 0:
                slot = self._free(int(self.indices[k]), sensor)[0]
        else:
            # a late capture (asked for again, or heard only after later ones): taken between the captures
            # matched just before and just after it in time, so at a waypoint between theirs: a held slot
            # first, else a free one; else the nearest waypoint with a free slot
            free, held = self._has(self._free, sensor), self._has(self._held, sensor)
            at = bisect.bisect_left(self._matched, (t, -1))
            low = self._matched[at - 1][1] if at > 0 else 0
            high = self._matched[at][1] if at < len(self._matched) else len(self.indices) - 1
            between = close & (order >= low) & (order <= high)
            for mask, pick in ((between & held, self._held), (between & free, self._free)):
                found = np.flatnonzero(mask)
                if len(found):
                    k = int(found[0])
                    slot = pick(int(self.indices[k]), sensor)[0]
                    break
            else:
                found = np.flatnonzero(close & (free | held))
                if len(found):
                    k = int(found[np.argmin(dist[found])])
                    wi = int(self.indices[k])
                    slot = (self._free(wi, sensor) or self._held(wi, sensor))[0]
        if slot is None:
            self._images.add(key)
            step.notices.append(
                Notice(
                    "unplanned_capture",
                    f"autopilot image {capture.image_index} at "
                    f"{np.round(pos, 1).tolist()} m ENU is within {radius:.1f} m of no waypoint "
                    "with a pending capture: not recorded",
                    t,
                )
            )
            return step
        self._held_slots.discard(slot.key)
        self._cursor = max(self._cursor, k)  # a late capture never pulls the cursor back
        cam = capture.camera_component
        self._camera_cursor[cam] = max(self._camera_cursor.get(cam, 0), k)
        self._last_capture_s = max(self._last_capture_s, t)
        self._last_image[cam] = max(capture.image_index, last if last is not None else -1)
        bisect.insort(self._matched, (t, k))
        self._images.add(key)
        sol = self.filter.solution
        step.orders.append(
            self._order(slot, "autopilot", t, as_xyz(pos), sol, capture.image_index)
        )
        return step

    def _free(self, waypoint_index: int, sensor: str | None = None) -> list[Slot]:
        """Pending slots of a waypoint (of ``sensor``, or any) not held for captures not heard yet."""
        return [s for s in self.pending(waypoint_index)
                if s.key not in self._held_slots and sensor in (None, s.sensor_id)]

    def _held(self, waypoint_index: int, sensor: str | None = None) -> list[Slot]:
        return [s for s in self.pending(waypoint_index)
                if s.key in self._held_slots and sensor in (None, s.sensor_id)]

    def _has(self, slots: Callable[[int, str | None], list[Slot]], sensor: str | None) -> np.ndarray:
        """Per waypoint (in ``indices`` order): whether it has such a slot."""
        return np.array([bool(slots(int(i), sensor)) for i in self.indices], dtype=bool)

    def _hold(self, unheard: int, sensor: str | None, since: int) -> int | None:
        """Hold the next ``unheard`` free slots (of ``sensor``, or any) from position ``since`` (in
        ``indices``) on for captures taken and not heard yet; the position of the waypoint of the free slot
        after them, or None."""
        remaining = unheard
        for k in range(since, len(self.indices)):
            for slot in self._free(int(self.indices[k]), sensor):
                if remaining == 0:
                    return k
                self._held_slots.add(slot.key)
                remaining -= 1
        return None

    # ---------------------------------------------------------------------------- the journal

    @staticmethod
    def capture_record(order: CaptureOrder, seq: int, camera_component: int | None = None) -> dict[str, Any]:
        """A decided capture as the journal keeps it (:meth:`restore` and :meth:`order_from_record`)."""
        slot = order.slot
        return {
            "seq": seq, "slot": [slot.waypoint_index, slot.sensor_id, slot.process_id, slot.capture_index],
            "trigger": order.trigger, "time_s": order.time_s, "position_enu_m": list(order.position_enu_m),
            "position_std_m": order.position_std_m, "yaw_deg": order.yaw_deg, "tilt_deg": order.tilt_deg,
            "roll_deg": order.roll_deg, "pitch_deg": order.pitch_deg, "image_index": order.image_index,
            "camera_component": camera_component,
        }

    def _slot_of(self, record: dict[str, Any]) -> Slot:
        wi, sensor, process, k = record["slot"]
        for slot in self._slots.get(int(wi), ()):
            if slot.key == (int(wi), sensor, process, int(k)):
                return slot
        raise ValueError(f"capture {record.get('seq')}: slot {record['slot']} is not in this assignment")

    def order_from_record(self, record: dict[str, Any]) -> CaptureOrder:
        """The capture a journal record describes, to render it again."""
        slot = self._slot_of(record)
        x, y, z = record["position_enu_m"]
        return CaptureOrder(
            slot=slot, trigger=record["trigger"], time_s=float(record["time_s"]), position_enu_m=(x, y, z),
            position_std_m=record["position_std_m"], yaw_deg=float(record["yaw_deg"]),
            tilt_deg=float(record["tilt_deg"]), roll_deg=record["roll_deg"], pitch_deg=record["pitch_deg"],
            planned_targets=self.targets(slot.waypoint_index, slot.process_id),
            image_index=record["image_index"],
        )

    def restore(self, records: Iterable[dict[str, Any]]) -> None:
        """Take back the captures decided before a restart: their slots done, their autopilot images
        known (a repeated report is a duplicate), the match cursor where it was."""
        position = {int(i): k for k, i in enumerate(self.indices)}
        for record in records:
            slot = self._slot_of(record)
            self.done.add(slot.key)
            if record.get("image_index") is not None and record.get("camera_component") is not None:
                self._images.add((int(record["camera_component"]), int(record["image_index"])))
            if record["trigger"] == "autopilot":
                self._cursor = max(self._cursor, position[slot.waypoint_index])
                self._last_capture_s = max(self._last_capture_s, float(record["time_s"]))
                bisect.insort(self._matched, (float(record["time_s"]), position[slot.waypoint_index]))
                if record.get("image_index") is not None and record.get("camera_component") is not None:
                    component = int(record["camera_component"])
                    self._last_image[component] = max(self._last_image.get(component, -1),
                                                      int(record["image_index"]))
                    self._camera_cursor[component] = max(self._camera_cursor.get(component, 0),
                                                         position[slot.waypoint_index])
            progress = self.progress[slot.waypoint_index]
            progress.within_radius = progress.yaw_coherent = progress.steady = True
            if progress.arrival_s is None:
                progress.arrival_s = float(record["time_s"])

    def progress_of(self, indices: Sequence[int]) -> list[WaypointProgress]:
        return [self.progress.get(int(i), WaypointProgress()) for i in indices]
