"""Visibility and safety: constructed occlusions, collisions and distance fields."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from services.calculation.colliders import (
    ColumnCollider,
    ConicalCollider,
    ObliqueConicalCollider,
    PlateCollider,
    PrismCollider,
)
from services.calculation.shapes import ConicalGeometry, SamplingSteps
from services.calculation.visibility import WaypointChecks, check_waypoints, trace_segments
from shared.errors import InputError

BOX = PrismCollider.build(
    "box",
    np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0.0]]),
    np.array([0, 0, 1.0]),
    np.array([0, 0, 4.0]),
)
TOWER = ConicalCollider.build("tower", np.array([10.0, 0, 0]), np.array([0, 0, 20.0]), 1.0, 1.0)


def test_prism_and_cylinder_distances_known_answers() -> None:
    pts = np.array([[1, 1, 2.0], [3, 1, 2.0], [1, 1, 5.0], [3, 3, 5.0]])
    assert_allclose(BOX.distance(pts), [-1.0, 1.0, 1.0, np.sqrt(3.0)])
    assert_allclose(TOWER.distance(np.array([[10, 0, 10.0], [13, 0, 10.0], [10, 0, 22.0]])), [-1.0, 2.0, 2.0])


@settings(max_examples=100, deadline=None)
@given(p=st.tuples(*[st.floats(-10.0, 10.0)] * 3))
def test_oblique_prism_field_is_a_lower_bound(p) -> None:
    """The sheared field never exceeds the true distance (brute force over a dense surface sampling)."""
    base = np.array([[0, 0, 0], [3, 0, 0], [3, 2, 0], [0, 2, 0.0]])
    prism = PrismCollider.build("p", base, np.array([0, 0, 1.0]), np.array([2.0, 1.0, 3.0]))
    u, v, w = np.meshgrid(np.linspace(0, 1, 25), np.linspace(0, 1, 25), np.linspace(0, 1, 25), indexing="ij")
    inside = (u[..., None] * [3, 0, 0] + v[..., None] * [0, 2, 0] + w[..., None] * [2.0, 1.0, 3.0]).reshape(
        -1, 3
    )
    d = float(prism.distance(np.array([p]))[0])
    true = float(np.linalg.norm(inside - np.array(p), axis=1).min())
    if d > 0:
        assert d <= true + 1e-9


def test_line_of_sight_blocked_by_a_box_between() -> None:
    starts = np.array([[-5.0, 1.0, 2.0], [-5.0, 5.0, 2.0], [-5.0, 1.0, 6.0]])
    ends = np.array([[7.0, 1.0, 2.0], [7.0, 5.0, 2.0], [7.0, 1.0, 6.0]])
    assert trace_segments(starts, ends, [BOX], 0.01).tolist() == [0, -1, -1]
    # the thin plate: a ray through it is blocked, one beside it is not
    plate = PlateCollider.build(
        "plate", np.array([[0, -1, -1], [0, 1, -1], [0, 1, 1], [0, -1, 1.0]]), np.array([1.0, 0, 0])
    )
    hit = trace_segments(
        np.array([[-3, 0, 0.0], [-3, 0, 1.5]]), np.array([[3, 0, 0.0], [3, 0, 1.5]]), [plate], 0.01
    )
    assert hit.tolist() == [0, -1]


def test_leg_clearance_threshold_on_both_sides() -> None:
    """A leg passing 1.2 m from the tower wall fails a 1.5 m margin and passes a 1.0 m one."""
    start, end = np.array([[12.2, -10.0, 5.0]]), np.array([[12.2, 10.0, 5.0]])
    assert trace_segments(start, end, [TOWER], 1.5).tolist() == [0]
    assert trace_segments(start, end, [TOWER], 1.0).tolist() == [-1]


def _checks(pos, smp, tilt=-10.0, own=0):
    n = len(pos)
    return WaypointChecks(
        np.asarray(pos, float),
        np.asarray(smp, float),
        np.full((n, 3), np.nan),
        np.full(n, tilt),
        np.full(n, own),
        np.ones(n, bool),
        np.full(n, 1.0),
        np.full(n, -90.0),
        np.full(n, 30.0),
    )


def test_waypoint_predicates() -> None:
    colliders = [TOWER, BOX]
    pos = [
        [16.0, 0, 10.0],  # fine: looks at the tower wall from 5 m
        [1.0, 1.0, 2.0],  # inside the box
        [2.5, 1.0, 2.0],  # 0.5 m from the box
        [16.0, 0, 1.0],  # below the minimum height
        [11.0, -8.0, 2.5],
    ]  # line of sight to the tower passes through the box? no: see next
    smp = [[11.0, 0, 10.0], [11.0, 0, 2.0], [11.0, 0, 2.0], [11.0, 0, 1.0], [11.0, 0, 2.5]]
    reasons = check_waypoints(
        _checks(pos, smp), colliders, safety_margin_m=1.0, min_height_m=2.0, max_upward_tilt_deg=30.0
    )
    codes = [sorted(c for c, _, _ in r) for r in reasons]
    assert codes[0] == []
    assert "inside_solid" in codes[1]
    assert "too_close" in codes[2] and "inside_solid" not in codes[2]
    assert "below_min_height" in codes[3]
    assert codes[4] == []
    # occlusion: the box stands between the waypoint and the tower
    blocked = check_waypoints(
        _checks([[-3.0, 1.0, 2.0]], [[9.0, 1.0, 2.0]]),
        colliders,
        safety_margin_m=1.0,
        min_height_m=0.0,
        max_upward_tilt_deg=30.0,
    )
    assert [(c, who) for c, _, who in blocked[0]] == [("occluded", "box")]


@pytest.mark.parametrize(
    ("tilt", "codes"),
    [(29.0, []), (31.0, ["self_occluded", "tilt_out_of_range"]), (-91.0, ["tilt_out_of_range"])],
)
def test_tilt_limits_on_both_sides(tilt: float, codes: list[str]) -> None:
    reasons = check_waypoints(
        _checks([[16.0, 0, 10.0]], [[11.0, 0, 10.0]], tilt=tilt),
        [TOWER],
        safety_margin_m=1.0,
        min_height_m=2.0,
        max_upward_tilt_deg=30.0,
    )
    assert sorted(c for c, _, _ in reasons[0]) == codes


# ---------------------------------------------------------------------- oblique cylinders and cones

LEVEL = np.array([0.0, 0.0, 1.0])
STACK = ObliqueConicalCollider.build("stack", np.zeros(3), np.array([6.0, 0.0, 8.0]), LEVEL, 2.0, cone=False)
"""Leaning 36.87 deg east, level bases: each section z = const is a 2 m circle centred at (0.75 z, 0, z)."""


def test_oblique_cylinder_distances_known_answers() -> None:
    bisector = np.array([0.8, 0.0, -0.6]) + LEVEL  # east generator's normal + top face normal
    pts = np.array(
        [
            [3.0, 0.0, 4.0],  # on the axis: the wall is R cos(lean) = 1.6 m away across the generators
            [6.0, 0.0, 9.5],  # 1.5 m above the top centre
            [3.0, 3.2, 4.0],  # 1.2 m beside the north generator, whose normal is level
            [8.0, 0.0, 8.0] + 2.0 * bisector / np.linalg.norm(bisector),  # 2 m off the top rim's east point
            [-1.0, 0.0, 0.5],  # inside, 0.5 m above the level bottom
        ]
    )
    assert_allclose(STACK.distance(pts), [-1.6, 1.5, 1.2, 2.0, -0.5], atol=1e-12)


def test_inside_depends_on_the_base_planes_not_just_the_centres() -> None:
    """Near the bottom the leaning stack with level bases and the right cylinder with the same base
    centres differ: (-1, 0, 0.5) is inside the first and below the second's tilted bottom."""
    right = ConicalCollider.build("r", np.zeros(3), np.array([6.0, 0.0, 8.0]), 2.0, 2.0)
    p = np.array([[-1.0, 0.0, 0.5]])
    assert STACK.distance(p)[0] < 0.0 < right.distance(p)[0]


