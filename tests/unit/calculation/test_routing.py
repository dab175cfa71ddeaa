"""Plan-view routes round fenced footprints: hulls, inflation, crossing tests, shortest detours."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from services.calculation.colliders import ConicalCollider, ObliqueConicalCollider, PrismCollider
from services.calculation.geometry import point_segment_distance, polygon_sdf_2d
from services.calculation.routing import (
    SUPPORT_DIRECTIONS,
    convex_hull_2d,
    inflate_convex,
    plan_shadow,
    route_around,
    segments_cross_convex,
    support_polygon,
)

SQUARE = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0], [0.0, 4.0]])


def _signed_area(poly: np.ndarray) -> float:
    x, y = poly[:, 0], poly[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


def test_hull_of_a_non_convex_footprint_is_counter_clockwise_without_the_notch() -> None:
    notched = np.array([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4.0]])  # (2, 1) is a reflex corner
    hull = convex_hull_2d(notched[::-1])
    assert {tuple(v) for v in hull} == {(0, 0), (4, 0), (4, 4), (0, 4)}
    assert _signed_area(hull) == pytest.approx(16.0)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    clearance=st.floats(0.1, 5.0),
    turn_deg=st.sampled_from([10.0, 22.5, 45.0, 90.0]),
)
def test_the_inflated_hull_contains_the_offset_and_stays_close_to_it(seed, clearance, turn_deg) -> None:
    """Every boundary point of the inflated polygon is at least the clearance from the hull, and none
    is farther than clearance / cos(step / 2) (the circumscribing tangents)."""
    rng = np.random.default_rng(seed)
    hull = convex_hull_2d(rng.uniform(-10.0, 10.0, (8, 2)))
    if len(hull) < 3:
        return
    grown = inflate_convex(hull, clearance, math.radians(turn_deg))
    assert _signed_area(grown) > _signed_area(hull) > 0.0
    assert len(convex_hull_2d(grown)) == len(grown)  # convex, every corner a vertex
    t = np.linspace(0.0, 1.0, 50)[:, None]
    nxt = np.roll(grown, -1, axis=0)
    boundary = (grown[:, None, :] + t[None] * (nxt - grown)[:, None, :]).reshape(-1, 2)
    d = polygon_sdf_2d(boundary, hull)
    assert d.min() >= clearance * (1.0 - 1e-9)
    assert d.max() <= clearance / math.cos(math.radians(turn_deg) / 2.0) * (1.0 + 1e-9)


def test_segments_crossing_a_square_on_both_sides_of_its_boundary() -> None:
    starts = np.array([[-1.0, 2.0], [-1.0, 4.0], [-1.0, 3.999], [0.0, 0.0], [2.0, 2.0], [5.0, 5.0]])
    ends = np.array([[5.0, 2.0], [5.0, 4.0], [5.0, 3.999], [4.0, 0.0], [2.0, 2.0], [6.0, 6.0]])
    assert segments_cross_convex(starts, ends, SQUARE, 1e-6).tolist() == [
        True,  # through the middle
        False,  # along the top edge
        True,  # just inside it
        False,  # the bottom edge itself
        True,  # a point inside
        False,  # well away
    ]


def test_a_clear_leg_needs_no_corner() -> None:
    route = route_around(np.array([-5.0, -1.0]), np.array([5.0, -1.0]), [SQUARE])
    assert route is not None and route.shape == (0, 2)


def test_the_detour_round_a_square_turns_at_its_two_near_corners() -> None:
    """From (-2, 1) to (6, 1) past the square [0, 4]^2: under it, by the corners (0, 0) and (4, 0)."""
    route = route_around(np.array([-2.0, 1.0]), np.array([6.0, 1.0]), [SQUARE])
    assert route is not None
    assert_allclose(route, [[0.0, 0.0], [4.0, 0.0]])


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**16), n_obstacles=st.integers(1, 4))
def test_routes_never_cross_a_keepout_and_are_no_longer_than_a_known_detour(seed, n_obstacles) -> None:
    """Random keep-outs between two far points: the route clears every one, and its length does not
    exceed that of the path over the bounding box of all of them (one valid detour), nor is it shorter
    than the straight line."""
    rng = np.random.default_rng(seed)
    keepouts = []
    for _ in range(n_obstacles):
        centre = rng.uniform(-20.0, 20.0, 2)
        hull = convex_hull_2d(centre + rng.uniform(-6.0, 6.0, (6, 2)))
        if len(hull) >= 3:
            keepouts.append(inflate_convex(hull, 1.0))
    if not keepouts:
        return
    start, end = np.array([-60.0, rng.uniform(-5, 5)]), np.array([60.0, rng.uniform(-5, 5)])
    route = route_around(start, end, keepouts)
    assert route is not None  # nothing encloses the ends: a route exists
    path = np.vstack([start, route, end])
    for k in keepouts:
        assert not segments_cross_convex(path[:-1], path[1:], k, 1e-6).any()
    length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
    everything = np.vstack(keepouts)
    top = everything[:, 1].max() + 1.0
    left, right = everything[:, 0].min() - 1.0, everything[:, 0].max() + 1.0
    over_box = np.array([start, [left, top], [right, top], end])
    assert np.linalg.norm(end - start) - 1e-9 <= length
    assert length <= float(np.linalg.norm(np.diff(over_box, axis=0), axis=1).sum()) + 1e-9


def test_an_enclosed_end_has_no_route() -> None:
    ring = inflate_convex(SQUARE, 1.0)
    inner = [SQUARE + np.array([10.0, 0.0])]  # the end is inside this one: its own keep-out does not bind it
    assert route_around(np.array([-5.0, 2.0]), np.array([12.0, 2.0]), [ring, *inner]) is not None
    # a point walled in by four overlapping keep-outs, none of which holds it
    walls = [
        np.array([[-3.0, -3.0], [3.0, -3.0], [3.0, -2.0], [-3.0, -2.0]]),
        np.array([[2.0, -3.0], [3.0, -3.0], [3.0, 3.0], [2.0, 3.0]]),
        np.array([[-3.0, 2.0], [3.0, 2.0], [3.0, 3.0], [-3.0, 3.0]]),
        np.array([[-3.0, -3.0], [-2.0, -3.0], [-2.0, 3.0], [-3.0, 3.0]]),
    ]
    assert route_around(np.array([-10.0, 0.0]), np.array([0.0, 0.0]), walls) is None


def test_corner_points_clear_the_footprint_by_the_clearance() -> None:
    grown = inflate_convex(SQUARE, 1.5)
    d = np.array([point_segment_distance(v, SQUARE, np.roll(SQUARE, -1, axis=0)).min() for v in grown])
    assert d.min() >= 1.5 - 1e-12


@settings(max_examples=25, deadline=None)
@given(
    kind=st.sampled_from(["cylinder", "leaning", "box"]),
    z_lo=st.floats(-2.0, 12.0),
    band=st.floats(0.0, 6.0),
    clearance=st.floats(0.3, 3.0),
    seed=st.integers(0, 2**16),
)
def test_a_plan_shadow_holds_every_point_nearer_than_the_clearance(kind, z_lo, band, clearance, seed) -> None:
    """Random points between the heights: each one nearer the solid than the clearance lies inside the
    keep-out (or there is none and no such point)."""
    if kind == "cylinder":
        solid = ConicalCollider.build("c", np.array([3.0, -2.0, 0.0]), np.array([0.0, 0.0, 10.0]), 1.5, 1.5)
    elif kind == "leaning":
        solid = ObliqueConicalCollider.build(
            "o", np.zeros(3), np.array([4.0, 1.0, 8.0]), np.array([0.0, 0.0, 1.0]), 2.0, cone=False
        )
    else:
        solid = PrismCollider.build(
            "b",
            np.array([[0, 0, 0], [5, 0, 0], [5, 2, 0], [0, 2, 0.0]]),
            np.array([0, 0, 1.0]),
            np.array([1.0, 0.5, 6.0]),
        )
    keepout = plan_shadow(solid, z_lo, z_lo + band, clearance)
    rng = np.random.default_rng(seed)
    c = solid.center_enu_m
    pts = np.column_stack(
        [
            c[:2] + rng.uniform(-1.0, 1.0, (4000, 2)) * (solid.radius_m + clearance),
            rng.uniform(z_lo, z_lo + band, 4000),
        ]
    )
    near = solid.distance(pts) < clearance
    if keepout is None:
        assert not near.any()
        return
    assert _signed_area(keepout) > 0.0
    assert np.all(polygon_sdf_2d(pts[near, :2], keepout) <= 1e-9)


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**16), clearance=st.floats(0.2, 4.0), n=st.integers(1, 30))
def test_a_support_polygon_holds_the_offset_and_its_boundary_keeps_the_clearance(seed, clearance, n) -> None:
    points = np.random.default_rng(seed).uniform(-10.0, 10.0, (n, 2))
    poly = support_polygon(points, clearance)
    assert 3 <= len(poly) <= SUPPORT_DIRECTIONS and _signed_area(poly) > 0.0
    assert len(convex_hull_2d(poly)) == len(poly)
    spacing = np.linalg.norm(poly - np.roll(poly, 1, axis=0), axis=1)
    assert spacing.min() >= 2.0 * clearance * math.tan(math.pi / SUPPORT_DIRECTIONS) * (1.0 - 1e-9)
    t = np.linspace(0.0, 1.0, 40)[:, None]
    nxt = np.roll(poly, -1, axis=0)
    boundary = (poly[:, None, :] + t[None] * (nxt - poly)[:, None, :]).reshape(-1, 2)
    to_points = np.linalg.norm(boundary[:, None, :] - points[None], axis=2).min(axis=1)
    hull = convex_hull_2d(points)
    nearest = polygon_sdf_2d(boundary, hull) if len(hull) >= 3 else to_points
    assert nearest.min() >= clearance * (1.0 - 1e-9)
    near = points[0] + clearance * 0.999 * np.column_stack([np.cos(t[:, 0] * 6.3), np.sin(t[:, 0] * 6.3)])
    assert np.all(polygon_sdf_2d(near, poly) <= 0.0)


def test_an_end_inside_a_keepout_leaves_it_across_the_nearest_edge_and_far_enough() -> None:
    """The end (2, 4.3) lies 0.2 m inside the top edge of the keep-out [0, 4] x [0, 4.5]: the route's last
    corner is straight out across that edge, 2 m from the end (``exit_m``), not just over the edge."""
    keepout = np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.5], [0.0, 4.5]])
    route = route_around(np.array([-3.0, 2.0]), np.array([2.0, 4.3]), [keepout], exit_m=2.0)
    assert route is not None
    assert_allclose(route[-1], [2.0, 6.3])
    assert not segments_cross_convex(np.vstack([[-3.0, 2.0], route[:-1]]), route, keepout, 1e-6).any()
    short = route_around(np.array([-3.0, 2.0]), np.array([2.0, 4.3]), [keepout])
    assert short is not None and short[-1][1] == pytest.approx(4.5)
