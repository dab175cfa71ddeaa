"""Mission -> flight plan and measurement plan: the calculation's one entry point, :func:`plan_mission`.

Phases (each reported through ``progress(stage, fraction)``): project and validate the geometry;
sample every sub-figure of every measurement process; place waypoints by the inspection's strategy;
test visibility and safety of all candidates at once; merge waypoints shared by several processes;
order each partial plan by its pattern, join the partial plans between take-off and landing, test the
legs and detour the colliding ones over, beside or round their obstacles; build the messages.

``visit_order: shortest`` weighs, per inspection, the candidate orders of
:func:`ordering.candidate_orders` (from the pattern, from a nearest-neighbour tour with 2-opt and from
OR-Tools' routing solver, each polished by 2-opt and Or-opt, all blind to obstacles) as each would be
flown, detoured, and keeps the shortest (the pattern on a tie); the whole flight takes them only if,
joined and detoured, it is shorter than the
pattern's: the shortest plan never has more colliding legs than the pattern's, nor a greater length.

No-fly volumes are fenced: the MAVLink translation uploads each footprint as an exclusion polygon, and
a fence polygon has no floor or ceiling, so the vehicle holds the moment it crosses a footprint at any
height. The plan therefore treats every no-fly volume as a column over its footprint
(:class:`~services.calculation.colliders.ColumnCollider`): waypoints over or beside it (within the safety
margin) are unattainable, legs may not cross it, and a leg that would is routed round the footprint's
convex hull (:mod:`~services.calculation.routing`) with via waypoints; take-off or landing inside a
footprint is refused. The volume's floor and ceiling still bound what it hides from the sensors.
"""

from __future__ import annotations

import gc
import math
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.calculation.colliders import Collider, ColumnCollider
from services.calculation.geometry import polygon_is_simple, polygon_sdf_2d
from services.calculation.ordering import candidate_orders, join_paths, path_length, pattern_order
from services.calculation.routing import convex_hull_2d, inflate_convex, plan_shadow, route_around
from services.calculation.sampling import SampleSet
from services.calculation.shapes import SamplingSteps, ShapeGeometry, build_geometry
from services.calculation.strategies import apply_strategy
from services.calculation.visibility import WaypointChecks, check_waypoints, trace_segments
from shared.errors import InputError
from shared.geodesy import LocalFrame, wrap_deg_360
from shared.messages import mission as m
from shared.messages import plan as p

__all__ = ["MAX_WAYPOINTS", "PlanResult", "Progress", "mission_frame", "plan_mission"]

FloatArray = NDArray[np.float64]
Progress = Callable[[str, float], None]


MAX_WAYPOINTS = 20_000
"""Inspection waypoints (samples, before any is rejected) a mission may have: a day of hover-and-capture
at 5 s each, 1.5 times bench/calc.py's synthetic site, and about what PX4 SITL's 65,534 mission items
hold. A sampling that asks for more is refused before the waypoints are solved; the prediction of such a
mission takes minutes (the calculation service's CPU budget bounds it, ``calculation.cpu_budget_s``)."""


@dataclass(frozen=True)
class PlanResult:
    """Both plans of a mission and the warnings for its author; unpacks as ``flight, measurement``."""

    flight_plan: p.FlightPlan
    measurement_plan: p.MeasurementPlan
    warnings: tuple[str, ...]

    def __iter__(self) -> Iterator[p.FlightPlan | p.MeasurementPlan]:
        yield self.flight_plan
        yield self.measurement_plan


def mission_frame(mission: m.MissionSpec) -> LocalFrame:
    """The mission's local ENU frame: stereographic at take-off, ``up`` = height above take-off."""
    t = mission.takeoff
    return LocalFrame(t.latitude_deg, t.longitude_deg, t.altitude_amsl_m)


def _projector(frame: LocalFrame) -> Callable[[Sequence[m.LatLon]], FloatArray]:
    def to_enu(points: Sequence[m.LatLon]) -> FloatArray:
        rows = np.array(
            [
                [
                    q.latitude_deg,
                    q.longitude_deg,
                    frame.altitude_m + getattr(q, "height_above_takeoff_m", 0.0),
                ]
                for q in points
            ],
            dtype=float,
        )
        return frame.geodetic_to_enu(rows)

    return to_enu


@dataclass(frozen=True, eq=False)
class _Batch:
    """Candidates of one sample set."""

    inspection: int
    process: int
    samples: SampleSet
    offset: int  # first global candidate index


def _captures(process: m.MeasurementProcess) -> int:
    return max(1, math.ceil(process.measurement_duration_s / process.measurement_period_s - 1e-9))


