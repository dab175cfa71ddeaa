"""Where MDS finds its packaged deployment files (config, process layout, router config)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["deploy_dir"]


def deploy_dir() -> Path:
    """The ``deploy/`` folder: packaged into the wheel as ``shared/_deploy``, or beside the source tree."""
    here = Path(__file__).resolve().parent
    for candidate in (here / "_deploy", here.parent / "deploy"):
        if (candidate / "mds.toml").is_file():
            return candidate
    raise FileNotFoundError(f"deploy/mds.toml not found beside {here} (broken installation?)")
