"""The ``twin`` report entry without the real photos: one note row (no number, no figure), which
the report accepts and writes; a number missing from an entry that ran is still refused."""

from __future__ import annotations

import json

import pytest

from vlcsim.report import _check_rows, run_report, twin, write_report
from vlcsim.report.entry import Entry, row


def test_absent_photos_give_one_note_row(tmp_path, monkeypatch):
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
    monkeypatch.setattr(twin, "REAL", tmp_path)
    assert twin.photos_in(tmp_path) == ["other_phone.jpg"]
    entry = twin.run("full", tmp_path / "out")
    (only,) = entry.rows
    assert only["vlcsim"] == 0.0 and "not posed" in only["note"] and "aspect ratio" in only["note"]
    _check_rows(entry)
