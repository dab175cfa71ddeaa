"""deploy/zenoh-acl.json5, rendered for the identities `mds up` issues, grants every identity what
deploy/processes.toml says it does, and nothing else; a vehicle's processes only their own vehicle's keys."""

from __future__ import annotations

import inspect
import json
from dataclasses import dataclass
from typing import Any

import pytest
import zenoh

from shared.bus import acl, auth, keys
from shared.config import MdsSettings
from shared.errors import ConfigError
from shared.paths import deploy_dir
from shared.supervisor import Layout, load_layout

LAYOUT = load_layout()
_DEFAULTS = MdsSettings()
VEHICLES = [*_DEFAULTS.drone_interface.vehicles, *_DEFAULTS.supervisor.extra_vehicles]
USERS = LAYOUT.bus_users(VEHICLES)
"""The identities a default `mds up` issues (its layout, vehicle 1 of the drone interface, vehicles 2, 3)."""
_CONFIG = zenoh.Config.from_json5((deploy_dir() / "zenoh-acl.json5").read_text())
TEMPLATE = json.loads(_CONFIG.get_json("access_control"))
ACL = acl.render(TEMPLATE, USERS)


@dataclass(frozen=True)
class Identity:
    user: str
    role: str
    """The service, or :data:`auth.TOOLS`."""
    vehicle: str | None = None


def identities(layout: Layout, users: list[str]) -> list[Identity]:
    found = [Identity(auth.username(auth.TOOLS), auth.TOOLS)]
    for spec in layout.service:
        if spec.scope == "service":
            found.append(Identity(spec.bus_user, spec.service))
        else:
            found += [
                Identity(u, spec.service, u.removeprefix(f"mds-{spec.service}-"))
                for u in users
                if u.startswith(f"mds-{spec.service}-")
            ]
    unique = list(dict.fromkeys(found))
    assert sorted(i.user for i in unique) == sorted(users)
    return unique


IDENTITIES = identities(LAYOUT, USERS)
BY_USER = {i.user: i for i in IDENTITIES}

# what each kind of use of a key needs, seen from the router (see the header of the ACL file)
NEEDS = {
    "serves": (("ingress", "declare_queryable"), ("ingress", "reply"), ("egress", "query")),
    "publishes": (("ingress", "put"), ("egress", "declare_subscriber")),
    "subscribes": (("ingress", "declare_subscriber"), ("egress", "put")),
    "requests": (("ingress", "query"), ("egress", "reply")),
}
RECEIVED = {("egress", "query"), ("egress", "declare_subscriber")}
"""What a process only receives: queries for what it serves, declarations of others' subscribers. Others
may ask and subscribe with wildcards (``mds trace`` asks ``mds/svc/<service>/*/trace``), so a vehicle's
process is granted these for any id; everything it sends, serves or subscribes names its own vehicle."""


@dataclass(frozen=True)
class Need:
    flow: str
    message: str
    key: str


def pattern(name: str, who: Identity, *, own: bool = True) -> str:
    """The key a builder gives: its own instance or vehicle where ``own`` and the identity has one,
    else any id (the spine queryables of a service: its own instances)."""
    builder = getattr(keys, name)
    vehicle = who.vehicle if own else None
    if name in ("service_info", "service_trace") and who.role != auth.TOOLS:
        return builder(who.role, vehicle or keys.ANY).expr
    parameters = inspect.signature(builder).parameters.items()
    fill = {p: keys.ANY for p, v in parameters if v.default is inspect.Parameter.empty}
    if vehicle is not None and "vehicle_id" in dict(parameters):
        fill["vehicle_id"] = vehicle
    return builder(**fill).expr


def needs_of(who: Identity) -> set[Need]:
    """Everything ``who`` does on the bus, from the process layout and the runtime every service shares."""
    found: set[Need] = set()

    def add(use: str, name: str) -> None:
        for flow, message in NEEDS[use]:
            own = (flow, message) not in RECEIVED
            found.add(Need(flow, message, pattern(name, who, own=own)))

    if who.role == auth.TOOLS:
        for name in LAYOUT.tools.requests:
            add("requests", name)
        for name in LAYOUT.tools.subscribes:
            add("subscribes", name)
        found.add(Need("ingress", "liveliness_query", keys.service_token().expr))
        found.add(Need("egress", "liveliness_token", keys.service_token().expr))
        return found
    for spec in (p for p in LAYOUT.service if p.service == who.role):
        for use in NEEDS:
            for name in getattr(spec, use):
                add(use, name)
    found.add(Need("ingress", "query", keys.service_trace(keys.ANY).expr))  # the runtime forwards traces
    found.add(Need("egress", "reply", keys.service_trace(keys.ANY).expr))
    token = keys.service_token(who.role, who.vehicle or keys.ANY)
    found.add(Need("ingress", "liveliness_token", token.expr))
    return found


