r"""Flown versus predicted (paper section 4.2): align a recorded flight with its prediction, measure, plot.

How the flown track is put on the prediction's clock
----------------------------------------------------
::

    recording (vehicle time)     armed ── ground ──┐ lift-off            touch-down ┌── ground
    altitude above home          ________________/  ~~~~~~~ flight ~~~~~~~~~~~~~~~  \________
    prediction (s from lift-off)                  0 ──────────────────────────── duration_s

1. **Lift-off**: the first time after arming that the altitude above home rises ``liftoff_threshold_m``
   above the ground level and stays up for a second, interpolated between samples. The prediction crosses
   the same height a little after its own t = 0; that lag is subtracted, so both clocks start at the
   same physical event.
2. **Touch-down**: the last descent through the same height above the landing level (the prediction's
   final height), with the prediction's own lag after that crossing added. No such descent: the
   recording ends airborne (cut) and the duration is unknown.
3. **Offset refinement**: a real vehicle climbs slower than predicted (the paper's "time offset due to
   the slower take off"), which delays everything after it. A search over ``[-max_offset_s, max_offset_s]``
   (0.05 s grid, parabolic refinement) finds the shift that minimises the 3D position RMS; errors are
   reported at that shift, and the RMS without it is kept beside it.
4. The common time base is the flown samples themselves: each recorded position (attitude for yaw) is
   compared with the prediction interpolated at that sample's prediction time. The prediction is smooth
   and dense (0.01 s), so interpolating it costs nothing, while interpolating the noisy telemetry would
   average its noise away and report too small an error. Yaw goes through its unwrapped angle; its
   errors are wrapped to [-180, 180).

Positions: the recorded latitude, longitude and altitude AMSL are projected into the mission's ENU frame
(:class:`shared.geodesy.LocalFrame` at the flight plan's origin), as the prediction is.
"""

from __future__ import annotations

import io
import re
import struct
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import matplotlib

matplotlib.use("Agg")

import matplotlib.ticker
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray
from pydantic import ValidationError

from services.drone_interface.recording import RecordedMessage, RecordingError, read_messages, summarize
from shared.bus import keys
from shared.errors import InputError
from shared.files import write_files_atomically
from shared.geodesy import LocalFrame, wrap_deg_180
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
from shared.messages.plan import FlightPlan, MeasurementPlan
from shared.messages.telemetry import VehiclePosition
from shared.messages.trajectory import PredictionSummary
from shared.messages.vehicle import CameraCapture, VehicleAttitude, VehicleStatus

__all__ = [
    "PLOT_FILES",
    "REPORT_FILE",
    "FlownTrack",
    "PredictedFlight",
    "describe",
    "detect_liftoff",
    "detect_touchdown",
    "evaluate",
    "load_flown",
    "load_flown_ulog",
    "load_prediction",
    "search_time_offset",
    "touchdown_airborne_m",
]

FloatArray = NDArray[np.float64]

REPORT_FILE = "evaluation.json"
#: The PNGs written beside the report (paper figures 10/15, 11/16, 17, and the errors over time).
PLOT_FILES = ("trajectory_views.png", "position_yaw_time.png", "groundspeed.png", "position_errors.png")

PREDICTED_COLOR = "magenta"  # the paper's colours: predicted magenta, flown blue
FLOWN_COLOR = "tab:blue"

_REQUIRED_COLUMNS = (
    "t_s",
    "east_m",
    "north_m",
    "up_m",
    "v_east_m_s",
    "v_north_m_s",
    "v_up_m_s",
    "yaw_deg",
    "leg",
    "law",
)
_POSITION_TOPIC = re.compile(r"^/bus/mds/vehicles/([^/]+)/telemetry/position$")
_MIN_AIRBORNE_S = 1.0
_OFFSET_GRID_S = 0.05
_Model = TypeVar("_Model", FlightPlan, MeasurementPlan, PredictionSummary)


# --------------------------------------------------------------------------------------------- inputs
@dataclass(frozen=True)
class PredictedFlight:
    """A prediction folder read back: plans, summary and the sampled trajectory, shape (M,) or (M, 3)."""

    directory: Path
    plan: FlightPlan
    measurement_plan: MeasurementPlan | None
    summary: PredictionSummary | None
    t_s: FloatArray
    position_enu_m: FloatArray
    velocity_enu_m_s: FloatArray
    yaw_deg: FloatArray
    leg: NDArray[np.int64]
    hover: NDArray[np.bool_]

    @property
    def duration_s(self) -> float:
        """Lift-off to touch-down (summary.json, else the last sample)."""
        return float(self.summary.duration_s) if self.summary is not None else float(self.t_s[-1])


def _read_model(path: Path, model: type[_Model]) -> _Model:
    try:
        return model.model_validate_json(path.read_bytes())
    except OSError as exc:
        raise InputError(f"{path}: cannot read it ({exc.strerror or exc})") from exc
    except ValidationError as exc:
        first = exc.errors()[0]
        where = ".".join(str(p) for p in first["loc"]) or "(root)"
        raise InputError(f"{path}: not a valid {model.SCHEMA} file: {where}: {first['msg']}") from exc


