"""Waypoint strategies: exact standoff along the normal, requested angles, exact constant-tilt standoff."""

from __future__ import annotations

import math
from unittest import mock

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from services.calculation import sampling
from services.calculation.geometry import axis_rotation
from services.calculation.sampling import SampleSet, angle_count, segment_count
from services.calculation.shapes import (
    CircleGeometry,
    ConicalGeometry,
    PolygonGeometry,
    PolyhedronGeometry,
    PolylineGeometry,
    SamplingSteps,
)
from services.calculation.strategies import apply_strategy
from shared.errors import InputError
from shared.geodesy import direction_enu_to_yaw_tilt_deg, wrap_deg_180
from shared.messages import mission as m

vec = st.tuples(*[st.floats(-20.0, 20.0)] * 3).map(np.array).filter(lambda v: np.linalg.norm(v) > 0.5)
point = st.tuples(*[st.floats(-50.0, 50.0)] * 3).map(np.array)
standoff = st.floats(0.5, 30.0)
STEPS = SamplingSteps(1.5, math.radians(40.0), "p")


def axis_distance(p: np.ndarray, base: np.ndarray, axis: np.ndarray) -> np.ndarray:
    w = axis / np.linalg.norm(axis)
    rel = p - base
    return np.linalg.norm(rel - np.outer(rel @ w, w), axis=1)


def angle_error_deg(a: np.ndarray, b: float | np.ndarray) -> np.ndarray:
    return np.abs(wrap_deg_180(a - b))


@settings(max_examples=60, deadline=None)
@given(base=point, axis=vec, radius=st.floats(0.2, 8.0), d=standoff, cone=st.booleans())
def test_normal_waypoints_sit_at_d_med_on_the_outward_normal(base, axis, radius, d, cone) -> None:
    g = ConicalGeometry(
        "cone" if cone else "cylinder", base, axis, radius, 0.0 if cone else radius, None, "s"
    )
    for sub in (
        "wall",
        "top_base" if not cone else "base",
        "bottom_circumference" if not cone else "base_circumference",
    ):
        ss = g.samples(sub, STEPS)[0]
        res = apply_strategy(ss, m.NormalStrategy(), d)
        offset = res.positions_enu_m - ss.points_enu_m
        assert_allclose(np.linalg.norm(offset, axis=1), d, atol=1e-3)
        assert_allclose(offset / d, ss.normals_enu, atol=1e-3 / d)
        # the camera looks back along the normal
        _, tilt = direction_enu_to_yaw_tilt_deg(-ss.normals_enu)
        assert_allclose(res.tilt_deg, tilt, atol=1e-9)
    wall = g.samples("wall", STEPS)[0]
    res = apply_strategy(wall, m.NormalStrategy(), d)
    assert_allclose(g.surface.signed_distance(res.positions_enu_m), d, atol=1e-3)  # the surface is d away


@settings(max_examples=60, deadline=None)
@given(
    base=point,
    axis=vec,
    radius=st.floats(0.2, 8.0),
    d=standoff,
    yaw=st.floats(0.0, 359.0),
    tilt=st.floats(-80.0, 60.0),
)
def test_constant_tilt_yaw_on_a_cylinder_is_exact(base, axis, radius, d, yaw, tilt) -> None:
    g = ConicalGeometry("cylinder", base, axis, radius, radius, None, "s")
    wall = g.samples("wall", STEPS)[0]
    res = apply_strategy(wall, m.ConstantTiltYawStrategy(tilt_deg=tilt, yaw_deg=yaw), d)
    ok = np.isfinite(res.positions_enu_m[:, 0])
    # the printed equation 7 only approximates this: the axis distance is exactly R + d_med
    assert_allclose(axis_distance(res.positions_enu_m[ok], base, axis), radius + d, atol=1e-6)
    los_yaw, los_tilt = direction_enu_to_yaw_tilt_deg(wall.points_enu_m[ok] - res.positions_enu_m[ok])
    assert np.all(angle_error_deg(los_yaw, yaw) < 1e-6) or abs(tilt) > 89.9
    assert_allclose(los_tilt, tilt, atol=1e-6)
    # rejected samples are exactly those whose surface faces away from the camera
    u = -np.stack(
        [
            np.cos(np.radians(tilt)) * np.sin(np.radians(yaw)),
            np.cos(np.radians(tilt)) * np.cos(np.radians(yaw)),
            np.sin(np.radians(tilt)),
        ]
    )
    facing = wall.normals_enu @ u
    assert np.all(facing[~ok] <= 1e-6) and np.all(facing[ok] > 1e-6)
    assert all(f[0] == "no_solution" for f in res.failure[~ok])


