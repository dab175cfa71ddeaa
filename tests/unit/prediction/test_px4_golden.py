"""The predictor against PX4 itself: golden flights on PX4 v1.16 SITL (tests/data/px4, bench/px4_golden.py).

The predictor flies the very mission PX4 flew (its plan, and the holds PX4 was given) and must land
within issue 13's targets of PX4's own flight (duration within 3 %, time-aligned 3-D RMS within 1.5 m),
or within PX4's own spread between two flights of the mission where that is larger. Per leg, hv_tower's
short inspection legs are held to PX4's times too.
"""

from __future__ import annotations

import numpy as np
import pytest
from px4_golden import (
    compare,
    load_golden,
    manoeuvre_misses,
    model_manoeuvre_durations,
    px4_manoeuvre_durations,
)

from services.calculation.prediction import predict
from services.drone_interface.legs import manoeuvres, predicted_starts


def _predicted(name: str):  # type: ignore[no-untyped-def]
    golden = load_golden(name)
    return golden, predict(golden.plan, golden.measurements, vehicle="px4_sih_quadx",
                           guidance=golden.guidance(), settle_s=golden.settle_s())


@pytest.fixture(scope="module")
def golden_and_prediction():  # type: ignore[no-untyped-def]
    return _predicted("hv_tower")


# Every golden within issue 13's targets or PX4's own spread between its two flights (oblique_cylinder:
# 1.94 m). Until session 15 oblique_cylinder needed twice that spread (prediction 1.98 m, sim 3.29 m);
# with PX4's navigator cycle modelled it is 1.30 m and 1.40 m.
SLACK = {"hv_tower": 1.0, "oblique_cylinder": 1.0, "manoeuvres": 1.0}


@pytest.mark.parametrize("name", ["hv_tower", "oblique_cylinder", "manoeuvres"])
def test_the_prediction_of_px4s_flight_meets_issue_13s_targets(name: str) -> None:
    golden, prediction = _predicted(name)
    s = prediction.samples
    c = compare(golden, s.t_s, s.position_enu_m)
    duration_bound, rms_bound = golden.bound()
    rms_bound *= SLACK[name]
    assert abs(c.duration_error_percent) <= duration_bound, (c, golden.spread())
    assert c.rms_3d_m <= rms_bound, (c, golden.spread())


def test_leg_by_leg_the_prediction_keeps_px4s_pace(golden_and_prediction) -> None:
    """From one waypoint's start to the next, as PX4 logged them (mission_result.seq_current) against the
    prediction's departures: the short inspection legs (accepted at once: all hold, no lottery) within
    0.2 s each, and no leg off by more than 2.5 s (the take-off and landing aside: PX4's take-off race)."""
    golden, prediction = golden_and_prediction
    s = prediction.samples
    flown = px4_manoeuvre_durations(golden)
    model = model_manoeuvre_durations(golden.plan, s.t_s, s.position_enu_m,
                                      predicted_starts(prediction.instructions.departure_s))
    names = manoeuvres(golden.plan)
    short, errors = [], []
    for wp, px4_s in flown.items():
        if names[wp] in ("take-off", "landing"):
            continue
        errors.append(model[wp] - px4_s)
        if names[wp] == "short leg" and golden.plan.waypoints[wp].role == "inspection":
            short.append(model[wp] - px4_s)
    assert len(errors) >= 80 and len(short) >= 60
    assert np.max(np.abs(short)) <= 0.2, sorted(short)[:3] + sorted(short)[-3:]
    # and in sum: PX4 holds each item whole navigator cycles with no cycle between items (4.536 s for
    # hv_tower's 2.5 s hold and 2 s delay); a cycle per item would add up to seconds over the 86 legs
    assert abs(np.sum(short)) <= 0.3, (np.sum(short), np.median(short))
    assert np.max(np.abs(errors)) <= 2.5, sorted(errors)[:3] + sorted(errors)[-3:]


def test_manoeuvre_by_manoeuvre_the_prediction_keeps_px4s_time() -> None:
    """bench/missions/px4_manoeuvres.yaml flown twice on PX4 (tests/data/px4/manoeuvres): the take-off,
    a 30 m leg, two corners flown through, a 135 degree yaw turn, a 12 m descent, the holds and captures
    at each stop and the landing. Each takes the prediction within 0.25 s of PX4's own two flights (0.5 s
    for the take-off, px4_golden.MANOEUVRE_TOLERANCE_S)."""
    golden, prediction = _predicted("manoeuvres")
    assert set(manoeuvres(golden.plan).values()) >= {"take-off", "leg", "corner", "yaw turn", "descent",
                                                     "landing"}
    s = prediction.samples
    model = model_manoeuvre_durations(golden.plan, s.t_s, s.position_enu_m,
                                      predicted_starts(prediction.instructions.departure_s))
    assert manoeuvre_misses(golden, model) == []
