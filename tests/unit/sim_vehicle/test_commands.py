"""Command handling: results per state, stream control, camera component."""

from __future__ import annotations

import numpy as np

from services.sim_vehicle.commands import CAMERA_COMPONENT_ID, CommandHandler
from services.sim_vehicle.dynamics import Dynamics
from services.sim_vehicle.navigator import ACK, FlightMode, Home, Navigator
from services.sim_vehicle.params import ParamTable
from services.sim_vehicle.telemetry import GCS_RATES_HZ, MSG_ID, StreamScheduler
from shared.mavlink.camera import Camera, CameraPose
from shared.mavlink.commands import MavCmd

NAN = float("nan")


def _handler() -> tuple[CommandHandler, StreamScheduler]:
    nav = Navigator(Dynamics(np.random.default_rng(0)), ParamTable(), Home(47.4, 8.5, 488.0))
    nav.home_set = True
    return CommandHandler(nav, Camera(), lambda: nav.now_s), StreamScheduler(GCS_RATES_HZ)


def _p(*values: float) -> tuple[float, float, float, float, float, float, float]:
    v = [*values, *([0.0] * (7 - len(values)))]
    return tuple(v)  # type: ignore[return-value]


def test_unknown_and_malformed_commands_are_nacked() -> None:
    h, s = _handler()
    assert h.handle(1, 31337, _p(), s).result == ACK.UNSUPPORTED
    assert h.handle(1, MavCmd.COMPONENT_ARM_DISARM, _p(7.0), s).result == ACK.DENIED
    assert h.handle(1, MavCmd.DO_SET_MODE, _p(1, 99, 0), s).result == ACK.UNSUPPORTED
    assert h.handle(1, MavCmd.SET_MESSAGE_INTERVAL, _p(NAN, 1000), s).result == ACK.DENIED
    assert h.handle(1, MavCmd.REQUEST_MESSAGE, _p(NAN), s).result == ACK.DENIED
    assert h.handle(42, MavCmd.COMPONENT_ARM_DISARM, _p(1.0), s).result is None  # another component's


def test_arm_set_mode_and_force_disarm() -> None:
    h, s = _handler()
    assert h.handle(1, MavCmd.COMPONENT_ARM_DISARM, _p(1.0), s).result == ACK.ACCEPTED
    assert h.handle(1, MavCmd.DO_SET_MODE, _p(1, 4, 2), s).result == ACK.ACCEPTED
    assert h.nav.mode is FlightMode.TAKEOFF
    h.nav.dyn.on_ground = False  # pretend it is flying
    assert h.handle(1, MavCmd.COMPONENT_ARM_DISARM, _p(0.0), s).result == ACK.DENIED
    assert h.handle(1, MavCmd.COMPONENT_ARM_DISARM, _p(0.0, 21196.0), s).result == ACK.ACCEPTED


def test_stream_control_and_one_shot_requests() -> None:
    h, s = _handler()
    assert h.handle(1, MavCmd.SET_MESSAGE_INTERVAL, _p(MSG_ID.GPS_RAW_INT, 200_000), s).result == ACK.ACCEPTED
    assert s.interval_us(MSG_ID.GPS_RAW_INT) == 200_000
    out = h.handle(1, MavCmd.REQUEST_MESSAGE, _p(MSG_ID.AUTOPILOT_VERSION), s)
    assert out.result == ACK.ACCEPTED and out.replies[0].msg_id == MSG_ID.AUTOPILOT_VERSION
    assert h.handle(1, MavCmd.REQUEST_MESSAGE, _p(12345), s).result == ACK.DENIED


def test_camera_component_captures_by_interval_and_count() -> None:
    h, s = _handler()
    out = h.handle(CAMERA_COMPONENT_ID, MavCmd.REQUEST_CAMERA_INFORMATION, _p(1), s)
    assert out.result == ACK.ACCEPTED and out.replies[0].msg_id == MSG_ID.CAMERA_INFORMATION
    assert h.handle(CAMERA_COMPONENT_ID, MavCmd.IMAGE_START_CAPTURE, _p(0, 0.5, 3), s).result == ACK.ACCEPTED
    pose = CameraPose(47.4, 8.5, 500.0, 12.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0))
    shots = [c for i in range(100) for c in h.camera.step(i * 0.1, pose)]
    assert [c.image_index for c in shots] == [0, 1, 2]
    assert abs(shots[1].time_s - shots[0].time_s - 0.5) < 1e-9
    assert h.handle(CAMERA_COMPONENT_ID, MavCmd.IMAGE_START_CAPTURE, _p(0, -1.0, 0), s).result == ACK.DENIED
    assert h.handle(CAMERA_COMPONENT_ID, MavCmd.VIDEO_START_CAPTURE, _p(), s).result == ACK.ACCEPTED
    assert h.camera.video_recording
    assert h.handle(CAMERA_COMPONENT_ID, 31337, _p(), s).result == ACK.UNSUPPORTED


def test_gimbal_commands_clamp_and_keep_nan_axes() -> None:
    h, s = _handler()
    assert h.handle(1, MavCmd.DO_GIMBAL_MANAGER_PITCHYAW, _p(-120.0, NAN), s).result == ACK.ACCEPTED
    assert h.nav.gimbal_pitch_deg == -90.0 and h.nav.gimbal_yaw_deg == 0.0
    assert h.handle(1, MavCmd.DO_MOUNT_CONTROL, _p(-30.0, 0.0, 15.0), s).result == ACK.ACCEPTED
    assert (h.nav.gimbal_pitch_deg, h.nav.gimbal_yaw_deg) == (-30.0, 15.0)
