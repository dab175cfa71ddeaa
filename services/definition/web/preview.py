"""The simulated camera preview of the HMI: what one sensor sees from one waypoint of a mission's flight plan.

The image is the onboard controller's own simulation (:mod:`services.measurement.render`): the mission's
shapes and obstacles tessellated in its local ENU frame, seen from the waypoint's position with its yaw
and gimbal tilt (clamped to the sensor's tilt range) through the sensor's field of view. Optical and video
sensors give the shaded image, thermal ones the temperature map on the fixed colour scale, a lidar its
depth (near bright, far dark). Building a scene costs more than a frame, so the renderers of the last few
mission versions are kept.
"""

from __future__ import annotations

import io
import threading
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.definition.errors import NotFoundError
from services.measurement.camera import CameraIntrinsics, CameraPose
from services.measurement.render import Renderer
from services.measurement.scene import build_scene
from shared.errors import InputError
from shared.messages.mission import MissionSpec, SensorSpec
from shared.messages.plan import FlightPlan, MeasurementPlan, Waypoint

__all__ = ["Preview", "PreviewRenderer", "choose_sensor"]

_LIDAR_RANGE_M = 150.0
"""Depth shown as black and beyond (m)."""


@dataclass(frozen=True)
class Preview:
    """A rendered preview: the PNG and the pose and sensor it was rendered for."""

    png: bytes
    waypoint: Waypoint
    sensor: SensorSpec
    tilt_deg: float
    width_px: int
    height_px: int


def choose_sensor(
    mission_id: str,
    spec: MissionSpec,
    measurements: MeasurementPlan,
    waypoint_index: int,
    sensor_id: str | None,
) -> SensorSpec:
    """The sensor named ``sensor_id``, else the first one measuring at the waypoint, else the first carried.

    Raises :class:`InputError` naming the sensors carried when ``sensor_id`` is not one of them.
    """
    sensors = {s.id: s for s in spec.vehicle.sensors}
    if sensor_id is not None:
        if sensor_id not in sensors:
            raise InputError(
                f"sensor {sensor_id!r} is not on vehicle {spec.vehicle.id} of mission {mission_id}; "
                f"it carries: {', '.join(sensors) or 'none'}"
            )
        return sensors[sensor_id]
    for item in measurements.items:
        if item.waypoint_index == waypoint_index and item.actions and item.actions[0].sensor_id in sensors:
            return sensors[item.actions[0].sensor_id]
    if not sensors:
        raise InputError(f"vehicle {spec.vehicle.id} of mission {mission_id} carries no sensor")
    return next(iter(sensors.values()))


def _waypoint(plan: FlightPlan, mission_id: str, index: int) -> Waypoint:
    for waypoint in plan.waypoints:
        if waypoint.index == index:
            return waypoint
    raise NotFoundError(
        "waypoint",
        f"{index} in the flight plan of mission {mission_id} (it has {len(plan.waypoints)}: "
        f"0-{len(plan.waypoints) - 1})",
    )


def _image(
    renderer: Renderer, sensor: SensorSpec, k: CameraIntrinsics, pose: CameraPose
) -> NDArray[np.uint8]:
    frame = renderer.render(k, pose)
    if sensor.kind == "thermal":
        return frame.thermal_rgb()
    if sensor.kind == "lidar":
        depth = np.where(np.isfinite(frame.depth_m), frame.depth_m, _LIDAR_RANGE_M)
        grey = np.clip(255.0 * (1.0 - depth / _LIDAR_RANGE_M) + 0.5, 0, 255).astype(np.uint8)
        return np.repeat(grey[..., None], 3, axis=-1)
    return frame.rgb


def _png(image: NDArray[np.uint8]) -> bytes:
    from PIL import Image

    out = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image)).save(out, format="PNG")
    return out.getvalue()


class PreviewRenderer:
    """Renders previews; holds the renderers of the ``capacity`` most recently previewed mission versions.

    Thread-safe: the web server answers requests on a thread pool.
    """

    def __init__(self, capacity: int = 4) -> None:
        self._capacity = capacity
        self._renderers: OrderedDict[tuple[str, int], Renderer] = OrderedDict()
        self._lock = threading.Lock()

    def render(
        self,
        mission_id: str,
        version: int,
        spec: MissionSpec,
        plan: FlightPlan,
        measurements: MeasurementPlan,
        waypoint_index: int,
        sensor_id: str | None,
        *,
        width_px: int = 640,
        height_px: int = 480,
    ) -> Preview:
        """The preview of mission ``mission_id`` (``spec`` at record ``version``) from a waypoint of ``plan``.

        Raises
        ------
        NotFoundError
            The plan has no waypoint of that index.
        InputError
            The mission's vehicle carries no sensor ``sensor_id``, or the image size is not positive.
        """
        waypoint = _waypoint(plan, mission_id, waypoint_index)
        sensor = choose_sensor(mission_id, spec, measurements, waypoint_index, sensor_id)
        k = CameraIntrinsics.from_fov(width_px, height_px, sensor.horizontal_fov_deg, sensor.vertical_fov_deg)
        tilt_deg = min(max(waypoint.tilt_deg, sensor.tilt_min_deg), sensor.tilt_max_deg)
        east, north, up = (float(v) for v in waypoint.position_enu_m)
        pose = CameraPose((east, north, up), waypoint.yaw_deg % 360.0, tilt_deg)
        image = _image(self._renderer(mission_id, version, spec), sensor, k, pose)
        return Preview(_png(image), waypoint, sensor, tilt_deg, width_px, height_px)

    def _renderer(self, mission_id: str, version: int, spec: MissionSpec) -> Renderer:
        key = (mission_id, version)
        with self._lock:
            renderer = self._renderers.get(key)
            if renderer is not None:
                self._renderers.move_to_end(key)
                return renderer
        renderer = Renderer(build_scene(spec))  # outside the lock: a scene may take a while
        with self._lock:
            self._renderers[key] = renderer
            self._renderers.move_to_end(key)
            while len(self._renderers) > self._capacity:
                self._renderers.popitem(last=False)
        return renderer
