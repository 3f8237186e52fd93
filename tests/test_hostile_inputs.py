"""Hostile input files and values: each ends in one line on stderr naming the parameter, its value
and what is allowed, with exit status 2 (or a :class:`ParameterError` from the library) — never
a traceback, a silent accept, an unbounded read or a read that blocks.

Files go through :func:`vlcsim.io.input_file` / :func:`vlcsim.io.read_input` (regular files only,
a bound per kind), values through :func:`vlcsim.errors.check_value`.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import struct
import threading
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from vlcsim.cli import main
from vlcsim.errors import (
    ParameterError,
    check_int,
    check_non_negative,
    check_numbers,
    check_positive,
    check_range,
    check_value,
)
from vlcsim.io import MAX_IMAGE_BYTES, MAX_INPUT_BYTES, read_image, read_input, write_png

GOOD_CAMERA = {"size": [320, 240], "K": [[300, 0, 159.5], [0, 300, 119.5], [0, 0, 1]],
               "row_time_s": 37.5e-6, "exposure_s": 1e-4}
GOOD_MAP = ('[[led]]\nid = "a"\nfrequency_hz = 1000\nposition_m = [0, 0, 2]\n'
            '[[led]]\nid = "b"\nfrequency_hz = 1500\nposition_m = [1, 0, 2]\n')


def cli(capsys, *argv) -> tuple[int, str]:
    """``vlcsim ARGV``'s exit status and its only stderr line (there must be exactly one)."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as end:  # argparse's own errors
        code = end.code
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return code, lines[0]


def refused(capsys, *argv, says: tuple) -> str:
    """Exit status 2 and one line ``vlcsim CMD: error: NAME=…`` containing every part of ``says``."""
    code, line = cli(capsys, *argv)
    assert code == 2 and ": error: " in line, line
    for part in says:
        assert part in line, line
    return line


@contextlib.contextmanager
def fifo(path: Path):
    """A FIFO at ``path``. Nothing ever writes into it; a feeder opens and closes its write end
    whenever a reader waits, so that a loader that (wrongly) opens it gets EOF instead of
    blocking the test forever."""
    os.mkfifo(path)
    stop = threading.Event()

    def feed():
        while not stop.is_set():
            try:
                os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
            except OSError:  # ENXIO: no reader
                pass
            time.sleep(0.02)

    feeder = threading.Thread(target=feed, daemon=True)
    feeder.start()
    try:
        yield path
    finally:
        stop.set()
        feeder.join()


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def _camera_file(tmp_path, name="cam.toml", **changes) -> Path:
    import tomli_w

    values = {**GOOD_CAMERA, **changes}
    if "width" in changes:
        values.pop("size")
    path = tmp_path / name
    path.write_text(json.dumps(values) if name.endswith(".json") else tomli_w.dumps(values))
    return path


def _locate(tmp_path, *, camera="generic640", map_file=None, image=None, extra=()):
    """``vlcsim locate`` argv; the camera, the map, --gravity, then the image are checked in
    that order, so a hostile one is refused before the next is read."""
    map_file = map_file or _write(tmp_path / "good_map.toml", GOOD_MAP)
    image = image or (tmp_path / "no_image_needed.png")
    return ["locate", image, "--camera", camera, "--map", map_file, *extra]


# --------------------------------------------------------------------------- the file helper
KIND_ARGS = {
    # kind → how a command reads a file of that kind (the path goes where "{}" is)
    "camera": lambda tmp, p: _locate(tmp, camera=p),
    "map": lambda tmp, p: _locate(tmp, map_file=p),
    "image": lambda tmp, p: _locate(tmp, image=p),
    "config": lambda tmp, p: ["sweep", p, "--check"],
    "json": lambda tmp, p: ["render", "wall_plain", "--out", tmp / "f.exr",
                            "--world-from-camera", p],
}
NAMES = {"camera": "camera=", "map": "map=", "image": "image=", "config": "config=",
         "json": "--world-from-camera="}
SUFFIX = {"camera": ".toml", "map": ".toml", "image": ".png", "config": ".toml", "json": ".json"}


