"""Visit order: sweep patterns, the shortest-path optimiser against brute force, joining partial plans."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from services.calculation.ordering import join_paths, path_length, pattern_order, shortest_order


def _optimum(points: np.ndarray) -> float:
    """Shortest open path through all points, either end free (every permutation)."""
    d = np.linalg.norm(points[:, None] - points[None], axis=2)
    perms = np.array(list(itertools.permutations(range(len(points)))))
    return float(d[perms[:, :-1], perms[:, 1:]].sum(axis=1).min())


def test_the_pattern_reverses_every_other_run_and_skips_rejected_samples() -> None:
    runs = (np.array([0, 1, 2]), np.array([3, 4, 5]), np.array([6, 7]), np.array([8]))
    keep = np.ones(9, dtype=bool)
    keep[[4, 6, 7]] = False
    assert pattern_order(runs, keep).tolist() == [0, 1, 2, 5, 3, 8]  # the empty run does not flip


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 60))
def test_the_optimised_order_is_a_permutation_never_longer_than_its_start(seed: int, n: int) -> None:
    points = np.random.default_rng(seed).uniform(-50.0, 50.0, (n, 3))
    order = shortest_order(points)
    assert sorted(order.tolist()) == list(range(n))
    assert path_length(points[order]) <= path_length(points) + 1e-9


def test_the_optimiser_matches_brute_force_on_small_instances() -> None:
    """2-opt and Or-opt on 200 random instances of 4 to 8 points against every permutation: optimal on
    at least 90 % of them, never more than 10 % and on average under 1 % longer than the optimum."""
    rng = np.random.default_rng(20240611)
    excess = []
    for _ in range(200):
        points = rng.uniform(0.0, 100.0, (int(rng.integers(4, 9)), 3))
        excess.append(path_length(points[shortest_order(points)]) / _optimum(points) - 1.0)
    excess_a = np.array(excess)
    assert excess_a.min() >= -1e-12
    assert np.mean(excess_a < 1e-9) >= 0.9
    assert excess_a.max() < 0.10
    assert excess_a.mean() < 0.01


def test_a_zigzag_is_straightened() -> None:
    """Points on a line visited out of order: the optimum is the line itself (either way)."""
    x = np.array([0.0, 4.0, 1.0, 3.0, 2.0, 5.0])
    points = np.column_stack([x, np.zeros(6), np.zeros(6)])
    assert path_length(points[shortest_order(points)]) == pytest.approx(5.0)


def test_join_orients_partial_plans_to_shorten_the_connections() -> None:
    start, end = np.zeros(3), np.array([30.0, 0.0, 0.0])
    a = np.array([[20.0, 0.0, 5.0], [10.0, 0.0, 5.0]])  # flown backwards is shorter
    b = np.array([[21.0, 0.0, 5.0], [29.0, 0.0, 5.0]])
    assert join_paths(start, [b, a], end) == [(1, True), (0, False)]


def _nn_two_opt(points: np.ndarray) -> float:
    """Issue 15's yardstick, written here independently: a nearest-neighbour tour from the first point, then
    first-improvement 2-opt on the open path until no reversal shortens it."""
    d = np.linalg.norm(points[:, None] - points[None], axis=2)
    n = len(points)
    tour, left = [0], set(range(1, n))
    while left:
        nxt = min(left, key=lambda j: d[tour[-1], j])
        tour.append(nxt)
        left.remove(nxt)
    improved = True
    while improved:
        improved = False
        for i in range(n - 1):
            for j in range(i + 1, n):
                # reverse tour[i..j]: edges (i-1, i) and (j, j+1) become (i-1, j) and (i, j+1); ends are free
                before = ((d[tour[i - 1], tour[i]] if i > 0 else 0.0)
                          + (d[tour[j], tour[j + 1]] if j < n - 1 else 0.0))
                after = ((d[tour[i - 1], tour[j]] if i > 0 else 0.0)
                         + (d[tour[i], tour[j + 1]] if j < n - 1 else 0.0))
                if after < before - 1e-9:
                    tour[i:j + 1] = tour[i:j + 1][::-1]
                    improved = True
    return float(sum(d[a, b] for a, b in itertools.pairwise(tour)))


def test_never_longer_than_a_nearest_neighbour_tour_with_two_opt() -> None:
    """Issue 15's target for the visit order, on 40 random instances of 20 to 120 points in a box and on
    flattened ones (a facade): the optimiser's path is never longer than the yardstick's."""
    rng = np.random.default_rng(15)
    worse = []
    for k in range(40):
        n = int(rng.integers(20, 121))
        scale = (100.0, 100.0, 100.0) if k % 2 else (60.0, 2.0, 30.0)
        points = rng.uniform(0.0, 1.0, (n, 3)) * scale
        ours, yardstick = path_length(points[shortest_order(points)]), _nn_two_opt(points)
        if ours > yardstick + 1e-6:
            worse.append((n, ours, yardstick))
    assert worse == []
