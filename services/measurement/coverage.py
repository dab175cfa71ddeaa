"""Post-flight coverage: every sampling point of the plan captured or missed, with the reason; JSON + plot.

A point is *captured* when every planned capture of its process at its waypoint was recorded. A missed
point gets the first reason that applies: ``sensor_not_carried``; ``incomplete`` (some captures taken,
or the conditions held but nothing was recorded); and, from a replay of the flown navigation data through
the controller's own predicates, ``waypoint_not_reached`` (never within the acceptance radius; the
closest approach is given), ``yaw_not_coherent``, ``not_steady``; ``not_flown`` without navigation data.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

from services.measurement.controller import MeasurementController, check_assignment
from shared.messages.measurement import CoverageReport, Measurement, PointCoverage, sampling_point_id
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import MeasurementAssignment, VehicleAttitude

__all__ = ["coverage_report", "write_coverage"]


def coverage_report(
    assignment: MeasurementAssignment,
    measurements: Iterable[Measurement],
    *,
    positions: Sequence[VehiclePosition] = (),
    attitudes: Sequence[VehicleAttitude] = (),
    carried_sensor_ids: Iterable[str] | None = None,
    out_dir: Path | None = None,
) -> CoverageReport:
    """The coverage of one flight; with ``out_dir``, also ``coverage.json`` and ``coverage.png`` there.

    Parameters
    ----------
    assignment : what the controller was given.
    measurements : the flight's :class:`Measurement` messages (other missions' are ignored).
    positions, attitudes : the flight's navigation data, replayed to explain missed points.
    carried_sensor_ids : the sensors aboard (default: the mission's).
    """
    ms = [m for m in measurements if m.mission_id == assignment.mission_id]
    check = check_assignment(assignment, carried_sensor_ids)
    planned = Counter((s.waypoint_index, s.process_id) for s in check.slots)
    taken: dict[tuple[int, str], list[Measurement]] = {}
    for m in ms:
        taken.setdefault((m.waypoint_index, m.process_id), []).append(m)
    replay = MeasurementController(
        assignment.model_copy(update={"trigger": "autopilot"}), carried_sensor_ids=carried_sensor_ids
    )
    merged = sorted(
        [(p.time_s, 1, p) for p in positions] + [(a.time_s, 0, a) for a in attitudes],
        key=lambda x: (x[0], x[1]),
    )
    for _, kind, sample in merged:
        if kind:
            replay.on_position(sample)  # type: ignore[arg-type]
        else:
            replay.on_attitude(sample)  # type: ignore[arg-type]
    processes = {(x.process_id): x.sensor_id for i in assignment.measurement_plan.items for x in i.actions}
    points = []
    for wp in assignment.flight_plan.waypoints:
        for target in wp.targets:
            key = (wp.index, target.process_id)
            sensor = processes.get(target.process_id, "")
            done = taken.get(key, [])
            n_plan = planned.get(key, 0)
            pid = sampling_point_id(target)
            progress = replay.progress.get(wp.index)
            closest = progress.closest_m if progress is not None else None
            if sensor in check.unsupported_sensor_ids or n_plan == 0:
                reason, detail = (
                    "sensor_not_carried",
                    f"sensor {sensor!r} is not carried or cannot be simulated",
                )
            elif len(done) >= n_plan:
                reason, detail = "captured", ""
            elif done:
                reason, detail = "incomplete", f"{len(done)} of {n_plan} captures taken"
            elif not positions:
                reason, detail = "not_flown", "no navigation data for this flight"
            elif progress is None or not progress.within_radius:
                reason = "waypoint_not_reached"
                detail = (
                    f"closest approach {closest:.1f} m > acceptance radius "
                    f"{assignment.acceptance_radius_m:g} m"
                    if closest is not None
                    else "never within 50 m"
                )
            elif not progress.yaw_coherent:
                reason, detail = (
                    "yaw_not_coherent",
                    f"yaw never within {assignment.yaw_tolerance_deg:g} deg of {wp.yaw_deg:.1f} deg",
                )
            elif not progress.steady:
                reason, detail = "not_steady", f"never slower than {assignment.steady_speed_m_s:g} m/s there"
            else:
                reason, detail = "incomplete", "the trigger conditions held but no capture was recorded"
            captured = reason == "captured"
            points.append(
                PointCoverage(
                    point_id=pid,
                    inspection_id=target.inspection_id,
                    process_id=target.process_id,
                    subfigure=target.subfigure,
                    sample_index=target.sample_index,
                    sensor_id=sensor,
                    waypoint_index=wp.index,
                    point_enu_m=target.point_enu_m,
                    captured=captured,
                    reason=reason,
                    detail=detail,
                    planned_captures=n_plan,
                    taken_captures=len(done),
                    seen=any(pid in m.seen_point_ids for m in done) if captured else None,
                    measurement_seqs=tuple(m.seq for m in done),
                    closest_approach_m=closest,
                )
            )
    missed = Counter(p.reason for p in points if not p.captured)
    report = CoverageReport(
        mission_id=assignment.mission_id,
        vehicle_id=assignment.vehicle_id,
        planned_points=len(points),
        captured_points=sum(p.captured for p in points),
        missed_points=sum(not p.captured for p in points),
        seen_points=sum(bool(p.seen) for p in points),
        measurements=len(ms),
        missed_by_reason=dict(sorted(missed.items())),
        points=tuple(points),
    )
    if out_dir is not None:
        track = np.array(
            [
                replay.frame.geodetic_to_enu([p.latitude_deg, p.longitude_deg, p.altitude_amsl_m])
                for p in positions
            ]
        ).reshape(-1, 3)
        write_coverage(report, Path(out_dir), track_enu_m=track)
    return report


def write_coverage(
    report: CoverageReport, out_dir: Path, *, track_enu_m: np.ndarray | None = None
) -> list[Path]:
    """Write ``coverage.json`` and a top-view ``coverage.png`` (captured green, missed red by reason)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "coverage.json"
    json_path.write_text(report.model_dump_json(indent=1))
    fig, ax = plt.subplots(figsize=(7, 6), dpi=100)
    if track_enu_m is not None and len(track_enu_m):
        ax.plot(track_enu_m[:, 0], track_enu_m[:, 1], color="0.6", lw=0.8, label="flown track")
    pts = np.array([p.point_enu_m for p in report.points]).reshape(-1, 3)
    captured = np.array([p.captured for p in report.points], dtype=bool)
    if captured.any():
        ax.scatter(
            pts[captured, 0], pts[captured, 1], s=12, c="tab:green", label=f"captured ({captured.sum()})"
        )
    markers = {
        "waypoint_not_reached": "x",
        "yaw_not_coherent": "^",
        "not_steady": "s",
        "incomplete": "D",
        "sensor_not_carried": "P",
        "not_flown": "v",
    }
    for reason, marker in markers.items():
        sel = np.array([not p.captured and p.reason == reason for p in report.points], dtype=bool)
        if sel.any():
            ax.scatter(
                pts[sel, 0], pts[sel, 1], s=30, c="tab:red", marker=marker, label=f"{reason} ({sel.sum()})"
            )
    ax.set_xlabel("east (m)")
    ax.set_ylabel("north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title(
        f"{report.mission_id} / {report.vehicle_id}: {report.captured_points} of "
        f"{report.planned_points} sampling points captured"
    )
    ax.legend(loc="best", fontsize=8)
    png_path = out_dir / "coverage.png"
    fig.savefig(png_path)
    plt.close(fig)
    return [json_path, png_path]
