"""Small laws of PX4's own control math that both models of PX4 (the predictor and the simulated vehicle)
apply the same way, kept once here."""

from __future__ import annotations

import math

__all__ = ["MAG_ALIGN_HEIGHT_M", "MAG_ALIGN_SETTLE_S", "NAVIGATOR_PERIOD_S", "constrain_xy",
           "descent_velocity_bound", "held_s"]

MAG_ALIGN_HEIGHT_M = 1.5
"""EKF2 resets its heading from the magnetometer once the vehicle is this far above the ground after a
take-off (``Ekf::checkHaglYawResetReq``, ``mag_anomalies_max_hagl``); before that its heading is not good
for control, and PX4's navigator then accepts any yaw at a waypoint."""
MAG_ALIGN_SETTLE_S = 1.0
"""... and the heading is good for control this long after that reset (``Ekf::isYawFinalAlignComplete``).
Measured on PX4 v1.16 SITL: the reset at 1.51-1.55 m of distance sensor, good 1.01 s later, in four
flights."""

NAVIGATOR_PERIOD_S = 0.05047
"""PX4's navigator runs on its position estimate rate-limited to 50 ms (navigator_main.cpp:
``orb_set_interval(_local_pos_sub, 50)``; SITL's estimate comes every 8 ms), so it decides a mission item
once a cycle, of this period as measured on PX4 v1.16 SITL (at 5x and 1x alike): a timed item lasts a
whole number of cycles from the cycle it started in (a NAV_DELAY of 0.5 / 1 / 2 / 3 / 7 / 12 / 20 s
lasts 0.504 / 1.008 / 2.016 / 3.024 / 7.008-7.016 / 12.000-12.008 / 20.016-20.020 s: the period fitted to
1,856 delays in 16 flights, RMS 4 ms; a NAV_WAYPOINT's hold from its reach as much: 1.3 s 1.312, 2.4 s
2.424, 4.7 s 4.744), the next item starts in the cycle the last one ends in, and a waypoint is seen
reached on the first cycle after its estimate enters the acceptance region (0-48 ms later, mean 17-23 ms
on the estimate's 8 ms samples, over 383 vertical legs of three examples), or in the cycle it becomes
current in when it is inside already."""


def held_s(hold_s: float, step_s: float = 0.0) -> float:
    """How long PX4 holds a timed mission item of ``hold_s`` seconds: whole navigator cycles
    (:data:`NAVIGATOR_PERIOD_S`) until at least that long has passed; on the nearest multiple of
    ``step_s`` when given (a model's clock, on which the hold starts)."""
    if not hold_s > 0.0:  # (a NaN param 1 holds nothing, as PX4's comparison with it never waits)
        return 0.0
    held = NAVIGATOR_PERIOD_S * math.ceil(hold_s / NAVIGATOR_PERIOD_S - 1e-6)
    return step_s * round(held / step_s) if step_s > 0.0 else held


def descent_velocity_bound(mpc_z_vel_max_dn: float, mpc_z_v_auto_dn: float) -> float:
    """How fast PX4's position controller may ask to descend in a mission (m/s): FlightTaskAuto widens
    MPC_Z_VEL_MAX_DN to 1.2 MPC_Z_V_AUTO_DN (``_updateTrajConstraints``) to leave the height controller room
    beyond the trajectory's descent. (The climb bound is MPC_Z_VEL_MAX_UP itself:
    MulticopterPositionControl caps the widened climb constraint back to it.)"""
    return max(mpc_z_vel_max_dn, 1.2 * mpc_z_v_auto_dn)


def constrain_xy(v0: tuple[float, float], v1: tuple[float, float], limit: float) -> tuple[float, float]:
    """PX4's ``ControlMath::constrainXY``: ``v0 + v1`` bounded to ``limit``, keeping as much of ``v0`` (the
    position controller's correction) as the bound allows before any of ``v1`` (the feed-forward)."""
    sx, sy = v0[0] + v1[0], v0[1] + v1[1]
    if math.hypot(sx, sy) <= limit:
        return sx, sy
    n0 = math.hypot(v0[0], v0[1])
    if n0 >= limit or math.hypot(v1[0] - v0[0], v1[1] - v0[1]) < 1e-3:
        return v0[0] / n0 * limit, v0[1] / n0 * limit
    n1 = math.hypot(v1[0], v1[1])
    if n0 < 1e-3:
        return v1[0] / n1 * limit, v1[1] / n1 * limit
    ux, uy = v1[0] / n1, v1[1] / n1
    m = ux * v0[0] + uy * v0[1]
    s = -m + math.sqrt(m * m - (n0 * n0 - limit * limit))
    return v0[0] + ux * s, v0[1] + uy * s
