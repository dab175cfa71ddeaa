"""Exports: WPL 110 that pymavlink reads back, a QGroundControl .plan, GeoJSON and KML."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pymavlink import mavwp

from shared.files import write_files_atomically
from shared.mavlink.exports import export_files, geojson, kml, plan_json, wpl
from shared.mavlink.translation import translate


def test_wpl_is_read_back_by_pymavlink(planned, tmp_path: Path) -> None:
    mission, plan, meas = planned("hv_tower")
    mav = translate(plan, meas, mission, max_items=100_000)[0]
    text = wpl(mav)
    assert text.startswith("QGC WPL 110\n") and "\r" not in text
    path = tmp_path / "mission.waypoints"
    path.write_text(text)
    loader = mavwp.MAVWPLoader()
    assert loader.load(str(path)) == len(mav.items) + 1  # + the home line
    home = loader.wp(0)
    assert (home.x, home.y) == pytest.approx((mav.home_latitude_deg, mav.home_longitude_deg))
    for item in mav.items:
        read = loader.wp(item.seq + 1)
        assert (read.command, read.frame) == (item.command, item.frame)
        assert (read.x, read.y, read.z) == pytest.approx((item.x, item.y, item.z), abs=1e-6)
        if item.param4 is not None:
            assert read.param4 == pytest.approx(item.param4)


def test_plan_file_is_plain_qgc_json(planned) -> None:
    mission, plan, meas = planned("complex")
    mav = translate(plan, meas, mission, max_items=100_000)[0]
    doc = json.loads(json.dumps(plan_json(mav, mission), allow_nan=False))
    assert doc["fileType"] == "Plan" and doc["mission"]["version"] == 2
    assert doc["mission"]["plannedHomePosition"][:2] == [mav.home_latitude_deg, mav.home_longitude_deg]
    items = doc["mission"]["items"]
    assert len(items) == len(mav.items) and {i["type"] for i in items} == {"SimpleItem"}
    assert all(len(i["params"]) == 7 for i in items)
    assert len(doc["geoFence"]["polygons"]) == len(mission.no_fly_volumes)
    assert all(p["inclusion"] is False for p in doc["geoFence"]["polygons"])


def test_geojson_and_kml(planned) -> None:
    mission, plan, _ = planned("complex")
    trajectory = np.array(
        [[w.latitude_deg, w.longitude_deg, 655.0 + w.height_above_takeoff_m] for w in plan.waypoints]
    )
    doc = geojson(plan, mission, trajectory)
    kinds = [f["properties"]["kind"] for f in doc["features"]]
    assert kinds.count("waypoint") == len(plan.waypoints)
    assert "predicted_trajectory" in kinds and "flight_plan" in kinds
    first = next(f for f in doc["features"] if f["properties"]["kind"] == "waypoint")
    lon, lat, _ = first["geometry"]["coordinates"]
    assert (lat, lon) == pytest.approx((plan.waypoints[0].latitude_deg, plan.waypoints[0].longitude_deg))
    root = ET.fromstring(kml(plan, mission, trajectory).encode())
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    assert len(root.findall(".//k:Placemark", ns)) == len(plan.waypoints) + 2


def test_several_flights_get_numbered_files(planned, tmp_path: Path) -> None:
    mission, plan, meas = planned("complex")
    missions = translate(plan, meas, mission, max_items=200)
    files = export_files(missions, plan, mission)
    assert "mission.waypoints" not in files
    assert {f"mission.flight{k}.waypoints" for k in range(1, len(missions) + 1)} <= set(files)
    written = write_files_atomically(tmp_path, files)
    assert sorted(p.name for p in written) == sorted(files)
    assert not list(tmp_path.glob(".*.tmp"))


def test_atomic_write_leaves_nothing_on_failure(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="directory"):
        write_files_atomically(tmp_path, {"a.txt": "x", "../b.txt": "y"})
    assert list(tmp_path.iterdir()) == []


def test_geodata_says_what_it_means(planned, tmp_path: Path) -> None:
    """Issue 19 item 3: the no-fly volumes in the KML as in the GeoJSON, coordinates rounded to what they
    mean (1e-7 degrees, centimetres), the GeoJSON saying what its altitudes are, files readable by others."""
    import json
    import os
    import re
    import stat

    mission, plan, _ = planned("hv_tower")
    assert mission.no_fly_volumes
    doc = geojson(plan, mission)
    assert "above mean sea level" in doc["altitude"] and "ellipsoid" in doc["altitude"]
    numbers = [json.dumps(f["geometry"]["coordinates"]) for f in doc["features"]]
    numbers += [json.dumps(f["properties"]) for f in doc["features"]]
    assert not [n for n in numbers if re.search(r"\d\.\d{8,}", n)]
    root = ET.fromstring(kml(plan, mission).encode())
    ns = {"k": "http://www.opengis.net/kml/2.2"}
    polygons = root.findall(".//k:Placemark/k:Polygon", ns)
    assert len(polygons) == len(mission.no_fly_volumes)
    ring = polygons[0].find(".//k:coordinates", ns).text.split()
    volume = mission.no_fly_volumes[0]
    assert len(ring) == len(volume.footprint) + 1 and ring[0] == ring[-1]
    lon, lat, alt = map(float, ring[0].split(","))
    assert (lat, lon) == pytest.approx(
        (volume.footprint[0].latitude_deg, volume.footprint[0].longitude_deg), abs=1e-7)
    assert alt == pytest.approx(plan.origin.altitude_amsl_m + min(volume.ceiling_m, 2000.0), abs=0.01)
    old = os.umask(0o022)
    try:
        (written,) = write_files_atomically(tmp_path, {"mission.kml": kml(plan, mission)})
    finally:
        os.umask(old)
    assert stat.S_IMODE(written.stat().st_mode) == 0o644
