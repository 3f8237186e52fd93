"""Sensor throughput (megapixels per second) at the full iPhone 6 resolution: numpy vs Dr.Jit.

Every noise source on (shot, dark current, read, row, column, PRNU, DSNU, quantization), 8-bit
gamma output. Three radiance fields: a banded VLC frame (a lit wall with rolling-shutter bands
and a bright LED, electrons from ~0 to the full well), a bright flat field (all Gaussian shot
noise) and a dark one (all exact Poisson). RGB (three samples per pixel) and Bayer (one sample per
pixel, OpenCV demosaicing). Times are the best of ``--repeats`` warm calls (the fixed-pattern maps
are cached after the first call, whose time is reported as "cold"); "cpu s" is the process CPU
time of that call, the fair figure on a machine shared with other jobs. A second table times the
sensor's samplers against numpy's (ns per draw, 2¹⁶-sample blocks as in the pipeline).

Both engines run in the same process on the same fields: the numpy reference on one core, the
fused Dr.Jit kernel (:mod:`vlcsim.sensor.kernel`) on the render's backend with all of Dr.Jit's
threads (2 on the development machine). ``speedup_drjit_vs_numpy`` is the smallest warm-time
ratio over the fields and modes; ``emva_max_rel_error`` is the photon-transfer (EMVA 1288)
recovery of each engine (largest relative error of gain, read noise, dark signal, saturation).

Run: ``.venv/bin/python experiments/bench_sensor.py [--quick] [--json]``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")  # one core
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.sensor import apply_sensor, photons_per_radiance  # noqa: E402
from vlcsim.sensor.photon_transfer import evaluate  # noqa: E402
from vlcsim.sensor.samplers import poisson_small, standard_normal  # noqa: E402

TARGET_MPX_S = 20.0
TARGET_SPEEDUP = 5.0


def fields(camera, *, exposure_s: float, iso: float) -> dict:
    """Radiance fields (W·sr⁻¹·m⁻², H×W×3 float32) scaled to this camera's sensitivity."""
    h, w = camera.height, camera.width
    e_per_l = photons_per_radiance(camera, exposure_s)[1] * camera.quantum_efficiency[1]
    full = camera.saturation_capacity_e(iso) / e_per_l  # radiance that saturates on axis
    rows = np.arange(h)[:, None]
    bands = 0.55 + 0.45 * np.sign(np.sin(2 * np.pi * rows * 12.65e-6 * 1000.0))  # 1 kHz tag
    texture = 0.6 + 0.4 * np.random.default_rng(0).random((h, w), np.float32)
    wall = (0.25 * full * bands * texture).astype(np.float32)
    yy, xx = np.ogrid[:h, :w]
    wall[(yy - h / 3) ** 2 + (xx - w / 2) ** 2 < (h / 12) ** 2] = 2 * full  # the LED, clipped
    banded = np.stack([0.9 * wall, wall, 0.8 * wall], axis=-1)
    return {"banded": banded,
            "bright": np.full((h, w, 3), 0.5 * full, np.float32),
            "dark": np.full((h, w, 3), 5.0 / e_per_l, np.float32)}


def bench(camera, radiance, *, bayer: bool, repeats: int, exposure_s: float, iso: float,
          engine: str):
    """(cold wall s, best warm wall s, best warm CPU s)."""
    wall, cpu = [], []
    for i in range(repeats + 1):
        t, c = time.perf_counter(), time.process_time()
        apply_sensor(radiance, camera=camera, exposure_s=exposure_s, iso=iso, seed=i, bayer=bayer,
                     engine=engine)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return wall[0], min(wall[1:]), min(cpu[1:])


