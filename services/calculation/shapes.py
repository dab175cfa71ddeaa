"""Inspection shapes in local ENU metres: validation, sub-figure sampling and colliders.

:func:`build_geometry` turns a :mod:`shared.messages.mission` shape (geodetic) into one of the classes
here, refusing degenerate input with :class:`InputError` naming the field. Each class samples its
sub-figures (:meth:`ShapeGeometry.samples`) and gives its collider.

The cylinder wall follows the paper's section 3.4.1 with these departures from the print:

* circles are spaced evenly along the axis so both the bottom and the top circle are sampled
  (equation 1 gives ``H / d_H`` circles and misses the top one unless ``d_H`` divides ``H``);
* the local-to-ENU rotation maps the local axis onto the real axis (:func:`geometry.axis_rotation`;
  equation 3 with equation 2's ``alpha`` turns a vertical cylinder horizontal, and ``beta`` needs
  ``atan2``);
* the outward normal is computed from the surface parametrisation, ``dP/dtheta x dP/dt``, which for a
  right cylinder equals equation 4's ``(d x d_ij) x d`` normalised.

Cylinders, cones and their truncations share one parametrisation: ``P(theta, t) = B(theta) + t D(theta)``
with ``B = c_b + R_b c(theta)``, ``D = (c_t - c_b) + (R_t - R_b) c(theta)`` and ``c(theta)`` the unit
radial direction in the base plane; wall samples run along each generator (constant ``theta``) at the
linear step.

Oblique cylinders and cones go beyond the paper, whose print treats the right (straight) cylinder only.
Their base planes have a normal ``n`` (``base_normal_enu``) that is not along the axis ``A = c_t - c_b``;
``c(theta) = cos(theta) e1 + sin(theta) e2`` then spans the base plane (``e1, e2`` the first columns of
:func:`geometry.axis_rotation` applied to ``n``, ``e1 x e2 = n``), so the section ``t = const`` is a
circle of radius ``R_b + t (R_t - R_b)`` in a plane parallel to the base, centred at ``c_b + t A`` on
the axis line: the same formula, a different plane for ``c``. What changes with the lean:

* the outward normal ``dP/dtheta x dP/dt = r(t) (c' x D)`` is no longer the radial direction ``c``: it is
  ``(n . A) c + ((c' x A_lean) . n - (R_t - R_b)) n`` with ``A_lean = A - (n . A) n`` the lean (the part
  of ``A`` in the base plane); its radial part ``(n . A) c`` keeps it outward. It is constant along a
  generator, as on any cylinder or cone. Equation 4 (``(d x d_ij) x d``, the direction across the axis)
  is right only on the four generators through the ends of the cross-section ellipse's axes: at a 30 deg
  lean it is 8 deg off the surface normal half-way between them;
* the base discs, circumferences and the untruncated wall's sample circles lie in planes of normal
  ``n``, not perpendicular to the axis; an untruncated oblique cone's generators differ in length, so
  its wall uses the count of the longest on all of them (sections parallel to the base, spacing at
  most the linear distance on every generator);
* the standoffs and the collider measure to the real (elliptic) surface, see :mod:`strategies` and
  :class:`colliders.ObliqueConicalCollider`;
* the apex normal of an oblique cone is the mean of the wall normals (it lies in the apex's normal cone,
  so a waypoint along it is exactly its distance from the cone); along the axis it could be closer.

A base normal making more than :data:`MAX_BASE_LEAN_DEG` with the axis is refused (the bases would be
nearly parallel to the axis); one within 1e-9 rad of the axis is the right solid itself.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from services.calculation.colliders import (
    Collider,
    ConicalCollider,
    ConvexPolyhedronCollider,
    DiscCollider,
    ObliqueConicalCollider,
    PlateCollider,
    PointCollider,
    PolylineCollider,
    PrismCollider,
)
from services.calculation.geometry import axis_rotation, newell_normal, plane_basis, polygon_is_simple, unit
from services.calculation.sampling import (
    ConicalSurface,
    Element,
    SampleSet,
    TooManySamples,
    angle_count,
    check_samples,
    face_grid,
    segment_count,
    segment_samples,
)
from services.calculation.subfigures import (
    CURVE_SEGMENTS,
    WALL_GENERATORS,
    PlanarRegionDistance,
    PointDistance,
    SegmentsDistance,
    SubfigureDistance,
)
from shared.errors import InputError
from shared.messages import mission as m

__all__ = [
    "MAX_BASE_LEAN_DEG",
    "CatenaryGeometry",
    "CircleGeometry",
    "ConicalGeometry",
    "PointGeometry",
    "PolygonGeometry",
    "PolyhedronGeometry",
    "PolylineGeometry",
    "SamplingSteps",
    "ShapeGeometry",
    "ToEnu",
    "build_geometry",
]

FloatArray = NDArray[np.float64]
ToEnu = Callable[[Sequence[m.GeoPoint]], FloatArray]

_PLANAR_TOLERANCE_M = 0.01
_MIN_POLYGON_AREA_M2 = 0.01
"""The smallest polygon (a face, a plate, a prism's base) taken as one: 10 x 10 cm, as no-fly footprints."""
MAX_BASE_LEAN_DEG = 80.0
"""Largest angle (deg) between a cylinder's or cone's base normal and its axis."""


@dataclass(frozen=True)
class SamplingSteps:
    """Sampling distances of a measurement process (``None`` when not given) and its field path."""

    linear_m: float | None
    angular_rad: float | None
    field: str

    def linear(self, subfigure: str) -> float:
        if self.linear_m is None:
            raise InputError(f"{self.field}.linear_sampling_distance_m: required to sample the {subfigure}")
        return self.linear_m

    def angular(self, subfigure: str) -> float:
        if self.angular_rad is None:
            raise InputError(
                f"{self.field}.angular_sampling_distance_deg: required to sample the {subfigure}"
            )
        return self.angular_rad


class ShapeGeometry(ABC):
    """A shape in ENU metres."""

    kind: str
    convex: bool = True
    normals_defined: bool = True
    """False for points and free curves, where normal illumination is ambiguous."""

    def samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        """Sample sets of a sub-figure (a group such as ``lateral_faces`` yields one per face), each with
        the distance field of its own sub-figure."""
        try:
            sets = self._samples(subfigure, steps)
        except TooManySamples as exc:
            raise InputError(
                f"{steps.field}: sampling the {subfigure} at these sampling distances would take {exc}; "
                "give larger linear_sampling_distance_m / angular_sampling_distance_deg"
            ) from None
        return [replace(ss, distance=self.distance(ss.subfigure)) for ss in sets]

    @abstractmethod
    def _samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        """The sample sets, without their distance fields."""

    @abstractmethod
    def distance(self, subfigure: str) -> SubfigureDistance:
        """The distance field of one sub-figure (one face or edge of a group) as it is."""

    @abstractmethod
    def collider(self, id: str) -> Collider:
        """The shape as an obstacle."""


# ------------------------------------------------------------------------------------- 0-D and 1-D


class PointGeometry(ShapeGeometry):
    kind = "point"
    normals_defined = False

    def __init__(self, point: FloatArray) -> None:
        self.point = point

    def _samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        return [SampleSet(subfigure, self.point[None, :].copy(), None, "point")]

    def distance(self, subfigure: str) -> SubfigureDistance:
        return PointDistance(self.point)

    def collider(self, id: str) -> Collider:
        return PointCollider.build(id, self.point)


def _curve_set(
    subfigure: str, points: FloatArray, tangents: FloatArray, normals: FloatArray | None
) -> SampleSet:
    return SampleSet(subfigure, points, normals, "curve", tangents_enu=unit(tangents))


class PolylineGeometry(ShapeGeometry):
    """Straight lines and polylines: consecutive distinct vertices."""

    normals_defined = False

    def __init__(self, kind: str, vertices: FloatArray, field: str) -> None:
        self.kind = kind
        lengths = np.linalg.norm(np.diff(vertices, axis=0), axis=1)
        for k in np.flatnonzero(lengths < 1e-6):
            name = "end" if kind == "line" else f"vertices[{k + 1}]"
            raise InputError(f"{field}.{name}: coincides with the previous point (a zero-length segment)")
        self.vertices = vertices

    def _samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        step = steps.linear(subfigure)
        lengths = np.linalg.norm(np.diff(self.vertices, axis=0), axis=1)
        check_samples(sum(segment_count(float(length), step) for length in lengths))
        pts, tans = [], []
        for k, (a, b) in enumerate(zip(self.vertices[:-1], self.vertices[1:], strict=True)):
            seg = segment_samples(a, b, step)
            seg = seg if k == 0 else seg[1:]
            pts.append(seg)
            tans.append(np.broadcast_to(b - a, seg.shape))
        return [_curve_set(subfigure, np.vstack(pts), np.vstack(tans), None)]

    def distance(self, subfigure: str) -> SubfigureDistance:
        return SegmentsDistance.chain(self.vertices)

    def collider(self, id: str) -> Collider:
        return PolylineCollider.build(id, self.vertices)


class CatenaryGeometry(ShapeGeometry):
    """``z(x) = z_A + a (cosh((x - x0)/a) - cosh(x0/a))`` along the horizontal span ``x`` in ``[0, S]``,
    with ``a``, ``x0`` solved so the curve passes through both ends and hangs ``sag_m`` below the chord at
    mid-span. Samples are evenly spaced in arc length (closed-form arc length and its inverse)."""

    kind = "catenary"
    normals_defined = False

    def __init__(self, start: FloatArray, end: FloatArray, sag_m: float, field: str) -> None:
        horizontal = end[:2] - start[:2]
        span = float(np.linalg.norm(horizontal))
        if span < 1e-3:
            raise InputError(
                f"{field}.end: the attachment points must be horizontally apart (span {span:.3g} m)"
            )
        self.start, self.span_m = start, span
        self.direction = np.array([horizontal[0] / span, horizontal[1] / span, 0.0])
        dz = float(end[2] - start[2])

        def x0_of(a: float) -> float:
            return span / 2.0 - a * math.asinh(dz / (2.0 * a * math.sinh(span / (2.0 * a))))

        def sag_of(a: float) -> float:
            x0 = x0_of(a)
            z_mid = a * (math.cosh((span / 2.0 - x0) / a) - math.cosh(x0 / a))
            return dz / 2.0 - z_mid

        lo, hi = span * 1e-3, span * 1e6
        if not sag_of(hi) < sag_m < sag_of(lo):
            raise InputError(
                f"{field}.sag_m: {sag_m:g} m is outside the catenary's range for a {span:.1f} m span"
            )
        # the sag falls monotonically as the catenary parameter grows: bisection on log(a) brackets the
        # root to a relative 1e-14 in under 100 steps (scipy.optimize's brentq did it too, but importing
        # scipy.optimize took longer than the whole plan)
        for _ in range(200):
            mid = math.sqrt(lo * hi)
            if sag_of(mid) > sag_m:
                lo = mid
            else:
                hi = mid
            if hi / lo - 1.0 < 1e-14:
                break
        a = math.sqrt(lo * hi)
        self.a_m, self.x0_m = float(a), float(x0_of(a))

    def point_at(self, x: FloatArray) -> FloatArray:
        """Curve points at horizontal distances ``x`` (m) from the start, shape (N, 3)."""
        a, x0 = self.a_m, self.x0_m
        z = a * (np.cosh((x - x0) / a) - math.cosh(x0 / a))
        return self.start + x[:, None] * self.direction + z[:, None] * np.array([0.0, 0.0, 1.0])

    def arc_length(self, x: FloatArray) -> FloatArray:
        a, x0 = self.a_m, self.x0_m
        return a * (np.sinh((x - x0) / a) + math.sinh(x0 / a))

    def _samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        a, x0 = self.a_m, self.x0_m
        total = float(self.arc_length(np.array([self.span_m]))[0])
        s = np.linspace(0.0, total, segment_count(total, steps.linear(subfigure)))
        x = x0 + a * np.arcsinh(s / a - math.sinh(x0 / a))
        x[-1] = self.span_m
        tangent = self.direction + np.sinh((x - x0) / a)[:, None] * np.array([0.0, 0.0, 1.0])
        return [_curve_set(subfigure, self.point_at(x), tangent, None)]

    def distance(self, subfigure: str) -> SubfigureDistance:
        return SegmentsDistance.chain(self.point_at(np.linspace(0.0, self.span_m, CURVE_SEGMENTS + 1)))

    def collider(self, id: str) -> Collider:
        chain = self.point_at(np.linspace(0.0, self.span_m, 49))
        fine = self.point_at(np.linspace(0.0, self.span_m, 48 * 16 + 1))
        deviation = float(PolylineCollider.build(id, chain).distance(fine).max())
        return PolylineCollider.build(id, chain, deviation_m=deviation * 1.01 + 1e-6)


# ------------------------------------------------------------------------------------------ planar


def _planar_polygon(vertices: FloatArray, field: str) -> tuple[FloatArray, FloatArray]:
    """Check a polygon is planar and simple; return its unit normal (right-hand rule) and 2-D coords."""
    centroid = vertices.mean(axis=0)
    _, sv, vt = np.linalg.svd(vertices - centroid)
    if sv[1] < 1e-9:
        raise InputError(f"{field}: the polygon has no area (collinear or coincident vertices)")
    n = vt[2]
    off = np.abs((vertices - centroid) @ n)
    worst = int(np.argmax(off))
    if off[worst] > _PLANAR_TOLERANCE_M:
        raise InputError(
            f"{field}: the polygon is not planar (vertex {worst} is {off[worst]:.3f} m off its plane,"
            f" tolerance {_PLANAR_TOLERANCE_M} m)"
        )
    basis = plane_basis(n)
    flat = (vertices - vertices[0]) @ basis.T
    if not polygon_is_simple(flat):
        raise InputError(f"{field}: the polygon is self-intersecting (or has repeated vertices)")
    area = 0.5 * abs(float(np.sum(flat[:, 0] * np.roll(flat[:, 1], -1)
                                 - np.roll(flat[:, 0], -1) * flat[:, 1])))
    if area < _MIN_POLYGON_AREA_M2:  # collinear vertices projected from degrees are a hair off a line
        raise InputError(
            f"{field}: the polygon has no area ({area:.2g} m^2, under {_MIN_POLYGON_AREA_M2:g} m^2: collinear"
            " or coincident vertices)"
        )
    if float(newell_normal(vertices) @ n) < 0.0:  # right-hand rule
        n = -n
        basis = plane_basis(n)
        flat = (vertices - vertices[0]) @ basis.T
    return n, flat


def _is_convex(flat: FloatArray) -> bool:
    d1 = np.roll(flat, -1, axis=0) - flat
    d2 = np.roll(d1, -1, axis=0)
    cross = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    return bool(np.all(cross >= -1e-9) or np.all(cross <= 1e-9))


def _edges_set(
    subfigure: str, loops: list[tuple[FloatArray, FloatArray, FloatArray]], step: float
) -> SampleSet:
    """Samples of segments ``(a, b, normal)`` forming a closed loop (shared corners once)."""
    check_samples(sum(segment_count(float(np.linalg.norm(b - a)), step) for a, b, _ in loops))
    pts, tans, nrms = [], [], []
    for a, b, n in loops:
        seg = segment_samples(a, b, step)[:-1]
        pts.append(seg)
        tans.append(np.broadcast_to(b - a, seg.shape))
        nrms.append(np.broadcast_to(n, seg.shape))
    return _curve_set(subfigure, np.vstack(pts), np.vstack(tans), np.vstack(nrms))


class PolygonGeometry(ShapeGeometry):
    """A planar simple polygon seen from the side of its right-hand-rule normal."""

    kind = "polygon"

    def __init__(self, vertices: FloatArray, field: str) -> None:
        self.normal, flat = _planar_polygon(vertices, field)
        self.vertices = vertices
        self.convex = _is_convex(flat)

    def edge_normals(self) -> FloatArray:
        """In-plane outward unit normals of the edges, ``t x n`` (a flat plate's rim faces outward)."""
        t = np.roll(self.vertices, -1, axis=0) - self.vertices
        return unit(np.cross(t, self.normal))

    def _samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        if subfigure == "surface":
            pts, runs = face_grid(self.vertices, self.normal, steps.linear(subfigure))
            return [
                SampleSet(subfigure, pts, np.broadcast_to(self.normal, pts.shape).copy(), "plane", runs=runs)
            ]
        nxt = np.roll(self.vertices, -1, axis=0)
        loops = list(zip(self.vertices, nxt, self.edge_normals(), strict=True))
        return [_edges_set(subfigure, loops, steps.linear(subfigure))]

    def distance(self, subfigure: str) -> SubfigureDistance:
        if subfigure == "surface":
            return PlanarRegionDistance.of(self.vertices, self.normal)
        return SegmentsDistance.chain(self.vertices, closed=True)

    def collider(self, id: str) -> Collider:
        return PlateCollider.build(id, self.vertices, self.normal)


class CircleGeometry(ShapeGeometry):
    """A flat disc; ``normal`` gives the inspected side."""

    kind = "circle"

    def __init__(self, center: FloatArray, radius_m: float, normal: FloatArray, field: str) -> None:
        if np.linalg.norm(normal) < 1e-9:
            raise InputError(f"{field}.normal_enu: must be a non-zero vector")
        self.center, self.radius_m, self.normal = center, radius_m, unit(normal)
        self.rotation = axis_rotation(self.normal)

    def _samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        n_theta = angle_count(steps.angular(subfigure))
        theta = np.arange(n_theta) * (2.0 * np.pi / n_theta)
        radial = np.cos(theta)[:, None] * self.rotation[:, 0] + np.sin(theta)[:, None] * self.rotation[:, 1]
        if subfigure == "circumference":
            tangent = np.cross(self.normal, radial)
            return [_curve_set(subfigure, self.center + self.radius_m * radial, tangent, radial)]
        rim = self.center + self.radius_m * radial
        pts, runs = _polar_section(self.center, rim, steps.linear(subfigure))
        return [SampleSet(subfigure, pts, np.broadcast_to(self.normal, pts.shape).copy(), "plane", runs=runs)]

    def distance(self, subfigure: str) -> SubfigureDistance:
        theta = np.arange(CURVE_SEGMENTS, dtype=np.float64) * (2.0 * np.pi / CURVE_SEGMENTS)
        rim = self.center + self.radius_m * (
            np.cos(theta)[:, None] * self.rotation[:, 0] + np.sin(theta)[:, None] * self.rotation[:, 1]
        )
        if subfigure == "circumference":
            return SegmentsDistance.chain(rim, closed=True)
        return PlanarRegionDistance.of(rim, self.normal)

    def collider(self, id: str) -> Collider:
        return DiscCollider(
            id=id, center_enu_m=self.center, radius_m=self.radius_m, solid=False, normal_enu=self.normal
        )


def _polar_section(
    center: FloatArray, rim: FloatArray, step: float
) -> tuple[FloatArray, tuple[NDArray[np.intp], ...]]:
    """Polar samples of a star-shaped section: the centre, then rings ``center + s (rim - center)`` at
    ``s = k / (n - 1)`` with ``n = segment_count(max radius, step)``; each ring alternates direction."""
    radius = float(np.linalg.norm(rim - center, axis=1).max())
    n_rings = segment_count(radius, step)
    check_samples(n_rings * len(rim))
    s = np.linspace(0.0, 1.0, n_rings)[1:]
    rings = center + s[:, None, None] * (rim - center)[None, :, :]  # (rings, angles, 3)
    pts = np.vstack([center[None, :], rings.reshape(-1, 3)])
    n_theta = len(rim)
    runs = [np.array([0])] + [1 + k * n_theta + np.arange(n_theta) for k in range(len(s))]
    return pts, tuple(runs)


# ----------------------------------------------------------------------------- cylinders and cones


class ConicalGeometry(ShapeGeometry):
    """Circular cylinders and cones, right or oblique, optionally truncated by two planes (see module
    docstring).

    Parameters
    ----------
    kind : the shape kind.
    base : (3,) bottom base centre.
    axis_vector : (3,) from the base centre to the top centre / apex (m).
    bottom_radius_m, top_radius_m : radii (top 0 for a cone).
    planes : ``((point, normal), (point, normal))`` bottom and top truncation planes, or ``None``.
    field : field path for error messages.
    base_normal : (3,) normal of the base planes (any length and sense), ``None`` for a right solid.

    Attributes
    ----------
    axis : (3,) unit axis.
    base_normal : (3,) unit normal of the base planes, ``n . axis > 0`` (``axis`` itself when right).
    oblique : whether the base normal differs from the axis.
    rotation : (3, 3) :func:`axis_rotation` of ``base_normal``: its first two columns span the base
        plane and measure the angle ``theta``.
    """

    def __init__(
        self,
        kind: str,
        base: FloatArray,
        axis_vector: FloatArray,
        bottom_radius_m: float,
        top_radius_m: float,
        planes: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]] | None,
        field: str,
        *,
        base_normal: FloatArray | None = None,
    ) -> None:
        self.kind = kind
        self.is_cone = top_radius_m == 0.0
        length = float(np.linalg.norm(axis_vector))
        if length < 1e-6:
            names = ("apex", "base_center") if self.is_cone else ("top_center", "bottom_center")
            raise InputError(f"{field}.{names[0]}: coincides with {names[1]} (degenerate axis)")
        self.base, self.axis_vector = base, axis_vector
        self.axis = axis_vector / length
        self.length_m = length
        self.rb, self.rt = bottom_radius_m, top_radius_m
        self.base_normal, self.oblique = self._base_plane_normal(base_normal, field)
        self.rotation = axis_rotation(self.base_normal)
        self.planes: list[tuple[FloatArray, FloatArray]] | None = None
        if planes is not None:
            self.planes = []
            for name, (point, normal), sense in (
                ("bottom_plane", planes[0], -1.0),
                ("top_plane", planes[1], 1.0),
            ):
                if np.linalg.norm(normal) < 1e-9:
                    raise InputError(f"{field}.{name}.normal_enu: must be a non-zero vector")
                n = unit(normal)
                n = n if sense * float(n @ self.axis) >= 0.0 else -n  # outward: away from the kept part
                self.planes.append((point, n))
            self._check_truncation(field)

    def _base_plane_normal(self, normal: FloatArray | None, field: str) -> tuple[FloatArray, bool]:
        if normal is None:
            return self.axis, False
        size = float(np.linalg.norm(normal))
        if size < 1e-9:
            raise InputError(f"{field}.base_normal_enu: must be a non-zero vector")
        n = normal / size
        n = n if float(n @ self.axis) >= 0.0 else -n
        sine = float(np.linalg.norm(np.cross(n, self.axis)))
        lean_deg = math.degrees(math.atan2(sine, float(n @ self.axis)))
        if lean_deg > MAX_BASE_LEAN_DEG:
            raise InputError(
                f"{field}.base_normal_enu: makes {lean_deg:.1f} deg with the axis, more than"
                f" {MAX_BASE_LEAN_DEG:g} deg (the bases would be nearly parallel to the axis)"
            )
        if sine < 1e-9:
            return self.axis, False  # along the axis: the right solid
        return n, True

    # P(theta, t) = B(theta) + t D(theta)
    def _radial(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        c = np.cos(theta)[:, None] * self.rotation[:, 0] + np.sin(theta)[:, None] * self.rotation[:, 1]
        dc = -np.sin(theta)[:, None] * self.rotation[:, 0] + np.cos(theta)[:, None] * self.rotation[:, 1]
        return c, dc

    def _generators(self, theta: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        c, dc = self._radial(theta)
        b = self.base + self.rb * c
        d = self.axis_vector + (self.rt - self.rb) * c
        normal = unit(np.cross(dc, d))
        return b, d, normal

    def _t_range(self, theta: FloatArray) -> tuple[FloatArray, FloatArray]:
        if self.planes is None:
            return np.zeros(len(theta)), np.ones(len(theta))
        b, d, _ = self._generators(theta)
        out = []
        for point, n in self.planes:
            out.append(((point - b) @ n) / (d @ n))
        return out[0], out[1]

    def _check_truncation(self, field: str) -> None:
        assert self.planes is not None
        theta = np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False)
        _, d, _ = self._generators(theta)
        top = 1.0 - 1e-9 if self.is_cone else 1.0 + 1e-9
        for name, (_, n) in zip(("bottom_plane", "top_plane"), self.planes, strict=True):
            if np.any(np.abs(d @ n) < 1e-9):
                raise InputError(
                    f"{field}.{name}: is parallel to a generator of the {self.kind} and does not cut it"
                )
        tb, tt = self._t_range(theta)
        for name, t in (("bottom_plane", tb), ("top_plane", tt)):
            bad = (t < -1e-9) | (t > top)
            if np.any(bad):
                k = int(np.flatnonzero(bad)[0])
                raise InputError(
                    f"{field}.{name}: does not cut the {self.kind} between its ends"
                    f" (the generator at {np.degrees(theta[k]):.0f} deg meets it at {t[k]:.3f} of its length)"
                )
        if np.any(tt - tb <= 1e-9):
            raise InputError(f"{field}.top_plane: the truncation planes cross inside the {self.kind}")

    @property
    def surface(self) -> ConicalSurface:
        if self.oblique:
            return ConicalSurface(
                self.base,
                self.axis,
                self.rb,
                self.length_m if self.is_cone else None,
                base_normal_enu=self.base_normal,
            )
        return ConicalSurface(self.base, self.axis, self.rb, self.length_m if self.is_cone else None)

    def _theta(self, steps: SamplingSteps, subfigure: str) -> FloatArray:
        n = angle_count(steps.angular(subfigure))
        return np.arange(n, dtype=np.float64) * (2.0 * np.pi / n)

    def _wall(self, subfigure: str, steps: SamplingSteps) -> SampleSet:
        theta = self._theta(steps, subfigure)
        step = steps.linear(subfigure)
        b, d, normal = self._generators(theta)
        tb, tt = self._t_range(theta)
        slant = np.linalg.norm(d, axis=1) * (tt - tb)
        counts = np.array([segment_count(float(s), step) for s in slant])
        check_samples(int(counts.sum()))
        if self.oblique and self.planes is None:  # sections parallel to the base: one count for all
            counts[:] = counts.max()
        apex_cut = self.is_cone and self.planes is None  # drop the apex: its normal is undefined
        frac = np.concatenate(
            [np.linspace(0.0, 1.0, int(c))[: int(c) - 1 if apex_cut else None] for c in counts]
        )
        per = counts - 1 if apex_cut else counts
        g = np.repeat(np.arange(len(theta)), per)
        t = tb[g] + frac * (tt - tb)[g]
        pts = b[g] + t[:, None] * d[g]
        starts = np.concatenate([[0], np.cumsum(per)[:-1]])
        runs = tuple(np.arange(s, s + k) for s, k in zip(starts, per, strict=True))
        element: Element = "cone" if self.is_cone else "cylinder"
        return SampleSet(subfigure, pts, normal[g], element, surface=self.surface, runs=runs)

    def _rim(self, theta: FloatArray, which: str) -> tuple[FloatArray, FloatArray]:
        """Rim points and the outward normal of the end face (``which`` = bottom/top)."""
        b, d, _ = self._generators(theta)
        tb, tt = self._t_range(theta)
        t = tb if which == "bottom" else tt
        pts = b + t[:, None] * d
        if self.planes is not None:
            face_n = self.planes[0 if which == "bottom" else 1][1]
        else:
            face_n = -self.base_normal if which == "bottom" else self.base_normal
        return pts, face_n

    def _samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        if subfigure == "wall":
            return [self._wall(subfigure, steps)]
        if subfigure == "apex":
            return [
                SampleSet(
                    subfigure, (self.base + self.axis_vector)[None, :], self.apex_normal()[None, :], "point"
                )
            ]
        which = "top" if subfigure.startswith("top") else "bottom"
        theta = self._theta(steps, subfigure)
        rim, face_n = self._rim(theta, which)
        if subfigure.endswith("circumference"):
            _, _, wall_n = self._generators(theta)
            h = 1e-6
            tangent = self._rim(theta + h, which)[0] - self._rim(theta - h, which)[0]
            return [_curve_set(subfigure, rim, tangent, unit(wall_n + face_n))]
        if self.planes is None:
            center = self.base if which == "bottom" else self.base + self.axis_vector
        else:
            point, n = self.planes[0 if which == "bottom" else 1]
            center = self.base + self.axis_vector * float(((point - self.base) @ n) / (self.axis_vector @ n))
        pts, runs = _polar_section(center, rim, steps.linear(subfigure))
        return [SampleSet(subfigure, pts, np.broadcast_to(face_n, pts.shape).copy(), "plane", runs=runs)]

    def distance(self, subfigure: str) -> SubfigureDistance:
        if subfigure == "apex":
            return PointDistance(self.base + self.axis_vector)
        if subfigure == "wall":
            theta = np.arange(WALL_GENERATORS, dtype=np.float64) * (2.0 * np.pi / WALL_GENERATORS)
            b, d, _ = self._generators(theta)
            tb, tt = self._t_range(theta)
            return SegmentsDistance(b + tb[:, None] * d, b + tt[:, None] * d)
        theta = np.arange(CURVE_SEGMENTS, dtype=np.float64) * (2.0 * np.pi / CURVE_SEGMENTS)
        rim, face_n = self._rim(theta, "top" if subfigure.startswith("top") else "bottom")
        if subfigure.endswith("circumference"):
            return SegmentsDistance.chain(rim, closed=True)
        return PlanarRegionDistance.of(rim, face_n)

    def apex_normal(self) -> FloatArray:
        """Unit normal of a cone's apex sample: the axis of a right cone; for an oblique one the mean of
        the wall normals, inside the apex's normal cone (see module docstring)."""
        if not self.oblique:
            return self.axis.copy()
        _, _, normals = self._generators(np.linspace(0.0, 2.0 * np.pi, 360, endpoint=False))
        return unit(normals.mean(axis=0))

    def collider(self, id: str) -> Collider:
        """The solid's exact distance field: :class:`ConicalCollider` (the capped cone) for a whole right
        solid, :class:`ObliqueConicalCollider` (lateral quadric, end planes, rims) for an oblique or a
        truncated one, right truncated solids included: a cut right solid is the quadric's special case
        with a circular cross-section, and the capped-cone field with the cut half-spaces on top of it is
        only a lower bound near the tilted rims, where it reported waypoints nearer than they are."""
        cuts = [(p, n) for p, n in self.planes] if self.planes is not None else []
        if self.oblique or cuts:
            return ObliqueConicalCollider.build(
                id, self.base, self.axis_vector, self.base_normal, self.rb, cone=self.is_cone, cuts=cuts
            )
        return ConicalCollider.build(id, self.base, self.axis_vector, self.rb, self.rt)


# ------------------------------------------------------------------------------------- polyhedra


@dataclass(frozen=True)
class _Face:
    vertices: FloatArray
    normal: FloatArray


class PolyhedronGeometry(ShapeGeometry):
    """Prisms and pyramids: outward-oriented faces and edges with their two adjacent face normals."""

    def __init__(
        self, kind: str, base: FloatArray, top: FloatArray | None, apex: FloatArray | None, field: str
    ) -> None:
        self.kind = kind
        base_field = f"{field}.base_vertices"
        n_base, flat = _planar_polygon(base, base_field)
        tip = top.mean(axis=0) if top is not None else apex
        assert tip is not None
        height = float((tip - base.mean(axis=0)) @ n_base)
        if abs(height) < 1e-6:
            name = "top_offset_enu_m" if top is not None else "apex"
            raise InputError(f"{field}.{name}: lies in the base plane (a flat {kind})")
        if height < 0:  # orient the base counter-clockwise seen from the top
            base, flat, n_base = base[::-1].copy(), flat[::-1].copy(), -n_base
            top = top[::-1].copy() if top is not None else None
        self.convex = _is_convex(flat)
        if apex is not None and not self.convex:
            raise InputError(f"{base_field}: a pyramid base must be convex")
        k = len(base)
        nxt = np.roll(np.arange(k), -1)
        faces: dict[str, _Face] = {}
        edges: dict[str, tuple[FloatArray, FloatArray, FloatArray]] = {}
        bottom_name = "bottom_face" if top is not None else "base_face"
        faces[bottom_name] = _Face(base[::-1].copy(), -n_base)
        if top is not None:
            faces["top_face"] = _Face(top.copy(), n_base)
            lateral = [np.array([base[i], base[nxt[i]], top[nxt[i]], top[i]]) for i in range(k)]
        else:
            lateral = [np.array([base[i], base[nxt[i]], apex]) for i in range(k)]
        for i, quad in enumerate(lateral):
            faces[f"lateral_face_{i}"] = _Face(quad, unit(newell_normal(quad)))
        lat_n = [faces[f"lateral_face_{i}"].normal for i in range(k)]
        for i in range(k):
            prev = lat_n[i - 1]
            end = top[i] if top is not None else tip
            edges[f"lateral_edge_{i}"] = (base[i], end, unit(prev + lat_n[i]))
            edges[f"{'bottom' if top is not None else 'base'}_edge_{i}"] = (
                base[i],
                base[nxt[i]],
                unit(lat_n[i] - n_base),
            )
            if top is not None:
                edges[f"top_edge_{i}"] = (top[i], top[nxt[i]], unit(lat_n[i] + n_base))
        self.faces, self.edges = faces, edges
        self.base, self.top, self.apex, self.base_normal = base, top, apex, n_base

    def _names(self, subfigure: str) -> list[str]:
        if subfigure in self.faces or subfigure in self.edges:
            return [subfigure]
        if subfigure == "lateral_faces":
            return [n for n in self.faces if n.startswith("lateral_face_")]
        family = subfigure.removesuffix("s") + "_"
        return [n for n in self.edges if n.startswith(family)]

    def _samples(self, subfigure: str, steps: SamplingSteps) -> list[SampleSet]:
        if subfigure == "apex":
            assert self.apex is not None
            lat = [f.normal for n, f in self.faces.items() if n.startswith("lateral_face_")]
            return [
                SampleSet(subfigure, self.apex[None, :].copy(), unit(np.sum(lat, axis=0))[None, :], "point")
            ]
        out = []
        for name in self._names(subfigure):
            if name in self.faces:
                face = self.faces[name]
                pts, runs = face_grid(face.vertices, face.normal, steps.linear(name))
                normals = np.broadcast_to(face.normal, pts.shape).copy()
                out.append(SampleSet(name, pts, normals, "plane", runs=runs))
            else:
                a, b, n = self.edges[name]
                pts = segment_samples(a, b, steps.linear(name))
                out.append(
                    _curve_set(
                        name, pts, np.broadcast_to(b - a, pts.shape), np.broadcast_to(n, pts.shape).copy()
                    )
                )
        return out

    def distance(self, subfigure: str) -> SubfigureDistance:
        if subfigure == "apex":
            assert self.apex is not None
            return PointDistance(self.apex)
        if subfigure in self.faces:
            face = self.faces[subfigure]
            return PlanarRegionDistance.of(face.vertices, face.normal)
        a, b, _ = self.edges[subfigure]
        return SegmentsDistance.chain(np.array([a, b]))

    def collider(self, id: str) -> Collider:
        if self.top is not None:
            return PrismCollider.build(id, self.base, self.base_normal, self.top[0] - self.base[0])
        faces = list(self.faces.values())
        normals = np.array([f.normal for f in faces])
        points_on = np.array([f.vertices[0] for f in faces])
        assert self.apex is not None  # a pyramid (prisms returned above)
        return ConvexPolyhedronCollider.build(
            id, np.vstack([self.base, np.atleast_2d(self.apex)]), normals, points_on
        )


# ------------------------------------------------------------------------------------------ factory


def _normal(shape: m.CylinderShape | m.ConeShape) -> FloatArray | None:
    return None if shape.base_normal_enu is None else np.asarray(shape.base_normal_enu, float)


def build_geometry(shape: m.Shape, to_enu: ToEnu, field: str) -> ShapeGeometry:
    """Project a mission shape to ENU metres and validate it.

    Parameters
    ----------
    shape : a shape of :mod:`shared.messages.mission`.
    to_enu : maps a sequence of :class:`GeoPoint` to ``(N, 3)`` ENU metres.
    field : the shape's field path (``"inspections[2].shape"``) for error messages.

    Raises
    ------
    InputError
        Degenerate axis, zero-length segment, non-planar or self-intersecting polygon, truncation planes
        that do not cut the shape, a cylinder or cone base normal too far from its axis, flat prism or
        pyramid, non-convex pyramid base.
    """
    if isinstance(shape, m.PointShape):
        return PointGeometry(to_enu([shape.position])[0])
    if isinstance(shape, m.LineShape):
        return PolylineGeometry("line", to_enu([shape.start, shape.end]), field)
    if isinstance(shape, m.PolylineShape):
        return PolylineGeometry("polyline", to_enu(shape.vertices), field)
    if isinstance(shape, m.CatenaryShape):
        a, b = to_enu([shape.start, shape.end])
        return CatenaryGeometry(a, b, shape.sag_m, field)
    if isinstance(shape, m.PolygonShape):
        return PolygonGeometry(to_enu(shape.vertices), f"{field}.vertices")
    if isinstance(shape, m.CircleShape):
        return CircleGeometry(
            to_enu([shape.center])[0], shape.radius_m, np.asarray(shape.normal_enu, float), field
        )
    if isinstance(shape, m.CylinderShape):  # also truncated
        b, t = to_enu([shape.bottom_center, shape.top_center])
        planes = None
        if isinstance(shape, m.TruncatedCylinderShape):
            pb, pt = to_enu([shape.bottom_plane.point, shape.top_plane.point])
            planes = (
                (pb, np.asarray(shape.bottom_plane.normal_enu, float)),
                (pt, np.asarray(shape.top_plane.normal_enu, float)),
            )
        return ConicalGeometry(
            shape.kind, b, t - b, shape.radius_m, shape.radius_m, planes, field, base_normal=_normal(shape)
        )
    if isinstance(shape, m.ConeShape):  # also truncated
        b, apex = to_enu([shape.base_center, shape.apex])
        planes = None
        if isinstance(shape, m.TruncatedConeShape):
            pb, pt = to_enu([shape.bottom_plane.point, shape.top_plane.point])
            planes = (
                (pb, np.asarray(shape.bottom_plane.normal_enu, float)),
                (pt, np.asarray(shape.top_plane.normal_enu, float)),
            )
        return ConicalGeometry(
            shape.kind, b, apex - b, shape.radius_m, 0.0, planes, field, base_normal=_normal(shape)
        )
    if isinstance(shape, m.PrismShape):
        base = to_enu(shape.base_vertices)
        return PolyhedronGeometry(
            "prism", base, base + np.asarray(shape.top_offset_enu_m, float), None, field
        )
    if isinstance(shape, m.PyramidShape):
        base = to_enu(shape.base_vertices)
        return PolyhedronGeometry("pyramid", base, None, to_enu([shape.apex])[0], field)
    raise InputError(f"{field}.kind: unsupported shape {type(shape).__name__}")  # pragma: no cover
