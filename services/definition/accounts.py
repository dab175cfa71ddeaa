"""Add users and pilots: ``python -m services.definition.accounts add --role pilot --id p1 [--name NAME]``.

Prints the new token once (only its hash is stored). The database is the service's
(``MDS_DEFINITION__DATABASE`` or ``<state_dir>/definition/missions.sqlite3``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from services.definition.access import ROLES, create_actor
from services.definition.repository import SqliteRepository
from shared.config import load_settings
from shared.errors import MdsError

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m services.definition.accounts", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    add = sub.add_parser("add", help="add a user or a pilot and print their token")
    add.add_argument("--role", choices=ROLES, required=True)
    add.add_argument("--id", required=True)
    add.add_argument("--name", default="")
    sub.add_parser("list", help="list users and pilots")
    args = parser.parse_args(argv)
    try:
        settings = load_settings()
        repo = SqliteRepository(
            settings.definition.database or settings.state_dir / "definition" / "missions.sqlite3"
        )
    except (MdsError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        if args.command == "add":
            token = create_actor(repo, args.id, args.role, args.name)
            # the token alone on stdout (scripts read it), what it is on stderr
            print(f"added {args.role} {args.id!r}; their token follows, shown this once (only its hash is "
                  "kept); they send it as 'Authorization: Bearer <token>'", file=sys.stderr)
            print(token)
        else:
            for role in ROLES:
                for actor in repo.actors(role):
                    print(f"{actor.role}\t{actor.id}\t{actor.display_name}")
    except MdsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    finally:
        repo.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
