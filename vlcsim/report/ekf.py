"""Thesis Fig. 4.14–4.17: EKF position and orientation with 3σ bounds over Monte Carlo trials.

The thesis configuration (§4.6.3) as :class:`vlcsim.positioning.montecarlo.MonteCarloConfig`'s
defaults: one LED, 50 trials × 120 s, 100 Hz BMI160 IMU, 10 fps camera with 4 px centroid noise,
initial position σ 0.1 m; ``tiny`` runs 5 trials × 20 s. The measurements are projected LED
centres (not rendered frames). Fig. 4.14/4.15 show one trial's estimate against the truth,
Fig. 4.16/4.17 every trial's error with ±3σ (:func:`~vlcsim.positioning.montecarlo.plot_errors`).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row, save_figure

NAME = "ekf"
TITLE = "Fig. 4.14–4.17 — EKF position and orientation with 3σ bounds"


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Run the Monte Carlo; trajectory and error figures, rows (see module doc)."""
    from vlcsim.positioning import quaternion as jpl
    from vlcsim.positioning.imu import handheld_walk
    from vlcsim.positioning.montecarlo import MonteCarloConfig, plot_errors, run_monte_carlo

    trials, duration_s = pick(scale, (5, 20.0), (50, 120.0), (50, 120.0))
    config = replace(MonteCarloConfig(), trials=trials, duration_s=duration_s, seed=seed)
    if duration_s < 80.0:
        config = replace(config, blocked_s=((12.0, 15.0),))
    result = run_monte_carlo(config)
    s = result.summary
    out_dir = Path(out_dir)
    error_figures = plot_errors(result, out_dir / "ekf")

    t = result.t_s
    leds = np.asarray(config.led_positions_m, dtype=float)
    truth = handheld_walk(centre_m=tuple(leds[0, :2])).sample(t)
    estimate_p = truth.position_m - result.position_error_m[0]
    estimate_q = jpl.multiply(truth.quaternion, jpl.conjugate(jpl.small_angle(
        result.angle_error_rad[0])))
    plt = pyplot()
    fig, axes = plt.subplots(3, 2, figsize=(10, 6.5), sharex=True)
    for i in range(3):
        axes[i, 0].plot(t, truth.position_m[:, i], "k-", lw=1.2, label="ground truth")
        axes[i, 0].plot(t, estimate_p[:, i], "r--", lw=0.9, label="EKF")
        axes[i, 0].set_ylabel(f"{'xyz'[i]} (m)")
        axes[i, 1].plot(t, truth.quaternion[:, i], "k-", lw=1.2, label="ground truth")
        axes[i, 1].plot(t, estimate_q[:, i], "r--", lw=0.9, label="EKF")
        axes[i, 1].set_ylabel(f"q{i + 1}")
    axes[0, 0].set_title("position corrected by the EKF (Fig. 4.14), trial 1", fontsize=10)
    axes[0, 1].set_title("orientation corrected by the EKF (Fig. 4.15), trial 1", fontsize=10)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.tight_layout()
    track = save_figure(fig, out_dir / "fig4_14_4_15.png")

    why = ("the thesis ran a real IMU recording's trajectory; vlcsim a simulated hand-held walk "
           "around the LED with two blocked intervals, so the peak error depends on the walk "
           "(yaw about the vertical through one LED is unobservable and drifts)")
    rows = [
        row(f"largest position error over {trials} trials", 0.1941, s["max_position_error_m"],
            "m", f"§4.6.3, p. 87; {why}"),
        row("largest position error after the first 10 s", 0.1941,
            s["max_position_error_after_10s_m"], "m",
            "§4.6.3, p. 87 (the thesis's maximum; vlcsim's overall maximum includes the initial "
            "error drawn with σ 0.1 m per axis)"),
        row(f"largest orientation error over {trials} trials", 0.0018,
            s["max_orientation_error_rad"], "rad", f"§4.6.3, p. 87; {why}"),
        row("position error components inside ±3σ", 1.0, s["position_within_3sigma_fraction"],
            "fraction", "p. 87: 'all the errors are within the 3σ bounds' (Fig. 4.16)"),
        row("orientation error components inside ±3σ", 1.0,
            s["orientation_within_3sigma_fraction"], "fraction",
            "p. 87 (Fig. 4.17); a consistent filter has ≈ 99.7% inside ±3σ, not all"),
        row("RMSE position", None, s["rmse_position_m"], "m", "thesis gives the maximum only"),
        row("steps with the position NEES in its 95% band", None,
            s["nees_position_in_band_fraction"], "fraction",
            "consistency (the thesis has no NEES)"),
        row("frames with the LED in view", None, s["frames_with_led_fraction"], "fraction",
            f"blocked intervals {list(config.blocked_s)} s"),
    ]
    return Entry(NAME, TITLE, [track, *error_figures], rows, command(NAME, scale, seed),
                 summary=f"{trials} trials × {duration_s:g} s, one LED, {config.imu_rate_hz:g} Hz "
                         f"IMU, {config.camera_rate_hz:g} fps, σ {config.pixel_sigma_px:g} px "
                         "(projected LED centres)")
