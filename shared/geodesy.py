"""Frame conversions of MDS: WGS-84 <-> local ENU (stereographic at take-off), ENU <-> NED, yaw, degE7.

Conventions
-----------
* Local ENU: x east, y north (metres) from a WGS-84 oblique stereographic projection centred at the
  origin (PROJ ``stere``, scale 1 at the origin); z up = altitude minus the origin's altitude, in the same
  vertical datum as the inputs. This is the paper's "local horizontal" frame.
* NED: x north, y east, z down; same origin.
* Compass yaw: degrees clockwise from north (MAVLink, PX4). ENU heading: radians counter-clockwise
  from east. ``compass = 90 deg - heading``.
* Tilt: degrees above the horizontal (gimbal pitch, positive up, -90 straight down).
* PX4's local frame (:func:`px4_local_position`): what the autopilot flies in, an azimuthal equidistant
  projection on a sphere of radius ``PX4_EARTH_RADIUS_M`` about its reference point. Its metres differ
  from true ones by a few parts per thousand, depending on the latitude and the direction.

Arrays are ``(N, 3)`` (or ``(3,)``) float arrays; inputs are never mutated.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pyproj import CRS, Transformer

from shared.errors import InputError

__all__ = [
    "LocalFrame",
    "as_xyz",
    "compass_yaw_deg_to_enu_heading_rad",
    "deg_to_dege7",
    "dege7_to_deg",
    "direction_enu_to_yaw_tilt_deg",
    "enu_heading_rad_to_compass_yaw_deg",
    "enu_to_ned",
    "ned_to_enu",
    "px4_local_position",
    "wrap_deg_180",
    "wrap_deg_360",
    "yaw_tilt_deg_to_direction_enu",
]

FloatArray = NDArray[np.float64]

PX4_EARTH_RADIUS_M = 6_371_000.0
"""PX4's ``CONSTANTS_RADIUS_OF_EARTH``, the sphere of its map projection."""


def _check_latitude(latitude_deg: FloatArray, field: str) -> None:
    bad = ~np.isfinite(latitude_deg) | (np.abs(latitude_deg) > 90.0)
    if np.any(bad):
        raise InputError(f"{field}: latitude {latitude_deg[bad][0]!r} deg is outside [-90, 90]")


class LocalFrame:
    """Local East-North-Up frame centred at a geodetic origin, by stereographic projection.

    Parameters
    ----------
    latitude_deg, longitude_deg : float
        WGS-84 origin (degrees), normally the take-off point.
    altitude_m : float
        Altitude of the origin (m); ``up`` is measured from it in the inputs' vertical datum.
    """

    def __init__(self, latitude_deg: float, longitude_deg: float, altitude_m: float = 0.0) -> None:
        _check_latitude(np.asarray([latitude_deg], dtype=float), "origin.latitude_deg")
        if not -180.0 <= longitude_deg <= 180.0:
            raise InputError(f"origin.longitude_deg: longitude {longitude_deg!r} deg is outside [-180, 180]")
        self.latitude_deg = float(latitude_deg)
        self.longitude_deg = float(longitude_deg)
        self.altitude_m = float(altitude_m)

    def __repr__(self) -> str:
        return f"LocalFrame({self.latitude_deg!r}, {self.longitude_deg!r}, {self.altitude_m!r})"

    @cached_property
    def crs(self) -> CRS:
        """The projected CRS of the frame's east/north axes."""
        return CRS.from_proj4(
            f"+proj=stere +lat_0={self.latitude_deg!r} +lon_0={self.longitude_deg!r} +k_0=1 "
            "+x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"
        )

    @cached_property
    def _forward(self) -> Transformer:
        return Transformer.from_crs(CRS.from_epsg(4326), self.crs, always_xy=True)

    @cached_property
    def _inverse(self) -> Transformer:
        return Transformer.from_crs(self.crs, CRS.from_epsg(4326), always_xy=True)

    def geodetic_to_enu(self, geodetic: ArrayLike) -> FloatArray:
        """Convert ``(latitude_deg, longitude_deg, altitude_m)`` rows to ENU metres.

        Parameters
        ----------
        geodetic : array_like, shape (N, 3) or (3,)
            Latitude (deg), longitude (deg), altitude (m, same datum as the origin's).

        Returns
        -------
        ndarray, shape like the input
            East, north, up (m).
        """
        g = np.asarray(geodetic, dtype=float)
        rows = np.atleast_2d(g)
        if rows.shape[-1] != 3:
            raise InputError(
                f"geodetic: expected rows of (latitude_deg, longitude_deg, altitude_m), got {g.shape}"
            )
        _check_latitude(rows[:, 0], "latitude_deg")
        east, north = self._forward.transform(rows[:, 1], rows[:, 0], errcheck=True)
        out = np.column_stack([east, north, rows[:, 2] - self.altitude_m])
        return out.reshape(g.shape)

    def enu_to_geodetic(self, enu_m: ArrayLike) -> FloatArray:
        """Convert ENU metres to ``(latitude_deg, longitude_deg, altitude_m)`` rows (inverse of
        :meth:`geodetic_to_enu`)."""
        e = np.asarray(enu_m, dtype=float)
        rows = np.atleast_2d(e)
        lon, lat = self._inverse.transform(rows[:, 0], rows[:, 1], errcheck=True)
        out = np.column_stack([lat, lon, rows[:, 2] + self.altitude_m])
        return out.reshape(e.shape)


