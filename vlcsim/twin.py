"""Digital twins of a user's room and phone from photos of its mapped LEDs (``vlcsim fit-twin``).

A twin is a scene whose LEDs are domes (:mod:`vlcsim.luminaire`, ``luminaire_shape="sphere"``:
a disc turned towards the camera with a radial profile and a cosⁿ beam about the downward axis)
at the map's positions, with the map's tag frequencies. From photos and the LED map:

1. **pose** each photo (:func:`pose_photo`): the photo in the sensor's orientation and the camera
   at its own pixels (:func:`photo_camera`: native, a resized copy, or a crop at the camera's
   pixel scale; a photo that is none of these is refused in one line), detected against the
   map's frequencies, PnP against the map (:func:`solve_pose`; with three LEDs the P3P solution
   whose blob sizes fall as 1/distance, :func:`pick_p3p`);
2. **fit** the luminaires to the photos' bright bands (:func:`band_views` →
   :func:`fit_luminaires`): the central rows of every bright band near each blob's centre, as
   gray codes against the radius at the LED (m; a band off the centre cuts the dome along a
   chord), against the codes the camera's sensor → ISP → JPEG gives a radiance
   (:func:`code_map`, saturated samples censored), with a robust loss (soft-L1: chip hot spots a
   radial profile cannot carry are outliers). Model per view ``A·p(r/R)`` (``p`` the exponential
   skirt profile: a flat core ``edge·R``, a skirt of length ``skirt_length·R``; ``R`` one radius
   for alike LEDs, or one per LED; ``A`` a level per view); then
   ``log A = log(L₀ per cd · I_led) + n·log cos θ + log falloff`` over the views gives the beam
   exponent ``n`` and each LED's intensity (cd) — a per-LED offset in log level;
3. **write** the scene (:func:`scene_xml`, :func:`write_scene`: atomically);
4. **score** it per LED (:func:`score_photo`): a window of the native sensor around each detected
   LED rendered at the photo's pose and native timing (:func:`render_window`), through the
   camera's sensor, ISP and JPEG, measured beside the photo's window by
   :func:`vlcsim.compare.measure` and judged by :data:`CRITERIA`.

The radius is where the disc ends; where the fitted skirt has fallen below :data:`CUT_LEVEL` of
the core before it, the photos cannot see the cut, and the radius is put where the skirt reaches
that level (the profile's lengths, hence the LED's look and intensity, are unchanged).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError

#: (metric, kind, tolerance): "rel" |sim/real − 1| ≤ tol, "abs" |sim − real| ≤ tol, "db" the same
#: in dB, "code" 15 % or, below 20 codes, 3 codes (issue 10).
CRITERIA = (("period_px", "rel", 0.02), ("diameter_10_px", "rel", 0.10), ("contrast", "abs", 0.05),
            ("bright_code", "code", 0.15), ("dark_code", "code", 0.15),
            ("dark_std_code", "rel", 0.25), ("snr_db", "db", 3.0))
#: Measured and shown, without a criterion.
EXTRA_METRICS = ("diameter_50_px", "skirt_ratio", "peak_code", "edge_jitter_s", "edge_width_s")
UNITS = {"period_px": "px", "diameter_10_px": "px", "contrast": "", "bright_code": "code",
         "dark_code": "code", "dark_std_code": "code", "snr_db": "dB"}
RULES = {"rel": "within {:.0%}", "abs": "within {:g}", "db": "within {:g} dB",
         "code": "within {:.0%} or 3 codes"}

#: The skirt level below which a disc's cut is invisible (the radius is then put there).
CUT_LEVEL = 3e-3
#: Bright bands whose centre lies within this share of the blob's height from its centroid.
BAND_SPAN = 0.3
#: Soft-L1 scale of the residuals (codes): about the rms of a profile fit without hot spots.
OUTLIER_SCALE_CODES = 10.0
#: Gray codes at or above this are saturated: censored in the fit (only a model below counts).
SATURATED = 250.0
#: Starting values of every view's log level ``log A`` (the fit keeps the lowest cost).
LOG_LEVEL_STARTS = (0.5, 1.0, 1.5, 2.0)
#: σ of a view's log level about the beam model (band sampling, driver jitter: ~5 %).
LEVEL_SIGMA = 0.05
#: Prior spread (σ, log) of alike LEDs' intensities about their common level (drivers differ).
LED_SPREAD = 0.25
#: Beam exponents fitted (cos^n; n = 20 halves the intensity at 15°).
MIN_BEAM_N, MAX_BEAM_N = 0.05, 20.0
#: Prior of the beam exponent (mean, σ): a Lambertian LED give or take one; it weighs as one
#: view at LEVEL_SIGMA, so it decides n only where the views span too few angles.
BEAM_PRIOR = (1.0, 1.0)
#: Aspect-ratio tolerance of a resized copy (as :meth:`CameraPreset.scaled`).
ASPECT_TOLERANCE = 0.01
#: A fitted oscillator offset is written into the twin where it exceeds this many σ (else 0).
OFFSET_SIGMAS = 3.0


def passes(kind: str, tol: float, real: float, sim: float) -> bool:
    """Whether ``sim`` meets the criterion ``(kind, tol)`` against ``real`` (see :data:`CRITERIA`)."""
    if not (np.isfinite(real) and np.isfinite(sim)):
        return False
    if kind == "rel":
        return abs(sim / real - 1) <= tol if real else sim == 0
    if kind == "code":
        return abs(sim - real) <= (3.0 if real < 20 else tol * real)
    return abs(sim - real) <= tol


class TooFewLedsError(ParameterError):
    """A photo shows fewer than three of the map's LEDs: no PnP pose, so no twin."""


def sensor_view(image: np.ndarray, camera: CameraPreset | None = None) -> np.ndarray:
    """The photo with the sensor's rows along image y: a photo whose orientation (portrait or
    landscape) is not the sensor's (default landscape) is rotated by 90°."""
    landscape = True if camera is None else camera.width >= camera.height
    if (image.shape[1] >= image.shape[0]) == landscape:
        return image
    return np.ascontiguousarray(np.rot90(image))


def photo_camera(shape, camera: CameraPreset) -> tuple[CameraPreset, str]:
    """``(camera at the photo's pixels, how)`` for a photo of ``shape`` (H, W, in the sensor's
    orientation) taken with ``camera``: the camera itself at its size; :meth:`~CameraPreset.scaled`
    for a resized copy (its aspect ratio within :data:`ASPECT_TOLERANCE`: τ_row grows as the rows
    shrink); else a crop at the camera's pixel scale (:meth:`~CameraPreset.cropped`, centred:
    the crop's offset is unknown, and PnP's rotation takes up a principal point off by it, so
    the LEDs still project where they are seen). A photo larger than the sensor that is not a
    resized copy is refused (a one-line :class:`ParameterError`)."""
    h, w = int(shape[0]), int(shape[1])
    if (w, h) == (camera.width, camera.height):
        return camera, "native"
    if abs((w / h) / (camera.width / camera.height) - 1) <= ASPECT_TOLERANCE:
        return camera.scaled(w, h), f"resized to {w}×{h}"
    if w <= camera.width and h <= camera.height:
        return camera.cropped(w, h), f"a {w}×{h} crop at the camera's pixel scale"
    raise ParameterError("photo", f"{w}×{h} px", f"the aspect ratio {camera.width}:{camera.height} "
                         f"of camera '{camera.name}' (a resized copy) or a crop inside its "
                         f"{camera.width}×{camera.height} px")


