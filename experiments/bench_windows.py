"""LED windows against full frames on the same sweep points: time, metric agreement, false ids.

Default scene ``office_interference`` (4 tags, and fluorescent, PWM, display and triac lights in
view), iPhone 6 preset at ``--width`` (default 1632×1224, half its resolution), a grid of
exposures × frequencies of the swept tag (``--led``), Dr.Jit sensor; ``--scene luxapose_rig
--camera lumia1020 --led 3000 --width 1928`` is a rig of small LEDs. Each point is run twice
in this process, warm kernels: ``pixels = "frame"`` and ``pixels = "leds"`` (each tag's
projected box grown by its size, exposed with the same counter-based draws as the full frame
and searched alone). Reported:

- seconds per point, wall and CPU, of each mode, and their ratio;
- the largest difference of each metric between the modes;
- false ids (ids where their LED gives < 5% of the light, ``vlcsim.sweep.metrics.wrong_ids``)
  in the full frames against in the windows, over the same points: the ids that windows leave
  out, which a sweep's ``background_every`` check samples.

Run: ``.venv/bin/python experiments/bench_windows.py [--quick] [--width W] [--json]``.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

METRICS = ["detected", "snr_db", "contrast", "detection_rate", "position_error_m"]


def config(pixels: str, scene: str, camera: str, led: str, width: int, height: int, exposures,
           frequencies):
    from vlcsim.sweep import config_from_dict

    return config_from_dict({
        "sweep": {"name": "bench_windows", "scene": scene, "camera": camera,
                  "width": width, "height": height, "led": led, "seed": 1,
                  "sensor_engine": "drjit", "pixels": pixels, "metrics": METRICS},
        "fixed": {"spp": 4},
        "axes": {"exposure_s": list(exposures), "frequency_hz": list(frequencies)}})


def timed(fn, *args):
    """(result, wall s, CPU s of this process: Dr.Jit's threads included)."""
    t, c = time.perf_counter(), time.process_time()
    out = fn(*args)
    return out, time.perf_counter() - t, time.process_time() - c


def main(argv=None) -> int:
    from vlcsim.io import print_json
    from vlcsim.sweep.metrics import wrong_ids
    from vlcsim.sweep.pipeline import (
        evaluate_point,
        led_windows,
        prepare_group,
        render_params,
        run_point,
    )

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="half the width, 2 × 2 points")
    ap.add_argument("--scene", default="office_interference")
    ap.add_argument("--camera", default="iphone6")
    ap.add_argument("--led", default="A", help="the swept tag")
    ap.add_argument("--width", type=int, default=1632, help="preset width (px)")
    ap.add_argument("--json", action="store_true", help="print one JSON object last")
    args = ap.parse_args(argv)
    from vlcsim.camera import get_preset

    preset = get_preset(args.camera)
    width = args.width // 2 if args.quick else args.width
    height = round(width * preset.height / preset.width)
    n = 2 if args.quick else 4
    exposures = np.geomspace(1e-4, 1e-3, n).tolist()
    frequencies = np.linspace(600.0, 2400.0, n).tolist()
    cfg = {p: config(p, args.scene, args.camera, args.led, width, height, exposures, frequencies)
           for p in ("frame", "leds")}
    setup = prepare_group(cfg["frame"], render_params(cfg["frame"], cfg["frame"].point((0, 0))))
    windows = set(led_windows(cfg["leds"], setup, setup.camera).values())
    area = sum(w.width * w.height for w in windows) / (width * height)
    indices = [(i, j) for i in range(n) for j in range(n)]
    for p in cfg:  # warm-up: every kernel recorded and compiled
        evaluate_point(cfg[p], setup, cfg[p].point(indices[0]))
    times = {p: [] for p in cfg}
    diff = dict.fromkeys(METRICS, 0.0)
    false_full = false_windows = 0
    for index in indices:
        point = cfg["frame"].point(index)
        results = {}
        for p in cfg:
            results[p], wall, cpu = timed(evaluate_point, cfg[p], setup, point)
            times[p].append((wall, cpu))
        for m in METRICS:
            a, b = results["frame"][m], results["leds"][m]
            if not (np.isnan(a) and np.isnan(b)):
                diff[m] = max(diff[m], abs(a - b) if np.isfinite(a - b) else float("inf"))
        ctx = run_point(cfg["leds"], setup, point)
        false_windows += len(wrong_ids(ctx.detections, setup.basis, ctx.waveforms,
                                       ctx.threshold_db))
        false_full += len(wrong_ids(ctx.full_frame_detections(), setup.basis, ctx.waveforms,
                                    ctx.threshold_db))
    per = {p: np.median(np.array(t), axis=0) for p, t in times.items()}
    out = {"scene": args.scene, "camera": args.camera, "width": width,
           "height": height, "points": len(indices), "windows": len(windows),
           "window_area_fraction": area,
           "frame_s_per_point": float(per["frame"][0]), "leds_s_per_point": float(per["leds"][0]),
           "frame_cpu_s_per_point": float(per["frame"][1]),
           "leds_cpu_s_per_point": float(per["leds"][1]),
           "speedup_leds_vs_frame": float(per["frame"][0] / per["leds"][0]),
           "cpu_speedup_leds_vs_frame": float(per["frame"][1] / per["leds"][1]),
           "max_metric_difference": diff, "false_ids_full_frames": false_full,
           "false_ids_in_windows": false_windows,
           "false_ids_outside_windows": false_full - false_windows}
    print(f"{width}×{height}, {len(indices)} points, {len(windows)} windows covering "
          f"{100 * area:.1f}% of the frame", file=sys.stderr)
    print(f"per point (median): frame {per['frame'][0]:.3f} s ({per['frame'][1]:.3f} CPU s), "
          f"windows {per['leds'][0]:.3f} s ({per['leds'][1]:.3f} CPU s): "
          f"{out['speedup_leds_vs_frame']:.2f}× wall, {out['cpu_speedup_leds_vs_frame']:.2f}× CPU",
          file=sys.stderr)
    print("largest metric difference: " + ", ".join(f"{k} {v:.3g}" for k, v in diff.items()),
          file=sys.stderr)
    print(f"false ids over the points: {false_full} in full frames, {false_windows} in the "
          f"windows ({false_full - false_windows} outside them)", file=sys.stderr)
    if args.json:
        print_json(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
