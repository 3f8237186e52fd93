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


def test_foreign_lights_in_the_interference_scene_get_no_id():
    # office_interference at 640×480: the 1330 Hz PWM downlight P1 (72 rows, duty 0.35) among
    # candidates at 2000 Hz and at its harmonics' neighbours (3·1330 = 3990 ≈ 4000 Hz): its
    # blob passes 14 dB at a candidate (the old rule's false id) but is no tag; the four tags
    # are found, the fluorescent strip, the 18 kHz downlight and the wall lights give nothing.
    from vlcsim.render import render
    from vlcsim.scene import load_scene
    from vlcsim.sensor import apply_sensor

    cam = get_preset("iphone6").scaled(640)
    scene = load_scene("office_interference", camera=cam, spp=2)
    plan = {"A": 2000.0, "B": 4000.0, "C": 5300.0, "D": 6650.0}
    waves = {k: Square(f, phase_rad=0.9 * i) for i, (k, f) in enumerate(plan.items())}
    frame = render(scene, exposure_s=1e-4, waveforms=waves, seed=3)
    img = apply_sensor(frame.radiance, camera=cam, exposure_s=1e-4, seed=4).image
    spectra = []
    dets = detect(img, camera=cam, candidates_hz=plan, spectra=spectra)
    cfw = np.linalg.inv(scene.world_from_camera)

    def pixel(led_id):
        led = next(x for x in scene.leds if x.led_id == led_id)
        uv = cam.camera_matrix @ (cfw @ np.r_[led.centre_m, 1.0])[:3]
        return uv[:2] / uv[2]

    found = {d.led_id: d for d in dets}
    assert sorted(found) == sorted(plan)
    for k, d in found.items():
        assert np.hypot(*(np.asarray(d.centroid_px) - pixel(k))) < 1.5
    p1 = pixel("P1")
    (region,) = [s for s in spectra if np.hypot(*(np.asarray(s.centroid_px) - p1)) < 5]
    assert max(region.snr_db.values()) >= 14.0  # the old rule would have named it
