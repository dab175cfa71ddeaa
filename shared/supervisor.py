"""The process supervisor behind ``mds up`` / ``mds down``.

It starts the zenoh router, then every service of the layout (``deploy/processes.toml``) as a
separate OS process, waits until each one's liveliness token is on the bus, then watches them: a
process that exits is restarted after an exponential backoff, and the restart is logged. SIGTERM or
SIGINT stops the services (SIGTERM, then SIGKILL after a grace), then the router, and removes the state.

States of one supervised process::

    starting --(token seen)--> running --(exit)--> backoff --(delay over)--> starting
        any --(supervisor stopping)--> stopped

Run-time state lives in ``<state_dir>``: ``supervisor.pid``, ``state.json`` (pids, restarts, ready
flag, written atomically) and ``logs/<process>.log`` (each process's stdout and stderr).

With ``bus.acl`` (the default) every run draws fresh passwords (:mod:`shared.bus.auth`): the router gets
the dictionary ``run/zenoh-users.txt`` and enforces ``deploy/zenoh-acl.json5`` rendered for those users
(:mod:`shared.bus.acl`); each service process gets its own identity in its environment
(``MDS_BUS__USER``/``MDS_BUS__PASSWORD``): ``mds-<service>``, or ``mds-<service>-<vehicle>`` for a process of
``scope = "vehicle"``, issued for every vehicle of the layout, of ``[drone_interface] vehicles`` and of
``[supervisor] extra_vehicles``; the tools (``mds status``, ``mds trace``, the supervisor itself) read theirs
from ``run/tools.credentials``; and every identity also has a file ``run/identities/<user>.credentials``
for a process started by hand beside ``mds up`` (``mds sim --id 2``, ``mds run calculation``). All of them
are mode 0600 and removed when the supervisor stops.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import tomllib
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, SecretStr, ValidationError

from shared.bus import auth, keys
from shared.config import TOOLS_CREDENTIALS, MdsSettings, load_settings
from shared.errors import ConfigError, DeadlineError, MdsError, ProcessError
from shared.files import write_files_atomically
from shared.logs import setup_logging
from shared.paths import deploy_dir

__all__ = [
    "Layout",
    "ProcessSpec",
    "Supervisor",
    "ToolsSpec",
    "bus_user",
    "enabled_services",
    "load_layout",
    "main",
    "read_state",
    "running_pid",
    "state_paths",
    "stop_supervisor",
]

_log = logging.getLogger("mds.supervisor")


class ProcessSpec(BaseModel):
    """One supervised service process."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1)
    service: str
    scope: Literal["service", "vehicle"] = "service"
    """``vehicle``: the process belongs to the vehicle named by its instance, and with bus access control
    its identity (``mds-<service>-<instance>``) may use only that vehicle's keys."""
    instance: str = "main"
    module: str
    args: list[str] = Field(default_factory=list)
    serves: list[str] = Field(default_factory=list)
    publishes: list[str] = Field(default_factory=list)
    subscribes: list[str] = Field(default_factory=list)
    requests: list[str] = Field(default_factory=list)

    @property
    def token(self) -> str:
        return keys.service_token(self.service, self.instance).expr

    @property
    def bus_user(self) -> str:
        """The bus identity of this process."""
        return auth.username(self.service, self.instance if self.scope == "vehicle" else None)


