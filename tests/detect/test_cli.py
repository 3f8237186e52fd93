"""``vlcsim detect``: the JSON contract, the table and one-line errors with exit status 2."""

import json

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.cli import main
from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8
from vlcsim.io import write_png
from vlcsim.waveforms import Square


@pytest.fixture(scope="module")
def frame_png(tmp_path_factory):
    cam = get_preset("iphone6").scaled(320, 240)
    # 500 Hz is 15.5 rows a period here: the 68-row disc shows 4.4 of them, above the one main
    # lobe (4 cycles for Hann) the detector needs to tell a tag from the blob's own shape.
    leds = [DiscLed((80, 70), 34, Square(500.0)), DiscLed((230, 160), 26, Square(1000.0, 0.5, 1.0))]
    img = to_uint8(band_frame(cam, leds=leds, exposure_s=1e-4, ambient=0.03, noise_sigma=0.01),
                   white=1.0)
    path = tmp_path_factory.mktemp("detect") / "frame.png"
    write_png(path, np.stack([img] * 3, axis=-1))
    return path


def test_json_contract(frame_png, capsys):
    assert main(["detect", str(frame_png), "--camera", "iphone6", "--candidates-hz",
                 "500,1000,1500", "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)  # stdout is exactly one JSON document
    assert out["width"] == 320 and out["readout_axis"] == 0
    assert out["geometry"] == "binned" and out["background_method"] == "none"
    assert out["row_time_s"] == pytest.approx(12.65e-6 * 2448 / 240)
    dets = sorted(out["detections"], key=lambda d: d["frequency_hz"])
    assert [d["frequency_hz"] for d in dets] == [500.0, 1000.0]
    assert dets[0]["centroid_px"] == pytest.approx([80, 70], abs=0.3)
    assert dets[1]["centroid_px"] == pytest.approx([230, 160], abs=0.3)
    assert all(d["snr_db"] >= 14 and d["background_method"] == "none" for d in dets)
    assert "SNR dB" in captured.err  # the table goes to stderr


def test_table_on_stdout_without_json(frame_png, capsys):
    assert main(["detect", str(frame_png), "--camera", "iphone6", "--candidates-hz",
                 "500,1000"]) == 0
    captured = capsys.readouterr()
    assert "SNR dB" in captured.out and "binned" in captured.out and captured.err == ""


def test_errors_are_one_line_with_status_2(tmp_path, frame_png, capsys):
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image")
    square = tmp_path / "square.png"
    write_png(square, np.zeros((50, 50), np.uint8))
    cases = [[str(tmp_path / "missing.png")], [str(empty)], [str(junk)], [str(square)],
             [str(frame_png), "--candidates-hz", "abc"],
             [str(frame_png), "--candidates-hz", "1e6"]]
    for extra in cases:
        capsys.readouterr()
        assert main(["detect", *extra, "--camera", "iphone6"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("vlcsim detect: error:") and "\n" not in err


def test_check_plan_flags_the_harmonic_plan(capsys):
    # The office at 640×480 (45-row blobs): 3·1400 = 4200 Hz, 5·1400 = 7000 Hz.
    assert main(["detect", "--check-plan", "--camera", "iphone6", "--width", "640",
                 "--candidates-hz", "1400,4200,7000", "--samples", "45", "--exposure-s", "1e-4",
                 "--json"]) == 0
    captured = capsys.readouterr()
    out = json.loads(captured.out)
    assert out["safe"] is False and out["samples"] == 45
    pairs = {(c["a"], c["order"], c["b"]) for c in out["conflicts"]}
    assert {(0, 3, 1), (0, 5, 2)} <= pairs
    assert "harmonic 3 of 0 (1400 Hz)" in captured.err
    assert main(["detect", "--check-plan", "--camera", "iphone6"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
