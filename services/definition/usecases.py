"""The use cases of the mission author and the pilot (paper section 3.1), on a repository.

Every method takes the authenticated :class:`~services.definition.access.Actor` first and enforces who
may do what; every state change goes through :func:`~services.definition.lifecycle.check_transition`,
is written with its audit row and the pilot notifications it causes in one transaction, and is announced
as a ``MissionStateChanged``; the notifications are then delivered from the outbox
(:mod:`services.definition.outbox`), so a crash at any point never notifies a pilot of a change that
was not stored, nor stores one whose pilot is never notified.
"""

from __future__ import annotations

import datetime as dt
import logging
import secrets
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from services.definition.access import Actor, require_role, visible
from services.definition.calculator import Calculator
from services.definition.errors import ForbiddenError, NotFoundError, VersionConflict
from services.definition.launcher import FlightLauncher
from services.definition.lifecycle import ACTIONS, MissionState, check_transition
from services.definition.notifier import Notifier
from services.definition.outbox import Outbox
from services.definition.repository import AuditEntry, MissionRecord, MissionRepository
from shared.errors import InputError
from shared.messages.calc import CalcOptions, CalcReply, CalcRequest
from shared.messages.definition import (
    MissionFacts,
    MissionStateChanged,
    PendingNotifications,
    PilotNotification,
)
from shared.messages.mission import MissionSpec

__all__ = ["MissionView", "Missions", "estimated_duration_s", "mission_text"]

_log = logging.getLogger(__name__)

Events = Callable[[MissionStateChanged], None]


@dataclass(frozen=True, slots=True)
class MissionView:
    """A mission as an actor sees it."""

    record: MissionRecord
    calculated: bool
    estimated_duration_s: float | None
    flights: int | None
    notifications_pending: int = 0
    """Pilot notifications of this mission committed but not yet taken by the notifications service."""
    notifications_failed: tuple[str, ...] = ()
    """Why each of this mission's notifications the notifications service refused for good was refused."""

    def as_json(self) -> dict[str, Any]:
        r = self.record
        return {
            "id": r.id,
            "owner_id": r.owner_id,
            "state": r.state.value,
            "version": r.version,
            "pilot_id": r.pilot_id,
            "scheduled_date": r.scheduled_date,
            "created_unix_s": r.created_unix_s,
            "updated_unix_s": r.updated_unix_s,
            "calculated": self.calculated,
            "estimated_duration_s": self.estimated_duration_s,
            "flights": self.flights,
            "notifications_pending": self.notifications_pending,
            "notifications_failed": list(self.notifications_failed),
            "spec": r.spec,
        }


def estimated_duration_s(spec: MissionSpec, reply: CalcReply) -> float:
    """Flight duration (s): the predicted one when the calculation gave it, else length / cruise + hover."""
    if reply.prediction and isinstance(reply.prediction.get("duration_s"), int | float):
        return float(reply.prediction["duration_s"])
    plan = reply.flight_plan
    return plan.total_length_m / spec.vehicle.cruise_speed_m_s + plan.total_hover_s


def _flights(reply: CalcReply) -> int:
    value = (reply.prediction or {}).get("flights", 1)
    return int(value) if isinstance(value, int) and value >= 1 else 1


def mission_text(record: MissionRecord, reply: CalcReply | None) -> str:
    """A textual description of a mission and, once calculated, of its flight plan."""
    spec = MissionSpec.model_validate_json(record.spec_json)
    lines = [
        f"Mission {record.id} ({spec.id}) — state {record.state.value}, version {record.version}",
        f"  description: {spec.description or '-'}",
        f"  take-off: {spec.takeoff.latitude_deg:.6f}, {spec.takeoff.longitude_deg:.6f}, "
        f"{spec.takeoff.altitude_amsl_m:.1f} m AMSL",
        f"  landing: {spec.landing.latitude_deg:.6f}, {spec.landing.longitude_deg:.6f}, "
        f"{spec.landing.height_above_takeoff_m:.1f} m above take-off",
        f"  vehicle: {spec.vehicle.id} {spec.vehicle.model}".rstrip()
        + f", sensors {', '.join(s.id for s in spec.vehicle.sensors)}",
        f"  pilot: {record.pilot_id or '-'}; scheduled: {record.scheduled_date or '-'}",
        f"  inspections ({len(spec.inspections)}):",
    ]
    for inspection in spec.inspections:
        lines.append(
            f"    - {inspection.id}: {inspection.shape.kind}, standoff {inspection.standoff.min_m:g}-"
            f"{inspection.standoff.max_m:g} m, strategy {inspection.strategy.kind}, "
            f"processes {', '.join(p.id for p in inspection.processes)}"
        )
    if reply is None:
        lines.append("  flight plan: not calculated")
        return "\n".join(lines)
    plan = reply.flight_plan
    lines.append(
        f"  flight plan: {len(plan.waypoints)} waypoints, {plan.total_length_m:.1f} m, "
        f"hover {plan.total_hover_s:.1f} s, "
        f"estimated duration {estimated_duration_s(spec, reply):.0f} s, "
        f"{reply.measurement_plan.total_captures} captures"
    )
    for wp in plan.waypoints:
        lines.append(
            f"    {wp.index:4d} {wp.role:<10} E {wp.position_enu_m[0]:8.1f} N {wp.position_enu_m[1]:8.1f} "
            f"U {wp.position_enu_m[2]:7.1f} m  yaw {wp.yaw_deg:6.1f}°  tilt {wp.tilt_deg:6.1f}°  "
            f"hover {wp.hover_s:.1f} s"
        )
    for warning in (*reply.warnings, *plan.warnings):
        lines.append(f"  warning: {warning}")
    return "\n".join(lines)


