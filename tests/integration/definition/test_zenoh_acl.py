"""deploy/zenoh-acl.json5 is a configuration zenoh 1.x accepts: a router opens with it, as the template and
rendered for the identities `mds up` issues."""

from __future__ import annotations

import json
import socket
from pathlib import Path

import pytest
import zenoh

from shared.bus import keys
from shared.bus.zenoh_bus import zenoh_config
from shared.config import load_settings
from shared.supervisor import Supervisor, load_layout, state_paths

ACL = Path(__file__).resolve().parents[3] / "deploy" / "zenoh-acl.json5"


def _port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_a_router_opens_with_the_acl(tmp_path: Path) -> None:
    config = zenoh.Config.from_json5(ACL.read_text())
    config.insert_json5("mode", json.dumps("router"))
    config.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{_port()}"]))
    config.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(config)
    session.close()


def test_the_router_of_mds_up_enforces_the_rules_rendered_for_its_identities(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    """What `mds up` does: issue the identities, then the router renders the templates for its dictionary."""
    monkeypatch.setenv("MDS_STATE_DIR", str(tmp_path))
    monkeypatch.setenv("MDS_SUPERVISOR__EXTRA_VEHICLES", '["2", "7"]')
    settings = load_settings()
    supervisor = Supervisor(settings, load_layout())
    supervisor._issue_identities()
    users = state_paths(settings).users
    config = zenoh_config(
        settings.bus,
        mode="router",
        listen=[f"tcp/127.0.0.1:{_port()}"],
        dictionary_file=users,
        access_control=ACL,
    )
    block = json.loads(config.get_json("access_control"))
    subjects = {s["id"]: s["usernames"] for s in block["subjects"]}
    for vehicle in ("1", "2", "7"):
        assert subjects[f"sim_vehicle-{vehicle}"] == [f"mds-sim_vehicle-{vehicle}"]
        assert subjects[f"measurement-{vehicle}"] == [f"mds-measurement-{vehicle}"]
    assert "sim_vehicle-3" not in subjects, "only the vehicles named get rules"
    rules = {r["id"]: r["key_exprs"] for r in block["rules"]}
    assert rules["sim_vehicle-7-put"] == [keys.sim_truth("7").expr]
    assert "{vehicle}" not in json.dumps(block)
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
    for template in (keys.sim_truth("V"), keys.vehicle_measurements("V"), keys.measurement_assign("V")):
        assert f'"{template.expr}"'.replace("/V/", "/{vehicle}/") in text
