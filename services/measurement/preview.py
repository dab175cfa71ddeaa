"""Pre-flight preview (the paper's Flight Generator, 3.4.3): the simulated camera along the predicted flight.

:func:`preview` calculates the mission (plans and predicted trajectory), samples the trajectory at
``frames`` evenly spaced times, renders the first sensor's view from each sample (position, yaw, gimbal
tilt of the prediction) and a third-person view from beside the take-off point looking at the vehicle
(drawn as a marker), and writes ``camera_NNNN.png``, ``takeoff_NNNN.png``, two animated GIFs and an
``index.html`` player of the frames.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from services.calculation.outputs import load_mission
from services.calculation.pipeline import calculate
from services.measurement.camera import CameraIntrinsics, CameraPose
from services.measurement.render import Renderer, save_png
from services.measurement.scene import build_scene
from shared.geodesy import as_xyz, direction_enu_to_yaw_tilt_deg

__all__ = ["preview"]

Progress = Callable[[str, float], None]

_PLAYER = """<!doctype html><html><head><meta charset="utf-8"><title>MDS preview {mission}</title>
<style>body{{font-family:sans-serif;background:#222;color:#eee}} img{{width:48%;margin:0.5%}}</style></head>
<body><h3>{mission}: simulated camera (left) and view from the take-off point (right)</h3>
<div><img id="cam"><img id="tp"></div>
<div><button id="play">pause</button>
<input id="seek" type="range" min="0" max="{last}" value="0" style="width:70%">
<span id="info"></span></div>
<script>
const times = {times};
let k = 0, playing = true;
const cam = document.getElementById('cam'), tp = document.getElementById('tp');
const seek = document.getElementById('seek'), info = document.getElementById('info');
function show() {{ const n = String(k).padStart(4, '0'); cam.src = 'camera_' + n + '.png';
  tp.src = 'takeoff_' + n + '.png'; seek.value = k; info.textContent = 't = ' + times[k].toFixed(1) + ' s'; }}
document.getElementById('play').onclick = e => {{ playing = !playing;
  e.target.textContent = playing ? 'pause' : 'play'; }};
seek.oninput = () => {{ k = Number(seek.value); show(); }};
setInterval(() => {{ if (playing) {{ k = (k + 1) % times.length; show(); }} }}, 200);
show();
</script></body></html>
"""


def preview(
    mission_path: Path,
    out_dir: Path,
    *,
    frames: int | None,
    width: int,
    height: int,
    progress: Progress | None = None,
) -> list[Path]:
    """Render the pre-flight preview of a mission file into ``out_dir``; return the files written.

    Parameters
    ----------
    mission_path : a mission YAML or JSON file.
    out_dir : created if missing.
    frames : number of frames along the predicted trajectory (None: one per 2 s of flight, at most 300).
    width, height : image size (px).
    progress : optional ``callback(stage, fraction)``.

    Raises
    ------
    InputError
        The mission cannot be read, planned or predicted.
    """
    report = progress or (lambda stage, fraction: None)
    mission = load_mission(mission_path)
    products = calculate(mission, progress=lambda stage, f: report(stage, 0.3 * f))
    if products.prediction is None:  # pragma: no cover - calculate predicts by default
        raise RuntimeError("the calculation returned no predicted trajectory")
    s = products.prediction.samples
    duration = float(s.t_s[-1] - s.t_s[0])
    n = frames if frames is not None else int(min(300, max(2, duration // 2.0)))
    n = max(1, n)
    times = np.linspace(float(s.t_s[0]), float(s.t_s[-1]), n)
    idx = np.clip(np.searchsorted(s.t_s, times), 0, len(s.t_s) - 1)
    scene = build_scene(mission)
    renderer = Renderer(scene)
    sensor = mission.vehicle.sensors[0]
    k_cam = CameraIntrinsics.from_fov(width, height, sensor.horizontal_fov_deg, sensor.vertical_fov_deg)
    k_tp = CameraIntrinsics.from_fov(width, height, 60.0)
    observer = np.array([0.0, -3.0, 1.7])  # a pilot standing 3 m south of the take-off point
    out_dir = Path(out_dir)
    written: list[Path] = []
    cam_frames, tp_frames = [], []
    marker = _marker_renderer(scene)
    for j, i in enumerate(idx):
        pos = s.position_enu_m[i]
        pose = CameraPose(
            as_xyz(pos), float(s.yaw_deg[i]) % 360.0, float(np.clip(s.tilt_deg[i], -90, 90))
        )
        rgb = renderer.render(k_cam, pose).rgb
        yaw, tilt = direction_enu_to_yaw_tilt_deg(pos - observer)
        tp_pose = CameraPose(as_xyz(observer), float(yaw), float(np.clip(tilt, -89.0, 89.0)))
        tp_rgb = marker(k_tp, tp_pose, pos)
        written.append(save_png(out_dir / f"camera_{j:04d}.png", rgb))
        written.append(save_png(out_dir / f"takeoff_{j:04d}.png", tp_rgb))
        cam_frames.append(rgb)
        tp_frames.append(tp_rgb)
        report("frames", 0.3 + 0.65 * (j + 1) / n)
    from PIL import Image

    for name, images in (("camera.gif", cam_frames), ("takeoff.gif", tp_frames)):
        pil = [Image.fromarray(f) for f in images]
        path = out_dir / name
        pil[0].save(path, save_all=True, append_images=pil[1:], duration=200, loop=0)
        written.append(path)
    html = out_dir / "index.html"
    html.write_text(_PLAYER.format(mission=mission.id, last=n - 1, times=[round(float(t), 2) for t in times]))
    written.append(html)
    report("done", 1.0)
    return written


def _marker_renderer(scene: object) -> Callable[[CameraIntrinsics, CameraPose, np.ndarray], np.ndarray]:
    """Render the scene from the take-off point and draw the vehicle as a red dot (min 5 px)."""
    renderer = Renderer(scene)  # type: ignore[arg-type]

    def draw(k: CameraIntrinsics, pose: CameraPose, vehicle_enu: np.ndarray) -> np.ndarray:
        frame = renderer.render(k, pose)
        rgb = frame.rgb.copy()
        cam = pose.enu_to_cam(vehicle_enu[None, :])
        if cam[0, 2] > 0.1:
            u, v = k.project(cam)[0]
            r = max(2, round(0.5 * k.fx_px / cam[0, 2]))
            jj, ii = np.ogrid[: k.height_px, : k.width_px]
            dot = (ii + 0.5 - u) ** 2 + (jj + 0.5 - v) ** 2 <= r * r
            rgb[dot] = (230, 30, 30)
        return rgb

    return draw
