"""Loading mission files and writing plan files (atomically: all files or none)."""

from __future__ import annotations

import difflib
import json
from collections.abc import Sequence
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

MAX_MISSION_FILE_BYTES = 4 * 1024 * 1024
"""Largest mission file read (bytes): the examples take 10-40 kB; four times the REST API's body limit."""
_YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
"""The safe loader, in C where PyYAML was built with libyaml (some 10 times faster on a large file)."""
FLIGHT_PLAN_FILE = "flight_plan.json"
MEASUREMENT_PLAN_FILE = "measurement_plan.json"


_UNION_FIELDS = frozenset({"shape", "strategy"})
"""Fields holding a discriminated union: pydantic puts the member's ``kind`` tag after them in a location."""


def _loc(loc: tuple[int | str, ...]) -> str:
    out = ""
    previous: int | str | None = None
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        elif previous in _UNION_FIELDS:
            pass  # the discriminator tag of the union member (``shape.cylinder.radius_m``)
        else:
            out += f".{part}" if out else str(part)
        previous = part
    return out or "(mission)"


def _error_text(loc: tuple[int | str, ...], msg: str, notes: Sequence[str] = ()) -> str:
    """``field: message (notes)``; a model's own check names its fields itself (``landing: 4,048 km from
    ...``)."""
    msg = msg.removeprefix("Value error, ")
    if notes:
        msg += f" ({'; '.join(notes)})"
    return msg if not loc else f"{_loc(loc)}: {msg}"


def _yaml_line(root: yaml.Node | None, loc: tuple[int | str, ...]) -> int | None:
    """The 1-based line of the file where ``loc`` is written (its key, where it has one), or None."""
    node, line = root, None
    for part in loc:
        if isinstance(node, yaml.MappingNode):
            found = next(((k, v) for k, v in node.value
                          if isinstance(k, yaml.ScalarNode) and k.value == part), None)
            if found is None:
                break
            line, node = found[0].start_mark.line, found[1]
        elif isinstance(node, yaml.SequenceNode) and isinstance(part, int) and 0 <= part < len(node.value):
            node = node.value[part]
            line = node.start_mark.line
        else:
            break
    return None if line is None else line + 1


def _validation_message(exc: ValidationError, shown: int = 3, root: yaml.Node | None = None) -> str:
    """The first few errors, unknown keys first (a misspelt key is also reported as the missing one it
    was meant to be: the misspelling is the one that names the fix, and the field it was meant to be is
    suggested from those missing beside it), each with its line in the file where ``root`` (the YAML
    document's node tree) is given."""
    errors = exc.errors()
    # an item that failed leaves its tuple "too short" as well: the item's own error says it all
    inside = {tuple(e["loc"])[:k] for e in errors for k in range(len(e["loc"]))}  # every proper prefix
    errors = [e for e in errors if not (e["type"] == "too_short" and tuple(e["loc"]) in inside)]
    errors.sort(key=lambda e: e["type"] != "extra_forbidden")
    missing: dict[tuple[int | str, ...], list[str]] = {}
    for e in errors:
        if e["type"] == "missing" and e["loc"] and isinstance(e["loc"][-1], str):
            missing.setdefault(tuple(e["loc"][:-1]), []).append(e["loc"][-1])

    def notes(e: Any) -> list[str]:
        loc = tuple(e["loc"])
        out = []
        line = _yaml_line(root, loc) if root is not None else None
        if line is not None:
            out.append(f"line {line}")
        if e["type"] == "extra_forbidden" and loc and isinstance(loc[-1], str):
            close = difflib.get_close_matches(loc[-1], missing.get(loc[:-1], []), n=1, cutoff=0.6)
            if close:
                out.append(f"did you mean {close[0]!r}?")
        return out

    parts = [_error_text(e["loc"], e["msg"], notes(e)) for e in errors[:shown]]
    more = f" (and {len(errors) - shown} more)" if len(errors) > shown else ""
    return "; ".join(parts) + more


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
        size = path.stat().st_size
        if size > MAX_MISSION_FILE_BYTES:
            raise InputError(f"{path}: {size:,} bytes; a mission file holds at most "
                             f"{MAX_MISSION_FILE_BYTES:,} (the examples take 10-40 kB)")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise InputError(f"{path}: cannot read the mission file ({reason})") from exc
    kind = "JSON" if path.suffix.lower() == ".json" else "YAML"
    try:
        data: Any = json.loads(text) if kind == "JSON" else yaml.load(text, Loader=_YAML_LOADER)
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise InputError(f"{path}: not valid {kind}: {exc}") from exc
    except RecursionError:
        raise InputError(f"{path}: nested too deeply to be a mission ({kind} lists or mappings inside each "
                         "other thousands deep)") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: a mission file must hold a mapping, got {type(data).__name__}")
    try:
        return MissionSpec.model_validate(data)
    except ValidationError as exc:
        root = None
        if kind == "YAML":
            try:
                root = yaml.compose(text, Loader=_YAML_LOADER)
            except yaml.YAMLError:  # parsed once already: only to place the errors, never fatal
                root = None
        raise InputError(f"{path}: {_validation_message(exc, root=root)}") from exc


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
