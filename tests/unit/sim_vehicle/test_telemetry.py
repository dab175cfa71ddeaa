"""Stream scheduler: PX4 default rates and SET_MESSAGE_INTERVAL semantics."""

from __future__ import annotations

from services.sim_vehicle.telemetry import GCS_RATES_HZ, MSG_ID, StreamScheduler


def _count(sched: StreamScheduler, msg_id: int, seconds: float, dt: float = 0.02) -> int:
    n = 0
    for i in range(1, int(seconds / dt) + 1):
        n += msg_id in sched.due(i * dt)
    return n


def test_default_rates_are_kept_in_simulated_time() -> None:
    sched = StreamScheduler(GCS_RATES_HZ)
    assert _count(sched, MSG_ID.HEARTBEAT, 10.0) in (10, 11)
    sched = StreamScheduler(GCS_RATES_HZ)
    assert 495 <= _count(sched, MSG_ID.GLOBAL_POSITION_INT, 10.0) <= 501


def test_set_message_interval_change_stop_default_and_refuse() -> None:
    sched = StreamScheduler(GCS_RATES_HZ)
    assert sched.set_interval(MSG_ID.GPS_RAW_INT, 100_000)  # 10 Hz
    assert sched.interval_us(MSG_ID.GPS_RAW_INT) == 100_000
    assert 99 <= _count(sched, MSG_ID.GPS_RAW_INT, 10.0) <= 101
    assert sched.set_interval(MSG_ID.GPS_RAW_INT, -1)
    assert sched.interval_us(MSG_ID.GPS_RAW_INT) == -1
    assert _count(sched, MSG_ID.GPS_RAW_INT, 2.0) == 0
    assert sched.set_interval(MSG_ID.GPS_RAW_INT, 0)
    assert sched.interval_us(MSG_ID.GPS_RAW_INT) == 1_000_000
    assert not sched.set_interval(9999, 1000)


def test_request_once_emits_exactly_once() -> None:
    sched = StreamScheduler({})
    sched.request_once(MSG_ID.AUTOPILOT_VERSION)
    assert sched.due(0.0) == [MSG_ID.AUTOPILOT_VERSION]
    assert sched.due(1.0) == []
