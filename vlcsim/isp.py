"""The phone's image signal processor: raw DN → the 8-bit picture a phone saves, and its files.

Pipeline (:func:`develop`), after :func:`vlcsim.sensor.apply_sensor` (``output="raw"``):

1. **demosaic** an H×W Bayer mosaic (OpenCV on the integer DN: ``"bilinear"`` or the
   edge-aware ``"ea"``; the pattern names the top-left 2×2 block, as ``vlcsim.sensor.cfa``);
2. **black pedestal**: ``x = (DN − black)/(white − black)`` (relative linear signal, may go
   below 0 with noise);
3. **white balance** gains per channel, then the **colour matrix** (3×3, applied as
   ``rgb_out = M · rgb_in``; rows summing to 1 keep neutrals neutral), then a digital
   ``exposure_gain``, then the per-channel ``black_offset`` (the black the ISP leaves: a phone's
   tinted black, relative linear units);
4. **denoise** in the linear domain (``"gaussian"``: a pixel-integrated Gaussian of
   ``denoise_sigma_px``; ``"bilateral"``: OpenCV's bilateral filter with that spatial σ and a
   range σ of ``denoise_range`` in relative linear units; ``"none"``);
5. **tone curve** (:class:`ToneCurve`) to display values in [0, 1], × 255;
6. **sharpen** (unsharp mask on the display values: ``y + amount·(y − G_σ * y)``);
7. **dither** (``"rpdf"``: uniform noise of one code width added before rounding, where the
   value is inside (0, 255); ``"none"``), then round and clip to uint8. :func:`encode_jpeg` then
   writes the JPEG (Pillow, libjpeg's quality scale and chroma subsampling).

Why dither: the raw DN are integers, and near black a few DN steps are all the noise there is,
so without dither the 8-bit code is a step function of a handful of levels and the dark-patch
std jumps with ``exposure_gain``. Rectangular dither of one code width (non-subtractive,
Schuchman's condition) makes the mean code equal to the value before rounding, E[code] = y, and
adds frac(y)·(1 − frac(y)) to its variance, so both are continuous in every ISP parameter
(measured: ``docs/optics_isp.md`` §Phone ISP).

Files (:func:`write_raw`, :func:`write_jpeg`): a DNG-like raw is a 16-bit PNG of the mosaic plus
a JSON sidecar (``<name>.json``: black/white level, CFA pattern, white-balance gains, colour
matrix, camera metadata); the phone's output is the JPEG. Both are written atomically.
"""

from __future__ import annotations

import io
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from vlcsim.errors import ParameterError, check_choice, check_int, check_non_negative, check_positive

#: Demosaicing methods (OpenCV colour-conversion codes on uint16 mosaics).
DEMOSAIC_METHODS = ("bilinear", "ea")
#: Denoising methods of :func:`develop`.
DENOISE_METHODS = ("none", "gaussian", "bilateral")
#: Dither before the 8-bit rounding (:func:`develop`).
DITHER_METHODS = ("none", "rpdf")
#: JPEG chroma subsampling names → Pillow's ``subsampling`` argument.
SUBSAMPLING = {"4:4:4": 0, "4:2:2": 1, "4:2:0": 2}
_PATTERNS = ("RGGB", "BGGR", "GRBG", "GBRG")


@dataclass(frozen=True)
class ToneCurve:
    """An invertible tone curve with a toe and a shoulder, [0, 1] → [0, 1]::

        T(x) = [ (1 + c^a) · x^a / (x^a + c^a) ]^(1/γ)        T⁻¹(y) = c · (y^γ / (1 + c^a − y^γ))^(1/a)

    ``gamma`` γ is the display gamma; ``power`` a sets the toe: near black ``T ∝ x^(a/γ)``, so
    ``a > γ`` crushes the shadows (slope 0 at black, sensor noise there is compressed), ``a = γ``
    is linear there and ``a < γ`` lifts them (as a pure gamma does); ``knee`` c (relative linear
    level) sets the shoulder that rolls highlights off (``None``: no shoulder, ``T = x^(a/γ)``).
    T(0) = 0 and T(1) = 1 always.
    """

    gamma: float = 2.2
    power: float = 2.2
    knee: float | None = None

    def __post_init__(self):
        check_positive("gamma", self.gamma)
        check_positive("power", self.power)
        if self.knee is not None:
            check_positive("knee", self.knee)

    def __call__(self, x) -> np.ndarray:
        x = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)
        xa = x ** self.power
        if self.knee is None:
            t = xa
        else:
            ca = self.knee ** self.power
            t = (1 + ca) * xa / (xa + ca)
        return t ** (1 / self.gamma)

    def inverse(self, y) -> np.ndarray:
        """T⁻¹ on [0, 1] (closed form)."""
        t = np.clip(np.asarray(y, dtype=np.float64), 0.0, 1.0) ** self.gamma
        if self.knee is None:
            return t ** (1 / self.power)
        ca = self.knee ** self.power
        return self.knee * (t / (1 + ca - t)) ** (1 / self.power)


