"""User cameras: camera files (TOML/JSON, OpenCV K and dist as-is) wherever a preset is accepted."""

import json

import numpy as np
import pytest

from vlcsim.camera import camera_from_dict, get_preset, load_camera
from vlcsim.errors import ParameterError

OPENCV = {"size": [640, 480], "K": [[600.5, 0.0, 321.25], [0.0, 598.0, 243.75], [0.0, 0.0, 1.0]],
          "dist": [[0.11, -0.25, 0.001, -0.002]], "row_time_s": 51.3e-6, "exposure_s": 2e-4,
          "base_iso": 50.0, "full_well_e": 8000.0, "isp": {"gamma": 2.2, "ccm": [[1, 0, 0]]}}


@pytest.mark.parametrize("suffix", [".toml", ".json"])
def test_camera_file_round_trip(tmp_path, suffix):
    cam = camera_from_dict(OPENCV, name="myphone")
    assert (cam.width, cam.height, cam.fx_px, cam.fy_px, cam.cx_px, cam.cy_px) == (
        640, 480, 600.5, 598.0, 321.25, 243.75)
    assert cam.distortion == (0.11, -0.25, 0.001, -0.002, 0.0)  # k3 = 0 added
    path = cam.to_file(tmp_path / f"myphone{suffix}")
    again = get_preset(str(path))
    assert again == cam and again.isp == cam.isp and again.to_dict() == cam.to_dict()
    np.testing.assert_array_equal(again.camera_matrix, np.array(OPENCV["K"]))
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # written atomically


def test_a_file_can_start_from_a_preset_and_errors_are_one_line(tmp_path):
    path = tmp_path / "lumia_measured.json"
    path.write_text(json.dumps({"base": "lumia1020", "row_time_s": 21.0e-6}))
    cam = load_camera(path)
    assert cam.name == "lumia_measured" and cam.row_time_s == 21.0e-6
    assert cam.fx_px == get_preset("lumia1020").fx_px
    for bad, match in [({"size": [640, 480]}, "fx_px"), ({**OPENCV, "K": [1, 2, 3]}, "K"),
                       ({**OPENCV, "dist": [1, 2, 3]}, "dist"), ({**OPENCV, "focal": 3}, "focal")]:
        with pytest.raises(ParameterError, match=match):
            camera_from_dict(bad)
    (tmp_path / "broken.toml").write_text("width = ")
    with pytest.raises(ParameterError, match="TOML"):
        get_preset(str(tmp_path / "broken.toml"))
    with pytest.raises(ParameterError, match="camera file"):
        get_preset("nosuchphone")


def test_cropped_at_an_offset():
    cam = get_preset("iphone6")
    crop = cam.cropped(160, 120, x0=1000, y0=700)
    assert (crop.cx_px, crop.cy_px) == (cam.cx_px - 1000, cam.cy_px - 700)
    assert crop.row_time_s == cam.row_time_s
    with pytest.raises(ParameterError, match="x0"):
        cam.cropped(160, 120, x0=cam.width - 100)


def test_file_values_reach_the_detector(tmp_path):
    # A synthetic frame made with the file's τ_row decodes its tag only with that τ_row.
    from vlcsim.detect import detect
    from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8
    from vlcsim.waveforms import Square

    cam = camera_from_dict(OPENCV, name="myphone")
    path = cam.to_file(tmp_path / "myphone.toml")
    img = to_uint8(band_frame(cam, leds=[DiscLed((300, 200), 60, Square(3000.0, phase_rad=0.3))],
                              exposure_s=1e-4, ambient=0.05), white=1.0)
    (d,) = detect(img, camera=str(path), candidates_hz=[1500.0, 3000.0, 4500.0])
    assert d.frequency_hz == 3000.0
    (free,) = detect(img, camera=str(path))
    assert free.frequency_hz == pytest.approx(3000.0, rel=5e-3)


def test_file_values_reach_the_renderer(tmp_path):
    pytest.importorskip("mitsuba")
    from vlcsim.scene import load_scene

    small = camera_from_dict({**OPENCV, "size": [160, 120], "K": [[150.0, 0, 70.0], [0, 140.0, 55.0],
                                                                  [0, 0, 1]], "dist": [0, 0, 0, 0]})
    path = small.to_file(tmp_path / "small.json")
    scene = load_scene("office", camera=get_preset(str(path)), spp=1)
    assert scene.camera == small
    # The scene's LEDs project through the file's K onto the rendered frame's sensor.
    from vlcsim.render import render
    frame = render(scene, exposure_s=1e-4, strategy="single-pass", spp=1)
    img = frame.radiance.mean(-1)
    led = next(x for x in scene.leds if x.led_id == "A")
    p = np.linalg.inv(scene.world_from_camera) @ np.r_[led.centre_m, 1.0]
    u, v = 150.0 * p[0] / p[2] + 70.0, 140.0 * p[1] / p[2] + 55.0
    assert img[int(round(v)), int(round(u))] > 5 * np.median(img)
