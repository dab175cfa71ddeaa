"""Bus identities: generated per run, private files, each child its own, per vehicle where scoped, the tools
and hand-started processes from the state dir."""

from __future__ import annotations

import argparse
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
from shared.runtime import own_identity
from shared.supervisor import Supervisor, bus_user, load_layout, state_paths


def mode_of(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


def test_passwords_are_random_per_identity_and_per_run() -> None:
    users = ["mds-definition", auth.username("calculation"), auth.username("definition"), "mds-tools"]
    first = auth.generate_passwords(users)
    second = auth.generate_passwords(users)
    assert list(first) == ["mds-definition", "mds-calculation", "mds-tools"]
    assert all(len(p) >= 32 and ":" not in p for p in first.values())
    assert len(set(first.values())) == 3
    assert not set(first.values()) & set(second.values())


@pytest.mark.parametrize("bad", ["", "a:b", "a b"])
def test_a_role_that_cannot_be_a_username_is_refused(bad: str) -> None:
    with pytest.raises(ValueError, match="invalid bus role"):
        auth.username(bad)


def test_a_vehicle_scoped_identity_names_its_vehicle() -> None:
    assert auth.username("sim_vehicle", "2") == "mds-sim_vehicle-2"
    assert auth.username("measurement", "uav.7") == "mds-measurement-uav.7"
    for bad in ("", "a:b", "*", "-1"):
        with pytest.raises(ValueError, match="invalid vehicle id"):
            auth.username("sim_vehicle", bad)


def test_the_dictionary_names_its_users(tmp_path: Path) -> None:
    path = auth.write_private(tmp_path / "users.txt", "mds-a:pa\n\nbroken\nmds-b:p:b\n")
    assert auth.dictionary_users(path) == ["mds-a", "mds-b"]
    with pytest.raises(ConfigError, match="absent"):
        auth.dictionary_users(tmp_path / "absent")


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
    vehicles = '{"1": "udpin:127.0.0.1:14541", "7": "udpin:0.0.0.0:14557"}'
    monkeypatch.setenv("MDS_DRONE_INTERFACE__VEHICLES", vehicles)
    monkeypatch.setenv("MDS_SUPERVISOR__EXTRA_VEHICLES", '["2"]')
    settings = load_settings()
    supervisor = Supervisor(settings, load_layout())
    supervisor._issue_identities()
    paths = state_paths(settings)
    dictionary = dict(line.split(":", 1) for line in paths.users.read_text().splitlines())
    assert sorted(dictionary) == sorted(
        ["mds-tools", "mds-definition", "mds-calculation", "mds-notifications", "mds-drone_interface"]
        + [f"mds-{s}-{v}" for s in ("measurement", "sim_vehicle") for v in ("1", "7", "2")]
    )
    assert "mds-sim_vehicle" not in dictionary and "mds-measurement" not in dictionary
    assert mode_of(paths.users) == 0o600 and mode_of(paths.tools_credentials) == 0o600
    assert auth.read_credentials(paths.tools_credentials) == ("mds-tools", dictionary["mds-tools"])
    assert supervisor.router.argv[-2:] == ["--users", str(paths.users)]
    assert supervisor.router.env is not None and "MDS_BUS__PASSWORD" not in supervisor.router.env
    expected = {"sim_vehicle-1": "mds-sim_vehicle-1", "measurement": "mds-measurement-1",
                "definition": "mds-definition", "drone_interface": "mds-drone_interface"}
    for child in supervisor.children:
        assert child.env is not None
        user = child.env["MDS_BUS__USER"]
        assert user == expected.get(child.name, user) and user == supervisor._specs[child.name].bus_user
        assert child.env["MDS_BUS__PASSWORD"] == dictionary[user]
    state = supervisor._bus_settings
    assert state.user == "mds-tools" and state.password == SecretStr(dictionary["mds-tools"])
    # a file per identity for processes started by hand, private like the dictionary
    folder = auth.identities_dir(tmp_path)
    assert mode_of(folder) == 0o700
    files = {p.name: p for p in folder.iterdir()}
    assert sorted(files) == sorted(f"{u}.credentials" for u in dictionary if u != "mds-tools")
    for user, password in dictionary.items():
        if user != "mds-tools":
            assert mode_of(files[f"{user}.credentials"]) == 0o600
            assert auth.read_credentials(files[f"{user}.credentials"]) == (user, password)


def test_the_layout_scopes_vehicle_processes() -> None:
    layout = load_layout()
    assert layout.scope_of("sim_vehicle") == layout.scope_of("measurement") == "vehicle"
    assert layout.scope_of("definition") == "service"
    assert bus_user(layout, "sim_vehicle", "2") == "mds-sim_vehicle-2"
    assert bus_user(layout, "calculation", "second") == "mds-calculation"
    assert layout.bus_users(["2"]) == [
        "mds-tools", "mds-definition", "mds-calculation", "mds-notifications", "mds-drone_interface",
        "mds-measurement-1", "mds-measurement-2", "mds-sim_vehicle-1", "mds-sim_vehicle-2",
    ]


def test_a_layout_mixing_scopes_or_with_a_bad_vehicle_instance_is_refused(tmp_path: Path) -> None:
    from shared.paths import deploy_dir

    text = (deploy_dir() / "processes.toml").read_text()
    mixed = tmp_path / "mixed.toml"
    mixed.write_text(text + '\n[[service]]\nname = "sim2"\nservice = "sim_vehicle"\ninstance = "2"\n'
                     'module = "services.sim_vehicle"\n')
    with pytest.raises(ConfigError, match="same scope"):
        load_layout(mixed)
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('scope = "vehicle"\ninstance = "1"', 'scope = "vehicle"\ninstance = "-x"', 1))
    with pytest.raises(ConfigError, match="vehicle id"):
        load_layout(bad)


