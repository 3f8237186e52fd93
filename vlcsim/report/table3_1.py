"""Thesis Table 3.1: the four windows' −3 dB width, main-lobe width and highest side lobe, measured
from each window's DTFT, and the tag spacing and capacity they give the iPhone 6 preset (§3.4).

Each window is the detector's (:func:`vlcsim.detect.spectrum.get_window`, DFT-even, N points).
Its DTFT magnitude is sampled by a zero-padded FFT (``oversample`` points per bin); the first
null is refined between samples (bounded Brent on the exact DTFT,
:func:`vlcsim.detect.spectrum.goertzel`), the −3 dB point is interpolated in dB, and the highest
side lobe is the largest magnitude beyond the first null. The main-lobe width (null to null, in
bins) over the profile length ``N·τ_row`` is the smallest tag spacing (§3.4); the capacity is
:func:`vlcsim.detect.limits.limits` for the whole 2448-row frame at 1/1000 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row, save_figure

NAME = "table3_1"
TITLE = "Table 3.1 — window characteristics, tag spacing and capacity (iPhone 6)"
#: Thesis Table 3.1 (p. 41): −3 dB width (bins), main-lobe width (bins), side lobe (dB).
THESIS = {"rect": (0.89, 2.0, -13.0), "hann": (1.44, 4.0, -31.0),
          "hamming": (1.30, 4.0, -41.0), "blackman": (1.64, 6.0, -61.5)}


def measure_window(name: str, samples: int, oversample: int) -> dict:
    """−3 dB width, main-lobe width (bins) and highest side lobe (dB) of window ``name``."""
    import scipy.optimize

    from vlcsim.detect.spectrum import get_window, goertzel

    w = get_window(name, samples)
    grid = np.arange(samples * oversample // 2 + 1) / oversample          # bins
    mag = np.abs(np.fft.rfft(w, samples * oversample))
    mag_db = 20 * np.log10(np.maximum(mag / mag[0], 1e-300))
    k = int(np.flatnonzero((mag[1:-1] < mag[:-2]) & (mag[1:-1] <= mag[2:]))[0]) + 1
    res = scipy.optimize.minimize_scalar(
        lambda b: abs(goertzel(w, b / samples)), bounds=(grid[k - 1], grid[k + 1]),
        method="bounded", options={"xatol": 1e-9})
    j = int(np.flatnonzero(mag_db <= -3.0)[0])
    half_power = np.interp(-3.0, [mag_db[j], mag_db[j - 1]], [grid[j], grid[j - 1]])
    return {"half_power_bins": 2 * float(half_power), "main_lobe_bins": 2 * float(res.x),
            "side_lobe_db": float(mag_db[k:].max()), "bins": grid, "db": mag_db}


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Measure the four windows and the resulting spacing and capacity (module doc)."""
    from vlcsim.camera import get_preset
    from vlcsim.detect.limits import limits
    from vlcsim.detect.spectrum import WINDOWS

    samples, oversample = pick(scale, (64, 64), (256, 128), (1024, 256))
    cam = get_preset("iphone6")
    frame_s = cam.height * cam.row_time_s
    rows, curves = [], {}
    for name in WINDOWS:
        m = measure_window(name, samples, oversample)
        curves[name] = m
        t3, tml, tsl = THESIS[name]
        cite = f"Table 3.1, p. 41; measured on the {samples}-point DFT-even window"
        rows += [
            row(f"{name}: −3 dB main-lobe width", t3, m["half_power_bins"], "bins", cite),
            row(f"{name}: main-lobe width (null to null)", tml, m["main_lobe_bins"], "bins",
                cite + " (thesis writes it as a frequency, e.g. 4/N)"),
            row(f"{name}: highest side lobe", tsl, m["side_lobe_db"], "dB",
                cite + ("; the classic Blackman (0.42, 0.5, 0.08) peaks at −58.1 dB, the "
                        "thesis's −61.5 dB is not this window's" if name == "blackman" else
                        "; Harris (1978) lists −43 dB for the Hamming window" if name == "hamming"
                        else "")),
        ]
        lim = limits(cam, window=name)
        rows += [
            row(f"{name}: tag spacing, 2448-row frame", None,
                m["main_lobe_bins"] / frame_s, "Hz",
                f"§3.4: spacing ≥ main-lobe width/(N·τ_row), N = {cam.height}, τ_row from the "
                "preset; the thesis gives the rule, no number"),
            row(f"{name}: capacity at 1/1000 s", None, lim.capacity, "tags",
                f"vlcsim.detect.limits: {lim.f_min_hz:.0f}–{lim.f_max_hz:.0f} Hz "
                f"(limited by {lim.f_min_by} and {lim.f_max_by}), exposure nulls removed"),
        ]

    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, m in curves.items():
        keep = m["bins"] <= 10
        ax.plot(m["bins"][keep], m["db"][keep], lw=0.9, label=name)
    ax.set_ylim(-110, 3)
    ax.set_xlabel("frequency (bins)")
    ax.set_ylabel("|W| (dB)")
    ax.set_title(f"window DTFTs, N = {samples}")
    ax.legend()
    figure = save_figure(fig, Path(out_dir) / f"{NAME}.png")
    return Entry(NAME, TITLE, [figure], rows, command(NAME, scale, seed),
                 summary=f"N = {samples}, {oversample} DTFT samples per bin; iPhone 6, "
                         f"{cam.height} rows, τ_row {cam.row_time_s * 1e6:g} µs")