@dataclass(frozen=True)
class IspSettings:
    """Settings of :func:`develop` and the JPEG encoder (units in the names or below).

    Attributes
    ----------
    wb_gains : tuple of 3 float
        White-balance multipliers of R, G, B (relative linear signal).
    ccm : tuple of 3 tuples
        Colour matrix (3×3, row-major), ``rgb_out = M · rgb_in``.
    exposure_gain : float
        Digital gain on the relative linear signal before the tone curve.
    tone : ToneCurve
        Display tone curve.
    black_offset : tuple of 3 float
        Relative linear level added per channel before the tone curve (the ISP's residual black:
        a positive G offset gives the green-tinted black of the Lumia's JPEGs).
    denoise, denoise_sigma_px, denoise_range : str, float, float
        Linear-domain denoiser (:data:`DENOISE_METHODS`), its spatial σ (px) and, for the
        bilateral filter, its range σ (relative linear units).
    sharpen_amount, sharpen_sigma_px : float
        Unsharp mask: amount (0 = off) and blur σ (px).
    dither : str
        :data:`DITHER_METHODS`: ``"rpdf"`` adds uniform noise in [−½, ½) code before rounding
        (values at or beyond 0 and 255 are left alone, so black and clipped whites stay exact).
    demosaic : str
        :data:`DEMOSAIC_METHODS`.
    jpeg_quality : int
        libjpeg quality 1–100 (Pillow).
    chroma_subsampling : str
        ``"4:4:4"``, ``"4:2:2"`` or ``"4:2:0"``.
    source : str
        Where the numbers come from.
    """

    wb_gains: tuple = (1.0, 1.0, 1.0)
    ccm: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    exposure_gain: float = 1.0
    tone: ToneCurve = field(default_factory=ToneCurve)
    black_offset: tuple = (0.0, 0.0, 0.0)
    denoise: str = "none"
    denoise_sigma_px: float = 1.0
    denoise_range: float = 0.05
    sharpen_amount: float = 0.0
    sharpen_sigma_px: float = 1.0
    dither: str = "none"
    demosaic: str = "bilinear"
    jpeg_quality: int = 95
    chroma_subsampling: str = "4:2:0"
    source: str = ""

    def __post_init__(self):
        wb = tuple(float(g) for g in np.ravel(self.wb_gains))
        if len(wb) != 3 or min(wb) <= 0:
            raise ParameterError("wb_gains", self.wb_gains, "three positive gains (R, G, B)")
        ccm = np.asarray(self.ccm, dtype=np.float64)
        if ccm.shape != (3, 3) or not np.all(np.isfinite(ccm)):
            raise ParameterError("ccm", self.ccm, "a finite 3×3 matrix")
        off = tuple(float(p) for p in np.ravel(self.black_offset))
        if len(off) != 3 or not all(np.isfinite(off)):
            raise ParameterError("black_offset", self.black_offset, "three levels (R, G, B)")
        object.__setattr__(self, "wb_gains", wb)
        object.__setattr__(self, "ccm", tuple(tuple(float(v) for v in row) for row in ccm))
        object.__setattr__(self, "black_offset", off)
        check_positive("exposure_gain", self.exposure_gain)
        if not isinstance(self.tone, ToneCurve):
            raise ParameterError("tone", self.tone, "a ToneCurve")
        check_choice("denoise", self.denoise, DENOISE_METHODS)
        check_positive("denoise_sigma_px", self.denoise_sigma_px, "px")
        check_positive("denoise_range", self.denoise_range)
        check_non_negative("sharpen_amount", self.sharpen_amount)
        check_positive("sharpen_sigma_px", self.sharpen_sigma_px, "px")
        check_choice("dither", self.dither, DITHER_METHODS)
        check_choice("demosaic", self.demosaic, DEMOSAIC_METHODS)
        object.__setattr__(self, "jpeg_quality", check_int("jpeg_quality", self.jpeg_quality, 1, 100))
        check_choice("chroma_subsampling", self.chroma_subsampling, tuple(SUBSAMPLING))

    def colour(self, x) -> np.ndarray:
        """White balance, colour matrix × exposure gain and black offset on relative linear RGB
        (…, 3), in ``x``'s floating dtype: what :func:`develop` applies before its denoiser and
        tone curve."""
        x = np.asarray(x)
        dtype = x.dtype if x.dtype.kind == "f" else np.dtype(np.float64)
        x = x.astype(dtype, copy=False) * np.asarray(self.wb_gains, dtype)
        m = np.asarray(self.ccm, dtype) * dtype.type(self.exposure_gain)
        return x @ m.T + np.asarray(self.black_offset, dtype)

    def to_dict(self) -> dict:
        """Plain-dict form (for sidecars and ``--json``)."""
        d = asdict(self)
        d["ccm"] = [list(r) for r in self.ccm]
        return d