def as_xyz(v: Sequence[float] | NDArray[np.floating]) -> tuple[float, float, float]:
    """A point or vector of three components (a ``(3,)`` array, a list...) as the tuple of floats the
    messages and poses hold."""
    x, y, z = v
    return float(x), float(y), float(z)


def enu_to_ned(enu: ArrayLike) -> FloatArray:
    """Swap an ENU vector (or (N, 3) rows) to NED: ``(n, e, -u)``."""
    v = np.asarray(enu, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def ned_to_enu(ned: ArrayLike) -> FloatArray:
    """Swap a NED vector (or (N, 3) rows) to ENU: ``(e, n, -d)``."""
    v = np.asarray(ned, dtype=float)
    return np.stack([v[..., 1], v[..., 0], -v[..., 2]], axis=-1)


def wrap_deg_360(angle_deg: ArrayLike) -> FloatArray:
    """Wrap degrees into ``[0, 360)``."""
    a = np.mod(np.asarray(angle_deg, dtype=float), 360.0)
    return np.where(a >= 360.0, 0.0, a)  # mod of a tiny negative can round to 360


def wrap_deg_180(angle_deg: ArrayLike) -> FloatArray:
    """Wrap degrees into ``[-180, 180)``."""
    return wrap_deg_360(np.asarray(angle_deg, dtype=float) + 180.0) - 180.0


def compass_yaw_deg_to_enu_heading_rad(yaw_deg: ArrayLike) -> FloatArray:
    """Compass yaw (deg clockwise from north) to ENU heading (rad counter-clockwise from east)."""
    return np.deg2rad(90.0 - np.asarray(yaw_deg, dtype=np.float64))


def enu_heading_rad_to_compass_yaw_deg(heading_rad: ArrayLike) -> FloatArray:
    """ENU heading (rad counter-clockwise from east) to compass yaw in ``[0, 360)`` deg."""
    return wrap_deg_360(90.0 - np.rad2deg(np.asarray(heading_rad, dtype=float)))


def yaw_tilt_deg_to_direction_enu(yaw_deg: ArrayLike, tilt_deg: ArrayLike) -> FloatArray:
    """Unit line-of-sight vector(s) ENU for a compass yaw and a tilt above the horizontal (deg).

    Returns an array of shape ``broadcast(yaw, tilt).shape + (3,)``.
    """
    yaw = np.deg2rad(np.asarray(yaw_deg, dtype=float))
    tilt = np.deg2rad(np.asarray(tilt_deg, dtype=float))
    yaw, tilt = np.broadcast_arrays(yaw, tilt)
    c = np.cos(tilt)
    return np.stack([c * np.sin(yaw), c * np.cos(yaw), np.sin(tilt)], axis=-1)


def direction_enu_to_yaw_tilt_deg(
    direction_enu: ArrayLike, yaw_when_vertical_deg: float = 0.0
) -> tuple[FloatArray, FloatArray]:
    """Compass yaw in ``[0, 360)`` and tilt in ``[-90, 90]`` (deg) of ENU direction(s) ``(..., 3)``.

    Where the direction is vertical (horizontal part below 1e-9 of its length) yaw is free and
    ``yaw_when_vertical_deg`` is returned.
    """
    d = np.asarray(direction_enu, dtype=float)
    horizontal = np.hypot(d[..., 0], d[..., 1])
    tilt = np.rad2deg(np.arctan2(d[..., 2], horizontal))
    yaw = wrap_deg_360(np.rad2deg(np.arctan2(d[..., 0], d[..., 1])))
    vertical = horizontal <= 1e-9 * np.linalg.norm(d, axis=-1)
    yaw = np.where(vertical, wrap_deg_360(yaw_when_vertical_deg), yaw)
    return yaw, tilt


def deg_to_dege7(angle_deg: ArrayLike) -> NDArray[np.int64]:
    """Degrees to MAVLink integer degE7 (rounded to nearest)."""
    return np.rint(np.asarray(angle_deg, dtype=np.float64) * 1e7).astype(np.int64)


def dege7_to_deg(angle_dege7: ArrayLike) -> FloatArray:
    """MAVLink integer degE7 to degrees."""
    return np.asarray(angle_dege7, dtype=np.float64) / 1e7


def px4_local_position(latitude_deg: ArrayLike, longitude_deg: ArrayLike, ref_latitude_deg: float,
                       ref_longitude_deg: float) -> FloatArray:
    """East, north metres ``(N, 2)`` of points in PX4's local frame about the reference (PX4's
    ``MapProjection::project``: azimuthal equidistant on a sphere of ``PX4_EARTH_RADIUS_M``)."""
    lat = np.radians(np.asarray(latitude_deg, dtype=float))
    lon = np.radians(np.asarray(longitude_deg, dtype=float))
    _check_latitude(np.degrees(lat), "latitude")
    lat0, lon0 = np.radians(ref_latitude_deg), np.radians(ref_longitude_deg)
    cos_dlon = np.cos(lon - lon0)
    c = np.arccos(np.clip(np.sin(lat0) * np.sin(lat) + np.cos(lat0) * np.cos(lat) * cos_dlon, -1.0, 1.0))
    sin_c = np.sin(c)
    k = np.where(np.abs(c) > 1e-12, c / np.where(sin_c == 0.0, 1.0, sin_c), 1.0)
    north = k * (np.cos(lat0) * np.sin(lat) - np.sin(lat0) * np.cos(lat) * cos_dlon) * PX4_EARTH_RADIUS_M
    east = k * np.cos(lat) * np.sin(lon - lon0) * PX4_EARTH_RADIUS_M
    return np.column_stack([np.atleast_1d(east), np.atleast_1d(north)])
