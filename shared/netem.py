"""A UDP relay that loses datagrams on purpose: network faults for MAVLink tests and benchmarks (loopback).

The vehicle sends to ``vehicle_side``; the relay forwards to the ground port and back to whoever sent
from the vehicle side. Faults, all changeable while it runs:

* ``loss`` (0..1) drops datagrams in both directions at random, seeded;
* :meth:`LossyRelay.cut` drops everything until :meth:`LossyRelay.restore` (a link that goes silent);
  :meth:`LossyRelay.cut_after` cuts once a number of frames of one MAVLink message went through;
* ``drop(direction, msg_ids)`` drops the datagrams it returns True for (e.g. one message type).

The relay counts the MAVLink frames it sees per direction and message id (:meth:`LossyRelay.frames`),
so a test can say what crossed the link: "the ground sent MISSION_COUNT once".
"""

from __future__ import annotations

import random
import select
import socket
import threading
from collections import Counter
from collections.abc import Callable
from typing import Literal

__all__ = ["TO_GROUND", "TO_VEHICLE", "Direction", "LossyRelay", "free_udp_port", "mavlink_msg_ids"]

Direction = Literal["to_ground", "to_vehicle"]
TO_GROUND: Direction = "to_ground"
TO_VEHICLE: Direction = "to_vehicle"

DropRule = Callable[[Direction, tuple[int, ...]], bool]
"""``drop(direction, msg_ids)``: True drops the datagram (``msg_ids``: the MAVLink frames in it)."""


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def mavlink_msg_ids(datagram: bytes) -> tuple[int, ...]:
    """The message ids of the MAVLink 1 and 2 frames in one datagram, in order; bytes that are no
    frame end the walk (a relay must not trust what it forwards)."""
    ids: list[int] = []
    i, n = 0, len(datagram)
    while i < n:
        magic = datagram[i]
        if magic == 0xFD and i + 10 <= n:  # MAVLink 2: header 10, crc 2, signature 13 if flagged
            length, incompat = datagram[i + 1], datagram[i + 2]
            ids.append(datagram[i + 7] | datagram[i + 8] << 8 | datagram[i + 9] << 16)
            i += 10 + length + 2 + (13 if incompat & 0x01 else 0)
        elif magic == 0xFE and i + 6 <= n:  # MAVLink 1: header 6, crc 2
            ids.append(datagram[i + 5])
            i += 6 + datagram[i + 1] + 2
        else:
            break
    return tuple(ids)


class LossyRelay:
    """Relay datagrams between the vehicle (which sends to ``vehicle_side``) and a ground port.

    Parameters
    ----------
    vehicle_side
        UDP port on 127.0.0.1 the vehicle sends to.
    ground_port
        UDP port on 127.0.0.1 the ground station listens on.
    loss
        Probability (0..1) that a datagram is dropped, either direction.
    seed
        Seed of the loss draws.
    drop
        Optional rule dropping chosen datagrams (see :data:`DropRule`).
    """

    def __init__(self, vehicle_side: int, ground_port: int, loss: float = 0.0, seed: int = 0, *,
                 drop: DropRule | None = None) -> None:
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.a.bind(("127.0.0.1", vehicle_side))
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.b.bind(("127.0.0.1", 0))
        self.ground = ("127.0.0.1", ground_port)
        self.vehicle: tuple[str, int] | None = None
        self.loss = loss
        self.drop = drop
        self.rng = random.Random(seed)
        self.dropped = self.passed = 0
        self._lock = threading.Lock()
        self._cut = False
        self._cut_after: tuple[Direction, int, int] | None = None
        self._seen: Counter[tuple[Direction, int]] = Counter()
        self._delivered: Counter[tuple[Direction, int]] = Counter()
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, name=f"lossy-relay {vehicle_side}", daemon=True)
        self.thread.start()

    # -- faults -----------------------------------------------------------------------------------
    @property
    def is_cut(self) -> bool:
        return self._cut

    def cut(self) -> None:
        """Drop every datagram, both ways, from now until :meth:`restore`."""
        with self._lock:
            self._cut = True
            self._cut_after = None

    def restore(self) -> None:
        """End a cut (random ``loss`` and ``drop`` still apply)."""
        with self._lock:
            self._cut = False
            self._cut_after = None

    def cut_after(self, msg_id: int, count: int, direction: Direction = TO_VEHICLE) -> None:
        """Cut the link right after ``count`` more frames of ``msg_id`` went through ``direction``."""
        with self._lock:
            self._cut_after = (direction, msg_id, self._delivered[(direction, msg_id)] + count)

    def frames(self, msg_id: int, direction: Direction, *, delivered: bool = True) -> int:
        """How many frames of ``msg_id`` went through ``direction`` (``delivered=False``: arrived at
        the relay, dropped or not)."""
        with self._lock:
            return (self._delivered if delivered else self._seen)[(direction, msg_id)]

    # -- the relay --------------------------------------------------------------------------------
    def _forward(self, direction: Direction, data: bytes) -> bool:
        ids = mavlink_msg_ids(data)
        with self._lock:
            for msg_id in ids:
                self._seen[(direction, msg_id)] += 1
            rule = self.drop
            lose = self._cut or self.rng.random() < self.loss
        if not lose and rule is not None:
            lose = rule(direction, ids)
        with self._lock:
            if lose:
                self.dropped += 1
                return False
            self.passed += 1
            for msg_id in ids:
                self._delivered[(direction, msg_id)] += 1
            trigger = self._cut_after
            if trigger is not None and trigger[0] == direction and self._delivered[trigger[:2]] >= trigger[2]:
                self._cut, self._cut_after = True, None
        return True

    def run(self) -> None:
        while not self.stop.is_set():
            ready, _, _ = select.select([self.a, self.b], [], [], 0.05)
            for sock in ready:
                try:
                    data, address = sock.recvfrom(65535)
                except OSError:  # ICMP port unreachable from a peer that went away
                    continue
                try:
                    if sock is self.a:
                        self.vehicle = address
                        if self._forward(TO_GROUND, data):
                            self.b.sendto(data, self.ground)
                    elif self._forward(TO_VEHICLE, data) and self.vehicle is not None:
                        self.a.sendto(data, self.vehicle)
                except OSError:  # the far side is gone for now; a link drops datagrams then
                    continue

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        self.a.close()
        self.b.close()
