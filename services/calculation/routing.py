"""Plan-view routes round fenced no-fly footprints and blocking solids: shortest paths among convex
keep-outs.

A fenced no-fly volume is a column the vehicle must keep out of at every height (see
:class:`~services.calculation.colliders.ColumnCollider`), so going over it is no detour: a leg that
crosses one is routed around it in plan view. Each footprint's convex hull is grown by the required
clearance (:func:`inflate_convex`: a convex polygon circumscribing the hull's offset, so every point of
its boundary is at least the clearance from the footprint) and the route is the shortest path from the
leg's start to its end through the corners of these keep-out polygons (a visibility graph: the shortest
path among convex obstacles bends only at their corners). The caller gives the route its heights and
checks it in 3-D against the whole scene.

A solid obstacle that blocks a leg is routed round the same way, by the keep-out of its plan-view
shadow over the leg's heights (:func:`plan_shadow`, a :func:`support_polygon` with few, well spaced
corners, since each corner becomes a via waypoint).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from services.calculation.colliders import Collider

__all__ = [
    "SUPPORT_DIRECTIONS",
    "convex_hull_2d",
    "inflate_convex",
    "plan_shadow",
    "route_around",
    "segments_cross_convex",
    "support_polygon",
]

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def convex_hull_2d(points_m: FloatArray) -> FloatArray:
    """Convex hull of ``(N, 2)`` points, counter-clockwise, no repeated or collinear vertices
    (Andrew's monotone chain); shape ``(M, 2)``."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points_m, float)})
    if len(pts) < 3:
        return np.array(pts, float).reshape(-1, 2)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1], float)


def inflate_convex(hull_m: FloatArray, clearance_m: float, max_turn_rad: float = math.pi / 8) -> FloatArray:
    """A convex polygon containing every point within ``clearance_m`` of a convex polygon.

    The offset of a convex polygon is its edges pushed out by ``clearance_m`` joined by circular arcs
    round the corners; each arc is replaced by the tangents to it at steps of at most ``max_turn_rad``,
    whose intersections lie ``clearance_m / cos(step / 2)`` from the corner. The result circumscribes the
    offset: its boundary is nowhere nearer the polygon than ``clearance_m``.

    Parameters
    ----------
    hull_m : (M, 2) counter-clockwise convex polygon (m), M >= 3.
    clearance_m : offset (m, > 0).
    max_turn_rad : largest angle between consecutive tangents of an arc.

    Returns
    -------
    (K, 2) counter-clockwise convex polygon (m).
    """
    hull = np.asarray(hull_m, float)
    edges = np.roll(hull, -1, axis=0) - hull
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    out: list[FloatArray] = []
    for i in range(len(hull)):
        a_in = math.atan2(normals[i - 1, 1], normals[i - 1, 0])  # normal of the edge arriving at i
        a_out = math.atan2(normals[i, 1], normals[i, 0])
        turn = (a_out - a_in) % (2.0 * math.pi)  # the exterior angle, in (0, pi) on a convex polygon
        steps = max(1, math.ceil(turn / max_turn_rad - 1e-12))
        delta = turn / steps
        angles = a_in + delta * (np.arange(steps) + 0.5)
        reach = clearance_m / math.cos(0.5 * delta)
        out.append(hull[i] + reach * np.column_stack([np.cos(angles), np.sin(angles)]))
    return np.vstack(out)


