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

import argparse
import json
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve()


def sweep_raw(points: int, chunk_points: int | None = None) -> dict:
    """The benchmark sweep with ``points`` points (a multiple of 20)."""
    sweep = {"name": f"scale{points}", "scene": "wall_plain", "camera": "generic640",
             "width": 32, "height": 24, "led": "tag", "seed": 1,
             "metrics": ["detected", "snr_db", "contrast"]}
    if chunk_points:
        sweep["chunk_points"] = chunk_points
    return {"sweep": sweep,
            "fixed": {"spp": 1, "iso": 100, "frequency_hz": 200.0},
            "axes": {"camera_dx_m": [0.0, 0.05],
                     "exposure_s": {"start": 1e-4, "stop": 1e-3, "num": 10},
                     "seed": {"start": 0, "stop": points // 20, "step": 1}},
            "detect": {"roi": "frame"}}


def child(args) -> None:
    """Run one sweep (or dataset) here and print its timings and peak RSS as JSON."""
    start = time.perf_counter()
    first = []
    if args.child == "dataset":
        from vlcsim.dataset import dataset_config_from_dict, write_dataset

        cfg = dataset_config_from_dict({
            "dataset": {"name": "scale", "scene": "wall_plain", "camera": "generic640",
                        "width": 80, "height": 60, "spp": 1, "seed": 1,
                        "poses": max(1, args.points // 100), "images_per_pose": 100,
                        "splits": {"train": 0.8, "test": 0.2}},
            "randomize": {"exposure_s": [1e-4, 1e-3], "iso": [100, 400]}})
        write_dataset(cfg, args.out, workers=args.workers)
    else:
        from vlcsim.sweep import config_from_dict, run_sweep

        cfg = config_from_dict(sweep_raw(args.points, args.chunk_points))
        scheduler = None
        if args.child == "cluster":
            import distributed

            cluster = distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                               dashboard_address=None)
            scheduler = cluster.scheduler_address
        run_sweep(cfg, args.out, scheduler=scheduler, workers=args.workers, resume=args.resume,
                  progress=False, on_point=lambda i, m: first or first.append(time.perf_counter()))
        if scheduler is not None:
            cluster.close()
    end = time.perf_counter()
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(json.dumps({"wall_s": end - start, "steady_s": end - first[0] if first else None,
                      "rss_mib": me / 1024, "worker_rss_mib": kids / 1024}))


def run_child(kind: str, points: int, out: Path, *extra) -> dict:
    cmd = [sys.executable, str(HERE), "--child", kind, "--points", str(points), "--out", str(out),
           *map(str, extra)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"bench_scale: {kind} {points} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def store_files(path: Path) -> tuple[int, int]:
    files = [p for p in path.rglob("*") if p.is_file()]
    return len(files), sum(p.stat().st_size for p in files)


def data_files(path: Path) -> dict:
    """``{relative path: bytes}`` of every chunk file (the data, not the provenance metadata)."""
    return {str(p.relative_to(path)): p.read_bytes() for p in sorted(path.rglob("*"))
            if p.is_file() and len(p.relative_to(path).parts) > 1
            and p.relative_to(path).parts[1] == "c"}


def stored_points(path: Path, metrics: int) -> int:
    """Points journalled or in written chunks (what a resume would keep)."""
    import zarr

    from vlcsim.sweep.store import JOURNAL, _journal_dtype

    try:
        done = int(np.asarray(zarr.open_group(str(path), mode="r")["done"][...]).sum())
        journal = path / JOURNAL
        if journal.is_dir():
            done += sum(p.stat().st_size for p in journal.iterdir()) // _journal_dtype(metrics).itemsize
        return done
    except (FileNotFoundError, KeyError, ValueError):
        return 0


def killed_and_resumed(points: int, reference: Path, tmp: Path, *extra) -> dict:
    """SIGKILL a sweep once half of its points are stored, resume it, compare with ``reference``."""
    out = tmp / f"killed{points}.zarr"
    cmd = [sys.executable, str(HERE), "--child", "sweep", "--points", str(points), "--out", str(out),
           *map(str, extra)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stored = 0
    while proc.poll() is None:
        time.sleep(0.2)
        stored = stored_points(out, 3)
        if stored >= points // 2:
            os.kill(proc.pid, signal.SIGKILL)
            break
    proc.wait()
    run_child("sweep", points, out, "--resume", *extra)
    a, b = data_files(out), data_files(reference)
    return {"killed_at": stored, "points": points, "identical": a == b and len(a) > 0,
            "chunk_files": len(a)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--full", action="store_true")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--child", choices=["sweep", "cluster", "dataset"], help=argparse.SUPPRESS)
    ap.add_argument("--points", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--resume", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--chunk-points", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        child(args)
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
        ds = run_child("dataset", images, tmp / "dataset")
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
