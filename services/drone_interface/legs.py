"""Where a flight's time goes, waypoint by waypoint: the per-manoeuvre diagnostic of a flown mission.

A MAVLink mission reports its progress as the item it is on (PX4 logs ``mission_result.seq_current``;
the link carries MISSION_CURRENT). Every item of the uploaded mission names the flight-plan waypoint it
belongs to (:attr:`shared.messages.mavlink.MavItem.waypoint_index`), so the vehicle's progress gives,
per waypoint ``w``, when it took the waypoint up: the first item of ``w`` (or of a later waypoint, for
items passed within one navigator cycle) becoming current. From there to the next waypoint's start is
what the vehicle spent on the leg ``w - 1 -> w`` and at ``w``: approach, settle hold, yaw, captures.

The prediction states the same instants: the vehicle takes waypoint ``w`` up when it leaves ``w - 1``
(``Instructions.departure_s[w - 1]``). The take-off is timed from the lift-off (the same 1 m crossing
on both sides, not the arming: PX4 spools its motors for a few seconds first) and the landing to the
touch-down.

Each waypoint's manoeuvre is named from the plan's geometry (:func:`manoeuvres`), so per-waypoint
errors can be summed by manoeuvre: which kind of flying the prediction gets wrong, and by how much.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from shared.geodesy import wrap_deg_180
from shared.messages.mavlink import MavMission
from shared.messages.plan import FlightPlan

__all__ = ["MANOEUVRES", "manoeuvres", "predicted_starts", "waypoint_durations", "waypoint_starts"]

MANOEUVRES = ("take-off", "leg", "short leg", "corner", "yaw turn", "climb", "descent", "oblique", "landing")
"""The manoeuvres a waypoint is named by (:func:`manoeuvres`)."""

SHORT_LEG_M = 3.0
"""A leg shorter than this horizontally is a short one (an inspection step, accepted at once)."""
YAW_TURN_DEG = 45.0
"""A heading change from this on, over a short leg, makes the waypoint a yaw turn."""
VERTICAL_M = 0.5
"""A leg rising or falling this much or more is a climb or descent (under 1 m across) or oblique."""
CORNER_DEG = 20.0
"""A waypoint flown through (no hold) where the path turns by this much or more is a corner."""


def _horizontal_deg(a: Sequence[float], b: Sequence[float]) -> float | None:
    dx, dy = b[0] - a[0], b[1] - a[1]
    return math.degrees(math.atan2(dx, dy)) if math.hypot(dx, dy) > 1e-6 else None


def manoeuvres(plan: FlightPlan) -> dict[int, str]:
    """Per flight-plan waypoint from the second on: the manoeuvre of the leg that ends there (one of
    :data:`MANOEUVRES`), decided in this order: the take-off and landing legs; a yaw turn (a heading
    change of YAW_TURN_DEG or more over a short leg); a climb or descent (VERTICAL_M or more up or
    down, under 1 m across); an oblique leg (as much up or down, more across); a corner (a waypoint
    without hold that the path turns at by CORNER_DEG or more); a short leg; a leg."""
    wps = plan.waypoints
    kinds = {leg.end: leg.kind for leg in plan.legs}
    out: dict[int, str] = {}
    for w in range(1, len(wps)):
        here, before = wps[w].position_enu_m, wps[w - 1].position_enu_m
        across = math.hypot(here[0] - before[0], here[1] - before[1])
        up = here[2] - before[2]
        turn = abs(wrap_deg_180(wps[w].yaw_deg - wps[w - 1].yaw_deg))
        course_in = _horizontal_deg(before, here)
        course_out = _horizontal_deg(here, wps[w + 1].position_enu_m) if w + 1 < len(wps) else None
        flown_through = wps[w].role == "via" and wps[w].hover_s <= 0.0
        if kinds.get(w) == "takeoff":
            out[w] = "take-off"
        elif kinds.get(w) == "landing" or wps[w].role == "landing":
            out[w] = "landing"
        elif turn >= YAW_TURN_DEG and across < SHORT_LEG_M:
            out[w] = "yaw turn"
        elif abs(up) >= VERTICAL_M:
            out[w] = ("climb" if up > 0 else "descent") if across < 1.0 else "oblique"
        elif (flown_through and course_in is not None and course_out is not None
              and abs(wrap_deg_180(course_out - course_in)) >= CORNER_DEG):
            out[w] = "corner"
        else:
            out[w] = "short leg" if across < SHORT_LEG_M else "leg"
    return out


def waypoint_starts(mission: MavMission, item_started_s: Mapping[int, float]) -> dict[int, float]:
    """Per flight-plan waypoint of ``mission``: when the vehicle took it up, from when each mission item
    first became current (``seq -> s``). Items the vehicle passed within one cycle may never have been
    reported current; a waypoint all of whose items were passed so starts when the next reported item
    does."""
    first: dict[int, float] = {}
    for item in mission.items:
        when = item_started_s.get(item.seq)
        if item.waypoint_index is None or when is None:
            continue
        first[item.waypoint_index] = min(first.get(item.waypoint_index, math.inf), when)
    wps = sorted({i.waypoint_index for i in mission.items if i.waypoint_index is not None})
    out: dict[int, float] = {}
    later = math.inf
    for w in reversed(wps):  # a waypoint starts no later than any later one
        later = min(later, first.get(w, math.inf))
        if math.isfinite(later):
            out[w] = later
    return out


def predicted_starts(departure_s: Sequence[float]) -> dict[int, float]:
    """The prediction's waypoint starts: waypoint ``w`` is taken up on leaving ``w - 1``."""
    return {w: float(departure_s[w - 1]) for w in range(1, len(departure_s))}


def waypoint_durations(starts: Mapping[int, float], liftoff_s: float, touchdown_s: float,
                       names: Mapping[int, str]) -> dict[int, float]:
    """Per waypoint named in ``names`` (:func:`manoeuvres`): from its start to the next waypoint's, the
    take-off from ``liftoff_s`` and the landing to ``touchdown_s``. Waypoints without a start on
    either side are left out."""
    out: dict[int, float] = {}
    for w, name in names.items():
        begin = liftoff_s if name == "take-off" else starts.get(w)
        end = touchdown_s if name == "landing" else starts.get(w + 1)
        if begin is not None and end is not None:
            out[w] = end - begin
    return out
