"""pymavlink as ground software against a real UDP vehicle: WPL upload with mavwp, malformed input."""

from __future__ import annotations

import os
import socket
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil, mavwp

WPL = """QGC WPL 110
0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488.0\t1
1\t0\t3\t22\t0\t0\t0\t0\t0\t0\t10.0\t1
2\t0\t3\t16\t0\t0\t0\tnan\t47.3979\t8.5456\t10.0\t1
3\t0\t2\t2000\t0\t2\t3\t0\t0\t0\t0\t1
4\t0\t3\t16\t2\t0\t0\tnan\t47.3979\t8.5459\t15.0\t1
5\t0\t3\t21\t0\t0\t0\tnan\t47.397742\t8.545594\t0.0\t1
"""


def _connect(port: int) -> Any:
    return mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)


def _wait(
    conn: Any,
    types: str | list[str],
    timeout_s: float,
    what: str,
    cond: Callable[[Any], bool] = lambda m: True,
) -> Any:
    deadline = time.monotonic() + timeout_s
    last = None
    while time.monotonic() < deadline:
        msg = conn.recv_match(type=types, blocking=True, timeout=0.2)
        if msg is None:
            continue
        last = msg
        if cond(msg):
            return msg
    raise AssertionError(f"{what} not seen within {timeout_s:g} s (last {types}: {last})")


def test_wpl_file_uploaded_with_mavwp_and_read_back(vehicle_factory: Any, tmp_path: Path) -> None:
    path = tmp_path / "mission.waypoints"
    path.write_text(WPL)
    loader = mavwp.MAVWPLoader(target_system=33, target_component=1)
    assert loader.load(str(path)) == 6
    with vehicle_factory(instance=32, system_id=33, speed_factor=2.0) as vehicle:
        conn = _connect(vehicle.config.resolved_api_port)
        try:
            hb = _wait(conn, "HEARTBEAT", 5.0, "autopilot heartbeat", lambda m: m.get_srcComponent() == 1)
            assert hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
            conn.target_system, conn.target_component = 33, 1
            conn.waypoint_count_send(loader.count())
            sent = set()
            ack = None
            deadline = time.monotonic() + 10.0
            while ack is None and time.monotonic() < deadline:
                msg = conn.recv_match(
                    type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"], blocking=True, timeout=0.5
                )
                if msg is None:
                    continue
                if msg.get_type() == "MISSION_ACK":
                    ack = msg
                    break
                conn.mav.send(loader.wp(msg.seq))
                sent.add(msg.seq)
            assert ack is not None, f"no MISSION_ACK within 10 s (items sent: {sorted(sent)})"
            assert ack.type == mavutil.mavlink.MAV_MISSION_ACCEPTED, f"upload refused with {ack.type}"
            assert sent == set(range(6))
            # read it back with the float protocol mavwp speaks
            conn.waypoint_request_list_send()
            count = _wait(conn, "MISSION_COUNT", 5.0, "MISSION_COUNT").count
            assert count == 6
            for seq in range(count):
                conn.waypoint_request_send(seq)
                item = _wait(conn, "MISSION_ITEM", 5.0, f"MISSION_ITEM {seq}", lambda m, s=seq: m.seq == s)
                want = loader.wp(seq)
                assert item.command == want.command and item.frame == want.frame
                # float32 on the wire
                assert abs(item.x - want.x) < 1e-5 and abs(item.y - want.y) < 1e-5, (seq, item, want)
                assert abs(item.z - want.z) < 1e-3, (seq, item.z, want.z)
            conn.mav.mission_ack_send(33, 1, 0)
        finally:
            conn.close()


def test_malformed_and_unknown_input_is_survived(vehicle_factory: Any) -> None:
    with vehicle_factory(instance=33, speed_factor=2.0) as vehicle:
        conn = _connect(vehicle.config.resolved_api_port)
        try:
            _wait(conn, "HEARTBEAT", 5.0, "first heartbeat")
            vehicle_addr = ("127.0.0.1", vehicle.config.resolved_api_local_port)
            junk = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            try:
                payloads = [
                    b"",
                    os.urandom(300),
                    b"\xfd" + os.urandom(40),  # MAVLink 2 magic, garbage behind it
                    b"\xfd\x09\x00\x00\x00\xff\xbe\x39\x30\x00" + b"\x00" * 11,  # unknown id 12345, bad CRC
                    b"\xfe\x09\x00\xff\xbe\x00" + b"\x00" * 11,  # MAVLink 1 frame with bad CRC
                    b"\xfd\xff" + b"\x00" * 400,  # length beyond the datagram
                ]
                for p in payloads * 20:
                    junk.sendto(p, vehicle_addr)
            finally:
                junk.close()
            conn.target_system = vehicle.config.resolved_system_id
            conn.mav.command_long_send(conn.target_system, 1, 31337, 0, 0, 0, 0, 0, 0, 0, 0)
            ack = _wait(
                conn, "COMMAND_ACK", 5.0, "COMMAND_ACK for an unknown command", lambda m: m.command == 31337
            )
            assert ack.result == mavutil.mavlink.MAV_RESULT_UNSUPPORTED
            # a mission item out of order and an unsupported one: proper acks, then a good upload still works
            conn.mav.mission_count_send(conn.target_system, 1, 2, 0)
            _wait(conn, "MISSION_REQUEST_INT", 5.0, "request for item 0", lambda m: m.seq == 0)
            conn.mav.mission_item_int_send(conn.target_system, 1, 0, 2, 115, 0, 1, 90, 0, 0, 0, 0, 0, 0, 0)
            ack = _wait(conn, "MISSION_ACK", 5.0, "MISSION_ACK for CONDITION_YAW")
            assert ack.type == mavutil.mavlink.MAV_MISSION_UNSUPPORTED
            conn.mav.mission_count_send(conn.target_system, 1, 1, 0)
            _wait(conn, "MISSION_REQUEST_INT", 5.0, "request for item 0 of the retry", lambda m: m.seq == 0)
            conn.mav.mission_item_int_send(
                conn.target_system, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 473977420, 85455940, 10, 0
            )
            ack = _wait(conn, "MISSION_ACK", 5.0, "MISSION_ACK of the good upload")
            assert ack.type == mavutil.mavlink.MAV_MISSION_ACCEPTED
            _wait(conn, "HEARTBEAT", 5.0, "heartbeat after the junk")
            assert vehicle.thread.is_alive()
        finally:
            conn.close()