def test_constant_tilt_known_answer_on_a_vertical_cylinder() -> None:
    """R = 2, d_med = 5, looking west (yaw 270) 30 deg down at the east point:
    w = (2 + 5, 0, z + 5 tan 30)."""
    g = ConicalGeometry("cylinder", np.zeros(3), np.array([0, 0, 10.0]), 2.0, 2.0, None, "s")
    wall = g.samples("wall", SamplingSteps(5.0, math.radians(90.0), "p"))[0]
    res = apply_strategy(wall, m.ConstantTiltYawStrategy(tilt_deg=-30.0, yaw_deg=270.0), 5.0)
    east = np.flatnonzero(np.isclose(wall.points_enu_m[:, 0], 2.0))
    assert_allclose(
        res.positions_enu_m[east],
        wall.points_enu_m[east] + [5.0, 0.0, 5.0 * math.tan(math.radians(30))],
        atol=1e-9,
    )
    west = np.flatnonzero(np.isclose(wall.points_enu_m[:, 0], -2.0))
    assert np.all(np.isnan(res.positions_enu_m[west]))  # facing away: no waypoint


@settings(max_examples=40, deadline=None)
@given(base=point, axis=vec, radius=st.floats(0.5, 8.0), d=standoff, tilt=st.floats(-60.0, 20.0))
def test_constant_tilt_normal_yaw_on_a_cone(base, axis, radius, d, tilt) -> None:
    g = ConicalGeometry("cone", base, axis, radius, 0.0, None, "s")
    wall = g.samples("wall", STEPS)[0]
    res = apply_strategy(wall, m.ConstantTiltNormalYawStrategy(tilt_deg=tilt), d)
    ok = np.isfinite(res.positions_enu_m[:, 0])
    horizontal = -wall.normals_enu[ok].copy()
    horizontal[:, 2] = 0.0
    normal_yaw, _ = direction_enu_to_yaw_tilt_deg(horizontal)
    los_yaw, los_tilt = direction_enu_to_yaw_tilt_deg(wall.points_enu_m[ok] - res.positions_enu_m[ok])
    assert np.all(angle_error_deg(los_yaw, normal_yaw) < 1e-6)
    assert_allclose(los_tilt, tilt, atol=1e-6)
    assert_allclose(g.surface.signed_distance(res.positions_enu_m[ok]), d, atol=1e-6)


def test_plane_and_curve_standoffs() -> None:
    face = PolygonGeometry(np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0.0]]), "v")
    ss = face.samples("surface", SamplingSteps(5.0, None, "p"))[0]
    res = apply_strategy(ss, m.ConstantTiltYawStrategy(tilt_deg=-60.0, yaw_deg=45.0), 8.0)
    assert_allclose(res.positions_enu_m[:, 2], 8.0)  # 8 m from the plane
    line = PolylineGeometry("line", np.array([[0, 0, 10.0], [20, 0, 10.0]]), "s")
    ls = line.samples("line", SamplingSteps(5.0, None, "p"))[0]
    res = apply_strategy(ls, m.ConstantTiltYawStrategy(tilt_deg=-45.0, yaw_deg=30.0), 6.0)
    dist = np.linalg.norm(res.positions_enu_m[:, 1:] - [0.0, 10.0], axis=1)  # distance to the x-axis line
    assert_allclose(dist, 6.0, atol=1e-9)
    along = apply_strategy(ls, m.ConstantTiltYawStrategy(tilt_deg=0.0, yaw_deg=90.0), 6.0)  # looking along it
    assert np.all(np.isnan(along.positions_enu_m)) and along.failure[0][0] == "no_solution"


def test_normal_yaw_is_undefined_on_a_level_face() -> None:
    face = PolygonGeometry(np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0.0]]), "v")
    ss = face.samples("surface", SamplingSteps(5.0, None, "p"))[0]
    res = apply_strategy(ss, m.ConstantTiltNormalYawStrategy(tilt_deg=-45.0), 5.0)
    assert all(f[0] == "yaw_undefined" for f in res.failure)


