"""Notifications core on the in-memory bus: delivery, pending until ack, replay on registration."""

from __future__ import annotations

import queue
import time
from pathlib import Path

from services.notifications.service import Notifications
from services.notifications.store import NotificationStore
from shared.bus import keys
from shared.bus.memory import InMemoryBus
from shared.messages.definition import (
    NotificationAck,
    NotificationReceipt,
    PendingNotifications,
    PendingQuery,
    PilotDirectory,
    PilotNotification,
    PilotRegistration,
    PilotsQuery,
)


def note(k: int, pilot: str = "pat") -> PilotNotification:
    return PilotNotification(
        notification_id=f"n-{k}",
        pilot_id=pilot,
        mission_id=f"m-{k}",
        kind="mission_approved",
        text="t",
        created_unix_s=float(k),
    )


def test_store_keeps_until_ack_and_is_idempotent(tmp_path: Path) -> None:
    store = NotificationStore(tmp_path / "n.sqlite3")
    try:
        assert store.add(note(1)) == 1
        assert store.add(note(1)) == 1  # a retried send
        assert store.add(note(2)) == 2
        assert not store.ack("eve", "n-1")  # not eve's
        assert store.ack("pat", "n-1") and not store.ack("pat", "n-1")
        assert [n.notification_id for n in store.pending("pat")] == ["n-2"]
        assert store.pilots()[0].pending == 1
    finally:
        store.close()


def test_bus_delivery_replay_and_ack(tmp_path: Path) -> None:
    with InMemoryBus() as bus:
        store = NotificationStore(":memory:")
        handles = Notifications(bus, store).declare()
        try:
            receipt = bus.request(keys.notifications_send(), note(1), NotificationReceipt)
            assert receipt.pending == 1
            inbox: queue.Queue[PilotNotification] = queue.Queue()
            sub = bus.subscribe(keys.pilot_inbox("pat"), PilotNotification, lambda _k, m: inbox.put(m))
            directory = bus.request(
                keys.notifications_register(),
                PilotRegistration(pilot_id="pat", display_name="Pat"),
                PilotDirectory,
            )
            assert [(p.pilot_id, p.display_name, p.pending) for p in directory.pilots] == [("pat", "Pat", 1)]
            assert inbox.get(timeout=2).notification_id == "n-1"  # replayed to the late subscriber
            bus.publish(
                keys.pilot_ack("pat"), NotificationAck(notification_id="n-1", pilot_id="pat", at_unix_s=1.0)
            )
            deadline = time.monotonic() + 2
            while bus.request(
                keys.pilot_pending("pat"), PendingQuery(pilot_id="pat"), PendingNotifications
            ).notifications:
                assert time.monotonic() < deadline, "ack not applied within 2 s"
                time.sleep(0.02)
            assert (
                bus.request(keys.notifications_pilots(), PilotsQuery(), PilotDirectory).pilots[0].pending == 0
            )
            sub.close()
        finally:
            for handle in handles:
                handle.close()
            store.close()


def test_a_resent_notification_is_kept_and_delivered_once_even_after_its_ack(tmp_path: Path) -> None:
    """The definition service's outbox sends again what it is not sure was taken, with the same id."""
    with InMemoryBus() as bus:
        store = NotificationStore(tmp_path / "n.sqlite3")
        handles = Notifications(bus, store).declare()
        inbox: queue.Queue[PilotNotification] = queue.Queue()
        sub = bus.subscribe(keys.pilot_inbox("pat"), PilotNotification, lambda _k, m: inbox.put(m))
        try:
            first = bus.request(keys.notifications_send(), note(1), NotificationReceipt)
            again = bus.request(keys.notifications_send(), note(1), NotificationReceipt)
            assert (first.pending, again.pending) == (1, 1)
            assert store.keep(note(1)) == (False, 1)
            assert inbox.get(timeout=2).notification_id == "n-1"
            time.sleep(0.1)
            assert inbox.empty(), "the inbox got the resent notification a second time"
            assert store.ack("pat", "n-1")
            bus.request(keys.notifications_send(), note(1), NotificationReceipt)
            assert store.pending("pat") == [], "an acknowledged notification does not come back"
            time.sleep(0.1)
            assert inbox.empty()
        finally:
            sub.close()
            for handle in handles:
                handle.close()
            store.close()
