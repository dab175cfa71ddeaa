"""Mission specification: take-off and landing, vehicle and sensors, obstacles and basic inspections.

Frames and units
----------------
* Positions are geodetic WGS-84 :class:`GeoPoint` (``latitude_deg``, ``longitude_deg``) with a height in
  metres **above the take-off point** (``height_above_takeoff_m``). The take-off point alone carries an
  altitude above mean sea level (``altitude_amsl_m``), which anchors the local frame.
* Directions (plane normals, prism offsets) are local East-North-Up vectors (``_enu``; ``_enu_m`` when they
  are displacements in metres) of the stereographic frame centred at take-off (see :mod:`shared.geodesy`).
* Angles are degrees. ``yaw_deg`` is a compass yaw, clockwise from north; ``tilt_deg`` is the gimbal pitch,
  positive up, ``-90`` straight down. The gimbal never pans (pan fixed at zero): the drone yaws instead.

Shapes form a discriminated union on ``kind``; each shape lists the sub-figures a measurement process can
sample (``SUBFIGURES``, the first is the default). Range checks live here; checks that need metres
(degenerate axes, planarity, truncation planes) are made by the calculation after projection and raise
:class:`shared.errors.InputError` naming the field.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Any, ClassVar, Literal

from pydantic import AfterValidator, Field, field_validator, model_validator

from shared.cameras import CATALOGUE, CameraModel
from shared.messages.base import MdsMessage

__all__ = [
    "ALTITUDE_LIMITS_M",
    "HEIGHT_LIMITS_M",
    "MAX_CRUISE_SPEED_M_S",
    "MAX_INSPECTIONS",
    "MAX_LENGTH_M",
    "MAX_MEASUREMENT_DURATION_S",
    "MAX_NO_FLY_VOLUMES",
    "MAX_OBSTACLES",
    "MAX_OPERATING_RADIUS_M",
    "MAX_PROCESSES",
    "MAX_SENSORS",
    "MAX_STANDOFF_M",
    "MAX_VERTICAL_SPEED_M_S",
    "MAX_VERTICES",
    "MAX_YAW_RATE_DEG_S",
    "MIN_MEASUREMENT_PERIOD_S",
    "STRATEGY_KINDS",
    "CatenaryShape",
    "CircleShape",
    "ConeShape",
    "ConstantTiltNormalYawStrategy",
    "ConstantTiltYawStrategy",
    "CylinderShape",
    "Direction",
    "Displacement",
    "GeoPoint",
    "Inspection",
    "LatLon",
    "LineShape",
    "MeasurementProcess",
    "MissionSpec",
    "NoFlyVolume",
    "NormalStrategy",
    "Obstacle",
    "PointShape",
    "PolygonShape",
    "PolylineShape",
    "PrismShape",
    "PyramidShape",
    "SensorSpec",
    "Shape",
    "Standoff",
    "Strategy",
    "TakeoffPoint",
    "TruncatedConeShape",
    "TruncatedCylinderShape",
    "TruncationPlane",
    "VehicleSpec",
    "subfigure_names",
]

Vec3 = tuple[float, float, float]
"""A 3-vector, East-North-Up."""


def _unit(normal: Vec3) -> Vec3:
    """``normal`` scaled to unit length (scaled by its largest component first: no overflow)."""
    big = max(abs(c) for c in normal)
    if not big > 1e-300:
        raise ValueError("must be a non-zero vector")
    x, y, z = (c / big for c in normal)
    size = math.sqrt(x * x + y * y + z * z)
    if size < 1e-9:
        raise ValueError("must be a non-zero vector")
    return (x / size, y / size, z / size)


Direction = Annotated[Vec3, AfterValidator(_unit)]
"""A direction (a normal), East-North-Up; any non-zero length, unit-normalised on validation."""
_Metres = Annotated[float, Field(ge=-10_000.0, le=10_000.0)]
Displacement = tuple[_Metres, _Metres, _Metres]
"""A displacement (m), East-North-Up, each component within the operating radius."""


class LatLon(MdsMessage):
    """A WGS-84 horizontal position (degrees)."""

    latitude_deg: float = Field(ge=-90.0, le=90.0)
    longitude_deg: float = Field(ge=-180.0, le=180.0)


MAX_OPERATING_RADIUS_M = 10_000.0
"""How far from its take-off a mission's landing and inspected shapes may lie (horizontally, m): a
multirotor inspection flies a few kilometres on a battery (a mission needing more is split into
flights, each from the same take-off); a point hundreds of kilometres away is a typing error, and the
planner's routing would search all of the space between."""
HEIGHT_LIMITS_M = (-1_000.0, 2_000.0)
"""Heights above the take-off point a mission may use (m): below, a valley or a quarry floor under the
take-off; above, the tallest structures built and more."""
ALTITUDE_LIMITS_M = (-500.0, 9_000.0)
"""Take-off altitudes above mean sea level (m): the Dead Sea shore to above Everest."""
MAX_LENGTH_M = MAX_OPERATING_RADIUS_M
"""Largest size (radius, sag, standoff distance, displacement component; m) a mission may state: nothing
inspected is larger than the operating radius."""
MAX_STANDOFF_M = 500.0
"""Largest standoff distance (m): farther than this no inspection sensor resolves a structure."""
MAX_CRUISE_SPEED_M_S = 20.0
"""PX4's own range of MPC_XY_CRUISE and MPC_XY_VEL_MAX (at most 20 m/s)."""
MAX_VERTICAL_SPEED_M_S = 8.0
"""PX4's range of MPC_Z_V_AUTO_UP and MPC_Z_VEL_MAX_UP (at most 8 m/s)."""
MAX_YAW_RATE_DEG_S = 360.0
"""PX4's range of MPC_YAWRAUTO_MAX (at most 360 deg/s)."""
MIN_MEASUREMENT_PERIOD_S = 0.01
MAX_MEASUREMENT_DURATION_S = 3_600.0
"""A capture every 10 ms at most (100 frames/s) and an hour's hover at most per waypoint."""
MAX_VERTICES = 1_000
"""Vertices of one polyline, polygon, base or footprint: a 1 km line at a vertex a metre."""
MAX_INSPECTIONS = 500
MAX_OBSTACLES = 1_000
MAX_NO_FLY_VOLUMES = 200
MAX_PROCESSES = 32
MAX_SENSORS = 16
"""Counts a mission may hold: each is far beyond what one operator writes, and below what makes the
calculation's checks (every leg against every solid) take minutes."""


