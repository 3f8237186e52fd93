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

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.errors import ParameterError
from vlcsim.sensor.cfa import CFA_CHANNEL
from vlcsim.sensor.radiometry import GREEN, cached_lens_falloff
from vlcsim.sensor.samplers import GAUSSIAN_SHOT_MIN_E
from vlcsim.variant import mitsuba

#: Philox counter_1 of each stream: fixed patterns (key ``sensor_seed``) and temporal noise.
STREAM_PRNU, STREAM_DSNU, STREAM_COLUMN, STREAM_PIXEL, STREAM_ROW = 0, 1, 2, 3, 4
#: Largest Poisson count the inversion walks to (P(X ≥ 128 | λ < 25) < 10⁻⁴⁰).
_POISSON_MAX = 128
_KEY_FIXED = 1288 << 32  # keeps the fixed-pattern keys apart from the frame seeds


def backend():
    """The Dr.Jit backend module of the active Mitsuba variant (``drjit.llvm`` or ``drjit.cuda``)."""
    import drjit as dr

    return dr.cuda if mitsuba().variant().startswith("cuda") else dr.llvm


def _uniforms24(words):
    """Uniforms on the 24-bit grid: ``(w >> 8 + ½)·2⁻²⁴`` ∈ (0, 1) (exact in float32)."""
    import drjit as dr

    m = backend()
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

    m = backend()
    rng = m.Philox4x32(dr.opaque(m.UInt64, _KEY_FIXED | sensor_seed), index, m.UInt(stream))
    w = rng.next_uint32x4()
    u = _uniforms24([w[0], w[1]])
    return _normal_pair(u[0], u[1])[0]


def _indices(shape: tuple, origin_px: tuple, full_width: int):
    """(element index in the full sensor, row, column, channel) of a window's elements."""
    import drjit as dr

    m = backend()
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

    m = backend()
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


def _row_offsets(camera: CameraPreset, seed: int):
    """This frame's row offsets (e⁻), one per sensor row (evaluated), or None."""
    import drjit as dr

    m = backend()
    if camera.row_noise_e <= 0:
        return None
    rng = m.Philox4x32(dr.opaque(m.UInt64, seed), dr.arange(m.UInt, camera.height),
                       m.UInt(STREAM_ROW))
    w = rng.next_uint32x4()
    u = _uniforms24([w[0], w[1]])
    row = camera.row_noise_e * _normal_pair(u[0], u[1])[0]
    dr.eval(row)
    return row


def _poisson(lam, u, active):
    """Poisson(λ) counts by inversion of the uniform ``u`` (float32 CDF), where ``active``."""
    import drjit as dr

    m = backend()
    p = dr.exp(-lam)

    def step(k, p, cdf):
        k = k + 1.0
        p = p * lam / k
        return k, p, cdf + p

    k, _, _ = dr.while_loop(
        (dr.zeros(m.Float, dr.width(lam)), p, m.Float(p)),
        lambda k, p, cdf: active & (u > cdf) & (k < _POISSON_MAX), step)
    return k


