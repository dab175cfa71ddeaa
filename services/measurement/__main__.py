"""Process entry point: `python -m services.measurement` (or `mds run measurement`)."""

from __future__ import annotations

from collections.abc import Sequence

from services.measurement.service import SERVICE, attach, build_parser, describe
from shared.runtime import run_service

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    return run_service(SERVICE, argv, attach, describe, parser=build_parser())


if __name__ == "__main__":
    raise SystemExit(main())
