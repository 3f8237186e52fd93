"""Positioning from rendered video (issue 12): office scene, moving phone, detector → EKF.

1. Rendered consistency: ``--runs`` sequences of ``--duration-s`` at 10 fps (office, 160×120,
   ``--spp``), the hand-held loop, each run around its own centre (uniform in a disc of
   ``--centre-spread-m`` about the room centre: independent runs, since the detector's centroid
   error depends on the pose and runs on one trajectory share it) with its own render/sensor
   seeds and IMU noise. The detector's centroid error (bias, σ across/along the readout axis, per
   band count) is measured on these renders; the filter's pixel σ is its RMS across and along the
   readout axis (and, for comparison, one pooled RMS), against the labelled centroid of each LED
   outline's image, which the filter predicts; the filter fuses a centroid only once the LED's
   image moved 0.5 px (pixel locking, ``vlcsim.video.PIXEL_LOCKING_SHIFT_PX``; the correlation of
   errors by image shift is printed) and, for comparison, every one. The improved filter on the
   detections, side by side with the projected-point model (labelled projections + N(0, σ²) on
   the same detections) and with the thesis filter. ``--seed`` draws an independent set.
2. Rolling shutter at 1 m/s: the line walk through the office, rolling vs frame timing (rendered).
3. Thesis setting (projected Monte Carlo, one LED, 50 × 120 s, σ 4 px): thesis vs improved
   filter, max position error against 0.1941 m; and the RS-aware vs frame-time models at 1 m/s
   (4 LEDs, σ 0.5 px, generic640 τ_row).

    .venv/bin/python experiments/ekf_rendered.py [--runs 20] [--duration-s 30] [--spp 2] [--json]
"""

from __future__ import annotations

import argparse
import pickle
import time
from dataclasses import replace
from pathlib import Path

from vlcsim.camera import get_preset
from vlcsim.io import print_json
from vlcsim.positioning.montecarlo import MonteCarloConfig, plot_errors, run_monte_carlo
from vlcsim.video import RenderedTrials, render_trials

KEYS = ("max_position_error_m", "rmse_position_m", "nees_position_mean",
        "nees_position_in_band_fraction", "nees_orientation_in_band_fraction",
        "position_within_3sigma_fraction", "gated_fraction", "held_fraction")


