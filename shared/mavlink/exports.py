"""Mission exports for ground stations and GIS tools: QGC WPL 110, QGroundControl .plan, GeoJSON, KML.

Both mission formats carry plain mission items only (no complex items), so any ground station or SDK
that reads them loads the mission as it is. Coordinates: WPL and .plan use degrees and metres above
home; GeoJSON uses [longitude, latitude, altitude AMSL] (RFC 7946 order); KML uses absolute altitudes.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import Any
from xml.sax.saxutils import escape

import numpy as np
from numpy.typing import NDArray

from shared.messages.mavlink import MavItem, MavMission
from shared.messages.mission import HEIGHT_LIMITS_M, MissionSpec
from shared.messages.plan import FlightPlan

__all__ = ["export_files", "geojson", "kml", "plan_json", "wpl"]

_QGC_VEHICLE_MULTIROTOR = 2


def _num(value: float | None) -> str:
    if value is None:
        return "nan"
    value += 0.0  # no "-0"
    return f"{value:.8f}" if abs(value) < 1e3 else f"{value:.6f}"


def wpl(mission: MavMission) -> str:
    """QGC WPL 110 text: line 0 is the planned home (as QGroundControl writes it), then the items.

    Columns: seq, current, frame, command, param1-4, x (lat), y (lon), z (alt), autocontinue; tabs,
    LF line endings. Items are renumbered from 1 because line 0 is home.
    """
    lines = ["QGC WPL 110"]
    lines.append(
        "\t".join(
            [
                "0",
                "1",
                "0",
                "16",
                "0",
                "0",
                "0",
                "0",
                f"{mission.home_latitude_deg:.8f}",
                f"{mission.home_longitude_deg:.8f}",
                f"{mission.home_altitude_amsl_m:.3f}",
                "1",
            ]
        )
    )
    for item in mission.items:
        lines.append(
            "\t".join(
                [
                    str(item.seq + 1),
                    "0",
                    str(item.frame),
                    str(item.command),
                    _num(item.param1),
                    _num(item.param2),
                    _num(item.param3),
                    _num(item.param4),
                    f"{item.x:.8f}",
                    f"{item.y:.8f}",
                    f"{item.z:.6f}",
                    str(item.autocontinue),
                ]
            )
        )
    return "\n".join(lines) + "\n"


def _plan_item(item: MavItem) -> dict[str, Any]:
    positional = item.frame in (0, 3, 6, 10)
    entry: dict[str, Any] = {
        "type": "SimpleItem",
        "autoContinue": bool(item.autocontinue),
        "command": item.command,
        "doJumpId": item.seq + 1,
        "frame": item.frame,
        "params": [item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z],
    }
    if positional:
        entry |= {"Altitude": item.z, "AltitudeMode": 1, "AMSLAltAboveTerrain": None}
    return entry


def plan_json(mission: MavMission, spec: MissionSpec) -> dict[str, Any]:
    """A QGroundControl ``.plan`` document: planned home, plain items, geofence and rally points."""
    polygons = []
    for volume in spec.no_fly_volumes:
        polygons.append(
            {
                "inclusion": False,
                "version": 1,
                "polygon": [[v.latitude_deg, v.longitude_deg] for v in volume.footprint],
            }
        )
    return {
        "fileType": "Plan",
        "version": 1,
        "groundStation": "MDS",
        "mission": {
            "version": 2,
            "firmwareType": 12 if mission.profile == "px4" else 3,
            "vehicleType": _QGC_VEHICLE_MULTIROTOR,
            "cruiseSpeed": mission.cruise_speed_m_s,
            "hoverSpeed": mission.cruise_speed_m_s,
            "plannedHomePosition": [
                mission.home_latitude_deg,
                mission.home_longitude_deg,
                mission.home_altitude_amsl_m,
            ],
            "items": [_plan_item(item) for item in mission.items],
        },
        "geoFence": {"version": 2, "circles": [], "polygons": polygons},
        "rallyPoints": {"version": 2, "points": [[r.x, r.y, r.z] for r in mission.rally]},
    }


def _amsl(plan: FlightPlan, height_m: float) -> float:
    return plan.origin.altitude_amsl_m + height_m


def _lonlat(lon: float, lat: float) -> list[float]:
    """A horizontal position to what it means: 1e-7 degrees (about 1 cm; MAVLink's own degE7)."""
    return [round(float(lon), 7), round(float(lat), 7)]


def _position(lon: float, lat: float, alt: float) -> list[float]:
    """A GeoJSON position: 1e-7 degrees, altitude to the centimetre."""
    return [*_lonlat(lon, lat), round(float(alt), 2)]


ALTITUDE_NOTE = ("altitudes are metres above mean sea level (the take-off's altitude_amsl_m plus the height "
                 "above it), not RFC 7946's height above the WGS 84 ellipsoid: add the site's geoid "
                 "undulation (EGM96; about +50 m at the examples' site near Madrid) for ellipsoidal heights")
"""What a GeoJSON export says of its altitudes: MDS has no geoid model to convert them with."""


def geojson(
    plan: FlightPlan, spec: MissionSpec, trajectory_lla: NDArray[np.float64] | None = None
) -> dict[str, Any]:
    """GeoJSON FeatureCollection: waypoints, the planned path, the predicted trajectory, no-fly volumes.

    ``trajectory_lla``: (N, 3) latitude deg, longitude deg, altitude AMSL m, or None.
    """
    features: list[dict[str, Any]] = []
    for wp in plan.waypoints:
        features.append(
            {
                "type": "Feature",
                "geometry": {
                    "type": "Point",
                    "coordinates": _position(wp.longitude_deg, wp.latitude_deg,
                                             _amsl(plan, wp.height_above_takeoff_m)),
                },
                "properties": {
                    "kind": "waypoint",
                    "index": wp.index,
                    "role": wp.role,
                    "yaw_deg": round(wp.yaw_deg, 2),
                    "tilt_deg": round(wp.tilt_deg, 2),
                    "hover_s": round(wp.hover_s, 2),
                    "height_above_takeoff_m": round(wp.height_above_takeoff_m, 2),
                    "inspection_id": wp.inspection_id,
                    "targets": len(wp.targets),
                },
            }
        )
    features.append(
        {
            "type": "Feature",
            "geometry": {
                "type": "LineString",
                "coordinates": [
                    _position(wp.longitude_deg, wp.latitude_deg, _amsl(plan, wp.height_above_takeoff_m))
                    for wp in plan.waypoints
                ],
            },
            "properties": {
                "kind": "flight_plan",
                "mission_id": plan.mission_id,
                "length_m": round(plan.total_length_m, 2),
            },
        }
    )
    if trajectory_lla is not None and len(trajectory_lla) >= 2:
        step = max(1, len(trajectory_lla) // 5000)  # keep files GIS-friendly
        coords = [_position(lon, lat, alt) for lat, lon, alt in trajectory_lla[::step]]
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "LineString", "coordinates": coords},
                "properties": {"kind": "predicted_trajectory", "samples": len(coords)},
            }
        )
    for volume in spec.no_fly_volumes:
        ring = [_lonlat(v.longitude_deg, v.latitude_deg) for v in volume.footprint]
        ring.append(ring[0])
        features.append(
            {
                "type": "Feature",
                "geometry": {"type": "Polygon", "coordinates": [ring]},
                "properties": {
                    "kind": "no_fly",
                    "id": volume.id,
                    "floor_m": volume.floor_m,
                    "ceiling_m": volume.ceiling_m,
                },
            }
        )
    return {"type": "FeatureCollection", "altitude": ALTITUDE_NOTE, "features": features}


