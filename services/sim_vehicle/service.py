"""Bus adapter of the simulated vehicle: runs one PX4-like vehicle and publishes its true state.

The vehicle itself speaks only MAVLink (UDP, PX4 SITL ports); the bus sees its presence
(``mds/svc/sim_vehicle/<N>``) and its true state (``mds/sim/<N>/truth``), never commands.
"""

from __future__ import annotations

import argparse
import logging
import threading
from collections.abc import Sequence

from services.sim_vehicle.vehicle import SimVehicleConfig, VehicleState, run_vehicle
from shared.bus import keys
from shared.bus.api import Handle
from shared.config import SimVehicleSettings
from shared.errors import InputError
from shared.messages.telemetry import SimTruth
from shared.runtime import ServiceContext, service_arg_parser

__all__ = ["SERVICE", "attach", "build_parser", "config_from_args", "describe"]

SERVICE = "sim_vehicle"

_log = logging.getLogger(__name__)
_described = {"text": "sim_vehicle: not started"}


def build_parser(prog: str | None = None) -> argparse.ArgumentParser:
    """The simulated vehicle's options (``mds run sim_vehicle``; ``mds sim`` is this parser as ``prog``)."""
    parser = service_arg_parser(SERVICE, instance_default="1", instance_metavar="N",
                                instance_help="the vehicle instance N (default 1): its ports and system id")
    if prog is not None:
        parser.prog = prog
    parser.description = ("Run a PX4-like simulated vehicle speaking MAVLink 2 over UDP (PX4 SITL ports: "
                          "instance N sends to the API port 14540+N and the ground-station port 14550).")
    parser.add_argument("--id", dest="instance", metavar="N", help="the same as --instance")
    parser.add_argument("--speed-factor", type=float, default=None,
                        help="simulated seconds per wall second (default [sim_vehicle] speed_factor; "
                             "0 = fastest)")
    parser.add_argument("--home", default=None, metavar="LAT,LON,ALT",
                        help="home position, degrees and metres AMSL (default [sim_vehicle] home)")
    parser.add_argument("--gcs-port", type=int, default=None, help="ground-station UDP port (0 = off)")
    parser.add_argument("--api-port", type=int, default=None, help="API UDP port (default 14540 + N)")
    parser.add_argument("--seed", type=int, default=None, help="seed of noise and gusts")
    parser.add_argument("--wind", default="0,0", metavar="EAST,NORTH",
                        help="steady wind (m/s, the air's velocity; the same order as `mds calc --wind`)")
    parser.add_argument("--gust-std", type=float, default=0.0, help="gust standard deviation (m/s)")
    parser.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                        help="PX4 parameter override (repeatable), e.g. MPC_XY_CRUISE=8")
    return parser


def _floats(text: str, count: int, what: str) -> list[float]:
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != count:
        raise InputError(f"{what}: expected {count} comma-separated numbers, got {text!r}")
    return values


def config_from_args(args: argparse.Namespace,
                     defaults: SimVehicleSettings | None = None) -> SimVehicleConfig:
    """The vehicle configuration from the command line over the settings; :class:`InputError` names a bad
    one."""
    defaults = defaults or SimVehicleSettings()
    try:
        instance = int(args.instance)
    except ValueError:
        raise InputError(
            f"--instance: a simulated vehicle's instance is a number, not {args.instance!r}") from None
    gcs_port = args.gcs_port if args.gcs_port is not None else defaults.gcs_port
    fields: dict[str, object] = {
        "instance": instance,
        "speed_factor": args.speed_factor if args.speed_factor is not None else defaults.speed_factor,
        "gcs_port": gcs_port or None,
        "api_port": args.api_port,
        "seed": args.seed if args.seed is not None else defaults.seed,
        "gust_std_m_s": args.gust_std,
        "mass_kg": defaults.mass_kg,
        "drag_linear_n_s_m": defaults.drag_linear_n_s_m,
        "drag_quadratic_n_s2_m2": defaults.drag_quadratic_n_s2_m2,
        "drag_vertical_n_s_m": defaults.drag_vertical_n_s_m,
        "attitude_time_constant_s": defaults.attitude_time_constant_s,
        "motor_time_constant_s": defaults.motor_time_constant_s,
        "battery_capacity_wh": defaults.battery_capacity_wh,
        "hover_power_w": defaults.hover_power_w,
        "distance_sensor": defaults.distance_sensor,
        "estimate_scatter_xy_m": defaults.estimate_scatter_xy_m,
        "estimate_scatter_settled_xy_m": defaults.estimate_scatter_settled_xy_m,
        "estimate_scatter_z_m": defaults.estimate_scatter_z_m,
    }
    home = tuple(_floats(args.home, 3, "--home")) if args.home else defaults.home
    if home is not None:
        lat, lon, alt = home
        fields |= {"home_latitude_deg": lat, "home_longitude_deg": lon, "home_altitude_amsl_m": alt}
    east, north = _floats(args.wind, 2, "--wind")
    fields |= {"wind_north_m_s": north, "wind_east_m_s": east}
    params: dict[str, float] = {}
    for item in args.param:
        name, sep, value = item.partition("=")
        if not sep:
            raise InputError(f"--param: expected NAME=VALUE, got {item!r}")
        params[name.strip()] = _floats(value, 1, f"--param {name}")[0]
    fields["params"] = params
    try:
        return SimVehicleConfig(**fields)
    except ValueError as exc:
        raise InputError(f"simulated vehicle settings: {exc}") from None


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Start the vehicle on its own thread; stop it (and close its sockets) when the service stops."""
    config = config_from_args(ctx.args, ctx.settings.sim_vehicle)
    vehicle_id = str(ctx.instance)
    key = keys.sim_truth(vehicle_id)
    counter = {"seq": 0}

    def on_state(state: VehicleState) -> None:
        fields = state.model_dump()
        fields["altitude_above_home_m"] = fields.pop("relative_altitude_m")
        truth = SimTruth(vehicle_id=vehicle_id, seq=counter["seq"], **fields)
        counter["seq"] += 1
        ctx.bus.publish(key, truth)
        _described["text"] = (f"sim_vehicle {vehicle_id}: sysid {state.system_id}, {state.mode}, "
                              f"{'armed' if state.armed else 'disarmed'}, t={state.time_s:.1f} s")

    stop = threading.Event()
    failed: list[BaseException] = []

    def run() -> None:
        try:
            run_vehicle(config, stop, on_state)
        except Exception as exc:  # a vehicle that cannot run ends the process (the supervisor restarts it)
            failed.append(exc)
            _log.exception("the simulated vehicle stopped")
            ctx.stop.set()

    thread = threading.Thread(target=run, name=f"sim-vehicle-{vehicle_id}", daemon=True)
    thread.start()
    _described["text"] = (f"sim_vehicle {vehicle_id}: sysid {config.resolved_system_id}, "
                          f"MAVLink on udp 127.0.0.1:{config.resolved_api_port} (api) "
                          f"and :{config.gcs_port} (gcs)")
    _log.info("vehicle started", extra={"system_id": config.resolved_system_id,
                                        "api_port": config.resolved_api_port,
                                        "gcs_port": config.gcs_port, "speed_factor": config.speed_factor})

    class _VehicleHandle:
        def close(self) -> None:
            stop.set()
            thread.join(10)

    return [_VehicleHandle()]


def describe() -> str:
    """One line for the trace: the vehicle's identity and state."""
    return _described["text"]
