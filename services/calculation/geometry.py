"""Vector and polygon geometry in the local ENU frame (metres): rotations, planes, 2-D polygons."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "EAST",
    "UP",
    "axis_rotation",
    "newell_normal",
    "plane_basis",
    "point_segment_distance",
    "polygon_is_simple",
    "polygon_sdf_2d",
    "unit",
]

FloatArray = NDArray[np.float64]
EAST = np.array([1.0, 0.0, 0.0])
UP = np.array([0.0, 0.0, 1.0])


def unit(v: ArrayLike, axis: int = -1) -> FloatArray:
    """Normalise vectors along ``axis``; zero vectors stay zero."""
    a = np.asarray(v, dtype=float)
    n = np.linalg.norm(a, axis=axis, keepdims=True)
    return np.divide(a, n, out=np.zeros_like(a), where=n > 0.0)


def axis_rotation(axis: ArrayLike) -> FloatArray:
    """Rotation matrix that maps the local ``z`` axis onto ``axis`` (corrected paper equation 3).

    The paper's equation 3 applies ``Rx(alpha) Rz(beta)`` with the elevation ``alpha`` of equation 2; for
    a vertical cylinder (``alpha = pi/2``) that turns the local ``z`` axis into ``-y``: horizontal. Here the
    rotation is ``Rz(beta) Ry(pi/2 - alpha)`` with the heading ``beta = atan2(d_y, d_x)`` (the printed
    ``arctan(d_y/d_x)`` loses the quadrant): it tilts ``z`` by the polar angle towards ``x`` and then turns
    it to the heading, so ``R @ [0, 0, 1] = axis / |axis|`` for every direction. A vertical axis gives the
    identity (local ``x`` = east), so angles on vertical cylinders are measured from east as in the paper.

    Parameters
    ----------
    axis : array_like, shape (3,)
        Non-zero direction (any length).

    Returns
    -------
    ndarray, shape (3, 3)
        Proper rotation (orthonormal, determinant +1); its columns are the local x, y, z axes in ENU.
    """
    d = np.asarray(axis, dtype=float)
    length = float(np.linalg.norm(d))
    if length == 0.0:
        raise ValueError("axis must be non-zero")
    horizontal = float(np.hypot(d[0], d[1]))
    if horizontal > 1e-12 * length:
        polar = np.arctan2(horizontal, d[2])  # pi/2 - elevation, quadrant-safe
        heading = np.arctan2(d[1], d[0])
    else:  # vertical within rounding: snap both angles, so the result stays within 1e-12 of the axis
        polar = 0.0 if d[2] > 0 else np.pi
        heading = 0.0
    cp, sp = np.cos(polar), np.sin(polar)
    ch, sh = np.cos(heading), np.sin(heading)
    rz = np.array([[ch, -sh, 0.0], [sh, ch, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return rz @ ry


def newell_normal(vertices: ArrayLike) -> FloatArray:
    """Area-weighted normal of a closed polygon (Newell's method), length = twice the area.

    Parameters
    ----------
    vertices : array_like, shape (N, 3)
    """
    v = np.asarray(vertices, dtype=float)
    w = np.roll(v, -1, axis=0)
    return np.cross(v, w).sum(axis=0)


def plane_basis(normal: ArrayLike, first: ArrayLike | None = None) -> FloatArray:
    """Orthonormal in-plane axes ``(u, v)`` with ``u x v = normal``, shape (2, 3).

    ``u`` is horizontal when the plane is not horizontal (so rows of constant ``v`` are level), else the
    projection of ``first`` (or east) onto the plane.
    """
    n = unit(normal)
    u = np.cross(UP, n)
    if np.linalg.norm(u) < 1e-6:
        f = EAST if first is None else np.asarray(first, dtype=float)
        u = f - np.dot(f, n) * n
        if np.linalg.norm(u) < 1e-9:
            u = np.cross(n, EAST if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0]))
    u = unit(u)
    return np.stack([u, np.cross(n, u)])


def point_segment_distance(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distances from points ``(N, D)`` to segments ``a``-``b`` (broadcast ``(M, 1, D)`` etc.)."""
    p = np.asarray(points, dtype=float)
    a = np.asarray(a, dtype=float)
    ab = np.asarray(b, dtype=float) - a
    denom = np.sum(ab * ab, axis=-1)
    t = np.clip(np.sum((p - a) * ab, axis=-1) / np.where(denom > 0, denom, 1.0), 0.0, 1.0)
    return np.linalg.norm(p - (a + t[..., None] * ab), axis=-1)


def polygon_sdf_2d(points: ArrayLike, polygon: ArrayLike) -> FloatArray:
    """Signed distance from 2-D points ``(N, 2)`` to a simple polygon ``(M, 2)``: negative inside.

    Exact (distance to the nearest edge, sign by the even-odd rule); vectorised over points x edges.
    """
    p = np.asarray(points, dtype=float)[:, None, :]
    a = np.asarray(polygon, dtype=float)[None, :, :]
    b = np.roll(a, -1, axis=1)
    dist = point_segment_distance(p, a, b).min(axis=1)
    ay, by = a[..., 1], b[..., 1]
    py, px = p[..., 1], p[..., 0]
    crosses = (ay > py) != (by > py)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_cross = a[..., 0] + (py - ay) * (b[..., 0] - a[..., 0]) / (by - ay)
    inside = (np.count_nonzero(crosses & (px < x_cross), axis=1) % 2) == 1
    return np.where(inside, -dist, dist)


def polygon_is_simple(polygon: ArrayLike, tolerance: float = 1e-9) -> bool:
    """Whether a 2-D polygon ``(M, 2)`` has no repeated vertices and no crossing or touching
    non-adjacent edges."""
    v = np.asarray(polygon, dtype=float)
    m = len(v)
    a, b = v, np.roll(v, -1, axis=0)
    scale = max(float(np.ptp(v, axis=0).max()), 1.0)
    if np.any(np.linalg.norm(b - a, axis=1) <= tolerance * scale):
        return False
    i, j = np.triu_indices(m, k=1)
    keep = (j != i + 1) & ~((i == 0) & (j == m - 1))
    i, j = i[keep], j[keep]
    if len(i) == 0:
        return True

    def orient(p: FloatArray, q: FloatArray, r: FloatArray) -> FloatArray:
        return (q[:, 0] - p[:, 0]) * (r[:, 1] - p[:, 1]) - (q[:, 1] - p[:, 1]) * (r[:, 0] - p[:, 0])

    p1, p2, q1, q2 = a[i], b[i], a[j], b[j]
    o1, o2 = orient(p1, p2, q1), orient(p1, p2, q2)
    o3, o4 = orient(q1, q2, p1), orient(q1, q2, p2)
    proper = (o1 * o2 < 0) & (o3 * o4 < 0)
    # touching or collinear overlaps: a vertex of one edge on the other edge
    touch = (
        (point_segment_distance(q1, p1, p2) <= tolerance * scale)
        | (point_segment_distance(q2, p1, p2) <= tolerance * scale)
        | (point_segment_distance(p1, q1, q2) <= tolerance * scale)
        | (point_segment_distance(p2, q1, q2) <= tolerance * scale)
    )
    return not bool(np.any(proper | touch))
