"""The auto-mode trajectory generator of the simulated vehicle, modelled on PX4's ``PositionSmoothing``.

What a PX4 multicopter does every position-control cycle in a mission (``FlightTaskAuto``):

1. From the *trajectory's* own position and the waypoint triplet (previous, current target, next) it
   asks for a velocity: towards the target, the horizontal speed the highest from which the vehicle can
   still brake to the speed allowed at the target, ``v = (-b + sqrt(b^2 + 8 a d + 4 v_f^2)) / 2`` with
   ``b = 4 a^2 / j`` (``computeMaxSpeedFromDistance``), capped by the cruise speed. The speed allowed at
   the target is zero unless there is a next waypoint, in which case it is the speed of a circle tangent
   to both legs inside the acceptance radius, ``sqrt(MPC_XY_TRAJ_P * MPC_ACC_HOR * NAV_ACC_RAD * tan(alpha
   / 2))`` (``computeXYSpeedFromWaypoints``); the vertical speed is found the same way on its own axis.
   While the trajectory is still turning towards a new target the speed is not raised and the aim point
   is the L1 point on the new leg (``_getL1Point``).
2. Each axis follows its velocity request with a jerk- and acceleration-limited profile
   (``VelocitySmoothing``: jerk ``+-j`` then zero then ``-+j``, the shortest such profile), the axes
   synchronised to finish their velocity changes together; the trajectory's time is slowed while the
   vehicle lags behind it by more than a share of ``MPC_XY_ERR_MAX``.

The position controller then tracks the trajectory's position, velocity and acceleration. This module is
the *vehicle's* model of that behaviour; the calculation service has its own model of the same autopilot
(the simulated vehicle stands in for a PX4 one and never shares the predictor's code).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

__all__ = ["AxisSmoothing", "PositionSmoothing", "TrajectoryConstraints", "max_speed_from_distance",
           "max_speed_in_turn"]

_EPS = 1e-6


def max_speed_from_distance(jerk: float, accel: float, distance: float, final_speed: float) -> float:
    """The highest speed from which the vehicle brakes to ``final_speed`` within ``distance`` (PX4's law)."""
    b = 4.0 * accel * accel / jerk
    c = -2.0 * accel * max(distance, 0.0) - final_speed * final_speed
    return 0.5 * (-b + math.sqrt(b * b - 4.0 * c))


def max_speed_in_turn(alpha_rad: float, accel: float, radius_m: float) -> float:
    """Speed of the circle tangent to two legs meeting at interior angle ``alpha`` inside ``radius_m``."""
    return math.sqrt(max(accel * radius_m * math.tan(0.5 * alpha_rad), 0.0))


@dataclass(frozen=True, slots=True)
class TrajectoryConstraints:
    """The generator's limits (SI units), read from the PX4 parameters named beside each field."""

    cruise_m_s: float = 5.0  # MPC_XY_CRUISE, or the mission's DO_CHANGE_SPEED
    vel_max_xy_m_s: float = 12.0  # MPC_XY_VEL_MAX
    acc_xy_m_s2: float = 3.0  # MPC_ACC_HOR
    jerk_m_s3: float = 4.0  # MPC_JERK_AUTO
    vel_up_m_s: float = 3.0  # MPC_Z_V_AUTO_UP
    vel_down_m_s: float = 1.5  # MPC_Z_V_AUTO_DN
    acc_up_m_s2: float = 4.0  # MPC_ACC_UP_MAX
    acc_down_m_s2: float = 3.0  # MPC_ACC_DOWN_MAX
    xy_accept_m: float = 2.0  # NAV_ACC_RAD
    z_accept_m: float = 0.8  # NAV_MC_ALT_RAD
    traj_p: float = 0.5  # MPC_XY_TRAJ_P
    xy_err_max_m: float = 2.0  # MPC_XY_ERR_MAX


class AxisSmoothing:
    """One axis of the jerk-limited velocity tracker (PX4 ``VelocitySmoothing``).

    :meth:`plan` chooses the durations ``t1`` (jerk ``d*j``), ``t2`` (zero jerk) and ``t3`` (jerk
    ``-d*j``) that bring the acceleration back to zero at the requested velocity; :meth:`advance` moves
    the state along that plan. With ``a1 = a0 + d j t1`` the end acceleration is zero when ``t3 = a1 /
    (d j)``, and the velocity change is ``(2 a1^2 - a0^2) / (2 d j) + a1 t2``.
    """

    __slots__ = ("a", "a_init", "direction", "max_acc", "max_jerk", "max_vel", "t1", "t2", "t3", "t_local",
                 "v", "v_init", "v_sp", "x", "x_init")

    def __init__(self, max_jerk: float, max_acc: float, max_vel: float) -> None:
        self.max_jerk, self.max_acc, self.max_vel = max_jerk, max_acc, max_vel
        self.x = self.v = self.a = 0.0
        self.x_init = self.v_init = self.a_init = 0.0
        self.t1 = self.t2 = self.t3 = self.t_local = 0.0
        self.direction = 0
        self.v_sp = 0.0

    def reset(self, x: float, v: float, a: float) -> None:
        self.x, self.v, self.a = x, v, a
        self.x_init, self.v_init, self.a_init = x, v, a
        self.t1 = self.t2 = self.t3 = self.t_local = 0.0
        self.direction = 0

    @property
    def total_time(self) -> float:
        return self.t1 + self.t2 + self.t3

    def plan(self, v_sp: float) -> None:
        """Choose the shortest profile to ``v_sp`` from the current state."""
        self.v_sp = min(max(v_sp, -self.max_vel), self.max_vel)
        self.t_local = 0.0
        self.x_init, self.v_init, self.a_init = self.x, self.v, self.a
        a0 = self.a
        # velocity reached if the acceleration is brought to zero at once
        v_zero_acc = self.v + a0 * abs(a0) / (2.0 * self.max_jerk)
        d = (self.v_sp > v_zero_acc) - (self.v_sp < v_zero_acc)
        if d == 0:
            d = (a0 > 0) - (a0 < 0)
        self.direction = d
        if d == 0:
            self.t1 = self.t2 = self.t3 = 0.0
            return
        j = d * self.max_jerk
        dv = self.v_sp - self.v
        a1_sq = j * dv + 0.5 * a0 * a0
        a1 = d * math.sqrt(a1_sq) if a1_sq > 0.0 else 0.0
        if abs(a1) > self.max_acc:
            a1 = d * self.max_acc
        t1 = max((a1 - a0) / j, 0.0)
        a1 = a0 + j * t1
        t3 = max(a1 / j, 0.0)
        t2 = 0.0
        if abs(a1) > 1e-9:
            t2 = max((dv - (a1 * a1 - a0 * a0) / (2.0 * j) - a1 * a1 / (2.0 * j)) / a1, 0.0)
        self.t1, self.t2, self.t3 = t1, t2, t3

    def plan_for_total_time(self, total_s: float) -> None:
        """Stretch the current plan to last ``total_s`` (the axes finish together): the lowest
        acceleration ``a1`` whose profile takes exactly that long."""
        d = self.direction
        if d == 0:
            return
        j = d * self.max_jerk
        a0 = self.a_init
        dv = self.v_sp - self.v_init
        # a1^2 - a1 (j T + a0) + a0^2 / 2 + j dv = 0
        p = j * total_s + a0
        disc = p * p - 2.0 * a0 * a0 - 4.0 * j * dv
        if disc < 0.0:
            return
        root = math.sqrt(disc)
        chosen = None
        for a1 in ((p - root) / 2.0, (p + root) / 2.0):
            t1, t3 = (a1 - a0) / j, a1 / j
            if t1 >= -1e-9 and t3 >= -1e-9 and t1 + t3 <= total_s + 1e-9:
                chosen = a1
                break
        if chosen is None:
            return
        a1 = min(max(chosen, -self.max_acc), self.max_acc)
        t1 = max((a1 - a0) / j, 0.0)
        t3 = max((a0 + j * t1) / j, 0.0)
        self.t1, self.t3 = t1, t3
        self.t2 = max(total_s - t1 - t3, 0.0)

    def advance(self, dt_s: float) -> None:
        """Move the state ``dt_s`` along the plan (then at constant velocity)."""
        self.t_local += dt_s
        rest = self.t_local
        x, v, a = self.x_init, self.v_init, self.a_init
        j = self.direction * self.max_jerk
        for dur, jj in ((self.t1, j), (self.t2, 0.0), (self.t3, -j)):
            if rest <= 0.0:
                break
            t = min(rest, dur)
            x += v * t + 0.5 * a * t * t + jj * t * t * t / 6.0
            v += a * t + 0.5 * jj * t * t
            a += jj * t
            rest -= t
        if rest > 0.0:
            x += v * rest
            a = 0.0
        self.x, self.v, self.a = x, v, a


def _clamped_request(d: tuple[float, float, float], xy_speed: float, z_speed: float
                     ) -> tuple[float, float, float]:
    """PositionSmoothing::_generateVelocitySetpoint: along the 3-D line ``d`` to the aim point at
    ``sqrt(xy^2 + z^2)``, the whole vector scaled down to the xy limit and then to the z limit
    (``clampToXYNorm``, ``clampToZNorm`` with accuracy 0.5: a limit and its component both under
    0.5 m/s scale only that component). The direction is kept, so the axes arrive together."""
    n = math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    if n <= 1e-6:
        return 0.0, 0.0, 0.0
    k = math.hypot(xy_speed, z_speed) / n
    vx, vy, vz = d[0] * k, d[1] * k, d[2] * k
    norm = math.hypot(vx, vy)
    if norm > 1e-9 and xy_speed < norm:
        s = xy_speed / norm
        if xy_speed < 0.5 and norm < 0.5:
            vx, vy = vx * s, vy * s
        else:
            vx, vy, vz = vx * s, vy * s, vz * s
    norm = abs(vz)
    if norm > 1e-9 and z_speed < norm:
        s = z_speed / norm
        if z_speed < 0.5 and norm < 0.5:
            vz *= s
        else:
            vx, vy, vz = vx * s, vy * s, vz * s
    return vx, vy, vz


class PositionSmoothing:
    """The three-axis generator (NED, metres): call :meth:`step` once per control cycle."""

    def __init__(self, constraints: TrajectoryConstraints | None = None) -> None:
        self.c = constraints or TrajectoryConstraints()
        c = self.c
        self.axes = (AxisSmoothing(c.jerk_m_s3, c.acc_xy_m_s2, c.vel_max_xy_m_s),
                     AxisSmoothing(c.jerk_m_s3, c.acc_xy_m_s2, c.vel_max_xy_m_s),
                     AxisSmoothing(c.jerk_m_s3, c.acc_up_m_s2, c.vel_up_m_s))
        self._speed_previous = 0.0

    def set_constraints(self, constraints: TrajectoryConstraints) -> None:
        """New limits (a parameter or speed change); the current motion is kept."""
        self.c = constraints
        for ax in self.axes[:2]:
            ax.max_jerk, ax.max_acc, ax.max_vel = (constraints.jerk_m_s3, constraints.acc_xy_m_s2,
                                                   constraints.vel_max_xy_m_s)
        self.axes[2].max_jerk = constraints.jerk_m_s3

    # -- state
    def reset(self, position: Sequence[float], velocity: Sequence[float]) -> None:
        for ax, x, v in zip(self.axes, position, velocity, strict=True):
            ax.reset(float(x), float(v), 0.0)
        self._speed_previous = math.hypot(velocity[0], velocity[1])

    @property
    def position(self) -> tuple[float, float, float]:
        return self.axes[0].x, self.axes[1].x, self.axes[2].x

    @property
    def velocity(self) -> tuple[float, float, float]:
        return self.axes[0].v, self.axes[1].v, self.axes[2].v

    @property
    def acceleration(self) -> tuple[float, float, float]:
        return self.axes[0].a, self.axes[1].a, self.axes[2].a

    # -- the velocity request
    def _turning(self, target: tuple[float, float, float]) -> bool:
        vx, vy = self.axes[0].v, self.axes[1].v
        speed = math.hypot(vx, vy)
        dx, dy = target[0] - self.axes[0].x, target[1] - self.axes[1].x
        dist = math.hypot(dx, dy)
        if speed <= 0.2 or dist <= self.c.xy_accept_m:
            return False
        return (vx * dx + vy * dy) / (speed * dist) < 0.98

    def _xy_speed(self, target: tuple[float, float, float], nxt: tuple[float, float, float],
                  cruise: float) -> float:
        c = self.c
        px, py = self.axes[0].x, self.axes[1].x
        turn_acc = c.traj_p * c.acc_xy_m_s2
        # backwards through (target -> next) then (trajectory -> target)
        exit_speed = 0.0
        tn = math.hypot(nxt[0] - target[0], nxt[1] - target[1])
        if tn > 1e-3 and tn >= c.xy_accept_m:
            ux, uy = target[0] - px, target[1] - py
            wx, wy = target[0] - nxt[0], target[1] - nxt[1]
            nu, nw = math.hypot(ux, uy), tn
            cos_alpha = (ux * wx + uy * wy) / (nu * nw) if nu > 1e-9 else 1.0
            alpha = min(max(math.acos(min(max(cos_alpha, -1.0), 1.0)), 0.0), math.pi - 1e-6)
            exit_speed = min(max_speed_in_turn(alpha, turn_acc, c.xy_accept_m), cruise)
        dist = math.hypot(target[0] - px, target[1] - py)
        return min(cruise, max_speed_from_distance(c.jerk_m_s3, c.acc_xy_m_s2, dist, exit_speed))

    def _z_speed(self, prev: tuple[float, float, float], target: tuple[float, float, float],
                 nxt: tuple[float, float, float], vel_max: float, acc: float) -> float:
        c = self.c
        pz = self.axes[2].x
        arrival = 0.0
        if abs(target[2] - nxt[2]) > 1e-3 and (target[2] - pz) * (nxt[2] - target[2]) > 0.0:
            # the climb (or descent) goes on past the target: the angle between the legs in their
            # vertical planes decides the speed kept through it
            h1 = math.hypot(target[0] - prev[0], target[1] - prev[1])
            h2 = math.hypot(nxt[0] - target[0], nxt[1] - target[1])
            a1 = math.atan2(abs(target[2] - pz), h1)
            a2 = math.atan2(abs(nxt[2] - target[2]), h2)
            alpha = min(max(math.pi - abs(a1 - a2), 0.0), math.pi - 1e-6)
            arrival = min(max_speed_in_turn(alpha, acc, c.z_accept_m), vel_max)
        return min(vel_max, max_speed_from_distance(c.jerk_m_s3, acc, abs(target[2] - pz), arrival))

    def _l1_point(self, prev: tuple[float, float, float], target: tuple[float, float, float]
                  ) -> tuple[float, float, float]:
        p = self.position
        u = [t - q for t, q in zip(target, prev, strict=True)]
        n = math.sqrt(sum(x * x for x in u))
        if n < 1e-9:
            return target
        u = [x / n for x in u]
        along = sum((pi - qi) * ui for pi, qi, ui in zip(p, prev, u, strict=True))
        closest = [qi + along * ui for qi, ui in zip(prev, u, strict=True)]
        cross = math.sqrt(sum((ci - pi) ** 2 for ci, pi in zip(closest, p, strict=True)))
        l1 = max(self.c.xy_accept_m, 5.0)
        ahead = math.sqrt(l1 * l1 - cross * cross) if l1 > cross else 0.0
        ahead = max(min(ahead, n - along), 0.0)  # never aim past the target (an overshoot would chase it)
        return (closest[0] + ahead * u[0], closest[1] + ahead * u[1], closest[2] + ahead * u[2])

    def step(self, vehicle_position: tuple[float, float, float], previous: tuple[float, float, float] | None,
             target: tuple[float, float, float], nxt: tuple[float, float, float] | None, dt_s: float, *,
             cruise_m_s: float | None = None, vel_up_m_s: float | None = None,
             vel_down_m_s: float | None = None, acc_up_m_s2: float | None = None,
             z_at_vehicle: bool = False) -> None:
        """One control cycle towards ``target`` (``previous``/``nxt`` ``None``: no such waypoint).

        ``acc_up_m_s2`` lowers the climb acceleration and ``z_at_vehicle`` puts the reference's height on
        the vehicle's first (FlightTaskAuto's take-off below MPC_LAND_ALT1: ``forceSetPosition``)."""
        c = self.c
        if z_at_vehicle:  # moved to the vehicle's height, the plan it was following kept
            z_axis = self.axes[2]
            v_sp = z_axis.v_sp
            z_axis.reset(float(vehicle_position[2]), z_axis.v, z_axis.a)
            z_axis.plan(v_sp)
        cruise = min(c.cruise_m_s if cruise_m_s is None else cruise_m_s, c.vel_max_xy_m_s)
        going_up = target[2] < self.axes[2].x
        if going_up:
            vz_max = c.vel_up_m_s if vel_up_m_s is None else vel_up_m_s
            az = c.acc_up_m_s2 if acc_up_m_s2 is None else min(acc_up_m_s2, c.acc_up_m_s2)
        else:
            vz_max, az = (c.vel_down_m_s if vel_down_m_s is None else vel_down_m_s), c.acc_down_m_s2
        single = previous is None
        prev = previous if previous is not None else self.position
        nxt_wp = nxt if nxt is not None else target
        # velocity request
        turning = not single and self._turning(target)
        aim = self._l1_point(prev, target) if turning else target
        xy_speed = self._xy_speed(target, nxt_wp, cruise)
        if turning:
            xy_speed = min(self._speed_previous, xy_speed)
        else:
            self._speed_previous = xy_speed
        z_speed = self._z_speed(prev, target, nxt_wp, vz_max, az)
        px, py, pz = self.position
        vx, vy, vz = _clamped_request((aim[0] - px, aim[1] - py, aim[2] - pz), xy_speed, z_speed)
        # advance on the previous plan, slowed while the vehicle lags behind the trajectory
        ex, ey = px - vehicle_position[0], py - vehicle_position[1]
        tvx, tvy = self.axes[0].v, self.axes[1].v
        stretch = 1.0
        if c.xy_err_max_m > 0.0 and ex * tvx + ey * tvy >= 0.0:
            stretch = 1.0 - min(max(math.hypot(ex, ey) / c.xy_err_max_m, 0.0), 1.0)
        for ax in self.axes:  # all three axes: PositionSmoothing::_generateTrajectory
            ax.advance(dt_s * stretch)
        # new plans towards the request, synchronised
        self.axes[2].max_acc, self.axes[2].max_vel = az, max(vz_max, 0.0)
        for ax, v_sp in zip(self.axes, (vx, vy, vz), strict=True):
            ax.plan(v_sp)
        longest = max(ax.total_time for ax in self.axes)
        if longest > _EPS:
            for ax in self.axes:
                if ax.total_time < longest:
                    ax.plan_for_total_time(longest)