@pytest.mark.parametrize("kind", sorted(KIND_ARGS))
@pytest.mark.parametrize("what", ["device", "fifo", "folder"])
def test_only_regular_files_are_read(tmp_path, capsys, kind, what):
    """/dev/zero read whole never ends; a FIFO blocks forever; a folder is no file."""
    path = tmp_path / f"input{SUFFIX[kind]}"
    if what == "device":
        path.symlink_to("/dev/zero")
        expect = "not a device"
    elif what == "folder":
        path.mkdir()
        expect = "not a folder"
    else:
        expect = "not a FIFO"
    with fifo(path) if what == "fifo" else contextlib.nullcontext():
        refused(capsys, *KIND_ARGS[kind](tmp_path, path), says=(NAMES[kind] + repr(str(path)),
                                                                expect))


@pytest.mark.parametrize("kind", ["camera", "map", "config", "json", "image"])
def test_files_over_the_bound_of_their_kind_are_refused_unread(tmp_path, capsys, kind):
    """Refused from the file's size (``it has …``), before a byte is read."""
    path = tmp_path / f"big{SUFFIX[kind]}"
    with open(path, "wb") as f:  # sparse: no disk used
        f.truncate((MAX_IMAGE_BYTES if kind == "image" else MAX_INPUT_BYTES[kind]) + 1)
    refused(capsys, *KIND_ARGS[kind](tmp_path, path), says=(NAMES[kind], "at most", "(it has "))


def test_the_read_itself_is_bounded(monkeypatch):
    """A /proc file says it has 0 bytes and has more: the read stops at the bound."""
    from vlcsim import io

    monkeypatch.setitem(io.MAX_INPUT_BYTES, "config", 16)
    asked = []
    fdopen = os.fdopen

    class Recorded:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def read(self, size=-1):
            asked.append(size)
            return self.f.read(size)

    monkeypatch.setattr(io.os, "fdopen", lambda *a, **k: Recorded(fdopen(*a, **k)))
    with pytest.raises(ParameterError, match="at most 16 bytes") as err:
        read_input("/proc/self/status", kind="config")
    assert err.value.name == "config"
    assert asked == [17]  # one byte past the bound, however long the file turns out to be


@pytest.mark.parametrize("content, says", [
    (bytes(range(256)) * 8, "not UTF-8"),
    (b'name = "x"\n\x00\x00\x00', "NUL"),
])
@pytest.mark.parametrize("kind", ["camera", "map", "config"])
def test_binary_content_is_refused(tmp_path, capsys, kind, content, says):
    path = tmp_path / f"binary{SUFFIX[kind]}"
    path.write_bytes(content)
    refused(capsys, *KIND_ARGS[kind](tmp_path, path), says=(NAMES[kind], says))


@pytest.mark.parametrize("kind, name", [("camera", "cam.toml"), ("camera", "cam.json"),
                                        ("map", "map.toml"), ("config", "config.toml")])
def test_deeply_nested_files_are_refused(tmp_path, capsys, kind, name):
    """The parsers recurse per nesting level: 200 000 brackets overflow the stack."""
    path = tmp_path / name
    path.write_text(("x = " if name.endswith(".toml") else "") + "[" * 200_000)
    refused(capsys, *KIND_ARGS[kind](tmp_path, path), says=(NAMES[kind],))


def test_exr_files_are_read_through_the_file_helper(tmp_path):
    from vlcsim.io import read_exr

    (tmp_path / "folder.exr").mkdir()
    (tmp_path / "text.exr").write_text("not an EXR file")
    for name, says in [("folder.exr", "not a folder"), ("text.exr", "readable OpenEXR"),
                       ("missing.exr", "an existing image file")]:
        with pytest.raises(ParameterError, match=says) as err:
            read_exr(tmp_path / name)
        assert err.value.name == "exr" and "\n" not in str(err.value)


# --------------------------------------------------------------------------- decoded image sizes
def _png(path: Path, width: int, height: int, depth: int, colour: int) -> Path:
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, depth, colour, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IEND", b""))
    return path


def _tiff(path: Path, width: int, height: int, samples: int, bits: int) -> Path:
    """A little-endian TIFF header whose first IFD (after the 8-byte header) gives the size."""
    entries = [(256, 4, 1, width), (257, 4, 1, height), (277, 3, 1, samples),
               (339, 3, 1, 3)]  # SampleFormat 3: IEEE float
    bits_offset = 8 + 2 + 12 * (len(entries) + 1) + 4
    entries.insert(2, (258, 3, samples, bits if samples <= 2 else bits_offset))
    ifd = struct.pack("<H", len(entries)) + b"".join(
        struct.pack("<HHI", tag, kind, count) + (struct.pack("<HH", value, 0) if kind == 3
                                                 and count <= 2 else struct.pack("<I", value))
        for tag, kind, count, value in entries) + struct.pack("<I", 0)
    path.write_bytes(b"II*\x00" + struct.pack("<I", 8) + ifd + struct.pack("<" + "H" * samples,
                                                                          *[bits] * samples))
    return path


