"""Benchmark: prediction accuracy — fly the example missions on a vehicle and compare with the prediction.

Usage: python bench/prediction.py [--vehicle sim|px4] [--speed-factor F] [--repeat N]
                                  [--missions hv_tower,complex,...] [--wind E,N] [--keep DIR]
                                  [--px4-param NAME=VALUE ...] [--px4-full-log]

For each mission: `calculate` (plans, PX4-guided prediction, MAVLink upload) → a vehicle booted at the
take-off point → the drone interface's controller uploads, verifies, arms and starts it
(:func:`services.drone_interface.flight.fly_recorded`) → the flight is recorded to MCAP as the drone
interface records it → `evaluate` aligns flown and predicted at lift-off, on the vehicle's clock.

``--vehicle sim`` (default): the simulated PX4-like vehicle with the planned airframe
(``ApmModel.airframe``), its own thread, real UDP, 20x. ``--vehicle px4``: PX4 v1.16 SITL itself
(``MDS_PX4_SITL``, the ground truth), 5x, each mission flown twice to report PX4's own run-to-run spread
(duration and 3-D RMS between the two flights), predicted with the parameters read from that PX4 over
MAVLink (``--px4-param NAME=VALUE`` boots it with other values). Still air unless ``--wind E,N`` (m/s,
steady; the sim only). Prints one row per flight with the targets beside them (duration within 3 %; RMS
under 1 m on the sim, 1.5 m on PX4) and the host's mean load average during the flight (run PX4 on an
otherwise idle machine: see :class:`HostLoad`); never fails on a figure.
"""

from __future__ import annotations

import argparse
import os
import platform
import sys
import tempfile
import threading
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.calculation.outputs import load_mission
from services.calculation.pipeline import DEFAULT_GUIDANCE_SOURCE, calculate, write_outputs
from services.calculation.prediction import GuidanceParams, WeatherModel, resolve_vehicle
from services.drone_interface.evaluation import (
    GROUND_WINDOW_S,
    detect_liftoff,
    detect_touchdown,
    evaluate,
    load_flown,
    load_prediction,
    search_time_offset,
)
from services.drone_interface.flight import fly_recorded
from services.drone_interface.parameters import fetch_parameters
from services.sim_vehicle.vehicle import SimVehicleConfig, run_vehicle
from shared.geodesy import LocalFrame
from shared.netem import free_udp_port
from shared.px4_sitl import GUIDANCE_TOPICS, Px4Sitl, px4_sitl_path

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
EXAMPLE_NAMES = ("hv_tower", "oblique_cylinder", "oblique_stack", "cell_tower", "solar_field", "complex")
LIFTOFF_M = 1.0
"""Lift-off and touch-down threshold: PX4's altitude above home drifts 0.3-0.8 m on the ground."""


class HostLoad:
    """The host's 1-minute load average, sampled every 2 s while a flight runs: PX4 SITL's modules are not
    all held by its lockstep clock (its navigator is not), so on a busy machine they may run late on it."""

    def __init__(self) -> None:
        self.samples: list[float] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        while not self._stop.wait(2.0):
            self.samples.append(os.getloadavg()[0])

    def __enter__(self) -> HostLoad:
        self._thread.start()
        return self

    def __exit__(self, *_: object) -> None:
        self._stop.set()
        self._thread.join()

    @property
    def mean(self) -> float:
        return float(np.mean(self.samples)) if self.samples else os.getloadavg()[0]


