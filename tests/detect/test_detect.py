"""LED blobs and the full detector on synthetic band frames (exact waveform window means)."""

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.detect import detect, readout_axis_from_bands, resolve_camera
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


def test_ids_centroids_and_rejection_of_the_unmodulated_light():
    dets = detect(_frame(), camera="iphone6", candidates_hz=CANDIDATES)
    assert sorted(d.led_id for d in dets) == [0, 2]  # the constant light is rejected
    for d in dets:
        led = LEDS[0] if d.led_id == 0 else LEDS[1]
        assert d.frequency_hz == CANDIDATES[d.led_id]
        assert d.snr_db >= 14.0
        assert np.hypot(*np.subtract(d.centroid_px, led.centre_px)) < 0.25  # 0.06 px here
        assert d.peak_frequency_hz == pytest.approx(d.frequency_hz, rel=5e-3)  # 1e-3 here
        assert d.readout_axis == 0
        assert d.background_method == "none"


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
    with pytest.raises(ParameterError, match="crop_px"):  # not the ratio: a crop must say so
        resolve_camera((100, 100), "iphone6")
    with pytest.raises(ParameterError, match="aspect ratio"):
        resolve_camera((240, 320), "iphone6", readout_axis=1)
    with pytest.raises(ParameterError, match=r"candidates_hz=100000.0: .*\(0, 7750.14\) Hz \(row Nyq"):
        detect(_frame(), camera=CAM, candidates_hz=[1000.0, 1e5])  # 1/(2·64.515 µs)
    with pytest.raises(ParameterError, match="roi"):
        detect(_frame(), camera=CAM, roi="everything")


def test_band_energy_finds_the_readout_axis():
    img = _frame().astype(np.float64)
    assert readout_axis_from_bands(img) == 0
    assert readout_axis_from_bands(img.T) == 1


def test_background_method_default_follows_the_background_and_is_reported():
    # The wall's texture has stripes at 1500 Hz (10.3 rows), a candidate: only the division by
    # the background frame (the default when one is given) removes them.
    rng = np.random.default_rng(3)
    texture = 0.5 + 0.4 * np.sin(2 * np.pi * np.arange(CAM.height) * 1500.0 * CAM.row_time_s
                                 )[:, None] * rng.random((1, CAM.width))
    kw = {"reflectance": texture, "exposure_s": 3e-4}
    wall = band_frame(CAM, wall_waveform=Square(1000.0), wall_level=0.4, ambient=0.1,
                      noise_sigma=0.02, **kw)
    background = texture * (0.1 + 0.4 * 0.5)
    with_bg = detect(wall, camera=CAM, candidates_hz=CANDIDATES, roi="frame",
                     background=background)
    assert [(d.frequency_hz, d.background_method) for d in with_bg] == [(1000.0, "division")]
    assert with_bg[0].to_dict()["background_method"] == "division"
    without = detect(wall, camera=CAM, candidates_hz=CANDIDATES, roi="frame")
    assert {d.background_method for d in without} == {"none"}
    assert {1000.0, 1500.0} <= {d.frequency_hz for d in without}  # the stripes (and 1000+1500)
    # A method that needs a background frame is refused without one (it used to turn into none).
    for method in ("division", "log", "subtraction"):
        with pytest.raises(ParameterError, match="background_method"):
            detect(wall, camera=CAM, candidates_hz=CANDIDATES, roi="frame",
                   background_method=method)
    hp = detect(wall, camera=CAM, candidates_hz=CANDIDATES, roi="frame",
                background_method="highpass")
    assert {d.background_method for d in hp} == {"highpass"}


def test_crop_keeps_the_native_row_time_and_decodes_the_right_frequency():
    full = get_preset("iphone6")  # 3264×2448, τ_row = 12.65 µs
    x0, y0 = 1000, 700
    crop = resolve_camera((120, 160), full, crop_px=(x0, y0, 160, 120), readout_axis=0)[0]
    assert crop.row_time_s == full.row_time_s and (crop.width, crop.height) == (160, 120)
    assert (crop.cx_px, crop.cy_px) == (full.cx_px - x0, full.cy_px - y0)
    assert crop.fx_px == full.fx_px
    f = 8000.0  # 9.9 rows per period at the native row time
    img = _frame_for(crop, [DiscLed((80, 60), 40, Square(f, phase_rad=0.4))], exposure_s=3e-5)
    (d,) = detect(img, camera="iphone6", crop_px=(x0, y0, 160, 120))
    assert d.frequency_hz == pytest.approx(f, rel=0.01)
    (d,) = detect(img, camera="iphone6", crop_px=(x0, y0, 160, 120), candidates_hz=[f, 2 * f])
    assert d.frequency_hz == f
    # Taken as binned (the whole field of view in 160×120), τ_row would be 20.4× too long.
    (binned,) = detect(img, camera="iphone6")
    assert binned.frequency_hz == pytest.approx(f * 120 / 2448, rel=0.01)
    # A portrait crop is the transposed sensor region; the crop must lie inside the frame.
    cam_t, axis = resolve_camera((160, 120), full, crop_px=(y0, x0, 120, 160), readout_axis=1)
    assert axis == 1 and cam_t.row_time_s == full.row_time_s
    assert (cam_t.cx_px, cam_t.cy_px) == (crop.cx_px, crop.cy_px)
    with pytest.raises(ParameterError, match="crop_px"):
        resolve_camera((120, 160), full, crop_px=(3200, 2400, 160, 120))
    with pytest.raises(ParameterError, match="crop_px"):
        resolve_camera((120, 160), full, crop_px=(0, 0, 100, 100))  # not the image's size


