"""ROI benchmark: a full-resolution photo rendered only around its LEDs vs the whole frame.

One run, one scene, one camera, equal spp: the full frame with :func:`vlcsim.render.render`, then
the same frame as windows around each LED's image (``rois=``, pasted into a full-size zero frame),
every row with the native τ_row. The windows are the projections of each LED shape's bounding box
(the luminaire's glow skirt included) plus ``--margin-px``. Times:

- full frame: after an untimed launch of one row block of the same size (so its kernel is
  compiled; each block of the frame reuses it);
- ROIs cold: every window's kernel compiled in this process (Dr.Jit compiles a kernel per window
  geometry; its on-disk cache may hold them from an earlier run);
- ROIs warm: the same windows again.

The ROI render is checked against the full frame in the same run: each window's summed radiance
agrees within Monte Carlo noise (relative difference printed).

Usage: ``python experiments/bench_roi.py [--quick] [--scene luxapose_rig] [--spp 4] [--json]``
(``--quick``: the camera scaled to a quarter of its width — a smoke run, not the reported figures).
Default scene: ``luxapose_rig`` where it is bundled, else ``office``; camera ``lumia1020``.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from vlcsim.io import print_json
from vlcsim.render import Window, render, resolve_camera
from vlcsim.render.launch import SAMPLES_PER_BLOCK
from vlcsim.scene import bundled_scenes, load_scene
from vlcsim.variant import mitsuba


def led_windows(scene, margin_px: int) -> list[Window]:
    """Windows around the image of each LED in front of the camera (bounding-box corners
    projected through the pinhole, widened by ``margin_px``, clipped to the frame)."""
    cam = scene.camera
    camera_from_world = np.linalg.inv(scene.world_from_camera)
    corners = np.array([[i, j, k] for i in (-0.5, 0.5) for j in (-0.5, 0.5) for k in (-0.5, 0.5)])
    windows = []
    for led in scene.leds:
        world = led.centre_m + corners * led.size_m
        local = (camera_from_world[:3, :3] @ world.T).T + camera_from_world[:3, 3]
        if np.any(local[:, 2] <= 0):
            continue
        u = cam.fx_px * local[:, 0] / local[:, 2] + cam.cx_px
        v = cam.fy_px * local[:, 1] / local[:, 2] + cam.cy_px
        x0, x1 = max(0, math.floor(u.min()) - margin_px), min(cam.width, math.ceil(u.max()) + 1
                                                               + margin_px)
        y0, y1 = max(0, math.floor(v.min()) - margin_px), min(cam.height, math.ceil(v.max()) + 1
                                                               + margin_px)
        if x0 < x1 and y0 < y1:
            windows.append(Window(x0, y0, x1, y1))
    return windows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="luxapose_rig" if "luxapose_rig" in bundled_scenes()
                    else "office")
    ap.add_argument("--camera", default="lumia1020")
    ap.add_argument("--spp", type=int, default=4)
    ap.add_argument("--margin-px", type=int, default=16)
    ap.add_argument("--quick", action="store_true", help="a quarter of the width (smoke run)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    mi = mitsuba()
    cam = resolve_camera(args.camera)
    if args.quick:
        cam = resolve_camera(args.camera, cam.width // 4)
    scene = load_scene(args.scene, camera=cam, spp=args.spp, max_depth=4)
    windows = led_windows(scene, args.margin_px if not args.quick else max(1, args.margin_px // 4))
    if not windows:
        raise SystemExit(f"no LED of scene '{args.scene}' is in view")

    rows_per_block = math.ceil(cam.height / max(1, math.ceil(cam.height * cam.width * args.spp
                                                             / SAMPLES_PER_BLOCK)))
    render(scene, seed=0, roi=(0, 0, cam.width, rows_per_block))  # the full frame's kernel
    t = time.perf_counter()
    full = render(scene, seed=1).radiance
    full_s = time.perf_counter() - t
    t = time.perf_counter()
    render(scene, seed=2, rois=windows)
    cold_s = time.perf_counter() - t
    t = time.perf_counter()
    pasted = render(scene, seed=3, rois=windows).radiance
    warm_s = time.perf_counter() - t

    sums = [(float(pasted[w.slices].sum(dtype=np.float64)), float(full[w.slices].sum(
        dtype=np.float64))) for w in windows]
    rel = [abs(a - b) / b for a, b in sums if b > 0]
    roi_pixels = int(sum(w.width * w.height for w in windows))
    result = {
        "scene": args.scene, "camera": cam.name, "width": cam.width, "height": cam.height,
        "spp": args.spp, "variant": mi.variant(), "rois": [w.to_list() for w in windows],
        "roi_pixels": roi_pixels, "roi_pixel_fraction": roi_pixels / (cam.width * cam.height),
        "full_frame_s": full_s, "rois_cold_s": cold_s, "rois_warm_s": warm_s,
        "speedup_cold": full_s / cold_s, "speedup_warm": full_s / warm_s,
        "window_sum_max_rel_diff": max(rel) if rel else None,
        "light_outside_rois_fraction": 1 - sum(b for _, b in sums) / float(full.sum(
            dtype=np.float64)) if full.any() else 0.0,
    }
    print(f"{args.scene}, {cam.name} {cam.width}x{cam.height}, {args.spp} spp, {mi.variant()}, "
          f"{len(windows)} ROIs ({100 * result['roi_pixel_fraction']:.2f}% of the pixels)")
    print(f"  full frame            {full_s:8.2f} s")
    print(f"  ROIs, kernels cold    {cold_s:8.2f} s   {result['speedup_cold']:6.1f}x faster")
    print(f"  ROIs, kernels warm    {warm_s:8.2f} s   {result['speedup_warm']:6.1f}x faster")
    print(f"  ROI vs full, window sums: max relative difference "
          f"{result['window_sum_max_rel_diff']:.2e}; light outside the ROIs "
          f"{100 * result['light_outside_rois_fraction']:.2f}% of the full frame's")
    if args.json:
        print_json(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
