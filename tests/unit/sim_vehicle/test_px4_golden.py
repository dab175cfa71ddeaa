"""The simulated vehicle against PX4 itself: it flies the mission PX4 v1.16 SITL flew in the golden trace
(tests/data/px4), with PX4 SITL's own airframe (SIH), and must stay within issue 13's targets of what
PX4's airframe really did (its true position): duration within 3 %, time-aligned 3-D RMS within 1.5 m,
or within PX4's own spread between two flights of the mission where that is larger.
"""

from __future__ import annotations

import pytest
from px4_golden import (
    compare,
    load_golden,
    manoeuvre_misses,
    model_manoeuvre_durations,
    px4_manoeuvre_durations,
    sih_flight,
)

from services.drone_interface.legs import manoeuvres, waypoint_starts
from services.sim_vehicle.offline import OfflineFlight
from shared.geodesy import LocalFrame

# Every golden within issue 13's targets or PX4's own spread between its two flights (oblique_cylinder:
# 1.94 m). Until session 15 oblique_cylinder needed twice that spread (prediction 1.98 m, sim 3.29 m);
# with PX4's navigator cycle modelled it is 1.30 m and 1.40 m.
SLACK = {"hv_tower": 1.0, "oblique_cylinder": 1.0, "manoeuvres": 1.0}


def _flown(golden) -> tuple[OfflineFlight, LocalFrame]:  # type: ignore[no-untyped-def]
    origin = golden.plan.origin
    return sih_flight(golden.plan, golden.mission), LocalFrame(origin.latitude_deg, origin.longitude_deg,
                                                               origin.altitude_amsl_m)


@pytest.mark.parametrize("name", ["hv_tower", "oblique_cylinder", "manoeuvres"])
def test_the_simulated_vehicle_flies_px4s_mission_as_px4_did(name: str) -> None:
    golden = load_golden(name)
    flight, frame = _flown(golden)
    c = compare(golden, flight.t_s, frame.geodetic_to_enu(flight.geodetic), truth=True)
    duration_bound, rms_bound = golden.bound(truth=True)
    rms_bound *= SLACK[name]
    assert abs(c.duration_error_percent) <= duration_bound, (c, golden.spread(truth=True))
    assert c.rms_3d_m <= rms_bound, (c, golden.spread(truth=True))


def test_manoeuvre_by_manoeuvre_the_simulated_vehicle_keeps_px4s_time() -> None:
    """The manoeuvres PX4 flew twice (tests/data/px4/manoeuvres: take-off, a 30 m leg, corners flown
    through, a 135 degree yaw turn, a 12 m descent, holds and captures, landing), timed from when the
    simulated navigator took each waypoint up: each within 0.25 s of PX4's airframe in its two flights
    (0.5 s for the take-off, px4_golden.MANOEUVRE_TOLERANCE_S)."""
    golden = load_golden("manoeuvres")
    flight, frame = _flown(golden)
    model = model_manoeuvre_durations(golden.plan, flight.t_s, frame.geodetic_to_enu(flight.geodetic),
                                      waypoint_starts(golden.mission, flight.item_started_s()))
    assert manoeuvre_misses(golden, model, truth=True) == []


def test_the_simulated_vehicle_keeps_px4s_time_over_hv_towers_short_inspection_legs() -> None:
    """hv_tower's 1 m inspection legs are accepted at once (all hold, no lottery: 4.536 s each in both of
    PX4's flights, its 2.5 s hold and 2 s delay in whole navigator cycles, none between items): the simulated
    vehicle's sum over them within 0.3 s of PX4's, where one navigator cycle per item would add 4 s."""
    golden = load_golden("hv_tower")
    flight, frame = _flown(golden)
    model = model_manoeuvre_durations(golden.plan, flight.t_s, frame.geodetic_to_enu(flight.geodetic),
                                      waypoint_starts(golden.mission, flight.item_started_s()))
    px4 = px4_manoeuvre_durations(golden, truth=True)
    names = manoeuvres(golden.plan)
    short = [model[w] - px4[w] for w in px4 if names[w] == "short leg" and w in model
             and golden.plan.waypoints[w].role == "inspection"]
    assert len(short) >= 60
    assert abs(sum(short)) <= 0.3, (sum(short), sorted(short)[len(short) // 2])
