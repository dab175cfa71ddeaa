"""Multicopter flight dynamics and PX4-style cascaded controllers of the simulated vehicle.

Written independently of the trajectory predictor in ``services/calculation`` (they share no code, so a
comparison of the two means something). Frames: local NED metres centred on home, body FRD.

Cascade (as PX4's ``mc_pos_control``)::

    Setpoint --[Guidance: jerk/acc/speed-limited reference]--> (p_ref, v_ref, a_ref)
      --[position P]--> v_sp --[velocity PID]--> a_sp --[acc -> body z + collective]--> (b3_sp, T_sp)
      --[attitude: first-order lag, yaw rate limit]--> b3, yaw --[motors: lag + saturation]--> T
      --[rigid point mass: thrust + gravity + drag(air-relative) ]--> p, v

Wind is a seeded mean plus Ornstein-Uhlenbeck gusts; GPS and barometer noise are Gauss-Markov
processes; the battery discharges with the electrical power the thrust draws. All randomness comes
from the injected ``np.random.Generator``.

State layout (named once): ``position_ned_m (3,)``, ``velocity_ned_m_s (3,)``, ``body_z_ned (3,)``
(unit vector of the body z axis; thrust acts along ``-body_z_ned``), ``yaw_rad``, ``thrust`` (collective,
normalised 0..1), ``battery_remaining`` (0..1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from services.sim_vehicle.trajectory import PositionSmoothing, TrajectoryConstraints
from shared.px4_math import constrain_xy

__all__ = [
    "GRAVITY_M_S2",
    "Airframe",
    "ControlGains",
    "Dynamics",
    "Guidance",
    "GuidanceLimits",
    "SensorReading",
    "Setpoint",
    "WindModel",
    "body_z_yaw_to_rotation",
    "rotation_to_euler",
    "rotation_to_quaternion",
]

GRAVITY_M_S2 = 9.80665
ESTIMATE_SCATTER_TIME_CONSTANT_S = 1.5
ESTIMATE_SCATTER_Z_TIME_CONSTANT_S = 6.0
"""PX4's height estimate about its trajectory on SIH drifts slowly: correlation 0.9 after 1 s, 0.78 after 2 s,
0.4 after 5 s (session 14's full-rate ULogs)."""
"""Correlation time of PX4's estimate about its trajectory (SIH's full-rate ULogs: autocorrelation 0.4-0.9 at
1 s, 0.1-0.7 at 2 s)."""


@dataclass(frozen=True, slots=True)
class Airframe:
    """Physical parameters of the quadrotor (a 1.5 kg, 4S, 450 mm class frame)."""

    mass_kg: float = 1.5
    hover_thrust: float = 0.5  # collective that balances gravity (MPC_THR_HOVER)
    thrust_min: float = 0.05
    thrust_max: float = 1.0
    motor_time_constant_s: float = 0.04  # first-order lag of the collective thrust
    attitude_time_constant_s: float = 0.10  # first-order lag of the body z axis (the tilt)
    drag_linear_n_s_m: float = 0.10  # N per m/s of air-relative speed
    drag_quadratic_n_s2_m2: float = 0.06  # N per (m/s)^2
    drag_vertical_n_s_m: float | None = None  # linear drag along the vertical (None: drag_linear_n_s_m)
    battery_capacity_wh: float = 80.0
    battery_cells: int = 4
    hover_power_w: float = 180.0
    idle_power_w: float = 3.0
    estimate_scatter_xy_m: float = 0.0
    """SD per horizontal axis of the autopilot's position estimate about its trajectory, as PX4's time stretch
    sees it (a Gauss-Markov error with ESTIMATE_SCATTER_TIME_CONSTANT_S added to the vehicle's position for
    the trajectory generator only); 0: the vehicle's own position (the apm catalog's estimate_noise_xy_m)."""
    estimate_scatter_settled_xy_m: float = 0.0
    """The same on a landing straight down from a settled hover (``Setpoint.settled_estimate``)."""
    estimate_scatter_z_m: float = 0.0
    """SD of the autopilot's height estimate about the vehicle, as PX4's navigator sees it when it decides
    that a waypoint is reached (within NAV_MC_ALT_RAD; a Gauss-Markov error with
    ESTIMATE_SCATTER_Z_TIME_CONSTANT_S); 0: the vehicle's own height (the apm catalog's
    estimate_noise_z_m)."""


@dataclass(frozen=True, slots=True)
class GuidanceLimits:
    """Limits of the auto-mode trajectory generator, read from PX4 parameters (m, m/s, m/s^2, m/s^3,
    rad/s)."""

    speed_xy_m_s: float = 5.0  # MPC_XY_CRUISE (or a mission speed change)
    speed_up_m_s: float = 3.0  # MPC_Z_V_AUTO_UP
    speed_down_m_s: float = 1.5  # MPC_Z_V_AUTO_DN
    accel_xy_m_s2: float = 3.0  # MPC_ACC_HOR
    accel_up_m_s2: float = 4.0  # MPC_ACC_UP_MAX
    accel_down_m_s2: float = 3.0  # MPC_ACC_DOWN_MAX
    jerk_m_s3: float = 4.0  # MPC_JERK_AUTO
    yaw_rate_rad_s: float = math.radians(45.0)  # MPC_YAWRAUTO_MAX (v1.16)
    tilt_max_rad: float = math.radians(45.0)  # MPC_TILTMAX_AIR
    speed_xy_max_m_s: float = 12.0  # MPC_XY_VEL_MAX (also the velocity setpoint's horizontal bound)
    vel_up_max_m_s: float = 3.0  # MPC_Z_VEL_MAX_UP: the velocity setpoint's climb bound
    vel_down_max_m_s: float = 1.8  # max(MPC_Z_VEL_MAX_DN, 1.2 MPC_Z_V_AUTO_DN): its descent bound
    accept_xy_m: float = 2.0  # NAV_ACC_RAD
    accept_z_m: float = 0.8  # NAV_MC_ALT_RAD
    traj_p: float = 0.5  # MPC_XY_TRAJ_P
    xy_err_max_m: float = 2.0  # MPC_XY_ERR_MAX

    def constraints(self) -> TrajectoryConstraints:
        """The trajectory generator's view of these limits."""
        return TrajectoryConstraints(
            cruise_m_s=self.speed_xy_m_s, vel_max_xy_m_s=self.speed_xy_max_m_s,
            acc_xy_m_s2=self.accel_xy_m_s2, jerk_m_s3=self.jerk_m_s3, vel_up_m_s=self.speed_up_m_s,
            vel_down_m_s=self.speed_down_m_s, acc_up_m_s2=self.accel_up_m_s2,
            acc_down_m_s2=self.accel_down_m_s2, xy_accept_m=self.accept_xy_m,
            z_accept_m=self.accept_z_m, traj_p=self.traj_p, xy_err_max_m=self.xy_err_max_m,
        )


@dataclass(frozen=True, slots=True)
class ControlGains:
    """Cascade gains (PX4 parameter names in comments)."""

    pos_xy_p: float = 0.95  # MPC_XY_P
    pos_z_p: float = 1.0  # MPC_Z_P
    vel_xy_p: float = 1.8  # MPC_XY_VEL_P_ACC
    vel_xy_i: float = 0.4  # MPC_XY_VEL_I_ACC
    vel_xy_d: float = 0.2  # MPC_XY_VEL_D_ACC
    vel_z_p: float = 4.0  # MPC_Z_VEL_P_ACC
    vel_z_i: float = 2.0  # MPC_Z_VEL_I_ACC
    vel_z_d: float = 0.0  # MPC_Z_VEL_D_ACC


@dataclass(frozen=True, slots=True)
class Setpoint:
    """What the navigator asks of the position controller.

    ``position_ned_m`` is the target the guidance moves the reference to; ``previous_ned_m`` and
    ``next_ned_m`` are the waypoints before and after it (PX4's position-setpoint triplet; ``None``: none,
    so the reference stops at the target). ``yaw_rad`` ``None`` keeps the current heading. Speeds are the
    limits for this leg (cruise, climb, descent) in m/s.
    """

    position_ned_m: tuple[float, float, float]
    yaw_rad: float | None = None
    speed_xy_m_s: float | None = None
    speed_up_m_s: float | None = None
    speed_down_m_s: float | None = None
    previous_ned_m: tuple[float, float, float] | None = None
    next_ned_m: tuple[float, float, float] | None = None
    acc_up_m_s2: float | None = None
    """A lower climb acceleration than the guidance's (PX4's take-off below MPC_LAND_ALT1)."""
    z_at_vehicle: bool = False
    """Keep the reference's height on the vehicle's (PX4's take-off below MPC_LAND_ALT1)."""
    settled_estimate: bool = False
    """The estimate scatters as about a settled hover (a landing straight down from one)."""


@dataclass(frozen=True, slots=True)
class SensorReading:
    """What the GPS and barometer report, with noise (NED m, m/s; AMSL offsets added by the caller)."""

    gps_position_ned_m: tuple[float, float, float]
    gps_velocity_ned_m_s: tuple[float, float, float]
    baro_down_m: float
    eph_m: float
    epv_m: float
    satellites: int
    fix_type: int


class WindModel:
    """Seeded wind: a constant mean plus Ornstein-Uhlenbeck gusts per axis (NED m/s).

    Parameters
    ----------
    mean_ned_m_s
        Mean wind velocity (the direction the air moves towards), NED m/s.
    gust_std_m_s
        Stationary standard deviation of the gusts, m/s (0: steady wind).
    gust_time_constant_s
        Correlation time of the gusts, s.
    rng
        The random generator (injected, seeded by the caller).
    """

    def __init__(
        self,
        mean_ned_m_s: tuple[float, float, float],
        gust_std_m_s: float,
        gust_time_constant_s: float,
        rng: np.random.Generator,
    ) -> None:
        self._mean = np.asarray(mean_ned_m_s, dtype=float)
        self._std = float(gust_std_m_s)
        self._tau = float(gust_time_constant_s)
        self._rng = rng
        self._gust = np.zeros(3)

    def step(self, dt_s: float) -> np.ndarray:
        """Advance the gusts by *dt_s* and return the wind velocity NED m/s, shape (3,)."""
        if self._std > 0.0:
            a = math.exp(-dt_s / self._tau)
            self._gust = a * self._gust + self._std * math.sqrt(1.0 - a * a) * self._rng.standard_normal(3)
            self._gust[2] *= 0.3  # vertical gusts are weaker near the ground
        return self._mean + self._gust


def body_z_yaw_to_rotation(body_z_ned: np.ndarray, yaw_rad: float) -> np.ndarray:
    """Rotation body FRD -> NED (3, 3) from the body z axis and a yaw (PX4's ``bodyzToAttitude``)."""
    z = body_z_ned / np.linalg.norm(body_z_ned)
    y_c = np.array([-math.sin(yaw_rad), math.cos(yaw_rad), 0.0])
    x = np.cross(y_c, z)
    n = np.linalg.norm(x)
    x = np.array([1.0, 0.0, 0.0]) if n < 1e-9 else x / n
    y = np.cross(z, x)
    return np.column_stack((x, y, z))


def rotation_to_euler(r: np.ndarray) -> tuple[float, float, float]:
    """Roll, pitch, yaw (rad, ZYX) of a body->NED rotation."""
    roll = math.atan2(r[2, 1], r[2, 2])
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    yaw = math.atan2(r[1, 0], r[0, 0])
    return roll, pitch, yaw


def rotation_to_quaternion(r: np.ndarray) -> tuple[float, float, float, float]:
    """Hamilton quaternion (w, x, y, z) of a body->NED rotation, w >= 0."""
    tr = r[0, 0] + r[1, 1] + r[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif r[0, 0] > r[1, 1] and r[0, 0] > r[2, 2]:
        s = math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2]) * 2.0
        q = ((r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif r[1, 1] > r[2, 2]:
        s = math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2]) * 2.0
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s)
    else:
        s = math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1]) * 2.0
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s)
    return q if q[0] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def _lag(dt_s: float, time_constant_s: float) -> float:
    """The share of the way to its setpoint a first-order lag goes in ``dt_s`` (1: no lag)."""
    return 1.0 - math.exp(-dt_s / time_constant_s) if time_constant_s > 0.0 else 1.0