def bench_samplers(repeats: int) -> dict:
    """CPU ns per draw: the sensor's samplers vs numpy's, on 2¹⁶-sample blocks."""
    n = 2 ** 16
    rng = np.random.Generator(np.random.SFC64(0))
    out = np.empty(n, np.float32)
    ramp = np.linspace(0, 24.99, n, dtype=np.float32)
    five = np.full(n, 5.0, np.float32)
    cases = {
        "normal": (lambda: rng.standard_normal(dtype=np.float32, out=out),
                   lambda: standard_normal(rng, out=out)),
        "poisson λ=0…25": (lambda: rng.poisson(ramp), lambda: poisson_small(ramp, rng, out=out)),
        "poisson λ=5": (lambda: rng.poisson(five), lambda: poisson_small(five, rng, out=out)),
    }
    results = {}
    for name, pair in cases.items():
        best = []
        for f in pair:
            f()
            times = []
            for _ in range(repeats):
                c = time.process_time()
                for _ in range(20):
                    f()
                times.append((time.process_time() - c) / 20 / n * 1e9)
            best.append(min(times))
        results[name] = {"numpy_ns": best[0], "vlcsim_ns": best[1], "speedup": best[0] / best[1]}
    return results


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="banded frame only, 2 repeats")
    parser.add_argument("--json", action="store_true", help="print one JSON object last")
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:
        pass
    import drjit as dr

    camera = get_preset("iphone6")
    exposure_s, iso = 1e-3, 400.0
    radiances = fields(camera, exposure_s=exposure_s, iso=iso)
    names = ["banded"] if args.quick else list(radiances)
    repeats = 2 if args.quick else args.repeats
    mpx = camera.width * camera.height / 1e6
    results = {}
    print(f"sensor throughput, {camera.name} {camera.width}×{camera.height} ({mpx:.2f} Mpx), "
          f"all noise on; numpy on 1 core, drjit on {dr.thread_count()} threads; target "
          f"{TARGET_MPX_S:g} Mpx/s (numpy), {TARGET_SPEEDUP:g}× numpy (drjit)")
    print(f"{'field':8s} {'mode':6s} {'engine':6s} {'cold s':>7s} {'warm s':>7s} {'Mpx/s':>7s} "
          f"{'cpu s':>7s} {'Mpx/cpu-s':>9s} {'speedup':>8s}")
    for name in names:
        for bayer in (False, True):
            mode = "bayer" if bayer else "rgb"
            for engine in ("numpy", "drjit"):
                cold, warm, cpu = bench(camera, radiances[name], bayer=bayer, repeats=repeats,
                                        exposure_s=exposure_s, iso=iso, engine=engine)
                rate, cpu_rate = mpx / warm, mpx / cpu
                key = f"{name}_{mode}" + ("" if engine == "numpy" else "_drjit")
                results[key] = {"cold_s": cold, "warm_s": warm, "mpx_per_s": rate, "cpu_s": cpu,
                                "mpx_per_cpu_s": cpu_rate, "ratio_to_target": rate / TARGET_MPX_S}
                speedup = rate / results[f"{name}_{mode}"]["mpx_per_s"]
                if engine == "drjit":
                    results[key]["speedup_vs_numpy"] = speedup
                print(f"{name:8s} {mode:6s} {engine:6s} {cold:7.3f} {warm:7.3f} {rate:7.1f} "
                      f"{cpu:7.3f} {cpu_rate:9.1f} {speedup:8.2f}")
    speedup = min(r["speedup_vs_numpy"] for r in results.values() if "speedup_vs_numpy" in r)
    emva = {}
    for engine in ("numpy", "drjit"):
        res = evaluate(camera_name="iphone6", size=64 if args.quick else 256, engine=engine)
        emva[engine] = max(res[q]["rel_error"] for q in ("gain_dn_per_e", "read_noise_e",
                                                         "dark_signal_e", "saturation_capacity_e"))
    print(f"\nsmallest drjit speedup {speedup:.2f}× (target {TARGET_SPEEDUP:g}×); EMVA recovery, "
          f"largest relative error: numpy {100 * emva['numpy']:.2f} %, drjit "
          f"{100 * emva['drjit']:.2f} %")
    samplers = bench_samplers(repeats)
    print(f"\n{'sampler':16s} {'numpy ns':>9s} {'vlcsim ns':>9s} {'speedup':>8s}")
    for name, r in samplers.items():
        print(f"{name:16s} {r['numpy_ns']:9.1f} {r['vlcsim_ns']:9.1f} {r['speedup']:8.2f}")
    if args.json:
        from vlcsim.io import print_json

        print_json({"camera": camera.name, "megapixels": mpx, "target_mpx_per_s": TARGET_MPX_S,
                    "drjit_threads": dr.thread_count(), "speedup_drjit_vs_numpy": speedup,
                    "target_speedup": TARGET_SPEEDUP, "emva_max_rel_error": emva,
                    "results": results, "samplers": samplers})
    return 0


if __name__ == "__main__":
    sys.exit(main())
