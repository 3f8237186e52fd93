"""Background removal and the 1-D row profile (thesis §3.5, Eq. 3.7–3.9, Algorithm 1).

A frame is ``p = b·(ρ + s)``: the scene's reflectance ``b`` times the light (ambient ρ plus the
tag's rolling-shutter pattern ``s``). A background frame ``p0 = b·ρ0`` (long exposure, no bands)
gives ``p/p0 = ρ/ρ0 + s/ρ0`` (Eq. 3.9): the reflectance cancels. ``log`` does the same as a
subtraction of logarithms. Gamma encoding ``V ∝ p^(1/γ)`` is multiplicative too, so division also
works on 8-bit sRGB/gamma frames without linearising.

Baselines (``method=``): ``none``; ``subtraction`` of a multi-frame average (ByteLight: pass the
average of several frames, :func:`average_frames`, as ``background``); ``highpass``, a linear
high-pass along the readout axis (the frame minus its Gaussian low-pass), which needs no background.

Then (Algorithm 1, steps 4–5) :func:`profile` takes the mean across the non-readout axis and
:func:`detrend` subtracts a least-squares polynomial.
"""

from __future__ import annotations

import numpy as np
import scipy.ndimage

from vlcsim.errors import ParameterError, check_choice, check_int, check_positive

#: Floor (in image units) that keeps divisions and logarithms finite in black pixels.
EPS = 1e-3


def to_gray(image) -> np.ndarray:
    """Luma (Rec. 601 weights, as OpenCV's RGB→gray) of an H×W or H×W×3 image, float32."""
    image = np.asarray(image)
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim == 2:
        return image.astype(np.float32, copy=False)
    if image.ndim == 3 and image.shape[2] in (3, 4):
        import cv2

        rgb = np.ascontiguousarray(image[..., :3])
        if rgb.dtype not in (np.uint8, np.uint16, np.float32):
            rgb = rgb.astype(np.float32)
        return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32, copy=False)
    raise ParameterError("image", f"array of shape {image.shape}", "H×W or H×W×3")


def average_frames(frames) -> np.ndarray:
    """Pixel mean of a sequence of frames (ByteLight's background), float32 gray."""
    frames = [to_gray(f) for f in frames]
    if not frames:
        raise ParameterError("frames", "[]", "at least one frame")
    return np.mean(np.stack(frames), axis=0, dtype=np.float64).astype(np.float32)


