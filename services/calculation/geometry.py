"""Vector and polygon geometry in the local ENU frame (metres): rotations, planes, 2-D polygons, quadrics."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "EAST",
    "UP",
    "ConicalQuadric",
    "PlaneEllipse",
    "axis_rotation",
    "nearest_segment_distance",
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


BLOCK_PAIRS = 1 << 20
"""Point x segment pairs a distance query computes at once (some 25 MB of temporaries): its memory is
bounded whatever the numbers of points and vertices (a 50,000-vertex polyline once asked for 56 GiB)."""


def _row_blocks(rows: int, per_row: int) -> Iterator[slice]:
    step = max(1, BLOCK_PAIRS // max(per_row, 1))
    for k in range(0, rows, step):
        yield slice(k, k + step)


def nearest_segment_distance(points: ArrayLike, a: ArrayLike, b: ArrayLike) -> FloatArray:
    """Distance from each point ``(N, D)`` to the nearest of the segments ``a[j]``-``b[j]`` ``(M, D)``,
    in blocks of :data:`BLOCK_PAIRS` pairs."""
    p = np.asarray(points, dtype=float)
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.empty(len(p))
    for rows in _row_blocks(len(p), len(a)):
        out[rows] = point_segment_distance(p[rows, None, :], a[None], b[None]).min(axis=1)
    return out


def polygon_sdf_2d(points: ArrayLike, polygon: ArrayLike) -> FloatArray:
    """Signed distance from 2-D points ``(N, 2)`` to a simple polygon ``(M, 2)``: negative inside.

    Exact (distance to the nearest edge, sign by the even-odd rule); vectorised over points x edges, in
    blocks of :data:`BLOCK_PAIRS` pairs.
    """
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    polygon = np.asarray(polygon, dtype=float)
    out = np.empty(len(points))
    for rows in _row_blocks(len(points), len(polygon)):
        out[rows] = _polygon_sdf_block(points[rows], polygon)
    return out


def _polygon_sdf_block(points: FloatArray, polygon: FloatArray) -> FloatArray:
    p = points[:, None, :]
    a = polygon[None, :, :]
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


# ------------------------------------------------------------------ oblique cylinders and cones

_SECULAR_MAX_ITERATIONS = 4 * 70
"""Every fourth step halves the bracket at least, so this bounds it to ``2^-70`` of its start."""
_POLE_GAP = 1e-6
"""Below this ``1 + mu q_j`` the coordinate ``z_j = p_j / (1 + mu q_j)`` is taken from the constraint."""


@dataclass(frozen=True, eq=False)
class ConicalQuadric:
    """The infinite lateral surface of a circular cylinder or cone, right or oblique, as a central quadric,
    with exact signed distances and nearest points.

    The solid is given by its base centre ``c``, axis vector ``A`` (from ``c`` to the top centre or the
    apex), the unit normal ``n`` of its base plane (oriented so that ``h = n . A > 0``) and the base radius
    ``R``. Every section parallel to the base is a circle centred on the axis line: the section through
    ``x`` is centred at ``c + (n . (x - c) / h) A``, and the lean-removing shear ``M = I - A n^T / h``
    gives the offset of ``x`` from that centre within the section. With ``y = x - o``:

    * cylinder (``o = c``): ``|M y| = R``, i.e. ``y^T Q y = R^2`` with ``Q = M^T M`` (an elliptic cylinder
      whose generators run along ``A``);
    * cone (``o = c + A``, the apex): ``|M y| = R (-n . y) / h``, i.e. ``y^T Q y = 0`` with
      ``Q = M^T M - (R / h)^2 n n^T`` (an elliptic cone); the solid is the nappe holding the base.

    For a right solid (``n`` along ``A``) ``Q`` has the circular eigenvalues and the distances reduce to
    ``rho - R`` and the distance to the generator in the meridian half-plane; :meth:`nearest` then uses
    these closed forms (``right_axis_enu`` is set).

    Nearest points. In the eigenframe of ``Q`` (eigenvalues ``q_i``) a nearest point ``z`` on
    ``sum q_i z_i^2 = level`` to ``p`` has each coordinate of the sign of ``p``'s (reflecting a coordinate
    keeps a point on the quadric), and the Lagrange condition gives ``z_i = p_i / (1 + mu q_i)`` with
    ``1 + mu q_i > 0``. On that interval ``G(mu) = sum q_i p_i^2 / (1 + mu q_i)^2 - level`` decreases
    strictly, so the root is unique; it is found by Newton's method kept inside a shrinking bracket
    (after D. Eberly's treatment of the point-ellipse distance). A coordinate whose pole the root sits at
    (``p_j`` zero or nearly so) is recovered from the constraint instead. For a cone, a point behind the
    apex (on the negative side of the nappe's principal axis) is handled through the polar cone
    ``y^T Q^-1 y <= 0`` of the other side (Moreau's decomposition ``p = P_K(p) + P_polar(p)``): its
    distance to the solid cone is ``|P_polar(p)|``, and the apex is nearest when ``p`` lies in the polar
    cone.

    Attributes
    ----------
    origin_enu_m : (3,) base centre (cylinder) or apex (cone).
    frame : (3, 3) orthonormal eigenvectors of ``Q`` as columns; for a cone column 0 is the nappe's
        principal axis, pointing from the apex into the solid.
    eigenvalues : (3,) ``q_i`` in ascending order (a cylinder's first is exactly 0, a cone's negative).
    level : ``R^2`` (m^2) for a cylinder, 0 for a cone.
    cone : whether the surface is a cone.
    right_axis_enu : (3,) for a right solid, the unit axis (a cone's from the apex into the solid);
        ``None`` for an oblique one.
    right_slope : a right cylinder's radius ``R`` (m), a right cone's ``R / h``.
    """

    origin_enu_m: FloatArray
    frame: FloatArray
    eigenvalues: FloatArray
    level: float
    cone: bool
    right_axis_enu: FloatArray | None = None
    right_slope: float = 0.0

    @classmethod
    def build(
        cls,
        base_enu_m: ArrayLike,
        axis_vector_enu_m: ArrayLike,
        base_normal_enu: ArrayLike,
        radius_m: float,
        *,
        cone: bool,
    ) -> ConicalQuadric:
        """The surface of the solid described in the class docstring.

        Parameters
        ----------
        base_enu_m : (3,) base centre ``c`` (m).
        axis_vector_enu_m : (3,) ``A`` (m); for a cylinder only its direction matters.
        base_normal_enu : (3,) normal of the base plane (any length and sense).
        radius_m : base radius ``R``.
        cone : a cone (apex at ``c + A``) rather than a cylinder.

        Raises
        ------
        ValueError
            The base normal is perpendicular to the axis (the bases would contain it).
        """
        a = np.asarray(axis_vector_enu_m, dtype=float)
        n = unit(base_normal_enu)
        h = float(n @ a)
        if h < 0.0:
            n, h = -n, -h
        if h <= 1e-9 * float(np.linalg.norm(a)):
            raise ValueError("the base normal must not be perpendicular to the axis")
        m = np.eye(3) - np.outer(a, n) / h
        q = m.T @ m
        if cone:
            q = q - (radius_m / h) ** 2 * np.outer(n, n)
        q = 0.5 * (q + q.T)
        values, vectors = np.linalg.eigh(q)
        values = np.where(np.abs(values) <= 1e-12 * float(np.abs(values).max()), 0.0, values)
        base = np.asarray(base_enu_m, dtype=float)
        length = float(np.linalg.norm(a))
        right = float(np.linalg.norm(np.cross(n, a))) <= 1e-12 * length
        if cone:
            if not values[0] < 0.0 < values[1]:
                raise ValueError(f"not a cone: quadric eigenvalues {values}")  # pragma: no cover
            if float(vectors[:, 0] @ a) > 0.0:  # the nappe holding the base lies towards -A from the apex
                vectors[:, 0] = -vectors[:, 0]
            return cls(
                base + a, vectors, values, 0.0, True, -a / length if right else None, radius_m / h
            )
        axis = a / length if right else None
        return cls(base, vectors, values, float(radius_m) ** 2, False, axis, radius_m)

    def nearest(self, points_enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Signed distance (m, negative inside the solid) from ``(N, 3)`` points to the surface, and the
        ``(N, 3)`` nearest points on it (the apex for points whose nearest point is the apex)."""
        if self.right_axis_enu is not None:
            return self._right_nearest(np.asarray(points_enu_m, dtype=float))
        p = (np.asarray(points_enu_m, dtype=float) - self.origin_enu_m) @ self.frame
        q = self.eigenvalues
        if not self.cone:
            z = _secular_nearest(q, p, self.level)
            outside = (p * p) @ q > self.level
        else:
            z = np.empty_like(p)
            front = p[:, 0] >= 0.0
            z[front] = _secular_nearest(q, p[front], 0.0)
            back = p[~front]
            polar = 1.0 / q
            in_polar = (back * back) @ polar <= 0.0
            to_polar = np.where(in_polar[:, None], back, _secular_nearest(polar, back, 0.0))
            z[~front] = back - to_polar  # Moreau: P_K(p) = p - P_polar(p)
            outside = ~front | ((p * p) @ q > 0.0)
        d = np.linalg.norm(p - z, axis=1)
        return np.where(outside, d, -d), self.origin_enu_m + z @ self.frame.T

    def _right_nearest(self, points_enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`nearest` of a right solid, in its meridian half-planes: a cylinder's wall is ``R`` from
        the axis; a cone's nearest point is the foot on the generator ``t (cos a, sin a)`` (axial,
        radial; ``tan a = R / h``) at ``t = x cos a + rho sin a``, or the apex where ``t < 0``."""
        w = self.right_axis_enu
        assert w is not None
        rel = points_enu_m - self.origin_enu_m
        x = rel @ w
        radial = rel - x[:, None] * w
        rho = np.linalg.norm(radial, axis=1)
        on_axis = rho <= 1e-12 * (1.0 + np.abs(x))
        direction = np.where(
            on_axis[:, None], self.frame[:, 2], radial / np.where(on_axis, 1.0, rho)[:, None]
        )  # on the axis every direction is nearest: any radial one
        if not self.cone:
            near = self.origin_enu_m + x[:, None] * w + self.right_slope * direction
            return rho - self.right_slope, near
        cos_a = 1.0 / math.hypot(1.0, self.right_slope)
        sin_a = self.right_slope * cos_a
        t = x * cos_a + rho * sin_a
        behind = t < 0.0
        t = np.maximum(t, 0.0)
        near = self.origin_enu_m + (t * cos_a)[:, None] * w + (t * sin_a)[:, None] * direction
        d = np.where(behind, np.hypot(x, rho), np.abs(rho * cos_a - x * sin_a))
        outside = behind | (rho * cos_a - x * sin_a > 0.0)
        return np.where(outside, d, -d), near

    def signed_distance(self, points_enu_m: FloatArray) -> FloatArray:
        """Signed distance (m, negative inside) from ``(N, 3)`` points to the infinite lateral surface."""
        return self.nearest(points_enu_m)[0]

    def plane_section(self, point_enu_m: FloatArray, normal_enu: FloatArray) -> PlaneEllipse:
        """The ellipse in which a plane cuts the surface (it must cut one nappe's every generator).

        Raises
        ------
        ValueError
            The section is not an ellipse (the plane is parallel to a generator or misses the solid).
        """
        basis = plane_basis(normal_enu)  # rows u, v
        q = (self.frame * self.eigenvalues) @ self.frame.T
        o = np.asarray(point_enu_m, dtype=float) - self.origin_enu_m
        q2 = basis @ q @ basis.T
        g = basis @ q @ o
        centre_2d = -np.linalg.solve(q2, g)
        at_centre = float(o @ q @ o) - self.level - float(g @ np.linalg.solve(q2, g))
        if at_centre >= 0.0:
            raise ValueError("the plane does not cut the solid in an ellipse")
        values, vectors = np.linalg.eigh(q2 / -at_centre)
        if values[0] <= 0.0:
            raise ValueError("the plane does not cut the solid in an ellipse")
        centre = np.asarray(point_enu_m, dtype=float) + centre_2d @ basis
        return PlaneEllipse(centre, unit(normal_enu), vectors.T @ basis, values)


@dataclass(frozen=True, eq=False)
class PlaneEllipse:
    """An ellipse ``sum_i q_i (axes_i . (x - c))^2 = 1`` in the plane through ``c`` of normal ``n``.

    Attributes
    ----------
    center_enu_m : (3,) centre ``c``.
    normal_enu : (3,) unit normal of its plane.
    axes_enu : (2, 3) unit principal directions in the plane.
    eigenvalues : (2,) ``q_i = 1 / semi_axis_i^2`` (1/m^2).
    """

    center_enu_m: FloatArray
    normal_enu: FloatArray
    axes_enu: FloatArray
    eigenvalues: FloatArray

    def coordinates(self, points_enu_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Heights ``(N,)`` above the plane and principal in-plane coordinates ``(N, 2)`` (m)."""
        rel = np.asarray(points_enu_m, dtype=float) - self.center_enu_m
        return rel @ self.normal_enu, rel @ self.axes_enu.T

    def contains(self, in_plane_m: FloatArray) -> NDArray[np.bool_]:
        """Whether in-plane coordinates ``(N, 2)`` lie on the elliptic disc."""
        return (in_plane_m * in_plane_m) @ self.eigenvalues <= 1.0

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        """Distance (m) from ``(N, 3)`` points to the ellipse (the curve): the height above its plane and
        the in-plane distance of the point's projection, which has the same nearest point."""
        h, w = self.coordinates(points_enu_m)
        z = _secular_nearest(self.eigenvalues, w, 1.0)
        return np.hypot(h, np.linalg.norm(w - z, axis=1))


def _secular_nearest(q: FloatArray, p: FloatArray, level: float) -> FloatArray:
    """Nearest points ``(N, k)`` of the central quadric ``sum q_i z_i^2 = level`` to the rows of ``p``
    (principal coordinates, ``k = 3`` for a surface, 2 for an ellipse), each in the same octant as its
    point (see :class:`ConicalQuadric`)."""
    if len(p) == 0:
        return p.copy()
    q_max, q_min = float(q.max()), float(q.min())
    p2 = p * p
    outside = p2 @ q - level > 0.0
    if q_min < 0.0:
        top = np.full(len(p), -1.0 / q_min)
    else:  # beyond mu = sqrt(sum_{q_i > 0} p_i^2 / q_i / level), G < 0
        pos = q > 0.0
        top = np.sqrt((p2[:, pos] / q[pos]).sum(axis=1) / level) * (1.0 + 1e-12) + 1e-300
    lo = np.where(outside, 0.0, -1.0 / q_max)
    hi = np.where(outside, top, 0.0)
    mu = np.zeros(len(p))
    scale = 1.0 / q_max
    width = hi - lo
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for k in range(_SECULAR_MAX_ITERATIONS):
            den = 1.0 + mu[:, None] * q
            z = np.where(p == 0.0, 0.0, p / den)
            g = (z * z) @ q - level
            slope = -2.0 * ((z * z / den) @ (q * q))
            right = g > 0.0
            lo = np.where(right, mu, lo)
            hi = np.where(right, hi, mu)
            newton = mu - g / slope
            step_ok = (newton > lo) & (newton < hi)
            if k % 4 == 3:  # the bracket has not halved in four steps: bisect (guaranteed progress)
                step_ok &= hi - lo <= 0.5 * width
                width = hi - lo
            nxt = np.where(g == 0.0, mu, np.where(step_ok, newton, 0.5 * (lo + hi)))
            converged = np.abs(nxt - mu) <= 4e-16 * (np.abs(mu) + scale)
            mu = nxt
            if converged.all():
                break
    den = 1.0 + mu[:, None] * q
    with np.errstate(divide="ignore", invalid="ignore"):
        z = np.where(p == 0.0, 0.0, p / den)
    # coordinates at the root's pole (p_j zero or nearly: z_j = p_j / (1 + mu q_j) is ill-conditioned)
    # share what the constraint leaves, in the point's own direction among them (exact for equal q_j)
    for sense in (1.0, -1.0):  # the pole of the largest q (mu -> -1/q_max), of a negative q (cones)
        at = (den < _POLE_GAP) & (sense * q > 0.0)[None, :]
        rows = at.any(axis=1)
        if not rows.any():
            continue
        zr, pr, ar = z[rows], p[rows], at[rows]
        others = np.where(ar, 0.0, zr)  # z at the pole may have overflowed
        rest = (others * others) @ q
        share = np.sqrt(np.maximum(sense * (level - rest), 0.0))
        toward = np.where(ar, pr, 0.0)
        largest = np.abs(toward).max(axis=1, keepdims=True)
        toward = np.divide(toward, largest, out=np.zeros_like(toward), where=largest > 0.0)  # no underflow
        size = np.sqrt((toward * toward) @ np.abs(q))
        with np.errstate(divide="ignore", invalid="ignore"):  # unselected columns may divide by q = 0
            first = np.eye(len(q))[np.argmax(ar, axis=1)] / np.sqrt(np.abs(q))
            direction = np.where((size > 0.0)[:, None], toward / size[:, None], first)
        z[rows] = np.where(ar, direction * share[:, None], zr)
    return z
