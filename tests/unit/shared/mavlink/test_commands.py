"""The type stub of shared.mavlink.commands against the enum pymavlink makes at import time."""

from __future__ import annotations

import ast
from pathlib import Path

from shared.mavlink import commands
from shared.mavlink.commands import MavCmd

STUB = Path(commands.__file__).with_suffix(".pyi")


def stub_members() -> list[str]:
    tree = ast.parse(STUB.read_text())
    (cls,) = [n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "MavCmd"]
    return [t.id for n in cls.body if isinstance(n, ast.Assign) for t in n.targets if isinstance(t, ast.Name)]


def test_every_member_the_stub_names_is_a_mav_cmd_of_the_dialect() -> None:
    named = stub_members()
    assert named, "the stub names no member"
    missing = [n for n in named if n not in MavCmd.__members__]
    assert not missing, f"commands.pyi names commands pymavlink's common dialect does not have: {missing}"
    assert len(named) == len(set(named)), "commands.pyi names a member twice"