def test_leg_clearance_to_a_leaning_wall_on_both_sides_of_the_margin() -> None:
    """A level leg 1.2 m north of the stack's north generators (normal level, pointing north)."""
    start, end = np.array([[-20.0, 3.2, 4.0]]), np.array([[20.0, 3.2, 4.0]])
    assert trace_segments(start, end, [STACK], 1.5).tolist() == [0]
    assert trace_segments(start, end, [STACK], 1.0).tolist() == [-1]


def _solid(kind: str, lean: float, azimuth: float, cut: bool) -> ConicalGeometry:
    base, axis = np.array([1.0, 2.0, 0.0]), np.array([2.0, -1.0, 7.0])
    w = axis / np.linalg.norm(axis)
    u = np.cross(w, [1.0, 0.0, 0.0])
    u /= np.linalg.norm(u)
    a, b = np.radians(lean), np.radians(azimuth)
    normal = np.cos(a) * w + np.sin(a) * (np.cos(b) * u + np.sin(b) * np.cross(w, u))
    cone = kind == "cone"
    planes = None
    if cut:
        tilt_b, tilt_t = np.array([0.2, 0.1, 0.0]), np.array([0.0, -0.25, 0.0])
        planes = ((base + 0.2 * axis, w + tilt_b), (base + 0.6 * axis, w + tilt_t))
    name = f"truncated_{kind}" if cut else kind
    return ConicalGeometry(name, base, axis, 1.5, 0.0 if cone else 1.5, planes, "s", base_normal=normal)


