"""``vlcsim plan``: with --json stdout is one JSON document with the issue's keys; the outputs;
bad input is one line naming the parameter, exit status 2."""

from __future__ import annotations

import json

import pytest

from vlcsim.cli import main

TINY = ["--cameras", "pixel4,iphone6", "--width", "320", "--grid-step", "1.0", "--poses", "2",
        "--max-evaluations", "6"]


@pytest.mark.slow
def test_json_contract_and_outputs(tmp_path, capsys):
    out = tmp_path / "plan"
    assert main(["plan", "4x4x3", "--leds", "4", "--check-points", "0", "--out", str(out),
                 "--json", *TINY]) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)     # exactly one document
    assert "coverage_fraction" in captured.err    # the table went to stderr
    for key in ("coverage_fraction", "p90_position_error_m", "plan", "checked_points",
                "prediction_agreement"):
        assert key in doc
    assert 0.0 <= doc["coverage_fraction"] <= 1.0
    # the p90 over the poses with a fix never exceeds the one that counts no fix as infinite
    assert 0.0 < doc["fix_fraction"] <= 1.0 and doc["p90_position_error_with_fix_m"] > 0
    if doc["p90_position_error_m"] is not None:
        assert doc["p90_position_error_with_fix_m"] <= doc["p90_position_error_m"]
    else:
        assert doc["fix_fraction"] < 0.9
    assert len(doc["plan"]["leds"]) == 4
    assert all(v["safe"] for v in doc["plan"]["check"].values())
    assert {led["frequency_hz"] for led in doc["plan"]["leds"]} <= set(doc["plan"]["channels_hz"])
    assert set(doc["prediction_agreement"]) >= {"decode_agreement_fraction", "p90_error_ratio"}
    o = doc["optimisation"]
    assert o["leds"] == 4 and o["evaluations"] <= 6 + 2
    assert o["optimised"]["coverage_fraction"] >= o["regular_grid_on_sites"]["coverage_fraction"]
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(".")) == [
        "coverage.png", "error.png", "plan.json", "tags.png"]
    assert json.loads((out / "plan.json").read_text())["plan"] == doc["plan"]
    # the layout of a plan.json evaluates again, to the same coverage
    assert main(["plan", "4x4x3", "--layout", str(out / "plan.json"), "--check-points", "0",
                 "--json", *TINY[:-2]]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["layout_source"] == "layout file"
    assert [p["position_m"] for p in again["plan"]["leds"]] == \
        [p["position_m"] for p in doc["plan"]["leds"]]


@pytest.mark.slow
def test_rendered_check_on_a_bundled_room(capsys):
    assert main(["plan", "office", "--check-points", "1", "--json", *TINY[:-2]]) == 0
    doc = json.loads(capsys.readouterr().out)
    pts = doc["checked_points"]
    assert len(pts) == 2 and {p["camera"] for p in pts} == {"pixel4", "iphone6"}
    for p in pts:
        assert {"predicted", "simulated", "decode_agrees"} <= set(p)
        assert set(p["predicted"]) >= {"decodable", "error_m", "method"}
    a = doc["prediction_agreement"]
    assert a["points"] == 2
    assert a["decode_agreement_fraction"] == pytest.approx(
        sum(p["decode_agrees"] for p in pts) / 2)


@pytest.mark.parametrize("argv, name", [
    (["4x4x1", "--cameras", "pixel4", "--leds", "4"], "room"),
    (["4x4x3", "--cameras", "nosuch", "--leds", "4"], "camera"),
    (["4x4x3", "--cameras", "pixel4"], "leds"),
    (["4x4x3", "--cameras", "pixel4", "--leds", "4", "--exposure-range", "1e-3"],
     "exposure_range"),
])
def test_bad_input_is_one_line_exit_2(argv, name, capsys):
    assert main(["plan", *argv, "--json"]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"vlcsim plan: error: {name}=")
