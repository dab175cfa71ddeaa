"""deploy/zenoh-acl.json5 is a configuration zenoh 1.x accepts: a router opens with it."""

from __future__ import annotations

import json
from pathlib import Path

import zenoh

from shared.bus import keys

ACL = Path(__file__).resolve().parents[3] / "deploy" / "zenoh-acl.json5"


def test_a_router_opens_with_the_acl(tmp_path: Path) -> None:
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    config = zenoh.Config.from_json5(ACL.read_text())
    config.insert_json5("mode", json.dumps("router"))
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    session.close()


def test_acl_keys_are_keys_of_mds() -> None:
    text = ACL.read_text()
    for key in (
        keys.calc_run(),
        keys.notifications_send(),
        keys.notifications_register(),
        keys.notifications_pilots(),
    ):
        assert f'"{key.expr}"' in text
    for pattern in (keys.mission_state(), keys.pilot_ack(), keys.vehicle_state(), keys.vehicle_cmd("*")):
        assert f'"{pattern.expr}"' in text