@settings(max_examples=30, deadline=None)
@given(
    kind=st.sampled_from(["cylinder", "cone"]),
    lean=st.floats(0.5, 70.0),
    azimuth=st.floats(0.0, 360.0),
    cut=st.booleans(),
    seed=st.integers(0, 2**16),
)
def test_oblique_field_is_exact_and_its_sign_is_the_inside_test(kind, lean, azimuth, cut, seed) -> None:
    """Whole or cut: never above the distance to a dense sampling of the boundary, within its spacing
    of it, negative exactly inside (sections within their circle, between the end planes)."""
    _field_matches_brute_force(kind, lean, azimuth, cut, seed)


def _field_matches_brute_force(kind: str, lean: float, azimuth: float, cut: bool, seed: int) -> None:
    try:
        g = _solid(kind, lean, azimuth, cut)
    except InputError:  # a strong lean can tilt the generators past a cutting plane
        return
    col = g.collider("s")
    fine = SamplingSteps(0.05, np.radians(1.0), "p")
    ends = ("base",) if kind == "cone" and not cut else ("bottom_base", "top_base")
    cloud = np.vstack([g.samples(name, fine)[0].points_enu_m for name in ("wall", *ends)])
    rng = np.random.default_rng(seed)
    pts = g.base + 0.5 * g.axis_vector + rng.uniform(-6.0, 6.0, (80, 3))
    d = col.distance(pts)
    brute = np.sqrt(((pts[:, None, :] - cloud[None]) ** 2).sum(axis=2)).min(axis=1)
    spacing = max(0.05, 1.5 * np.radians(1.0) / float(g.base_normal @ g.axis)) * 1.5
    assert np.all(np.abs(d) <= brute + 1e-9)
    assert np.all(brute - np.abs(d) <= spacing)
    n, h = g.base_normal, float(g.base_normal @ g.axis_vector)
    t = ((pts - g.base) @ n) / h
    radial = np.linalg.norm(pts - g.base - t[:, None] * g.axis_vector, axis=1)
    inside = radial < (1.5 * (1.0 - t) if kind == "cone" else 1.5)
    if g.planes is not None:
        inside &= np.all([(pts - p0) @ nn < 0.0 for p0, nn in g.planes], axis=0)
    else:
        inside &= (t > 0.0) & (t < 1.0)
    assert np.array_equal(d < 0.0, inside)


