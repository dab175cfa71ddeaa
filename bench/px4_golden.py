"""Record a golden trace: fly an example mission on PX4 v1.16 SITL and keep what PX4 did, compactly.

Usage: MDS_PX4_SITL=../shared/px4-sitl/run-px4 python bench/px4_golden.py --mission hv_tower \
           --out tests/data/px4/hv_tower [--speed 5]

Writes into ``--out``:

* ``flight_plan.json``, ``measurement_plan.json``: the plan the mission was translated from;
* ``mission.json``: the MAVLink mission PX4 flew (``MavMission``: every item, its holds and radii);
* ``trace.csv``, ``trace_b.csv``: two flights of it, PX4's log at 5 Hz of its clock — ``t_s`` (since PX4's boot), its position estimate and the
  simulated airframe's true position in the plan's ENU frame (m), its heading (deg);
* ``items.csv``: when each mission item became current in the first flight (``seq``, ``started_s``);
* ``meta.json``: PX4's version, the speed factor, when it armed in each flight.

The two flights give PX4's own run-to-run spread, the bound where it is larger than issue 13's target.

The predictor and the simulated vehicle are checked against these files by the tests
(``tests/support/px4_golden.py``): a fidelity claim holds only against PX4 itself.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.calculation.outputs import load_mission
from services.calculation.pipeline import CalcProducts, calculate
from services.drone_interface.flight import fly_recorded
from services.drone_interface.ulog import UlogTrack, read_ulog
from shared.geodesy import LocalFrame
from shared.px4_sitl import Px4Sitl, px4_sitl_path

ROOT = Path(__file__).resolve().parents[1]
RATE_HZ = 5.0


def _trace(log: UlogTrack, frame: LocalFrame, path: Path) -> float:
    """PX4's log at RATE_HZ from 5 s before arming; returns the arming time."""
    armed = log.armed_time_s if log.armed_time_s is not None else float(log.time_s[0])
    grid = np.arange(armed - 5.0, float(log.time_s[-1]), 1.0 / RATE_HZ)
    est = frame.geodetic_to_enu(np.column_stack([np.interp(grid, log.time_s, log.geodetic[:, k]) for k in range(3)]))
    if log.truth_geodetic is not None and log.truth_time_s is not None:
        truth = frame.geodetic_to_enu(np.column_stack(
            [np.interp(grid, log.truth_time_s, log.truth_geodetic[:, k]) for k in range(3)]))
    else:
        truth = np.full_like(est, np.nan)
    heading = np.degrees(np.interp(grid, log.time_s, np.unwrap(np.radians(log.heading_deg)))) % 360.0
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "east_m", "north_m", "up_m", "true_east_m", "true_north_m", "true_up_m", "heading_deg"])
        for k in range(len(grid)):
            w.writerow([f"{grid[k]:.2f}", *(f"{v:.3f}" for v in est[k]), *(f"{v:.3f}" for v in truth[k]),
                        f"{heading[k]:.1f}"])
    return armed


def _fly(run_px4: Path, products: CalcProducts, takeoff: tuple[float, float, float], speed: float,
         work: Path) -> UlogTrack:
    px4 = Px4Sitl(run_px4, instance=3, home_deg_m=takeoff, speed=speed, workdir=work)
    with px4:
        predicted = products.prediction.summary.duration_s if products.prediction else 600.0
        result = fly_recorded(f"udpin:127.0.0.1:{px4.api_port}", products.missions[0], work / "flight.mcap",
                              flight_timeout_s=3 * predicted / speed + 120)
        if not result.landed:
            raise SystemExit(f"px4_golden: the flight failed: {result.error}")
        px4.stop()
        return read_ulog(px4.ulogs()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--mission", default="hv_tower", help="an example's name (examples/NAME.yaml)")
    parser.add_argument("--out", required=True, help="folder for the golden files")
    parser.add_argument("--speed", type=float, default=5.0, help="PX4's lockstep speed factor")
    parser.add_argument("--ulog", action="append", default=[],
                        help="use these PX4 logs of the mission (two: PX4's spread) instead of flying it")
    args = parser.parse_args()
    run_px4, why = px4_sitl_path()
    if run_px4 is None and not args.ulog:
        raise SystemExit(f"px4_golden: {why}")
    spec = load_mission(ROOT / "examples" / f"{args.mission}.yaml")
    spec = spec.model_copy(update={"vehicle": spec.vehicle.model_copy(update={"id": "1", "model": "px4_sih_quadx"})})
    products = calculate(spec)
    if len(products.missions) != 1:
        raise SystemExit(f"px4_golden: {args.mission} needs {len(products.missions)} flights; one is recorded")
    mission = products.missions[0]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t = spec.takeoff
    takeoff = (t.latitude_deg, t.longitude_deg, t.altitude_amsl_m)
    if args.ulog:
        logs = [read_ulog(p) for p in args.ulog]
    else:
        with tempfile.TemporaryDirectory() as tmp:
            logs = [_fly(run_px4, products, takeoff, args.speed, Path(tmp) / f"px4-{k}") for k in range(2)]
    origin = products.plan.flight_plan.origin
    frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m)
    armed = _trace(logs[0], frame, out / "trace.csv")
    armed_b = _trace(logs[1], frame, out / "trace_b.csv") if len(logs) > 1 else None
    log = logs[0]
    with (out / "items.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["seq", "started_s"])
        for seq, when in sorted(log.item_started_s.items()):
            w.writerow([seq, f"{when:.3f}"])
    (out / "mission.json").write_text(mission.model_dump_json(indent=1))
    for name in ("flight_plan.json", "measurement_plan.json"):
        content = products.files[name]
        (out / name).write_text(content if isinstance(content, str) else content.decode())
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    (out / "meta.json").write_text(json.dumps({
        "mission": args.mission, "px4": log.software, "px4_sitl": "PX4 v1.16.0 SITL, SIH sihsim_quadx (10040)",
        "speed_factor": args.speed, "armed_time_s": armed, "armed_time_b_s": armed_b, "rate_hz": RATE_HZ,
        "mds_commit": commit,
        "predicted_at_recording_s": products.prediction.summary.duration_s if products.prediction else None,
    }, indent=1))
    print(f"wrote {out}: {len(logs)} PX4 flights, {len(log.item_started_s)} items; {log.software}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
