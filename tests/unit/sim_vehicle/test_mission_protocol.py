"""Mission microservice state machine: upload, download, clear, set-current, errors, timeouts, recovery."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from services.sim_vehicle.mission_items import FRAME, MISSION_RESULT, MISSION_TYPE, MissionItem
from services.sim_vehicle.mission_protocol import ITEM_TIMEOUT_S, RETRIES, TRANSFER_TIMEOUT_S, MissionProtocol
from shared.mavlink.commands import MavCmd

LAT, LON = 473977420, 85455940


class Store:
    def __init__(self) -> None:
        self.stored: list[tuple[int, list[MissionItem]]] = []
        self.current = 0

    def on_stored(self, mtype: int, items: list[MissionItem]) -> None:
        self.stored.append((mtype, items))

    def set_current(self, seq: int) -> bool:
        n = len(self.stored[-1][1]) if self.stored else 0
        if 0 <= seq < n:
            self.current = seq
            return True
        return False


@pytest.fixture
def proto() -> tuple[MissionProtocol, Store]:
    store = Store()
    return MissionProtocol(1, 1, store.on_stored, store.set_current, lambda: store.current), store


def _wp(
    seq: int, mtype: int = 0, command: int = MavCmd.NAV_WAYPOINT, frame: int = FRAME.GLOBAL_RELATIVE_ALT_INT
) -> Any:
    return mavlink.MAVLink_mission_item_int_message(
        1, 1, seq, frame, command, 0, 1, 0, 0, 0, float("nan"), LAT + seq * 100, LON, 10.0, mtype
    )


def _types(msgs: list[Any]) -> list[str]:
    return [m.get_type() for m in msgs]


def test_upload_requests_each_item_then_acks_accepted(proto: Any, received: Callable[..., Any]) -> None:
    p, store = proto
    out = p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    assert _types(out) == ["MISSION_REQUEST_INT"] and out[0].seq == 0
    assert (out[0].target_system, out[0].target_component) == (255, 190)
    for seq in range(3):
        out = p.handle(received(_wp(seq)), 0.01 * seq)
    assert _types(out) == ["MISSION_ACK"] and out[0].type == MISSION_RESULT.ACCEPTED
    assert store.stored[-1][0] == MISSION_TYPE.MISSION and len(store.stored[-1][1]) == 3
    assert p.opaque_ids[0] != 0


def test_out_of_order_item_is_re_requested(proto: Any, received: Callable[..., Any]) -> None:
    p, _ = proto
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    p.handle(received(_wp(0)), 0.0)
    out = p.handle(received(_wp(2)), 0.0)
    assert _types(out) == ["MISSION_REQUEST_INT"] and out[0].seq == 1
    out = p.handle(received(_wp(0)), 0.0)  # duplicate
    assert out[0].seq == 1


def test_unsupported_item_refused_with_code_and_old_mission_kept(
    proto: Any, received: Callable[..., Any]
) -> None:
    p, store = proto
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 1, 0)), 0.0)
    p.handle(received(_wp(0)), 0.0)
    before = len(store.stored)
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)), 1.0)
    p.handle(received(_wp(0)), 1.0)
    out = p.handle(received(_wp(1, command=MavCmd.CONDITION_YAW, frame=FRAME.MISSION)), 1.0)
    assert _types(out) == ["MISSION_ACK"] and out[0].type == MISSION_RESULT.UNSUPPORTED
    assert len(store.stored) == before and len(p.lists[0]) == 1
    assert p.transfer is None  # not stuck: a new upload starts cleanly
    out = p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 1, 0)), 2.0)
    assert _types(out) == ["MISSION_REQUEST_INT"]


def test_new_count_restarts_a_partial_upload(proto: Any, received: Callable[..., Any]) -> None:
    p, store = proto
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 5, 0)), 0.0)
    p.handle(received(_wp(0)), 0.0)
    p.handle(received(_wp(1)), 0.0)
    out = p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)), 0.1)
    assert out[0].seq == 0
    p.handle(received(_wp(0)), 0.1)
    out = p.handle(received(_wp(1)), 0.1)
    assert out[0].type == MISSION_RESULT.ACCEPTED and len(store.stored[-1][1]) == 2


def test_silent_ground_station_gets_retries_then_cancel(proto: Any, received: Callable[..., Any]) -> None:
    p, _ = proto
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    retries, t, final = 0, 0.0, []
    while t < 5.0:
        t += 0.05
        out = p.tick(t)
        retries += sum(m.get_type() == "MISSION_REQUEST_INT" for m in out)
        final += [m for m in out if m.get_type() == "MISSION_ACK"]
    assert retries == RETRIES
    assert len(final) == 1 and final[0].type == MISSION_RESULT.OPERATION_CANCELLED
    assert p.transfer is None
    assert ITEM_TIMEOUT_S < TRANSFER_TIMEOUT_S


def test_download_int_and_float_variants(proto: Any, received: Callable[..., Any]) -> None:
    p, _ = proto
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    p.handle(received(_wp(0)), 0.0)
    p.handle(received(_wp(1)), 0.0)
    out = p.handle(received(mavlink.MAVLink_mission_request_list_message(1, 1, 0)), 1.0)
    assert _types(out) == ["MISSION_COUNT"] and out[0].count == 2
    out = p.handle(received(mavlink.MAVLink_mission_request_int_message(1, 1, 1, 0)), 1.0)
    assert out[0].get_type() == "MISSION_ITEM_INT" and out[0].x == LAT + 100
    out = p.handle(received(mavlink.MAVLink_mission_request_message(1, 1, 0, 0)), 1.0)
    assert out[0].get_type() == "MISSION_ITEM" and abs(out[0].x - LAT * 1e-7) < 1e-6 and out[0].current == 1
    out = p.handle(received(mavlink.MAVLink_mission_request_int_message(1, 1, 7, 0)), 1.0)
    assert out[0].get_type() == "MISSION_ACK" and out[0].type == MISSION_RESULT.INVALID_SEQUENCE
    p.handle(received(mavlink.MAVLink_mission_ack_message(1, 1, 0, 0)), 1.0)
    assert p.transfer is None


def test_clear_set_current_and_no_space(proto: Any, received: Callable[..., Any]) -> None:
    p, store = proto
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 2, 0)), 0.0)
    p.handle(received(_wp(0)), 0.0)
    p.handle(received(_wp(1)), 0.0)
    out = p.handle(received(mavlink.MAVLink_mission_set_current_message(1, 1, 1)), 0.0)
    assert out[0].get_type() == "MISSION_CURRENT" and out[0].seq == 1 and out[0].total == 2
    out = p.handle(received(mavlink.MAVLink_mission_set_current_message(1, 1, 5)), 0.0)
    assert out[0].type == MISSION_RESULT.INVALID_SEQUENCE
    out = p.handle(received(mavlink.MAVLink_mission_clear_all_message(1, 1, 0)), 0.0)
    assert out[0].type == MISSION_RESULT.ACCEPTED and p.lists[0] == [] and store.stored[-1] == (0, [])
    out = p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 100_00, 0)), 0.0)
    assert out[0].type == MISSION_RESULT.NO_SPACE


def test_fence_and_rally_are_separate_lists(proto: Any, received: Callable[..., Any]) -> None:
    p, _ = proto
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 1, MISSION_TYPE.RALLY)), 0.0)
    out = p.handle(received(_wp(0, MISSION_TYPE.RALLY, command=MavCmd.NAV_RALLY_POINT)), 0.0)
    assert out[0].type == MISSION_RESULT.ACCEPTED and out[0].mission_type == MISSION_TYPE.RALLY
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 1, MISSION_TYPE.FENCE)), 0.0)
    out = p.handle(received(_wp(0, MISSION_TYPE.FENCE)), 0.0)  # a waypoint is not a fence item
    assert out[0].type == MISSION_RESULT.UNSUPPORTED
    assert len(p.lists[MISSION_TYPE.RALLY]) == 1 and p.lists[MISSION_TYPE.MISSION] == []


def test_messages_for_another_system_are_ignored(proto: Any, received: Callable[..., Any]) -> None:
    p, _ = proto
    assert p.handle(received(mavlink.MAVLink_mission_count_message(9, 1, 2, 0)), 0.0) == []
    out = p.handle(received(_wp(0)), 0.0)  # unsolicited item
    assert out[0].type == MISSION_RESULT.ERROR


def test_the_last_item_sent_again_gets_the_final_ack_again(proto: Any, received: Callable[..., Any]) -> None:
    """PX4 (mavlink_mission.cpp, IDLE): an item one before the finished transfer's count is a ground station
    that lost the final ack and sent the last item again: ACCEPTED again, nothing stored twice. Any other
    item outside a transfer is still an error."""
    p, store = proto
    p.handle(received(mavlink.MAVLink_mission_count_message(1, 1, 3, 0)), 0.0)
    for seq in range(3):
        p.handle(received(_wp(seq)), 0.01 * seq)
    again = p.handle(received(_wp(2)), 0.5)
    assert _types(again) == ["MISSION_ACK"] and again[0].type == MISSION_RESULT.ACCEPTED
    assert len(store.stored) == 1
    assert p.handle(received(_wp(1)), 0.6)[0].type == MISSION_RESULT.ERROR
    assert p.handle(received(_wp(2, MISSION_TYPE.FENCE)), 0.7)[0].type == MISSION_RESULT.ERROR
