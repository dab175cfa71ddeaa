"""Diagnostic: where the prediction and the simulated vehicle differ from PX4, manoeuvre by manoeuvre.

Usage: python bench/px4_legs.py [--golden tests/data/px4/hv_tower] [--top 8]
       python bench/px4_legs.py --flight DIR/run0/cell_tower [--flight ...] [--top 8]

For each flight-plan waypoint: how long PX4 took from taking it up to taking up the next (approach, hold,
captures, delay; from PX4's ``mission_result``; the take-off from the lift-off, the landing to the
touch-down), against the prediction (its departures) and the simulated vehicle (its item completions),
grouped by manoeuvre (``services.drone_interface.legs``: take-off, leg, short leg, corner, yaw turn, climb,
descent, oblique, landing), with the sum of each group's errors: where the flight's time goes.

``--golden``: a golden trace (tests/data/px4), PX4's second flight beside the first, then the whole flight
as the tests compare it (duration, time-aligned RMS). ``--flight``: a PX4 flight kept by
``bench/prediction.py --keep`` (its PX4 ULog, the prediction folder it was flown from, the example it
came from): predicted again with the current model, the parameters read from that PX4, the holds its
mission carried and the heading PX4 stood at when it armed, as ``bench/px4_reevaluate.py`` does. Prints;
never fails on a figure.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "support"))

from px4_golden import (  # noqa: E402
    compare,
    flown_manoeuvre_durations,
    load_golden,
    model_manoeuvre_durations,
    px4_manoeuvre_durations,
    sih_flight,
)

from services.calculation.outputs import load_mission  # noqa: E402
from services.calculation.pipeline import flight_missions  # noqa: E402
from services.calculation.prediction import GuidanceParams, predict  # noqa: E402
from services.drone_interface.legs import manoeuvres, predicted_starts, waypoint_starts  # noqa: E402
from services.drone_interface.ulog import read_ulog  # noqa: E402
from services.sim_vehicle.offline import OfflineFlight  # noqa: E402
from shared.geodesy import LocalFrame  # noqa: E402
from shared.messages.mavlink import MavMission  # noqa: E402
from shared.messages.plan import FlightPlan, MeasurementPlan  # noqa: E402
from shared.messages.trajectory import PredictionSummary  # noqa: E402


def _frame(plan: FlightPlan) -> LocalFrame:
    o = plan.origin
    return LocalFrame(o.latitude_deg, o.longitude_deg, o.altitude_amsl_m)


def _sim(plan: FlightPlan, mission: MavMission) -> tuple[OfflineFlight, dict[int, float]]:
    """The simulated vehicle (SIH's airframe) flying ``mission``, and its per-manoeuvre times."""
    flight = sih_flight(plan, mission)
    return flight, model_manoeuvre_durations(plan, flight.t_s, _frame(plan).geodetic_to_enu(flight.geodetic),
                                             waypoint_starts(mission, flight.item_started_s()))


def _table(plan: FlightPlan, px4: dict[int, float], pred: dict[int, float], sim: dict[int, float],
           px4_b: dict[int, float], top: int) -> None:
    names = manoeuvres(plan)
    groups: dict[str, list[tuple[float, float, float]]] = defaultdict(list)
    rows = []
    for wp, px4_s in sorted(px4.items()):
        if wp not in sim or wp not in pred:
            continue
        e_pred, e_sim, e_b = pred[wp] - px4_s, sim[wp] - px4_s, px4_b.get(wp, np.nan) - px4_s
        groups[names[wp]].append((e_pred, e_sim, e_b))
        rows.append((abs(e_pred) + abs(e_sim), wp, px4_s, e_pred, e_sim, e_b))
    print(f"  {'manoeuvre':10s} {'n':>4s}   {'prediction - PX4 s: median, worst, sum':>38s}"
          f"   {'sim - PX4 s':>27s}   {'PX4 2nd - 1st s':>27s}")
    for kind, errs in sorted(groups.items()):
        e = np.array(errs)
        cells = [f"{np.median(e[:, k]):+9.3f} {e[np.nanargmax(np.abs(e[:, k])), k]:+8.2f} "
                 f"{np.sum(e[:, k]):+8.2f}" if np.isfinite(e[:, k]).any() else f"{'':>27s}" for k in range(3)]
        print(f"  {kind:10s} {len(e):4d}   {cells[0]:>38s}   {cells[1]}   {cells[2]}")
    print(f"  the {top} waypoints furthest off:")
    for _, wp, px4_s, e_pred, e_sim, e_b in sorted(rows, reverse=True)[:top]:
        print(f"    waypoint {wp:4d} {names[wp]:10s} PX4 {px4_s:6.2f} s  prediction {e_pred:+.2f}  "
              f"sim {e_sim:+.2f}  PX4's 2nd flight {e_b:+.2f}")


def golden_report(folder: Path, top: int) -> None:
    golden = load_golden(folder.name)
    prediction = predict(golden.plan, golden.measurements, vehicle="px4_sih_quadx",
                         guidance=golden.guidance(), settle_s=golden.settle_s())
    flight, sim = _sim(golden.plan, golden.mission)
    frame = _frame(golden.plan)
    print(f"golden {folder}: {golden.meta.get('px4')}, {golden.meta.get('px4_sitl')}, "
          f"{golden.meta.get('speed_factor')}x")
    for label, c in (("prediction vs PX4 estimate", compare(golden, prediction.samples.t_s,
                                                           prediction.samples.position_enu_m)),
                     ("simulated vehicle vs PX4 truth",
                      compare(golden, flight.t_s, frame.geodetic_to_enu(flight.geodetic), truth=True)),
                     ("PX4 flight 2 vs flight 1", golden.spread())):
        print(f"  {label:32s} duration {c.duration_error_percent:+6.2f} %  RMS {c.rms_3d_m:5.2f} m  "
              f"offset {c.offset_s:+5.2f} s")
    s = prediction.samples
    pred = model_manoeuvre_durations(golden.plan, s.t_s, s.position_enu_m,
                                     predicted_starts(prediction.instructions.departure_s))
    px4_b = px4_manoeuvre_durations(golden, second=True) if golden.item_started_b_s is not None else {}
    _table(golden.plan, px4_manoeuvre_durations(golden), pred, sim, px4_b, top)


def flight_report(flight: Path, top: int) -> None:
    source = flight / "prediction"
    plan = FlightPlan.model_validate_json((source / "flight_plan.json").read_text())
    measurements = MeasurementPlan.model_validate_json((source / "measurement_plan.json").read_text())
    summary = PredictionSummary.model_validate_json((source / "summary.json").read_text())
    read = json.loads((source / "guidance.json").read_text())["parameters"]
    guidance = GuidanceParams.from_px4_params(read)
    spec = load_mission(ROOT / "examples" / f"{flight.name}.yaml")
    vehicle = spec.vehicle.model_copy(update={"id": "1", "model": "px4_sih_quadx"})
    spec = spec.model_copy(update={"vehicle": vehicle})
    (mission,) = flight_missions(plan, measurements, spec, summary)
    flown = [int(i["command"]) for i in json.loads((source / "mission.plan").read_text())["mission"]["items"]]
    if flown != [i.command for i in mission.items]:
        print(f"{flight}: the mission translated again differs from the one flown (mission.plan): skipped")
        return
    logs = sorted((flight / "px4" / "log").glob("*/*.ulg"))
    if not logs:
        print(f"{flight}: no PX4 ULog under px4/log: skipped")
        return
    log = read_ulog(logs[-1])
    if log.armed_time_s is None:
        print(f"{flight}: PX4 never armed in {logs[-1]}: skipped")
        return
    plan = plan.standing_at(float(np.interp(log.armed_time_s, log.time_s, log.heading_deg)))
    prediction = predict(plan, measurements, vehicle="px4_sih_quadx", guidance=guidance,
                         settle_s=list(summary.settle_s) or None)
    px4 = flown_manoeuvre_durations(plan, mission, log.time_s, _frame(plan).geodetic_to_enu(log.geodetic),
                                    log.item_started_s, log.armed_time_s)
    s = prediction.samples
    pred = model_manoeuvre_durations(plan, s.t_s, s.position_enu_m,
                                     predicted_starts(prediction.instructions.departure_s))
    _, sim = _sim(plan, mission)
    total = {k: sum(d.values()) for k, d in (("PX4", px4), ("prediction", pred), ("sim", sim))}
    print(f"flight {flight}: {log.software}; lift-off to touch-down PX4 {total['PX4']:.1f} s, prediction "
          f"{total['prediction']:.1f} s, sim {total['sim']:.1f} s")
    _table(plan, px4, pred, sim, {}, top)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--golden", default=None,
                        help="a golden trace folder (default tests/data/px4/hv_tower)")
    parser.add_argument("--flight", action="append", default=[],
                        help="a PX4 flight kept by bench/prediction.py --keep (DIR/run<k>/<mission>); "
                        "repeatable")
    parser.add_argument("--top", type=int, default=8, help="the waypoints with the largest errors to list")
    args = parser.parse_args()
    if args.golden or not args.flight:
        golden_report(Path(args.golden or ROOT / "tests" / "data" / "px4" / "hv_tower"), args.top)
    for flight in args.flight:
        flight_report(Path(flight), args.top)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
