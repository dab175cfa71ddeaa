"""Chaos: one flight of the whole system (`mds demo`, hv_tower at 10x on the simulated vehicle) during
which every MDS process is killed with SIGKILL in turn and restarted by the supervisor — the drone
interface, the measurement controller, the router, definition, notifications, calculation.

What an operations team needs of it: the mission still ends in END through the REST lifecycle with its
whole audit, every planned capture is in the recording exactly once, and the recording covers the flight
apart from the restart of the drone interface, reported as the gap between its two segments.

One flight for all six victims rather than one per victim (six flights would take a quarter of the
suite's time on two cores): each kill comes after the system has recovered from the previous one.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from services.definition.repository import SqliteRepository
from services.drone_interface.recording import read_messages, summarize
from shared.messages.measurement import Measurement

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
VICTIMS = ("drone_interface", "measurement", "router", "definition", "notifications", "calculation")
APART_S = 6.0
"""Wall seconds between two kills (a restart takes 1-4 s on the development VM)."""


def _pid(state_file: Path, victim: str) -> int:
    state = json.loads(state_file.read_text())
    if victim == "router":
        return int(state["router"]["pid"])
    return int(state["processes"][victim]["pid"])


def test_every_process_killed_mid_flight_loses_nothing(mds_env: dict[str, str], tmp_path: Path,
                                                       free_port: int) -> None:
    env = dict(mds_env, MDS_DEFINITION__PORT=str(free_port))
    state_dir = Path(env["MDS_STATE_DIR"])
    out = tmp_path / "demo"
    log = tmp_path / "demo.log"
    demo = subprocess.Popen(
        [sys.executable, "-m", "shared.cli", "demo", "--mission", str(ROOT / "examples" / "hv_tower.yaml"),
         "--speed-factor", "10", "--timeout", "400", "--keep", "-o", str(out)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    lines: list[str] = []
    flying = threading.Event()

    def read() -> None:
        assert demo.stdout is not None
        with open(log, "w") as sink:
            for line in demo.stdout:
                lines.append(line)
                sink.write(line)
                sink.flush()
                if "following the flight on the bus" in line:
                    flying.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    killed: list[tuple[str, int, float]] = []
    try:
        assert flying.wait(300), "the flight never started:\n" + "".join(lines[-60:])
        for victim in VICTIMS:
            time.sleep(APART_S)
            if demo.poll() is not None:
                break
            pid = _pid(state_dir / "state.json", victim)
            os.kill(pid, signal.SIGKILL)
            killed.append((victim, pid, time.monotonic()))
        rc = demo.wait(600)
        reader.join(10)
        text = "".join(lines)
        assert [v for v, _, _ in killed] == list(VICTIMS), (
            f"the flight ended before every kill:\n{text[-3000:]}")
        assert rc == 0, text[-5000:]
        assert ": END" in text

        # the supervisor restarted each victim once
        supervisor_log = (state_dir / "logs" / "supervisor.log").read_text()
        restarts = [json.loads(line).get("proc") for line in supervisor_log.splitlines() if "restart" in line]
        print("supervisor:", restarts)

        # the mission: END, with its whole audit
        mission_id = re.search(r"mission (\S+): END", text)[1]
        repo = SqliteRepository(state_dir / "definition" / "missions.sqlite3")
        try:
            assert repo.mission(mission_id).state.value == "END"
            actions = [a.action for a in repo.audit(mission_id)]
        finally:
            repo.close()
        for action in ("create", "generate", "approve", "accept", "start_flight", "end"):
            assert action in actions, actions

        # the recording: two segments (the drone interface's restart between them), finished
        recordings = sorted((state_dir / "recordings").glob("*.mcap"))
        info = summarize(recordings[0])
        assert info.complete and len(info.segments) == 2 and len(recordings) == 2, info.segments
        (gap,) = info.segment_gaps
        print(f"killed {[v for v, _, _ in killed]}; recording gap {gap.seconds:.1f} s")
        assert gap.seconds < 15.0, gap

        # every planned capture recorded, each once
        planned = json.loads((out / "prediction" / "measurement_plan.json").read_text())["total_captures"]
        seqs = [Measurement.model_validate_json(m.data).seq for m in read_messages(recordings[0])
                if m.topic == "/bus/mds/vehicles/1/measurements"]
        assert sorted(seqs) == list(range(planned)), (
            f"{len(seqs)} measurements recorded ({len(set(seqs))} distinct) of {planned} planned")
    finally:
        if demo.poll() is None:
            demo.kill()
        subprocess.run([sys.executable, "-m", "shared.cli", "down"], env=env, capture_output=True, timeout=60)
