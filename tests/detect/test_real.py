"""Real Lumia 1020 photos of the Luxapose rig (not part of the project: skipped when absent)."""

import json
from pathlib import Path

import pytest

from vlcsim.cli import main

REAL = Path(__file__).resolve().parents[3] / "shared" / "real" / "luxapose"
FREQS = [2000, 2500, 3000, 3500, 4000]
pytestmark = pytest.mark.skipif(not REAL.is_dir(), reason="real photos not available")


def _detect(name, capsys, *extra):
    assert main(["detect", str(REAL / name), "--camera", "lumia1020", *extra, "--json"]) == 0
    return json.loads(capsys.readouterr().out.strip().splitlines()[-1])


@pytest.mark.slow
@pytest.mark.parametrize(("name", "axis", "expected"), [
    ("small_blob.jpg", 0, {2000, 2500, 3000, 3500, 4000}),
    ("2014-02-27--18-15-03-62.jpg", 1, {3000, 3500, 4000}),
])
def test_every_led_found_once_at_its_frequency(name, axis, expected, capsys):
    out = _detect(name, capsys, "--candidates-hz", ",".join(map(str, FREQS)))
    assert out["readout_axis"] == axis
    found = [round(d["frequency_hz"]) for d in out["detections"]]
    assert sorted(found) == sorted(expected)  # each once, no false ids
    # Without candidates, the estimated peaks lie within one 500 Hz channel of the tags.
    free = _detect(name, capsys)
    est = sorted(d["frequency_hz"] for d in free["detections"])
    assert len(est) == len(expected)
    for f, true in zip(est, sorted(expected), strict=True):
        assert abs(f - true) < 250


@pytest.mark.slow
@pytest.mark.parametrize(("name", "expected"), [
    ("small_blob.jpg", {2000, 3000, 4000}),
    ("2014-02-27--18-15-03-62.jpg", {3000, 4000}),
])
def test_leds_not_among_the_candidates_get_no_id(name, expected, capsys):
    # experiments/false_ids.py's "issue" plan: 2500 and 3500 Hz are not candidates. The thesis's
    # rule named the 2500 Hz LED 2000 and the 3500 Hz LED 4000 (within half a main lobe of an
    # 80-row blob); the CFAR rule's frequency fit puts them 20–25% off every candidate.
    out = _detect(name, capsys, "--candidates-hz", "2000,3000,4000,5000")
    assert sorted(round(d["frequency_hz"]) for d in out["detections"]) == sorted(expected)
    for d in out["detections"]:
        assert d["decision"] == "cfar" and d["p_value"] <= 1e-3
        assert abs(d["peak_frequency_hz"] - d["frequency_hz"]) <= 0.03 * d["frequency_hz"]
    old = _detect(name, capsys, "--candidates-hz", "2000,3000,4000,5000", "--decision", "snr")
    assert len(old["detections"]) > len(expected)  # the neighbours' ids the old rule gave
