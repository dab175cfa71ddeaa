"""Every message model of MDS. Importing this package registers them all (see :func:`message_types`)."""

from shared.messages.base import MdsMessage, inline_refs, message_types
from shared.messages.system import (
    BusCounters,
    ServiceInfo,
    ServiceInfoRequest,
    TraceHop,
    TraceReply,
    TraceRequest,
)
from shared.messages.telemetry import VehiclePosition

__all__ = [
    "BusCounters",
    "MdsMessage",
    "ServiceInfo",
    "ServiceInfoRequest",
    "TraceHop",
    "TraceReply",
    "TraceRequest",
    "VehiclePosition",
    "inline_refs",
    "message_types",
]
