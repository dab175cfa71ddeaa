"""Golden traces recorded from PX4 v1.16 SITL (``bench/px4_golden.py``) and how a model is held to them.

A golden bundle (``tests/data/px4/<mission>/``) is one flight of one MAVLink mission on PX4 itself: the plan
it was translated from, the mission as flown, PX4's position estimate and the simulated airframe's true
position on PX4's clock, and when each item became current. A model (the predictor, the simulated
vehicle) flies *that* mission and is compared the way the evaluation compares a flight: both put on
their own lift-off clock (the 1 m crossing above the ground level), the duration from lift-off to
touch-down, and the 3-D RMS after the best time shift within 10 s.
"""

from __future__ import annotations

import csv
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from services.calculation.prediction import GuidanceParams, resolve_vehicle
from services.drone_interface.evaluation import detect_liftoff, detect_touchdown, search_time_offset
from services.drone_interface.legs import manoeuvres, waypoint_durations, waypoint_starts
from services.sim_vehicle.offline import OfflineFlight, fly_offline
from services.sim_vehicle.vehicle import SimVehicleConfig
from shared.mavlink.commands import MavCmd
from shared.messages.mavlink import MavMission
from shared.messages.plan import FlightPlan, MeasurementPlan

DATA = Path(__file__).resolve().parents[1] / "data" / "px4"
THRESHOLD_M = 1.0  # PX4's height estimate drifts 0.3-0.8 m on the ground
NAV_WAYPOINT = MavCmd.NAV_WAYPOINT

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class Golden:
    meta: dict[str, object]
    plan: FlightPlan
    measurements: MeasurementPlan
    mission: MavMission
    t_s: FloatArray
    enu_m: FloatArray  # PX4's estimate
    true_enu_m: FloatArray  # the SIH airframe
    item_started_s: dict[int, float]
    t_b_s: FloatArray | None = None  # a second PX4 flight of the same mission
    enu_b_m: FloatArray | None = None
    true_enu_b_m: FloatArray | None = None
    item_started_b_s: dict[int, float] | None = None

    def spread(self, *, truth: bool = False) -> Comparison:
        """PX4's own run-to-run spread: the second flight compared with the first as a model would be."""
        assert self.t_b_s is not None and self.enu_b_m is not None and self.true_enu_b_m is not None
        track = self.true_enu_b_m if truth else self.enu_b_m
        armed = float(self.meta["armed_time_b_s"])  # type: ignore[arg-type]
        before = (self.t_b_s <= armed) & (self.t_b_s >= armed - 3.0)
        ground = float(np.median(track[before, 2]))
        keep = self.t_b_s >= armed  # from the arming on, standing on its own ground level
        start = np.vstack([[track[keep][0, 0], track[keep][0, 1], ground], track[keep]])
        t = np.concatenate([[self.t_b_s[keep][0] - 1e-3], self.t_b_s[keep]])
        return compare(self, t, start, truth=truth)

    def bound(self, *, truth: bool = False) -> tuple[float, float]:
        """What a model of PX4 must meet here: issue 13's targets (duration within 3 %, 3-D RMS within
        1.5 m) or PX4's own spread between its two flights, where that is larger."""
        s = self.spread(truth=truth)
        return max(3.0, abs(s.duration_error_percent)), max(1.5, s.rms_3d_m)

    def guidance(self) -> GuidanceParams:
        """PX4 v1.16.0's defaults (what the golden flights ran with) with the cruise speed the mission's
        DO_CHANGE_SPEED sets (PX4 v1.16 takes param 2 of any as its horizontal speed)."""
        speeds = [float(i.param2) for i in self.mission.items if i.command == MavCmd.DO_CHANGE_SPEED
                  and i.param2 is not None and i.param2 > 0.0]
        return GuidanceParams(mpc_xy_cruise_m_s=speeds[-1]) if speeds else GuidanceParams()

    def settle_s(self) -> list[float]:
        """Per flight-plan waypoint, the hold PX4 was given before its captures (NAV_WAYPOINT param 1)."""
        held = {i.waypoint_index: float(i.param1 or 0.0) for i in self.mission.items
                if i.command == NAV_WAYPOINT}
        return [held.get(w.index, 0.0) for w in self.plan.waypoints]


