"""Single-frame solvers (thesis §4.4–4.5): PnP, known-orientation LEDs, 1 LED + height, tilt.

* :func:`solve_pnp` — ≥ 3 LEDs, full pose. Ceiling LEDs are coplanar, so ≥ 4 use OpenCV's IPPE
  (exact for planar targets; it returns the two planar-ambiguity solutions), 3 use P3P (up to four
  solutions); a non-coplanar set uses SQPnP. The ambiguity is resolved with gravity when given
  (the candidate whose world "up" best matches the accelerometer), else by reprojection error;
  the chosen pose is refined by Levenberg–Marquardt (≥ 4 LEDs).
* :func:`solve_position_known_orientation` — orientation from the sensors, ≥ 2 LEDs: the camera
  centre is the least-squares intersection of the LED bearing rays (linear).
* :func:`solve_position_one_led_height` — one LED and a known camera height (Eq. 4.7 with
  ``Z_T`` fixed): the ray through the LED cut at that height.
* :func:`orientation_from_accel_mag` — Eq. 4.10: roll ψ and pitch φ from gravity, yaw θ from the
  tilt-compensated magnetometer, with the thesis's ``I_R_G = Rx(ψ) Ry(φ) Rz(θ)``.
* :func:`solve_pose_from_detections` — dispatches on the number of LEDs detected.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError, check_choice
from vlcsim.positioning.geometry import undistort


@dataclass(frozen=True)
class PoseSolution:
    """A camera pose: ``world_from_camera`` (4×4), the RMS reprojection error (px), the method,
    how many LEDs were used and how many candidate poses the solver returned."""

    world_from_camera: np.ndarray
    reprojection_rms_px: float
    method: str
    leds_used: int
    candidates: int

    @property
    def position_m(self) -> np.ndarray:
        """Camera centre in the world (m)."""
        return self.world_from_camera[:3, 3]


def _pose(rvec, tvec) -> np.ndarray:
    rot, _ = cv2.Rodrigues(np.asarray(rvec, dtype=float))  # camera_from_world
    pose = np.eye(4)
    pose[:3, :3] = rot.T
    pose[:3, 3] = -rot.T @ np.asarray(tvec, dtype=float).ravel()
    return pose


def _reprojection_rms(obj, img, rvec, tvec, camera) -> float:
    proj, _ = cv2.projectPoints(obj, rvec, tvec, camera.camera_matrix,
                                np.asarray(camera.distortion, dtype=float))
    return float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, -1))))


def _is_coplanar(points: np.ndarray, tol_m: float = 1e-6) -> bool:
    centred = points - points.mean(0)
    return bool(np.linalg.svd(centred, compute_uv=False)[-1] <= tol_m * max(1.0, len(points)))


#: Least distance (m) between two LEDs given to a solver: closer ones are one point to PnP, on
#: which OpenCV's solvers fail an assertion.
MIN_SEPARATION_M = 1e-3


def check_distinct_leds(led_positions_m, ids=None, *, name: str = "led_positions_m") -> None:
    """Refuse LED positions that are not finite or lie closer than :data:`MIN_SEPARATION_M`
    (a one-line error naming both LEDs, by ``ids`` where given, else by index)."""
    obj = np.asarray(led_positions_m, dtype=np.float64).reshape(-1, 3)
    ids = list(range(len(obj))) if ids is None else list(ids)
    if not np.all(np.isfinite(obj)):
        raise ParameterError(name, obj.tolist(), "finite LED positions (m)")
    for a in range(len(obj)):
        for b in range(a):
            gap = float(np.linalg.norm(obj[a] - obj[b]))
            if gap < MIN_SEPARATION_M:
                raise ParameterError(name, {ids[b]: obj[b].tolist(), ids[a]: obj[a].tolist()},
                                     f"LEDs at least {MIN_SEPARATION_M * 1e3:g} mm apart (these "
                                     f"two are {gap * 1e3:.3g} mm apart: PnP needs distinct "
                                     "points)")


def _candidates_ippe(obj, img, k, dist):
    _, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, k, dist, flags=cv2.SOLVEPNP_IPPE)
    return list(zip(rvecs, tvecs, strict=True))


def _candidates_sqpnp(obj, img, k, dist):
    _, rvecs, tvecs, _ = cv2.solvePnPGeneric(obj, img, k, dist, flags=cv2.SOLVEPNP_SQPNP)
    return list(zip(rvecs, tvecs, strict=True))


def _candidates_p3p(obj, img, k, dist):
    _, rvecs, tvecs = cv2.solveP3P(obj, img, k, dist, flags=cv2.SOLVEPNP_P3P)
    return list(zip(rvecs, tvecs, strict=True))


PNP_METHODS = {"ippe": _candidates_ippe, "sqpnp": _candidates_sqpnp, "p3p": _candidates_p3p}


def solve_pnp(image_points_px, led_positions_m, camera: CameraPreset, *,
              up_in_camera=None, method: str = "auto") -> PoseSolution:
    """Camera pose from ≥ 3 LED centroids (px, (L, 2)) with known world positions (m, (L, 3)).

    ``up_in_camera``: the world's up direction in the camera frame (from the accelerometer: a
    static accelerometer reads ``+g·up``), used to pick among ambiguous solutions. ``method``:
    ``"auto"`` (P3P for 3, IPPE for ≥ 4 coplanar, else SQPnP) or a key of :data:`PNP_METHODS`.
    """
    img = np.ascontiguousarray(np.asarray(image_points_px, dtype=np.float64).reshape(-1, 2))
    obj = np.ascontiguousarray(np.asarray(led_positions_m, dtype=np.float64).reshape(-1, 3))
    if len(obj) != len(img) or len(obj) < 3:
        raise ParameterError("led_positions_m", len(obj), f"≥ 3 LEDs matching the {len(img)} "
                             "image points")
    check_distinct_leds(obj)
    if not np.all(np.isfinite(img)):
        raise ParameterError("image_points_px", img.tolist(), "finite centroids (px)")
    if method == "auto":
        method = "p3p" if len(obj) == 3 else ("ippe" if _is_coplanar(obj) else "sqpnp")
    check_choice("method", method, tuple(PNP_METHODS))
    if method == "p3p" and len(obj) != 3:
        raise ParameterError("method", method, "p3p only with exactly 3 LEDs")
    k, dist = camera.camera_matrix, np.asarray(camera.distortion, dtype=np.float64)
    candidates = PNP_METHODS[method](obj, img, k, dist)
    if method == "ippe":
        # OpenCV's IPPE can return two far-off poses for near-symmetric LED layouts (seen on a
        # 2×2 ceiling grid with a 5 px centroid error: 1500 px RMS); SQPnP's global optimum
        # joins the candidates, and the reprojection test below keeps the good ones.
        candidates += _candidates_sqpnp(obj, img, k, dist)
    if not candidates:
        raise ParameterError("image_points_px", "no PnP solution", "a geometrically valid view")

    # Gravity only settles the ambiguity between solutions that explain the image about equally
    # well (the planar/P3P twins); it must not pick one that reprojects much worse.
    rms = [_reprojection_rms(obj, img, c[0], c[1], camera) for c in candidates]
    plausible = [c for c, e in zip(candidates, rms, strict=True)
                 if e <= max(2.0 * min(rms), min(rms) + 2.0)]

    def score(c):
        if up_in_camera is not None:
            rot, _ = cv2.Rodrigues(c[0])
            up = np.asarray(up_in_camera, dtype=float)
            return -float(rot[:, 2] @ (up / np.linalg.norm(up)))  # world z in camera vs up
        return _reprojection_rms(obj, img, c[0], c[1], camera)

    rvec, tvec = min(plausible, key=score)
    if len(obj) >= 4:
        rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, dist, rvec.copy(), tvec.copy())
    return PoseSolution(_pose(rvec, tvec), _reprojection_rms(obj, img, rvec, tvec, camera),
                        method, len(obj), len(candidates))


def _bearings_world(image_points_px, camera, world_from_camera_rotation):
    xn = undistort(np.asarray(image_points_px, dtype=float).reshape(-1, 2), camera)
    rays = np.concatenate([xn, np.ones((len(xn), 1))], -1) @ np.asarray(
        world_from_camera_rotation, dtype=float).T
    return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


def solve_position_known_orientation(image_points_px, led_positions_m, camera: CameraPreset, *,
                                     world_from_camera_rotation) -> np.ndarray:
    """Camera centre (m) from ≥ 2 LEDs when the orientation is known (from the IMU).

    Each LED ``i`` constrains the centre ``c`` to its ray: ``(I − d_i d_iᵀ)(p_i − c) = 0``; the
    stacked system is solved in least squares.
    """
    leds = np.asarray(led_positions_m, dtype=float).reshape(-1, 3)
    if len(leds) < 2:
        raise ParameterError("led_positions_m", len(leds), "≥ 2 LEDs (or give a height)")
    d = _bearings_world(image_points_px, camera, world_from_camera_rotation)
    proj = np.eye(3) - d[:, :, None] * d[:, None, :]
    return np.linalg.solve(proj.sum(0), np.einsum("lij,lj->i", proj, leds))


def solve_position_one_led_height(image_point_px, led_position_m, camera: CameraPreset, *,
                                  world_from_camera_rotation, height_m: float) -> np.ndarray:
    """Camera centre (m) from one LED, the orientation and a known camera height (Eq. 4.7)."""
    d = _bearings_world(image_point_px, camera, world_from_camera_rotation)[0]
    led = np.asarray(led_position_m, dtype=float).reshape(3)
    if abs(d[2]) < 1e-9 or (led[2] - height_m) / d[2] <= 0:
        raise ParameterError("height_m", height_m, "a height from which the LED is in front of "
                             "the camera")
    return led - (led[2] - height_m) / d[2] * d


def euler_thesis(roll_psi: float, pitch_phi: float, yaw_theta: float) -> np.ndarray:
    """``I_R_G = Rx(ψ) Ry(φ) Rz(θ)`` with the thesis's matrices (Eq. 4.6)."""
    c, s = np.cos, np.sin
    rx = np.array([[1, 0, 0], [0, c(roll_psi), s(roll_psi)], [0, -s(roll_psi), c(roll_psi)]])
    ry = np.array([[c(pitch_phi), 0, -s(pitch_phi)], [0, 1, 0], [s(pitch_phi), 0, c(pitch_phi)]])
    rz = np.array([[c(yaw_theta), s(yaw_theta), 0], [-s(yaw_theta), c(yaw_theta), 0], [0, 0, 1]])
    return rx @ ry @ rz


