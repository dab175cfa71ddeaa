"""A minimal ULog writer for tests: PX4's log format (docs.px4.io, "ULog File Format"), written from
its specification so the reader (:mod:`services.drone_interface.ulog`, through pyulog) is checked against
files it did not produce itself. Real PX4 logs are 100+ MB; these hold a few topics and a few samples.

Layout: a 16-byte header (magic ``ULog\\x01\\x12\\x35``, version 1, start time in microseconds), the
flag-bits message ``B``, then definitions (``F`` formats, ``I`` info) and data (``A`` subscriptions, ``D``
samples). Every message is ``uint16 size, uint8 type, payload``.
"""

from __future__ import annotations

import struct
from collections.abc import Mapping, Sequence
from pathlib import Path

_CODES = {"uint64_t": "Q", "int64_t": "q", "uint32_t": "I", "int32_t": "i", "uint16_t": "H", "int16_t": "h",
          "uint8_t": "B", "int8_t": "b", "float": "f", "double": "d", "bool": "?"}


def _message(kind: bytes, payload: bytes) -> bytes:
    return struct.pack("<HB", len(payload), kind[0]) + payload


def write_ulog(
    path: Path,
    topics: Mapping[str, tuple[Sequence[tuple[str, str]], Sequence[Sequence[float | int]]]],
    *,
    info: Mapping[str, int] | None = None,
) -> Path:
    """Write ``topics``: name -> (fields as (C type, name), the first being ``uint64_t timestamp``; rows).

    ``info`` adds ``int32_t`` info values (e.g. ``ver_sw_release``).
    """
    out = bytearray(b"ULog\x01\x12\x35" + bytes([1]) + struct.pack("<Q", 0))
    out += _message(b"B", bytes(16) + struct.pack("<3Q", 0, 0, 0))
    for key, value in (info or {}).items():
        key_field = f"int32_t {key}".encode()
        out += _message(b"I", bytes([len(key_field)]) + key_field + struct.pack("<i", value))
    for name, (fields, _) in topics.items():
        if fields[0] != ("uint64_t", "timestamp"):
            raise ValueError(f"topic {name}: the first field must be uint64_t timestamp")
        out += _message(b"F", (name + ":" + "".join(f"{t} {f};" for t, f in fields)).encode())
    for msg_id, (name, (fields, rows)) in enumerate(topics.items()):
        out += _message(b"A", struct.pack("<BH", 0, msg_id) + name.encode())
        layout = "<" + "".join(_CODES[t] for t, _ in fields)
        for row in rows:
            out += _message(b"D", struct.pack("<H", msg_id) + struct.pack(layout, *row))
    path.write_bytes(bytes(out))
    return path
