"""MAVSDK (a ground library nobody here wrote) flies a mission on the simulated vehicle over real UDP."""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable
from typing import Any

import pytest

mavsdk = pytest.importorskip("mavsdk", reason="MAVSDK-Python 4.x (libcmavsdk binding) is not installed")
from mavsdk.plugins.action import Action  # noqa: E402
from mavsdk.plugins.mission_raw import MissionItem, MissionRaw  # noqa: E402
from mavsdk.plugins.telemetry import Telemetry  # noqa: E402

HOME_LAT, HOME_LON = 47.397742, 8.545594


def _wait(cond: Callable[[], bool], timeout_s: float, what: str, last: Callable[[], object]) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return
        time.sleep(0.05)
    raise AssertionError(f"{what} within {timeout_s:g} s (last seen: {last()})")


def _item(seq: int, command: int, frame: int, lat: float, lon: float, alt: float, **params: float) -> Any:
    return MissionItem(
        seq=seq,
        frame=frame,
        command=command,
        current=int(seq == 0),
        autocontinue=1,
        param1=params.get("p1", 0.0),
        param2=params.get("p2", 0.0),
        param3=params.get("p3", 0.0),
        param4=params.get("p4", float("nan")),
        x=round(lat * 1e7),
        y=round(lon * 1e7),
        z=alt,
        mission_type=0,
    )


@pytest.mark.slow
def test_mavsdk_uploads_arms_starts_and_follows_mission_to_completion(vehicle_factory: Any) -> None:
    dlat = 40.0 / 111_195.0
    dlon = 40.0 / (111_195.0 * math.cos(math.radians(HOME_LAT)))
    plan = [
        _item(0, 22, 6, HOME_LAT, HOME_LON, 10.0),  # takeoff
        _item(1, 16, 6, HOME_LAT + dlat, HOME_LON, 10.0),
        _item(2, 2000, 2, 0, 0, 0.0, p2=0.0, p3=1.0),  # one photo
        _item(3, 16, 6, HOME_LAT + dlat, HOME_LON + dlon, 12.0, p1=1.0),
        _item(4, 21, 6, HOME_LAT, HOME_LON, 0.0),  # land
    ]
    with vehicle_factory(instance=31, speed_factor=8.0) as vehicle:
        sdk = mavsdk.Mavsdk(
            mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        )
        try:
            result = sdk.add_any_connection(f"udpin://0.0.0.0:{vehicle.config.resolved_api_port}")
            assert result == mavsdk.ConnectionResult.SUCCESS, f"connection failed: {result}"
            system = sdk.first_autopilot(10.0)
            assert system is not None, "MAVSDK found no autopilot within 10 s"
            telemetry, mission, action = Telemetry(system), MissionRaw(system), Action(system)
            _wait(lambda: telemetry.health().is_armable, 10.0, "vehicle armable", telemetry.health)
            _wait(
                lambda: not math.isnan(telemetry.home().latitude_deg), 10.0, "HOME_POSITION", telemetry.home
            )
            home = telemetry.home()
            assert abs(home.latitude_deg - HOME_LAT) < 1e-5 and abs(home.absolute_altitude_m - 488.0) < 0.5

            mission.upload_mission(plan)
            downloaded = mission.download_mission()
            assert [(i.command, i.x, i.y) for i in downloaded] == [(i.command, i.x, i.y) for i in plan]

            progress: list[tuple[int, int]] = []
            lock = threading.Lock()

            def on_progress(p: Any, _ud: Any) -> None:
                with lock:
                    progress.append((p.current, p.total))

            mission.subscribe_mission_progress(on_progress)
            action.arm()
            mission.start_mission()
            max_alt = 0.0
            deadline = time.monotonic() + 40.0
            while time.monotonic() < deadline:
                pos = telemetry.position()
                max_alt = max(max_alt, pos.relative_altitude_m)
                truth = vehicle.last
                if truth is not None and truth.relative_altitude_m > 2.0:
                    # telemetry matches the vehicle's own position (estimator error + 1 sample of lag)
                    assert abs(pos.latitude_deg - truth.latitude_deg) * 111_195 < 3.0
                    assert abs(pos.relative_altitude_m - truth.relative_altitude_m) < 3.0
                with lock:
                    done = bool(progress) and progress[-1][0] == progress[-1][1] == len(plan)
                if done and not telemetry.armed():
                    break
                time.sleep(0.1)
            else:
                raise AssertionError(
                    f"mission did not complete and disarm within 40 s (last progress: {progress[-3:]}, "
                    f"vehicle: {vehicle.last})"
                )
            currents = [c for c, _ in progress]
            assert currents == sorted(currents), f"progress went backwards: {progress}"
            assert 9.0 < max_alt < 14.0, f"max altitude {max_alt:.1f} m (mission flies at 10-12 m)"
            assert telemetry.landed_state().name == "ON_GROUND" or not telemetry.in_air()
            assert vehicle.last is not None and vehicle.last.images_captured == 1
        finally:
            sdk.destroy()
