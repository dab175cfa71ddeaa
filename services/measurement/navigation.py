"""Onboard navigation filter: Kalman fusion of GPS position, velocity and attitude, with integrity gates.

What it fuses, honestly: the bus carries no raw IMU stream. What arrives is the autopilot's position
fix (``VehiclePosition``: WGS-84 position and NED velocity) and its attitude (``VehicleAttitude``).
So the filter is

* a translational **constant-velocity Kalman filter** in the mission's local ENU frame, state layout
  ``x = [east_m, north_m, up_m, v_east_m_s, v_north_m_s, v_up_m_s]``, driven by white acceleration noise
  of spectral density ``accel_psd`` ((m/s^2)^2/Hz); the GPS position and the velocity (the autopilot's
  inertially aided estimate, our "IMU side") are two separate measurement updates;
* a **yaw filter** ``[yaw_deg, yaw_rate_deg_s]`` (constant rate) on the attitude's yaw, with wrapped
  innovations; roll and pitch are passed through after a plausibility check.

Integrity tests (paper 3.5, "discard inertial and GPS measurement outliers"): every update is gated on
its normalised innovation squared ``y' S^-1 y`` against the chi-square quantile of probability
``gate_probability`` (3 degrees of freedom for position and velocity, 1 for yaw); a failing sample is
rejected and reported, the state untouched. After ``max_consecutive_rejections`` rejected positions in
a row (the vehicle really is elsewhere, or the filter diverged) the filter restarts from the fix.
Samples older than the previous one of their stream are refused (``time_backwards``); a gap longer than
``max_gap_s`` restarts the filter (``filter_reset``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

from shared.geodesy import LocalFrame, ned_to_enu, wrap_deg_180, wrap_deg_360
from shared.messages.telemetry import VehiclePosition
from shared.messages.vehicle import VehicleAttitude

__all__ = ["FilterConfig", "NavEvent", "NavSolution", "NavigationFilter"]

FloatArray = NDArray[np.float64]

_POS = slice(0, 3)
_VEL = slice(3, 6)


@dataclass(frozen=True)
class FilterConfig:
    """Noise model and integrity limits (1-sigma values; metres, seconds, degrees)."""

    gps_horizontal_std_m: float = 1.0
    gps_vertical_std_m: float = 1.5
    velocity_std_m_s: float = 0.3
    accel_psd: float = 1.0
    """White acceleration spectral density, (m/s^2)^2 per Hz: how manoeuvrable the vehicle is."""
    yaw_std_deg: float = 2.0
    yaw_accel_psd: float = 400.0
    """White yaw-acceleration spectral density, (deg/s^2)^2 per Hz."""
    gate_probability: float = 0.999
    max_consecutive_rejections: int = 5
    max_gap_s: float = 2.0
    max_tilt_deg: float = 60.0
    """Roll or pitch beyond this is an implausible attitude sample."""


@dataclass(frozen=True)
class NavEvent:
    """What happened to one sample: ``accepted``, or a warning code and a sentence."""

    code: str
    detail: str
    time_s: float


@dataclass(frozen=True)
class NavSolution:
    """The filtered state at ``time_s``: ENU position (m), velocity (m/s), yaw (deg), uncertainties."""

    time_s: float
    position_enu_m: FloatArray
    velocity_enu_m_s: FloatArray
    position_cov_m2: FloatArray
    yaw_deg: float | None
    roll_deg: float | None
    pitch_deg: float | None

    @property
    def speed_m_s(self) -> float:
        return float(np.linalg.norm(self.velocity_enu_m_s))

    @property
    def horizontal_std_m(self) -> float:
        return float(math.sqrt(max(0.0, 0.5 * (self.position_cov_m2[0, 0] + self.position_cov_m2[1, 1]))))


@dataclass
class _Yaw:
    x: FloatArray = field(default_factory=lambda: np.zeros(2))
    p: FloatArray = field(default_factory=lambda: np.zeros((2, 2)))
    time_s: float | None = None


class NavigationFilter:
    """GPS + velocity + attitude fusion in the local ENU frame ``frame`` (see the module docstring).

    Feed it with :meth:`update_position` and :meth:`update_attitude`; each returns the events of that
    sample (empty when accepted without remark). :attr:`solution` is ``None`` until the first fix.
    """

    def __init__(self, frame: LocalFrame, config: FilterConfig | None = None) -> None:
        self.frame = frame
        self.config = config or FilterConfig()
        c = self.config
        self._gate3 = float(chi2.ppf(c.gate_probability, 3))
        self._gate1 = float(chi2.ppf(c.gate_probability, 1))
        self._r_pos = np.diag([c.gps_horizontal_std_m**2, c.gps_horizontal_std_m**2, c.gps_vertical_std_m**2])
        self._r_vel = np.eye(3) * c.velocity_std_m_s**2
        self.x: FloatArray | None = None
        self.p: FloatArray = np.zeros((6, 6))
        self.time_s: float | None = None
        self._last_position_s: float | None = None
        self._last_attitude_s: float | None = None
        self._rejections = 0
        self._yaw = _Yaw()
        self._roll_deg: float | None = None
        self._pitch_deg: float | None = None
        self.accepted = {"position": 0, "velocity": 0, "attitude": 0}
        self.rejected = {"position": 0, "velocity": 0, "attitude": 0, "time_backwards": 0}

    # ------------------------------------------------------------------------------------ state

    @property
    def solution(self) -> NavSolution | None:
        if self.x is None or self.time_s is None:
            return None
        return NavSolution(
            time_s=self.time_s,
            position_enu_m=self.x[_POS].copy(),
            velocity_enu_m_s=self.x[_VEL].copy(),
            position_cov_m2=self.p[_POS, _POS].copy(),
            yaw_deg=float(wrap_deg_360(self._yaw.x[0])) if self._yaw.time_s is not None else None,
            roll_deg=self._roll_deg,
            pitch_deg=self._pitch_deg,
        )

    def _init(self, time_s: float, z_pos: FloatArray, z_vel: FloatArray) -> None:
        self.x = np.concatenate([z_pos, z_vel])
        self.p = np.zeros((6, 6))
        self.p[_POS, _POS] = self._r_pos
        self.p[_VEL, _VEL] = self._r_vel
        self.time_s = time_s
        self._rejections = 0

    def _predict(self, time_s: float) -> None:
        assert self.x is not None and self.time_s is not None
        dt = time_s - self.time_s
        if dt <= 0.0:
            return
        f = np.eye(6)
        f[_POS, _VEL] = np.eye(3) * dt
        q = self.config.accel_psd
        i3 = np.eye(3)
        qm = np.block([[i3 * dt**3 / 3.0, i3 * dt**2 / 2.0], [i3 * dt**2 / 2.0, i3 * dt]]) * q
        self.x = f @ self.x
        self.p = f @ self.p @ f.T + qm
        self.time_s = time_s

    def _gated_update(self, h: FloatArray, z: FloatArray, r: FloatArray, gate: float) -> tuple[bool, float]:
        """Kalman update with an innovation gate (Joseph form); returns (accepted, NIS)."""
        assert self.x is not None
        y = z - h @ self.x
        s = h @ self.p @ h.T + r
        nis = float(y @ np.linalg.solve(s, y))
        if not math.isfinite(nis) or nis > gate:
            return False, nis
        k = self.p @ h.T @ np.linalg.inv(s)
        self.x = self.x + k @ y
        i_kh = np.eye(6) - k @ h
        self.p = i_kh @ self.p @ i_kh.T + k @ r @ k.T
        return True, nis

    # ---------------------------------------------------------------------------------- updates

    def position_to_enu(self, sample: VehiclePosition) -> FloatArray:
        """The fix in the local frame (m); up is from the AMSL altitude and the frame's origin."""
        return self.frame.geodetic_to_enu([sample.latitude_deg, sample.longitude_deg, sample.altitude_amsl_m])

    def update_position(self, sample: VehiclePosition) -> list[NavEvent]:
        """Fuse one position fix (position, then velocity); return what was rejected or reset."""
        t = sample.time_s
        if self._last_position_s is not None and t < self._last_position_s:
            self.rejected["time_backwards"] += 1
            return [
                NavEvent(
                    "time_backwards",
                    f"position sample {sample.seq} at t={t:.3f} s is older than "
                    f"the previous one (t={self._last_position_s:.3f} s): dropped",
                    t,
                )
            ]
        z_pos = self.position_to_enu(sample)
        z_vel = ned_to_enu(np.asarray(sample.velocity_ned_m_s, dtype=float))
        events: list[NavEvent] = []
        if sample.heading_deg is not None and self._last_attitude_s is None:  # no attitude stream (yet)
            yaw_event = self._fuse_yaw(t, sample.heading_deg, f"heading of position sample {sample.seq}")
            events += [yaw_event] if yaw_event is not None else []
        if self.x is None or self.time_s is None:
            self._init(t, z_pos, z_vel)
            self._last_position_s = t
            self.accepted["position"] += 1
            return events
        if t - self.time_s > self.config.max_gap_s:
            events.append(
                NavEvent(
                    "filter_reset",
                    f"no position for {t - self.time_s:.1f} s "
                    f"(limit {self.config.max_gap_s:g} s): filter restarted from the fix",
                    t,
                )
            )
            self._init(t, z_pos, z_vel)
            self._last_position_s = t
            self.accepted["position"] += 1
            return events
        self._last_position_s = t
        self._predict(max(t, self.time_s))
        h_pos = np.zeros((3, 6))
        h_pos[:, _POS] = np.eye(3)
        ok, nis = self._gated_update(h_pos, z_pos, self._r_pos, self._gate3)
        if ok:
            self._rejections = 0
            self.accepted["position"] += 1
        else:
            self._rejections += 1
            self.rejected["position"] += 1
            miss = float(np.linalg.norm(z_pos - self.x[_POS]))
            events.append(
                NavEvent(
                    "gps_outlier",
                    f"position sample {sample.seq} is {miss:.1f} m from the "
                    f"estimate (NIS {nis:.1f} > gate {self._gate3:.1f}): rejected",
                    t,
                )
            )
            if self._rejections >= self.config.max_consecutive_rejections:
                events.append(
                    NavEvent(
                        "filter_reset",
                        f"{self._rejections} consecutive position fixes "
                        "rejected: filter restarted from the fix",
                        t,
                    )
                )
                self._init(t, z_pos, z_vel)
                return events
        h_vel = np.zeros((3, 6))
        h_vel[:, _VEL] = np.eye(3)
        ok, nis = self._gated_update(h_vel, z_vel, self._r_vel, self._gate3)
        if ok:
            self.accepted["velocity"] += 1
        else:
            self.rejected["velocity"] += 1
            events.append(
                NavEvent(
                    "inertial_outlier",
                    f"velocity of sample {sample.seq} "
                    f"{np.round(z_vel, 2).tolist()} m/s ENU fails the gate "
                    f"(NIS {nis:.1f} > {self._gate3:.1f}): rejected",
                    t,
                )
            )
        return events

    def _seed_yaw(self, t: float, yaw_deg: float) -> None:
        c = self.config
        self._yaw = _Yaw(np.array([float(yaw_deg), 0.0]), np.diag([c.yaw_std_deg**2, 10.0**2]), t)

    def update_attitude(self, sample: VehicleAttitude) -> list[NavEvent]:
        """Fuse one attitude sample (yaw filtered, roll/pitch checked and kept); return rejections."""
        t = sample.time_s
        c = self.config
        if self._last_attitude_s is not None and t < self._last_attitude_s:
            self.rejected["time_backwards"] += 1
            return [
                NavEvent(
                    "time_backwards",
                    f"attitude sample {sample.seq} at t={t:.3f} s is older than "
                    f"the previous one (t={self._last_attitude_s:.3f} s): dropped",
                    t,
                )
            ]
        self._last_attitude_s = t
        if abs(sample.roll_deg) > c.max_tilt_deg or abs(sample.pitch_deg) > c.max_tilt_deg:
            self.rejected["attitude"] += 1
            return [
                NavEvent(
                    "inertial_outlier",
                    f"attitude sample {sample.seq}: roll {sample.roll_deg:.0f} deg, "
                    f"pitch {sample.pitch_deg:.0f} deg beyond {c.max_tilt_deg:g} deg: rejected",
                    t,
                )
            ]
        event = self._fuse_yaw(t, sample.yaw_deg, f"attitude sample {sample.seq}")
        if event is not None:
            self.rejected["attitude"] += 1
            return [event]
        self._roll_deg, self._pitch_deg = sample.roll_deg, sample.pitch_deg
        self.accepted["attitude"] += 1
        return []

    def _fuse_yaw(self, t: float, yaw_deg: float, what: str) -> NavEvent | None:
        """One yaw measurement through the gated yaw filter; the rejection event, or None."""
        c = self.config
        y = self._yaw
        if y.time_s is None or t - y.time_s > c.max_gap_s:
            self._seed_yaw(t, yaw_deg)
            return None
        dt = max(0.0, t - y.time_s)
        f = np.array([[1.0, dt], [0.0, 1.0]])
        q = c.yaw_accel_psd * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
        x = f @ y.x
        p = f @ y.p @ f.T + q
        innovation = float(wrap_deg_180(yaw_deg - x[0]))
        s = p[0, 0] + c.yaw_std_deg**2
        nis = innovation**2 / s
        if nis > self._gate1:
            y.x, y.p, y.time_s = x, p, t  # keep the prediction: a run of outliers must not freeze time
            return NavEvent(
                "inertial_outlier",
                f"{what}: yaw {yaw_deg:.1f} deg is {innovation:+.1f} deg from "
                f"the estimate (NIS {nis:.1f} > {self._gate1:.1f}): rejected",
                t,
            )
        k = p[:, 0] / s
        x = x + k * innovation
        x[0] = float(wrap_deg_360(x[0]))
        p = p - np.outer(k, p[0, :])
        y.x, y.p, y.time_s = x, 0.5 * (p + p.T), t
        return None
