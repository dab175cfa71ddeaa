"""The whole calculation: example missions, bad input refused by field, atomic outputs, plan models."""

from __future__ import annotations

import ast
import copy
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from services.calculation import outputs
from services.calculation.geometry import polygon_sdf_2d
from services.calculation.outputs import load_mission, write_plan_outputs
from services.calculation.planner import mission_frame, plan_mission
from services.calculation.shapes import SamplingSteps, build_geometry
from shared.errors import InputError
from shared.messages.mission import MissionSpec
from shared.messages.plan import FlightPlan, MeasurementPlan

ROOT = Path(__file__).resolve().parents[3]
EXAMPLES = sorted((ROOT / "examples").glob("*.yaml"))
CALC = ROOT / "services" / "calculation"


@pytest.fixture(scope="module")
def plans() -> dict[str, tuple[MissionSpec, FlightPlan, MeasurementPlan]]:
    out = {}
    for path in EXAMPLES:
        mission = load_mission(path)
        flight, measurement = plan_mission(mission)
        out[path.stem] = (mission, flight, measurement)
    return out


def test_all_five_examples_exist() -> None:
    assert {p.stem for p in EXAMPLES} >= {
        "hv_tower",
        "cell_tower",
        "complex",
        "oblique_cylinder",
        "solar_field",
    }


_CLOUD_STEP_M = 0.05
_CLOUD_STEP_DEG = 0.2
_CLOUD_SLACK_M = 0.05
"""A dense cloud of the sub-figure's own samples is at most this much farther than the sub-figure (half
a 5 cm grid cell's diagonal, or a 0.2 deg arc of a radius under 14 m)."""


@pytest.mark.parametrize("name", ["hv_tower", "cell_tower", "complex", "solar_field", "oblique_cylinder",
                                  "oblique_stack"])
