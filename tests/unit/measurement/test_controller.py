"""Triggering: each planned capture exactly once, on both paths; bad input warns and never fires twice."""

from __future__ import annotations

from collections import Counter

import numpy as np

from services.measurement.controller import MeasurementController, check_assignment
from shared.messages.plan import MeasurementPlan, SensorAction, WaypointMeasurements
from shared.messages.vehicle import CameraCapture


def _feed(ctrl: MeasurementController, flight) -> tuple[list, list]:
    orders, notices = [], []
    for p, a in zip(flight.positions, flight.attitudes, strict=True):
        s = ctrl.on_attitude(a)
        notices += s.notices
        s = ctrl.on_position(p)
        orders += s.orders
        notices += s.notices
    return orders, notices


def _planned(a) -> Counter:
    return Counter(
        {
            (i.waypoint_index, x.sensor_id, x.process_id): x.captures
            for i in a.measurement_plan.items
            for x in i.actions
        }
    )


def test_each_waypoint_triggers_exactly_the_planned_captures_once(make_assignment, fly) -> None:
    a = make_assignment()
    assert a.measurement_plan.total_captures >= 10
    ctrl = MeasurementController(a)
    flight = fly(a, np.random.default_rng(3))
    orders, _ = _feed(ctrl, flight)
    keys = [o.slot.key for o in orders]
    assert len(keys) == len(set(keys)), "a capture fired twice"
    assert Counter((k[0], k[1], k[2]) for k in keys) == _planned(a)
    assert len(orders) == a.measurement_plan.total_captures and ctrl.finished
    for o in orders:  # fired where and how the plan says
        wp = a.flight_plan.waypoints[o.slot.waypoint_index]
        assert np.linalg.norm(np.subtract(o.position_enu_m, wp.position_enu_m)) <= a.acceptance_radius_m
        assert abs((o.yaw_deg - wp.yaw_deg + 180) % 360 - 180) <= a.yaw_tolerance_deg
        assert o.tilt_deg == wp.tilt_deg
        assert o.planned_targets and all(t.process_id == o.slot.process_id for t in o.planned_targets)
    by_action: dict[tuple, list[float]] = {}
    for o in orders:
        by_action.setdefault(o.slot.key[:3], []).append(o.time_s)
    for (wi, sensor, process), times in by_action.items():
        period = next(
            x.period_s
            for i in a.measurement_plan.items
            if i.waypoint_index == wi
            for x in i.actions
            if x.process_id == process
        )
        assert np.all(np.diff(times) >= period - 1e-6), (wi, sensor, times)
    # the same telemetry again (a replay, a duplicated stream) fires nothing more
    again, notices = _feed(ctrl, flight)
    assert again == [] and {n.code for n in notices} == {"time_backwards"}


def test_passing_through_a_waypoint_without_stopping_does_not_fire(make_assignment, fly) -> None:
    a = make_assignment(steady_speed_m_s=0.3)
    ctrl = MeasurementController(a)
    flight = fly(a, np.random.default_rng(4), extra_hold_s=-100.0)  # holds shorter than zero: no hover at all
    orders, _ = _feed(ctrl, flight)
    assert orders == []
    assert any(p.within_radius and not p.steady for p in ctrl.progress.values())


def test_unreachable_waypoint_and_wrong_yaw_miss_only_their_captures(make_assignment, fly) -> None:
    a = make_assignment()
    measured = [i.waypoint_index for i in a.measurement_plan.items]
    far, askew = measured[1], measured[3]
    ctrl = MeasurementController(a)
    orders, _ = _feed(ctrl, fly(a, np.random.default_rng(5), unreachable={far}, yaw_offset_deg={askew: 40.0}))
    fired = {o.slot.waypoint_index for o in orders}
    assert fired == set(measured) - {far, askew}
    assert len(orders) == a.measurement_plan.total_captures - sum(
        x.captures for i in a.measurement_plan.items if i.waypoint_index in (far, askew) for x in i.actions
    )
    assert not ctrl.progress[far].within_radius and ctrl.progress[far].closest_m > a.acceptance_radius_m
    assert ctrl.progress[askew].within_radius and not ctrl.progress[askew].yaw_coherent


def _capture(frame, index: int, t: float, enu, component: int = 100) -> CameraCapture:
    lat, lon, alt = frame.enu_to_geodetic(np.asarray(enu, dtype=float))
    return CameraCapture(
        vehicle_id="1",
        camera_component=component,
        image_index=index,
        time_s=t,
        latitude_deg=float(lat),
        longitude_deg=float(lon),
        altitude_amsl_m=float(alt),
        altitude_above_home_m=float(enu[2]),
        success=True,
    )


