"""The coverage of a recorded flight: the assignment, measurements and navigation read back from its MCAP."""

from __future__ import annotations

from pathlib import Path

from services.drone_interface.recording import read_messages
from services.measurement.coverage import coverage_report
from shared.errors import InputError
from shared.messages.measurement import CoverageReport, Measurement
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import MeasurementAssignment, VehicleAttitude

__all__ = ["coverage_from_recording"]

_MODELS = {m.SCHEMA: m for m in (MeasurementAssignment, Measurement, VehiclePosition, VehicleAttitude)}


def coverage_from_recording(recording: Path, out_dir: Path | None = None) -> CoverageReport:
    """Mark every sampling point of the recorded flight's plan captured or missed (with the reason).

    Raises
    ------
    InputError
        The recording holds no measurement assignment (the onboard controller was never given one).
    """
    found: dict[str, list[object]] = {name: [] for name in _MODELS}
    for message in read_messages(recording):
        model = _MODELS.get(message.schema_name)
        if model is not None and message.topic.startswith("/bus/"):
            found[message.schema_name].append(model.model_validate_json(message.data))
    assignments = found[MeasurementAssignment.SCHEMA]
    if not assignments:
        raise InputError(f"{recording}: no measurement assignment recorded (was the flight started by MDS?)")
    assignment = assignments[-1]
    assert isinstance(assignment, MeasurementAssignment)
    return coverage_report(
        assignment,
        [m for m in found[Measurement.SCHEMA] if isinstance(m, Measurement)],
        positions=[p for p in found[VehiclePosition.SCHEMA] if isinstance(p, VehiclePosition)],
        attitudes=[a for a in found[VehicleAttitude.SCHEMA] if isinstance(a, VehicleAttitude)],
        out_dir=out_dir,
    )
