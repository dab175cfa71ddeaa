"""Flight plan + measurement plan to MAVLink missions (paper section 3.4.4, Figure 6).

The mapping is vehicle-neutral first: the plan becomes a sequence of *actions* —

    start video, take off, set the speeds, then per waypoint: [set gimbal tilt], go there with its yaw,
    [start still captures (count, interval) · hold for the measurement time · stop captures],
    ..., stop video, land

— and a :class:`Profile` renders each action as the mission items one family of autopilots accepts.

``px4`` (PX4 v1.16, see ../shared/DESIGN.md): yaw is NAV_WAYPOINT's own param 4 (PX4 refuses
CONDITION_YAW as a mission item); gimbal tilt is DO_GIMBAL_MANAGER_PITCHYAW; camera, gimbal and delay
items are in MAV_FRAME_MISSION (PX4 refuses them in a global frame); the hover is NAV_DELAY, so the
captures run while the vehicle holds position, after it reached the waypoint within the acceptance
radius given in param 2.

``generic`` (ArduPilot-style autopilots): NAV_WAYPOINT with yaw left to the autopilot followed by
CONDITION_YAW (absolute), DO_MOUNT_CONTROL for the tilt, every item in the relative-altitude frame.

A plan needing more items than the vehicle holds is split into several flights, each taking off and
landing, never truncated; a single waypoint that alone exceeds the capacity is refused.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from shared.errors import InputError
from shared.mavlink.camera import CAMERA_COMPONENTS, still_camera_components
from shared.mavlink.commands import MavCmd
from shared.messages.mavlink import MavItem, MavMission
from shared.messages.mission import MissionSpec
from shared.messages.plan import FlightPlan, MeasurementPlan, Waypoint, WaypointMeasurements

__all__ = [
    "ACCEPTANCE_RADIUS_M",
    "CAPTURE_TOLERANCE_M",
    "PROFILES",
    "SETTLE_S",
    "Frame",
    "Profile",
    "inspection_acceptance_radius_m",
    "translate",
]

ACCEPTANCE_RADIUS_M = 2.0
AT_ONCE_MAX_LEG_M = 4.0
AT_ONCE_MARGIN_M = 1.0
SETTLE_S = 3.0
"""How an inspection waypoint is accepted, so that PX4 takes a predictable time over it.

PX4 v1.16 starts a waypoint's hold (NAV_WAYPOINT param 1) the moment its position *estimate* comes
within the acceptance radius (param 2) horizontally and NAV_MC_ALT_RAD vertically, and a waypoint with a
hold is one it stops at (``next`` is withheld from the trajectory, mission.cpp ``brake_for_hold``). Flown
on PX4 SITL, the estimate at rest and in a slow approach sits 0.3-0.6 m from the trajectory, and the
trajectory itself creeps onto a stop (PX4's brake law gives v = 0.67 d near the end: a 1.5 s time
constant). So a radius that the vehicle reaches while creeping (0.3 m, or 1 m on a 1 m leg) makes the
reach time a lottery: issue 13 measured waypoints seconds late and two PX4 runs of one mission 7.5 %
apart. The rule here has no such case:

* a leg of at most AT_ONCE_MAX_LEG_M horizontally gets a radius AT_ONCE_MARGIN_M wider than the leg:
  the vehicle, still on the previous waypoint, is inside it when the item starts (accepted at once),
  and the hold covers the whole move;
