"""The drone interface's vehicle controller on real UDP: link loss and recovery, several vehicles at once,
a link that drops mid-upload, readiness before arming, camera captures recovered after loss.

Each simulated vehicle runs on its own thread and talks through a :class:`~shared.netem.LossyRelay`
on 127.0.0.1, which injects the faults and counts what crossed the link.
"""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import pytest
from run_helpers import HOME, photo_mission, small_mission, wait_for

from services.drone_interface.controller import VehicleController
from services.drone_interface.link import LinkError, VehicleLink
from services.drone_interface.transfer import TransferError, upload
from services.sim_vehicle import navigator
from services.sim_vehicle.vehicle import SimVehicleConfig, VehicleState, run_vehicle
from shared.messages.base import MdsMessage
from shared.messages.mavlink import MavMission
from shared.messages.vehicle import CameraCapture
from shared.netem import TO_GROUND, TO_VEHICLE, LossyRelay, free_udp_port

MISSION_COUNT, MISSION_ITEM_INT, COMMAND_LONG, CAMERA_IMAGE_CAPTURED = 44, 73, 76, 263


@dataclass
class Truth:
    """What the simulated vehicle itself says it is doing (its on_state snapshots)."""

    latest: VehicleState | None = None
    states: list[VehicleState] = field(default_factory=list)

    def __call__(self, state: VehicleState) -> None:
        self.latest = state
        self.states.append(state)


@dataclass
class Vehicle:
    controller: VehicleController
    relay: LossyRelay
    truth: Truth
    published: list[MdsMessage]


@contextmanager
def vehicle(
    instance: int, loss: float = 0.0, *, speed_factor: float = 1.0, link_timeout_s: float = 1.5,
    gcs_port: int | None = None, params: dict[str, float] | None = None, mission_check_failures: int = 0,
) -> Iterator[Vehicle]:
    relay_port, ground_port = free_udp_port(), free_udp_port()
    stop = threading.Event()
    truth = Truth()
    config = SimVehicleConfig(
        instance=instance,
        gcs_port=gcs_port,
        api_port=relay_port,
        api_local_port=0,
        speed_factor=speed_factor,
        home_latitude_deg=HOME[0],
        home_longitude_deg=HOME[1],
        home_altitude_amsl_m=HOME[2],
        params=params or {},
        mission_check_failures=mission_check_failures,
    )
    # the ground side listens before the vehicle boots, so its first heartbeat is heard (under a low
    # speed factor the next one is seconds of wall time later)
    relay = LossyRelay(relay_port, ground_port, loss, seed=instance)
    link = VehicleLink(f"udpin:127.0.0.1:{ground_port}")
    published: list[MdsMessage] = []
    controller = VehicleController(
        str(instance), link, lambda _kind, m: published.append(m), link_timeout_s=link_timeout_s
    )
    thread = threading.Thread(target=run_vehicle, args=(config, stop, truth), daemon=True)
    thread.start()
    try:
        wait_for(lambda: controller.phase == "idle", 20, "the vehicle's heartbeat", lambda: controller.phase)
        yield Vehicle(controller, relay, truth, published)
    finally:
        controller.close()
        link.close()
        relay.close()
        stop.set()
        thread.join(5)


def test_parameters_are_read_whole_over_a_lossy_link_and_follow_later_changes() -> None:
    """A third of the datagrams lost both ways: the list still arrives whole (missing indices asked for
    again), integers decoded bytewise as PX4 sends them, and a parameter set later shows."""
    from services.sim_vehicle.params import PX4_PARAMETERS
    from shared.mavlink.parameters import MAV_PARAM_TYPE_REAL32, encode_wire

    with vehicle(12, loss=0.3, params={"MPC_XY_CRUISE": 7.5, "NAV_DLL_ACT": 2}) as v:
        table = v.controller.parameters
        wait_for(lambda: table.complete, 60, "the whole parameter list",
                 lambda: f"{len(table.values())} of {table.count}")
        expected = {spec.name: spec.default for spec in PX4_PARAMETERS} | {
            "MPC_XY_CRUISE": 7.5, "NAV_DLL_ACT": 2.0, "MAV_SYS_ID": 13.0}  # system id: instance + 1
        assert table.values() == expected
        assert table.count == len(PX4_PARAMETERS)
        assert v.relay.dropped > 0
        snapshot = v.controller.parameter_snapshot(("NAV_DLL_ACT", "SYS_AUTOSTART", "NO_SUCH_PARAM"))
        assert snapshot.values == {"NAV_DLL_ACT": 2.0, "SYS_AUTOSTART": 4001.0} and snapshot.complete
        v.relay.loss = 0.0
        link = v.controller.link
        link.send(link.mav.param_set_encode(link.target_system, 1, b"MPC_XY_CRUISE",
                                            encode_wire(6.0, MAV_PARAM_TYPE_REAL32), MAV_PARAM_TYPE_REAL32))
        wait_for(lambda: table.get("MPC_XY_CRUISE") == 6.0, 10, "the changed value",
                 lambda: table.get("MPC_XY_CRUISE"))


