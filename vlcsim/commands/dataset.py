"""``vlcsim dataset CONFIG.toml --out DIR``: write a labelled synthetic dataset (or complete one).
A config with a ``[video]`` table instead of ``[dataset]`` writes a rendered sequence of a moving
phone (:mod:`vlcsim.video`, format ``vlcsim-video``, e.g. ``experiments/video_office.toml``); one
with a ``[generator]`` table writes a population dataset (:mod:`vlcsim.population`, format
``vlcsim-population``, e.g. ``experiments/population_default.toml``).

``vlcsim dataset --validate DIR`` checks a dataset's (or video's) integrity (missing, corrupted or
truncated files, malformed manifest or labels) and exits with status 1 when it finds a problem.
With ``--json`` stdout is one JSON document and the human lines go to stderr.
"""

from __future__ import annotations

import functools
import sys

from vlcsim.commands import add_command


def register(sub) -> None:
    p = add_command(
        sub, "dataset", summary="write or validate a labelled synthetic dataset",
        description="Render a labelled synthetic dataset described by a TOML config: images with "
        "LED ids, centroids and camera poses (a [dataset] table), a rendered video of a moving "
        "phone (a [video] table) or a benchmark population of generated rooms (a [generator] "
        "table). An interrupted run is completed by running it again. With --validate, check a "
        "dataset's files instead (exit status 1 on a problem).",
        examples=["vlcsim dataset office.toml --out datasets/office",
                  "vlcsim dataset --validate datasets/office"])
    p.add_argument("config", nargs="?", help="dataset config (TOML), e.g. "
                   "experiments/dataset_office.toml")
    p.add_argument("--out", help="dataset folder (default: datasets/<config name>)")
    p.add_argument("--validate", metavar="DIR", help="validate the dataset in DIR and exit")
    p.add_argument("--overwrite", action="store_true", help="replace the vlcsim output in --out "
                   "(only the files its run recorded are removed)")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: "
                   "one per core; 0 runs in this process)")
    p.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786): images on the "
                   "cluster (shared storage for --out)")
    p.add_argument("--local-cluster", type=int, metavar="N", help="with a [generator] config: "
                   "render the rooms on a Dask LocalCluster of N worker processes")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true",
                   help="print a JSON summary as the only stdout (the rest goes to stderr)")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from vlcsim.dataset import load_dataset_config, write_dataset
    from vlcsim.errors import ParameterError
    from vlcsim.io import print_json

    say = functools.partial(print, file=sys.stderr if args.json else sys.stdout)
    if args.validate:
        return report_validation(args.validate, _validator(Path(args.validate)), kind="dataset",
                                 say=say, as_json=args.json)
    if not args.config:
        raise ParameterError("config", None, "a dataset config (TOML) or --validate DIR")
    from vlcsim.sweep.config import read_config

    raw = read_config(args.config)
    if "video" in raw and "dataset" not in raw:
        return _video(args, raw, say)
    if "generator" in raw:
        return _population(args, raw, say)
    config = load_dataset_config(args.config)
    out = Path(args.out) if args.out else Path("datasets") / config.name
    if args.workers is not None and not 0 <= args.workers <= 1024:
        raise ParameterError("--workers", args.workers, "an integer in [0, 1024]")
    manifest = write_dataset(config, out, progress=not args.no_progress, workers=args.workers,
                             scheduler=args.scheduler, overwrite=args.overwrite)
    counts = {k: len(v) for k, v in manifest["splits"].items()}
    say(f"{out}: {len(manifest['images'])} images, splits " +
          ", ".join(f"{k} {n}" for k, n in counts.items()))
    if args.json:
        print_json({"dataset": str(out), "images": len(manifest["images"]), "splits": counts})
    return 0


