"""Rendering benchmark: plain Mitsuba vs the three rolling-shutter strategies vs brute force.

All timings in one run, same scene (``office``), same spp, warm kernel cache (each timed call is
preceded by an untimed warm-up call):

- plain: the same scene with Mitsuba's stock ``perspective`` sensor and unmodulated LEDs;
- single-pass, row-by-row: :func:`vlcsim.render.render`;
- basis: the K+1 renders once, then frames per second of :func:`vlcsim.render.compose`;
- the basis in one pass (light-group integrator) against K + 1 separate renders, at K = 4
  (``office``) and K = 32 (:func:`grid_scene_xml`: the office with a grid of 32 panels), at
  ``--basis-width``: the time ratio, and the per-group agreement of the two methods (same seed:
  largest relative difference, float32 rounding; other seeds: :func:`agreement_z`);
- brute force (the peer method of ISETCam's rolling-shutter script and Blender-based pipelines):
  ``rows + τ_exp/τ_row`` global-shutter sub-exposure renders per frame, each row summing the
  slices inside its window. It runs at a smaller size (``--brute-width``) where it finishes, and
  single-pass is timed again at that size for the ratio.

Usage: ``python experiments/bench_render.py [--quick] [--width 640] [--spp 16] [--json]
[--basis-only]`` (``--quick``: 320×240, brute force at 240×180, 4 spp — a smoke run, not the
reported figures; ``--basis-only``: only the one-pass comparison).
"""

from __future__ import annotations

import argparse
import copy
import math
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from vlcsim.io import print_json
from vlcsim.render import compose, render, render_basis, resolve_camera, row_means, timing_for
from vlcsim.scene import load_scene, scene_path
from vlcsim.variant import mitsuba


def plain_scene_xml(path: Path, camera) -> str:
    """The scene with a stock perspective sensor (same FoV) and LEDs as constant area lights."""
    root = ET.parse(path).getroot()
    for sensor in root.iter("sensor"):
        sensor.set("type", "perspective")
        for el in list(sensor):
            if el.tag == "float" and el.get("name") in ("fx", "fy", "cx", "cy"):
                sensor.remove(el)
        ET.SubElement(sensor, "float", name="fov", value=f"{camera.fov_x_deg}")
        ET.SubElement(sensor, "string", name="fov_axis", value="x")
    for emitter in root.iter("emitter"):
        for tex in list(emitter):
            if tex.tag == "texture" and tex.get("type") == "vlc_led":
                value = next(el.get("value") for el in tex if el.get("name") == "radiance")
                emitter.remove(tex)
                ET.SubElement(emitter, "rgb", name="radiance", value=value)
    return ET.tostring(root, encoding="unicode")


