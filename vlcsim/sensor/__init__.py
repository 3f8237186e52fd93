"""Camera sensor model: linear radiance → photons → electrons → noise → ISO gain → ADC → encoding.

One module per concern: :mod:`~vlcsim.sensor.radiometry` (radiance → photons → electrons, lens
fall-off), :mod:`~vlcsim.sensor.electronics` (noise model, fixed-pattern maps, gain, ADC),
:mod:`~vlcsim.sensor.samplers` (the exact Poisson and normal samplers),
:mod:`~vlcsim.sensor.cfa` (Bayer mosaic and demosaic) and :mod:`~vlcsim.sensor.encoding`
(gamma, sRGB, linear, raw and their inverse). This module chains them: :func:`apply_sensor`
(radiance in) and :func:`expose_photons` (photons in).

Exposure rule: the sensor never takes the preset's exposure. A :class:`vlcsim.render.Frame`
carries its exposure (``frame.metadata["timing"]["exposure_s"]``) and is used with it; a bare
array needs ``exposure_s``. Every temporal draw comes from ``numpy.random.Generator(SFC64(seed))``;
every noise source can be switched off with :class:`NoiseSwitches`.
"""

from __future__ import annotations

import functools
import math
from dataclasses import asdict, dataclass, field, fields

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError, check_choice, check_int, check_non_negative, check_positive
from vlcsim.optics import bloom_columns
from vlcsim.render.frames import Composition
from vlcsim.sensor.cfa import demosaic, mosaic
from vlcsim.sensor.electronics import (
    collect_charge,
    default_sensor_seed,
    digitize,
    offset_map,
    prnu_map,
    row_offsets,
)
from vlcsim.sensor.encoding import OUTPUTS, decode_image, encode, encode_linear, lut
from vlcsim.sensor.radiometry import (
    GREEN,
    cached_lens_falloff,
    check_image,
    check_values,
    lens_falloff,
    photons_per_radiance,
    radiance_to_photons,
)
from vlcsim.sensor.samplers import GAUSSIAN_SHOT_MIN_E, standard_normal

__all__ = ["ENGINES", "GAUSSIAN_SHOT_MIN_E", "OUTPUTS", "NoiseSwitches", "SensorOutput", "apply_sensor",
           "decode_image", "encode_linear", "expose_photons", "lens_falloff",
           "photons_per_radiance", "radiance_to_photons"]

#: Samples per block of the pipeline: its int64 temporaries (512 KiB) stay in the L2 cache.
_BLOCK_SAMPLES = 2 ** 16
#: The sensor's implementations: the numpy reference and the fused Dr.Jit kernel.
ENGINES = ("numpy", "drjit")
#: A full well no charge reaches (blooming collects the charge unclipped first).
_NO_WELL_E = float(np.finfo(np.float32).max) / 4


@dataclass(frozen=True)
class NoiseSwitches:
    """Which noise sources are on (all by default). ``dark_current`` also removes dark signal.

    ``blooming`` (off by default: an effect, not a noise source) spills the shot-noisy charge
    above the full well along each sensor column before the full-well clip
    (:func:`vlcsim.optics.bloom_columns`, whole frame), conserving it except what leaves the
    column's ends.
    """

    shot: bool = True
    dark_current: bool = True
    read: bool = True
    row: bool = True
    column: bool = True
    prnu: bool = True
    dsnu: bool = True
    quantization: bool = True
    blooming: bool = False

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
    engine : str
        The implementation that made it (:data:`ENGINES`).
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
    engine: str = "numpy"

    @property
    def metadata(self) -> dict:
        """The parameters used, as a JSON-ready dict."""
        d = {f.name: getattr(self, f.name) for f in fields(self)
             if f.name not in ("image", "raw_dn", "electrons")}
        d["noise"] = asdict(self.noise)
        return d


