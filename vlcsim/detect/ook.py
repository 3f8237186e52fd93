"""OOK / Manchester decoding of a row profile (the bit-sequence alternative, thesis §2.3).

The profile is normalised by a least-squares polynomial (``profile/fit − 1``), which removes the
slow illumination trend of a non-homogeneous image [7]; Manchester coding keeps the mean level at
one half whatever the bits, so the fit is unbiased. Each chip (half bit) spans
``1/(2·symbol_rate·τ_row)`` rows; the chip grid's phase is the offset that maximises the summed
chip contrast, the pairing of chips into bits the one with fewer violations (a pair whose chips
agree). Chips are thresholded at zero by their mean over the chip's central half. Bits follow
:class:`vlcsim.waveforms.OOK`: 0 → on-off, 1 → off-on (IEEE 802.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vlcsim.detect.background import polynomial_trend
from vlcsim.errors import ParameterError, check_positive


@dataclass(frozen=True)
class ManchesterResult:
    """Decoded bits, the number of Manchester violations, and the chip grid used."""

    bits: tuple
    violations: int
    chip_rows: float
    offset_rows: float


def normalise(profile_values, *, degree: int = 3) -> np.ndarray:
    """``profile / polynomial_fit − 1`` (zero-mean, unit-trend contrast)."""
    y, trend = polynomial_trend(profile_values, degree=degree, name="degree")
    if np.any(trend <= 0):
        raise ParameterError("profile", "a trend that reaches zero", "a positive illumination")
    return y / trend - 1.0


def _chip_values(z: np.ndarray, chip: float, offset: float) -> np.ndarray:
    """Mean of ``z`` over the central half of each whole chip of the grid."""
    n_chips = int(np.floor((z.size - offset) / chip))
    starts = offset + chip * np.arange(n_chips)
    lo = np.ceil(starts + 0.25 * chip).astype(np.int64)
    hi = np.maximum(np.floor(starts + 0.75 * chip).astype(np.int64), lo + 1)
    c = np.concatenate([[0.0], np.cumsum(z)])
    return (c[hi] - c[lo]) / (hi - lo)


def decode_manchester(profile_values, *, symbol_rate_hz: float, row_time_s: float,
                      degree: int = 3) -> ManchesterResult:
    """Decode a Manchester-coded OOK profile (see module doc)."""
    rate = check_positive("symbol_rate_hz", symbol_rate_hz, "Hz")
    tau = check_positive("row_time_s", row_time_s, "s")
    chip = 1.0 / (2.0 * rate * tau)
    z = normalise(profile_values, degree=degree)
    if chip < 2 or z.size < 4 * chip:
        raise ParameterError("symbol_rate_hz", symbol_rate_hz,
                             f"chips of >= 2 rows and >= 2 bits in {z.size} rows "
                             f"(now {chip:.3g} rows per chip)")
    offsets = np.linspace(0.0, chip, max(8, int(np.ceil(chip))), endpoint=False)
    contrast = [np.abs(_chip_values(z, chip, o)).sum() for o in offsets]
    offset = float(offsets[int(np.argmax(contrast))])
    chips = _chip_values(z, chip, offset) > 0
    best = None
    for start in (0, 1):
        pairs = chips[start:start + 2 * ((chips.size - start) // 2)].reshape(-1, 2)
        violations = int(np.sum(pairs[:, 0] == pairs[:, 1]))
        if best is None or violations < best[0]:
            best = (violations, start, pairs)
    violations, start, pairs = best
    return ManchesterResult(bits=tuple(int(b) for b in pairs[:, 1]), violations=violations,
                            chip_rows=chip, offset_rows=offset + start * chip)


def bit_errors(decoded, packet) -> int:
    """Fewest mismatches between ``decoded`` and the repeated ``packet`` over cyclic shifts."""
    d = np.asarray(decoded, dtype=np.int64)
    p = np.asarray(packet, dtype=np.int64)
    if d.size == 0 or p.size == 0:
        raise ParameterError("bits", "empty", "non-empty bit sequences")
    reps = int(np.ceil(d.size / p.size)) + 1
    tiled = np.tile(p, reps)
    return int(min(np.sum(tiled[s:s + d.size] != d) for s in range(p.size)))
