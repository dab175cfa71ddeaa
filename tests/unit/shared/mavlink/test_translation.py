"""Flight plan -> MAVLink missions: the item sequence a PX4 v1.16 vehicle accepts, and capacity splitting."""

from __future__ import annotations

import math

import pytest

from shared.errors import InputError
from shared.mavlink.commands import MavCmd
from shared.mavlink.translation import Frame, translate

NAV = {MavCmd.NAV_WAYPOINT, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND}


@pytest.mark.parametrize("name", ["hv_tower", "complex"])
def test_px4_items_follow_figure_6_and_px4_rules(planned, name: str) -> None:
    mission, plan, meas = planned(name)
    missions = translate(plan, meas, mission, profile="px4", max_items=100_000)
    assert len(missions) == 1
    items = missions[0].items
    commands = [i.command for i in items]
    assert MavCmd.NAV_TAKEOFF in commands[:2] and commands[-1] == MavCmd.NAV_LAND
    assert [i.seq for i in items] == list(range(len(items)))
    assert MavCmd.CONDITION_YAW not in commands, "PX4 refuses CONDITION_YAW as a mission item"
    for item in items:
        if item.command in NAV:
            assert item.frame == Frame.GLOBAL_RELATIVE_ALT
        else:
            assert item.frame == Frame.MISSION, f"PX4 needs MAV_FRAME_MISSION for command {item.command}"
    # every flight-plan waypoint is flown in order, with its own yaw and height
    goto = [i for i in items if i.command == MavCmd.NAV_WAYPOINT]
    assert [i.waypoint_index for i in goto] == [w.index for w in plan.waypoints[1:-1]]
    for item in goto:
        wp = plan.waypoints[item.waypoint_index]
        assert item.param4 == pytest.approx(wp.yaw_deg)
        assert (item.x, item.y, item.z) == pytest.approx(
            (wp.latitude_deg, wp.longitude_deg, wp.height_above_takeoff_m)
        )
    # the captures equal the measurement plan's, and each hold covers its measurement time
    still = {s.id for s in mission.vehicle.sensors if s.kind != "video"}
    planned_captures = sum(a.captures for m in meas.items for a in m.actions if a.sensor_id in still)
    # an open sequence (count 0) is a single shot whose interval outlasts its hover (see below)
    starts = [i for i in items if i.command == MavCmd.IMAGE_START_CAPTURE]
    assert sum(int(i.param3) or 1 for i in starts) == planned_captures
    holds = {i.waypoint_index: i.param1 for i in items if i.command == MavCmd.NAV_DELAY}
    for m in meas.items:
        assert holds[m.waypoint_index] == pytest.approx(m.hover_s)
        assert m.hover_s >= max((a.captures - 1) * a.period_s for a in m.actions) - 1e-9


def test_gimbal_is_set_before_the_waypoint_and_only_when_the_tilt_changes(planned) -> None:
    mission, plan, meas = planned("complex")
    items = translate(plan, meas, mission, max_items=100_000)[0].items
    tilt = None
    for k, item in enumerate(items):
        if item.command == MavCmd.DO_GIMBAL_MANAGER_PITCHYAW:
            following = next(i for i in items[k:] if i.command == MavCmd.NAV_WAYPOINT)
            assert item.param1 == pytest.approx(plan.waypoints[following.waypoint_index].tilt_deg)
            assert item.param1 != tilt
            tilt = item.param1
        elif item.command == MavCmd.NAV_WAYPOINT and plan.waypoints[item.waypoint_index].role == "inspection":
            assert plan.waypoints[item.waypoint_index].tilt_deg == pytest.approx(tilt)


