"""The Luxapose baseline detector on synthetic band frames (exact window means) and real photos."""

from pathlib import Path

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.detect import detect
from vlcsim.detect.luxapose import detect_luxapose
from vlcsim.detect.synthetic import DiscLed, band_frame, to_uint8
from vlcsim.errors import ParameterError
from vlcsim.waveforms import Constant, Square

CAM = get_preset("generic640").scaled(320)  # 320×240, τ_row = 138.9 µs, row Nyquist 3600 Hz
TAU = CAM.row_time_s
CANDIDATES = {"A": 1000.0, "B": 1800.0, "C": 2600.0}  # band periods 7.2, 4.0, 2.8 rows


def _leds(rng):
    centres = [(80, 70), (230, 90), (160, 180)]
    return [DiscLed((x + rng.uniform(-1, 1), y + rng.uniform(-1, 1)), r,
                    Square(f, phase_rad=rng.uniform(0, 2 * np.pi)))
            for (x, y), r, f in zip(centres, (25, 22, 28), CANDIDATES.values(), strict=True)]


def _frame(leds, seed=0):
    f = band_frame(CAM, leds=leds, exposure_s=1e-4, ambient=0.05, noise_sigma=0.01, seed=seed)
    return to_uint8(f, white=1.0)


def test_every_disc_found_once_at_its_id_centroid_and_frequency():
    rng = np.random.default_rng(1)
    for seed in range(6):  # random band phases and sub-pixel centres
        leds = _leds(rng)
        dets = detect_luxapose(_frame(leds, seed), camera=CAM, candidates_hz=CANDIDATES)
        assert sorted(d.led_id for d in dets) == ["A", "B", "C"]
        for d in dets:
            led = leds["ABC".index(d.led_id)]
            assert d.frequency_hz == CANDIDATES[d.led_id]
            # Mask centroid of the blurred, thresholded disc: ≤ 0.46 px over 40 phases here.
            assert np.hypot(*np.subtract(d.centroid_px, led.centre_px)) < 1.0
            # Within a quarter of an FFT bin 1/(N·τ_row) (≤ 0.08 bins over 40 phases).
            assert abs(d.peak_frequency_hz - led.waveform.frequency_hz) * d.samples * TAU < 0.25
            x0, y0, x1, y1 = d.bbox_px
            assert d.samples == y1 - y0 and d.readout_axis == 0
            assert x0 < led.centre_px[0] < x1 and y0 < led.centre_px[1] < y1
            assert d.background_method == "none" and d.centroid_method == "mask"


def test_an_unmodulated_light_still_gets_an_id():
    # The documented absence of false-alarm control: the constant disc's row signal is its own
    # chord profile, whose spectrum (from 1.5 bins up) peaks somewhere, and the nearest
    # candidate is named; its peak-over-median "SNR" is as high as a tag's.
    leds = [*_leds(np.random.default_rng(2)), DiscLed((270, 190), 24, Constant())]
    img = _frame(leds)
    dets = detect_luxapose(img, camera=CAM, candidates_hz=CANDIDATES)
    assert len(dets) == 4
    lamp = min(dets, key=lambda d: np.hypot(*np.subtract(d.centroid_px, (270, 190))))
    assert np.hypot(*np.subtract(lamp.centroid_px, (270, 190))) < 0.1
    assert lamp.led_id in CANDIDATES
    assert lamp.peak_frequency_hz < 2 / (lamp.samples * TAU)  # the outline's skirt, not a tag
    assert lamp.snr_db > 14.0
    # vlcsim's decision rule refuses it and keeps the three tags.
    assert sorted(d.led_id for d in detect(img, camera=CAM, candidates_hz=CANDIDATES)) == ["A", "B", "C"]


def test_portrait_frame_gives_the_same_ids_transposed():
    img = _frame(_leds(np.random.default_rng(3)))
    land = detect_luxapose(img, camera=CAM, candidates_hz=CANDIDATES)
    port = detect_luxapose(np.ascontiguousarray(img.T), camera=CAM, candidates_hz=CANDIDATES,
                           readout_axis=1)
    auto = detect_luxapose(np.ascontiguousarray(img.T), camera=CAM, candidates_hz=CANDIDATES)
    assert [d.led_id for d in port] == [d.led_id for d in land] == [d.led_id for d in auto]
    for a, b in zip(land, port, strict=True):
        assert b.readout_axis == 1
        np.testing.assert_allclose(b.centroid_px, a.centroid_px[::-1], atol=1e-9)
        assert b.peak_frequency_hz == pytest.approx(a.peak_frequency_hz)
        assert b.samples == a.samples


