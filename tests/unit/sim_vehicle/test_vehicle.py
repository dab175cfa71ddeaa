"""The socket-free vehicle: identity, parameters, telemetry, a whole mission, and hostile input."""

from __future__ import annotations

import ast
import pathlib
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from services.sim_vehicle.params import decode_value
from services.sim_vehicle.vehicle import SimVehicle, SimVehicleConfig

PKG = pathlib.Path(__file__).resolve().parents[3] / "services" / "sim_vehicle"
LAT, LON = int(47.397742e7), int(8.545594e7)


def _run(v: SimVehicle, seconds: float) -> list[Any]:
    out = []
    for _ in range(int(seconds * v.config.physics_rate_hz)):
        out += [o.message for o in v.step(time.monotonic())]
    return out


def _feed(v: SimVehicle, received: Callable[..., Any], msg: Any) -> list[Any]:
    v.handle(1, received(msg), time.monotonic())
    return [o.message for o in v.step(time.monotonic())]


def test_identity_is_px4_quadrotor_with_instance_defaults() -> None:
    cfg = SimVehicleConfig(instance=3)
    assert (cfg.resolved_system_id, cfg.resolved_api_port, cfg.gcs_port) == (4, 14543, 14550)
    v = SimVehicle(cfg)
    hb = [m for m in _run(v, 2.1) if m.get_type() == "HEARTBEAT"]
    ap = [m for m in hb if m.autopilot == mavlink.MAV_AUTOPILOT_PX4]
    assert len(ap) == 2 * 3  # two links, 1 Hz (t = 0.02, 1.02, 2.02)
    assert ap[0].type == mavlink.MAV_TYPE_QUADROTOR
    assert ap[0].custom_mode == (4 << 16) | (3 << 24)  # AUTO.LOITER
    assert any(m.type == mavlink.MAV_TYPE_CAMERA for m in hb)


def test_default_telemetry_set_and_rates() -> None:
    v = SimVehicle(SimVehicleConfig())
    msgs = _run(v, 10.0)
    kinds = {m.get_type() for m in msgs}
    expected = {
        "GLOBAL_POSITION_INT",
        "LOCAL_POSITION_NED",
        "ATTITUDE",
        "ATTITUDE_QUATERNION",
        "GPS_RAW_INT",
        "SYS_STATUS",
        "BATTERY_STATUS",
        "EXTENDED_SYS_STATE",
        "HOME_POSITION",
        "VFR_HUD",
        "ALTITUDE",
        "MISSION_CURRENT",
        "STATUSTEXT",
    }
    assert expected <= kinds, expected - kinds
    gpi = sum(m.get_type() == "GLOBAL_POSITION_INT" for m in msgs)
    assert 900 <= gpi <= 1002  # 50 Hz on each of two links for 10 s
    t = [m.time_boot_ms for m in msgs if m.get_type() == "GLOBAL_POSITION_INT"]
    assert t[-1] == 10_000  # simulated time


def test_parameter_protocol(received: Callable[..., Any]) -> None:
    v = SimVehicle(SimVehicleConfig(params={"MPC_XY_CRUISE": 8.0}))
    out = _feed(v, received, mavlink.MAVLink_param_request_list_message(1, 1))
    values = [m for m in out if m.get_type() == "PARAM_VALUE"]
    assert len(values) == len(v.params) and values[0].param_count == len(v.params)
    out = _feed(v, received, mavlink.MAVLink_param_request_read_message(1, 1, b"MPC_XY_CRUISE", -1))
    assert [m.param_value for m in out if m.get_type() == "PARAM_VALUE"] == [8.0]
    out = _feed(v, received, mavlink.MAVLink_param_set_message(1, 1, b"NAV_ACC_RAD", 3.5, 9))
    assert [m.param_value for m in out if m.get_type() == "PARAM_VALUE"] == [3.5]
    assert v.params["NAV_ACC_RAD"] == 3.5
    spec = v.params.spec("NAV_DLL_ACT")
    assert spec is not None
    from services.sim_vehicle.params import encode_value

    out = _feed(
        v, received, mavlink.MAVLink_param_set_message(1, 1, b"NAV_DLL_ACT", encode_value(spec, 2), 6)
    )
    echo = next(m for m in out if m.get_type() == "PARAM_VALUE")
    assert decode_value(spec, echo.param_value) == 2.0 and v.params["NAV_DLL_ACT"] == 2
    out = _feed(v, received, mavlink.MAVLink_param_set_message(1, 1, b"NO_SUCH", 1.0, 9))
    assert any(m.get_type() == "STATUSTEXT" for m in out)


