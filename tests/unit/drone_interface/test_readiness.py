"""Readiness to arm: each check on both sides of its limit, with its stable code."""

from __future__ import annotations

import pytest

from services.drone_interface.readiness import VehicleReadiness, not_ready

READY = VehicleReadiness(home_position=True, gps_fix_type=3, satellites=12, prearm_ok=True)


def codes(r: VehicleReadiness) -> list[str]:
    return [p.code for p in not_ready(r)]


def test_a_vehicle_with_home_3d_fix_and_passing_checks_is_ready() -> None:
    assert not_ready(READY) == []
    assert (
        not_ready(VehicleReadiness(home_position=True, gps_fix_type=6, satellites=20, prearm_ok=None)) == []
    ), "an autopilot that does not report pre-arm checks is judged on home and fix"


def test_a_vehicle_fresh_from_boot_lacks_home_and_gps() -> None:
    r = VehicleReadiness(home_position=False, gps_fix_type=None, satellites=None, prearm_ok=None)
    assert codes(r) == ["no_home_position", "no_gps_report"]


@pytest.mark.parametrize(("fix", "ready"), [(0, False), (1, False), (2, False), (3, True), (4, True)])
def test_a_3d_fix_is_the_limit(fix: int, ready: bool) -> None:
    r = VehicleReadiness(home_position=True, gps_fix_type=fix, satellites=7, prearm_ok=True)
    assert (codes(r) == []) is ready
    if not ready:
        assert codes(r) == ["gps_fix_too_low"]
        assert "7 satellites" in not_ready(r)[0].text


def test_failing_prearm_checks_make_a_vehicle_not_ready() -> None:
    r = VehicleReadiness(home_position=True, gps_fix_type=3, satellites=10, prearm_ok=False)
    assert codes(r) == ["prearm_checks_failing"]


def test_only_what_resolves_by_itself_is_waited_for() -> None:
    boot = VehicleReadiness(home_position=False, gps_fix_type=1, satellites=3, prearm_ok=False)
    assert [(p.code, p.wait) for p in not_ready(boot)] == [
        ("no_home_position", True),
        ("gps_fix_too_low", True),
        ("prearm_checks_failing", False),
    ]
