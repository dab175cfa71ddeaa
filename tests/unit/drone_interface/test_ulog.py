"""PX4 flight logs as the flown side (``mds evaluate --ulog``), on ULog files written from the format's
specification (tests/support/ulog_writer.py): the reader meets bytes it did not produce itself."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.calculation.outputs import load_mission
from services.calculation.pipeline import calculate, write_outputs
from services.drone_interface.evaluation import evaluate
from services.drone_interface.ulog import read_ulog
from shared.errors import InputError
from shared.geodesy import LocalFrame
from tests.support.ulog_writer import write_ulog

ROOT = Path(__file__).resolve().parents[3]
US = 1_000_000

GPOS = [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")]
LPOS = [("uint64_t", "timestamp"), ("float", "vx"), ("float", "vy"), ("float", "vz"), ("float", "heading")]
HOME = [("uint64_t", "timestamp"), ("double", "lat"), ("double", "lon"), ("float", "alt")]
STATUS = [("uint64_t", "timestamp"), ("uint8_t", "arming_state")]
RESULT = [("uint64_t", "timestamp"), ("uint16_t", "seq_current")]


def _log(
    path: Path,
    t_s: np.ndarray,
    geodetic: np.ndarray,
    *,
    home: list[tuple[float, float]],
    armed_s: float,
    extra: dict | None = None,
) -> Path:
    us = np.round(t_s * US).astype(np.int64)
    topics = {
        "vehicle_global_position": (
            GPOS, [(int(u), *map(float, g)) for u, g in zip(us, geodetic, strict=True)]
        ),
        "vehicle_local_position": (LPOS, [(int(u), 0.0, 0.0, 0.0, 0.0) for u in us]),
        "home_position": (
            HOME, [(round(t * US), float(geodetic[0, 0]), float(geodetic[0, 1]), a) for t, a in home]
        ),
        "vehicle_status": (STATUS, [(round(0.5 * US), 1), (round(armed_s * US), 2)]),
    }
    topics.update(extra or {})
    return write_ulog(path, topics, info={"ver_sw_release": (1 << 24) | (16 << 16) | (0 << 8) | 255})


def test_altitude_above_home_is_against_the_home_of_that_moment(tmp_path: Path) -> None:
    """PX4's GLOBAL_POSITION_INT.relative_alt is ``gpos.alt - home.alt`` with the home last published; PX4
    publishes home at arming and again after landing, so the log must hold each home, not blend them."""
    t = np.arange(0.0, 200.0, 0.1)
    geodetic = np.column_stack([np.full_like(t, 47.4), np.full_like(t, 8.5), np.full_like(t, 660.0)])
    items = [(round(10 * US), 0), (round(11 * US), 0), (round(40 * US), 1)]
    path = _log(tmp_path / "home.ulg", t, geodetic, home=[(1.0, 650.0), (150.0, 658.0)], armed_s=2.0,
                extra={"mission_result": (RESULT, items)})
    log = read_ulog(path)
    at = {round(float(s), 1): float(h) for s, h in zip(log.time_s, log.altitude_above_home_m, strict=True)}
    assert at[0.0] == pytest.approx(10.0)  # before the first home, the first one
    assert at[100.0] == pytest.approx(10.0)  # a line between the two homes gives 4.7 m here
    assert at[149.9] == pytest.approx(10.0)
    assert at[150.0] == pytest.approx(2.0)
    assert log.armed_time_s == pytest.approx(2.0)
    assert log.item_started_s == {0: pytest.approx(10.0), 1: pytest.approx(40.0)}
    assert log.software == "PX4 v1.16.0"
    assert log.truth_geodetic is None


def test_a_logged_flight_evaluates_to_its_known_duration(tmp_path: Path) -> None:
    """hv_tower's prediction flown 2 s late with a 0.4 m east bias, logged by 'PX4' with home published at
    arming and (0.6 m off, as a drifted estimate leaves it) after landing."""
    products = calculate(load_mission(ROOT / "examples" / "hv_tower.yaml"))
    assert products.prediction is not None
    write_outputs(products, tmp_path / "prediction")
    s = products.prediction.samples
    p_t, p_enu = np.asarray(s.t_s), np.asarray(s.position_enu_m)
    origin = products.plan.flight_plan.origin
    frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m)
    liftoff, late = 12.0, 2.0
    t = np.arange(0.0, liftoff + late + p_t[-1] + 20.0, 0.02)  # 50 Hz
    since = np.clip(t - liftoff, 0.0, None)
    flown_s = np.where(since < 5.0, since, np.maximum(5.0, since - late))  # 2 s lost climbing
    bias = np.array([0.4, 0.0, 0.0])
    enu = np.column_stack([np.interp(flown_s, p_t, p_enu[:, j]) for j in range(3)]) + bias
    landed_at = liftoff + late + p_t[-1]
    path = _log(tmp_path / "flight.ulg", t, frame.enu_to_geodetic(enu), armed_s=8.0,
                home=[(1.0, origin.altitude_amsl_m), (landed_at + 3.0, origin.altitude_amsl_m - 0.6)])
    report = evaluate(path, tmp_path / "prediction", tmp_path / "evaluation", liftoff_threshold_m=1.0)
    assert report.duration.flown_s == pytest.approx(p_t[-1] + late, abs=0.05)
    assert report.alignment.liftoff_vehicle_time_s == pytest.approx(liftoff, abs=0.05)
    assert report.position.east.mean_m == pytest.approx(0.4, abs=0.05)
    assert report.vehicle_id == "ulog" and report.yaw is not None
    assert report.yaw.source == "ULog vehicle_local_position.heading"


def test_what_is_not_a_flight_log_is_named(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such file"):
        read_ulog(tmp_path / "absent.ulg")
    (tmp_path / "text.ulg").write_text("not a log\n")
    with pytest.raises(InputError, match="not a readable PX4 log"):
        read_ulog(tmp_path / "text.ulg")
    only_status = write_ulog(tmp_path / "status.ulg", {"vehicle_status": (STATUS, [(US, 1)])})
    with pytest.raises(InputError, match="no vehicle_global_position topic"):
        read_ulog(only_status)
    t = np.array([1.0])
    one = _log(tmp_path / "one.ulg", t, np.array([[47.4, 8.5, 660.0]]), home=[(1.0, 650.0)], armed_s=2.0)
    with pytest.raises(InputError, match="1 global position sample"):
        read_ulog(one)