def test_mission_flown_end_to_end_without_sockets(received: Callable[..., Any]) -> None:
    v = SimVehicle(SimVehicleConfig(speed_factor=0))
    _run(v, 1.5)
    items = [
        (22, 6, 0, 0, 10.0),
        (16, 6, LAT + 2000, LON, 10.0),
        (2000, 2, 0, 0, 0.0),
        (21, 6, LAT, LON, 0.0),
    ]
    _feed(v, received, mavlink.MAVLink_mission_count_message(1, 1, len(items), 0))
    for i, (c, f, x, y, z) in enumerate(items):
        p2 = 0.0
        out = _feed(
            v,
            received,
            mavlink.MAVLink_mission_item_int_message(1, 1, i, f, c, 0, 1, 0, p2, 0, float("nan"), x, y, z, 0),
        )
    assert [m.type for m in out if m.get_type() == "MISSION_ACK"] == [0]
    acks = _feed(v, received, mavlink.MAVLink_command_long_message(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0))
    assert [m.result for m in acks if m.get_type() == "COMMAND_ACK"] == [0]
    acks = _feed(v, received, mavlink.MAVLink_command_long_message(1, 1, 176, 0, 1, 4, 4, 0, 0, 0, 0))
    assert [m.result for m in acks if m.get_type() == "COMMAND_ACK"] == [0]
    reached: list[int] = []
    captures = []
    for _ in range(120):
        for m in _run(v, 1.0):
            if m.get_type() == "MISSION_ITEM_REACHED" and (not reached or reached[-1] != m.seq):
                reached.append(m.seq)
            if m.get_type() == "CAMERA_IMAGE_CAPTURED":
                captures.append(m)
        if not v.nav.armed:
            break
    assert reached == [0, 1, 2, 3]
    assert not v.nav.armed and v.state().mission_finished
    assert (
        captures
        and abs(captures[0].lat - (LAT + 2000)) < 300
        and abs(captures[0].relative_alt - 10_000) < 1000
    )


def test_hostile_input_never_raises_and_vehicle_keeps_running(received: Callable[..., Any]) -> None:
    v = SimVehicle(SimVehicleConfig())
    nasty = [
        mavlink.MAVLink_command_long_message(1, 1, 176, 0, float("nan"), float("inf"), -1, 0, 0, 0, 0),
        mavlink.MAVLink_command_int_message(
            1, 1, 0, 9999, 0, 0, float("nan"), 0, 0, 0, 2**31 - 1, -(2**31), float("inf")
        ),
        mavlink.MAVLink_mission_item_int_message(1, 1, 5, 6, 16, 0, 1, 0, 0, 0, 0, 0, 0, 0, 0),  # unsolicited
        mavlink.MAVLink_mission_count_message(1, 1, 65535, 7),  # unknown mission type
        mavlink.MAVLink_mission_request_int_message(1, 1, 9, 0),  # nothing to send
        mavlink.MAVLink_param_request_read_message(1, 1, b"", 9999),
        mavlink.MAVLink_set_mode_message(1, 1, 0xFFFFFFFF),
        mavlink.MAVLink_command_long_message(1, 100, 2000, 0, 0, float("nan"), -5, 0, 0, 0, 0),
    ]
    results = []
    for msg in nasty:
        results += [m for m in _feed(v, received, msg) if m.get_type() in ("COMMAND_ACK", "MISSION_ACK")]
    assert [m.get_type() for m in results] == [
        "COMMAND_ACK",
        "COMMAND_ACK",
        "MISSION_ACK",
        "MISSION_ACK",
        "MISSION_ACK",
        "COMMAND_ACK",
    ]
    assert all(m.result != 0 for m in results if m.get_type() == "COMMAND_ACK")
    assert all(m.type != 0 for m in results if m.get_type() == "MISSION_ACK")
    assert any(m.get_type() == "HEARTBEAT" for m in _run(v, 1.0))


def test_pure_modules_import_neither_zenoh_nor_pymavlink() -> None:
    pure = [
        "params",
        "dynamics",
        "navigator",
        "clock",
        "geo",
        "mission_items",
        "telemetry",
        "commands",
    ]
    camera = PKG.parents[1] / "shared" / "mavlink" / "camera.py"  # the camera model it shares
    for path in [*(PKG / f"{name}.py" for name in pure), camera]:
        name = path.stem
        tree = ast.parse(path.read_text())
        imported = {a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
        imported |= {n.module or "" for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        bad = {
            m
            for m in imported
            if m.split(".")[0] in ("zenoh", "pymavlink", "socket") or m.startswith("shared.bus")
        }
        assert not bad, f"{name}.py imports {bad}"
    for path in PKG.glob("*.py"):
        if path.name != "mavlink_link.py":
            assert "import socket" not in path.read_text(), f"{path.name} opens sockets"
