"""The router enforces deploy/zenoh-acl.json5: identities are authenticated and each may only do its own part.

A real ``mds router --users FILE`` process on 127.0.0.1 (multicast scouting off, the packaged rules) and
real zenoh sessions connecting to it as different MDS identities, each with its own password.
"""

from __future__ import annotations

import queue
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

ROOT = Path(__file__).resolve().parents[2]
ROLES = (*keys.SERVICES, auth.TOOLS)
QUIET_S = 1.0
"""How long a message that must not arrive is waited for (the allowed one arrives in milliseconds)."""


class AclRouter:
    """A router process with this test's dictionary; :meth:`bus` opens a session as one identity."""

    def __init__(self, endpoint: str, passwords: dict[str, str]) -> None:
        self.endpoint = endpoint
        self.passwords = passwords
        self._buses: list[ZenohBus] = []

    def settings(self, role: str | None, *, password: str | None = None) -> BusSettings:
        user = auth.username(role) if role else None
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
    passwords = auth.generate_passwords(ROLES)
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