HUGE_HEADERS = {
    # Pillow cannot read these headers: they were decoded unchecked (12000² RGB float: 1.6 GiB
    # decoded, 3.2 GiB with the working copies)
    "radiance.hdr": lambda p: p.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n"
                                            b"-Y 12000 +X 12000\n" + b"\x02\x02\x00\x00" * 64),
    "float.pfm": lambda p: p.write_bytes(b"PF\n12000 12000\n-1.0\n" + b"\x00" * 256),
    "rgb.pam": lambda p: p.write_bytes(b"P7\nWIDTH 20000\nHEIGHT 20000\nDEPTH 3\nMAXVAL 255\n"
                                       b"TUPLTYPE RGB\nENDHDR\n" + b"\x00" * 256),
    "float_rgb.tiff": lambda p: _tiff(p, 12000, 12000, 3, 32),
    # Pillow reads this header as 8-bit RGB: 15 bytes a pixel pass, the 18 OpenCV needs do not
    "rgb16.png": lambda p: _png(p, 11500, 11500, 16, 2),
}


@pytest.mark.parametrize("name", sorted(HUGE_HEADERS))
def test_decoded_size_is_checked_for_every_format_read(tmp_path, capsys, name):
    path = tmp_path / name
    HUGE_HEADERS[name](path)
    with pytest.raises(ParameterError, match="GiB decoded .its header says") as err:
        read_image(path)
    assert err.value.name == "image"
    refused(capsys, *_locate(tmp_path, image=path), says=("image=", "GiB decoded"))


def test_an_image_whose_header_gives_no_size_is_refused(tmp_path):
    path = tmp_path / "mystery.png"
    path.write_bytes(b"\x00\x01 no format this reader knows" * 8)
    with pytest.raises(ParameterError, match="header gives its size"):
        read_image(path)


def test_small_images_of_every_format_still_read(tmp_path):
    import cv2

    cases = {"a.hdr": np.float32, "a.pfm": np.float32, "a.pam": np.uint8, "f.tiff": np.float32,
             "u16.tiff": np.uint16, "u16.png": np.uint16, "a.bmp": np.uint8, "a.ppm": np.uint8}
    for name, dtype in cases.items():
        image = (np.random.default_rng(0).random((6, 7, 3)) * 200).astype(dtype)
        assert cv2.imwrite(str(tmp_path / name), image), name
        assert read_image(tmp_path / name).shape == (6, 7, 3), name


# --------------------------------------------------------------------------- camera files
CAMERA_VALUES = [
    # (changes to a good camera file, the parameter the error names, how)
    ({"cx_px": float("nan")}, "cx_px=nan", "finite"),
    ({"cx_px": float("inf")}, "cx_px=inf", "finite"),
    ({"dist": [float("inf"), 0, 0, 0]}, "dist[0]=inf", "finite"),
    ({"dist": [0.1, float("nan"), 0, 0, 0]}, "dist[1]=nan", "finite"),
    ({"size": ["320", "240"]}, "size[0]='320'", "integer"),
    ({"width": "320", "height": 240}, "width='320'", "integer"),
    ({"quantum_efficiency": ["a", "b", "c"]}, "quantum_efficiency[0]='a'", "finite"),
    ({"distortion": ["x", 0, 0, 0, 0]}, "distortion[0]='x'", "finite"),
    ({"size": [float("nan"), 240]}, "size[0]=nan", "integer"),
    ({"size": [1e300, 240]}, "size[0]=1e+300", "integer"),
    ({"exposure_s": True}, "exposure_s=True", "finite"),
    ({"row_time_s": -26e-6}, "row_time_s=-2.6e-05", "(0, 1]"),
    ({"source": [1]}, "source=[1]", "string"),
]


@pytest.mark.parametrize("changes, name, how", CAMERA_VALUES, ids=lambda c: str(c)[:40])
def test_camera_file_values_are_type_and_range_checked(tmp_path, capsys, changes, name, how):
    refused(capsys, *_locate(tmp_path, camera=_camera_file(tmp_path, **changes)), says=(name, how))


