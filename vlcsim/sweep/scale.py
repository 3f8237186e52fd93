"""Scale checks of a sweep store (``experiments/bench_scale.py``'s sweep half).

A point-bound benchmark sweep (:func:`sweep_raw`: 32×24 wall_plain at 1 spp, two render groups,
10 exposures, N/20 noise seeds) run in a fresh subprocess (:func:`run_child`, its peak RSS and its
workers' from ``getrusage``), the store's files (:func:`store_files`, :func:`data_files`), and a
run SIGKILLed once half of its points are stored and resumed (:func:`killed_and_resumed`).

    python -m vlcsim.sweep.scale --child sweep|cluster --points N --out STORE [--resume] …
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

#: The command that runs one child (``--child sweep`` or ``cluster``): this module.
CHILD = (sys.executable, "-m", "vlcsim.sweep.scale")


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


def child_parser(description: str | None = None,
                 kinds=("sweep", "cluster")) -> argparse.ArgumentParser:
    """The options of a child run of one of ``kinds`` (hidden where a benchmark adds its own)."""
    ap = argparse.ArgumentParser(description=description,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--child", choices=list(kinds), help=argparse.SUPPRESS)
    ap.add_argument("--points", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    ap.add_argument("--resume", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--workers", type=int, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--chunk-points", type=int, default=None, help=argparse.SUPPRESS)
    return ap


def report_child(start: float, first: list) -> None:
    """Print a child's timings (``first``: the first stored point's time, if any) and peak RSS."""
    end = time.perf_counter()
    me = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    kids = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(json.dumps({"wall_s": end - start, "steady_s": end - first[0] if first else None,
                      "rss_mib": me / 1024, "worker_rss_mib": kids / 1024}))


def sweep_child(args) -> None:
    """Run the benchmark sweep here (``args.child``: ``sweep``, or ``cluster`` on a 2-worker
    ``distributed.LocalCluster``) and print its timings and peak RSS as JSON."""
    from vlcsim.sweep import config_from_dict, run_sweep

    start = time.perf_counter()
    first = []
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
    report_child(start, first)


def run_child(kind: str, points: int, out: Path, *extra, command=CHILD) -> dict:
    """Run one child (``command`` ``--child kind …``) in a fresh process; its JSON line."""
    cmd = [*command, "--child", kind, "--points", str(points), "--out", str(out),
           *map(str, extra)]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"bench_scale: {kind} {points} failed:\n{res.stderr[-3000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def store_files(path: Path) -> tuple[int, int]:
    """Number and total bytes of the files under ``path``."""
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
    cmd = [*CHILD, "--child", "sweep", "--points", str(points), "--out", str(out),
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


if __name__ == "__main__":
    sweep_child(child_parser().parse_args())
