"""The drone interface as its own process behind a real zenoh router, flying simulated vehicles (their own
processes, 10x) over loopback UDP through fault-injecting relays.

* Two vehicles fly at once; the link to the first goes silent for a few seconds mid-flight: the bus shows
  it lost and restored, the second vehicle never notices, the first flight goes on to its landing with
  nothing uploaded again, its recording shows the gap (``mds record info``) and every camera capture.
* A link that drops mid-upload: the pilot's start flight fails naming the vehicle and the item, the
  mission stays ACCEPTED, the vehicle keeps no half mission; once the link is back a retry flies.
* The drone interface killed (SIGKILL) mid-flight and started again takes the flight back: nothing
  uploaded again, the flight followed to its landing, recorded on in a second segment whose gap
  ``mds record info`` reports, every camera capture in the recording once, the journal gone after.
"""

from __future__ import annotations

import functools
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from run_helpers import HOME, photo_mission, stop_process, wait_for

from services.drone_interface.recording import read_messages
from shared.bus import keys
from shared.bus.zenoh_bus import open_bus
from shared.config import BusSettings
from shared.errors import MdsError
from shared.messages.telemetry import SimTruth
from shared.messages.vehicle import CameraCapture, VehicleCommand, VehicleCommandReply, VehicleStatus
from shared.netem import TO_GROUND, TO_VEHICLE, LossyRelay, free_udp_port

ROOT = Path(__file__).resolve().parents[3]
MISSION_COUNT, MISSION_ITEM_INT, MISSION_CLEAR_ALL, CAMERA_IMAGE_CAPTURED = 44, 73, 45, 263


def free_instance(taken: set[int]) -> int:
    """A simulated-vehicle instance whose PX4 SITL API port (14580 + N) is free on 127.0.0.1."""
    for instance in range(100 + os.getpid() % 50, 200):
        if instance in taken:
            continue
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            try:
                s.bind(("127.0.0.1", 14580 + instance))
            except OSError:
                continue
            return instance
    raise RuntimeError("no free simulated-vehicle instance in 100..199")


@dataclass
class Watched:
    """What the bus said about one vehicle."""

    statuses: list[VehicleStatus] = field(default_factory=list)
    captures: list[CameraCapture] = field(default_factory=list)
    truth: list[SimTruth] = field(default_factory=list)

    def latest(self) -> VehicleStatus | None:
        return self.statuses[-1] if self.statuses else None

    def last(self) -> VehicleStatus:
        """The latest status; the test fails if none came."""
        assert self.statuses, "no status of this vehicle on the bus"
        return self.statuses[-1]

    def phase(self) -> str | None:
        return self.statuses[-1].phase if self.statuses else None


@dataclass
class System:
    bus: Any
    vehicles: list[str]
    relays: dict[str, LossyRelay]
    watched: dict[str, Watched]
    recordings: Path
    logs: list[Path]
    interface: Any = None
    restart_interface: Callable[[], Any] | None = None

    def ask(self, vehicle: str, command: VehicleCommand, timeout_s: float = 30.0) -> VehicleCommandReply:
        return self.bus.request(keys.vehicle_cmd(vehicle), command, VehicleCommandReply, timeout_s=timeout_s)

    def log_tail(self) -> str:
        return "\n".join(f"--- {p.name}\n{p.read_text()[-3000:]}" for p in self.logs if p.exists())