def grants_of(block: dict[str, Any], user: str) -> list[tuple[str, Need]]:
    """``(rule id, grant)`` for every flow, message and key expression ``block`` allows ``user``."""
    subjects = {s["id"] for s in block["subjects"] if s.get("usernames") == [user]}
    rule_ids = [r for p in block["policies"] if set(p["subjects"]) & subjects for r in p["rules"]]
    rules = {r["id"]: r for r in block["rules"]}
    return [
        (rid, Need(flow, message, key))
        for rid in rule_ids
        for flow in rules[rid]["flows"]
        for message in rules[rid]["messages"]
        for key in rules[rid]["key_exprs"]
    ]


def same_use(a: Need, b: Need) -> bool:
    return a.flow == b.flow and a.message == b.message


def allowed(user: str, need: Need, block: dict[str, Any] = ACL) -> bool:
    key = zenoh.KeyExpr(need.key)
    return any(same_use(g, need) and zenoh.KeyExpr(g.key).includes(key) for _, g in grants_of(block, user))


def test_deny_by_default_and_allow_rules_only() -> None:
    assert ACL["enabled"] is True and ACL["default_permission"] == "deny"
    assert {r["permission"] for r in ACL["rules"]} == {"allow"}
    ids = [r["id"] for r in ACL["rules"]]
    assert len(ids) == len(set(ids))
    referenced = {r for p in ACL["policies"] for r in p["rules"]}
    assert referenced == set(ids), "every rule belongs to a policy and every policy rule exists"


def test_one_subject_per_identity_matched_by_username_only() -> None:
    by_user = {tuple(s["usernames"]): s for s in ACL["subjects"]}
    assert sorted(by_user) == sorted((u,) for u in USERS)
    for subject in ACL["subjects"]:
        conditions = {k for k, v in subject.items() if v and k not in ("id", "usernames")}
        assert not conditions, f"{subject['id']}: only the username identifies a process, not {conditions}"


def test_vehicle_processes_have_identities_per_vehicle_not_per_service() -> None:
    assert "mds-sim_vehicle" not in USERS and "mds-measurement" not in USERS
    for vehicle in ("1", "2", "3"):
        assert {f"mds-sim_vehicle-{vehicle}", f"mds-measurement-{vehicle}"} <= set(USERS)
    assert not any(u.endswith("-9") for u in USERS), "a vehicle nobody named gets no identity"


@pytest.mark.parametrize("user", USERS)
def test_every_use_of_the_layout_is_allowed(user: str) -> None:
    who = BY_USER[user]
    missing = sorted(f"{n.flow} {n.message} {n.key}" for n in needs_of(who) if not allowed(user, n))
    assert not missing, f"{user} lacks: {missing}"


@pytest.mark.parametrize("user", USERS)
def test_every_grant_serves_a_use_of_the_layout(user: str) -> None:
    needs = needs_of(BY_USER[user])
    stray = sorted(
        f"{rid}: {g.flow} {g.message} {g.key}"
        for rid, g in grants_of(ACL, user)
        if not any(same_use(n, g) and zenoh.KeyExpr(g.key).intersects(zenoh.KeyExpr(n.key)) for n in needs)
    )
    assert not stray, f"{user} is granted what it does not use: {stray}"


