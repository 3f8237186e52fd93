"""Camera presets: intrinsics, timing and sensor parameters; scaling and cropping."""

import dataclasses

import numpy as np
import pytest

from vlcsim.camera import PRESETS, CameraPreset, get_preset
from vlcsim.errors import ParameterError


def test_presets_of_the_issue():
    iphone = get_preset("iphone6")
    assert (iphone.width, iphone.height, iphone.row_time_s) == (3264, 2448, 12.65e-6)
    pixel = get_preset("pixel4")
    assert {pixel.width, pixel.height} == {3024, 4032}
    assert pixel.pixel_pitch_m == 1.4e-6 and pixel.base_iso == 55 and pixel.bit_depth == 10
    assert pixel.black_level_dn == 64 and pixel.full_well_e == 6000 and pixel.read_noise_e == 5
    assert pixel.prnu == 0.007
    # ISETCam: K = white level / well capacity at analog gain 1 (ISO 55), set explicitly
    assert pixel.gain_dn_per_e(55) == pytest.approx(1023 / 6000)
    assert pixel.unity_gain_iso == pytest.approx(55 * 6000 / 1023)
    lumia = get_preset("lumia1020")
    assert (lumia.width, lumia.height, lumia.fx_px) == (7712, 4352, 5620.0)
    assert 1 / lumia.row_time_s == pytest.approx(47.54e3)
    generic = get_preset("generic640")
    assert (generic.width, generic.height) == (640, 480)
    for p in PRESETS.values():
        assert p.source
        assert p.exposure_s < p.frame_period_s


def test_gain_scales_with_iso_and_saturation_is_the_first_clip():
    cam = get_preset("iphone6")
    assert cam.gain_dn_per_e(2 * cam.base_iso) == pytest.approx(2 * cam.gain_dn_per_e(cam.base_iso))
    high = cam.saturation_capacity_e(1600)
    assert high == pytest.approx((cam.white_level_dn - cam.black_level_dn)
                                 / cam.gain_dn_per_e(1600))
    low = dataclasses.replace(cam, base_gain_dn_per_e=0.05).saturation_capacity_e(cam.base_iso)
    assert low == cam.full_well_e
    with pytest.raises(ParameterError, match="iso"):
        cam.gain_dn_per_e(-100)


def test_default_gain_maps_the_full_well_to_white_at_base_iso():
    for name in ("iphone6", "lumia1020", "generic640"):  # presets without an explicit K
        cam = get_preset(name)
        assert cam.base_gain_dn_per_e is None
        k = cam.gain_at_base_iso_dn_per_e
        assert k * cam.full_well_e + cam.black_level_dn == pytest.approx(cam.white_level_dn,
                                                                       rel=1e-12)
        assert cam.saturation_capacity_e(cam.base_iso) == pytest.approx(cam.full_well_e,
                                                                        rel=1e-12)
    # iPhone 6: (1023 − 64)/4500 DN/e-
    assert get_preset("iphone6").gain_at_base_iso_dn_per_e == pytest.approx(959 / 4500, rel=1e-15)


@pytest.mark.parametrize("name,low,high", [("iphone6", 32, 2112), ("lumia1020", 100, 4000),
                                           ("pixel4", 55, 6400), ("generic640", 100, 6400)])
