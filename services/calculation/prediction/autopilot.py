"""How a PX4 v1.16 multicopter flies the translated mission, cycle by cycle: the predictor's autopilot model.

The instructions of :mod:`.instructions` are not a guess at the vehicle's speed profile: they are what
this model of PX4's mission execution produces. Per 20 ms position-control cycle (PX4 runs its
``FlightTaskAuto`` at the estimator rate; 50 Hz here):

* **Navigator** (``Mission`` / ``MissionBlock``), over the items :mod:`shared.mavlink.translation` writes:
  NAV_TAKEOFF to the first waypoint's height (climbing at the heading the vehicle stood at, the take-off
  waypoint's yaw), NAV_WAYPOINT per flight-plan waypoint (acceptance radius in
  param 2: ``acceptance_radius_m`` for inspection waypoints, ``NAV_ACC_RAD`` otherwise; yaw in param 4),
  NAV_DELAY for the hover, NAV_LAND. A waypoint is reached inside its acceptance radius horizontally and
  ``NAV_MC_ALT_RAD`` vertically, as PX4 decides it: on its estimate, whose height scatters about the
  vehicle (:attr:`VehicleTracking.estimate_noise_z_m`, slowly: constant over a leg), so a waypoint that is
  held is reached at the *expected* time the estimate enters the region (on a short climb the trajectory
  brakes while the estimate crosses NAV_MC_ALT_RAD, so a late estimate costs more than an early one
  gains: about 0.035 s per 1 m step on SIH); then the yaw must be within ``MIS_YAW_ERR``; then the delay
  runs while the vehicle keeps holding the waypoint. The next waypoint is handed to the trajectory (so the
  vehicle keeps some speed through a corner) only when the current one has no delay. The delay item starts one
  navigator cycle after the waypoint item completes (the navigator takes up the next item in its next
  cycle).
* **Trajectory generator** (``PositionSmoothing``): the velocity asked for is towards the target at the
  highest speed from which the vehicle still brakes to the speed allowed there, ``(-b + sqrt(b^2 + 8 a d
  + 4 v_f^2)) / 2`` with ``b = 4 a^2 / j`` (``computeMaxSpeedFromDistance``), ``v_f`` zero at a stop and
  the tangent-circle corner speed ``sqrt(MPC_XY_TRAJ_P a R tan(alpha / 2))`` otherwise; each axis then
  follows its request with a jerk- and acceleration-limited velocity profile, the axes synchronised
  (``VelocitySmoothing``). The aim point while still turning onto a new leg is the L1 point 5 m ahead.
* **Take-off and landing** (``FlightTaskAuto``, ``TakeoffHandling``): climb limit MPC_TKO_SPEED up to
  MPC_LAND_ALT2, blended to the auto climb speed at MPC_LAND_ALT1, and ramped over MPC_TKO_RAMP_T from
  ``-g / MPC_Z_VEL_P_ACC`` (zero thrust) to MPC_TKO_SPEED: the vehicle lifts off where the ramp crosses
  zero, which is the model's time zero; descent at MPC_Z_V_AUTO_DN blended down to MPC_LAND_SPEED between
  MPC_LAND_ALT1 and MPC_LAND_ALT2.
* **Heading**: towards the waypoint's yaw from the start of the leg at ``MPC_YAWRAUTO_MAX``, stepping
  straight to that rate and stopping on the yaw (``FlightTaskAuto::_limitYawRate`` limits the rate only;
  ``MPC_YAWRAUTO_ACC`` is GotoControl's, not a mission's). PX4's airframe lags the setpoint a few tenths
  of a second at first and overshoots it by about 15 degrees at the end (a 135 degree turn on SIH); the
  heading the yaw acceptance sees crosses ``MIS_YAW_ERR`` within 0.1 s of the setpoint's.
* **Vehicle** (:class:`VehicleTracking`): PX4's position and velocity controllers on the point mass, its
  drag unknown to them, its tilt and thrust following their setpoints through first-order lags (the APM's
  attitude and motor time constants), and PX4's time stretch while it lags behind the trajectory. The
  reached events are decided on this vehicle, not on the trajectory.

Known departures: the vertical corner speed is computed on the vertical profile of the two legs; the
camera and gimbal items between two waypoints take no cycle of their own (PX4 may spend one on each).

The simulated vehicle (``services/sim_vehicle``) carries its own, separate model of the same autopilot:
the prediction benchmark compares two independent implementations, not one with itself.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from services.calculation.prediction.apm import GRAVITY_M_S2
from shared.errors import InputError
from shared.geodesy import as_xyz
from shared.mavlink.translation import CAPTURE_TOLERANCE_M, inspection_acceptance_radius_m
from shared.px4_math import MAG_ALIGN_HEIGHT_M, MAG_ALIGN_SETTLE_S, NAVIGATOR_PERIOD_S, constrain_xy, held_s

__all__ = ["CYCLE_S", "AutopilotLimits", "Flown", "VehicleTracking", "fly"]

CYCLE_S = 0.02
"""Position-control cycle of the model (s)."""
MIN_THRUST_G = 0.2
"""The least upward specific thrust the vehicle is given, in g (PX4 keeps MPC_THR_MIN in the air)."""
STALL_S = 60.0
"""A vehicle at rest this long outside a waypoint's acceptance radius will never reach it."""
MIN_SETTLE_S = 0.5
MAX_SETTLE_S = 15.0
SETTLE_STEP_S = 0.1
CAPTURE_SPEED_M_S = 0.3
"""The hold before an inspection waypoint's captures: at least MIN_SETTLE_S, at most MAX_SETTLE_S, a
multiple of SETTLE_STEP_S, ended once the vehicle is within CAPTURE_TOLERANCE_M and below
CAPTURE_SPEED_M_S (see :func:`fly`)."""
ACCEPTANCE_CERTAIN = 1e-4
"""The chance of PX4's estimate still being outside a waypoint's region below which the expected time of
its entering it is taken as known (the scatter's tail beyond ~3.7 standard deviations)."""
SETTLE_DISTANCE_M = 0.25
SETTLE_SPEED_M_S = 0.1
SETTLE_MIN_HOLD_S = 5.0
"""Holding a waypoint with at least SETTLE_MIN_HOLD_S to go, the model stops stepping cycles once the
trajectory and the vehicle are this close and this slow: the rest of the approach is one piece (error
under SETTLE_DISTANCE_M, for a few seconds) and the vehicle's controllers are taken as converged."""


def brake_speed(jerk: float, accel: float, distance: float, final_speed: float) -> float:
    """PX4's ``computeMaxSpeedFromDistance``: the highest speed that still brakes to ``final_speed``."""
    b = 4.0 * accel * accel / jerk
    return 0.5 * (-b + math.sqrt(b * b + 8.0 * accel * max(distance, 0.0) + 4.0 * final_speed * final_speed))


def corner_speed(alpha_rad: float, accel: float, radius_m: float) -> float:
    """Speed on the circle tangent to both legs inside ``radius_m`` (interior angle ``alpha``)."""
    return math.sqrt(max(accel * radius_m * math.tan(0.5 * alpha_rad), 0.0))