def test_float_and_rgb_frames_and_list_candidates():
    leds = _leds(np.random.default_rng(4))
    img = _frame(leds)
    ref = detect_luxapose(img, camera=CAM, candidates_hz=CANDIDATES)
    rgb = detect_luxapose(np.repeat(img[..., None], 3, axis=2), camera=CAM, candidates_hz=CANDIDATES)
    assert [(d.led_id, d.centroid_px) for d in rgb] == [(d.led_id, d.centroid_px) for d in ref]
    linear = band_frame(CAM, leds=leds, exposure_s=1e-4, ambient=0.05)  # float64, not 8-bit
    ids = detect_luxapose(linear, camera=CAM, candidates_hz=list(CANDIDATES.values()))
    assert sorted(d.led_id for d in ids) == [0, 1, 2]


REAL = Path(__file__).resolve().parents[3] / "shared" / "real" / "luxapose"
RIG_HZ = [2000, 2500, 3000, 3500, 4000]
# The LEDs' image positions (px, ±5) and tags in the two Lumia 1020 photos, as vlcsim's detector
# finds them (tests/detect/test_real.py: every LED once at its tag, nothing else).
RIG_LEDS = {
    "small_blob.jpg": {2000: (3987, 593), 2500: (6153, 2685), 3000: (3664, 3534), 3500: (1468, 2380),
                       4000: (3781, 2564)},
    "2014-02-27--18-15-03-62.jpg": {3000: (2835, 3734), 3500: (2971, 2061), 4000: (3810, 2996)},
}


@pytest.mark.slow
@pytest.mark.skipif(not (REAL / "small_blob.jpg").is_file(), reason="real photos not available")
@pytest.mark.parametrize(("name", "axis", "at_least"), [
    ("small_blob.jpg", 0, 3),  # measured 3 of 5: the 3000 and 3500 Hz LEDs are swapped
    ("2014-02-27--18-15-03-62.jpg", 1, 3),  # measured 3 of 3
])
def test_real_photos(name, axis, at_least):
    from vlcsim.io import read_image

    leds = RIG_LEDS[name]
    dets = detect_luxapose(read_image(REAL / name), camera="lumia1020", candidates_hz=RIG_HZ)
    assert len(dets) == len(leds)  # one region per LED, nothing else bright in these photos
    correct = 0
    for d in dets:
        tag, at = min(leds.items(), key=lambda kv: np.hypot(*np.subtract(d.centroid_px, kv[1])))
        assert np.hypot(*np.subtract(d.centroid_px, at)) < 15  # the bright core's centroid
        assert d.readout_axis == axis
        bin_hz = 1 / (d.samples * 1 / 47.54e3)  # τ_row = 21.03 µs at the full size
        if d.frequency_hz == tag:
            correct += 1
        else:
            # A wrong id only where the row signal is too short to resolve the 500 Hz channels:
            # Otsu keeps the dimmer LEDs' bright cores (21 and 36 rows: bins of 2264, 1321 Hz).
            assert bin_hz > 2 * 500
    assert correct >= at_least


@pytest.mark.parametrize(("kwargs", "name"), [
    ({"candidates_hz": []}, "candidates_hz"),
    ({"candidates_hz": {}}, "candidates_hz"),
    ({"candidates_hz": None}, "candidates_hz"),
    ({"candidates_hz": [1000.0, 5000.0]}, "candidates_hz"),  # above the 3600 Hz row Nyquist
    ({"candidates_hz": ["x"]}, "candidates_hz"),
    ({"blur_sigma_px": -1.0}, "blur_sigma_px"),
    ({"threshold": float("nan")}, "threshold"),
    ({"min_area_px": -5}, "min_area_px"),
    ({"readout_axis": 2}, "readout_axis"),
])
def test_bad_arguments_are_one_line_parameter_errors(kwargs, name):
    img = _frame(_leds(np.random.default_rng(5)))
    args = {"camera": CAM, "candidates_hz": CANDIDATES, **kwargs}
    with pytest.raises(ParameterError) as err:
        detect_luxapose(img, **args)
    assert err.value.name == name and "\n" not in str(err.value)


def test_bad_images_are_one_line_parameter_errors():
    img = _frame(_leds(np.random.default_rng(6))).astype(np.float32)
    img[10, 20] = np.nan
    with pytest.raises(ParameterError, match="1 NaN or infinite"):
        detect_luxapose(img, camera=CAM, candidates_hz=CANDIDATES)
    with pytest.raises(ParameterError, match="at least 8 pixels"):
        detect_luxapose(np.zeros((6, 8), np.uint8), camera=CAM, candidates_hz=CANDIDATES)
    with pytest.raises(ParameterError, match="aspect ratio"):
        detect_luxapose(np.zeros((100, 100), np.uint8), camera=CAM, candidates_hz=CANDIDATES,
                        readout_axis=0)
    with pytest.raises(ParameterError, match="H×W"):
        detect_luxapose(np.zeros((240, 320, 2), np.uint8), camera=CAM, candidates_hz=CANDIDATES)
    assert detect_luxapose(np.zeros((240, 320), np.uint8), camera=CAM, candidates_hz=CANDIDATES) == []
