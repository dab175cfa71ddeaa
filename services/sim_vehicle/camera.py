"""The simulated camera component (MAV_COMP_ID_CAMERA): image capture by interval, count or distance, video.

Pure: it turns camera commands into :class:`Capture` records at the vehicle's position; the MAVLink side
sends them as geotagged ``CAMERA_IMAGE_CAPTURED``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Camera", "CameraPose", "Capture"]


@dataclass(frozen=True, slots=True)
class Capture:
    """One image: index from 0, simulated time, WGS-84 position (altitude AMSL and above home), attitude."""

    image_index: int
    time_s: float
    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float
    relative_altitude_m: float
    quaternion_wxyz: tuple[float, float, float, float]


@dataclass(frozen=True, slots=True)
class CameraPose:
    """Where the vehicle is when the camera fires (WGS-84, AMSL and above-home m, local NED m)."""

    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float
    relative_altitude_m: float
    north_m: float
    east_m: float
    quaternion_wxyz: tuple[float, float, float, float]


class Camera:
    """Capture state: a single shot, an interval sequence (optionally counted), distance triggering, video."""

    def __init__(self) -> None:
        self.image_count = 0
        self.interval_s = 0.0
        self.remaining: int | None = None  # None: unlimited while capturing
        self.capturing = False
        self.video_recording = False
        self.video_started_s: float | None = None
        self.trigger_distance_m = 0.0
        self._next_s = 0.0
        self._pending_single = 0
        self._last_trigger_ne: tuple[float, float] | None = None

    def start_images(self, now_s: float, interval_s: float, count: int) -> bool:
        """IMAGE_START_CAPTURE: ``interval_s`` 0 and ``count`` 1 is one shot; count 0 is unlimited."""
        if not math.isfinite(interval_s) or interval_s < 0 or count < 0:
            return False
        if interval_s == 0.0 or count == 1:
            self._pending_single += 1
            return True
        self.capturing = True
        self.interval_s = interval_s
        self.remaining = None if count == 0 else count
        self._next_s = now_s
        return True

    def stop_images(self) -> None:
        self.capturing = False
        self.remaining = None
        self.trigger_distance_m = 0.0
        self._last_trigger_ne = None

    def set_trigger_distance(self, distance_m: float) -> None:
        self.trigger_distance_m = max(distance_m, 0.0)
        self._last_trigger_ne = None

    def start_video(self, now_s: float) -> bool:
        self.video_recording = True
        self.video_started_s = now_s
        return True

    def stop_video(self) -> bool:
        self.video_recording = False
        self.video_started_s = None
        return True

    def step(self, now_s: float, p: CameraPose) -> list[Capture]:
        """Captures due at *now_s* taken at pose *p*."""
        shots = 0
        if self._pending_single:
            shots += self._pending_single
            self._pending_single = 0
        if self.capturing and now_s + 1e-9 >= self._next_s:
            shots += 1
            self._next_s = now_s + self.interval_s
            if self.remaining is not None:
                self.remaining -= 1
                if self.remaining <= 0:
                    self.capturing = False
                    self.remaining = None
        if self.trigger_distance_m > 0:
            if self._last_trigger_ne is None or math.hypot(p.north_m - self._last_trigger_ne[0], p.east_m - self._last_trigger_ne[1]) >= (
                self.trigger_distance_m
            ):
                self._last_trigger_ne = (p.north_m, p.east_m)
                shots += 1
        out = []
        for _ in range(shots):
            out.append(
                Capture(
                    self.image_count,
                    now_s,
                    p.latitude_deg,
                    p.longitude_deg,
                    p.altitude_amsl_m,
                    p.relative_altitude_m,
                    p.quaternion_wxyz,
                )
            )
            self.image_count += 1
        return out
