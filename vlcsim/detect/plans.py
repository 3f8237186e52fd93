"""Channel plans: which candidate sets a camera cannot tell apart (thesis §3.2, §3.4).

A plan is a set of tag frequencies. Row sampling at ``f_s = 1/τ_row`` folds every tone into
``[0, f_s/2]`` (``ν = f·τ_row`` → ``|ν − round(ν)|``), and a square wave carries lines at its
harmonics ``k·f`` too, folded the same way. For a profile of ``N`` rows and a window with a main
lobe of ``B`` bins, two lines closer than ``B/(N·τ_row)`` Hz (one main lobe) overlap. The
detector's rule (:func:`vlcsim.detect.detect`) takes a candidate only where a spectral peak lies
within half a lobe of it and that peak is no harmonic of a stronger line, so a plan is *safe*
when, after folding:

- every candidate lies inside the row Nyquist band (the detector refuses others);
- no two candidates are closer than a main lobe (``main lobe`` conflict);
- no candidate lies within the resolution (half a main lobe) of the 2nd–7th harmonic of another
  — "equal" to it, as the detector's rule sees it (``harmonic``, flagged
  ``aliased`` when the harmonic was above ``f_s/2`` and folded back) — on such a plan a strong tag
  reads as the other candidate where that one is absent, or hides it where it is present;
- optionally, no candidate lies within a main lobe of a foreign light's line (within half a lobe
  of its harmonics)
  (``foreign_hz``: e.g. mains ripple at 100 or 120 Hz).

``level_db`` of a harmonic conflict is the harmonic's level relative to the fundamental of a 50%
square wave after the row's box integration over τ_exp (``|sinc(k f τ)|/(k|sinc(f τ)|)``; even
harmonics vanish for an exact 50% duty cycle but come back with any other duty and with gamma
encoding, so they are checked as well); harmonics below ``min_level_db`` (default
:data:`MIN_LEVEL_DB`) are not counted.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.detect.spectrum import HARMONIC_ORDERS, WINDOWS, fold
from vlcsim.errors import ParameterError, check_choice, check_int

#: Default level below which a harmonic is no conflict (dB relative to the fundamental): a tag's
#: line 40 dB down stays below the 14 dB decision up to a 54 dB fundamental.
MIN_LEVEL_DB = -40.0


def harmonic_level_db(order: int, frequency_hz: float, exposure_s: float) -> float:
    """Level (dB) of the ``order``-th harmonic of a square wave at ``frequency_hz`` relative to its
    fundamental after a box integration over ``exposure_s``: ``|sinc(k f τ)|/(k |sinc(f τ)|)``.
    An even order (absent at exactly 50% duty, present at any other) takes the 1/k envelope."""
    k = int(order)
    if k == 1:
        return 0.0
    gain = abs(np.sinc(k * frequency_hz * exposure_s)) / max(abs(np.sinc(frequency_hz * exposure_s)),
                                                             1e-300) / k
    return float(20 * np.log10(max(gain, 1e-300)))


@dataclass(frozen=True)
class Conflict:
    """One ambiguity of a plan: candidate ``a`` (or its ``order``-th harmonic) falls within a main
    lobe of candidate ``b``; ``separation_hz`` is the folded distance."""

    kind: str
    a: object
    b: object
    frequency_a_hz: float
    frequency_b_hz: float
    order: int = 1
    aliased: bool = False
    separation_hz: float = 0.0
    level_db: float = 0.0

    def to_dict(self) -> dict:
        """Plain-dict form (for ``--json``)."""
        return dict(self.__dict__)

    def describe(self) -> str:
        """One line for a table."""
        if self.kind == "nyquist":
            return f"{self.a} ({self.frequency_a_hz:g} Hz) lies above the row Nyquist"
        what = f"{self.a} ({self.frequency_a_hz:g} Hz)"
        if self.order > 1:
            what = (f"harmonic {self.order} of {what} at {self.order * self.frequency_a_hz:g} Hz"
                    + (" (aliased)" if self.aliased else "") + f", {self.level_db:.1f} dB,")
        return (f"{what} within {self.separation_hz:.0f} Hz of {self.b} "
                f"({self.frequency_b_hz:g} Hz)")


@dataclass(frozen=True)
class PlanCheck:
    """The verdict on a plan: ``safe`` when ``conflicts`` is empty. Frequencies in Hz;
    ``spacing_hz`` is one main lobe of a ``samples``-row profile (the least safe distance)."""

    camera: str
    exposure_s: float
    window: str
    samples: int
    row_time_s: float
    nyquist_hz: float
    spacing_hz: float
    candidates_hz: dict
    conflicts: tuple

    @property
    def safe(self) -> bool:
        """No conflict."""
        return not self.conflicts

    @property
    def ambiguous_pairs(self) -> set:
        """``{(a, b), …}`` of the candidates involved in a conflict between two candidates."""
        return {(c.a, c.b) for c in self.conflicts if c.kind in ("main lobe", "harmonic")}

    def to_dict(self) -> dict:
        """Plain-dict form (for ``--json``)."""
        d = dict(self.__dict__)
        d["candidates_hz"] = {str(k): v for k, v in self.candidates_hz.items()}
        d["conflicts"] = [c.to_dict() for c in self.conflicts]
        d["safe"] = self.safe
        return d


def _plan(candidates_hz) -> dict:
    if isinstance(candidates_hz, Mapping):
        plan = dict(candidates_hz)
    else:
        plan = dict(enumerate(np.atleast_1d(np.asarray(candidates_hz, dtype=np.float64)).tolist()))
    try:
        plan = {k: float(v) for k, v in plan.items()}
    except (TypeError, ValueError):
        raise ParameterError("candidates_hz", candidates_hz, "frequencies in Hz") from None
    if not plan or not all(np.isfinite(v) and v > 0 for v in plan.values()):
        raise ParameterError("candidates_hz", candidates_hz, "a non-empty set of positive "
                             "frequencies in Hz")
    return plan


def check_plan(camera: CameraPreset | str, candidates_hz, *, exposure_s: float | None = None,
               window: str = "hann", samples: int | None = None, foreign_hz=(),
               orders=HARMONIC_ORDERS, min_level_db: float = MIN_LEVEL_DB) -> PlanCheck:
    """Which candidates of a plan are ambiguous for ``camera`` (see the module doc).

    Parameters
    ----------
    camera : CameraPreset or str
        The camera at the image size the detector sees (τ_row, rows).
    candidates_hz : sequence or mapping of float
        The plan (Hz): a list (ids = indices) or ``{led_id: frequency_hz}``.
    exposure_s : float, optional
        τ_exp (s), for the harmonics' levels; default the preset's.
    window : str
        The detector's window (sets the main lobe, Table 3.1).
    samples : int, optional
        Profile length N (rows of the smallest blob); default the whole frame.
    foreign_hz : sequence of float
        Lines of foreign lights (Hz; their harmonics are checked too), e.g. ``(100.0,)``.
    orders : sequence of int
        Harmonic orders checked (default 2nd–7th).
    min_level_db : float
        Harmonics weaker than this, relative to the fundamental after the exposure's box filter
        (``level_db``), are not conflicts (``-inf`` reports every one). Even harmonics are taken
        at the level of the odd ones next to them.
    """
    cam = get_preset(camera) if isinstance(camera, str) else camera
    plan = _plan(candidates_hz)
    check_choice("window", window, sorted(WINDOWS))
    samples = check_int("samples", cam.height if samples is None else samples, 8)
    timing = cam.rolling_shutter(exposure_s=exposure_s)
    tau, tau_exp = timing.row_time_s, timing.exposure_s
    spacing_cycles = WINDOWS[window].main_lobe_bins / samples
    conflicts = [Conflict("nyquist", k, None, f, float("nan"))
                 for k, f in plan.items() if f >= timing.nyquist_hz]
    keys = [k for k in plan if plan[k] < timing.nyquist_hz]
    sources = [(k, plan[k]) for k in keys] + [(f"foreign {f:g} Hz", float(f))
                                              for f in np.atleast_1d(foreign_hz).tolist()]
    for i, b in enumerate(keys):
        nu_b = plan[b] * tau
        for j, (a, f_a) in enumerate(sources):
            foreign = j >= len(keys)
            if j == i:
                continue
            # Fundamentals: each pair of candidates once; harmonics: every ordered pair.
            for k in ([1] if foreign or j < i else []) + [int(o) for o in orders]:
                sep = abs(float(fold(k * f_a * tau)) - nu_b)
                if sep >= (spacing_cycles if k == 1 else spacing_cycles / 2):
                    continue
                level = harmonic_level_db(k, f_a, tau_exp)
                if k > 1 and level < min_level_db:
                    continue
                conflicts.append(Conflict(
                    "main lobe" if k == 1 else "harmonic", a, b, f_a, plan[b], order=k,
                    aliased=bool(k * f_a * tau > 0.5), separation_hz=sep / tau,
                    level_db=level))
    return PlanCheck(camera=cam.name, exposure_s=tau_exp, window=window, samples=samples,
                     row_time_s=tau, nyquist_hz=timing.nyquist_hz,
                     spacing_hz=spacing_cycles / tau, candidates_hz=plan,
                     conflicts=tuple(conflicts))


def suggest_plan(camera: CameraPreset | str, count: int, *, f_min_hz: float,
                 f_max_hz: float | None = None, exposure_s: float | None = None,
                 window: str = "hann", samples: int | None = None, foreign_hz=(),
                 min_level_db: float = MIN_LEVEL_DB, step_hz: float | None = None) -> list[float]:
    """The lowest ``count`` frequencies (Hz, a grid of ``step_hz``, default a tenth of a main
    lobe) from ``f_min_hz`` up that :func:`check_plan` finds safe; found depth-first, lowest
    first. Raises ``ParameterError`` when no such plan exists in ``[f_min_hz, f_max_hz]``."""
    cam = get_preset(camera) if isinstance(camera, str) else camera
    count = check_int("count", count, 1, 64)
    base = check_plan(cam, [f_min_hz], exposure_s=exposure_s, window=window, samples=samples)
    top = base.nyquist_hz - base.spacing_hz / 2 if f_max_hz is None else float(f_max_hz)
    step = base.spacing_hz / 10 if step_hz is None else float(step_hz)
    grid = np.arange(float(f_min_hz), top + step / 2, step)
    kw = {"exposure_s": exposure_s, "window": window, "samples": samples,
          "foreign_hz": foreign_hz, "min_level_db": min_level_db}
    ok = [f for f in grid.tolist() if check_plan(cam, [f], **kw).safe]

    budget = [20000]  # plans tried, at most: the search gives up instead of running on

    def extend(plan, start):
        if len(plan) == count:
            return plan
        for idx in range(start, len(ok)):
            budget[0] -= 1
            if budget[0] < 0:
                return None
            trial = plan + [ok[idx]]
            if check_plan(cam, trial, **kw).safe:
                found = extend(trial, idx + 1)
                if found:
                    return found
        return None

    found = extend([], 0)
    if found is None:
        raise ParameterError("count", count, f"at most the number of safe channels found in "
                             f"[{f_min_hz:g}, {top:g}] Hz for camera '{cam.name}'")
    return [round(f, 6) for f in found]
