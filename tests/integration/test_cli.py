"""The README's offline commands as a user runs them: `mds calc`, `mds export`, `mds schema`, bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[2]


def mds(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "shared.cli", *args], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def test_calc_then_export_write_every_file(tmp_path: Path) -> None:
    out = tmp_path / "tower"
    result = mds("calc", "examples/hv_tower.yaml", "-o", str(out), "-q")
    assert result.returncode == 0, result.stderr
    assert "predicted (dji_s1000)" in result.stdout and "MAVLink (px4): 1 upload(s)" in result.stdout
    names = {p.name for p in out.iterdir()}
    assert names == {"flight_plan.json", "measurement_plan.json", "trajectory.csv", "summary.json",
                     "guidance.json", "mission.waypoints", "mission.plan", "mission.geojson", "mission.kml"}
    assert "autopilot parameters: PX4 v1.16.0 defaults" in result.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["duration_s"] > 0 and len(summary["flights"]) == 1
    assert (out / "trajectory.csv").read_text().splitlines()[0].startswith("t_s,east_m,north_m,up_m")
    again = tmp_path / "again"
    result = mds("export", str(out), "--mission", "examples/hv_tower.yaml", "--max-items", "100",
                 "-o", str(again))
    assert result.returncode == 0, result.stderr
    flights = sorted(p.name for p in again.glob("mission.flight*.waypoints"))
    assert len(flights) > 1, "a capacity of 100 items splits the tower into several flights"


def test_calc_predicts_with_a_vehicles_parameter_file_and_refuses_a_broken_one(tmp_path: Path) -> None:
    params = tmp_path / "vehicle.params"  # as QGroundControl saves a PX4 vehicle's parameters
    params.write_text("# Onboard parameters for Vehicle 1\n# Vehicle-Id Component-Id Name Value Type\n"
                      "1\t1\tMPC_Z_V_AUTO_UP\t1.000000000000000000\t9\n1\t1\tSYS_AUTOSTART\t4001\t6\n")
    default, own = tmp_path / "default", tmp_path / "own"
    assert mds("calc", "examples/hv_tower.yaml", "-o", str(default), "-q").returncode == 0
    result = mds("calc", "examples/hv_tower.yaml", "-o", str(own), "-q", "--params", str(params))
    assert result.returncode == 0, result.stderr
    assert f"autopilot parameters: {params}" in result.stdout
    guidance = json.loads((own / "guidance.json").read_text())
    assert guidance["source"] == str(params) and guidance["parameters"]["MPC_Z_V_AUTO_UP"] == 1.0
    # climbing at 1 m/s instead of 3 takes longer
    slower = json.loads((own / "summary.json").read_text())["duration_s"]
    assert slower > json.loads((default / "summary.json").read_text())["duration_s"] + 10.0
    params.write_text("1\t1\tMPC_Z_V_AUTO_UP\tquick\t9\n")
    broken = tmp_path / "broken"
    result = mds("calc", "examples/hv_tower.yaml", "-o", str(broken), "-q", "--params", str(params))
    assert result.returncode == 2 and "line 1: value 'quick' of MPC_Z_V_AUTO_UP" in result.stderr
    assert not broken.exists()


def test_a_bad_mission_names_the_field_and_writes_nothing(tmp_path: Path) -> None:
    mission = yaml.safe_load((ROOT / "examples" / "complex.yaml").read_text())
    mission["inspections"][1]["shape"]["radius_m"] = -2.0
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(mission))
    out = tmp_path / "out"
    result = mds("calc", str(bad), "-o", str(out), "-q")
    assert result.returncode == 2
    assert "inspections[1].shape.radius_m" in result.stderr
    assert not out.exists() or not any(out.iterdir())


def test_export_refuses_a_plan_of_another_mission(tmp_path: Path) -> None:
    out = tmp_path / "tower"
    assert mds("calc", "examples/hv_tower.yaml", "-o", str(out), "-q", "--no-prediction").returncode == 0
    result = mds("export", str(out), "--mission", "examples/complex.yaml")
    assert result.returncode == 2 and "the plan is of 'hv-tower-0001'" in result.stderr


def test_schema_export_writes_one_inlined_json_schema_per_message(tmp_path: Path) -> None:
    result = mds("schema", "-o", str(tmp_path))
    assert result.returncode == 0, result.stderr
    files = list(tmp_path.glob("*.json"))
    assert len(files) >= 30
    for path in files:
        assert "$ref" not in path.read_text(), path.name


def test_demo_on_px4_names_what_is_missing_and_starts_nothing(tmp_path: Path) -> None:
    import os

    env = {k: v for k, v in os.environ.items() if k != "MDS_PX4_SITL"}
    env["MDS_STATE_DIR"] = str(tmp_path / "s")

    def demo(*args: str) -> subprocess.CompletedProcess[str]:
        return subprocess.run([sys.executable, "-m", "shared.cli", "demo", *args], cwd=ROOT, env=env,
                              capture_output=True, text=True, timeout=60)

    absent = demo("--px4")
    assert absent.returncode != 0 and "--px4: MDS_PX4_SITL is not set" in absent.stderr
    wrong = demo("--px4", str(tmp_path / "no-run-px4"))
    assert wrong.returncode != 0 and f"no PX4 SITL launcher at {tmp_path / 'no-run-px4'}" in wrong.stderr
    assert not (tmp_path / "s" / "logs").exists()  # nothing was brought up


def test_export_follows_the_battery_split_and_removes_what_it_no_longer_describes(tmp_path: Path) -> None:
    """Issue 15: `mds export` translates a calculation folder exactly as `mds calc` did (one mission per
    battery flight, the predicted holds, the predicted track in GeoJSON/KML), and a later calculation or
    export leaves no file of an earlier split behind."""
    out = tmp_path / "tower"
    result = mds("calc", "examples/hv_tower.yaml", "-o", str(out), "-q", "--reserve", "0.6")
    assert result.returncode == 0, result.stderr
    assert "2 battery flight(s)" in result.stdout
    calc_files = {p.name: p.read_bytes() for p in out.glob("mission.*")}
    assert {"mission.flight1.plan", "mission.flight2.plan"} <= set(calc_files)
    again = tmp_path / "again"
    result = mds("export", str(out), "--mission", "examples/hv_tower.yaml", "-o", str(again))
    assert result.returncode == 0, result.stderr
    exported = {p.name: p.read_bytes() for p in again.glob("mission.*")}
    assert set(exported) == set(calc_files)
    missions = [n for n in calc_files if n.endswith((".plan", ".waypoints"))]
    assert all(exported[n] == calc_files[n] for n in missions)  # item for item, holds included
    # the GeoJSON draws the same predicted track (from trajectory.csv, to its 8 decimals)
    kinds = [[(f["properties"].get("kind"), f["geometry"]["type"])
              for f in json.loads(files["mission.geojson"])["features"]] for files in (exported, calc_files)]
    assert kinds[0] == kinds[1] and ("predicted_trajectory", "LineString") in kinds[0]
    # a capacity of 100 items splits each battery flight again, as `mds calc --max-items 100` does
    result = mds("export", str(out), "--mission", "examples/hv_tower.yaml", "--max-items", "100",
                 "-o", str(again))
    assert result.returncode == 0, result.stderr
    small = tmp_path / "small"
    result = mds("calc", "examples/hv_tower.yaml", "-o", str(small), "-q", "--reserve", "0.6",
                 "--max-items", "100")
    assert result.returncode == 0, result.stderr
    split = sorted(p.name for p in small.glob("mission.flight*.plan"))
    assert len(split) > 2 and sorted(p.name for p in again.glob("mission.flight*.plan")) == split
    assert all((again / n).read_bytes() == (small / n).read_bytes() for n in split)
    assert not (again / "mission.plan").exists()
    # one flight (the default reserve) into the same folder: the two-battery files are gone
    result = mds("calc", "examples/hv_tower.yaml", "-o", str(out), "-q")
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in out.glob("mission.*")) == ["mission.geojson", "mission.kml", "mission.plan",
                                                              "mission.waypoints"]


def test_a_reserve_that_leaves_no_battery_flight_possible_is_refused_by_name(tmp_path: Path) -> None:
    """With 95 % kept in reserve no battery reaches the tower's first waypoint and comes back: the error
    says so (it named the MAVLink split's segments before), and nothing is written."""
    out = tmp_path / "out"
    result = mds("calc", "examples/hv_tower.yaml", "-o", str(out), "-q", "--reserve", "0.95")
    assert result.returncode == 2
    assert "reserve_fraction: a battery keeps" in result.stderr and "waypoint 1" in result.stderr
    assert not out.exists()


def test_the_processes_mds_starts_explain_their_own_options() -> None:
    """`mds sim --help` and `mds router --help` list the options the README documents for them (they used to
    show only `--id` and nothing), `mds run SERVICE --help` the service's own; `mds sim --id` still works."""
    expected = {
        ("sim",): ["--id", "--speed-factor", "--home", "--wind", "--gust-std", "--param", "--api-port"],
        ("router",): ["--listen", "--connect", "--users", "--acl", "--print-acl"],
        ("run", "measurement"): ["--vehicle", "--sensors", "--nav-timeout-s"],
        ("run", "drone_interface"): ["--instance"],
        ("run", "definition"): ["--instance"],
    }
    for command, options in expected.items():
        done = mds(*command, "--help")
        assert done.returncode == 0, done.stderr
        assert done.stdout.startswith(f"usage: mds {' '.join(command)}"), done.stdout[:200]
        missing = [o for o in options if o not in done.stdout]
        assert not missing, f"mds {' '.join(command)} --help lacks {missing}:\n{done.stdout}"
    from services.sim_vehicle.service import build_parser, config_from_args

    assert config_from_args(build_parser(prog="mds sim").parse_args(["--id", "3"])).instance == 3
