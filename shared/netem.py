"""A UDP relay that loses datagrams on purpose: network faults for MAVLink tests and benchmarks (127.0.0.1 only).

The vehicle sends to ``vehicle_side``; the relay forwards to the ground port and back to whoever sent
from the vehicle side. ``loss`` (0..1, changeable while running) drops datagrams in both directions,
seeded, so a benchmark or a test can lose 10 % of the traffic, or all of it for a while (a link cut).
"""

from __future__ import annotations

import random
import select
import socket
import threading

__all__ = ["LossyRelay", "free_udp_port"]


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class LossyRelay:
    """Relay datagrams between the vehicle (which sends to ``vehicle_side``) and a ground port."""

    def __init__(self, vehicle_side: int, ground_port: int, loss: float, seed: int) -> None:
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.a.bind(("127.0.0.1", vehicle_side))
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.b.bind(("127.0.0.1", 0))
        self.ground = ("127.0.0.1", ground_port)
        self.vehicle: tuple[str, int] | None = None
        self.loss = loss
        self.rng = random.Random(seed)
        self.dropped = self.passed = 0
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.run, daemon=True)
        self.thread.start()

    def run(self) -> None:
        while not self.stop.is_set():
            ready, _, _ = select.select([self.a, self.b], [], [], 0.05)
            for sock in ready:
                data, address = sock.recvfrom(65535)
                if sock is self.a:
                    self.vehicle = address
                if self.rng.random() < self.loss:
                    self.dropped += 1
                    continue
                self.passed += 1
                if sock is self.a:
                    self.b.sendto(data, self.ground)
                elif self.vehicle is not None:
                    self.a.sendto(data, self.vehicle)

    def close(self) -> None:
        self.stop.set()
        self.thread.join(2)
        self.a.close()
        self.b.close()
