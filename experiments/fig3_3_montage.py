"""Thesis Fig. 3.3: the same banded wall at 1/200, 1/1000, 1/8000 s (ISO 1600) and 1/8000 s ISO 200.

Renders the ``wall`` scene (its LED tag modulated by the scene's square wave) with the iPhone 6
preset scaled down, passes each frame through the sensor model, and writes a 2×2 montage to
``renders/fig3_3_montage.png``. For each panel it measures

* band contrast: Michelson contrast ``(p95 − p5)/(p95 + p5)`` of the row profile (mean over
  columns of the linearized green channel) over the rows of the lit wall;
* noise: standard deviation of (noisy image − the same frame through a noiseless sensor), in
  8-bit code values, over unsaturated pixels, and the fraction of saturated pixels.

Short exposures give sharp, high-contrast bands but a dark image; ISO raises the signal and the
noise with it (thesis §3.1). Run: ``.venv/bin/python experiments/fig3_3_montage.py [--quick]
[--json]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.sensor import NoiseSwitches, apply_sensor, decode_image  # noqa: E402

PANELS = ((1 / 200, 1600), (1 / 1000, 1600), (1 / 8000, 1600), (1 / 8000, 200))


def measure(image: np.ndarray, clean: np.ndarray) -> dict:
    """Band contrast of the row profile and noise against the noiseless image (8-bit codes)."""
    green = decode_image(image[..., 1], output="gamma")
    profile = green.mean(axis=1)
    lo, hi = np.percentile(profile, [5, 95])
    contrast = float((hi - lo) / (hi + lo)) if hi + lo > 0 else 0.0
    ok = (image < 255) & (clean < 255)
    diff = image.astype(np.float64) - clean
    return {"band_contrast": contrast,
            "noise_dn8": float(diff[ok].std()) if ok.any() else float("nan"),
            "mean_dn8": float(image.mean()),
            "saturated_fraction": float(np.mean(image == 255))}


def label(panel: np.ndarray, text: str) -> np.ndarray:
    import cv2

    out = np.ascontiguousarray(panel.copy())
    scale = max(out.shape[1] / 500, 0.4)
    cv2.putText(out, text, (8, int(28 * scale)), cv2.FONT_HERSHEY_SIMPLEX, scale,
                (255, 255, 0), max(1, int(2 * scale)), cv2.LINE_AA)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="204×153 pixels")
    parser.add_argument("--json", action="store_true", help="print one JSON object last")
    parser.add_argument("--width", type=int, default=None)
    parser.add_argument("--spp", type=int, default=None)
    parser.add_argument("--out", default=str(ROOT / "renders" / "fig3_3_montage.png"))
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args(argv)
    from vlcsim.io import write_png
    from vlcsim.render import render

    width = args.width or (204 if args.quick else 816)
    spp = args.spp or 16  # fewer leaves pixels with no light path to the LED (zero radiance)
    camera = get_preset("iphone6").scaled(width)
    panels, results = [], []
    print(f"Fig. 3.3 idea: wall scene, {camera.name} scaled to {camera.width}×{camera.height}, "
          f"{spp} spp")
    print(f"{'exposure':>9s} {'ISO':>5s} {'contrast':>9s} {'noise DN8':>9s} {'mean DN8':>9s} "
          f"{'saturated':>9s}")
    for i, (exposure_s, iso) in enumerate(PANELS):
        frame = render("wall", camera=camera, exposure_s=exposure_s, spp=spp, seed=args.seed + i)
        # the frame carries its exposure: the sensor exposes it with that
        noisy = apply_sensor(frame, camera=camera, iso=iso, seed=args.seed + i)
        clean = apply_sensor(frame, camera=camera, iso=iso, noise=NoiseSwitches.only("quantization"))
        m = measure(noisy.image, clean.image)
        m.update(exposure_s=exposure_s, iso=iso)
        results.append(m)
        panels.append(label(noisy.image, f"1/{round(1 / exposure_s)} s, ISO {iso}"))
        print(f"  1/{round(1 / exposure_s):<5d} {iso:5d} {m['band_contrast']:9.3f} "
              f"{m['noise_dn8']:9.2f} {m['mean_dn8']:9.1f} {m['saturated_fraction']:9.3f}")
    montage = np.concatenate([np.concatenate(panels[:2], axis=1),
                              np.concatenate(panels[2:], axis=1)], axis=0)
    out = write_png(args.out, montage)
    print(f"wrote {out}")
    if args.json:
        from vlcsim.io import print_json

        print_json({"out": str(out), "width": camera.width, "height": camera.height, "spp": spp,
                    "panels": results})
    return 0


if __name__ == "__main__":
    sys.exit(main())
