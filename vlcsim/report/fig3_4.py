"""Thesis Fig. 3.4 and 3.9: spectra of the background, the signal and the background-removed signal.

The ``wall`` scene (stripes whose row frequency is near the tag, an 800 Hz tag out of view, a
uniform ambient light :data:`AMBIENT`) is rendered once per light; a signal frame (1/1000 s,
ISO 320) and a background frame (10 ms, eight whole tag periods so no bands, ISO 32: the same
brightness) are composed and exposed. Spectra: the Hann-windowed, zero-padded FFT amplitude of
the row profile minus its cubic trend (Algorithm 1), each normalised to its largest value above
one main lobe, for the background, the signal, and the signal divided by the background
(Eq. 3.9 on row means, :func:`vlcsim.detect.background.division_profile`). The SNR at 800 Hz
(Eq. 3.6, :func:`vlcsim.detect.spectrum.analyze`, Hann) is taken on the whole-frame profile
without and with the division.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row, save_figure

NAME = "fig3_4"
TITLE = "Fig. 3.4 / 3.9 — spectra of background, signal, background-removed signal"
TAG_HZ = 800.0
SIGNAL = (1e-3, 320.0)        # exposure (s), ISO
BACKGROUND = (10e-3, 32.0)    # eight whole 800 Hz periods: every row sees the same mean
PLOT_HZ = 2500.0
#: Uniform ambient radiance (W·sr⁻¹·m⁻²): the thesis's "strong ambient light" (p. 47), which the
#: wallpaper reflects; 1.0 puts its stripes above the tag as in Fig. 3.9b (the thesis gives no level).
AMBIENT = 1.0
OVERSAMPLE = 8


def spectrum(profile_values, row_time_s: float):
    """(frequencies Hz, normalised amplitude) of a detrended, Hann-windowed, zero-padded FFT."""
    from vlcsim.detect.background import detrend
    from vlcsim.detect.spectrum import WINDOWS, prepare

    xw = prepare(detrend(profile_values), window="hann")
    n = xw.size
    f = np.fft.rfftfreq(OVERSAMPLE * n, d=row_time_s)
    amp = np.abs(np.fft.rfft(xw, OVERSAMPLE * n))
    above = (f >= WINDOWS["hann"].main_lobe_bins / (n * row_time_s)) & (f <= PLOT_HZ)
    return f, amp / amp[above].max()


def peak_hz(profile_values, row_time_s: float, lo_hz: float, hi_hz: float) -> float:
    """The strongest peak (Hz) of the detrended profile between ``lo_hz`` and ``hi_hz``."""
    from vlcsim.detect.background import detrend
    from vlcsim.detect.spectrum import find_peak, prepare

    nu = find_peak(prepare(detrend(profile_values), window="hann"),
                   band_cycles=(lo_hz * row_time_s, hi_hz * row_time_s), window="hann")
    return np.nan if nu is None else nu / row_time_s


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Render, expose, remove the background; spectra figure and rows (see module doc)."""
    from vlcsim.camera import get_preset
    from vlcsim.detect.background import detrend, division_profile, profile, to_gray
    from vlcsim.detect.spectrum import analyze
    from vlcsim.render import compose, render_basis, row_means, timing_for
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor
    from vlcsim.waveforms import Square

    width, spp = pick(scale, (240, 4), (816, 16), (1632, 32))
    cam = get_preset("iphone6").scaled(width)
    scene = load_scene("wall", camera=cam, spp=spp, params={"ambient": AMBIENT})
    basis = render_basis(scene, spp=spp, seed=seed)
    (tag,) = [led.led_id for led in scene.leds]
    rng = np.random.default_rng(seed)
    wave = Square(TAG_HZ, phase_rad=float(rng.uniform(0, 2 * np.pi)))

    def shot(exposure_s, iso, noise_seed):
        timing = timing_for(cam, exposure_s=exposure_s, t0_s=float(rng.uniform(0, 1e-2)))
        return to_gray(apply_sensor(compose(basis, row_means(scene, timing, {tag: wave})),
                                    camera=cam, exposure_s=exposure_s, iso=iso,
                                    seed=noise_seed).image)

    signal, background = shot(*SIGNAL, seed * 10 + 1), shot(*BACKGROUND, seed * 10 + 2)
    tau = cam.row_time_s
    profiles = {"background": profile(background), "signal": profile(signal),
                "background removed": division_profile(signal, background)}
    spectra = {k: spectrum(p, tau) for k, p in profiles.items()}
    fundamental = peak_hz(profiles["background"], tau, 150.0, 500.0)
    harmonic = peak_hz(profiles["background"], tau, 2.5 * fundamental, 3.5 * fundamental)
    tag_peak = peak_hz(profiles["background removed"], tau, 0.75 * TAG_HZ, 1.25 * TAG_HZ)
    at_tag = {k: float(np.interp(tag_peak, f, a)) for k, (f, a) in spectra.items()}
    snr = {m: analyze(detrend(profiles[k]), row_time_s=tau, candidates_hz=[TAG_HZ]).snr_db[0]
           for m, k in (("none", "signal"), ("division", "background removed"))}

    plt = pyplot()
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    for ax, (name, (f, a)) in zip(axes, spectra.items(), strict=True):
        keep = f <= PLOT_HZ
        ax.plot(f[keep], a[keep], lw=0.9)
        ax.plot([tag_peak], [at_tag[name]], "rv")
        ax.annotate(f"X: {tag_peak:.1f}\nY: {at_tag[name]:.3f}", (tag_peak, at_tag[name]),
                    textcoords="offset points", xytext=(8, 4), fontsize=8)
        ax.set_ylim(0, 1.1)
        ax.set_ylabel("normalized FFT amplitude")
        ax.set_title(f"{name} (wallpaper {fundamental:.0f} Hz, tag {TAG_HZ:g} Hz)", fontsize=10)
    axes[-1].set_xlabel("Hz")
    fig.tight_layout()
    figure = save_figure(fig, Path(out_dir) / f"{NAME}.png")

    cite = "Fig. 3.4 (b)–(d), p. 35"
    sim = "the simulated wallpaper was designed for this pattern; the thesis photographed a real one"
    rows = [
        row("wallpaper pattern fundamental", 290.0, fundamental, "Hz", f"§3.5, p. 47; {sim}"),
        row("background peak near 3× the fundamental", 870.0, harmonic, "Hz",
            "Fig. 3.9a, p. 47 (the real wallpaper's 3rd harmonic); the simulated stripes have "
            "random widths (vlcsim.textures), which spreads the harmonics instead of one line"),
        row("tag peak after background removal", 806.8, tag_peak, "Hz",
            f"{cite} (an 800 Hz tag; the thesis's real LED driver read 806.8 Hz)"),
        row("normalised amplitude at the tag, background", 0.1917, at_tag["background"], "",
            f"{cite}b; the leakage of the wallpaper near 800 Hz depends on the pattern"),
        row("normalised amplitude at the tag, signal", 0.234, at_tag["signal"], "",
            f"{cite}c; the tag submerged by the background"),
        row("normalised amplitude at the tag, background removed", 1.0,
            at_tag["background removed"], "", f"{cite}d; the tag is the largest peak"),
        row("SNR at 800 Hz, no removal", None, snr["none"], "dB",
            "Eq. 3.6; p. 47: 'the signal is submerged by the background … not detectable' (no "
            "SNR given); the noise floor here is the spectrum's median, which the wallpaper's "
            "few strong lines barely raise"),
        row("SNR at 800 Hz, division", None, snr["division"], "dB",
            "Eq. 3.6 after Eq. 3.9 (row-mean division)"),
    ]
    return Entry(NAME, TITLE, [figure], rows, command(NAME, scale, seed),
                 summary=f"wall, iPhone 6 binned to {cam.width}×{cam.height}, {spp} spp; signal "
                         f"1/1000 s ISO 320, background 10 ms ISO 32")