class _Profile:
    """One axis: a jerk-limited change of velocity (jerk +J, 0, -J phases), replanned every cycle."""

    __slots__ = ("a", "a0", "durations", "jerk", "max_a", "max_j", "max_v", "t", "target", "v", "v0", "x",
                 "x0")

    def __init__(self, max_j: float, max_a: float, max_v: float) -> None:
        self.max_j, self.max_a, self.max_v = max_j, max_a, max_v
        self.x = self.v = self.a = self.x0 = self.v0 = self.a0 = self.t = self.target = 0.0
        self.jerk = 0.0
        self.durations = (0.0, 0.0, 0.0)

    def total(self) -> float:
        return self.durations[0] + self.durations[1] + self.durations[2]

    def replan(self, v_request: float) -> None:
        """The shortest profile from the current state to ``v_request`` (acceleration zero at its end)."""
        v = max(-self.max_v, min(self.max_v, v_request))
        if v == self.v and self.a == 0.0:  # already there: nothing to plan
            self.target, self.x0, self.v0, self.a0, self.t = v, self.x, v, 0.0, 0.0
            self.jerk, self.durations = 0.0, (0.0, 0.0, 0.0)
            return
        self.target = v
        self.x0, self.v0, self.a0, self.t = self.x, self.v, self.a, 0.0
        a0 = self.a
        coast = self.v + a0 * abs(a0) / (2.0 * self.max_j)  # where zeroing the acceleration now ends up
        sign = 1.0 if v > coast else -1.0 if v < coast else (1.0 if a0 > 0 else -1.0 if a0 < 0 else 0.0)
        self.jerk = sign * self.max_j
        if sign == 0.0:
            self.durations = (0.0, 0.0, 0.0)
            return
        j, dv = self.jerk, v - self.v
        peak_sq = j * dv + 0.5 * a0 * a0  # peak acceleration^2 of a profile without a constant phase
        peak = sign * min(math.sqrt(peak_sq) if peak_sq > 0 else 0.0, self.max_a)
        rise = max((peak - a0) / j, 0.0)
        peak = a0 + j * rise
        fall = max(peak / j, 0.0)
        hold = (max((dv - (peak * peak - a0 * a0) / (2 * j) - peak * peak / (2 * j)) / peak, 0.0)
                if abs(peak) > 1e-9 else 0.0)
        self.durations = (rise, hold, fall)

    def stretch(self, total_s: float) -> None:
        """Lengthen the current profile to ``total_s`` with a lower peak acceleration (axis
        synchronisation)."""
        j = self.jerk
        if j == 0.0:
            return
        a0, dv = self.a0, self.target - self.v0
        p = j * total_s + a0
        disc = p * p - 2.0 * a0 * a0 - 4.0 * j * dv
        if disc < 0.0:
            return
        r = math.sqrt(disc)
        for peak in ((p - r) / 2.0, (p + r) / 2.0):
            rise, fall = (peak - a0) / j, peak / j
            if rise >= -1e-9 and fall >= -1e-9 and rise + fall <= total_s + 1e-9:
                peak = max(-self.max_a, min(self.max_a, peak))
                rise = max((peak - a0) / j, 0.0)
                fall = max((a0 + j * rise) / j, 0.0)
                self.durations = (rise, max(total_s - rise - fall, 0.0), fall)
                return

    def run(self, dt: float) -> None:
        """Advance the state by ``dt`` along the current profile."""
        if self.jerk == 0.0 and self.a0 == 0.0:  # steady: constant velocity
            self.t += dt
            self.x = self.x0 + self.v0 * self.t
            self.v, self.a = self.v0, 0.0
            return
        self.t += dt
        left = self.t
        x, v, a = self.x0, self.v0, self.a0
        for dur, j in zip(self.durations, (self.jerk, 0.0, -self.jerk), strict=True):
            if left <= 0.0:
                break
            h = dur if dur < left else left
            x += (v + (0.5 * a + j * h / 6.0) * h) * h
            v += (a + 0.5 * j * h) * h
            a += j * h
            left -= h
        if left > 0.0:
            x += v * left
            a = 0.0
        self.x, self.v, self.a = x, v, a


@dataclass(frozen=True, slots=True)
class AutopilotLimits:
    """What the model flies with (SI units, ENU): PX4's guidance parameters after the vehicle's limits."""

    cruise_m_s: float
    vel_max_xy_m_s: float
    acc_xy_m_s2: float
    jerk_m_s3: float
    up_m_s: float
    down_m_s: float
    acc_up_m_s2: float
    acc_down_m_s2: float
    yaw_rate_deg_s: float
    tko_speed_m_s: float
    tko_ramp_s: float
    tko_ramp_start_m_s: float
    """The climb limit at the start of the ramp, ``-g / MPC_Z_VEL_P_ACC`` (negative: zero thrust)."""
    land_speed_m_s: float
    land_alt1_m: float
    land_alt2_m: float
    land_alt3_m: float
    land_crawl_m_s: float
    """Below ``land_alt3_m`` above the ground PX4 descends at MPC_LAND_CRWL when a distance sensor measures
    the height (FlightTaskAuto::_prepareLandSetpoints); 0: no distance sensor, no crawl."""
    nav_acc_rad_m: float
    nav_mc_alt_rad_m: float
    mis_yaw_err_deg: float
    traj_p: float


@dataclass(frozen=True, slots=True)
class VehicleTracking:
    """How the vehicle follows the trajectory: PX4's position and velocity controllers (gains by PX4
    name) on the point mass, against its own drag (the APM's ``k / m``, 1/s) in the wind (m/s, ENU),
    through its attitude and thrust response (first-order lags, s)."""

    xy_p: float = 0.95  # MPC_XY_P
    z_p: float = 1.0  # MPC_Z_P
    xy_vel_p: float = 1.8  # MPC_XY_VEL_P_ACC
    xy_vel_i: float = 0.4  # MPC_XY_VEL_I_ACC
    xy_vel_d: float = 0.2  # MPC_XY_VEL_D_ACC
    z_vel_p: float = 4.0  # MPC_Z_VEL_P_ACC
    z_vel_i: float = 2.0  # MPC_Z_VEL_I_ACC
    z_vel_d: float = 0.0  # MPC_Z_VEL_D_ACC
    drag_xy_per_s: float = 0.0
    drag_z_per_s: float = 0.0
    xy_err_max_m: float = 2.0  # MPC_XY_ERR_MAX: the trajectory waits for a vehicle this far behind
    wind_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attitude_time_constant_s: float = 0.0  # the tilt's lag behind the controller's thrust direction
    motor_time_constant_s: float = 0.0  # the thrust's lag behind the controller's collective
    tilt_max_deg: float = 45.0  # MPC_TILTMAX_AIR: bounds the horizontal integrator (PX4's anti-windup)
    estimate_noise_xy_m: float = 0.0  # SD of PX4's horizontal estimate about its trajectory, per axis
    estimate_noise_settled_xy_m: float = 0.0  # ... on a landing straight down from a hold it settled in
    estimate_noise_z_m: float = 0.0  # SD of PX4's height estimate about its trajectory (decides acceptance)
    vel_xy_max_m_s: float = math.inf  # MPC_XY_VEL_MAX: the velocity setpoint's horizontal bound
    vel_up_max_m_s: float = math.inf  # MPC_Z_VEL_MAX_UP: its climb bound (the trajectory may climb as fast)
    vel_down_max_m_s: float = math.inf  # max(MPC_Z_VEL_MAX_DN, 1.2 MPC_Z_V_AUTO_DN): its descent bound


_GRID = 5.0  # noise-table extent, in standard deviations
_STEP = 0.125  # noise-table step, in standard deviations


