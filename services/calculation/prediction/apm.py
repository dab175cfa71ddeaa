"""Aircraft Performance Model (APM): the point-mass parameters of a multirotor and a small catalog.

Thrust model (paper eq. 13, generalised to ``rotor_count`` rotors): ``U1 = b * sum(Omega_i^2)``; the
point-mass model has no torque balance, so every rotor turns at the same speed
``Omega = sqrt(U1 / (rotor_count * b))``. Friction is linear in air-relative velocity (paper eqs 10-12):
``k_s`` horizontally, ``k_u`` vertically (N s/m).

Power model (momentum theory; the paper gives none): total induced velocity ``v_i`` from Glauert's
equation ``v_i = v_h^2 / sqrt(u^2 + (w + v_i)^2)`` with ``v_h = sqrt(U1 / (2 rho A))``, ``A`` the total
disc area, ``u`` and ``w`` the air-relative speed in and normal to the disc plane. Electrical power::

    P = (U1 * v_i + max(F . v_air, -U1 * v_i / 2)) / hover_efficiency + avionics_power_w

where ``F . v_air`` is the work rate of the thrust on the air-relative motion (climb, drag, kinetic
energy). ``hover_efficiency`` lumps figure of merit and motor/ESC efficiency; in the catalog it is
calibrated so the hover power matches the manufacturer's hover time or hover power.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from shared.errors import InputError

__all__ = ["CATALOG", "GRAVITY_M_S2", "ApmModel", "resolve_vehicle"]

GRAVITY_M_S2 = 9.80665


@dataclass(frozen=True, slots=True)
class ApmModel:
    """One vehicle's performance model (SI units as the names say).

    Raises :class:`shared.errors.InputError` when a parameter is not positive or when the vehicle
    cannot hover (thrust at maximum rotor speed below its weight).
    """

    name: str
    source: str
    mass_kg: float
    rotor_count: int
    thrust_coefficient_n_s2: float  # b, N/(rad/s)^2
    max_rotor_speed_rad_s: float
    rotor_diameter_m: float
    k_s_n_s_m: float
    k_u_n_s_m: float
    max_tilt_deg: float
    max_speed_h_m_s: float
    max_speed_up_m_s: float
    max_speed_down_m_s: float
    max_acc_m_s2: float
    max_yaw_rate_deg_s: float
    battery_capacity_mah: float
    battery_voltage_v: float
    hover_efficiency: float
    avionics_power_w: float
    attitude_time_constant_s: float = 0.10
    """How fast the tilt follows the attitude setpoint: a first-order lag (the attitude loop's bandwidth)."""
    motor_time_constant_s: float = 0.04
    """How fast the collective thrust follows its setpoint: a first-order lag (rotor spin-up)."""
    estimate_noise_xy_m: float = 0.0
    """Standard deviation (m, per horizontal axis) of the autopilot's position estimate about its
    trajectory: PX4 slows its trajectory by the estimate's horizontal distance behind it (the time
    stretch; on a trajectory still horizontally, a climb, a descent or a hover, by the whole distance),
    so this scatter slows it on average. 0: not known (the model's own tracking error only)."""
    estimate_noise_settled_xy_m: float = 0.0
    """The same on a landing straight down from a hover the vehicle has settled in (no transit to the
    landing point first), where the estimate keeps close to its trajectory."""
    estimate_noise_z_m: float = 0.0
    """Standard deviation (m) of the autopilot's height estimate about its trajectory: PX4 reaches a
    waypoint when its estimate is within NAV_MC_ALT_RAD, so this scatter makes the time a short climb or
    descent is reached a random variable whose expectation is later than the time without it (the
    trajectory brakes as it nears the waypoint). 0: not known (reached on the model's vehicle)."""
    distance_sensor: bool = False
    """A downward distance sensor measures the height above the ground: PX4 then lands its last
    MPC_LAND_ALT3 at MPC_LAND_CRWL (without one it lands at MPC_LAND_SPEED to the ground)."""

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name in ("name", "source"):
                continue
            if f.name == "distance_sensor":
                if not isinstance(self.distance_sensor, bool):
                    raise InputError(f"vehicle {self.name!r}: distance_sensor must be true or false")
                continue
            if f.name in ("estimate_noise_xy_m", "estimate_noise_settled_xy_m", "estimate_noise_z_m"):
                if not math.isfinite(getattr(self, f.name)) or getattr(self, f.name) < 0:
                    raise InputError(f"vehicle {self.name!r}: {f.name} must be zero or positive")
                continue
            value = getattr(self, f.name)
            if not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise InputError(f"vehicle {self.name!r}: {f.name} must be a positive number, got {value!r}")
        if self.max_tilt_deg >= 90.0:
            raise InputError(f"vehicle {self.name!r}: max_tilt_deg must be below 90, "
                             f"got {self.max_tilt_deg:g}")
        if self.hover_efficiency > 1.0:
            raise InputError(f"vehicle {self.name!r}: hover_efficiency must be at most 1, "
                             f"got {self.hover_efficiency:g}")
        if self.max_thrust_n <= self.weight_n:
            raise InputError(
                f"vehicle {self.name!r} cannot hover: thrust at maximum rotor speed "
                f"({self.max_thrust_n:.1f} N = {self.rotor_count} x b x Omega_max^2) is not above its weight "
                f"({self.weight_n:.1f} N)"
            )

    @property
    def weight_n(self) -> float:
        """m * g (N)."""
        return self.mass_kg * GRAVITY_M_S2

    @property
    def max_thrust_n(self) -> float:
        """Thrust with every rotor at its maximum speed (N)."""
        return self.rotor_count * self.thrust_coefficient_n_s2 * self.max_rotor_speed_rad_s**2

    @property
    def disc_area_m2(self) -> float:
        """Total rotor disc area (m^2)."""
        return self.rotor_count * math.pi * (self.rotor_diameter_m / 2.0) ** 2

    @property
    def battery_energy_wh(self) -> float:
        """Nominal battery energy (Wh)."""
        return self.battery_capacity_mah * 1e-3 * self.battery_voltage_v

    def airframe(self) -> dict[str, float | bool]:
        """What a simulated vehicle needs to fly like this one: the ``[sim_vehicle]`` settings by name
        (linear drag only: the APM's friction is linear; the estimate's scatter, which the simulated
        vehicle draws as a random process where the prediction takes its expected effect)."""
        return {"mass_kg": self.mass_kg, "drag_linear_n_s_m": self.k_s_n_s_m,
                "drag_vertical_n_s_m": self.k_u_n_s_m, "drag_quadratic_n_s2_m2": 0.0,
                "attitude_time_constant_s": self.attitude_time_constant_s,
                "motor_time_constant_s": self.motor_time_constant_s,
                "battery_capacity_wh": self.battery_energy_wh, "hover_power_w": self.hover_power_w(),
                "distance_sensor": self.distance_sensor, "estimate_scatter_xy_m": self.estimate_noise_xy_m,
                # a landing from a settled hover: none. The simulated vehicle is held to SIH's true track,
                # whose two landings in the manoeuvre golden took 8.97-9.25 s (its estimate's 8.84-9.57 s);
                # with the predictor's 0.085 m the sim takes 9.69 s, without 9.3 s
                "estimate_scatter_settled_xy_m": 0.0, "estimate_scatter_z_m": self.estimate_noise_z_m}

    def hover_power_w(self, air_density_kg_m3: float = 1.225) -> float:
        """Electrical power in still-air hover (W)."""
        t = self.weight_n
        return (t * math.sqrt(t / (2 * air_density_kg_m3 * self.disc_area_m2)) / self.hover_efficiency
                + self.avionics_power_w)


def _b(ct: float, diameter_m: float) -> float:
    """Thrust coefficient b (N s^2) from the propeller's static C_T (T = C_T rho n^2 D^4, n in rev/s)."""
    return ct * 1.225 * diameter_m**4 / (4 * math.pi**2)


def _efficiency(mass_kg: float, rotors: int, diameter_m: float, hover_power_w: float,
                avionics_w: float) -> float:
    """hover_efficiency giving ``hover_power_w`` in still-air hover at sea level."""
    t = mass_kg * GRAVITY_M_S2
    area = rotors * math.pi * (diameter_m / 2) ** 2
    return t * math.sqrt(t / (2 * 1.225 * area)) / (hover_power_w - avionics_w)


def _omega_for(mass_kg: float, rotors: int, b: float, thrust_to_weight: float) -> float:
    return math.sqrt(thrust_to_weight * mass_kg * GRAVITY_M_S2 / (rotors * b))


def _k_s(mass_kg: float, tilt_deg: float, speed_m_s: float) -> float:
    """k_s so that the steady level speed at ``tilt_deg`` is ``speed_m_s`` (k_s v = m g tan(tilt))."""
    return mass_kg * GRAVITY_M_S2 * math.tan(math.radians(tilt_deg)) / speed_m_s


_S1000_B = _b(0.11, 0.381)
_BEBOP_B = _b(0.10, 0.152)
_GEN_B = _b(0.11, 0.559)

#: The vehicle catalog, by the ``VehicleSpec.model`` strings that resolve to it.
CATALOG: dict[str, ApmModel] = {
    "dji_s1000": ApmModel(
        name="dji_s1000",
        source=(
            "DJI Spreading Wings S1000 specifications (dji.com/spreading-wings-s1000/spec): 8 rotors, "
            "1552 (15 x 5.2 in) propellers, 4114 Pro 400 KV motors, 6S LiPo, take-off weight 6.0-11.0 kg, "
            "hover power 1500 W and hover time 15 min at 9.5 kg with 15000 mAh. Mass 9.5 kg as in that "
            "rating. Assumed: C_T 0.11 for b, thrust-to-weight 2.0 for Omega_max, top speed 16 m/s at "
            "35 deg tilt for k_s, k_u = 1.5 k_s, attitude lag 0.12 s and rotor spin-up 0.06 s (15 in "
            "propellers)."
        ),
        mass_kg=9.5,
        rotor_count=8,
        thrust_coefficient_n_s2=_S1000_B,
        max_rotor_speed_rad_s=_omega_for(9.5, 8, _S1000_B, 2.0),
        rotor_diameter_m=0.381,
        k_s_n_s_m=_k_s(9.5, 35.0, 16.0),
        k_u_n_s_m=1.5 * _k_s(9.5, 35.0, 16.0),
        max_tilt_deg=35.0,
        max_speed_h_m_s=16.0,
        max_speed_up_m_s=5.0,
        max_speed_down_m_s=3.0,
        max_acc_m_s2=5.0,
        max_yaw_rate_deg_s=150.0,
        battery_capacity_mah=15000.0,
        battery_voltage_v=22.2,
        hover_efficiency=_efficiency(9.5, 8, 0.381, 1500.0, 20.0),
        avionics_power_w=20.0,
        attitude_time_constant_s=0.12,
        motor_time_constant_s=0.06,
    ),
    "parrot_bebop2": ApmModel(
        name="parrot_bebop2",
        source=(
            "Parrot Bebop 2 specifications (parrot.com, Bebop 2 technical sheet): 500 g with battery, "
            "4 rotors, 2700 mAh 11.1 V (3S) battery, 25 min flight time, 16 m/s horizontal and 6 m/s "
            "vertical top speed. Assumed: 6 in (0.152 m) propellers with C_T 0.10, thrust-to-weight 2.2, "
            "35 deg max tilt, hover power = battery energy / 25 min, attitude lag 0.06 s and rotor spin-up "
            "0.02 s (small propellers)."
        ),
        mass_kg=0.5,
        rotor_count=4,
        thrust_coefficient_n_s2=_BEBOP_B,
        max_rotor_speed_rad_s=_omega_for(0.5, 4, _BEBOP_B, 2.2),
        rotor_diameter_m=0.152,
        k_s_n_s_m=_k_s(0.5, 35.0, 16.0),
        k_u_n_s_m=1.5 * _k_s(0.5, 35.0, 16.0),
        max_tilt_deg=35.0,
        max_speed_h_m_s=16.0,
        max_speed_up_m_s=6.0,
        max_speed_down_m_s=3.0,
        max_acc_m_s2=5.0,
        max_yaw_rate_deg_s=200.0,
        battery_capacity_mah=2700.0,
        battery_voltage_v=11.1,
        hover_efficiency=_efficiency(0.5, 4, 0.152, 2.7 * 11.1 / (25 / 60), 3.0),
        avionics_power_w=3.0,
        attitude_time_constant_s=0.06,
        motor_time_constant_s=0.02,
    ),
    "generic_quad_5kg": ApmModel(
        name="generic_quad_5kg",
        source=(
            "Generic 5 kg inspection quad, parameters assumed to be representative of the class (compare "
            "DJI Matrice 300 RTK specifications: 6.3 kg, 21 in propellers, 2 x 274 Wh, 55 min hover, "
            "23 m/s): 5.0 kg, 4 x 22 in (0.559 m) propellers with C_T 0.11, thrust-to-weight 2.0, "
            "12S 10000 mAh (44.4 V), hover time 45 min, 35 deg tilt, 17 m/s top speed, attitude lag 0.12 s "
            "and rotor spin-up 0.07 s (22 in propellers)."
        ),
        mass_kg=5.0,
        rotor_count=4,
        thrust_coefficient_n_s2=_GEN_B,
        max_rotor_speed_rad_s=_omega_for(5.0, 4, _GEN_B, 2.0),
        rotor_diameter_m=0.559,
        k_s_n_s_m=_k_s(5.0, 35.0, 17.0),
        k_u_n_s_m=1.5 * _k_s(5.0, 35.0, 17.0),
        max_tilt_deg=35.0,
        max_speed_h_m_s=17.0,
        max_speed_up_m_s=6.0,
        max_speed_down_m_s=5.0,
        max_acc_m_s2=5.0,
        max_yaw_rate_deg_s=100.0,
        battery_capacity_mah=10000.0,
        battery_voltage_v=44.4,
        hover_efficiency=_efficiency(5.0, 4, 0.559, 10.0 * 44.4 / 0.75, 15.0),
        avionics_power_w=15.0,
        attitude_time_constant_s=0.12,
        motor_time_constant_s=0.07,
    ),
    "px4_sih_quadx": ApmModel(
        name="px4_sih_quadx",
        source=(
            "PX4 v1.16 SITL's built-in quadrotor (SIH, airframe 10040 sihsim_quadx), its defaults as read "
            "from the build: SIH_MASS 1.0 kg, 4 rotors of SIH_T_MAX 5 N, linear drag SIH_KDV 1.0 N s/m "
            "(the same on every axis), SIH_T_TAU 0.05 s motor lag, MPC_TILTMAX_AIR 45 deg. Assumed: rotor "
            "speed 1000 rad/s at full thrust (b only scales rotor speed), 10 in (0.254 m) propellers and a "
            "4S 5000 mAh battery with hover efficiency 0.6 (SIH has no power model), attitude lag 0.15 s "
            "(about 1 / MC_ROLL_P). Estimate scatter: PX4's horizontal estimate about its trajectory "
            "setpoint (trajectory_setpoint against vehicle_local_position in full-rate ULogs of hv_tower, "
            "oblique_cylinder, cell_tower and solar_field) 0.27 m per axis (SD 0.19-0.31 m, zero mean, "
            "about 1.5 s correlation time) whether the trajectory moves horizontally or not (mean "
            "distance 0.31-0.42 m on climbs, descents and hovers, 0.31-0.33 m on horizontal legs), the "
            "vehicle drifting up to 2 m and back while it climbs; 0.085 m on a landing straight down from "
            "a settled hover (the manoeuvre golden's four PX4 landings). Its height estimate about the "
            "trajectory: 0.14 m (SD 0.141-0.145 m, correlation 0.9 after 1 s, 0.4 after 5 s; session "
            "14's five full-rate flights of oblique_cylinder and cell_tower, 621 climbs and descents). "
            "SIH's downward "
            "distance sensor (50 Hz, SIH_DISTSNSR_MAX 100 m) gives PX4 the height above ground: it lands "
            "the last MPC_LAND_ALT3 at MPC_LAND_CRWL."
        ),
        mass_kg=1.0,
        rotor_count=4,
        thrust_coefficient_n_s2=5.0 / 1000.0**2,
        max_rotor_speed_rad_s=1000.0,
        rotor_diameter_m=0.254,
        k_s_n_s_m=1.0,
        k_u_n_s_m=1.0,
        max_tilt_deg=45.0,
        max_speed_h_m_s=12.0,
        max_speed_up_m_s=3.0,
        max_speed_down_m_s=1.5,
        max_acc_m_s2=5.0,
        max_yaw_rate_deg_s=200.0,
        battery_capacity_mah=5000.0,
        battery_voltage_v=14.8,
        hover_efficiency=0.6,
        avionics_power_w=5.0,
        attitude_time_constant_s=0.15,
        motor_time_constant_s=0.05,
        estimate_noise_xy_m=0.27,
        estimate_noise_settled_xy_m=0.085,
        estimate_noise_z_m=0.14,
        distance_sensor=True,
    ),
}

_ALIASES = {
    "s1000": "dji_s1000",
    "dji s1000": "dji_s1000",
    "bebop2": "parrot_bebop2",
    "bebop 2": "parrot_bebop2",
    "parrot bebop 2": "parrot_bebop2",
    "generic": "generic_quad_5kg",
    "": "generic_quad_5kg",
    "sih": "px4_sih_quadx",
    "px4_sitl": "px4_sih_quadx",
}


def resolve_vehicle(model: str | ApmModel) -> ApmModel:
    """The catalog entry for a ``VehicleSpec.model`` string (case-insensitive; ``""`` = generic quad).

    Raises :class:`shared.errors.InputError` naming the known models when ``model`` is unknown.
    """
    if isinstance(model, ApmModel):
        return model
    key = model.strip().lower().replace("-", "_")
    key = _ALIASES.get(key, key)
    if key not in CATALOG:
        raise InputError(f"vehicle model {model!r} is not in the catalog "
                         f"(known: {', '.join(sorted(CATALOG))})")
    return CATALOG[key]