def test_generic_profile_uses_condition_yaw_and_mount_control(planned) -> None:
    mission, plan, meas = planned("hv_tower")
    items = translate(plan, meas, mission, profile="generic", max_items=100_000)[0].items
    commands = [i.command for i in items]
    assert MavCmd.DO_GIMBAL_MANAGER_PITCHYAW not in commands and MavCmd.DO_MOUNT_CONTROL in commands
    for k, item in enumerate(items):
        if item.command == MavCmd.NAV_WAYPOINT:
            assert item.param4 is None
            assert items[k + 1].command == MavCmd.CONDITION_YAW
            assert items[k + 1].param1 == pytest.approx(plan.waypoints[item.waypoint_index].yaw_deg)


def test_autopilot_triggering_can_be_left_to_the_onboard_controller(planned) -> None:
    mission, plan, meas = planned("hv_tower")
    items = translate(plan, meas, mission, camera_items=False, max_items=100_000)[0].items
    commands = {i.command for i in items}
    assert not commands & {MavCmd.IMAGE_START_CAPTURE, MavCmd.IMAGE_STOP_CAPTURE, MavCmd.VIDEO_START_CAPTURE}
    assert MavCmd.NAV_DELAY in commands  # the vehicle still holds still while the controller measures


@pytest.mark.parametrize("capacity", [12, 40, 333])
def test_a_plan_beyond_capacity_is_split_never_truncated(planned, capacity: int) -> None:
    mission, plan, meas = planned("complex")
    missions = translate(plan, meas, mission, max_items=capacity)
    assert len(missions) > 1
    flown = []
    for k, m in enumerate(missions):
        assert (m.flight_index, m.flight_count) == (k, len(missions))
        assert len(m.items) <= capacity
        commands = [i.command for i in m.items]
        assert commands[0] == MavCmd.NAV_TAKEOFF and commands[-1] == MavCmd.NAV_LAND
        flown += [i.waypoint_index for i in m.items if i.command == MavCmd.NAV_WAYPOINT]
    assert flown == [w.index for w in plan.waypoints[1:-1]], "every waypoint once, in order"


def test_a_waypoint_larger_than_the_vehicle_is_refused(planned) -> None:
    mission, plan, meas = planned("hv_tower")
    with pytest.raises(InputError, match=r"needs \d+ mission items, but a flight holds at most"):
        translate(plan, meas, mission, max_items=5)


def test_unknown_profile_is_refused_by_name(planned) -> None:
    mission, plan, meas = planned("hv_tower")
    with pytest.raises(InputError, match="profile: unknown MAVLink profile 'ardu'"):
        translate(plan, meas, mission, profile="ardu")


def test_the_fence_keeps_each_no_fly_footprint_as_an_exclusion_polygon(planned) -> None:
    """solar_field: the planner routes round the inverter house (a column to it), and the vehicle
    still gets the house's footprint as a fence polygon, vertex for vertex, with no height."""
    mission, plan, meas = planned("solar_field")
    (volume,) = mission.no_fly_volumes
    for flight in translate(plan, meas, mission, max_items=100_000):
        fence = flight.fence
        assert [(i.x, i.y) for i in fence] == [(v.latitude_deg, v.longitude_deg) for v in volume.footprint]
        assert all(i.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION for i in fence)
        assert all(i.param1 == len(volume.footprint) and i.mission_type == 1 for i in fence)
        assert [i.seq for i in fence] == list(range(len(fence)))


def test_fence_and_rally(planned) -> None:
    mission, plan, meas = planned("complex")
    m = translate(plan, meas, mission, max_items=100_000)[0]
    vertices = sum(len(v.footprint) for v in mission.no_fly_volumes)
    assert len(m.fence) == vertices
    assert all(i.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION and i.mission_type == 1
               for i in m.fence)
    assert m.rally and all(i.mission_type == 2 and not math.isnan(i.z) for i in m.rally)


