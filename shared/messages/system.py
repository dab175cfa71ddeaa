"""Messages of the service spine itself: service presence and the diagnostic trace chain."""

from __future__ import annotations

from pydantic import Field, field_validator

from shared.messages.base import MdsMessage

__all__ = ["BusCounters", "ServiceInfo", "ServiceInfoRequest", "TraceHop", "TraceReply", "TraceRequest"]


class BusCounters(MdsMessage):
    """What a process's bus layer has seen since it started (counts)."""

    published: int = Field(ge=0)
    received: int = Field(ge=0)
    invalid: int = Field(ge=0, description="payloads dropped because they failed validation")
    dropped: int = Field(ge=0, description="samples dropped because a subscription queue was full")
    handler_errors: int = Field(ge=0, description="handlers that raised; the sample was dropped")
    requests_served: int = Field(ge=0)


class ServiceInfoRequest(MdsMessage):
    """Ask a live process for its :class:`ServiceInfo`."""

    SCHEMA = "mds.ServiceInfoRequest/1"


class ServiceInfo(MdsMessage):
    """Answer of a live process to ``mds status``."""

    SCHEMA = "mds.ServiceInfo/1"

    service: str
    instance: str
    pid: int
    host: str
    version: str
    started_unix_s: float
    uptime_s: float = Field(ge=0)
    bus: BusCounters


class TraceHop(MdsMessage):
    """One service's stamp on a trace: who handled it and when (wall clock, Unix nanoseconds)."""

    service: str
    instance: str
    pid: int
    received_unix_ns: int
    detail: str = Field(description="what the service's core reports about itself")


class TraceRequest(MdsMessage):
    """Diagnostic request passed from service to service along ``route`` (like traceroute).

    Each service appends its hop and forwards the rest of the route to the next service, so one reply
    proves that every service on the route is alive, reachable and decoding messages.
    """

    SCHEMA = "mds.TraceRequest/1"

    trace_id: str = Field(min_length=1, max_length=64)
    route: list[str] = Field(min_length=1, description="services still to visit, next first")
    hops: list[TraceHop] = Field(default_factory=list)
    hop_timeout_s: float = Field(default=2.0, gt=0, le=60)

    @field_validator("route")
    @classmethod
    def _no_repeat(cls, route: list[str]) -> list[str]:
        if len(set(route)) != len(route):
            raise ValueError("a service may appear only once on a trace route")
        return route


class TraceReply(MdsMessage):
    """The completed trace: every hop in the order visited."""

    SCHEMA = "mds.TraceReply/1"

    trace_id: str
    hops: list[TraceHop]
