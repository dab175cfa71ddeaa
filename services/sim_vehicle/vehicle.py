"""The simulated PX4 vehicle: configuration, the socket-free core that ties the parts together, and
``run_vehicle``.

:class:`SimVehicle` takes decoded MAVLink messages per link and returns the messages to send (as
``Outgoing``); :func:`run_vehicle` is the entry point the service adapter calls: it opens the UDP links
(:mod:`services.sim_vehicle.mavlink_link`), paces simulated time and reports :class:`VehicleState`
snapshots until ``stop`` is set.

Links follow PX4 SITL: link 0 "GCS" sends to ``host:14550`` from local port ``18570+N``; link 1 "API"
sends to ``host:14540+N`` from local port ``14580+N``. Component 1 is the autopilot, component 100
the camera.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from pymavlink.dialects.v20 import common as mavlink

from services.sim_vehicle.clock import SimClock
from services.sim_vehicle.commands import (
    AUTOPILOT_COMPONENT_ID,
    CAMERA_COMPONENT_ID,
    CommandHandler,
    MessageRequest,
)
from services.sim_vehicle.dynamics import (
    Airframe,
    Dynamics,
    WindModel,
    rotation_to_euler,
    rotation_to_quaternion,
)
from services.sim_vehicle.geo import ned_to_geodetic
from services.sim_vehicle.mission_items import MISSION_TYPE, MissionItem
from services.sim_vehicle.mission_protocol import MissionProtocol, mission_crc32
from services.sim_vehicle.navigator import (
    CameraAction,
    CurrentChanged,
    FlightMode,
    GimbalAction,
    Home,
    ItemReached,
    MissionFinished,
    Navigator,
    StatusText,
)
from services.sim_vehicle.params import ParamTable, decode_value, encode_value
from services.sim_vehicle.telemetry import GCS_RATES_HZ, MSG_ID, ONBOARD_RATES_HZ, StreamScheduler
from shared.mavlink import camera_messages
from shared.mavlink.camera import Camera, CameraPose
from shared.mavlink.parameters import param_id

__all__ = ["Outgoing", "SimVehicle", "SimVehicleConfig", "VehicleState", "run_vehicle"]

log = logging.getLogger(__name__)

GCS_LINK = 0
API_LINK = 1
PX4_VERSION = (1 << 24) | (16 << 16) | (0 << 8) | 255  # v1.16.0, FIRMWARE_VERSION_TYPE_OFFICIAL
HOME_READY_S = 1.0  # simulated seconds until GPS fix and home (EKF settling)
_CAPABILITIES = (
    mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
    | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
    | mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
    | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
)
_UINT16_MAX = 65535


class SimVehicleConfig(BaseModel):
    """Settings of one simulated vehicle (PX4 SITL defaults; instance N gets system id N+1, ports +N)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    instance: int = Field(0, ge=0, le=200)
    system_id: int | None = Field(None, ge=1, le=254, description="default instance + 1")
    home_latitude_deg: float = Field(47.397742, ge=-90, le=90)
    home_longitude_deg: float = Field(8.545594, ge=-180, le=180)
    home_altitude_amsl_m: float = 488.0
    host: str = "127.0.0.1"
    gcs_port: int | None = Field(14550, ge=1, le=65535, description="None disables the GCS link")
    api_port: int | None = Field(None, ge=1, le=65535, description="default 14540 + instance")
    gcs_local_port: int | None = Field(None, ge=0, le=65535, description="default 18570 + instance")
    api_local_port: int | None = Field(None, ge=0, le=65535, description="default 14580 + instance")
    enable_api_link: bool = True
    speed_factor: float = Field(1.0, ge=0.0, description="simulated s per wall s; 0 = as fast as possible")
    physics_rate_hz: float = Field(50.0, gt=0.0, le=1000.0)
    seed: int = 0
    wind_north_m_s: float = 0.0
    wind_east_m_s: float = 0.0
    gust_std_m_s: float = Field(0.0, ge=0.0)
    gust_time_constant_s: float = Field(2.0, gt=0.0)
    params: dict[str, float] = Field(default_factory=dict, description="PX4 parameter overrides")
    state_rate_hz: float = Field(4.0, gt=0.0, description="on_state calls per simulated second")
    battery_capacity_wh: float = Field(80.0, gt=0.0)
    mass_kg: float = Field(1.5, gt=0.0, description="airframe mass (the thrust is normalised to it)")
    drag_linear_n_s_m: float = Field(0.10, ge=0.0, description="drag per m/s of air-relative speed")
    drag_quadratic_n_s2_m2: float = Field(0.06, ge=0.0, description="drag per (m/s)^2")
    drag_vertical_n_s_m: float | None = Field(None, ge=0.0,
                                              description="vertical linear drag (None: drag_linear)")
    attitude_time_constant_s: float = Field(0.10, gt=0.0, description="first-order lag of the tilt")
    motor_time_constant_s: float = Field(0.04, gt=0.0, description="first-order lag of the thrust")
    hover_power_w: float = Field(180.0, gt=0.0)
    estimate_scatter_xy_m: float = Field(0.0, ge=0.0, description="SD per axis of the autopilot's horizontal "
                                         "estimate about its trajectory, which slows the trajectory (PX4's "
                                         "time stretch)")
    estimate_scatter_settled_xy_m: float = Field(0.0, ge=0.0, description="the same on a landing straight "
                                                 "down from a settled hover")
    estimate_scatter_z_m: float = Field(0.0, ge=0.0, description="SD of the autopilot's height estimate "
                                        "about the vehicle, on which it decides that a waypoint is reached")
    distance_sensor: bool = Field(False, description="a downward distance sensor measures the height above "
                                  "ground: PX4 lands its last MPC_LAND_ALT3 at MPC_LAND_CRWL")
    mission_check_failures: int = Field(0, ge=0, description="the next N mission checks fail as PX4's do "
                                        "when its dataman times out under load (fault injection)")

    @model_validator(mode="after")
    def _check(self) -> SimVehicleConfig:
        for name in self.params:
            if ParamTable().spec(name) is None:
                raise ValueError(f"unknown PX4 parameter {name!r}")
        return self

    @property
    def resolved_system_id(self) -> int:
        return self.system_id if self.system_id is not None else self.instance + 1

    @property
    def resolved_api_port(self) -> int:
        return self.api_port if self.api_port is not None else 14540 + self.instance

    @property
    def resolved_gcs_local_port(self) -> int:
        return self.gcs_local_port if self.gcs_local_port is not None else 18570 + self.instance

    @property
    def resolved_api_local_port(self) -> int:
        return self.api_local_port if self.api_local_port is not None else 14580 + self.instance


