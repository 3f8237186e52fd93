"""Positioning geometry, JPL quaternions and single-frame solvers (PnP, 2 LEDs, 1 LED, tilt)."""

from dataclasses import replace

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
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
from vlcsim.positioning.static import (
    euler_thesis,
    orientation_from_accel_mag,
    solve_pnp,
    solve_pose_from_detections,
    solve_position_known_orientation,
    solve_position_one_led_height,
)

CAM = replace(get_preset("generic640"), distortion=(-0.12, 0.03, 1e-3, -5e-4, 0.0))
RNG = np.random.default_rng(11)
QS = jpl.from_scipy(Rotation.random(20, random_state=5))


def test_jpl_hamilton_round_trip_and_matrix_meaning():
    rot = jpl.to_scipy(QS)
    # The same four numbers: scipy's G_R_I is the transpose of the JPL matrix C(q) = I_R_G.
    assert np.allclose(rot.as_matrix(), np.swapaxes(jpl.to_matrix(QS), -1, -2))
    assert np.allclose(jpl.from_scipy(rot), QS)
    assert np.allclose(jpl.from_matrix(jpl.to_matrix(QS)), QS)
    # JPL products compose like the matrices: C(q ⊗ p) = C(q) C(p).
    p = QS[::-1]
    assert np.allclose(jpl.to_matrix(jpl.multiply(QS, p)), jpl.to_matrix(QS) @ jpl.to_matrix(p))
    assert np.allclose(jpl.to_matrix(jpl.multiply(QS, jpl.conjugate(QS))), np.eye(3))


def test_quaternion_derivative_matches_the_rotation_matrix_kinematics():
    # q̇ = ½Ω(ω)q  ⇔  Ċ = −⌊ω×⌋ C for C = I_R_G and ω in frame I.
    w, h = RNG.normal(size=(20, 3)), 1e-6
    qdot = 0.5 * jpl.omega_times(w, QS)
    cdot = (jpl.to_matrix(QS + h * qdot) - jpl.to_matrix(QS - h * qdot)) / (2 * h)
    assert np.allclose(cdot, -jpl.skew(w) @ jpl.to_matrix(QS), atol=1e-7)


def test_distortion_matches_opencv_and_undistort_inverts_it():
    pts = np.column_stack([RNG.uniform(-0.5, 0.5, (50, 2)), RNG.uniform(1, 3, 50)])
    ours = project(pts, CAM)
    ref, _ = cv2.projectPoints(pts, np.zeros(3), np.zeros(3), CAM.camera_matrix,
                               np.asarray(CAM.distortion))
    assert np.allclose(ours, ref.reshape(-1, 2), atol=1e-9)
    assert np.allclose(undistort(ours, CAM), pts[:, :2] / pts[:, 2:], atol=1e-7)
    xn, h = pts[:, :2] / pts[:, 2:], 1e-6
    _, jac = distort(xn, CAM, jacobian=True)
    for axis in range(2):
        step = np.zeros(2)
        step[axis] = h
        num = (distort(xn + step, CAM) - distort(xn - step, CAM)) / (2 * h)
        assert np.allclose(jac[..., axis], num, atol=1e-5)


def test_extrinsics_pose_round_trip_and_projection_agree():
    rot = np.swapaxes(jpl.to_matrix(QS[:5]), -1, -2)
    pos = RNG.normal(size=(5, 3))
    pose = world_from_camera(rot, pos)
    back_rot, back_pos = imu_from_camera_pose(pose)
    assert np.allclose(back_rot, rot) and np.allclose(back_pos, pos)
    leds = RNG.normal(size=(4, 3))
    pc = led_in_camera(rot, pos, leds, FRONT_CAMERA)
    inv = np.linalg.inv(pose)
    direct = np.einsum("nij,lj->nli", inv[:, :3, :3], leds) + inv[:, None, :3, 3]
    assert np.allclose(pc, direct)


