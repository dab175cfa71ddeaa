"""The prediction against the simulated vehicle as referee, waypoint by waypoint (in process, no sockets).

The two carry separate models of PX4's mission execution; they must agree on when each waypoint is
reached, not only on the total: a drift of a cycle per waypoint is seconds, and metres, by the end of a
tower inspection (issue 4: position RMS under 1 m). In wind too: PX4 keeps its accelerations there, and a
model that lowered them drifted by a tenth of a second per leg.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from services.calculation.outputs import load_mission
from services.calculation.pipeline import calculate
from services.calculation.prediction import WeatherModel, resolve_vehicle
from services.calculation.prediction.autopilot import CYCLE_S
from services.sim_vehicle.offline import fly_offline
from services.sim_vehicle.vehicle import SimVehicleConfig
from shared.mavlink.commands import MavCmd

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


@pytest.mark.parametrize("wind_en_m_s", [(0.0, 0.0), (4.0, 3.0)], ids=["still air", "5 m/s wind"])
def test_every_waypoint_is_reached_when_predicted(wind_en_m_s: tuple[float, float]) -> None:
    """On the planned airframe, in still air and in a steady wind (predicted and flown)."""
    spec = load_mission(EXAMPLES / "hv_tower.yaml")
    products = calculate(spec, weather=WeatherModel(wind_enu_m_s=(*wind_en_m_s, 0.0)))
    assert products.prediction is not None and len(products.missions) == 1
    mission = products.missions[0]
    t = spec.takeoff
    config = SimVehicleConfig(gcs_port=None, speed_factor=0.0, home_latitude_deg=t.latitude_deg,
                              home_longitude_deg=t.longitude_deg, home_altitude_amsl_m=t.altitude_amsl_m,
                              wind_east_m_s=wind_en_m_s[0], wind_north_m_s=wind_en_m_s[1],
                              **resolve_vehicle(spec.vehicle.model).airframe())
    flight = fly_offline(config, mission)
    goto = {it.waypoint_index: it.seq for it in mission.items if it.command == MavCmd.NAV_WAYPOINT}
    predicted = products.prediction.instructions.arrival_s
    inspection = [w for w, wp in enumerate(products.plan.flight_plan.waypoints) if wp.role == "inspection"]
    assert len(inspection) > 80
    flown = np.array([flight.arrived[goto[w]] for w in inspection])
    drift = flown - np.array([predicted[w] for w in inspection])
    drift -= drift[0]  # both clocks from the first inspection waypoint
    # the vehicle enters the radius in the predicted cycle on most legs, and never drifts away for long
    steps = np.diff(drift)
    assert np.mean(np.abs(steps) < 0.5 * CYCLE_S) > 0.6, np.round(steps, 3)
    assert np.max(np.abs(drift)) < 0.5, np.round(drift, 3)