def test_point_with_constant_direction() -> None:
    ss = SampleSet("point", np.array([[1.0, 2.0, 3.0]]), None, "point")
    res = apply_strategy(ss, m.ConstantTiltYawStrategy(tilt_deg=-90.0, yaw_deg=0.0), 4.0)
    assert_allclose(res.positions_enu_m, [[1.0, 2.0, 7.0]], atol=1e-12)
    assert pytest.approx(float(res.tilt_deg[0])) == -90.0


# ---------------------------------------------------------------------- oblique cylinders and cones


def leaning(axis: np.ndarray, lean: float, azimuth: float) -> np.ndarray:
    """A unit vector at ``lean`` deg from ``axis``, turned ``azimuth`` deg about it."""
    w = axis / np.linalg.norm(axis)
    u = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    a, b = math.radians(lean), math.radians(azimuth)
    return math.cos(a) * w + math.sin(a) * (math.cos(b) * u + math.sin(b) * np.cross(w, u))


def surface_distance(points, g: ConicalGeometry, n_theta: int = 6000) -> tuple[np.ndarray, float]:
    """Brute force: distance to the infinite lateral surface as the nearest of ``n_theta`` generator
    lines (rays from the apex for a cone), and the bound on its excess over the exact distance."""
    theta = np.linspace(0.0, 2.0 * np.pi, n_theta, endpoint=False)
    c = np.cos(theta)[:, None] * g.rotation[:, 0] + np.sin(theta)[:, None] * g.rotation[:, 1]
    foot = g.base + g.rb * c
    if g.is_cone:
        origin, direction = (
            np.broadcast_to(g.base + g.axis_vector, foot.shape),
            foot - (g.base + g.axis_vector),
        )
    else:
        origin, direction = foot, np.broadcast_to(g.axis_vector, foot.shape)
    rel = points[:, None, :] - origin[None]
    s = np.einsum("ijk,jk->ij", rel, direction) / np.einsum("jk,jk->j", direction, direction)
    s = np.maximum(s, 0.0) if g.is_cone else s
    d = np.linalg.norm(rel - s[..., None] * direction[None], axis=2).min(axis=1)
    lean = math.acos(min(1.0, float(g.base_normal @ g.axis)))
    return d, 2.0 * math.pi * g.rb / n_theta / math.cos(lean) * (1.0 + g.length_m)


@settings(max_examples=50, deadline=None)
@given(
    base=point,
    axis=vec,
    radius=st.floats(0.3, 8.0),
    lean=st.floats(0.5, 78.0),
    azimuth=st.floats(0.0, 360.0),
    d=standoff,
    cone=st.booleans(),
)
def test_oblique_normal_waypoints_sit_at_d_med_from_the_solid(
    base, axis, radius, lean, azimuth, d, cone
) -> None:
    """Along the outward normal: the waypoint is d_med from the sample, and the sample is the nearest
    point of the whole solid (convex), so the exact collider field reads d_med too."""
    g = ConicalGeometry(
        "cone" if cone else "cylinder",
        base,
        axis,
        radius,
        0.0 if cone else radius,
        None,
        "s",
        base_normal=leaning(axis, lean, azimuth),
    )
    solid = g.collider("s")
    subs = ("wall", "base", "base_circumference", "apex") if cone else m.CylinderShape.SUBFIGURES
    for sub in subs:
        ss = g.samples(sub, STEPS)[0]
        res = apply_strategy(ss, m.NormalStrategy(), d)
        offset = res.positions_enu_m - ss.points_enu_m
        assert_allclose(offset, d * ss.normals_enu, atol=1e-9 * (1 + d))
        assert_allclose(solid.distance(res.positions_enu_m), d, atol=1e-7 * (1 + d + radius), err_msg=sub)
    wall = g.samples("wall", STEPS)[0]
    res = apply_strategy(wall, m.NormalStrategy(), d)
    assert_allclose(g.surface.signed_distance(res.positions_enu_m), d, atol=1e-7 * (1 + d))


