"""Small valid missions, one inspection of each primitive, as the plain mappings a mission file holds.

About 30 m north of a take-off near Madrid, a mast to keep clear of and a no-fly triangle south-west:
each plans and predicts in about a second. The fuzz tests mutate them; the service tests compute them.
"""

from __future__ import annotations

import copy
import math
from typing import Any

LAT0, LON0 = 40.453, -3.727
_M_PER_DEG_LAT = 111_132.0
_M_PER_DEG_LON = 111_320.0 * math.cos(math.radians(LAT0))


def point(east_m: float, north_m: float, height_m: float = 0.0) -> dict[str, float]:
    """A GeoPoint ``east_m``, ``north_m`` from the take-off, ``height_m`` above it."""
    return {"latitude_deg": LAT0 + north_m / _M_PER_DEG_LAT, "longitude_deg": LON0 + east_m / _M_PER_DEG_LON,
            "height_above_takeoff_m": height_m}


def _latlon(east_m: float, north_m: float) -> dict[str, float]:
    p = point(east_m, north_m)
    del p["height_above_takeoff_m"]
    return p


SHAPES: dict[str, dict[str, Any]] = {
    "point": {"kind": "point", "position": point(0, 30, 10)},
    "line": {"kind": "line", "start": point(-5, 30, 10), "end": point(5, 30, 12)},
    "polyline": {"kind": "polyline", "vertices": [point(-5, 30, 10), point(0, 32, 11), point(5, 30, 10)]},
    "catenary": {"kind": "catenary", "start": point(-10, 30, 15), "end": point(10, 30, 15), "sag_m": 2.0},
    "polygon": {"kind": "polygon",
                "vertices": [point(-4, 30, 0), point(4, 30, 0), point(4, 30, 6), point(-4, 30, 6)]},
    "circle": {"kind": "circle", "center": point(0, 30, 8), "radius_m": 3.0, "normal_enu": [0, -1, 0]},
    "cylinder": {"kind": "cylinder", "bottom_center": point(0, 30, 0), "top_center": point(0, 30, 8),
                 "radius_m": 2.0},
    "truncated_cylinder": {"kind": "truncated_cylinder", "bottom_center": point(0, 30, 0),
                           "top_center": point(0, 30, 8), "radius_m": 2.0,
                           "bottom_plane": {"point": point(0, 30, 1), "normal_enu": [0.2, 0, 1]},
                           "top_plane": {"point": point(0, 30, 7), "normal_enu": [0, 0.2, 1]}},
    "cone": {"kind": "cone", "base_center": point(0, 30, 0), "apex": point(0, 30, 8), "radius_m": 3.0},
    "truncated_cone": {"kind": "truncated_cone", "base_center": point(0, 30, 0), "apex": point(0, 30, 10),
                       "radius_m": 3.0, "bottom_plane": {"point": point(0, 30, 1), "normal_enu": [0, 0, 1]},
                       "top_plane": {"point": point(0, 30, 6), "normal_enu": [0, 0, 1]}},
    "prism": {"kind": "prism", "top_offset_enu_m": [0, 0, 6],
              "base_vertices": [point(-3, 28, 0), point(3, 28, 0), point(3, 32, 0), point(-3, 32, 0)]},
    "pyramid": {"kind": "pyramid", "apex": point(0, 30, 6),
                "base_vertices": [point(-3, 28, 0), point(3, 28, 0), point(3, 32, 0), point(-3, 32, 0)]},
}
CURVES = ("point", "line", "polyline", "catenary")
"""Shapes with no outward normal: only the constant_tilt_yaw strategy applies to them."""
STRATEGIES: tuple[dict[str, Any], ...] = (
    {"kind": "normal"},
    {"kind": "constant_tilt_yaw", "tilt_deg": -20.0, "yaw_deg": 0.0},
    {"kind": "constant_tilt_normal_yaw", "tilt_deg": -10.0},
)


def mission(kind: str, strategy: int | None = None) -> dict[str, Any]:
    """A one-inspection mission of a ``kind`` shape (``strategy``: an index into STRATEGIES; default
    normal, constant_tilt_yaw for the shapes without a normal)."""
    if strategy is None:
        strategy = 1 if kind in CURVES else 0
    return {
        "id": f"small-{kind}",
        "takeoff": {"latitude_deg": LAT0, "longitude_deg": LON0, "altitude_amsl_m": 655.0},
        "landing": point(0, -3, 0),
        "vehicle": {"id": "v1", "model": "dji_s1000", "safety_margin_m": 1.0, "cruise_speed_m_s": 4.0,
                    "sensors": [{"id": "rgb", "kind": "optical", "horizontal_fov_deg": 70.0,
                                 "vertical_fov_deg": 50.0}]},
        "obstacles": [{"id": "mast", "shape": {"kind": "cylinder", "bottom_center": point(15, 15, 0),
                                                "top_center": point(15, 15, 12), "radius_m": 0.5}}],
        "no_fly_volumes": [{"id": "nf", "floor_m": 0.0, "ceiling_m": 50.0,
                            "footprint": [_latlon(-30, -30), _latlon(-20, -30), _latlon(-20, -20)]}],
        "inspections": [{"id": "i1", "shape": copy.deepcopy(SHAPES[kind]),
                         "standoff": {"min_m": 4.0, "max_m": 6.0},
                         "strategy": copy.deepcopy(STRATEGIES[strategy]),
                         "processes": [{"id": "p1", "sensor_id": "rgb", "measurement_duration_s": 1.0,
                                        "measurement_period_s": 1.0, "linear_sampling_distance_m": 2.0,
                                        "angular_sampling_distance_deg": 45.0}]}],
    }
