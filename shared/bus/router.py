"""The local zenoh router of ``mds up``: a zenoh session in router mode that services connect to.

Run it with ``mds router`` (or ``python -m shared.bus.router``). For several machines, run one router
per machine (this one, or the standalone ``zenohd`` with ``deploy/zenoh-router.json5``) and connect the
routers to each other; services stay in client mode towards their local router.

With ``--users FILE`` (``user:password`` lines; ``mds up`` writes one per run) the router refuses every
session that does not authenticate with one of them, and enforces the access-control rules of ``--acl``
(default ``bus.acl_file``, else the packaged ``deploy/zenoh-acl.json5``) by username, their ``{vehicle}``
templates rendered for the vehicle-scoped users of FILE (``mds-sim_vehicle-2`` ...; :mod:`shared.bus.acl`).
``--print-acl`` prints that rendered block (for the standalone ``zenohd``) instead of running.
"""

from __future__ import annotations

import argparse
import json
import logging
import signal
import threading
from collections.abc import Sequence
from pathlib import Path
from types import FrameType

import zenoh

from shared import __version__
from shared.bus import keys
from shared.bus.auth import dictionary_users
from shared.bus.zenoh_bus import access_control_block, zenoh_config
from shared.config import load_settings
from shared.errors import ConfigError, MdsError
from shared.logs import setup_logging
from shared.paths import deploy_dir

__all__ = ["main"]

_log = logging.getLogger("mds.router")


def build_parser() -> argparse.ArgumentParser:
    """`mds router`'s options."""
    parser = argparse.ArgumentParser(
        prog="mds router",
        description="Run the MDS zenoh router (what `mds up` starts; one per host when MDS spans several).")
    parser.add_argument(
        "--listen", action="append", help="endpoint to listen on (repeatable); default from config"
    )
    parser.add_argument(
        "--connect", action="append", default=[], help="another router to connect to (repeatable)"
    )
    parser.add_argument(
        "--users", type=Path, help="user:password file: authenticate every session and enforce the rules"
    )
    parser.add_argument(
        "--acl", type=Path, help="access-control rules (JSON5) enforced with --users; default from config"
    )
    parser.add_argument(
        "--print-acl", action="store_true", help="print the rules rendered for --users as JSON, and exit"
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        settings = load_settings()
        if args.acl is not None and args.users is None:
            raise ConfigError("--acl needs --users: the rules name users, who must authenticate")
        rules = None
        if args.users is not None:
            rules = args.acl or settings.bus.acl_file or deploy_dir() / "zenoh-acl.json5"
        if args.print_acl:
            if rules is None:
                raise ConfigError("--print-acl needs --users: the rules are rendered for its identities")
            block = access_control_block(rules, dictionary_users(args.users))
            print(json.dumps({"access_control": block}, indent=2))
            return 0
        listen = args.listen or settings.bus.router_listen or settings.bus.router_endpoints
        config = zenoh_config(
            settings.bus, mode="router", listen=listen, dictionary_file=args.users, access_control=rules
        )
    except MdsError as exc:
        logging.basicConfig()
        _log.error("%s", exc)
        return 2
    setup_logging("router", settings.log)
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
        _log.info(
            "router live",
            extra={
                "listen": listen,
                "connect": args.connect,
                "access_control": str(rules) if rules else None,
                "version": __version__,
            },
        )
        while not stop.wait(0.5):
            pass
        token.undeclare()
    finally:
        session.close()
        _log.info("router stopped")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
