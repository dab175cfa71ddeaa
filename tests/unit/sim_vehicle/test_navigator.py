"""Navigator: pre-arm checks, mission execution, RTL profile, failsafes (each limit from both sides)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.sim_vehicle.dynamics import Airframe, Dynamics
from services.sim_vehicle.mission_items import FRAME, MISSION_TYPE, MissionItem
from services.sim_vehicle.navigator import (
    ACK,
    CameraAction,
    FlightMode,
    GimbalAction,
    Home,
    ItemReached,
    Navigator,
    StatusText,
)
from services.sim_vehicle.params import ParamTable
from shared.mavlink.commands import MavCmd

HOME = Home(47.397742, 8.545594, 488.0)
LAT, LON = int(HOME.latitude_deg * 1e7), int(HOME.longitude_deg * 1e7)
DT = 0.02
REL = FRAME.GLOBAL_RELATIVE_ALT_INT


def _nav(**params: float) -> Navigator:
    nav = Navigator(Dynamics(np.random.default_rng(0)), ParamTable(params), HOME)
    nav.home_set = True
    return nav


def _run(nav: Navigator, seconds: float, until: object = None) -> float:
    t0 = nav.now_s
    for _ in range(int(seconds / DT)):
        now = nav.now_s + DT
        nav.dyn.step(nav.step(now, DT), DT)
        if until is not None and until():  # type: ignore[operator]
            break
    return nav.now_s - t0


def _wp(
    seq: int, north_m: float, east_m: float, alt_m: float, command: int = MavCmd.NAV_WAYPOINT, **kw: float
) -> MissionItem:
    dlat = north_m / 6_371_000.0 * 180 / math.pi
    dlon = east_m / (6_371_000.0 * math.cos(math.radians(HOME.latitude_deg))) * 180 / math.pi
    fields = {"param4": float("nan"), **kw}
    return MissionItem(seq, REL, command, x=LAT + int(dlat * 1e7), y=LON + int(dlon * 1e7), z=alt_m, **fields)  # type: ignore[arg-type]


def _do(seq: int, command: int, **kw: float) -> MissionItem:
    return MissionItem(seq, FRAME.MISSION, command, **kw)  # type: ignore[arg-type]


def _texts(nav: Navigator) -> list[str]:
    return [e.text for e in nav.events if isinstance(e, StatusText)]


def test_prearm_refuses_without_home_and_in_manual() -> None:
    nav = _nav()
    nav.home_set = False
    assert nav.arm() == ACK.DENIED
    assert "home" in _texts(nav)[-1]
    nav.home_set = True
    nav.set_mode(FlightMode.MANUAL)
    assert nav.arm() == ACK.DENIED
    nav.set_mode(FlightMode.HOLD)
    assert nav.arm() == ACK.ACCEPTED and nav.armed


def test_prearm_battery_threshold_both_sides() -> None:
    nav = _nav()
    nav.dyn.battery_remaining = 0.149
    assert nav.arm() == ACK.DENIED
    nav.dyn.battery_remaining = 0.151
    assert nav.arm() == ACK.ACCEPTED


def test_an_invalid_mission_arms_but_does_not_start() -> None:
    """PX4 v1.16: a valid mission is a requirement of the Mission mode, not of arming; MISSION_START is
    what it refuses ("Mission start denied! No valid mission", as the e2e PX4 test sees)."""
    nav = _nav(GF_MAX_HOR_DIST=100.0)
    nav.set_mission([_wp(0, 500.0, 0.0, 10.0)])
    assert not nav.mission_valid and "Mission rejected" in _texts(nav)[-1]
    nav.now_s += 1.0
    assert nav.arm() == ACK.ACCEPTED
    assert nav.mission_start(0, None) == ACK.DENIED and "No valid mission" in _texts(nav)[-1]
    nav.set_mission([_wp(0, 90.0, 0.0, 10.0)])
    nav.now_s += 1.0
    assert nav.mission_valid and nav.mission_start(0, None) == ACK.ACCEPTED


def test_the_same_list_stored_again_keeps_its_verdict() -> None:
    """PX4 checks a list only when its CRC changes: a check lost under load stays lost for that list."""
    nav = _nav()
    nav.failing_checks = 1
    items = [_wp(0, 90.0, 0.0, 10.0)]
    nav.set_mission(items, mission_id=1234)
    assert not nav.mission_valid
    nav.set_mission(items, mission_id=1234)
    assert not nav.mission_valid
    nav.set_mission([], mission_id=0)  # cleared
    nav.set_mission(items, mission_id=1234)
    assert nav.mission_valid


def test_mission_runs_items_in_order_with_hold_time_camera_gimbal_and_lands() -> None:
    nav = _nav()
    mission = [
        _wp(0, 0.0, 0.0, 10.0, MavCmd.NAV_TAKEOFF),
        _wp(1, 30.0, 0.0, 10.0, param1=3.0),  # hold 3 s
        _do(2, MavCmd.DO_MOUNT_CONTROL, param1=-45.0),
        _do(3, MavCmd.IMAGE_START_CAPTURE, param2=1.0),
        _wp(4, 30.0, 30.0, 15.0),
        _do(5, MavCmd.IMAGE_STOP_CAPTURE),
        _wp(6, 0.0, 0.0, 0.0, MavCmd.NAV_LAND),
    ]
    nav.set_mission(mission)
    assert nav.arm() == ACK.ACCEPTED
    assert nav.set_mode(FlightMode.MISSION) == ACK.ACCEPTED
    reached_at: dict[int, float] = {}
    t = 0.0
    while t < 120.0 and nav.armed:
        now = nav.now_s + DT
        nav.dyn.step(nav.step(now, DT), DT)
        t += DT
        for ev in nav.events:
            if isinstance(ev, ItemReached):
                reached_at[ev.seq] = t
        if any(isinstance(e, GimbalAction) for e in nav.events):
            assert nav.gimbal_pitch_deg == -45.0
        nav.events[:] = [e for e in nav.events if isinstance(e, CameraAction | StatusText)]
    assert list(reached_at) == list(range(7)), f"reached {reached_at}"
    assert reached_at[2] - reached_at[1] < 0.1 and reached_at[3] == reached_at[2]  # DO items complete at once
    assert not nav.armed and nav.landed  # auto-disarmed after landing
    kinds = [e.kind for e in nav.events if isinstance(e, CameraAction)]
    assert kinds == ["image_start", "image_stop"]


def test_waypoint_hold_time_is_honoured() -> None:
    nav = _nav()
    nav.set_mission(
        [_wp(0, 0.0, 0.0, 5.0, MavCmd.NAV_TAKEOFF), _wp(1, 0.0, 0.0, 5.0, param1=4.0), _wp(2, 10.0, 0, 5.0)]
    )
    nav.arm()
    nav.set_mode(FlightMode.MISSION)
    times: dict[int, float] = {}

    def seen() -> bool:
        for e in nav.events:
            if isinstance(e, ItemReached):
                times[e.seq] = nav.now_s
        nav.events.clear()
        return 1 in times

    _run(nav, 60.0, seen)
    assert 1 in times and 0 in times
    assert 4.0 - 1e-6 <= times[1] - times[0] <= 4.5  # the hold runs from reaching the waypoint


def test_rtl_climbs_to_return_altitude_before_flying_home() -> None:
    nav = _nav(RTL_RETURN_ALT=30.0)
    nav.arm()
    nav.takeoff(None)
    nav.set_mode(FlightMode.TAKEOFF)
    _run(nav, 10.0)
    assert nav.mode is FlightMode.HOLD and abs(-nav.dyn.position_ned_m[2] - 2.5) < 0.5  # MIS_TAKEOFF_ALT
    nav.dyn.position_ned_m[:] = [60.0, 0.0, -10.0]
    nav.dyn.reset_reference()
    assert nav.return_to_launch() == ACK.ACCEPTED
    max_north_while_low, climbed = 0.0, False
    for _ in range(int(120 / DT)):
        nav.dyn.step(nav.step(nav.now_s + DT, DT), DT)
        alt = -nav.dyn.position_ned_m[2]
        climbed = climbed or alt > 30.0 - nav.params["NAV_MC_ALT_RAD"] - 0.05  # reached as PX4 reaches it
        if not climbed:
            max_north_while_low = max(max_north_while_low, 60.0 - nav.dyn.position_ned_m[0])
        if not nav.armed:
            break
    assert climbed
    assert max_north_while_low < 1.0  # no progress home before reaching the return altitude
    assert not nav.armed and abs(nav.dyn.position_ned_m[0]) < 1.5


def test_datalink_loss_triggers_rtl_only_after_the_timeout() -> None:
    nav = _nav(NAV_DLL_ACT=2, COM_DL_LOSS_T=5.0)
    nav.gcs_heartbeat()
    nav.arm()
    nav.set_mode(FlightMode.TAKEOFF)
    _run(nav, 4.9)
    assert nav.mode is not FlightMode.RTL
    _run(nav, 0.3)
    assert nav.mode is FlightMode.RTL
    assert "lost" in " ".join(_texts(nav))


def test_low_battery_rtl_at_critical_then_land_at_emergency() -> None:
    nav = _nav(COM_LOW_BAT_ACT=3)
    nav.arm()
    nav.set_mode(FlightMode.TAKEOFF)
    _run(nav, 5.0)
    nav.dyn.energy_used_wh = nav.dyn.airframe.battery_capacity_wh * (1 - 0.071)
    _run(nav, 0.1)
    assert nav.mode is FlightMode.HOLD
    nav.dyn.energy_used_wh = nav.dyn.airframe.battery_capacity_wh * (1 - 0.069)
    _run(nav, 0.1)
    assert nav.mode is FlightMode.RTL
    nav.dyn.energy_used_wh = nav.dyn.airframe.battery_capacity_wh * (1 - 0.049)
    _run(nav, 0.1)
    assert nav.mode is FlightMode.LAND


@pytest.mark.parametrize(
    ("action", "mode"), [(2, FlightMode.HOLD), (3, FlightMode.RTL), (5, FlightMode.LAND)]
)
def test_geofence_breach_runs_the_configured_action(action: int, mode: FlightMode) -> None:
    nav = _nav(GF_ACTION=action, GF_MAX_HOR_DIST=40.0)
    nav.set_mission([_wp(0, 0.0, 0.0, 10.0, MavCmd.NAV_TAKEOFF), _wp(1, 35.0, 0.0, 10.0)])
    nav.arm()
    nav.set_mode(FlightMode.MISSION)
    _run(nav, 40.0)
    assert nav.mode is FlightMode.MISSION  # 35 m is inside
    nav.set_mission([_wp(0, 0.0, 0.0, 10.0, MavCmd.NAV_TAKEOFF), _wp(1, 35.0, 0.0, 10.0)])
    nav.dyn.position_ned_m[0] = 41.0  # pushed out by a gust
    _run(nav, 0.1)
    assert nav.mode is mode
    assert "Geofence breached" in _texts(nav)


def test_fence_polygon_inclusion_and_exclusion() -> None:
    nav = _nav()
    square = [
        MissionItem(
            i,
            REL,
            MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            param1=4,
            x=x,
            y=y,
            mission_type=MISSION_TYPE.FENCE,
        )
        for i, (x, y) in enumerate(
            [
                (LAT - 1000, LON - 1000),
                (LAT + 1000, LON - 1000),
                (LAT + 1000, LON + 1000),
                (LAT - 1000, LON + 1000),
            ]
        )
    ]
    nav.set_fence(
        [*square, MissionItem(4, REL, MavCmd.NAV_FENCE_CIRCLE_EXCLUSION, param1=3.0, x=LAT, y=LON + 500)]
    )
    assert not nav.fence_violated(0.0, 0.0)
    assert nav.fence_violated(12.0, 0.0)  # 1000e-7 deg ~ 11.1 m
    assert nav.fence_violated(0.0, 3.77)  # inside the exclusion circle
    assert not nav.fence_violated(0.0, -3.77)


def test_commands_in_the_wrong_state_are_refused_not_stuck() -> None:
    nav = _nav()
    assert nav.set_mode(FlightMode.MISSION) == ACK.DENIED  # no mission
    assert nav.mission_start(0, None) == ACK.DENIED
    nav.arm()
    nav.set_mode(FlightMode.TAKEOFF)
    _run(nav, 5.0)
    assert nav.disarm() == ACK.DENIED  # in the air
    assert nav.condition_yaw(90.0, 1, False) == ACK.ACCEPTED
    assert nav.change_speed(float("nan")) == ACK.DENIED
    assert nav.land() == ACK.ACCEPTED
    _run(nav, 20.0)
    assert not nav.armed


@pytest.mark.parametrize(("distance_sensor", "speed"), [(True, 0.3), (False, 0.7)])
def test_with_a_distance_sensor_the_landing_crawls_its_last_metre(distance_sensor: bool,
                                                                   speed: float) -> None:
    """PX4 lands its last MPC_LAND_ALT3 (1 m) at MPC_LAND_CRWL (0.3 m/s) when a distance sensor measures
    the height (FlightTaskAuto::_prepareLandSetpoints; SIH has one), else at MPC_LAND_SPEED (0.7 m/s)."""
    nav = Navigator(Dynamics(np.random.default_rng(0)), ParamTable({}), HOME, distance_sensor=distance_sensor)
    nav.home_set = True
    nav.set_mission([_wp(0, 0.0, 0.0, 6.0, MavCmd.NAV_TAKEOFF), _wp(1, 0.0, 0.0, 0.0, MavCmd.NAV_LAND)])
    assert nav.arm() == ACK.ACCEPTED
    assert nav.set_mode(FlightMode.MISSION) == ACK.ACCEPTED
    _run(nav, 60.0, until=lambda: -nav.dyn.position_ned_m[2] > 4.5)  # the take-off is accepted at 5.2 m
    height = lambda: -float(nav.dyn.position_ned_m[2])  # noqa: E731
    _run(nav, 60.0, until=lambda: height() < 0.6)
    took = _run(nav, 60.0, until=lambda: height() < 0.1)
    assert took == pytest.approx(0.5 / speed, rel=0.1)


def test_the_take_off_climbs_at_the_heading_it_stood_at_and_turns_at_the_first_waypoint() -> None:
    """PX4 gives the take-off setpoint no yaw (MissionBlock::mission_item_to_position_setpoint) and locks
    the current heading straight above the take-off point (FlightTaskAuto::_set_heading_from_mode): a
    take-off item asking for 90 deg climbs facing north; the waypoint above it, asking 90 deg too, turns."""
    nav = _nav()
    nav.set_mission([_wp(0, 0.0, 0.0, 10.0, MavCmd.NAV_TAKEOFF, param4=90.0),
                     _wp(1, 0.0, 0.0, 10.0, param4=90.0),
                     _wp(2, 0.0, 0.0, 0.0, MavCmd.NAV_LAND)])
    assert nav.arm() == ACK.ACCEPTED and nav.set_mode(FlightMode.MISSION) == ACK.ACCEPTED
    _run(nav, 60.0, until=lambda: -nav.dyn.position_ned_m[2] > 9.0)
    assert nav.current_seq == 0 and abs(math.degrees(nav.dyn.yaw_rad)) < 1e-6  # up, still facing north
    _run(nav, 10.0, until=lambda: nav.current_seq >= 2)
    assert abs(math.degrees(nav.dyn.yaw_rad) - 90.0) <= 12.0  # MIS_YAW_ERR


@pytest.mark.parametrize(("height_m", "waits"), [(3.0, False), (20.0, True)])
def test_before_ekf2s_in_flight_heading_alignment_a_waypoint_does_not_wait_for_its_yaw(height_m: float,
                                                                                       waits: bool) -> None:
    """PX4's navigator accepts any yaw while EKF2's heading is not good for control: on the ground, and
    until 1 s after its in-flight magnetometer reset 1.5 m above it (Ekf::isYawFinalAlignComplete). A
    waypoint above a 3 m take-off asking a 175 deg turn is passed at once (PX4 v1.16 SITL did so on
    oblique_cylinder), one above a 20 m take-off waits until the heading is within MIS_YAW_ERR."""
    nav = _nav()
    nav.set_mission([_wp(0, 0.0, 0.0, height_m, MavCmd.NAV_TAKEOFF),
                     _wp(1, 0.0, 0.0, height_m, param4=175.0),
                     _wp(2, 20.0, 0.0, height_m, param4=175.0),
                     _wp(3, 20.0, 0.0, 0.0, MavCmd.NAV_LAND)])
    assert nav.arm() == ACK.ACCEPTED and nav.set_mode(FlightMode.MISSION) == ACK.ACCEPTED
    _run(nav, 60.0, until=lambda: nav.current_seq >= 1)
    _run(nav, 10.0, until=lambda: nav.current_seq >= 2)
    error = abs((math.degrees(nav.dyn.yaw_rad) - 175.0 + 180.0) % 360.0 - 180.0)
    assert (error <= 12.0) is waits, error


def test_the_estimates_scatter_slows_a_climb_as_px4s_time_stretch_does() -> None:
    """PX4 slows its trajectory by ``1 - |e| / MPC_XY_ERR_MAX``, ``e`` the horizontal distance of its estimate
    from it, on a vertical leg too. An estimate scattering N(0, sigma^2) per axis about the vehicle has
    E|e| = sigma sqrt(pi / 2): the climb's cruise is that much slower (a random process here: within 3 %)."""
    sigma = 0.27

    def climb_rate(scatter: float) -> float:
        nav = Navigator(Dynamics(np.random.default_rng(1), airframe=Airframe(estimate_scatter_xy_m=scatter)),
                        ParamTable({}), HOME)
        nav.home_set = True
        nav.set_mission([_wp(0, 0.0, 0.0, 5.0, MavCmd.NAV_TAKEOFF), _wp(1, 0.0, 0.0, 120.0),
                         _wp(2, 0.0, 0.0, 0.0, MavCmd.NAV_LAND)])
        assert nav.arm() == ACK.ACCEPTED and nav.set_mode(FlightMode.MISSION) == ACK.ACCEPTED
        _run(nav, 60.0, until=lambda: -nav.dyn.position_ned_m[2] > 40.0)
        took = _run(nav, 60.0, until=lambda: -nav.dyn.position_ned_m[2] > 100.0)
        return 60.0 / took

    stretch = 1.0 - sigma * math.sqrt(math.pi / 2.0) / 2.0  # MPC_XY_ERR_MAX 2 m
    assert climb_rate(0.0) == pytest.approx(3.0, rel=0.01)  # MPC_Z_V_AUTO_UP
    assert climb_rate(sigma) == pytest.approx(3.0 * stretch, rel=0.03)


