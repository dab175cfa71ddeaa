"""Trajectory prediction against closed-form answers, continuity, limits, splitting and bad input."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import services.calculation.prediction as pred
from services.calculation.prediction.apm import CATALOG, GRAVITY_M_S2
from services.calculation.prediction.assess import _last_fitting
from services.calculation.prediction.autopilot import CYCLE_S, MIN_SETTLE_S, brake_speed
from services.calculation.prediction.guidance import GuidanceParams
from services.calculation.prediction.instructions import THRUST_RESERVE_FRACTION, Route
from services.calculation.prediction.integrate import FLAG_ROTOR_SPEED
from services.calculation.prediction.weather import WeatherModel
from shared.errors import InputError
from shared.geodesy import LocalFrame
from shared.messages import plan as p

QUAD = CATALOG["generic_quad_5kg"]
G = GuidanceParams()
CALM_SIH = dataclasses.replace(CATALOG["px4_sih_quadx"], estimate_noise_xy_m=0.0,
                               estimate_noise_settled_xy_m=0.0, estimate_noise_z_m=0.0)
"""PX4 SITL's quadrotor without the estimate's scatter: the laws themselves, not slowed by the stretch."""


def route(points, yaws=None, holds=None, roles=None) -> Route:
    pts = np.asarray(points, dtype=float)
    n = len(pts)
    return Route(pts, np.zeros(n) if yaws is None else np.asarray(yaws, float),
                 np.zeros(n) if holds is None else np.asarray(holds, float),
                 roles or tuple(["inspection"] * n))


def run(r: Route, apm=QUAD, weather=None, guidance=None, dt=0.01, track=True, radius=None):
    return pred.predict_route(r, vehicle=apm, weather=weather, guidance=guidance, dt_s=dt, track=track,
                              acceptance_radius_m=radius)


def test_straight_leg_accelerate_cruise_decelerate_follows_px4s_laws() -> None:
    """Along a leg PX4 accelerates with a jerk-limited velocity change (double-S: ``v/a + a/j`` to
    cruise when ``v >= a^2/j``), cruises, and brakes from where ``computeMaxSpeedFromDistance`` drops
    below the cruise speed: ``d = (v^2 + b v) / (2 a)``, ``b = 4 a^2 / j``; it ends at rest on the target."""
    length, v, a, j = 100.0, G.mpc_xy_cruise_m_s, G.mpc_acc_hor_m_s2, G.mpc_jerk_auto_m_s3
    ins, s, warnings = run(route([[0, 0, 10], [length, 0, 10]]), track=False)  # the trajectory itself
    assert warnings == []
    speed = s.velocity_enu_m_s[:, 0]
    t_cruise = s.t_s[np.argmax(speed >= v - 1e-9)]
    assert abs(t_cruise - (v / a + a / j)) <= 2 * CYCLE_S
    assert_allclose(speed.max(), v, rtol=1e-9)
    brake_at = s.position_enu_m[np.argmax((s.t_s > t_cruise) & (speed < v - 1e-6)), 0]
    b = 4 * a * a / j
    assert abs((length - brake_at) - (v * v + b * v) / (2 * a)) <= 2 * v * CYCLE_S
    assert_allclose(brake_speed(j, a, (v * v + b * v) / (2 * a), 0.0), v, rtol=1e-12)
    assert_allclose(s.position_enu_m[-1], [length, 0, 10], atol=1e-6)
    assert_allclose(s.velocity_enu_m_s[-1], 0.0, atol=1e-6)
    assert np.abs(s.acceleration_enu_m_s2).max() <= a * 1.01
    phases = [i.phase for i in ins.instructions if i.law == "horizontal_speed"]
    assert phases[0] == "accelerate" and "cruise" in phases and phases[-1] == "decelerate"


def test_short_leg_never_reaches_cruise_and_still_ends_at_rest() -> None:
    _, s, _ = run(route([[0, 0, 10], [3, 0, 10]]))
    assert np.abs(s.velocity_enu_m_s).max() < G.mpc_xy_cruise_m_s - 1.0
    assert_allclose(s.position_enu_m[-1], [3, 0, 10], atol=1e-6)
    assert_allclose(s.velocity_enu_m_s[-1], 0.0, atol=1e-6)


def test_hover_thrust_is_weight_and_rotor_speed_follows() -> None:
    _, s, _ = run(route([[0, 0, 10], [0, 0, 10]], holds=[0, 20]))
    assert_allclose(s.thrust_n, QUAD.mass_kg * GRAVITY_M_S2, rtol=1e-12)
    assert_allclose(s.rotor_speed_rad_s, math.sqrt(QUAD.weight_n / (4 * QUAD.thrust_coefficient_n_s2)),
                    rtol=1e-12)
    assert_allclose(s.roll_deg, 0.0, atol=1e-12)
    # at rest on an inspection waypoint: accepted at once, its own hold is the shortest (MIN_SETTLE_S),
    # the delay follows in the same navigator cycle; each as long as PX4 v1.16 SITL held it (measured on
    # its clock: a 0.5 s hold 0.504 s, a 20 s NAV_DELAY 20.016-20.020 s), on the model's nearest cycle
    assert MIN_SETTLE_S == 0.5
    assert_allclose(s.t_s[-1], 0.504 + 20.018, atol=CYCLE_S)


def test_steady_tilt_under_known_wind_and_friction() -> None:
    wind = (4.0, -3.0, 0.0)
    _, s, _ = run(route([[0, 0, 10], [200, 0, 10]]), weather=WeatherModel(wind_enu_m_s=wind), track=False)
    mid = len(s.t_s) // 2  # cruising east at 5 m/s
    assert_allclose(s.velocity_enu_m_s[mid], [5, 0, 0], atol=1e-9)
    rel = np.array([5.0, 0.0, 0.0]) - wind
    expected = math.degrees(math.atan(QUAD.k_s_n_s_m * np.linalg.norm(rel) / QUAD.weight_n))
    assert_allclose(s.tilt_deg[mid], expected, rtol=1e-9)
    assert_allclose(s.thrust_n[mid], math.hypot(QUAD.k_s_n_s_m * np.linalg.norm(rel), QUAD.weight_n),
                    rtol=1e-9)
    # heading east (yaw 90) with the air coming from ahead-left: nose down, roll right into the crosswind
    _, s2, _ = run(route([[0, 0, 10], [200, 0, 10]], yaws=[90, 90]),
                   weather=WeatherModel(wind_enu_m_s=(0, 0, 0)), track=False)
    assert s2.pitch_deg[mid] < 0 and abs(s2.roll_deg[mid]) < 1e-9


def test_vertical_climb_limited_by_maximum_rotor_speed() -> None:
    weak = dataclasses.replace(QUAD, name="weak", max_rotor_speed_rad_s=QUAD.max_rotor_speed_rad_s * 0.8,
                               k_u_n_s_m=5.0)
    u_max = weak.max_thrust_n
    v_expected = ((1 - THRUST_RESERVE_FRACTION) * u_max - weak.weight_n) / weak.k_u_n_s_m
    assert v_expected < G.mpc_z_v_auto_up_m_s
    _, s, warnings = run(route([[0, 0, 5], [0, 0, 80]]), apm=weak, track=False)
    assert_allclose(s.velocity_enu_m_s[:, 2].max(), v_expected, rtol=1e-6)
    assert any("speed (m/s) reduced" in w and "rotor speed" in w for w in warnings)
    # the climb itself fits; PX4 still accelerates into it at MPC_ACC_UP_MAX, which this vehicle cannot
    # near its top speed: those samples, and only those, are flagged and warned about
    climbing = np.abs(s.velocity_enu_m_s[:, 2] - v_expected) < 1e-6
    assert s.rotor_speed_rad_s[climbing].max() <= weak.max_rotor_speed_rad_s * (1 + 1e-9)
    flagged = (s.flags & FLAG_ROTOR_SPEED) > 0
    assert flagged.any() and not np.any(flagged & climbing)
    assert np.all(s.acceleration_enu_m_s2[flagged, 2] > 0)
    assert any("expect it to lag" in w and "rotor speed" in w for w in warnings)


def mission_route() -> Route:
    return route([[0, 0, 0], [0, 0, 20], [30, 0, 20], [30, 40, 25], [30, 40, 2], [0, 0, 2], [0, 0, 0]],
                 yaws=[0, 0, 90, 180, 180, 350, 350], holds=[0, 2, 5, 0.5, 0, 0, 0],
                 roles=("takeoff", "inspection", "inspection", "inspection", "via", "via", "landing"))


def test_continuity_across_instruction_boundaries() -> None:
    ins, s, _ = run(mission_route(), dt=0.01)
    from services.calculation.prediction.integrate import evaluate_kinematics

    bounds = np.concatenate([ins.t0[1:], ins.yt0[1:]])
    eps = 1e-7
    before = evaluate_kinematics(ins, bounds - eps)
    after = evaluate_kinematics(ins, bounds + eps)
    # position, velocity and yaw are continuous; the yaw rate steps between 0 and MPC_YAWRAUTO_MAX, as
    # PX4's rate-limited mission heading does (FlightTaskAuto::_limitYawRate), and never exceeds it
    for k in (0, 1, 3):
        assert_allclose(before[k], after[k], atol=1e-5)
    assert np.max(np.abs(np.concatenate([before[4], after[4]]))) <= G.mpc_yawrauto_max_deg_s + 1e-6
    # sampled: no jump over one step (touch-down excluded); the vehicle's acceleration is the controllers'
    # answer to the trajectory's (per axis up to MPC_ACC_HOR, MPC_ACC_UP_MAX), at most about twice it
    dv = np.linalg.norm(np.diff(s.velocity_enu_m_s[:-1], axis=0), axis=1)
    limit = np.linalg.norm([G.mpc_acc_hor_m_s2, G.mpc_acc_hor_m_s2, G.mpc_acc_up_max_m_s2])
    assert dv.max() <= 0.01 * 2 * limit


def test_the_vehicle_follows_the_trajectory_through_px4s_controllers() -> None:
    """The tracked vehicle lags while accelerating (the velocity integrator still learning the drag) and,
    braking, is pushed ahead of the trajectory by what the integrator learnt: it enters a small acceptance
    radius before the trajectory does. PX4 slows the trajectory while the vehicle lags."""
    r = route([[0, 0, 20], [28.8, 21.6, 20]], holds=[0, 10])
    ins, s, _ = run(r, radius=0.3)
    ins_ref, _, _ = run(r, radius=0.3, track=False)
    assert ins.arrival_s[1] < ins_ref.arrival_s[1] - 0.3
    assert_allclose(s.position_enu_m[-1], [28.8, 21.6, 20], atol=1e-6)
    assert_allclose(s.velocity_enu_m_s[-1], 0.0, atol=1e-6)
    # never further from the (time-stretched) trajectory than MPC_XY_ERR_MAX
    speed = np.linalg.norm(s.velocity_enu_m_s[:, :2], axis=1)
    assert speed.max() <= G.mpc_xy_cruise_m_s * 1.05


def test_every_waypoint_reached_and_limits_respected() -> None:
    r = mission_route()
    ins, s, warnings = run(r)
    for wp, role in zip(r.positions_enu_m, r.roles, strict=True):
        if role in ("takeoff", "landing"):
            assert np.linalg.norm(s.position_enu_m - wp, axis=1).min() < 1e-6
        else:  # inside the acceptance radius, where PX4 counts it reached (and starts its hold)
            horiz = np.linalg.norm(s.position_enu_m[:, :2] - wp[:2], axis=1)
            near = ((horiz <= G.nav_acc_rad_m + 1e-6)
                    & (np.abs(s.position_enu_m[:, 2] - wp[2]) <= G.nav_mc_alt_rad_m))
            assert near.any()
    speed_h = np.linalg.norm(s.velocity_enu_m_s[:, :2], axis=1)
    tol = 1.03  # the vehicle overshoots its trajectory's speed by the controllers' transient
    assert speed_h.max() <= G.mpc_xy_cruise_m_s * tol
    assert s.velocity_enu_m_s[:, 2].max() <= G.mpc_z_v_auto_up_m_s * tol
    assert -s.velocity_enu_m_s[:, 2].min() <= G.mpc_z_v_auto_dn_m_s * tol
    assert np.abs(s.yaw_rate_deg_s).max() <= G.mpc_yawrauto_max_deg_s + 1e-9
    assert np.abs(s.velocity_enu_m_s[s.position_enu_m[:, 2] < 1.0, 2]).max() <= G.mpc_land_speed_m_s + 1.6
    assert not s.flags.any() and warnings == []
    # a hold is counted from entering the acceptance radius and the yaw must be reached before leaving
    assert all(d >= a - 1e-9 for a, d in zip(ins.arrival_s, ins.departure_s, strict=False))


def test_the_take_off_climbs_at_the_heading_it_stood_at_and_turns_at_the_first_waypoint() -> None:
    """The take-off waypoint's yaw is the heading the vehicle stands at; PX4 climbs at it (the take-off
    setpoint has no yaw) and turns on the first waypoint at MPC_YAWRAUTO_MAX, leaving it once within
    MIS_YAW_ERR: a 90 deg turn holds the vehicle above the take-off (90 - 12) / 45 s longer than none."""
    pts = [[0, 0, 0], [0, 0, 10], [20, 0, 10], [20, 0, 0]]
    roles = ("takeoff", "via", "inspection", "landing")
    turning, s, _ = run(route(pts, yaws=[0, 90, 90, 90], roles=roles))
    straight, _, _ = run(route(pts, yaws=[90, 90, 90, 90], roles=roles))
    climbing = s.t_s <= turning.arrival_s[1]
    assert np.ptp(s.position_enu_m[climbing, 2]) > 9.0 and np.max(np.abs(s.yaw_deg[climbing])) < 1e-6
    extra = turning.departure_s[1] - straight.departure_s[1]
    assert extra == pytest.approx((90.0 - G.mis_yaw_err_deg) / G.mpc_yawrauto_max_deg_s, abs=0.05)


def test_landing_touches_down_at_land_speed() -> None:
    _, s, _ = run(route([[0, 0, 30], [0, 0, 0]], roles=("inspection", "landing")))
    assert_allclose(s.position_enu_m[-1], [0, 0, 0], atol=1e-9)
    assert_allclose(s.velocity_enu_m_s[-1, 2], -G.mpc_land_speed_m_s, rtol=1e-2)
    high = s.position_enu_m[:, 2] > G.mpc_land_alt1_m + 1
    assert_allclose(s.velocity_enu_m_s[high, 2].min(), -G.mpc_z_v_auto_dn_m_s, rtol=0.03)


def _time_between_heights(s, upper_m: float, lower_m: float) -> float:
    z = s.position_enu_m[:, 2]
    last_above = np.flatnonzero(z > upper_m)[-1]
    below = np.flatnonzero((z <= lower_m) & (np.arange(len(z)) > last_above))[0]
    return float(s.t_s[below] - s.t_s[last_above])


def test_a_vehicle_with_a_distance_sensor_crawls_the_last_metre_of_its_landing() -> None:
    """PX4 (FlightTaskAuto::_prepareLandSetpoints) descends at MPC_LAND_CRWL below MPC_LAND_ALT3 when a
    distance sensor measures the height, as SIH's does: PX4 v1.16 SITL's logged trajectory setpoint
    drops from -0.70 to -0.30 m/s a metre above the ground. Without one, MPC_LAND_SPEED to the ground."""
    landing = route([[0, 0, 8], [0, 0, 0]], roles=("inspection", "landing"))
    sih = CALM_SIH  # the scatter slows every landing by PX4's time stretch; the law here is the crawl
    assert sih.distance_sensor and not QUAD.distance_sensor
    _, crawl, _ = run(landing, apm=sih)
    _, plain, _ = run(landing, apm=dataclasses.replace(sih, distance_sensor=False))
    # the last half metre at the crawl speed, or at the land speed (within the integrator's lag on the drag)
    assert_allclose(_time_between_heights(crawl, 0.6, 0.1), 0.5 / G.mpc_land_crwl_m_s, rtol=0.1)
    assert_allclose(_time_between_heights(plain, 0.6, 0.1), 0.5 / G.mpc_land_speed_m_s, rtol=0.1)
    assert_allclose(crawl.velocity_enu_m_s[-1, 2], -G.mpc_land_crwl_m_s, atol=0.05)
    # above MPC_LAND_ALT3 the two land alike
    assert_allclose(_time_between_heights(crawl, 4.0, 1.5), _time_between_heights(plain, 4.0, 1.5), atol=0.02)


@settings(max_examples=15, deadline=None)
@given(st.lists(st.tuples(st.floats(-50, 50), st.floats(-50, 50), st.floats(3, 40)), min_size=2, max_size=5),
       st.lists(st.floats(0, 359), min_size=5, max_size=5), st.floats(0, 3))
def test_random_plans_end_exactly_and_never_nan(points, yaws, hold) -> None:
    pts = np.array(points)
    _, s, _ = run(route(pts, yaws=yaws[: len(pts)], holds=[hold] * len(pts)), dt=0.05)
    assert np.all(np.isfinite(s.position_enu_m)) and np.all(np.isfinite(s.power_w))
    assert_allclose(s.position_enu_m[-1], pts[-1], atol=1e-6)
    for wp in pts:  # within the acceptance radius (sampled every 0.05 s: up to 0.3 m between samples)
        assert (np.linalg.norm(s.position_enu_m - wp, axis=1).min()
                < G.nav_acc_rad_m + G.nav_mc_alt_rad_m + 0.3)


def plan_for(r: Route) -> tuple[p.FlightPlan, p.MeasurementPlan]:
    geo = LocalFrame(40.0, -3.0, 600.0).enu_to_geodetic(r.positions_enu_m)
    wps = tuple(
        p.Waypoint(index=i, role=role, position_enu_m=tuple(map(float, pos)), latitude_deg=float(g[0]),
                   longitude_deg=float(g[1]), height_above_takeoff_m=float(pos[2]), yaw_deg=float(yaw),
                   tilt_deg=0.0, hover_s=float(h))
        for i, (pos, g, yaw, h, role) in enumerate(zip(r.positions_enu_m, geo, r.yaw_deg, r.hold_s, r.roles,
                                                        strict=True)))
    legs = tuple(p.Leg(index=i, start=i, end=i + 1, kind="transit",
                       length_m=float(np.linalg.norm(r.positions_enu_m[i + 1] - r.positions_enu_m[i])),
                       yaw_start_deg=float(r.yaw_deg[i]), yaw_end_deg=float(r.yaw_deg[i + 1]),
                       tilt_end_deg=0.0)
                 for i in range(len(wps) - 1))
    fp = p.FlightPlan(mission_id="m", vehicle_id="v",
                      origin=p.PlanOrigin(latitude_deg=40.0, longitude_deg=-3.0, altitude_amsl_m=600.0),
                      waypoints=wps, legs=legs, total_length_m=1.0, total_hover_s=1.0)
    mp = p.MeasurementPlan(mission_id="m", vehicle_id="v", sensor_ids=(), items=(), total_captures=0)
    return fp, mp


def test_split_exactly_when_energy_exceeds_capacity_minus_reserve(tmp_path) -> None:
    fp, mp = plan_for(mission_route())
    one = pred.predict(fp, mp, vehicle=QUAD, dt_s=0.02)
    assert len(one.summary.flights) == 1
    energy = one.summary.energy_wh
    reserve = 0.2
    fits = dataclasses.replace(QUAD, battery_capacity_mah=energy / (1 - reserve) / QUAD.battery_voltage_v
                               * 1e3 * (1 + 1e-6))
    short = dataclasses.replace(QUAD, battery_capacity_mah=energy / (1 - reserve) / QUAD.battery_voltage_v
                                * 1e3 * (1 - 1e-6))
    assert len(pred.predict(fp, mp, vehicle=fits, dt_s=0.02, reserve_fraction=reserve).summary.flights) == 1
    split = pred.predict(fp, mp, vehicle=short, dt_s=0.02, reserve_fraction=reserve).summary
    assert len(split.flights) >= 2
    assert split.flights[-1].last_waypoint == len(fp.waypoints) - 1
    assert all(f.energy_wh <= energy for f in split.flights)
    paths = pred.write_prediction_outputs(one, tmp_path)
    summary = json.loads(paths[1].read_text())
    assert set(summary) >= {"duration_s", "path_length_m", "max_speed_m_s", "energy_wh", "flights",
                            "warnings"}
    lines = paths[0].read_text().splitlines()
    assert (lines[0].startswith("t_s,east_m,north_m,up_m,latitude_deg")
            and len(lines) == one.summary.samples + 1)
    assert not list(tmp_path.glob(".*.tmp"))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(0.0, 5.0), min_size=1, max_size=300), st.floats(0.0, 1.1), st.data())
def test_each_battery_flight_returns_from_the_last_waypoint_it_can(steps, share, data) -> None:
    """The split's search for where a battery flight turns back agrees with the plain definition: the last
    waypoint before the first one whose flight (out, mission, back) exceeds the usable energy, when the
    energy grows with the waypoint. Counted: it predicts a return flight for few of them."""
    energy = np.cumsum(steps)
    first = data.draw(st.integers(0, len(energy) - 1))
    usable = share * float(energy[-1] - (energy[first - 1] if first else 0.0))
    asked: list[int] = []

    def flight(k: int) -> tuple[float, float]:
        asked.append(k)
        return float(k), float(energy[k] - (energy[first - 1] if first else 0.0))

    expected = None
    for k in range(first, len(energy)):
        if flight(k)[1] > usable:
            break
        expected = k
    asked.clear()
    got = _last_fitting(first, len(energy) - 1, flight, usable)
    assert (got[0] if got else None) == expected
    assert len(set(asked)) == len(asked) <= 2 * math.log2(len(energy) - first + 1) + 2


def test_prediction_is_longer_than_the_constant_speed_estimate() -> None:
    fp, mp = plan_for(mission_route())
    s = pred.predict(fp, mp, vehicle="generic_quad_5kg", dt_s=0.02).summary
    assert s.duration_s > 1.2 * s.constant_speed_estimate_s


def test_vehicle_that_cannot_hover_is_refused() -> None:
    with pytest.raises(InputError, match="cannot hover"):
        dataclasses.replace(QUAD, max_rotor_speed_rad_s=QUAD.max_rotor_speed_rad_s * 0.5)
    with pytest.raises(InputError, match="mass_kg"):
        dataclasses.replace(QUAD, mass_kg=0.0)
    with pytest.raises(InputError, match="MPC_ACC_HOR"):
        GuidanceParams(mpc_acc_hor_m_s2=-1.0)
    with pytest.raises(InputError, match="not in the catalog"):
        pred.resolve_vehicle("no such drone")


def test_wind_beyond_what_the_vehicle_holds_is_a_warning_not_nan() -> None:
    _, s, warnings = run(route([[0, 0, 10], [50, 0, 10]], holds=[0, 2]),
                         weather=WeatherModel(wind_enu_m_s=(40.0, 0.0, 0.0)))
    assert any("cannot hold its position against the wind" in w for w in warnings)
    assert s.flags.any() and np.all(np.isfinite(s.thrust_n)) and np.all(np.isfinite(s.power_w))


def test_gusts_are_seeded_and_reproducible() -> None:
    wm = WeatherModel(wind_enu_m_s=(3.0, 0, 0), gust_sigma_m_s=1.5, gust_seed=7)
    t = np.arange(0, 100, 0.01)
    w1, w2 = wm.wind(t, np.full(t.size, 10.0)), wm.wind(t, np.full(t.size, 10.0))
    assert_allclose(w1, w2)
    assert_allclose(w1[:, 0].std(), 1.5, rtol=0.35)
    sheared = WeatherModel(wind_enu_m_s=(5.0, 0, 0), shear_exponent=1 / 7, reference_height_m=10.0)
    assert_allclose(sheared.mean_wind(np.array([40.0]))[0, 0], 5.0 * 4 ** (1 / 7))


def test_hover_power_matches_the_catalog_calibration() -> None:
    for apm in CATALOG.values():
        _, s, _ = run(route([[0, 0, 10], [0, 0, 10]], holds=[0, 20]), apm=apm, dt=0.1)
        assert_allclose(s.power_w, apm.hover_power_w(), rtol=1e-6)
        assert_allclose(s.energy_wh[-1], apm.hover_power_w() * s.t_s[-1] / 3600, rtol=1e-6)
        assert_allclose(s.t_s[-1], 0.504 + 20.018, atol=CYCLE_S)  # as PX4 held them (above)


def test_px4_names_round_trip() -> None:
    g = GuidanceParams.from_px4_params({"MPC_XY_CRUISE": 8.0, "NAV_ACC_RAD": 1.0, "UNRELATED": 3})
    assert g.mpc_xy_cruise_m_s == 8.0 and g.nav_acc_rad_m == 1.0
    assert GuidanceParams.from_px4_params(g.to_px4_params()) == g


def test_package_all_is_honest() -> None:
    for name in pred.__all__:
        assert hasattr(pred, name), name


def test_forward_integration_of_eqs_10_to_12_reproduces_the_trajectory() -> None:
    from scipy.integrate import solve_ivp

    wind = np.array([3.0, 1.0, 0.0])
    _, s, _ = run(route([[0, 0, 10], [40, 30, 15]], yaws=[0, 60]),
                  weather=WeatherModel(wind_enu_m_s=tuple(wind)))
    phi, theta = np.radians(s.roll_deg), -np.radians(s.pitch_deg)
    psi = np.radians(90 - s.yaw_deg)
    m, ks, ku = QUAD.mass_kg, QUAD.k_s_n_s_m, QUAD.k_u_n_s_m

    def rhs(t, y):
        i = min(round(t / 0.01), len(s.t_s) - 1)
        u1, f, th, ps = s.thrust_n[i], phi[i], theta[i], psi[i]
        ax = ((math.cos(f) * math.sin(th) * math.cos(ps) + math.sin(f) * math.sin(ps)) * u1
              - ks * (y[3] - wind[0])) / m
        ay = ((math.cos(f) * math.sin(th) * math.sin(ps) - math.sin(f) * math.cos(ps)) * u1
              - ks * (y[4] - wind[1])) / m
        az = (math.cos(f) * math.cos(th) * u1 - ku * (y[5] - wind[2])) / m - GRAVITY_M_S2
        return [y[3], y[4], y[5], ax, ay, az]

    sol = solve_ivp(rhs, (0, s.t_s[-1]), [0, 0, 10, 0, 0, 0], max_step=0.01, rtol=1e-8, atol=1e-8)
    assert sol.success, sol.message
    assert_allclose(sol.y[:3, -1], [40, 30, 15], atol=0.5)


def test_the_vehicle_flies_the_uploaded_coordinates_in_px4_metres() -> None:
    fp, _ = plan_for(mission_route())
    vf = pred.vehicle_frame(fp)
    # PX4's sphere (6371 km) against WGS-84's radii of curvature at 40 deg: a PX4 metre is N / R plan
    # metres east and M / R north
    a, e2, lat = 6378137.0, 6.69437999014e-3, math.radians(40.0)
    n_radius = a / math.sqrt(1 - e2 * math.sin(lat) ** 2)
    m_radius = a * (1 - e2) / (1 - e2 * math.sin(lat) ** 2) ** 1.5
    assert_allclose(np.diag(vf.to_plan)[:2], [n_radius / 6371000.0, m_radius / 6371000.0], rtol=2e-6)
    assert abs(vf.to_plan[0, 1]) < 1e-6 and abs(vf.to_plan[1, 0]) < 1e-6
    # the 40 m leg north to waypoint 3 is a few centimetres longer for the autopilot (M < R)
    d_vehicle = np.linalg.norm(vf.positions_m[3, :2] - vf.positions_m[2, :2])
    assert 0.02 < abs(d_vehicle - 40.0) < 0.2


def test_a_plan_whose_coordinates_disagree_with_its_metres_is_refused() -> None:
    fp, _ = plan_for(mission_route())
    wps = list(fp.waypoints)
    wps[3] = wps[3].model_copy(update={"latitude_deg": wps[3].latitude_deg + 1e-4})  # 11 m north
    with pytest.raises(InputError, match=r"waypoint 3: .* 11.* m from its position_enu_m"):
        pred.vehicle_frame(fp.model_copy(update={"waypoints": tuple(wps)}))


def test_a_waypoint_the_vehicle_cannot_get_into_is_named_not_flown_for_ever() -> None:
    from services.calculation.prediction.autopilot import VehicleTracking, fly

    lim = _limits()
    # an integrator allowed almost nothing (1 deg of tilt) cannot hold the drag of 3 m/s of head wind:
    # the vehicle settles short of the target, outside the 0.3 m radius
    weak = VehicleTracking(drag_xy_per_s=0.4, wind_enu_m_s=(-3.0, 0.0, 0.0), tilt_max_deg=1.0)
    with pytest.raises(InputError, match=r"waypoint 1: the vehicle comes to rest 0\.\d+ m from it"):
        fly(np.array([[0.0, 0.0, 10.0], [5.0, 0.0, 10.0]]), np.zeros(2), np.array([0.0, 1.0]),
            ("inspection", "inspection"), lim, 0.3, lambda leg: 1.0, tracking=weak)


def test_a_climbing_vehicle_never_outruns_px4s_climb_limit() -> None:
    """PositionControl::_positionControl bounds the velocity setpoint by the controller's limits: up
    MPC_Z_VEL_MAX_UP (3 m/s), which a mission climb at MPC_Z_V_AUTO_UP (3 m/s) already flies, so a
    vehicle that fell behind while the climb accelerated stays behind instead of catching up faster
    than 3 m/s; down max(MPC_Z_VEL_MAX_DN, 1.2 MPC_Z_V_AUTO_DN) = 1.8 m/s, 20 % of room."""
    sih = CALM_SIH
    _, up, _ = run(route([[0, 0, 10], [0, 0, 70]]), apm=sih)
    vz = up.velocity_enu_m_s[:, 2]
    assert vz.max() <= G.mpc_z_vel_max_up_m_s + 0.005  # the velocity loop's own overshoot
    assert vz.max() >= G.mpc_z_vel_max_up_m_s - 0.01  # it does climb at the limit
    _, down, _ = run(route([[0, 0, 70], [0, 0, 10]]), apm=sih)
    bound = max(G.mpc_z_vel_max_dn_m_s, 1.2 * G.mpc_z_v_auto_dn_m_s)
    assert -down.velocity_enu_m_s[:, 2].max() <= 0.01 and -down.velocity_enu_m_s[:, 2].min() <= bound + 0.005


def test_the_estimates_scatter_slows_a_vertical_climb_as_px4s_time_stretch_does() -> None:
    """PX4 slows its trajectory, all three axes, by ``1 - |e| / MPC_XY_ERR_MAX`` with ``e`` its horizontal
    estimate's distance from the trajectory, on a vertical leg too (the trajectory's xy velocity is zero,
    so PX4's "ahead of it" test never exempts it). With the estimate scattering N(0, sigma^2) per axis about
    a still trajectory, E|e| = sigma sqrt(pi / 2) (a Rayleigh mean): the climb's cruise is that much
    slower."""
    sigma = CATALOG["px4_sih_quadx"].estimate_noise_xy_m
    sih = CATALOG["px4_sih_quadx"]
    calm = CALM_SIH
    climb = route([[0, 0, 10], [0, 0, 110]])
    _, scattered, _ = run(climb, apm=sih)
    _, still, _ = run(climb, apm=calm)

    def rate(s) -> float:  # the climb rate through the middle of the climb
        z, t = s.position_enu_m[:, 2], s.t_s
        return 40.0 / float(np.interp(80.0, z, t) - np.interp(40.0, z, t))

    stretch = 1.0 - sigma * math.sqrt(math.pi / 2.0) / G.mpc_xy_err_max_m
    assert rate(still) == pytest.approx(G.mpc_z_v_auto_up_m_s, rel=0.01)
    assert rate(scattered) == pytest.approx(G.mpc_z_v_auto_up_m_s * stretch, rel=0.01)


def _limits():
    from services.calculation.prediction.autopilot import AutopilotLimits

    return AutopilotLimits(cruise_m_s=5, vel_max_xy_m_s=12, acc_xy_m_s2=3, jerk_m_s3=4, up_m_s=3,
                           down_m_s=1.5, acc_up_m_s2=4, acc_down_m_s2=3, yaw_rate_deg_s=60, tko_speed_m_s=1.5,
                           tko_ramp_s=3, tko_ramp_start_m_s=-2.4, land_speed_m_s=0.7, land_alt1_m=10,
                           land_alt2_m=5, land_alt3_m=1, land_crawl_m_s=0, nav_acc_rad_m=2,
                           nav_mc_alt_rad_m=0.8, mis_yaw_err_deg=12, traj_p=0.5)


@pytest.mark.parametrize("dz", [1.15, -1.15, 2.5])
def test_a_held_climb_is_reached_when_px4s_scattered_estimate_is_expected_to_enter_its_region(dz) -> None:
    """PX4 reaches a waypoint on its estimate: its height, off the vehicle's by a slowly drifting error
    e ~ N(0, sigma^2), must be within NAV_MC_ALT_RAD. Checked by Monte Carlo on the same vehicle's track
    without the scatter (a held waypoint's setpoint is the same before and after it is reached, so the
    track does not depend on when): per drawn e, the first cycle at which the vehicle's height plus e is
    inside, seen on PX4's navigator's next cycle; the model's reach time is their mean. On a short climb
    the trajectory brakes while the estimate crosses the region's edge, so the mean comes later than the
    reach without scatter."""
    from services.calculation.prediction.autopilot import VehicleTracking, fly

    lim, sigma = _limits(), 0.14
    points = np.array([[0.0, 0.0, 10.0], [0.5, 0.3, 10.0 + dz]])
    args = (points, np.zeros(2), np.array([0.0, 1.0]), ("inspection", "inspection"), lim, 0.3,
            lambda leg: 1.0)
    calm = fly(*args, tracking=VehicleTracking(), settle_s=[0.0, 2.0])
    noisy = fly(*args, tracking=VehicleTracking(estimate_noise_z_m=sigma), settle_s=[0.0, 2.0])
    t, z = np.asarray(calm.t), np.asarray(calm.p)[:, 2]
    xy = np.hypot(points[1, 0] - np.asarray(calm.p)[:, 0], points[1, 1] - np.asarray(calm.p)[:, 1])
    e = np.random.default_rng(7).normal(0.0, sigma, 20_000)
    inside = (np.abs(points[1, 2] - z[None, :] - e[:, None]) <= lim.nav_mc_alt_rad_m) & (xy[None, :] <= 1.6)
    assert inside.any(axis=1).all()
    # PX4's navigator sees it on its first cycle after (every 50.47 ms from the one that took the waypoint
    # up, measured: shared.px4_math.NAVIGATOR_PERIOD_S)
    start, period = calm.departure_s[0], 0.05047
    entered = t[np.argmax(inside, axis=1)]
    expected = float(np.mean(start + period * np.ceil((entered - start) / period - 1e-9)))
    assert noisy.arrival_s[1] == pytest.approx(expected, abs=CYCLE_S / 2 + 0.005)  # on the nearest cycle
    if dz > 0:  # a climb crosses the region's edge braking, at 0.4 m/s: a late estimate costs more than an
        # early one gains (the descent crosses it at 0.5-0.7 m/s, where the difference is a few ms)
        assert noisy.arrival_s[1] > calm.arrival_s[1] + 0.01
    # the hold a capture needs is the time to converge, the same vehicle's either way, from the reach:
    # no longer for a reach that comes later
    calm_hold = fly(*args, tracking=VehicleTracking(), settle_s=None).settle_s[1]
    noisy_hold = fly(*args, tracking=VehicleTracking(estimate_noise_z_m=sigma), settle_s=None).settle_s[1]
    assert noisy_hold <= calm_hold + 1e-9
    # the hold is timed from the reach: the next item comes as much later
    assert noisy.departure_s[1] - noisy.arrival_s[1] == pytest.approx(calm.departure_s[1] - calm.arrival_s[1],
                                                                      abs=1e-6)


@pytest.mark.parametrize("step_m", [2.76, -2.76, 1.2])
def test_the_predicted_flight_is_the_flight_of_the_holds_it_writes(step_m) -> None:
    """A prediction that finds each capture's hold itself (``settle_s=None``) writes those holds into the
    mission (param 1 of NAV_WAYPOINT); the vehicle then flies the holds as written, timed from its reach.
    Predicting again with the holds it wrote must give the same flight: the prediction is of the mission
    that is uploaded, not of a longer one. A reach on PX4's scattered height estimate stays uncertain for a
    while after the vehicle arrives, longer than a short hold on a climb of a few metres (cell_tower's
    2.76 m steps up a mast): waiting out that uncertainty must not lengthen the hold."""
    n = 6
    positions = np.array([[0.0, 0.0, 0.0]] + [[5.0, 0.0, 10.0 + k * step_m] for k in range(n)]
                         + [[0.0, 0.0, 0.0]])
    r = Route(positions, np.zeros(n + 2), np.zeros(n + 2), ("takeoff",) + ("inspection",) * n + ("landing",))
    found, _, _ = pred.predict_route(r, vehicle="px4_sih_quadx", track=True)
    again, _, _ = pred.predict_route(r, vehicle="px4_sih_quadx", track=True, settle_s=found.settle_s)
    assert all(s >= MIN_SETTLE_S for s in found.settle_s[1:-1])  # (holds were found)
    assert again.arrival_s == pytest.approx(found.arrival_s, abs=1e-6)
    assert again.departure_s == pytest.approx(found.departure_s, abs=1e-6)


def test_a_level_leg_is_reached_as_without_the_height_scatter() -> None:
    """At the waypoint's height the estimate's 0.14 m scatter is far inside NAV_MC_ALT_RAD (0.8 m)."""
    from services.calculation.prediction.autopilot import VehicleTracking, fly

    args = (np.array([[0.0, 0.0, 10.0], [3.0, 0.0, 10.0]]), np.zeros(2), np.array([0.0, 1.0]),
            ("inspection", "inspection"), _limits(), 0.3, lambda leg: 1.0)
    calm = fly(*args, tracking=VehicleTracking(), settle_s=[0.0, 2.0])
    noisy = fly(*args, tracking=VehicleTracking(estimate_noise_z_m=0.14), settle_s=[0.0, 2.0])
    assert noisy.arrival_s[1] == pytest.approx(calm.arrival_s[1], abs=1e-9)
    assert noisy.departure_s[-1] == pytest.approx(calm.departure_s[-1], abs=1e-9)


def test_before_ekf2s_in_flight_heading_alignment_no_waypoint_waits_for_its_yaw() -> None:
    """PX4's navigator accepts any yaw while the estimator's heading is not good for control
    (MissionBlock::is_mission_item_reached_or_completed), which EKF2's is not on the ground nor until 1 s
    after its in-flight magnetometer reset 1.5 m above it (Ekf::isYawFinalAlignComplete). On PX4 v1.16
    SITL a waypoint 3 m above the take-off point at a 173.5 degree turn was passed at once (oblique_cylinder,
    three flights) and one at 3.6 m waited 0.96 s for a 45 degree turn (cell_tower): the 2.2 m crossing
    comes 0.5 s after the 1.5 m one, the 2.84 m crossing about 1 s after it."""
    def via_wait(height_m: float, yaw_deg: float) -> float:
        r = Route(np.array([[0, 0, 0], [0, 0, height_m], [0, 0, height_m], [20, 0, height_m]], float),
                  np.array([0.0, 0.0, yaw_deg, yaw_deg]), np.zeros(4),
                  ("takeoff", "via", "via", "inspection"))
        ins, _, _ = pred.predict_route(r, vehicle="px4_sih_quadx", track=True)
        return ins.departure_s[2] - ins.arrival_s[2]

    turn = (180.0 - G.mis_yaw_err_deg) / G.mpc_yawrauto_max_deg_s
    assert via_wait(3.0, 175.0) < 0.1  # passed before the heading is good: no wait
    assert via_wait(30.0, 175.0) == pytest.approx(turn - 5.0 / G.mpc_yawrauto_max_deg_s, abs=0.3)


def test_trajectory_csv_is_what_numpy_writes_and_reads_back() -> None:
    """trajectory.csv formats its rows itself (for speed); numpy's own writer, given the same column formats,
    is the reference, and the text reads back to the samples within each column's printed precision."""
    import io

    from services.calculation.prediction.outputs import CSV_COLUMNS, trajectory_csv_bytes

    fp, mp = plan_for(mission_route())
    prediction = pred.predict(fp, mp, vehicle="px4_sih_quadx")
    s = prediction.samples
    text = trajectory_csv_bytes(prediction).decode()
    numeric = np.column_stack([s.t_s, s.position_enu_m, prediction.geodetic, s.velocity_enu_m_s,
                               s.roll_deg, s.pitch_deg, s.yaw_deg, s.thrust_n, s.rotor_speed_rad_s, s.power_w,
                               s.energy_wh])
    buf = io.StringIO()
    np.savetxt(buf, numeric, fmt=[f for _, f in CSV_COLUMNS[:17]], delimiter=",")
    lines = text.splitlines()
    assert lines[0] == ",".join(name for name, _ in CSV_COLUMNS)
    assert [line.rsplit(",", 4)[0] for line in lines[1:]] == buf.getvalue().splitlines()
    back = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, usecols=range(17))
    assert_allclose(back[:, 0], s.t_s, atol=5e-4)
    assert_allclose(back[:, 4:6], prediction.geodetic[:, :2], atol=5e-9)
    assert [int(line.rsplit(",", 4)[1]) for line in lines[1:]] == list(map(int, s.instruction))
