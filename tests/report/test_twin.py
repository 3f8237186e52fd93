"""The ``twin`` report entry without the real photos: one note row (no number, no figure), which
the report accepts and writes; a number missing from an entry that ran is still refused."""

from __future__ import annotations

import json

import pytest

from vlcsim.report import _check_rows, run_report, twin, write_report
from vlcsim.report.entry import Entry, row


def test_absent_photos_give_one_note_row(tmp_path, monkeypatch):
    monkeypatch.delenv(twin.PHOTOS_ENV, raising=False)
    monkeypatch.setattr(twin, "REAL", tmp_path / "no_photos")
    (entry,) = run_report(tmp_path / "out", scale="tiny", only="twin")
    assert entry.figures == [] and len(entry.rows) == 1
    (note,) = entry.rows
    assert note["thesis"] is None and note["vlcsim"] is None and note["difference"] is None
    assert "absent" in note["note"] and str(tmp_path / "no_photos") in note["note"]
    index, data = write_report([entry], tmp_path / "out", scale="tiny", seed=0)
    assert json.loads(data.read_text(encoding="utf-8"))[0]["vlcsim"] is None
    assert "| twin | real Luxapose photos | — | — |" in index.read_text(encoding="utf-8")


def test_a_missing_number_beside_computed_rows_is_refused():
    note = {"quantity": "q", "thesis": None, "vlcsim": None, "unit": "", "difference": None, "note": ""}
    with pytest.raises(ValueError, match="not a computed"):
        _check_rows(Entry("x", "x", [], [row("r", None, 1.0, "", ""), note]))


def test_a_photo_the_twin_cannot_pose_is_a_computed_row(tmp_path, monkeypatch):
    """The full entry takes every JPEG in the photos folder; one of another camera's aspect ratio
    (4:3, not the Lumia's 7712:4352) is a row of 0 LEDs compared that says why, and the report
    accepts it."""
    import cv2
    import numpy as np

    cv2.imwrite(str(tmp_path / "other_phone.jpg"), np.zeros((48, 64, 3), np.uint8))
    monkeypatch.delenv(twin.PHOTOS_ENV, raising=False)
    monkeypatch.setattr(twin, "REAL", tmp_path)
    assert twin.photos_in(tmp_path) == ["other_phone.jpg"]
    entry = twin.run("full", tmp_path / "out")
    (only,) = entry.rows
    assert only["vlcsim"] == 0.0 and "not posed" in only["note"] and "aspect ratio" in only["note"]
    _check_rows(entry)


def test_photos_folder_is_the_option_then_the_environment_then_the_checkouts(tmp_path, monkeypatch):
    monkeypatch.delenv(twin.PHOTOS_ENV, raising=False)
    monkeypatch.setattr(twin, "REAL", tmp_path / "checkout_photos")
    assert twin.photos_folder() is None  # installed: no checkout folder beside the package
    (tmp_path / "checkout_photos").mkdir()
    assert twin.photos_folder() == tmp_path / "checkout_photos"
    monkeypatch.setenv(twin.PHOTOS_ENV, str(tmp_path / "env"))
    assert twin.photos_folder() == tmp_path / "env"
    assert twin.photos_folder(tmp_path / "option") == tmp_path / "option"


def test_a_photos_folder_without_the_photo_is_one_note_line(tmp_path, monkeypatch):
    """--photos (or the environment's folder) without small_blob.jpg: the entry is a note that
    says so, and the report's progress shows it in one line."""
    monkeypatch.delenv(twin.PHOTOS_ENV, raising=False)
    empty = tmp_path / "photos"
    empty.mkdir()
    said = []
    (entry,) = run_report(tmp_path / "out", scale="tiny", only="twin", photos=empty,
                          progress=said.append)
    (note,) = entry.rows
    assert note["vlcsim"] is None and "small_blob.jpg" in note["note"] and str(empty) in note["note"]
    assert "--photos" in note["note"] and twin.PHOTOS_ENV in note["note"]
    assert said[-1] == f"[1/1] twin: {note['note']}" and "\n" not in said[-1]
    assert "--photos" in entry.command and str(empty) in entry.command
    monkeypatch.setenv(twin.PHOTOS_ENV, str(tmp_path / "nowhere"))
    (note,) = twin.run("tiny", tmp_path / "out").rows
    assert f"the photos folder {tmp_path / 'nowhere'} is absent" in note["note"]


def test_report_refuses_a_missing_photos_folder(tmp_path, capsys):
    from vlcsim.cli import main

    assert main(["report", "--tiny", "--only", "twin", "--photos", str(tmp_path / "no"),
                 "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--photos" in err and str(tmp_path / "no") in err
    assert not (tmp_path / "out").exists()
