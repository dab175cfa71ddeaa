"""The MAVLink mission microservice, ground side: upload, download and verify, with PX4's timeouts.

Upload: MISSION_COUNT, answer each MISSION_REQUEST_INT (or legacy MISSION_REQUEST) with its
MISSION_ITEM_INT, finish on MISSION_ACK. Silence resends the last message (PX4: 1.5 s for the count,
0.25 s per item, 5 retries). Download: MISSION_REQUEST_LIST, MISSION_COUNT, MISSION_REQUEST_INT per
item, MISSION_ACK. An upload counts as done only when the download equals it item by item.

A vehicle keeps its previous list until a new one arrives complete (PX4 writes an upload to its spare
dataman slot and switches on the last item), so a transfer that fails leaves the old list aboard; the
error says where it stopped. A transfer broken in transit is tried again only while the vehicle's
heartbeat still comes: on a link that went silent a retry would only wait longer.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Any

from services.drone_interface.link import LinkError, VehicleLink
from services.drone_interface.px4 import MAV_MISSION_RESULT
from shared.geodesy import deg_to_dege7, dege7_to_deg
from shared.messages.mavlink import MavItem, canonical_frame

__all__ = ["TransferError", "clear", "download", "items_differ", "upload", "upload_verified"]

_GLOBAL_FRAMES = {0, 3, 5, 6, 10, 11}
_RETRYABLE = {"OPERATION_CANCELLED"}
"""Vehicle answers that mean the transfer broke in transit (it gave up waiting), not a refusal."""
_MISSION_TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally"}
_LINK_SILENT_S = 2.5
"""No autopilot heartbeat for this long after a failed transfer: the link is down, do not retry."""


class TransferError(LinkError):
    """A mission transfer failed; ``code`` is the MAV_MISSION_RESULT name when the vehicle refused."""

    def __init__(self, message: str, code: str | None = None, seq: int | None = None) -> None:
        self.code = code
        self.seq = seq
        super().__init__(message)


def _nan(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _encode(link: VehicleLink, item: MavItem) -> Any:
    if item.frame in _GLOBAL_FRAMES:
        x, y = int(deg_to_dege7(item.x)), int(deg_to_dege7(item.y))
    else:
        x, y = round(item.x), round(item.y)
    return link.mav.mission_item_int_encode(
        link.target_system, link.target_component, item.seq, item.frame, item.command, item.current,
        item.autocontinue, _nan(item.param1), _nan(item.param2), _nan(item.param3), _nan(item.param4),
        x, y, float(item.z), item.mission_type,
    )


def _decode(msg: Any, mission_type: int) -> MavItem:
    def param(v: float) -> float | None:
        return None if math.isnan(v) else float(v)

    is_int = msg.get_type() == "MISSION_ITEM_INT"
    if msg.frame in _GLOBAL_FRAMES:
        x = float(dege7_to_deg(msg.x)) if is_int else float(msg.x)
        y = float(dege7_to_deg(msg.y)) if is_int else float(msg.y)
    else:
        x, y = float(msg.x), float(msg.y)
    return MavItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                   autocontinue=msg.autocontinue, param1=param(msg.param1), param2=param(msg.param2),
                   param3=param(msg.param3), param4=param(msg.param4), x=x, y=y, z=float(msg.z),
                   mission_type=mission_type)


def upload(link: VehicleLink, items: Sequence[MavItem], mission_type: int = 0, *,
           count_timeout_s: float = 1.5, item_timeout_s: float = 0.25, retries: int = 5) -> None:
    """Upload ``items`` (numbered 0..n-1) as ``mission_type``; :class:`TransferError` on refusal or
    silence."""
    name = _MISSION_TYPE_NAMES.get(mission_type, str(mission_type))
    sys_id, comp_id = link.target_system, link.target_component
    if sys_id == 0:
        raise TransferError(f"{name} upload: no vehicle heard on {link.url} yet")
    if [i.seq for i in items] != list(range(len(items))):
        raise TransferError(f"{name} upload: items must be numbered 0..{len(items) - 1}")
    waiter = link.expect(
        {"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"},
        lambda m: getattr(m, "mission_type", 0) == mission_type,
    )
    try:
        last = link.mav.mission_count_encode(sys_id, comp_id, len(items), mission_type)
        link.send(last)
        timeout, silent, highest = count_timeout_s, 0, -1
        while True:
            msg = link.wait(waiter, timeout)
            if msg is None:
                silent += 1
                if silent > retries:
                    if highest < 0:
                        raise TransferError(f"{name} upload of {len(items)} items: no answer to "
                                            f"MISSION_COUNT ({retries + 1} tries of {count_timeout_s:g} s)")
                    raise TransferError(f"{name} upload stopped at item {highest} of {len(items)} (numbered "
                                        f"from 0): the vehicle went silent ({retries} retries)", seq=highest)
                link.send(last)
                continue
            silent = 0
            if msg.get_type() == "MISSION_ACK":
                if msg.type == 0 and (highest == len(items) - 1 or not items):
                    return
                code = MAV_MISSION_RESULT.get(msg.type, str(msg.type))
                where = f" at item {highest}" if highest >= 0 else ""
                raise TransferError(f"{name} upload refused by the vehicle: {code}{where}", code=code,
                                    seq=highest if highest >= 0 else None)
            seq = msg.seq
            if not 0 <= seq < len(items):
                raise TransferError(f"{name} upload: the vehicle asked for item {seq} of {len(items)}")
            highest = max(highest, seq)
            last = _encode(link, items[seq])
            link.send(last)
            timeout = item_timeout_s * 2  # the vehicle re-requests after its own item timeout
    finally:
        link.release(waiter)


def clear(link: VehicleLink, mission_type: int = 0, *, timeout_s: float = 1.5, retries: int = 3) -> None:
    """MISSION_CLEAR_ALL, answered by MISSION_ACK; :class:`TransferError` on refusal or silence.

    PX4 checks a mission only when its list changes (its ``mission_id``, the CRC of the items): an
    identical list uploaded again after a check that failed for want of time (a dataman timeout under
    load) is never checked again. Clearing first makes the next upload a change."""
    name = _MISSION_TYPE_NAMES.get(mission_type, str(mission_type))
    waiter = link.expect({"MISSION_ACK"}, lambda m: getattr(m, "mission_type", 0) == mission_type)
    try:
        for _ in range(retries + 1):
            link.send(link.mav.mission_clear_all_encode(link.target_system, link.target_component,
                                                        mission_type))
            msg = link.wait(waiter, timeout_s)
            if msg is None:
                continue
            if msg.type != 0:
                code = MAV_MISSION_RESULT.get(msg.type, str(msg.type))
                raise TransferError(f"{name} clear refused by the vehicle: {code}", code=code)
            return
        raise TransferError(f"{name} clear: no answer to MISSION_CLEAR_ALL ({retries + 1} tries of "
                            f"{timeout_s:g} s)")
    finally:
        link.release(waiter)


def download(link: VehicleLink, mission_type: int = 0, *, timeout_s: float = 1.5,
             item_timeout_s: float = 0.25, retries: int = 5) -> list[MavItem]:
    """Read the vehicle's ``mission_type`` list back."""
    name = _MISSION_TYPE_NAMES.get(mission_type, str(mission_type))
    sys_id, comp_id = link.target_system, link.target_component
    count_msg = None
    for _ in range(retries + 1):
        waiter = link.expect({"MISSION_COUNT"}, lambda m: getattr(m, "mission_type", 0) == mission_type)
        try:
            link.send(link.mav.mission_request_list_encode(sys_id, comp_id, mission_type))
            count_msg = link.wait(waiter, timeout_s)
        finally:
            link.release(waiter)
        if count_msg is not None:
            break
    if count_msg is None:
        raise TransferError(f"{name} download: no MISSION_COUNT within {retries + 1} tries")
    items: list[MavItem] = []
    for seq in range(count_msg.count):
        got = None

        def wanted(m: Any, s: int = seq) -> bool:
            return bool(m.seq == s and getattr(m, "mission_type", 0) == mission_type)

        for _ in range(retries + 1):
            waiter = link.expect({"MISSION_ITEM_INT", "MISSION_ITEM"}, wanted)
            try:
                link.send(link.mav.mission_request_int_encode(sys_id, comp_id, seq, mission_type))
                got = link.wait(waiter, item_timeout_s)
            finally:
                link.release(waiter)
            if got is not None:
                break
        if got is None:
            raise TransferError(f"{name} download: item {seq} of {count_msg.count} never came", seq=seq)
        items.append(_decode(got, mission_type))
    link.send(link.mav.mission_ack_encode(sys_id, comp_id, 0, mission_type))
    return items


