"""Measured statistics of the real Luxapose photos, per LED (vlcsim.compare), and the ISP calibration.

    python experiments/compare_real.py [--quick] [--calibrate] [--row-noise] [--json]

Prints, for each photo in ``../shared/real/luxapose/`` (``--quick``: ``small_blob.jpg`` only), the
JPEG quality and subsampling read from its quantization tables, the dark floor and, per LED, the
blob statistics of :mod:`vlcsim.compare`. ``--calibrate`` also fits the tone curve, black offsets
and LED colour (:func:`vlcsim.compare.fit_tone_curve`) and the digital gain at which a simulated
lumia1020 dark frame has the photos' dark-patch std: the numbers of ``ISP_PRESETS["lumia1020"]``.
``--row-noise`` compares the scatter of row means and column means in the photos' LED-free tiles
(:func:`vlcsim.compare.row_scatter`) with simulated lumia1020 dark frames at several row noises.
With ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from vlcsim.camera import get_preset
from vlcsim.compare import (
    METRICS,
    colour_levels,
    dark_rgb,
    fit_tone_curve,
    jpeg_quality,
    measure,
    row_scatter,
)
from vlcsim.detect import detect
from vlcsim.detect.background import to_gray
from vlcsim.io import read_image

REAL = Path(__file__).resolve().parents[2] / "shared" / "real" / "luxapose"
PHOTOS = ("small_blob.jpg", "2014-02-27--18-15-03-62.jpg")
FREQS = [2000, 2500, 3000, 3500, 4000]


def dark_frame_stats(settings, *, size: int = 256, seed: int = 1) -> tuple[float, float]:
    """Gray mean and std of a lumia1020 dark frame (60 µs, base ISO) through ``settings``."""
    from vlcsim.detect.background import to_gray
    from vlcsim.isp import phone_jpeg
    from vlcsim.sensor import apply_sensor

    cam = get_preset("lumia1020").cropped(size, size)
    out = apply_sensor(np.zeros((size, size, 3), np.float32), camera=cam, exposure_s=60e-6,
                       bayer=True, output="raw", seed=seed)
    _, img = phone_jpeg(out.raw_dn, settings=settings, black_level_dn=out.black_level_dn,
                        white_level_dn=out.white_level_dn, bayer_pattern=cam.bayer_pattern)
    gray = to_gray(img)
    return float(gray.mean()), float(gray.std())


ROW_NOISES_E = (0.0, 0.25, 0.5)


def dark_row_scatter(row_noise_e: float, *, seeds=(0, 1, 2)) -> float:
    """Mean over ``seeds`` of row-mean / column-mean scatter of a 1024×512 lumia1020 dark frame
    (60 µs, base ISO, ``row_noise_e``) through the lumia1020 ISP and JPEG."""
    from vlcsim.detect.background import to_gray
    from vlcsim.isp import get_isp, phone_jpeg
    from vlcsim.sensor import apply_sensor

    cam = replace(get_preset("lumia1020").cropped(1024, 512), row_noise_e=row_noise_e)
    ratios = []
    for seed in seeds:
        out = apply_sensor(np.zeros((512, 1024, 3), np.float32), camera=cam, exposure_s=60e-6,
                           bayer=True, output="raw", seed=seed)
        _, img = phone_jpeg(out.raw_dn, settings=get_isp("lumia1020"), black_level_dn=out.black_level_dn,
                            white_level_dn=out.white_level_dn, bayer_pattern=cam.bayer_pattern)
        r, c = row_scatter(to_gray(img))
        ratios.append(r / c)
    return float(np.mean(ratios))


def calibrate(levels, dark, target_std: float) -> dict:
    """The fitted tone curve and colour, and the digital gain matching the dark-patch std."""
    from vlcsim.isp import IspSettings, ToneCurve

    fit = fit_tone_curve(levels, dark_rgb=dark)
    cam = get_preset("lumia1020")
    response = np.asarray(cam.quantum_efficiency) * np.asarray((610e-9, 540e-9, 465e-9))
    response = response / response[1]  # raw response to equal R, G, B radiance, relative to G
    wb = tuple(float(r / s) for r, s in zip(fit["ratio"], response, strict=True))
    base = IspSettings(wb_gains=wb, tone=ToneCurve(fit["gamma"], fit["power"], fit["knee"]),
                       black_offset=fit["black_offset"], jpeg_quality=95,
                       chroma_subsampling="4:2:0", dither="rpdf")  # as the lumia1020 preset
    scan = []
    for gain in np.arange(1.0, 24.01, 0.25):
        mean, std = dark_frame_stats(replace(base, exposure_gain=float(gain)))
        scan.append((float(gain), mean, std))
    gain, mean, std = min(scan, key=lambda s: abs(np.log(max(s[2], 1e-3) / target_std)))
    return {**fit, "wb_gains": wb, "exposure_gain": gain, "dark_sim_mean": mean,
            "dark_sim_std": std}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small_blob.jpg only")
    parser.add_argument("--calibrate", action="store_true", help="fit the lumia1020 ISP settings")
    parser.add_argument("--row-noise", action="store_true",
                        help="row vs column scatter in LED-free tiles, photos and simulated dark frames")
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    args = parser.parse_args(argv)
    if not REAL.is_dir():
        print(f"compare_real: error: photos={REAL}: expected the Luxapose photos folder",
              file=sys.stderr)
        return 2
    out = {"photos": {}}
    levels, darks, dark_std = [], [], []
    for name in PHOTOS[:1] if args.quick else PHOTOS:
        image = read_image(REAL / name)
        stats = measure(image, camera="lumia1020", candidates_hz=FREQS)
        q = jpeg_quality(REAL / name)
        print(f"{name}: {stats.width}×{stats.height}, rows along image "
              f"{'y' if stats.readout_axis == 0 else 'x'}, JPEG quality {q['quality']} "
              f"{q['subsampling']}, dark floor {stats.dark_mean_code:.2f} ± "
              f"{stats.dark_std_code:.2f} codes")
        blobs = sorted(stats.blobs, key=lambda b: (b.frequency_hz, -b.diameter_50_px))
        print(f"  {'metric':<16}" + "".join(f"{b.frequency_hz:>10.0f}" for b in blobs))
        for m in METRICS:
            print(f"  {m:<16}" + "".join(f"{getattr(b, m):>10.3f}" for b in blobs))
        print(f"  {'colour R/G':<16}" + "".join(f"{b.colour_rgb[0] / b.colour_rgb[1]:>10.3f}"
                                                  for b in blobs))
        print(f"  {'colour B/G':<16}" + "".join(f"{b.colour_rgb[2] / b.colour_rgb[1]:>10.3f}"
                                                  for b in blobs))
        out["photos"][name] = {"jpeg": q, **stats.to_dict()}
        if args.row_noise:
            found = detect(image, camera="lumia1020", candidates_hz=FREQS)
            gray = to_gray(image)
            r, c = row_scatter(gray if stats.readout_axis == 0 else gray.T, found if stats.readout_axis == 0
                               else [replace(d, bbox_px=tuple(np.asarray(d.bbox_px)[[1, 0, 3, 2]].tolist()))
                                     for d in found])
            print(f"  LED-free tiles: row-mean scatter {r:.4f}, column-mean scatter {c:.4f} codes "
                  f"(ratio {r / c:.2f})")
            out["photos"][name]["row_scatter"] = {"rows": r, "columns": c}
        levels.append(colour_levels(image, stats.blobs))
        darks.append(dark_rgb(image, detect(image, camera="lumia1020", candidates_hz=FREQS)))
        dark_std.append(stats.dark_std_code)
    if args.calibrate:
        cal = calibrate(np.vstack(levels), np.mean(darks, axis=0), float(np.mean(dark_std)))
        print("lumia1020 ISP calibration: " + ", ".join(
            f"{k} {np.round(v, 4).tolist() if isinstance(v, tuple | float) else v}"
            for k, v in cal.items()))
        out["calibration"] = cal
    if args.row_noise:
        out["dark_row_scatter"] = {}
        for rn in ROW_NOISES_E:
            ratio = dark_row_scatter(rn)
            print(f"simulated dark frame, row noise {rn} e⁻: row/column scatter {ratio:.2f}")
            out["dark_row_scatter"][str(rn)] = ratio
    if args.json:
        print(json.dumps(out, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