def plan_mission(mission: m.MissionSpec, *, progress: Progress | None = None) -> PlanResult:
    """Calculate the flight plan and the measurement plan of a mission.

    Parameters
    ----------
    mission : the validated mission specification.
    progress : optional ``callback(stage, fraction)`` with fraction in ``[0, 1]``.

    Returns
    -------
    PlanResult
        The two plans and the author's warnings (rejected samples by reason, colliding legs).

    Raises
    ------
    InputError
        Invalid geometry or an ambiguous strategy, naming the field; nothing is computed further.
    """
    report = progress or (lambda stage, fraction: None)
    report("geometry", 0.0)
    frame = mission_frame(mission)
    to_enu = _projector(frame)
    vehicle = mission.vehicle
    sensors = {s.id: s for s in vehicle.sensors}

    geometries: list[ShapeGeometry] = []
    colliders: list[Collider] = []
    for i, insp in enumerate(mission.inspections):
        g = build_geometry(insp.shape, to_enu, f"inspections[{i}].shape")
        if not g.normals_defined and not isinstance(insp.strategy, m.ConstantTiltYawStrategy):
            raise InputError(
                f"inspections[{i}].strategy: {insp.strategy.kind} is ambiguous for a {insp.shape.kind}"
                " (it has no outward normal); use constant_tilt_yaw"
            )
        geometries.append(g)
        colliders.append(g.collider(insp.id))
    for j, obstacle in enumerate(mission.obstacles):
        colliders.append(
            build_geometry(obstacle.shape, to_enu, f"obstacles[{j}].shape").collider(obstacle.id)
        )
    landing = to_enu([mission.landing])[0]
    for j, volume in enumerate(mission.no_fly_volumes):
        foot = to_enu(volume.footprint)
        if not polygon_is_simple(foot[:, :2]):
            raise InputError(f"no_fly_volumes[{j}].footprint: the polygon is self-intersecting")
        hull = convex_hull_2d(foot[:, :2])
        if len(hull) < 3 or _area(hull) < 0.01:
            raise InputError(
                f"no_fly_volumes[{j}].footprint: the polygon has no area (collinear vertices, under 0.01 m^2)"
            )
        for name, point in (("takeoff", np.zeros(3)), ("landing", landing)):
            if polygon_sdf_2d(point[None, :2], foot[:, :2])[0] <= 0.0:
                raise InputError(
                    f"{name}: lies within the footprint of no_fly_volumes[{j}] ({volume.id}), which the"
                    " geofence excludes at every height"
                )
        colliders.append(ColumnCollider.build(volume.id, foot, volume.floor_m, volume.ceiling_m))
    # what hides a sampling point: no-fly volumes between their floor and ceiling, index for index
    sight = [c.finite() if isinstance(c, ColumnCollider) else c for c in colliders]

    # ---------------------------------------------------------------- sampling and strategies
    report("sampling", 0.1)
    batches: list[_Batch] = []
    cols: dict[str, list[FloatArray]] = {
        k: [] for k in ("pos", "smp", "nrm", "yaw", "tilt", "own", "dmin", "tmin", "tmax", "std")
    }
    failures: list[NDArray[np.object_]] = []
    offset = 0
    for i, insp in enumerate(mission.inspections):
        g = geometries[i]
        for k, process in enumerate(insp.processes):
            sensor = sensors[process.sensor_id]
            steps = SamplingSteps(
                _linear_spacing(process, sensor, insp.standoff.med_m, f"inspections[{i}].processes[{k}]"),
                math.radians(process.angular_sampling_distance_deg)
                if process.angular_sampling_distance_deg
                else None,
                f"inspections[{i}].processes[{k}]",
            )
            for sub in process.subfigures or (type(insp.shape).SUBFIGURES[0],):
                for ss in g.samples(sub, steps):
                    if offset + len(ss) > MAX_WAYPOINTS:
                        raise InputError(
                            f"inspections[{i}].processes[{k}]: the mission's sampling comes to "
                            f"{offset + len(ss):,} inspection waypoints by its {sub} (at most "
                            f"{MAX_WAYPOINTS:,} a mission): give larger sampling distances, or split it "
                            "into missions")
                    band = (insp.standoff.min_m, insp.standoff.max_m)
                    res = apply_strategy(ss, insp.strategy, insp.standoff.med_m, band)
                    n = len(ss)
                    batches.append(_Batch(i, k, ss, offset))
                    offset += n
                    cols["pos"].append(res.positions_enu_m)
                    assert res.standoff_m is not None  # every geometry gives its sub-figures' distance
                    cols["std"].append(res.standoff_m)
                    cols["smp"].append(ss.points_enu_m)
                    cols["nrm"].append(
                        ss.normals_enu if ss.normals_enu is not None else np.full((n, 3), np.nan)
                    )
                    cols["yaw"].append(res.yaw_deg)
                    cols["tilt"].append(res.tilt_deg)
                    cols["own"].append(np.full(n, i))
                    cols["dmin"].append(np.full(n, insp.standoff.min_m))
                    cols["tmin"].append(np.full(n, sensor.tilt_min_deg))
                    cols["tmax"].append(np.full(n, sensor.tilt_max_deg))
                    failures.append(res.failure)
        report("sampling", 0.1 + 0.3 * (i + 1) / len(mission.inspections))
    pos, smp, nrm = (np.vstack(cols[c]) for c in ("pos", "smp", "nrm"))
    yaw, tilt, dmin, tmin, tmax, std = (
        np.concatenate(cols[c]) for c in ("yaw", "tilt", "dmin", "tmin", "tmax", "std")
    )
    own = np.concatenate(cols["own"]).astype(np.intp)
    failure = np.concatenate(failures)
    n_all = len(pos)

    # --------------------------------------------------------------------- visibility
    report("visibility", 0.4)
    solved = np.isfinite(pos[:, 0])
    convex = np.array([g.convex for g in geometries])
    idx = np.flatnonzero(solved)
    reasons_solved = check_waypoints(
        WaypointChecks(
            pos[idx],
            smp[idx],
            nrm[idx],
            tilt[idx],
            own[idx],
            convex[own[idx]],
            dmin[idx],
            tmin[idx],
            tmax[idx],
        ),
        colliders,
        safety_margin_m=vehicle.safety_margin_m,
        min_height_m=vehicle.min_height_above_takeoff_m,
        max_upward_tilt_deg=vehicle.max_upward_tilt_deg,
        sight_colliders=sight,
    )
    reasons: list[list[tuple[str, str, str | None]]] = [[] for _ in range(n_all)]
    for k in np.flatnonzero(~solved).tolist():
        code, detail = failure[k]
        reasons[k].append((code, detail, None))
    for j, r in zip(idx.tolist(), reasons_solved, strict=True):
        reasons[j] = r
    accepted = np.array([not r for r in reasons], dtype=bool)

    # ------------------------------------------------------------------------- ordering
    report("ordering", 0.6)
    margin = vehicle.safety_margin_m
    pattern: list[NDArray[np.intp]] = []
    for b in batches:
        keep = accepted[b.offset : b.offset + len(b.samples)]
        local = pattern_order(b.samples.runs, keep)
        if len(local):
            pattern.append(b.offset + local)
    # merge waypoints shared by several processes (same position, yaw and tilt): one stop, all sensors;
    # the lowest candidate index leads
    keys = np.column_stack(
        [np.rint(pos * 1000.0), np.rint(np.nan_to_num(yaw) * 100.0), np.rint(np.nan_to_num(tilt) * 100.0)]
    )
    leader = np.arange(n_all)
    kept = np.flatnonzero(accepted)
    if len(kept):
        _, first_at, key_of = np.unique(keys[kept], axis=0, return_index=True, return_inverse=True)
        leader[kept] = kept[first_at[key_of.ravel()]]  # first in ascending order: the lowest index
    members: dict[int, list[int]] = {}
    for c in np.flatnonzero(accepted):
        members.setdefault(int(leader[c]), []).append(int(c))

    takeoff = np.zeros(3)
    min_h = vehicle.min_height_above_takeoff_m

    def flight_rows(paths: list[NDArray[np.intp]]) -> list[tuple[FloatArray, float, float, str, int, int]]:
        """Take-off, climb, the joined partial plans, descent, landing: (position, yaw, tilt, role,
        candidate or -1, path number or -1)."""
        paths = [q for q in (path[leader[path] == path] for path in paths) if len(q)]
        order = join_paths(takeoff, [pos[q] for q in paths], landing)
        sequence: list[tuple[int, int]] = []  # (candidate, path number) in visit order
        for n_path, (pi, rev) in enumerate(order):
            q = paths[pi][::-1] if rev else paths[pi]
            sequence += [(int(c), n_path) for c in q]
        if sequence:
            first_c, last_c = sequence[0][0], sequence[-1][0]
            y0, t0, y1, t1 = yaw[first_c], tilt[first_c], yaw[last_c], tilt[last_c]
            climb = np.array([0.0, 0.0, max(pos[first_c, 2], min_h)])
            descend = np.array([landing[0], landing[1], max(pos[last_c, 2], min_h, landing[2])])
        else:
            y0 = t0 = y1 = t1 = 0.0
            climb = np.array([0.0, 0.0, min_h])
            descend = np.array([landing[0], landing[1], max(min_h, landing[2])])
        return [
            (takeoff, float(mission.takeoff.heading_deg), float(t0), "takeoff", -1, -1),  # as it stands
            (climb, float(y0), float(t0), "via", -1, -1),
            *((pos[c], float(yaw[c]), float(tilt[c]), "inspection", c, n_path) for c, n_path in sequence),
            (descend, float(y1), float(t1), "via", -1, -1),
            (landing, float(y1), float(t1), "landing", -1, -1),
        ]

    report("legs", 0.75)
    rows, leg_issues = _check_and_detour(flight_rows(pattern), colliders, margin)
    if mission.visit_order == "shortest":  # one path per inspection, improved from its patterns
        grouped: dict[int, list[NDArray[np.intp]]] = {}
        for b in batches:
            keep = accepted[b.offset : b.offset + len(b.samples)]
            if keep.any():
                grouped.setdefault(b.inspection, []).append(b.offset + pattern_order(b.samples.runs, keep))
        shortest: list[NDArray[np.intp]] = []
        for group in grouped.values():
            seed = np.concatenate(group)
            seed = seed[leader[seed] == seed]
            # the optimiser ignores obstacles: its candidates (the pattern among them) are weighed as they
            # would be flown, collision-free; the pattern wins ties
            candidates = [seed[c] for c in candidate_orders(pos[seed])]
            if not any(np.array_equal(c, seed) for c in candidates):
                candidates.append(seed)
            flown = [_flown(pos[c], colliders, margin) for c in candidates]
            best = min(range(len(candidates)),
                       key=lambda k: (flown[k], not np.array_equal(candidates[k], seed)))
            shortest.append(candidates[best])
        # and the whole flight, joined and detoured, must be shorter than the pattern's
        alt_rows, alt_issues = _check_and_detour(flight_rows(shortest), colliders, margin)
        if (len(alt_issues), _rows_length(alt_rows)) < (len(leg_issues), _rows_length(rows)):
            rows, leg_issues = alt_rows, alt_issues

    # ---------------------------------------------------------------------- waypoints
    warnings: list[str] = []
    if not any(r[3] == "inspection" for r in rows):
        warnings.append("no sampling point is attainable: the plan only takes off and lands")
    for issue in leg_issues.values():
        warnings.append(f"leg collision: {issue.detail}")

    # ---------------------------------------------------------------------- messages
    report("messages", 0.85)
    # tens of thousands of small acyclic models: the cyclic collector's passes over them are pure cost
    # (about a sixth of the calculation on the benchmark), so it waits until they are built
    collecting = gc.isenabled()
    gc.disable()
    try:
        flight, measurement = _build_messages(
            mission, frame, rows, leg_issues, members, batches, smp, nrm, std, reasons, pos, yaw, tilt,
            warnings,
        )
    finally:
        if collecting:
            gc.enable()
    optics = _optics(mission, flight, measurement)
    if optics:
        coarse = [o for o in optics if o.waypoints_coarser]
        extra = tuple(_coarser_warning(o, sensors[o.sensor_id]) for o in coarse)
        flight = flight.model_copy(update={"warnings": flight.warnings + extra})
        measurement = measurement.model_copy(update={"optics": optics})
    report("done", 1.0)
    return PlanResult(flight, measurement, flight.warnings)


