"""Bus adapter of the calculation service: serves ``mds/calc/run`` (CalcRequest -> CalcReply).

Stateless: each request carries its whole mission and gets every product back; nothing is kept. The
prediction flies the mission's vehicle with that vehicle's own autopilot parameters, asked of the drone
interface (``mds/vehicles/<id>/parameters``) for each request; where no drone interface knows the
vehicle, with PX4 v1.16.0's defaults, and the reply says which.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence

import numpy as np

from services.calculation.pipeline import DEFAULT_GUIDANCE_SOURCE, calculate
from services.calculation.prediction import GuidanceParams
from services.calculation.prediction.guidance import PX4_NAMES
from shared.bus import keys
from shared.bus.api import Bus, Handle
from shared.errors import BusError, InputError
from shared.mavlink.exports import plan_json
from shared.mavlink.exports import wpl as wpl_text
from shared.messages.calc import CalcReply, CalcRequest
from shared.messages.vehicle import ParametersRequest, VehicleParameters
from shared.runtime import ServiceContext

__all__ = ["SERVICE", "GuidanceLookup", "attach", "describe", "handle_request", "vehicle_guidance"]

SERVICE = "calculation"

_log = logging.getLogger(__name__)
_DISPLAY_POINTS = 2000
_served = {"n": 0}


GuidanceLookup = Callable[[str], tuple[GuidanceParams | None, str, list[str]]]
"""vehicle id -> (its guidance parameters or None, where they came from, warnings)."""


def vehicle_guidance(bus: Bus, vehicle_id: str, timeout_s: float = 5.0
                     ) -> tuple[GuidanceParams | None, str, list[str]]:
    """The vehicle's guidance parameters as its drone interface read them from the autopilot."""
    try:
        reply = bus.request(keys.vehicle_parameters(vehicle_id),
                            ParametersRequest(names=tuple(PX4_NAMES.values())), VehicleParameters,
                            timeout_s=timeout_s)
    except (BusError, ValueError) as exc:
        return None, f"{DEFAULT_GUIDANCE_SOURCE} (vehicle {vehicle_id}'s parameters unavailable: {exc})", []
    missing = sorted(set(PX4_NAMES.values()) - set(reply.values))
    if len(missing) == len(PX4_NAMES):
        return None, (f"{DEFAULT_GUIDANCE_SOURCE} (vehicle {vehicle_id} has reported no guidance "
                      "parameter yet)"), []
    warnings = []
    if missing:
        warnings.append(f"vehicle {vehicle_id} has not reported {', '.join(missing)}: "
                        "predicted with PX4 v1.16.0's defaults for them")
    try:
        guidance = GuidanceParams.from_px4_params(reply.values)
    except InputError as exc:
        raise InputError(f"vehicle {vehicle_id}'s own parameters cannot be flown by the prediction: "
                         f"{exc}") from None
    return guidance, f"vehicle {vehicle_id}'s parameters", warnings


def handle_request(request: CalcRequest, guidance_for: GuidanceLookup | None = None) -> CalcReply:
    """Compute one mission; an :class:`~shared.errors.InputError` becomes the error reply's text.

    ``guidance_for`` finds the vehicle's parameters (none: PX4 v1.16.0 defaults)."""
    guidance: GuidanceParams | None = None
    source, extra = DEFAULT_GUIDANCE_SOURCE, list[str]()
    if guidance_for is not None and request.options.predict_trajectory:
        guidance, source, extra = guidance_for(request.mission.vehicle.id)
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
    _served["n"] += 1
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


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Serve the calculation queryable."""
    bus = ctx.bus
    return [ctx.bus.serve(keys.calc_run(), CalcRequest,
                          lambda request: handle_request(request, lambda v: vehicle_guidance(bus, v)))]


def describe() -> str:
    """One line for the trace."""
    return f"calculation: serving {keys.calc_run().expr}, {_served['n']} missions computed"
