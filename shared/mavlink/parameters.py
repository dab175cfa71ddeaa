"""MAVLink parameter values as PX4 puts them on the wire, and QGroundControl's parameter file.

PX4 sends every parameter in ``PARAM_VALUE.param_value`` (a float field) with *bytewise* encoding
(``MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE``): an INT32 parameter's four bytes are copied into the
float, not converted, so an integer 4001 travels as the float whose bits are 4001. Ground software that
talks to PX4 (MAVSDK, QGroundControl) decodes them that way; :func:`decode_wire` and :func:`encode_wire`
do the same for the simulated vehicle and the drone interface. One limit: the int32 values
-8388607..-4194305 have the bytes of a signalling NaN, which Python's 64-bit float (and so pymavlink's
decoding) quiets, changing one bit; no PX4 parameter takes such values.

The parameter file is QGroundControl's "Save to file" format (``*.params``): ``#`` comment lines, then one
tab-separated line per parameter, ``system component name value type`` with the MAVLink type number.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping

from shared.errors import InputError

__all__ = [
    "INTEGER_TYPES",
    "MAV_PARAM_TYPE_INT32",
    "MAV_PARAM_TYPE_REAL32",
    "decode_wire",
    "encode_wire",
    "param_id",
    "params_file_text",
    "parse_params_file",
]

MAV_PARAM_TYPE_UINT8 = 1
MAV_PARAM_TYPE_INT8 = 2
MAV_PARAM_TYPE_UINT16 = 3
MAV_PARAM_TYPE_INT16 = 4
MAV_PARAM_TYPE_UINT32 = 5
MAV_PARAM_TYPE_INT32 = 6
MAV_PARAM_TYPE_REAL32 = 9

_PACK = {
    MAV_PARAM_TYPE_UINT8: "<B", MAV_PARAM_TYPE_INT8: "<b", MAV_PARAM_TYPE_UINT16: "<H",
    MAV_PARAM_TYPE_INT16: "<h", MAV_PARAM_TYPE_UINT32: "<I", MAV_PARAM_TYPE_INT32: "<i",
}
INTEGER_TYPES = frozenset(_PACK)
"""MAV_PARAM_TYPE values carried bytewise (their bytes at the start of the float, the rest zero)."""


def encode_wire(value: float, param_type: int) -> float:
    """The float carried in ``PARAM_VALUE.param_value`` / ``PARAM_SET.param_value`` for ``value``."""
    fmt = _PACK.get(param_type)
    if fmt is None:
        return float(value)
    raw = struct.pack(fmt, int(value)).ljust(4, b"\0")
    return float(struct.unpack("<f", raw)[0])


_FLOAT32_MAX = struct.unpack("<f", struct.pack("<I", 0x7F7FFFFF))[0]


def _shortest_float32(value: float) -> float:
    """The shortest decimal that is the same float32 as ``value`` (a REAL32 0.95 arrives as
    0.949999988..., and is 0.95 to its sender and to QGroundControl)."""
    if not math.isfinite(value):
        return value
    exact = struct.unpack("<f", struct.pack("<f", value))[0]
    for digits in range(1, 10):
        candidate = float(f"{exact:.{digits}g}")
        if abs(candidate) > _FLOAT32_MAX:
            continue  # rounded past the largest float32 (3.4025e38 to 2 digits is 3.4e38, to 3 3.40e38...)
        if struct.unpack("<f", struct.pack("<f", candidate))[0] == exact:
            return candidate
    return float(exact)


def decode_wire(wire: float, param_type: int) -> float:
    """Inverse of :func:`encode_wire`: the parameter's value from the float on the wire (a REAL32 as the
    shortest decimal of its float32)."""
    fmt = _PACK.get(param_type)
    if fmt is None:
        return _shortest_float32(float(wire))
    raw = struct.pack("<f", wire)
    return float(struct.unpack(fmt, raw[: struct.calcsize(fmt)])[0])


def param_id(raw: object) -> str:
    """A ``param_id`` field as text (16 characters, NUL-padded only when shorter)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", errors="replace")
    return str(raw).split("\x00", 1)[0].strip()


def params_file_text(values: Mapping[str, float], types: Mapping[str, int], *, system_id: int = 1,
                     component_id: int = 1, header: str = "") -> str:
    """A QGroundControl parameter file of ``values`` (their MAVLink ``types``; REAL32 where unknown)."""
    lines = [f"# {line}" if line else "#" for line in header.splitlines()]
    lines.append("# Vehicle-Id Component-Id Name Value Type")
    for name in sorted(values):
        kind = types.get(name, MAV_PARAM_TYPE_REAL32)
        value = values[name]
        text = str(int(value)) if kind in INTEGER_TYPES else repr(float(value))
        lines.append(f"{system_id}\t{component_id}\t{name}\t{text}\t{kind}")
    return "\n".join(lines) + "\n"


def parse_params_file(text: str, *, source: str = "parameter file") -> dict[str, float]:
    """The values of a QGroundControl parameter file; a malformed line raises :class:`InputError`
    naming its number."""
    values: dict[str, float] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        fields = stripped.split()
        if len(fields) != 5:
            raise InputError(f"{source} line {number}: expected 'system component name value type', "
                             f"got {stripped[:80]!r}")
        name, value_text = fields[2], fields[3]
        if not 0 < len(name) <= 16:
            raise InputError(f"{source} line {number}: parameter name {name!r} is not 1-16 characters")
        try:
            value = float(value_text)
        except ValueError:
            raise InputError(f"{source} line {number}: value {value_text!r} of {name} "
                             "is not a number") from None
        if not math.isfinite(value):
            raise InputError(f"{source} line {number}: value of {name} is not finite")
        values[name] = value
    return values
