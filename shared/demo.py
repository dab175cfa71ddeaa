"""The end-to-end demo behind ``mds demo``: the paper's whole chain on one machine, as real processes.

Steps: bring MDS up (router + six services; the simulated vehicle at a speed factor), pass a trace
through every service, add a mission author and a pilot, define the complex example mission over the
REST API, generate it (calculation service), approve it to the pilot (notification), read the pilot's
inbox, accept, start (the drone interface uploads, reads back, compares, arms and starts), follow the
flight on the bus to the landing, end the mission, then summarise the MCAP recording and compare the
flown trajectory with the prediction. Every wait has a deadline that names what it waited for.
"""

from __future__ import annotations

import json
import os
import secrets
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import httpx

from shared.bus import keys
from shared.errors import DeadlineError, MdsError, ProcessError

__all__ = ["DemoOptions", "run_demo"]

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


PX4_SITL_MODEL = "px4_sih_quadx"
"""The catalog airframe of PX4 SITL's SIH quadrotor: what the demo predicts a PX4 flight with."""


class DemoOptions:
    def __init__(self, *, mission: Path | None = None, speed_factor: float = 20.0, keep: bool = False,
                 flight_timeout_s: float = 600.0, out: Path | None = None, px4: Path | None = None,
                 px4_instance: int = 0) -> None:
        self.mission = mission or EXAMPLES / "complex.yaml"
        self.speed_factor = speed_factor
        self.keep = keep
        self.flight_timeout_s = flight_timeout_s
        self.out = out
        self.px4 = px4
        """PX4 SITL's ``run-px4``: vehicle 1 is that real autopilot instead of the simulated vehicle."""
        self.px4_instance = px4_instance


def _notification_text(note: dict[str, Any]) -> str:
    """A pilot's notification as a line a person reads (the inbox's JSON facts, in words and units)."""
    facts = note.get("facts") or {}
    kind = str(note.get("kind") or "notification").replace("_", " ")
    if not isinstance(facts, dict) or not facts:
        return f"{kind}: {note.get('summary') or ''}".rstrip(": ")
    parts = [str(facts.get("title") or note.get("summary") or note.get("kind"))]
    lat, lon = facts.get("takeoff_latitude_deg"), facts.get("takeoff_longitude_deg")
    if isinstance(lat, int | float) and isinstance(lon, int | float):
        parts.append(f"take-off {abs(lat):.5f} {'N' if lat >= 0 else 'S'} "
                     f"{abs(lon):.5f} {'E' if lon >= 0 else 'W'}")
    if facts.get("scheduled_date"):
        parts.append(f"on {facts['scheduled_date']}")
    duration = facts.get("estimated_duration_s")
    if isinstance(duration, int | float):
        flights = facts.get("flights") or 1
        parts.append(f"about {duration / 60:.0f} min in {flights} flight{'s' if flights != 1 else ''}")
    if facts.get("vehicle_id"):
        model = f" ({facts['vehicle_model']})" if facts.get("vehicle_model") else ""
        parts.append(f"vehicle {facts['vehicle_id']}{model}")
    return f"{kind}: " + ", ".join(parts)


def _step(text: str) -> None:
    print(f"\n== {text}", flush=True)


def _api(client: httpx.Client, method: str, path: str, token: str, **kwargs: Any) -> Any:
    response = client.request(method, path, headers={"Authorization": f"Bearer {token}"}, **kwargs)
    if response.status_code >= 400:
        try:
            detail = response.json().get("message") or response.json().get("detail") or response.text
        except ValueError:
            detail = response.text
        raise ProcessError(f"{method} {path} answered {response.status_code}: {detail}")
    return (response.json() if response.content and "json" in response.headers.get("content-type", "")
            else response)


def _wait(predicate: Callable[[], bool], timeout_s: float, what: str, last: Callable[[], str]) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.2)
    raise DeadlineError(what, timeout_s, last())


def _wait_progress(done: Callable[[], bool], progress: Callable[[], object], stall_s: float, what: str,
                   last: Callable[[], str]) -> None:
    """Wait until ``done()``, for as long as ``progress()`` keeps changing: :class:`DeadlineError` once it
    stood still for ``stall_s`` (a busy machine is slow, not stuck)."""
    seen, since = progress(), time.monotonic()
    while not done():
        now = progress()
        if now != seen:
            seen, since = now, time.monotonic()
        elif time.monotonic() - since >= stall_s:
            raise DeadlineError(what, stall_s, last())
        time.sleep(0.2)


