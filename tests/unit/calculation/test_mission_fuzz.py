"""Hostile mission files: each one is computed or refused with an error that names the field, never a
traceback and never minutes of work (issue 14, items 4 and 7).

Hypothesis mutates the small missions of every primitive (tests/support/small_missions.py) the way a
careless editor or a hostile user would: any leaf replaced by an extreme or ill-typed value, a number
scaled by up to 10^4 either way, lists grown past every bound, vertices collapsed onto a line or a point,
keys deleted or misspelt, values nested thousands deep; written as YAML or JSON and read with
:func:`load_mission` as ``mds calc`` reads it. Each example runs under a CPU-time alarm (ITIMER_PROF),
so a hang fails the test with the input that caused it instead of stalling the suite.
"""

from __future__ import annotations

import json
import math
import re
import signal
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pytest
import small_missions
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from services.calculation.outputs import load_mission
from services.calculation.pipeline import calculate
from services.calculation.planner import plan_mission
from shared.errors import InputError

PLAN_EXAMPLES = 1000
CALC_EXAMPLES = 100
CPU_LIMIT_S = 20.0
"""CPU seconds one example may take: the slowest legal mutations plan in about a second and compute in
about 10; what runs past this is a hang (the alarm is not a speed target)."""

FIELD_FIRST = re.compile(r"^(\(mission\)|[a-z_][a-z0-9_]*)(\[\d+\]|\.[a-z_][a-z0-9_]*)*: ")
"""A refusal starts with the path of the field it is about, then a colon (after the file's name, from
the loader): ``inspections[0].shape.radius_m: ...``, ``standof: Extra inputs ...`` (a misspelt key names
itself)."""
WHOLE_FILE = ("bytes; a mission file holds at most", "nested too deeply", "not valid YAML", "not valid JSON",
              "a mission file must hold a mapping", "cannot read the mission file")
"""Refusals that are about the file as a whole, not a field of it."""

_DEEP = "@@deep@@"
EXTREME_FLOATS = st.sampled_from([0.0, -0.0, 5e-324, 1e-9, -1.0, 1e6, 9.2e18, 1e30, 1e308, -1e308,
                                  math.inf, -math.inf, math.nan])
HOSTILE = st.one_of(
    EXTREME_FLOATS,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**20), 10**20),
    st.text(max_size=6),
    st.none(),
    st.booleans(),
    st.sampled_from([[], {}, [1.0, 2.0], [0.0, 0.0, 0.0], {"kind": "point"}]),
)


class _OverBudget(Exception):
    pass


@contextmanager
def cpu_alarm(seconds: float) -> Iterator[None]:
    """Raise :class:`_OverBudget` in this thread once it has used ``seconds`` of CPU time."""

    def expire(_signum: int, _frame: object) -> None:
        raise _OverBudget

    previous = signal.signal(signal.SIGPROF, expire)
    signal.setitimer(signal.ITIMER_PROF, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_PROF, 0.0)
        signal.signal(signal.SIGPROF, previous)


def _leaves(node: Any, path: tuple[Any, ...] = ()) -> Iterator[tuple[tuple[Any, ...], Any]]:
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(node, list):
        for k, v in enumerate(node):
            yield from _leaves(v, (*path, k))
    if path:
        yield path, node


def _at(node: Any, path: tuple[Any, ...]) -> Any:
    for k in path:
        node = node[k]
    return node