@functools.lru_cache(maxsize=1)
def _behind_table() -> tuple[np.ndarray, np.ndarray]:
    """E[|e + n| 1{(e + n) . v >= 0}] / sigma for n ~ N(0, sigma^2 I) in the plane, over e's along-track
    (a, positive: behind) and cross-track (c) components in sigmas, steps of _STEP; and E|e + n| / sigma
    over |e| (a trajectory at rest, where PX4's test ``dot >= 0`` always holds). Midpoint quadrature on
    a grid shared by e and n, so that the cross-track expectation is computed once per point."""
    half = round(_GRID / _STEP)
    z = (np.arange(-2 * half, 2 * half) + 0.5) * _STEP  # noise nodes, +-10 sigma, none at zero
    w = np.exp(-0.5 * z * z)
    w /= w.sum()
    c = np.arange(half + 1) * _STEP
    x = (np.arange(-3 * half, 3 * half) + 0.5) * _STEP  # every a + z that occurs
    # F(x, c) = E over the cross-track noise of sqrt(x^2 + (c + n)^2)
    f = np.sqrt(x[:, None, None] ** 2 + (c[None, :, None] + z[None, None, :]) ** 2) @ w
    behind = np.empty((2 * half + 1, half + 1))
    for k in range(-half, half + 1):
        rows = slice(k + half, k + 5 * half)  # x = a + z for the 4 * half nodes z
        behind[k + half] = np.where(x[rows, None] >= 0.0, f[rows], 0.0).T @ w
    at_rest = f[half:5 * half].T @ w
    return behind, at_rest


def _interp_grid(table: np.ndarray, i: float, j: float) -> float:
    i0, j0 = min(int(i), table.shape[0] - 2), min(int(j), table.shape[1] - 2)
    fi, fj = i - i0, j - j0
    return float((1 - fi) * ((1 - fj) * table[i0, j0] + fj * table[i0, j0 + 1])
                 + fi * ((1 - fj) * table[i0 + 1, j0] + fj * table[i0 + 1, j0 + 1]))


def expected_lag_behind(ex: float, ey: float, vx: float, vy: float, sigma: float) -> float:
    """What PX4's time stretch sees on average: the estimate's distance behind the trajectory (0 when
    ahead) for a model error ``(ex, ey)`` (trajectory minus vehicle), trajectory velocity ``(vx, vy)``
    and estimate noise ``sigma`` per axis."""
    speed = math.hypot(vx, vy)
    if sigma <= 0.0:
        return math.hypot(ex, ey) if ex * vx + ey * vy >= 0.0 else 0.0
    behind, at_rest = _behind_table()
    if speed < 1e-9:
        r = math.hypot(ex, ey) / sigma
        if r >= _GRID:
            return r * sigma
        k = r / _STEP
        k0 = min(int(k), len(at_rest) - 2)
        return float(sigma * ((1 - (k - k0)) * at_rest[k0] + (k - k0) * at_rest[k0 + 1]))
    a = (ex * vx + ey * vy) / speed / sigma
    c = abs(ex * vy - ey * vx) / speed / sigma
    if abs(a) >= _GRID or c >= _GRID:
        return math.hypot(a, c) * sigma if a >= 0.0 else 0.0
    return sigma * _interp_grid(behind, (a + _GRID) / _STEP, c / _STEP)


def _velocity_setpoint(c: VehicleTracking, ref_p: tuple[float, float, float],
                       ref_v: tuple[float, float, float], p: list[float]) -> tuple[float, float, float]:
    """PositionControl::_positionControl: the trajectory's velocity plus the position error times the P
    gains, bounded by the controller's velocity limits. The climb bound is MPC_Z_VEL_MAX_UP, as fast as a
    mission climbs by default, so a vehicle that fell behind on a climb cannot catch up before the
    trajectory brakes (the descent bound leaves 20 % of MPC_Z_V_AUTO_DN)."""
    cx, cy = c.xy_p * (ref_p[0] - p[0]), c.xy_p * (ref_p[1] - p[1])
    vx, vy = ref_v[0] + cx, ref_v[1] + cy
    if vx * vx + vy * vy > c.vel_xy_max_m_s * c.vel_xy_max_m_s:
        vx, vy = constrain_xy((cx, cy), (ref_v[0], ref_v[1]), c.vel_xy_max_m_s)
    vz = ref_v[2] + c.z_p * (ref_p[2] - p[2])
    if vz > c.vel_up_max_m_s:  # conditionals, not min/max: once per cycle of every prediction
        vz = c.vel_up_max_m_s
    elif vz < -c.vel_down_max_m_s:
        vz = -c.vel_down_max_m_s
    return vx, vy, vz


def _lag(time_constant_s: float) -> float:
    """The share of the way to its setpoint a first-order lag goes in a cycle (1: no lag)."""
    return 1.0 - math.exp(-CYCLE_S / time_constant_s) if time_constant_s > 0.0 else 1.0


