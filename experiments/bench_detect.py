"""Benchmark: LED-ID detection time per full-resolution iPhone 6 frame (3264×2448, 4 LEDs).

The frame is a synthetic rolling-shutter frame (exact waveform window means per row, seeded
noise, 8-bit RGB), so the figure measures the detector alone. The LEDs use four channels of a
plan that :func:`vlcsim.detect.plans.check_plan` finds safe for this camera, size, exposure and
the smallest blob (``CANDIDATES``; ``--json`` reports the check). Runs on one core (CPU affinity and
OpenCV's thread count). Prints the median wall and CPU time of ``--repeats`` runs per variant and
the wall time's ratio to the 100 ms target, and the CFAR rule's CPU time over the thesis rule's
(the same frame, same run), then (with ``--json``) one JSON object.

    .venv/bin/python experiments/bench_detect.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.detect import detect  # noqa: E402
from vlcsim.detect.plans import check_plan  # noqa: E402
from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8  # noqa: E402
from vlcsim.io import print_json  # noqa: E402
from vlcsim.waveforms import Square  # noqa: E402

TARGET_MS = 100.0
EXPOSURE_S = 5e-5
# suggest_plan("iphone6", 6, f_min_hz=2000, exposure_s=EXPOSURE_S, samples=190, step_hz=50): the
# lowest plan check_plan finds safe for the smallest LED (95 px radius: 190 rows) at 3264×2448:
# channels at least a Hann main lobe (1664 Hz) apart and off every 2nd–7th harmonic above −40 dB,
# folded by the row sampling. (The old 2000/3700/5400/… Hz plan had 2·2000 Hz 300 Hz from 3700 Hz.)
CANDIDATES = [2000.0, 4850.0, 6850.0, 8850.0, 10850.0, 15600.0]
LEDS = [((700, 600), 110, 2000.0), ((2500, 650), 95, 6850.0), ((900, 1800), 100, 8850.0),
        ((2600, 1900), 120, 15600.0)]


def make_frame(seed: int = 0) -> np.ndarray:
    cam = get_preset("iphone6")
    rng = np.random.default_rng(seed)
    leds = [DiscLed(c, r, Square(f, phase_rad=rng.uniform(0, 2 * np.pi)), level=1.0)
            for c, r, f in LEDS]
    frame = band_frame(cam, leds=leds, exposure_s=EXPOSURE_S, ambient=0.03, noise_sigma=0.01, seed=seed)
    gray = to_uint8(frame, white=1.0)
    return np.stack([gray] * 3, axis=-1)


def one_core() -> None:
    import cv2

    cv2.setNumThreads(1)
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def time_ms(fn, repeats: int) -> tuple[float, float, object]:
    """Median wall and CPU (this process) ms of ``repeats`` calls after one warm-up, and the
    result: on a shared machine the CPU time is what the detector costs, the wall time what the
    load adds."""
    result = fn()  # warm-up (imports, caches)
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        result = fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return 1e3 * float(np.median(wall)), 1e3 * float(np.median(cpu)), result


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args(argv)
    one_core()
    repeats = 3 if args.quick else 15
    image = make_frame()
    variants = {
        "cfar (default)": lambda: detect(image, camera="iphone6", candidates_hz=CANDIDATES),
        "snr 14 dB (thesis rule)": lambda: detect(image, camera="iphone6",
                                                  candidates_hz=CANDIDATES, decision="snr"),
        "snr, fft nearest bin": lambda: detect(image, camera="iphone6", candidates_hz=CANDIDATES,
                                               method="fft", decision="snr"),
        "no candidates (peak search)": lambda: detect(image, camera="iphone6"),
        "blob search at full resolution": lambda: detect(image, camera="iphone6",
                                                         candidates_hz=CANDIDATES, downsample=1),
    }
    rows = {}
    check = check_plan("iphone6", CANDIDATES, exposure_s=EXPOSURE_S,
                       samples=2 * min(r for _, r, _ in LEDS))
    print(f"plan {'/'.join(f'{f:g}' for f in CANDIDATES)} Hz: "
          f"{'safe' if check.safe else 'UNSAFE'} for {check.samples}-row blobs "
          f"(check_plan, {len(check.conflicts)} conflicts)")
    print(f"frame 3264×2448 RGB uint8, {len(LEDS)} LEDs, one core, median of {repeats}")
    print(f"{'variant':32} {'ms/frame':>9} {'CPU ms':>7} {'/target':>8} {'ids':>5}")
    for name, fn in variants.items():
        ms, cpu_ms, dets = time_ms(fn, repeats)
        correct = sorted(round(d.frequency_hz, -1) for d in dets) == sorted(f for _, _, f in LEDS)
        rows[name] = {"ms": ms, "cpu_ms": cpu_ms, "ratio_to_target": ms / TARGET_MS,
                      "detections": len(dets), "correct": bool(correct)}
        print(f"{name:32} {ms:9.1f} {cpu_ms:7.1f} {ms / TARGET_MS:8.2f} {len(dets):5d}"
              f"{'' if correct else '  (wrong ids)'}")
    cfar_ratio = rows["cfar (default)"]["cpu_ms"] / rows["snr 14 dB (thesis rule)"]["cpu_ms"]
    print(f"cfar / snr rule CPU time: {cfar_ratio:.2f}×")
    if args.json:
        print_json({"frame": [3264, 2448], "leds": len(LEDS), "target_ms": TARGET_MS,
                    "repeats": repeats, "candidates_hz": CANDIDATES,
                    "plan_safe": check.safe, "variants": rows, "cfar_to_snr_cpu": cfar_ratio})
    return 0


if __name__ == "__main__":
    sys.exit(main())