def to_native(win, camera: CameraPreset, native: CameraPreset) -> tuple[int, int, int, int]:
    """(x0, y0, w, h) of the native sensor covering window ``win`` (x0, y0, w, h) of ``camera``
    (``native`` scaled or cropped, :func:`photo_camera`), clipped to the sensor: pixel
    boundaries map through the principal points and focal lengths."""
    kx, ky = native.fx_px / camera.fx_px, native.fy_px / camera.fy_px
    x0, y0, w, h = win

    def nx(b):
        return native.cx_px + 0.5 + (b - camera.cx_px - 0.5) * kx

    def ny(b):
        return native.cy_px + 0.5 + (b - camera.cy_px - 0.5) * ky

    a0, a1 = int(np.clip(round(nx(x0)), 0, native.width)), int(np.clip(round(nx(x0 + w)), 0, native.width))
    b0, b1 = int(np.clip(round(ny(y0)), 0, native.height)), int(np.clip(round(ny(y0 + h)), 0, native.height))
    return a0, b0, a1 - a0, b1 - b0


def _position(led) -> np.ndarray:
    return np.asarray(getattr(led, "centre_m", None) if hasattr(led, "centre_m") else led.position_m,
                      dtype=np.float64)


def solve_pose(image, camera, leds, candidates: dict) -> tuple[np.ndarray, list]:
    """(world_from_camera, detections) of a photo (``camera`` at its size) against ``leds``
    (objects with ``led_id`` and ``centre_m`` or ``position_m``, m), detected against
    ``candidates`` ``{led_id: Hz}``. An LED detected twice (a split blob, a reflection) keeps
    its highest-SNR detection; fewer than three LEDs raise :class:`TooFewLedsError`.

    With exactly three LEDs PnP has two exact solutions (P3P); the one kept is the one under
    which the blobs' widths across the rows times their distances agree best (alike LEDs look
    smaller as 1/distance: :func:`pick_p3p`). With more LEDs the solution is unique.
    """
    from vlcsim.detect import detect
    from vlcsim.detect.select import strongest_per_id
    from vlcsim.positioning.static import solve_pose_from_detections

    strongest = strongest_per_id(detect(image, camera=camera, candidates_hz=candidates))
    found = list(strongest.values())
    if len(found) < 3:
        raise TooFewLedsError("detected map LEDs", sorted(strongest),
                              "at least three of the map's LEDs (the twin's pose is a PnP pose)")
    led_map = {led.led_id: _position(led) for led in leds}
    sol = solve_pose_from_detections([(d.led_id, d.centroid_px) for d in found], led_map, camera,
                                     gravity=None)
    pose = sol.world_from_camera
    if len(found) == 3:
        pose = pick_p3p(found, led_map, camera)
    return pose, found


def pick_p3p(found, led_map, camera) -> np.ndarray:
    """world_from_camera of the exact P3P solution (``cv2.solveP3P``) that minimizes the spread
    of log(blob width across the rows × distance) over the three detected LEDs."""
    import cv2

    obj = np.array([led_map[d.led_id] for d in found], np.float64)
    img = np.array([d.centroid_px for d in found], np.float64)
    width = np.array([d.bbox_px[2] - d.bbox_px[0] if d.readout_axis == 0 else
                      d.bbox_px[3] - d.bbox_px[1] for d in found], np.float64)
    _, rvecs, tvecs = cv2.solveP3P(obj, img, np.asarray(camera.camera_matrix, np.float64),
                                   np.asarray(camera.distortion, np.float64), flags=cv2.SOLVEPNP_P3P)
    best = None
    for rvec, tvec in zip(rvecs, tvecs, strict=True):
        rot, _ = cv2.Rodrigues(rvec)
        centre = -rot.T @ tvec.ravel()
        spread = float(np.std(np.log(width * np.linalg.norm(obj - centre, axis=1))))
        if best is None or spread < best[0]:
            pose = np.eye(4)
            pose[:3, :3], pose[:3, 3] = rot.T, centre
            best = (spread, pose)
    return best[1]


@dataclass(frozen=True)
class PosedPhoto:
    """One posed photo: ``image`` in the sensor's orientation, ``camera`` at its pixels (``how``
    says which: native, resized, a crop), ``pose`` world_from_camera (4×4), ``detections``."""

    name: str
    image: np.ndarray
    camera: CameraPreset
    how: str
    pose: np.ndarray
    detections: tuple


def pose_photo(path, camera: CameraPreset, leds, candidates: dict) -> PosedPhoto:
    """Read, orient (:func:`sensor_view`), size (:func:`photo_camera`) and pose
    (:func:`solve_pose`) one photo; one-line :class:`ParameterError` when it cannot be."""
    from vlcsim.io import read_image

    image = sensor_view(read_image(path), camera)
    cam, how = photo_camera(image.shape, camera)
    try:
        pose, found = solve_pose(image, cam, leds, candidates)
    except TooFewLedsError as err:  # say how the photo was taken (a crop, a resized copy)
        raise TooFewLedsError(err.name, err.value, f"{err.expected}; the photo taken as {how}, "
                              f"τ_row {cam.row_time_s * 1e6:.2f} µs") from None
    return PosedPhoto(Path(path).name, image, cam, how, pose, tuple(found))


def window(detection, camera, *, margin: float = 4.0, multiple: int = 16) -> tuple[int, int, int, int]:
    """(x0, y0, w, h) in px: a window around a detected blob, on the JPEG's 16 px grid, wider than tall."""
    x0, y0, x1, y1 = detection.bbox_px
    cx, cy = detection.centroid_px
    half = margin * max(x1 - x0, y1 - y0, 64) / 2
    h = int(np.ceil(2 * half / multiple) * multiple)
    w = h + 4 * multiple
    wx = int(np.clip(np.floor((cx - w / 2) / multiple) * multiple, 0, max(0, camera.width - w)))
    wy = int(np.clip(np.floor((cy - h / 2) / multiple) * multiple, 0, max(0, camera.height - h)))
    return wx, wy, min(w, camera.width), min(h, camera.height)


def isp_for(camera: CameraPreset):
    """The camera's ISP preset (its name's, else ``neutral``), as ``vlcsim render`` picks it."""
    from vlcsim.isp import ISP_PRESETS, get_isp

    return get_isp(camera.name if camera.name in ISP_PRESETS else "neutral")


def render_window(scene, scene_params, pose, camera, win, *, spp: int, seed: int, exposure_s: float,
                  iso: float):
    """``(rgb, crop, seconds)``: the twin's phone JPEG (decoded RGB) of one native-timing window
    ``win`` of ``camera`` (native) at ``pose``, the cropped preset and the render time (s).
    ``scene``: a bundled name or an XML path with the twin's parameters (``cam_x/y/z`` turn the
    domes towards the camera); ``exposure_s`` is the one asked of the camera (its model gives
    the integration window)."""
    from vlcsim.isp import phone_jpeg
    from vlcsim.render import render
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor, lens_falloff

    x0, y0, w, h = win
    crop = camera.cropped(w, h, x0=x0, y0=y0)
    t = time.perf_counter()
    at = dict(zip(("cam_x", "cam_y", "cam_z"), (f"{v:.6f}" for v in np.asarray(pose)[:3, 3]), strict=True))
    loaded = load_scene(scene, camera=crop, spp=spp, max_depth=1, params={**at, **scene_params})
    frame = render(loaded, exposure_s=exposure_s, t0_s=y0 * camera.row_time_s, seed=seed,
                   camera_pose=lambda _t: pose)
    seconds = time.perf_counter() - t
    # Lens fall-off of the full sensor, cut to the window (the sensor's own would normalize by
    # the crop's corner).
    falloff = lens_falloff(camera)[y0:y0 + h, x0:x0 + w, None]
    out = apply_sensor(frame.radiance * falloff, camera=crop, exposure_s=exposure_s, iso=iso,
                       seed=seed, bayer=True, output="raw", falloff=False)
    _, rgb = phone_jpeg(out.raw_dn, settings=isp_for(camera), black_level_dn=out.black_level_dn,
                        white_level_dn=out.white_level_dn, bayer_pattern=crop.bayer_pattern)
    return rgb, crop, seconds