def test_link_loss_is_noticed_upload_refused_and_monitoring_resumes() -> None:
    with vehicle(81) as v:
        controller, relay = v.controller, v.relay
        controller.upload(small_mission("m-loss", 20))
        assert controller.phase == "ready" and controller.mission_id == "m-loss"
        relay.cut()  # the link goes silent both ways
        wait_for(lambda: controller.phase == "lost", 10, "the link loss noticed", lambda: controller.phase)
        assert controller.status().connected is False and controller.link_losses == 1
        with pytest.raises(LinkError, match="not connected"):
            controller.upload(small_mission("m-other", 5))
        relay.restore()
        wait_for(lambda: controller.phase == "ready", 10, "monitoring resumed", lambda: controller.status())
        status = controller.status()
        assert controller.mission_id == "m-loss", "the mission aboard is still known after the cut"
        assert "link restored" in status.detail and status.last_outage_s is not None
        assert status.last_outage_s > 1.5 and status.link_losses == 1
        wait_for(lambda: "m-loss read back unchanged" in controller.status().detail, 10,
                 "the mission read back after the outage", lambda: controller.status().detail)
        assert controller.mission_id == "m-loss"
        assert relay.frames(MISSION_COUNT, TO_VEHICLE) == 1, "nothing was uploaded again"


def test_a_mission_changed_while_the_link_was_lost_is_found_and_no_longer_verified() -> None:
    gcs_port = free_udp_port()
    with vehicle(90, gcs_port=gcs_port) as v:
        controller, relay = v.controller, v.relay
        mine = small_mission("m-mine", 12)
        controller.upload(mine)
        relay.cut()
        wait_for(lambda: controller.phase == "lost", 10, "the link loss noticed", lambda: controller.phase)
        # meanwhile another ground station uploads a mission of as many items, one waypoint moved 11 m
        moved = [it.model_copy(update={"x": it.x + 1e-4}) if it.seq == 5 else it for it in mine.items]
        with VehicleLink(f"udpin:127.0.0.1:{gcs_port}") as other:
            other.wait_heartbeat(10)
            upload(other, moved, 0)
        relay.restore()
        wait_for(lambda: controller.mission_id is None, 15, "the changed mission found",
                 lambda: controller.status().detail)
        detail = controller.status().detail
        assert "not m-mine any more" in detail and "item 5: x" in detail and "upload it again" in detail
        with pytest.raises(LinkError):
            controller.start("m-mine")  # nothing verified aboard: refused, not flown
        assert relay.frames(MISSION_COUNT, TO_VEHICLE) == 1, "the controller itself uploaded nothing"


def test_an_armed_vehicle_keeps_its_mission_unless_forced() -> None:
    with vehicle(82) as v:
        controller = v.controller
        controller.upload(small_mission("m-first", 10))
        controller.start("m-first")  # waits for the home position like a ground station
        wait_for(lambda: controller.armed, 10, "the vehicle armed", lambda: controller.status())
        with pytest.raises(LinkError, match="refusing to overwrite an active mission"):
            controller.upload(small_mission("m-second", 10))
        assert controller.mission_id == "m-first"


def test_two_vehicles_upload_at_once_and_keep_their_own_missions() -> None:
    with vehicle(83) as first, vehicle(84, loss=0.05) as second:
        errors: list[BaseException] = []

        def upload(controller: VehicleController, mission: MavMission) -> None:
            try:
                controller.upload(mission)
            except BaseException as exc:  # reported below with the vehicle's state
                errors.append(exc)

        threads = [
            threading.Thread(target=upload, args=(first.controller, small_mission("m-a", 60))),
            threading.Thread(target=upload, args=(second.controller, small_mission("m-b", 40))),
        ]
        for t in threads:
            t.start()
        for t in threads:
            t.join(60)
        assert not errors, errors
        assert (first.controller.mission_id, first.controller.mission_items) == ("m-a", 61)
        assert (second.controller.mission_id, second.controller.mission_items) == ("m-b", 41)
        assert first.controller.link.target_system != second.controller.link.target_system


