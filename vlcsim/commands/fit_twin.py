"""``vlcsim fit-twin PHOTOS… --map MAP.toml --camera CAM [--out SCENE.xml] [--json]``: a digital twin
of a room and phone from photos of its mapped LEDs.

Poses each photo against the map (any size: native, a resized copy, a crop; one that cannot be
posed is skipped with its reason), fits the LEDs' dome luminaires (radius, intensity, cosⁿ beam,
core and skirt, an intensity per LED) to the photos' bright bands with a bias correction through
the twin's own renders, fits each tag's oscillator offset from the photos' measured frequencies
(``led_<id>_frequency_error``; JSON ``frequency``), writes the scene (atomically) and prints,
per photo and LED, how many of the sim-vs-real criteria the twin meets (:mod:`vlcsim.twin`).
"""

from __future__ import annotations

import sys

from vlcsim.commands import add_command
from vlcsim.errors import ParameterError


def register(sub) -> None:
    p = add_command(
        sub, "fit-twin", summary="fit a digital twin's LEDs to photos of a mapped room, write its scene",
        description="Build a digital twin of a room and phone from photos of its LEDs: each photo "
        "is posed against the LED map, the LEDs' luminaires (radius, intensity, beam, skirt, an "
        "intensity per LED) are fitted to the photos' bright bands, the scene is written, and the "
        "twin is rendered at every photo's pose and judged per LED against the photo.",
        examples=["vlcsim fit-twin a.jpg b.jpg --map experiments/luxapose_rig_map.toml "
                  "--camera lumia1020 --scene luxapose_rig --out twin.xml"])
    p.add_argument("photos", nargs="+", help="photos (JPEG/PNG/TIFF) of the mapped LEDs")
    p.add_argument("--map", required=True, help="LED map (TOML: [[led]] id, frequency_hz, "
                   "position_m = [x, y, z])")
    p.add_argument("--camera", required=True,
                   help="camera preset (see 'vlcsim cameras') or camera file (.toml, .json)")
    p.add_argument("--out", help="write the fitted scene here (.xml)")
    p.add_argument("--scene", help="a scene (bundled name or .xml) that declares the luminaire "
                   "parameters led_<id>_radius_m, led_<id>_intensity_cd, led_edge, "
                   "led_skirt_length, led_beam_n: the fit goes into it (default: a new scene of the "
                   "map's LEDs)")
    p.add_argument("--exposure-s", type=float,
                   help="exposure asked of the camera (s; default the camera's; its model gives the "
                        "integration window)")
    p.add_argument("--iso", type=float, default=100.0, help="ISO of the photos (default 100)")
    p.add_argument("--per-led-radius", action="store_true",
                   help="a radius per LED (default one for alike LEDs)")
    p.add_argument("--refine", type=int, default=2,
                   help="bias-correction steps through the twin's renders (0–5, default 2)")
    p.add_argument("--spp", type=int, default=4, help="samples per pixel of the renders (default 4)")
    p.add_argument("--draws", type=int, default=1,
                   help="driver-jitter draws whose median scores the twin (default 1)")
    p.add_argument("--no-score", action="store_true", help="fit and write only, no per-LED score")
    p.add_argument("--json", action="store_true",
                   help="print one JSON object on stdout (the table goes to stderr)")
    p.set_defaults(func=run)


def check_args(args) -> None:
    """One-line errors for values out of range, before any work."""
    from pathlib import Path

    from vlcsim.errors import check_int, check_positive

    check_int("--refine", args.refine, 0, 5)
    check_int("--spp", args.spp, 1, 1024)
    check_int("--draws", args.draws, 1, 20)
    check_positive("--iso", args.iso)
    if args.exposure_s is not None:
        check_positive("--exposure-s", args.exposure_s, "s")
    if args.out is not None:
        from vlcsim.commands.render import check_output

        if Path(args.out).suffix.lower() != ".xml":
            raise ParameterError("--out", args.out, "a path ending in .xml")
        check_output(Path(args.out), "--out")
    missing = [p for p in args.photos if not Path(p).is_file()]
    if missing:
        raise ParameterError("photos", missing, "existing photo files")


def run(args) -> int:
    import tempfile
    from pathlib import Path

    from vlcsim.camera import get_preset
    from vlcsim.io import print_json
    from vlcsim.positioning.locate import load_map
    from vlcsim.twin import CRITERIA, fit_twin, score_twin, write_twin

    check_args(args)
    camera = get_preset(args.camera)
    leds = load_map(args.map)
    if args.scene is not None:
        from vlcsim.scene import scene_path

        scene_path(args.scene)
    table = sys.stderr if args.json else sys.stdout

    def say(text):
        print(text, file=table, flush=True)

    res = fit_twin(args.photos, leds=leds, camera=camera, exposure_s=args.exposure_s, iso=args.iso,
                   shared_radius=not args.per_led_radius, base=args.scene, refine=args.refine,
                   spp=args.spp, say=say)
    fit = res["fit"]
    say(f"fit: {res['views']} LED views; beam cos^{fit['beam_n']:.3f}, core {fit['edge']:.4f} and "
        f"skirt {fit['skirt_length']:.4f} of the radius; rms {fit['rms_codes']:.1f} codes")
    for led, v in fit["leds"].items():
        say(f"  LED {led}: radius {1e3 * v['radius_m']:.2f} mm, {v['intensity_cd']:.4g} cd")
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "twin.xml"
        write_twin(out, args.scene, leds, fit["params"])
        if args.out:
            say(f"wrote {out}")
        score = None
        if not args.no_score:
            seeds = None
            if args.draws > 1:
                from vlcsim.scene import list_leds

                seeds = {info.led_id: info.waveform.jitter_seed for info in list_leds(out)}
            score = score_twin(res["posed"], out, camera, res["candidates"], spp=args.spp,
                               exposure_s=res["exposure_s"], iso=args.iso, draws=args.draws,
                               jitter_seeds=seeds)
            for e in score["per_led"]:
                say(f"  {e['photo']} LED {e['led_id']}: {e['met']} of {e['total']} criteria met"
                    + (f"; missed {', '.join(e['missed'])}" if e["missed"] else ""))
            say(f"criteria met: {score['criteria_met']} of {score['criteria_total']} "
                f"({', '.join(m for m, *_ in CRITERIA)})")
    if args.json:
        doc = {"camera": camera.name, "map": str(args.map), "scene": args.scene,
               "out": args.out, "exposure_s": res["exposure_s"], "iso": args.iso,
               "params": fit["params"], "leds": fit["leds"], "beam_n": fit["beam_n"],
               "edge": fit["edge"], "skirt_length": fit["skirt_length"],
               "rms_codes": fit["rms_codes"], "frequency": res.get("frequency", {}),
               "photos": {p.name: {"how": p.how, "world_from_camera": p.pose.tolist(),
                                   "detected": sorted(d.led_id for d in p.detections)}
                          for p in res["posed"]},
               "skipped": res["skipped"]}
        if score is not None:
            doc.update(criteria_met=score["criteria_met"], criteria_total=score["criteria_total"],
                       per_led=score["per_led"], tables=score["photos"])
        print_json(finite(doc))
    return 0


def finite(obj):
    """``obj`` with every non-finite float as ``None`` (JSON has no NaN; ``jq`` refuses it)."""
    import math

    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [finite(v) for v in obj]
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj
