"""Camera geometry for positioning: frames, camera–IMU extrinsics, projection and undistortion.

Frames (written down once, used by every positioning module):

* **World G**: x, y horizontal, z up (metres); gravity ``g = (0, 0, −9.80665)`` m/s². LEDs hang on
  the ceiling with known positions ``G_p_L``.
* **IMU / phone body I**: Android's sensor frame (x to the right of the screen, y to its top, z out
  of the screen). The IMU pose is ``G_p_I`` and the JPL quaternion ``I_q_G`` (``C(q) = I_R_G``).
* **Camera C**: OpenCV's frame (x image right, y image down, z forward), as in
  :mod:`vlcsim.camera`; a camera pose is ``world_from_camera`` (4×4).
* **Extrinsics** (thesis Eq. 4.11): ``C_p = C_R_I @ I_p + C_p_I``; the front camera looks out of the
  screen, so ``C_R_I`` is a half turn about the body z axis, and it sits ``lever_arm_m`` from the IMU.

Projection (thesis Eq. 4.3–4.5, OpenCV's model): normalized ``(x, y) = (X/Z, Y/Z)``, then radial
``1 + k1 r² + k2 r⁴ + k3 r⁶`` and tangential ``p1, p2`` terms, then ``u = fx x_d + cx``,
``v = fy y_d + cy``. :func:`distort` is written with numpy (batched over trials, with its Jacobian,
which OpenCV's ``projectPoints`` gives only w.r.t. pose/intrinsics); a test checks it against
``cv2.projectPoints``. Undistortion is OpenCV's ``cv2.undistortPoints``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from vlcsim.camera import CameraPreset

GRAVITY_M_S2 = np.array([0.0, 0.0, -9.80665])


@dataclass(frozen=True)
class Extrinsics:
    """Camera–IMU extrinsics: ``C_p = camera_from_imu @ I_p + imu_in_camera_m``.

    ``camera_from_imu`` is ``C_R_I`` (3×3) and ``imu_in_camera_m`` is ``C_p_I`` (m), Eq. 4.11.
    """

    camera_from_imu: np.ndarray = field(
        default_factory=lambda: np.diag([-1.0, -1.0, 1.0]))
    imu_in_camera_m: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.06, 0.0]))

    @property
    def camera_in_imu_m(self) -> np.ndarray:
        """``I_p_C``: the camera centre in the IMU frame (m)."""
        return -self.camera_from_imu.T @ self.imu_in_camera_m


#: A phone's front camera: half turn about the body z axis, 6 cm above the IMU along body y.
FRONT_CAMERA = Extrinsics()


def led_in_camera(world_from_imu: np.ndarray, imu_position_m: np.ndarray,
                  led_positions_m: np.ndarray, extrinsics: Extrinsics = FRONT_CAMERA
                  ) -> np.ndarray:
    """LED positions in the camera frame (Eq. 4.11), shape (..., L, 3).

    ``world_from_imu`` (..., 3, 3) is ``G_R_I``, ``imu_position_m`` (..., 3) is ``G_p_I``,
    ``led_positions_m`` (L, 3) the LEDs in the world.
    """
    rel = np.asarray(led_positions_m)[None] - np.asarray(imu_position_m)[..., None, :]
    in_imu = np.einsum("...ji,...lj->...li", world_from_imu, rel)
    return in_imu @ extrinsics.camera_from_imu.T + extrinsics.imu_in_camera_m


def world_from_camera(world_from_imu: np.ndarray, imu_position_m: np.ndarray,
                      extrinsics: Extrinsics = FRONT_CAMERA) -> np.ndarray:
    """The camera pose as :mod:`vlcsim.camera`'s 4×4 ``world_from_camera``, shape (..., 4, 4)."""
    world_from_imu = np.asarray(world_from_imu, dtype=float)
    pose = np.zeros(world_from_imu.shape[:-2] + (4, 4))
    pose[..., :3, :3] = world_from_imu @ extrinsics.camera_from_imu.T
    pose[..., :3, 3] = imu_position_m + world_from_imu @ extrinsics.camera_in_imu_m
    pose[..., 3, 3] = 1.0
    return pose


def imu_from_camera_pose(world_from_camera_pose: np.ndarray,
                         extrinsics: Extrinsics = FRONT_CAMERA) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`world_from_camera`: ``(G_R_I, G_p_I)``."""
    rot = world_from_camera_pose[..., :3, :3] @ extrinsics.camera_from_imu
    pos = world_from_camera_pose[..., :3, 3] - rot @ extrinsics.camera_in_imu_m
    return rot, pos


def distort(normalized: np.ndarray, camera: CameraPreset, *, jacobian: bool = False):
    """Pixels of normalized image points (OpenCV model, Eq. 4.3–4.5), shape (..., 2).

    With ``jacobian=True`` also returns ``∂(u, v)/∂(x, y)``, shape (..., 2, 2).
    """
    k1, k2, p1, p2, k3 = (tuple(camera.distortion) + (0.0,) * 5)[:5]
    x, y = normalized[..., 0], normalized[..., 1]
    r2 = x * x + y * y
    radial = 1 + r2 * (k1 + r2 * (k2 + r2 * k3))
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    pixels = np.stack([camera.fx_px * xd + camera.cx_px, camera.fy_px * yd + camera.cy_px], -1)
    if not jacobian:
        return pixels
    dradial = k1 + r2 * (2 * k2 + 3 * k3 * r2)  # d radial / d r2
    dxd_dx = radial + 2 * x * x * dradial + 2 * p1 * y + 6 * p2 * x
    dxd_dy = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    dyd_dx = 2 * x * y * dradial + 2 * p1 * x + 2 * p2 * y
    dyd_dy = radial + 2 * y * y * dradial + 6 * p1 * y + 2 * p2 * x
    jac = np.stack([np.stack([camera.fx_px * dxd_dx, camera.fx_px * dxd_dy], -1),
                    np.stack([camera.fy_px * dyd_dx, camera.fy_px * dyd_dy], -1)], -2)
    return pixels, jac


def project(points_camera_m: np.ndarray, camera: CameraPreset) -> np.ndarray:
    """Pixels of camera-frame points (..., 3) → (..., 2); points behind the camera give NaN."""
    z = points_camera_m[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        normalized = points_camera_m[..., :2] / np.where(z > 0, z, np.nan)[..., None]
    return distort(normalized, camera)


def project_points(points_world_m: np.ndarray, world_from_camera: np.ndarray,
                   camera: CameraPreset, *, lens: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """``(pixels (N, 2), depth_m (N,))`` of world points (N, 3) seen from ``world_from_camera``.

    The one pinhole projection of world points: camera frame ``inv(world_from_camera)``, then
    ``u = fx X/Z + cx``, ``v = fy Y/Z + cy`` with :func:`distort`'s lens model, or without it
    (``lens=False``: the renderer's undistorted pinhole). ``depth_m`` is the camera-frame ``Z``;
    a point with ``depth_m <= 0`` is behind the camera and its pixel (the mirror image, or inf at
    ``Z = 0``) means nothing.
    """
    camera_from_world = np.linalg.inv(np.asarray(world_from_camera, dtype=np.float64))
    points = np.asarray(points_world_m, dtype=np.float64).reshape(-1, 3)
    cam = points @ camera_from_world[:3, :3].T + camera_from_world[:3, 3]
    z = cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        if lens:
            pixels = distort(cam[:, :2] / z[:, None], camera)
        else:
            pixels = np.stack([camera.fx_px * cam[:, 0] / z + camera.cx_px,
                               camera.fy_px * cam[:, 1] / z + camera.cy_px], -1)
    return pixels, z


def undistort(pixels: np.ndarray, camera: CameraPreset) -> np.ndarray:
    """Normalized image coordinates of pixel positions (..., 2), via ``cv2.undistortPoints``."""
    pixels = np.asarray(pixels, dtype=np.float64)
    flat = pixels.reshape(-1, 1, 2)
    out = cv2.undistortPoints(flat, camera.camera_matrix,
                              np.asarray(camera.distortion, dtype=np.float64))
    return out.reshape(pixels.shape)


def in_view(pixels: np.ndarray, points_camera_m: np.ndarray, camera: CameraPreset, *,
            margin_px: float = 0.0) -> np.ndarray:
    """Whether each point is in front of the camera and images inside the frame (bool, (...))."""
    u, v = pixels[..., 0], pixels[..., 1]
    with np.errstate(invalid="ignore"):
        return ((points_camera_m[..., 2] > 0) & (u >= margin_px) & (v >= margin_px)
                & (u <= camera.width - 1 - margin_px) & (v <= camera.height - 1 - margin_px))
