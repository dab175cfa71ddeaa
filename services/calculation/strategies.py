"""Waypoint strategies: normal illumination, constant tilt and yaw, constant tilt with normal yaw.

Angles: compass yaw (deg clockwise from north), tilt above the horizontal (deg); the line of sight
``l`` runs from the waypoint to its sampling point and ``u = -l`` from the sample to the waypoint, as
the paper's ``u = (-cos(yaw) cos(tilt), -sin(yaw) cos(tilt), -sin(tilt))`` with its ENU yaw.

Constant-tilt standoff (paper equations 6-7). The paper steps one metre along ``u``, measures the gain
in axis distance ``R_1m - R`` and scales linearly, which is exact only when the axis distance grows
linearly along the ray (never, for a curved wall). Here the waypoint is ``s + lambda u`` with ``lambda``
solved exactly so the waypoint is ``d_med`` from the sampled element:

* point: ``lambda = d_med``;
* curve (lines, edges, rims, cables): distance to the local tangent line, ``lambda = d_med / |u x t|``;
* plane face: ``lambda = d_med / (u . n)``;
* cylinder wall: axis distance ``R + d_med``: the positive root of
  ``|p_perp + lambda u_perp|^2 = (R + d_med)^2``;
* cone wall: distance ``d_med`` to the lateral surface (the generator line in the waypoint's meridian
  half-plane), by vectorised bisection;
* oblique cylinder or cone wall (base planes not perpendicular to the axis, beyond the paper): distance
  ``d_med`` to the real surface (an elliptic cylinder or cone, nearest points of
  :class:`~services.calculation.geometry.ConicalQuadric`), by Newton's method on ``lambda``. The
  distance to the convex solid is convex along the ray, and the surface lies beyond the sample's
  tangent plane, so the start ``lambda_0 = d_med / (u . n)`` is at or beyond the root and the iterates
  decrease to it monotonically; the slope is ``u`` dotted with the unit vector from the nearest point.

Where the ray enters the surface (``u . n <= 0``; the paper's "negative ``R_1m - R``") or runs along the
element, there is no waypoint and the sample is rejected with ``no_solution``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.calculation.geometry import unit
from services.calculation.sampling import ConicalSurface, SampleSet
from shared.geodesy import direction_enu_to_yaw_tilt_deg, yaw_tilt_deg_to_direction_enu
from shared.messages import mission as m

__all__ = ["BAND_TOLERANCE_M", "StrategyResult", "apply_strategy", "constant_direction_standoff", "hold_band"]

FloatArray = NDArray[np.float64]
_EPS = 1e-9


@dataclass(frozen=True, eq=False)
class StrategyResult:
    """Candidate waypoints of a sample set.

    Attributes
    ----------
    positions_enu_m : (N, 3) waypoints; rows of unsolved samples are NaN.
    yaw_deg, tilt_deg : (N,) compass yaw and tilt of the line of sight (NaN where unsolved).
    failure : (N,) object array: ``None`` or ``(code, detail)`` for samples with no waypoint.
    standoff_m : (N,) distance from each waypoint to the nearest point of its sub-figure (NaN where
        unsolved), or ``None`` where the band was not held (:func:`hold_band`).
    """

    positions_enu_m: FloatArray
    yaw_deg: FloatArray
    tilt_deg: FloatArray
    failure: NDArray[np.object_]
    standoff_m: FloatArray | None = None


def _mark(failure: NDArray[np.object_], mask: NDArray[np.bool_], value: tuple[str, str]) -> None:
    for k in np.flatnonzero(mask):
        failure[k] = value


def _cone_lambda(surface: ConicalSurface, s: FloatArray, u: FloatArray, d: float) -> FloatArray:
    """Smallest ``lambda > 0`` with signed cone distance of ``s + lambda u`` equal to ``d`` (NaN if none
    within ``1e4 d``); assumes the ray leaves the surface (``u . n > 0``)."""
    n = len(s)
    lo = np.zeros(n)
    hi = np.full(n, d)
    found = np.zeros(n, dtype=bool)
    for _ in range(14):  # bracket: double until the distance exceeds d
        f = surface.signed_distance(s + hi[:, None] * u) - d
        found |= f >= 0.0
        if found.all():
            break
        hi = np.where(found, hi, 2.0 * hi)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        f = surface.signed_distance(s + mid[:, None] * u) - d
        below = f < 0.0
        lo = np.where(below, mid, lo)
        hi = np.where(below, hi, mid)
    return np.where(found, 0.5 * (lo + hi), np.nan)


_NEWTON_ITERATIONS = 60


def _oblique_lambda(
    surface: ConicalSurface, s: FloatArray, u: FloatArray, normals: FloatArray, d: float
) -> FloatArray:
    """``lambda > 0`` with ``s + lambda u`` at distance ``d`` from an oblique surface (NaN if Newton does not
    settle); assumes the ray leaves the surface (``u . n > 0``)."""
    quadric = surface.quadric
    facing = np.maximum(np.einsum("ij,ij->i", u, normals), 1e-6)
    lam = d / facing
    for _ in range(_NEWTON_ITERATIONS):
        p = s + lam[:, None] * u
        dist, near = quadric.nearest(p)
        slope = np.einsum("ij,ij->i", u, unit(p - near))
        step = (dist - d) / np.maximum(slope, 1e-12)
        lam = np.maximum(lam - step, 0.0)
        if np.all(np.abs(step) <= 1e-12 * (lam + d)):
            break
    error = np.abs(quadric.signed_distance(s + lam[:, None] * u) - d)
    return np.where(error <= 1e-9 * max(d, 1.0), lam, np.nan)


def constant_direction_standoff(
    sample_set: SampleSet, away_enu: FloatArray, standoff_m: float
) -> tuple[FloatArray, NDArray[np.object_]]:
    """Distance ``lambda`` (m) along unit ``away_enu`` ``(N, 3)`` (sample -> waypoint) that puts each
    waypoint ``standoff_m`` from its element (see module docstring); NaN and a failure where none."""
    s, u, d = sample_set.points_enu_m, away_enu, standoff_m
    n_pts = len(s)
    lam = np.full(n_pts, np.nan)
    failure = np.full(n_pts, None, dtype=object)
    normals = sample_set.normals_enu
    if normals is not None and sample_set.element != "point":
        facing = np.einsum("ij,ij->i", u, normals)
        away = facing <= 1e-6
        _mark(failure, away, ("no_solution", "the surface faces away from the requested line of sight"))
    else:
        away = np.zeros(n_pts, dtype=bool)
    element = sample_set.element
    if element == "point":
        lam[:] = d
    elif element == "curve":
        t = sample_set.tangents_enu
        assert t is not None
        perp = np.linalg.norm(np.cross(u, t), axis=1)
        along = perp < 1e-6
        _mark(failure, along & ~away, ("no_solution", "the line of sight runs along the inspected curve"))
        lam = np.where(along, np.nan, d / np.where(along, 1.0, perp))
    elif element == "plane":
        assert normals is not None
        lam = d / np.maximum(np.einsum("ij,ij->i", u, normals), 1e-6)
    elif sample_set.surface is not None and sample_set.surface.base_normal_enu is not None:
        assert normals is not None  # an oblique cylinder or cone wall
        go = ~away
        lam[go] = _oblique_lambda(sample_set.surface, s[go], u[go], normals[go], d)
        _mark(
            failure,
            np.isnan(lam) & ~away,
            ("no_solution", "the standoff is not reached along the line of sight"),
        )
    elif element == "cylinder":
        surf = sample_set.surface
        assert surf is not None
        w = surf.axis_enu
        p = s - surf.base_enu_m
        p_perp = p - (p @ w)[:, None] * w
        u_perp = u - (u @ w)[:, None] * w
        a = np.einsum("ij,ij->i", u_perp, u_perp)
        b = 2.0 * np.einsum("ij,ij->i", p_perp, u_perp)
        c = np.einsum("ij,ij->i", p_perp, p_perp) - (surf.radius_m + d) ** 2
        parallel = a < 1e-12
        _mark(
            failure, parallel & ~away, ("no_solution", "the line of sight is parallel to the cylinder axis")
        )
        disc = np.sqrt(np.maximum(b * b - 4.0 * a * c, 0.0))
        lam = np.where(parallel, np.nan, (-b + disc) / (2.0 * np.where(parallel, 1.0, a)))
    elif element == "cone":
        surf = sample_set.surface
        assert surf is not None
        lam = _cone_lambda(surf, s, u, d)
        _mark(
            failure,
            np.isnan(lam) & ~away,
            ("no_solution", "the standoff is not reached along the line of sight"),
        )
    lam = np.where(away, np.nan, lam)
    return lam, failure


def apply_strategy(
    sample_set: SampleSet, strategy: m.Strategy, standoff_m: float, band_m: tuple[float, float] | None = None
) -> StrategyResult:
    """Candidate waypoints for every sample of ``sample_set`` (vectorised).

    Parameters
    ----------
    sample_set : the samples (with normals unless the strategy is constant tilt and yaw).
    strategy : one of the mission strategies.
    standoff_m : ``d_med`` (m).
    band_m : ``(d_min, d_max)``: held against the sample set's ``distance`` field (:func:`hold_band`);
        ``None`` leaves the element solution as it is.

    Notes
    -----
    Normal illumination (paper eq. 4-5): ``w = s + d_med n``; the line of sight is ``-n``. Callers
    refuse it (and the normal-yaw strategy) beforehand where normals are undefined.
    """
    result = _element_solution(sample_set, strategy, standoff_m)
    if band_m is None or sample_set.distance is None:
        return result
    # d_med along the outward normal of a face, a cylinder or a cone wall: the sample itself is the
    # nearest point of the sub-figure (the foot of the perpendicular on a plane; on a convex surface, the
    # point whose normal passes through the waypoint), so the element solution is already exact
    exact = isinstance(strategy, m.NormalStrategy) and sample_set.element in ("plane", "cylinder", "cone")
    return hold_band(sample_set, result, standoff_m, band_m, exact=exact)


def _element_solution(sample_set: SampleSet, strategy: m.Strategy, standoff_m: float) -> StrategyResult:
    s = sample_set.points_enu_m
    n_pts = len(s)
    failure = np.full(n_pts, None, dtype=object)
    if isinstance(strategy, m.NormalStrategy):
        normals = sample_set.normals_enu
        assert normals is not None
        positions = s + standoff_m * normals
        yaw, tilt = direction_enu_to_yaw_tilt_deg(-normals, strategy.yaw_when_vertical_deg)
        return StrategyResult(positions, yaw, tilt, failure)
    if isinstance(strategy, m.ConstantTiltYawStrategy):
        yaw = np.full(n_pts, strategy.yaw_deg % 360.0)
        tilt = np.full(n_pts, float(strategy.tilt_deg))
    else:
        normals = sample_set.normals_enu
        assert normals is not None
        horizontal = -normals.copy()
        horizontal[:, 2] = 0.0
        undefined = np.linalg.norm(horizontal, axis=1) < 1e-6
        _mark(
            failure,
            undefined,
            ("yaw_undefined", "the surface normal is vertical, so a normal yaw does not exist"),
        )
        yaw, _ = direction_enu_to_yaw_tilt_deg(unit(horizontal))
        yaw = np.where(undefined, np.nan, yaw)
        tilt = np.full(n_pts, float(strategy.tilt_deg))
    los = yaw_tilt_deg_to_direction_enu(np.nan_to_num(yaw), tilt)
    lam, fail2 = constant_direction_standoff(sample_set, -los, standoff_m)
    unset = failure == None  # noqa: E711 - element-wise on an object array
    failure[unset] = fail2[unset]
    solved = np.isfinite(lam) & (failure == None)  # noqa: E711
    positions = np.where(solved[:, None], s - lam[:, None] * los, np.nan)
    yaw = np.where(solved, yaw, np.nan)
    tilt = np.where(solved, tilt, np.nan)
    return StrategyResult(positions, yaw, tilt, failure)


BAND_TOLERANCE_M = 1e-6
"""Slack on the band's ends (m): the re-solved standoff converges to within a tenth of it."""
_MARCH_STEPS = 400


