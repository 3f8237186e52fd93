"""How well one photo fixes the camera: each LED's centroid σ from its detection, and the camera
position's covariance by first-order propagation through the pose solver.

Centroid σ (:func:`centroid_sigma_px`), per LED and image axis, three independent parts:

* **Floor** (both axes): ``√(FLOOR_PX² + (FLOOR_PER_DIAMETER·D)²)`` with ``D`` the filled
  mask's equivalent diameter ``√(4·area/π)``. JPEG and pixel noise flip pixels on the blob's
  outline in or out of the threshold, and the downsampled search's grid decides which edge pixels
  join the blob: each moves the centroid by a fraction of a pixel whatever the blob's size
  (``FLOOR_PX``). An exposure change moves a soft outline by a distance that is a fraction of the
  blob's size; on a symmetric blob that cancels, on a real one (a dome LED with hot spots, a
  gradient across it) it does not (``FLOOR_PER_DIAMETER``). Both are fitted to the RMS centroid
  moves of the Luxapose photos' LEDs (D = 28–159 px) over JPEG recompression (quality 70–95),
  ±1 px crops and ×0.7–1.3 gain (``experiments/centroid_stability.py``; the moves hardly depend
  on D there: 0.14–0.75 px, median 0.41 px).
* **Hidden readout edges** (readout axis only, ``centroid_method="mask"``): an end of the LED
  that falls in a dark band is invisible; the detector gives the interval ``[lo, hi]`` of width
  ``w`` that holds it (``Detection.readout_edges_px``, ``readout_edges_hidden``). The mask ends at
  the lit extent, so its centroid is off by up to ``w/2`` (a rectangle's; less for a disc's cap),
  towards the blob's inside. With the edge anywhere in the interval that error is uniform on
  ``[0, w/2]``; not corrected, its RMS about zero, ``(w/2)/√3 = w/√12``, is the σ of each hidden
  end (the two ends add in variance); on the Luxapose photos w is 6–12 px, σ 1.5–3.4 px. An
  ellipse's centroid (fitted to the lit rows' edges) and a hard end (``lo == hi``) add nothing.
* ``centroid_method="frame"`` (the whole frame's profile, no blob): the LED is anywhere in the
  box: ``extent/√12`` per axis.

Left out: a blob whose parts the detector splits or merges differently from one perturbation to
the next (a dim, patchy dome LED whose mask covers a fifth of its region: 4–38 px jumps on
``small_blob.jpg``'s 2500 and 3500 Hz LEDs), and errors of the map and the intrinsics. The
residuals show them: :func:`reprojection_chi2` far above its degrees of freedom.

The covariance (:func:`position_covariance`) is that of the solver actually used, to first
order: with ``J`` the Jacobian of the reprojected LEDs (2L values, px) with respect to the pose
parameters the method solves, the unweighted least-squares estimate (PnP and its
Levenberg–Marquardt refinement minimise the plain sum of squares) moves by ``A δz`` with
``A = (JᵀJ)⁻¹Jᵀ`` for centroid errors ``δz``, so ``Σ_θ = A diag(σ²) Aᵀ`` (the sandwich form;
``σ²(JᵀJ)⁻¹`` when every σ is the same). The parameters are small rotations of the camera about
world axes and its centre in the world, so the position block of ``Σ_θ`` is the world-frame
position covariance directly (the same as propagating ``(rvec, tvec)`` through ``c = −Rᵀt``).
What a method holds fixed is error-free here: see :data:`FREE_PARAMETERS`.
:func:`reprojection_chi2` says whether the σ explains a solution's residuals.
"""

from __future__ import annotations

from collections.abc import Mapping

import cv2
import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError

#: Centroid σ floor (px) and its part per equivalent diameter of the blob (px/px), added in
#: quadrature: fitted to the RMS centroid moves over JPEG recompression, ±1 px crops and gain
#: changes of the Luxapose photos (experiments/centroid_stability.py; docs/positioning.md).
FLOOR_PX = 0.35
FLOOR_PER_DIAMETER = 0.003

