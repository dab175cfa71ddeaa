"""Loading mission files and writing plan files (atomically: all files or none)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from services.calculation.planner import PlanResult
from shared.errors import InputError
from shared.files import write_files_atomically
from shared.messages.base import MdsMessage
from shared.messages.mission import MissionSpec

__all__ = ["FLIGHT_PLAN_FILE", "MEASUREMENT_PLAN_FILE", "load_mission", "plan_files", "write_plan_outputs"]

FLIGHT_PLAN_FILE = "flight_plan.json"
MEASUREMENT_PLAN_FILE = "measurement_plan.json"


def _loc(loc: tuple[int | str, ...]) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif part in {
            "point",
            "line",
            "polyline",
            "catenary",
            "polygon",
            "circle",
            "cylinder",
            "truncated_cylinder",
            "cone",
            "truncated_cone",
            "prism",
            "pyramid",
            "normal",
            "constant_tilt_yaw",
            "constant_tilt_normal_yaw",
        }:
            continue  # the discriminator tag pydantic inserts for union members
        else:
            out += f".{part}" if out else str(part)
    return out or "(mission)"


def load_mission(path: Path | str) -> MissionSpec:
    """Read a mission from a YAML (``.yaml``/``.yml``) or JSON file.

    Raises
    ------
    InputError
        The file is unreadable, not YAML/JSON, or not a valid mission; the message names the file and
        the first offending field.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"{path}: cannot read the mission file ({exc.strerror or exc})") from exc
    try:
        data: Any = json.loads(text) if path.suffix.lower() == ".json" else yaml.safe_load(text)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise InputError(
            f"{path}: not valid {'JSON' if path.suffix.lower() == '.json' else 'YAML'}: {exc}"
        ) from exc
    if not isinstance(data, dict):
        raise InputError(f"{path}: a mission file must hold a mapping, got {type(data).__name__}")
    try:
        return MissionSpec.model_validate(data)
    except ValidationError as exc:
        first = exc.errors()[0]
        more = f" (and {exc.error_count() - 1} more)" if exc.error_count() > 1 else ""
        raise InputError(f"{path}: {_loc(first['loc'])}: {first['msg']}{more}") from exc


def _dump(message: MdsMessage) -> bytes:
    return message.model_dump_json(indent=1).encode("utf-8")


def plan_files(result: PlanResult) -> dict[str, bytes]:
    """File name -> content of the two plan files."""
    return {
        FLIGHT_PLAN_FILE: _dump(result.flight_plan),
        MEASUREMENT_PLAN_FILE: _dump(result.measurement_plan),
    }


def write_plan_outputs(result: PlanResult, out_dir: Path | str) -> list[Path]:
    """Write ``flight_plan.json`` and ``measurement_plan.json`` into ``out_dir`` (created if needed)
    all or nothing (see :func:`shared.files.write_files_atomically`). Returns the written paths."""
    return write_files_atomically(out_dir, plan_files(result))
