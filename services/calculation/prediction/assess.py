"""Flight assessment: duration, path length, energy, and the split into flights that each fit a battery."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from services.calculation.prediction.integrate import Samples
from shared.errors import InputError
from shared.messages.trajectory import FlightSegment

__all__ = ["path_length_m", "split_flights"]


def path_length_m(samples: Samples) -> float:
    """Length of the sampled path (m)."""
    return float(np.linalg.norm(np.diff(samples.position_enu_m, axis=0), axis=1).sum())


def split_flights(samples: Samples, arrival_s: list[float], departure_s: list[float], usable_wh: float,
                  ferry: Callable[[int, int], tuple[float, float, float, float]],
                  warnings: list[str]) -> tuple[FlightSegment, ...]:
    """Cut the mission into flights that each use at most ``usable_wh``.

    The whole plan is one flight when its energy fits (``energy <= usable_wh``, the comparison the
    tests hold exactly). Otherwise, greedily, each flight takes off (a ferry flight to its first waypoint),
    flies as many waypoints as fit and returns to land; the last one ends with the plan's own landing.

    Parameters
    ----------
    arrival_s, departure_s
        Per waypoint of the plan, when it is reached and left (s).
    usable_wh
        Battery energy minus the reserve (Wh).
    ferry
        ``ferry(first, last) -> (out_s, out_wh, back_s, back_wh)``: the take-off and transit to waypoint
        ``first`` and the return from waypoint ``last`` to touch-down.

    Raises
    ------
    InputError
        A waypoint that no battery can fly out to, leave and come back from (``reserve_fraction``).
    """
    t, e = samples.t_s, samples.energy_wh
    total = float(e[-1])
    n = len(arrival_s)
    if total <= usable_wh:
        return (FlightSegment(index=0, first_waypoint=0, last_waypoint=n - 1, duration_s=float(t[-1]),
                              energy_wh=total),)

    def e_at(time_s: float) -> float:
        return float(np.interp(time_s, t, e))

    flights: list[FlightSegment] = []
    first = 0
    while first < n - 1:
        if first == 0:
            out_s, out_wh, t_from = 0.0, 0.0, 0.0
        else:
            out_s, out_wh, _, _ = ferry(first, first)
            t_from = arrival_s[first]

        def flight(last: int, first: int = first, out_s: float = out_s, out_wh: float = out_wh,
                   t_from: float = t_from) -> tuple[float, float]:
            """Duration and energy of the flight from ``first`` that returns from ``last``."""
            if last == n - 1:
                return out_s + t[-1] - t_from, out_wh + total - e_at(t_from)
            _, _, back_s, back_wh = ferry(first, last)
            return (out_s + departure_s[last] - t_from + back_s,
                    out_wh + e_at(departure_s[last]) - e_at(t_from) + back_wh)

        best = _last_fitting(first, n - 1, flight, usable_wh)
        if best is None:
            raise InputError(f"reserve_fraction: a battery keeps {usable_wh:.1f} Wh usable, too little to "
                             f"fly out to waypoint {first}, leave it and come back: no split into battery "
                             "flights covers the mission (keep a smaller reserve or fly a larger battery)")
        last, dur, wh = best
        flights.append(FlightSegment(index=len(flights), first_waypoint=first, last_waypoint=last,
                                     duration_s=dur, energy_wh=wh))
        if last >= n - 1:
            break
        first = last + 1
    warnings.append(f"the mission needs {total:.1f} Wh, more than the {usable_wh:.1f} Wh usable per battery: "
                    f"split into {len(flights)} flights")
    return tuple(flights)


def _last_fitting(first: int, end: int, flight: Callable[[int], tuple[float, float]], usable_wh: float
                  ) -> tuple[int, float, float] | None:
    """The last waypoint in ``first..end`` a flight may return from within ``usable_wh``, with that
    flight's duration and energy (None: not even ``first``).

    The energy of returning from waypoint k grows with k (the mission's energy only grows; the way
    back changes by a few metres from one waypoint to the next), so the boundary is found by doubling
    the step from ``first`` and then halving between the last waypoint that fits and the first that
    does not: about 2 log2(k) return flights predicted instead of one per waypoint (a return flight is a
    prediction of its own). Where the energy is not monotonic the boundary found still fits: the flight
    returns from it."""
    cache: dict[int, tuple[float, float]] = {}

    def fits(k: int) -> bool:
        if k not in cache:
            cache[k] = flight(k)
        return cache[k][1] <= usable_wh

    if not fits(first):
        return None
    good, step = first, 1
    bad: int | None = None
    while good < end:
        probe = min(good + step, end)
        if fits(probe):
            good, step = probe, step * 2
        else:
            bad = probe
            break
    if bad is not None:
        while bad - good > 1:
            mid = (good + bad) // 2
            if fits(mid):
                good = mid
            else:
                bad = mid
    return good, *cache[good]
