"""The channel plan for every listed camera, and which LED gets which channel.

The plan (:func:`plan_channels`) is the set of tag frequencies that
:func:`vlcsim.detect.plans.check_plan` finds safe — inside the row Nyquist band, no two within a
main lobe, no harmonic (aliased or not) within half a lobe of another channel — for **every**
camera at **every** exposure of its range (:func:`exposure_samples`: the range's ends and points
between, log-spaced), for a ``plan_rows``-row blob (the smallest the planner counts as decodable,
so the plan's lobes are those of the shortest decodable tag). Each channel is also kept above the
band's low limits (:func:`vlcsim.detect.limits.limits`: flicker, one period per frame, one lobe
above DC) and away from the exposure nulls: its fundamental keeps at least −``max_attenuation_db``
(``|sinc(f·τ_exp)|``, :func:`vlcsim.detect.limits.exposure_gain`) at every exposure of the range.
Channels come from a grid of a tenth of the narrowest lobe: from each grid frequency that is
safe alone as the first channel, the next ones up (then wrapping round to the lower ones) are
kept whenever the plan with them stays safe (greedy, as :func:`vlcsim.detect.plans.suggest_plan`
without its backtracking); the start that keeps the most channels wins. Starting at the lowest
frequency alone is poor: a low tone's harmonics fold over most of the band.

A plan holds few channels (about ``plan_rows/8`` with Hann: the capacity of §3.4), so a room's
LEDs reuse them. :func:`assign_channels` colours the LEDs so that LEDs that are seen together
from the sampled poses (the co-visibility weights of :func:`vlcsim.plan.model.covisibility`)
rarely share a channel: greedy by weight, then single-LED moves while they lower the shared
weight.
"""

from __future__ import annotations

import numpy as np

from vlcsim.detect.limits import exposure_gain, limits
from vlcsim.detect.plans import check_plan
from vlcsim.errors import ParameterError

#: Exposures per camera range at which the plan is checked (log-spaced, ends included).
EXPOSURE_SAMPLES = 5
#: Denser exposures at which a channel's exposure gain is checked (log-spaced).
GAIN_SAMPLES = 33
WINDOW = "hann"


def exposure_samples(range_s, count: int = EXPOSURE_SAMPLES) -> list[float]:
    """``count`` exposures (s) log-spaced over ``(low, high)`` (one when they are equal)."""
    lo, hi = float(range_s[0]), float(range_s[1])
    if hi <= lo * (1 + 1e-12):
        return [lo]
    return np.geomspace(lo, hi, count).tolist()


def plan_channels(setups, *, plan_rows: int, max_channels: int = 16,
                  max_attenuation_db: float = 20.0, foreign_hz=()) -> list[float]:
    """The channels (Hz, ascending) safe for every camera setup (:class:`~vlcsim.plan.model.
    CameraSetup`) over its exposure range (see the module doc); a ParameterError when none is."""
    lows, highs, steps = [], [], []
    for s in setups:
        for e in exposure_samples(s.exposure_range_s):
            lim = limits(s.camera, exposure_s=e, window=WINDOW, samples=plan_rows,
                         max_attenuation_db=max_attenuation_db)
            lows.append(max(lim.f_min_hz, 3.0 / s.camera.frame_period_s))
            highs.append(lim.nyquist_hz - lim.spacing_hz / 2)
            steps.append(lim.spacing_hz / 10)
    f_lo, f_hi, step = max(lows), min(highs), min(steps)
    if f_hi <= f_lo:
        raise ParameterError("cameras", ",".join(s.name for s in setups),
                             f"cameras with a common band (theirs is empty: {f_lo:.0f} Hz > "
                             f"{f_hi:.0f} Hz at {plan_rows} rows)")
    floor = 10 ** (-max_attenuation_db / 20)
    gain_exposures = [np.geomspace(*s.exposure_range_s, GAIN_SAMPLES) for s in setups]
    grid = [float(round(f, 3)) for f in np.arange(f_lo, f_hi + step / 2, step)
            if all(np.min(exposure_gain(f, e)) >= floor for e in gain_exposures)]
    alone = [f for f in grid
             if all(is_safe(s, [f], plan_rows=plan_rows, foreign_hz=foreign_hz) for s in setups)]
    best: list[float] = []
    for start in range(len(alone)):
        plan: list[float] = []
        for f in alone[start:] + alone[:start]:
            if len(plan) >= max_channels:
                break
            trial = sorted(plan + [f])
            if all(is_safe(s, trial, plan_rows=plan_rows, foreign_hz=foreign_hz)
                   for s in setups):
                plan = trial
        if len(plan) > len(best):
            best = plan
        if len(best) >= max_channels:
            break
    if not best:
        raise ParameterError("cameras", ",".join(s.name for s in setups),
                             "cameras that share at least one safe channel")
    plan = best
    return plan


def is_safe(setup, frequencies_hz, *, plan_rows: int, foreign_hz=()) -> bool:
    """Whether :func:`check_plan` finds the plan safe for ``setup`` at every sampled exposure."""
    return all(check_plan(setup.camera, list(frequencies_hz), exposure_s=e, window=WINDOW,
                          samples=plan_rows, foreign_hz=foreign_hz).safe
               for e in exposure_samples(setup.exposure_range_s))


def plan_report(setups, frequencies_hz, *, plan_rows: int) -> dict:
    """``{camera: {"safe": bool, "exposures_s": […], "conflicts": [str, …]}}``: the checker's
    verdict on the plan for each camera at each sampled exposure of its range."""
    out = {}
    for s in setups:
        checks = [check_plan(s.camera, list(frequencies_hz), exposure_s=e, window=WINDOW,
                             samples=plan_rows) for e in exposure_samples(s.exposure_range_s)]
        out[s.name] = {"safe": all(c.safe for c in checks),
                       "exposures_s": [c.exposure_s for c in checks],
                       "spacing_hz": checks[0].spacing_hz, "nyquist_hz": checks[0].nyquist_hz,
                       "conflicts": sorted({c.describe() for ch in checks for c in ch.conflicts})}
    return out


def assign_channels(weights, channels: int, *, passes: int = 20) -> np.ndarray:
    """``(N,)`` channel index of each LED for a symmetric ``(N, N)`` co-visibility weight
    matrix (how often two LEDs are seen together): greedy (heaviest LED first, each to the
    channel that adds the least shared weight, ties to the least used), then single-LED moves
    while one lowers the total weight of same-channel pairs."""
    w = np.asarray(weights, dtype=float)
    n = len(w)
    w = (w + w.T) / 2
    np.fill_diagonal(w, 0.0)
    out = np.full(n, -1)
    for i in np.argsort(-w.sum(axis=1), kind="stable"):
        cost = np.array([w[i, out == c].sum() for c in range(channels)])
        used = np.array([(out == c).sum() for c in range(channels)])
        out[i] = int(np.lexsort((np.arange(channels), used, cost))[0])
    for _ in range(passes):
        moved = False
        for i in range(n):
            cost = np.array([w[i, (out == c) & (np.arange(n) != i)].sum() for c in range(channels)])
            best = int(np.argmin(cost))
            if cost[best] < cost[out[i]] - 1e-12:
                out[i], moved = best, True
        if not moved:
            break
    return out


def shared_weight(weights, channel_of) -> float:
    """Total co-visibility weight of LED pairs on the same channel (each pair once)."""
    w = np.asarray(weights, dtype=float)
    c = np.asarray(channel_of)
    same = (c[:, None] == c[None, :]) & ~np.eye(len(c), dtype=bool)
    return float(np.triu(w * same, 1).sum())