def _coarser_warning(optics: p.ProcessOptics, sensor: m.SensorSpec) -> str:
    camera = sensor.camera_model
    assert camera is not None and optics.gsd_asked_mm is not None and optics.gsd_max_mm is not None
    reach = camera.distance_for_gsd_m(optics.gsd_asked_mm)
    return (f"{optics.inspection_id}/{optics.process_id}: {optics.waypoints_coarser} of {optics.waypoints} "
            f"waypoint(s) see coarser than the {optics.gsd_asked_mm:g} mm/px asked (up to "
            f"{optics.gsd_max_mm:.2f} mm/px: the standoff band lets them stand farther than {reach:.1f} m)")


def _linear_spacing(process: m.MeasurementProcess, sensor: m.SensorSpec, standoff_m: float,
                    field: str) -> float | None:
    """The process's linear sampling distance: as given, or from its overlap and the camera's optics at
    the inspection's middle standoff; InputError when it asks the optics of a sensor that has none."""
    if process.overlap_pct is None and process.ground_sample_distance_mm is None:
        return process.linear_sampling_distance_m
    camera = sensor.camera_model
    if camera is None:
        name = "overlap_pct" if process.overlap_pct is not None else "ground_sample_distance_mm"
        raise InputError(f"{field}.{name}: sensor {sensor.id!r} states no optics (give it a camera "
                         "from the catalogue, or sensor_width_mm, sensor_height_mm, focal_length_mm, "
                         "image_width_px and image_height_px)")
    if process.overlap_pct is None:
        return process.linear_sampling_distance_m
    return camera.spacing_for_overlap_m(standoff_m, process.overlap_pct)


