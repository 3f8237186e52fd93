"""Fit the ``luxapose_rig`` twin's domes to the real photos' bright bands.

    python experiments/fit_luxapose_leds.py [--per-led-scale] [--json]

For each LED detected in each photo (:mod:`vlcsim.report.twin`'s PnP pose), the central rows of
every bright band within :data:`BAND_SPAN` of the blob's height around its centroid, as gray
codes against the radius at the LED in mm (``√(Δx² + Δy²)`` pixels × distance / f: a band off
the centre cuts the dome along a chord). Model: the code the lumia1020 sensor and ISP give a
radiance ``A·p(r/s)`` (``p`` the dome's exponential-skirt profile, shared ``edge`` and
``skirt_length``; ``s`` one scale for the rig's alike LEDs, or one per LED with
``--per-led-scale``; ``A`` a level per view), with the code-vs-radiance map measured through the
twin's own pipeline (``apply_sensor`` → ``phone_jpeg`` on a radiance ramp), so saturated cores
constrain only their skirts. The loss is robust (soft-L1 with a scale of
:data:`OUTLIER_SCALE_CODES`): the photos' off-centre chip hot spots, which a radial profile
cannot carry, count as outliers instead of pulling the dome's level up (fitting the brightest
band alone with squares made the far-off-axis views' bands 1.4–1.7× too bright). Then
``log A = log(L₀ per cd · I_led) + n·log cos θ + log falloff`` over the eight views gives the
beam exponent ``n`` (three LEDs are seen in both photos, at different θ) and each LED's
intensity (cd). The least squares has shallow local minima, so it starts from each of
:data:`LOG_LEVEL_STARTS` and keeps the lowest. The shape is 1.6 × the fitted scale (the skirt is
0.3 % of the core there). Prints the scene parameters (``vlcsim/data/scenes/luxapose_rig.xml`` holds them).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import scipy.optimize

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.detect.background import to_gray  # noqa: E402
from vlcsim.io import read_image  # noqa: E402
from vlcsim.isp import get_isp, phone_jpeg  # noqa: E402
from vlcsim.luminaire import Luminaire, Profile, profile_value  # noqa: E402
from vlcsim.report import twin  # noqa: E402
from vlcsim.scene import list_leds  # noqa: E402
from vlcsim.sensor import apply_sensor, lens_falloff  # noqa: E402
from vlcsim.spectral import DEFAULT_CAMERA  # noqa: E402

SHAPE = 1.6
MAX_MM = 40.0
#: Bright bands whose centre lies within this share of the blob's height from its centroid.
BAND_SPAN = 0.3
#: Soft-L1 scale of the residuals (codes): about the rms of the profile fit without hot spots.
OUTLIER_SCALE_CODES = 10.0
#: Gray codes at or above this are saturated (the photos' cores): censored in the fit.
SATURATED = 250.0
#: Starting values of every view's log level ``log A`` (the fit keeps the lowest cost).
LOG_LEVEL_STARTS = (0.5, 1.0, 1.5, 2.0)


def code_map(camera, period_rows: int = 16) -> np.ndarray:
    """Rows (radiance W·sr⁻¹·m⁻², mean gray code) of the twin's sensor → ISP → JPEG on a ramp
    across the rows, banded along them (50 % duty, ``period_rows``) as the blobs are: the code of
    the bright bands' central rows, where the cross profiles are taken (demosaicing and 4:2:0
    chroma mix each band with its dark neighbours)."""
    crop = replace(camera, width=512, height=256, cx_px=255.5, cy_px=127.5)
    ramp = np.geomspace(1e-3, 60.0, 512, dtype=np.float32)
    on = (np.arange(256) % period_rows) < period_rows // 2
    radiance = (ramp[None, :, None] * on[:, None, None]).repeat(3, axis=2).astype(np.float32)
    out = apply_sensor(radiance, camera=crop, exposure_s=twin.EXPOSURE_S, iso=twin.ISO, seed=1,
                       bayer=True, output="raw", falloff=False)
    _, rgb = phone_jpeg(out.raw_dn, settings=get_isp("lumia1020"), black_level_dn=out.black_level_dn,
                        white_level_dn=out.white_level_dn, bayer_pattern=crop.bayer_pattern)
    centre = (np.arange(256) % period_rows == period_rows // 4) & (np.arange(256) >= 16) & \
        (np.arange(256) < 240)
    rows = np.flatnonzero(centre)
    gray = to_gray(rgb).astype(np.float64)[np.concatenate([rows - 1, rows, rows + 1])][:, 8:-8].mean(axis=0)
    return np.column_stack([ramp[8:-8], gray])


def band_profiles(camera) -> list:
    """(photo, led_id, radius_mm, codes, θ rad, falloff) of every detected LED view: the central
    rows of its bright bands (see the module docstring), concatenated."""
    leds = {led.led_id: led for led in list_leds("luxapose_rig")}
    fall = lens_falloff(camera)
    views = []
    for name in twin.PHOTOS:
        real = twin.sensor_view(read_image(twin.REAL / name))
        pose, found = twin.solve_pose(real, camera, list(leds.values()))
        gray = to_gray(real).astype(np.float64)
        for d in found:
            cx, cy = d.centroid_px
            v = np.asarray(leds[d.led_id].centre_m) - pose[:3, 3]
            dist = float(np.linalg.norm(v))
            period = 1 / (d.peak_frequency_hz * camera.row_time_s)
            y0 = int(cy - period / 2)
            band = gray[y0:y0 + int(period) + 1, int(cx) - 3:int(cx) + 4].mean(axis=1)
            ys, q = y0 + int(np.argmax(band)), max(1, int(period / 8))
            x = np.arange(int(cx) - 250, int(cx) + 250)
            span = BAND_SPAN * (d.bbox_px[3] - d.bbox_px[1])
            ks = np.arange(np.ceil((cy - span - ys) / period), np.floor((cy + span - ys) / period) + 1)
            centres = [int(round(ys + k * period)) for k in ks]
            prof = np.concatenate([gray[c - q:c + q + 1, x].mean(axis=0) for c in centres])
            r_mm = np.concatenate([np.hypot(x - cx, c - cy) for c in centres]) * dist / camera.fx_px * 1000
            keep = r_mm < MAX_MM
            views.append((name, d.led_id, r_mm[keep], prof[keep], float(np.arccos(v[2] / dist)),
                          float(fall[int(cy), int(cx)])))
    return views


def fit(views, cmap, *, shared_scale: bool = True) -> dict:
    """Robust least squares in codes (see the module docstring); returns the scene parameters.
    ``shared_scale``: one scale for every LED (alike LEDs; only their intensities differ)."""
    ids = sorted({v[1] for v in views})
    scale_of = (lambda led: 0) if shared_scale else ids.index
    n_scales = 1 if shared_scale else len(ids)
    log_u, codes = np.log(cmap[:, 0]), cmap[:, 1]

    def residuals(p):
        out = []
        for i, (_, led, r_mm, prof, _, _) in enumerate(views):
            profile = Profile(edge=p[0], skirt_level=1.0, skirt_length=p[1])
            u = np.exp(p[2 + n_scales + i]) * profile_value(r_mm / p[2 + scale_of(led)], 0 * r_mm,
                                                            profile, disk=True)
            model = np.interp(np.log(np.maximum(u, 1e-4)), log_u, codes)
            # Saturated samples are censored: only a model below them is an error.
            sat = prof >= SATURATED
            out.append(np.where(sat, np.minimum(model - prof, 0.0), model - prof))
        return np.concatenate(out)

    n_ids, n_views = len(ids), len(views)
    lo = [0.01, 0.02] + [10.0] * n_scales + [-5.0] * n_views
    hi = [1.0, 2.0] + [60.0] * n_scales + [8.0] * n_views
    best = min((scipy.optimize.least_squares(residuals, [0.12, 0.15] + [30.0] * n_scales + [a] * n_views,
                                             bounds=(lo, hi), loss="soft_l1",
                                             f_scale=OUTLIER_SCALE_CODES) for a in LOG_LEVEL_STARTS),
               key=lambda r: r.cost)
    edge, length = best.x[:2]
    scale = {led: best.x[2 + scale_of(led)] for led in ids}
    log_a = best.x[2 + n_scales:]
    design = np.zeros((n_views, n_ids + 1))
    for i, v in enumerate(views):
        design[i, ids.index(v[1])] = 1.0
        design[i, -1] = np.log(np.cos(v[4]))
    sol, *_ = np.linalg.lstsq(design, log_a - np.log([v[5] for v in views]), rcond=None)
    profile = Profile(edge=edge / SHAPE, skirt_level=1.0, skirt_length=length / SHAPE)
    params = {"led_skirt": "exponential", "led_edge": f"{edge / SHAPE:.4f}", "led_skirt_level": "1",
              "led_skirt_length": f"{length / SHAPE:.4f}", "led_beam_n": f"{sol[-1]:.3f}"}
    for j, led in enumerate(ids):
        radius = SHAPE * scale[led] / 1000
        per_cd = Luminaire(intensity_cd=1.0, profile=profile).core_radiance(np.pi * radius**2,
                                                                            DEFAULT_CAMERA)
        params[f"led_{led}_radius_m"] = f"{radius:.5f}"
        params[f"led_{led}_intensity_cd"] = f"{np.exp(sol[j]) / per_cd:.4g}"
    rms = float(np.sqrt(np.mean(best.fun ** 2)))
    return {"params": params, "rms_codes": rms,
            "beam_log_residuals": (design @ sol - (log_a - np.log([v[5] for v in views]))).tolist()}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    parser.add_argument("--per-led-scale", action="store_true",
                        help="one profile scale per LED (default: one for the rig's alike LEDs)")
    args = parser.parse_args(argv)
    if not twin.REAL.is_dir():
        print(f"fit_luxapose_leds: error: photos={twin.REAL}: expected the Luxapose photos folder",
              file=sys.stderr)
        return 2
    camera = get_preset("lumia1020")
    result = fit(band_profiles(camera), code_map(camera), shared_scale=not args.per_led_scale)
    for k, v in result["params"].items():
        print(f"    <default name=\"{k}\" value=\"{v}\"/>")
    print(f"rms {result['rms_codes']:.1f} codes; beam log residuals "
          + ", ".join(f"{r:+.3f}" for r in result["beam_log_residuals"]))
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
