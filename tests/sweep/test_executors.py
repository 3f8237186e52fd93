"""Executors agree: serial, local processes and a real Dask LocalCluster give identical stores;
local workers never import Mitsuba; stale temporary folders of dead sweeps are removed."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pytest

from vlcsim.sweep import plan, run_points, run_sweep
from vlcsim.sweep.executors import TEMP_PREFIX, LocalExecutor, clean_stale_temp
from vlcsim.sweep.pipeline import prepare_group


@pytest.mark.slow
def test_local_processes_match_serial(serial, config, tmp_path, assert_same):
    local = run_sweep(config, tmp_path / "local.zarr", workers=2, progress=False).load()
    assert_same(local, serial)


@pytest.mark.slow
def test_render_groups_in_worker_processes_match_serial(raw_config, tmp_path):
    """Three render groups (camera_dx_m axis) rendered in two worker processes, each Dr.Jit limited to
    cores/2 threads: the store equals the in-process run's, point for point."""
    from vlcsim.sweep import config_from_dict

    cfg = config_from_dict(raw_config(axes={"camera_dx_m": [0.0, 0.02, 0.04], "exposure_s": [1e-4]},
                                      fixed={"spp": 4, "iso": 100, "frequency_hz": 300.0}))
    a = run_sweep(cfg, tmp_path / "a.zarr", workers=0, progress=False).load()
    b = run_sweep(cfg, tmp_path / "b.zarr", workers=2, render_workers=True, progress=False).load()
    for name in (*cfg.metrics, "noise_seed"):
        assert np.array_equal(a[name].values, b[name].values, equal_nan=True), name
    assert not any(Path(tempfile.gettempdir()).glob(f"{TEMP_PREFIX}{os.getpid()}-*"))


def test_dask_cluster_without_mitsuba_is_refused(monkeypatch):
    """Render tasks need a worker that can import Mitsuba: none is a one-line error."""
    distributed = pytest.importorskip("distributed")
    from vlcsim.errors import ParameterError
    from vlcsim.sweep import executors

    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        monkeypatch.setattr(executors, "_has_mitsuba", lambda: False)
        with pytest.raises(ParameterError, match="Mitsuba installed"):
            executors.DaskExecutor(cluster.scheduler_address)


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
def test_workers_get_this_process_environment_and_vlcsim(monkeypatch):
    """Local workers (forks of the fork server where there is one) see this process's
    environment as it is when the pool starts, and import vlcsim from where this process does;
    workers that imported it from elsewhere are replaced by spawned ones."""
    import vlcsim

    monkeypatch.setenv("VLCSIM_TEST_WORKER_ENV", "from-the-parent")
    probe = "(__import__('os').environ.get('VLCSIM_TEST_WORKER_ENV'), __import__('vlcsim').__file__)"
    executor = LocalExecutor(1)
    try:
        assert executor.submit(eval, probe).result() == ("from-the-parent", vlcsim.__file__)
    finally:
        executor.close()
    monkeypatch.setattr(vlcsim, "__file__", "/elsewhere/vlcsim/__init__.py")
    executor = LocalExecutor(1)
    try:
        assert executor.submit(eval, "1 + 1").result() == 2
        assert executor._context.get_start_method() == "spawn"
    finally:
        executor.close()
