"""``vlcsim sweep CONFIG.toml --out RESULT.zarr``: run a parameter sweep into a Zarr store.

The config is validated before any work starts (and before anything is written); ``--check``
validates only (O(groups), no point is enumerated); ``--resume`` completes a store made by the
same config (computing its missing or damaged points); ``--scheduler ADDRESS`` runs on a Dask
cluster. With ``--json`` stdout is one JSON document and the summary table goes to stderr.
"""

from __future__ import annotations

import functools
import sys
import time
from pathlib import Path

from vlcsim.commands import add_command


def register(sub) -> None:
    p = add_command(
        sub, "sweep", summary="run a parameter sweep (TOML config) into a Zarr store",
        description="Run a parameter sweep described by a TOML config (swept and fixed "
        "parameters, metrics) into one Zarr store, written as points finish. The config is "
        "checked before any work; --resume completes an interrupted store; --scheduler runs "
        "the points on a Dask cluster. 'vlcsim plot' draws the result.",
        examples=["vlcsim sweep my_sweep.toml --out my_sweep.zarr",
                  "vlcsim plot my_sweep.zarr --out-dir plots"])
    p.add_argument("config", help="sweep config (TOML), e.g. vlcsim/data/example_sweep.toml in "
                   "a checkout")
    p.add_argument("--out", help="Zarr store to write (default: renders/<config name>.zarr)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786); default: "
                   "local processes")
    p.add_argument("--workers", type=int, help="local worker processes (default: one per core; "
                   "0 = in this process)")
    p.add_argument("--render-workers", choices=("auto", "yes", "no"), default="auto",
                   help="render the groups in the local workers (default auto: with many groups "
                   "on a CPU variant)")
    p.add_argument("--resume", action="store_true", help="complete an interrupted store")
    p.add_argument("--overwrite", action="store_true", help="replace an existing vlcsim store")
    p.add_argument("--check", action="store_true", help="validate the config and exit")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true",
                   help="print a JSON summary as the only stdout (the table goes to stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    from vlcsim.errors import ParameterError
    from vlcsim.io import print_json
    from vlcsim.sweep import load_config, run_sweep

    say = functools.partial(print, file=sys.stderr if args.json else sys.stdout)
    if args.resume and args.overwrite:
        raise ParameterError("--overwrite", True, "either --resume or --overwrite, not both")
    config = load_config(args.config)
    if args.workers is not None and not 0 <= args.workers <= 1024:
        raise ParameterError("--workers", args.workers, "an integer in [0, 1024]")
    out = Path(args.out) if args.out else Path("renders") / f"{config.name}.zarr"
    summary = {"config": str(args.config), "out": str(out), "points": config.size,
               "axes": {k: len(v) for k, v in config.axes.items()},
               "render_groups": config.group_count, "metrics": list(config.metrics)}
    if args.check:
        say(f"config OK: {config.size} points in {config.group_count} render group(s), axes "
            + ", ".join(f"{k}[{n}]" for k, n in summary["axes"].items()))
        if args.json:
            print_json(summary)
        return 0
    start = time.perf_counter()
    ds = run_sweep(config, out, scheduler=args.scheduler, workers=args.workers,
                   render_workers={"auto": None, "yes": True, "no": False}[args.render_workers],
                   resume=args.resume, overwrite=args.overwrite, progress=not args.no_progress)
    elapsed = time.perf_counter() - start
    done = int(ds["done"].sum())
    say(f"{out}: {done}/{config.size} points, {elapsed:.1f} s")
    for m in config.metrics:
        v = ds[m].values
        say(f"  {m:20s} [{ds[m].attrs.get('units', '')}]  min {_fmt(v, min)}  max {_fmt(v, max)}")
    if args.json:
        print_json({**summary, "done": done, "elapsed_s": elapsed})
    return 0


def _fmt(values, fn) -> str:
    import numpy as np

    finite = values[np.isfinite(values)]
    return f"{fn(finite.ravel()):.4g}" if finite.size else "nan"
