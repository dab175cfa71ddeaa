"""SQLite repository: durability, migrations, persistence, versioning, audit; the lifecycle table."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.definition.access import create_actor
from services.definition.errors import TransitionError, VersionConflict
from services.definition.lifecycle import ACTIONS, TRANSITIONS, MissionState, check_transition
from services.definition.repository import MIGRATIONS, SqliteRepository


def test_pragmas_are_durable(tmp_path: Path) -> None:
    repo = SqliteRepository(tmp_path / "m.sqlite3")
    try:
        assert repo.pragma("journal_mode") == "wal"
        assert repo.pragma("synchronous") == 2  # FULL
        assert repo.pragma("foreign_keys") == 1
        assert repo.pragma("user_version") == len(MIGRATIONS)
    finally:
        repo.close()


def test_changes_survive_reopen_and_migrations_are_idempotent(tmp_path: Path) -> None:
    path = tmp_path / "m.sqlite3"
    repo = SqliteRepository(path)
    create_actor(repo, "alice", "user")
    record = repo.create_mission("m-1", "alice", "{}", action="create")
    repo.update_mission(
        "m-1",
        expected_version=record.version,
        actor_id="alice",
        action="generate",
        state=MissionState.CALCULATED,
        calc_json='{"x": 1}',
    )
    repo.close()
    again = SqliteRepository(path)
    try:
        assert again.mission("m-1").state is MissionState.CALCULATED
        assert again.calc_result("m-1") == '{"x": 1}'
        assert [a.action for a in again.audit("m-1")] == ["create", "generate"]
    finally:
        again.close()


def test_a_newer_schema_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "m.sqlite3"
    repo = SqliteRepository(path)
    repo._db.execute("PRAGMA user_version = 99")
    repo.close()
    with pytest.raises(ValueError, match="newer than this MDS"):
        SqliteRepository(path)


def test_stale_version_changes_nothing(tmp_path: Path) -> None:
    repo = SqliteRepository(tmp_path / "m.sqlite3")
    try:
        create_actor(repo, "alice", "user")
        repo.create_mission("m-1", "alice", "{}", action="create")
        with pytest.raises(VersionConflict, match="at version 1, not 5"):
            repo.update_mission(
                "m-1", expected_version=5, actor_id="alice", action="x", state=MissionState.CANCELLED
            )
        assert repo.mission("m-1").state is MissionState.DRAFT and len(repo.audit("m-1")) == 1
    finally:
        repo.close()


def test_foreign_keys_hold(tmp_path: Path) -> None:
    repo = SqliteRepository(tmp_path / "m.sqlite3")
    try:
        import sqlite3

        with pytest.raises(sqlite3.IntegrityError):
            repo.create_mission("m-1", "nobody", "{}", action="create")
    finally:
        repo.close()


def test_every_action_is_an_edge_of_the_lifecycle() -> None:
    for action, (target, role, starts) in ACTIONS.items():
        assert role in ("user", "pilot"), action
        for start in starts:
            assert target in TRANSITIONS[start], (action, start)
    assert TRANSITIONS[MissionState.END] == () and TRANSITIONS[MissionState.CANCELLED] == ()
    before_flying = [
        s for s in MissionState if s not in (MissionState.FLYING, MissionState.END, MissionState.CANCELLED)
    ]
    assert all(MissionState.CANCELLED in TRANSITIONS[s] for s in before_flying)


# The lifecycle as the paper's use cases describe it (section 3: define, modify, approve to a pilot, accept or
# decline, end), with a FLYING state between the pilot's start and the end, written out here rather than read
# from services.definition.lifecycle: a row is the state a mission is in, a column the state asked for, and
# "x" an allowed transition. Modify returns any mission not yet flying to DRAFT; cancel ends any of them; a
# declined mission can be approved again (to another pilot); a flying one can only end.
_LIFECYCLE = """
              DRAFT CALCULATED APPROVED ACCEPTED DECLINED FLYING END CANCELLED
  DRAFT         x       x         .        .        .       .     .      x
  CALCULATED    x       .         x        .        .       .     .      x
  APPROVED      x       .         .        x        x       .     .      x
  ACCEPTED      x       .         .        .        .       x     .      x
  DECLINED      x       .         x        .        .       .     .      x
  FLYING        .       .         .        .        .       .     x      .
  END           .       .         .        .        .       .     .      .
  CANCELLED     .       .         .        .        .       .     .      .