def measure_led(rgb, crop, led_id, candidates: dict):
    """BlobStats of LED ``led_id`` in a window around it (``None`` where not found; a failed
    measurement is a warning), detected against all ``candidates`` as in the whole photo; a
    blob the detector finds but cannot name is measured as ``led_id``
    (:func:`vlcsim.compare.measure`)."""
    from vlcsim.compare import measure

    try:
        stats = measure(rgb, camera=crop, candidates_hz=candidates, led_id=led_id)
    except Exception as err:  # noqa: BLE001 — a failed measurement is a table entry
        warnings.warn(f"measure failed on LED {led_id}: {err}", stacklevel=2)
        return None
    blobs = [b for b in stats.blobs if b.led_id == led_id]
    return max(blobs, key=lambda b: b.snr_db) if blobs else None


def fit_frequency_offsets(posed_photos, candidates: dict) -> dict:
    """Each tag oscillator's relative frequency offset from the photos: ``{led_id:
    {"frequency_error", "sigma", "views", "measured_hz"}}`` for every LED measured in a window
    of some photo (:func:`measure_led`: the detector's refined tone frequency ``period_hz`` and
    its Cramér–Rao σ ``frequency_sigma_hz``). The offset is the inverse-variance mean of
    ``f_measured/f_nominal − 1`` over the LED's views, its σ that of the mean, scaled up by the
    views' scatter about it where that exceeds their σ (√(χ²/(n − 1)), the Birge ratio) —
    what :class:`vlcsim.waveforms.Square`'s ``frequency_error`` is (the LED runs at
    ``frequency_hz·(1 + frequency_error)``)."""
    seen: dict = {}
    for p in posed_photos:
        for det in p.detections:
            x0, y0, w, h = window(det, p.camera)
            crop = p.camera.cropped(w, h, x0=x0, y0=y0)
            b = measure_led(p.image[y0:y0 + h, x0:x0 + w], crop, det.led_id, candidates)
            if b is None or not (np.isfinite(b.period_hz) and np.isfinite(b.frequency_sigma_hz)
                                 and b.frequency_sigma_hz > 0):
                continue
            f0 = float(candidates[det.led_id])
            seen.setdefault(det.led_id, []).append((b.period_hz / f0 - 1, b.frequency_sigma_hz / f0,
                                                    b.period_hz))
    out = {}
    for led, rows in seen.items():
        e, sig, hz = (np.array(c, dtype=np.float64) for c in zip(*rows, strict=True))
        w = 1 / sig ** 2
        mean = float(np.sum(w * e) / np.sum(w))
        sigma = float(1 / np.sqrt(np.sum(w)))
        if e.size > 1:
            sigma *= max(1.0, float(np.sqrt(np.sum(w * (e - mean) ** 2) / (e.size - 1))))
        out[led] = {"frequency_error": float(np.clip(mean, -0.1, 0.1)), "sigma": sigma,
                    "views": int(e.size), "measured_hz": hz.tolist()}
    return out


def led_table(real_blob, sim_blobs) -> dict:
    """Metric → ``{"real", "sim", "pass"}`` (``pass`` ``None`` for :data:`EXTRA_METRICS`).
    ``sim_blobs``: one BlobStats or a list of them (jitter draws): ``sim`` is the median of the
    draws that measured it (NaN unless at least half did; each metric's own median), judged by
    :data:`CRITERIA`, and ``sim_draws`` lists each draw's value."""
    draws = sim_blobs if isinstance(sim_blobs, list) else [sim_blobs]
    table = {}
    for metric in EXTRA_METRICS + tuple(c[0] for c in CRITERIA):
        r = float(getattr(real_blob, metric)) if real_blob else float("nan")
        values = [float(getattr(b, metric)) if b else float("nan") for b in draws]
        s = float(np.nanmedian(values)) if 2 * np.isfinite(values).sum() >= len(values) else float("nan")
        crit = next((c for c in CRITERIA if c[0] == metric), None)
        table[metric] = {"real": r, "sim": s,
                         "pass": None if crit is None else passes(crit[1], crit[2], r, s)}
        if len(draws) > 1:
            table[metric]["sim_draws"] = values
    return table


def criteria_count(leds: dict) -> tuple[int, int]:
    """(met, total) criteria over ``{led_id: led_table}``."""
    met = sum(1 for t in leds.values() for e in t.values() if isinstance(e, dict) and e.get("pass"))
    total = sum(1 for t in leds.values() for e in t.values()
                if isinstance(e, dict) and e.get("pass") is not None)
    return met, total


# --- the fit ------------------------------------------------------------------------------------