def _halfplanes(polygon_m: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Outward unit normals ``(K, 2)`` and offsets ``(K,)`` of a counter-clockwise convex polygon
    (inside: ``normal . x < offset``)."""
    edges = np.roll(polygon_m, -1, axis=0) - polygon_m
    normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    return normals, np.einsum("ij,ij->i", normals, polygon_m)


def segments_cross_convex(
    starts_m: FloatArray, ends_m: FloatArray, polygon_m: FloatArray, tolerance_m: float = 1e-6
) -> BoolArray:
    """Whether each of the ``(S, 2)`` segments passes through the interior of a counter-clockwise convex
    polygon (deeper than ``tolerance_m``: running along an edge or touching a corner is not crossing).

    Cyrus-Beck clipping of each segment ``a + t (b - a)``, ``t`` in ``[0, 1]``, against the polygon
    shrunk by ``tolerance_m``.
    """
    normals, offsets = _halfplanes(polygon_m)
    a = np.asarray(starts_m, float)
    d = np.asarray(ends_m, float) - a
    room = offsets[None, :] - tolerance_m - a @ normals.T  # (S, K): > 0 where a is inside the half-plane
    rate = d @ normals.T  # (S, K)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = room / rate
    t_lo = np.where(rate < 0.0, ratio, -np.inf).max(axis=1)
    t_hi = np.where(rate > 0.0, ratio, np.inf).min(axis=1)
    parallel_out = np.any((rate == 0.0) & (room <= 0.0), axis=1)
    return (np.minimum(t_hi, 1.0) > np.maximum(t_lo, 0.0)) & ~parallel_out


def _inside(points_m: FloatArray, polygon_m: FloatArray, tolerance_m: float) -> BoolArray:
    normals, offsets = _halfplanes(polygon_m)
    return np.all(points_m @ normals.T < offsets[None, :] - tolerance_m, axis=1)


def _leave(
    point_m: FloatArray, polygons: Sequence[FloatArray], tolerance_m: float, exit_m: float
) -> FloatArray | None:
    """``point_m`` moved out of every keep-out that holds it, each time straight across the nearest
    edge (for a convex polygon the nearest boundary point of an inside point is the foot on its
    nearest edge line), and on to at least ``exit_m`` from where it was; ``None`` when it cannot get
    out."""
    p = point_m.copy()
    for _ in range(len(polygons) + 2):
        holding = [q for q in polygons if _inside(p[None, :], q, -tolerance_m)[0]]
        if not holding:
            moved = float(np.linalg.norm(p - point_m))
            if 0.0 < moved < exit_m:
                p = point_m + (p - point_m) * (exit_m / moved)
                continue  # farther out it may have entered another keep-out
            return p
        normals, offsets = _halfplanes(holding[0])
        room = offsets - normals @ p
        k = int(np.argmin(room))
        p = p + (room[k] + 10.0 * tolerance_m) * normals[k]
    return None


def route_around(
    start_m: FloatArray, end_m: FloatArray, keepouts_m: Sequence[FloatArray], exit_m: float = 0.0
) -> FloatArray | None:
    """Shortest plan-view path from ``start_m`` to ``end_m`` outside the convex keep-out polygons.

    Parameters
    ----------
    start_m, end_m : (2,) east, north (m).
    keepouts_m : counter-clockwise convex polygons ``(K_i, 2)`` (m), such as :func:`inflate_convex`
        gives; they may overlap. An end that lies inside one (it may be nearer an obstacle than the
        keep-out's clearance but still far enough for the caller) first leaves it straight across the
        nearest edge, to at least ``exit_m`` (m) away: that exit point is the route's first (or last)
        corner.

    Returns
    -------
    (V, 2) the corners the path turns at, in order, without its ends (``V = 0``: the straight segment is
    clear), or ``None`` when no path exists.
    """
    start = np.asarray(start_m, float)[:2]
    end = np.asarray(end_m, float)[:2]
    polys = [np.asarray(k, float) for k in keepouts_m]
    scale = max(
        [1.0, float(np.abs(start).max()), float(np.abs(end).max()), *(float(np.abs(p).max()) for p in polys)]
    )
    tol = 1e-9 * scale
    first, last = _leave(start, polys, tol, exit_m), _leave(end, polys, tol, exit_m)
    if first is None or last is None:
        return None
    lead = [] if np.array_equal(first, start) else [first]
    tail = [] if np.array_equal(last, end) else [last]
    corners = np.vstack(polys) if polys else np.zeros((0, 2))
    if len(corners):  # a corner inside another keep-out is no place to turn
        keep = np.ones(len(corners), dtype=bool)
        for p in polys:
            keep &= ~_inside(corners, p, tol)
        corners = corners[keep]
    nodes = np.vstack([first, last, corners])
    n = len(nodes)
    i, j = np.triu_indices(n, k=1)
    clear = np.ones(len(i), dtype=bool)
    for p in polys:
        clear &= ~segments_cross_convex(nodes[i], nodes[j], p, tol)
    if clear[0]:  # the pair (0, 1): first -> last
        return np.array([*lead, *tail], float).reshape(-1, 2)
    weight = np.full((n, n), np.inf)
    lengths = np.linalg.norm(nodes[j] - nodes[i], axis=1)
    weight[i[clear], j[clear]] = lengths[clear]
    weight[j[clear], i[clear]] = lengths[clear]
    # Dijkstra on a dense graph (a few corners per keep-out)
    dist = np.full(n, np.inf)
    prev = np.full(n, -1, dtype=np.intp)
    done = np.zeros(n, dtype=bool)
    dist[0] = 0.0
    for _ in range(n):
        k = int(np.argmin(np.where(done, np.inf, dist)))
        if done[k] or not np.isfinite(dist[k]):
            break
        done[k] = True
        if k == 1:
            break
        relaxed = dist[k] + weight[k]
        better = relaxed < dist
        dist[better] = relaxed[better]
        prev[better] = k
    if not np.isfinite(dist[1]):
        return None
    path: list[int] = []
    k = int(prev[1])
    while k > 0:
        path.append(k)
        k = int(prev[k])
    return np.array([*lead, *nodes[path[::-1]], *tail], float).reshape(-1, 2)


def _field_below(
    collider: Collider, grid: FloatArray, heights: FloatArray, limit: float
) -> NDArray[np.bool_]:
    """Which plan-view nodes ``(N, 2)`` have the field below ``limit`` at one of the ``heights`` (one
    field call for all)."""
    pts = np.column_stack([np.tile(grid, (len(heights), 1)), np.repeat(heights, len(grid))])
    return np.asarray((collider.distance(pts) < limit).reshape(len(heights), -1).any(axis=0), dtype=bool)


def _levels(lo: float, hi: float, spacing: float) -> tuple[FloatArray, float]:
    """Heights from ``lo`` to ``hi`` at most ``spacing`` apart (2 to 12 of them) and their step."""
    count = max(2, min(12, math.ceil((hi - lo) / spacing) + 1))
    return np.linspace(lo, hi, count), (hi - lo) / (count - 1)


def plan_shadow(
    collider: Collider, z_lo_m: float, z_hi_m: float, clearance_m: float, cells: int = 32
) -> FloatArray | None:
    """A convex plan-view keep-out holding every point between heights ``z_lo_m`` and ``z_hi_m`` that is
    nearer than ``clearance_m`` to ``collider``, or ``None`` when no such point exists.

    The distance field is sampled on a square grid of spacing ``s`` at heights ``h`` apart; a field of
    slope at most 1 (exact or a lower bound, as every collider's is) is below ``clearance_m`` only
    within ``delta = sqrt(s^2 / 2 + h^2 / 4)`` of a node where it is below ``clearance_m + delta``, and
    within ``s / sqrt(2)`` of that node in plan view. A coarse grid over the bounding sphere finds the
    region, a finer one (``cells`` across it, at least 0.1 m) resolves it; the keep-out is the
    :func:`support_polygon` of the fine nodes so marked, ``s / sqrt(2)`` beyond them. Only for a
    collider with a bounding sphere (not a column, which is its own footprint).

    Returns
    -------
    (K, 2) counter-clockwise convex polygon (m), or ``None``.
    """
    c = collider.center_enu_m
    reach = collider.radius_m + clearance_m
    lo, hi = max(z_lo_m, float(c[2]) - reach), min(z_hi_m, float(c[2]) + reach)
    if lo > hi:
        return None
    found: tuple[FloatArray, FloatArray] = (c[:2] - reach, c[:2] + reach)
    spacing = 0.0
    marked = np.zeros(0, dtype=bool)
    grid = np.zeros((0, 2))
    for divisions in (12, cells):  # coarse over the sphere, then fine over what it found
        box_lo, box_hi = found
        spacing = max(float((box_hi - box_lo).max()) / divisions, 0.1)
        axes = [np.arange(box_lo[k], box_hi[k] + 0.5 * spacing, spacing) for k in (0, 1)]
        gx, gy = np.meshgrid(*axes, indexing="ij")
        grid = np.column_stack([gx.ravel(), gy.ravel()])
        heights, step = _levels(lo, hi, spacing)
        delta = math.sqrt(0.5 * spacing**2 + 0.25 * step**2)
        marked = _field_below(collider, grid, heights, clearance_m + delta)
        if not marked.any():
            return None
        # every point of the region is within spacing / sqrt(2) of a marked node
        found = (grid[marked].min(axis=0) - spacing, grid[marked].max(axis=0) + spacing)
    return support_polygon(grid[marked], spacing / math.sqrt(2.0) + 1e-9)


SUPPORT_DIRECTIONS = 8
"""Directions of the edges of a :func:`support_polygon` (every 45 deg: corners at most 8 % beyond the
clearance, and few, well apart, via waypoints round a small obstacle)."""


def support_polygon(
    points_m: FloatArray, clearance_m: float, directions: int = SUPPORT_DIRECTIONS
) -> FloatArray:
    """The convex polygon ``u_j . x <= max_p (u_j . p) + clearance_m`` over ``directions`` evenly spaced
    unit vectors ``u_j``: it holds every point within ``clearance_m`` of the ``(N, 2)`` points' hull, and
    each point of its boundary lies on one of those lines, so at least ``clearance_m`` from the hull.
    Its corners are few and at least ``2 clearance_m tan(pi / directions)`` apart (fit for via
    waypoints), unlike those of a fine hull's offset. Counter-clockwise, coincident corners merged."""
    angles = 2.0 * np.pi * np.arange(directions) / directions
    u = np.column_stack([np.cos(angles), np.sin(angles)])
    h = (np.asarray(points_m, float) @ u.T).max(axis=0) + clearance_m
    # corner j: where the lines of u_j and u_(j+1) meet
    nxt_u, nxt_h = np.roll(u, -1, axis=0), np.roll(h, -1)
    det = u[:, 0] * nxt_u[:, 1] - u[:, 1] * nxt_u[:, 0]
    corners = np.column_stack(
        [(h * nxt_u[:, 1] - nxt_h * u[:, 1]) / det, (u[:, 0] * nxt_h - nxt_u[:, 0] * h) / det]
    )
    # a line that only touches the others' corner leaves a zero-length edge: drop repeats
    scale = max(1.0, float(np.abs(corners).max()))
    keep = np.linalg.norm(corners - np.roll(corners, 1, axis=0), axis=1) > 1e-9 * scale
    return corners[keep]