class GeoPoint(LatLon):
    """A WGS-84 position with its height in metres above the take-off point."""

    height_above_takeoff_m: float = Field(default=0.0, ge=HEIGHT_LIMITS_M[0], le=HEIGHT_LIMITS_M[1])


class TakeoffPoint(LatLon):
    """The take-off point: origin of the local ENU frame; its altitude is above mean sea level (m)."""

    altitude_amsl_m: float = Field(default=0.0, ge=ALTITUDE_LIMITS_M[0], le=ALTITUDE_LIMITS_M[1])
    heading_deg: float = Field(
        default=0.0, ge=0.0, lt=360.0,
        description="compass heading the vehicle faces standing on the take-off point (deg): PX4 keeps it "
        "while it climbs and turns to the first waypoint's yaw at the top; PX4 SITL and the simulated "
        "vehicle stand facing north (0)",
    )


class TruncationPlane(MdsMessage):
    """A plane through ``point`` with normal ``normal_enu`` (its sense does not matter: the calculation
    orients it away from the kept part, between the two planes)."""

    point: GeoPoint
    normal_enu: Direction


# ----------------------------------------------------------------------------------------------- shapes


class _Shape(MdsMessage):
    SUBFIGURES: ClassVar[tuple[str, ...]] = ()
    INDEXED_SUBFIGURES: ClassVar[tuple[str, ...]] = ()
    """Sub-figure families addressable one by one as ``<family>_<k>`` (faces, edges of polyhedra)."""