def test_constant_tilt_known_answer_on_a_leaning_cylinder() -> None:
    """Level bases, axis A = (a, 0, h) = (6, 0, 8): on the east generator the wall is perpendicular to
    the xz-plane's generator line, so looking west level the distance grows by h / |A| per metre:
    lambda = d_med |A| / h = 5 * 10 / 8. The printed equation 7 would scale the horizontal axis distance."""
    g = ConicalGeometry(
        "cylinder",
        np.zeros(3),
        np.array([6.0, 0.0, 8.0]),
        2.0,
        2.0,
        None,
        "s",
        base_normal=np.array([0, 0, 1.0]),
    )
    wall = g.samples("wall", SamplingSteps(5.0, math.radians(90.0), "p"))[0]
    res = apply_strategy(wall, m.ConstantTiltYawStrategy(tilt_deg=0.0, yaw_deg=270.0), 5.0)
    east = wall.runs[0]  # theta = 0: east
    assert_allclose(
        res.positions_enu_m[east], wall.points_enu_m[east] + [5.0 * 10.0 / 8.0, 0.0, 0.0], atol=1e-9
    )
    west = wall.runs[2]
    assert np.all(np.isnan(res.positions_enu_m[west]))  # facing away: no waypoint
    assert all(f[0] == "no_solution" for f in res.failure[west])


@settings(max_examples=40, deadline=None)
@given(
    axis=vec,
    radius=st.floats(0.3, 6.0),
    lean=st.floats(0.5, 75.0),
    azimuth=st.floats(0.0, 360.0),
    d=st.floats(0.5, 15.0),
    yaw=st.floats(0.0, 359.0),
    tilt=st.floats(-80.0, 60.0),
    cone=st.booleans(),
)
def test_constant_tilt_yaw_on_an_oblique_solid_is_exact(
    axis, radius, lean, azimuth, d, yaw, tilt, cone
) -> None:
    """The waypoint is d_med from the real surface (brute force over 6000 generators), looking with the
    requested angles; exactly the samples whose surface faces away are rejected."""
    base = np.array([2.0, -3.0, 1.0])
    g = ConicalGeometry(
        "cone" if cone else "cylinder",
        base,
        axis,
        radius,
        0.0 if cone else radius,
        None,
        "s",
        base_normal=leaning(axis, lean, azimuth),
    )
    wall = g.samples("wall", STEPS)[0]
    res = apply_strategy(wall, m.ConstantTiltYawStrategy(tilt_deg=tilt, yaw_deg=yaw), d)
    ok = np.isfinite(res.positions_enu_m[:, 0])
    brute, spacing = surface_distance(res.positions_enu_m[ok], g)
    assert np.all(brute >= d - 1e-7) and np.all(brute <= d + spacing)
    los_yaw, los_tilt = direction_enu_to_yaw_tilt_deg(wall.points_enu_m[ok] - res.positions_enu_m[ok])
    assert np.all(angle_error_deg(los_yaw, yaw) < 1e-6) or abs(tilt) > 89.9
    assert_allclose(los_tilt, tilt, atol=1e-6)
    u = -np.array(
        [
            math.cos(math.radians(tilt)) * math.sin(math.radians(yaw)),
            math.cos(math.radians(tilt)) * math.cos(math.radians(yaw)),
            math.sin(math.radians(tilt)),
        ]
    )
    facing = wall.normals_enu @ u
    assert np.all(facing[~ok] <= 1e-6) and np.all(facing[ok] > 1e-6)


@settings(max_examples=40, deadline=None)
@given(
    axis=vec,
    radius=st.floats(0.5, 6.0),
    lean=st.floats(0.5, 75.0),
    azimuth=st.floats(0.0, 360.0),
    d=st.floats(0.5, 15.0),
    tilt=st.floats(-60.0, 20.0),
)
def test_constant_tilt_normal_yaw_on_an_oblique_cone(axis, radius, lean, azimuth, d, tilt) -> None:
    g = ConicalGeometry(
        "cone", np.zeros(3), axis, radius, 0.0, None, "s", base_normal=leaning(axis, lean, azimuth)
    )
    wall = g.samples("wall", STEPS)[0]
    res = apply_strategy(wall, m.ConstantTiltNormalYawStrategy(tilt_deg=tilt), d)
    ok = np.isfinite(res.positions_enu_m[:, 0])
    assert wall.normals_enu is not None
    horizontal = -wall.normals_enu[ok].copy()
    horizontal[:, 2] = 0.0
    normal_yaw, _ = direction_enu_to_yaw_tilt_deg(horizontal)
    los_yaw, los_tilt = direction_enu_to_yaw_tilt_deg(wall.points_enu_m[ok] - res.positions_enu_m[ok])
    assert np.all(angle_error_deg(los_yaw, normal_yaw) < 1e-6)
    assert_allclose(los_tilt, tilt, atol=1e-6)
    brute, spacing = surface_distance(res.positions_enu_m[ok], g)
    assert np.all(brute >= d - 1e-7) and np.all(brute <= d + spacing)


