"""Frames, extrinsics, projection and the OpenCV distortion model."""

from dataclasses import replace

import cv2
import numpy as np
from scipy.spatial.transform import Rotation

from vlcsim.camera import get_preset
from vlcsim.positioning import quaternion as jpl
from vlcsim.positioning.geometry import (
    FRONT_CAMERA,
    distort,
    imu_from_camera_pose,
    led_in_camera,
    project,
    project_points,
    undistort,
    world_from_camera,
)

CAM = replace(get_preset("generic640"), distortion=(-0.12, 0.03, 1e-3, -5e-4, 0.0))


def test_distortion_matches_opencv_and_undistort_inverts_it():
    rng = np.random.default_rng(11)
    pts = np.column_stack([rng.uniform(-0.5, 0.5, (50, 2)), rng.uniform(1, 3, 50)])
    ours = project(pts, CAM)
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), CAM.camera_matrix,
                               np.asarray(CAM.distortion))
    assert np.allclose(ours, ref.reshape(-1, 2), rtol=0, atol=1e-9)
    assert np.allclose(undistort(ours, CAM), pts[:, :2] / pts[:, 2:], rtol=0, atol=1e-7)
    xn, h = pts[:, :2] / pts[:, 2:], 1e-6
    _, jac = distort(xn, CAM, jacobian=True)
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        num = (distort(xn + step, CAM) - distort(xn - step, CAM)) / (2 * h)
        # px per unit normalized coordinate (~554): central differences agree to 4e-8
        assert np.allclose(jac[..., axis], num, rtol=0, atol=2e-7)


def test_extrinsics_pose_round_trip_and_projection_agree():
    rng = np.random.default_rng(12)
    rot = np.swapaxes(jpl.to_matrix(jpl.from_scipy(Rotation.random(5, random_state=5))), -1, -2)
    pos = rng.normal(size=(5, 3))
    pose = world_from_camera(rot, pos)
    back_rot, back_pos = imu_from_camera_pose(pose)
    assert np.allclose(back_rot, rot, rtol=0, atol=1e-14) \
        and np.allclose(back_pos, pos, rtol=0, atol=1e-14)
    leds = rng.normal(size=(4, 3))
    pc = led_in_camera(rot, pos, leds, FRONT_CAMERA)
    inv = np.linalg.inv(pose)
    direct = np.einsum("nij,lj->nli", inv[:, :3, :3], leds) + inv[:, None, :3, 3]
    assert np.allclose(pc, direct, rtol=0, atol=1e-13)


def test_project_points_matches_the_pinhole_closed_form_and_opencv():
    rng = np.random.default_rng(13)
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=7).as_matrix()
    pose[:3, 3] = rng.normal(size=3)
    cam = get_preset("generic640")
    # camera-frame points (X, Y, Z): on the optical axis, off it, and two behind the camera
    local = np.array([[0.0, 0.0, 2.0], [0.3, -0.2, 1.5], [-0.4, 0.1, 3.0],
                      [0.1, 0.1, -1.0], [0.0, 0.0, -2.0]])
    world = local @ pose[:3, :3].T + pose[:3, 3]
    for lens, c in ((False, CAM), (True, cam)):  # no lens model, or a camera without distortion
        px, depth = project_points(world, pose, c, lens=lens)
        assert px.shape == (5, 2) and depth.shape == (5,)
        assert np.allclose(depth, local[:, 2], rtol=0, atol=1e-12)
        assert np.allclose(px[0], (c.cx_px, c.cy_px), rtol=0, atol=1e-9)
        closed = np.c_[c.cx_px + c.fx_px * local[:, 0] / local[:, 2],
                       c.cy_px + c.fy_px * local[:, 1] / local[:, 2]]
        assert np.allclose(px[:3], closed[:3], rtol=0, atol=1e-9)
        assert list(depth > 0) == [True, True, True, False, False]
    # with the lens model: OpenCV's projectPoints of the same pose
    px, _ = project_points(world[:3], pose, CAM)
    inv = np.linalg.inv(pose)
    ref, _ = cv2.projectPoints(world[:3], cv2.Rodrigues(inv[:3, :3])[0], inv[:3, 3],
                               CAM.camera_matrix, np.asarray(CAM.distortion))
    assert np.allclose(px, ref.reshape(-1, 2), rtol=0, atol=1e-9)
