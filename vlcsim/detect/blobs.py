"""LED recognition on the image plane (thesis §4.3): threshold, connected components, merging of
blobs that dark rolling-shutter bands split, area/shape filters, centroid and bounding box.

The search runs on a copy downsampled by an integer factor ``ds`` (the frame cropped to a multiple
of ``ds`` and box-averaged, OpenCV ``INTER_AREA``), which keeps a full-resolution frame to a few
milliseconds. Each blob found there is then measured at full resolution, in the frame's own pixel
coordinates whatever ``ds`` (and whether or not ``ds`` divides the frame): the pixels above the
threshold within the blob's low-resolution support (grown by one low-resolution pixel; the last
row and column of it also cover the frame's remainder strips).

Bands run across the readout axis, so the dark bands of one LED cut its blob into stripes stacked
along that axis: components whose bounding boxes come within ``merge_gap_px`` along the readout
axis (and within a quarter of that across it) are merged (connected components of the
"boxes come near" graph, :func:`scipy.sparse.csgraph.connected_components`). The full-resolution
mask is closed along the readout axis over gaps of up to ``merge_gap_px`` rows and its holes are
filled (area, bounding box and the profile region come from it).

The centroid fills the bands: the LED's first or last rows can fall in a dark band, where the
image shows nothing of it, so the centroid of the lit pixels alone is off by up to half a dark
band along the readout axis. The outline across the readout axis is visible on every lit row,
though: an ellipse (the image of a disc, :func:`cv2.fitEllipseDirect`) is fitted to the edge
points ``(first − ½, row)`` and ``(last + ½, row)`` of the lit rows (those lit solidly
between their first and last pixel), and its centre is the
centroid when the fit is consistent (:data:`MAX_FIT_RMS_PX`; points off by more than
:data:`MAX_EDGE_ERROR_PX`, e.g. a noisy edge pixel, are dropped and the fit repeated) and the ellipse
ending, at each end along the readout axis, between the lit extent and one dark band beyond it
(the longest interior gap, or ``merge_gap_px``). Otherwise (a rectangular LED, a blob cut by the
frame's border) the centroid is the geometric centroid of the filled mask (the thesis uses the
contour's centroid), which can then be off by up to half a dark band along the readout axis.

With the default threshold the search runs at several levels (:func:`_find_levels`): a dim
LED beside a bright one lies below the frame's level, so the rest of the frame is searched again
at a level set by its own brightest pixel; every blob must be solid (:func:`_solid`), as an
emitter's image is, which chains of lit specks on a dim wall are not.

Where the edges along the readout axis can be (:func:`readout_edges`): once the tag frequency is
known, so is the band period ``P = 1/(f·τ_row)`` rows; the blob's own interior dark bands give the
bands' phase (where lit bands start and end) and their dark length. An end of the blob whose
outermost lit row begins (or ends) a lit band is *hidden*: the LED's edge lies somewhere in the dark
band beyond it. Any other end is *hard*: the row beyond it would be lit, so the LED ends there.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.ndimage
import scipy.sparse
import scipy.sparse.csgraph

from vlcsim.errors import ParameterError, check_int, check_non_negative, check_positive, check_range

#: Most thresholded parts considered for merging (the largest ones).
MAX_PARTS = 2000

#: Fewest of a lit row's pixels between its first and last that must be lit for its edges to count.
SOLID_FRACTION = 0.95

#: Ellipse fit: edge points farther than MAX_EDGE_ERROR_PX (px) are dropped and the fit repeated;
#: it is used if at least MIN_INLIER_FRACTION of the points remain and their RMS distance is at
#: most MAX_FIT_RMS_PX.
MAX_EDGE_ERROR_PX = 2.0
MIN_INLIER_FRACTION = 0.8
MAX_FIT_RMS_PX = 1.0


#: A blob's row (along the readout axis) counts as lit for the band pattern when at least this
#: fraction of its filled pixels, and of the widest row's lit pixels, are lit.
LIT_ROW_FRACTION = 0.5

#: An end of a blob is hidden when its outermost lit row's boundary lies within this many rows
#: (or 15% of a band period, if more) of a predicted lit-band boundary.
BAND_EDGE_TOLERANCE_ROWS = 1.5


@dataclass(frozen=True)
class Blob:
    """A bright region: bounding box ``(x0, y0, x1, y1)`` (end exclusive), centroid ``(x, y)``
    (pixels, image coordinates), ``area_px`` of its filled mask, and that mask (bbox-sized).

    ``lit_rows`` says, for each row of the bbox along the readout axis, whether the row is lit
    (:data:`LIT_ROW_FRACTION`); ``ellipse_extent_px`` is ``(start, stop)`` of the fitted ellipse
    along the readout axis (image px) when the centroid is an ellipse's, else ``None``;
    ``at_border`` whether the blob touches the frame's border; ``end_fill`` the estimated
    fractions of its first and last lit rows (along the readout axis) that the LED covers.
    """

    bbox_px: tuple
    centroid_px: tuple
    area_px: int
    mask: np.ndarray = field(repr=False, compare=False)
    lit_rows: np.ndarray | None = field(default=None, repr=False, compare=False)
    ellipse_extent_px: tuple | None = None
    at_border: bool = False
    end_fill: tuple = (1.0, 1.0)

    @property
    def centroid_method(self) -> str:
        """``"ellipse"`` (an ellipse fitted to the lit rows' edges) or ``"mask"`` (filled mask)."""
        return "mask" if self.ellipse_extent_px is None else "ellipse"

    def with_mask_centroid(self) -> Blob:
        """The blob with its filled mask's centroid instead of an ellipse's (a rectangular LED:
        the fit of a small panel's outline can pass the ellipse test and still be biased)."""
        ys, xs = np.nonzero(self.mask)
        x0, y0 = self.bbox_px[:2]
        return replace(self, centroid_px=(float(x0 + xs.mean()), float(y0 + ys.mean())),
                       ellipse_extent_px=None)

    def transposed(self) -> Blob:
        """The same blob in the transposed image (x and y swapped)."""
        x0, y0, x1, y1 = self.bbox_px
        return Blob(bbox_px=(y0, x0, y1, x1), centroid_px=self.centroid_px[::-1],
                    area_px=self.area_px, mask=self.mask.T, lit_rows=self.lit_rows,
                    ellipse_extent_px=self.ellipse_extent_px, at_border=self.at_border,
                    end_fill=self.end_fill)


@dataclass(frozen=True)
class ReadoutEdges:
    """Where a blob's two ends along the readout axis can lie, image px (pixel centres at integers).

    ``bounds_px = ((lo0, hi0), (lo1, hi1))``: the first (top) edge lies in ``[lo0, hi0]`` and the
    last in ``[lo1, hi1]``; ``hidden`` says which ends fall in a dark band (a hard end has
    ``lo == hi``, to within a fraction of a row).
    """

    bounds_px: tuple
    hidden: tuple


def fit_extent(bounds_px, length_px: float, *, slack_px: float = 1.0) -> tuple | None:
    """Edge positions ``(t0, t1)`` with ``t1 − t0 = length_px`` inside the intervals ``bounds_px
    = ((lo0, hi0), (lo1, hi1))``, each widened by ``slack_px`` (the rows the threshold reads
    partly covered): ``t0`` is the midpoint of ``[lo0, hi0] ∩ [lo1 − L, hi1 − L]``; ``None``
    when that is empty (a length the edges cannot have).
    """
    (lo0, hi0), (lo1, hi1) = bounds_px
    low = max(lo0, lo1 - length_px) - slack_px
    high = min(hi0, hi1 - length_px) + slack_px
    if low > high:
        return None
    t0 = (low + high) / 2
    return t0, t0 + length_px


def auto_downsample(shape) -> int:
    """Default downsampling factor: the short side brought to about 600 pixels (at least 1)."""
    return max(1, int(min(shape[:2]) // 600))


#: A blob whose bounding box covers more than this share of the frame is searched again at
#: higher levels (:func:`_find_split`).
OVERSIZED_FRACTION = 0.25

#: The levels of that search, as fractions of the way from the box's median to its peak.
SPLIT_FRACTIONS = (0.5, 0.75, 0.9)

#: With the default threshold the frame is searched at up to this many levels: after the
#: frame's own level, again at ``threshold_fraction`` of the brightest pixel left outside the
#: blobs found so far (:func:`_find_levels`).
MAX_LEVELS = 4

#: A further level is searched only while the brightest pixel left stands at least
#: NOISE_SIGMAS·σ (the frame's pixel noise) and MIN_PEAK_FRACTION of the frame's peak above the
#: median.
NOISE_SIGMAS = 8.0
MIN_PEAK_FRACTION = 1 / 32

#: With the default threshold a blob is kept only when solid, as an emitter's image is: its
#: filled mask's median width across the readout axis at least MIN_WIDTH_PX and its share of
#: its bounding box at least MIN_FILL. The search also finds chains of lit specks on dim walls
#: (a render's fireflies, JPEG-smeared noise, merged along the readout axis), which carry the
#: tones of the light falling on them: on the 2016-frame benchmark population those that the
#: detector identified were a median 2.5 px wide and filled 0.21 of their box; the tags it found
#: 26 px and 0.69, 98% of them passing both.
MIN_WIDTH_PX = 3.0
MIN_FILL = 0.2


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
        Search at 1/``downsample`` resolution (default :func:`auto_downsample`); the blobs are
        measured at full resolution.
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
    list of Blob, largest first. A blob whose box covers more than a quarter of the frame (a
    bright room's walls joined with its LEDs) is replaced by the parts a higher level finds in
    it (:func:`_find_split`).
    """
    gray = np.asarray(gray, dtype=np.float32)
    if gray.ndim != 2 or gray.size == 0:
        raise ParameterError("image", f"array of shape {gray.shape}", "a non-empty 2-D gray image")
    axis = check_int("readout_axis", readout_axis, 0, 1)
    check_range("threshold_fraction", threshold_fraction, 0.0, 1.0, low_open=True, high_open=True)
    ds = (auto_downsample(gray.shape) if downsample is None
          else check_int("downsample", downsample, 1, min(gray.shape)))
    gap = check_non_negative("merge_gap_px", merge_gap_px, "px")
    min_rows = check_int("min_rows", min_rows, 1)
    max_aspect = check_positive("max_aspect", max_aspect)
    h, w = gray.shape
    min_area = (max(4.0 * ds * ds, 1e-5 * h * w) if min_area_px is None
                else check_non_negative("min_area_px", min_area_px, "px²"))
    if axis == 1:  # work in sensor orientation (rows along axis 0)
        blobs = _find_levels(np.ascontiguousarray(gray.T), threshold, threshold_fraction, ds, gap,
                             min_area, min_rows, max_aspect)
        return [b.transposed() for b in blobs]
    return _find_levels(gray, threshold, threshold_fraction, ds, gap, min_area, min_rows,
                        max_aspect)


def _find_levels(gray, threshold, threshold_fraction, ds, gap, min_area, min_rows, max_aspect):
    """:func:`_find_split` at the frame's level, then (default threshold only: the blobs that
    are :func:`_solid`) again on the
    rest of the frame, at ``threshold_fraction`` of its brightest pixel, up to
    :data:`MAX_LEVELS` levels: one frame holds LEDs whose images differ by a factor of ten or
    more (a small bright downlight beside a large dim panel, a far LED behind a dark lens), and
    a level set by the brightest leaves the dimmer ones unseen. The blobs found so far, grown by
    ``gap`` (one band period: their bands and glow), are set to the median before each search.
    A level is searched while that pixel (3×3 mean of the downsampled frame, so that no single
    noisy pixel sets it) stands :data:`NOISE_SIGMAS` σ and :data:`MIN_PEAK_FRACTION` of the
    frame's peak above the median (σ: the spread of the frame's darkest 90%, its noise in a
    dark frame and its walls' variation in a lit one; a difference-based estimate reads 0 on
    an 8-bit frame whose dark parts are quantized flat)."""
    import cv2

    found = _find_split(gray, threshold, threshold_fraction, ds, gap, min_area, min_rows,
                        max_aspect)
    if threshold is not None:
        return found
    blobs = [b for b in found if _solid(b)]
    if not found:
        return blobs
    small = _downsampled(gray, ds)
    median = float(np.median(small[::2, ::2]))
    sample = small[::2, ::2]
    sigma = float(sample[sample <= np.percentile(sample, 90)].std())
    floor = median + max(NOISE_SIGMAS * sigma, MIN_PEAK_FRACTION * (float(small.max()) - median))
    work, grow, masked = gray.copy(), int(np.ceil(gap)), []
    for _ in range(1, MAX_LEVELS):
        for b in found:
            x0, y0, x1, y1 = b.bbox_px
            box = (max(0, x0 - grow), max(0, y0 - grow), x1 + grow, y1 + grow)
            work[box[1]:box[3], box[0]:box[2]] = median
            masked.append((box, max(2 * ds, x1 - x0, y1 - y0)))
        peak = float(cv2.blur(_downsampled(work, ds), (3, 3)).max())
        if peak <= floor:
            break
        found = _find_split(work, median + threshold_fraction * (peak - median),
                            threshold_fraction, ds, gap, min_area, min_rows, max_aspect)
        if not found:
            break
        # A part within one blob's size of a masked box is the halo of a blob found before (a
        # bright LED's glow and its reflections reach past one band period), not an LED.
        blobs += [b for b in found if _solid(b) and not any(_touches(b.bbox_px, m, margin)
                                                             for m, margin in masked)]
    return sorted(blobs, key=lambda b: -b.area_px)


def _touches(box, other, margin: int) -> bool:
    """Whether two ``(x0, y0, x1, y1)`` boxes come within ``margin`` px of each other."""
    return (box[0] <= other[2] + margin and other[0] <= box[2] + margin
            and box[1] <= other[3] + margin and other[1] <= box[3] + margin)


def _solid(blob: Blob) -> bool:
    """Whether a blob passes :data:`MIN_WIDTH_PX` and :data:`MIN_FILL` (rows along
    axis 0)."""
    widths = blob.mask.sum(axis=1)
    return (float(np.median(widths[widths > 0])) >= MIN_WIDTH_PX
            and float(blob.mask.mean()) >= MIN_FILL)


def _downsampled(gray, ds):
    """The image the search thresholds: ``gray`` cropped to a multiple of ``ds > 1`` and
    box-averaged by it (``INTER_AREA``); at ``ds = 1``, the median of each pixel and its two
    neighbours along its row.

    Bands run along the rows, so that median keeps every band and every LED at least two
    pixels wide, and removes what is narrower: isolated bright pixels (a render's fireflies, hot
    pixels, impulse noise on a dim wall), which the merge along the readout axis would otherwise
    chain into tall thin blobs that carry a lit surface's tones. Box-averaging already spreads
    them (and a median after it would clip an LED's short end rows, moving its centroid).
    (A 3-wide median is three ``min``/``max`` passes, written here because OpenCV's median is
    square only; ``scipy.ndimage.median_filter(size=(1, 3))`` gives the same values in 2.2× the
    time: 14.6 against 6.7 ms on a 600×800 float32 frame, this machine.)
    """
    import cv2

    if ds > 1:
        sh, sw = gray.shape[0] // ds, gray.shape[1] // ds
        return cv2.resize(gray[:sh * ds, :sw * ds], (sw, sh), interpolation=cv2.INTER_AREA)
    if gray.shape[1] < 3:
        return gray
    a, b, c = gray[:, :-2], gray[:, 1:-1], gray[:, 2:]
    out = gray.copy()
    out[:, 1:-1] = np.maximum(np.minimum(a, b), np.minimum(np.maximum(a, b), c))
    return out


def _find_split(gray, threshold, threshold_fraction, ds, gap, min_area, min_rows, max_aspect):
    """:func:`_find`, then each blob whose box covers more than :data:`OVERSIZED_FRACTION` of
    the frame searched again inside its box at higher levels (:data:`SPLIT_FRACTIONS` of the way
    from the box's median to its peak), until its parts are smaller: in a bright room the
    frame's own level joins lit walls and every LED into one region, whose row profile mixes
    them all; the LEDs' cores stand above it. A blob that no level splits stays as it is."""
    blobs = _find(gray, threshold, threshold_fraction, ds, gap, min_area, min_rows, max_aspect)
    limit = OVERSIZED_FRACTION * gray.size
    out = []
    for blob in blobs:
        x0, y0, x1, y1 = blob.bbox_px
        if (x1 - x0) * (y1 - y0) <= limit:
            out.append(blob)
            continue
        crop = gray[y0:y1, x0:x1]
        base, peak = float(np.median(crop)), float(crop.max())
        masked = np.full_like(gray, base)
        masked[y0:y1, x0:x1] = crop
        parts = [blob]
        for fraction in SPLIT_FRACTIONS:
            found = _find(masked, base + fraction * (peak - base), threshold_fraction, ds, gap,
                          min_area, min_rows, max_aspect)
            if not found:
                break
            if all((b.bbox_px[2] - b.bbox_px[0]) * (b.bbox_px[3] - b.bbox_px[1]) <= limit
                   for b in found):
                parts = found
                break
        out += parts
    return sorted(out, key=lambda b: -b.area_px)


def _find(gray, threshold, threshold_fraction, ds, gap, min_area, min_rows, max_aspect):
    """:func:`find_blobs` with the rows along axis 0 and the arguments checked."""
    import cv2

    h, w = gray.shape
    sh, sw = h // ds, w // ds
    small = _downsampled(gray, ds)
    median = float(np.median(small[::2, ::2]))  # the background level
    if threshold is None:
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
    groups = [keep[g] for g in _merge(stats[keep], axis=0, gap_ds=gap / ds)]

    blobs = []
    for members in groups:
        x0 = stats[members, 0].min()
        y0 = stats[members, 1].min()
        x1 = (stats[members, 0] + stats[members, 2]).max()
        y1 = (stats[members, 1] + stats[members, 3]).max()
        support = scipy.ndimage.binary_dilation(
            np.pad(np.isin(labels[y0:y1, x0:x1], members + 1), 1), structure=np.ones((3, 3)))
        (fy0, fy1), sup_y = _full_span(y0 - 1, y1 + 1, ds, sh, h)
        (fx0, fx1), sup_x = _full_span(x0 - 1, x1 + 1, ds, sw, w)
        lit = (gray[fy0:fy1, fx0:fx1] > threshold) & support[np.ix_(sup_y, sup_x)]
        filled = scipy.ndimage.binary_fill_holes(close_along_rows(lit, gap))
        rows, cols = np.flatnonzero(filled.any(axis=1)), np.flatnonzero(filled.any(axis=0))
        r0, r1, c0, c1 = rows[0], rows[-1] + 1, cols[0], cols[-1] + 1
        filled, lit = filled[r0:r1, c0:c1], lit[r0:r1, c0:c1]
        oy, ox = fy0 + r0, fx0 + c0
        area = int(filled.sum())
        bh, bw = filled.shape
        if area < min_area or bh < min_rows or max(bh, bw) > max_aspect * min(bh, bw):
            continue
        at_border = bool(oy == 0 or ox == 0 or oy + bh == h or ox + bw == w)
        fit = None if at_border else _ellipse_fit(lit, hidden_rows=gap)
        extent = None
        if fit is None:
            ys, xs = np.nonzero(filled)
            centre = (float(xs.mean()), float(ys.mean()))
        else:
            centre, half = fit
            extent = (float(oy + centre[1] - half), float(oy + centre[1] + half))
        lit_count = lit.sum(axis=1)
        lit_rows = ((lit_count >= LIT_ROW_FRACTION * filled.sum(axis=1))
                    & (lit_count >= LIT_ROW_FRACTION * lit_count.max()))
        fill = _end_fill(gray[oy:oy + bh, ox:ox + bw], lit, lit_rows, median)
        blobs.append(Blob(bbox_px=(int(ox), int(oy), int(ox + bw), int(oy + bh)),
                          centroid_px=(float(ox + centre[0]), float(oy + centre[1])),
                          area_px=area, mask=filled, lit_rows=lit_rows, ellipse_extent_px=extent,
                          at_border=at_border, end_fill=fill))
    return sorted(blobs, key=lambda b: -b.area_px)


def _end_fill(gray, lit, lit_rows, base) -> tuple:
    """How much of the first and the last lit row the LED covers, from their level over the lit
    level of the next two rows inwards (above ``base``, the background), each clipped to [0, 1]
    (1 for a blob of fewer than three lit rows). Linear in the pixel values, so on a
    gamma-encoded frame it overestimates a small coverage (0.15 reads as 0.42 at γ = 2.2)."""
    rows = np.flatnonzero(lit_rows)
    if rows.size < 3:
        return 1.0, 1.0
    level = np.array([gray[r, lit[r]].mean() if lit[r].any() else base for r in range(len(gray))],
                     dtype=np.float64) - base
    out = []
    for end, inner in ((rows[0], rows[1:3]), (rows[-1], rows[-3:-1])):
        ref = level[inner].max()
        out.append(float(np.clip(level[end] / ref, 0.0, 1.0)) if ref > 0 else 1.0)
    return tuple(out)


def _full_span(start, stop, ds, small_size, full_size):
    """Full-resolution span of low-resolution pixels ``[start, stop)`` (clipped to the frame; the
    last low-resolution pixel also covers the remainder strip) and, for each full-resolution pixel
    in it, the index of its low-resolution pixel relative to ``start``."""
    full = np.arange(max(0, start * ds), min(full_size, stop * ds if stop < small_size
                                              else full_size))
    return (int(full[0]), int(full[-1]) + 1), np.minimum(full // ds, small_size - 1) - start


def close_along_rows(mask, gap_rows: float) -> np.ndarray:
    """``mask`` with every run of at most ``gap_rows`` unset pixels between two set pixels of the
    same column filled (a morphological closing along axis 0 that leaves the ends alone)."""
    mask = np.asarray(mask, dtype=bool)
    n = mask.shape[0]
    idx = np.arange(n)[:, None]
    prev = np.maximum.accumulate(np.where(mask, idx, -1), axis=0)
    nxt = np.minimum.accumulate(np.where(mask, idx, n)[::-1], axis=0)[::-1]
    return mask | ((prev >= 0) & (nxt < n) & (nxt - prev - 1 <= gap_rows))


def ellipse_centre(lit, *, hidden_rows: float) -> tuple[float, float] | None:
    """Centre ``(x, y)`` (pixels of ``lit``) of the ellipse fitted to the edges of the lit rows,
    or ``None`` when the fit is not consistent (see module doc).

    ``lit`` is a mask with the rows along axis 0; ``hidden_rows`` bounds how far the shape may
    reach past the first and last lit rows (a dark band), in addition to the longest interior
    run of unlit rows.
    """
    fit = _ellipse_fit(lit, hidden_rows=hidden_rows)
    return None if fit is None else fit[0]


def _ellipse_fit(lit, *, hidden_rows):
    """:func:`ellipse_centre` and the ellipse's half-extent along axis 0 (px), or ``None``."""
    lit = np.asarray(lit, dtype=bool)
    rows = np.flatnonzero(lit.any(axis=1))
    if rows.size < 3:
        return None
    gaps = np.diff(rows) - 1
    first = np.argmax(lit[rows], axis=1)
    last = lit.shape[1] - 1 - np.argmax(lit[rows, ::-1], axis=1)
    # Edges only from solid chords: a row lit near the threshold is broken up by noise.
    solid = lit[rows].sum(axis=1) >= SOLID_FRACTION * (last - first + 1)
    if solid.sum() < 3:
        return None
    rows, first, last = rows[solid], first[solid], last[solid]
    pts = np.concatenate([np.c_[first - 0.5, rows], np.c_[last + 0.5, rows]]).astype(np.float64)
    inliers = np.ones(len(pts), dtype=bool)
    for _ in range(2):  # fit, then refit without the points off by more than MAX_EDGE_ERROR_PX
        fit = _fit_ellipse(pts[inliers])
        if fit is None:
            return None
        dist = _edge_distance(pts, *fit)
        inliers = np.abs(dist) <= MAX_EDGE_ERROR_PX
        if inliers.mean() < MIN_INLIER_FRACTION:
            return None
    if np.sqrt(np.mean(dist[inliers] ** 2)) > MAX_FIT_RMS_PX:
        return None
    (cx, cy), (a, b), t = fit
    reach = max(float(gaps.max()), float(hidden_rows)) + 1
    half = np.hypot(a * np.sin(t), b * np.cos(t))  # the ellipse's half-extent along axis 0
    top, bottom = rows[0] - 0.5, rows[-1] + 0.5
    if not (top - reach <= cy - half <= top + 1 and bottom - 1 <= cy + half <= bottom + reach):
        return None
    return (float(cx), float(cy)), float(half)


def readout_edges(blob: Blob, *, period_rows: float, readout_axis: int = 0) -> ReadoutEdges:
    """Intervals (image px along the readout axis) that hold ``blob``'s two ends, given the band
    period ``period_rows = 1/(f·τ_row)`` of its tag.

    The runs of lit rows (``blob.lit_rows``) inside the blob give the bands: each interior
    dark→lit boundary is a lit band's start and each lit→dark one its end, so their circular means
    modulo the period are the bands' phase and their difference the dark bands' length ``d``. An
    end whose boundary lies within :data:`BAND_EDGE_TOLERANCE_ROWS` of a predicted band boundary
    is hidden: the first edge then lies in the dark band before the first lit row, from its
    predicted start (the band boundary minus ``d``) to the lit extent, and likewise the last.
    Other ends are hard (the row beyond would be lit): the edge lies inside the outermost lit row,
    by the fraction of it the LED covers (``blob.end_fill``).
    Without interior dark bands (long exposure, a blob shorter than one period) there is nothing
    to fit and both ends count as hard; a fitted ellipse's ends, and those of a blob touching the
    frame's border, are reported as they are (hard).
    """
    axis = check_int("readout_axis", readout_axis, 0, 1)
    period = check_positive("period_rows", period_rows, "rows")
    origin = blob.bbox_px[1] if axis == 0 else blob.bbox_px[0]
    if blob.ellipse_extent_px is not None:
        start, stop = blob.ellipse_extent_px
        return ReadoutEdges(((start, start), (stop, stop)), (False, False))
    lit = np.asarray(blob.lit_rows, dtype=bool)
    rows = np.flatnonzero(lit)
    if rows.size == 0:  # no row lit solidly (a noisy blob): the bbox's extent, hard ends
        length = blob.bbox_px[3 if axis == 0 else 2] - origin
        return ReadoutEdges(((origin, origin), (origin + length, origin + length)), (False, False))
    start, stop = rows[0] - 0.5, rows[-1] + 0.5  # the lit extent (bbox-relative px)
    step = np.diff(lit[rows[0]:rows[-1] + 1].astype(np.int8))
    ons = np.flatnonzero(step == 1) + rows[0] + 0.5  # boundaries between a dark and a lit row
    offs = np.flatnonzero(step == -1) + rows[0] + 0.5
    hidden = [False, False]
    bounds = [[start, start], [stop, stop]]
    if ons.size and offs.size and not blob.at_border:
        on, off = _phase(ons, period), _phase(offs, period)
        dark = (on - off) % period
        tol = max(BAND_EDGE_TOLERANCE_ROWS, 0.15 * period)
        # Bounded by the predicted boundary of the dark band beyond each hidden end.
        lead, trail = _wrap(start - on, period), _wrap(stop - off, period)
        if abs(lead) <= tol:
            hidden[0], bounds[0][0] = True, start - lead - dark
        if abs(trail) <= tol:
            hidden[1], bounds[1][1] = True, stop - trail + dark
    # A hard end's row may be partly covered: the edge lies inside it.
    if not hidden[0]:
        bounds[0] = [start + 1 - blob.end_fill[0]] * 2
    if not hidden[1]:
        bounds[1] = [stop - 1 + blob.end_fill[1]] * 2
    return ReadoutEdges(tuple((origin + lo, origin + hi) for lo, hi in bounds), tuple(hidden))


def _phase(positions, period):
    """Circular mean of ``positions`` modulo ``period``, in [0, period)."""
    angle = np.angle(np.mean(np.exp(2j * np.pi * np.asarray(positions) / period)))
    return float(angle / (2 * np.pi) * period % period)


def _wrap(x, period):
    """``x`` wrapped into [−period/2, period/2)."""
    return float((x + period / 2) % period - period / 2)


def _fit_ellipse(pts):
    """``((cx, cy), (a, b), θ)`` of the ellipse fitted to ``pts`` (semi-axes, the first along
    direction θ in radians), or ``None`` for a degenerate fit."""
    import cv2

    if len(pts) < 6:
        return None
    (cx, cy), (width, height), angle = cv2.fitEllipseDirect(pts.astype(np.float32))
    if not (np.isfinite([cx, cy, width, height]).all() and width > 0 and height > 0):
        return None
    return (cx, cy), (width / 2, height / 2), np.radians(angle)


def _edge_distance(pts, centre, axes, t):
    """Signed distance (px, first order: algebraic over gradient) of ``pts`` from the ellipse."""
    (cx, cy), (a, b) = centre, axes
    dx, dy = pts[:, 0] - cx, pts[:, 1] - cy
    u, v = dx * np.cos(t) + dy * np.sin(t), -dx * np.sin(t) + dy * np.cos(t)
    f = (u / a) ** 2 + (v / b) ** 2 - 1
    return f / np.maximum(2 * np.hypot(u / a ** 2, v / b ** 2), 1e-12)


def _merge(stats: np.ndarray, *, axis: int, gap_ds: float) -> list[np.ndarray]:
    """Groups (index arrays) of components whose boxes, grown by the gaps, overlap or touch."""
    x0, y0 = stats[:, 0].astype(np.float64), stats[:, 1].astype(np.float64)
    x1, y1 = x0 + stats[:, 2], y0 + stats[:, 3]
    gap_r, gap_c = gap_ds, max(2.0, gap_ds / 4)
    gx, gy = (gap_c, gap_r) if axis == 0 else (gap_r, gap_c)
    near = ((x0[:, None] - gx <= x1[None, :]) & (x0[None, :] - gx <= x1[:, None])
            & (y0[:, None] - gy <= y1[None, :]) & (y0[None, :] - gy <= y1[:, None]))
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
