"""``vlcsim plot RESULT.zarr``: heatmaps (14 dB contour) and frequency-response plots to PNG."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser("plot", help="plot a sweep result (Zarr store) to PNG files")
    p.add_argument("result", help="Zarr store written by 'vlcsim sweep'")
    p.add_argument("--out-dir", default="renders", help="folder for the PNG files (renders/)")
    p.add_argument("--prefix", help="file-name prefix (default: the sweep's name)")
    p.add_argument("--json", action="store_true", help="print one JSON object last")
    p.set_defaults(func=run)


def run(args) -> int:
    from vlcsim.io import print_json
    from vlcsim.plots import plot_result

    paths = plot_result(args.result, args.out_dir, prefix=args.prefix)
    for p in paths:
        print(p)
    if not paths:
        print("nothing to plot: a heatmap needs two numeric swept axes, a response plot a "
              "frequency_hz axis and a contrast metric")
    if args.json:
        print_json({"result": args.result, "plots": [str(p) for p in paths]})
    return 0
