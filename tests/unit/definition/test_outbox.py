"""Approving is crash-safe: the APPROVED state and the pilot's notification are committed together and the
notification is delivered from the outbox afterwards, so a crash at any step leaves no pilot notified of a
mission that is not APPROVED, and no APPROVED mission whose pilot is never notified.

A crash is a :class:`Crash` (a ``BaseException``, which nothing in the service catches) raised at the
step under test; the "restart" opens the same SQLite files again and runs what the service runs on start
(``Missions.outbox.deliver``). The notifications side is the real core on an in-memory bus.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from services.definition.access import Actor, create_actor
from services.definition.errors import NotificationRefused, UnavailableError, VersionConflict
from services.definition.lifecycle import MissionState
from services.definition.notifier import BusNotifier
from services.definition.outbox import REFUSALS_KEPT
from services.definition.repository import SqliteRepository
from services.definition.samples import template_mission
from services.definition.usecases import Missions
from services.notifications.store import NotificationStore
from shared.bus import keys
from shared.bus.memory import InMemoryBus
from shared.messages.definition import NotificationReceipt, PilotNotification

ALICE = Actor("alice", "user", "Alice")
P1 = Actor("p1", "pilot", "Pilot One")


class Crash(BaseException):
    """The process dies here: nothing after this line of the use case runs."""


class StepNotifier:
    """The real bus notifier with a crash or an outage injected around :meth:`send`."""

    def __init__(self, real: BusNotifier) -> None:
        self.real = real
        self.crash_before_send = False
        self.crash_after_send = False
        self.down = False
        self.fails: Callable[[PilotNotification], Exception | None] = lambda _n: None
        self.sent: list[str] = []

    def send(self, notification: PilotNotification) -> NotificationReceipt:
        if self.crash_before_send:
            raise Crash("after the commit, before the notification left")
        if self.down:
            raise UnavailableError("the pilot could not be notified: no service answers")
        if (error := self.fails(notification)) is not None:
            raise error
        receipt = self.real.send(notification)
        self.sent.append(notification.notification_id)
        if self.crash_after_send:
            raise Crash("after the notifications service kept it, before it was marked delivered")
        return receipt

    def __getattr__(self, name: str) -> Any:
        return getattr(self.real, name)


@dataclass
class Site:
    tmp: Path
    bus: InMemoryBus
    store: NotificationStore
    calculator: Any
    inbox: queue.Queue[PilotNotification]
    repos: list[SqliteRepository]

    def start(self) -> tuple[Missions, StepNotifier]:
        """A (re)started definition service on the same database: what attach does, without the web."""
        repo = SqliteRepository(self.tmp / "missions.sqlite3")
        self.repos.append(repo)
        notifier = StepNotifier(BusNotifier(self.bus, timeout_s=2.0))
        return Missions(repo, self.calculator, notifier), notifier

    def calculated(self, missions: Missions) -> str:
        record = missions.create(ALICE, template_mission())
        return missions.generate(ALICE, record.id).id

    def approved_during_outage(self, missions: Missions, notifier: StepNotifier, *pilots: str) -> list[str]:
        """One calculated mission approved for each pilot while the notifications service is down."""
        ids = [self.calculated(missions) for _ in pilots]
        notifier.down = True
        for mission_id, pilot in zip(ids, pilots, strict=True):
            missions.approve(ALICE, mission_id, pilot)
        notifier.down = False
        return ids

    def delivered(self) -> list[str]:
        """Notification ids published on p1's inbox so far (each publication counts)."""
        time.sleep(0.05)  # the in-memory bus hands samples to a thread
        got = []
        while not self.inbox.empty():
            got.append(self.inbox.get_nowait().notification_id)
        return got


@pytest.fixture
def site(tmp_path: Path, world: Any) -> Iterator[Site]:
    inbox: queue.Queue[PilotNotification] = queue.Queue()
    handle = world.bus.subscribe(keys.pilot_inbox("p1"), PilotNotification, lambda _k, m: inbox.put(m))
    repos: list[SqliteRepository] = []
    try:
        yield Site(tmp_path, world.bus, world.store, world.calculator, inbox, repos)
    finally:
        handle.close()
        for repo in repos:
            repo.close()


