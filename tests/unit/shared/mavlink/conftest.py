"""Plans of the example missions, computed once per test session by the real planner."""

from __future__ import annotations

from pathlib import Path

import pytest

from services.calculation.outputs import load_mission
from services.calculation.planner import plan_mission

EXAMPLES = Path(__file__).resolve().parents[4] / "examples"


@pytest.fixture(scope="session")
def planned():
    """Callable: example name -> (mission, flight plan, measurement plan)."""
    cache: dict[str, tuple] = {}

    def get(name: str):
        if name not in cache:
            mission = load_mission(EXAMPLES / f"{name}.yaml")
            result = plan_mission(mission)
            cache[name] = (mission, result.flight_plan, result.measurement_plan)
        return cache[name]

    return get