def test_a_link_that_drops_mid_upload_fails_clearly_and_a_retry_succeeds() -> None:
    with vehicle(86) as v:
        controller, relay = v.controller, v.relay
        relay.cut_after(MISSION_ITEM_INT, 20)  # the vehicle gets items 0-19, then silence
        started = time.monotonic()
        with pytest.raises(
            TransferError, match=r"^vehicle 86: mission upload stopped at item 19 of 41"
        ) as err:
            controller.upload(small_mission("m-cut", 40))
        took = time.monotonic() - started
        assert took < 8.0, f"the failure took {took:.1f} s"
        assert "link is down" in str(err.value) and err.value.seq == 19
        assert controller.mission_id is None and controller.mission_items == 0, "nothing reported as aboard"
        assert controller.phase in ("idle", "lost") and "no verified mission aboard" in controller.detail
        with pytest.raises(LinkError, match="cannot start m-cut"):
            controller.start("m-cut")
        assert v.truth.latest is not None and v.truth.latest.mission_count == 0, (
            "the vehicle keeps its previous (empty) mission, not twenty items of the new one"
        )

        relay.restore()
        wait_for(lambda: controller.phase == "idle", 10, "the link back", lambda: controller.status())
        controller.upload(small_mission("m-cut", 40))
        assert (controller.phase, controller.mission_id, controller.mission_items) == ("ready", "m-cut", 41)
        wait_for(
            lambda: v.truth.latest is not None and v.truth.latest.mission_count == 41,
            5,
            "the vehicle holding the retried mission",
            lambda: v.truth.latest,
        )


def test_start_waits_for_the_home_position_within_its_deadline() -> None:
    # at a quarter of real time the vehicle sets its home 4 s after boot (1 s simulated)
    with vehicle(87, speed_factor=0.25, link_timeout_s=10.0) as v:
        controller = v.controller
        controller.upload(small_mission("m-ready", 3))
        assert v.truth.latest is None or v.truth.latest.time_s < 0.5, "the test began too late to see it wait"
        status = controller.status()
        print("DEBUG", status, v.truth.latest, controller.home_altitude_amsl_m)
        assert (
            not status.ready_to_arm and status.not_ready is not None and "home position" in status.not_ready
        )
        started = time.monotonic()
        with pytest.raises(
            LinkError, match=r"vehicle 87 not ready to arm within 0.5 s: no home position yet"
        ):
            controller.start("m-ready", ready_timeout_s=0.5)
        assert time.monotonic() - started < 2.0, "the wait is bounded"
        assert controller.phase == "ready" and not controller.armed
        assert v.truth.latest is not None and not v.truth.latest.armed

        controller.start("m-ready", ready_timeout_s=20.0)
        waited = time.monotonic() - started
        assert controller.phase == "flying" and controller.armed
        assert controller.status().ready_to_arm and controller.home_altitude_amsl_m is not None
        assert waited > 1.0, f"armed {waited:.1f} s after the first try: before the vehicle could have a home"


