"""Visibility and safety: constructed occlusions, collisions and distance fields."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from services.calculation.colliders import ConicalCollider, PlateCollider, PrismCollider
from services.calculation.visibility import WaypointChecks, check_waypoints, trace_segments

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