def items_differ(sent: Sequence[MavItem], read: Sequence[MavItem]) -> list[str]:
    """Differences between an uploaded and a downloaded list (float32 and degE7 resolution allowed)."""
    problems: list[str] = []
    if len(sent) != len(read):
        return [f"the vehicle holds {len(read)} items, {len(sent)} were sent"]

    def same(a: float | None, b: float | None, tol: float) -> bool:
        if a is None or b is None:
            return a is None and b is None
        return abs(a - b) <= tol * max(1.0, abs(a))

    for a, b in zip(sent, read, strict=True):
        if (a.command, canonical_frame(a.frame)) != (b.command, canonical_frame(b.frame)):
            problems.append(f"item {a.seq}: command/frame {a.command}/{a.frame} read back as "
                            f"{b.command}/{b.frame}")
            continue
        if a.mission_type == 0 and a.autocontinue != b.autocontinue:  # fence and rally points have none
            problems.append(f"item {a.seq}: autocontinue {a.autocontinue} read back as {b.autocontinue}")
        for field in ("param1", "param2", "param3", "param4", "z"):
            if not same(getattr(a, field), getattr(b, field), 1e-6):
                problems.append(f"item {a.seq}: {field} {getattr(a, field)} read back as {getattr(b, field)}")
        for field in ("x", "y"):
            tol = 1.5e-7 if a.frame in _GLOBAL_FRAMES else 0.5
            if abs(getattr(a, field) - getattr(b, field)) > tol:
                problems.append(f"item {a.seq}: {field} {getattr(a, field)} read back as {getattr(b, field)}")
    return problems


