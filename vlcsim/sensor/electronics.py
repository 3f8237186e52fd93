"""Sensor electronics: shot and read noise, full well, fixed-pattern maps, gain and ADC.

The EMVA 1288 linear model and the row/column structure of CMOS readout, per pixel::

    λ  = n_e·max(1 + PRNU map, 0) + I_dark·t          mean charge (e⁻)
    e  = min(shot(λ), full_well) + read + DSNU map + row offset (new every frame) + column offset
    DN = clip(round(K·e + black), 0, white)            K = K_base·ISO/ISO_base

with ``K_base = (white − black)/full_well`` by default, so that a full well reads exactly
``white`` at base ISO (:meth:`vlcsim.camera.CameraPreset.gain_dn_per_e`). Shot noise is exact
Poisson below :data:`~vlcsim.sensor.samplers.GAUSSIAN_SHOT_MIN_E` electrons and a Gaussian with
the same mean and variance above. PRNU, DSNU and column maps are fixed by ``sensor_seed``.
"""

from __future__ import annotations

import functools
import zlib

import numpy as np

from vlcsim.camera import CameraPreset
from vlcsim.sensor.samplers import GAUSSIAN_SHOT_MIN_E, poisson_small, standard_normal


def collect_charge(lam: np.ndarray, z: np.ndarray, rng: np.random.Generator, *, out: np.ndarray,
                   full_well_e: float, read_e: float, shot: bool) -> None:
    """Read-out charge (e⁻) into ``out``: shot noise, full-well clip, read noise.

    ``lam`` is the mean charge (float32, ≥ 0), ``z`` scratch of ``lam.size`` float32. Three
    regimes, chosen by λ alone (so each draw has its exact distribution): λ <
    GAUSSIAN_SHOT_MIN_E: exact Poisson, then read noise; the bulk: one normal draw with variance
    λ + σ_read² (shot and read noise together; the full well is > 6σ away); within 6√FW of the
    full well: Gaussian shot noise, clip at the full well, then read noise. ``shot=False``
    clips λ itself at the full well.
    """
    flat, o = lam.reshape(-1), out.reshape(-1)
    standard_normal(rng, out=z)
    read = np.float32(read_e)
    full = np.float32(full_well_e)
    if not shot:
        np.minimum(flat, full, out=o)
        z *= read
        o += z
        return
    lo, hi = flat.min(), flat.max()
    if hi < GAUSSIAN_SHOT_MIN_E:  # all Poisson (dark frames): no Gaussian pass
        poisson_small(flat, rng, out=o)
        z *= read
        o += z
        return
    np.add(flat, read * read, out=o)
    np.sqrt(o, out=o)
    o *= z
    o += flat
    if lo < GAUSSIAN_SHOT_MIN_E:
        low = np.flatnonzero(flat < GAUSSIAN_SHOT_MIN_E)
        counts = poisson_small(flat[low], rng)
        counts += read * z[low]  # z[low] is unused so far: an independent read-noise draw
        o[low] = counts
    near_full = full_well_e - 6.0 * np.sqrt(full_well_e)
    if hi >= near_full:
        high = np.flatnonzero(flat >= near_full)
        lam_high = flat[high]
        signal = lam_high + np.sqrt(lam_high) * z[high]
        np.clip(signal, 0, full, out=signal)
        fresh = np.empty(high.size, np.float32)
        standard_normal(rng, out=fresh)
        fresh *= read
        o[high] = signal + fresh


def digitize(charge: np.ndarray, *, gain_dn_per_e: float, black_dn: float, white_dn: int,
             quantize: bool, out: np.ndarray, scratch: np.ndarray) -> None:
    """The ADC: ``out = clip(round(K·charge + black), 0, white)`` (no rounding if not ``quantize``).

    ``out`` is uint16 when quantizing (the cast truncates ``x + ½``: rounding to nearest), else
    float32; ``scratch`` is float32 of ``charge``'s shape.
    """
    dn = np.multiply(charge, np.float32(gain_dn_per_e), out=scratch)
    dn += np.float32(black_dn + (0.5 if quantize else 0.0))
    np.clip(dn, 0, white_dn, out=dn)
    out[...] = dn


@functools.lru_cache(maxsize=2)
def prnu_map(camera: CameraPreset, sensor_seed: int, shape: tuple) -> np.ndarray | None:
    """Per-pixel PRNU gain ``max(1 + σ·z, 0)`` (read-only float32; None when σ = 0)."""
    if camera.prnu <= 0:
        return None
    g = fixed_normal(sensor_seed, 0, shape)
    g *= np.float32(camera.prnu)
    g += np.float32(1.0)
    np.maximum(g, 0, out=g)  # a pixel's gain is >= 0 (binds only for PRNU >~ 0.2)
    g.setflags(write=False)
    return g


@functools.lru_cache(maxsize=2)
def offset_map(camera: CameraPreset, sensor_seed: int, shape: tuple, dsnu: bool,
               column: bool) -> np.ndarray | None:
    """Fixed offsets (e⁻, read-only float32): DSNU per pixel plus column fixed-pattern noise."""
    m = None
    if dsnu and camera.dsnu_e > 0:
        m = fixed_normal(sensor_seed, 1, shape)
        m *= np.float32(camera.dsnu_e)
    if column and camera.column_fpn_e > 0:
        col = fixed_normal(sensor_seed, 2, (shape[1],)) * np.float32(camera.column_fpn_e)
        col = col[None, :, None] if len(shape) == 3 else col[None, :]
        m = np.broadcast_to(col, shape).astype(np.float32) if m is None else m + col
    if m is not None:
        m.setflags(write=False)
    return m


def row_offsets(rng: np.random.Generator, camera: CameraPreset, ndim: int) -> np.ndarray | None:
    """This frame's row offsets (e⁻), shaped to broadcast over an image of ``ndim`` dims."""
    if camera.row_noise_e <= 0:
        return None
    row = rng.standard_normal(camera.height, dtype=np.float32) * np.float32(camera.row_noise_e)
    return row[:, None, None] if ndim == 3 else row[:, None]


def fixed_normal(sensor_seed: int, stream: int, shape: tuple) -> np.ndarray:
    """Standard normal map of one fixed-pattern stream (0 PRNU, 1 DSNU, 2 columns)."""
    return np.random.default_rng([sensor_seed, 1288, stream]).standard_normal(
        shape, dtype=np.float32)


def default_sensor_seed(camera: CameraPreset) -> int:
    """The fixed-pattern seed of a camera: a CRC of its name (same pattern in every frame)."""
    return zlib.crc32(camera.name.encode())
