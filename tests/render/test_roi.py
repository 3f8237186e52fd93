"""Windows of the full sensor (``roi=``, ``rois=``) with the native row timing.

Equality that can be guaranteed: Mitsuba's ``independent`` sampler seeds its random streams by the
sample's index within a launch, so a window and the full frame draw different samples for the same
pixel. Where one sample per pixel is exact (an LED filling the view: every sample reads
``V·M(row)``) the window equals the full frame's rows and columns bit for bit, in every strategy;
elsewhere they agree within Monte Carlo noise.
"""

import subprocess
import sys

import numpy as np
import pytest

from vlcsim.camera import CameraPreset, get_preset
from vlcsim.errors import ParameterError
from vlcsim.render import STRATEGIES, Window, limits, render, roi_seed, timing_for
from vlcsim.scene import load_scene
from vlcsim.waveforms import Square

from ..scene_xml import rolling_shutter_scene

LEVEL = 300.0  # declared radiance of the view-filling LED (W sr^-1 m^-2 per channel)
FREQUENCY_HZ = 1000.0
# A native (unregistered, unbinned) 40×30 camera: τ_row = 100 µs, bands 10 rows long.
NATIVE = CameraPreset(name="roi_test", width=40, height=30, fx_px=40.0, fy_px=40.0, cx_px=19.5,
                      cy_px=14.5, row_time_s=1e-4, exposure_s=3e-4)
WINDOW = (7, 11, 29, 26)  # x0, y0, x1, y1: not aligned with anything in the scene

LED_VIEW = rolling_shutter_scene(f"""
    <shape type="rectangle" id="panel">
        <transform name="to_world"><scale x="5" y="5"/><rotate x="1" angle="180"/>
            <translate x="0" y="0" z="1"/></transform>
        <emitter type="area">
            <texture type="vlc_led" name="radiance">
                <string name="led_id" value="panel"/> <rgb name="radiance" value="{LEVEL:g}"/>
                <string name="waveform" value="square"/>
                <float name="frequency_hz" value="{FREQUENCY_HZ:g}"/>
                <float name="duty" value="0.5"/> <float name="phase_rad" value="0.3"/>
            </texture>
        </emitter>
    </shape>
""", width=40, height=30, spp=1, fx=40)


@pytest.fixture(scope="module")
def office():
    return load_scene("office", camera=get_preset("iphone6").scaled(160), spp=4)


@pytest.fixture(scope="module")
def led_view(tmp_path_factory):
    path = tmp_path_factory.mktemp("roi") / "led_view.xml"
    path.write_text(LED_VIEW)
    return load_scene(path, camera=NATIVE, spp=1, max_depth=1)


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
def test_roi_of_a_view_filling_led_is_the_full_frame_window_bit_for_bit(led_view, strategy):
    """Row r of the window is sensor row y0 + r: V·M(y0 + r), M over its own native window."""
    full = render(led_view, strategy=strategy, seed=3)
    frame = render(led_view, strategy=strategy, seed=4, roi=WINDOW)
    x0, y0, x1, y1 = WINDOW
    np.testing.assert_array_equal(frame.radiance, full.radiance[y0:y1, x0:x1])
    windows = timing_for(NATIVE).row_windows()[y0:y1]
    np.testing.assert_array_equal(frame.row_windows_s, windows)
    m = Square(FREQUENCY_HZ, duty=0.5, phase_rad=0.3).mean(windows[:, 0], windows[:, 1])
    assert m.min() < 0.1 and m.max() > 0.9  # bands inside the window: a row shift would show
    np.testing.assert_allclose(frame.radiance, LEVEL * m[:, None, None] * np.ones((1, 22, 3)),
                               rtol=1e-6)
    assert frame.metadata["roi"] == list(WINDOW) and frame.metadata["rois"] is None


def test_rois_are_pasted_into_a_zero_frame_each_with_its_own_seed(led_view):
    """Pasted windows equal the full frame inside and are zero outside; ROI i is the single-window
    render with seed roi_seed(seed, i)."""
    wins = [WINDOW, (0, 0, 5, 4)]
    full = render(led_view, seed=5).radiance
    pasted = render(led_view, seed=5, rois=wins).radiance
    inside = np.zeros(full.shape[:2], bool)
    for x0, y0, x1, y1 in wins:
        inside[y0:y1, x0:x1] = True
    np.testing.assert_array_equal(pasted[inside], full[inside])
    assert not pasted[~inside].any() and (full[~inside] > 0).mean() > 0.5


