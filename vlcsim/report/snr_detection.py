"""Thesis §3.3.1: detection probability against SNR around the 14 dB rule (Eq. 3.1–3.6).

Synthetic row profiles ``y[n] = cos(2πν_i n + φ) + σ·u[n]`` (ν_i = 800 Hz·τ_row of the iPhone 6,
φ uniform, u white Gaussian, all from one seeded generator) with σ set so that the true SNR of
Eq. 3.6, ``(½Σw)²/(σ²Σw²)`` for the Hann window, takes each value of a grid. The detector
(:func:`vlcsim.detect.spectrum.analyze`: Goertzel DTFT at ν_i, noise power from the spectrum's
median) decides presence at :data:`~vlcsim.detect.spectrum.SNR_THRESHOLD_DB`. The empirical
detection probability is set beside the closed form for a known noise power: ``2|X|²/(σ²Σw²)``
is non-central χ² with 2 degrees of freedom and non-centrality ``2·SNR``, so
``P_d = ncx2.sf(2·25, 2, 2·SNR)`` and the false-alarm probability is ``e^{−25}``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row, save_figure

NAME = "snr_detection"
TITLE = "§3.3.1 — detection probability against SNR around the 14 dB rule"
TAG_HZ = 800.0


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Monte Carlo detection probability and false alarms (see module doc)."""
    from scipy.stats import ncx2

    from vlcsim.camera import get_preset
    from vlcsim.detect.spectrum import SNR_THRESHOLD_DB, analyze, get_window

    samples, step_db, trials, noise_only = pick(scale, (512, 2.0, 100, 300),
                                                (1024, 1.0, 1000, 5000),
                                                (2448, 0.5, 2000, 20000))
    tau = get_preset("iphone6").row_time_s
    w = get_window("hann", samples)
    amplitude = 0.5 * w.sum()                       # |X(ν_i)| of a unit cosine, Eq. 3.4
    snr_grid_db = np.arange(4.0, 24.0 + 1e-9, step_db)
    rng = np.random.default_rng(seed)
    n = np.arange(samples)
    nu = TAG_HZ * tau

    def measured_snr_db(sigma: float, signal: bool) -> float:
        phase = rng.uniform(0, 2 * np.pi)
        y = (np.cos(2 * np.pi * nu * n + phase) if signal else 0.0) \
            + sigma * rng.standard_normal(samples)
        return analyze(y, row_time_s=tau, candidates_hz=[TAG_HZ], window="hann").snr_db[0]

    p_detect = []
    for snr_db in snr_grid_db:
        sigma = amplitude / np.sqrt(10 ** (snr_db / 10) * np.sum(w**2))
        hits = [measured_snr_db(sigma, True) >= SNR_THRESHOLD_DB for _ in range(trials)]
        p_detect.append(float(np.mean(hits)))
    p_detect = np.array(p_detect)
    false = sum(measured_snr_db(1.0, False) >= SNR_THRESHOLD_DB for _ in range(noise_only))
    threshold = 10 ** (SNR_THRESHOLD_DB / 10)
    closed = ncx2.sf(2 * threshold, 2, 2 * 10 ** (snr_grid_db / 10))
    # The true SNR where the empirical curve crosses 50% (and 90%), linear interpolation.
    cross = {p: float(np.interp(p, np.maximum.accumulate(p_detect), snr_grid_db))
             for p in (0.5, 0.9)}
    closed50 = float(np.interp(0.5, closed, snr_grid_db))

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.5, 4))
    ax.plot(snr_grid_db, p_detect, "o-", ms=4, label=f"vlcsim detector ({trials} profiles each)")
    fine = np.linspace(snr_grid_db[0], snr_grid_db[-1], 400)
    ax.plot(fine, ncx2.sf(2 * threshold, 2, 2 * 10 ** (fine / 10)), "r-", lw=0.9,
            label="closed form (known noise power)")
    ax.axvline(SNR_THRESHOLD_DB, color="grey", ls="--", lw=0.8, label="14 dB rule")
    ax.set_xlabel("true SNR, Eq. 3.6 (dB)")
    ax.set_ylabel("detection probability")
    ax.set_title(f"{TAG_HZ:g} Hz tag, N = {samples} rows, Hann")
    ax.legend(loc="lower right")
    figure = save_figure(fig, Path(out_dir) / f"{NAME}.png")

    cite = "§3.3.1, p. 39: 'a 14 dB SNR (25 in absolute value) usually assures a reliable detection'"
    rows = [
        row("true SNR where detection probability = 50%", SNR_THRESHOLD_DB, cross[0.5], "dB",
            f"{cite}; closed form {closed50:.2f} dB (the measured SNR is signal plus noise over "
            "noise, so the 50% point sits just below the threshold)"),
        row("true SNR where detection probability = 90%", None, cross[0.9], "dB",
            f"closed form {float(np.interp(0.9, closed, snr_grid_db)):.2f} dB"),
        row("detection probability at 17 dB", None, float(np.interp(17.0, snr_grid_db, p_detect)),
            "", f"closed form {float(ncx2.sf(2 * threshold, 2, 2 * 10 ** 1.7)):.3f}"),
        row("false alarms with noise only", None, false / noise_only, "per profile",
            f"{false} of {noise_only}; closed form e^-25 = {np.exp(-threshold):.1e} for a known "
            "noise power (the thesis's 'high probability of signal presence')"),
    ]
    return Entry(NAME, TITLE, [figure], rows, command(NAME, scale, seed),
                 summary=f"N = {samples}, SNR {snr_grid_db[0]:g}–{snr_grid_db[-1]:g} dB in "
                         f"{step_db:g} dB steps, {trials} profiles per step, {noise_only} "
                         "noise-only profiles")
