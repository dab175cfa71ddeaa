"""The notification outbox: pilot notifications committed with their state change, delivered afterwards.

A use case that tells a pilot something (approve, and the withdrawal of an approval by modify or cancel)
writes the notification into the ``outbox`` table in the same SQLite transaction as the state change
(:meth:`~services.definition.repository.SqliteRepository.update_mission`). So a crash can never leave a
notification without its state (a pilot asked to accept a mission that is not APPROVED) nor a state
without its notification (an APPROVED mission whose pilot never hears of it). :class:`Outbox` then hands
each one to the notifications service and marks it delivered once that service has it::

    committed --send ok--> delivered
        |  ^  |
        +--+  +--refused REFUSALS_KEPT times in a row--> failed (kept with its error, never offered again)
        send failed (service down, timeout, fewer refusals): kept, attempts + 1, offered again later

Delivery is at least once: a crash between the notifications service storing a notification and this
side marking it delivered sends it again on the next attempt, with the same notification id, and the
notifications service keeps one copy per id (a retried send changes nothing). Notifications of one pilot
go in commit order: a failure holds back that pilot's later ones, not other pilots'. A notification the
notifications service answers with a refusal (it cannot take it: say, a pilot it does not know) is tried
again a few times, then set aside as failed, logged as an error and shown on its mission
(``notifications_failed``), so that it no longer holds back that pilot's later notifications; an
unreachable service is waited for without limit. The definition service delivers right after each
commit, on start (what a crash left behind) and every ``[definition] outbox_retry_s``.
"""

from __future__ import annotations

import logging
import threading

from services.definition.errors import NotificationRefused
from services.definition.notifier import Notifier
from services.definition.repository import MissionRepository
from shared.errors import MdsError
from shared.messages.definition import PilotNotification

__all__ = ["REFUSALS_KEPT", "Outbox"]

_log = logging.getLogger(__name__)

REFUSALS_KEPT = 10
"""Refusals in a row after which a notification is set aside as failed (a refusal may be passing: an
overloaded or restarting notifications service)."""


class Outbox:
    """Delivers the committed notifications of one repository through a :class:`Notifier`."""

    def __init__(self, repo: MissionRepository, notifier: Notifier, *, batch: int = 100) -> None:
        self._repo = repo
        self._notifier = notifier
        self._batch = batch
        self._lock = threading.Lock()  # one delivery pass at a time: no notification sent twice at once

    def deliver(self) -> int:
        """Send every undelivered notification that can be sent now; return how many were delivered.

        Never raises for an unreachable notifications service (the notifications stay queued); a
        failure of one pilot's notification holds back that pilot's later ones.
        """
        delivered = 0
        with self._lock:
            held: set[str] = set()
            for entry in self._repo.undelivered(self._batch):
                if entry.pilot_id in held:
                    continue
                notification = PilotNotification.model_validate_json(entry.body_json)
                try:
                    self._notifier.send(notification)
                except NotificationRefused as exc:
                    if entry.refusals + 1 < REFUSALS_KEPT:
                        held.add(entry.pilot_id)
                        self._repo.note_attempt(entry.notification_id, str(exc), refused=True)
                        continue
                    self._repo.mark_failed(entry.notification_id, str(exc))
                    _log.error(
                        "notification refused for good: set aside, the pilot's later ones go on",
                        extra={"notification": entry.notification_id, "pilot": entry.pilot_id,
                               "mission": entry.mission_id, "refusals": entry.refusals + 1,
                               "error": str(exc)},
                    )
                    continue
                except MdsError as exc:  # UnavailableError, or any other failure: keep it, say why
                    held.add(entry.pilot_id)
                    self._repo.note_attempt(entry.notification_id, str(exc))
                    _log.warning(
                        "notification kept for a later attempt",
                        extra={
                            "notification": entry.notification_id,
                            "pilot": entry.pilot_id,
                            "mission": entry.mission_id,
                            "attempts": entry.attempts + 1,
                            "error": str(exc),
                        },
                    )
                    continue
                self._repo.mark_delivered(entry.notification_id)
                delivered += 1
        return delivered

    def pending(self, mission_id: str | None = None) -> int:
        """How many notifications of one mission wait for delivery (of all: up to one batch)."""
        if mission_id is None:
            return len(self._repo.undelivered(self._batch))
        return sum(1 for e in self._repo.outbox_of(mission_id)
                   if e.delivered_unix_s is None and e.failed_unix_s is None)

    def failed(self, mission_id: str) -> list[str]:
        """The errors of one mission's notifications that were refused for good, in commit order."""
        return [e.last_error for e in self._repo.outbox_of(mission_id) if e.failed_unix_s is not None]