@dataclass(frozen=True)
class TiltHeading:
    """Orientation from accelerometer + magnetometer: the thesis's angles (rad) and
    ``imu_from_world`` = ``I_R_G``."""

    roll_psi_rad: float
    pitch_phi_rad: float
    yaw_theta_rad: float
    imu_from_world: np.ndarray


def orientation_from_accel_mag(accel_m_s2, mag_ut, *, earth_field_ut) -> TiltHeading:
    """Eq. 4.10 for a static phone: ``a_m = I_R_G (0, 0, g)`` gives ψ = atan2(a_y, a_z) and
    φ = atan2(−a_x, √(a_y² + a_z²)); the magnetometer, levelled by ψ and φ, gives θ against the
    horizontal direction of ``earth_field_ut`` (world frame)."""
    a = np.asarray(accel_m_s2, dtype=float).reshape(3)
    psi = float(np.arctan2(a[1], a[2]))
    phi = float(np.arctan2(-a[0], np.hypot(a[1], a[2])))
    level = euler_thesis(psi, phi, 0.0).T @ np.asarray(mag_ut, dtype=float).reshape(3)
    ref = np.asarray(earth_field_ut, dtype=float).reshape(3)
    theta = float(np.arctan2(ref[1], ref[0]) - np.arctan2(level[1], level[0]))
    theta = float(np.angle(np.exp(1j * theta)))
    return TiltHeading(psi, phi, theta, euler_thesis(psi, phi, theta))


