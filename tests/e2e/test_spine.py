"""The spine end to end: `mds up`, a request through all six, SIGKILL and restart, `mds down`."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from shared.bus import keys
from shared.bus.zenoh_bus import open_bus
from shared.config import load_settings
from shared.errors import RemoteError
from shared.messages import ServiceInfo, ServiceInfoRequest, TraceReply, TraceRequest

pytestmark = pytest.mark.slow


def mds(env: dict[str, str], *args: str, timeout_s: float = 90) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "shared.cli", *args],
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout_s,
    )


def alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def wait_until(predicate, timeout_s: float, what: str, last=lambda: None) -> float:
    """Poll ``predicate`` until true; return the seconds it took or fail saying what was last seen."""
    started = time.monotonic()
    while time.monotonic() - started < timeout_s:
        if predicate():
            return time.monotonic() - started
        time.sleep(0.05)
    raise AssertionError(f"{what} within {timeout_s} s (last seen: {last()})")


def test_up_trace_restart_down(mds_env: dict[str, str], monkeypatch: pytest.MonkeyPatch) -> None:
    for name, value in mds_env.items():
        if name.startswith("MDS_"):
            monkeypatch.setenv(name, value)
    settings = load_settings()
    state_file = settings.state_dir / "state.json"

    up = mds(mds_env, "up")
    assert up.returncode == 0, up.stdout + up.stderr
    every_pid: set[int] = set()
    try:
        state = json.loads(state_file.read_text())
        every_pid |= {state["supervisor_pid"], state["router"]["pid"]}
        every_pid |= {p["pid"] for p in state["processes"].values()}

        status = mds(mds_env, "status", "--json")
        assert status.returncode == 0, status.stderr
        live = {(s["service"], s["instance"]) for s in json.loads(status.stdout)["services"]}
        assert {s for s, _ in live} >= set(keys.SERVICES), live

        again = mds(mds_env, "up")
        assert again.returncode == 1 and "already running" in again.stderr

        trace = mds(mds_env, "trace", "--json")
        assert trace.returncode == 0, trace.stderr
        hops = json.loads(trace.stdout)["hops"]
        assert [h["service"] for h in hops] == list(keys.SERVICES)
        assert len({h["pid"] for h in hops}) == 6, "each service is its own process"

        with open_bus(settings.bus) as bus:
            # A malformed request is refused by the real service, which stays up and keeps serving.
            with pytest.raises(RemoteError, match=r"invalid mds\.TraceRequest/1"):
                bus.request(keys.service_trace("calculation", "main"), ServiceInfoRequest(), TraceReply)
            info = bus.request(keys.service_info("calculation", "main"), ServiceInfoRequest(), ServiceInfo)
            assert info.bus.invalid == 1

            old_pid = state["processes"]["calculation"]["pid"]
            assert info.pid == old_pid
            os.kill(old_pid, signal.SIGKILL)

            def restarted() -> bool:
                try:
                    now = bus.request(
                        keys.service_info("calculation", "main"),
                        ServiceInfoRequest(),
                        ServiceInfo,
                        timeout_s=0.5,
                    )
                except Exception:
                    return False
                every_pid.add(now.pid)
                return now.pid != old_pid

            # a busy machine is slow
            took = wait_until(restarted, 30.0, "calculation restarted by the supervisor")
            print(f"calculation back after {took:.2f} s")
            reply = bus.request(
                keys.service_trace("definition"),
                TraceRequest(trace_id="after", route=list(keys.SERVICES)),
                TraceReply,
                timeout_s=12,
            )
            assert [h.service for h in reply.hops] == list(keys.SERVICES)

        log = (settings.state_dir / "logs" / "supervisor.log").read_text()
        restarts = [json.loads(line) for line in log.splitlines() if '"restarted"' in line]
        assert [r["proc"] for r in restarts] == ["calculation"]
        assert json.loads(state_file.read_text())["processes"]["calculation"]["restarts"] == 1
    finally:
        down = mds(mds_env, "down")
    assert down.returncode == 0, down.stderr
    assert "MDS is down" in down.stdout
    wait_until(
        lambda: not any(alive(p) for p in every_pid),
        5,
        "no MDS process left",
        last=lambda: sorted(p for p in every_pid if alive(p)),
    )
    assert not state_file.exists()
    assert mds(mds_env, "status").returncode == 1


def test_down_when_nothing_runs(mds_env: dict[str, str]) -> None:
    result = mds(mds_env, "down")
    assert result.returncode == 0 and "not running" in result.stdout


def test_service_process_stops_cleanly_on_sigterm(mds_env: dict[str, str]) -> None:
    """A service started alone waits for its router, and exits 0 on SIGTERM (its zenoh session closed)."""
    router = subprocess.Popen(
        [sys.executable, "-m", "shared.bus.router"],
        env=mds_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    service = subprocess.Popen(
        [sys.executable, "-m", "services.measurement"],
        env=mds_env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.monotonic() + 20
        status = None
        while time.monotonic() < deadline:
            status = mds(mds_env, "status", "--json", timeout_s=20)
            if status.returncode == 0 and any(
                s["service"] == "measurement" for s in json.loads(status.stdout)["services"]
            ):
                break
            time.sleep(0.2)
        else:
            raise AssertionError(f"measurement never showed in `mds status` within 20 s (last: {status})")
        service.send_signal(signal.SIGTERM)
        assert service.wait(10) == 0, service.stderr.read() if service.stderr else ""
        logs = service.stderr.read() if service.stderr else ""
        assert '"msg": "service stopped"' in logs
    finally:
        for proc in (service, router):
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                proc.wait(10)
