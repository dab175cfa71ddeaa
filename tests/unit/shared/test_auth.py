"""Bus identities: generated per run, private files, each child its own, the tools from the state dir."""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import pytest
from pydantic import SecretStr

from shared.bus import auth
from shared.bus.zenoh_bus import credentials, zenoh_config
from shared.config import BusSettings, load_settings
from shared.errors import ConfigError
from shared.supervisor import Supervisor, load_layout, state_paths


def mode_of(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_passwords_are_random_per_role_and_per_run() -> None:
    first = auth.generate_passwords(["definition", "calculation", "definition", auth.TOOLS])
    second = auth.generate_passwords(["definition", "calculation", auth.TOOLS])
    assert list(first) == ["mds-definition", "mds-calculation", "mds-tools"]
    assert all(len(p) >= 32 and ":" not in p for p in first.values())
    assert len(set(first.values())) == 3
    assert not set(first.values()) & set(second.values())


@pytest.mark.parametrize("bad", ["", "a:b", "a b"])
def test_a_role_that_cannot_be_a_username_is_refused(bad: str) -> None:
    with pytest.raises(ValueError, match="invalid bus role"):
        auth.username(bad)


def test_private_files_are_0600_in_a_0700_folder_and_read_back(tmp_path: Path) -> None:
    path = tmp_path / "run" / "users.txt"
    path.parent.mkdir(mode=0o755)
    path.write_text("old")
    os.chmod(path, 0o644)
    auth.write_private(path, auth.dictionary_text({"mds-a": "pa", "mds-b": "pb"}))
    assert path.read_text() == "mds-a:pa\nmds-b:pb\n"
    assert mode_of(path) == 0o600 and mode_of(path.parent) == 0o700
    assert auth.read_credentials(path) == ("mds-a", "pa")
    assert [p.name for p in path.parent.iterdir()] == ["users.txt"], "no temporary file left behind"


def test_unreadable_or_empty_credentials_are_named(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="absent"):
        auth.read_credentials(tmp_path / "absent")
    (tmp_path / "empty").write_text("\n")
    with pytest.raises(ConfigError, match="no 'user:password' line"):
        auth.read_credentials(tmp_path / "empty")


def test_a_client_uses_its_own_identity_then_the_tools_file_then_none(tmp_path: Path) -> None:
    tools = tmp_path / "tools.credentials"
    own = BusSettings(user="mds-definition", password=SecretStr("pw"), credentials_file=tools)
    assert credentials(own) == ("mds-definition", "pw")
    assert credentials(BusSettings(credentials_file=tools)) is None  # no mds up: connect unauthenticated
    tools.write_text("mds-tools:secret\n")
    assert credentials(BusSettings(credentials_file=tools)) == ("mds-tools", "secret")
    config = zenoh_config(BusSettings(credentials_file=tools))
    assert json.loads(config.get_json("transport/auth/usrpwd/user")) == "mds-tools"
    with pytest.raises(ConfigError, match="MDS_BUS__PASSWORD"):
        credentials(BusSettings(user="mds-definition"))
    with pytest.raises(ConfigError, match="MDS_BUS__USER"):
        credentials(BusSettings(password=SecretStr("x")))


def test_a_router_gets_the_rules_and_the_dictionary_but_no_identity(tmp_path: Path) -> None:
    from shared.paths import deploy_dir

    users = auth.write_private(tmp_path / "users.txt", "mds-tools:x\n")
    tools = tmp_path / "tools.credentials"
    tools.write_text("mds-tools:x\n")
    config = zenoh_config(
        BusSettings(credentials_file=tools),
        mode="router",
        listen=["tcp/127.0.0.1:0"],
        dictionary_file=users,
        access_control=deploy_dir() / "zenoh-acl.json5",
    )
    assert json.loads(config.get_json("access_control/enabled")) is True
    assert json.loads(config.get_json("transport/auth/usrpwd/dictionary_file")) == str(users)
    assert json.loads(config.get_json("transport/auth/usrpwd/user")) is None
    with pytest.raises(ConfigError, match="does not exist"):
        zenoh_config(BusSettings(), mode="router", dictionary_file=tmp_path / "absent")
    lax = tmp_path / "lax.json5"
    lax.write_text('{ access_control: { enabled: true, default_permission: "allow" } }')
    with pytest.raises(ConfigError, match="default_permission"):
        zenoh_config(BusSettings(), mode="router", dictionary_file=users, access_control=lax)
    with pytest.raises(ValueError, match="router only"):
        zenoh_config(BusSettings(), dictionary_file=users)


def test_identity_settings_come_from_the_environment(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("MDS_STATE_DIR", str(tmp_path))
    monkeypatch.setenv("MDS_BUS__USER", "mds-calculation")
    monkeypatch.setenv("MDS_BUS__PASSWORD", "s3cret")
    bus = load_settings().bus
    assert bus.user == "mds-calculation" and bus.password == SecretStr("s3cret")
    assert "s3cret" not in repr(bus) and "s3cret" not in str(load_settings())
    assert bus.credentials_file == tmp_path / "run" / "tools.credentials"
    assert bus.acl is True


def test_the_supervisor_gives_each_child_its_own_identity(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("MDS_STATE_DIR", str(tmp_path))
    monkeypatch.setenv("MDS_BUS__USER", "inherited-user")  # never passed on
    monkeypatch.setenv("MDS_BUS__PASSWORD", "inherited-password")
    settings = load_settings()
    supervisor = Supervisor(settings, load_layout())
    supervisor._issue_identities()
    paths = state_paths(settings)
    dictionary = dict(line.split(":", 1) for line in paths.users.read_text().splitlines())
    assert sorted(dictionary) == sorted(
        {auth.username(s.service) for s in supervisor.layout.service} | {"mds-tools"}
    )
    assert mode_of(paths.users) == 0o600 and mode_of(paths.tools_credentials) == 0o600
    assert auth.read_credentials(paths.tools_credentials) == ("mds-tools", dictionary["mds-tools"])
    assert supervisor.router.argv[-2:] == ["--users", str(paths.users)]
    assert supervisor.router.env is not None and "MDS_BUS__PASSWORD" not in supervisor.router.env
    for child, spec in zip(supervisor.children, supervisor.layout.service, strict=True):
        assert child.env is not None
        user = child.env["MDS_BUS__USER"]
        assert user == auth.username(spec.service)
        assert child.env["MDS_BUS__PASSWORD"] == dictionary[user]
    state = supervisor._bus_settings
    assert state.user == "mds-tools" and state.password == SecretStr(dictionary["mds-tools"])
