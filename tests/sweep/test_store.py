"""The store: layout (chunks along the swept axes, few files), units and provenance, fixed inputs as
coordinates; one writer at a time; only vlcsim stores are resumed or replaced; resume checks the
data chunks, not only the done flags, and keeps the intact journal records."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.sweep import run_sweep
from vlcsim.sweep.store import (
    JOURNAL,
    LOCK,
    PointWriter,
    StoreLock,
    chunk_shape,
    is_sweep_store,
    open_store,
)


def test_store_layout_units_and_provenance(serial, config):
    assert dict(serial.sizes) == {"frequency_hz": 3, "exposure_s": 2}
    assert serial["done"].values.all()
    for m in config.metrics:
        assert serial[m].encoding["chunks"] == (3, 2)  # 6 points < CHUNK_POINTS: one chunk
    assert serial["snr_db"].attrs["units"] == "dB"
    assert serial["exposure_s"].attrs["units"] == "s"
    assert serial.attrs["format"] == "vlcsim-sweep"
    for key in ("vlcsim_version", "mitsuba_version", "variant", "git_revision", "seed", "config"):
        assert key in serial.attrs
    assert serial.attrs["config"]["axes"]["frequency_hz"] == [300.0, 500.0, 700.0]
    assert serial.attrs["fixed"] == {"spp": 4, "iso": 100} and serial.attrs["detect"]["roi"] == "frame"
    # Fixed inputs are scalar coordinates with units: ds.iso, ds.spp.
    assert serial.iso.item() == 100 and serial.iso.attrs["units"] == "1" and serial.iso.ndim == 0
    assert serial.spp.item() == 4
    seeds = serial["noise_seed"].values
    assert len(np.unique(seeds)) == seeds.size  # every point its own noise


@pytest.mark.parametrize(("shape", "render", "target", "expected"), [
    ((20, 20), [], 2**16, (20, 20)),              # small: one chunk
    ((1000, 1000), [], 2**16, (65, 1000)),         # C order: whole inner rows
    ((100, 50, 40), [0], 1000, (1, 25, 40)),      # a render axis stays 1 while a group is large
    ((10**6, 2), [0], 2**16, (32768, 2)),          # small groups: the chunk spans groups
    ((2, 10**5, 2), [1], 2**12, (2, 1024, 2)),     # a render axis in the middle
    ((), [], 10, ()),
])
def test_chunk_shape_follows_the_fill_order(shape, render, target, expected):
    chunk = chunk_shape(shape, render, target)
    assert chunk == expected
    assert int(np.prod(chunk)) <= max(target, 1)


def test_store_files_are_few_and_journal_is_gone(make, tmp_path):
    """A 10⁵-point store (metadata only) holds a few files per variable, not one per point."""
    cfg = make(axes={"frequency_hz": {"start": 300, "stop": 800, "num": 400},
                     "exposure_s": {"start": 1e-4, "stop": 2e-3, "num": 250}})
    _, lock = open_store(tmp_path / "big.zarr", cfg, resume=False, overwrite=False)
    lock.release()
    files = [p for p in (tmp_path / "big.zarr").rglob("*") if p.is_file()]
    assert cfg.size == 100_000 and len(files) < 30  # metadata: zarr.json per variable + lock


def _fake(cfg, indices):
    """Results as a worker returns them, with values derived from the index."""
    return [(i, {m: float(10 * i[0] + i[1] + k / 8) for k, m in enumerate(cfg.metrics)},
             1000 + 10 * i[0] + i[1]) for i in indices]


def test_journal_keeps_intact_records_and_drops_a_cut_one(make, tmp_path):
    """Points are journalled at once; a record cut by a kill is dropped; resume completes the
    chunk with the same bytes as an uninterrupted write."""
    import zarr

    cfg = make(sweep={"chunk_points": 2})  # chunks (1, 2): points (f, 0) and (f, 1) together
    all_points = list(np.ndindex(*cfg.shape))

    def write(out, batches, resume=False):
        group, lock = open_store(out, cfg, resume=resume, overwrite=False)
        writer = PointWriter(group, cfg, resume=resume)
        for batch in batches:
            writer.add(_fake(cfg, batch))
        writer.close()
        lock.release()
        return writer

    full = tmp_path / "full.zarr"
    write(full, [all_points])
    assert not (full / JOURNAL).exists()
    out = tmp_path / "cut.zarr"
    w = write(out, [[(0, 0), (0, 1), (1, 0)], [(2, 0)]])
    assert not np.isnan(zarr.open_group(str(out))["snr_db"][0, 1])  # chunk (0, ·) complete
    journals = sorted(p.name for p in (out / JOURNAL).iterdir())
    assert journals == ["1-0.bin", "2-0.bin"] and w.done.sum() == 4
    (out / JOURNAL / "2-0.bin").write_bytes((out / JOURNAL / "2-0.bin").read_bytes()[:-3])
    (out / JOURNAL / ".tmp.bin").write_bytes(b"stray")
    resumed = PointWriter(zarr.open_group(str(out), mode="r+"), cfg, resume=True)
    assert sorted(map(tuple, np.argwhere(resumed.done).tolist())) == [(0, 0), (0, 1), (1, 0)]
    w = write(out, [[(1, 1), (2, 0), (2, 1)]], resume=True)
    assert w.done.all() and not (out / JOURNAL).exists()
    a, b = zarr.open_group(str(full)), zarr.open_group(str(out))
    for name in (*cfg.metrics, "noise_seed", "done"):
        assert np.array_equal(a[name][...], b[name][...], equal_nan=True)
        assert (full / name / "c" / "2" / "0").read_bytes() == (out / name / "c" / "2" / "0").read_bytes()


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


@pytest.mark.slow
def test_resume_recomputes_points_whose_data_went_missing(serial, make, tmp_path):
    """done = 1 but a metric chunk deleted or garbled: that chunk's points are computed again."""
    import zarr

    cfg = make(sweep={"chunk_points": 2})  # chunks (1, 2)
    out = tmp_path / "damaged.zarr"
    run_sweep(cfg, out, workers=0, progress=False)
    (out / "snr_db" / "c" / "1" / "0").unlink()
    (out / "contrast" / "c" / "2" / "0").write_bytes(b"garbage")
    mask = PointWriter(zarr.open_group(str(out), mode="r+"), cfg, resume=True).done
    assert mask.sum() == 2 and mask[0].all()
    recomputed = []
    ds = run_sweep(cfg, out, workers=0, progress=False, resume=True,
                   on_point=lambda i, m: recomputed.append(i)).load()
    assert sorted(recomputed) == [(1, 0), (1, 1), (2, 0), (2, 1)]
    for name in (*cfg.metrics, "noise_seed", "done"):  # the same points as the serial store
        assert np.array_equal(ds[name].values, serial[name].values, equal_nan=True)


