"""The one codec: message models to zenoh payload bytes and encoding, and back.

A payload travels as JSON with encoding ``application/json;<schema id>``. Decoding checks the schema id
first, so a message of another type or version is told apart from a malformed one.
"""

from __future__ import annotations

from typing import TypeVar

from pydantic import ValidationError

from shared.errors import MessageError
from shared.messages.base import MdsMessage

__all__ = ["JSON", "decode", "decode_any", "encode", "encoding_of"]

M = TypeVar("M", bound=MdsMessage)

JSON = "application/json"


def encoding_of(model: type[MdsMessage]) -> str:
    """The zenoh encoding string of a model: ``application/json;mds.Name/1``."""
    return f"{JSON};{model.SCHEMA}"


def encode(message: MdsMessage) -> tuple[bytes, str]:
    """Serialise a message to ``(payload, encoding)``."""
    if not type(message).SCHEMA:
        raise TypeError(f"{type(message).__qualname__} has no SCHEMA id and cannot go on the bus")
    return message.model_dump_json().encode(), encoding_of(type(message))


def decode(model: type[M], payload: bytes, encoding: str | None, key_expr: str) -> M:
    """Validate ``payload`` as ``model``; raise :class:`MessageError` naming the key and the problem."""
    if encoding:
        base, _, schema = encoding.partition(";")
        if base != JSON:
            raise MessageError(key_expr, model.SCHEMA, f"encoding {encoding!r} where {JSON} was expected")
        if schema and schema != model.SCHEMA:
            raise MessageError(key_expr, model.SCHEMA, f"schema {schema} where {model.SCHEMA} was expected")
    try:
        return model.model_validate_json(payload)
    except ValidationError as exc:
        problems = "; ".join(
            f"{'.'.join(str(p) for p in err['loc']) or '<root>'}: {err['msg']}" for err in exc.errors()[:5]
        )
        raise MessageError(key_expr, model.SCHEMA, problems) from None


def decode_any(payload: bytes, encoding: str | None, key_expr: str) -> MdsMessage:
    """Decode a payload by the schema id in its encoding (for recorders that take every message type)."""
    from shared.messages.base import message_types

    base, _, schema = (encoding or "").partition(";")
    model = message_types().get(schema)
    if base != JSON or model is None:
        raise MessageError(key_expr, schema or "?", f"no known MDS schema in encoding {encoding!r}")
    return decode(model, payload, encoding, key_expr)
