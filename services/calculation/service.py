"""Bus adapter of the calculation service: serves ``mds/calc/run`` (CalcRequest -> CalcReply).

Stateless: each request carries its whole mission and gets every product back; nothing is kept. The
prediction flies the mission's vehicle with that vehicle's own autopilot parameters, asked of the drone
interface (``mds/vehicles/<id>/parameters``) for each request; where no drone interface knows the
vehicle, with PX4 v1.16.0's defaults, and the reply says which.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence

from services.calculation.pipeline import DEFAULT_GUIDANCE_SOURCE
from services.calculation.prediction import GuidanceParams
from services.calculation.prediction.guidance import PX4_NAMES
from services.calculation.reply import calc_reply
from services.calculation.worker import run_budgeted, warm
from shared.bus import keys
from shared.bus.api import Bus, Handle
from shared.config import CalculationSettings
from shared.errors import BusError, InputError
from shared.messages.calc import CalcReply, CalcRequest
from shared.messages.vehicle import ParametersRequest, VehicleParameters
from shared.runtime import ServiceContext

__all__ = ["SERVICE", "GuidanceLookup", "attach", "describe", "handle_budgeted", "handle_request",
           "vehicle_guidance"]

SERVICE = "calculation"

_log = logging.getLogger(__name__)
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
    """Compute one mission in this process; an :class:`~shared.errors.InputError` becomes the error
    reply's text.

    ``guidance_for`` finds the vehicle's parameters (none: PX4 v1.16.0 defaults)."""
    reply = calc_reply(request, *_guidance(request, guidance_for))
    _served["n"] += 1
    return reply


def handle_budgeted(request: CalcRequest, guidance_for: GuidanceLookup | None, settings: CalculationSettings
                    ) -> CalcReply:
    """:func:`handle_request` in a child process held to ``settings.cpu_budget_s`` of CPU time and
    ``settings.wall_limit_s`` (:func:`services.calculation.worker.run_budgeted`)."""
    guidance, source, extra = _guidance(request, guidance_for)
    payload = (request.model_dump_json().encode(), None if guidance is None else guidance.to_px4_params(),
               source, extra)
    body = run_budgeted(payload, budget_s=settings.cpu_budget_s, wall_s=settings.wall_limit_s)
    _served["n"] += 1
    return CalcReply.model_validate_json(body)


def _guidance(request: CalcRequest, guidance_for: GuidanceLookup | None
              ) -> tuple[GuidanceParams | None, str, list[str]]:
    if guidance_for is None or not request.options.predict_trajectory:
        return None, DEFAULT_GUIDANCE_SOURCE, []
    return guidance_for(request.mission.vehicle.id)


def attach(ctx: ServiceContext) -> Sequence[Handle]:
    """Serve the calculation queryable."""
    bus = ctx.bus
    settings = ctx.settings.calculation

    def serve(request: CalcRequest) -> CalcReply:
        return handle_budgeted(request, lambda v: vehicle_guidance(bus, v), settings)

    # the fork server started beside serving: a request that comes first waits for it, no longer
    threading.Thread(target=warm, name="calculation-warm", daemon=True).start()
    return [ctx.bus.serve(keys.calc_run(), CalcRequest, serve, concurrency=settings.workers)]


def describe() -> str:
    """One line for the trace."""
    return f"calculation: serving {keys.calc_run().expr}, {_served['n']} missions computed"
