"""Sampling of sub-figures: points on the surface, outward normals, counts from the formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from pydantic import ValidationError

from services.calculation.sampling import SampleSet, angle_count, segment_count
from services.calculation.shapes import (
    CatenaryGeometry,
    ConicalGeometry,
    PolygonGeometry,
    PolyhedronGeometry,
    SamplingSteps,
)
from shared.errors import InputError
from shared.messages import mission as m

vec = st.tuples(*[st.floats(-20.0, 20.0)] * 3).map(np.array).filter(lambda v: np.linalg.norm(v) > 0.5)
point = st.tuples(*[st.floats(-50.0, 50.0)] * 3).map(np.array)


def steps(linear: float | None = 1.0, angular_deg: float | None = 30.0) -> SamplingSteps:
    return SamplingSteps(linear, math.radians(angular_deg) if angular_deg else None, "p")


def axis_frame(p: np.ndarray, base: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    w = axis / np.linalg.norm(axis)
    rel = p - base
    z = rel @ w
    return np.linalg.norm(rel - np.outer(z, w), axis=1), z


@pytest.mark.parametrize(
    ("axis", "name"),
    [((0, 0, 10.0), "vertical"), ((10.0, 0, 0), "horizontal east"), ((3.0, -4.0, 12.0), "oblique")],
)
def test_cylinder_wall_known_answer(axis: tuple, name: str) -> None:
    """R = 2 m, |axis| in {10, 13} m, d_H = 3 m, d_theta = 90 deg: hand-computed rings."""
    axis_v = np.asarray(axis)
    base = np.array([5.0, -2.0, 1.0])
    g = ConicalGeometry("cylinder", base, axis_v, 2.0, 2.0, None, "s")
    wall = g.samples("wall", steps(3.0, 90.0))[0]
    length = float(np.linalg.norm(axis_v))
    n_rings = math.ceil(length / 3.0) + 1  # 10 m -> 5 rings (0, 2.5, 5, 7.5, 10); 13 m -> 6 rings
    assert len(wall) == 4 * n_rings
    rho, z = axis_frame(wall.points_enu_m, base, axis_v)
    assert_allclose(rho, 2.0, atol=1e-9)
    assert_allclose(np.sort(np.unique(np.round(z, 9))), np.linspace(0.0, length, n_rings), atol=1e-9)
    # four generators 90 deg apart, normals radial and outward
    w = axis_v / length
    radial = wall.points_enu_m - base - np.outer(z, w)
    assert_allclose(wall.normals_enu, radial / 2.0, atol=1e-12)
    if name == "vertical":  # angle 0 points east, as in the paper
        assert_allclose(wall.points_enu_m[0], base + np.array([2.0, 0.0, 0.0]), atol=1e-12)
        assert all(
            np.ptp(wall.points_enu_m[r][:, :2], axis=0).max() < 1e-12 for r in wall.runs
        )  # vertical runs


@settings(max_examples=60, deadline=None)
@given(base=point, axis=vec, radius=st.floats(0.2, 10.0), d_h=st.floats(0.3, 5.0), d_t=st.floats(5.0, 120.0))
def test_cylinder_samples_lie_on_the_surface(base, axis, radius, d_h, d_t) -> None:
    g = ConicalGeometry("cylinder", base, axis, radius, radius, None, "s")
    st_ = steps(d_h, d_t)
    wall = g.samples("wall", st_)[0]
    length = float(np.linalg.norm(axis))
    assert len(wall) == angle_count(math.radians(d_t)) * segment_count(length, d_h)
    rho, z = axis_frame(wall.points_enu_m, base, axis)
    assert_allclose(rho, radius, atol=1e-8)
    assert z.min() == pytest.approx(0.0, abs=1e-8) and z.max() == pytest.approx(length, abs=1e-8)
    assert_allclose(np.linalg.norm(wall.normals_enu, axis=1), 1.0)
    assert_allclose(wall.normals_enu @ (axis / length), 0.0, atol=1e-9)
    top = g.samples("top_base", st_)[0]
    rho, z = axis_frame(top.points_enu_m, base, axis)
    assert_allclose(z, length, atol=1e-8)
    assert rho.max() == pytest.approx(radius) and np.all(rho <= radius + 1e-9)
    rim = g.samples("bottom_circumference", st_)[0]
    rho, z = axis_frame(rim.points_enu_m, base, axis)
    assert_allclose(rho, radius, atol=1e-8)
    assert_allclose(z, 0.0, atol=1e-8)


@settings(max_examples=40, deadline=None)
@given(base=point, axis=vec, radius=st.floats(0.5, 10.0))
def test_cone_samples_lie_on_the_cone_and_skip_the_apex(base, axis, radius) -> None:
    g = ConicalGeometry("cone", base, axis, radius, 0.0, None, "s")
    wall = g.samples("wall", steps(1.0, 45.0))[0]
    assert_allclose(g.surface.signed_distance(wall.points_enu_m), 0.0, atol=1e-8)
    apex = base + axis
    assert np.linalg.norm(wall.points_enu_m - apex, axis=1).min() > 1e-6
    generator = wall.points_enu_m - apex
    assert_allclose(np.einsum("ij,ij->i", wall.normals_enu, generator), 0.0, atol=1e-8)
    # outward: away from the axis
    rho_out, _ = axis_frame(wall.points_enu_m + 1e-3 * wall.normals_enu, base, axis)
    rho_in, _ = axis_frame(wall.points_enu_m, base, axis)
    assert np.all(rho_out > rho_in)


def test_truncated_cylinder_samples_between_the_planes() -> None:
    base, axis = np.zeros(3), np.array([0.0, 0.0, 10.0])
    bottom = (np.array([0, 0, 2.0]), np.array([0.3, 0.0, 1.0]))
    top = (np.array([0, 0, 8.0]), np.array([0.0, -0.2, 1.0]))
    g = ConicalGeometry("truncated_cylinder", base, axis, 1.0, 1.0, (bottom, top), "s")
    wall = g.samples("wall", steps(0.5, 30.0))[0]
    for (p0, n), sign in ((bottom, 1.0), (top, -1.0)):
        assert np.all(sign * ((wall.points_enu_m - p0) @ n) >= -1e-9)
    for name, (p0, n) in (("bottom_base", bottom), ("top_circumference", top)):
        s = g.samples(name, steps(0.5, 30.0))[0]
        assert_allclose((s.points_enu_m - p0) @ n, 0.0, atol=1e-9)


@pytest.mark.parametrize(
    ("point", "normal", "field"),
    [
        ((0, 0, 12.0), (0, 0, 1.0), "bottom_plane"),  # above the top
        ((0, 0, 5.0), (1.0, 0, 0), "bottom_plane"),  # parallel to the axis
        ((0, 0, 0.5), (1.0, 0, 0.1), "bottom_plane"),
    ],  # too steep: leaves the segment
)
def test_truncation_planes_that_do_not_cut_are_refused(point, normal, field) -> None:
    planes = ((np.array(point), np.array(normal)), (np.array([0, 0, 9.0]), np.array([0, 0, 1.0])))
    with pytest.raises(InputError, match=f"s.{field}"):
        ConicalGeometry("truncated_cylinder", np.zeros(3), np.array([0, 0, 10.0]), 1.0, 1.0, planes, "s")


def test_degenerate_axis_is_refused() -> None:
    with pytest.raises(InputError, match="top_center: coincides with bottom_center"):
        ConicalGeometry("cylinder", np.ones(3), np.zeros(3), 1.0, 1.0, None, "shape")


def test_rectangle_face_grid_count_and_flatness() -> None:
    verts = np.array([[0, 0, 1.0], [10, 0, 1.0], [10, 4, 1.0], [0, 4, 1.0]])
    g = PolygonGeometry(verts, "v")
    surf = g.samples("surface", steps(3.0))[0]
    assert len(surf) == (math.ceil(10 / 3) + 1) * (math.ceil(4 / 3) + 1)
    assert_allclose(surf.points_enu_m[:, 2], 1.0)
    assert_allclose(surf.normals_enu, np.tile([0, 0, 1.0], (len(surf), 1)))
    edges = g.samples("edges", steps(3.0))[0]
    assert len(edges) == 2 * (math.ceil(10 / 3) + math.ceil(4 / 3))
    # in-plane outward edge normals
    centre = verts.mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", edges.normals_enu, edges.points_enu_m - centre) > 0)


def test_bad_polygons_are_refused() -> None:
    with pytest.raises(InputError, match="not planar"):
        PolygonGeometry(np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0.5], [0, 10, 0.0]]), "v")
    with pytest.raises(InputError, match="self-intersecting"):
        PolygonGeometry(np.array([[0, 0, 0], [10, 10, 0], [10, 0, 0], [0, 10, 0.0]]), "v")


def test_catenary_through_both_ends_with_the_given_sag() -> None:
    a, b = np.array([0.0, 0.0, 30.0]), np.array([60.0, 80.0, 20.0])
    cat = CatenaryGeometry(a, b, 5.0, "c")
    s = cat.samples("catenary", steps(2.0))[0]
    assert_allclose(s.points_enu_m[0], a, atol=1e-9)
    assert_allclose(s.points_enu_m[-1], b, atol=1e-6)
    mid = cat.point_at(np.array([50.0]))[0]  # mid-span: 50 m of the 100 m horizontal span
    assert 0.5 * (a[2] + b[2]) - mid[2] == pytest.approx(5.0, abs=1e-9)
    chords = np.linalg.norm(np.diff(s.points_enu_m, axis=0), axis=1)
    assert chords.max() <= 2.0 + 1e-9 and np.ptp(chords) < 0.01  # evenly spaced in arc length
    with pytest.raises(InputError, match=r"c\.end"):
        CatenaryGeometry(a, a + np.array([0, 0, -5.0]), 1.0, "c")


def test_prism_faces_point_outward_even_for_clockwise_bases() -> None:
    base = np.array([[0, 0, 0], [0, 4, 0], [6, 4, 0], [6, 0, 0.0]])  # clockwise seen from above
    g = PolyhedronGeometry("prism", base, base + np.array([1.0, 0.5, 5.0]), None, "s")
    centre = np.vstack([base, base + np.array([1.0, 0.5, 5.0])]).mean(axis=0)
    for name in ("lateral_faces", "bottom_face", "top_face"):
        for s in g.samples(name, steps(1.0)):
            assert np.all(np.einsum("ij,ij->i", s.normals_enu, s.points_enu_m - centre) > 0), s.subfigure
            assert len(s) > 0
    assert len(g.samples("lateral_edges", steps(1.0))) == 4


def test_non_convex_pyramid_base_is_refused() -> None:
    base = np.array([[0, 0, 0], [4, 0, 0], [4, 4, 0], [2, 1, 0], [0, 4, 0.0]])
    with pytest.raises(InputError, match="convex"):
        PolyhedronGeometry("pyramid", base, None, np.array([2.0, 2.0, 5.0]), "s")


# ---------------------------------------------------------------------- oblique cylinders and cones

lean_deg = st.floats(0.5, 78.0)


def normals(sample_set: SampleSet) -> np.ndarray:
    assert sample_set.normals_enu is not None
    return sample_set.normals_enu


azimuth_deg = st.floats(0.0, 360.0)


def leaning(axis: np.ndarray, lean: float, azimuth: float) -> np.ndarray:
    """A unit vector at ``lean`` deg from ``axis``, turned ``azimuth`` deg about it."""
    w = axis / np.linalg.norm(axis)
    u = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    a, b = math.radians(lean), math.radians(azimuth)
    return math.cos(a) * w + math.sin(a) * (math.cos(b) * u + math.sin(b) * v)


def sections(points: np.ndarray, base: np.ndarray, axis: np.ndarray, normal: np.ndarray):
    """Height fraction ``t`` of each point's section plane (parallel to the base) and the point's offset
    from that section's centre on the axis line: the definition of the oblique solid."""
    t = ((points - base) @ normal) / float(normal @ axis)
    return t, points - base - t[:, None] * axis


