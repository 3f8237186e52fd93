"""LED blobs and the full detector on synthetic band frames (exact waveform window means)."""

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.detect import detect, find_blobs, readout_axis_from_bands, resolve_camera
from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8
from vlcsim.errors import ParameterError
from vlcsim.waveforms import Constant, Square

CAM = get_preset("iphone6").scaled(640, 480)  # τ_row = 64.5 µs
CANDIDATES = [1000.0, 1500.0, 2000.0, 2500.0]
LEDS = [DiscLed((150, 120), 30, Square(1000.0, phase_rad=0.3)),
        DiscLed((450, 300), 40, Square(2000.0, phase_rad=1.3)),
        DiscLed((300, 400), 25, Constant())]


def _frame(leds=LEDS, seed=0, **kw):
    f = band_frame(CAM, leds=leds, exposure_s=1e-4, ambient=0.05, noise_sigma=0.01, seed=seed,
                   **kw)
    return to_uint8(f, white=1.0)


def test_banded_disc_is_one_blob_with_its_centroid():
    # 1 kHz, 1e-4 s exposure: 15.5-row period with dark bands of ~6 rows inside each disc.
    blobs = find_blobs(_frame().astype(np.float32), merge_gap_px=1 / (1000 * CAM.row_time_s))
    assert len(blobs) == 3
    for led in LEDS:
        near = [b for b in blobs if np.hypot(b.centroid_px[0] - led.centre_px[0],
                                             b.centroid_px[1] - led.centre_px[1]) < 3]
        assert len(near) == 1
        b = near[0]
        assert abs(b.centroid_px[0] - led.centre_px[0]) < 0.5  # bands do not bias x
        x0, y0, x1, y1 = b.bbox_px
        assert x1 - x0 == pytest.approx(2 * led.radius_px + 1, abs=2)


def test_ids_centroids_and_rejection_of_the_unmodulated_light():
    dets = detect(_frame(), camera="iphone6", candidates_hz=CANDIDATES)
    assert sorted(d.led_id for d in dets) == [0, 2]  # the constant light is rejected
    for d in dets:
        led = LEDS[0] if d.led_id == 0 else LEDS[1]
        assert d.frequency_hz == CANDIDATES[d.led_id]
        assert d.snr_db >= 14.0
        assert np.hypot(d.centroid_px[0] - led.centre_px[0],
                        d.centroid_px[1] - led.centre_px[1]) < 3
        assert d.peak_frequency_hz == pytest.approx(d.frequency_hz, rel=0.05)
        assert d.readout_axis == 0


def test_mapping_ids_and_free_frequency_estimate():
    dets = detect(_frame(), camera=CAM, candidates_hz={"A": 1000.0, "B": 2000.0})
    assert {d.led_id for d in dets} == {"A", "B"}
    free = detect(_frame(), camera=CAM)
    assert sorted(round(d.frequency_hz, -2) for d in free) == [1000.0, 2000.0]
    assert all(d.led_id is None for d in free)


def test_portrait_image_has_its_rows_along_x():
    img = _frame()
    dets = detect(np.ascontiguousarray(img.T), camera="iphone6", candidates_hz=CANDIDATES)
    land = {d.led_id: d for d in detect(img, camera="iphone6", candidates_hz=CANDIDATES)}
    assert {d.led_id for d in dets} == set(land)
    for d in dets:
        assert d.readout_axis == 1
        np.testing.assert_allclose(d.centroid_px, land[d.led_id].centroid_px[::-1])
        assert d.snr_db == pytest.approx(land[d.led_id].snr_db)


def test_no_false_ids_without_leds():
    for seed in range(5):
        assert detect(_frame(leds=[LEDS[2]], seed=seed), camera=CAM,
                      candidates_hz=CANDIDATES) == []
        assert detect(_frame(leds=[], seed=seed), camera=CAM, candidates_hz=CANDIDATES) == []


def test_tags_on_a_wall_in_frame_mode():
    # Two tags light a textured wall; division by a background frame removes the texture.
    # (A 3e-4 s exposure keeps the square waves' aliased high harmonics below the noise.)
    rng = np.random.default_rng(3)
    texture = 0.5 + 0.5 * np.sin(2 * np.pi * np.arange(CAM.height) / 9.0)[:, None] \
        * rng.random((1, CAM.width))
    kw = {"reflectance": texture, "exposure_s": 3e-4}
    wall = (band_frame(CAM, wall_waveform=Square(1000.0), wall_level=0.4, ambient=0.1,
                       noise_sigma=0.05, **kw)
            + band_frame(CAM, wall_waveform=Square(2500.0, phase_rad=2.0), wall_level=0.3, **kw))
    background = texture * (0.1 + 0.4 * 0.5 + 0.3 * 0.5)
    dets = detect(wall, camera=CAM, candidates_hz=CANDIDATES, roi="frame", background=background)
    assert sorted(d.frequency_hz for d in dets) == [1000.0, 2500.0]
    assert all(d.bbox_px == (0, 0, CAM.width, CAM.height) for d in dets)
    # Without the division the texture's 9-row stripes (1722 Hz) swamp the band.
    plain = detect(wall, camera=CAM, candidates_hz=[1722.0], roi="frame")
    assert [d.frequency_hz for d in plain] == [1722.0]


def test_camera_resolution_and_errors():
    cam, axis = resolve_camera((240, 320), "iphone6")
    assert (cam.width, cam.height, axis) == (320, 240, 0)
    assert cam.row_time_s == pytest.approx(12.65e-6 * 2448 / 240)
    cam, axis = resolve_camera((320, 240), "iphone6")
    assert (cam.width, cam.height, axis) == (320, 240, 1)
    with pytest.raises(ParameterError, match="aspect ratio"):
        resolve_camera((100, 100), "iphone6")
    with pytest.raises(ParameterError, match="aspect ratio"):
        resolve_camera((240, 320), "iphone6", readout_axis=1)
    with pytest.raises(ParameterError, match="candidates_hz"):
        detect(_frame(), camera=CAM, candidates_hz=[1e5])
    with pytest.raises(ParameterError, match="roi"):
        detect(_frame(), camera=CAM, roi="everything")


def test_band_energy_finds_the_readout_axis():
    img = _frame().astype(np.float64)
    assert readout_axis_from_bands(img) == 0
    assert readout_axis_from_bands(img.T) == 1
