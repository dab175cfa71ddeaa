"""The onboard computer as a PX4 vehicle's MAVLink cameras: what PX4 v1.16 sends them (measured on its SITL's
camera link: a count-1 mission item as DO_DIGICAM_CONTROL to component 100, others as IMAGE_START_CAPTURE to
the component of param 1, each retransmitted with confirmation 1, 2, 3 until acknowledged) and what a MAVLink
camera answers (the camera protocol: COMMAND_ACK to the sender, geotagged CAMERA_IMAGE_CAPTURED)."""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from services.measurement.mavlink_camera import CameraComponents

PX4 = (7, 1)  # PX4 SITL instance 6: system 7, autopilot component 1
GCS = (255, 190)


def _from(message: Any, source: tuple[int, int]) -> Any:
    """A message as received: packed and parsed, with its source system and component."""
    link = mavlink.MAVLink(None, srcSystem=source[0], srcComponent=source[1])
    return link.decode(bytearray(message.pack(link)))


def _heartbeat() -> Any:
    return _from(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4,
                                                   0, 0, 3, 3), PX4)


def _position(t_s: float, lat: float = 40.453, lon: float = -3.727, alt_m: float = 685.0,
              rel_m: float = 30.0) -> Any:
    return _from(mavlink.MAVLink_global_position_int_message(round(t_s * 1000), round(lat * 1e7),
                                                             round(lon * 1e7), round(alt_m * 1000),
                                                             round(rel_m * 1000), 0, 0, 0, 0), PX4)


def _command(command: int, target: int, params: tuple[float, ...], source: tuple[int, int] = PX4,
             confirmation: int = 0) -> Any:
    p = (list(params) + [0.0] * 7)[:7]
    return _from(mavlink.MAVLink_command_long_message(PX4[0], target, command, confirmation, *p), source)


def _kinds(out: list[tuple[int, Any]]) -> list[tuple[int, str]]:
    return [(c, m.get_type()) for c, m in out]


@pytest.fixture
def cams() -> CameraComponents:
    c = CameraComponents((100, 101))
    assert c.handle(_command(2000, 100, (100, 0, 1))) == []  # nothing answered before the autopilot is known
    c.handle(_heartbeat())
    assert c.system_id == 7
    c.handle(_position(10.0))
    return c


def test_a_single_shot_item_arrives_as_digicam_control_and_is_taken_at_the_next_position(cams) -> None:
    out = cams.handle(_command(203, 100, (0, 0, 0, 0, 1)))  # PX4's conversion of IMAGE_START_CAPTURE count 1
    assert _kinds(out) == [(100, "COMMAND_ACK")]
    ack = out[0][1]
    assert (ack.command, ack.result, ack.target_system, ack.target_component) == (203, 0, 7, 1)
    shots = cams.handle(_position(10.2, lat=40.4531, rel_m=31.0))
    assert _kinds(shots) == [(100, "CAMERA_IMAGE_CAPTURED")]
    image = shots[0][1]
    # geotagged with the vehicle's estimate, on the vehicle's clock
    tag = (image.time_boot_ms, image.lat, image.relative_alt, image.image_index)
    assert tag == (10200, 404531000, 31000, 0)
    assert image.capture_result == 1
    assert cams.handle(_position(10.4)) == []


def test_a_counted_sequence_goes_to_the_component_named_and_keeps_its_own_indices(cams) -> None:
    out = cams.handle(_command(2000, 101, (101, 0.5, 3)))
    assert _kinds(out) == [(101, "COMMAND_ACK")] and out[0][1].result == 0
    taken = []
    for k in range(1, 12):
        taken += cams.handle(_position(10.0 + 0.2 * k))
    assert [(c, m.image_index, m.time_boot_ms) for c, m in taken] == [(101, 0, 10200), (101, 1, 10800),
                                                                      (101, 2, 11400)]
    cams.handle(_command(203, 100, (0, 0, 0, 0, 1)))
    first_of_100 = cams.handle(_position(13.0))
    assert [(c, m.image_index) for c, m in first_of_100] == [(100, 0)]


def test_a_retransmission_is_acknowledged_but_not_done_again(cams) -> None:
    cams.handle(_command(203, 100, (0, 0, 0, 0, 1)))
    again = cams.handle(_command(203, 100, (0, 0, 0, 0, 1), confirmation=1))  # our ack was lost
    assert _kinds(again) == [(100, "COMMAND_ACK")] and again[0][1].result == 0
    assert len(cams.handle(_position(10.2))) == 1
    cams.handle(_command(203, 100, (0, 0, 0, 0, 1)))  # the next item of the mission: a new shot
    assert len(cams.handle(_position(10.4))) == 1
    assert (cams.commands, cams.repeats) == (2, 1)