def test_autopilot_path_records_each_capture_once(make_assignment, fly) -> None:
    a = make_assignment(trigger="autopilot")
    ctrl = MeasurementController(a)
    flight = fly(a, np.random.default_rng(6))
    orders, _ = _feed(ctrl, flight)
    assert orders == [], "on the autopilot path the controller never fires by itself"
    frame = ctrl.frame
    index, t = 0, flight.t_s[-1]
    rng = np.random.default_rng(0)
    notices = []
    for item in a.measurement_plan.items:
        wp = np.array(a.flight_plan.waypoints[item.waypoint_index].position_enu_m)
        for _ in range(sum(x.captures for x in item.actions)):
            t += 0.5
            step = ctrl.on_camera(_capture(frame, index, t, wp + rng.normal(0, 0.3, 3)))
            orders += step.orders
            notices += step.notices
            dup = ctrl.on_camera(_capture(frame, index, t, wp))  # the same report again
            assert dup.orders == [] and [n.code for n in dup.notices] == ["duplicate_capture"]
            index += 1
    assert notices == []
    assert len(orders) == a.measurement_plan.total_captures
    assert len({o.slot.key for o in orders}) == len(orders) and ctrl.finished
    assert all(o.trigger == "autopilot" and o.image_index is not None for o in orders)
    assert Counter(o.slot.key[:3] for o in orders) == _planned(a)
    extra = ctrl.on_camera(_capture(frame, index, t + 1, (0.0, 0.0, 10.0)))
    assert extra.orders == [] and [n.code for n in extra.notices] == ["unplanned_capture"]


def test_sensor_the_vehicle_does_not_carry_is_dropped_with_a_warning(make_assignment, fly) -> None:
    a = make_assignment()
    check = check_assignment(a, carried_sensor_ids=["rgb"])
    assert check.unsupported_sensor_ids == ("ir",)
    assert [n.code for n in check.notices] == ["unknown_sensor"] and "'ir'" in check.notices[0].detail
    ctrl = MeasurementController(a, carried_sensor_ids=["rgb"])
    orders, _ = _feed(ctrl, fly(a, np.random.default_rng(8)))
    assert orders and {o.slot.sensor_id for o in orders} == {"rgb"}
    assert len(orders) == sum(
        x.captures for i in a.measurement_plan.items for x in i.actions if x.sensor_id == "rgb"
    )


def test_plan_item_beyond_the_flight_plan_is_dropped(make_assignment) -> None:
    a = make_assignment()
    bogus = WaypointMeasurements(
        waypoint_index=999,
        hover_s=1.0,
        actions=(
            SensorAction(
                sensor_id="rgb",
                process_id="pole-rgb",
                inspection_id="pole",
                subfigure="wall",
                duration_s=0.0,
                period_s=1.0,
                captures=1,
            ),
        ),
    )
    mp = a.measurement_plan
    plan = MeasurementPlan(
        mission_id=mp.mission_id,
        vehicle_id=mp.vehicle_id,
        sensor_ids=mp.sensor_ids,
        items=(*mp.items, bogus),
        total_captures=mp.total_captures + 1,
    )
    check = check_assignment(a.model_copy(update={"measurement_plan": plan}))
    assert [n.code for n in check.notices] == ["invalid_assignment"]
    assert len(check.slots) == mp.total_captures


def test_autopilot_captures_at_close_waypoints_go_to_the_waypoint_being_flown() -> None:
    """hv_tower's insulator waypoints are 1 m apart; an estimate 0.35 m off (PX4 SITL's own, measured) is
    often nearer the next one. The autopilot flies them in order and fills each waypoint's captures before
    the next: every capture must land on a planned sample (on PX4 the nearest-waypoint rule lost 6 of 212)."""
    from pathlib import Path

    from services.calculation.outputs import load_mission
    from services.calculation.planner import plan_mission
    from shared.messages.vehicle import MeasurementAssignment

    mission = load_mission(Path(__file__).resolve().parents[3] / "examples" / "hv_tower.yaml")
    plan = plan_mission(mission)
    a = MeasurementAssignment(mission_id=mission.id, vehicle_id="1", mission=mission,
                              flight_plan=plan.flight_plan, measurement_plan=plan.measurement_plan,
                              trigger="autopilot")
    ctrl = MeasurementController(a)
    rng = np.random.default_rng(13)
    orders, notices, index, t = [], [], 0, 100.0
    for item in a.measurement_plan.items:
        wp = np.array(a.flight_plan.waypoints[item.waypoint_index].position_enu_m)
        for _ in range(sum(x.captures for x in item.actions)):
            t += 0.5
            step = ctrl.on_camera(_capture(ctrl.frame, index, t, wp + rng.normal(0, 0.35, 3)))
            orders += step.orders
            notices += step.notices
            index += 1
    assert [n.detail for n in notices] == []
    assert Counter(o.slot.key[:3] for o in orders) == _planned(a) and ctrl.finished


