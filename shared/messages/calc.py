"""Calculation request and reply: what the definition service asks on ``mds/calc/run`` and gets back.

The calculation is stateless: the request carries the whole mission; the reply carries every product
the definition service stores and serves (flight plan, measurement plan, exports as text).
"""

from __future__ import annotations

from typing import Any

from pydantic import Field

from shared.messages.base import MdsMessage
from shared.messages.mavlink import MavMission
from shared.messages.mission import MissionSpec
from shared.messages.plan import FlightPlan, MeasurementPlan

__all__ = ["CalcOptions", "CalcReply", "CalcRequest"]


class CalcOptions(MdsMessage):
    """What to compute besides the flight plan."""

    predict_trajectory: bool = Field(default=True, description="run the trajectory prediction too")
    exports: tuple[str, ...] = Field(
        default=("wpl", "plan"), description="export formats to include as text: 'wpl' (QGC WPL 110), 'plan'"
    )


class CalcRequest(MdsMessage):
    """Compute a mission: served by the calculation service on ``keys.calc_run()``."""

    SCHEMA = "mds.CalcRequest/6"

    request_id: str = Field(min_length=1)
    mission: MissionSpec
    options: CalcOptions = Field(default_factory=CalcOptions)


class CalcReply(MdsMessage):
    """The products of one calculation.

    ``prediction`` is a JSON-safe summary of the predicted trajectory or ``None`` when it was not
    computed; the definition service reads ``duration_s`` (s), ``flights`` (count) and
    ``samples_enu_m`` (a list of ``[east, north, up]`` points, m, for display) from it when present.
    ``wpl_text`` is the QGC WPL 110 file, ``plan_json`` the QGroundControl ``.plan`` file as text (of the
    first flight); ``missions`` holds every upload (version 2 added it).
    """

    SCHEMA = "mds.CalcReply/4"

    request_id: str = Field(min_length=1)
    flight_plan: FlightPlan
    measurement_plan: MeasurementPlan
    prediction: dict[str, Any] | None = None
    wpl_text: str
    plan_json: str
    missions: tuple[MavMission, ...] = Field(
        default=(), description="the uploads, one per flight; wpl_text and plan_json are the first one's"
    )
    warnings: tuple[str, ...] = ()
