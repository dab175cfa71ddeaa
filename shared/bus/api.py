"""The surface every bus implementation offers: the zenoh bus and the in-memory fake alike."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Protocol, TypeVar

from shared.bus.keys import Key
from shared.messages.base import MdsMessage
from shared.messages.system import BusCounters

__all__ = ["Bus", "BusStats", "Handle", "Handler", "Server"]

M = TypeVar("M", bound=MdsMessage)
R = TypeVar("R", bound=MdsMessage)

Handler = Callable[[str, M], None]
"""Called with the concrete key expression and the validated message, on the subscription's own thread."""

Server = Callable[[M], MdsMessage]
"""Turns a validated request into its reply; an exception becomes an error reply naming it."""


class Handle(Protocol):
    """Something declared on the bus (subscription, queryable, liveliness token); ``close`` undeclares it."""

    def close(self) -> None: ...


class BusStats:
    """Thread-safe counters of one bus instance."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self.published = 0
        self.received = 0
        self.invalid = 0
        self.dropped = 0
        self.handler_errors = 0
        self.requests_served = 0
        self.invalid_by_key: dict[str, int] = {}

    def count(self, field: str, key_expr: str | None = None) -> None:
        with self._lock:
            setattr(self, field, getattr(self, field) + 1)
            if field == "invalid" and key_expr is not None:
                self.invalid_by_key[key_expr] = self.invalid_by_key.get(key_expr, 0) + 1

    def snapshot(self) -> BusCounters:
        with self._lock:
            return BusCounters(
                published=self.published,
                received=self.received,
                invalid=self.invalid,
                dropped=self.dropped,
                handler_errors=self.handler_errors,
                requests_served=self.requests_served,
            )


class Bus(Protocol):
    """Typed publish/subscribe, request/reply and liveliness over key expressions of :mod:`keys`."""

    stats: BusStats

    def publish(self, key: Key, message: MdsMessage) -> None:
        """Send ``message`` on a concrete key with the key's delivery class."""
        ...

    def subscribe(self, key: Key, model: type[M], handler: Handler[M]) -> Handle:
        """Deliver every valid ``model`` message on ``key`` (a pattern is allowed) to ``handler``.

        Invalid payloads are logged with their key and the validation error, counted and dropped.
        """
        ...

    def subscribe_any(self, key: Key, handler: Handler[MdsMessage]) -> Handle:
        """Deliver every valid MDS message on ``key``, whatever its type (decoded by its schema id)."""
        ...

    def request(
        self, key: Key, message: MdsMessage, reply_model: type[R], *, timeout_s: float | None = None
    ) -> R:
        """Send a request and return the first valid reply.

        Raises :class:`~shared.errors.NoResponderError` when nothing serves the key,
        :class:`~shared.errors.RequestTimeout` when the responder is silent past the deadline and
        :class:`~shared.errors.RemoteError` when it answers with an error.
        """
        ...

    def serve(self, key: Key, request_model: type[M], server: Server[M], *, concurrency: int = 1) -> Handle:
        """Answer requests on ``key`` with ``server``; invalid requests get an error reply. Up to
        ``concurrency`` requests are served at once (each on a thread of its own; default one at a time)."""
        ...

    def announce(self, key: Key) -> Handle:
        """Declare a liveliness token (presence) that vanishes when closed or when the process dies."""
        ...

    def alive(self, pattern: Key, *, timeout_s: float = 1.0) -> list[str]:
        """Key expressions of the liveliness tokens currently matching ``pattern``, sorted."""
        ...

    def close(self) -> None:
        """Undeclare everything and release the session. Idempotent."""
        ...
