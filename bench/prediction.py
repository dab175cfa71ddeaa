"""Benchmark: prediction accuracy — fly the example missions on the simulated vehicle and compare.

Usage: python bench/prediction.py [--speed-factor 20] [--missions hv_tower,complex,...] [--wind E,N]

For each mission: `calculate` (plans, PX4-guided prediction, MAVLink upload) → a simulated PX4-like
vehicle booted at the take-off point with the planned vehicle's airframe (``ApmModel.airframe``) (its own thread,
real UDP) → the drone interface's controller
uploads, verifies, arms and starts it → the flight is recorded to MCAP as the drone interface records
it → `evaluate` aligns flown and predicted at lift-off. Still air unless ``--wind E,N`` (m/s, steady, the
same for the prediction and the vehicle). Prints one row per mission with the targets of issue 4 beside
them (duration within 3 %, position RMS under 1 m, in still air); never fails on a figure.
"""

from __future__ import annotations

import argparse
import platform
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from services.calculation.outputs import load_mission  # noqa: E402
from services.calculation.pipeline import calculate, write_outputs  # noqa: E402
from services.calculation.prediction import WeatherModel, resolve_vehicle  # noqa: E402
from services.drone_interface.controller import VehicleController  # noqa: E402
from services.drone_interface.evaluation import evaluate  # noqa: E402
from services.drone_interface.link import VehicleLink  # noqa: E402
from services.drone_interface.recording import FlightRecorder  # noqa: E402
from services.sim_vehicle.vehicle import SimVehicleConfig, run_vehicle  # noqa: E402
from shared.bus import keys  # noqa: E402
from shared.messages.base import MdsMessage  # noqa: E402
from shared.messages.telemetry import VehiclePosition  # noqa: E402
from shared.netem import free_udp_port  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def fly(name: str, speed_factor: float, work: Path, instance: int, wind_en_m_s: tuple[float, float] = (0.0, 0.0)
        ) -> dict[str, object]:
    spec = load_mission(EXAMPLES / f"{name}.yaml")
    spec = spec.model_copy(update={"vehicle": spec.vehicle.model_copy(update={"id": "1"})})
    products = calculate(spec, weather=WeatherModel(wind_enu_m_s=(*wind_en_m_s, 0.0)))
    prediction_dir = work / name / "prediction"
    write_outputs(products, prediction_dir)
    if len(products.missions) > 1:
        return {"mission": name, "note": f"{len(products.missions)} flights: not compared"}
    t = spec.takeoff
    api_port = free_udp_port()
    apm = resolve_vehicle(spec.vehicle.model)  # the simulated airframe is the vehicle planned for
    config = SimVehicleConfig(instance=instance, gcs_port=None, api_port=api_port, speed_factor=speed_factor,
                              home_latitude_deg=t.latitude_deg, home_longitude_deg=t.longitude_deg,
                              home_altitude_amsl_m=t.altitude_amsl_m, wind_east_m_s=wind_en_m_s[0],
                              wind_north_m_s=wind_en_m_s[1], **apm.airframe())
    stop = threading.Event()
    vehicle = threading.Thread(target=run_vehicle, args=(config, stop), daemon=True)
    vehicle.start()
    recording = work / name / "flight.mcap"
    recorder = FlightRecorder(recording, metadata={"mission_id": spec.id, "vehicle_id": "1", "flight_index": "0"})
    lock = threading.Lock()

    def publish(kind: str, message: MdsMessage) -> None:
        key = keys.vehicle_state("1") if kind == "status" else keys.vehicle_telemetry("1", kind)
        now = time.time_ns()
        with lock:
            recorder.write_message(key.expr, message, now)
            if isinstance(message, VehiclePosition):
                recorder.write_location(message, now)

    link = VehicleLink(f"udpin:127.0.0.1:{api_port}")
    controller = VehicleController("1", link, publish)
    started = time.monotonic()
    try:
        deadline = time.monotonic() + 20
        while controller.phase != "idle" and time.monotonic() < deadline:
            time.sleep(0.05)
        controller.upload(products.missions[0])
        controller.start(spec.id)
        predicted = products.prediction.summary.duration_s if products.prediction else 0.0
        deadline = time.monotonic() + 3 * predicted / max(speed_factor, 1.0) + 60
        while controller.phase != "landed" and time.monotonic() < deadline:
            time.sleep(0.2)
        time.sleep(1.0)
    finally:
        controller.close()
        link.close()
        stop.set()
        vehicle.join(5)
        with lock:
            recorder.close()
    if controller.phase != "landed":
        return {"mission": name, "note": f"did not land in time (phase {controller.phase})"}
    report = evaluate(recording, prediction_dir, work / name / "evaluation")
    return {
        "mission": name,
        "predicted_s": report.duration.predicted_s,
        "flown_s": report.duration.flown_s,
        "duration_error_percent": report.duration.error_percent,
        "rms_3d_m": report.position.rms_3d_m,
        "rms_horizontal_m": report.position.horizontal_rms_m,
        "offset_s": report.alignment.time_offset_s,
        "captures": f"{report.measurements.camera_captures}/{report.measurements.planned_captures}",
        "wall_s": time.monotonic() - started,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed-factor", type=float, default=20.0)
    parser.add_argument("--missions", default="hv_tower,complex,cell_tower,oblique_cylinder,solar_field")
    parser.add_argument("--keep", default=None, help="keep the recordings and reports in this folder")
    parser.add_argument("--wind", default="0,0", help="steady wind east,north (m/s), predicted and flown")
    args = parser.parse_args()
    wind = tuple(float(x) for x in args.wind.split(","))
    print(f"prediction benchmark — {platform.node()}, Python {platform.python_version()}, simulated vehicle at "
          f"{args.speed_factor:g}x, wind {wind[0]:g} m/s east {wind[1]:g} m/s north (targets: duration within 3 %, position RMS under 1 m)", flush=True)
    print(f"  {'mission':18s} {'predicted_s':>11s} {'flown_s':>8s} {'dur_err':>8s} {'rms_3d':>7s} {'rms_h':>6s} "
          f"{'offset':>7s} {'captures':>9s}", flush=True)
    with tempfile.TemporaryDirectory() as tmp_dir:
        tmp = args.keep or tmp_dir
        for k, name in enumerate(args.missions.split(",")):
            row = fly(name.strip(), args.speed_factor, Path(tmp), instance=90 + k, wind_en_m_s=wind)  # type: ignore[arg-type]
            if "note" in row:
                print(f"  {row['mission']:18s} {row['note']}", flush=True)
                continue
            print(f"  {row['mission']:18s} {row['predicted_s']:11.1f} {row['flown_s']:8.1f} "
                  f"{row['duration_error_percent']:+7.2f}% {row['rms_3d_m']:6.2f}m {row['rms_horizontal_m']:5.2f}m "
                  f"{row['offset_s']:+6.2f}s {row['captures']:>9s}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
