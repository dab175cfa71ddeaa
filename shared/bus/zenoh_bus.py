"""The bus on Eclipse Zenoh: the only module of ``shared`` that imports zenoh.

Sessions are opened only in the process that uses them (zenoh's runtime is not fork-safe) and always
closed (an unclosed session keeps a non-daemon thread alive and hangs interpreter exit): use the bus
as a context manager or call :meth:`ZenohBus.close` in ``finally``.
"""

from __future__ import annotations

import json
import logging
import re
import threading
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, TypeVar

import zenoh

from shared.bus import acl
from shared.bus.api import BusStats, Handler, Server
from shared.bus.auth import dictionary_users, read_credentials
from shared.bus.codec import decode, decode_any, encode
from shared.bus.dispatch import Dispatcher, Sample, delivery
from shared.bus.keys import Key, Qos
from shared.config import BusSettings
from shared.errors import BusError, ConfigError, MessageError, NoResponderError, RemoteError, RequestTimeout
from shared.messages.base import MdsMessage

__all__ = ["ZenohBus", "access_control_block", "credentials", "open_bus", "zenoh_config"]

M = TypeVar("M", bound=MdsMessage)
R = TypeVar("R", bound=MdsMessage)

_log = logging.getLogger(__name__)

_ERROR_ENCODING = "text/plain;mds.error"
"""Encoding of the error replies MDS responders send, told apart from zenoh's own (a timeout)."""

_QOS: dict[Qos, dict[str, Any]] = {
    Qos.CONTROL: {
        "congestion_control": zenoh.CongestionControl.BLOCK,
        "priority": zenoh.Priority.INTERACTIVE_HIGH,
        "express": True,
    },
    Qos.TELEMETRY: {
        "congestion_control": zenoh.CongestionControl.DROP,
        "priority": zenoh.Priority.DATA,
        "express": False,
    },
}


def zenoh_config(
    settings: BusSettings,
    *,
    mode: str | None = None,
    listen: list[str] | None = None,
    dictionary_file: Path | None = None,
    access_control: Path | None = None,
) -> zenoh.Config:
    """Zenoh configuration from MDS settings: explicit endpoints, multicast scouting off by default.

    ``mode="router"`` with ``listen`` builds the configuration of the local router process; with
    ``dictionary_file`` (``user:password`` lines) it authenticates every session, and with
    ``access_control`` (a JSON5 file holding an ``access_control`` block) it enforces those rules, rendered
    for the users of the dictionary (:func:`access_control_block`). A client or
    peer authenticates with ``settings.user``/``password``, else with ``settings.credentials_file`` if that
    file exists (see :func:`credentials`).
    """
    mode = mode or settings.mode
    if mode != "router" and (dictionary_file is not None or access_control is not None):
        raise ValueError("a dictionary file and access-control rules configure a router only")
    if dictionary_file is not None and not dictionary_file.is_file():
        raise ConfigError(f"the router's user dictionary {dictionary_file} does not exist")
    config = zenoh.Config()
    if access_control is not None:
        users = dictionary_users(dictionary_file) if dictionary_file is not None else []
        config.insert_json5("access_control", json.dumps(access_control_block(access_control, users)))
    config.insert_json5("mode", json.dumps(mode))
    config.insert_json5("scouting/multicast/enabled", json.dumps(settings.multicast_scouting))
    config.insert_json5("transport/link/tx/lease", json.dumps(settings.lease_ms))
    if mode == "router":
        config.insert_json5(
            "listen/endpoints", json.dumps(listen if listen is not None else settings.router_endpoints)
        )
        if dictionary_file is not None:
            config.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(str(dictionary_file)))
        return config
    if mode == "client":
        config.insert_json5("connect/endpoints", json.dumps(settings.router_endpoints))
    else:  # peer: listen where told, connect to the router endpoints too if any
        config.insert_json5("listen/endpoints", json.dumps(listen if listen is not None else settings.listen))
        config.insert_json5("connect/endpoints", json.dumps(settings.router_endpoints))
    identity = credentials(settings)
    if identity is not None:
        config.insert_json5("transport/auth/usrpwd/user", json.dumps(identity[0]))
        config.insert_json5("transport/auth/usrpwd/password", json.dumps(identity[1]))
    return config


def credentials(settings: BusSettings) -> tuple[str, str] | None:
    """The ``(user, password)`` a client session authenticates with, or None to connect unauthenticated.

    ``settings.user`` and ``settings.password`` (set by ``mds up`` for its children) win; otherwise the
    tools' identity in ``settings.credentials_file``, which exists while an ``mds up`` with ``acl`` runs.
    """
    if settings.user is not None:
        if settings.password is None:
            raise ConfigError(f"bus.user {settings.user!r} has no bus.password (MDS_BUS__PASSWORD)")
        return settings.user, settings.password.get_secret_value()
    if settings.password is not None:
        raise ConfigError("bus.password is set without bus.user (MDS_BUS__USER)")
    if settings.credentials_file is not None and settings.credentials_file.is_file():
        return read_credentials(settings.credentials_file)
    return None


