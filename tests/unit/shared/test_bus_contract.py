"""The bus contract, held by both implementations: the in-memory fake and real zenoh sessions.

The zenoh variant uses two sessions on tcp/127.0.0.1 (multicast off), so every message really crosses
a socket; cross-process behaviour is covered by the end-to-end tests.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
import zenoh

from shared.bus import keys
from shared.bus.memory import InMemoryBus, key_matches
from shared.errors import NoResponderError, RemoteError, RequestTimeout
from shared.messages import ServiceInfoRequest, TraceHop, TraceReply, TraceRequest


@pytest.fixture(params=["memory", "zenoh"])
def buses(request: pytest.FixtureRequest) -> Iterator[tuple[Any, Any]]:
    """(publisher side, subscriber side): one shared fake, or two connected zenoh sessions."""
    if request.param == "memory":
        bus = InMemoryBus(request_timeout_s=1.0)
        yield bus, bus
        bus.close()
    else:
        yield request.getfixturevalue("zenoh_pair")


def wait_for(predicate, timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.01)
    raise AssertionError(f"{what} within {timeout_s} s")


def make_request(n: int = 0) -> TraceRequest:
    return TraceRequest(trace_id=f"t{n}", route=["definition"])


def subscribe_until_ready(
    pub: Any, sub: Any, key: keys.Key, received: queue.Queue, probe_key: keys.Key | None = None
) -> None:
    """Subscribe and publish probes until the subscription is routed (zenoh declares asynchronously)."""
    sub.subscribe(key, TraceRequest, lambda k, m: received.put((k, m)))
    deadline = time.monotonic() + 5
    while time.monotonic() < deadline:
        pub.publish(probe_key or key, TraceRequest(trace_id="probe", route=["definition"]))
        try:
            received.get(timeout=0.1)
            break
        except queue.Empty:
            continue
    else:
        raise AssertionError(f"subscription on {key.expr} never received a probe within 5 s")
    time.sleep(0.1)
    while not received.empty():
        received.get_nowait()


def test_publish_subscribe_in_order(buses: tuple[Any, Any]) -> None:
    pub, sub = buses
    got: queue.Queue = queue.Queue()
    key = keys.mission_state("m1")
    subscribe_until_ready(pub, sub, key, got)
    for n in range(50):
        pub.publish(key, make_request(n))
    ids = [got.get(timeout=2)[1].trace_id for _ in range(50)]
    assert ids == [f"t{n}" for n in range(50)]


def test_pattern_subscription_sees_concrete_keys(buses: tuple[Any, Any]) -> None:
    pub, sub = buses
    got: queue.Queue = queue.Queue()
    subscribe_until_ready(pub, sub, keys.mission_state(), got, keys.mission_state("probe"))
    pub.publish(keys.mission_state("abc"), make_request(1))
    key_expr, message = got.get(timeout=2)
    assert key_expr == "mds/missions/abc/state" and message.trace_id == "t1"


def test_invalid_payload_is_counted_and_dropped_and_the_loop_goes_on(buses: tuple[Any, Any]) -> None:
    pub, sub = buses
    got: queue.Queue = queue.Queue()
    key = keys.mission_state("m2")
    subscribe_until_ready(pub, sub, key, got)
    raw = b'{"trace_id": 5}'
    if isinstance(pub, InMemoryBus):
        pub.inject(key.expr, raw, "application/json;mds.TraceRequest/1")
    else:
        pub._session.put(key.expr, raw, encoding="application/json;mds.TraceRequest/1")
    pub.publish(key, make_request(7))
    assert got.get(timeout=2)[1].trace_id == "t7"
    wait_for(lambda: sub.stats.invalid == 1, 2, "one invalid payload counted")
    assert sub.stats.invalid_by_key == {key.expr: 1}


def test_handler_exception_does_not_stop_delivery(buses: tuple[Any, Any]) -> None:
    """A handler that raises on one message still gets every later one, in order."""
    pub, sub = buses
    key = keys.mission_state("m3")
    after: queue.Queue = queue.Queue()

    def flaky(k: str, m: TraceRequest) -> None:
        if m.trace_id == "t0":
            raise RuntimeError("boom")
        after.put(m.trace_id)

    sub.subscribe(key, TraceRequest, flaky)
    wait_for(lambda: (pub.publish(key, TraceRequest(trace_id="probe", route=["definition"]))
                      or not after.empty()),
             5, "the subscription routed")
    time.sleep(0.1)  # probes still in flight
    while not after.empty():
        after.get_nowait()
    errors = sub.stats.handler_errors
    for n in range(4):
        pub.publish(key, make_request(n))
    assert [after.get(timeout=2) for _ in range(3)] == ["t1", "t2", "t3"]
    wait_for(lambda: sub.stats.handler_errors == errors + 1, 2, "the failing handler counted")


def test_request_reply(buses: tuple[Any, Any]) -> None:
    client, server = buses
    key = keys.service_trace("calculation", "main")

    def answer(request: TraceRequest) -> TraceReply:
        hop = TraceHop(service="calculation", instance="main", pid=1, received_unix_ns=2, detail="ok")
        return TraceReply(trace_id=request.trace_id, hops=[hop])

    server.serve(key, TraceRequest, answer)
    wait_for(lambda: _answers(client, key), 5, "the queryable to be routed")
    reply = client.request(key, make_request(3), TraceReply, timeout_s=1.0)
    assert reply.trace_id == "t3" and reply.hops[0].detail == "ok"
    # the request can address any instance with a pattern
    assert client.request(keys.service_trace("calculation"), make_request(4), TraceReply).trace_id == "t4"


@pytest.mark.parametrize("concurrency", [1, 2])
def test_a_server_answers_as_many_requests_at_once_as_its_concurrency(buses: tuple[Any, Any],
                                                                      concurrency: int) -> None:
    """Two requests to a server that holds each until the other has arrived: answered with
    ``concurrency=2``, the second one refused (timed out) with one at a time."""
    client, server = buses
    key = keys.service_trace("calculation", "main")
    arrived = threading.Barrier(2, timeout=1.5)

    def answer(request: TraceRequest) -> TraceReply:
        if request.trace_id != "t0":  # the routing probe
            arrived.wait()
        return TraceReply(trace_id=request.trace_id, hops=[])

    server.serve(key, TraceRequest, answer, concurrency=concurrency)
    wait_for(lambda: _answers(client, key), 5, "the queryable to be routed")
    results: list[object] = []

    def ask(n: int) -> None:
        try:
            results.append(client.request(key, make_request(n), TraceReply, timeout_s=3.0).trace_id)
        except (RemoteError, RequestTimeout) as exc:
            results.append(type(exc).__name__)

    askers = [threading.Thread(target=ask, args=(n,)) for n in (1, 2)]
    for a in askers:
        a.start()
    for a in askers:
        a.join(10)
    if concurrency == 2:
        assert sorted(results) == ["t1", "t2"]
    else:  # the first waits for a second that cannot start: the barrier breaks, both fail
        assert "t1" not in results or "t2" not in results


def _answers(client: Any, key: keys.Key) -> bool:
    try:
        client.request(key, make_request(), TraceReply, timeout_s=0.5)
        return True
    except (NoResponderError, RequestTimeout):
        return False


def test_nobody_answering_is_a_clear_and_quick_error(buses: tuple[Any, Any]) -> None:
    client, _ = buses
    started = time.monotonic()
    with pytest.raises(NoResponderError, match=r"no service answers on mds/calc/run"):
        client.request(keys.calc_run(), make_request(), TraceReply, timeout_s=3.0)
    assert time.monotonic() - started < 2.5


def test_silent_responder_times_out(buses: tuple[Any, Any]) -> None:
    client, server = buses
    release = threading.Event()
    key = keys.calc_run()

    def slow(request: TraceRequest) -> TraceReply:
        if request.trace_id != "ping":
            release.wait(5)
        return TraceReply(trace_id=request.trace_id, hops=[])

    server.serve(key, TraceRequest, slow)
    wait_for(lambda: _ping(client, key), 5, "the queryable to be routed")
    with pytest.raises(RequestTimeout, match=r"no reply on mds/calc/run within 0.4 s"):
        client.request(key, make_request(), TraceReply, timeout_s=0.4)
    release.set()


def _ping(client: Any, key: keys.Key) -> bool:
    try:
        client.request(key, TraceRequest(trace_id="ping", route=["x"]), TraceReply, timeout_s=0.5)
        return True
    except (NoResponderError, RequestTimeout):
        return False


def test_handler_error_and_invalid_request_become_remote_errors(buses: tuple[Any, Any]) -> None:
    client, server = buses
    key = keys.calc_run()

    def fail(request: TraceRequest) -> TraceReply:
        raise ValueError(f"cannot plan {request.trace_id}")

    server.serve(key, TraceRequest, fail)
    wait_for(lambda: _remote_error(client, key), 5, "the queryable to be routed")
    with pytest.raises(RemoteError, match="ValueError: cannot plan t0"):
        client.request(key, make_request(), TraceReply)
    with pytest.raises(RemoteError, match=r"invalid mds\.TraceRequest/1"):
        client.request(key, ServiceInfoRequest(), TraceReply)
    assert server.stats.invalid == 1


def _remote_error(client: Any, key: keys.Key) -> bool:
    try:
        client.request(key, make_request(), TraceReply, timeout_s=0.5)
    except RemoteError:
        return True
    except (NoResponderError, RequestTimeout):
        return False
    return False


def test_liveliness_tokens_come_and_go(buses: tuple[Any, Any]) -> None:
    observer, service = buses
    token = service.announce(keys.service_token("measurement", "main"))
    wait_for(
        lambda: observer.alive(keys.service_token()) == ["mds/svc/measurement/main"], 5, "the token seen"
    )
    token.close()
    wait_for(lambda: observer.alive(keys.service_token()) == [], 5, "the token gone")


def test_patterns_cannot_be_published_served_or_announced(buses: tuple[Any, Any]) -> None:
    bus, _ = buses
    with pytest.raises(ValueError, match="pattern"):
        bus.publish(keys.mission_state(), make_request())
    with pytest.raises(ValueError, match="pattern"):
        bus.serve(keys.service_trace("calculation"), TraceRequest, lambda r: r)
    with pytest.raises(ValueError):
        bus.announce(keys.service_token())


def test_key_matching_of_the_fake_follows_zenoh() -> None:
    cases = [("mds/*/a", "mds/x/a"), ("mds/**", "mds/x/y/z"), ("mds/**/z", "mds/z"), ("mds/*", "mds/x/y")]
    for pattern, expr in cases:
        assert key_matches(pattern, expr) == zenoh.KeyExpr(pattern).intersects(zenoh.KeyExpr(expr)), (
            pattern,
            expr,
        )


def test_subscribe_any_decodes_each_message_by_its_schema(buses: tuple[Any, Any]) -> None:
    from shared.messages import VehiclePosition

    pub, sub = buses
    got: queue.Queue = queue.Queue()
    probe: queue.Queue = queue.Queue()
    subscribe_until_ready(pub, sub, keys.vehicle_telemetry("7"), probe, keys.vehicle_telemetry("7", "probe"))
    sub.subscribe_any(keys.vehicle_telemetry("7"), lambda k, m: got.put((k, m)))
    time.sleep(0.2)
    position = VehiclePosition(vehicle_id="7", seq=0, time_s=1.0, latitude_deg=40.0, longitude_deg=-3.0,
                               altitude_amsl_m=700.0, altitude_above_home_m=10.0, velocity_ned_m_s=(0, 0, 0))
    pub.publish(keys.vehicle_telemetry("7", "position"), position)
    pub.publish(keys.vehicle_telemetry("7", "trace"), make_request(5))
    received = {k: m for k, m in (got.get(timeout=2) for _ in range(2))}
    assert received["mds/vehicles/7/telemetry/position"] == position
    assert received["mds/vehicles/7/telemetry/trace"] == make_request(5)


def test_both_buses_offer_the_whole_protocol() -> None:
    from shared.bus.api import Bus
    from shared.bus.zenoh_bus import ZenohBus

    members = [n for n in vars(Bus) if not n.startswith("_") and callable(getattr(Bus, n))]
    assert "subscribe_any" in members and "request" in members
    for implementation in (ZenohBus, InMemoryBus):
        missing = [n for n in members if not callable(getattr(implementation, n, None))]
        assert not missing, f"{implementation.__name__} lacks {missing}"
