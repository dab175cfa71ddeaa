"""Measurement fixtures (assignments of example missions, synthetic flights), shared with the other tier."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

_path = Path(__file__).resolve().parents[2] / "support" / "measurement_fixtures.py"
_spec = importlib.util.spec_from_file_location("measurement_fixtures", _path)
assert _spec is not None and _spec.loader is not None
_fixtures = sys.modules.setdefault("measurement_fixtures", importlib.util.module_from_spec(_spec))
_spec.loader.exec_module(_fixtures)

globals().update({name: getattr(_fixtures, name) for name in dir(_fixtures) if not name.startswith("__")})
