"""Flight modes, mission execution and failsafes of the simulated vehicle, after PX4's commander and
navigator.

Pure: no pymavlink, no sockets. The vehicle calls :meth:`Navigator.step` once per tick; the navigator
turns its mode and mission into a :class:`~services.sim_vehicle.dynamics.Setpoint` and queues
:class:`NavEvent` values (item reached, current item changed, status texts, camera and gimbal actions)
that the MAVLink side turns into messages.

Modes (PX4 main/sub custom modes)::

    HOLD (AUTO_LOITER) <-> POSITION / MANUAL
      |  ^                         arm + MISSION: take off, then run the mission
      v  |                         arm + TAKEOFF: climb to MIS_TAKEOFF_ALT, then HOLD
    TAKEOFF -> HOLD                RTL: climb to RTL_RETURN_ALT, fly home, descend, LAND
    MISSION -> (last item) HOLD    LAND: descend, touch down, disarm after COM_DISARM_LAND
    RTL -> LAND -> disarmed (mode stays)

A mission item goes through ``fly -> (yaw) -> (hold) -> reached``; reached items are reported one by
one (``ItemReached``), the current item on every change (``CurrentChanged``).

Failsafes: data-link loss (NAV_DLL_ACT after COM_DL_LOSS_T), low battery (COM_LOW_BAT_ACT at
BAT_CRIT_THR / BAT_EMERGEN_THR), geofence breach (GF_ACTION; GF_MAX_HOR_DIST, GF_MAX_VER_DIST and the
uploaded fence polygons and circles).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from services.sim_vehicle.dynamics import GRAVITY_M_S2, Dynamics, GuidanceLimits, Setpoint
from services.sim_vehicle.geo import geodetic_to_ned, ned_to_geodetic
from services.sim_vehicle.mission_items import FRAME, MissionItem
from services.sim_vehicle.params import ParamTable
from shared.mavlink.camera import camera_number
from shared.mavlink.commands import MavCmd
from shared.px4_math import (
    MAG_ALIGN_HEIGHT_M,
    MAG_ALIGN_SETTLE_S,
    NAVIGATOR_PERIOD_S,
    descent_velocity_bound,
    held_s,
)

MISSION_CHECK_S = 0.1
"""PX4 checks an uploaded mission a little after the upload: measured on v1.16 SITL, 0.1 s for 527 items,
until then MISSION_START is denied ("Mission start denied! No valid mission")."""

__all__ = [
    "ACK",
    "CameraAction",
    "CurrentChanged",
    "FlightMode",
    "GimbalAction",
    "Home",
    "ItemReached",
    "MissionFinished",
    "NavEvent",
    "Navigator",
    "StatusText",
    "camera_id",
]


class ACK:
    """``MAV_RESULT`` values the navigator answers commands with."""

    ACCEPTED = 0
    TEMPORARILY_REJECTED = 1
    DENIED = 2
    UNSUPPORTED = 3
    FAILED = 4
    IN_PROGRESS = 5


class FlightMode(enum.Enum):
    """PX4 flight modes as (main mode, sub mode) of ``custom_mode``."""

    MANUAL = (1, 0)
    ALTCTL = (2, 0)
    POSCTL = (3, 0)
    READY = (4, 1)
    TAKEOFF = (4, 2)
    HOLD = (4, 3)
    MISSION = (4, 4)
    RTL = (4, 5)
    LAND = (4, 6)
    STABILIZED = (7, 0)

    @property
    def custom_mode(self) -> int:
        """``HEARTBEAT.custom_mode``: main mode in byte 2, sub mode in byte 3 (PX4's px4_custom_mode)."""
        main, sub = self.value
        return (main << 16) | (sub << 24)

    @classmethod
    def from_main_sub(cls, main: int, sub: int) -> FlightMode | None:
        for mode in cls:
            if mode.value == (main, sub):
                return mode
        if main == 4 and sub == 0:
            return None
        if main in (1, 2, 3, 7):  # sub mode ignored for non-auto modes
            for mode in cls:
                if mode.value[0] == main:
                    return mode
        return None


# ---------------------------------------------------------------------------- events
@dataclass(frozen=True, slots=True)
class ItemReached:
    seq: int


@dataclass(frozen=True, slots=True)
class CurrentChanged:
    seq: int


@dataclass(frozen=True, slots=True)
class MissionFinished:
    seq: int


@dataclass(frozen=True, slots=True)
class StatusText:
    """A ``STATUSTEXT``: ``severity`` is ``MAV_SEVERITY`` (0 emergency .. 6 info)."""

    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class GimbalAction:
    pitch_deg: float
    yaw_deg: float


def camera_id(param: float) -> int:
    """Target camera of a camera command's param 1: 0 = all, 1-6 = that camera
    (:func:`shared.mavlink.camera.camera_number`)."""
    return camera_number(param)


@dataclass(frozen=True, slots=True)
class CameraAction:
    """A camera command from the mission or a command: ``kind`` is image_start, image_stop, video_start,
    video_stop or trigger_distance; ``interval_s``/``count``/``distance_m`` as in the MAVLink command."""

    kind: str
    interval_s: float = 0.0
    count: int = 0
    distance_m: float = 0.0
    camera_id: int = 0


NavEvent = ItemReached | CurrentChanged | MissionFinished | StatusText | GimbalAction | CameraAction


@dataclass(frozen=True, slots=True)
class Home:
    """Home position: geodetic WGS-84, altitude AMSL in metres."""

    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float


@dataclass(slots=True)
class _ItemProgress:
    phase: str = "fly"  # fly -> yaw -> hold -> done
    hold_until_s: float = 0.0
    target_ned_m: tuple[float, float, float] | None = None
    yaw_rad: float | None = None
    settled: bool = False  # a landing begun at rest above its point: the estimate keeps close (see Setpoint)
    started_s: float = math.nan  # when the item became current: PX4's navigator cycles count from there


@dataclass(slots=True)
class _Rtl:
    phase: str = "climb"  # climb -> return -> descend -> loiter -> land
    target_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    return_alt_m: float = 30.0
    loiter_until_s: float = 0.0


@dataclass(slots=True)
class _Fence:
    inclusion_polygons: list[np.ndarray] = field(default_factory=list)  # each (N, 2) north, east m
    exclusion_polygons: list[np.ndarray] = field(default_factory=list)
    inclusion_circles: list[tuple[float, float, float]] = field(default_factory=list)  # n, e, radius
    exclusion_circles: list[tuple[float, float, float]] = field(default_factory=list)


def _point_in_polygon(n: float, e: float, poly: np.ndarray) -> bool:
    inside = False
    count = len(poly)
    j = count - 1
    for i in range(count):
        ni, ei = poly[i]
        nj, ej = poly[j]
        if (ei > e) != (ej > e) and n < (nj - ni) * (e - ei) / (ej - ei) + ni:
            inside = not inside
        j = i
    return inside


class Navigator:
    """Modes, arming, mission execution and failsafes over one :class:`Dynamics`.

    Parameters
    ----------
    dynamics
        The vehicle model the navigator commands (it reads its state and sets ``armed``).
    params
        The PX4 parameter table (read on every step, so parameter changes apply at once).
    home
        Home position; local NED is centred on it.
    """

    def __init__(self, dynamics: Dynamics, params: ParamTable, home: Home, *,
                 distance_sensor: bool = False) -> None:
        self.dyn = dynamics
        self.distance_sensor = distance_sensor
        self.params = params
        self.home = home
        self.origin = home  # local NED origin; fixed at boot (EKF origin)
        self.home_set = False
        self.mode = FlightMode.HOLD
        self.events: list[NavEvent] = []
        self.mission: list[MissionItem] = []
        self.mission_valid = True
        self._mission_checked_s = 0.0
        self._mission_id: int | None = 0
        self.failing_checks = 0
        self.mission_invalid_reason = ""
        self.fence = _Fence()
        self.rally_ned_m: list[tuple[float, float, float]] = []
        self.current_seq = 0
        self.last_reached_seq = -1
        self.mission_finished = False
        self.cruise_speed_m_s: float | None = None
        self.gimbal_pitch_deg = 0.0
        self.gimbal_yaw_deg = 0.0
        self.last_gcs_heartbeat_s: float | None = None
        self.now_s = 0.0
        self._tick_s = 0.0
        self._item = _ItemProgress()
        self._rtl = _Rtl()
        self._hold_ned_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self._hold_yaw: float | None = None
        self._takeoff_target_m: tuple[float, float, float] | None = None
        self._mission_takeoff_pending = False
        self._landed_since_s: float | None = None
        self._armed_since_s = 0.0
        self._link_lost = False
        self._battery_stage = 0  # 0 ok, 1 low, 2 critical, 3 emergency
        self._fence_breached = False
        self._jump_counts: dict[int, int] = {}
        self._yaw_override: float | None = None
        self._takeoff_alt_request: float | None = None
        self._land_xy: tuple[float, float] | None = None
        self._rtl_climb_down = 0.0
        self.gps_fix_type = 3
        self._takeoff_started_s: float | None = None
        self._heading_good_s = math.inf  # when the estimator's heading is good for control (_yaw_accepted)
        self._previous_target_ned_m: tuple[float, float, float] | None = None

    # ------------------------------------------------------------------ state
    @property
    def armed(self) -> bool:
        return self.dyn.armed

    @property
    def item_phase(self) -> str:
        """Where the current position item is: fly, yaw (turning on it), hold, or descend (landing)."""
        return self._item.phase

    @property
    def landed(self) -> bool:
        return self.dyn.on_ground

    def limits(self) -> GuidanceLimits:
        """Guidance limits from the parameters and the current speed change."""
        p = self.params
        cruise = self.cruise_speed_m_s if self.cruise_speed_m_s is not None else p["MPC_XY_CRUISE"]
        return GuidanceLimits(
            speed_xy_m_s=min(cruise, p["MPC_XY_VEL_MAX"]),
            speed_up_m_s=min(p["MPC_Z_V_AUTO_UP"], p["MPC_Z_VEL_MAX_UP"]),
            speed_down_m_s=min(p["MPC_Z_V_AUTO_DN"], p["MPC_Z_VEL_MAX_DN"]),
            accel_xy_m_s2=p["MPC_ACC_HOR"],
            accel_up_m_s2=p["MPC_ACC_UP_MAX"],
            accel_down_m_s2=p["MPC_ACC_DOWN_MAX"],
            jerk_m_s3=p["MPC_JERK_AUTO"],
            yaw_rate_rad_s=math.radians(p["MPC_YAWRAUTO_MAX"]),
            tilt_max_rad=math.radians(p["MPC_TILTMAX_AIR"]),
            speed_xy_max_m_s=p["MPC_XY_VEL_MAX"],
            vel_up_max_m_s=p["MPC_Z_VEL_MAX_UP"],
            vel_down_max_m_s=descent_velocity_bound(p["MPC_Z_VEL_MAX_DN"], p["MPC_Z_V_AUTO_DN"]),
            accept_xy_m=p["NAV_ACC_RAD"],
            accept_z_m=p["NAV_MC_ALT_RAD"],
            traj_p=p["MPC_XY_TRAJ_P"],
            xy_err_max_m=p["MPC_XY_ERR_MAX"],
        )

    def home_ned_m(self) -> tuple[float, float, float]:
        h = self.home
        o = self.origin
        return geodetic_to_ned(
            h.latitude_deg,
            h.longitude_deg,
            h.altitude_amsl_m,
            o.latitude_deg,
            o.longitude_deg,
            o.altitude_amsl_m,
        )

    def item_ned_m(self, item: MissionItem) -> tuple[float, float, float]:
        """Local NED of a global item; relative and terrain altitudes are above home (flat terrain)."""
        o = self.origin
        if item.frame in (FRAME.GLOBAL, FRAME.GLOBAL_INT):
            alt_amsl = item.z
        else:
            alt_amsl = self.home.altitude_amsl_m + item.z
        lat, lon = item.latitude_deg, item.longitude_deg
        if item.x == 0 and item.y == 0:  # PX4: no position given -> current position
            n, e = float(self.dyn.position_ned_m[0]), float(self.dyn.position_ned_m[1])
            return n, e, o.altitude_amsl_m - alt_amsl
        return geodetic_to_ned(lat, lon, alt_amsl, o.latitude_deg, o.longitude_deg, o.altitude_amsl_m)

    def position_geodetic(self) -> tuple[float, float, float]:
        """Latitude, longitude (deg) and altitude AMSL (m) of the true vehicle position."""
        p = self.dyn.position_ned_m
        o = self.origin
        return ned_to_geodetic(
            float(p[0]), float(p[1]), float(p[2]), o.latitude_deg, o.longitude_deg, o.altitude_amsl_m
        )

    def _say(self, severity: int, text: str) -> None:
        self.events.append(StatusText(severity, text[:50]))

    # ------------------------------------------------------------------ storage
    def set_mission(self, items: list[MissionItem], mission_id: int | None = None) -> None:
        """Replace the mission (after an upload or a clear) and check its feasibility.

        As PX4's navigator, only a list that differs from the one aboard (``mission_id``, the CRC of its
        items) is checked: the same list stored again keeps the verdict it had. ``failing_checks`` > 0
        makes the next checks fail for want of time, as PX4's does when its dataman times out under
        load ("mission check failed"); such a list stays invalid until a different one arrives."""
        changed = mission_id is None or mission_id != self._mission_id
        self._mission_id = mission_id
        self.mission = list(items)
        self.current_seq = 0
        self.last_reached_seq = -1
        self.mission_finished = False
        self._jump_counts.clear()
        self._item = _ItemProgress()
        if not changed:
            return
        self._mission_checked_s = self.now_s + MISSION_CHECK_S
        if self.failing_checks > 0 and self.mission:
            self.failing_checks -= 1
            self.mission_valid, self.mission_invalid_reason = False, "mission check failed"
            return
        self.mission_valid, self.mission_invalid_reason = self._feasible(self.mission)
        if not self.mission_valid:
            self._say(3, f"Mission rejected: {self.mission_invalid_reason}")
        if self.mode is FlightMode.MISSION and self.armed and not self.mission:
            self._enter_hold()
        self.events.append(CurrentChanged(self.current_seq))

    def _feasible(self, items: list[MissionItem]) -> tuple[bool, str]:
        """PX4 MissionFeasibilityChecker subset: distances, takeoff and land placement, jump targets."""
        max_dist = self.params["GF_MAX_HOR_DIST"]
        max_alt = self.params["GF_MAX_VER_DIST"]
        for i, it in enumerate(items):
            if it.command == MavCmd.DO_JUMP and not 0 <= int(it.param1) < len(items):
                return False, f"item {i} jumps to missing item {int(it.param1)}"
            if (
                it.command == MavCmd.NAV_TAKEOFF
                and i > 0
                and any(x.is_position_item and x.command != MavCmd.NAV_TAKEOFF for x in items[:i])
            ):
                return False, "takeoff not first position item"
            if it.command == MavCmd.NAV_LAND and any(x.is_position_item for x in items[i + 1 :]):
                return False, "waypoints after landing"
            if it.is_position_item and not (it.x == 0 and it.y == 0):
                n, e, d = self.item_ned_m(it)
                hn, he, hd = self.home_ned_m()
                if max_dist > 0 and math.hypot(n - hn, e - he) > max_dist:
                    return False, f"item {i} outside geofence"
                if max_alt > 0 and (hd - d) > max_alt:
                    return False, f"item {i} above geofence"
                if self.fence_violated(n, e):
                    return False, f"item {i} outside geofence"
            relative = it.frame in (FRAME.GLOBAL_RELATIVE_ALT, FRAME.GLOBAL_RELATIVE_ALT_INT)
            if it.command == MavCmd.NAV_TAKEOFF and relative and it.z <= 0.0:
                return False, "takeoff altitude below home"
        return True, ""

    def set_fence(self, items: list[MissionItem]) -> None:
        """Replace the geofence from uploaded fence items (polygons by vertex count in param1)."""
        fence = _Fence()
        i = 0
        o = self.origin
        while i < len(items):
            it = items[i]
            n, e, _ = geodetic_to_ned(
                it.latitude_deg,
                it.longitude_deg,
                o.altitude_amsl_m,
                o.latitude_deg,
                o.longitude_deg,
                o.altitude_amsl_m,
            )
            if it.command in (MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                              MavCmd.NAV_FENCE_POLYGON_VERTEX_EXCLUSION):
                count = max(3, int(it.param1))
                verts = []
                for v in items[i : i + count]:
                    vn, ve, _ = geodetic_to_ned(
                        v.latitude_deg,
                        v.longitude_deg,
                        o.altitude_amsl_m,
                        o.latitude_deg,
                        o.longitude_deg,
                        o.altitude_amsl_m,
                    )
                    verts.append((vn, ve))
                poly = np.array(verts)
                if it.command == MavCmd.NAV_FENCE_POLYGON_VERTEX_INCLUSION:
                    fence.inclusion_polygons.append(poly)
                else:
                    fence.exclusion_polygons.append(poly)
                i += count
                continue
            if it.command == MavCmd.NAV_FENCE_CIRCLE_INCLUSION:
                fence.inclusion_circles.append((n, e, it.param1))
            elif it.command == MavCmd.NAV_FENCE_CIRCLE_EXCLUSION:
                fence.exclusion_circles.append((n, e, it.param1))
            i += 1
        self.fence = fence
        self._fence_breached = False

    def set_rally(self, items: list[MissionItem]) -> None:
        """Replace the rally (safe) points RTL may return to."""
        self.rally_ned_m = [self.item_ned_m(it) for it in items]

    def fence_violated(self, north_m: float, east_m: float) -> bool:
        """True if a horizontal position lies outside the uploaded inclusion or inside an exclusion zone."""
        f = self.fence
        for poly in f.exclusion_polygons:
            if _point_in_polygon(north_m, east_m, poly):
                return True
        for cn, ce, r in f.exclusion_circles:
            if math.hypot(north_m - cn, east_m - ce) < r:
                return True
        inclusions = [_point_in_polygon(north_m, east_m, p) for p in f.inclusion_polygons]
        inclusions += [math.hypot(north_m - cn, east_m - ce) <= r for cn, ce, r in f.inclusion_circles]
        return bool(inclusions) and not any(inclusions)

    # ------------------------------------------------------------------ commands
    def prearm_failure(self) -> str | None:
        """The first failing pre-arm check, as PX4 words it, or ``None`` if the vehicle may arm. An invalid
        mission does not stop arming (PX4 v1.16: a mode requirement of Mission, refused at its start)."""
        if not self.home_set:
            return "Arming denied: home position not set"
        if self.gps_fix_type < 3:
            return "Arming denied: GPS fix too low"
        bat_min = self.params["COM_ARM_BAT_MIN"] or self.params["BAT_LOW_THR"]
        if self.dyn.battery_remaining < bat_min:
            return "Arming denied: low battery"
        if self.mode in (FlightMode.MANUAL, FlightMode.ALTCTL, FlightMode.STABILIZED):
            return "Arming denied: manual control lost"
        if self.mode is FlightMode.MISSION and not self.mission:
            return "Arming denied: no valid mission"
        return None

    def arm(self, force: bool = False) -> int:
        """Arm (``MAV_RESULT``); refuses with DENIED and a status text when a pre-arm check fails."""
        if self.armed:
            return ACK.ACCEPTED
        if not self.landed:
            return ACK.DENIED
        failure = None if force else self.prearm_failure()
        if failure is not None:
            self._say(4, failure)
            return ACK.DENIED
        self.dyn.armed = True
        self._armed_since_s = self.now_s
        self._takeoff_started_s = None
        self._previous_target_ned_m = None
        self._landed_since_s = None
        # PX4 sets home at arming
        lat, lon, alt = self.position_geodetic()
        self.home = Home(lat, lon, alt)
        self.dyn.reset_reference()
        self._say(6, "Armed by external command")
        if self.mode is FlightMode.MISSION:
            self._start_mission_flight()
        elif self.mode is FlightMode.TAKEOFF:
            self._start_takeoff(None)
        return ACK.ACCEPTED

    def disarm(self, force: bool = False) -> int:
        """Disarm; PX4 refuses in the air unless forced (param2 21196)."""
        if not self.armed:
            return ACK.ACCEPTED
        if not self.landed and not force:
            return ACK.DENIED
        self._disarm("Disarmed by external command")
        return ACK.ACCEPTED

    def _disarm(self, text: str) -> None:
        self.dyn.armed = False
        self._say(6, text)
        if self.mode in (FlightMode.LAND, FlightMode.RTL, FlightMode.TAKEOFF):
            self.mode = FlightMode.HOLD
        self._takeoff_target_m = None

    def set_mode(self, mode: FlightMode) -> int:
        """Switch flight mode (``MAV_RESULT``)."""
        if mode is FlightMode.MISSION:
            if not self.mission or not self.mission_valid:
                self._say(4, "Mission rejected: no valid mission")
                return ACK.DENIED
            self.mode = FlightMode.MISSION
            if self.mission_finished:
                self._restart_mission()
            if self.armed:
                self._start_mission_flight()
            return ACK.ACCEPTED
        if mode is FlightMode.TAKEOFF:
            self.mode = FlightMode.TAKEOFF
            if self.armed:
                self._start_takeoff(None)
            return ACK.ACCEPTED
        if mode is FlightMode.RTL:
            if not self.home_set:
                return ACK.DENIED
            self._enter_rtl()
            return ACK.ACCEPTED
        if mode is FlightMode.LAND:
            self._enter_land()
            return ACK.ACCEPTED
        if mode in (FlightMode.HOLD, FlightMode.POSCTL, FlightMode.READY):
            self._enter_hold()
            if mode is FlightMode.POSCTL:
                self.mode = FlightMode.POSCTL
            return ACK.ACCEPTED
        if mode in (FlightMode.MANUAL, FlightMode.ALTCTL, FlightMode.STABILIZED):
            if self.armed and not self.landed:
                return ACK.DENIED  # no RC: PX4 would fail over at once
            self.mode = mode
            return ACK.ACCEPTED
        return ACK.UNSUPPORTED

    def takeoff(self, altitude_amsl_m: float | None) -> int:
        """``MAV_CMD_NAV_TAKEOFF`` outside a mission: switch to TAKEOFF (climbs once armed)."""
        if self.armed and not self.landed:
            return ACK.DENIED if self.mode is not FlightMode.TAKEOFF else ACK.ACCEPTED
        self.mode = FlightMode.TAKEOFF
        if self.armed:
            self._start_takeoff(altitude_amsl_m)
        else:
            self._takeoff_alt_request = altitude_amsl_m
        return ACK.ACCEPTED

    def land(self) -> int:
        self._enter_land()
        return ACK.ACCEPTED

    def return_to_launch(self) -> int:
        return self.set_mode(FlightMode.RTL)

    def mission_start(self, first: int, last: int | None) -> int:
        """``MAV_CMD_MISSION_START``: set the current item and switch to MISSION. As PX4's commander, it
        is denied until the navigator has checked the uploaded mission (MISSION_CHECK_S after it)."""
        if not self.mission or not self.mission_valid or self.now_s < self._mission_checked_s:
            self._say(2, "Mission start denied! No valid mission")
            return ACK.DENIED
        if 0 <= first < len(self.mission):
            self.set_current(first)
            if first == 0:
                self.cruise_speed_m_s = None  # a mission begun again flies its own speeds (PX4 resets them)
        return self.set_mode(FlightMode.MISSION)

    def set_current(self, seq: int) -> bool:
        """Set the current mission item (``MISSION_SET_CURRENT`` / DO_SET_MISSION_CURRENT)."""
        if not 0 <= seq < len(self.mission):
            return False
        self.current_seq = seq
        self.mission_finished = False
        self._item = _ItemProgress()
        self.events.append(CurrentChanged(seq))
        return True

    def change_speed(self, speed_m_s: float) -> int:
        """``MAV_CMD_DO_CHANGE_SPEED`` ground/air speed (``-1`` and ``0``: back to the cruise default)."""
        if not math.isfinite(speed_m_s):
            return ACK.DENIED
        self.cruise_speed_m_s = None if speed_m_s <= 0 else min(speed_m_s, self.params["MPC_XY_VEL_MAX"])
        return ACK.ACCEPTED

    def condition_yaw(self, angle_deg: float, direction: float, relative: bool) -> int:
        """``MAV_CMD_CONDITION_YAW`` as a command: point to a heading while holding or flying."""
        if not self.armed or self.landed or not math.isfinite(angle_deg):
            return ACK.DENIED
        target = math.radians(angle_deg)
        if relative:
            target = self.dyn.yaw_rad + (target if direction >= 0 else -target)
        self._yaw_override = target
        self._hold_yaw = target
        return ACK.ACCEPTED

    def gimbal(self, pitch_deg: float, yaw_deg: float) -> int:
        """Point the gimbal (DO_MOUNT_CONTROL, DO_GIMBAL_MANAGER_PITCHYAW); NaN leaves an axis as it is."""
        if math.isfinite(pitch_deg):
            self.gimbal_pitch_deg = max(-90.0, min(30.0, pitch_deg))
        if math.isfinite(yaw_deg):
            self.gimbal_yaw_deg = max(-180.0, min(180.0, yaw_deg))
        self.events.append(GimbalAction(self.gimbal_pitch_deg, self.gimbal_yaw_deg))
        return ACK.ACCEPTED

    def gcs_heartbeat(self) -> None:
        """Note a heartbeat from a ground station (data-link loss failsafe)."""
        self.last_gcs_heartbeat_s = self.now_s
        if self._link_lost:
            self._link_lost = False
            self._say(6, "Data link regained")

    # ------------------------------------------------------------------ mode entries
    def _enter_hold(self) -> None:
        self.mode = FlightMode.HOLD
        p = self.dyn.position_ned_m
        v = self.dyn.velocity_ned_m_s
        a = max(self.params["MPC_ACC_HOR"], 0.5)
        brake = v * float(np.linalg.norm(v[0:2])) / (2 * a)
        self._hold_ned_m = (float(p[0] + brake[0]), float(p[1] + brake[1]), float(p[2]))
        self._hold_yaw = None

    def _start_takeoff(self, altitude_amsl_m: float | None) -> None:
        p = self.dyn.position_ned_m
        home_alt = self.home.altitude_amsl_m
        if altitude_amsl_m is None or not math.isfinite(altitude_amsl_m):
            altitude_amsl_m = home_alt + self.params["MIS_TAKEOFF_ALT"]
        down = self.origin.altitude_amsl_m - altitude_amsl_m
        self._takeoff_target_m = (float(p[0]), float(p[1]), min(down, float(p[2]) - 0.5))
        self._takeoff_started_s = None if self.landed else self.now_s - self.params["MPC_TKO_RAMP_T"]
        self._say(6, f"Takeoff to {altitude_amsl_m - home_alt:.1f} m above home")

    def _start_mission_flight(self) -> None:
        """Mission engaged while armed: take off first if on the ground (PX4 inserts a takeoff)."""
        self._item = _ItemProgress()
        self._mission_takeoff_pending = self.landed
        if self.landed:
            first = self.mission[self.current_seq] if self.current_seq < len(self.mission) else None
            if first is not None and first.command == MavCmd.NAV_TAKEOFF:
                self._mission_takeoff_pending = False  # the item itself takes off
            else:
                # PX4 inserts a takeoff to the first waypoint's altitude, at least MIS_TAKEOFF_ALT
                alt = self.home.altitude_amsl_m + self.params["MIS_TAKEOFF_ALT"]
                nxt = next((it for it in self.mission[self.current_seq :] if it.is_position_item), None)
                if nxt is not None:
                    alt = max(alt, self.origin.altitude_amsl_m - self.item_ned_m(nxt)[2])
                self._start_takeoff(alt)
        self.events.append(CurrentChanged(self.current_seq))

    def _restart_mission(self) -> None:
        self.current_seq = 0
        self.last_reached_seq = -1
        self.mission_finished = False
        self._jump_counts.clear()
        self._item = _ItemProgress()

    def _enter_rtl(self) -> None:
        self.mode = FlightMode.RTL
        p = self.dyn.position_ned_m
        home_n, home_e, home_d = self.home_ned_m()
        destinations = [(home_n, home_e, home_d), *self.rally_ned_m]
        dest = min(destinations, key=lambda d: math.hypot(d[0] - p[0], d[1] - p[1]))
        return_alt = self.params["RTL_RETURN_ALT"]
        climb_down = min(float(p[2]), home_d - return_alt)
        self._rtl = _Rtl(phase="climb", target_ned_m=dest, return_alt_m=return_alt)
        self._rtl_climb_down = climb_down
        self._say(
            6,
            f"RTL: start return at {self.origin.altitude_amsl_m - climb_down:.0f} m "
            f"({home_d - climb_down:.0f} m above destination)",
        )

    def _enter_land(self) -> None:
        self.mode = FlightMode.LAND
        p = self.dyn.position_ned_m
        self._land_xy = (float(p[0]), float(p[1]))
        if self.armed and not self.landed:
            self._say(6, "Landing at current position")

    # ------------------------------------------------------------------ step
    def step(self, now_s: float, dt_s: float) -> Setpoint | None:
        """Advance the navigator to *now_s* and return the setpoint for the position controller."""
        self.now_s = now_s
        self._tick_s = dt_s
        self.dyn.set_limits(self.limits())
        self._check_failsafes()
        if not self.armed:
            self._landed_since_s = None
            return None
        self._auto_disarm()
        if not self.armed:
            return None
        self._align_heading()
        mode = self.mode
        if mode is FlightMode.TAKEOFF:
            return self._step_takeoff()
        if mode is FlightMode.MISSION:
            return self._step_mission()
        if mode is FlightMode.RTL:
            return self._step_rtl()
        if mode is FlightMode.LAND:
            return self._step_land()
        # HOLD, POSCTL, MANUAL...: hold position (no RC to follow)
        if self.landed and self.mode is not FlightMode.TAKEOFF:
            return Setpoint((float(self.dyn.position_ned_m[0]), float(self.dyn.position_ned_m[1]), 0.5))
        return Setpoint(self._hold_ned_m, yaw_rad=self._hold_yaw)

    def _auto_disarm(self) -> None:
        if self.landed:
            if self._landed_since_s is None:
                self._landed_since_s = self.now_s
            in_landing = self.mode in (FlightMode.LAND, FlightMode.RTL) or (
                self.mode is FlightMode.MISSION and self.mission_finished
            )
            waited = self.now_s - self._landed_since_s
            took_off = self._armed_since_s < self._landed_since_s - 0.5
            delay = self.params["COM_DISARM_LAND"]
            if (in_landing or took_off) and delay > 0 and waited >= delay:
                self._disarm("Disarmed by auto preflight disarming" if not took_off else "Landing detected")
            elif not took_off and not self._climbing_requested() and waited >= 10.0:
                self._disarm("Disarmed by auto preflight disarming")
        else:
            self._landed_since_s = None

    def _climbing_requested(self) -> bool:
        return self.mode in (FlightMode.TAKEOFF, FlightMode.MISSION) and (
            self._takeoff_target_m is not None or self.mode is FlightMode.MISSION
        )

    def _step_takeoff(self) -> Setpoint:
        if self._takeoff_target_m is None:
            self._start_takeoff(self._takeoff_alt_request)
            self._takeoff_alt_request = None
        target = self._takeoff_target_m
        assert target is not None  # set just above; narrows the type for mypy
        if abs(float(self.dyn.position_ned_m[2]) - target[2]) < self.params["NAV_MC_ALT_RAD"]:
            self._takeoff_target_m = None
            self._enter_hold()
            self._hold_ned_m = target
            self._say(6, "Takeoff completed")
        return self._takeoff_setpoint(target)

    def _takeoff_setpoint(self, target: tuple[float, float, float], **kw: Any) -> Setpoint:
        """PX4's take-off climb (FlightTaskAuto ``_updateTrajConstraints``): below MPC_LAND_ALT1 above home
        at most MPC_TKO_SPEED with at most MPC_TKO_SPEED / MPC_TKO_RAMP_T of acceleration, the reference's
        height kept on the vehicle's; above it the auto climb limits. While the vehicle leaves the ground
        TakeoffHandling ramps the climb limit over MPC_TKO_RAMP_T from the speed that asks for zero thrust
        (-g / MPC_Z_VEL_P_ACC) to MPC_Z_VEL_MAX_UP: it lifts off about where the limit crosses zero."""
        p = self.params
        _, _, home_d = self.home_ned_m()
        height = home_d - float(self.dyn.position_ned_m[2])
        low = height < p["MPC_LAND_ALT1"]
        speed = p["MPC_TKO_SPEED"] if low else self.dyn.limits.speed_up_m_s
        ramp = p["MPC_TKO_RAMP_T"]
        acc = min(p["MPC_ACC_UP_MAX"], p["MPC_TKO_SPEED"] / ramp) if low and ramp > 0.0 else None
        if self._takeoff_started_s is None:
            self._takeoff_started_s = self.now_s
        if ramp > 0.0:
            start = -GRAVITY_M_S2 / max(p["MPC_Z_VEL_P_ACC"], 0.01)
            progress = max(self.now_s - self._takeoff_started_s, 0.0) / ramp
            top = p["MPC_Z_VEL_MAX_UP"]
            speed = min(speed, max(start + (top - start) * progress, 0.0))
        return Setpoint(target, speed_up_m_s=speed, acc_up_m_s2=acc, z_at_vehicle=low, **kw)

    def _land_setpoint(self, north_m: float, east_m: float, *, settled: bool = False) -> Setpoint:
        """Descend at MPC_Z_V_AUTO_DN above MPC_LAND_ALT1, MPC_LAND_SPEED below MPC_LAND_ALT2 and, with a
        distance sensor, MPC_LAND_CRWL below MPC_LAND_ALT3 (FlightTaskAuto::_prepareLandSetpoints)."""
        _, _, home_d = self.home_ned_m()
        height = home_d - float(self.dyn.position_ned_m[2])
        p = self.params
        fast, slow = self.dyn.limits.speed_down_m_s, p["MPC_LAND_SPEED"]
        alt1, alt2 = p["MPC_LAND_ALT1"], p["MPC_LAND_ALT2"]
        if height <= alt2:
            speed = slow
        elif height >= alt1:
            speed = fast
        else:
            speed = slow + (fast - slow) * (height - alt2) / max(alt1 - alt2, 1e-3)
        if self.distance_sensor and height <= p["MPC_LAND_ALT3"]:
            speed = min(p["MPC_LAND_CRWL"], fast)
        return Setpoint((north_m, east_m, home_d + 50.0), speed_down_m_s=speed, settled_estimate=settled)

    def _step_land(self) -> Setpoint:
        if self._land_xy is None:
            self._enter_land()
        assert self._land_xy is not None
        return self._land_setpoint(*self._land_xy)

    def _step_rtl(self) -> Setpoint:
        r = self._rtl
        p = self.dyn.position_ned_m
        dn, de, dd = r.target_ned_m
        climb_down = self._rtl_climb_down
        if r.phase == "climb":
            if float(p[2]) - climb_down < self.params["NAV_MC_ALT_RAD"]:
                r.phase = "return"
            return Setpoint((float(p[0]), float(p[1]), climb_down), yaw_rad=self._yaw_to(dn, de))
        if r.phase == "return":
            if math.hypot(dn - p[0], de - p[1]) < self.params["NAV_ACC_RAD"]:
                r.phase = "descend"
                self._say(6, "RTL: descend")
            return Setpoint((dn, de, climb_down), yaw_rad=self._yaw_to(dn, de))
        descend_down = max(climb_down, dd - self.params["RTL_DESCEND_ALT"])
        if r.phase == "descend":
            if abs(float(p[2]) - descend_down) < self.params["NAV_MC_ALT_RAD"]:
                r.phase = "loiter"
                r.loiter_until_s = self.now_s + max(self.params["RTL_LAND_DELAY"], 0.0)
            return Setpoint((dn, de, descend_down))
        if r.phase == "loiter":
            if self.params["RTL_LAND_DELAY"] >= 0 and self.now_s >= r.loiter_until_s:
                r.phase = "land"
                self._say(6, "RTL: land at destination")
            return Setpoint((dn, de, descend_down))
        return self._land_setpoint(dn, de)

    def _yaw_to(self, north_m: float, east_m: float) -> float | None:
        p = self.dyn.position_ned_m
        if math.hypot(north_m - p[0], east_m - p[1]) < 3.0:
            return None
        return math.atan2(east_m - p[1], north_m - p[0])

    # ------------------------------------------------------------------ mission
    def _step_mission(self) -> Setpoint:
        if self._mission_takeoff_pending:
            target = self._takeoff_target_m
            if target is None:
                self._start_takeoff(None)
                target = self._takeoff_target_m
            assert target is not None
            if abs(float(self.dyn.position_ned_m[2]) - target[2]) < self.params["NAV_MC_ALT_RAD"]:
                self._mission_takeoff_pending = False
                self._takeoff_target_m = None
            return self._takeoff_setpoint(target)
        # execute items that complete at once (DO items) within this tick, bounded
        for _ in range(len(self.mission) + 1):
            if self.mission_finished or self.current_seq >= len(self.mission):
                return (
                    Setpoint(self._hold_ned_m, yaw_rad=self._hold_yaw)
                    if not self.landed or not self.armed
                    else self._land_setpoint(
                        float(self.dyn.position_ned_m[0]), float(self.dyn.position_ned_m[1])
                    )
                )
            item = self.mission[self.current_seq]
            sp = self._execute(item)
            if sp is not None:
                return sp
        return Setpoint(self._hold_ned_m)

    def _advance(self, item: MissionItem) -> None:
        """Report *item* reached and move to the next one (or finish)."""
        self.last_reached_seq = item.seq
        self.events.append(ItemReached(item.seq))
        self._item = _ItemProgress()
        if self.current_seq + 1 >= len(self.mission):
            self.mission_finished = True
            self.events.append(MissionFinished(item.seq))
            if item.command not in (MavCmd.NAV_LAND, MavCmd.NAV_RETURN_TO_LAUNCH):
                self._enter_hold_keep_mode()
            self._say(6, "Mission finished" + (", landed" if self.landed else ", loitering"))
            return
        self.current_seq += 1
        self.events.append(CurrentChanged(self.current_seq))

    def _enter_hold_keep_mode(self) -> None:
        p = self.dyn.position_ned_m
        self._hold_ned_m = (float(p[0]), float(p[1]), float(p[2]))
        self._hold_yaw = None

    def _execute(self, item: MissionItem) -> Setpoint | None:
        """Run one item; returns a setpoint while it takes time, ``None`` after completing it at once."""
        c = item.command
        st = self._item
        if c in (MavCmd.NAV_WAYPOINT, MavCmd.NAV_LOITER_TIME, MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_TAKEOFF):
            return self._execute_position(item)
        if c == MavCmd.NAV_LAND:
            if st.target_ned_m is None:
                n, e, _ = (
                    self.item_ned_m(item) if item.frame != FRAME.MISSION else (*self.dyn.position_ned_m,)
                )
                st.target_ned_m = (float(n), float(e), float(self.dyn.position_ned_m[2]))
                here = self.dyn.position_ned_m
                st.settled = (math.hypot(float(n) - here[0], float(e) - here[1]) < self.params["NAV_ACC_RAD"]
                              and float(np.linalg.norm(self.dyn.velocity_ned_m_s)) < 0.1)
            tn, te, td = st.target_ned_m
            p = self.dyn.position_ned_m
            if st.phase == "fly":
                if math.hypot(tn - p[0], te - p[1]) < self.params["NAV_ACC_RAD"]:
                    st.phase = "descend"
                return Setpoint((tn, te, td), yaw_rad=self._yaw_to(tn, te))
            if self.landed:
                self._advance(item)
                return self._land_setpoint(tn, te, settled=st.settled)
            return self._land_setpoint(tn, te, settled=st.settled)
        if c == MavCmd.NAV_RETURN_TO_LAUNCH:
            self._advance(item)
            self._enter_rtl()
            return self._step_rtl()
        if c == MavCmd.NAV_DELAY:
            if st.phase == "fly":
                st.phase = "hold"
                # the delay starts in the navigator cycle the item before it completed in
                st.hold_until_s = self._hold_end(item.param1)
                if self._previous_target_ned_m is None:
                    self._enter_hold_keep_mode()
                # else: keep holding the waypoint just reached, with its heading (PX4 leaves the
                # position setpoint where it was during a delay)
            if self.now_s >= st.hold_until_s - 1e-6:
                self._advance(item)
                return None
            return Setpoint(self._hold_ned_m, yaw_rad=self._hold_yaw)
        if c == MavCmd.DO_JUMP:
            target, repeat = int(item.param1), int(item.param2)
            done = self._jump_counts.get(item.seq, 0)
            if repeat < 0 or done < repeat:
                self._jump_counts[item.seq] = done + 1
                self.current_seq = target
                self._item = _ItemProgress()
                self.events.append(CurrentChanged(target))
                return None
            self._advance(item)
            return None
        self._execute_do(item)
        self._advance(item)
        return None

    def _execute_do(self, item: MissionItem) -> None:
        c = item.command
        if c == MavCmd.DO_CHANGE_SPEED:
            if item.param2 > 0:
                self.change_speed(item.param2)
        elif c == MavCmd.DO_MOUNT_CONTROL:
            self.gimbal(item.param1, item.param3)
        elif c == MavCmd.DO_GIMBAL_MANAGER_PITCHYAW:
            self.gimbal(item.param1, item.param2)
        elif c == MavCmd.IMAGE_START_CAPTURE:
            self.events.append(CameraAction("image_start", interval_s=item.param2, count=int(item.param3),
                                            camera_id=camera_id(item.param1)))
        elif c == MavCmd.IMAGE_STOP_CAPTURE:
            self.events.append(CameraAction("image_stop", camera_id=camera_id(item.param1)))
        elif c == MavCmd.VIDEO_START_CAPTURE:
            self.events.append(CameraAction("video_start"))
        elif c == MavCmd.VIDEO_STOP_CAPTURE:
            self.events.append(CameraAction("video_stop"))
        elif c == MavCmd.DO_DIGICAM_CONTROL:
            self.events.append(CameraAction("image_start", interval_s=0.0, count=1))
        elif c == MavCmd.DO_SET_CAM_TRIGG_DIST:
            self.events.append(CameraAction("trigger_distance", distance_m=max(item.param1, 0.0)))
        # other accepted DO items (ROI, camera mode/zoom/focus, mount configure) have no effect here

    def _execute_position(self, item: MissionItem) -> Setpoint | None:
        st = self._item
        p = self.dyn.position_ned_m
        if st.target_ned_m is None:
            st.started_s = self.now_s
            st.target_ned_m = self.item_ned_m(item)
            if item.command == MavCmd.NAV_TAKEOFF:
                st.target_ned_m = (float(p[0]), float(p[1]), st.target_ned_m[2])
            yaw = item.param4
            # loiters keep their heading, and so does the take-off: PX4 gives its setpoint no yaw
            # (MissionBlock::mission_item_to_position_setpoint) and, straight above, FlightTaskAuto locks
            # the current heading; the first waypoint's yaw comes with that waypoint
            if item.command in (MavCmd.NAV_LOITER_UNLIM, MavCmd.NAV_LOITER_TIME, MavCmd.NAV_TAKEOFF):
                yaw = float("nan")
            st.yaw_rad = math.radians(yaw) if math.isfinite(yaw) else None
        tn, te, td = st.target_ned_m
        if st.phase == "fly":
            radius = self.params["NAV_ACC_RAD"]
            if item.command == MavCmd.NAV_WAYPOINT and math.isfinite(item.param2) and item.param2 > 0:
                radius = item.param2
            horizontal = math.hypot(tn - p[0], te - p[1])
            vertical = abs(td - self.dyn.estimated_down_m())  # on the estimate, as PX4 decides it
            yaw_sp = self._yaw_to(tn, te) if st.yaw_rad is None else st.yaw_rad
            if self._yaw_override is not None and st.yaw_rad is None:
                yaw_sp = self._yaw_override
            if (horizontal <= radius and vertical <= self.params["NAV_MC_ALT_RAD"]
                    and (self._passes_through(item) or self._on_navigator_cycle(st))):
                st.phase = "yaw" if st.yaw_rad is not None and not self._yaw_accepted(st.yaw_rad) else "hold"
                st.hold_until_s = self._hold_end(item.param1 if item.command != MavCmd.NAV_TAKEOFF else 0.0)
                self._hold_ned_m = (tn, te, td)
                self._hold_yaw = st.yaw_rad
                self._previous_target_ned_m = (tn, te, td)
                if st.phase == "hold" and self._passes_through(item) and self.now_s >= st.hold_until_s - 1e-6:
                    self._advance(item)  # PX4 switches to the next waypoint on entering the radius
                    return Setpoint((tn, te, td), yaw_rad=yaw_sp, previous_ned_m=self._previous_target_ned_m,
                                    next_ned_m=self._next_target_ned_m())
            else:
                if item.command == MavCmd.NAV_TAKEOFF:
                    return self._takeoff_setpoint((tn, te, td), yaw_rad=yaw_sp)
                nxt = self._next_target_ned_m() if self._passes_through(item) else None
                return Setpoint((tn, te, td), yaw_rad=yaw_sp, previous_ned_m=self._previous_target_ned_m,
                                next_ned_m=nxt)
        if st.phase == "yaw":
            assert st.yaw_rad is not None
            if self._yaw_accepted(st.yaw_rad):
                st.phase = "hold"  # the hold was timed from reaching the position (mission_block.cpp)
            return Setpoint((tn, te, td), yaw_rad=st.yaw_rad)
        if st.phase == "hold":
            if item.command == MavCmd.NAV_LOITER_UNLIM:
                return Setpoint((tn, te, td), yaw_rad=st.yaw_rad)
            if self.now_s >= st.hold_until_s - 1e-6:
                self._advance(item)
                return None  # PX4 takes up the next item in the same navigator cycle
            return Setpoint((tn, te, td), yaw_rad=st.yaw_rad)
        return Setpoint((tn, te, td))

    def _on_navigator_cycle(self, st: _ItemProgress) -> bool:
        """Whether PX4's navigator runs in this tick (the tick nearest each of its cycles, which fall every
        NAVIGATOR_PERIOD_S from the cycle that took the item up): it sees a waypoint where it stops reached
        only then, up to a cycle after its estimate entered. (A waypoint flown through is switched on the
        first tick inside, as the predictor does.)"""
        half = self._tick_s / 2.0
        since = self.now_s - st.started_s
        return (math.floor((since + half) / NAVIGATOR_PERIOD_S + 1e-9)
                > math.floor((since - half) / NAVIGATOR_PERIOD_S + 1e-9)) or since < half

    def _hold_end(self, hold_s: float) -> float:
        """When a timed item of ``hold_s`` started now ends: as long as PX4 holds it
        (:func:`shared.px4_math.held_s`), on the nearest tick."""
        return self.now_s + held_s(hold_s, self._tick_s)

    def _align_heading(self) -> None:
        """EKF2's in-flight heading alignment: on the ground and below MAG_ALIGN_HEIGHT_M its heading is
        not good for control; once the vehicle is that high (checkHaglYawResetReq) the magnetometer resets
        the yaw, and the heading is good for control MAG_ALIGN_SETTLE_S later (isYawFinalAlignComplete)."""
        if self.landed:
            self._heading_good_s = math.inf
        elif math.isinf(self._heading_good_s):
            _, _, home_d = self.home_ned_m()
            if home_d - float(self.dyn.position_ned_m[2]) > MAG_ALIGN_HEIGHT_M:
                self._heading_good_s = self.now_s + MAG_ALIGN_SETTLE_S

    def _yaw_accepted(self, yaw_rad: float) -> bool:
        """Within MIS_YAW_ERR of ``yaw_rad``, or any heading while the estimator's is not good for control
        (MissionBlock::is_mission_item_reached_or_completed asks heading_good_for_control first): the
        waypoints just after a take-off do not wait for their yaw before EKF2's in-flight alignment."""
        if self.now_s < self._heading_good_s:
            return True
        err = abs((yaw_rad - self.dyn.yaw_rad + math.pi) % (2 * math.pi) - math.pi)
        return err <= math.radians(self.params["MIS_YAW_ERR"])

    def _passes_through(self, item: MissionItem) -> bool:
        """Whether PX4 gives the navigator's next waypoint to the trajectory while flying *item*: a plain
        waypoint without hold time whose next position item is a waypoint too (otherwise it stops)."""
        if item.command != MavCmd.NAV_WAYPOINT or item.param1 > 0.0:
            return False
        nxt = self._next_position_item()
        return nxt is not None and nxt.command == MavCmd.NAV_WAYPOINT

    def _next_position_item(self) -> MissionItem | None:
        for it in self.mission[self.current_seq + 1 :]:
            if it.command in (MavCmd.DO_JUMP, MavCmd.NAV_DELAY):
                return None  # a delay stops the vehicle at the waypoint before it
            if it.is_position_item:
                return it
        return None

    def _next_target_ned_m(self) -> tuple[float, float, float] | None:
        nxt = self._next_position_item()
        return None if nxt is None else self.item_ned_m(nxt)

    # ------------------------------------------------------------------ failsafes
    def _check_failsafes(self) -> None:
        p = self.params
        in_air = self.armed and not self.landed
        # data-link loss
        if (
            in_air
            and p["NAV_DLL_ACT"] > 0
            and self.last_gcs_heartbeat_s is not None
            and not self._link_lost
            and self.now_s - self.last_gcs_heartbeat_s > p["COM_DL_LOSS_T"]
        ):
            self._link_lost = True
            self._say(2, "Connection to ground station lost")
            action = int(p["NAV_DLL_ACT"])
            if action == 1:
                self._enter_hold()
            elif action == 2:
                self._enter_rtl()
            elif action == 3:
                self._enter_land()
        # battery
        remaining = self.dyn.battery_remaining
        stage = 0
        if remaining < p["BAT_LOW_THR"]:
            stage = 1
        if remaining < p["BAT_CRIT_THR"]:
            stage = 2
        if remaining < p["BAT_EMERGEN_THR"]:
            stage = 3
        if stage > self._battery_stage:
            self._battery_stage = stage
            names = {1: "Low battery level", 2: "Critical battery level", 3: "Emergency battery level"}
            self._say(1 if stage > 1 else 4, f"{names[stage]}! Return or land")
            action = int(p["COM_LOW_BAT_ACT"])
            if in_air:
                if action == 3 and stage == 2 and self.mode is not FlightMode.RTL:
                    self._enter_rtl()
                elif (action == 3 and stage == 3) or (action == 2 and stage >= 2):
                    self._enter_land()
        # geofence
        if in_air and self.mode is not FlightMode.LAND:
            pos = self.dyn.position_ned_m
            hn, he, hd = self.home_ned_m()
            breach = self.fence_violated(float(pos[0]), float(pos[1]))
            if p["GF_MAX_HOR_DIST"] > 0 and math.hypot(pos[0] - hn, pos[1] - he) > p["GF_MAX_HOR_DIST"]:
                breach = True
            if p["GF_MAX_VER_DIST"] > 0 and hd - pos[2] > p["GF_MAX_VER_DIST"]:
                breach = True
            if breach and not self._fence_breached:
                self._fence_breached = True
                self._say(2, "Geofence breached")
                action = int(p["GF_ACTION"])
                if action == 2:
                    self._enter_hold()
                elif action == 3 and self.mode is not FlightMode.RTL:
                    self._enter_rtl()
                elif action == 5:
                    self._enter_land()
            elif not breach:
                self._fence_breached = False
