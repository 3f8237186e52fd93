"""The per-point pipeline: basis reuse equals point-by-point, the bayer switch reaches the sensor,
a pose axis gives PnP position errors."""

from __future__ import annotations

import numpy as np
import pytest

from vlcsim.sweep import compute_point, config_from_dict, run_sweep


@pytest.mark.slow
def test_sweep_equals_points_computed_one_by_one(serial, config):
    for index in [(0, 0), (2, 1)]:
        single = compute_point(config, index)
        for m in config.metrics:
            assert single[m] == serial[m].values[index] or (
                np.isnan(single[m]) and np.isnan(serial[m].values[index])), m


@pytest.mark.slow
def test_bayer_sensor_option_reaches_the_sensor(tmp_path, make):
    """``bayer`` (a sensor-level switch): the stored contrast is the tone depth of the raw
    mosaic from apply_sensor(bayer=True); both modes see the band contrast of the model."""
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
    np.testing.assert_allclose([values[False], values[True]], model, rtol=0.05)
    assert values[False] != values[True]


@pytest.mark.slow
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
    print("position errors", ds["position_error_m"].values)
    assert np.all(ds["position_error_m"].values < 0.02)


def test_scaled_preset_points_use_the_render_row_means(config):
    """80×60 generic640 bins 8 native rows per row: a point's LED weights are render's
    ``row_means`` (sub-row means), not one window per row, so the point equals the render."""
    from vlcsim.render import compose, row_means
    from vlcsim.render.binning import sub_rows
    from vlcsim.sweep.pipeline import compose_point, load_cached_scene, prepare_group, render_params

    point = config.point((0, 0))  # 300 Hz, 0.1 ms: a row spans 0.56 ms of sub-row starts
    params = render_params(config, point)
    setup = prepare_group(config, params)
    scene = load_cached_scene(params["scene"], setup.camera, params["spp"], config.max_depth)
    camera, timing, waveforms, radiance = compose_point(config, setup, point)
    assert sub_rows(camera) == 8
    expected = compose(setup.basis, row_means(scene, timing, waveforms))
    np.testing.assert_array_equal(radiance, expected)
    windows = timing.row_windows()
    plain = {k: w.mean(windows[:, 0], windows[:, 1]) for k, w in waveforms.items()}
    assert np.abs(compose(setup.basis, plain) - radiance).max() > 1e-3 * radiance.max()
