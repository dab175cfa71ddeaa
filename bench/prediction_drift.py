"""Diagnostic: where the prediction and the simulated vehicle drift apart, waypoint by waypoint.

Usage: python bench/prediction_drift.py [--missions hv_tower,cell_tower] [--top 10]

Runs the simulated vehicle *in process* (no sockets, no pacing: seconds per mission) on the mission the
calculation translates, with the planned airframe (and optionally a steady wind, ``--wind E,N``, predicted
and flown), and compares it with the prediction:

* per waypoint, the simulated vehicle's reach time (its ``ItemReached`` for the waypoint's item) against
  the model's ``arrival_s``, both counted from lift-off; the drift is their difference, and its growth
  from one waypoint to the next is what a leg or a hold adds;
* the position RMS at lift-off alignment (no offset refinement), the figure the drift drives.

Not the issue's benchmark (``bench/prediction.py`` flies over MAVLink and records to MCAP): this one is
for finding which kind of leg or hold the two autopilot models disagree on. Prints, never fails.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections import defaultdict
from pathlib import Path
from typing import TypedDict

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.calculation.outputs import load_mission
from services.calculation.pipeline import calculate
from services.calculation.prediction import WeatherModel, resolve_vehicle
from services.drone_interface.evaluation import detect_liftoff, detect_touchdown
from services.sim_vehicle.offline import fly_offline
from services.sim_vehicle.vehicle import SimVehicleConfig
from shared.geodesy import LocalFrame
from shared.mavlink.commands import MavCmd

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
LIFTOFF_M = 0.3
POSITION = (MavCmd.NAV_WAYPOINT, MavCmd.NAV_TAKEOFF, MavCmd.NAV_LAND)


class DriftRow(TypedDict, total=False):
    """One mission's comparison (only ``mission`` and ``note`` when it is not compared)."""

    mission: str
    note: str
    rms_m: float
    flown_s: float
    predicted_s: float
    arrive: dict[int, float]
    depart: dict[int, float]
    roles: list[str]
    kinds: list[str]
    holds: list[float]


def _items(mission) -> tuple[dict[int, int], dict[int, int]]:
    """Per waypoint, its go-to item and its last navigation item."""
    goto: dict[int, int] = {}  # waypoint -> its NAV_WAYPOINT (take-off, land) item
    last_item: dict[int, int] = {}  # waypoint -> its last NAV item (the delay, if it holds)
    for it in mission.items:
        if it.waypoint_index is not None:
            if it.command in POSITION:
                goto[it.waypoint_index] = it.seq
            if it.command in (*POSITION, MavCmd.NAV_DELAY):
                last_item[it.waypoint_index] = it.seq
    return goto, last_item


def _kind(a, b) -> str:
    """A leg's shape: horizontal, up, down or oblique, short or long (4 m), with a turn of heading or not."""
    d = np.subtract(b.position_enu_m, a.position_enu_m)
    h, v = math.hypot(d[0], d[1]), d[2]
    shape = ("up" if v > 0 else "down") if h < 0.05 else "horizontal" if abs(v) < 0.05 else "oblique"
    turn = abs((b.yaw_deg - a.yaw_deg + 180.0) % 360.0 - 180.0) > 1.0
    return f"{shape} {'long' if math.hypot(h, v) > 4.0 else 'short'}{' +yaw' if turn else ''}"


