"""Exact samplers of the sensor's temporal noise, on raw 64-bit words of a seeded Generator.

Why by hand: numpy's float32 normal (ziggurat, ~8.5 ns a draw) and Poisson (35–130 ns a draw for
λ < 25) samplers are the sensor's bottleneck. Both samplers here are exact transforms of uniform
bits (the argument is in each docstring), 3–4× faster, and tested against scipy.stats in
``tests/sensor/test_samplers.py``; same seed ⇒ same bytes.
"""

from __future__ import annotations

import functools
import math

import numpy as np
from scipy import stats

#: Mean electron count from which shot noise is drawn as a Gaussian with the Poisson's mean and
#: variance (skewness 1/√λ ≤ 0.2) instead of :func:`poisson_small`; the same split as ISETCam's
#: ``noiseShot`` (``poissonCriterion = 25``).
GAUSSIAN_SHOT_MIN_E = 25.0

#: Grid step δ of the tabulated Poisson means (λ = m·δ + r, 0 ≤ r < δ) and the alias columns.
_POISSON_STEP = 1 / 16
_ALIAS_BITS = 7
_ALIAS_COLUMNS = 1 << _ALIAS_BITS  # k = 0…127: P(X ≥ 128 | λ ≤ 25) < 10⁻⁴⁰
_ACCEPT_BITS = 53  # the alias acceptance uniform: bits 11…63 of the word
_SIEVE_MASK = 0b1111 << _ALIAS_BITS  # bits 7…10: first 4 bits of the remainder's uniform


def standard_normal(rng: np.random.Generator, *, out: np.ndarray) -> None:
    """Fill float32 ``out`` with independent standard normals (Box–Muller on raw 64-bit words).

    Box–Muller on numpy's SIMD float32 ``log``/``sqrt``/``cos``/``sin`` costs ~3.3 ns a draw. It
    is an exact transform of two uniforms: one 64-bit word gives a 40-bit radius uniform
    ``u₁ = (k + ½)·2⁻⁴⁰`` and a 24-bit angle ``θ = 2π·l·2⁻²⁴`` (exact in float32), then
    ``√(−2 ln u₁)·(cos θ, sin θ)``, two independent normals. The discreteness is below float32
    resolution except the tail, cut at √(82 ln 2) = 7.54σ (P(|z| > 7.54) = 5·10⁻¹⁴: one sample
    in 800 full-resolution RGB frames).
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


def poisson_small(lam: np.ndarray, rng: np.random.Generator, *,
                  out: np.ndarray | None = None) -> np.ndarray:
    """Exact Poisson draws (float32 counts) for 0 ≤ λ < :data:`GAUSSIAN_SHOT_MIN_E`.

    ~10 ns and one 64-bit word per draw, exact by construction:
    ``Poisson(λ) = Poisson(m·δ) + Poisson(r)`` (independent sum) with ``m = ⌊λ/δ⌋``, δ = 1/16.

    - ``Poisson(m·δ)``: Walker's alias method on the table of :func:`poisson_alias_table`
      (scipy's pmf quantized to multiples of 2⁻⁶⁰): column ``j`` from bits 0–6 of the word,
      acceptance uniform from bits 11–63.
    - ``Poisson(r)``, r < δ: inversion of a uniform ``V`` whose first 4 bits are bits 7–10 of
      the same word. ``V < 15/16 ≤ e^{−δ} ≤ P(0)`` gives 0 at once; the other 1/16 get 53 more
      bits and the exact inversion ``X = min{k : 1 − V > P(X > k)}`` with the tail from
      :func:`_poisson_tail`.
    """
    if out is None:
        out = np.empty(lam.size, np.float32)
    table = poisson_alias_table()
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
def poisson_alias_table() -> np.ndarray:
    """Walker alias tables of Poisson(m·δ), m = 0…⌊25/δ⌋−1, flattened, packed in uint64.

    Row m is scipy.stats.poisson.pmf(0…127, m·δ) quantized to integers summing to 2⁶⁰
    (rounding error ≤ 2⁻⁶⁰ per value, the rounding remainder on the mode), split by Vose's
    algorithm in exact integer arithmetic into 128 columns of capacity 2⁵³; cell ``j`` keeps
    ``j`` when the acceptance uniform ``u < prob`` and gives ``alias`` otherwise, stored as
    ``prob·2¹¹ + alias`` (a full cell as ``0·2¹¹ + j``). Built once per process (~40 ms),
    read-only.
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
