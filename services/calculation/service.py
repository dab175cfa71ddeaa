"""Bus adapter of the calculation service: serves ``mds/calc/run`` (CalcRequest -> CalcReply).

Stateless: each request carries its whole mission and gets every product back; nothing is kept.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Sequence

import numpy as np

from services.calculation.pipeline import calculate
from shared.bus import keys
from shared.bus.api import Handle
from shared.mavlink.exports import plan_json
from shared.mavlink.exports import wpl as wpl_text
from shared.messages.calc import CalcReply, CalcRequest
from shared.runtime import ServiceContext

__all__ = ["SERVICE", "attach", "describe", "handle_request"]

SERVICE = "calculation"

_log = logging.getLogger(__name__)
_DISPLAY_POINTS = 2000
_served = {"n": 0}


def handle_request(request: CalcRequest) -> CalcReply:
    """Compute one mission; an :class:`~shared.errors.InputError` becomes the error reply's text."""
    products = calculate(request.mission, predict_trajectory=request.options.predict_trajectory)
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
        }
    first = products.missions[0]
    _served["n"] += 1
    return CalcReply(
        request_id=request.request_id,
        flight_plan=products.plan.flight_plan,
        measurement_plan=products.plan.measurement_plan,
        prediction=prediction,
        wpl_text=wpl_text(first) if "wpl" in request.options.exports else "",
        plan_json=json.dumps(plan_json(first, request.mission)) if "plan" in request.options.exports else "",
        missions=products.missions,
        warnings=products.warnings,
    )


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Serve the calculation queryable."""
    return [ctx.bus.serve(keys.calc_run(), CalcRequest, handle_request)]


def describe() -> str:
    """One line for the trace."""
    return f"calculation: serving {keys.calc_run().expr}, {_served['n']} missions computed"
