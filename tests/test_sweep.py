"""Sweeps: config validation, basis reuse equals point-by-point, executors agree (local processes,
a real Dask LocalCluster), interrupted sweeps resume to an identical store, physics of the metrics."""

from __future__ import annotations

import copy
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
from vlcsim.sweep import compute_point, config_from_dict, run_sweep

BASE = {
    "sweep": {"name": "t", "scene": "wall_plain", "camera": "generic640", "width": 80,
              "height": 60, "led": "tag", "seed": 5,
              "metrics": ["detected", "snr_db", "contrast", "contrast_radiance",
                          "contrast_model", "saturated_fraction"]},
    "fixed": {"spp": 4, "iso": 100},
    "axes": {"frequency_hz": [300.0, 500.0, 700.0], "exposure_s": [1e-4, 2e-3]},
    "detect": {"roi": "frame"},
}


def make(**changes):
    raw = copy.deepcopy(BASE)
    for table, values in changes.items():
        raw.setdefault(table, {}).update(values)
    return config_from_dict(raw)


@pytest.fixture(scope="module")
def config():
    return make()


@pytest.fixture(scope="module")
def serial(config, tmp_path_factory):
    path = tmp_path_factory.mktemp("serial") / "serial.zarr"
    return run_sweep(config, path, workers=0, progress=False).load()


def assert_same(a, b):
    """Identical values, coordinates and attributes; the git revision is left out because other
    commits may land in this checkout while the tests run."""
    a, b = a.copy(), b.copy()
    assert a.attrs.pop("git_revision") and b.attrs.pop("git_revision")
    xr.testing.assert_identical(a, b)


def _raw(**changes):
    raw = copy.deepcopy(BASE)
    for table, values in changes.items():
        raw[table] = values
    return raw


@pytest.mark.parametrize("raw, name", [
    (_raw(extra={"a": 1}), "config.extra"),
    (_raw(axes={"exposure_ms": [1, 2]}), "exposure_ms"),
    (_raw(axes={"exposure_s": ["1ms"]}), "axes.exposure_s"),
    (_raw(axes={"exposure_s": []}), "axes.exposure_s"),
    (_raw(axes={"duty": [0.5, 1.5]}), "axes.duty"),
    (_raw(axes={"exposure_s": [1e-3, 0.5]}), "exposure_s"),
    (_raw(axes={"frequency_hz": [300, 5000]}), "frequency_hz"),
    (_raw(axes={"iso": {"start": 100, "stop": 400}}), "axes.iso"),
    (_raw(axes={"seed": [1, 1]}), "axes.seed"),
    (_raw(fixed={"spp": 0}), "fixed.spp"),
    (_raw(fixed={"bayer": 1}), "fixed.bayer"),
    (_raw(axes={"bayer": {"start": 0, "stop": 1, "num": 2}}), "axes.bayer"),
    (_raw(detect={"roi": "everything"}), "detect.roi"),
])
def test_bad_configs_fail_with_one_line_errors(raw, name, tmp_path):
    with pytest.raises(ParameterError) as err:
        config_from_dict(raw)
    assert err.value.name == name
    assert "\n" not in str(err.value)


def test_bad_sweep_keys_scene_led_and_metrics():
    raw = copy.deepcopy(BASE)
    raw["sweep"]["metrics"] = ["snr_db", "fun"]
    with pytest.raises(ParameterError, match="sweep.metrics"):
        config_from_dict(raw)
    raw = copy.deepcopy(BASE)
    raw["sweep"]["led"] = "A"
    with pytest.raises(ParameterError, match="sweep.led"):
        config_from_dict(raw)
    raw = copy.deepcopy(BASE)
    raw["sweep"]["scene"] = "nowhere"
    with pytest.raises(ParameterError, match="scene"):
        config_from_dict(raw)
    raw = copy.deepcopy(BASE)
    raw["sweep"]["exposure"] = 1
    with pytest.raises(ParameterError, match="sweep.exposure"):
        config_from_dict(raw)


def test_cli_rejects_bad_config_before_any_work(tmp_path):
    cfg = tmp_path / "bad.toml"
    cfg.write_text('[sweep]\nscene = "wall"\n[axes]\nexposure_s = []\n')
    out = tmp_path / "r.zarr"
    res = subprocess.run([sys.executable, "-m", "vlcsim.cli", "sweep", str(cfg), "--out",
                          str(out)], capture_output=True, text=True)
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "axes.exposure_s" in res.stderr
    assert not out.exists()


