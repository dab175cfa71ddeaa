"""The fault-injecting UDP relay on loopback: what it counts, cuts and drops is what crossed the link."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import pytest
from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink2

from shared.netem import TO_GROUND, TO_VEHICLE, LossyRelay, free_udp_port, mavlink_msg_ids

V2 = mavlink2.MAVLink(None, srcSystem=1, srcComponent=1)
V1 = mavlink1.MAVLink(None, srcSystem=1, srcComponent=1)


def heartbeat() -> bytes:
    return bytes(mavlink2.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(V2))


def mission_item(seq: int) -> bytes:
    return bytes(
        mavlink2.MAVLink_mission_item_int_message(1, 1, seq, 3, 16, 0, 1, 0, 0, 0, 0, 1, 2, 3.0, 0).pack(V2)
    )


def test_message_ids_of_mavlink_1_and_2_frames_and_garbage() -> None:
    v1 = bytes(mavlink1.MAVLink_heartbeat_message(2, 12, 0, 0, 3, 3).pack(V1))
    captured = bytes(
        mavlink2.MAVLink_camera_image_captured_message(0, 0, 0, 0, 0, 0, 0, [1, 0, 0, 0], 7, 1, b"x").pack(V2)
    )
    assert mavlink_msg_ids(heartbeat()) == (0,)
    assert mavlink_msg_ids(captured) == (263,), "a 24-bit message id"
    assert mavlink_msg_ids(heartbeat() + mission_item(0)) == (0, 73)
    assert mavlink_msg_ids(v1) == (0,)
    assert mavlink_msg_ids(b"\x00garbage") == ()
    assert mavlink_msg_ids(b"\xfd\x01") == (), "a truncated header is no frame"


@pytest.fixture
def ends() -> Iterator[tuple[LossyRelay, socket.socket, socket.socket]]:
    ground = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    ground.bind(("127.0.0.1", 0))
    ground.settimeout(1.0)
    relay_port = free_udp_port()
    relay = LossyRelay(relay_port, ground.getsockname()[1])
    vehicle = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    vehicle.bind(("127.0.0.1", 0))
    vehicle.settimeout(1.0)
    vehicle.connect(("127.0.0.1", relay_port))
    try:
        yield relay, vehicle, ground
    finally:
        relay.close()
        vehicle.close()
        ground.close()


def wait_count(relay: LossyRelay, msg_id: int, direction: str, n: int, delivered: bool = True) -> None:
    deadline = time.monotonic() + 5.0
    while relay.frames(msg_id, direction, delivered=delivered) < n:  # type: ignore[arg-type]
        assert time.monotonic() < deadline, f"{n} frames of {msg_id} {direction} within 5 s"
        time.sleep(0.01)


def test_frames_are_relayed_both_ways_and_counted(ends) -> None:
    relay, vehicle, ground = ends
    vehicle.send(heartbeat())
    data, relay_address = ground.recvfrom(65535)
    assert mavlink_msg_ids(data) == (0,)
    ground.sendto(mission_item(0), relay_address)
    assert mavlink_msg_ids(vehicle.recv(65535)) == (73,)
    assert relay.frames(0, TO_GROUND) == 1 and relay.frames(73, TO_VEHICLE) == 1
    assert relay.frames(73, TO_GROUND) == 0


def test_cut_after_a_number_of_items_silences_both_ways_until_restored(ends) -> None:
    relay, vehicle, ground = ends
    vehicle.send(heartbeat())
    _, relay_address = ground.recvfrom(65535)
    relay.cut_after(73, 2)
    for seq in range(4):
        ground.sendto(mission_item(seq), relay_address)
    assert [mavlink_msg_ids(vehicle.recv(65535)) for _ in range(2)] == [(73,), (73,)]
    wait_count(relay, 73, TO_VEHICLE, 4, delivered=False)
    assert relay.is_cut and relay.frames(73, TO_VEHICLE) == 2
    vehicle.send(heartbeat())
    wait_count(relay, 0, TO_GROUND, 2, delivered=False)
    assert relay.frames(0, TO_GROUND) == 1, "the cut holds the other way too"
    relay.restore()
    vehicle.send(heartbeat())
    assert mavlink_msg_ids(ground.recv(65535)) == (0,)


def test_a_drop_rule_loses_only_what_it_picks(ends) -> None:
    relay, vehicle, ground = ends
    relay.drop = lambda direction, ids: direction == TO_GROUND and 73 in ids
    vehicle.send(mission_item(5))
    vehicle.send(heartbeat())
    assert mavlink_msg_ids(ground.recv(65535)) == (0,)
    assert relay.frames(73, TO_GROUND, delivered=False) == 1 and relay.frames(73, TO_GROUND) == 0
    assert relay.dropped == 1
