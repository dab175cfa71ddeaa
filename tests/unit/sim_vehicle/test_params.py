"""PX4 parameter table: defaults, bytewise INT32 encoding, bounds."""

from __future__ import annotations

import pytest

from services.sim_vehicle.params import (
    MAV_PARAM_TYPE_INT32,
    PX4_PARAMETERS,
    ParamTable,
    decode_value,
    encode_value,
)


def test_px4_defaults_and_ids_fit_mavlink() -> None:
    table = ParamTable()
    assert table["MPC_XY_CRUISE"] == 5.0
    assert table["NAV_ACC_RAD"] == 2.0
    assert table["RTL_RETURN_ALT"] == 30.0
    assert table["COM_DL_LOSS_T"] == 10.0
    assert all(len(spec.name) <= 16 for spec in PX4_PARAMETERS)
    assert len({spec.name for spec in PX4_PARAMETERS}) == len(PX4_PARAMETERS)


@pytest.mark.parametrize("value", [0, 1, 3, 4001, -1, 2**31 - 1])
def test_int32_is_bytewise_encoded_round_trip(value: int) -> None:
    spec = next(s for s in PX4_PARAMETERS if s.param_type == MAV_PARAM_TYPE_INT32)
    wire = encode_value(spec, value)
    assert decode_value(spec, wire) == value
    if value == 4001:
        assert wire != 4001.0  # bytes copied, not converted (what MAVSDK expects from PX4)


def test_set_respects_bounds_on_both_sides() -> None:
    table = ParamTable()
    assert table.set("MPC_XY_CRUISE", 20.0)
    assert not table.set("MPC_XY_CRUISE", 20.01)
    assert table.set("MPC_XY_CRUISE", 3.0)
    assert not table.set("MPC_XY_CRUISE", 2.99)
    assert not table.set("MPC_XY_CRUISE", float("nan"))
    assert not table.set("NO_SUCH_PARAM", 1.0)
    assert table["MPC_XY_CRUISE"] == 3.0


def test_unknown_override_is_refused() -> None:
    with pytest.raises(KeyError, match="NOPE"):
        ParamTable({"NOPE": 1.0})
