"""The linters as tests: ``ruff check .`` and ``mypy`` (its files and flags are pyproject.toml's) must
report nothing on the repository. A finding fails with the tool's own output; a tool that is not
installed skips (both are in the ``[test]`` extra)."""

from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def _run(tool: str, *args: str, timeout_s: float) -> None:
    if importlib.util.find_spec(tool) is None:
        pytest.skip(f"{tool} is not installed (pip install -e '.[test]')")
    command = [sys.executable, "-m", tool, *args]
    done = subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=timeout_s, check=False)
    if done.returncode != 0 or done.stderr.strip():
        pytest.fail(
            f"`{' '.join([tool, *args])}` in {ROOT} exited {done.returncode}:\n{done.stdout}{done.stderr}",
            pytrace=False,
        )


def test_ruff_reports_nothing() -> None:
    _run("ruff", "check", ".", timeout_s=120.0)


def test_mypy_reports_nothing() -> None:
    # about a second with its cache (.mypy_cache), some 20 s cold on two cores
    _run("mypy", timeout_s=280.0)
