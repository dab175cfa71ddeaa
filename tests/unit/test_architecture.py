"""Architecture rules held by walking the source: pure cores, one zenoh module, honest ``__all__``."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# Modules allowed to touch zenoh (directly or through the zenoh bus): adapters and process entry points.
BUS_EDGE = {
    "shared.bus.zenoh_bus",
    "shared.bus.router",
    "shared.runtime",
    "shared.supervisor",
    "shared.cli",
    "shared.demo",
}
EDGE_LIBRARIES = ("zenoh", "fastapi", "uvicorn", "starlette")
EDGE_MODULES = ("shared.bus.zenoh_bus", "shared.runtime")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def project_modules() -> dict[str, Path]:
    found = {}
    for top in ("shared", "services"):
        for path in (ROOT / top).rglob("*.py"):
            if "_deploy" not in path.parts:
                found[module_name(path)] = path
    return found


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names |= {f"{node.module}.{alias.name}" for alias in node.names}
    return names


def is_edge(name: str) -> bool:
    if name in BUS_EDGE:
        return True
    last = name.rsplit(".", 1)[-1]
    return name.startswith("services.") and last in ("service", "__main__")


MODULES = project_modules()


@pytest.mark.parametrize("name", sorted(n for n in MODULES if not is_edge(n)))
def test_pure_modules_never_reach_zenoh_or_a_web_framework(name: str) -> None:
    """Walk the project imports transitively from a pure module; none may lead to the bus edge."""
    seen: set[str] = set()
    stack = [name]
    while stack:
        current = stack.pop()
        if current in seen:
            continue
        seen.add(current)
        for imported in imports_of(MODULES[current]):
            top = imported.split(".")[0]
            assert top not in EDGE_LIBRARIES, f"{name} reaches {imported} (via {current})"
            assert not any(imported == e or imported.startswith(e + ".") for e in EDGE_MODULES), (
                f"{name} reaches the bus edge {imported} (via {current})"
            )
            if imported in MODULES:
                stack.append(imported)


@pytest.mark.parametrize("name", sorted(MODULES))
def test_dunder_all_names_exist(name: str) -> None:
    module = importlib.import_module(name)
    exported = getattr(module, "__all__", None)
    if exported is None:
        assert name == "services" or (name.startswith("services.") and name.count(".") == 1), (
            f"{name} has no __all__"
        )
        return
    missing = [n for n in exported if not hasattr(module, n)]
    assert not missing, f"{name}.__all__ names undefined {missing}"
    assert sorted(exported) == sorted(set(exported)), f"{name}.__all__ repeats a name"


def test_key_strings_appear_only_in_keys_module() -> None:
    """No key expression literal outside shared/bus/keys.py (tests excepted)."""
    offenders = []
    for name, path in MODULES.items():
        if name == "shared.bus.keys":
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Constant)
                and isinstance(node.value, str)
                and node.value.startswith("mds/")
            ):
                offenders.append(f"{name}: {node.value!r}")
    assert not offenders, offenders