def test_ranges_and_axis_order():
    cfg = make(axes={"frequency_hz": {"start": 200, "stop": 600, "num": 3},
                     "exposure_s": {"start": 1e-4, "stop": 1e-2, "num": 3, "log": True},
                     "seed": {"start": 0, "stop": 3, "step": 1}})
    assert cfg.axes["frequency_hz"] == [200.0, 400.0, 600.0]
    np.testing.assert_allclose(cfg.axes["exposure_s"], [1e-4, 1e-3, 1e-2])
    assert cfg.axes["seed"] == [0, 1, 2]
    assert cfg.shape == (3, 3, 3) and cfg.size == 27


def test_store_layout_units_and_provenance(serial, config):
    assert dict(serial.sizes) == {"frequency_hz": 3, "exposure_s": 2}
    assert serial["done"].values.all()
    for m in config.metrics:
        assert serial[m].encoding["chunks"] == (1, 1)
    assert serial["snr_db"].attrs["units"] == "dB"
    assert serial["exposure_s"].attrs["units"] == "s"
    for key in ("vlcsim_version", "mitsuba_version", "variant", "git_revision", "seed", "config"):
        assert key in serial.attrs
    assert json.loads(serial.attrs["config"])["axes"]["frequency_hz"] == [300.0, 500.0, 700.0]
    seeds = serial["noise_seed"].values
    assert len(np.unique(seeds)) == seeds.size  # every point its own noise


def test_sweep_equals_points_computed_one_by_one(serial, config):
    for index in [(0, 0), (2, 1)]:
        single = compute_point(config, index)
        for m in config.metrics:
            assert single[m] == serial[m].values[index] or (
                np.isnan(single[m]) and np.isnan(serial[m].values[index])), m


def test_metrics_follow_the_closed_form(serial):
    """Tone depth of the noise-free frame = (4/π)|sinc(f·τ_exp)| for a 50% square wave on a wall
    lit only by the tag; the null at f·τ_exp = 1 (500 Hz × 2 ms) is undetectable."""
    f = serial["frequency_hz"].values[:, None]
    t = serial["exposure_s"].values[None, :]
    model = 4 / np.pi * np.abs(np.sinc(f * t))
    np.testing.assert_allclose(serial["contrast_model"].values, model, rtol=1e-9, atol=1e-12)
    strong = model > 0.2
    np.testing.assert_allclose(serial["contrast_radiance"].values[strong], model[strong],
                               rtol=0.1)
    assert serial["detected"].values[:, 0].all()  # short exposure: every tag found
    null = serial.sel(frequency_hz=500.0, exposure_s=2e-3)
    assert null["detected"] == 0 and null["contrast_radiance"] < 0.05
    assert (serial["snr_db"].values[:, 0] > 20).all()


def test_local_processes_match_serial(serial, config, tmp_path):
    local = run_sweep(config, tmp_path / "local.zarr", workers=2, progress=False).load()
    assert_same(local, serial)


def test_local_workers_never_import_mitsuba(serial, config):
    """Local runs render in this process; a worker computes points with numpy/OpenCV only."""
    from vlcsim.sweep import plan, run_points
    from vlcsim.sweep.executors import LocalExecutor
    from vlcsim.sweep.pipeline import prepare_group

    executor = LocalExecutor(1)
    try:
        ((params, indices),) = plan(config, [(2, 0)]).values()
        handle = executor.share(executor.render(prepare_group, config, params))
        [(index, metrics, _)] = executor.submit(run_points, config, handle, indices).result()
        loaded = executor.submit(eval, "[m for m in ('mitsuba', 'drjit') "
                                       "if m in __import__('sys').modules]").result()
    finally:
        executor.close()
    assert index == (2, 0) and loaded == []
    assert metrics == {m: float(serial[m].values[index]) for m in config.metrics}


def test_bayer_sensor_option_reaches_the_sensor(tmp_path):
    """``bayer`` (a sensor-level switch): the stored contrast is the tone depth of the raw
    mosaic from apply_sensor(bayer=True); both modes see the same |sinc| band contrast."""
    from vlcsim.sensor import apply_sensor
    from vlcsim.sweep.metrics import tone_depth
    from vlcsim.sweep.pipeline import compose_point, noise_seed, prepare_group, render_params

    cfg = make(axes={"frequency_hz": [300.0], "exposure_s": [1e-4], "bayer": [False, True]})
    ds = run_sweep(cfg, tmp_path / "bayer.zarr", workers=0, progress=False).load()
    assert ds["bayer"].values.tolist() == [False, True]
    setup = prepare_group(cfg, render_params(cfg, cfg.point((0, 0, 1))))
    values = {}
    for bayer in (False, True):
        point = cfg.point((0, 0, int(bayer)))
        camera, timing, waveforms, radiance = compose_point(cfg, setup, point)
        s = apply_sensor(radiance, camera=camera, exposure_s=timing.exposure_s, iso=100,
                         seed=noise_seed(cfg, point), bayer=bayer)
        assert s.raw_dn.ndim == (2 if bayer else 3)
        values[bayer] = tone_depth(s.raw_dn, frequency_hz=300.0, row_time_s=camera.row_time_s,
                                   offset=s.black_level_dn)
        assert float(ds["contrast"].values[0, 0, int(bayer)]) == values[bayer]
    model = float(ds["contrast_model"].values[0, 0, 0])
    np.testing.assert_allclose([values[False], values[True]], model, rtol=0.1)
    assert values[False] != values[True]