def _optics(mission: m.MissionSpec, flight: p.FlightPlan, measurement: p.MeasurementPlan
            ) -> tuple[p.ProcessOptics, ...]:
    """Per process of a camera with known optics: the detail and overlap its waypoints achieve."""
    sensors = {s.id: s for s in mission.vehicle.sensors}
    standoff = {w.index: w.standoff_m for w in flight.waypoints}
    seen: dict[tuple[str, str], set[int]] = {}
    for item in measurement.items:
        for action in item.actions:
            seen.setdefault((action.inspection_id, action.process_id), set()).add(item.waypoint_index)
    out = []
    for insp in mission.inspections:
        for process in insp.processes:
            camera = sensors[process.sensor_id].camera_model
            if camera is None:
                continue
            indices = sorted(seen.get((insp.id, process.id), ()))
            distances = [d for w in indices if (d := standoff.get(w)) is not None]
            spacing = _linear_spacing(process, sensors[process.sensor_id], insp.standoff.med_m, "")
            gsd = [camera.gsd_mm(d) for d in distances]
            asked = process.ground_sample_distance_mm
            out.append(p.ProcessOptics(
                inspection_id=insp.id, process_id=process.id, sensor_id=process.sensor_id,
                waypoints=len(distances), spacing_m=spacing,
                overlap_pct=camera.overlap_pct(insp.standoff.med_m, spacing) if spacing is not None else None,
                overlap_asked_pct=process.overlap_pct, gsd_min_mm=min(gsd) if gsd else None,
                gsd_max_mm=max(gsd) if gsd else None, gsd_asked_mm=asked,
                waypoints_coarser=sum(1 for g in gsd if asked is not None and g > asked * (1 + 1e-9)),
            ))
    return tuple(out)


