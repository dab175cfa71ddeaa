"""Rotations, polygon primitives and the quadric of oblique cylinders and cones."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from services.calculation.geometry import (
    ConicalQuadric,
    axis_rotation,
    nearest_segment_distance,
    plane_basis,
    polygon_is_simple,
    polygon_sdf_2d,
)
from services.calculation.sampling import ConicalSurface

vec = st.tuples(*[st.floats(-10.0, 10.0)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3)
axis_vec = st.tuples(*[st.floats(-20.0, 20.0)] * 3).map(np.array).filter(lambda v: np.linalg.norm(v) > 1.0)


@settings(max_examples=200, deadline=None)
@given(axis=vec, local=st.tuples(*[st.floats(-100.0, 100.0)] * 3))
def test_axis_rotation_maps_z_onto_the_axis_and_preserves_lengths(axis: tuple, local: tuple) -> None:
    r = axis_rotation(axis)
    assert_allclose(r @ [0.0, 0.0, 1.0], np.asarray(axis) / np.linalg.norm(axis), atol=1e-12)
    assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert np.linalg.norm(r @ np.asarray(local)) == pytest.approx(np.linalg.norm(local), rel=1e-12, abs=1e-12)


def test_vertical_axis_is_identity_and_horizontal_axis_is_horizontal() -> None:
    """The printed equation 3 turns a vertical cylinder horizontal; the corrected rotation does not."""
    assert_allclose(axis_rotation([0, 0, 5]), np.eye(3), atol=1e-15)
    assert_allclose(axis_rotation([0, -3, 0]) @ [0, 0, 1], [0, -1, 0], atol=1e-15)
    assert_allclose(axis_rotation([0, 0, -1]) @ [0, 0, 1], [0, 0, -1], atol=1e-15)


def test_plane_basis_is_right_handed_and_level() -> None:
    n = np.array([0.0, -0.5, np.sqrt(3) / 2])
    u, v = plane_basis(n)
    assert_allclose(np.cross(u, v), n, atol=1e-12)
    assert u[2] == pytest.approx(0.0)


def test_polygon_sdf_of_a_square() -> None:
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    d = polygon_sdf_2d(np.array([[1, 1], [3, 1], [1, -0.5], [3, 3], [2, 1]], float), square)
    assert_allclose(d, [-1.0, 1.0, 0.5, np.sqrt(2), 0.0])


def test_simple_and_self_intersecting_polygons() -> None:
    assert polygon_is_simple([[0, 0], [2, 0], [2, 2], [0, 2]])
    assert polygon_is_simple([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]])  # non-convex, simple
    assert not polygon_is_simple([[0, 0], [2, 2], [2, 0], [0, 2]])  # bow-tie
    assert not polygon_is_simple([[0, 0], [2, 0], [2, 0], [0, 2]])  # repeated vertex


# --------------------------------------------------------------------- oblique cylinders and cones


def leaning(axis: np.ndarray, lean_deg: float, azimuth_deg: float) -> np.ndarray:
    """A unit vector at ``lean_deg`` from ``axis``, turned ``azimuth_deg`` about it."""
    r = axis_rotation(axis)
    a, b = np.radians(lean_deg), np.radians(azimuth_deg)
    return r @ np.array([np.sin(a) * np.cos(b), np.sin(a) * np.sin(b), np.cos(a)])


def section_offset(points, base, axis_vector, normal):
    """Height fraction ``t`` of each point's section and its offset from the section centre (brute force
    from the definition: sections parallel to the base are centred on the axis line)."""
    t = ((points - base) @ normal) / float(normal @ axis_vector)
    return t, points - base - t[:, None] * axis_vector


def inside_by_definition(points, base, axis_vector, normal, radius, cone):
    t, off = section_offset(points, base, axis_vector, normal)
    r = radius * (1.0 - t) if cone else np.full(len(t), radius)
    return np.linalg.norm(off, axis=1) < r if not cone else (np.linalg.norm(off, axis=1) < r) & (t <= 1.0)


def surface_cloud(base, axis_vector, normal, radius, cone, n_theta=4000):
    """Generator lines (cylinder) or rays from the apex (cone) of the infinite surface, as (point, dir)."""
    r = axis_rotation(normal)
    theta = np.linspace(0.0, 2.0 * np.pi, n_theta, endpoint=False)
    rim = base + radius * (np.cos(theta)[:, None] * r[:, 0] + np.sin(theta)[:, None] * r[:, 1])
    if cone:
        apex = base + axis_vector
        return np.broadcast_to(apex, rim.shape), rim - apex
    return rim, np.broadcast_to(axis_vector, rim.shape)


def brute_distance(points, origins, directions, rays):
    rel = points[:, None, :] - origins[None]
    s = np.einsum("ijk,jk->ij", rel, directions) / np.einsum("jk,jk->j", directions, directions)
    s = np.maximum(s, 0.0) if rays else s
    return np.linalg.norm(rel - s[..., None] * directions[None], axis=2).min(axis=1)


@settings(max_examples=60, deadline=None)
@given(
    axis=axis_vec,
    radius=st.floats(0.3, 8.0),
    cone=st.booleans(),
    points=st.lists(st.tuples(*[st.floats(-30.0, 30.0)] * 3), min_size=1, max_size=20),
)
def test_quadric_with_the_normal_along_the_axis_is_the_right_solid(axis, radius, cone, points) -> None:
    base = np.array([1.0, -2.0, 3.0])
    p = base + np.asarray(points, float)
    w = axis / np.linalg.norm(axis)
    if cone:  # the right closed form measures behind the apex to the other nappe: compare in front of it
        p = p[(p - base) @ w <= np.linalg.norm(axis)]
    right = ConicalSurface(base, w, radius, float(np.linalg.norm(axis)) if cone else None)
    quadric = ConicalQuadric.build(base, axis, axis, radius, cone=cone)
    assert_allclose(quadric.signed_distance(p), right.signed_distance(p), atol=1e-9 * (1 + radius))


@settings(max_examples=40, deadline=None)
@given(
    axis=axis_vec,
    radius=st.floats(0.3, 6.0),
    lean=st.floats(0.0, 78.0),
    azimuth=st.floats(0.0, 360.0),
    cone=st.booleans(),
)
def test_quadric_distance_and_sign_match_brute_force(axis, radius, lean, azimuth, cone) -> None:
    """Exact: never above the distance to 4000 generators and within their spacing of it; the sign
    is the definition's inside test."""
    base = np.array([3.0, 4.0, -1.0])
    normal = leaning(axis, lean, azimuth)
    quadric = ConicalQuadric.build(base, axis, normal, radius, cone=cone)
    rng = np.random.default_rng(int(lean * 1000) + int(cone))
    p = base + 0.5 * axis + rng.uniform(-1.0, 1.0, (60, 3)) * (np.abs(axis) + radius + 3.0)
    sd = quadric.signed_distance(p)
    origins, directions = surface_cloud(base, axis, normal, radius, cone)
    brute = brute_distance(p, origins, directions, rays=cone)
    spacing = 2.0 * np.pi * radius / 4000 / np.cos(np.radians(lean)) * (1 + np.linalg.norm(axis))
    assert np.all(np.abs(sd) <= brute + 1e-9)
    assert np.all(brute - np.abs(sd) <= spacing)
    assert np.array_equal(sd < 0.0, inside_by_definition(p, base, axis, normal, radius, cone))