def hold_band(
    sample_set: SampleSet, result: StrategyResult, standoff_m: float, band_m: tuple[float, float], *,
    exact: bool = False,
) -> StrategyResult:
    """Keep every waypoint inside the standoff band of its whole sub-figure, or reject it with a reason.

    A waypoint is inside when the nearest point of the sub-figure (``sample_set.distance``, not the
    local element) is at least ``d_min`` away and the sample it looks at is at most ``d_max`` away
    (so ``d_min <= distance <= range <= d_max``: the distance never exceeds the range). Waypoints the
    element solution puts outside are solved again on their own line of sight, yaw and tilt unchanged:
    the first point of the ray from the sample at ``d_med`` from the sub-figure (marched from the
    sample with steps ``d_med - distance``, which never pass the first root because a distance field
    is 1-Lipschitz), else, where that lies beyond ``d_max``, the band's far edge if the sub-figure is
    no nearer than ``d_min`` there; otherwise the sample is rejected with ``outside_standoff_band``.
    ``exact``: the caller knows each sample is its waypoint's nearest point of the sub-figure (the
    distance is the range; nothing is evaluated).
    """
    distance = sample_set.distance
    assert distance is not None
    d_min, d_max = band_m
    s = sample_set.points_enu_m
    positions = result.positions_enu_m.copy()
    failure = result.failure.copy()
    solved = np.isfinite(positions[:, 0])
    tol = BAND_TOLERANCE_M
    reach = np.linalg.norm(positions - s, axis=1)
    nearest = np.full(len(s), np.nan)
    nearest[solved] = reach[solved] if exact else distance(positions[solved])
    outside = solved & ((nearest < d_min - tol) | (reach > d_max + tol))
    if outside.any():
        k = np.flatnonzero(outside)
        ray = (positions[k] - s[k]) / reach[k, None]
        lam = np.zeros(len(k))
        f = np.zeros(len(k))
        active = np.ones(len(k), dtype=bool)
        for _ in range(_MARCH_STEPS):
            lam = np.where(active, lam + (standoff_m - f), lam)
            active &= lam <= d_max + tol
            if not active.any():
                break
            f[active] = distance(s[k[active]] + lam[active, None] * ray[active])
            active &= standoff_m - f > 0.1 * tol
        found = (lam <= d_max + tol) & (f >= standoff_m - tol)
        far = ~found
        if far.any():  # the band's far edge, if the sub-figure is no nearer than d_min there
            lam[far] = d_max
            f[far] = distance(s[k[far]] + d_max * ray[far])
        ok = found | (f >= d_min - tol)
        positions[k] = s[k] + lam[:, None] * ray
        nearest[k] = f
        for j in np.flatnonzero(~ok):
            failure[k[j]] = (
                "outside_standoff_band",
                f"on this line of sight the {sample_set.subfigure} is {f[j]:.2f} m from the waypoint even at"
                f" the band's far edge ({d_max:g} m from the sample), nearer than its {d_min:g} m minimum",
            )
        bad = k[~ok]
        positions[bad] = np.nan
        nearest[bad] = np.nan
    rejected = ~np.isfinite(positions[:, 0])
    return StrategyResult(
        positions,
        np.where(rejected, np.nan, result.yaw_deg),
        np.where(rejected, np.nan, result.tilt_deg),
        failure,
        nearest,
    )
