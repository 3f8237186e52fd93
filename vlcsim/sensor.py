"""Camera sensor model: linear radiance → photons → electrons → noise → ISO gain → ADC → encoding.

Radiometry (the one place where the unit conversion is defined; ``docs/sensor.md`` repeats it)
------------------------------------------------------------------------------------------------
The renderer's output is Mitsuba radiance: each RGB channel ``c`` of a pixel is the radiance
``L_c`` (W·sr⁻¹·m⁻²) carried by that channel's band, averaged over the row's exposure window
(the scene's emitter values are read in that unit). The lens turns it into sensor-plane
irradiance and, over the exposure time ``t``, into radiant exposure (thesis Eq. 2.2–2.3)::

    H_c = q · L_c · t / N²            (J·m⁻²)
    q   = (π/4) · T · v(θ) · cos⁴θ

with the f-number ``N``, lens transmittance ``T``, the optical vignetting ``v(θ)`` (1 on axis,
``vignetting_corner`` at the image corner, quadratic in the image radius) and the natural
fall-off ``cos⁴θ``, where θ is the angle between the pixel's ray and the optical axis from the
pinhole intrinsics: ``tan²θ = ((u − cx)/fx)² + ((v − cy)/fy)²`` at pixel centre (u, v). The mean
number of photons a pixel of area ``A = pixel_pitch_m²`` collects, and the mean number of
photo-electrons, are::

    n_photons,c = H_c · A · λ_c / (h · c₀)      n_e,c = QE_c · n_photons,c

with one representative wavelength per channel, :data:`CHANNEL_WAVELENGTHS_M` (R 610 nm,
G 540 nm, B 465 nm; photon energies 2.03, 2.30, 2.67 eV) and the preset's band-averaged
quantum efficiency ``QE_c``. A single-channel (H×W) radiance is a monochrome sensor with the
green channel's wavelength and QE.

Electronics (EMVA 1288 linear model and beyond)
-----------------------------------------------
Per pixel: ``λ = n_e·max(1 + PRNU map, 0) + I_dark·t`` → shot noise (exact Poisson; Gaussian with
the same mean and variance above :data:`GAUSSIAN_SHOT_MIN_E` electrons) → full-well clip → + read noise
+ DSNU map + row offset (new every frame) + column offset (fixed) → ``DN = K·e + black``
with ``K = K_base·ISO/ISO_base`` → round and clip to ``[0, 2**bits − 1]``. PRNU, DSNU and
column maps are fixed by ``sensor_seed`` (default: derived from the camera name); every
temporal draw comes from ``numpy.random.Generator(SFC64(seed))`` (raw words turned into normals
and Poisson counts by :func:`_standard_normal` and :func:`_poisson_small`, exact and 3× faster
than numpy's samplers). Every source can be switched off with :class:`NoiseSwitches`.

Output encoding: ``x = (DN − black)/(white − black)`` clipped to [0, 1], then
``"gamma"`` ``V = V_max·x^(1/γ)`` (Eq. 2.1, γ = 2.2), ``"srgb"`` the sRGB OETF (colour-science),
``"linear"`` ``V = V_max·x``, or ``"raw"`` (the DN themselves); ``V_max = 2**bit_depth_out − 1``.
"""

from __future__ import annotations

import functools
import math
import zlib
from dataclasses import asdict, dataclass, field, fields

import numpy as np
from scipy import constants, stats

from vlcsim.camera import CHANNEL_WAVELENGTHS_M, CameraPreset
from vlcsim.errors import ParameterError, check_choice, check_int, check_positive

#: Mean electron count from which shot noise is drawn as a Gaussian with the Poisson's mean and
#: variance (skewness 1/√λ ≤ 0.2) instead of numpy's Poisson sampler (5–10× slower per sample);
#: the same split as ISETCam's ``noiseShot`` (``poissonCriterion = 25``).
GAUSSIAN_SHOT_MIN_E = 25.0
#: Output encodings of :func:`apply_sensor`.
OUTPUTS = ("gamma", "srgb", "linear", "raw")
_GREEN = 1