def test_inspection_waypoints_are_accepted_at_once_or_at_speed_never_while_creeping(planned) -> None:
    """Issue 13: a waypoint PX4 reaches while creeping onto it (a radius about the leg's length, or the
    0.3 m of its position noise) makes its time a lottery. Every inspection waypoint after a short leg
    must hold the whole leg plus a metre of margin inside its radius (the vehicle, on the previous
    waypoint, is inside when the item starts); after a long one, the radius must leave more than a metre
    of the leg to fly before it is entered (entered at speed). Either way the hold (param 1) runs before
    the captures, and the waypoint is one PX4 stops at (param 1 > 0: ``next`` withheld)."""
    mission, plan, meas = planned("hv_tower")
    items = translate(plan, meas, mission, profile="px4", max_items=100_000, settle_s=1.7)[0].items
    wps = plan.waypoints
    checked = 0
    for k, item in enumerate(items):
        if item.command != MavCmd.NAV_WAYPOINT or wps[item.waypoint_index].role != "inspection":
            continue
        here, before = wps[item.waypoint_index].position_enu_m, wps[item.waypoint_index - 1].position_enu_m
        leg_h = math.hypot(here[0] - before[0], here[1] - before[1])
        radius = item.param2
        assert radius >= leg_h + 1.0 - 1e-6 or radius <= leg_h - 1.0, (item.waypoint_index, leg_h, radius)
        assert radius >= 1.0  # never within reach of PX4's position noise
        assert item.param1 == pytest.approx(1.7)
        following = [i.command for i in items[k + 1:k + 4]]
        assert MavCmd.NAV_WAYPOINT not in following[:1]  # the captures / delay come after the hold
        checked += 1
    assert checked == sum(w.role == "inspection" for w in wps)


def test_the_holds_a_prediction_chose_are_the_ones_written(planned) -> None:
    mission, plan, meas = planned("hv_tower")
    inspection = [w.index for w in plan.waypoints if w.role == "inspection"]
    chosen = {index: 0.5 + 0.1 * n for n, index in enumerate(inspection)}
    items = translate(plan, meas, mission, profile="px4", max_items=100_000, settle_s=chosen)[0].items
    written = {i.waypoint_index: i.param1 for i in items
               if i.command == MavCmd.NAV_WAYPOINT and i.waypoint_index in chosen}
    assert written == pytest.approx(chosen)
    transit = [i for i in items if i.command == MavCmd.NAV_WAYPOINT and i.waypoint_index not in chosen]
    assert transit and all(i.param1 == 0.0 and i.param2 == 0.0 for i in transit)  # NAV_ACC_RAD, pass through


def test_camera_items_address_each_still_camera_by_its_component_id(planned) -> None:
    """PX4 v1.16's navigator sends a camera item to the component named in param 1 (any 1-255; 0 means
    MAV_COMP_ID_CAMERA, 100); MAVLink reads 7-255 the same way. hv_tower carries two still cameras: they
    must be 100 and 101, never 1 and 2 (component 1 is the autopilot itself, 2 nothing)."""
    mission, plan, meas = planned("hv_tower")
    items = translate(plan, meas, mission, profile="px4", max_items=100_000)[0].items
    stills = [s.id for s in mission.vehicle.sensors if s.kind != "video"]
    assert len(stills) == 2
    starts = [i for i in items if i.command == MavCmd.IMAGE_START_CAPTURE]
    stops = [i for i in items if i.command == MavCmd.IMAGE_STOP_CAPTURE]
    assert {i.param1 for i in starts} == {100.0, 101.0}
    assert {i.param1 for i in stops} <= {100.0, 101.0}
    order = {sid: 100 + n for n, sid in enumerate(stills)}
    for m in meas.items:
        at = [i for i in starts if i.waypoint_index == m.waypoint_index]
        expected = [order[a.sensor_id] for a in m.actions if a.sensor_id in order]
        assert [int(i.param1) for i in at] == expected


