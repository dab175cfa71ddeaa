"""Errors of the definition service, each mapped to one HTTP status by the web adapter::

MdsError
├── InputError (ValueError)
│   └── TransitionError            422  the lifecycle refuses the change; the state is unchanged
├── NotFoundError (LookupError)    404  no such mission, or not one the actor may see
├── ForbiddenError (PermissionError) 403  the actor may see the mission but not do this to it
├── AuthError (PermissionError)    401  no token, or a token nobody holds
├── VersionConflict (RuntimeError) 409  the mission changed since the version the caller read
└── UnavailableError (RuntimeError) 503  a service the use case needs (calculation, notifications) failed
    └── NotificationRefused            503  the notifications service answered, and refused the notification
"""

from __future__ import annotations

from shared.errors import InputError, MdsError

__all__ = [
    "AuthError",
    "ForbiddenError",
    "NotFoundError",
    "NotificationRefused",
    "TransitionError",
    "UnavailableError",
    "VersionConflict",
]


class TransitionError(InputError):
    """A lifecycle transition that is not allowed from the current state."""

    def __init__(self, mission_id: str, current: str, target: str, allowed: tuple[str, ...]) -> None:
        self.mission_id = mission_id
        self.current = current
        self.target = target
        options = ", ".join(allowed) if allowed else "none (final state)"
        super().__init__(
            f"mission {mission_id} cannot go from {current} to {target}; allowed from {current}: {options}"
        )


class NotFoundError(MdsError, LookupError):
    """The mission does not exist or is not visible to the actor (the two are not told apart)."""

    def __init__(self, what: str, ident: str) -> None:
        super().__init__(f"no {what} {ident}")


class ForbiddenError(MdsError, PermissionError):
    """The actor may not perform this action."""


class AuthError(MdsError, PermissionError):
    """Authentication failed."""


class VersionConflict(MdsError, RuntimeError):
    """Optimistic versioning: the caller's version is not the stored one."""

    def __init__(self, mission_id: str, expected: int, actual: int) -> None:
        self.expected = expected
        self.actual = actual
        super().__init__(
            f"mission {mission_id} is at version {actual}, not {expected}: "
            "reload it and apply the change again"
        )


class UnavailableError(MdsError, RuntimeError):
    """A service needed by the use case did not answer or failed."""


class NotificationRefused(UnavailableError):
    """The notifications service answered and refused a notification (it may refuse it every time)."""
