"""The navigation filter: better than raw GPS, analytic in the static case, and it rejects outliers."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from services.calculation.planner import mission_frame
from services.measurement.navigation import FilterConfig, NavigationFilter
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import VehicleAttitude


def _fix(frame, k: int, t: float, enu, vel_ned=(0.0, 0.0, 0.0)) -> VehiclePosition:
    lat, lon, alt = frame.enu_to_geodetic(np.asarray(enu, dtype=float))
    return VehiclePosition(
        vehicle_id="1",
        seq=k,
        time_s=t,
        latitude_deg=float(lat),
        longitude_deg=float(lon),
        altitude_amsl_m=float(alt),
        altitude_above_home_m=float(enu[2]),
        velocity_ned_m_s=tuple(map(float, vel_ned)),
    )


def _run(nav: NavigationFilter, flight) -> tuple[np.ndarray, list]:
    est, events = [], []
    for p, a in zip(flight.positions, flight.attitudes, strict=True):
        events += nav.update_attitude(a)
        events += nav.update_position(p)
        est.append(nav.solution.position_enu_m)
    return np.array(est), events


def test_filter_beats_raw_gps_on_a_noisy_flight(make_assignment, fly) -> None:
    a = make_assignment()
    flight = fly(a, np.random.default_rng(1), gps_std_m=1.5, vel_std_m_s=0.1)
    nav = NavigationFilter(
        mission_frame(a.mission),
        FilterConfig(gps_horizontal_std_m=1.5, gps_vertical_std_m=2.25, velocity_std_m_s=0.1),
    )
    est, events = _run(nav, flight)
    settled = flight.t_s > 2.0
    raw = np.linalg.norm((flight.gps_enu_m - flight.truth_enu_m)[settled], axis=1)
    filt = np.linalg.norm((est - flight.truth_enu_m)[settled], axis=1)
    raw_rms, filt_rms = float(np.sqrt(np.mean(raw**2))), float(np.sqrt(np.mean(filt**2)))
    assert filt_rms < 0.5 * raw_rms, f"filter RMS {filt_rms:.2f} m vs raw GPS {raw_rms:.2f} m"
    # with honest noise settings almost nothing is gated away (0.1 % false alarm rate per test)
    assert sum(e.code == "gps_outlier" for e in events) <= 0.01 * len(flight.positions)


def test_static_filter_is_the_running_mean_with_variance_sigma2_over_n(small_mission) -> None:
    frame = mission_frame(small_mission)
    sigma = 2.0
    nav = NavigationFilter(
        frame,
        FilterConfig(
            gps_horizontal_std_m=sigma, gps_vertical_std_m=sigma, velocity_std_m_s=1e-3, accel_psd=1e-12
        ),
    )
    rng = np.random.default_rng(7)
    truth = np.array([3.0, -4.0, 10.0])
    z = truth + sigma * rng.standard_normal((200, 3))
    for k, zk in enumerate(z):
        assert not nav.update_position(_fix(frame, k, 0.1 * k, zk))
    sol = nav.solution
    # projection round trip (geodetic <-> ENU) costs well under a millimetre
    assert_allclose(sol.position_enu_m, z.mean(axis=0), atol=2e-3)
    assert_allclose(np.diag(sol.position_cov_m2), sigma**2 / len(z), rtol=0.02)


def test_injected_gps_outliers_are_rejected_and_do_not_move_the_estimate(make_assignment, fly) -> None:
    a = make_assignment()
    flight = fly(a, np.random.default_rng(2), gps_std_m=0.5)
    frame = mission_frame(a.mission)
    bad = {50, 120, 121, 300, 450}
    positions = list(flight.positions)
    for k in bad:
        p = positions[k]
        positions[k] = _fix(
            frame,
            k,
            p.time_s,
            flight.truth_enu_m[k] + np.array([25.0, -10.0, 8.0]),
            vel_ned=p.velocity_ned_m_s,
        )
    nav = NavigationFilter(
        frame, FilterConfig(gps_horizontal_std_m=0.5, gps_vertical_std_m=0.75, velocity_std_m_s=0.1)
    )
    worst = 0.0
    rejected = set()
    for k, (p, att) in enumerate(zip(positions, flight.attitudes, strict=True)):
        nav.update_attitude(att)
        events = nav.update_position(p)
        if any(e.code == "gps_outlier" for e in events):
            rejected.add(k)
        if k in bad:
            worst = max(worst, float(np.linalg.norm(nav.solution.position_enu_m - flight.truth_enu_m[k])))
    assert bad <= rejected, f"outliers accepted: {sorted(bad - rejected)}"
    assert len(rejected - bad) <= 2, f"good fixes rejected: {sorted(rejected - bad)}"
    assert worst < 1.5, f"an outlier pulled the estimate {worst:.1f} m off"


def test_inertial_outliers_are_rejected(small_mission) -> None:
    frame = mission_frame(small_mission)
    nav = NavigationFilter(frame)
    for k in range(20):
        nav.update_attitude(
            VehicleAttitude(vehicle_id="1", seq=k, time_s=0.1 * k, roll_deg=1.0, pitch_deg=-1.0, yaw_deg=90.0)
        )
        nav.update_position(_fix(frame, k, 0.1 * k, (0.0, 0.0, 5.0)))
    yaw_spike = nav.update_attitude(
        VehicleAttitude(vehicle_id="1", seq=20, time_s=2.0, roll_deg=0.0, pitch_deg=0.0, yaw_deg=200.0)
    )
    assert [e.code for e in yaw_spike] == ["inertial_outlier"]
    assert nav.solution.yaw_deg == pytest.approx(90.0, abs=1.0)
    flip = nav.update_attitude(
        VehicleAttitude(vehicle_id="1", seq=21, time_s=2.05, roll_deg=85.0, pitch_deg=0.0, yaw_deg=90.0)
    )
    assert [e.code for e in flip] == ["inertial_outlier"]
    velocity_spike = nav.update_position(_fix(frame, 20, 2.1, (0.0, 0.0, 5.0), vel_ned=(30.0, 0.0, 0.0)))
    assert [e.code for e in velocity_spike] == ["inertial_outlier"]
    assert np.linalg.norm(nav.solution.velocity_enu_m_s) < 0.5
    # a yaw across north is not an outlier: innovations wrap
    ok = nav.update_attitude(
        VehicleAttitude(vehicle_id="1", seq=22, time_s=2.2, roll_deg=0.0, pitch_deg=0.0, yaw_deg=91.0)
    )
    assert ok == []


def test_yaw_wraps_across_north(small_mission) -> None:
    nav = NavigationFilter(mission_frame(small_mission))
    for k, yaw in enumerate([358.0, 359.0, 0.0, 1.0, 2.0, 3.0]):
        assert (
            nav.update_attitude(
                VehicleAttitude(
                    vehicle_id="1", seq=k, time_s=0.1 * k, roll_deg=0.0, pitch_deg=0.0, yaw_deg=yaw
                )
            )
            == []
        )
    nav.update_position(_fix(mission_frame(small_mission), 0, 0.5, (0.0, 0.0, 1.0)))
    assert nav.solution.yaw_deg < 10.0


def test_time_going_backwards_is_dropped_and_a_gap_resets(small_mission) -> None:
    frame = mission_frame(small_mission)
    nav = NavigationFilter(frame)
    for k in range(10):
        nav.update_position(_fix(frame, k, 1.0 + 0.1 * k, (1.0, 2.0, 3.0)))
    before = nav.solution
    events = nav.update_position(_fix(frame, 10, 1.2, (50.0, 2.0, 3.0)))
    assert [e.code for e in events] == ["time_backwards"]
    assert nav.solution.time_s == before.time_s
    assert_allclose(nav.solution.position_enu_m, before.position_enu_m)
    events = nav.update_position(_fix(frame, 11, 10.0, (40.0, 2.0, 3.0)))
    assert [e.code for e in events] == ["filter_reset"]
    assert_allclose(nav.solution.position_enu_m, (40.0, 2.0, 3.0), atol=1e-3)


def test_a_real_jump_resets_after_repeated_rejections(small_mission) -> None:
    frame = mission_frame(small_mission)
    nav = NavigationFilter(frame, FilterConfig(max_consecutive_rejections=3))
    for k in range(20):
        nav.update_position(_fix(frame, k, 0.1 * k, (0.0, 0.0, 5.0)))
    codes = [
        [e.code for e in nav.update_position(_fix(frame, 20 + k, 2.0 + 0.1 * k, (30.0, 0.0, 5.0)))]
        for k in range(3)
    ]
    assert codes == [["gps_outlier"], ["gps_outlier"], ["gps_outlier", "filter_reset"]]
    assert_allclose(nav.solution.position_enu_m, (30.0, 0.0, 5.0), atol=1e-3)
