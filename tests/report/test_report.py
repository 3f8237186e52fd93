"""``vlcsim report --tiny``: every entry runs, its numbers are computed and reproduce the thesis
where the simulator must (τ_row, Table 3.1, the 14 dB crossing, the exposure null), and
``index.md`` links every figure."""

from __future__ import annotations

import contextlib
import io
import json
import math
import re

import pytest

from vlcsim.camera import get_preset
from vlcsim.cli import main
from vlcsim.report import ENTRIES, twin

#: The tests here share one report build (about 30 s): the module is the slow tier as a whole.
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main(["report", "--tiny", "--out", str(out), "--seed", "3", "--json"])
    assert status == 0, stderr.getvalue()
    summary = json.loads(stdout.getvalue())  # stdout is exactly one JSON document
    rows = json.loads((out / "report.json").read_text(encoding="utf-8"))
    return out, summary, rows


def value(rows, entry, quantity):
    (match,) = [r for r in rows if r["entry"] == entry and r["quantity"] == quantity]
    return match


def test_schema_every_value_computed_and_finite(report):
    _, summary, rows = report
    assert [e["name"] for e in summary["entries"]] == list(ENTRIES)
    assert rows and {r["entry"] for r in rows} == set(ENTRIES)
    for r in rows:
        assert {"quantity", "thesis", "vlcsim", "unit", "difference"} <= set(r)
        if r["entry"] == "twin" and not twin.REAL.is_dir():  # the absent-photos note
            assert r["vlcsim"] is None and r["thesis"] is None and "absent" in r["note"]
            continue
        assert isinstance(r["vlcsim"], float) and math.isfinite(r["vlcsim"]), r
        if r["thesis"] is None:
            assert r["difference"] is None
        else:
            assert r["difference"] == pytest.approx(r["vlcsim"] - r["thesis"], abs=1e-12)
    # Rows with a thesis number cite where it is published.
    assert all(re.search(r"(Fig\.|Table|§|p\. )\s*\d", r["note"]) for r in rows
               if r["thesis"] is not None)


def test_fitted_row_time_recovers_the_preset(report):
    tau_us = value(report[2], "fig3_2", "τ_row (fitted slope)")["vlcsim"]
    assert tau_us * 1e-6 == pytest.approx(get_preset("iphone6").row_time_s, rel=0.01)


@pytest.mark.parametrize("window, main_lobe, side_lobe", [("rect", 2, -13.26), ("hann", 4, -31.47),
                                                          ("hamming", 4, -42.7),
                                                          ("blackman", 6, -58.1)])
def test_table3_1_measured_windows(report, window, main_lobe, side_lobe):
    rows = report[2]
    ml = value(rows, "table3_1", f"{window}: main-lobe width (null to null)")
    sl = value(rows, "table3_1", f"{window}: highest side lobe")
    hp = value(rows, "table3_1", f"{window}: −3 dB main-lobe width")
    assert ml["vlcsim"] == pytest.approx(main_lobe, abs=1e-3) and ml["thesis"] == main_lobe
    # Harris (1978): −13.26, −31.47, −42.7, −58.1 dB; the thesis rounds (and lists −61.5 dB
    # for a Blackman variant).
    assert sl["vlcsim"] == pytest.approx(side_lobe, abs=0.3)
    assert abs(sl["difference"]) <= 3.5
    assert hp["vlcsim"] == pytest.approx(hp["thesis"], abs=0.02)


def test_detection_probability_crosses_half_at_the_14_db_rule(report):
    crossing = value(report[2], "snr_detection", "true SNR where detection probability = 50%")
    assert crossing["thesis"] == 14.0
    assert crossing["vlcsim"] == pytest.approx(14.0, abs=1.0)


def test_exposure_null_and_contrast_cases(report):
    rows = report[2]
    null = value(rows, "fig3_5", "first response null (minimum over 0.9–1.1 kHz)")
    assert null["vlcsim"] == pytest.approx(1000.0, abs=5.0)
    assert value(rows, "fig3_5", "contrast (a) period > τ_exp, 400 Hz")["vlcsim"] == \
        pytest.approx(1000.0, rel=0.02)  # P·τ_exp, within one row's step
    assert value(rows, "fig3_5", "contrast (b) period = τ_exp, 1000 Hz")["vlcsim"] == \
        pytest.approx(0.0, abs=1e-3)
    step = value(rows, "fig3_5", "largest adjacent-row step, case (c)")
    assert step["vlcsim"] == pytest.approx(12.65, rel=0.01)


