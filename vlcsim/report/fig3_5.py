"""Thesis Fig. 3.5 and 3.6: the camera's frequency response at 1/1000 s and the three contrast cases.

Fig. 3.5: one basis render of ``wall_plain`` through a centred crop of the iPhone 6 sensor (the
native τ_row, so 10 kHz is far below the 39.5 kHz row Nyquist); for each tag frequency the frame
is composed (:func:`vlcsim.render.compose`) and exposed at 1/1000 s with sensor noise, linear
16-bit output; the row profile is divided by that of a frame lit at the waveform's mean (the
background of Algorithm 1) and the DTFT amplitude of the fundamental is taken at the tag's
digital frequency (Goertzel, Hann). A 50%-duty square wave's fundamental is ``4/π·|sinc(f·τ_exp)|``
of the mean after the division, so ``measured/(4/π)`` is compared with the closed form
``|sinc(f·τ_exp)|`` (:func:`vlcsim.detect.limits.exposure_gain`) with no fitted scale.

Fig. 3.6: the contrast (brightest − darkest row energy, in units of P_LED·s, so µs) of noise-free
composed frames in the three cases: period longer than, equal to and shorter than τ_exp.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row, save_figure

NAME = "fig3_5"
TITLE = "Fig. 3.5 / 3.6 — frequency response at 1/1000 s and the three contrast cases"
EXPOSURE_S = 1e-3
ISO = 100.0
NULL_STEP_HZ = 5.0
#: Fig. 3.6 cases: (label, tag frequency Hz). 400 Hz: period 2.5 ms > τ_exp (≥ 2τ_exp, so a row
#: can lie wholly in the on-time); 1 kHz: period = τ_exp; 3.25 kHz: period 0.31 ms < τ_exp.
CASES = (("(a) period > τ_exp", 400.0), ("(b) period = τ_exp", 1000.0),
         ("(c) period < τ_exp", 3250.0))


def contrast_closed_form_s(frequency_hz: float, exposure_s: float) -> float:
    """Brightest − darkest window integral of a 50%-duty unit square wave: ``min(r, T − r)``
    with ``r = τ_exp mod T``, capped at ``T/2`` (s)."""
    period = 1.0 / frequency_hz
    r = np.mod(exposure_s, period)
    return float(min(r, period - r, period / 2))


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Sweep the tag to 10 kHz, measure the response and the three contrasts (module doc)."""
    from vlcsim.camera import get_preset
    from vlcsim.detect.background import profile, to_gray
    from vlcsim.detect.limits import exposure_gain
    from vlcsim.detect.spectrum import get_window, goertzel
    from vlcsim.render import compose, render_basis, row_means, timing_for
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor
    from vlcsim.waveforms import Constant, Square

    width, count = pick(scale, (16, 60), (64, 500), (128, 1000))
    preset = get_preset("iphone6")
    cam = preset.cropped(width, preset.height)
    scene = load_scene("wall_plain", camera=cam, spp=4)
    basis = render_basis(scene, spp=4, seed=seed)
    (tag,) = [led.led_id for led in scene.leds]
    rng = np.random.default_rng(seed)
    sensor = {"camera": cam, "exposure_s": EXPOSURE_S, "iso": ISO, "output": "linear",
              "bit_depth_out": 16}

    def exposed(wave, timing, noise_seed):
        radiance = compose(basis, row_means(scene, timing, {tag: wave}))
        return profile(to_gray(apply_sensor(radiance, seed=noise_seed, **sensor).image))

    flat = exposed(Constant(0.5), timing_for(cam, exposure_s=EXPOSURE_S), seed * 10_000 + 9999)
    window = get_window("hann", cam.height)
    def response(freqs, first_seed):
        out = np.empty(freqs.size)
        for i, f in enumerate(freqs):
            timing = timing_for(cam, exposure_s=EXPOSURE_S, t0_s=float(rng.uniform(0, 1e-2)))
            ratio = exposed(Square(float(f), phase_rad=float(rng.uniform(0, 2 * np.pi))), timing,
                            first_seed + i) / flat
            x = (ratio - ratio.mean()) * window
            out[i] = 2 * abs(goertzel(x, f * cam.row_time_s)) / window.sum() / (4 / np.pi)
        return out

    freqs = np.linspace(100.0, 10_000.0, count)
    measured = response(freqs, seed * 10_000)
    model = exposure_gain(freqs, EXPOSURE_S)
    db = lambda a: 20 * np.log10(np.maximum(a, 1e-6))  # noqa: E731
    usable = model > 10 ** (-30 / 20)
    worst_db = float(np.max(np.abs(db(measured[usable]) - db(model[usable]))))
    fine = np.arange(900.0, 1100.0 + 1e-9, NULL_STEP_HZ)  # the first null, scanned finely
    null_hz = float(fine[np.argmin(response(fine, seed * 10_000 + 5000))])

    contrasts, steps, traces = [], [], []
    for _, f in CASES:
        means = row_means(scene, timing_for(cam, exposure_s=EXPOSURE_S), {tag: Square(f)})
        m = profile(to_gray(compose(basis, means))) / profile(to_gray(basis.leds[tag]))
        energy_s = EXPOSURE_S * m  # row energy over P_LED (s)
        contrasts.append(float(np.ptp(energy_s)))
        steps.append(float(np.max(np.abs(np.diff(energy_s)))))
        traces.append(energy_s)

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(freqs, db(measured), ".", ms=3, label="vlcsim (rendered, sensor noise)")
    dense = np.linspace(0.0, 10_000.0, 4001)
    ax.plot(dense, db(exposure_gain(dense, EXPOSURE_S)), "r-", lw=0.8,
            label="|sinc(f·τ_exp)| closed form")
    ax.set_ylim(-60, 5)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("normalized amplitude (dB)")
    ax.set_title(f"frequency response, iPhone 6 at 1/1000 s (crop {width}×{cam.height})")
    ax.legend(loc="upper right")
    fig35 = save_figure(fig, Path(out_dir) / "fig3_5.png")
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for ax, (label, f), e in zip(axes, CASES, traces, strict=True):
        ax.plot(np.arange(400), e[:400] * 1e6, lw=0.9)
        ax.set_ylabel("energy/P_LED (µs)")
        ax.set_title(f"{label}: {f:g} Hz, contrast {np.ptp(e) * 1e6:.1f} µs", fontsize=10)
    axes[-1].set_xlabel("row")
    fig.tight_layout()
    fig36 = save_figure(fig, Path(out_dir) / "fig3_6.png")

    tau_us, exp_us = preset.row_time_s * 1e6, EXPOSURE_S * 1e6
    rows = [
        row("first response null (minimum over 0.9–1.1 kHz)", 1000.0, null_hz, "Hz",
            f"p. 36: 'exceeds 1 KHz or multiple of 1 KHz … significant attenuation'; scanned in "
            f"{NULL_STEP_HZ:g} Hz steps"),
        row("largest |vlcsim − closed form| where the model > −30 dB", None, worst_db, "dB",
            f"{count} tags 0.1–10 kHz; the thesis's Fig. 3.5 is a measured curve (no numbers)"),
        row("response at 1.5 kHz", None, float(np.interp(1500.0, freqs, db(measured))), "dB",
            f"closed form {float(db(exposure_gain(1500.0, EXPOSURE_S))):.1f} dB"),
    ]
    thesis_contrast = (exp_us, 0.0, tau_us)
    for (label, f), c, t in zip(CASES, contrasts, thesis_contrast, strict=True):
        note = (f"Fig. 3.6, p. 36; closed form min(r, T − r), r = τ_exp mod T: "
                f"{contrast_closed_form_s(f, EXPOSURE_S) * 1e6:.2f} µs")
        if label.startswith("(c)"):
            note += (f". The thesis's P_LED·τ_readout is the largest step between adjacent rows "
                     f"({steps[2] * 1e6:.2f} µs here), not brightest − darkest")
        rows.append(row(f"contrast {label}, {f:g} Hz", t, c * 1e6, "µs × P_LED", note))
    rows.append(row("largest adjacent-row step, case (c)", tau_us, steps[2] * 1e6, "µs × P_LED",
                    "p. 36: P_LED·τ_readout"))
    return Entry(NAME, TITLE, [fig35, fig36], rows, command(NAME, scale, seed),
                 summary=f"wall_plain, iPhone 6 crop {width}×{cam.height} at native τ_row, "
                         f"{count} tags, ISO {ISO:g}, linear 16-bit output")
