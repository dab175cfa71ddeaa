"""Fixtures shared by every test: free loopback ports, zenoh buses on 127.0.0.1, an isolated MDS env."""

from __future__ import annotations

import os
import socket
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent / "support"))  # helpers: import run_helpers


def free_tcp_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


@pytest.fixture
def free_port() -> int:
    return free_tcp_port()


@pytest.fixture
def mds_env(tmp_path: Path) -> Iterator[dict[str, str]]:
    """Environment for MDS processes of one test: own router port, own state dir, text logs."""
    port = free_tcp_port()
    env = dict(os.environ)
    env.update(
        {
            "MDS_BUS__ROUTER_ENDPOINTS": f'["tcp/127.0.0.1:{port}"]',
            "MDS_STATE_DIR": str(tmp_path / "state"),
            "MDS_LOG__FORMAT": "json",
        }
    )
    yield env


@pytest.fixture
def zenoh_pair() -> Iterator[tuple[object, object]]:
    """Two real zenoh buses in peer mode, the second connected to the first over tcp/127.0.0.1."""
    from shared.bus.zenoh_bus import open_bus
    from shared.config import BusSettings

    endpoint = f"tcp/127.0.0.1:{free_tcp_port()}"
    first = open_bus(BusSettings(mode="peer", listen=[endpoint], router_endpoints=[], request_timeout_s=1.0))
    second = open_bus(BusSettings(mode="peer", listen=[], router_endpoints=[endpoint], request_timeout_s=1.0))
    try:
        yield first, second
    finally:
        second.close()
        first.close()