def pending_ids(site: Site, pilot: str = "p1") -> list[str]:
    return [n.notification_id for n in site.store.pending(pilot)]


def notification_id_of(missions: Missions, mission_id: str) -> str:
    (entry,) = [e for e in missions.repo.outbox_of(mission_id) if e.body_json]
    return entry.notification_id


def test_a_crash_after_the_commit_delivers_the_notification_on_restart(site: Site) -> None:
    missions, notifier = site.start()
    mission_id = site.calculated(missions)
    notifier.crash_before_send = True
    with pytest.raises(Crash):
        missions.approve(ALICE, mission_id, "p1", scheduled_date="2030-05-04")

    # what the crash left: APPROVED with the notification committed beside it, not yet with the pilot
    restarted, _ = site.start()
    assert restarted.repo.mission(mission_id).state is MissionState.APPROVED
    assert pending_ids(site) == [] and site.delivered() == []
    assert restarted.view(ALICE, mission_id).notifications_pending == 1

    assert restarted.outbox.deliver() == 1  # on start
    wanted = notification_id_of(restarted, mission_id)
    assert pending_ids(site) == [wanted] and site.delivered() == [wanted]
    (kept,) = site.store.pending("p1")
    assert kept.kind == "mission_approved" and kept.mission_id == mission_id
    assert kept.facts is not None and kept.facts.scheduled_date == "2030-05-04"
    assert restarted.view(ALICE, mission_id).notifications_pending == 0
    assert restarted.outbox.deliver() == 0, "delivered once, not again"


def test_a_crash_after_the_notifications_service_took_it_sends_it_again_harmlessly(site: Site) -> None:
    missions, notifier = site.start()
    mission_id = site.calculated(missions)
    notifier.crash_after_send = True
    with pytest.raises(Crash):
        missions.approve(ALICE, mission_id, "p1")
    wanted = notification_id_of(missions, mission_id)
    assert pending_ids(site) == [wanted] and site.delivered() == [wanted]

    restarted, again = site.start()
    assert restarted.view(ALICE, mission_id).notifications_pending == 1, "not known to be delivered"
    assert restarted.outbox.deliver() == 1
    assert again.sent == [wanted], "the same notification, with its id, was sent again"
    assert pending_ids(site) == [wanted], "the notifications service kept one copy"
    assert site.delivered() == [], "and did not put it in the pilot's inbox a second time"
    assert restarted.view(ALICE, mission_id).notifications_pending == 0


def test_a_crash_before_the_commit_notifies_nobody(site: Site, monkeypatch: pytest.MonkeyPatch) -> None:
    """The old order (notify, then commit) would have told the pilot of an approval that never happened."""
    missions, notifier = site.start()
    mission_id = site.calculated(missions)
    before = missions.repo.mission(mission_id)
    audit = type(missions.repo)._audit

    def dies_in_the_transaction(db: Any, mission: str, actor: str, action: str, *rest: Any) -> None:
        if action == "approve":
            raise Crash("inside the approval's transaction")
        audit(db, mission, actor, action, *rest)

    monkeypatch.setattr(type(missions.repo), "_audit", staticmethod(dies_in_the_transaction))
    with pytest.raises(Crash):
        missions.approve(ALICE, mission_id, "p1")
    monkeypatch.undo()

    restarted, _ = site.start()
    after = restarted.repo.mission(mission_id)
    assert (after.state, after.version, after.pilot_id) == (MissionState.CALCULATED, before.version, None)
    assert restarted.repo.outbox_of(mission_id) == []
    assert restarted.outbox.deliver() == 0
    assert notifier.sent == [] and pending_ids(site) == [] and site.delivered() == []


def test_a_conflicting_approval_stores_and_sends_nothing(site: Site) -> None:
    missions, notifier = site.start()
    mission_id = site.calculated(missions)
    stale = missions.repo.mission(mission_id).version - 1
    with pytest.raises(VersionConflict):
        missions.approve(ALICE, mission_id, "p1", expected_version=stale)
    assert missions.repo.outbox_of(mission_id) == [] and notifier.sent == [] and pending_ids(site) == []
    assert missions.repo.mission(mission_id).state is MissionState.CALCULATED