# ----------------------------------------------------- polyhedra, plates, discs, truncated solids


def _rotation(direction: np.ndarray, spin_deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(spin_deg)), math.sin(math.radians(spin_deg))
    return axis_rotation(direction) @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _convex_base(k: int, size: float) -> np.ndarray:
    """A convex k-gon in the local xy-plane, irregular but convex (angles spread round the circle)."""
    angles = np.linspace(0.0, 2.0 * np.pi, k, endpoint=False) + 0.3 * np.sin(np.arange(k))
    return np.column_stack([size * np.cos(angles), size * np.sin(angles), np.zeros(k)])


@settings(max_examples=60, deadline=None)
@given(
    kind=st.sampled_from(["right prism", "oblique prism", "pyramid", "polygon", "circle"]),
    direction=vec,
    spin=st.floats(0.0, 360.0),
    origin=point,
    k=st.integers(3, 6),
    size=st.floats(1.0, 8.0),
    lean=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    height=st.floats(1.0, 12.0),
    d=standoff,
    yaw=st.floats(0.0, 359.0),
    tilt=st.floats(-80.0, 60.0),
)
def test_faces_edges_and_discs_in_any_orientation(
    kind, direction, spin, origin, k, size, lean, height, d, yaw, tilt
) -> None:
    """Samples on the shape; unit outward normals; normal waypoints d_med along them and, on the
    faces of a convex solid, d_med from the solid itself; constant-tilt waypoints d_med from the face's
    plane with the requested tilt and yaw; counts from the formulas."""
    rot = _rotation(direction, spin)
    to_enu = lambda local: origin + local @ rot.T  # noqa: E731
    base = to_enu(_convex_base(k, size))
    step = SamplingSteps(size / 3.0, math.radians(30.0), "p")
    if kind == "circle":
        g = CircleGeometry(origin, size, rot[:, 2], "c")
    elif kind == "polygon":
        g = PolygonGeometry(base, "v")
    elif kind == "pyramid":
        g = PolyhedronGeometry("pyramid", base, None, to_enu(np.array([lean[0], lean[1], height])), "s")
    else:
        sideways = lean if kind == "oblique prism" else (0.0, 0.0)
        shift = np.array([sideways[0], sideways[1], height])
        g = PolyhedronGeometry("prism", base, base + rot @ shift, None, "s")
    solid = g.collider("s")
    tol = 1e-8 * (1.0 + float(np.abs(origin).max()) + size + height + d)
    names = {
        "circle": ("circumference", "disc"),
        "polygon": ("surface", "edges"),
        "pyramid": ("lateral_faces", "base_face", "lateral_edges", "base_edges", "apex"),
    }.get(kind, m.PrismShape.SUBFIGURES)
    for name in names:
        for ss in g.samples(name, step):
            assert len(ss) > 0
            assert_allclose(np.abs(solid.distance(ss.points_enu_m)), 0.0, atol=tol, err_msg=name)
            assert ss.normals_enu is not None
            assert_allclose(np.linalg.norm(ss.normals_enu, axis=1), 1.0, atol=1e-12)
            normal = apply_strategy(ss, m.NormalStrategy(), d)
            offset = normal.positions_enu_m - ss.points_enu_m
            assert_allclose(offset, d * ss.normals_enu, atol=tol)
            field = solid.distance(normal.positions_enu_m)
            assert np.all(field > 0.0)  # outward
            assert np.all(field <= d + tol)  # exact fields or lower bounds
            if ss.element == "plane":
                # in the face's plane, the normal perpendicular to it; a convex solid's face is d away
                in_plane = (ss.points_enu_m - ss.points_enu_m[0]) @ ss.normals_enu[0]
                assert_allclose(in_plane, 0.0, atol=tol)
                if kind in ("right prism", "pyramid"):
                    assert_allclose(field, d, atol=tol)
                tilted = apply_strategy(ss, m.ConstantTiltYawStrategy(tilt_deg=tilt, yaw_deg=yaw), d)
                ok = np.isfinite(tilted.positions_enu_m[:, 0])
                height_above = (tilted.positions_enu_m[ok] - ss.points_enu_m[ok]) @ ss.normals_enu[0]
                assert_allclose(height_above, d, atol=tol)
                los = ss.points_enu_m[ok] - tilted.positions_enu_m[ok]
                los_yaw, los_tilt = direction_enu_to_yaw_tilt_deg(los)
                assert_allclose(los_tilt, tilt, atol=1e-6)
                assert np.all(angle_error_deg(los_yaw, yaw) < 1e-6)
    if kind == "circle":
        assert len(g.samples("circumference", step)[0]) == angle_count(math.radians(30.0))
        rings = segment_count(size, size / 3.0) - 1
        assert len(g.samples("disc", step)[0]) == 1 + rings * angle_count(math.radians(30.0))
    if kind in ("right prism", "oblique prism"):
        for e, ss in enumerate(g.samples("lateral_edges", step)):
            a, b = g.edges[f"lateral_edge_{e}"][:2]  # type: ignore[attr-defined]
            assert len(ss) == segment_count(float(np.linalg.norm(b - a)), size / 3.0)


