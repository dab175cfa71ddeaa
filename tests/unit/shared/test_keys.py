"""Key expressions: canonical, rooted at mds/, ids as their own chunks, wildcards only in patterns."""

from __future__ import annotations

import inspect

import pytest
import zenoh
from hypothesis import given
from hypothesis import strategies as st

from shared.bus import keys
from shared.supervisor import load_layout

BUILDERS = {
    name: func
    for name, func in inspect.getmembers(keys, inspect.isfunction)
    if func.__module__ == keys.__name__ and name != "validate_id" and not name.startswith("_")
}


def concrete_args(func):
    params = inspect.signature(func).parameters
    values = {
        "service": "calculation",
        "instance": "main",
        "mission_id": "m-42",
        "pilot_id": "p7",
        "vehicle_id": "3",
        "kind": "position",
        "name": "rtt",
        "qos": keys.Qos.CONTROL,
    }
    return {name: values[name] for name in params}


@pytest.mark.parametrize("name", sorted(BUILDERS))
def test_every_key_is_canonical_and_rooted(name: str) -> None:
    key = BUILDERS[name](**concrete_args(BUILDERS[name]))
    assert key.expr.startswith("mds/")
    assert not key.is_pattern
    assert str(zenoh.KeyExpr(key.expr)) == key.expr  # zenoh refuses non-canonical expressions
    assert "" not in key.expr.split("/")


def test_default_arguments_give_patterns() -> None:
    assert keys.service_token().expr == "mds/svc/*/*"
    assert keys.service_token().is_pattern
    assert keys.vehicle_telemetry("2").expr == "mds/vehicles/2/telemetry/*"


def test_delivery_classes() -> None:
    assert keys.vehicle_telemetry("1", "position").qos is keys.Qos.TELEMETRY
    assert keys.vehicle_telemetry("1", "camera").qos is keys.Qos.CONTROL, "a capture event must not drop"
    for control in (keys.vehicle_cmd("1"), keys.mission_state("m1"), keys.calc_run(), keys.pilot_inbox("p")):
        assert control.qos is keys.Qos.CONTROL


@pytest.mark.parametrize("bad", ["", "a/b", "a*", "**", "$x", "a b", "-lead", "x" * 129, "a?b", "a#b"])
def test_bad_ids_are_refused_naming_the_field(bad: str) -> None:
    with pytest.raises(ValueError, match="vehicle id"):
        keys.vehicle_cmd(bad)


@given(st.from_regex(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,40}", fullmatch=True))
def test_any_valid_id_yields_a_canonical_key(ident: str) -> None:
    expr = keys.mission_state(ident).expr
    assert expr == f"mds/missions/{ident}/state"
    assert str(zenoh.KeyExpr(expr)) == expr


def test_unknown_service_is_refused() -> None:
    with pytest.raises(ValueError, match="unknown service"):
        keys.service_info("nope", "main")


def test_process_layout_names_real_key_builders() -> None:
    layout = load_layout()
    assert {p.service for p in layout.service} == set(keys.SERVICES)
    for process in layout.service:
        for name in (*process.serves, *process.publishes, *process.subscribes, *process.requests):
            assert name in BUILDERS, f"{process.name} names unknown key builder {name!r}"