class PointShape(_Shape):
    """A single point."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = ("point",)
    kind: Literal["point"] = "point"
    position: GeoPoint


class LineShape(_Shape):
    """A straight segment."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = ("line",)
    kind: Literal["line"] = "line"
    start: GeoPoint
    end: GeoPoint


class PolylineShape(_Shape):
    """Consecutive straight segments through ``vertices``."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = ("polyline",)
    kind: Literal["polyline"] = "polyline"
    vertices: tuple[GeoPoint, ...] = Field(min_length=2, max_length=MAX_VERTICES)


class CatenaryShape(_Shape):
    """A hanging cable between two attachment points; ``sag_m`` is measured vertically at mid-span
    below the chord joining them."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = ("catenary",)
    kind: Literal["catenary"] = "catenary"
    start: GeoPoint
    end: GeoPoint
    sag_m: float = Field(gt=0.0, le=MAX_LENGTH_M)


class PolygonShape(_Shape):
    """A planar simple polygon. Its inspected side is the one from which the vertices run
    counter-clockwise (right-hand rule): the outward normal is ``(v1 - v0) x (v2 - v1)`` summed."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = ("surface", "edges")
    kind: Literal["polygon"] = "polygon"
    vertices: tuple[GeoPoint, ...] = Field(min_length=3, max_length=MAX_VERTICES)


class CircleShape(_Shape):
    """A flat disc of ``radius_m`` around ``center``; ``normal_enu`` points to its inspected side."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = ("circumference", "disc")
    kind: Literal["circle"] = "circle"
    center: GeoPoint
    radius_m: float = Field(gt=0.0, le=MAX_LENGTH_M)
    normal_enu: Direction = (0.0, 0.0, 1.0)


def _normalised_base_normal(normal: Vec3 | None) -> Vec3 | None:
    if normal is None:
        return None
    try:
        return _unit(normal)
    except ValueError:
        raise ValueError("must be a non-zero vector (the normal of the base planes)") from None


_BASE_NORMAL = Field(
    default=None,
    description="normal of the base plane(s) when it is not along the axis: an oblique solid, whose "
    "sections parallel to the base are circles centred on the axis; unit-normalised, its sense does not "
    "matter; at most 80 deg from the axis (checked by the calculation). None: the right solid",
)


class CylinderShape(_Shape):
    """A circular cylinder between two base centres, in any orientation.

    Right by default: the bases are perpendicular to the axis (the line joining their centres). With
    ``base_normal_enu`` the two bases lie in parallel planes of that normal and the cylinder is oblique,
    a leaning stack: every section parallel to the bases is a circle of ``radius_m`` centred on the axis.
    """

    SUBFIGURES: ClassVar[tuple[str, ...]] = (
        "wall",
        "bottom_circumference",
        "top_circumference",
        "bottom_base",
        "top_base",
    )
    kind: Literal["cylinder"] = "cylinder"
    bottom_center: GeoPoint
    top_center: GeoPoint
    radius_m: float = Field(gt=0.0, le=MAX_LENGTH_M)
    base_normal_enu: Vec3 | None = _BASE_NORMAL

    @field_validator("base_normal_enu")
    @classmethod
    def _unit_base_normal(cls, normal: Vec3 | None) -> Vec3 | None:
        return _normalised_base_normal(normal)


class TruncatedCylinderShape(CylinderShape):
    """A cylinder cut by two planes; the bottom/top sub-figures are the elliptical cut sections.

    Each plane must cut every generator of the cylinder between its base centres, the bottom plane
    below the top one."""

    kind: Literal["truncated_cylinder"] = "truncated_cylinder"  # type: ignore[assignment]
    bottom_plane: TruncationPlane
    top_plane: TruncationPlane


