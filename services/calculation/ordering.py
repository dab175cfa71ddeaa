"""Visit order: per-shape sweep patterns, an optional shortest-path order, and joining partial plans."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

__all__ = ["changed_controls", "join_paths", "path_length", "pattern_order", "shortest_order"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]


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


def shortest_order(points_enu_m: FloatArray, max_two_opt_passes: int = 4) -> IntArray:
    """A short open path through ``(N, 3)`` points, starting from their given order (the pattern):
    2-opt improvement, vectorised per pivot, so the result is never longer than the input order; above
    2,000 points a nearest-neighbour tour is tried instead and kept only if shorter."""
    n = len(points_enu_m)
    order = np.arange(n)
    if n <= 3:
        return order
    if n > 2000:
        visited = np.zeros(n, dtype=bool)
        nn = np.empty(n, dtype=np.intp)
        cur = 0
        for k in range(n):
            nn[k] = cur
            visited[cur] = True
            if k < n - 1:
                d = np.linalg.norm(points_enu_m - points_enu_m[cur], axis=1)
                d[visited] = np.inf
                cur = int(np.argmin(d))
        return nn if path_length(points_enu_m[nn]) < path_length(points_enu_m) else order
    for _ in range(max_two_opt_passes):
        improved = False
        for i in range(n - 2):
            p = points_enu_m[order]
            a, b = p[i], p[i + 1]
            c = p[i + 2 :]
            d_next = np.vstack([p[i + 3 :], p[-1:]])  # successor of each c (the last has none)
            old = np.linalg.norm(a - b) + np.linalg.norm(c - d_next, axis=1)
            new = np.linalg.norm(a - c, axis=1) + np.linalg.norm(b - d_next, axis=1)
            old[-1] = np.linalg.norm(a - b)  # reversing the tail: no successor
            new[-1] = np.linalg.norm(a - c[-1])
            delta = new - old
            j = int(np.argmin(delta))
            if delta[j] < -1e-9:
                order[i + 1 : i + 3 + j] = order[i + 1 : i + 3 + j][::-1]
                improved = True
        if not improved:
            break
    return order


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
