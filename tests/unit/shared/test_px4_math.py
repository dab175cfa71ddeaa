"""PX4's ControlMath::constrainXY, by the properties its documentation states."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from shared.px4_math import constrain_xy

component = st.floats(-20.0, 20.0, allow_nan=False)
vector = st.tuples(component, component)


@given(vector, vector, st.floats(0.1, 15.0))
def test_the_sum_is_bounded_and_the_correction_goes_first(v0, v1, limit) -> None:
    x, y = constrain_xy(v0, v1, limit)
    total = (v0[0] + v1[0], v0[1] + v1[1])
    n0 = math.hypot(*v0)
    if math.hypot(*total) <= limit:
        assert (x, y) == total  # within the bound: untouched
        return
    assert math.hypot(x, y) <= limit * (1 + 1e-9) + 1e-9
    if n0 >= limit:  # the correction alone fills the bound: along it, nothing of the feed-forward
        assert math.isclose(x * v0[1] - y * v0[0], 0.0, abs_tol=1e-6 * limit * n0)
        assert x * v0[0] + y * v0[1] > 0.0
    elif n0 >= 1e-3 and math.hypot(v1[0] - v0[0], v1[1] - v0[1]) >= 1e-3:
        # all of the correction, then as much of the feed-forward's direction as fits: on the bound
        assert math.isclose(math.hypot(x, y), limit, rel_tol=1e-9)
        rx, ry = x - v0[0], y - v0[1]
        assert math.isclose(rx * v1[1] - ry * v1[0], 0.0, abs_tol=1e-6 * max(limit, 1.0) ** 2 * 10)
        assert rx * v1[0] + ry * v1[1] >= -1e-9


def test_known_values() -> None:
    assert constrain_xy((1.0, 0.0), (2.0, 0.0), 5.0) == (3.0, 0.0)
    assert constrain_xy((6.0, 0.0), (0.0, 3.0), 5.0) == (5.0, 0.0)
    x, y = constrain_xy((3.0, 0.0), (0.0, 10.0), 5.0)  # 3 across, then 4 of the 10 along
    assert math.isclose(x, 3.0) and math.isclose(y, 4.0)
