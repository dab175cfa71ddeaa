"""Access control: bearer tokens for users and pilots, and who may see or change which mission.

Tokens are 256-bit random strings (:func:`secrets.token_urlsafe`) shown once at creation; only their
SHA-256 is stored (a salt adds nothing to a random token of this size). Visibility rules:

* a user (mission author) sees and changes only the missions they own;
* a pilot sees only missions assigned to them, never a DECLINED one, and changes them only through the
  pilot actions of :data:`services.definition.lifecycle.ACTIONS`.

A mission the actor may not see is reported as not found (404), so ids of others' missions do not leak.
"""

from __future__ import annotations

import hashlib
import hmac
import secrets
from dataclasses import dataclass

from services.definition.errors import AuthError, ForbiddenError, NotFoundError
from services.definition.lifecycle import MissionState
from services.definition.repository import MissionRecord, MissionRepository
from shared.bus.keys import validate_id
from shared.errors import InputError

__all__ = [
    "ROLES",
    "Actor",
    "authenticate",
    "can_see",
    "create_actor",
    "hash_token",
    "require_role",
    "visible",
]

ROLES = ("user", "pilot")


@dataclass(frozen=True, slots=True)
class Actor:
    """An authenticated caller."""

    id: str
    role: str
    display_name: str


def hash_token(token: str) -> str:
    return hashlib.sha256(token.encode()).hexdigest()


def create_actor(repo: MissionRepository, actor_id: str, role: str, display_name: str = "") -> str:
    """Add a user or pilot and return their new token (it is not stored, only its hash)."""
    validate_id(actor_id, "actor id")
    if role not in ROLES:
        raise InputError(f"invalid role {role!r}: use one of {', '.join(ROLES)}")
    token = secrets.token_urlsafe(32)
    repo.add_actor(actor_id, role, display_name or actor_id, hash_token(token))
    return token


def authenticate(repo: MissionRepository, authorization: str | None) -> Actor:
    """The actor of an ``Authorization: Bearer <token>`` header value, else :class:`AuthError`."""
    if not authorization:
        raise AuthError("authentication required: send 'Authorization: Bearer <token>'")
    scheme, _, token = authorization.partition(" ")
    if scheme.lower() != "bearer" or not token.strip() or len(token) > 512:
        raise AuthError("authentication required: send 'Authorization: Bearer <token>'")
    digest = hash_token(token.strip())
    record = repo.actor_by_token_hash(digest)
    # the lookup is by an exact hash; compare_digest keeps the final check constant-time anyway
    if record is None or not hmac.compare_digest(digest, hash_token(token.strip())):
        raise AuthError("invalid token")
    return Actor(record.id, record.role, record.display_name)


def can_see(actor: Actor, mission: MissionRecord) -> bool:
    if actor.role == "user":
        return mission.owner_id == actor.id
    if actor.role == "pilot":
        return mission.pilot_id == actor.id and mission.state is not MissionState.DECLINED
    return False


def visible(actor: Actor, mission: MissionRecord) -> MissionRecord:
    """Return ``mission`` if ``actor`` may see it, else raise :class:`NotFoundError`."""
    if not can_see(actor, mission):
        raise NotFoundError("mission", mission.id)
    return mission


def require_role(actor: Actor, role: str, action: str) -> None:
    if actor.role != role:
        raise ForbiddenError(f"{action} is for a {role}; you are signed in as a {actor.role}")