def test_rois_seed_each_window_like_a_single_roi_render(office):
    """ROI i of rois= is the roi= render with seed roi_seed(seed, i), bit for bit (office)."""
    wins = [(10, 5, 40, 30), (50, 20, 80, 60)]
    pasted = render(office, seed=9, rois=wins).radiance
    for i, (x0, y0, x1, y1) in enumerate(wins):
        alone = render(office, seed=roi_seed(9, i), roi=(x0, y0, x1, y1)).radiance
        np.testing.assert_array_equal(pasted[y0:y1, x0:x1], alone)
    assert roi_seed(9, 0) != roi_seed(9, 1)


def mismatch_ratio(roi, a, b):
    """Σ(roi − a)² / Σ(b − a)²: ≈ 1 when roi and b are independent estimates of a's expectation."""
    return float(np.sum((roi - a) ** 2) / np.sum((b - a) ** 2))


def test_roi_matches_the_full_render_within_monte_carlo_noise(office):
    """Office (LEDs, reflections, ambient window): the window of a ROI render and two full renders
    with other seeds differ only by Monte Carlo noise, in every strategy; the same
    statistic flags the window moved by one pixel."""
    x0, y0, x1, y1 = 20, 10, 100, 60  # around LED A and B's image and their bands
    rows, cols = slice(y0, y1), slice(x0, x1)
    a = render(office, seed=31).radiance[rows, cols]
    b = render(office, seed=32).radiance[rows, cols]
    for strategy in sorted(STRATEGIES):
        roi = render(office, seed=33, strategy=strategy, roi=(x0, y0, x1, y1)).radiance
        assert 0.7 < mismatch_ratio(roi, a, b) < 1.4, strategy
    shifted = render(office, seed=33, roi=(x0 + 1, y0, x1 + 1, y1)).radiance
    assert mismatch_ratio(shifted, a, b) > 3
    later = render(office, seed=33, roi=(x0, y0 + 1, x1, y1 + 1)).radiance
    assert mismatch_ratio(later, a, b) > 3


def test_pasted_rois_memory_counts_the_full_size_frame(monkeypatch):
    """A 7712×4352 float32 RGB frame is 403 MB: ROIs pasted into it are refused with less memory,
    the same ROIs rendered alone are not."""
    lumia = get_preset("lumia1020")
    frame_bytes = lumia.width * lumia.height * 3 * 4
    wins = [Window(100, 100, 300, 300), Window(5000, 2000, 5200, 2200)]
    assert limits.render_bytes(lumia, 4, windows=wins, pasted=True) > frame_bytes
    assert limits.render_bytes(lumia, 4, windows=wins) < frame_bytes / 10
    monkeypatch.setattr(limits, "available_bytes", lambda: frame_bytes // 2)
    limits.check_memory(lumia, 4, windows=wins)
    with pytest.raises(ParameterError, match="^roi="):
        limits.check_memory(lumia, 4, windows=wins, pasted=True)


@pytest.mark.parametrize("roi", ["1,2,3", "0,0,0,5", "a,b,c,d", "0,0,41,5", "-1,0,4,5", "0,0,4.5,5",
                                 (0, 0, 10, 31)])
def test_bad_roi_is_one_line_naming_the_allowed_range(led_view, roi):
    with pytest.raises(ParameterError) as err:
        render(led_view, roi=roi)
    message = str(err.value)
    assert message.startswith("roi=") and "0 <= x0 < x1 <= 40" in message and "\n" not in message


def test_roi_and_rois_together_are_refused(led_view):
    with pytest.raises(ParameterError, match="^rois="):
        render(led_view, roi=WINDOW, rois=[WINDOW])


@pytest.mark.slow
def test_cli_roi_writes_the_window_and_refuses_a_bad_one(tmp_path):
    out = tmp_path / "w.exr"
    base = [sys.executable, "-m", "vlcsim.cli", "render", "office", "--width", "160", "--spp", "1",
            "--no-preview", "--json"]
    r = subprocess.run(base + ["--out", str(out), "--roi", "10,5,40,30"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stderr
    from vlcsim.io import read_exr

    image, meta = read_exr(out)
    assert image.shape[:2] == (25, 30) and meta["roi"] == [10, 5, 40, 30]
    bad = tmp_path / "bad.exr"
    r = subprocess.run(base + ["--out", str(bad), "--roi", "10,5,170,30"], capture_output=True,
                       text=True)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and "--roi" in r.stderr
    assert not bad.exists()
    pasted = tmp_path / "p.exr"
    r = subprocess.run(base + ["--out", str(pasted), "--rois", "10,5,40,30;100,60,120,90"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    image, meta = read_exr(pasted)
    assert image.shape[:2] == (120, 160) and meta["rois"] == [[10, 5, 40, 30], [100, 60, 120, 90]]
    assert not image[:5].any() and image[5:30, 10:40].any()
    r = subprocess.run(base + ["--out", str(tmp_path / "x.png"), "--roi", "10,5,40,30"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.splitlines()) == 1 and ".exr" in r.stderr
