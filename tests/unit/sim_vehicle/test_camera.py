"""The simulated camera keeps every capture and answers a re-request of CAMERA_IMAGE_CAPTURED from it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mavlink

from services.sim_vehicle.commands import CAMERA_COMPONENT_ID
from services.sim_vehicle.vehicle import SimVehicle, SimVehicleConfig
from shared.mavlink.camera import Camera, CameraPose, camera_component, camera_number, requested_indices

POSE = CameraPose(47.4, 8.5, 498.0, 10.0, 0.0, 0.0, (1.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("first", "last", "expected"),
    [
        (0, 0, range(0, 1)),  # one image
        (4, 0, range(4, 5)),  # the last one
        (5, 0, None),  # one past the last
        (-1, 0, range(0, 5)),  # all
        (2, -1, range(2, 5)),  # from 2 on
        (1, 3, range(1, 4)),  # a range, inclusive
        (1, 4, range(1, 5)),  # up to the last
        (1, 5, None),  # past the last
        (3, 1, None),  # backwards
        (-2, 0, None),
        (1.5, 0, None),
        (float("nan"), 0, None),
    ],
)
def test_requested_indices_follow_the_camera_protocol(
    first: float, last: float, expected: range | None
) -> None:
    assert requested_indices(first, last, 5) == expected


def test_no_image_taken_yet_refuses_every_index_but_all() -> None:
    assert requested_indices(0, 0, 0) is None
    assert requested_indices(-1, 0, 0) == range(0)


def test_the_camera_keeps_every_capture_by_index() -> None:
    camera = Camera()
    camera.start_images(0.0, 1.0, 3)
    shots = [c for t in (0.0, 0.5, 1.0, 2.0, 3.0) for c in camera.step(t, POSE)]
    assert [c.image_index for c in shots] == [0, 1, 2]
    assert camera.image_count == len(camera.captures) == 3
    assert camera.capture(1) == shots[1] and camera.capture(3) is None and camera.capture(-1) is None
    assert camera.recall(1, -1) == shots[1:]
    assert camera.recall(7, 0) is None


def test_the_vehicle_resends_a_missed_capture_unchanged(received: Callable[..., Any]) -> None:
    vehicle = SimVehicle(SimVehicleConfig(gcs_port=None))
    vehicle.camera.start_images(0.0, 0.1, 3)
    sent = []
    for _ in range(20):
        sent += [o.message for o in vehicle.step(0.0) if o.message.get_type() == "CAMERA_IMAGE_CAPTURED"]
    assert [m.image_index for m in sent] == [0, 1, 2]

    request = mavlink.MAVLink_command_long_message(
        vehicle.system_id, CAMERA_COMPONENT_ID, 512, 0, 263, 1, 2, 0, 0, 0, 0
    )
    vehicle.handle(1, received(request), 0.0)
    replies = vehicle.replies()
    ack = [o for o in replies if o.message.get_type() == "COMMAND_ACK"]
    again = [o for o in replies if o.message.get_type() == "CAMERA_IMAGE_CAPTURED"]
    assert len(ack) == 1 and ack[0].message.result == 0 and ack[0].component_id == CAMERA_COMPONENT_ID
    assert [o.message.image_index for o in again] == [1, 2]
    assert all(o.link == 1 and o.component_id == CAMERA_COMPONENT_ID for o in again), "to the asker only"
    for original, repeat in zip(sent[1:], again, strict=True):
        assert repeat.message.time_boot_ms == original.time_boot_ms
        assert (repeat.message.lat, repeat.message.lon) == (original.lat, original.lon)

    unknown = mavlink.MAVLink_command_long_message(
        vehicle.system_id, CAMERA_COMPONENT_ID, 512, 0, 263, 9, 0, 0, 0, 0, 0
    )
    vehicle.handle(1, received(unknown), 0.0)
    replies = vehicle.replies()
    assert [o.message.result for o in replies if o.message.get_type() == "COMMAND_ACK"] == [2]  # DENIED
    assert not [o for o in replies if o.message.get_type() == "CAMERA_IMAGE_CAPTURED"]


def test_a_camera_command_addresses_a_component_or_an_attached_camera() -> None:
    """MAVLink IMAGE_START_CAPTURE param 1: 0 all, 1-6 an autopilot-attached camera, 7-255 a component id
    (cameras are 100-105); anything else (the autopilot, 1.5, NaN) addresses no single camera."""
    assert [camera_number(p) for p in (100.0, 101.0, 105.0)] == [1, 2, 6]
    assert [camera_number(p) for p in (1.0, 6.0)] == [1, 6]
    assert [camera_number(p) for p in (0.0, 106.0, 7.0, -1.0, float("nan"))] == [0, 0, 0, 0, 0]
    assert [camera_component(n) for n in (1, 6)] == [100, 105]
    with pytest.raises(ValueError, match="cameras 1 to 6"):
        camera_component(7)