class VehicleState(BaseModel):
    """A snapshot for the bus: mode, arming, position (WGS-84, AMSL and above home), mission, battery."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    system_id: int
    time_s: float = Field(description="simulated seconds since boot")
    mode: str
    armed: bool
    landed: bool
    latitude_deg: float
    longitude_deg: float
    altitude_amsl_m: float
    relative_altitude_m: float = Field(description="above home")
    velocity_ned_m_s: tuple[float, float, float]
    yaw_deg: float
    mission_current_seq: int
    mission_count: int
    mission_finished: bool
    battery_remaining: float = Field(description="fraction 0..1")
    gimbal_pitch_deg: float
    images_captured: int


@dataclass(frozen=True, slots=True)
class Outgoing:
    """A message to send: on ``link`` (None = every link) from component ``component_id``."""

    link: int | None
    component_id: int
    message: Any


class SimVehicle:
    """The vehicle without sockets: messages in, messages out, one :meth:`step` per tick.

    Parameters
    ----------
    config
        The vehicle's settings.
    links
        How many links it serves (stream rates: link 0 GCS "normal", others "onboard").
    """

    def __init__(self, config: SimVehicleConfig, links: int = 2) -> None:
        self.config = config
        self.system_id = config.resolved_system_id
        self.clock = SimClock(1.0 / config.physics_rate_hz, config.speed_factor)
        rng = np.random.default_rng(config.seed)
        wind = WindModel(
            (config.wind_north_m_s, config.wind_east_m_s, 0.0),
            config.gust_std_m_s,
            config.gust_time_constant_s,
            rng,
        )
        self.dynamics = Dynamics(
            rng,
            airframe=Airframe(
                mass_kg=config.mass_kg, drag_linear_n_s_m=config.drag_linear_n_s_m,
                drag_quadratic_n_s2_m2=config.drag_quadratic_n_s2_m2,
                drag_vertical_n_s_m=config.drag_vertical_n_s_m,
                attitude_time_constant_s=config.attitude_time_constant_s,
                motor_time_constant_s=config.motor_time_constant_s,
                battery_capacity_wh=config.battery_capacity_wh,
                hover_power_w=config.hover_power_w, estimate_scatter_xy_m=config.estimate_scatter_xy_m,
                estimate_scatter_settled_xy_m=config.estimate_scatter_settled_xy_m,
                estimate_scatter_z_m=config.estimate_scatter_z_m,
            ),
            wind=wind,
        )
        self.params = ParamTable({"MAV_SYS_ID": self.system_id, **config.params})
        home = Home(config.home_latitude_deg, config.home_longitude_deg, config.home_altitude_amsl_m)
        self.nav = Navigator(self.dynamics, self.params, home, distance_sensor=config.distance_sensor)
        self.nav.failing_checks = config.mission_check_failures
        self.camera = Camera()
        self.commands = CommandHandler(self.nav, self.camera, lambda: self.clock.now_s)
        self.mission = MissionProtocol(
            self.system_id,
            AUTOPILOT_COMPONENT_ID,
            self.store,
            self.nav.set_current,
            lambda: self.nav.current_seq,
        )
        self.streams = [StreamScheduler(GCS_RATES_HZ if i == 0 else ONBOARD_RATES_HZ) for i in range(links)]
        self._camera_streams = [StreamScheduler({MSG_ID.HEARTBEAT: 1.0}) for _ in range(links)]
        self._outbox: list[Outgoing] = []
        self._next_sense_s = 0.0
        self._sensor = self.dynamics.sense(0.0)
        self.bad_messages = 0
        self._mission_link: int | None = None

    # ------------------------------------------------------------------ inputs
    def store(self, mission_type: int, items: list[MissionItem]) -> None:
        """Take a completed upload of ``mission_type`` (mission, fence or rally) as the vehicle's own."""
        if mission_type == MISSION_TYPE.MISSION:
            self.nav.set_mission(items, mission_crc32(items))
        elif mission_type == MISSION_TYPE.FENCE:
            self.nav.set_fence(items)
        elif mission_type == MISSION_TYPE.RALLY:
            self.nav.set_rally(items)

    def handle(self, link: int, msg: Any, wall_s: float) -> None:
        """Process one decoded message received on *link*; replies go to the outbox."""
        try:
            self._handle(link, msg, wall_s)
        except (ValueError, TypeError, AttributeError, IndexError, KeyError, OverflowError) as exc:
            # a message that decodes but carries nonsense must never stop the vehicle
            self.bad_messages += 1
            log.warning("vehicle %d ignored %s: %s", self.system_id, msg.get_type(), exc)

    def _handle(self, link: int, msg: Any, wall_s: float) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            self.bad_messages += 1
            return
        if kind == "HEARTBEAT":
            if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
                self.nav.gcs_heartbeat()
            return
        target = getattr(msg, "target_system", None)
        if target is not None and target not in (0, self.system_id):
            return
        if kind.startswith("MISSION_"):
            self._mission_link = link
            for reply in self.mission.handle(msg, wall_s):
                self._outbox.append(Outgoing(link, AUTOPILOT_COMPONENT_ID, reply))
            self._flush_mission_texts(link)
            return
        if kind in ("COMMAND_LONG", "COMMAND_INT"):
            self._on_command(link, msg)
            return
        if kind == "PARAM_REQUEST_LIST":
            if msg.target_component in (0, AUTOPILOT_COMPONENT_ID):
                for i in range(len(self.params)):
                    self._send_param(link, i)
            return
        if kind == "PARAM_REQUEST_READ":
            if msg.target_component not in (0, AUTOPILOT_COMPONENT_ID):
                return
            name = param_id(msg.param_id) if msg.param_index < 0 else self.params.name_at(msg.param_index)
            if name is not None and self.params.spec(name) is not None:
                self._send_param(link, self.params.index_of(name))
            return
        if kind == "PARAM_SET":
            if msg.target_component not in (0, AUTOPILOT_COMPONENT_ID):
                return
            name = param_id(msg.param_id)
            spec = self.params.spec(name)
            if spec is None:
                self._text(link, 3, f"Parameter {name} not found")
                return
            if not self.params.set(name, decode_value(spec, float(msg.param_value))):
                self._text(link, 4, f"Parameter {name} out of range")
            self._send_param(None, self.params.index_of(name))
            return
        if kind == "SET_MODE":
            main = (msg.custom_mode >> 16) & 0xFF
            sub = (msg.custom_mode >> 24) & 0xFF
            mode = FlightMode.from_main_sub(main, sub)
            if mode is not None:
                self.nav.set_mode(mode)

    def _flush_mission_texts(self, link: int | None) -> None:
        for text in self.mission.status_texts:
            self._text(link, 4, text)
        self.mission.status_texts.clear()

    def _on_command(self, link: int, msg: Any) -> None:
        if msg.get_type() == "COMMAND_LONG":
            raw = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        else:
            raw = (msg.param1, msg.param2, msg.param3, msg.param4, float(msg.x), float(msg.y), msg.z)
        p1, p2, p3, p4, p5, p6, p7 = (float(p) for p in raw)
        params = (p1, p2, p3, p4, p5, p6, p7)
        outcome = self.commands.handle(msg.target_component, msg.command, params, self.streams[link])
        if outcome.result is None:
            return
        component = (
            CAMERA_COMPONENT_ID if msg.target_component == CAMERA_COMPONENT_ID else AUTOPILOT_COMPONENT_ID
        )
        ack = mavlink.MAVLink_command_ack_message(
            msg.command, outcome.result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        self._outbox.append(Outgoing(link, component, ack))
        for request in outcome.replies:
            self._reply(link, request)
        self._drain_nav_events()

    def _reply(self, link: int, request: MessageRequest) -> None:
        if request.msg_id == -1:  # GET_MESSAGE_INTERVAL
            mid = int(request.argument)
            msg = mavlink.MAVLink_message_interval_message(mid, self.streams[link].interval_us(mid))
            self._outbox.append(Outgoing(link, AUTOPILOT_COMPONENT_ID, msg))
            return
        built = (
            self._build(request.msg_id)
            if request.component_id == AUTOPILOT_COMPONENT_ID
            else (self._build_camera(request.msg_id, int(request.argument)))
        )
        if built is not None:
            self._outbox.append(Outgoing(link, request.component_id, built))

    def _send_param(self, link: int | None, index: int) -> None:
        name = self.params.name_at(index)
        if name is None:
            return
        spec = self.params.spec(name)
        assert spec is not None
        msg = mavlink.MAVLink_param_value_message(
            name.encode("ascii"),
            encode_value(spec, self.params[name]),
            spec.param_type,
            len(self.params),
            index,
        )
        self._outbox.append(Outgoing(link, AUTOPILOT_COMPONENT_ID, msg))

    def _text(self, link: int | None, severity: int, text: str) -> None:
        msg = mavlink.MAVLink_statustext_message(severity, text.encode("ascii", errors="replace")[:50], 0, 0)
        self._outbox.append(Outgoing(link, AUTOPILOT_COMPONENT_ID, msg))

    # ------------------------------------------------------------------ time
    def replies(self) -> list[Outgoing]:
        """Take the messages queued by :meth:`handle` (acks, mission requests, parameters) to send now.

        PX4 answers protocol messages from its MAVLink receiver thread at once, not at the next
        control step; a ground station's mission transfer runs at link speed because of it.
        """
        out, self._outbox = self._outbox, []
        return out

    def step(self, wall_s: float) -> list[Outgoing]:
        """Advance one physics tick; returns everything to send (replies, events, due telemetry)."""
        dt = self.clock.step_s
        now = self.clock.advance()
        if not self.nav.home_set and now >= HOME_READY_S:
            self.nav.home_set = True
            self._text(None, 6, "home set")
        setpoint = self.nav.step(now, dt)
        self.dynamics.step(setpoint, dt)
        if now >= self._next_sense_s:  # GPS and baro at 10 Hz
            self._sensor = self.dynamics.sense(0.1)
            self._next_sense_s = now + 0.1
        for reply in self.mission.tick(wall_s):
            self._outbox.append(Outgoing(self.mission_link, AUTOPILOT_COMPONENT_ID, reply))
        self._flush_mission_texts(None)
        self._drain_nav_events()
        self._camera_step(now)
        cache: dict[int, Any] = {}
        for link, sched in enumerate(self.streams):
            for mid in sched.due(now):
                if mid not in cache:
                    cache[mid] = self._build(mid)
                if cache[mid] is not None:
                    self._outbox.append(Outgoing(link, AUTOPILOT_COMPONENT_ID, cache[mid]))
        for link, sched in enumerate(self._camera_streams):
            if sched.due(now):
                self._outbox.append(Outgoing(link, CAMERA_COMPONENT_ID, camera_messages.heartbeat()))
        out, self._outbox = self._outbox, []
        return out

    @property
    def mission_link(self) -> int | None:
        """The link of the last mission exchange (retransmissions go there)."""
        return self._mission_link

    def _drain_nav_events(self) -> None:
        for ev in self.nav.events:
            if isinstance(ev, StatusText):
                self._text(None, ev.severity, ev.text)
            elif isinstance(ev, CurrentChanged):
                self._outbox.append(
                    Outgoing(None, AUTOPILOT_COMPONENT_ID, self.mission.mission_current_message())
                )
            elif isinstance(ev, ItemReached):
                msg = mavlink.MAVLink_mission_item_reached_message(ev.seq)
                self._outbox.append(Outgoing(None, AUTOPILOT_COMPONENT_ID, msg))
            elif isinstance(ev, CameraAction):
                now = self.clock.now_s
                if ev.kind == "image_start":
                    self.camera.start_images(now, ev.interval_s, ev.count, ev.camera_id)
                elif ev.kind == "image_stop":
                    self.camera.stop_images(ev.camera_id)
                elif ev.kind == "video_start":
                    self.camera.start_video(now)
                elif ev.kind == "video_stop":
                    self.camera.stop_video()
                elif ev.kind == "trigger_distance":
                    self.camera.set_trigger_distance(ev.distance_m)
            elif isinstance(ev, GimbalAction | MissionFinished):
                pass  # state is read from the navigator when building messages
        self.nav.events.clear()

    def _camera_step(self, now: float) -> None:
        cam = self.camera
        if not (cam.capturing or cam.trigger_distance_m > 0 or cam._pending_single):
            return
        lat, lon, alt = self.nav.position_geodetic()
        pos = self.dynamics.position_ned_m
        q = rotation_to_quaternion(self.dynamics.rotation())
        pose = CameraPose(lat, lon, alt, alt - self.nav.home.altitude_amsl_m, float(pos[0]), float(pos[1]), q)
        for capture in cam.step(now, pose):
            self._outbox.append(Outgoing(None, CAMERA_COMPONENT_ID, camera_messages.image_captured(capture)))

    # ------------------------------------------------------------------ messages
    def _estimate(self) -> tuple[float, float, float]:
        """Estimator position: truth plus a small slowly varying error (a fraction of the GPS error)."""
        s = self._sensor
        p = self.dynamics.position_ned_m
        n = float(p[0]) + 0.2 * (s.gps_position_ned_m[0] - float(p[0]))
        e = float(p[1]) + 0.2 * (s.gps_position_ned_m[1] - float(p[1]))
        return n, e, float(p[2])

    def heartbeat(self) -> Any:
        nav = self.nav
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if nav.armed:
            base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
        main = nav.mode.value[0]
        if main == 4:
            base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED | mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
            base |= mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        else:
            base |= mavlink.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
        status = mavlink.MAV_STATE_ACTIVE if nav.armed else mavlink.MAV_STATE_STANDBY
        return mavlink.MAVLink_heartbeat_message(
            mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, base, nav.mode.custom_mode, status, 3
        )

    def _build(self, mid: int) -> Any:
        """The autopilot's message *mid* now, or ``None`` if it has nothing to say (e.g. no home yet)."""
        clock, dyn, nav = self.clock, self.dynamics, self.nav
        t_ms = clock.time_boot_ms
        if mid == MSG_ID.HEARTBEAT:
            return self.heartbeat()
        if mid in (MSG_ID.GLOBAL_POSITION_INT, MSG_ID.LOCAL_POSITION_NED, MSG_ID.VFR_HUD):
            n, e, d = self._estimate()
            v = dyn.velocity_ned_m_s
            o = nav.origin
            if mid == MSG_ID.LOCAL_POSITION_NED:
                return mavlink.MAVLink_local_position_ned_message(
                    t_ms, n, e, d, float(v[0]), float(v[1]), float(v[2])
                )
            lat, lon, alt = ned_to_geodetic(n, e, d, o.latitude_deg, o.longitude_deg, o.altitude_amsl_m)
            heading = math.degrees(dyn.yaw_rad) % 360.0
            if mid == MSG_ID.VFR_HUD:
                ground = math.hypot(float(v[0]), float(v[1]))
                air = float(np.linalg.norm(v - dyn.wind_ned_m_s))
                return mavlink.MAVLink_vfr_hud_message(
                    air, ground, round(heading) % 360, round(dyn.thrust * 100), alt, -float(v[2])
                )
            rel = alt - nav.home.altitude_amsl_m
            return mavlink.MAVLink_global_position_int_message(
                t_ms,
                round(lat * 1e7),
                round(lon * 1e7),
                round(alt * 1000),
                round(rel * 1000),
                round(v[0] * 100),
                round(v[1] * 100),
                round(v[2] * 100),
                round(heading * 100),
            )
        if mid in (MSG_ID.ATTITUDE, MSG_ID.ATTITUDE_QUATERNION):
            r = dyn.rotation()
            if mid == MSG_ID.ATTITUDE:
                roll, pitch, yaw = rotation_to_euler(r)
                return mavlink.MAVLink_attitude_message(t_ms, roll, pitch, yaw, 0.0, 0.0, dyn.yaw_rate_rad_s)
            q = rotation_to_quaternion(r)
            return mavlink.MAVLink_attitude_quaternion_message(
                t_ms, q[0], q[1], q[2], q[3], 0.0, 0.0, dyn.yaw_rate_rad_s, [0.0, 0.0, 0.0, 0.0]
            )
        if mid == MSG_ID.GPS_RAW_INT:
            s = self._sensor
            o = nav.origin
            lat, lon, alt = ned_to_geodetic(
                *s.gps_position_ned_m, o.latitude_deg, o.longitude_deg, o.altitude_amsl_m
            )
            vn, ve, _ = s.gps_velocity_ned_m_s
            cog = (
                round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100) if math.hypot(vn, ve) > 0.2 else 0
            )
            return mavlink.MAVLink_gps_raw_int_message(
                clock.time_usec,
                s.fix_type,
                round(lat * 1e7),
                round(lon * 1e7),
                round(alt * 1000),
                int(s.eph_m * 100),
                int(s.epv_m * 100),
                round(math.hypot(vn, ve) * 100),
                cog,
                s.satellites,
                round((alt + 47.0) * 1000),
                int(s.eph_m * 1000),
                int(s.epv_m * 1000),
                300,
                0,
                0,
            )
        if mid == MSG_ID.SYS_STATUS:
            sensors = 0x0000_002F | 0x0020_0000 | 0x0200_0000 | 0x0000_8000 | 0x0000_4000
            prearm = mavlink.MAV_SYS_STATUS_PREARM_CHECK
            health = sensors | (prearm if nav.prearm_failure() is None else 0)
            return mavlink.MAVLink_sys_status_message(
                sensors | prearm,
                sensors | prearm,
                health,
                250,
                int(dyn.battery_voltage_v() * 1000),
                int(dyn.battery_current_a() * 100),
                round(dyn.battery_remaining * 100),
                0,
                0,
                0,
                0,
                0,
                0,
            )
        if mid == MSG_ID.BATTERY_STATUS:
            cells = self.dynamics.airframe.battery_cells
            cell_mv = int(dyn.battery_voltage_v() / cells * 1000)
            voltages = [cell_mv] * cells + [_UINT16_MAX] * (10 - cells)
            remaining = dyn.battery_remaining
            p = self.params
            charge = 1
            if remaining < p["BAT_EMERGEN_THR"]:
                charge = 4
            elif remaining < p["BAT_CRIT_THR"]:
                charge = 3
            elif remaining < p["BAT_LOW_THR"]:
                charge = 2
            capacity_mah = dyn.airframe.battery_capacity_wh / (3.7 * cells) * 1000
            consumed_mah = int((1.0 - remaining) * capacity_mah)
            time_remaining = int(remaining * dyn.airframe.battery_capacity_wh * 3600 / max(dyn.power_w, 1.0))
            return mavlink.MAVLink_battery_status_message(
                0,
                mavlink.MAV_BATTERY_FUNCTION_ALL,
                mavlink.MAV_BATTERY_TYPE_LIPO,
                32767,
                voltages,
                int(dyn.battery_current_a() * 100),
                consumed_mah,
                int(dyn.energy_used_wh * 36),
                round(remaining * 100),
                time_remaining,
                charge,
                [0, 0, 0, 0],
                0,
                0,
            )
        if mid == MSG_ID.EXTENDED_SYS_STATE:
            if dyn.on_ground:
                landed = mavlink.MAV_LANDED_STATE_ON_GROUND
            elif nav.mode is FlightMode.LAND or (nav.mode is FlightMode.RTL and nav._rtl.phase == "land"):
                landed = mavlink.MAV_LANDED_STATE_LANDING
            elif nav.mode is FlightMode.TAKEOFF:
                landed = mavlink.MAV_LANDED_STATE_TAKEOFF
            else:
                landed = mavlink.MAV_LANDED_STATE_IN_AIR
            return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_MC, landed)
        if mid == MSG_ID.HOME_POSITION:
            if not nav.home_set:
                return None
            h = nav.home
            hn, he, hd = nav.home_ned_m()
            return mavlink.MAVLink_home_position_message(
                round(h.latitude_deg * 1e7),
                round(h.longitude_deg * 1e7),
                round(h.altitude_amsl_m * 1000),
                hn,
                he,
                hd,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                clock.time_usec,
            )
        if mid == MSG_ID.ALTITUDE:
            s = self._sensor
            o = nav.origin
            amsl = o.altitude_amsl_m - s.baro_down_m
            return mavlink.MAVLink_altitude_message(
                clock.time_usec,
                amsl,
                amsl,
                -s.baro_down_m,
                amsl - nav.home.altitude_amsl_m,
                float("nan"),
                float("nan"),
            )
        if mid == MSG_ID.MISSION_CURRENT:
            return self.mission.mission_current_message()
        if mid == MSG_ID.MISSION_ITEM_REACHED:
            if nav.last_reached_seq < 0:
                return None
            return mavlink.MAVLink_mission_item_reached_message(nav.last_reached_seq)
        if mid == MSG_ID.AUTOPILOT_VERSION:
            uid = 0x4000_0000_0000_0000 + self.system_id
            return mavlink.MAVLink_autopilot_version_message(
                _CAPABILITIES,
                PX4_VERSION,
                0,
                0,
                0,
                [0] * 8,
                [0] * 8,
                [0] * 8,
                0x26AC,
                0x0011,
                uid,
                [0] * 18,
            )
        if mid == MSG_ID.SYSTEM_TIME:
            return mavlink.MAVLink_system_time_message(0, t_ms)
        return None

    def _build_camera(self, mid: int, index: int = 0) -> Any:
        cam = self.camera
        t_ms = self.clock.time_boot_ms
        if mid == MSG_ID.CAMERA_IMAGE_CAPTURED:  # a re-request: the capture from the camera's storage
            capture = cam.capture(index)
            return None if capture is None else camera_messages.image_captured(capture)
        if mid == MSG_ID.CAMERA_INFORMATION:
            return camera_messages.information(t_ms)
        if mid == MSG_ID.CAMERA_SETTINGS:
            return camera_messages.settings(t_ms)
        if mid == MSG_ID.STORAGE_INFORMATION:
            return camera_messages.storage(t_ms)
        if mid == MSG_ID.CAMERA_CAPTURE_STATUS:
            return camera_messages.capture_status(cam, t_ms, self.clock.now_s)
        return None

    def state(self) -> VehicleState:
        """The snapshot :func:`run_vehicle` hands to ``on_state``."""
        lat, lon, alt = self.nav.position_geodetic()
        v = self.dynamics.velocity_ned_m_s
        return VehicleState(
            system_id=self.system_id,
            time_s=self.clock.now_s,
            mode=self.nav.mode.name,
            armed=self.nav.armed,
            landed=self.nav.landed,
            latitude_deg=lat,
            longitude_deg=lon,
            altitude_amsl_m=alt,
            relative_altitude_m=alt - self.nav.home.altitude_amsl_m,
            velocity_ned_m_s=(float(v[0]), float(v[1]), float(v[2])),
            yaw_deg=math.degrees(self.dynamics.yaw_rad),
            mission_current_seq=self.nav.current_seq,
            mission_count=len(self.nav.mission),
            mission_finished=self.nav.mission_finished,
            battery_remaining=self.dynamics.battery_remaining,
            gimbal_pitch_deg=self.nav.gimbal_pitch_deg,
            images_captured=self.camera.image_count,
        )


