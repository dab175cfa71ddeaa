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
