"""Thesis Fig. 3.2: peak digital frequency against tag frequency (200–2000 Hz) and the fitted τ_row.

The ``wall_plain`` scene (a uniform wall lit by one tag out of view) is rendered once per light
(:func:`vlcsim.render.render_basis`) through a centred crop of the iPhone 6 sensor, which keeps
the native τ_row (so the digital frequency is in the thesis's cycles per row of the 3264×2448
frame). For each tag frequency the frame is composed with the exact window means of a square
wave of random phase at 1/1000 s, passed through the sensor, reduced to a row profile, and its
DTFT peak is found between bins; a line through (f, ν) gives τ_row
(:func:`vlcsim.detect.calibration.calibrate_row_time`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row, save_figure

NAME = "fig3_2"
TITLE = "Fig. 3.2 — digital vs analog frequency, fitted τ_row"
EXPOSURE_S = 1e-3
ISO = 100.0


def sweep_frequencies(count: int, exposure_s: float = EXPOSURE_S) -> np.ndarray:
    """``count`` frequencies over 200–2000 Hz, moved off the exposure nulls ``k/τ_exp``.

    A tag with a whole number of periods per exposure leaves no bands (Fig. 3.6b), so a
    frequency within 5% of a period of a null moves 15% of ``1/τ_exp`` below it.
    """
    f = np.linspace(200.0, 2000.0, count)
    cycles = f * exposure_s
    near = (np.rint(cycles) >= 1) & (np.abs(cycles - np.rint(cycles)) < 0.05)
    return np.where(near, (np.rint(cycles) - 0.15) / exposure_s, f)


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Render, sweep the tag, fit τ_row; figure and rows (see module doc)."""
    from vlcsim.camera import get_preset
    from vlcsim.detect.background import profile, to_gray
    from vlcsim.detect.calibration import calibrate_row_time
    from vlcsim.render import compose, render_basis, row_means, timing_for
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor
    from vlcsim.waveforms import Square

    width, rows, count = pick(scale, (16, 2448, 5), (64, 2448, 19), (256, 2448, 37))
    preset = get_preset("iphone6")
    cam = preset.cropped(width, rows)
    scene = load_scene("wall_plain", camera=cam, spp=4)
    basis = render_basis(scene, spp=4, seed=seed)
    (tag,) = [led.led_id for led in scene.leds]
    rng = np.random.default_rng(seed)
    freqs = sweep_frequencies(count)
    profiles = []
    for i, f in enumerate(freqs):
        timing = timing_for(cam, exposure_s=EXPOSURE_S, t0_s=float(rng.uniform(0, 1e-2)))
        wave = Square(float(f), phase_rad=float(rng.uniform(0, 2 * np.pi)))
        image = apply_sensor(compose(basis, row_means(scene, timing, {tag: wave})), camera=cam,
                             exposure_s=EXPOSURE_S, iso=ISO, seed=seed * 1000 + i).image
        profiles.append(profile(to_gray(image)))
    fit = calibrate_row_time(profiles, freqs)
    tau = fit.row_time_s

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(freqs, fit.peak_cycles_per_row, "o", label="measured digital frequency")
    ax.plot(freqs, fit.intercept_cycles + tau * freqs, "r-", label="linear fit")
    ax.set_xlabel("analog frequency (Hz)")
    ax.set_ylabel("digital frequency (cycles/row)")
    ax.set_title(f"τ_row = {tau * 1e6:.3f} µs (iPhone 6 crop {width}×{rows}, 1/1000 s)")
    ax.legend()
    figure = save_figure(fig, Path(out_dir) / f"{NAME}.png")

    configured = preset.row_time_s
    why = (f"rendered iPhone 6 preset, whose configured τ_row is the thesis's "
           f"{configured * 1e6:g} µs: the fit recovers it to {tau / configured - 1:+.4%} "
           f"(±{fit.stderr_s * 1e6:.2g} µs); the thesis measured a real phone")
    rows_out = [
        row("τ_row (fitted slope)", 12.65, tau * 1e6, "µs", "Fig. 3.2 caption, p. 31; " + why),
        row("row sampling rate f_s = 1/τ_row", 79.0, 1e-3 / tau, "kHz", "§3.1.2, p. 31"),
        row("row Nyquist 1/(2τ_row)", 39.5, 0.5e-3 / tau, "kHz", "§3.2.2, p. 34"),
        row("linear-fit correlation r", None, fit.r_value, "",
            f"{count} tags over 200–2000 Hz; thesis shows the fit only as a line"),
    ]
    return Entry(NAME, TITLE, [figure], rows_out, command(NAME, scale, seed),
                 summary=f"{count} tags, crop {width}×{rows} at native τ_row, 4 spp")