def upload_verified(link: VehicleLink, items: Sequence[MavItem], mission_type: int = 0,
                    *, attempts: int = 2) -> float:
    """Upload, download and compare; retry a transfer that failed in transit. Returns the seconds taken.

    A refusal by the vehicle (a MISSION_ACK error) is not retried: it would be refused again; a
    transfer the vehicle cancelled after its own retries ran out (lossy link) is.
    """
    started = time.monotonic()
    errors: list[TransferError] = []
    for _ in range(attempts):
        try:
            upload(link, items, mission_type)
            try:
                problems = items_differ(items, download(link, mission_type))
            except TransferError as exc:
                raise TransferError(f"the upload went through, reading it back failed: {exc}", exc.code,
                                    exc.seq) from None
        except TransferError as exc:
            if exc.code is not None and exc.code not in _RETRYABLE:
                raise
            errors.append(exc)
            age = link.heartbeat_age_s()
            if exc.code is None and (age is None or age > _LINK_SILENT_S):
                silent = "never heard" if age is None else f"silent for {age:.1f} s"
                raise TransferError(f"{exc}; the vehicle's heartbeat is {silent} too: the link is down",
                                    exc.code, exc.seq) from None
            continue
        if not problems:
            return time.monotonic() - started
        errors.append(TransferError("the mission read back differs from the upload: "
                                    + "; ".join(problems[:5])))
    if not errors:
        raise TransferError(f"upload: {attempts} attempts asked for, none made")
    furthest = max(errors, key=lambda e: -1 if e.seq is None else e.seq)
    raise TransferError(f"{furthest} (after {len(errors)} attempts)", furthest.code, furthest.seq)