def grid_scene_xml(path: Path, leds: int, columns: int = 8) -> str:
    """``office`` with its LEDs replaced by a grid of ``leds`` 0.2 m panels on the ceiling
    (``columns`` per row over the 4 × 4 m room; 60 W·sr⁻¹·m⁻², square waves 600 + 50·i Hz, each
    with its own phase), the window kept as ambient light."""
    root = ET.parse(path).getroot()
    template = next(sh for sh in root.iter("shape") if sh.get("id") == "led_A")
    for shape in [sh for sh in root.findall("shape") if sh.get("id", "").startswith("led_")]:
        root.remove(shape)
    rows = math.ceil(leds / columns)
    for i in range(leds):
        shape = copy.deepcopy(template)
        shape.set("id", f"led_{i:02d}")
        x, y = 4 * (i % columns + 0.5) / columns, 4 * (i // columns + 0.5) / rows
        for el in shape.find("transform"):
            if el.tag == "scale":
                el.set("x", "0.1"), el.set("y", "0.1")
            if el.tag == "translate":
                el.set("x", f"{x:.4f}"), el.set("y", f"{y:.4f}")
        for el in shape.iter():
            name, value = el.get("name"), None
            value = {"led_id": f"L{i:02d}", "frequency_hz": f"{600 + 50 * i}",
                     "phase_rad": f"{0.37 * i:.4f}"}.get(name)
            if value is not None:
                el.set("value", value)
        root.append(shape)
    return ET.tostring(root, encoding="unicode")


def agreement_z(a, b) -> float:
    """``|mean(a − b)|/σ`` over the pixels of two independent renders of one image (float64):
    σ² = mean((a − b)²)/N, the channels of a pixel summed (pixels are independent samples)."""
    d = (np.asarray(a, np.float64) - np.asarray(b, np.float64)).sum(axis=-1).ravel()
    rms = math.sqrt(np.mean(d**2))
    return abs(float(d.mean())) / (rms / math.sqrt(d.size)) if rms > 0 else 0.0


def one_pass_comparison(scene, repeats: int = 3) -> dict:
    """One-pass basis against K + 1 separate renders on ``scene``: best times of ``repeats`` warm
    calls of each, interleaved (so that load from other jobs hits both alike), their ratio, and
    the per-group agreement (same seed: largest |difference| over the group's largest value;
    seeds 5 and 12: largest :func:`agreement_z` over the groups)."""
    methods = ("one-pass", "separate")
    times = dict.fromkeys(methods, math.inf)
    for m in methods:
        render_basis(scene, seed=3, method=m)  # warm-up (compiles each kernel once)
    for _ in range(repeats):
        for m in methods:
            t = time.perf_counter()
            render_basis(scene, seed=3, method=m)
            times[m] = min(times[m], time.perf_counter() - t)
    same = [render_basis(scene, seed=5, method=m) for m in ("one-pass", "separate")]
    other = render_basis(scene, seed=12, method="separate")
    groups = list(same[0].leds) + [None]

    def image(basis, k):
        return basis.ambient if k is None else basis.leds[k]

    rel = max(float(np.abs(image(same[0], k) - image(same[1], k)).max()
                    / max(float(np.abs(image(same[1], k)).max()), 1e-30)) for k in groups)
    z = max(agreement_z(image(same[0], k), image(other, k)) for k in groups)
    return {"leds": len(groups) - 1, "one_pass_s": times["one-pass"],
            "separate_s": times["separate"], "speedup": times["separate"] / times["one-pass"],
            "same_seed_max_rel_diff": rel, "agreement_max_z": z}


def timed(fn, repeats: int = 2) -> float:
    """Best wall time (s) of ``repeats`` calls after one warm-up call."""
    fn()
    best = math.inf
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def brute_force(scene, timing, spp: int, seed: int) -> np.ndarray:
    """Sum global-shutter sub-exposures of length τ_row: ``rows + τ_exp/τ_row`` renders."""
    mi = mitsuba()
    waves = {led.led_id: led.waveform for led in scene.leds}
    n_slices = timing.rows + math.ceil(timing.exposure_s / timing.row_time_s)
    tau = timing.row_time_s
    out = np.zeros((timing.rows, timing.columns, 3), np.float64)
    starts = timing.row_start_s()
    for j in range(n_slices):
        t_a = timing.t0_s + j * tau
        for led_id, tex in scene.textures.items():
            tex.set_rows(table=np.ones(1), scale=float(waves[led_id].mean(t_a, t_a + tau)),
                         row_time_s=tau)
        sub = np.array(mi.render(scene.mi_scene, seed=seed + j, spp=spp), dtype=np.float64)
        # Fraction of slice j inside each row's window [start, start + τ_exp].
        overlap = np.clip(np.minimum(t_a + tau, starts + timing.exposure_s)
                          - np.maximum(t_a, starts), 0.0, None) / timing.exposure_s
        out += overlap[:, None, None] * sub
    return out.astype(np.float32)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="office")
    ap.add_argument("--camera", default="iphone6")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--brute-width", type=int, default=320)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--exposure-s", type=float, default=1 / 8000)
    ap.add_argument("--compose-frames", type=int, default=200)
    ap.add_argument("--basis-width", type=int, default=160,
                    help="width of the one-pass basis comparison (K = 4 and 32)")
    ap.add_argument("--basis-only", action="store_true", help="only the one-pass comparison")
    ap.add_argument("--quick", action="store_true", help="small sizes and spp (smoke run)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.width, args.brute_width, args.spp, args.compose_frames = 320, 240, 4, 50
    mi = mitsuba()
    one_pass = {}
    basis_cam = resolve_camera(args.camera, args.basis_width)
    with tempfile.TemporaryDirectory() as tmp:
        grid = Path(tmp) / "grid32.xml"
        grid.write_text(grid_scene_xml(scene_path("office"), 32))
        for k, name in ((4, "office"), (32, grid)):
            one_pass[k] = one_pass_comparison(load_scene(name, camera=basis_cam, spp=args.spp))
    basis_result = {
        "basis_width": basis_cam.width, "basis_height": basis_cam.height,
        "one_pass_speedup_k4": one_pass[4]["speedup"],
        "one_pass_speedup_k32": one_pass[32]["speedup"],
        "one_pass_agreement": max(r["agreement_max_z"] for r in one_pass.values()),
        "one_pass_same_seed_max_rel_diff": max(r["same_seed_max_rel_diff"]
                                               for r in one_pass.values()),
        "one_pass": {f"k{k}": r for k, r in one_pass.items()}}
    print(f"basis in one pass, {basis_cam.width}x{basis_cam.height}, {args.spp} spp, "
          f"{mi.variant()}, warm kernel cache")
    for k, r in one_pass.items():
        print(f"  K = {k:2d}: one pass {r['one_pass_s']:7.3f} s, {k + 1} renders "
              f"{r['separate_s']:7.3f} s: {r['speedup']:5.1f}x (target at K = 32: >= 16x); "
              f"same seed max rel. diff {r['same_seed_max_rel_diff']:.1e}, "
              f"other seed max |z| {r['agreement_max_z']:.2f}")
    if args.basis_only:
        if args.json:
            print_json({"scene": args.scene, "spp": args.spp, "variant": mi.variant(),
                        "kernel_cache": "warm", **basis_result})
        return 0
    cam = resolve_camera(args.camera, args.width)
    scene = load_scene(args.scene, camera=cam, spp=args.spp)

    with tempfile.TemporaryDirectory() as tmp:
        plain_path = Path(tmp) / "plain.xml"
        plain_path.write_text(plain_scene_xml(scene_path(args.scene), cam))
        plain = mi.load_file(str(plain_path), width=cam.width, height=cam.height, spp=args.spp,
                             max_depth=4)
        plain_s = timed(lambda: np.array(mi.render(plain, seed=1, spp=args.spp)))

    kw = {"spp": args.spp, "exposure_s": args.exposure_s}
    single_s = timed(lambda: render(scene, seed=1, **kw))
    row_s = timed(lambda: render(scene, seed=1, strategy="row-by-row", **kw), repeats=1)
    basis = render_basis(scene, spp=args.spp, seed=1)  # warm-up (its kernel differs)
    t = time.perf_counter()
    basis = render_basis(scene, spp=args.spp, seed=2)
    basis_render_s = time.perf_counter() - t
    rng = np.random.default_rng(0)
    timings = [timing_for(cam, exposure_s=args.exposure_s, t0_s=float(t0))
               for t0 in rng.uniform(0, 1, args.compose_frames)]
    means = [row_means(scene, tm) for tm in timings]
    compose(basis, means[0])
    t = time.perf_counter()
    for m in means:
        compose(basis, m)
    compose_fps = args.compose_frames / (time.perf_counter() - t)

    small_cam = resolve_camera(args.camera, args.brute_width)
    small = load_scene(args.scene, camera=small_cam, spp=args.spp)
    small_timing = timing_for(small_cam, exposure_s=args.exposure_s)
    brute_s = timed(lambda: brute_force(small, small_timing, args.spp, 7), repeats=1)
    small_single_s = timed(lambda: render(small, seed=1, **kw))

    result = {
        "scene": args.scene, "width": cam.width, "height": cam.height, "spp": args.spp,
        "variant": mi.variant(), "kernel_cache": "warm",
        "plain_s": plain_s, "single_pass_s": single_s, "row_by_row_s": row_s,
        "single_pass_over_plain": single_s / plain_s, "row_by_row_over_plain": row_s / plain_s,
        "basis_renders_s": basis_render_s, "basis_compose_frames_per_s": compose_fps,
        "brute_force_width": small_cam.width, "brute_force_height": small_cam.height,
        "brute_force_renders": small_cam.height + math.ceil(args.exposure_s
                                                            / small_cam.row_time_s),
        "brute_force_s": brute_s, "single_pass_small_s": small_single_s,
        "brute_force_speedup": brute_s / small_single_s, **basis_result,
    }
    print(f"{args.scene} {cam.width}x{cam.height}, {args.spp} spp, {mi.variant()}, warm kernel cache")
    rows = [("plain Mitsuba render", plain_s, 1.0),
            ("single-pass", single_s, single_s / plain_s),
            ("row-by-row", row_s, row_s / plain_s),
            (f"basis in one pass (K = {len(basis.leds)})", basis_render_s,
             basis_render_s / plain_s)]
    for name, sec, ratio in rows:
        print(f"  {name:28s} {sec:8.3f} s   {ratio:6.2f}x plain")
    print(f"  basis compose                {compose_fps:8.0f} frames/s")
    print(f"  brute force at {small_cam.width}x{small_cam.height} "
          f"({result['brute_force_renders']} renders) {brute_s:.2f} s vs single-pass "
          f"{small_single_s:.4f} s: {result['brute_force_speedup']:.0f}x")
    if args.json:
        print_json(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
