"""Benchmark of the trajectory predictor: simulated flight seconds per compute second, and memory.

Flies a synthetic ~30-minute tower inspection (take-off, 4 faces x 12 levels of waypoints with 31 s
holds and yaw changes, landing) at a 10 ms step on one core, and prints a table. Target: >= 2,000x
real time. Run: ``.venv/bin/python bench/trajectory.py``.
"""

from __future__ import annotations

import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.calculation.prediction import Route, predict_route


def tower_route(levels: int = 12, hold_s: float = 31.0) -> Route:
    pts, yaws, holds, roles = [[0.0, 0.0, 0.0]], [0.0], [0.0], ["takeoff"]
    faces = [(15.0, 0.0, 270.0), (0.0, 15.0, 180.0), (-15.0, 0.0, 90.0), (0.0, -15.0, 0.0)]
    for level in range(levels):
        z = 5.0 + 4.0 * level
        for x, y, yaw in faces if level % 2 == 0 else faces[::-1]:
            pts.append([x + 30.0, y + 30.0, z])
            yaws.append(yaw)
            holds.append(hold_s)
            roles.append("inspection")
    pts += [[0.0, 0.0, pts[-1][2]], [0.0, 0.0, 0.0]]
    yaws += [0.0, 0.0]
    holds += [0.0, 0.0]
    roles += ["via", "landing"]
    return Route(np.array(pts), np.array(yaws), np.array(holds), tuple(roles))


def main() -> int:
    route = tower_route()
    predict_route(route, vehicle="generic_quad_5kg", dt_s=0.1)  # warm-up (imports, caches)
    rows = []
    for vehicle in ("generic_quad_5kg", "dji_s1000", "parrot_bebop2"):
        runs = []
        for _ in range(5):
            t0 = time.perf_counter()
            _, s, _ = predict_route(route, vehicle=vehicle, dt_s=0.01)
            runs.append(time.perf_counter() - t0)
        median = float(np.median(runs))
        tracemalloc.start()
        predict_route(route, vehicle=vehicle, dt_s=0.01)
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rows.append((vehicle, s.t_s[-1], len(s.t_s), median, s.t_s[-1] / median, peak / 2**20))
    print(f"{'vehicle':<18} {'flight_s':>9} {'samples':>9} {'median_s':>10} {'x_real_time':>12} "
          f"{'peak_MiB':>9}")
    for v, d, n, c, x, mem in rows:
        print(f"{v:<18} {d:>9.1f} {n:>9d} {c:>10.3f} {x:>12.0f} {mem:>9.1f}")
    print("median of 5 runs; target: >= 2000 x real time at dt = 10 ms on one core")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