def test_captures_lost_on_the_link_are_asked_for_again_until_all_are_recorded() -> None:
    """A third of the CAMERA_IMAGE_CAPTURED reports are lost, and all of the last ones: after the flight
    the drone interface has published every image the camera took, each once."""
    rng = random.Random(5)
    tail = {"drop": False}

    def lose_captures(direction: str, ids: tuple[int, ...]) -> bool:
        return (
            direction == TO_GROUND and CAMERA_IMAGE_CAPTURED in ids and (tail["drop"] or rng.random() < 0.33)
        )

    with vehicle(88, speed_factor=10.0) as v:
        controller, relay = v.controller, v.relay
        mission = photo_mission("m-photo", 40.0, interval_s=0.5)
        controller.upload(mission)
        relay.drop = lose_captures
        controller.start("m-photo")
        last_leg = len(mission.items) - 4  # reaching the third corner: the last leg's images all get lost
        wait_for(
            lambda: (controller.reached_seq or 0) >= last_leg, 60, "the last leg", lambda: controller.status()
        )
        tail["drop"] = True
        assert v.truth.latest is not None
        before_tail = v.truth.latest.images_captured
        wait_for(
            lambda: v.truth.latest is not None and v.truth.latest.mission_finished,
            60,
            "the mission finished",
            lambda: controller.status(),
        )
        tail["drop"] = False  # the re-requests after landing get through
        wait_for(lambda: controller.phase == "landed", 30, "the landing", lambda: controller.status())
        assert v.truth.latest is not None
        taken = v.truth.latest.images_captured
        wait_for(
            lambda: controller.status().camera_images == taken,
            15,
            f"all {taken} images reported",
            lambda: controller.status(),
        )
        indices = [m.image_index for m in v.published if isinstance(m, CameraCapture)]
        assert sorted(indices) == list(range(taken)), "every image once, none twice"
        assert taken > 20 and taken - before_tail >= 5, (
            f"{taken - before_tail} images on the last leg: too few to hold the camera's count to account"
        )
        lost = relay.frames(CAMERA_IMAGE_CAPTURED, TO_GROUND, delivered=False) - taken
        assert lost > 5, f"only {lost} reports were repeated: the test lost too few"
        assert controller.status().camera_images_missing == 0


def test_a_mission_start_that_never_arrives_leaves_the_vehicle_disarmed_and_ready() -> None:
    with vehicle(89) as v:
        controller = v.controller
        controller.upload(small_mission("m-start", 5))
        lost = {"left": 4}  # the mission start and its three retries, once the vehicle is armed

        def lose_the_start(direction: str, ids: tuple[int, ...]) -> bool:
            if direction == TO_VEHICLE and COMMAND_LONG in ids and controller.armed and lost["left"] > 0:
                lost["left"] -= 1
                return True
            return False

        v.relay.drop = lose_the_start
        with pytest.raises(LinkError, match="did not acknowledge command 300"):
            controller.start("m-start")
        wait_for(
            lambda: v.truth.latest is not None and not v.truth.latest.armed and not controller.armed,
            5,
            "the vehicle disarmed again",
            lambda: (v.truth.latest, controller.status()),
        )
        assert controller.phase == "ready" and controller.mission_id == "m-start"
        controller.start("m-start")
        assert controller.phase == "flying"


def test_a_start_right_after_the_upload_waits_for_the_vehicle_to_check_the_mission(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """PX4 denies MISSION_START until it has checked an upload ("Mission start denied! No valid
    mission", 0.1 s after 527 items); the simulated vehicle does the same, here made to take 1.5 s. The
    controller asks again within its bound instead of failing the flight."""
    monkeypatch.setattr(navigator, "MISSION_CHECK_S", 1.5)
    with vehicle(90) as v:
        controller = v.controller
        controller.upload(small_mission("m-quick", 5))
        starts_before = v.relay.frames(COMMAND_LONG, TO_VEHICLE)
        controller.start("m-quick")
        assert controller.phase == "flying"
        # arm, then at least one denied start and the accepted one
        assert v.relay.frames(COMMAND_LONG, TO_VEHICLE) - starts_before >= 3
        assert controller.armed


MISSION_CLEAR_ALL = 45


def test_a_mission_whose_check_the_vehicle_lost_is_uploaded_afresh_and_flown() -> None:
    """PX4 under load can lose its check of an upload to a dataman timeout ("mission check failed"); it
    checks a list again only when the list changes, so the same mission stays invalid however often it is
    uploaded. The start that PX4 then refuses ("No valid mission") makes the controller clear the list and
    upload it again, which PX4 does check, and fly."""
    with vehicle(91, mission_check_failures=1) as v:
        controller = v.controller
        mission = small_mission("m-lost-check", 5)
        controller.upload(mission)
        controller.upload(mission)  # the same list again: no new check, still invalid
        clears_before = v.relay.frames(MISSION_CLEAR_ALL, TO_VEHICLE)
        controller.start("m-lost-check")
        assert controller.phase == "flying" and controller.mission_id == "m-lost-check"
        assert v.relay.frames(MISSION_CLEAR_ALL, TO_VEHICLE) - clears_before == 1
        wait_for(lambda: v.truth.latest is not None and v.truth.latest.mode == "MISSION", 10,
                 "the vehicle flying its mission", lambda: v.truth.latest)