def test_autopilot_captures_heard_late_still_go_to_the_waypoint_they_were_taken_at() -> None:
    """Captures of a stretch of flight heard only after later ones (the controller restarted, the router
    down: asked of the drone interface afterwards) on hv_tower's 1 m-spaced insulator waypoints: each
    goes to the waypoint flown when it was taken, so every later capture still finds its slot."""
    from pathlib import Path

    from services.calculation.outputs import load_mission
    from services.calculation.planner import plan_mission
    from shared.messages.vehicle import MeasurementAssignment

    mission = load_mission(Path(__file__).resolve().parents[3] / "examples" / "hv_tower.yaml")
    plan = plan_mission(mission)
    a = MeasurementAssignment(mission_id=mission.id, vehicle_id="1", mission=mission,
                              flight_plan=plan.flight_plan, measurement_plan=plan.measurement_plan,
                              trigger="autopilot")
    rng = np.random.default_rng(13)
    ctrl = MeasurementController(a)
    captures, t = [], 100.0
    for item in a.measurement_plan.items:
        wp = np.array(a.flight_plan.waypoints[item.waypoint_index].position_enu_m)
        for _ in range(sum(x.captures for x in item.actions)):
            t += 0.5
            captures.append(_capture(ctrl.frame, len(captures), t, wp + rng.normal(0, 0.35, 3)))
    for start in (20, 90, 150):  # three outages, each heard after 12 later captures
        heard = (captures[:start] + captures[start + 12:start + 24] + captures[start:start + 12]
                 + captures[start + 24:])
        ctrl = MeasurementController(a)
        orders, notices = [], []
        for c in heard:
            step = ctrl.on_camera(c)
            orders += step.orders
            notices += step.notices
        assert [n.detail for n in notices] == [], start
        assert Counter(o.slot.key[:3] for o in orders) == _planned(a) and ctrl.finished
        taken_at = {o.image_index: o.slot.waypoint_index for o in orders}
        truth = {}
        for item in a.measurement_plan.items:
            for _ in range(sum(x.captures for x in item.actions)):
                truth[len(truth)] = item.waypoint_index
        assert taken_at == truth, start


def test_each_camera_component_fills_its_own_sensors_slots() -> None:
    """On PX4 the onboard computer is the camera components (100 rgb, 101 ir on hv_tower), each with its own
    image indices, and two waypoints' samples lie within the estimate's error of each other: a photo of one
    camera must never fill the other's slot, and images of one camera heard late hold only that camera's
    slots. (In a CI run of `mds demo --px4` two extra thermal photos at one waypoint took the next ones'
    thermal slots and then the optical ones': 197 of 212 matched.)"""
    from pathlib import Path

    from services.calculation.outputs import load_mission
    from services.calculation.planner import plan_mission
    from shared.messages.vehicle import MeasurementAssignment

    mission = load_mission(Path(__file__).resolve().parents[3] / "examples" / "hv_tower.yaml")
    plan = plan_mission(mission)
    a = MeasurementAssignment(mission_id=mission.id, vehicle_id="1", mission=mission,
                              flight_plan=plan.flight_plan, measurement_plan=plan.measurement_plan,
                              trigger="autopilot")
    component = {"rgb": 100, "ir": 101}
    assert {s.id for s in mission.vehicle.sensors} == set(component)
    rng = np.random.default_rng(5)
    frame = MeasurementController(a).frame
    captures, indices, t = [], {100: 0, 101: 0}, 100.0
    truth = {}
    for item in a.measurement_plan.items:
        wp = np.array(a.flight_plan.waypoints[item.waypoint_index].position_enu_m)
        t += 4.0
        shots = []
        for x in item.actions:  # each camera's sequence from the same start, 0.55 s apart (as flown)
            shots += [(t + 0.55 * k * (1 + (x.sensor_id == "rgb")), component[x.sensor_id])
                      for k in range(x.captures)]
        for when, c in sorted(shots):
            captures.append(_capture(frame, indices[c], when, wp + rng.normal(0, 0.35, 3), component=c))
            truth[(c, indices[c])] = item.waypoint_index
            indices[c] += 1
    late = [c for c in captures if c.camera_component == 101 and 10 <= c.image_index < 14]
    heard = [c for c in captures if c not in late]
    cut = heard.index(next(c for c in heard if c.camera_component == 101 and c.image_index == 14)) + 6
    heard = heard[:cut] + late + heard[cut:]
    ctrl = MeasurementController(a, camera_sensors={c: s for s, c in component.items()})
    orders, notices = [], []
    for c in heard:
        step = ctrl.on_camera(c)
        orders += step.orders
        notices += step.notices
    assert [n.detail for n in notices] == []
    assert Counter(o.slot.key[:3] for o in orders) == _planned(a) and ctrl.finished
    by_component = {100: "rgb", 101: "ir"}
    got = {}
    for o, c in zip(orders, heard, strict=True):
        assert o.slot.sensor_id == by_component[c.camera_component]
        got[(c.camera_component, c.image_index)] = o.slot.waypoint_index
    assert got == truth
