"""Hostile inputs and faults for ``vlcsim sweep``, ``dataset`` and ``plot``: one line on stderr,
exit 2, nothing left behind; concurrent writers, damaged stores and killed sweeps."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

SWEEP = {"sweep": {"name": "h", "scene": "wall_plain", "camera": "generic640", "width": 80,
                   "height": 60, "led": "tag", "metrics": ["snr_db"]},
         "fixed": {"spp": 2, "iso": 100, "exposure_s": 1e-4},
         "axes": {"frequency_hz": [300.0, 500.0]},
         "detect": {"roi": "frame"}}
DATASET = {"dataset": {"name": "d", "scene": "office", "camera": "generic640", "width": 320,
                       "height": 240, "spp": 1, "poses": 1, "images_per_pose": 1}}


def toml(raw: dict) -> str:
    out = []
    for table, values in raw.items():
        out.append(f"[{table}]")
        for k, v in values.items():
            if isinstance(v, dict):
                v = "{" + ", ".join(f"{a} = {json.dumps(b)}" for a, b in v.items()) + "}"
            else:
                v = json.dumps(v)
            out.append(f"{k} = {v}")
    return "\n".join(out) + "\n"


def changed(base: dict, table: str, **values) -> dict:
    raw = json.loads(json.dumps(base))
    raw.setdefault(table, {}).update(values)
    return raw


def vlcsim(*args, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vlcsim.cli", *map(str, args)],
                          capture_output=True, text=True, **kwargs)


def assert_refused(res, name: str | None = None):
    """Exit 2 with exactly one line on stderr (naming ``name``), no traceback."""
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1, res.stderr
    assert "error:" in lines[0] and "Traceback" not in res.stderr
    if name is not None:
        assert name in lines[0], lines[0]


@pytest.mark.slow
@pytest.mark.parametrize("table, values, name", [
    ("axes", {"exposure_s": {"start": 1e-4, "stop": 1e-3, "num": 3, "log": "no"}},
     "axes.exposure_s.log"),
    ("sweep", {"width": "80"}, "sweep.width"),
    ("sweep", {"camera": ["x"]}, "sweep.camera"),
    ("axes", {"iso": {"start": 100, "stop": 200, "step": 1e-9}}, "axes.iso.step"),
    ("fixed", {"spp": 1000000}, "fixed.spp"),
    ("fixed", {"seed": 1e20}, "fixed.seed"),
    ("fixed", {"ambient_scale": 1e308}, "fixed.ambient_scale"),
    ("sweep", {"width": 20000, "height": 15000}, "sweep.width"),
    ("axes", {"seed": {"start": 0, "stop": 9000000, "step": 1}}, "axes"),
])
def test_bad_sweep_configs_are_refused_before_anything_is_written(tmp_path, table, values,
                                                                  name):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(changed(SWEEP, table, **values)))
    out = tmp_path / "out" / "r.zarr"
    assert_refused(vlcsim("sweep", cfg, "--out", out), name)
    assert_refused(vlcsim("sweep", cfg, "--check"), name)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_scene_without_modulated_led_is_refused_by_check(tmp_path):
    from vlcsim.scene import scene_path

    xml = scene_path("wall_plain").read_text().replace('value="square"', 'value="constant"')
    for line in ('<float name="frequency_hz" value="800"/>', '<float name="duty" value="0.5"/>',
                 '<float name="phase_rad" value="0.0"/>'):
        xml = xml.replace(line, "")
    (tmp_path / "steady.xml").write_text(xml)
    raw = changed(SWEEP, "sweep", scene="steady.xml")
    raw["axes"] = {"iso": [100, 200]}
    raw["fixed"].pop("iso")
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(raw))
    assert_refused(vlcsim("sweep", cfg, "--check"), "modulated LED")
    assert_refused(vlcsim("sweep", cfg, "--out", tmp_path / "r.zarr"), "modulated LED")
    assert not (tmp_path / "r.zarr").exists()


@pytest.mark.slow
def test_non_utf8_toml_and_bad_output_paths(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_bytes(b"[sweep]\nname = \"\xff\xfe\"\n")
    assert_refused(vlcsim("sweep", bad, "--check"), "UTF-8")
    assert_refused(vlcsim("dataset", bad), "UTF-8")
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(SWEEP))
    (tmp_path / "file").write_text("x")
    assert_refused(vlcsim("sweep", cfg, "--out", tmp_path / "file" / "r.zarr"), "out")
    dcfg = tmp_path / "d.toml"
    dcfg.write_text(toml(DATASET))
    assert_refused(vlcsim("dataset", dcfg, "--out", tmp_path / "file" / "ds"), "out")
    assert (tmp_path / "file").read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root may write into read-only folders")
def test_read_only_output_folder(tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml(SWEEP))
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert_refused(vlcsim("sweep", cfg, "--out", ro / "r.zarr"), "out")
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)


@pytest.mark.slow
@pytest.mark.parametrize("table, values, name", [
    ("dataset", {"exr": "no"}, "dataset.exr"),
    ("dataset", {"width": "80"}, "dataset.width"),
    ("dataset", {"poses": 100000, "images_per_pose": 100000}, "dataset.images_per_pose"),
    ("dataset", {"random_phase": 1}, "dataset.random_phase"),
])
def test_bad_dataset_configs(tmp_path, table, values, name):
    cfg = tmp_path / "d.toml"
    cfg.write_text(toml(changed(DATASET, table, **values)))
    assert_refused(vlcsim("dataset", cfg, "--out", tmp_path / "ds"), name)
    assert not (tmp_path / "ds").exists()


@pytest.mark.slow
@pytest.mark.parametrize("manifest", [
    {"format": "vlcsim-dataset", "version": 1, "images": [{"id": "0"}], "splits": {"a": ["0"]}},
    {"format": "vlcsim-dataset", "version": 1, "images": "all", "splits": {}},
    {"format": "vlcsim-dataset", "version": 1, "images": [7], "splits": {"a": [7]}},
    [1, 2],
])
def test_validate_malformed_manifests(tmp_path, manifest):
    (tmp_path / "manifest.json").write_text(json.dumps(manifest))
    res = vlcsim("dataset", "--validate", tmp_path, "--json")
    assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr
    report = json.loads(res.stdout)
    assert report["ok"] is False and report["problems"][0].startswith("manifest.json")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    root = tmp_path_factory.mktemp("store")
    cfg = root / "c.toml"
    cfg.write_text(toml(SWEEP))
    res = vlcsim("sweep", cfg, "--out", root / "r.zarr", "--workers", "0", "--no-progress",
                 "--json")
    assert res.returncode == 0, res.stderr
    summary = json.loads(res.stdout)  # stdout is exactly one JSON document
    assert summary["done"] == 2 and "points" in res.stderr
    return cfg, root / "r.zarr"


@pytest.mark.slow
def test_overwrite_and_resume_refuse_what_is_not_a_vlcsim_store(store, tmp_path):
    cfg, _ = store
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "notes.md").write_text("keep me")
    assert_refused(vlcsim("sweep", cfg, "--out", docs, "--overwrite"), "not one")
    assert (docs / "notes.md").read_text() == "keep me"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert_refused(vlcsim("sweep", cfg, "--out", empty, "--resume"), "vlcsim sweep store")
    garbage = tmp_path / "garbage.zarr"
    garbage.mkdir()
    (garbage / "zarr.json").write_bytes(b"{not json")
    assert_refused(vlcsim("sweep", cfg, "--out", garbage, "--resume"), "vlcsim sweep store")


@pytest.mark.slow
def test_resume_with_a_garbage_chunk_recomputes_it(store, tmp_path):
    import shutil

    import xarray as xr

    cfg, out = store
    copy = tmp_path / "copy.zarr"
    shutil.copytree(out, copy)
    (copy / "done" / "c" / "0").write_bytes(b"\x00garbage\xff" * 3)  # the one chunk
    (copy / "snr_db" / "c" / "0").unlink()
    res = vlcsim("sweep", cfg, "--out", copy, "--resume", "--workers", "0", "--no-progress")
    assert res.returncode == 0, res.stderr
    a, b = xr.open_zarr(copy).load(), xr.open_zarr(out).load()
    np.testing.assert_array_equal(a["snr_db"].values, b["snr_db"].values)
    assert a["done"].values.all()


@pytest.mark.slow
def test_plot_refuses_foreign_and_broken_stores(store, tmp_path):
    import zarr

    foreign = tmp_path / "foreign.zarr"
    zarr.open_group(str(foreign), mode="w").create_array("x", shape=(2,), dtype="f8")
    assert_refused(vlcsim("plot", foreign, "--out-dir", tmp_path / "png"), "vlcsim sweep")
    import shutil

    _, out = store
    broken = tmp_path / "broken.zarr"
    shutil.copytree(out, broken)
    meta = json.loads((broken / "snr_db" / "zarr.json").read_text())
    del meta["attributes"]["units"]
    (broken / "snr_db" / "zarr.json").write_text(json.dumps(meta))
    root = json.loads((broken / "zarr.json").read_text())  # and its consolidated copy
    del root["consolidated_metadata"]["metadata"]["snr_db"]["attributes"]["units"]
    (broken / "zarr.json").write_text(json.dumps(root))
    assert_refused(vlcsim("plot", broken, "--out-dir", tmp_path / "png"), "snr_db")
    (tmp_path / "file").write_text("x")
    assert_refused(vlcsim("plot", out, "--out-dir", tmp_path / "file" / "png"), "out_dir")
    assert not (tmp_path / "png").exists()
    res = vlcsim("plot", out, "--out-dir", tmp_path / "ok", "--json")
    assert res.returncode == 0 and json.loads(res.stdout)["result"] == str(out)


@pytest.mark.slow
def test_check_json_is_one_document(store):
    cfg, _ = store
    res = vlcsim("sweep", cfg, "--check", "--json")
    assert res.returncode == 0
    assert json.loads(res.stdout)["render_groups"] == 1 and "config OK" in res.stderr


def _expected_seeds(raw: dict) -> np.ndarray:
    from vlcsim.sweep import config_from_dict
    from vlcsim.sweep.pipeline import noise_seed

    cfg = config_from_dict(raw)
    return np.array([noise_seed(cfg, cfg.point(i)) for i in np.ndindex(*cfg.shape)])


@pytest.mark.slow
def test_concurrent_writers_into_one_new_store(tmp_path):
    """Two sweeps (seeds 1 and 2) into the same new --out: one writes the whole store, the other
    is refused; no point of the store comes from the refused config."""
    import xarray as xr

    raws = [changed(changed(SWEEP, "sweep", seed=s), "axes", frequency_hz=[300.0, 400.0, 500.0,
                                                                           600.0]) for s in (1, 2)]
    out = tmp_path / "r.zarr"
    procs = []
    for n, raw in enumerate(raws):
        cfg = tmp_path / f"c{n}.toml"
        cfg.write_text(toml(raw))
        procs.append(subprocess.Popen([sys.executable, "-m", "vlcsim.cli", "sweep", cfg, "--out",
                                       out, "--workers", "0", "--no-progress"],
                                      stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True))
    results = [(p.wait(), p.stderr.read()) for p in procs]
    codes = sorted(rc for rc, _ in results)
    assert codes == [0, 2], results
    winner = [rc for rc, _ in results].index(0)
    loser_err = results[1 - winner][1].strip().splitlines()
    assert len(loser_err) == 1 and "out=" in loser_err[0]
    ds = xr.open_zarr(out).load()
    assert ds.attrs["config"]["sweep"]["seed"] == raws[winner]["sweep"]["seed"]
    np.testing.assert_array_equal(ds["noise_seed"].values.ravel(), _expected_seeds(raws[winner]))
    assert ds["done"].values.all()


def _children(pid: int) -> list:
    import psutil

    return [c.pid for c in psutil.Process(pid).children(recursive=True)]


def _gone(pid: int) -> bool:
    import psutil

    try:
        return psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


@pytest.mark.slow
def test_sigkilled_sweep_leaves_no_process_and_no_temporary(tmp_path):
    """SIGKILL the parent of a 2-worker sweep: its workers (and the resource tracker) end with
    it; the next sweep removes the dead one's temporary folder."""
    import tempfile
    from pathlib import Path

    import zarr

    # 4000 points: the store's one chunk is written when its points are done, so the sweep is
    # killed while its points are computed (its store, workers and temporary folder exist).
    raw = changed(SWEEP, "axes", seed=list(range(2000)))
    cfg = tmp_path / "k.toml"
    cfg.write_text(toml(raw))
    out = tmp_path / "k.zarr"
    proc = subprocess.Popen([sys.executable, "-m", "vlcsim.cli", "sweep", cfg, "--out", out,
                             "--workers", "2", "--no-progress"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    children, temps, started = [], [], None
    while proc.poll() is None and (started is None or time.monotonic() < started + 1.0):
        time.sleep(0.1)
        try:
            zarr.open_group(str(out), mode="r")["done"]
        except (FileNotFoundError, KeyError, ValueError):
            continue
        children = _children(proc.pid)
        temps = list(Path(tempfile.gettempdir()).glob(f"vlcsim-sweep-{proc.pid}-*"))
        if started is None and len(children) >= 2 and temps:
            started = time.monotonic()
    assert proc.poll() is None, "the sweep finished before it could be killed"
    assert int(np.asarray(zarr.open_group(str(out), mode="r")["done"][...]).sum()) < 4000
    assert len(children) >= 2 and temps
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    deadline = time.monotonic() + 60
    while not all(map(_gone, children)) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert all(map(_gone, children)), [c for c in children if not _gone(c)]
    res = vlcsim("sweep", cfg, "--out", out, "--resume", "--workers", "1", "--no-progress")
    assert res.returncode == 0, res.stderr
    assert not any(t.exists() for t in temps)
