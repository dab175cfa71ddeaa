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
from typing import Generic, TypeVar

__all__ = ["Dispatcher"]

T = TypeVar("T")

_log = logging.getLogger(__name__)
_STOP = object()


class Dispatcher(Generic[T]):
    """Run ``process(item)`` for every offered item on a dedicated daemon thread, in order."""

    def __init__(self, name: str, depth: int, process: Callable[[T], None]) -> None:
        self._queue: queue.Queue[object] = queue.Queue(maxsize=depth)
        self._process = process
        self._closed = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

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
        if threading.current_thread() is not self._thread:
            self._thread.join(timeout_s)

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _STOP or self._closed.is_set():
                return
            try:
                self._process(item)  # type: ignore[arg-type]
            except Exception:  # the process function handles its own errors; this is the last guard
                _log.exception("dispatcher %s: unhandled error", self._thread.name)