def _population(args, raw: dict, say) -> int:
    """``vlcsim dataset`` on a ``[generator]`` config: a population dataset (rooms × images)."""
    from pathlib import Path

    from vlcsim.errors import ParameterError
    from vlcsim.io import print_json
    from vlcsim.population.config import population_config_from_dict
    from vlcsim.population.dataset import write_population

    if args.workers is not None:
        raise ParameterError("--workers", args.workers, "no value with a [generator] config (use "
                             "--local-cluster N or --scheduler)")
    if args.local_cluster is not None and not 1 <= args.local_cluster <= 256:
        raise ParameterError("--local-cluster", args.local_cluster, "an integer in [1, 256]")
    config = population_config_from_dict(raw)
    out = Path(args.out) if args.out else Path("datasets") / config.name
    manifest = write_population(config, out, progress=not args.no_progress and not args.json,
                                scheduler=args.scheduler, local_cluster=args.local_cluster or 0,
                                overwrite=args.overwrite)
    cost = manifest["cost"]
    counts = {k: len(v) for k, v in manifest["splits"].items()}
    say(f"{out}: {len(manifest['images'])} images of {len(manifest['rooms'])} rooms in "
        f"{cost['seconds']:.1f} s ({cost['images_per_s']:.2f} images/s; a room costs "
        f"{cost['room_seconds_over_basis']:.2f}× its basis renders), splits "
        + ", ".join(f"{k} {n}" for k, n in counts.items()) + f"; card: {out / 'card.md'}")
    if args.json:
        print_json({"dataset": str(out), "format": manifest["format"],
                    "images": len(manifest["images"]), "rooms": len(manifest["rooms"]),
                    "splits": counts, "images_per_s": cost["images_per_s"],
                    "seconds": cost["seconds"]})
    return 0


def _validator(folder):
    """The validator of the folder's manifest format: a video's, a population's or a dataset's."""
    import json

    from vlcsim import dataset, video

    try:
        fmt = json.loads((folder / "manifest.json").read_text()).get("format")
    except (OSError, ValueError, AttributeError):
        fmt = None
    from vlcsim.population import dataset as population

    return {video.FORMAT: video.validate, population.FORMAT: population.validate}.get(
        fmt, dataset.validate)


def _video(args, raw: dict, say) -> int:
    """``vlcsim dataset`` on a ``[video]`` config: the rendered sequence as a dataset."""
    from pathlib import Path

    from vlcsim.errors import ParameterError
    from vlcsim.io import print_json
    from vlcsim.video import VideoConfig, write_video

    if args.scheduler is not None or args.workers is not None:
        raise ParameterError("--workers" if args.workers is not None else "--scheduler",
                             args.workers if args.workers is not None else args.scheduler,
                             "no value with a [video] config (a sequence renders in order)")
    if not isinstance(raw["video"], dict):
        raise ParameterError("video", raw["video"], "a [video] table")
    config = VideoConfig.from_dict(raw["video"])
    out = Path(args.out) if args.out else Path("datasets") / Path(args.config).stem
    manifest = write_video(config, out, progress=not args.no_progress and not args.json,
                           overwrite=args.overwrite)
    say(f"{out}: a {manifest['frames']}-frame video (vlcsim-video v{manifest['version']})")
    if args.json:
        print_json({"dataset": str(out), "format": manifest["format"],
                    "frames": manifest["frames"]})
    return 0


def report_validation(folder: str, validate, *, kind: str, say, as_json: bool) -> int:
    """``--validate FOLDER`` of ``kind`` ("dataset", "video"): each problem ``validate`` finds
    on a line, a verdict, the JSON summary with ``as_json``; exit status 1 on a problem."""
    from pathlib import Path

    from vlcsim.errors import ParameterError
    from vlcsim.io import print_json

    if not Path(folder).is_dir():
        raise ParameterError("--validate", folder, f"an existing {kind} folder")
    problems = validate(folder)
    for p in problems:
        say(p)
    say(f"{folder}: " + ("OK" if not problems else f"{len(problems)} problem(s)"))
    if as_json:
        print_json({kind: folder, "ok": not problems, "problems": problems})
    return 1 if problems else 0
