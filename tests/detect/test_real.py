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