def section_radius(t: np.ndarray, radius: float, cone: bool) -> np.ndarray:
    return radius * (1.0 - t) if cone else np.full(len(t), radius)


def tangents(points: np.ndarray, base, axis, normal, radius, cone) -> tuple[np.ndarray, np.ndarray]:
    """dP/dtheta and dP/dt of the surface at each point, from the definition in any base-plane basis."""
    n = normal / np.linalg.norm(normal)
    _, off = sections(points, base, axis, n)
    c = off / np.linalg.norm(off, axis=1, keepdims=True)
    d_theta = np.cross(n, c)  # the section circle's tangent
    d_t = axis - (radius * c if cone else 0.0)
    return d_theta, np.broadcast_to(d_t, points.shape)


def oblique(kind: str, base, axis, radius, normal, planes=None) -> ConicalGeometry:
    cone = kind.endswith("cone")
    return ConicalGeometry(kind, base, axis, radius, 0.0 if cone else radius, planes, "s", base_normal=normal)


@settings(max_examples=60, deadline=None)
@given(
    base=point,
    axis=vec,
    radius=st.floats(0.2, 8.0),
    lean=lean_deg,
    azimuth=azimuth_deg,
    cone=st.booleans(),
    d_h=st.floats(0.3, 5.0),
    d_t=st.floats(5.0, 120.0),
)
def test_oblique_wall_samples_lie_on_circles_parallel_to_the_base(
    base, axis, radius, lean, azimuth, cone, d_h, d_t
) -> None:
    """Each wall sample is the section radius from the axis line, measured within its section plane;
    the samples form circles in planes parallel to the base, spaced at most d_H along every generator."""
    normal = leaning(axis, lean, azimuth)
    g = oblique("cone" if cone else "cylinder", base, axis, radius, normal)
    assert g.oblique
    wall = g.samples("wall", steps(d_h, d_t))[0]
    n = normal if normal @ axis > 0 else -normal
    t, off = sections(wall.points_enu_m, base, axis, n)
    assert_allclose(np.linalg.norm(off, axis=1), section_radius(t, radius, cone), atol=1e-8 * (1 + radius))
    assert_allclose(off @ n, 0.0, atol=1e-8 * (1 + radius))
    n_theta = angle_count(math.radians(d_t))
    assert len(wall.runs) == n_theta
    starts = wall.points_enu_m[[r[0] for r in wall.runs]]  # each generator's foot on the base circle
    longest = float(np.linalg.norm(starts - (base + axis), axis=1).max() if cone else np.linalg.norm(axis))
    n_rings = segment_count(longest, d_h)  # the longest generator sets the count; a cone drops its apex
    rings = np.linspace(0.0, 1.0, n_rings)[: n_rings - 1 if cone else None]
    assert len(wall) == n_theta * len(rings)
    for ring in rings:
        assert np.count_nonzero(np.abs(t - ring) < 1e-8) == n_theta
    for run in wall.runs:  # consecutive samples along one generator, never more than d_H apart
        assert np.linalg.norm(np.diff(wall.points_enu_m[run], axis=0), axis=1).max(initial=0.0) <= d_h + 1e-9