def _args(instance: str, vehicle: str | None = None) -> argparse.Namespace:
    return argparse.Namespace(instance=instance, vehicle=vehicle)


def test_a_process_started_by_hand_takes_its_own_identity(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("MDS_STATE_DIR", str(tmp_path))
    settings = load_settings()
    # no `mds up` with access control: unauthenticated, and never as the tools
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "tools.credentials").write_text("mds-tools:t\n")
    assert own_identity(settings, "sim_vehicle", _args("2")).bus.credentials_file is None

    for user in ("mds-sim_vehicle-1", "mds-sim_vehicle-2", "mds-calculation"):
        auth.write_private(auth.identity_file(tmp_path, user), f"{user}:pw-{user}\n")
    sim = own_identity(settings, "sim_vehicle", _args("2")).bus
    assert credentials(sim) == ("mds-sim_vehicle-2", "pw-mds-sim_vehicle-2")
    calc = own_identity(settings, "calculation", _args("second")).bus
    assert credentials(calc) == ("mds-calculation", "pw-mds-calculation")

    issued = r"no bus identity mds-sim_vehicle-9 .*issued mds-sim_vehicle-1, mds-sim_vehicle-2\)"
    with pytest.raises(ConfigError, match=issued):
        own_identity(settings, "sim_vehicle", _args("9"))
    with pytest.raises(ConfigError, match="EXTRA_VEHICLES"):
        own_identity(settings, "measurement", _args("1"))
    with pytest.raises(ConfigError, match="--instance 2"):
        own_identity(settings, "sim_vehicle", _args("1", vehicle="2"))

    # an identity given explicitly wins: the children of `mds up`, or a file named on purpose
    given = settings.model_copy(update={"bus": settings.bus.model_copy(
        update={"user": "mds-sim_vehicle-9", "password": SecretStr("x")})})
    assert own_identity(given, "sim_vehicle", _args("9")).bus.user == "mds-sim_vehicle-9"
    named = tmp_path / "elsewhere.credentials"
    named.write_text("mds-sim_vehicle-9:y\n")
    chosen = settings.model_copy(update={"bus": settings.bus.model_copy(update={"credentials_file": named})})
    assert own_identity(chosen, "sim_vehicle", _args("9")).bus.credentials_file == named
