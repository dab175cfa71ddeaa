"""Flown vs predicted: synthetic recordings that follow a real prediction with known delays, biases, noise.

Every flight here is built from the predicted trajectory of ``examples/hv_tower.yaml`` (computed once,
from the pipeline's samples, not from the CSV the evaluation reads), so the answers are known exactly:
the lift-off delay, the take-off slowness (a time offset after lift-off), the position bias and noise.
"""

from __future__ import annotations

import json
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from services.calculation.outputs import load_mission
from services.calculation.pipeline import CalcProducts, calculate, write_outputs
from services.drone_interface.evaluation import (
    PLOT_FILES,
    REPORT_FILE,
    detect_liftoff,
    detect_touchdown,
    evaluate,
    search_time_offset,
)
from services.drone_interface.recording import FlightRecorder, summarize
from shared.bus import keys
from shared.errors import InputError
from shared.geodesy import LocalFrame
from shared.messages import (
    CameraCapture,
    EvaluationReport,
    VehicleAttitude,
    VehiclePosition,
    VehicleStatus,
)

ROOT = Path(__file__).resolve().parents[3]
T0_NS = 1_700_000_000_000_000_000
VID = "1"


@dataclass(frozen=True)
class Predicted:
    products: CalcProducts
    directory: Path
    t_s: np.ndarray
    enu_m: np.ndarray
    vel_enu_m_s: np.ndarray
    yaw_deg: np.ndarray
    frame: LocalFrame

    @property
    def plan_mission_id(self) -> str:
        return self.products.plan.flight_plan.mission_id

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1])


@pytest.fixture(scope="module")
def predicted(tmp_path_factory: pytest.TempPathFactory) -> Predicted:
    products = calculate(load_mission(ROOT / "examples" / "hv_tower.yaml"))
    assert products.prediction is not None
    directory = tmp_path_factory.mktemp("prediction")
    write_outputs(products, directory)
    s = products.prediction.samples
    origin = products.plan.flight_plan.origin
    return Predicted(
        products,
        directory,
        np.asarray(s.t_s),
        np.asarray(s.position_enu_m),
        np.asarray(s.velocity_enu_m_s),
        np.asarray(s.yaw_deg),
        LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m),
    )


def warp(
    tau_s: np.ndarray, liftoff_s: float, slow_s: float, climb_s: float, from_s: float = 2.0
) -> np.ndarray:
    """Prediction time flown at vehicle time ``tau_s``: on the ground until ``liftoff_s``; then, from
    ``from_s`` after lift-off (the vehicle is a metre or more up by then), ``climb_s`` of the predicted
    climb take ``climb_s + slow_s`` (a slower take-off); the rest of the flight runs ``slow_s`` late."""
    since = tau_s - liftoff_s
    stretched = from_s + (since - from_s) * climb_s / (climb_s + slow_s)
    return np.where(
        since < 0,
        0.0,
        np.where(
            since < from_s, since, np.where(since < from_s + climb_s + slow_s, stretched, since - slow_s)
        ),
    )