class _Tracker:
    """The vehicle: a point mass whose commanded acceleration is PX4's cascade (position P with
    velocity feed-forward, velocity PID with acceleration feed-forward) and whose drag the controller
    does not know (its integrator learns it, which makes it lag at cruise and overshoot on braking).

    The command becomes a specific thrust (the acceleration plus gravity): its direction is the tilt the
    attitude controller follows, its size the collective the motors follow, each with a first-order lag
    (exact over the cycle). Over a cycle thrust and tilt are held, so the position moves at the mean of
    the velocities at its ends. Those lags decide, at the creep of PX4's brake law, in which cycle the
    vehicle enters a small acceptance radius, and each cycle early or late is 20 ms of drift per waypoint."""

    __slots__ = ("a", "axis", "c", "err", "gains", "i", "i_max", "lag_att", "lag_thr", "p", "thrust", "v",
                 "wind")

    def __init__(self, c: VehicleTracking, start: tuple[float, float, float]) -> None:
        self.c = c
        xy = (c.xy_p, c.xy_vel_p, c.xy_vel_i, c.xy_vel_d, c.drag_xy_per_s)
        self.gains = (xy, xy, (c.z_p, c.z_vel_p, c.z_vel_i, c.z_vel_d, c.drag_z_per_s))
        self.wind = c.wind_enu_m_s
        self.lag_att, self.lag_thr = _lag(c.attitude_time_constant_s), _lag(c.motor_time_constant_s)
        # the integrators ask for at most a tilt-limited horizontal acceleration, and g vertically
        xy_max = GRAVITY_M_S2 * math.tan(math.radians(c.tilt_max_deg)) / max(c.xy_vel_i, 1e-9)
        self.i_max = (xy_max, xy_max, GRAVITY_M_S2 / max(c.z_vel_i, 1e-9))
        self.p = list(start)
        self.v = [0.0, 0.0, 0.0]
        self.a = [0.0, 0.0, 0.0]
        self.i = [0.0, 0.0, 0.0]
        self.err = [0.0, 0.0, 0.0]
        self.axis = [0.0, 0.0, 1.0]  # unit thrust direction (ENU)
        self.thrust = GRAVITY_M_S2  # specific thrust, m/s^2

    def step(self, ref_p: tuple[float, float, float], ref_v: tuple[float, float, float],
             ref_a: tuple[float, float, float], h: float) -> None:
        """One position-control cycle of ``h`` (the lags are those of CYCLE_S)."""
        p, v, i, err, wind, i_max = self.p, self.v, self.i, self.err, self.wind, self.i_max
        f = [0.0, 0.0, GRAVITY_M_S2]  # the specific thrust the controller asks for
        v_sp = _velocity_setpoint(self.c, ref_p, ref_v, p)
        for k, (_, kv, ki, kd, _) in enumerate(self.gains):
            e = v_sp[k] - v[k]
            f[k] += ref_a[k] + kv * e + ki * i[k] + kd * (e - err[k]) / h
            err[k] = e
            ik, lim = i[k] + e * h, i_max[k]
            i[k] = lim if ik > lim else -lim if ik < -lim else ik
        f[2] = max(f[2], MIN_THRUST_G * GRAVITY_M_S2)  # the motors never stop in the air (MPC_THR_MIN)
        size = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        self.thrust += (size - self.thrust) * self.lag_thr
        ax, la = self.axis, self.lag_att
        bx, by, bz = (ax[0] + (f[0] / size - ax[0]) * la, ax[1] + (f[1] / size - ax[1]) * la,
                      ax[2] + (f[2] / size - ax[2]) * la)
        n = math.sqrt(bx * bx + by * by + bz * bz)
        ax[0], ax[1], ax[2] = bx / n, by / n, bz / n
        t, acc = self.thrust, self.a
        for k in range(3):
            v0 = v[k]
            a = t * ax[k] - self.gains[k][4] * (v0 - wind[k])
            if k == 2:
                a -= GRAVITY_M_S2
            acc[k] = a
            v[k] = v0 + a * h
            p[k] += 0.5 * (v0 + v[k]) * h

    def steady(self, ref_v: tuple[float, float, float]) -> bool:
        """At the trajectory's speed within 1 mm/s, not accelerating (cruise can be skipped)."""
        return all(abs(self.v[k] - ref_v[k]) < 1e-3 and abs(self.a[k]) < 1e-3 for k in range(3))

    def place(self, p: Sequence[float]) -> None:
        """At rest on ``p``, converged: the integrators and the thrust hold the drag of the wind."""
        c = self.c
        self.p = list(p)
        self.v = [0.0, 0.0, 0.0]
        self.a = [0.0, 0.0, 0.0]
        self.err = [0.0, 0.0, 0.0]
        hold = (c.drag_xy_per_s * -c.wind_enu_m_s[0], c.drag_xy_per_s * -c.wind_enu_m_s[1],
                c.drag_z_per_s * -c.wind_enu_m_s[2])  # the acceleration that cancels the wind's drag
        self.i = [hold[0] / max(c.xy_vel_i, 1e-9), hold[1] / max(c.xy_vel_i, 1e-9),
                  hold[2] / max(c.z_vel_i, 1e-9)]
        f = (hold[0], hold[1], hold[2] + GRAVITY_M_S2)
        self.thrust = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
        self.axis = [x / self.thrust for x in f]


@dataclass(slots=True)
class Flown:
    """The cycles of the model: the vehicle's state at the end of every cycle (the trajectory's own in
    ``ref_p`` / ``ref_v``), and what the navigator did."""

    t: list[float] = field(default_factory=list)
    ref_p: list[tuple[float, float, float]] = field(default_factory=list)
    ref_v: list[tuple[float, float, float]] = field(default_factory=list)
    p: list[tuple[float, float, float]] = field(default_factory=list)
    v: list[tuple[float, float, float]] = field(default_factory=list)
    a: list[tuple[float, float, float]] = field(default_factory=list)
    yaw: list[float] = field(default_factory=list)  # unwrapped compass degrees
    yaw_rate: list[float] = field(default_factory=list)
    leg: list[int] = field(default_factory=list)
    activity: list[str] = field(default_factory=list)  # fly / takeoff / land / hold
    arrival_s: list[float] = field(default_factory=list)
    departure_s: list[float] = field(default_factory=list)
    settle_s: list[float] = field(default_factory=list)
    """Per waypoint: the inspection waypoint's own hold (param 1, s), 0 for the others."""