@pytest.mark.parametrize("word", ["NaN", "Infinity", "-Infinity"])
def test_json_camera_files_with_nan_or_infinity(tmp_path, capsys, word):
    path = tmp_path / "cam.json"
    path.write_text(json.dumps(GOOD_CAMERA)[:-1] + f', "cx_px": {word}}}')
    refused(capsys, *_locate(tmp_path, camera=path), says=(f"camera={str(path)!r}", word))


def test_camera_files_that_start_from_themselves(tmp_path, capsys):
    own = _write(tmp_path / "self.toml", 'base = "self.toml"\n')
    a = _write(tmp_path / "a.toml", 'base = "b.toml"\n')
    _write(tmp_path / "b.toml", 'base = "a.toml"\n')
    cwd = os.getcwd()
    os.chdir(tmp_path)  # a base file is found as the --camera argument is: from here
    try:
        refused(capsys, *_locate(tmp_path, camera=own), says=("base=", "self.toml -> self.toml"))
        refused(capsys, *_locate(tmp_path, camera=a), says=("base=", "a.toml -> b.toml -> a.toml"))
    finally:
        os.chdir(cwd)


def test_calibrated_camera_is_never_written_with_nan(tmp_path):
    """``calibrate-readout --out`` writes the camera it loaded: one with NaN cannot load."""
    from vlcsim.camera import load_camera

    with pytest.raises(ParameterError, match="cx_px=nan"):
        load_camera(_camera_file(tmp_path, cx_px=float("nan")))


# --------------------------------------------------------------------------- LED maps
LED_B = '[[led]]\nid = "b"\nfrequency_hz = 1500\nposition_m = [1, 0, 2]\n'
MAPS = [
    ('[[led]]\nid = "a"\nfrequency_hz = 1000\nposition_m = ["a", "b", "c"]\n',
     "led[0].position_m[0]='a'", "finite"),
    ('[[led]]\nid = "a"\nfrequency_hz = "1000"\nposition_m = [0, 0, 2]\n',
     "led[0].frequency_hz='1000'", "finite"),
    ('[[led]]\nid = "a"\nfrequency_hz = 1000\nposition_m = [[0, 1], [2]]\n',
     "led[0].position_m=", "3 numbers"),
    ('[[led]]\nid = "a"\nfrequency_hz = 1000\nposition_m = [0, 0, nan]\n',
     "led[0].position_m[2]=nan", "finite"),
    ('[[led]]\nid = "a"\nfrequency_hz = 1000\nposition_m = [0, 0, 2]\nsize_m = inf\n',
     "led[0].size_m=inf", "finite"),
    ('[[led]]\nid = true\nfrequency_hz = 1000\nposition_m = [0, 0, 2]\n',
     "led[0].id=True", "string or an integer"),
    # coincident LEDs (an OpenCV assertion in PnP before)
    ('[[led]]\nid = "a"\nfrequency_hz = 1000\nposition_m = [1, 0, 2]\n' + LED_B,
     "led[1].position_m=[1.0, 0.0, 2.0]", "LEDs 'a' and 'b' are 0 mm apart"),
    # two ids on one frequency (the detector kept one of them)
    ('[[led]]\nid = "a"\nfrequency_hz = 1500\nposition_m = [0, 0, 2]\n' + LED_B,
     "led[1].frequency_hz=1500.0", "LEDs 'a' and 'b' both use 1500 Hz"),
]


@pytest.mark.parametrize("text, name, how", MAPS, ids=lambda c: str(c)[:50])
def test_map_values_are_type_and_range_checked(tmp_path, capsys, text, name, how):
    refused(capsys, *_locate(tmp_path, map_file=_write(tmp_path / "m.toml", text)),
            says=(name, how))


def test_coincident_leds_given_to_the_solvers_directly():
    """OpenCV's PnP solvers fail an assertion on coincident points: one-line errors instead."""
    from vlcsim.camera import get_preset
    from vlcsim.positioning.locate import locate
    from vlcsim.positioning.static import solve_pnp, solve_pose_from_detections

    camera = get_preset("generic640")
    detections = [("a", (100.0, 100.0)), ("b", (200.0, 100.0)), ("c", (150.0, 200.0)),
                  ("d", (250.0, 250.0))]
    leds = {"a": (0.0, 0.0, 2.0), "b": (0.0, 0.0, 2.0), "c": (1.0, 0.0, 2.0), "d": (1.0, 1.0, 2.0)}
    with pytest.raises(ParameterError, match="led_positions_m=.'a'.*'b'.*apart"):
        locate(detections, leds, camera)
    with pytest.raises(ParameterError, match="led_positions_m.*apart"):
        solve_pose_from_detections(detections, leds, camera)
    with pytest.raises(ParameterError, match="led_positions_m.*apart"):
        solve_pnp([c for _, c in detections], [leds[i] for i, _ in detections], camera,
                  method="sqpnp")


