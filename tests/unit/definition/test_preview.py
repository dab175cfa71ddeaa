"""The camera preview endpoint: a PNG of what a sensor sees from a waypoint, under the mission rules."""

from __future__ import annotations

import io
from typing import Any

import numpy as np
import pytest
from fastapi.testclient import TestClient
from PIL import Image

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def create(client: TestClient, world: Any, spec: dict[str, Any], who: str = "alice") -> str:
    response = client.post("/api/missions", json=spec, headers=world.auth(who))
    assert response.status_code == 201, response.text
    return str(response.json()["id"])


def calculated(client: TestClient, world: Any, spec: dict[str, Any]) -> str:
    mission_id = create(client, world, spec)
    response = client.post(f"/api/missions/{mission_id}/generate", headers=world.auth("alice"))
    assert response.status_code == 200, response.text
    return mission_id


def preview(
    client: TestClient, world: Any, mission_id: str, waypoint: object, who: str = "alice", **query: Any
) -> Any:
    return client.get(
        f"/api/missions/{mission_id}/waypoints/{waypoint}/preview.png", params=query, headers=world.auth(who)
    )


def pixels(response: Any) -> np.ndarray:
    assert response.status_code == 200, response.text
    assert response.headers["content-type"] == "image/png"
    assert response.content.startswith(PNG_MAGIC)
    return np.asarray(Image.open(io.BytesIO(response.content)).convert("RGB"))


def test_a_waypoint_preview_is_a_png_of_the_sensor_view(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission_id = calculated(client, world, spec_json)
    response = preview(client, world, mission_id, 1)
    image = pixels(response)
    assert image.shape == (480, 640, 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10, "a scene, not a blank frame"
    # the fake plan's inspection waypoint: camera 'cam' measures there, gimbal at -10 deg
    assert response.headers["x-mds-sensor"] == "cam (optical)"
    assert float(response.headers["x-mds-tilt-deg"]) == pytest.approx(-10.0)
    assert response.headers["cache-control"] == "no-store"

    small = pixels(preview(client, world, mission_id, 1, width=320, height=240))
    assert small.shape == (240, 320, 3)
    other = pixels(preview(client, world, mission_id, 0))
    assert not np.array_equal(other, image), "another waypoint, another view"


def test_each_sensor_is_rendered_as_itself(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    spec_json["vehicle"]["sensors"].append({"id": "ir", "kind": "thermal", "horizontal_fov_deg": 40.0})
    mission_id = calculated(client, world, spec_json)
    optical = preview(client, world, mission_id, 1, sensor="cam")
    thermal = preview(client, world, mission_id, 1, sensor="ir")
    assert thermal.headers["x-mds-sensor"] == "ir (thermal)"
    assert not np.array_equal(pixels(optical), pixels(thermal))


def test_a_mission_without_a_plan_is_404(client: TestClient, world: Any, spec_json: dict[str, Any]) -> None:
    mission_id = create(client, world, spec_json)
    response = preview(client, world, mission_id, 0)
    assert response.status_code == 404
    assert "generate it first" in response.json()["message"]


def test_a_waypoint_not_in_the_plan_is_404_and_a_bad_index_422(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission_id = calculated(client, world, spec_json)
    beyond = preview(client, world, mission_id, 3)
    assert beyond.status_code == 404
    expected = f"no waypoint 3 in the flight plan of mission {mission_id} (it has 3: 0-2)"
    assert beyond.json()["message"] == expected
    for bad in (-1, "one", 1.5):
        response = preview(client, world, mission_id, bad)
        assert response.status_code == 422, (bad, response.text)
        assert "waypoint_index" in response.json()["message"]


def test_an_unknown_sensor_or_size_is_422_naming_what_is_allowed(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission_id = calculated(client, world, spec_json)
    response = preview(client, world, mission_id, 1, sensor="lidar9")
    assert response.status_code == 422
    assert response.json()["message"].endswith("it carries: cam")
    for size in ({"width": 10}, {"height": 5000}):
        response = preview(client, world, mission_id, 1, **size)
        assert response.status_code == 422, size
        assert next(iter(size)) in response.json()["message"]


def test_only_the_owner_and_the_assigned_pilot_see_the_preview(
    client: TestClient, world: Any, spec_json: dict[str, Any]
) -> None:
    mission_id = calculated(client, world, spec_json)
    assert preview(client, world, mission_id, 1, who="bob").status_code == 404, "as if it did not exist"
    assert preview(client, world, mission_id, 1, who="p1").status_code == 404, "not assigned yet"
    no_token = client.get(f"/api/missions/{mission_id}/waypoints/1/preview.png")
    assert no_token.status_code == 401
    approved = client.post(
        f"/api/missions/{mission_id}/approve", json={"pilot_id": "p1"}, headers=world.auth("alice")
    )
    assert approved.status_code == 200, approved.text
    pixels(preview(client, world, mission_id, 1, who="p1"))
    assert preview(client, world, mission_id, 1, who="p2").status_code == 404
    assert preview(client, world, "m-nobody", 1).status_code == 404
