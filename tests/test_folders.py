"""Output folders: one writer at a time, only recorded files removed, foreign files refused by
name, manifest paths kept inside the folder, provenance with the git revision."""

from __future__ import annotations

import re

import pytest

from vlcsim.errors import ParameterError
from vlcsim.folders import (
    LOCK,
    RECORD,
    FolderLock,
    OutputFolder,
    Record,
    Series,
    git_revision,
    inside,
    provenance,
    read_record,
    remove_owned,
    unexpected_files,
)


def _record(**kw) -> Record:
    return Record(kind="vlcsim-test", files=frozenset({"manifest.json"}),
                  series=(Series("frames/{}.png", (3,), width=6),), **kw)


def _run(folder, record: Record, names) -> None:
    """What a run does: record its files, then write them."""
    folder.start(record)
    for n in names:
        (folder.path / n).parent.mkdir(parents=True, exist_ok=True)
        (folder.path / n).write_text(n)


def test_a_second_writer_is_refused_naming_the_folder_and_holder(tmp_path):
    with FolderLock(tmp_path, "out"):
        with pytest.raises(ParameterError) as err:
            FolderLock(tmp_path, "out")
        with pytest.raises(ParameterError, match="no other vlcsim run"):
            OutputFolder(tmp_path, "vlcsim-test")
    message = str(err.value)
    assert "\n" not in message and str(tmp_path) in message
    assert re.search(r"pid \d+ holds it", message)
    FolderLock(tmp_path, "out").release()  # free once released


def test_the_lock_file_is_never_followed_through_a_symlink(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK).symlink_to(victim)
    with pytest.raises(ParameterError, match="lock file"):
        FolderLock(out, "out")
    assert victim.read_text() == "precious"


def test_series_and_temporaries():
    s = Series("frames/{}.png", (3,), width=6)
    assert "frames/000002.png" in s and "frames/000003.png" not in s
    assert "frames/2.png" not in s and "frames/0000002.png" not in s
    grid = Series("snr_db/c/{}", (2, 3))
    assert "snr_db/c/1/2" in grid and "snr_db/c/2/0" not in grid and "snr_db/c/01/0" not in grid
    r = _record()
    assert r.owns("frames/.000001.png.k3j_x9ab.png")       # vlcsim.io.atomic_path
    assert r.owns(".manifest.json.abcdefgh.json") and r.owns(LOCK) and r.owns(RECORD)
    assert r.owns("manifest." + "0" * 32 + ".partial")      # zarr's LocalStore
    assert not r.owns("frames/notes.txt") and not r.owns(".notes.txt.abcdefgh")


def test_a_folder_with_a_foreign_file_is_refused_naming_it(tmp_path):
    (tmp_path / "thesis.tex").write_text("mine")
    for overwrite in (False, True):
        with pytest.raises(ParameterError) as err:
            OutputFolder(tmp_path, "vlcsim-test", overwrite=overwrite)
        assert "'thesis.tex', which vlcsim did not write" in str(err.value)
        assert "\n" not in str(err.value)
    assert (tmp_path / "thesis.tex").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thesis.tex"]  # not even a lock file


def test_a_previous_output_is_refused_unless_overwrite_which_removes_only_it(tmp_path):
    with OutputFolder(tmp_path / "v", "vlcsim-test") as folder:
        assert folder.state == "new"
        _run(folder, _record(), ["manifest.json", "frames/000000.png", "frames/000001.png",
                                 "frames/000002.png"])
    assert read_record(tmp_path / "v").kind == "vlcsim-test"
    with pytest.raises(ParameterError, match="pass --overwrite"):
        OutputFolder(tmp_path / "v", "vlcsim-test")
    with OutputFolder(tmp_path / "v", "vlcsim-test", overwrite=True) as folder:
        assert folder.state == "replace"
        _run(folder, _record(), ["manifest.json", "frames/000000.png"])
    # the previous run's frames 1 and 2 are gone: nothing stale is left
    assert sorted(p.name for p in (tmp_path / "v" / "frames").iterdir()) == ["000000.png"]
    key = _record(key="abc")
    with OutputFolder(tmp_path / "w", "vlcsim-test") as folder:
        _run(folder, key, ["manifest.json"])
    with OutputFolder(tmp_path / "w", "vlcsim-test", resume_key="abc") as folder:
        assert folder.state == "resume"  # the same config completes its own output
    with pytest.raises(ParameterError, match="of another config"):
        OutputFolder(tmp_path / "w", "vlcsim-test", resume_key="xyz")


def test_a_symlink_in_place_of_a_recorded_folder_is_foreign_and_never_followed(tmp_path):
    outside = tmp_path / "photos"
    outside.mkdir()
    (outside / "000000.png").write_text("holiday")
    out = tmp_path / "v"
    with OutputFolder(out, "vlcsim-test") as folder:
        _run(folder, _record(), ["manifest.json"])
    (out / "frames").symlink_to(outside, target_is_directory=True)
    with pytest.raises(ParameterError, match="'frames', which vlcsim did not write"):
        OutputFolder(out, "vlcsim-test", overwrite=True)
    (out / "frames").unlink()
    (out / "frames").mkdir()
    (out / "frames" / "000000.png").symlink_to(outside / "000000.png")  # a recorded name
    assert remove_owned(out, _record()) == 2
    assert (outside / "000000.png").read_text() == "holiday"  # the link went, not its target


def test_a_failed_run_leaves_no_folder_it_created(tmp_path):
    with pytest.raises(RuntimeError), OutputFolder(tmp_path / "new", "vlcsim-test"):
        raise RuntimeError("render failed")
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize("rel", ["../secret.png", "/etc/passwd", "a/../../x", "", 3, None])
def test_inside_refuses_paths_out_of_the_folder(tmp_path, rel):
    (tmp_path / "d").mkdir()
    with pytest.raises(ParameterError) as err:
        inside(tmp_path / "d", rel, what="image")
    assert err.value.name == "image" and "\n" not in str(err.value)


def test_inside_resolves_symlinks(tmp_path):
    (tmp_path / "d").mkdir()
    (tmp_path / "secret").write_text("x")
    (tmp_path / "d" / "link.png").symlink_to(tmp_path / "secret")
    with pytest.raises(ParameterError, match="symlink"):
        inside(tmp_path / "d", "link.png")
    assert inside(tmp_path / "d", "./images/a.png") == tmp_path / "d" / "images" / "a.png"


def test_unexpected_files_are_listed(tmp_path):
    for n in ("manifest.json", "frames/000000.png", "frames/000005.png", LOCK, RECORD):
        (tmp_path / n).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / n).write_text("x")
    assert unexpected_files(tmp_path, {"manifest.json", "frames/000000.png"}) == [
        "frames/000005.png: not in the manifest (a stale or foreign file)"]


def test_provenance_has_the_version_and_the_git_revision(tmp_path):
    rev = provenance()["git_revision"]
    assert rev is None or re.fullmatch(r"[0-9a-f]{40}(\+dirty)?", rev)
    assert git_revision(str(tmp_path)) is None  # not a checkout (an installed package)
    (tmp_path / "__init__.py").write_text("")
    assert git_revision(str(tmp_path)) is None