#: Pose parameters each :func:`vlcsim.positioning.locate.locate` method solves: the world axes the
#: camera turns about and the world axes of its centre that are free. The rest is held fixed (no
#: variance): two LEDs + gravity hold the tilt (roll and pitch, from the accelerometer); one LED
#: holds the tilt, the yaw and the height (z).
FREE_PARAMETERS = {
    "pnp": ("xyz", "xyz"),
    "two-led+gravity": ("z", "xyz"),
    "one-led+gravity+yaw+height": ("", "xy"),
}

#: Condition number of JᵀJ above which the pose is not determined to first order (NaN covariance).
MAX_CONDITION = 1e12

_AXES = {"x": 0, "y": 1, "z": 2}


def centroid_sigma_px(detection) -> tuple[float, float]:
    """``(σ_x, σ_y)`` (px, image axes) of a :class:`vlcsim.detect.Detection`'s centroid (see the
    module doc: a floor from the blob's size, the hidden readout edges along the readout axis)."""
    method = detection.centroid_method
    x0, y0, x1, y1 = detection.bbox_px
    if method == "frame":
        return (float(x1 - x0) / np.sqrt(12.0), float(y1 - y0) / np.sqrt(12.0))
    diameter = np.sqrt(4.0 * max(float(detection.area_px), 1.0) / np.pi)
    floor = float(np.hypot(FLOOR_PX, FLOOR_PER_DIAMETER * diameter))
    along = floor ** 2
    if method == "mask" and detection.readout_edges_px is not None:
        for (lo, hi), hidden in zip(detection.readout_edges_px, detection.readout_edges_hidden,
                                    strict=True):
            if hidden:
                along += (abs(hi - lo) / 2.0) ** 2 / 3.0
    sigma = [floor, floor]
    sigma[1 - int(detection.readout_axis)] = float(np.sqrt(along))
    return float(sigma[0]), float(sigma[1])


def sigma_array(centroid_sigma_px, ids) -> np.ndarray:
    """``(L, 2)`` array of ``(σ_x, σ_y)`` for the LEDs ``ids`` from one σ for all, or a mapping
    ``{led_id: σ}`` / ``{led_id: (σ_x, σ_y)}``; every σ finite and > 0 (px)."""
    ids = [str(i) for i in ids]
    if isinstance(centroid_sigma_px, Mapping):
        given = {str(k): v for k, v in centroid_sigma_px.items()}
        missing = [i for i in ids if i not in given]
        if missing:
            raise ParameterError("centroid_sigma_px", f"no entry for LED {missing[0]!r}",
                                 "a σ (px) for every LED used")
        rows = [given[i] for i in ids]
    else:
        rows = [centroid_sigma_px] * len(ids)
    try:
        out = np.array([np.broadcast_to(np.asarray(r, dtype=np.float64), (2,)) for r in rows])
    except (TypeError, ValueError):
        raise ParameterError("centroid_sigma_px", centroid_sigma_px,
                             "σ (px) as one number or (σ_x, σ_y) per LED") from None
    if out.size and not (np.all(np.isfinite(out)) and np.all(out > 0)):
        raise ParameterError("centroid_sigma_px", centroid_sigma_px, "finite σ values > 0 px")
    return out.reshape(len(ids), 2)


def _rotation(axis: int, angle: float) -> np.ndarray:
    vec = np.zeros(3)
    vec[axis] = angle
    return cv2.Rodrigues(vec)[0]