def test_zero_gravity_is_refused(tmp_path, capsys):
    from vlcsim.camera import get_preset
    from vlcsim.positioning.locate import locate

    for g in ("0,0,0", "nan,0,1", "inf,0,0"):
        refused(capsys, *_locate(tmp_path, extra=("--gravity", g)), says=(f"--gravity={g!r}",
                                                                          "not all zero"))
    detections = [("a", (100.0, 100.0)), ("b", (200.0, 100.0)), ("c", (150.0, 200.0))]
    leds = {"a": (0.0, 0.0, 2.0), "b": (1.0, 0.0, 2.0), "c": (0.0, 1.0, 2.0)}
    with pytest.raises(ParameterError, match="gravity.*not all zero"):
        locate(detections, leds, get_preset("generic640"), gravity=(0.0, 0.0, 0.0))


# --------------------------------------------------------------------------- trajectories
def _tum(times, quat="0 0 0 1"):
    return "".join(f"{t} {0.1 * i} 0 1.5 {quat}\n" for i, t in enumerate(times))


TRAJECTORIES = [
    (_tum([0, 1, 2, 3], "0 0 0 0"), "zero.txt:1", "unit quaternion"),
    (_tum([0, 1, 2, 3], "0 0 0 3"), "big.txt:1", "unit quaternion"),
    (_tum([0, 1e300, 2e300, 3e300]), "huge.txt:4", "|t| <="),
    (_tum([1e300, 1.0000000001e300, 1.0000000002e300, 1.0000000003e300]), "near.txt:4", "|t| <="),
    ("".join(f"{t},0,0,0,1,0,0,0\n" for t in (0, 1e30, 2e30, 3e30)), "euroc.txt:4", "|t| <="),
    (_tum([0, 1, 1, 2]), "repeat.txt:3", "increasing"),
    (_tum([0, 1e5, 2e6, 3e6]), "long.txt", "spanning at most"),
    (_tum([0, 1, 2, 3]).replace("1.5", "nan", 1), "nan.txt:1", "finite"),
    (_tum([0, 1, 2, 3]) + "4 0.4 0 1.5 0 0 0 1 9\n", "ragged.txt:5", "same length"),
    ("".join(f"{t} 0 0 1.5\n" for t in range(4)), "short_rows.txt:1", "has 4 values"),
    (_tum([0, 1, 2, 3]).replace("1.5", "1e300", 1), "far.txt:1", "positions within"),
    (_tum([0, 1, 2]), "short.txt", "at least 4"),
]


@pytest.mark.parametrize("text, where, how", TRAJECTORIES, ids=lambda c: str(c)[:30])
def test_trajectory_files_are_checked(tmp_path, text, where, how):
    from vlcsim.positioning.trajectory import read_trajectory_rows

    path = _write(tmp_path / where.split(":")[0], text)
    with pytest.raises(ParameterError) as err:
        read_trajectory_rows(path)
    assert err.value.name == "trajectory" and str(err.value.value).endswith(where), err.value
    assert how in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("what, how", [("binary", "not UTF-8"), ("nul", "NUL"),
                                       ("device", "not a device"), ("fifo", "not a FIFO")])
def test_trajectory_files_that_are_no_text(tmp_path, what, how):
    from vlcsim.positioning.trajectory import read_trajectory_rows

    path = tmp_path / "t.txt"
    if what == "binary":
        path.write_bytes(bytes(range(256)) * 8)
    elif what == "nul":
        path.write_bytes(b"0 0 0 0 0 0 0 1\x00\n" * 8)
    elif what == "device":
        path.symlink_to("/dev/zero")
    with fifo(path) if what == "fifo" else contextlib.nullcontext():
        with pytest.raises(ParameterError, match=how) as err:
            read_trajectory_rows(path)
    assert err.value.name == "trajectory"


