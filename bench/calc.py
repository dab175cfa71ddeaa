"""Benchmark of the flight-plan calculation: >= 10 inspections, >= 5,000 waypoints, >= 20 obstacles.

Run: ``.venv/bin/python bench/calc.py``. Prints a table: sampling+strategy waypoints/s, visibility
checks/s (waypoint predicates incl. line-of-sight traces), and the total time of ``plan_mission``;
then, per example mission, the visit orders compared (issue 15): the flight plan's length with the
paper's patterns and with ``visit_order: shortest``, and within each inspection the shortest order's
path against a nearest-neighbour + 2-opt tour of the same waypoints (the yardstick it must not exceed).
No assertion: the targets (whole calculation under 1 s on one core; never longer than the yardstick)
are read from the tables.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from services.calculation import planner
from services.calculation import strategies as strategies_mod
from services.calculation import visibility as visibility_mod
from services.calculation.ordering import nearest_neighbour_order, path_length, two_opt
from services.calculation.outputs import load_mission
from services.calculation.planner import plan_mission
from shared.geodesy import LocalFrame
from shared.messages import mission as m

ORIGIN = (40.4530, -3.7270, 655.0)
FRAME = LocalFrame(*ORIGIN)


def geo(e: float, n: float, u: float) -> m.GeoPoint:
    lat, lon, _ = FRAME.enu_to_geodetic([e, n, ORIGIN[2]])
    return m.GeoPoint(latitude_deg=float(lat), longitude_deg=float(lon), height_above_takeoff_m=u)


def build_mission() -> m.MissionSpec:
    """A field of 12 towers (cylinders, cones, prisms, a catenary, solar rows) and 24 obstacles."""
    proc = lambda pid, lin, ang=None, subs=None: m.MeasurementProcess(  # noqa: E731
        id=pid,
        sensor_id="rgb",
        measurement_duration_s=1.0,
        measurement_period_s=0.5,
        linear_sampling_distance_m=lin,
        angular_sampling_distance_deg=ang,
        subfigures=subs,
    )
    insp: list[m.Inspection] = []
    for k in range(6):  # vertical chimneys
        x, y = 60.0 * (k % 3), 60.0 * (k // 3) + 40.0
        insp.append(
            m.Inspection(
                id=f"chimney-{k}",
                shape=m.CylinderShape(bottom_center=geo(x, y, 0), top_center=geo(x, y, 40), radius_m=2.0),
                standoff=m.Standoff(min_m=5, max_m=7),
                strategy=m.NormalStrategy(),
                processes=(proc(f"c{k}", 0.8, 12.0, ("wall", "top_base")),),
            )
        )
    for k in range(2):  # cooling towers (truncated cones)
        x, y = 200.0 + 70 * k, 40.0
        insp.append(
            m.Inspection(
                id=f"cooler-{k}",
                shape=m.TruncatedConeShape(
                    base_center=geo(x, y, 0),
                    apex=geo(x, y, 60),
                    radius_m=15.0,
                    bottom_plane=m.TruncationPlane(point=geo(x, y, 0.5), normal_enu=(0, 0, 1)),
                    top_plane=m.TruncationPlane(point=geo(x, y, 35), normal_enu=(0.05, 0, 1)),
                ),
                standoff=m.Standoff(min_m=6, max_m=8),
                strategy=m.ConstantTiltNormalYawStrategy(tilt_deg=-15),
                processes=(proc(f"t{k}", 2.0, 10.0),),
            )
        )
    insp.append(
        m.Inspection(
            id="duct",
            shape=m.CylinderShape(bottom_center=geo(-60, 0, 5), top_center=geo(-40, 20, 25), radius_m=1.5),
            standoff=m.Standoff(min_m=4, max_m=6),
            strategy=m.NormalStrategy(),
            processes=(proc("d", 1.0, 20.0),),
        )
    )
    insp.append(
        m.Inspection(
            id="hall",
            shape=m.PrismShape(
                base_vertices=(geo(-80, 100, 0), geo(-40, 100, 0), geo(-40, 130, 0), geo(-80, 130, 0)),
                top_offset_enu_m=(0, 0, 12),
            ),
            standoff=m.Standoff(min_m=5, max_m=7),
            strategy=m.NormalStrategy(),
            processes=(proc("h", 2.0, None, ("lateral_faces", "top_face")),),
        )
    )
    insp.append(
        m.Inspection(
            id="line",
            shape=m.CatenaryShape(start=geo(-100, -40, 30), end=geo(100, -40, 30), sag_m=6.0),
            standoff=m.Standoff(min_m=6, max_m=8),
            strategy=m.ConstantTiltYawStrategy(tilt_deg=-40, yaw_deg=0),
            processes=(proc("l", 1.0),),
        )
    )
    for r in range(3):
        y0 = -100.0 - 10 * r
        insp.append(
            m.Inspection(
                id=f"solar-{r}",
                shape=m.PolygonShape(
                    vertices=(
                        geo(-60, y0, 0.5),
                        geo(60, y0, 0.5),
                        geo(60, y0 + 3.46, 2.5),
                        geo(-60, y0 + 3.46, 2.5),
                    )
                ),
                standoff=m.Standoff(min_m=8, max_m=10),
                strategy=m.ConstantTiltYawStrategy(tilt_deg=-60, yaw_deg=0),
                processes=(proc(f"s{r}", 1.5),),
            )
        )
    obstacles = []
    for k in range(20):  # trees and poles scattered between the structures
        x, y = -90 + 17.0 * k, 15.0 + 7.0 * (k % 4)
        obstacles.append(
            m.Obstacle(
                id=f"tree-{k}", shape=m.ConeShape(base_center=geo(x, y, 0), apex=geo(x, y, 9), radius_m=1.5)
            )
        )
    obstacles.append(
        m.Obstacle(
            id="mast",
            shape=m.CylinderShape(bottom_center=geo(120, 130, 0), top_center=geo(120, 130, 50), radius_m=0.5),
        )
    )
    obstacles.append(
        m.Obstacle(
            id="shed",
            shape=m.PyramidShape(
                base_vertices=(geo(140, -60, 0), geo(150, -60, 0), geo(150, -50, 0), geo(140, -50, 0)),
                apex=geo(145, -55, 8),
            ),
        )
    )
    no_fly = (
        m.NoFlyVolume(
            id="road",
            footprint=(
                m.LatLon(
                    latitude_deg=geo(-200, -200, 0).latitude_deg,
                    longitude_deg=geo(-200, -200, 0).longitude_deg,
                ),
                m.LatLon(
                    latitude_deg=geo(-190, -200, 0).latitude_deg,
                    longitude_deg=geo(-190, -200, 0).longitude_deg,
                ),
                m.LatLon(
                    latitude_deg=geo(-190, 200, 0).latitude_deg, longitude_deg=geo(-190, 200, 0).longitude_deg
                ),
            ),
            floor_m=-10,
            ceiling_m=30,
        ),
    )
    return m.MissionSpec(
        id="bench",
        takeoff=m.TakeoffPoint(latitude_deg=ORIGIN[0], longitude_deg=ORIGIN[1], altitude_amsl_m=ORIGIN[2]),
        landing=geo(0, -5, 0),
        vehicle=m.VehicleSpec(id="v", sensors=(m.SensorSpec(id="rgb"),), safety_margin_m=1.0),
        obstacles=tuple(obstacles),
        no_fly_volumes=no_fly,
        inspections=tuple(insp),
    )


def main() -> int:
    mission = build_mission()
    timers = {"strategy": 0.0, "visibility": 0.0}
    counts = {"visibility": 0}
    real_apply, real_check = strategies_mod.apply_strategy, visibility_mod.check_waypoints

    def timed_apply(*a, **k):
        t = time.perf_counter()
        out = real_apply(*a, **k)
        timers["strategy"] += time.perf_counter() - t
        return out

    def timed_check(checks, *a, **k):
        t = time.perf_counter()
        out = real_check(checks, *a, **k)
        timers["visibility"] += time.perf_counter() - t
        counts["visibility"] += len(checks.positions_enu_m)
        return out

    plan_mission(mission)  # warm-up (imports, PROJ database)
    stages: dict[str, float] = {}
    last_t, last_stage = time.perf_counter(), "start"

    def progress(stage: str, fraction: float) -> None:
        nonlocal last_t, last_stage
        now = time.perf_counter()
        stages[last_stage] = stages.get(last_stage, 0.0) + now - last_t
        last_t, last_stage = now, stage

    planner.apply_strategy, planner.check_waypoints = timed_apply, timed_check
    try:
        t0 = time.perf_counter()
        planned = plan_mission(mission, progress=progress)
        total = time.perf_counter() - t0
    finally:
        planner.apply_strategy, planner.check_waypoints = real_apply, real_check
    flight, measurement = planned.flight_plan, planned.measurement_plan
    candidates = counts["visibility"] + sum(1 for r in flight.rejected if r.position_enu_m is None)
    n_wp = sum(1 for w in flight.waypoints if w.role == "inspection")
    sampling_s = stages.get("sampling", math.nan)
    rows = [
        ("inspections", f"{len(mission.inspections)}"),
        ("obstacles + no-fly volumes", f"{len(mission.obstacles) + len(mission.no_fly_volumes)}"),
        ("candidate waypoints", f"{candidates}"),
        ("flown inspection waypoints", f"{n_wp}"),
        ("rejected samples", f"{len(flight.rejected)}"),
        ("sampling+strategy (s)", f"{sampling_s:.3f}"),
        ("sampling+strategy waypoints/s", f"{candidates / sampling_s:,.0f}"),
        (
            "visibility checks (waypoints x colliders)",
            f"{counts['visibility'] * (len(mission.inspections) + len(mission.obstacles) + 1):,}",
        ),
        ("visibility (s)", f"{timers['visibility']:.3f}"),
        ("visibility waypoint checks/s", f"{counts['visibility'] / timers['visibility']:,.0f}"),
        (
            "ordering + legs + messages (s)",
            f"{sum(v for k, v in stages.items() if k in ('ordering', 'legs', 'messages')):.3f}",
        ),
        ("total plan_mission (s)", f"{total:.3f}"),
    ]
    width = max(len(r[0]) for r in rows)
    print(f"{'quantity':<{width}}  value")
    print(f"{'-' * width}  {'-' * 12}")
    for name, value in rows:
        print(f"{name:<{width}}  {value}")
    print(
        f"\nflight plan: {len(flight.waypoints)} waypoints, {flight.total_length_m:,.0f} m; "
        f"measurement plan: {measurement.total_captures} captures"
    )
    visit_orders()
    return 0


def visit_orders() -> None:
    """The examples' visit orders: patterns, the optimiser, and the yardstick within each inspection."""
    print(f"\n{'example':<18} {'pattern m':>10} {'shortest m':>11} {'plan s':>7}   "
          f"{'within inspections: shortest m':>30} {'NN+2-opt m':>11}")
    for path in sorted((Path(__file__).resolve().parents[1] / "examples").glob("*.yaml")):
        mission = load_mission(path)
        pattern = plan_mission(mission.model_copy(update={"visit_order": "pattern"})).flight_plan
        t0 = time.perf_counter()
        shortest = plan_mission(mission.model_copy(update={"visit_order": "shortest"})).flight_plan
        plan_s = time.perf_counter() - t0
        runs: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
        for w in shortest.waypoints:
            if w.role == "inspection" and w.targets:
                runs[w.targets[0].inspection_id].append(w.position_enu_m)
        flown = yardstick = 0.0
        for points in runs.values():
            p = np.asarray(points, dtype=float)
            flown += path_length(p)
            yardstick += (path_length(p[two_opt(p, nearest_neighbour_order(p))]) if len(p) > 2
                          else path_length(p))
        kept = ("  (the plan kept the pattern)"
                if shortest.total_length_m >= pattern.total_length_m - 1e-6 else "")
        print(f"{path.stem:<18} {pattern.total_length_m:10,.0f} {shortest.total_length_m:11,.0f} "
              f"{plan_s:7.2f}   {flown:30,.0f} {yardstick:11,.0f}{kept}")


if __name__ == "__main__":
    raise SystemExit(main())