def load_prediction(directory: Path | str) -> PredictedFlight:
    """Read ``trajectory.csv``, ``flight_plan.json`` and, if present, ``summary.json`` and
    ``measurement_plan.json`` from a ``mds calc`` output folder.

    Raises
    ------
    InputError
        The folder, the trajectory or the flight plan is missing or malformed; the message names the file.
    """
    directory = Path(directory)
    if not directory.is_dir():
        raise InputError(f"prediction {directory}: no such directory (give the output folder of `mds calc`)")
    csv_path = directory / "trajectory.csv"
    if not csv_path.is_file():
        raise InputError(
            f"prediction {directory}: no trajectory.csv (was `mds calc` run with prediction on?)"
        )
    plan_path = directory / "flight_plan.json"
    if not plan_path.is_file():
        raise InputError(f"prediction {directory}: no flight_plan.json (its origin defines the ENU frame)")
    plan = _read_model(plan_path, FlightPlan)
    summary_path, mplan_path = directory / "summary.json", directory / "measurement_plan.json"
    summary = _read_model(summary_path, PredictionSummary) if summary_path.is_file() else None
    mplan = _read_model(mplan_path, MeasurementPlan) if mplan_path.is_file() else None
    try:
        with open(csv_path, encoding="utf-8") as handle:
            header = handle.readline().strip().split(",")
    except OSError as exc:
        raise InputError(f"{csv_path}: cannot read it ({exc.strerror or exc})") from exc
    missing = [c for c in _REQUIRED_COLUMNS if c not in header]
    if missing:
        raise InputError(f"{csv_path}: missing column(s) {', '.join(missing)}")
    numeric = [header.index(c) for c in _REQUIRED_COLUMNS[:-1]]
    try:
        values = np.loadtxt(csv_path, delimiter=",", skiprows=1, usecols=numeric, ndmin=2)
        laws = np.loadtxt(
            csv_path, delimiter=",", skiprows=1, usecols=header.index("law"), dtype=str, ndmin=1
        )
    except ValueError as exc:
        raise InputError(f"{csv_path}: not a numeric trajectory: {exc}") from exc
    if values.shape[0] < 2 or not np.all(np.isfinite(values)) or np.any(np.diff(values[:, 0]) <= 0):
        raise InputError(f"{csv_path}: needs at least 2 finite samples with increasing t_s")
    if summary is not None and summary.mission_id != plan.mission_id:
        raise InputError(
            f"prediction {directory}: summary.json is of mission {summary.mission_id}, "
            f"flight_plan.json of {plan.mission_id}"
        )
    return PredictedFlight(
        directory=directory,
        plan=plan,
        measurement_plan=mplan,
        summary=summary,
        t_s=values[:, 0],
        position_enu_m=values[:, 1:4],
        velocity_enu_m_s=values[:, 4:7],
        yaw_deg=values[:, 7],
        leg=values[:, 8].astype(np.int64),
        hover=np.char.startswith(laws, "hover"),
    )


@dataclass(frozen=True)
class FlownTrack:
    """One vehicle's recorded flight: positions (N,) / (N, 3) on vehicle time, yaw, events and counts."""

    vehicle_id: str
    metadata: dict[str, str]
    complete: bool
    notes: tuple[str, ...]
    time_s: FloatArray
    position_enu_m: FloatArray
    altitude_above_home_m: FloatArray
    velocity_ned_m_s: FloatArray
    yaw_time_s: FloatArray | None
    yaw_deg: FloatArray | None
    yaw_source: str | None
    armed_time_s: float | None
    status_count: int
    status_mission_ids: frozenset[str]
    camera_captures: int
    camera_failures: int
    controller_measurements: int


def _choose_vehicle(
    recording: Path, topics: Iterable[str], metadata: dict[str, str], vehicle_id: str | None
) -> str:
    with_positions = sorted(m.group(1) for t in topics if (m := _POSITION_TOPIC.match(t)))
    wanted = vehicle_id or metadata.get("vehicle_id")
    if wanted is not None:
        if wanted not in with_positions:
            found = ", ".join(with_positions) or "none"
            raise InputError(
                f"recording {recording}: no position telemetry for vehicle {wanted} "
                f"(/bus/{keys.vehicle_telemetry(wanted, 'position')}; vehicles with positions: {found})"
            )
        return wanted
    if not with_positions:
        raise InputError(
            f"recording {recording}: no position telemetry "
            f"(no /bus/mds/vehicles/<id>/telemetry/position channel)"
        )
    if len(with_positions) > 1:
        raise InputError(
            f"recording {recording}: positions of vehicles {', '.join(with_positions)}; "
            f"say which one to evaluate (vehicle_id)"
        )
    return with_positions[0]


