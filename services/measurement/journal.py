"""What the onboard measurement controller must not forget when it dies, kept beside its images.

Under ``<out_root>/<mission>/<vehicle>/`` (the folder the images go to):

* ``assignment.json`` — the assignment, written whole when it is loaded; ``<out_root>/current-<vehicle>.json``
  names the mission whose assignment is the current one.
* ``captures.jsonl`` — one line per capture the moment it is decided (its sequence number, slot, time,
  pose, the autopilot's image), before the image is rendered, fsynced: a capture decided is never decided
  again, and one not yet rendered is rendered after a restart.
* ``delivered.jsonl`` — the sequence numbers the flight recorder has acknowledged.

A controller started again reloads the current assignment, replays the captures into its state (what is
done stays done), renders what was not rendered and delivers what was not delivered
(:class:`services.measurement.service.MeasurementNode`). A line cut by the kill is the last one and
is dropped; anything else unreadable is an error in the log, and that file's lines from there on are
ignored, never half-trusted.
"""

from __future__ import annotations

import json
import logging
import os
import time
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from shared.files import write_files_atomically
from shared.messages.vehicle import MeasurementAssignment

__all__ = ["OnboardJournal"]

_log = logging.getLogger(__name__)


def _append(path: Path, record: dict[str, Any]) -> None:
    with open(path, "a", encoding="utf-8") as handle:
        handle.write(json.dumps(record, separators=(",", ":")) + "\n")
        handle.flush()
        os.fsync(handle.fileno())


def _lines(path: Path) -> list[dict[str, Any]]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return []
    records = []
    lines = text.split("\n")
    for n, line in enumerate(lines):
        if not line:
            continue
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError as exc:
            if n == len(lines) - 1:  # the last line, cut by the kill (no newline after it): dropped
                _log.warning("last journal line cut: dropped", extra={"path": str(path)})
            else:
                _log.error("journal line unreadable: the lines from it on are ignored",
                           extra={"path": str(path), "line": n + 1, "error": str(exc)})
            break
    return records


class OnboardJournal:
    """The journal of one vehicle's measurement controller under ``out_root``."""

    def __init__(self, out_root: Path | str, vehicle_id: str) -> None:
        self.out_root = Path(out_root)
        self.vehicle_id = vehicle_id

    def folder(self, mission_id: str) -> Path:
        return self.out_root / mission_id / self.vehicle_id

    def _pointer(self) -> Path:
        return self.out_root / f"current-{self.vehicle_id}.json"

    def begin(self, assignment: MeasurementAssignment) -> None:
        """Keep ``assignment`` as the current one. The same assignment again keeps its captures; another
        one for the same mission (planned anew) starts afresh, the old journal moved aside."""
        folder = self.folder(assignment.mission_id)
        kept = folder / "assignment.json"
        text = assignment.model_dump_json()
        if kept.is_file() and kept.read_text(encoding="utf-8") != text:
            stamp = time.time_ns()
            for name in ("captures.jsonl", "delivered.jsonl", "assignment.json"):
                if (folder / name).exists():
                    (folder / name).replace(folder / f"{name}.replaced-{stamp}")
        write_files_atomically(folder, {kept.name: text})
        pointer = self._pointer()
        current = json.dumps({"mission_id": assignment.mission_id})
        write_files_atomically(pointer.parent, {pointer.name: current})

    def current(self) -> MeasurementAssignment | None:
        """The assignment last begun, or None (none yet, or unreadable: logged)."""
        try:
            mission_id = json.loads(self._pointer().read_text(encoding="utf-8"))["mission_id"]
            text = (self.folder(str(mission_id)) / "assignment.json").read_text(encoding="utf-8")
            assignment = MeasurementAssignment.model_validate_json(text)
        except FileNotFoundError:
            return None
        except (ValueError, KeyError, TypeError, ValidationError) as exc:
            _log.error("kept assignment unreadable: starting without one",
                       extra={"vehicle": self.vehicle_id, "error": str(exc)[:500]})
            return None
        if assignment.vehicle_id != self.vehicle_id or assignment.mission_id != mission_id:
            _log.error("kept assignment is not this vehicle's current one: starting without one",
                       extra={"vehicle": self.vehicle_id, "mission_id": assignment.mission_id})
            return None
        return assignment

    def note_capture(self, mission_id: str, record: dict[str, Any]) -> None:
        _append(self.folder(mission_id) / "captures.jsonl", record)

    def captures(self, mission_id: str) -> list[dict[str, Any]]:
        return _lines(self.folder(mission_id) / "captures.jsonl")

    def note_delivered(self, mission_id: str, seq: int) -> None:
        _append(self.folder(mission_id) / "delivered.jsonl", {"seq": seq})

    def delivered(self, mission_id: str) -> set[int]:
        return {int(r["seq"]) for r in _lines(self.folder(mission_id) / "delivered.jsonl") if "seq" in r}
