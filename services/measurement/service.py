"""Bus adapter of the measurement service: declares its subscriptions and queryables on the bus."""

from __future__ import annotations

from collections.abc import Sequence

from shared.bus.api import Handle
from shared.runtime import ServiceContext

__all__ = ["SERVICE", "attach", "describe"]

SERVICE = "measurement"


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Declare the service's own bus entities (the runtime adds presence, info and trace)."""
    return []


def describe() -> str:
    """One line for the trace: what this process offers on the bus."""
    return "measurement: spine (presence, info, trace)"
