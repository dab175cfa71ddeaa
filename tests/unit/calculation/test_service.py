"""The calculation adapter on a bus: a CalcRequest gets every product back, bad missions a clear error."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.calculation.outputs import load_mission
from services.calculation.service import handle_request
from shared.bus import keys
from shared.bus.memory import InMemoryBus
from shared.errors import RemoteError
from shared.messages import CalcReply, CalcRequest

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