def project(world_from_camera, led_positions_m, camera: CameraPreset) -> np.ndarray:
    """``(L, 2)`` image points (px) of the LEDs seen from ``world_from_camera`` (4×4)."""
    pose = np.asarray(world_from_camera, dtype=np.float64)
    rot = pose[:3, :3].T
    uv, _ = cv2.projectPoints(np.asarray(led_positions_m, dtype=np.float64).reshape(-1, 3),
                              cv2.Rodrigues(rot)[0], -rot @ pose[:3, 3], camera.camera_matrix,
                              np.asarray(camera.distortion, dtype=np.float64))
    return uv.reshape(-1, 2)


def pose_jacobian(world_from_camera, led_positions_m, camera: CameraPreset, *,
                  rotation_axes: str = "xyz", position_axes: str = "xyz",
                  step: float = 1e-6) -> np.ndarray:
    """``(2L, n)`` Jacobian of the reprojected LEDs ``(u₀, v₀, u₁, …)`` (px) with respect to small
    rotations of the camera about the world axes ``rotation_axes`` (rad) and its centre along
    ``position_axes`` (m), by central differences of ``step``."""
    pose = np.asarray(world_from_camera, dtype=np.float64)
    columns = []
    for kind, axes in (("rotation", rotation_axes), ("position", position_axes)):
        for name in axes:
            plus, minus = pose.copy(), pose.copy()
            if kind == "rotation":
                plus[:3, :3] = _rotation(_AXES[name], step) @ pose[:3, :3]
                minus[:3, :3] = _rotation(_AXES[name], -step) @ pose[:3, :3]
            else:
                plus[_AXES[name], 3] += step
                minus[_AXES[name], 3] -= step
            columns.append((project(plus, led_positions_m, camera)
                            - project(minus, led_positions_m, camera)).ravel() / (2 * step))
    return np.stack(columns, axis=1)


def position_covariance(world_from_camera, led_positions_m, camera: CameraPreset, sigma_px, *,
                        rotation_axes: str = "xyz", position_axes: str = "xyz") -> np.ndarray:
    """World-frame covariance (3×3, m²) of the camera centre that least squares on the LEDs'
    image points gives, to first order, for centroid errors of σ ``sigma_px`` (``(L, 2)`` px,
    independent). Axes not in ``position_axes`` are held fixed (zero rows and columns); NaN
    where the free parameters are not determined (JᵀJ singular: e.g. collinear LEDs)."""
    jac = pose_jacobian(world_from_camera, led_positions_m, camera, rotation_axes=rotation_axes,
                        position_axes=position_axes)
    sigma = np.asarray(sigma_px, dtype=np.float64).reshape(-1, 2)
    if len(sigma) * 2 != jac.shape[0]:
        raise ParameterError("sigma_px", f"{len(sigma)} LED(s)",
                             f"one (σ_x, σ_y) per LED ({jac.shape[0] // 2})")
    normal = jac.T @ jac
    out = np.zeros((3, 3))
    free = [_AXES[a] for a in position_axes]
    if np.linalg.cond(normal) > MAX_CONDITION:
        out[np.ix_(free, free)] = np.nan
        return out
    gain = np.linalg.solve(normal, jac.T)  # (JᵀJ)⁻¹Jᵀ: parameter change per image-point change
    cov = (gain * sigma.ravel() ** 2) @ gain.T
    n_rot = len(rotation_axes)
    out[np.ix_(free, free)] = cov[n_rot:, n_rot:]
    return (out + out.T) / 2


def reprojection_chi2(world_from_camera, image_points_px, led_positions_m, camera: CameraPreset,
                      sigma_px) -> float:
    """``Σ (r/σ)²`` over the LEDs' image residuals ``r`` (px) from ``world_from_camera``: about
    its degrees of freedom (2L − free parameters) when the centroids' σ explains the residuals;
    far more means errors the σ leaves out (the map, the intrinsics, a biased centroid)."""
    res = project(world_from_camera, led_positions_m, camera) - np.asarray(
        image_points_px, dtype=np.float64).reshape(-1, 2)
    return float(np.sum((res / np.asarray(sigma_px, dtype=np.float64).reshape(-1, 2)) ** 2))
