"""LED-ID detection in rolling-shutter images (thesis ch. 3 §3.2–3.5, Algorithm 1, and §4.3).

:func:`detect` turns one frame into LED ids with image positions:

1. the readout axis and the camera at the image's size (:func:`resolve_camera`): the preset
   binned to it, or a crop of it (``crop_px``) with the native τ_row;
2. LED candidates: threshold, connected components, merging of band-split parts, area/shape
   filters (:mod:`.blobs`) — or, with ``roi="frame"``, the whole frame (a wall lit by tags);
3. optional background removal against a second frame (:mod:`.background`, Eq. 3.9; division
   as the ratio of the two frames' row means, :func:`.background.division_profile`); the
   default is ``division`` with a background frame and ``none`` without one, and every
   :class:`Detection` says which method was applied;
4. the row profile along the readout axis over each region, minus a polynomial (Algorithm 1);
5. the decision (``decision=``): ``cfar`` (default), a least-squares F test of each candidate
   over the region's own rows with a stated false-alarm rate, a sub-bin frequency fit and the
   consistency checks of :mod:`.tone` (frequency, harmonics, band phase straight across the
   blob's column strips); or ``snr``, the thesis's rule: DTFT (Goertzel) at each candidate, SNR
   per Eq. 3.6, 14 dB (:mod:`.spectrum`). Unmodulated lights pass neither and are dropped.

Submodules: :mod:`.spectrum`, :mod:`.tone`, :mod:`.blobs`, :mod:`.background`, :mod:`.limits`,
:mod:`.calibration` (τ_row from a frequency sweep), :mod:`.ook` (Manchester decoding).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace

import numpy as np

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.detect.background import (
    BACKGROUND_METHODS,
    align_ecc,
    detrend,
    division_profile,
    profile,
    remove_background,
    to_gray,
)
from vlcsim.detect.blobs import Blob, find_blobs, readout_edges, readout_extent
from vlcsim.detect.limits import FLICKER_HZ
from vlcsim.detect.spectrum import (
    HARMONIC_ORDERS,
    SNR_THRESHOLD_DB,
    SPECTRUM_METHODS,
    WINDOWS,
    analyze,
    digital_frequencies,
    find_peak,
    fold,
    goertzel,
    noise_power,
    prepare,
    refine_peak,
    spectral_peaks,
)
from vlcsim.detect.tone import (
    COHERENCE_LEVEL,
    FALSE_ALARM,
    FLOOR_LEVEL,
    MIN_COHERENCE,
    ToneModel,
    candidate_level,
    column_coherence,
    fit_frequency,
    frequency_crb,
    nuisance,
    strip_noise,
)
from vlcsim.errors import ParameterError, check_choice, check_int, check_range
from vlcsim.luminaire import SHAPES
from vlcsim.timing import RollingShutter

__all__ = ["Blob", "DECISIONS", "Detection", "ROIS", "RegionSpectrum", "detect", "find_blobs",
           "readout_axis_from_bands", "resolve_camera"]

#: Regions the spectrum is taken over (``roi=``).
ROIS = ("blobs", "frame")

#: Decision rules (``decision=``): the CFAR tone test (default) and the thesis's 14 dB rule.
DECISIONS = ("cfar", "snr")

#: Default relative tolerance of a tag's frequency (its clock error) in the ``cfar`` rule.
FREQUENCY_TOLERANCE = 0.03

#: Default fewest band periods over a region for the ``cfar`` rule to test a candidate.
MIN_PERIODS = 2.0

#: Largest deviation (px) of a blob's mask width per row from a smooth (ellipse) outline for the
#: mask's own widths to be the ``cfar`` rule's outline regressor (digitisation and a noisy edge
#: pixel each side).
OUTLINE_TOLERANCE_PX = 2.0

#: Least Eq. 3.6 SNR (dB) of a candidate the ``cfar`` rule accepts (a floor, not its test).
MIN_SNR_DB = 3.0

#: Most column strips the band-phase coherence is measured over.
MAX_STRIPS = 8

#: Background-removal methods that need a background frame.
NEEDS_BACKGROUND = ("division", "log", "subtraction")

#: Largest relative aspect-ratio mismatch accepted between an image and its camera preset.
ASPECT_TOLERANCE = 0.01


@dataclass(frozen=True)
class Detection:
    """One detected LED.

    ``led_id`` is the candidate's key (its index when the candidates are a list; ``None`` when no
    candidates were given and the frequency was estimated). ``frequency_hz`` is the candidate's
    frequency (or the estimate), ``peak_frequency_hz`` the spectral peak refined between bins.
    ``centroid_px`` is ``(x, y)`` and ``bbox_px`` ``(x0, y0, x1, y1)`` (end exclusive), image
    pixels; ``samples`` is the profile length (rows); ``readout_axis`` the image axis of the rows;
    ``background_method`` the background removal applied.

    ``readout_edges_px = ((lo0, hi0), (lo1, hi1))`` (image px along the readout axis, ``None`` with
    ``roi="frame"``): the intervals that hold the LED's first and last edge along that axis, from
    its tag's band pattern (:func:`vlcsim.detect.blobs.readout_edges`); ``readout_edges_hidden``
    says which of them fall in a dark band (a hard edge has ``lo == hi``; both to within a row,
    the partly covered rows at the ends). ``centroid_method``: ``ellipse`` (fitted to the lit
    rows' edges), ``mask`` (the filled mask's centroid, which a hidden edge biases by up to half
    a dark band along the readout axis; :func:`vlcsim.chain.process_frame` corrects it from the
    LED's size and the pose) or ``frame``.

    ``decision`` is the rule that made it (:data:`DECISIONS`). With ``cfar``: ``p_value`` is the
    probability that noise alone gives this candidate's F statistic or more, times the number of
    candidates (Bonferroni; the detection passed ``p_value <= false_alarm``),
    ``peak_frequency_hz`` the least-squares frequency and ``frequency_sigma_hz`` its Cramér–Rao
    σ, ``coherence`` the in-phase share of the band power over the blob's column strips (1:
    straight bands; ``None`` on blobs too narrow for 3 strips). ``snr_db`` is Eq. 3.6's in both.
    """

    led_id: object
    frequency_hz: float
    peak_frequency_hz: float
    snr_db: float
    centroid_px: tuple
    bbox_px: tuple
    area_px: int
    samples: int
    readout_axis: int
    background_method: str = "none"
    readout_edges_px: tuple | None = None
    readout_edges_hidden: tuple = (False, False)
    centroid_method: str = "mask"
    decision: str = "snr"
    p_value: float | None = None
    frequency_sigma_hz: float | None = None
    coherence: float | None = None

    def shifted(self, dx_px: float, dy_px: float) -> Detection:
        """The detection in a frame whose origin is ``(dx_px, dy_px)`` pixels before this one's
        (a window's detections → full-frame pixels): centroid, box and readout edges moved."""
        (cx, cy), (x0, y0, x1, y1) = self.centroid_px, self.bbox_px
        edges = self.readout_edges_px
        if edges is not None:
            d = dy_px if self.readout_axis == 0 else dx_px
            edges = tuple(tuple(v + d for v in e) for e in edges)
        return replace(self, centroid_px=(cx + dx_px, cy + dy_px),
                       bbox_px=(x0 + dx_px, y0 + dy_px, x1 + dx_px, y1 + dy_px),
                       readout_edges_px=edges)

    def to_dict(self) -> dict:
        """Plain-dict form (for ``--json``)."""
        d = asdict(self)
        d["centroid_px"], d["bbox_px"] = list(self.centroid_px), list(self.bbox_px)
        d["readout_edges_hidden"] = list(self.readout_edges_hidden)
        if self.readout_edges_px is not None:
            d["readout_edges_px"] = [list(e) for e in self.readout_edges_px]
        return d


@dataclass(frozen=True)
class RegionSpectrum:
    """One region's SNR (dB, Eq. 3.6) at every candidate ``{led_id: snr_db}``, before the
    decision rule; ``centroid_px``, ``bbox_px`` and ``samples`` as in :class:`Detection`. With
    the ``cfar`` rule, ``p_value`` is every candidate's single-candidate p-value of the test
    before the checks (``None`` for one with fewer than ``min_periods`` over the region, and
    for all on a region too short to test)."""

    centroid_px: tuple
    bbox_px: tuple
    samples: int
    snr_db: dict
    p_value: dict | None = None


def resolve_camera(shape, camera: CameraPreset | str, *, readout_axis="auto", gray=None,
                   crop_px=None) -> tuple[CameraPreset, int]:
    """The camera at the image's size and the image axis along which its rows are read out.

    Without ``crop_px`` the image is the whole field of view, binned or resampled: its aspect
    ratio must match the preset's (within 1%) and the preset is scaled to it
    (:meth:`CameraPreset.scaled`: same frame period, so τ_row grows as the rows shrink). An image
    that matches the ratio has its rows along image y (axis 0); one that matches the transposed
    ratio (a portrait photo of a landscape sensor) along image x (axis 1).

    ``crop_px = (x0, y0, width, height)`` says instead that the image is that region of the
    preset's full-resolution frame (in the image's orientation; a portrait frame is the
    transposed sensor): the pixels, focal lengths and τ_row stay native and the principal point
    moves with the crop. The axis is the orientation in which the region fits the sensor.

    When both orientations fit (a square sensor or crop) the axis with more band energy wins
    (:func:`readout_axis_from_bands`, needs ``gray``).
    """
    cam = get_preset(camera) if isinstance(camera, str) else camera
    h, w = (int(s) for s in shape[:2])
    if h < 1 or w < 1:
        raise ParameterError("image", f"{w}×{h} pixels", "a non-empty image")
    if crop_px is not None:
        x0, y0, cw, ch = _crop(crop_px, w, h)
        fits = [x0 + cw <= cam.width and y0 + ch <= cam.height,
                x0 + cw <= cam.height and y0 + ch <= cam.width]
        expected = (f"a region inside the {cam.width}×{cam.height} frame of camera '{cam.name}' "
                    "(landscape or portrait)")
    else:
        ratio = cam.width / cam.height
        fits = [abs((w / h) / ratio - 1) <= ASPECT_TOLERANCE,
                abs((h / w) / ratio - 1) <= ASPECT_TOLERANCE]
        expected = (f"the aspect ratio {cam.width}:{cam.height} of camera '{cam.name}' "
                    "(landscape or portrait; a crop needs crop_px)")
    name, value = ("crop_px", tuple(crop_px)) if crop_px is not None else ("image", f"{w}×{h} pixels")
    if readout_axis == "auto":
        if fits[0] and fits[1]:
            if gray is None:
                raise ParameterError("readout_axis", "auto", "0 or 1 (square sensor, no image)")
            axis = readout_axis_from_bands(gray)
        elif fits[0] or fits[1]:
            axis = 0 if fits[0] else 1
        else:
            raise ParameterError(name, value, expected)
    else:
        axis = check_int("readout_axis", readout_axis, 0, 1)
        if not fits[axis]:
            raise ParameterError(name, value, f"{expected} with readout_axis={axis}")
    sw, sh = (w, h) if axis == 0 else (h, w)
    if crop_px is not None:
        sx0, sy0 = (x0, y0) if axis == 0 else (y0, x0)
        return replace(cam.cropped(sw, sh), cx_px=cam.cx_px - sx0, cy_px=cam.cy_px - sy0), axis
    if (sw, sh) != (cam.width, cam.height):
        cam = cam.scaled(sw, sh)
    return cam, axis


def _crop(crop_px, w: int, h: int) -> tuple[int, int, int, int]:
    """``(x0, y0, width, height)`` checked against the image's ``w``×``h``."""
    try:
        values = tuple(crop_px)
    except TypeError:
        values = ()
    if len(values) != 4:
        raise ParameterError("crop_px", crop_px, "four integers x0, y0, width, height (pixels)")
    x0 = check_int("crop_px.x0", values[0], 0)
    y0 = check_int("crop_px.y0", values[1], 0)
    cw, ch = check_int("crop_px.width", values[2], 1), check_int("crop_px.height", values[3], 1)
    if (cw, ch) != (w, h):
        raise ParameterError("crop_px", values, f"the image's size {w}×{h} as width, height")
    return x0, y0, cw, ch


def readout_axis_from_bands(gray, *, degree: int = 3) -> int:
    """The image axis with the stronger band energy: the relative variance of each axis's
    detrended profile (rolling-shutter bands vary along the readout axis only)."""
    g = np.asarray(gray, dtype=np.float64)
    energy = []
    for axis in (0, 1):
        p = profile(g, readout_axis=axis)
        energy.append(np.mean(detrend(p, degree=degree) ** 2) / max(np.mean(p) ** 2, 1e-300))
    return int(np.argmax(energy))


def detect(image, *, camera: CameraPreset | str, candidates_hz=None, background=None,
           background_method: str | None = None, method: str = "dtft", window: str = "hann",
           snr_threshold_db: float = SNR_THRESHOLD_DB, roi: str = "blobs", readout_axis="auto",
           crop_px=None, detrend_degree: int = 3, align: str | None = None,
           threshold: float | None = None, threshold_fraction: float = 0.25,
           merge_gap_px: float | None = None, min_area_px: float | None = None,
           max_aspect: float = 8.0, downsample: int | None = None,
           spectra: list | None = None, outlines: dict | None = None, decision: str = "cfar",
           false_alarm: float = FALSE_ALARM, frequency_tolerance: float = FREQUENCY_TOLERANCE,
           min_periods: float = MIN_PERIODS) -> list[Detection]:
    """Detect LED ids and their image positions in one rolling-shutter frame.

    Parameters
    ----------
    image : array (H, W) or (H, W, 3)
        The frame (any dtype; gamma-encoded is fine). NaN or infinite pixels are refused (a
        ``ParameterError`` that counts them): they would hide every LED they touch.
    camera : CameraPreset or str
        The camera (preset name or object): binned to the image's size (same aspect ratio), or
        cropped to it with ``crop_px``.
    candidates_hz : sequence or mapping of float, optional
        Tag frequencies (Hz): a list (ids = indices) or ``{led_id: frequency_hz}``. Without it the
        strongest peak between f_min and f_max (:func:`vlcsim.detect.limits.limits`) is reported.
    background : array, optional
        Background frame (same size) for ``background_method``.
    background_method : str, optional
        :data:`.background.BACKGROUND_METHODS`: ``division``, ``log`` and ``subtraction`` need
        ``background``, ``highpass`` and ``none`` do not. Default ``division`` with a background
        and ``none`` without; a method that needs a missing background is refused.
    method, window : str
        Spectrum value at a candidate (:data:`SPECTRUM_METHODS`: ``dtft`` Goertzel, ``fft``
        nearest bin) and window (:data:`WINDOWS`).
    decision : {"cfar", "snr"}
        ``cfar`` (default): the least-squares F test of :mod:`.tone` per candidate at the level
        ``false_alarm/len(candidates)``, with its consistency checks; ``snr``: the thesis's rule
        at ``snr_threshold_db``. Without candidates the strongest peak is taken by the ``snr``
        rule either way (a search over frequency has no fixed-candidate false-alarm rate).
    snr_threshold_db : float
        Decision level of the ``snr`` rule (dB, Eq. 3.6).
    false_alarm : float
        ``cfar``: expected false ids per noise-only region, all candidates together (0 < α < 1).
    frequency_tolerance : float
        ``cfar``: the largest relative offset of a tag's frequency from its candidate (its clock
        error); a fitted frequency farther off than this plus 3σ is not that candidate.
    min_periods : float
        ``cfar``: fewest band periods over a region for a candidate to be tested.
    roi : {"blobs", "frame"}
        ``blobs``: one id per bright LED blob; ``frame``: the whole frame's profile (tags seen on
        a lit surface), every candidate that passes and is the strongest within a main lobe.
    readout_axis : "auto", 0 or 1
        Image axis of the sensor rows (see :func:`resolve_camera`).
    crop_px : (x0, y0, width, height), optional
        The image is this region of the camera's full frame (native τ_row; see
        :func:`resolve_camera`); without it the image is the whole frame, binned.
    detrend_degree : int
        Degree of the polynomial subtracted from each profile.
    align : str, optional
        ECC motion model (``translation``, ``euclidean``, ``affine``, ``homography``) to align
        ``background`` onto the frame first.
    threshold, threshold_fraction, merge_gap_px, min_area_px, max_aspect, downsample
        Blob search (:func:`vlcsim.detect.blobs.find_blobs`); ``merge_gap_px`` defaults to one
        band period of the lowest candidate (at most a tenth of the frame).
    spectra : list, optional
        When given (and with candidates), one :class:`RegionSpectrum` per region is appended to
        it: every candidate's SNR before the decision (for experiments that measure the rule).
    outlines : mapping, optional
        ``{led_id: outline}`` from the LED map (:data:`vlcsim.luminaire.SHAPES`): an LED known
        to be a ``rectangle`` takes its filled mask's centroid even where an ellipse fits its
        lit rows (on the office loop such fits of small panels were off by 0.43 px RMS along
        the readout axis, the mask's by 0.06 px); discs keep the ellipse.

    Returns
    -------
    list of Detection, strongest first within each region; regions largest first.
    """
    check_choice("roi", roi, ROIS)
    check_choice("method", method, sorted(SPECTRUM_METHODS))
    check_choice("window", window, sorted(WINDOWS))
    check_choice("decision", decision, DECISIONS)
    removal = background_method_for(background_method, background is not None)
    check_int("detrend_degree", detrend_degree, 0)
    cfar = {"false_alarm": check_range("false_alarm", false_alarm, 0.0, 1.0, low_open=True,
                                       high_open=True),
            "tolerance": check_range("frequency_tolerance", frequency_tolerance, 0.0, 0.5),
            "min_periods": check_range("min_periods", min_periods, 0.5, 1e6)}
    threshold_db = float(snr_threshold_db)
    if not np.isfinite(threshold_db):
        raise ParameterError("snr_threshold_db", snr_threshold_db, "a finite number of dB")
    gray = _finite("image", to_gray(image))
    cam, axis = resolve_camera(gray.shape, camera, readout_axis=readout_axis, gray=gray,
                               crop_px=crop_px)
    timing = _timing(cam)
    tau = timing.row_time_s
    ids, freqs = _candidates(candidates_hz, timing)
    rectangles = {k for k, v in (outlines or {}).items()
                  if check_choice(f"outlines[{k!r}]", v, SHAPES) == "rectangle"}

    bg = None
    if background is not None:
        bg = _finite("background", to_gray(background))
        if bg.shape != gray.shape:
            raise ParameterError("background", f"{bg.shape[1]}×{bg.shape[0]} pixels",
                                 f"the frame's size {gray.shape[1]}×{gray.shape[0]}")
        if not np.any(bg > 0):
            raise ParameterError("background", "an all-black frame",
                                 "a lit background frame (division needs light in it)")
        if align is not None:
            bg, _ = align_ecc(bg, gray, motion=align)

    rows = gray.shape[axis]
    if roi == "frame":
        h, w = gray.shape
        regions = [((0, 0, w, h), ((w - 1) / 2, (h - 1) / 2), h * w, None)]
    else:
        f_low = float(freqs.min()) if freqs is not None else FLICKER_HZ
        period = min(1.0 / (f_low * tau), 0.1 * rows)
        gap = period if merge_gap_px is None else merge_gap_px
        blobs = find_blobs(gray, readout_axis=axis, threshold=threshold,
                           threshold_fraction=threshold_fraction, merge_gap_px=gap,
                           min_area_px=min_area_px, max_aspect=max_aspect,
                           downsample=downsample)
        base = float(np.median(gray[::4, ::4]))
        regions = []
        for b in blobs:
            start, stop = readout_extent(gray, b, readout_axis=axis, period_rows=gap, base=base)
            x0, y0, x1, y1 = b.bbox_px
            box = (x0, start, x1, stop) if axis == 0 else (start, y0, stop, y1)
            regions.append((box, b.centroid_px, b.area_px, b))

    out = []
    for (x0, y0, x1, y1), centroid, area, blob in regions:
        bg_region = None if bg is None else bg[y0:y1, x0:x1]
        if removal == "division":
            prof = division_profile(gray[y0:y1, x0:x1], bg_region, readout_axis=axis)
        else:
            prof = profile(remove_background(gray[y0:y1, x0:x1], bg_region, method=removal,
                                             readout_axis=axis), readout_axis=axis)
        if prof.size < max(8, detrend_degree + 2):
            continue
        raw = prof
        prof = detrend(prof, degree=detrend_degree)
        tested = None
        if decision == "cfar" and freqs is not None:
            region = _Region(gray[y0:y1, x0:x1], bg_region, removal, axis, raw.size, blob,
                             y0 if axis == 0 else x0)
            tested = dict.fromkeys(ids)
            hits = _decide_cfar(raw, prof, region, ids=ids, freqs=freqs, timing=timing,
                                window=window, degree=detrend_degree, single=roi == "blobs",
                                tested=tested, **cfar)
        else:
            hits = [(*h, {}) for h in _decide(prof, ids=ids, freqs=freqs, timing=timing,
                                              window=window, method=method,
                                              threshold_db=threshold_db, single=roi == "blobs")]
        if spectra is not None and freqs is not None:
            snr = analyze(prof, row_time_s=tau, candidates_hz=freqs, window=window,
                          method=method).snr_db
            spectra.append(RegionSpectrum(tuple(float(c) for c in centroid),
                                          (int(x0), int(y0), int(x1), int(y1)), int(prof.size),
                                          dict(zip(ids, snr, strict=True)), tested))
        for led_id, f, peak, snr, extra in hits:
            own, at = blob, centroid
            if led_id in rectangles and blob is not None and blob.ellipse_extent_px is not None:
                own = blob.with_mask_centroid()
                at = own.centroid_px
            position = _position(own, at, period_rows=1 / (f * tau), axis=axis)
            out.append(Detection(led_id=led_id, frequency_hz=f, peak_frequency_hz=peak, snr_db=snr,
                                 bbox_px=(int(x0), int(y0), int(x1), int(y1)), area_px=int(area),
                                 samples=int(prof.size), readout_axis=axis,
                                 background_method=removal, **position, **extra))
    return out


def _position(blob: Blob | None, centroid, *, period_rows: float, axis: int) -> dict:
    """Detection fields of a region's position: the centroid, the intervals of its readout edges
    (from the band pattern of period ``period_rows``) and the centroid method."""
    centroid = tuple(float(c) for c in centroid)
    if blob is None:
        return {"centroid_px": centroid, "centroid_method": "frame"}
    edges = readout_edges(blob, period_rows=period_rows, readout_axis=axis)
    return {"centroid_px": centroid, "centroid_method": blob.centroid_method,
            "readout_edges_px": tuple(tuple(float(v) for v in e) for e in edges.bounds_px),
            "readout_edges_hidden": tuple(bool(h) for h in edges.hidden)}


def background_method_for(background_method: str | None, has_background: bool) -> str:
    """The background removal :func:`detect` applies: ``background_method``, or by default
    ``division`` with a background frame and ``none`` without; a method that needs a frame
    (:data:`NEEDS_BACKGROUND`) is refused without one."""
    if background_method is None:
        return "division" if has_background else "none"
    check_choice("background_method", background_method, sorted(BACKGROUND_METHODS))
    if background_method in NEEDS_BACKGROUND and not has_background:
        raise ParameterError("background_method", background_method,
                             "none or highpass without a background frame (or give background)")
    return background_method


def _finite(name: str, gray: np.ndarray) -> np.ndarray:
    bad = int(np.count_nonzero(~np.isfinite(gray))) if gray.dtype.kind == "f" else 0
    if bad:
        raise ParameterError(name, f"{bad} NaN or infinite pixel(s) of {gray.size}",
                             "finite pixel values (they are not masked)")
    return gray


def _timing(cam: CameraPreset) -> RollingShutter:
    """The camera's row timing (:meth:`CameraPreset.rolling_shutter`); the frame's exposure is not
    known here, so the preset's, at most one frame period (it does not enter the detector)."""
    return cam.rolling_shutter(exposure_s=min(cam.exposure_s, cam.frame_period_s))


def _candidates(candidates_hz, timing: RollingShutter):
    if candidates_hz is None:
        return None, None
    if isinstance(candidates_hz, Mapping):
        ids, values = list(candidates_hz), list(candidates_hz.values())
    else:
        values = list(np.atleast_1d(np.asarray(candidates_hz, dtype=object)))
        ids = list(range(len(values)))
    try:
        freqs = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ParameterError("candidates_hz", candidates_hz, "frequencies in Hz") from None
    digital_frequencies(freqs, timing)
    return ids, freqs


def _decide(prof, *, ids, freqs, timing, window, method, threshold_db, single):
    """(led_id, frequency_hz, peak_frequency_hz, snr_db) of the tags found in one profile.

    The decision rule (docs/detect.md): a candidate is a tag only where it lies at least 3/4 of
    a main lobe above DC (Hann: 3 cycles over the profile), passes the SNR threshold *and* a
    significant spectral peak of the profile lies within the DTFT's resolution of it (half a
    main lobe of this profile's length, :func:`resolution_cycles`); in ``blobs`` mode that peak
    must be the profile's strongest. A candidate within a main lobe of a stronger chosen one,
    that is a harmonic (2nd–7th, folded by the row sampling) of a stronger significant peak, or
    whose peak does not rise above the 1/ν² skirt of the profile's shape below the floor
    (:func:`shape_leakage`), is not that candidate.
    """
    tau = timing.row_time_s
    n = prof.size
    xw = prepare(prof, window=window)
    half_lobe = resolution_cycles(window, n)
    # The detrend removed DC, so peaks are sought from half a main lobe above it, or the
    # flicker / frame-rate limit if higher.
    lo = max(half_lobe, FLICKER_HZ * tau, tau / timing.frame_period_s)
    if freqs is None:
        # It ends half a lobe below the row Nyquist (the frame's exposure, which sets limits()'
        # f_max, is not known here).
        hi = 0.5 - half_lobe
        if not hi > lo:
            return []
        nu = find_peak(xw, band_cycles=(lo, hi), window=window)
        if nu is None:
            return []
        snr = 10 * np.log10(np.abs(goertzel(xw, nu)) ** 2
                            / noise_power(xw, window=window, exclude_cycles=[nu]))
        return [(None, nu / tau, nu / tau, float(snr))] if snr >= threshold_db else []
    spec = analyze(prof, row_time_s=tau, candidates_hz=freqs, window=window, method=method)
    power, snr = np.asarray(spec.power), np.asarray(spec.snr_db)
    nu = freqs * tau
    # Candidates and peaks only from 3/4 of a main lobe above DC: below it (fewer than 3 Hann
    # cycles over the blob) the detrend and the blob's own shape make the spectral peaks.
    lo = max(1.5 * half_lobe, tau / timing.frame_period_s)
    decidable = nu >= lo
    peak_nu, peak_power = spectral_peaks(xw, band_cycles=(lo, 0.5))
    shape_nu, shape_power = spectral_peaks(xw, band_cycles=(0.0, lo))
    significant = peak_power >= spec.noise_power * 10 ** (threshold_db / 10)
    peak_nu, peak_power = peak_nu[significant], peak_power[significant]
    in_band = peak_nu >= lo
    if single:
        if not in_band.any():
            return []
        top = peak_nu[in_band][0]
        order = [i for i in np.argsort(-power, kind="stable") if abs(nu[i] - top) <= half_lobe][:1]
    else:
        order = np.argsort(-power, kind="stable")
    chosen = []
    for i in order:
        if snr[i] < threshold_db:
            break
        if not decidable[i]:
            continue  # too few cycles over this blob to tell a tag from the blob's shape
        own = np.abs(peak_nu - nu[i]) <= half_lobe
        if not (own & in_band).any():
            continue  # no spectral peak here: leakage of a line elsewhere
        j = np.flatnonzero(own & in_band)[0]  # the strongest peak within the resolution
        if shape_leakage(peak_nu[j], peak_power[j], shape_nu, shape_power):
            continue  # a ripple on the skirt of the blob's outline, not a tag
        if any(abs(nu[i] - nu[j]) < 2 * half_lobe for j in chosen):
            continue  # inside a stronger tag's main lobe: its leakage, not a tag
        if harmonic_source(nu[i], peak_nu[~own], peak_power[~own], power[i],
                           half_lobe) is not None:
            continue  # a harmonic (or its alias) of a stronger line
        chosen.append(i)
    return [(ids[i], float(freqs[i]),
             refine_peak(xw, cycles_per_row=nu[i], half_width_cycles=half_lobe) / tau,
             float(snr[i])) for i in chosen]


def resolution_cycles(window: str, samples: int) -> float:
    """The DTFT's resolution on a ``samples``-row profile: half the window's main lobe,
    ``main_lobe_bins/(2N)`` cycles/row (Hann: 2/N)."""
    return WINDOWS[window].main_lobe_bins / (2 * samples)


def shape_leakage(nu: float, power: float, shape_nu, shape_power) -> bool:
    """Whether a spectral peak at ``nu`` (cycles/row) of ``power`` (``|X|²``) lies under the
    leakage of the profile's shape: the peaks ``shape_nu``/``shape_power`` below the decision
    floor (3/4 of a main lobe: the blob's outline, the ends of a flat panel, a light switching
    once during the readout). The shape is made of edges, and the spectrum of an edge (a step)
    falls as 1/ν² in power, so a shape peak ``(ν_s, P_s)`` leaks ``P_s·(ν_s/ν)²`` into the band;
    a peak not above that, for every shape peak, is one of its ripples."""
    shape_nu, shape_power = np.atleast_1d(shape_nu), np.atleast_1d(shape_power)
    return bool(np.any(shape_power * (shape_nu / nu) ** 2 >= power))


def harmonic_source(nu: float, peak_nu, peak_power, power: float, tolerance: float):
    """The strongest of ``peak_nu`` (stronger than ``power``) whose 2nd–7th harmonic, folded into
    [0, 0.5] cycles/row by the row sampling, lies within ``tolerance`` of ``nu``; else ``None``."""
    for p, pw in zip(np.atleast_1d(peak_nu), np.atleast_1d(peak_power), strict=True):
        if pw <= power:
            break  # strongest first
        if np.any(np.abs(fold(np.asarray(HARMONIC_ORDERS) * p) - nu) <= tolerance):
            return float(p)
    return None


@dataclass(frozen=True)
class _Region:
    """One region's pixels for the ``cfar`` rule: ``pixels``/``background`` (image orientation),
    the removal, the readout axis, its profile's length, its blob (or ``None``) and the region's
    first row along the readout axis."""

    pixels: np.ndarray
    background: np.ndarray | None
    removal: str
    axis: int
    samples: int
    blob: Blob | None = None
    start: int = 0

    def _rows_first(self, a):
        return None if a is None else (a if self.axis == 0 else a.T)

    def mask(self) -> np.ndarray | None:
        """The blob's filled mask over the region, rows first (N, W) (``None`` without a
        blob): the region's rows run past the blob's along the readout axis."""
        if self.blob is None:
            return None
        mask = self._rows_first(np.asarray(self.blob.mask, dtype=bool))
        x0, y0 = self.blob.bbox_px[:2]
        offset = (y0 if self.axis == 0 else x0) - self.start
        out = np.zeros((self.samples, mask.shape[1]), dtype=bool)
        lo, hi = max(offset, 0), min(offset + mask.shape[0], self.samples)
        if hi > lo:
            out[lo:hi] = mask[lo - offset:hi - offset]
        return out

    def outline(self) -> np.ndarray | None:
        """The blob's width (px) per region row (zero outside it), ``None`` without a blob.

        Its filled mask's pixels per row, where they follow a smooth outline: nine rows in ten
        within :data:`OUTLINE_TOLERANCE_PX` of the chord of a fitted ellipse (a disc's image; a
        panel's constant width fits it too), whose square is a quadratic in the row, so the fit
        is linear least squares on the squared widths. Where a dim edge falls below the
        threshold in the dark bands, the mask's width steps with the bands and would take the
        tone in: the fitted chord is used instead.
        """
        mask = self.mask()
        if mask is None or not mask.any():
            return None
        counts = mask.sum(axis=1).astype(np.float64)
        rows = np.arange(counts.size) + 0.5
        lit = counts > 0
        if lit.sum() < 4:
            return counts  # too few rows for a fitted outline to tell anything apart
        quad = np.polynomial.polynomial.polyfit(rows[lit], counts[lit] ** 2, 2)
        smooth = np.sqrt(np.clip(np.polynomial.polynomial.polyval(rows, quad), 0.0, None))
        smooth[~lit] = 0.0
        # Digitisation puts a disc's tip rows several px off any smooth chord; band steps move
        # many rows: the 90th percentile of the deviation tells them apart.
        deviation = np.percentile(np.abs(smooth - counts)[lit], 90)
        return counts if deviation <= OUTLINE_TOLERANCE_PX else smooth

    def strips(self, count: int):
        """``count`` column strips of the region: their row profiles (K, N) (the region
        profile's background removal), widths (K,) px and nuisance outlines (the mask's pixels
        per row in each, or ``None``); ``None`` where they do not line up with the region's
        profile (rows without pixels)."""
        sig = self._rows_first(np.asarray(self.pixels, dtype=np.float64))
        bg = self._rows_first(None if self.background is None
                              else np.asarray(self.background, dtype=np.float64))
        if sig.shape[0] != self.samples or not np.all(np.isfinite(sig)):
            return None
        edges = np.linspace(0, sig.shape[1], count + 1).round().astype(int)
        widths = np.diff(edges)
        if self.removal == "division":
            num = np.add.reduceat(sig, edges[:-1], axis=1)
            den = np.add.reduceat(bg, edges[:-1], axis=1)
            if not np.all(np.isfinite(den)):
                return None
            prof = num / np.maximum(den, 1e-12)
        else:
            if self.removal != "none":
                sig = remove_background(sig, bg, method=self.removal, readout_axis=0)
            prof = np.add.reduceat(sig, edges[:-1], axis=1) / widths
        mask = self.mask()
        outlines = ([None] * count if mask is None else
                    list(np.add.reduceat(mask.astype(np.float64), edges[:-1], axis=1).T))
        return prof.T, widths.astype(np.float64), outlines


def _decide_cfar(raw, detrended, region: _Region, *, ids, freqs, timing, window, degree, single,
                 false_alarm, tolerance, min_periods, tested=None):
    """(led_id, frequency_hz, peak_frequency_hz, snr_db, fields) of the tags the ``cfar`` rule
    finds in one region's profile ``raw`` (see :mod:`.tone` for the test and its checks).

    Candidates are tested in order of p-value; each must pass ``false_alarm/C`` and every check:
    its least-squares frequency within ``tolerance``·f + 3σ of it and nearest to it among the
    candidates, harmonics no larger than the fundamental, no stronger line at a sub-harmonic
    (whose harmonic it would be, folded by the row sampling), the band phase straight across
    the column strips, and (``roi="frame"``) outside a chosen tag's main lobe. ``single``: the
    first that passes is the region's one id. ``tested`` (``{led_id: None}``) receives every
    tested candidate's p-value.
    """
    tau = timing.row_time_s
    n = raw.size
    nu = freqs * tau
    count = min(MAX_STRIPS, region.pixels.shape[1 - region.axis] // 2)
    strips = region.strips(count) if count >= 2 else None
    base = nuisance(n, degree=degree, outline=region.outline())
    level = candidate_level(false_alarm, len(freqs))
    lo = max(min_periods / n, tau / timing.frame_period_s)
    if n - base.shape[1] - 2 < 2:
        return []  # no degrees of freedom left for the fundamental's test
    model = ToneModel(raw, base)
    strip_models = (None if strips is None else
                    [ToneModel(y, nuisance(n, degree=degree, outline=o))
                     for y, o in zip(strips[0], strips[2], strict=True)])
    # A line that Eq. 3.6 puts below the windowed spectrum's floor (+ MIN_SNR_DB) is not a
    # tag's fundamental, whatever the least squares say: against the strips' noise any
    # structure the columns share is significant (another tag's aliased harmonic in frame mode).
    # The test (its stated rate) is against the noise the strips do not share; the line must
    # also stand above the residual's spectral floor (broadband structure along the rows, which
    # the strips share: a mains or dimmer waveform, a lit edge), at FLOOR_LEVEL. The cheap gates
    # come first: a candidate below them needs no fits (unless its p-value is asked for).
    snr = analyze(detrended, row_time_s=tau, candidates_hz=freqs, window=window).snr_db
    noise, fits = {}, {}
    for i in np.flatnonzero(nu >= lo):
        if snr[i] < MIN_SNR_DB and tested is None:
            continue
        plain = model.fit(float(nu[i]))
        if strip_models is None:
            noise[i], fits[i] = None, plain
        elif _above_floor(plain) or tested is not None:
            noise[i] = strip_noise(strip_models, strips[1], cycles_per_row=float(nu[i]))
            fits[i] = replace(model.fit(float(nu[i]), noise=noise[i], floor=False),
                              floor_p_value=plain.floor_p_value)
        else:
            continue
        if tested is not None:
            tested[ids[i]] = fits[i].p_value
    order = sorted((i for i in fits if fits[i].p_value <= level
                    and _above_floor(fits[i]) and snr[i] >= MIN_SNR_DB),
                   key=lambda i: (fits[i].p_value, -fits[i].statistic))
    chosen = []
    for i in order:
        # The strongest line within three bins beyond the tolerance: a line at another
        # frequency that leaks into the candidate is found where it is.
        span = tolerance * nu[i] + 3 / n
        fit = fit_frequency(model, cycles_per_row=float(nu[i]), span_cycles=span, noise=noise[i])
        sigma = frequency_crb(fit)
        offset = abs(fit.cycles_per_row - nu[i])
        if offset > tolerance * nu[i] + 3 * sigma or offset > span - 0.05 / n:
            continue  # another frequency (or a best fit at the search's edge: a line beyond it)
        if int(np.argmin(np.abs(nu - fit.cycles_per_row))) != i:
            continue  # nearer another candidate
        if any(h > fit.amplitude + 3 * fit.amplitude_sigma for h in fit.harmonic_amplitudes):
            continue  # harmonics above the fundamental: no pulse train's
        if _subharmonic(model, fit, level=level, lo=lo, noise=noise[i]):
            continue  # the harmonic of a stronger line below it
        if any(abs(fit.cycles_per_row - c.cycles_per_row) < 2 / n for _, c, _, _ in chosen):
            continue  # inside a chosen tag's main lobe
        coherence = None
        if strip_models is not None:
            # At the candidate's frequency, where the strips were just fitted for their noise.
            coherence = column_coherence(strip_models, cycles_per_row=float(nu[i]),
                                         phase_rad=fits[i].phase_rad)
            if (coherence is not None and coherence.p_value < COHERENCE_LEVEL
                    and coherence.in_phase_share < MIN_COHERENCE):
                continue  # band phase varies across the blob: texture, not a tag
        chosen.append((i, fit, sigma, coherence))
        if single:
            break
    return [(ids[i], float(freqs[i]), fit.cycles_per_row / tau, float(snr[i]),
             {"decision": "cfar", "p_value": min(1.0, fits[i].p_value * len(freqs)),
              "frequency_sigma_hz": sigma / tau,
              "coherence": None if coh is None else coh.in_phase_share})
            for i, fit, sigma, coh in chosen]


def _above_floor(fit) -> bool:
    """Whether a fit passes the spectral-floor check (a profile too short for a floor does)."""
    return fit.floor_p_value is None or fit.floor_p_value <= FLOOR_LEVEL


def _subharmonic(model, fit, *, level, lo, noise) -> bool:
    """Whether a line at ν/h or its folded alias ((m ± ν)/h, h = 2, 3) is significant at
    ``level`` and stronger than ``fit``'s tone at ν: then ν is that line's harmonic."""
    nu = fit.cycles_per_row
    for h in (2, 3):
        for m in range(h):
            for s in ((m + nu) / h, (m - nu) / h):
                if not lo <= s < 0.5 or abs(s - nu) < 1 / model.samples:
                    continue
                sub = model.fit(s, noise=noise, floor=False)
                if sub.p_value <= level and sub.amplitude > fit.amplitude:
                    return True
    return False