class ConeShape(_Shape):
    """A circular cone from a base circle to an apex, in any orientation.

    Right by default: the apex lies on the base's normal through its centre. With ``base_normal_enu`` the
    base lies in a plane of that normal and the cone is oblique: every section parallel to the base is a
    circle centred on the line from the base centre to the apex, its radius shrinking linearly to zero.
    """

    SUBFIGURES: ClassVar[tuple[str, ...]] = ("wall", "base_circumference", "base", "apex")
    kind: Literal["cone"] = "cone"
    base_center: GeoPoint
    apex: GeoPoint
    radius_m: float = Field(gt=0.0, le=MAX_LENGTH_M)
    base_normal_enu: Vec3 | None = _BASE_NORMAL

    @field_validator("base_normal_enu")
    @classmethod
    def _unit_base_normal(cls, normal: Vec3 | None) -> Vec3 | None:
        return _normalised_base_normal(normal)


class TruncatedConeShape(ConeShape):
    """A cone cut by two planes (a frustum when the planes are parallel to the base).

    Each plane must cut every generator between the base and the apex, the bottom plane nearer the
    base."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = (
        "wall",
        "bottom_circumference",
        "top_circumference",
        "bottom_base",
        "top_base",
    )
    kind: Literal["truncated_cone"] = "truncated_cone"  # type: ignore[assignment]
    bottom_plane: TruncationPlane
    top_plane: TruncationPlane


class PrismShape(_Shape):
    """A prism: a planar base polygon translated by ``top_offset_enu_m`` (oblique when the offset is
    not along the base normal). Vertices may run either way; faces are oriented outward."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = (
        "lateral_faces",
        "bottom_face",
        "top_face",
        "lateral_edges",
        "bottom_edges",
        "top_edges",
    )
    INDEXED_SUBFIGURES: ClassVar[tuple[str, ...]] = ("lateral_face", "lateral_edge")
    kind: Literal["prism"] = "prism"
    base_vertices: tuple[GeoPoint, ...] = Field(min_length=3, max_length=MAX_VERTICES)
    top_offset_enu_m: Displacement


class PyramidShape(_Shape):
    """A pyramid: a planar convex base polygon and an apex (oblique when the apex is not above the
    base centroid)."""

    SUBFIGURES: ClassVar[tuple[str, ...]] = (
        "lateral_faces",
        "base_face",
        "lateral_edges",
        "base_edges",
        "apex",
    )
    INDEXED_SUBFIGURES: ClassVar[tuple[str, ...]] = ("lateral_face", "lateral_edge")
    kind: Literal["pyramid"] = "pyramid"
    base_vertices: tuple[GeoPoint, ...] = Field(min_length=3, max_length=MAX_VERTICES)
    apex: GeoPoint


Shape = Annotated[
    PointShape
    | LineShape
    | PolylineShape
    | CatenaryShape
    | PolygonShape
    | CircleShape
    | CylinderShape
    | TruncatedCylinderShape
    | ConeShape
    | TruncatedConeShape
    | PrismShape
    | PyramidShape,
    Field(discriminator="kind"),
]

_INDEXED = re.compile(r"^(?P<family>[a-z_]+?)_(?P<index>\d+)$")


def subfigure_names(shape: _Shape) -> tuple[str, ...]:
    """The sub-figure names a measurement process may sample on ``shape`` (groups, then indexed items)."""
    names = list(type(shape).SUBFIGURES)
    n_sides = len(getattr(shape, "base_vertices", ()))
    for family in type(shape).INDEXED_SUBFIGURES:
        names += [f"{family}_{k}" for k in range(n_sides)]
    return tuple(names)


# ------------------------------------------------------------------------------------------ strategies


