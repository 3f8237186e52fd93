"""Hostile input to ``vlcsim render`` and ``vlcsim scenes``: one line on stderr, exit 2, nothing
written (run in-process through :func:`vlcsim.cli.main`)."""

import json
import tempfile
from pathlib import Path

import pytest

from vlcsim.cli import main
from vlcsim.scene import SCENES_DIR

WALL_PLAIN = (SCENES_DIR / "wall_plain.xml").read_text()


def cli(capsys, *args):
    try:
        code = main(list(args))
    except SystemExit as stop:
        code = stop.code
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, out_dir, *args, name=None):
    """Run ``render``; assert one stderr line, exit 2 and no new file in ``out_dir``."""
    before = set(out_dir.rglob("*"))
    code, _, err = cli(capsys, "render", *args)
    assert code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    if name is not None:
        assert name in err
    assert set(out_dir.rglob("*")) == before
    return err


@pytest.mark.parametrize("args, name", [
    (["--width", "100000"], "width"),  # 7.5e9 pixels: refused by the memory estimate
    (["--bits", "1011"], "--bits"),  # OOK settings without --waveform ook did nothing
    (["--symbol-rate-hz", "500"], "--symbol-rate-hz"),
    (["--waveform", "square", "--bits", "1011"], "--bits"),
    (["--blanking-s", "1e-3"], "--blanking-s"),  # frame 0 does not depend on blanking
    (["--t0-s", "1e300"], "t0_s"),  # every row window would collapse onto one time
    (["--frame-index", "-1"], "frame_index"),
    (["--frame-index", "1", "--blanking-s", "-1e-3"], "blanking_s"),
])
def test_bad_render_flags(tmp_path, capsys, args, name):
    refused(capsys, tmp_path, "wall_plain", "--out", str(tmp_path / "f.exr"), *args, name=name)


@pytest.mark.parametrize("iso", ["1e300", "10"])
def test_iso_outside_the_cameras_range_is_refused_before_rendering(tmp_path, capsys, iso):
    err = refused(capsys, tmp_path, "wall_plain", "--out", str(tmp_path / "f.png"), "--width", "40",
                  "--iso", iso, name="iso")
    assert "[32, 2112]" in err  # the iPhone 6's ISO range


def test_preview_path_that_is_a_directory_leaves_no_exr(tmp_path, capsys):
    (tmp_path / "f.preview.png").mkdir()
    err = refused(capsys, tmp_path, "wall_plain", "--out", str(tmp_path / "f.exr"), "--width", "40",
                  name="preview")
    assert "directory" in err
    assert not (tmp_path / "f.exr").exists()


def test_parent_that_is_a_file(tmp_path, capsys):
    (tmp_path / "afile").write_text("x")
    refused(capsys, tmp_path, "wall_plain", "--out", str(tmp_path / "afile" / "f.exr"),
            "--width", "40", name="is a file")


def test_read_only_folder(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o555)
    if not _unwritable(folder):  # root ignores permissions: try a folder nobody may write
        folder = Path("/sys")
        if not _unwritable(folder):
            pytest.skip("no read-only folder available")
    refused(capsys, tmp_path, "wall_plain", "--out", str(folder / "f.exr"), "--width", "40",
            name="writable")


def _unwritable(folder) -> bool:
    try:
        with tempfile.TemporaryFile(dir=folder):
            return False
    except OSError:
        return True


BAD_SCENES = {
    "truncated.xml": WALL_PLAIN[:400],
    "bomb.xml": '<?xml version="1.0"?><!DOCTYPE s [<!ENTITY a "aaaa">]><scene>&a;</scene>',
    "external.xml": '<!DOCTYPE s [<!ENTITY e SYSTEM "file:///etc/passwd">]><scene>&e;</scene>',
    "include.xml": WALL_PLAIN.replace("<integrator", '<include filename="/etc/passwd"/><integrator'),
    "unknown_plugin.xml": WALL_PLAIN.replace('<bsdf type="diffuse">', '<bsdf type="nosuch">'),
    "negative.xml": WALL_PLAIN.replace('<rgb name="radiance" value="300"/>',
                                       '<rgb name="radiance" value="-1"/>'),
}


@pytest.mark.parametrize("file_name", sorted(BAD_SCENES))
def test_bad_scene_file(tmp_path, capsys, file_name):
    scene = tmp_path / "scenes" / file_name
    scene.parent.mkdir()
    scene.write_text(BAD_SCENES[file_name])
    out = tmp_path / "out"
    out.mkdir()
    refused(capsys, out, str(scene), "--out", str(out / "f.exr"), "--width", "40",
            name=str(scene))


def test_render_json_is_the_only_stdout(tmp_path, capsys):
    code, out, err = cli(capsys, "render", "wall_plain", "--out", str(tmp_path / "f.exr"),
                         "--width", "80", "--spp", "1", "--json")
    assert code == 0, err
    assert json.loads(out)["frame_index"] == 0
    assert "wrote" in err


def test_scenes_json_is_the_only_stdout(capsys):
    code, out, _ = cli(capsys, "scenes", "--json")
    assert code == 0
    assert {s["name"] for s in json.loads(out)} >= {"office", "wall", "wall_plain", "reflection"}
