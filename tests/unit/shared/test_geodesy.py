"""Frame conversions: geodetic <-> ENU round trips, true distances, NED and yaw conventions."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from pyproj import Geod

from shared.errors import InputError
from shared.geodesy import (
    LocalFrame,
    compass_yaw_deg_to_enu_heading_rad,
    deg_to_dege7,
    dege7_to_deg,
    direction_enu_to_yaw_tilt_deg,
    enu_heading_rad_to_compass_yaw_deg,
    enu_to_ned,
    ned_to_enu,
    wrap_deg_180,
    wrap_deg_360,
    yaw_tilt_deg_to_direction_enu,
)

MADRID = LocalFrame(40.4530, -3.7270, 655.0)
offsets = st.floats(-5000.0, 5000.0)


def test_origin_maps_to_zero_and_up_is_altitude_difference() -> None:
    enu = MADRID.geodetic_to_enu([[40.4530, -3.7270, 655.0], [40.4530, -3.7270, 700.0]])
    assert_allclose(enu, [[0.0, 0.0, 0.0], [0.0, 0.0, 45.0]], atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(e=offsets, n=offsets, u=st.floats(-100.0, 3000.0))
def test_enu_geodetic_round_trip(e: float, n: float, u: float) -> None:
    enu = np.array([[e, n, u]])
    back = MADRID.geodetic_to_enu(MADRID.enu_to_geodetic(enu))
    assert_allclose(back, enu, atol=1e-6)


@pytest.mark.parametrize("lat0", [-89.0, -33.9, 0.0, 40.45, 78.2])
def test_local_distances_match_the_geodesic(lat0: float) -> None:
    """Scale is 1 at the origin: a 1 km offset is 1 km on the ellipsoid to within a millimetre."""
    frame = LocalFrame(lat0, 10.0, 0.0)
    geod = Geod(ellps="WGS84")
    for az in (0.0, 45.0, 90.0, 200.0):
        lon, lat, _ = geod.fwd(10.0, lat0, az, 1000.0)
        e, n, _ = frame.geodetic_to_enu([lat, lon, 0.0])
        assert np.hypot(e, n) == pytest.approx(1000.0, abs=1e-3)
        # the direction is the geodesic azimuth (compass), to 0.01 deg at 1 km
        assert float(wrap_deg_180(np.degrees(np.arctan2(e, n)) - az)) == pytest.approx(0.0, abs=0.01)


def test_vectorised_shapes_are_kept() -> None:
    rows = MADRID.enu_to_geodetic(np.zeros((7, 3)))
    assert rows.shape == (7, 3)
    assert MADRID.geodetic_to_enu(rows[0]).shape == (3,)


@pytest.mark.parametrize("lat", [90.5, -91.0, float("nan")])
def test_latitude_out_of_range_is_refused(lat: float) -> None:
    with pytest.raises(InputError, match="latitude"):
        MADRID.geodetic_to_enu([[lat, -3.7, 0.0]])
    with pytest.raises(InputError, match="latitude"):
        LocalFrame(lat, 0.0)


def test_enu_ned_swap() -> None:
    assert_allclose(enu_to_ned([1.0, 2.0, 3.0]), [2.0, 1.0, -3.0])
    v = np.random.default_rng(1).normal(size=(5, 3))
    assert_allclose(ned_to_enu(enu_to_ned(v)), v)


@pytest.mark.parametrize(
    ("yaw", "tilt", "direction"),
    [
        (0.0, 0.0, (0, 1, 0)),
        (90.0, 0.0, (1, 0, 0)),
        (180.0, 0.0, (0, -1, 0)),
        (270.0, 0.0, (-1, 0, 0)),
        (0.0, -90.0, (0, 0, -1)),
        (90.0, 30.0, (np.cos(np.pi / 6), 0, 0.5)),
    ],
)
def test_yaw_tilt_directions(yaw: float, tilt: float, direction: tuple[float, float, float]) -> None:
    assert_allclose(yaw_tilt_deg_to_direction_enu(yaw, tilt), direction, atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(yaw=st.floats(0.0, 359.99), tilt=st.floats(-89.9, 89.9))
def test_yaw_tilt_round_trip(yaw: float, tilt: float) -> None:
    y, t = direction_enu_to_yaw_tilt_deg(yaw_tilt_deg_to_direction_enu(yaw, tilt) * 3.7)
    assert float(wrap_deg_180(y - yaw)) == pytest.approx(0.0, abs=1e-7)
    assert float(t) == pytest.approx(tilt, abs=1e-7)


def test_vertical_direction_uses_the_given_yaw() -> None:
    y, t = direction_enu_to_yaw_tilt_deg([0.0, 0.0, -2.0], yaw_when_vertical_deg=123.0)
    assert (float(y), float(t)) == (123.0, -90.0)


def test_heading_and_compass() -> None:
    assert float(enu_heading_rad_to_compass_yaw_deg(0.0)) == pytest.approx(90.0)
    assert float(enu_heading_rad_to_compass_yaw_deg(np.pi / 2)) == pytest.approx(0.0)
    assert float(compass_yaw_deg_to_enu_heading_rad(180.0)) == pytest.approx(-np.pi / 2)
    assert float(wrap_deg_360(-1e-17)) == 0.0
    assert float(wrap_deg_360(725.0)) == pytest.approx(5.0)


def test_dege7() -> None:
    assert int(deg_to_dege7(40.4530123)) == 404530123
    assert float(dege7_to_deg(-37270000)) == pytest.approx(-3.727)
