"""The point-mass model of the paper (eqs 10-13) solved along the instructions, vectorised.

State layout of a sampled trajectory (all arrays ``(N,)`` or ``(N, 3)``, ENU, SI units)::

    t_s, position_enu_m, velocity_enu_m_s, acceleration_enu_m_s2, yaw_deg (compass),
    roll_deg, pitch_deg (aerospace FRD: roll right-wing-down, pitch nose-up positive),
    thrust_n (U1), rotor_speed_rad_s, power_w, energy_wh, wind_enu_m_s, instruction, flags

The instructions fix ``(v_x, v_y, v_z, psi)`` as piecewise polynomials, so position is their exact
integral and acceleration their exact derivative. Equations 10-12 then give the thrust vector
``F = m a + K (v - w) + m g e_z`` with ``K = diag(k_s, k_s, k_u)``; ``U1 = |F|`` and the body z axis is
``F / U1``. Roll and pitch follow from that axis and the yaw.

Departures from the paper: eq. 13 is summed over ``rotor_count`` rotors (eight on the S1000), all at the
same speed (the model has no torque balance); the yaw ``psi`` of eqs 10-11 is the ENU heading
(counter-clockwise from east), converted from the compass yaw; the Euler angles are reported in the
aerospace convention (the paper's equations use a z-up body frame, whose pitch has the opposite sign).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from services.calculation.prediction.apm import ApmModel
from services.calculation.prediction.instructions import InstructionSet
from services.calculation.prediction.weather import WeatherModel

__all__ = ["FLAG_NEGATIVE_THRUST", "FLAG_ROTOR_SPEED", "FLAG_TILT", "Samples", "integrate",
           "solve_point_mass"]

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.int64]
Kinematics = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, IntArray, IntArray]
"""Position, velocity, acceleration, yaw, yaw rate, piece and yaw piece instruction ids."""
PointMass = tuple[FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, FloatArray, IntArray]
"""Roll, pitch, tilt, U1, rotor speed, thrust vector, flags."""
FLAG_ROTOR_SPEED = 1
"""The required rotor speed exceeds the maximum."""
FLAG_TILT = 2
"""The required tilt exceeds the limit."""
FLAG_NEGATIVE_THRUST = 4
"""The law asks for a downward acceleration beyond what gravity and drag give (no reverse thrust)."""


@dataclass(frozen=True, slots=True)
class Samples:
    """A sampled trajectory (see the module docstring for the layout)."""

    t_s: FloatArray
    position_enu_m: FloatArray
    velocity_enu_m_s: FloatArray
    acceleration_enu_m_s2: FloatArray
    yaw_deg: FloatArray
    yaw_rate_deg_s: FloatArray
    roll_deg: FloatArray
    pitch_deg: FloatArray
    tilt_deg: FloatArray
    thrust_n: FloatArray
    rotor_speed_rad_s: FloatArray
    power_w: FloatArray
    energy_wh: FloatArray
    wind_enu_m_s: FloatArray
    instruction: NDArray[np.int64]
    yaw_instruction: NDArray[np.int64]
    flags: NDArray[np.int64]


def evaluate_kinematics(ins: InstructionSet, t: FloatArray) -> Kinematics:
    """Position, velocity, acceleration (N, 3), yaw (deg, unwrapped), yaw rate, piece instruction ids."""
    i = np.clip(np.searchsorted(ins.t0, t, side="right") - 1, 0, len(ins.t0) - 1)
    tau = (t - ins.t0[i])[:, None]
    v0, a0, j = ins.v0[i], ins.a0[i], ins.jerk[i]
    pos = ins.p0[i] + tau * (v0 + tau * (a0 / 2 + j * tau / 6))
    vel = v0 + tau * (a0 + j * tau / 2)
    acc = a0 + j * tau
    m = np.clip(np.searchsorted(ins.yt0, t, side="right") - 1, 0, len(ins.yt0) - 1)
    ty = t - ins.yt0[m]
    r0, ya, yj = ins.r0[m], ins.yacc[m], ins.yjerk[m]
    yaw = ins.y0[m] + ty * (r0 + ty * (ya / 2 + yj * ty / 6))
    rate = r0 + ty * (ya + yj * ty / 2)
    return pos, vel, acc, yaw, rate, ins.instr[i], ins.yinstr[m]


def solve_point_mass(apm: ApmModel, velocity: FloatArray, acceleration: FloatArray, wind: FloatArray,
                     yaw_deg: FloatArray, tilt_max_deg: float) -> PointMass:
    """Invert eqs 10-13: roll, pitch, tilt (deg), U1 (N), rotor speed (rad/s), thrust vector, flags."""
    drag = np.array([apm.k_s_n_s_m, apm.k_s_n_s_m, apm.k_u_n_s_m])
    f = apm.mass_kg * acceleration + drag * (velocity - wind)
    f[:, 2] += apm.weight_n
    u1 = np.linalg.norm(f, axis=1)
    flags = np.zeros(len(u1), dtype=np.int64)
    neg = f[:, 2] <= 1e-9 * apm.weight_n
    flags[neg] |= FLAG_NEGATIVE_THRUST
    safe = np.maximum(u1, 1e-12)
    n = f / safe[:, None]
    n[u1 < 1e-12] = (0.0, 0.0, 1.0)
    psi = np.deg2rad(90.0 - yaw_deg)  # ENU heading
    c, s = np.cos(psi), np.sin(psi)
    nx = c * n[:, 0] + s * n[:, 1]  # forward component
    ny = -s * n[:, 0] + c * n[:, 1]  # left component
    roll = np.degrees(np.arcsin(np.clip(-ny, -1.0, 1.0)))
    pitch = -np.degrees(np.arctan2(nx, n[:, 2]))
    tilt = np.degrees(np.arccos(np.clip(n[:, 2], -1.0, 1.0)))
    omega = np.sqrt(u1 / (apm.rotor_count * apm.thrust_coefficient_n_s2))
    flags[omega > apm.max_rotor_speed_rad_s * (1 + 1e-9)] |= FLAG_ROTOR_SPEED
    flags[tilt > tilt_max_deg + 1e-9] |= FLAG_TILT
    return roll, pitch, tilt, u1, omega, f, flags


def electrical_power_w(apm: ApmModel, thrust_vec: FloatArray, u1: FloatArray, v_air: FloatArray,
                       air_density_kg_m3: float) -> FloatArray:
    """Electrical power (W) from momentum theory (see :mod:`.apm`); Glauert's equation by damped
    fixed-point iteration, bounded so it never returns NaN."""
    area = apm.disc_area_m2
    vh = np.sqrt(u1 / (2 * air_density_kg_m3 * area))
    n = thrust_vec / np.maximum(u1, 1e-12)[:, None]
    w = np.einsum("ij,ij->i", v_air, n)  # climb-wise inflow through the disc
    edge = np.linalg.norm(v_air - w[:, None] * n, axis=1)
    wc = np.maximum(w, 0.0)  # descent: momentum theory fails near the vortex ring state; use hover inflow
    vi = vh.copy()
    for _ in range(25):
        vi = 0.5 * vi + 0.5 * vh**2 / np.maximum(np.sqrt(edge**2 + (wc + vi) ** 2), 1e-9)
    induced = u1 * vi
    useful = np.einsum("ij,ij->i", thrust_vec, v_air)
    mech = induced + np.maximum(useful, -0.5 * induced)
    return mech / apm.hover_efficiency + apm.avionics_power_w


def integrate(ins: InstructionSet, apm: ApmModel, weather: WeatherModel, tilt_max_deg: float, dt_s: float,
              progress=None, chunk: int = 200_000) -> Samples:
    """Sample the instructions every ``dt_s`` (and at the end) and solve the point-mass model."""
    if not dt_s > 0 or not math.isfinite(dt_s):
        from shared.errors import InputError

        raise InputError(f"dt_s must be a positive number, got {dt_s!r}")
    n = math.floor(ins.end_s / dt_s + 1e-9) + 1
    t = np.arange(n, dtype=np.float64) * dt_s
    if t[-1] < ins.end_s - 1e-9:
        if ins.end_s - t[-1] < 0.5 * dt_s:
            t[-1] = ins.end_s  # a last sample a hair after the grid would print with the same t_s (1 ms)
        else:
            t = np.append(t, ins.end_s)
    parts: list[Kinematics] = []
    for lo in range(0, len(t), chunk):
        parts.append(evaluate_kinematics(ins, t[lo:lo + chunk]))
        if progress is not None:
            progress(0.3 + 0.4 * min(1.0, (lo + chunk) / len(t)), "integrating the point-mass model")
    pos, vel, acc, yaw_u, rate, instr, yinstr = (np.concatenate(p) for p in zip(*parts, strict=True))
    wind = weather.wind(t, pos[:, 2])
    yaw = np.mod(yaw_u, 360.0)
    roll, pitch, tilt, u1, omega, fvec, flags = solve_point_mass(apm, vel, acc, wind, yaw, tilt_max_deg)
    power = electrical_power_w(apm, fvec, u1, vel - wind, weather.air_density_kg_m3)
    energy = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))]) / 3600.0
    if progress is not None:
        progress(0.75, "point-mass model solved")
    out = Samples(t, pos, vel, acc, yaw, rate, roll, pitch, tilt, u1, omega, power, energy, wind,
                  instr, yinstr, flags)
    for name in ("position_enu_m", "velocity_enu_m_s", "thrust_n", "power_w", "roll_deg", "pitch_deg"):
        if not np.all(np.isfinite(getattr(out, name))):
            raise FloatingPointError(f"non-finite {name} in the predicted trajectory (internal error)")
    return out
