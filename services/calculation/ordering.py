"""Visit order: per-shape sweep patterns, an optional shortest-path order, and joining partial plans."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["candidate_orders", "changed_controls", "join_paths", "nearest_neighbour_order", "path_length",
           "pattern_order", "routing_order", "shortest_order", "two_opt"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
_NEIGHBOURS = 10
"""Or-opt puts a run back only next to one of the nearest points of its ends (or at a path end)."""


def pattern_order(runs: Sequence[IntArray], keep: NDArray[np.bool_]) -> IntArray:
    """Boustrophedon over the sample set's runs (generators, rows, rings), skipping rejected samples.

    Runs are straight sweeps along which only one control changes (altitude along a vertical cylinder's
    generators, the level coordinate along a face row), so every other run is reversed and legs between
    runs are short.
    """
    out: list[IntArray] = []
    forward = True
    for run in runs:
        r = run[keep[run]]
        if len(r) == 0:
            continue
        out.append(r if forward else r[::-1])
        forward = not forward
    return np.concatenate(out) if out else np.zeros(0, dtype=np.intp)


def path_length(points_enu_m: FloatArray) -> float:
    """Length (m) of the open path through ``(N, 3)`` points in order."""
    return float(np.linalg.norm(np.diff(points_enu_m, axis=0), axis=1).sum())


def _two_opt_pass(points: FloatArray, order: IntArray, neighbours: IntArray) -> bool:
    """One round of 2-opt moves on an open path with free ends: reverse ``order[i : j + 1]``, for ``j``
    such that a new edge joins a point to one of its ``neighbours`` (``(N, K)`` nearest points), or the
    tail (the path's end moves). The best reversal from every ``i`` is found at once; the improving ones
    are made best first, skipping any whose edges overlap an earlier one's (their gains then add up
    exactly). Improves ``order`` in place; True if it changed."""
    n = len(order)
    p = points[order]
    pos = np.empty(n, dtype=np.intp)
    pos[order] = np.arange(n)
    i = np.arange(n - 1)
    # new edges (i - 1, j) with p[j] near p[i - 1], or (i, j + 1) with p[j + 1] near p[i]
    j = np.hstack(
        [
            pos[neighbours[order[np.maximum(i - 1, 0)]]],
            pos[neighbours[order[i]]] - 1,
            np.full((n - 1, 1), n - 1),
        ]
    )
    valid = (j > i[:, None]) & (j <= n - 1) & ~((i[:, None] == 0) & (j == n - 1))
    jj = np.clip(j, 0, n - 1)
    has_prev, has_next = (i > 0)[:, None], jj < n - 1
    prev = p[np.maximum(i - 1, 0)][:, None, :]
    nxt = p[np.minimum(jj + 1, n - 1)]
    pi = p[i][:, None, :]
    delta = np.where(has_prev, _dist(prev, p[jj]) - _dist(prev, pi), 0.0) + np.where(
        has_next, _dist(pi, nxt) - _dist(p[jj], nxt), 0.0
    )
    delta = np.where(valid, delta, np.inf)
    best = np.argmin(delta, axis=1)
    gain = delta[i, best]
    moves = np.flatnonzero(gain < -1e-9)
    if len(moves) == 0:
        return False
    used = np.zeros(n, dtype=bool)  # edges by their left position
    for k in moves[np.argsort(gain[moves])].tolist():
        lo, hi = max(k - 1, 0), int(jj[k, best[k]])
        if used[lo : hi + 1].any():
            continue
        used[lo : hi + 1] = True
        order[k : hi + 1] = order[k : hi + 1][::-1]
    return True


def _dist(a: FloatArray, b: FloatArray) -> FloatArray:
    d = a - b
    return np.sqrt(np.einsum("...i,...i->...", d, d))


def _or_opt_pass(points: FloatArray, order: IntArray, neighbours: IntArray, size: int) -> bool:
    """One round of Or-opt moves of runs of ``size`` consecutive points: each run may go back, either
    way round, into an edge at one of the ``neighbours`` (``(N, K)`` nearest points) of its ends or at
    either end of the path. The best move of every run is found at once; the improving ones are made
    best first, skipping any that touches a position an earlier one changed (their gains then add up
    exactly). Improves ``order`` in place; True if it changed."""
    n = len(order)
    if n - size < 1:
        return False
    p = points[order]
    pos = np.empty(n, dtype=np.intp)
    pos[order] = np.arange(n)
    s = np.arange(n - size + 1)  # run starts
    first, last = p[s], p[s + size - 1]
    has_prev, has_next = s > 0, s + size < n
    prev, nxt = p[np.maximum(s - 1, 0)], p[np.minimum(s + size, n - 1)]
    gain = (
        np.where(has_prev, _dist(prev, first), 0.0)
        + np.where(has_next, _dist(last, nxt), 0.0)
        - np.where(has_prev & has_next, _dist(prev, nxt), 0.0)
    )
    # candidate edges (a, a + 1) of the current path, a = -1 in front of it, a = n - 1 behind it
    q = pos[np.hstack([neighbours[order[s]], neighbours[order[s + size - 1]]])]  # (S, 2K)
    a = np.hstack([q - 1, q, np.full((len(s), 1), -1), np.full((len(s), 1), n - 1)])
    valid = (a >= -1) & (a <= n - 1) & ((a < s[:, None] - 1) | (a > s[:, None] + size - 1))
    has_x, has_y = a >= 0, a + 1 <= n - 1
    x, y = p[np.clip(a, 0, n - 1)], p[np.clip(a + 1, 0, n - 1)]
    gap = np.where(has_x & has_y, _dist(x, y), 0.0)
    fx, lx = _dist(x, first[:, None, :]), _dist(x, last[:, None, :])
    fy, ly = _dist(y, first[:, None, :]), _dist(y, last[:, None, :])
    fwd = np.where(has_x, fx, 0.0) + np.where(has_y, ly, 0.0) - gap
    rev = np.where(has_x, lx, 0.0) + np.where(has_y, fy, 0.0) - gap
    cost = np.where(valid, np.minimum(fwd, rev), np.inf)
    best = np.argmin(cost, axis=1)
    delta = cost[s, best] - gain
    moves = np.flatnonzero(delta < -1e-9)
    if len(moves) == 0:
        return False
    used = np.zeros(n + 1, dtype=bool)  # positions, with a = -1 at index n
    removed = np.zeros(n, dtype=bool)
    insert_after: dict[int, IntArray] = {}
    for k in moves[np.argsort(delta[moves])].tolist():
        start, edge = k, int(a[k, best[k]])
        touched = [*range(max(start - 1, 0), min(start + size, n - 1) + 1), edge, edge + 1]
        touched = [t if t >= 0 else n for t in touched if t <= n - 1 or t == -1]
        if used[touched].any() or edge in insert_after:
            continue
        used[touched] = True
        run = order[start : start + size]
        insert_after[edge] = run if fwd[k, best[k]] <= rev[k, best[k]] else run[::-1]
        removed[start : start + size] = True
    out: list[IntArray] = [insert_after.get(-1, order[:0])]
    for i in range(n):
        if not removed[i]:
            out.append(order[i : i + 1])
        if i in insert_after:
            out.append(insert_after[i])
    order[:] = np.concatenate(out)
    return True


def _polish(points_enu_m: FloatArray, order: IntArray, neighbours: IntArray, max_passes: int) -> IntArray:
    """Sweeps of 2-opt and Or-opt (runs of 1-3 points) on ``order`` in place until neither shortens it."""
    for _ in range(max_passes):
        changed = False
        for _ in range(50):
            if not _two_opt_pass(points_enu_m, order, neighbours):
                break
            changed = True
        for size in (1, 2, 3):
            for _ in range(20):  # each round is a few array operations
                if not _or_opt_pass(points_enu_m, order, neighbours, size):
                    break
                changed = True
        if not changed:
            break
    return order


def nearest_neighbour_order(points_enu_m: FloatArray) -> IntArray:
    """The greedy tour: from the first point, always on to the nearest point not visited yet."""
    n = len(points_enu_m)
    visited = np.zeros(n, dtype=bool)
    order = np.empty(n, dtype=np.intp)
    cur = 0
    for k in range(n):
        order[k] = cur
        visited[cur] = True
        if k < n - 1:
            d = np.linalg.norm(points_enu_m - points_enu_m[cur], axis=1)
            d[visited] = np.inf
            cur = int(np.argmin(d))
    return order


def _distances(points_enu_m: FloatArray) -> FloatArray:
    """``(N, N)`` distances between the points."""
    return np.linalg.norm(points_enu_m[:, None, :] - points_enu_m[None, :, :], axis=2)


def two_opt(points_enu_m: FloatArray, order: IntArray, distances: FloatArray | None = None) -> IntArray:
    """Plain first-improvement 2-opt on an open path (either end free), over every pair: for each start
    ``i`` the first ``j`` whose reversal of ``order[i..j]`` shortens the path is applied, and the scan goes on
    from ``j + 1``, until a whole sweep changes nothing. Each ``i``'s candidates are weighed in one array
    operation. ``distances``: the points' distance matrix, where the caller has it. Returns ``order``
    (changed in place)."""
    d = _distances(points_enu_m) if distances is None else distances
    n = len(order)
    improved = True
    while improved:
        improved = False
        for i in range(n - 1):
            j0 = i + 1
            while j0 < n:
                js = np.arange(j0, n)
                a, b, c = order[i - 1] if i > 0 else -1, order[i], order[js]
                nxt = np.where(js < n - 1, order[np.minimum(js + 1, n - 1)], -1)
                before = (d[a, b] if a >= 0 else 0.0) + np.where(nxt >= 0, d[c, np.maximum(nxt, 0)], 0.0)
                after = (d[a, c] if a >= 0 else 0.0) + np.where(nxt >= 0, d[b, np.maximum(nxt, 0)], 0.0)
                better = np.flatnonzero(after < before - 1e-9)
                if not len(better):
                    break
                j = int(js[better[0]])
                order[i:j + 1] = order[i:j + 1][::-1].copy()
                improved = True
                j0 = j + 1
    return order


ROUTING_MAX_POINTS = 200
"""Above this many points an inspection's order is not handed to OR-Tools (its local search grows faster
than the square: 0.02 s at 50 random points, 0.18 s at 150, 3.2 s at 400 on the development VM)."""


def routing_order(points_enu_m: FloatArray, distances: FloatArray | None = None) -> IntArray | None:
    """An open path through the points, either end free, by OR-Tools' routing solver: the cheapest-arc
    first solution improved by its local search to a local optimum (no time-limited metaheuristic, so the
    same points give the same order on any machine). A free end is a dummy depot at no distance from every
    point. ``distances``: the points' distance matrix, where the caller has it. None where the solver
    finds nothing."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2  # a large library, needed only here

    n = len(points_enu_m)
    mm = np.rint((_distances(points_enu_m) if distances is None else distances) * 1000.0)
    cost = np.zeros((n + 1, n + 1), dtype=np.int64)
    cost[1:, 1:] = mm.astype(np.int64)
    rows = cost.tolist()
    manager = pywrapcp.RoutingIndexManager(n + 1, 1, 0)
    routing = pywrapcp.RoutingModel(manager)

    routing.SetArcCostEvaluatorOfAllVehicles(routing.RegisterTransitMatrix(rows))  # costs in C++, no callback
    search = pywrapcp.DefaultRoutingSearchParameters()
    search.first_solution_strategy = routing_enums_pb2.FirstSolutionStrategy.PATH_CHEAPEST_ARC
    search.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GREEDY_DESCENT
    solution = routing.SolveWithParameters(search)
    if solution is None:
        return None
    out = []
    index = routing.Start(0)
    while not routing.IsEnd(index):
        node = manager.IndexToNode(index)
        if node:
            out.append(node - 1)
        index = solution.Value(routing.NextVar(index))
    return np.array(out, dtype=np.intp) if len(out) == n else None


