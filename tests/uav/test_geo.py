"""Geolocation against analytic pixel/pose cases (spec §9, the thesis's future work)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from firesight.errors import InputError
from firesight.uav.camera import Camera, Pose
from firesight.uav.geo import GeoEstimate, HeightMap, fuse, geolocate, ground_point
from firesight.uav.params import CameraParams

CAM = Camera()
CX, CY = CAM.K[0, 2], CAM.K[1, 2]
FX, FY = CAM.K[0, 0], CAM.K[1, 1]


def test_table_3_2_intrinsics():
    assert CAM.size == (752, 582)
    assert FX == pytest.approx(3.6 * 752 / 4.8)  # 564 px
    assert FY == pytest.approx(3.6 * 582 / 3.6)  # 582 px


def test_nadir_principal_point_is_below_the_vehicle():
    assert ground_point(CAM, Pose(1.0, 2.0, 1.5), CX, CY) == pytest.approx((1.0, 2.0))


def test_nadir_pixel_offsets_at_yaw_0():
    # image right = vehicle right = −y; image up = forward = +x
    x, y = ground_point(CAM, Pose(1.0, 2.0, 3.0), CX + 100, CY)
    assert (x, y) == pytest.approx((1.0, 2.0 - 100 * 3.0 / FX))
    x, y = ground_point(CAM, Pose(1.0, 2.0, 3.0), CX, CY - 50)
    assert (x, y) == pytest.approx((1.0 + 50 * 3.0 / FY, 2.0))


def test_yaw_rotates_the_footprint():
    # yaw 90°: forward = +y, right = +x
    x, y = ground_point(CAM, Pose(0.0, 0.0, 2.0, yaw=math.pi / 2), CX + 100, CY - 50)
    assert (x, y) == pytest.approx((100 * 2.0 / FX, 50 * 2.0 / FY))


def test_pitch_and_roll_move_the_principal_ray():
    th = 0.1
    # pitch θ > 0 tilts thrust to +x, so the camera (−z body) looks to −x
    x, y = ground_point(CAM, Pose(0.0, 0.0, 2.0, pitch=th), CX, CY)
    assert (x, y) == pytest.approx((-2.0 * math.tan(th), 0.0))
    x, y = ground_point(CAM, Pose(0.0, 0.0, 2.0, roll=th), CX, CY)
    assert (x, y) == pytest.approx((0.0, 2.0 * math.tan(th)))


def test_ground_height_and_height_map():
    assert ground_point(CAM, Pose(0, 0, 3.0), CX + 100, CY, ground_z=1.0) == pytest.approx(
        (0.0, -100 * 2.0 / FX))
    flat = HeightMap(np.full((5, 5), 1.0), -10, -10, 5.0)
    assert ground_point(CAM, Pose(0, 0, 3.0), CX + 100, CY, heightmap=flat) == pytest.approx(
        (0.0, -100 * 2.0 / FX))
    # a plane z = 0.1·y: solve the ray/plane intersection analytically
    g = np.arange(-10, 11, 1.0)
    slope = HeightMap(np.tile(0.1 * g[:, None], (1, g.size)), -10, -10, 1.0)
    d = CAM.ray(Pose(0, 0, 3.0), CX + 100, CY)
    t = (3.0 - 0.0) / (0.1 * d[1] - d[2])  # 3 + t·d_z = 0.1·t·d_y
    want = (t * d[0], t * d[1])
    assert ground_point(CAM, Pose(0, 0, 3.0), CX + 100, CY, heightmap=slope) == pytest.approx(
        want, abs=1e-6)


@settings(max_examples=60, deadline=None)
@given(st.floats(-5, 5), st.floats(-5, 5), st.floats(0.5, 30), st.floats(-0.3, 0.3),
       st.floats(-0.3, 0.3), st.floats(-3.1, 3.1), st.floats(50, 700), st.floats(50, 530))
def test_projection_and_geolocation_are_inverse(x, y, z, roll, pitch, yaw, u, v):
    pose = Pose(x, y, z, roll, pitch, yaw)
    gx, gy = ground_point(CAM, pose, u, v)
    uv, depth = CAM.project(pose, [[gx, gy, 0.0]])
    assert depth[0] > 0
    assert uv[0] == pytest.approx([u, v], abs=1e-6)


def test_tilted_camera_mount():
    cam = Camera(CameraParams(tilt_deg=30.0))
    x, y = ground_point(cam, Pose(0, 0, 2.0), cam.K[0, 2], cam.K[1, 2])
    assert (x, y) == pytest.approx((2.0 * math.tan(math.radians(30)), 0.0))


def test_sigma_from_pixel_noise_at_nadir():
    h = 2.0
    e = geolocate(CAM, Pose(0, 0, h), CX, CY, pixel_sigma=2.0)
    # one pixel on the ground is h/fx by h/fy; σ = √(½(σx² + σy²))
    want = math.sqrt(0.5 * ((2 * h / FX) ** 2 + (2 * h / FY) ** 2))
    assert e.sigma == pytest.approx(want, rel=1e-3)
    e2 = geolocate(CAM, Pose(0, 0, h), CX, CY, pixel_sigma=2.0, attitude_sigma=0.01)
    assert e2.sigma > e.sigma
    # an attitude error δ moves the nadir point by ≈ h·δ
    e3 = geolocate(CAM, Pose(0, 0, h), CX, CY, pixel_sigma=0.0, attitude_sigma=0.01)
    assert e3.sigma == pytest.approx(h * 0.01, rel=1e-2)


def test_fuse_weights_by_inverse_covariance():
    a = GeoEstimate(0.0, 0.0, ((0.04, 0.0), (0.0, 0.04)))
    b = GeoEstimate(1.0, 1.0, ((0.04, 0.0), (0.0, 0.04)))
    m = fuse([a, b], floor=0.0)
    assert (m.x, m.y) == pytest.approx((0.5, 0.5))
    assert m.sigma == pytest.approx(0.2 / math.sqrt(2))
    c = GeoEstimate(1.0, 1.0, ((0.01, 0.0), (0.0, 0.01)))
    m = fuse([a, c], floor=0.0)
    assert m.x == pytest.approx(0.8)
    with pytest.raises(InputError):
        fuse([])


def test_ray_above_the_horizon_is_an_error():
    cam = Camera(CameraParams(tilt_deg=80.0))
    with pytest.raises(InputError, match="horizon"):
        ground_point(cam, Pose(0, 0, 2.0, pitch=-0.3), cam.K[0, 2], 0.0)


def _ground_point_reference(camera, pose, u, v):
    """ground_point in its first form: Camera.center and Camera.ray for every call."""
    c = camera.center(pose)
    d = camera.ray(pose, u, v)
    p = c + d * (0.0 - c[2]) / d[2]
    return float(p[0]), float(p[1])


@settings(max_examples=60, deadline=None)
@given(st.floats(0, 751), st.floats(0, 581), st.floats(0.5, 40.0),
       st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3), st.booleans(),
       st.booleans())
def test_geolocate_sharing_the_pose_for_pixel_steps_changes_no_bit(u, v, z, att, gimbal, noisy):
    # the pixel steps of the covariance reuse the base pose's centre and rotation: the same
    # values as evaluating the pose again for every step
    cam = Camera(CameraParams(gimbal=gimbal, mount_offset=0.05))
    pose = Pose(3.0, -2.0, z, *att)
    cam.point(Pose(3.0, -2.0, z, 0.01, -0.02, att[2]), (4.0, -1.0, 0.0) if gimbal else None)
    ps = 0.3 if noisy else 0.0
    x0 = np.array([u, v, pose.x, pose.y, pose.z, pose.roll, pose.pitch, pose.yaw], float)
    try:
        g = geolocate(cam, pose, u, v, pixel_sigma=2.0, position_sigma=ps,
                      attitude_sigma=ps / 30)
    except InputError:  # a ray above the horizon: the first form says so too
        assert cam.ray(Pose(*x0[2:]), u, v)[2] >= -1e-9 or any(
            cam.ray(Pose(*x0[2:]), u + du, v + dv)[2] >= -1e-9 for du, dv in ((0.5, 0), (0, 0.5)))
        return
    p0 = np.array(_ground_point_reference(cam, Pose(*x0[2:]), x0[0], x0[1]))
    assert (g.x, g.y) == (p0[0], p0[1])
    sig = [2.0, 2.0] + [ps] * 3 + [ps / 30] * 3
    steps = [0.5, 0.5, 1e-4, 1e-4, 1e-4, 1e-5, 1e-5, 1e-5]
    cov = np.zeros((2, 2))
    for i, s in enumerate(sig):
        if s <= 0:
            continue
        q = x0.copy()
        q[i] += steps[i]
        col = (np.array(_ground_point_reference(cam, Pose(*q[2:]), q[0], q[1])) - p0) / steps[i]
        cov += np.outer(col, col) * s * s
    assert np.array(g.cov).tobytes() == cov.tobytes()
