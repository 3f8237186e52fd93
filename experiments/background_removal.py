"""Background removal on the rendered ``wall`` scene (thesis §3.5, Fig. 3.8–3.9).

The wall is papered with stripes whose row frequency falls near the tag (thesis: 800 Hz tag,
~290 Hz pattern). The tag's SNR (Eq. 3.6, whole-frame profile, Hann, polynomial detrend) is
measured on the same signal frame (1/1000 s) after each removal method:

- ``none``;
- ``subtraction`` of the average of ``--frames`` frames taken at random start times (ByteLight:
  the bands move from frame to frame and average out);
- ``highpass``: a linear high-pass along the readout axis;
- ``division`` by one background frame taken with a long exposure (a whole number of tag
  periods, so no bands), Eq. 3.9; ``log``: the same as a log-space subtraction.

Claim: division gives the highest SNR. Several seeds (noise and phase) are averaged.

    .venv/bin/python experiments/background_removal.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from readout_calibration import wall_source  # noqa: E402

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.detect import detect  # noqa: E402
from vlcsim.detect.background import average_frames, profile, to_gray  # noqa: E402
from vlcsim.detect.spectrum import find_peak, prepare  # noqa: E402
from vlcsim.io import print_json  # noqa: E402
from vlcsim.waveforms import Square  # noqa: E402

TAG_HZ = 800.0
SIGNAL_EXPOSURE_S = 1e-3
BACKGROUND_EXPOSURE_S = 10e-3  # 8 whole periods of 800 Hz: every row sees the same mean
SIGNAL_ISO, BACKGROUND_ISO = 320.0, 32.0  # the same brightness for both exposures


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller frames, fewer seeds")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    ap.add_argument("--frames", type=int, default=16, help="frames averaged for subtraction")
    args = ap.parse_args(argv)
    cam = get_preset("iphone6").scaled(408 if args.quick else 816)
    seeds = 2 if args.quick else 5
    frame, _ = wall_source(cam, scene_name="wall")
    rng = np.random.default_rng(0)

    def shot(exposure_s, iso, seed):
        tag = Square(TAG_HZ, phase_rad=float(rng.uniform(0, 2 * np.pi)))
        return to_gray(frame(tag, exposure_s, noise_seed=seed, t0_s=float(rng.uniform(0, 1e-2)),
                             iso=iso))

    methods = ("none", "subtraction", "highpass", "log", "division")
    snr = {m: [] for m in methods}
    pattern_hz = None
    for s in range(seeds):
        signal = shot(SIGNAL_EXPOSURE_S, SIGNAL_ISO, 100 * s)
        background = shot(BACKGROUND_EXPOSURE_S, BACKGROUND_ISO, 100 * s + 1)
        average = average_frames([shot(SIGNAL_EXPOSURE_S, SIGNAL_ISO, 100 * s + 2 + k)
                                  for k in range(args.frames)])
        if pattern_hz is None:  # the wallpaper's own row frequency, from the background frame
            xw = prepare(profile(background) - 0, window="hann")
            nu = find_peak(xw, band_cycles=(100 * cam.row_time_s, 600 * cam.row_time_s),
                           window="hann")
            pattern_hz = None if nu is None else nu / cam.row_time_s
        for m in methods:
            bg = {"subtraction": average, "division": background, "log": background}.get(m)
            d = detect(signal, camera=cam, candidates_hz=[TAG_HZ], roi="frame", background=bg,
                       background_method=m, snr_threshold_db=-1e9)
            snr[m].append(d[0].snr_db)
    mean = {m: float(np.mean(v)) for m, v in snr.items()}
    print(f"wall at {cam.width}×{cam.height}, {TAG_HZ:g} Hz tag, wallpaper pattern "
          f"{pattern_hz:.0f} Hz, signal 1/{1 / SIGNAL_EXPOSURE_S:.0f} s, background "
          f"1/{1 / BACKGROUND_EXPOSURE_S:.0f} s, {args.frames}-frame average, {seeds} seeds")
    print(f"{'method':>12} {'tag SNR dB':>11} {'min':>7} {'max':>7}")
    for m in methods:
        print(f"{m:>12} {mean[m]:11.1f} {min(snr[m]):7.1f} {max(snr[m]):7.1f}")
    best = max(mean, key=mean.get)
    print(f"best: {best} (claim: division)")
    if args.json:
        print_json({"scene": "wall", "width": cam.width, "height": cam.height,
                    "tag_hz": TAG_HZ, "pattern_hz": pattern_hz, "frames_averaged": args.frames,
                    "seeds": seeds, "snr_db": mean, "snr_db_per_seed": snr, "best": best,
                    "division_best": bool(mean["division"] >= max(
                        v for k, v in mean.items() if k not in ("division", "log")))})
    return 0


if __name__ == "__main__":
    sys.exit(main())