def load_flown(recording: Path | str, frame: LocalFrame, *, vehicle_id: str | None = None) -> FlownTrack:
    """Read one vehicle's telemetry, status and measurement counts from a recording (cut ones too).

    Raises
    ------
    InputError
        No such recording, not MCAP, no position telemetry for the vehicle, or fewer than 2 positions.
    """
    recording = Path(recording)
    notes: list[str] = []
    try:
        info = summarize(recording)
        metadata, complete = dict(info.metadata), info.complete
    except RecordingError as exc:
        raise InputError(f"recording {exc}") from exc
    except struct.error:  # cut inside an index record, which the reader does not survive yet
        metadata, complete = {}, False
        notes.append("the recording is cut inside an index record: its metadata could not be read")
    by_topic: dict[str, list[RecordedMessage]] = {}
    try:
        for msg in read_messages(recording):
            if msg.topic.startswith("/bus/mds/"):
                by_topic.setdefault(msg.topic, []).append(msg)
    except struct.error:
        complete = False  # the same cut: everything before it is kept
    vid = _choose_vehicle(recording, by_topic, metadata, vehicle_id)
    topic_position = f"/bus/{keys.vehicle_telemetry(vid, 'position')}"
    topic_attitude = f"/bus/{keys.vehicle_telemetry(vid, 'attitude')}"
    topic_camera = f"/bus/{keys.vehicle_telemetry(vid, 'camera')}"
    topic_status = f"/bus/{keys.vehicle_state(vid)}"
    topic_measurements = f"/bus/{keys.vehicle_measurements(vid)}"
    positions: list[tuple[float, float, float, float, float, float, float, float, float]] = []
    pos_log_ns: list[int] = []
    attitude: list[tuple[float, float]] = []
    status_log_ns: list[int] = []
    armed_log_ns: int | None = None
    mission_ids: set[str] = set()
    cam_ok = cam_bad = 0
    try:
        for msg in by_topic.get(topic_position, ()):
            p = VehiclePosition.model_validate_json(msg.data)
            heading = np.nan if p.heading_deg is None else p.heading_deg
            positions.append(
                (
                    p.time_s,
                    p.latitude_deg,
                    p.longitude_deg,
                    p.altitude_amsl_m,
                    p.altitude_above_home_m,
                    *p.velocity_ned_m_s,
                    heading,
                )
            )
            pos_log_ns.append(msg.log_time_ns)
        for msg in by_topic.get(topic_attitude, ()):
            a = VehicleAttitude.model_validate_json(msg.data)
            attitude.append((a.time_s, a.yaw_deg))
        for msg in sorted(by_topic.get(topic_status, ()), key=lambda m: m.log_time_ns):
            s = VehicleStatus.model_validate_json(msg.data)
            status_log_ns.append(msg.log_time_ns)
            if s.mission_id is not None:
                mission_ids.add(s.mission_id)
            if s.armed and armed_log_ns is None:
                armed_log_ns = msg.log_time_ns
        for msg in by_topic.get(topic_camera, ()):
            c = CameraCapture.model_validate_json(msg.data)
            cam_ok += c.success
            cam_bad += not c.success
        measured = len(by_topic.get(topic_measurements, ()))  # the controller's model is its own: count only
    except ValidationError as exc:
        raise InputError(
            f"recording {recording}: a message does not decode: {exc.errors()[0]['msg']}"
        ) from exc
    if len(positions) < 2:
        raise InputError(
            f"recording {recording}: {len(positions)} position message(s) for vehicle {vid} "
            f"on {topic_position}; at least 2 are needed"
        )
    raw = np.asarray(positions, dtype=float)
    log_ns = np.asarray(pos_log_ns, dtype=np.int64)
    _, keep = np.unique(raw[:, 0], return_index=True)  # sorted by vehicle time, repeats dropped
    raw, log_ns = raw[keep], log_ns[keep]
    enu = frame.geodetic_to_enu(raw[:, 1:4])
    armed_time_s = None
    if armed_log_ns is not None:  # status carries no vehicle time: map its log time through the positions'
        order = np.argsort(log_ns, kind="stable")
        armed_time_s = float(np.interp(armed_log_ns, log_ns[order], raw[order, 0]))
    yaw_time = yaw = None
    source = None
    if len(attitude) >= 2:
        att = np.asarray(attitude, dtype=float)
        _, k = np.unique(att[:, 0], return_index=True)
        yaw_time, yaw, source = att[k, 0], att[k, 1], topic_attitude
    elif np.count_nonzero(np.isfinite(raw[:, 8])) >= 2:
        ok = np.isfinite(raw[:, 8])
        yaw_time, yaw, source = raw[ok, 0], raw[ok, 8], f"{topic_position} heading_deg"
    return FlownTrack(
        vehicle_id=vid,
        metadata=metadata,
        complete=complete,
        notes=tuple(notes),
        time_s=raw[:, 0],
        position_enu_m=enu,
        altitude_above_home_m=raw[:, 4],
        velocity_ned_m_s=raw[:, 5:8],
        yaw_time_s=yaw_time,
        yaw_deg=yaw,
        yaw_source=source,
        armed_time_s=armed_time_s,
        status_count=len(status_log_ns),
        status_mission_ids=frozenset(mission_ids),
        camera_captures=cam_ok,
        camera_failures=cam_bad,
        controller_measurements=measured,
    )


def load_flown_ulog(path: Path | str, frame: LocalFrame) -> FlownTrack:
    """A PX4 flight log (ULog) as the flown track: PX4's own estimate on its own clock
    (:mod:`services.drone_interface.ulog`). A log names no mission and holds no capture events."""
    from services.drone_interface.ulog import read_ulog

    log = read_ulog(path)
    return FlownTrack(
        vehicle_id="ulog",
        metadata={"source": f"PX4 ULog, {log.software}"},
        complete=True,
        notes=(),
        time_s=log.time_s,
        position_enu_m=frame.geodetic_to_enu(log.geodetic),
        altitude_above_home_m=log.altitude_above_home_m,
        velocity_ned_m_s=log.velocity_ned_m_s,
        yaw_time_s=log.time_s,
        yaw_deg=log.heading_deg,
        yaw_source="ULog vehicle_local_position.heading",
        armed_time_s=log.armed_time_s,
        status_count=1 if log.armed_time_s is not None else 0,
        status_mission_ids=frozenset(),
        camera_captures=0,
        camera_failures=0,
        controller_measurements=0,
    )


# ------------------------------------------------------------------------------------------ alignment
def _rising_crossing(t: FloatArray, h: FloatArray, i: int, threshold: float) -> float:
    """Time where ``h`` rises through ``threshold`` between samples ``i - 1`` and ``i``."""
    h0, h1 = h[i - 1], h[i]
    return float(t[i - 1] + (threshold - h0) / (h1 - h0) * (t[i] - t[i - 1]))


def detect_liftoff(
    time_s: FloatArray,
    height_m: FloatArray,
    threshold_m: float,
    *,
    after_s: float | None = None,
    min_airborne_s: float = _MIN_AIRBORNE_S,
) -> float | None:
    """First upward crossing of ``threshold_m`` (after ``after_s``) followed by ``min_airborne_s`` above it.

    Parameters
    ----------
    time_s, height_m : ndarray, shape (N,)
        Increasing times (s) and heights above the ground level (m).

    Returns
    -------
    float or None
        The interpolated crossing time (s), or None if the track never lifts off.
    """
    above = height_m > threshold_m
    starts = np.flatnonzero(above & ~np.r_[True, above[:-1]])  # a sample below, then one above
    if after_s is not None:
        starts = starts[time_s[starts] >= after_s]
    for i in starts:
        below_after = np.flatnonzero(~above[i:])
        end = i + below_after[0] - 1 if below_after.size else len(time_s) - 1
        if time_s[end] - time_s[i] >= min_airborne_s or end == len(time_s) - 1:
            return _rising_crossing(time_s, height_m, int(i), threshold_m)
    return None


GROUND_WINDOW_S = 1.0
"""The ground level is the median altitude above home over this last stretch before arming. Short, so that
every source has it whole: a recording starts a couple of seconds before arming while PX4's own log has
the whole wait, and SITL's estimate wanders by centimetres a second on the ground (over 5 s the two
sources' medians of one flight were 3 cm apart, which the 0.1 m/s end of PX4's landing crawl turned into
0.5 s of touch-down)."""


