"""deploy/zenoh-acl.json5 grants every identity what deploy/processes.toml says it does, and nothing else."""

from __future__ import annotations

import inspect
import json
from dataclasses import dataclass

import pytest
import zenoh

from shared.bus import auth, keys
from shared.paths import deploy_dir
from shared.supervisor import load_layout

LAYOUT = load_layout()
_CONFIG = zenoh.Config.from_json5((deploy_dir() / "zenoh-acl.json5").read_text())
ACL = json.loads(_CONFIG.get_json("access_control"))
ROLES = sorted({p.service for p in LAYOUT.service} | {auth.TOOLS})

# what each kind of use of a key needs, seen from the router (see the header of the ACL file)
NEEDS = {
    "serves": (("ingress", "declare_queryable"), ("ingress", "reply"), ("egress", "query")),
    "publishes": (("ingress", "put"), ("egress", "declare_subscriber")),
    "subscribes": (("ingress", "declare_subscriber"), ("egress", "put")),
    "requests": (("ingress", "query"), ("egress", "reply")),
}


@dataclass(frozen=True)
class Need:
    flow: str
    message: str
    key: str


def pattern(name: str, service: str) -> str:
    """The key a builder gives for any id (its own instances for the spine queryables of a service)."""
    builder = getattr(keys, name)
    if name in ("service_info", "service_trace") and service != auth.TOOLS:
        return builder(service, keys.ANY).expr
    parameters = inspect.signature(builder).parameters.items()
    required = [p for p, v in parameters if v.default is inspect.Parameter.empty]
    return builder(**dict.fromkeys(required, keys.ANY)).expr


def needs_of(role: str) -> set[Need]:
    """Everything ``role`` does on the bus, from the process layout and the runtime every service shares."""
    found: set[Need] = set()

    def add(use: str, key: str) -> None:
        found.update(Need(flow, message, key) for flow, message in NEEDS[use])

    if role == auth.TOOLS:
        for name in LAYOUT.tools.requests:
            add("requests", pattern(name, role))
        for name in LAYOUT.tools.subscribes:
            add("subscribes", pattern(name, role))
        found.add(Need("ingress", "liveliness_query", keys.service_token().expr))
        found.add(Need("egress", "liveliness_token", keys.service_token().expr))
        return found
    for spec in (p for p in LAYOUT.service if p.service == role):
        for use in NEEDS:
            for name in getattr(spec, use):
                add(use, pattern(name, role))
        add("requests", keys.service_trace(keys.ANY).expr)  # the runtime forwards traces to the next service
        found.add(Need("ingress", "liveliness_token", keys.service_token(role).expr))
    return found


def grants_of(role: str) -> list[tuple[str, Need]]:
    """``(rule id, grant)`` for every flow, message and key expression the ACL allows ``role``."""
    subjects = {s["id"] for s in ACL["subjects"] if s.get("usernames") == [auth.username(role)]}
    rule_ids = [r for p in ACL["policies"] if set(p["subjects"]) & subjects for r in p["rules"]]
    rules = {r["id"]: r for r in ACL["rules"]}
    return [
        (rid, Need(flow, message, key))
        for rid in rule_ids
        for flow in rules[rid]["flows"]
        for message in rules[rid]["messages"]
        for key in rules[rid]["key_exprs"]
    ]


def same_use(a: Need, b: Need) -> bool:
    return a.flow == b.flow and a.message == b.message


def allowed(role: str, need: Need) -> bool:
    key = zenoh.KeyExpr(need.key)
    return any(same_use(g, need) and zenoh.KeyExpr(g.key).includes(key) for _, g in grants_of(role))


def test_deny_by_default_and_allow_rules_only() -> None:
    assert ACL["enabled"] is True and ACL["default_permission"] == "deny"
    assert {r["permission"] for r in ACL["rules"]} == {"allow"}
    ids = [r["id"] for r in ACL["rules"]]
    assert len(ids) == len(set(ids))
    referenced = {r for p in ACL["policies"] for r in p["rules"]}
    assert referenced == set(ids), "every rule belongs to a policy and every policy rule exists"


def test_one_subject_per_identity_matched_by_username_only() -> None:
    by_user = {tuple(s["usernames"]): s for s in ACL["subjects"]}
    assert sorted(by_user) == sorted((auth.username(r),) for r in ROLES)
    for subject in ACL["subjects"]:
        conditions = {k for k, v in subject.items() if v and k not in ("id", "usernames")}
        assert not conditions, f"{subject['id']}: only the username identifies a process, not {conditions}"


@pytest.mark.parametrize("role", ROLES)
def test_every_use_of_the_layout_is_allowed(role: str) -> None:
    missing = sorted(f"{n.flow} {n.message} {n.key}" for n in needs_of(role) if not allowed(role, n))
    assert not missing, f"{auth.username(role)} lacks: {missing}"


@pytest.mark.parametrize("role", ROLES)
def test_every_grant_serves_a_use_of_the_layout(role: str) -> None:
    needs = needs_of(role)
    stray = sorted(
        f"{rid}: {g.flow} {g.message} {g.key}"
        for rid, g in grants_of(role)
        if not any(same_use(n, g) and zenoh.KeyExpr(g.key).intersects(zenoh.KeyExpr(n.key)) for n in needs)
    )
    assert not stray, f"{auth.username(role)} is granted what it does not use: {stray}"


@pytest.mark.parametrize(
    ("role", "need"),
    [
        ("notifications", Need("ingress", "declare_queryable", keys.calc_run().expr)),
        ("notifications", Need("ingress", "put", keys.mission_state("m1").expr)),
        ("calculation", Need("ingress", "put", keys.mission_state("m1").expr)),
        ("sim_vehicle", Need("ingress", "put", keys.vehicle_state("1").expr)),
        ("measurement", Need("ingress", "query", keys.vehicle_cmd("1").expr)),
        ("definition", Need("ingress", "liveliness_token", keys.service_token("calculation", "main").expr)),
        ("definition", Need("ingress", "declare_queryable", keys.service_info("calculation", "main").expr)),
        (auth.TOOLS, Need("ingress", "query", keys.vehicle_cmd("1").expr)),
        (auth.TOOLS, Need("ingress", "put", keys.vehicle_telemetry("1", "position").expr)),
        (auth.TOOLS, Need("ingress", "declare_queryable", keys.service_info("definition", "main").expr)),
    ],
)
def test_what_an_identity_must_not_do(role: str, need: Need) -> None:
    assert not allowed(role, need)
