"""Metrics recorded per sweep point: a registry ``name → Metric`` (function, unit, description).

Each metric is a function of a point context (:class:`vlcsim.sweep.pipeline.PointContext`:
the point, its camera, timing, waveforms, composed radiance, sensor output and detections)
returning a float (NaN when undefined, e.g. the SNR of an LED the detector did not report).
Detection metrics go through the sensor and the detector; ``*_radiance`` metrics use the
noise-free composed frame; ``contrast_model`` is the sampled model (:mod:`vlcsim.sweep.tone_model`).
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vlcsim.render.binning import binned_means, sub_rows
from vlcsim.sweep.geometry import project_leds
from vlcsim.sweep.parameters import POSE_PARAMETERS
from vlcsim.sweep.tone_model import HarmonicSeries
from vlcsim.waveforms import tag_frequencies


@dataclass(frozen=True)
class Metric:
    """A recorded quantity: ``fn(ctx) -> float``, its unit and a one-line description."""

    fn: Callable
    unit: str
    description: str

    def __call__(self, ctx) -> float:
        return self.fn(ctx)


def _best(ctx, led_id):
    """The swept LED's strongest detection (any SNR), or None."""
    hits = [d for d in ctx.detections if d.led_id == led_id]
    return max(hits, key=lambda d: d.snr_db) if hits else None


def detected(ctx) -> float:
    """1 if the detector reports the swept LED at ≥ the SNR threshold, else 0."""
    d = _best(ctx, ctx.led)
    return float(d is not None and d.snr_db >= ctx.threshold_db)


def detection_rate(ctx) -> float:
    """Fraction of the modulated LEDs reported at ≥ the SNR threshold."""
    ids = list(ctx.candidates_hz)
    if not ids:
        return float("nan")
    found = {d.led_id for d in ctx.detections if d.snr_db >= ctx.threshold_db}
    return len(found & set(ids)) / len(ids)


def snr_db(ctx) -> float:
    """SNR (Eq. 3.6, dB) of the swept LED's frequency in its strongest region."""
    d = _best(ctx, ctx.led)
    return d.snr_db if d is not None else float("nan")


def _region(ctx):
    """Rows × columns slice (full-frame pixels) the contrast is measured over: the processed
    frame or window for ``roi='frame'``, else the swept LED's box projected from the scene's
    ground truth (None if it is out of view or of the window), so the contrast metrics do not
    depend on whether the noisy frame's detection found the LED."""
    if ctx.config.detect.get("roi", "blobs") == "frame":
        return (slice(None), slice(None)) if ctx.window is None else ctx.window.slices
    _, box, in_front = project_leds(ctx.setup.leds, ctx.setup.world_from_camera,
                                    ctx.camera)[ctx.led]
    if not in_front or box is None:
        return None
    x0, y0, x1, y1 = (int(round(v)) for v in box)
    if ctx.window is not None:
        w = ctx.window
        x0, y0, x1, y1 = max(x0, w.x0), max(y0, w.y0), min(x1, w.x1), min(y1, w.y1)
        if x1 <= x0 or y1 <= y0:
            return None
    return slice(y0, y1), slice(x0, x1)


def _image_region(ctx):
    """:func:`_region` in the pixels of the processed image (the window with pixels = "leds")."""
    region = _region(ctx)
    if region is None or ctx.window is None:
        return region
    (r0, c0), (rows, cols) = ctx.origin_px, region
    return slice(rows.start - r0, rows.stop - r0), slice(cols.start - c0, cols.stop - c0)


def row_profile(image, *, offset: float = 0.0) -> np.ndarray:
    """Mean of ``image − offset`` over the columns and channels of each row (float64)."""
    img = np.asarray(image)
    rows = img.reshape(img.shape[0], -1)
    n = max(rows.shape[1], 1)
    if np.issubdtype(rows.dtype, np.integer):
        # Integer DN summed exactly (int64) without a float64 copy of the frame; for an integral
        # offset this equals the float64 mean of (DN − offset) bit for bit.
        return (rows.sum(axis=1, dtype=np.int64) - n * float(offset)) / n
    rows = rows.astype(np.float64)
    return (rows - offset if offset else rows).mean(axis=1)