@settings(max_examples=60, deadline=None)
@given(
    base=point,
    axis=vec,
    radius=st.floats(0.5, 8.0),
    lean=lean_deg,
    azimuth=azimuth_deg,
    cone=st.booleans(),
)
def test_oblique_wall_normals_are_unit_outward_and_normal_to_the_surface(
    base, axis, radius, lean, azimuth, cone
) -> None:
    normal = leaning(axis, lean, azimuth)
    g = oblique("cone" if cone else "cylinder", base, axis, radius, normal)
    wall = g.samples("wall", steps(1.0, 30.0))[0]
    nrm, pts = normals(wall), wall.points_enu_m
    assert_allclose(np.linalg.norm(nrm, axis=1), 1.0, rtol=1e-12)
    d_theta, d_t = tangents(pts, base, axis, normal, radius, cone)
    scale = np.linalg.norm(d_theta, axis=1) * np.linalg.norm(d_t, axis=1)
    assert_allclose(np.einsum("ij,ij->i", nrm, d_theta), 0.0, atol=1e-9)
    assert_allclose(np.einsum("ij,ij->i", nrm, d_t) / scale, 0.0, atol=1e-9)
    # outward: a step along the normal leaves the section circle, a step against it enters
    n = normal if normal @ axis > 0 else -normal
    eps = 1e-4 * radius
    for sign, outside in ((1.0, True), (-1.0, False)):
        t, off = sections(pts + sign * eps * nrm, base, axis, n)
        assert np.all((np.linalg.norm(off, axis=1) > section_radius(t, radius, cone)) == outside)


