"""The router enforces deploy/zenoh-acl.json5: identities are authenticated and each may only do its own part.

A real ``mds router --users FILE`` process on 127.0.0.1 (multicast scouting off, the packaged rules rendered
for the identities of FILE: those a default ``mds up`` issues, a vehicle's processes one per vehicle) and real
zenoh sessions connecting to it as different MDS identities, each with its own password.
"""

from __future__ import annotations

import json
import queue
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from pydantic import SecretStr

from shared.bus import auth, keys
from shared.bus.zenoh_bus import ZenohBus, open_bus
from shared.config import BusSettings
from shared.errors import BusError, NoResponderError, RequestTimeout
from shared.messages.definition import MissionStateChanged
from shared.messages.system import ServiceInfoRequest, TraceReply, TraceRequest
from shared.messages.telemetry import SimTruth
from shared.supervisor import load_layout

ROOT = Path(__file__).resolve().parents[2]
USERS = load_layout().bus_users(["2"])
"""mds-tools, mds-<service> for the services, mds-sim_vehicle-1/-2 and mds-measurement-1/-2."""
QUIET_S = 1.0
"""How long a message that must not arrive is waited for (the allowed one arrives in milliseconds)."""


class AclRouter:
    """A router process with this test's dictionary; :meth:`bus` opens a session as one identity."""

    def __init__(self, endpoint: str, passwords: dict[str, str]) -> None:
        self.endpoint = endpoint
        self.passwords = passwords
        self._buses: list[ZenohBus] = []

    def settings(self, role: str | None, *, password: str | None = None) -> BusSettings:
        """As ``role``: a service (``definition``), a vehicle's process (``sim_vehicle-2``) or the tools."""
        user = f"mds-{role}" if role else None
        secret = password if password is not None else self.passwords.get(user or "")
        return BusSettings(
            mode="client",
            router_endpoints=[self.endpoint],
            request_timeout_s=1.0,
            user=user,
            password=SecretStr(secret) if user else None,
        )

    def bus(self, role: str) -> ZenohBus:
        bus = open_bus(self.settings(role), wait_s=5.0)
        self._buses.append(bus)
        return bus

    def close(self) -> None:
        for bus in reversed(self._buses):
            bus.close()


