"""REST API: every use case and every lifecycle transition (valid and invalid), access control, bad input."""

from __future__ import annotations

import itertools
import json
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import pytest
from fastapi.testclient import TestClient

from services.definition.errors import UnavailableError
from services.definition.lifecycle import MissionState
from shared.errors import NoResponderError

# the route of each action, who performs it and its body
ROUTES = {
    "generate": ("generate", "alice", None),
    "approve": ("approve", "alice", {"pilot_id": "p1", "scheduled_date": "2030-05-04"}),
    "cancel": ("cancel", "alice", None),
    "accept": ("accept", "p1", None),
    "decline": ("decline", "p1", None),
    "start_flight": ("start", "p1", None),
    "end": ("end", "p1", None),
}
PATH_TO = {  # the shortest sequence of actions that brings a new mission to each state
    "DRAFT": [],
    "CALCULATED": ["generate"],
    "APPROVED": ["generate", "approve"],
    "ACCEPTED": ["generate", "approve", "accept"],
    "DECLINED": ["generate", "approve", "decline"],
    "FLYING": ["generate", "approve", "accept", "start_flight"],
    "END": ["generate", "approve", "accept", "start_flight", "end"],
    "CANCELLED": ["cancel"],
}


def create(client: TestClient, world: Any, spec: dict[str, Any], who: str = "alice") -> dict[str, Any]:
    response = client.post("/api/missions", json=spec, headers=world.auth(who))
    assert response.status_code == 201, response.text
    return response.json()


def act(client: TestClient, world: Any, mission_id: str, action: str, **kw: Any) -> Any:
    path, who, body = ROUTES[action]
    who = kw.pop("who", who)
    return client.post(f"/api/missions/{mission_id}/{path}", json=body, headers={**world.auth(who), **kw})


def mission_in(client: TestClient, world: Any, spec: dict[str, Any], state: str) -> dict[str, Any]:
    mission = create(client, world, spec)
    for action in PATH_TO[state]:
        response = act(client, world, mission["id"], action)
        assert response.status_code == 200, (action, response.text)
    mission = client.get(f"/api/missions/{mission['id']}", headers=world.auth("alice")).json()
    assert mission["state"] == state
    return mission


# ------------------------------------------------------------------------------------------- use cases