class NormalStrategy(MdsMessage):
    """Waypoints on the outward surface normal at ``d_med = (d_min + d_max) / 2`` (paper eq. 4-5)."""

    kind: Literal["normal"] = "normal"
    yaw_when_vertical_deg: float = Field(
        default=0.0, description="compass yaw used where the line of sight is vertical and yaw is free"
    )


class ConstantTiltYawStrategy(MdsMessage):
    """Every waypoint looks at its sampling point with the same camera tilt and drone yaw (eq. 6-7)."""

    kind: Literal["constant_tilt_yaw"] = "constant_tilt_yaw"
    tilt_deg: float = Field(ge=-90.0, le=90.0)
    yaw_deg: float = Field(ge=-360.0, le=360.0)


class ConstantTiltNormalYawStrategy(MdsMessage):
    """Constant camera tilt; the drone yaws to face the horizontal part of the surface normal."""

    kind: Literal["constant_tilt_normal_yaw"] = "constant_tilt_normal_yaw"
    tilt_deg: float = Field(ge=-90.0, le=90.0)


Strategy = Annotated[
    NormalStrategy | ConstantTiltYawStrategy | ConstantTiltNormalYawStrategy, Field(discriminator="kind")
]
STRATEGY_KINDS = ("normal", "constant_tilt_yaw", "constant_tilt_normal_yaw")


# ----------------------------------------------------------------------------------------- inspections


class Standoff(MdsMessage):
    """Allowed distance from the drone to the inspected shape (m)."""

    min_m: float = Field(gt=0.0, le=MAX_STANDOFF_M)
    max_m: float = Field(gt=0.0, le=MAX_STANDOFF_M)

    @model_validator(mode="after")
    def _ordered(self) -> Standoff:
        if self.min_m > self.max_m:
            raise ValueError(f"min_m ({self.min_m:g} m) must not exceed max_m ({self.max_m:g} m)")
        return self

    @property
    def med_m(self) -> float:
        """The target standoff ``d_med = (d_min + d_max) / 2`` (m)."""
        return 0.5 * (self.min_m + self.max_m)


class MeasurementProcess(MdsMessage):
    """One sensor's sampling of some sub-figures of an inspection.

    ``linear_sampling_distance_m`` spaces samples along lengths (heights, edges, radii, face grids);
    ``angular_sampling_distance_deg`` spaces them around circles. A process must give the one(s) its
    sub-figures need. Captures per waypoint: ``max(1, ceil(duration / period))``, the first at arrival.

    With a sensor whose optics are known (:class:`SensorSpec`), ``overlap_pct`` may replace
    ``linear_sampling_distance_m``: the spacing is what keeps that overlap both ways at the inspection's
    middle standoff. ``ground_sample_distance_mm`` asks for at least that detail (mm per pixel): the plan
    warns for every waypoint farther than the camera reaches it.
    """

    id: str = Field(min_length=1)
    sensor_id: str = Field(min_length=1)
    measurement_duration_s: float = Field(ge=0.0, le=MAX_MEASUREMENT_DURATION_S)
    measurement_period_s: float = Field(ge=MIN_MEASUREMENT_PERIOD_S, le=MAX_MEASUREMENT_DURATION_S)
    linear_sampling_distance_m: float | None = Field(default=None, gt=0.0, le=MAX_LENGTH_M)
    angular_sampling_distance_deg: float | None = Field(default=None, gt=0.0, le=360.0)
    overlap_pct: float | None = Field(
        default=None, ge=0.0, le=95.0,
        description="image overlap both ways; instead of linear_sampling_distance_m")
    ground_sample_distance_mm: float | None = Field(default=None, gt=0.0, le=10_000.0,
                                                    description="the detail asked for, mm per pixel")
    subfigures: tuple[str, ...] | None = Field(
        default=None, description="sub-figures sampled by this process; default: the shape's first"
    )

    @model_validator(mode="after")
    def _one_spacing(self) -> MeasurementProcess:
        if self.overlap_pct is not None and self.linear_sampling_distance_m is not None:
            raise ValueError("overlap_pct: give it or linear_sampling_distance_m, not both")
        return self