def _area(polygon_m: FloatArray) -> float:
    """Area (m^2) of a simple ``(M, 2)`` polygon (shoelace)."""
    x, y = polygon_m[:, 0], polygon_m[:, 1]
    return 0.5 * abs(float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y)))


def _clearance(threshold: float) -> float:
    """Clearance (m) of routed corners: a little beyond the leg threshold, so the routed sub-legs pass
    the same trace."""
    return 1.02 * threshold + 0.05


def _routed_detours(
    start: FloatArray,
    end: FloatArray,
    keepouts: Sequence[FloatArray],
    over_m: float,
) -> list[list[FloatArray]]:
    """Via points round convex plan-view keep-outs (:func:`routing.route_around`), the corners at
    heights interpolated along the route, all at the higher end's height, or all at ``over_m`` above
    every solid (climbing first and descending last); none when no route or the straight leg is clear
    of them."""
    corners = route_around(start[:2], end[:2], keepouts, exit_m=VIA_ACCEPTANCE_M) if keepouts else None
    if corners is None or len(corners) == 0:
        return []
    level = max(float(start[2]), float(end[2]))
    path = np.vstack([start[:2], corners, end[:2]])
    run = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    z_along = start[2] + run[1:-1] / run[-1] * (end[2] - start[2])
    high = max(level, over_m)
    return [
        list(np.column_stack([corners, z_along])),
        list(np.column_stack([corners, np.full(len(corners), level)])),
        [
            np.array([start[0], start[1], high]),
            *np.column_stack([corners, np.full(len(corners), high)]),
            np.array([end[0], end[1], high]),
        ],
    ]


VIA_ACCEPTANCE_M = 2.0
"""How far before a via waypoint PX4 counts it reached (NAV_ACC_RAD's default; the translation leaves
param 2 of vias at 0, the default): a route's exit from a keep-out is made at least that far from the
waypoint it leaves or reaches, so the vehicle turns onto the last stretch before, not past, the corner."""

_ROUTING_ROUNDS = 4
"""Solids added to a plan-view route, one round each, when the route itself meets them."""


def _route_round(
    start: FloatArray,
    end: FloatArray,
    blocker: Collider,
    keepouts: Sequence[FloatArray],
    over_m: float,
    colliders: Sequence[Collider],
    threshold: float,
    below_m: float,
) -> tuple[float, list[FloatArray]] | None:
    """The shortest clear route (length in m, via points) round the fenced columns' ``keepouts`` and
    the plan-view shadows (over the leg's heights) of the blocker and of every solid a route met before,
    shorter than ``below_m``; ``None`` if there is none after :data:`_ROUTING_ROUNDS` rounds."""
    z_lo, z_hi = sorted((float(start[2]), float(end[2])))
    met: list[Collider] = []
    shadows: list[FloatArray] = []
    new = [blocker]
    for _ in range(_ROUTING_ROUNDS):
        for solid in new:
            met.append(solid)
            if not isinstance(solid, ColumnCollider):  # a column is among the keep-outs already
                shadow = plan_shadow(solid, z_lo, z_hi, _clearance(threshold))
                shadows += [] if shadow is None else [shadow]
        candidates = _routed_detours(start, end, [*keepouts, *shadows], over_m)
        if not candidates:
            return None
        best = _shortest_clear(start, end, candidates, colliders, threshold, below_m)
        if best is not None:
            return best
        pts = np.array([start, *candidates[0], end])  # the route at interpolated heights: what it met
        hit = trace_segments(pts[:-1], pts[1:], colliders, threshold)
        new = [colliders[h] for h in sorted(set(hit[hit >= 0].tolist())) if colliders[h] not in met]
        if not new:
            return None
    return None