def test_with_the_notifications_service_down_the_approval_holds_and_is_delivered_later(site: Site) -> None:
    missions, notifier = site.start()
    mission_id = site.calculated(missions)
    notifier.down = True
    approved = missions.approve(ALICE, mission_id, "p1")
    assert approved.state is MissionState.APPROVED
    assert missions.view(ALICE, mission_id).as_json()["notifications_pending"] == 1
    (entry,) = missions.repo.outbox_of(mission_id)
    assert entry.attempts == 1 and "no service answers" in entry.last_error
    # the author cancels before the service is back: the pilot is told both, in order
    missions.cancel(ALICE, mission_id)
    assert missions.outbox.deliver() == 0

    notifier.down = False
    assert missions.outbox.deliver() == 2
    assert [n.kind for n in site.store.pending("p1")] == ["mission_approved", "mission_cancelled"]
    assert missions.view(ALICE, mission_id).notifications_pending == 0


def test_one_pilots_undeliverable_notification_holds_back_only_that_pilot(site: Site, world: Any) -> None:
    create_actor(world.repo, "p3", "pilot", "Pilot Three")
    missions, notifier = site.start()
    site.approved_during_outage(missions, notifier, "p1", "p3")
    timeout = UnavailableError("the pilot could not be notified: timeout")
    notifier.fails = lambda n: timeout if n.pilot_id == "p1" else None
    assert missions.outbox.deliver() == 1
    assert pending_ids(site, "p3") != [] and pending_ids(site, "p1") == []
    notifier.fails = lambda _n: None
    assert missions.outbox.deliver() == 1
    assert len(pending_ids(site, "p1")) == 1


def test_modifying_an_approved_mission_commits_the_withdrawal_with_it(site: Site) -> None:
    missions, _ = site.start()
    mission_id = site.calculated(missions)
    record = missions.approve(ALICE, mission_id, "p1")
    missions.modify(ALICE, mission_id, template_mission(), record.version)
    kinds = [n.kind for n in site.store.pending("p1")]
    assert kinds == ["mission_approved", "mission_modified"]
    assert [e.delivered_unix_s is not None for e in missions.repo.outbox_of(mission_id)] == [True, True]


def test_a_notification_refused_for_good_is_set_aside_and_the_pilots_next_ones_go_on(site: Site) -> None:
    missions, notifier = site.start()
    poison, later = site.approved_during_outage(missions, notifier, "p1", "p1")
    refusal = NotificationRefused("the notifications service refused it: no such pilot")
    notifier.fails = lambda n: refusal if n.mission_id == poison else None
    # a refusal may be passing: the notification is kept, and holds back p1's later one, a few times
    for _ in range(REFUSALS_KEPT - 1):
        assert missions.outbox.deliver() == 0
    assert pending_ids(site) == []
    # then it is set aside, with its error, and p1 hears of the other mission
    assert missions.outbox.deliver() == 1
    assert [n.mission_id for n in site.store.pending("p1")] == [later]
    (entry,) = missions.repo.outbox_of(poison)
    assert entry.failed_unix_s is not None and entry.refusals == REFUSALS_KEPT
    assert entry.attempts == 2 + REFUSALS_KEPT  # tried at each approval during the outage, then refused
    view = missions.view(ALICE, poison).as_json()
    assert view["notifications_pending"] == 0 and "no such pilot" in view["notifications_failed"][0]
    assert missions.outbox.deliver() == 0, "never offered again"


def test_a_refusal_on_the_bus_is_told_apart_from_an_unreachable_service() -> None:
    def refuse(_notification: PilotNotification) -> NotificationReceipt:
        raise ValueError("no such pilot")

    notification = PilotNotification(notification_id="n-1", pilot_id="p9", mission_id="m-1",
                                     kind="mission_approved", text="x", created_unix_s=0.0)
    with InMemoryBus() as bus:
        with pytest.raises(UnavailableError) as unreachable:
            BusNotifier(bus, timeout_s=0.5).send(notification)
        assert not isinstance(unreachable.value, NotificationRefused)
        handle = bus.serve(keys.notifications_send(), PilotNotification, refuse)
        try:
            with pytest.raises(NotificationRefused, match="no such pilot"):
                BusNotifier(bus, timeout_s=0.5).send(notification)
        finally:
            handle.close()
