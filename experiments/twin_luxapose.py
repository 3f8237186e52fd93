"""The ``luxapose_rig`` twin against the real Luxapose photos, per LED (issue 10 "What it must show").

    python experiments/twin_luxapose.py [--quick] [--json] [--spp N] [--params k=v,…]

For each photo in ``../shared/real/luxapose/`` (``--quick``: ``small_blob.jpg`` only), in the
sensor's orientation (the portrait photo is rotated by 90°: a rotation, so PnP and the render
stay consistent; only the readout direction's sign, hence the band phase, is lost):

1. detect the LEDs (``vlcsim.detect``, candidates 2000…4000 Hz) and solve PnP against the twin's
   LED map (``vlcsim.positioning.static``): the camera's world_from_camera;
2. render, at that pose, a window of the native 7712×4352 sensor around each detected LED: a
   cropped preset (native pixels, focal length and τ_row, principal point moved) whose row 0 is
   sensor row ``y0``, so its exposure starts at ``t0 = y0·τ_row`` — the native timing without
   rendering the 33 MP frame (the render package's ROI option, issue 10 §4, had not landed);
3. sensor (lumia1020, 60 µs, ISO 100, Bayer raw) → the lumia1020 ISP → JPEG (q 95, 4:2:0);
4. measure the same window of the real photo and of the twin with ``vlcsim.compare`` and print,
   per LED, real vs sim with the issue's criteria.

The LED phases of the real photo are unknown (the twin's are arbitrary): only phase-free numbers
are compared. With ``--json`` the last line is one JSON object.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

REAL = Path(__file__).resolve().parents[2] / "shared" / "real" / "luxapose"
PHOTOS = ("small_blob.jpg", "2014-02-27--18-15-03-62.jpg")
FREQS = {"2000": 2000.0, "2500": 2500.0, "3000": 3000.0, "3500": 3500.0, "4000": 4000.0}
EXPOSURE_S = 60e-6
ISO = 100.0

#: (metric, kind, tolerance): "rel" |sim/real − 1| ≤ tol, "abs" |sim − real| ≤ tol, "db" the same in dB,
#: "code" 15 % or, below 20 codes, 3 codes.
CRITERIA = (("period_px", "rel", 0.02), ("diameter_10_px", "rel", 0.10), ("contrast", "abs", 0.05),
            ("bright_code", "code", 0.15), ("dark_code", "code", 0.15),
            ("dark_std_code", "rel", 0.25), ("snr_db", "db", 3.0))


def passes(kind: str, tol: float, real: float, sim: float) -> bool:
    if not (np.isfinite(real) and np.isfinite(sim)):
        return False
    if kind == "rel":
        return abs(sim / real - 1) <= tol if real else sim == 0
    if kind == "code":
        return abs(sim - real) <= (3.0 if real < 20 else tol * real)
    return abs(sim - real) <= tol


def sensor_view(image: np.ndarray) -> np.ndarray:
    """The photo with the sensor's rows along image y (a portrait photo rotated by 90°)."""
    return image if image.shape[1] >= image.shape[0] else np.ascontiguousarray(np.rot90(image))


def solve_pose(image, camera, leds) -> tuple[np.ndarray, list]:
    """(world_from_camera, detections) of a full-resolution photo."""
    from vlcsim.detect import detect
    from vlcsim.positioning.static import solve_pose_from_detections

    found = detect(image, camera=camera, candidates_hz=FREQS)
    led_map = {led.led_id: led.centre_m for led in leds}
    sol = solve_pose_from_detections([(d.led_id, d.centroid_px) for d in found], led_map, camera,
                                     gravity=None)
    return sol.world_from_camera, found


def window(detection, camera, *, margin: float = 4.0, multiple: int = 16) -> tuple[int, int, int, int]:
    """(x0, y0, w, h): a window around a detected blob, on the JPEG's 16 px grid, wider than tall."""
    x0, y0, x1, y1 = detection.bbox_px
    cx, cy = detection.centroid_px
    half = margin * max(x1 - x0, y1 - y0, 64) / 2
    h = int(np.ceil(2 * half / multiple) * multiple)
    w = h + 4 * multiple
    wx = int(np.clip(np.floor((cx - w / 2) / multiple) * multiple, 0, camera.width - w))
    wy = int(np.clip(np.floor((cy - h / 2) / multiple) * multiple, 0, camera.height - h))
    return wx, wy, min(w, camera.width), min(h, camera.height)