class Inspection(MdsMessage):
    """A basic inspection: a shape, a standoff band, an illumination strategy, measurement processes."""

    id: str = Field(min_length=1)
    description: str = ""
    shape: Shape
    standoff: Standoff
    strategy: Strategy = Field(default_factory=NormalStrategy)
    processes: tuple[MeasurementProcess, ...] = Field(min_length=1, max_length=MAX_PROCESSES)

    @model_validator(mode="after")
    def _known_subfigures(self) -> Inspection:
        allowed = subfigure_names(self.shape)
        for k, process in enumerate(self.processes):
            for name in process.subfigures or ():
                if name not in allowed:
                    raise ValueError(
                        f"processes[{k}].subfigures: {name!r} is not a sub-figure of a {self.shape.kind}"
                        f" (expected one of {', '.join(allowed)})"
                    )
        ids = [p.id for p in self.processes]
        if len(set(ids)) != len(ids):
            raise ValueError(f"processes: duplicate process ids in {ids}")
        return self


# ------------------------------------------------------------------------------ vehicle and obstacles


_CAMERA_FIELDS = ("sensor_width_mm", "sensor_height_mm", "focal_length_mm", "image_width_px",
                  "image_height_px")


class SensorSpec(MdsMessage):
    """A sensor on a fixed-pan gimbal; its tilt range is in degrees, positive up.

    A camera may say its optics, by name from :data:`shared.cameras.CATALOGUE` (``camera``) or all five
    of sensor size, focal length and image size: its processes can then ask for a ground sample distance
    and an overlap instead of metres (:class:`MeasurementProcess`), and its fields of view follow from
    them (a field of view given as well must agree within half a degree).
    """

    id: str = Field(min_length=1)
    kind: Literal["optical", "thermal", "video", "lidar", "other"] = "optical"
    tilt_min_deg: float = Field(default=-90.0, ge=-90.0, le=90.0)
    tilt_max_deg: float = Field(default=30.0, ge=-90.0, le=90.0)
    horizontal_fov_deg: float | None = Field(default=None, gt=0.0, lt=180.0)
    vertical_fov_deg: float | None = Field(default=None, gt=0.0, lt=180.0)
    camera: str | None = Field(default=None, description="a camera of shared.cameras.CATALOGUE, by name")
    sensor_width_mm: float | None = Field(default=None, gt=0.0, le=100.0)
    sensor_height_mm: float | None = Field(default=None, gt=0.0, le=100.0)
    focal_length_mm: float | None = Field(default=None, gt=0.0, le=2000.0)
    image_width_px: int | None = Field(default=None, gt=0, le=100_000)
    image_height_px: int | None = Field(default=None, gt=0, le=100_000)

    @model_validator(mode="before")
    @classmethod
    def _optics(cls, data: Any) -> Any:
        """A named camera's optics written out; fields of view derived from the optics where not given."""
        if not isinstance(data, dict):
            return data
        data = dict(data)
        name = data.get("camera")
        if name is not None:
            if not isinstance(name, str) or name not in CATALOGUE:
                known = ", ".join(sorted(CATALOGUE))
                raise ValueError(f"camera: {name!r} is not in the catalogue ({known})")
            model = CATALOGUE[name]
            optics = dict(zip(_CAMERA_FIELDS, (model.width_mm, model.height_mm, model.focal_length_mm,
                                               model.width_px, model.height_px), strict=True))
            for key, value in optics.items():  # written out again by a round trip: the same, or an error
                stated = data.get(key)
                if stated is not None and (not isinstance(stated, int | float) or abs(stated - value) > 1e-9):
                    raise ValueError(f"{key}: {stated!r}, but camera {name} has {value:g}: give the camera's "
                                     "name or its optics, not both")
            data.update(optics)
        present = [f for f in _CAMERA_FIELDS if data.get(f) is not None]
        if present and len(present) != len(_CAMERA_FIELDS):
            missing = [f for f in _CAMERA_FIELDS if f not in present]
            raise ValueError(f"camera optics: {', '.join(present)} given without {', '.join(missing)}")
        if present:
            try:
                model = CameraModel(float(data["sensor_width_mm"]), float(data["sensor_height_mm"]),
                                    float(data["focal_length_mm"]), int(data["image_width_px"]),
                                    int(data["image_height_px"]))
                derived = {"horizontal_fov_deg": model.horizontal_fov_deg,
                           "vertical_fov_deg": model.vertical_fov_deg}
            except (TypeError, ValueError, ZeroDivisionError):
                return data  # the field validators name what is wrong
            for key, value in derived.items():
                stated = data.get(key)
                if stated is None:
                    data[key] = value
                elif isinstance(stated, int | float) and abs(float(stated) - value) > 0.5:
                    raise ValueError(f"{key}: {stated:g} deg, but the camera's optics give {value:.2f} deg")
        return data

    @model_validator(mode="after")
    def _range(self) -> SensorSpec:
        if self.tilt_min_deg > self.tilt_max_deg:
            raise ValueError(
                f"tilt_min_deg ({self.tilt_min_deg:g}) exceeds tilt_max_deg ({self.tilt_max_deg:g})"
            )
        return self

    @property
    def camera_model(self) -> CameraModel | None:
        """The optics, where the sensor states them."""
        if self.sensor_width_mm is None:
            return None
        assert self.sensor_height_mm and self.focal_length_mm and self.image_width_px and self.image_height_px
        return CameraModel(self.sensor_width_mm, self.sensor_height_mm, self.focal_length_mm,
                           self.image_width_px, self.image_height_px)


