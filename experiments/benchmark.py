"""The benchmark: build the default population (experiments/population_default.toml) and score both
baseline detectors on it (vlcsim's and the Luxapose paper's), with the per-stratum table and the
cost, locally and, with --local-cluster N, on a Dask LocalCluster too.

    python experiments/benchmark.py [--quick] [--out DIR] [--local-cluster N] [--compare-kernels]
        [--json]

--quick draws 8 rooms x 2 views x 3 images (still >= 5 rooms and >= 2 cameras) in a few minutes;
the default is 60 rooms x 3 views x 6 images = 1080 images with 3 cameras. Cost: images/s from the
first scene draw to the last label, each room's cost over its basis renders alone, and the Dr.Jit
kernel-cache misses of rooms whose structure (shapes and emitters by kind) came before.
With --json the last line is one JSON object: dataset, images, rooms, cameras, images_per_s,
baselines (detector -> the `vlcsim score` JSON), cost (and cost_dask with --local-cluster; kernels
with --compare-kernels: the cost without and with the one-pass basis and the Dr.Jit sensor).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent
DETECTORS = ("vlcsim", "luxapose")
QUICK = {"rooms": 8, "views_per_room": 2, "images_per_view": 3}


def config_for(quick: bool):
    from vlcsim.population.config import load_population_config, population_config_from_dict

    config = load_population_config(ROOT / "population_default.toml")
    if not quick:
        return config
    raw = json.loads(json.dumps(config.raw))
    raw["generator"] |= QUICK | {"name": "population_quick"}
    return population_config_from_dict(raw)


def cost_summary(manifest: dict) -> dict:
    """images/s, the room cost over its basis renders (median, range), kernel-cache misses of the
    rooms whose structure was seen before in the same worker, and of later views of a room."""
    cost = manifest["cost"]
    rooms = cost["rooms"]
    ratios = [r["seconds"] / r["basis_seconds"] for r in rooms if r["basis_seconds"] > 0]
    seen, repeat = set(), []
    for r in rooms:                      # in manifest (room) order: serial runs build them so
        if r["structure"] in seen:
            repeat.append(r["kernel_cache_misses"])
        seen.add(r["structure"])
    later_views = [m for r in rooms for m in r["view_kernel_cache_misses"][1:]]
    return {"images": len(manifest["images"]), "seconds": cost["seconds"],
            "images_per_s": cost["images_per_s"], "executor": cost["executor"],
            "room_over_basis_median": float(np.median(ratios)) if ratios else None,
            "room_over_basis_range": [float(min(ratios)), float(max(ratios))] if ratios else None,
            "rooms_with_a_repeated_structure": len(repeat),
            "kernel_cache_misses_repeated_structure": int(sum(repeat)),
            "kernel_cache_misses_later_views": int(sum(later_views)),
            "kernel_cache_misses_first_room": rooms[0]["kernel_cache_misses"] if rooms else None}


def _rate(m: dict | None) -> str:
    if m is None or m["value"] is None:
        return "-"
    return f"{m['value']:.2f} [{m['low']:.2f}, {m['high']:.2f}]"


def _median(m: dict) -> str:
    return "-" if m["median"] is None else f"{m['median']:.2f}"


def print_table(scores: dict, cost: dict, out) -> None:
    first = scores[DETECTORS[0]]
    print(f"{first['images']} images, {first['tags']} visible tags", file=out)
    print(f"{'':28}" + "".join(f"{d:>26}" for d in DETECTORS), file=out)
    for key in ("recall", "precision", "false_ids_per_frame", "id_accuracy"):
        print(f"{key:28}" + "".join(f"{_rate(scores[d][key]):>26}" for d in DETECTORS), file=out)
    print(f"{'centroid error px (median)':28}"
          + "".join(f"{_median(scores[d]['centroid_error_px']):>26}" for d in DETECTORS), file=out)
    print("\nper stratum: tags (images), then per detector recall [95%] | false ids per frame",
          file=out)
    for name, bins in first["strata"].items():
        print(name, file=out)
        for k, b in enumerate(bins):
            if not b["n"] and not b["images"]:
                continue
            cells = "".join(f"{_rate(scores[d]['strata'][name][k]['recall']):>24} | "
                            f"{_rate(scores[d]['strata'][name][k]['false_ids_per_frame']):<20}"
                            for d in DETECTORS)
            print(f"  {b['bin']:>14} {b['n']:5d} ({b['images']:4d}) {cells}", file=out)
    lo, hi = cost["room_over_basis_range"] or (float("nan"), float("nan"))
    print(f"\ncost: {cost['images']} images in {cost['seconds']:.1f} s = {cost['images_per_s']:.2f} "
          f"images/s ({cost['executor']}); a room costs {cost['room_over_basis_median']:.2f}x its "
          f"basis renders ({lo:.2f}-{hi:.2f}); kernel-cache misses: first room "
          f"{cost['kernel_cache_misses_first_room']}, the {cost['rooms_with_a_repeated_structure']} "
          f"rooms of a repeated structure {cost['kernel_cache_misses_repeated_structure']}, later "
          f"views of a room {cost['kernel_cache_misses_later_views']}", file=out)


def compare_kernels(config, parent: Path, table) -> dict:
    """images/s of the same population without the kernels (``basis_method = "separate"``,
    ``sensor_engine = "numpy"``) and with them (``"one-pass"``, ``"drjit"``), one after the
    other in this process (the second reuses no basis: every view renders again)."""
    from vlcsim.population.config import population_config_from_dict
    from vlcsim.population.dataset import write_population

    runs = {}
    for name, method, engine in (("without", "separate", "numpy"),
                                 ("with", "one-pass", "drjit")):
        raw = json.loads(json.dumps(config.raw))
        raw["generator"] |= {"basis_method": method, "sensor_engine": engine,
                             "name": f"{config.name}_{name}_kernels"}
        cfg = population_config_from_dict(raw)
        manifest = write_population(cfg, parent / cfg.name, progress=True)
        runs[name] = cost_summary(manifest)
    ratio = runs["with"]["images_per_s"] / runs["without"]["images_per_s"]
    print(f"kernels: {runs['without']['images_per_s']:.2f} images/s without (K + 1 renders, "
          f"numpy sensor), {runs['with']['images_per_s']:.2f} with (one-pass basis, Dr.Jit "
          f"sensor): {ratio:.2f}×", file=table)
    return {"without": runs["without"], "with": runs["with"], "images_per_s_ratio": ratio}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help=f"{QUICK['rooms']} rooms (minutes)")
    parser.add_argument("--out", type=Path, help="dataset folder (default: a new temporary one)")
    parser.add_argument("--local-cluster", type=int, default=0, metavar="N",
                        help="also build it on a Dask LocalCluster of N workers (into OUT_dask)")
    parser.add_argument("--compare-kernels", action="store_true",
                        help="also build it without the kernels (K + 1 basis renders, numpy "
                             "sensor) and with them (one-pass basis, Dr.Jit sensor): images/s")
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args(argv)
    from vlcsim.population.dataset import write_population
    from vlcsim.score import predict_dataset, score

    config = config_for(args.quick)
    out = args.out or Path(tempfile.mkdtemp(prefix="vlcsim-benchmark-")) / config.name
    start = time.perf_counter()
    manifest = write_population(config, out, progress=True)   # tqdm: stderr
    cost = cost_summary(manifest)
    scores = {}
    for d in DETECTORS:
        t = time.perf_counter()
        scores[d] = score(out, predict_dataset(out, detector=d))
        scores[d]["seconds"] = time.perf_counter() - t
    total = time.perf_counter() - start
    table = sys.stderr if args.json else sys.stdout
    print_table(scores, cost, table)
    cameras = sorted({json.loads((out / e["labels"]).read_text())["camera_name"]
                      for e in manifest["images"]})
    result = {"dataset": str(out), "images": len(manifest["images"]), "rooms": len(manifest["rooms"]),
              "cameras": cameras, "images_per_s": cost["images_per_s"], "cost": cost,
              "baselines": scores, "seconds": total}
    if args.local_cluster:
        dask_out = out.parent / (out.name + "_dask")
        dask_manifest = write_population(config, dask_out, progress=True,
                                         local_cluster=args.local_cluster)
        result["cost_dask"] = cost_summary(dask_manifest)
        same = [a["labels_sha256"] == b["labels_sha256"]
                for a, b in zip(manifest["images"], dask_manifest["images"], strict=True)]
        result["cost_dask"]["labels_identical"] = all(same)
        print(f"Dask LocalCluster({args.local_cluster}): {result['cost_dask']['images_per_s']:.2f} "
              f"images/s against {cost['images_per_s']:.2f} serial; labels identical: {all(same)}",
              file=table)
    if args.compare_kernels:
        result["kernels"] = compare_kernels(config, out.parent, table)
    print(f"cameras: {', '.join(cameras)}; rooms {result['rooms']}; total {total:.0f} s", file=table)
    if args.json:
        print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
