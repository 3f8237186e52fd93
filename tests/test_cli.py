"""The command line as a whole: ``--json`` is one JSON document on stdout for every subcommand,
a closed pipe, Ctrl-C and file-system errors end in one line, and negative numbers are values."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlcsim import cli

TINY_SWEEP = """
[sweep]
name = "tiny"
scene = "wall_plain"
camera = "generic640"
width = 160
height = 120
led = "tag"
seed = 1
metrics = ["detected", "snr_db", "contrast"]

[fixed]
iso = 100
spp = 1

[axes]
frequency_hz = { start = 300, stop = 600, num = 2 }
exposure_s = { start = 1e-4, stop = 1e-3, num = 2, log = true }
"""

TINY_DATASET = """
[dataset]
name = "tiny"
scene = "wall_plain"
camera = "generic640"
width = 160
height = 120
spp = 1
seed = 7
poses = 1
images_per_pose = 1
exr = false
splits = { train = 1.0 }
"""


def vlcsim(*args, cwd=None, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "vlcsim.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    """A folder with a tiny sweep and dataset config, and (made once) a tiny sweep store."""
    d = tmp_path_factory.mktemp("cli")
    (d / "sweep.toml").write_text(TINY_SWEEP)
    (d / "dataset.toml").write_text(TINY_DATASET)
    return d


def _store(work: Path) -> Path:
    store = work / "made.zarr"
    if not store.exists():
        r = vlcsim("sweep", work / "sweep.toml", "--out", store, "--workers", 1, "--no-progress")
        assert r.returncode == 0, r.stderr
    return store


OFFICE_MAP = "".join(f"[[led]]\nid = '{i}'\nfrequency_hz = {f}\nposition_m = [{x}, {y}, 2.99]\n"
                     for i, f, x, y in (("A", 600, 1.4, 1.4), ("B", 900, 2.6, 1.4),
                                        ("C", 1200, 2.6, 2.6), ("D", 1500, 1.4, 2.6)))


def _office(work: Path) -> tuple[Path, Path]:
    """A 160×120 office frame (3 of its 4 tags detectable) and the map of its LEDs."""
    png, led_map = work / "office.png", work / "office_map.toml"
    if not png.exists():
        r = vlcsim("render", "office", "--out", png, "--camera", "generic640", "--width", 160,
                   "--height", 120, "--spp", 2, "--exposure-s", 1.25e-4)
        assert r.returncode == 0, r.stderr
        led_map.write_text(OFFICE_MAP)
    return png, led_map


def _frame(work: Path) -> Path:
    png = work / "made.png"
    if not png.exists():
        r = vlcsim("render", "wall_plain", "--out", png, "--camera", "generic640", "--width", 160,
                   "--height", 120, "--spp", 1)
        assert r.returncode == 0, r.stderr
    return png


def _tag_photos(work: Path) -> list[Path]:
    """Three synthetic photos of a wall lit by a tag at known frequencies (generic640, 320×240)."""
    import numpy as np

    from vlcsim.camera import get_preset
    from vlcsim.detect.synthetic import band_frame, to_uint8
    from vlcsim.io import write_png
    from vlcsim.waveforms import Square

    cam = get_preset("generic640").scaled(320)
    paths = []
    for i, f in enumerate(TAG_PHOTO_HZ):
        img = band_frame(cam, wall_waveform=Square(f, phase_rad=0.5 * i), wall_level=0.5,
                         ambient=0.1, noise_sigma=0.003, exposure_s=1e-4, seed=i)
        paths.append(work / f"tag{i}.png")
        if not paths[-1].exists():
            write_png(paths[-1], np.stack([to_uint8(img, white=1.0)] * 3, axis=-1))
    return paths


TAG_PHOTO_HZ = (300.0, 450.0, 600.0)

#: Every subcommand that has ``--json``, with tiny inputs (callables of the work folder).
JSON_COMMANDS = {
    "cameras": lambda w: ["cameras"],
    "scenes": lambda w: ["scenes"],
    "render": lambda w: ["render", "wall_plain", "--out", w / "r.png", "--camera", "generic640",
                         "--width", 160, "--height", 120, "--spp", 1],
    "calibrate-readout": lambda w: ["calibrate-readout", *_tag_photos(w), "--frequencies-hz",
                                    ",".join(map(str, TAG_PHOTO_HZ)), "--camera", "generic640"],
    "compare": lambda w: ["compare", _office(w)[0], _office(w)[0], "--camera", "generic640",
                          "--candidates-hz", "600,900,1200,1500"],
    "detect": lambda w: ["detect", _frame(w), "--camera", "generic640", "--candidates-hz", "800"],
    "locate": lambda w: ["locate", _office(w)[0], "--camera", "generic640", "--map", _office(w)[1]],
    "report": lambda w: ["report", "--tiny", "--only", "ekf", "--out", w / "report"],
    "position": lambda w: ["position", "--trials", 2, "--duration-s", 2, "--plots", w / "plots"],
    "sweep": lambda w: ["sweep", w / "sweep.toml", "--out", w / "s.zarr", "--workers", 1,
                        "--no-progress"],
    "dataset": lambda w: ["dataset", w / "dataset.toml", "--out", w / "ds", "--no-progress"],
    "plot": lambda w: ["plot", _store(w), "--out-dir", w / "figs"],
    "video": lambda w: ["video", "office", "--frames", 2, "--spp", 1, "--out", w / "video",
                        "--no-progress"],
    "demo": lambda w: ["demo", "--out-dir", w / "demo", "--scene", "wall_plain", "--camera",
                       "generic640", "--width", 160, "--spp", 1, "--no-sweep"],
    "score": lambda w: ["score", *_population(w)],
    "plan": lambda w: ["plan", "4x4x3", "--cameras", "pixel4", "--leds", 2, "--width", 320,
                       "--grid-step", 1.0, "--poses", 1, "--max-evaluations", 2,
                       "--check-points", 0],
    "fit-twin": lambda w: ["fit-twin", _office(w)[0], "--map", _office(w)[1], "--camera",
                           "generic640", "--exposure-s", 1.25e-4, "--no-score"],
}


def _population(work):
    """A one-image population dataset (labels only) and an empty prediction file."""
    ds = work / "pop"
    if not ds.exists():
        lab = {"format": "vlcsim-population-labels", "version": 1, "id": "000000",
               "image": "images/000000.png", "leds": [
                   {"led_id": "T0", "role": "tag", "visible": True, "centroid_px": [10.0, 10.0],
                    "area_px": 80, "channel_hz": [800.0, 1200.0], "strata": {}}]}
        (ds / "labels").mkdir(parents=True)
        (ds / "labels" / "000000.json").write_text(json.dumps(lab))
        (ds / "manifest.json").write_text(json.dumps(
            {"format": "vlcsim-population", "version": 1,
             "images": [{"id": "000000", "split": "test", "labels": "labels/000000.json"}]}))
        (work / "pred.json").write_text('{"images": []}')
    return [ds, work / "pred.json"]


def test_every_json_command_is_listed():
    """A new subcommand with ``--json`` must join the cross-check below."""
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    with_json = {name for name, p in sub.choices.items()
                 if any("--json" in a.option_strings for a in p._actions)}
    assert with_json == set(JSON_COMMANDS)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(JSON_COMMANDS))
def test_json_stdout_is_exactly_one_document(name, work):
    r = vlcsim(*JSON_COMMANDS[name](work), "--json", cwd=work)
    assert r.returncode == 0, r.stderr[-2000:]
    doc = json.loads(r.stdout)            # fails on a table before, or a second document after
    assert isinstance(doc, dict | list) and doc


def test_human_table_goes_to_stderr_with_json():
    r = vlcsim("cameras", "--json")
    names = [d["name"] for d in json.loads(r.stdout)]
    assert "generic640" in names and "τ_row" in r.stderr and "generic640" in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("json_flag", [[], ["--json"]])
def test_closed_pipe_exits_quietly(json_flag):
    # `vlcsim cameras | head -0`: the reader has gone before the first write.
    p = subprocess.Popen([sys.executable, "-m", "vlcsim.cli", "cameras", *json_flag],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait() == 1, err
    assert not any(w in err for w in ("Traceback", "BrokenPipe", "Exception ignored")), err


def test_broken_pipe_in_main_is_one_quiet_exit(monkeypatch, capsys):
    def run(args):
        raise BrokenPipeError(32, "Broken pipe")

    parser = cli.build_parser()
    args = parser.parse_args(["cameras"])
    monkeypatch.setattr(args, "func", run)
    monkeypatch.setattr(cli, "build_parser", lambda: _fixed(parser, args))
    saved = os.dup(1)
    try:
        assert cli.main(["cameras"]) == 1
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    assert capsys.readouterr().err == ""


def _fixed(parser, args):
    parser.parse_args = lambda argv=None: args
    return parser


@pytest.mark.slow
def test_interrupt_is_one_line_and_exit_130():
    p = subprocess.Popen([sys.executable, "-m", "vlcsim.cli", "position", "--trials", "20",
                          "--duration-s", "600"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                         text=True)
    time.sleep(6)  # imports done, the Monte Carlo running
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=60)
    assert p.returncode == 130
    assert err.strip() == "vlcsim position: interrupted", err


@pytest.mark.slow
@pytest.mark.parametrize("argv, name", [
    (["position", "--duration-s", "-5"], "duration_s"),
    (["position", "--sigma-angle0-rad", "-1e-3"], "sigma_angle0_rad"),
    (["render", "wall_plain", "--out", "x.exr", "--exposure-s", "-1e-3"], "exposure_s"),
])
def test_negative_numbers_are_values_and_reach_the_range_check(argv, name, tmp_path):
    r = vlcsim(*argv, cwd=tmp_path)
    assert r.returncode == 2
    line, = r.stderr.splitlines()
    assert line.startswith(f"vlcsim {argv[0]}: error: ") and f"{name}=" in line, line
    assert "expected one argument" not in line
    assert not any(tmp_path.iterdir())


def test_parser_accepts_scientific_negative_values():
    args = cli.build_parser().parse_args(["position", "--duration-s", "-1.5E+2", "--seed", "-3"])
    assert args.duration_s == -150.0 and args.seed == -3


@pytest.mark.slow
def test_plots_into_a_file_is_one_line_exit_2(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    for target in (blocker, blocker / "sub"):
        r = vlcsim("position", "--trials", 1, "--duration-s", 1, "--plots", target, "--json")
        assert r.returncode == 2 and r.stdout == ""
        line, = r.stderr.splitlines()
        assert line.startswith("vlcsim position: error: ") and "plots" in line, line
    assert blocker.read_text() == "not a folder"


@pytest.mark.parametrize("exc", [PermissionError(13, "Permission denied", "/ro/x.png"),
                                 NotADirectoryError(20, "Not a directory", "/f/x.png"),
                                 FileExistsError(17, "File exists", "/f"),
                                 OSError(30, "Read-only file system", "/ro/x.png")])
def test_file_system_errors_are_one_line_exit_2(exc, monkeypatch, capsys):
    """A read-only folder cannot be made as root, so the error is raised in the command."""
    def run(args):
        raise exc

    parser = cli.build_parser()
    args = parser.parse_args(["cameras"])
    monkeypatch.setattr(args, "func", run)
    monkeypatch.setattr(cli, "build_parser", lambda: _fixed(parser, args))
    assert cli.main(["cameras"]) == 2
    err = capsys.readouterr().err
    assert err == f"vlcsim cameras: error: {exc.filename}: {exc.strerror}\n"


@pytest.mark.parametrize(("source", "expected"), [("projected", "thesis"), ("rendered", "improved")])
def test_position_runs_the_filter_that_suits_its_source(source, expected, monkeypatch):
    """Rendered videos default to the improved filter (the thesis filter's NEES is in band on
    11% of their steps), the projected thesis setting to the thesis filter."""
    from vlcsim.commands import position

    seen = {}

    def stop(cfg):
        seen["filter"] = cfg.filter
        raise KeyboardInterrupt

    monkeypatch.setattr(position, "_rendered", lambda args, cfg: stop(cfg))
    monkeypatch.setattr("vlcsim.positioning.montecarlo.run_monte_carlo", stop)
    args = cli.build_parser().parse_args(["position", "--source", source, "--trials", "1",
                                          "--duration-s", "1"])
    with pytest.raises(KeyboardInterrupt):
        args.func(args)
    assert seen["filter"] == expected