@settings(max_examples=40, deadline=None)
@given(
    cone=st.booleans(),
    axis=vec,
    lean=st.sampled_from([0.0, 0.0, 15.0, 35.0]),
    azimuth=st.floats(0.0, 360.0),
    tilt_b=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
    tilt_t=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.3, 0.3)),
    d=standoff,
)
def test_truncated_solids_normal_waypoints_are_d_med_from_the_solid(
    cone, axis, lean, azimuth, tilt_b, tilt_t, d
) -> None:
    """Right or oblique, cut by two tilted planes: every sub-figure's normal waypoint is d_med from the
    solid by its exact field (the sample is the nearest point of the convex solid)."""
    base = np.array([1.0, -2.0, 0.5])
    w = axis / np.linalg.norm(axis)
    u = np.cross(w, [1.0, 0.0, 0.0] if abs(w[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    planes = (
        (base + 0.25 * axis, w + tilt_b[0] * u + tilt_b[1] * v),
        (base + 0.65 * axis, w + tilt_t[0] * u + tilt_t[1] * v),
    )
    kind = "truncated_cone" if cone else "truncated_cylinder"
    normal = leaning(axis, lean, azimuth) if lean else None
    try:
        g = ConicalGeometry(kind, base, axis, 2.0, 0.0 if cone else 2.0, planes, "s", base_normal=normal)
    except InputError:  # the lean tilts a generator past a cutting plane
        return
    solid = g.collider("s")
    for sub in m.TruncatedConeShape.SUBFIGURES:
        ss = g.samples(sub, STEPS)[0]
        res = apply_strategy(ss, m.NormalStrategy(), d)
        assert_allclose(np.abs(solid.distance(ss.points_enu_m)), 0.0, atol=1e-7)
        assert_allclose(solid.distance(res.positions_enu_m), d, atol=1e-7 * (1 + d), err_msg=sub)


_BAND_CLOUD_M = 0.04
_BAND_CLOUD_DEG = 0.5


@settings(max_examples=60, deadline=None)
@given(
    kind=st.sampled_from(["polyline", "circle", "polygon", "prism", "cylinder", "cone", "leaning cylinder"]),
    direction=vec,
    spin=st.floats(0.0, 360.0),
    k=st.integers(3, 5),
    size=st.floats(1.0, 4.0),
    height=st.floats(1.0, 5.0),
    bend=st.lists(st.floats(-3.0, 3.0), min_size=6, max_size=6),
    strategy=st.sampled_from(["normal", "tilt yaw", "tilt normal yaw"]),
    yaw=st.floats(0.0, 359.0),
    tilt=st.floats(-80.0, 60.0),
    low=st.floats(0.5, 6.0),
    width=st.floats(0.2, 4.0),
)
def test_every_waypoint_keeps_its_sub_figure_inside_the_band(
    kind, direction, spin, k, size, height, bend, strategy, yaw, tilt, low, width
) -> None:
    """Issue 15: whatever the primitive, orientation and strategy, a waypoint the strategy keeps has the
    nearest point of its whole sub-figure (not the sample's local tangent line or plane) at least the
    band's minimum away and looks at a sample no farther than its maximum; any other sample is rejected
    with a reason. The distance is measured on a dense cloud of the sub-figure's own sampling points (a
    k-d tree), independently of the planner's distance fields."""
    from scipy.spatial import cKDTree

    rot = _rotation(direction, spin)
    origin = np.zeros(3)
    to_enu = lambda local: origin + local @ rot.T  # noqa: E731
    if kind == "polyline":  # a bent line in 3-D: consecutive segments at any angle
        local = np.array([[0.0, 0.0, 0.0], [size, bend[0], bend[1]], [size + bend[2], 2 * size, bend[3]],
                          [bend[4], 2 * size + bend[5], height]])
        g = PolylineGeometry("polyline", to_enu(local), "v")
    elif kind == "circle":
        g = CircleGeometry(origin, size, rot[:, 2], "c")
    elif kind == "polygon":
        g = PolygonGeometry(to_enu(_convex_base(k, size)), "v")
    elif kind == "prism":
        base = to_enu(_convex_base(k, size))
        g = PolyhedronGeometry("prism", base, base + rot @ np.array([bend[0], bend[1], height]), None, "s")
    else:
        top = 0.0 if kind == "cone" else size
        normal = rot @ np.array([0.4, 0.0, 1.0]) if kind == "leaning cylinder" else None
        g = ConicalGeometry(kind, origin, rot[:, 2] * height, size, top, None, "s", base_normal=normal)
    if strategy == "normal" and not g.normals_defined:
        strategy = "tilt yaw"
    chosen = {"normal": m.NormalStrategy(), "tilt yaw": m.ConstantTiltYawStrategy(tilt_deg=tilt, yaw_deg=yaw),
              "tilt normal yaw": m.ConstantTiltNormalYawStrategy(tilt_deg=tilt)}[strategy]
    if strategy != "tilt yaw" and not g.normals_defined:
        chosen = m.ConstantTiltYawStrategy(tilt_deg=tilt, yaw_deg=yaw)
    band = (low, low + width)
    step = SamplingSteps(size / 2.0, math.radians(45.0), "p")
    fine = SamplingSteps(_BAND_CLOUD_M, math.radians(_BAND_CLOUD_DEG), "p")
    names = {"polyline": ("polyline",), "circle": ("circumference", "disc"), "polygon": ("surface", "edges"),
             "prism": m.PrismShape.SUBFIGURES}.get(kind, ("wall", "bottom_circumference", "bottom_base"))
    for name in names:
        with mock.patch.object(sampling, "MAX_SAMPLES", 10**8):  # the oracle's cloud: denser than any mission
            clouds = g.samples(name, fine)
        for ss, cloud in zip(g.samples(name, step), clouds, strict=True):
            res = apply_strategy(ss, chosen, 0.5 * (band[0] + band[1]), band)
            kept = np.isfinite(res.positions_enu_m[:, 0])
            assert all(res.failure[j] is not None for j in np.flatnonzero(~kept)), name
            if not kept.any():
                continue
            nearest = cKDTree(cloud.points_enu_m).query(res.positions_enu_m[kept])[0]
            sight = np.linalg.norm(res.positions_enu_m[kept] - ss.points_enu_m[kept], axis=1)
            slack = _BAND_CLOUD_M + size * math.radians(_BAND_CLOUD_DEG)  # the cloud's own spacing
            assert np.all(nearest >= band[0] - 1e-6), (name, nearest.min(), band)
            assert np.all(nearest <= band[1] + slack), (name, nearest.max(), band)
            assert np.all(sight <= band[1] + 1e-6), (name, sight.max(), band)
            assert res.standoff_m is not None
            assert_allclose(res.standoff_m[kept], nearest, atol=slack)
