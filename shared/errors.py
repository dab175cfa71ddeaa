"""The one error tree of MDS.

Every error MDS raises on purpose derives from :class:`MdsError`; each child also subclasses the
builtin it refines, so callers that only know the builtin still catch it::

    MdsError (Exception)
    ├── ConfigError (ValueError)            a setting or a configuration file is wrong
    ├── InputError (ValueError)             user input (mission file, CLI argument) is invalid
    ├── MessageError (ValueError)           a payload does not decode into its message model
    ├── BusError (RuntimeError)             the bus layer failed
    │   ├── NoResponderError (LookupError)  nobody serves the key of a request
    │   ├── RequestTimeout (TimeoutError)   a responder exists but did not answer in time
    │   └── RemoteError                     the responder answered with an error
    ├── ProcessError (RuntimeError)         a supervised process could not be started or stopped
    └── DeadlineError (TimeoutError)        a wait ran past its deadline

Messages are built in the constructors, so ``str(error)`` is always a complete sentence that names
what was expected, the limit and what was last seen.
"""

from __future__ import annotations

__all__ = [
    "BusError",
    "ConfigError",
    "DeadlineError",
    "InputError",
    "MdsError",
    "MessageError",
    "NoResponderError",
    "ProcessError",
    "RemoteError",
    "RequestTimeout",
]


class MdsError(Exception):
    """Base of every error raised on purpose by MDS."""


class ConfigError(MdsError, ValueError):
    """A setting or a configuration file is invalid."""


class InputError(MdsError, ValueError):
    """User input (a mission file, a CLI argument) is invalid."""


class MessageError(MdsError, ValueError):
    """A payload does not decode into the message model expected on its key."""

    def __init__(self, key_expr: str, schema: str, detail: str) -> None:
        self.key_expr = key_expr
        self.schema = schema
        self.detail = detail
        super().__init__(f"invalid {schema} payload on {key_expr}: {detail}")


class BusError(MdsError, RuntimeError):
    """The bus layer failed."""


class NoResponderError(BusError, LookupError):
    """A request found no queryable serving its key."""

    def __init__(self, key_expr: str) -> None:
        self.key_expr = key_expr
        super().__init__(f"no service answers on {key_expr} (is it running? see `mds status`)")


class RequestTimeout(BusError, TimeoutError):
    """A responder exists but gave no reply before the deadline."""

    def __init__(self, key_expr: str, timeout_s: float) -> None:
        self.key_expr = key_expr
        self.timeout_s = timeout_s
        super().__init__(f"no reply on {key_expr} within {timeout_s:g} s")


class RemoteError(BusError):
    """The responder answered the request with an error."""

    def __init__(self, key_expr: str, detail: str) -> None:
        self.key_expr = key_expr
        self.detail = detail
        super().__init__(f"request on {key_expr} failed: {detail}")


class ProcessError(MdsError, RuntimeError):
    """A supervised process could not be started, found or stopped."""


class DeadlineError(MdsError, TimeoutError):
    """A wait ran past its deadline; the message says what was expected and what was last seen."""

    def __init__(self, what: str, timeout_s: float, last_seen: str | None = None) -> None:
        self.what = what
        self.timeout_s = timeout_s
        self.last_seen = last_seen
        tail = f" (last seen: {last_seen})" if last_seen is not None else ""
        super().__init__(f"{what} within {timeout_s:g} s{tail}")
