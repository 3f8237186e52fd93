"""Datasets from populations (format ``vlcsim-population`` v1): rooms × views × images, labelled.

``write_population(config, out)`` draws every room (:func:`~vlcsim.population.rooms.draw_room`),
and per view loads its scene (``mi.load_dict``), renders its basis once (each modulated emitter
alone, then the ambient light) and composes its images (exposure or auto-exposure, ISO, frame
start, per-tag phases and edge-jitter draws), which go through the sensor and the phone's ISP to a
JPEG (or the sensor's PNG)::

    DIR/manifest.json        format, version, config, provenance, rooms, images, splits, cost
    DIR/rooms/room0000.json  the room's record and its views (the draw: everything is rebuilt from it)
    DIR/images/000000.jpg    the phone's image (.png for the sensor's image); portrait images rotated
    DIR/masks/000000.png     uint8 label map: 0 background, i + 1 where emitter i's core is seen
    DIR/labels/000000.json   per-image labels (docs/population.md)
    DIR/coco.json            COCO export (vlcsim.population.coco)
    DIR/card.md, card.png    the dataset card with the drawn distributions

Splits are by room (no room in two splits). Every label carries the strata the scorer
(:mod:`vlcsim.score`) bins by: distance, rows and pixels of the LED's image, band periods across
it, the SNR the sampled tone model predicts, the incidence angle, camera, JPEG quality and the
foreign lights in view; and the foreign objects in view (foreign lights, openings, textured
surfaces: ``foreign_count``, ``foreign_objects``), by the geometry of the room's record.
"""

from __future__ import annotations

import dataclasses
import functools
import gc
import hashlib
import json
import math
import time
from pathlib import Path, PurePosixPath

import numpy as np

from vlcsim.folders import (
    OutputFolder,
    Record,
    config_key,
    inside,
    package_version,
    scan,
    unexpected_files,
)
from vlcsim.folders import provenance as folder_provenance
from vlcsim.io import atomic_path
from vlcsim.population.config import PopulationConfig
from vlcsim.population.rooms import Room, View, draw_room, draw_views, load_room

FORMAT = "vlcsim-population"
VERSION = 1
#: A pixel shows an emitter where its basis image reaches this fraction of the radiance
#: its core sends towards the camera (the 10% extent of the twin's D10; reflections stay below).
MASK_FRACTION = 0.1
#: Auto-exposure: the brightest 0.1% of pixels at this fraction of the full well.
AUTO_EXPOSURE_FILL = 0.8
#: Poses per row's exposure of a moving view (motion blur in one pass, render(pose_samples=…)).
MOTION_POSE_SAMPLES = 4
#: Floor of the predicted SNR (dB): a profile without a tone (saturated, or a whole number of
#: periods in the exposure) reads this, not −∞.
MIN_PREDICTED_SNR_DB = -40.0
GAMMA = 2.2   # the encoding of the predicted SNR's profile (the sensor's default output)
#: Rec. 601 luma weights (R, G, B): the detector's gray (vlcsim.detect.background.to_gray)
LUMA = (0.299, 0.587, 0.114)


def _write_json(path: Path, obj) -> None:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, sort_keys=True) + "\n")


