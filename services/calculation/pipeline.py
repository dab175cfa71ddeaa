"""The whole calculation of one mission: flight plan, measurement plan, MAVLink missions and exports.

Stateless (the calculation service holds nothing between requests): the same function serves
``mds calc`` and the ``mds/calc/run`` queryable, so both give the same products for the same mission.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from services.calculation.outputs import plan_files
from services.calculation.planner import PlanResult, plan_mission
from shared.files import write_files_atomically
from shared.mavlink import export_files, translate
from shared.messages.mavlink import MavMission
from shared.messages.mission import MissionSpec

__all__ = ["CalcProducts", "Progress", "calculate", "write_outputs"]

Progress = Callable[[str, float], None]
"""Called with a stage name and the fraction done (0..1) of the whole calculation."""


@dataclass(frozen=True)
class CalcProducts:
    """Everything one calculation produced, and the files to write for it (name -> content)."""

    mission: MissionSpec
    plan: PlanResult
    missions: tuple[MavMission, ...]
    files: dict[str, bytes | str] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def calculate(
    mission: MissionSpec,
    *,
    profile: str = "px4",
    max_items: int | None = None,
    camera_items: bool = True,
    progress: Progress | None = None,
) -> CalcProducts:
    """Plan a mission and translate it for its vehicle.

    Parameters
    ----------
    mission
        A validated mission specification.
    profile, max_items, camera_items
        MAVLink translation options (see :func:`shared.mavlink.translate`).
    progress
        Optional progress callback.

    Raises
    ------
    InputError
        The mission cannot be planned or translated; the message names the offending field.
    """

    def report(stage: str, fraction: float) -> None:
        if progress is not None:
            progress(stage, fraction)

    plan = plan_mission(
        mission, progress=lambda stage, f: report("planned" if stage == "done" else stage, 0.85 * f)
    )
    report("mavlink", 0.9)
    missions = translate(
        plan.flight_plan,
        plan.measurement_plan,
        mission,
        profile=profile,
        max_items=max_items,
        camera_items=camera_items,
    )
    files: dict[str, bytes | str] = dict(plan_files(plan))
    files.update(export_files(missions, plan.flight_plan, mission))
    warnings = list(plan.warnings)
    if len(missions) > 1:
        warnings.append(
            f"the mission needs {len(missions)} flights: it exceeds the vehicle's mission capacity"
        )
    report("done", 1.0)
    return CalcProducts(
        mission=mission, plan=plan, missions=tuple(missions), files=files, warnings=tuple(warnings)
    )


def write_outputs(products: CalcProducts, out_dir: Path | str) -> list[Path]:
    """Write every product file into ``out_dir``, all or nothing."""
    return write_files_atomically(out_dir, products.files)
