"""A real PX4 v1.16 SITL autopilot as a vehicle: start ``run-px4`` as a subprocess, stop it by its PID.

PX4 is the ground truth for "PX4-like" (the predictor and the simulated vehicle are both models of it):
tests, benchmarks and ``mds`` commands fly it where it is installed. Where it is comes from the
environment, ``MDS_PX4_SITL`` (the path of ``run-px4``; ``.ci/run`` sets it when the team's build lies
beside the repository); :func:`px4_sitl_path` says why when it is absent, so a test can skip with that
reason.

Ports (PX4's own conventions, see the build's README): instance ``N`` sends its onboard (API) link to
UDP 127.0.0.1:14540+N from local port 14580+N, and its camera link (onboard mode, 4000 B/s, where PX4
sends its mission camera items) to 14030+N from 14280+N; system id N+1. PX4's clock runs ``speed`` times
faster than real time (lockstep), so everything is timed on the vehicle's clock (``time_boot_ms``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import tempfile
import time
from collections.abc import Mapping
from pathlib import Path
from types import TracebackType

from shared.errors import ProcessError

__all__ = ["ENV_VAR", "GUIDANCE_TOPICS", "Px4Sitl", "Px4SitlError", "api_port", "camera_port",
           "px4_sitl_path"]

ENV_VAR = "MDS_PX4_SITL"

GUIDANCE_TOPICS: dict[str, int] = {name: 0 for name in (
    "trajectory_setpoint", "vehicle_local_position", "vehicle_local_position_groundtruth",
    "vehicle_local_position_setpoint", "vehicle_attitude", "vehicle_attitude_setpoint",
    "vehicle_attitude_groundtruth", "vehicle_thrust_setpoint", "vehicle_rates_setpoint",
    "vehicle_angular_velocity", "actuator_motors", "hover_thrust_estimate", "position_setpoint_triplet",
    "mission_result", "vehicle_status", "vehicle_global_position", "home_position", "vehicle_land_detected",
    "navigator_mission_item", "vehicle_command", "vehicle_command_ack", "camera_capture")}
"""Every publication of what decides a mission's flight (for ``Px4Sitl(logged_topics=...)``): the
guidance chain from the navigator to the motors, PX4's estimate and SIH's truth."""


class Px4SitlError(ProcessError):
    """PX4 SITL is not installed where ``MDS_PX4_SITL`` says, or it did not start."""


def px4_sitl_path() -> tuple[Path | None, str]:
    """``(path of run-px4, "")`` when PX4 SITL is available, else ``(None, why not)``."""
    value = os.environ.get(ENV_VAR, "").strip()
    if not value:
        return None, f"{ENV_VAR} is not set (the path of PX4 SITL's run-px4; .ci/run sets it when it exists)"
    path = Path(value)
    if not path.is_file() or not os.access(path, os.X_OK):
        return None, f"{ENV_VAR}={value} is not an executable file"
    return path, ""


def api_port(instance: int) -> int:
    """The UDP port PX4 instance ``instance`` sends its onboard (API) link to."""
    return 14540 + instance


def camera_port(instance: int) -> int:
    """The UDP port PX4 instance ``instance`` sends its camera (payload) link to (``px4-rc.mavlink``)."""
    return 14030 + instance


class Px4Sitl:
    """One PX4 SITL process. A context manager; :meth:`stop` terminates it by PID and waits.

    Parameters
    ----------
    run_px4
        Path of the build's ``run-px4`` script.
    instance
        PX4 instance number (ports, system id ``instance + 1``, lock files).
    home_deg_m
        ``(latitude_deg, longitude_deg, altitude_amsl_m)`` where the vehicle boots.
    speed
        Lockstep speed factor (1 to 10 work on 2 cores).
    params
        Parameters set at boot, ``{"MPC_XY_CRUISE": 4.0}``.
    workdir
        Where PX4 keeps its parameters, mission store and logs (``workdir/log/*/*.ulg``); a fresh
        temporary folder, removed on stop, when None.
    logged_topics
        ``{"trajectory_setpoint": 0, ...}``: log exactly these uORB topics at these intervals (ms, 0: every
        publication) instead of PX4's default set, which logs the guidance topics at 5 Hz in SITL. PX4's
        logger reads them from ``etc/logging/logger_topics.txt`` under its working folder; ``run-px4``
        links ``etc`` to the build's, so the working folder gets its own ``etc`` (links to the build's
        start-up files beside that one file).
    """

    def __init__(self, run_px4: Path, *, instance: int = 0,
                 home_deg_m: tuple[float, float, float] = (40.453, -3.727, 655.0), speed: float = 1.0,
                 params: dict[str, float] | None = None, workdir: Path | None = None,
                 logged_topics: Mapping[str, int] | None = None) -> None:
        if not 1.0 <= speed <= 10.0:
            raise Px4SitlError(f"PX4 SITL speed factor {speed:g} is outside 1..10")
        self.run_px4 = run_px4
        self.instance = instance
        self.home_deg_m = home_deg_m
        self.speed = speed
        self.params = dict(params or {})
        self.logged_topics = dict(logged_topics or {})
        for topic, interval in self.logged_topics.items():
            if not topic.replace("_", "").isalnum() or not isinstance(interval, int) or interval < 0:
                raise Px4SitlError(
                    f"logged topic {topic!r}: a uORB topic name and an interval in whole ms >= 0")
        self._own_workdir = workdir is None
        self.workdir = Path(tempfile.mkdtemp(prefix="mds-px4-")) if workdir is None else workdir
        self._process: subprocess.Popen[bytes] | None = None
        self._console = self.workdir / "console.log"

    @property
    def api_port(self) -> int:
        return api_port(self.instance)

    @property
    def camera_port(self) -> int:
        return camera_port(self.instance)

    @property
    def system_id(self) -> int:
        return self.instance + 1

    @property
    def pid(self) -> int | None:
        return None if self._process is None else self._process.pid

    def start(self) -> Px4Sitl:
        lat, lon, alt = self.home_deg_m
        argv = [str(self.run_px4), "--instance", str(self.instance), "--home", f"{lat!r},{lon!r},{alt!r}",
                "--speed", f"{self.speed:g}", "--workdir", str(self.workdir)]
        for name, value in self.params.items():
            argv += ["--param", f"{name}={value:g}"]
        self.workdir.mkdir(parents=True, exist_ok=True)
        if self.logged_topics:
            self._write_logged_topics()
        with self._console.open("wb") as console:
            self._process = subprocess.Popen(argv, stdout=console, stderr=subprocess.STDOUT,
                                             stdin=subprocess.DEVNULL, start_new_session=True)
        time.sleep(0.2)
        if self._process.poll() is not None:
            raise Px4SitlError(f"PX4 SITL exited at once (code {self._process.returncode}): "
                               f"{self.console_tail()}")
        return self

    def _write_logged_topics(self) -> None:
        build_etc = Path(self.run_px4).resolve().parent / "etc"
        etc = self.workdir / "etc"
        if etc.is_symlink():
            etc.unlink()
        (etc / "logging").mkdir(parents=True, exist_ok=True)
        for entry in build_etc.iterdir():
            link = etc / entry.name
            if entry.name != "logging" and not link.exists():
                link.symlink_to(entry)
        lines = [f"{topic} {interval}" for topic, interval in self.logged_topics.items()]
        (etc / "logging" / "logger_topics.txt").write_text("\n".join(lines) + "\n")

    def console_tail(self, lines: int = 15) -> str:
        """The last lines PX4 printed (its console goes to ``workdir/console.log``)."""
        try:
            text = self._console.read_text(errors="replace")
        except OSError:
            return ""
        return " | ".join(text.strip().splitlines()[-lines:])

    def alive(self) -> bool:
        return self._process is not None and self._process.poll() is None

    def ulogs(self) -> list[Path]:
        """PX4's flight logs of this run, oldest first."""
        return sorted((self.workdir / "log").glob("*/*.ulg"), key=lambda p: p.stat().st_mtime)

    def stop(self, timeout_s: float = 10.0) -> None:
        """SIGTERM to PX4's process group, SIGKILL after ``timeout_s``; the temporary workdir is removed
        unless logs are still wanted (call :meth:`ulogs` before, or pass a ``workdir``)."""
        process, self._process = self._process, None
        if process is not None and process.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGTERM)
            try:
                process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                os.killpg(process.pid, signal.SIGKILL)
                process.wait(5.0)

    def cleanup(self) -> None:
        self.stop()
        if self._own_workdir:
            shutil.rmtree(self.workdir, ignore_errors=True)

    def __enter__(self) -> Px4Sitl:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.cleanup()