def demosaic(raw, pattern: str, *, method: str = "bilinear") -> np.ndarray:
    """H×W×3 from an H×W integer mosaic whose top-left 2×2 block is ``pattern`` (OpenCV)."""
    import cv2

    check_choice("bayer_pattern", pattern, _PATTERNS)
    check_choice("demosaic", method, DEMOSAIC_METHODS)
    raw = np.asarray(raw)
    if raw.ndim != 2 or raw.dtype not in (np.uint8, np.uint16):
        raise ParameterError("raw", f"{raw.dtype} array of shape {raw.shape}",
                             "an H×W uint8/uint16 mosaic")
    suffix = "_EA" if method == "ea" else ""
    return cv2.cvtColor(raw, getattr(cv2, f"COLOR_Bayer{pattern}2RGB{suffix}"))


def _gaussian_blur(image: np.ndarray, sigma_px: float) -> np.ndarray:
    import cv2

    from vlcsim.optics import gaussian_kernel_1d

    k = gaussian_kernel_1d(sigma_px).astype(np.float32)
    return cv2.sepFilter2D(image.astype(np.float32), cv2.CV_32F, k, k,
                           borderType=cv2.BORDER_REFLECT)


def denoise_std_factor(sigma_px: float) -> float:
    """Factor by which the ``"gaussian"`` denoiser scales the std of white noise: ``√Σk²``."""
    from vlcsim.optics import gaussian_kernel_1d

    return float(np.sum(gaussian_kernel_1d(sigma_px) ** 2))


def _dither_rng(raw: np.ndarray, seed: int | None) -> np.random.Generator:
    """The dither's generator: ``seed``, else one drawn from the raw data (CRC-32), so a frame
    develops the same every time and distinct frames get independent dither."""
    import zlib

    if seed is None:
        seed = zlib.crc32(np.ascontiguousarray(raw).view(np.uint8).ravel())
    return np.random.default_rng(check_int("dither_seed", seed, 0))


def develop(raw, *, settings: IspSettings, black_level_dn: float, white_level_dn: float,
            bayer_pattern: str | None = None, dither_seed: int | None = None) -> np.ndarray:
    """The phone's 8-bit RGB picture (H×W×3 uint8) from raw DN.

    Parameters
    ----------
    raw : array (H, W) or (H, W, 3)
        ADC output (DN): a Bayer mosaic (needs ``bayer_pattern``) or planar RGB.
    settings : IspSettings
    black_level_dn, white_level_dn : float
        The sensor's black level and white level (DN), e.g. from ``SensorOutput``.
    bayer_pattern : str, optional
        CFA layout of a mosaic (``"RGGB"`` …).
    dither_seed : int, optional
        Seed of the ``"rpdf"`` dither (default: one drawn from ``raw``'s bytes).
    """
    import cv2

    if not isinstance(settings, IspSettings):
        raise ParameterError("settings", settings, "an IspSettings")
    raw = np.asarray(raw)
    black = float(black_level_dn)
    span = check_positive("white_level_dn − black_level_dn", float(white_level_dn) - black, "DN")
    if raw.ndim == 2:
        if bayer_pattern is None:
            raise ParameterError("bayer_pattern", None, "the CFA pattern of an H×W mosaic")
        rgb = demosaic(raw, bayer_pattern, method=settings.demosaic)
    elif raw.ndim == 3 and raw.shape[2] == 3:
        rgb = raw
    else:
        raise ParameterError("raw", f"shape {raw.shape}", "H×W (mosaic) or H×W×3")
    x = settings.colour((rgb.astype(np.float32) - np.float32(black)) / np.float32(span))
    if settings.denoise == "gaussian":
        x = _gaussian_blur(x, settings.denoise_sigma_px)
    elif settings.denoise == "bilateral":
        d = int(2 * np.ceil(2 * settings.denoise_sigma_px) + 1)
        x = cv2.bilateralFilter(np.ascontiguousarray(x, np.float32), d, settings.denoise_range,
                                settings.denoise_sigma_px, borderType=cv2.BORDER_REFLECT)
    y = settings.tone(x) * 255.0
    if settings.sharpen_amount > 0:
        y = y + settings.sharpen_amount * (y - _gaussian_blur(y, settings.sharpen_sigma_px))
    if settings.dither == "rpdf":
        u = _dither_rng(raw, dither_seed).random(y.shape, dtype=np.float32) - np.float32(0.5)
        u[(y <= 0) | (y >= 255)] = 0
        y += u
    return np.clip(np.rint(y), 0, 255).astype(np.uint8)