def test_a_good_trajectory_reads(tmp_path):
    from vlcsim.positioning.trajectory import read_trajectory_rows

    path = _write(tmp_path / "good.txt", "# t tx ty tz qx qy qz qw\n"
                  + _tum([100.0, 100.5, 101.0, 101.5], "0 0 0.7071068 0.7071068"))
    rows = read_trajectory_rows(path)
    np.testing.assert_allclose(rows.t_s, [0, 0.5, 1.0, 1.5])
    np.testing.assert_allclose(np.linalg.norm(rows.quaternion_xyzw, axis=1), 1.0)
    assert not rows.euroc


# --------------------------------------------------------------------------- commands
@pytest.mark.parametrize("target", ["folder", "montage.txt", "folder.png"])
def test_compare_montage_target_is_checked_before_any_work(tmp_path, capsys, target):
    (tmp_path / "folder").mkdir()
    (tmp_path / "folder.png").mkdir()
    refused(capsys, "compare", tmp_path / "real.png", tmp_path / "sim.png", "--camera",
            "generic640", "--montage", tmp_path / target, says=("--montage=",))


def test_write_png_refuses_a_name_that_is_no_png(tmp_path):
    with pytest.raises(ParameterError, match=r"path=.*\.png"):
        write_png(tmp_path / "x.txt", np.zeros((2, 2), np.uint8))
    assert not any(tmp_path.iterdir())


@pytest.fixture(scope="module")
def tag_photos(tmp_path_factory):
    """Six 320×240 photos of a wall lit by a tag at FREQS (τ_row 37.5 µs) and their camera."""
    from vlcsim.camera import camera_from_dict
    from vlcsim.detect.synthetic import band_frame, to_uint8
    from vlcsim.waveforms import Square

    folder = tmp_path_factory.mktemp("tags")
    cam = camera_from_dict(GOOD_CAMERA, name="myphone")
    paths = []
    for i, f in enumerate(FREQS):
        img = band_frame(cam, wall_waveform=Square(f, phase_rad=0.4 * i), wall_level=0.5,
                         ambient=0.1, noise_sigma=0.003, exposure_s=1e-4, seed=i)
        paths.append(write_png(folder / f"tag{i}.png", np.stack([to_uint8(img, white=1.0)] * 3,
                                                                axis=-1)))
    return cam.to_file(folder / "cam.toml"), paths


FREQS = [950.0, 1330.0, 1700.0, 2100.0, 2600.0, 3200.0]


def test_calibrate_readout_refuses_one_image_given_three_times(tmp_path, capsys, tag_photos):
    cam, paths = tag_photos
    out = tmp_path / "new.toml"
    refused(capsys, "calibrate-readout", paths[0], paths[0], paths[0], "--frequencies-hz",
            "950,1330,1700", "--camera", cam, "--json", "--out", out,
            says=(f"images={str(paths[0])!r}", "a different photo for each frequency"))
    copies = [shutil.copy(paths[0], tmp_path / f"copy{i}.png") for i in range(3)]
    refused(capsys, "calibrate-readout", *copies, "--frequencies-hz", "950,1330,1700", "--camera",
            cam, "--json", "--out", out, says=("row_time_s=0.0", "readout time above 0"))
    assert not out.exists()


def test_calibrate_readout_refuses_swapped_frequencies(tmp_path, capsys, tag_photos):
    cam, paths = tag_photos
    out = tmp_path / "new.toml"
    line = refused(capsys, "calibrate-readout", *paths, "--frequencies-hz",
                   ",".join(map(str, FREQS[::-1])), "--camera", cam, "--out", out,
                   says=("row_time_s=-", "readout time above 0", "order of the frequencies"))
    assert float(line.split("row_time_s=")[1].split(":")[0]) == pytest.approx(-37e-6, rel=0.1)
    assert not out.exists()
    assert main(["calibrate-readout", *map(str, paths), "--frequencies-hz",
                 ",".join(map(str, FREQS)), "--camera", str(cam), "--out", str(out)]) == 0
    assert out.exists()


def test_fit_row_time_needs_a_rising_line():
    from vlcsim.detect.calibration import fit_row_time

    f = np.array([500.0, 1000.0, 1500.0])
    assert fit_row_time(f, 30e-6 * f).row_time_s == pytest.approx(30e-6)
    for nu in (-30e-6 * f + 0.1, np.full(3, 0.05), 1e-9 * f + 0.05 + [0.01, -0.01, 0.01]):
        with pytest.raises(ParameterError, match="row_time_s.*readout time above 0"):
            fit_row_time(f, nu)