def _row(name: str, s: dict) -> str:
    return (f"  {name:34s} max {s['max_position_error_m']:.4f} m  RMSE {s['rmse_position_m']:.4f} m"
            f"  NEES pos {s['nees_position_mean']:.2f} (in band "
            f"{100 * s['nees_position_in_band_fraction']:.1f}%)  ori in band "
            f"{100 * s['nees_orientation_in_band_fraction']:.1f}%  held "
            f"{100 * s.get('held_fraction', 0.0):.1f}%")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--duration-s", type=float, default=30.0)
    parser.add_argument("--line-runs", type=int, default=8)
    parser.add_argument("--line-duration-s", type=float, default=10.0)
    parser.add_argument("--spp", type=int, default=2)
    parser.add_argument("--centre-spread-m", type=float, default=0.3)
    parser.add_argument("--seed", type=int, default=0,
                        help="another seed gives an independent set (loop centres, renders, IMU)")
    parser.add_argument("--thesis-trials", type=int, default=50)
    parser.add_argument("--out-dir", default="renders")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    out: dict = {}
    frames = int(round(args.duration_s * 10))
    cache = Path(args.out_dir) / (f"ekf_rendered_{args.runs}x{frames}_{args.spp}spp_"
                                  f"{args.centre_spread_m:g}m_seed{args.seed}.pkl")
    t0 = time.perf_counter()
    if cache.is_file():
        seqs, render_s = pickle.loads(cache.read_bytes())
    else:
        seqs = render_trials(args.runs, frames=frames, spp=args.spp, seed=100_000 * args.seed,
                             spread_m=args.centre_spread_m, centres_seed=2026 + args.seed)
        render_s = time.perf_counter() - t0
        cache.parent.mkdir(parents=True, exist_ok=True)
        cache.write_bytes(pickle.dumps((seqs, render_s)))
    trials = RenderedTrials(seqs)
    stats, sigma = trials.centroid_errors, trials.pixel_sigma_px
    print(f"=== rendered office loop: {args.runs} runs x {frames} frames (160x120, {args.spp} spp), "
          f"{render_s:.0f} s ({render_s / (args.runs * frames):.3f} s/frame) ===")
    print(f"centroid error ({stats['detections']} detections): bias across {stats['bias_across_px']:+.3f}"
          f" along {stats['bias_along_px']:+.3f} px; sigma across {stats['sigma_across_px']:.3f} along "
          f"{stats['sigma_along_px']:.3f} px; RMS {stats['rms_px']:.3f} px; robust sigma "
          f"{stats['robust_sigma_px']:.3f} px; the filter's sigma (RMS across, along) "
          f"{sigma[0]:.3f}, {sigma[1]:.3f} px")
    print("error correlation of two centroids of one LED 1-4 frames apart, by image shift: " + "; ".join(
        f"{c['shift_px'][0]:g}-{c['shift_px'][1] or 'inf'} px (n {c['n']}): across "
        f"{c['across']:+.2f} along {c['along']:+.2f}" for c in stats["correlation_by_shift"]))
    print(f"perspective shift of the image centroid from the centre's image: RMS across "
          f"{stats['perspective_shift_rms_px'][0]:.3f}, along {stats['perspective_shift_rms_px'][1]:.3f} px")
    for b, s in stats["by_band_count"].items():
        print(f"  {b:>3s} bands  n {s['n']:4d}  bias across {s['bias_across_px']:+.3f} along "
              f"{s['bias_along_px']:+.3f}  sigma across {s['sigma_across_px']:.3f} along "
              f"{s['sigma_along_px']:.3f} px")
    out["render"] = {"runs": args.runs, "frames": frames, "spp": args.spp, "seconds": render_s}
    out["centroid_errors"] = stats
    results = {}
    for name, kw in (("improved, rendered", {"source": "rendered"}),
                     ("improved, rendered, one sigma (pooled RMS)",
                      {"source": "rendered", "pixel_sigma_px": stats["rms_px"]}),
                     ("improved, rendered, every centroid fused", {"source": "rendered",
                                                                   "min_shift_px": None}),
                     ("improved, projected (same dets)", {"source": "projected"}),
                     ("thesis filter, rendered", {"source": "rendered", "filter": "thesis"}),
                     ("improved, rendered, frame time", {"source": "rendered", "timing": "frame"})):
        res = trials.evaluate(**kw)
        results[name] = res
        print(_row(name, res.summary))
        out[name] = {k: res.summary.get(k) for k in KEYS} | {
            k: v for k, v in res.summary.items() if k.startswith("bias")}
    plots = Path(args.out_dir) / "rendered"
    plots.mkdir(parents=True, exist_ok=True)
    plot_errors(results["improved, rendered"], plots)     # ±3σ and NEES of the rendered runs

    lf = int(round(args.line_duration_s * 10))
    line = RenderedTrials(render_trials(args.line_runs, frames=lf, spp=args.spp,
                                        seed=100_000 * args.seed, walk="line",
                                        walk_speed_m_s=1.0))
    lstats = line.centroid_errors
    print(f"=== rendered line walk 1 m/s: {args.line_runs} runs x {lf} frames; centroid RMS "
          f"across {lstats['rms_across_px']:.3f}, along {lstats['rms_along_px']:.3f} px ===")
    for timing in ("rolling", "frame"):
        res = line.evaluate(timing=timing)
        print(_row(f"improved, {timing} timing", res.summary))
        out[f"line 1 m/s rendered, {timing}"] = {k: res.summary.get(k) for k in KEYS}

    print(f"=== thesis setting (projected, one LED, {args.thesis_trials} x 120 s, 4 px) ===")
    thesis = MonteCarloConfig(trials=args.thesis_trials)
    for name, cfg in (("thesis filter", thesis), ("improved filter", replace(thesis, filter="improved"))):
        t1 = time.perf_counter()
        s = run_monte_carlo(cfg).summary
        print(_row(name, s) + f"  ({time.perf_counter() - t1:.0f} s; thesis 0.1941 m)")
        out[f"thesis setting, {name}"] = {k: s.get(k) for k in KEYS} | {
            "max_position_error_after_10s_m": s["max_position_error_after_10s_m"]}
    cam = get_preset("generic640")
    grid = ((0.0, 0.0, 2.8), (1.2, 0.0, 2.8), (0.0, 1.2, 2.8), (1.2, 1.2, 2.8))
    rs = replace(thesis, trials=20, duration_s=60.0, led_positions_m=grid, walk="line",
                 pixel_sigma_px=0.5, blocked_s=(), row_time_s=cam.row_time_s, exposure_s=1e-3,
                 filter="improved")
    print("=== projected, 1 m/s line walk, 4 LEDs, 0.5 px, generic640 rolling shutter ===")
    for timing in ("rolling", "frame"):
        s = run_monte_carlo(replace(rs, timing=timing)).summary
        print(_row(f"improved, {timing} timing", s))
        out[f"line 1 m/s projected, {timing}"] = {k: s.get(k) for k in KEYS}
    if args.json:
        print_json(out)


if __name__ == "__main__":
    main()