def candidate_orders(points_enu_m: FloatArray, max_passes: int = 6) -> list[IntArray]:
    """Short open paths through ``(N, 3)`` points, either end free, shortest first, each polished by sweeps
    of 2-opt (reverse a stretch) and Or-opt (move a run of up to three points, either way round, next to
    one of the :data:`_NEIGHBOURS` nearest points of its ends) until neither shortens it or after
    ``max_passes``: from the given order (the pattern); from the nearest-neighbour tour after plain 2-opt
    (:func:`two_opt`: issue 15's yardstick); and from OR-Tools' routing solution (:func:`routing_order`,
    up to ROUTING_MAX_POINTS points). Orders found twice are listed once; among equal lengths the given
    order comes first. Above 2,000 points: the given order and the nearest-neighbour tour only."""
    n = len(points_enu_m)
    order = np.arange(n)
    if n <= 2:
        return [order]
    if n > 2000:
        tours = [order, nearest_neighbour_order(points_enu_m)]
    else:
        k = min(n - 1, _NEIGHBOURS)
        d = _distances(points_enu_m)
        apart = d + np.diag(np.full(n, np.inf))  # no point is its own neighbour
        neighbours = np.argpartition(apart, k - 1, axis=1)[:, :k]
        starts = [order, two_opt(points_enu_m, nearest_neighbour_order(points_enu_m), d)]
        if n <= ROUTING_MAX_POINTS:
            solved = routing_order(points_enu_m, d)
            if solved is not None:
                starts.append(solved)
        tours = [_polish(points_enu_m, start.copy(), neighbours, max_passes) for start in starts]
    out: list[IntArray] = []
    for tour in sorted(tours, key=lambda t: path_length(points_enu_m[t])):  # stable: the pattern first
        if not any(np.array_equal(tour, seen) or np.array_equal(tour[::-1], seen) for seen in out):
            out.append(tour)
    return out


