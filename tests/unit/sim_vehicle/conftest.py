"""Fixtures for the simulated-vehicle unit tests: MAVLink messages as the vehicle receives them."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink


@pytest.fixture
def received() -> Callable[..., Any]:
    """Turn a locally built pymavlink message into one decoded off the wire (with source ids)."""
    packers: dict[tuple[int, int], Any] = {}
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True

    def make(msg: Any, src_system: int = 255, src_component: int = 190) -> Any:
        key = (src_system, src_component)
        packer = packers.setdefault(
            key, mavlink.MAVLink(None, srcSystem=src_system, srcComponent=src_component)
        )
        decoded = parser.parse_buffer(msg.pack(packer))
        assert decoded and len(decoded) == 1
        return decoded[0]

    return make