def test_an_oblique_normal_is_not_the_radial_direction() -> None:
    """Leaning 30 deg east with level bases (A = (10 tan 30, 0, 10), R = 2). At theta = 45 deg the normal
    is h c + ((c' x A_lean) . n) n = (7.071, 7.071, -4.082) / 10.801: 22 deg off the section circle's
    radial direction c and 8 deg off the paper's equation 4, (d x d_ij) x d, which holds for right
    cylinders only. On the east generator it is perpendicular to the generator, 30 deg below level."""
    axis = np.array([10.0 * math.tan(math.radians(30.0)), 0.0, 10.0])
    g = oblique("cylinder", np.zeros(3), axis, 2.0, np.array([0.0, 0.0, 1.0]))
    wall = g.samples("wall", steps(5.0, 45.0))[0]
    east, diagonal = wall.runs[0], wall.runs[1]  # theta = 0 is east, the base plane being level
    assert_allclose(normals(wall)[east], [[math.cos(math.radians(30)), 0.0, -0.5]] * len(east), atol=1e-12)
    expected = np.array([10.0 / math.sqrt(2), 10.0 / math.sqrt(2), -axis[0] / math.sqrt(2)])
    assert_allclose(normals(wall)[diagonal], [expected / np.linalg.norm(expected)] * 4, atol=1e-12)
    pts, nrm = wall.points_enu_m[diagonal], normals(wall)[diagonal]
    radial = pts - np.outer(pts[:, 2] / 10.0, axis)
    eq4 = np.cross(np.cross(axis, pts), axis)
    for wrong, degrees in ((radial, 22.2), (eq4, 8.2)):
        cosine = np.einsum("ij,ij->i", wrong / np.linalg.norm(wrong, axis=1, keepdims=True), nrm)
        assert_allclose(np.degrees(np.arccos(cosine)), degrees, atol=0.05)