def shortest_order(points_enu_m: FloatArray, max_passes: int = 6) -> IntArray:
    """The shortest of :func:`candidate_orders`: never longer than the given order (the pattern) nor than a
    nearest-neighbour tour with 2-opt of the same points.

    The path ignores obstacles: the planner weighs the candidates once each is made collision-free (see
    :func:`services.calculation.planner.plan_mission`).
    """
    return candidate_orders(points_enu_m, max_passes)[0]


def join_paths(
    start_enu_m: FloatArray, paths: Sequence[FloatArray], end_enu_m: FloatArray
) -> list[tuple[int, bool]]:
    """Order and orient partial plans (each an ``(N_i, 3)`` waypoint path) to shorten the connecting legs.

    Greedy nearest end from ``start_enu_m``, then block reversals (2-opt over paths, flipping each
    reversed path) while the total of the connecting legs, including those to ``end_enu_m``, drops.

    Returns
    -------
    list of ``(path index, reversed)`` in visit order.
    """
    k = len(paths)
    if k == 0:
        return []
    heads = np.array([p[0] for p in paths])
    tails = np.array([p[-1] for p in paths])
    remaining = set(range(k))
    seq: list[tuple[int, bool]] = []
    cur = start_enu_m
    while remaining:
        idx = np.array(sorted(remaining))
        dh = np.linalg.norm(heads[idx] - cur, axis=1)
        dt = np.linalg.norm(tails[idx] - cur, axis=1)
        j = int(np.argmin(np.minimum(dh, dt)))
        rev = bool(dt[j] < dh[j])
        seq.append((int(idx[j]), rev))
        remaining.remove(int(idx[j]))
        cur = heads[idx[j]] if rev else tails[idx[j]]

    head_t = [tuple(map(float, h)) for h in heads]
    tail_t = [tuple(map(float, t)) for t in tails]
    start_t, end_t = tuple(map(float, start_enu_m)), tuple(map(float, end_enu_m))

    def cost(s: list[tuple[int, bool]]) -> float:
        total, cur = 0.0, start_t
        for i, rev in s:
            first, last = (tail_t[i], head_t[i]) if rev else (head_t[i], tail_t[i])
            total += math.dist(first, cur)
            cur = last
        return total + math.dist(end_t, cur)

    best = cost(seq)
    for _ in range(20):
        improved = False
        for i in range(k):
            for j in range(i, k):
                cand = seq[:i] + [(p, not r) for p, r in reversed(seq[i : j + 1])] + seq[j + 1 :]
                c = cost(cand)
                if c < best - 1e-9:
                    seq, best, improved = cand, c, True
        if not improved or k > 60:
            break
    return seq


def changed_controls(
    a_enu_m: FloatArray,
    b_enu_m: FloatArray,
    yaw_a_deg: float,
    yaw_b_deg: float,
    tilt_a_deg: float,
    tilt_b_deg: float,
) -> tuple[str, ...]:
    """Controls a leg changes: position axes moved more than 1 cm, yaw or tilt changed over 0.01 deg."""
    out = [
        name for name, d in zip(("east", "north", "up"), np.abs(b_enu_m - a_enu_m), strict=True) if d > 0.01
    ]
    if abs((yaw_b_deg - yaw_a_deg + 180.0) % 360.0 - 180.0) > 0.01:
        out.append("yaw")
    if abs(tilt_b_deg - tilt_a_deg) > 0.01:
        out.append("tilt")
    return tuple(out)
