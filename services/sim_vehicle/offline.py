"""Fly a mission on the simulated vehicle in process: no sockets, no pacing, as fast as the host runs.

The vehicle is the same :class:`~services.sim_vehicle.vehicle.SimVehicle` the service runs; only the
MAVLink transport is skipped: the mission's items are stored as an upload would store them, the vehicle
is armed and switched to MISSION, and it is stepped until it disarms after landing. For tools that need
many flights quickly (the prediction diagnostics, tests that compare a prediction with the vehicle).
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from services.sim_vehicle.mission_items import GLOBAL_FRAMES, MissionItem
from services.sim_vehicle.navigator import ACK, FlightMode
from services.sim_vehicle.vehicle import SimVehicle, SimVehicleConfig
from shared.errors import InputError
from shared.messages.mavlink import MavItem, MavMission

__all__ = ["OfflineFlight", "fly_offline", "stored_items"]


@dataclass(slots=True)
class OfflineFlight:
    """What the vehicle did, on its own clock (s since boot): its true position every tick, and per
    mission item when it completed (``completed``). ``arrived`` is, per position item, when the navigator
    saw the vehicle inside its acceptance radius."""

    t_s: NDArray[np.float64]
    geodetic: NDArray[np.float64]  # (N, 3): latitude, longitude (deg), altitude AMSL (m)
    completed: dict[int, float] = field(default_factory=dict)
    arrived: dict[int, float] = field(default_factory=dict)

    def item_started_s(self) -> dict[int, float]:
        """Per mission item, when it became current (as PX4's ``mission_result.seq_current`` reports it):
        the first at the start of the flight, each later one when the one before it completed."""
        return {0: float(self.t_s[0])} | {seq + 1: t for seq, t in self.completed.items()}


def _param(value: float | None) -> float:
    return math.nan if value is None else float(value)


def stored_items(items: tuple[MavItem, ...] | list[MavItem]) -> list[MissionItem]:
    """The items as the vehicle stores an upload of them (``MISSION_ITEM_INT``: degE7 for global frames)."""
    out = []
    for it in items:
        glob = it.frame in GLOBAL_FRAMES
        out.append(MissionItem(
            seq=it.seq, frame=it.frame, command=it.command, current=it.current, autocontinue=it.autocontinue,
            param1=_param(it.param1), param2=_param(it.param2), param3=_param(it.param3),
            param4=_param(it.param4),
            x=round(it.x * 1e7) if glob else int(it.x), y=round(it.y * 1e7) if glob else int(it.y), z=it.z,
            mission_type=it.mission_type))
    return out


def fly_offline(config: SimVehicleConfig, mission: MavMission, max_flight_s: float = 6 * 3600.0
                ) -> OfflineFlight:
    """Upload ``mission`` (items, fence, rally), arm, start and step until the vehicle disarms.

    Raises :class:`shared.errors.InputError` when the vehicle refuses the mission or does not finish
    within ``max_flight_s`` of simulated time.
    """
    sim = SimVehicle(config)
    by_type: dict[int, list[MavItem]] = defaultdict(list)
    for it in (*mission.items, *mission.fence, *mission.rally):
        by_type[it.mission_type].append(it)
    for kind, items in by_type.items():
        sim.store(kind, stored_items(items))
    nav = sim.nav
    while not nav.home_set:
        sim.step(0.0)
    if not nav.mission_valid:
        raise InputError(f"mission {mission.mission_id}: the simulated vehicle refused it")
    if nav.arm() != ACK.ACCEPTED or nav.set_mode(FlightMode.MISSION) != ACK.ACCEPTED:
        raise InputError(f"mission {mission.mission_id}: the simulated vehicle did not arm and start")
    start = sim.clock.now_s
    flight = OfflineFlight(np.empty(0), np.empty((0, 3)))
    times, geo = [], []
    while nav.armed:
        if sim.clock.now_s - start > max_flight_s:
            raise InputError(f"mission {mission.mission_id}: not finished after {max_flight_s:.0f} s "
                             "of flight")
        seq = nav.current_seq
        sim.step(0.0)
        now = sim.clock.now_s
        last = nav.current_seq + (1 if nav.mission_finished else 0)
        for done in range(seq, last):  # the navigator runs through DO items within one tick
            flight.completed.setdefault(done, now)
        inside = seq < last or nav.item_phase != "fly"  # completed, or turning / holding on it
        if inside and seq not in flight.arrived and nav.mission[seq].is_position_item:
            flight.arrived[seq] = now
        times.append(now)
        geo.append(nav.position_geodetic())
    flight.t_s, flight.geodetic = np.asarray(times), np.asarray(geo)
    return flight
