"""Visibility and safety tests of candidate waypoints and legs against every shape and obstacle.

Each test is a named predicate with a stable reason code (:data:`shared.messages.plan.REASON_CODES`):

* ``below_min_height`` -- waypoint below the vehicle's minimum height above take-off;
* ``tilt_out_of_range`` -- the gimbal cannot reach the tilt;
* ``self_occluded`` -- the sensor looks up (tilt above ``max_upward_tilt_deg``) at a surface from below,
  with the airframe in its own line of sight;
* ``inside_solid`` / ``too_close`` -- waypoint inside a solid or nearer than the safety margin; a fenced
  no-fly volume counts as its whole column (:class:`~services.calculation.colliders.ColumnCollider`):
  a waypoint over or under its footprint, at any height, is inside it, because the vehicle's geofence
  excludes the footprint at every height;
* ``below_min_standoff`` -- waypoint nearer its own shape than the inspection's minimum standoff;
* ``occluded`` -- the line of sight to the sampling point meets another shape or obstacle (within
  :data:`LOS_CLEARANCE_M`); here a no-fly volume is what stands there, its footprint between floor
  and ceiling, since a column of airspace hides nothing above its roof;
* ``leg_collision`` -- a leg passes through a solid or nearer than the safety margin.

Segments are tested by sphere tracing the colliders' distance fields (exact or lower bounds), stepping
``max(d - threshold, threshold / 4)``: a clearance below the threshold is found to within a quarter of
it; a trace still undecided after :data:`MAX_STEPS` steps counts as blocked (never optimistic).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.calculation.colliders import Collider, ColumnCollider

__all__ = [
    "LOS_CLEARANCE_M",
    "MAX_STEPS",
    "WaypointChecks",
    "check_waypoints",
    "nearest_clearance",
    "trace_segments",
]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]
LOS_CLEARANCE_M = 0.01
MAX_STEPS = 400


def trace_segments(
    starts: FloatArray,
    ends: FloatArray,
    colliders: Sequence[Collider],
    threshold_m: float,
    skip: IntArray | None = None,
) -> IntArray:
    """Index of a collider each segment comes within ``threshold_m`` of (``-1`` when clear).

    Parameters
    ----------
    starts, ends : (M, 3) segment ends (m).
    colliders : the scene.
    threshold_m : clearance required (m, > 0).
    skip : (M,) collider index to ignore per segment (``-1`` for none).

    Returns
    -------
    (M,) int array.
    """
    m = len(starts)
    hit = np.full(m, -1, dtype=np.intp)
    if m == 0:
        return hit
    skip = np.full(m, -1, dtype=np.intp) if skip is None else skip
    vec = ends - starts
    length = np.linalg.norm(vec, axis=1)
    direction = vec / np.where(length > 0, length, 1.0)[:, None]
    min_step = 0.25 * threshold_m
    near_all = _near_segments(colliders, starts, ends, threshold_m)
    for k, col in enumerate(colliders):
        idx = np.flatnonzero(near_all[k] & (skip != k) & (hit < 0))
        if len(idx) == 0:
            continue
        t = np.zeros(len(idx))
        active = np.ones(len(idx), dtype=bool)
        blocked = np.zeros(len(idx), dtype=bool)
        for _ in range(MAX_STEPS):
            act = np.flatnonzero(active)
            if len(act) == 0:
                break
            p = starts[idx[act]] + t[act, None] * direction[idx[act]]
            d = col.distance(p)
            close = d < threshold_m
            blocked[act[close]] = True
            active[act[close]] = False
            go = act[~close]
            t[go] += np.maximum(d[~close] - threshold_m, min_step)
            done = t[go] >= length[idx[go]]
            active[go[done]] = False
            # the end point itself (the sphere step may jump past it)
            if np.any(done):
                ends_d = col.distance(ends[idx[go[done]]])
                blocked[go[done][ends_d < threshold_m]] = True
        blocked |= active  # undecided: blocked
        hit[idx[blocked]] = k
    return hit


def _near_segments(
    colliders: Sequence[Collider], starts: FloatArray, ends: FloatArray, threshold_m: float
) -> NDArray[np.bool_]:
    """(K, M) which segments may pass within ``threshold_m`` of each collider
    (:meth:`Collider.near_segments`): the bounding spheres in one array operation (in blocks of
    colliders), the others' own tests (the plan-view bounds of columns) one by one."""
    out = np.zeros((len(colliders), len(starts)), dtype=bool)
    spheres: list[int] = []
    for k, c in enumerate(colliders):
        if type(c).near_segments is Collider.near_segments:
            spheres.append(k)
        else:
            out[k] = c.near_segments(starts, ends, threshold_m)
    ab = ends - starts
    denom = np.einsum("ij,ij->i", ab, ab)
    denom = np.where(denom > 0.0, denom, 1.0)
    block = max(1, 500_000 // max(len(starts), 1))
    for first in range(0, len(spheres), block):
        ks = spheres[first : first + block]
        centres = np.array([colliders[k].center_enu_m for k in ks])  # (B, 3)
        radii = np.array([colliders[k].radius_m for k in ks])
        rel = centres[:, None, :] - starts[None, :, :]  # (B, M, 3)
        t = np.clip(np.einsum("bmi,mi->bm", rel, ab) / denom, 0.0, 1.0)
        gap = rel - t[:, :, None] * ab[None, :, :]
        out[ks] = np.einsum("bmi,bmi->bm", gap, gap) <= (radii + threshold_m)[:, None] ** 2
    return out


def nearest_clearance(
    points: FloatArray, colliders: Sequence[Collider], margin_m: float
) -> tuple[FloatArray, IntArray]:
    """Smallest distance (m, negative inside a solid) from each point to any collider within
    ``margin_m`` of its bounding sphere (``+inf`` when none is), and that collider's index."""
    best = np.full(len(points), np.inf)
    which = np.full(len(points), -1, dtype=np.intp)
    for k, col in enumerate(colliders):
        near = col.near_points(points, margin_m)
        if not near.any():
            continue
        d = col.distance(points[near])
        better = d < best[near]
        sel = np.flatnonzero(near)[better]
        best[sel] = d[better]
        which[sel] = k
    return best, which


@dataclass(frozen=True, eq=False)
class WaypointChecks:
    """Inputs of :func:`check_waypoints` for N candidate waypoints (arrays of length N).

    Attributes
    ----------
    positions_enu_m, samples_enu_m : (N, 3) waypoints and their sampling points.
    normals_enu : (N, 3) sample normals (NaN rows where undefined).
    tilt_deg : (N,) camera tilt.
    own : (N,) index of the inspected shape's collider.
    own_convex : (N,) whether that shape is convex (its own line-of-sight test is then skipped).
    min_standoff_m : (N,) the inspection's minimum standoff.
    tilt_min_deg, tilt_max_deg : (N,) the sensor's gimbal range.
    """

    positions_enu_m: FloatArray
    samples_enu_m: FloatArray
    normals_enu: FloatArray
    tilt_deg: FloatArray
    own: IntArray
    own_convex: NDArray[np.bool_]
    min_standoff_m: FloatArray
    tilt_min_deg: FloatArray
    tilt_max_deg: FloatArray


def check_waypoints(
    checks: WaypointChecks,
    colliders: Sequence[Collider],
    *,
    safety_margin_m: float,
    min_height_m: float,
    max_upward_tilt_deg: float,
    sight_colliders: Sequence[Collider] | None = None,
) -> list[list[tuple[str, str, str | None]]]:
    """Run every waypoint predicate; per waypoint a list of ``(code, detail, collider id)`` (empty = ok).

    ``colliders`` is where the vehicle may not be (fenced no-fly volumes as columns);
    ``sight_colliders``, index for index the same scene, is what blocks a line of sight (no-fly volumes
    between floor and ceiling); by default the same list.
    """
    c = checks
    sight = colliders if sight_colliders is None else sight_colliders
    n = len(c.positions_enu_m)
    reasons: list[list[tuple[str, str, str | None]]] = [[] for _ in range(n)]

    def add(mask: NDArray[np.bool_], code: str, detail: object, who: IntArray | None = None) -> None:
        for k in np.flatnonzero(mask):
            text = detail(k) if callable(detail) else str(detail)
            reasons[k].append((code, text, colliders[who[k]].id if who is not None and who[k] >= 0 else None))

    z = c.positions_enu_m[:, 2]
    add(
        z < min_height_m,
        "below_min_height",
        lambda k: (
            f"waypoint at {z[k]:.2f} m is below the minimum height of {min_height_m:g} m above take-off"
        ),
    )
    out = (c.tilt_deg < c.tilt_min_deg - 1e-9) | (c.tilt_deg > c.tilt_max_deg + 1e-9)
    add(
        out,
        "tilt_out_of_range",
        lambda k: (
            f"tilt {c.tilt_deg[k]:.1f} deg is outside the gimbal range"
            f" [{c.tilt_min_deg[k]:g}, {c.tilt_max_deg[k]:g}] deg"
        ),
    )
    add(
        c.tilt_deg > max_upward_tilt_deg + 1e-9,
        "self_occluded",
        lambda k: (
            f"the sensor looks up at {c.tilt_deg[k]:.1f} deg from below the surface: the airframe is in"
            f" its line of sight (limit {max_upward_tilt_deg:g} deg)"
        ),
    )

    # clearance to every collider; the own shape is judged against the minimum standoff
    own_d = np.full(n, np.inf)
    for k in np.unique(c.own):
        sel = c.own == k
        own_d[sel] = colliders[k].distance(c.positions_enu_m[sel])
    add(
        own_d < c.min_standoff_m - 1e-3,
        "below_min_standoff",
        lambda k: (
            f"waypoint is {own_d[k]:.2f} m from its own shape, below the minimum standoff"
            f" {c.min_standoff_m[k]:g} m"
        ),
        c.own,
    )
    best, which = nearest_clearance(c.positions_enu_m, colliders, safety_margin_m)
    inside = best < 0.0

    def fenced(k: int) -> bool:
        return isinstance(colliders[int(which[k])], ColumnCollider)

    add(
        inside,
        "inside_solid",
        lambda k: (
            f"waypoint lies over the footprint of no-fly volume {colliders[int(which[k])].id}, which the"
            " geofence excludes at every height"
            if fenced(k)
            else "waypoint lies inside a solid"
        ),
        which,
    )
    add(
        ~inside & (best < safety_margin_m),
        "too_close",
        lambda k: (
            f"waypoint is {best[k]:.2f} m beside the footprint of no-fly volume {colliders[int(which[k])].id}"
            f" (fenced at every height), below the safety margin {safety_margin_m:g} m"
            if fenced(k)
            else f"waypoint is {best[k]:.2f} m from a solid, below the safety margin {safety_margin_m:g} m"
        ),
        which,
    )

    # line of sight: skip the own convex shape; trim the end near a non-convex own shape
    ends = c.samples_enu_m.copy()
    nonconvex = ~c.own_convex
    if nonconvex.any():
        vec = c.positions_enu_m - c.samples_enu_m
        length = np.linalg.norm(vec, axis=1)
        facing = np.abs(np.einsum("ij,ij->i", np.nan_to_num(c.normals_enu), vec)) / np.maximum(length, 1e-12)
        trim = np.minimum(0.5 * length, 0.05 / np.maximum(facing, 0.1))
        ends[nonconvex] += (vec / np.maximum(length, 1e-12)[:, None] * trim[:, None])[nonconvex]
    skip = np.where(c.own_convex, c.own, -1)
    blocked = trace_segments(c.positions_enu_m, ends, sight, LOS_CLEARANCE_M, skip)
    add(
        blocked >= 0,
        "occluded",
        lambda k: f"the line of sight to the sampling point is blocked by {sight[int(blocked[k])].id}",
        blocked,
    )
    return reasons