def _check_rgb8(image) -> np.ndarray:
    image = np.asarray(image)
    if image.dtype != np.uint8 or not (image.ndim == 2 or (image.ndim == 3 and image.shape[2] == 3)):
        raise ParameterError("image", f"{image.dtype} array of shape {image.shape}",
                             "H×W or H×W×3 uint8")
    return image


def encode_jpeg(image, *, quality: int = 95, subsampling: str = "4:2:0") -> bytes:
    """JPEG bytes of an 8-bit RGB (or gray) image (Pillow / libjpeg, baseline, optimized)."""
    from PIL import Image

    image = _check_rgb8(image)
    quality = check_int("jpeg_quality", quality, 1, 100)
    check_choice("chroma_subsampling", subsampling, tuple(SUBSAMPLING))
    buf = io.BytesIO()
    try:
        Image.fromarray(image).save(buf, format="JPEG", quality=quality,
                                    subsampling=SUBSAMPLING[subsampling], optimize=True)
    except OSError:
        # Pillow sizes libjpeg's buffer for optimized Huffman tables at one byte per pixel below
        # quality 95; a very noisy frame compresses to more ("Suspension not allowed here").
        # Standard tables give the same decoded pixels (Huffman coding is lossless), bigger file.
        buf = io.BytesIO()
        Image.fromarray(image).save(buf, format="JPEG", quality=quality,
                                    subsampling=SUBSAMPLING[subsampling])
    return buf.getvalue()


def decode_jpeg(data: bytes) -> np.ndarray:
    """The decoded array (RGB uint8) of JPEG bytes, as a viewer (OpenCV/libjpeg) reads the file."""
    import cv2

    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ParameterError("jpeg", f"{len(data)} bytes", "a decodable JPEG")
    return image[..., ::-1] if image.ndim == 3 else image


def phone_jpeg(raw, *, settings: IspSettings, black_level_dn: float, white_level_dn: float,
               bayer_pattern: str | None = None,
               dither_seed: int | None = None) -> tuple[bytes, np.ndarray]:
    """:func:`develop` then :func:`encode_jpeg` with the settings' quality: (bytes, decoded)."""
    rgb = develop(raw, settings=settings, black_level_dn=black_level_dn,
                  white_level_dn=white_level_dn, bayer_pattern=bayer_pattern,
                  dither_seed=dither_seed)
    data = encode_jpeg(rgb, quality=settings.jpeg_quality, subsampling=settings.chroma_subsampling)
    return data, decode_jpeg(data)


def write_jpeg(path, image, *, quality: int = 95, subsampling: str = "4:2:0") -> Path:
    """Write :func:`encode_jpeg`'s bytes to ``path`` atomically."""
    from vlcsim.io import atomic_path

    data = encode_jpeg(image, quality=quality, subsampling=subsampling)
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def sidecar_path(path) -> Path:
    """The JSON sidecar of a raw PNG: ``frame.png`` → ``frame.json``."""
    return Path(path).with_suffix(".json")


