"""Sweep configs: one-line errors naming the key, strict TOML types, sizes bounded up front."""

from __future__ import annotations

import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.sweep import config_from_dict
from vlcsim.sweep.config import MAX_POINTS


@pytest.mark.parametrize("tables, name", [
    ({"extra": {"a": 1}}, "config.extra"),
    ({"axes": {"exposure_ms": [1, 2]}}, "exposure_ms"),
    ({"axes": {"exposure_s": ["1ms"]}}, "axes.exposure_s"),
    ({"axes": {"exposure_s": []}}, "axes.exposure_s"),
    ({"axes": {"duty": [0.5, 1.5]}}, "axes.duty"),
    ({"axes": {"exposure_s": [1e-3, 0.5]}}, "exposure_s"),
    ({"axes": {"frequency_hz": [300, 5000]}}, "frequency_hz"),
    ({"axes": {"iso": {"start": 100, "stop": 400}}}, "axes.iso"),
    ({"axes": {"seed": [1, 1]}}, "axes.seed"),
    ({"fixed": {"spp": 0}}, "fixed.spp"),
    ({"fixed": {"bayer": 1}}, "fixed.bayer"),
    ({"axes": {"bayer": {"start": 0, "stop": 1, "num": 2}}}, "axes.bayer"),
    ({"detect": {"roi": "everything"}}, "detect.roi"),
    # hostile inputs: strict types, sizes and ranges
    ({"axes": {"exposure_s": {"start": 1e-4, "stop": 1e-3, "num": 3, "log": "no"}}},
     "axes.exposure_s.log"),
    ({"axes": {"frequency_hz": {"start": 100, "stop": 700, "step": 1e-9}}}, "axes.frequency_hz.step"),
    ({"fixed": {"spp": 1000000}}, "fixed.spp"),
    ({"fixed": {"seed": 1e20}}, "fixed.seed"),
    ({"fixed": {"ambient_scale": 1e308}}, "fixed.ambient_scale"),
    ({"fixed": {"spp": "4"}}, "fixed.spp"),
])
def test_bad_configs_fail_with_one_line_errors(raw_config, tables, name):
    with pytest.raises(ParameterError) as err:
        config_from_dict(raw_config(**tables))
    assert err.value.name == name
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("key, value, name", [
    ("width", "80", "sweep.width"), ("seed", True, "sweep.seed"), ("camera", ["x"], "sweep.camera"),
    ("metrics", ["snr_db", "fun"], "sweep.metrics"), ("led", "A", "sweep.led"),
    ("scene", "nowhere", "scene"), ("exposure", 1, "sweep.exposure"), ("name", "../x", "sweep.name"),
    ("width", 20000, "sweep.width"),
])
def test_bad_sweep_keys(raw_config, key, value, name):
    raw = raw_config()
    raw["sweep"][key] = value
    if key == "width":
        raw["sweep"].pop("height")
    with pytest.raises(ParameterError) as err:
        config_from_dict(raw)
    assert err.value.name == name


def test_scene_without_a_modulated_led_is_refused(raw_config, tmp_path):
    """Checked when the config is read, not in a worker (which used to break the pool)."""
    from vlcsim.scene import scene_path

    xml = scene_path("wall_plain").read_text()
    assert 'name="waveform"' in xml
    path = tmp_path / "steady.xml"
    steady = xml.replace('value="square"', 'value="constant"')
    for line in ('<float name="frequency_hz" value="800"/>', '<float name="duty" value="0.5"/>',
                 '<float name="phase_rad" value="0.0"/>'):
        steady = steady.replace(line, "")
    path.write_text(steady)
    raw = raw_config(axes={"exposure_s": [1e-4]})
    raw["sweep"]["scene"] = str(path)
    with pytest.raises(ParameterError, match="modulated LED") as err:
        config_from_dict(raw)
    assert err.value.name == "sweep.scene"


def test_point_count_bounded(raw_config):
    """Refused before any allocation: at most MAX_POINTS (10⁷) points; 10⁶ points are fine now
    that a store chunk holds many points."""
    raw = raw_config(fixed={"spp": 4}, axes={"seed": {"start": 0, "stop": 10**6, "step": 1},
                                             "iso": {"start": 100, "stop": 200, "num": 11}})
    with pytest.raises(ParameterError, match="at most 10000000 points") as err:
        config_from_dict(raw)
    assert err.value.name == "axes" and MAX_POINTS == 10**7
    raw["axes"]["iso"]["num"] = 1
    assert config_from_dict(raw).size == 10**6


def test_ranges_axis_order_and_group_count(make, raw_config):
    cfg = make(axes={"frequency_hz": {"start": 200, "stop": 600, "num": 3},
                     "exposure_s": {"start": 1e-4, "stop": 1e-2, "num": 3, "log": True},
                     "seed": {"start": 0, "stop": 3, "step": 1}})
    assert cfg.axes["frequency_hz"] == [200.0, 400.0, 600.0]
    np.testing.assert_allclose(cfg.axes["exposure_s"], [1e-4, 1e-3, 1e-2], rtol=1e-12)
    assert cfg.axes["seed"] == [0, 1, 2]
    assert cfg.shape == (3, 3, 3) and cfg.size == 27 and cfg.group_count == 1
    two = config_from_dict(raw_config(fixed={}, axes={"spp": [2, 4], "camera_dx_m": [0.0, 0.1, 0.2],
                                                      "iso": [100, 200]}))
    assert two.render_axes == ("spp", "camera_dx_m") and two.group_count == 6


@pytest.mark.parametrize(("table", "value", "name"), [
    ("fixed", 50, "fixed.iso"), ("axes", [100, 12800], "axes.iso")])
def test_iso_outside_the_camera_range_is_refused(raw_config, table, value, name):
    """generic640 has ISO 100–6400 (CameraPreset.check_iso): refused at validation (--check)."""
    raw = raw_config(fixed={"spp": 4}, axes={"exposure_s": [1e-4]})
    raw[table]["iso"] = value
    with pytest.raises(ParameterError, match=r"\[100, 6400\]") as err:
        config_from_dict(raw)
    assert err.value.name == name