"""


def _expected_lifecycle() -> dict[tuple[str, str], bool]:
    header, *rows = [line.split() for line in _LIFECYCLE.strip().splitlines()]
    return {(row[0], target): mark == "x"
            for row in rows for target, mark in zip(header, row[1:], strict=True)}


@pytest.mark.parametrize(("start", "target"), sorted(_expected_lifecycle()))
def test_the_lifecycle_allows_exactly_the_transitions_of_the_use_cases(start: str, target: str) -> None:
    allowed = _expected_lifecycle()[(start, target)]
    if allowed:
        check_transition("m-1", MissionState(start), MissionState(target))
    else:
        with pytest.raises(TransitionError, match=f"cannot go from {start} to {target}"):
            check_transition("m-1", MissionState(start), MissionState(target))


def test_transition_error_is_stable() -> None:
    with pytest.raises(TransitionError) as info:
        check_transition("m-1", MissionState.END, MissionState.DRAFT)
    assert str(info.value) == "mission m-1 cannot go from END to DRAFT; allowed from END: none (final state)"


def test_a_database_of_schema_1_gains_the_outbox_and_keeps_its_missions(tmp_path: Path) -> None:
    import sqlite3

    from shared.messages.definition import PilotNotification

    path = tmp_path / "m.sqlite3"
    old = sqlite3.connect(path, isolation_level=None)
    old.execute("BEGIN")
    MIGRATIONS[0](old)
    old.execute("PRAGMA user_version = 1")
    old.execute("INSERT INTO actors VALUES ('alice', 'user', 'Alice', 'h1', 0), ('p1', 'pilot', '', 'h2', 0)")
    old.execute("INSERT INTO missions VALUES ('m-1', 'alice', 'CALCULATED', 2, '{}', NULL, NULL, 0, 0)")
    old.execute("COMMIT")
    old.close()
    repo = SqliteRepository(path)
    try:
        assert repo.pragma("user_version") == len(MIGRATIONS) == 3
        note = PilotNotification(notification_id="n-1", pilot_id="p1", mission_id="m-1",
                                 kind="mission_approved", text="t", created_unix_s=1.0)
        repo.update_mission("m-1", expected_version=2, actor_id="alice", action="approve",
                            state=MissionState.APPROVED, pilot_id="p1", outbox=(note,))
        (entry,) = repo.undelivered()
        assert (entry.notification_id, entry.mission_id, entry.attempts) == ("n-1", "m-1", 0)
        repo.note_attempt("n-1", "down")
        repo.mark_delivered("n-1")
        assert repo.undelivered() == []
        (done,) = repo.outbox_of("m-1")
        assert done.attempts == 2 and done.last_error == "" and done.delivered_unix_s is not None
        with pytest.raises(ValueError, match="about mission m-1, not m-2"):
            repo.create_mission("m-2", "alice", "{}", action="create")
            repo.update_mission("m-2", expected_version=1, actor_id="alice", action="cancel",
                                state=MissionState.CANCELLED, outbox=(note,))
        assert repo.mission("m-2").state is MissionState.DRAFT, "the refused change is not stored"
    finally:
        repo.close()


def test_an_id_taken_is_named_with_what_it_is_and_changes_nothing(tmp_path: Path) -> None:
    from shared.errors import InputError

    repo = SqliteRepository(tmp_path / "m.sqlite3")
    try:
        create_actor(repo, "alice", "user", "Alice")
        with pytest.raises(InputError, match=r"id 'alice' is taken \(a user\): choose another id") as caught:
            create_actor(repo, "alice", "pilot")
        assert "UNIQUE" not in str(caught.value)
        assert [(a.id, a.display_name) for a in repo.actors("user")] == [("alice", "Alice")]
        assert repo.actors("pilot") == []
    finally:
        repo.close()