def _ceiling_view(n_leds, *, noise_px=0.0):
    """A tilted camera 1.7 m below a ceiling of LEDs, and its noisy centroids."""
    leds = np.array([[0.0, 0.0], [0.6, 0.1], [-0.4, 0.5], [0.3, -0.45], [-0.5, -0.3],
                     [0.1, 0.55]])[:n_leds]
    leds = np.column_stack([leds, np.full(n_leds, 2.8)])
    cam_rot = Rotation.from_euler("xyz", [6, 4, 30], degrees=True).as_matrix()
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = cam_rot, [0.1, -0.05, 1.1]
    inv = np.linalg.inv(pose)
    px = project(leds @ inv[:3, :3].T + inv[:3, 3], CAM)
    return leds, pose, px + RNG.normal(0, noise_px, px.shape) if noise_px else px


@pytest.mark.parametrize("n_leds", [3, 4, 6])
def test_pnp_recovers_the_pose_exactly_without_noise(n_leds):
    leds, pose, px = _ceiling_view(n_leds)
    up = pose[:3, :3].T @ [0, 0, 1]  # the accelerometer's direction in the camera frame
    sol = solve_pnp(px, leds, CAM, up_in_camera=up)
    assert np.allclose(sol.world_from_camera, pose, atol=1e-6)
    assert sol.reprojection_rms_px < 1e-4  # OpenCV's iterative undistortion
    if n_leds >= 4:
        assert sol.method == "ippe"


def test_pnp_error_is_at_the_pixel_noise_level():
    sigma_px, errors, rms = 0.5, [], []
    for _ in range(30):
        leds, pose, px = _ceiling_view(6, noise_px=sigma_px)
        sol = solve_pnp(px, leds, CAM, up_in_camera=pose[:3, :3].T @ [0, 0, 1])
        errors.append(np.linalg.norm(sol.position_m - pose[:3, 3]))
        rms.append(sol.reprojection_rms_px)
    # Per-point 2-D residual: E|r|² = 2σ² · (12 − 6)/12 for 6 points and 6 pose parameters.
    assert np.sqrt(np.mean(np.square(rms))) == pytest.approx(sigma_px, rel=0.15)
    # One pixel at 1.7 m is 1.7/554 m ≈ 3 mm of lateral shift; a few LEDs over ~1 m baseline.
    assert 1e-4 < np.sqrt(np.mean(np.square(errors))) < 0.02


def test_known_orientation_and_height_solvers_are_exact():
    leds, pose, px = _ceiling_view(2)
    centre = solve_position_known_orientation(px, leds, CAM,
                                              world_from_camera_rotation=pose[:3, :3])
    assert np.allclose(centre, pose[:3, 3], atol=1e-7)
    one = solve_position_one_led_height(px[:1], leds[0], CAM,
                                        world_from_camera_rotation=pose[:3, :3],
                                        height_m=pose[2, 3])
    assert np.allclose(one, pose[:3, 3], atol=1e-7)
    ids = {"a": leds[0], "b": leds[1]}
    sol = solve_pose_from_detections([("a", px[0]), ("b", px[1]), ("zz", (1, 1))], ids, CAM,
                                     world_from_camera_rotation=pose[:3, :3])
    assert sol.method == "two-led+orientation" and sol.reprojection_rms_px < 1e-6
    with pytest.raises(ParameterError):
        solve_pose_from_detections([("a", px[0])], ids, CAM,
                                   world_from_camera_rotation=pose[:3, :3])


def test_orientation_from_accelerometer_and_magnetometer_eq_4_10():
    field = np.array([0.0, 23.5, -39.5])
    for psi, phi, theta in [(0.1, -0.2, 0.3), (-0.4, 0.25, -2.5), (0.0, 0.0, 1.0)]:
        imu_from_world = euler_thesis(psi, phi, theta)
        accel = imu_from_world @ [0, 0, 9.80665]   # static: a_m = −I_R_G g
        sol = orientation_from_accel_mag(accel, imu_from_world @ field, earth_field_ut=field)
        assert (sol.roll_psi_rad, sol.pitch_phi_rad, sol.yaw_theta_rad) == pytest.approx(
            (psi, phi, theta), abs=1e-12)
        assert np.allclose(sol.imu_from_world, imu_from_world)


def test_short_monte_carlo_runs_report_no_after_10s_maximum():
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-m", "vlcsim.cli", "position", "--trials", "2",
                        "--duration-s", "3", "--seed", "1", "--json"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["duration_s"] == 3.0 and out["max_position_error_after_10s_m"] is None
    assert out["max_position_error_m"] > 0
