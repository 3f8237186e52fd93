"""Parameter sweeps: a TOML config → one labelled ``xarray.Dataset`` in Zarr (docs/sweep.md).

Points that share a scene, camera pose, spp and render seed form a *render group*: its basis
images are rendered once (in this process for local runs, on a worker on Dask) and every point
of the group is composed on the host (:mod:`vlcsim.sweep.pipeline`), then passed through the
sensor, the detector and the metrics (:mod:`vlcsim.sweep.metrics`). Results go to a Zarr store,
one point per chunk, as points finish (:mod:`vlcsim.sweep.store`); ``resume=True`` computes only
the missing points. Executors (:mod:`vlcsim.sweep.executors`): local processes (default) or a
Dask cluster, same code path. Planning is per group (the product of the render-level axes), and
at most a few tasks per worker are in flight, so memory does not grow with the point count.

>>> from vlcsim.sweep import load_config, run_sweep
>>> ds = run_sweep(load_config("experiments/example_sweep.toml"), "renders/example.zarr")
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np

from vlcsim.sweep.config import SweepConfig, config_from_dict, load_config
from vlcsim.sweep.executors import make_executor, resolve_shared
from vlcsim.sweep.metrics import METRICS, Metric
from vlcsim.sweep.parameters import PARAMETERS
from vlcsim.sweep.pipeline import (
    evaluate_point,
    group_key,
    noise_seed,
    prepare_group,
    render_params,
)
from vlcsim.sweep.store import done_mask, open_store, write_points

__all__ = ["METRICS", "PARAMETERS", "Metric", "SweepConfig", "compute_point", "config_from_dict",
           "load_config", "plan", "run_sweep"]

MAX_POINTS_PER_TASK = 32
#: Point tasks in flight per worker (the rest are made as tasks finish).
TASKS_PER_WORKER = 8


def plan(config: SweepConfig, indices) -> dict:
    """``{group key: (render params, [point index, …])}`` for the given point indices."""
    groups: dict = {}
    for index in indices:
        params = render_params(config, config.point(index))
        key = group_key(params)
        groups.setdefault(key, (params, []))[1].append(tuple(int(i) for i in index))
    return groups


def render_groups(config: SweepConfig, todo: np.ndarray) -> Iterator[tuple]:
    """``(render params, point indices (n, ndim) array)`` of each render group with points to do.

    The groups are the combinations of the render-level axes' values (O(groups) work); a
    group's points are the ``True`` entries of ``todo`` with those axes fixed.
    """
    names = list(config.axes)
    positions = [names.index(k) for k in config.render_axes]
    for combo in itertools.product(*(range(len(config.axes[k])) for k in config.render_axes)):
        where = [slice(None)] * len(names)
        for pos, i in zip(positions, combo, strict=True):
            where[pos] = i
        sub = np.argwhere(todo[tuple(where)])
        if not len(sub):
            continue
        free = [p for p in range(len(names)) if p not in positions]
        index = np.zeros((len(sub), len(names)), dtype=np.int64)
        index[:, free] = sub
        index[:, positions] = combo
        yield render_params(config, config.point(tuple(int(i) for i in index[0]))), index


def run_points(config: SweepConfig, shared_setup, points: list) -> list:
    """Worker task: ``[(index, metrics, noise_seed), …]`` for ``[(index, point), …]`` of one
    render group."""
    setup = resolve_shared(shared_setup)
    return [(tuple(index), evaluate_point(config, setup, point), noise_seed(config, point))
            for index, point in points]


def compute_point(config: SweepConfig, index: tuple) -> dict:
    """One point computed on its own, in this process (basis rendered for it): its metrics."""
    point = config.point(tuple(index))
    setup = prepare_group(config, render_params(config, point))
    return evaluate_point(config, setup, point)


def task_chunks(indices: Iterable, total: int, workers: int) -> Iterator[list]:
    """Split a group's ``total`` points into tasks of decreasing size (guided scheduling): each
    task is a quarter of the remaining points per worker, at most :data:`MAX_POINTS_PER_TASK`,
    so large tasks amortise the per-task costs (pickling, one Zarr write per task) and small
    ones at the end keep every worker busy until the last point."""
    it, left = iter(indices), total
    while left > 0:
        size = max(1, min(MAX_POINTS_PER_TASK, math.ceil(left / (4 * workers))))
        chunk = list(itertools.islice(it, size))
        if not chunk:
            return
        left -= len(chunk)
        yield chunk


def run_sweep(config: SweepConfig | str | Path, out, *, scheduler=None, workers: int | None = None,
              resume: bool = False, overwrite: bool = False, progress: bool = True,
              on_point: Callable | None = None):
    """Run (or resume) a sweep into the Zarr store ``out``; returns the opened Dataset (lazily
    loaded, not Dask-backed).

    Parameters
    ----------
    config : SweepConfig or path to a TOML file
    out : path
        Zarr store to create (or to complete with ``resume=True``).
    scheduler : str or distributed.Client, optional
        Dask scheduler address (``tcp://host:8786``) or client; default: local processes.
    workers : int, optional
        Local worker processes (default: one per core; 0 runs in this process).
    resume, overwrite : bool
        Complete an existing store made by the same config (points whose data are missing are
        computed again) / replace an existing vlcsim store.
    progress : bool
        Show a progress bar on stderr (points done/total and rate).
    on_point : callable, optional
        ``on_point(index, metrics)`` after each point is stored (raising stops the sweep; the
        store keeps every point stored so far).
    """
    import xarray as xr
    from tqdm import tqdm

    if not isinstance(config, SweepConfig):
        config = load_config(config)
    # The executor first: local workers start (and import the point pipeline) while the store
    # is created and the basis images are rendered.
    executor = make_executor(scheduler=scheduler, workers=workers)
    lock = None
    try:
        existed = Path(out).exists()
        group, lock = open_store(out, config, resume=resume, overwrite=overwrite)
        done = done_mask(group, config.shape, config.metrics) if existed and resume \
            else np.zeros(config.shape, dtype=bool)
        stored = int(done.sum())
        with tqdm(total=config.size, initial=stored, unit="point", desc=config.name,
                  disable=not progress, smoothing=0.1) as bar:
            if stored < config.size:
                _execute(executor, config, ~done, group, bar, on_point)
    finally:
        executor.close()
        if lock is not None:
            lock.release()
    # Lazily loaded without Dask: with one value per chunk a Dask graph has a task per point
    # and variable (loading 400 points took 2.2 s through Dask, 0.65 s without).
    return xr.open_zarr(str(out), chunks=None)


def _execute(executor, config, todo, group, bar, on_point) -> None:
    groups = render_groups(config, todo)
    task_config = dataclasses.replace(config, axes={})  # points travel as dicts
    renders, feeds, pending = {}, deque(), set()
    limit = TASKS_PER_WORKER * executor.workers

    def start_renders():
        # In this process one group at a time (the workers compute the previous group's points
        # meanwhile); on a cluster every group at once.
        for params, index in groups:
            future = executor.render(prepare_group, config, params)
            renders[future] = index
            pending.add(future)
            if executor.renders_here:
                return

    def feed():
        while feeds and len(pending) - len(renders) < limit:
            handle, chunks = feeds[0]
            chunk = next(chunks, None)
            if chunk is None:
                feeds.popleft()
                continue
            points = [(i, config.point(i)) for i in chunk]
            pending.add(executor.submit(run_points, task_config, handle, points))

    start_renders()
    while pending:
        for future in executor.wait_first(pending):
            pending.discard(future)
            if future in renders:
                index = renders.pop(future)
                rows = (tuple(int(i) for i in r) for r in index)
                feeds.append((executor.share(future),
                              task_chunks(rows, len(index), executor.workers)))
                feed()
                start_renders()
                continue
            results = future.result()
            write_points(group, results, config.metrics)
            bar.update(len(results))
            if on_point is not None:
                for index, metrics, _ in results:
                    on_point(index, metrics)
            feed()
