"""Detection rate against measured SNR over tag frequency × exposure on the rendered office.

The office scene (four ceiling LEDs) is rendered once per LED and once for the ambient light
(``render_basis``); each frame is composed for its exposure and tag frequencies (exact waveform
window means per row), then goes through the sensor model (``apply_sensor``: shot, read, row
noise, 8-bit gamma output) and :func:`vlcsim.detect.detect`. At sweep step j LED k transmits
channel ``(j + k) mod M`` of a channel plan spaced by the Hann main lobe of a blob (so every LED
visits every channel), with random phases. Each blob is matched to the nearest projected LED
centre; its SNR is the detector's at its best candidate. Claims checked: ≥ 99% correct ids among
blobs with SNR ≥ 14 dB, and no detection on frames whose LEDs are off or unmodulated.

    .venv/bin/python experiments/detection_sweep.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.detect import detect  # noqa: E402
from vlcsim.detect.spectrum import SNR_THRESHOLD_DB  # noqa: E402
from vlcsim.io import print_json  # noqa: E402
from vlcsim.waveforms import Constant, Square  # noqa: E402

CHANNELS_HZ = [1400.0, 2800.0, 4200.0, 5600.0, 7000.0]  # Hann lobe of a 45-row blob: 1.38 kHz


def office_source(width: int = 640, spp: int = 4, seed: int = 0):
    """``(camera, led centres {id: (x, y)}, frame(waveforms, exposure_s, seed) -> uint8)``."""
    from vlcsim.render import compose, render_basis, row_means, timing_for
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor

    cam = get_preset("iphone6").scaled(width)
    scene = load_scene("office", camera=cam, spp=spp)
    basis = render_basis(scene, spp=spp, seed=seed)
    camera_from_world = np.linalg.inv(scene.world_from_camera)
    centres = {}
    for led in scene.leds:
        p = camera_from_world @ np.r_[led.centre_m, 1.0]
        uv = cam.camera_matrix @ p[:3]
        centres[led.led_id] = (float(uv[0] / uv[2]), float(uv[1] / uv[2]))

    def frame(waveforms: dict, exposure_s: float, noise_seed: int, t0_s: float = 0.0):
        means = row_means(scene, timing_for(cam, exposure_s=exposure_s, t0_s=t0_s), waveforms)
        radiance = compose(basis, means)
        return apply_sensor(radiance, camera=cam, exposure_s=exposure_s, seed=noise_seed).image

    return cam, centres, frame


def match(dets, centres: dict, max_px: float = 10.0) -> dict:
    """``{led_id: detection}`` for blobs within ``max_px`` of a projected LED centre."""
    out = {}
    for d in dets:
        led, dist = min(((k, np.hypot(d.centroid_px[0] - c[0], d.centroid_px[1] - c[1]))
                         for k, c in centres.items()), key=lambda t: t[1])
        if dist <= max_px:
            out[led] = d
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer exposures and trials")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args(argv)
    exposures = [1e-4, 5e-4] if args.quick else [5e-5, 1e-4, 2e-4, 5e-4, 1e-3]
    trials = 1 if args.quick else 3
    cam, centres, frame = office_source()
    ids = sorted(centres)
    rng = np.random.default_rng(0)
    candidates = dict(enumerate(CHANNELS_HZ))
    records = []  # (frequency, exposure, snr, correct, centroid error)
    for exposure in exposures:
        for j in range(len(CHANNELS_HZ)):
            for trial in range(trials):
                truth = {k: CHANNELS_HZ[(j + i) % len(CHANNELS_HZ)] for i, k in enumerate(ids)}
                waves = {k: Square(f, phase_rad=rng.uniform(0, 2 * np.pi))
                         for k, f in truth.items()}
                img = frame(waves, exposure, noise_seed=1000 * j + trial,
                            t0_s=float(rng.uniform(0, 1e-2)))
                dets = detect(img, camera=cam, candidates_hz=candidates, snr_threshold_db=-1e9)
                found = match(dets, centres)
                for k in ids:
                    d = found.get(k)
                    snr = -np.inf if d is None else d.snr_db
                    ok = d is not None and d.frequency_hz == truth[k]
                    err = np.nan if d is None else float(np.hypot(
                        d.centroid_px[0] - centres[k][0], d.centroid_px[1] - centres[k][1]))
                    records.append((truth[k], exposure, snr, ok, err))
    rec = np.array(records, dtype=float)
    f, e, snr, ok, err = rec.T
    print(f"office 640×480, iPhone 6 timing (τ_row {cam.row_time_s * 1e6:.1f} µs), "
          f"{len(rec)} LED observations")
    print("mean SNR dB / correct ids, by tag frequency (rows) × exposure (columns)")
    print(f"{'f Hz':>7} " + " ".join(f"{x * 1e3:>13.2f}ms" for x in exposures))
    grid = {}
    for fr in CHANNELS_HZ:
        cells = []
        for x in exposures:
            sel = (f == fr) & (e == x)
            seen = sel & np.isfinite(snr)  # a blob matched to the LED
            cells.append((float(np.mean(snr[seen])) if seen.any() else float("nan"),
                          float(np.mean(ok[sel]))))
            grid[f"{fr:g}|{x:g}"] = {"snr_db": cells[-1][0], "correct": cells[-1][1]}
        print(f"{fr:7.0f} " + " ".join(f"{s:8.1f} /{c:4.0%}" for s, c in cells))
    bins = [-np.inf, 0, 6, 10, 14, 20, 30, np.inf]
    print(f"\n{'SNR bin dB':>14} {'n':>5} {'correct ids':>12}")
    by_bin = []
    for lo, hi in zip(bins[:-1], bins[1:], strict=True):
        sel = (snr >= lo) & (snr < hi)
        if sel.any():
            by_bin.append({"snr_lo_db": lo if np.isfinite(lo) else None,
                           "snr_hi_db": hi if np.isfinite(hi) else None, "n": int(sel.sum()),
                           "correct": float(np.mean(ok[sel]))})
            print(f"{lo:6.0f}…{hi:<6.0f} {sel.sum():5d} {np.mean(ok[sel]):12.1%}")
    above = snr >= SNR_THRESHOLD_DB
    rate = float(np.mean(ok[above])) if above.any() else float("nan")
    centroid = float(np.nanmax(err[above])) if above.any() else float("nan")
    # Frames with the LEDs off, and with them on but unmodulated: no id may come out.
    empty = {"off": {k: Constant(0.0) for k in ids}, "unmodulated": {k: Constant(1.0) for k in ids}}
    false_ids = {name: sum(len(detect(frame(w, x, noise_seed=7), camera=cam,
                                      candidates_hz=candidates)) for x in exposures)
                 for name, w in empty.items()}
    print(f"\ncorrect ids where SNR >= {SNR_THRESHOLD_DB:g} dB: {rate:.2%} of {above.sum()} "
          f"(claim >= 99%); largest centroid error there {centroid:.2f} px")
    print(f"false ids on frames with LEDs off: {false_ids['off']}, unmodulated: "
          f"{false_ids['unmodulated']} (claim 0)")
    if args.json:
        print_json({"scene": "office", "width": cam.width, "height": cam.height,
                    "channels_hz": CHANNELS_HZ, "exposures_s": exposures, "trials": trials,
                    "grid": grid, "by_snr": by_bin, "correct_rate_above_threshold": rate,
                    "n_above_threshold": int(above.sum()), "max_centroid_error_px": centroid,
                    "false_ids": false_ids,
                    "claims": {"correct_above_14db": bool(rate >= 0.99),
                               "no_false_ids": bool(sum(false_ids.values()) == 0)}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
