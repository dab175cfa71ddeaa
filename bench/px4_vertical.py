"""Diagnostic: PX4's vertical legs against the prediction's, from a kept PX4 flight with full-rate logs.

Usage: python bench/px4_vertical.py DIR/run0/cell_tower [DIR/run0/oblique_cylinder ...]

For a flight kept by ``bench/prediction.py --vehicle px4 --keep DIR --px4-full-log`` (its PX4 ULog with
``trajectory_setpoint`` and ``vehicle_local_position`` at full rate, and the prediction folder it was flown
from), predicted again as ``bench/px4_legs.py --flight`` predicts it, the climbs and descents of the plan
(``services.drone_interface.legs.manoeuvres``) are compared four ways:

1. **Acceptance**: per NAV_WAYPOINT with a hold, the reach time PX4 implies (the next reported item's start
   after the waypoint's minus its hold) against the first time its estimate was inside the item's horizontal
   radius and NAV_MC_ALT_RAD: how late PX4 accepts after the geometry allows it.
2. **Time stretch**: PositionSmoothing slows the trajectory by ``1 - |traj - estimate|_xy / MPC_XY_ERR_MAX``
   unless the estimate is ahead of the trajectory's horizontal velocity: the mean stretch PX4 applied while
   the trajectory moved vertically, the share of "ahead", and the trajectory's horizontal speed there.
3. **Progress** from the leg's start: the trajectory's and the vehicle's (PX4's estimate) height gained at
   fixed times, PX4 against the model.
4. **The hold's end** (the next leg's start): how far the trajectory still is from the waypoint, and how far
   the vehicle is from the trajectory, after a leg of the same kind.

Prints medians; never fails on a figure. Session 13's findings are in the README ("PX4's time stretch on
vertical legs is a coin flip").
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import services.calculation.prediction.instructions as instructions  # noqa: E402
from services.calculation.outputs import load_mission  # noqa: E402
from services.calculation.pipeline import flight_missions  # noqa: E402
from services.calculation.prediction import GuidanceParams, predict  # noqa: E402
from services.drone_interface.legs import manoeuvres, waypoint_starts  # noqa: E402
from services.drone_interface.ulog import read_ulog  # noqa: E402
from shared.messages.plan import FlightPlan, MeasurementPlan  # noqa: E402
from shared.messages.trajectory import PredictionSummary  # noqa: E402

KINDS = ("climb", "descent")
PROGRESS_S = np.array([0.2, 0.4, 0.6, 0.8, 1.0, 1.2, 1.5])
NAV_MC_ALT_RAD_M = 0.8
XY_ERR_MAX_M = 2.0


def _topics(path: Path, names: list[str]) -> dict[str, dict[str, np.ndarray]]:
    from pyulog import ULog

    return {d.name: d.data for d in ULog(str(path), names).data_list if d.multi_id == 0}


def report(flight: Path) -> None:
    source = flight / "prediction"
    plan = FlightPlan.model_validate_json((source / "flight_plan.json").read_text())
    measurements = MeasurementPlan.model_validate_json((source / "measurement_plan.json").read_text())
    summary = PredictionSummary.model_validate_json((source / "summary.json").read_text())
    guidance = GuidanceParams.from_px4_params(
        json.loads((source / "guidance.json").read_text())["parameters"])
    spec = load_mission(ROOT / "examples" / f"{flight.name}.yaml")
    spec = spec.model_copy(
        update={"vehicle": spec.vehicle.model_copy(update={"id": "1", "model": "px4_sih_quadx"})})
    (mission,) = flight_missions(plan, measurements, spec, summary)
    ulog = sorted((flight / "px4" / "log").glob("*/*.ulg"))[-1]
    log = read_ulog(ulog)
    if log.armed_time_s is None:
        raise SystemExit(f"{ulog}: PX4 never armed")
    plan = plan.standing_at(float(np.interp(log.armed_time_s, log.time_s, log.heading_deg)))
    captured = {}
    fly = instructions.fly

    def keep(*args, **kwargs):  # the model's own cycles: its trajectory beside its vehicle
        captured["flown"] = fly(*args, **kwargs)
        return captured["flown"]

    instructions.fly = keep
    try:
        predict(plan, measurements, vehicle="px4_sih_quadx", guidance=guidance,
                settle_s=list(summary.settle_s) or None)
    finally:
        instructions.fly = fly
    flown = captured["flown"]
    mt, mref, mveh = np.asarray(flown.t), np.asarray(flown.ref_p), np.asarray(flown.p)
    m_off = mveh[0, 2] - plan.waypoints[0].position_enu_m[2]  # the model flies in its own frame's heights

    t = _topics(ulog, ["trajectory_setpoint", "vehicle_local_position", "vehicle_global_position",
                       "home_position"])
    ts, lp = t["trajectory_setpoint"], t["vehicle_local_position"]
    tt, lt = ts["timestamp"] * 1e-6, lp["timestamp"] * 1e-6
    traj_up, est_up = -ts["position[2]"], -lp["z"]
    ex, ey = np.interp(tt, lt, lp["x"]), np.interp(tt, lt, lp["y"])
    dx, dy = ts["position[0]"] - ex, ts["position[1]"] - ey
    vx, vy, vz = ts["velocity[0]"], ts["velocity[1]"], -ts["velocity[2]"]
    dist = np.hypot(dx, dy)
    ahead = (dx * vx + dy * vy) < 0.0  # PositionSmoothing: no stretch while the estimate is ahead
    stretch = np.where(ahead, 1.0, 1.0 - np.clip(dist / XY_ERR_MAX_M, 0.0, 1.0))
    # the plan's heights in PX4's local frame: the estimate's height above home, shifted
    height = log.altitude_above_home_m + plan.waypoints[0].position_enu_m[2]
    to_local = float(np.median(np.interp(log.time_s, lt, est_up) - height))

    starts = waypoint_starts(mission, log.item_started_s)
    names = manoeuvres(plan)
    # per waypoint: its NAV_WAYPOINT item's hold and when the vehicle took up the item after it (the hold
    # ended then: camera items and the hover's NAV_DELAY follow)
    reached: dict[int, float] = {}
    reported = sorted(log.item_started_s)
    for item in mission.items:
        if item.command == 16 and item.waypoint_index is not None:
            after = [k for k in reported if k > item.seq]
            if after:
                reached[item.waypoint_index] = log.item_started_s[after[0]] - float(item.param1 or 0.0)
    print(f"{flight}: {log.software}")
    for kind in KINDS:
        sign = 1.0 if kind == "climb" else -1.0
        late, moving, prog_m, prog_p, end_m, end_p = [], [], [], [], [], []
        for w, name in names.items():
            if name != kind or w not in starts or w + 1 not in starts:
                continue
            target = plan.waypoints[w].position_enu_m[2]
            s_p, s_m = starts[w], flown.departure_s[w - 1]
            reach = reached.get(w, starts[w + 1])
            window = (log.time_s >= s_p) & (log.time_s <= reach + 0.5)
            inside = np.flatnonzero(np.abs(height[window] - target) <= NAV_MC_ALT_RAD_M)
            if inside.size:
                late.append(reach - log.time_s[window][inside[0]])
            m = (tt >= s_p) & (tt <= reach) & (np.abs(vz) > 0.05)
            if m.sum() >= 5:
                moving.append((stretch[m].mean(), ahead[m].mean(), np.hypot(vx[m], vy[m]).mean(),
                               dist[m].mean()))
            prog_p.append(sign * (np.interp(s_p + PROGRESS_S, lt, est_up) - np.interp(s_p, lt, est_up)))
            prog_m.append(sign * (np.interp(s_m + PROGRESS_S, mt, mveh[:, 2])
                                  - np.interp(s_m, mt, mveh[:, 2])))
            prog_p[-1] = np.concatenate([prog_p[-1], sign * (np.interp(s_p + PROGRESS_S, tt, traj_up)
                                                             - np.interp(s_p, tt, traj_up))])
            prog_m[-1] = np.concatenate([prog_m[-1], sign * (np.interp(s_m + PROGRESS_S, mt, mref[:, 2])
                                                             - np.interp(s_m, mt, mref[:, 2]))])
            if names.get(w - 1) == kind:  # the hold before this leg ended a leg of the same kind
                before = plan.waypoints[w - 1].position_enu_m[2]
                ref_m, veh_m = np.interp(s_m, mt, mref[:, 2]) - m_off, np.interp(s_m, mt, mveh[:, 2]) - m_off
                ref_p = np.interp(s_p, tt, traj_up) - to_local
                veh_p = np.interp(s_p, lt, est_up) - to_local
                end_m.append((sign * (before - ref_m), sign * (veh_m - ref_m)))
                end_p.append((sign * (before - ref_p), sign * (veh_p - ref_p)))
        n = len(PROGRESS_S)
        pm, pp = np.median(np.array(prog_m), axis=0), np.median(np.array(prog_p), axis=0)
        mv = np.array(moving) if moving else np.full((1, 4), np.nan)
        print(f"  {kind}: {len(prog_p)} legs")
        print(f"    acceptance after the geometry allows it: median {np.median(late):+.3f} s, "
              f"over 0.3 s: {int(np.sum(np.array(late) > 0.3))}")
        print(f"    while moving vertically: PX4's mean stretch {np.mean(mv[:, 0]):.3f}, "
              f"ahead {np.mean(mv[:, 1]):.0%} of the time, trajectory xy speed {np.mean(mv[:, 2]):.3f} m/s, "
              f"estimate {np.mean(mv[:, 3]):.3f} m across")
        print(f"    height gained at {PROGRESS_S.tolist()} s from the start (m):")
        print(f"      trajectory  PX4 {np.round(pp[n:], 3).tolist()}\n"
              f"                  model {np.round(pm[n:], 3).tolist()}")
        print(f"      vehicle     PX4 {np.round(pp[:n], 3).tolist()}\n"
              f"                  model {np.round(pm[:n], 3).tolist()}")
        if end_p:
            em, ep = np.median(np.array(end_m), axis=0), np.median(np.array(end_p), axis=0)
            print(f"    at the end of the hold after a {kind} ({len(end_p)}): trajectory short of the "
                  f"waypoint PX4 {ep[0]:.3f} m, model {em[0]:.3f} m; vehicle past the trajectory "
                  f"PX4 {ep[1]:+.3f} m, model {em[1]:+.3f} m")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("flight", nargs="+",
                        help="a kept PX4 flight with full-rate logs (DIR/run<k>/<mission>)")
    for flight in parser.parse_args().flight:
        report(Path(flight))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