def test_a_right_truncated_cylinder_measures_to_its_tilted_rim_exactly() -> None:
    """A vertical cylinder (R 1 m, 0 to 10 m) cut at the top by the plane x + z = 8 (45 deg): from
    (-2, 0, 10.5) the nearest point is the rim's high point (-1, 0, 9), sqrt(1 + 1.5^2) = 1.80 m away.
    The capped-cone field with the cut half-space on top (the collider right truncated solids used to
    get) says 1.12 m, and a waypoint there looked nearer its shape than it is."""
    planes = (
        (np.array([0.0, 0.0, 0.5]), np.array([0.0, 0.0, 1.0])),
        (np.array([0.0, 0.0, 8.0]), np.array([1.0, 0.0, 1.0])),
    )
    g = ConicalGeometry("truncated_cylinder", np.zeros(3), np.array([0.0, 0.0, 10.0]), 1.0, 1.0, planes, "s")
    col = g.collider("c")
    assert isinstance(col, ObliqueConicalCollider)
    p = np.array([[-2.0, 0.0, 10.5]])
    assert_allclose(col.distance(p), [np.hypot(1.0, 1.5)], atol=1e-9)
    old = ConicalCollider.build("c", np.zeros(3), np.array([0.0, 0.0, 10.0]), 1.0, 1.0, list(g.planes))
    assert old.distance(p)[0] == pytest.approx(np.hypot(1.0, 0.5))
    # inside, on the axis half-way: 1 m from the wall; below the bottom cut: its height
    assert_allclose(col.distance(np.array([[0.0, 0.0, 4.0], [0.0, 0.0, -1.0]])), [-1.0, 1.5], atol=1e-9)


@settings(max_examples=30, deadline=None)
@given(kind=st.sampled_from(["cylinder", "cone"]), seed=st.integers(0, 2**16))
def test_right_truncated_fields_are_exact_and_their_sign_is_the_inside_test(kind, seed) -> None:
    """The same brute-force oracle as for oblique solids, on right ones cut by tilted planes."""
    _field_matches_brute_force(kind, 0.0, 0.0, True, seed)


# ------------------------------------------------------------------------ fenced no-fly columns

SHED = ColumnCollider.build("shed", np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 3.0], [0.0, 3.0]]), -1.0, 2.5)


def test_a_fenced_volume_is_a_column_at_every_height() -> None:
    """The plan-view distance to the footprint, whatever the height: far above the 2.5 m ceiling a point
    over the footprint is inside; the bounds are a circle, not a sphere."""
    pts = np.array([[2.0, 1.0, 0.0], [2.0, 1.0, 500.0], [6.0, 1.0, -300.0], [7.0, 7.0, 40.0]])
    assert_allclose(SHED.distance(pts), [-1.0, -1.0, 2.0, 5.0])
    assert SHED.near_points(np.array([[2.0, 1.0, 1e4]]), 0.0).all()
    far_above = SHED.near_segments(np.array([[-5.0, 1.0, 900.0]]), np.array([[9.0, 1.0, 900.0]]), 0.5)
    assert far_above.tolist() == [True]
    assert trace_segments(np.array([[-5.0, 1.0, 900.0]]), np.array([[9.0, 1.0, 900.0]]), [SHED], 0.5) == 0
    roof = SHED.finite().distance(np.array([[2.0, 1.0, 4.0], [2.0, 1.0, 2.0]]))
    assert_allclose(roof, [1.5, -0.5])  # what stands there: the volume between floor and ceiling


def test_over_a_fenced_footprint_a_waypoint_is_inside_but_the_view_across_it_is_open() -> None:
    """Looking past the shed at the tower's foot (the tower is the inspected shape)."""
    colliders, sight = [TOWER, SHED], [TOWER, SHED.finite()]
    reasons = check_waypoints(
        _checks([[2.0, 1.0, 12.0], [-3.0, 1.0, 6.0], [-1.0, 1.0, 6.0]], [[9.0, 1.0, 0.5]] * 3),
        colliders,
        safety_margin_m=1.5,
        min_height_m=2.0,
        max_upward_tilt_deg=30.0,
        sight_colliders=sight,
    )
    ((code, detail, who),) = reasons[0]
    assert (code, who) == ("inside_solid", "shed") and "at every height" in detail
    assert reasons[1] == []  # it looks over the 2.5 m roof at a point beyond: not occluded by the column
    assert [(c, who) for c, _, who in reasons[2]] == [("too_close", "shed")]  # 1 m beside the fence
    # judged by the column itself, the view would be blocked
    blind = check_waypoints(
        _checks([[-3.0, 1.0, 6.0]], [[9.0, 1.0, 0.5]]),
        colliders,
        safety_margin_m=1.5,
        min_height_m=2.0,
        max_upward_tilt_deg=30.0,
    )
    assert [(c, who) for c, _, who in blind[0]] == [("occluded", "shed")]
