"""Synthetic datasets: byte-identical reruns, gap filling, validator, loader, label geometry."""

from __future__ import annotations

import copy
import json
import os

import numpy as np
import pytest

from vlcsim.dataset import dataset_config_from_dict, load, validate, write_dataset
from vlcsim.errors import ParameterError

RAW = {
    "dataset": {"name": "t", "scene": "office", "camera": "generic640", "width": 320,
                "height": 240, "spp": 2, "seed": 3, "poses": 2, "images_per_pose": 2,
                "exr": True, "splits": {"train": 0.5, "test": 0.5}},
    "randomize": {"exposure_s": [5e-5, 2e-4], "iso": [100, 200], "camera_dx_m": [-0.2, 0.2]},
}


@pytest.fixture(scope="module")
def config():
    return dataset_config_from_dict(copy.deepcopy(RAW))


@pytest.fixture(scope="module")
def written(config, tmp_path_factory):
    out = tmp_path_factory.mktemp("ds") / "a"
    write_dataset(config, out)
    return out


def _files(root):
    """The dataset's files (not the folder's lock and file record)."""
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*"))
            if p.is_file() and not p.name.startswith(".vlcsim")}


def test_same_config_and_seed_give_identical_bytes(config, written, tmp_path):
    write_dataset(config, tmp_path / "b")
    a, b = _files(written), _files(tmp_path / "b")
    assert a.keys() == b.keys() and len(a) == 1 + 4 * 4
    assert all(a[k] == b[k] for k in a)


@pytest.mark.slow
def test_worker_processes_rendering_give_identical_bytes(config, written, tmp_path):
    """The same engine as sweeps: both poses rendered in two worker processes (Dr.Jit at one
    thread each) and the images written there; the files equal the in-process run's."""
    write_dataset(config, tmp_path / "w", workers=2, render_workers=True)
    assert _files(tmp_path / "w") == _files(written)


def test_rerun_fills_gaps_only(config, written, tmp_path):
    import shutil

    out = tmp_path / "gaps"
    shutil.copytree(written, out)
    (out / "images" / "000001.png").unlink()
    (out / "labels" / "000002.json").unlink()
    keep = out / "images" / "000003.png"
    os.utime(keep, (1, 1))
    write_dataset(config, out)
    assert keep.stat().st_mtime == 1  # complete images are not rewritten
    assert _files(out) == _files(written)


def test_validator_reports_corrupted_truncated_and_missing_files(written, tmp_path):
    import shutil

    assert validate(written) == []
    out = tmp_path / "bad"
    shutil.copytree(written, out)
    png = out / "images" / "000000.png"
    png.write_bytes(png.read_bytes()[:100])  # truncated
    (out / "masks" / "000001.png").unlink()
    lab = out / "labels" / "000002.json"
    lab.write_text(lab.read_text().replace('"iso"', '"iso" ', 1))
    problems = validate(out)
    assert any("images/000000.png" in p and "checksum" in p for p in problems)
    assert any("masks/000001.png: missing" in p for p in problems)
    assert any("labels/000002.json" in p for p in problems)
    assert len(problems) == 3
    with pytest.raises(ParameterError, match="intact dataset"):
        load(out)
    (out / "manifest.json").write_text("{")
    assert validate(out)[0].startswith("manifest.json")


def test_cli_validate_exit_status(written, tmp_path):
    from vlcsim.cli import main

    assert main(["dataset", "--validate", str(written)]) == 0
    assert main(["dataset", "--validate", str(tmp_path / "none")]) == 2


def test_loader_splits_and_label_geometry(written, config):
    samples = load(written)
    assert [s.id for s in samples] == ["000000", "000001", "000002", "000003"]
    train, test = load(written, split="train"), load(written, split="test")
    assert len(train) == 2 and len(test) == 2
    assert not {s.labels["pose"] for s in train} & {s.labels["pose"] for s in test}
    with pytest.raises(ParameterError, match="split"):
        load(written, split="val")
    for s in samples:
        lab = s.labels
        assert s.image.shape == (240, 320, 3) and s.image.dtype == np.uint8
        assert s.radiance.shape == (240, 320, 3)
        assert config.randomize["exposure_s"][0] <= lab["exposure_s"] <= config.randomize["exposure_s"][1]
        mask = s.mask
        freqs = {led["led_id"]: led["frequency_hz"] for led in lab["leds"]}
        assert freqs == {"A": 600.0, "B": 900.0, "C": 1200.0, "D": 1500.0}
        for led in lab["leds"]:
            assert led["visible"]
            ys, xs = np.nonzero(mask == led["mask_value"])
            # The mask (from the LED's own basis image) is centred on the projected LED centre.
            assert abs(xs.mean() - led["centroid_px"][0]) < 1.0
            assert abs(ys.mean() - led["centroid_px"][1]) < 1.0
            x0, y0, x1, y1 = led["bbox_px"]
            assert x0 <= led["centroid_px"][0] <= x1 and y0 <= led["centroid_px"][1] <= y1
    phases = {round(led["phase_rad"], 9) for s in samples for led in s.labels["leds"]}
    assert len(phases) == 16  # random phase per LED per image


