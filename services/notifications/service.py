"""Bus adapter of the notifications service: the pilot registry and delivery until acknowledged.

On the bus:

* ``notifications_send`` (queryable): keep a :class:`PilotNotification`, publish it on the pilot's
  ``pilot_inbox`` key, answer a :class:`NotificationReceipt`; a notification id already kept (a retried
  send of the definition service's outbox) is answered again and neither stored nor published twice;
* ``pilot_pending(<pilot>)`` (one queryable per known pilot): the pilot's unacknowledged notifications;
* ``pilot_ack(*)`` (subscription): a pilot acknowledges one of their own notifications;
* ``notifications_register`` (queryable): a pilot joins (or re-joins) the registry; their pending
  notifications are published again on their inbox, so a pilot that connects later still gets them;
* ``notifications_pilots`` (queryable): the registry.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence

from services.notifications.store import NotificationStore
from shared.bus import keys
from shared.bus.api import Bus, Handle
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
from shared.runtime import ServiceContext

__all__ = ["SERVICE", "Notifications", "attach", "describe"]

SERVICE = "notifications"

_log = logging.getLogger(__name__)


class Notifications:
    """The service's bus entities around one :class:`NotificationStore`."""

    def __init__(self, bus: Bus, store: NotificationStore) -> None:
        self._bus = bus
        self._store = store
        self._lock = threading.Lock()
        self._pending_handles: dict[str, Handle] = {}
        self._handles: list[Handle] = []

    def declare(self) -> list[Handle]:
        bus = self._bus
        self._handles = [
            bus.serve(keys.notifications_send(), PilotNotification, self._send),
            bus.serve(keys.notifications_register(), PilotRegistration, self._register),
            bus.serve(keys.notifications_pilots(), PilotsQuery, self._pilots),
            bus.subscribe(keys.pilot_ack(), NotificationAck, self._ack),
        ]
        for pilot_id in self._store.pilot_ids():
            self._serve_pending(pilot_id)
        return [self]  # one handle that closes everything, the per-pilot queryables included

    def close(self) -> None:
        with self._lock:
            handles = [*self._pending_handles.values(), *reversed(self._handles)]
            self._pending_handles.clear()
            self._handles = []
        for handle in handles:
            handle.close()

    def _serve_pending(self, pilot_id: str) -> None:
        with self._lock:
            if pilot_id in self._pending_handles:
                return

            def pending(query: PendingQuery, pilot_id: str = pilot_id) -> PendingNotifications:
                if query.pilot_id != pilot_id:
                    raise ValueError(f"pending query for {query.pilot_id} arrived on the key of {pilot_id}")
                return PendingNotifications(
                    pilot_id=pilot_id, notifications=tuple(self._store.pending(pilot_id))
                )

            self._pending_handles[pilot_id] = self._bus.serve(
                keys.pilot_pending(pilot_id), PendingQuery, pending
            )

    def _send(self, notification: PilotNotification) -> NotificationReceipt:
        new, count = self._store.keep(notification)
        self._serve_pending(notification.pilot_id)
        if new:
            self._bus.publish(keys.pilot_inbox(notification.pilot_id), notification)
        _log.info(
            "notification kept and delivered" if new else "notification already kept: not delivered again",
            extra={
                "pilot": notification.pilot_id,
                "notification": notification.notification_id,
                "pending": count,
            },
        )
        return NotificationReceipt(
            notification_id=notification.notification_id, pilot_id=notification.pilot_id, pending=count
        )

    def _register(self, registration: PilotRegistration) -> PilotDirectory:
        self._store.register(registration.pilot_id, registration.display_name)
        self._serve_pending(registration.pilot_id)
        for notification in self._store.pending(registration.pilot_id):
            self._bus.publish(keys.pilot_inbox(registration.pilot_id), notification)
        return PilotDirectory(pilots=tuple(self._store.pilots()))

    def _pilots(self, _: PilotsQuery) -> PilotDirectory:
        return PilotDirectory(pilots=tuple(self._store.pilots()))

    def _ack(self, key_expr: str, ack: NotificationAck) -> None:
        if key_expr != keys.pilot_ack(ack.pilot_id).expr:
            _log.warning("ack for pilot %s arrived on %s: ignored", ack.pilot_id, key_expr)
            return
        if not self._store.ack(ack.pilot_id, ack.notification_id):
            _log.info("ack of unknown or already acknowledged notification %s", ack.notification_id)


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Declare the service's own bus entities (the runtime adds presence, info and trace)."""
    store = NotificationStore(ctx.settings.state_dir / "notifications" / "notifications.sqlite3")
    service = Notifications(ctx.bus, store)

    class _Store:
        def close(self) -> None:
            store.close()

    return [_Store(), *service.declare()]


def describe() -> str:
    """One line for the trace: what this process offers on the bus."""
    return "notifications: pilot registry, inboxes kept until acknowledged"