@settings(max_examples=60, deadline=None)
@given(
    axis=axis_vec,
    radius=st.floats(0.3, 6.0),
    lean=st.floats(1.0, 78.0),
    azimuth=st.floats(0.0, 360.0),
    d=st.floats(0.1, 20.0),
)
def test_oblique_cylinder_axis_is_the_minor_semi_axis_inside(axis, radius, lean, azimuth, d) -> None:
    """Across the generators an oblique circular cylinder is an ellipse with semi-axes R and R cos(lean):
    from the axis the wall is R cos(lean) away; along the outward normal the nearest point is the foot."""
    base = np.zeros(3)
    normal = leaning(axis, lean, azimuth)
    quadric = ConicalQuadric.build(base, axis, normal, radius, cone=False)
    on_axis = base + np.linspace(-1.0, 2.0, 7)[:, None] * axis
    assert_allclose(quadric.signed_distance(on_axis), -radius * np.cos(np.radians(lean)), rtol=1e-9)
    e1, e2 = axis_rotation(normal)[:, 0], axis_rotation(normal)[:, 1]
    theta = np.linspace(0.0, 2.0 * np.pi, 13)
    c, dc = (
        np.outer(np.cos(theta), e1) + np.outer(np.sin(theta), e2),
        np.outer(-np.sin(theta), e1) + np.outer(np.cos(theta), e2),
    )
    foot = base + 0.3 * axis + radius * c
    n = np.cross(dc, np.broadcast_to(axis, dc.shape))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    sd, nearest = quadric.nearest(foot + d * n)
    assert_allclose(sd, d, rtol=1e-9, atol=1e-9)
    assert_allclose(nearest, foot, atol=1e-8 * (1 + d + np.linalg.norm(axis)))


