"""The whole chain as real processes: `mds demo` flies the tower mission on the simulated vehicle at 20x.

Checks what an operations team would: the mission reached END through the REST lifecycle, the flight
was recorded completely with no gap in the telemetry sequence, and the flown trajectory matches the
prediction (no wind) within the targets for a model of PX4 (issue 13: duration within 3 %, position RMS
within 1.5 m; measured +0.48 % and 1.12 m in bench/prediction.py). Fidelity itself is measured against
PX4: the predictor and the sim are each held to PX4 v1.16 SITL's own flights (tests/data/px4).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from services.drone_interface.recording import read_messages, summarize
from shared.messages import VehiclePosition

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]


def test_demo_flies_records_and_matches_the_prediction(
    mds_env: dict[str, str], tmp_path: Path, free_port: int
) -> None:
    env = dict(mds_env, MDS_DEFINITION__PORT=str(free_port))
    out = tmp_path / "demo"
    result = subprocess.run(
        [sys.executable, "-m", "shared.cli", "demo", "--mission", str(ROOT / "examples" / "hv_tower.yaml"),
         "--speed-factor", "20", "--timeout", "300", "-o", str(out)],
        env=env, capture_output=True, text=True, timeout=600,
    )
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-4000:]
    assert "mission m-" in result.stdout and ": END" in result.stdout

    recordings = list((Path(env["MDS_STATE_DIR"]) / "recordings").glob("*.mcap"))
    assert len(recordings) == 1, recordings
    info = summarize(recordings[0])
    assert info.complete
    channels = {c.topic: c for c in info.channels}
    position = channels["/bus/mds/vehicles/1/telemetry/position"]
    assert position.messages > 1000 and position.sequence_gaps == 0
    assert channels["/bus/mds/vehicles/1/state"].sequence_gaps == 0
    assert channels["/vehicles/1/location"].messages == position.messages
    assert any(t.startswith("/mavlink/") and t.endswith("/rx") for t in channels)
    seqs = [VehiclePosition.model_validate_json(m.data).seq for m in read_messages(recordings[0])
            if m.topic == position.topic]
    assert seqs == list(range(seqs[0], seqs[0] + len(seqs)))

    # predicted with the vehicle's own parameters, which the drone interface read from it over MAVLink
    guidance = json.loads((out / "prediction" / "guidance.json").read_text())
    assert guidance["source"] == "vehicle 1's parameters", guidance["source"]
    assert "autopilot parameters: vehicle 1's parameters" in result.stdout
    report = json.loads((out / "evaluation" / "evaluation.json").read_text())
    print(json.dumps({k: report[k] for k in ("duration", "alignment", "measurements")}, indent=1))
    print("position RMS", report["position"]["rms_3d_m"])
    assert abs(report["duration"]["error_percent"]) < 3.0
    # the simulated vehicle and the predictor are both models of PX4, each held to PX4's own flights by
    # the golden-trace tests (tests/data/px4): here only issue 13's targets for a model of PX4 apply
    assert report["position"]["rms_3d_m"] < 1.5
    # every planned capture is reported by the vehicle's camera; MAVLink rides UDP, so a loaded machine may
    # lose a CAMERA_IMAGE_CAPTURED datagram or two (the link's socket buffer is 8 MiB to make that rare)
    measurements = report["measurements"]
    assert measurements["camera_captures_failed"] == 0
    assert measurements["camera_captures"] >= 0.98 * measurements["planned_captures"], measurements
    assert os.path.getsize(recordings[0]) > 10_000


def test_a_demo_whose_output_is_cut_off_still_brings_mds_down(
    mds_env: dict[str, str], tmp_path: Path, free_port: int
) -> None:
    """`mds demo | head`: the pipe closes under the demo, whose next print fails; it must still stop every
    process it started (it once left the router, the services and the simulated vehicle running, holding
    their ports, which then failed the next demo's upload)."""
    from shared.supervisor import StatePaths, running_pid

    env = dict(mds_env, MDS_DEFINITION__PORT=str(free_port))
    proc = subprocess.Popen(
        [sys.executable, "-m", "shared.cli", "demo", "--mission", str(ROOT / "examples" / "hv_tower.yaml"),
         "--speed-factor", "20", "--timeout", "300", "-o", str(tmp_path / "demo")],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )
    try:
        assert proc.stdout is not None
        for line in proc.stdout:  # as far as `head` would read: MDS is up
            if line.startswith("MDS is up"):
                break
        proc.stdout.close()
        proc.wait(timeout=180)
    finally:
        if proc.poll() is None:
            proc.kill()
    paths = StatePaths(Path(env["MDS_STATE_DIR"]))
    assert running_pid(paths) is None, "the supervisor (and what it supervises) outlived the demo"
    done = subprocess.run([sys.executable, "-m", "shared.cli", "status"], env=env, capture_output=True,
                          text=True, timeout=60)
    assert done.returncode != 0 and "cannot reach the MDS bus" in done.stderr, done.stdout + done.stderr
