"""The store: layout, units and provenance; one writer at a time; only vlcsim stores are resumed or
replaced; resume checks the data chunks, not only the done flags."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.sweep import run_sweep
from vlcsim.sweep.store import LOCK, StoreLock, done_mask, is_sweep_store, open_store


def test_store_layout_units_and_provenance(serial, config):
    assert dict(serial.sizes) == {"frequency_hz": 3, "exposure_s": 2}
    assert serial["done"].values.all()
    for m in config.metrics:
        assert serial[m].encoding["chunks"] == (1, 1)
    assert serial["snr_db"].attrs["units"] == "dB"
    assert serial["exposure_s"].attrs["units"] == "s"
    assert serial.attrs["format"] == "vlcsim-sweep"
    for key in ("vlcsim_version", "mitsuba_version", "variant", "git_revision", "seed", "config"):
        assert key in serial.attrs
    assert json.loads(serial.attrs["config"])["axes"]["frequency_hz"] == [300.0, 500.0, 700.0]
    seeds = serial["noise_seed"].values
    assert len(np.unique(seeds)) == seeds.size  # every point its own noise


def test_a_second_writer_is_refused(config, tmp_path):
    """While one sweep holds the store (new, resumed or replaced), another is refused."""
    out = tmp_path / "busy.zarr"
    group, lock = open_store(out, config, resume=False, overwrite=False)
    try:
        for kwargs in ({"resume": True, "overwrite": False}, {"resume": False, "overwrite": True}):
            with pytest.raises(ParameterError, match="no other sweep"):
                open_store(out, config, **kwargs)
        with pytest.raises(ParameterError, match="does not exist yet"):
            open_store(out, config, resume=False, overwrite=False)
    finally:
        lock.release()
    _, again = open_store(out, config, resume=True, overwrite=False)  # free once released
    again.release()
    assert (out / LOCK).is_file() and is_sweep_store(out)


def test_creation_is_atomic_and_leaves_no_temporary(config, tmp_path):
    """The store appears complete under its name; nothing else is left in the folder."""
    out = tmp_path / "new.zarr"
    _, lock = open_store(out, config, resume=False, overwrite=False)
    lock.release()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["new.zarr"]
    assert json.loads((out / "zarr.json").read_text())["attributes"]["format"] == "vlcsim-sweep"


def test_stale_half_created_store_is_removed(config, tmp_path):
    """A store killed while being created (under its temporary name) is cleaned next time."""
    stale = tmp_path / ".x.zarr.creating-999999999-abc"
    stale.mkdir()
    _, lock = open_store(tmp_path / "x.zarr", config, resume=False, overwrite=False)
    lock.release()
    assert not stale.exists()


@pytest.mark.parametrize("setup", ["empty", "foreign", "garbage_json", "file"])
def test_only_vlcsim_stores_are_resumed_or_replaced(config, tmp_path, setup):
    out = tmp_path / "docs"
    if setup == "file":
        out.write_text("keep")
    else:
        out.mkdir()
        (out / "keep.md").write_text("keep")
        if setup == "foreign":
            (out / "zarr.json").write_text('{"zarr_format": 3, "node_type": "group", '
                                           '"attributes": {}}')
        elif setup == "garbage_json":
            (out / "zarr.json").write_bytes(b"\xff\x00garbage")
    for kwargs in ({"resume": True, "overwrite": False}, {"resume": False, "overwrite": True}):
        with pytest.raises(ParameterError, match="not one|vlcsim sweep store"):
            open_store(out, config, **kwargs)
    assert (out.read_text() if setup == "file" else (out / "keep.md").read_text()) == "keep"


def test_resume_recomputes_points_whose_data_went_missing(serial, config, tmp_path, assert_same):
    """done = 1 but a metric chunk deleted or garbled: those points are computed again."""
    out = tmp_path / "damaged.zarr"
    run_sweep(config, out, workers=0, progress=False)
    (out / "snr_db" / "c" / "1" / "0").unlink()
    (out / "contrast" / "c" / "2" / "1").write_bytes(b"garbage")
    import zarr

    mask = done_mask(zarr.open_group(str(out), mode="r"), config.shape, config.metrics)
    assert mask.sum() == config.size - 2 and not mask[1, 0] and not mask[2, 1]
    recomputed = []
    ds = run_sweep(config, out, workers=0, progress=False, resume=True,
                   on_point=lambda i, m: recomputed.append(i)).load()
    assert sorted(recomputed) == [(1, 0), (2, 1)]
    assert_same(ds, serial)


def test_lock_names_the_holder(tmp_path):
    lock = StoreLock(tmp_path, "out.zarr")
    try:
        with pytest.raises(ParameterError, match=r"pid \d+"):
            StoreLock(tmp_path, "out.zarr")
    finally:
        lock.release()