def _simple_detours(
    start: FloatArray, end: FloatArray, blocker: Collider, over_m: float, threshold: float
) -> list[list[FloatArray]]:
    """Via points over the blocker (not a column: nothing is over a column) or over everything at
    ``over_m``, or sideways: the leg's midpoint pushed horizontally, either side, until it is two
    thresholds clear of the blocker."""
    out: list[list[FloatArray]] = []
    level = max(float(start[2]), float(end[2]))
    heights = [max(level, over_m)]
    if not isinstance(blocker, ColumnCollider):
        heights.insert(0, max(level, blocker.center_enu_m[2] + blocker.radius_m + threshold))
    for z in heights:
        out.append([np.array([start[0], start[1], z]), np.array([end[0], end[1], z])])
    along = end - start
    side = np.array([-along[1], along[0], 0.0])
    if np.linalg.norm(side) > 1e-9:
        side /= np.linalg.norm(side)
        mid = 0.5 * (start + end)
        steps = np.arange(1, 41) * threshold
        for sense in (1.0, -1.0):
            probes = mid + sense * steps[:, None] * side
            clear = np.flatnonzero(blocker.distance(probes) >= 2.0 * threshold)
            if len(clear):
                out.append([probes[clear[0]]])
    return out


def _shortest_clear(
    start: FloatArray,
    end: FloatArray,
    candidates: list[list[FloatArray]],
    colliders: Sequence[Collider],
    threshold: float,
    below_m: float = np.inf,
) -> tuple[float, list[FloatArray]] | None:
    """The shortest candidate (length in m, via points) shorter than ``below_m`` whose sub-legs are all
    clear, or ``None``."""
    tries = sorted(
        ((path_length(pts), pts) for pts in (np.array([start, *vias, end]) for vias in candidates)),
        key=lambda t: t[0],
    )
    for length, pts in tries:  # the first clear one is the shortest
        if length >= below_m:
            break
        if not np.any(trace_segments(pts[:-1], pts[1:], colliders, threshold) >= 0):
            # drop the corners the real scene does not need (keep-outs are conservative): shorter still
            # and fewer via waypoints
            kept = [pts[0]]
            for k in range(1, len(pts) - 1):
                if trace_segments(kept[-1][None, :], pts[k + 1][None, :], colliders, threshold)[0] >= 0:
                    kept.append(pts[k])
            kept.append(pts[-1])
            return path_length(np.array(kept)), kept[1:-1]
    return None


def _check_and_detour(
    rows: list[tuple[FloatArray, float, float, str, int, int]], colliders: Sequence[Collider], margin: float
) -> tuple[list[tuple[FloatArray, float, float, str, int, int]], dict[int, p.Reason]]:
    """Test every leg; replace a colliding one by the shortest clear detour (over or beside the blocker,
    round the fenced columns and the blocker in plan view: the routing, dearer, only when the simple
    detours are over 1 % longer than the leg); a leg with none stays and is reported."""
    threshold = max(margin, 0.05)
    a = np.array([r[0] for r in rows[:-1]])
    b = np.array([r[0] for r in rows[1:]])
    hit = trace_segments(a, b, colliders, threshold)
    if not np.any(hit >= 0):
        return rows, {}
    columns = [c for c in colliders if isinstance(c, ColumnCollider)]
    over = threshold + max(
        (float(c.center_enu_m[2] + c.radius_m) for c in colliders if not isinstance(c, ColumnCollider)),
        default=0.0,
    )
    keepouts = [inflate_convex(convex_hull_2d(c.polygon_2d_m), _clearance(threshold)) for c in columns]
    out = [rows[0]]
    issues: dict[int, p.Reason] = {}
    for k in range(len(rows) - 1):
        nxt = rows[k + 1]
        if hit[k] >= 0:
            start, end, blocker = rows[k][0], nxt[0], colliders[hit[k]]
            simple = _simple_detours(start, end, blocker, over, threshold)
            best = _shortest_clear(start, end, simple, colliders, threshold)
            if best is None or best[0] > 1.01 * float(np.linalg.norm(end - start)):
                below = np.inf if best is None else best[0]
                best = _route_round(start, end, blocker, keepouts, over, colliders, threshold, below) or best
            if best is not None:
                for v in best[1]:  # keep the start attitude on the way, turn on the last sub-leg
                    out.append((v, rows[k][1], rows[k][2], "via", -1, -1))
            else:
                issues[len(out) - 1] = p.Reason(
                    code="leg_collision",
                    detail=f"the leg from waypoint {len(out) - 1} passes within {threshold:g} m of"
                    f" {blocker.id} and no detour over or around it is clear",
                    obstacle_id=blocker.id,
                )
        out.append(nxt)
    return out, issues


