"""An in-memory bus with the zenoh bus's surface, for unit tests of service adapters.

Messages still go through the codec (so validation behaves as on the real bus) and handlers still run
on their own threads; only the transport is a dictionary. Several adapters can share one instance.
"""

from __future__ import annotations

import concurrent.futures
import logging
import threading
from typing import Any, TypeVar

from shared.bus.api import BusStats, Handler, Server
from shared.bus.codec import decode, decode_any, encode
from shared.bus.dispatch import Dispatcher, Sample, delivery
from shared.bus.keys import Key
from shared.errors import BusError, MessageError, NoResponderError, RemoteError, RequestTimeout
from shared.messages.base import MdsMessage

__all__ = ["InMemoryBus", "key_matches"]

M = TypeVar("M", bound=MdsMessage)
R = TypeVar("R", bound=MdsMessage)

_log = logging.getLogger(__name__)


def key_matches(pattern: str, expr: str) -> bool:
    """Zenoh wildcard matching of a concrete key: ``*`` is one chunk, ``**`` any number of chunks."""

    def match(p: list[str], e: list[str]) -> bool:
        if not p:
            return not e
        if p[0] == "**":
            return any(match(p[1:], e[i:]) for i in range(len(e) + 1))
        return bool(e) and (p[0] == "*" or p[0] == e[0]) and match(p[1:], e[1:])

    return match(pattern.split("/"), expr.split("/"))


class _Handle:
    def __init__(self, close: object) -> None:
        self._close = close
        self._done = False

    def close(self) -> None:
        if not self._done:
            self._done = True
            self._close()  # type: ignore[operator]


class InMemoryBus:
    """:class:`~shared.bus.api.Bus` inside one process."""

    def __init__(self, *, queue_depth: int = 4096, request_timeout_s: float = 2.0) -> None:
        self._depth = queue_depth
        self._timeout_s = request_timeout_s
        self._lock = threading.Lock()
        self._subscribers: list[tuple[str, Dispatcher[Sample]]] = []
        self._servers: dict[
            str, Dispatcher[tuple[bytes, str, concurrent.futures.Future[tuple[bytes, str]]]]
        ] = {}
        self._tokens: list[str] = []
        self._closed = False
        self.stats = BusStats()

    def __enter__(self) -> InMemoryBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def publish(self, key: Key, message: MdsMessage) -> None:
        if key.is_pattern:
            raise ValueError(f"cannot publish on a pattern: {key.expr}")
        self._check_open()
        payload, encoding = encode(message)
        with self._lock:
            targets = [pump for pattern, pump in self._subscribers if key_matches(pattern, key.expr)]
        for pump in targets:
            if not pump.offer((key.expr, payload, encoding)):
                self.stats.count("dropped")
        self.stats.count("published")

    def inject(self, key_expr: str, payload: bytes, encoding: str) -> None:
        """Deliver raw bytes as if a remote process had published them (to test invalid payloads)."""
        with self._lock:
            targets = [pump for pattern, pump in self._subscribers if key_matches(pattern, key_expr)]
        for pump in targets:
            pump.offer((key_expr, payload, encoding))

    def subscribe(self, key: Key, model: type[M], handler: Handler[M]) -> _Handle:
        return self._subscribe(key, lambda p, e, k: decode(model, p, e, k), handler, model.SCHEMA)

    def subscribe_any(self, key: Key, handler: Handler[MdsMessage]) -> _Handle:
        """Like :meth:`subscribe`, for every registered message type (decoded by its schema id)."""
        return self._subscribe(key, decode_any, handler, "any")

    def _subscribe(self, key: Key, decoder: Any, handler: Any, schema: str) -> _Handle:
        self._check_open()

        pump: Dispatcher[Sample] = Dispatcher(
            f"sub {key.expr}", self._depth, delivery(self.stats, decoder, handler, schema)
        )
        entry = (key.expr, pump)
        with self._lock:
            self._subscribers.append(entry)

        def close() -> None:
            with self._lock:
                if entry in self._subscribers:
                    self._subscribers.remove(entry)
            pump.close()

        return _Handle(close)

    def request(
        self, key: Key, message: MdsMessage, reply_model: type[R], *, timeout_s: float | None = None
    ) -> R:
        self._check_open()
        timeout = timeout_s if timeout_s is not None else self._timeout_s
        payload, encoding = encode(message)
        with self._lock:
            matching = [pump for expr, pump in self._servers.items() if key_matches(key.expr, expr)]
        if not matching:
            raise NoResponderError(key.expr)
        future: concurrent.futures.Future[tuple[bytes, str]] = concurrent.futures.Future()
        if not matching[0].offer((payload, encoding, future)):
            raise RemoteError(key.expr, f"{key.expr} is overloaded, retry later")
        try:
            body, reply_encoding = future.result(timeout)
        except concurrent.futures.TimeoutError:
            raise RequestTimeout(key.expr, timeout) from None
        except RemoteError:
            raise
        return decode(reply_model, body, reply_encoding, key.expr)

    def serve(self, key: Key, request_model: type[M], server: Server[M], *, concurrency: int = 1) -> _Handle:
        if key.is_pattern:
            raise ValueError(f"serve needs a concrete key, not the pattern {key.expr}")
        self._check_open()

        def process(item: tuple[bytes, str, concurrent.futures.Future[tuple[bytes, str]]]) -> None:
            payload, encoding, future = item
            try:
                request = decode(request_model, payload, encoding, key.expr)
            except MessageError as exc:
                self.stats.count("invalid", key.expr)
                future.set_exception(RemoteError(key.expr, str(exc)))
                return
            try:
                future.set_result(encode(server(request)))
                self.stats.count("requests_served")
            except Exception as exc:
                self.stats.count("handler_errors")
                future.set_exception(RemoteError(key.expr, f"{type(exc).__name__}: {exc}"))

        pump: Dispatcher[tuple[bytes, str, concurrent.futures.Future[tuple[bytes, str]]]] = Dispatcher(
            f"serve {key.expr}", self._depth, process, workers=concurrency
        )
        with self._lock:
            if key.expr in self._servers:
                pump.close()
                raise BusError(f"{key.expr} is already served on this bus")
            self._servers[key.expr] = pump

        def close() -> None:
            with self._lock:
                self._servers.pop(key.expr, None)
            pump.close()

        return _Handle(close)

    def announce(self, key: Key) -> _Handle:
        if key.is_pattern:
            raise ValueError(f"a liveliness token needs a concrete key, not {key.expr}")
        with self._lock:
            self._tokens.append(key.expr)

        def close() -> None:
            with self._lock:
                self._tokens.remove(key.expr)

        return _Handle(close)

    def alive(self, pattern: Key, *, timeout_s: float = 1.0) -> list[str]:
        with self._lock:
            return sorted({t for t in self._tokens if key_matches(pattern.expr, t)})

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            pumps = [pump for _, pump in self._subscribers] + list(self._servers.values())
            self._subscribers.clear()
            self._servers.clear()
            self._tokens.clear()
        for pump in pumps:
            pump.close()

    def _check_open(self) -> None:
        if self._closed:
            raise BusError("the bus is closed")