def tone_depth(image, *, frequency_hz: float, row_time_s: float, degree: int = 3,
               offset: float = 0.0) -> float:
    """Relative amplitude of the tone at ``frequency_hz`` in the row profile of a linear image.

    Row profile ``p(r)`` (mean of ``image − offset`` over columns and channels), divided by its
    degree-``degree`` polynomial trend (which removes the smooth illumination and lens
    fall-off); the amplitude ``2|X(ν)|/Σw`` of ``p/trend − 1`` at ``ν = f·τ_row`` with a Hann
    window (Goertzel DTFT).
    """
    from vlcsim.detect.spectrum import get_window, goertzel

    p = row_profile(image, offset=offset)
    if p.size < degree + 2 or not np.all(np.isfinite(p)) or p.mean() <= 0:
        return float("nan")
    r = np.arange(p.size, dtype=np.float64)
    trend = np.polynomial.Polynomial.fit(r, p, degree)(r)
    if np.any(trend <= 0):
        return float("nan")
    w = get_window("hann", p.size)
    x = (p / trend - 1.0) * w
    return float(2 * np.abs(goertzel(x, frequency_hz * row_time_s)) / w.sum())


def _contrast_of(ctx, image, offset: float = 0.0) -> float:
    region = _image_region(ctx)
    if region is None:
        return float("nan")
    return tone_depth(image[region], frequency_hz=ctx.candidates_hz[ctx.led],
                      row_time_s=ctx.timing.row_time_s, offset=offset)


def contrast(ctx) -> float:
    """Band contrast in the camera's raw data: tone depth of the swept LED in ``raw − black``."""
    s = ctx.sensor
    return _contrast_of(ctx, s.raw_dn, offset=s.black_level_dn)


def contrast_radiance(ctx) -> float:
    """Band contrast of the noise-free composed radiance (tone depth, no sensor)."""
    return _contrast_of(ctx, ctx.radiance)


def contrast_model(ctx) -> float:
    """Sampled model of the tone depth: :func:`tone_depth` of ``ā + b̄·M(r)``.

    ``M(r)`` is the swept LED's row sequence from its harmonic series
    (:func:`vlcsim.sweep.tone_model.sampled_row_means`: the square wave at its actual frequency
    f·(1 + frequency_error) convolved with the exposure box, sampled at the rows, so the
    harmonics that alias onto the fundamental or the mean level are counted; a jittered or
    RC-edged tag's own exact window means, the render's, so there the metric checks only the
    basis images); ``b̄`` is the swept LED's basis image and ``ā`` everything else
    (other LEDs at their mean level, ambient) averaged over the measured region. Exact for a
    region whose basis images are uniform along the rows; NaN for a waveform that is not a tag
    (``Waveform.is_tag``).
    """
    region = _region(ctx)
    w = ctx.waveforms[ctx.led]
    if region is None or not w.is_tag:
        return float("nan")
    basis = ctx.setup.basis
    b = float(np.mean(basis.leds[ctx.led][region]))
    other = float(np.mean(basis.ambient[region])) * float(ctx.point.get("ambient_scale") or 1.0)
    for k, img in basis.leds.items():
        if k != ctx.led:
            other += ctx.waveforms[k].average * float(np.mean(img[region]))
    timing = ctx.timing
    if not b > 0:
        return float("nan")
    # Tone depth is scale-free: ā/b̄ + M(r), so b̄'s last bits (they depend on how the basis
    # arrived, e.g. through Dask) cancel exactly when there is no other light. M(r) is binned
    # over the native sub-rows of a reduced-size preset, as the composed frame is.
    means = binned_means(HarmonicSeries(w), timing, sub_rows(ctx.camera))
    profile = other / b + means[region[0]]
    return tone_depth(profile[:, None], frequency_hz=w.tag_frequency_hz,
                      row_time_s=timing.row_time_s)


def saturated_fraction(ctx) -> float:
    """Fraction of raw values at the ADC white level (of the window with pixels = "leds")."""
    raw = np.asarray(ctx.sensor.raw_dn)
    return float(np.mean(raw >= ctx.sensor.white_level_dn))


