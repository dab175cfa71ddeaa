"""Benchmark of the simulated-sensor renderer: frames/s at 640x480 for the complex example mission.

Renders the optical (and, separately, thermal) view from every k-th inspection waypoint of
``examples/complex.yaml`` and reports frames per second, without file writing.

    python bench/render.py [--frames N] [--width 640] [--height 480]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from services.calculation.outputs import load_mission
from services.calculation.planner import plan_mission
from services.measurement.camera import CameraIntrinsics, CameraPose
from services.measurement.render import Renderer
from services.measurement.scene import build_scene

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=60)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--mission", type=Path, default=ROOT / "examples" / "complex.yaml")
    args = parser.parse_args(argv)
    mission = load_mission(args.mission)
    plan = plan_mission(mission).flight_plan
    scene = build_scene(mission)
    renderer = Renderer(scene)
    k = CameraIntrinsics.from_fov(args.width, args.height, mission.vehicle.sensors[0].horizontal_fov_deg)
    wps = [w for w in plan.waypoints if w.role == "inspection"]
    step = max(1, len(wps) // args.frames)
    poses = [CameraPose(w.position_enu_m, w.yaw_deg, w.tilt_deg) for w in wps[::step]][: args.frames]
    renderer.render(k, poses[0])  # warm-up
    t0 = time.perf_counter()
    for pose in poses:
        _ = renderer.render(k, pose).rgb  # the optical image is computed on access
    optical = len(poses) / (time.perf_counter() - t0)
    t0 = time.perf_counter()
    for pose in poses:
        renderer.render(k, pose).thermal_rgb()
    thermal = len(poses) / (time.perf_counter() - t0)
    print(f"scene: {len(scene.triangles_enu_m)} triangles, {len(scene.segments_enu_m)} curve segments")
    print(
        f"optical {args.width}x{args.height}: {optical:.1f} frames/s ({1000 / optical:.1f} ms/frame, "
        f"{len(poses)} frames)"
    )
    print(f"thermal {args.width}x{args.height}: {thermal:.1f} frames/s ({1000 / thermal:.1f} ms/frame)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