def test_rolling_shutter_timing_is_consistent_and_frame_time_is_not(report):
    rows = report[2]
    nees = {t: value(rows, "ekf_improved", f"mean position NEES at 1 m/s, {t} timing (projected)")
            for t in ("rolling", "frame")}
    # At 1 m/s a 480-row readout moves the phone by ~1 cm: ignoring it (frame time) makes the
    # filter overconfident; stamping each LED at its row keeps the NEES near its dof, 3.
    assert nees["frame"]["vlcsim"] > 20 * nees["rolling"]["vlcsim"]
    band = {t: value(rows, "ekf_improved", f"steps with the position NEES in its 95% band at 1 m/s, "
                     f"{t} timing (projected)")["vlcsim"] for t in ("rolling", "frame")}
    assert band["rolling"] >= 0.5 > 0.1 >= band["frame"]
    assert value(rows, "ekf_improved", "RMSE ratio rolling / frame timing at 1 m/s (projected)")[
        "vlcsim"] < 1.0


def test_false_id_upper_bound_is_wilsons(report):
    rows = report[2]
    z2 = 1.959963984540054 ** 2
    for plan in ("safe", "harmonic"):
        n = value(rows, "false_ids", f"{plan} plan: frames")["vlcsim"]
        upper = value(rows, "false_ids", f"{plan} plan: frames with a false id, Wilson 95% upper bound")
        assert n >= 2
        if value(rows, "false_ids", f"{plan} plan: false ids")["vlcsim"] == 0:
            assert upper["vlcsim"] == pytest.approx(z2 / (n + z2), rel=1e-9)  # Wilson, k = 0
        assert 0.0 < upper["vlcsim"] <= 1.0
    # The checker's safe plan finds every tag the detector sees at ≥ 14 dB.
    assert value(rows, "false_ids", "safe plan: detection rate of tags at SNR ≥ 14 dB")["vlcsim"] == 1.0


@pytest.mark.skipif(not twin.REAL.is_dir(), reason="real photos absent")
def test_twin_4000_hz_window_has_the_real_band_period(report):
    """The twin's native-timing window of small_blob.jpg's 4000 Hz LED: its band period is the
    photo's within 2 %, and the criteria count agrees with the rows."""
    rows = report[2]
    key = "small_blob.jpg LED 4000 Hz"
    real, sim = (value(rows, "twin", f"{key}: period_px, {w}")["vlcsim"] for w in ("real photo", "twin"))
    assert sim == pytest.approx(real, rel=0.02)
    # 4000 Hz at τ_row 1/(4000·period): the photo's period is the rig's frequency over the row rate.
    assert real * 4000.0 * get_preset("lumia1020").row_time_s == pytest.approx(1.0, rel=0.02)
    met = value(rows, "twin", f"{key}: criteria met")["vlcsim"]
    passed = {r["quantity"].split(": ")[1].split(",")[0] for r in rows if r["entry"] == "twin"
              and r["quantity"].startswith(key) and r["note"].endswith("pass")}
    assert met == len(passed) and "period_px" in passed
    assert value(rows, "twin", "small_blob.jpg: PnP camera height")["vlcsim"] == pytest.approx(1.77, abs=0.05)


def test_index_links_every_figure_and_each_exists(report):
    out, summary, _ = report
    index = (out / "index.md").read_text(encoding="utf-8")
    linked = set(re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", index))
    figures = {str(p) for e in summary["entries"] for p in e["figures"]}
    assert {str(out / p) for p in linked} == figures
    for p in linked:
        assert (out / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for e in summary["entries"]:
        assert f"--only {e['name']}" in e["command"] and e["command"] in index
    assert "| quantity | thesis | vlcsim | difference |" in index
    # Every table line has its columns (a "|" inside a cell is escaped).
    for line in index.splitlines():
        if line.startswith("|"):
            assert len(re.findall(r"(?<!\\)\|", line)) in (5, 8), line


def test_unknown_entry_is_one_line_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "r"
    assert main(["report", "--tiny", "--only", "fig3_2,nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vlcsim report: error: only='nope': expected")
    assert not out.exists()