@contextmanager
def system(
    env: dict[str, str],
    tmp_path: Path,
    count: int,
    home: tuple[float, float, float] = HOME,
    relayed: int = 1,
) -> Iterator[System]:
    """A router, ``count`` simulated vehicles at 10x (the first ``relayed`` behind a relay each), the
    drone interface linked to all of them, and a bus client watching them."""
    endpoint = env["MDS_BUS__ROUTER_ENDPOINTS"].strip('[]"')
    recordings = tmp_path / "recordings"
    logs: list[Path] = []
    with ExitStack() as stack:

        def spawn(name: str, args: list[str]) -> subprocess.Popen[bytes]:
            log = tmp_path / f"{name}.log"
            logs.append(log)
            handle = stack.enter_context(open(log, "wb"))
            proc = subprocess.Popen(
                [sys.executable, "-m", *args], cwd=ROOT, env=env, stdout=handle, stderr=subprocess.STDOUT
            )
            stack.callback(stop_process, proc)
            return proc

        spawn("router", ["shared.bus.router"])
        vehicles: list[str] = []
        relays: dict[str, LossyRelay] = {}
        specs: list[str] = []
        for n in range(count):
            instance = free_instance({int(v) for v in vehicles})
            vehicle = str(instance)
            ground = free_udp_port()
            api_port = ground
            if n < relayed:
                api_port = free_udp_port()
                relays[vehicle] = LossyRelay(api_port, ground, 0.0, seed=instance)
                stack.callback(relays[vehicle].close)
            spawn(
                f"sim{vehicle}",
                [
                    "services.sim_vehicle",
                    "--instance",
                    vehicle,
                    "--speed-factor",
                    "10",
                    "--api-port",
                    str(api_port),
                    "--gcs-port",
                    "0",
                    "--home",
                    ",".join(str(v) for v in home),
                ],
            )
            vehicles.append(vehicle)
            specs += ["--vehicle", f"{vehicle}=udpin:127.0.0.1:{ground}"]
        interface_args = [
            "services.drone_interface",
            "--instance",
            "test",
            *specs,
            "--recordings",
            str(recordings),
            "--link-timeout-s",
            "1.5",
        ]
        interface = spawn("drone_interface", interface_args)
        starts = [interface]

        def restart_interface() -> subprocess.Popen[bytes]:
            starts.append(spawn(f"drone_interface{len(starts) + 1}", interface_args))
            sys_.interface = starts[-1]
            return starts[-1]

        time.sleep(0.5)
        bus = open_bus(
            BusSettings(mode="client", router_endpoints=[endpoint], listen=[], request_timeout_s=2.0)
        )
        stack.callback(bus.close)
        watched = {v: Watched() for v in vehicles}
        for v in vehicles:
            w = watched[v]
            bus.subscribe(keys.vehicle_state(v), VehicleStatus, collect(w.statuses))
            bus.subscribe(keys.vehicle_telemetry(v, "camera"), CameraCapture, collect(w.captures))
            bus.subscribe(keys.sim_truth(v), SimTruth, collect(w.truth))
        sys_ = System(bus, vehicles, relays, watched, recordings, logs, interface, restart_interface)
        for v in vehicles:
            state: dict[str, object] = {"last": "no reply"}

            def connected(v: str = v, state: dict[str, object] = state) -> bool:
                if sys_.interface.poll() is not None:
                    raise AssertionError(
                        f"the drone interface exited with {sys_.interface.returncode}\n" + sys_.log_tail()
                    )
                try:
                    reply = sys_.ask(v, VehicleCommand(kind="status", requested_by="test"), timeout_s=2.0)
                except MdsError as exc:
                    state["last"] = exc
                    return False
                state["last"] = reply.status
                return reply.status.connected

            wait_for(
                connected,
                30,
                f"the drone interface serving vehicle {v}, connected",
                functools.partial(lambda st: f"{st['last']}\n{sys_.log_tail()}", state),
            )
        yield sys_


def collect(into: list[Any]) -> Callable[[str, Any], None]:
    """A subscription handler that keeps every message in ``into``."""
    return lambda _key, message: into.append(message)


def phases(statuses: list[VehicleStatus]) -> list[str]:
    """The phases in order, repeats folded."""
    out: list[str] = []
    for s in statuses:
        if not out or out[-1] != s.phase:
            out.append(s.phase)
    return out


