"""Bus identities of one MDS deployment: a zenoh username per process role, random passwords, private files.

The router of ``mds up`` authenticates every session by user/password (zenoh ``transport.auth.usrpwd``)
and applies the access-control rules (``deploy/zenoh-acl.json5``, rendered by :mod:`shared.bus.acl`) by
username, so a process can only publish, subscribe, serve and ask on the keys it needs. Usernames:

* ``mds-<service>`` (:func:`username`) for a service that is not tied to a vehicle (``mds-definition``);
* ``mds-<service>-<vehicle>`` for a vehicle-scoped one (``mds-sim_vehicle-2``, ``mds-measurement-2``), whose
  rules name only that vehicle's keys, so one vehicle's processes cannot speak for another;
* ``mds-tools`` for the command-line tools and the supervisor.

Passwords are drawn afresh for every ``mds up`` and written only to files readable by their owner alone
(mode 0600, in a 0700 folder): the router's dictionary (``user:password`` per line), the tools' own line,
and one ``<user>.credentials`` file per identity in ``<state_dir>/run/identities/`` that a process started
by hand beside ``mds up`` picks up (:func:`own_identity`). Anyone who can read them is the same OS user as
``mds up``, who could read the dictionary anyway.
"""

from __future__ import annotations

import os
import re
import secrets
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

from shared.config import IDENTITIES_DIR, TOOLS_CREDENTIALS, BusSettings
from shared.errors import ConfigError

__all__ = [
    "TOOLS",
    "dictionary_text",
    "dictionary_users",
    "generate_passwords",
    "identities_dir",
    "identity_file",
    "own_identity",
    "read_credentials",
    "username",
    "write_private",
]

TOOLS = "tools"
"""The role of ``mds status``, ``mds trace``, ``mds demo`` and the supervisor: they observe, never command."""

_PREFIX = "mds-"
_ID = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.\-]{0,127}")


def username(role: str, vehicle: str | None = None) -> str:
    """The zenoh username of a service (or of :data:`TOOLS`): ``mds-<role>``, or ``mds-<role>-<vehicle>``
    for the process of a vehicle-scoped service that belongs to ``vehicle``."""
    if not role or ":" in role or any(c.isspace() for c in role):
        raise ValueError(f"invalid bus role {role!r}: no colon or white space")
    if vehicle is None:
        return _PREFIX + role
    if not _ID.fullmatch(vehicle):
        raise ValueError(f"invalid vehicle id {vehicle!r} for a bus identity")
    return f"{_PREFIX}{role}-{vehicle}"


def generate_passwords(users: Iterable[str]) -> dict[str, str]:
    """``{username: password}`` for each distinct username; 192 random bits each, URL-safe characters."""
    return {user: secrets.token_urlsafe(24) for user in dict.fromkeys(users)}


def dictionary_text(passwords: Mapping[str, str]) -> str:
    """The router's dictionary file: one ``user:password`` per line."""
    return "".join(f"{user}:{password}\n" for user, password in passwords.items())


def dictionary_users(path: Path) -> list[str]:
    """The usernames of a router dictionary file (``user:password`` lines), in file order."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read the router's user dictionary {path}: {exc.strerror}") from None
    entries = (line.strip().partition(":") for line in text.splitlines())
    return [user for user, sep, password in entries if sep and user and password]


def write_private(path: Path, text: str) -> Path:
    """Write ``text`` to ``path`` readable and writable by the owner only (0600, folder 0700), atomically.

    The content goes to a temporary file created 0600 beside ``path`` and is renamed over it, so neither a
    reader nor a wider mode ever sees it half written.
    """
    path.parent.mkdir(mode=0o700, parents=True, exist_ok=True)
    os.chmod(path.parent, 0o700)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent)  # mkstemp creates 0600
    try:
        with os.fdopen(fd, "w") as out:
            out.write(text)
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def read_credentials(path: Path) -> tuple[str, str]:
    """The ``(user, password)`` of a credentials file (its first ``user:password`` line)."""
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read the bus credentials {path}: {exc.strerror}") from None
    for line in text.splitlines():
        user, sep, password = line.strip().partition(":")
        if sep and user and password:
            return user, password
    raise ConfigError(f"the bus credentials file {path} holds no 'user:password' line")


def identities_dir(state_dir: Path) -> Path:
    """Where ``mds up`` keeps one credentials file per identity of its run."""
    return state_dir / IDENTITIES_DIR


def identity_file(state_dir: Path, user: str) -> Path:
    """The credentials file of ``user`` written by ``mds up``: ``run/identities/<user>.credentials``."""
    return identities_dir(state_dir) / f"{user}.credentials"


def own_identity(bus: BusSettings, state_dir: Path, user: str) -> BusSettings:
    """The bus settings a service process connects with when it was not given an identity.

    A process started by ``mds up`` has ``bus.user`` in its environment: kept. So is a credentials file
    named explicitly (``MDS_BUS__CREDENTIALS_FILE``). Otherwise the process takes ``user``'s file of the
    running ``mds up`` (``mds sim --id 2`` beside it is ``mds-sim_vehicle-2``); if that ``mds up`` issued
    identities but not this one, :class:`ConfigError` names it (its messages would all be dropped); with no
    ``mds up`` access control at all, the process connects unauthenticated, never as the tools.
    """
    if bus.user is not None or bus.password is not None:
        return bus
    if bus.credentials_file is not None and bus.credentials_file != state_dir / TOOLS_CREDENTIALS:
        return bus
    own = identity_file(state_dir, user)
    if own.is_file():
        return bus.model_copy(update={"credentials_file": own})
    files = identities_dir(state_dir).glob("*.credentials")
    issued = sorted(p.name.removesuffix(".credentials") for p in files)
    if issued:
        family = [u for u in issued if u.startswith(user.rsplit("-", 1)[0] + "-")] or issued
        raise ConfigError(
            f"no bus identity {user} in the running `mds up` (it issued {', '.join(family)}): its router "
            f"would drop every message of this process. For another vehicle, add its id to [supervisor] "
            f"extra_vehicles (MDS_SUPERVISOR__EXTRA_VEHICLES) and restart `mds up`; or give this process an "
            f"identity with MDS_BUS__USER and MDS_BUS__PASSWORD"
        )
    return bus.model_copy(update={"credentials_file": None})
