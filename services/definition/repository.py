"""The mission repository: missions, actors (users and pilots), calculation results and the audit trail.

:class:`MissionRepository` is the interface; :class:`SqliteRepository` is the embedded default (a server
database can implement the same protocol later). SQLite runs in WAL mode with ``synchronous=FULL`` (an
approval or acceptance survives a crash or power loss once the call returns), foreign keys on, and
numbered schema migrations recorded in ``PRAGMA user_version``. Every statement is parameterised.

Optimistic versioning: each mission row has a ``version`` that every change increments; a change names
the version it was based on and fails with :class:`VersionConflict` when another writer got there first.
A state change, its audit row and the pilot notifications it causes (the ``outbox``) are written in one
transaction: a crash leaves either all of them or none, and the outbox is delivered afterwards (see
:mod:`services.definition.outbox`).
"""

from __future__ import annotations

import json
import sqlite3
import threading
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

from services.definition.errors import NotFoundError, VersionConflict
from services.definition.lifecycle import MissionState
from shared.errors import InputError
from shared.messages.definition import PilotNotification

__all__ = [
    "MIGRATIONS",
    "ActorRecord",
    "AuditEntry",
    "MissionRecord",
    "MissionRepository",
    "OutboxEntry",
    "SqliteRepository",
]


@dataclass(frozen=True, slots=True)
class ActorRecord:
    id: str
    role: str
    """``user`` (mission author) or ``pilot``."""
    display_name: str
    created_unix_s: float


@dataclass(frozen=True, slots=True)
class MissionRecord:
    id: str
    owner_id: str
    state: MissionState
    version: int
    spec_json: str
    pilot_id: str | None
    scheduled_date: str | None
    created_unix_s: float
    updated_unix_s: float

    @property
    def spec(self) -> dict[str, Any]:
        value: dict[str, Any] = json.loads(self.spec_json)
        return value


@dataclass(frozen=True, slots=True)
class AuditEntry:
    seq: int
    mission_id: str
    actor_id: str
    action: str
    from_state: str | None
    to_state: str
    version: int
    at_unix_s: float
    detail: str


@dataclass(frozen=True, slots=True)
class OutboxEntry:
    """A pilot notification committed with a state change, to be handed to the notifications service."""

    seq: int
    notification_id: str
    mission_id: str
    pilot_id: str
    body_json: str
    created_unix_s: float
    attempts: int
    last_error: str
    delivered_unix_s: float | None
    failed_unix_s: float | None = None
    """Set when the notifications service refused it for good: it is kept, and no longer sent."""
    refusals: int = 0
    """Refusals in a row by the notifications service (an unreachable service resets it)."""


class MissionRepository(Protocol):
    """What the use cases need from storage."""

    def add_actor(self, actor_id: str, role: str, display_name: str, token_hash: str) -> ActorRecord: ...
    def actor_by_token_hash(self, token_hash: str) -> ActorRecord | None: ...
    def actor(self, actor_id: str) -> ActorRecord | None: ...
    def actors(self, role: str) -> list[ActorRecord]: ...
    def create_mission(
        self, mission_id: str, owner_id: str, spec_json: str, *, action: str, detail: str = ""
    ) -> MissionRecord: ...
    def mission(self, mission_id: str) -> MissionRecord: ...
    def missions_of_owner(self, owner_id: str) -> list[MissionRecord]: ...
    def missions_of_pilot(self, pilot_id: str) -> list[MissionRecord]: ...
    def update_mission(
        self,
        mission_id: str,
        *,
        expected_version: int,
        actor_id: str,
        action: str,
        state: MissionState,
        spec_json: str | None = None,
        pilot_id: Any = ...,
        scheduled_date: Any = ...,
        calc_json: Any = ...,
        detail: str = "",
        outbox: Sequence[PilotNotification] = (),
    ) -> MissionRecord: ...
    def calc_result(self, mission_id: str) -> str | None: ...
    def undelivered(self, limit: int = 100) -> list[OutboxEntry]: ...
    def outbox_of(self, mission_id: str) -> list[OutboxEntry]: ...
    def mark_delivered(self, notification_id: str) -> None: ...
    def note_attempt(self, notification_id: str, error: str, *, refused: bool = False) -> None: ...
    def mark_failed(self, notification_id: str, error: str) -> None: ...
    def audit(self, mission_id: str) -> list[AuditEntry]: ...
    def close(self) -> None: ...