def kml(plan: FlightPlan, spec: MissionSpec, trajectory_lla: NDArray[np.float64] | None = None) -> str:
    """KML 2.2 document with the waypoints, the planned path, the predicted trajectory and the no-fly
    volumes (each a column up to its ceiling)."""

    def coords(points: Sequence[tuple[float, float, float]]) -> str:
        return " ".join(f"{lon:.7f},{lat:.7f},{alt:.2f}" for lat, lon, alt in points)

    marks = []
    for wp in plan.waypoints:
        alt = _amsl(plan, wp.height_above_takeoff_m)
        marks.append(
            f"<Placemark><name>{wp.index} {escape(wp.role)}</name>"
            f"<description>yaw {wp.yaw_deg:.1f} deg, tilt {wp.tilt_deg:.1f} deg, hover {wp.hover_s:.1f} s"
            f"</description><styleUrl>#wp</styleUrl><Point><altitudeMode>absolute</altitudeMode>"
            f"<coordinates>{coords([(wp.latitude_deg, wp.longitude_deg, alt)])}</coordinates></Point>"
            f"</Placemark>"
        )
    path = [
        (wp.latitude_deg, wp.longitude_deg, _amsl(plan, wp.height_above_takeoff_m)) for wp in plan.waypoints
    ]
    marks.append(
        f"<Placemark><name>flight plan</name><styleUrl>#plan</styleUrl><LineString>"
        f"<altitudeMode>absolute</altitudeMode><coordinates>{coords(path)}</coordinates>"
        f"</LineString></Placemark>"
    )
    if trajectory_lla is not None and len(trajectory_lla) >= 2:
        step = max(1, len(trajectory_lla) // 5000)
        points = [(float(a), float(b), float(c)) for a, b, c in trajectory_lla[::step]]
        marks.append(
            f"<Placemark><name>predicted trajectory</name><styleUrl>#traj</styleUrl><LineString>"
            f"<altitudeMode>absolute</altitudeMode><coordinates>{coords(points)}</coordinates>"
            f"</LineString></Placemark>"
        )
    for volume in spec.no_fly_volumes:
        # a column from the ground to its ceiling (the fence the vehicle gets has no floor either: a
        # footprint); an open ceiling drawn at the highest a mission may fly
        top = _amsl(plan, min(volume.ceiling_m, HEIGHT_LIMITS_M[1]))
        ring = [(v.latitude_deg, v.longitude_deg, top) for v in volume.footprint]
        ring.append(ring[0])
        marks.append(
            f"<Placemark><name>no-fly {escape(volume.id)}</name><description>no-fly volume, floor "
            f"{volume.floor_m:g} m, ceiling {volume.ceiling_m:g} m above take-off (fenced as its footprint)"
            f"</description><styleUrl>#nofly</styleUrl><Polygon><extrude>1</extrude>"
            f"<altitudeMode>absolute</altitudeMode><outerBoundaryIs><LinearRing><coordinates>{coords(ring)}"
            f"</coordinates></LinearRing></outerBoundaryIs></Polygon></Placemark>"
        )
    styles = (
        '<Style id="wp"><IconStyle><scale>0.6</scale></IconStyle></Style>'
        '<Style id="plan"><LineStyle><color>ff00a5ff</color><width>2</width></LineStyle></Style>'
        '<Style id="traj"><LineStyle><color>ffff00ff</color><width>2</width></LineStyle></Style>'
        '<Style id="nofly"><LineStyle><color>ff0000ff</color><width>2</width></LineStyle>'
        '<PolyStyle><color>550000ff</color></PolyStyle></Style>'
    )
    return (
        '<?xml version="1.0" encoding="UTF-8"?>\n<kml xmlns="http://www.opengis.net/kml/2.2"><Document>'
        f"<name>{escape(spec.id)}</name><description>{escape(spec.description)}</description>"
        f"{styles}{''.join(marks)}</Document></kml>\n"
    )


EXPORT_PATTERNS = ("mission.waypoints", "mission.plan", "mission.flight*.waypoints", "mission.flight*.plan")
"""The MAVLink files :func:`export_files` may write: one flight's, or flight k's of several."""


def export_files(
    missions: Sequence[MavMission],
    plan: FlightPlan,
    spec: MissionSpec,
    trajectory_lla: NDArray[np.float64] | None = None,
) -> dict[str, str]:
    """File name -> content of every export: one flight writes ``mission.waypoints`` and ``mission.plan``;
    several write ``mission.flight<k>.waypoints`` and ``.plan`` for k = 1..n. Plus GeoJSON and KML."""
    files: dict[str, str] = {}
    for mission in missions:
        stem = "mission" if len(missions) == 1 else f"mission.flight{mission.flight_index + 1}"
        files[f"{stem}.waypoints"] = wpl(mission)
        files[f"{stem}.plan"] = json.dumps(plan_json(mission, spec), indent=2, allow_nan=False) + "\n"
    files["mission.geojson"] = json.dumps(geojson(plan, spec, trajectory_lla), allow_nan=False) + "\n"
    files["mission.kml"] = kml(plan, spec, trajectory_lla)
    return files
