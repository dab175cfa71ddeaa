"""Fixtures of the definition tests: a repository, the use cases on an in-memory bus with the real
notifications core, a fake calculator, four actors and a FastAPI test client."""

from __future__ import annotations

import importlib.util
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from fastapi.testclient import TestClient

from services.definition.access import create_actor
from services.definition.notifier import BusNotifier
from services.definition.repository import SqliteRepository
from services.definition.samples import template_mission
from services.definition.usecases import Missions
from services.definition.web.service import create_app
from services.notifications.service import Notifications
from services.notifications.store import NotificationStore
from shared.bus.memory import InMemoryBus
from shared.config import DefinitionSettings
from shared.messages.definition import MissionStateChanged

_spec = importlib.util.spec_from_file_location("fake_calc", Path(__file__).with_name("fake_calc.py"))
assert _spec and _spec.loader
fake_calc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fake_calc)
FakeCalculator = fake_calc.FakeCalculator


@dataclass
class World:
    bus: InMemoryBus
    repo: SqliteRepository
    store: NotificationStore
    calculator: Any
    missions: Missions
    tokens: dict[str, str]
    events: list[MissionStateChanged] = field(default_factory=list)

    def auth(self, who: str) -> dict[str, str]:
        return {"Authorization": f"Bearer {self.tokens[who]}"}


@pytest.fixture
def world(tmp_path: Path) -> Iterator[World]:
    bus = InMemoryBus()
    repo = SqliteRepository(tmp_path / "missions.sqlite3")
    store = NotificationStore(tmp_path / "notifications.sqlite3")
    handles = Notifications(bus, store).declare()
    events: list[MissionStateChanged] = []
    calculator = FakeCalculator()
    missions = Missions(repo, calculator, BusNotifier(bus, timeout_s=2.0), events=events.append)
    tokens = {
        "alice": create_actor(repo, "alice", "user", "Alice"),
        "bob": create_actor(repo, "bob", "user", "Bob"),
        "p1": create_actor(repo, "p1", "pilot", "Pilot One"),
        "p2": create_actor(repo, "p2", "pilot", "Pilot Two"),
    }
    try:
        yield World(bus, repo, store, calculator, missions, tokens, events)
    finally:
        for handle in handles:
            handle.close()
        bus.close()
        store.close()
        repo.close()


@pytest.fixture
def client(world: World) -> Iterator[TestClient]:
    app = create_app(world.missions, DefinitionSettings(max_body_bytes=64 * 1024))
    with TestClient(app) as test_client:
        yield test_client


@pytest.fixture
def spec_json() -> dict[str, Any]:
    return template_mission().model_dump(mode="json")
