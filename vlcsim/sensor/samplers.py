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
_HIGH_SHIFT_MASK = 2 ** (64 - _ACCEPT_BITS) - 1  # bits 0…10 of a packed cell: the alias field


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

    Half a 64-bit word per draw (plus rare extra words), exact by construction:
    ``Poisson(λ) = Poisson(m·δ) + Poisson(r)`` (independent sum) with ``m = ⌊λ/δ⌋``, δ = 1/16.

    - ``Poisson(m·δ)``: Walker's alias method on the table of :func:`poisson_alias_table`
      (scipy's pmf quantized to multiples of 2⁻⁶⁰): column ``j`` from bits 0–6 of a 32-bit
      word, accepted if a 53-bit uniform ``u < prob``. ``u``'s first 21 bits are bits 11–31
      of the word and decide unless they equal ``prob``'s (P = 2⁻²¹); those ties draw the
      other 32 bits of ``u`` fresh and compare them with ``prob``'s low 32 bits, so the
      comparison is the exact 53-bit one (:func:`_alias_tables32`).
    - ``Poisson(r)``, r < δ: inversion of a uniform ``V`` whose first 4 bits are bits 7–10 of
      the same word. ``V < 15/16 ≤ e^{−δ} ≤ P(0)`` gives 0 at once; the other 1/16 get 53 more
      bits and the exact inversion ``X = min{k : 1 − V > P(X > k)}`` with the tail from
      :func:`_poisson_tail`.
    """
    n = lam.size
    if out is None:
        out = np.empty(n, np.float32)
    high, low = _alias_tables32()
    w = rng.bit_generator.random_raw((n + 1) // 2).view(np.uint32)[:n]
    index = np.multiply(lam, np.float32(1 / _POISSON_STEP)).astype(np.int32)  # m = ⌊λ/δ⌋ (exact)
    index <<= _ALIAS_BITS
    column = np.bitwise_and(w, np.uint32(_ALIAS_COLUMNS - 1)).view(np.int32)
    index |= column
    pending = np.flatnonzero(np.bitwise_and(w, np.uint32(_SIEVE_MASK)) == _SIEVE_MASK)
    packed = high.take(index)
    # u_hi < prob_hi ⇔ (w | 2¹¹−1) < packed, packed = prob_hi·2¹¹ + alias (alias < 2¹¹)
    w |= np.uint32(_HIGH_SHIFT_MASK)
    accept = w < packed
    w -= packed  # u_hi = prob_hi ⇔ 0 ≤ w − packed < 2¹¹ (wraps to ≥ 2¹¹ where w < packed)
    ties = np.flatnonzero(w <= np.uint32(_HIGH_SHIFT_MASK))
    packed &= np.uint32(_ALIAS_COLUMNS - 1)
    np.copyto(packed, column, casting="unsafe", where=accept)
    if ties.size:
        u_low = rng.bit_generator.random_raw(ties.size) & np.uint64(0xFFFFFFFF)
        exact = u_low < low.take(index[ties])
        packed[ties[exact]] = column[ties[exact]]
    out[...] = packed
    if pending.size:
        m = index[pending] >> _ALIAS_BITS
        r = lam[pending].astype(np.float64) - m * _POISSON_STEP  # exact, in [0, δ)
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


@functools.cache
def _alias_tables32() -> tuple[np.ndarray, np.ndarray]:
    """:func:`poisson_alias_table` split losslessly into two uint32 tables for 32-bit words:
    ``high = prob_hi·2¹¹ + alias`` (``prob_hi = prob >> 32``, 21 bits) and ``low = prob mod 2³²``.
    """
    table = poisson_alias_table()
    prob = table >> np.uint64(64 - _ACCEPT_BITS)
    alias = table & np.uint64(_HIGH_SHIFT_MASK)
    high = ((prob >> np.uint64(32)) << np.uint64(64 - _ACCEPT_BITS)) | alias
    low = prob & np.uint64(0xFFFFFFFF)
    high, low = high.astype(np.uint32), low.astype(np.uint32)
    high.setflags(write=False)
    low.setflags(write=False)
    return high, low
