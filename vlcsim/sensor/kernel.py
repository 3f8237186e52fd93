"""The sensor as one fused Dr.Jit kernel, on the render's backend (LLVM on CPU, CUDA on a GPU).

The same model as the numpy sensor (:mod:`vlcsim.sensor.electronics`): PRNU and fall-off gain,
dark signal, shot noise (exact Poisson below :data:`GAUSSIAN_SHOT_MIN_E` e⁻, Gaussian above),
full-well clip, read, DSNU, column and row noise, gain, ADC and the encoding table, traced once
and compiled into one kernel per image shape (every per-frame number is an opaque kernel
parameter, so a new exposure, ISO or seed reuses the compiled kernel).

Random numbers are counter-based: element ``i`` (pixel·channels + channel of the full sensor)
draws from ``Philox4x32(key = seed, counter = (i, stream))``, so any window of the sensor is drawn
alone with the same values it has in the full frame (``origin_px``). The fixed patterns use the key
``sensor_seed`` with their own streams; the row offsets key the frame seed with counter ``row``.
The values differ from the numpy sensor's (another generator); the distributions are the same,
which ``tests/sensor/test_kernel.py`` checks (χ², photon transfer). Resolution of the draws: the
Poisson inversion compares a 24-bit uniform with a float32 CDF (pmf resolved to 6·10⁻⁸), and the
Box–Muller radius uniform has 24 bits (normal tails cut at 5.9σ, P = 4·10⁻⁹).

Not here: blooming (it needs whole columns in order; the numpy sensor has it) and demosaicing
(OpenCV on the host, as in the numpy sensor).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError
from vlcsim.render.frames import Composition
from vlcsim.sensor.cfa import CFA_CHANNEL
from vlcsim.sensor.radiometry import GREEN, cached_lens_falloff
from vlcsim.sensor.samplers import GAUSSIAN_SHOT_MIN_E
from vlcsim.variant import drjit_backend

#: Philox counter_1 of each stream: fixed patterns (key ``sensor_seed``) and temporal noise.
STREAM_PRNU, STREAM_DSNU, STREAM_COLUMN, STREAM_PIXEL, STREAM_ROW = 0, 1, 2, 3, 4
#: Largest Poisson count the inversion walks to (P(X ≥ 128 | λ < 25) < 10⁻⁴⁰).
_POISSON_MAX = 128
_KEY_FIXED = 1288 << 32  # keeps the fixed-pattern keys apart from the frame seeds


def _uniforms24(words):
    """Uniforms on the 24-bit grid: ``(w >> 8 + ½)·2⁻²⁴`` ∈ (0, 1) (exact in float32)."""
    import drjit as dr

    m = drjit_backend()
    return [dr.fma(m.Float(w >> 8), 2.0 ** -24, 2.0 ** -25) for w in words]


def _normal_pair(u_radius, u_angle):
    """Two independent standard normals (Box–Muller)."""
    import drjit as dr

    radius = dr.sqrt(-2.0 * dr.log(u_radius))
    s, c = dr.sincos(2.0 * math.pi * u_angle)
    return radius * c, radius * s


def _fixed_normal(sensor_seed: int, stream: int, index):
    """One standard normal per element of ``index`` for a fixed-pattern stream."""
    import drjit as dr

    m = drjit_backend()
    rng = m.Philox4x32(dr.opaque(m.UInt64, _KEY_FIXED | sensor_seed), index, m.UInt(stream))
    w = rng.next_uint32x4()
    u = _uniforms24([w[0], w[1]])
    return _normal_pair(u[0], u[1])[0]


def _indices(shape: tuple, origin_px: tuple, full_width: int):
    """(element index in the full sensor, row, column, channel) of a window's elements."""
    import drjit as dr

    m = drjit_backend()
    h, w = shape[:2]
    c = shape[2] if len(shape) == 3 else 1
    k = dr.arange(m.UInt, h * w * c)
    pixel = k // c
    channel = k - pixel * c
    row = pixel // w + origin_px[0]
    col = pixel - (pixel // w) * w + origin_px[1]
    return (row * full_width + col) * c + channel, row, col, channel


@functools.lru_cache(maxsize=4)
def _fixed_maps(camera: CameraPreset, sensor_seed: int, shape: tuple, origin_px: tuple,
                prnu: bool, dsnu: bool, column: bool, falloff: bool):
    """Evaluated (gain, offset_e) arrays of a window, or None for a map that is all 1 / 0."""
    import drjit as dr

    m = drjit_backend()
    index, row, col, _ = _indices(shape, origin_px, camera.width)
    gain = None
    if prnu and camera.prnu > 0:
        gain = dr.maximum(1.0 + camera.prnu * _fixed_normal(sensor_seed, STREAM_PRNU, index), 0.0)
    if falloff:
        table = m.Float(np.ascontiguousarray(cached_lens_falloff(camera), np.float32).reshape(-1))
        f = dr.gather(m.Float, table, row * camera.width + col)
        gain = f if gain is None else gain * f
    offset = None
    if dsnu and camera.dsnu_e > 0:
        offset = camera.dsnu_e * _fixed_normal(sensor_seed, STREAM_DSNU, index)
    if column and camera.column_fpn_e > 0:
        c = camera.column_fpn_e * _fixed_normal(sensor_seed, STREAM_COLUMN, col)
        offset = c if offset is None else offset + c
    for a in (gain, offset):
        if a is not None:
            dr.eval(a)
    return gain, offset


def _poisson(lam, u, active):
    """Poisson(λ) counts by inversion of the uniform ``u`` (float32 CDF), where ``active``."""
    import drjit as dr

    m = drjit_backend()
    p = dr.exp(-lam)

    def step(k, p, cdf):
        k = k + 1.0
        p = p * lam / k
        return k, p, cdf + p

    k, _, _ = dr.while_loop(
        (dr.zeros(m.Float, dr.width(lam)), p, m.Float(p)),
        lambda k, p, cdf: active & (u > cdf) & (k < _POISSON_MAX), step)
    return k


@dataclass(frozen=True)
class _Layout:
    """What the traced kernel depends on besides its input arrays (one recording per layout)."""

    shape: tuple
    origin_px: tuple
    full_size: tuple  # the sensor's (height, width)
    cfa: tuple | None  # image channel of each cell of the 2×2 Bayer block, or None
    shot: bool
    quantization: bool
    lut_bits: int | None  # bits of the encoding table applied in the kernel, or None
    gain: bool
    offset: bool
    rows: bool
    near_full_e: float  # Gaussian clip regime from here (6 shot σ below the full well)
    leds: int | None  # composing in the kernel: the basis's LED count K (None: radiance given)


def _core(layout: _Layout, flat, leds, weights, qe, cfa, gain, offset, table, params, seed):
    """The sensor's arithmetic on device arrays: ``flat`` is the radiance, or with
    ``layout.leds`` the basis's ambient image, ``leds`` its K LED images and ``weights`` the
    (rows × K) LED weights; ``params`` holds dark e⁻, read e⁻, full well e⁻, gain DN/e⁻, black
    (+½ when quantizing) DN, white DN, row-noise e⁻ and the ambient's weight."""
    import drjit as dr

    m = drjit_backend()
    dark, read, full, k_gain, black, white, row_sigma, ambient_scale = (
        dr.gather(m.Float, params, i) for i in range(8))
    index, row, col, channel = _indices(layout.shape, layout.origin_px, layout.full_size[1])
    local_row = row - layout.origin_px[0]
    elements = layout.shape[0] * layout.shape[1] * (1 if layout.cfa is None
                                                    and len(layout.shape) == 2 else 3)

    def radiance(i):
        """Radiance at element ``i`` of the window's image (composed here with a basis)."""
        if layout.leds is None:
            return dr.gather(m.Float, flat, i)
        value = dr.gather(m.Float, flat, i) * ambient_scale
        for k in range(layout.leds):
            value = dr.fma(dr.gather(m.Float, leds, k * elements + i),
                           dr.gather(m.Float, weights, local_row * layout.leds + k), value)
        return value

    if layout.cfa is not None:  # the pattern's channel of each pixel, from its sensor parity
        c = dr.gather(m.UInt, cfa, (row & 1) * 2 + (col & 1))
        pixel = local_row * layout.shape[1] + (col - layout.origin_px[1])
        lam = radiance(pixel * 3 + c) * dr.gather(m.Float, qe, c)
    else:
        # element i of a given radiance is flat[i]: no gather; a basis is composed per element
        own = flat if layout.leds is None else radiance(dr.arange(m.UInt, elements))
        lam = own * dr.gather(m.Float, qe, channel)
    if layout.gain:
        lam = lam * gain
    lam = lam + dark
    rng = m.Philox4x32(seed, index, m.UInt(STREAM_PIXEL))
    words = rng.next_uint32x4()
    u1, u2, u3 = _uniforms24([words[0], words[1], words[2]])
    z1, z2 = _normal_pair(u1, u2)
    if layout.shot:
        small = lam < GAUSSIAN_SHOT_MIN_E
        bulk = lam + dr.sqrt(lam + read * read) * z1  # shot and read noise in one draw
        clipped = dr.clip(lam + dr.sqrt(lam) * z1, 0.0, full) + read * z2
        counts = _poisson(lam, u3, small) + read * z2
        electrons = dr.select(small, counts, dr.select(lam >= layout.near_full_e, clipped, bulk))
    else:
        electrons = dr.minimum(lam, full) + read * z1
    if layout.offset:
        electrons = electrons + offset
    if layout.rows:  # this frame's row offsets: one draw per sensor row, keyed by the seed
        rows = dr.arange(m.UInt, layout.full_size[0])
        w = m.Philox4x32(seed, rows, m.UInt(STREAM_ROW)).next_uint32x4()
        u = _uniforms24([w[0], w[1]])
        row_e = row_sigma * _normal_pair(u[0], u[1])[0]
        dr.eval(row_e)
        electrons = electrons + dr.gather(m.Float, row_e, row)
    dn = dr.clip(dr.fma(electrons, k_gain, black), 0.0, white)
    raw = m.UInt(dn) if layout.quantization else dn  # truncation of x + ½: round to nearest
    if layout.lut_bits is None:
        return electrons, raw, None
    kind = m.UInt8 if layout.lut_bits == 8 else m.UInt
    return electrons, raw, dr.gather(kind, table, raw)


@functools.lru_cache(maxsize=16)
def _frozen(layout: _Layout):
    """The kernel of one layout, traced once and replayed (``dr.freeze``): the per-call cost
    is the launch, not the Python tracing of some 300 operations."""
    import drjit as dr

    def kernel(*arrays):
        return _core(layout, *arrays)

    return dr.freeze(kernel)


def _device_basis(basis):
    """(ambient, K LED images stacked) of a basis as device arrays, made once per basis (kept
    in its metadata; on the LLVM backend they map the host arrays without a copy)."""
    cached = basis.metadata.get("_device")
    if cached is None:
        m = drjit_backend()
        stack = np.ascontiguousarray(np.stack([basis.leds[k] for k in basis.leds]), np.float32) \
            if basis.leds else np.zeros(1, np.float32)
        ambient = np.ascontiguousarray(basis.ambient, np.float32)
        cached = (ambient, stack, m.Float(ambient.reshape(-1)), m.Float(stack.reshape(-1)))
        basis.metadata["_device"] = cached
    return cached[2], cached[3]


@functools.lru_cache(maxsize=4)
def _device_lut(output: str, black: float, white: int, bits: int, gamma: float):
    """The encoding table (:func:`vlcsim.sensor.encoding.lut`) as a device array."""
    from vlcsim.sensor.encoding import lut

    m = drjit_backend()
    table = lut(output, black, white, bits, gamma)
    return m.UInt8(table) if bits == 8 else m.UInt(table.astype(np.uint32))


def expose_kernel(source: np.ndarray, factor: np.ndarray, *, camera: CameraPreset,
                  exposure_s: float, iso: float, seed: int, noise, output: str,
                  bit_depth_out: int, gamma: float, sensor_seed: int, bayer: bool,
                  falloff: bool, origin_px: tuple = (0, 0)) -> dict:
    """The sensor on validated input (as :func:`vlcsim.sensor._expose`), one Dr.Jit kernel.

    ``source`` is a window of the sensor (H×W×3 or H×W float32, or a
    :class:`~vlcsim.render.frames.Composition` composed in the kernel) whose top-left pixel is
    ``origin_px`` (row, column) of the full sensor. Returns ``electrons``, ``raw_dn`` and
    ``image`` (None unless the kernel encodes it: quantized, no Bayer, not raw) as numpy arrays.
    """
    m = drjit_backend()
    if noise.blooming:
        raise ParameterError("noise.blooming", True, "False with engine='drjit' (blooming "
                             "spills along whole columns: use engine='numpy')")
    composing = isinstance(source, Composition)
    image_shape = source.basis.ambient.shape if composing else source.shape
    h, w = image_shape[:2]
    mono = len(image_shape) == 2
    if bayer and mono:
        raise ParameterError("radiance", f"shape {image_shape}", "H×W×3 when bayer=True")
    shape = (h, w) if (mono or bayer) else (h, w, 3)
    qe = np.asarray(camera.quantum_efficiency, np.float64) * np.asarray(factor, np.float64)
    gain_map, offsets = _fixed_maps(camera, sensor_seed, shape, tuple(origin_px), noise.prnu,
                                    noise.dsnu, noise.column, falloff)
    encode_now = noise.quantization and not bayer and output != "raw"
    black, white = camera.black_level_dn, camera.white_level_dn
    layout = _Layout(
        shape=shape, origin_px=tuple(origin_px), full_size=(camera.height, camera.width),
        cfa=tuple(CFA_CHANNEL[c] for c in camera.bayer_pattern) if bayer else None,
        shot=noise.shot, quantization=noise.quantization,
        lut_bits=bit_depth_out if encode_now else None, gain=gain_map is not None,
        offset=offsets is not None, rows=noise.row and camera.row_noise_e > 0,
        near_full_e=camera.full_well_e - 6.0 * math.sqrt(camera.full_well_e),
        leds=len(source.basis.leds) if composing else None)
    params = m.Float([camera.dark_current_e_per_s * exposure_s if noise.dark_current else 0.0,
                      camera.read_noise_e if noise.read else 0.0, camera.full_well_e,
                      camera.gain_dn_per_e(iso), black + (0.5 if noise.quantization else 0.0),
                      float(white), camera.row_noise_e,
                      source.ambient_scale if composing else 1.0])
    qe = m.Float([qe[GREEN]] if mono else qe)
    table = _device_lut(output, black, white, bit_depth_out, gamma) if encode_now else m.UInt8(0)
    if composing:
        flat, leds = _device_basis(source.basis)
        weights = m.Float(source.weights().reshape(-1))
    else:
        flat = m.Float(np.ascontiguousarray(source, np.float32).reshape(-1))
        leds, weights = m.Float(0.0), m.Float(0.0)
    cfa = m.UInt(layout.cfa if bayer else 0)
    electrons, raw, image = _frozen(layout)(
        flat, leds, weights, qe, cfa, gain_map if gain_map is not None else m.Float(0.0),
        offsets if offsets is not None else m.Float(0.0), table, params, m.UInt64(seed))
    return {"electrons": electrons.numpy().reshape(shape),
            "raw_dn": raw.numpy().reshape(shape).astype(np.uint16 if noise.quantization
                                                        else np.float32, copy=False),
            "image": None if image is None else image.numpy().reshape(shape).astype(
                np.uint8 if bit_depth_out == 8 else np.uint16, copy=False)}