@pytest.mark.parametrize("change, name", [
    ({"dataset": {"colour": 1}}, "dataset.colour"),
    ({"dataset": {"splits": {"train": 0.5, "test": 0.6}}}, "dataset.splits"),
    ({"randomize": {"exposure_s": [2e-4, 1e-4]}}, "randomize.exposure_s"),
    ({"randomize": {"exposure_ms": 1}}, "randomize.exposure_ms"),
    ({"dataset": {"poses": 0}}, "dataset.poses"),
    ({"randomize": {"iso": [50, 400]}}, "randomize.iso"),      # below generic640's base ISO 100
    ({"randomize": {"iso": 12800}}, "randomize.iso"),          # above its max ISO 6400
])
def test_bad_dataset_configs(change, name):
    raw = copy.deepcopy(RAW)
    for table, values in change.items():
        raw[table].update(values)
    with pytest.raises(ParameterError) as err:
        dataset_config_from_dict(raw)
    assert err.value.name == name


def test_rerun_with_other_config_is_refused(written):
    raw = copy.deepcopy(RAW)
    raw["dataset"]["seed"] = 4
    with pytest.raises(ParameterError, match="another config: pass --overwrite"):
        write_dataset(dataset_config_from_dict(raw), written)
    assert json.loads((written / "manifest.json").read_text())["seed"] == 3


