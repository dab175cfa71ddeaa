"""Distance fields of shapes and obstacles (ENU metres) for the visibility and safety tests.

Every collider returns, for ``(N, 3)`` points, a distance that is exact or a lower bound of the true
Euclidean distance (negative inside a solid), so sphere tracing along a segment never skips a surface
and a "closer than the margin" verdict is never optimistic. Thin structures (points, cables, plates,
discs) are unsigned. Each collider carries a bounding sphere for a cheap pre-filter
(:meth:`Collider.near_points`, :meth:`Collider.near_segments`); a fenced no-fly column
(:class:`ColumnCollider`), unbounded in height, uses a bounding circle instead.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from services.calculation.geometry import (
    ConicalQuadric,
    PlaneEllipse,
    nearest_segment_distance,
    plane_basis,
    point_segment_distance,
    polygon_sdf_2d,
)

__all__ = [
    "Collider",
    "ColumnCollider",
    "ConicalCollider",
    "ConvexPolyhedronCollider",
    "DiscCollider",
    "ObliqueConicalCollider",
    "PlateCollider",
    "PointCollider",
    "PolylineCollider",
    "PrismCollider",
]

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class Collider:
    """Base: an id, whether it is a solid, and a bounding sphere (centre, radius in m)."""

    id: str
    center_enu_m: FloatArray
    radius_m: float
    solid: bool

    def distance(self, points_enu_m: FloatArray) -> FloatArray:  # pragma: no cover - abstract
        """Distance (m) from ``(N, 3)`` points; negative inside a solid."""
        raise NotImplementedError

    def near_points(self, points_enu_m: FloatArray, margin_m: float) -> NDArray[np.bool_]:
        """Which of ``(N, 3)`` points may lie within ``margin_m`` of the collider (bounding test)."""
        return np.linalg.norm(points_enu_m - self.center_enu_m, axis=1) <= self.radius_m + margin_m

    def near_segments(
        self, starts_enu_m: FloatArray, ends_enu_m: FloatArray, margin_m: float
    ) -> NDArray[np.bool_]:
        """Which of the ``(M, 3)`` segments may pass within ``margin_m`` of the collider."""
        return point_segment_distance(self.center_enu_m, starts_enu_m, ends_enu_m) <= self.radius_m + margin_m


def _bounding(points: FloatArray) -> tuple[FloatArray, float]:
    lo, hi = points.min(axis=0), points.max(axis=0)
    center = 0.5 * (lo + hi)
    return center, float(np.linalg.norm(points - center, axis=1).max())


@dataclass(frozen=True, eq=False)
class PointCollider(Collider):
    """A point."""

    @classmethod
    def build(cls, id: str, point: FloatArray) -> PointCollider:
        return cls(id=id, center_enu_m=np.asarray(point, float), radius_m=0.0, solid=False)

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        return np.linalg.norm(points_enu_m - self.center_enu_m, axis=1)


@dataclass(frozen=True, eq=False)
class PolylineCollider(Collider):
    """A chain of segments (lines, polylines, catenaries discretised finely)."""

    vertices_enu_m: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    deviation_m: float = 0.0
    """Largest distance of the true curve from the chain: subtracted so the field stays a lower bound."""

    @classmethod
    def build(cls, id: str, vertices: FloatArray, deviation_m: float = 0.0) -> PolylineCollider:
        c, r = _bounding(vertices)
        return cls(
            id=id,
            center_enu_m=c,
            radius_m=r + deviation_m,
            solid=False,
            vertices_enu_m=vertices,
            deviation_m=deviation_m,
        )

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        d = nearest_segment_distance(points_enu_m, self.vertices_enu_m[:-1], self.vertices_enu_m[1:])
        return np.maximum(d - self.deviation_m, 0.0) if self.deviation_m else d


@dataclass(frozen=True, eq=False)
class PlateCollider(Collider):
    """A flat polygon of no thickness."""

    origin_enu_m: FloatArray = field(default_factory=lambda: np.zeros(3))
    basis: FloatArray = field(default_factory=lambda: np.eye(3)[:2])
    normal_enu: FloatArray = field(default_factory=lambda: np.eye(3)[2])
    polygon_2d_m: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))

    @classmethod
    def build(cls, id: str, vertices: FloatArray, normal: FloatArray) -> PlateCollider:
        c, r = _bounding(vertices)
        basis = plane_basis(normal)
        poly = (vertices - vertices[0]) @ basis.T
        return cls(
            id=id,
            center_enu_m=c,
            radius_m=r,
            solid=False,
            origin_enu_m=vertices[0],
            basis=basis,
            normal_enu=normal,
            polygon_2d_m=poly,
        )

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        rel = points_enu_m - self.origin_enu_m
        h = rel @ self.normal_enu
        d2 = polygon_sdf_2d(rel @ self.basis.T, self.polygon_2d_m)
        return np.hypot(np.maximum(d2, 0.0), h)


@dataclass(frozen=True, eq=False)
class DiscCollider(Collider):
    """A flat disc of no thickness."""

    normal_enu: FloatArray = field(default_factory=lambda: np.eye(3)[2])

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        rel = points_enu_m - self.center_enu_m
        h = rel @ self.normal_enu
        rho = np.linalg.norm(rel - h[:, None] * self.normal_enu, axis=1)
        return np.hypot(np.maximum(rho - self.radius_m, 0.0), h)


@dataclass(frozen=True, eq=False)
class ConicalCollider(Collider):
    """A solid right circular frustum (cylinder: equal radii; cone: top radius 0), optionally cut by
    half-spaces ``normal . (p - point) <= 0`` (the cut makes the field a lower bound outside, too low
    near a tilted rim: truncated shapes use the exact :class:`ObliqueConicalCollider` instead)."""

    base_enu_m: FloatArray = field(default_factory=lambda: np.zeros(3))
    axis_enu: FloatArray = field(default_factory=lambda: np.eye(3)[2])
    height_m: float = 1.0
    bottom_radius_m: float = 1.0
    top_radius_m: float = 1.0
    cut_normals: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    cut_offsets: FloatArray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def build(
        cls,
        id: str,
        base: FloatArray,
        axis_vector: FloatArray,
        bottom_radius_m: float,
        top_radius_m: float,
        cuts: list[tuple[FloatArray, FloatArray]] = (),  # type: ignore[assignment]
    ) -> ConicalCollider:
        h = float(np.linalg.norm(axis_vector))
        w = axis_vector / h
        center = base + 0.5 * axis_vector
        radius = float(np.hypot(0.5 * h, max(bottom_radius_m, top_radius_m)))
        normals = np.array([n for _, n in cuts], float).reshape(-1, 3)
        offsets = np.array([float(n @ p) for p, n in cuts])
        return cls(
            id=id,
            center_enu_m=center,
            radius_m=radius,
            solid=True,
            base_enu_m=base,
            axis_enu=w,
            height_m=h,
            bottom_radius_m=bottom_radius_m,
            top_radius_m=top_radius_m,
            cut_normals=normals,
            cut_offsets=offsets,
        )

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        # capped-cone distance in the meridian plane (after I. Quilez), exact for the frustum
        rel = points_enu_m - self.base_enu_m
        hh = 0.5 * self.height_m
        y = rel @ self.axis_enu - hh
        x = np.linalg.norm(rel - (y + hh)[:, None] * self.axis_enu, axis=1)
        r1, r2 = self.bottom_radius_m, self.top_radius_m
        k2x, k2y = r2 - r1, 2.0 * hh
        cax = x - np.minimum(x, np.where(y < 0.0, r1, r2))
        cay = np.abs(y) - hh
        t = np.clip(((r2 - x) * k2x + (hh - y) * k2y) / (k2x * k2x + k2y * k2y), 0.0, 1.0)
        cbx = x - r2 + k2x * t
        cby = y - hh + k2y * t
        sign = np.where((cbx < 0.0) & (cay < 0.0), -1.0, 1.0)
        d = sign * np.sqrt(np.minimum(cax * cax + cay * cay, cbx * cbx + cby * cby))
        if len(self.cut_offsets):
            d = np.maximum(d, (points_enu_m @ self.cut_normals.T - self.cut_offsets).max(axis=1))
        return d


@dataclass(frozen=True, eq=False)
class ObliqueConicalCollider(Collider):
    """A solid oblique circular cylinder or cone (base planes of normal ``n`` not perpendicular to the
    axis, every section parallel to them a circle centred on the axis line), whole or truncated.

    The solid is the intersection of the infinite lateral solid ``L`` (:class:`ConicalQuadric`) with the
    half-spaces ``H_k`` beyond which it is cut: the two base planes (one for a cone, whose apex closes
    it) or the two truncation planes. Inside, the distance to the boundary is ``max(sd_L, sd_H)``.
    Outside, the nearest point of a convex intersection is the nearest point of ``L`` if that lies in
    every ``H_k``, else the foot on a violated plane if that lies on its end face, else a point where
    faces meet: a rim, the ellipse (a circle for a base) in which the plane cuts ``L``; the planes never
    meet inside the solid. So the field is exact everywhere, cut or not (:class:`ConicalCollider`'s cut
    field is a lower bound).
    """

    quadric: ConicalQuadric
    plane_normals: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """(K, 3) outward unit normals of the end planes."""
    plane_offsets: FloatArray = field(default_factory=lambda: np.zeros(0))
    rims: tuple[PlaneEllipse, ...] = ()

    @classmethod
    def build(
        cls,
        id: str,
        base: FloatArray,
        axis_vector: FloatArray,
        base_normal: FloatArray,
        radius_m: float,
        *,
        cone: bool,
        cuts: Sequence[tuple[FloatArray, FloatArray]] = (),
    ) -> ObliqueConicalCollider:
        """Parameters: base centre, axis vector to the top centre / apex (m), base-plane normal (any
        length or sense), base radius, cone or cylinder, and for a truncated solid its two cut planes
        ``(point, outward unit normal)`` (each cutting every generator between the ends)."""
        n = base_normal / np.linalg.norm(base_normal)
        n = n if float(n @ axis_vector) > 0.0 else -n
        lean = axis_vector - float(n @ axis_vector) * n
        # farthest point from the axis midpoint: a base rim point, |-A/2 + R c|, largest along the lean
        bound = float(
            np.sqrt(0.25 * axis_vector @ axis_vector + radius_m**2 + radius_m * np.linalg.norm(lean))
        )
        quadric = ConicalQuadric.build(base, axis_vector, n, radius_m, cone=cone)
        ends = [(base, -n)] + ([] if cone else [(base + axis_vector, n)])
        planes = list(cuts) if cuts else ends
        return cls(
            id=id,
            center_enu_m=base + 0.5 * axis_vector,
            radius_m=bound * (1.0 + 1e-12),
            solid=True,
            quadric=quadric,
            plane_normals=np.array([nk for _, nk in planes], float),
            plane_offsets=np.array([float(nk @ pk) for pk, nk in planes]),
            rims=tuple(quadric.plane_section(pk, nk) for pk, nk in planes),
        )

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        sd_l, near = self.quadric.nearest(points_enu_m)
        sd_h = points_enu_m @ self.plane_normals.T - self.plane_offsets  # (N, K)
        scale = max(1.0, float(np.abs(self.plane_offsets).max()))
        beyond = near @ self.plane_normals.T - self.plane_offsets  # of the lateral nearest points
        lateral = (sd_l > 0.0) & np.all(beyond <= 1e-9 * scale, axis=1)
        inside = (sd_l <= 0.0) & np.all(sd_h <= 0.0, axis=1)
        out = np.where(inside, np.maximum(sd_l, sd_h.max(axis=1)), sd_l)
        rest = np.flatnonzero(~inside & ~lateral)  # nearest to an end face or a rim
        if len(rest):
            p = points_enu_m[rest]
            face = np.full(len(rest), np.inf)
            for k, ellipse in enumerate(self.rims):
                _, in_plane = ellipse.coordinates(p)
                foot_on_face = (sd_h[rest, k] > 0.0) & ellipse.contains(in_plane)
                face = np.where(foot_on_face, np.minimum(face, sd_h[rest, k]), face)
            at_rim = np.flatnonzero(~np.isfinite(face))
            if len(at_rim):
                face[at_rim] = np.min([e.distance(p[at_rim]) for e in self.rims], axis=0)
            out[rest] = face
        return out


@dataclass(frozen=True, eq=False)
class ConvexPolyhedronCollider(Collider):
    """A convex solid as an intersection of half-spaces (outward unit normals, offsets): the largest
    plane distance, exact inside and a lower bound outside."""

    normals: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    offsets: FloatArray = field(default_factory=lambda: np.zeros(0))

    @classmethod
    def build(
        cls, id: str, vertices: FloatArray, normals: FloatArray, points_on: FloatArray
    ) -> ConvexPolyhedronCollider:
        c, r = _bounding(vertices)
        return cls(
            id=id,
            center_enu_m=c,
            radius_m=r,
            solid=True,
            normals=normals,
            offsets=np.einsum("ij,ij->i", normals, points_on),
        )

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        return (points_enu_m @ self.normals.T - self.offsets).max(axis=1)


@dataclass(frozen=True, eq=False)
class PrismCollider(Collider):
    """A solid prism (also no-fly volumes): a simple base polygon swept along an offset vector.

    The field is the exact extrusion distance in sheared coordinates divided by the shear's largest
    singular value: a lower bound of the Euclidean distance (exact for a right prism).
    """

    origin_enu_m: FloatArray = field(default_factory=lambda: np.zeros(3))
    basis: FloatArray = field(default_factory=lambda: np.eye(3)[:2])
    normal_enu: FloatArray = field(default_factory=lambda: np.eye(3)[2])
    offset_enu_m: FloatArray = field(default_factory=lambda: np.eye(3)[2])
    height_m: float = 1.0
    polygon_2d_m: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    lipschitz: float = 1.0

    @classmethod
    def build(
        cls, id: str, base_vertices: FloatArray, normal: FloatArray, offset: FloatArray
    ) -> PrismCollider:
        n = normal if float(normal @ offset) > 0 else -normal
        height = float(n @ offset)
        basis = plane_basis(n)
        # linear map p -> (u, v, height coordinate) after removing the shear
        shear = np.vstack([basis - np.outer(basis @ offset / height, n), n])
        lipschitz = float(np.linalg.norm(shear, 2))
        c, r = _bounding(np.vstack([base_vertices, base_vertices + offset]))
        poly = (base_vertices - base_vertices[0]) @ basis.T
        return cls(
            id=id,
            center_enu_m=c,
            radius_m=r,
            solid=True,
            origin_enu_m=base_vertices[0],
            basis=basis,
            normal_enu=n,
            offset_enu_m=offset,
            height_m=height,
            polygon_2d_m=poly,
            lipschitz=lipschitz,
        )

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        rel = points_enu_m - self.origin_enu_m
        hgt = rel @ self.normal_enu
        flat = rel - (hgt / self.height_m)[:, None] * self.offset_enu_m
        d2 = polygon_sdf_2d(flat @ self.basis.T, self.polygon_2d_m)
        dz = np.abs(hgt - 0.5 * self.height_m) - 0.5 * self.height_m
        outside = np.hypot(np.maximum(d2, 0.0), np.maximum(dz, 0.0))
        inside = np.minimum(np.maximum(d2, dz), 0.0)
        return (outside + inside) / self.lipschitz


@dataclass(frozen=True, eq=False)
class ColumnCollider(Collider):
    """A fenced no-fly volume as the vehicle's geofence sees it: a solid vertical column over its
    footprint, unbounded above and below.

    A MAVLink exclusion fence polygon carries no floor or ceiling, so a vehicle that crosses the
    footprint breaches its fence at any height; the plan therefore keeps clear of the whole column. The
    field is the horizontal signed distance to the footprint polygon, which is the exact Euclidean
    distance to the column. ``center_enu_m`` and ``radius_m`` are a bounding *circle* (centre at height
    0); :meth:`near_points` and :meth:`near_segments` test in plan view. ``floor_m`` and ``ceiling_m``
    keep the volume's own extent for tests that are about what stands there rather than where the vehicle
    may fly (lines of sight: :meth:`finite`).
    """

    polygon_2d_m: FloatArray = field(default_factory=lambda: np.zeros((0, 2)))
    """(M, 2) footprint vertices, east and north (m)."""
    floor_m: float = -np.inf
    ceiling_m: float = np.inf

    @classmethod
    def build(cls, id: str, footprint_enu_m: FloatArray, floor_m: float, ceiling_m: float) -> ColumnCollider:
        """Parameters: the footprint ``(M, 3)`` or ``(M, 2)`` in ENU metres (heights ignored), and the
        volume's floor and ceiling above take-off (m)."""
        poly = np.asarray(footprint_enu_m, float)[:, :2].copy()
        lo, hi = poly.min(axis=0), poly.max(axis=0)
        centre = 0.5 * (lo + hi)
        return cls(
            id=id,
            center_enu_m=np.array([centre[0], centre[1], 0.0]),
            radius_m=float(np.linalg.norm(poly - centre, axis=1).max()),
            solid=True,
            polygon_2d_m=poly,
            floor_m=float(floor_m),
            ceiling_m=float(ceiling_m),
        )

    def distance(self, points_enu_m: FloatArray) -> FloatArray:
        return polygon_sdf_2d(points_enu_m[:, :2], self.polygon_2d_m)

    def near_points(self, points_enu_m: FloatArray, margin_m: float) -> NDArray[np.bool_]:
        d = np.linalg.norm(points_enu_m[:, :2] - self.center_enu_m[:2], axis=1)
        return d <= self.radius_m + margin_m

    def near_segments(
        self, starts_enu_m: FloatArray, ends_enu_m: FloatArray, margin_m: float
    ) -> NDArray[np.bool_]:
        d = point_segment_distance(self.center_enu_m[:2], starts_enu_m[:, :2], ends_enu_m[:, :2])
        return d <= self.radius_m + margin_m

    def finite(self) -> PrismCollider:
        """The volume between its floor and ceiling: what stands there (or is reserved) as a solid."""
        base = np.column_stack([self.polygon_2d_m, np.full(len(self.polygon_2d_m), self.floor_m)])
        return PrismCollider.build(
            self.id, base, np.array([0.0, 0.0, 1.0]), np.array([0.0, 0.0, self.ceiling_m - self.floor_m])
        )