def test_points_behind_an_oblique_apex_measure_to_the_apex_or_the_nappe() -> None:
    """Behind the apex the field measures to the nappe that holds the base (through the polar cone),
    never to the other nappe: it matches the distance to the generator rays."""
    base, apex = np.zeros(3), np.array([4.0, 0.0, 10.0])
    quadric = ConicalQuadric.build(base, apex - base, [0.0, 0.0, 1.0], 3.0, cone=True)
    g = np.linspace(-3.0, 3.0, 9)
    p = apex + np.stack(np.meshgrid(g, g, g, indexing="ij"), axis=-1).reshape(-1, 3)
    sd = quadric.signed_distance(p)
    origins, directions = surface_cloud(base, apex - base, np.array([0, 0, 1.0]), 3.0, True)
    brute = brute_distance(p, origins, directions, rays=True)
    assert np.all(np.abs(sd) <= brute + 1e-9) and np.all(brute - np.abs(sd) <= 0.02)
    # the grid holds points behind the apex both inside its polar cone (apex nearest) and outside it
    local = (p - apex) @ quadric.frame
    behind = local[:, 0] < 0.0
    polar = (local * local) @ (1.0 / quadric.eigenvalues) <= 0.0
    assert np.any(behind & polar) and np.any(behind & ~polar)
    assert_allclose(sd[behind & polar], np.linalg.norm(p[behind & polar] - apex, axis=1), rtol=1e-12)


def test_plane_sections_are_the_base_circle_and_the_cross_ellipse() -> None:
    axis, normal = np.array([6.0, 0.0, 8.0]), np.array([0.0, 0.0, 1.0])  # leaning 36.87 deg east
    quadric = ConicalQuadric.build(np.zeros(3), axis, normal, 2.0, cone=False)
    base = quadric.plane_section(np.array([0.0, 0.0, 0.0]), normal)
    assert_allclose(base.center_enu_m, 0.0, atol=1e-12)
    assert_allclose(base.eigenvalues, [0.25, 0.25], rtol=1e-12)
    cross = quadric.plane_section(np.array([3.0, 0.0, 4.0]), axis)
    assert_allclose(cross.center_enu_m, [3.0, 0.0, 4.0], atol=1e-12)
    assert_allclose(np.sort(1.0 / np.sqrt(cross.eigenvalues)), [2.0 * 0.8, 2.0], rtol=1e-12)
    assert_allclose(cross.distance(np.array([[3.0, 0.0, 4.0]])), [1.6], rtol=1e-12)  # semi-minor


def test_distance_queries_hold_their_memory_whatever_the_sizes() -> None:
    """20,000 points against a 1,000-vertex polyline (and polygon) is 2e7 point x segment pairs, some
    0.5 GB a temporary unblocked; the queries stay under 100 MB and agree, point by point, with the plain
    formula segment by segment and matplotlib's point-in-polygon test."""
    import tracemalloc

    from matplotlib.path import Path

    rng = np.random.default_rng(7)
    angle = np.linspace(0.0, 2.0 * np.pi, 1000, endpoint=False)
    ring = np.column_stack([40.0 * np.cos(angle), 25.0 * np.sin(angle) * (1.2 + np.sin(5 * angle) / 3)])
    line = np.column_stack([ring, np.zeros(len(ring))])
    points = rng.uniform(-60.0, 60.0, (20_000, 3))
    tracemalloc.start()
    try:
        d_line = nearest_segment_distance(points, line[:-1], line[1:])
        d_poly = polygon_sdf_2d(points[:, :2], ring)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 100e6, f"{peak / 1e6:.0f} MB"
    closed = np.vstack([line, line[:1]])
    outline = Path(ring)
    for k in rng.choice(len(points), 60, replace=False):
        assert d_line[k] == pytest.approx(_line_3d(points[k], line), abs=1e-9)
        flat = np.array([points[k, 0], points[k, 1], 0.0])
        inside = outline.contains_point(points[k, :2])
        assert d_poly[k] == pytest.approx(_line_3d(flat, closed) * (-1.0 if inside else 1.0), abs=1e-9)


def _line_3d(p: np.ndarray, line: np.ndarray) -> float:
    """Distance from ``p`` to a 3-D polyline, one segment at a time (the plain formula)."""
    best = np.inf
    for a, b in itertools.pairwise(line):
        t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
        best = min(best, float(np.linalg.norm(p - (a + t * (b - a)))))
    return best
