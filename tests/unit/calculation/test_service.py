"""The calculation adapter on a bus: a CalcRequest gets every product back, bad missions a clear error."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest
import small_missions

from services.calculation.outputs import load_mission
from services.calculation.service import handle_request, vehicle_guidance
from shared.bus import keys
from shared.bus.memory import InMemoryBus
from shared.errors import RemoteError
from shared.mavlink.commands import MavCmd
from shared.messages import CalcReply, CalcRequest
from shared.messages.mission import MissionSpec

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


def test_request_reply_carries_plans_prediction_and_uploads() -> None:
    mission = load_mission(EXAMPLES / "hv_tower.yaml")
    with InMemoryBus(request_timeout_s=30) as bus:
        bus.serve(keys.calc_run(), CalcRequest, handle_request)
        request = CalcRequest(request_id="r1", mission=mission)
        reply = bus.request(keys.calc_run(), request, CalcReply, timeout_s=60)
    assert reply.request_id == "r1"
    assert reply.flight_plan.mission_id == mission.id
    assert reply.prediction is not None and reply.prediction["duration_s"] > 0
    assert reply.prediction["flights"] == len(reply.prediction["summary"]["flights"])
    assert len(reply.prediction["samples_enu_m"][0]) == 3
    assert reply.missions and reply.wpl_text.startswith("QGC WPL 110\n")
    assert len(reply.wpl_text.splitlines()) == len(reply.missions[0].items) + 2


def test_a_mission_that_cannot_be_planned_is_an_error_reply() -> None:
    mission = load_mission(EXAMPLES / "hv_tower.yaml")
    vehicle = mission.vehicle.model_copy(update={"model": "no-such-drone"})
    broken = mission.model_copy(update={"vehicle": vehicle})
    with InMemoryBus(request_timeout_s=30) as bus:
        bus.serve(keys.calc_run(), CalcRequest, handle_request)
        with pytest.raises(RemoteError, match="no-such-drone"):
            request = CalcRequest(request_id="r2", mission=broken)
            bus.request(keys.calc_run(), request, CalcReply, timeout_s=60)


def _serve_calc(bus: InMemoryBus) -> None:
    bus.serve(keys.calc_run(), CalcRequest,
              lambda request: handle_request(request, lambda v: vehicle_guidance(bus, v, timeout_s=1.0)))


def test_the_prediction_flies_the_vehicles_own_parameters_as_its_drone_interface_read_them() -> None:
    from shared.messages.vehicle import ParametersRequest, VehicleParameters

    mission = load_mission(EXAMPLES / "hv_tower.yaml")
    asked: list[tuple[str, ...]] = []

    def parameters(request: ParametersRequest) -> VehicleParameters:
        asked.append(request.names)
        # a vehicle set to climb at 1 m/s and descend at 0.8 (PX4: 3 and 1.5); its own cruise speed
        # (9 m/s) gives way to the mission's DO_CHANGE_SPEED (4 m/s)
        return VehicleParameters(vehicle_id=mission.vehicle.id, count=900, complete=True,
                                 values={"MPC_Z_V_AUTO_UP": 1.0, "MPC_Z_V_AUTO_DN": 0.8,
                                         "MPC_XY_CRUISE": 9.0})

    with InMemoryBus(request_timeout_s=30) as bus:
        _serve_calc(bus)
        alone = bus.request(keys.calc_run(), CalcRequest(request_id="a", mission=mission), CalcReply,
                            timeout_s=60)
        bus.serve(keys.vehicle_parameters(mission.vehicle.id), ParametersRequest, parameters)
        own = bus.request(keys.calc_run(), CalcRequest(request_id="b", mission=mission), CalcReply,
                          timeout_s=60)
    assert alone.prediction is not None and own.prediction is not None
    assert "PX4 v1.16.0 defaults" in alone.prediction["guidance"]["source"]
    assert mission.vehicle.id in alone.prediction["guidance"]["source"]  # says whose were missing
    assert alone.prediction["guidance"]["parameters"]["MPC_Z_V_AUTO_UP"] == 3.0
    assert own.prediction["guidance"]["source"] == f"vehicle {mission.vehicle.id}'s parameters"
    assert "MPC_ACC_HOR" in asked[0] and "NAV_ACC_RAD" in asked[0]
    flown = own.prediction["guidance"]["parameters"]
    assert flown["MPC_Z_V_AUTO_UP"] == 1.0 and flown["MPC_XY_CRUISE"] == mission.vehicle.cruise_speed_m_s
    # the take-off climb to the first waypoint alone (above MPC_LAND_ALT1) is slower by (h - 10) (1/1 - 1/3)
    climb_m = own.flight_plan.waypoints[1].height_above_takeoff_m
    assert climb_m > 20.0
    assert (own.prediction["duration_s"]
            > alone.prediction["duration_s"] + (climb_m - 10.0) * (1.0 - 1.0 / 3.0))
    for reply in (alone, own):
        assert reply.prediction["summary"]["max_speed_m_s"] <= mission.vehicle.cruise_speed_m_s + 0.2


def test_the_missions_cruise_speed_is_flown_and_what_px4_cannot_be_told_is_said() -> None:
    mission = load_mission(EXAMPLES / "hv_tower.yaml")
    fast = mission.model_copy(update={"vehicle": mission.vehicle.model_copy(
        update={"cruise_speed_m_s": 14.0, "vertical_speed_m_s": 1.0, "yaw_rate_deg_s": 30.0})})
    with InMemoryBus(request_timeout_s=30) as bus:
        _serve_calc(bus)
        reply = bus.request(keys.calc_run(), CalcRequest(request_id="f", mission=fast), CalcReply,
                            timeout_s=60)
    text = " | ".join(reply.warnings)
    assert "cruise_speed_m_s 14 m/s exceeds the vehicle's MPC_XY_VEL_MAX 12 m/s" in text
    assert "vertical_speed_m_s 1 m/s is not flown" in text and "MPC_Z_V_AUTO_UP 3 m/s" in text
    assert "yaw_rate_deg_s 30 deg/s is not flown" in text
    assert reply.prediction is not None
    assert reply.prediction["summary"]["max_speed_m_s"] > 6.0  # faster than PX4's own 5 m/s cruise
    speed = next(i for i in reply.missions[0].items if i.command == MavCmd.DO_CHANGE_SPEED)
    assert (speed.param1, speed.param2) == (1.0, 14.0)


def _calc_service(bus: InMemoryBus, **calculation) -> None:
    """The calculation service as ``mds up`` attaches it (budgeted, in child processes)."""
    from services.calculation.service import attach
    from shared.config import CalculationSettings, MdsSettings
    from shared.runtime import ServiceContext

    settings = MdsSettings(calculation=CalculationSettings(**calculation))
    attach(ServiceContext(service="calculation", instance="test", settings=settings, bus=bus))


def test_a_budgeted_calculation_answers_exactly_what_the_calculation_computes() -> None:
    """The reply computed in the service's child process is the one computed here, field for field."""
    mission = MissionSpec.model_validate(small_missions.mission("truncated_cone"))
    request = CalcRequest(request_id="r5", mission=mission)
    with InMemoryBus(request_timeout_s=60) as bus:
        _calc_service(bus)
        reply = bus.request(keys.calc_run(), request, CalcReply, timeout_s=60)
        here = handle_request(request, lambda v: vehicle_guidance(bus, v))
    assert "parameters unavailable" in reply.prediction["guidance"]["source"]
    assert reply == here


