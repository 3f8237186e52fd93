"""Benchmark: points/s of a 20 × 20 frequency × exposure sweep at 640×480 on one pose.

The sweep engine renders the basis images once (wall scene: the tag alone + ambient) and
composes every point on the host, then sensor → detector → metrics. The naive path re-renders
every point with ``vlcsim.render.render`` (single pass) and runs the same sensor, detector and
metrics; it is timed on a few points in the same run and extrapolated to the 400 points.
``points_per_second`` is end to end: worker start-up, basis renders, every point, Zarr writes.

    .venv/bin/python experiments/bench_sweep.py [--quick] [--json] [--spp N] [--naive-points N]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np


def config(n: int, spp: int, width: int, height: int):
    from vlcsim.sweep import config_from_dict

    return config_from_dict({
        "sweep": {"name": "bench_sweep", "scene": "wall", "camera": "generic640", "width": width,
                  "height": height, "led": "tag", "seed": 0,
                  "metrics": ["detected", "snr_db", "contrast"]},
        "fixed": {"spp": spp, "iso": 100},
        "axes": {"frequency_hz": {"start": 200, "stop": 2000, "num": n},
                 "exposure_s": {"start": 1e-4, "stop": 4e-3, "num": n, "log": True}},
        "detect": {"roi": "frame"},
    })


def naive_point(cfg, index, scene):
    """One point the naive way: a full single-pass render, then the same sensor/detect/metrics."""
    from vlcsim.render import render
    from vlcsim.sweep.pipeline import GroupSetup, evaluate_point

    point = cfg.point(index)
    waveforms = {cfg.led: _square(scene, cfg.led, point["frequency_hz"])}
    frame = render(scene, exposure_s=point["exposure_s"], spp=scene.spp, seed=cfg.seed,
                   waveforms=waveforms)
    # The frame is wrapped as a one-image "basis" at m = 1 so the same metric code runs on it.
    setup = GroupSetup(key=(), basis=_FrameBasis(frame.radiance, scene), leds=tuple(scene.leds),
                       camera=scene.camera, world_from_camera=scene.world_from_camera,
                       variant="")
    return evaluate_point(cfg, setup, point)


class _FrameBasis:
    """A rendered frame standing in for a basis whose LED weights are all 1."""

    def __init__(self, radiance, scene):
        self.frame = radiance
        self.leds = {led.led_id: np.zeros_like(radiance) for led in scene.leds}
        self.ambient = radiance
        self.metadata = {}


def _square(scene, led_id, frequency_hz):
    import dataclasses

    w = next(led.waveform for led in scene.leds if led.led_id == led_id)
    return dataclasses.replace(w, frequency_hz=float(frequency_hz))


def main(argv=None) -> int:
    from vlcsim.cli import print_json
    from vlcsim.sweep import run_sweep
    from vlcsim.sweep.pipeline import load_cached_scene, sweep_camera

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 × 8 points at 320×240")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--spp", type=int, default=64, help="samples per pixel (both paths)")
    ap.add_argument("--naive-points", type=int, default=3)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args(argv)
    n, (w, h) = (8, (320, 240)) if args.quick else (20, (640, 480))
    cfg = config(n, args.spp, w, h)

    with tempfile.TemporaryDirectory() as tmp:
        stamps = []
        sweep_start = time.perf_counter()
        ds = run_sweep(cfg, Path(tmp) / "bench.zarr", workers=args.workers, progress=False,
                       on_point=lambda i, m: stamps.append(time.perf_counter())).load()
        sweep_s = time.perf_counter() - sweep_start
    points = cfg.size
    assert int(ds["done"].sum()) == points

    # Naive path, same process: a warm-up render (kernel compilation), then timed points spread
    # over the grid (the render cost does not depend on the point).
    scene = load_cached_scene(cfg.scene, sweep_camera(cfg), args.spp, cfg.max_depth)
    rng = np.random.default_rng(0)
    picks = [tuple(int(i) for i in rng.integers(0, n, size=2)) for _ in range(args.naive_points)]
    naive_point(cfg, picks[0], scene)
    start = time.perf_counter()
    naive = [naive_point(cfg, idx, scene) for idx in picks]
    naive_per_point_s = (time.perf_counter() - start) / len(picks)
    naive_total_s = naive_per_point_s * points
    agree = max(abs(naive_m["snr_db"] - float(ds["snr_db"].values[idx]))
                for naive_m, idx in zip(naive, picks, strict=True))

    pps = points / sweep_s
    # Steady state: points stored after the first batch (basis rendered, workers started).
    first = stamps.index(next(t for t in stamps if t > stamps[0]))
    steady_pps = (len(stamps) - first) / (stamps[-1] - stamps[first - 1])
    result = {"points": points, "width": w, "height": h, "spp": args.spp, "scene": cfg.scene,
              "sweep_s": sweep_s, "points_per_second": pps,
              "steady_points_per_second": steady_pps, "time_to_first_point_s": stamps[0] - sweep_start,
              "naive_s_per_point": naive_per_point_s, "naive_points_timed": len(picks),
              "naive_extrapolated_s": naive_total_s, "speedup_vs_naive": naive_total_s / sweep_s,
              "max_snr_difference_db_naive_vs_basis": agree,
              "detected_fraction": float(ds["detected"].mean())}
    print(f"{'sweep':28s} {points} points ({n}×{n}) at {w}×{h}, {args.spp} spp, scene {cfg.scene}")
    print(f"{'basis engine, end to end':28s} {sweep_s:8.2f} s   {pps:8.1f} points/s")
    print(f"{'  first point after':28s} {stamps[0] - sweep_start:8.2f} s   (workers start, basis renders)")
    print(f"{'  steady state':28s} {'':10s} {steady_pps:8.1f} points/s  (compose → sensor → detect)")
    print(f"{'naive render per point':28s} {naive_per_point_s:8.3f} s   (timed on {len(picks)} points, "
          f"extrapolated {naive_total_s:.0f} s)")
    print(f"{'speedup vs naive':28s} {result['speedup_vs_naive']:8.1f}×")
    print(f"{'max |ΔSNR| naive vs basis':28s} {agree:8.2f} dB  (Monte Carlo noise of the renders)")
    if args.json:
        print_json(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
