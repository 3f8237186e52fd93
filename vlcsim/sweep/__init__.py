"""Parameter sweeps: a TOML config → one labelled ``xarray.Dataset`` in Zarr (docs/sweep.md).

Points that share a scene, camera pose, spp and render seed form a *render group*: its basis
images are rendered once (in this process for local runs, on a worker on Dask) and every point
of the group is composed on the host (:mod:`vlcsim.sweep.pipeline`), then passed through the
sensor, the detector and the metrics (:mod:`vlcsim.sweep.metrics`). Results go to a Zarr store
chunked along the swept axes, journalled as points finish (:mod:`vlcsim.sweep.store`);
``resume=True`` computes only the missing points. Executors (:mod:`vlcsim.sweep.executors`):
local processes (default; the renders there too when there are many groups) or a Dask cluster,
same code path. Planning is per group (the product of the render-level axes), and
at most a few tasks per worker are in flight, so memory does not grow with the point count.

>>> from vlcsim.sweep import load_config, run_sweep
>>> ds = run_sweep(load_config("vlcsim/data/example_sweep.toml"), "renders/example.zarr")
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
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
from vlcsim.sweep.store import PointWriter, open_store

__all__ = ["METRICS", "PARAMETERS", "Metric", "SweepConfig", "compute_point", "config_from_dict",
           "load_config", "plan", "run_groups", "run_sweep"]

MAX_POINTS_PER_TASK = 32
#: Point tasks in flight per worker (the rest are made as tasks finish).
TASKS_PER_WORKER = 8
#: Render groups rendered ahead of the points at least (an executor may allow more: one per
#: render process).
RENDERS_AHEAD = 2
#: Render groups per local worker from which the groups render in the workers by default.
RENDER_WORKERS_GROUPS = 4


def auto_render_workers(groups: int, workers: int | None) -> bool:
    """Whether local renders go to the worker processes by default: several workers, at least
    :data:`RENDER_WORKERS_GROUPS` groups per worker, and a CPU (LLVM) variant — on a GPU one
    process renders (the device is shared, and each process would hold its own context)."""
    from vlcsim.variant import choose_variant

    count = workers if workers is not None else os.cpu_count() or 1
    return count > 1 and groups >= RENDER_WORKERS_GROUPS * count \
        and not choose_variant().startswith("cuda")


def plan(config: SweepConfig, indices) -> dict:
    """``{group key: (render params, [point index, …])}`` for the given point indices."""
    groups: dict = {}
    for index in indices:
        params = render_params(config, config.point(index))
        key = group_key(params)
        groups.setdefault(key, (params, []))[1].append(tuple(int(i) for i in index))
    return groups


def render_groups(config: SweepConfig, todo: np.ndarray) -> Iterator[tuple]:
    """``(render params, count, point indices)`` of each render group with points to do.

    The groups are the combinations of the render-level axes' values (O(groups) work); a
    group's points are the ``True`` entries of ``todo`` with those axes fixed, yielded lazily in
    C order (an iterator of index tuples), so no array of every point's index is ever made.
    """
    names = list(config.axes)
    positions = [names.index(k) for k in config.render_axes]
    free = [p for p in range(len(names)) if p not in positions]
    for combo in itertools.product(*(range(len(config.axes[k])) for k in config.render_axes)):
        where = [slice(None)] * len(names)
        for pos, i in zip(positions, combo, strict=True):
            where[pos] = i
        sub = todo[tuple(where)]
        count = int(sub.sum())
        if not count:
            continue
        first = [0] * len(names)
        for pos, i in zip(positions, combo, strict=True):
            first[pos] = i
        yield (render_params(config, config.point(tuple(first))), count,
               _group_indices(sub, combo, positions, free, len(names)))


def _group_indices(sub: np.ndarray, combo, positions, free, ndim: int,
                   block: int = 2**16) -> Iterator[tuple]:
    flat = sub.reshape(-1)
    for start in range(0, flat.size, block):
        hits = np.flatnonzero(flat[start:start + block]) + start
        index = np.zeros((len(hits), ndim), dtype=np.int64)
        if free:
            index[:, free] = np.stack(np.unravel_index(hits, sub.shape), axis=-1)
        index[:, positions] = combo
        yield from (tuple(int(i) for i in row) for row in index)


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


def task_chunks(indices: Iterable, total: int, workers: int, *, ramp: bool = False
                ) -> Iterator[list]:
    """Split a group's ``total`` points into tasks of decreasing size (guided scheduling): each
    task is a quarter of the remaining points per worker, at most :data:`MAX_POINTS_PER_TASK`,
    so large tasks amortise the per-task costs (pickling, one Zarr write per task) and small
    ones at the end keep every worker busy until the last point.

    With ``ramp`` (the sweep's first group) the sizes start at 1 and double up to the guided
    size (1, 2, 4, …, 32): the first points come back as soon as they are computed instead of
    with 31 others, at the cost of a few more tasks.
    """
    it, left, cap = iter(indices), total, 1 if ramp else MAX_POINTS_PER_TASK
    while left > 0:
        size = max(1, min(cap, MAX_POINTS_PER_TASK, math.ceil(left / (4 * workers))))
        chunk = list(itertools.islice(it, size))
        if not chunk:
            return
        left -= len(chunk)
        cap *= 2
        yield chunk


def run_sweep(config: SweepConfig | str | Path, out, *, scheduler=None, workers: int | None = None,
              render_workers: bool | None = None, resume: bool = False, overwrite: bool = False,
              progress: bool = True, on_point: Callable | None = None):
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
    render_workers : bool, optional
        Local runs: render the groups in the worker processes (each with ``cores / workers``
        Dr.Jit threads) instead of in this process. Default: when there are at least
        :data:`RENDER_WORKERS_GROUPS` groups per worker (docs/sweep.md: when it pays).
    resume, overwrite : bool
        Complete an existing store made by the same config (points whose data are missing are
        computed again) / replace an existing vlcsim store.
    progress : bool
        Show a progress bar on stderr (points done/total and rate).
    on_point : callable, optional
        ``on_point(index, metrics)`` after each point is stored (raising stops the sweep; the
        store keeps every point stored so far).
    """
    from tqdm import tqdm

    if not isinstance(config, SweepConfig):
        config = load_config(config)
    # The executor first: local workers start (and import the point pipeline) while the store
    # is created and the basis images are rendered.
    if render_workers is None:
        render_workers = auto_render_workers(config.group_count, workers)
    executor = make_executor(scheduler=scheduler, workers=workers, render_workers=render_workers)
    lock = writer = None
    try:
        existed = Path(out).exists()
        group, lock = open_store(out, config, resume=resume, overwrite=overwrite)
        writer = PointWriter(group, config, resume=existed and resume)
        stored = int(writer.done.sum())
        with tqdm(total=config.size, initial=stored, unit="point", desc=config.name,
                  disable=not progress, smoothing=0.1) as bar:
            if stored < config.size:
                _execute(executor, config, ~writer.done, writer, bar, on_point)
    finally:
        executor.close()
        if writer is not None:
            writer.close()
        if lock is not None:
            lock.release()
    import xarray as xr  # only now: its import (pandas, Dask) would delay the first point

    return xr.open_zarr(str(out), chunks=None)


@dataclasses.dataclass
class _Group:
    """A rendered group being fed: its shared basis handle, its tasks to make, tasks running."""

    handle: object
    tasks: Iterator
    running: int = 0
    exhausted: bool = False


def _execute(executor, config, todo, writer, bar, on_point) -> None:
    task_config = dataclasses.replace(config, axes={})  # points travel as dicts

    def make_task(handle, chunk):
        return run_points, (task_config, handle, [(i, config.point(i)) for i in chunk])

    def finished(results):
        writer.add(results)
        bar.update(len(results))
        if on_point is not None:
            for index, metrics, _ in results:
                on_point(index, metrics)

    run_groups(executor, config, render_groups(config, todo), make_task, finished)


def run_groups(executor, config, groups: Iterator, make_task: Callable, finished: Callable) -> None:
    """Render each group's basis (``prepare_group``) and run its items in tasks on ``executor``.

    ``groups`` yields ``(render params, item count, items)``; ``make_task(handle, chunk)`` gives
    ``(fn, args)`` of a task over a chunk of items (guided sizes, :func:`task_chunks`);
    ``finished(result)`` is called here, in completion order. At most
    :data:`TASKS_PER_WORKER` tasks per worker are in flight and at most ``max(RENDERS_AHEAD,
    render slots)`` groups are rendered ahead of their tasks; a group's basis is released when
    its last task ends, so memory and temporary files stay bounded whatever the group count.
    Used by sweeps and by :func:`vlcsim.dataset.write_dataset`.
    """
    renders, feeds, pending = {}, deque(), {}
    started = False  # the first group's tasks ramp up from one point (task_chunks)
    limit = TASKS_PER_WORKER * executor.workers
    ahead = max(RENDERS_AHEAD, executor.render_slots)

    def start_renders():
        while len(renders) + len(feeds) < ahead:
            nxt = next(groups, None)
            if nxt is None:
                return
            params, count, items = nxt
            renders[executor.render(prepare_group, config, params)] = (count, items)
            if executor.renders_here:
                return  # one at a time here: the workers compute the previous group meanwhile

    def feed():
        while feeds and len(pending) < limit:
            group = feeds[0]
            chunk = next(group.tasks, None)
            if chunk is None:
                group.exhausted = True
                feeds.popleft()
                release(group)
                continue
            fn, args = make_task(group.handle, chunk)
            group.running += 1
            pending[executor.submit(fn, *args)] = group

    def release(group):
        if group.exhausted and not group.running:
            executor.release(group.handle)

    start_renders()
    while renders or pending:
        for future in executor.wait_first(set(renders) | set(pending)):
            if future in renders:
                count, items = renders.pop(future)
                feeds.append(_Group(executor.share(future),
                                    task_chunks(items, count, executor.workers,
                                                ramp=not started)))
                started = True
            else:
                group = pending.pop(future)
                result = future.result()
                group.running -= 1
                release(group)
                finished(result)
            feed()
            start_renders()