def access_control_block(path: Path, usernames: Iterable[str]) -> dict[str, Any]:
    """The ``access_control`` block of the JSON5 file ``path``, checked to deny by default and rendered for
    the identities ``usernames`` (the ``{vehicle}`` templates, see :mod:`shared.bus.acl`)."""
    try:
        config = zenoh.Config.from_json5(path.read_text())
        block = json.loads(config.get_json("access_control"))
    except OSError as exc:
        raise ConfigError(f"cannot read the access-control rules {path}: {exc.strerror}") from None
    except (zenoh.ZError, ValueError) as exc:
        raise ConfigError(f"invalid access-control rules {path}: {exc}") from None
    if not isinstance(block, dict) or not block.get("enabled") or block.get("default_permission") != "deny":
        raise ConfigError(f"{path}: access_control must be enabled with default_permission \"deny\"")
    try:
        return acl.render(block, usernames)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def open_bus(settings: BusSettings, *, wait_s: float = 10.0) -> ZenohBus:
    """Open a session, retrying while the router is not yet reachable, up to ``wait_s`` seconds."""
    deadline = time.monotonic() + wait_s
    while True:
        try:
            session = zenoh.open(zenoh_config(settings))
            return ZenohBus(session, settings)
        except zenoh.ZError as exc:
            if time.monotonic() >= deadline:
                raise BusError(
                    f"cannot reach the MDS bus at {', '.join(settings.router_endpoints)} within {wait_s:g} s "
                    f"{_as_whom(settings)}(is `mds up` running?): {_zenoh_reason(exc)}"
                ) from None
            time.sleep(0.1)


def _zenoh_reason(exc: Exception) -> str:
    """Zenoh's error text without the Rust source location it ends with
    (``... at /root/.cargo/...rs:447.``)."""
    text = str(exc).strip()
    return re.sub(r"\s+at \S+\.rs:\d+\.?$", "", text).rstrip(" .!") or text


def _as_whom(settings: BusSettings) -> str:
    """How the session tried to authenticate: a router refuses a wrong password like an absent router."""
    if settings.user is not None:
        return f"as {settings.user} "
    identity = credentials(settings)
    if identity is not None:
        return f"as {identity[0]} (from {settings.credentials_file}; stale if no `mds up` runs) "
    return "unauthenticated "


class _Declared:
    """A handle: closes its zenoh entity (and its dispatcher) once, and forgets itself in the bus."""

    def __init__(self, bus: ZenohBus, close: Callable[[], None]) -> None:
        self._bus = bus
        self._close = close
        self._lock = threading.Lock()
        self._closed = False
        bus._handles.append(self)

    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
        try:
            self._close()
        finally:
            if self in self._bus._handles:
                self._bus._handles.remove(self)


