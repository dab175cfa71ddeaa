"""Simulated sensors: turn a :class:`CaptureOrder` into an image file, its georeference and a Measurement.

Each measurement is ``<dir>/<seq>_<sensor>_wp<waypoint>_<capture>.png`` plus a sidecar ``.json`` holding
the :class:`~shared.messages.measurement.Measurement` (time stamp, position, attitude, sampling point ids
seen). Optical sensors and video write the shaded image (video: one frame per planned capture, no
encoded stream); thermal sensors write the temperature map coloured on :data:`THERMAL_SCALE_C` and the
raw temperatures (°C, float32) as ``.npy`` beside it.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from services.calculation.planner import mission_frame
from services.measurement.camera import CameraIntrinsics, CameraPose
from services.measurement.controller import CaptureOrder
from services.measurement.render import THERMAL_SCALE_C, Frame, Renderer, save_png
from services.measurement.scene import build_scene
from shared.geodesy import wrap_deg_360
from shared.messages.measurement import Measurement, sampling_point_id
from shared.messages.mission import MissionSpec

__all__ = ["SensorSuite"]


class SensorSuite:
    """The simulated sensors of one mission's vehicle, writing under ``out_dir``."""

    def __init__(
        self,
        mission: MissionSpec,
        vehicle_id: str,
        out_dir: Path,
        *,
        width_px: int = 640,
        height_px: int = 480,
    ) -> None:
        self.mission = mission
        self.vehicle_id = vehicle_id
        self.out_dir = Path(out_dir)
        self.frame = mission_frame(mission)
        self.renderer = Renderer(build_scene(mission))
        self.intrinsics = {
            s.id: CameraIntrinsics.from_fov(width_px, height_px, s.horizontal_fov_deg, s.vertical_fov_deg)
            for s in mission.vehicle.sensors
        }

    def render(self, order: CaptureOrder) -> Frame:
        pose = CameraPose(order.position_enu_m, order.yaw_deg, order.tilt_deg)
        return self.renderer.render(self.intrinsics[order.slot.sensor_id], pose)

    def path_of(self, order: CaptureOrder, seq: int) -> Path:
        """The image file of capture ``seq`` (its sidecar: the same name, ``.json``)."""
        slot = order.slot
        return (self.out_dir
                / f"{seq:05d}_{slot.sensor_id}_wp{slot.waypoint_index:04d}_{slot.capture_index}.png")

    def capture(self, order: CaptureOrder, mission_id: str, seq: int) -> Measurement:
        """Render, save and describe capture number ``seq`` (the files are written anew if they exist:
        rendering is deterministic, so a capture rendered again after a restart gives the same)."""
        slot = order.slot
        frame = self.render(order)
        targets = order.planned_targets
        seen: Sequence[bool] | np.ndarray = (
            frame.visible(np.array([t.point_enu_m for t in targets]).reshape(-1, 3)) if targets else [])
        image_path = self.path_of(order, seq)
        stem = image_path.stem
        if slot.sensor_kind == "thermal":
            save_png(image_path, frame.thermal_rgb())
            np.save(self.out_dir / f"{stem}_temperature_c.npy", frame.temperature_c.astype(np.float32))
        else:
            save_png(image_path, frame.rgb)
        lat, lon, alt = self.frame.enu_to_geodetic(np.asarray(order.position_enu_m, dtype=float))
        k = self.intrinsics[slot.sensor_id]
        measurement = Measurement(
            mission_id=mission_id,
            vehicle_id=self.vehicle_id,
            seq=seq,
            sensor_id=slot.sensor_id,
            sensor_kind=slot.sensor_kind,
            process_id=slot.process_id,
            trigger=order.trigger,
            waypoint_index=slot.waypoint_index,
            capture_index=slot.capture_index,
            time_s=max(0.0, order.time_s),
            latitude_deg=float(lat),
            longitude_deg=float(lon),
            altitude_amsl_m=float(alt),
            altitude_above_home_m=float(order.position_enu_m[2]),
            position_enu_m=order.position_enu_m,
            position_std_m=order.position_std_m,
            yaw_deg=float(wrap_deg_360(order.yaw_deg)),
            tilt_deg=order.tilt_deg,
            roll_deg=order.roll_deg,
            pitch_deg=order.pitch_deg,
            planned_point_ids=order.planned_point_ids,
            seen_point_ids=tuple(sampling_point_id(t) for t, s in zip(targets, seen, strict=True) if s),
            width_px=k.width_px,
            height_px=k.height_px,
            file_path=str(image_path),
            image_index=order.image_index,
        )
        sidecar = measurement.model_dump(mode="json")
        sidecar["camera"] = {"fx_px": k.fx_px, "fy_px": k.fy_px, "cx_px": k.cx_px, "cy_px": k.cy_px}
        if slot.sensor_kind == "thermal":
            sidecar["thermal_scale_c"] = list(THERMAL_SCALE_C)
            sidecar["colour_scale"] = "inferno"
        tmp = image_path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(sidecar, indent=1))
        tmp.replace(image_path.with_suffix(".json"))
        return measurement
