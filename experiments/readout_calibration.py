"""τ_row calibration from rendered images (thesis Fig. 3.2): tags swept over 200–2000 Hz.

The ``wall_plain`` scene (a uniform wall lit by one tag LED out of view) is rendered once per
light (``render_basis``); for each tag frequency the frame is composed with the exact window
means of a square wave of random phase, passed through the sensor model, and reduced to a row
profile (whole frame). Each profile's DTFT peak is found between bins and a line is fitted to
peak digital frequency against tag frequency (:func:`vlcsim.detect.calibration.calibrate_row_time`).

The frame is rendered at a binned size of the preset, whose τ_row is ``τ_row·rows_full/rows``
(:meth:`CameraPreset.scaled` keeps the frame period); the recovered slope is converted back to
the full-resolution sensor the same way, so ``configured`` is the preset's τ_row.

    .venv/bin/python experiments/readout_calibration.py [--quick] [--json] [--camera iphone6]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.detect.background import profile, to_gray  # noqa: E402
from vlcsim.detect.calibration import calibrate_row_time  # noqa: E402
from vlcsim.io import print_json  # noqa: E402
from vlcsim.waveforms import Square  # noqa: E402


def wall_source(camera, *, spp: int = 4, seed: int = 0, scene_name: str = "wall_plain"):
    """``frame(waveform, exposure_s, noise_seed, t0_s) -> uint8`` for the tag of a wall scene."""
    from vlcsim.render import compose, render_basis, row_means, timing_for
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor

    scene = load_scene(scene_name, camera=camera, spp=spp)
    basis = render_basis(scene, spp=spp, seed=seed)
    (tag,) = [led.led_id for led in scene.leds]

    def frame(waveform, exposure_s: float, noise_seed: int, t0_s: float = 0.0, iso=None):
        means = row_means(scene, timing_for(camera, exposure_s=exposure_s, t0_s=t0_s),
                          {tag: waveform})
        return apply_sensor(compose(basis, means), camera=camera, exposure_s=exposure_s,
                            iso=iso, seed=noise_seed).image

    return frame, basis


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer frequencies, smaller frames")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    ap.add_argument("--camera", default="iphone6", help="camera preset")
    ap.add_argument("--exposure-s", type=float, default=1e-4, help="exposure (s)")
    args = ap.parse_args(argv)
    preset = get_preset(args.camera)
    width = 408 if args.quick else 816
    cam = preset.scaled(width)
    freqs = np.linspace(200.0, 2000.0, 7 if args.quick else 19)
    cycles = freqs * args.exposure_s  # periods per exposure: k >= 1 whole ones is a null
    freqs = freqs + 13.0 * ((np.rint(cycles) >= 1) & (np.abs(cycles - np.rint(cycles)) < 0.05))
    frame, _ = wall_source(cam)
    rng = np.random.default_rng(0)
    profiles = [profile(to_gray(frame(Square(f, phase_rad=rng.uniform(0, 2 * np.pi)),
                                      args.exposure_s, noise_seed=i,
                                      t0_s=float(rng.uniform(0, 1e-2)))))
                for i, f in enumerate(freqs)]
    fit = calibrate_row_time(profiles, freqs)
    scale = cam.height / preset.height  # τ_row(full) = τ_row(binned)·rows/rows_full
    recovered, stderr = fit.row_time_s * scale, fit.stderr_s * scale
    print(f"wall_plain at {cam.width}×{cam.height} ({args.camera} binned, τ_row "
          f"{cam.row_time_s * 1e6:.3f} µs), exposure {args.exposure_s:g} s, {freqs.size} tags")
    print(f"{'f Hz':>8} {'peak cyc/row':>13} {'f·τ_row':>10} {'rel. err':>9}")
    for f, nu in zip(freqs, fit.peak_cycles_per_row, strict=True):
        expect = f * cam.row_time_s
        print(f"{f:8.1f} {nu:13.6f} {expect:10.6f} {nu / expect - 1:9.2e}")
    rel = recovered / preset.row_time_s - 1
    print(f"τ_row configured {preset.row_time_s * 1e6:.4f} µs, recovered {recovered * 1e6:.4f} ± "
          f"{stderr * 1e6:.4f} µs (relative error {rel:+.3%}; claim within 1%)")
    if args.json:
        print_json({"row_time_s": {"configured": preset.row_time_s, "recovered": recovered,
                                   "stderr": stderr},
                    "camera": args.camera, "width": cam.width, "height": cam.height,
                    "binned_row_time_s": {"configured": cam.row_time_s,
                                          "recovered": fit.row_time_s, "stderr": fit.stderr_s},
                    "frequencies_hz": freqs.tolist(),
                    "peak_cycles_per_row": list(fit.peak_cycles_per_row),
                    "relative_error": rel, "within_1_percent": bool(abs(rel) <= 0.01)})
    return 0


if __name__ == "__main__":
    sys.exit(main())
