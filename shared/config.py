"""MDS settings: one TOML file of defaults (``deploy/mds.toml``), every value overridable by environment.

Precedence, highest first: keyword arguments, environment variables (``MDS_<SECTION>__<KEY>``, e.g.
``MDS_BUS__ROUTER_ENDPOINTS='["tcp/127.0.0.1:17447"]'``, ``MDS_LOG__LEVEL=DEBUG``, ``MDS_STATE_DIR=/tmp/x``),
the file named by ``MDS_CONFIG`` (or the packaged ``deploy/mds.toml``), then the defaults below, which the
packaged file repeats so that it documents them (a test holds the two equal).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, SecretStr, ValidationError, ValidationInfo, field_validator
from pydantic_settings import (
    BaseSettings,
    PydanticBaseSettingsSource,
    SettingsConfigDict,
    TomlConfigSettingsSource,
)

from shared.errors import ConfigError
from shared.paths import deploy_dir

__all__ = [
    "IDENTITIES_DIR",
    "TOOLS_CREDENTIALS",
    "BusSettings",
    "CalculationSettings",
    "DefinitionSettings",
    "DroneInterfaceSettings",
    "LogSettings",
    "MdsSettings",
    "SimVehicleSettings",
    "SupervisorSettings",
    "config_file",
    "load_settings",
]

TOOLS_CREDENTIALS = Path("run") / "tools.credentials"
"""Where, under the state dir, ``mds up`` writes the tools' bus identity (``user:password``, mode 0600)."""

IDENTITIES_DIR = Path("run") / "identities"
"""Where, under the state dir, ``mds up`` writes one ``<user>.credentials`` file (mode 0600) per bus identity
that a process started by hand beside it may take (``mds sim --id 2``, ``mds run calculation``)."""

_VehicleId = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}$")]


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class BusSettings(_Section):
    """How a process joins the zenoh bus."""

    mode: Literal["client", "peer"] = "client"
    """``client``: connect to a router (the default, for ``mds up`` and multi-host); ``peer``: mesh."""
    router_endpoints: list[str] = Field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    """Endpoints clients connect to; the router of ``mds up`` listens on them (see ``router_listen``)."""
    router_listen: list[str] | None = None
    """Endpoints the local router listens on, e.g. ``["tcp/0.0.0.0:7447"]`` to accept other hosts."""
    listen: list[str] = Field(default_factory=list)
    """Endpoints a peer-mode process listens on (ignored in client mode)."""
    multicast_scouting: bool = False
    """Multicast discovery; off because sandboxes and many networks have no multicast."""
    lease_ms: int = Field(default=3000, ge=500)
    """Transport lease: how soon a dead process (and its liveliness token) is noticed."""
    request_timeout_s: float = Field(default=2.0, gt=0)
    """Default deadline of a request/reply."""
    queue_depth: int = Field(default=4096, ge=16)
    """Samples buffered per subscription between the zenoh callback and the handler thread."""
    acl: bool = True
    """``mds up`` starts its router with user/password authentication and the access-control rules of
    ``acl_file``, and gives every process it starts an identity of its own (random passwords per run)."""
    acl_file: Path | None = None
    """The router's access-control rules; default: the packaged ``deploy/zenoh-acl.json5``."""
    user: str | None = Field(default=None, min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.\-]+$")
    """The username this process authenticates with (``mds up`` sets ``MDS_BUS__USER`` for each child)."""
    password: SecretStr | None = None
    """The password of ``user`` (``mds up`` sets ``MDS_BUS__PASSWORD``); never logged, never in a file."""
    credentials_file: Path | None = None
    """``user:password`` a process without ``user`` connects with, if the file exists: the tools' identity
    (``mds status``, ``mds trace``, ``mds demo``) that ``mds up`` writes; default
    ``<state_dir>/run/tools.credentials``. A service process started by hand beside ``mds up`` takes its
    own identity's file of ``<state_dir>/run/identities/`` instead (see :mod:`shared.bus.auth`)."""