@settings(max_examples=40, deadline=None)
@given(base=point, axis=vec, radius=st.floats(0.2, 8.0), lean=lean_deg, azimuth=azimuth_deg)
def test_oblique_bases_and_circumferences_lie_in_their_tilted_planes(
    base, axis, radius, lean, azimuth
) -> None:
    normal = leaning(axis, lean, azimuth)
    n = normal if normal @ axis > 0 else -normal
    g = oblique("cylinder", base, axis, radius, normal)
    for name, centre, face_n in (("bottom", base, -n), ("top", base + axis, n)):
        disc = g.samples(f"{name}_base", steps(0.7, 30.0))[0]
        rel = disc.points_enu_m - centre
        assert_allclose(rel @ n, 0.0, atol=1e-8 * (1 + radius))
        assert np.linalg.norm(rel, axis=1).max() == pytest.approx(radius) and len(disc) > 1
        assert_allclose(normals(disc), np.broadcast_to(face_n, rel.shape), atol=1e-12)
        rim = g.samples(f"{name}_circumference", steps(0.7, 30.0))[0]
        rel = rim.points_enu_m - centre
        assert_allclose(rel @ n, 0.0, atol=1e-8 * (1 + radius))
        assert_allclose(np.linalg.norm(rel, axis=1), radius, rtol=1e-9)
        assert rim.tangents_enu is not None
        assert_allclose(np.einsum("ij,ij->i", rim.tangents_enu, rel), 0.0, atol=1e-6 * radius)
    cone = oblique("cone", base, axis, radius, normal)
    disc = cone.samples("base", steps(0.7, 30.0))[0]
    assert_allclose((disc.points_enu_m - base) @ n, 0.0, atol=1e-8 * (1 + radius))


