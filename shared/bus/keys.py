"""Every zenoh key expression of MDS, and the delivery class of each.

No key string is written anywhere else: code builds keys with the functions here. Keys are rooted at
``mds/``; ids (service instance, mission, pilot, vehicle) are chunks of their own and must be plain
names; wildcards appear only in patterns for subscriptions, liveliness queries and requests that fan out.

::

    mds/svc/<service>/<instance>               liveliness token of a live process
    mds/svc/<service>/<instance>/info          queryable: ServiceInfo (pid, uptime, bus counters)
    mds/svc/<service>/<instance>/trace         queryable: TraceRequest -> TraceReply (diagnostic chain)
    mds/calc/run                               queryable: calculation requests
    mds/missions/<mission>/state               mission state changes
    mds/notifications/send                     queryable: a notification to deliver to a pilot
    mds/pilots/<pilot>/inbox                   notifications for one pilot (kept until acknowledged)
    mds/pilots/<pilot>/pending                 queryable: a pilot's unacknowledged notifications
    mds/pilots/<pilot>/ack                     a pilot acknowledges a notification
    mds/vehicles/<vehicle>/state               vehicle state changes (armed, mode, mission progress)
    mds/vehicles/<vehicle>/telemetry/<kind>    high-rate telemetry (position, attitude, battery...)
    mds/vehicles/<vehicle>/cmd                 commands to the drone interface for one vehicle
    mds/vehicles/<vehicle>/parameters          queryable: ParametersRequest -> VehicleParameters
    mds/vehicles/<vehicle>/measurements        measurements announced by the onboard controller
    mds/vehicles/<vehicle>/measurement_plan    the measurement plan handed to the onboard controller
    mds/vehicles/<vehicle>/measurement_assign  queryable: MeasurementAssignment -> AssignmentAck (onboard)
    mds/vehicles/<vehicle>/measurement_warnings  warnings of the onboard measurement controller
    mds/sim/<vehicle>/truth                    a simulated vehicle's true state (telemetry class)
    mds/bench/<name>                           benchmarks of the bus itself (bench/bus.py)
    mds/notifications/register                 queryable: a pilot joins the notifications registry
    mds/notifications/pilots                   queryable: the pilot registry (available pilots)

Delivery: :attr:`Qos.CONTROL` (commands, missions, state changes) is sent reliably with congestion
control BLOCK at priority INTERACTIVE_HIGH, so back-pressure slows the sender instead of losing it;
:attr:`Qos.TELEMETRY` may be dropped under back-pressure (a newer sample follows).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from enum import Enum

__all__ = [
    "ANY",
    "ROOT",
    "SERVICES",
    "TELEMETRY_EVENTS",
    "Key",
    "Qos",
    "bench",
    "calc_run",
    "measurement_assign",
    "measurement_record",
    "mission_state",
    "notifications_pilots",
    "notifications_register",
    "notifications_send",
    "pilot_ack",
    "pilot_inbox",
    "pilot_pending",
    "service_info",
    "service_token",
    "service_trace",
    "sim_truth",
    "validate_id",
    "vehicle_captures",
    "vehicle_cmd",
    "vehicle_measurement_plan",
    "vehicle_measurement_warnings",
    "vehicle_measurements",
    "vehicle_parameters",
    "vehicle_state",
    "vehicle_telemetry",
]

ROOT = "mds"
ANY = "*"
"""Stands for any one id in a pattern."""

SERVICES: tuple[str, ...] = (
    "definition",
    "calculation",
    "notifications",
    "drone_interface",
    "measurement",
    "sim_vehicle",
)
"""The six MDS services, in the order a mission flows through them."""

_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}")


class Qos(Enum):
    """Delivery class of a key."""

    CONTROL = "control"
    TELEMETRY = "telemetry"


@dataclass(frozen=True, slots=True)
class Key:
    """A key expression with its delivery class. Build with the functions of this module."""

    expr: str
    qos: Qos = Qos.CONTROL

    @property
    def is_pattern(self) -> bool:
        """True where the key holds a wildcard (valid only for subscribing and querying)."""
        return any(chunk in ("*", "**") for chunk in self.expr.split("/"))

    def __str__(self) -> str:
        return self.expr


def validate_id(value: str, what: str = "id") -> str:
    """Return ``value`` if it is a plain id chunk (or :data:`ANY`), else raise ``ValueError`` naming it."""
    if value == ANY or _ID.fullmatch(value):
        return value
    raise ValueError(
        f"invalid {what} {value!r}: use 1-128 letters, digits, '_', '-' or '.', "
        "starting with a letter or digit"
    )


def _service(service: str) -> str:
    if service != ANY and service not in SERVICES and service != "router":
        raise ValueError(f"unknown service {service!r}; known: {', '.join(SERVICES)}")
    return service


def _key(*chunks: str, qos: Qos = Qos.CONTROL) -> Key:
    return Key("/".join((ROOT, *chunks)), qos)


def service_token(service: str = ANY, instance: str = ANY) -> Key:
    """Liveliness token of a live process; the default arguments give the pattern of all of them."""
    return _key("svc", _service(service), validate_id(instance, "instance"))


def service_info(service: str, instance: str) -> Key:
    return _key("svc", _service(service), validate_id(instance, "instance"), "info")


def service_trace(service: str, instance: str = ANY) -> Key:
    return _key("svc", _service(service), validate_id(instance, "instance"), "trace")


def calc_run() -> Key:
    return _key("calc", "run")


def mission_state(mission_id: str = ANY) -> Key:
    return _key("missions", validate_id(mission_id, "mission id"), "state")


def pilot_inbox(pilot_id: str) -> Key:
    return _key("pilots", validate_id(pilot_id, "pilot id"), "inbox")


def notifications_send() -> Key:
    return _key("notifications", "send")


def pilot_pending(pilot_id: str) -> Key:
    return _key("pilots", validate_id(pilot_id, "pilot id"), "pending")


def pilot_ack(pilot_id: str = ANY) -> Key:
    return _key("pilots", validate_id(pilot_id, "pilot id"), "ack")


def vehicle_measurement_plan(vehicle_id: str = ANY) -> Key:
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "measurement_plan")


def vehicle_state(vehicle_id: str = ANY) -> Key:
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "state")


TELEMETRY_EVENTS: frozenset[str] = frozenset({"camera"})
"""Telemetry kinds that are events, not samples: each matters (a capture), so they go CONTROL class."""


def vehicle_telemetry(vehicle_id: str = ANY, kind: str = ANY) -> Key:
    """Telemetry of one kind; samples may drop under back-pressure, :data:`TELEMETRY_EVENTS` never do."""
    return _key(
        "vehicles", validate_id(vehicle_id, "vehicle id"), "telemetry", validate_id(kind, "telemetry kind"),
        qos=Qos.CONTROL if kind in TELEMETRY_EVENTS else Qos.TELEMETRY,
    )


def vehicle_cmd(vehicle_id: str) -> Key:
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "cmd")


def vehicle_parameters(vehicle_id: str = ANY) -> Key:
    """Queryable of the drone interface: the vehicle's autopilot parameters as read from it."""
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "parameters")