def test_lock_names_the_holder(tmp_path):
    lock = StoreLock(tmp_path, "out.zarr")
    try:
        with pytest.raises(ParameterError, match=r"pid \d+"):
            StoreLock(tmp_path, "out.zarr")
    finally:
        lock.release()


@pytest.mark.slow
def test_resume_recomputes_a_chunk_that_decodes_but_fails_its_checksum(serial, make, tmp_path):
    """A corrupted chunk that still decodes (another variable's valid bytes in its place) would
    pass the decode and ``done`` checks; its recorded SHA-256 catches it and its points are
    computed again, so no wrong value survives ``--resume``."""
    import zarr

    cfg = make(sweep={"chunk_points": 2})  # chunks (1, 2)
    out = tmp_path / "flipped.zarr"
    run_sweep(cfg, out, workers=0, progress=False)
    chunk = out / "snr_db" / "c" / "1" / "0"
    chunk.write_bytes((out / "contrast" / "c" / "1" / "0").read_bytes())
    wrong = zarr.open_group(str(out))["snr_db"][1, :]
    assert not np.array_equal(wrong, serial["snr_db"].values[1], equal_nan=True)  # decodes
    with pytest.warns(UserWarning, match=r"SHA-256 \(first: snr_db chunk 1-0\)"):
        writer = PointWriter(zarr.open_group(str(out), mode="r+"), cfg, resume=True)
    writer.close()
    assert writer.damaged == [("snr_db", "1-0")] and not writer.done[1].any()
    recomputed = []
    ds = run_sweep(cfg, out, workers=0, progress=False, resume=True,
                   on_point=lambda i, m: recomputed.append(i)).load()
    assert sorted(recomputed) == [(1, 0), (1, 1)]
    for name in (*cfg.metrics, "noise_seed", "done"):
        assert np.array_equal(ds[name].values, serial[name].values, equal_nan=True)


def test_overwrite_removes_only_what_vlcsim_wrote(config, tmp_path):
    """A forged marker beside a user's files, or a user's file put into a real store: --overwrite
    (and --resume) refuse, naming the file, and delete nothing; a store of only recorded files
    is replaced."""
    forged = tmp_path / "forged"
    forged.mkdir()
    (forged / "keep.md").write_text("keep")
    (forged / "zarr.json").write_text(json.dumps({"zarr_format": 3, "node_type": "group",
                                                  "attributes": {"format": "vlcsim-sweep"}}))
    assert is_sweep_store(forged)
    for kwargs in ({"resume": True, "overwrite": False}, {"resume": False, "overwrite": True}):
        with pytest.raises(ParameterError, match="holds 'keep.md', which vlcsim did not write"):
            open_store(forged, config, **kwargs)
    assert sorted(p.name for p in forged.iterdir()) == ["keep.md", "zarr.json"]  # no lock
    assert (forged / "keep.md").read_text() == "keep"
    real = tmp_path / "real.zarr"
    _, lock = open_store(real, config, resume=False, overwrite=False)
    lock.release()
    (real / "snr_db" / "notes.txt").write_text("mine")
    with pytest.raises(ParameterError, match="'snr_db/notes.txt'"):
        open_store(real, config, resume=False, overwrite=True)
    assert (real / "snr_db" / "notes.txt").read_text() == "mine" and is_sweep_store(real)
    (real / "snr_db" / "notes.txt").unlink()
    (real / "snr_db" / "c" / "0").mkdir(parents=True)
    (real / "snr_db" / "c" / "0" / "0").write_bytes(b"a chunk")  # a recorded name: vlcsim's
    _, lock = open_store(real, config, resume=False, overwrite=True)
    lock.release()
    assert not (real / "snr_db" / "c").exists() and is_sweep_store(real)


