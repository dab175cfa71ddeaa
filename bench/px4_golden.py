"""Record a golden trace: fly an example mission on PX4 v1.16 SITL and keep what PX4 did, compactly.

Usage: MDS_PX4_SITL=../shared/px4-sitl/run-px4 python bench/px4_golden.py --mission hv_tower \
           --out tests/data/px4/hv_tower [--speed 5] [--rate 5] [--full-log]

``--mission`` is an example's name or a mission file (``bench/missions/px4_manoeuvres.yaml``: one manoeuvre
of each kind, recorded with ``--rate 10 --full-log`` as tests/data/px4/manoeuvres).

Writes into ``--out``:

* ``flight_plan.json``, ``measurement_plan.json``: the plan the mission was translated from;
* ``mission.json``: the MAVLink mission PX4 flew (``MavMission``: every item, its holds and radii);
* ``trace.csv``, ``trace_b.csv``: two flights of it, PX4's log at ``--rate`` Hz of its clock — ``t_s``
  (since PX4's boot), its position estimate and the simulated airframe's true position in the plan's ENU
  frame (m), its heading (deg);
* ``items.csv``, ``items_b.csv``: when each mission item became current in each flight (``seq``,
  ``started_s``);
* ``mission.yaml``: the mission file, when ``--mission`` named one;
* ``meta.json``: PX4's version, the speed factor, when it armed in each flight.

The two flights give PX4's own run-to-run spread, the bound where it is larger than issue 13's target.

The predictor and the simulated vehicle are checked against these files by the tests
(``tests/support/px4_golden.py``): a fidelity claim holds only against PX4 itself.
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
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
from shared.px4_sitl import GUIDANCE_TOPICS, Px4Sitl, px4_sitl_path

ROOT = Path(__file__).resolve().parents[1]
FULL_LOG = {**GUIDANCE_TOPICS, "vehicle_global_position_groundtruth": 0}
"""``--full-log``: every publication of the guidance chain, and SIH's true position beside the estimate."""


def _trace(log: UlogTrack, frame: LocalFrame, path: Path, rate_hz: float) -> float:
    """PX4's log at ``rate_hz`` from 5 s before arming; returns the arming time."""
    armed = log.armed_time_s if log.armed_time_s is not None else float(log.time_s[0])
    grid = np.arange(armed - 5.0, float(log.time_s[-1]), 1.0 / rate_hz)
    est = frame.geodetic_to_enu(np.column_stack(
        [np.interp(grid, log.time_s, log.geodetic[:, k]) for k in range(3)]))
    if log.truth_geodetic is not None and log.truth_time_s is not None:
        truth = frame.geodetic_to_enu(np.column_stack(
            [np.interp(grid, log.truth_time_s, log.truth_geodetic[:, k]) for k in range(3)]))
    else:
        truth = np.full_like(est, np.nan)
    heading = np.degrees(np.interp(grid, log.time_s, np.unwrap(np.radians(log.heading_deg)))) % 360.0
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["t_s", "east_m", "north_m", "up_m", "true_east_m", "true_north_m", "true_up_m",
                    "heading_deg"])
        for k in range(len(grid)):
            w.writerow([f"{grid[k]:.2f}", *(f"{v:.3f}" for v in est[k]), *(f"{v:.3f}" for v in truth[k]),
                        f"{heading[k]:.1f}"])
    return armed


def _fly(run_px4: Path, products: CalcProducts, takeoff: tuple[float, float, float], speed: float,
         work: Path, full_log: bool) -> UlogTrack:
    px4 = Px4Sitl(run_px4, instance=3, home_deg_m=takeoff, speed=speed, workdir=work,
                  logged_topics=FULL_LOG if full_log else None)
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
    parser.add_argument("--mission", default="hv_tower",
                        help="an example's name (examples/NAME.yaml) or a mission file")
    parser.add_argument("--out", required=True, help="folder for the golden files")
    parser.add_argument("--speed", type=float, default=5.0, help="PX4's lockstep speed factor")
    parser.add_argument("--rate", type=float, default=5.0,
                        help="samples per second of PX4's clock in the traces")
    parser.add_argument("--full-log", action="store_true",
                        help="log every publication (PX4 logs its position at 5-10 Hz by default)")
    parser.add_argument("--ulog", action="append", default=[],
                        help="use these PX4 logs of the mission (two: PX4's spread) instead of flying it")
    args = parser.parse_args()
    run_px4, why = px4_sitl_path()
    if run_px4 is None and not args.ulog:
        raise SystemExit(f"px4_golden: {why}")
    source = Path(args.mission) if args.mission.endswith((".yaml", ".yml", ".json")) else None
    spec = load_mission(source if source is not None else ROOT / "examples" / f"{args.mission}.yaml")
    spec = spec.model_copy(
        update={"vehicle": spec.vehicle.model_copy(update={"id": "1", "model": "px4_sih_quadx"})})
    products = calculate(spec)
    if len(products.missions) != 1:
        raise SystemExit(
            f"px4_golden: {args.mission} needs {len(products.missions)} flights; one is recorded")
    mission = products.missions[0]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t = spec.takeoff
    takeoff = (t.latitude_deg, t.longitude_deg, t.altitude_amsl_m)
    if args.ulog:
        logs = [read_ulog(p) for p in args.ulog]
    else:
        assert run_px4 is not None  # refused above without --ulog
        with tempfile.TemporaryDirectory() as tmp:
            logs = [_fly(run_px4, products, takeoff, args.speed, Path(tmp) / f"px4-{k}", args.full_log)
                    for k in range(2)]
    origin = products.plan.flight_plan.origin
    frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m)
    armed = _trace(logs[0], frame, out / "trace.csv", args.rate)
    armed_b = _trace(logs[1], frame, out / "trace_b.csv", args.rate) if len(logs) > 1 else None
    log = logs[0]
    for flown, name in zip(logs, ("items.csv", "items_b.csv"), strict=False):
        with (out / name).open("w", newline="") as f:
            w = csv.writer(f)
            w.writerow(["seq", "started_s"])
            for seq, when in sorted(flown.item_started_s.items()):
                w.writerow([seq, f"{when:.3f}"])
    (out / "mission.json").write_text(mission.model_dump_json(indent=1))
    if source is not None:
        shutil.copyfile(source, out / "mission.yaml")
    for name in ("flight_plan.json", "measurement_plan.json"):
        content = products.files[name]
        (out / name).write_text(content if isinstance(content, str) else content.decode())
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    (out / "meta.json").write_text(json.dumps({
        "mission": spec.id if source is not None else args.mission, "px4": log.software,
        "px4_sitl": "PX4 v1.16.0 SITL, SIH sihsim_quadx (10040)",
        "speed_factor": args.speed, "armed_time_s": armed, "armed_time_b_s": armed_b, "rate_hz": args.rate,
        "mds_commit": commit,
        "predicted_at_recording_s": products.prediction.summary.duration_s if products.prediction else None,
    }, indent=1))
    print(f"wrote {out}: {len(logs)} PX4 flights, {len(log.item_started_s)} items; {log.software}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