def write_raw(path, raw, *, black_level_dn: float, white_level_dn: float,
              bayer_pattern: str | None = None, metadata: dict | None = None) -> Path:
    """A DNG-like raw: 16-bit PNG of the mosaic (or planar RGB) plus a JSON sidecar.

    The sidecar holds ``black_level_dn``, ``white_level_dn``, ``cfa_pattern`` (``None`` for
    planar RGB) and the caller's ``metadata`` (camera, exposure, ISO, white balance …).
    """
    from vlcsim.io import atomic_path, write_png

    raw = np.asarray(raw)
    if raw.dtype != np.uint16:
        if not np.issubdtype(raw.dtype, np.integer) or raw.min() < 0 or raw.max() > 65535:
            raise ParameterError("raw", str(raw.dtype), "uint16 DN (or integers in 0…65535)")
        raw = raw.astype(np.uint16)
    if raw.ndim == 2 and bayer_pattern is None:
        raise ParameterError("bayer_pattern", None, "the CFA pattern of an H×W mosaic")
    if bayer_pattern is not None:
        check_choice("bayer_pattern", bayer_pattern, _PATTERNS)
    side = {"format": "vlcsim-raw-1", "width": int(raw.shape[1]), "height": int(raw.shape[0]),
            "black_level_dn": float(black_level_dn), "white_level_dn": float(white_level_dn),
            "cfa_pattern": bayer_pattern if raw.ndim == 2 else None, **(metadata or {})}
    text = json.dumps(side, indent=2, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o))
    with atomic_path(sidecar_path(path)) as tmp:
        tmp.write_text(text + "\n")
        write_png(path, raw)
    return Path(path)


def read_raw(path) -> tuple[np.ndarray, dict]:
    """``(raw, sidecar)`` written by :func:`write_raw`."""
    from vlcsim.io import read_image, read_input_text

    side = sidecar_path(path)
    if not side.exists():
        raise ParameterError("raw", str(path), f"a raw PNG with its sidecar {side.name}")
    text = read_input_text(side, kind="json", name="raw sidecar")  # never /dev/zero or a FIFO
    try:
        meta = json.loads(text)
    except (ValueError, RecursionError) as err:
        raise ParameterError("raw sidecar", str(side), f"a JSON sidecar ({err})") from None
    if not isinstance(meta, dict):
        raise ParameterError("raw sidecar", str(side), "a JSON object")
    return read_image(path, name="raw"), meta


#: Neutral settings: no colour change and a linear tone curve (``ToneCurve()``: toe power = γ,
#: no shoulder, so ``T(x) = x``), q = 95: the raw signal, developed and JPEG-encoded as it is.
NEUTRAL = IspSettings(source="neutral: identity white balance, colour matrix and tone curve "
                             "(linear)")
#: The sensor's ``"gamma"`` output as a phone ISP: no colour change, display encoding
#: ``x^(1/2.2)`` (toe power 1, no shoulder), q = 95. A phone's JPEG is display-referred: in a
#: linear 8-bit JPEG a dim LED is a few codes, and its bands are rounded away.
GAMMA = IspSettings(tone=ToneCurve(gamma=2.2, power=1.0),
                    source="gamma: identity white balance and colour matrix, display γ = 2.2")

#: Per-camera ISP settings; ``lumia1020`` is calibrated on the two Luxapose photos by
#: ``experiments/compare_real.py --calibrate`` (each value's fit: ``docs/optics_isp.md``
#: §``ISP_PRESETS["lumia1020"]``).
ISP_PRESETS: dict[str, IspSettings] = {
    "neutral": NEUTRAL,
    "gamma": GAMMA,
    "lumia1020": IspSettings(
        wb_gains=(0.986, 1.0, 1.5799), exposure_gain=14.75,
        tone=ToneCurve(gamma=2.2, power=3.661, knee=0.9418),
        black_offset=(-0.0356, 0.0341, 0.0057), denoise="none", sharpen_amount=0.0,
        dither="rpdf", demosaic="bilinear", jpeg_quality=95, chroma_subsampling="4:2:0",
        source="calibrated on the Luxapose Lumia 1020 photos (small_blob.jpg, "
               "2014-02-27--18-15-03-62.jpg) by experiments/compare_real.py --calibrate"),
}


def get_isp(name: str) -> IspSettings:
    """Look up an ISP preset by name (a clear error lists the known names)."""
    if name not in ISP_PRESETS:
        raise ParameterError("isp", name, "one of " + ", ".join(sorted(ISP_PRESETS)))
    return ISP_PRESETS[name]
