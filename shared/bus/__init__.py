"""The MDS bus: key expressions, the codec, and zenoh-backed and in-memory implementations.

Import :mod:`shared.bus.zenoh_bus` only in adapters (it imports zenoh); pure code uses the protocol
in :mod:`shared.bus.api` and the fake in :mod:`shared.bus.memory`.
"""

from shared.bus.api import Bus, BusStats, Handle
from shared.bus.keys import Key, Qos

__all__ = ["Bus", "BusStats", "Handle", "Key", "Qos"]