def vehicle_captures(vehicle_id: str) -> Key:
    """Queryable of the drone interface: the camera captures of the vehicle's flight under way."""
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "captures")


def vehicle_measurements(vehicle_id: str = ANY) -> Key:
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "measurements")


def sim_truth(vehicle_id: str = ANY) -> Key:
    return _key("sim", validate_id(vehicle_id, "vehicle id"), "truth", qos=Qos.TELEMETRY)


def bench(name: str, qos: Qos = Qos.CONTROL) -> Key:
    """Keys of the bus benchmark; ``qos`` chooses the delivery class under test."""
    return _key("bench", validate_id(name, "bench name"), qos=qos)


def notifications_register() -> Key:
    return _key("notifications", "register")


def notifications_pilots() -> Key:
    return _key("notifications", "pilots")


def measurement_assign(vehicle_id: str) -> Key:
    """Queryable of the onboard measurement controller: an assignment in, its ack out."""
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "measurement_assign")


def measurement_record(vehicle_id: str) -> Key:
    """Queryable of the drone interface's flight recorder: a MeasurementDelivery in, a receipt out."""
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "measurement_record")


def vehicle_measurement_warnings(vehicle_id: str = ANY) -> Key:
    return _key("vehicles", validate_id(vehicle_id, "vehicle id"), "measurement_warnings")
