"""Scale benchmark: sweeps of 10³ … 10⁶ points and a 10⁴-image dataset (80×60 images).

Each run is a fresh subprocess (its peak RSS, and its workers', from ``getrusage``): a 32×24
wall_plain sweep at 1 spp, two render groups (camera_dx_m), 10 exposures and N/20 noise seeds, so it
is point-bound. Measured per size: files and bytes of the store, points/s end to end and in steady
state (from the first stored point), peak RSS. Then: a run SIGKILLed at 50% and resumed, compared
chunk file by chunk file with the uninterrupted store; the same sweep on a
``distributed.LocalCluster`` with 2 workers, compared the same way; a dataset of tiny images.

    .venv/bin/python experiments/bench_scale.py [--quick] [--full] [--json]

``--quick``: 10³ and 10⁴ points, resume and cluster at 10³, 10³ images (a few minutes);
default: 10³, 10⁴, 10⁵ points, resume at 10⁵, cluster at 10⁴, 10⁴ images; ``--full`` adds
10⁶ points. The last line (``--json``) holds ``files_1e5``, ``rss_ratio_1e5_vs_1e3``,
``points_per_s_ratio_1e5_vs_1e3`` (steady state), ``resume_identical`` (null where not run).
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from vlcsim.sweep.scale import (  # noqa: E402
    child_parser,
    data_files,
    killed_and_resumed,
    report_child,
    run_child,
    store_files,
    sweep_child,
)

HERE = Path(__file__).resolve()
#: The dataset child runs this script (a dataset is a later stage than :mod:`vlcsim.sweep.scale`).
DATASET_CHILD = (sys.executable, str(HERE))


def dataset_child(args) -> None:
    """Write the benchmark dataset here and print its timings and peak RSS as JSON."""
    from vlcsim.dataset import dataset_config_from_dict, write_dataset

    start = time.perf_counter()
    cfg = dataset_config_from_dict({
        "dataset": {"name": "scale", "scene": "wall_plain", "camera": "generic640",
                    "width": 80, "height": 60, "spp": 1, "seed": 1,
                    "poses": max(1, args.points // 100), "images_per_pose": 100,
                    "splits": {"train": 0.8, "test": 0.2}},
        "randomize": {"exposure_s": [1e-4, 1e-3], "iso": [100, 400]}})
    write_dataset(cfg, args.out, workers=args.workers)
    report_child(start, [])


def main() -> None:
    ap = child_parser(__doc__, kinds=("sweep", "cluster", "dataset"))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    if args.child:
        (dataset_child if args.child == "dataset" else sweep_child)(args)
        return
    sizes = [10**3, 10**4] if args.quick else [10**3, 10**4, 10**5]
    if args.full:
        sizes.append(10**6)
    resume_size = 10**3 if args.quick else 10**5
    cluster_size = 10**3 if args.quick else 10**4
    images = 10**3 if args.quick else 10**4
    rows = {}
    tmp = Path(tempfile.mkdtemp(prefix="bench_scale-"))
    try:
        for n in sizes:
            out = tmp / f"s{n}.zarr"
            r = run_child("sweep", n, out)
            files, size = store_files(out)
            r.update(points=n, files=files, bytes=size, points_per_s=n / r["wall_s"],
                     steady_points_per_s=(n - 1) / r["steady_s"])
            rows[n] = r
            print(f"{n:>8} points: {files:5d} files {size / 1e6:8.2f} MB  {r['points_per_s']:7.1f} "
                  f"points/s end to end, {r['steady_points_per_s']:7.1f} steady  peak RSS "
                  f"{r['rss_mib']:.0f} MiB (workers {r['worker_rss_mib']:.0f} MiB)", file=sys.stderr)
        resume = killed_and_resumed(resume_size, tmp / f"s{resume_size}.zarr", tmp)
        print(f"resume after SIGKILL at {resume['killed_at']}/{resume_size}: identical chunk files "
              f"({resume['chunk_files']}): {resume['identical']}", file=sys.stderr)
        cl = run_child("cluster", cluster_size, tmp / "cluster.zarr")
        cl_same = data_files(tmp / "cluster.zarr") == data_files(tmp / f"s{cluster_size}.zarr")
        cl.update(points=cluster_size, points_per_s=cluster_size / cl["wall_s"], identical=cl_same)
        print(f"LocalCluster (2 workers) {cluster_size} points: {cl['points_per_s']:.1f} points/s "
              f"end to end, identical to local: {cl_same}", file=sys.stderr)
        ds = run_child("dataset", images, tmp / "dataset", command=DATASET_CHILD)
        files, size = store_files(tmp / "dataset")
        ds.update(images=images, files=files, bytes=size, images_per_s=images / ds["wall_s"])
        print(f"dataset {images} images: {files} files {size / 1e6:.1f} MB "
              f"{ds['images_per_s']:.1f} images/s peak RSS {ds['rss_mib']:.0f} MiB", file=sys.stderr)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    base, top = rows[10**3], rows.get(10**5)
    summary = {
        "sizes": [rows[n] for n in sizes], "resume": resume, "cluster": cl, "dataset": ds,
        "files_1e5": top["files"] if top else None,
        "rss_ratio_1e5_vs_1e3": top["rss_mib"] / base["rss_mib"] if top else None,
        "worker_rss_ratio_1e5_vs_1e3": top["worker_rss_mib"] / base["worker_rss_mib"] if top else None,
        "points_per_s_ratio_1e5_vs_1e3": top["steady_points_per_s"] / base["steady_points_per_s"]
        if top else None,
        "end_to_end_points_per_s_ratio_1e5_vs_1e3": top["points_per_s"] / base["points_per_s"]
        if top else None,
        "resume_identical": resume["identical"], "cluster_identical": cl["identical"],
        "load_average": os.getloadavg()[0],
    }
    print(json.dumps(summary) if args.json else json.dumps(
        {k: v for k, v in summary.items() if k not in ("sizes",)}))


if __name__ == "__main__":
    main()
