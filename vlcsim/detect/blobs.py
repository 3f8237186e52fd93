"""LED recognition on the image plane (thesis §4.3): threshold, connected components, merging of
blobs that dark rolling-shutter bands split, area/shape filters, centroid and bounding box.

The search runs on a copy downsampled by an integer factor (OpenCV ``INTER_AREA``, a box mean, so
the bands blur but the LED's mean level stays), which keeps a full-resolution frame to a few
milliseconds; the masks are then scaled back to full resolution for the profiles.

Bands run across the readout axis, so the dark bands of one LED cut its blob into stripes stacked
along that axis: components whose bounding boxes come within ``merge_gap_px`` along the readout
axis (and within a quarter of that across it) are merged (connected components of the
"boxes come near" graph, :func:`scipy.sparse.csgraph.connected_components`). Each merged blob's mask is
closed along the readout axis and its holes filled, and its centroid is the geometric centroid of
that mask (the thesis uses the contour's centroid).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.ndimage
import scipy.sparse
import scipy.sparse.csgraph

from vlcsim.errors import ParameterError, check_int, check_non_negative, check_positive, check_range

#: Most thresholded parts considered for merging (the largest ones).
MAX_PARTS = 2000


@dataclass(frozen=True)
class Blob:
    """A bright region: bounding box ``(x0, y0, x1, y1)`` (end exclusive), centroid ``(x, y)``
    (pixels, image coordinates), ``area_px`` of its filled mask, and that mask (bbox-sized)."""

    bbox_px: tuple
    centroid_px: tuple
    area_px: int
    mask: np.ndarray = field(repr=False, compare=False)


def auto_downsample(shape) -> int:
    """Default downsampling factor: the short side brought to about 600 pixels (at least 1)."""
    return max(1, int(min(shape[:2]) // 600))


def find_blobs(gray, *, readout_axis: int = 0, threshold: float | None = None,
               threshold_fraction: float = 0.25, downsample: int | None = None,
               merge_gap_px: float = 16.0, min_area_px: float | None = None,
               min_rows: int = 8, max_aspect: float = 8.0) -> list[Blob]:
    """Find LED candidates in a gray image.

    Parameters
    ----------
    gray : array (H, W)
        Gray image (any scale).
    readout_axis : {0, 1}
        Image axis along which rows are read out (0: image y, the sensor's own orientation).
    threshold : float, optional
        Intensity threshold; default ``median + threshold_fraction·(max − median)`` of the
        downsampled image.
    downsample : int, optional
        Search at 1/``downsample`` resolution (default :func:`auto_downsample`).
    merge_gap_px : float
        Largest gap along the readout axis (full-resolution pixels) between parts of one LED;
        about one band period of the lowest tag frequency.
    min_area_px : float, optional
        Smallest filled area kept (full-resolution px²); default ``max(4·ds², 1e-5·H·W)``.
    min_rows : int
        Smallest extent along the readout axis (rows) kept: the spectrum needs samples.
    max_aspect : float
        Largest bounding-box aspect ratio kept (longer side / shorter side).

    Returns
    -------
    list of Blob, largest first.
    """
    import cv2

    gray = np.asarray(gray, dtype=np.float32)
    if gray.ndim != 2 or gray.size == 0:
        raise ParameterError("image", f"array of shape {gray.shape}", "a non-empty 2-D gray image")
    axis = check_int("readout_axis", readout_axis, 0, 1)
    check_range("threshold_fraction", threshold_fraction, 0.0, 1.0, low_open=True, high_open=True)
    ds = auto_downsample(gray.shape) if downsample is None else check_int("downsample", downsample, 1)
    gap = check_non_negative("merge_gap_px", merge_gap_px, "px")
    min_rows = check_int("min_rows", min_rows, 1)
    max_aspect = check_positive("max_aspect", max_aspect)
    h, w = gray.shape
    min_area = (max(4.0 * ds * ds, 1e-5 * h * w) if min_area_px is None
                else check_non_negative("min_area_px", min_area_px, "px²"))

    small = gray if ds == 1 else cv2.resize(gray, (w // ds, h // ds), interpolation=cv2.INTER_AREA)
    if threshold is None:
        median = float(np.median(small[::2, ::2]))
        peak = float(small.max())
        if not peak > median:
            return []
        threshold = median + threshold_fraction * (peak - median)
    _, labels, stats, _ = cv2.connectedComponentsWithStats((small > threshold).astype(np.uint8),
                                                           connectivity=8)
    stats = stats[1:]
    if len(stats) == 0:
        return []
    # The merge graph is quadratic in the number of parts: a noisy frame keeps its largest ones.
    keep = np.sort(np.argsort(-stats[:, 4], kind="stable")[:MAX_PARTS])
    groups = [keep[g] for g in _merge(stats[keep], axis=axis, gap_ds=gap / ds)]

    blobs = []
    for members in groups:
        x0 = stats[members, 0].min()
        y0 = stats[members, 1].min()
        x1 = (stats[members, 0] + stats[members, 2]).max()
        y1 = (stats[members, 1] + stats[members, 3]).max()
        sub = np.isin(labels[y0:y1, x0:x1], members + 1)
        k = max(1, int(round(gap / ds)) + 1)  # close the dark bands along the readout axis
        pad = [(k, k), (0, 0)] if axis == 0 else [(0, 0), (k, k)]
        structure = np.ones((k, 1) if axis == 0 else (1, k), dtype=bool)
        sub = scipy.ndimage.binary_closing(np.pad(sub, pad), structure=structure)
        sub = scipy.ndimage.binary_fill_holes(sub)[k:-k, :] if axis == 0 else \
            scipy.ndimage.binary_fill_holes(sub)[:, k:-k]
        full = np.repeat(np.repeat(sub, ds, axis=0), ds, axis=1)
        fy0, fx0 = y0 * ds, x0 * ds
        full = full[:h - fy0, :w - fx0]
        area = int(full.sum())
        bh, bw = full.shape
        extent_rows = bh if axis == 0 else bw
        if area < min_area or extent_rows < min_rows or max(bh, bw) > max_aspect * min(bh, bw):
            continue
        ys, xs = np.nonzero(full)
        blobs.append(Blob(bbox_px=(int(fx0), int(fy0), int(fx0 + bw), int(fy0 + bh)),
                          centroid_px=(float(fx0 + xs.mean()), float(fy0 + ys.mean())),
                          area_px=area, mask=full))
    return sorted(blobs, key=lambda b: -b.area_px)


def _merge(stats: np.ndarray, *, axis: int, gap_ds: float) -> list[np.ndarray]:
    """Groups (index arrays) of components whose boxes, grown by the gaps, overlap."""
    x0, y0 = stats[:, 0].astype(np.float64), stats[:, 1].astype(np.float64)
    x1, y1 = x0 + stats[:, 2], y0 + stats[:, 3]
    gap_r, gap_c = gap_ds, max(2.0, gap_ds / 4)
    gx, gy = (gap_c, gap_r) if axis == 0 else (gap_r, gap_c)
    near = ((x0[:, None] - gx < x1[None, :]) & (x0[None, :] - gx < x1[:, None])
            & (y0[:, None] - gy < y1[None, :]) & (y0[None, :] - gy < y1[:, None]))
    n_groups, group = scipy.sparse.csgraph.connected_components(scipy.sparse.csr_array(near),
                                                                directed=False)
    return [np.flatnonzero(group == g) for g in range(n_groups)]


def readout_extent(gray, blob: Blob, *, readout_axis: int = 0, period_rows: float = 16.0,
                   level_fraction: float = 0.05, base: float | None = None) -> tuple[int, int]:
    """Rows ``[start, stop)`` along the readout axis over which ``blob``'s light extends.

    A diffuse LED's dimmer bands and halo carry the same modulation as its bright core, and more
    rows give a finer spectrum, so the profile region grows past the thresholded core: the mean
    over the blob's cross-axis span, smoothed over one band period (``period_rows``), is followed
    outwards while it stays above ``base + level_fraction·(peak − base)`` (a hysteresis
    threshold; ``base`` defaults to the image median), by at most the core's extent (or two
    periods) on each side, and ends at the outermost rows above that level.
    """
    g = np.asarray(gray, dtype=np.float32)
    axis = check_int("readout_axis", readout_axis, 0, 1)
    check_range("level_fraction", level_fraction, 0.0, 1.0, high_open=True)
    period = max(1, int(round(check_positive("period_rows", period_rows, "rows"))))
    x0, y0, x1, y1 = blob.bbox_px
    (r0, r1), (c0, c1) = ((y0, y1), (x0, x1)) if axis == 0 else ((x0, x1), (y0, y1))
    rows = g.shape[axis]
    reach = max(r1 - r0, 2 * period)
    a0, a1 = max(0, r0 - reach), min(rows, r1 + reach)
    strip = g[a0:a1, c0:c1] if axis == 0 else g[c0:c1, a0:a1].T
    smooth = scipy.ndimage.uniform_filter1d(strip.mean(axis=1, dtype=np.float64), period,
                                            mode="nearest")
    if base is None:
        base = float(np.median(g[::4, ::4]))
    raw = strip.mean(axis=1, dtype=np.float64)
    level = base + level_fraction * (smooth[r0 - a0:r1 - a0].max() - base)
    # Walk outwards from the core while the smoothed profile (which bridges dark bands) stays
    # above the level, then trim to the outermost rows that are themselves above it, so that a
    # sharp-edged LED's region does not take in dark rows past its edge.
    above = smooth > level
    i0, i1 = r0 - a0, r1 - a0
    below_before = np.flatnonzero(~above[:i0])
    below_after = np.flatnonzero(~above[i1:])
    start = below_before[-1] + 1 if below_before.size else 0
    stop = i1 + below_after[0] if below_after.size else above.size
    lit = np.flatnonzero(raw[start:stop] > level)
    if lit.size:
        start, stop = start + lit[0], start + lit[-1] + 1
    return int(a0 + min(start, i0)), int(a0 + max(stop, i1))