def _recording_progress(first_segment: Path) -> object:
    """What grows while a flight's recording is still being written: its segments' names and sizes."""
    folder = first_segment.parent
    return tuple(sorted((p.name, p.stat().st_size) for p in folder.glob(f"{first_segment.stem}*.mcap")
                        if p.is_file()))


def run_demo(options: DemoOptions, start: Callable[[], None], stop: Callable[[], None],
             trace: Callable[[], None]) -> int:
    """Run the demo; ``start``/``stop``/``trace`` are the CLI's ``mds up``/``mds down``/``mds trace``."""
    from services.calculation.outputs import load_mission
    from services.calculation.pipeline import calculate, write_outputs
    from services.calculation.prediction import resolve_vehicle
    from services.calculation.service import vehicle_guidance
    from services.definition.access import create_actor
    from services.definition.repository import SqliteRepository
    from services.definition.settings import DefinitionSettings
    from services.drone_interface.recording import summarize
    from shared.bus.zenoh_bus import open_bus
    from shared.config import load_settings
    from shared.messages.vehicle import VehicleStatus

    spec = load_mission(options.mission)
    takeoff = spec.takeoff
    px4 = None
    if options.px4 is not None:
        # vehicle 1 is PX4 SITL (its SIH quadrotor, predicted as such); the onboard controller is its camera
        from shared.px4_sitl import Px4Sitl

        if not 1.0 <= options.speed_factor <= 10.0:
            raise ProcessError(f"PX4 SITL runs at 1x to 10x real time, not {options.speed_factor:g}x")
        spec = spec.model_copy(update={"vehicle": spec.vehicle.model_copy(update={"model": PX4_SITL_MODEL})})
        px4 = Px4Sitl(options.px4, instance=options.px4_instance,
                      home_deg_m=(takeoff.latitude_deg, takeoff.longitude_deg, takeoff.altitude_amsl_m),
                      speed=options.speed_factor,
                      workdir=(options.out / "px4") if options.out else None)
        os.environ["MDS_DRONE_INTERFACE__VEHICLES"] = json.dumps({"1": f"udpin:127.0.0.1:{px4.api_port}"})
        os.environ["MDS_MEASUREMENT__MAVLINK_CAMERAS"] = json.dumps(
            {"1": f"udpin:127.0.0.1:{px4.camera_port}"})
        os.environ["MDS_SUPERVISOR__DISABLED"] = json.dumps(["sim_vehicle-1"])
    # the simulated vehicle boots where the mission takes off, and runs faster than real time
    os.environ["MDS_SIM_VEHICLE__SPEED_FACTOR"] = str(options.speed_factor)
    os.environ["MDS_SIM_VEHICLE__HOME"] = json.dumps([takeoff.latitude_deg, takeoff.longitude_deg,
                                                      takeoff.altitude_amsl_m])
    # ... and flies like the vehicle the mission is planned for (mass, drag, battery from its model)
    apm = resolve_vehicle(spec.vehicle.model)
    os.environ |= {f"MDS_SIM_VEHICLE__{name.upper()}": str(value) for name, value in apm.airframe().items()}
    settings = load_settings()
    vehicle_id = next(iter(settings.drone_interface.vehicles))
    spec = spec.model_copy(update={"vehicle": spec.vehicle.model_copy(update={"id": vehicle_id})})
    definition = DefinitionSettings()
    base_url = f"http://{definition.host}:{definition.port}"
    out = options.out or settings.state_dir / "demo" / time.strftime("%Y%m%dT%H%M%S")

    if px4 is not None:
        _step(f"starting PX4 v1.16 SITL as vehicle {vehicle_id} at {options.speed_factor:g}x real time "
              f"(API link UDP {px4.api_port}, camera link UDP {px4.camera_port})")
        px4.start()
        _step("bringing MDS up (no simulated vehicle: the onboard controller acts as PX4's cameras)")
    else:
        _step(f"bringing MDS up (simulated vehicle {vehicle_id} at {options.speed_factor:g}x real time)")
    try:
        start()
        _step("a request through every service (mds trace)")
        trace()

        _step("a mission author and a pilot")
        suffix = secrets.token_hex(3)
        repo = SqliteRepository(definition.database or settings.state_dir / "definition" / "missions.sqlite3")
        try:
            author = create_actor(repo, f"demo-author-{suffix}", "user", "Demo author")
            pilot_id = f"demo-pilot-{suffix}"
            pilot = create_actor(repo, pilot_id, "pilot", "Demo pilot")
        finally:
            repo.close()
        print(f"author demo-author-{suffix}, pilot {pilot_id} (tokens issued)")

        with httpx.Client(base_url=base_url, timeout=180.0) as client, open_bus(settings.bus) as bus:
            statuses: list[VehicleStatus] = []
            lock = threading.Lock()

            def on_status(_key: str, status: VehicleStatus) -> None:
                with lock:
                    statuses.append(status)

            bus.subscribe(keys.vehicle_state(vehicle_id), VehicleStatus, on_status)

            def latest() -> VehicleStatus | None:
                with lock:
                    return statuses[-1] if statuses else None

            _step(f"defining {spec.id} over the REST API ({base_url})")
            mission = _api(client, "POST", "/api/missions", author, json=json.loads(spec.model_dump_json()))
            mission_id = mission["id"]
            print(f"mission {mission_id}: {mission['state']}")

            _step("generate: the calculation service computes plans, trajectory and MAVLink")
            started = time.monotonic()
            mission = _api(client, "POST", f"/api/missions/{mission_id}/generate", author)
            print(f"{mission['state']} in {time.monotonic() - started:.1f} s; predicted flight "
                  f"{mission.get('estimated_duration_s', 0):.0f} s")
            # the same prediction the calculation service made: with the vehicle's own parameters
            guidance, source, _ = vehicle_guidance(bus, vehicle_id)
            products = calculate(spec.model_copy(update={"id": mission_id}), guidance=guidance,
                                 guidance_source=source)
            write_outputs(products, out / "prediction")
            print(f"prediction files in {out / 'prediction'} (autopilot parameters: {source})")

            _step(f"approve to {pilot_id} (the notifications service delivers it)")
            mission = _api(client, "POST", f"/api/missions/{mission_id}/approve", author,
                           json={"pilot_id": pilot_id})
            inbox = _api(client, "GET", "/api/pilot/inbox", pilot)
            for note in inbox.get("notifications", []):
                print(f"pilot inbox: {_notification_text(note)}")

            _step("the pilot accepts and starts the flight (upload, read back, compare, arm, start)")
            _api(client, "POST", f"/api/missions/{mission_id}/accept", pilot)
            mission = _api(client, "POST", f"/api/missions/{mission_id}/start", pilot)
            print(f"mission {mission_id}: {mission['state']}")

            _step("following the flight on the bus")
            shown = {"seq": -1}

            def landed() -> bool:
                status = latest()
                if status is None:
                    return False
                if status.current_seq is not None and status.current_seq >= shown["seq"] + 50:
                    shown["seq"] = status.current_seq
                    print(f"  item {status.current_seq}/{status.mission_items}  {status.mode}  "
                          f"battery {100 * (status.battery_remaining or 0):.0f} %", flush=True)
                return status.phase == "landed"

            _wait(landed, options.flight_timeout_s, "the vehicle did not land", lambda: str(latest()))
            final = latest()
            assert final is not None
            print(f"landed: mission finished={final.mission_finished}, recording {final.recording}")
            _api(client, "POST", f"/api/missions/{mission_id}/end", pilot)
            print(f"mission {mission_id}: END")

        recording = Path(final.recording or "")
        _step(f"the recording ({recording.name})")
        # the drone interface closes it once the onboard controller's trailing measurements are in:
        # waited for while the file grows (rendering on a busy machine takes as long as it takes)
        _wait_progress(lambda: recording.is_file() and summarize(recording).complete,
                       lambda: _recording_progress(recording), 60, "the recording stopped growing unfinished",
                       lambda: str(recording))
        info = summarize(recording)
        print(f"{info.messages} messages over {info.duration_s:.1f} s on {len(info.channels)} channels")
        for channel in info.channels:
            print(f"  {channel.topic}: {channel.messages} messages, {channel.sequence_gaps} sequence gaps")

        _step("flown versus predicted")
        try:
            from services.drone_interface.evaluation import describe, evaluate
        except ImportError:
            print("evaluation not available in this build")
        else:
            # PX4's height above home drifts 0.3-0.8 m on the ground: lift-off is a metre above it
            report = evaluate(recording, out / "prediction", out / "evaluation",
                              liftoff_threshold_m=1.0 if px4 is not None else 0.3)
            for line in describe(report):
                print(f"  {line}")
            print(f"report and plots in {out / 'evaluation'}")
        print(f"\ndemo complete: recording {recording}\n               outputs   {out}")
        return 0
    except (MdsError, httpx.HTTPError) as exc:
        raise ProcessError(f"demo failed: {exc}") from exc
    finally:
        if not options.keep:
            try:
                _step("bringing MDS down")
            except OSError:
                # the output is gone (`mds demo | head` closed its pipe): stop everything all the same,
                # quietly
                sys.stdout = open(os.devnull, "w")  # noqa: SIM115 - for the rest of this process's life
            try:
                stop()
            finally:
                if px4 is not None:
                    px4.stop()
