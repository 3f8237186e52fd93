"""Hostile inputs to ``vlcsim detect``: one line on stderr, exit status 2, nothing on stdout."""

import json
import shlex
import struct
import subprocess
import sys
import zlib

import cv2
import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.cli import main
from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8
from vlcsim.io import write_png
from vlcsim.waveforms import Square


@pytest.fixture(scope="module")
def frame(tmp_path_factory):
    cam = get_preset("iphone6").scaled(160, 120)
    img = to_uint8(band_frame(cam, leds=[DiscLed((60, 50), 20, Square(500.0))], exposure_s=1e-4,
                              ambient=0.05, noise_sigma=0.01), white=1.0)
    path = tmp_path_factory.mktemp("hostile") / "frame.png"
    write_png(path, img)
    return path, img


def _refused(capsys, argv, *needles):
    capsys.readouterr()
    assert main(argv) == 2
    out = capsys.readouterr()
    err = out.err.strip()
    assert out.out == ""
    assert err.startswith("vlcsim detect: error:") and "\n" not in err, err
    for needle in needles:
        assert needle in err, err
    return err


def _png_with_header(path, width, height):
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)  # 8-bit RGB
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
    return path


def test_huge_header_is_refused_before_decoding(tmp_path, capsys):
    # 57 bytes on disk, 3.6 GB of pixels once decoded: refused from the header alone.
    big = _png_with_header(tmp_path / "big.png", 40000, 30000)
    assert big.stat().st_size < 100
    _refused(capsys, ["detect", str(big), "--camera", "iphone6"], "image=", "GiB decoded")
    # Under Pillow's own bomb limit, our memory bound still applies (12000² RGB: 2.0 GiB).
    big2 = _png_with_header(tmp_path / "big2.png", 12000, 12000)
    _refused(capsys, ["detect", str(big2), "--camera", "iphone6"], "header says 12000×12000")


def test_ecc_that_does_not_converge_is_a_parameter_error(tmp_path, frame, capsys):
    path, img = frame
    flat = tmp_path / "flat.png"
    write_png(flat, np.full_like(img, 120))  # no texture: ECC cannot register it
    _refused(capsys, ["detect", str(path), "--camera", "iphone6", "--background", str(flat),
                      "--align", "euclidean"], "align='euclidean'", "OpenCV")


def test_nan_pixels_are_refused_with_their_count(tmp_path, frame, capsys):
    _, img = frame
    f = img.astype(np.float32)
    f[5, 7] = np.nan
    tif = tmp_path / "nan.tiff"
    assert cv2.imwrite(str(tif), f)
    _refused(capsys, ["detect", str(tif), "--camera", "iphone6"], "1 NaN or infinite pixel(s)")


@pytest.mark.parametrize(("extra", "needle"), [
    (["--crop-px", "1,2"], "--crop-px"),
    (["--crop-px", "0,0,-5,4"], "--crop-px"),
    (["--crop-px", "3200,2400,160,120"], "crop_px"),  # outside the 3264×2448 frame
    (["--crop-px", "0,0,100,100"], "crop_px"),  # not the image's size
    (["--background-method", "division"], "background_method='division'"),  # no background
    (["--candidates-hz", "1e9"], "row Nyquist"),
])
def test_bad_options_are_one_line(frame, capsys, extra, needle):
    _refused(capsys, ["detect", str(frame[0]), "--camera", "iphone6", *extra], needle)


def test_background_of_another_size(tmp_path, frame, capsys):
    other = tmp_path / "other.png"
    write_png(other, np.full((60, 80), 100, np.uint8))
    _refused(capsys, ["detect", str(frame[0]), "--camera", "iphone6", "--background", str(other)],
             "background=")


@pytest.mark.slow
def test_json_is_the_only_stdout_and_survives_a_closed_pipe(frame):
    cmd = [sys.executable, "-m", "vlcsim.cli", "detect", str(frame[0]), "--camera", "iphone6",
           "--candidates-hz", "500,1000", "--json"]
    full = subprocess.run(cmd, capture_output=True, text=True, check=True)
    doc = json.loads(full.stdout)  # exactly one JSON document
    assert [d["frequency_hz"] for d in doc["detections"]] == [500.0]
    assert "SNR dB" in full.stderr
    piped = subprocess.run(shlex.join(cmd) + " | head -1", shell=True, capture_output=True,
                           text=True)
    assert json.loads(piped.stdout) == doc
    assert "Traceback" not in piped.stderr and "BrokenPipe" not in piped.stderr