@dataclass(frozen=True)
class NoiseSwitches:
    """Which noise sources are on (all by default). ``dark_current`` also removes dark signal."""

    shot: bool = True
    dark_current: bool = True
    read: bool = True
    row: bool = True
    column: bool = True
    prnu: bool = True
    dsnu: bool = True
    quantization: bool = True

    @classmethod
    def off(cls) -> NoiseSwitches:
        """Every source off: the noiseless, unquantized mean response."""
        return cls(**{f.name: False for f in fields(cls)})

    @classmethod
    def only(cls, *names: str) -> NoiseSwitches:
        """Only the named sources on, e.g. ``NoiseSwitches.only("row")``."""
        known = [f.name for f in fields(cls)]
        for n in names:
            check_choice("noise source", n, known)
        return cls(**{k: k in names for k in known})


@dataclass(frozen=True)
class SensorOutput:
    """One sensor frame.

    Attributes
    ----------
    image : numpy.ndarray
        Encoded output, uint8 or uint16, H×W or H×W×3 (``raw_dn`` when ``output="raw"``).
    raw_dn : numpy.ndarray
        ADC output (DN): uint16 when quantized, else float32. H×W mosaic when ``bayer``.
    electrons : numpy.ndarray
        Read-out charge per pixel (e⁻, float32): shot-noisy signal clipped at the full well plus
        read, row, column and DSNU noise, so ``raw_dn = clip(round(K·electrons + black))``.
    gain_dn_per_e : float
        System gain K used (DN/e⁻).
    """

    image: np.ndarray
    raw_dn: np.ndarray
    electrons: np.ndarray
    camera: str
    exposure_s: float
    iso: float
    gain_dn_per_e: float
    black_level_dn: float
    white_level_dn: int
    seed: int
    sensor_seed: int
    output: str
    bit_depth_out: int
    gamma: float
    bayer: bool
    noise: NoiseSwitches = field(default_factory=NoiseSwitches)

    @property
    def metadata(self) -> dict:
        """The parameters used, as a JSON-ready dict."""
        d = {f.name: getattr(self, f.name) for f in fields(self)
             if f.name not in ("image", "raw_dn", "electrons")}
        d["noise"] = asdict(self.noise)
        return d


def lens_falloff(camera: CameraPreset) -> np.ndarray:
    """Relative illumination ``v(θ)·cos⁴θ`` per pixel (H×W float32, 1 on the optical axis)."""
    u = (np.arange(camera.width, dtype=np.float64) - camera.cx_px) / camera.fx_px
    v = (np.arange(camera.height, dtype=np.float64) - camera.cy_px) / camera.fy_px
    tan2 = v[:, None] ** 2 + u[None, :] ** 2
    cos4 = 1.0 / (1.0 + tan2) ** 2
    corner = (0.5 * camera.width / camera.fx_px) ** 2 + (0.5 * camera.height / camera.fy_px) ** 2
    vignetting = 1.0 - (1.0 - camera.vignetting_corner) * tan2 / corner
    return (cos4 * np.clip(vignetting, 0.0, 1.0)).astype(np.float32)


def photons_per_radiance(camera: CameraPreset, exposure_s: float) -> np.ndarray:
    """On-axis photons per pixel per unit radiance, per R, G, B channel (photons/(W·sr⁻¹·m⁻²)).

    ``(π/4)·T·t/N² · A · λ_c/(h·c₀)``; multiply by :func:`lens_falloff` off axis.
    """
    exposure_s = check_positive("exposure_s", exposure_s, "s")
    geometry = (np.pi / 4) * camera.lens_transmittance * exposure_s / camera.f_number ** 2
    energy_j = constants.h * constants.c / np.asarray(CHANNEL_WAVELENGTHS_M)
    return geometry * camera.pixel_area_m2 / energy_j


def radiance_to_photons(radiance, *, camera: CameraPreset, exposure_s: float,
                        falloff: bool = True) -> np.ndarray:
    """Mean photons per pixel (float32, same shape as ``radiance``: H×W×3 RGB or H×W mono).

    ``falloff=False`` drops ``v(θ)·cos⁴θ`` (a flat field stays flat).
    """
    radiance = _check_image("radiance", radiance, camera)
    _check_values("radiance", radiance)
    scale = photons_per_radiance(camera, exposure_s).astype(np.float32)
    photons = radiance * (scale if radiance.ndim == 3 else scale[_GREEN])
    if falloff:
        f = _lens_falloff(camera)
        photons *= f[..., None] if photons.ndim == 3 else f
    return photons