def test_a_retransmission_with_unset_parameters_is_still_a_retransmission(cams) -> None:
    """A sequence start whose unused parameters are NaN (unset), sent again: one sequence, not two."""
    nan = float("nan")
    start = (101, 1.0, 2, nan, nan, nan, nan)
    cams.handle(_command(2000, 101, start))
    cams.handle(_command(2000, 101, start, confirmation=1))
    shots = [m.image_index for t in (10.0, 10.5, 11.0, 11.5, 12.0, 13.0)
             for _, m in cams.handle(_position(t))]
    assert shots == [0, 1] and (cams.commands, cams.repeats) == (1, 1)


def test_a_start_sent_again_after_its_stop_is_not_a_second_sequence(cams) -> None:
    """What PX4 v1.16 SITL did in a CI run of `mds demo --px4`: a two-photo sequence start, its stop a second
    later, and in the same instant the start again with confirmation 1 (its sender had not registered our
    ack). Doing it again took two photos more than the plan, at a waypoint they did not belong to."""
    start, stop = (101, 0.5, 2), (101,)
    cams.handle(_command(2000, 101, start))
    shots = [m.image_index for t in (10.0, 10.2, 10.6) for _, m in cams.handle(_position(t))]
    cams.handle(_command(2001, 101, stop))
    again = cams.handle(_command(2000, 101, start, confirmation=1))
    assert _kinds(again) == [(101, "COMMAND_ACK")] and again[0][1].result == 0
    shots += [m.image_index for t in (11.0, 11.5, 12.0, 12.5) for _, m in cams.handle(_position(t))]
    assert shots == [0, 1] and (cams.commands, cams.repeats) == (2, 1)


def test_a_copy_long_after_the_original_is_a_new_command(cams) -> None:
    """Every waypoint's start has the same parameters: one with confirmation 1 well past PX4's retries is the
    next waypoint's, whose first transmission was lost, and is done."""
    start = (101, 0.5, 2)
    cams.handle(_command(2000, 101, start))
    shots = [m.image_index for t in (10.0, 10.6, 14.0) for _, m in cams.handle(_position(t))]
    cams.handle(_command(2000, 101, start, confirmation=1))
    shots += [m.image_index for t in (15.0, 15.6) for _, m in cams.handle(_position(t))]
    assert shots == [0, 1, 2, 3] and (cams.commands, cams.repeats) == (2, 0)


def test_what_is_not_for_a_camera_is_left_alone(cams) -> None:
    assert cams.handle(_command(93, 0, (3, -1, -1, -1))) == []  # NAV_DELAY, broadcast by PX4's mission
    assert cams.handle(_command(2000, 1, (1, 0, 1))) == []  # addressed to the autopilot
    assert cams.handle(_command(2000, 102, (102, 0, 1))) == []  # a camera that is not here
    unsupported = cams.handle(_command(400, 100, (1,)))  # arm, sent to a camera
    assert [(c, m.result) for c, m in unsupported] == [(100, 3)]
    assert cams.handle(_position(10.2)) == []


def test_a_ground_stations_requests_are_answered_through_the_autopilot(cams) -> None:
    """The drone interface asks CAMERA_CAPTURE_STATUS and re-requests missed captures; PX4 forwards the
    requests with the ground station as their source, and the answers go back to it."""
    cams.handle(_command(2000, 100, (100, 0.5, 2)))
    cams.handle(_position(10.2))
    cams.handle(_position(10.8))
    status = cams.handle(_command(512, 100, (262,), source=GCS))
    assert _kinds(status) == [(100, "COMMAND_ACK"), (100, "CAMERA_CAPTURE_STATUS")]
    assert (status[0][1].target_system, status[0][1].target_component) == GCS
    assert status[1][1].image_count == 2
    resent = cams.handle(_command(512, 100, (263, 1, 0), source=GCS))
    assert [(m.get_type(), getattr(m, "image_index", None)) for _, m in resent] == [
        ("COMMAND_ACK", None), ("CAMERA_IMAGE_CAPTURED", 1)]
    missing = cams.handle(_command(512, 100, (263, 5, 0), source=GCS))
    assert [(m.get_type(), m.result) for _, m in missing] == [("COMMAND_ACK", 2)]  # DENIED: never taken
    info = cams.handle(_command(512, 0, (259,), source=GCS))  # to every camera
    assert _kinds(info) == [(100, "COMMAND_ACK"), (100, "CAMERA_INFORMATION"), (101, "COMMAND_ACK"),
                            (101, "CAMERA_INFORMATION")]


def test_camera_components_are_the_ones_mavlink_reserves() -> None:
    with pytest.raises(ValueError, match="among 100-105"):
        CameraComponents((1,))
    with pytest.raises(ValueError, match="among 100-105"):
        CameraComponents(())