class Missions:
    """The definition service's use cases."""

    def __init__(
        self,
        repo: MissionRepository,
        calculator: Calculator,
        notifier: Notifier,
        *,
        events: Events | None = None,
        launcher: FlightLauncher | None = None,
        clock: Callable[[], float] = time.time,
    ) -> None:
        self.repo = repo
        self._launcher = launcher
        self._calculator = calculator
        self._notifier = notifier
        self.outbox = Outbox(repo, notifier)
        self._events = events
        self._clock = clock

    # -- reading

    def get(self, actor: Actor, mission_id: str) -> MissionRecord:
        return visible(actor, self.repo.mission(mission_id))

    def view(self, actor: Actor, mission_id: str) -> MissionView:
        return self._view(self.get(actor, mission_id))

    def list_for(self, actor: Actor) -> list[MissionView]:
        if actor.role == "user":
            records = self.repo.missions_of_owner(actor.id)
        else:
            records = [
                r for r in self.repo.missions_of_pilot(actor.id) if r.state is not MissionState.DECLINED
            ]
        return [self._view(r) for r in records]

    def calc_reply(self, actor: Actor, mission_id: str) -> CalcReply:
        self.get(actor, mission_id)
        text = self.repo.calc_result(mission_id)
        if text is None:
            raise NotFoundError("flight plan for mission", f"{mission_id} (generate it first)")
        return CalcReply.model_validate_json(text)

    def text(self, actor: Actor, mission_id: str) -> str:
        record = self.get(actor, mission_id)
        text = self.repo.calc_result(mission_id)
        return mission_text(record, CalcReply.model_validate_json(text) if text else None)

    def audit(self, actor: Actor, mission_id: str) -> list[AuditEntry]:
        record = self.get(actor, mission_id)
        if actor.role != "user" or record.owner_id != actor.id:
            raise ForbiddenError("the audit trail is for the mission's owner")
        return self.repo.audit(mission_id)

    def pilots(self, actor: Actor) -> list[dict[str, str]]:
        """The pilots a mission can be approved for."""
        require_role(actor, "user", "listing pilots")
        return [{"id": p.id, "display_name": p.display_name} for p in self.repo.actors("pilot")]

    # -- author use cases

    def create(self, actor: Actor, spec: MissionSpec) -> MissionRecord:
        require_role(actor, "user", "defining a mission")
        mission_id = f"m-{secrets.token_hex(6)}"
        record = self.repo.create_mission(mission_id, actor.id, spec.model_dump_json(), action="create")
        self._announce(record, None, actor)
        return record

    def modify(
        self, actor: Actor, mission_id: str, spec: MissionSpec, expected_version: int
    ) -> MissionRecord:
        record = self._for_action(actor, mission_id, "modify")
        withdrawal = self._withdrawal(record, "mission_modified", "the mission was modified and withdrawn")
        updated = self.repo.update_mission(
            mission_id,
            expected_version=expected_version,
            actor_id=actor.id,
            action="modify",
            state=MissionState.DRAFT,
            spec_json=spec.model_dump_json(),
            pilot_id=None,
            calc_json=None,
            outbox=withdrawal,
        )
        self._announce(updated, record.state, actor)
        self._deliver()
        return updated

    def clone(self, actor: Actor, mission_id: str) -> MissionRecord:
        source = self.get(actor, mission_id)
        require_role(actor, "user", "cloning a mission")
        record = self.repo.create_mission(
            f"m-{secrets.token_hex(6)}",
            actor.id,
            source.spec_json,
            action="clone",
            detail=f"cloned from {source.id}",
        )
        self._announce(record, None, actor)
        return record

    def generate(self, actor: Actor, mission_id: str, expected_version: int | None = None) -> MissionRecord:
        record = self._for_action(actor, mission_id, "generate")
        version = self._version(record, expected_version)
        # the products carry the repository's id, so plans, uploads, recordings and states all agree
        spec = MissionSpec.model_validate_json(record.spec_json).model_copy(update={"id": mission_id})
        request = CalcRequest(request_id=f"{mission_id}.v{version}", mission=spec, options=CalcOptions())
        reply = self._calculator.calculate(request)
        updated = self.repo.update_mission(
            mission_id,
            expected_version=version,
            actor_id=actor.id,
            action="generate",
            state=MissionState.CALCULATED,
            calc_json=reply.model_dump_json(),
            detail=f"{len(reply.flight_plan.waypoints)} waypoints",
        )
        self._announce(updated, record.state, actor)
        return updated

    def approve(
        self,
        actor: Actor,
        mission_id: str,
        pilot_id: str,
        *,
        scheduled_date: str | None = None,
        expected_version: int | None = None,
    ) -> MissionRecord:
        record = self._for_action(actor, mission_id, "approve")
        version = self._version(record, expected_version)
        pilot = self.repo.actor(pilot_id)
        if pilot is None or pilot.role != "pilot":
            raise InputError(f"pilot_id: no pilot {pilot_id}")
        date = scheduled_date or dt.date.fromtimestamp(self._clock()).isoformat()
        try:
            dt.date.fromisoformat(date)
        except ValueError:
            raise InputError(f"scheduled_date: {date!r} is not an ISO 8601 date (YYYY-MM-DD)") from None
        reply_text = self.repo.calc_result(mission_id)
        if reply_text is None:
            raise InputError(f"mission {mission_id} has no flight plan: generate it first")
        spec = MissionSpec.model_validate_json(record.spec_json)
        reply = CalcReply.model_validate_json(reply_text)
        notification = PilotNotification(
            notification_id=f"n-{secrets.token_hex(8)}",
            pilot_id=pilot_id,
            mission_id=mission_id,
            kind="mission_approved",
            text=f"New mission {spec.id} for {date}: please accept or decline it",
            facts=MissionFacts(
                title=spec.id,
                description=spec.description[:500],
                takeoff_latitude_deg=spec.takeoff.latitude_deg,
                takeoff_longitude_deg=spec.takeoff.longitude_deg,
                scheduled_date=date,
                estimated_duration_s=estimated_duration_s(spec, reply),
                flights=_flights(reply),
                vehicle_id=spec.vehicle.id,
                vehicle_model=spec.vehicle.model,
            ),
            created_unix_s=self._clock(),
        )
        # APPROVED and the pilot's notification are one transaction; the notification is delivered from
        # the outbox afterwards (now, or retried until the notifications service has it). A conflicting
        # writer aborts both: no pilot hears of an approval that did not happen.
        updated = self.repo.update_mission(
            mission_id,
            expected_version=version,
            actor_id=actor.id,
            action="approve",
            state=MissionState.APPROVED,
            pilot_id=pilot_id,
            scheduled_date=date,
            detail=f"pilot {pilot_id}, notification {notification.notification_id}",
            outbox=(notification,),
        )
        self._announce(updated, record.state, actor)
        self._deliver()
        return updated

    def cancel(self, actor: Actor, mission_id: str, expected_version: int | None = None) -> MissionRecord:
        record = self._for_action(actor, mission_id, "cancel")
        updated = self.repo.update_mission(
            mission_id,
            expected_version=self._version(record, expected_version),
            actor_id=actor.id,
            action="cancel",
            state=MissionState.CANCELLED,
            outbox=self._withdrawal(record, "mission_cancelled", "the mission was cancelled"),
        )
        self._announce(updated, record.state, actor)
        self._deliver()
        return updated

    # -- pilot use cases

    def accept(self, actor: Actor, mission_id: str, expected_version: int | None = None) -> MissionRecord:
        return self._pilot_step(actor, mission_id, "accept", expected_version)

    def decline(self, actor: Actor, mission_id: str, expected_version: int | None = None) -> MissionRecord:
        return self._pilot_step(actor, mission_id, "decline", expected_version)

    def start_flight(
        self, actor: Actor, mission_id: str, expected_version: int | None = None
    ) -> MissionRecord:
        """The pilot's explicit start: with a launcher, upload and start the flight first; FLYING only
        once the vehicle has the verified mission and runs it (otherwise nothing changes)."""
        if self._launcher is None:
            return self._pilot_step(actor, mission_id, "start_flight", expected_version)
        record = self._for_action(actor, mission_id, "start_flight")
        version = self._version(record, expected_version)
        text = self.repo.calc_result(mission_id)
        if text is None:
            raise NotFoundError("flight plan for mission", f"{mission_id} (generate it first)")
        spec = MissionSpec.model_validate(record.spec).model_copy(update={"id": mission_id})
        detail = self._launcher.launch(spec, CalcReply.model_validate_json(text), requested_by=actor.id)
        updated = self.repo.update_mission(
            mission_id,
            expected_version=version,
            actor_id=actor.id,
            action="start_flight",
            state=ACTIONS["start_flight"][0],
            detail=detail,
        )
        self._announce(updated, record.state, actor)
        return updated

    def end(self, actor: Actor, mission_id: str, expected_version: int | None = None) -> MissionRecord:
        return self._pilot_step(actor, mission_id, "end", expected_version)

    def inbox(self, actor: Actor) -> PendingNotifications:
        require_role(actor, "pilot", "reading a pilot inbox")
        return self._notifier.pending(actor.id)

    def acknowledge(self, actor: Actor, notification_id: str) -> None:
        """Acknowledge one of the pilot's own pending notifications; any other is not found for them
        (another pilot's, one acknowledged already, or none)."""
        require_role(actor, "pilot", "acknowledging a notification")
        pending = {n.notification_id for n in self._notifier.pending(actor.id).notifications}
        if notification_id not in pending:
            raise NotFoundError(f"pending notification of pilot {actor.id}:", notification_id)
        self._notifier.ack(actor.id, notification_id)

    # -- helpers

    def _pilot_step(
        self, actor: Actor, mission_id: str, action: str, expected_version: int | None
    ) -> MissionRecord:
        record = self._for_action(actor, mission_id, action)
        updated = self.repo.update_mission(
            mission_id,
            expected_version=self._version(record, expected_version),
            actor_id=actor.id,
            action=action,
            state=ACTIONS[action][0],
        )
        self._announce(updated, record.state, actor)
        return updated

    def _for_action(self, actor: Actor, mission_id: str, action: str) -> MissionRecord:
        """The mission if ``actor`` may perform ``action`` on it now; the lifecycle decides the rest."""
        record = self.get(actor, mission_id)
        target, role, _starts = ACTIONS[action]
        require_role(actor, role, action.replace("_", " "))
        check_transition(mission_id, record.state, target)
        return record

    @staticmethod
    def _version(record: MissionRecord, expected: int | None) -> int:
        if expected is not None and expected != record.version:
            raise VersionConflict(record.id, expected, record.version)
        return record.version if expected is None else expected

    def _view(self, record: MissionRecord) -> MissionView:
        pending = self.outbox.pending(record.id)
        failed = tuple(self.outbox.failed(record.id))
        text = self.repo.calc_result(record.id)
        if text is None:
            return MissionView(record, False, None, None, pending, failed)
        reply = CalcReply.model_validate_json(text)
        try:
            spec = MissionSpec.model_validate_json(record.spec_json)
        except ValidationError:  # stored by an older schema; show what we can
            return MissionView(record, True, None, _flights(reply), pending, failed)
        return MissionView(record, True, estimated_duration_s(spec, reply), _flights(reply), pending, failed)

    def _announce(self, record: MissionRecord, previous: MissionState | None, actor: Actor) -> None:
        if self._events is None:
            return
        try:
            self._events(
                MissionStateChanged(
                    mission_id=record.id,
                    from_state=previous.value if previous else None,
                    to_state=record.state.value,
                    version=record.version,
                    actor_id=actor.id,
                    pilot_id=record.pilot_id,
                    at_unix_s=record.updated_unix_s,
                )
            )
        except Exception:  # the change is stored; a lost announcement must not undo it
            _log.exception("could not announce a mission state change", extra={"mission": record.id})

    def _withdrawal(self, record: MissionRecord, kind: str, text: str) -> tuple[PilotNotification, ...]:
        """The notification telling the assigned pilot that an approval no longer holds (none if no pilot
        was told of one); committed with the change that withdraws it."""
        if not record.pilot_id or record.state not in (MissionState.APPROVED, MissionState.ACCEPTED):
            return ()
        return (
            PilotNotification(
                notification_id=f"n-{secrets.token_hex(8)}",
                pilot_id=record.pilot_id,
                mission_id=record.id,
                kind=kind,
                text=f"Mission {record.id}: {text}",
                created_unix_s=self._clock(),
            ),
        )

    def _deliver(self) -> None:
        """Deliver what the last change queued; whatever cannot go now stays queued for the retries."""
        try:
            self.outbox.deliver()
        except Exception:  # the change is stored and its notification queued; a retry delivers it
            _log.exception("delivering pilot notifications failed; they stay queued")
