"""``vlcsim calibrate-readout``: τ_row from photos of known tags, written into a camera file."""

import json

import numpy as np
import pytest

from vlcsim.camera import camera_from_dict, get_preset
from vlcsim.cli import main
from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8
from vlcsim.io import write_png
from vlcsim.waveforms import Square

FREQS = [950.0, 1330.0, 1700.0, 2100.0, 2600.0, 3200.0]  # ≥ 5 periods over a 150-row blob


def _photos(tmp_path, cam, roi):
    paths = []
    for i, f in enumerate(FREQS):
        w = Square(f, phase_rad=0.4 * i)
        if roi == "frame":
            img = band_frame(cam, wall_waveform=w, wall_level=0.5, ambient=0.1,
                             noise_sigma=0.003, exposure_s=1e-4, seed=i)
        else:
            img = band_frame(cam, leds=[DiscLed((160, 120), 90, w)], ambient=0.05,
                             noise_sigma=0.003, exposure_s=1e-4, seed=i)
        paths.append(tmp_path / f"tag{i}.png")
        write_png(paths[-1], np.stack([to_uint8(img, white=1.0)] * 3, axis=-1))
    return paths


@pytest.mark.parametrize("roi", ["frame", "blobs"])
def test_measured_row_time_is_written_into_the_camera_file(tmp_path, capsys, roi):
    # The user's phone: a 320×240 sensor read at 37.5 µs per row; its file says 30 µs.
    true = camera_from_dict({"size": [320, 240], "K": [[300, 0, 159.5], [0, 300, 119.5], [0, 0, 1]],
                             "row_time_s": 37.5e-6, "exposure_s": 1e-4}, name="myphone")
    path = true.__class__(**{**true.__dict__, "row_time_s": 30e-6}).to_file(tmp_path / "my.toml")
    photos = _photos(tmp_path, true, roi)
    out = tmp_path / "calibrated.toml"
    assert main(["calibrate-readout", *map(str, photos), "--frequencies-hz",
                 ",".join(map(str, FREQS)), "--camera", str(path), "--roi", roi, "--out",
                 str(out), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["row_time_s"] == pytest.approx(37.5e-6, rel=2e-3)
    cam = get_preset(str(out))
    assert cam.row_time_s == res["row_time_s"]
    assert (cam.fx_px, cam.width, cam.exposure_s) == (300.0, 320, 1e-4)  # the rest is kept


def test_binned_photos_give_the_native_row_time_and_errors(tmp_path, capsys):
    full = get_preset("iphone6")
    binned = full.scaled(320)  # τ_row 12.65 µs × 2448/240
    photos = _photos(tmp_path, binned, "frame")
    assert main(["calibrate-readout", *map(str, photos), "--frequencies-hz",
                 ",".join(map(str, FREQS)), "--camera", "iphone6", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["row_time_s"] == pytest.approx(full.row_time_s, rel=2e-3)
    assert res["image_row_time_s"] == pytest.approx(binned.row_time_s, rel=2e-3)
    assert main(["calibrate-readout", *map(str, photos), "--frequencies-hz", "300,600",
                 "--camera", "iphone6"]) == 2
    assert "one frequency per image" in capsys.readouterr().err
    assert main(["calibrate-readout", *map(str, photos), "--frequencies-hz",
                 ",".join(map(str, FREQS)), "--camera", "iphone6", "--out",
                 str(tmp_path / "cam.yaml")]) == 2
    assert capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "cam.yaml").exists()