def position_error_m(ctx) -> float:
    """Camera position error (m) of the chain's PnP fix from the detected LEDs.

    The strongest detection of each LED id at ≥ the threshold is matched to that LED's world
    centre and solved as :func:`vlcsim.chain.process_frame` does: PnP with gravity from the true
    pose, then re-solves with the centroids placed from each LED's projected size
    (:func:`vlcsim.chain.solve_refined_pose`). NaN with
    fewer than :data:`vlcsim.chain.MIN_LEDS_FOR_PNP` LEDs.
    """
    from vlcsim.chain import MIN_LEDS_FOR_PNP, solve_refined_pose
    from vlcsim.detect.select import strongest_per_id

    mapped = {led.led_id: led for led in ctx.setup.leds if led.centre_m is not None}
    best = strongest_per_id(d for d in ctx.detections
                            if d.snr_db >= ctx.threshold_db and d.led_id in mapped)
    if len(best) < MIN_LEDS_FOR_PNP:
        return float("nan")
    truth = ctx.setup.world_from_camera
    gravity = truth[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    pose, _ = solve_refined_pose(list(best.values()), mapped, ctx.camera, gravity=gravity)
    return float(np.linalg.norm(pose.position_m - truth[:3, 3]))


def false_ids(ctx) -> float:
    """Tag ids reported (≥ the SNR threshold) where that LED gives less than
    :data:`FALSE_ID_SHARE` of the mean light at the detection's centroid (its basis image at its
    mean level against every light's: a reflection of the tag counts as the tag's).

    With ``pixels = "leds"`` the count is that of the full frame of the point, exposed with the
    same counter-based draws as its window, for the points that :func:`background_sampled`
    picks (1 in ``background_every``), and NaN for the others: the ids that a window cannot see.
    """
    detections = ctx.detections
    if ctx.window is not None:
        if not background_sampled(ctx.point, ctx.config.background_every):
            return float("nan")
        detections = ctx.full_frame_detections()
    return float(len(wrong_ids(detections, ctx.setup.basis, ctx.waveforms, ctx.threshold_db)))


def wrong_ids(detections, basis, waveforms: dict, threshold_db: float) -> list:
    """The detections (≥ ``threshold_db``, with a tag's id) at whose centroid (full-frame px)
    that tag gives less than :data:`FALSE_ID_SHARE` of the mean light of the full-frame
    ``basis`` (each LED at its waveform's mean level, plus the ambient)."""
    level = {k: waveforms[k].average for k in basis.leds}
    tags = tag_frequencies(waveforms)
    h, w = basis.ambient.shape[:2]
    out = []
    for d in detections:
        if d.snr_db < threshold_db or d.led_id not in tags:
            continue
        x = min(max(int(round(d.centroid_px[0])), 0), w - 1)
        y = min(max(int(round(d.centroid_px[1])), 0), h - 1)
        total = float(np.sum(basis.ambient[y, x])) + sum(
            level[k] * float(np.sum(img[y, x])) for k, img in basis.leds.items())
        if level[d.led_id] * float(np.sum(basis.leds[d.led_id][y, x])) < FALSE_ID_SHARE * total:
            out.append(d)
    return out


def background_sampled(point: dict, every: int) -> bool:
    """Whether a point gets the full-frame background check: 1 point in ``every``, picked by a
    CRC of its parameters (the same points whatever the order they run in)."""
    text = repr(sorted((k, v) for k, v in point.items()))
    return zlib.crc32(text.encode()) % every == 0


METRICS: dict[str, Metric] = {
    "detected": Metric(detected, "1", "swept LED detected at >= the SNR threshold (0/1)"),
    "detection_rate": Metric(detection_rate, "1", "fraction of modulated LEDs detected"),
    "snr_db": Metric(snr_db, "dB", "SNR of the swept LED's frequency (Eq. 3.6)"),
    "contrast": Metric(contrast, "1", "tone depth of the swept LED in the raw data"),
    "contrast_radiance": Metric(contrast_radiance, "1",
                                "tone depth of the swept LED in the noise-free radiance"),
    "contrast_model": Metric(contrast_model, "1",
                             "sampled model of the tone depth (aliased harmonics of the "
                             "box-filtered square wave; exact window means of jittered or "
                             "RC-edged tags)"),
    "saturated_fraction": Metric(saturated_fraction, "1", "fraction of raw values at white level"),
    "position_error_m": Metric(position_error_m, "m", "PnP camera position error"),
    "false_ids": Metric(false_ids, "1", "tag ids reported where that LED's light is not "
                        "(full frame; with pixels = 'leds' on 1 point in background_every)"),
}

#: A detection is its LED's when that LED gives at least this share of the mean light there.
FALSE_ID_SHARE = 0.05


def default_metrics(axes: dict) -> list:
    """Detection, SNR and contrast; plus the position error when the camera pose is swept."""
    out = ["detected", "detection_rate", "snr_db", "contrast"]
    if any(p in axes for p in POSE_PARAMETERS):
        out.append("position_error_m")
    return out