def fly(name: str, speed_factor: float, work: Path, instance: int,
        wind_en_m_s: tuple[float, float] = (0.0, 0.0), vehicle: str = "sim",
        px4_params: dict[str, float] | None = None, px4_full_log: bool = False) -> dict[str, object]:
    spec = load_mission(EXAMPLES / f"{name}.yaml")
    vehicle_update: dict[str, object] = {"id": "1"}
    if vehicle == "px4":  # predicted for the airframe that flies: PX4 SITL's own quadrotor
        vehicle_update["model"] = "px4_sih_quadx"
    spec = spec.model_copy(update={"vehicle": spec.vehicle.model_copy(update=vehicle_update)})
    t = spec.takeoff
    home = (t.latitude_deg, t.longitude_deg, t.altitude_amsl_m)
    stop = threading.Event()
    px4: Px4Sitl | None = None
    guidance = None
    if vehicle == "px4":
        run_px4, why = px4_sitl_path()
        if run_px4 is None:
            raise SystemExit(f"--vehicle px4: {why}")
        px4 = Px4Sitl(run_px4, instance=instance, home_deg_m=home, speed=speed_factor,
                      workdir=work / name / "px4", params=px4_params,
                      logged_topics=GUIDANCE_TOPICS if px4_full_log else None).start()
        # predicted with the vehicle's own parameters, as the calculation service does for a vehicle
        guidance = GuidanceParams.from_px4_params(
            fetch_parameters(f"udpin:127.0.0.1:{px4.api_port}").values())
    try:
        products = calculate(spec, weather=WeatherModel(wind_enu_m_s=(*wind_en_m_s, 0.0)), guidance=guidance,
                             guidance_source=("PX4 SITL, read over MAVLink" if guidance
                                              else DEFAULT_GUIDANCE_SOURCE))
        prediction_dir = work / name / "prediction"
        write_outputs(products, prediction_dir)
        if len(products.missions) > 1:
            return {"mission": name, "note": f"{len(products.missions)} flights: not compared"}
        if px4 is not None:
            link_url = f"udpin:127.0.0.1:{px4.api_port}"
        else:
            api_port = free_udp_port()
            apm = resolve_vehicle(spec.vehicle.model)  # the simulated airframe is the vehicle planned for
            config = SimVehicleConfig(instance=instance, gcs_port=None, api_port=api_port,
                                      speed_factor=speed_factor, home_latitude_deg=home[0],
                                      home_longitude_deg=home[1], home_altitude_amsl_m=home[2],
                                      wind_east_m_s=wind_en_m_s[0], wind_north_m_s=wind_en_m_s[1],
                                      **apm.airframe())
            threading.Thread(target=run_vehicle, args=(config, stop), daemon=True).start()
            link_url = f"udpin:127.0.0.1:{api_port}"
        recording = work / name / "flight.mcap"
        predicted = products.prediction.summary.duration_s if products.prediction else 0.0
        with HostLoad() as load:
            result = fly_recorded(link_url, products.missions[0], recording,
                                  flight_timeout_s=3 * predicted / max(speed_factor, 1.0) + 60)
    finally:
        stop.set()
        if px4 is not None:
            px4.stop()
    if not result.landed:
        return {"mission": name, "note": f"failed: {result.error}"}
    report = evaluate(recording, prediction_dir, work / name / "evaluation", liftoff_threshold_m=LIFTOFF_M)
    return {
        "mission": name,
        "predicted_s": report.duration.predicted_s,
        "flown_s": report.duration.flown_s,
        "duration_error_percent": report.duration.error_percent,
        "rms_3d_m": report.position.rms_3d_m,
        "rms_horizontal_m": report.position.horizontal_rms_m,
        "offset_s": report.alignment.time_offset_s,
        "captures": f"{report.measurements.camera_captures}/{report.measurements.planned_captures}",
        "wall_s": result.wall_s,
        "host_load": load.mean,
    }


