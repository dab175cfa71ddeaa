"""Geodetic WGS-84 <-> local NED conversions of the simulated vehicle (PX4's azimuthal equidistant map
projection).

The only place in ``sim_vehicle`` that converts between degrees and local metres. The local frame is
north-east-down in metres, centred on the reference point (home); heights are metres AMSL.
"""

from __future__ import annotations

import math

__all__ = ["EARTH_RADIUS_M", "geodetic_to_ned", "ned_to_geodetic"]

EARTH_RADIUS_M = 6_371_000.0  # PX4's CONSTANTS_RADIUS_OF_EARTH


def geodetic_to_ned(
    latitude_deg: float,
    longitude_deg: float,
    altitude_amsl_m: float,
    ref_latitude_deg: float,
    ref_longitude_deg: float,
    ref_altitude_amsl_m: float,
) -> tuple[float, float, float]:
    """North, east, down metres of a point relative to the reference (azimuthal equidistant)."""
    lat = math.radians(latitude_deg)
    lon = math.radians(longitude_deg)
    lat0 = math.radians(ref_latitude_deg)
    lon0 = math.radians(ref_longitude_deg)
    sin_lat, cos_lat = math.sin(lat), math.cos(lat)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    cos_dlon = math.cos(lon - lon0)
    arg = max(-1.0, min(1.0, sin_lat0 * sin_lat + cos_lat0 * cos_lat * cos_dlon))
    c = math.acos(arg)
    k = c / math.sin(c) if abs(c) > 1e-12 else 1.0
    north = k * (cos_lat0 * sin_lat - sin_lat0 * cos_lat * cos_dlon) * EARTH_RADIUS_M
    east = k * cos_lat * math.sin(lon - lon0) * EARTH_RADIUS_M
    return north, east, ref_altitude_amsl_m - altitude_amsl_m


def ned_to_geodetic(
    north_m: float,
    east_m: float,
    down_m: float,
    ref_latitude_deg: float,
    ref_longitude_deg: float,
    ref_altitude_amsl_m: float,
) -> tuple[float, float, float]:
    """Latitude, longitude (deg) and altitude AMSL (m) of a local NED point; inverse of
    :func:`geodetic_to_ned`."""
    x = north_m / EARTH_RADIUS_M
    y = east_m / EARTH_RADIUS_M
    c = math.hypot(x, y)
    lat0 = math.radians(ref_latitude_deg)
    lon0 = math.radians(ref_longitude_deg)
    if c < 1e-15:
        return ref_latitude_deg, ref_longitude_deg, ref_altitude_amsl_m - down_m
    sin_c, cos_c = math.sin(c), math.cos(c)
    sin_lat0, cos_lat0 = math.sin(lat0), math.cos(lat0)
    lat = math.asin(cos_c * sin_lat0 + x * sin_c * cos_lat0 / c)
    lon = lon0 + math.atan2(y * sin_c, c * cos_lat0 * cos_c - x * sin_lat0 * sin_c)
    return math.degrees(lat), math.degrees(lon), ref_altitude_amsl_m - down_m
