"""Sampling points of sub-figures: the sample set type and the generic samplers (segments, grids, polar).

Sample counts (both ends always included, spacing never above the requested distance):

* a length ``L`` at linear distance ``d``: ``n = max(1, ceil(L / d)) + 1`` points, spacing ``L / (n - 1)``;
* a full turn at angular distance ``d_theta``: ``n = max(1, ceil(2 pi / d_theta))`` angles, spacing
  ``2 pi / n`` (the paper's ``i`` from 0 to ``2 pi / d_theta``, without repeating angle 0 at ``2 pi``);
* a cylinder wall of height ``H``: ``n_angles x (max(1, ceil(H / d_H)) + 1)`` (the paper's equation 1
  gives ``H / d_H`` circles, which misses the top circle whenever ``d_H`` does not divide ``H``); ``H`` is
  the length of the generators (the axis line), which for an oblique cylinder exceeds the height between
  its base planes, so samples stay within ``d_H`` of each other along the wall;
* a plane face: a grid of ``(ceil(W / d) + 1) x (ceil(H / d) + 1)`` over the face's bounding rectangle in
  its ``(u, v)`` axes (``u`` level), keeping the nodes on or inside the face; a face too slender for any
  node to fall inside is gridded along its longest edge instead (see :func:`face_grid`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from services.calculation.geometry import ConicalQuadric, plane_basis, polygon_sdf_2d
from services.calculation.subfigures import SubfigureDistance
from shared.errors import InputError

__all__ = [
    "MAX_SAMPLES",
    "ConicalSurface",
    "SampleSet",
    "TooManySamples",
    "angle_count",
    "check_samples",
    "face_grid",
    "segment_count",
    "segment_samples",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
Element = Literal["point", "curve", "plane", "cylinder", "cone"]


MAX_SAMPLES = 100_000
"""Samples one sample set may have, counted before any is made: a mission flies a few thousand
waypoints at most, and a sampling distance that asks for more than this is a typing error (0.001 m on a
100 m face would be 10^10 grid nodes)."""


class TooManySamples(InputError):
    """A sampling distance that would make more than :data:`MAX_SAMPLES` samples (``count``)."""

    def __init__(self, count: float) -> None:
        super().__init__(f"{count:,.0f} samples (at most {MAX_SAMPLES:,})")
        self.count = count


def check_samples(count: float) -> int:
    """``count`` as an int, or :class:`TooManySamples` when it exceeds :data:`MAX_SAMPLES`."""
    if not count <= MAX_SAMPLES:  # also NaN
        raise TooManySamples(count)
    return int(count)


def segment_count(length_m: float, step_m: float) -> int:
    """Number of samples on a length ``length_m`` at spacing at most ``step_m`` (both ends included)."""
    if length_m <= 0.0:
        return 1
    return check_samples(max(1.0, math.ceil(min(length_m / step_m, 1e18) - 1e-9)) + 1)


def angle_count(step_rad: float) -> int:
    """Number of angles on a full turn at spacing at most ``step_rad``."""
    return check_samples(max(1.0, math.ceil(min(2.0 * math.pi / step_rad, 1e18) - 1e-9)))


@dataclass(frozen=True)
class ConicalSurface:
    """The lateral surface of a circular cylinder (``apex_height_m = None``) or cone, right or oblique, for
    the exact constant-tilt standoff.

    Attributes
    ----------
    base_enu_m : (3,) centre of the base circle.
    axis_enu : (3,) unit axis from the base centre towards the top centre / apex.
    radius_m : base radius.
    apex_height_m : distance from the base centre to the apex along the axis; ``None`` for a cylinder.
    base_normal_enu : (3,) unit normal of the base plane when it is not perpendicular to the axis (an
        oblique solid, whose sections parallel to the base are circles centred on the axis); ``None`` for
        a right solid.
    """

    base_enu_m: FloatArray
    axis_enu: FloatArray
    radius_m: float
    apex_height_m: float | None = None
    base_normal_enu: FloatArray | None = None

    @cached_property
    def quadric(self) -> ConicalQuadric:
        """The surface as a quadric with exact nearest points (any solid, right or oblique)."""
        normal = self.axis_enu if self.base_normal_enu is None else self.base_normal_enu
        length = 1.0 if self.apex_height_m is None else self.apex_height_m
        return ConicalQuadric.build(
            self.base_enu_m,
            self.axis_enu * length,
            normal,
            self.radius_m,
            cone=self.apex_height_m is not None,
        )

    def signed_distance(self, points_enu_m: FloatArray) -> FloatArray:
        """Signed distance (m, positive outside) from ``(N, 3)`` points to the infinite lateral surface.

        Right solids use the closed forms (for a cone: the distance to the generator line in the point's
        meridian half-plane, which behind the apex measures to the other nappe); oblique ones the exact
        distance of :class:`~services.calculation.geometry.ConicalQuadric`.
        """
        if self.base_normal_enu is not None:
            return self.quadric.signed_distance(points_enu_m)
        p = points_enu_m - self.base_enu_m
        z = p @ self.axis_enu
        rho = np.linalg.norm(p - z[:, None] * self.axis_enu, axis=1)
        if self.apex_height_m is None:
            return rho - self.radius_m
        h, r = self.apex_height_m, self.radius_m
        return (h * rho + r * z - r * h) / math.hypot(h, r)


@dataclass(frozen=True, eq=False)
class SampleSet:
    """Sampling points of one sub-figure for one measurement process.

    Attributes
    ----------
    subfigure : name of the sub-figure (``"wall"``, ``"lateral_face_2"``...).
    points_enu_m : (N, 3) points on the sub-figure.
    normals_enu : (N, 3) outward unit normals, or ``None`` where the normal is undefined (points, free
        curves): normal illumination is then ambiguous.
    element : what the constant-tilt standoff is measured to: the point, the tangent line of a curve,
        the tangent plane of a flat face, or the cylinder / cone surface.
    tangents_enu : (N, 3) unit tangents for curves.
    surface : the cylinder / cone for those elements.
    runs : the visit pattern: index arrays of consecutive sweeps (generators of a wall, rows of a face,
        rings of a disc); the pattern visits them in order, reversing every other one.
    distance : the distance field of the whole sub-figure as it is (bounded, with its ends, edges and
        curvature; :mod:`~services.calculation.subfigures`), against which the standoff band is held.
    """

    subfigure: str
    points_enu_m: FloatArray
    normals_enu: FloatArray | None
    element: Element
    tangents_enu: FloatArray | None = None
    surface: ConicalSurface | None = None
    runs: tuple[IntArray, ...] = field(default=())
    distance: SubfigureDistance | None = None

    def __post_init__(self) -> None:
        if not self.runs:
            object.__setattr__(self, "runs", (np.arange(len(self.points_enu_m)),))

    def __len__(self) -> int:
        return len(self.points_enu_m)


def segment_samples(a: FloatArray, b: FloatArray, step_m: float) -> FloatArray:
    """Evenly spaced points from ``a`` to ``b`` inclusive, spacing at most ``step_m`` (shape (n, 3))."""
    n = segment_count(float(np.linalg.norm(b - a)), step_m)
    t = np.linspace(0.0, 1.0, n)[:, None]
    return a + t * (b - a)


def face_grid(
    vertices_enu_m: FloatArray, normal_enu: FloatArray, step_m: float
) -> tuple[FloatArray, tuple[IntArray, ...]]:
    """Grid samples of a planar polygon at linear distance ``step_m``.

    The grid runs along the face's level direction (``u`` of :func:`plane_basis`), so its rows are level.
    On a face that is narrower than the step across those axes (a slender face of a tilted prism) no
    node may fall inside; the grid then runs along the face's longest edge instead, whose two ends are
    nodes, so no face is left without samples.

    Parameters
    ----------
    vertices_enu_m : (M, 3) vertices of a planar simple polygon.
    normal_enu : (3,) its unit normal.
    step_m : grid spacing upper bound (m).

    Returns
    -------
    points : (N, 3) grid nodes on or inside the polygon, N >= 1.
    runs : sweeps for the visit pattern: columns (constant ``u``, running up the face) on steep faces
        (``|n_z| < 0.5``) so legs are near vertical, rows (constant ``v``, level) otherwise.
    """
    edges = np.roll(vertices_enu_m, -1, axis=0) - vertices_enu_m
    longest = int(np.argmax(np.linalg.norm(edges, axis=1)))
    for origin, basis in (
        (vertices_enu_m[0], plane_basis(normal_enu, first=edges[0])),
        (vertices_enu_m[longest], _edge_basis(edges[longest], normal_enu)),
    ):
        points, runs = _grid(vertices_enu_m, normal_enu, origin, basis, step_m)
        if len(points):
            return points, runs
    return vertices_enu_m[:1].copy(), (np.array([0]),)  # pragma: no cover - a convex face never gets here


def _edge_basis(edge: FloatArray, normal: FloatArray) -> FloatArray:
    u = edge / np.linalg.norm(edge)
    return np.stack([u, np.cross(normal, u)])


def _grid(
    vertices: FloatArray, normal: FloatArray, origin: FloatArray, basis: FloatArray, step_m: float
) -> tuple[FloatArray, tuple[IntArray, ...]]:
    uv = (vertices - origin) @ basis.T
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    nu = segment_count(float(hi[0] - lo[0]), step_m)
    nv = segment_count(float(hi[1] - lo[1]), step_m)
    check_samples(nu * nv)
    gu = np.linspace(lo[0], hi[0], nu) if nu > 1 else np.array([0.5 * (lo[0] + hi[0])])
    gv = np.linspace(lo[1], hi[1], nv) if nv > 1 else np.array([0.5 * (lo[1] + hi[1])])
    uu, vv = np.meshgrid(gu, gv, indexing="ij")  # (nu, nv)
    nodes = np.column_stack([uu.ravel(), vv.ravel()])
    scale = max(float(np.max(hi - lo)), 1.0)
    keep = polygon_sdf_2d(nodes, uv) <= 1e-9 * scale
    index = np.full(nu * nv, -1)
    index[keep] = np.arange(int(keep.sum()))
    grid = index.reshape(nu, nv)
    points = origin + nodes[keep] @ basis
    lines = grid if abs(float(normal[2])) < 0.5 else grid.T
    runs = tuple(r[r >= 0] for r in lines if np.any(r >= 0))
    return points, runs
