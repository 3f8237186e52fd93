"""Single-frame solvers: PnP, 2 LEDs with known orientation, 1 LED + height, tilt + compass."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vlcsim.camera import get_preset
from vlcsim.errors import ParameterError
from vlcsim.positioning.geometry import project
from vlcsim.positioning.static import (
    euler_thesis,
    orientation_from_accel_mag,
    solve_pnp,
    solve_pose_from_detections,
    solve_position_known_orientation,
    solve_position_one_led_height,
)

CAM = replace(get_preset("generic640"), distortion=(-0.12, 0.03, 1e-3, -5e-4, 0.0))
LEDS_XY = np.array([[0.0, 0.0], [0.6, 0.1], [-0.4, 0.5], [0.3, -0.45], [-0.5, -0.3], [0.1, 0.55]])
CAM_ROT = Rotation.from_euler("xyz", [6, 4, 30], degrees=True).as_matrix()
CAM_POS = np.array([0.1, -0.05, 1.1])


def _pixels(leds, rotvec=(0.0, 0.0, 0.0), shift_m=(0.0, 0.0, 0.0)):
    """Pixels of ``leds`` seen by the camera turned by ``rotvec`` (world frame) and shifted."""
    rot = Rotation.from_rotvec(rotvec).as_matrix() @ CAM_ROT
    return project((leds - (CAM_POS + np.asarray(shift_m))) @ rot, CAM)


def _ceiling_view(n_leds):
    """A tilted camera 1.7 m below a ceiling of LEDs, its pose and the LEDs' exact centroids."""
    leds = np.column_stack([LEDS_XY[:n_leds], np.full(n_leds, 2.8)])
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = CAM_ROT, CAM_POS
    return leds, pose, _pixels(leds)


@pytest.mark.parametrize("n_leds", [3, 4, 6])
def test_pnp_recovers_the_pose_exactly_without_noise(n_leds):
    leds, pose, px = _ceiling_view(n_leds)
    up = pose[:3, :3].T @ [0, 0, 1]  # the accelerometer's direction in the camera frame
    sol = solve_pnp(px, leds, CAM, up_in_camera=up)
    # P3P: 4e-7, IPPE: 7e-8 (OpenCV's iterative undistortion limits both).
    assert np.allclose(sol.world_from_camera, pose, rtol=0, atol=1e-6)
    assert sol.reprojection_rms_px < 2e-5
    if n_leds >= 4:
        assert sol.method == "ippe"


def test_pnp_error_is_the_cramer_rao_bound_of_the_pixel_noise():
    """Gaussian centroid noise σ: the pose error's covariance is σ²(JᵀJ)⁻¹, J = ∂pixels/∂pose."""
    sigma_px, trials, rng = 0.5, 60, np.random.default_rng(11)
    leds, pose, px = _ceiling_view(6)
    jac, h = np.zeros((12, 6)), 1e-7
    for i in range(6):
        d = np.zeros(6)
        d[i] = h
        jac[:, i] = ((_pixels(leds, d[:3], d[3:]) - _pixels(leds, -d[:3], -d[3:])) / (2 * h)).ravel()
    cov = sigma_px**2 * np.linalg.inv(jac.T @ jac)
    errors, angles, rms = [], [], []
    for _ in range(trials):
        sol = solve_pnp(px + rng.normal(0, sigma_px, px.shape), leds, CAM,
                        up_in_camera=CAM_ROT.T @ [0, 0, 1])
        errors.append(np.linalg.norm(sol.position_m - CAM_POS))
        angles.append(Rotation.from_matrix(sol.world_from_camera[:3, :3] @ CAM_ROT.T).magnitude())
        rms.append(sol.reprojection_rms_px)
    # Per-point 2-D residual: E|r|² = 2σ² · (12 − 6)/12 for 6 points and 6 pose parameters.
    assert np.sqrt(np.mean(np.square(rms))) == pytest.approx(sigma_px, rel=0.1)
    # Position RMSE 1.6 cm, orientation 8.9 mrad at 0.5 px: 60 trials give each within ~10%.
    assert np.sqrt(np.mean(np.square(errors))) == pytest.approx(np.sqrt(np.trace(cov[3:, 3:])),
                                                                rel=0.25)
    assert np.sqrt(np.mean(np.square(angles))) == pytest.approx(np.sqrt(np.trace(cov[:3, :3])),
                                                                rel=0.25)


def test_known_orientation_and_height_solvers_are_exact():
    leds, pose, px = _ceiling_view(2)
    centre = solve_position_known_orientation(px, leds, CAM,
                                              world_from_camera_rotation=pose[:3, :3])
    assert np.allclose(centre, pose[:3, 3], rtol=0, atol=1e-10)
    one = solve_position_one_led_height(px[:1], leds[0], CAM,
                                        world_from_camera_rotation=pose[:3, :3],
                                        height_m=pose[2, 3])
    assert np.allclose(one, pose[:3, 3], rtol=0, atol=1e-10)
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
        assert np.allclose(sol.imu_from_world, imu_from_world, rtol=0, atol=1e-14)