def test_a_video_config_writes_a_video_dataset_that_validates(tmp_path, capsys):
    """``vlcsim dataset`` on a ``[video]`` table writes a ``vlcsim-video`` sequence; ``--validate``
    recognises it and finds a corrupted frame; cluster options are refused for it."""
    from vlcsim.cli import main

    cfg = tmp_path / "v.toml"
    cfg.write_text('[video]\nframes = 2\nspp = 1\nseed = 4\nimage_format = "jpg"\n')
    assert main(["dataset", str(cfg), "--out", str(tmp_path / "v"), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary == {"dataset": str(tmp_path / "v"), "format": "vlcsim-video", "frames": 2}
    assert main(["dataset", "--validate", str(tmp_path / "v")]) == 0
    (tmp_path / "v" / "frames" / "000001.jpg").write_bytes(b"broken")
    assert main(["dataset", "--validate", str(tmp_path / "v")]) == 1
    assert main(["dataset", str(cfg), "--out", str(tmp_path / "w"), "--workers", "2"]) == 2
    assert "--workers=2" in capsys.readouterr().err


TINY = {"dataset": {"name": "tiny", "scene": "office", "camera": "generic640", "width": 160,
                    "height": 120, "spp": 1, "seed": 7, "poses": 1, "images_per_pose": 2,
                    "splits": {"train": 1.0}}}


def _tiny(seed=7):
    raw = copy.deepcopy(TINY)
    raw["dataset"]["seed"] = seed
    return dataset_config_from_dict(raw)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """A 2-image 160×120 dataset (seed 7) and a fresh one of seed 8."""
    root = tmp_path_factory.mktemp("tiny")
    write_dataset(_tiny(7), root / "seed7")
    write_dataset(_tiny(8), root / "seed8")
    return root / "seed7", root / "seed8"


def test_a_run_into_a_folder_another_run_is_writing_is_refused(tmp_path):
    """Two runs into one folder never interleave: the second finds the first's lock."""
    from vlcsim.folders import FolderLock

    out = tmp_path / "busy"
    out.mkdir()
    with FolderLock(out, "out"):
        with pytest.raises(ParameterError, match=r"no other vlcsim run is writing \(pid \d+"):
            write_dataset(_tiny(), out)
    assert sorted(p.name for p in out.iterdir()) == [".vlcsim.lock"]


def test_another_seed_is_refused_and_overwrite_replaces_every_file(tiny, tmp_path):
    """A seed-8 run into a seed-7 dataset — complete, or interrupted before its manifest — is
    refused (it would have kept the seed-7 images under a seed-8 manifest); with overwrite the
    folder equals a fresh seed-8 run's."""
    import shutil

    seed7, seed8 = tiny
    out = tmp_path / "ds"
    shutil.copytree(seed7, out)
    (out / "manifest.json").unlink()             # as if killed before the manifest
    (out / "images" / "000001.png").unlink()
    before = _files(out)
    with pytest.raises(ParameterError, match="another config: pass --overwrite"):
        write_dataset(_tiny(8), out)
    assert _files(out) == before
    write_dataset(_tiny(8), out, overwrite=True)
    assert _files(out) == _files(seed8) and validate(out) == []
    assert json.loads((out / "manifest.json").read_text())["seed"] == 8


def test_a_folder_with_user_files_is_refused_naming_one(tmp_path):
    out = tmp_path / "home"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    for overwrite in (False, True):
        with pytest.raises(ParameterError, match="'notes.txt', which vlcsim did not write"):
            write_dataset(_tiny(), out, overwrite=overwrite)
    assert sorted(p.name for p in out.iterdir()) == ["notes.txt"]  # not even a lock file


def _relabel(out, image_id, **changes):
    """Change an image's labels and update the manifest's checksum of them (a forged dataset)."""
    import hashlib

    lab_path = out / "labels" / f"{image_id}.json"
    lab = json.loads(lab_path.read_text())
    lab.update(changes)
    lab_path.write_text(json.dumps(lab))
    manifest = json.loads((out / "manifest.json").read_text())
    for e in manifest["images"]:
        if e["id"] == image_id:
            e["labels_sha256"] = hashlib.sha256(lab_path.read_bytes()).hexdigest()
    (out / "manifest.json").write_text(json.dumps(manifest))


@pytest.mark.parametrize("how", ["dotdot", "absolute", "symlink", "manifest"])
def test_validate_never_follows_a_path_out_of_the_folder(tiny, tmp_path, monkeypatch, how):
    """A label (or the manifest) naming a file outside the dataset, with its true checksum, is
    a problem, and that file is never read."""
    import hashlib
    import shutil

    from vlcsim import dataset

    out = tmp_path / "ds"
    shutil.copytree(tiny[0], out)
    outside = tmp_path / "outside.png"  # a valid image of the right size, outside the folder
    shutil.copy(out / "images" / "000000.png", outside)
    sha = hashlib.sha256(outside.read_bytes()).hexdigest()
    if how == "dotdot":
        _relabel(out, "000000", image="../outside.png", image_sha256=sha)
    elif how == "absolute":
        _relabel(out, "000000", image=str(outside), image_sha256=sha)
    elif how == "symlink":
        (out / "images" / "000000.png").unlink()
        (out / "images" / "000000.png").symlink_to(outside)
    else:
        shutil.copy(out / "labels" / "000000.json", tmp_path / "labels.json")
        manifest = json.loads((out / "manifest.json").read_text())
        manifest["images"][0]["labels"] = "../labels.json"
        (out / "manifest.json").write_text(json.dumps(manifest))
    read = []
    real = dataset._sha256
    monkeypatch.setattr(dataset, "_sha256", lambda p: read.append(p) or real(p))
    problems = validate(out)
    assert any("inside the folder" in p or "symlink" in p for p in problems), problems
    assert all("\n" not in p for p in problems)
    assert not [p for p in read if not p.resolve().is_relative_to(out.resolve())]


def test_validate_reports_a_stale_file_the_manifest_does_not_list(tiny, tmp_path):
    import shutil

    out = tmp_path / "ds"
    shutil.copytree(tiny[0], out)
    assert validate(out) == []
    shutil.copy(out / "images" / "000000.png", out / "images" / "000005.png")
    (out / "exr").mkdir()
    (out / "exr" / "000000.exr").write_bytes(b"an earlier exr = true run")
    assert validate(out) == ["exr/000000.exr: not in the manifest (a stale or foreign file)",
                             "images/000005.png: not in the manifest (a stale or foreign file)"]
