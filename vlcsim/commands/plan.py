"""``vlcsim plan ROOM --cameras P1,P2,… [--leds N | --layout FILE] [--out DIR] [--json]``: the
deployment planner (:mod:`vlcsim.plan`, ``docs/plan.md``).

It plans a channel plan safe for every listed camera over its exposure range, evaluates a layout
over the floor at hand-held poses (tags in view, decodable tags, predicted position error,
coverage), optimises a layout of N LEDs on the mounting grid beside the regular grid, and checks
the prediction with the renderer at K poses per camera. ``--out DIR`` gets ``plan.json`` and the
maps ``coverage.png``, ``tags.png``, ``error.png``. With ``--json`` stdout is the plan document
and the progress and table go to stderr.
"""

from __future__ import annotations

import sys

from vlcsim.commands import add_command


def _pair(text: str):
    from vlcsim.errors import ParameterError

    try:
        lo, hi = (float(v) for v in str(text).split(","))
    except ValueError:
        raise ParameterError("exposure_range", text, "two exposures LO,HI in s (e.g. 5e-5,2e-4)"
                             ) from None
    return lo, hi


def register(sub) -> None:
    p = add_command(
        sub, "plan", summary="plan where the LEDs go and at which frequencies, for the listed phones",
        description="Plan a VLC positioning deployment: a channel plan safe for every listed "
        "camera over its exposure range, the coverage, tags in view and predicted position error "
        "over the floor at hand-held poses, an optimised layout of N LEDs beside the regular "
        "grid, and the prediction checked by the renderer at K poses per camera.",
        examples=["vlcsim plan office --cameras pixel4,iphone6 --out plans/office",
                  "vlcsim plan 10x8x3 --cameras pixel4,iphone6 --leds 20 --json > plan.json",
                  "vlcsim plan 10x8x3 --cameras pixel4 --layout plans/office/plan.json --check-points 0"])
    p.add_argument("room", help="a bundled scene (office …), a population config (.toml) or a "
                   "size LxWxH in m (10x8x3)")
    p.add_argument("--cameras", required=True, help="comma-separated camera presets or files")
    g = p.add_mutually_exclusive_group()
    g.add_argument("--leds", type=int, help="optimise a layout of N LEDs (beside the regular grid)")
    g.add_argument("--layout", help="evaluate this layout (JSON: leds[].position_m, or a plan.json)")
    p.add_argument("--out", help="folder for plan.json and the PNG maps")
    p.add_argument("--overwrite", action="store_true", help="replace the vlcsim output in --out")
    p.add_argument("--width", type=int, default=640, help="image width (px) the cameras are "
                   "binned to (default 640)")
    p.add_argument("--exposure-range", default="5e-5,2e-4", help="exposure range LO,HI (s) of "
                   "every camera (default 5e-5,2e-4)")
    p.add_argument("--iso", type=float, help="ISO (default each camera's base ISO)")
    p.add_argument("--grid-step", type=float, default=0.5, help="floor grid step (m)")
    p.add_argument("--poses", type=int, default=8, help="hand-held poses per floor point")
    p.add_argument("--seed", type=int, default=0, help="seed of the poses and the check")
    p.add_argument("--target-error", type=float, default=0.1, help="coverage's target error (m)")
    p.add_argument("--objective", default="coverage", help="coverage (at the target error) or p90")
    p.add_argument("--mount-grid", type=float, default=0.1, help="mounting grid step (m), "
                   "through the room's centre")
    p.add_argument("--mount-margin", type=float, default=0.3, help="LEDs' distance from walls (m)")
    p.add_argument("--max-evaluations", type=int, default=200, help="the optimiser's budget")
    p.add_argument("--check-points", type=int, default=3, help="rendered checks per camera (0: "
                   "none)")
    p.add_argument("--spp", type=int, default=4, help="samples per pixel of the check's renders")
    p.add_argument("--check-isp", default="neutral", help="the phone ISP that develops the "
                   "check's frames into a JPEG (neutral, lumia1020; none: the sensor's image)")
    p.add_argument("--plan-rows", type=int, help="rows of the smallest decodable blob (default "
                   "96 at 640 px, scaled with --width)")
    p.add_argument("--led-diameter", type=float, default=0.6, help="LED disc diameter (m; "
                   "the luminance stays the default 0.6 m disc's, 2e4 cd/m2)")
    p.add_argument("--json", action="store_true",
                   help="print the plan as one JSON document on stdout (the table goes to stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    from vlcsim.errors import check_int
    from vlcsim.io import print_json
    from vlcsim.plan.planner import PlanSettings, run_plan

    out = sys.stderr if args.json else sys.stdout
    settings = PlanSettings(
        room=args.room, cameras=args.cameras, leds=args.leds, layout=args.layout,
        width_px=args.width, exposure_range_s=_pair(args.exposure_range), iso=args.iso,
        grid_step_m=args.grid_step, poses_per_point=args.poses,
        seed=check_int("seed", args.seed, 0), target_error_m=args.target_error,
        objective=args.objective, mount_grid_m=args.mount_grid, mount_margin_m=args.mount_margin,
        max_evaluations=args.max_evaluations,
        check_points=check_int("check_points", args.check_points, 0, 1000),
        spp=check_int("spp", args.spp, 1, 1024),
        check_isp=None if args.check_isp == "none" else args.check_isp,
        plan_rows=args.plan_rows,
        led_diameter_m=args.led_diameter)
    folder = None
    if args.out:
        from vlcsim.folders import OutputFolder

        folder = OutputFolder(args.out, "vlcsim-plan", overwrite=args.overwrite)
    try:
        doc, art = run_plan(settings, progress=lambda m: print(m, file=sys.stderr))
        if folder is not None:
            write_outputs(folder, doc, art)
    except BaseException:
        if folder is not None:
            folder.release(failed=True)
        raise
    if folder is not None:
        folder.release()
    print_table(doc, file=out)
    if args.json:
        print_json(doc)
    return 0


def write_outputs(folder, doc: dict, art: dict) -> None:
    """``plan.json`` and the maps into the output folder (each written atomically)."""
    import json

    from vlcsim.folders import Record
    from vlcsim.io import atomic_path
    from vlcsim.plan.maps import MAPS, write_maps

    folder.start(Record(kind="vlcsim-plan", files=frozenset(
        ["plan.json"] + [f"{m}.png" for m in MAPS])))
    write_maps(folder.path, art["room"], art["poses"], art["evaluation"], art["positions"],
               art["frequencies"])
    with atomic_path(folder.path / "plan.json") as tmp:
        tmp.write_text(json.dumps(doc, indent=1) + "\n")


def _num(v, fmt=".3f") -> str:
    return "-" if v is None else format(v, fmt)


def print_table(doc: dict, *, file) -> None:
    """The plan as a table: channels, per camera coverage and errors, the optimisation, the check."""
    say = lambda *a: print(*a, file=file)  # noqa: E731
    r = doc["room"]
    say(f"{r['name']} ({r['length_m']:g} × {r['width_m']:g} × {r['ceiling_m']:g} m), "
        f"{len(doc['plan']['leds'])} LEDs ({doc['layout_source']}), channels "
        + ", ".join(f"{f:g}" for f in doc["plan"]["channels_hz"]) + " Hz; safe: "
        + ", ".join(f"{k} {'yes' if v['safe'] else 'NO'}" for k, v in doc["plan"]["check"].items()))
    say(f"{'camera':<12} {'coverage':>8} {'fix':>6} {'pnp':>6} {'p90 m':>7} {'median m':>8} "
        f"{'in view':>7} {'decodable':>9}")
    for name, v in doc["per_camera"].items():
        say(f"{name:<12} {v['coverage_fraction']:8.3f} {v['fix_fraction']:6.3f} "
            f"{v['pnp_fraction']:6.3f} {_num(v['p90_position_error_m']):>7} "
            f"{_num(v['median_position_error_m']):>8} {v['mean_tags_in_view']:7.2f} "
            f"{v['mean_decodable_tags']:9.2f}")
    say(f"coverage_fraction {doc['coverage_fraction']:.3f} at {doc['target_error_m']:g} m, "
        f"p90_position_error_m {_num(doc['p90_position_error_m'])}")
    o = doc.get("optimisation")
    if o:
        g, b = o["regular_grid"], o["optimised"]
        hg, hb = o["held_out"]["regular_grid"], o["held_out"]["optimised"]
        say(f"optimised ({o['objective']}, {o['evaluations']} evaluations, {o['moves']} moves): "
            f"coverage {b['coverage_fraction']:.3f} vs regular grid {g['coverage_fraction']:.3f}, "
            f"p90 {_num(b['p90_position_error_m'])} vs {_num(g['p90_position_error_m'])} m; "
            f"held-out poses: {hb['coverage_fraction']:.3f} vs {hg['coverage_fraction']:.3f}")
    a = doc["prediction_agreement"]
    if a.get("points"):
        say(f"rendered check, {a['points']} points: decode agreement "
            f"{a['decode_agreement_fraction']:.3f}, p90 error ratio {_num(a['p90_error_ratio'])}"
            f" ({a['fix_points']} points with a fix; PnP alone {_num(a['p90_error_ratio_pnp'])}"
            f", {a['pnp_points']} points)")
