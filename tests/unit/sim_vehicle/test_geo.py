"""Geodetic <-> NED round trips and analytic distances."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from services.sim_vehicle.geo import EARTH_RADIUS_M, geodetic_to_ned, ned_to_geodetic
from shared.geodesy import px4_local_position

REF = (47.397742, 8.545594, 488.0)


def test_one_millidegree_north_is_the_arc_length() -> None:
    n, e, d = geodetic_to_ned(REF[0] + 0.001, REF[1], REF[2] + 10.0, *REF)
    assert_allclose(n, math.radians(0.001) * EARTH_RADIUS_M, rtol=1e-9)
    assert abs(e) < 1e-6
    assert d == -10.0


@given(
    st.floats(-3000, 3000),
    st.floats(-3000, 3000),
    st.floats(-500, 100),
)
def test_round_trip(north_m: float, east_m: float, down_m: float) -> None:
    lat, lon, alt = ned_to_geodetic(north_m, east_m, down_m, *REF)
    assert_allclose(geodetic_to_ned(lat, lon, alt, *REF), (north_m, east_m, down_m), atol=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.floats(-3000.0, 3000.0), st.floats(-3000.0, 3000.0), st.floats(-60.0, 60.0))
def test_the_vehicle_projects_as_the_predictor_expects_px4_to(north: float, east: float, lat0: float) -> None:
    """Two implementations of PX4's map projection (the vehicle's and shared.geodesy's) agree."""
    lat, lon, _ = ned_to_geodetic(north, east, 0.0, lat0, 10.0, 0.0)
    e, n = px4_local_position([lat], [lon], lat0, 10.0)[0]
    assert abs(e - east) < 1e-6 and abs(n - north) < 1e-6
