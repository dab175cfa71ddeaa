"""QR-AIDL-style instructions: the mission as laws on (v_x, v_y, v_z, psi), each with its end time.

The laws come from :mod:`.autopilot`, the model of how PX4 v1.16 flies the translated mission (its
navigator and its jerk-limited trajectory generator, cycle by cycle). Each cycle of the model is one
translation *piece* with constant jerk per axis (``p = p0 + v0 tau + a0 tau^2/2 + j tau^3/6``, the cubic
through the cycle's end states) and one yaw piece at a constant rate; consecutive cycles of the same kind on
the same leg make one :class:`Instruction`: the paper's horizontal / vertical / 3D speed laws (phases
accelerate, cruise, decelerate), ``hover`` (hold), ``land_descent`` and the ``yaw`` law (turn, hold).
Position and velocity are continuous across pieces (each ends in the state the next one starts from),
and so is the yaw (its rate steps from cycle to cycle, as PX4's rate-limited heading setpoint does);
acceleration is continuous up to the cubic's fit inside one 20 ms cycle.

Frames: a plan's route carries its waypoints as the autopilot will have them (:class:`VehicleFrame`:
the uploaded degE7 coordinates in PX4's spherical map projection about home); the model flies those, so
each leg is as long as PX4 makes it (a few millimetres per metre off the plan's), and its cycles are
mapped back to the plan's metres.

Limits: speeds and accelerations are those of the guidance, capped by the APM; then on each leg, under
the mean wind of the leg, the speed is reduced until steady flight needs at most ``1 -
THRUST_RESERVE_FRACTION`` of the maximum thrust and of the tilt limit; every reduction is reported as a
warning. The accelerations stay PX4's (it does not lower them in wind; measured against the simulated
vehicle, lowering them made the prediction worse, up to 14 m RMS in a 5 m/s wind): when accelerating or
braking at rest or at the leg's highest speed needs more than the full limits (the force is affine in
speed and acceleration and the limit set convex, so these corners cover every state of the leg), a
warning says the vehicle will lag there, and the samples beyond a limit are flagged.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from services.calculation.prediction.apm import GRAVITY_M_S2, ApmModel
from services.calculation.prediction.autopilot import AutopilotLimits, VehicleTracking, brake_speed, fly
from services.calculation.prediction.guidance import GuidanceParams
from services.calculation.prediction.weather import WeatherModel
from shared.px4_math import descent_velocity_bound

__all__ = [
    "THRUST_RESERVE_FRACTION",
    "Instruction",
    "InstructionSet",
    "Route",
    "VehicleFrame",
    "build_instructions",
]

FloatArray = NDArray[np.float64]
THRUST_RESERVE_FRACTION = 0.1
"""Share of the maximum thrust kept for control authority when speeds are chosen."""
_EPS = 1e-9


@dataclass(frozen=True, slots=True)
class VehicleFrame:
    """Where the autopilot flies the waypoints: its own local frame (east, north, up from its home, m),
    from the coordinates it is sent. ``to_plan`` (3, 3) takes a displacement in it to the plan's metres
    (PX4's sphere makes its metres a few parts per thousand off, differently north and east)."""

    positions_m: FloatArray
    to_plan: FloatArray


@dataclass(frozen=True, slots=True)
class Route:
    """The flight plan as arrays: ``positions_enu_m (N, 3)``, ``yaw_deg (N,)`` compass, ``hold_s (N,)``,
    ``roles`` (``takeoff`` / ``inspection`` / ``via`` / ``landing``); ``vehicle``: the same waypoints
    in the autopilot's frame (``None``: the vehicle flies the plan's metres)."""

    positions_enu_m: FloatArray
    yaw_deg: FloatArray
    hold_s: FloatArray
    roles: tuple[str, ...]
    vehicle: VehicleFrame | None = None


@dataclass(frozen=True, slots=True)
class Instruction:
    """One law with its validity interval: ``law`` is ``horizontal_speed``, ``vertical_speed``,
    ``speed_3d``, ``hover``, ``land_descent`` or ``yaw``; ``phase`` is ``accelerate``, ``cruise``,
    ``decelerate``, ``hold``, ``blend`` or ``turn``; ``leg`` indexes the plan's legs."""

    law: str
    phase: str
    leg: int
    t_start_s: float
    t_end_s: float
    detail: str = ""


@dataclass(slots=True)
class InstructionSet:
    """Everything the integrator needs; piece arrays are one row per piece, sorted by start time."""

    instructions: list[Instruction] = field(default_factory=list)
    # translation pieces: start time, and per axis (ENU) position, velocity, acceleration, jerk
    t0: FloatArray = field(default_factory=lambda: np.zeros(0))
    p0: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    v0: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    a0: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    jerk: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    instr: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    # yaw pieces (unwrapped compass degrees)
    yt0: FloatArray = field(default_factory=lambda: np.zeros(0))
    y0: FloatArray = field(default_factory=lambda: np.zeros(0))
    r0: FloatArray = field(default_factory=lambda: np.zeros(0))
    yacc: FloatArray = field(default_factory=lambda: np.zeros(0))
    yjerk: FloatArray = field(default_factory=lambda: np.zeros(0))
    yinstr: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    end_s: float = 0.0
    arrival_s: list[float] = field(default_factory=list)
    """Per waypoint: the time it is reached (first waypoint: 0)."""
    departure_s: list[float] = field(default_factory=list)
    settle_s: list[float] = field(default_factory=list)
    """Per waypoint: an inspection waypoint's own hold before its captures (NAV_WAYPOINT param 1, s)."""
    warnings: list[str] = field(default_factory=list)


@dataclass(frozen=True, slots=True)
class _Limits:
    cruise: float
    up: float
    down: float
    acc_h: float
    acc_up: float
    acc_down: float
    jerk: float
    yaw_rate: float
    tilt_rad: float
    tko_speed: float
    land_speed: float


def _limits(g: GuidanceParams, apm: ApmModel, warnings: list[str]) -> _Limits:
    def cap(name: str, requested: float, limit: float, what: str) -> float:
        if requested > limit + _EPS:
            warnings.append(f"{name} {requested:g} exceeds the vehicle's {what} {limit:g}: "
                            f"reduced to {limit:g}")
            return limit
        return requested

    cruise = cap("MPC_XY_CRUISE", min(g.mpc_xy_cruise_m_s, g.mpc_xy_vel_max_m_s), apm.max_speed_h_m_s,
                 "max horizontal speed (m/s)")
    up = cap("MPC_Z_V_AUTO_UP", g.mpc_z_v_auto_up_m_s, apm.max_speed_up_m_s, "max climb speed (m/s)")
    down = cap("MPC_Z_V_AUTO_DN", g.mpc_z_v_auto_dn_m_s, apm.max_speed_down_m_s, "max descent speed (m/s)")
    acc_h = cap("MPC_ACC_HOR", g.mpc_acc_hor_m_s2, apm.max_acc_m_s2, "max acceleration (m/s^2)")
    acc_up = cap("MPC_ACC_UP_MAX", g.mpc_acc_up_max_m_s2, apm.max_acc_m_s2, "max acceleration (m/s^2)")
    acc_dn = cap("MPC_ACC_DOWN_MAX", g.mpc_acc_down_max_m_s2, apm.max_acc_m_s2, "max acceleration (m/s^2)")
    yaw_rate = cap("MPC_YAWRAUTO_MAX", g.mpc_yawrauto_max_deg_s, apm.max_yaw_rate_deg_s,
                   "max yaw rate (deg/s)")
    tilt = min(g.mpc_tiltmax_air_deg, apm.max_tilt_deg)
    tko = min(g.mpc_tko_speed_m_s, up)
    return _Limits(cruise, up, down, acc_h, acc_up, acc_dn, g.mpc_jerk_auto_m_s3, yaw_rate,
                   math.radians(tilt), tko,
                   min(g.mpc_land_speed_m_s, down))


def _force_ok(apm: ApmModel, u: FloatArray, v: float, a: float, wind: FloatArray, tilt_rad: float,
              share: float = 1.0) -> str | None:
    """None if the thrust for speed ``v`` and accelerations ``+-a`` along ``u`` stays within ``share`` of
    the tilt limit and of the maximum thrust, else the limit hit."""
    drag = np.array([apm.k_s_n_s_m, apm.k_s_n_s_m, apm.k_u_n_s_m])
    t_max = share * apm.max_thrust_n
    tilt_rad = share * tilt_rad
    for w in np.atleast_2d(wind):
        for sgn in (1.0, -1.0):
            f = apm.mass_kg * sgn * a * u + drag * (v * u - w)
            f[2] += apm.weight_n
            if f[2] <= 0 or math.atan2(math.hypot(f[0], f[1]), f[2]) > tilt_rad:
                return "tilt limit"
            if float(np.linalg.norm(f)) > t_max:
                return "maximum rotor speed"
    return None




class _LegLimits:
    """Per leg, the factor on the speed the vehicle's thrust and tilt allow under the wind (the
    accelerations are PX4's own on every leg: only checked and warned about)."""

    def __init__(self, route: Route, lim: _Limits, apm: ApmModel, weather: WeatherModel, warnings: list[str]
                 ) -> None:
        self.r, self.lim, self.apm, self.wm, self.warnings = route, lim, apm, weather, warnings
        self._cache: dict[int, float] = {}

    def __call__(self, leg: int) -> float:
        if leg not in self._cache:
            self._cache[leg] = self._compute(leg)
        return self._cache[leg]

    def _compute(self, leg: int) -> float:
        p = self.r.positions_enu_m
        a, b = np.asarray(p[leg], float), np.asarray(p[min(leg + 1, len(p) - 1)], float)
        d = b - a
        length = float(np.linalg.norm(d))
        u = d / length if length > 1e-6 else np.array([0.0, 0.0, 1.0])
        lim = self.lim
        ch, cz = math.hypot(u[0], u[1]), u[2]
        vz, az = (lim.up, lim.acc_up) if cz > 0 else (lim.down, lim.acc_down)
        v = min(lim.cruise / ch if ch > 1e-6 else math.inf, vz / abs(cz) if abs(cz) > 1e-6 else math.inf)
        acc = min(lim.acc_h / ch if ch > 1e-6 else math.inf, az / abs(cz) if abs(cz) > 1e-6 else math.inf)
        return self._reduce(leg, u, v, acc, float(min(a[2], b[2])), float(max(a[2], b[2])), length) / v

    def _reduce(self, leg: int, u: FloatArray, v: float, a: float, z0: float, z1: float, length: float
                ) -> float:
        """The speed along ``u`` reduced until steady flight fits, with the acceleration ``a`` checked (see
        the module docstring)."""
        apm, tilt = self.apm, self.lim.tilt_rad
        wind = self.wm.worst_mean_wind_m_s(np.array([z0, z1, max(z0, z1)]))
        if (why := _force_ok(apm, u, 0.0, 0.0, wind, tilt)) is not None:
            self.warnings.append(
                f"leg {leg}: the vehicle cannot hold its position against the wind "
                f"{np.round(wind[-1], 2).tolist()} m/s ({why}); the prediction flags the samples")
            return v
        keep = 1 - THRUST_RESERVE_FRACTION
        v_ok = v
        if (why := _force_ok(apm, u, v, 0.0, wind, tilt, keep)) is not None:
            lo, hi = 0.0, v
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if _force_ok(apm, u, mid, 0.0, wind, tilt, keep) is None else (lo, mid)
            v_ok = max(lo, 0.05)
            self.warnings.append(f"leg {leg}: speed (m/s) reduced from {v:.2f} to {v_ok:.2f} ({why})")
        # PX4 keeps MPC_ACC_HOR and its vertical limits whatever the wind: the trajectory is not slowed
        # (lowering the acceleration would even speed up PX4's creep into a small radius); the vehicle
        # saturates its tilt or thrust for a moment and lags, and those samples are flagged. Warn when
        # that is to be expected: accelerating or braking at rest or at the highest speed the leg reaches
        # (PX4's brake law caps a short leg's speed at the one that still stops in half of it).
        reached = min(v_ok, brake_speed(self.lim.jerk, a, 0.5 * length, 0.0))
        why = _force_ok(apm, u, reached, a, wind, tilt) or _force_ok(apm, u, 0.0, a, wind, tilt)
        if why is not None:
            self.warnings.append(f"leg {leg}: accelerating or braking at {a:.2f} m/s^2 needs more than the "
                                 f"vehicle's {why}: expect it to lag its trajectory there")
        return v_ok


def _law(route: Route, leg: int, activity: str) -> str:
    if activity == "hold":
        return "hover"
    if activity == "land":
        return "land_descent"
    if activity == "takeoff":
        return "vertical_speed"
    p = route.positions_enu_m
    d = np.asarray(p[min(leg + 1, len(p) - 1)], float) - np.asarray(p[leg], float)
    h, z = math.hypot(d[0], d[1]), abs(d[2])
    if h < 1e-6:
        return "vertical_speed"
    return "horizontal_speed" if z < 1e-6 * max(h, 1.0) else "speed_3d"


def build_instructions(route: Route, guidance: GuidanceParams, apm: ApmModel, weather: WeatherModel,
                       progress=None, acceptance_radius_m: float | None = None, track: bool = True,
                       settle_s: Sequence[float] | None = None) -> InstructionSet:
    """Fly ``route`` with the autopilot model and cut its cycles into instructions (see the module
    docstring). ``acceptance_radius_m`` is the radius of inspection waypoints after long legs (default
    NAV_ACC_RAD), ``settle_s`` their holds (None: as long as the vehicle needs, kept in ``settle_s``);
    ``track`` models the vehicle following the trajectory through PX4's controllers against its drag
    (False, or a wind the vehicle cannot hold against: the vehicle is the trajectory)."""
    out = InstructionSet()
    lim = _limits(guidance, apm, out.warnings)
    g = guidance
    model_limits = AutopilotLimits(
        cruise_m_s=lim.cruise, vel_max_xy_m_s=max(g.mpc_xy_vel_max_m_s, lim.cruise), acc_xy_m_s2=lim.acc_h,
        jerk_m_s3=lim.jerk, up_m_s=lim.up, down_m_s=lim.down, acc_up_m_s2=lim.acc_up,
        acc_down_m_s2=lim.acc_down, yaw_rate_deg_s=lim.yaw_rate, tko_speed_m_s=lim.tko_speed,
        tko_ramp_s=g.mpc_tko_ramp_t_s, tko_ramp_start_m_s=-GRAVITY_M_S2 / g.mpc_z_vel_p_acc,
        land_speed_m_s=lim.land_speed, land_alt1_m=g.mpc_land_alt1_m,
        land_alt2_m=g.mpc_land_alt2_m, land_alt3_m=g.mpc_land_alt3_m,
        land_crawl_m_s=min(g.mpc_land_crwl_m_s, lim.down) if apm.distance_sensor else 0.0,
        nav_acc_rad_m=g.nav_acc_rad_m, nav_mc_alt_rad_m=g.nav_mc_alt_rad_m,
        mis_yaw_err_deg=g.mis_yaw_err_deg, traj_p=g.mpc_xy_traj_p)
    radius = g.nav_acc_rad_m if acceptance_radius_m is None else acceptance_radius_m
    heights = np.asarray(route.positions_enu_m, float)[:, 2] - float(route.positions_enu_m[0][2])
    wind = weather.mean_wind(np.array([max(float(np.median(heights)), 0.0)]))[0]
    legs = _LegLimits(route, lim, apm, weather, out.warnings)
    for leg in range(max(len(route.positions_enu_m) - 1, 1)):
        legs(leg)  # the wind checks (and their warnings) first
    holds_wind = not any("cannot hold its position against the wind" in w for w in out.warnings)
    tracking = None if not (track and holds_wind) else VehicleTracking(
        xy_p=g.mpc_xy_p, z_p=g.mpc_z_p, xy_vel_p=g.mpc_xy_vel_p_acc, xy_vel_i=g.mpc_xy_vel_i_acc,
        xy_vel_d=g.mpc_xy_vel_d_acc, z_vel_p=g.mpc_z_vel_p_acc, z_vel_i=g.mpc_z_vel_i_acc,
        z_vel_d=g.mpc_z_vel_d_acc, drag_xy_per_s=apm.k_s_n_s_m / apm.mass_kg,
        drag_z_per_s=apm.k_u_n_s_m / apm.mass_kg, xy_err_max_m=g.mpc_xy_err_max_m,
        attitude_time_constant_s=apm.attitude_time_constant_s,
        motor_time_constant_s=apm.motor_time_constant_s,
        tilt_max_deg=math.degrees(lim.tilt_rad), estimate_noise_xy_m=apm.estimate_noise_xy_m,
        estimate_noise_settled_xy_m=apm.estimate_noise_settled_xy_m,
        estimate_noise_z_m=apm.estimate_noise_z_m,
        vel_xy_max_m_s=g.mpc_xy_vel_max_m_s,
        vel_up_max_m_s=g.mpc_z_vel_max_up_m_s,
        vel_down_max_m_s=descent_velocity_bound(g.mpc_z_vel_max_dn_m_s, g.mpc_z_v_auto_dn_m_s),
        wind_enu_m_s=(float(wind[0]), float(wind[1]), float(wind[2])))
    vf = route.vehicle
    flown = fly(np.asarray(route.positions_enu_m if vf is None else vf.positions_m, float),
                np.asarray(route.yaw_deg, float), np.asarray(route.hold_s, float), route.roles, model_limits,
                radius, legs, progress, tracking=tracking, settle_s=settle_s)
    t = np.asarray(flown.t)
    pos, vel, acc = np.asarray(flown.p), np.asarray(flown.v), np.asarray(flown.a)
    if vf is not None:  # flown in the autopilot's frame: back to the plan's metres
        home = np.asarray(route.positions_enu_m[0], float)
        pos = home + (pos - vf.positions_m[0]) @ vf.to_plan.T
        vel, acc = vel @ vf.to_plan.T, acc @ vf.to_plan.T
    dt = np.diff(t)
    moving = dt > 1e-12
    h = np.where(moving, dt, 1.0)[:, None]
    # each cycle as the cubic through its end states (Hermite): position and velocity exactly continuous
    dp = pos[1:] - pos[:-1] - vel[:-1] * h
    dv = vel[1:] - vel[:-1]
    jerk = np.where(moving[:, None], (6.0 * dv * h - 12.0 * dp) / h**3, 0.0)
    acc0 = np.where(moving[:, None], (dv - jerk * h**2 / 2.0) / h, acc[:-1])
    # the heading is PX4's rate-limited setpoint: a constant rate within each cycle (piecewise linear)
    yaw = np.asarray(flown.yaw)
    cycle_rate = np.where(moving, np.diff(yaw) / h[:, 0], 0.0)
    # instructions: runs of cycles with the same leg, law and phase
    speed = np.linalg.norm(vel, axis=1)
    along = (np.einsum("ij,ij->i", acc[:-1] + acc[1:], vel[:-1] + vel[1:])
             / np.maximum(speed[:-1] + speed[1:], 1e-9))
    cycle_legs, acts = flown.leg, flown.activity  # (``legs`` are the limits per leg above)
    idx = np.zeros(len(dt), dtype=np.int64)
    yidx = np.zeros(len(dt), dtype=np.int64)
    laws: dict[tuple[int, str], str] = {}
    runs: list[list] = []  # [law, phase, leg, first cycle, last cycle] in the order they start
    last: tuple[int, str, str] | None = None
    ylast: tuple[int, str] | None = None
    run = yrun = -1
    for k in range(len(dt)):
        leg = max(cycle_legs[k + 1], 0)
        law = laws.get((leg, acts[k + 1]))
        if law is None:
            law = laws[(leg, acts[k + 1])] = _law(route, leg, acts[k + 1])
        if max(speed[k], speed[k + 1]) < 1e-3 and abs(along[k]) <= 0.02:
            law = "hover"  # a cycle at rest (the generator answers a new target one cycle later)
        if law == "hover":
            phase = "hold"
        else:
            phase = "accelerate" if along[k] > 0.02 else "decelerate" if along[k] < -0.02 else "cruise"
        key = (leg, law, phase)
        if key != last:
            runs.append([law, phase, leg, k, k])
            last, run = key, len(runs) - 1
        else:
            runs[run][4] = k
        idx[k] = run
        ykey = (leg, "turn" if abs(cycle_rate[k]) > 1e-9 else "hold")
        if ykey != ylast:
            runs.append(["yaw", ykey[1], leg, k, k])
            ylast, yrun = ykey, len(runs) - 1
        else:
            runs[yrun][4] = k
        yidx[k] = yrun
    out.instructions = [Instruction(law, phase, leg, float(t[first]), float(t[end + 1]))
                        for law, phase, leg, first, end in runs]
    # a last zero-length piece holds the final state
    out.t0 = t
    out.p0, out.v0 = pos, vel
    out.a0 = np.vstack([acc0, np.zeros((1, 3))])
    out.jerk = np.vstack([jerk, np.zeros((1, 3))])
    out.instr = np.append(idx, idx[-1] if len(idx) else 0)
    out.yt0, out.y0, out.r0 = t, yaw, np.append(cycle_rate, 0.0)
    out.yacc = np.zeros(len(t))
    out.yjerk = np.zeros(len(t))
    out.yinstr = np.append(yidx, yidx[-1] if len(yidx) else 0)
    out.end_s = float(t[-1])
    out.arrival_s, out.departure_s, out.settle_s = flown.arrival_s, flown.departure_s, flown.settle_s
    return out