def align_ecc(moving, reference, *, motion: str = "euclidean", iterations: int = 100,
              eps: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Warp ``moving`` onto ``reference`` with OpenCV's ECC (Evangelidis & Psarakis 2008).

    The one-time alignment of Algorithm 1 step 3, for a background frame taken after the camera
    moved. ``motion`` is ``translation``, ``euclidean``, ``affine`` or ``homography``. Returns
    ``(aligned float32 gray, warp matrix)``; pixels with no source are NaN (drop them later).
    A registration that fails (no convergence, a featureless frame) is a one-line
    :class:`ParameterError` naming ``align``.
    """
    import cv2

    motions = {"translation": cv2.MOTION_TRANSLATION, "euclidean": cv2.MOTION_EUCLIDEAN,
               "affine": cv2.MOTION_AFFINE, "homography": cv2.MOTION_HOMOGRAPHY}
    check_choice("motion", motion, sorted(motions))
    mov, ref = to_gray(moving), to_gray(reference)
    if mov.shape != ref.shape:
        raise ParameterError("background", f"shape {mov.shape}", f"the frame's shape {ref.shape}")
    warp = np.eye(3 if motion == "homography" else 2, 3, dtype=np.float32)
    criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, iterations, eps)
    # ECC maximises a correlation that is invariant to gain and offset, so the long-exposure
    # background and the banded frame can be compared directly; log compresses bright LEDs.
    try:
        _, warp = cv2.findTransformECC(np.log(ref + 1.0), np.log(mov + 1.0), warp,
                                       motions[motion], criteria, None, 5)
    except cv2.error as err:  # e.g. "(-7:Iterations do not converge) NaN encountered."
        reason = str(err).partition(" error: ")[2].partition(" in function")[0].strip()
        raise ParameterError("align", motion, "a background with texture that ECC can register "
                             f"onto the frame (OpenCV: {reason or 'no convergence'})") from None
    flags = cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP
    h, w = ref.shape
    warp_fn = cv2.warpPerspective if motion == "homography" else cv2.warpAffine
    aligned = warp_fn(mov, warp, (w, h), flags=flags, borderMode=cv2.BORDER_CONSTANT,
                      borderValue=np.nan)
    return aligned, warp


def _none(signal, background, axis, sigma_rows):
    return signal


def _division(signal, background, axis, sigma_rows):
    return signal / np.maximum(_need(background), EPS)


def _log(signal, background, axis, sigma_rows):
    return np.log(np.maximum(signal, EPS)) - np.log(np.maximum(_need(background), EPS))


def _subtraction(signal, background, axis, sigma_rows):
    return signal - _need(background)


def _highpass(signal, background, axis, sigma_rows):
    return signal - scipy.ndimage.gaussian_filter1d(signal, sigma_rows, axis=axis, mode="nearest")


def _need(background):
    if background is None:
        raise ParameterError("background", None, "a background frame for this method")
    return background


#: Background-removal methods: ``f(signal, background, readout_axis, sigma_rows) -> image``.
BACKGROUND_METHODS = {"none": _none, "division": _division, "log": _log,
                      "subtraction": _subtraction, "highpass": _highpass}


def remove_background(signal, background=None, *, method: str = "division",
                      readout_axis: int = 0, highpass_sigma_rows: float = 16.0) -> np.ndarray:
    """Apply a background-removal method (see module doc) to gray frames; float64 result.

    ``background`` must have the signal's shape (align it first with :func:`align_ecc`).
    ``highpass_sigma_rows`` is the width of the Gaussian low-pass that ``highpass`` subtracts
    (its gain is ½ at ``0.187/σ`` cycles per row).
    """
    check_choice("background_method", method, sorted(BACKGROUND_METHODS))
    sigma = check_positive("highpass_sigma_rows", highpass_sigma_rows, "rows")
    s = np.asarray(signal, dtype=np.float64)
    b = None if background is None else np.asarray(background, dtype=np.float64)
    if b is not None and b.shape != s.shape:
        raise ParameterError("background", f"shape {b.shape}", f"the frame's shape {s.shape}")
    return BACKGROUND_METHODS[method](s, b, readout_axis, sigma)


def profile(image, *, readout_axis: int = 0, mask=None) -> np.ndarray:
    """1-D profile along the readout axis: the mean over the other axis (NaNs ignored).

    With ``mask`` (same shape, bool), each row's mean is over its masked pixels only; rows with
    none are dropped from both ends (the mask of a blob is contiguous along the readout axis).
    """
    check_int("readout_axis", readout_axis, 0, 1)
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2:
        raise ParameterError("image", f"array of shape {img.shape}", "a 2-D gray image")
    if readout_axis == 1:
        img = img.T
        mask = None if mask is None else np.asarray(mask).T
    if mask is None:
        mask = np.isfinite(img)
    else:
        mask = np.asarray(mask, dtype=bool) & np.isfinite(img)
    counts = mask.sum(axis=1)
    sums = np.where(mask, img, 0.0).sum(axis=1)
    rows = np.flatnonzero(counts)
    if rows.size == 0:
        raise ParameterError("mask", "empty", "at least one pixel")
    sl = slice(rows[0], rows[-1] + 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = sums[sl] / counts[sl]
    # Interior rows with no pixel (a hole): interpolate so the sampling stays uniform.
    bad = ~np.isfinite(out)
    if bad.any():
        idx = np.arange(out.size)
        out[bad] = np.interp(idx[bad], idx[~bad], out[~bad])
    return out


def division_profile(signal, background, *, readout_axis: int = 0) -> np.ndarray:
    """Eq. 3.9 on row means: ``profile(signal)/profile(background)``.

    Under the model ``p = b·(ρ + s(r))``, ``p0 = b·ρ0`` (``s`` varies along the readout axis
    only) the ratio of row sums is exactly ``(ρ + s)/ρ0`` for any reflectance ``b``, as the
    per-pixel ratio is, but it does not blow up the noise of pixels where the background is
    nearly black (the detector's default for ``division``). NaN pixels (no aligned background)
    are left out of both sums.
    """
    s = np.asarray(signal, dtype=np.float64)
    b = np.asarray(_need(background), dtype=np.float64)
    if b.shape != s.shape:
        raise ParameterError("background", f"shape {b.shape}", f"the frame's shape {s.shape}")
    valid = np.isfinite(s) & np.isfinite(b)
    num = profile(np.where(valid, s, np.nan), readout_axis=readout_axis)
    den = profile(np.where(valid, b, np.nan), readout_axis=readout_axis)
    return num / np.maximum(den, EPS)


def polynomial_trend(profile_values, *, degree: int = 3, name: str = "detrend_degree"):
    """(profile, its least-squares polynomial of ``degree``) as float64 arrays."""
    y = np.asarray(profile_values, dtype=np.float64)
    degree = check_int(name, degree, 0)
    if y.ndim != 1 or y.size <= degree + 1:
        raise ParameterError("profile", f"{y.size} rows", f"more than {degree + 1} rows")
    x = np.linspace(-1.0, 1.0, y.size)
    return y, np.polynomial.Polynomial.fit(x, y, degree)(x)


def detrend(profile_values, *, degree: int = 3) -> np.ndarray:
    """The profile minus its least-squares polynomial of ``degree`` (Algorithm 1 step 5)."""
    y, trend = polynomial_trend(profile_values, degree=degree)
    return y - trend

