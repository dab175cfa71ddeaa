"""Rotations and polygon primitives."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from services.calculation.geometry import axis_rotation, plane_basis, polygon_is_simple, polygon_sdf_2d

vec = st.tuples(*[st.floats(-10.0, 10.0)] * 3).filter(lambda v: np.linalg.norm(v) > 1e-3)


@settings(max_examples=200, deadline=None)
@given(axis=vec, local=st.tuples(*[st.floats(-100.0, 100.0)] * 3))
def test_axis_rotation_maps_z_onto_the_axis_and_preserves_lengths(axis: tuple, local: tuple) -> None:
    r = axis_rotation(axis)
    assert_allclose(r @ [0.0, 0.0, 1.0], np.asarray(axis) / np.linalg.norm(axis), atol=1e-12)
    assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert np.linalg.norm(r @ np.asarray(local)) == pytest.approx(np.linalg.norm(local), rel=1e-12, abs=1e-12)


def test_vertical_axis_is_identity_and_horizontal_axis_is_horizontal() -> None:
    """The printed equation 3 turns a vertical cylinder horizontal; the corrected rotation does not."""
    assert_allclose(axis_rotation([0, 0, 5]), np.eye(3), atol=1e-15)
    assert_allclose(axis_rotation([0, -3, 0]) @ [0, 0, 1], [0, -1, 0], atol=1e-15)
    assert_allclose(axis_rotation([0, 0, -1]) @ [0, 0, 1], [0, 0, -1], atol=1e-15)


def test_plane_basis_is_right_handed_and_level() -> None:
    n = np.array([0.0, -0.5, np.sqrt(3) / 2])
    u, v = plane_basis(n)
    assert_allclose(np.cross(u, v), n, atol=1e-12)
    assert u[2] == pytest.approx(0.0)


def test_polygon_sdf_of_a_square() -> None:
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    d = polygon_sdf_2d(np.array([[1, 1], [3, 1], [1, -0.5], [3, 3], [2, 1]], float), square)
    assert_allclose(d, [-1.0, 1.0, 0.5, np.sqrt(2), 0.0])


def test_simple_and_self_intersecting_polygons() -> None:
    assert polygon_is_simple([[0, 0], [2, 0], [2, 2], [0, 2]])
    assert polygon_is_simple([[0, 0], [4, 0], [4, 4], [2, 1], [0, 4]])  # non-convex, simple
    assert not polygon_is_simple([[0, 0], [2, 2], [2, 0], [0, 2]])  # bow-tie
    assert not polygon_is_simple([[0, 0], [2, 0], [2, 0], [0, 2]])  # repeated vertex