def _mutate(data: st.DataObject, mission: dict[str, Any]) -> str:
    """Apply one drawn mutation to ``mission``; what it did, for the failure report."""
    paths = [p for p, _ in _leaves(mission)]
    ops = ["value", "value", "scale", "grow", "collapse", "delete", "extra", "deep"]
    op = data.draw(st.sampled_from(ops))
    if op == "value":
        path = data.draw(st.sampled_from(paths))
        value = data.draw(HOSTILE)
        _at(mission, path[:-1])[path[-1]] = value
        return f"{path} = {value!r}"
    if op == "scale":
        numbers = [p for p, v in _leaves(mission) if isinstance(v, float)]
        path = data.draw(st.sampled_from(numbers))
        factor = 10.0 ** data.draw(st.floats(-4.0, 4.0))
        _at(mission, path[:-1])[path[-1]] *= factor
        return f"{path} *= {factor:g}"
    lists = [p for p, v in _leaves(mission) if isinstance(v, list) and v and isinstance(v[0], dict)]
    if op == "grow":
        path = data.draw(st.sampled_from(lists))
        items = _at(mission, path)
        n = data.draw(st.sampled_from([5, 40, 1001]))
        last = json.dumps(items[-1])
        for k in range(n):
            item = json.loads(last)  # copies of the last item, each its own id
            if not isinstance(item, dict):
                items.append(item)
                continue
            if isinstance(item.get("latitude_deg"), float) and isinstance(item.get("longitude_deg"), float):
                item["latitude_deg"] += 3e-7 * math.sin(k)  # a point a few centimetres on, round a circle
                item["longitude_deg"] += 3e-7 * math.cos(k)
            if "id" in item:
                item["id"] = f"{item['id']}-{k}"
            items.append(item)
        return f"{path} grown by {n}"
    if op == "collapse":
        points = [p for p in lists if isinstance(_at(mission, p)[0].get("longitude_deg"), float)]
        if points:
            path = data.draw(st.sampled_from(points))
            items = _at(mission, path)
            line = data.draw(st.booleans())
            for k, item in enumerate(items):
                if isinstance(item, dict):  # (an earlier mutation may have put anything there)
                    item.update({key: items[0][key] for key in items[0]})
                    if line:
                        item["longitude_deg"] += 2e-5 * k
            return f"{path} collapsed onto a {'line' if line else 'point'}"
        op = "delete"
    if op == "delete":
        path = data.draw(st.sampled_from([p for p in paths if isinstance(p[-1], str)]))
        del _at(mission, path[:-1])[path[-1]]
        return f"{path} deleted"
    if op == "extra":
        mappings = [p for p, v in _leaves(mission) if isinstance(v, dict)] + [()]
        path = data.draw(st.sampled_from(mappings))
        _at(mission, path)["standof"] = 1.0
        return f"{path} + unknown key"
    path = data.draw(st.sampled_from(paths))
    _at(mission, path[:-1])[path[-1]] = _DEEP
    return f"{path} nested deep"


def _hostile_file(data: st.DataObject, folder: Path) -> tuple[Path, list[str]]:
    kind = data.draw(st.sampled_from(sorted(small_missions.SHAPES)))
    mission = small_missions.mission(kind, data.draw(st.sampled_from([None, 0, 1, 2])))
    done = [f"{kind} mission"]
    for _ in range(data.draw(st.integers(1, 3))):
        done.append(_mutate(data, mission))
        if done[-1].endswith("nested deep"):
            break
    as_json = data.draw(st.booleans())
    text = json.dumps(mission) if as_json else yaml.dump(mission, Dumper=yaml.CSafeDumper)
    if _DEEP in text:
        depth = data.draw(st.sampled_from([50, 5000, 100_000]))
        text = text.replace(f'"{_DEEP}"' if as_json else _DEEP, "[" * depth + "1" + "]" * depth)
        done.append(f"depth {depth}")
    path = folder / ("mission.json" if as_json else "mission.yaml")
    path.write_text(text)
    return path, done


def _check_refusal(message: str, path: Path, done: list[str]) -> None:
    text = message.removeprefix(f"{path}: ")
    assert text, done
    assert FIELD_FIRST.match(text) or any(w in text for w in WHOLE_FILE), (done, message)


def _outcome(path: Path, done: list[str], compute: Any) -> None:
    try:
        with cpu_alarm(CPU_LIMIT_S):
            mission = load_mission(path)
            compute(mission)
    except InputError as exc:
        _check_refusal(str(exc), path, done)
    except _OverBudget:
        pytest.fail(f"more than {CPU_LIMIT_S:g} CPU-s: {done}")


@pytest.mark.slow
@settings(max_examples=PLAN_EXAMPLES, deadline=None, database=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.data())
def test_hostile_missions_are_planned_or_refused_by_field(data: st.DataObject) -> None:
    with tempfile.TemporaryDirectory() as folder:
        path, done = _hostile_file(data, Path(folder))
        _outcome(path, done, plan_mission)


@pytest.mark.slow
@settings(max_examples=CALC_EXAMPLES, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(st.data())
def test_hostile_missions_are_computed_or_refused(data: st.DataObject) -> None:
    """The whole calculation (prediction and MAVLink translation too); the prediction's own refusals
    (a waypoint never reached, a flight past six hours, a reserve no battery keeps) name the waypoint
    or the option instead of a mission field."""
    with tempfile.TemporaryDirectory() as folder:
        path, done = _hostile_file(data, Path(folder))
        try:
            with cpu_alarm(CPU_LIMIT_S * 3):
                calculate(load_mission(path))
        except InputError as exc:
            assert str(exc), done
        except _OverBudget:
            pytest.fail(f"more than {CPU_LIMIT_S * 3:g} CPU-s: {done}")


def test_the_alarm_stops_a_hang() -> None:
    """The fuzz's guard itself: a busy loop is interrupted at its CPU limit."""
    with pytest.raises(_OverBudget), cpu_alarm(0.2):
        while True:
            pass