class RouterSpec(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    module: str = "shared.bus.router"


class ToolsSpec(BaseModel):
    """What the tools' identity (``mds-tools``) asks and watches; they also query liveliness."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    requests: list[str] = Field(default_factory=list)
    subscribes: list[str] = Field(default_factory=list)


class Layout(BaseModel):
    """The process layout: a router, the services and what the tools may do."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    router: RouterSpec = Field(default_factory=RouterSpec)
    tools: ToolsSpec = Field(default_factory=ToolsSpec)
    service: list[ProcessSpec] = Field(min_length=1)

    def scope_of(self, service: str) -> str:
        """``vehicle`` if the layout runs ``service`` per vehicle, else ``service``."""
        scoped = any(p.scope == "vehicle" for p in self.service if p.service == service)
        return "vehicle" if scoped else "service"

    def bus_users(self, vehicle_ids: Iterable[str] = ()) -> list[str]:
        """Every bus identity of a run: the tools, each service, and each vehicle-scoped service once per
        vehicle (its instances in the layout, then ``vehicle_ids``), in that order, without repeats."""
        users = [auth.username(auth.TOOLS)]
        vehicles = [*(p.instance for p in self.service if p.scope == "vehicle"), *vehicle_ids]
        for spec in self.service:
            if spec.scope == "service":
                users.append(spec.bus_user)
                continue
            for vehicle in vehicles:
                try:
                    users.append(auth.username(spec.service, vehicle))
                except ValueError as exc:
                    raise ConfigError(f"cannot issue a bus identity for vehicle {vehicle!r}: {exc}") from None
        return list(dict.fromkeys(users))


def load_layout(path: Path | None = None) -> Layout:
    """Read and validate a layout file (default: the packaged ``deploy/processes.toml``)."""
    path = path or deploy_dir() / "processes.toml"
    try:
        layout = Layout.model_validate(tomllib.loads(path.read_text()))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"cannot read process layout {path}: {exc}") from None
    except ValidationError as exc:
        raise ConfigError(
            f"invalid process layout {path}: {exc.errors()[0]['loc']}: {exc.errors()[0]['msg']}"
        ) from None
    names = [p.name for p in layout.service]
    if len(set(names)) != len(names):
        raise ConfigError(f"process names repeat in {path}: {names}")
    for spec in layout.service:
        if spec.scope != layout.scope_of(spec.service):
            raise ConfigError(f"{path}: every process of service {spec.service} needs the same scope")
        if spec.scope == "vehicle":
            try:
                keys.validate_id(spec.instance, "vehicle id")
            except ValueError as exc:
                raise ConfigError(f"{path}: process {spec.name}: {exc}") from None
    return layout


def enabled_services(layout: Layout, disabled: Sequence[str]) -> list[ProcessSpec]:
    """The layout's processes but those ``disabled`` (``[supervisor] disabled``); :class:`ConfigError`
    naming a disabled process the layout does not have."""
    names = [spec.name for spec in layout.service]
    unknown = [name for name in disabled if name not in names]
    if unknown:
        raise ConfigError(f"supervisor.disabled: no process {', '.join(map(repr, unknown))} in the layout "
                          f"(its processes: {', '.join(names)})")
    return [spec for spec in layout.service if spec.name not in disabled]


def bus_user(layout: Layout, service: str, instance: str) -> str:
    """The bus identity of a process of ``service`` with ``instance``, scoped as the layout runs it."""
    return auth.username(service, instance if layout.scope_of(service) == "vehicle" else None)


@dataclass(frozen=True)
class StatePaths:
    root: Path

    @property
    def pid(self) -> Path:
        return self.root / "supervisor.pid"

    @property
    def state(self) -> Path:
        return self.root / "state.json"

    @property
    def logs(self) -> Path:
        return self.root / "logs"

    @property
    def users(self) -> Path:
        """The router's user dictionary of this run (mode 0600)."""
        return self.root / "run" / "zenoh-users.txt"

    @property
    def tools_credentials(self) -> Path:
        """The tools' identity of this run (mode 0600), unless ``bus.credentials_file`` names another file."""
        return self.root / TOOLS_CREDENTIALS


def state_paths(settings: MdsSettings) -> StatePaths:
    return StatePaths(settings.state_dir)


def read_state(settings: MdsSettings) -> dict[str, Any] | None:
    """The supervisor's published state, or None when no supervisor runs."""
    try:
        state: dict[str, Any] = json.loads(state_paths(settings).state.read_text())
        return state
    except (OSError, ValueError):
        return None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    # A zombie (exited, not yet reaped) still answers kill(0); it is not running.
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return True


def running_pid(paths: StatePaths) -> int | None:
    """The pid of the supervisor recorded in ``paths``, if that process is alive; else None."""
    try:
        pid = int(paths.pid.read_text().strip() or 0)
    except (OSError, ValueError):
        return None
    return pid if pid and _alive(pid) else None


