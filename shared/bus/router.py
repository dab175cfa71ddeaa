"""The local zenoh router of ``mds up``: a zenoh session in router mode that services connect to.

Run it with ``mds router`` (or ``python -m shared.bus.router``). For several machines, run one router
per machine (this one, or the standalone ``zenohd`` with ``deploy/zenoh-router.json5``) and connect the
routers to each other; services stay in client mode towards their local router.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading
from collections.abc import Sequence
from types import FrameType

import zenoh

from shared import __version__
from shared.bus import keys
from shared.bus.zenoh_bus import zenoh_config
from shared.config import load_settings
from shared.errors import MdsError
from shared.logs import setup_logging

__all__ = ["main"]

_log = logging.getLogger("mds.router")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="mds router", description="Run the MDS zenoh router.")
    parser.add_argument(
        "--listen", action="append", help="endpoint to listen on (repeatable); default from config"
    )
    parser.add_argument(
        "--connect", action="append", default=[], help="another router to connect to (repeatable)"
    )
    args = parser.parse_args(argv)
    try:
        settings = load_settings()
    except MdsError as exc:
        logging.basicConfig()
        _log.error("%s", exc)
        return 2
    setup_logging("router", settings.log)
    listen = args.listen or settings.bus.router_listen or settings.bus.router_endpoints
    config = zenoh_config(settings.bus, mode="router", listen=listen)
    if args.connect:
        config.insert_json5("connect/endpoints", json.dumps(args.connect))

    stop = threading.Event()

    def on_signal(signum: int, _frame: FrameType | None) -> None:
        stop.set()

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    try:
        session = zenoh.open(config)
    except zenoh.ZError as exc:
        _log.error("cannot start the router on %s: %s", ", ".join(listen), exc)
        return 1
    try:
        token = session.liveliness().declare_token(keys.service_token("router", "main").expr)
        _log.info("router live", extra={"listen": listen, "connect": args.connect, "version": __version__})
        while not stop.wait(0.5):
            pass
        token.undeclare()
    finally:
        session.close()
        _log.info("router stopped")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