class _Model:
    def __init__(self, lim: AutopilotLimits, start: np.ndarray, yaw_deg: float,
                 tracking: VehicleTracking | None = None) -> None:
        self.lim = lim
        self.axes = (_Profile(lim.jerk_m_s3, lim.acc_xy_m_s2, lim.vel_max_xy_m_s),
                     _Profile(lim.jerk_m_s3, lim.acc_xy_m_s2, lim.vel_max_xy_m_s),
                     _Profile(lim.jerk_m_s3, lim.acc_up_m_s2, lim.up_m_s))
        for ax, x in zip(self.axes, start, strict=True):
            ax.x = ax.x0 = float(x)
        self.yaw, self.yaw_rate = yaw_deg, 0.0
        self.t = 0.0
        self.kept_speed = 0.0
        self.out = Flown()
        self.scale_v = 1.0
        self.settled_landing = False  # landing straight down from a hold: the estimate's scatter is calm
        self.ground_z = float(start[2])
        self.heading_good_s = -math.inf
        """When PX4's heading estimate is good for control (-inf: from the start; a take-off sets inf and
        EKF2's in-flight alignment a time, see :meth:`_record`); until then no waypoint waits for its yaw."""
        self.tracker = None if tracking is None else _Tracker(tracking, as_xyz(start))
        if self.tracker is not None:
            self.tracker.place(self.tracker.p)  # at rest, integrators holding the wind
        self._record(-1, "hold")

    # -- state
    def pos(self) -> tuple[float, float, float]:
        return self.axes[0].x, self.axes[1].x, self.axes[2].x

    def vehicle(self) -> tuple[float, float, float]:
        """Where the vehicle is (the trajectory itself when no tracking is modelled)."""
        if self.tracker is None:
            return self.pos()
        p = self.tracker.p
        return p[0], p[1], p[2]

    def at_rest(self) -> bool:
        """Within SETTLE_SPEED_M_S: the brake law (and the vehicle's integrators) only approach the target
        asymptotically, so the model stops stepping cycles there (see :meth:`settle`)."""
        tr = self.tracker
        moving = tr is not None and any(abs(x) >= SETTLE_SPEED_M_S for x in (*tr.v, *tr.a))
        return (not moving
                and all(abs(ax.v) < SETTLE_SPEED_M_S and abs(ax.a) < SETTLE_SPEED_M_S for ax in self.axes)
                and abs(self.yaw_rate) < 1e-9)

    def _record(self, leg: int, activity: str) -> None:
        if self.heading_good_s == math.inf and self.vehicle()[2] - self.ground_z > MAG_ALIGN_HEIGHT_M:
            self.heading_good_s = self.t + MAG_ALIGN_SETTLE_S  # EKF2's in-flight heading reset, then 1 s
        o = self.out
        o.t.append(self.t)
        ref_p = (self.axes[0].x, self.axes[1].x, self.axes[2].x)
        ref_v = (self.axes[0].v, self.axes[1].v, self.axes[2].v)
        o.ref_p.append(ref_p)
        o.ref_v.append(ref_v)
        tr = self.tracker
        if tr is None:
            o.p.append(ref_p)
            o.v.append(ref_v)
            o.a.append((self.axes[0].a, self.axes[1].a, self.axes[2].a))
        else:
            o.p.append((tr.p[0], tr.p[1], tr.p[2]))
            o.v.append((tr.v[0], tr.v[1], tr.v[2]))
            o.a.append((tr.a[0], tr.a[1], tr.a[2]))
        o.yaw.append(self.yaw)
        o.yaw_rate.append(self.yaw_rate)
        o.leg.append(leg)
        o.activity.append(activity)

    # -- one cycle
    def cycle(self, target: tuple[float, float, float], previous: tuple[float, float, float] | None,
              nxt: tuple[float, float, float] | None, yaw_sp: float | None, leg: int, activity: str, *,
              up: float | None = None, down: float | None = None, radius: float | None = None,
              acc_up: float | None = None, z_at_vehicle: bool = False) -> None:
        lim = self.lim
        if z_at_vehicle and self.tracker is not None:
            # PX4's take-off below MPC_LAND_ALT1 puts the trajectory's height on the vehicle's every cycle
            # (FlightTaskAuto forceSetPosition): the climb is a velocity feed-forward
            z_axis = self.axes[2]
            z_axis.x = z_axis.x0 = self.tracker.p[2]
            z_axis.t = 0.0
            z_axis.v0, z_axis.a0 = z_axis.v, z_axis.a
            z_axis.replan(z_axis.target)
        cruise = min(lim.cruise_m_s, lim.vel_max_xy_m_s) * self.scale_v
        px, py, pz = self.pos()
        climbing = target[2] > pz
        vz_max = (lim.up_m_s if up is None else up) if climbing else (lim.down_m_s if down is None else down)
        vz_max *= self.scale_v
        az = (lim.acc_up_m_s2 if acc_up is None else acc_up) if climbing else lim.acc_down_m_s2
        axy = lim.acc_xy_m_s2
        r = lim.nav_acc_rad_m if radius is None else radius
        # turning towards the target?
        vx, vy = self.axes[0].v, self.axes[1].v
        dx, dy = target[0] - px, target[1] - py
        dist = math.hypot(dx, dy)
        speed = math.hypot(vx, vy)
        turning = (previous is not None and speed > 0.2 and dist > r
                   and (vx * dx + vy * dy) / (speed * dist) < 0.98)
        aim = target
        if turning and previous is not None:
            aim = self._l1(previous, target, r)
        # horizontal speed allowed now
        exit_v = 0.0
        if nxt is not None:
            tn = math.hypot(nxt[0] - target[0], nxt[1] - target[1])
            if tn > 1e-3 and tn >= r and dist > 1e-9:
                cos_alpha = (dx * (target[0] - nxt[0]) + dy * (target[1] - nxt[1])) / (dist * tn)
                alpha = min(math.acos(max(-1.0, min(1.0, cos_alpha))), math.pi - 1e-6)
                exit_v = min(corner_speed(alpha, lim.traj_p * axy, r), cruise)
        xy_speed = min(cruise, brake_speed(lim.jerk_m_s3, axy, dist, exit_v))
        if turning:
            xy_speed = min(self.kept_speed, xy_speed)
        else:
            self.kept_speed = xy_speed
        # vertical speed allowed now
        dz_t = target[2] - pz
        arrival = 0.0
        if nxt is not None and abs(target[2] - nxt[2]) > 1e-3 and dz_t * (nxt[2] - target[2]) > 0.0:
            prev = previous if previous is not None else (px, py, pz)
            e1 = math.atan2(abs(dz_t), math.hypot(target[0] - prev[0], target[1] - prev[1]))
            e2 = math.atan2(abs(nxt[2] - target[2]), math.hypot(nxt[0] - target[0], nxt[1] - target[1]))
            alpha = min(max(math.pi - abs(e1 - e2), 0.0), math.pi - 1e-6)
            arrival = min(corner_speed(alpha, az, lim.nav_mc_alt_rad_m), vz_max)
        z_speed = min(vz_max, brake_speed(lim.jerk_m_s3, az, abs(dz_t), arrival))
        # PositionSmoothing::_generateVelocitySetpoint: along the 3-D line to the aim point at
        # sqrt(xy^2 + z^2), the whole vector scaled down to the xy and z limits (clampToXYNorm,
        # clampToZNorm: the direction is kept, so both axes arrive together)
        ax_, ay_, az_ = aim[0] - px, aim[1] - py, aim[2] - pz
        n3 = math.sqrt(ax_ * ax_ + ay_ * ay_ + az_ * az_)
        if n3 > 1e-6:
            s3 = math.hypot(xy_speed, z_speed) / n3
            vx_, vy_, vz_ = ax_ * s3, ay_ * s3, az_ * s3
            norm = math.hypot(vx_, vy_)
            if norm > 1e-9 and xy_speed < norm:
                k = xy_speed / norm
                if xy_speed < 0.5 and norm < 0.5:  # a small limit scales its own axes only
                    vx_, vy_ = vx_ * k, vy_ * k
                else:
                    vx_, vy_, vz_ = vx_ * k, vy_ * k, vz_ * k
            norm = abs(vz_)
            if norm > 1e-9 and z_speed < norm:
                k = z_speed / norm
                if z_speed < 0.5 and norm < 0.5:
                    vz_ *= k
                else:
                    vx_, vy_, vz_ = vx_ * k, vy_ * k, vz_ * k
            req, req_z = (vx_, vy_), vz_
        else:
            req, req_z = (0.0, 0.0), 0.0
        # follow the previous plans for one cycle (slowed while the vehicle lags behind the trajectory,
        # PX4's time stretch), then replan and synchronise the axes
        stretch = 1.0
        tr = self.tracker
        if tr is not None and tr.c.xy_err_max_m > 0.0:
            # on the estimate, which wanders about the trajectory: on average further behind than the model
            calm = activity == "land" and self.settled_landing
            sigma = tr.c.estimate_noise_settled_xy_m if calm else tr.c.estimate_noise_xy_m
            lag = expected_lag_behind(px - tr.p[0], py - tr.p[1], vx, vy, sigma)
            stretch = 1.0 - min(lag / tr.c.xy_err_max_m, 1.0)
        for ax in self.axes:  # all three axes, z included (PositionSmoothing::_generateTrajectory)
            ax.run(CYCLE_S * stretch)
        self.axes[0].max_a = self.axes[1].max_a = axy
        self.axes[2].max_a, self.axes[2].max_v = az, max(vz_max, 0.0)
        for ax, v_req in zip(self.axes, (req[0], req[1], req_z), strict=True):
            ax.replan(v_req)
        longest = max(ax.total() for ax in self.axes)
        if longest > 1e-6:
            for ax in self.axes:
                if ax.total() < longest:
                    ax.stretch(longest)
        self._turn(yaw_sp)
        if tr is not None:
            a = self.axes
            tr.step((a[0].x, a[1].x, a[2].x), (a[0].v, a[1].v, a[2].v), (a[0].a, a[1].a, a[2].a), CYCLE_S)
        self.t += CYCLE_S
        self._record(leg, activity)

    def coast(self, target: tuple[float, float, float], nxt: tuple[float, float, float] | None,
              yaw_sp: float | None, leg: int, radius: float) -> bool:
        """Skip the cycles of a steady straight cruise at once (nothing changes in them but the position):
        every axis at its requested velocity with no acceleration, heading settled, and the braking point
        of each axis, ``d = (v^2 + b v - v_f^2) / (2 a)`` from PX4's brake law, still more than a cycle
        away. Returns whether it advanced."""
        lim = self.lim
        if abs(self.yaw_rate) > 0.0 or (yaw_sp is not None and abs(yaw_sp - self.yaw) > 0.0
                                        and _yaw_error(yaw_sp, self.yaw) > 1e-9):
            return False
        if any(ax.a != 0.0 or ax.v != ax.target or ax.total() > 0.0 for ax in self.axes):
            return False
        if nxt is not None:
            return False  # the corner speed ahead changes the brake point: step it
        tr = self.tracker
        if tr is not None and not tr.steady((self.axes[0].v, self.axes[1].v, self.axes[2].v)):
            return False
        px, py, pz = self.pos()
        vx, vy, vz = self.axes[0].v, self.axes[1].v, self.axes[2].v
        dx, dy, dz = target[0] - px, target[1] - py, target[2] - pz
        dist = math.hypot(dx, dy)
        speed = math.hypot(vx, vy)
        j = lim.jerk_m_s3
        room = math.inf
        if speed > 1e-9:
            if dist <= 1e-9 or abs(vx * dy - vy * dx) > 1e-9 * speed * dist or vx * dx + vy * dy <= 0.0:
                return False  # not heading straight at the target
            axy = lim.acc_xy_m_s2
            b = 4.0 * axy * axy / j
            brake = (speed * speed + b * speed) / (2.0 * axy)
            room = min(room, (dist - max(brake, radius)) / speed)
        elif dist > 1e-9:
            return False
        if abs(vz) > 1e-9:
            if dz * vz <= 0.0:
                return False
            az = lim.acc_up_m_s2 if vz > 0 else lim.acc_down_m_s2
            b = 4.0 * az * az / j
            brake = (vz * vz + b * abs(vz)) / (2.0 * az)
            room = min(room, (abs(dz) - max(brake, lim.nav_mc_alt_rad_m)) / abs(vz))
        elif abs(dz) > 1e-9:
            return False
        cycles = int(room / CYCLE_S) - 2
        if not math.isfinite(room) or cycles < 3:
            return False
        h = cycles * CYCLE_S
        for k, ax in enumerate(self.axes):
            ax.x += ax.v * h
            ax.x0, ax.v0, ax.a0, ax.t = ax.x, ax.v, 0.0, 0.0
            if tr is not None:  # steady: same speed, same lag, integrators unchanged
                tr.p[k] += ax.v * h
        self.t += h
        self._record(leg, "fly")
        return True

    def _l1(self, prev: tuple[float, float, float], target: tuple[float, float, float], r: float
            ) -> tuple[float, float, float]:
        p = self.pos()
        u = (target[0] - prev[0], target[1] - prev[1], target[2] - prev[2])
        n = math.sqrt(u[0] ** 2 + u[1] ** 2 + u[2] ** 2)
        if n < 1e-9:
            return target
        u = (u[0] / n, u[1] / n, u[2] / n)
        s = (p[0] - prev[0]) * u[0] + (p[1] - prev[1]) * u[1] + (p[2] - prev[2]) * u[2]
        c = (prev[0] + s * u[0], prev[1] + s * u[1], prev[2] + s * u[2])
        cross = math.dist(c, p)
        l1 = max(r, 5.0)
        ahead = math.sqrt(l1 * l1 - cross * cross) if l1 > cross else 0.0
        # never aim past the target: a vehicle that overshot it would otherwise chase the point for ever
        ahead = max(min(ahead, n - s), 0.0)
        return (c[0] + ahead * u[0], c[1] + ahead * u[1], c[2] + ahead * u[2])

    def _turn(self, yaw_sp: float | None) -> None:
        """One cycle of PX4's auto heading (``FlightTaskAuto::_limitYawRate``): the yaw setpoint steps
        towards the waypoint's yaw by at most ``MPC_YAWRAUTO_MAX * dt``, with no acceleration limit
        (``MPC_YAWRAUTO_ACC`` shapes only GotoControl's heading, never a mission's)."""
        if yaw_sp is None:
            yaw_sp = self.yaw
        err = (yaw_sp - self.yaw + 180.0) % 360.0 - 180.0
        step = min(abs(err), self.lim.yaw_rate_deg_s * CYCLE_S)
        sign = 1.0 if err >= 0.0 else -1.0
        self.yaw += sign * step
        self.yaw_rate = sign * step / CYCLE_S

    def settle(self, target: tuple[float, float, float], until_s: float, leg: int) -> None:
        """Creeping within SETTLE_DISTANCE_M of ``target``: the rest of the asymptotic approach as one
        piece that ends on it at rest, at the mean speed of a constant deceleration (``T = 2 d / v``,
        bounded by the hold); the hold then runs to ``until_s`` in one step (``inf``: no hold)."""
        d = max(math.dist(self.pos(), target), math.dist(self.vehicle(), target))
        v = math.sqrt(sum(ax.v * ax.v for ax in self.axes))
        if self.tracker is not None:
            v = max(v, math.sqrt(sum(x * x for x in self.tracker.v)))
        if d < 1e-9 and v < 1e-9:
            duration = 0.0
        else:
            duration = min(max(2.0 * d / v if v > 1e-9 else CYCLE_S, CYCLE_S), 5.0)
            if math.isfinite(until_s):
                duration = max(min(duration, until_s - self.t), CYCLE_S)
        for ax, x in zip(self.axes, target, strict=True):
            ax.x = ax.x0 = x
            ax.v = ax.a = ax.v0 = ax.a0 = ax.t = 0.0
            ax.durations = (0.0, 0.0, 0.0)
        if self.tracker is not None:  # converged: on the target at rest, integrators holding the wind
            self.tracker.place(target)
        if duration > 0.0:
            self.t += duration
            self._record(leg, "hold")
        if math.isfinite(until_s) and until_s > self.t + 1e-9:
            self.t = until_s
            self._record(leg, "hold")