def _router_tcp(endpoint: str) -> tuple[str, int] | None:
    proto, _, address = endpoint.partition("/")
    if proto != "tcp":
        return None
    host, _, port = address.rpartition(":")
    return host.strip("[]"), int(port)


@dataclass
class _Child:
    name: str
    argv: list[str]
    token: str | None
    log_path: Path
    env: dict[str, str] | None = None
    popen: subprocess.Popen[bytes] | None = None
    started_at: float = 0.0
    restarts: int = 0
    backoff_s: float = 0.0
    restart_at: float | None = None
    exit_codes: list[int] = field(default_factory=list)

    @property
    def pid(self) -> int | None:
        return self.popen.pid if self.popen is not None else None


class Supervisor:
    """Start, watch and stop the MDS processes of one layout."""

    def __init__(self, settings: MdsSettings, layout: Layout) -> None:
        self.settings = settings
        self.layout = layout
        self.paths = state_paths(settings)
        self._stop = threading.Event()
        self._ready = False
        python = sys.executable
        self.router = _Child(
            "router", [python, "-m", layout.router.module], None, self.paths.logs / "router.log"
        )
        started = enabled_services(layout, settings.supervisor.disabled)
        self.children = [
            _Child(
                spec.name,
                [python, "-m", spec.module, *spec.args],
                spec.token,
                self.paths.logs / f"{spec.name}.log",
            )
            for spec in started
        ]
        self._specs = {child.name: spec for child, spec in zip(self.children, started, strict=True)}
        self._bus_settings = settings.bus
        self._secrets: list[Path] = []
        self._users: list[str] = []
        self._bus: Any = None

    # -- lifecycle ---------------------------------------------------------------------------------
    def request_stop(self) -> None:
        self._stop.set()

    def run(self) -> int:
        """Bring everything up, supervise until asked to stop, bring everything down. Return exit code."""
        self._claim_pid_file()
        try:
            _remove_secrets(self.settings)  # a run killed hard leaves its credentials behind
            if self.settings.bus.acl:
                self._issue_identities()
            self._start_all()
            self._ready = True
            self._write_state()
            _log.info("all processes live", extra={"processes": {c.name: c.pid for c in self.children}})
            self._watch()
            return 0
        except MdsError as exc:
            _log.error("%s", exc)
            return 1
        finally:
            self._stop_all()
            for path in (*self._secrets, self.paths.state, self.paths.pid):
                path.unlink(missing_ok=True)
            _remove_secrets(self.settings)
            _log.info("supervisor stopped")

    def _claim_pid_file(self) -> None:
        self.paths.logs.mkdir(parents=True, exist_ok=True)
        try:
            fd = os.open(self.paths.pid, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            other = running_pid(self.paths)
            if other is not None:
                raise ProcessError(
                    f"MDS is already running (supervisor pid {other}); `mds down` stops it"
                ) from None
            self.paths.pid.unlink(missing_ok=True)
            fd = os.open(self.paths.pid, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        with os.fdopen(fd, "w") as out:
            out.write(f"{os.getpid()}\n")

    def _issue_identities(self) -> None:
        """New passwords for this run: the router's dictionary, each child's environment, the tools' file and
        one credentials file per identity for processes started by hand."""
        vehicles = [*self.settings.drone_interface.vehicles, *self.settings.supervisor.extra_vehicles]
        passwords = auth.generate_passwords(self.layout.bus_users(vehicles))
        tools_user = auth.username(auth.TOOLS)
        tools_file = self.settings.bus.credentials_file or self.paths.tools_credentials
        self._secrets = [self.paths.users, tools_file]
        auth.write_private(self.paths.users, auth.dictionary_text(passwords))
        auth.write_private(tools_file, f"{tools_user}:{passwords[tools_user]}\n")
        for user, password in passwords.items():
            if user != tools_user:
                own = auth.identity_file(self.settings.state_dir, user)
                self._secrets.append(auth.write_private(own, f"{user}:{password}\n"))
        self.router.argv = [*self.router.argv, "--users", str(self.paths.users)]
        inherited = {
            k: v
            for k, v in os.environ.items()
            if k not in ("MDS_BUS__USER", "MDS_BUS__PASSWORD", "MDS_BUS__CREDENTIALS_FILE")
        }
        self.router.env = inherited
        for child in self.children:
            user = self._specs[child.name].bus_user
            child.env = {**inherited, "MDS_BUS__USER": user, "MDS_BUS__PASSWORD": passwords[user]}
        self._bus_settings = self.settings.bus.model_copy(
            update={"user": tools_user, "password": SecretStr(passwords[tools_user])}
        )
        self._users = list(passwords)
        _log.info("bus access control on", extra={"users": self._users})

    def _start_all(self) -> None:
        deadline = time.monotonic() + self.settings.supervisor.start_timeout_s
        self._spawn(self.router)
        self._wait_router(deadline)
        from shared.bus.zenoh_bus import open_bus  # after the router is up; this process never forks after

        self._bus = open_bus(self._bus_settings, wait_s=max(1.0, deadline - time.monotonic()))
        for child in self.children:
            self._spawn(child)
        missing: list[str] = []
        while time.monotonic() < deadline and not self._stop.is_set():
            for child in self.children:
                self._reap_and_schedule(child)
            live = set(self._bus.alive(keys.service_token(), timeout_s=0.5))
            missing = [c.name for c in self.children if c.token not in live]
            if not missing:
                return
            time.sleep(0.1)
        if self._stop.is_set():
            raise ProcessError("stopped while starting")
        raise DeadlineError(
            "not every service announced itself on the bus",
            self.settings.supervisor.start_timeout_s,
            f"missing {', '.join(missing)}; see their logs in {self.paths.logs}",
        )

    def _wait_router(self, deadline: float) -> None:
        endpoints = self.settings.bus.router_listen or self.settings.bus.router_endpoints
        address = next((a for a in map(_router_tcp, endpoints) if a is not None), None)
        while time.monotonic() < deadline:
            if self.router.popen is not None and self.router.popen.poll() is not None:
                raise ProcessError(
                    f"the router exited with code {self.router.popen.returncode}; see {self.router.log_path}"
                )
            if address is None:
                return  # not TCP: open_bus below retries until it connects
            host = "127.0.0.1" if address[0] in ("0.0.0.0", "::", "") else address[0]
            try:
                with socket.create_connection((host, address[1]), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.05)
        raise DeadlineError(
            f"the router did not accept connections on {endpoints}", self.settings.supervisor.start_timeout_s
        )

    def _spawn(self, child: _Child) -> None:
        child.log_path.parent.mkdir(parents=True, exist_ok=True)
        with open(child.log_path, "ab") as log:
            child.popen = subprocess.Popen(
                child.argv,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                close_fds=True,
                env=child.env,
            )
        child.started_at = time.monotonic()
        child.restart_at = None
        _log.info("started", extra={"proc": child.name, "child_pid": child.popen.pid, "argv": child.argv})

    def _reap_and_schedule(self, child: _Child) -> None:
        """Notice an exited process and schedule its restart with backoff; restart when due."""
        cfg = self.settings.supervisor
        now = time.monotonic()
        if child.popen is not None and child.restart_at is None:
            code = child.popen.poll()
            if code is None:
                return
            child.exit_codes.append(code)
            uptime = now - child.started_at
            if uptime >= cfg.backoff_reset_after_s or child.backoff_s == 0.0:
                child.backoff_s = cfg.backoff_initial_s  # first failure, or after a stable run
            else:
                child.backoff_s = min(cfg.backoff_max_s, child.backoff_s * 2)
            child.restart_at = now + child.backoff_s
            _log.warning(
                "process exited; restarting",
                extra={
                    "proc": child.name,
                    "code": code,
                    "uptime_s": round(uptime, 3),
                    "backoff_s": child.backoff_s,
                },
            )
        if child.restart_at is not None and now >= child.restart_at and not self._stop.is_set():
            child.restarts += 1
            self._spawn(child)
            _log.warning(
                "restarted", extra={"proc": child.name, "restarts": child.restarts, "child_pid": child.pid}
            )
            self._write_state()

    def _watch(self) -> None:
        while not self._stop.wait(0.05):
            for child in (self.router, *self.children):
                self._reap_and_schedule(child)

    def _stop_all(self) -> None:
        grace = self.settings.supervisor.stop_timeout_s
        if self._bus is not None:
            try:
                self._bus.close()
            except Exception:
                _log.exception("closing the supervisor's bus session failed")
        for group in (self.children, [self.router]):
            running = [c for c in group if c.popen is not None and c.popen.poll() is None]
            for child in running:
                child.popen.send_signal(signal.SIGTERM)  # type: ignore[union-attr]
            deadline = time.monotonic() + grace
            for child in running:
                try:
                    child.popen.wait(max(0.0, deadline - time.monotonic()))  # type: ignore[union-attr]
                except subprocess.TimeoutExpired:
                    _log.warning(
                        "did not stop in time; killing", extra={"proc": child.name, "grace_s": grace}
                    )
                    child.popen.kill()  # type: ignore[union-attr]
                    child.popen.wait()  # type: ignore[union-attr]
            for child in group:
                if child.popen is not None:
                    child.popen.poll()

    def _write_state(self) -> None:
        state = {
            "supervisor_pid": os.getpid(),
            "ready": self._ready,
            "bus_acl": bool(self._secrets),
            "bus_users": self._users,
            "router": {"pid": self.router.pid, "restarts": self.router.restarts},
            "processes": {
                c.name: {"pid": c.pid, "token": c.token, "restarts": c.restarts, "log": str(c.log_path)}
                for c in self.children
            },
        }
        write_files_atomically(self.paths.root, {self.paths.state.name: json.dumps(state, indent=2)})


def _remove_secrets(settings: MdsSettings) -> None:
    """Remove the credential files of a run: the router's dictionary, the tools' identity, the identities."""
    paths = state_paths(settings)
    for path in (paths.users, settings.bus.credentials_file or paths.tools_credentials):
        path.unlink(missing_ok=True)
    folder = auth.identities_dir(settings.state_dir)
    for path in folder.glob("*.credentials"):
        path.unlink(missing_ok=True)
    with contextlib.suppress(OSError):
        folder.rmdir()


def stop_supervisor(settings: MdsSettings, *, timeout_s: float | None = None) -> bool:
    """Stop a running supervisor and make sure none of its processes survive. False if none ran."""
    paths = state_paths(settings)
    state = read_state(settings) or {}
    pid = running_pid(paths)
    children = [p["pid"] for p in state.get("processes", {}).values() if p.get("pid")]
    if state.get("router", {}).get("pid"):
        children.append(state["router"]["pid"])
    if pid is None:
        for path in (paths.state, paths.pid):
            path.unlink(missing_ok=True)
        _remove_secrets(settings)
        survivors = [c for c in children if _alive(c)]
        for c in survivors:
            os.kill(c, signal.SIGKILL)
        return bool(survivors)
    os.kill(pid, signal.SIGTERM)
    limit = timeout_s if timeout_s is not None else settings.supervisor.stop_timeout_s * 2 + 5
    deadline = time.monotonic() + limit
    while _alive(pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    if _alive(pid):
        os.kill(pid, signal.SIGKILL)
    for c in children:  # belt and braces: a supervisor killed hard leaves orphans
        if _alive(c):
            os.kill(c, signal.SIGKILL)
    _remove_secrets(settings)  # and its credentials of the run
    return True


def main(argv: list[str] | None = None) -> int:
    """Run the supervisor in the foreground (``mds up --foreground``)."""
    try:
        settings = load_settings()
        layout = load_layout(settings.supervisor.layout)
        enabled_services(layout, settings.supervisor.disabled)
    except MdsError as exc:
        logging.basicConfig()
        _log.error("%s", exc)
        return 2
    setup_logging("supervisor", settings.log)
    supervisor = Supervisor(settings, layout)

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        _log.info("received %s, stopping everything", signal.Signals(signum).name)
        supervisor.request_stop()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        return supervisor.run()
    except MdsError as exc:
        _log.error("%s", exc)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