def test_nan_pixels_are_refused_with_their_count():
    img = _frame().astype(np.float32)
    img[10, 20] = np.nan
    img[30, 40] = np.inf
    with pytest.raises(ParameterError, match=r"image='2 NaN or infinite pixel\(s\) of 307200'"):
        detect(img, camera=CAM, candidates_hz=CANDIDATES)
    bg = np.ones_like(img)
    bg[0, 0] = np.nan
    with pytest.raises(ParameterError, match="background='1 NaN"):
        detect(_frame(), camera=CAM, candidates_hz=CANDIDATES, background=bg)


def _frame_for(cam, leds, exposure_s):
    f = band_frame(cam, leds=leds, exposure_s=exposure_s, ambient=0.05, noise_sigma=0.01)
    return to_uint8(f, white=1.0)


# --- The decision rule: a candidate only where the profile's spectral peak is -------------------

LUMIA = get_preset("lumia1020")  # τ_row = 21.03 µs
LUMIA_CROP = (3000, 1500, 480, 480)  # native row time
RIG_PLAN = [2000.0, 3000.0, 4000.0, 5000.0]


def _lumia_disc(waveform, seed=1):
    cam = resolve_camera((480, 480), LUMIA, crop_px=LUMIA_CROP, readout_axis=0)[0]
    frame = band_frame(cam, leds=[DiscLed((240, 240), 170, waveform)], exposure_s=60e-6,
                       ambient=0.05, noise_sigma=0.002, seed=seed)
    return to_uint8(frame, white=1.0), cam


def test_foreign_lights_between_candidates_get_no_id():
    # The measured case: foreign lights peaking at 1330–1635 Hz among the rig's 2/3/4/5 kHz plan
    # passed 14 dB at a candidate through leakage (1635 Hz: 24 dB at 2000 Hz) or through their
    # 3rd harmonic (1330 → 3990 Hz: 39 dB at 4000 Hz), and the old rule (the strongest
    # candidate above 14 dB) put that candidate's id on them.
    from vlcsim.detect.background import detrend, profile
    from vlcsim.detect.spectrum import analyze
    for f in (1330.0, 1511.0, 1560.0, 1635.0):
        img, cam = _lumia_disc(Square(f, phase_rad=0.7))
        prof = detrend(profile(img[70:410].astype(np.float64)), degree=3)
        snr = analyze(prof, row_time_s=cam.row_time_s, candidates_hz=RIG_PLAN).snr_db
        assert max(snr) >= 14.0  # the old rule's false id
        assert detect(img, camera=LUMIA, crop_px=LUMIA_CROP, candidates_hz=RIG_PLAN,
                      readout_axis=0) == []
        free = detect(img, camera=LUMIA, crop_px=LUMIA_CROP, readout_axis=0)
        assert [round(d.frequency_hz / 10) for d in free] == [round(f / 10)]


@pytest.mark.parametrize("error", [-0.02, 0.0, 0.02])
def test_a_tag_within_two_percent_of_its_channel_keeps_its_id(error):
    # 2% of 2000 Hz is 0.84e-3 cycles/row: 0.29 bins of this 340-row blob, inside the Hann
    # resolution (2 bins), and the SNR at the nominal frequency loses < 1 dB.
    img, _ = _lumia_disc(Square(2000.0 * (1 + error), phase_rad=0.7))
    (d,) = detect(img, camera=LUMIA, crop_px=LUMIA_CROP, candidates_hz=RIG_PLAN, readout_axis=0)
    assert d.frequency_hz == 2000.0 and d.snr_db >= 40
    assert d.peak_frequency_hz == pytest.approx(2000.0 * (1 + error), rel=2e-3)


def test_a_harmonic_plan_in_frame_mode_gives_no_false_id():
    # One strong 1400 Hz tag lights the wall; its 3rd harmonic sits exactly on the 4200 Hz
    # channel of the unsafe plan 1400/2800/4200/5600 (vlcsim.detect.plans flags it) and passed
    # 14 dB there. Only the 1400 Hz tag is reported: 4200 Hz is a harmonic of a stronger peak.
    from vlcsim.detect.background import detrend, profile
    from vlcsim.detect.spectrum import analyze
    plan = [1400.0, 2800.0, 4200.0, 5600.0]
    wall = band_frame(CAM, wall_waveform=Square(1400.0, phase_rad=0.4), wall_level=0.6,
                      ambient=0.1, noise_sigma=0.002, exposure_s=5e-5)
    snr = analyze(detrend(profile(wall), degree=3), row_time_s=CAM.row_time_s,
                  candidates_hz=plan).snr_db
    assert snr[2] >= 14.0  # the harmonic passes the threshold on its own
    dets = detect(wall, camera=CAM, candidates_hz=plan, roi="frame")
    assert [d.frequency_hz for d in dets] == [1400.0]
    # A second tag on a safe channel is still found next to it.
    wall2 = wall + band_frame(CAM, wall_waveform=Square(3100.0, phase_rad=1.0), wall_level=0.3,
                              exposure_s=5e-5)
    dets = detect(wall2, camera=CAM, candidates_hz=plan + [3100.0], roi="frame")
    assert sorted(d.frequency_hz for d in dets) == [1400.0, 3100.0]