def test_more_still_cameras_than_mavlink_addresses_are_refused(planned) -> None:
    mission, plan, meas = planned("hv_tower")
    still = next(s for s in mission.vehicle.sensors if s.kind != "video")
    extra = tuple(still.model_copy(update={"id": f"spare-{k}"}) for k in range(5))
    crowded = mission.model_copy(
        update={"vehicle": mission.vehicle.model_copy(update={"sensors": (*mission.vehicle.sensors, *extra)})}
    )
    with pytest.raises(InputError, match="7 still cameras"):
        translate(plan, meas, crowded, profile="px4")
    assert translate(plan, meas, crowded, profile="px4", camera_items=False)  # the controller triggers them


@pytest.mark.parametrize("profile", ["px4", "generic"])
def test_every_flight_sets_the_missions_speeds_right_after_its_take_off(planned, profile: str) -> None:
    """MAV_CMD_DO_CHANGE_SPEED (common.xml: param 1 speed type 0 air / 1 ground / 2 climb / 3 descent,
    param 2 m/s, param 3 throttle -1 unchanged). PX4 v1.16's navigator reads param 2 of any such item as
    its horizontal cruise speed whatever the type, so a PX4 mission carries the ground speed only;
    ArduCopter takes climb and descent speeds too."""
    mission, plan, meas = planned("hv_tower")
    vehicle = mission.vehicle.model_copy(update={"cruise_speed_m_s": 3.5, "vertical_speed_m_s": 1.2})
    mission = mission.model_copy(update={"vehicle": vehicle})
    missions = translate(plan, meas, mission, profile=profile, max_items=60)
    assert len(missions) > 1
    expected = [(1.0, 3.5)] if profile == "px4" else [(1.0, 3.5), (2.0, 1.2), (3.0, 1.2)]
    for flight in missions:
        items = flight.items
        takeoff = next(k for k, i in enumerate(items) if i.command == MavCmd.NAV_TAKEOFF)
        speeds = items[takeoff + 1: takeoff + 1 + len(expected)]
        assert [(i.command, i.param1, i.param2, i.param3) for i in speeds] == [
            (MavCmd.DO_CHANGE_SPEED, kind, speed, -1.0) for kind, speed in expected]
        assert sum(i.command == MavCmd.DO_CHANGE_SPEED for i in items) == len(expected)
        assert len(items) <= 60
        assert items[takeoff + 1 + len(expected)].command != MavCmd.DO_CHANGE_SPEED


def test_a_second_cameras_single_shots_reach_it_on_px4(planned) -> None:
    """PX4 v1.16 sends every count-1 IMAGE_START_CAPTURE as DO_DIGICAM_CONTROL to component 100, whatever
    camera param 1 names (navigator_main.cpp clears param 1 before reading the target from it). So a
    single shot of camera 101 is written as an open sequence stopped after its hover, with an interval
    longer than the hover: one frame, sent to 101. Camera 100's single shots and other autopilots' stay."""
    mission, plan, meas = planned("complex")
    assert any(a.captures == 1 and a.sensor_id == "ir" for m in meas.items for a in m.actions)
    items = translate(plan, meas, mission, profile="px4", max_items=100_000)[0].items
    for k, item in enumerate(items):
        if item.command != MavCmd.IMAGE_START_CAPTURE:
            continue
        assert item.param3 != 1 or item.param1 == 100, "a count-1 capture would go to component 100"
        if item.param3 == 0:
            hover = next(i.param1 for i in items[k:] if i.command == MavCmd.NAV_DELAY)
            stop = next(j for j in range(k, len(items)) if items[j].command == MavCmd.IMAGE_STOP_CAPTURE
                        and items[j].param1 == item.param1)
            delay = next(j for j in range(k, len(items)) if items[j].command == MavCmd.NAV_DELAY)
            assert delay < stop and item.param2 > hover
    generic = translate(plan, meas, mission, profile="generic", max_items=100_000)[0].items
    assert not any(i.command == MavCmd.IMAGE_START_CAPTURE and i.param3 == 0 for i in generic)