def apply_sensor(radiance, *, camera: CameraPreset, exposure_s: float | None = None,
                 iso: float | None = None, seed: int = 0, noise: NoiseSwitches | None = None,
                 output: str = "gamma", bit_depth_out: int = 8, gamma: float = 2.2,
                 sensor_seed: int | None = None, bayer: bool = False,
                 falloff: bool = True) -> SensorOutput:
    """Turn rendered linear radiance into a camera image.

    Parameters
    ----------
    radiance : array_like
        float32 linear radiance (W·sr⁻¹·m⁻² per channel, see the module docstring), H×W×3 or
        H×W, matching ``camera.height``×``camera.width``.
    camera : CameraPreset
        Intrinsics and sensor parameters (use ``preset.scaled(w)`` for small renders).
    exposure_s : float, optional
        Exposure time (s); default ``camera.exposure_s``.
    iso : float, optional
        ISO speed; default ``camera.base_iso``. Sets K = K_base·iso/base_iso.
    seed : int
        Seed of the temporal noise (shot, read, row); same seed ⇒ identical bytes.
    noise : NoiseSwitches, optional
        Sources to include; ``None`` means all (``NoiseSwitches.off()`` for none).
    output : {"gamma", "srgb", "linear", "raw"}
        Encoding of ``image``.
    bit_depth_out : {8, 16}
        Bits of ``image`` (ignored for ``"raw"``).
    gamma : float
        γ of the ``"gamma"`` encoding (Eq. 2.1).
    sensor_seed : int, optional
        Seed of the fixed-pattern maps (PRNU, DSNU, columns); default from the camera name.
    bayer : bool
        Sample one colour per pixel through ``camera.bayer_pattern`` and demosaic (OpenCV).
    falloff : bool
        Apply the ``v(θ)·cos⁴θ`` lens fall-off.
    """
    options = _check_options(camera, exposure_s, iso, seed, noise, output, bit_depth_out, gamma,
                             sensor_seed, bayer)
    radiance = _check_image("radiance", radiance, camera)
    _check_values("radiance", radiance)
    scale = photons_per_radiance(camera, options["exposure_s"]).astype(np.float32)
    return _expose(radiance, scale, falloff=falloff, **options)


def expose_photons(photons, *, camera: CameraPreset, exposure_s: float | None = None,
                   iso: float | None = None, seed: int = 0, noise: NoiseSwitches | None = None,
                   output: str = "gamma", bit_depth_out: int = 8, gamma: float = 2.2,
                   sensor_seed: int | None = None, bayer: bool = False) -> SensorOutput:
    """The sensor from mean photons per pixel on (the EMVA 1288 input ``μ_p``) to the image.

    Same parameters as :func:`apply_sensor`, with ``photons`` (H×W×3 or H×W, photons per pixel
    over the exposure, lens fall-off included if wanted) in place of radiance. ``exposure_s``
    only sets the dark signal here.
    """
    options = _check_options(camera, exposure_s, iso, seed, noise, output, bit_depth_out, gamma,
                             sensor_seed, bayer)
    photons = _check_image("photons", photons, camera)
    _check_values("photons", photons)
    return _expose(photons, np.ones(3, np.float32), falloff=False, **options)


def _check_options(camera, exposure_s, iso, seed, noise, output, bit_depth_out, gamma,
                   sensor_seed, bayer) -> dict:
    """Validated keyword arguments of :func:`_expose` (defaults filled from the camera)."""
    if not isinstance(camera, CameraPreset):
        raise ParameterError("camera", camera, "a CameraPreset (vlcsim.camera.get_preset)")
    exposure_s = check_positive("exposure_s",
                                camera.exposure_s if exposure_s is None else exposure_s, "s")
    iso = check_positive("iso", camera.base_iso if iso is None else iso)
    seed = check_int("seed", seed, 0)
    sensor_seed = _default_sensor_seed(camera) if sensor_seed is None else sensor_seed
    sensor_seed = check_int("sensor_seed", sensor_seed, 0)
    noise = NoiseSwitches() if noise is None else noise
    if not isinstance(noise, NoiseSwitches):
        raise ParameterError("noise", noise, "a NoiseSwitches or None")
    check_choice("output", output, OUTPUTS)
    bit_depth_out = check_int("bit_depth_out", bit_depth_out, 8, 16)
    check_choice("bit_depth_out", bit_depth_out, (8, 16))
    gamma = check_positive("gamma", gamma)
    if bayer and not noise.quantization:
        raise ParameterError("noise.quantization", False,
                             "True when bayer=True (OpenCV demosaics integer raw only)")
    return dict(camera=camera, exposure_s=exposure_s, iso=iso, seed=seed, noise=noise,
                output=output, bit_depth_out=bit_depth_out, gamma=gamma,
                sensor_seed=sensor_seed, bayer=bool(bayer))


