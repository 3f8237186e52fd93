"""Thesis Fig. 3.3: the banded wall at 1/200, 1/1000, 1/8000 s (ISO 1600) and 1/8000 s ISO 200.

One basis render of ``wall_plain`` (the iPhone 6 preset binned), four frames composed at the
four exposures (:func:`vlcsim.render.compose`) and exposed at the four ISOs. The thesis does not
give the tag frequency; 700 Hz keeps a half period over at 1/200 s (an 800 Hz tag has exactly
four periods per 1/200 s exposure and leaves no bands, Fig. 3.6b). The scene's light is scaled
so that 1/200 s at ISO 1600 fills 70% of the white level (the thesis's light level is unknown).

Per panel: the band period (rows of the full 2448-row sensor) from the profile's spectral peak,
the band contrast (Michelson, 5th–95th percentile of the linear row profile), and the noise
(noisy − noiseless frame, 8-bit codes).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vlcsim.report.entry import Entry, command, pick, pyplot, row, save_figure

NAME = "fig3_3"
TITLE = "Fig. 3.3 — band images at four shutter/ISO settings"
PANELS = ((1 / 200, 1600.0), (1 / 1000, 1600.0), (1 / 8000, 1600.0), (1 / 8000, 200.0))
TAG_HZ = 700.0
BRIGHTEST_FILL = 0.7


def run(scale: str, out_dir, seed: int = 0) -> Entry:
    """Four panels, their band period, contrast and noise (see module doc)."""
    from vlcsim.camera import get_preset
    from vlcsim.detect.background import detrend, profile
    from vlcsim.detect.spectrum import find_peak, prepare
    from vlcsim.render import compose, render_basis, row_means, timing_for
    from vlcsim.scene import load_scene
    from vlcsim.sensor import NoiseSwitches, apply_sensor, decode_image, photons_per_radiance
    from vlcsim.waveforms import Square

    width, spp = pick(scale, (160, 4), (816, 16), (1632, 32))
    preset = get_preset("iphone6")
    cam = preset.scaled(width)
    scene = load_scene("wall_plain", camera=cam, spp=spp)
    basis = render_basis(scene, spp=spp, seed=seed)
    (tag,) = [led.led_id for led in scene.leds]
    wave = Square(TAG_HZ, phase_rad=float(np.random.default_rng(seed).uniform(0, 2 * np.pi)))
    # Light scale: the mean frame (m = ½) at the first panel reaches BRIGHTEST_FILL of full well.
    exp0, iso0 = PANELS[0]
    mean_e = float(np.mean(0.5 * basis.leds[tag][..., 1]) * photons_per_radiance(cam, exp0)[1]
                   * cam.quantum_efficiency[1])
    light = BRIGHTEST_FILL * cam.saturation_capacity_e(iso0) / max(mean_e, 1e-30)
    images, periods, contrasts, noises = [], [], [], []
    for i, (exposure_s, iso) in enumerate(PANELS):
        timing = timing_for(cam, exposure_s=exposure_s)
        radiance = light * compose(basis, row_means(scene, timing, {tag: wave}))
        kw = {"camera": cam, "exposure_s": exposure_s, "iso": iso}
        noisy = apply_sensor(radiance, seed=seed * 100 + i, **kw).image
        clean = apply_sensor(radiance, noise=NoiseSwitches.only("quantization"), **kw).image
        images.append(noisy)
        lin = profile(decode_image(noisy[..., 1], output="gamma"))
        nu = find_peak(prepare(detrend(lin), window="hann"),
                       band_cycles=(0.5 * TAG_HZ * cam.row_time_s, 1.5 * TAG_HZ * cam.row_time_s),
                       window="hann")
        periods.append(np.nan if nu is None else preset.height / (nu * cam.height))
        lo, hi = np.percentile(lin, [5, 95])
        contrasts.append(float((hi - lo) / (hi + lo)) if hi + lo > 0 else 0.0)
        ok = (noisy < 255) & (clean < 255)
        noises.append(float((noisy.astype(float) - clean)[ok].std()) if ok.any() else np.nan)

    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(8, 6.4))
    for ax, img, (exposure_s, iso), letter in zip(axes.ravel(), images, PANELS, "abcd",
                                                  strict=True):
        ax.imshow(img)
        ax.set_title(f"({letter}) 1/{round(1 / exposure_s)} s, ISO {iso:g}")
        ax.axis("off")
    fig.tight_layout()
    figure = save_figure(fig, Path(out_dir) / f"{NAME}.png")

    expected = 1.0 / (TAG_HZ * preset.row_time_s)
    label = [f"({c}) 1/{round(1 / e)} s ISO {s:g}" for c, (e, s) in zip("abcd", PANELS,
                                                                       strict=True)]
    rows = [row(f"band period {lab}", None, p, "rows (2448-row sensor)",
                f"Fig. 3.3, p. 33 (no number); 1/(f·τ_row) = {expected:.1f} rows at {TAG_HZ:g} Hz")
            for lab, p in zip(label, periods, strict=True) if np.isfinite(p)]
    spread = float(np.nanmax(periods) / np.nanmin(periods) - 1)
    rows.append(row("band period spread over the panels (max/min − 1)", 0.0, spread, "",
                    "p. 32: 'the interval between two adjacent bright bands is the same "
                    "regardless of exposure time'"))
    rows += [row(f"band contrast {lab}", None, c, "Michelson",
                 "p. 32: shorter exposure, sharper bands (thesis gives no number)")
             for lab, c in zip(label, contrasts, strict=True)]
    rows += [row(f"noise {lab}", None, n, "DN (8 bit)",
                 "p. 32: raising ISO compensates a short exposure at the cost of noise")
             for lab, n in zip(label[2:], noises[2:], strict=True) if np.isfinite(n)]
    return Entry(NAME, TITLE, [figure], rows, command(NAME, scale, seed),
                 summary=f"wall_plain, iPhone 6 binned to {cam.width}×{cam.height}, {spp} spp, "
                         f"{TAG_HZ:g} Hz tag")
