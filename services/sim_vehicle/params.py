"""The PX4 parameter table of the simulated vehicle: names, types, defaults and bounds as in PX4 v1.16.

PX4 sends every parameter in ``PARAM_VALUE.param_value`` (a float field) with *bytewise* encoding
(:mod:`shared.mavlink.parameters`): :func:`encode_value` and :func:`decode_value` apply it to a
parameter of this table.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from shared.mavlink.parameters import MAV_PARAM_TYPE_INT32, MAV_PARAM_TYPE_REAL32, decode_wire, encode_wire

__all__ = [
    "MAV_PARAM_TYPE_INT32",
    "MAV_PARAM_TYPE_REAL32",
    "PX4_PARAMETERS",
    "ParamSpec",
    "ParamTable",
    "decode_value",
    "encode_value",
]


@dataclass(frozen=True, slots=True)
class ParamSpec:
    """One PX4 parameter: its id (at most 16 characters), MAVLink type, default and bounds."""

    name: str
    param_type: int
    default: float
    min_value: float
    max_value: float
    description: str


def _f(name: str, default: float, lo: float, hi: float, description: str) -> ParamSpec:
    return ParamSpec(name, MAV_PARAM_TYPE_REAL32, default, lo, hi, description)


def _i(name: str, default: int, lo: int, hi: int, description: str) -> ParamSpec:
    return ParamSpec(name, MAV_PARAM_TYPE_INT32, float(default), float(lo), float(hi), description)


#: PX4 v1.16 multicopter defaults for the parameters the simulated vehicle reads.
PX4_PARAMETERS: tuple[ParamSpec, ...] = (
    _f("MPC_XY_CRUISE", 5.0, 3.0, 20.0, "mission cruise speed, m/s"),
    _f("MPC_XY_VEL_MAX", 12.0, 0.0, 20.0, "maximum horizontal speed, m/s"),
    _f("MPC_Z_VEL_MAX_UP", 3.0, 0.5, 8.0, "maximum climb rate, m/s"),
    _f("MPC_Z_VEL_MAX_DN", 1.5, 0.5, 4.0, "maximum descent rate, m/s"),
    _f("MPC_ACC_HOR", 3.0, 2.0, 15.0, "horizontal acceleration in auto modes, m/s^2"),
    _f("MPC_ACC_UP_MAX", 4.0, 2.0, 15.0, "maximum upward acceleration, m/s^2"),
    _f("MPC_ACC_DOWN_MAX", 3.0, 2.0, 15.0, "maximum downward acceleration, m/s^2"),
    _f("MPC_JERK_AUTO", 4.0, 1.0, 80.0, "jerk limit in auto modes, m/s^3"),
    _f("MPC_TILTMAX_AIR", 45.0, 20.0, 89.0, "maximum tilt in air, deg"),
    _f("MPC_YAWRAUTO_MAX", 45.0, 0.0, 360.0, "maximum yaw rate in auto modes, deg/s"),
    _f("MPC_YAWRAUTO_ACC", 60.0, 5.0, 360.0, "maximum yaw acceleration in auto modes, deg/s^2"),
    _f("MPC_Z_V_AUTO_UP", 3.0, 0.5, 8.0, "climb rate in auto modes, m/s"),
    _f("MPC_Z_V_AUTO_DN", 1.5, 0.5, 4.0, "descent rate in auto modes, m/s"),
    _f("MPC_XY_TRAJ_P", 0.5, 0.1, 1.0, "share of MPC_ACC_HOR used for the turn at a waypoint"),
    _f("MPC_XY_ERR_MAX", 2.0, 0.1, 10.0, "lag behind the trajectory at which it stops, m"),
    _f("MPC_TKO_RAMP_T", 3.0, 0.1, 1.0e3,
       "takeoff ramp time: the climb-rate limit grows to MPC_TKO_SPEED, s"),
    _f("MPC_TKO_SPEED", 1.5, 1.0, 5.0, "takeoff climb rate, m/s"),
    _f("MPC_LAND_SPEED", 0.7, 0.6, 4.0, "landing descent rate, m/s"),
    _f("MPC_LAND_ALT1", 10.0, 0.0, 122.0, "altitude to start slowing down for landing, m"),
    _f("MPC_LAND_ALT2", 5.0, 0.0, 122.0, "altitude below which to descend at land speed, m"),
    _f("MPC_LAND_ALT3", 1.0, 0.0, 122.0, "height below which to crawl, with a distance sensor, m"),
    _f("MPC_LAND_CRWL", 0.3, 0.1, 122.0, "landing crawl descent rate below MPC_LAND_ALT3, m/s"),
    _f("MPC_XY_P", 0.95, 0.0, 2.0, "horizontal position gain, 1/s"),
    _f("MPC_Z_P", 1.0, 0.0, 1.5, "vertical position gain, 1/s"),
    _f("MPC_XY_VEL_P_ACC", 1.8, 1.2, 5.0, "horizontal velocity P gain, 1/s"),
    _f("MPC_XY_VEL_I_ACC", 0.4, 0.0, 60.0, "horizontal velocity I gain, 1/s^2"),
    _f("MPC_XY_VEL_D_ACC", 0.2, 0.1, 2.0, "horizontal velocity D gain"),
    _f("MPC_Z_VEL_P_ACC", 4.0, 2.0, 15.0, "vertical velocity P gain, 1/s"),
    _f("MPC_Z_VEL_I_ACC", 2.0, 0.2, 3.0, "vertical velocity I gain, 1/s^2"),
    _f("MPC_Z_VEL_D_ACC", 0.0, 0.0, 2.0, "vertical velocity D gain"),
    _f("MPC_THR_HOVER", 0.5, 0.1, 0.8, "hover thrust, normalised"),
    _f("NAV_ACC_RAD", 2.0, 0.05, 200.0, "waypoint acceptance radius, m"),
    _f("NAV_MC_ALT_RAD", 0.8, 0.05, 200.0, "multicopter altitude acceptance radius, m"),
    _f("MIS_TAKEOFF_ALT", 2.5, 0.0, 1000.0, "default takeoff altitude above home, m"),
    _f("MIS_YAW_TMT", -1.0, -1.0, 20.0, "time-out for yaw acceptance, s (-1: none)"),
    _f("MIS_YAW_ERR", 12.0, 0.0, 90.0, "yaw acceptance error, deg"),
    _f("RTL_RETURN_ALT", 30.0, 0.0, 150.0, "RTL return altitude above home, m"),
    _f("RTL_DESCEND_ALT", 30.0, 2.0, 100.0, "RTL loiter altitude above home, m"),
    _f("RTL_LAND_DELAY", 0.0, -1.0, 300.0, "RTL delay before landing, s"),
    _f("COM_DL_LOSS_T", 10.0, 5.0, 300.0, "data-link loss timeout, s"),
    _i("NAV_DLL_ACT", 0, 0, 6, "data-link loss action: 0 off, 1 hold, 2 RTL, 3 land"),
    _f("COM_DISARM_LAND", 2.0, -1.0, 20.0, "disarm this long after landing, s"),
    _f("BAT_LOW_THR", 0.15, 0.12, 0.5, "low battery threshold, fraction"),
    _f("BAT_CRIT_THR", 0.07, 0.05, 0.5, "critical battery threshold, fraction"),
    _f("BAT_EMERGEN_THR", 0.05, 0.03, 0.5, "emergency battery threshold, fraction"),
    _i(
        "COM_LOW_BAT_ACT", 0, 0, 3, "low battery action: 0 warn, 2 land, 3 RTL at critical, land at emergency"
    ),
    _f("COM_ARM_BAT_MIN", 0.0, 0.0, 0.9, "minimum battery to arm, fraction (0 uses BAT_LOW_THR)"),
    _i("GF_ACTION", 2, 0, 5, "geofence breach action: 0 none, 1 warn, 2 hold, 3 RTL, 4 terminate, 5 land"),
    _f("GF_MAX_HOR_DIST", 0.0, 0.0, 10000.0, "maximum horizontal distance from home, m (0 off)"),
    _f("GF_MAX_VER_DIST", 0.0, 0.0, 10000.0, "maximum height above home, m (0 off)"),
    _i("MAV_SYS_ID", 1, 1, 250, "MAVLink system id"),
    _i("MAV_TYPE", 2, 0, 22, "MAV type (2 quadrotor)"),
    _i("SYS_AUTOSTART", 4001, 0, 9999999, "airframe (4001 generic quadcopter)"),
)


def encode_value(spec: ParamSpec, value: float) -> float:
    """The float carried in ``PARAM_VALUE.param_value`` for *value* (bytewise for INT32, as PX4)."""
    return encode_wire(value, spec.param_type)


def decode_value(spec: ParamSpec, wire: float) -> float:
    """Inverse of :func:`encode_value`; a value that does not fit an int32 raises ``ValueError``."""
    return decode_wire(wire, spec.param_type)


class ParamTable:
    """The vehicle's parameters, addressed by name or index, with PX4 defaults.

    Parameters
    ----------
    overrides
        Values to start with instead of the defaults, by name.
    """

    def __init__(self, overrides: dict[str, float] | None = None) -> None:
        self._specs = {spec.name: spec for spec in PX4_PARAMETERS}
        self._order = [spec.name for spec in PX4_PARAMETERS]
        self._values = {spec.name: spec.default for spec in PX4_PARAMETERS}
        for name, value in (overrides or {}).items():
            if not self.set(name, value):
                raise KeyError(f"unknown PX4 parameter {name!r} or value {value!r} out of bounds")

    def __len__(self) -> int:
        return len(self._order)

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def spec(self, name: str) -> ParamSpec | None:
        """The parameter's spec, or ``None`` if the vehicle has no such parameter."""
        return self._specs.get(name)

    def name_at(self, index: int) -> str | None:
        """The name of the parameter at *index*, or ``None`` out of range."""
        return self._order[index] if 0 <= index < len(self._order) else None

    def index_of(self, name: str) -> int:
        """The index of *name* (``ValueError`` if unknown)."""
        return self._order.index(name)

    def set(self, name: str, value: float) -> bool:
        """Set a parameter; False (and no change) if unknown, not finite or out of its bounds."""
        spec = self._specs.get(name)
        if spec is None or not math.isfinite(value):
            return False
        if spec.param_type == MAV_PARAM_TYPE_INT32:
            value = float(round(value))
        if not spec.min_value <= value <= spec.max_value:
            return False
        self._values[name] = value
        return True
