"""Benchmark of what users run: ``mds calc`` of each example, CPU time per stage, in a fresh process each.

Run: ``.venv/bin/python bench/examples.py [--runs 3]``. For every ``examples/*.yaml`` a new interpreter
imports the calculation, plans, predicts, translates and writes the outputs as ``mds calc`` does, timing
each stage on its own CPU clock (``time.process_time``: the busy machine does not excuse it) and the
whole on the wall clock; the prediction's real-time factor is predicted flight seconds per CPU-second of
prediction. Prints one row per example (medians over the runs) and a JSON line last. No assertion: the
targets (issue 16: calc of every example under 1 s wall, prediction >= 2,000x real time) are read off.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = r"""
import json, sys, tempfile, time
wall0, cpu0 = time.perf_counter(), time.process_time()
from services.calculation.outputs import load_mission
from services.calculation.pipeline import calculate, write_outputs
cpu_import = time.process_time() - cpu0
marks = {}
def progress(stage, fraction):
    marks.setdefault(stage, time.process_time())
spec = load_mission(sys.argv[1])
start = time.process_time()
products = calculate(spec, progress=progress)
end = time.process_time()
with tempfile.TemporaryDirectory() as out:
    write_outputs(products, out)
cpu_write = time.process_time() - end
planned, mavlink = marks.get("planned", start), marks.get("mavlink", end)
files = marks.get("files", end)
summary = products.prediction.summary if products.prediction is not None else None
print(json.dumps({
    "import_s": cpu_import, "load_s": start - cpu0 - cpu_import, "plan_s": planned - start,
    "predict_s": mavlink - planned, "translate_s": files - mavlink, "outputs_s": end - files,
    "write_s": cpu_write,
    "cpu_s": time.process_time() - cpu0, "wall_s": time.perf_counter() - wall0,
    "flight_s": summary.duration_s if summary is not None else 0.0,
    "waypoints": len(products.plan.flight_plan.waypoints),
}))
"""


def run(example: Path) -> dict[str, float]:
    done = subprocess.run([sys.executable, "-c", CHILD, str(example)], cwd=ROOT, capture_output=True,
                          text=True, timeout=600, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{example.name}: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1, help="runs per example (medians are printed)")
    args = parser.parse_args()
    rows = {}
    print(f"{'example':<18} {'wall s':>7} {'cpu s':>6} {'import':>7} {'plan':>6} {'predict':>8} "
          f"{'mavlink':>8} {'files':>6} {'write':>6} {'flight s':>9} {'x real time':>12}")
    for example in sorted((ROOT / "examples").glob("*.yaml")):
        runs = [run(example) for _ in range(args.runs)]
        row = {k: statistics.median(r[k] for r in runs) for k in runs[0]}
        row["realtime_x"] = row["flight_s"] / row["predict_s"] if row["predict_s"] > 0 else float("inf")
        rows[example.stem] = row
        print(f"{example.stem:<18} {row['wall_s']:7.2f} {row['cpu_s']:6.2f} {row['import_s']:7.2f} "
              f"{row['plan_s']:6.2f} {row['predict_s']:8.2f} {row['translate_s']:8.2f} "
              f"{row['outputs_s']:6.2f} {row['write_s']:6.2f} "
              f"{row['flight_s']:9.0f} {row['realtime_x']:12.0f}")
    print(json.dumps({"runs": args.runs, "examples": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
