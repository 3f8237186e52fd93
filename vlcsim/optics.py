"""Lens optics on the optical image: PSF (Gaussian, defocus disc, Airy), distortion, veiling glare,
and charge blooming for the sensor.

Everything here acts on linear radiance arrays (H, W) or (H, W, C), float32, W·sr⁻¹·m⁻², between
the renderer and the sensor (``docs/optics_isp.md``). Image coordinates are OpenCV's (pixel
centres at integers).

PSF kernels
-----------
A kernel ``k[j, i]`` is the fraction of a point source's flux, imaged at the centre of pixel
(0, 0), that lands in pixel (j, i): the continuous PSF integrated over each pixel's area (so a
Gaussian of standard deviation σ gives a kernel of variance σ² + 1/12 per axis). Every kernel is
truncated at a stated radius and renormalized to sum to 1 (the truncated share is given in each
builder's docstring). Kernels combine by convolution (:func:`combine`).

Borders (:func:`apply_psf`): ``"reflect"`` mirrors the image about its edges (OpenCV
``BORDER_REFLECT``); for the symmetric kernels built here the light that spills past an edge
folds back in, so the total flux is conserved exactly. ``"constant"`` treats the world outside
the frame as black: the flux spilled past the edges is lost (and light from outside the field is
missing); :func:`spilled_flux` gives that loss.

Veiling glare
-------------
A share ``η`` of the flux is scattered into a wide tail (lens flare, dirt, internal reflections)::

    PSF = (1 − η)·core + η·tail,    tail(r) ∝ (1 + r²/r₀²)^(−3/2)

(a Moffat profile with β = 3/2: its encircled energy is ``1 − 1/√(1 + r²/r₀²)``, so half the
tail's flux lies within ``√3·r₀``), truncated at ``glare_extent_px`` and renormalized.

Blooming
--------
Charge above the full well is not destroyed but spills along the sensor column
(:func:`bloom_columns`, on electrons: the sensor calls it before its full-well clip).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.interpolate
import scipy.signal
import scipy.special

from vlcsim.camera import CHANNEL_WAVELENGTHS_M, CameraPreset
from vlcsim.errors import ParameterError, check_choice, check_non_negative, check_positive

#: Border handling of :func:`apply_psf`.
BORDERS = ("reflect", "constant")
#: Gaussian kernels are cut at this many σ (the dropped flux is 2·Φ(−4.5) ≈ 7e-6 per axis).
GAUSS_TRUNCATE_SIGMA = 4.5
#: Supersampling per pixel axis when a PSF without a closed-form pixel integral is integrated.
OVERSAMPLE = 9


@dataclass(frozen=True)
class Lens:
    """Optical blur, glare and distortion of a lens (lengths in image pixels).

    Attributes
    ----------
    sigma_px : float
        Standard deviation of a Gaussian blur (aberrations, sensor crosstalk), px.
    defocus_radius_px : float
        Radius of the geometric defocus disc (uniform circle of confusion), px.
    diffraction : bool
        Add the Airy pattern of ``camera.f_number`` at each channel's wavelength
        (:data:`vlcsim.camera.CHANNEL_WAVELENGTHS_M`) and ``camera.pixel_pitch_m``.
    glare_fraction : float
        Share η of the flux in the veiling-glare tail (0 = none).
    glare_radius_px : float
        Core radius r₀ of the tail ``(1 + r²/r₀²)^(−3/2)``, px.
    glare_extent_px : float
        Radius at which the tail is cut, px (its kept share is ``1 − 1/√(1 + R²/r₀²)`` before
        renormalization).
    distortion : bool
        Warp the pinhole image with ``camera.distortion`` (OpenCV's k1, k2, p1, p2, k3).
    border : {"reflect", "constant"}
        Border handling of the convolutions (see the module docstring).
    """

    sigma_px: float = 0.0
    defocus_radius_px: float = 0.0
    diffraction: bool = False
    glare_fraction: float = 0.0
    glare_radius_px: float = 4.0
    glare_extent_px: float = 64.0
    distortion: bool = True
    border: str = "reflect"

    def __post_init__(self):
        for name in ("sigma_px", "defocus_radius_px"):
            check_non_negative(name, getattr(self, name), "px")
        if not 0 <= self.glare_fraction < 1:
            raise ParameterError("glare_fraction", self.glare_fraction, "a share in [0, 1)")
        check_positive("glare_radius_px", self.glare_radius_px, "px")
        check_positive("glare_extent_px", self.glare_extent_px, "px")
        check_choice("border", self.border, BORDERS)


def gaussian_kernel_1d(sigma_px: float) -> np.ndarray:
    """Pixel-integrated Gaussian, ``Φ((j+½)/σ) − Φ((j−½)/σ)``, cut at 4.5σ and renormalized.

    σ = 0 gives the identity ``[1]``.
    """
    sigma = check_non_negative("sigma_px", sigma_px, "px")
    if sigma == 0:
        return np.ones(1)
    radius = int(np.ceil(GAUSS_TRUNCATE_SIGMA * sigma + 0.5))
    edges = (np.arange(-radius, radius + 2) - 0.5) / sigma
    k = np.diff(scipy.special.ndtr(edges))
    return k / k.sum()


def gaussian_psf(sigma_px: float) -> np.ndarray:
    """2-D pixel-integrated Gaussian kernel (outer product of :func:`gaussian_kernel_1d`)."""
    k = gaussian_kernel_1d(sigma_px)
    return np.outer(k, k)


def _radial_kernel(profile, radius_px: float, oversample: int = OVERSAMPLE) -> np.ndarray:
    """Kernel of a radial profile ``profile(r_px)``, averaged over ``oversample²`` points per pixel."""
    n = int(np.ceil(radius_px + 0.5))
    sub = (np.arange(oversample) + 0.5) / oversample - 0.5
    axis = (np.arange(-n, n + 1)[:, None] + sub[None, :]).ravel()
    r = np.hypot(axis[:, None], axis[None, :])
    values = profile(r) * (r <= radius_px)
    k = values.reshape(2 * n + 1, oversample, 2 * n + 1, oversample).sum(axis=(1, 3))
    return k / k.sum()


def defocus_psf(radius_px: float) -> np.ndarray:
    """Uniform disc (geometric circle of confusion) of ``radius_px``, pixel area integrated."""
    radius = check_non_negative("defocus_radius_px", radius_px, "px")
    if radius == 0:
        return np.ones((1, 1))
    return _radial_kernel(np.ones_like, radius)


def airy_radius_px(*, f_number: float, wavelength_m: float, pixel_pitch_m: float) -> float:
    """Radius of the Airy disc's first dark ring, ``1.22·λ·N`` (px)."""
    return 1.2196698912665045 * wavelength_m * f_number / pixel_pitch_m


def airy_psf(*, f_number: float, wavelength_m: float, pixel_pitch_m: float,
             rings: int = 6) -> np.ndarray:
    """Airy pattern ``(2·J₁(x)/x)²``, ``x = π·r/(λ·N)``, cut after ``rings`` dark rings.

    The kept share of the flux is Rayleigh's encircled energy ``1 − J₀(x)² − J₁(x)²`` at the cut
    (0.9676 for six rings, ``1 − J₀(j₁,₆)²`` with ``j₁,₆ = 19.616``) before renormalization.
    """
    f_number = check_positive("f_number", f_number)
    wavelength_m = check_positive("wavelength_m", wavelength_m, "m")
    pitch = check_positive("pixel_pitch_m", pixel_pitch_m, "m")
    scale = np.pi * pitch / (wavelength_m * f_number)  # x per pixel of radius
    cut = scipy.special.jn_zeros(1, rings)[-1] / scale

    def profile(r):
        x = np.maximum(r * scale, 1e-12)
        return (2 * scipy.special.j1(x) / x) ** 2

    return _radial_kernel(profile, cut)


def glare_psf(radius_px: float, extent_px: float) -> np.ndarray:
    """Veiling-glare tail ``(1 + r²/r₀²)^(−3/2)``, pixel-area integrated, cut at ``extent_px``."""
    r0 = check_positive("glare_radius_px", radius_px, "px")
    check_positive("glare_extent_px", extent_px, "px")
    return _radial_kernel(lambda r: (1 + (r / r0) ** 2) ** -1.5, extent_px, oversample=3)


def combine(*kernels) -> np.ndarray:
    """Convolution of kernels (each sums to 1, so the result does)."""
    out = np.ones((1, 1))
    for k in kernels:
        out = scipy.signal.fftconvolve(out, np.atleast_2d(k), mode="full")
    out = np.clip(out, 0, None)
    return out / out.sum()


def lens_psf(lens: Lens, camera: CameraPreset | None = None, channel: int = 1) -> np.ndarray:
    """The core kernel of ``lens`` (Gaussian ⊛ defocus ⊛ Airy) for one colour channel."""
    parts = [gaussian_psf(lens.sigma_px), defocus_psf(lens.defocus_radius_px)]
    if lens.diffraction:
        if camera is None:
            raise ParameterError("camera", None, "a CameraPreset (diffraction needs f-number "
                                 "and pixel pitch)")
        parts.append(airy_psf(f_number=camera.f_number, pixel_pitch_m=camera.pixel_pitch_m,
                              wavelength_m=CHANNEL_WAVELENGTHS_M[channel]))
    return combine(*parts)


def apply_psf(image, kernel, *, border: str = "reflect") -> np.ndarray:
    """Convolve each channel of a linear image with ``kernel`` (OpenCV, float32).

    A kernel that is an outer product of two 1-D kernels runs separably. See the module
    docstring for ``border``.
    """
    import cv2

    check_choice("border", border, BORDERS)
    image = np.asarray(image, dtype=np.float32)
    k = np.asarray(kernel, dtype=np.float64)
    if k.ndim != 2 or k.shape[0] % 2 == 0 or k.shape[1] % 2 == 0:
        raise ParameterError("kernel", f"shape {k.shape}", "a 2-D kernel of odd size")
    if k.size == 1:
        return image * np.float32(k[0, 0])
    if max(k.shape) // 2 >= min(image.shape[:2]):
        raise ParameterError("kernel", f"{k.shape[1]}×{k.shape[0]} px",
                             f"a kernel smaller than the {image.shape[1]}×{image.shape[0]} image")
    flag = cv2.BORDER_REFLECT if border == "reflect" else cv2.BORDER_CONSTANT
    flipped = np.ascontiguousarray(k[::-1, ::-1])  # OpenCV correlates; flip to convolve
    u, s, vt = np.linalg.svd(flipped)
    channels = [image] if image.ndim == 2 else [image[..., c] for c in range(image.shape[2])]
    out = []
    for ch in channels:
        ch = np.ascontiguousarray(ch)
        if s[1:].sum() <= 1e-9 * s[0]:  # rank one: separable
            ky, kx = u[:, 0] * np.sqrt(s[0]), vt[0] * np.sqrt(s[0])
            out.append(cv2.sepFilter2D(ch, cv2.CV_32F, kx.astype(np.float32),
                                       ky.astype(np.float32), borderType=flag))
        else:
            out.append(cv2.filter2D(ch, cv2.CV_32F, flipped.astype(np.float32), borderType=flag))
    return out[0] if image.ndim == 2 else np.stack(out, axis=-1)


def spilled_flux(image, kernel) -> float:
    """Flux (pixel sum) that a ``"constant"``-border convolution loses past the image edges."""
    image = np.asarray(image, dtype=np.float64)
    if image.ndim == 3:
        return sum(spilled_flux(image[..., c], kernel) for c in range(image.shape[2]))
    full = scipy.signal.fftconvolve(image, np.asarray(kernel, np.float64), mode="full")
    return float(full.sum() - scipy.signal.fftconvolve(image, kernel, mode="same").sum())


def distortion_map(camera: CameraPreset, *, step_px: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """``(map_x, map_y)`` for :func:`cv2.remap`: for every pixel of the distorted (real) image,
    the position in the ideal pinhole image that it sees.

    The forward model is OpenCV's (``cv2.projectPoints`` with ``camera.distortion``), so the map
    is its inverse, found per pixel by ``cv2.undistortPoints`` iterated to 1e-9 of the
    normalized coordinates. ``step_px > 1`` evaluates it every ``step_px`` pixels and
    interpolates with a bicubic spline (the map is smooth; use it for large frames).
    """
    import cv2

    step = int(step_px)
    if step < 1:
        raise ParameterError("step_px", step_px, "an integer ≥ 1")
    w, h = camera.width, camera.height
    xs = step * np.arange(-(-(w - 1) // step) + 1, dtype=np.float64)  # covers 0 … w − 1
    ys = step * np.arange(-(-(h - 1) // step) + 1, dtype=np.float64)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.stack([gx.ravel(), gy.ravel()], axis=-1)[:, None, :]
    criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-9)
    K = camera.camera_matrix
    und = cv2.undistortPoints(pts, K, np.asarray(camera.distortion, np.float64), R=None, P=K,
                              criteria=criteria).reshape(gy.shape + (2,))
    if step == 1:
        return und[..., 0].astype(np.float32), und[..., 1].astype(np.float32)
    # A bicubic spline through the coarse grid, evaluated at every pixel.
    fine_x, fine_y = np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)
    maps = [scipy.interpolate.RectBivariateSpline(ys, xs, und[..., i])(fine_y, fine_x)
            for i in (0, 1)]
    return maps[0].astype(np.float32), maps[1].astype(np.float32)


def distort_image(image, camera: CameraPreset, *, step_px: int = 1) -> np.ndarray:
    """The image a lens with ``camera.distortion`` forms of an ideal pinhole render.

    Radiance is conserved along each ray (no Jacobian factor: étendue is conserved; relative
    illumination belongs to the vignetting model). Pixels that see outside the pinhole frame
    are black.
    """
    import cv2

    image = np.asarray(image, dtype=np.float32)
    if not any(camera.distortion):
        return image.copy()
    if image.shape[:2] != (camera.height, camera.width):
        raise ParameterError("image", f"{image.shape[1]}×{image.shape[0]} px",
                             f"the camera's {camera.width}×{camera.height}")
    mx, my = distortion_map(camera, step_px=step_px)
    return cv2.remap(image, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                     borderValue=0)


def apply_optics(radiance, *, camera: CameraPreset, lens: Lens, step_px: int = 1) -> np.ndarray:
    """Distortion, then the lens PSF and the glare tail, on one linear radiance image.

    Apply it to each basis image before composing (exact), or to a composed frame (an
    approximation: ``docs/optics_isp.md`` measures its error).
    """
    if not isinstance(lens, Lens):
        raise ParameterError("lens", lens, "a vlcsim.optics.Lens")
    image = np.asarray(radiance, dtype=np.float32)
    if lens.distortion:
        image = distort_image(image, camera, step_px=step_px)
    tail = (glare_psf(lens.glare_radius_px, lens.glare_extent_px)
            if lens.glare_fraction > 0 else None)
    channels = 1 if image.ndim == 2 else image.shape[2]
    per_channel = lens.diffraction and channels > 1
    out = np.empty_like(image)
    for c in range(channels if per_channel else 1):
        k = lens_psf(lens, camera, channel=c if per_channel else 1)
        src = image[..., c] if per_channel else image
        blurred = apply_psf(src, k, border=lens.border)
        if tail is not None:
            glare = apply_psf(src, tail, border=lens.border)
            blurred = (1 - lens.glare_fraction) * blurred + lens.glare_fraction * glare
        if per_channel:
            out[..., c] = blurred
        else:
            out = blurred.astype(np.float32)
    return out


def bloom_columns(electrons, *, full_well_e: float, axis: int = 0) -> tuple[np.ndarray, float]:
    """Spill charge above the full well along the sensor columns; return (charge, lost e⁻).

    Model: each pixel keeps at most ``full_well_e``; its excess goes half towards each end of
    its column and fills the nearest pixels with room, in order (a bucket brigade: the carry
    into pixel i+1 is ``max(0, carry_i + share_i − room_i)``). Charge that reaches the end of a
    column is lost (returned as the second value); everything else is conserved exactly.
    ``axis`` is the image axis along a column (0 for a landscape sensor image).
    """
    e = np.asarray(electrons, dtype=np.float64)
    fw = check_positive("full_well_e", full_well_e, "e-")
    if axis not in (0, 1):
        raise ParameterError("axis", axis, "0 or 1")
    if e.ndim not in (2, 3):
        raise ParameterError("electrons", f"shape {e.shape}", "H×W or H×W×C")
    moved = np.moveaxis(e, axis, 0)
    excess = np.maximum(moved - fw, 0)
    held = np.minimum(moved, fw)
    lost = 0.0
    for direction in (1, -1):
        share = excess / 2
        order = range(held.shape[0]) if direction == 1 else range(held.shape[0] - 1, -1, -1)
        carry = np.zeros(held.shape[1:])
        for i in order:
            room = fw - held[i]
            take = np.minimum(room, carry)
            held[i] += take
            carry = carry - take + share[i]
        lost += float(carry.sum())
    return np.moveaxis(held, 0, axis).astype(np.float32), lost
