"""The sweep engine (vlcsim.sweep): groups planned per render-level combination, interrupted and
killed sweeps resume to an identical store."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import xarray as xr

from vlcsim.errors import ParameterError
from vlcsim.sweep import config_from_dict, plan, render_groups, run_sweep, task_chunks


def test_render_groups_equal_the_point_by_point_plan(raw_config):
    """The O(groups) planner finds the same groups and points as grouping every point."""
    cfg = config_from_dict(raw_config(fixed={}, axes={"iso": [100, 200], "spp": [2, 4],
                                                      "camera_dx_m": [0.0, 0.1, 0.2]}))
    todo = np.ones(cfg.shape, dtype=bool)
    todo[1, 0, 2] = False
    fast = {}
    for p, count, indices in render_groups(cfg, todo):
        fast[tuple(sorted(p.items()))] = sorted(indices)
        assert count == len(fast[tuple(sorted(p.items()))])
    slow = {k: sorted(v) for k, (_, v) in plan(cfg, [i for i in np.ndindex(*cfg.shape)
                                                     if todo[i]]).items()}
    assert fast == slow and len(fast) == 6 and sum(map(len, fast.values())) == 11


def test_task_chunks_are_guided_and_cover_every_point():
    sizes = [len(c) for c in task_chunks(iter(range(1000)), 1000, 2)]
    assert sum(sizes) == 1000 and sizes[0] == 32 and sizes[-1] == 1
    assert sizes == sorted(sizes, reverse=True)


def test_first_group_tasks_ramp_up_from_one_point():
    """The sweep's first group starts with tasks of 1, 2, 4 … points (its first point comes back
    alone), then the guided sizes; every point once, in order."""
    chunks = list(task_chunks(iter(range(400)), 400, 2, ramp=True))
    sizes = [len(c) for c in chunks]
    assert sizes[:6] == [1, 2, 4, 8, 16, 32] and max(sizes) == 32 and sizes[-1] == 1
    assert [i for c in chunks for i in c] == list(range(400))


@pytest.mark.slow
def test_interrupted_sweep_resumes_to_identical_store(serial, config, tmp_path, make,
                                                      assert_same):
    out = tmp_path / "resume.zarr"
    seen = []

    def stop_after_two(index, metrics):
        seen.append(index)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(config, out, workers=0, progress=False, on_point=stop_after_two)
    # Points are journalled a task (one or more points) at a time, before they are reported: the
    # interrupted run keeps at least the two reported points, and never all of them; the chunk
    # (all 6 points) is not written yet.
    assert np.isnan(xr.open_zarr(out)["snr_db"].values).all()
    stored = int(_stored(out, config).sum())
    assert 2 <= stored < config.size
    recomputed = []
    with pytest.raises(ParameterError, match="out"):
        run_sweep(config, out, workers=0, progress=False)
    ds = run_sweep(config, out, workers=0, progress=False, resume=True,
                   on_point=lambda i, m: recomputed.append(i)).load()
    assert len(recomputed) == config.size - stored and not set(recomputed) & set(seen)
    assert_same(ds, serial)
    with pytest.raises(ParameterError, match="same config"):
        run_sweep(make(fixed={"iso": 200}), out, workers=0, progress=False, resume=True)


def _stored(out, config) -> np.ndarray:
    """Points stored in ``out`` (chunks written or journalled), as a resume finds them."""
    import zarr

    from vlcsim.sweep.store import PointWriter

    return PointWriter(zarr.open_group(str(out), mode="r+"), config, resume=True).done


def _toml(raw) -> str:
    lines = []
    for table, values in raw.items():
        lines.append(f"[{table}]")
        lines += [f"{k} = {json.dumps(v)}" for k, v in values.items()]
    return "\n".join(lines) + "\n"


@pytest.mark.slow
def test_killed_cli_sweep_resumes(tmp_path, raw_config, assert_same):
    """SIGKILL a running ``vlcsim sweep`` after some points are journalled, then --resume."""
    import zarr

    from vlcsim.sweep.store import JOURNAL, _journal_dtype

    raw = raw_config(axes={"seed": list(range(400))})
    raw["sweep"].update(metrics=["snr_db"], chunk_points=50, width=40, height=30)
    raw["fixed"]["frequency_hz"] = 300.0  # below the 40×30 frame's row Nyquist (450 Hz)
    cfg = tmp_path / "kill.toml"
    cfg.write_text(_toml(raw))
    out = tmp_path / "kill.zarr"
    cmd = [sys.executable, "-m", "vlcsim.cli", "sweep", str(cfg), "--out", str(out),
           "--workers", "0", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    done = 0
    while proc.poll() is None:
        time.sleep(0.05)
        try:  # whole chunks written, plus the points journalled
            done = int(np.asarray(zarr.open_group(str(out), mode="r")["done"][...]).sum())
            done += sum(p.stat().st_size for p in (out / JOURNAL).iterdir()) \
                // _journal_dtype(1).itemsize
        except (FileNotFoundError, KeyError, ValueError):
            continue
        if done >= 5:
            os.kill(proc.pid, signal.SIGKILL)
            break
    proc.wait()
    assert 5 <= done < 400, "the sweep finished before it could be killed"
    assert 5 <= _stored(out, config_from_dict(raw)).sum() < 400
    res = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    resumed = xr.open_zarr(out).load()
    full = run_sweep(config_from_dict(raw), tmp_path / "full.zarr", workers=0,
                     progress=False).load()
    assert_same(resumed, full)
