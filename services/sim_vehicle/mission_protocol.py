"""The MAVLink mission microservice of the simulated vehicle, as a socket-free state machine (PX4 behaviour).

One :class:`MissionProtocol` serves mission, fence and rally lists. It takes decoded pymavlink
messages and the wall time, and returns the messages to send; :meth:`MissionProtocol.tick` drives
retransmission and timeouts. Timeouts run on the wall clock on purpose: they are about the ground
station's reaction time, which a simulation speed factor does not change.

States::

    IDLE --MISSION_COUNT(n>0)--> RECEIVING --last item accepted--> IDLE (+MISSION_ACK ACCEPTED, stored)
      |                            | bad item: MISSION_ACK <code>, old list kept -> IDLE
      |                            | no item for ITEM_TIMEOUT: re-request (RETRIES times), then IDLE
      |                            | MISSION_COUNT again: restart (recovery from a partial upload)
      |  the last item again after it was stored: MISSION_ACK ACCEPTED again (its ack was lost)
      +--MISSION_REQUEST_LIST----> SENDING --MISSION_ACK--> IDLE    (timeout: IDLE)
      +--MISSION_CLEAR_ALL-------> IDLE (+MISSION_ACK)
      +--MISSION_SET_CURRENT-----> IDLE (+MISSION_CURRENT)

PX4 numbers: whole-transfer timeout 1500 ms with no progress, item timeout 250 ms, 5 retries; it
requests items with MISSION_REQUEST_INT and falls back to MISSION_REQUEST/MISSION_ITEM when the
ground station speaks the float variant. Out-of-order items are answered by re-requesting the
expected one.
"""

from __future__ import annotations

import binascii
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from services.sim_vehicle.mission_items import (
    GLOBAL_FRAMES,
    MISSION_RESULT,
    MISSION_TYPE,
    MissionItem,
    check_item,
)
from shared.messages.mavlink import canonical_frame

__all__ = [
    "ITEM_TIMEOUT_S",
    "MAX_ITEMS",
    "RETRIES",
    "TRANSFER_TIMEOUT_S",
    "MissionProtocol",
    "mission_crc32",
]

TRANSFER_TIMEOUT_S = 1.5
ITEM_TIMEOUT_S = 0.25
RETRIES = 5
MAX_ITEMS = {MISSION_TYPE.MISSION: 2000, MISSION_TYPE.FENCE: 64, MISSION_TYPE.RALLY: 8}
_FLOAT_FRAME = {canonical_frame(f): f for f in (0, 3, 10)}
"""A stored ``_INT`` global frame as PX4 reads it back in a float MISSION_ITEM."""


def mission_crc32(items: list[MissionItem]) -> int:
    """CRC32 of a stored list, the ``opaque_id`` PX4 keeps to tell ground software the plan changed."""
    crc = 0
    for it in items:
        blob = struct.pack(
            "<HHffffiifB",
            it.command,
            it.frame,
            it.param1,
            it.param2,
            it.param3,
            it.param4,
            it.x,
            it.y,
            it.z,
            it.autocontinue,
        )
        crc = binascii.crc32(blob, crc)
    return crc & 0xFFFFFFFF


@dataclass(slots=True)
class _Transfer:
    direction: str  # "receive" | "send"
    mission_type: int
    count: int
    partner: tuple[int, int]
    next_seq: int = 0
    items: list[MissionItem] = field(default_factory=list)
    int_mode: bool = True
    last_activity_s: float = 0.0
    last_request_s: float = 0.0
    retries: int = 0


