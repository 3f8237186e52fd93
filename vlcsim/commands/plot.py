"""``vlcsim plot RESULT.zarr``: heatmaps (SNR-threshold contour) and frequency-response plots to PNG.

Only stores written by ``vlcsim sweep`` are read; with ``--json`` stdout is one JSON document
and the file list goes to stderr.
"""

from __future__ import annotations

import functools
import sys

from vlcsim.commands import add_command


def register(sub) -> None:
    p = add_command(
        sub, "plot", summary="plot a sweep result (Zarr store) to PNG files",
        description="Plot a result written by 'vlcsim sweep': heatmaps over two swept "
        "parameters (with the detection threshold's contour) and frequency-response curves, as "
        "PNG files.",
        examples=["vlcsim plot renders/example_sweep.zarr --out-dir plots"])
    p.add_argument("result", help="Zarr store written by 'vlcsim sweep'")
    p.add_argument("--out-dir", default="renders", help="folder for the PNG files (renders/)")
    p.add_argument("--prefix", help="file-name prefix (default: the sweep's name)")
    p.add_argument("--json", action="store_true",
                   help="print a JSON summary as the only stdout (the file list goes to stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    from vlcsim.errors import ParameterError
    from vlcsim.io import print_json
    from vlcsim.plots import plot_result

    if args.prefix is not None and (not args.prefix or "/" in args.prefix
                                    or args.prefix.startswith(".")):
        raise ParameterError("--prefix", args.prefix, "a file-name prefix without '/' or a "
                             "leading '.'")
    say = functools.partial(print, file=sys.stderr if args.json else sys.stdout)
    paths = plot_result(args.result, args.out_dir, prefix=args.prefix)
    for p in paths:
        say(p)
    if not paths:
        print("nothing to plot: a heatmap needs two numeric swept axes, a response plot a "
            "frequency_hz axis and a contrast metric", file=sys.stderr)
    if args.json:
        print_json({"result": args.result, "plots": [str(p) for p in paths]})
    return 0
