"""Every message model of MDS. Importing this package registers them all (see :func:`message_types`)."""

from shared.messages.base import MdsMessage, inline_refs, message_types
from shared.messages.calc import CalcOptions, CalcReply, CalcRequest
from shared.messages.definition import (
    MissionFacts,
    MissionStateChanged,
    NotificationAck,
    NotificationReceipt,
    PendingNotifications,
    PendingQuery,
    PilotDirectory,
    PilotEntry,
    PilotNotification,
    PilotRegistration,
    PilotsQuery,
)
from shared.messages.evaluation import (
    AxisErrors,
    DurationComparison,
    EvaluationReport,
    MeasurementComparison,
    PositionErrors,
    SpeedErrors,
    TimeAlignment,
    WaypointError,
    YawErrors,
)
from shared.messages.mavlink import MavItem, MavMission
from shared.messages.measurement import (
    AssignmentAck,
    CoverageReport,
    Measurement,
    MeasurementWarning,
    PointCoverage,
)
from shared.messages.recording import ChannelSummary, RecordingSummary
from shared.messages.system import (
    BusCounters,
    ServiceInfo,
    ServiceInfoRequest,
    TraceHop,
    TraceReply,
    TraceRequest,
)
from shared.messages.telemetry import SimTruth, VehiclePosition
from shared.messages.trajectory import FlightSegment, PredictionSummary
from shared.messages.vehicle import (
    CameraCapture,
    MeasurementAssignment,
    VehicleAttitude,
    VehicleCommand,
    VehicleCommandReply,
    VehicleStatus,
)

__all__ = [
    "AssignmentAck",
    "AxisErrors",
    "BusCounters",
    "CalcOptions",
    "CalcReply",
    "CalcRequest",
    "CameraCapture",
    "ChannelSummary",
    "CoverageReport",
    "DurationComparison",
    "EvaluationReport",
    "FlightSegment",
    "MavItem",
    "MavMission",
    "MdsMessage",
    "Measurement",
    "MeasurementAssignment",
    "MeasurementComparison",
    "MeasurementWarning",
    "MissionFacts",
    "MissionStateChanged",
    "NotificationAck",
    "NotificationReceipt",
    "PendingNotifications",
    "PendingQuery",
    "PilotDirectory",
    "PilotEntry",
    "PilotNotification",
    "PilotRegistration",
    "PilotsQuery",
    "PointCoverage",
    "PositionErrors",
    "PredictionSummary",
    "RecordingSummary",
    "ServiceInfo",
    "ServiceInfoRequest",
    "SimTruth",
    "SpeedErrors",
    "TimeAlignment",
    "TraceHop",
    "TraceReply",
    "TraceRequest",
    "VehicleAttitude",
    "VehicleCommand",
    "VehicleCommandReply",
    "VehiclePosition",
    "VehicleStatus",
    "WaypointError",
    "YawErrors",
    "inline_refs",
    "message_types",
]
