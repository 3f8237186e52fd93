"""Detector on rendered + sensor frames of the bundled ``office`` and ``wall_plain`` scenes."""

import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("mitsuba")
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "experiments"))

from detection_sweep import match, office_source  # noqa: E402
from readout_calibration import wall_source  # noqa: E402

from vlcsim.camera import get_preset  # noqa: E402
from vlcsim.detect import detect  # noqa: E402
from vlcsim.detect.background import profile, to_gray  # noqa: E402
from vlcsim.detect.calibration import calibrate_row_time  # noqa: E402
from vlcsim.waveforms import Constant, Square  # noqa: E402

OFFICE_PLAN = {"A": 1450.0, "B": 3600.0, "C": 5050.0, "D": 6500.0}


def test_the_office_plan_is_safe():
    from vlcsim.detect.plans import check_plan
    cam = get_preset("iphone6").scaled(640)
    assert check_plan(cam, OFFICE_PLAN, exposure_s=1e-4, samples=45, min_level_db=-20.0).safe


@pytest.fixture(scope="module")
def office():
    return office_source(width=640, spp=2)


def test_office_ids_and_centroids(office):
    cam, centres, frame = office
    # A plan vlcsim.detect.plans finds safe for 45-row blobs (harmonics above −20 dB).
    tags = OFFICE_PLAN
    waves = {k: Square(f, phase_rad=0.7 * i) for i, (k, f) in enumerate(tags.items())}
    dets = detect(frame(waves, 1e-4, noise_seed=3), camera=cam, candidates_hz=tags)
    assert sorted(d.led_id for d in dets) == sorted(tags)
    found = match(dets, centres, max_px=1.5)  # square panels: up to 0.9 px measured (docs/detect.md)
    assert sorted(found) == sorted(tags)
    for k, d in found.items():
        assert d.led_id == k and d.snr_db >= 14


def test_office_unmodulated_and_dark_frames_give_no_ids(office):
    cam, centres, frame = office
    tags = OFFICE_PLAN
    for level in (0.0, 1.0):
        img = frame({k: Constant(level) for k in centres}, 1e-4, noise_seed=5)
        assert detect(img, camera=cam, candidates_hz=tags) == []


def test_row_time_recovered_from_rendered_wall_frames():
    cam = get_preset("iphone6").scaled(408)
    frame, _ = wall_source(cam, spp=2)
    freqs = np.array([230.0, 520.0, 870.0, 1230.0, 1610.0, 1980.0])
    profiles = [profile(to_gray(frame(Square(f, phase_rad=0.3 * i), 1e-4, noise_seed=i)))
                for i, f in enumerate(freqs)]
    fit = calibrate_row_time(profiles, freqs)
    assert fit.row_time_s == pytest.approx(cam.row_time_s, rel=0.01)
    assert fit.stderr_s < 0.005 * cam.row_time_s