def test_demo_width_is_bounded_as_render_s(tmp_path, capsys, monkeypatch):
    import vlcsim.chain

    def must_not_run(*args, **kwargs):
        raise AssertionError("the demo started despite a frame that cannot fit in memory")

    monkeypatch.setattr(vlcsim.chain, "run_chain", must_not_run)
    refused(capsys, "demo", "--width", "100000", "--out-dir", tmp_path / "out", "--no-sweep",
            says=("width=100000", "fits in memory"))
    assert not (tmp_path / "out").exists()


# --------------------------------------------------------------------------- the value helper
@pytest.mark.parametrize("value, kind, low, high, ok", [
    (1.5, "number", 0, 2, True), (np.float32(1.5), "number", 0, 2, True),
    (3, "integer", 1, 4, True), (3.0, "integer", 1, 4, True), (np.int64(3), "integer", 1, 4, True),
    (True, "number", None, None, False), (np.bool_(True), "integer", 0, 2, False),
    ("1.5", "number", None, None, False), (b"1", "number", None, None, False),
    (float("nan"), "number", None, None, False), (float("inf"), "number", None, None, False),
    (None, "number", None, None, False), ([1.0], "number", None, None, False),
    (2.5, "integer", None, None, False), (5, "integer", 1, 4, False), (-1.0, "number", 0, None, False),
])
def test_check_value(value, kind, low, high, ok):
    if ok:
        assert check_value("x", value, kind, low, high) == value
    else:
        with pytest.raises(ParameterError) as err:
            check_value("x", value, kind, low, high)
        assert err.value.name == "x" and str(err.value).startswith(f"x={value!r}: expected ")


@pytest.mark.parametrize("check, args, range_text", [
    (check_positive, (), "> 0"), (check_non_negative, (), ">= 0"),
    (check_range, (0.0, 10.0), "in [0, 10]"), (check_int, (0, 10), "integer"),
])
@pytest.mark.parametrize("value", ["5", "5.0", b"5", True, np.bool_(True), None, [5]])
def test_older_checks_refuse_numeric_strings_and_bools(check, args, range_text, value):
    """A config value from TOML or JSON must be a number: ``"5"`` or ``true`` is one line naming
    the parameter, the value and the range (they passed as 5 and 1 before)."""
    with pytest.raises(ParameterError) as err:
        check("x", value, *args)
    assert err.value.name == "x" and err.value.value is value
    assert str(err.value).startswith(f"x={value!r}: expected ") and range_text in str(err.value)
    assert check("x", np.float64(5.0), *args) == 5 and check("x", np.int64(5), *args) == 5


def test_waveform_values_from_files_refuse_strings():
    """Through a caller: a waveform dict (scene files, labels, metadata)."""
    from vlcsim.waveforms import waveform_from_dict

    with pytest.raises(ParameterError, match="frequency_hz='1000'"):
        waveform_from_dict({"kind": "square", "frequency_hz": "1000"})
    with pytest.raises(ParameterError, match="duty='0.5'"):
        waveform_from_dict({"kind": "square", "frequency_hz": 1000.0, "duty": "0.5"})


def test_check_numbers_flattens_rows_and_refuses_ragged_ones():
    assert check_numbers("K", [[1, 0, 2], [0, 1, 3], [0, 0, 1]], 9) == [1, 0, 2, 0, 1, 3, 0, 0, 1]
    for bad in ([[1, 2], [3]], [1, [2, 3]], "123", {"a": 1}, [[1, 2, 3]] * 2):
        with pytest.raises(ParameterError, match="K="):
            check_numbers("K", bad, 9)


# --------------------------------------------------------------------------- scene textures
def _textured_scene(folder: Path) -> Path:
    from vlcsim.scene import SCENES_DIR

    text = (SCENES_DIR / "wall_plain.xml").read_text()
    old = '<rgb name="reflectance" value="0.6"/>'
    assert old in text
    (folder / "textures").mkdir(parents=True, exist_ok=True)
    return _write(folder / "scene.xml", text.replace(old, (
        '<texture type="bitmap" name="reflectance"><string name="filename" '
        'value="textures/t.png"/></texture>'), 1))


def _texture_shape(scene) -> tuple:
    import mitsuba as mi

    params = mi.traverse(scene.mi_scene)
    shape, = [tuple(params[k].shape) for k in params.keys() if k.endswith("reflectance.data")]
    return shape


