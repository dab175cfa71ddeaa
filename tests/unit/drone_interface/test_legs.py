"""Per-manoeuvre timing of a flight (services/drone_interface/legs.py): what each waypoint's manoeuvre is
called, and when a vehicle took each waypoint up from the mission items it reported current."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from px4_golden import load_golden

from services.drone_interface.legs import (
    MANOEUVRES,
    manoeuvres,
    predicted_starts,
    waypoint_durations,
    waypoint_starts,
)
from shared.messages.mavlink import MavItem, MavMission


def test_the_manoeuvre_mission_is_named_as_it_was_designed() -> None:
    """bench/missions/px4_manoeuvres.yaml's header says what the planner makes of it; the names follow."""
    plan = load_golden("manoeuvres").plan
    assert manoeuvres(plan) == {1: "take-off", 2: "leg", 3: "leg", 4: "corner", 5: "corner", 6: "leg",
                                7: "yaw turn", 8: "descent", 9: "short leg", 10: "landing"}
    assert set(manoeuvres(load_golden("hv_tower").plan).values()) <= set(MANOEUVRES)


def _mission(waypoint_of_item: list[int]) -> MavMission:
    items = tuple(MavItem(seq=k, frame=3, command=16, waypoint_index=w)
                  for k, w in enumerate(waypoint_of_item))
    return MavMission(mission_id="m", vehicle_id="v", profile="px4", flight_index=0, flight_count=1,
                      waypoint_first=0, waypoint_last=max(waypoint_of_item), items=items,
                      home_latitude_deg=40.0, home_longitude_deg=-3.0, home_altitude_amsl_m=600.0,
                      cruise_speed_m_s=5.0)


def test_a_waypoint_passed_within_one_cycle_starts_with_the_next_reported_item() -> None:
    mission = _mission([0, 1, 2, 2, 3, 4])
    # item 1 (waypoint 1) never reported current; item 3 (the second of waypoint 2) not either
    starts = waypoint_starts(mission, {0: 1.0, 2: 10.0, 4: 14.0, 5: 20.0})
    assert starts == {0: 1.0, 1: 10.0, 2: 10.0, 3: 14.0, 4: 20.0}


def test_an_item_reported_after_a_later_one_does_not_move_a_waypoint_later() -> None:
    mission = _mission([0, 1, 2])
    assert waypoint_starts(mission, {0: 0.0, 1: 9.0, 2: 5.0}) == {0: 0.0, 1: 5.0, 2: 5.0}


@given(st.lists(st.floats(0.0, 30.0), min_size=3, max_size=12))
def test_the_manoeuvres_add_up_to_the_flight(gaps: list[float]) -> None:
    """From lift-off to touch-down, every second of the flight belongs to exactly one waypoint."""
    departures = [0.0]
    for g in gaps:
        departures.append(departures[-1] + g)
    n = len(departures)
    names = {w: "take-off" if w == 1 else "landing" if w == n - 1 else "leg" for w in range(1, n)}
    liftoff, touchdown = 0.5 * gaps[0], departures[-1] + 7.0
    durations = waypoint_durations(predicted_starts(departures), liftoff, touchdown, names)
    assert set(durations) == set(names)
    assert math.isclose(sum(durations.values()), touchdown - liftoff, abs_tol=1e-9)


def test_a_waypoint_never_started_is_left_out() -> None:
    names = {1: "take-off", 2: "leg", 3: "landing"}
    assert waypoint_durations({1: 0.0, 3: 30.0}, 1.0, 40.0, names) == {3: pytest.approx(10.0)}
