"""The UDP MAVLink 2 edge of the simulated vehicle: the only module of ``sim_vehicle`` that opens sockets.

One UDP socket per link, bound to the PX4 SITL local port and sending to the configured remote port on
``host``. Like PX4, a link answers whoever spoke to it last: the remote address follows the sender of
the latest valid packet. Undecodable bytes are counted and dropped; nothing received can raise out of
:meth:`MavlinkLinks.receive`.
"""

from __future__ import annotations

import logging
import select
import socket
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

__all__ = ["MavlinkLinks"]

log = logging.getLogger(__name__)

_MAX_DATAGRAM = 65535


class _Link:
    def __init__(self, host: str, local_port: int, remote_port: int, system_id: int) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 1 << 20)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind((host, local_port))
        self.sock.setblocking(False)
        self.remote: tuple[str, int] = (host, remote_port)
        self.parser = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=1)
        self.parser.robust_parsing = True
        self._packers: dict[int, Any] = {}
        self.system_id = system_id
        self.bad_packets = 0
        self.send_errors = 0

    def packer(self, component_id: int) -> Any:
        packer = self._packers.get(component_id)
        if packer is None:
            packer = mavlink.MAVLink(None, srcSystem=self.system_id, srcComponent=component_id)
            self._packers[component_id] = packer
        return packer


class MavlinkLinks:
    """The vehicle's UDP links (index 0: GCS, 1: API) with decode and encode."""

    def __init__(self, links: list[_Link | None]) -> None:
        self._links = links

    @classmethod
    @contextmanager
    def open(cls, config: Any, system_id: int) -> Iterator[MavlinkLinks]:
        """Bind the links of a :class:`~services.sim_vehicle.vehicle.SimVehicleConfig`; closes them on
        exit."""
        links: list[_Link | None] = [None, None]
        try:
            if config.gcs_port is not None:
                links[0] = _Link(config.host, config.resolved_gcs_local_port, config.gcs_port, system_id)
            if config.enable_api_link:
                links[1] = _Link(
                    config.host, config.resolved_api_local_port, config.resolved_api_port, system_id
                )
            yield cls(links)
        finally:
            for link in links:
                if link is not None:
                    link.sock.close()

    @property
    def bad_packets(self) -> int:
        return sum(link.bad_packets for link in self._links if link is not None)

    def receive(self, timeout_s: float) -> list[tuple[int, Any]]:
        """Wait up to *timeout_s* for datagrams and return the decoded messages as (link, message)."""
        socks = {link.sock: i for i, link in enumerate(self._links) if link is not None}
        if not socks:
            return []
        try:
            ready, _, _ = select.select(list(socks), [], [], timeout_s)
        except (OSError, ValueError):
            return []
        out: list[tuple[int, Any]] = []
        for sock in ready:
            index = socks[sock]
            link = self._links[index]
            assert link is not None
            for _ in range(256):  # drain, bounded so a flood cannot starve the physics
                try:
                    data, addr = sock.recvfrom(_MAX_DATAGRAM)
                except (BlockingIOError, InterruptedError):
                    break
                except OSError as exc:  # e.g. ICMP port unreachable reported on a later call
                    log.debug("link %d receive error: %s", index, exc)
                    break
                try:
                    messages = link.parser.parse_buffer(data) or []
                except Exception as exc:  # pymavlink raises assorted errors on hostile bytes
                    link.bad_packets += 1
                    log.debug("link %d undecodable datagram from %s: %s", index, addr, exc)
                    continue
                good = False
                for msg in messages:
                    if msg.get_type() == "BAD_DATA":
                        link.bad_packets += 1
                        continue
                    good = True
                    out.append((index, msg))
                if good:
                    link.remote = addr
        return out

    def send(self, link_index: int | None, component_id: int, message: Any) -> None:
        """Encode *message* as MAVLink 2 from *component_id* and send it on one link (None: all)."""
        targets = self._links if link_index is None else [self._links[link_index]]
        for link in targets:
            if link is None:
                continue
            try:
                data = message.pack(link.packer(component_id))
                link.sock.sendto(data, link.remote)
            except OSError as exc:
                link.send_errors += 1
                log.debug("send failed: %s", exc)