def record_flight(
    path: Path,
    p: Predicted,
    *,
    liftoff_s: float = 7.3,
    armed_s: float = 2.0,
    slow_s: float = 0.0,
    climb_s: float = 8.0,
    bias_enu_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    noise_m: tuple[float, float, float] = (0.0, 0.0, 0.0),
    yaw_noise_deg: float = 0.0,
    rate_hz: float = 10.0,
    after_s: float = 4.0,
    end_s: float | None = None,
    mission_id: str | None = None,
    metadata: dict[str, str] | None = None,
    attitude: bool = True,
    status: bool = True,
    positions: bool = True,
    captures: int = 0,
    measurements: int = 0,
    rng: np.random.Generator | None = None,
    chunk_size: int = 128 * 1024,
) -> None:
    """Write a recording of vehicle ``VID`` flying the prediction as described (vehicle time from 0)."""
    rng = rng or np.random.default_rng(7)
    mission_id = mission_id or p.plan_mission_id
    end = liftoff_s + p.duration_s + slow_s + after_s if end_s is None else end_s
    tau = np.arange(0.0, end, 1.0 / rate_hz)
    s = warp(tau, liftoff_s, slow_s, climb_s)
    true_enu = np.stack([np.interp(s, p.t_s, p.enu_m[:, j]) for j in range(3)], axis=1)
    vel = np.stack([np.interp(s, p.t_s, p.vel_enu_m_s[:, j]) for j in range(3)], axis=1)
    vel[tau < liftoff_s] = 0.0
    yaw = np.interp(s, p.t_s, np.rad2deg(np.unwrap(np.deg2rad(p.yaw_deg))))
    yaw = np.mod(yaw + rng.normal(0.0, yaw_noise_deg, len(tau)) if yaw_noise_deg else yaw, 360.0)
    measured = true_enu + np.asarray(bias_enu_m) + rng.normal(0.0, 1.0, true_enu.shape) * np.asarray(noise_m)
    geodetic = p.frame.enu_to_geodetic(measured)
    above_home = true_enu[:, 2] + rng.normal(0.0, 0.02, len(tau))  # the barometer: unbiased, small noise
    touchdown = liftoff_s + p.duration_s + slow_s
    meta = (
        {"mission_id": mission_id, "vehicle_id": VID, "flight_index": "0"} if metadata is None else metadata
    )
    with FlightRecorder(path, metadata=meta, chunk_size=chunk_size) as rec:
        status_seq = 0
        status_every = max(1, round(rate_hz))  # 1 Hz, and once more the moment it arms
        first_armed = int(np.searchsorted(tau, armed_s))
        for n, t in enumerate(tau):
            ns = T0_NS + round(t * 1e9)
            if positions:
                rec.write_message(
                    str(keys.vehicle_telemetry(VID, "position")),
                    VehiclePosition(
                        vehicle_id=VID,
                        seq=n,
                        time_s=float(t),
                        latitude_deg=float(geodetic[n, 0]),
                        longitude_deg=float(geodetic[n, 1]),
                        altitude_amsl_m=float(geodetic[n, 2]),
                        altitude_above_home_m=float(above_home[n]),
                        velocity_ned_m_s=(float(vel[n, 1]), float(vel[n, 0]), float(-vel[n, 2])),
                        heading_deg=float(yaw[n]) % 360.0,
                    ),
                    ns,
                )
            if attitude:
                rec.write_message(
                    str(keys.vehicle_telemetry(VID, "attitude")),
                    VehicleAttitude(
                        vehicle_id=VID,
                        seq=n,
                        time_s=float(t),
                        roll_deg=0.0,
                        pitch_deg=0.0,
                        yaw_deg=float(yaw[n]) % 360.0,
                    ),
                    ns,
                )
            if status and (n % status_every == 0 or n == first_armed):
                armed = armed_s <= t < touchdown + 1.0
                phase = "ready" if t < armed_s else ("flying" if t < touchdown + 1.0 else "landed")
                rec.write_message(
                    str(keys.vehicle_state(VID)),
                    VehicleStatus(
                        vehicle_id=VID,
                        seq=status_seq,
                        ground_unix_ns=ns,
                        phase=phase,
                        connected=True,
                        armed=armed,
                        landed=not (liftoff_s <= t <= touchdown),
                        mission_id=mission_id,
                    ),
                    ns,
                )
                status_seq += 1
        for k in range(captures):
            t = liftoff_s + 20.0 + k
            capture = CameraCapture(
                vehicle_id=VID,
                camera_component=100,
                image_index=k,
                time_s=t,
                latitude_deg=p.frame.latitude_deg,
                longitude_deg=p.frame.longitude_deg,
                altitude_amsl_m=700.0,
                altitude_above_home_m=30.0,
                success=k % 10 != 9,
            )
            rec.write_message(str(keys.vehicle_telemetry(VID, "camera")), capture, T0_NS + round(t * 1e9))
        for k in range(measurements):
            # the controller's own model belongs to the measurement service; the evaluation only counts
            # messages on its channel, so any recordable message stands in for one here
            stand_in = CameraCapture(
                vehicle_id=VID,
                camera_component=200,
                image_index=k,
                time_s=float(k),
                latitude_deg=0.0,
                longitude_deg=0.0,
                altitude_amsl_m=0.0,
                altitude_above_home_m=0.0,
                success=True,
            )
            rec.write_message(str(keys.vehicle_measurements(VID)), stand_in, T0_NS + round((30.0 + k) * 1e9))