def apply_sensor(radiance, *, camera: CameraPreset, exposure_s: float | None = None,
                 iso: float | None = None, seed: int = 0, noise: NoiseSwitches | None = None,
                 output: str = "gamma", bit_depth_out: int = 8, gamma: float = 2.2,
                 sensor_seed: int | None = None, bayer: bool = False,
                 falloff: bool = True, engine: str = "numpy",
                 origin_px: tuple[int, int] | None = None) -> SensorOutput:
    """Turn rendered linear radiance into a camera image.

    Parameters
    ----------
    radiance : vlcsim.render.Frame, vlcsim.render.Composition or array_like
        A rendered frame (its radiance and its exposure ``metadata["timing"]["exposure_s"]``),
        a basis with its LED weights (composed inside the kernel with ``engine="drjit"``),
        or float32 linear radiance (W·sr⁻¹·m⁻² per channel, see
        :mod:`vlcsim.sensor.radiometry`), H×W×3 or H×W, matching ``camera.height``×``camera.width``.
    camera : CameraPreset
        Intrinsics and sensor parameters (the preset the frame was rendered with; use
        ``preset.scaled(w)`` for small renders).
    exposure_s : float, optional
        Exposure time (s) of a bare array: required there; the sensor integrates
        ``camera.integration_time_s(exposure_s)`` (the request rounded to whole rows where the
        camera does). With a Frame, leave it out (or pass the exposure it was rendered with,
        requested or effective); a different value is refused.
    iso : float, optional
        ISO speed in ``[camera.base_iso, camera.max_iso]``; default ``camera.base_iso``. Sets
        K = K_base·iso/base_iso, with K_base = (white − black)/full_well unless the preset
        sets ``base_gain_dn_per_e``.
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
    engine : {"numpy", "drjit"}
        ``"numpy"``: the reference sensor (blocks of rows, one seeded ``Generator``).
        ``"drjit"``: the same model as one fused kernel on the render's Dr.Jit backend
        (:mod:`vlcsim.sensor.kernel`; counter-based draws, other values in the same
        distribution; no blooming).
    origin_px : (int, int), optional
        ``engine="drjit"`` only: the radiance is the window of the sensor whose top-left pixel
        is (row, column) ``origin_px``; it gets exactly the values that the full frame has there.
    """
    radiance, exposure_s = _radiance_and_exposure(radiance, exposure_s, camera)
    options = _check_options(camera, exposure_s, iso, seed, noise, output, bit_depth_out, gamma,
                             sensor_seed, bayer, engine, origin_px)
    if isinstance(radiance, Composition) and engine == "drjit":
        check_image("radiance", radiance.basis.ambient, camera, options["origin_px"])
        _check_composition(radiance)
    else:
        if isinstance(radiance, Composition):
            radiance = radiance.radiance()
        radiance = check_image("radiance", radiance, camera, options["origin_px"])
        check_values("radiance", radiance)
    scale = photons_per_radiance(camera, options["exposure_s"]).astype(np.float32)
    return _expose(radiance, scale, falloff=falloff, **options)


def expose_photons(photons, *, camera: CameraPreset, exposure_s: float | None = None,
                   iso: float | None = None, seed: int = 0, noise: NoiseSwitches | None = None,
                   output: str = "gamma", bit_depth_out: int = 8, gamma: float = 2.2,
                   sensor_seed: int | None = None, bayer: bool = False,
                   engine: str = "numpy", origin_px: tuple[int, int] | None = None) -> SensorOutput:
    """The sensor from mean photons per pixel on (the EMVA 1288 input ``μ_p``) to the image.

    Same parameters as :func:`apply_sensor`, with ``photons`` (H×W×3 or H×W, photons per pixel
    over the exposure, lens fall-off included if wanted) in place of radiance. ``exposure_s``
    (required) only sets the dark signal here.
    """
    options = _check_options(camera, exposure_s, iso, seed, noise, output, bit_depth_out, gamma,
                             sensor_seed, bayer, engine, origin_px)
    photons = check_image("photons", photons, camera, options["origin_px"])
    check_values("photons", photons)
    return _expose(photons, np.ones(3, np.float32), falloff=False, **options)


def _check_composition(composition: Composition) -> None:
    """Finite, non-negative basis images (checked once per basis) and weights."""
    basis = composition.basis
    if not basis.metadata.get("_checked"):
        for name, image in [("basis.ambient", basis.ambient),
                            *((f"basis.leds[{k!r}]", v) for k, v in basis.leds.items())]:
            check_values(name, np.asarray(image, np.float32))
        basis.metadata["_checked"] = True
    check_values("means", composition.weights())
    check_non_negative("ambient_scale", composition.ambient_scale)