* a longer leg gets ACCEPTANCE_RADIUS_M (PX4's NAV_ACC_RAD for multicopters), entered at about 1 m/s;
* the hold is as long as the vehicle needs to come within CAPTURE_TOLERANCE_M of the waypoint and slow
  down, as the prediction flies it (``settle_s`` per waypoint; SETTLE_S where nothing was predicted),
  so the captures, which run after it, are taken at the planned pose;
* the measurement hover follows as NAV_DELAY, the vehicle still held on the waypoint (in v1.16 a
  NAV_DELAY after a waypoint *without* a hold lets the trajectory run on towards the next waypoint and
  the vehicle paces round this one: PX4 issue 25057).
"""
CAPTURE_TOLERANCE_M = 0.3
"""Distance from the waypoint (m) within which the hold before the captures ends."""
SINGLE_SHOT_GUARD_S = 5.0
"""How much longer than the hover the interval of a single shot written as an open sequence is
(:attr:`Profile.single_shot_component`), so that its stop comes before a second frame."""


def inspection_acceptance_radius_m(leg_horizontal_m: float, radius_m: float = ACCEPTANCE_RADIUS_M) -> float:
    """Param 2 of an inspection waypoint ``leg_horizontal_m`` from the waypoint before it (m)."""
    if leg_horizontal_m <= AT_ONCE_MAX_LEG_M:
        return max(radius_m, round(leg_horizontal_m + AT_ONCE_MARGIN_M, 2))
    return radius_m


class Frame:
    """MAV_FRAME values used here."""

    GLOBAL = 0
    MISSION = 2
    GLOBAL_RELATIVE_ALT = 3


@dataclass(frozen=True)
class Profile:
    """How one autopilot family wants the actions written."""

    name: str
    max_items: int
    """Mission items the vehicle holds. PX4 keeps missions in its dataman: 2000 items on NuttX boards
    (the default here, and what the simulated vehicle holds), 500 on boards built with RAM-based
    missions, 65534 in SITL; ``translate(max_items=...)`` / ``mds calc --max-items`` set the real one."""
    firmware_type: int
    """MAV_AUTOPILOT of the .plan file (12 PX4, 3 ArduPilot)."""
    yaw_in_waypoint: bool
    gimbal_command: int
    do_frame: int
    """Frame of camera, gimbal, speed and delay items."""
    speed_types: tuple[int, ...] = (1,)
    """DO_CHANGE_SPEED speed types written after the take-off (1 ground, 2 climb, 3 descent speed).
    PX4 v1.16 reads param 2 of any DO_CHANGE_SPEED as the horizontal cruise speed whatever param 1 says
    (navigator_main.cpp: "not differentiating ground and airspeed yet"), so a climb-speed item would set
    its cruise speed to the climb speed: it gets the ground speed only, its vertical speeds and yaw rate
    are its parameters (MPC_Z_V_AUTO_UP/DN, MPC_YAWRAUTO_MAX). ArduCopter takes all three."""
    single_shot_component: int | None = None
    """Where the autopilot sends a single-shot (count 1) IMAGE_START_CAPTURE whatever camera it names,
    if it does. PX4 v1.16 turns it into DO_DIGICAM_CONTROL and clears param 1 before reading the target
    from it (navigator_main.cpp ``publish_vehicle_command``), so every single shot goes to component 100.
    Another camera's single shot is therefore written as an open sequence (count 0) whose interval
    outlasts the hover, stopped after it: one frame, taken by the camera it is for."""


PROFILES: dict[str, Profile] = {
    "px4": Profile("px4", 2000, 12, True, MavCmd.DO_GIMBAL_MANAGER_PITCHYAW, Frame.MISSION, (1,),
                   CAMERA_COMPONENTS[0]),
    # ArduPilot keeps missions in storage sized per board; ~700 items is common on 2 MB boards.
    "generic": Profile("generic", 700, 3, False, MavCmd.DO_MOUNT_CONTROL, Frame.GLOBAL_RELATIVE_ALT,
                       (1, 2, 3)),
}


@dataclass(frozen=True)
class _Item:
    """An item before numbering: command, frame, params 1-4, x/y/z and the waypoint it serves."""

    command: int
    frame: int
    params: tuple[float | None, float | None, float | None, float | None] = (0.0, 0.0, 0.0, 0.0)
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    waypoint: int | None = None


def translate(
    plan: FlightPlan,
    measurements: MeasurementPlan,
    mission: MissionSpec,
    *,
    profile: str = "px4",
    max_items: int | None = None,
    camera_items: bool = True,
    acceptance_radius_m: float = ACCEPTANCE_RADIUS_M,
    settle_s: float | Mapping[int, float] = SETTLE_S,
    takeoff_min_alt_m: float = 2.5,
    segments: Sequence[tuple[int, int]] | None = None,
) -> list[MavMission]:
    """Translate a plan into one or more uploadable MAVLink missions.

    Parameters
    ----------
    plan, measurements, mission
        The calculation's outputs and the mission they came from (sensors, no-fly volumes).
    profile
        Key of :data:`PROFILES`.
    max_items
        Vehicle capacity in mission items; default: the profile's.
    camera_items
        True: the autopilot triggers the cameras (Bebop-style, paper Figure 6). False: the onboard
        measurement controller triggers them (DJI/NUC-style); holds stay, camera items go.
    acceptance_radius_m, settle_s
        How inspection waypoints are accepted (see :data:`SETTLE_S`): the radius of legs longer than
        AT_ONCE_MAX_LEG_M (m), and the hold before the captures (s), one for all or per flight-plan
        waypoint index (the prediction's ``settle_s``; a waypoint missing from it gets SETTLE_S).
    takeoff_min_alt_m
        Lowest take-off climb (m above home); the climb goes to the first waypoint's height.
    segments
        Flights decided beforehand (the battery split of the prediction) as inclusive ranges of
        flight-plan waypoint indices; each is further split if it exceeds the capacity.

    Raises
    ------
    InputError
        Unknown profile, a plan without take-off and landing, or a waypoint that alone needs more
        items than the vehicle holds.
    """
    if profile not in PROFILES:
        raise InputError(f"profile: unknown MAVLink profile {profile!r}; choose one of {', '.join(PROFILES)}")
    prof = PROFILES[profile]
    capacity = max_items if max_items is not None else prof.max_items
    if capacity < 4:
        raise InputError(f"max_items: a vehicle must hold at least 4 mission items, not {capacity}")
    wps = plan.waypoints
    if wps[0].role != "takeoff" or wps[-1].role != "landing":
        raise InputError("flight plan: the first waypoint must be the take-off and the last the landing")
    sensors = {s.id: s for s in mission.vehicle.sensors}
    stills = [s for s in mission.vehicle.sensors if s.kind != "video"]
    if camera_items and len(stills) > len(CAMERA_COMPONENTS):
        raise InputError(f"vehicle.sensors: {len(stills)} still cameras, but MAVLink addresses at most "
                         f"{len(CAMERA_COMPONENTS)} camera components")
    # camera items address each still camera by its MAVLink component id (100, 101, ...)
    still_ids = still_camera_components(mission.vehicle.sensors)
    by_waypoint = {m.waypoint_index: m for m in measurements.items}
    uses_video = any(sensors[a.sensor_id].kind == "video" for m in measurements.items for a in m.actions)
    uses_video = uses_video and camera_items

    middle = list(wps[1:-1])
    blocks = []
    tilt: float | None = None
    for k, w in enumerate(middle):
        set_tilt = w.role == "inspection" and w.tilt_deg != tilt
        before = wps[k]  # the waypoint flown before this one (the take-off for the first)
        leg_h = math.hypot(w.position_enu_m[0] - before.position_enu_m[0],
                           w.position_enu_m[1] - before.position_enu_m[1])
        hold = settle_s if isinstance(settle_s, (int, float)) else settle_s.get(w.index, SETTLE_S)
        blocks.append(
            _waypoint_block(
                w,
                by_waypoint.get(w.index),
                prof,
                still_ids,
                sensors,
                camera_items,
                inspection_acceptance_radius_m(leg_h, acceptance_radius_m),
                float(hold),
                set_tilt,
            )
        )
        tilt = w.tilt_deg if set_tilt else tilt
    flights: list[tuple[int, int]] = []
    covered = 0
    for first_index, last_index in segments or [(middle[0].index if middle else 0, wps[-1].index)]:
        members = [k for k, w in enumerate(middle) if first_index <= w.index <= last_index]
        covered += len(members)
        if members:
            offset = members[0]
            flights += [(offset + a, offset + b) for a, b in
                        _pack(blocks[members[0]:members[-1] + 1], capacity,
                              overhead=_overhead(uses_video, prof))]
    if covered != len(middle):
        raise InputError(f"segments: the flights cover {covered} of the plan's {len(middle)} waypoints "
                         "between take-off and landing (each must be flown exactly once)")
    if not flights:
        flights = [(0, 0)]
    missions: list[MavMission] = []
    for flight_index, (first, last) in enumerate(flights):
        flight_wps = middle[first:last]
        first_height = flight_wps[0].height_above_takeoff_m if flight_wps else takeoff_min_alt_m
        items: list[_Item] = []
        if uses_video:
            items.append(_Item(MavCmd.VIDEO_START_CAPTURE, prof.do_frame, (0.0, 1.0, 0.0, 0.0)))
        yaw0 = flight_wps[0].yaw_deg if flight_wps else wps[0].yaw_deg
        items.append(
            _Item(
                MavCmd.NAV_TAKEOFF,
                Frame.GLOBAL_RELATIVE_ALT,
                (0.0, 0.0, 0.0, yaw0),
                wps[0].latitude_deg,
                wps[0].longitude_deg,
                max(takeoff_min_alt_m, first_height),
                wps[0].index,
            )
        )
        items.extend(_speed_items(mission, prof))
        for block in blocks[first:last]:
            items.extend(block)
        if uses_video:
            items.append(_Item(MavCmd.VIDEO_STOP_CAPTURE, prof.do_frame, (0.0, 0.0, 0.0, 0.0)))
        land = wps[-1]
        items.append(
            _Item(
                MavCmd.NAV_LAND,
                Frame.GLOBAL_RELATIVE_ALT,
                (0.0, 0.0, 0.0, None),
                land.latitude_deg,
                land.longitude_deg,
                0.0,
                land.index,
            )
        )
        missions.append(
            MavMission(
                mission_id=plan.mission_id,
                vehicle_id=plan.vehicle_id,
                profile=prof.name,
                flight_index=flight_index,
                flight_count=len(flights),
                waypoint_first=flight_wps[0].index if flight_wps else land.index,
                waypoint_last=flight_wps[-1].index if flight_wps else land.index,
                home_latitude_deg=plan.origin.latitude_deg,
                home_longitude_deg=plan.origin.longitude_deg,
                home_altitude_amsl_m=plan.origin.altitude_amsl_m,
                items=tuple(_number(items, 0)),
                fence=tuple(_fence(mission)),
                rally=tuple(_rally(plan)),
                cruise_speed_m_s=mission.vehicle.cruise_speed_m_s,
            )
        )
    return missions


def _overhead(uses_video: bool, prof: Profile) -> int:
    return 2 + len(prof.speed_types) + (2 if uses_video else 0)  # take-off, speeds, land, video start/stop


def _speed_items(mission: MissionSpec, prof: Profile) -> list[_Item]:
    """The mission's speeds as DO_CHANGE_SPEED items (speed type, speed, throttle unchanged, absolute)."""
    v = mission.vehicle
    speeds = {1: v.cruise_speed_m_s, 2: v.vertical_speed_m_s, 3: v.vertical_speed_m_s}
    return [_Item(MavCmd.DO_CHANGE_SPEED, prof.do_frame, (float(kind), speeds[kind], -1.0, 0.0))
            for kind in prof.speed_types]


def _waypoint_block(
    wp: Waypoint,
    meas: WaypointMeasurements | None,
    prof: Profile,
    still_ids: dict[str, int],
    sensors: Mapping[str, object],
    camera_items: bool,
    acceptance_radius_m: float,
    settle_s: float,
    set_tilt: bool,
) -> list[_Item]:
    """The items of one flight-plan waypoint: gimbal (when the tilt changes), go-to with yaw, captures,
    hold."""
    block: list[_Item] = []
    do = prof.do_frame
    if set_tilt:
        if prof.gimbal_command == MavCmd.DO_GIMBAL_MANAGER_PITCHYAW:
            # pitch, yaw relative to the vehicle (pan fixed at zero), rates unset, flags 0, gimbal 0 (all)
            block.append(
                _Item(
                    MavCmd.DO_GIMBAL_MANAGER_PITCHYAW,
                    do,
                    (wp.tilt_deg, 0.0, None, None),
                    0.0,
                    0.0,
                    0.0,
                    wp.index,
                )
            )
        else:
            block.append(
                _Item(MavCmd.DO_MOUNT_CONTROL, do, (wp.tilt_deg, 0.0, 0.0, 0.0), 0.0, 0.0, 2.0, wp.index)
            )
    inspection = wp.role == "inspection"
    radius, hold = (acceptance_radius_m, settle_s) if inspection else (0.0, 0.0)
    yaw_param: float | None = wp.yaw_deg if prof.yaw_in_waypoint else None
    block.append(
        _Item(
            MavCmd.NAV_WAYPOINT,
            Frame.GLOBAL_RELATIVE_ALT,
            (hold, radius, 0.0, yaw_param),
            wp.latitude_deg,
            wp.longitude_deg,
            wp.height_above_takeoff_m,
            wp.index,
        )
    )
    if not prof.yaw_in_waypoint:
        block.append(_Item(MavCmd.CONDITION_YAW, do, (wp.yaw_deg, 0.0, 0.0, 0.0), waypoint=wp.index))
    hover_s = meas.hover_s if meas is not None else wp.hover_s
    started: list[int] = []  # cameras shooting several frames: stopped after the hold, as in Figure 6
    if meas is not None and camera_items:
        for action in meas.actions:
            kind = getattr(sensors.get(action.sensor_id), "kind", "optical")
            if kind == "video":
                continue  # video runs for the whole flight
            camera = still_ids[action.sensor_id]
            count, interval = action.captures, action.period_s
            if (count == 1 and hover_s > 0 and prof.single_shot_component is not None
                    and camera != prof.single_shot_component):
                count, interval = 0, hover_s + SINGLE_SHOT_GUARD_S
            block.append(
                _Item(
                    MavCmd.IMAGE_START_CAPTURE,
                    do,
                    (float(camera), interval, float(count), 0.0),
                    waypoint=wp.index,
                )
            )
            if count != 1:
                started.append(camera)
    if hover_s > 0:
        block.append(_Item(MavCmd.NAV_DELAY, do, (hover_s, -1.0, -1.0, -1.0), waypoint=wp.index))
    for camera in started:
        block.append(_Item(MavCmd.IMAGE_STOP_CAPTURE, do, (float(camera), 0.0, 0.0, 0.0), waypoint=wp.index))
    return block


def _pack(blocks: Sequence[list[_Item]], capacity: int, overhead: int) -> list[tuple[int, int]]:
    """Greedy split of waypoint blocks into flights of at most ``capacity`` items: [first, last) ranges."""
    room = capacity - overhead
    flights: list[tuple[int, int]] = []
    start, used = 0, 0
    for k, block in enumerate(blocks):
        if len(block) > room:
            raise InputError(
                f"waypoint {block[0].waypoint}: needs {len(block)} mission items, but a flight holds at most "
                f"{room} besides take-off and landing (vehicle capacity {capacity})"
            )
        if used + len(block) > room:
            flights.append((start, k))
            start, used = k, 0
        used += len(block)
    flights.append((start, len(blocks)))
    return flights


def _number(items: Sequence[_Item], mission_type: int) -> list[MavItem]:
    return [
        MavItem(
            seq=n,
            frame=i.frame,
            command=i.command,
            current=1 if n == 0 and mission_type == 0 else 0,
            param1=i.params[0],
            param2=i.params[1],
            param3=i.params[2],
            param4=i.params[3],
            x=i.x,
            y=i.y,
            z=i.z,
            mission_type=mission_type,
            waypoint_index=i.waypoint,
        )
        for n, i in enumerate(items)
    ]


def _fence(mission: MissionSpec) -> list[MavItem]:
    """No-fly volumes as exclusion polygons, one per volume, its footprint vertex for vertex.

    A MAVLink fence polygon has no floor or ceiling, so the vehicle keeps out of the footprint at every
    height. The fence is uploaded all the same: it stops the vehicle if it strays. The planner plans
    each volume as that same column (:mod:`services.calculation.planner`), so a plan never crosses a
    fence, even over a volume whose ceiling is low.
    """
    items: list[_Item] = []
    for volume in mission.no_fly_volumes:
        count = float(len(volume.footprint))
        for vertex in volume.footprint:
            items.append(
                _Item(
                    MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
                    Frame.GLOBAL,
                    (count, 0.0, 0.0, 0.0),
                    vertex.latitude_deg,
                    vertex.longitude_deg,
                    0.0,
                )
            )
    return _number(items, 1)


def _rally(plan: FlightPlan) -> list[MavItem]:
    """Take-off and landing points as rally points (safe places to return to), at the first waypoint
    height."""
    wps = plan.waypoints
    height = wps[1].height_above_takeoff_m if len(wps) > 2 else 10.0
    points = [(wps[0].latitude_deg, wps[0].longitude_deg)]
    if not math.isclose(wps[-1].latitude_deg, wps[0].latitude_deg) or not math.isclose(
        wps[-1].longitude_deg, wps[0].longitude_deg
    ):
        points.append((wps[-1].latitude_deg, wps[-1].longitude_deg))
    items = [
        _Item(MavCmd.NAV_RALLY_POINT, Frame.GLOBAL_RELATIVE_ALT, (0.0, 0.0, 0.0, 0.0), lat, lon, height)
        for lat, lon in points
    ]
    return _number(items, 2)