def _gauss_markov(value: float | np.ndarray, sd: float, time_constant_s: float, dt_s: float,
                  rng: np.random.Generator, size: int | None = None) -> float | np.ndarray:
    """One step of a first-order Gauss-Markov error of standard deviation ``sd`` (the estimate's scatter)."""
    phi = math.exp(-dt_s / time_constant_s)
    return phi * value + rng.normal(0.0, sd * math.sqrt(1.0 - phi * phi), size)


def _wrap_pi(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


class Guidance:
    """The auto-mode reference the position controller tracks: PX4's trajectory generator
    (:class:`~services.sim_vehicle.trajectory.PositionSmoothing`) driven by the navigator's setpoints.
    """

    def __init__(self, limits: GuidanceLimits) -> None:
        self.limits = limits
        self._gen = PositionSmoothing(limits.constraints())
        self.position_ned_m = np.zeros(3)
        self.velocity_ned_m_s = np.zeros(3)
        self.accel_ned_m_s2 = np.zeros(3)

    def set_limits(self, limits: GuidanceLimits) -> None:
        if limits != self.limits:
            self.limits = limits
            self._gen.set_constraints(limits.constraints())

    def reset(self, position_ned_m: np.ndarray, velocity_ned_m_s: np.ndarray) -> None:
        """Restart the reference at the vehicle's state (on arming and on mode changes)."""
        self._gen.reset(tuple(float(x) for x in position_ned_m), tuple(float(x) for x in velocity_ned_m_s))
        self.position_ned_m = np.array(position_ned_m, dtype=float)
        self.velocity_ned_m_s = np.array(velocity_ned_m_s, dtype=float)
        self.accel_ned_m_s2 = np.zeros(3)

    def step(self, setpoint: Setpoint, dt_s: float, vehicle_position_ned_m: np.ndarray | None = None) -> None:
        """Advance the reference by *dt_s* towards *setpoint*."""
        vehicle = self.position_ned_m if vehicle_position_ned_m is None else vehicle_position_ned_m
        self._gen.step(
            (float(vehicle[0]), float(vehicle[1]), float(vehicle[2])),
            setpoint.previous_ned_m,
            setpoint.position_ned_m,
            setpoint.next_ned_m,
            dt_s,
            cruise_m_s=setpoint.speed_xy_m_s,
            vel_up_m_s=setpoint.speed_up_m_s,
            vel_down_m_s=setpoint.speed_down_m_s,
            acc_up_m_s2=setpoint.acc_up_m_s2,
            z_at_vehicle=setpoint.z_at_vehicle,
        )
        self.position_ned_m = np.array(self._gen.position)
        self.velocity_ned_m_s = np.array(self._gen.velocity)
        self.accel_ned_m_s2 = np.array(self._gen.acceleration)


@dataclass(slots=True)
class _Integrators:
    vel_xy: np.ndarray = field(default_factory=lambda: np.zeros(2))
    vel_z: float = 0.0


class Dynamics:
    """The vehicle model with its controllers; one :meth:`step` per simulation tick.

    Parameters
    ----------
    rng
        Seeded random generator for wind gusts and sensor noise.
    airframe, limits, gains
        Physical parameters, guidance limits, controller gains.
    wind
        The wind model (``None``: still air).
    """

    def __init__(
        self,
        rng: np.random.Generator,
        airframe: Airframe | None = None,
        limits: GuidanceLimits | None = None,
        gains: ControlGains | None = None,
        wind: WindModel | None = None,
    ) -> None:
        self.rng = rng
        self.airframe = airframe or Airframe()
        af = self.airframe
        vertical = af.drag_linear_n_s_m if af.drag_vertical_n_s_m is None else af.drag_vertical_n_s_m
        self._drag_linear = np.array([af.drag_linear_n_s_m, af.drag_linear_n_s_m, vertical])
        self._lags: tuple[float, float, float] = (0.0, 1.0, 1.0)  # (tick, motor share, attitude share)
        self.gains = gains or ControlGains()
        self.guidance = Guidance(limits or GuidanceLimits())
        self.wind = wind
        self.position_ned_m = np.zeros(3)
        self.velocity_ned_m_s = np.zeros(3)
        self.accel_ned_m_s2 = np.zeros(3)
        self.body_z_ned = np.array([0.0, 0.0, 1.0])
        self.yaw_rad = 0.0
        self.yaw_rate_rad_s = 0.0
        self.thrust = 0.0
        self.battery_remaining = 1.0
        self.energy_used_wh = 0.0
        self.power_w = 0.0
        self.armed = False
        self.on_ground = True
        self.wind_ned_m_s = np.zeros(3)
        self._int = _Integrators()
        self._prev_vel_err = np.zeros(3)
        self._gps_err = np.zeros(3)
        self._baro_err = 0.0
        self._scatter = np.zeros(3)
        self._was_settled = False
        # its own stream, seeded from the vehicle's generator only when the airframe has a scatter (without
        # one every other noise draw is as it was)
        self._scatter_rng = (np.random.default_rng(int(rng.integers(0, 2**32)))
                             if af.estimate_scatter_xy_m > 0.0 else None)
        self._height_error_m = 0.0
        self._height_rng = (np.random.default_rng(int(rng.integers(0, 2**32)))
                            if af.estimate_scatter_z_m > 0.0 else None)

    # ------------------------------------------------------------------ control
    @property
    def limits(self) -> GuidanceLimits:
        return self.guidance.limits

    def set_limits(self, limits: GuidanceLimits) -> None:
        """Replace the guidance limits (after a parameter change)."""
        self.guidance.set_limits(limits)

    def reset_reference(self) -> None:
        """Restart the guidance reference and the integrators at the current state."""
        self.guidance.reset(self.position_ned_m, self.velocity_ned_m_s if not self.on_ground else np.zeros(3))
        self._int = _Integrators()
        self._prev_vel_err = np.zeros(3)

    def _control(self, setpoint: Setpoint, dt_s: float) -> tuple[np.ndarray, float, float]:
        """Cascade: returns (desired body z NED, desired collective, desired yaw)."""
        g = self.gains
        lim = self.limits
        ref = self.guidance
        estimate = self.position_ned_m + self._estimate_scatter(dt_s, setpoint.settled_estimate)
        ref.step(setpoint, dt_s, estimate)
        # position P with velocity feed-forward, bounded as PositionControl::_positionControl bounds it:
        # horizontally the correction before the feed-forward, vertically by the controller's limits
        # (MulticopterPositionControl::setVelocityLimits, FlightTaskAuto::_updateTrajConstraints)
        pos_err = ref.position_ned_m - self.position_ned_m
        corr = (g.pos_xy_p * pos_err[0], g.pos_xy_p * pos_err[1])
        ff = ref.velocity_ned_m_s
        vx, vy = constrain_xy(corr, (float(ff[0]), float(ff[1])), lim.speed_xy_max_m_s)
        vz = float(ff[2]) + g.pos_z_p * pos_err[2]
        v_sp = np.array([vx, vy, min(max(vz, -lim.vel_up_max_m_s), lim.vel_down_max_m_s)])
        # velocity PID with acceleration feed-forward
        vel_err = v_sp - self.velocity_ned_m_s
        d_err = (vel_err - self._prev_vel_err) / dt_s
        self._prev_vel_err = vel_err
        a_sp = ref.accel_ned_m_s2.copy()
        a_sp[0:2] += g.vel_xy_p * vel_err[0:2] + g.vel_xy_i * self._int.vel_xy + g.vel_xy_d * d_err[0:2]
        a_sp[2] += g.vel_z_p * vel_err[2] + g.vel_z_i * self._int.vel_z + g.vel_z_d * d_err[2]
        # acceleration -> thrust vector, tilt-limited (PX4 limits tilt, keeping the vertical component)
        f = a_sp - np.array([0.0, 0.0, GRAVITY_M_S2])  # specific force the thrust must provide
        f[2] = min(f[2], -0.2 * GRAVITY_M_S2)
        fxy = math.hypot(f[0], f[1])
        max_xy = -f[2] * math.tan(lim.tilt_max_rad)
        saturated_xy = fxy > max_xy
        if saturated_xy:
            f[0:2] *= max_xy / fxy
        thrust_sp = float(np.linalg.norm(f)) * self.airframe.hover_thrust / GRAVITY_M_S2
        saturated_z = not self.airframe.thrust_min <= thrust_sp <= self.airframe.thrust_max
        # anti-windup: integrate only when the output is not saturated
        if not saturated_xy:
            # bounded by what it may ask for (PX4 bounds it through its anti-windup): a tilt-limited
            # horizontal acceleration, and g vertically
            xy_max = GRAVITY_M_S2 * math.tan(lim.tilt_max_rad) / max(g.vel_xy_i, 1e-9)
            self._int.vel_xy = np.clip(self._int.vel_xy + vel_err[0:2] * dt_s, -xy_max, xy_max)
        if not saturated_z:
            z_max = GRAVITY_M_S2 / max(g.vel_z_i, 1e-9)
            self._int.vel_z = min(max(self._int.vel_z + vel_err[2] * dt_s, -z_max), z_max)
        body_z_sp = -f / float(np.linalg.norm(f))
        yaw_sp = self.yaw_rad if setpoint.yaw_rad is None else setpoint.yaw_rad
        return body_z_sp, thrust_sp, yaw_sp

    def _estimate_scatter(self, dt_s: float, settled: bool) -> np.ndarray:
        """The estimate's horizontal error about the vehicle that PX4's time stretch sees (NED, m): a
        Gauss-Markov process of the airframe's scatter (its settled one on a landing from a hover)."""
        if self._scatter_rng is None:
            return self._scatter
        af = self.airframe
        sd = af.estimate_scatter_settled_xy_m if settled else af.estimate_scatter_xy_m
        if settled and not self._was_settled:  # a calm estimate from the landing's start
            self._scatter[0:2] *= sd / max(af.estimate_scatter_xy_m, 1e-9)
        self._was_settled = settled
        self._scatter[0:2] = _gauss_markov(self._scatter[0:2], sd, ESTIMATE_SCATTER_TIME_CONSTANT_S, dt_s,
                                           self._scatter_rng, 2)
        return self._scatter

    def estimated_down_m(self) -> float:
        """The height (NED down, m) PX4's navigator decides on: the vehicle's, off by its estimate's error."""
        return float(self.position_ned_m[2]) + self._height_error_m

    def _drift_height_error(self, dt_s: float) -> None:
        if self._height_rng is None:
            return
        sd, tau = self.airframe.estimate_scatter_z_m, ESTIMATE_SCATTER_Z_TIME_CONSTANT_S
        self._height_error_m = float(_gauss_markov(self._height_error_m, sd, tau, dt_s, self._height_rng))

    # ------------------------------------------------------------------ physics
    def step(self, setpoint: Setpoint | None, dt_s: float) -> None:
        """Advance the vehicle by *dt_s*; ``setpoint`` ``None`` means motors off (disarmed)."""
        af = self.airframe
        wind = self.wind.step(dt_s) if self.wind is not None else np.zeros(3)
        self.wind_ned_m_s = wind
        self._drift_height_error(dt_s)
        if setpoint is None or not self.armed:
            thrust_sp, body_z_sp, yaw_sp = 0.0, np.array([0.0, 0.0, 1.0]), self.yaw_rad
        else:
            body_z_sp, thrust_sp, yaw_sp = self._control(setpoint, dt_s)
            thrust_sp = min(max(thrust_sp, af.thrust_min), af.thrust_max)
        # motors: first-order lag (exact over the tick for a setpoint held through it), then saturation
        if self._lags[0] != dt_s:
            self._lags = (dt_s, _lag(dt_s, af.motor_time_constant_s), _lag(dt_s, af.attitude_time_constant_s))
        self.thrust += (thrust_sp - self.thrust) * self._lags[1]
        self.thrust = min(max(self.thrust, 0.0), af.thrust_max)
        # attitude: body z follows its setpoint with a first-order lag; yaw rate-limited
        if not self.on_ground or self.thrust > af.hover_thrust * 0.5:
            bz = self.body_z_ned + (body_z_sp - self.body_z_ned) * self._lags[2]
            self.body_z_ned = bz / float(np.linalg.norm(bz))
            self._step_yaw(yaw_sp, dt_s)
        else:
            self.yaw_rate_rad_s = 0.0
        # translational dynamics: thrust + gravity + drag on the air-relative velocity
        thrust_acc = self.thrust * GRAVITY_M_S2 / af.hover_thrust
        v_air = self.velocity_ned_m_s - wind
        speed_air = float(np.linalg.norm(v_air))
        drag = -(self._drag_linear + af.drag_quadratic_n_s2_m2 * speed_air) * v_air / af.mass_kg
        acc = -thrust_acc * self.body_z_ned + np.array([0.0, 0.0, GRAVITY_M_S2]) + drag
        if self.on_ground:
            acc[0:2] = 0.0  # ground friction holds it until it lifts off
            if acc[2] > 0.0:
                acc[2] = 0.0
        self.accel_ned_m_s2 = acc
        v0 = self.velocity_ned_m_s
        self.velocity_ned_m_s = v0 + acc * dt_s
        if self.on_ground:
            self.velocity_ned_m_s[0:2] = 0.0
        # the acceleration is held through the tick: the position moves at the mean velocity
        self.position_ned_m = self.position_ned_m + 0.5 * (v0 + self.velocity_ned_m_s) * dt_s
        # ground contact at the home plane (flat terrain)
        if self.position_ned_m[2] >= 0.0:
            self.position_ned_m[2] = 0.0
            if self.velocity_ned_m_s[2] > 0.0:
                self.velocity_ned_m_s[2] = 0.0
            self.on_ground = thrust_acc < GRAVITY_M_S2 * 1.02
            if self.on_ground:
                self.velocity_ned_m_s[:] = 0.0
                self.body_z_ned = np.array([0.0, 0.0, 1.0])
        else:
            self.on_ground = False
        # battery: power grows with thrust^1.5 (momentum theory)
        if self.armed:
            self.power_w = af.hover_power_w * (self.thrust / af.hover_thrust) ** 1.5 + af.idle_power_w
        else:
            self.power_w = af.idle_power_w
        self.energy_used_wh += self.power_w * dt_s / 3600.0
        self.battery_remaining = max(0.0, 1.0 - self.energy_used_wh / af.battery_capacity_wh)

    def _step_yaw(self, yaw_sp: float, dt_s: float) -> None:
        """Turn towards ``yaw_sp`` at up to MPC_YAWRAUTO_MAX: PX4's mission heading is rate-limited only
        (``FlightTaskAuto::_limitYawRate``; MPC_YAWRAUTO_ACC shapes GotoControl's heading, not a
        mission's)."""
        err = _wrap_pi(yaw_sp - self.yaw_rad)
        step = math.copysign(min(abs(err), self.limits.yaw_rate_rad_s * dt_s), err)
        self.yaw_rate_rad_s = step / dt_s if dt_s > 0.0 else 0.0
        self.yaw_rad = _wrap_pi(self.yaw_rad + step)

    # ------------------------------------------------------------------ outputs
    def rotation(self) -> np.ndarray:
        """Body FRD -> NED rotation, shape (3, 3)."""
        return body_z_yaw_to_rotation(self.body_z_ned, self.yaw_rad)

    def battery_voltage_v(self) -> float:
        """Pack voltage under load: a linear cell curve 3.5..4.2 V plus a sag with power."""
        af = self.airframe
        cell = 3.5 + 0.7 * self.battery_remaining
        return af.battery_cells * cell - 0.002 * self.power_w

    def battery_current_a(self) -> float:
        """Pack current, A."""
        return self.power_w / max(self.battery_voltage_v(), 1.0)

    def sense(self, dt_s: float) -> SensorReading:
        """Advance the sensor error processes by *dt_s* and return noisy GPS and barometer readings."""
        a = math.exp(-dt_s / 5.0)
        drift = np.array([0.4, 0.4, 0.8]) * math.sqrt(1.0 - a * a)
        self._gps_err = a * self._gps_err + drift * self.rng.standard_normal(3)
        b = math.exp(-dt_s / 2.0)
        self._baro_err = b * self._baro_err + 0.15 * math.sqrt(1.0 - b * b) * float(
            self.rng.standard_normal()
        )
        pos = self.position_ned_m + self._gps_err
        vel = self.velocity_ned_m_s + 0.05 * self.rng.standard_normal(3)
        return SensorReading(
            gps_position_ned_m=(float(pos[0]), float(pos[1]), float(pos[2])),
            gps_velocity_ned_m_s=(float(vel[0]), float(vel[1]), float(vel[2])),
            baro_down_m=float(self.position_ned_m[2] + self._baro_err),
            eph_m=0.8,
            epv_m=1.2,
            satellites=14,
            fix_type=3,
        )
