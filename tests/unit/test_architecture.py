"""Architecture rules held by walking the source: layers, edge libraries in their edge modules, pure
cores, honest ``__all__``."""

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


def imports_in(source: str, module: str, is_package: bool = False) -> set[str]:
    """Every module (and ``module.name``) the source of ``module`` imports, relative imports resolved."""
    names: set[str] = set()
    package = module if is_package else module.rpartition(".")[0]
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                parts = package.split(".")
                base = parts[: len(parts) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            names.add(target)
            names |= {f"{target}.{alias.name}" for alias in node.names}
    return names


def imports_of(path: Path) -> set[str]:
    return imports_in(path.read_text(), module_name(path), path.name == "__init__.py")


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


# --- layers -------------------------------------------------------------------------------------------
# services.X imports only services.X and shared; shared never imports services; the libraries at the edge
# of the system only in the modules that are that edge.
EDGE_LIBRARY_MODULES = {
    "zenoh": {"shared.bus.zenoh_bus", "shared.bus.router"},
    "pymavlink": {"services.drone_interface.link", "services.measurement.mavlink_camera",
                  "services.sim_vehicle.mavlink_link", "services.sim_vehicle.mission_protocol",
                  "services.sim_vehicle.vehicle", "shared.mavlink.camera_messages",
                  "shared.mavlink.commands"},
    "mavsdk": set(),
    "fastapi": {"services.definition.web.service"},
    "uvicorn": {"services.definition.web.service"},
    "starlette": {"services.definition.web.service"},
}
TOP_LAYER = {"shared.cli", "shared.demo"}
"""The command line and the demo drive every service: the top floor, though they still live in shared/
(issue 17 item 2 moves them out)."""
KNOWN_CROSSINGS = {
    # definition renders camera previews with the onboard controller's renderer (issue 17 item 2)
    ("services.definition.web.preview", "services.measurement"),
    # the onboard controller and its previews use the calculation's mission geometry and pipeline
    ("services.measurement.controller", "services.calculation"),
    ("services.measurement.preview", "services.calculation"),
    ("services.measurement.scene", "services.calculation"),
    ("services.measurement.sensors", "services.calculation"),
    # measurements replayed from a recording read it with the drone interface's reader
    ("services.measurement.from_recording", "services.drone_interface"),
}
"""Crossings that break the rules today, each named: the list may only shrink (a fixed one must go)."""


def layer_violations(module: str, imported: set[str]) -> set[tuple[str, str]]:
    """(module, what it may not import: a service package or an edge library) for one module's imports."""
    found = set()
    for name in imported:
        top = name.split(".")[0]
        if top in EDGE_LIBRARY_MODULES and module not in EDGE_LIBRARY_MODULES[top]:
            found.add((module, top))
        if not name.startswith("services.") or module in TOP_LAYER:
            continue
        target = ".".join(name.split(".")[:2])
        own_service = ".".join(module.split(".")[:2])
        if module.startswith("shared") or (module.startswith("services.") and target != own_service):
            found.add((module, target))
    return found


def test_the_layer_rules_catch_a_planted_violation() -> None:
    """The rules themselves, on planted sources (so that an architecture test that guards nothing fails)."""
    def check(module: str, source: str) -> set[tuple[str, str]]:
        return layer_violations(module, imports_in(source, module))

    assert check("services.sim_vehicle.geo", "import services.calculation.prediction.autopilot") == {
        ("services.sim_vehicle.geo", "services.calculation")}
    assert check("services.sim_vehicle.geo", "from services.definition import repository") == {
        ("services.sim_vehicle.geo", "services.definition")}
    assert check("services.calculation.geometry", "from pymavlink import mavutil") == {
        ("services.calculation.geometry", "pymavlink")}
    assert check("shared.geodesy", "from services.calculation import shapes") == {
        ("shared.geodesy", "services.calculation")}
    # relative imports resolve to what they name
    assert check("services.sim_vehicle.geo", "from ..calculation import shapes") == {
        ("services.sim_vehicle.geo", "services.calculation")}
    assert check("services.sim_vehicle.geo", "from . import navigator") == set()
    assert check("services.sim_vehicle.geo", "from shared.geodesy import LocalFrame") == set()


def test_services_import_only_themselves_and_shared_and_edge_libraries_stay_at_the_edge() -> None:
    found = set()
    for name, path in MODULES.items():
        found |= layer_violations(name, imports_of(path))
    # a known crossing is recorded per module and target service (the target's modules may vary)
    new = {(m, t) for m, t in found if (m, t) not in KNOWN_CROSSINGS}
    assert not new, f"imports across the layers: {sorted(new)}"
    stale = KNOWN_CROSSINGS - found
    assert not stale, f"fixed crossings still listed in KNOWN_CROSSINGS (remove them): {sorted(stale)}"
