"""Detection rate against measured SNR over tag frequency × exposure on the rendered office.

The office scene (four ceiling LEDs) is rendered once per LED and once for the ambient light
(``render_basis``); each frame is composed for its exposure and tag frequencies (exact waveform
window means per row), then goes through the sensor model (``apply_sensor``: shot, read, row
noise, 8-bit gamma output) and :func:`vlcsim.detect.detect` (default 14 dB decision). At sweep
step j LED k transmits channel ``(j + k) mod M`` of a channel plan (so every LED visits every
channel), with random phases and frame starts. A detection is correct when its id is the channel
of the LED whose projected centre is within ``MATCH_PX``; any other detection is a false id. An
LED's SNR is the detector's at its own channel over its blob, before the decision
(``detect(spectra=…)``).

Plans (the panels' blobs are 89–92 rows at 640×480, τ_row 64.5 µs, row Nyquist 7750 Hz):

- ``safe`` 1050/2550/4650/5800/6850 Hz: ``suggest_plan(cam, 5, f_min_hz=600, exposure_s=5e-5,
  samples=88, step_hz=50)``, which :func:`vlcsim.detect.plans.check_plan` also finds safe at
  every exposure swept (channels a Hann main lobe, 705 Hz, apart; no 2nd–7th harmonic above
  −40 dB, folded by the row sampling, within half a lobe of another channel). Claims checked on
  it: ≥ 99% correct ids among LEDs with SNR ≥ 14 dB, no false id, and no detection on frames whose
  LEDs are off or unmodulated.
- ``harmonic (unsafe)`` 1400/2800/4200/5600/7000 Hz, the plan this experiment used before
  issue 11, kept to show the checker flag it (2·1400 = 2800, 3·1400 = 4200 Hz, 3·2800 = 8400 Hz
  folded to 7100 Hz, …) and what it gives.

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
from vlcsim.detect.plans import check_plan  # noqa: E402
from vlcsim.detect.spectrum import SNR_THRESHOLD_DB  # noqa: E402
from vlcsim.io import print_json  # noqa: E402
from vlcsim.waveforms import Constant, Square  # noqa: E402

PLANS = {"safe": [1050.0, 2550.0, 4650.0, 5800.0, 6850.0],
         "harmonic (unsafe)": [1400.0, 2800.0, 4200.0, 5600.0, 7000.0]}
BLOB_ROWS = 88  # the smallest panel blob at 640×480, a little under the measured 89–92 rows
MATCH_PX = 10.0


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


def nearest(centroid, centres: dict, max_px: float = MATCH_PX):
    """The LED whose projected centre is within ``max_px`` of ``centroid``, else ``None``."""
    led, dist = min(((k, np.hypot(centroid[0] - c[0], centroid[1] - c[1]))
                     for k, c in centres.items()), key=lambda t: t[1])
    return led if dist <= max_px else None


def match(dets, centres: dict, max_px: float = MATCH_PX) -> dict:
    """``{led_id: detection}`` for blobs within ``max_px`` of a projected LED centre."""
    out = {}
    for d in dets:
        k = nearest(d.centroid_px, centres, max_px)
        if k is not None:
            out[k] = d
    return out


def sweep(plan: list, exposures: list, trials: int, cam, centres: dict, frame, seed: int) -> dict:
    """Every LED observation of one plan: arrays ``f, exposure, snr, ok, err`` and false ids."""
    ids = sorted(centres)
    rng = np.random.default_rng(seed)
    candidates = dict(enumerate(plan))
    records = []  # (frequency, exposure, snr at its own channel, correct, centroid error)
    false_ids = frames = 0
    for exposure in exposures:
        for j in range(len(plan)):
            for trial in range(trials):
                truth = {k: (j + i) % len(plan) for i, k in enumerate(ids)}
                waves = {k: Square(plan[c], phase_rad=rng.uniform(0, 2 * np.pi))
                         for k, c in truth.items()}
                img = frame(waves, exposure, noise_seed=1000 * j + trial,
                            t0_s=float(rng.uniform(0, 1e-2)))
                spectra = []
                dets = detect(img, camera=cam, candidates_hz=candidates, spectra=spectra)
                frames += 1
                found = {}
                for d in dets:
                    k = nearest(d.centroid_px, centres)
                    if k is not None and d.led_id == truth[k] and k not in found:
                        found[k] = d
                    else:
                        false_ids += 1
                for k in ids:
                    snr = [s.snr_db[truth[k]] for s in spectra
                           if nearest(s.centroid_px, centres) == k]
                    d = found.get(k)
                    err = np.nan if d is None else float(np.hypot(
                        d.centroid_px[0] - centres[k][0], d.centroid_px[1] - centres[k][1]))
                    records.append((plan[truth[k]], exposure, max(snr) if snr else -np.inf,
                                    d is not None, err))
    f, e, snr, ok, err = np.array(records, dtype=float).T
    return {"f": f, "e": e, "snr": snr, "ok": ok, "err": err, "false_ids": false_ids,
            "frames": frames}


def report(name: str, plan: list, r: dict, exposures: list, checks: dict) -> dict:
    """Print one plan's tables; return its JSON summary."""
    f, e, snr, ok, err = (r[k] for k in ("f", "e", "snr", "ok", "err"))
    unsafe = {x: len(c.conflicts) for x, c in checks.items() if not c.safe}
    print(f"\nplan {name} {'/'.join(f'{x:g}' for x in plan)} Hz: check_plan "
          + ("safe at every exposure" if not unsafe else "UNSAFE (conflicts per exposure: "
             + ", ".join(f"{x * 1e3:g} ms: {n}" for x, n in unsafe.items()) + ")"))
    print("mean SNR dB at the LED's channel / correct ids, by tag frequency (rows) × exposure")
    print(f"{'f Hz':>7} " + " ".join(f"{x * 1e3:>13.2f}ms" for x in exposures))
    grid = {}
    for fr in plan:
        cells = []
        for x in exposures:
            sel = (f == fr) & (e == x)
            seen = sel & np.isfinite(snr)  # a blob matched to the LED
            cells.append((float(np.mean(snr[seen])) if seen.any() else float("nan"),
                          float(np.mean(ok[sel]))))
            grid[f"{fr:g}|{x:g}"] = {"snr_db": cells[-1][0], "correct": cells[-1][1]}
        print(f"{fr:7.0f} " + " ".join(f"{s:8.1f} /{c:4.0%}" for s, c in cells))
    bins = [-np.inf, 0, 6, 10, 14, 20, 30, np.inf]
    print(f"{'SNR bin dB':>14} {'n':>5} {'correct ids':>12}")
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
    hit = above & (ok > 0)
    centroid = float(np.max(err[hit])) if hit.any() else float("nan")
    print(f"correct ids where SNR >= {SNR_THRESHOLD_DB:g} dB: {rate:.2%} of {above.sum()} "
          f"(claim >= 99%); largest centroid error there {centroid:.2f} px; false ids "
          f"{r['false_ids']} in {r['frames']} frames (claim 0)")
    return {"channels_hz": plan, "checker_safe": not unsafe,
            "conflicts_by_exposure": {f"{x:g}": len(c.conflicts) for x, c in checks.items()},
            "grid": grid, "by_snr": by_bin, "correct_rate_above_threshold": rate,
            "n_above_threshold": int(above.sum()), "max_centroid_error_px": centroid,
            "frames": r["frames"], "false_ids": r["false_ids"]}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer exposures and trials")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args(argv)
    exposures = [1e-4, 5e-4] if args.quick else [5e-5, 1e-4, 2e-4, 5e-4, 1e-3]
    trials = 1 if args.quick else 3
    cam, centres, frame = office_source()
    ids = sorted(centres)
    print(f"office 640×480, iPhone 6 timing (τ_row {cam.row_time_s * 1e6:.1f} µs), "
          f"{len(ids)} LEDs, {len(exposures)} exposures × {trials} trials per channel step")
    out = {}
    for name, plan in PLANS.items():
        checks = {x: check_plan(cam, plan, exposure_s=x, samples=BLOB_ROWS) for x in exposures}
        out[name] = report(name, plan, sweep(plan, exposures, trials, cam, centres, frame, seed=0),
                           exposures, checks)
    # Frames with the LEDs off, and with them on but unmodulated: no id may come out.
    safe = dict(enumerate(PLANS["safe"]))
    empty = {"off": {k: Constant(0.0) for k in ids}, "unmodulated": {k: Constant(1.0) for k in ids}}
    false_ids = {name: sum(len(detect(frame(w, x, noise_seed=7), camera=cam, candidates_hz=safe))
                           for x in exposures) for name, w in empty.items()}
    print(f"\nsafe plan, false ids on frames with LEDs off: {false_ids['off']}, unmodulated: "
          f"{false_ids['unmodulated']} (claim 0)")
    if args.json:
        res = out["safe"]
        print_json({"scene": "office", "width": cam.width, "height": cam.height,
                    "exposures_s": exposures, "trials": trials, "plans": out,
                    "empty_frame_false_ids": false_ids,
                    "claims": {"correct_above_14db": bool(res["correct_rate_above_threshold"] >= 0.99),
                               "safe_plan_checker_safe": res["checker_safe"],
                               "unsafe_plan_flagged": not out["harmonic (unsafe)"]["checker_safe"],
                               "no_false_ids": bool(res["false_ids"] == 0
                                                    and sum(false_ids.values()) == 0)}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