@pytest.mark.parametrize("rows", [36, 60, 100, 200])
def test_every_ripple_of_an_edge_lies_under_the_shape_skirt(rows):
    # A light switching once during the blob's readout (a step), detrended: its spectrum above
    # the 3-cycle floor is ripples on a skirt falling as 1/ν² from its peaks below the floor, at
    # every edge position; a tone of a quarter of the step rises above that skirt.
    from vlcsim.detect import shape_leakage
    from vlcsim.detect.background import detrend
    from vlcsim.detect.spectrum import prepare, spectral_peaks
    floor = 3.0 / rows
    count = 0
    for position in np.linspace(0.05, 0.95, 19):
        step = (np.arange(rows) >= position * rows).astype(np.float64)
        xw = prepare(detrend(step, degree=3), window="hann")
        shape = spectral_peaks(xw, band_cycles=(0.0, floor))
        ripples = spectral_peaks(xw, band_cycles=(floor, 0.5))
        assert all(shape_leakage(nu, p, *shape) for nu, p in zip(*ripples, strict=True))
        count += ripples[0].size
        tone = step + 0.25 * np.sin(2 * np.pi * 0.2 * np.arange(rows))
        xw = prepare(detrend(tone, degree=3), window="hann")
        nu, p = spectral_peaks(xw, band_cycles=(floor, 0.5))
        i = int(np.argmin(np.abs(nu - 0.2)))
        assert abs(nu[i] - 0.2) <= 2.0 / rows  # within the Hann resolution
        assert not shape_leakage(nu[i], p[i], *spectral_peaks(xw, band_cycles=(0.0, floor)))
    assert count >= 19  # ripples there were


def _strip(waveform, rows):
    # A flat rectangular light (a fluorescent strip, a panel) 210 px wide, `rows` rows tall,
    # with a soft outline (optics' blur).
    import cv2

    from vlcsim.detect.synthetic import row_means
    m = row_means(waveform, CAM, exposure_s=1e-4)
    frame = np.full((CAM.height, CAM.width), 0.05)
    frame[200:200 + rows, 200:410] += 0.8 * m[200:200 + rows, None]
    frame = cv2.GaussianBlur(frame, (0, 0), 1.5) + np.random.default_rng(1).normal(
        0.0, 0.005, frame.shape)
    return to_uint8(frame, white=1.0)


SAFE_PLAN = [1050.0, 1750.0, 2450.0, 3850.0]  # experiments/false_ids.py's safe plan


def test_a_short_flat_strip_light_gets_no_id():
    # The safe plan's false ids in experiments/false_ids.py (the fluorescent strip, a downlight
    # switching once during its readout): the strip's 46-row profile has a peak within the
    # resolution of 1050 Hz (3 cycles) at > 14 dB — a ripple of its outline, which the rule
    # without the shape test named 1050 Hz.
    from vlcsim.detect.background import detrend, profile
    from vlcsim.detect.spectrum import analyze
    from vlcsim.waveforms import Fluorescent
    for light in (Constant(), Fluorescent(50.0)):
        img = _strip(light, 40)
        prof = detrend(profile(img[197:243, 200:410].astype(np.float64)), degree=3)
        assert analyze(prof, row_time_s=CAM.row_time_s, candidates_hz=SAFE_PLAN).snr_db[0] >= 14
        assert detect(img, camera=CAM, candidates_hz=SAFE_PLAN) == []


@pytest.mark.parametrize("rows", [40, 60])
@pytest.mark.parametrize("f", SAFE_PLAN)
def test_tags_on_short_flat_strips_keep_their_ids(f, rows):
    # The same strips as tags: each keeps its id. The thesis's rule gives none to 1050 Hz over
    # 40 rows (2.7 cycles, below its 3-cycle floor; before that floor it named it 2450 Hz); the
    # CFAR rule's least-squares test needs no floor there. The CFAR rule gives none to 3850 Hz
    # over 40 rows (4 rows per period, 1.6 rows of exposure): its blurred ends are broadband
    # structure that the spectral-floor check does not tell from a lit edge at that depth.
    img = _strip(Square(f, phase_rad=0.5), rows)
    found = [d.frequency_hz for d in detect(img, camera=CAM, candidates_hz=SAFE_PLAN)]
    assert found == ([] if (f, rows) == (3850.0, 40) else [f])
    old = detect(img, camera=CAM, candidates_hz=SAFE_PLAN, decision="snr")
    assert [d.frequency_hz for d in old] == ([] if (f, rows) == (1050.0, 40) else [f])
