"""Process entry point: `python -m services.sim_vehicle` (or `mds run sim_vehicle`)."""

from __future__ import annotations

from collections.abc import Sequence

from services.sim_vehicle.service import SERVICE, attach, build_parser, describe
from shared.runtime import run_service

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    return run_service(SERVICE, argv, attach, describe, parser=build_parser())


if __name__ == "__main__":
    raise SystemExit(main())
