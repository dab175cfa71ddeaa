"""Helpers of the tests that run processes and fly simulated vehicles: waiting on a condition with a
deadline, stopping a child process, missions as the drone interface uploads them. Importable as
``run_helpers`` (the root conftest puts ``tests/support`` on the path)."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Callable

from shared.messages.mavlink import MavItem, MavMission

HOME = (47.397742, 8.545594, 488.0)
"""PX4 SITL's default home (Zurich): latitude, longitude (deg), altitude AMSL (m)."""


def wait_for(predicate: Callable[[], bool], timeout_s: float, what: str, last: Callable[[], object]) -> None:
    """Poll ``predicate`` until it holds; AssertionError naming ``what`` and ``last()`` after the deadline."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"{what} within {timeout_s} s (last seen: {last()})")


def stop_process(proc: subprocess.Popen) -> None:  # type: ignore[type-arg]
    """Terminate a child process (killed if it does not exit within 10 s) and reap it."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)


def _mission(mission_id: str, vehicle_id: str, items: list[MavItem], first: int, last: int) -> MavMission:
    lat, lon, alt = HOME
    return MavMission(
        mission_id=mission_id,
        vehicle_id=vehicle_id,
        profile="px4",
        flight_index=0,
        flight_count=1,
        waypoint_first=first,
        waypoint_last=last,
        home_latitude_deg=lat,
        home_longitude_deg=lon,
        home_altitude_amsl_m=alt,
        items=tuple(items),
        cruise_speed_m_s=5.0,
    )


def small_mission(mission_id: str, n: int, vehicle_id: str = "v") -> MavMission:
    """Take off, ``n - 1`` waypoints a metre apart northwards (0.3 m radius), land: ``n + 1`` items."""
    lat, lon, _ = HOME
    items = [MavItem(seq=0, frame=3, command=22, x=lat, y=lon, z=10.0)]
    items += [
        MavItem(seq=k, frame=3, command=16, param2=0.3, x=lat + 1e-5 * k, y=lon, z=10.0) for k in range(1, n)
    ]
    items.append(MavItem(seq=n, frame=3, command=21, param4=None, x=lat, y=lon))
    return _mission(mission_id, vehicle_id, items, 1, n - 1)


def photo_mission(mission_id: str, side_m: float, interval_s: float = 1.0, vehicle_id: str = "v"
                  ) -> MavMission:
    """Take off, photograph every ``interval_s`` (simulated) along a square of ``side_m``, stop, land."""
    lat, lon, _ = HOME
    dlat, dlon = side_m / 111_320.0, side_m / 75_300.0
    items = [
        MavItem(seq=0, frame=3, command=22, x=lat, y=lon, z=10.0),
        MavItem(seq=1, frame=2, command=2000, param1=0, param2=interval_s, param3=0, x=0, y=0, z=0),
    ]
    for north, east in ((dlat, 0.0), (dlat, dlon), (0.0, dlon), (0.0, 0.0)):
        items.append(
            MavItem(seq=len(items), frame=3, command=16, param2=1.0, x=lat + north, y=lon + east, z=10.0)
        )
    items.append(MavItem(seq=len(items), frame=2, command=2001, param1=0, x=0, y=0, z=0))
    items.append(MavItem(seq=len(items), frame=3, command=21, param4=None, x=lat, y=lon))
    return _mission(mission_id, vehicle_id, items, 2, len(items) - 3)
