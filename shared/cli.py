"""The ``mds`` command line: one entry point for every user-facing operation.

Each sub-command is a function ``cmd_<name>(args, settings) -> int``; errors of the MDS tree become one
line on stderr and a non-zero exit code (2 for bad input or configuration, 1 for everything else).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
import uuid
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from shared import __version__
from shared.bus import keys
from shared.config import MdsSettings, load_settings
from shared.errors import BusError, ConfigError, InputError, MdsError, ProcessError

__all__ = ["main"]

Command = Callable[[argparse.Namespace, MdsSettings], int]


# -- system --------------------------------------------------------------------------------------
def cmd_up(args: argparse.Namespace, settings: MdsSettings) -> int:
    from shared.supervisor import read_state, running_pid, state_paths

    if args.foreground:
        from shared.supervisor import main as supervisor_main

        return supervisor_main()
    paths = state_paths(settings)
    running = running_pid(paths)
    if running is not None:
        raise ProcessError(f"MDS is already running (supervisor pid {running}); `mds down` stops it")
    paths.logs.mkdir(parents=True, exist_ok=True)
    log_path = paths.logs / "supervisor.log"
    with open(log_path, "ab") as log:
        proc = subprocess.Popen(
            [sys.executable, "-m", "shared.supervisor"],
            stdin=subprocess.DEVNULL,
            stdout=log,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )
    limit = settings.supervisor.start_timeout_s + 10
    deadline = time.monotonic() + limit
    while True:
        code = proc.poll()
        if code is not None:
            tail = log_path.read_text(errors="replace").splitlines()[-8:]
            print("\n".join(tail), file=sys.stderr)
            raise ProcessError(
                f"the supervisor exited with code {code} during start-up; full log: {log_path}"
            )
        state = read_state(settings)
        if state and state.get("ready") and state.get("supervisor_pid") == proc.pid:
            break
        if time.monotonic() > deadline:
            raise ProcessError(f"MDS did not come up within {limit:g} s; see {log_path}")
        time.sleep(0.1)
    print(f"MDS is up (supervisor pid {proc.pid}); logs in {paths.logs}")
    return _print_status(settings, as_json=False)


def cmd_down(args: argparse.Namespace, settings: MdsSettings) -> int:
    from shared.supervisor import stop_supervisor

    if stop_supervisor(settings):
        print("MDS is down")
    else:
        print("MDS was not running")
    return 0


def cmd_status(args: argparse.Namespace, settings: MdsSettings) -> int:
    return _print_status(settings, as_json=args.json)


def expected_services(settings: MdsSettings) -> list[str]:
    """The services ``mds up`` runs: every one but those whose processes are all ``[supervisor] disabled``."""
    from shared.supervisor import enabled_services, load_layout

    try:
        layout = load_layout(settings.supervisor.layout)
        enabled = {spec.service for spec in enabled_services(layout, settings.supervisor.disabled)}
    except ConfigError:
        return list(keys.SERVICES)
    left_out = {spec.service for spec in layout.service} - enabled
    return [s for s in keys.SERVICES if s not in left_out]


def _print_status(settings: MdsSettings, *, as_json: bool) -> int:
    from shared.bus.zenoh_bus import open_bus
    from shared.messages.system import ServiceInfo, ServiceInfoRequest
    from shared.supervisor import read_state

    state = read_state(settings) or {}
    restarts = {p["token"]: p["restarts"] for p in state.get("processes", {}).values()}
    if "router" in state:
        restarts[keys.service_token("router", "main").expr] = state["router"]["restarts"]
    rows: list[dict[str, Any]] = []
    with open_bus(settings.bus, wait_s=2.0) as bus:
        for token in bus.alive(keys.service_token()):
            _, _, service, instance = token.split("/")
            row: dict[str, Any] = {"service": service, "instance": instance, "restarts": restarts.get(token)}
            if service != "router":
                try:
                    info = bus.request(
                        keys.service_info(service, instance), ServiceInfoRequest(), ServiceInfo
                    )
                    row |= {
                        "pid": info.pid,
                        "host": info.host,
                        "uptime_s": round(info.uptime_s, 1),
                        "received": info.bus.received,
                        "invalid": info.bus.invalid,
                    }
                except BusError as exc:
                    row["error"] = str(exc)
            rows.append(row)
    if as_json:
        print(json.dumps({"services": rows, "supervisor_pid": state.get("supervisor_pid")}, indent=2))
        return 0
    columns = ("service", "instance", "pid", "host", "uptime_s", "received", "invalid", "restarts")
    table = [tuple(c.upper() for c in columns)]
    table += [tuple("-" if r.get(c) is None else str(r[c]) for c in columns) for r in rows]
    widths = [max(len(line[i]) for line in table) for i in range(len(columns))]
    for line in table:
        print("  ".join(cell.ljust(w) for cell, w in zip(line, widths, strict=True)).rstrip())
    missing = [s for s in expected_services(settings) if s not in {r["service"] for r in rows}]
    if missing:
        print(f"not running: {', '.join(missing)}")
    return 0


def cmd_run(args: argparse.Namespace, settings: MdsSettings) -> int:
    import importlib

    if args.service not in keys.SERVICES:
        raise InputError(f"unknown service {args.service!r}; choose one of {', '.join(keys.SERVICES)}")
    module = importlib.import_module(f"services.{args.service}.__main__")
    return int(module.main(args.rest))


def cmd_sim(args: argparse.Namespace, settings: MdsSettings) -> int:
    from services.sim_vehicle.service import SERVICE, attach, build_parser, describe
    from shared.runtime import run_service

    return int(run_service(SERVICE, args.rest, attach, describe, parser=build_parser(prog="mds sim")))


def cmd_router(args: argparse.Namespace, settings: MdsSettings) -> int:
    from shared.bus.router import main as router_main

    return router_main(args.rest)


def cmd_trace(args: argparse.Namespace, settings: MdsSettings) -> int:
    from shared.bus.zenoh_bus import open_bus
    from shared.messages.system import TraceReply, TraceRequest

    route = args.route.split(",") if args.route else expected_services(settings)
    for service in route:
        if service not in keys.SERVICES:
            raise InputError(f"--route: unknown service {service!r}; choose from {', '.join(keys.SERVICES)}")
    try:
        request = TraceRequest(trace_id=uuid.uuid4().hex[:12], route=route, hop_timeout_s=args.timeout)
    except ValueError as exc:
        raise InputError(f"--route: {exc}") from None
    with open_bus(settings.bus, wait_s=2.0) as bus:
        sent_ns = time.time_ns()
        reply = bus.request(
            keys.service_trace(route[0]), request, TraceReply, timeout_s=args.timeout * len(route)
        )
        total_ms = (time.time_ns() - sent_ns) / 1e6
    if args.json:
        print(reply.model_dump_json(indent=2))
        return 0
    print(f"trace {reply.trace_id}: {len(reply.hops)} hops, round trip {total_ms:.2f} ms")
    for hop in reply.hops:
        at_ms = (hop.received_unix_ns - sent_ns) / 1e6
        print(f"  +{at_ms:7.2f} ms  {hop.service}/{hop.instance} (pid {hop.pid})  {hop.detail}")
    return 0


def cmd_demo(args: argparse.Namespace, settings: MdsSettings) -> int:
    """The end-to-end demo (see :mod:`shared.demo`); it starts its own MDS and stops it afterwards."""
    from shared.demo import DemoOptions, run_demo
    from shared.supervisor import running_pid, state_paths

    running = running_pid(state_paths(settings))
    if running is not None:
        raise ProcessError(f"MDS is already running (supervisor pid {running}): the demo starts its own "
                           "(simulated vehicle at a speed factor); run `mds down` first")
    px4 = None
    if args.px4 is not None:
        from shared.px4_sitl import px4_sitl_path

        px4, why = (Path(args.px4), None) if args.px4 else px4_sitl_path()
        if px4 is None:
            raise ConfigError(f"--px4: {why}")
        if not px4.is_file():
            raise ConfigError(f"--px4: no PX4 SITL launcher at {px4}")
    options = DemoOptions(mission=Path(args.mission) if args.mission else None,
                          speed_factor=args.speed_factor, keep=args.keep, flight_timeout_s=args.timeout,
                          out=Path(args.out) if args.out else None, px4=px4, px4_instance=args.px4_instance)

    def start() -> None:
        cmd_up(argparse.Namespace(foreground=False), load_settings())

    def stop() -> None:
        cmd_down(argparse.Namespace(), load_settings())

    def trace() -> None:
        cmd_trace(argparse.Namespace(route=None, timeout=5.0, json=False), load_settings())

    return run_demo(options, start, stop, trace)


def _progress_printer(enabled: bool) -> Callable[[str, float], None] | None:
    """A progress line on stderr, rewritten in place on a terminal."""
    if not enabled:
        return None
    tty = sys.stderr.isatty()
    last = {"stage": ""}

    def show(stage: str, fraction: float) -> None:
        if tty:
            bar = "#" * int(30 * fraction)
            print(
                f"\r  [{bar:<30}] {fraction:4.0%} {stage:<12}",
                end="" if fraction < 1 else "\n",
                file=sys.stderr,
            )
        elif stage != last["stage"]:
            print(f"  {fraction:4.0%} {stage}", file=sys.stderr)
        last["stage"] = stage

    return show


def cmd_calc(args: argparse.Namespace, settings: MdsSettings) -> int:
    from services.calculation.outputs import load_mission
    from services.calculation.pipeline import DEFAULT_GUIDANCE_SOURCE, calculate, write_outputs

    mission = load_mission(args.mission)
    weather = None
    if args.wind:
        from services.calculation.prediction import WeatherModel

        try:
            east, north = (float(v) for v in args.wind.split(","))
        except ValueError:
            raise InputError(f"--wind: expected EAST,NORTH in m/s, got {args.wind!r}") from None
        weather = WeatherModel(wind_enu_m_s=(east, north, 0.0))
    guidance, source = None, DEFAULT_GUIDANCE_SOURCE
    if args.params:
        from services.calculation.prediction import GuidanceParams
        from shared.mavlink.parameters import parse_params_file

        path = Path(args.params)
        try:
            text = path.read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"--params: cannot read {path}: {exc}") from None
        guidance = GuidanceParams.from_px4_params(parse_params_file(text, source=str(path)))
        source = str(path)
    started = time.perf_counter()
    products = calculate(
        mission,
        guidance=guidance,
        guidance_source=source,
        profile=args.profile,
        max_items=args.max_items,
        camera_items=False if args.no_camera_items else None,
        predict_trajectory=not args.no_prediction,
        weather=weather,
        reserve_fraction=args.reserve,
        progress=_progress_printer(not args.quiet),
    )
    written = write_outputs(products, args.out)
    plan, meas = products.plan.flight_plan, products.plan.measurement_plan
    inspection = sum(1 for w in plan.waypoints if w.role == "inspection")
    print(
        f"mission {mission.id}: {len(plan.waypoints)} waypoints ({inspection} inspection), "
        f"{len(plan.legs)} legs, {plan.total_length_m:.0f} m, hover {plan.total_hover_s:.0f} s, "
        f"{meas.total_captures} captures, {len(plan.rejected)} samples rejected"
    )
    if products.prediction is not None:
        summary = products.prediction.summary
        print(
            f"predicted ({summary.vehicle_model}): {summary.duration_s:.0f} s flight, "
            f"{summary.path_length_m:.0f} m, max {summary.max_speed_m_s:.1f} m/s, {summary.energy_wh:.1f} Wh "
            f"of {summary.battery_energy_wh:.0f} Wh, {len(summary.flights)} battery flight(s); "
            f"a constant-speed estimate would say {summary.constant_speed_estimate_s:.0f} s"
        )
        print(f"  autopilot parameters: {products.guidance_source}")
    print(
        f"MAVLink ({args.profile}): {len(products.missions)} upload(s) of "
        f"{', '.join(str(len(m.items)) for m in products.missions)} items  "
        f"[{time.perf_counter() - started:.2f} s]"
    )
    for warning in products.warnings:
        print(f"  warning: {warning}")
    print(f"wrote {len(written)} files to {args.out}: {', '.join(p.name for p in written)}")
    return 0


def cmd_params(args: argparse.Namespace, settings: MdsSettings) -> int:
    from shared.bus.zenoh_bus import open_bus
    from shared.mavlink.parameters import INTEGER_TYPES, params_file_text
    from shared.messages.vehicle import ParametersRequest, VehicleParameters

    try:
        key = keys.vehicle_parameters(args.vehicle)
    except ValueError as exc:
        raise InputError(str(exc)) from None
    with open_bus(settings.bus, wait_s=2.0) as bus:
        reply = bus.request(key, ParametersRequest(names=tuple(args.names)), VehicleParameters, timeout_s=5.0)
    unknown = [n for n in args.names if n not in reply.values]
    if args.out:
        from shared.files import write_files_atomically

        out = Path(args.out)
        header = f"Onboard parameters of vehicle {reply.vehicle_id}, read by MDS over MAVLink"
        write_files_atomically(out.parent, {out.name: params_file_text(
            reply.values, reply.types, system_id=reply.system_id or 1, header=header)})
    if args.json:
        print(json.dumps(reply.model_dump(mode="json"), indent=2))
    else:
        state = "complete" if reply.complete else "incomplete (still being read)"
        print(f"vehicle {reply.vehicle_id} (system {reply.system_id}): {len(reply.values)} parameters shown, "
              f"the vehicle has {reply.count if reply.count is not None else 'an unknown number'}; {state}")
        if not args.out:
            for name in sorted(reply.values):
                value = reply.values[name]
                shown = int(value) if reply.types.get(name) in INTEGER_TYPES else value
                print(f"  {name:<16} {shown:g}")
        else:
            print(f"wrote {args.out}")
    if unknown:
        print(f"mds params: vehicle {args.vehicle} has no parameter {', '.join(unknown)}", file=sys.stderr)
        return 1
    return 0


def cmd_export(args: argparse.Namespace, settings: MdsSettings) -> int:
    from pydantic import ValidationError

    from services.calculation.outputs import FLIGHT_PLAN_FILE, MEASUREMENT_PLAN_FILE, load_mission
    from services.calculation.pipeline import flight_missions
    from services.calculation.prediction.outputs import TRAJECTORY_FILE
    from services.drone_interface.evaluation import load_prediction
    from shared.files import write_files_atomically
    from shared.geodesy import LocalFrame
    from shared.mavlink import export_files
    from shared.mavlink.exports import EXPORT_PATTERNS
    from shared.messages.plan import FlightPlan, MeasurementPlan

    source = Path(args.dir)
    mission = load_mission(args.mission)
    try:
        plan = FlightPlan.model_validate_json((source / FLIGHT_PLAN_FILE).read_text())
        meas = MeasurementPlan.model_validate_json((source / MEASUREMENT_PLAN_FILE).read_text())
    except OSError as exc:
        raise InputError(f"{source}: no calculation output here ({exc.strerror}: {exc.filename})") from None
    except ValidationError as exc:
        raise InputError(
            f"{source}: invalid plan file: {exc.errors()[0]['loc']}: {exc.errors()[0]['msg']}"
        ) from None
    if plan.mission_id != mission.id:
        raise InputError(
            f"--mission: {args.mission} is mission {mission.id!r}, the plan is of {plan.mission_id!r}"
        )
    # the calculation's battery split and holds (summary.json) and the predicted track drawn in the
    # GeoJSON and KML, as `mds calc` used them; none for a calculation without a prediction
    summary, trajectory = None, None
    if (source / TRAJECTORY_FILE).exists():
        predicted = load_prediction(source)
        summary = predicted.summary
        origin = plan.origin
        frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m)
        trajectory = frame.enu_to_geodetic(predicted.position_enu_m)
    missions = flight_missions(plan, meas, mission, summary, profile=args.profile, max_items=args.max_items,
                               camera_items=False if args.no_camera_items else None)
    written = write_files_atomically(args.out or source, export_files(missions, plan, mission, trajectory),
                                     prune=EXPORT_PATTERNS)
    print(f"wrote {', '.join(p.name for p in written)} to {args.out or source}")
    return 0


def cmd_evaluate(args: argparse.Namespace, settings: MdsSettings) -> int:
    from services.drone_interface.evaluation import describe, evaluate

    if (args.recording is None) == (args.ulog is None):
        raise InputError("evaluate: give either a recording (.mcap) or --ulog FILE (a PX4 flight log), "
                         "not both")
    recording = Path(args.recording if args.recording is not None else args.ulog)
    if args.ulog is not None and recording.suffix.lower() != ".ulg":
        raise InputError(f"evaluate --ulog: {recording} is not a .ulg file")
    out = Path(args.out) if args.out else recording.with_name(f"{recording.stem}_evaluation")
    report = evaluate(recording, Path(args.prediction), out, vehicle_id=args.vehicle,
                      liftoff_threshold_m=args.liftoff_threshold_m, max_offset_s=args.max_offset_s)
    for line in describe(report):
        print(line)
    print(f"wrote {len(report.plots) + 1} files to {out}: evaluation.json, "
          f"{', '.join(Path(p).name for p in report.plots)}")
    return 0


def cmd_preview(args: argparse.Namespace, settings: MdsSettings) -> int:
    from services.measurement.preview import preview

    written = preview(Path(args.mission), Path(args.out), frames=args.frames, width=args.width,
                      height=args.height, progress=_progress_printer(not args.quiet))
    players = [p for p in written if p.suffix in (".html", ".gif")]
    print(f"wrote {len(written)} files to {args.out}; open {', '.join(p.name for p in players)}")
    return 0


def cmd_user(args: argparse.Namespace, settings: MdsSettings) -> int:
    from services.definition.accounts import main as accounts_main

    if args.user_command == "add":
        return accounts_main(["add", "--role", args.role, "--id", args.id, "--name", args.name])
    return accounts_main(["list"])


def cmd_coverage(args: argparse.Namespace, settings: MdsSettings) -> int:
    from services.measurement.from_recording import coverage_from_recording

    recording = Path(args.recording)
    out = Path(args.out) if args.out else recording.with_name(f"{recording.stem}_coverage")
    report = coverage_from_recording(recording, out)
    print(f"mission {report.mission_id}, vehicle {report.vehicle_id}: {report.captured_points} of "
          f"{report.planned_points} sampling points captured, {report.missed_points} missed "
          f"({', '.join(f'{k} {v}' for k, v in sorted(report.missed_by_reason.items())) or 'none'}); "
          f"{report.measurements} measurements")
    print(f"wrote coverage.json and coverage.png to {out}")
    return 0


def cmd_record_info(args: argparse.Namespace, settings: MdsSettings) -> int:
    from services.drone_interface.recording import RecordingError, flight_segments, summarize

    # one summary per flight: a later segment given beside its flight's first file (a shell glob gives
    # both) is part of that flight's summary, not a flight of its own
    flights: dict[Path, Path] = {}
    try:
        for name in args.file:
            segments = flight_segments(name)
            flights.setdefault(segments[0] if segments else Path(name), Path(name))
        infos = [summarize(first) for first in flights]
    except RecordingError as exc:
        raise InputError(str(exc)) from None
    if args.json:
        if len(infos) == 1:
            print(infos[0].model_dump_json(indent=2))
        else:
            print(json.dumps([json.loads(i.model_dump_json()) for i in infos], indent=2))
        return 0
    for n, info in enumerate(infos):
        if n:
            print()
        _print_recording(info)
    return 0


def _print_recording(info: Any) -> None:
    state = "complete" if info.complete else "CUT (no footer: read up to the last complete chunk)"
    print(f"{info.path}: {state}, {info.messages} messages over {info.duration_s:.1f} s")
    if len(info.segments) > 1:
        print(f"  {len(info.segments)} segments (the drone interface was restarted mid-flight), "
              f"{info.cut_segments} cut by its end:")
        for n, segment in enumerate(info.segments, start=1):
            print(f"    {n}: {segment}")
        for gap in info.segment_gaps:
            print(f"    not recorded for {gap.seconds:.1f} s after segment {gap.after_segment}")
    for key, value in sorted(info.metadata.items()):
        print(f"  {key}: {value}")
    width = max((len(c.topic) for c in info.channels), default=5)
    print(
        f"  {'TOPIC'.ljust(width)}  {'SCHEMA':<24} {'MESSAGES':>8} {'MAX_GAP_S':>9} {'TIME_GAPS':>9} "
        f"{'SEQ_GAPS':>8}"
    )
    for c in info.channels:
        gap = f"{c.max_interval_s:.2f}" if c.max_interval_s is not None else "-"
        print(
            f"  {c.topic.ljust(width)}  {c.schema_name:<24} {c.messages:>8} {gap:>9} {c.time_gaps:>9} "
            f"{c.sequence_gaps:>8}"
        )


def cmd_schema(args: argparse.Namespace, settings: MdsSettings) -> int:
    import shared.messages
    from shared.messages.base import message_types

    del shared.messages
    out = Path(args.out) if args.out else None
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
    for schema_id, model in message_types().items():
        if out is None:
            print(schema_id)
            continue
        path = out / (schema_id.replace("/", ".v") + ".json")
        path.write_text(json.dumps(model.json_schema(), indent=2) + "\n")
    if out is not None:
        print(f"wrote {len(message_types())} schemas to {out}")
    return 0


# -- parser --------------------------------------------------------------------------------------
def _mavlink_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--profile", default="px4", help="MAVLink profile: px4 (default) or generic")
    p.add_argument(
        "--max-items",
        type=int,
        default=None,
        help="vehicle mission capacity in items (default: the profile's); more becomes several flights",
    )
    p.add_argument(
        "--no-camera-items",
        action="store_true",
        help="leave the cameras to the onboard measurement controller (no camera items)",
    )


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="mds", description="MDS: drone inspection missions, from shapes to flights."
    )
    parser.add_argument("--version", action="version", version=f"mds {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    def add(name: str, func: Command, help_text: str, *, add_help: bool = True) -> argparse.ArgumentParser:
        p = sub.add_parser(name, help=help_text, description=help_text, add_help=add_help)
        p.set_defaults(func=func, rest=[])
        return p

    p = add("up", cmd_up, "start the router and every service, supervised; return once all are live")
    p.add_argument("--foreground", action="store_true", help="stay attached; Ctrl-C stops everything")
    add("down", cmd_down, "stop everything `mds up` started")
    p = add("status", cmd_status, "list the live services on the bus")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p = add("run", cmd_run, "run one service process in the foreground (further options go to the service)")
    p.add_argument("service", help=f"one of {', '.join(keys.SERVICES)}")
    p.add_argument("rest", nargs=argparse.REMAINDER, metavar="...",
                   help="the service's own options, --help among them")
    # every option of these is the process's, --help too: they have no parser of their own to answer it
    add("sim", cmd_sim, "run a simulated PX4-like vehicle (instance N: MAVLink to UDP 14540+N and 14550)",
        add_help=False)
    add("router", cmd_router, "run a zenoh router (what `mds up` starts; use one per host for multi-host)",
        add_help=False)
    p = add("trace", cmd_trace, "send a request through a chain of services and show each hop")
    p.add_argument("--route", help="comma-separated services (default: all six, in mission order)")
    p.add_argument("--timeout", type=float, default=2.0, help="seconds allowed per hop (default 2)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p = add(
        "calc", cmd_calc, "calculate a mission: flight plan, measurement plan, MAVLink files, GeoJSON/KML"
    )
    p.add_argument("mission", help="mission file (.yaml, .yml or .json)")
    p.add_argument("-o", "--out", required=True, help="output folder (created if needed)")
    _mavlink_options(p)
    p.add_argument("--no-prediction", action="store_true", help="skip the trajectory prediction")
    p.add_argument("--wind", default=None, metavar="EAST,NORTH",
                   help="constant wind for the prediction (m/s)")
    p.add_argument("--reserve", type=float, default=0.2, help="battery reserve fraction (default 0.2)")
    p.add_argument("--params", metavar="FILE",
                   help="the vehicle's parameters (a QGroundControl .params file, e.g. from `mds params`) "
                        "for the prediction; default PX4 v1.16.0's")
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    p = add("params", cmd_params, "read a vehicle's autopilot parameters from the drone interface")
    p.add_argument("vehicle", help="vehicle id (as in [drone_interface.vehicles])")
    p.add_argument("names", nargs="*", help="parameter ids to show (default: all)")
    p.add_argument("-o", "--out",
                   help="write them as a QGroundControl .params file (for `mds calc --params`)")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p = add("export", cmd_export, "write the MAVLink/GIS exports again from a calculation folder")
    p.add_argument("dir", help="folder holding flight_plan.json and measurement_plan.json")
    p.add_argument("--mission", required=True, help="the mission file the plan was calculated from")
    p.add_argument("-o", "--out", help="output folder (default: DIR)")
    _mavlink_options(p)
    p = add("evaluate", cmd_evaluate, "compare a flight recording with its prediction: errors, plots, report")
    p.add_argument("recording", nargs="?", help="the flight's .mcap recording")
    p.add_argument("--ulog", help="a PX4 flight log (.ulg) as the flown side instead of a recording")
    p.add_argument("--prediction", required=True,
                   help="the `mds calc` folder of the mission (trajectory.csv...)")
    p.add_argument("-o", "--out", help="output folder (default: <recording>_evaluation beside it)")
    p.add_argument("--vehicle", help="vehicle id, when the recording holds several")
    p.add_argument("--max-offset-s", type=float, default=10.0, help="time-offset search bound (default 10 s)")
    p.add_argument("--liftoff-threshold-m", type=float, default=0.3, help="lift-off detection height (m)")
    p = add("preview", cmd_preview, "render the simulated camera view along the predicted trajectory")
    p.add_argument("mission", help="mission file (.yaml, .yml or .json)")
    p.add_argument("-o", "--out", required=True, help="output folder (PNG frames, GIFs, index.html player)")
    p.add_argument("--frames", type=int, default=None,
                   help="number of frames (default: one per 2 s, at most 300)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    p.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    p = add("user", cmd_user, "mission authors and pilots of the definition service")
    users = p.add_subparsers(dest="user_command", required=True, metavar="SUBCOMMAND")
    q = users.add_parser("add", help="add a user or pilot and print their token (shown once)")
    q.add_argument("--role", choices=["user", "pilot"], required=True)
    q.add_argument("--id", required=True)
    q.add_argument("--name", default="")
    users.add_parser("list", help="list users and pilots")
    p = add("coverage", cmd_coverage,
            "mark every sampling point of a recorded flight captured or missed, with the reason")
    p.add_argument("recording", help="the flight's .mcap recording")
    p.add_argument("-o", "--out", help="output folder (default: <recording>_coverage beside it)")
    p = add("record", lambda a, s: a.record_func(a, s), "flight recordings (MCAP)")
    record = p.add_subparsers(dest="record_command", required=True, metavar="SUBCOMMAND")
    q = record.add_parser("info", help="summarise recordings: channels, counts, duration, gaps")
    q.add_argument("file", nargs="+", help=".mcap recordings (complete or cut; a flight's later segments are "
                   "summarised with its first)")
    q.add_argument("--json", action="store_true", help="machine-readable output")
    q.set_defaults(record_func=cmd_record_info)
    p = add("demo", cmd_demo,
            "the end-to-end demo: up, define, calculate, approve, accept, fly, record, evaluate, down")
    p.add_argument("--mission", help="mission file (default: examples/complex.yaml)")
    p.add_argument("--speed-factor", type=float, default=20.0, help="simulated vehicle speed (default 20x)")
    p.add_argument("--timeout", type=float, default=600.0, help="seconds allowed for the flight (wall clock)")
    p.add_argument("-o", "--out",
                   help="folder for the prediction and evaluation (default <state_dir>/demo/<time>)")
    p.add_argument("--keep", action="store_true", help="leave MDS running afterwards")
    p.add_argument("--px4", nargs="?", const="", metavar="RUN_PX4",
                   help="fly on PX4 v1.16 SITL instead of the simulated vehicle (its run-px4; default: "
                        "$MDS_PX4_SITL); the onboard controller acts as PX4's cameras; speed 1-10x")
    p.add_argument("--px4-instance", type=int, default=0, help="PX4 SITL instance (ports 14540+N, 14030+N)")
    p = add("schema", cmd_schema, "list the message schemas, or write their JSON Schemas to a folder")
    p.add_argument("-o", "--out", help="folder to write <schema>.json files into")
    return parser


_PASSTHROUGH = {"run", "sim", "router"}
"""Commands whose unknown options belong to the process they start."""


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        if args.command not in _PASSTHROUGH:
            parser.error(f"unrecognized arguments: {' '.join(unknown)}")
        args.rest = [*getattr(args, "rest", []), *unknown]
    try:
        settings = load_settings()
        return int(args.func(args, settings))
    except (ConfigError, InputError) as exc:
        print(f"mds {args.command}: {exc}", file=sys.stderr)
        return 2
    except MdsError as exc:
        print(f"mds {args.command}: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
