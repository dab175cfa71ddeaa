"""The notifications service as its own process on a real zenoh session: a pilot that connects after the
notification was sent still gets it, keeps getting it until acknowledged, and it survives a restart."""

from __future__ import annotations

import queue
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from run_helpers import stop_process

from shared.bus import keys
from shared.bus.zenoh_bus import open_bus
from shared.config import BusSettings
from shared.errors import NoResponderError
from shared.messages.definition import (
    NotificationAck,
    NotificationReceipt,
    PendingNotifications,
    PendingQuery,
    PilotDirectory,
    PilotNotification,
    PilotRegistration,
)

ROOT = Path(__file__).resolve().parents[3]


def start_router(env: dict[str, str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "shared.bus.router"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def start_notifications(env: dict[str, str]) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "services.notifications"],
        cwd=ROOT,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def wait_served(bus: object, timeout_s: float = 20.0) -> None:
    deadline = time.monotonic() + timeout_s
    last = "nothing"
    while time.monotonic() < deadline:
        try:
            bus.request(keys.notifications_pilots(), _pilots_query(), PilotDirectory, timeout_s=1.0)  # type: ignore[attr-defined]
            return
        except NoResponderError as exc:
            last = str(exc)
            time.sleep(0.2)
    raise AssertionError(
        f"notifications did not serve {keys.notifications_pilots()} within {timeout_s} s ({last})"
    )


def _pilots_query():
    from shared.messages.definition import PilotsQuery

    return PilotsQuery()


@pytest.fixture
def system(mds_env: dict[str, str]) -> Iterator[tuple[dict[str, str], BusSettings]]:
    router = start_router(mds_env)
    endpoint = mds_env["MDS_BUS__ROUTER_ENDPOINTS"]
    settings = BusSettings(router_endpoints=[endpoint.strip('[]"')], request_timeout_s=3.0)
    try:
        yield mds_env, settings
    finally:
        stop_process(router)


def notification(k: int) -> PilotNotification:
    return PilotNotification(
        notification_id=f"n-{k}",
        pilot_id="pat",
        mission_id=f"m-{k}",
        kind="mission_approved",
        text=f"mission {k}",
        created_unix_s=time.time(),
    )


def test_a_pilot_connecting_later_gets_the_notification_until_acknowledged(
    system: tuple[dict[str, str], BusSettings],
) -> None:
    env, settings = system
    service = start_notifications(env)
    try:
        with open_bus(settings) as definition:
            wait_served(definition)
            receipt = definition.request(keys.notifications_send(), notification(1), NotificationReceipt)
            assert receipt.pending == 1

        # the pilot connects only now: the inbox is replayed on registration and the pending query answers
        with open_bus(settings) as pilot:
            inbox: queue.Queue[PilotNotification] = queue.Queue()
            sub = pilot.subscribe(keys.pilot_inbox("pat"), PilotNotification, lambda _k, m: inbox.put(m))
            time.sleep(0.3)  # let the subscription reach the router
            pilot.request(keys.notifications_register(), PilotRegistration(pilot_id="pat"), PilotDirectory)
            assert inbox.get(timeout=5).notification_id == "n-1"
            pending = pilot.request(
                keys.pilot_pending("pat"), PendingQuery(pilot_id="pat"), PendingNotifications
            )
            assert [n.notification_id for n in pending.notifications] == ["n-1"]
            # a wrong pilot cannot acknowledge it through their own key
            pilot.publish(
                keys.pilot_ack("eve"), NotificationAck(notification_id="n-1", pilot_id="eve", at_unix_s=1.0)
            )
            pilot.publish(
                keys.pilot_ack("pat"), NotificationAck(notification_id="n-1", pilot_id="pat", at_unix_s=1.0)
            )
            deadline = time.monotonic() + 5
            while time.monotonic() < deadline:
                left = pilot.request(
                    keys.pilot_pending("pat"), PendingQuery(pilot_id="pat"), PendingNotifications
                )
                if not left.notifications:
                    break
                time.sleep(0.1)
            assert left.notifications == (), "the acknowledged notification is still pending after 5 s"
            sub.close()
    finally:
        stop_process(service)
    assert service.returncode == 0, service.stderr.read().decode() if service.stderr else ""


def test_pending_notifications_survive_a_restart(system: tuple[dict[str, str], BusSettings]) -> None:
    env, settings = system
    service = start_notifications(env)
    try:
        with open_bus(settings) as bus:
            wait_served(bus)
            bus.request(keys.notifications_send(), notification(2), NotificationReceipt)
    finally:
        stop_process(service)
    service = start_notifications(env)
    try:
        with open_bus(settings) as bus:
            wait_served(bus)
            deadline = time.monotonic() + 10
            while True:
                try:
                    pending = bus.request(
                        keys.pilot_pending("pat"), PendingQuery(pilot_id="pat"), PendingNotifications
                    )
                    break
                except NoResponderError:
                    if time.monotonic() > deadline:
                        raise
                    time.sleep(0.2)
            assert [n.notification_id for n in pending.notifications] == ["n-2"]
    finally:
        stop_process(service)