def test_dask_local_cluster_matches_local(serial, config, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        ds = run_sweep(config, tmp_path / "dask.zarr", scheduler=cluster.scheduler_address,
                       progress=False).load()
    assert_same(ds, serial)


def test_interrupted_sweep_resumes_to_identical_store(serial, config, tmp_path):
    out = tmp_path / "resume.zarr"
    seen = []

    def stop_after_two(index, metrics):
        seen.append(index)
        if len(seen) == 2:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(config, out, workers=0, progress=False, on_point=stop_after_two)
    partial = xr.open_zarr(out)
    # Points are stored a task (one or more points) at a time, before they are reported: the
    # interrupted run keeps at least the two reported points, and never all of them.
    stored = int(partial["done"].sum())
    assert 2 <= stored < config.size
    assert np.isnan(partial["snr_db"].values).sum() == config.size - stored
    recomputed = []
    with pytest.raises(ParameterError, match="out"):
        run_sweep(config, out, workers=0, progress=False)
    ds = run_sweep(config, out, workers=0, progress=False, resume=True,
                   on_point=lambda i, m: recomputed.append(i)).load()
    assert len(recomputed) == config.size - stored and not set(recomputed) & set(seen)
    assert_same(ds, serial)
    other = make(fixed={"iso": 200})
    with pytest.raises(ParameterError, match="same config"):
        run_sweep(other, out, workers=0, progress=False, resume=True)


def test_killed_cli_sweep_resumes(tmp_path):
    """SIGKILL a running ``vlcsim sweep`` after some points are stored, then --resume."""
    import zarr

    raw = copy.deepcopy(BASE)
    raw["axes"] = {"seed": list(range(120))}
    raw["sweep"]["metrics"] = ["snr_db"]
    lines = ["[sweep]"] + [f"{k} = {json.dumps(v)}" for k, v in raw["sweep"].items()]
    lines += ["[fixed]", "spp = 4", "iso = 100", "[axes]", f"seed = {raw['axes']['seed']}",
              "[detect]", 'roi = "frame"']
    cfg = tmp_path / "kill.toml"
    cfg.write_text("\n".join(lines) + "\n")
    out = tmp_path / "kill.zarr"
    cmd = [sys.executable, "-m", "vlcsim.cli", "sweep", str(cfg), "--out", str(out),
           "--workers", "0", "--no-progress"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    done = 0
    while proc.poll() is None:
        time.sleep(0.05)
        try:
            done = int(np.asarray(zarr.open_group(str(out), mode="r")["done"][...]).sum())
        except (FileNotFoundError, KeyError, ValueError):
            continue
        if done >= 5:
            os.kill(proc.pid, signal.SIGKILL)
            break
    proc.wait()
    assert 5 <= done < 120, "the sweep finished before it could be killed"
    res = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    resumed = xr.open_zarr(out).load()
    full = run_sweep(config_from_dict(_as_dict(cfg)), tmp_path / "full.zarr", workers=0,
                     progress=False).load()
    assert_same(resumed, full)


def _as_dict(path):
    import tomllib

    return tomllib.loads(path.read_text())


def test_pose_axis_gives_position_error(tmp_path):
    """Office ceiling, camera moved: four LEDs detected, the PnP fix lands near the true pose."""
    cfg = config_from_dict({
        "sweep": {"scene": "office", "camera": "generic640", "width": 640, "height": 480,
                  "led": "A", "seed": 2},
        "fixed": {"spp": 4, "exposure_s": 1e-4},
        "axes": {"camera_dx_m": [0.0, 0.1]},
    })
    assert "position_error_m" in cfg.metrics
    ds = run_sweep(cfg, tmp_path / "pose.zarr", workers=0, progress=False).load()
    assert (ds["detection_rate"].values == 1).all()
    assert np.all(ds["position_error_m"].values < 0.1)


def test_plots_write_heatmaps_and_frequency_response(serial, tmp_path):
    from vlcsim.cli import main
    from vlcsim.plots import plot_result

    paths = plot_result(serial, tmp_path, prefix="t")
    names = sorted(p.name for p in paths)
    assert "t_snr_db_heatmap.png" in names and "t_frequency_response.png" in names
    from vlcsim.io import read_image

    assert read_image(tmp_path / "t_snr_db_heatmap.png").shape[:2] == (480, 640)
    assert main(["plot", str(tmp_path / "missing.zarr")]) == 2
