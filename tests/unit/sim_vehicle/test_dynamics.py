"""Flight dynamics and cascaded control: equilibria, guidance limits on both sides, determinism."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from services.sim_vehicle.dynamics import (
    GRAVITY_M_S2,
    Airframe,
    Dynamics,
    GuidanceLimits,
    Setpoint,
    WindModel,
    body_z_yaw_to_rotation,
    rotation_to_euler,
    rotation_to_quaternion,
)

DT = 0.02


def _fly(dyn: Dynamics, sp: Setpoint, seconds: float) -> list[np.ndarray]:
    trace = []
    for _ in range(int(seconds / DT)):
        dyn.step(sp, DT)
        trace.append(np.concatenate([dyn.position_ned_m, dyn.velocity_ned_m_s]))
    return trace


def _armed(seed: int = 0, **kw: object) -> Dynamics:
    dyn = Dynamics(np.random.default_rng(seed), **kw)  # type: ignore[arg-type]
    dyn.armed = True
    dyn.reset_reference()
    return dyn


def test_disarmed_vehicle_stays_on_the_ground() -> None:
    dyn = Dynamics(np.random.default_rng(0))
    _fly(dyn, Setpoint((0.0, 0.0, -10.0)), 2.0)
    assert dyn.on_ground and dyn.position_ned_m[2] == 0.0 and dyn.thrust == 0.0


def test_hover_thrust_balances_gravity() -> None:
    dyn = _armed()
    _fly(dyn, Setpoint((0.0, 0.0, -10.0)), 15.0)
    assert_allclose(dyn.position_ned_m, [0.0, 0.0, -10.0], atol=0.05)
    assert_allclose(dyn.thrust, dyn.airframe.hover_thrust, atol=0.005)
    assert_allclose(dyn.accel_ned_m_s2, [0.0, 0.0, 0.0], atol=0.05)


def test_climb_rate_respects_the_limit_from_both_sides() -> None:
    limits = GuidanceLimits(speed_up_m_s=2.0)
    dyn = _armed(limits=limits)
    trace = np.array(_fly(dyn, Setpoint((0.0, 0.0, -40.0)), 12.0))
    climb = -trace[:, 5]
    assert climb.max() <= 2.0 * 1.05
    assert climb.max() >= 2.0 * 0.95


def test_cruise_speed_reached_not_exceeded_and_stops_at_target() -> None:
    limits = GuidanceLimits(speed_xy_m_s=5.0)
    dyn = _armed(limits=limits)
    _fly(dyn, Setpoint((0.0, 0.0, -10.0)), 6.0)
    trace = np.array(_fly(dyn, Setpoint((100.0, 0.0, -10.0)), 35.0))
    speed = np.hypot(trace[:, 3], trace[:, 4])
    assert 4.75 <= speed.max() <= 5.0 * 1.08
    assert_allclose(dyn.position_ned_m[:2], [100.0, 0.0], atol=0.5)
    assert np.hypot(*dyn.velocity_ned_m_s[:2]) < 0.2


def test_yaw_turns_at_the_auto_rate_from_the_first_step_and_stops_on_the_setpoint() -> None:
    """PX4's mission heading is rate-limited only (FlightTaskAuto::_limitYawRate, no MPC_YAWRAUTO_ACC):
    MPC_YAWRAUTO_MAX 45 deg/s turns 90 deg in exactly 2 s, 45 deg after 1 s, and stops on it."""
    limits = GuidanceLimits(yaw_rate_rad_s=math.radians(45.0))
    dyn = _armed(limits=limits)
    _fly(dyn, Setpoint((0.0, 0.0, -5.0)), 5.0)
    rates = []
    for _ in range(50):
        _fly(dyn, Setpoint((0.0, 0.0, -5.0), yaw_rad=math.radians(90.0)), 0.02)
        rates.append(dyn.yaw_rate_rad_s)
    assert_allclose(math.degrees(dyn.yaw_rad), 45.0, atol=1.0)
    assert max(abs(math.degrees(r)) for r in rates) <= 45.0 + 1e-6
    _fly(dyn, Setpoint((0.0, 0.0, -5.0), yaw_rad=math.radians(90.0)), 0.9)
    assert math.degrees(dyn.yaw_rad) < 90.0 - 1.0  # not there before 2 s
    _fly(dyn, Setpoint((0.0, 0.0, -5.0), yaw_rad=math.radians(90.0)), 0.2)
    assert_allclose(math.degrees(dyn.yaw_rad), 90.0, atol=1e-6)
    assert abs(dyn.yaw_rate_rad_s) < 1e-9


def test_wind_is_rejected_by_the_integrator_and_runs_are_seeded() -> None:
    def run(seed: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        dyn = _armed(wind=WindModel((4.0, 0.0, 0.0), 1.0, 2.0, rng))
        _fly(dyn, Setpoint((0.0, 0.0, -10.0)), 30.0)
        return dyn.position_ned_m.copy()

    a, b, c = run(1), run(1), run(2)
    assert_allclose(a, b)
    assert not np.allclose(a, c)
    assert np.hypot(a[0], a[1]) < 1.5  # holds position in a 4 m/s wind with 1 m/s gusts


def test_land_touches_down_and_battery_drains() -> None:
    dyn = _armed()
    _fly(dyn, Setpoint((0.0, 0.0, -5.0)), 8.0)
    _fly(dyn, Setpoint((0.0, 0.0, 50.0), speed_down_m_s=0.7), 12.0)
    assert dyn.on_ground
    assert 0.95 < dyn.battery_remaining < 1.0
    assert dyn.battery_voltage_v() < 4 * 4.2


def test_rotation_helpers_agree() -> None:
    bz = np.array([math.sin(0.1), 0.0, math.cos(0.1)])  # thrust tilted 0.1 rad towards +x (NED north)
    r = body_z_yaw_to_rotation(bz, 0.5)
    assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert_allclose(r @ np.array([0.0, 0.0, 1.0]), bz, atol=1e-12)  # the body z axis is where it was put
    roll, pitch, yaw = rotation_to_euler(r)
    assert_allclose(yaw, 0.5, atol=1e-9)
    # the same tilt seen from a body yawed 0.5 rad: pitch and roll share it as cos/sin of the yaw
    # (aerospace ZYX Euler angles, the body z axis = R e_z)
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    assert_allclose([cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr], bz, atol=1e-9)
    assert math.acos(cp * cr) == pytest.approx(0.1, abs=1e-9)
    w, x, y, z = rotation_to_quaternion(r)
    assert_allclose(w * w + x * x + y * y + z * z, 1.0)
    assert abs(GRAVITY_M_S2 - 9.80665) < 1e-12


def test_vertical_drag_is_its_own_and_costs_thrust_in_a_steady_climb() -> None:
    def climbing(vertical: float | None) -> Dynamics:
        af = Airframe(mass_kg=2.0, drag_linear_n_s_m=0.5, drag_quadratic_n_s2_m2=0.0,
                      drag_vertical_n_s_m=vertical)
        dyn = _armed(airframe=af, limits=GuidanceLimits(speed_up_m_s=2.0))
        _fly(dyn, Setpoint((0.0, 0.0, -200.0)), 20.0)  # long enough for the integrator to learn the drag
        assert_allclose(-dyn.velocity_ned_m_s[2], 2.0, atol=0.01)
        return dyn

    for vertical, expected in ((None, 0.5), (1.5, 1.5)):
        dyn = climbing(vertical)
        # thrust beyond the weight = the vertical drag at 2 m/s
        extra = dyn.thrust * GRAVITY_M_S2 / dyn.airframe.hover_thrust - GRAVITY_M_S2
        assert_allclose(extra, expected * 2.0 / dyn.airframe.mass_kg, rtol=0.02)