def _sha256(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _waveforms(scene, image) -> dict:
    """The image's waveforms: each emitter's declared one with its drawn phase and jitter seed."""
    from vlcsim.waveforms import Waveform, waveform_from_dict

    out = {}
    for led in scene.leds:
        w: Waveform = led.waveform
        spec = w.to_dict()
        if "phase_rad" in spec:
            spec["phase_rad"] = image.phases_rad[led.led_id]
        if "jitter_s" in spec and led.led_id in image.jitter_seeds:
            spec["jitter_seed"] = image.jitter_seeds[led.led_id]
        out[led.led_id] = waveform_from_dict(spec)
    return out


def direct_radiance(led, camera_position_m, declared: float | None = None
                    ) -> tuple[float, float, float]:
    """``(radiance, incidence_deg, distance_m)``: the mean-channel radiance (W·sr⁻¹·m⁻²) the
    emitter's core sends towards the camera (``declared``: the radiance of an emitter without
    photometry), the angle between its beam axis and the camera, and the distance."""
    from vlcsim import luminaire as lum

    towards = np.asarray(camera_position_m, np.float64) - led.centre_m
    distance = float(np.linalg.norm(towards))
    axis = np.asarray(led.luminaire.beam_axis if led.luminaire.shape == "sphere" else led.normal)
    cos = float(np.dot(towards / distance, axis))
    table = led.luminaire.beam.factor_table(flat=led.luminaire.shape != "sphere")
    level = led.core_radiance if led.core_radiance is not None else float(declared or 1.0)
    return (level * float(lum.beam_factor(cos, table)), math.degrees(math.acos(np.clip(cos, -1, 1))),
            distance)


def auto_exposure(radiance_mean: np.ndarray, camera, *, iso: float, low_s: float, high_s: float,
                  isp=None) -> float:
    """Exposure (s) that puts the brightest 0.1% of pixels of the mean-level radiance at
    :data:`AUTO_EXPOSURE_FILL` of the output's range, within ``[low_s, high_s]`` (a phone's
    highlight-priority metering, as VLC apps lock it): of the full well at ``iso`` for the
    sensor's own output, of the ISP's range (``isp``: the full well over its exposure gain) for
    a JPEG, since a phone meters the picture it develops."""
    from vlcsim.sensor.radiometry import photons_per_radiance

    per_s = photons_per_radiance(camera, 1.0) * np.asarray(camera.quantum_efficiency)
    electrons = np.asarray(radiance_mean, np.float64) @ per_s / 3   # mean-channel e⁻/s per pixel
    bright = float(np.percentile(electrons, 99.9))
    if not bright > 0:
        return high_s
    gain = 1.0 if isp is None else isp.exposure_gain
    return float(np.clip(AUTO_EXPOSURE_FILL * camera.saturation_capacity_e(iso) / (gain * bright),
                         low_s, high_s))


def predicted_snr_db(led, basis, waveforms: dict, mask: np.ndarray, *, camera, timing,
                     iso: float, isp=None) -> float | None:
    """The SNR (dB, Eq. 3.6) the sampled tone model predicts for a tag's row profile over its
    mask: each mask pixel's electrons per channel ``ā + b̄·M(r)`` (b̄ the tag's basis image, ā
    the other lights at their mean level; M(r) the tag's exact window means, binned over the
    rows' sub-rows: the sampled tone, every harmonic and alias included), clipped at the full
    well and encoded as the frame was (:func:`output_transfer`: the sensor's γ 2.2 for a PNG;
    the ISP's white balance, colour matrix, exposure gain, black offset and tone curve for a
    JPEG, ``isp``), 8 bits, the detector's gray (Rec. 601 luma), averaged over the mask's pixels
    of each row; cubic detrend and Hann window, as the detector. The noise is the shot, read,
    dark, ADC-step, row and 8-bit noise of those row means (through the encoding's slope, per
    channel) plus the noise-free profile's own spectral floor (its edges, harmonics and
    clipping, by the detector's median estimate). No PRNU/DSNU, JPEG quantization or optics.
    At least :data:`MIN_PREDICTED_SNR_DB`; ``None`` below 4 rows."""
    from vlcsim.detect.background import detrend
    from vlcsim.detect.spectrum import get_window, goertzel, noise_power
    from vlcsim.render.binning import binned_means, sub_rows
    from vlcsim.sensor.radiometry import photons_per_radiance

    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size < 4:
        return None
    r0, r1 = rows[0], rows[-1] + 1
    sub = mask[r0:r1]
    count = np.maximum(sub.sum(axis=1), 1)
    per_rad = photons_per_radiance(camera, timing.exposure_s) * np.asarray(camera.quantum_efficiency)

    def electrons(img):   # electrons per pixel and channel of the blob's rows (R, W, 3)
        return np.asarray(img[r0:r1], np.float64) * per_rad

    b = electrons(basis.leds[led.led_id])
    a = electrons(basis.ambient)
    for k, img in basis.leds.items():
        if k != led.led_id:
            a = a + waveforms[k].average * electrons(img)
    # the blob's rows only: a timing whose row 0 is row r0 (same τ_row, exposure, sub-rows)
    rows_timing = dataclasses.replace(timing, rows=int(r1 - r0),
                                      t0_s=timing.t0_s + r0 * timing.row_time_s)
    tone = waveforms[led.led_id]
    m = binned_means(tone, rows_timing, sub_rows(camera))
    full = camera.saturation_capacity_e(iso)
    electrons_ij = np.clip(a + b * m[:, None, None], 0.0, full)
    adc_e = (camera.white_level_dn - camera.black_level_dn) / camera.gain_dn_per_e(iso)
    encode = output_transfer(isp)
    luma = np.asarray(LUMA, np.float64)

    def relative(e):   # the ADC's relative linear output, clipped at the full well
        return np.clip(e, 0.0, full) / adc_e

    def spread(e, sigma):   # each output channel's σ (code fraction) for a σ (e⁻) per channel
        return np.abs(encode(relative(e + sigma)) - encode(relative(e - sigma))) / 2

    v_ij = encode(relative(electrons_ij)) @ luma            # the detector's gray, in [0, 1]
    step_e = 1 / camera.gain_dn_per_e(iso)                   # one ADC step (e⁻)
    var_e = quantized_variance(electrons_ij + camera.read_noise_e ** 2
                               + camera.dark_current_e_per_s * timing.exposure_s, step_e)
    code = 1 / 255
    # each input channel's noise through the encoding (channels are independent in the raw)
    var_out = np.zeros_like(electrons_ij)
    for c in range(3):
        sigma = np.zeros_like(electrons_ij)
        sigma[..., c] = np.sqrt(var_e[..., c])
        var_out += spread(electrons_ij, sigma) ** 2
    var_v = quantized_variance(var_out, code)                # each 8-bit output channel
    var_gray = quantized_variance(var_v @ luma ** 2, code)   # the gray, rounded again
    signal = np.where(sub, v_ij, 0).sum(axis=1) / count
    row_spread = spread(electrons_ij, np.full_like(electrons_ij, camera.row_noise_e)) @ luma
    row_sigma = np.where(sub, row_spread, 0).sum(axis=1) / count
    noise_var = np.where(sub, var_gray, 0).sum(axis=1) / count ** 2 + row_sigma ** 2
    x = detrend(signal, degree=min(3, signal.size - 2))
    w = get_window("hann", x.size)
    windowed = (x - x.mean()) * w
    nu = tone.frequency_hz * timing.row_time_s
    power = float(np.abs(goertzel(windowed, [nu]))[0] ** 2)
    # the noise-free profile's own floor (blob edges, harmonics, saturation) plus its noise
    floor = noise_power(windowed, window="hann", exclude_cycles=[nu]) if x.size >= 8 else 0.0
    noise = float(np.mean(noise_var) * np.sum(w ** 2)) + floor
    # (a toe's zero slope at black can leave a dark blob without noise, and without a tone)
    return max(float(10 * np.log10(max(power, 1e-300) / max(noise, 1e-300))), MIN_PREDICTED_SNR_DB)


def output_transfer(isp=None):
    """The frame's encoding of relative linear raw values (…, 3) in [0, 1] → output values
    (…, 3) in [0, 1] before 8-bit rounding: the sensor's ``"gamma"`` output ``x^(1/γ)``
    (γ = :data:`GAMMA`, a PNG) without ``isp``; with an :class:`vlcsim.isp.IspSettings` its
    :func:`vlcsim.isp.develop` chain (:meth:`~vlcsim.isp.IspSettings.colour`, then the tone
    curve), without its demosaic, denoiser, sharpening and dither."""
    if isp is None:
        return lambda x: np.clip(x, 0.0, 1.0) ** (1 / GAMMA)
    return lambda x: isp.tone(isp.colour(np.asarray(x, np.float64)))


def quantized_variance(variance, step: float):
    """Variance after rounding to ``step`` a value with Gaussian noise of ``variance``, averaged
    over where the value falls between steps: ``σ² + step²/12`` for noise wider than a step
    (dithered), ``σ² + 0.4·step·σ`` for narrower noise (an undithered quantizer flips only
    within ~σ of a threshold: ``step·σ·√(2/π)/2`` on average); the smaller of the two."""
    variance = np.asarray(variance, np.float64)
    sigma = np.sqrt(variance)
    return variance + np.minimum(step ** 2 / 12, 0.4 * step * sigma)


#: Parts of a mask smaller than this fraction of its largest connected part are dropped: the
#: Monte Carlo outliers of light reflected towards the camera (a split LED's parts stay).
MASK_PART_FRACTION = 0.25


def _main_parts(mask: np.ndarray) -> np.ndarray:
    """``mask`` without its parts (8-connected) smaller than :data:`MASK_PART_FRACTION` of the
    largest one."""
    import cv2

    if not mask.any():
        return mask
    count, parts, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if count <= 2:
        return mask
    areas = stats[1:, cv2.CC_STAT_AREA]
    keep = np.flatnonzero(areas >= MASK_PART_FRACTION * areas.max()) + 1
    return np.isin(parts, keep)


#: An LED whose mask covers less than this fraction of its projected core is partly hidden
#: (an occluder, the frame): its target position is its visible part's centroid.
HIDDEN_FRACTION = 0.8


def _footprint_px(led, emitter, pose: np.ndarray, camera) -> int:
    """Pixels of the LED's core outline projected by the pinhole camera (no occlusion, clipped
    to the frame); 0 without an outline. A glowing luminaire's shape is its core grown by
    1/edge (:func:`vlcsim.population.rooms.emitter_shape`)."""
    import cv2

    from vlcsim.population.rooms import _style
    from vlcsim.positioning.geometry import project_points

    if led.outline_m is None:
        return 0
    outline = led.outline_m
    if emitter.role != "foreign":
        style = _style(emitter)
        if style["skirt_level"] > 0:
            outline = led.centre_m + style["edge"] * (outline - led.centre_m)
    uv, depth = project_points(outline, pose, camera, lens=False)
    if np.any(depth <= 0):
        return 0
    canvas = np.zeros((camera.height, camera.width), np.uint8)
    cv2.fillPoly(canvas, [np.round(uv * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
    return int(canvas.sum())


def _rotate_point(xy, height: int):
    """A sensor-frame point in the portrait image (rotated 90° clockwise)."""
    return None if xy is None else [float(height - 1 - xy[1]), float(xy[0])]


def _label_leds(scene, room: Room, view: View, basis, waveforms, *, camera, timing, iso, portrait,
                isp=None):
    """Per-emitter labels and the label map (sensor frame); ``isp``: the JPEG's ISP settings
    (``None``: the sensor's PNG), for the predicted SNR."""
    from vlcsim.sweep.geometry import project_leds

    pose = np.asarray(view.world_from_camera, np.float64)
    position = pose[:3, 3]
    projected = project_leds(scene.leds, pose, camera)
    roles = {e.led_id: e for e in room.emitters}
    # Where two emitters' masks meet (one in front of the other, or glows that overlap), a
    # pixel belongs to the one whose light it shows most of.
    fraction = np.zeros((camera.height, camera.width))
    label_map = np.zeros((camera.height, camera.width), np.uint8)
    direct = {}
    for n, led in enumerate(scene.leds):
        e = roles[led.led_id]
        level, incidence, distance = direct_radiance(led, position, e.radiance)
        front = projected[led.led_id][2]
        lum = basis.leds[led.led_id].mean(axis=-1)
        seen = _main_parts(lum >= MASK_FRACTION * level) if level > 0 and front else \
            np.zeros_like(lum, bool)
        share = np.where(seen, lum / level if level > 0 else 0.0, 0.0)
        owns = seen & (share > fraction)
        label_map[owns], fraction[owns] = n + 1, share[owns]
        direct[led.led_id] = (incidence, distance)
    static_map = label_map     # the basis images' pose (a moving view's mid-frame pose)
    if view.moving:
        label_map, moved = _follow_motion(scene.leds, view, label_map, projected, camera=camera,
                                          timing=timing)
    out = []
    for n, led in enumerate(scene.leds):
        e = roles[led.led_id]
        incidence, distance = direct[led.led_id]
        centre, _, front = projected[led.led_id]
        blur_px = 0.0
        if view.moving:
            centre, blur_px = moved[led.led_id]
        inside = front and -0.5 <= centre[0] < camera.width - 0.5 and -0.5 <= centre[1] < camera.height - 0.5
        seen = label_map == n + 1
        ys, xs = np.nonzero(seen)
        w = waveforms[led.led_id]
        channel = e.channel
        f = room.plan_hz.get(channel) if channel is not None else None
        rows = int(np.unique(ys).size)
        strata = {"distance_m": distance, "rows": rows, "pixels": int(xs.size),
                  "periods": rows * f * timing.row_time_s if f else None,
                  "predicted_snr_db": predicted_snr_db(led, basis, waveforms, static_map == n + 1,
                                                       camera=camera, timing=timing, iso=iso,
                                                       isp=isp)
                  if f and xs.size else None,
                  "incidence_deg": incidence, "motion_blur_px": blur_px}
        mask_centroid = [float(xs.mean()), float(ys.mean())] if xs.size else None
        footprint = _footprint_px(led, e, pose, camera) if front else 0
        visible = float(xs.size / footprint) if footprint else None
        # the projected centre; for an LED the frame cuts or something hides in part, its
        # visible part's centroid (what any detector can see)
        cut = bool(xs.size) and bool(not inside or xs.min() == 0 or ys.min() == 0
                                     or xs.max() == camera.width - 1 or ys.max() == camera.height - 1
                                     or (visible is not None and visible < HIDDEN_FRACTION))
        centroid = mask_centroid if cut else centre.tolist() if inside else None
        bbox = [int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1] if xs.size else None
        if portrait:
            h = camera.height
            centroid, mask_centroid = _rotate_point(centroid, h), _rotate_point(mask_centroid, h)
            if bbox is not None:
                bbox = [h - bbox[3], bbox[0], h - bbox[1], bbox[2]]
        out.append({"led_id": led.led_id, "role": e.role, "kind": w.kind, "type": e.type,
                    "mask_value": n + 1, "channel": channel, "frequency_hz": f,
                    "channel_hz": list(room.channel_hz[channel]) if f else None,
                    "waveform": w.to_dict(), "centre_m": led.centre_m.tolist(),
                    "centroid_px": centroid, "mask_centroid_px": mask_centroid,
                    "truncated": cut, "visible_fraction": visible, "bbox_px": bbox,
                    "area_px": int(xs.size), "visible": bool(xs.size), "strata": strata})
    return out, label_map


def _follow_motion(leds, view, label_map, projected, *, camera, timing):
    """A moving view's LEDs where the rolling shutter saw them: each LED's centre projected at
    the pose of the moment its own rows were exposed (``t = t0 + y·τ_row + τ_exp/2``, solved by
    fixed-point iteration in y), its mask moved with it (the basis is the mid-frame pose), and
    the blur length (px) of its image over the exposure. Returns the label map and
    ``{led_id: (centre_px, blur_px)}``."""
    from vlcsim.sweep.geometry import project_leds

    t_mid = timing.t0_s + timing.frame_period_s / 2
    moved, out_map = {}, np.zeros_like(label_map)

    def at(t, led):
        return project_leds([led], view.pose_at(t, t_mid), camera)[led.led_id][0]

    for n, led in enumerate(leds):
        start = projected[led.led_id][0]
        centre = start
        for _ in range(4):
            t = timing.t0_s + float(np.clip(centre[1], 0, camera.height - 1)) * timing.row_time_s \
                + timing.exposure_s / 2
            centre = at(t, led)
        blur = float(np.linalg.norm(at(t + timing.exposure_s / 2, led)
                                    - at(t - timing.exposure_s / 2, led)))
        moved[led.led_id] = (centre, blur)
        dx, dy = np.round(centre - start).astype(int)
        ys, xs = np.nonzero(label_map == n + 1)
        keep = (0 <= xs + dx) & (xs + dx < camera.width) & (0 <= ys + dy) & (ys + dy < camera.height)
        out_map[ys[keep] + dy, xs[keep] + dx] = n + 1
    return out_map, moved


def foreign_objects(room: Room, view: View, camera, *, portrait: bool) -> list[dict]:
    """The bright non-tag objects the view has in its frame
    (:func:`vlcsim.population.rooms.objects_in_view` at the view's pose, the mid-frame one of a
    moving view), their centres and boxes in the saved image's frame (turned for portrait)."""
    from vlcsim.population.rooms import objects_in_view

    out = objects_in_view(room, view.world_from_camera, camera)
    if portrait:
        h = camera.height
        for o in out:
            o["centre_px"] = _rotate_point(o["centre_px"], h)
            if o["bbox_px"] is not None:
                b = o["bbox_px"]
                o["bbox_px"] = [h - b[3], b[0], h - b[1], b[2]]
    return out


def _camera_dict(camera) -> dict:
    d = camera.to_dict()
    d.pop("isp", None)
    return d


def write_room(out: Path, config: PopulationConfig, room: Room, first_image: int,
               split: str) -> dict:
    """Render and write every image of ``room`` (ids from ``first_image``); returns its manifest
    entries and cost: seconds in all and in basis renders alone, Dr.Jit kernel launches, those
    not in the in-memory kernel cache (``kernel_cache_misses``, loaded from ``~/.drjit`` or
    compiled) and those compiled."""
    import drjit as dr

    from vlcsim.io import write_png
    from vlcsim.isp import get_isp, phone_jpeg
    from vlcsim.render import compose, render_basis
    from vlcsim.render.binning import binned_means, sub_rows
    from vlcsim.sensor import apply_sensor

    start = time.perf_counter()
    basis_s = 0.0
    # Free what earlier scenes left (a previous room's, a caller's) before this room takes its
    # registry slots: freed later, mid-room, they would shift a view's slots and cost it a
    # kernel of its own (as one view of a test's second room was, after other tests ran).
    gc.collect()
    dr.set_flag(dr.JitFlag.KernelHistory, True)
    dr.kernel_history()            # clear
    views = draw_views(config, room)
    entries, view_misses = [], []
    number = first_image
    exposures = config.camera["exposure_s"].support
    # A scene depends on its view only through domes (turned towards the camera) and an open
    # shutter (moving views): without them the room is loaded once and each view's basis is
    # rendered from its own pose.
    once = not any(e.type == "dome" for e in room.emitters) and not any(v.moving for v in views)
    scene = None
    for view in views:
        if scene is None:
            scene = load_room(room, view, spp=config.spp, max_depth=config.max_depth,
                              rectangles=config.rectangles)
        camera = scene.camera
        t = time.perf_counter()
        basis = render_basis(scene, seed=view.render_seed,
                             world_from_camera=np.asarray(view.world_from_camera, np.float64),
                             method=config.basis_method)
        basis_s += time.perf_counter() - t
        mean_level = basis.ambient.astype(np.float64)
        for led in scene.leds:
            mean_level = mean_level + led.waveform.average * basis.leds[led.led_id]
        for image in view.images:
            waveforms = _waveforms(scene, image)
            isp = (None if image.jpeg_quality is None else
                   dataclasses.replace(get_isp(image.isp), jpeg_quality=image.jpeg_quality))
            exposure = image.exposure_s if image.exposure_s is not None else auto_exposure(
                mean_level, camera, iso=image.iso, low_s=min(exposures), high_s=max(exposures),
                isp=isp)
            timing = camera.rolling_shutter(exposure_s=exposure, t0_s=image.t0_s)
            bins = sub_rows(camera)
            means = {k: binned_means(w, timing, bins) for k, w in waveforms.items()}
            if view.moving:   # one pass, each row at its own pose, blurred over its exposure
                from vlcsim.render import render

                t_mid = image.t0_s + timing.frame_period_s / 2
                radiance = render(scene, exposure_s=exposure, t0_s=image.t0_s,
                                  waveforms=waveforms, seed=image.seed % (2**31 - 1),
                                  camera_pose=functools.partial(view.pose_at, t_mid_s=t_mid),
                                  pose_samples=MOTION_POSE_SAMPLES).radiance
            else:
                radiance = compose(basis, means) if means else basis.ambient.copy()
            i = f"{number:06d}"
            number += 1
            if image.jpeg_quality is None:
                sensed = apply_sensor(radiance, camera=camera, exposure_s=exposure, iso=image.iso,
                                      seed=image.seed, engine=config.sensor_engine)
                pixels, suffix = sensed.image, "png"
            else:
                sensed = apply_sensor(radiance, camera=camera, exposure_s=exposure, iso=image.iso,
                                      seed=image.seed, output="raw", bayer=True,
                                      engine=config.sensor_engine)
                data, _ = phone_jpeg(sensed.raw_dn, settings=isp, bayer_pattern=camera.bayer_pattern,
                                     black_level_dn=sensed.black_level_dn,
                                     white_level_dn=sensed.white_level_dn)
                pixels, suffix = data, "jpg"
            leds, label_map = _label_leds(scene, room, view, basis, waveforms, camera=camera,
                                          timing=timing, iso=image.iso, portrait=view.portrait,
                                          isp=isp)
            files = {"image": f"images/{i}.{suffix}", "mask": f"masks/{i}.png"}
            if view.portrait:
                label_map = np.rot90(label_map, k=-1)
            if suffix == "png":
                write_png(out / files["image"], np.ascontiguousarray(
                    np.rot90(pixels, k=-1) if view.portrait else pixels))
            else:
                if view.portrait:
                    from vlcsim.isp import decode_jpeg, encode_jpeg

                    pixels = encode_jpeg(np.ascontiguousarray(np.rot90(decode_jpeg(pixels), k=-1)),
                                         quality=image.jpeg_quality,
                                         subsampling=isp.chroma_subsampling)
                with atomic_path(out / files["image"]) as tmp:
                    tmp.write_bytes(pixels)
            write_png(out / files["mask"], np.ascontiguousarray(label_map))
            height, width = label_map.shape
            in_view = sorted({d["kind"] for d in leds if d["role"] == "foreign" and d["visible"]})
            objects = foreign_objects(room, view, camera, portrait=view.portrait)
            labels = {
                "format": FORMAT + "-labels", "version": VERSION, "id": i, "room": room.name,
                "room_kind": room.kind, "view": view.index, "split": split, **files,
                **{k + "_sha256": _sha256(out / v) for k, v in files.items()},
                "width": width, "height": height, "camera": _camera_dict(camera),
                "camera_name": camera.name, "readout_axis": 1 if view.portrait else 0,
                "portrait": view.portrait, "world_from_camera": [list(r) for r in view.world_from_camera],
                "tilt_deg": view.tilt_deg, "moving": view.moving,
                "velocity_m_per_s": list(view.velocity_m_per_s),
                "spin_deg_per_s": list(view.spin_deg_per_s), "exposure_s": exposure,
                "auto_exposure": image.exposure_s is None, "iso": image.iso, "t0_s": image.t0_s,
                "row_time_s": timing.row_time_s, "isp": image.isp if suffix == "jpg" else None,
                "jpeg_quality": image.jpeg_quality, "seed": image.seed,
                "render_seed": view.render_seed, "spp": config.spp,
                "candidates_hz": dict(room.plan_hz), "plan_safe": room.plan_safe,
                "foreign_in_view": in_view, "aim": view.aim,
                "foreign_count": sum(o["in_view"] for o in objects), "foreign_objects": objects,
                "leds": leds}
            _write_json(out / "labels" / f"{i}.json", labels)
            entries.append({"id": i, "room": room.name, "split": split,
                            "labels": f"labels/{i}.json",
                            "labels_sha256": _sha256(out / "labels" / f"{i}.json")})
        view_misses.append(dr.kernel_history())   # (reading the history clears it)
        # Free this view's scene before the next is loaded: Dr.Jit bakes the registry slots of
        # the scene's objects into the kernels, so leftover objects would shift the next scene's
        # slots and cost it a kernel of its own.
        del basis, mean_level
        if not once:
            scene = None
            gc.collect()
    del scene
    history = [k for view in view_misses for k in view]
    jit = [k for k in history if k.get("type") == dr.KernelType.JIT]

    def new(k):   # not in this process's kernel cache: loaded from ~/.drjit or compiled
        return not k.get("cache_hit") or bool(k.get("cache_disk"))

    misses = sum(1 for k in jit if new(k))
    compiled = sum(1 for k in jit if not k.get("cache_hit"))
    dr.set_flag(dr.JitFlag.KernelHistory, False)
    per_view = [sum(1 for k in view if k.get("type") == dr.KernelType.JIT and new(k))
                for view in view_misses]
    record = {"room": room.to_dict(), "views": [v.to_dict() for v in views]}
    _write_json(out / "rooms" / f"{room.name}.json", record)
    return {"room": room.name, "images": entries, "seconds": time.perf_counter() - start,
            "basis_seconds": basis_s, "kernel_launches": len(jit), "kernel_cache_misses": misses,
            "kernels_compiled": compiled, "view_kernel_cache_misses": per_view,
            "structure": room.structure}


def _room_task(out: str, config: PopulationConfig, index: int, first: int, split: str) -> dict:
    """Worker task (local process or Dask): draw room ``index`` and write its images."""
    return write_room(Path(out), config, draw_room(config, index), first, split)


def room_splits(config: PopulationConfig) -> list[str]:
    """Each room's split (by room, from ``default_rng([seed, 2])``)."""
    from vlcsim.dataset import assign_splits

    return assign_splits(config.splits, config.rooms, np.random.default_rng([config.seed, 2]))


def write_population(config: PopulationConfig, out, *, progress: bool = False,
                     scheduler=None, local_cluster: int = 0, overwrite: bool = False) -> dict:
    """Write the population dataset to ``out``; returns the manifest.

    Rooms render in this process, or, one task per room, on a Dask cluster: ``scheduler`` (an
    address) or ``local_cluster`` (that many local worker processes, a Dask LocalCluster). Every
    draw depends on the seed and the room's index only, so the bytes do not depend on where a
    room ran. ``out`` is locked for the whole run (:class:`vlcsim.folders.OutputFolder`): a
    folder holding a file vlcsim did not write is refused (naming it), one holding a previous
    run's output unless ``overwrite``. The dataset is built under a temporary name beside ``out``
    and moved in when complete (``manifest.json`` last): an interrupted or failed run leaves
    nothing half-written, and ``overwrite`` removes exactly the previous run's recorded files,
    only then.
    """
    import os
    import shutil

    final = Path(out)
    with OutputFolder(final, FORMAT, overwrite=overwrite) as folder:
        out = final.parent / f".{final.name}.partial-{os.getpid()}"
        shutil.rmtree(out, ignore_errors=True)
        out.mkdir(parents=True)
        try:
            manifest = _write_population(config, out, progress=progress, scheduler=scheduler,
                                         local_cluster=local_cluster)
            written = scan(out)
            folder.start(Record(kind=FORMAT, key=config_key(config.raw),
                                files=frozenset(written)))
            tops = sorted({PurePosixPath(n).parts[0] for n in written} - {"manifest.json"})
            for top in [*tops, "manifest.json"]:  # the manifest last: complete once it is there
                os.rename(out / top, final / top)
            out.rmdir()
        finally:
            shutil.rmtree(out, ignore_errors=True)
    return manifest


def _write_population(config: PopulationConfig, out: Path, *, progress: bool, scheduler,
                      local_cluster: int) -> dict:
    from tqdm import tqdm

    per_room = config.views_per_room * config.images_per_view
    splits = room_splits(config)
    tasks = [(str(out), config, i, i * per_room, splits[i]) for i in range(config.rooms)]
    start = time.perf_counter()
    results = []
    bar = tqdm(total=config.rooms, unit="room", desc=config.name, disable=not progress)
    if scheduler is None and not local_cluster:
        for task in tasks:
            results.append(_room_task(*task))
            bar.update(1)
    else:
        from dask.distributed import Client, LocalCluster, as_completed

        cluster = LocalCluster(n_workers=int(local_cluster), threads_per_worker=1,
                               processes=True, dashboard_address=None) if local_cluster else None
        client = Client(cluster if cluster is not None else scheduler)
        try:
            futures = [client.submit(_room_task, *task, pure=False) for task in tasks]
            for future in as_completed(futures):
                results.append(future.result())
                bar.update(1)
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
    bar.close()
    wall = time.perf_counter() - start
    results.sort(key=lambda r: r["room"])
    images = [e for r in results for e in r["images"]]
    cost = {"seconds": wall, "images_per_s": len(images) / wall if wall > 0 else None,
            "rooms": [{k: r[k] for k in ("room", "seconds", "basis_seconds", "kernel_launches",
                                          "kernel_cache_misses", "kernels_compiled",
                                          "view_kernel_cache_misses", "structure")}
                      for r in results],
            "room_seconds_over_basis": float(np.median([r["seconds"] / r["basis_seconds"]
                                                        for r in results if r["basis_seconds"] > 0]))
            if results else None,
            "executor": "serial" if scheduler is None and not local_cluster else
            (f"LocalCluster({local_cluster})" if local_cluster else str(scheduler))}
    manifest = {"format": FORMAT, "version": VERSION, "name": config.name, "config": config.raw,
                "seed": config.seed, "provenance": _provenance(),
                "rooms": [{"room": r["room"], "record": f"rooms/{r['room']}.json"} for r in results],
                "images": images,
                "splits": {name: [e["id"] for e in images if e["split"] == name]
                           for name in config.splits},
                "cost": cost}
    from vlcsim.population.card import write_card
    from vlcsim.population.coco import write_coco

    labels = [json.loads((out / e["labels"]).read_text()) for e in images]
    write_coco(out, labels, name=config.name)
    write_card(out, manifest, labels)
    _write_json(out / "manifest.json", manifest)
    return manifest


def _provenance() -> dict:
    from vlcsim.variant import mitsuba

    return {**folder_provenance(), "mitsuba_version": package_version("mitsuba"),
            "variant": mitsuba().variant()}


def validate(path) -> list[str]:
    """Problems found in a population dataset folder (empty list: intact): the manifest, each
    label file's SHA-256, every image and mask present, unmodified and of the labelled size,
    every path inside the folder (no ``..``, no absolute path, no symlink out of it: never read)
    and no file the manifest does not list (besides ``coco.json`` and the card)."""
    from vlcsim.dataset import read_manifest, validate_entries

    out = Path(path)
    manifest, problems = read_manifest(out, FORMAT, VERSION)
    if problems:
        return problems
    entries, rooms = manifest.get("images"), manifest.get("rooms", [])
    if not isinstance(entries, list) or not isinstance(rooms, list):
        return ["manifest.json: malformed ('images' and 'rooms' must be lists)"]
    expected = {"manifest.json", "coco.json", "card.md", "card.png"}
    for n, room in enumerate(rooms):
        try:
            inside(out, room["record"], what="record")
            expected.add(PurePosixPath(room["record"]).as_posix())
        except (KeyError, TypeError, ValueError) as err:
            problems.append(f"manifest.json: room entry {n} malformed ({err})")
    problems += validate_entries(out, entries, expected, files=("image", "mask"),
                                 damaged=("images/{}.png", "images/{}.jpg", "masks/{}.png"))
    return problems + unexpected_files(out, expected)