def test_a_waypoint_is_reached_when_the_height_estimate_is_within_nav_mc_alt_rad() -> None:
    """PX4's navigator decides on its estimate (MissionBlock::is_mission_item_reached_or_completed on the
    global position), whose height drifts about the vehicle's (SIH: SD 0.14 m). On a 1.15 m climb with a
    hold, each drawn error makes the waypoint come at another time, always when the estimated height (not
    the vehicle's) is within NAV_MC_ALT_RAD, seen on the navigator's first cycle after it came inside (PX4's
    navigator runs every 50.47 ms from the cycle that took the waypoint up, measured on v1.16 SITL: it saw
    vertical legs reached 0-48 ms after its estimate entered); without the scatter every seed is the
    same."""
    period = 0.05047
    radius_z = 0.8  # NAV_MC_ALT_RAD's default

    def reach(seed: int, scatter: float) -> float:
        airframe = Airframe(estimate_scatter_z_m=scatter)
        nav = Navigator(Dynamics(np.random.default_rng(seed), airframe=airframe), ParamTable({}), HOME)
        nav.home_set = True
        nav.set_mission([_wp(0, 0.0, 0.0, 10.0, MavCmd.NAV_TAKEOFF),
                         _wp(1, 0.0, 0.0, 10.0, param1=3.0, param2=2.0),
                         _wp(2, 0.5, 0.3, 11.15, param1=2.0, param2=2.0),
                         _wp(3, 0.0, 0.0, 0.0, MavCmd.NAV_LAND)])
        assert nav.arm() == ACK.ACCEPTED and nav.set_mode(FlightMode.MISSION) == ACK.ACCEPTED
        _run(nav, 60.0, until=lambda: nav.current_seq >= 2)
        start, target_down = nav.now_s, nav.item_ned_m(nav.mission[2])[2]
        inside = []  # per tick: the estimated height within NAV_MC_ALT_RAD as the navigator steps
        while nav._item.phase == "fly":
            assert nav.now_s - start < 20.0, "never reached"
            inside.append(abs(target_down - nav.dyn.estimated_down_m()) <= radius_z)
            _run(nav, DT)
        # inside[j] is what the navigator sees in its step at start + (j + 1) DT; it decides only in the
        # ticks nearest its cycles: reached in the first of those that sees the estimate inside
        def on_cycle(j: int) -> bool:
            t = (j + 1) * DT
            return abs(t - period * round(t / period)) <= DT / 2 + 1e-9

        assert inside[-1] and on_cycle(len(inside) - 1)
        assert not any(inside[j] and on_cycle(j) for j in range(len(inside) - 1))
        return nav.now_s - start

    calm = {reach(seed, 0.0) for seed in range(3)}
    assert len(calm) == 1
    scattered = np.array([reach(seed, 0.14) for seed in range(12)])
    assert scattered.std() > 0.1 and len(set(np.round(scattered, 3))) > 6