def test_a_calculation_past_its_cpu_budget_is_stopped_and_the_others_are_served_meanwhile() -> None:
    """A 5 km circle is a legal mission that takes minutes to predict: with a 2 s budget its requester
    hears so (not a timeout), and a small mission asked meanwhile is answered before it, as are the
    ones after."""
    huge = small_missions.mission("circle")
    huge["inspections"][0]["shape"]["radius_m"] = 5000.0
    line = MissionSpec.model_validate(small_missions.mission("line"))
    small = CalcRequest(request_id="small", mission=line)
    finished: dict[str, float] = {}
    errors: list[str] = []
    with InMemoryBus(request_timeout_s=60) as bus:
        _calc_service(bus, cpu_budget_s=2.0, workers=2)
        bus.request(keys.calc_run(), small, CalcReply, timeout_s=60)  # the fork server is up

        def ask_huge() -> None:
            try:
                request = CalcRequest(request_id="huge", mission=MissionSpec.model_validate(huge))
                bus.request(keys.calc_run(), request, CalcReply, timeout_s=60)
            except RemoteError as exc:
                errors.append(str(exc))
            finished["huge"] = time.monotonic()

        worker = threading.Thread(target=ask_huge)
        worker.start()
        time.sleep(0.2)
        assert bus.request(keys.calc_run(), small, CalcReply, timeout_s=60).request_id == "small"
        finished["small"] = time.monotonic()
        worker.join(60)
        after = bus.request(keys.calc_run(), small.model_copy(update={"request_id": "after"}), CalcReply,
                            timeout_s=60)
    assert len(errors) == 1 and "CPU budget (2 s)" in errors[0], errors
    assert finished["small"] < finished["huge"]
    assert after.request_id == "after"