def sih_flight(plan: FlightPlan, mission: MavMission) -> OfflineFlight:
    """The simulated vehicle as PX4 SITL's SIH quadrotor (the catalog's ``px4_sih_quadx`` airframe), standing
    at the plan's origin, flying ``mission`` offline."""
    o = plan.origin
    config = SimVehicleConfig(instance=0, gcs_port=None, api_port=None, speed_factor=1.0,
                              home_latitude_deg=o.latitude_deg, home_longitude_deg=o.longitude_deg,
                              home_altitude_amsl_m=o.altitude_amsl_m,
                              **resolve_vehicle("px4_sih_quadx").airframe())
    return fly_offline(config, mission)


def _items(path: Path) -> dict[int, float]:
    return {int(r["seq"]): float(r["started_s"]) for r in csv.DictReader(path.open())}


def load_golden(name: str) -> Golden:
    folder = DATA / name
    rows = list(csv.DictReader((folder / "trace.csv").open()))
    col = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
    items = _items(folder / "items.csv")
    second: dict[str, FloatArray] = {}
    if (folder / "trace_b.csv").exists():
        rows_b = list(csv.DictReader((folder / "trace_b.csv").open()))
        second = {k: np.array([float(r[k]) for r in rows_b]) for k in rows_b[0]}
    meta = json.loads((folder / "meta.json").read_text())
    heading = float(col["heading_deg"][np.searchsorted(col["t_s"], float(meta["armed_time_s"]))])
    return Golden(
        meta=meta,
        # the plan for the vehicle as it stood: PX4 climbs at that heading and turns at the first waypoint
        plan=FlightPlan.model_validate_json((folder / "flight_plan.json").read_text()).standing_at(heading),
        measurements=MeasurementPlan.model_validate_json((folder / "measurement_plan.json").read_text()),
        mission=MavMission.model_validate_json((folder / "mission.json").read_text()),
        t_s=col["t_s"],
        enu_m=np.column_stack([col["east_m"], col["north_m"], col["up_m"]]),
        true_enu_m=np.column_stack([col["true_east_m"], col["true_north_m"], col["true_up_m"]]),
        item_started_s=items,
        t_b_s=second.get("t_s"),
        enu_b_m=np.column_stack([second["east_m"], second["north_m"], second["up_m"]]) if second else None,
        true_enu_b_m=(np.column_stack([second["true_east_m"], second["true_north_m"], second["true_up_m"]])
                      if second else None),
        item_started_b_s=_items(folder / "items_b.csv") if (folder / "items_b.csv").exists() else None,
    )


@dataclass(frozen=True)
class Comparison:
    px4_s: float
    model_s: float
    duration_error_percent: float
    rms_3d_m: float
    offset_s: float
    px4_liftoff_s: float
    model_liftoff_s: float


def _airborne(t: FloatArray, up: FloatArray, after_s: float) -> tuple[float, float]:
    lift = detect_liftoff(t, up, THRESHOLD_M, after_s=after_s)
    assert lift is not None, "never lifts off"
    down = detect_touchdown(t, up - up[-1], THRESHOLD_M, after_s=lift)
    assert down is not None, "never lands"
    return lift, down


def compare(golden: Golden, t_s: FloatArray, enu_m: FloatArray, *, truth: bool = False) -> Comparison:
    """The model's track ``t_s (N,)``, ``enu_m (N, 3)`` (plan frame, up from take-off) against PX4's
    estimate (``truth``: against the simulated airframe's true position)."""
    px4 = golden.true_enu_m if truth else golden.enu_m
    armed = float(golden.meta["armed_time_s"])  # type: ignore[arg-type]
    ground = float(np.median(px4[(golden.t_s <= armed) & (golden.t_s >= armed - 3.0), 2]))
    p_lift, p_down = _airborne(golden.t_s, px4[:, 2] - ground, armed)
    m_lift, m_down = _airborne(t_s, enu_m[:, 2] - enu_m[0, 2], float(t_s[0]))
    flying = (golden.t_s >= p_lift) & (golden.t_s <= p_down)
    flown = px4[flying] - np.array([0.0, 0.0, ground])
    model = enu_m - np.array([0.0, 0.0, enu_m[0, 2]])
    offset, _, rms = search_time_offset(golden.t_s[flying] - p_lift, flown, t_s - m_lift, model,
                                        max_offset_s=10.0)
    return Comparison(px4_s=p_down - p_lift, model_s=m_down - m_lift,
                      duration_error_percent=100.0 * ((m_down - m_lift) / (p_down - p_lift) - 1.0),
                      rms_3d_m=float(np.min(rms)), offset_s=offset, px4_liftoff_s=p_lift,
                      model_liftoff_s=m_lift)