def _radiance_and_exposure(radiance, exposure_s, camera=None):
    """The radiance array and its exposure (s): a Frame's own, or the explicit one (which must
    give the Frame's window through ``camera``'s :meth:`~CameraPreset.integration_time_s`)."""
    if isinstance(radiance, Composition) or not (hasattr(radiance, "radiance")
                                                 and hasattr(radiance, "metadata")):
        if exposure_s is None:
            raise ParameterError("exposure_s", None, "the exposure (s) the radiance was rendered "
                                 "with, or a vlcsim.render.Frame (it carries its exposure)")
        return radiance, exposure_s
    try:
        own = float(radiance.metadata["timing"]["exposure_s"])
    except (KeyError, TypeError, ValueError):
        raise ParameterError("radiance", type(radiance).__name__,
                             "a Frame with metadata['timing']['exposure_s']") from None
    window = exposure_s
    if exposure_s is not None and isinstance(camera, CameraPreset):
        window = camera.integration_time_s(exposure_s)
    if exposure_s is not None and not math.isclose(float(window), own, rel_tol=1e-12):
        raise ParameterError("exposure_s", exposure_s,
                             f"None or the frame's own exposure {own!r} s (a Frame carries it)")
    return radiance.radiance, own


def _check_options(camera, exposure_s, iso, seed, noise, output, bit_depth_out, gamma,
                   sensor_seed, bayer, engine="numpy", origin_px=None) -> dict:
    """Validated keyword arguments of :func:`_expose` (ISO and sensor seed from the camera)."""
    if not isinstance(camera, CameraPreset):
        raise ParameterError("camera", camera, "a CameraPreset (vlcsim.camera.get_preset)")
    if exposure_s is None:
        raise ParameterError("exposure_s", None, "the exposure time (s): the sensor does not "
                             "assume the preset's")
    # The window the sensor integrates: the request rounded as the camera does (idempotent).
    exposure_s = camera.integration_time_s(check_positive("exposure_s", exposure_s, "s"))
    iso = camera.check_iso(camera.base_iso if iso is None else iso)
    seed = check_int("seed", seed, 0)
    sensor_seed = default_sensor_seed(camera) if sensor_seed is None else sensor_seed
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
    check_choice("engine", engine, ENGINES)
    if origin_px is not None:
        if engine != "drjit":
            raise ParameterError("origin_px", origin_px, "None with engine='numpy' (only the "
                                 "counter-based drjit sensor draws a window alone)")
        if not isinstance(origin_px, (tuple, list)) or len(origin_px) != 2:
            raise ParameterError("origin_px", origin_px, "a (row, column) pair of pixels")
        origin_px = (check_int("origin_px[0]", origin_px[0], 0, camera.height - 1),
                     check_int("origin_px[1]", origin_px[1], 0, camera.width - 1))
    return dict(camera=camera, exposure_s=exposure_s, iso=iso, seed=seed, noise=noise,
                output=output, bit_depth_out=bit_depth_out, gamma=gamma,
                sensor_seed=sensor_seed, bayer=bool(bayer), engine=engine, origin_px=origin_px)


