"""What the calculation service answers for a request: every product of :func:`calculate` as a CalcReply.

Pure (no bus): the service's adapter and its budgeted child processes (:mod:`services.calculation.worker`)
both answer with it.
"""

from __future__ import annotations

import json

import numpy as np

from services.calculation.pipeline import calculate
from services.calculation.prediction import GuidanceParams
from shared.mavlink.exports import plan_json
from shared.mavlink.exports import wpl as wpl_text
from shared.messages.calc import CalcReply, CalcRequest

__all__ = ["calc_reply", "compute_reply"]

_DISPLAY_POINTS = 2000
"""Predicted positions a reply carries for display (the whole trajectory is in the files)."""


def calc_reply(request: CalcRequest, guidance: GuidanceParams | None, source: str, extra: list[str]
               ) -> CalcReply:
    """Compute ``request``'s mission with the vehicle's ``guidance`` (None: PX4 v1.16.0's defaults; ``source``
    says where it came from, ``extra`` are warnings about it) and answer every product."""
    products = calculate(request.mission, predict_trajectory=request.options.predict_trajectory,
                         guidance=guidance, guidance_source=source)
    prediction = None
    if products.prediction is not None:
        summary = products.prediction.summary
        enu = products.prediction.samples.position_enu_m
        step = max(1, len(enu) // _DISPLAY_POINTS)
        prediction = {
            "duration_s": summary.duration_s,
            "flights": len(summary.flights),
            "energy_wh": summary.energy_wh,
            "path_length_m": summary.path_length_m,
            "samples_enu_m": np.round(enu[::step], 2).tolist(),
            "summary": json.loads(summary.model_dump_json()),
            "guidance": {"source": products.guidance_source, "parameters": products.guidance.to_px4_params()},
        }
    first = products.missions[0]
    return CalcReply(
        request_id=request.request_id,
        flight_plan=products.plan.flight_plan,
        measurement_plan=products.plan.measurement_plan,
        prediction=prediction,
        wpl_text=wpl_text(first) if "wpl" in request.options.exports else "",
        plan_json=json.dumps(plan_json(first, request.mission)) if "plan" in request.options.exports else "",
        missions=products.missions,
        warnings=tuple(extra) + products.warnings,
    )


def compute_reply(request_json: bytes, guidance_params: dict[str, float] | None, source: str,
                  extra: list[str]) -> bytes:
    """:func:`calc_reply` as the budgeted child process runs it (:mod:`services.calculation.worker`):
    the request and the vehicle's parameters in, the reply out, all plain data."""
    request = CalcRequest.model_validate_json(request_json)
    guidance = None if guidance_params is None else GuidanceParams.from_px4_params(guidance_params)
    return calc_reply(request, guidance, source, extra).model_dump_json().encode()
