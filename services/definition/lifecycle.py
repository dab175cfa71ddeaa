"""Mission lifecycle: the states, the allowed transitions and who may trigger each.

::

      modify                  approve (user: pilot            accept        start         end
      (user)   generate      assigned and notified)          (pilot)       (pilot)       (pilot)
    DRAFT ----------> CALCULATED ----------> APPROVED ----------> ACCEPTED ----> FLYING ----> END
      ^                 (user)                  |    ^
      |                                 decline |    | approve again
      |                                 (pilot) v    | (user, another pilot)
      |                                        DECLINED
      |
      +--- modify (user) from DRAFT, CALCULATED, APPROVED, ACCEPTED, DECLINED (clears the pilot)

    DRAFT, CALCULATED, APPROVED, ACCEPTED, DECLINED --cancel (user)--> CANCELLED

END and CANCELLED are final. An invalid transition raises :class:`TransitionError` and changes nothing.

"Notified" means the pilot's notification is committed with the APPROVED state in one transaction and
then delivered from the outbox until the notifications service has it (:mod:`services.definition.outbox`);
modify and cancel of an APPROVED or ACCEPTED mission commit the pilot's withdrawal notice the same way.
"""

from __future__ import annotations

from enum import StrEnum

from services.definition.errors import TransitionError

__all__ = ["ACTIONS", "TRANSITIONS", "MissionState", "allowed_targets", "check_transition"]


class MissionState(StrEnum):
    """The state of a mission record."""

    DRAFT = "DRAFT"
    CALCULATED = "CALCULATED"
    APPROVED = "APPROVED"
    ACCEPTED = "ACCEPTED"
    DECLINED = "DECLINED"
    FLYING = "FLYING"
    END = "END"
    CANCELLED = "CANCELLED"


S = MissionState
_BEFORE_FLYING = (S.DRAFT, S.CALCULATED, S.APPROVED, S.ACCEPTED, S.DECLINED)

TRANSITIONS: dict[MissionState, tuple[MissionState, ...]] = {
    S.DRAFT: (S.DRAFT, S.CALCULATED, S.CANCELLED),
    S.CALCULATED: (S.DRAFT, S.APPROVED, S.CANCELLED),
    S.APPROVED: (S.DRAFT, S.ACCEPTED, S.DECLINED, S.CANCELLED),
    S.ACCEPTED: (S.DRAFT, S.FLYING, S.CANCELLED),
    S.DECLINED: (S.DRAFT, S.APPROVED, S.CANCELLED),
    S.FLYING: (S.END,),
    S.END: (),
    S.CANCELLED: (),
}
"""Target states allowed from each state."""

ACTIONS: dict[str, tuple[MissionState, str, tuple[MissionState, ...]]] = {
    "modify": (S.DRAFT, "user", _BEFORE_FLYING),
    "generate": (S.CALCULATED, "user", (S.DRAFT,)),
    "approve": (S.APPROVED, "user", (S.CALCULATED, S.DECLINED)),
    "cancel": (S.CANCELLED, "user", _BEFORE_FLYING),
    "accept": (S.ACCEPTED, "pilot", (S.APPROVED,)),
    "decline": (S.DECLINED, "pilot", (S.APPROVED,)),
    "start_flight": (S.FLYING, "pilot", (S.ACCEPTED,)),
    "end": (S.END, "pilot", (S.FLYING,)),
}
"""Each use-case action: its target state, the role that may perform it, the states it starts from."""


def allowed_targets(current: MissionState) -> tuple[MissionState, ...]:
    return TRANSITIONS[current]


def check_transition(mission_id: str, current: MissionState, target: MissionState) -> None:
    """Raise :class:`TransitionError` unless ``current -> target`` is an edge of the lifecycle."""
    if target not in TRANSITIONS[current]:
        raise TransitionError(
            mission_id, current.value, target.value, tuple(s.value for s in TRANSITIONS[current])
        )
