"""Locating one photo against a map of LEDs: every pose that explains the detections about equally
well (thesis §4.4–4.5; Luxapose's ``run.py``).

* :func:`load_map` reads a map file (TOML): one ``[[led]]`` table per LED with ``id``,
  ``frequency_hz``, ``position_m = [x, y, z]`` (world frame, z up) and optional ``size_m``.
* :func:`locate` solves the camera pose from detections ``[(led_id, (u, v)), …]``:
  ≥ 3 LEDs — every candidate of OpenCV's PnP solvers (IPPE's two planar solutions for coplanar
  LEDs, P3P's up to four for three LEDs, SQPnP's global optimum; each refined by
  Levenberg–Marquardt with ≥ 4 LEDs; SQPnP for three LEDs only where P3P finds none) is kept
  when it reprojects about as well as the best (RMS ≤ max(``factor``·best, best +
  ``margin_px``)); duplicates (within 1 mm and 0.1°) are
  merged. Three LEDs fit every P3P solution exactly, and three LEDs on a line or a nearly
  fronto-parallel square give two IPPE solutions of equal error: all are reported.
  Gravity (the accelerometer's reading in the camera frame, any scale) orders them: the pose
  whose world "up" matches it best comes first; without it the lowest RMS does.
  2 LEDs — with ``gravity``, the heading is searched (the orientation is gravity's tilt turned
  about the vertical) and the position follows from the LEDs' rays
  (:func:`vlcsim.positioning.static.solve_position_known_orientation`); every local minimum of
  the RMS that reprojects about as well is a solution.
  1 LED — needs ``gravity``, ``yaw_deg`` and ``height_m``
  (:func:`~vlcsim.positioning.static.solve_position_one_led_height`).

Every solution carries the first-order covariance of its camera position for the centroids' σ
(``centroid_sigma_px``; :mod:`vlcsim.positioning.uncertainty`): local to that solution (two
exact P3P solutions are two solutions, each with its own covariance), for the parameters its
method solves (PnP: the full pose; 2 LEDs: heading and position, the tilt from gravity held
fixed; 1 LED: the horizontal position, tilt, heading and height held fixed).
:func:`locate_photo` runs the detector first and takes each LED's σ from its detection
(:func:`vlcsim.positioning.uncertainty.centroid_sigma_px`).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
import scipy.optimize

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError, check_numbers, check_value
from vlcsim.positioning.static import (
    MIN_SEPARATION_M,
    PNP_METHODS,
    check_distinct_leds,
    solve_position_known_orientation,
    solve_position_one_led_height,
)
from vlcsim.positioning.uncertainty import (
    FREE_PARAMETERS,
    position_covariance,
    reprojection_chi2,
    sigma_array,
)
from vlcsim.positioning.uncertainty import centroid_sigma_px as detection_sigma_px

#: A solution is kept when its RMS is within this factor of the best, or within MARGIN_PX of it.
AMBIGUITY_FACTOR = 2.0
MARGIN_PX = 2.0

#: Centroid σ (px, each image axis, every LED) :func:`locate` assumes when none is given.
DEFAULT_CENTROID_SIGMA_PX = 1.0


@dataclass(frozen=True)
class MapLed:
    """One LED of a map: id, tag frequency (Hz), world position (m), optional size (m)."""

    led_id: str
    frequency_hz: float
    position_m: tuple
    size_m: float | None = None


#: Bounds of a map's values: coordinates (m), tag frequency (Hz), LED size (m); two LEDs must be
#: MIN_SEPARATION_M apart (closer ones are one point to PnP, which then fails).
MAX_COORDINATE_M = 1e6
MAX_FREQUENCY_HZ = 1e6
MAX_SIZE_M = 100.0
MAP_KEYS = ("id", "frequency_hz", "position_m", "size_m")


def load_map(path) -> list[MapLed]:
    """The LEDs of a map file (TOML, ``[[led]]`` tables; see the module doc).

    The file is read through :func:`vlcsim.io.read_toml` (a regular file within
    ``MAX_INPUT_BYTES["map"]``). Every value is type- and range-checked
    (:func:`vlcsim.errors.check_value`); ids must be distinct strings or integers, frequencies
    distinct (the detector tells LEDs apart by frequency: of two ids on one frequency one would
    be dropped) and LEDs at least :data:`MIN_SEPARATION_M` apart. Each problem is a one-line
    :class:`ParameterError` naming the entry.
    """
    from vlcsim.io import read_toml

    data = read_toml(path, kind="map")
    entries = data.get("led")
    if not isinstance(entries, list) or not entries:
        raise ParameterError("map", str(path), "[[led]] tables with id, frequency_hz, position_m")
    leds: list[MapLed] = []
    for i, e in enumerate(entries):
        if not isinstance(e, dict) or not {"id", "frequency_hz", "position_m"} <= set(e):
            raise ParameterError(f"led[{i}]", e, "id, frequency_hz and position_m")
        unknown = set(e) - set(MAP_KEYS)
        if unknown:
            raise ParameterError(f"led[{i}]", sorted(unknown)[0], ", ".join(MAP_KEYS))
        raw_id = e["id"]
        if isinstance(raw_id, bool) or not isinstance(raw_id, (str, int)) or str(raw_id) == "":
            raise ParameterError(f"led[{i}].id", raw_id, "a non-empty string or an integer")
        led_id = str(raw_id)
        frequency = check_value(f"led[{i}].frequency_hz", e["frequency_hz"], "number", 0,
                                MAX_FREQUENCY_HZ, unit="Hz", low_open=True)
        position = np.array(check_numbers(f"led[{i}].position_m", e["position_m"], 3, "number",
                                          -MAX_COORDINATE_M, MAX_COORDINATE_M, unit="m"))
        size = e.get("size_m")
        if size is not None:
            size = check_value(f"led[{i}].size_m", size, "number", 0, MAX_SIZE_M, unit="m",
                               low_open=True)
        for other in leds:
            if other.led_id == led_id:
                raise ParameterError(f"led[{i}].id", led_id, "an id used once")
            if other.frequency_hz == frequency:
                raise ParameterError(f"led[{i}].frequency_hz", frequency,
                                     f"a frequency no other LED uses (LEDs {other.led_id!r} and "
                                     f"{led_id!r} both use {frequency:g} Hz; the detector tells "
                                     "LEDs apart by frequency)")
            gap = float(np.linalg.norm(position - np.asarray(other.position_m)))
            if gap < MIN_SEPARATION_M:
                raise ParameterError(f"led[{i}].position_m", position.tolist(),
                                     f"a position at least {MIN_SEPARATION_M * 1e3:g} mm from every "
                                     f"other LED's (LEDs {other.led_id!r} and {led_id!r} are "
                                     f"{gap * 1e3:.3g} mm apart)")
        leds.append(MapLed(led_id, frequency, tuple(position.tolist()), size))
    return leds


@dataclass(frozen=True)
class Pose:
    """One pose: ``world_from_camera`` (4×4, OpenCV camera frame) and its RMS reprojection (px).

    ``position_covariance_m2`` (3×3, world frame, m²): the first-order covariance of the camera
    centre for the centroid σ ``centroid_sigma_px`` (``{led_id: (σ_x, σ_y)}``, px), ``None``
    until :func:`locate` sets it; held-fixed axes have zero variance, an undetermined pose NaN.
    ``reprojection_chi2`` is ``Σ (r/σ)²`` of the residuals and ``reprojection_dof`` its degrees
    of freedom (2L − the method's free parameters; 0 for exact solutions). Where the residuals
    exceed what the σ explains (χ²/dof > 1) the covariance is scaled by ``covariance_scale`` =
    χ²/dof (the Birge ratio squared): the fit's own scatter then sets the σ, as the map's and
    the intrinsics' errors, which the centroid σ leaves out, are in it; 1 otherwise and for
    exact solutions (nothing to scale by).
    """

    world_from_camera: np.ndarray
    reprojection_rms_px: float
    position_covariance_m2: np.ndarray | None = None
    centroid_sigma_px: dict | None = None
    reprojection_chi2: float | None = None
    reprojection_dof: int | None = None
    covariance_scale: float = 1.0

    @property
    def position_m(self) -> np.ndarray:
        """Camera centre in the world (m)."""
        return self.world_from_camera[:3, 3]

    @property
    def position_sigma_m(self) -> np.ndarray | None:
        """Standard deviation (m) of each world coordinate of the centre (√ of the diagonal)."""
        if self.position_covariance_m2 is None:
            return None
        return np.sqrt(np.clip(np.diag(self.position_covariance_m2), 0.0, None))

    def to_dict(self) -> dict:
        """Plain-dict form (for ``--json``); NaN (an undetermined pose) is written ``null``."""
        out = {"world_from_camera": self.world_from_camera.tolist(),
               "position_m": self.position_m.tolist(),
               "reprojection_rms_px": float(self.reprojection_rms_px)}
        if self.position_covariance_m2 is not None:
            out["position_covariance_m2"] = _finite_or_none(self.position_covariance_m2)
            out["position_sigma_m"] = _finite_or_none(self.position_sigma_m)
        if self.centroid_sigma_px is not None:
            out["centroid_sigma_px"] = {k: [float(v) for v in s]
                                        for k, s in self.centroid_sigma_px.items()}
        if self.reprojection_chi2 is not None:
            out["reprojection_chi2"] = float(self.reprojection_chi2)
            out["reprojection_dof"] = int(self.reprojection_dof)
            out["covariance_scale"] = float(self.covariance_scale)
        return out


def _finite_or_none(values) -> list:
    return [_finite_or_none(v) if np.ndim(v) else (float(v) if np.isfinite(v) else None)
            for v in values]


@dataclass(frozen=True)
class Located:
    """The result of :func:`locate`: the preferred pose first in ``solutions``; ``leds`` are the
    ids used, ``method`` the solver family."""

    solutions: tuple
    leds: tuple
    method: str

    @property
    def best(self) -> Pose:
        """The preferred solution."""
        return self.solutions[0]


def _pose(rvec, tvec) -> np.ndarray:
    rot, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))
    pose = np.eye(4)
    pose[:3, :3] = rot.T
    pose[:3, 3] = -rot.T @ np.asarray(tvec, dtype=np.float64).ravel()
    return pose


def reprojection_rms(world_from_camera, image_points_px, led_positions_m, camera) -> float:
    """RMS distance (px) between the LEDs projected from a pose and their image points; ``inf``
    when an LED lies behind the camera."""
    pose = np.asarray(world_from_camera, dtype=np.float64)
    obj = np.asarray(led_positions_m, dtype=np.float64).reshape(-1, 3)
    rot = pose[:3, :3].T
    tvec = -rot @ pose[:3, 3]
    if np.any((obj @ rot.T + tvec)[:, 2] <= 0):
        return float("inf")
    proj, _ = cv2.projectPoints(obj, cv2.Rodrigues(rot)[0], tvec, camera.camera_matrix,
                                np.asarray(camera.distortion, dtype=np.float64))
    img = np.asarray(image_points_px, dtype=np.float64).reshape(-1, 2)
    return float(np.sqrt(np.mean(np.sum((proj.reshape(-1, 2) - img) ** 2, -1))))


def _coplanar(points: np.ndarray, tol_m: float = 1e-6) -> bool:
    centred = points - points.mean(0)
    return bool(np.linalg.svd(centred, compute_uv=False)[-1] <= tol_m * max(1.0, len(points)))


def _unique(poses: list[Pose]) -> list[Pose]:
    out = []
    for p in poses:
        if not any(np.linalg.norm(p.position_m - q.position_m) < 1e-3 and np.degrees(np.arccos(
                np.clip((np.trace(p.world_from_camera[:3, :3].T @ q.world_from_camera[:3, :3]) - 1)
                        / 2, -1, 1))) < 0.1 for q in out):
            out.append(p)
    return out


def _plausible(poses: list[Pose], factor: float, margin_px: float) -> list[Pose]:
    poses = [p for p in poses if np.isfinite(p.reprojection_rms_px)]
    if not poses:
        return []
    best = min(p.reprojection_rms_px for p in poses)
    return [p for p in poses if p.reprojection_rms_px <= max(factor * best, best + margin_px)]


def _order(poses: list[Pose], gravity) -> list[Pose]:
    if gravity is None:
        return sorted(poses, key=lambda p: p.reprojection_rms_px)
    up = np.asarray(gravity, dtype=np.float64)
    up = up / np.linalg.norm(up)
    # world z expressed in the camera frame is the third row of world_from_camera's rotation
    return sorted(poses, key=lambda p: -float(p.world_from_camera[2, :3] @ up))


def _gravity(gravity) -> np.ndarray:
    g = np.asarray(gravity, dtype=np.float64).ravel()
    if g.size != 3 or not np.all(np.isfinite(g)) or np.linalg.norm(g) == 0:
        raise ParameterError("gravity", gravity, "three finite numbers, not all zero")
    return g / np.linalg.norm(g)


def rotation_from_gravity(gravity, yaw_rad: float) -> np.ndarray:
    """``world_from_camera`` rotation (3×3) whose world up is ``gravity`` (in the camera frame)
    and whose heading is ``yaw_rad``: the angle from world x to the horizontal projection of the
    camera's x axis (image right), or of its y axis when x is vertical."""
    up = _gravity(gravity)
    axis = np.cross(up, [0.0, 0.0, 1.0])
    angle = np.arctan2(np.linalg.norm(axis), up[2])
    r0 = (cv2.Rodrigues(axis / np.linalg.norm(axis) * angle)[0] if np.linalg.norm(axis) > 1e-12
          else (np.eye(3) if up[2] > 0 else np.diag([1.0, -1.0, -1.0])))
    ref = r0[:, 0] if np.hypot(r0[0, 0], r0[1, 0]) > 1e-6 else r0[:, 1]
    turn = yaw_rad - np.arctan2(ref[1], ref[0])
    c, s = np.cos(turn), np.sin(turn)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ r0


def locate(detections, led_positions_m: dict, camera: CameraPreset, *, gravity=None,
           height_m: float | None = None, yaw_deg: float | None = None,
           factor: float = AMBIGUITY_FACTOR, margin_px: float = MARGIN_PX,
           centroid_sigma_px=DEFAULT_CENTROID_SIGMA_PX) -> Located:
    """Every camera pose that explains ``detections`` ``[(led_id, (u, v)), …]`` about equally
    well against the map ``{led_id: (x, y, z)}`` (see the module doc). Unknown ids are ignored.

    ``centroid_sigma_px``: the centroids' σ (px) for each solution's position covariance: one
    number for every LED and axis, or ``{led_id: σ}`` / ``{led_id: (σ_x, σ_y)}``.
    """
    if gravity is not None:
        _gravity(gravity)  # a zero or non-finite reading is refused whatever the LED count
    known = [(str(i), c) for i, c in detections if str(i) in led_positions_m]
    if not known:
        raise ParameterError("detections", [i for i, _ in detections],
                             "at least one LED id of the map")
    ids = tuple(i for i, _ in known)
    sigma = sigma_array(centroid_sigma_px, ids)
    img = np.array([c for _, c in known], dtype=np.float64).reshape(-1, 2)
    obj = np.array([led_positions_m[i] for i in ids], dtype=np.float64).reshape(-1, 3)
    if not np.all(np.isfinite(img)):
        raise ParameterError("detections", list(ids), "finite centroids (px)")
    check_distinct_leds(obj, ids)
    k, dist = camera.camera_matrix, np.asarray(camera.distortion, dtype=np.float64)
    if len(ids) >= 3:
        methods = ["p3p"] if len(ids) == 3 else (
            ["ippe", "sqpnp"] if _coplanar(obj) else ["sqpnp"])
        candidates = [c for m in methods for c in PNP_METHODS[m](obj, img, k, dist)]
        if not candidates:  # P3P finds none for a degenerate triangle: SQPnP's optimum
            candidates = PNP_METHODS["sqpnp"](obj, img, k, dist)
        poses = []
        for rvec, tvec in candidates:
            if len(ids) >= 4:
                rvec, tvec = cv2.solvePnPRefineLM(obj, img, k, dist, rvec.copy(), tvec.copy())
            pose = _pose(rvec, tvec)
            poses.append(Pose(pose, reprojection_rms(pose, img, obj, camera)))
        method = "pnp"
    elif len(ids) == 2:
        if gravity is None:
            raise ParameterError("gravity", None, "the accelerometer's reading with only 2 LEDs")

        def pose_at(yaw):
            rot = rotation_from_gravity(gravity, yaw)
            pose = np.eye(4)
            pose[:3, :3] = rot
            pose[:3, 3] = solve_position_known_orientation(img, obj, camera,
                                                           world_from_camera_rotation=rot)
            return pose

        def rms(yaw):
            e = reprojection_rms(pose_at(yaw), img, obj, camera)
            return e if np.isfinite(e) else 1e12

        grid = np.linspace(0, 2 * np.pi, 721)
        values = np.array([rms(y) for y in grid])
        poses = []
        step = grid[1] - grid[0]
        for i in range(len(grid) - 1):
            if values[i] <= values[i - 1] and values[i] <= values[i + 1] and values[i] < 1e12:
                res = scipy.optimize.minimize_scalar(rms, bounds=(grid[i] - step, grid[i] + step),
                                                     method="bounded", options={"xatol": 1e-9})
                pose = pose_at(res.x)
                poses.append(Pose(pose, reprojection_rms(pose, img, obj, camera)))
        method = "two-led+gravity"
    else:
        if gravity is None or yaw_deg is None or height_m is None:
            raise ParameterError("height_m" if height_m is None else "yaw_deg" if yaw_deg is None
                                 else "gravity", None,
                                 "gravity, yaw_deg and height_m with only 1 LED")
        rot = rotation_from_gravity(gravity, np.radians(float(yaw_deg)))
        pose = np.eye(4)
        pose[:3, :3] = rot
        pose[:3, 3] = solve_position_one_led_height(img, obj, camera,
                                                    world_from_camera_rotation=rot,
                                                    height_m=float(height_m))
        poses = [Pose(pose, reprojection_rms(pose, img, obj, camera))]
        method = "one-led+gravity+yaw+height"
    if height_m is not None and len(ids) > 1:
        # A known height keeps the solutions at it (within 10 cm).
        poses = [p for p in poses if abs(p.position_m[2] - float(height_m)) <= 0.1] or poses
    solutions = _order(_unique(_plausible(poses, factor, margin_px)), gravity)
    if not solutions:
        raise ParameterError("detections", list(ids), "a view the map can explain (no pose puts "
                             "every LED in front of the camera)")
    rotation_axes, position_axes = FREE_PARAMETERS[method]
    used = {i: (float(s[0]), float(s[1])) for i, s in zip(ids, sigma, strict=True)}
    dof = max(0, img.size - len(rotation_axes) - len(position_axes))
    scaled = []
    for p in solutions:
        chi2 = reprojection_chi2(p.world_from_camera, img, obj, camera, sigma)
        scale = max(1.0, chi2 / dof) if dof > 0 else 1.0
        cov = position_covariance(p.world_from_camera, obj, camera, sigma,
                                  rotation_axes=rotation_axes, position_axes=position_axes)
        scaled.append(replace(p, centroid_sigma_px=used, position_covariance_m2=scale * cov,
                              reprojection_dof=dof, reprojection_chi2=chi2,
                              covariance_scale=scale))
    solutions = scaled
    return Located(tuple(solutions), ids, method)


@dataclass(frozen=True)
class LocatedPhoto:
    """:func:`locate_photo`'s result: the poses (``located``), the strongest detection of each
    mapped LED (``detections``, ``{led_id: Detection}``), the camera in the image's orientation
    (``camera``) and how many detections the frame gave (``count``)."""

    located: Located
    detections: dict
    camera: CameraPreset
    count: int


def oriented_camera(camera: CameraPreset, axis: int) -> CameraPreset:
    """The camera in the image's orientation: a portrait photo of a landscape sensor (rows along
    image x, ``axis`` 1) is a pinhole image in its own right, with the focal lengths and
    principal point swapped (exact for a centred principal point, whichever way the phone was
    turned)."""
    if axis != 1:
        return camera
    return replace(camera, width=camera.height, height=camera.width, fx_px=camera.fy_px,
                   fy_px=camera.fx_px, cx_px=camera.cy_px, cy_px=camera.cx_px)


def locate_photo(image, leds, camera: CameraPreset, *, gravity=None,
                 height_m: float | None = None, yaw_deg: float | None = None, crop_px=None,
                 name: str = "image", detect_options: dict | None = None) -> LocatedPhoto:
    """Detect the map's LEDs (``leds``: :class:`MapLed` list) in ``image``
    (:func:`vlcsim.detect.detect`, candidates = the map's frequencies; the strongest detection
    of each id), then :func:`locate` with each LED's centroid σ from its detection
    (:func:`vlcsim.positioning.uncertainty.centroid_sigma_px`). ``name`` names the image in
    the error raised when no mapped LED is found; ``detect_options`` are more keyword arguments
    for :func:`~vlcsim.detect.detect` (experiments: ``threshold_fraction``, ``merge_gap_px``)."""
    from vlcsim.detect import detect, resolve_camera
    from vlcsim.detect.background import to_gray
    from vlcsim.detect.select import strongest_per_id

    dets = detect(image, camera=camera, candidates_hz={m.led_id: m.frequency_hz for m in leds},
                  crop_px=crop_px, **(detect_options or {}))
    used, axis = resolve_camera(np.shape(image), camera, gray=to_gray(image), crop_px=crop_px)
    best = strongest_per_id(dets)
    if not best:
        raise ParameterError("image", name, "a photo showing LEDs of the map (none detected)")
    result = locate([(k, d.centroid_px) for k, d in best.items()],
                    {m.led_id: m.position_m for m in leds}, oriented_camera(used, axis),
                    gravity=gravity, height_m=height_m, yaw_deg=yaw_deg,
                    centroid_sigma_px={k: detection_sigma_px(d) for k, d in best.items()})
    return LocatedPhoto(result, best, oriented_camera(used, axis), len(dets))
