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
