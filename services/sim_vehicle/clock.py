"""Simulated time with a speed factor: the vehicle steps in fixed increments and paces them to the wall clock.

Every timestamp the vehicle publishes (``time_boot_ms``, ``time_usec``) is simulated time. With
``speed_factor = 1`` simulated time follows the wall clock; with ``speed_factor = 10`` ten simulated
seconds pass per wall second (PX4 SITL's ``PX4_SIM_SPEED_FACTOR``); ``speed_factor = 0`` runs as fast
as the host allows (pure lockstep with nothing to wait for).
"""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["SimClock"]


class SimClock:
    """Fixed-step simulated time paced against a monotonic wall clock.

    Parameters
    ----------
    step_s
        Simulated seconds per step.
    speed_factor
        Simulated seconds per wall second; 0 for as fast as possible.
    wall
        The wall clock (seconds, monotonic); injected for tests.
    """

    def __init__(self, step_s: float, speed_factor: float = 1.0, wall: Callable[[], float] = time.monotonic):
        if step_s <= 0.0:
            raise ValueError(f"step_s must be positive, got {step_s}")
        if speed_factor < 0.0:
            raise ValueError(f"speed_factor must be >= 0, got {speed_factor}")
        self.step_s = step_s
        self.speed_factor = speed_factor
        self._wall = wall
        self._steps = 0
        self._wall_start = wall()

    @property
    def now_s(self) -> float:
        """Simulated seconds since boot."""
        return self._steps * self.step_s

    @property
    def time_boot_ms(self) -> int:
        """Simulated milliseconds since boot, as MAVLink ``time_boot_ms`` (wraps at 2**32)."""
        return round(self.now_s * 1000.0) & 0xFFFFFFFF

    @property
    def time_usec(self) -> int:
        """Simulated microseconds since boot, as MAVLink ``time_usec``."""
        return round(self.now_s * 1e6)

    def advance(self) -> float:
        """Advance one step; returns the new simulated time in seconds."""
        self._steps += 1
        return self.now_s

    def wall_due_s(self) -> float:
        """Wall seconds until the current simulated time is due (<= 0: late or unpaced)."""
        if self.speed_factor == 0.0:
            return 0.0
        return self._wall_start + self.now_s / self.speed_factor - self._wall()

    def real_time_factor(self) -> float:
        """Simulated seconds achieved per wall second so far."""
        elapsed = self._wall() - self._wall_start
        return self.now_s / elapsed if elapsed > 0 else float("inf")
