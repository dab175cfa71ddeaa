"""Pinhole camera model of the simulated sensors: intrinsics from a field of view, pose from yaw and tilt.

Conventions
-----------
* Camera frame (OpenCV): ``x`` right, ``y`` down, ``z`` forward along the line of sight.
* The gimbal never pans and stabilises roll (as the mission model says): the line of sight is
  :func:`shared.geodesy.yaw_tilt_deg_to_direction_enu` of the vehicle's compass yaw and the gimbal tilt;
  the image's right is horizontal, ``(cos yaw, -sin yaw, 0)`` ENU.
* Pixels: column ``u`` and row ``v`` are continuous image coordinates; pixel ``(i, j)`` (column, row)
  covers ``[i, i + 1) x [j, j + 1)``, so its centre is ``(i + 0.5, j + 0.5)`` and the principal point of
  an ideal camera is ``(width / 2, height / 2)``.
* ``u = fx * x / z + cx``, ``v = fy * y / z + cy``; from a horizontal field of view
  ``fx = (width / 2) / tan(hfov / 2)``; ``fy`` from the vertical field of view, or ``fx`` (square pixels).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shared.errors import InputError
from shared.geodesy import yaw_tilt_deg_to_direction_enu

__all__ = ["DEFAULT_HFOV_DEG", "CameraIntrinsics", "CameraPose"]

FloatArray = NDArray[np.float64]

DEFAULT_HFOV_DEG = 70.0
"""Horizontal field of view of a sensor whose specification gives none (deg)."""


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics in pixels (no distortion): focal lengths, principal point, image size."""

    width_px: int
    height_px: int
    fx_px: float
    fy_px: float
    cx_px: float
    cy_px: float

    def __post_init__(self) -> None:
        if self.width_px <= 0 or self.height_px <= 0:
            raise InputError(f"camera: image size must be positive, got {self.width_px}x{self.height_px}")
        if not (self.fx_px > 0 and self.fy_px > 0):
            raise InputError(f"camera: focal lengths must be positive, got {self.fx_px}, {self.fy_px}")

    @classmethod
    def from_fov(
        cls,
        width_px: int,
        height_px: int,
        horizontal_fov_deg: float | None,
        vertical_fov_deg: float | None = None,
    ) -> CameraIntrinsics:
        """An ideal camera with the given fields of view (deg); a missing vertical one means square pixels."""
        hfov = DEFAULT_HFOV_DEG if horizontal_fov_deg is None else horizontal_fov_deg
        if not 0.0 < hfov < 180.0:
            raise InputError(f"camera: horizontal_fov_deg must be in (0, 180), got {hfov}")
        fx = (width_px / 2.0) / math.tan(math.radians(hfov) / 2.0)
        fy = fx
        if vertical_fov_deg is not None:
            if not 0.0 < vertical_fov_deg < 180.0:
                raise InputError(f"camera: vertical_fov_deg must be in (0, 180), got {vertical_fov_deg}")
            fy = (height_px / 2.0) / math.tan(math.radians(vertical_fov_deg) / 2.0)
        return cls(width_px, height_px, fx, fy, width_px / 2.0, height_px / 2.0)

    def project(self, points_cam: ArrayLike) -> FloatArray:
        """Image coordinates ``(N, 2)`` (u, v) of camera-frame points ``(N, 3)`` with ``z > 0``."""
        p = np.atleast_2d(np.asarray(points_cam, dtype=float))
        z = p[:, 2]
        return np.column_stack([self.fx_px * p[:, 0] / z + self.cx_px, self.fy_px * p[:, 1] / z + self.cy_px])

    def rays_cam(self) -> FloatArray:
        """Unnormalised ray directions ``(H, W, 3)`` through every pixel centre, camera frame (z = 1)."""
        u = np.arange(self.width_px) + 0.5
        v = np.arange(self.height_px) + 0.5
        uu, vv = np.meshgrid(u, v)
        return np.stack(
            [(uu - self.cx_px) / self.fx_px, (vv - self.cy_px) / self.fy_px, np.ones_like(uu)], axis=-1
        )


@dataclass(frozen=True)
class CameraPose:
    """Where the camera is (ENU m) and where it looks: compass yaw and gimbal tilt (deg)."""

    position_enu_m: tuple[float, float, float]
    yaw_deg: float
    tilt_deg: float

    @property
    def rotation_enu_to_cam(self) -> FloatArray:
        """``R`` with rows (right, down, forward) in ENU: ``p_cam = R (p_enu - position)``."""
        forward = yaw_tilt_deg_to_direction_enu(self.yaw_deg, self.tilt_deg)
        yaw = math.radians(self.yaw_deg)
        right = np.array([math.cos(yaw), -math.sin(yaw), 0.0])
        down = np.cross(forward, right)
        return np.vstack([right, down, forward])

    def enu_to_cam(self, points_enu_m: ArrayLike) -> FloatArray:
        """Camera-frame coordinates ``(..., 3)`` of ENU points ``(..., 3)``."""
        p = np.asarray(points_enu_m, dtype=float) - np.asarray(self.position_enu_m, dtype=float)
        return p @ self.rotation_enu_to_cam.T
