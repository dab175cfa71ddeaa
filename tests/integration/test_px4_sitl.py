"""PX4 v1.16 SITL started by shared.px4_sitl: a chosen set of logged topics is what PX4's logger takes."""

from __future__ import annotations

from pathlib import Path

import pytest
from run_helpers import wait_for

from shared.px4_sitl import Px4Sitl, Px4SitlError, px4_sitl_path

INSTANCE = 8  # own ports, away from the other PX4 tests' 6 and 7


def test_a_bad_logged_topic_is_refused_before_px4_starts(tmp_path: Path) -> None:
    with pytest.raises(Px4SitlError, match="logged topic 'trajectory setpoint'"):
        Px4Sitl(tmp_path / "run-px4", logged_topics={"trajectory setpoint": 0})
    with pytest.raises(Px4SitlError, match="logged topic 'mission_result'"):
        Px4Sitl(tmp_path / "run-px4", logged_topics={"mission_result": -5})


@pytest.mark.slow
def test_px4s_logger_takes_the_chosen_topics(tmp_path: Path) -> None:
    path, why = px4_sitl_path()
    if path is None:
        pytest.skip(f"PX4 SITL not available: {why}")
    topics = {"trajectory_setpoint": 0, "vehicle_local_position": 0, "mission_result": 0}
    with Px4Sitl(path, instance=INSTANCE, speed=5.0, workdir=tmp_path / "px4", logged_topics=topics) as px4:
        # PX4's logger says so at boot (logged_topics.cpp: "logging %d topics from logger_topics.txt")
        wait_for(lambda: "logging 3 topics from logger_topics.txt" in px4.console_tail(80), 30,
                 "PX4's logger reading the topic file", lambda: px4.console_tail(15))
        # and PX4 booted from the build's start-up files through the working folder's own etc
        wait_for(lambda: "Ready for takeoff" in px4.console_tail(80), 60, "PX4 ready",
                 lambda: px4.console_tail(15))
    assert (tmp_path / "px4" / "etc" / "init.d-posix").is_symlink()
