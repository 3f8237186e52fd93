"""``vlcsim demo``: the README's main job — the whole chain on the bundled default scene.

render (office, single-pass) → sensor → detector → PnP position against the ground truth, then a
small frequency × exposure sweep (the packaged ``vlcsim/data/example_sweep.toml``) and its plots.
"""

from __future__ import annotations

import functools
import sys
from importlib import resources
from pathlib import Path

from vlcsim.commands import add_command

DEFAULT_SCENE = "office"


def register(sub) -> None:
    p = add_command(
        sub, "demo", summary="run the whole chain on the default scene, then a small sweep",
        description="Run the whole chain on the bundled office scene: render a rolling-shutter "
        "frame, expose it with the camera's sensor model, detect the LEDs by frequency and solve "
        "the camera's position against the scene's ground truth; then run a small frequency x "
        "exposure sweep and plot it. Everything is written into --out-dir.",
        examples=["vlcsim demo --out-dir demo"])
    p.add_argument("--out-dir", default="renders", help="output folder (default: renders)")
    p.add_argument("--scene", default=DEFAULT_SCENE,
                   help=f"bundled scene name or scene .xml file (default: {DEFAULT_SCENE})")
    p.add_argument("--camera", default="iphone6",
                   help="camera preset (see 'vlcsim cameras') or camera file (default: iphone6)")
    p.add_argument("--width", type=int, default=640, help="image width in pixels (default: 640)")
    p.add_argument("--spp", type=int, default=16, help="samples per pixel (default: 16)")
    p.add_argument("--exposure-s", type=float, default=1 / 8000,
                   help="exposure time per row in s (default: 1/8000)")
    p.add_argument("--iso", type=float, default=None, help="ISO (default: the camera's base ISO)")
    p.add_argument("--seed", type=int, default=0, help="seed of the render and the sensor noise")
    p.add_argument("--no-sweep", action="store_true", help="skip the example sweep")
    p.add_argument("--json", action="store_true",
                   help="print a JSON summary as the only stdout (the progress goes to stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    from vlcsim.chain import run_chain
    from vlcsim.io import preview_png, print_json, write_png
    from vlcsim.render import resolve_camera

    out = Path(args.out_dir)
    # With --json, stdout carries only the JSON document; the narration goes to stderr.
    say = functools.partial(print, file=sys.stderr if args.json else sys.stdout, flush=True)
    camera = resolve_camera(args.camera, args.width)
    # The render command's bound, before any work (a loaded scene skips render()'s own check).
    from vlcsim.errors import check_int
    from vlcsim.render import MAX_SPP
    from vlcsim.render.limits import check_memory

    check_memory(camera, check_int("spp", args.spp, 1, MAX_SPP))
    say(f"[1/4] render {args.scene} at {camera.width}x{camera.height}, {args.spp} spp, "
          f"exposure {args.exposure_s:g} s (camera {camera.name}, row time "
          f"{camera.row_time_s * 1e6:.2f} us)")
    res = run_chain(args.scene, camera=camera, exposure_s=args.exposure_s, iso=args.iso,
                    spp=args.spp, seed=args.seed, progress=True)
    exr = res.frame.write_exr(out / f"{args.scene}.exr")
    preview_png(out / f"{args.scene}.preview.png", res.frame.radiance)
    png = write_png(out / f"{args.scene}_camera.png", res.image)
    say(f"      wrote {exr}, {png}")
    say(f"[2/4] detect: {len(res.detections)} LED(s)")
    say(f"      {'id':>4s} {'f (Hz)':>8s} {'SNR dB':>7s} {'centroid (px)':>18s}  "
        "refined by the LED's size (px)")
    refined = res.refined_centroids_px or {}
    for d in res.detections:
        r = refined.get(d.led_id)
        say(f"      {d.led_id!s:>4s} {d.frequency_hz:8.1f} {d.snr_db:7.1f} "
            f"({d.centroid_px[0]:7.1f}, {d.centroid_px[1]:7.1f})"
            + (f"  ({r[0]:7.1f}, {r[1]:7.1f})" if r is not None else ""))
    summary = {"scene": args.scene, "exr": str(exr), "camera_png": str(png),
               "detections": [{"led_id": d.led_id, "frequency_hz": d.frequency_hz,
                               "snr_db": d.snr_db, "centroid_px": list(d.centroid_px),
                               "refined_centroid_px": (list(refined[d.led_id])
                                                       if d.led_id in refined else None)}
                              for d in res.detections]}
    if res.pose is not None:
        say(f"[3/4] position ({res.pose.method}): error {res.position_error_m * 1e3:.1f} mm,"
            f" orientation error {res.orientation_error_rad * 1e3:.2f} mrad "
            f"(true camera at {res.true_world_from_camera[:3, 3].round(3).tolist()} m)")
        summary.update(position_error_m=res.position_error_m,
                       orientation_error_rad=res.orientation_error_rad)
    else:
        say("[3/4] position: fewer than 3 LEDs detected, no PnP fix")
    if not args.no_sweep:
        summary["sweep"] = _sweep(out, say)
    if args.json:
        print_json(summary)
    return 0


def _sweep(out: Path, say) -> str:
    from vlcsim.sweep import run_sweep

    store = out / "example_sweep.zarr"
    with resources.as_file(resources.files("vlcsim") / "data" / "example_sweep.toml") as config:
        say(f"[4/4] sweep {config.name} -> {store}")
        run_sweep(config, store, resume=True)
    try:
        from vlcsim.plots import plot_result
    except ImportError:
        return str(store)
    for path in plot_result(store, out_dir=out):
        say(f"      wrote {path}")
    return str(store)