def _xarray_store(path, config):
    """The store as ``xarray.Dataset.to_zarr`` writes it: the reference of ``create_store``."""
    import warnings

    import dask.array as da
    import xarray as xr

    from vlcsim.sweep.metrics import METRICS
    from vlcsim.sweep.parameters import PARAMETERS
    from vlcsim.sweep.store import DONE, SEED, provenance, store_chunks

    dims, shape, coords = tuple(config.axes), config.shape, {}
    for name, values in config.axes.items():
        p = PARAMETERS[name]
        coords[name] = (name, np.array(values, dtype=object if p.kind == "str" else None),
                        {"units": p.unit, "long_name": p.description, "level": p.level})
    for name, value in config.fixed.items():
        p = PARAMETERS[name]
        coords[name] = ((), np.array(value, dtype=object if p.kind == "str" else None),
                        {"units": p.unit, "long_name": p.description, "level": p.level,
                         "fixed": 1})
    chunks, _ = store_chunks(config)
    data = {m: (dims, da.full(shape, np.nan, chunks=chunks),
                {"units": METRICS[m].unit, "long_name": METRICS[m].description})
            for m in config.metrics}
    data[SEED] = (dims, da.zeros(shape, dtype=np.int64, chunks=chunks),
                  {"units": "1", "long_name": "sensor-noise seed of the point"})
    data[DONE] = (dims, da.zeros(shape, dtype=np.uint8, chunks=chunks),
                  {"units": "1", "long_name": "1 once the point is stored"})
    ds = xr.Dataset(data, coords=coords, attrs=provenance(config))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ds.to_zarr(str(path), mode="w", encoding={v: {"chunks": chunks} for v in data},
                   compute=False)


@pytest.mark.parametrize("kind", ["base", "kinds", "bool_axis", "no_axes", "fixed_scene",
                                  "large"])
def test_store_files_equal_xarrays_to_zarr(raw_config, kind, tmp_path, monkeypatch):
    """``create_store`` writes with zarr alone (no xarray, pandas or Dask to import at start-up)
    exactly the files, byte for byte, that xarray's ``to_zarr`` writes for the same Dataset:
    float, int, bool and string coordinates, swept or fixed, no axes, several chunks."""
    from vlcsim.sweep import config_from_dict
    from vlcsim.sweep import store as store_module

    monkeypatch.setattr(store_module, "git_revision", lambda: "0" * 40)  # a commit may land
    raw = raw_config()
    if kind in ("kinds", "fixed_scene"):
        raw["sweep"].pop("scene")
    raw.update({
        "base": {},
        "kinds": {"fixed": {"iso": 100, "bayer": True, "render_seed": 3},
                  "axes": {"scene": ["wall_plain", "wall"], "seed": [1, 2, 3],
                           "exposure_s": [1e-4], "spp": [2, 4]}},
        "bool_axis": {"fixed": {"spp": 4}, "axes": {"bayer": [False, True], "iso": [100, 200]}},
        "no_axes": {"axes": {}},
        "fixed_scene": {"fixed": {"scene": "wall_plain", "spp": 4},
                        "axes": {"frequency_hz": [300.0]}},
        "large": {"sweep": {**raw["sweep"], "chunk_points": 1000},
                  "axes": {"frequency_hz": {"start": 300, "stop": 800, "num": 300},
                           "exposure_s": {"start": 1e-4, "stop": 2e-3, "num": 7}}},
    }[kind])
    cfg = config_from_dict(raw)
    store_module.create_store(tmp_path / "ours", cfg)
    _xarray_store(tmp_path / "xarray", cfg)

    def files(root):
        return {p.relative_to(root).as_posix(): p.read_bytes()
                for p in sorted(root.rglob("*")) if p.is_file()}

    ours, reference = files(tmp_path / "ours"), files(tmp_path / "xarray")
    assert sorted(ours) == sorted(reference)
    for name, content in reference.items():
        assert ours[name] == content, name


def test_store_creation_imports_neither_xarray_nor_dask(tmp_path):
    """Start-up: ``vlcsim.sweep`` and the store's creation import no xarray, pandas or Dask (nor
    the detector, which only point tasks run); xarray comes only to open the finished store."""
    import subprocess
    import sys
    from pathlib import Path

    import vlcsim

    example = Path(vlcsim.__file__).parent / "data" / "example_sweep.toml"
    code = ("import sys\n"
            "from vlcsim.sweep import load_config\n"
            "from vlcsim.sweep.store import open_store\n"
            "_, lock = open_store(sys.argv[1], load_config(sys.argv[2]), resume=False,"
            " overwrite=False)\n"
            "lock.release()\n"
            "print(sorted(m for m in ('xarray', 'pandas', 'dask', 'vlcsim.detect', 'mitsuba')"
            " if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code, str(tmp_path / "s.zarr"), str(example)],
                         capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