def run_spread(a: Path, b: Path, prediction_dir: Path) -> tuple[float, float]:
    """PX4's own run-to-run spread, measured as a prediction is: the flown durations' difference (% of
    the first) and the 3-D RMS of the second flight against the first, each on its own lift-off clock
    and then at the best shift within 10 s (``search_time_offset``, as the evaluation aligns)."""
    prediction = load_prediction(prediction_dir)
    origin = prediction.plan.origin
    frame = LocalFrame(origin.latitude_deg, origin.longitude_deg, origin.altitude_amsl_m)
    tracks = []
    for recording in (a, b):
        flown = load_flown(recording, frame)
        # heights over the ground level it stood at before arming, as the evaluation takes them (its last
        # GROUND_WINDOW_S): PX4's altitude above home sits 0.3-0.5 m off zero on the ground, and the home it
        # re-sets after landing drops it by as much (cell_tower, session 9: a touch-down 6 s late, the
        # spread 0.05 % for 0.76 %)
        armed = flown.armed_time_s or float(flown.time_s[0])
        before = (flown.time_s <= armed) & (flown.time_s >= armed - GROUND_WINDOW_S)
        h = flown.altitude_above_home_m
        ground = float(np.median(h[before])) if before.any() else float(h[0])
        t0 = detect_liftoff(flown.time_s, h - ground, LIFTOFF_M, after_s=armed)
        if t0 is None:
            raise SystemExit(f"{recording}: no lift-off")
        landing = ground + float(prediction.position_enu_m[-1, 2])
        t1 = detect_touchdown(flown.time_s, h - landing, LIFTOFF_M, after_s=t0)
        if t1 is None:
            raise SystemExit(f"{recording}: no touch-down")
        tracks.append((flown.time_s - t0, flown.position_enu_m, t1 - t0))
    (ta, pa, da), (tb, pb, db) = tracks
    keep = (ta >= 0) & (ta <= da)
    _, _, rms = search_time_offset(ta[keep], pa[keep], tb, pb, max_offset_s=10.0)
    return 100.0 * (db / da - 1.0), float(np.min(rms))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--vehicle", choices=("sim", "px4"), default="sim",
                        help="sim: the simulated vehicle; px4: PX4 v1.16 SITL (MDS_PX4_SITL), "
                             "the ground truth")
    parser.add_argument("--speed-factor", type=float, default=None, help="default 20 (sim), 5 (px4)")
    parser.add_argument("--repeat", type=int, default=None,
                        help="flights per mission (default 1 on the sim, 2 on PX4: its run-to-run spread)")
    parser.add_argument("--missions", default=",".join(EXAMPLE_NAMES), help="default: all six examples")
    parser.add_argument("--keep", default=None, help="keep the recordings and reports in this folder")
    parser.add_argument("--wind", default="0,0", help="steady wind east,north (m/s), predicted and flown")
    parser.add_argument("--px4-param", action="append", default=[], metavar="NAME=VALUE",
                        help="boot PX4 with this parameter (repeatable); the prediction reads PX4's "
                             "over MAVLink")
    parser.add_argument("--px4-full-log", action="store_true",
                        help="PX4 logs every publication of the guidance topics (GUIDANCE_TOPICS), not 5 Hz")
    args = parser.parse_args()
    px4_params = {}
    for text in args.px4_param:
        name, _, value = text.partition("=")
        px4_params[name.strip()] = float(value)
    wind = tuple(float(x) for x in args.wind.split(","))
    speed = args.speed_factor or (5.0 if args.vehicle == "px4" else 20.0)
    repeat = args.repeat or (2 if args.vehicle == "px4" else 1)
    what = "PX4 v1.16 SITL (SIH), timed on PX4's clock" if args.vehicle == "px4" else "simulated vehicle"
    print(f"prediction benchmark — {platform.node()}, Python {platform.python_version()}, "
          f"{what} at {speed:g}x, wind {wind[0]:g} m/s east {wind[1]:g} m/s north (targets: duration "
          f"within 3 %, position RMS under {'1.5' if args.vehicle == 'px4' else '1'} m)", flush=True)
    print(f"  {'mission':18s} {'run':>3s} {'predicted_s':>11s} {'flown_s':>8s} {'dur_err':>8s} "
          f"{'rms_3d':>7s} {'rms_h':>6s} {'offset':>7s} {'captures':>9s} {'load':>5s}", flush=True)
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = Path(args.keep or tmp_dir)
        for k, name in enumerate(args.missions.split(",")):
            name = name.strip()
            recordings = []
            for run in range(repeat):
                work = tmp / f"run{run}"
                instance = k if args.vehicle == "px4" else 90 + k
                row = fly(name, speed, work, instance=instance, wind_en_m_s=wind,  # type: ignore[arg-type]
                          vehicle=args.vehicle, px4_params=px4_params, px4_full_log=args.px4_full_log)
                if "note" in row:
                    print(f"  {row['mission']:18s} {run:3d} {row['note']}", flush=True)
                    continue
                recordings.append(work / name / "flight.mcap")
                print(f"  {row['mission']:18s} {run:3d} {row['predicted_s']:11.1f} {row['flown_s']:8.1f} "
                      f"{row['duration_error_percent']:+7.2f}% {row['rms_3d_m']:6.2f}m "
                      f"{row['rms_horizontal_m']:5.2f}m {row['offset_s']:+6.2f}s {row['captures']:>9s} "
                      f"{row['host_load']:5.2f}", flush=True)
            for a in range(len(recordings)):  # every pair: PX4's spread is itself a lottery
                for b in range(a + 1, len(recordings)):
                    spread_pct, spread_m = run_spread(recordings[a], recordings[b],
                                                      tmp / "run0" / name / "prediction")
                    print(f"  {name:18s} run-to-run spread {b} vs {a}: duration {spread_pct:.2f} %, "
                          f"3-D RMS {spread_m:.2f} m", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
