"""What the drone interface must not forget when it dies: the flight each vehicle is on, kept on disk.

One file per vehicle, ``<state_dir>/drone_interface/vehicle-<id>.json``, written whole (temporary file,
fsync, rename) at each step of a flight and removed when the flight ends::

    upload verified --> phase "ready"  (the mission aboard, its assignment, its recording)
    start accepted  --> phase "flying" (and each camera's image count when the flight began)
    flight ended or mission aboard unknown --> no file

A drone interface started while such a file exists takes the flight back
(:meth:`services.drone_interface.controller.VehicleController.resume`): it reads the mission back from
the vehicle and compares it with the one kept here before it counts as aboard, and records on in a new
segment of the same flight's recording (:func:`services.drone_interface.recording.flight_segments`).
A file that cannot be read is moved aside (``.bad``) with an error in the log, never half-trusted.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from shared.files import write_files_atomically
from shared.messages.mavlink import MavMission
from shared.messages.vehicle import MeasurementAssignment

__all__ = ["FlightJournal", "JournalStore"]

_log = logging.getLogger(__name__)


class FlightJournal(BaseModel):
    """One vehicle's flight as the drone interface last knew it."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    version: Literal[1] = 1
    vehicle_id: str
    mission_id: str
    phase: Literal["ready", "flying"]
    mission: MavMission
    assignment: MeasurementAssignment | None = None
    recording_first: str | None = Field(default=None, description="the flight's first recording segment")
    recording_segments: int = Field(default=0, ge=0, description="segments begun so far")
    camera_baselines: dict[int, int | None] = Field(
        default_factory=dict, description="camera component -> its image count when the flight began")
    started_unix_ns: int | None = None


class JournalStore:
    """The journals of a drone interface's vehicles under ``folder``."""

    def __init__(self, folder: Path | str) -> None:
        self.folder = Path(folder)

    def _path(self, vehicle_id: str) -> Path:
        return self.folder / f"vehicle-{vehicle_id}.json"

    def load(self, vehicle_id: str) -> FlightJournal | None:
        """The vehicle's journal, or None; an unreadable one is moved aside and logged."""
        path = self._path(vehicle_id)
        try:
            text = path.read_text(encoding="utf-8")
        except FileNotFoundError:
            return None
        try:
            journal = FlightJournal.model_validate_json(text)
            if journal.vehicle_id != vehicle_id:
                raise ValueError(f"it is vehicle {journal.vehicle_id!r}'s")
        except (ValidationError, ValueError) as exc:
            aside = path.with_suffix(".json.bad")
            path.replace(aside)
            _log.error("flight journal unreadable: moved aside, the flight is not taken back",
                       extra={"vehicle": vehicle_id, "path": str(aside), "error": str(exc)[:500]})
            return None
        return journal

    def save(self, journal: FlightJournal) -> None:
        """Write the journal whole: a crash leaves the old one or the new one, never a mix."""
        write_files_atomically(self.folder, {self._path(journal.vehicle_id).name: journal.model_dump_json()})

    def clear(self, vehicle_id: str) -> None:
        self._path(vehicle_id).unlink(missing_ok=True)