class VehicleSpec(MdsMessage):
    """The drone that flies the mission, its safety envelope and its sensors."""

    id: str = Field(min_length=1)
    model: str = ""
    safety_margin_m: float = Field(default=1.0, ge=0.0, le=MAX_STANDOFF_M,
                                   description="minimum clearance to any solid")
    min_height_above_takeoff_m: float = Field(default=2.0, ge=HEIGHT_LIMITS_M[0], le=HEIGHT_LIMITS_M[1],
                                              description="no waypoint or leg below this height")
    max_upward_tilt_deg: float = Field(
        default=45.0,
        ge=0.0,
        le=90.0,
        description="above this camera tilt the airframe is in the sensor's own line of sight",
    )
    cruise_speed_m_s: float = Field(default=5.0, gt=0.0, le=MAX_CRUISE_SPEED_M_S)
    vertical_speed_m_s: float = Field(default=2.0, gt=0.0, le=MAX_VERTICAL_SPEED_M_S)
    yaw_rate_deg_s: float = Field(default=45.0, gt=0.0, le=MAX_YAW_RATE_DEG_S)
    sensors: tuple[SensorSpec, ...] = Field(min_length=1, max_length=MAX_SENSORS)
    measurement_trigger: Literal["autopilot", "controller"] = Field(
        default="autopilot",
        description="autopilot: camera mission items fire the sensors (Bebop-style); controller: the "
        "onboard measurement controller fires them at each waypoint (DJI/NUC-style)",
    )


class Obstacle(MdsMessage):
    """A solid (or a thin structure such as a cable) to keep clear of; it is not inspected."""

    id: str = Field(min_length=1)
    shape: Shape


class NoFlyVolume(MdsMessage):
    """A vertical prism over a footprint between two heights above take-off (m)."""

    id: str = Field(min_length=1)
    footprint: tuple[LatLon, ...] = Field(min_length=3, max_length=MAX_VERTICES)
    floor_m: float = -1000.0
    ceiling_m: float = 10000.0

    @model_validator(mode="after")
    def _ordered(self) -> NoFlyVolume:
        if self.floor_m >= self.ceiling_m:
            raise ValueError(f"floor_m ({self.floor_m:g}) must be below ceiling_m ({self.ceiling_m:g})")
        return self


