"""Trajectory prediction summary: what ``mds calc`` writes beside the flight plan (summary.json).

The sampled trajectory itself is a CSV (trajectory.csv, one row per sample, units in the header), not a
message. Durations are seconds from lift-off; energy is electrical energy drawn from the battery (Wh).
"""

from __future__ import annotations

from pydantic import Field

from shared.messages.base import MdsMessage

__all__ = ["FlightSegment", "PredictionSummary"]


class FlightSegment(MdsMessage):
    """One battery's flight: it takes off at the take-off point, flies waypoints ``first_waypoint`` to
    ``last_waypoint`` of the plan and lands at the landing point."""

    index: int = Field(ge=0)
    first_waypoint: int = Field(ge=0)
    last_waypoint: int = Field(ge=0)
    duration_s: float = Field(ge=0.0)
    energy_wh: float = Field(ge=0.0)


class PredictionSummary(MdsMessage):
    """Duration, path, energy and battery split of a predicted mission."""

    SCHEMA = "mds.PredictionSummary/2"

    mission_id: str
    vehicle_id: str
    vehicle_model: str
    duration_s: float = Field(ge=0.0, description="lift-off to touch-down of the plan flown in one go")
    path_length_m: float = Field(ge=0.0)
    max_speed_m_s: float = Field(ge=0.0)
    energy_wh: float = Field(ge=0.0)
    battery_energy_wh: float = Field(gt=0.0)
    reserve_fraction: float = Field(ge=0.0, lt=1.0)
    constant_speed_estimate_s: float = Field(ge=0.0,
                                             description="distance / cruise speed + holds, for contrast")
    dt_s: float = Field(gt=0.0)
    samples: int = Field(ge=1)
    limit_flagged_samples: int = Field(ge=0, description="samples beyond the rotor-speed or tilt limit")
    flights: tuple[FlightSegment, ...] = Field(min_length=1)
    settle_s: tuple[float, ...] = Field(
        default=(),
        description="per flight-plan waypoint, the hold before its captures (s) the uploaded mission carries",
    )
    warnings: tuple[str, ...] = ()
