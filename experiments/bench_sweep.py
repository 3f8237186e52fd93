"""Benchmark: points/s of a 20 × 20 frequency × exposure sweep at 640×480 on one pose.

The sweep engine renders the basis images once (wall scene: the tag alone + ambient; in this
process, while the worker processes start) and composes every point on the host, then sensor →
detector → metrics in the workers. The naive path re-renders every point with
``vlcsim.render.render`` (single pass) and runs the same sensor, detector and metrics; it is
timed on a few points in the same run and extrapolated to the 400 points.
``points_per_second`` is end to end: worker start-up, store creation, basis renders, every point,
Zarr writes. ``time_to_first_point_s`` is from the call of ``run_sweep`` to the first point
stored (store creation, worker start, basis renders, the first task); ``sweep_import_s`` is this
process's import of ``vlcsim.sweep`` before it (0 when already imported).

The naive cost grows with spp while the engine's only spp-dependent cost is the one-off basis
render, so the speed-up depends on spp: ``--spp 64 256`` measures each in the same run (the
first value is the headline). ``--sensor`` picks the sensor model of both paths: ``rgb`` (the
default of ``apply_sensor``: R, G and B at every pixel), ``bayer`` (``bayer = true`` in the
sweep's ``[fixed]`` table: one colour per pixel through the camera's CFA, then OpenCV
demosaicing — a phone camera's raw, and a third of the noise draws) or ``both``.

    .venv/bin/python experiments/bench_sweep.py [--quick] [--json] [--spp N [N …]]
        [--sensor rgb|bayer|both] [--naive-points N] [--workers N] [--camera NAME [--native]]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

SENSORS = {"rgb": "RGB at every pixel", "bayer": "Bayer mosaic, demosaiced (bayer = true)"}


def config(n: int, spp: int, width: int, height: int, *, bayer: bool = False,
           camera: str = "generic640", engine: str = "numpy"):
    from vlcsim.sweep import config_from_dict

    return config_from_dict({
        "sweep": {"name": "bench_sweep", "scene": "wall", "camera": camera, "width": width,
                  "height": height, "led": "tag", "seed": 0, "sensor_engine": engine,
                  "metrics": ["detected", "snr_db", "contrast"]},
        "fixed": {"spp": spp, "iso": 100, **({"bayer": True} if bayer else {})},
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


def _cpu_s() -> float:
    """CPU seconds of this process and its finished children, and of the fork server that the
    sweep's workers are forks of, with its finished children (the workers: their time goes to
    the server, not to this process, once they end)."""
    usage = [resource.getrusage(w) for w in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN)]
    total = sum(u.ru_utime + u.ru_stime for u in usage)
    from multiprocessing import forkserver

    pid = getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None)
    if pid is not None:  # (private, but the only way to find the server)
        import psutil  # (a dependency of dask.distributed)

        try:
            t = psutil.Process(pid).cpu_times()
            total += t.user + t.system + t.children_user + t.children_system
        except psutil.NoSuchProcess:
            pass
    return total


def measure(*, n: int, width: int, height: int, spp: int, sensor: str, naive_points: int,
            camera: str = "generic640", engine: str = "numpy",
            workers: int | None) -> dict:
    """Run the sweep end to end, then time the naive path on ``naive_points`` points."""
    import_start = time.perf_counter()
    from vlcsim.sweep import run_sweep
    from vlcsim.sweep.config import sweep_camera
    from vlcsim.sweep.pipeline import load_cached_scene

    import_s = time.perf_counter() - import_start
    cfg = config(n, spp, width, height, bayer=sensor == "bayer", camera=camera, engine=engine)
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        stamps = []
        cpu_start = _cpu_s()
        sweep_start = time.perf_counter()
        ds = run_sweep(cfg, Path(tmp) / "bench.zarr", workers=workers, progress=False,
                       on_point=lambda i, m: stamps.append(time.perf_counter())).load()
        sweep_s = time.perf_counter() - sweep_start
        cpu_s = _cpu_s() - cpu_start
    points = cfg.size
    assert int(ds["done"].sum()) == points

    # Naive path, same process: a warm-up render (kernel compilation), then timed points spread
    # over the grid (the render cost does not depend on the point).
    scene = load_cached_scene(cfg.scene, sweep_camera(cfg), spp, cfg.max_depth)
    rng = np.random.default_rng(0)
    picks = [tuple(int(i) for i in rng.integers(0, n, size=2)) for _ in range(naive_points)]
    naive_point(cfg, picks[0], scene)
    start = time.perf_counter()
    naive = [naive_point(cfg, idx, scene) for idx in picks]
    naive_per_point_s = (time.perf_counter() - start) / len(picks)
    naive_total_s = naive_per_point_s * points
    agree = max(abs(naive_m["snr_db"] - float(ds["snr_db"].values[idx]))
                for naive_m, idx in zip(naive, picks, strict=True))

    # Steady state: points stored after the first batch (basis rendered, workers started).
    first = stamps.index(next(t for t in stamps if t > stamps[0]))
    steady_pps = (len(stamps) - first) / (stamps[-1] - stamps[first - 1])
    return {"points": points, "width": width, "height": height, "spp": spp, "scene": cfg.scene,
            "sensor": sensor, "sensor_model": SENSORS[sensor], "sensor_engine": engine,
            "sweep_s": sweep_s,
            "sweep_cpu_s": cpu_s, "load_average_1min_before": load,
            "points_per_second": points / sweep_s, "steady_points_per_second": steady_pps,
            "time_to_first_point_s": stamps[0] - sweep_start,
            "sweep_import_s": import_s,
            "naive_s_per_point": naive_per_point_s, "naive_points_timed": len(picks),
            "naive_extrapolated_s": naive_total_s, "speedup_vs_naive": naive_total_s / sweep_s,
            "max_snr_difference_db_naive_vs_basis": agree,
            "detected_fraction": float(ds["detected"].mean())}


def _measure_in_subprocess(argv, spp: int, sensor: str, engine: str) -> dict:
    argv = list(sys.argv[1:] if argv is None else argv)
    rest, skip = [], False
    for a in argv:  # drop --spp/--sensor/--sensor-engine values, then give one of each
        if a in ("--spp", "--sensor", "--sensor-engine"):
            skip = True
        elif skip and not a.startswith("--"):
            continue
        else:
            skip = False
            rest.append(a)
    cmd = [sys.executable, __file__, *[a for a in rest if a != "--json"], "--json",
           "--spp", str(spp), "--sensor", sensor, "--sensor-engine", engine]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])["runs"][0]


def main(argv=None) -> int:
    from vlcsim.io import print_json

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="8 × 8 points at 320×240")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--spp", type=int, nargs="+", default=[64],
                    help="samples per pixel (both paths); several values are measured in turn")
    ap.add_argument("--sensor", choices=[*SENSORS, "both"], default="rgb",
                    help="sensor model of both paths (default rgb: apply_sensor's default)")
    ap.add_argument("--sensor-engine", choices=["numpy", "drjit", "both"], default="numpy",
                    help="sensor implementation of both paths (vlcsim.sensor.ENGINES)")
    ap.add_argument("--naive-points", type=int, default=3)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--camera", default="generic640", help="camera preset (default generic640)")
    ap.add_argument("--native", action="store_true",
                    help="the camera's full resolution instead of 640×480 (GPU check)")
    args = ap.parse_args(argv)
    n, (w, h) = (8, (320, 240)) if args.quick else (20, (640, 480))
    if args.native:
        from vlcsim.camera import get_preset

        w, h = get_preset(args.camera).width, get_preset(args.camera).height
    sensors = list(SENSORS) if args.sensor == "both" else [args.sensor]
    engines = ["numpy", "drjit"] if args.sensor_engine == "both" else [args.sensor_engine]
    combos = [(spp, sensor, engine) for spp in args.spp for sensor in sensors
              for engine in engines]
    if len(combos) == 1:
        runs = [measure(n=n, width=w, height=h, spp=args.spp[0], sensor=sensors[0],
                        naive_points=args.naive_points, workers=args.workers, camera=args.camera,
                        engine=engines[0])]
    else:  # each in a fresh process, so every row pays the same cold start (imports, scene)
        runs = [_measure_in_subprocess(argv, *combo) for combo in combos]

    print(f"sweep: {n}×{n} = {n * n} points (frequency × exposure) at {w}×{h}, scene wall, "
          f"{os.cpu_count()} cores")
    head = (f"{'spp':>4s}  {'sensor':6s} {'engine':6s} {'end to end':>10s} {'points/s':>9s} {'first pt':>9s} "
            f"{'steady/s':>9s} {'CPU':>7s} {'naive/pt':>9s} {'speed-up':>9s} {'|ΔSNR|':>7s}")
    print(head)
    for r in runs:
        print(f"{r['spp']:4d}  {r['sensor']:6s} {r['sensor_engine']:6s} {r['sweep_s']:9.2f}s "
              f"{r['points_per_second']:9.1f} "
              f"{r['time_to_first_point_s']:8.2f}s {r['steady_points_per_second']:9.1f} "
              f"{r['sweep_cpu_s']:6.1f}s {r['naive_s_per_point']:8.3f}s "
              f"{r['speedup_vs_naive']:8.1f}× {r['max_snr_difference_db_naive_vs_basis']:5.2f}dB")
    for s in sensors:
        print(f"  sensor {s}: {SENSORS[s]}")
    print("  first pt: store creation, worker start and basis renders, then the first point "
          "(vlcsim.sweep's import before it: sweep_import_s in the JSON); "
          "steady: compose → sensor → detect; "
          "CPU: sweep's CPU seconds (all processes); naive/pt: timed on "
          f"{args.naive_points} points, extrapolated; |ΔSNR|: naive vs basis (Monte Carlo noise)")
    top = runs[0]
    print(f"  load average before the first sweep: {top['load_average_1min_before']:.2f} "
          "(other work on the machine slows every figure)")
    print(f"targets (first row): ≥ 150 points/s {'met' if top['points_per_second'] >= 150 else 'not met'}"
          f", ≥ 100× naive {'met' if top['speedup_vs_naive'] >= 100 else 'not met'}")
    if args.json:
        print_json({**top, "runs": runs})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
