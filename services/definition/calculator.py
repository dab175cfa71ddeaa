"""How the definition service gets a mission calculated: the :class:`Calculator` protocol and its bus form.

The definition service never computes geometry itself: :class:`BusCalculator` sends a
:class:`~shared.messages.calc.CalcRequest` on ``keys.calc_run()`` to the calculation service. Tests inject
a fake calculator instead.
"""

from __future__ import annotations

from typing import Protocol

from services.definition.errors import UnavailableError
from shared.bus import keys
from shared.bus.api import Bus
from shared.errors import BusError
from shared.messages.calc import CalcReply, CalcRequest

__all__ = ["BusCalculator", "Calculator"]


class Calculator(Protocol):
    def calculate(self, request: CalcRequest) -> CalcReply:
        """Compute the mission of ``request``; raise :class:`UnavailableError` when that is impossible."""
        ...


class BusCalculator:
    """Asks the calculation service over the bus."""

    def __init__(self, bus: Bus, *, timeout_s: float = 60.0) -> None:
        self._bus = bus
        self._timeout_s = timeout_s

    def calculate(self, request: CalcRequest) -> CalcReply:
        try:
            reply = self._bus.request(keys.calc_run(), request, CalcReply, timeout_s=self._timeout_s)
        except BusError as exc:
            raise UnavailableError(f"calculation failed: {exc}") from exc
        if reply.request_id != request.request_id:
            raise UnavailableError(
                f"calculation answered request {reply.request_id} where {request.request_id} was asked"
            )
        return reply