def flown_manoeuvre_durations(plan: FlightPlan, mission: MavMission, t_s: FloatArray, enu_m: FloatArray,
                              item_started_s: dict[int, float], armed_s: float) -> dict[int, float]:
    """Per flight-plan waypoint, how long a vehicle spent on the leg ending there and at it
    (:mod:`services.drone_interface.legs`): its track ``t_s``, ``enu_m`` (the plan's frame) standing on its
    ground level for the 3 s before arming at ``armed_s``, and when each item of ``mission`` became
    current."""
    ground = float(np.median(enu_m[(t_s <= armed_s) & (t_s >= armed_s - 3.0), 2]))
    lift, down = _airborne(t_s, enu_m[:, 2] - ground, armed_s)
    return waypoint_durations(waypoint_starts(mission, item_started_s), lift, down, manoeuvres(plan))


def px4_manoeuvre_durations(golden: Golden, *, second: bool = False, truth: bool = False) -> dict[int, float]:
    """:func:`flown_manoeuvre_durations` of a golden PX4 flight, on PX4's own clock, from its position
    estimate's lift-off to its touch-down (``truth``: the airframe's); ``second``: the second flight
    (PX4's run-to-run spread)."""
    if second:
        assert golden.t_b_s is not None and golden.enu_b_m is not None and golden.item_started_b_s is not None
        assert golden.true_enu_b_m is not None
        t, items = golden.t_b_s, golden.item_started_b_s
        track = golden.true_enu_b_m if truth else golden.enu_b_m
        armed = float(golden.meta["armed_time_b_s"])  # type: ignore[arg-type]
    else:
        t, items = golden.t_s, golden.item_started_s
        track = golden.true_enu_m if truth else golden.enu_m
        armed = float(golden.meta["armed_time_s"])  # type: ignore[arg-type]
    return flown_manoeuvre_durations(golden.plan, golden.mission, t, track, items, armed)


def model_manoeuvre_durations(plan: FlightPlan, t_s: FloatArray, enu_m: FloatArray,
                              starts: dict[int, float]) -> dict[int, float]:
    """The same for a model's flight of a plan: its track (for its lift-off and touch-down; it starts on
    the ground) and when it took each waypoint up."""
    lift, down = _airborne(t_s, enu_m[:, 2] - enu_m[0, 2], float(t_s[0]))
    return waypoint_durations(starts, lift, down, manoeuvres(plan))


MANOEUVRE_TOLERANCE_S = {"take-off": 0.5}
"""How far outside PX4's own two flights a model's time for one manoeuvre may fall: 0.25 s, and 0.5 s for
the take-off, which PX4 accepts on its height estimate (NAV_MC_ALT_RAD below the target): that estimate
sat 0.2-0.35 m off the airframe's true height in the golden flights while the vehicle closed in at
0.5 m/s, which moves the acceptance 0.4-0.7 s either way and neither model (nor a second PX4 flight)
can know which."""
DEFAULT_MANOEUVRE_TOLERANCE_S = 0.25


def manoeuvre_misses(golden: Golden, model: dict[int, float], *, truth: bool = False) -> list[str]:
    """Every waypoint whose manoeuvre the model times more than its MANOEUVRE_TOLERANCE_S outside the
    range of PX4's two flights (empty: every manoeuvre within PX4's own spread, widened by the tolerance)."""
    a = px4_manoeuvre_durations(golden, truth=truth)
    b = px4_manoeuvre_durations(golden, second=True, truth=truth)
    names = manoeuvres(golden.plan)
    misses = []
    for w, px4_a in a.items():
        low, high = min(px4_a, b.get(w, px4_a)), max(px4_a, b.get(w, px4_a))
        got = model.get(w)
        slack = MANOEUVRE_TOLERANCE_S.get(names[w], DEFAULT_MANOEUVRE_TOLERANCE_S)
        if got is None or not low - slack <= got <= high + slack:
            misses.append(f"waypoint {w} ({names[w]}): model {got} s, PX4 {low:.2f}-{high:.2f} s")
    return misses
