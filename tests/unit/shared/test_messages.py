"""Message models: frozen, strict, versioned, JSON-safe, schemas exportable and held by snapshots."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import pytest
from pydantic import ValidationError

import shared.messages  # noqa: F401  (registers every model)
from shared.messages import MdsMessage, ServiceInfoRequest, TraceRequest, inline_refs, message_types

SNAPSHOTS = Path(__file__).parent / "schema_snapshots"


def test_registry_ids_are_well_formed_and_unique() -> None:
    types = message_types()
    assert types, "no message registered"
    for schema_id, model in types.items():
        name, _, version = schema_id.partition("/")
        assert name.startswith("mds.") and version.isdigit(), schema_id
        assert schema_id == model.SCHEMA


@pytest.mark.parametrize("schema_id", sorted(message_types()))
def test_models_are_frozen_strict_and_nan_free(schema_id: str) -> None:
    model = message_types()[schema_id]
    config = model.model_config
    assert config.get("frozen") is True
    assert config.get("extra") == "forbid"
    assert config.get("allow_inf_nan") is False


def test_frozen_instance_cannot_change() -> None:
    request = TraceRequest(trace_id="a", route=["definition"])
    with pytest.raises(ValidationError):
        request.trace_id = "b"  # type: ignore[misc]


def test_unknown_field_and_nan_are_refused() -> None:
    with pytest.raises(ValidationError, match="extra"):
        TraceRequest.model_validate({"trace_id": "a", "route": ["x"], "surprise": 1})
    with pytest.raises(ValidationError, match="hop_timeout_s"):
        TraceRequest(trace_id="a", route=["x"], hop_timeout_s=math.nan)


def test_duplicate_schema_id_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="used by both"):

        class Clash(MdsMessage):
            SCHEMA = "mds.TraceRequest/1"


def test_bad_schema_id_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="must look like"):

        class Bad(MdsMessage):
            SCHEMA = "TraceRequest"


def test_inline_refs_removes_every_ref() -> None:
    schema = TraceRequest.json_schema()
    text = json.dumps(schema)
    assert "$ref" not in text and "$defs" not in text
    assert schema["properties"]["hops"]["items"]["properties"]["pid"]["type"] == "integer"
    assert schema["$id"] == "mds.TraceRequest/1"


def test_inline_refs_refuses_recursion() -> None:
    recursive = {"$defs": {"N": {"properties": {"next": {"$ref": "#/$defs/N"}}}}, "$ref": "#/$defs/N"}
    with pytest.raises(ValueError, match="recursive"):
        inline_refs(recursive)


def test_empty_request_round_trips() -> None:
    assert (
        ServiceInfoRequest.model_validate_json(ServiceInfoRequest().model_dump_json()) == ServiceInfoRequest()
    )


@pytest.mark.parametrize("schema_id", sorted(message_types()))
def test_schema_snapshot(schema_id: str) -> None:
    """A model whose schema changed must bump its version: the snapshot of each version is kept.

    Set MDS_UPDATE_SNAPSHOTS=1 to write snapshots for new schema ids (never to overwrite one).
    """
    path = SNAPSHOTS / f"{schema_id.replace('/', '.v')}.json"
    current = message_types()[schema_id].json_schema()
    if not path.exists():
        if os.environ.get("MDS_UPDATE_SNAPSHOTS") == "1":
            SNAPSHOTS.mkdir(exist_ok=True)
            path.write_text(json.dumps(current, indent=2, sort_keys=True) + "\n")
            return
        pytest.fail(f"no schema snapshot for {schema_id}: run with MDS_UPDATE_SNAPSHOTS=1 to record it")
    recorded = json.loads(path.read_text())
    assert current == recorded, (
        f"{schema_id} changed its schema: bump the version in SCHEMA (old readers would misread it)"
    )