@pytest.mark.parametrize("kind", ["cylinder", "cone", "truncated_cylinder", "truncated_cone"])
def test_a_base_normal_along_the_axis_is_the_right_solid(kind: str) -> None:
    """Byte for byte: every sub-figure, normal and field value equals the solid without a base normal."""
    base, axis = np.array([3.0, -1.0, 2.0]), np.array([2.0, 3.0, 12.0])
    w = axis / np.linalg.norm(axis)
    planes = None
    if kind.startswith("truncated"):
        tilt_b, tilt_t = np.array([0.1, 0.0, 0.0]), np.array([0.0, -0.1, 0.0])
        planes = ((base + 0.2 * axis, w + tilt_b), (base + 0.6 * axis, w + tilt_t))
    cone = kind.endswith("cone")
    right = ConicalGeometry(kind, base, axis, 2.0, 0.0 if cone else 2.0, planes, "s")
    same = ConicalGeometry(kind, base, axis, 2.0, 0.0 if cone else 2.0, planes, "s", base_normal=-3.0 * w)
    assert not same.oblique
    names = m.TruncatedConeShape.SUBFIGURES if kind == "truncated_cone" else None
    names = names or (m.ConeShape.SUBFIGURES if cone else m.CylinderShape.SUBFIGURES)
    for name in names:
        for a, b in zip(
            right.samples(name, steps(0.8, 20.0)), same.samples(name, steps(0.8, 20.0)), strict=True
        ):
            assert np.array_equal(a.points_enu_m, b.points_enu_m) and np.array_equal(normals(a), normals(b))
    pts = np.random.default_rng(0).uniform(-20.0, 20.0, (200, 3))
    assert np.array_equal(right.collider("a").distance(pts), same.collider("a").distance(pts))


@settings(max_examples=40, deadline=None)
@given(base=point, axis=vec, radius=st.floats(0.5, 8.0), azimuth=azimuth_deg, cone=st.booleans())
def test_a_slight_lean_converges_to_the_right_solid(base, axis, radius, azimuth, cone) -> None:
    """The oblique machinery itself (not the shortcut for an exactly parallel normal) at 1e-7 rad."""
    kind = "cone" if cone else "cylinder"
    right = ConicalGeometry(kind, base, axis, radius, 0.0 if cone else radius, None, "s")
    tilted = oblique(kind, base, axis, radius, leaning(axis, math.degrees(1e-7), azimuth))
    assert tilted.oblique
    pts = base + np.random.default_rng(1).uniform(-25.0, 25.0, (100, 3))
    tol = 1e-5 * (1.0 + radius + float(np.linalg.norm(axis)))
    assert_allclose(tilted.collider("t").distance(pts), right.collider("r").distance(pts), atol=tol)
    keep = np.ones(len(pts), bool) if not cone else (pts - base) @ axis <= axis @ axis  # before the apex
    assert_allclose(
        tilted.surface.signed_distance(pts[keep]), right.surface.signed_distance(pts[keep]), atol=tol
    )


@settings(max_examples=40, deadline=None)
@given(lean=lean_deg, azimuth=azimuth_deg, cone=st.booleans())
def test_truncated_oblique_samples_stay_between_the_planes(lean, azimuth, cone) -> None:
    base, axis = np.zeros(3), np.array([1.0, 2.0, 10.0])
    normal = leaning(axis, min(lean, 60.0), azimuth)
    bottom = (np.array([0.2, 0.4, 2.0]), np.array([0.2, 0.0, 1.0]))
    top = (np.array([0.6, 1.2, 6.0]), np.array([0.0, -0.2, 1.0]))
    kind = "truncated_cone" if cone else "truncated_cylinder"
    try:
        g = oblique(kind, base, axis, 1.5, normal, (bottom, top))
    except InputError as exc:  # a strong lean may tilt the generators past a cutting plane
        assert "does not cut" in str(exc) or "cross inside" in str(exc)
        return
    wall = g.samples("wall", steps(0.5, 30.0))[0]
    n = normal if normal @ axis > 0 else -normal
    t, off = sections(wall.points_enu_m, base, axis, n)
    assert_allclose(np.linalg.norm(off, axis=1), section_radius(t, 1.5, cone), atol=1e-8)
    for (p0, nn), sign in ((bottom, 1.0), (top, -1.0)):
        assert np.all(sign * ((wall.points_enu_m - p0) @ nn) >= -1e-9)
    for name, (p0, nn) in (("bottom_base", bottom), ("top_circumference", top)):
        s = g.samples(name, steps(0.5, 30.0))[0]
        assert_allclose((s.points_enu_m - p0) @ nn, 0.0, atol=1e-9)