def test_define_read_list(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    mission = create(client, world, spec_json)
    assert mission["state"] == "DRAFT" and mission["version"] == 1 and mission["owner_id"] == "alice"
    assert mission["spec"]["takeoff"] == spec_json["takeoff"]
    got = client.get(f"/api/missions/{mission['id']}", headers=world.auth("alice"))
    assert got.status_code == 200 and got.headers["etag"] == '"1"'
    listed = client.get("/api/missions", headers=world.auth("alice")).json()
    assert [m["id"] for m in listed] == [mission["id"]]


def test_generate_stores_plan_and_duration(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    mission = mission_in(client, world, spec_json, "CALCULATED")
    assert mission["calculated"] and mission["estimated_duration_s"] == pytest.approx(61.5)
    # the calculation gets the repository id, so every product (plans, uploads, recordings) carries it
    assert world.calculator.calls[0].mission.id == mission["id"]
    calc = client.get(f"/api/missions/{mission['id']}/calc", headers=world.auth("alice")).json()
    assert len(calc["flight_plan"]["waypoints"]) == 3


def test_generate_without_calculation_service_fails_clearly(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    world.calculator.fail = UnavailableError(f"calculation failed: {NoResponderError('mds/calc/run')}")
    mission = create(client, world, spec_json)
    response = act(client, world, mission["id"], "generate")
    assert response.status_code == 503
    assert "no service answers on mds/calc/run" in response.json()["message"]
    after = client.get(f"/api/missions/{mission['id']}", headers=world.auth("alice")).json()
    assert after["state"] == "DRAFT" and after["version"] == 1


def test_modify_returns_to_draft_and_needs_the_version(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission = mission_in(client, world, spec_json, "CALCULATED")
    changed = {**spec_json, "description": "repainted tower"}
    url = f"/api/missions/{mission['id']}"
    assert client.put(url, json=changed, headers=world.auth("alice")).status_code == 428
    stale = client.put(url, json=changed, headers={**world.auth("alice"), "If-Match": '"1"'})
    assert stale.status_code == 409 and "version 2" in stale.json()["message"]
    ok = client.put(
        url, json=changed, headers={**world.auth("alice"), "If-Match": mission_etag(client, world, url)}
    )
    assert ok.status_code == 200, ok.text
    body = ok.json()
    assert (
        body["state"] == "DRAFT"
        and body["spec"]["description"] == "repainted tower"
        and not body["calculated"]
    )
    assert client.get(f"{url}/calc", headers=world.auth("alice")).status_code == 404


def mission_etag(client: TestClient, world: Any, url: str, who: str = "alice") -> str:
    return client.get(url, headers=world.auth(who)).headers["etag"]


def test_clone(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    mission = mission_in(client, world, spec_json, "CALCULATED")
    response = client.post(f"/api/missions/{mission['id']}/clone", headers=world.auth("alice"))
    assert response.status_code == 201
    copy = response.json()
    assert copy["id"] != mission["id"] and copy["state"] == "DRAFT" and copy["spec"] == mission["spec"]
    audit = client.get(f"/api/missions/{copy['id']}/audit", headers=world.auth("alice")).json()
    assert audit[0]["action"] == "clone" and mission["id"] in audit[0]["detail"]


def test_visualise_text_and_downloads(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    mission = mission_in(client, world, spec_json, "CALCULATED")
    base = f"/api/missions/{mission['id']}"
    text = client.get(f"{base}/text", headers=world.auth("alice"))
    assert text.status_code == 200 and "3 waypoints" in text.text and "tower: cylinder" in text.text
    wpl = client.get(f"{base}/mission.waypoints", headers=world.auth("alice"))
    assert wpl.text.startswith("QGC WPL 110") and "attachment" in wpl.headers["content-disposition"]
    plan = client.get(f"{base}/mission.plan", headers=world.auth("alice"))
    assert json.loads(plan.text)["fileType"] == "Plan"
    assert (
        client.get(f"{base}/flight_plan.json", headers=world.auth("alice")).json()["mission_id"]
        == mission["id"]
    )
    assert (
        client.get(f"{base}/measurement_plan.json", headers=world.auth("alice")).json()["total_captures"] == 2
    )
    assert client.get(f"{base}/live", headers=world.auth("alice")).json()["position"] is None


def test_downloads_before_generate_are_404(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    mission = create(client, world, spec_json)
    response = client.get(f"/api/missions/{mission['id']}/mission.waypoints", headers=world.auth("alice"))
    assert response.status_code == 404 and "generate it first" in response.json()["message"]


def test_approve_notifies_the_pilot_with_key_facts(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    pilots = client.get("/api/pilots", headers=world.auth("alice")).json()
    assert [p["id"] for p in pilots] == ["p1", "p2"]
    mission = mission_in(client, world, spec_json, "APPROVED")
    assert mission["pilot_id"] == "p1" and mission["scheduled_date"] == "2030-05-04"
    inbox = client.get("/api/pilot/inbox", headers=world.auth("p1")).json()["notifications"]
    assert len(inbox) == 1
    facts = inbox[0]["facts"]
    assert (
        facts["scheduled_date"] == "2030-05-04" and facts["vehicle_id"] == "sim-1" and facts["flights"] == 1
    )
    assert facts["estimated_duration_s"] == pytest.approx(61.5)
    assert facts["takeoff_latitude_deg"] == spec_json["takeoff"]["latitude_deg"]
    assert client.get("/api/pilot/inbox", headers=world.auth("p2")).json()["notifications"] == []
    # another pilot cannot acknowledge it, nor learn that it exists
    other = client.post(f"/api/pilot/inbox/{inbox[0]['notification_id']}/ack", headers=world.auth("p2"))
    unknown = client.post("/api/pilot/inbox/n-unknown/ack", headers=world.auth("p2"))
    assert other.status_code == unknown.status_code == 404
    assert (other.json()["message"].replace(inbox[0]["notification_id"], "n-unknown")
            == unknown.json()["message"])
    assert len(client.get("/api/pilot/inbox", headers=world.auth("p1")).json()["notifications"]) == 1
    ack = client.post(f"/api/pilot/inbox/{inbox[0]['notification_id']}/ack", headers=world.auth("p1"))
    assert ack.status_code == 204
    world_wait(lambda: client.get("/api/pilot/inbox", headers=world.auth("p1")).json()["notifications"] == [])


def world_wait(predicate: Any, timeout_s: float = 3.0) -> None:
    import time

    deadline = time.monotonic() + timeout_s
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"condition not met within {timeout_s} s")
        time.sleep(0.02)


def test_approve_unknown_pilot_or_bad_date_changes_nothing(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission = mission_in(client, world, spec_json, "CALCULATED")
    url = f"/api/missions/{mission['id']}/approve"
    for body, field in (
        ({"pilot_id": "nobody"}, "pilot_id"),
        ({"pilot_id": "bob"}, "pilot_id"),
        ({"pilot_id": "p1", "scheduled_date": "tomorrow"}, "scheduled_date"),
    ):
        response = client.post(url, json=body, headers=world.auth("alice"))
        assert response.status_code == 422 and field in response.json()["message"]
    after = client.get(f"/api/missions/{mission['id']}", headers=world.auth("alice")).json()
    assert after["state"] == "CALCULATED" and after["version"] == mission["version"]


def test_pilot_full_flow_and_audit(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    mission = mission_in(client, world, spec_json, "END")
    audit = client.get(f"/api/missions/{mission['id']}/audit", headers=world.auth("alice")).json()
    assert [(e["action"], e["actor_id"], e["to_state"]) for e in audit] == [
        ("create", "alice", "DRAFT"),
        ("generate", "alice", "CALCULATED"),
        ("approve", "alice", "APPROVED"),
        ("accept", "p1", "ACCEPTED"),
        ("start_flight", "p1", "FLYING"),
        ("end", "p1", "END"),
    ]
    assert [e["version"] for e in audit] == [1, 2, 3, 4, 5, 6]
    assert all(e["at_unix_s"] > 0 for e in audit)
    assert [e.to_state for e in world.events] == [
        "DRAFT",
        "CALCULATED",
        "APPROVED",
        "ACCEPTED",
        "FLYING",
        "END",
    ]


def test_declined_mission_is_invisible_to_the_pilot_and_can_go_to_another(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission = mission_in(client, world, spec_json, "DECLINED")
    assert client.get(f"/api/missions/{mission['id']}", headers=world.auth("p1")).status_code == 404
    assert client.get("/api/missions", headers=world.auth("p1")).json() == []
    again = client.post(
        f"/api/missions/{mission['id']}/approve", json={"pilot_id": "p2"}, headers=world.auth("alice")
    )
    assert again.status_code == 200 and again.json()["state"] == "APPROVED"
    assert [m["id"] for m in client.get("/api/missions", headers=world.auth("p2")).json()] == [mission["id"]]


# ------------------------------------------------------------------------------ every transition

_BEFORE_FLYING = {"DRAFT", "CALCULATED", "APPROVED", "ACCEPTED", "DECLINED"}
EXPECTED: dict[str, tuple[str, set[str]]] = {
    "modify": ("DRAFT", _BEFORE_FLYING),
    "generate": ("CALCULATED", {"DRAFT"}),
    "approve": ("APPROVED", {"CALCULATED", "DECLINED"}),
    "cancel": ("CANCELLED", _BEFORE_FLYING),
    "accept": ("ACCEPTED", {"APPROVED"}),
    "decline": ("DECLINED", {"APPROVED"}),
    "start_flight": ("FLYING", {"ACCEPTED"}),
    "end": ("END", {"FLYING"}),
}
"""The lifecycle as the paper and the README state it (each action: its target, the states it may start
from), written out here rather than read from the code under test: nothing leaves FLYING but END, END and
CANCELLED are final."""


@pytest.mark.parametrize(
    ("state", "action"), list(itertools.product([s.value for s in MissionState], sorted(ROUTES)))
)
def test_every_action_from_every_state(
    client: TestClient, world: Any, spec_json: dict[str, Any], state: str, action: str
) -> None:
    mission = mission_in(client, world, spec_json, state)
    target_name, start_names = EXPECTED[action]
    target, starts = MissionState(target_name), {MissionState(n) for n in start_names}
    response = act(client, world, mission["id"], action)
    after = client.get(f"/api/missions/{mission['id']}", headers=world.auth("alice")).json()
    pilot_cannot_see = ROUTES[action][1] == "p1" and (mission["pilot_id"] != "p1" or state == "DECLINED")
    if pilot_cannot_see:  # not assigned to the pilot (or declined by them): invisible, so 404
        assert response.status_code == 404, response.text
        assert after["state"] == state and after["version"] == mission["version"]
    elif MissionState(state) in starts:
        assert response.status_code == 200, response.text
        assert after["state"] == target.value and after["version"] == mission["version"] + 1
    else:
        assert response.status_code == 422, response.text
        message = response.json()["message"]
        assert f"cannot go from {state} to {target.value}" in message
        assert after["state"] == state and after["version"] == mission["version"]


@pytest.mark.parametrize("state", [s.value for s in MissionState])
def test_modify_from_every_state(
    client: TestClient, world: Any, spec_json: dict[str, Any], state: str
) -> None:
    mission = mission_in(client, world, spec_json, state)
    url = f"/api/missions/{mission['id']}"
    response = client.put(
        url, json=spec_json, headers={**world.auth("alice"), "If-Match": f'"{mission["version"]}"'}
    )
    if state in EXPECTED["modify"][1]:
        assert response.status_code == 200 and response.json()["state"] == "DRAFT"
        assert response.json()["pilot_id"] is None
    else:
        assert (
            response.status_code == 422 and f"cannot go from {state} to DRAFT" in response.json()["message"]
        )


def test_actions_need_the_right_role(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    approved = mission_in(client, world, spec_json, "APPROVED")
    response = act(client, world, approved["id"], "accept", who="alice")
    assert response.status_code == 403 and "for a pilot" in response.json()["message"]
    response = act(client, world, approved["id"], "cancel", who="p1")
    assert response.status_code == 403
    assert client.post("/api/missions", json=spec_json, headers=world.auth("p1")).status_code == 403


def test_stale_if_match_on_an_action_is_409(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission = create(client, world, spec_json)
    response = act(client, world, mission["id"], "generate", **{"If-Match": '"7"'})
    assert response.status_code == 409
    assert world.calculator.calls == []


def test_concurrent_edits_never_lose_an_update(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission = create(client, world, spec_json)
    url = f"/api/missions/{mission['id']}"

    def edit(k: int) -> int:
        body = {**spec_json, "description": f"edit {k}"}
        return client.put(url, json=body, headers={**world.auth("alice"), "If-Match": '"1"'}).status_code

    with ThreadPoolExecutor(8) as pool:
        codes = sorted(pool.map(edit, range(8)))
    assert codes == [200] + [409] * 7
    final = client.get(url, headers=world.auth("alice")).json()
    assert final["version"] == 2
    audit = client.get(f"{url}/audit", headers=world.auth("alice")).json()
    assert [e["action"] for e in audit] == ["create", "modify"]


# ------------------------------------------------------------------------------------ access control


def test_user_a_can_neither_read_nor_change_user_b_missions(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mine = mission_in(client, world, spec_json, "CALCULATED")
    base = f"/api/missions/{mine['id']}"
    bob = world.auth("bob")
    assert client.get("/api/missions", headers=bob).json() == []
    for path in ("", "/calc", "/text", "/audit", "/mission.waypoints", "/mission.plan", "/live"):
        assert client.get(base + path, headers=bob).status_code == 404, path
    assert client.put(base, json=spec_json, headers={**bob, "If-Match": '"2"'}).status_code == 404
    for path in ("clone", "generate", "cancel"):
        assert client.post(f"{base}/{path}", headers=bob).status_code == 404, path
    assert client.post(f"{base}/approve", json={"pilot_id": "p1"}, headers=bob).status_code == 404
    after = client.get(base, headers=world.auth("alice")).json()
    assert after["version"] == mine["version"] and after["state"] == "CALCULATED"


def test_pilot_sees_only_missions_assigned_to_them(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    assigned = mission_in(client, world, spec_json, "APPROVED")
    other = mission_in(client, world, spec_json, "CALCULATED")
    assert [m["id"] for m in client.get("/api/missions", headers=world.auth("p1")).json()] == [assigned["id"]]
    assert client.get("/api/missions", headers=world.auth("p2")).json() == []
    assert client.get(f"/api/missions/{other['id']}", headers=world.auth("p1")).status_code == 404
    assert client.get(f"/api/missions/{assigned['id']}", headers=world.auth("p2")).status_code == 404
    assert act(client, world, assigned["id"], "accept", who="p2").status_code == 404
    assert (
        client.get(f"/api/missions/{assigned['id']}/mission.waypoints", headers=world.auth("p1")).status_code
        == 200
    )


@pytest.mark.parametrize("header", [None, "Bearer", "Bearer nope", "Basic abc", "Bearer " + "x" * 600])
def test_missing_or_bad_tokens_are_401(client: TestClient, header: str | None) -> None:
    headers = {"Authorization": header} if header else {}
    response = client.get("/api/missions", headers=headers)
    assert response.status_code == 401 and response.headers["www-authenticate"] == "Bearer"


def test_tokens_are_stored_hashed(world: Any) -> None:
    raw = world.repo._db.execute("SELECT token_hash FROM actors").fetchall()
    assert all(len(r[0]) == 64 for r in raw)
    assert not any(token in r[0] for r in raw for token in world.tokens.values())


# --------------------------------------------------------------------------------------- bad input


@pytest.mark.parametrize(
    ("mutate", "field"),
    [
        (lambda s: s["takeoff"].update(latitude_deg=123.0), "takeoff.latitude_deg"),
        (lambda s: s.pop("landing"), "landing"),
        (lambda s: s.update(surprise=1), "surprise"),
        (lambda s: s["inspections"][0]["shape"].update(kind="blob"), "inspections.0.shape"),
        (lambda s: s["inspections"][0]["standoff"].update(min_m=-1), "inspections.0.standoff.min_m"),
        (lambda s: s.update(inspections=[]), "inspections"),
    ],
)
def test_invalid_mission_is_422_naming_the_field_and_nothing_is_stored(
    client: TestClient, world: Any, spec_json: dict[str, Any], mutate: Any, field: str
) -> None:
    bad = json.loads(json.dumps(spec_json))
    mutate(bad)
    response = client.post("/api/missions", json=bad, headers=world.auth("alice"))
    assert response.status_code == 422
    assert field in response.json()["message"], response.json()
    assert client.get("/api/missions", headers=world.auth("alice")).json() == []


def test_malformed_json_is_422(client: TestClient, world: Any) -> None:
    response = client.post(
        "/api/missions",
        content=b"{not json",
        headers={**world.auth("alice"), "Content-Type": "application/json"},
    )
    assert response.status_code == 422


def test_json_nested_thousands_deep_is_422_not_a_server_error(client: TestClient, world: Any) -> None:
    """Within the size limit, 30,000 nested lists overflow a recursive JSON decoder's stack."""
    deep = b'{"id": "m", "takeoff": ' + b"[" * 30_000 + b"]" * 30_000 + b"}"
    response = client.post("/api/missions", content=deep,
                           headers={**world.auth("alice"), "Content-Type": "application/json"})
    assert response.status_code == 422, response.text
    assert "nested too deeply" in response.json()["message"]
    assert client.get("/api/missions", headers=world.auth("alice")).json() == []


def test_oversized_payload_is_413_and_nothing_is_stored(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    big = {**spec_json, "description": "x" * 100_000}
    response = client.post("/api/missions", json=big, headers=world.auth("alice"))
    assert response.status_code == 413

    def chunks() -> Any:
        for _ in range(100):
            yield b" " * 1024

    streamed = client.post(
        "/api/missions", content=chunks(), headers={**world.auth("alice"), "Content-Type": "application/json"}
    )
    assert streamed.status_code == 413
    assert client.get("/api/missions", headers=world.auth("alice")).json() == []


def test_injection_attempts_are_inert(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    evil = "x'); DROP TABLE missions; --<script>alert(1)</script>"
    mission = create(client, world, {**spec_json, "description": evil})
    assert (
        client.get(f"/api/missions/{mission['id']}", headers=world.auth("alice")).json()["spec"][
            "description"
        ]
        == evil
    )
    for path in ("/api/missions/..%2F..%2Fetc", "/api/missions/x'%20OR%201=1--", "/api/missions/%2A"):
        assert client.get(path, headers=world.auth("alice")).status_code in (404, 422), path
    assert client.get("/api/missions", headers=world.auth("alice")).status_code == 200
    page = client.get("/")
    assert "default-src 'self'" in page.headers["content-security-policy"]


def test_openapi_covers_every_use_case(client: TestClient) -> None:
    paths = client.get("/openapi.json").json()["paths"]
    for path in (
        "/api/missions",
        "/api/missions/{mission_id}",
        "/api/missions/{mission_id}/clone",
        "/api/missions/{mission_id}/generate",
        "/api/missions/{mission_id}/approve",
        "/api/missions/{mission_id}/accept",
        "/api/missions/{mission_id}/decline",
        "/api/missions/{mission_id}/start",
        "/api/missions/{mission_id}/end",
        "/api/missions/{mission_id}/cancel",
        "/api/missions/{mission_id}/mission.waypoints",
        "/api/missions/{mission_id}/mission.plan",
        "/api/missions/{mission_id}/text",
        "/api/missions/{mission_id}/audit",
        "/api/pilot/inbox",
        "/api/pilots",
    ):
        assert path in paths, path


def test_schema_and_template_are_served(client: TestClient) -> None:
    schema = client.get("/api/schema/mission").json()
    assert schema["$id"] == "mds.MissionSpec/6" and '"$ref"' not in json.dumps(schema)
    kinds = {
        option["properties"]["kind"]["const"]
        for option in schema["properties"]["inspections"]["items"]["properties"]["shape"]["oneOf"]
    }
    assert {"point", "cylinder", "truncated_cone", "pyramid", "catenary"} <= kinds
    assert client.get("/api/template").json()["id"] == "tower-inspection"