class _Keep:
    """Marker: leave the column as it is."""


def _script(db: sqlite3.Connection, script: str) -> None:
    """Run ``;``-separated statements inside the caller's transaction (``executescript`` would commit)."""
    for statement in script.split(";"):
        if statement.strip():
            db.execute(statement)


def _m1(db: sqlite3.Connection) -> None:
    _script(
        db,
        """
        CREATE TABLE actors (
            id TEXT PRIMARY KEY,
            role TEXT NOT NULL CHECK (role IN ('user', 'pilot')),
            display_name TEXT NOT NULL,
            token_hash TEXT NOT NULL UNIQUE,
            created_unix_s REAL NOT NULL
        );
        CREATE TABLE missions (
            id TEXT PRIMARY KEY,
            owner_id TEXT NOT NULL REFERENCES actors(id),
            state TEXT NOT NULL,
            version INTEGER NOT NULL CHECK (version >= 1),
            spec_json TEXT NOT NULL,
            pilot_id TEXT REFERENCES actors(id),
            scheduled_date TEXT,
            created_unix_s REAL NOT NULL,
            updated_unix_s REAL NOT NULL
        );
        CREATE INDEX missions_owner ON missions(owner_id);
        CREATE INDEX missions_pilot ON missions(pilot_id);
        CREATE TABLE calc_results (
            mission_id TEXT PRIMARY KEY REFERENCES missions(id) ON DELETE CASCADE,
            reply_json TEXT NOT NULL,
            created_unix_s REAL NOT NULL
        );
        CREATE TABLE audit (
            seq INTEGER PRIMARY KEY AUTOINCREMENT,
            mission_id TEXT NOT NULL REFERENCES missions(id),
            actor_id TEXT NOT NULL REFERENCES actors(id),
            action TEXT NOT NULL,
            from_state TEXT,
            to_state TEXT NOT NULL,
            version INTEGER NOT NULL,
            at_unix_s REAL NOT NULL,
            detail TEXT NOT NULL DEFAULT ''
        );
        CREATE INDEX audit_mission ON audit(mission_id, seq);
        """,
    )


def _m2(db: sqlite3.Connection) -> None:
    """The outbox: notifications committed with their state change, delivered afterwards, in order."""
    _script(
        db,
        """
        CREATE TABLE outbox (
            seq INTEGER PRIMARY KEY AUTOINCREMENT,
            notification_id TEXT NOT NULL UNIQUE,
            mission_id TEXT NOT NULL REFERENCES missions(id),
            pilot_id TEXT NOT NULL REFERENCES actors(id),
            body_json TEXT NOT NULL,
            created_unix_s REAL NOT NULL,
            attempts INTEGER NOT NULL DEFAULT 0,
            last_error TEXT NOT NULL DEFAULT '',
            delivered_unix_s REAL
        );
        CREATE INDEX outbox_undelivered ON outbox(delivered_unix_s, seq);
        CREATE INDEX outbox_mission ON outbox(mission_id, seq);
        """,
    )


def _m3(db: sqlite3.Connection) -> None:
    """Notifications refused for good: kept with their error, no longer offered (nor holding back the
    pilot's later ones)."""
    _script(db, "ALTER TABLE outbox ADD COLUMN failed_unix_s REAL; "
                "ALTER TABLE outbox ADD COLUMN refusals INTEGER NOT NULL DEFAULT 0;")


MIGRATIONS = (_m1, _m2, _m3)
"""Schema migrations in order; migration ``k`` brings ``user_version`` from ``k`` to ``k + 1``."""

_MISSION_COLUMNS = (
    "id, owner_id, state, version, spec_json, pilot_id, scheduled_date, created_unix_s, updated_unix_s"
)


