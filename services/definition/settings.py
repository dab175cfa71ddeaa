"""The definition service's settings: the ``[definition]`` section of the shared MDS configuration.

They live in :class:`shared.config.DefinitionSettings` with every other section (``deploy/mds.toml``,
``MDS_DEFINITION__<KEY>`` environment variables). :func:`definition_settings` reads them the way
``load_settings().definition`` does, with keyword overrides for tests.
"""

from __future__ import annotations

from typing import Any

from shared.config import DefinitionSettings as _DefinitionSection
from shared.config import load_settings
from shared.errors import ConfigError

__all__ = ["DefinitionSettings", "definition_settings"]


def definition_settings(**overrides: Any) -> _DefinitionSection:
    """The ``[definition]`` settings in effect (file, then environment), with ``overrides`` on top."""
    current = load_settings().definition
    if not overrides:
        return current
    try:
        return _DefinitionSection.model_validate({**current.model_dump(), **overrides})
    except ValueError as exc:
        raise ConfigError(f"invalid definition settings: {exc}") from None


DefinitionSettings = definition_settings
"""Kept for callers that built the former ``MDS_DEFINITION__*`` settings class: ``DefinitionSettings()``
still reads the environment. New code uses ``load_settings().definition``."""
