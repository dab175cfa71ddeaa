"""What every service process shares: argument parsing, logging, the bus session, presence, shutdown.

A service's ``__main__`` calls :func:`run_service` with its name and an ``attach`` function that
declares the service's own subscriptions and queryables on the bus. The runtime adds the liveliness
token (``mds status``), the info and trace queryables, and a clean shutdown on SIGTERM/SIGINT that
undeclares everything and closes the zenoh session.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import socket
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import FrameType

from shared import __version__
from shared.bus import auth, keys
from shared.bus.api import Bus, Handle
from shared.config import MdsSettings, load_settings
from shared.errors import ConfigError, MdsError
from shared.logs import setup_logging
from shared.messages.system import ServiceInfo, ServiceInfoRequest, TraceHop, TraceReply, TraceRequest

__all__ = ["ServiceContext", "attach_spine", "own_identity", "run_service", "service_arg_parser"]

_log = logging.getLogger(__name__)


@dataclass
class ServiceContext:
    """Everything a service adapter gets: its identity, settings, bus and the stop signal."""

    service: str
    instance: str
    settings: MdsSettings
    bus: Bus
    stop: threading.Event = field(default_factory=threading.Event)
    args: argparse.Namespace = field(default_factory=argparse.Namespace)
    started_unix_s: float = field(default_factory=time.time)


Attach = Callable[[ServiceContext], Sequence[Handle]]
Describe = Callable[[], str]


def service_arg_parser(service: str, *, instance_default: str = "main",
                       instance_help: str = "instance name, unique per service (default: main)",
                       instance_metavar: str | None = None) -> argparse.ArgumentParser:
    """The arguments every service process accepts."""
    parser = argparse.ArgumentParser(prog=f"mds run {service}", description=f"Run the MDS {service} service.")
    parser.add_argument("--instance", default=instance_default, metavar=instance_metavar, help=instance_help)
    return parser


def attach_spine(ctx: ServiceContext, describe: Describe) -> list[Handle]:
    """Declare presence, the info queryable and the trace queryable of a service on its bus."""

    def info(_: ServiceInfoRequest) -> ServiceInfo:
        return ServiceInfo(
            service=ctx.service,
            instance=ctx.instance,
            pid=os.getpid(),
            host=socket.gethostname(),
            version=__version__,
            started_unix_s=ctx.started_unix_s,
            uptime_s=max(0.0, time.time() - ctx.started_unix_s),
            bus=ctx.bus.stats.snapshot(),
        )

    def trace(request: TraceRequest) -> TraceReply:
        if request.route[0] != ctx.service:
            raise ValueError(f"trace routed to {request.route[0]} arrived at {ctx.service}")
        hops = [
            *request.hops,
            TraceHop(
                service=ctx.service,
                instance=ctx.instance,
                pid=os.getpid(),
                received_unix_ns=time.time_ns(),
                detail=describe(),
            ),
        ]
        rest = request.route[1:]
        if not rest:
            return TraceReply(trace_id=request.trace_id, hops=hops)
        forward = TraceRequest(
            trace_id=request.trace_id, route=rest, hops=hops, hop_timeout_s=request.hop_timeout_s
        )
        return ctx.bus.request(
            keys.service_trace(rest[0]), forward, TraceReply, timeout_s=request.hop_timeout_s * len(rest)
        )

    return [
        ctx.bus.serve(keys.service_info(ctx.service, ctx.instance), ServiceInfoRequest, info),
        ctx.bus.serve(keys.service_trace(ctx.service, ctx.instance), TraceRequest, trace),
        ctx.bus.announce(keys.service_token(ctx.service, ctx.instance)),
    ]


def own_identity(settings: MdsSettings, service: str, args: argparse.Namespace) -> MdsSettings:
    """``settings`` with the bus identity this process takes when nobody gave it one.

    ``mds up`` gives its children theirs; a process started by hand beside it (``mds sim --id 2``,
    ``mds run calculation``) takes its own from the files ``mds up`` wrote
    (:func:`shared.bus.auth.own_identity`): ``mds-<service>``, or ``mds-<service>-<instance>`` for a
    vehicle-scoped service, whose instance is its vehicle. :class:`ConfigError` names the identity when
    the running ``mds up`` has none for it.
    """
    from shared.supervisor import bus_user, load_layout

    layout = load_layout(settings.supervisor.layout)
    user = bus_user(layout, service, args.instance)
    bus = auth.own_identity(settings.bus, settings.state_dir, user)
    vehicle = getattr(args, "vehicle", None)
    identified = bus.user is not None or bus.credentials_file is not None
    if layout.scope_of(service) == "vehicle" and vehicle not in (None, args.instance) and identified:
        raise ConfigError(
            f"{service}: with a bus identity, a vehicle's process is named by its vehicle: run it with "
            f"--instance {vehicle} (the identity of instance {args.instance} may use only vehicle "
            f"{args.instance}'s keys)"
        )
    return settings.model_copy(update={"bus": bus})


def _user_of(settings: MdsSettings) -> str | None:
    """The username the bus session authenticated with, for the log (never the password)."""
    if settings.bus.user is not None:
        return settings.bus.user
    file = settings.bus.credentials_file
    return auth.read_credentials(file)[0] if file is not None and file.is_file() else None


def run_service(
    service: str,
    argv: Sequence[str] | None,
    attach: Attach,
    describe: Describe,
    *,
    parser: argparse.ArgumentParser | None = None,
    settings: MdsSettings | None = None,
) -> int:
    """Run one service process until SIGTERM/SIGINT; return its exit code.

    ``attach`` declares the service's own bus entities; the runtime declares presence last, so a
    service shows as live only once it can serve.
    """
    args = (parser or service_arg_parser(service)).parse_args(argv)
    try:
        settings = settings or load_settings()
        keys.validate_id(args.instance, "instance")
        settings = own_identity(settings, service, args)
    except (MdsError, ValueError) as exc:
        logging.basicConfig()
        _log.error("%s: %s", service, exc)
        return 2
    setup_logging(f"{service}/{args.instance}", settings.log)

    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        _log.info("received %s, stopping", signal.Signals(signum).name)
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)

    from shared.bus.zenoh_bus import open_bus  # imported here: only processes that run a service need zenoh

    try:
        bus = open_bus(settings.bus)
    except MdsError as exc:
        _log.error("%s", exc)
        return 1
    ctx = ServiceContext(
        service=service, instance=args.instance, settings=settings, bus=bus, stop=stop, args=args
    )
    handles: list[Handle] = []
    code = 0
    try:
        handles.extend(attach(ctx))
        handles.extend(attach_spine(ctx, describe))
        _log.info("service live", extra={"version": __version__, "bus_user": _user_of(settings)})
        while not stop.wait(0.5):
            pass
    except MdsError as exc:
        _log.error("%s", exc)
        code = 1
    except Exception:
        _log.exception("service crashed")
        code = 1
    finally:
        stop.set()
        for handle in reversed(handles):
            try:
                handle.close()
            except Exception:
                _log.exception("closing a bus handle failed")
        bus.close()
        _log.info("service stopped", extra={"code": code})
    return code
