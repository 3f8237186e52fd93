"""Executors agree: serial, local processes and a real Dask LocalCluster give identical stores;
local workers never import Mitsuba; stale temporary folders of dead sweeps are removed."""

from __future__ import annotations

import tempfile
from pathlib import Path

import pytest

from vlcsim.sweep import plan, run_points, run_sweep
from vlcsim.sweep.executors import TEMP_PREFIX, LocalExecutor, clean_stale_temp
from vlcsim.sweep.pipeline import prepare_group


def test_local_processes_match_serial(serial, config, tmp_path, assert_same):
    local = run_sweep(config, tmp_path / "local.zarr", workers=2, progress=False).load()
    assert_same(local, serial)


def test_local_workers_never_import_mitsuba(serial, config):
    """Local runs render in this process; a worker computes points with numpy/OpenCV only."""
    executor = LocalExecutor(1)
    try:
        ((params, indices),) = plan(config, [(2, 0)]).values()
        handle = executor.share(executor.render(prepare_group, config, params))
        points = [(i, config.point(i)) for i in indices]
        [(index, metrics, _)] = executor.submit(run_points, config, handle, points).result()
        loaded = executor.submit(eval, "[m for m in ('mitsuba', 'drjit') "
                                       "if m in __import__('sys').modules]").result()
    finally:
        executor.close()
    assert index == (2, 0) and loaded == []
    assert metrics == {m: float(serial[m].values[index]) for m in config.metrics}


def test_dask_local_cluster_matches_local(serial, config, tmp_path, assert_same):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        ds = run_sweep(config, tmp_path / "dask.zarr", scheduler=cluster.scheduler_address,
                       progress=False).load()
    assert_same(ds, serial)


def test_stale_temporary_folders_are_removed():
    dead = Path(tempfile.gettempdir()) / f"{TEMP_PREFIX}999999999-test"
    dead.mkdir(exist_ok=True)
    (dead / "shared1.pickle.partial").write_bytes(b"x")
    clean_stale_temp()
    assert not dead.exists()