def _wait_port(host: str, port: int, proc: subprocess.Popen[bytes], timeout_s: float) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"the router exited with code {proc.returncode} before listening")
        try:
            with socket.create_connection((host, port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise AssertionError(f"the router did not listen on {host}:{port} within {timeout_s} s")


@pytest.fixture
def router(tmp_path: Path, mds_env: dict[str, str], free_port: int) -> Iterator[AclRouter]:
    passwords = auth.generate_passwords(USERS)
    users = auth.write_private(tmp_path / "run" / "zenoh-users.txt", auth.dictionary_text(passwords))
    endpoint = f"tcp/127.0.0.1:{free_port}"
    proc = subprocess.Popen(
        [sys.executable, "-m", "shared.bus.router", "--users", str(users), "--listen", endpoint],
        cwd=ROOT,
        env=mds_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    acl = AclRouter(endpoint, passwords)
    try:
        _wait_port("127.0.0.1", free_port, proc, 15.0)
        yield acl
    finally:
        acl.close()
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def collector(bus: ZenohBus, key: keys.Key) -> queue.Queue[MissionStateChanged]:
    """Messages arriving on ``key`` (any key under it for a pattern); MissionStateChanged stands for any."""
    received: queue.Queue[MissionStateChanged] = queue.Queue()
    bus.subscribe(key, MissionStateChanged, lambda _k, m: received.put(m))
    return received


def change(actor: str, version: int) -> MissionStateChanged:
    return MissionStateChanged(
        mission_id="m1",
        from_state="DRAFT",
        to_state="CALCULATED",
        version=version,
        actor_id=actor,
        at_unix_s=time.time(),
    )


def until(predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"{what} within {timeout_s} s")


def test_the_identity_allowed_to_publish_is_delivered_another_is_not(router: AclRouter) -> None:
    """Mission state: definition publishes it, the drone interface records it; notifications may not."""
    recorder = router.bus("drone_interface")
    received = collector(recorder, keys.mission_state("m1"))
    definition = router.bus("definition")
    impostor = router.bus("notifications")

    # the router tells a publisher of its subscribers shortly after they are declared: retry the first
    deadline = time.monotonic() + 5.0
    while received.empty() and time.monotonic() < deadline:
        definition.publish(keys.mission_state("m1"), change("definition", 1))
        time.sleep(0.1)
    first = received.get(timeout=1.0)
    assert first.actor_id == "definition"
    while not received.empty():
        received.get_nowait()

    for version in range(2, 7):
        impostor.publish(keys.mission_state("m1"), change("impostor", version))
    time.sleep(0.2)  # the impostor's samples had every chance to overtake the next legitimate one
    definition.publish(keys.mission_state("m1"), change("definition", 7))
    got = [received.get(timeout=2.0)]
    time.sleep(QUIET_S)
    while not received.empty():
        got.append(received.get_nowait())
    assert [(m.actor_id, m.version) for m in got] == [("definition", 7)]


def test_a_wrong_password_an_unknown_user_or_none_cannot_connect(router: AclRouter) -> None:
    started = time.monotonic()
    with pytest.raises(BusError, match="as mds-definition"):
        open_bus(router.settings("definition", password="not-the-password"), wait_s=0.5)
    with pytest.raises(BusError, match="as mds-pilot"):
        open_bus(router.settings("pilot", password=router.passwords["mds-definition"]), wait_s=0.5)
    with pytest.raises(BusError, match="unauthenticated"):
        open_bus(router.settings(None), wait_s=0.5)
    assert time.monotonic() - started < 10.0
    router.bus("definition")  # and the right password does


def test_only_the_calculation_identity_serves_calc_run(router: AclRouter) -> None:
    """A notifications process declaring mds/calc/run is never asked; the calculation's queryable is."""
    definition = router.bus("definition")
    impostor = router.bus("notifications")
    impostor.serve(keys.calc_run(), TraceRequest, lambda r: TraceReply(trace_id="impostor", hops=[]))
    time.sleep(0.3)
    with pytest.raises((NoResponderError, RequestTimeout)):
        definition.request(keys.calc_run(), TraceRequest(trace_id="t1", route=["calculation"]), TraceReply)

    calculation = router.bus("calculation")
    calculation.serve(keys.calc_run(), TraceRequest, lambda r: TraceReply(trace_id="calculation", hops=[]))
    replies: list[str] = []

    def answered() -> bool:
        try:
            reply = definition.request(
                keys.calc_run(), TraceRequest(trace_id="t2", route=["calculation"]), TraceReply, timeout_s=0.5
            )
        except (NoResponderError, RequestTimeout):
            return False
        replies.append(reply.trace_id)
        return True

    until(answered, 5.0, "the calculation identity's queryable answered mds/calc/run")
    assert replies == ["calculation"], "the impostor's queryable must never be reached"


def test_tools_watch_but_cannot_command_or_serve(router: AclRouter) -> None:
    drone = router.bus("drone_interface")
    drone.serve(keys.vehicle_cmd("1"), ServiceInfoRequest, lambda r: TraceReply(trace_id="cmd", hops=[]))
    drone.serve(
        keys.service_info("drone_interface", "main"),
        ServiceInfoRequest,
        lambda r: TraceReply(trace_id="info", hops=[]),
    )
    drone.announce(keys.service_token("drone_interface", "main"))
    tools = router.bus(auth.TOOLS)

    def info() -> bool:
        try:
            tools.request(
                keys.service_info("drone_interface", "main"), ServiceInfoRequest(), TraceReply, timeout_s=0.5
            )
        except (NoResponderError, RequestTimeout):
            return False
        return True

    until(info, 5.0, "the tools' request for the drone interface's info was answered")
    assert "mds/svc/drone_interface/main" in tools.alive(keys.service_token())
    with pytest.raises((NoResponderError, RequestTimeout)):
        tools.request(keys.vehicle_cmd("1"), ServiceInfoRequest(), TraceReply, timeout_s=QUIET_S)


def test_a_service_cannot_announce_another_service(router: AclRouter) -> None:
    """Liveliness is identity too: `mds status` must not show a calculation that is really something else."""
    impostor = router.bus("notifications")
    impostor.announce(keys.service_token("calculation", "main"))
    impostor.announce(keys.service_token("notifications", "main"))
    tools = router.bus(auth.TOOLS)
    token = keys.service_token("notifications", "main").expr
    until(lambda: token in tools.alive(keys.service_token(), timeout_s=0.3), 5.0, f"{token} became visible")
    time.sleep(0.3)
    router_token = keys.service_token("router", "main").expr
    assert [t for t in tools.alive(keys.service_token()) if t != router_token] == [token]


def test_a_vehicle_process_speaks_only_for_its_own_vehicle(router: AclRouter) -> None:
    """The recorder subscribes to every vehicle's truth: sim 1 reaches it on vehicle 1's key only."""
    recorder = router.bus("drone_interface")
    received: queue.Queue[tuple[str, MissionStateChanged]] = queue.Queue()
    recorder.subscribe(keys.sim_truth(), MissionStateChanged, lambda k, m: received.put((k, m)))
    sim1 = router.bus("sim_vehicle-1")
    sim2 = router.bus("sim_vehicle-2")

    deadline = time.monotonic() + 5.0
    while received.empty() and time.monotonic() < deadline:
        sim1.publish(keys.sim_truth("1"), change("sim1", 1))
        time.sleep(0.1)
    assert received.get(timeout=1.0)[0] == keys.sim_truth("1").expr
    for version in range(2, 12):  # for a second: long enough for any declaration to have reached it
        sim1.publish(keys.sim_truth("2"), change("sim1-posing-as-2", version))  # not its vehicle: dropped
        time.sleep(0.1)
    deadline = time.monotonic() + 5.0
    while time.monotonic() < deadline:
        sim2.publish(keys.sim_truth("2"), change("sim2", 7))
        time.sleep(0.1)
        if any(m.actor_id == "sim2" for _, m in list(received.queue)):
            break
    time.sleep(QUIET_S)
    got = []
    while not received.empty():
        got.append(received.get_nowait())
    assert {(k, m.actor_id) for k, m in got} <= {
        (keys.sim_truth("1").expr, "sim1"),
        (keys.sim_truth("2").expr, "sim2"),
    }, "only each vehicle's own process is delivered on its key"
    assert (keys.sim_truth("2").expr, "sim2") in {(k, m.actor_id) for k, m in got}


def test_a_measurement_controller_cannot_serve_another_vehicle(router: AclRouter) -> None:
    """Controller 1 declaring vehicle 2's assignment queryable is never asked; controller 2's is."""
    drone = router.bus("drone_interface")
    impostor = router.bus("measurement-1")
    key = keys.measurement_assign("2")
    impostor.serve(key, TraceRequest, lambda r: TraceReply(trace_id="impostor", hops=[]))
    time.sleep(0.3)
    request = TraceRequest(trace_id="t", route=["measurement"])
    with pytest.raises((NoResponderError, RequestTimeout)):
        drone.request(key, request, TraceReply, timeout_s=QUIET_S)
    own = router.bus("measurement-2")
    own.serve(key, TraceRequest, lambda r: TraceReply(trace_id="own", hops=[]))
    replies: list[str] = []

    def answered() -> bool:
        try:
            replies.append(drone.request(key, request, TraceReply, timeout_s=0.5).trace_id)
        except (NoResponderError, RequestTimeout):
            return False
        return True

    until(answered, 5.0, "vehicle 2's own controller answered its assignment")
    assert replies == ["own"]


def test_an_identity_of_a_vehicle_without_one_cannot_connect(router: AclRouter) -> None:
    with pytest.raises(BusError, match="as mds-sim_vehicle-9"):
        open_bus(router.settings("sim_vehicle-9", password="guess"), wait_s=0.5)
    with pytest.raises(BusError, match="as mds-sim_vehicle"):
        open_bus(router.settings("sim_vehicle", password="guess"), wait_s=0.5)


# -- the README's second vehicle beside `mds up`, access control on ----------------------------------


def _mds(env: dict[str, str], *args: str, timeout_s: float = 90) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "shared.cli", *args], cwd=ROOT, env=env, capture_output=True, text=True,
        timeout=timeout_s,
    )


def _status(env: dict[str, str]) -> dict[tuple[str, str], dict[str, object]]:
    result = _mds(env, "status", "--json", timeout_s=30)
    if result.returncode != 0:
        return {}
    return {(r["service"], r["instance"]): r for r in json.loads(result.stdout)["services"]}


def _stop(proc: subprocess.Popen[str]) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.stderr.read() if proc.stderr else ""


@pytest.mark.slow
def test_the_readme_second_vehicle_joins_mds_up_with_its_own_identity(
    mds_env: dict[str, str], free_port: int
) -> None:
    """`mds up`, then `mds sim --id 2 --speed-factor 5` and `mds run measurement --instance 2` by hand: each
    connects as its own vehicle's identity, shows in `mds status` (its info answered through the router)
    and its true state reaches the recorder; a vehicle `mds up` issued no identity for is refused at once,
    naming the identity."""
    env = dict(mds_env, MDS_DEFINITION__PORT=str(free_port), MDS_SIM_VEHICLE__GCS_PORT="0")
    state_dir = Path(env["MDS_STATE_DIR"])
    up = _mds(env, "up")
    assert up.returncode == 0, up.stdout + up.stderr
    hand_started: list[subprocess.Popen[str]] = []
    try:
        assert json.loads((state_dir / "state.json").read_text())["bus_acl"] is True
        for args in (("sim", "--id", "2", "--speed-factor", "5"), ("run", "measurement", "--instance", "2")):
            hand_started.append(subprocess.Popen(
                [sys.executable, "-m", "shared.cli", *args], cwd=ROOT, env=env,
                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
            ))
        last: dict[tuple[str, str], dict[str, object]] = {}

        def both_live() -> bool:
            nonlocal last
            last = _status(env)
            rows = [last.get(("sim_vehicle", "2")), last.get(("measurement", "2"))]
            return all(r is not None and r.get("pid") is not None and "error" not in r for r in rows)

        deadline = time.monotonic() + 45
        while not both_live():
            dead = [p.args for p in hand_started if p.poll() is not None]
            assert not dead and time.monotonic() < deadline, (
                f"sim_vehicle/2 and measurement/2 not both live with their info answered within 45 s "
                f"(exited: {dead}; last status: {sorted(last)}; {[_stop(p)[-2000:] for p in hand_started]})"
            )
            time.sleep(0.5)
        pids = {last[("sim_vehicle", "2")]["pid"], last[("measurement", "2")]["pid"]}
        assert pids == {p.pid for p in hand_started} or len(pids) == 2

        # the recorder's identity (written by `mds up` like every other) receives vehicle 2's truth
        recorder_file = auth.identity_file(state_dir, "mds-drone_interface")
        settings = BusSettings(router_endpoints=json.loads(env["MDS_BUS__ROUTER_ENDPOINTS"]),
                               credentials_file=recorder_file)
        with open_bus(settings, wait_s=5.0) as recorder:
            truths: queue.Queue[SimTruth] = queue.Queue()
            recorder.subscribe(keys.sim_truth("2"), SimTruth, lambda _k, m: truths.put(m))
            truth = truths.get(timeout=10.0)
            assert truth.vehicle_id == "2"

        refused = _mds(env, "sim", "--id", "9", timeout_s=30)
        assert refused.returncode == 2, refused.stdout + refused.stderr
        assert "no bus identity mds-sim_vehicle-9" in refused.stderr and "EXTRA_VEHICLES" in refused.stderr
    finally:
        down = _mds(env, "down")
        logs = [_stop(p) for p in hand_started]
    assert down.returncode == 0, down.stderr
    assert not auth.identities_dir(state_dir).exists(), "`mds down` removes the identities"
    users = [json.loads(line).get("bus_user") for log in logs for line in log.splitlines()
             if '"service live"' in line]
    assert users == ["mds-sim_vehicle-2", "mds-measurement-2"], logs


def test_no_router_is_said_plainly_without_zenohs_source_location() -> None:
    """`mds status` with nothing up: the endpoint, the hint, zenoh's reason, not the Rust file it came
    from."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]  # closed again: nothing listens there
    with pytest.raises(BusError) as caught:
        open_bus(BusSettings(router_endpoints=[f"tcp/127.0.0.1:{port}"]), wait_s=0.3)
    text = str(caught.value)
    assert f"cannot reach the MDS bus at tcp/127.0.0.1:{port}" in text and "is `mds up` running?" in text
    assert ".rs:" not in text and ".cargo" not in text, text
