"""Distance from points to an inspected sub-figure as it is: bounded, curved, with its ends and edges.

The constant-tilt strategies solve each sample's standoff against its local element (the tangent line
of a curve, the plane of a face, the unbounded cylinder or cone; see :mod:`strategies`). Near the end of
a curve, round a rim or by the edge of a face that element is not what the camera sees: the nearest
point of the real sub-figure can be much farther (past a segment end) or nearer (a neighbouring segment
of a polyline) than the element says. These distance fields measure the real thing, so a waypoint's
standoff can be checked and, where needed, solved again (:func:`strategies.apply_strategy`).

Exact for points, polylines, polygon edges and planar polygons (faces). Curved sub-figures are measured
on a fine inscribed discretisation — circles, rims and catenaries as chains of ``CURVE_SEGMENTS``
chords, cylinder and cone walls as ``WALL_GENERATORS`` straight generators (exact along each one),
discs as their inscribed ``CURVE_SEGMENTS``-gon — whose distance exceeds the true one by at most the
chord's sagitta and the half-gap between generators: under 0.1 mm for a 10 m radius at 5 m.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from services.calculation.geometry import nearest_segment_distance, plane_basis, polygon_sdf_2d

__all__ = [
    "CURVE_SEGMENTS",
    "WALL_GENERATORS",
    "PlanarRegionDistance",
    "PointDistance",
    "SegmentsDistance",
    "SubfigureDistance",
]

FloatArray = NDArray[np.float64]

CURVE_SEGMENTS = 1440
"""Chords of a closed curve (a circle or a rim) or of a catenary: 0.25 deg each."""
WALL_GENERATORS = 720
"""Straight generators a cylinder or cone wall is measured on: every 0.5 deg."""


class SubfigureDistance(Protocol):
    """Distance (m) from ``(N, 3)`` ENU points to a sub-figure: ``distance(points) -> (N,)``."""

    def __call__(self, points_enu_m: FloatArray) -> FloatArray: ...


def _min_over_segments(points: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
    return nearest_segment_distance(np.asarray(points, dtype=float).reshape(-1, 3), a, b)


@dataclass(frozen=True, eq=False)
class PointDistance:
    """A single point (a point shape, an apex)."""

    point_enu_m: FloatArray

    def __call__(self, points_enu_m: FloatArray) -> FloatArray:
        return np.linalg.norm(np.asarray(points_enu_m, dtype=float).reshape(-1, 3) - self.point_enu_m, axis=1)


@dataclass(frozen=True, eq=False)
class SegmentsDistance:
    """A union of straight segments ``starts[i]``-``ends[i]`` (a ruled wall's generators)."""

    starts_enu_m: FloatArray
    ends_enu_m: FloatArray

    def __call__(self, points_enu_m: FloatArray) -> FloatArray:
        return _min_over_segments(points_enu_m, self.starts_enu_m, self.ends_enu_m)

    @classmethod
    def chain(cls, vertices_enu_m: FloatArray, closed: bool = False) -> SegmentsDistance:
        """A polyline through ``vertices`` (closed: back to the first)."""
        v = np.asarray(vertices_enu_m, dtype=float)
        ends = np.roll(v, -1, axis=0) if closed else v[1:]
        return cls(v if closed else v[:-1], ends)


@dataclass(frozen=True, eq=False)
class PlanarRegionDistance:
    """A planar simple polygon with its inside (a face, a flat plate, a disc as its inscribed polygon):
    the height above its plane and the in-plane distance to the region, which share the nearest point."""

    origin_enu_m: FloatArray
    normal_enu: FloatArray
    basis_enu: FloatArray
    polygon_m: FloatArray

    @classmethod
    def of(cls, vertices_enu_m: FloatArray, normal_enu: FloatArray) -> PlanarRegionDistance:
        v = np.asarray(vertices_enu_m, dtype=float)
        n = np.asarray(normal_enu, dtype=float)
        basis = plane_basis(n)
        return cls(v[0].copy(), n, basis, (v - v[0]) @ basis.T)

    def __call__(self, points_enu_m: FloatArray) -> FloatArray:
        rel = np.asarray(points_enu_m, dtype=float).reshape(-1, 3) - self.origin_enu_m
        height = rel @ self.normal_enu
        in_plane = rel @ self.basis_enu.T
        return np.hypot(height, np.maximum(polygon_sdf_2d(in_plane, self.polygon_m), 0.0))
