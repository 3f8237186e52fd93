"""Thesis Fig. 4.14–4.17 with the improved filter: the thesis setting, and rolling shutter at 1 m/s.

1. The thesis configuration (:class:`~vlcsim.positioning.montecarlo.MonteCarloConfig`'s defaults:
   one LED, 120 s, 4 px, 10 fps) run with ``filter="thesis"`` and ``filter="improved"`` (IMU biases,
   χ² gating, rolling-shutter measurement times) on the same seeded draws; the largest position
   error against the thesis's 0.1941 m, and each filter's NEES band fractions. Projected LED centres.
2. The 1 m/s line walk under four LEDs (generic640 rolling shutter, 1 ms exposure, 0.5 px): the
   improved filter with each measurement at its row's time (``timing="rolling"``) against all at
   the frame time (``"frame"``); projected centres, and at ``full`` also rendered video
   (:class:`vlcsim.video.RenderedTrials`: the detector's centroids, their RMS across and along
   the readout axis as the filter's σ).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from vlcsim.report.entry import Entry, command, pick, row

NAME = "ekf_improved"
TITLE = "Fig. 4.14–4.17 with the improved filter; rolling shutter vs frame time at 1 m/s"

#: The four-LED grid of the 1 m/s line walk (m).
GRID_M = ((0.0, 0.0, 2.8), (1.2, 0.0, 2.8), (0.0, 1.2, 2.8), (1.2, 1.2, 2.8))


def _rendered_line(runs: int, frames: int, seed: int) -> dict:
    """Position RMSE of the improved filter on rendered 1 m/s line-walk video, per timing."""
    from vlcsim.video import RenderedTrials, render_trials

    trials = RenderedTrials(render_trials(runs, frames=frames, spp=2, seed=seed, walk="line",
                                          walk_speed_m_s=1.0))
    return {t: trials.evaluate(timing=t).summary for t in ("rolling", "frame")}


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Run both comparisons (see module doc); ``out_dir/ekf_improved/`` holds the ±3σ figures."""
    from vlcsim.camera import get_preset
    from vlcsim.positioning.montecarlo import MonteCarloConfig, plot_errors, run_monte_carlo

    trials, duration_s = pick(scale, (5, 20.0), (20, 120.0), (50, 120.0))
    rs_trials, rs_duration_s = pick(scale, (4, 20.0), (10, 30.0), (20, 60.0))
    thesis = replace(MonteCarloConfig(), trials=trials, duration_s=duration_s, seed=seed)
    if duration_s < 80.0:
        thesis = replace(thesis, blocked_s=((12.0, 15.0),))
    s_th = run_monte_carlo(thesis).summary
    improved = run_monte_carlo(replace(thesis, filter="improved"))
    s_im = improved.summary
    figures = plot_errors(improved, Path(out_dir) / NAME)

    cam = get_preset("generic640")
    line = replace(MonteCarloConfig(), trials=rs_trials, duration_s=rs_duration_s, seed=seed,
                   led_positions_m=GRID_M, walk="line", walk_speed_m_s=1.0, pixel_sigma_px=0.5,
                   blocked_s=(), row_time_s=cam.row_time_s, exposure_s=1e-3, filter="improved")
    s_rs = {t: run_monte_carlo(replace(line, timing=t)).summary for t in ("rolling", "frame")}

    setting = f"thesis setting, {trials} × {duration_s:g} s, projected"
    rows = [
        row(f"largest position error, improved filter ({setting})", 0.1941,
            s_im["max_position_error_m"], "m",
            "§4.6.3, p. 87 (thesis filter, real IMU recording); vlcsim's simulated walk and its "
            "initial error drawn with σ 0.1 m per axis set the peak"),
        row("largest position error, improved − thesis filter (same draws)", None,
            s_im["max_position_error_m"] - s_th["max_position_error_m"], "m",
            f"thesis filter {s_th['max_position_error_m']:.4f} m on the same IMU/pixel draws"),
        row("largest position error after the first 10 s, improved filter", 0.1941,
            s_im["max_position_error_after_10s_m"], "m", "§4.6.3, p. 87; the initial error excluded"),
        row("RMSE position, improved filter", None, s_im["rmse_position_m"], "m",
            f"thesis filter {s_th['rmse_position_m']:.4f} m; the thesis gives the maximum only"),
    ]
    for name, s in (("improved", s_im), ("thesis", s_th)):
        for part in ("position", "orientation"):
            rows.append(row(f"steps with the {part} NEES in its 95% band, {name} filter", None,
                            s[f"nees_{part}_in_band_fraction"], "fraction",
                            f"band {s['nees_band'][0]:.2f}–{s['nees_band'][1]:.2f} for {trials} "
                            "trials; ≈ 0.95 for a consistent filter (the thesis has no NEES)"))
    rows.append(row("LED measurements rejected by the χ² gate, improved filter", None,
                    s_im["gated_fraction"], "fraction", "the thesis filter does not gate"))
    line_note = (f"1 m/s line walk, 4 LEDs, generic640 τ_row {cam.row_time_s * 1e6:.2f} µs, 1 ms, "
                 f"0.5 px, {rs_trials} × {rs_duration_s:g} s, projected; beyond the thesis (its "
                 "filter stamps every LED at the frame time)")
    for t in ("rolling", "frame"):
        rows.append(row(f"RMSE position at 1 m/s, {t} timing (projected)", None,
                        s_rs[t]["rmse_position_m"], "m", line_note))
        rows.append(row(f"mean position NEES at 1 m/s, {t} timing (projected)", None,
                        s_rs[t]["nees_position_mean"], "", f"3 for a consistent filter; {line_note}"))
        rows.append(row(f"steps with the position NEES in its 95% band at 1 m/s, {t} timing "
                        "(projected)", None, s_rs[t]["nees_position_in_band_fraction"], "fraction",
                        f"≈ 0.95 for a consistent filter; {line_note}"))
    rows.append(row("RMSE ratio rolling / frame timing at 1 m/s (projected)", None,
                    s_rs["rolling"]["rmse_position_m"] / s_rs["frame"]["rmse_position_m"], "ratio",
                    line_note))
    if scale == "full":
        runs, frames = 4, 50
        s_rd = _rendered_line(runs, frames, seed)
        for t in ("rolling", "frame"):
            rows.append(row(f"RMSE position at 1 m/s, {t} timing (rendered)", None,
                            s_rd[t]["rmse_position_m"], "m",
                            f"office line walk rendered 160×120, 2 spp, {runs} × {frames} frames; "
                            "the detector's centroids, their RMS across/along the readout axis "
                            "as the filter's σ"))
    return Entry(NAME, TITLE, figures, rows, command(NAME, scale, seed),
                 summary=f"{setting}: thesis and improved filter; 1 m/s line walk {rs_trials} × "
                         f"{rs_duration_s:g} s, rolling vs frame timing"
                         + ("; rendered line walk too" if scale == "full" else ""))
