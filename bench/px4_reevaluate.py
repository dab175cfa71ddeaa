"""Diagnostic: predict PX4 flights kept by ``bench/prediction.py --keep`` again with the current model.

Usage: python bench/px4_reevaluate.py DIR [DIR ...]

A change to the prediction is judged on PX4's flights without flying them again (an hour of PX4 at 5x
for the six examples twice; this takes about a minute). For each kept flight (``DIR/run<k>/<mission>/``:
its ``flight.mcap`` and the ``prediction/`` folder it was flown from), the flight plan and measurement
plan it was flown with are predicted again with the parameters read from that PX4 (``guidance.json``),
the holds its mission carried (NAV_WAYPOINT param 1 of ``mission.plan``) and the heading PX4 stood at
when it armed (from its ULog, when kept), and the recording is
evaluated against that prediction as ``bench/prediction.py`` evaluates it. Prints one row per flight and
the mean RMS, then PX4's own run-to-run spread for every pair of kept flights that flew the same mission
file (``mission.plan`` byte for byte: the holds depend on the model a plan was made with, so flights from
different sessions are often different missions); never fails on a figure.
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from prediction import run_spread  # type: ignore[import-not-found]  # bench/prediction.py, beside it

from services.calculation.prediction import GuidanceParams, predict
from services.calculation.prediction.outputs import prediction_files
from services.drone_interface.evaluation import evaluate
from services.drone_interface.ulog import read_ulog
from shared.errors import InputError
from shared.files import write_files_atomically
from shared.mavlink.commands import MavCmd
from shared.messages.plan import FlightPlan, MeasurementPlan

LIFTOFF_M = 1.0  # as bench/prediction.py


def reevaluate(flight: Path) -> tuple[float, float, float] | str:
    """(duration error %, 3-D RMS m, alignment offset s) of one kept flight, or why it cannot be."""
    source = flight / "prediction"
    plan = FlightPlan.model_validate_json((source / "flight_plan.json").read_text())
    measurements = MeasurementPlan.model_validate_json((source / "measurement_plan.json").read_text())
    read = json.loads((source / "guidance.json").read_text())["parameters"]
    guidance = GuidanceParams.from_px4_params(read)
    items = json.loads((source / "mission.plan").read_text())["mission"]["items"]
    holds = [float(item["params"][0] or 0.0) for item in items if item.get("command") == MavCmd.NAV_WAYPOINT]
    middle = plan.waypoints[1:-1]
    if len(holds) != len(middle):
        return f"{len(holds)} NAV_WAYPOINT items for {len(middle)} waypoints: not one flight of the plan"
    settle = [0.0] * len(plan.waypoints)
    for waypoint, hold in zip(middle, holds, strict=True):
        settle[waypoint.index] = hold
    logs = sorted((flight / "px4" / "log").glob("*/*.ulg"))
    if logs:  # the heading PX4 stood at: it climbs at it and turns at the first waypoint
        log = read_ulog(logs[-1])
        if log.armed_time_s is not None:
            plan = plan.standing_at(float(np.interp(log.armed_time_s, log.time_s, log.heading_deg)))
    prediction = predict(plan, measurements, vehicle="px4_sih_quadx", guidance=guidance, settle_s=settle)
    with tempfile.TemporaryDirectory() as tmp:
        again = Path(tmp) / "prediction"
        shutil.copytree(source, again)
        write_files_atomically(again, prediction_files(prediction))
        try:
            report = evaluate(flight / "flight.mcap", again, Path(tmp) / "evaluation",
                              liftoff_threshold_m=LIFTOFF_M)
        except InputError as exc:
            return str(exc)
    assert report.duration.error_percent is not None
    return report.duration.error_percent, report.position.rms_3d_m, report.alignment.time_offset_s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folders", nargs="+", help="folders written by bench/prediction.py --keep")
    args = parser.parse_args()
    print(f"  {'mission':18s} {'run':5s} {'dur_err':>8s} {'rms_3d':>7s} {'offset':>7s}", flush=True)
    rms = []
    same_mission: dict[tuple[str, str], list[Path]] = {}
    for folder in map(Path, args.folders):
        for flight in sorted(folder.glob("run*/*/flight.mcap")):
            digest = hashlib.sha256((flight.parent / "prediction" / "mission.plan").read_bytes()).hexdigest()
            same_mission.setdefault((flight.parent.name, digest), []).append(flight.parent)
            row = reevaluate(flight.parent)
            name, run = flight.parent.name, flight.parent.parent.name
            if isinstance(row, str):
                print(f"  {name:18s} {run:5s} skipped: {row}", flush=True)
                continue
            rms.append(row[1])
            print(f"  {name:18s} {run:5s} {row[0]:+7.2f}% {row[1]:6.2f}m {row[2]:+6.2f}s", flush=True)
    if rms:
        print(f"  {len(rms)} flights: mean 3-D RMS {np.mean(rms):.2f} m, median {np.median(rms):.2f} m")
    for (name, _), flights in sorted(same_mission.items()):
        for a, b in itertools.combinations(flights, 2):
            spread_pct, spread_m = run_spread(a / "flight.mcap", b / "flight.mcap", a / "prediction")
            print(f"  {name:18s} PX4 run-to-run spread {b.parent} vs {a.parent}: "
                  f"duration {spread_pct:+.2f} %, 3-D RMS {spread_m:.2f} m", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