_NOT_ALLOWED = [
    ("mds-notifications", Need("ingress", "declare_queryable", keys.calc_run().expr)),
    ("mds-notifications", Need("ingress", "put", keys.mission_state("m1").expr)),
    ("mds-calculation", Need("ingress", "put", keys.mission_state("m1").expr)),
    ("mds-sim_vehicle-1", Need("ingress", "put", keys.vehicle_state("1").expr)),
    ("mds-measurement-1", Need("ingress", "query", keys.vehicle_cmd("1").expr)),
    ("mds-definition", Need("ingress", "liveliness_token", keys.service_token("calculation").expr)),
    ("mds-definition", Need("ingress", "declare_queryable", keys.service_info("calculation", "x").expr)),
    ("mds-tools", Need("ingress", "query", keys.vehicle_cmd("1").expr)),
    ("mds-tools", Need("ingress", "put", keys.vehicle_telemetry("1", "position").expr)),
    ("mds-tools", Need("ingress", "declare_queryable", keys.service_info("definition", "main").expr)),
    # one vehicle's processes cannot speak for, listen to or pose as another vehicle's
    ("mds-sim_vehicle-1", Need("ingress", "put", keys.sim_truth("2").expr)),
    ("mds-sim_vehicle-2", Need("ingress", "put", keys.sim_truth("1").expr)),
    ("mds-sim_vehicle-1", Need("ingress", "liveliness_token", keys.service_token("sim_vehicle").expr)),
    ("mds-sim_vehicle-1", Need("ingress", "reply", keys.service_info("sim_vehicle", "2").expr)),
    ("mds-measurement-1", Need("ingress", "put", keys.vehicle_measurements("2").expr)),
    ("mds-measurement-2", Need("ingress", "put", keys.vehicle_measurement_warnings("1").expr)),
    ("mds-measurement-1", Need("ingress", "declare_queryable", keys.measurement_assign("2").expr)),
    ("mds-measurement-1", Need("ingress", "declare_subscriber", keys.vehicle_measurement_plan("2").expr)),
    ("mds-measurement-1", Need("ingress", "declare_subscriber", keys.vehicle_telemetry().expr)),
    ("mds-measurement-1", Need("egress", "put", keys.vehicle_telemetry("2", "position").expr)),
    ("mds-measurement-1", Need("ingress", "liveliness_token", keys.service_token("measurement", "2").expr)),
    ("mds-sim_vehicle-2", Need("ingress", "liveliness_token", keys.service_token("sim_vehicle", "1").expr)),
]


@pytest.mark.parametrize(("user", "need"), _NOT_ALLOWED)
def test_what_an_identity_must_not_do(user: str, need: Need) -> None:
    assert user in USERS
    assert not allowed(user, need)


# -- rendering the templates ------------------------------------------------------------------------


def test_templates_are_rendered_only_for_the_identities_of_the_dictionary() -> None:
    users = ["mds-tools", "mds-definition", "mds-sim_vehicle-7", "mds-sim_vehicle-uav.2", "mds-other-1"]
    block = acl.render(TEMPLATE, users)
    subjects = {s["id"]: s["usernames"] for s in block["subjects"]}
    assert subjects["sim_vehicle-7"] == ["mds-sim_vehicle-7"]
    assert subjects["sim_vehicle-uav.2"] == ["mds-sim_vehicle-uav.2"]
    assert not any(k.startswith("measurement") for k in subjects), "no measurement identity, no rules"
    assert allowed("mds-sim_vehicle-7", Need("ingress", "put", keys.sim_truth("7").expr), block)
    assert not allowed("mds-sim_vehicle-7", Need("ingress", "put", keys.sim_truth("uav.2").expr), block)
    assert "{vehicle}" not in json.dumps(block)
    assert acl.render(block, users) == block, "a rendered block renders to itself"


def test_the_rendered_rules_are_what_a_router_accepts() -> None:
    config = zenoh.Config()
    config.insert_json5("access_control", json.dumps(ACL))
    assert json.loads(config.get_json("access_control/enabled")) is True


def _block(**parts: list[dict[str, Any]]) -> dict[str, Any]:
    empty: dict[str, Any] = {"rules": [], "subjects": [], "policies": []}
    return {"enabled": True, "default_permission": "deny", **empty, **parts}


def test_templates_that_do_not_hold_together_are_refused() -> None:
    rule = {"id": "r-{vehicle}", "permission": "allow", "flows": ["ingress"], "messages": ["put"],
            "key_exprs": ["mds/sim/{vehicle}/truth"]}
    plain_subject = {"id": "s", "usernames": ["mds-s"]}
    with pytest.raises(ConfigError, match="needs template subjects"):
        acl.render(_block(rules=[rule], subjects=[plain_subject],
                          policies=[{"id": "p-{vehicle}", "subjects": ["s"], "rules": ["r-{vehicle}"]}]), [])
    with pytest.raises(ConfigError, match="uses template rules"):
        acl.render(_block(rules=[rule], subjects=[plain_subject],
                          policies=[{"id": "p", "subjects": ["s"], "rules": ["r-{vehicle}"]}]), [])
    stray = {**rule, "id": "r"}
    with pytest.raises(ConfigError, match="left unrendered"):
        acl.render(_block(rules=[stray], subjects=[plain_subject],
                          policies=[{"id": "p", "subjects": ["s"], "rules": ["r"]}]), [])