class SupervisorSettings(_Section):
    """How ``mds up`` starts, watches and stops the processes."""

    start_timeout_s: float = Field(default=45.0, gt=0)
    stop_timeout_s: float = Field(default=10.0, gt=0)
    """Grace after SIGTERM before a process is killed."""
    backoff_initial_s: float = Field(default=0.25, ge=0)
    backoff_max_s: float = Field(default=10.0, gt=0)
    backoff_reset_after_s: float = Field(default=30.0, gt=0)
    """A process that stayed up this long restarts from the initial backoff again."""
    layout: Path | None = None
    """Process layout file; default: the packaged ``deploy/processes.toml``."""
    disabled: list[str] = Field(default_factory=list)
    """Processes of the layout (by name) not to start: ``["sim_vehicle-1"]`` where vehicle 1 is a real
    autopilot."""
    extra_vehicles: list[_VehicleId] = Field(default_factory=lambda: ["2", "3"])
    """Vehicle ids, besides the layout's and those of ``[drone_interface] vehicles``, whose simulated vehicle
    and measurement controller may be started by hand beside ``mds up`` (``mds sim --id 2``): with bus access
    control each vehicle-scoped process has an identity of its own, limited to its vehicle's keys, and only
    the vehicles named here or there get one."""


class SimVehicleSettings(_Section):
    """Defaults of ``mds sim`` / the simulated vehicle of ``mds up`` (its command line overrides them)."""

    speed_factor: float = Field(default=1.0, ge=0.0)
    """Simulated seconds per wall second (0: as fast as possible)."""
    home: tuple[float, float, float] | None = (40.453, -3.727, 655.0)
    """Latitude, longitude (deg), altitude AMSL (m) of the vehicle at boot: the examples' take-off site.
    None: PX4 SITL's default home."""
    gcs_port: int = Field(default=14550, ge=0, le=65535)
    """Ground-station UDP port (0: none)."""
    seed: int = 0
    mass_kg: float = Field(default=1.5, gt=0.0)
    """Airframe mass; with the drag and battery below, what the simulated vehicle flies like (the demo sets
    them to the mission's vehicle model)."""
    drag_linear_n_s_m: float = Field(default=0.10, ge=0.0)
    drag_quadratic_n_s2_m2: float = Field(default=0.06, ge=0.0)
    drag_vertical_n_s_m: float | None = Field(default=None, ge=0.0)
    """Linear drag along the vertical (None: drag_linear_n_s_m)."""
    attitude_time_constant_s: float = Field(default=0.10, gt=0.0)
    motor_time_constant_s: float = Field(default=0.04, gt=0.0)
    battery_capacity_wh: float = Field(default=80.0, gt=0.0)
    hover_power_w: float = Field(default=180.0, gt=0.0)
    distance_sensor: bool = False
    """A downward distance sensor (as PX4's SIH has): the landing crawls its last MPC_LAND_ALT3."""
    estimate_scatter_xy_m: float = Field(default=0.0, ge=0.0)
    """SD per axis of the horizontal estimate about the trajectory, which PX4's time stretch slows it by."""
    estimate_scatter_settled_xy_m: float = Field(default=0.0, ge=0.0)
    """The same on a landing straight down from a settled hover."""
    estimate_scatter_z_m: float = Field(default=0.0, ge=0.0)
    """SD of the height estimate about the vehicle, on which the navigator decides a waypoint is reached."""


class DroneInterfaceSettings(_Section):
    """Which vehicles the drone interface links to, and how it reports them."""

    vehicles: dict[str, str] = Field(default_factory=lambda: {"1": "udpin:127.0.0.1:14541"})
    """Vehicle id -> MAVLink connection URL (default: simulated vehicle 1 on its PX4 SITL API port)."""
    position_rate_hz: float = Field(default=10.0, gt=0)
    """Position and attitude samples published per second of vehicle time."""
    recordings_dir: Path | None = None
    """Where flight recordings go; default ``<state_dir>/recordings``."""


class MeasurementSettings(_Section):
    """The onboard measurement controllers."""

    mavlink_cameras: dict[str, str] = Field(default_factory=dict)
    """Vehicle id -> MAVLink connection URL on which that vehicle's controller acts as its camera components
    (100, 101, ...): a real autopilot's camera link (PX4 SITL instance N: ``udpin:127.0.0.1:14030+N``). A
    vehicle not named here has cameras of its own (the simulated vehicle has)."""
    camera_components: int = Field(default=2, ge=1, le=6)
    """How many camera components (100 up) the controller answers as, on such a link."""