def _mission(row: sqlite3.Row) -> MissionRecord:
    return MissionRecord(
        id=row["id"],
        owner_id=row["owner_id"],
        state=MissionState(row["state"]),
        version=row["version"],
        spec_json=row["spec_json"],
        pilot_id=row["pilot_id"],
        scheduled_date=row["scheduled_date"],
        created_unix_s=row["created_unix_s"],
        updated_unix_s=row["updated_unix_s"],
    )


class SqliteRepository:
    """:class:`MissionRepository` on one SQLite file (``":memory:"`` for throw-away tests).

    One connection shared by the threads of the web server, serialised by a lock: SQLite writes are
    serial anyway, and the lock makes read-check-write sequences atomic.
    """

    def __init__(self, path: Path | str, *, clock: Any = time.time) -> None:
        self._clock = clock
        if str(path) != ":memory:":
            Path(path).parent.mkdir(parents=True, exist_ok=True)
        self._db = sqlite3.connect(str(path), check_same_thread=False, isolation_level=None, timeout=10.0)
        self._db.row_factory = sqlite3.Row
        self._lock = threading.RLock()
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.execute("PRAGMA foreign_keys=ON")
        self._migrate()

    # -- infrastructure

    def pragma(self, name: str) -> Any:
        """The value of a PRAGMA (for tests and diagnostics); ``name`` must be a plain identifier."""
        if not name.isidentifier():
            raise InputError(f"invalid pragma name {name!r}")
        return self._db.execute(f"PRAGMA {name}").fetchone()[0]

    @contextmanager
    def _tx(self) -> Iterator[sqlite3.Connection]:
        with self._lock:
            self._db.execute("BEGIN IMMEDIATE")
            try:
                yield self._db
            except BaseException:
                self._db.execute("ROLLBACK")
                raise
            else:
                self._db.execute("COMMIT")

    def _migrate(self) -> None:
        with self._tx() as db:
            current = db.execute("PRAGMA user_version").fetchone()[0]
            if current > len(MIGRATIONS):
                raise InputError(
                    f"the mission database is at schema {current}, newer than this MDS ({len(MIGRATIONS)})"
                )
            for k in range(current, len(MIGRATIONS)):
                MIGRATIONS[k](db)
                db.execute(f"PRAGMA user_version = {k + 1:d}")

    def close(self) -> None:
        with self._lock:
            self._db.close()

    # -- actors

    def add_actor(self, actor_id: str, role: str, display_name: str, token_hash: str) -> ActorRecord:
        now = self._clock()
        try:
            with self._tx() as db:
                db.execute(
                    "INSERT INTO actors (id, role, display_name, token_hash, created_unix_s) "
                    "VALUES (?, ?, ?, ?, ?)",
                    (actor_id, role, display_name, token_hash, now),
                )
        except sqlite3.IntegrityError as exc:
            with self._lock:
                row = self._db.execute("SELECT role FROM actors WHERE id = ?", (actor_id,)).fetchone()
            if row is not None:
                raise InputError(f"id {actor_id!r} is taken (a {row[0]}): choose another id "
                                 "(`mds user list` shows them)") from None
            raise InputError(f"cannot add {role} {actor_id}: {exc}") from None
        return ActorRecord(actor_id, role, display_name, now)

    def actor_by_token_hash(self, token_hash: str) -> ActorRecord | None:
        with self._lock:
            row = self._db.execute(
                "SELECT id, role, display_name, created_unix_s FROM actors WHERE token_hash = ?",
                (token_hash,),
            ).fetchone()
        return ActorRecord(*row) if row else None

    def actor(self, actor_id: str) -> ActorRecord | None:
        with self._lock:
            row = self._db.execute(
                "SELECT id, role, display_name, created_unix_s FROM actors WHERE id = ?", (actor_id,)
            ).fetchone()
        return ActorRecord(*row) if row else None

    def actors(self, role: str) -> list[ActorRecord]:
        with self._lock:
            rows = self._db.execute(
                "SELECT id, role, display_name, created_unix_s FROM actors WHERE role = ? ORDER BY id",
                (role,),
            ).fetchall()
        return [ActorRecord(*row) for row in rows]

    # -- missions

    def create_mission(
        self, mission_id: str, owner_id: str, spec_json: str, *, action: str, detail: str = ""
    ) -> MissionRecord:
        now = self._clock()
        with self._tx() as db:
            db.execute(
                f"INSERT INTO missions ({_MISSION_COLUMNS}) VALUES (?, ?, ?, 1, ?, NULL, NULL, ?, ?)",
                (mission_id, owner_id, MissionState.DRAFT.value, spec_json, now, now),
            )
            self._audit(db, mission_id, owner_id, action, None, MissionState.DRAFT, 1, now, detail)
        return self.mission(mission_id)

    def mission(self, mission_id: str) -> MissionRecord:
        with self._lock:
            row = self._db.execute(
                f"SELECT {_MISSION_COLUMNS} FROM missions WHERE id = ?", (mission_id,)
            ).fetchone()
        if row is None:
            raise NotFoundError("mission", mission_id)
        return _mission(row)

    def missions_of_owner(self, owner_id: str) -> list[MissionRecord]:
        with self._lock:
            rows = self._db.execute(
                f"SELECT {_MISSION_COLUMNS} FROM missions WHERE owner_id = ? ORDER BY created_unix_s, id",
                (owner_id,),
            ).fetchall()
        return [_mission(r) for r in rows]

    def missions_of_pilot(self, pilot_id: str) -> list[MissionRecord]:
        with self._lock:
            rows = self._db.execute(
                f"SELECT {_MISSION_COLUMNS} FROM missions WHERE pilot_id = ? ORDER BY created_unix_s, id",
                (pilot_id,),
            ).fetchall()
        return [_mission(r) for r in rows]

    def update_mission(
        self,
        mission_id: str,
        *,
        expected_version: int,
        actor_id: str,
        action: str,
        state: MissionState,
        spec_json: str | None = None,
        pilot_id: Any = _Keep,
        scheduled_date: Any = _Keep,
        calc_json: Any = _Keep,
        detail: str = "",
        outbox: Sequence[PilotNotification] = (),
    ) -> MissionRecord:
        """Apply one change if the stored version is ``expected_version``; audit it and queue the pilot
        notifications of ``outbox`` in the same transaction."""
        now = self._clock()
        with self._tx() as db:
            row = db.execute("SELECT state, version FROM missions WHERE id = ?", (mission_id,)).fetchone()
            if row is None:
                raise NotFoundError("mission", mission_id)
            if row["version"] != expected_version:
                raise VersionConflict(mission_id, expected_version, row["version"])
            sets = ["state = ?", "version = version + 1", "updated_unix_s = ?"]
            values: list[Any] = [state.value, now]
            if spec_json is not None:
                sets.append("spec_json = ?")
                values.append(spec_json)
            if pilot_id is not _Keep:
                sets.append("pilot_id = ?")
                values.append(pilot_id)
            if scheduled_date is not _Keep:
                sets.append("scheduled_date = ?")
                values.append(scheduled_date)
            cursor = db.execute(
                f"UPDATE missions SET {', '.join(sets)} WHERE id = ? AND version = ?",
                (*values, mission_id, expected_version),
            )
            if cursor.rowcount != 1:  # cannot happen under the lock; kept as the guard of the invariant
                raise VersionConflict(mission_id, expected_version, -1)
            if calc_json is not _Keep:
                if calc_json is None:
                    db.execute("DELETE FROM calc_results WHERE mission_id = ?", (mission_id,))
                else:
                    db.execute(
                        "INSERT INTO calc_results (mission_id, reply_json, created_unix_s) VALUES (?, ?, ?) "
                        "ON CONFLICT(mission_id) DO UPDATE SET reply_json = excluded.reply_json, "
                        "created_unix_s = excluded.created_unix_s",
                        (mission_id, calc_json, now),
                    )
            self._audit(
                db, mission_id, actor_id, action, row["state"], state, expected_version + 1, now, detail
            )
            for notification in outbox:
                if notification.mission_id != mission_id:
                    raise InputError(
                        f"notification {notification.notification_id} is about mission "
                        f"{notification.mission_id}, not {mission_id}"
                    )
                db.execute(
                    "INSERT INTO outbox (notification_id, mission_id, pilot_id, body_json, created_unix_s) "
                    "VALUES (?, ?, ?, ?, ?)",
                    (notification.notification_id, mission_id, notification.pilot_id,
                     notification.model_dump_json(), now),
                )
        return self.mission(mission_id)

    def calc_result(self, mission_id: str) -> str | None:
        with self._lock:
            row = self._db.execute(
                "SELECT reply_json FROM calc_results WHERE mission_id = ?", (mission_id,)
            ).fetchone()
        return row[0] if row else None

    # -- outbox

    _OUTBOX_COLUMNS = (
        "seq, notification_id, mission_id, pilot_id, body_json, created_unix_s, attempts, last_error, "
        "delivered_unix_s, failed_unix_s, refusals"
    )

    def undelivered(self, limit: int = 100) -> list[OutboxEntry]:
        """The oldest notifications not yet taken by the notifications service (nor refused for good), in
        commit order."""
        with self._lock:
            rows = self._db.execute(
                f"SELECT {self._OUTBOX_COLUMNS} FROM outbox WHERE delivered_unix_s IS NULL "
                "AND failed_unix_s IS NULL ORDER BY seq LIMIT ?",
                (limit,),
            ).fetchall()
        return [OutboxEntry(*row) for row in rows]

    def outbox_of(self, mission_id: str) -> list[OutboxEntry]:
        """Every notification of one mission, delivered or not, in commit order."""
        with self._lock:
            rows = self._db.execute(
                f"SELECT {self._OUTBOX_COLUMNS} FROM outbox WHERE mission_id = ? ORDER BY seq", (mission_id,)
            ).fetchall()
        return [OutboxEntry(*row) for row in rows]

    def mark_delivered(self, notification_id: str) -> None:
        with self._tx() as db:
            db.execute(
                "UPDATE outbox SET delivered_unix_s = ?, attempts = attempts + 1, last_error = '' "
                "WHERE notification_id = ? AND delivered_unix_s IS NULL",
                (self._clock(), notification_id),
            )

    def mark_failed(self, notification_id: str, error: str) -> None:
        with self._tx() as db:
            db.execute(
                "UPDATE outbox SET failed_unix_s = ?, attempts = attempts + 1, refusals = refusals + 1, "
                "last_error = ? "
                "WHERE notification_id = ? AND delivered_unix_s IS NULL",
                (self._clock(), error[:2000], notification_id),
            )

    def note_attempt(self, notification_id: str, error: str, *, refused: bool = False) -> None:
        with self._tx() as db:
            db.execute(
                "UPDATE outbox SET attempts = attempts + 1, last_error = ?, "
                "refusals = CASE WHEN ? THEN refusals + 1 ELSE 0 END WHERE notification_id = ?",
                (error[:2000], refused, notification_id),
            )

    def audit(self, mission_id: str) -> list[AuditEntry]:
        with self._lock:
            rows = self._db.execute(
                "SELECT seq, mission_id, actor_id, action, from_state, to_state, version, at_unix_s, detail "
                "FROM audit WHERE mission_id = ? ORDER BY seq",
                (mission_id,),
            ).fetchall()
        return [AuditEntry(*row) for row in rows]

    @staticmethod
    def _audit(
        db: sqlite3.Connection,
        mission_id: str,
        actor_id: str,
        action: str,
        from_state: str | None,
        to_state: MissionState,
        version: int,
        now: float,
        detail: str,
    ) -> None:
        db.execute(
            "INSERT INTO audit (mission_id, actor_id, action, from_state, to_state, version, at_unix_s, "
            "detail) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
            (mission_id, actor_id, action, from_state, to_state.value, version, now, detail),
        )
