"""PX4 v1.16 multicopter mission guidance parameters, by their PX4 names, with the v1.16 defaults.

What they drive (PX4 ``FlightTaskAuto`` and the navigator's ``MissionBlock``), as modelled by
:mod:`.instructions`:

* Horizontal legs follow a jerk-limited (double-S) profile: speed ``MPC_XY_CRUISE``, acceleration
  ``MPC_ACC_HOR``, jerk ``MPC_JERK_AUTO``; vertical legs climb at ``MPC_Z_V_AUTO_UP`` with
  ``MPC_ACC_UP_MAX`` and descend at ``MPC_Z_V_AUTO_DN`` with ``MPC_ACC_DOWN_MAX``; an oblique leg gets the
  tightest per-axis limit projected on its direction (PX4 synchronises the xy and z trajectories).
* The target speed at a waypoint is zero unless the leg and the next one are horizontal at the same
  altitude (``NAV_MC_ALT_RAD``), the waypoint has no hold time and the turn is straight
  (PX4 ``math::trajectory::computeXYSpeedFromWaypoints``: corner speed ``sqrt(MPC_XY_TRAJ_P *
  MPC_ACC_HOR * NAV_ACC_RAD * tan(alpha / 2))``).
* A waypoint is *reached* inside ``NAV_ACC_RAD`` horizontally and ``NAV_MC_ALT_RAD`` vertically; its
  hold time (loiter time, mission item param 1) counts from then, and it is left only once the yaw
  error is below ``MIS_YAW_ERR`` (``MissionBlock::is_mission_item_reached_or_completed``).
* Yaw moves to the target waypoint's yaw from the start of the leg at ``MPC_YAWRAUTO_MAX``, without an
  acceleration limit: ``FlightTaskAuto::_limitYawRate`` limits the rate only (``MPC_YAWRAUTO_ACC`` is kept
  as the vehicle reports it, for GotoControl, which a mission does not use).
* Take-off climbs vertically at ``MPC_TKO_SPEED`` below ``MPC_LAND_ALT1``; the climb limit ramps over
  ``MPC_TKO_RAMP_T`` from ``-g / MPC_Z_VEL_P_ACC`` (the speed asking for zero thrust) to ``MPC_TKO_SPEED``,
  so the vehicle leaves the ground where it crosses zero and the limit then grows at
  ``(MPC_TKO_SPEED + g / MPC_Z_VEL_P_ACC) / MPC_TKO_RAMP_T``; landing descends at ``MPC_Z_V_AUTO_DN``
  above ``MPC_LAND_ALT1``, blends linearly down to ``MPC_LAND_SPEED`` at ``MPC_LAND_ALT2`` and keeps it to
  touch-down
  (``FlightTaskAuto``: ``math::gradual(dist_to_ground, ALT2, ALT1, LAND_SPEED, speed_down)``).

* The vehicle follows the trajectory through PX4's position controller (``MPC_XY_P``, ``MPC_Z_P``) and
  velocity PID (``MPC_XY_VEL_P/I/D_ACC``, ``MPC_Z_VEL_P/I/D_ACC``); the trajectory waits for a vehicle that
  lags behind it (``MPC_XY_ERR_MAX``). The controller's velocity setpoint is bounded by ``MPC_XY_VEL_MAX``,
  ``MPC_Z_VEL_MAX_UP`` and ``max(MPC_Z_VEL_MAX_DN, 1.2 MPC_Z_V_AUTO_DN)`` (``MulticopterPositionControl``
  with ``FlightTaskAuto::_updateTrajConstraints``): with the defaults a mission climbs as fast as the
  controller may, so a vehicle behind a climbing trajectory stays behind until it brakes.

Sources of the defaults: PX4-Autopilot ``src/modules/mc_pos_control/multicopter_autonomous_params.yaml``,
``multicopter_takeoff_land_params.yaml``, ``multicopter_position_control_limits_params.yaml``,
``src/modules/navigator/navigator_params.yaml`` and ``mission_params.yaml``; ``NAV_ACC_RAD`` is 10 m in
the navigator table but every multicopter airframe sets 2 m in ``ROMFS/px4fmu_common/init.d/rc.mc_defaults``.
Every default here equals what the v1.16.0 SITL build reports over the parameter protocol (checked by
``tests/integration/drone_interface/test_px4_parameters.py``); ``MPC_YAWRAUTO_MAX`` is 45 deg/s there
although the parameter file of the main branch says 60. A real vehicle's own values come through
:meth:`GuidanceParams.from_px4_params` (the drone interface reads them).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields, replace

from shared.errors import InputError

__all__ = ["PX4_NAMES", "GuidanceParams"]


@dataclass(frozen=True, slots=True)
class GuidanceParams:
    """The autopilot's mission guidance parameters (SI units: m, s, deg as the names say).

    Field ``mpc_xy_cruise_m_s`` is PX4 ``MPC_XY_CRUISE`` and so on: see :data:`PX4_NAMES`.
    """

    mpc_xy_cruise_m_s: float = 5.0
    mpc_xy_vel_max_m_s: float = 12.0
    mpc_acc_hor_m_s2: float = 3.0
    mpc_jerk_auto_m_s3: float = 4.0
    mpc_z_v_auto_up_m_s: float = 3.0
    mpc_z_v_auto_dn_m_s: float = 1.5
    mpc_acc_up_max_m_s2: float = 4.0
    mpc_acc_down_max_m_s2: float = 3.0
    mpc_z_vel_max_up_m_s: float = 3.0
    mpc_z_vel_max_dn_m_s: float = 1.5
    mpc_tko_speed_m_s: float = 1.5
    mpc_tko_ramp_t_s: float = 3.0
    mpc_z_vel_p_acc: float = 4.0
    mpc_z_vel_i_acc: float = 2.0
    mpc_z_vel_d_acc: float = 0.0
    mpc_xy_p: float = 0.95
    mpc_z_p: float = 1.0
    mpc_xy_vel_p_acc: float = 1.8
    mpc_xy_vel_i_acc: float = 0.4
    mpc_xy_vel_d_acc: float = 0.2
    mpc_xy_err_max_m: float = 2.0
    mpc_land_speed_m_s: float = 0.7
    mpc_land_alt1_m: float = 10.0
    mpc_land_alt2_m: float = 5.0
    mpc_land_alt3_m: float = 1.0
    mpc_land_crwl_m_s: float = 0.3
    mpc_yawrauto_max_deg_s: float = 45.0
    mpc_yawrauto_acc_deg_s2: float = 60.0
    mpc_xy_traj_p: float = 0.5
    mpc_tiltmax_air_deg: float = 45.0
    nav_acc_rad_m: float = 2.0
    nav_mc_alt_rad_m: float = 0.8
    mis_yaw_err_deg: float = 12.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in _MAY_BE_ZERO:
                if not math.isfinite(value) or value < 0.0:
                    raise InputError(f"guidance {PX4_NAMES[f.name]} ({f.name}) must be zero or positive, "
                                     f"got {value!r}")
            elif not math.isfinite(value) or value <= 0.0:
                raise InputError(f"guidance {PX4_NAMES[f.name]} ({f.name}) must be a positive number, "
                                 f"got {value!r}")
        if self.mpc_land_alt2_m >= self.mpc_land_alt1_m:
            raise InputError(
                f"guidance MPC_LAND_ALT2 ({self.mpc_land_alt2_m:g} m) must be below MPC_LAND_ALT1 "
                f"({self.mpc_land_alt1_m:g} m)"
            )

    @classmethod
    def from_px4_params(cls, params: Mapping[str, float]) -> GuidanceParams:
        """Build from a PX4 parameter table (e.g. read from the vehicle); unknown names are ignored,
        missing ones keep the v1.16 default."""
        by_px4 = {v: k for k, v in PX4_NAMES.items()}
        return replace(cls(), **{by_px4[k]: float(v) for k, v in params.items() if k in by_px4})

    def to_px4_params(self) -> dict[str, float]:
        """The parameters by PX4 name."""
        return {PX4_NAMES[f.name]: float(getattr(self, f.name)) for f in fields(self)}


#: Field name -> PX4 parameter id.
PX4_NAMES: dict[str, str] = {
    f.name: f.name.rsplit("_", 2)[0].upper()
    if f.name.endswith(("_m_s", "_m_s2", "_m_s3", "_deg_s", "_deg_s2"))
    else f.name.rsplit("_", 1)[0].upper()
    for f in fields(GuidanceParams)
}
PX4_NAMES["mpc_xy_traj_p"] = "MPC_XY_TRAJ_P"
PX4_NAMES.update({name: name.upper() for name in (
    "mpc_z_vel_p_acc", "mpc_z_vel_i_acc", "mpc_z_vel_d_acc", "mpc_xy_p", "mpc_z_p", "mpc_xy_vel_p_acc",
    "mpc_xy_vel_i_acc", "mpc_xy_vel_d_acc")})
_MAY_BE_ZERO = frozenset(
    {"mpc_land_alt3_m", "mpc_z_vel_i_acc", "mpc_z_vel_d_acc", "mpc_xy_vel_i_acc", "mpc_xy_vel_d_acc"})
