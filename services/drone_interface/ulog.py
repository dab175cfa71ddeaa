"""A PX4 flight log (ULog) as the flown side of an evaluation: what the vehicle's own log says it did.

PX4 logs every uORB topic on its own clock (``timestamp``, microseconds since boot; in SITL lockstep that
clock runs at the speed factor). The track is read from:

* ``vehicle_global_position``: latitude, longitude, altitude AMSL (the estimate PX4 flies on);
* ``vehicle_local_position``: velocity NED and heading, interpolated onto the global samples;
* ``home_position``: the altitude above home, each home held until the next (as PX4's
  ``GLOBAL_POSITION_INT.relative_alt`` does);
* ``vehicle_status``: the first arming (``arming_state`` 2);
* ``vehicle_global_position_groundtruth`` (SITL only): the simulated airframe's true position, kept
  beside the estimate when present.

``mission_result`` gives when each mission item became current (``seq_current``), for per-leg checks.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from shared.errors import InputError

__all__ = ["UlogTrack", "read_ulog"]

FloatArray = NDArray[np.float64]
_ARMED = 2  # vehicle_status.arming_state ARMING_STATE_ARMED
_TOPICS = ["vehicle_global_position", "vehicle_local_position", "home_position", "vehicle_status",
           "vehicle_global_position_groundtruth", "mission_result"]


@dataclass(frozen=True)
class UlogTrack:
    """One PX4 flight: ``(N,)`` / ``(N, 3)`` arrays on PX4's clock (s since boot)."""

    time_s: FloatArray
    geodetic: FloatArray  # (N, 3) latitude, longitude (deg), altitude AMSL (m)
    altitude_above_home_m: FloatArray
    velocity_ned_m_s: FloatArray
    heading_deg: FloatArray  # compass, [0, 360)
    armed_time_s: float | None
    truth_time_s: FloatArray | None
    truth_geodetic: FloatArray | None
    item_started_s: dict[int, float]
    """Mission sequence number -> when it first became the current item."""
    software: str


def _software(info: dict[str, object]) -> str:
    """PX4's version from the log's info (``ver_sw_release``: major, minor, patch, type bytes)."""
    release = info.get("ver_sw_release")
    if isinstance(release, int) and release > 0:
        kind = {255: "", 192: " rc", 128: " beta", 64: " alpha", 0: " dev"}.get(release & 0xFF, "")
        return f"PX4 v{release >> 24}.{(release >> 16) & 0xFF}.{(release >> 8) & 0xFF}{kind}"
    return f"PX4 {info.get('ver_sw', 'unknown version')}"


def read_ulog(path: Path | str) -> UlogTrack:
    """Read a PX4 ULog (``pyulog``); :class:`InputError` naming what is missing or unreadable."""
    from pyulog import ULog  # a large import, needed only here

    path = Path(path)
    if not path.is_file():
        raise InputError(f"ULog {path}: no such file")
    try:
        log = ULog(str(path), _TOPICS)
    except Exception as exc:  # pyulog raises bare exceptions on a file that is not a ULog
        raise InputError(f"ULog {path}: not a readable PX4 log ({exc})") from exc
    topics = {d.name: d.data for d in log.data_list if d.multi_id == 0}
    for needed in ("vehicle_global_position", "vehicle_local_position"):
        if needed not in topics:
            raise InputError(f"ULog {path}: no {needed} topic (logged topics: {', '.join(sorted(topics))})")
    g = topics["vehicle_global_position"]
    t = g["timestamp"] * 1e-6
    _, keep = np.unique(t, return_index=True)
    t = t[keep]
    if len(t) < 2:
        raise InputError(f"ULog {path}: {len(t)} global position sample(s); at least 2 are needed")
    geodetic = np.column_stack([g["lat"][keep], g["lon"][keep], g["alt"][keep]]).astype(float)
    local = topics["vehicle_local_position"]
    tl = local["timestamp"] * 1e-6
    vel = np.column_stack([np.interp(t, tl, local[k]) for k in ("vx", "vy", "vz")])
    heading = np.degrees(np.interp(t, tl, np.unwrap(local["heading"]))) % 360.0
    home = topics.get("home_position")
    if home is not None and len(home["timestamp"]):
        # home is a value that holds until PX4 publishes the next one (it sets home at arming and again
        # after landing): a step, never a line between updates, which would tilt the whole flight
        home_t = home["timestamp"] * 1e-6
        held = np.clip(np.searchsorted(home_t, t, side="right") - 1, 0, len(home_t) - 1)
        home_alt = np.asarray(home["alt"], dtype=float)[held]
    else:
        home_alt = np.full_like(t, geodetic[0, 2])
    armed_time = None
    status = topics.get("vehicle_status")
    if status is not None:
        armed = np.flatnonzero(status["arming_state"] == _ARMED)
        armed_time = float(status["timestamp"][armed[0]] * 1e-6) if armed.size else None
    truth_t = truth = None
    gt = topics.get("vehicle_global_position_groundtruth")
    if gt is not None and len(gt["timestamp"]) >= 2:
        truth_t = gt["timestamp"] * 1e-6
        truth = np.column_stack([gt["lat"], gt["lon"], gt["alt"]]).astype(float)
    started: dict[int, float] = {}
    result = topics.get("mission_result")
    if result is not None:
        for ts, seq in zip(result["timestamp"], result["seq_current"], strict=True):
            started.setdefault(int(seq), float(ts) * 1e-6)
    software = _software(log.msg_info_dict)
    return UlogTrack(time_s=t, geodetic=geodetic, altitude_above_home_m=geodetic[:, 2] - home_alt,
                     velocity_ned_m_s=vel, heading_deg=heading, armed_time_s=armed_time, truth_time_s=truth_t,
                     truth_geodetic=truth, item_started_s=started, software=software)
