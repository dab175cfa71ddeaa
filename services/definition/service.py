"""Bus adapter of the definition service: the mission repository, the use cases and the web server.

It asks the calculation service on ``calc_run``, hands notifications to the notifications service (from
the outbox: on start, after every change that queues one, and every ``outbox_retry_s``), publishes every
state change on ``mission_state(<mission>)`` and keeps the latest vehicle position
(``vehicle_telemetry(*, position)``) for the pilot app's live view. Settings: the ``[definition]`` section
(:class:`shared.config.DefinitionSettings`).
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from typing import Any

from services.definition.calculator import BusCalculator
from services.definition.launcher import BusFlightLauncher
from services.definition.notifier import BusNotifier
from services.definition.repository import SqliteRepository
from services.definition.usecases import Missions
from services.definition.web.service import WebServer, create_app
from shared.bus import keys
from shared.bus.api import Bus, Handle
from shared.config import DefinitionSettings
from shared.errors import MdsError
from shared.messages.definition import MissionStateChanged
from shared.messages.telemetry import VehiclePosition
from shared.runtime import ServiceContext

__all__ = ["SERVICE", "LatestPositions", "OutboxRetry", "attach", "describe"]

SERVICE = "definition"

_log = logging.getLogger(__name__)


class LatestPositions:
    """The latest :class:`VehiclePosition` of each vehicle, as JSON for the live view."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._latest: dict[str, dict[str, Any]] = {}

    def on_position(self, _key: str, position: VehiclePosition) -> None:
        with self._lock:
            self._latest[position.vehicle_id] = position.model_dump(mode="json")

    def __call__(self, vehicle_id: str) -> dict[str, Any] | None:
        with self._lock:
            return self._latest.get(vehicle_id)


class OutboxRetry:
    """A thread that offers the outbox's undelivered notifications again every ``interval_s`` (a handle)."""

    def __init__(self, missions: Missions, interval_s: float) -> None:
        self._missions = missions
        self._interval_s = interval_s
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="definition-outbox", daemon=True)

    def start(self) -> OutboxRetry:
        self._thread.start()
        return self

    def _run(self) -> None:
        while not self._stop.wait(self._interval_s):
            try:
                self._missions.outbox.deliver()
            except Exception:  # e.g. the repository closing under a stopping service; try again later
                _log.exception("outbox retry failed")

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=self._interval_s + 10.0)


def build(
    bus: Bus, settings: DefinitionSettings, state_dir: Any
) -> tuple[Missions, LatestPositions, SqliteRepository]:
    repo = SqliteRepository(settings.database or state_dir / "definition" / "missions.sqlite3")

    def announce(change: MissionStateChanged) -> None:
        bus.publish(keys.mission_state(change.mission_id), change)

    missions = Missions(
        repo,
        BusCalculator(bus, timeout_s=settings.calc_timeout_s),
        BusNotifier(bus, timeout_s=settings.notify_timeout_s),
        events=announce,
        launcher=BusFlightLauncher(bus),
    )
    return missions, LatestPositions(), repo


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Declare the service's own bus entities (the runtime adds presence, info and trace)."""
    settings = ctx.settings.definition
    missions, positions, repo = build(ctx.bus, settings, ctx.settings.state_dir)

    class _Repo:
        def close(self) -> None:
            repo.close()

    handles: list[Handle] = [_Repo()]
    handles.append(
        ctx.bus.subscribe(
            keys.vehicle_telemetry(keys.ANY, "position"), VehiclePosition, positions.on_position
        )
    )
    notifier = BusNotifier(ctx.bus, timeout_s=settings.notify_timeout_s)
    for pilot in repo.actors("pilot"):  # let the registry know our pilots; it may start after us
        try:
            notifier.register(pilot.id, pilot.display_name)
        except MdsError as exc:
            _log.warning("pilot %s not registered with notifications yet: %s", pilot.id, exc)
    delivered = missions.outbox.deliver()  # what a crash or an absent notifications service left queued
    pending = missions.outbox.pending()
    if delivered or pending:
        _log.info("outbox on start", extra={"delivered": delivered, "pending": pending})
    handles.append(OutboxRetry(missions, settings.outbox_retry_s).start())
    handles.append(
        WebServer(create_app(missions, settings, live=positions), settings.host, settings.port).start()
    )
    return handles


def describe() -> str:
    """One line for the trace: what this process offers on the bus."""
    return "definition: missions, lifecycle, REST API and web HMI"