def test_every_waypoint_is_inside_its_band(plans, name: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every inspection waypoint keeps its whole sub-figure inside the band: nothing of it nearer than the
    minimum, the sample it looks at no farther than the maximum. Measured independently of the planner's
    distance fields: against a 5 cm cloud of the sub-figure's own sampling points (a k-d tree)."""
    from scipy.spatial import cKDTree

    from services.calculation import sampling

    monkeypatch.setattr(sampling, "MAX_SAMPLES", 10**8)  # the oracle's cloud is far denser than a mission

    from services.calculation.planner import _projector

    mission, flight, _ = plans[name]
    to_enu = _projector(mission_frame(mission))
    fine = SamplingSteps(_CLOUD_STEP_M, np.radians(_CLOUD_STEP_DEG), "test")
    trees: dict[tuple[str, str], cKDTree] = {}
    by_id = {insp.id: (i, insp) for i, insp in enumerate(mission.inspections)}
    outside, misreported = [], []
    for w in flight.waypoints:
        if w.role != "inspection":
            continue
        target = w.targets[0]
        i, insp = by_id[target.inspection_id]
        key = (insp.id, target.subfigure)
        if key not in trees:
            geometry = build_geometry(insp.shape, to_enu, f"inspections[{i}].shape")
            cloud = [ss.points_enu_m for ss in geometry.samples(target.subfigure, fine)]
            trees[key] = cKDTree(np.vstack(cloud))
        nearest = float(trees[key].query(w.position_enu_m)[0])
        sight = float(np.linalg.norm(np.subtract(target.point_enu_m, w.position_enu_m)))
        band = insp.standoff
        near, far = nearest - _CLOUD_SLACK_M < band.min_m, nearest > band.max_m + _CLOUD_SLACK_M
        if near or far or sight > band.max_m + 1e-6:
            outside.append((w.index, key, round(nearest, 2), round(sight, 2)))
        if w.standoff_m is None or abs(w.standoff_m - nearest) > _CLOUD_SLACK_M:
            misreported.append((w.index, key, w.standoff_m, round(nearest, 2)))
    assert outside == []
    assert misreported == []  # the plan records the distance to the sub-figure


def test_plans_start_at_takeoff_end_at_landing_and_are_consistent(plans) -> None:
    for name, (mission, flight, measurement) in plans.items():
        wps = flight.waypoints
        assert wps[0].role == "takeoff" and wps[-1].role == "landing", name
        assert wps[0].position_enu_m == (0.0, 0.0, 0.0)
        assert [leg.start for leg in flight.legs] == list(range(len(wps) - 1))
        assert all(leg.collision_free for leg in flight.legs), name
        lengths = [
            np.linalg.norm(np.subtract(wps[leg.end].position_enu_m, wps[leg.start].position_enu_m))
            for leg in flight.legs
        ]
        assert flight.total_length_m == pytest.approx(sum(lengths))
        # every inspection waypoint looks at its first target with its yaw and tilt, no nearer than its band
        standoff = {i.id: i.standoff for i in mission.inspections}
        for w in wps:
            if w.role != "inspection":
                continue
            los = np.subtract(w.targets[0].point_enu_m, w.position_enu_m)
            tilt = np.degrees(np.arctan2(los[2], np.hypot(los[0], los[1])))
            assert tilt == pytest.approx(w.tilt_deg, abs=1e-6)
            if abs(tilt) < 89.9:
                assert (
                    np.degrees(np.arctan2(los[0], los[1])) - w.yaw_deg + 180
                ) % 360 - 180 == pytest.approx(0.0, abs=1e-6)
            band = standoff[w.inspection_id]
            assert w.standoff_m >= band.min_m - 1e-6  # the band's top: test_every_waypoint_is_inside_its_band
            assert w.height_above_takeoff_m >= mission.vehicle.min_height_above_takeoff_m
        # measurement plan: one item per waypoint with targets; hover = longest action
        by_index = {item.waypoint_index: item for item in measurement.items}
        assert set(by_index) == {w.index for w in wps if w.targets}
        for item in measurement.items:
            assert wps[item.waypoint_index].hover_s == max(a.duration_s for a in item.actions)


def test_waypoint_geodetic_matches_enu(plans) -> None:
    mission, flight, _ = plans["hv_tower"]
    frame = mission_frame(mission)
    for w in flight.waypoints[::7]:
        e = frame.geodetic_to_enu(
            [w.latitude_deg, w.longitude_deg, frame.altitude_m + w.height_above_takeoff_m]
        )
        np.testing.assert_allclose(e, w.position_enu_m, atol=1e-6)


def test_vertical_cylinder_pattern_uses_vertical_legs(plans) -> None:
    _, flight, _ = plans["cell_tower"]
    wall_legs = [
        leg
        for leg in flight.legs
        if leg.kind == "inspection"
        and flight.waypoints[leg.start].inspection_id == "antenna-head"
        and flight.waypoints[leg.start].targets[0].subfigure == "wall"
        and flight.waypoints[leg.end].targets[0].subfigure == "wall"
    ]
    vertical = [leg for leg in wall_legs if leg.changed_controls == ("up",)]
    assert len(vertical) >= 0.7 * len(wall_legs)


def test_two_processes_on_the_same_samples_share_waypoints(plans) -> None:
    """The tower lines: optical every 1 m and thermal every 2 m, same strategy: thermal stops coincide."""
    _, _, measurement = plans["hv_tower"]
    both = [item for item in measurement.items if {a.sensor_id for a in item.actions} == {"rgb", "ir"}]
    assert both
    assert all(a.captures == 2 for item in both for a in item.actions)  # 2 s / 1 s and 1 s / 0.5 s


def test_unattainable_samples_are_kept_with_reasons(plans) -> None:
    _, flight, _ = plans["oblique_cylinder"]
    codes = {r.code for s in flight.rejected for r in s.reasons}
    assert "tilt_out_of_range" in codes  # the underside of the tilted duct is seen from below
    assert any("not attainable" in w for w in flight.warnings)


def test_outputs_round_trip_and_are_atomic(plans, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mission = load_mission(ROOT / "examples" / "solar_field.yaml")
    result = plan_mission(mission)
    written = write_plan_outputs(result, tmp_path / "out")
    assert [p.name for p in written] == ["flight_plan.json", "measurement_plan.json"]
    assert FlightPlan.model_validate_json(written[0].read_text()) == result.flight_plan
    assert MeasurementPlan.model_validate_json(written[1].read_text()) == result.measurement_plan
    assert json.loads(written[0].read_text())["waypoints"][1]["role"] == "via"

    calls = {"n": 0}
    real = outputs._dump

    def failing(message):
        calls["n"] += 1
        if calls["n"] == 2:
            raise OSError("disk full")
        return real(message)

    monkeypatch.setattr(outputs, "_dump", failing)
    with pytest.raises(OSError):
        write_plan_outputs(result, tmp_path / "atomic")
    atomic = tmp_path / "atomic"
    assert not atomic.exists() or list(atomic.iterdir()) == []


def _mission_dict() -> dict:
    return yaml.safe_load((ROOT / "examples" / "complex.yaml").read_text())


def _edit(path: str, value) -> dict:
    data = _mission_dict()
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if k.isdigit() else node[k]
    last = keys[-1]
    node[int(last) if last.isdigit() else last] = value
    return data


@pytest.mark.parametrize(
    ("path", "value", "expected"),
    [
        ("inspections.1.shape.radius_m", -1.5, r"inspections\[1\]\.shape\.radius_m"),
        ("inspections.1.standoff.min_m", 9.0, r"inspections\[1\]\.standoff.*min_m"),
        ("inspections.1.processes.0.linear_sampling_distance_m", 0.0, r"linear_sampling_distance_m"),
        ("inspections.1.processes.0.angular_sampling_distance_deg", 0.0, r"angular_sampling_distance_deg"),
        ("takeoff.latitude_deg", 91.0, r"takeoff\.latitude_deg"),
        ("inspections.1.shape.base_normal_enu", [0.0, 0.0, 0.0], r"inspections\[1\]\.shape\.base_normal_enu"),
        (
            "inspections.0.shape.vertices.0.latitude_deg",
            -95.0,
            r"inspections\[0\]\.shape\.vertices\[0\]\.latitude_deg",
        ),
        # issue 14: a landing 4,500 km away was accepted (the error came later, naming waypoint 219), and a
        # shape 320 km away hung the planner's routing; 1 degree of latitude is 111.2 km on the mean sphere
        ("landing.latitude_deg", 41.453, r"landing: 111\.2 km from the take-off point.*within 10 km"),
        ("inspections.0.shape.vertices.0.latitude_deg", 43.34,
         r"inspections\[0\]\.shape\.vertices\[0\]: 32\d\.\d km"),
        # heights of 1e30 m reached numpy ("maximum allowed size")
        ("inspections.0.shape.vertices.0.height_above_takeoff_m", 1e30,
         r"inspections\[0\]\.shape\.vertices\[0\]\.height_above_takeoff_m.*less than or equal to 2000"),
        # a field named like a shape kind (a truncation plane's ``point``) is part of the path
        ("inspections.2.shape.top_plane.point.longitude_deg", None,
         r"inspections\[2\]\.shape\.top_plane\.point\.longitude_deg: Input should be a valid number"),
    ],
)
def test_bad_fields_are_refused_by_the_loader(tmp_path: Path, path: str, value, expected: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(yaml.safe_dump(_edit(path, value)))
    with pytest.raises(InputError, match=expected) as info:
        load_mission(f)
    assert str(f) in str(info.value)


def test_a_misspelt_key_is_reported_before_the_field_it_leaves_missing(tmp_path: Path) -> None:
    """``standof:`` is both an unknown key and a missing ``standoff``: the unknown key names the fix."""
    data = _mission_dict()
    data["inspections"][1]["standof"] = data["inspections"][1].pop("standoff")
    f = tmp_path / "typo.yaml"
    f.write_text(yaml.safe_dump(data))
    with pytest.raises(InputError) as info:
        load_mission(f)
    message = str(info.value)
    assert "inspections[1].standof: Extra inputs are not permitted (line " in message
    assert message.index("standof:") < message.index("inspections[1].standoff: Field required")
    # the line the typo is on, and the field it was meant to be (of those missing beside it)
    line = int(message.split("standof: Extra inputs are not permitted (line ")[1].split(";")[0])
    assert f.read_text().splitlines()[line - 1].strip().startswith("standof:")
    assert "did you mean 'standoff'?" in message



def _plan_and_write(data: dict, tmp_path: Path) -> None:
    out = tmp_path / "out"
    try:
        write_plan_outputs(plan_mission(MissionSpec.model_validate(data)), out)
    finally:
        assert not out.exists()  # nothing written


def test_degenerate_axis_is_refused(tmp_path: Path) -> None:
    data = _mission_dict()
    data["inspections"][1]["shape"]["top_center"] = copy.deepcopy(
        data["inspections"][1]["shape"]["bottom_center"]
    )
    with pytest.raises(InputError, match=r"inspections\[1\]\.shape\.top_center: coincides"):
        _plan_and_write(data, tmp_path)


@pytest.mark.parametrize(("process", "field", "value"), [
    (1, "linear_sampling_distance_m", 0.001),  # the cylinder's wall: 10^7 samples and more
    (1, "angular_sampling_distance_deg", 1e-6),
    (0, "linear_sampling_distance_m", 0.0005),  # the polygon's face grid
])
def test_a_sampling_distance_asking_for_millions_of_samples_is_refused_before_any_is_made(
        tmp_path: Path, process: int, field: str, value: float) -> None:
    """Issue 14: a 0.001 m spacing grew past 6 GB with no message. Counted before sampling: refused,
    naming the process, the sub-figure and the count."""
    data = _mission_dict()
    data["inspections"][process]["processes"][0][field] = value
    expected = (rf"inspections\[{process}\]\.processes\[0\]: sampling the \w+ at these sampling distances "
                r"would take [\d,]+ samples \(at most 100,000\)")
    with pytest.raises(InputError, match=expected):
        _plan_and_write(data, tmp_path)


def test_truncation_plane_that_misses_is_refused(tmp_path: Path) -> None:
    data = _mission_dict()
    data["inspections"][2]["shape"]["top_plane"]["point"]["height_above_takeoff_m"] = 40.0
    with pytest.raises(InputError, match=r"inspections\[2\]\.shape\.top_plane: does not cut"):
        _plan_and_write(data, tmp_path)


def test_a_base_normal_far_from_the_axis_is_refused(tmp_path: Path) -> None:
    data = _mission_dict()  # inspection 1: a vertical cylinder
    data["inspections"][1]["shape"]["base_normal_enu"] = [1.0, 0.0, 0.1]
    with pytest.raises(
        InputError, match=r"inspections\[1\]\.shape\.base_normal_enu: makes 84\.3 deg with the axis"
    ):
        _plan_and_write(data, tmp_path)


def test_the_oblique_example_is_planned_on_its_oblique_surfaces(plans) -> None:
    """The leaning stack (normal) and the oblique hopper (constant tilt, normal yaw) are attained in
    full, d_med from the real surfaces; only the pipe, seen at a constant yaw, is not: its far side faces
    away, and where the wall is seen at a grazing angle the sample lies beyond the band's far edge before
    the wall is the minimum away."""
    mission, flight, _ = plans["oblique_stack"]
    frame = mission_frame(mission)

    def to_enu(points):
        rows = [
            [q.latitude_deg, q.longitude_deg, frame.altitude_m + q.height_above_takeoff_m] for q in points
        ]
        return frame.geodetic_to_enu(np.array(rows))

    rejected = {(r.target.inspection_id, reason.code) for r in flight.rejected for reason in r.reasons}
    assert rejected == {("pipe", "no_solution"), ("pipe", "outside_standoff_band")}
    for k, insp in enumerate(mission.inspections):
        g = build_geometry(insp.shape, to_enu, f"inspections[{k}].shape")
        assert g.oblique  # type: ignore[attr-defined]
        if insp.id == "pipe":
            continue
        process = insp.processes[0]
        steps = SamplingSteps(
            process.linear_sampling_distance_m, np.radians(process.angular_sampling_distance_deg), "p"
        )
        n_samples = sum(len(ss) for sub in process.subfigures or () for ss in g.samples(sub, steps))
        wps = [w for w in flight.waypoints if w.inspection_id == insp.id and w.role == "inspection"]
        assert sum(len(w.targets) for w in wps) == n_samples
        positions = np.array([w.position_enu_m for w in wps])
        if insp.strategy.kind == "normal":  # the sample is the nearest point of the whole solid
            field = g.collider(insp.id).distance(positions)
        else:  # constant tilt: d_med from the lateral surface, wherever its nearest point is
            field = g.surface.signed_distance(positions)  # type: ignore[attr-defined]
        np.testing.assert_allclose(field, insp.standoff.med_m, atol=1e-6, err_msg=insp.id)


def test_non_planar_and_self_intersecting_polygons_are_refused(tmp_path: Path) -> None:
    data = _mission_dict()
    data["inspections"][0]["shape"]["vertices"][2]["height_above_takeoff_m"] = 5.0
    with pytest.raises(InputError, match=r"inspections\[0\]\.shape\.vertices: the polygon is not planar"):
        _plan_and_write(data, tmp_path)
    data = _mission_dict()
    v = data["inspections"][0]["shape"]["vertices"]
    v[1], v[2] = v[2], v[1]
    with pytest.raises(
        InputError, match=r"inspections\[0\]\.shape\.vertices: the polygon is self-intersecting"
    ):
        _plan_and_write(data, tmp_path)


def test_ambiguous_strategy_is_refused(tmp_path: Path) -> None:
    data = yaml.safe_load((ROOT / "examples" / "hv_tower.yaml").read_text())
    data["inspections"][0]["strategy"] = {"kind": "normal"}
    with pytest.raises(InputError, match=r"inspections\[0\]\.strategy: normal is ambiguous for a line"):
        _plan_and_write(data, tmp_path)


def test_missing_sampling_distance_names_the_field() -> None:
    data = _mission_dict()
    del data["inspections"][1]["processes"][0]["angular_sampling_distance_deg"]
    with pytest.raises(
        InputError, match=r"inspections\[1\]\.processes\[0\]\.angular_sampling_distance_deg: required"
    ):
        plan_mission(MissionSpec.model_validate(data))


def test_json_mission_files_load(tmp_path: Path) -> None:
    f = tmp_path / "m.json"
    f.write_text(json.dumps(_mission_dict()))
    assert load_mission(f).id == "complex-0001"
    (tmp_path / "x.json").write_text("{nope")
    with pytest.raises(InputError, match="not valid JSON"):
        load_mission(tmp_path / "x.json")


@pytest.mark.parametrize("name", ["complex", "hv_tower", "solar_field", "oblique_stack"])
def test_the_shortest_order_is_collision_free_and_not_longer_than_the_pattern(plans, name: str) -> None:
    """The optimiser ignores obstacles; the planner detours what it gets and keeps the pattern where
    that is shorter. (complex used to keep a leg through the shaft it could not detour.)"""
    mission, pattern, _ = plans[name]
    shortest = plan_mission(mission.model_copy(update={"visit_order": "shortest"})).flight_plan
    assert all(leg.collision_free for leg in shortest.legs)
    assert shortest.total_length_m <= pattern.total_length_m + 1e-6
    flown = {(t.inspection_id, t.process_id, t.sample_index) for w in shortest.waypoints for t in w.targets}
    planned = {(t.inspection_id, t.process_id, t.sample_index) for w in pattern.waypoints for t in w.targets}
    assert flown == planned  # the same samples, another order


def test_schema_ids() -> None:
    assert MissionSpec.SCHEMA == "mds.MissionSpec/6"
    assert FlightPlan.SCHEMA == "mds.FlightPlan/2"
    assert MeasurementPlan.SCHEMA == "mds.MeasurementPlan/2"


def test_calculation_modules_stay_pure() -> None:
    forbidden = {"zenoh", "pymavlink", "fastapi", "shared.bus"}
    for path in CALC.glob("*.py"):
        if path.name in {"service.py", "__main__.py"}:
            continue  # the bus adapter and the entry point may import the bus
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else ([node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            )
            for name in names:
                assert not any(name == f or name.startswith(f + ".") for f in forbidden), (
                    f"{path.name} imports {name}"
                )


# ------------------------------------------------------------------ fenced no-fly volumes (columns)


def _footprints(mission: MissionSpec) -> dict[str, np.ndarray]:
    frame = mission_frame(mission)
    out = {}
    for v in mission.no_fly_volumes:
        rows = [[q.latitude_deg, q.longitude_deg, frame.altitude_m] for q in v.footprint]
        out[v.id] = frame.geodetic_to_enu(np.array(rows))[:, :2]
    return out


def _plan_view_clearance(flight: FlightPlan, footprint: np.ndarray) -> float:
    """Smallest horizontal distance (m, negative inside) of the flown polyline from a footprint."""
    pos = np.array([w.position_enu_m for w in flight.waypoints])[:, :2]
    t = np.linspace(0.0, 1.0, 400)[:, None]
    return min(
        float(polygon_sdf_2d(pos[leg.start] + t * (pos[leg.end] - pos[leg.start]), footprint).min())
        for leg in flight.legs
    )


def test_solar_field_never_crosses_the_fenced_inverter_house(plans) -> None:
    """The return leg used to fly over the house (ceiling 6 m) at 9.6 m, inside its 2-D fence polygon:
    it is now routed round the footprint, a safety margin clear of it in plan view."""
    mission, flight, _ = plans["solar_field"]
    house = _footprints(mission)["inverter-house"]
    assert _plan_view_clearance(flight, house) >= mission.vehicle.safety_margin_m - 1e-6
    assert all(leg.collision_free for leg in flight.legs)
    last = max(w.index for w in flight.waypoints if w.role == "inspection")
    back = [w.role for w in flight.waypoints[last + 1 :]]
    assert back[-1] == "landing" and len(back) >= 3 and set(back[:-1]) == {"via"}  # a detour, the descent


def _geo(frame, e: float, n: float, u: float = 0.0) -> dict:
    lat, lon, _ = frame.enu_to_geodetic([e, n, frame.altitude_m])
    return {"latitude_deg": float(lat), "longitude_deg": float(lon), "height_above_takeoff_m": u}


def _low_volume_mission(**volume) -> dict:
    """Take-off at the origin, a point 40 m north inspected from 12 m up, a low shed (ceiling 3 m)
    between them: a leg straight over it would be clear in 3-D but breach the fence."""
    data = yaml.safe_load((ROOT / "examples" / "hv_tower.yaml").read_text())
    frame = mission_frame(MissionSpec.model_validate(data))
    corners = [(-4.0, 15.0), (4.0, 15.0), (4.0, 22.0), (-4.0, 22.0)]
    data["no_fly_volumes"] = [
        {
            "id": "shed",
            "footprint": [{k: v for k, v in _geo(frame, e, n).items() if k != "height_above_takeoff_m"}
                          for e, n in corners],
            "floor_m": -2.0,
            "ceiling_m": 3.0,
            **volume,
        }
    ]
    data["obstacles"] = []
    data["landing"] = _geo(frame, 0.0, 0.0)
    data["inspections"] = [
        {
            "id": "beacon",
            "shape": {"kind": "point", "position": _geo(frame, 0.0, 40.0, 4.0)},
            "standoff": {"min_m": 8.0, "max_m": 10.0},
            "strategy": {"kind": "constant_tilt_yaw", "tilt_deg": -30.0, "yaw_deg": 0.0},
            "processes": [
                {"id": "p", "sensor_id": data["vehicle"]["sensors"][0]["id"], "measurement_duration_s": 1.0,
                 "measurement_period_s": 1.0}
            ],
        }
    ]
    return data


def test_a_leg_over_a_low_fenced_volume_gets_a_detour_round_it() -> None:
    mission = MissionSpec.model_validate(_low_volume_mission())
    flight = plan_mission(mission).flight_plan
    shed = _footprints(mission)["shed"]
    pos = np.array([w.position_enu_m for w in flight.waypoints])
    assert pos[:, 2].max() > 3.0 + mission.vehicle.safety_margin_m  # 3-D, going over would have been clear
    assert _plan_view_clearance(flight, shed) >= mission.vehicle.safety_margin_m - 1e-6
    assert all(leg.collision_free for leg in flight.legs)
    vias = [w for w in flight.waypoints if w.role == "via"]
    assert len(vias) > 2  # the climb, the descent and the corners of the detour
    beacon = next(w for w in flight.waypoints if w.role == "inspection")
    assert beacon.targets and beacon.hover_s == 1.0


def test_waypoints_over_a_fenced_footprint_are_unattainable_at_any_height() -> None:
    """A beacon beyond the shed, seen 9 m away at 30 deg down from the south, puts its waypoint over the
    footprint at 8.5 m, far above the 1 m ceiling: refused with the volume named, kept as rejected."""
    data = _low_volume_mission(ceiling_m=1.0)
    frame = mission_frame(MissionSpec.model_validate(data))
    data["inspections"][0]["shape"]["position"] = _geo(frame, 0.0, 24.0, 4.0)
    flight = plan_mission(MissionSpec.model_validate(data)).flight_plan
    assert not [w for w in flight.waypoints if w.role == "inspection"]
    (rejected,) = flight.rejected
    (reason,) = rejected.reasons
    assert (reason.code, reason.obstacle_id) == ("inside_solid", "shed")
    assert "geofence excludes at every height" in reason.detail
    assert rejected.position_enu_m is not None and rejected.position_enu_m[2] == pytest.approx(8.5)


@pytest.mark.parametrize("where", ["takeoff", "landing"])
def test_take_off_or_landing_inside_a_fenced_footprint_is_refused(where: str, tmp_path: Path) -> None:
    data = _low_volume_mission()
    frame = mission_frame(MissionSpec.model_validate(data))
    shift = _geo(frame, 0.0, 18.0)
    if where == "takeoff":
        data["takeoff"]["latitude_deg"] = shift["latitude_deg"]
    else:
        data["landing"] = shift
    refused = rf"{where}: lies within the footprint of no_fly_volumes\[0\] \(shed\)"
    with pytest.raises(InputError, match=refused):
        _plan_and_write(data, tmp_path)


def test_a_footprint_without_area_is_refused(tmp_path: Path) -> None:
    data = _low_volume_mission()
    foot = data["no_fly_volumes"][0]["footprint"]
    a, b = foot[0], foot[1]
    foot[2] = {k: 2.0 * b[k] - a[k] for k in ("latitude_deg", "longitude_deg")}
    data["no_fly_volumes"][0]["footprint"] = foot[:3]  # three points on a line
    with pytest.raises(InputError, match=r"no_fly_volumes\[0\]\.footprint: the polygon has no area"):
        _plan_and_write(data, tmp_path)


@pytest.mark.parametrize("sag_deg", [0.0, 1e-8])
def test_a_polygon_with_no_area_is_refused_naming_it(tmp_path: Path, sag_deg: float) -> None:
    """Issue 15: three vertices along a parallel (collinear in degrees, a hair off a line once projected)
    or 1 mm off it: refused as having no area, not sampled with an arbitrary normal."""
    data = _mission_dict()
    a = data["inspections"][0]["shape"]["vertices"][0]
    data["inspections"][0]["shape"]["vertices"] = [
        dict(a), dict(a, longitude_deg=a["longitude_deg"] + 1e-4, latitude_deg=a["latitude_deg"] + sag_deg),
        dict(a, longitude_deg=a["longitude_deg"] + 2e-4),
    ]
    with pytest.raises(InputError, match=r"inspections\[0\]\.shape\.vertices: the polygon has no area"):
        _plan_and_write(data, tmp_path)


def test_a_sampling_past_the_mission_waypoint_cap_is_refused_naming_the_process_and_count() -> None:
    """A 2 mm spacing on an 8 m wall asks for 4,000 rings of 8 samples: each sample set is under the per-set
    cap, the mission is over MAX_WAYPOINTS, refused before any waypoint is solved."""
    import small_missions

    data = small_missions.mission("cylinder")
    data["inspections"][0]["processes"][0]["linear_sampling_distance_m"] = 0.002
    with pytest.raises(InputError, match=r"^inspections\[0\]\.processes\[0\]: .* 32,008 inspection waypoints "
                                         r"by its wall \(at most 20,000 a mission\)"):
        plan_mission(MissionSpec.model_validate(data))


@pytest.mark.parametrize("field", ["inspections", "obstacles"])
def test_two_items_sharing_an_id_are_refused_naming_both(tmp_path: Path, field: str) -> None:
    data = yaml.safe_load((ROOT / "examples" / "hv_tower.yaml").read_text())
    data[field].append(copy.deepcopy(data[field][0]))
    f = tmp_path / "twice.yaml"
    f.write_text(yaml.safe_dump(data))
    last, ident = len(data[field]) - 1, data[field][0]["id"]
    with pytest.raises(InputError, match=rf"{field}: items 0 and {last} share the id '{ident}'"):
        load_mission(f)