class ZenohBus:
    """:class:`~shared.bus.api.Bus` on a zenoh session. Thread-safe."""

    def __init__(self, session: zenoh.Session, settings: BusSettings) -> None:
        self._session = session
        self._settings = settings
        self._handles: list[_Declared] = []
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._lock = threading.Lock()
        self._closed = False
        self.stats = BusStats()

    # -- context manager -------------------------------------------------------------------------
    def __enter__(self) -> ZenohBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- publish/subscribe -----------------------------------------------------------------------
    def publish(self, key: Key, message: MdsMessage) -> None:
        if key.is_pattern:
            raise ValueError(f"cannot publish on a pattern: {key.expr}")
        payload, encoding = encode(message)
        publisher = self._publishers.get(key.expr)
        if publisher is None:
            with self._lock:
                self._check_open()
                publisher = self._publishers.get(key.expr)
                if publisher is None:
                    publisher = self._session.declare_publisher(key.expr, **_QOS[key.qos])
                    self._publishers[key.expr] = publisher
        publisher.put(payload, encoding=encoding)
        self.stats.count("published")

    def subscribe(self, key: Key, model: type[M], handler: Handler[M]) -> _Declared:
        return self._subscribe(key, lambda p, e, k: decode(model, p, e, k), handler, model.SCHEMA)

    def subscribe_any(self, key: Key, handler: Handler[MdsMessage]) -> _Declared:
        """Like :meth:`subscribe`, for every registered message type (decoded by its schema id)."""
        return self._subscribe(key, decode_any, handler, "any")

    def _subscribe(self, key: Key, decoder: Any, handler: Any, schema: str) -> _Declared:
        self._check_open()

        pump: Dispatcher[Sample] = Dispatcher(
            f"sub {key.expr}", self._settings.queue_depth, delivery(self.stats, decoder, handler, schema)
        )

        def on_sample(sample: zenoh.Sample) -> None:
            item = (str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding))
            if not pump.offer(item):
                self.stats.count("dropped")

        subscriber = self._session.declare_subscriber(key.expr, on_sample)

        def close() -> None:
            subscriber.undeclare()
            pump.close()

        return _Declared(self, close)

    # -- request/reply ---------------------------------------------------------------------------
    def request(
        self, key: Key, message: MdsMessage, reply_model: type[R], *, timeout_s: float | None = None
    ) -> R:
        self._check_open()
        timeout = timeout_s if timeout_s is not None else self._settings.request_timeout_s
        payload, encoding = encode(message)
        started = time.monotonic()
        replies = self._session.get(
            key.expr,
            payload=payload,
            encoding=encoding,
            timeout=timeout,
            congestion_control=zenoh.CongestionControl.BLOCK,
            priority=zenoh.Priority.INTERACTIVE_HIGH,
        )
        errors: list[str] = []
        timed_out = False
        for reply in replies:
            if reply.ok is not None:
                sample = reply.ok
                try:
                    return decode(
                        reply_model, sample.payload.to_bytes(), str(sample.encoding), str(sample.key_expr)
                    )
                except MessageError:
                    self.stats.count("invalid", str(sample.key_expr))
                    raise
            if reply.err is not None and str(reply.err.encoding) != _ERROR_ENCODING:
                timed_out = True  # zenoh's own "Timeout" error, not a responder's
                continue
            errors.append(reply.err.payload.to_string() if reply.err is not None else "unknown error")
        if errors:
            raise RemoteError(key.expr, errors[0])
        if timed_out:
            raise RequestTimeout(key.expr, timeout)
        # Zenoh ends a query at once when no queryable matches; silence up to the deadline means one did.
        if time.monotonic() - started < 0.9 * timeout:
            raise NoResponderError(key.expr)
        raise RequestTimeout(key.expr, timeout)

    def serve(self, key: Key, request_model: type[M], server: Server[M], *, concurrency: int = 1
              ) -> _Declared:
        if key.is_pattern:
            raise ValueError(f"serve needs a concrete key, not the pattern {key.expr}")
        self._check_open()

        def process(query: zenoh.Query) -> None:
            try:
                payload = query.payload.to_bytes() if query.payload is not None else b""
                encoding = str(query.encoding) if query.encoding is not None else None
                try:
                    request = decode(request_model, payload, encoding, key.expr)
                except MessageError as exc:
                    self.stats.count("invalid", key.expr)
                    _log.warning("refused invalid request", extra={"key": key.expr, "error": str(exc)})
                    query.reply_err(str(exc).encode(), encoding=_ERROR_ENCODING)
                    return
                try:
                    answer = server(request)
                    body, answer_encoding = encode(answer)
                except Exception as exc:
                    self.stats.count("handler_errors")
                    _log.exception("request handler failed", extra={"key": key.expr})
                    query.reply_err(f"{type(exc).__name__}: {exc}".encode(), encoding=_ERROR_ENCODING)
                    return
                query.reply(key.expr, body, encoding=answer_encoding)
                self.stats.count("requests_served")
            finally:
                query.drop()

        pump: Dispatcher[zenoh.Query] = Dispatcher(f"serve {key.expr}", self._settings.queue_depth, process,
                                                   workers=concurrency)

        def on_query(query: zenoh.Query) -> None:
            if not pump.offer(query):
                self.stats.count("dropped")
                query.reply_err(f"{key.expr} is overloaded, retry later".encode(), encoding=_ERROR_ENCODING)
                query.drop()

        queryable = self._session.declare_queryable(key.expr, on_query)

        def close() -> None:
            queryable.undeclare()
            pump.close()

        return _Declared(self, close)

    # -- liveliness ------------------------------------------------------------------------------
    def announce(self, key: Key) -> _Declared:
        if key.is_pattern:
            raise ValueError(f"a liveliness token needs a concrete key, not {key.expr}")
        self._check_open()
        token = self._session.liveliness().declare_token(key.expr)
        return _Declared(self, token.undeclare)

    def alive(self, pattern: Key, *, timeout_s: float = 1.0) -> list[str]:
        self._check_open()
        found = {
            str(reply.ok.key_expr)
            for reply in self._session.liveliness().get(pattern.expr, timeout=timeout_s)
            if reply.ok is not None
        }
        return sorted(found)

    # -- shutdown --------------------------------------------------------------------------------
    def close(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._closed = True
            publishers = list(self._publishers.values())
            self._publishers.clear()
        for handle in reversed(list(self._handles)):
            try:
                handle.close()
            except Exception:
                _log.exception("undeclare failed")
        for publisher in publishers:
            try:
                publisher.undeclare()
            except Exception:
                _log.exception("publisher undeclare failed")
        self._session.close()

    def _check_open(self) -> None:
        if self._closed:
            raise BusError("the bus is closed")