def render_window(scene_params, pose, camera, win, *, spp: int, seed: int):
    """The twin's phone JPEG (decoded RGB) of one native-timing window, and its render time."""
    from vlcsim.isp import get_isp, phone_jpeg
    from vlcsim.render import render
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor, lens_falloff

    x0, y0, w, h = win
    crop = replace(camera, width=w, height=h, cx_px=camera.cx_px - x0, cy_px=camera.cy_px - y0)
    t = time.perf_counter()
    scene = load_scene("luxapose_rig", camera=crop, spp=spp, max_depth=1, params=scene_params)
    frame = render(scene, exposure_s=EXPOSURE_S, t0_s=y0 * camera.row_time_s, seed=seed,
                   camera_pose=lambda _t: pose)
    seconds = time.perf_counter() - t
    # Lens fall-off of the full sensor, cut to the window: the sensor's own fall-off normalizes
    # the vignetting by the image's corner, which for a cropped preset is the crop's corner.
    falloff = lens_falloff(camera)[y0:y0 + h, x0:x0 + w, None]
    out = apply_sensor(frame.radiance * falloff, camera=crop, exposure_s=EXPOSURE_S, iso=ISO,
                       seed=seed, bayer=True, output="raw", falloff=False)
    _, rgb = phone_jpeg(out.raw_dn, settings=get_isp("lumia1020"), black_level_dn=out.black_level_dn,
                        white_level_dn=out.white_level_dn, bayer_pattern=crop.bayer_pattern)
    return rgb, crop, seconds


def compare_led(real_rgb, sim_rgb, crop, led_id):
    """BlobStats of the LED in the real and simulated windows (or None where not found)."""
    from vlcsim.compare import measure

    cand = {led_id: FREQS[led_id]}
    out = []
    for img in (real_rgb, sim_rgb):
        try:
            stats = measure(img, camera=crop, candidates_hz=cand)
            blobs = [b for b in stats.blobs if b.led_id == led_id]
            out.append(max(blobs, key=lambda b: b.snr_db) if blobs else None)
        except Exception as err:  # noqa: BLE001 — a failed measurement is a table entry
            print(f"  measure failed on LED {led_id}: {err}", file=sys.stderr)
            out.append(None)
    return out


def main(argv=None) -> int:
    from vlcsim.camera import get_preset
    from vlcsim.io import read_image
    from vlcsim.scene import list_leds

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small_blob.jpg only")
    parser.add_argument("--json", action="store_true", help="last line: one JSON object")
    parser.add_argument("--spp", type=int, default=4)
    parser.add_argument("--params", default="", help="scene parameters k=v,… (e.g. led_beam_n=3)")
    args = parser.parse_args(argv)
    if not REAL.is_dir():
        print(f"twin_luxapose: error: photos={REAL}: expected the Luxapose photos folder",
              file=sys.stderr)
        return 2
    params = dict(kv.split("=") for kv in args.params.split(",") if kv)
    camera = get_preset("lumia1020")
    leds = list_leds("luxapose_rig")
    result = {"photos": {}, "params": params, "spp": args.spp}
    for name in PHOTOS[:1] if args.quick else PHOTOS:
        real = sensor_view(read_image(REAL / name))
        pose, found = solve_pose(real, camera, leds)
        print(f"{name}: camera at {np.round(pose[:3, 3], 3).tolist()} m, {len(found)} LEDs")
        rows = {}
        for det in sorted(found, key=lambda d: d.frequency_hz):
            win = window(det, camera)
            x0, y0, w, h = win
            sim_rgb, crop, seconds = render_window(params, pose, camera, win, spp=args.spp, seed=1)
            real_blob, sim_blob = compare_led(real[y0:y0 + h, x0:x0 + w], sim_rgb, crop, det.led_id)
            entry = {"window": list(win), "render_s": seconds}
            for metric in ("diameter_50_px", "skirt_ratio", "peak_code") + tuple(c[0] for c in CRITERIA):
                r = getattr(real_blob, metric) if real_blob else float("nan")
                s = getattr(sim_blob, metric) if sim_blob else float("nan")
                crit = next((c for c in CRITERIA if c[0] == metric), None)
                entry[metric] = {"real": r, "sim": s,
                                 "pass": None if crit is None else passes(crit[1], crit[2], r, s)}
            rows[det.led_id] = entry
            print(f"  LED {det.led_id} Hz, window {w}×{h} at ({x0}, {y0}), render {seconds:.1f} s")
            for metric, e in entry.items():
                if isinstance(e, dict):
                    mark = "" if e["pass"] is None else ("  pass" if e["pass"] else "  MISS")
                    print(f"    {metric:<16} real {e['real']:9.3f}   sim {e['sim']:9.3f}{mark}")
        result["photos"][name] = {"pose": pose.tolist(), "leds": rows}
    if args.json:
        print(json.dumps(result, default=lambda o: o.tolist() if hasattr(o, "tolist") else str(o)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