def record_info(path: Path) -> dict[str, Any]:
    """``mds record info --json`` on a recording, as a user would run it."""
    result = subprocess.run(
        [sys.executable, "-m", "shared.cli", "record", "info", "--json", str(path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    return json.loads(result.stdout)


@pytest.mark.slow
def test_a_link_silent_mid_flight_is_reported_survived_and_recorded(mds_env, tmp_path: Path) -> None:
    with system(mds_env, tmp_path, count=2) as s:
        first, second = s.vehicles
        relay = s.relays[first]
        missions = {v: photo_mission(f"m-{v}", 100.0, vehicle_id=v) for v in s.vehicles}
        for v, mission in missions.items():
            reply = s.ask(
                v,
                VehicleCommand(
                    kind="upload", mission_id=mission.mission_id, mission=mission, requested_by="test"
                ),
            )
            assert reply.ok, reply.detail
            reply = s.ask(v, VehicleCommand(kind="start", mission_id=mission.mission_id, requested_by="test"))
            assert reply.ok, reply.detail
        uploads = relay.frames(MISSION_COUNT, TO_VEHICLE)
        assert uploads == 1
        w1, w2 = s.watched[first], s.watched[second]
        n2 = len(w2.statuses)  # from the start of the flights on

        # first corner reached: cut the first vehicle's link for 3.5 s
        wait_for(
            lambda: bool(w1.statuses) and (w1.last().reached_seq or 0) >= 2,
            30,
            "the first corner",
            w1.latest,
        )
        at_cut = w1.latest()
        assert at_cut is not None and at_cut.phase == "flying"
        relay.cut()
        cut_at = time.monotonic()
        n_before_cut = len(w1.statuses)
        wait_for(
            lambda: any(st.phase == "lost" for st in w1.statuses[n_before_cut:]),
            10,
            "a link-lost state on the bus",
            w1.latest,
        )
        lost = next(st for st in w1.statuses[n_before_cut:] if st.phase == "lost")
        assert lost.connected is False and lost.link_losses == 1 and lost.mission_id == f"m-{first}"
        other = photo_mission("m-other", 20.0, vehicle_id=first)
        refused = s.ask(
            first, VehicleCommand(kind="upload", mission_id="m-other", mission=other, requested_by="test")
        )
        assert not refused.ok and "refusing to overwrite" in refused.detail, refused.detail
        time.sleep(max(0.0, cut_at + 3.5 - time.monotonic()))
        relay.restore()
        n_before_restore = len(w1.statuses)
        wait_for(
            lambda: any(st.phase == "flying" for st in w1.statuses[n_before_restore:]),
            10,
            "a link-restored state on the bus",
            w1.latest,
        )
        restored = next(st for st in w1.statuses[n_before_restore:] if st.phase == "flying")
        assert restored.connected and "link restored" in restored.detail
        assert restored.last_outage_s is not None and 2.5 < restored.last_outage_s < 6.0

        for v, w in ((first, w1), (second, w2)):
            wait_for(
                functools.partial(lambda w: w.phase() == "landed", w), 90, f"vehicle {v} landed", w.latest
            )

        # monitoring resumed: the first flight went on item by item to its landing
        after = [st for st in w1.statuses[n_before_restore:] if st.current_seq is not None]
        assert max(st.current_seq or 0 for st in after) > (at_cut.current_seq or 0)
        assert phases(w1.statuses)[-4:] == ["flying", "lost", "flying", "landed"], phases(w1.statuses)
        assert w1.last().link_losses == 1
        # the second vehicle never noticed
        flown = w2.statuses[n2:]
        assert "lost" not in phases(flown) and all(st.link_losses == 0 and st.connected for st in flown)
        assert phases(flown)[-2:] == ["flying", "landed"]
        # nothing uploaded, cleared or overwritten after the cut
        assert relay.frames(MISSION_COUNT, TO_VEHICLE, delivered=False) == uploads
        assert relay.frames(MISSION_CLEAR_ALL, TO_VEHICLE, delivered=False) == 0
        items = len(missions[first].items)
        assert relay.frames(MISSION_ITEM_INT, TO_VEHICLE, delivered=False) == items
        truth = [t for t in w1.truth if t.armed]
        assert truth and all(t.mission_count == items for t in truth), "the vehicle's mission never changed"

        # the recording: closed, with the gap in the MAVLink stream and positions, otherwise complete
        path = Path(w1.last().recording or "")
        wait_for(
            lambda: path.is_file() and record_info(path)["complete"],
            30,
            "the recording finished",
            lambda: path,
        )
        info = record_info(path)
        channels = {c["topic"]: c for c in info["channels"]}
        rx = [c for t, c in channels.items() if t.startswith("/mavlink/") and t.endswith("/rx")]
        assert len(rx) == 1 and rx[0]["time_gaps"] >= 1 and rx[0]["max_interval_s"] > 2.5, rx
        position = channels[f"/bus/mds/vehicles/{first}/telemetry/position"]
        assert position["time_gaps"] >= 1 and position["sequence_gaps"] == 0 and position["messages"] > 100
        state = channels[f"/bus/mds/vehicles/{first}/state"]
        assert state["sequence_gaps"] == 0, "the state stream went on through the loss"
        recorded_states = [
            VehicleStatus.model_validate_json(m.data)
            for m in read_messages(path)
            if m.topic == state["topic"]
        ]
        assert phases(recorded_states)[-4:] == ["flying", "lost", "flying", "landed"]
        recorded = sorted(
            CameraCapture.model_validate_json(m.data).image_index
            for m in read_messages(path)
            if m.topic == f"/bus/mds/vehicles/{first}/telemetry/camera"
        )
        assert recorded == list(range(recorded[0], recorded[0] + len(recorded))), "every capture, each once"
        taken = max(t.images_captured for t in w1.truth)
        assert len(recorded) == taken > 30
        repeated = relay.frames(CAMERA_IMAGE_CAPTURED, TO_GROUND, delivered=False) - taken
        print(
            f"outage {restored.last_outage_s:.1f} s, rx gap {rx[0]['max_interval_s']:.1f} s, {taken} images, "
            f"{repeated} sent again, statuses {len(w1.statuses)}/{len(w2.statuses)}"
        )
        assert repeated > 0, "no capture was lost in the cut: the camera path was not exercised"
        assert w1.last().camera_images == taken and w1.last().camera_images_missing == 0


@pytest.mark.slow
def test_a_drone_interface_killed_mid_flight_takes_the_flight_back(mds_env, tmp_path: Path) -> None:
    with system(mds_env, tmp_path, count=1) as s:
        (vehicle,) = s.vehicles
        relay, w = s.relays[vehicle], s.watched[vehicle]
        mission = photo_mission("m-restart", 300.0, vehicle_id=vehicle)
        for command in (
            VehicleCommand(kind="upload", mission_id=mission.mission_id, mission=mission,
                           requested_by="test"),
            VehicleCommand(kind="start", mission_id=mission.mission_id, requested_by="test"),
        ):
            reply = s.ask(vehicle, command)
            assert reply.ok, reply.detail
        first_recording = Path(reply.status.recording or "")
        journal = Path(mds_env["MDS_STATE_DIR"]) / "drone_interface" / f"vehicle-{vehicle}.json"
        assert json.loads(journal.read_text())["phase"] == "flying"

        wait_for(lambda: (w.last().reached_seq or 0) >= 2, 60, "the first corner", w.latest)
        os.kill(s.interface.pid, signal.SIGKILL)
        s.interface.wait(10)
        killed_at = time.monotonic()
        n_killed = len(w.statuses)
        time.sleep(1.5)  # the vehicle flies on, photographing, with nobody listening
        s.restart_interface()
        wait_for(
            lambda: any("taken back" in st.detail for st in w.statuses[n_killed:]),
            40,
            "the restarted drone interface taking the flight back",
            lambda: f"{w.latest()}\n{s.log_tail()}",
        )
        back = next(st for st in w.statuses[n_killed:] if "taken back" in st.detail)
        print(f"taken back {time.monotonic() - killed_at:.1f} s after the kill: {back.detail}")
        assert back.phase == "flying" and back.mission_id == "m-restart" and back.armed
        assert back.mission_items == len(mission.items)
        wait_for(lambda: w.phase() == "landed", 120, "the landing", lambda: f"{w.latest()}\n{s.log_tail()}")
        assert w.last().mission_id == "m-restart"

        # nothing uploaded or cleared after the restart: the mission was read back, not sent again
        assert relay.frames(MISSION_COUNT, TO_VEHICLE, delivered=False) == 1
        assert relay.frames(MISSION_CLEAR_ALL, TO_VEHICLE, delivered=False) == 0
        wait_for(lambda: not journal.exists(), 60, "the journal removed once the recording closed",
                 journal.read_text)

        # the recording: two segments read as one flight, the restart reported as the gap between them
        second = Path(w.last().recording or "")
        assert second.name == first_recording.stem + ".seg2.mcap", (second, first_recording)
        info = record_info(second)
        assert (info["path"] == str(first_recording)
                and info["segments"] == [str(first_recording), str(second)])
        assert info["complete"] and info["cut_segments"] == 1, "the first segment was cut by the kill"
        (gap,) = info["segment_gaps"]
        assert 1.5 <= gap["seconds"] < 40.0, gap
        taken = max(t.images_captured for t in w.truth)
        recorded = sorted(
            CameraCapture.model_validate_json(m.data).image_index
            for m in read_messages(first_recording)
            if m.topic == f"/bus/mds/vehicles/{vehicle}/telemetry/camera"
        )
        assert len(recorded) == taken > 30 and recorded == list(range(recorded[0], recorded[0] + taken)), (
            "every capture, each once, across the two segments"
        )
        states = [
            VehicleStatus.model_validate_json(m.data)
            for m in read_messages(second, whole_flight=False)
            if m.topic == f"/bus/mds/vehicles/{vehicle}/state"
        ]
        assert phases(states)[-2:] == ["flying", "landed"]


def test_a_link_dropping_mid_upload_leaves_the_mission_accepted_and_a_retry_flies(
    mds_env, tmp_path: Path
) -> None:
    from services.calculation.outputs import load_mission
    from services.calculation.service import handle_request
    from services.definition.access import Actor, create_actor
    from services.definition.calculator import BusCalculator
    from services.definition.errors import UnavailableError
    from services.definition.launcher import BusFlightLauncher
    from services.definition.lifecycle import MissionState
    from services.definition.notifier import BusNotifier
    from services.definition.repository import SqliteRepository
    from services.definition.usecases import Missions
    from services.notifications.service import Notifications
    from services.notifications.store import NotificationStore
    from shared.messages import CalcRequest

    spec = load_mission(ROOT / "examples" / "hv_tower.yaml")
    home = (spec.takeoff.latitude_deg, spec.takeoff.longitude_deg, spec.takeoff.altitude_amsl_m)
    with system(mds_env, tmp_path, count=1, home=home) as s, ExitStack() as stack:
        (vehicle,) = s.vehicles
        relay = s.relays[vehicle]
        repo = SqliteRepository(tmp_path / "m.sqlite3")
        stack.callback(repo.close)
        store = NotificationStore(tmp_path / "n.sqlite3")
        stack.callback(store.close)
        for handle in [
            *Notifications(s.bus, store).declare(),
            s.bus.serve(keys.calc_run(), CalcRequest, handle_request),
        ]:
            stack.callback(handle.close)
        create_actor(repo, "alice", "user", "Alice")
        create_actor(repo, "p1", "pilot", "Pilot One")
        missions = Missions(
            repo,
            BusCalculator(s.bus, timeout_s=60),
            BusNotifier(s.bus, timeout_s=5),
            launcher=BusFlightLauncher(s.bus),
        )
        user, pilot = Actor("alice", "user", "Alice"), Actor("p1", "pilot", "Pilot One")
        vehicle_spec = spec.vehicle.model_copy(update={"id": vehicle, "measurement_trigger": "autopilot"})
        record = missions.create(user, spec.model_copy(update={"vehicle": vehicle_spec}))
        missions.generate(user, record.id)
        missions.approve(user, record.id, "p1")
        missions.accept(pilot, record.id)

        relay.cut_after(MISSION_ITEM_INT, 25)  # the vehicle gets items 0-24, then the link is gone
        started = time.monotonic()
        with pytest.raises(UnavailableError) as failure:
            missions.start_flight(pilot, record.id)
        took = time.monotonic() - started
        message = str(failure.value)
        print(message)
        assert f"vehicle {vehicle}" in message and "mission upload stopped at item 24 of" in message
        assert "link is down" in message and took < 20.0
        assert missions.get(pilot, record.id).state is MissionState.ACCEPTED, "FLYING only after a start"
        assert all(a.action != "start_flight" for a in repo.audit(record.id))
        truth = s.watched[vehicle].truth
        wait_for(lambda: bool(truth), 10, "the vehicle's truth", lambda: None)
        assert truth[-1].mission_count == 0, "the vehicle keeps its previous (empty) mission"
        assert not truth[-1].armed

        relay.restore()
        wait_for(
            lambda: s.watched[vehicle].phase() == "idle",
            15,
            "the link back",
            s.watched[vehicle].latest,
        )
        status = s.watched[vehicle].latest()
        assert (
            status is not None and status.mission_id is None and "no verified mission aboard" in status.detail
        )

        record = missions.start_flight(pilot, record.id)
        assert record.state is MissionState.FLYING
        wait_for(lambda: bool(truth) and truth[-1].armed, 10, "the vehicle armed", lambda: truth[-1])
        assert truth[-1].mission_count > 25
