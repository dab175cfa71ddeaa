"""Bus identities of one MDS deployment: a zenoh username per service, random passwords, private files.

The router of ``mds up`` authenticates every session by user/password (zenoh ``transport.auth.usrpwd``)
and applies ``deploy/zenoh-acl.json5`` by username, so a process can only publish, subscribe, serve and
ask on the keys its service needs. Usernames are :func:`username` of the service (``mds-definition``, ...)
and ``mds-tools`` for the command-line tools and the supervisor. Passwords are drawn afresh for every
``mds up`` and written only to files readable by their owner alone (mode 0600, in a 0700 folder): the
router's dictionary (``user:password`` per line) and the tools' own line.
"""

from __future__ import annotations

import os
import secrets
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path

from shared.errors import ConfigError

__all__ = [
    "TOOLS",
    "dictionary_text",
    "generate_passwords",
    "read_credentials",
    "username",
    "write_private",
]

TOOLS = "tools"
"""The role of ``mds status``, ``mds trace``, ``mds demo`` and the supervisor: they observe, never command."""

_PREFIX = "mds-"


def username(role: str) -> str:
    """The zenoh username of a service (or of :data:`TOOLS`): ``mds-<role>``."""
    if not role or ":" in role or any(c.isspace() for c in role):
        raise ValueError(f"invalid bus role {role!r}: no colon or white space")
    return _PREFIX + role


def generate_passwords(roles: Iterable[str]) -> dict[str, str]:
    """``{username: password}`` for each distinct role; 192 random bits each, URL-safe characters."""
    return {username(role): secrets.token_urlsafe(24) for role in dict.fromkeys(roles)}


def dictionary_text(passwords: Mapping[str, str]) -> str:
    """The router's dictionary file: one ``user:password`` per line."""
    return "".join(f"{user}:{password}\n" for user, password in passwords.items())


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