def test_iso_is_bounded_to_the_presets_range(name, low, high):
    cam = get_preset(name)
    assert (cam.check_iso(low), cam.check_iso(high)) == (low, high)
    assert cam.scaled(cam.width // 8).max_iso == high
    for bad in (low * 0.99, high * 1.01, 1e300, float("nan"), "x"):
        with pytest.raises(ParameterError, match="iso") as err:
            cam.gain_dn_per_e(bad)
        assert "\n" not in str(err.value)


def test_scaled_keeps_fov_and_frame_period_and_bins_the_sensor():
    cam = get_preset("iphone6")
    s = cam.scaled(816)
    assert (s.width, s.height) == (816, 612)
    assert s.frame_period_s == pytest.approx(cam.frame_period_s)
    assert s.fov_x_deg == pytest.approx(cam.fov_x_deg, rel=1e-3)
    assert s.fov_y_deg == pytest.approx(cam.fov_y_deg, rel=1e-3)
    n = 16
    assert s.full_well_e == pytest.approx(n * cam.full_well_e)
    assert s.gain_at_base_iso_dn_per_e == pytest.approx(cam.gain_at_base_iso_dn_per_e / n)
    assert s.read_noise_e == pytest.approx(4 * cam.read_noise_e)
    assert s.pixel_area_m2 == pytest.approx(n * cam.pixel_area_m2)
    assert s.rolling_shutter().frame_period_s == pytest.approx(cam.frame_period_s)
    with pytest.raises(ParameterError):
        cam.scaled(816, 100)


def test_cropped_keeps_pixels_and_moves_principal_point():
    cam = get_preset("pixel4")
    c = cam.cropped(64, 48)
    assert (c.width, c.height) == (64, 48)
    assert c.row_time_s == cam.row_time_s and c.fx_px == cam.fx_px
    assert c.full_well_e == cam.full_well_e
    assert c.cx_px == pytest.approx((64 - 1) / 2) and c.cy_px == pytest.approx((48 - 1) / 2)
    with pytest.raises(ParameterError):
        cam.cropped(10_000, 48)


def test_to_dict_round_trips_and_camera_matrix():
    for p in PRESETS.values():
        d = p.to_dict()
        assert CameraPreset(**d) == dataclasses.replace(
            p, base_gain_dn_per_e=d["base_gain_dn_per_e"])
        k = p.camera_matrix
        np.testing.assert_allclose(k, [[p.fx_px, 0, p.cx_px], [0, p.fy_px, p.cy_px], [0, 0, 1]])


def test_get_preset_lists_names():
    with pytest.raises(ParameterError, match="iphone6"):
        get_preset("nokia3310")


def test_cameras_command_json_list(capsys):
    import json

    from vlcsim.cli import main

    assert main(["cameras", "--json"]) == 0
    captured = capsys.readouterr()
    listing = json.loads(captured.out)  # stdout is exactly one JSON document
    assert isinstance(listing, list) and len(captured.err.splitlines()) > len(listing)  # table
    by_name = {d["name"]: d for d in listing}
    assert set(by_name) == set(PRESETS)
    for name, d in by_name.items():
        p = PRESETS[name]
        assert (d["width"], d["height"], d["row_time_s"]) == (p.width, p.height, p.row_time_s)
        assert d["frame_period_s"] == pytest.approx(p.frame_period_s)


# --- Integration window: how a requested exposure becomes the rows' window (issue 21) ---

def _rounding(rule: str, **kw) -> CameraPreset:
    return dataclasses.replace(get_preset("generic640"), row_time_s=10e-6, exposure_rounding=rule,
                               **kw)


@pytest.mark.parametrize("rule, requested, window", [
    ("none", 28.5e-6, 28.5e-6), ("floor", 28.5e-6, 20e-6), ("nearest", 28.5e-6, 30e-6),
    ("nearest", 24.9e-6, 20e-6), ("nearest", 25e-6, 30e-6), ("floor", 30e-6, 30e-6),
    ("floor", 3e-6, 10e-6), ("nearest", 3e-6, 10e-6),  # at least one row
])
def test_integration_time_rounds_to_whole_rows(rule, requested, window):
    cam = _rounding(rule)
    assert cam.integration_time_s(requested) == pytest.approx(window, rel=1e-12)
    # idempotent: a window already whole rows stays that window
    assert cam.integration_time_s(cam.integration_time_s(requested)) == \
        pytest.approx(window, rel=1e-12)
    timing = cam.rolling_shutter(exposure_s=requested)
    assert timing.exposure_s == pytest.approx(window, rel=1e-12)
    assert timing.to_dict()["requested_exposure_s"] == requested


def test_whole_rows_follow_a_row_time_override_and_the_native_step():
    cam = _rounding("floor")
    assert cam.rolling_shutter(exposure_s=28.5e-6, row_time_s=7e-6).exposure_s == \
        pytest.approx(28e-6)
    assert _rounding("floor", exposure_step_s=4e-6).integration_time_s(28.5e-6) == \
        pytest.approx(28e-6)
    # a binned preset keeps integrating whole native rows (its own τ_row is 27 native rows)
    lumia = get_preset("lumia1020")
    small = lumia.scaled(160)
    assert small.exposure_step_s == lumia.row_time_s
    assert small.integration_time_s(60e-6) == pytest.approx(2 * lumia.row_time_s, rel=1e-12)
    assert lumia.cropped(64, 48).integration_time_s(60e-6) == lumia.integration_time_s(60e-6)
    # other cameras are unchanged: no step recorded, the request is the window
    assert get_preset("iphone6").scaled(160).exposure_step_s is None
    assert get_preset("iphone6").scaled(160).rolling_shutter(exposure_s=61e-6).exposure_s == 61e-6


def test_lumia1020_integrates_two_rows_at_its_exif_exposure():
    lumia = get_preset("lumia1020")
    assert lumia.exposure_s == 60e-6 and lumia.exposure_rounding == "floor"
    assert "band edges" in lumia.source
    assert lumia.integration_time_s() == 2 / 47.54e3  # 42.07 µs, bit for bit the twin's window
    assert lumia.integration_time_s() == pytest.approx(42.07e-6, abs=0.01e-6)
    assert {p.exposure_rounding for n, p in PRESETS.items() if n != "lumia1020"} == {"none"}


@pytest.mark.parametrize("changes, name", [
    ({"exposure_rounding": "ceil"}, "exposure_rounding"),
    ({"exposure_rounding": None}, "exposure_rounding"),
    ({"exposure_rounding": 1}, "exposure_rounding"),
    ({"exposure_step_s": 0.0}, "exposure_step_s"), ({"exposure_step_s": -1e-6}, "exposure_step_s"),
    ({"exposure_step_s": float("nan")}, "exposure_step_s"),
    ({"exposure_step_s": "1e-5"}, "exposure_step_s"),
])
def test_bad_exposure_rounding_is_refused(changes, name):
    with pytest.raises(ParameterError) as err:
        dataclasses.replace(get_preset("generic640"), **changes)
    assert err.value.name == name and "\n" not in str(err.value)


def test_camera_file_sets_the_rounding(tmp_path):
    from vlcsim.camera import load_camera

    path = tmp_path / "cam.toml"
    path.write_text('base = "generic640"\nexposure_rounding = "nearest"\n')
    cam = load_camera(path)
    assert cam.exposure_rounding == "nearest"
    assert cam.integration_time_s(1.6 * cam.row_time_s) == pytest.approx(2 * cam.row_time_s)
    assert load_camera(cam.to_file(tmp_path / "again.json")) == cam
    path.write_text('base = "generic640"\nexposure_rounding = "round"\n')
    with pytest.raises(ParameterError, match="exposure_rounding"):
        load_camera(path)


def test_sensor_integrates_the_cameras_window():
    from vlcsim.sensor import NoiseSwitches, apply_sensor

    crop = get_preset("lumia1020").cropped(16, 8)
    radiance = np.full((8, 16, 3), 0.01, np.float32)
    kw = dict(camera=crop, noise=NoiseSwitches.off(), output="linear", falloff=False)
    asked = apply_sensor(radiance, exposure_s=60e-6, **kw)
    window = apply_sensor(radiance, exposure_s=crop.integration_time_s(60e-6), **kw)
    assert asked.exposure_s == window.exposure_s == pytest.approx(42.07e-6, abs=0.01e-6)
    np.testing.assert_array_equal(asked.electrons, window.electrons)
    # a frame rendered for the request carries the window; either exposure is accepted with it
    from types import SimpleNamespace

    timing = crop.rolling_shutter(exposure_s=60e-6).to_dict()
    frame = SimpleNamespace(radiance=radiance, metadata={"timing": timing})
    for exposure in (None, 60e-6, timing["exposure_s"]):
        assert apply_sensor(frame, exposure_s=exposure, **kw).exposure_s == asked.exposure_s
    with pytest.raises(ParameterError, match="exposure_s"):
        apply_sensor(frame, exposure_s=70e-6, **kw)
