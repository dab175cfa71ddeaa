"""Diagnostic: where the prediction and the simulated vehicle differ from PX4, leg by leg, on a golden trace.

Usage: python bench/px4_legs.py [--golden tests/data/px4/hv_tower] [--top 8]

For each flight-plan waypoint of the golden mission: how long PX4 took from its NAV_WAYPOINT item becoming
current to the next waypoint's (approach, hold, captures, delay; from PX4's ``mission_result``), against
the prediction (its departures) and the simulated vehicle (its item completions), grouped by the kind of
leg (take-off, short / long horizontal, vertical, oblique, with a yaw turn, landing). Then the whole
flight as the tests compare it (duration, time-aligned RMS) and PX4's own spread between its two flights.
Prints; never fails on a figure.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "support"))

from px4_golden import Golden, compare, item_durations, load_golden  # noqa: E402

from services.calculation.prediction import predict, resolve_vehicle  # noqa: E402
from services.sim_vehicle.offline import fly_offline  # noqa: E402
from services.sim_vehicle.vehicle import SimVehicleConfig  # noqa: E402
from shared.geodesy import LocalFrame  # noqa: E402
from shared.mavlink.commands import MavCmd  # noqa: E402


def _kind(golden: Golden, wp: int) -> str:
    w, before = golden.plan.waypoints[wp], golden.plan.waypoints[wp - 1]
    d = np.subtract(w.position_enu_m, before.position_enu_m)
    h, v = float(np.hypot(d[0], d[1])), abs(float(d[2]))
    turn = abs((w.yaw_deg - before.yaw_deg + 180.0) % 360.0 - 180.0) > 12.0
    shape = "vertical" if h < 0.5 and v >= 0.5 else "oblique" if v >= 0.5 else "horizontal"
    size = "short" if max(h, v) <= 4.0 else "long"
    return f"{shape} {size}{' +yaw' if turn else ''} ({w.role})"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--golden", default=str(ROOT / "tests" / "data" / "px4" / "hv_tower"))
    parser.add_argument("--top", type=int, default=8, help="the legs with the largest errors to list")
    args = parser.parse_args()
    golden = load_golden(Path(args.golden).name)
    origin = golden.plan.origin
    prediction = predict(golden.plan, golden.measurements, vehicle="px4_sih_quadx", settle_s=golden.settle_s())
    config = SimVehicleConfig(instance=0, gcs_port=None, api_port=None, speed_factor=1.0,
                              home_latitude_deg=origin.latitude_deg, home_longitude_deg=origin.longitude_deg,
                              home_altitude_amsl_m=origin.altitude_amsl_m,
                              **resolve_vehicle("px4_sih_quadx").airframe())
    flight = fly_offline(config, golden.mission)
    frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m)
    print(f"golden {args.golden}: {golden.meta.get('px4')}, {golden.meta.get('px4_sitl')}, "
          f"{golden.meta.get('speed_factor')}x")
    for label, c in (("prediction vs PX4 estimate", compare(golden, prediction.samples.t_s,
                                                           prediction.samples.position_enu_m)),
                     ("simulated vehicle vs PX4 truth", compare(golden, flight.t_s,
                                                                frame.geodetic_to_enu(flight.geodetic), truth=True)),
                     ("PX4 flight 2 vs flight 1", golden.spread())):
        print(f"  {label:32s} duration {c.duration_error_percent:+6.2f} %  RMS {c.rms_3d_m:5.2f} m  "
              f"offset {c.offset_s:+5.2f} s")
    px4 = item_durations(golden)
    dep = prediction.instructions.departure_s
    sim_start = {i.waypoint_index: flight.completed.get(i.seq - 1) for i in golden.mission.items
                 if i.command == MavCmd.NAV_WAYPOINT}
    order = sorted(sim_start)
    sim = {a: sim_start[b] - sim_start[a] for a, b in zip(order, order[1:], strict=False)
           if sim_start[a] is not None and sim_start[b] is not None}
    groups: dict[str, list[tuple[float, float]]] = defaultdict(list)
    rows = []
    for wp, px4_s in sorted(px4.items()):
        if wp not in sim:
            continue
        e_pred, e_sim = dep[wp] - dep[wp - 1] - px4_s, sim[wp] - px4_s
        groups[_kind(golden, wp)].append((e_pred, e_sim))
        rows.append((abs(e_pred) + abs(e_sim), wp, px4_s, e_pred, e_sim))
    print(f"  {'leg kind':34s} {'n':>4s} {'prediction - PX4 (median, worst) s':>36s} {'sim - PX4 s':>22s}")
    for kind, errs in sorted(groups.items()):
        e = np.array(errs)
        print(f"  {kind:34s} {len(e):4d} {np.median(e[:, 0]):+18.3f} {e[np.argmax(np.abs(e[:, 0])), 0]:+8.2f}"
              f" {np.median(e[:, 1]):+14.3f} {e[np.argmax(np.abs(e[:, 1])), 1]:+8.2f}")
    print(f"  the {args.top} legs furthest off:")
    for _, wp, px4_s, e_pred, e_sim in sorted(rows, reverse=True)[: args.top]:
        print(f"    waypoint {wp:4d} {_kind(golden, wp):34s} PX4 {px4_s:6.2f} s  prediction {e_pred:+.2f}  "
              f"sim {e_sim:+.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