def touchdown_airborne_m(threshold_m: float) -> float:
    """Above this height (m) a track is clearly airborne, not drifting on the ground: twice the touch-down
    threshold and at least a metre above it."""
    return max(2.0 * threshold_m, threshold_m + 1.0)


def detect_touchdown(
    time_s: FloatArray, height_m: FloatArray, threshold_m: float, *, after_s: float
) -> float | None:
    """The downward crossing of ``threshold_m`` that ends the flight, after ``after_s`` (heights above
    the landing level, m): the first one after the track was last clearly airborne (above
    :func:`touchdown_airborne_m` of the threshold), else the last one.

    PX4's height estimate can drift a metre up on the ground after landing and drop back when PX4 sets
    its home again (cell_tower, session 14: 0.07 -> 1.24 m in 11 s, a "touch-down" 13 s late): the
    crossing that ends the descent is the touch-down, not one made standing on the ground.
    Returns None when the last sample is still above the threshold (the track ends airborne).
    """
    late = time_s >= after_s
    airborne = np.flatnonzero((height_m > threshold_m) & late)
    if airborne.size == 0 or airborne[-1] == len(time_s) - 1:
        return None
    k = int(airborne[-1])
    high = np.flatnonzero((height_m > touchdown_airborne_m(threshold_m)) & late)
    if high.size:
        below = np.flatnonzero((height_m <= threshold_m) & (np.arange(len(time_s)) > high[-1]))
        if below.size:
            k = int(below[0]) - 1
    h0, h1 = height_m[k], height_m[k + 1]
    return float(time_s[k] + (h0 - threshold_m) / (h0 - h1) * (time_s[k + 1] - time_s[k]))


def _interp_rows(t: FloatArray, times: FloatArray, values: FloatArray) -> FloatArray:
    """Values (N, 3) interpolated at ``t`` of any shape -> shape ``t.shape + (3,)``."""
    return np.stack([np.interp(t, times, values[:, j]) for j in range(values.shape[1])], axis=-1)


def search_time_offset(
    t_s: FloatArray,
    flown_enu_m: FloatArray,
    predicted_t_s: FloatArray,
    predicted_enu_m: FloatArray,
    *,
    max_offset_s: float,
) -> tuple[float, FloatArray, FloatArray]:
    """The shift ``d`` in ``[-max_offset_s, max_offset_s]`` minimising the 3D RMS of
    ``flown[k] - predicted(t_s[k] - d)``: a positive ``d`` means the flight runs late.

    Parameters
    ----------
    t_s : ndarray, shape (K,)
        The flown samples' times on the prediction's clock before the shift (s). Every shift compares
        these same samples; beyond its ends the prediction holds its first and last sample (the vehicle
        on the ground at take-off and at landing).
    flown_enu_m : ndarray, shape (K, 3)
        The flown positions at those times.
    predicted_t_s, predicted_enu_m : ndarray, shapes (M,), (M, 3)
        The predicted trajectory.

    Returns
    -------
    offset_s, grid_s, rms_m
        The best shift (grid minimum refined by a parabola through its neighbours), the grid (G,) and the
        RMS (G,) at every grid shift.
    """
    steps = max(1, round(max_offset_s / _OFFSET_GRID_S))
    grid = np.linspace(-max_offset_s, max_offset_s, 2 * steps + 1) if max_offset_s > 0 else np.zeros(1)
    rms = np.empty(len(grid))
    for g, shift in enumerate(grid):  # one shift at a time: (G, K, 3) at once would be large at 50 Hz
        predicted = _interp_rows(t_s - shift, predicted_t_s, predicted_enu_m)
        rms[g] = np.sqrt(np.mean(np.sum((flown_enu_m - predicted) ** 2, axis=-1)))
    best = int(np.argmin(rms))
    offset = float(grid[best])
    if 0 < best < len(grid) - 1:
        r0, r1, r2 = rms[best - 1], rms[best], rms[best + 1]
        curvature = r0 - 2 * r1 + r2
        if curvature > 0:
            offset += float(0.5 * (r0 - r2) / curvature * (grid[1] - grid[0]))
    return offset, grid, rms


def _unwrapped_deg(yaw_deg: FloatArray) -> FloatArray:
    return np.rad2deg(np.unwrap(np.deg2rad(yaw_deg)))


# ------------------------------------------------------------------------------------------- numbers
def _r(value: float | np.floating | FloatArray, digits: int = 4) -> float:
    return round(float(value), digits)


def _axis(err: FloatArray) -> AxisErrors:
    return AxisErrors(
        rms_m=_r(np.sqrt(np.mean(err**2))), max_abs_m=_r(np.max(np.abs(err))), mean_m=_r(np.mean(err))
    )


def _position_errors(err: FloatArray) -> PositionErrors:
    horizontal = np.hypot(err[:, 0], err[:, 1])
    full = np.linalg.norm(err, axis=1)
    return PositionErrors(
        east=_axis(err[:, 0]),
        north=_axis(err[:, 1]),
        up=_axis(err[:, 2]),
        horizontal_rms_m=_r(np.sqrt(np.mean(horizontal**2))),
        horizontal_max_m=_r(np.max(horizontal)),
        rms_3d_m=_r(np.sqrt(np.mean(full**2))),
        max_3d_m=_r(np.max(full)),
    )


def _waypoint_time(pred: PredictedFlight, index: int) -> float | None:
    """Prediction time at waypoint ``index``: the middle of its hover (the end of leg ``index - 1``), else
    the closest approach on the legs around it."""
    target = np.asarray(pred.plan.waypoints[index].position_enu_m)
    arriving = pred.leg == index - 1
    hover = np.flatnonzero(arriving & pred.hover)
    if hover.size:
        breaks = np.flatnonzero(np.diff(hover) > 1)
        block = hover[breaks[-1] + 1 :] if breaks.size else hover  # the last hover of the leg
        return float(0.5 * (pred.t_s[block[0]] + pred.t_s[block[-1]]))
    near = np.flatnonzero(arriving | (pred.leg == index))
    if near.size == 0:
        return None
    distance = np.linalg.norm(pred.position_enu_m[near] - target, axis=1)
    return float(pred.t_s[near[int(np.argmin(distance))]])


