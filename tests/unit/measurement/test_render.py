"""The renderer: pinhole geometry against analytic pixels, occlusion, thermal map, a real mission scene."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

from services.calculation.outputs import load_mission
from services.calculation.planner import plan_mission
from services.measurement.camera import CameraIntrinsics, CameraPose
from services.measurement.render import Renderer
from services.measurement.scene import Scene, build_scene, triangulate_polygon

ROOT = Path(__file__).resolve().parents[3]


def _square_scene(centre, half: float = 0.05, normal_axis: int = 1, temp: float = 40.0) -> Scene:
    c = np.asarray(centre, dtype=float)
    a, b = [k for k in range(3) if k != normal_axis]
    corners = []
    for da, db in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        p = c.copy()
        p[a] += da * half
        p[b] += db * half
        corners.append(p)
    q = np.array(corners)
    tris = np.array([[q[0], q[1], q[2]], [q[0], q[2], q[3]]])
    z = np.zeros((0, 3))
    return Scene(
        tris,
        np.full((2, 3), 0.5),
        np.full(2, temp),
        ("sq", "sq"),
        np.zeros((0, 2, 3)),
        z,
        np.zeros(0),
        z,
        z,
        np.zeros(0),
    )


def test_intrinsics_from_fov_are_the_pinhole_formula() -> None:
    k = CameraIntrinsics.from_fov(640, 480, 90.0)
    assert k.fx_px == pytest.approx(320.0) and k.fy_px == pytest.approx(320.0)
    assert (k.cx_px, k.cy_px) == (320.0, 240.0)
    k2 = CameraIntrinsics.from_fov(640, 480, 70.0, 50.0)
    assert k2.fy_px == pytest.approx(240.0 / math.tan(math.radians(25.0)))


@pytest.mark.parametrize(
    ("pose", "point", "expected_uv"),
    [
        # looking north, level: a point 10 m ahead, 2 m east, 1 m up -> right of and above the centre
        (CameraPose((0.0, 0.0, 5.0), 0.0, 0.0), (2.0, 10.0, 6.0), (320.0 + 320.0 * 0.2, 240.0 - 320.0 * 0.1)),
        # looking east: 1 m south of the axis is to the right
        (CameraPose((0.0, 0.0, 5.0), 90.0, 0.0), (10.0, -1.0, 5.0), (320.0 + 32.0, 240.0)),
        # straight down: the point below is the centre; north is up in the image
        (CameraPose((0.0, 0.0, 20.0), 0.0, -90.0), (0.0, 2.0, 0.5), (320.0, 240.0 - 320.0 * 2.0 / 19.5)),
        # 30 deg down, looking west: a point on the line of sight projects to the centre
        (
            CameraPose((0.0, 0.0, 10.0), 270.0, -30.0),
            (-10.0 * math.cos(math.radians(30)), 0.0, 10.0 - 10.0 * math.sin(math.radians(30))),
            (320.0, 240.0),
        ),
    ],
)
def test_known_3d_point_lands_on_the_expected_pixel(pose, point, expected_uv) -> None:
    k = CameraIntrinsics.from_fov(640, 480, 90.0)
    uv = k.project(pose.enu_to_cam(np.array([point])))[0]
    assert_allclose(uv, expected_uv, atol=1e-6)
    # and the renderer draws a small square around that point on exactly that pixel
    n_axis = int(np.argmax(np.abs(pose.rotation_enu_to_cam[2])))
    depth = float(pose.enu_to_cam(np.array(point))[2])
    half = 1.5 * depth / k.fx_px  # a square 3 pixels wide
    frame = Renderer(_square_scene(point, half=half, normal_axis=n_axis)).render(k, pose)
    i, j = math.floor(expected_uv[0]), math.floor(expected_uv[1])
    assert frame.owner[j, i] >= 0, "the square is not drawn at the expected pixel"
    hit = np.argwhere(frame.owner >= 0)
    assert np.all(np.abs(hit - [j, i]) <= 3), "the square is drawn elsewhere too"
    assert frame.depth_m[j, i] == pytest.approx(
        depth, rel=5e-3
    )  # the pixel centre is off the point by < 1 px
    assert frame.visible([point])[0]


def test_occluded_point_is_not_visible_and_thermal_shows_the_temperature() -> None:
    k = CameraIntrinsics.from_fov(160, 120, 60.0)
    pose = CameraPose((0.0, 0.0, 5.0), 0.0, 0.0)
    frame = Renderer(_square_scene((0.0, 5.0, 5.0), half=1.0, temp=40.0)).render(k, pose)
    assert not frame.visible([(0.0, 10.0, 5.0)])[0]  # behind the wall
    assert frame.visible([(0.0, 5.0, 5.0), (0.0, 3.0, 5.0)]).all()
    assert not frame.visible([(0.0, -3.0, 5.0)])[0]  # behind the camera
    temp = frame.temperature_c
    assert 40.0 <= temp[60, 80] <= 48.0
    assert temp[2, 80] == pytest.approx(-20.0)  # sky
    rgb = frame.thermal_rgb()
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    assert rgb[60, 80].sum() > rgb[2, 80].sum()  # the warm wall is brighter on the inferno scale


def test_ear_clipping_covers_a_concave_polygon() -> None:
    l_shape = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]], dtype=float)
    tris = triangulate_polygon(l_shape, np.array([0.0, 0.0, 1.0]))
    area = 0.5 * np.abs(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0])[:, 2]).sum()
    assert len(tris) == 4 and area == pytest.approx(3.0)


def test_each_waypoint_sees_its_own_sampling_points() -> None:
    mission = load_mission(ROOT / "examples" / "complex.yaml")
    plan = plan_mission(mission).flight_plan
    scene = build_scene(mission)
    assert len(scene.triangles_enu_m) > 100
    renderer = Renderer(scene)
    k = CameraIntrinsics.from_fov(160, 120, 70.0)
    inspections = [w for w in plan.waypoints if w.role == "inspection" and w.targets][::25]
    seen = total = 0
    for w in inspections:
        frame = renderer.render(k, CameraPose(w.position_enu_m, w.yaw_deg, w.tilt_deg))
        v = frame.visible(np.array([t.point_enu_m for t in w.targets]))
        seen += int(v.sum())
        total += len(v)
    assert total and seen / total >= 0.9, f"only {seen} of {total} targets visible from their waypoints"
