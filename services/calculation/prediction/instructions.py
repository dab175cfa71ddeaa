"""QR-AIDL-style instructions: each leg of the flight plan as laws on (v_x, v_y, v_z, psi) with end times.

A translation *piece* moves along a fixed unit direction ``u`` from a base point with a scalar law
``s(tau)``: either constant jerk (``s = s0 + v0 tau + a0 tau^2/2 + j tau^3/6``) or, for the landing blend,
an exponential (``s = s0 + (v0/k)(1 - exp(-k tau))``). A yaw piece has constant yaw acceleration. The
pieces of one leg are the paper's horizontal / vertical / 3D speed laws (accelerate, cruise, decelerate),
hover, and yaw law; they are stitched so that position, velocity and acceleration are continuous
(jerk-limited double-S profiles, PX4's ``VelocitySmoothing``), and yaw and yaw rate are continuous.

How PX4 v1.16 flies a mission (see :mod:`.guidance` for the parameters and sources) is followed:
vertical take-off, a stop at every waypoint where PX4's target speed is zero (hold time, altitude change,
any turn), the hold counted from entering the acceptance radius, the yaw turned from the start of the leg
and awaited before leaving, landing with the slow-down blend. Departures from PX4, all small and on the
side of a longer flight: the vehicle comes to rest before a hold ends even if the hold is shorter than
the braking time from the acceptance radius; horizontal corners without a hold are flown to a stop
(PX4 cuts them inside ``NAV_ACC_RAD`` at a reduced speed); a yaw turn runs to its end (PX4 accepts
``MIS_YAW_ERR``).

Limits: speeds and accelerations are those of the guidance, capped by the APM; then on each leg, under
the mean wind of the leg, the speed is reduced until steady flight needs at most ``1 -
THRUST_RESERVE_FRACTION`` of the maximum thrust and of the tilt limit, and the acceleration until
accelerating or braking at rest or at that speed stays within the full limits (the force is affine in
speed and acceleration and the limit set convex, so checking these corners covers every state of the
leg). Every reduction is reported as a warning.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from services.calculation.prediction.apm import ApmModel
from services.calculation.prediction.guidance import GuidanceParams
from services.calculation.prediction.weather import WeatherModel

__all__ = [
    "THRUST_RESERVE_FRACTION",
    "Instruction",
    "InstructionSet",
    "Route",
    "build_instructions",
    "double_s",
]

FloatArray = NDArray[np.float64]
THRUST_RESERVE_FRACTION = 0.1
"""Share of the maximum thrust kept for control authority when speeds are chosen."""
_EPS = 1e-9


@dataclass(frozen=True, slots=True)
class Route:
    """The flight plan as arrays: ``positions_enu_m (N, 3)``, ``yaw_deg (N,)`` compass, ``hold_s (N,)``,
    ``roles`` (``takeoff`` / ``inspection`` / ``via`` / ``landing``)."""

    positions_enu_m: FloatArray
    yaw_deg: FloatArray
    hold_s: FloatArray
    roles: tuple[str, ...]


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
    # translation pieces
    t0: list[float] = field(default_factory=list)
    base: list[tuple[float, float, float]] = field(default_factory=list)
    u: list[tuple[float, float, float]] = field(default_factory=list)
    s0: list[float] = field(default_factory=list)
    v0: list[float] = field(default_factory=list)
    a0: list[float] = field(default_factory=list)
    jerk: list[float] = field(default_factory=list)
    k: list[float] = field(default_factory=list)
    instr: list[int] = field(default_factory=list)
    # yaw pieces (unwrapped compass degrees)
    yt0: list[float] = field(default_factory=list)
    y0: list[float] = field(default_factory=list)
    r0: list[float] = field(default_factory=list)
    yacc: list[float] = field(default_factory=list)
    yinstr: list[int] = field(default_factory=list)
    end_s: float = 0.0
    arrival_s: list[float] = field(default_factory=list)
    """Per waypoint: the time it is reached (first waypoint: 0)."""
    departure_s: list[float] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)


# ------------------------------------------------------------------------------------ 1-D profiles


def _vel_change(dv: float, a: float, j: float) -> list[tuple[float, float]]:
    """Jerk phases ``(duration_s, jerk)`` for a rest-acceleration-to-rest-acceleration speed change."""
    if abs(dv) <= _EPS:
        return []
    sign = 1.0 if dv > 0 else -1.0
    dv = abs(dv)
    if dv >= a * a / j:
        tj, ta = a / j, dv / a - a / j
        return [(tj, sign * j), (ta, 0.0), (tj, -sign * j)]
    tj = math.sqrt(dv / j)
    return [(tj, sign * j), (tj, -sign * j)]


def _change_distance(v_from: float, v_to: float, a: float, j: float) -> float:
    """Distance covered by the jerk-limited change ``v_from -> v_to`` (symmetric profile: mean speed x time)."""
    return 0.5 * (v_from + v_to) * sum(d for d, _ in _vel_change(v_to - v_from, a, j))


def double_s(length_m: float, v0: float, v1: float, vmax: float, amax: float, jmax: float
             ) -> tuple[list[tuple[float, float, str]], float]:
    """Jerk-limited profile over ``length_m`` from speed ``v0`` to ``v1`` (acceleration zero at both ends).

    Returns
    -------
    phases : list of (duration_s, jerk_m_s3, phase)
        ``phase`` is ``accelerate``, ``cruise`` or ``decelerate``.
    peak_speed_m_s : float
        The highest speed reached (``vmax`` unless the leg is too short).
    """
    lo = max(v0, v1)
    dist = lambda vp: _change_distance(v0, vp, amax, jmax) + _change_distance(vp, v1, amax, jmax)  # noqa: E731
    if dist(vmax) <= length_m:
        vp = vmax
    elif dist(lo) >= length_m:
        vp = lo
    else:
        a, b = lo, vmax
        for _ in range(100):
            mid = 0.5 * (a + b)
            a, b = (mid, b) if dist(mid) <= length_m else (a, mid)
        vp = a
    cruise = max(length_m - dist(vp), 0.0) / vp if vp > _EPS else 0.0
    phases = [(d, jj, "accelerate") for d, jj in _vel_change(vp - v0, amax, jmax)]
    if cruise > _EPS:
        phases.append((cruise, 0.0, "cruise"))
    phases += [(d, jj, "decelerate") for d, jj in _vel_change(v1 - vp, amax, jmax)]
    return [p for p in phases if p[0] > _EPS], vp


def _max_entry_speed(length_m: float, v_exit: float, a: float, j: float, vmax: float) -> float:
    """Highest speed from which the jerk-limited change to ``v_exit`` fits in ``length_m``."""
    if _change_distance(vmax, v_exit, a, j) <= length_m:
        return vmax
    lo, hi = v_exit, vmax
    for _ in range(80):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _change_distance(mid, v_exit, a, j) <= length_m else (lo, mid)
    return lo


# ------------------------------------------------------------------------------------ the builder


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
    yaw_acc: float
    tilt_rad: float
    tko_speed: float
    tko_acc: float
    land_speed: float


def _limits(g: GuidanceParams, apm: ApmModel, warnings: list[str]) -> _Limits:
    def cap(name: str, requested: float, limit: float, what: str) -> float:
        if requested > limit + _EPS:
            warnings.append(f"{name} {requested:g} exceeds the vehicle's {what} {limit:g}: reduced to {limit:g}")
            return limit
        return requested

    cruise = cap("MPC_XY_CRUISE", min(g.mpc_xy_cruise_m_s, g.mpc_xy_vel_max_m_s), apm.max_speed_h_m_s,
                 "max horizontal speed (m/s)")
    up = cap("MPC_Z_V_AUTO_UP", g.mpc_z_v_auto_up_m_s, apm.max_speed_up_m_s, "max climb speed (m/s)")
    down = cap("MPC_Z_V_AUTO_DN", g.mpc_z_v_auto_dn_m_s, apm.max_speed_down_m_s, "max descent speed (m/s)")
    acc_h = cap("MPC_ACC_HOR", g.mpc_acc_hor_m_s2, apm.max_acc_m_s2, "max acceleration (m/s^2)")
    acc_up = cap("MPC_ACC_UP_MAX", g.mpc_acc_up_max_m_s2, apm.max_acc_m_s2, "max acceleration (m/s^2)")
    acc_dn = cap("MPC_ACC_DOWN_MAX", g.mpc_acc_down_max_m_s2, apm.max_acc_m_s2, "max acceleration (m/s^2)")
    yaw_rate = cap("MPC_YAWRAUTO_MAX", g.mpc_yawrauto_max_deg_s, apm.max_yaw_rate_deg_s, "max yaw rate (deg/s)")
    tilt = min(g.mpc_tiltmax_air_deg, apm.max_tilt_deg)
    tko = min(g.mpc_tko_speed_m_s, up)
    return _Limits(cruise, up, down, acc_h, acc_up, acc_dn, g.mpc_jerk_auto_m_s3, yaw_rate,
                   g.mpc_yawrauto_acc_deg_s2, math.radians(tilt), tko,
                   min(tko / g.mpc_tko_ramp_t_s, acc_up), min(g.mpc_land_speed_m_s, down))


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


class _Builder:
    def __init__(self, route: Route, g: GuidanceParams, apm: ApmModel, weather: WeatherModel) -> None:
        self.r, self.g, self.apm, self.wm = route, g, apm, weather
        self.out = InstructionSet()
        self.lim = _limits(g, apm, self.out.warnings)
        self.t = 0.0
        self.pos = np.asarray(route.positions_enu_m[0], dtype=float)
        self.yaw = float(route.yaw_deg[0])
        self.yaw_free_at = 0.0
        self._add_yaw_piece(0.0, self.yaw, 0.0, 0.0, self._instr("yaw", "hold", 0, 0.0, 0.0))
        # a zero-length hover so a plan without motion still has a law at t = 0 (later pieces win ties)
        self._add_piece(self.pos, np.zeros(3), 0.0, 0.0, 0.0, 0.0, 0.0, self._instr("hover", "hold", 0, 0.0, 0.0))

    # -- low level
    def _instr(self, law: str, phase: str, leg: int, t0: float, t1: float, detail: str = "") -> int:
        self.out.instructions.append(Instruction(law, phase, leg, float(t0), float(t1), detail))
        return len(self.out.instructions) - 1

    def _add_piece(self, base: FloatArray, u: FloatArray, s0: float, v0: float, a0: float, j: float, k: float,
                   idx: int) -> None:
        o = self.out
        o.t0.append(self.t)
        o.base.append(tuple(base))
        o.u.append(tuple(u))
        o.s0.append(s0)
        o.v0.append(v0)
        o.a0.append(a0)
        o.jerk.append(j)
        o.k.append(k)
        o.instr.append(idx)

    def _add_yaw_piece(self, t0: float, y0: float, r0: float, acc: float, idx: int) -> None:
        o = self.out
        o.yt0.append(t0)
        o.y0.append(y0)
        o.r0.append(r0)
        o.yacc.append(acc)
        o.yinstr.append(idx)

    def _warn_reduce(self, leg: int, what: str, req: float, got: float, reason: str) -> None:
        self.out.warnings.append(f"leg {leg}: {what} reduced from {req:.2f} to {got:.2f} ({reason})")

    def _wind_for(self, z0: float, z1: float) -> FloatArray:
        return self.wm.worst_mean_wind_m_s(np.array([z0, z1, max(z0, z1)]))

    def _dynamic_limits(self, leg: int, u: FloatArray, v: float, a: float, z0: float, z1: float
                        ) -> tuple[float, float]:
        """Reduce (speed, acceleration) along ``u`` until the thrust fits (see module docstring)."""
        apm, tilt, wind = self.apm, self.lim.tilt_rad, self._wind_for(z0, z1)
        if (why := _force_ok(apm, u, 0.0, 0.0, wind, tilt)) is not None:
            self.out.warnings.append(
                f"leg {leg}: the vehicle cannot hold its position against the wind "
                f"{np.round(wind[-1], 2).tolist()} m/s ({why}); the prediction flags the samples")
            return v, a
        keep = 1 - THRUST_RESERVE_FRACTION
        v_ok = v
        if (why := _force_ok(apm, u, v, 0.0, wind, tilt, keep)) is not None:
            lo, hi = 0.0, v
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if _force_ok(apm, u, mid, 0.0, wind, tilt, keep) is None else (lo, mid)
            v_ok = max(lo, 0.05)
            self._warn_reduce(leg, "speed (m/s)", v, v_ok, why)
        ok = lambda aa: (_force_ok(apm, u, v_ok, aa, wind, tilt)  # noqa: E731
                         or _force_ok(apm, u, 0.0, aa, wind, tilt))
        a_ok = a
        if (why := ok(a)) is not None:
            lo, hi = 0.0, a
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if ok(mid) is None else (lo, mid)
            a_ok = max(lo, 0.05)
            self._warn_reduce(leg, "acceleration (m/s^2)", a, a_ok, why)
        return v_ok, a_ok

    def _line_limits(self, u: FloatArray, up_speed: float | None = None, up_acc: float | None = None
                     ) -> tuple[float, float, float]:
        lim = self.lim
        ch, cz = math.hypot(u[0], u[1]), u[2]
        vz = (up_speed or lim.up) if cz > 0 else lim.down
        az = (up_acc or lim.acc_up) if cz > 0 else lim.acc_down
        v = min(lim.cruise / ch if ch > 1e-6 else math.inf, vz / abs(cz) if abs(cz) > 1e-6 else math.inf)
        a = min(lim.acc_h / ch if ch > 1e-6 else math.inf, az / abs(cz) if abs(cz) > 1e-6 else math.inf)
        j = lim.jerk / max(ch, abs(cz))
        return v, a, j

    # -- yaw law
    def _yaw_move(self, leg: int, target_deg: float, start_s: float) -> float:
        """Turn to ``target_deg`` (shortest way) from ``max(start_s, end of the previous turn)``; returns
        the time the turn ends."""
        t0 = max(start_s, self.yaw_free_at)
        delta = (target_deg - self.yaw + 180.0) % 360.0 - 180.0
        if abs(delta) < 1e-9:
            return t0
        r, acc = self.lim.yaw_rate, self.lim.yaw_acc
        sgn = 1.0 if delta > 0 else -1.0
        d = abs(delta)
        if d >= r * r / acc:
            ta, tc = r / acc, d / r - r / acc
        else:
            ta, tc = math.sqrt(d / acc), 0.0
        idx = self._instr("yaw", "turn", leg, t0, t0 + 2 * ta + tc, f"yaw law: {self.yaw % 360:.1f} -> "
                          f"{target_deg % 360:.1f} deg")
        y, rate, t = self.yaw, 0.0, t0
        for dur, aa in ((ta, sgn * acc), (tc, 0.0), (ta, -sgn * acc)):
            if dur <= _EPS:
                continue
            self._add_yaw_piece(t, y, rate, aa, idx)
            y, rate, t = y + rate * dur + 0.5 * aa * dur * dur, rate + aa * dur, t + dur
        self.yaw = self.yaw + delta
        self._add_yaw_piece(t, self.yaw, 0.0, 0.0, idx)
        self.yaw_free_at = t
        return t

    # -- translation laws
    def _line(self, leg: int, start: FloatArray, end: FloatArray, v0: float, v1: float, vmax: float,
              amax: float, jmax: float, law: str | None = None) -> tuple[float, float]:
        """Fly the straight line; returns (end time, time the acceptance radius is entered)."""
        d = end - start
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            return self.t, self.t
        u = d / length
        if law is None:
            horiz = math.hypot(u[0], u[1])
            law = "vertical_speed" if horiz < 1e-6 else "horizontal_speed" if abs(u[2]) < 1e-6 else "speed_3d"
        phases, _ = double_s(length, v0, v1, vmax, amax, jmax)
        s, v, a = 0.0, v0, 0.0
        for dur, j, phase in phases:
            idx = self._instr(law, phase, leg, self.t, self.t + dur)
            self._add_piece(start, u, s, v, a, j, 0.0, idx)
            s, v, a = (s + v * dur + a * dur**2 / 2 + j * dur**3 / 6, v + a * dur + j * dur**2 / 2, a + j * dur)
            self.t += dur
        # time the acceptance radius (NAV_ACC_RAD horizontally, NAV_MC_ALT_RAD vertically) is entered
        ch, cz = math.hypot(u[0], u[1]), abs(u[2])
        thr = min(self.g.nav_acc_rad_m / ch if ch > 1e-9 else math.inf,
                  self.g.nav_mc_alt_rad_m / cz if cz > 1e-9 else math.inf)
        reach = self._time_at(length - thr, len(phases))
        self.pos = np.asarray(end, dtype=float)
        return self.t, reach

    def _time_at(self, s_target: float, n_last: int) -> float:
        """When the last ``n_last`` pieces first reach along-line distance ``s_target``."""
        o = self.out
        if n_last == 0 or s_target <= 0:
            return o.t0[-n_last] if n_last else self.t
        ends = [*o.t0[len(o.t0) - n_last + 1:], self.t]
        for i, t_end in zip(range(len(o.t0) - n_last, len(o.t0)), ends, strict=True):
            dur = t_end - o.t0[i]
            s_of = lambda tau, i=i: o.s0[i] + o.v0[i] * tau + o.a0[i] * tau**2 / 2 + o.jerk[i] * tau**3 / 6  # noqa: E731
            if s_of(dur) >= s_target:
                lo, hi = 0.0, dur
                for _ in range(60):
                    mid = 0.5 * (lo + hi)
                    lo, hi = (mid, hi) if s_of(mid) < s_target else (lo, mid)
                return o.t0[i] + hi
        return self.t

    def _hover_until(self, leg: int, t_end: float, what: str) -> None:
        if t_end - self.t <= _EPS:
            return
        idx = self._instr("hover", "hold", leg, self.t, t_end, what)
        self._add_piece(self.pos, np.zeros(3), 0.0, 0.0, 0.0, 0.0, 0.0, idx)
        self.t = t_end

    # -- the phases of a mission
    def takeoff(self, leg: int, target_height_m: float) -> None:
        """Vertical climb (PX4 NAV_TAKEOFF). PX4's FlightTaskAuto limits the climb to MPC_TKO_SPEED up to
        MPC_LAND_ALT2 above ground and blends it linearly to the auto climb speed at MPC_LAND_ALT1
        (``math::gradual``); the blend is flown here as one segment at its mean speed."""
        lim, g = self.lim, self.g
        start = self.pos.copy()
        height = target_height_m - start[2]
        if height <= 1e-6:
            return
        up = np.array([0.0, 0.0, 1.0])
        v_tko, a_tko = self._dynamic_limits(leg, up, lim.tko_speed, lim.tko_acc, start[2], target_height_m)
        v_up, a_up, j = self._line_limits(up)
        v_up, a_up = self._dynamic_limits(leg, up, v_up, a_up, start[2], target_height_m)
        alt2, alt1 = sorted((g.mpc_land_alt2_m, g.mpc_land_alt1_m))
        bounds = [(min(height, alt2), v_tko, a_tko)]
        if height > alt2 + 1e-6:
            bounds.append((min(height, alt1), max(v_tko, 0.5 * (v_tko + v_up)), a_up))
        if height > alt1 + 1e-6:
            bounds.append((height, max(v_tko, v_up), a_up))
        # speed at each boundary: the lower of the two segments' limits, brakeable before the top and
        # reachable from the previous boundary
        speeds = [0.0]
        for k, (h_end, vmax, acc) in enumerate(bounds):
            if k == len(bounds) - 1:
                speeds.append(0.0)
                break
            v = min(vmax, bounds[k + 1][1], _max_entry_speed(height - h_end, 0.0, a_up, j, bounds[k + 1][1]))
            h_start = bounds[k - 1][0] if k else 0.0
            if _change_distance(speeds[-1], v, acc, j) > h_end - h_start:
                v = min(v, _max_entry_speed(h_end - h_start, speeds[-1], acc, j, v))
            speeds.append(v)
        h_prev = 0.0
        for k, (h_end, vmax, acc) in enumerate(bounds):
            if h_end - h_prev > 1e-6:
                self._line(leg, start + up * h_prev, start + up * h_end, speeds[k], speeds[k + 1],
                           max(vmax, speeds[k], speeds[k + 1]), acc, j, law="vertical_speed")
            h_prev = h_end

    def fly_leg(self, leg: int, target: FloatArray, v_end: float = 0.0) -> tuple[float, float]:
        """A straight leg to ``target`` with PX4 limits projected on its direction (returns end, reach)."""
        d = target - self.pos
        length = float(np.linalg.norm(d))
        if length < 1e-6:
            return self.t, self.t
        u = d / length
        v, a, j = self._line_limits(u)
        v, a = self._dynamic_limits(leg, u, v, a, self.pos[2], target[2])
        v_start = getattr(self, "_v_carry", 0.0)
        v_end = min(v_end, v)
        return self._line(leg, self.pos.copy(), np.asarray(target, float), min(v_start, v), v_end, v, a, j)

    def land(self, leg: int, ground_z_m: float) -> None:
        """Descent to touch-down with the PX4 slow-down blend (see :mod:`.guidance`)."""
        lim, g = self.lim, self.g
        h0 = float(self.pos[2] - ground_z_m)
        if h0 <= 1e-6:
            return
        down = np.array([0.0, 0.0, -1.0])
        vd, a_dn, j = self._line_limits(down)
        vd, a_dn = self._dynamic_limits(leg, down, vd, a_dn, ground_z_m, self.pos[2])
        vl = min(lim.land_speed, vd)
        alt1, alt2 = g.mpc_land_alt1_m, g.mpc_land_alt2_m
        k = (vd - vl) / (alt1 - alt2)

        def vlim(h: float) -> float:
            return vl if h <= alt2 else vd if h >= alt1 else vl + k * (h - alt2)

        lo, hi = 0.0, vlim(h0)
        for _ in range(80):  # accelerate to the speed allowed where the acceleration ends
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if mid <= vlim(h0 - _change_distance(0.0, mid, a_dn, j)) else (lo, mid)
        v_star = lo
        if _change_distance(0.0, v_star, a_dn, j) >= h0:  # too low to reach any blend speed
            self._line(leg, self.pos.copy(), self.pos + down * h0, 0.0, 0.0, vl, a_dn, j, law="land_descent")
            return
        base = self.pos.copy()
        s, v, a = 0.0, 0.0, 0.0
        for dur, jj in _vel_change(v_star, a_dn, j):
            idx = self._instr("land_descent", "accelerate", leg, self.t, self.t + dur)
            self._add_piece(base, down, s, v, a, jj, 0.0, idx)
            s, v, a = s + v * dur + a * dur**2 / 2 + jj * dur**3 / 6, v + a * dur + jj * dur**2 / 2, a + jj * dur
            self.t += dur
        v = v_star
        h = h0 - s
        if h > alt1:
            dur = (h - alt1) / v
            idx = self._instr("land_descent", "cruise", leg, self.t, self.t + dur, "MPC_Z_V_AUTO_DN")
            self._add_piece(base, down, s, v, 0.0, 0.0, 0.0, idx)
            self.t, s, h = self.t + dur, s + (h - alt1), alt1
        if h > alt2 and k > 1e-9 and v > vl + 1e-9:
            dur = math.log(v / vl) / k
            idx = self._instr("land_descent", "blend", leg, self.t, self.t + dur, "MPC_LAND_ALT1 -> ALT2")
            self._add_piece(base, down, s, v, -k * v, 0.0, k, idx)
            self.t, s, h, v = self.t + dur, s + (h - alt2), alt2, vl
        dur = h / v
        idx = self._instr("land_descent", "cruise", leg, self.t, self.t + dur, "MPC_LAND_SPEED to touch-down")
        self._add_piece(base, down, s, v, 0.0, 0.0, 0.0, idx)
        self.t += dur
        self.pos = base + down * h0


def _pass_through_speed(r: Route, i: int, g: GuidanceParams) -> bool:
    """Whether PX4 keeps its speed through waypoint ``i``: no hold, a horizontal straight continuation."""
    p = r.positions_enu_m
    if i <= 0 or i >= len(p) - 2 or r.hold_s[i] > 0 or r.roles[i] in ("takeoff", "landing"):
        return False
    if r.roles[i + 1] == "landing":
        return False
    a, b, c = p[i - 1], p[i], p[i + 1]
    if abs(b[2] - a[2]) > g.nav_mc_alt_rad_m or abs(c[2] - b[2]) > g.nav_mc_alt_rad_m:
        return False
    u1, u2 = (b - a)[:2], (c - b)[:2]
    n1, n2 = np.linalg.norm(u1), np.linalg.norm(u2)
    if n1 < 1e-6 or n2 < 1e-6:
        return False
    return float(np.dot(u1, u2) / (n1 * n2)) > math.cos(math.radians(1.0)) and abs(r.yaw_deg[i] - r.yaw_deg[i + 1]) < 1e-6


def build_instructions(route: Route, guidance: GuidanceParams, apm: ApmModel, weather: WeatherModel,
                       progress=None) -> InstructionSet:
    """Translate every leg of ``route`` into instructions (see the module docstring)."""
    b = _Builder(route, guidance, apm, weather)
    p = np.asarray(route.positions_enu_m, dtype=float)
    n = len(p)
    b.out.arrival_s.append(0.0)
    for i in range(n - 1):
        target = p[i + 1]
        yaw_target = float(route.yaw_deg[i + 1])
        leg_start = b.t
        if i == 0 and route.roles[0] == "takeoff" and target[2] > p[0][2] + 1e-6:
            rad = guidance.nav_mc_alt_rad_m
            vertical_via = (n > 2 and route.roles[1] == "via" and float(route.hold_s[1]) <= 0.0
                            and math.hypot(*(target[:2] - p[0][:2])) < 1e-3 and target[2] - p[0][2] > 2 * rad)
            if vertical_via:
                # PX4 counts NAV_TAKEOFF done within NAV_MC_ALT_RAD of its altitude, and the waypoint right
                # above reached there too: it heads for the next waypoint at once, climbing the rest on
                # the way (stopping at the top would start the first transit about 2 s late)
                b.takeoff(i, float(target[2]) - rad)
                b.out.arrival_s.append(b.t)
                b.out.departure_s.append(b.t)
                b._v_carry = 0.0
                continue
            b.takeoff(i, float(target[2]))
            leg_start = b.t  # PX4 keeps the take-off heading during the climb
        if i == n - 2 and route.roles[-1] == "landing":
            above = np.array([target[0], target[1], b.pos[2]])
            if np.linalg.norm(above - b.pos) > 1e-6:
                t_yaw = b._yaw_move(i, yaw_target, leg_start)
                b.fly_leg(i, above)
                b._hover_until(i, t_yaw, "yaw alignment before descent")
            b.land(i, float(target[2]))
            b.out.arrival_s.append(b.t)
            break
        v_end = 0.0
        if _pass_through_speed(route, i + 1, guidance):
            v_next, _, _ = b._line_limits((p[i + 2] - target) / max(np.linalg.norm(p[i + 2] - target), 1e-9))
            v_end = min(v_next, _max_entry_speed(float(np.linalg.norm(p[i + 2] - target)), 0.0,
                                                 b.lim.acc_h, b.lim.jerk, v_next))
        t_yaw = b._yaw_move(i, yaw_target, leg_start)
        t_stop, t_reach = b.fly_leg(i, target, v_end)
        b.out.arrival_s.append(t_reach)
        if v_end > 0:
            b._v_carry = v_end
            b.out.departure_s.append(t_stop)
            continue
        b._v_carry = 0.0
        depart = max(t_stop, t_reach + float(route.hold_s[i + 1]), t_yaw)
        b._hover_until(i, depart, f"hold {route.hold_s[i + 1]:g} s at waypoint {i + 1}")
        b.out.departure_s.append(b.t)
        if progress is not None:
            progress(0.3 * (i + 1) / (n - 1), f"instructions: leg {i + 1}/{n - 1}")
    b.out.departure_s.insert(0, 0.0)
    b.out.end_s = b.t
    # make sure the yaw timeline does not end after the translation (a last turn runs during a hover)
    if b.yaw_free_at > b.t:
        b._hover_until(n - 2, b.yaw_free_at, "final yaw turn")
        b.out.end_s = b.t
    return b.out