def _expose(source: np.ndarray, factor: np.ndarray, *, camera, exposure_s, iso, seed, noise,
            output, bit_depth_out, gamma, sensor_seed, bayer, falloff) -> SensorOutput:
    """The pipeline on validated input: ``photons = source · factor[channel]`` (· fall-off).

    Works in blocks of rows of about :data:`_BLOCK_SAMPLES` samples (they stay in the CPU
    cache), with preallocated float32 scratch buffers: the same numbers in the same order for a
    given seed, whatever the image.
    """
    height, width = camera.height, camera.width
    mono = source.ndim == 2
    if bayer and mono:
        raise ParameterError("radiance", f"shape {source.shape}", "H×W×3 when bayer=True")
    shape = (height, width) if (mono or bayer) else (height, width, 3)
    qe = np.asarray(camera.quantum_efficiency, dtype=np.float32) * factor
    if mono:
        qe = qe[_GREEN]
    gain_map = _gain_map(camera, sensor_seed, shape, noise.prnu, falloff)
    offset_map = _offset_map(camera, sensor_seed, shape, noise.dsnu, noise.column)
    dark_e = camera.dark_current_e_per_s * exposure_s if noise.dark_current else 0.0
    gain = camera.gain_dn_per_e(iso)
    white = camera.white_level_dn
    read_e = camera.read_noise_e if noise.read else 0.0

    # SFC64: the fastest of numpy's bit generators (raw 64-bit words for the samplers below)
    rng = np.random.Generator(np.random.SFC64(seed))
    row_e = None
    if noise.row and camera.row_noise_e > 0:
        row_e = rng.standard_normal(height, dtype=np.float32) * np.float32(camera.row_noise_e)
        row_e = row_e[:, None, None] if len(shape) == 3 else row_e[:, None]
    electrons = np.empty(shape, np.float32)
    raw_dn = np.empty(shape, np.uint16 if noise.quantization else np.float32)
    encode_now = noise.quantization and not bayer and output != "raw"
    lut = _lut(output, camera.black_level_dn, white, bit_depth_out, gamma) if encode_now else None
    image = np.empty(shape, lut.dtype) if encode_now else None
    per_row = width * (1 if len(shape) == 2 else 3)
    block = max(2, (_BLOCK_SAMPLES // per_row) // 2 * 2)  # even: Bayer blocks start on row 0
    lam_buf = np.empty(block * per_row, np.float32)
    z_buf = np.empty(block * per_row, np.float32)
    offset = np.float32(camera.black_level_dn + (0.5 if noise.quantization else 0.0))
    for r0 in range(0, height, block):
        rows = slice(r0, r0 + block)
        charge = electrons[rows]
        lam = lam_buf[:charge.size].reshape(charge.shape)
        if bayer:
            _mosaic(source[rows], qe, camera.bayer_pattern, out=lam)
        else:
            np.multiply(source[rows], qe, out=lam)
        if gain_map is not None:
            lam *= gain_map[rows]
        if dark_e > 0:
            lam += np.float32(dark_e)
        _charge(lam, z_buf[:charge.size], rng, out=charge, full_well_e=camera.full_well_e,
                read_e=read_e, shot=noise.shot)
        if offset_map is not None:
            charge += offset_map[rows]
        if row_e is not None:
            charge += row_e[rows]
        dn = np.multiply(charge, np.float32(gain), out=lam)
        # +0.5 then truncation (the cast below) rounds to the nearest DN
        dn += offset
        np.clip(dn, 0, white, out=dn)
        raw_dn[rows] = dn
        if encode_now:
            np.take(lut, raw_dn[rows], out=image[rows])

    if image is None:
        planar = raw_dn
        if bayer:
            import cv2

            planar = cv2.cvtColor(raw_dn, _OPENCV_DEMOSAIC[camera.bayer_pattern])
        image = _encode(planar, output=output, black=camera.black_level_dn, white=white,
                        bits=bit_depth_out, gamma=gamma)
    return SensorOutput(image=image, raw_dn=raw_dn, electrons=electrons, camera=camera.name,
                        exposure_s=exposure_s, iso=iso, gain_dn_per_e=gain,
                        black_level_dn=camera.black_level_dn, white_level_dn=white, seed=seed,
                        sensor_seed=sensor_seed, output=output, bit_depth_out=bit_depth_out,
                        gamma=gamma, bayer=bayer, noise=noise)


def _mosaic(rgb: np.ndarray, qe: np.ndarray, pattern: str, *, out: np.ndarray) -> None:
    """``out = rgb[..., channel] · qe[channel]`` through a Bayer pattern (block starts on row 0)."""
    for i, name in enumerate(pattern):
        dy, dx, c = i // 2, i % 2, _CFA_CHANNEL[name]
        np.multiply(rgb[dy::2, dx::2, c], qe[c], out=out[dy::2, dx::2])


def _charge(lam: np.ndarray, z: np.ndarray, rng: np.random.Generator, *, out: np.ndarray,
            full_well_e: float, read_e: float, shot: bool) -> None:
    """Read-out charge (e⁻) into ``out``: shot noise, full-well clip, read noise.

    ``z`` is scratch of ``lam.size`` float32. Three regimes, chosen by λ alone (so each draw has
    its exact distribution): λ < GAUSSIAN_SHOT_MIN_E: exact Poisson (:func:`_poisson_small`),
    then read noise; the bulk: one normal draw with variance λ + σ_read² (shot and read noise
    together; the full well is > 6σ away); within 6√FW of the full well: Gaussian shot noise,
    clip at the full well, then read noise.
    """
    flat, o = lam.reshape(-1), out.reshape(-1)
    _standard_normal(rng, out=z)
    read = np.float32(read_e)
    full = np.float32(full_well_e)
    if not shot:
        np.minimum(flat, full, out=o)
        z *= read
        o += z
        return
    lo, hi = flat.min(), flat.max()
    if hi < GAUSSIAN_SHOT_MIN_E:  # all Poisson (dark frames): no Gaussian pass
        _poisson_small(flat, rng, out=o)
        z *= read
        o += z
        return
    np.add(flat, read * read, out=o)
    np.sqrt(o, out=o)
    o *= z
    o += flat
    if lo < GAUSSIAN_SHOT_MIN_E:
        low = np.flatnonzero(flat < GAUSSIAN_SHOT_MIN_E)
        counts = _poisson_small(flat[low], rng)
        counts += read * z[low]  # z[low] is unused so far: an independent read-noise draw
        o[low] = counts
    near_full = full_well_e - 6.0 * np.sqrt(full_well_e)
    if hi >= near_full:
        high = np.flatnonzero(flat >= near_full)
        lam_high = flat[high]
        signal = lam_high + np.sqrt(lam_high) * z[high]
        np.clip(signal, 0, full, out=signal)
        fresh = np.empty(high.size, np.float32)
        _standard_normal(rng, out=fresh)
        fresh *= read
        o[high] = signal + fresh


def _standard_normal(rng: np.random.Generator, *, out: np.ndarray) -> None:
    """Fill float32 ``out`` with independent standard normals (Box–Muller on raw 64-bit words).

    Why not ``rng.standard_normal``: numpy's float32 ziggurat costs ~8.5 ns per draw here, the
    largest single cost of the sensor; Box–Muller on numpy's SIMD float32 ``log``/``sqrt``/
    ``cos``/``sin`` costs ~3.3 ns. It is an exact transform of two uniforms: one 64-bit word
    gives a 40-bit radius uniform ``u₁ = (k + ½)·2⁻⁴⁰`` and a 24-bit angle ``θ = 2π·l·2⁻²⁴``
    (exact in float32), then ``√(−2 ln u₁)·(cos θ, sin θ)``, two independent normals. The
    discreteness is below float32 resolution except the tail, cut at √(82 ln 2) = 7.54σ
    (P(|z| > 7.54) = 5·10⁻¹⁴: one sample in 800 full-resolution RGB frames).
    tests/test_sensor.py checks it against scipy.stats.norm.
    """
    n = out.size
    h = (n + 1) // 2
    w = rng.bit_generator.random_raw(h)
    radius = (w >> np.uint64(24)).view(np.int64).astype(np.float32)
    radius += np.float32(0.5)
    radius *= np.float32(2.0 ** -40)
    np.log(radius, out=radius)
    radius *= np.float32(-2.0)
    np.sqrt(radius, out=radius)
    theta = (w & np.uint64(0xFFFFFF)).view(np.int64).astype(np.float32)
    theta *= np.float32(2 * np.pi / 2 ** 24)
    np.cos(theta, out=out[:h])
    out[:h] *= radius
    np.sin(theta[:n - h], out=out[h:])
    out[h:] *= radius[:n - h]


#: Grid step δ of the tabulated Poisson means (λ = m·δ + r, 0 ≤ r < δ) and the alias columns.
_POISSON_STEP = 1 / 16
_ALIAS_BITS = 7
_ALIAS_COLUMNS = 1 << _ALIAS_BITS  # k = 0…127: P(X ≥ 128 | λ ≤ 25) < 10⁻⁴⁰
_ACCEPT_BITS = 53  # the alias acceptance uniform: bits 11…63 of the word
_SIEVE_MASK = 0b1111 << _ALIAS_BITS  # bits 7…10: first 4 bits of the remainder's uniform
#: Samples per block of the pipeline: its int64 temporaries (512 KiB) stay in the L2 cache.
_BLOCK_SAMPLES = 2 ** 16


def _poisson_small(lam: np.ndarray, rng: np.random.Generator, *,
                   out: np.ndarray | None = None) -> np.ndarray:
    """Exact Poisson draws (float32 counts) for 0 ≤ λ < :data:`GAUSSIAN_SHOT_MIN_E`.

    Why not ``rng.poisson``: numpy's sampler costs 35–130 ns per draw for these means (a
    sequential multiplication method below 10, PTRS rejection above), 5–10× the rest of the
    pipeline. This one costs ~10 ns and one 64-bit word per draw, and is exact by construction:
    ``Poisson(λ) = Poisson(m·δ) + Poisson(r)`` (independent sum) with ``m = ⌊λ/δ⌋``, δ = 1/16.

    - ``Poisson(m·δ)``: Walker's alias method on the table of :func:`_poisson_alias_table`
      (scipy's pmf quantized to multiples of 2⁻⁶⁰): column ``j`` from bits 0–6 of the word,
      acceptance uniform from bits 11–63.
    - ``Poisson(r)``, r < δ: inversion of a uniform ``V`` whose first 4 bits are bits 7–10 of
      the same word. ``V < 15/16 ≤ e^{−δ} ≤ P(0)`` gives 0 at once; the other 1/16 get 53 more
      bits and the exact inversion ``X = min{k : 1 − V > P(X > k)}`` with the tail from
      :func:`_poisson_tail`.

    tests/test_sensor.py checks the table against scipy.stats.poisson and the draws by χ².
    """
    if out is None:
        out = np.empty(lam.size, np.float32)
    table = _poisson_alias_table()
    w = rng.bit_generator.random_raw(lam.size)
    wi = w.view(np.int64)
    m = np.multiply(lam, np.float32(1 / _POISSON_STEP)).astype(np.int32)  # ⌊λ/δ⌋ (exact)
    pending = np.flatnonzero(np.bitwise_and(wi, _SIEVE_MASK) == _SIEVE_MASK)
    column = wi & (_ALIAS_COLUMNS - 1)
    index = m.astype(np.int64)
    index <<= _ALIAS_BITS
    index |= column
    packed = table.take(index)
    # accept ⇔ u < prob with u = w >> 11 and packed = prob·2¹¹ + alias (alias < 2¹¹)
    w |= np.uint64(2 ** (64 - _ACCEPT_BITS) - 1)
    accept = w < packed
    packed &= np.uint64(_ALIAS_COLUMNS - 1)
    np.copyto(packed, column, casting="unsafe", where=accept)
    out[...] = packed
    if pending.size:
        r = lam[pending].astype(np.float64) - m[pending] * _POISSON_STEP  # exact, in [0, δ)
        more_bits = rng.bit_generator.random_raw(pending.size) >> np.uint64(64 - _ACCEPT_BITS)
        survival = (2.0 ** _ACCEPT_BITS - more_bits) * 2.0 ** -(_ACCEPT_BITS + 4)  # 1 − V
        more = survival <= -np.expm1(-r)  # P(Poisson(r) > 0)
        k = 1
        while True:
            pending, survival, r = pending[more], survival[more], r[more]
            if not pending.size:
                break
            out[pending] += 1
            more = survival <= _poisson_tail(k, r)
            k += 1
    return out


def _poisson_tail(k: int, r: np.ndarray) -> np.ndarray:
    """``P(Poisson(r) > k) = e^{−r}·r^{k+1}·Σ_{i≥0} r^i/(k+1+i)!`` for 0 ≤ r < δ, k ≥ 1.

    Horner with 10 terms (ratio ≤ r/(k+2) < 1/48: float64 precision), ~1 ns per element
    where ``scipy.special.gammainc(k + 1, r)`` costs ~55 ns; it runs for ~3 % of the draws.
    """
    s = np.ones_like(r)
    for i in range(10, 0, -1):
        s *= r
        s *= 1.0 / (k + 1 + i)
        s += 1.0
    return np.exp(-r) * r ** (k + 1) * (s / math.factorial(k + 1))


@functools.cache
def _poisson_alias_table() -> np.ndarray:
    """Walker alias tables of Poisson(m·δ), m = 0…⌊25/δ⌋−1, flattened, packed in uint64.

    Row m is scipy.stats.poisson.pmf(0…127, m·δ) quantized to integers summing to 2⁶⁰
    (rounding error ≤ 2⁻⁶⁰ per value, the rounding remainder on the mode), split by Vose's
    algorithm in exact integer arithmetic into 128 columns of capacity 2⁵³; cell ``j`` keeps
    ``j`` when the acceptance uniform ``u < prob`` and gives ``alias`` otherwise, stored as
    ``prob·2¹¹ + alias`` (a full cell as ``0·2¹¹ + j``). Built once per process (~40 ms).
    """
    rows = int(round(GAUSSIAN_SHOT_MIN_E / _POISSON_STEP))
    total, capacity = 1 << (_ACCEPT_BITS + _ALIAS_BITS), 1 << _ACCEPT_BITS
    k = np.arange(_ALIAS_COLUMNS)
    table = np.empty((rows, _ALIAS_COLUMNS), np.uint64)
    for m in range(rows):
        pmf = stats.poisson.pmf(k, m * _POISSON_STEP)
        q = [int(v) for v in np.round(pmf * float(total))]
        q[int(np.argmax(pmf))] += total - sum(q)
        small = [i for i in range(_ALIAS_COLUMNS) if q[i] < capacity]
        large = [i for i in range(_ALIAS_COLUMNS) if q[i] >= capacity]
        packed = list(range(_ALIAS_COLUMNS))  # full cells: always their own index
        while small and large:
            s, g = small.pop(), large[-1]
            packed[s] = (q[s] << (64 - _ACCEPT_BITS)) | g
            q[g] -= capacity - q[s]
            if q[g] < capacity:
                small.append(large.pop())
        table[m] = packed
    table = table.reshape(-1)
    table.setflags(write=False)
    return table


@functools.lru_cache(maxsize=8)
def _lens_falloff(camera: CameraPreset) -> np.ndarray:
    f = lens_falloff(camera)
    f.setflags(write=False)
    return f


@functools.lru_cache(maxsize=2)
def _gain_map(camera: CameraPreset, sensor_seed: int, shape: tuple, prnu: bool,
              falloff: bool) -> np.ndarray | None:
    """Per-pixel gain: PRNU ``max(1 + σ·z, 0)`` (fixed by the sensor seed) times the fall-off."""
    g = None
    if prnu and camera.prnu > 0:
        g = _fixed_normal(sensor_seed, 0, shape)
        g *= np.float32(camera.prnu)
        g += np.float32(1.0)
        np.maximum(g, 0, out=g)  # a pixel's gain is >= 0 (binds only for PRNU >~ 0.2)
    if falloff:
        f = _lens_falloff(camera)
        f = f[..., None] if len(shape) == 3 else f
        g = np.broadcast_to(f, shape).astype(np.float32) if g is None else g * f
    if g is not None:
        g.setflags(write=False)
    return g


@functools.lru_cache(maxsize=2)
def _offset_map(camera: CameraPreset, sensor_seed: int, shape: tuple, dsnu: bool,
                column: bool) -> np.ndarray | None:
    """Fixed offsets (e⁻): DSNU per pixel plus column fixed-pattern noise."""
    m = None
    if dsnu and camera.dsnu_e > 0:
        m = _fixed_normal(sensor_seed, 1, shape)
        m *= np.float32(camera.dsnu_e)
    if column and camera.column_fpn_e > 0:
        col = _fixed_normal(sensor_seed, 2, (shape[1],)) * np.float32(camera.column_fpn_e)
        col = col[None, :, None] if len(shape) == 3 else col[None, :]
        m = np.broadcast_to(col, shape).astype(np.float32) if m is None else m + col
    if m is not None:
        m.setflags(write=False)
    return m


def _fixed_normal(sensor_seed: int, stream: int, shape: tuple) -> np.ndarray:
    """Standard normal map of one fixed-pattern stream (0 PRNU, 1 DSNU, 2 columns)."""
    return np.random.default_rng([sensor_seed, 1288, stream]).standard_normal(
        shape, dtype=np.float32)


def _encode(raw_dn: np.ndarray, *, output: str, black: float, white: int, bits: int,
            gamma: float) -> np.ndarray:
    """Encode DN to the output code values (uint8/uint16); integer DN go through a lookup table."""
    if output == "raw":
        return raw_dn if raw_dn.dtype == np.uint16 else np.round(raw_dn).astype(np.uint16)
    if raw_dn.dtype == np.uint16:
        return _lut(output, black, white, bits, gamma)[raw_dn]
    encoded = encode_linear(_normalize(raw_dn, black, white), output=output, gamma=gamma)
    return np.round((2 ** bits - 1) * encoded).astype(np.uint8 if bits == 8 else np.uint16)


@functools.lru_cache(maxsize=16)
def _lut(output: str, black: float, white: int, bits: int, gamma: float) -> np.ndarray:
    x = _normalize(np.arange(white + 1, dtype=np.float64), black, white)
    lut = np.round((2 ** bits - 1) * encode_linear(x, output=output, gamma=gamma))
    lut = lut.astype(np.uint8 if bits == 8 else np.uint16)
    lut.setflags(write=False)
    return lut


def _normalize(dn: np.ndarray, black: float, white: int) -> np.ndarray:
    return np.clip((dn - black) / (white - black), 0.0, 1.0)


def encode_linear(x, *, output: str = "gamma", gamma: float = 2.2) -> np.ndarray:
    """Encode linear values in [0, 1]: ``x**(1/γ)`` (Eq. 2.1), the sRGB OETF or identity."""
    check_choice("output", output, ("gamma", "srgb", "linear"))
    x = np.asarray(x, dtype=np.float64)
    if output == "gamma":
        return x ** (1.0 / gamma)
    if output == "srgb":
        import colour

        return colour.cctf_encoding(x, function="sRGB")
    return x


def decode_image(image, *, output: str = "gamma", gamma: float = 2.2) -> np.ndarray:
    """Inverse of the encoding: linear values in [0, 1] from uint8/uint16 code values."""
    check_choice("output", output, ("gamma", "srgb", "linear"))
    image = np.asarray(image)
    v = image.astype(np.float64) / np.iinfo(image.dtype).max
    if output == "gamma":
        return v ** gamma
    if output == "srgb":
        import colour

        return colour.cctf_decoding(v, function="sRGB")
    return v


_CFA_CHANNEL = {"R": 0, "G": 1, "B": 2}
# OpenCV names a Bayer layout by the 2×2 block starting at the second row and column
# (``COLOR_BayerBG2RGB`` demosaics an RGGB sensor); checked by tests/test_sensor.py.
_OPENCV_DEMOSAIC = {"RGGB": 46, "BGGR": 48, "GRBG": 49, "GBRG": 47}


def _default_sensor_seed(camera: CameraPreset) -> int:
    return zlib.crc32(camera.name.encode())


def _check_image(name: str, a, camera: CameraPreset) -> np.ndarray:
    a = np.asarray(a, dtype=np.float32)
    if a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if not (a.ndim == 2 or (a.ndim == 3 and a.shape[2] == 3)):
        raise ParameterError(name, f"array of shape {a.shape}", "H×W or H×W×3")
    if a.shape[:2] != (camera.height, camera.width):
        raise ParameterError(name, f"array of shape {a.shape}",
                             f"{camera.height}×{camera.width} (camera '{camera.name}'; use "
                             "camera.scaled(width, height))")
    return a


def _check_values(name: str, a: np.ndarray) -> None:
    """Finite and >= 0, checked with two reductions (no temporary arrays)."""
    lo, hi = a.min(), a.max()
    if not (lo >= 0 and np.isfinite(hi)):
        raise ParameterError(name, f"values in [{lo}, {hi}]", "finite values >= 0")
