"""graspdata.pose: gripper poses from grasps, depth and pinhole intrinsics, checked against
values computed by hand; the JSON readers' errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from graspdata.errors import DataError
from graspdata.pose import (
    NO_DEPTH,
    OUTSIDE,
    Intrinsics,
    grasp_poses,
    read_extrinsics,
    read_intrinsics,
)
from graspdata.schema import GraspSet

K = Intrinsics(fx=500.0, fy=500.0, cx=32.0, cy=24.0, depth_scale=0.001)  # depth in mm


def plane(z_mm: float, shape=(48, 64)) -> np.ndarray:
    return np.full(shape, z_mm, np.float32)


def test_plane_at_known_distance_gives_exact_position_and_width():
    g = GraspSet.from_params([42.0, 32.0], [24.0, 14.0], [20.0, 10.0], [10.0, 4.0], [0.0, 0.5])
    p = grasp_poses(g, plane(500.0), K)
    # X = (x − cx)·Z/fx: (42 − 32)·0.5/500 = 0.01; (32 − 32) = 0; Y = (14 − 24)·0.5/500 = −0.01
    np.testing.assert_allclose(p.position, [[0.01, 0.0, 0.5], [0.0, -0.01, 0.5]], atol=1e-12)
    # width = w·Z/f: 20·0.5/500 = 0.02 m and 10·0.5/500 = 0.01 m
    np.testing.assert_allclose(p.width, [0.02, 0.01], atol=1e-12)
    np.testing.assert_allclose(p.yaw, [0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(p.rotation[0], np.eye(3), atol=1e-12)
    c, s = math.cos(0.5), math.sin(0.5)
    np.testing.assert_allclose(p.rotation[1], [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-12)
    assert list(p.reason) == ["", ""]
    pose = p.to_json(0)
    assert pose["frame"] == "camera" and pose["approach"] == [0.0, 0.0, 1.0]
    assert pose["closing"] == [1.0, 0.0, 0.0] and pose["width"] == pytest.approx(0.02)


def test_unequal_focal_lengths_change_yaw_and_width():
    k = Intrinsics(fx=400.0, fy=800.0, cx=32.0, cy=24.0)
    g = GraspSet.from_params([32.0], [24.0], [40.0], [8.0], [math.pi / 4])
    p = grasp_poses(g, plane(2.0), k)  # metres, depth_scale 1
    # direction (cos θ / fx, sin θ / fy) ∝ (1/400, 1/800): yaw = atan(1/2)
    assert p.yaw[0] == pytest.approx(math.atan(0.5))
    # width = w·Z·‖(cos θ/fx, sin θ/fy)‖ = 40·2·√(1/400² + 1/800²)·√½
    assert p.width[0] == pytest.approx(40 * 2 * math.sqrt(1 / 400**2 + 1 / 800**2) / math.sqrt(2))


@pytest.mark.parametrize("theta", [0.0, 0.3, 1.2, 2.9])
def test_tilted_plane_median_is_the_depth_at_the_centre(theta):
    # z = 500 + 2·(u − 40) + 1·(v − 20) mm: linear, and the pixel set inside a rectangle centred
    # on a pixel centre is point-symmetric, so the median is the centre's value, 500 mm.
    v, u = np.mgrid[0:48, 0:64]
    d = (500.0 + 2.0 * (u - 40) + 1.0 * (v - 20)).astype(np.float32)
    g = GraspSet.from_params([40.0], [20.0], [16.0], [6.0], [theta])
    p = grasp_poses(g, d, K)
    assert p.depth[0] == pytest.approx(0.5, abs=1e-9)
    assert p.width[0] == pytest.approx(16 * 0.5 / 500)  # the projection parallel to the image


def test_holes_are_left_out_of_the_median():
    # Axis-aligned rectangle x ∈ [32, 52], y ∈ [19, 29] on z = 500 + (u − 42) mm; holes (0 and
    # NaN) left of u = 42 leave columns 42..52, whose median column 47 gives 505 mm.
    v, u = np.mgrid[0:48, 0:64]
    d = (500.0 + (u - 42)).astype(np.float32)
    d[:, :42] = 0.0
    d[:10, :42] = np.nan
    g = GraspSet.from_params([42.0], [24.0], [20.0], [10.0], [0.0])
    p = grasp_poses(g, d, K)
    assert p.depth[0] == pytest.approx(0.505)
    assert p.position[0, 0] == pytest.approx((42 - 32) * 0.505 / 500)


def test_no_valid_depth_or_outside_the_image_gives_no_pose():
    d = plane(500.0)
    d[20:29, 36:49] = 0.0  # a hole covering the whole first rectangle
    g = GraspSet.from_params(
        [42.0, 200.0, 10.0], [24.0, 24.0, 10.0], [8.0, 8.0, 4.0], [4.0] * 3, [0.0] * 3
    )
    p = grasp_poses(g, d, K)
    assert list(p.reason) == [NO_DEPTH, OUTSIDE, ""]
    assert p.to_json(0) is None and p.to_json(1) is None and p.to_json(2) is not None
    assert np.isnan(p.position[:2]).all()


def test_range_depth_is_turned_into_z_along_each_ray():
    # A plane at Z = 0.8 m stored as range r = Z·√(1 + ((u − cx)/fx)² + ((v − cy)/fy)²).
    k = Intrinsics(fx=60.0, fy=60.0, cx=32.0, cy=24.0, depth_kind="range")
    v, u = np.mgrid[0:48, 0:64]
    r = 0.8 * np.sqrt(1 + ((u - 32) / 60.0) ** 2 + ((v - 24) / 60.0) ** 2)
    g = GraspSet.from_params([10.0], [40.0], [12.0], [6.0], [0.7])
    p = grasp_poses(g, r, k)
    assert p.depth[0] == pytest.approx(0.8, abs=1e-6)


def test_extrinsics_by_hand():
    # T: rotate 90° about z (x → y, y → −x) and translate by (1, 2, 3).
    T = np.array([[0, -1, 0, 1], [1, 0, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]], float)
    g = GraspSet.from_params([42.0], [24.0], [20.0], [10.0], [0.0])
    p = grasp_poses(g, plane(500.0), K, T)
    # camera (0.01, 0, 0.5) → (−0, 0.01, 0.5) + (1, 2, 3)
    np.testing.assert_allclose(p.position[0], [1.0, 2.01, 3.5], atol=1e-12)
    # closing axis camera x → base y; approach camera z → base z
    np.testing.assert_allclose(p.rotation[0][:, 0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(p.rotation[0][:, 2], [0, 0, 1], atol=1e-12)
    assert p.frame == "base" and p.to_json(0)["frame"] == "base"
    assert p.width[0] == pytest.approx(0.02)  # a rigid transform keeps the width


def test_json_readers(tmp_path):
    f = tmp_path / "K.json"
    f.write_text(json.dumps({"fx": 600, "fy": 610, "cx": 319.5, "cy": 239.5, "depth_scale": 0.001}))
    assert read_intrinsics(f) == Intrinsics(600.0, 610.0, 319.5, 239.5, 0.001)
    for bad, msg in (
        ({"fx": 600, "fy": 610, "cx": 1}, "missing field 'cy'"),
        ({"fx": -1, "fy": 1, "cx": 1, "cy": 1}, "fx must be a positive number"),
        ({"fx": 1, "fy": 1, "cx": 1, "cy": 1, "k1": 0}, "unknown field 'k1'"),
        ({"fx": 1, "fy": 1, "cx": 1, "cy": 1, "depth": "disparity"}, "depth must be one of"),
    ):
        f.write_text(json.dumps(bad))
        with pytest.raises(DataError, match=msg) as e:
            read_intrinsics(f)
        assert "K.json" in str(e.value)
    t = tmp_path / "T.json"
    good = [[1, 0, 0, 0.1], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
    t.write_text(json.dumps({"camera_to_base": good}))
    np.testing.assert_array_equal(read_extrinsics(t), good)
    for bad, msg in (
        (
            {"camera_to_base": [[2, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]},
            "not a rotation",
        ),
        (
            {"camera_to_base": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, -1, 0], [0, 0, 0, 1]]},
            "not a rotation",
        ),
        ({"camera_to_base": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}, "4 rows of 4"),
        ({"camera_to_base": [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 1, 1]]}, "last row"),
        ([1, 2], "expected a JSON object"),
    ):
        t.write_text(json.dumps(bad))
        with pytest.raises(DataError, match=msg):
            read_extrinsics(t)


def test_rectangle_thinner_than_a_pixel_uses_the_centre_pixel():
    v, u = np.mgrid[0:48, 0:64]
    d = (500.0 + (u - 42)).astype(np.float32)
    g = GraspSet.from_params([42.4], [24.3], [0.4], [0.2], [0.0])  # covers no pixel centre
    p = grasp_poses(g, d, K)
    assert p.reason[0] == "" and p.depth[0] == pytest.approx(0.5)  # pixel (42, 24)
