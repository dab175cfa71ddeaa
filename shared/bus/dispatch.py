"""A bounded queue drained by one worker thread: how samples leave zenoh's callback threads.

Zenoh runs callbacks on its own threads; blocking or publishing there can stall the session. Every
callback therefore only offers the sample to a :class:`Dispatcher`, whose worker thread does the
decoding and calls the handler. One dispatcher per subscription keeps each stream in order.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
from collections.abc import Callable
from typing import Any, Generic, TypeVar

from shared.errors import MessageError

__all__ = ["Dispatcher", "Sample", "delivery"]

T = TypeVar("T")

_log = logging.getLogger(__name__)
_STOP = object()

Sample = tuple[str, bytes, str]
"""A received sample as the callbacks hand it over: (key expression, payload, encoding)."""


def delivery(
    stats: Any, decoder: Callable[[bytes, str, str], Any], handler: Callable[[str, Any], None], schema: str
) -> Callable[[Sample], None]:
    """What a subscription's worker does with each sample, on every bus: decode it; an invalid payload
    is logged with its key, counted and dropped; a handler that raises is logged and counted."""

    def process(item: Sample) -> None:
        key_expr, payload, encoding = item
        try:
            message = decoder(payload, encoding, key_expr)
        except MessageError as exc:
            stats.count("invalid", key_expr)
            _log.warning("dropped invalid payload", extra={"key": key_expr, "error": str(exc)})
            return
        stats.count("received")
        try:
            handler(key_expr, message)
        except Exception:
            stats.count("handler_errors")
            _log.exception("handler failed", extra={"key": key_expr, "schema": schema})

    return process


class Dispatcher(Generic[T]):
    """Run ``process(item)`` for every offered item on a dedicated daemon thread, in order; with
    ``workers`` > 1, on that many threads, up to ``workers`` items at once (in no set order: for
    requests that do not depend on each other)."""

    def __init__(self, name: str, depth: int, process: Callable[[T], None], *, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"a dispatcher needs at least one worker, not {workers}")
        self._queue: queue.Queue[object] = queue.Queue(maxsize=depth)
        self._process = process
        self._closed = threading.Event()
        self._threads = [threading.Thread(target=self._run, name=name if workers == 1 else f"{name} #{k}",
                                          daemon=True) for k in range(workers)]
        for thread in self._threads:
            thread.start()

    def offer(self, item: T) -> bool:
        """Queue ``item`` without blocking; False when the queue is full or the dispatcher closed."""
        if self._closed.is_set():
            return False
        try:
            self._queue.put_nowait(item)
        except queue.Full:
            return False
        return True

    def close(self, timeout_s: float = 2.0) -> None:
        """Stop after the item being processed; items still queued are discarded."""
        if self._closed.is_set():
            return
        self._closed.set()
        while True:  # make room for the stop marker even when the queue is full
            try:
                self._queue.put_nowait(_STOP)
                break
            except queue.Full:
                with contextlib.suppress(queue.Empty):
                    self._queue.get_nowait()
        for thread in self._threads:
            if threading.current_thread() is not thread:
                thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP or self._closed.is_set():
                with contextlib.suppress(queue.Full):
                    self._queue.put_nowait(_STOP)  # for the other workers
                return
            try:
                self._process(item)  # type: ignore[arg-type]
            except Exception:  # the process function handles its own errors; this is the last guard
                _log.exception("dispatcher %s: unhandled error", threading.current_thread().name)