class MissionSpec(MdsMessage):
    """A mission: where to take off and land, what flies, what to avoid and what to inspect."""

    SCHEMA = "mds.MissionSpec/6"

    id: str = Field(min_length=1)
    description: str = ""
    takeoff: TakeoffPoint
    landing: GeoPoint = Field(description="within 10 km of the take-off, as every inspected shape's points")
    vehicle: VehicleSpec
    obstacles: tuple[Obstacle, ...] = Field(default=(), max_length=MAX_OBSTACLES)
    no_fly_volumes: tuple[NoFlyVolume, ...] = Field(default=(), max_length=MAX_NO_FLY_VOLUMES)
    inspections: tuple[Inspection, ...] = Field(min_length=1, max_length=MAX_INSPECTIONS)
    visit_order: Literal["pattern", "shortest"] = Field(
        default="pattern",
        description="pattern: predefined per-shape patterns that change few controls per leg; "
        "shortest: shortest path over each inspection's waypoints",
    )

    @field_validator("inspections", "obstacles", "no_fly_volumes")
    @classmethod
    def _unique_ids(cls, items: tuple[Inspection | Obstacle | NoFlyVolume, ...]
                    ) -> tuple[Inspection | Obstacle | NoFlyVolume, ...]:
        seen: dict[str, int] = {}
        for k, item in enumerate(items):
            if item.id in seen:
                raise ValueError(f"items {seen[item.id]} and {k} share the id {item.id!r} (ids must be "
                                 "unique: the plan and its warnings name each by its id)")
            seen[item.id] = k
        return items

    @model_validator(mode="after")
    def _within_operating_radius(self) -> MissionSpec:
        t = self.takeoff
        for path, point in [("landing", self.landing), *_geo_points(self.inspections, "inspections")]:
            d = _ground_distance_m(t.latitude_deg, t.longitude_deg, point.latitude_deg, point.longitude_deg)
            if d > MAX_OPERATING_RADIUS_M:
                raise ValueError(
                    f"{path}: {d / 1000.0:,.1f} km from the take-off point; a mission's landing and "
                    f"inspected shapes must lie within {MAX_OPERATING_RADIUS_M / 1000.0:g} km of it"
                )
        return self

    @model_validator(mode="after")
    def _known_sensors(self) -> MissionSpec:
        sensors = {s.id for s in self.vehicle.sensors}
        for i, inspection in enumerate(self.inspections):
            for k, process in enumerate(inspection.processes):
                if process.sensor_id not in sensors:
                    raise ValueError(
                        f"inspections[{i}].processes[{k}].sensor_id: unknown sensor {process.sensor_id!r}"
                        f" (vehicle has {', '.join(sorted(sensors))})"
                    )
        return self


def _geo_points(value: object, path: str) -> list[tuple[str, GeoPoint]]:
    """Every GeoPoint inside ``value`` (models and tuples, walked in field order) with its field path."""
    if isinstance(value, GeoPoint):
        return [(path, value)]
    if isinstance(value, tuple | list):
        return [p for k, item in enumerate(value) for p in _geo_points(item, f"{path}[{k}]")]
    if isinstance(value, MdsMessage):
        return [p for name in type(value).model_fields
                for p in _geo_points(getattr(value, name), f"{path}.{name}")]
    return []


def _ground_distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Great-circle distance on the mean Earth sphere (haversine, m): ample to bound an operating radius."""
    p1, p2 = math.radians(lat1_deg), math.radians(lat2_deg)
    dlon = math.radians(lon2_deg - lon1_deg)
    h = math.sin((p2 - p1) / 2.0) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dlon / 2.0) ** 2
    return 2.0 * 6_371_008.8 * math.asin(min(1.0, math.sqrt(h)))
