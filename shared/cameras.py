"""Camera models: what a sensor's optics make of a standoff — ground sample distance, footprint, overlap.

A pinhole camera of sensor size ``w x h`` mm, focal length ``f`` mm and ``W x H`` pixels, looking square at a
surface ``d`` metres away, sees a footprint of ``d w / f`` by ``d h / f`` metres, at a ground sample
distance (the surface one pixel covers) of ``1000 d w / (f W)`` mm per pixel. Images ``s`` metres apart
along a direction the footprint spans ``F`` metres of overlap by ``1 - s / F``. (Oblique views see a larger,
coarser footprint; MDS's waypoints look along the surface normal or at a stated tilt, and the figures here
are the square-on ones, as QGroundControl's survey and DJI Pilot quote them.)

:data:`CATALOGUE` holds a few inspection cameras as their makers publish them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["CATALOGUE", "CameraModel"]


@dataclass(frozen=True)
class CameraModel:
    """Sensor ``width_mm x height_mm``, lens ``focal_length_mm``, image ``width_px x height_px``."""

    width_mm: float
    height_mm: float
    focal_length_mm: float
    width_px: int
    height_px: int

    @property
    def horizontal_fov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.width_mm / (2.0 * self.focal_length_mm)))

    @property
    def vertical_fov_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.height_mm / (2.0 * self.focal_length_mm)))

    def gsd_mm(self, distance_m: float) -> float:
        """Ground sample distance at ``distance_m`` (mm per pixel; the coarser of the two axes)."""
        return 1000.0 * distance_m * max(self.width_mm / self.width_px, self.height_mm / self.height_px) / (
            self.focal_length_mm)

    def distance_for_gsd_m(self, gsd_mm: float) -> float:
        """The farthest distance at which the ground sample distance is ``gsd_mm`` or finer (m)."""
        return gsd_mm * self.focal_length_mm / (
            1000.0 * max(self.width_mm / self.width_px, self.height_mm / self.height_px))

    def footprint_m(self, distance_m: float) -> tuple[float, float]:
        """Width and height of the surface seen square-on from ``distance_m`` (m)."""
        f = self.focal_length_mm
        return distance_m * self.width_mm / f, distance_m * self.height_mm / f

    def spacing_for_overlap_m(self, distance_m: float, overlap_pct: float) -> float:
        """Image spacing that keeps ``overlap_pct`` of overlap both ways at ``distance_m``: on the
        footprint's shorter side, so that whichever way the images run the overlap is at least that."""
        return (1.0 - overlap_pct / 100.0) * min(self.footprint_m(distance_m))

    def overlap_pct(self, distance_m: float, spacing_m: float) -> float:
        """The overlap (at least, both ways) of images ``spacing_m`` apart seen from ``distance_m``."""
        return 100.0 * max(0.0, 1.0 - spacing_m / min(self.footprint_m(distance_m)))


CATALOGUE: dict[str, CameraModel] = {
    # full-frame 45 MP mapping camera with its 35 mm lens
    "dji_zenmuse_p1_35mm": CameraModel(35.9, 24.0, 35.0, 8192, 5460),
    # Mavic 3 Enterprise's wide camera: 4/3" 20 MP, 12.29 mm (24 mm equivalent)
    "dji_mavic3e_wide": CameraModel(17.3, 13.0, 12.29, 5280, 3956),
    # Zenmuse H20T's radiometric thermal camera: 640 x 512 at 12 um, 13.5 mm
    "dji_zenmuse_h20t_thermal": CameraModel(7.68, 6.144, 13.5, 640, 512),
    # Sony A7R IV (61 MP full frame) with a 35 mm lens
    "sony_a7r4_35mm": CameraModel(35.7, 23.8, 35.0, 9504, 6336),
}