def expose_kernel(source: np.ndarray, factor: np.ndarray, *, camera: CameraPreset,
                  exposure_s: float, iso: float, seed: int, noise, output: str,
                  bit_depth_out: int, gamma: float, sensor_seed: int, bayer: bool,
                  falloff: bool, origin_px: tuple = (0, 0)) -> dict:
    """The sensor on validated input (as :func:`vlcsim.sensor._expose`), one Dr.Jit kernel.

    ``source`` is a window of the sensor (H×W×3 or H×W float32) whose top-left pixel is
    ``origin_px`` (row, column) of the full sensor. Returns ``electrons``, ``raw_dn`` and
    ``image`` (None unless the kernel encodes it: quantized, no Bayer, not raw) as numpy arrays.
    """
    import drjit as dr

    from vlcsim.sensor.encoding import lut

    m = backend()
    if noise.blooming:
        raise ParameterError("noise.blooming", True, "False with engine='drjit' (blooming "
                             "spills along whole columns: use engine='numpy')")
    h, w = source.shape[:2]
    mono = source.ndim == 2
    if bayer and mono:
        raise ParameterError("radiance", f"shape {source.shape}", "H×W×3 when bayer=True")
    shape = (h, w) if (mono or bayer) else (h, w, 3)
    qe = np.asarray(camera.quantum_efficiency, np.float64) * np.asarray(factor, np.float64)
    index, row, col, channel = _indices(shape, origin_px, camera.width)
    flat = m.Float(np.ascontiguousarray(source, np.float32).reshape(-1))
    if bayer:  # the pattern's channel of each pixel, from its full-sensor (row, column) parity
        chan = np.array([CFA_CHANNEL[c] for c in camera.bayer_pattern], np.uint32)
        c = dr.gather(m.UInt, m.UInt(chan), (row & 1) * 2 + (col & 1))
        pixel = (row - origin_px[0]) * w + (col - origin_px[1])
        lam = dr.gather(m.Float, flat, pixel * 3 + c) * dr.gather(m.Float, m.Float(qe), c)
    elif mono:
        lam = flat * dr.opaque(m.Float, qe[GREEN])
    else:
        lam = flat * dr.gather(m.Float, m.Float(qe), channel)
    gain_map, offsets = _fixed_maps(camera, sensor_seed, shape, tuple(origin_px), noise.prnu,
                                    noise.dsnu, noise.column, falloff)
    if gain_map is not None:
        lam = lam * gain_map
    if noise.dark_current:
        lam = lam + dr.opaque(m.Float, camera.dark_current_e_per_s * exposure_s)

    read = dr.opaque(m.Float, camera.read_noise_e if noise.read else 0.0)
    full = dr.opaque(m.Float, camera.full_well_e)
    rng = m.Philox4x32(dr.opaque(m.UInt64, seed), index, m.UInt(STREAM_PIXEL))
    words = rng.next_uint32x4()
    u1, u2, u3 = _uniforms24([words[0], words[1], words[2]])
    z1, z2 = _normal_pair(u1, u2)
    if noise.shot:
        small = lam < GAUSSIAN_SHOT_MIN_E
        near_full = lam >= camera.full_well_e - 6.0 * math.sqrt(camera.full_well_e)
        bulk = lam + dr.sqrt(lam + read * read) * z1  # shot and read noise in one draw
        clipped = dr.clip(lam + dr.sqrt(lam) * z1, 0.0, full) + read * z2
        counts = _poisson(lam, u3, small) + read * z2
        electrons = dr.select(small, counts, dr.select(near_full, clipped, bulk))
    else:
        electrons = dr.minimum(lam, full) + read * z1
    if offsets is not None:
        electrons = electrons + offsets
    row_e = _row_offsets(camera, seed) if noise.row else None
    if row_e is not None:
        electrons = electrons + dr.gather(m.Float, row_e, row)

    black, white = camera.black_level_dn, camera.white_level_dn
    dn = electrons * dr.opaque(m.Float, camera.gain_dn_per_e(iso)) + dr.opaque(
        m.Float, black + (0.5 if noise.quantization else 0.0))
    dn = dr.clip(dn, 0.0, float(white))
    raw = m.UInt(dn) if noise.quantization else dn  # truncation of x + ½: round to nearest
    encode_now = noise.quantization and not bayer and output != "raw"
    image = None
    if encode_now:
        table = lut(output, black, white, bit_depth_out, gamma)
        kind = m.UInt8 if table.dtype == np.uint8 else m.UInt
        image = dr.gather(kind, kind(table.astype(np.uint8 if kind is m.UInt8 else np.uint32)),
                          raw)
        dr.eval(electrons, raw, image)
    else:
        dr.eval(electrons, raw)
    out = {"electrons": electrons.numpy().reshape(shape),
           "raw_dn": raw.numpy().reshape(shape).astype(np.uint16 if noise.quantization
                                                        else np.float32, copy=False),
           "image": None}
    if image is not None:
        out["image"] = image.numpy().reshape(shape).astype(
            np.uint8 if bit_depth_out == 8 else np.uint16, copy=False)
    return out