@pytest.mark.parametrize("case", ["missing here, present in the working directory",
                                  "symlinked scene"])
def test_textures_resolve_inside_the_scenes_real_folder(tmp_path, monkeypatch, case):
    from vlcsim.camera import get_preset
    from vlcsim.scene import load_scene

    camera = get_preset("iphone6").scaled(32)
    real = _textured_scene(tmp_path / "real")
    work = tmp_path / "work"
    (work / "textures").mkdir(parents=True)
    write_png(work / "textures" / "t.png", np.full((8, 8, 3), 200, np.uint8))
    monkeypatch.chdir(work)
    if case.startswith("missing"):
        with pytest.raises(ParameterError, match="no file 'textures/t.png' there") as err:
            load_scene(real, camera=camera, spp=1)
        assert err.value.name == "scene" and "\n" not in str(err.value)
        return
    # The scene is checked in its real folder: its textures are loaded from there too, not from
    # beside the link (where one leads out of every scene folder).
    write_png(real.parent / "textures" / "t.png", np.full((4, 4, 3), 100, np.uint8))
    write_png(tmp_path / "outside.png", np.full((16, 16, 3), 50, np.uint8))
    link = tmp_path / "link"
    (link / "textures").mkdir(parents=True)
    (link / "textures" / "t.png").symlink_to(tmp_path / "outside.png")
    (link / "scene.xml").symlink_to(real)
    assert _texture_shape(load_scene(link / "scene.xml", camera=camera, spp=1)) == (4, 4, 3)


# ------------------------------------------------- library readers of files (bounded as well)
def _score_dataset(tmp_path, path):
    from vlcsim.score import load_population

    return lambda: load_population(path.parent)


def _score_labels(tmp_path, path):
    from vlcsim.score import DATASET_FORMAT, DATASET_VERSION, load_population

    (path.parent / "manifest.json").write_text(json.dumps({
        "format": DATASET_FORMAT, "version": DATASET_VERSION,
        "images": [{"labels": path.name}]}))
    return lambda: load_population(path.parent)


def _score_predictions(tmp_path, path):
    from vlcsim.score import load_predictions

    return lambda: load_predictions(path, [])


def _population_config(tmp_path, path):
    from vlcsim.population.config import load_population_config

    return lambda: load_population_config(path)


def _raw_sidecar(tmp_path, path):
    from vlcsim.isp import read_raw

    return lambda: read_raw(path.with_suffix(".png"))


def _beam_file(tmp_path, path):
    from vlcsim.luminaire import read_beam_file

    pytest.importorskip("photompy")
    return lambda: read_beam_file(path)


READERS = {  # reader → (its file, relative to tmp_path; its kind's bound; how it is called)
    "score dataset manifest": ("ds/manifest.json", "json", _score_dataset),
    "score labels": ("ds/0.json", "json", _score_labels),
    "score predictions": ("predictions.json", "json", _score_predictions),
    "population config": ("population.toml", "config", _population_config),
    "raw sidecar": ("raw.json", "json", _raw_sidecar),
    "luminaire beam file": ("beam.ies", "beam", _beam_file),
}


@pytest.mark.parametrize("reader", sorted(READERS))
@pytest.mark.parametrize("what", ["device", "fifo", "big"])
def test_library_readers_refuse_devices_fifos_and_huge_files(tmp_path, reader, what):
    """/dev/zero, a FIFO and a file one byte over its kind's bound are each one ParameterError,
    never an unbounded or blocking read (a plain ``read_text`` reads the FIFO's EOF and a huge
    file whole, and then fails on their content, or not at all)."""
    rel, kind, setup = READERS[reader]
    path = tmp_path / rel
    path.parent.mkdir(parents=True, exist_ok=True)
    expect = {"device": "not a device", "fifo": "not a FIFO", "big": "at most"}[what]
    if what == "device":
        path.symlink_to("/dev/zero")
    elif what == "big":
        with open(path, "wb") as f:  # sparse: no disk used
            f.truncate(MAX_INPUT_BYTES[kind] + 1)
    call = setup(tmp_path, path)
    with fifo(path) if what == "fifo" else contextlib.nullcontext():
        with pytest.raises(ParameterError, match=expect) as err:
            call()
    assert "\n" not in str(err.value) and str(path.name) in str(err.value)
