"""How the definition service reaches pilots: the :class:`Notifier` protocol and its bus form.

The notifications service owns delivery (kept until acknowledged); the definition service only hands it
notifications, asks for a pilot's pending ones and forwards a pilot's acknowledgement.
"""

from __future__ import annotations

import time
from typing import Protocol

from services.definition.errors import NotificationRefused, UnavailableError
from shared.bus import keys
from shared.bus.api import Bus
from shared.errors import BusError, NoResponderError, RemoteError
from shared.messages.definition import (
    NotificationAck,
    NotificationReceipt,
    PendingNotifications,
    PendingQuery,
    PilotDirectory,
    PilotNotification,
    PilotRegistration,
)

__all__ = ["BusNotifier", "Notifier"]


class Notifier(Protocol):
    def send(self, notification: PilotNotification) -> NotificationReceipt: ...
    def pending(self, pilot_id: str) -> PendingNotifications: ...
    def ack(self, pilot_id: str, notification_id: str) -> None: ...
    def register(self, pilot_id: str, display_name: str) -> None: ...


class BusNotifier:
    """The notifications service over the bus."""

    def __init__(self, bus: Bus, *, timeout_s: float = 5.0) -> None:
        self._bus = bus
        self._timeout_s = timeout_s

    def send(self, notification: PilotNotification) -> NotificationReceipt:
        try:
            return self._bus.request(
                keys.notifications_send(), notification, NotificationReceipt, timeout_s=self._timeout_s
            )
        except RemoteError as exc:
            raise NotificationRefused(f"the notifications service refused it: {exc.detail}") from exc
        except BusError as exc:
            raise UnavailableError(f"the pilot could not be notified: {exc}") from exc

    def pending(self, pilot_id: str) -> PendingNotifications:
        query = PendingQuery(pilot_id=pilot_id)
        key = keys.pilot_pending(pilot_id)
        try:
            try:
                return self._bus.request(key, query, PendingNotifications, timeout_s=self._timeout_s)
            except NoResponderError:  # a pilot the registry does not know yet: register, then ask again
                self.register(pilot_id, "")
                return self._bus.request(key, query, PendingNotifications, timeout_s=self._timeout_s)
        except BusError as exc:
            raise UnavailableError(f"the inbox is unavailable: {exc}") from exc

    def ack(self, pilot_id: str, notification_id: str) -> None:
        self._bus.publish(
            keys.pilot_ack(pilot_id),
            NotificationAck(notification_id=notification_id, pilot_id=pilot_id, at_unix_s=time.time()),
        )

    def register(self, pilot_id: str, display_name: str) -> None:
        try:
            self._bus.request(
                keys.notifications_register(),
                PilotRegistration(pilot_id=pilot_id, display_name=display_name),
                PilotDirectory,
                timeout_s=self._timeout_s,
            )
        except BusError as exc:
            raise UnavailableError(f"the pilot could not be registered: {exc}") from exc