def solve_pose_from_detections(detections, led_positions_m: dict, camera: CameraPreset, *,
                               gravity=None, world_from_camera_rotation=None,
                               height_m: float | None = None) -> PoseSolution:
    """Camera pose from detected LEDs ``[(led_id, (u, v)), …]`` and a map ``{led_id: (x, y, z)}``.

    ≥ 3 known LEDs: :func:`solve_pnp`, disambiguated by ``gravity`` (the accelerometer's reading
    in the *camera* frame, i.e. the direction of world up, any scale). Fewer LEDs need
    ``world_from_camera_rotation`` (from the sensors), and one LED also ``height_m``. Unknown
    ids are ignored.
    """
    known = [(i, c) for i, c in detections if i in led_positions_m]
    if not known:
        raise ParameterError("detections", [i for i, _ in detections],
                             "at least one LED id present in led_positions_m")
    img = np.array([c for _, c in known], dtype=float).reshape(-1, 2)
    obj = np.array([led_positions_m[i] for i, _ in known], dtype=float).reshape(-1, 3)
    if len(known) >= 3:
        return solve_pnp(img, obj, camera, up_in_camera=gravity)
    if world_from_camera_rotation is None:
        raise ParameterError("world_from_camera_rotation", None,
                             f"a 3×3 rotation with only {len(known)} LED(s) detected")
    rot = np.asarray(world_from_camera_rotation, dtype=float)
    if len(known) == 2:
        centre, method = solve_position_known_orientation(
            img, obj, camera, world_from_camera_rotation=rot), "two-led+orientation"
    else:
        if height_m is None:
            raise ParameterError("height_m", None, "a camera height (m) with only one LED")
        centre, method = solve_position_one_led_height(
            img, obj, camera, world_from_camera_rotation=rot,
            height_m=height_m), "one-led+height"
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = rot, centre
    rvec, _ = cv2.Rodrigues(rot.T)
    rms = _reprojection_rms(obj, img, rvec, -rot.T @ centre, camera)
    return PoseSolution(pose, rms, method, len(known), 1)
