"""Base class of every message that crosses the bus or is written to disk."""

from __future__ import annotations

import copy
from typing import Any, ClassVar

from pydantic import BaseModel, ConfigDict

__all__ = ["MdsMessage", "inline_refs", "message_types"]

_REGISTRY: dict[str, type[MdsMessage]] = {}


class MdsMessage(BaseModel):
    """A frozen, strictly validated pydantic model with a versioned schema id.

    Subclasses set ``SCHEMA = "mds.<Name>/<version>"``. The id travels in the zenoh encoding
    (``application/json;mds.Name/1``) and names the MCAP channel schema, so a receiver can tell a
    message of another version from a malformed one. Bump the version on any change that an old
    reader would misread; the schema snapshot test fails until you do.

    Units are in field names (``_m``, ``_s``, ``_deg``...) or stated once in the class docstring.
    Unknown values are ``None``, never NaN (NaN does not survive JSON).
    """

    model_config = ConfigDict(
        frozen=True,
        extra="forbid",
        allow_inf_nan=False,
        validate_default=True,
        populate_by_name=False,
    )

    SCHEMA: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)

    @classmethod
    def __pydantic_init_subclass__(cls, **kwargs: Any) -> None:
        super().__pydantic_init_subclass__(**kwargs)
        schema = cls.__dict__.get("SCHEMA")
        if not schema:
            return  # an abstract intermediate class or a nested value type
        name, _, version = schema.partition("/")
        if not name.startswith("mds.") or not version.isdigit():
            raise TypeError(f"{cls.__qualname__}.SCHEMA must look like 'mds.Name/1', got {schema!r}")
        other = _REGISTRY.get(schema)
        if other is not None and other.__qualname__ != cls.__qualname__:
            raise TypeError(f"schema id {schema} is used by both {other.__qualname__} and {cls.__qualname__}")
        _REGISTRY[schema] = cls

    @classmethod
    def json_schema(cls) -> dict[str, Any]:
        """JSON Schema of the model with every ``$ref`` inlined (Foxglove does not resolve ``$ref``)."""
        schema = inline_refs(cls.model_json_schema(mode="serialization"))
        schema["$id"] = cls.SCHEMA
        return schema


def message_types() -> dict[str, type[MdsMessage]]:
    """Every registered message model by schema id (import :mod:`shared.messages` first)."""
    return dict(sorted(_REGISTRY.items()))


def inline_refs(schema: dict[str, Any]) -> dict[str, Any]:
    """Return a copy of a JSON Schema with local ``#/$defs/...`` references replaced by their targets.

    Recursive models cannot be inlined; they raise ``ValueError`` naming the cycle.
    """
    defs = schema.get("$defs", {})

    def resolve(node: Any, stack: tuple[str, ...]) -> Any:
        if isinstance(node, dict):
            ref = node.get("$ref")
            if isinstance(ref, str) and ref.startswith("#/$defs/"):
                name = ref.removeprefix("#/$defs/")
                if name in stack:
                    raise ValueError(f"recursive schema cannot be inlined: {' -> '.join((*stack, name))}")
                target = resolve(copy.deepcopy(defs[name]), (*stack, name))
                extra = {k: resolve(v, stack) for k, v in node.items() if k != "$ref"}
                return {**target, **extra}
            return {k: resolve(v, stack) for k, v in node.items() if k != "$defs"}
        if isinstance(node, list):
            return [resolve(v, stack) for v in node]
        return node

    inlined: dict[str, Any] = resolve(schema, ())  # a dict resolves to a dict
    return inlined
