"""Camera-driven sampling: a sensor's optics (by catalogue name or written out) turn an overlap into the
sample spacing and a ground sample distance into a check on every waypoint's standoff. Expectations are the
pinhole camera's formulas written out here (footprint d w / f, GSD 1000 d p / f with p the pixel pitch),
not the project's camera module."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pydantic import ValidationError
from small_missions import mission

from services.calculation.planner import plan_mission
from shared.errors import InputError
from shared.messages.mission import MissionSpec, SensorSpec

P1 = {"width_mm": 35.9, "height_mm": 24.0, "focal_mm": 35.0, "width_px": 8192, "height_px": 5460}


def with_camera(overlap: float | None = None, gsd: float | None = None, kind: str = "line",
                **sensor: object) -> MissionSpec:
    raw = mission(kind)
    raw["vehicle"]["sensors"] = [{"id": "rgb", "kind": "optical", "camera": "dji_zenmuse_p1_35mm", **sensor}]
    process = raw["inspections"][0]["processes"][0]
    if overlap is not None:
        del process["linear_sampling_distance_m"]
        process["overlap_pct"] = overlap
    if gsd is not None:
        process["ground_sample_distance_mm"] = gsd
    return MissionSpec.model_validate(raw)


def test_an_overlap_sets_the_spacing_from_the_footprint_at_the_middle_standoff() -> None:
    spec = with_camera(overlap=80.0)
    plan = plan_mission(spec)
    d_med = 5.0  # the small mission's band is 4-6 m
    short_side = d_med * P1["height_mm"] / P1["focal_mm"]  # 3.43 m
    spacing = (1 - 0.80) * short_side
    samples = np.array([t.point_enu_m for w in plan.flight_plan.waypoints for t in w.targets])
    gaps = np.linalg.norm(np.diff(samples, axis=0), axis=1)
    assert gaps.max() <= spacing + 1e-6 and gaps.min() > 0.9 * spacing  # evenly, at most the spacing
    (optics,) = plan.measurement_plan.optics
    assert optics.spacing_m == pytest.approx(spacing) and optics.overlap_asked_pct == 80.0
    assert optics.overlap_pct == pytest.approx(80.0)
    pitch = max(P1["width_mm"] / P1["width_px"], P1["height_mm"] / P1["height_px"])
    for w in plan.flight_plan.waypoints:
        if w.targets:
            assert 4.0 - 1e-6 <= w.standoff_m <= 6.0 + 1e-6
    assert optics.gsd_min_mm == pytest.approx(1000 * min(w.standoff_m for w in plan.flight_plan.waypoints
                                                         if w.targets) * pitch / P1["focal_mm"])


def test_a_detail_the_band_cannot_give_is_warned_waypoint_by_waypoint() -> None:
    pitch = max(P1["width_mm"] / P1["width_px"], P1["height_mm"] / P1["height_px"])
    reach_m = 4.5  # inside the 4-6 m band, nearer than the middle standoff the waypoints stand at
    asked = 1000 * reach_m * pitch / P1["focal_mm"]  # the detail the camera gives at 4.5 m
    plan = plan_mission(with_camera(gsd=asked))
    far = [w for w in plan.flight_plan.waypoints if w.targets and w.standoff_m > reach_m + 1e-9]
    (optics,) = plan.measurement_plan.optics
    assert len(far) == optics.waypoints > 0 and optics.waypoints_coarser == len(far)
    assert optics.gsd_asked_mm == pytest.approx(asked)
    assert any(f"{len(far)} of {optics.waypoints} waypoint(s) see coarser than the {asked:g} mm/px" in w
               and "farther than 4.5 m" in w for w in plan.warnings), plan.warnings
    fine = plan_mission(with_camera(gsd=1000 * 6.5 * pitch / P1["focal_mm"]))  # reached from the whole band
    assert fine.measurement_plan.optics[0].waypoints_coarser == 0
    assert not any("coarser" in w for w in fine.warnings)


def test_optics_written_out_or_named_and_their_fields_of_view() -> None:
    named = SensorSpec(id="c", camera="dji_zenmuse_p1_35mm")
    written = SensorSpec(id="c", sensor_width_mm=35.9, sensor_height_mm=24.0, focal_length_mm=35.0,
                         image_width_px=8192, image_height_px=5460)
    assert named.camera_model == written.camera_model
    assert named.horizontal_fov_deg == pytest.approx(math.degrees(2 * math.atan(35.9 / 70.0)))
    assert written.vertical_fov_deg == pytest.approx(math.degrees(2 * math.atan(24.0 / 70.0)))
    assert SensorSpec.model_validate_json(named.model_dump_json()) == named  # a round trip
    with pytest.raises(ValidationError, match="not in the catalogue"):
        SensorSpec(id="c", camera="hasselblad")
    with pytest.raises(ValidationError, match="sensor_width_mm given without"):
        SensorSpec(id="c", sensor_width_mm=10.0)
    with pytest.raises(ValidationError, match="horizontal_fov_deg: 40 deg, but the camera's optics give"):
        SensorSpec(id="c", camera="dji_zenmuse_p1_35mm", horizontal_fov_deg=40.0)
    with pytest.raises(ValidationError, match=r"focal_length_mm: 50\.0, but camera dji_zenmuse_p1_35mm "):
        SensorSpec(id="c", camera="dji_zenmuse_p1_35mm", focal_length_mm=50.0)


def test_asking_optics_of_a_sensor_without_them_names_the_field() -> None:
    raw = mission("line")
    process = raw["inspections"][0]["processes"][0]
    del process["linear_sampling_distance_m"]
    process["overlap_pct"] = 70.0
    with pytest.raises(InputError,
                       match=r"inspections\[0\]\.processes\[0\]\.overlap_pct: sensor 'rgb' states no optics"):
        plan_mission(MissionSpec.model_validate(raw))
    process["linear_sampling_distance_m"] = 2.0
    with pytest.raises(ValidationError, match="overlap_pct: give it or linear_sampling_distance_m, not both"):
        MissionSpec.model_validate(raw)
