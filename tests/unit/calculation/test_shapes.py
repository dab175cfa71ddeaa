"""Sampling of sub-figures: points on the surface, outward normals, counts from the formulas."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from services.calculation.sampling import angle_count, segment_count
from services.calculation.shapes import (
    CatenaryGeometry,
    ConicalGeometry,
    PolygonGeometry,
    PolyhedronGeometry,
    SamplingSteps,
)
from shared.errors import InputError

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