class DefinitionSettings(_Section):
    """The definition service: where its web server listens, where missions are stored, REST limits."""

    host: str = "127.0.0.1"
    port: int = Field(default=8080, ge=0, le=65535)
    """0 picks a free port (tests)."""
    database: Path | None = None
    """The SQLite file; default ``<state_dir>/definition/missions.sqlite3``."""
    max_body_bytes: int = Field(default=1_048_576, ge=1024)
    """Requests with a larger body are refused with 413."""
    calc_timeout_s: float = Field(default=120.0, gt=0)
    notify_timeout_s: float = Field(default=5.0, gt=0)
    outbox_retry_s: float = Field(default=5.0, gt=0)
    """How often notifications not yet taken by the notifications service are offered again."""


class CalculationSettings(_Section):
    """The calculation service: how much one request may take, and how many run at once."""

    cpu_budget_s: float = Field(default=90.0, gt=0)
    """CPU seconds one calculation may use before it is stopped with an error that says so (the examples
    take 1-8 s; an 800-waypoint survey about 12 s)."""
    wall_limit_s: float = Field(default=110.0, gt=0)
    """Seconds one calculation may run before it is stopped: below the definition service's
    ``calc_timeout_s`` (120 s), so that its author hears why."""
    workers: int = Field(default=2, ge=1, le=64)
    """Requests computed at once, each in a process of its own (a slow one does not hold the others)."""


class LogSettings(_Section):
    level: Literal["DEBUG", "INFO", "WARNING", "ERROR"] = "INFO"
    format: Literal["json", "text"] = "json"


class MdsSettings(BaseSettings):
    """All MDS settings. Build once in ``main`` and pass down."""

    model_config = SettingsConfigDict(
        env_prefix="MDS_",
        env_nested_delimiter="__",
        extra="forbid",
        frozen=True,
    )

    state_dir: Path = Path("~/.local/state/mds")
    """Pid files, process logs and other run-time state of ``mds up``."""
    bus: BusSettings = Field(default_factory=BusSettings, validate_default=True)
    supervisor: SupervisorSettings = Field(default_factory=SupervisorSettings)
    log: LogSettings = Field(default_factory=LogSettings)
    sim_vehicle: SimVehicleSettings = Field(default_factory=SimVehicleSettings)
    drone_interface: DroneInterfaceSettings = Field(default_factory=DroneInterfaceSettings)
    calculation: CalculationSettings = Field(default_factory=CalculationSettings)
    measurement: MeasurementSettings = Field(default_factory=MeasurementSettings)
    definition: DefinitionSettings = Field(default_factory=DefinitionSettings)

    @field_validator("state_dir")
    @classmethod
    def _expand(cls, value: Path) -> Path:
        return value.expanduser()

    @field_validator("bus")
    @classmethod
    def _tools_credentials(cls, bus: BusSettings, info: ValidationInfo) -> BusSettings:
        """The tools' credentials live in the state dir unless a file is named (state_dir comes first)."""
        state_dir = info.data.get("state_dir")
        if bus.credentials_file is None and state_dir is not None:
            return bus.model_copy(update={"credentials_file": state_dir / TOOLS_CREDENTIALS})
        return bus

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        return (init_settings, env_settings, TomlConfigSettingsSource(settings_cls, toml_file=config_file()))


def config_file() -> Path:
    """The configuration file in effect: ``$MDS_CONFIG`` or the packaged ``deploy/mds.toml``."""
    named = os.environ.get("MDS_CONFIG")
    if named:
        path = Path(named).expanduser()
        if not path.is_file():
            raise ConfigError(f"MDS_CONFIG names {path}, which is not a file")
        return path
    return deploy_dir() / "mds.toml"


def load_settings(**overrides: object) -> MdsSettings:
    """Build the settings, turning any validation problem into one :class:`ConfigError` naming the setting."""
    try:
        return MdsSettings(**overrides)  # type: ignore[arg-type]
    except ValidationError as exc:
        problems = "; ".join(f"{'.'.join(str(p) for p in err['loc'])}: {err['msg']}" for err in exc.errors())
        raise ConfigError(f"invalid MDS configuration ({config_file()}): {problems}") from None
    except ValueError as exc:  # malformed JSON in an environment variable, unreadable TOML
        raise ConfigError(f"invalid MDS configuration ({config_file()}): {exc}") from None