def _yaw_error(a: float, b: float) -> float:
    return abs((a - b + 180.0) % 360.0 - 180.0)


def fly(positions: np.ndarray, yaw_deg: np.ndarray, hold_s: np.ndarray, roles: tuple[str, ...],
        lim: AutopilotLimits, acceptance_radius_m: float, leg_speed: Callable[[int], float],
        progress: Callable[[float, str], None] | None = None, max_flight_s: float = 6 * 3600.0,
        tracking: VehicleTracking | None = None, settle_s: Sequence[float] | None = None) -> Flown:
    """Fly the mission the translation makes of these waypoints (ENU metres, compass degrees, seconds).

    ``leg_speed(i)`` gives the factor on PX4's speed limits the vehicle's dynamics allow on leg ``i``
    (1.0: PX4's own; the accelerations are always PX4's). ``tracking`` models how the vehicle follows the
    trajectory (``None``: exactly). Inspection waypoints are accepted as the translation writes them
    (:data:`shared.mavlink.translation.SETTLE_S`): radius ``inspection_acceptance_radius_m`` of the leg
    (``acceptance_radius_m`` for long legs), then their own hold (param 1, from entering the radius; PX4
    stops at a waypoint with a hold): ``settle_s[i]`` seconds, or, where ``settle_s`` is None, until the
    vehicle is within CAPTURE_TOLERANCE_M of the waypoint and slow (at least MIN_SETTLE_S, at most
    MAX_SETTLE_S, rounded up to SETTLE_STEP_S), which ``Flown.settle_s`` keeps for the translation.
    Returns the model's cycles and the waypoint arrival/departure times.
    """
    p = [as_xyz(row) for row in positions]
    n = len(p)
    m = _Model(lim, positions[0], float(yaw_deg[0]), tracking)  # the heading it stands at
    out = m.out
    out.arrival_s.append(0.0)
    out.departure_s.append(0.0)
    out.settle_s = [0.0] * n
    deadline = max_flight_s
    ground = p[0][2]

    def reached(target: tuple[float, float, float], radius: float) -> bool:
        x, y, z = m.vehicle()
        return (math.hypot(target[0] - x, target[1] - y) <= radius
                and abs(target[2] - z) <= lim.nav_mc_alt_rad_m)

    sigma_z = tracking.estimate_noise_z_m if tracking is not None else 0.0
    root2_sigma = math.sqrt(2.0) * sigma_z

    def inside_share(target: tuple[float, float, float], radius: float) -> float:
        """The probability that PX4's estimate is within the acceptance region now: the vehicle's height
        plus the estimate's scatter N(0, sigma_z^2) inside NAV_MC_ALT_RAD, the horizontal taken as it is."""
        x, y, z = m.vehicle()
        if math.hypot(target[0] - x, target[1] - y) > radius:
            return 0.0
        dz, r = target[2] - z, lim.nav_mc_alt_rad_m
        return 0.5 * (math.erf((r - dz) / root2_sigma) + math.erf((r + dz) / root2_sigma))

    def converged(target: tuple[float, float, float]) -> bool:
        tr = m.tracker
        v = tr.v if tr is not None else [ax.v for ax in m.axes]
        return (math.dist(m.vehicle(), target) <= CAPTURE_TOLERANCE_M
                and math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]) < CAPTURE_SPEED_M_S)

    def settle_from(since: float, converged_at: float) -> float:
        """The hold :func:`converge` finds from ``since`` for a vehicle converged at ``converged_at``
        (``inf``: not yet, so the longest)."""
        done = min(max(converged_at, since + MIN_SETTLE_S), since + MAX_SETTLE_S)
        return SETTLE_STEP_S * math.ceil((done - since) / SETTLE_STEP_S - 1e-6)

    def converge(target: tuple[float, float, float], yaw: float, leg: int, since: float,
                 converged_at: float = math.inf) -> float:
        """Hold ``target`` until the vehicle is within CAPTURE_TOLERANCE_M of it and slower than
        SETTLE_SPEED_M_S; the hold this takes from ``since`` (the waypoint's arrival), bounded and
        rounded up to SETTLE_STEP_S. ``converged_at``: when the vehicle already was, if the model has
        flown past that (it then stays so while it holds)."""
        start = since
        done = max(converged_at, start + MIN_SETTLE_S)
        if m.t >= done - 1e-9:
            return settle_from(start, converged_at)
        while m.t - start < MAX_SETTLE_S and m.t < deadline:
            if m.t - start >= MIN_SETTLE_S - 1e-9 and converged(target):
                break
            m.cycle(target, None, None, yaw, leg, "hold")
        return SETTLE_STEP_S * math.ceil((m.t - start) / SETTLE_STEP_S - 1e-6)

    def settle_yaw(target: tuple[float, float, float], yaw: float, leg: int, radius: float) -> None:
        while _yaw_error(m.yaw, yaw) > lim.mis_yaw_err_deg and m.t < deadline:
            m.cycle(target, None, None, yaw, leg, "hold", radius=radius)

    def hold(target: tuple[float, float, float], yaw: float | None, until_s: float, leg: int) -> None:
        """Hold ``target`` until ``until_s`` (``inf``: until at rest on it, or at rest for good off it)."""
        still_since = math.inf
        while m.t < until_s - 1e-9 and m.t < deadline:
            if math.isinf(until_s):
                still_since = min(still_since, m.t) if m.at_rest() else math.inf
                if m.t - still_since > STALL_S:
                    return  # held off the target (a wind its integrator cannot hold): the flight ends there
            # skip the rest once settling and with time left to converge (the vehicle's integrators
            # still hold what braking taught them; a short hold ends before they forget it)
            if (until_s - m.t >= SETTLE_MIN_HOLD_S and m.at_rest()
                    and max(math.dist(m.pos(), target), math.dist(m.vehicle(), target)) < SETTLE_DISTANCE_M
                    and (yaw is None or _yaw_error(m.yaw, yaw) < 1e-6)):
                m.settle(target, until_s, leg)
                return
            m.cycle(target, None, None, yaw, leg, "hold")

    previous: tuple[float, float, float] = p[0]
    if roles[0] == "takeoff":
        # NAV_TAKEOFF to the first waypoint's height (at least 2.5 m), keeping the heading it stood at:
        # the take-off setpoint carries no yaw (MissionBlock::mission_item_to_position_setpoint) and
        # FlightTaskAuto locks the current heading within the acceptance radius; the turn to the first
        # waypoint's yaw comes on that waypoint, like any other
        yaw0 = m.yaw
        m.heading_good_s = math.inf  # on the ground EKF2's heading is not good for control
        first_h = max(p[1][2] - ground, 2.5) if n > 2 else 2.5
        tko = (p[0][0], p[0][1], ground + first_h)
        m.scale_v = leg_speed(0)
        while m.vehicle()[2] <= tko[2] - lim.nav_mc_alt_rad_m and m.t < deadline:
            # Reached on height alone (mission_block.cpp: within NAV_MC_ALT_RAD below it). FlightTaskAuto's
            # take-off: below MPC_LAND_ALT1 at most MPC_TKO_SPEED and MPC_TKO_SPEED / MPC_TKO_RAMP_T, the
            # trajectory's height kept at the vehicle's; above, the auto climb limits; TakeoffHandling's
            # ramp of the climb limit from where it crosses zero (lift-off). PX4 v1.16 SITL flies this in
            # 3 of 5 runs of hv_tower; in the others its flight task misses the take-off setpoint type
            # and climbs at MPC_Z_V_AUTO_UP from the ground (about 4.5 s sooner to 25 m): a race inside
            # PX4 that no mission item decides.
            low = m.vehicle()[2] - ground < lim.land_alt1_m
            up = lim.tko_speed_m_s if low else lim.up_m_s
            acc = (min(lim.acc_up_m_s2, lim.tko_speed_m_s / lim.tko_ramp_s) if low and lim.tko_ramp_s > 0
                   else None)
            if lim.tko_ramp_s > 0:
                up = min(up, (lim.up_m_s - lim.tko_ramp_start_m_s) * m.t / lim.tko_ramp_s)
            m.cycle(tko, None, None, yaw0, 0, "takeoff", up=up, acc_up=acc, z_at_vehicle=low)
        while not reached(tko, lim.nav_acc_rad_m) and m.t < deadline:  # the take-off's waypoint phase
            m.cycle(tko, None, None, yaw0, 0, "takeoff")
        previous = tko
    elif hold_s[0] > 0.0:
        hold(p[0], float(yaw_deg[0]), float(hold_s[0]), 0)
        out.departure_s[0] = m.t
    last = n - 1 if roles[-1] == "landing" else n
    for i in range(1, last):
        target = p[i]
        inspection = roles[i] == "inspection"
        leg_h = math.hypot(p[i][0] - p[i - 1][0], p[i][1] - p[i - 1][1])
        radius = (inspection_acceptance_radius_m(leg_h, acceptance_radius_m) if inspection
                  else lim.nav_acc_rad_m)
        passes = hold_s[i] <= 0.0 and not inspection and i + 1 < last
        nxt = p[i + 1] if passes else None
        yaw = float(yaw_deg[i])
        m.scale_v = leg_speed(i - 1)
        still_since, checked = math.inf, m.t  # since when the vehicle has been at rest outside the radius
        # PX4 decides on its estimate, which scatters about the vehicle: a held waypoint is reached at the
        # expected time its estimate first enters the region, the integral of the chance that it has not
        # yet (``outside``, the estimate's offset taken as constant over a leg: correlation 0.9 after 1 s)
        held = inspection or hold_s[i] > 0.0
        noisy = sigma_z > 0.0 and held
        arrival, outside, converged_at = m.t, 1.0, math.inf
        # PX4 sees the reach on its navigator's next cycle, half a cycle later on average, unless the
        # waypoint is inside already when it becomes current (the chance it is not: ``late``). Timed
        # here for a held waypoint, whose setpoint stays where it is meanwhile; a waypoint flown through
        # is left on the model's first cycle inside (PX4: on its navigator's next)
        late = 0.0 if not held else 1.0 - (inside_share(target, radius) if noisy
                                             else float(reached(target, radius)))
        while not reached(target, radius) and m.t < deadline:
            before = m.t
            if noisy:
                outside = min(outside, 1.0 - inside_share(target, radius))
            if not m.coast(target, nxt, yaw, i - 1, radius):  # (a coast runs many cycles at once)
                m.cycle(target, previous, nxt, yaw, i - 1, "fly", radius=radius)
            if noisy:
                arrival += outside * (m.t - before)  # the expected reach so far
            if m.t - checked < 1.0:  # looked at once a second
                continue
            checked = m.t
            still_since = min(still_since, m.t) if m.at_rest() else math.inf
            if m.t - still_since > STALL_S:
                x, y, z = m.vehicle()
                raise InputError(
                    f"waypoint {i}: the vehicle comes to rest "
                    f"{math.hypot(target[0] - x, target[1] - y):.2f} m from it horizontally and "
                    f"{abs(target[2] - z):.2f} m vertically, outside its acceptance "
                    f"radius ({radius:g} m, {lim.nav_mc_alt_rad_m:g} m): PX4 would never reach it (too much "
                    "wind for the vehicle?)")
        if noisy:
            # the vehicle holds the waypoint as it would once reached (a held waypoint's setpoint does not
            # change when it is reached), so the flight is the same and only the hold's start moves. The
            # expectation is known once the estimate is inside for certain, or once the hold that follows
            # the reach would be over: what is left of it then comes too late to matter. A capture's hold
            # not given is the one converge will find from the reach (on a climb of a few metres the reach
            # stays uncertain for longer than that hold: waiting it out would fly a longer hold than the
            # one written into the mission)
            follows = held_s(float(hold_s[i]), CYCLE_S)
            expected = arrival + late * NAVIGATOR_PERIOD_S / 2.0
            while True:
                if converged_at == math.inf and converged(target):
                    converged_at = m.t
                # on the cycle nearest to it: the hold's end is checked once a cycle, and a reach between two
                # cycles would end it at the next one, half a cycle late on average (counted back from the
                # model's clock, on whose sums the holds' ends are compared)
                arrival = m.t - CYCLE_S * round((m.t - expected) / CYCLE_S)
                if inspection:
                    follows = held_s(float(settle_s[i]) if settle_s is not None
                                     else settle_from(arrival, converged_at), CYCLE_S)
                outside = min(outside, 1.0 - inside_share(target, radius))
                if outside <= ACCEPTANCE_CERTAIN or m.t >= arrival + follows - 1e-9 or m.t >= deadline:
                    break
                expected += outside * CYCLE_S
                m.cycle(target, None, None, yaw, i - 1, "hold")
        else:
            arrival = m.t + CYCLE_S * round(late * NAVIGATOR_PERIOD_S / 2.0 / CYCLE_S)
        out.arrival_s.append(arrival)
        previous = target
        completed = arrival  # the waypoint item (its position, its own hold, its yaw)
        if inspection:  # the waypoint's own hold, timed from entering the radius (mission_block.cpp)
            if settle_s is not None:
                settle = float(settle_s[i])
            else:
                settle = converge(target, yaw, i - 1, arrival, converged_at)
            held_until = arrival + held_s(settle, CYCLE_S)
            hold(target, yaw, held_until, i - 1)
            out.settle_s[i] = settle
            completed = max(m.t, held_until)
        if _yaw_error(m.yaw, yaw) > lim.mis_yaw_err_deg and m.t >= m.heading_good_s:
            # (before EKF2's in-flight heading alignment PX4 accepts any yaw: the turn goes on meanwhile)
            settle_yaw(target, yaw, i - 1, radius)
            completed = m.t
            passes = False
        if not passes and hold_s[i] > 0.0:
            # the delay item starts in the navigator cycle the waypoint item completes in
            hold(target, yaw, completed + held_s(float(hold_s[i]), CYCLE_S), i - 1)
        out.departure_s.append(m.t)
        if progress is not None and i % 20 == 0:
            progress(0.3 * i / max(n - 1, 1), f"autopilot model: waypoint {i}/{n - 1}")
    if roles[-1] != "landing" and n > 1:
        # the mission ends at its last waypoint: PX4 loiters there, so the flight ends at rest on it
        hold(p[-1], float(yaw_deg[-1]), math.inf, n - 2)
    if roles[-1] == "landing":
        land = p[-1]
        above = (land[0], land[1], m.vehicle()[2])
        m.scale_v = leg_speed(n - 2)
        m.settled_landing = m.at_rest() and reached(above, lim.nav_acc_rad_m)
        while not reached(above, lim.nav_acc_rad_m) and m.t < deadline:
            m.cycle(above, previous, None, None, n - 2, "fly")
        while m.vehicle()[2] > land[2] + 1e-6 and m.t < deadline:
            height = m.vehicle()[2] - land[2]
            down = _gradual(height, lim.land_alt2_m, lim.land_alt1_m, lim.land_speed_m_s, lim.down_m_s)
            if lim.land_crawl_m_s > 0.0 and height <= lim.land_alt3_m:
                down = lim.land_crawl_m_s
            m.cycle((land[0], land[1], land[2] - 50.0), None, None, None, n - 2, "land", down=down)
        _touch_down(m, land[2])
        out.arrival_s.append(m.t)
        out.departure_s.append(m.t)
    if m.t >= deadline:
        raise InputError(f"the mission does not finish within {max_flight_s:.0f} s of flight")
    return out


def _gradual(x: float, x_low: float, x_high: float, y_low: float, y_high: float) -> float:
    """PX4 ``math::gradual``: ``y_low`` below ``x_low``, ``y_high`` above ``x_high``, linear between."""
    if x <= x_low or x_high <= x_low:
        return y_low
    if x >= x_high:
        return y_high
    return y_low + (x - x_low) / (x_high - x_low) * (y_high - y_low)


def _touch_down(m: _Model, ground_z: float) -> None:
    """End the last cycle exactly on the ground: cut it where the descent crosses ``ground_z``."""
    o = m.out
    if len(o.t) < 2:
        return
    z1, z0 = o.p[-1][2], o.p[-2][2]
    if z1 < ground_z and z0 > ground_z:
        f = (z0 - ground_z) / (z0 - z1)
        t = o.t[-2] + f * (o.t[-1] - o.t[-2])
        v = as_xyz([a + f * (b - a) for a, b in zip(o.v[-2], o.v[-1], strict=True)])
        pos = (o.p[-1][0], o.p[-1][1], ground_z)
        o.t[-1], o.p[-1], o.v[-1] = t, pos, v
        m.t = t
