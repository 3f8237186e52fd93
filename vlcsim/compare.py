"""Sim-vs-real statistics of LED blobs: what a detector sees in a real photo and in a synthetic one.

:func:`measure` finds the LEDs with :func:`vlcsim.detect.detect` and measures each one
(:class:`BlobStats`) on the gray (Rec. 601 luma) codes of the image; :func:`compare` measures two
images and pairs their LEDs. Definitions (``docs/optics_isp.md`` repeats them), in the sensor's
orientation (rows along the readout axis, bands across it):

- **cross profile**: the mean over the rows of the brightest band through the centroid (the row
  with the highest central mean within half a band period of the centroid, ± an eighth of a
  period) of each pixel across the readout axis. Bands do not vary along a row, so this profile
  is the blob's shape.
- **diameters** ``diameter_50_px`` / ``diameter_10_px``: width of that profile's run around its
  maximum where it is at least 50 % / 10 % of the way from the local dark level to the peak,
  crossings interpolated linearly.
- **row profile**: the mean over the central columns (± a quarter of the half-maximum diameter)
  of each row of the blob's core (its readout extent less a fifth at each end). Within it, over
  the whole band periods that fit at least half a period from its ends: ``bright_code`` /
  ``dark_code`` are the medians of the running maximum / minimum over one band period,
  ``contrast`` is Michelson's
  ``(bright − dark)/(bright + dark)`` and ``duty`` the share of rows above the running mid-level.
- **band period**: ``1/(f·τ_row)`` rows with the detector's refined peak frequency ``f`` and the
  camera's τ_row at the image's size.
- **measured frequency** ``period_hz`` (Hz): that refined frequency (the least-squares tone fit
  of :mod:`vlcsim.detect.tone`), with ``frequency_sigma_hz``, its Cramér–Rao σ over the blob's
  profile (:func:`vlcsim.detect.tone.frequency_crb`, a lower bound: what the model misses, e.g. a
  dome's envelope on a short blob, adds to it), and ``frequency_resolution_hz`` = 1/(N·τ_row),
  the Rayleigh resolution of the blob's N rows (two tones closer than that are one line).
- **named by** ``named_by``: ``detector`` (the detector named the blob) or ``window`` (the image
  is a window around one known LED, :func:`measure`'s ``led_id``, and the detector found the
  blob but named no candidate: too few band periods to tell the candidates apart).
- **edge jitter** ``edge_jitter_s``: the rms residual (s) of the row profile's band edges (its
  crossings of the running mid-level, where the band swing is at least 30 % of the largest)
  about a regular grid (a line fitted to the on-edges and one to the off-edges, period free):
  the LED driver's timing jitter, plus the measurement's own scatter (the twin, measured the same
  way, carries that too).
- **edge width** ``edge_width_s``: the median time (s) the row profile's band edges (as for the
  jitter) take from 20 % to 80 % of the way between the edge's own levels, the extremes over the
  half period before and after it (crossings interpolated), over the edges whose bright level is
  below 250 codes (a clipped plateau shortens the rise). A step seen through a rolling shutter's
  exposure window of E rows rises linearly over E: 0.6·E on a linear code scale (the row sampling
  overstates it by < 10 % at E = 2 rows).
- **peak code**: the largest gray code in the detector's region; **dark patch**: mean ± std of
  the ring one to one and a half blob diameters from the centroid; **SNR**: the detector's.
- **colour**: mean R, G, B codes of the pixels at or above half the peak (the bright cores).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.ndimage

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.detect import Detection, detect, resolve_camera
from vlcsim.detect.background import to_gray
from vlcsim.errors import ParameterError

#: Fields of :class:`BlobStats` compared between real and sim (in table order).
METRICS = ("diameter_50_px", "diameter_10_px", "skirt_ratio", "period_px", "period_hz",
           "frequency_sigma_hz", "frequency_resolution_hz", "duty",
           "bright_code", "dark_code", "contrast", "edge_jitter_s", "edge_width_s", "peak_code",
           "dark_mean_code", "dark_std_code", "snr_db")

#: Gray code at or above which a band's bright level counts as clipped (``edge_width_s``).
SATURATED_CODE = 250.0


@dataclass(frozen=True)
class BlobStats:
    """Measurements of one LED blob (codes are gray codes of the image; see the module docstring)."""

    led_id: object
    frequency_hz: float
    centroid_px: tuple
    diameter_50_px: float
    diameter_10_px: float
    skirt_ratio: float
    period_px: float
    period_hz: float
    duty: float
    bright_code: float
    dark_code: float
    contrast: float
    peak_code: float
    dark_mean_code: float
    dark_std_code: float
    snr_db: float
    colour_rgb: tuple
    edge_jitter_s: float = float("nan")
    edge_width_s: float = float("nan")
    frequency_sigma_hz: float = float("nan")
    frequency_resolution_hz: float = float("nan")
    named_by: str = "detector"

    def to_dict(self) -> dict:
        d = asdict(self)
        d["centroid_px"], d["colour_rgb"] = list(self.centroid_px), list(self.colour_rgb)
        return d


@dataclass(frozen=True)
class ImageStats:
    """Whole-image numbers: size, readout axis, τ_row at this size, the dark floor, the LEDs.

    ``dark_mean_code`` / ``dark_std_code``: medians over a grid of tiles (a sixteenth of the
    short side) that keep clear of the LEDs, of each tile's gray mean and std.
    """

    width: int
    height: int
    readout_axis: int
    row_time_s: float
    dark_mean_code: float
    dark_std_code: float
    blobs: tuple

    def to_dict(self) -> dict:
        d = asdict(self)
        d["blobs"] = [b.to_dict() for b in self.blobs]
        return d


def _sensor_view(a: np.ndarray, axis: int) -> np.ndarray:
    """The image with the readout axis as axis 0 (a portrait photo transposed)."""
    return a if axis == 0 else np.swapaxes(a, 0, 1)


def _run_width(profile: np.ndarray, centre: int, level: float) -> float:
    """Width of the run of ``profile ≥ level`` containing ``centre``, crossings interpolated."""
    n = profile.size
    i0 = centre
    while i0 > 0 and profile[i0 - 1] >= level:
        i0 -= 1
    i1 = centre
    while i1 < n - 1 and profile[i1 + 1] >= level:
        i1 += 1
    left = i0 - (0.0 if i0 == 0 else (profile[i0] - level) / (profile[i0] - profile[i0 - 1]))
    right = i1 + (0.0 if i1 == n - 1 else (profile[i1] - level) / (profile[i1] - profile[i1 + 1]))
    return float(right - left)


def edge_jitter_rows(profile, period_rows: float, *, min_swing: float = 0.3) -> float:
    """RMS residual (rows) of a banded profile's edges about a regular grid (see the module
    docstring); NaN with fewer than four on- or off-edges."""
    p = np.asarray(profile, dtype=np.float64)
    size = max(2, int(round(period_rows)) + 1)
    mx = scipy.ndimage.maximum_filter1d(p, size, mode="nearest")
    mn = scipy.ndimage.minimum_filter1d(p, size, mode="nearest")
    s = p - 0.5 * (mx + mn)
    ok = (mx - mn) >= min_swing * float((mx - mn).max())
    var = []
    for sign in (1.0, -1.0):
        i = np.flatnonzero(ok[:-1] & (sign * s[:-1] < 0) & (sign * s[1:] >= 0))
        if i.size < 4:
            return float("nan")
        edges = i + s[i] / (s[i] - s[i + 1])
        k = np.round((edges - edges[0]) / period_rows)
        design = np.column_stack([k, np.ones_like(k)])
        coef, *_ = np.linalg.lstsq(design, edges, rcond=None)
        var.append(np.mean((edges - design @ coef) ** 2) * k.size / (k.size - 2))
    return float(np.sqrt(np.mean(var)))


def edge_width_rows(profile, period_rows: float, *, low: float = 0.2, high: float = 0.8,
                    min_swing: float = 0.3, saturated: float | None = None) -> float:
    """Median rise (rows) of a banded profile's edges from ``low`` to ``high`` of the way between
    the edge's own levels: the extremes over the half period before and after its crossing of the
    running mid-level (see the module docstring); edges whose bright level is at or above
    ``saturated`` are left out. NaN without a measurable edge."""
    p = np.asarray(profile, dtype=np.float64)
    size = max(2, int(round(period_rows)) + 1)
    mx = scipy.ndimage.maximum_filter1d(p, size, mode="nearest")
    mn = scipy.ndimage.minimum_filter1d(p, size, mode="nearest")
    ok = (mx - mn) >= min_swing * float((mx - mn).max())
    s = p - 0.5 * (mx + mn)
    half, widths = max(1, int(round(period_rows / 2))), []
    for sign in (1.0, -1.0):
        y = sign * p  # every edge rises in y
        for i in np.flatnonzero(ok[:-1] & (sign * s[:-1] < 0) & (sign * s[1:] >= 0)):
            if i + 1 < half or i + 1 + half > p.size:
                continue  # the edge's levels run off the profile
            before, after = y[i + 1 - half:i + 1], y[i + 1:i + 1 + half]
            lo, hi = before.min(), after.max()
            if saturated is not None and max(sign * lo, sign * hi) >= saturated:
                continue
            a, b = lo + low * (hi - lo), lo + high * (hi - lo)
            j = i - int(np.argmax((before <= a)[::-1]))  # last row at or below a
            k = i + 1 + int(np.argmax(after >= b))  # first row at or above b
            if y[j] > a or y[k] < b:
                continue
            t_a = j + (a - y[j]) / (y[j + 1] - y[j])
            t_b = k - 1 + (b - y[k - 1]) / (y[k] - y[k - 1])
            widths.append(t_b - t_a)
    return float(np.median(widths)) if widths else float("nan")


def _ring(shape, centre, r_in: float, r_out: float) -> tuple:
    """Index arrays (rows, cols) of the ring r_in ≤ r < r_out around ``centre`` (x, y)."""
    cx, cy = centre
    y0, y1 = max(0, int(cy - r_out)), min(shape[0], int(cy + r_out) + 2)
    x0, x1 = max(0, int(cx - r_out)), min(shape[1], int(cx + r_out) + 2)
    yy, xx = np.mgrid[y0:y1, x0:x1]
    r = np.hypot(xx - cx, yy - cy)
    keep = (r >= r_in) & (r < r_out)
    return yy[keep], xx[keep]


def blob_stats(image, detection: Detection, *, row_time_s: float,
               named_by: str = "detector") -> BlobStats:
    """Measure one detected LED (``image`` as given to the detector, uint8 codes or float)."""
    rgb = np.asarray(image)
    axis = detection.readout_axis
    gray = _sensor_view(to_gray(rgb), axis)
    colour = _sensor_view(rgb, axis) if rgb.ndim == 3 else None
    x0, y0, x1, y1 = detection.bbox_px
    cx, cy = detection.centroid_px
    if axis == 1:  # into sensor orientation: (x, y) → (y, x)
        x0, y0, x1, y1, cx, cy = y0, x0, y1, x1, cy, cx
    h, w = gray.shape
    freq = float(detection.peak_frequency_hz)
    period = 1.0 / (freq * row_time_s)
    half = max(1, int(round(period / 2)))

    # Cross profile through the brightest band near the centroid.
    bw = x1 - x0
    c0, c1 = max(0, int(cx - bw / 4)), min(w, int(cx + bw / 4) + 1)
    r_lo, r_hi = max(0, int(round(cy)) - half), min(h, int(round(cy)) + half + 1)
    central = scipy.ndimage.uniform_filter1d(gray[r_lo:r_hi, c0:c1].mean(axis=1), 3)
    y_star = r_lo + int(np.argmax(central))
    q = max(0, int(period / 8))
    span0, span1 = max(0, x0 - bw), min(w, x1 + bw)
    cross = gray[max(0, y_star - q):y_star + q + 1, span0:span1].mean(axis=0)
    smooth = scipy.ndimage.uniform_filter1d(cross, 3)
    peak_i = int(np.argmax(smooth))

    # Local dark level: the ring one to one and a half blob sizes out.
    size = max(bw, y1 - y0)
    ry, rx = _ring(gray.shape, (cx, cy), size, 1.5 * size)
    ring = gray[ry, rx].astype(np.float64)
    base = float(ring.mean()) if ring.size else float(np.median(gray))
    top = float(smooth[peak_i])
    d50 = _run_width(cross, peak_i, base + 0.5 * (top - base))
    d10 = _run_width(cross, peak_i, base + 0.1 * (top - base))

    # Row profile over the core.
    cc0, cc1 = max(0, int(cx - d50 / 4)), min(w, int(cx + d50 / 4) + 1)
    trim = int(0.2 * (y1 - y0))
    p = gray[y0 + trim:max(y0 + trim + 1, y1 - trim), cc0:cc1].mean(axis=1).astype(np.float64)
    size_p = max(2, int(round(period)))
    mx = scipy.ndimage.maximum_filter1d(p, size_p, mode="nearest")
    mn = scipy.ndimage.minimum_filter1d(p, size_p, mode="nearest")
    # Whole band periods (as many as fit at least half a period inside the ends), centred.
    inner = p.size - 2 * half
    n_rows = int(np.floor(inner / period) * period) if inner >= period else min(p.size, size_p)
    start = (p.size - n_rows) // 2
    valid = slice(start, start + max(n_rows, 1))
    bright, dark = float(np.median(mx[valid])), float(np.median(mn[valid]))
    duty = float(np.mean(p[valid] > 0.5 * (mx[valid] + mn[valid])))
    jitter = edge_jitter_rows(p, period) * row_time_s
    rise = edge_width_rows(p, period, saturated=SATURATED_CODE) * row_time_s
    contrast = (bright - dark) / (bright + dark) if bright + dark > 0 else 0.0

    region = gray[y0:y1, x0:x1]
    peak = float(region.max())
    if colour is not None:
        sub = colour[y0:y1, x0:x1].reshape(-1, 3).astype(np.float64)
        core = region.ravel() >= 0.5 * peak
        rgb_mean = tuple(float(v) for v in sub[core].mean(axis=0))
    else:
        rgb_mean = (peak, peak, peak)
    centroid = tuple(float(c) for c in detection.centroid_px)
    sigma = detection.frequency_sigma_hz
    if sigma is None:  # the 14 dB rule fits no frequency: the tone fit's σ on the core's rows
        sigma = _frequency_sigma_hz(p, freq, row_time_s)
    return BlobStats(led_id=detection.led_id, frequency_hz=float(detection.frequency_hz),
                     centroid_px=centroid, diameter_50_px=d50, diameter_10_px=d10,
                     skirt_ratio=d10 / d50 if d50 > 0 else float("nan"), period_px=float(period),
                     period_hz=freq, duty=duty, bright_code=bright, dark_code=dark,
                     contrast=float(contrast), peak_code=peak, dark_mean_code=base,
                     dark_std_code=float(ring.std()) if ring.size else float("nan"),
                     snr_db=float(detection.snr_db), colour_rgb=rgb_mean, edge_jitter_s=jitter,
                     edge_width_s=rise, frequency_sigma_hz=float(sigma),
                     frequency_resolution_hz=1.0 / (max(int(detection.samples), 1) * row_time_s),
                     named_by=named_by)


def _frequency_sigma_hz(profile, frequency_hz: float, row_time_s: float) -> float:
    """Cramér–Rao σ (Hz) of a tone fit at ``frequency_hz`` on a row profile (NaN if too short)."""
    from vlcsim.detect.tone import ToneModel, frequency_crb, nuisance

    nu = frequency_hz * row_time_s
    if not 0 < nu < 0.5 or profile.size < 12:
        return float("nan")
    try:
        return frequency_crb(ToneModel(profile, nuisance(profile.size, degree=3)).fit(nu)) / row_time_s
    except ParameterError:
        return float("nan")


def _named_by_window(image, camera, spectra, led_id, frequency_hz: float, *, row_time_s: float,
                     axis: int) -> Detection | None:
    """A :class:`Detection` of the largest region the detector searched (``spectra``) as LED
    ``led_id``: its frequency the tone fit's within half the candidate spacing of
    ``frequency_hz`` (:func:`vlcsim.detect.tone.fit_frequency`), σ its Cramér–Rao bound."""
    from vlcsim.detect.background import profile as row_profile
    from vlcsim.detect.tone import ToneModel, fit_frequency, frequency_crb, nuisance

    if not spectra:
        return None
    region = max(spectra, key=lambda r: (r.bbox_px[2] - r.bbox_px[0]) * (r.bbox_px[3] - r.bbox_px[1]))
    x0, y0, x1, y1 = region.bbox_px
    prof = np.asarray(row_profile(to_gray(np.asarray(image))[y0:y1, x0:x1], readout_axis=axis),
                      dtype=np.float64)
    nu = frequency_hz * row_time_s
    if prof.size < 12 or not 0 < nu < 0.5:
        return None
    # Half the spacing of the rig's candidates at most: the fit stays on this LED's line.
    fit = fit_frequency(ToneModel(prof, nuisance(prof.size, degree=3)), cycles_per_row=nu,
                        span_cycles=0.1 * nu)
    return Detection(led_id=led_id, frequency_hz=float(frequency_hz),
                     peak_frequency_hz=fit.cycles_per_row / row_time_s, snr_db=float(
                         region.snr_db.get(led_id, float("nan"))), centroid_px=region.centroid_px,
                     bbox_px=region.bbox_px, area_px=int((x1 - x0) * (y1 - y0)),
                     samples=int(prof.size), readout_axis=axis, decision="window",
                     frequency_sigma_hz=frequency_crb(fit) / row_time_s)


def dark_floor(gray, detections, *, tile_px: int | None = None) -> tuple[float, float]:
    """Median over LED-free tiles of the tiles' gray mean and std (see :class:`ImageStats`)."""
    g = np.asarray(gray, dtype=np.float32)
    h, w = g.shape
    t = tile_px or max(8, min(h, w) // 16)
    free = np.ones((h // t, w // t), bool)
    for d in detections:
        x0, y0, x1, y1 = d.bbox_px
        m = max(x1 - x0, y1 - y0)
        free[max(0, (y0 - m) // t):(y1 + m) // t + 1, max(0, (x0 - m) // t):(x1 + m) // t + 1] = False
    tiles = g[:h // t * t, :w // t * t].reshape(h // t, t, w // t, t).swapaxes(1, 2)[free]
    if tiles.size == 0:
        raise ParameterError("image", f"{w}×{h} px", "some area clear of LEDs (dark patch)")
    flat = tiles.reshape(len(tiles), -1)
    return float(np.median(flat.mean(axis=1))), float(np.median(flat.std(axis=1)))


def row_scatter(gray, detections=(), *, tile_rows: int = 512, tile_cols: int = 1024,
                degree: int = 2) -> tuple[float, float]:
    """Medians over LED-free tiles of the std of each tile's row means and of its column means.

    ``gray`` in the sensor's orientation (rows = readout rows); tiles are ``tile_rows`` ×
    ``tile_cols`` px and keep clear of each detection's box grown by its size (as
    :func:`dark_floor`); each mean profile is taken about its least-squares polynomial of
    ``degree`` (std with ``degree + 1`` degrees of freedom removed). With white pixel noise σ and
    row offsets of std σ_r, the row means scatter by √(σ_r² + σ²/tile_cols) and the column means
    by σ/√tile_rows: row noise shows as row scatter above the column scatter.
    """
    g = np.asarray(gray, dtype=np.float64)
    h, w = g.shape
    ny, nx = h // tile_rows, w // tile_cols
    free = np.ones((ny, nx), bool)
    for d in detections:
        x0, y0, x1, y1 = d.bbox_px
        m = max(x1 - x0, y1 - y0)
        free[max(0, (y0 - m) // tile_rows):(y1 + m) // tile_rows + 1,
             max(0, (x0 - m) // tile_cols):(x1 + m) // tile_cols + 1] = False
    if not free.any():
        raise ParameterError("image", f"{w}×{h} px", f"a {tile_cols}×{tile_rows} px tile clear of LEDs")

    def scatter(values):
        x = np.arange(values.size, dtype=np.float64)
        resid = values - np.polyval(np.polyfit(x, values, degree), x)
        return float(np.sqrt(np.sum(resid**2) / (values.size - degree - 1)))

    rows, cols = [], []
    for i, j in zip(*np.nonzero(free), strict=True):
        tile = g[i * tile_rows:(i + 1) * tile_rows, j * tile_cols:(j + 1) * tile_cols]
        rows.append(scatter(tile.mean(axis=1)))
        cols.append(scatter(tile.mean(axis=0)))
    return float(np.median(rows)), float(np.median(cols))


def measure(image, *, camera: CameraPreset | str, candidates_hz=None, led_id=None,
            **detect_options) -> ImageStats:
    """Detect the LEDs of one image and measure each of them and the dark floor.

    ``led_id``: the image is a window around that LED (one of ``candidates_hz``, a mapping):
    when the detector names no blob so, the largest blob it searched is measured as that LED
    (``named_by="window"``; see the module docstring), so a window whose blob is visible is
    always measured.
    """
    cam = get_preset(camera) if isinstance(camera, str) else camera
    image = np.asarray(image)
    if image.ndim not in (2, 3) or image.size == 0:
        raise ParameterError("image", f"array of shape {image.shape}", "an H×W or H×W×3 image")
    if led_id is not None and (not isinstance(candidates_hz, dict) or led_id not in candidates_hz):
        raise ParameterError("led_id", led_id, "a key of candidates_hz (a mapping id → Hz)")
    gray = to_gray(image)
    used, axis = resolve_camera(gray.shape, cam, gray=gray)
    spectra = [] if led_id is not None else None
    found = detect(image, camera=cam, candidates_hz=candidates_hz, spectra=spectra, **detect_options)
    blobs = [blob_stats(image, d, row_time_s=used.row_time_s) for d in found]
    if led_id is not None and not any(d.led_id == led_id for d in found):
        named = _named_by_window(image, cam, spectra, led_id, float(candidates_hz[led_id]),
                                 row_time_s=used.row_time_s, axis=axis)
        if named is not None:
            blobs.append(blob_stats(image, named, row_time_s=used.row_time_s, named_by="window"))
            found = [*found, named]
    blobs = tuple(blobs)
    mean, std = dark_floor(gray, found)
    return ImageStats(width=int(gray.shape[1]), height=int(gray.shape[0]), readout_axis=axis,
                      row_time_s=used.row_time_s, dark_mean_code=mean, dark_std_code=std,
                      blobs=blobs)


def match(real: ImageStats, sim: ImageStats, *, by_id: bool) -> list[tuple]:
    """Pairs ``(real_blob, sim_blob)``; a blob without a partner pairs with ``None``.

    ``by_id``: by the detector's led id (candidate frequencies); otherwise by position order
    (centroids, in image fractions, sorted by x then y).
    """
    if by_id:
        ids = sorted({b.led_id for b in real.blobs} | {b.led_id for b in sim.blobs}, key=str)
        r = {b.led_id: b for b in real.blobs}
        s = {b.led_id: b for b in sim.blobs}
        return [(r.get(i), s.get(i)) for i in ids]

    def order(stats):
        return sorted(stats.blobs, key=lambda b: (round(b.centroid_px[0] / stats.width, 2),
                                                  b.centroid_px[1] / stats.height))
    ra, sa = order(real), order(sim)
    n = max(len(ra), len(sa))
    return [(ra[i] if i < len(ra) else None, sa[i] if i < len(sa) else None) for i in range(n)]


def compare(real_image, sim_image, *, camera: CameraPreset | str, candidates_hz=None,
            **detect_options) -> tuple[ImageStats, ImageStats, list[tuple]]:
    """Measure both images and pair their LEDs (by id with candidates, else by position)."""
    real = measure(real_image, camera=camera, candidates_hz=candidates_hz, **detect_options)
    sim = measure(sim_image, camera=camera, candidates_hz=candidates_hz, **detect_options)
    return real, sim, match(real, sim, by_id=candidates_hz is not None)


def format_table(real: ImageStats, sim: ImageStats | None, pairs) -> str:
    """A human table: one block per LED, one line per metric, real beside sim."""
    lines = [f"dark floor (median tile): real {real.dark_mean_code:.2f} ± {real.dark_std_code:.2f}"
             + ("" if sim is None else f"   sim {sim.dark_mean_code:.2f} ± {sim.dark_std_code:.2f}")
             + " codes"]
    for r, s in pairs:
        ref = r or s
        lines.append(f"LED {ref.led_id if ref.led_id is not None else '-'} "
                     f"({ref.frequency_hz:.0f} Hz)" + ("" if sim is None else
                                                       f"{'real':>16}{'sim':>12}"))
        for side, b in (("real", r), ("sim", s if sim is not None else None)):
            if b is not None:  # the measured frequency, its Cramér–Rao σ and the row resolution
                lines.append(f"  measured frequency, {side}: {b.period_hz:.1f} ± "
                             f"{b.frequency_sigma_hz:.1f} Hz (resolution of its "
                             f"{1 / (b.frequency_resolution_hz * real.row_time_s):.0f} rows: "
                             f"{b.frequency_resolution_hz:.0f} Hz"
                             + (", named by the window)" if b.named_by == "window" else ")"))
        for m in METRICS:
            # Times (edge jitter, edge width) are tens of µs: shown in µs.
            k, label = (1e6, m[:-2] + "_us") if m.endswith("_s") else (1.0, m)
            rv = "-" if r is None else f"{k * getattr(r, m):.3f}"
            sv = "" if sim is None else ("-" if s is None else f"{k * getattr(s, m):.3f}")
            lines.append(f"  {label:<16}{rv:>12}{sv:>12}")
    return "\n".join(lines)


def montage(real_image, sim_image, pairs, *, tile_px: int = 160) -> np.ndarray:
    """Side-by-side crops (real left, sim right), one row per LED pair, uint8 RGB."""
    import cv2

    def crop(image, blob):
        tile = np.zeros((tile_px, tile_px, 3), np.uint8)
        if blob is None:
            return tile
        a = np.asarray(image)
        a = np.repeat(a[..., None], 3, axis=2) if a.ndim == 2 else a[..., :3]
        if a.dtype != np.uint8:
            a = np.clip(a.astype(np.float64) * 255.0 / max(float(a.max()), 1e-12), 0, 255)
            a = a.astype(np.uint8)
        half = int(max(blob.diameter_10_px, blob.period_px * 2, 8))
        cx, cy = (int(round(c)) for c in blob.centroid_px)
        y0, x0 = max(0, cy - half), max(0, cx - half)
        sub = a[y0:cy + half, x0:cx + half]
        if sub.size == 0:
            return tile
        return cv2.resize(np.ascontiguousarray(sub), (tile_px, tile_px),
                          interpolation=cv2.INTER_AREA if sub.shape[0] > tile_px else
                          cv2.INTER_NEAREST)

    rows = [np.hstack([crop(real_image, r), np.full((tile_px, 4, 3), 128, np.uint8),
                       crop(sim_image, s)]) for r, s in pairs]
    if not rows:
        return np.zeros((tile_px, 2 * tile_px + 4, 3), np.uint8)
    return np.vstack(rows)


def jpeg_quality(path) -> dict:
    """libjpeg quality (1–100) and chroma subsampling that reproduce a JPEG's luminance table.

    Returns ``{"quality", "subsampling", "table_error"}``; ``table_error`` is the mean absolute
    difference between the file's table and libjpeg's table at that quality (0: an exact match).
    """
    from PIL import Image, JpegImagePlugin

    # ITU-T T.81 Annex K luminance table, natural (row-major) order, as Pillow returns tables.
    base = np.array([16, 11, 10, 16, 24, 40, 51, 61, 12, 12, 14, 19, 26, 58, 60, 55,
                     14, 13, 16, 24, 40, 57, 69, 56, 14, 17, 22, 29, 51, 87, 80, 62,
                     18, 22, 37, 56, 68, 109, 103, 77, 24, 35, 55, 64, 81, 104, 113, 92,
                     49, 64, 78, 87, 103, 121, 120, 101, 72, 92, 95, 98, 112, 100, 103, 99],
                    dtype=np.float64)
    from vlcsim.io import input_file

    with Image.open(input_file(path, kind="image")) as im:
        if im.format != "JPEG":
            raise ParameterError("image", str(path), "a JPEG file")
        table = np.asarray(im.quantization[0], dtype=np.float64)
        sampling = JpegImagePlugin.get_sampling(im)
    best = None
    for q in range(1, 101):
        scale = 5000 / q if q < 50 else 200 - 2 * q
        t = np.clip(np.floor((base * scale + 50) / 100), 1, 255)
        err = float(np.mean(np.abs(t - table)))
        if best is None or err < best[1]:
            best = (q, err)
    names = {0: "4:4:4", 1: "4:2:2", 2: "4:2:0"}
    return {"quality": best[0], "subsampling": names.get(sampling, str(sampling)),
            "table_error": best[1]}


#: G-code bin edges of :func:`colour_levels` (the darkest codes are left out: JPEG chroma
#: bleeding dominates there).
LEVEL_EDGES = (4, 6, 9, 12, 16, 20, 25, 32, 40, 50, 64, 80, 100, 125, 150, 180, 210, 235, 250)


def colour_levels(image, blobs, *, half_px: int | None = None) -> np.ndarray:
    """Mean R, G, B codes of the LED pixels binned by their G code: rows ``(count, R, G, B)``.

    Pixels of square crops (``half_px``: default one blob diameter at 10 %) around each blob,
    binned by :data:`LEVEL_EDGES`. One LED colour seen at many levels (bands, skirt): how R and B
    follow G reveals the tone curve's toe (:func:`fit_tone_curve`).
    """
    a = np.asarray(image)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ParameterError("image", f"shape {a.shape}", "an H×W×3 colour image")
    parts = []
    for b in blobs:
        half = int(half_px or max(8, b.diameter_10_px))
        cx, cy = (int(round(c)) for c in b.centroid_px)
        parts.append(a[max(0, cy - half):cy + half, max(0, cx - half):cx + half].reshape(-1, 3))
    c = np.vstack(parts).astype(np.float64)
    rows = []
    for lo, hi in zip(LEVEL_EDGES[:-1], LEVEL_EDGES[1:], strict=True):
        m = (c[:, 1] >= lo) & (c[:, 1] < hi)
        if m.sum() >= 20:
            rows.append((m.sum(), *c[m].mean(axis=0)))
    return np.asarray(rows)


def fit_tone_curve(levels, *, dark_rgb, gamma: float = 2.2) -> dict:
    """Fit the ISP's tone curve, per-channel black offsets and the LED's R/G and B/G ratios.

    Model (:func:`vlcsim.isp.develop`): code_c = 255·T(x_c) with ``x_c = ρ_c·u + β_c`` for one
    LED colour at linear level ``u`` (ρ_G = 1), :class:`vlcsim.isp.ToneCurve` ``T`` with display
    gamma ``gamma``. ``u`` is eliminated through G (``u = T⁻¹(G/255) − β_G``), so R and B as a
    function of G fix ``T``'s toe power and knee, ρ and β; the dark floor ``dark_rgb`` (mean codes
    of an LED-free patch, measured over millions of pixels: weight 5) pins ``T(β_c)``. Least
    squares in codes, weighted by √count.

    Returns ``{"power", "knee", "black_offset": (β_R, β_G, β_B), "ratio": (ρ_R, 1, ρ_B),
    "rms_codes"}``.
    """
    import scipy.optimize

    from vlcsim.isp import ToneCurve

    rows = np.asarray(levels, dtype=np.float64)
    dark = np.asarray(dark_rgb, dtype=np.float64)
    w = np.sqrt(rows[:, 0] / rows[:, 0].sum())

    def model(p):
        a, log_knee, b_r, b_g, b_b, rho_r, rho_b = p
        t = ToneCurve(gamma=gamma, power=a, knee=float(np.exp(log_knee)))
        u = t.inverse(rows[:, 2] / 255) - b_g
        return t, 255 * t(rho_r * u + b_r), 255 * t(rho_b * u + b_b)

    def residuals(p):
        t, r, b = model(p)
        floor = 5 * (255 * t(np.maximum(p[2:5], 0)) - dark)
        return np.concatenate([(r - rows[:, 1]) * w, (b - rows[:, 3]) * w, floor])

    best = None
    for a0 in (2.2, 3.0, 4.0, 5.0):
        for k0 in (-1.0, 0.0, 1.0):
            fit = scipy.optimize.least_squares(
                residuals, (a0, k0, 0.0, 0.01, 0.0, 0.8, 1.0),
                bounds=([1.0, -4, -0.3, 0.0, -0.3, 0.05, 0.05], [10.0, 4, 0.3, 0.3, 0.3, 4, 4]))
            if best is None or fit.cost < best.cost:
                best = fit
    a, log_knee, b_r, b_g, b_b, rho_r, rho_b = best.x
    _, r, b = model(best.x)
    rms = float(np.sqrt(np.average(np.concatenate([(r - rows[:, 1]) ** 2, (b - rows[:, 3]) ** 2]),
                                   weights=np.concatenate([rows[:, 0], rows[:, 0]]))))
    return {"gamma": gamma, "power": float(a), "knee": float(np.exp(log_knee)),
            "black_offset": (float(b_r), float(b_g), float(b_b)),
            "ratio": (float(rho_r), 1.0, float(rho_b)), "rms_codes": rms}


def dark_rgb(image, detections) -> tuple:
    """Median over LED-free tiles (as :func:`dark_floor`) of each channel's mean code."""
    a = np.asarray(image)
    return tuple(dark_floor(a[..., c], detections)[0] for c in range(3))