def test_recovers_liftoff_delay_bias_noise_and_duration(predicted: Predicted, tmp_path: Path) -> None:
    bias, noise = (0.5, -0.4, 0.3), (0.3, 0.3, 0.1)
    record_flight(
        tmp_path / "f.mcap",
        predicted,
        liftoff_s=7.3,
        bias_enu_m=bias,
        noise_m=noise,
        yaw_noise_deg=2.0,
        captures=200,
        measurements=150,
    )
    report = evaluate(tmp_path / "f.mcap", predicted.directory, tmp_path / "out")
    a = report.alignment
    # the crossing of 0.3 m in 0.1 m altitude noise at 5 Hz is found within a few samples' worth of
    # climb; the offset search then refines it: together they recover the delay
    assert a.liftoff_vehicle_time_s + a.time_offset_s == pytest.approx(7.3, abs=0.05)
    assert a.liftoff_vehicle_time_s == pytest.approx(7.3, abs=0.15)
    assert a.armed_vehicle_time_s == pytest.approx(2.0, abs=0.06)
    assert a.time_offset_s == pytest.approx(0.0, abs=0.15)
    assert report.duration.predicted_s == pytest.approx(predicted.duration_s, abs=0.02)
    assert report.duration.error_s == pytest.approx(0.0, abs=0.1)
    assert abs(report.duration.error_percent or 99) < 0.1
    p = report.position
    for axis, b, sigma in zip((p.east, p.north, p.up), bias, noise, strict=True):
        assert axis.rms_m == pytest.approx(np.hypot(b, sigma), rel=0.05)
        assert axis.mean_m == pytest.approx(b, abs=0.03)
    assert p.rms_3d_m == pytest.approx(
        np.sqrt(sum(b * b + s * s for b, s in zip(bias, noise, strict=True))), rel=0.05
    )
    assert report.yaw is not None and report.yaw.rms_deg == pytest.approx(2.0, rel=0.05)
    assert report.yaw.source.endswith("/telemetry/attitude")
    assert report.groundspeed.rms_m_s < 0.1
    assert report.takeoff_offset_enu_m == pytest.approx(bias, abs=0.25)
    inspections = [w for w in predicted.products.plan.flight_plan.waypoints if w.role == "inspection"]
    assert [w.index for w in report.waypoints] == [w.index for w in inspections]
    errors = np.array([w.error_enu_m for w in report.waypoints])
    assert np.mean(errors, axis=0) == pytest.approx(bias, abs=0.1)  # noise averages out, the bias stays
    assert max(w.closest_approach_m for w in report.waypoints) < 2.0
    assert max(abs(w.yaw_error_deg or 0.0) for w in report.waypoints) < 10.0
    m = report.measurements
    assert m.planned_captures == predicted.products.plan.measurement_plan.total_captures
    assert (m.camera_captures, m.camera_captures_failed, m.controller_measurements) == (180, 20, 150)
    assert m.captured_fraction == pytest.approx(180 / m.planned_captures, abs=1e-4)
    assert report.recording_complete and report.flight_index == 0 and report.warnings == ()
    written = sorted(f.name for f in (tmp_path / "out").iterdir())
    assert written == sorted([REPORT_FILE, *PLOT_FILES])
    for name in PLOT_FILES:
        assert (tmp_path / "out" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    again = EvaluationReport.model_validate_json((tmp_path / "out" / REPORT_FILE).read_bytes())
    assert again == report and set(report.plots) == set(PLOT_FILES)


def test_a_slower_take_off_is_found_as_a_time_offset(predicted: Predicted, tmp_path: Path) -> None:
    record_flight(tmp_path / "slow.mcap", predicted, slow_s=2.0, climb_s=8.0, rate_hz=5.0)
    report = evaluate(tmp_path / "slow.mcap", predicted.directory, tmp_path / "out")
    a = report.alignment
    assert a.liftoff_vehicle_time_s == pytest.approx(7.3, abs=0.05)
    assert a.time_offset_s == pytest.approx(2.0, abs=0.1)
    assert report.duration.error_s == pytest.approx(2.0, abs=0.1)
    # the stretched climb itself is a real error (up to 2 s behind while climbing), the rest is on time
    assert report.position.horizontal_rms_m < 0.1 and report.position.rms_3d_m < 0.4
    assert a.position_rms_at_liftoff_alignment_m > 4 * report.position.rms_3d_m
    assert not a.offset_at_bound

    bounded = evaluate(tmp_path / "slow.mcap", predicted.directory, tmp_path / "out1", max_offset_s=1.0)
    assert bounded.alignment.offset_at_bound and bounded.alignment.time_offset_s == pytest.approx(
        1.0, abs=0.03
    )
    assert any("search bound" in w for w in bounded.warnings)
    assert bounded.position.rms_3d_m > report.position.rms_3d_m

    none = evaluate(tmp_path / "slow.mcap", predicted.directory, tmp_path / "out0", max_offset_s=0.0)
    assert none.alignment.time_offset_s == 0.0
    assert none.position.rms_3d_m == pytest.approx(a.position_rms_at_liftoff_alignment_m, abs=1e-3)


def cuts(data: bytes, scratch: Path) -> dict[str, int]:
    """A cut length where the reader keeps going (``"chunk"``) and, if one exists, one inside an index
    record that ``summarize`` does not survive yet (``"index"``), searched around the middle."""
    found: dict[str, int] = {}
    for n in range(len(data) // 2, len(data) * 2 // 3, 211):
        scratch.write_bytes(data[:n])
        try:
            summarize(scratch)
            found.setdefault("chunk", n)
        except struct.error:
            found.setdefault("index", n)
        if len(found) == 2:
            break
    return found


def test_a_cut_recording_is_evaluated_up_to_its_last_chunk(predicted: Predicted, tmp_path: Path) -> None:
    path = tmp_path / "full.mcap"
    record_flight(path, predicted, chunk_size=8 * 1024, rate_hz=5.0)
    data = path.read_bytes()
    found = cuts(data, tmp_path / "scratch.mcap")
    inspections = sum(w.role == "inspection" for w in predicted.products.plan.flight_plan.waypoints)
    for kind, n in found.items():
        cut = tmp_path / f"cut-{kind}.mcap"
        cut.write_bytes(data[:n])
        report = evaluate(cut, predicted.directory, tmp_path / f"out-{kind}")
        assert not report.recording_complete
        assert report.alignment.touchdown_vehicle_time_s is None
        assert report.duration.flown_s is None and report.duration.error_s is None
        assert report.alignment.liftoff_vehicle_time_s == pytest.approx(7.3, abs=0.1)
        assert 20.0 < report.alignment.compared_to_s < predicted.duration_s - 20.0
        assert report.position.rms_3d_m < 0.1
        assert 0 < len(report.waypoints) < inspections
        assert any("ends airborne" in w for w in report.warnings)
        assert any("outside the compared time window" in w for w in report.warnings)
        if kind == "chunk":
            assert any("not finished" in w for w in report.warnings)
    assert "index" not in found, "summarize must survive a cut inside an index record (struct.error)"


def test_yaw_falls_back_to_heading_then_to_none(predicted: Predicted, tmp_path: Path) -> None:
    record_flight(tmp_path / "h.mcap", predicted, attitude=False, status=False, rate_hz=5.0)
    report = evaluate(tmp_path / "h.mcap", predicted.directory, tmp_path / "out")
    assert report.yaw is not None and report.yaw.source.endswith("heading_deg") and report.yaw.rms_deg < 0.5
    assert report.alignment.armed_vehicle_time_s is None
    assert report.alignment.liftoff_vehicle_time_s == pytest.approx(7.3, abs=0.1)
    assert any("no vehicle status" in w for w in report.warnings)


def test_duration_error_sign_and_percent(predicted: Predicted, tmp_path: Path) -> None:
    record_flight(tmp_path / "late.mcap", predicted, slow_s=4.0, climb_s=10.0, rate_hz=5.0)
    report = evaluate(tmp_path / "late.mcap", predicted.directory, tmp_path / "out")
    assert report.duration.error_s == pytest.approx(4.0, abs=0.1)
    assert report.duration.error_percent == pytest.approx(400.0 / predicted.duration_s, abs=0.05)


def assert_nothing_written(out: Path) -> None:
    assert not out.exists() or not any(out.iterdir())


def test_a_recording_of_another_mission_is_refused(predicted: Predicted, tmp_path: Path) -> None:
    record_flight(tmp_path / "other.mcap", predicted, mission_id="another-mission", rate_hz=2.0)
    with pytest.raises(
        InputError, match=f"is of mission another-mission, .* of mission {predicted.plan_mission_id}"
    ):
        evaluate(tmp_path / "other.mcap", predicted.directory, tmp_path / "out")
    assert_nothing_written(tmp_path / "out")
    # without metadata, the mission the vehicle status names decides
    record_flight(tmp_path / "other2.mcap", predicted, mission_id="another-mission", metadata={}, rate_hz=2.0)
    with pytest.raises(InputError, match="flew mission\\(s\\) another-mission"):
        evaluate(tmp_path / "other2.mcap", predicted.directory, tmp_path / "out")
    assert_nothing_written(tmp_path / "out")


def test_missing_inputs_are_clear_errors(predicted: Predicted, tmp_path: Path) -> None:
    out = tmp_path / "out"
    record_flight(tmp_path / "nopos.mcap", predicted, positions=False, rate_hz=2.0)
    with pytest.raises(InputError, match="no position telemetry for vehicle 1"):
        evaluate(tmp_path / "nopos.mcap", predicted.directory, out)
    with pytest.raises(InputError, match="no such recording"):
        evaluate(tmp_path / "absent.mcap", predicted.directory, out)
    (tmp_path / "junk.mcap").write_bytes(b"not an mcap file")
    with pytest.raises(InputError, match="not an MCAP recording"):
        evaluate(tmp_path / "junk.mcap", predicted.directory, out)
    record_flight(tmp_path / "ok.mcap", predicted, rate_hz=2.0)
    with pytest.raises(InputError, match="no position telemetry for vehicle 7"):
        evaluate(tmp_path / "ok.mcap", predicted.directory, out, vehicle_id="7")
    partial = tmp_path / "partial"
    partial.mkdir()
    (partial / "flight_plan.json").write_bytes((predicted.directory / "flight_plan.json").read_bytes())
    with pytest.raises(InputError, match=r"no trajectory\.csv"):
        evaluate(tmp_path / "ok.mcap", partial, out)
    (partial / "trajectory.csv").write_text("t_s,east_m\n0,0\n1,1\n")
    with pytest.raises(InputError, match="missing column\\(s\\) north_m, up_m"):
        evaluate(tmp_path / "ok.mcap", partial, out)
    (partial / "flight_plan.json").unlink()
    with pytest.raises(InputError, match=r"no flight_plan\.json"):
        evaluate(tmp_path / "ok.mcap", partial, out)
    with pytest.raises(InputError, match="no such directory"):
        evaluate(tmp_path / "ok.mcap", tmp_path / "nowhere", out)
    assert_nothing_written(out)


def test_a_flight_that_never_lifts_off_is_refused(predicted: Predicted, tmp_path: Path) -> None:
    record_flight(tmp_path / "ground.mcap", predicted, liftoff_s=1e6, rate_hz=2.0, end_s=30.0)
    with pytest.raises(InputError, match=r"never rose 0\.3 m above its ground level"):
        evaluate(tmp_path / "ground.mcap", predicted.directory, tmp_path / "out")
    assert_nothing_written(tmp_path / "out")


# ------------------------------------------------------------------------------- the building blocks
def test_liftoff_is_the_interpolated_crossing_that_lasts() -> None:
    t = np.arange(0.0, 20.0, 0.1)
    h = np.clip(t - 5.0, 0.0, None) * 2.0  # 2 m/s from t = 5 s: 0.3 m at 5.15 s
    assert detect_liftoff(t, h, 0.3) == pytest.approx(5.15, abs=1e-9)
    spiky = h.copy()
    spiky[20:23] = 1.0  # a 0.3 s excursion at 2 s (a bump, a noise burst) is not a lift-off
    assert detect_liftoff(t, spiky, 0.3) == pytest.approx(5.15, abs=1e-9)
    assert detect_liftoff(t, spiky, 0.3, min_airborne_s=0.1) == pytest.approx(1.93, abs=1e-9)
    assert detect_liftoff(t, h, 0.3, after_s=6.0) is None  # already up when the search starts
    assert detect_liftoff(t, np.zeros_like(t), 0.3) is None


def test_touchdown_is_the_last_descent_and_none_while_airborne() -> None:
    t = np.arange(0.0, 30.0, 0.1)
    h = np.clip(np.minimum(t - 5.0, 25.0 - t), 0.0, None)  # up at 1 m/s from 5 s, down to 0 at 25 s
    assert detect_touchdown(t, h, 0.3, after_s=5.3) == pytest.approx(24.7, abs=1e-9)
    assert detect_touchdown(t[t < 20.0], h[t < 20.0], 0.3, after_s=5.3) is None


def test_touchdown_is_the_descents_end_not_an_estimate_drifting_on_the_ground() -> None:
    """PX4's height estimate rose 1.2 m on the ground after cell_tower's landing (session 14) and fell
    back when PX4 set its home again: the touch-down is where the descent crossed the threshold."""
    t = np.arange(0.0, 60.0, 0.1)
    h = np.clip(np.minimum(t - 5.0, 25.0 - t), 0.0, None)  # down to 0 at 25 s
    drift = np.where((t > 26.0) & (t < 38.0), 0.1 * (t - 26.0), 0.0)  # 1.2 m by 38 s, then home reset
    assert detect_touchdown(t, h + drift, 1.0, after_s=5.3) == pytest.approx(24.0, abs=1e-9)
    assert detect_touchdown(t, h + drift, 0.3, after_s=5.3) == pytest.approx(24.7, abs=1e-9)
    # a hop that never clears the airborne level: its last crossing, as before
    hop = np.clip(np.minimum(t - 5.0, 6.5 - t), 0.0, None)  # up to 0.75 m
    assert detect_touchdown(t, hop, 0.3, after_s=5.3) == pytest.approx(6.2, abs=1e-9)


def test_offset_search_recovers_a_known_shift_between_the_grid_points() -> None:
    def track(t: np.ndarray) -> np.ndarray:
        return np.stack([10 * np.sin(t / 5), 5 * np.cos(t / 3), t / 4], axis=-1)

    predicted_t = np.arange(0.0, 60.0, 0.01)
    flown_t = np.arange(10.0, 50.0, 0.1)
    # the flight is 1.237 s late: what the prediction does at t, the vehicle does at t + 1.237
    offset, grid, rms = search_time_offset(
        flown_t, track(flown_t - 1.237), predicted_t, track(predicted_t), max_offset_s=3.0
    )
    assert offset == pytest.approx(1.237, abs=0.005)
    assert grid[0] == -3.0 and grid[-1] == 3.0 and rms.shape == grid.shape
    assert rms[np.argmin(np.abs(grid - 1.25))] < 0.05 < rms[np.argmin(np.abs(grid))]
    early, _, _ = search_time_offset(
        flown_t, track(flown_t + 0.5), predicted_t, track(predicted_t), max_offset_s=3.0
    )
    assert early == pytest.approx(-0.5, abs=0.005)


def test_report_json_names_units_and_frames(predicted: Predicted, tmp_path: Path) -> None:
    record_flight(tmp_path / "f.mcap", predicted, rate_hz=2.0)
    evaluate(tmp_path / "f.mcap", predicted.directory, tmp_path / "out")
    data = json.loads((tmp_path / "out" / REPORT_FILE).read_text())
    assert {"alignment", "duration", "position", "yaw", "groundspeed", "waypoints", "measurements"} <= set(
        data
    )
    assert data["alignment"]["liftoff_threshold_m"] == 0.3 and "time_offset_s" in data["alignment"]