def fly(name: str, wind_en_m_s: tuple[float, float] = (0.0, 0.0)) -> DriftRow:
    spec = load_mission(EXAMPLES / f"{name}.yaml")
    products = calculate(spec, weather=WeatherModel(wind_enu_m_s=(*wind_en_m_s, 0.0)))
    if len(products.missions) != 1 or products.prediction is None:
        return {"mission": name, "note": "several flights: not compared"}
    mission = products.missions[0]
    apm = resolve_vehicle(spec.vehicle.model)
    t = spec.takeoff
    config = SimVehicleConfig(instance=1, gcs_port=None, api_port=None, speed_factor=0.0,
                              home_latitude_deg=t.latitude_deg, home_longitude_deg=t.longitude_deg,
                              home_altitude_amsl_m=t.altitude_amsl_m, wind_east_m_s=wind_en_m_s[0],
                              wind_north_m_s=wind_en_m_s[1], **apm.airframe())
    flight = fly_offline(config, mission, max_flight_s=3.0 * products.prediction.summary.duration_s + 120.0)
    goto, last_item = _items(mission)
    arrived = {w: flight.arrived[seq] for w, seq in goto.items() if seq in flight.arrived}
    departed = {w: flight.completed[seq] for w, seq in last_item.items() if seq in flight.completed}
    origin = products.plan.flight_plan.origin
    frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m)
    t_s = flight.t_s
    enu = frame.geodetic_to_enu(flight.geodetic)
    up = enu[:, 2] - enu[0, 2]
    samples = products.prediction.samples
    pup = samples.position_enu_m[:, 2] - samples.position_enu_m[0, 2]
    # lift-off and touch-down as the evaluation finds them (both clocks on the physical events)
    liftoff = detect_liftoff(t_s, up, LIFTOFF_M)
    p_liftoff = detect_liftoff(samples.t_s, pup, LIFTOFF_M, min_airborne_s=0.0)
    if liftoff is None or p_liftoff is None:
        return {"mission": name, "note": "no lift-off (flown or predicted): not compared"}
    touchdown = detect_touchdown(t_s, up - up[-1], LIFTOFF_M, after_s=liftoff)
    p_touchdown = detect_touchdown(samples.t_s, pup - pup[-1], LIFTOFF_M, after_s=p_liftoff)
    if touchdown is None or p_touchdown is None:
        return {"mission": name, "note": "no touch-down (flown or predicted): not compared"}
    lag = p_liftoff
    tp = t_s - liftoff + lag
    inside = (tp >= 0.0) & (tp <= samples.t_s[-1])
    pred = np.column_stack([np.interp(tp[inside], samples.t_s, samples.position_enu_m[:, i])
                            for i in range(3)])
    rms = float(np.sqrt(np.mean(np.sum((enu[inside] - pred) ** 2, axis=1))))
    ins = products.prediction.instructions
    shift = -liftoff + lag
    arrive = {w: arrived[w] + shift - ins.arrival_s[w] for w in sorted(arrived) if 0 < w < len(ins.arrival_s)}
    depart = {w: departed[w] + shift - ins.departure_s[w] for w in sorted(departed)
              if 0 < w < len(ins.departure_s)}
    return {"mission": name, "rms_m": rms, "flown_s": touchdown - liftoff,
            "predicted_s": p_touchdown - p_liftoff,
            "arrive": arrive, "depart": depart,
            "roles": [w.role for w in products.plan.flight_plan.waypoints],
            "kinds": [_kind(a, b) for a, b in zip(products.plan.flight_plan.waypoints[:-1],
                                                   products.plan.flight_plan.waypoints[1:], strict=True)],
            "holds": [w.hover_s for w in products.plan.flight_plan.waypoints]}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--missions", default="hv_tower,complex,cell_tower,oblique_cylinder,solar_field")
    parser.add_argument("--top", type=int, default=8, help="waypoints with the largest drift steps to list")
    parser.add_argument("--wind", default="0,0", help="steady wind east,north (m/s), predicted and flown")
    args = parser.parse_args()
    east, north = (float(x) for x in args.wind.split(","))
    for name in args.missions.split(","):
        row = fly(name.strip(), (east, north))
        if "note" in row:
            print(f"{name}: {row['note']}")
            continue
        arrive, depart = row["arrive"], row["depart"]
        roles, holds = row["roles"], row["holds"]
        ws = [w for w in sorted(arrive) if w in depart and w - 1 in depart and roles[w] != "landing"]
        # what the leg into w adds (flight, up to entering the radius) and what w's stop adds (yaw, hold)
        leg = {w: arrive[w] - depart[w - 1] for w in ws}
        stop = {w: depart[w] - arrive[w] for w in ws}
        flown, predicted = row["flown_s"], row["predicted_s"]
        before_landing = depart[max(ws)]
        print(f"{name}: rms {row['rms_m']:.2f} m at lift-off alignment; lift-off to touch-down {flown:.1f} s "
              f"flown, {predicted:.1f} s predicted ({(predicted - flown) / flown * 100:+.2f} %); {len(ws)} "
              f"waypoints; drift (sim - model) {before_landing:+.3f} s before landing, "
              f"{flown - predicted:+.3f} s at touch-down, max |{max(abs(v) for v in depart.values()):.3f}| s")
        by_kind: dict[str, list[tuple[float, float]]] = defaultdict(list)
        for w in ws:
            by_kind[f"{row['kinds'][w - 1]}{' +hold' if holds[w] > 0 else ''}"].append((leg[w], stop[w]))
        for kind, v in sorted(by_kind.items()):
            a = np.array(v) * 1000
            print(f"    {kind:28s} n={len(a):4d}  leg mean {a[:, 0].mean():+7.1f} median "
                  f"{np.median(a[:, 0]):+7.1f} ms"
                  f"   stop mean {a[:, 1].mean():+7.1f} median {np.median(a[:, 1]):+7.1f} ms")
        for w in sorted(ws, key=lambda w: -abs(leg[w]) - abs(stop[w]))[: args.top]:
            print(f"    waypoint {w:4d} ({roles[w]}, hold {holds[w]:g} s): leg {leg[w] * 1000:+7.1f} ms, "
                  f"stop "
                  f"{stop[w] * 1000:+7.1f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
