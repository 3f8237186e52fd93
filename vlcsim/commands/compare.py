"""``vlcsim compare REAL_IMAGE SIM_IMAGE --camera P``: per-LED statistics, real beside sim.

Blob diameters at 50 % and 10 % of peak, band period (px), each LED's measured frequency (Hz:
the detector's sub-bin tone fit) with its Cramér–Rao σ and the Rayleigh resolution 1/(N·τ_row)
of the blob's N rows, duty, bright and dark codes, Michelson contrast, peak code, dark patch and
the detector's SNR (:mod:`vlcsim.compare`), and a side-by-side crop montage (``--montage``).
"""

from __future__ import annotations

import sys

from vlcsim.commands import add_command


def register(sub) -> None:
    p = add_command(
        sub, "compare", summary="compare LED blob statistics of a real and a simulated image",
        description="Measure every LED blob in a real photo and in a simulated frame (blob "
        "diameters, band period, measured frequency with its σ and resolution, duty cycle, bright "
        "and dark levels, contrast, SNR) and print them side by side.",
        examples=["vlcsim compare photo.jpg render.png --camera lumia1020 "
                  "--candidates-hz 2000,2500,3000 --montage pair.png"])
    p.add_argument("real", help="real photo (PNG/JPEG/TIFF)")
    p.add_argument("sim", help="simulated frame (PNG/JPEG/TIFF)")
    p.add_argument("--camera", required=True, help="camera preset (see 'vlcsim cameras')")
    p.add_argument("--candidates-hz", help="comma-separated tag frequencies (Hz): LEDs are matched "
                   "by frequency; without it, by position order")
    p.add_argument("--montage", help="write a side-by-side crop montage PNG here")
    p.add_argument("--json", action="store_true", help="stdout: one JSON document (table on stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    from vlcsim.camera import get_preset
    from vlcsim.commands.detect import parse_frequencies
    from vlcsim.compare import compare, format_table, montage
    from vlcsim.io import print_json, read_image, write_png

    if args.montage is not None:  # before any work: a folder or a .txt is no PNG to write
        from pathlib import Path

        from vlcsim.commands.render import check_output
        from vlcsim.errors import ParameterError

        if Path(args.montage).suffix.lower() != ".png":
            raise ParameterError("--montage", args.montage, "a path ending in .png")
        check_output(Path(args.montage), "--montage")
    camera = get_preset(args.camera)
    candidates = parse_frequencies(args.candidates_hz)
    real_image = read_image(args.real, name="real")
    sim_image = read_image(args.sim, name="sim")
    real, sim, pairs = compare(real_image, sim_image, camera=camera, candidates_hz=candidates)
    print(f"{args.real} ({real.width}×{real.height}, {len(real.blobs)} LED(s)) vs {args.sim} "
          f"({sim.width}×{sim.height}, {len(sim.blobs)} LED(s)), camera {camera.name}",
          file=sys.stderr if args.json else sys.stdout)
    print(format_table(real, sim, pairs), file=sys.stderr if args.json else sys.stdout)
    if args.montage:
        write_png(args.montage, montage(real_image, sim_image, pairs))
    if args.json:
        print_json({"real": real.to_dict(), "sim": sim.to_dict(), "camera": camera.name,
                    "pairs": [[None if r is None else r.led_id, None if s is None else s.led_id]
                              for r, s in pairs]})
    return 0
