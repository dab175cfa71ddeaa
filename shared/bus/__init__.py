"""The MDS bus: key expressions, the codec, and zenoh-backed and in-memory implementations.

Import :mod:`shared.bus.zenoh_bus` only in adapters (it imports zenoh); pure code uses the protocol
in :mod:`shared.bus.api` and the fake in :mod:`shared.bus.memory`. The names below are loaded when
first used, so that ``from shared.bus import keys`` does not import every message model (the CLI's
``--help`` needs only the keys).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from shared.bus.api import Bus, BusStats, Handle
    from shared.bus.keys import Key, Qos

__all__ = ["Bus", "BusStats", "Handle", "Key", "Qos"]

_HOME = {"Bus": "shared.bus.api", "BusStats": "shared.bus.api", "Handle": "shared.bus.api",
         "Key": "shared.bus.keys", "Qos": "shared.bus.keys"}


def __getattr__(name: str) -> Any:
    home = _HOME.get(name)
    if home is None:
        raise AttributeError(f"module 'shared.bus' has no attribute {name!r}")
    value = getattr(importlib.import_module(home), name)
    globals()[name] = value
    return value