def _rows_length(rows: Sequence[tuple[FloatArray, float, float, str, int, int]]) -> float:
    return path_length(np.array([r[0] for r in rows]))


def _flown(points: FloatArray, colliders: Sequence[Collider], margin: float) -> tuple[int, float]:
    """How a path through ``(N, 3)`` points would be flown: its legs that stay colliding and its length
    (m) once the others are detoured (:func:`_check_and_detour`)."""
    rows = [(q, 0.0, 0.0, "inspection", -1, -1) for q in points]
    routed, issues = _check_and_detour(rows, colliders, margin)
    return len(issues), _rows_length(routed)


def _vec(v: FloatArray) -> tuple[float, float, float]:
    return (float(v[0]), float(v[1]), float(v[2]))


def _build_messages(
    mission: m.MissionSpec,
    frame: LocalFrame,
    rows: list[tuple[FloatArray, float, float, str, int, int]],
    leg_issues: dict[int, p.Reason],
    members: dict[int, list[int]],
    batches: list[_Batch],
    smp: FloatArray,
    nrm: FloatArray,
    std: FloatArray,
    reasons: list[list[tuple[str, str, str | None]]],
    pos: FloatArray,
    yaw: FloatArray,
    tilt: FloatArray,
    warnings: list[str],
) -> tuple[p.FlightPlan, p.MeasurementPlan]:
    starts = np.array([b.offset for b in batches])
    batch_of = (np.searchsorted(starts, np.arange(len(smp)), side="right") - 1).tolist()
    smp_l, nrm_l = smp.tolist(), nrm.tolist()
    # per sample set: (inspection, process, sub-figure, first candidate, the shared sensor action)
    sets: list[tuple[m.Inspection, m.MeasurementProcess, str, int, p.SensorAction]] = []
    actions_of: dict[tuple[str, str, str], p.SensorAction] = {}
    for b in batches:
        insp = mission.inspections[b.inspection]
        process = insp.processes[b.process]
        key = (insp.id, process.id, b.samples.subfigure)
        if key not in actions_of:  # frozen: one instance per process and sub-figure is shared
            actions_of[key] = p.SensorAction(
                sensor_id=process.sensor_id,
                process_id=process.id,
                inspection_id=insp.id,
                subfigure=b.samples.subfigure,
                duration_s=process.measurement_duration_s,
                period_s=process.measurement_period_s,
                captures=_captures(process),
            )
        sets.append((insp, process, b.samples.subfigure, b.offset, actions_of[key]))

    def target(c: int) -> tuple[p.SamplingTarget, m.Inspection, m.MeasurementProcess, p.SensorAction]:
        insp, process, subfigure, offset, action = sets[batch_of[c]]
        normal = None if math.isnan(nrm_l[c][0]) else tuple(nrm_l[c])
        t = p.SamplingTarget(
            inspection_id=insp.id,
            subfigure=subfigure,
            process_id=process.id,
            sample_index=c - offset,
            point_enu_m=tuple(smp_l[c]),
            normal_enu=normal,
        )
        return t, insp, process, action

    positions = np.array([r[0] for r in rows])
    cand = np.array([r[4] for r in rows])
    geo = frame.enu_to_geodetic(positions + np.array([0.0, 0.0, frame.altitude_m])).tolist()
    yaw_w = wrap_deg_360(np.array([r[1] for r in rows], dtype=float))
    tilt_w = np.clip(np.array([r[2] for r in rows], dtype=float), -90.0, 90.0)
    standoffs = np.where(cand >= 0, std[np.maximum(cand, 0)], np.nan).tolist()
    pos_l, yaw_l, tilt_l = positions.tolist(), yaw_w.tolist(), tilt_w.tolist()
    waypoints: list[p.Waypoint] = []
    items: list[p.WaypointMeasurements] = []
    total_captures = 0
    no_members: list[int] = []
    for w, (_, _, _, role, c, _) in enumerate(rows):
        targets: list[p.SamplingTarget] = []
        actions: dict[tuple[str, str], p.SensorAction] = {}
        insp_id = None
        for member in members.get(c, no_members) if c >= 0 else no_members:
            tgt, insp, _, action = target(member)
            targets.append(tgt)
            insp_id = insp_id or insp.id
            actions.setdefault((action.sensor_id, action.process_id), action)
        hover = max((a.duration_s for a in actions.values()), default=0.0)
        xyz = pos_l[w]
        waypoints.append(
            p.Waypoint(
                index=w,
                role=role,
                position_enu_m=(xyz[0], xyz[1], xyz[2]),
                latitude_deg=geo[w][0],
                longitude_deg=geo[w][1],
                height_above_takeoff_m=xyz[2],
                yaw_deg=yaw_l[w],
                tilt_deg=tilt_l[w],
                hover_s=hover,
                inspection_id=insp_id,
                targets=tuple(targets),
                process_ids=tuple(sorted({a.process_id for a in actions.values()})),
                standoff_m=None if c < 0 else standoffs[w],
            )
        )
        if actions:
            total_captures += sum(a.captures for a in actions.values())
            items.append(
                p.WaypointMeasurements(waypoint_index=w, hover_s=hover, actions=tuple(actions.values()))
            )

    step = np.diff(positions, axis=0)
    lengths = np.linalg.norm(step, axis=1).tolist()
    # changed controls as a 5-bit mask (east, north, up, yaw, tilt) -> the names, looked up
    mask = (np.abs(step) > 0.01) @ np.array([1, 2, 4])
    mask = mask + 8 * (np.abs((np.diff(yaw_w) + 180.0) % 360.0 - 180.0) > 0.01)
    mask = mask + 16 * (np.abs(np.diff(tilt_w)) > 0.01)
    names = ("east", "north", "up", "yaw", "tilt")
    by_mask = [tuple(n for bit, n in enumerate(names) if code >> bit & 1) for code in range(32)]
    roles = [r[3] for r in rows]
    paths = np.array([r[5] for r in rows])
    same_path = ((cand[:-1] >= 0) & (cand[1:] >= 0) & (paths[:-1] == paths[1:])).tolist()
    legs: list[p.Leg] = []
    for k, code in enumerate(mask.tolist()):
        if roles[k] == "takeoff":
            kind = "takeoff"
        elif roles[k + 1] == "landing":
            kind = "landing"
        else:
            kind = "inspection" if same_path[k] else "transit"
        issue = leg_issues.get(k)
        legs.append(
            p.Leg(
                index=k,
                start=k,
                end=k + 1,
                kind=kind,
                length_m=lengths[k],
                yaw_start_deg=yaw_l[k],
                yaw_end_deg=yaw_l[k + 1],
                tilt_end_deg=tilt_l[k + 1],
                changed_controls=by_mask[code],
                collision_free=issue is None,
                issues=(issue,) if issue is not None else (),
            )
        )

    rejected: list[p.RejectedSample] = []
    counts: Counter[tuple[str, str]] = Counter()
    for c, r in enumerate(reasons):
        if not r:
            continue
        tgt, insp, _, _ = target(c)
        solved = bool(np.isfinite(pos[c, 0]))
        rejected.append(
            p.RejectedSample(
                target=tgt,
                position_enu_m=_vec(pos[c]) if solved else None,
                yaw_deg=float(yaw[c]) if solved else None,
                tilt_deg=float(tilt[c]) if solved else None,
                reasons=tuple(p.Reason(code=code, detail=detail, obstacle_id=who) for code, detail, who in r),
            )
        )
        counts[(insp.id, r[0][0])] += 1
    for (insp_id, code), count in sorted(counts.items()):
        warnings.append(f"{insp_id}: {count} sample(s) not attainable ({code})")

    origin = p.PlanOrigin(
        latitude_deg=mission.takeoff.latitude_deg,
        longitude_deg=mission.takeoff.longitude_deg,
        altitude_amsl_m=mission.takeoff.altitude_amsl_m,
    )
    flight = p.FlightPlan(
        mission_id=mission.id,
        vehicle_id=mission.vehicle.id,
        origin=origin,
        waypoints=tuple(waypoints),
        legs=tuple(legs),
        rejected=tuple(rejected),
        total_length_m=float(sum(leg.length_m for leg in legs)),
        total_hover_s=float(sum(w.hover_s for w in waypoints)),
        warnings=tuple(warnings),
    )
    measurement = p.MeasurementPlan(
        mission_id=mission.id,
        vehicle_id=mission.vehicle.id,
        sensor_ids=tuple(s.id for s in mission.vehicle.sensors),
        items=tuple(items),
        total_captures=total_captures,
    )
    return flight, measurement
