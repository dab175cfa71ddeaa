"""Mission lifecycle and pilot notification messages (definition and notifications services).

Times are Unix seconds (``_unix_s``). Mission states are the names of
:class:`services.definition.lifecycle.MissionState` (``DRAFT`` ... ``CANCELLED``).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from shared.messages.base import MdsMessage

__all__ = [
    "MISSION_STATES",
    "MissionFacts",
    "MissionStateChanged",
    "NotificationAck",
    "NotificationReceipt",
    "PendingNotifications",
    "PendingQuery",
    "PilotDirectory",
    "PilotEntry",
    "PilotNotification",
    "PilotRegistration",
    "PilotsQuery",
]

MissionStateName = Literal[
    "DRAFT", "CALCULATED", "APPROVED", "ACCEPTED", "DECLINED", "FLYING", "END", "CANCELLED"
]
MISSION_STATES: tuple[str, ...] = (
    "DRAFT",
    "CALCULATED",
    "APPROVED",
    "ACCEPTED",
    "DECLINED",
    "FLYING",
    "END",
    "CANCELLED",
)

_ID = r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$"


class MissionStateChanged(MdsMessage):
    """A mission changed state (published on ``keys.mission_state(mission_id)``)."""

    SCHEMA = "mds.MissionStateChanged/1"

    mission_id: str = Field(pattern=_ID)
    from_state: MissionStateName | None
    to_state: MissionStateName
    version: int = Field(ge=1, description="the mission record version after the change")
    actor_id: str
    pilot_id: str | None = None
    at_unix_s: float = Field(ge=0)


class MissionFacts(MdsMessage):
    """The key facts a pilot needs to decide: place, date, duration, number of flights, vehicle."""

    title: str
    description: str = ""
    takeoff_latitude_deg: float = Field(ge=-90, le=90)
    takeoff_longitude_deg: float = Field(ge=-180, le=180)
    scheduled_date: str = Field(description="ISO 8601 date of the operation")
    estimated_duration_s: float | None = Field(default=None, ge=0)
    flights: int = Field(default=1, ge=1)
    vehicle_id: str
    vehicle_model: str = ""


class PilotNotification(MdsMessage):
    """A notification for one pilot, kept by the notifications service until the pilot acknowledges it.

    Sent as a request on ``keys.notifications_send()``; delivered on ``keys.pilot_inbox(pilot_id)``.
    """

    SCHEMA = "mds.PilotNotification/1"

    notification_id: str = Field(pattern=_ID)
    pilot_id: str = Field(pattern=_ID)
    mission_id: str = Field(pattern=_ID)
    kind: Literal["mission_approved", "mission_cancelled", "mission_modified"]
    text: str = Field(max_length=2000)
    facts: MissionFacts | None = None
    created_unix_s: float = Field(ge=0)


class NotificationReceipt(MdsMessage):
    """The notifications service stored a notification (it stays pending until acknowledged)."""

    SCHEMA = "mds.NotificationReceipt/1"

    notification_id: str
    pilot_id: str
    pending: int = Field(ge=0, description="the pilot's unacknowledged notifications, this one included")


class NotificationAck(MdsMessage):
    """A pilot acknowledges a notification (published on ``keys.pilot_ack(pilot_id)``)."""

    SCHEMA = "mds.NotificationAck/1"

    notification_id: str = Field(pattern=_ID)
    pilot_id: str = Field(pattern=_ID)
    at_unix_s: float = Field(ge=0)


class PendingQuery(MdsMessage):
    """Ask for a pilot's unacknowledged notifications (request on ``keys.pilot_pending(pilot_id)``)."""

    SCHEMA = "mds.PendingQuery/1"

    pilot_id: str = Field(pattern=_ID)


class PendingNotifications(MdsMessage):
    """A pilot's unacknowledged notifications, oldest first."""

    SCHEMA = "mds.PendingNotifications/1"

    pilot_id: str
    notifications: tuple[PilotNotification, ...] = ()


class PilotRegistration(MdsMessage):
    """A pilot joins the registry (request on ``keys.notifications_register()``, answered by the
    :class:`PilotDirectory`); repeating it is harmless."""

    SCHEMA = "mds.PilotRegistration/1"

    pilot_id: str = Field(pattern=_ID)
    display_name: str = Field(default="", max_length=200)


class PilotEntry(MdsMessage):
    """One pilot of the registry."""

    pilot_id: str
    display_name: str = ""
    registered_unix_s: float = Field(ge=0)
    pending: int = Field(ge=0)


class PilotsQuery(MdsMessage):
    """Ask for the pilot registry (request on ``keys.notifications_pilots()``)."""

    SCHEMA = "mds.PilotsQuery/1"


class PilotDirectory(MdsMessage):
    """The pilot registry, sorted by pilot id."""

    SCHEMA = "mds.PilotDirectory/1"

    pilots: tuple[PilotEntry, ...] = ()