# -------------------------------------------------------------------------------------------- plots
def _png(fig: Figure) -> bytes:
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def _continuous_yaw(
    pred_t: FloatArray, pred_yaw_deg: FloatArray, yaw_t: FloatArray, yaw_deg: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """Both yaws unwrapped for plotting, the flown one moved by whole turns onto the predicted one, so
    a heading near north does not flicker between 0 and 360 and the gap between the curves is the error."""
    pred_unwrapped = _unwrapped_deg(pred_yaw_deg)
    flown_unwrapped = _unwrapped_deg(yaw_deg)
    inside = (yaw_t >= pred_t[0]) & (yaw_t <= pred_t[-1])
    if inside.any():
        gap = np.median(flown_unwrapped[inside] - np.interp(yaw_t[inside], pred_t, pred_unwrapped))
        flown_unwrapped = flown_unwrapped - 360.0 * np.round(gap / 360.0)
    return pred_unwrapped, flown_unwrapped


@dataclass(frozen=True)
class _PlotData:
    title: str
    alignment: str
    pred_t: FloatArray
    pred_enu: FloatArray
    pred_yaw: FloatArray
    pred_speed: FloatArray
    flown_t: FloatArray  # on the prediction's clock (shifted)
    flown_enu: FloatArray
    flown_speed: FloatArray
    yaw_t: FloatArray | None
    yaw: FloatArray | None
    waypoints_enu: FloatArray
    error_t: FloatArray
    error_enu: FloatArray


def _plots(d: _PlotData) -> dict[str, bytes]:
    files: dict[str, bytes] = {}

    fig = Figure(figsize=(13, 10))
    fig.suptitle(f"{d.title}: trajectory, predicted vs flown (ENU at take-off)")
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    ax3.plot(*d.flown_enu.T, color=FLOWN_COLOR, label="flown", lw=1.0)
    ax3.plot(*d.pred_enu.T, color=PREDICTED_COLOR, label="predicted", lw=1.4)
    ax3.scatter(*d.waypoints_enu.T, color="k", s=6, label="waypoints")
    ax3.set_xlabel("east (m)")
    ax3.set_ylabel("north (m)")
    ax3.set_zlabel("up (m)")
    ax3.set_title("3D view")
    ax3.legend(loc="upper left", fontsize=8)
    for n, (i, j, name) in enumerate(
        ((0, 1, "top view"), (0, 2, "side view, looking north"), (1, 2, "side view, looking west"))
    ):
        ax = fig.add_subplot(2, 2, n + 2)
        ax.plot(d.flown_enu[:, i], d.flown_enu[:, j], color=FLOWN_COLOR, label="flown", lw=1.0)
        ax.plot(
            d.pred_enu[:, i], d.pred_enu[:, j], color=PREDICTED_COLOR, label="predicted", lw=1.4, zorder=3
        )
        ax.scatter(d.waypoints_enu[:, i], d.waypoints_enu[:, j], color="k", s=6, label="waypoints", zorder=3)
        ax.set_xlabel(("east", "north", "up")[i] + " (m)")
        ax.set_ylabel(("east", "north", "up")[j] + " (m)")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.set_title(name)
        ax.legend(fontsize=8)
    fig.tight_layout()
    files[PLOT_FILES[0]] = _png(fig)

    fig = Figure(figsize=(13, 8))
    fig.suptitle(f"{d.title}: x, y, altitude and yaw over time ({d.alignment})")
    for n, (label, j) in enumerate(
        (("x: east (m)", 0), ("y: north (m)", 1), ("altitude above take-off (m)", 2))
    ):
        ax = fig.add_subplot(2, 2, n + 1)
        ax.plot(d.flown_t, d.flown_enu[:, j], color=FLOWN_COLOR, label="flown", lw=1.0)
        ax.plot(d.pred_t, d.pred_enu[:, j], color=PREDICTED_COLOR, label="predicted", lw=1.4, zorder=3)
        ax.set_xlabel("time since lift-off (s)")
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    ax = fig.add_subplot(2, 2, 4)
    if d.yaw_t is not None and d.yaw is not None:
        pred_yaw, flown_yaw = _continuous_yaw(d.pred_t, d.pred_yaw, d.yaw_t, d.yaw)
        ax.plot(d.yaw_t, flown_yaw, color=FLOWN_COLOR, label="flown", lw=1.0)
    else:
        pred_yaw = _unwrapped_deg(d.pred_yaw)
        ax.text(0.5, 0.5, "no flown yaw recorded", transform=ax.transAxes, ha="center")
    ax.plot(d.pred_t, pred_yaw, color=PREDICTED_COLOR, label="predicted", lw=1.4, zorder=3)
    ax.set_xlabel("time since lift-off (s)")
    ax.set_ylabel("yaw, compass (deg, unwrapped)")
    ax.yaxis.set_major_locator(matplotlib.ticker.MultipleLocator(90))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    files[PLOT_FILES[1]] = _png(fig)

    fig = Figure(figsize=(11, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    ax.plot(d.flown_t, d.flown_speed, color=FLOWN_COLOR, label="flown", lw=1.0)
    ax.plot(d.pred_t, d.pred_speed, color=PREDICTED_COLOR, label="predicted", lw=1.4, zorder=3)
    ax.set_title(f"{d.title}: groundspeed over time ({d.alignment})")
    ax.set_xlabel("time since lift-off (s)")
    ax.set_ylabel("groundspeed (m/s)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    files[PLOT_FILES[2]] = _png(fig)

    fig = Figure(figsize=(11, 4.5))
    ax = fig.add_subplot(1, 1, 1)
    for j, (name, color) in enumerate((("east", "tab:red"), ("north", "tab:green"), ("up", "tab:purple"))):
        ax.plot(d.error_t, d.error_enu[:, j], color=color, label=f"{name} error", lw=1.0)
    ax.plot(d.error_t, np.linalg.norm(d.error_enu, axis=1), color="k", label="3D distance", lw=1.0)
    ax.set_title(f"{d.title}: position error over time (flown - predicted, after alignment)")
    ax.set_xlabel("time since lift-off (s)")
    ax.set_ylabel("error (m)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    fig.tight_layout()
    files[PLOT_FILES[3]] = _png(fig)
    return files


# ----------------------------------------------------------------------------------------- evaluate
def _check_mission(pred: PredictedFlight, flown: FlownTrack, recording: Path, warnings: list[str]) -> None:
    wanted = pred.plan.mission_id
    recorded = flown.metadata.get("mission_id")
    if recorded is not None and recorded != wanted:
        raise InputError(
            f"recording {recording} is of mission {recorded}, the prediction "
            f"{pred.directory} of mission {wanted}"
        )
    if recorded is None:
        if flown.status_mission_ids and wanted not in flown.status_mission_ids:
            raise InputError(
                f"recording {recording}: vehicle {flown.vehicle_id} flew mission(s) "
                f"{', '.join(sorted(flown.status_mission_ids))}, the prediction {pred.directory} "
                f"is of mission {wanted}"
            )
        if not flown.status_mission_ids:
            warnings.append(f"the recording does not name its mission; assumed to be {wanted}")


def _predicted_crossings(pred: PredictedFlight, threshold_m: float) -> tuple[float, float]:
    """(when the prediction rises through ``threshold_m``,
    the time from its last descent through it to the end)."""
    up = pred.position_enu_m[:, 2]
    rise = detect_liftoff(pred.t_s, up, threshold_m, min_airborne_s=0.0)
    if rise is None:
        first = np.flatnonzero(up > threshold_m)
        if first.size == 0:
            raise InputError(
                f"prediction {pred.directory}: trajectory.csv never climbs above {threshold_m} m"
            )
        rise = float(pred.t_s[first[0]])  # the CSV starts above it: no measurable lag
    down = detect_touchdown(pred.t_s, up - up[-1], threshold_m, after_s=rise)
    tail = pred.duration_s - down if down is not None else 0.0
    return rise, max(tail, 0.0)


def evaluate(
    recording: Path,
    prediction_dir: Path,
    out_dir: Path,
    *,
    vehicle_id: str | None = None,
    liftoff_threshold_m: float = 0.3,
    max_offset_s: float = 10.0,
) -> EvaluationReport:
    """Compare a recorded flight with its prediction; write ``evaluation.json`` and the PNGs into ``out_dir``.

    Parameters
    ----------
    recording
        The flight's MCAP recording (a cut one works: every complete chunk is used), or a PX4 flight
        log (``.ulg``: PX4's own estimate, :func:`load_flown_ulog`).
    prediction_dir
        The ``mds calc`` output folder: ``trajectory.csv`` and ``flight_plan.json`` (required),
        ``summary.json`` and ``measurement_plan.json`` (used if present).
    out_dir
        Where the report and plots go (created; files written all or nothing).
    vehicle_id
        The recorded vehicle; default: the recording's metadata, else its only vehicle with positions.
    liftoff_threshold_m
        Height above the ground level (m) that marks lift-off and touch-down.
    max_offset_s
        Bound of the time-offset refinement after lift-off alignment (s); 0 disables it.

    Raises
    ------
    InputError
        Missing or malformed inputs, a recording of another mission, no lift-off in the recording, or a
        prediction split into several battery flights. Nothing is written then.
    """
    recording, prediction_dir, out_dir = Path(recording), Path(prediction_dir), Path(out_dir)
    if liftoff_threshold_m <= 0 or max_offset_s < 0:
        raise InputError(
            f"liftoff_threshold_m must be > 0 (got {liftoff_threshold_m}) and max_offset_s >= 0 "
            f"(got {max_offset_s})"
        )
    pred = load_prediction(prediction_dir)
    if pred.summary is not None and len(pred.summary.flights) > 1:
        raise InputError(
            f"prediction {prediction_dir}: the mission is split into {len(pred.summary.flights)} "
            "battery flights; trajectory.csv is the plan flown in one go and cannot be compared "
            "with one of them"
        )
    origin = pred.plan.origin
    frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m)
    if recording.suffix.lower() == ".ulg":
        flown = load_flown_ulog(recording, frame)
    else:
        flown = load_flown(recording, frame, vehicle_id=vehicle_id)
    warnings: list[str] = list(flown.notes)
    _check_mission(pred, flown, recording, warnings)
    if not flown.complete:
        warnings.append("the recording was not finished (no footer): evaluated up to its last complete chunk")
    if flown.status_count == 0:
        warnings.append("no vehicle status recorded: lift-off searched from the first position")

    # --- lift-off and touch-down on the vehicle clock
    t, h_home = flown.time_s, flown.altitude_above_home_m
    before = t <= (flown.armed_time_s if flown.armed_time_s is not None else t[0] + 1.0)
    ground_window = before & (t >= (t[before][-1] if before.any() else t[0]) - GROUND_WINDOW_S)
    ground = float(np.median(h_home[ground_window])) if ground_window.any() else float(h_home[0])
    if ground > 1.0:  # on the ground the altitude above home is about 0 by definition of home
        raise InputError(
            f"recording {recording}: vehicle {flown.vehicle_id} is already {ground:.1f} m above "
            "home before arming (or at its first positions); the lift-off is not recorded"
        )
    rise_s, tail_s = _predicted_crossings(pred, liftoff_threshold_m)
    crossing = detect_liftoff(t, h_home - ground, liftoff_threshold_m, after_s=flown.armed_time_s)
    if crossing is None:
        raise InputError(
            f"recording {recording}: vehicle {flown.vehicle_id} never rose {liftoff_threshold_m} m "
            f"above its ground level (highest {np.max(h_home) - ground:.2f} m); no lift-off to align"
        )
    liftoff = crossing - rise_s
    landing_level = ground + float(pred.position_enu_m[-1, 2])
    down = detect_touchdown(t, h_home - landing_level, liftoff_threshold_m, after_s=crossing)
    touchdown = down + tail_s if down is not None else None
    if touchdown is None:
        warnings.append(
            f"the recording ends airborne {t[-1] - liftoff:.1f} s after lift-off "
            f"({h_home[-1] - ground:.1f} m above ground): no touch-down, no flown duration"
        )

    # --- offset refinement and errors, at the flown samples (prediction clock: t - shift)
    duration_s = pred.duration_s
    since = t - liftoff
    searched = (since >= 0) & (since <= duration_s)  # the same samples for every shift
    if np.count_nonzero(searched) < 10:
        raise InputError(
            f"recording {recording}: only {np.count_nonzero(searched)} position(s) of vehicle "
            f"{flown.vehicle_id} fall within the predicted flight; too few to compare"
        )
    offset = 0.0
    if max_offset_s > 0:
        offset, _, _ = search_time_offset(
            since[searched],
            flown.position_enu_m[searched],
            pred.t_s,
            pred.position_enu_m,
            max_offset_s=max_offset_s,
        )
    at_bound = max_offset_s > 0 and abs(offset) >= max_offset_s - _OFFSET_GRID_S / 2
    if at_bound:
        warnings.append(
            f"the best time offset lies on the search bound ({offset:+.2f} s): the flown timing "
            f"differs from the prediction by more than {max_offset_s:g} s"
        )
    plain = (since >= 0) & (since <= duration_s)
    liftoff_only = flown.position_enu_m[plain] - _interp_rows(since[plain], pred.t_s, pred.position_enu_m)
    rms_liftoff = float(np.sqrt(np.mean(np.sum(liftoff_only**2, axis=1))))
    shift = liftoff + offset
    t_pred = t - shift
    compared = (t_pred >= 0) & (t_pred <= duration_s)
    compared_t = t_pred[compared]
    err = flown.position_enu_m[compared] - _interp_rows(compared_t, pred.t_s, pred.position_enu_m)
    t_from, t_to = float(compared_t[0]), float(compared_t[-1])

    # --- yaw and groundspeed
    yaw_errors = None
    pred_yaw_unwrapped = _unwrapped_deg(pred.yaw_deg)
    if flown.yaw_time_s is not None and flown.yaw_deg is not None:
        yt = flown.yaw_time_s - shift
        keep = (yt >= 0) & (yt <= duration_s)
        dyaw = wrap_deg_180(flown.yaw_deg[keep] - np.interp(yt[keep], pred.t_s, pred_yaw_unwrapped))
        if dyaw.size:
            yaw_errors = YawErrors(
                rms_deg=_r(np.sqrt(np.mean(dyaw**2)), 3),
                max_abs_deg=_r(np.max(np.abs(dyaw)), 3),
                mean_deg=_r(np.mean(dyaw), 3),
                source=flown.yaw_source or "",
            )
    if yaw_errors is None:
        warnings.append("no attitude nor heading recorded during the flight: no yaw comparison")
    flown_speed = np.hypot(flown.velocity_ned_m_s[:, 0], flown.velocity_ned_m_s[:, 1])
    pred_speed = np.hypot(pred.velocity_enu_m_s[:, 0], pred.velocity_enu_m_s[:, 1])
    dspeed = flown_speed[compared] - np.interp(compared_t, pred.t_s, pred_speed)
    speed = SpeedErrors(
        rms_m_s=_r(np.sqrt(np.mean(dspeed**2))),
        max_abs_m_s=_r(np.max(np.abs(dspeed))),
        mean_m_s=_r(np.mean(dspeed)),
        flown_max_m_s=_r(np.max(flown_speed[compared])),
        predicted_max_m_s=_r(np.max(pred_speed)),
    )

    # --- per inspection waypoint
    waypoint_errors: list[WaypointError] = []
    skipped = 0
    for wp in pred.plan.waypoints:
        if wp.role != "inspection":
            continue
        t_wp = _waypoint_time(pred, wp.index)
        if t_wp is None or not t_from <= t_wp <= t_to:
            skipped += 1
            continue
        target = np.asarray(wp.position_enu_m)
        k = int(np.argmin(np.abs(t - (t_wp + shift))))  # the flown sample closest in time
        flown_time = float(t[k])
        e = (
            flown.position_enu_m[k]
            - _interp_rows(np.asarray([flown_time - shift]), pred.t_s, pred.position_enu_m)[0]
        )
        near = (t >= flown_time - wp.hover_s / 2 - 5.0) & (t <= flown_time + wp.hover_s / 2 + 5.0)
        closest = (
            float(np.min(np.linalg.norm(flown.position_enu_m[near] - target, axis=1)))
            if near.any()
            else float(np.linalg.norm(e))
        )
        yaw_err = None
        if flown.yaw_time_s is not None and flown.yaw_deg is not None:
            j = int(np.argmin(np.abs(flown.yaw_time_s - flown_time)))
            yaw_err = _r(wrap_deg_180(flown.yaw_deg[j] - wp.yaw_deg), 3)
        waypoint_errors.append(
            WaypointError(
                index=wp.index,
                inspection_id=wp.inspection_id,
                predicted_from_liftoff_s=_r(t_wp, 3),
                flown_vehicle_time_s=_r(flown_time, 3),
                error_enu_m=(_r(e[0]), _r(e[1]), _r(e[2])),
                error_m=_r(np.linalg.norm(e)),
                closest_approach_m=_r(closest),
                yaw_error_deg=yaw_err,
            )
        )
    if skipped:
        warnings.append(
            f"{skipped} inspection waypoint(s) outside the compared time window were not evaluated"
        )

    # --- take-off point, duration, measurements
    on_ground = (t <= liftoff) & (t >= liftoff - 2.0)
    takeoff_enu = (
        np.median(flown.position_enu_m[on_ground], axis=0)
        if on_ground.any()
        else _interp_rows(np.asarray([liftoff]), t, flown.position_enu_m)[0]
    )
    takeoff_offset = takeoff_enu - np.asarray(pred.plan.waypoints[0].position_enu_m)
    if np.hypot(takeoff_offset[0], takeoff_offset[1]) > 3.0:
        warnings.append(
            f"the vehicle took off {np.hypot(takeoff_offset[0], takeoff_offset[1]):.1f} m from the "
            "planned take-off point: the position errors include that offset"
        )
    predicted_s = duration_s
    flown_s = touchdown - liftoff if touchdown is not None else None
    duration = DurationComparison(
        predicted_s=_r(predicted_s, 3),
        flown_s=None if flown_s is None else _r(flown_s, 3),
        error_s=None if flown_s is None else _r(flown_s - predicted_s, 3),
        error_percent=None
        if flown_s is None or predicted_s <= 0
        else _r(100 * (flown_s - predicted_s) / predicted_s, 3),
    )
    planned = pred.measurement_plan.total_captures if pred.measurement_plan is not None else None
    taken = max(flown.camera_captures, flown.controller_measurements)
    measurements = MeasurementComparison(
        planned_captures=planned,
        camera_captures=flown.camera_captures,
        camera_captures_failed=flown.camera_failures,
        controller_measurements=flown.controller_measurements,
        captured_fraction=_r(taken / planned) if planned else None,
    )
    if planned is None:
        warnings.append("no measurement_plan.json in the prediction: planned captures unknown")

    alignment = TimeAlignment(
        liftoff_vehicle_time_s=_r(liftoff, 3),
        touchdown_vehicle_time_s=None if touchdown is None else _r(touchdown, 3),
        armed_vehicle_time_s=None if flown.armed_time_s is None else _r(flown.armed_time_s, 3),
        liftoff_threshold_m=liftoff_threshold_m,
        ground_altitude_above_home_m=_r(ground),
        time_offset_s=_r(offset, 3),
        offset_search_s=max_offset_s,
        offset_at_bound=at_bound,
        position_rms_at_liftoff_alignment_m=_r(rms_liftoff),
        compared_from_s=_r(t_from, 3),
        compared_to_s=_r(t_to, 3),
        compared_samples=len(compared_t),
    )
    flight_index = flown.metadata.get("flight_index")
    title = f"mission {pred.plan.mission_id}, vehicle {flown.vehicle_id}"
    plot_t = t - shift
    plot_yaw_t = None if flown.yaw_time_s is None else flown.yaw_time_s - shift
    files: dict[str, bytes | str] = dict(
        _plots(
            _PlotData(
                title=title,
                alignment=f"flown aligned at lift-off, then shifted {offset:+.2f} s",
                pred_t=pred.t_s,
                pred_enu=pred.position_enu_m,
                pred_yaw=pred.yaw_deg,
                pred_speed=pred_speed,
                flown_t=plot_t,
                flown_enu=flown.position_enu_m,
                flown_speed=flown_speed,
                yaw_t=plot_yaw_t,
                yaw=flown.yaw_deg,
                waypoints_enu=np.asarray([w.position_enu_m for w in pred.plan.waypoints]),
                error_t=compared_t,
                error_enu=err,
            )
        )
    )
    report = EvaluationReport(
        mission_id=pred.plan.mission_id,
        vehicle_id=flown.vehicle_id,
        recording=str(recording),
        prediction_dir=str(prediction_dir),
        recording_complete=flown.complete,
        flight_index=int(flight_index) if flight_index is not None and flight_index.isdigit() else None,
        alignment=alignment,
        duration=duration,
        position=_position_errors(err),
        yaw=yaw_errors,
        groundspeed=speed,
        takeoff_offset_enu_m=(_r(takeoff_offset[0]), _r(takeoff_offset[1]), _r(takeoff_offset[2])),
        waypoints=tuple(waypoint_errors),
        measurements=measurements,
        plots=tuple(files),
        warnings=tuple(warnings),
    )
    files[REPORT_FILE] = report.model_dump_json(indent=2) + "\n"
    write_files_atomically(out_dir, files)
    return report


def describe(report: EvaluationReport) -> list[str]:
    """The report in a few lines for a terminal (what ``mds evaluate`` prints)."""
    a, d, p = report.alignment, report.duration, report.position
    lines = [
        f"mission {report.mission_id}, vehicle {report.vehicle_id}: "
        f"lift-off at {a.liftoff_vehicle_time_s:.2f} s vehicle time, "
        f"time offset {a.time_offset_s:+.2f} s (searched ±{a.offset_search_s:g} s)",
        "duration: predicted {:.1f} s, flown {}".format(
            d.predicted_s,
            "unknown (no touch-down)"
            if d.flown_s is None
            else f"{d.flown_s:.1f} s ({d.error_s:+.1f} s, {d.error_percent:+.1f} %)",
        ),
        f"position RMS: east {p.east.rms_m:.2f} m, north {p.north.rms_m:.2f} m, up {p.up.rms_m:.2f} m, "
        f"3D {p.rms_3d_m:.2f} m (max {p.max_3d_m:.2f} m; {a.position_rms_at_liftoff_alignment_m:.2f} m "
        "without the offset)",
    ]
    if report.yaw is not None:
        lines.append(f"yaw: RMS {report.yaw.rms_deg:.1f} deg, max {report.yaw.max_abs_deg:.1f} deg")
    lines.append(f"groundspeed: RMS error {report.groundspeed.rms_m_s:.2f} m/s")
    if report.waypoints:
        worst = max(report.waypoints, key=lambda w: w.error_m)
        lines.append(
            f"{len(report.waypoints)} inspection waypoints: mean error "
            f"{np.mean([w.error_m for w in report.waypoints]):.2f} m, worst {worst.error_m:.2f} m "
            f"at waypoint {worst.index}"
        )
    m = report.measurements
    lines.append(
        f"measurements: {m.camera_captures} camera captures ({m.camera_captures_failed} failed), "
        f"{m.controller_measurements} controller measurements, planned "
        f"{'unknown' if m.planned_captures is None else m.planned_captures}"
    )
    lines.extend(f"warning: {w}" for w in report.warnings)
    return lines