def _expose(source: np.ndarray, factor: np.ndarray, *, camera, exposure_s, iso, seed, noise,
            output, bit_depth_out, gamma, sensor_seed, bayer, falloff, engine,
            origin_px) -> SensorOutput:
    """The pipeline on validated input: ``photons = source · factor[channel]`` (· fall-off).

    The numpy engine works in blocks of rows of about :data:`_BLOCK_SAMPLES` samples (they stay
    in the CPU cache), with preallocated float32 scratch buffers: the same numbers in the same
    order for a given seed, whatever the image.
    """
    settings = dict(camera=camera.name, exposure_s=exposure_s, iso=iso,
                    gain_dn_per_e=camera.gain_dn_per_e(iso), black_level_dn=camera.black_level_dn,
                    white_level_dn=camera.white_level_dn, seed=seed, sensor_seed=sensor_seed,
                    output=output, bit_depth_out=bit_depth_out, gamma=gamma, bayer=bayer,
                    noise=noise, engine=engine)
    if engine == "drjit":
        from vlcsim.sensor.kernel import expose_kernel

        out = expose_kernel(source, factor, camera=camera, exposure_s=exposure_s, iso=iso,
                            seed=seed, noise=noise, output=output, bit_depth_out=bit_depth_out,
                            gamma=gamma, sensor_seed=sensor_seed, bayer=bayer, falloff=falloff,
                            origin_px=origin_px or (0, 0))
        image = out["image"]
        if image is None:
            planar = demosaic(out["raw_dn"], camera.bayer_pattern) if bayer else out["raw_dn"]
            image = encode(planar, output=output, black=camera.black_level_dn,
                           white=camera.white_level_dn, bits=bit_depth_out, gamma=gamma)
        return SensorOutput(image=image, raw_dn=out["raw_dn"], electrons=out["electrons"],
                            **settings)
    height, width = camera.height, camera.width
    mono = source.ndim == 2
    if bayer and mono:
        raise ParameterError("radiance", f"shape {source.shape}", "H×W×3 when bayer=True")
    shape = (height, width) if (mono or bayer) else (height, width, 3)
    qe = np.asarray(camera.quantum_efficiency, dtype=np.float32) * factor
    if mono:
        qe = qe[GREEN]
    gain_map = _pixel_gain(camera, sensor_seed, shape, noise.prnu, falloff)
    offsets = offset_map(camera, sensor_seed, shape, noise.dsnu, noise.column)
    dark_e = camera.dark_current_e_per_s * exposure_s if noise.dark_current else 0.0
    gain = camera.gain_dn_per_e(iso)
    black, white = camera.black_level_dn, camera.white_level_dn
    read_e = camera.read_noise_e if noise.read else 0.0

    # SFC64: the fastest of numpy's bit generators (raw 64-bit words for the samplers)
    rng = np.random.Generator(np.random.SFC64(seed))
    row_e = row_offsets(rng, camera, len(shape)) if noise.row else None
    electrons = np.empty(shape, np.float32)
    raw_dn = np.empty(shape, np.uint16 if noise.quantization else np.float32)
    encode_now = noise.quantization and not bayer and output != "raw"
    table = lut(output, black, white, bit_depth_out, gamma) if encode_now else None
    image = np.empty(shape, table.dtype) if encode_now else None
    per_row = width * (1 if len(shape) == 2 else 3)

    def _read_out(rows: slice) -> None:
        """Offsets, row noise, ADC and encoding of the collected charge of ``rows``."""
        charge = electrons[rows]
        if offsets is not None:
            charge += offsets[rows]
        if row_e is not None:
            charge += row_e[rows]
        digitize(charge, gain_dn_per_e=gain, black_dn=black, white_dn=white,
                 quantize=noise.quantization, out=raw_dn[rows],
                 scratch=lam_buf[:charge.size].reshape(charge.shape))
        if encode_now:
            np.take(table, raw_dn[rows], out=image[rows])

    block = max(2, (_BLOCK_SAMPLES // per_row) // 2 * 2)  # even: Bayer blocks start on row 0
    lam_buf = np.empty(block * per_row, np.float32)
    z_buf = np.empty(block * per_row, np.float32)
    blocks = [slice(r0, r0 + block) for r0 in range(0, height, block)]
    for rows in blocks:
        charge = electrons[rows]
        lam = lam_buf[:charge.size].reshape(charge.shape)
        if bayer:
            mosaic(source[rows], qe, camera.bayer_pattern, out=lam)
        else:
            np.multiply(source[rows], qe, out=lam)
        if gain_map is not None:
            lam *= gain_map[rows]
        if dark_e > 0:
            lam += np.float32(dark_e)
        if noise.blooming:  # shot-noisy charge, not yet clipped: bloomed over the whole frame below
            collect_charge(lam, z_buf[:charge.size], rng, out=charge, full_well_e=_NO_WELL_E,
                           read_e=0.0, shot=noise.shot)
            continue
        collect_charge(lam, z_buf[:charge.size], rng, out=charge,
                       full_well_e=camera.full_well_e, read_e=read_e, shot=noise.shot)
        _read_out(rows)
    if noise.blooming:
        electrons[...] = bloom_columns(electrons, full_well_e=camera.full_well_e)[0]
        for rows in blocks:
            charge = electrons[rows]
            z = z_buf[:charge.size].reshape(charge.shape)
            standard_normal(rng, out=z.reshape(-1))
            charge += z * np.float32(read_e)
            _read_out(rows)

    if image is None:
        planar = demosaic(raw_dn, camera.bayer_pattern) if bayer else raw_dn
        image = encode(planar, output=output, black=black, white=white, bits=bit_depth_out,
                       gamma=gamma)
    return SensorOutput(image=image, raw_dn=raw_dn, electrons=electrons, **settings)


@functools.lru_cache(maxsize=2)
def _pixel_gain(camera: CameraPreset, sensor_seed: int, shape: tuple, prnu: bool,
                falloff: bool) -> np.ndarray | None:
    """Per-pixel relative gain: the PRNU map times the lens fall-off (None when both are 1)."""
    g = prnu_map(camera, sensor_seed, shape) if prnu else None
    if falloff:
        f = cached_lens_falloff(camera)
        f = f[..., None] if len(shape) == 3 else f
        g = np.broadcast_to(f, shape).astype(np.float32) if g is None else g * f
        g.setflags(write=False)
    return g
