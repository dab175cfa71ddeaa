"""Settings: the packaged file documents the defaults; environment overrides; errors name the setting."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from shared.config import MdsSettings, load_settings
from shared.errors import ConfigError
from shared.paths import deploy_dir


def test_packaged_file_equals_the_code_defaults(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    for name in list(__import__("os").environ):
        if name.startswith("MDS_"):
            monkeypatch.delenv(name)
    empty = tmp_path / "empty.toml"
    empty.write_text("")
    monkeypatch.setenv("MDS_CONFIG", str(empty))
    from_code = load_settings()
    monkeypatch.delenv("MDS_CONFIG")
    from_file = load_settings()
    assert from_file == from_code
    assert tomllib.loads((deploy_dir() / "mds.toml").read_text())["bus"]["multicast_scouting"] is False


def test_environment_overrides_nested_settings(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MDS_BUS__ROUTER_ENDPOINTS", '["tcp/127.0.0.1:17000"]')
    monkeypatch.setenv("MDS_LOG__LEVEL", "DEBUG")
    monkeypatch.setenv("MDS_STATE_DIR", "~/somewhere")
    settings = load_settings()
    assert settings.bus.router_endpoints == ["tcp/127.0.0.1:17000"]
    assert settings.log.level == "DEBUG"
    assert settings.state_dir == Path("~/somewhere").expanduser()


def test_invalid_value_names_the_setting(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MDS_BUS__LEASE_MS", "10")
    with pytest.raises(ConfigError, match=r"bus\.lease_ms"):
        load_settings()


def test_missing_config_file_is_named(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv("MDS_CONFIG", str(tmp_path / "absent.toml"))
    with pytest.raises(ConfigError, match=r"absent\.toml"):
        load_settings()


def test_unknown_key_in_file_is_refused(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[bus]\nmod = 'client'\n")
    monkeypatch.setenv("MDS_CONFIG", str(bad))
    with pytest.raises(ConfigError, match=r"bus\.mod"):
        load_settings()


def test_settings_are_frozen() -> None:
    with pytest.raises(ValueError):
        MdsSettings().state_dir = Path("/x")  # type: ignore[misc]


def test_definition_settings_live_in_the_shared_config_with_their_env_names(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    from services.definition.settings import DefinitionSettings, definition_settings
    from shared.config import DefinitionSettings as Section

    assert load_settings().definition == Section()
    assert tomllib.loads((deploy_dir() / "mds.toml").read_text())["definition"]["port"] == 8080
    monkeypatch.setenv("MDS_DEFINITION__PORT", "8181")
    monkeypatch.setenv("MDS_DEFINITION__DATABASE", str(tmp_path / "m.sqlite3"))
    monkeypatch.setenv("MDS_DEFINITION__OUTBOX_RETRY_S", "0.5")
    settings = load_settings().definition
    assert (settings.port, settings.database, settings.outbox_retry_s) == (8181, tmp_path / "m.sqlite3", 0.5)
    # the service module's names read the same section, keyword overrides on top
    assert DefinitionSettings() == settings
    assert definition_settings(max_body_bytes=4096).max_body_bytes == 4096
    assert definition_settings(max_body_bytes=4096).port == 8181
    with pytest.raises(ConfigError, match="max_body_bytes"):
        definition_settings(max_body_bytes=1)
    monkeypatch.setenv("MDS_DEFINITION__PORT", "70000")
    with pytest.raises(ConfigError, match=r"definition\.port"):
        load_settings()


def test_extra_vehicles_are_vehicle_ids(monkeypatch: pytest.MonkeyPatch) -> None:
    assert load_settings().supervisor.extra_vehicles == ["2", "3"]
    monkeypatch.setenv("MDS_SUPERVISOR__EXTRA_VEHICLES", '["4", "uav-7"]')
    assert load_settings().supervisor.extra_vehicles == ["4", "uav-7"]
    monkeypatch.setenv("MDS_SUPERVISOR__EXTRA_VEHICLES", '["a/b"]')
    with pytest.raises(ConfigError, match=r"supervisor\.extra_vehicles"):
        load_settings()


def test_disabled_processes_leave_the_layout_and_an_unknown_one_is_named(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Where vehicle 1 is a real autopilot, `mds up` runs without its simulated vehicle: `mds status` and
    `mds trace` then expect no sim_vehicle service; a name not in the layout is an error naming it."""
    from shared.cli import expected_services
    from shared.supervisor import enabled_services, load_layout

    layout = load_layout()
    monkeypatch.setenv("MDS_SUPERVISOR__DISABLED", '["sim_vehicle-1"]')
    settings = load_settings()
    names = [spec.name for spec in enabled_services(layout, settings.supervisor.disabled)]
    assert "sim_vehicle-1" not in names and {"drone_interface", "measurement"} <= set(names)
    assert "sim_vehicle" not in expected_services(settings)
    assert "sim_vehicle" in expected_services(load_settings().model_copy(
        update={"supervisor": settings.supervisor.model_copy(update={"disabled": []})}))
    with pytest.raises(ConfigError, match="no process 'sim-vehicle-1' in the layout"):
        enabled_services(layout, ["sim-vehicle-1"])
