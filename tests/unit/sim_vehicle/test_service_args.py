"""`mds sim` options: the wind in the order `mds calc` takes it, bad values named."""

from __future__ import annotations

import pytest

from services.sim_vehicle.service import build_parser, config_from_args
from shared.errors import InputError


def test_wind_is_east_then_north_as_for_the_calculation() -> None:
    config = config_from_args(build_parser().parse_args(["--instance", "2", "--wind", "4,-3"]))
    assert (config.wind_east_m_s, config.wind_north_m_s) == (4.0, -3.0)


def test_a_wind_that_is_not_two_numbers_is_named() -> None:
    with pytest.raises(InputError, match=r"--wind: expected 2 comma-separated numbers, got '4'"):
        config_from_args(build_parser().parse_args(["--instance", "2", "--wind", "4"]))