@pytest.mark.parametrize(("lean", "ok"), [(0.0, True), (79.5, True), (80.5, False), (90.0, False)])
def test_a_base_normal_past_80_deg_from_the_axis_is_refused(lean: float, ok: bool) -> None:
    """Both sides of the limit (the bases would be nearly parallel to the axis)."""
    normal = np.array([math.sin(math.radians(lean)), 0.0, math.cos(math.radians(lean))])
    axis = np.array([0.0, 0.0, 10.0])
    if ok:
        assert oblique("cylinder", np.zeros(3), axis, 1.0, normal).oblique == (lean > 0.0)
        return
    with pytest.raises(
        InputError, match=rf"s\.base_normal_enu: makes {lean:.1f} deg with the axis, more than 80"
    ):
        oblique("cylinder", np.zeros(3), axis, 1.0, normal)


def test_a_zero_base_normal_is_refused() -> None:
    with pytest.raises(InputError, match=r"s\.base_normal_enu: must be a non-zero vector"):
        oblique("cone", np.zeros(3), np.array([0.0, 0.0, 10.0]), 1.0, np.zeros(3))


def test_the_model_normalises_and_refuses_a_zero_base_normal() -> None:
    g = {"latitude_deg": 40.0, "longitude_deg": -3.0}
    top = {**g, "height_above_takeoff_m": 10.0}
    c = m.TruncatedConeShape(
        base_center=g,
        apex=top,
        radius_m=2.0,
        base_normal_enu=(0.0, 3.0, 4.0),
        bottom_plane={"point": g, "normal_enu": (0, 0, 1)},
        top_plane={"point": top, "normal_enu": (0, 0, 1)},
    )
    assert c.base_normal_enu == pytest.approx((0.0, 0.6, 0.8))
    assert m.CylinderShape(bottom_center=g, top_center=top, radius_m=1.0).base_normal_enu is None
    with pytest.raises(ValidationError, match=r"base_normal_enu\n.*must be a non-zero vector"):
        m.CylinderShape(bottom_center=g, top_center=top, radius_m=1.0, base_normal_enu=(0.0, 0.0, 0.0))


def test_a_slender_tilted_face_is_still_sampled() -> None:
    """A 0.4 m x 10 m face, its long side at 30 deg to the level direction, sampled every 2 m: a level
    grid over its bounding box has no node inside it (the face used to get no samples at all, silently);
    the grid then follows its longest edge, every 2 m along it, all on the face."""
    normal = np.array([0.0, -1.0, 1.0]) / np.sqrt(2.0)  # a plane sloping up to the north
    u = np.array([1.0, 0.0, 0.0])  # level in that plane
    v = np.cross(normal, u)
    a = math.radians(30.0)
    along, across = math.cos(a) * u + math.sin(a) * v, -math.sin(a) * u + math.cos(a) * v
    corners = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 0.4], [0.0, 0.4]])
    verts = np.array([5.0, 5.0, 5.0]) + corners[:, :1] * along + corners[:, 1:] * across
    g = PolygonGeometry(verts, "v")
    surf = g.samples("surface", steps(2.0))[0]
    assert len(surf) == 2 * (math.ceil(10 / 2.0) + 1)
    rel = surf.points_enu_m - verts[0]
    assert_allclose(rel @ g.normal, 0.0, atol=1e-9)
    x, y = rel @ along, rel @ across
    assert np.all((x > -1e-9) & (x < 10.0 + 1e-9) & (y > -1e-9) & (y < 0.4 + 1e-9))


def test_a_polyline_of_many_segments_is_held_to_the_sample_cap_as_a_whole() -> None:
    """Each of its 2,000 segments (50 m at 1 m) takes 52 samples, far under the cap; the polyline's one
    sample set would take over 100,000: refused before any is made, as a single long segment is."""
    from services.calculation.sampling import MAX_SAMPLES
    from services.calculation.shapes import PolylineGeometry

    zigzag = np.column_stack([np.arange(2001) * 1.0, np.zeros(2001), (np.arange(2001) % 2) * 50.0])
    polyline = PolylineGeometry("polyline", zigzag, "inspections[0].shape")
    length = float(np.linalg.norm(zigzag[1] - zigzag[0]))
    assert segment_count(length, 1.0) * 2000 > MAX_SAMPLES >= segment_count(length, 1.0)
    with pytest.raises(InputError, match=r"p: sampling the polyline .* \(at most 100,000\)"):
        polyline.samples("polyline", steps(1.0))
    assert len(polyline.samples("polyline", steps(2.0))[0].points_enu_m) < MAX_SAMPLES
