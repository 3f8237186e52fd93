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
    (4:3, not the Lumia's 7712:4352) is taken as a crop of the sensor, shows no LED, and is a row
    of 0 LEDs compared that says why, and the report accepts it."""
    import cv2
    import numpy as np

    cv2.imwrite(str(tmp_path / "other_phone.jpg"), np.zeros((48, 64, 3), np.uint8))
    monkeypatch.delenv(twin.PHOTOS_ENV, raising=False)
    monkeypatch.setattr(twin, "REAL", tmp_path)
    assert twin.photos_in(tmp_path) == ["other_phone.jpg"]
    entry = twin.run("full", tmp_path / "out")
    (only,) = entry.rows
    assert only["vlcsim"] == 0.0 and "not posed" in only["note"] and "three" in only["note"]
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


def test_rig_map_is_the_experiments_map():
    """The report's LED map (from the bundled scene) is experiments/luxapose_rig_map.toml."""
    from pathlib import Path

    from vlcsim.positioning.locate import load_map

    path = Path(__file__).resolve().parents[2] / "experiments" / "luxapose_rig_map.toml"
    expected = {m.led_id: (m.frequency_hz, m.position_m) for m in load_map(path)}
    found = {m.led_id: (m.frequency_hz, m.position_m) for m in twin.rig_map()}
    assert set(found) == set(expected)
    for led, (f, pos) in expected.items():
        assert found[led][0] == f and found[led][1] == pytest.approx(pos, abs=1e-6)


def test_fit_rows_report_in_sample_and_cross_validated_numbers(monkeypatch, tmp_path):
    """fit_rows (cross-validation stubbed): two computed rows, in sample and cross-validated,
    with the folds in the note and the share in the summary; the report accepts them."""
    import vlcsim.twin

    def fold(train, test, met, total):
        return {"train": train, "test": test, "criteria_met": met, "criteria_total": total,
                "fit": {"leds": {"4000": {"radius_m": 0.047}}, "beam_n": 1.8}}

    monkeypatch.setattr(vlcsim.twin, "pose_photo", lambda path, *a: path.name)
    monkeypatch.setattr(vlcsim.twin, "cross_validation", lambda posed, **_: {
        "in_sample": fold(list(posed), list(posed), 44, 56),
        "folds": [fold([posed[0]], [posed[1]], 15, 21), fold([posed[1]], [posed[0]], 25, 35)],
        "criteria_met": 40, "criteria_total": 56})
    rows, clause = twin.fit_rows(tmp_path, spp=2, draws=1)
    assert [r["vlcsim"] for r in rows] == [44.0, 40.0] and rows[1]["unit"] == "of 56"
    assert "scored on 2014-02-27--18-15-03-62.jpg: 15 of 21" in rows[1]["note"]
    assert clause.endswith("40 of 56 (71%) cross-validated")
    _check_rows(Entry("twin", "t", [], rows))
