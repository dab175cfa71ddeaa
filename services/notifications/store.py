"""The pilot registry and the inboxes: notifications kept in SQLite (FULL sync) until acknowledged."""

from __future__ import annotations

import sqlite3
import threading
import time
from collections.abc import Callable
from pathlib import Path

from shared.messages.definition import PilotEntry, PilotNotification

__all__ = ["NotificationStore"]

_SCHEMA = """
CREATE TABLE IF NOT EXISTS pilots (
    id TEXT PRIMARY KEY,
    display_name TEXT NOT NULL,
    registered_unix_s REAL NOT NULL
);
CREATE TABLE IF NOT EXISTS notifications (
    id TEXT PRIMARY KEY,
    pilot_id TEXT NOT NULL REFERENCES pilots(id),
    body_json TEXT NOT NULL,
    created_unix_s REAL NOT NULL,
    acked_unix_s REAL
);
CREATE INDEX IF NOT EXISTS notifications_pending ON notifications(pilot_id, acked_unix_s);
"""


class NotificationStore:
    """Thread-safe store of pilots and their notifications (``":memory:"`` for tests)."""

    def __init__(self, path: Path | str, *, clock: Callable[[], float] = time.time) -> None:
        self._clock = clock
        if str(path) != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None, timeout=10.0)
        self._lock = threading.Lock()
        for pragma in ("journal_mode=WAL", "synchronous=FULL", "foreign_keys=ON"):
            self._db.execute(f"PRAGMA {pragma}")
        with self._lock:
            self._db.executescript(_SCHEMA)

    def close(self) -> None:
        with self._lock:
            self._db.close()

    def register(self, pilot_id: str, display_name: str = "") -> bool:
        """Add a pilot (or update the name); True when the pilot is new."""
        with self._lock:
            cursor = self._db.execute(
                "INSERT INTO pilots (id, display_name, registered_unix_s) VALUES (?, ?, ?) "
                "ON CONFLICT(id) DO NOTHING",
                (pilot_id, display_name, self._clock()),
            )
            if cursor.rowcount == 0 and display_name:
                self._db.execute("UPDATE pilots SET display_name = ? WHERE id = ?", (display_name, pilot_id))
            return cursor.rowcount == 1

    def pilot_ids(self) -> list[str]:
        with self._lock:
            return [row[0] for row in self._db.execute("SELECT id FROM pilots ORDER BY id")]

    def pilots(self) -> list[PilotEntry]:
        with self._lock:
            rows = self._db.execute(
                "SELECT p.id, p.display_name, p.registered_unix_s, "
                "(SELECT COUNT(*) FROM notifications n WHERE n.pilot_id = p.id AND n.acked_unix_s IS NULL) "
                "FROM pilots p ORDER BY p.id"
            ).fetchall()
        return [
            PilotEntry(pilot_id=r[0], display_name=r[1], registered_unix_s=r[2], pending=r[3]) for r in rows
        ]

    def add(self, notification: PilotNotification) -> int:
        """Keep ``notification`` (registering its pilot if new); return the pilot's pending count.

        Adding the same notification id again is idempotent (a retried request)."""
        return self.keep(notification)[1]

    def keep(self, notification: PilotNotification) -> tuple[bool, int]:
        """Keep ``notification`` once per id; ``(new, pending count of its pilot)``.

        A notification id seen before, pending or acknowledged, changes nothing (``new`` is False): the
        definition service sends again whatever it is not sure was taken, with the same id."""
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                self._db.execute(
                    "INSERT INTO pilots (id, display_name, registered_unix_s) VALUES (?, '', ?) "
                    "ON CONFLICT(id) DO NOTHING",
                    (notification.pilot_id, self._clock()),
                )
                cursor = self._db.execute(
                    "INSERT INTO notifications (id, pilot_id, body_json, created_unix_s) VALUES (?, ?, ?, ?) "
                    "ON CONFLICT(id) DO NOTHING",
                    (
                        notification.notification_id,
                        notification.pilot_id,
                        notification.model_dump_json(),
                        self._clock(),
                    ),
                )
                (count,) = self._db.execute(
                    "SELECT COUNT(*) FROM notifications WHERE pilot_id = ? AND acked_unix_s IS NULL",
                    (notification.pilot_id,),
                ).fetchone()
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            self._db.execute("COMMIT")
        return cursor.rowcount == 1, int(count)

    def pending(self, pilot_id: str) -> list[PilotNotification]:
        """The pilot's unacknowledged notifications, oldest first."""
        with self._lock:
            rows = self._db.execute(
                "SELECT body_json FROM notifications WHERE pilot_id = ? AND acked_unix_s IS NULL "
                "ORDER BY created_unix_s, rowid",
                (pilot_id,),
            ).fetchall()
        return [PilotNotification.model_validate_json(r[0]) for r in rows]

    def ack(self, pilot_id: str, notification_id: str) -> bool:
        """Mark acknowledged; True if it was pending. A pilot can acknowledge only their own."""
        with self._lock:
            cursor = self._db.execute(
                "UPDATE notifications SET acked_unix_s = ? "
                "WHERE id = ? AND pilot_id = ? AND acked_unix_s IS NULL",
                (self._clock(), notification_id, pilot_id),
            )
        return cursor.rowcount == 1
