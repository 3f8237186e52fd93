"""Rolling-shutter timing: which time window every sensor row integrates (thesis §3.1).

Row ``r`` of frame ``k`` exposes over ``[t0 + k·τ_frame + r·τ_row, … + τ_exp]``, with the frame
period ``τ_frame = rows·τ_row + blanking``. All times are float64 seconds.

A sensor need not integrate for exactly the exposure it is asked for: many CMOS sensors program
their integration time in whole line periods (:func:`integration_window_s`, chosen per camera by
``CameraPreset.exposure_rounding``); ``τ_exp`` here is the window the rows integrate.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from vlcsim.errors import (
    ParameterError,
    check_choice,
    check_int,
    check_non_negative,
    check_positive,
)

#: How a sensor turns a requested exposure into its integration window (:func:`integration_window_s`).
EXPOSURE_ROUNDINGS = ("none", "floor", "nearest")
#: Relative slack of the whole-line count, so that a window already n lines long stays n lines
#: (the rule is idempotent: rounding an effective window again gives it back).
_LINE_SLACK = 1e-9


def integration_window_s(requested_s: float, *, line_time_s: float, rounding: str = "none") -> float:
    """The integration window (s) a sensor uses for a requested exposure ``requested_s``.

    ``rounding`` is a key of :data:`EXPOSURE_ROUNDINGS`: ``"none"`` integrates for exactly the
    request; ``"floor"`` and ``"nearest"`` for a whole number ``n ≥ 1`` of line periods
    ``line_time_s`` (the request truncated or rounded half up to whole lines), as a CMOS sensor
    whose integration time is programmed in lines only (its coarse integration time).
    """
    requested_s = check_positive("exposure_s", requested_s, "s")
    check_choice("exposure_rounding", rounding, EXPOSURE_ROUNDINGS)
    if rounding == "none":
        return requested_s
    line_time_s = check_positive("row_time_s", line_time_s, "s")
    lines = requested_s / line_time_s
    n = math.floor(lines * (1 + _LINE_SLACK)) if rounding == "floor" else math.floor(lines + 0.5)
    return max(1, n) * line_time_s


@dataclass(frozen=True)
class RollingShutter:
    """Timing of a rolling-shutter sensor.

    Parameters
    ----------
    rows, columns : int
        Sensor size in pixels; rows are read out one after another (the readout axis is image y).
    row_time_s : float
        τ_row, the delay between the exposure starts of consecutive rows (s).
    exposure_s : float
        τ_exp, the exposure time of every row (s); at most one frame period.
    blanking_s : float
        Vertical blanking added to ``rows·row_time_s`` to give the frame period (s).
    t0_s : float
        Exposure start of row 0 of frame 0 (s).
    requested_exposure_s : float, optional
        The exposure asked for, where the sensor rounded it to ``exposure_s``
        (:meth:`vlcsim.camera.CameraPreset.integration_time_s`); ``None``: the same.
    """

    rows: int
    columns: int
    row_time_s: float
    exposure_s: float
    blanking_s: float = 0.0
    t0_s: float = 0.0
    requested_exposure_s: float | None = field(default=None, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "rows", check_int("rows", self.rows, 1))
        object.__setattr__(self, "columns", check_int("columns", self.columns, 1))
        object.__setattr__(self, "row_time_s", check_positive("row_time_s", self.row_time_s, "s"))
        object.__setattr__(self, "exposure_s", check_positive("exposure_s", self.exposure_s, "s"))
        object.__setattr__(self, "blanking_s", check_non_negative("blanking_s", self.blanking_s, "s"))
        t0 = float(self.t0_s)
        if not np.isfinite(t0):
            raise ParameterError("t0_s", self.t0_s, "a finite number of seconds")
        object.__setattr__(self, "t0_s", t0)
        if self.requested_exposure_s is not None:
            object.__setattr__(self, "requested_exposure_s", check_positive(
                "requested_exposure_s", self.requested_exposure_s, "s"))
        if self.exposure_s > self.frame_period_s:
            raise ParameterError("exposure_s", self.exposure_s,
                                 f"a value in (0, {self.frame_period_s:g}] s (the frame period "
                                 "rows·row_time_s + blanking_s)")

    @property
    def frame_period_s(self) -> float:
        """τ_frame = rows·τ_row + blanking (s)."""
        return self.rows * self.row_time_s + self.blanking_s

    @property
    def row_rate_hz(self) -> float:
        """Row sampling rate 1/τ_row (Hz)."""
        return 1.0 / self.row_time_s

    @property
    def nyquist_hz(self) -> float:
        """Highest modulation frequency the row sampling can represent, 1/(2τ_row) (Hz)."""
        return 0.5 / self.row_time_s

    def row_start_s(self, rows=None, frame: int = 0) -> np.ndarray:
        """Exposure start of the given rows (default: all) of frame ``frame`` (s, float64)."""
        r = np.arange(self.rows) if rows is None else np.asarray(rows)
        return self.t0_s + frame * self.frame_period_s + r.astype(np.float64) * self.row_time_s

    def row_windows(self, frame: int = 0) -> np.ndarray:
        """``(rows, 2)`` float64 array of [start, end] exposure windows (s)."""
        start = self.row_start_s(frame=frame)
        return np.stack([start, start + self.exposure_s], axis=1)

    def check_frequency(self, frequency_hz: float, name: str = "frequency_hz") -> float:
        """Validate a modulation frequency against the row Nyquist limit 1/(2τ_row)."""
        f = check_positive(name, frequency_hz, "Hz")
        if f >= self.nyquist_hz:
            raise ParameterError(name, frequency_hz,
                                 f"a value in (0, {self.nyquist_hz:g}) Hz (row Nyquist 1/(2·row_time_s); "
                                 "more rows or a shorter row time raise it)")
        return f

    def digital_frequency(self, frequency_hz) -> np.ndarray:
        """Cycles per row at which a tone of ``frequency_hz`` appears in the row profile (f·τ_row)."""
        return np.asarray(frequency_hz, dtype=np.float64) * self.row_time_s

    def to_dict(self) -> dict:
        """Plain-dict form (for metadata), including the derived frame period;
        ``requested_exposure_s`` is the exposure asked for (``exposure_s`` where not rounded)."""
        d = asdict(self)
        if d["requested_exposure_s"] is None:
            d["requested_exposure_s"] = self.exposure_s
        return {**d, "frame_period_s": self.frame_period_s}