class MissionProtocol:
    """Mission, fence and rally storage with the MAVLink upload/download/clear/set-current exchanges.

    Parameters
    ----------
    system_id, component_id
        This vehicle's ids (messages addressed elsewhere are ignored).
    on_stored
        Called with ``(mission_type, items)`` after a list is replaced (upload or clear).
    on_set_current
        Called with a sequence number on MISSION_SET_CURRENT; returns False if it is out of range.
    current_seq
        Returns the current mission item, for downloads and MISSION_CURRENT.
    """

    def __init__(
        self,
        system_id: int,
        component_id: int,
        on_stored: Callable[[int, list[MissionItem]], None],
        on_set_current: Callable[[int], bool],
        current_seq: Callable[[], int],
    ) -> None:
        self.system_id = system_id
        self.component_id = component_id
        self._on_stored = on_stored
        self._set_current_cb = on_set_current
        self._current_seq = current_seq
        self.lists: dict[int, list[MissionItem]] = {t: [] for t in MAX_ITEMS}
        self.opaque_ids: dict[int, int] = {t: 0 for t in MAX_ITEMS}
        self.transfer: _Transfer | None = None
        self._received: tuple[tuple[int, int], int, int] | None = None
        """(partner, mission type, count) of the last upload stored, until another transfer starts."""
        self.status_texts: list[str] = []

    # ------------------------------------------------------------------ helpers
    def _for_me(self, msg: Any) -> bool:
        ts = getattr(msg, "target_system", 0)
        tc = getattr(msg, "target_component", 0)
        return ts in (0, self.system_id) and tc in (0, self.component_id)

    @staticmethod
    def _partner(msg: Any) -> tuple[int, int]:
        return msg.get_srcSystem(), msg.get_srcComponent()

    def _ack(self, partner: tuple[int, int], mission_type: int, result: int) -> Any:
        return mavlink.MAVLink_mission_ack_message(partner[0], partner[1], result, mission_type)

    def _request(self, t: _Transfer) -> Any:
        if t.int_mode:
            return mavlink.MAVLink_mission_request_int_message(
                t.partner[0], t.partner[1], t.next_seq, t.mission_type
            )
        return mavlink.MAVLink_mission_request_message(t.partner[0], t.partner[1], t.next_seq, t.mission_type)

    def mission_current_message(self) -> Any:
        """MISSION_CURRENT with the current item and the mission size (``total``)."""
        count = len(self.lists[MISSION_TYPE.MISSION])
        seq = min(self._current_seq(), max(count - 1, 0))
        return mavlink.MAVLink_mission_current_message(seq, count, 0, 0)

    # ------------------------------------------------------------------ inputs
    def handle(self, msg: Any, now_s: float) -> list[Any]:
        """Process one decoded message; returns the replies (pymavlink messages)."""
        kind = msg.get_type()
        handler = {
            "MISSION_COUNT": self._on_count,
            "MISSION_ITEM_INT": self._on_item,
            "MISSION_ITEM": self._on_item,
            "MISSION_REQUEST_LIST": self._on_request_list,
            "MISSION_REQUEST_INT": self._on_request,
            "MISSION_REQUEST": self._on_request,
            "MISSION_ACK": self._on_ack,
            "MISSION_CLEAR_ALL": self._on_clear,
            "MISSION_SET_CURRENT": self._on_set_current,
        }.get(kind)
        if handler is None or not self._for_me(msg):
            return []
        return handler(msg, now_s)

    def _on_count(self, msg: Any, now_s: float) -> list[Any]:
        partner = self._partner(msg)
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in MAX_ITEMS:
            return [self._ack(partner, mtype, MISSION_RESULT.UNSUPPORTED)]
        if self.transfer is not None and self.transfer.direction == "send":
            # PX4 refuses an upload while a download is running
            return [self._ack(partner, mtype, MISSION_RESULT.DENIED)]
        if msg.count > MAX_ITEMS[mtype]:
            self.transfer = None
            return [self._ack(partner, mtype, MISSION_RESULT.NO_SPACE)]
        if msg.count == 0:
            self.transfer = None
            self._store(mtype, [])
            return [self._ack(partner, mtype, MISSION_RESULT.ACCEPTED)]
        # a new COUNT during a receive restarts the transfer (recovery from a partial upload)
        self._received = None
        self.transfer = _Transfer(
            "receive", mtype, msg.count, partner, last_activity_s=now_s, last_request_s=now_s
        )
        return [self._request(self.transfer)]

    def _on_item(self, msg: Any, now_s: float) -> list[Any]:
        t = self.transfer
        partner = self._partner(msg)
        mtype = getattr(msg, "mission_type", 0)
        if t is None or t.direction != "receive" or t.mission_type != mtype:
            if t is None and self._received == (partner, mtype, msg.seq + 1):
                # the last item again: the ground station lost the final ack, PX4 sends it again
                return [self._ack(partner, mtype, MISSION_RESULT.ACCEPTED)]
            # an item nobody asked for: PX4 answers with an error ack
            return [self._ack(partner, mtype, MISSION_RESULT.ERROR)]
        t.int_mode = msg.get_type() == "MISSION_ITEM_INT"
        if msg.seq != t.next_seq:
            # duplicate or out of order: ask again for the one we expect
            t.last_request_s = now_s
            return [self._request(t)]
        item = _to_item(msg, mtype)
        result = check_item(item) if item is not None else MISSION_RESULT.INVALID
        if result != MISSION_RESULT.ACCEPTED or item is None:
            self.transfer = None
            self.status_texts.append(f"Mission item {msg.seq} rejected (MAV_MISSION_RESULT {result})")
            return [self._ack(partner, mtype, result)]
        t.items.append(item)
        t.next_seq += 1
        t.retries = 0
        t.last_activity_s = now_s
        t.last_request_s = now_s
        if t.next_seq >= t.count:
            self.transfer = None
            self._received = (partner, mtype, t.count)
            self._store(mtype, t.items)
            return [self._ack(partner, mtype, MISSION_RESULT.ACCEPTED)]
        return [self._request(t)]

    def _on_request_list(self, msg: Any, now_s: float) -> list[Any]:
        partner = self._partner(msg)
        mtype = getattr(msg, "mission_type", 0)
        if mtype not in MAX_ITEMS:
            return [self._ack(partner, mtype, MISSION_RESULT.UNSUPPORTED)]
        if self.transfer is not None and self.transfer.direction == "receive":
            return [self._ack(partner, mtype, MISSION_RESULT.DENIED)]
        items = self.lists[mtype]
        if items:
            self._received = None
            self.transfer = _Transfer("send", mtype, len(items), partner, last_activity_s=now_s)
        else:
            self.transfer = None
        return [mavlink.MAVLink_mission_count_message(partner[0], partner[1], len(items), mtype)]

    def _on_request(self, msg: Any, now_s: float) -> list[Any]:
        partner = self._partner(msg)
        mtype = getattr(msg, "mission_type", 0)
        items = self.lists.get(mtype)
        t = self.transfer
        if items is None or t is None or t.direction != "send" or t.mission_type != mtype:
            # PX4 also serves single-item requests outside a list transfer
            if items is None or not 0 <= msg.seq < len(items):
                return [self._ack(partner, mtype, MISSION_RESULT.INVALID_SEQUENCE)]
        elif not 0 <= msg.seq < len(items):
            self.transfer = None
            return [self._ack(partner, mtype, MISSION_RESULT.INVALID_SEQUENCE)]
        if t is not None:
            t.last_activity_s = now_s
        item = items[msg.seq]
        current = int(mtype == MISSION_TYPE.MISSION and msg.seq == self._current_seq())
        if msg.get_type() == "MISSION_REQUEST_INT":
            return [
                mavlink.MAVLink_mission_item_int_message(
                    partner[0],
                    partner[1],
                    item.seq,
                    item.frame,
                    item.command,
                    current,
                    item.autocontinue,
                    item.param1,
                    item.param2,
                    item.param3,
                    item.param4,
                    item.x,
                    item.y,
                    item.z,
                    mtype,
                )
            ]
        x, y = (
            (item.x * 1e-7, item.y * 1e-7) if item.frame in GLOBAL_FRAMES else (float(item.x), float(item.y))
        )
        return [
            mavlink.MAVLink_mission_item_message(
                partner[0],
                partner[1],
                item.seq,
                _FLOAT_FRAME.get(item.frame, item.frame),
                item.command,
                current,
                item.autocontinue,
                item.param1,
                item.param2,
                item.param3,
                item.param4,
                x,
                y,
                item.z,
                mtype,
            )
        ]

    def _on_ack(self, msg: Any, now_s: float) -> list[Any]:
        t = self.transfer
        if t is not None and t.direction == "send" and t.mission_type == getattr(msg, "mission_type", 0):
            self.transfer = None
        return []

    def _on_clear(self, msg: Any, now_s: float) -> list[Any]:
        partner = self._partner(msg)
        mtype = getattr(msg, "mission_type", 0)
        if mtype == MISSION_TYPE.ALL:
            for t in MAX_ITEMS:
                self._store(t, [])
        elif mtype in MAX_ITEMS:
            self._store(mtype, [])
        else:
            return [self._ack(partner, mtype, MISSION_RESULT.UNSUPPORTED)]
        self.transfer = None
        return [self._ack(partner, mtype, MISSION_RESULT.ACCEPTED)]

    def _on_set_current(self, msg: Any, now_s: float) -> list[Any]:
        if not self._set_current_cb(int(msg.seq)):
            self.status_texts.append(f"WPM: MISSION_SET_CURRENT seq {msg.seq} out of bounds")
            return [self._ack(self._partner(msg), MISSION_TYPE.MISSION, MISSION_RESULT.INVALID_SEQUENCE)]
        return [self.mission_current_message()]

    def _store(self, mtype: int, items: list[MissionItem]) -> None:
        self.lists[mtype] = list(items)
        self.opaque_ids[mtype] = mission_crc32(items)
        self._on_stored(mtype, list(items))

    # ------------------------------------------------------------------ time
    def tick(self, now_s: float) -> list[Any]:
        """Retransmit a request whose item is late; abandon a transfer that stalled past its timeout."""
        t = self.transfer
        if t is None:
            return []
        if now_s - t.last_activity_s > TRANSFER_TIMEOUT_S and (t.direction == "send" or t.retries >= RETRIES):
            self.transfer = None
            self.status_texts.append("Mission transfer timed out")
            if t.direction == "receive":
                return [self._ack(t.partner, t.mission_type, MISSION_RESULT.OPERATION_CANCELLED)]
            return []
        if t.direction == "receive" and now_s - t.last_request_s > ITEM_TIMEOUT_S and t.retries < RETRIES:
            t.retries += 1
            t.last_request_s = now_s
            return [self._request(t)]
        return []


def _to_item(msg: Any, mtype: int) -> MissionItem | None:
    """A stored item from MISSION_ITEM_INT or MISSION_ITEM (degrees scaled to degE7 in global frames)."""
    values = (msg.param1, msg.param2, msg.param3, msg.param4, msg.z)
    if any(isinstance(v, float) and math.isinf(v) for v in values):
        return None
    if msg.get_type() == "MISSION_ITEM" and msg.frame in GLOBAL_FRAMES:
        if not (math.isfinite(msg.x) and math.isfinite(msg.y)):
            return None
        x, y = round(msg.x * 1e7), round(msg.y * 1e7)
    elif msg.get_type() == "MISSION_ITEM":
        x, y = int(msg.x) if math.isfinite(msg.x) else 0, int(msg.y) if math.isfinite(msg.y) else 0
    else:
        x, y = int(msg.x), int(msg.y)
    return MissionItem(
        seq=int(msg.seq),
        frame=canonical_frame(int(msg.frame)),  # as PX4 stores it: 3 is read back as 6
        command=int(msg.command),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=x,
        y=y,
        z=float(msg.z),
        mission_type=mtype,
    )
