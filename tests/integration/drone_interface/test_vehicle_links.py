"""The drone interface's vehicle controller on real UDP: link loss and recovery, several vehicles at once."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import pytest

from services.drone_interface.controller import VehicleController
from services.drone_interface.link import LinkError, VehicleLink
from services.sim_vehicle.vehicle import SimVehicleConfig, run_vehicle
from shared.messages.base import MdsMessage
from shared.messages.mavlink import MavItem, MavMission
from shared.netem import LossyRelay, free_udp_port

HOME = (47.397742, 8.545594, 488.0)


def small_mission(mission_id: str, n: int) -> MavMission:
    lat, lon, alt = HOME
    items = [MavItem(seq=0, frame=3, command=22, x=lat, y=lon, z=10.0)]
    items += [MavItem(seq=k, frame=3, command=16, param2=0.3, x=lat + 1e-5 * k, y=lon, z=10.0) for k in range(1, n)]
    items.append(MavItem(seq=n, frame=3, command=21, param4=None, x=lat, y=lon))
    return MavMission(mission_id=mission_id, vehicle_id="v", profile="px4", flight_index=0, flight_count=1,
                      waypoint_first=1, waypoint_last=n - 1, home_latitude_deg=lat, home_longitude_deg=lon,
                      home_altitude_amsl_m=alt, items=tuple(items), cruise_speed_m_s=5.0)


def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str, last: Callable[[], object]) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"{what} within {timeout_s} s (last seen: {last()})")


@contextmanager
def vehicle(instance: int, loss: float = 0.0) -> Iterator[tuple[VehicleController, LossyRelay]]:
    relay_port, ground_port = free_udp_port(), free_udp_port()
    stop = threading.Event()
    config = SimVehicleConfig(instance=instance, gcs_port=None, api_port=relay_port,
                              home_latitude_deg=HOME[0], home_longitude_deg=HOME[1], home_altitude_amsl_m=HOME[2])
    thread = threading.Thread(target=run_vehicle, args=(config, stop), daemon=True)
    thread.start()
    relay = LossyRelay(relay_port, ground_port, loss, seed=instance)
    link = VehicleLink(f"udpin:127.0.0.1:{ground_port}")
    published: list[MdsMessage] = []
    controller = VehicleController(str(instance), link, lambda _kind, m: published.append(m), link_timeout_s=1.5)
    try:
        wait_for(lambda: controller.phase == "idle", 20, "the vehicle's heartbeat", lambda: controller.phase)
        # a ground station arms only a vehicle with a home position (that is, a GPS fix)
        link.send(link.mav.command_long_encode(link.target_system, 1, 512, 0, 242, 0, 0, 0, 0, 0, 0))
        wait_for(lambda: controller.home_altitude_amsl_m is not None, 20, "a home position",
                 lambda: controller.status())
        yield controller, relay
    finally:
        controller.close()
        link.close()
        relay.close()
        stop.set()
        thread.join(5)


def test_link_loss_is_noticed_upload_refused_and_monitoring_resumes() -> None:
    with vehicle(81) as (controller, relay):
        controller.upload(small_mission("m-loss", 20))
        assert controller.phase == "ready" and controller.mission_id == "m-loss"
        relay.loss = 1.0  # the link is cut in both directions
        wait_for(lambda: controller.phase == "lost", 10, "the link loss noticed", lambda: controller.phase)
        with pytest.raises(LinkError, match="not connected"):
            controller.upload(small_mission("m-other", 5))
        relay.loss = 0.0
        wait_for(lambda: controller.phase == "ready", 10, "monitoring resumed", lambda: controller.status())
        assert controller.mission_id == "m-loss", "the mission aboard is still known after the cut"
        assert "link restored" in controller.status().detail


def test_an_armed_vehicle_keeps_its_mission_unless_forced() -> None:
    with vehicle(82) as (controller, _relay):
        controller.upload(small_mission("m-first", 10))
        controller.start("m-first")
        wait_for(lambda: controller.armed, 10, "the vehicle armed", lambda: controller.status())
        with pytest.raises(LinkError, match="refusing to overwrite an active mission"):
            controller.upload(small_mission("m-second", 10))
        assert controller.mission_id == "m-first"


def test_two_vehicles_upload_at_once_and_keep_their_own_missions() -> None:
    with vehicle(83) as (first, _r1), vehicle(84, loss=0.05) as (second, _r2):
        errors: list[BaseException] = []

        def upload(controller: VehicleController, mission: MavMission) -> None:
            try:
                controller.upload(mission)
            except BaseException as exc:  # reported below with the vehicle's state
                errors.append(exc)

        threads = [threading.Thread(target=upload, args=(first, small_mission("m-a", 60))),
                   threading.Thread(target=upload, args=(second, small_mission("m-b", 40)))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        assert not errors, errors
        assert (first.mission_id, first.mission_items) == ("m-a", 61)
        assert (second.mission_id, second.mission_items) == ("m-b", 41)
        assert first.link.target_system != second.link.target_system
