"""Diagnostic: where the prediction and the simulated vehicle differ from PX4, leg by leg, on a golden trace.

Usage: python bench/px4_legs.py [--golden tests/data/px4/hv_tower] [--top 8]

For each flight-plan waypoint of the golden mission: how long PX4 took from taking it up to taking up the
next (approach, hold, captures, delay; from PX4's ``mission_result``; the take-off from the lift-off, the
landing to the touch-down), against the prediction (its departures) and the simulated vehicle (its item
completions), grouped by manoeuvre (``services.drone_interface.legs``: take-off, leg, short leg, corner,
yaw turn, vertical, landing) and PX4's second flight beside them. Then the whole flight as the tests
compare it (duration, time-aligned RMS) and PX4's own spread between its two flights. Prints; never fails
on a figure.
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

from px4_golden import (  # noqa: E402
    compare,
    load_golden,
    model_manoeuvre_durations,
    px4_manoeuvre_durations,
)

from services.calculation.prediction import predict, resolve_vehicle  # noqa: E402
from services.drone_interface.legs import manoeuvres, predicted_starts, waypoint_starts  # noqa: E402
from services.sim_vehicle.offline import fly_offline  # noqa: E402
from services.sim_vehicle.vehicle import SimVehicleConfig  # noqa: E402
from shared.geodesy import LocalFrame  # noqa: E402


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--golden", default=str(ROOT / "tests" / "data" / "px4" / "hv_tower"))
    parser.add_argument("--top", type=int, default=8, help="the legs with the largest errors to list")
    args = parser.parse_args()
    golden = load_golden(Path(args.golden).name)
    origin = golden.plan.origin
    prediction = predict(golden.plan, golden.measurements, vehicle="px4_sih_quadx",
                         settle_s=golden.settle_s())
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
    names = manoeuvres(golden.plan)
    px4 = px4_manoeuvre_durations(golden)
    px4_b = px4_manoeuvre_durations(golden, second=True) if golden.item_started_b_s is not None else {}
    s = prediction.samples
    pred = model_manoeuvre_durations(golden, s.t_s, s.position_enu_m,
                                     predicted_starts(prediction.instructions.departure_s))
    started = {0: float(flight.t_s[0])} | {seq + 1: t for seq, t in flight.completed.items()}
    sim = model_manoeuvre_durations(golden, flight.t_s, frame.geodetic_to_enu(flight.geodetic),
                                    waypoint_starts(golden.mission, started))
    groups: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    rows = []
    for wp, px4_s in sorted(px4.items()):
        if wp not in sim or wp not in pred:
            continue
        e_pred, e_sim, e_b = pred[wp] - px4_s, sim[wp] - px4_s, px4_b.get(wp, np.nan) - px4_s
        groups[names[wp]].append((e_pred, e_sim, e_b))
        rows.append((abs(e_pred) + abs(e_sim), wp, px4_s, e_pred, e_sim, e_b))
    print(f"  {'manoeuvre':10s} {'n':>4s} {'prediction - PX4 (median, worst) s':>36s} {'sim - PX4 s':>22s}"
          f" {'PX4 2nd - 1st s':>22s}")
    for kind, errs in sorted(groups.items()):
        e = np.array(errs)
        cells = [f"{np.median(e[:, k]):+14.3f} {e[np.nanargmax(np.abs(e[:, k])), k]:+8.2f}"
                 if np.isfinite(e[:, k]).any() else f"{'':>23s}" for k in range(3)]
        print(f"  {kind:10s} {len(e):4d}     {cells[0]}  {cells[1]} {cells[2]}")
    print(f"  the {args.top} waypoints furthest off:")
    for _, wp, px4_s, e_pred, e_sim, e_b in sorted(rows, reverse=True)[: args.top]:
        print(f"    waypoint {wp:4d} {names[wp]:10s} PX4 {px4_s:6.2f} s  prediction {e_pred:+.2f}  "
              f"sim {e_sim:+.2f}  PX4's 2nd flight {e_b:+.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