def code_map(camera: CameraPreset, *, exposure_s: float, iso: float, frequency_hz: float | None = None,
             period_rows: int = 16) -> np.ndarray:
    """Rows (radiance W·sr⁻¹·m⁻², gray code) of the camera's sensor → ISP → JPEG on a ramp
    across the rows (black to saturated), banded along them as the blobs are: a 50 % square
    wave at ``frequency_hz`` seen through the camera's row windows (its exact window means over
    the integration window the camera model gives ``exposure_s``), or without it sharp bands of
    ``period_rows``. The code is the mean of the rows of each bright band's plateau within
    ±max(1, period/8) of its middle, where :func:`band_views` takes its samples (demosaicing
    and 4:2:0 chroma mix each band with its dark neighbours, more so for narrow bands); made
    non-decreasing."""
    from vlcsim.detect.background import to_gray
    from vlcsim.isp import phone_jpeg
    from vlcsim.sensor import apply_sensor
    from vlcsim.waveforms import Square

    height = 256
    crop = replace(camera, width=1024, height=height, cx_px=511.5, cy_px=height / 2 - 0.5)
    ramp = np.geomspace(1e-5, 1e5, 1024, dtype=np.float32)  # black to saturated at any exposure
    r = np.arange(height, dtype=np.float64)
    if frequency_hz is None:
        level = ((r % period_rows) < period_rows // 2).astype(np.float64)
        period = float(period_rows)
    else:
        window = camera.integration_time_s(exposure_s)
        level = Square(float(frequency_hz), 0.5).mean(r * camera.row_time_s, r * camera.row_time_s + window)
        period = 1 / (float(frequency_hz) * camera.row_time_s)
    radiance = (ramp[None, :, None] * level[:, None, None]).repeat(3, axis=2).astype(np.float32)
    out = apply_sensor(radiance, camera=crop, exposure_s=exposure_s, iso=iso, seed=1,
                       bayer=True, output="raw", falloff=False)
    _, rgb = phone_jpeg(out.raw_dn, settings=isp_for(camera), black_level_dn=out.black_level_dn,
                        white_level_dn=out.white_level_dn, bayer_pattern=crop.bayer_pattern)
    q = max(1, int(period / 8))
    plateau = level >= level.max() - 1e-9
    edges = np.flatnonzero(np.diff(np.concatenate([[0], plateau.astype(int), [0]])))
    mids = [(a + b - 1) // 2 for a, b in zip(edges[::2], edges[1::2], strict=True)]
    rows = np.concatenate([np.arange(m - q, m + q + 1) for m in mids if 16 <= m - q and m + q < height - 16])
    gray = to_gray(rgb).astype(np.float64)[rows][:, 8:-8].mean(axis=0)
    return np.column_stack([ramp[8:-8], np.maximum.accumulate(gray)])


@dataclass(frozen=True)
class BandView:
    """One LED seen in one photo: ``radius_m`` and ``codes`` of its bright bands' central rows
    (the radius at the LED, m), ``theta_rad`` the view angle off the LED's downward axis,
    ``falloff`` the lens's relative illumination at the blob."""

    photo: str
    led_id: str
    radius_m: np.ndarray
    codes: np.ndarray
    theta_rad: float
    falloff: float


def radius_at_led(x_px, y_px, camera: CameraPreset, pose, centre_m) -> np.ndarray:
    """Distance (m) from the LED's centre ``centre_m`` (world) of the points where the rays of
    pixels ``(x_px, y_px)`` meet the plane through it facing the camera (a dome's silhouette
    disc): exact off the optical axis, where ``r_px·distance/f`` overstates radial lengths by
    1/cos²α."""
    import cv2

    pose = np.asarray(pose, dtype=np.float64)
    p = pose[:3, :3].T @ (np.asarray(centre_m, dtype=np.float64) - pose[:3, 3])  # camera frame
    pts = np.column_stack([np.asarray(x_px, np.float64), np.asarray(y_px, np.float64)])
    und = cv2.undistortPoints(pts.reshape(-1, 1, 2), np.asarray(camera.camera_matrix, np.float64),
                              np.asarray(camera.distortion, np.float64)).reshape(-1, 2)
    rays = np.column_stack([und, np.ones(len(und))])
    t = (p @ p) / (rays @ p)
    return np.linalg.norm(rays * t[:, None] - p, axis=1)


def band_views(posed: PosedPhoto, leds, *, max_radius_m: float = 0.06) -> list[BandView]:
    """The :class:`BandView` of every LED detected in a posed photo (see the module docstring)."""
    from vlcsim.detect.background import to_gray
    from vlcsim.sensor import lens_falloff

    camera, pose = posed.camera, posed.pose
    by_id = {led.led_id: _position(led) for led in leds}
    fall = lens_falloff(camera)
    gray = to_gray(posed.image).astype(np.float64)
    h, w = gray.shape
    out = []
    for d in posed.detections:
        cx, cy = d.centroid_px
        v = by_id[d.led_id] - pose[:3, 3]
        dist = float(np.linalg.norm(v))
        period = 1 / (d.peak_frequency_hz * camera.row_time_s)
        y0 = int(cy - period / 2)
        band = gray[max(0, y0):y0 + int(period) + 1, max(0, int(cx) - 3):int(cx) + 4].mean(axis=1)
        # the middle of the bright band's plateau (its on-rows averaged, so noise cannot pick an end)
        band = np.convolve(band, np.ones(max(1, int(period / 4))) / max(1, int(period / 4)), "same")
        ys, q = max(0, y0) + int(np.argmax(band)), max(1, int(period / 8))
        reach = int(np.ceil(max_radius_m * camera.fx_px / dist))
        x = np.arange(max(0, int(cx) - reach), min(w, int(cx) + reach + 1))
        span = BAND_SPAN * (d.bbox_px[3] - d.bbox_px[1])
        ks = np.arange(np.ceil((cy - span - ys) / period), np.floor((cy + span - ys) / period) + 1)
        centres = [c for c in (int(round(ys + k * period)) for k in ks) if q <= c < h - q]
        if not centres:
            continue
        # every row of each band's plateau on its own (a mean over rows at different chord
        # heights is not the profile at the central one's)
        rows = np.concatenate([np.arange(c - q, c + q + 1) for c in centres])
        prof = gray[rows][:, x].ravel()
        r_m = radius_at_led(np.tile(x, rows.size), np.repeat(rows, x.size), camera, pose,
                            by_id[d.led_id])
        keep = r_m < max_radius_m
        out.append(BandView(posed.name, d.led_id, r_m[keep], prof[keep],
                            float(np.arccos(np.clip(v[2] / dist, -1, 1))),
                            float(fall[int(np.clip(cy, 0, h - 1)), int(np.clip(cx, 0, w - 1))])))
    return out


def fit_luminaires(views: list[BandView], cmap, *, shared_radius: bool = True,
                   camera_sensitivities: str | None = None, all_ids=None, disc_cut: bool = True) -> dict:
    """Robust least squares in codes (see the module docstring). Returns ``{"params"`` (the
    scene's ``<default>`` values, strings), ``"leds"`` ({id: {radius_m, intensity_cd}}),
    ``"edge"``, ``"skirt_length"``, ``"beam_n"``, ``"rms_codes"``, ``"beam_log_residuals"}``.
    ``cmap``: a :func:`code_map`, or one per LED id (its tag's bands). ``shared_radius``: one
    radius for every LED (alike LEDs; only their intensities differ). ``all_ids``: the map's LEDs,
    reported too where no view shows them (the common level, the median radius; ``seen``
    says which). ``disc_cut=False``: the profile is not cut at the disc's edge in the fit (the
    radius is then where the skirt reaches :data:`CUT_LEVEL`). Where the views span no angle (one
    view angle), the beam exponent is the prior's, :data:`BEAM_PRIOR`."""
    import scipy.optimize

    from vlcsim.luminaire import Luminaire, Profile
    from vlcsim.spectral import DEFAULT_CAMERA

    if not views:
        raise ParameterError("views", 0, "at least one LED view with bright bands")
    sens = camera_sensitivities or DEFAULT_CAMERA
    ids = sorted({v.led_id for v in views})
    radius_of = (lambda led: 0) if shared_radius else ids.index
    n_radii = 1 if shared_radius else len(ids)
    maps = cmap if isinstance(cmap, dict) else dict.fromkeys(ids, cmap)
    n_views = len(views)
    r_all = np.concatenate([v.radius_m for v in views])
    c_all = np.concatenate([v.codes for v in views])
    view_of = np.concatenate([np.full(v.radius_m.size, i) for i, v in enumerate(views)])
    radius_index = np.array([radius_of(v.led_id) for v in views])[view_of]
    sat = c_all >= SATURATED
    led_of = np.array([v.led_id for v in views])[view_of]
    by_led = {led: (led_of == led, np.log(maps[led][:, 0]), maps[led][:, 1]) for led in ids}

    def residuals(p):
        # p(ρ) of vlcsim.luminaire.profile_value (exponential skirt, level 1), cut at the disc's edge
        edge, length = min(p[0], 1.0), p[1]
        rho = r_all / (p[2:2 + n_radii][radius_index] * 1e-3)
        prof = np.where(rho <= edge, 1.0, np.exp(-np.maximum(rho - edge, 0.0) / length))
        log_model = p[2 + n_radii:][view_of] + np.log(np.maximum(prof, 1e-30))
        if disc_cut:
            log_model = np.where(rho <= 1.0, log_model, -60.0)
        model = np.empty_like(log_model)
        for sel, log_u, codes in by_led.values():
            model[sel] = np.interp(log_model[sel], log_u, codes)
        # Saturated samples are censored: only a model below them is an error.
        return np.where(sat, np.minimum(model - c_all, 0.0), model - c_all)

    lo = [0.005, 0.01] + [2.0] * n_radii + [-12.0] * n_views
    hi = [1.0, 3.0] + [300.0] * n_radii + [12.0] * n_views
    # Starts from the data: each view's level from its brightest unsaturated codes (the code
    # map inverted), the radius from where the codes fall below a tenth of them.
    log_a0, reach = [], []
    for v in views:
        top = float(np.percentile(v.codes, 98))
        log_a0.append(float(np.interp(min(top, SATURATED - 1), maps[v.led_id][:, 1],
                                      np.log(maps[v.led_id][:, 0]))))
        outside = v.radius_m[v.codes >= 0.1 * top]
        reach.append(float(outside.max()) if outside.size else 0.02)
    log_a0 = np.clip(log_a0, lo[-1] + 1, hi[-1] - 1)
    r0 = float(np.clip(np.median(reach) * 1e3, 3.0, 200.0))
    # Each sample depends on the shape, its LED's radius and its view's level only: the finite
    # differences of the views' levels are taken together.
    import scipy.sparse

    n = r_all.size
    sparsity = scipy.sparse.lil_matrix((n, 2 + n_radii + n_views), dtype=np.int8)
    sparsity[:, :2] = 1
    sparsity[np.arange(n), 2 + radius_index] = 1
    sparsity[np.arange(n), 2 + n_radii + view_of] = 1
    best = None
    for edge0, scale in ((0.1, 1.0), (0.3, 1.2), (0.5, 1.5)):
        x0 = np.concatenate([[edge0, 0.2], np.full(n_radii, min(r0 * scale, 290.0)), log_a0])
        fit = scipy.optimize.least_squares(residuals, x0, bounds=(lo, hi), loss="soft_l1",
                                           f_scale=OUTLIER_SCALE_CODES, x_scale="jac",
                                           jac_sparsity=sparsity)
        if best is None or fit.cost < best.cost:
            best = fit
    edge, length = float(min(best.x[0], 1.0)), float(best.x[1])
    radii = {led: float(best.x[2 + radius_of(led)]) * 1e-3 for led in ids}
    # A cut below CUT_LEVEL of the core is invisible: the radius goes where the skirt reaches it
    # (same physical core and skirt lengths).
    cut = edge + length * np.log(1 / CUT_LEVEL)
    if cut < 1.0 or not disc_cut:
        radii = {led: r * cut for led, r in radii.items()}
        edge, length = edge / cut, length / cut
    log_a = best.x[2 + n_radii:]
    # log A = c + δ_LED + n·log cos θ + log falloff: a common level, per-LED offsets held to
    # the alike LEDs' spread by pseudo-observations δ = 0 of weight LEVEL_SIGMA/LED_SPREAD
    # (a random effect: an LED seen at several angles is fixed by its views, one seen once
    # shares the beam's angle dependence with the others), and the beam exponent.
    cos_theta = np.log(np.maximum(np.cos([v.theta_rad for v in views]), 1e-6))
    fit_beam = np.ptp(cos_theta) >= 1e-3
    design = np.zeros((n_views + len(ids) + 1, 2 + len(ids)))
    design[:n_views, 0] = 1.0
    for i, v in enumerate(views):
        design[i, 1 + ids.index(v.led_id)] = 1.0
    design[:n_views, -1] = cos_theta if fit_beam else 0.0
    design[n_views:-1, 1:-1] = np.eye(len(ids)) * LEVEL_SIGMA / LED_SPREAD
    # the beam's prior (a pseudo-observation n = BEAM_PRIOR[0] ± BEAM_PRIOR[1]), which decides
    # n only where the views span too few angles
    design[-1, -1] = LEVEL_SIGMA / BEAM_PRIOR[1]
    target = np.concatenate([log_a - np.log([v.falloff for v in views]), np.zeros(len(ids)),
                             [BEAM_PRIOR[0] * LEVEL_SIGMA / BEAM_PRIOR[1]]])
    # a cosⁿ beam has n > 0 (a few views over a narrow range of angles can prefer n < 0)
    bounds = (np.r_[-np.inf * np.ones(1 + len(ids)), MIN_BEAM_N],
              np.r_[np.inf * np.ones(1 + len(ids)), MAX_BEAM_N])
    sol = scipy.optimize.lsq_linear(design, target, bounds=bounds).x
    beam_n = float(sol[-1]) if fit_beam else BEAM_PRIOR[0]
    profile = Profile(edge=edge, skirt_level=1.0, skirt_length=length)
    params = {"led_skirt": "exponential", "led_edge": f"{edge:.4f}", "led_skirt_level": "1",
              "led_skirt_length": f"{length:.4f}", "led_beam_n": f"{beam_n:.3f}"}
    leds = {}
    median_radius = float(np.median(list(radii.values())))
    # LEDs of the map that no view shows: the common level and the median radius (alike LEDs)
    for led in sorted(set(ids) | {str(i) for i in (all_ids or ())}):
        radius = radii.get(led, median_radius)
        offset = float(sol[1 + ids.index(led)]) if led in ids else 0.0
        per_cd = Luminaire(intensity_cd=1.0, profile=profile).core_radiance(np.pi * radius ** 2, sens)
        intensity = float(np.exp(sol[0] + offset) / per_cd)
        leds[led] = {"radius_m": radius, "intensity_cd": intensity, "seen": led in ids}
        params[f"led_{led}_radius_m"] = f"{radius:.5f}"
        params[f"led_{led}_intensity_cd"] = f"{intensity:.4g}"
    residual = (design @ sol - target)[:n_views]
    return {"params": params, "leds": leds, "edge": edge, "skirt_length": length,
            "beam_n": beam_n, "rms_codes": float(np.sqrt(np.mean(best.fun ** 2))),
            "beam_log_residuals": residual.tolist()}


# --- the scene ----------------------------------------------------------------------------------

#: Scene parameters of a written twin besides the per-LED ones, with their defaults.
SCENE_DEFAULTS = {"led_edge": "0.1", "led_skirt": "exponential", "led_skirt_level": "1",
                  "led_skirt_length": "0.2", "led_beam_n": "1", "led_jitter_s": "0",
                  "led_tau_s": "0", "led_slow_fraction": "1", "cam_x": "0", "cam_y": "0",
                  "cam_z": "0", "led_duty": "0.5"}


def _safe_id(led_id: str) -> str:
    import re

    if not re.fullmatch(r"[A-Za-z0-9_]+", str(led_id)):
        raise ParameterError("led id", led_id, "letters, digits and _ (a scene parameter name)")
    return str(led_id)


def scene_xml(leds, params: dict | None = None, *, radius_m: float = 0.02,
              intensity_cd: float = 10.0, note: str = "") -> str:
    """A twin scene (Mitsuba XML) of the map's ``leds`` (:class:`vlcsim.positioning.locate.MapLed`):
    one dome per LED at its position, a square wave at its frequency; every luminaire value a
    ``<default>`` (``params`` override them: :func:`fit_luminaires`' ``params``)."""
    from xml.sax.saxutils import escape, quoteattr

    values = dict(SCENE_DEFAULTS)
    for n, led in enumerate(leds):
        i = _safe_id(led.led_id)
        values[f"led_{i}_radius_m"] = f"{radius_m:g}"
        values[f"led_{i}_intensity_cd"] = f"{intensity_cd:g}"
        values[f"led_{i}_jitter_seed"] = str(n + 1)  # each driver its own jitter table
        values[f"led_{i}_phase_rad"] = f"{1.3 * n % (2 * np.pi):.2f}"  # arbitrary, distinct phases
        values[f"led_{i}_frequency_error"] = "0"  # the tag oscillator's offset (fit_frequency_offsets)
    for k, v in (params or {}).items():
        if k not in values:
            raise ParameterError("scene parameter", k, "one of " + ", ".join(sorted(values)))
        values[k] = str(v)
    head = ["width", "160"], ["height", "120"], ["spp", "4"], ["fx", "160"], ["fy", "160"], \
        ["cx", "79.5"], ["cy", "59.5"], ["max_depth", "1"]
    lines = ['<?xml version="1.0" encoding="utf-8"?>',
             f"<!-- A twin written by vlcsim fit-twin (vlcsim.twin): dome LEDs at the map's "
             f"positions. {escape(note).replace('--', '- -')} -->", '<scene version="3.0.0">']
    lines += [f'    <default name="{k}" value={quoteattr(v)}/>' for k, v in head]
    lines += [f'    <default name="{k}" value={quoteattr(v)}/>' for k, v in values.items()]
    lines += ['    <integrator type="path">', '        <integer name="max_depth" value="$max_depth"/>',
              "    </integrator>", '    <sensor type="vlc_rolling_shutter">',
              *(f'        <float name="{k}" value="${k}"/>' for k in ("fx", "fy", "cx", "cy")),
              '        <sampler type="independent">',
              '            <integer name="sample_count" value="$spp"/>', "        </sampler>",
              '        <film type="hdrfilm">', '            <integer name="width" value="$width"/>',
              '            <integer name="height" value="$height"/>', '            <rfilter type="box"/>',
              '            <string name="pixel_format" value="rgb"/>',
              '            <string name="component_format" value="float32"/>', "        </film>",
              "    </sensor>"]
    for led in leds:
        i = _safe_id(led.led_id)
        x, y, z = (float(c) for c in led.position_m)
        lines += [f'    <shape type="disk" id="led_{i}">', '        <transform name="to_world">',
                  f'            <scale value="$led_{i}_radius_m"/>',
                  f'            <lookat origin="{x:.6f}, {y:.6f}, {z:.6f}" target="$cam_x, $cam_y, '
                  '$cam_z" up="1, 0, 0"/>', "        </transform>", '        <emitter type="area">',
                  '            <texture type="vlc_led" name="radiance">',
                  f'                <string name="led_id" value="{i}"/>',
                  f'                <float name="intensity_cd" value="$led_{i}_intensity_cd"/>',
                  '                <rgb name="colour" value="1, 1, 1"/>',
                  '                <string name="luminaire_shape" value="sphere"/>',
                  '                <string name="beam" value="cosn"/>',
                  '                <float name="beam_n" value="$led_beam_n"/>',
                  '                <float name="edge" value="$led_edge"/>',
                  '                <string name="skirt" value="$led_skirt"/>',
                  '                <float name="skirt_level" value="$led_skirt_level"/>',
                  '                <float name="skirt_length" value="$led_skirt_length"/>',
                  '                <string name="waveform" value="square"/>',
                  f'                <float name="frequency_hz" value="{float(led.frequency_hz):.9g}"/>',
                  f'                <float name="frequency_error" value="$led_{i}_frequency_error"/>',
                  '                <float name="jitter_s" value="$led_jitter_s"/>',
                  '                <float name="rise_tau_s" value="$led_tau_s"/>',
                  '                <float name="fall_tau_s" value="$led_tau_s"/>',
                  '                <float name="slow_fraction" value="$led_slow_fraction"/>',
                  f'                <integer name="jitter_seed" value="$led_{i}_jitter_seed"/>',
                  '                <float name="duty" value="$led_duty"/>',
                  f'                <float name="phase_rad" value="$led_{i}_phase_rad"/>',
                  "            </texture>", "        </emitter>", "    </shape>"]
    lines.append("</scene>")
    return "\n".join(lines) + "\n"


def write_scene(path, leds, params: dict | None = None, **kwargs) -> Path:
    """Write :func:`scene_xml` to ``path`` atomically (:func:`vlcsim.io.atomic_path`)."""
    from vlcsim.io import atomic_path

    text = scene_xml(leds, params, **kwargs)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


# --- scoring and the whole run ------------------------------------------------------------------


def score_photo(posed: PosedPhoto, scene, native: CameraPreset, candidates: dict, *, params=None,
                spp: int = 4, seed: int = 1, exposure_s: float, iso: float, draws: int = 1,
                jitter_seeds: dict | None = None, progress=None) -> dict:
    """``{led_id: {"window", "render_s", metric: {real, sim, pass}}}`` of a posed photo against
    the twin ``scene`` (see the module docstring, step 4). ``native``: the camera at its full
    sensor (``posed.camera`` is it at the photo's pixels); the twin renders natively and is
    area-resized to the photo's window where the photo is resized. ``draws`` > 1: the median
    over driver-jitter draws (each LED's ``jitter_seeds[id]`` + 1000·k, render seed ``seed + k``)."""
    import cv2

    camera = posed.camera
    rows = {}
    for det in sorted(posed.detections, key=lambda d: d.frequency_hz):
        win = window(det, camera)
        x0, y0, w, h = win
        crop = camera.cropped(w, h, x0=x0, y0=y0)
        native_win = to_native(win, camera, native)
        sim_blobs, seconds = [], 0.0
        for k in range(draws):
            extra = {f"led_{i}_jitter_seed": str(int(s) + 1000 * k) for i, s in (jitter_seeds or {}).items()}
            sim_rgb, _, t = render_window(scene, {**(params or {}), **extra}, posed.pose, native,
                                          native_win, spp=spp, seed=seed + k, exposure_s=exposure_s,
                                          iso=iso)
            if sim_rgb.shape[:2] != (h, w):
                sim_rgb = cv2.resize(sim_rgb, (w, h), interpolation=cv2.INTER_AREA)
            sim_blobs.append(measure_led(sim_rgb, crop, det.led_id, candidates))
            seconds += t
        real_blob = measure_led(posed.image[y0:y0 + h, x0:x0 + w], crop, det.led_id, candidates)
        rows[det.led_id] = {"window": list(win), "render_s": seconds, **led_table(real_blob, sim_blobs)}
        if progress:
            progress(f"{posed.name}: LED {det.led_id}, window {w}×{h} at ({x0}, {y0}), {seconds:.1f} s")
    return rows


def luminaire_params(leds: dict, *, edge: float, skirt_length: float, beam_n: float) -> dict:
    """The scene's ``<default>`` values (strings) of fitted luminaires ``{id: {radius_m,
    intensity_cd}}``, one profile and beam."""
    params = {"led_skirt": "exponential", "led_edge": f"{edge:.4f}", "led_skirt_level": "1",
              "led_skirt_length": f"{skirt_length:.4f}", "led_beam_n": f"{beam_n:.3f}"}
    for led, v in leds.items():
        params[f"led_{led}_radius_m"] = f"{v['radius_m']:.5f}"
        params[f"led_{led}_intensity_cd"] = f"{v['intensity_cd']:.4g}"
    return params


def _declare_frequency_errors(text: str, names) -> str:
    """A scene's XML text with each ``led_<id>_frequency_error`` of ``names`` that it does not
    declare added: a ``<default>`` (0) after its last one and a ``frequency_error`` float in
    LED ``<id>``'s ``vlc_led`` texture (after its ``frequency_hz``)."""
    import re

    for name in names:
        if re.search(rf'<default\s+name="{re.escape(name)}"', text):
            continue
        led = name[len("led_"):-len("_frequency_error")]
        tag = re.search(rf'<string\s+name="led_id"\s+value="{re.escape(led)}"\s*/>', text)
        freq = tag and re.compile(r'\n([ \t]*)<float\s+name="frequency_hz"[^>]*/>').search(text, tag.end())
        if not freq or re.search(r'name="frequency_error"', text[tag.end():freq.start()]):
            raise ParameterError("scene", f"LED {led}", "a vlc_led texture with led_id and "
                                 "frequency_hz (where the fitted frequency error goes)")
        text = (text[:freq.end()] + f'\n{freq.group(1)}<float name="frequency_error" value="${name}"/>'
                + text[freq.end():])
        last = list(re.finditer(r'\n([ \t]*)<default\s[^>]*/>', text))[-1]
        text = (text[:last.end()] + f'\n{last.group(1)}<default name="{name}" value="0"/>'
                + text[last.end():])
    return text


def write_twin(path, base, leds, params: dict) -> Path:
    """Write the twin to ``path`` atomically: ``base`` (a bundled scene or an XML file declaring
    the luminaire parameters) with its ``<default>`` values replaced by ``params``, or, with
    ``base=None``, a new scene of the map's ``leds`` (:func:`scene_xml`). A fitted
    ``led_<id>_frequency_error`` that ``base`` does not declare is added to it
    (:func:`_declare_frequency_errors`)."""
    import re
    import tempfile

    from vlcsim.io import atomic_path
    from vlcsim.scene import read_scene_xml, scene_path

    if base is None:
        return write_scene(path, leds, params)
    text = scene_path(base).read_text(encoding="utf-8")
    text = _declare_frequency_errors(text, [k for k in params if k.endswith("_frequency_error")])
    for k, v in params.items():
        text = re.sub(rf'(<default\s+name="{re.escape(k)}"\s+value=")[^"]*(")', rf"\g<1>{v}\g<2>", text)
    with tempfile.TemporaryDirectory() as tmp:  # every parameter declared
        check = Path(tmp) / "twin.xml"
        check.write_text(text, encoding="utf-8")
        read_scene_xml(check, params=params)
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def twin_views(posed: PosedPhoto, scene, native: CameraPreset, leds, photo_views, *, params=None,
               spp: int, seed: int, exposure_s: float, iso: float) -> list[BandView]:
    """The :class:`BandView` s of the twin ``scene`` rendered at a posed photo's pose (each
    detected LED's native-timing window, area-resized to the photo's pixels where it is
    resized), taken with the photo's detections (centroid, box, frequency) and its lens fall-off
    (``photo_views``): what the fit sees of the twin through the same pipeline."""
    import cv2

    camera = posed.camera
    fall = {v.led_id: v.falloff for v in photo_views if v.photo == posed.name}
    out = []
    for det in posed.detections:
        if det.led_id not in fall:
            continue
        x0, y0, w, h = window(det, camera)
        rgb, _, _ = render_window(scene, params or {}, posed.pose, native,
                                  to_native((x0, y0, w, h), camera, native), spp=spp, seed=seed,
                                  exposure_s=exposure_s, iso=iso)
        if rgb.shape[:2] != (h, w):
            rgb = cv2.resize(rgb, (w, h), interpolation=cv2.INTER_AREA)
        cx, cy = det.centroid_px
        bx0, by0, bx1, by1 = det.bbox_px
        local = replace(det, centroid_px=(cx - x0, cy - y0), bbox_px=(bx0 - x0, by0 - y0, bx1 - x0, by1 - y0))
        part = PosedPhoto(posed.name, rgb, camera.cropped(w, h, x0=x0, y0=y0), posed.how, posed.pose,
                          (local,))
        out += [replace(v, falloff=fall[det.led_id]) for v in band_views(part, leds)]
    return out


def _corrected(fit: dict, seen: dict, photos: dict) -> dict:
    """One bias-correction step: each parameter of the current twin (``fit``) moved by the
    difference between the fit to the photos (``photos``) and the same fit to the twin's renders
    (``seen``), so that the twin's renders fit as the photos do: additive in edge, skirt and
    beam exponent, multiplicative in radius and intensity."""
    leds = {led: {"radius_m": v["radius_m"] * photos["leds"][led]["radius_m"] / seen["leds"][led]["radius_m"],
                  "intensity_cd": v["intensity_cd"] * photos["leds"][led]["intensity_cd"]
                  / seen["leds"][led]["intensity_cd"], "seen": v["seen"]}
            for led, v in fit["leds"].items()}
    edge = float(np.clip(fit["edge"] + photos["edge"] - seen["edge"], 0.005, 1.0))
    length = float(np.clip(fit["skirt_length"] + photos["skirt_length"] - seen["skirt_length"], 0.01, 3.0))
    beam = float(np.clip(fit["beam_n"] + photos["beam_n"] - seen["beam_n"], MIN_BEAM_N, MAX_BEAM_N))
    kept = {k: v for k, v in fit["params"].items() if k.endswith("_frequency_error")}
    return {**fit, "leds": leds, "edge": edge, "skirt_length": length, "beam_n": beam,
            "params": {**luminaire_params(leds, edge=edge, skirt_length=length, beam_n=beam), **kept}}


def fit_twin(paths, *, leds, camera: CameraPreset, exposure_s: float | None = None, iso: float = 100.0,
             shared_radius: bool = True, base=None, refine: int = 2, spp: int = 4, seed: int = 1,
             disc_cut: bool = True, frequency_offsets: bool = True, work_dir=None,
             say=None) -> dict:
    """Pose every photo of ``paths`` (a :class:`PosedPhoto` is taken as posed; a photo that
    cannot be posed is skipped with its reason, in one line through ``say``), fit the
    luminaires on all posed photos' views (:func:`fit_luminaires`), then ``refine``
    bias-correction steps (:func:`_corrected`): the twin written with the fit is rendered at
    every photo's pose (:func:`twin_views`) and fitted the same way, and each parameter is moved
    by what the pipeline (pixels, demosaicing, JPEG, the band sampling) shifted it by.
    ``base``: the scene the luminaire values go into (:func:`write_twin`; ``None``: a new scene
    of the map); ``exposure_s``: the exposure asked of the camera (default its own);
    ``work_dir``: where the intermediate twins are written. ``frequency_offsets``: each seen
    tag's oscillator offset fitted from the photos' measured frequencies
    (:func:`fit_frequency_offsets`) goes into the scene as ``led_<id>_frequency_error`` where
    it exceeds :data:`OFFSET_SIGMAS` σ (else the tag stays at its channel).

    Returns ``{"posed", "skipped" {name: reason}, "fit" (params, leds, edge, skirt_length,
    beam_n, rms_codes…), "first_fit", "frequency" (:func:`fit_frequency_offsets`),
    "candidates", "exposure_s", "views"}``;
    :class:`ParameterError` when no photo could be posed."""
    import tempfile

    from vlcsim.errors import check_int

    refine = check_int("refine", refine, 0, 5)
    candidates = {led.led_id: float(led.frequency_hz) for led in leds}
    exposure = camera.exposure_s if exposure_s is None else exposure_s
    posed, skipped = [], {}
    for path in paths:
        if isinstance(path, PosedPhoto):  # posed already (cross-validation folds)
            posed.append(path)
            continue
        path = Path(path)
        try:
            p = pose_photo(path, camera, leds, candidates)
        except ParameterError as err:
            skipped[path.name] = str(err)
            if say:
                say(f"{path.name}: skipped: {err}")
            continue
        posed.append(p)
        if say:
            say(f"{p.name}: {p.how}; camera at {np.round(p.pose[:3, 3], 3).tolist()} m, "
                f"LEDs {', '.join(sorted(d.led_id for d in p.detections))}")
    if not posed:
        raise ParameterError("photos", [str(getattr(p, "name", p)) for p in paths],
                             "at least one photo showing three "
                             "or more of the map's LEDs")
    views = [v for p in posed for v in band_views(p, leds)]
    cams = {p.camera for p in posed}
    map_camera = next(iter(cams)) if len(cams) == 1 else camera
    cmap = {led: code_map(map_camera, exposure_s=exposure, iso=iso, frequency_hz=f)
            for led, f in candidates.items() if any(v.led_id == led for v in views)}
    all_ids = list(candidates)
    frequency = fit_frequency_offsets(posed, candidates) if frequency_offsets else {}
    # an offset the photos cannot tell from zero (within OFFSET_SIGMAS σ) stays zero
    offsets = {f"led_{led}_frequency_error": f"{v['frequency_error']:.6f}" for led, v in frequency.items()
               if abs(v["frequency_error"]) > OFFSET_SIGMAS * v["sigma"]}
    if say:
        for led, v in sorted(frequency.items()):
            say(f"LED {led}: oscillator offset {1e2 * v['frequency_error']:+.3f} ± "
                f"{1e2 * v['sigma']:.3f} % ({v['views']} views, "
                + ", ".join(f"{f:.1f}" for f in v["measured_hz"]) + " Hz)")
    fit = first = fit_luminaires(views, cmap, shared_radius=shared_radius, all_ids=all_ids,
                                 disc_cut=disc_cut)
    fit = first = {**fit, "params": {**fit["params"], **offsets}}
    with tempfile.TemporaryDirectory(dir=work_dir) as tmp:
        for step in range(refine):
            scene = write_twin(Path(tmp) / f"twin_{step}.xml", base, leds, fit["params"])
            seen_views = [v for p in posed for v in twin_views(p, scene, camera, leds, views, spp=spp,
                                                               seed=seed + step, exposure_s=exposure,
                                                               iso=iso)]
            seen = fit_luminaires(seen_views, cmap, shared_radius=shared_radius, all_ids=all_ids,
                                  disc_cut=disc_cut)
            fit = _corrected(fit, seen, first)
            if say:
                say(f"refinement {step + 1}: the fit to the twin's own renders was "
                    + ", ".join(f"{k} {seen[k]:.4g} (photos {first[k]:.4g})"
                                for k in ("edge", "skirt_length", "beam_n")))
    return {"posed": posed, "skipped": skipped, "fit": fit, "first_fit": first,
            "frequency": frequency, "candidates": candidates, "exposure_s": exposure, "views": len(views)}


def score_twin(posed_photos, scene, camera: CameraPreset, candidates: dict, *, params=None,
               spp: int = 4, seed: int = 1, exposure_s: float, iso: float, draws: int = 1,
               jitter_seeds: dict | None = None, progress=None) -> dict:
    """``{"photos": {name: {led_id: table}}, "criteria_met", "criteria_total", "per_led"}`` of a
    twin against posed photos (:func:`score_photo`); ``per_led`` lists ``{photo, led_id, met,
    total, missed}``."""
    photos, per_led = {}, []
    for p in posed_photos:
        rows = score_photo(p, scene, camera, candidates, params=params, spp=spp, seed=seed,
                           exposure_s=exposure_s, iso=iso, draws=draws, jitter_seeds=jitter_seeds,
                           progress=progress)
        photos[p.name] = rows
        for led_id, t in rows.items():
            met, total = criteria_count({led_id: t})
            per_led.append({"photo": p.name, "led_id": led_id, "met": met, "total": total,
                            "missed": [m for m, *_ in CRITERIA if not t[m]["pass"]]})
    met = sum(e["met"] for e in per_led)
    total = sum(e["total"] for e in per_led)
    return {"photos": photos, "criteria_met": met, "criteria_total": total, "per_led": per_led}


def fit_and_score(train, test, *, leds, camera: CameraPreset, base=None, exposure_s: float | None = None,
                  iso: float = 100.0, refine: int = 2, spp: int = 4, draws: int = 1, seed: int = 1,
                  shared_radius: bool = True, disc_cut: bool = True, frequency_offsets: bool = True,
                  work_dir=None, say=None) -> dict:
    """Fit on the photos ``train`` (:func:`fit_twin`), score the twin on ``test``
    (:func:`score_twin`, the median of ``draws`` driver-jitter draws where the scene has
    ``led_<id>_jitter_seed``): ``{"fit", "train", "test", "criteria_met", "criteria_total",
    "per_led"}``."""
    import tempfile

    from vlcsim.scene import list_leds

    res = fit_twin(train, leds=leds, camera=camera, exposure_s=exposure_s, iso=iso, base=base,
                   refine=refine, spp=spp, seed=seed, shared_radius=shared_radius, disc_cut=disc_cut,
                   frequency_offsets=frequency_offsets, work_dir=work_dir, say=say)
    with tempfile.TemporaryDirectory(dir=work_dir) as tmp:
        scene = write_twin(Path(tmp) / "twin.xml", base, leds, res["fit"]["params"])
        seeds = {info.led_id: info.waveform.jitter_seed for info in list_leds(scene)}
        score = score_twin(test, scene, camera, res["candidates"], spp=spp, seed=seed,
                           exposure_s=res["exposure_s"], iso=iso, draws=draws,
                           jitter_seeds=seeds if draws > 1 else None)
    return {"fit": {k: v for k, v in res["fit"].items() if k != "beam_log_residuals"},
            "frequency": res["frequency"],
            "train": [p.name for p in res["posed"]], "test": [p.name for p in test],
            "criteria_met": score["criteria_met"], "criteria_total": score["criteria_total"],
            "per_led": score["per_led"]}


def cross_validation(posed: list, **options) -> dict:
    """In sample (fitted on every posed photo, scored on every one) and leave-one-photo-out (fitted
    on the others, scored on it; every fold's criteria summed): ``{"in_sample", "folds",
    "criteria_met", "criteria_total"}``; ``options`` as :func:`fit_and_score`'s."""
    in_sample = fit_and_score(posed, posed, **options)
    folds = [fit_and_score([p for p in posed if p is not held], [held], **options) for held in posed]
    return {"in_sample": in_sample, "folds": folds,
            "criteria_met": sum(f["criteria_met"] for f in folds),
            "criteria_total": sum(f["criteria_total"] for f in folds)}
