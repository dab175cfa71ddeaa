"""Parameter values on the wire (PX4's bytewise encoding) and QGroundControl's parameter file."""

from __future__ import annotations

import struct

import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from shared.errors import InputError
from shared.mavlink.parameters import (
    MAV_PARAM_TYPE_INT32,
    MAV_PARAM_TYPE_REAL32,
    decode_wire,
    encode_wire,
    params_file_text,
    parse_params_file,
)

# as QGroundControl writes it ("Save to file" on the parameters page of a PX4 v1.16 vehicle)
QGC_FILE = """# Onboard parameters for Vehicle 1
#
# Stack: PX4 Pro
# Vehicle: Multi-Rotor
# Version: 1.16.0 dev
# Git Revision: 6ea3539157
#
# Vehicle-Id Component-Id Name Value Type
1\t1\tCOM_DISARM_LAND\t2.000000000000000000\t9
1\t1\tMPC_XY_CRUISE\t6.500000000000000000\t9
1\t1\tSYS_AUTOSTART\t10040\t6
"""


def test_a_qgroundcontrol_parameter_file_is_read() -> None:
    assert parse_params_file(QGC_FILE) == {"COM_DISARM_LAND": 2.0, "MPC_XY_CRUISE": 6.5,
                                           "SYS_AUTOSTART": 10040}


def test_a_written_file_reads_back_and_keeps_integers_whole() -> None:
    values = {"MPC_XY_CRUISE": 0.95, "SYS_AUTOSTART": 10040.0}
    text = params_file_text(values, {"SYS_AUTOSTART": MAV_PARAM_TYPE_INT32}, system_id=3, header="vehicle 3")
    assert "3\t1\tSYS_AUTOSTART\t10040\t6" in text.splitlines()
    assert parse_params_file(text) == values


@pytest.mark.parametrize(("line", "named"), [
    ("1\t1\tMPC_XY_CRUISE\tfast\t9", "line 2: value 'fast' of MPC_XY_CRUISE"),
    ("1\t1\tMPC_XY_CRUISE\t9", "line 2: expected 'system component name value type'"),
    ("1\t1\tA_NAME_LONGER_THAN_16\t1\t9", "line 2: parameter name"),
    ("1\t1\tMPC_XY_CRUISE\tnan\t9", "line 2: value of MPC_XY_CRUISE is not finite"),
])
def test_a_bad_line_is_refused_by_its_number(line: str, named: str) -> None:
    with pytest.raises(InputError, match=named):
        parse_params_file("# header\n" + line + "\n", source="x.params")


def test_integers_travel_as_their_bytes_and_reals_as_their_shortest_float32() -> None:
    # the float whose four little-endian bytes are the int32 10040 (MAVLink PARAM_ENCODE_BYTEWISE)
    wire = encode_wire(10040, MAV_PARAM_TYPE_INT32)
    assert struct.pack("<f", wire) == (10040).to_bytes(4, "little")
    assert decode_wire(wire, MAV_PARAM_TYPE_INT32) == 10040
    as_sent = struct.unpack("<f", struct.pack("<f", 0.95))[0]  # what a float32 field holds
    assert as_sent != 0.95 and decode_wire(as_sent, MAV_PARAM_TYPE_REAL32) == 0.95


@given(st.integers(min_value=-(2**31), max_value=2**31 - 1).filter(lambda v: not -(2**23) < v < -(2**22)))
def test_every_int32_survives_the_wire(value: int) -> None:
    """Except -8388607..-4194305: their bytes are a signalling NaN, which a Python float (64-bit) quiets,
    so pymavlink itself cannot carry them (a documented limit; no PX4 parameter takes such values)."""
    assert decode_wire(encode_wire(value, MAV_PARAM_TYPE_INT32), MAV_PARAM_TYPE_INT32) == value


@given(st.floats(width=32, allow_nan=False, allow_infinity=False))
@example(3.4025001647762064e38)  # its 2-digit decimal, 3.4e38, is fine; 3.403e38 is past the float32 range
@example(-3.4028234663852886e38)  # the largest float32: every shorter decimal rounds past it
def test_every_float32_survives_the_wire(value: float) -> None:
    assert struct.pack("<f", decode_wire(value, MAV_PARAM_TYPE_REAL32)) == struct.pack("<f", value)
