"""One live MAVLink 2 link to a vehicle (pymavlink over UDP): a reader thread, waiters, raw-frame taps.

The ground side listens (``udpin:127.0.0.1:14541``) and answers whoever sends, as QGroundControl and
MAVSDK do with PX4 SITL. A GCS heartbeat goes out at 1 Hz so the vehicle sees its link alive.
"""

from __future__ import annotations

import logging
import queue
import socket
import threading
import time
from collections.abc import Callable, Iterable
from typing import Any

from pymavlink import mavutil

from shared.errors import BusError

__all__ = ["FrameTap", "LinkError", "VehicleLink"]

_log = logging.getLogger(__name__)

FrameTap = Callable[[bytes, str], None]
"""Called with each raw frame and ``"rx"`` or ``"tx"`` (for the flight recording)."""


class LinkError(BusError):
    """The MAVLink link failed: cannot open, vehicle silent, command or transfer refused."""


class _Waiter:
    def __init__(self, types: set[str], predicate: Callable[[Any], bool] | None) -> None:
        self.types = types
        self.predicate = predicate
        self.queue: queue.Queue[Any] = queue.Queue()


class VehicleLink:
    """A MAVLink connection to one vehicle. Thread-safe; use as a context manager."""

    def __init__(self, url: str, *, source_system: int = 255, source_component: int = 190) -> None:
        self.url = url
        try:
            self._conn = mavutil.mavlink_connection(url, source_system=source_system,
                                                    source_component=source_component, dialect="common")
        except Exception as exc:
            raise LinkError(f"cannot open MAVLink connection {url}: {exc}") from None
        self._conn.mav.set_send_callback(self._on_send)
        self._enlarge_receive_buffer()
        self._lock = threading.Lock()
        self._waiters: list[_Waiter] = []
        self._listeners: list[Callable[[Any], None]] = []
        self._taps: list[FrameTap] = []
        self._closed = threading.Event()
        self.target_system = 0
        self.target_component = 1
        self.last_heartbeat_monotonic: float | None = None
        self.frames_rx = 0
        self.bad_frames = 0
        self._reader = threading.Thread(target=self._read_loop, name=f"mavlink-rx {url}", daemon=True)
        self._heartbeat = threading.Thread(target=self._heartbeat_loop, name=f"mavlink-hb {url}", daemon=True)
        self._reader.start()
        self._heartbeat.start()

    def _enlarge_receive_buffer(self, size: int = 8 * 1024 * 1024) -> None:
        """A vehicle streams hundreds of datagrams per second (thousands under a speed factor): give the
        socket room for bursts while this process is busy, so the kernel does not drop them."""
        sock = getattr(self._conn, "port", None)
        if not isinstance(sock, socket.socket):
            return
        for option in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
            if option is None:
                continue
            try:
                sock.setsockopt(socket.SOL_SOCKET, option, size)
                return
            except OSError:
                continue

    def __enter__(self) -> VehicleLink:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def mav(self) -> Any:
        """The pymavlink encoder (``link.mav.<message>_encode``)."""
        return self._conn.mav

    def add_tap(self, tap: FrameTap) -> None:
        with self._lock:
            self._taps.append(tap)

    def remove_tap(self, tap: FrameTap) -> None:
        with self._lock:
            if tap in self._taps:
                self._taps.remove(tap)

    def add_listener(self, listener: Callable[[Any], None]) -> None:
        """Called on the reader thread with every decoded message from the vehicle."""
        with self._lock:
            self._listeners.append(listener)

    def heartbeat_age_s(self) -> float | None:
        if self.last_heartbeat_monotonic is None:
            return None
        return time.monotonic() - self.last_heartbeat_monotonic

    def send(self, message: Any) -> None:
        """Send one encoded message (e.g. ``link.mav.mission_count_encode(...)``)."""
        if self._closed.is_set():
            raise LinkError(f"link {self.url} is closed")
        with self._lock:
            self._conn.mav.send(message)

    def _on_send(self, message: Any) -> None:
        frame = bytes(message.get_msgbuf())
        for tap in list(self._taps):
            tap(frame, "tx")

    def expect(self, types: Iterable[str], predicate: Callable[[Any], bool] | None = None) -> _Waiter:
        """Register interest before sending a request (no race): then :meth:`wait` on the returned waiter."""
        waiter = _Waiter(set(types), predicate)
        with self._lock:
            self._waiters.append(waiter)
        return waiter

    def wait(self, waiter: _Waiter, timeout_s: float) -> Any | None:
        """The next message for ``waiter`` within ``timeout_s``, or None."""
        try:
            return waiter.queue.get(timeout=max(0.0, timeout_s))
        except queue.Empty:
            return None

    def release(self, waiter: _Waiter) -> None:
        with self._lock:
            if waiter in self._waiters:
                self._waiters.remove(waiter)

    def wait_for(self, types: Iterable[str], timeout_s: float,
                 predicate: Callable[[Any], bool] | None = None) -> Any | None:
        """Wait for a message of ``types`` matching ``predicate`` (registered from now on)."""
        waiter = self.expect(types, predicate)
        try:
            return self.wait(waiter, timeout_s)
        finally:
            self.release(waiter)

    def wait_heartbeat(self, timeout_s: float) -> None:
        """Block until the vehicle's autopilot heartbeat is seen; :class:`LinkError` after the deadline."""
        deadline = time.monotonic() + timeout_s
        while self.target_system == 0 and time.monotonic() < deadline:
            time.sleep(0.02)
        if self.target_system == 0:
            raise LinkError(f"no autopilot heartbeat on {self.url} within {timeout_s:g} s "
                            "(is the vehicle up?)")

    def _read_loop(self) -> None:
        while not self._closed.is_set():
            try:
                msg = self._conn.recv_match(blocking=True, timeout=0.1)
            except Exception as exc:  # malformed datagrams must not end the link
                self.bad_frames += 1
                _log.debug("bad MAVLink input on %s: %s", self.url, exc)
                continue
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "BAD_DATA":
                self.bad_frames += 1
                continue
            self.frames_rx += 1
            frame = bytes(msg.get_msgbuf())
            with self._lock:
                taps = list(self._taps)
                listeners = list(self._listeners)
                waiters = [w for w in self._waiters if kind in w.types]
            for tap in taps:
                tap(frame, "rx")
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1 and msg.autopilot != 8:
                self.last_heartbeat_monotonic = time.monotonic()
                if self.target_system == 0:
                    self.target_system = msg.get_srcSystem()
                    self.target_component = msg.get_srcComponent()
            for listener in listeners:
                try:
                    listener(msg)
                except Exception:
                    _log.exception("MAVLink listener failed on %s", kind)
            for waiter in waiters:
                if waiter.predicate is None or waiter.predicate(msg):
                    waiter.queue.put(msg)

    def _heartbeat_loop(self) -> None:
        while not self._closed.wait(1.0):
            try:
                self.send(self.mav.heartbeat_encode(6, 8, 0, 0, 4))  # MAV_TYPE_GCS, MAV_AUTOPILOT_INVALID
            except Exception as exc:
                _log.debug("heartbeat not sent on %s: %s", self.url, exc)

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        self._reader.join(2)
        self._heartbeat.join(2)
        self._conn.close()