def run_vehicle(
    config: SimVehicleConfig,
    stop: threading.Event,
    on_state: Callable[[VehicleState], None] | None = None,
) -> None:
    """Run one simulated vehicle on its UDP links until *stop* is set.

    Parameters
    ----------
    config
        The vehicle's settings (ports, system id, speed factor, seed...).
    stop
        Set it to end the loop; sockets are closed before returning.
    on_state
        Called from the vehicle's thread with a :class:`VehicleState` every ``1 / state_rate_hz``
        simulated seconds; an exception it raises is logged and does not stop the vehicle.
    """
    from services.sim_vehicle.mavlink_link import MavlinkLinks

    vehicle = SimVehicle(config)
    with MavlinkLinks.open(config, vehicle.system_id) as links:
        vehicle_loop(vehicle, links, stop, on_state)


def vehicle_loop(
    vehicle: SimVehicle,
    links: Any,
    stop: threading.Event,
    on_state: Callable[[VehicleState], None] | None = None,
) -> None:
    """The paced loop: receive, step, send; sleeps only on the wall clock between due steps."""
    import time

    clock = vehicle.clock
    next_state_s = 0.0
    state_interval = 1.0 / vehicle.config.state_rate_hz
    while not stop.is_set():
        wait = clock.wall_due_s()
        for link, msg in links.receive(max(wait, 0.0)):
            vehicle.handle(link, msg, time.monotonic())
        for out in vehicle.replies():
            links.send(out.link, out.component_id, out.message)
        if clock.wall_due_s() > 0.0:
            continue  # woke up early for a message; the step is not due yet
        for out in vehicle.step(time.monotonic()):
            links.send(out.link, out.component_id, out.message)
        if on_state is not None and clock.now_s >= next_state_s:
            next_state_s = clock.now_s + state_interval
            try:
                on_state(vehicle.state())
            except Exception:  # the adapter's callback must not stop the vehicle
                log.exception("on_state callback failed")
