"""The vehicle's parameters, read over the MAVLink parameter protocol as QGroundControl reads them.

``PARAM_REQUEST_LIST`` makes the autopilot stream every parameter as ``PARAM_VALUE`` (name, value, type,
count, index). Datagrams get lost, so after a pause in the stream the indices still missing are asked
for one by one (``PARAM_REQUEST_READ`` by index), in rounds, until the table is whole or the time is up
(QGroundControl's ``ParameterManager`` does the same). Values arrive bytewise-encoded
(:mod:`shared.mavlink.parameters`).

A ``PARAM_VALUE`` the vehicle sends at any other time (a parameter changed by another ground station,
the answer to a ``PARAM_SET``) updates the table too, so it stays the vehicle's own.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from services.drone_interface.link import LinkError, VehicleLink
from shared.mavlink.parameters import decode_wire, param_id

__all__ = ["ParameterTable", "fetch_parameters", "read_parameters"]

_NO_INDEX = 65535
"""``param_index`` of a PARAM_VALUE that is not part of a list (PX4 sends it after a change)."""
_HASH_CHECK = "_HASH_CHECK"
"""PX4 ends a list with this pseudo-parameter, a hash of the table for ground-station caches: not a
parameter of the vehicle."""


class ParameterTable:
    """What is known of one component's parameters. Thread-safe."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._values: dict[str, float] = {}
        self._types: dict[str, int] = {}
        self._by_index: dict[int, str] = {}
        self.count: int | None = None
        self.read_unix_ns: int | None = None
        self.updates = 0

    def note(self, msg: Any) -> None:
        """Take one PARAM_VALUE (from the component this table is for)."""
        name = param_id(msg.param_id)
        if not name or name == _HASH_CHECK:
            return
        kind = int(msg.param_type)
        value = decode_wire(float(msg.param_value), kind)
        with self._cond:
            self._values[name] = value
            self._types[name] = kind
            index = int(msg.param_index)
            count = int(msg.param_count)
            if index != _NO_INDEX and 0 <= index < count:
                self._by_index[index] = name
                if count != self.count:
                    self.count = count
                    self._by_index = {i: n for i, n in self._by_index.items() if i < count}
            self.updates += 1
            self._cond.notify_all()

    def missing(self) -> list[int]:
        """Indices of the list not received yet (none known before the first PARAM_VALUE gives the count)."""
        with self._cond:
            if self.count is None:
                return []
            return [i for i in range(self.count) if i not in self._by_index]

    @property
    def complete(self) -> bool:
        with self._cond:
            return self.count is not None and len(self._by_index) >= self.count

    def values(self) -> dict[str, float]:
        with self._cond:
            return dict(self._values)

    def types(self) -> dict[str, int]:
        with self._cond:
            return dict(self._types)

    def get(self, name: str) -> float | None:
        with self._cond:
            return self._values.get(name)

    def wait_update(self, seen: int, timeout_s: float) -> int:
        """Wait until more than ``seen`` PARAM_VALUEs were taken (or ``timeout_s``); the new count."""
        with self._cond:
            self._cond.wait_for(lambda: self.updates > seen, timeout=max(0.0, timeout_s))
            return self.updates


def read_parameters(link: VehicleLink, table: ParameterTable, *, timeout_s: float = 60.0,
                    pause_s: float = 0.5, batch: int = 32) -> None:
    """Fill ``table`` with every parameter of the link's autopilot (its messages must reach
    :meth:`ParameterTable.note`); :class:`LinkError` saying how many are missing after ``timeout_s``.

    ``pause_s`` of silence ends the streamed list; then up to ``batch`` missing indices are asked for
    at a time, again after every pause, until none is missing.
    """
    deadline = time.monotonic() + timeout_s
    target, component = link.target_system, link.target_component
    seen = table.updates
    link.send(link.mav.param_request_list_encode(target, component))
    asked_list_again = False
    while True:
        now = time.monotonic()
        if table.complete:
            table.read_unix_ns = time.time_ns()
            return
        if now >= deadline:
            break
        updated = table.wait_update(seen, min(pause_s, deadline - now))
        if updated != seen:
            seen = updated
            continue
        missing = table.missing()
        if table.count is None:
            if asked_list_again:
                continue
            asked_list_again = True  # the request itself may be what got lost
            link.send(link.mav.param_request_list_encode(target, component))
            continue
        for index in missing[:batch]:
            link.send(link.mav.param_request_read_encode(target, component, b"", index))
    got = table.count - len(table.missing()) if table.count is not None else 0
    total = "an unknown number of" if table.count is None else f"{table.count}"
    raise LinkError(f"parameters of {link.url}: {got} of {total} received within {timeout_s:g} s")


def fetch_parameters(link_url: str, *, connect_timeout_s: float = 30.0,
                     timeout_s: float = 60.0) -> ParameterTable:
    """Open a link to the vehicle at ``link_url``, read its autopilot's parameters and close it (for
    scripts and benchmarks; the drone interface keeps its own table per vehicle)."""
    table = ParameterTable()
    with VehicleLink(link_url) as link:
        link.wait_heartbeat(connect_timeout_s)
        link.add_listener(lambda m: table.note(m) if m.get_type() == "PARAM_VALUE"
                          and m.get_srcSystem() == link.target_system
                          and m.get_srcComponent() == link.target_component else None)
        read_parameters(link, table, timeout_s=timeout_s)
    return table
