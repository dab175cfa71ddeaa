"""The REST API against its own OpenAPI document (schemathesis, bounded): every answer has a status the
document lists for that operation, the content type and body schema it says, and never a server error;
OPTIONS lists the methods; a shape's ``kind`` is required in the document as it is in the API."""

from __future__ import annotations

import pytest
import schemathesis
from hypothesis import HealthCheck, given, settings
from schemathesis.checks import (
    content_type_conformance,
    not_a_server_error,
    response_headers_conformance,
    response_schema_conformance,
    status_code_conformance,
)

from services.definition.access import Actor
from services.definition.samples import template_mission
from services.definition.web.service import create_app
from shared.config import DefinitionSettings

CHECKS = [not_a_server_error, status_code_conformance, content_type_conformance,
          response_headers_conformance, response_schema_conformance]
EXAMPLES = 10
"""Examples per operation (and per generation mode): about 700 calls in all."""


def test_every_answer_is_one_the_document_lists(world) -> None:
    alice = Actor("alice", "user", "Alice")
    world.missions.create(alice, template_mission())  # mission paths meet one that exists, too
    app = create_app(world.missions, DefinitionSettings(max_body_bytes=64 * 1024))
    schema = schemathesis.openapi.from_asgi("/openapi.json", app)
    headers = {"Authorization": f"Bearer {world.tokens['alice']}"}
    operations = [result.ok() for result in schema.get_all_operations()]
    assert len(operations) >= 25, [op.label for op in operations]
    failures = []
    for operation in operations:

        @given(case=operation.as_strategy())
        @settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck),
                  derandomize=True, database=None)
        def check(case) -> None:
            case.call_and_validate(headers=headers, checks=CHECKS)

        try:
            check()
        except Exception as exc:  # collected: one report for every operation at fault
            failures.append(f"{operation.label}: {str(exc)[:1200]}")
    assert not failures, "\n\n".join(failures)


@pytest.mark.parametrize(("path", "allow"), [
    ("/api/missions", "GET, OPTIONS, POST"),
    ("/api/missions/m-1", "GET, OPTIONS, PUT"),
    ("/api/missions/m-1/approve", "OPTIONS, POST"),
    ("/api/pilot/inbox/n-1/ack", "OPTIONS, POST"),
])
def test_options_and_405_say_which_methods_a_path_has(client, path: str, allow: str) -> None:
    answer = client.options(path)
    assert answer.status_code == 204 and answer.headers["Allow"] == allow
    wrong = client.delete(path)
    assert wrong.status_code == 405 and wrong.headers["Allow"] == allow
    assert client.options("/api/nothing-here").status_code == 404


def test_the_document_requires_what_the_api_requires(client) -> None:
    document = client.get("/openapi.json").json()
    defs = document["components"]["schemas"]
    for name in ("PointShape", "CylinderShape", "PyramidShape", "NormalStrategy", "ConstantTiltYawStrategy"):
        assert "kind" in defs[name]["required"], name
    assert document["components"]["securitySchemes"]["HTTPBearer"]["scheme"] == "bearer"
    approve = document["paths"]["/api/missions/{mission_id}/approve"]["post"]
    assert {"401", "404", "409", "422", "503"} <= set(approve["responses"]), approve["responses"].keys()
    assert approve["security"] == [{"HTTPBearer": []}]
    assert not any(p["name"].lower() == "authorization" for p in approve.get("parameters", []))
