"""Mission -> flight plan and measurement plan: the calculation's one entry point, :func:`plan_mission`.

Phases (each reported through ``progress(stage, fraction)``): project and validate the geometry;
sample every sub-figure of every measurement process; place waypoints by the inspection's strategy;
test visibility and safety of all candidates at once; order each partial plan (pattern or shortest),
merge waypoints shared by several processes, join the partial plans between take-off and landing;
test the legs and detour over obstacles; build the messages.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.calculation.colliders import Collider, PrismCollider
from services.calculation.geometry import UP, polygon_is_simple
from services.calculation.ordering import join_paths, pattern_order, shortest_order
from services.calculation.sampling import SampleSet
from services.calculation.shapes import SamplingSteps, ShapeGeometry, build_geometry
from services.calculation.strategies import apply_strategy
from services.calculation.visibility import WaypointChecks, check_waypoints, trace_segments
from shared.errors import InputError
from shared.geodesy import LocalFrame, wrap_deg_360
from shared.messages import mission as m
from shared.messages import plan as p

__all__ = ["PlanResult", "Progress", "mission_frame", "plan_mission"]

FloatArray = NDArray[np.float64]
Progress = Callable[[str, float], None]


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
    for j, volume in enumerate(mission.no_fly_volumes):
        foot = to_enu(volume.footprint)
        if not polygon_is_simple(foot[:, :2]):
            raise InputError(f"no_fly_volumes[{j}].footprint: the polygon is self-intersecting")
        foot[:, 2] = volume.floor_m
        colliders.append(
            PrismCollider.build(volume.id, foot, UP, np.array([0.0, 0.0, volume.ceiling_m - volume.floor_m]))
        )

    # ---------------------------------------------------------------- sampling and strategies
    report("sampling", 0.1)
    batches: list[_Batch] = []
    cols: dict[str, list[FloatArray]] = {
        k: [] for k in ("pos", "smp", "nrm", "yaw", "tilt", "own", "dmin", "tmin", "tmax")
    }
    failures: list[NDArray[np.object_]] = []
    offset = 0
    for i, insp in enumerate(mission.inspections):
        g = geometries[i]
        for k, process in enumerate(insp.processes):
            steps = SamplingSteps(
                process.linear_sampling_distance_m,
                math.radians(process.angular_sampling_distance_deg)
                if process.angular_sampling_distance_deg
                else None,
                f"inspections[{i}].processes[{k}]",
            )
            sensor = sensors[process.sensor_id]
            for sub in process.subfigures or (type(insp.shape).SUBFIGURES[0],):
                for ss in g.samples(sub, steps):
                    res = apply_strategy(ss, insp.strategy, insp.standoff.med_m)
                    n = len(ss)
                    batches.append(_Batch(i, k, ss, offset))
                    offset += n
                    cols["pos"].append(res.positions_enu_m)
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
    yaw, tilt, dmin, tmin, tmax = (np.concatenate(cols[c]) for c in ("yaw", "tilt", "dmin", "tmin", "tmax"))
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
    paths: list[NDArray[np.intp]] = []
    for b in batches:
        keep = accepted[b.offset : b.offset + len(b.samples)]
        local = pattern_order(b.samples.runs, keep)
        if len(local):
            paths.append(b.offset + local)
    if mission.visit_order == "shortest":  # one path per inspection, improved from its patterns
        grouped: dict[int, list[NDArray[np.intp]]] = {}
        for b, path in zip(
            (b for b in batches if accepted[b.offset : b.offset + len(b.samples)].any()), paths, strict=True
        ):
            grouped.setdefault(b.inspection, []).append(path)
        paths = []
        for group in grouped.values():
            seed = np.concatenate(group)
            paths.append(seed[shortest_order(pos[seed])])
    # merge waypoints shared by several processes (same position, yaw and tilt): one stop, all sensors
    leader = np.arange(n_all)
    seen: dict[tuple[int, ...], int] = {}
    keys = np.column_stack(
        [np.rint(pos * 1000.0), np.rint(np.nan_to_num(yaw) * 100.0), np.rint(np.nan_to_num(tilt) * 100.0)]
    )
    for path in paths:
        for c in path:
            key = tuple(int(v) for v in keys[c])
            first = seen.setdefault(key, int(c))
            leader[c] = first
    members: dict[int, list[int]] = {}
    for c in np.flatnonzero(accepted):
        members.setdefault(int(leader[c]), []).append(int(c))
    paths = [q for q in (path[leader[path] == path] for path in paths) if len(q)]

    takeoff = np.zeros(3)
    landing = to_enu([mission.landing])[0]
    order = join_paths(takeoff, [pos[q] for q in paths], landing)
    sequence: list[tuple[int, int]] = []  # (candidate, path number) in visit order
    for n_path, (pi, rev) in enumerate(order):
        q = paths[pi][::-1] if rev else paths[pi]
        sequence += [(int(c), n_path) for c in q]

    # ---------------------------------------------------------------------- waypoints
    report("legs", 0.75)
    min_h = vehicle.min_height_above_takeoff_m
    warnings: list[str] = []
    if sequence:
        first_c, last_c = sequence[0][0], sequence[-1][0]
        y0, t0, y1, t1 = yaw[first_c], tilt[first_c], yaw[last_c], tilt[last_c]
        climb = np.array([0.0, 0.0, max(pos[first_c, 2], min_h)])
        descend = np.array([landing[0], landing[1], max(pos[last_c, 2], min_h, landing[2])])
    else:
        warnings.append("no sampling point is attainable: the plan only takes off and lands")
        y0 = t0 = y1 = t1 = 0.0
        climb = np.array([0.0, 0.0, min_h])
        descend = np.array([landing[0], landing[1], max(min_h, landing[2])])
    # rows: position, yaw, tilt, role, candidate (-1), path (-1)
    rows: list[tuple[FloatArray, float, float, str, int, int]] = [
        (takeoff, y0, t0, "takeoff", -1, -1),
        (climb, y0, t0, "via", -1, -1),
    ]
    rows += [(pos[c], float(yaw[c]), float(tilt[c]), "inspection", c, n_path) for c, n_path in sequence]
    rows += [(descend, y1, t1, "via", -1, -1), (landing, y1, t1, "landing", -1, -1)]

    rows, leg_issues = _check_and_detour(rows, colliders, vehicle.safety_margin_m)
    for issue in leg_issues.values():
        warnings.append(f"leg collision: {issue.detail}")

    # ---------------------------------------------------------------------- messages
    report("messages", 0.85)
    flight, measurement = _build_messages(
        mission, frame, rows, leg_issues, members, batches, smp, nrm, reasons, pos, yaw, tilt, warnings
    )
    report("done", 1.0)
    return PlanResult(flight, measurement, flight.warnings)


def _detour_candidates(
    start: FloatArray, end: FloatArray, blocker: Collider, ceiling_m: float, threshold: float
) -> list[list[FloatArray]]:
    """Via points to try around a blocked leg: over the blocker, over everything, or sideways (the leg's
    midpoint pushed horizontally, either side, until it is two thresholds clear of the blocker)."""
    out: list[list[FloatArray]] = []
    for z in (
        max(start[2], end[2], blocker.center_enu_m[2] + blocker.radius_m + threshold),
        max(start[2], end[2], ceiling_m + threshold),
    ):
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


def _check_and_detour(
    rows: list[tuple[FloatArray, float, float, str, int, int]], colliders: Sequence[Collider], margin: float
) -> tuple[list[tuple[FloatArray, float, float, str, int, int]], dict[int, p.Reason]]:
    """Test every leg; replace a colliding one by the shortest clear detour (over or around)."""
    threshold = max(margin, 0.05)
    a = np.array([r[0] for r in rows[:-1]])
    b = np.array([r[0] for r in rows[1:]])
    hit = trace_segments(a, b, colliders, threshold)
    if not np.any(hit >= 0):
        return rows, {}
    ceiling = max(c.center_enu_m[2] + c.radius_m for c in colliders)
    out = [rows[0]]
    issues: dict[int, p.Reason] = {}
    for k in range(len(rows) - 1):
        nxt = rows[k + 1]
        if hit[k] >= 0:
            start, end = rows[k][0], nxt[0]
            best: list[FloatArray] | None = None
            best_len = np.inf
            for vias in _detour_candidates(start, end, colliders[hit[k]], ceiling, threshold):
                pts = np.array([start, *vias, end])
                length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
                if length < best_len and not np.any(
                    trace_segments(pts[:-1], pts[1:], colliders, threshold) >= 0
                ):
                    best, best_len = vias, length
            if best is not None:
                for v in best:  # keep the start attitude on the way, turn on the last sub-leg
                    out.append((v, rows[k][1], rows[k][2], "via", -1, -1))
            else:
                issues[len(out) - 1] = p.Reason(
                    code="leg_collision",
                    detail=f"the leg from waypoint {len(out) - 1} passes within {threshold:g} m of"
                    f" {colliders[hit[k]].id} and no detour over or around it is clear",
                    obstacle_id=colliders[hit[k]].id,
                )
        out.append(nxt)
    return out, issues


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
    reasons: list[list[tuple[str, str, str | None]]],
    pos: FloatArray,
    yaw: FloatArray,
    tilt: FloatArray,
    warnings: list[str],
) -> tuple[p.FlightPlan, p.MeasurementPlan]:
    starts = np.array([b.offset for b in batches])
    batch_of = (np.searchsorted(starts, np.arange(len(smp)), side="right") - 1).tolist()
    smp_l, nrm_l = smp.tolist(), nrm.tolist()

    def target(c: int) -> tuple[p.SamplingTarget, m.Inspection, m.MeasurementProcess]:
        b = batches[batch_of[c]]
        insp = mission.inspections[b.inspection]
        process = insp.processes[b.process]
        normal = None if math.isnan(nrm_l[c][0]) else tuple(nrm_l[c])
        t = p.SamplingTarget(
            inspection_id=insp.id,
            subfigure=b.samples.subfigure,
            process_id=process.id,
            sample_index=c - b.offset,
            point_enu_m=tuple(smp_l[c]),
            normal_enu=normal,
        )
        return t, insp, process

    positions = np.array([r[0] for r in rows])
    cand = np.array([r[4] for r in rows])
    geo = frame.enu_to_geodetic(positions + np.array([0.0, 0.0, frame.altitude_m])).tolist()
    yaw_w = wrap_deg_360(np.array([r[1] for r in rows], dtype=float))
    tilt_w = np.clip(np.array([r[2] for r in rows], dtype=float), -90.0, 90.0)
    standoffs = np.where(
        cand >= 0, np.linalg.norm(positions - smp[np.maximum(cand, 0)], axis=1), np.nan
    ).tolist()
    pos_l, yaw_l, tilt_l = positions.tolist(), yaw_w.tolist(), tilt_w.tolist()
    waypoints: list[p.Waypoint] = []
    items: list[p.WaypointMeasurements] = []
    action_cache: dict[tuple[str, str, str], p.SensorAction] = {}
    total_captures = 0
    for w, (_, _, _, role, c, _) in enumerate(rows):
        targets: list[p.SamplingTarget] = []
        actions: dict[tuple[str, str], p.SensorAction] = {}
        insp_id = None
        for member in members.get(c, []) if c >= 0 else []:
            tgt, insp, process = target(member)
            targets.append(tgt)
            insp_id = insp_id or insp.id
            key = (process.sensor_id, process.id)
            if key not in actions:
                cache_key = (insp.id, process.id, tgt.subfigure)
                action = action_cache.get(cache_key)
                if action is None:  # frozen: one instance per process and sub-figure is shared
                    action = action_cache[cache_key] = p.SensorAction(
                        sensor_id=process.sensor_id,
                        process_id=process.id,
                        inspection_id=insp.id,
                        subfigure=tgt.subfigure,
                        duration_s=process.measurement_duration_s,
                        period_s=process.measurement_period_s,
                        captures=_captures(process),
                    )
                actions[key] = action
        hover = max((a.duration_s for a in actions.values()), default=0.0)
        waypoints.append(
            p.Waypoint(
                index=w,
                role=role,
                position_enu_m=tuple(pos_l[w]),
                latitude_deg=geo[w][0],
                longitude_deg=geo[w][1],
                height_above_takeoff_m=pos_l[w][2],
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
    moved = (np.abs(step) > 0.01).tolist()
    turned = (np.abs((np.diff(yaw_w) + 180.0) % 360.0 - 180.0) > 0.01).tolist()
    tilted = (np.abs(np.diff(tilt_w)) > 0.01).tolist()
    legs: list[p.Leg] = []
    for k in range(len(rows) - 1):
        a, b = rows[k], rows[k + 1]
        if a[3] == "takeoff":
            kind = "takeoff"
        elif b[3] == "landing":
            kind = "landing"
        elif a[4] >= 0 and b[4] >= 0 and a[5] == b[5]:
            kind = "inspection"
        else:
            kind = "transit"
        controls = [n for n, flag in zip(("east", "north", "up"), moved[k], strict=True) if flag]
        controls += ["yaw"] * turned[k] + ["tilt"] * tilted[k]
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
                changed_controls=tuple(controls),  # type: ignore[arg-type]
                collision_free=issue is None,
                issues=(issue,) if issue is not None else (),
            )
        )

    rejected: list[p.RejectedSample] = []
    counts: Counter[tuple[str, str]] = Counter()
    for c, r in enumerate(reasons):
        if not r:
            continue
        tgt, insp, _ = target(c)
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
