"""Sim-vs-real blob statistics on synthetic blobs with known answers, the CLI, and (when present) the
real Luxapose photos."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vlcsim.camera import get_preset
from vlcsim.cli import main
from vlcsim.compare import compare, fit_tone_curve, measure
from vlcsim.io import read_image, write_png
from vlcsim.isp import ToneCurve

REAL = Path(__file__).resolve().parents[2] / "shared" / "real" / "luxapose"
FREQS = [2000, 2500, 3000, 3500, 4000]
CAM = get_preset("generic640").scaled(320)  # 320×240, τ_row = 1/(30·240) s
R_PX, SKIRT_PX = 14.0, 4.0
PERIOD_ROWS = 10
FREQ_HZ = 1 / (PERIOD_ROWS * CAM.row_time_s)


def _banded_disc(*, bright=200.0, dark=40.0, duty=0.5, centre=(160.0, 120.0), skirt=True,
                 radius=R_PX):
    """A disc (radius R) with a Gaussian skirt exp(−(r−R)²/2s²) outside, times square-wave bands
    of PERIOD_ROWS rows (a bright band through the centre row), on a black floor of 1 code."""
    yy, xx = np.mgrid[0:CAM.height, 0:CAM.width].astype(float)
    r = np.hypot(xx - centre[0], yy - centre[1])
    shape = np.where(r <= radius, 1.0, np.exp(-((r - radius) ** 2) / (2 * SKIRT_PX ** 2)) if skirt
                     else 0.0)
    phase = (yy - centre[1] + duty * PERIOD_ROWS / 2) % PERIOD_ROWS
    band = np.where(phase < duty * PERIOD_ROWS, bright, dark)
    return 1.0 + shape * (band - 1.0)


def test_diameters_at_50_and_10_percent_follow_the_skirt():
    stats = measure(_banded_disc(), camera=CAM, candidates_hz=[FREQ_HZ])
    (b,) = stats.blobs
    # level f of the way from the floor to the peak: r = R + s·√(2 ln(1/f))
    assert b.diameter_50_px == pytest.approx(2 * (R_PX + SKIRT_PX * np.sqrt(2 * np.log(2))), abs=0.5)
    assert b.diameter_10_px == pytest.approx(2 * (R_PX + SKIRT_PX * np.sqrt(2 * np.log(10))), abs=0.5)
    assert b.dark_mean_code == pytest.approx(1.0, abs=0.01) and b.dark_std_code < 0.01


@pytest.mark.parametrize("duty", [0.5, 0.7])
def test_band_period_duty_and_contrast_of_a_square_wave_disc(duty):
    img = _banded_disc(bright=180.0, dark=30.0, duty=duty, skirt=False, radius=40.0)
    (b,) = measure(img, camera=CAM, candidates_hz=[FREQ_HZ]).blobs
    assert b.period_px == pytest.approx(PERIOD_ROWS, rel=0.01)
    assert b.period_hz == pytest.approx(FREQ_HZ, rel=0.01)
    assert b.duty == pytest.approx(duty, abs=0.03)
    assert b.bright_code == pytest.approx(180.0) and b.dark_code == pytest.approx(30.0)
    assert b.contrast == pytest.approx(150 / 210, abs=1e-6)
    assert b.peak_code == pytest.approx(180.0)
    # a hard step between two rows: 20 % → 80 % interpolated over 0.6 of the row spacing
    assert b.edge_width_s == pytest.approx(0.6 * CAM.row_time_s, rel=1e-6)


def test_blobs_pair_by_position_without_candidates():
    a = _banded_disc(centre=(80.0, 120.0), skirt=False)
    a = np.maximum(a, _banded_disc(centre=(240.0, 120.0), bright=120.0, skirt=False))
    real, sim, pairs = compare(a, a, camera=CAM)
    assert len(pairs) == 2
    for r, s in pairs:
        assert r.centroid_px == pytest.approx(s.centroid_px)
    assert pairs[0][0].centroid_px[0] < pairs[1][0].centroid_px[0]


def test_tone_curve_fit_recovers_a_known_curve():
    """Codes made with a known toe, black offsets and LED colour are fitted back."""
    curve = ToneCurve(2.2, 3.5, 0.9)
    u = np.geomspace(0.02, 0.95, 30)
    g = 255 * curve(u + 0.03)
    r = 255 * curve(0.85 * u - 0.03)
    b = 255 * curve(1.1 * u + 0.005)
    levels = np.c_[np.full(u.size, 1000.0), r, g, b]
    fit = fit_tone_curve(levels, dark_rgb=255 * curve(np.array([0.0, 0.03, 0.005])))
    assert fit["power"] == pytest.approx(3.5, rel=0.05)
    assert fit["ratio"][0] == pytest.approx(0.85, rel=0.03) and fit["rms_codes"] < 0.3


def test_compare_cli_json_table_and_montage(tmp_path, capsys):
    img = np.clip(_banded_disc(), 0, 255).astype(np.uint8)
    real, sim = tmp_path / "real.png", tmp_path / "sim.png"
    write_png(real, np.repeat(img[..., None], 3, 2))
    write_png(sim, np.repeat(img[..., None], 3, 2))
    argv = ["compare", str(real), str(sim), "--camera", "generic640", "--candidates-hz",
            f"{FREQ_HZ:.3f}", "--montage", str(tmp_path / "m.png"), "--json"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["real"]["blobs"][0]["diameter_10_px"] == doc["sim"]["blobs"][0]["diameter_10_px"]
    assert "diameter_50_px" in captured.err
    blob = doc["real"]["blobs"][0]
    assert blob["period_hz"] == pytest.approx(FREQ_HZ, rel=0.01)
    assert 0 < blob["frequency_sigma_hz"] < blob["frequency_resolution_hz"]
    assert f"measured frequency, real: {blob['period_hz']:.1f} ± {blob['frequency_sigma_hz']:.1f} Hz" \
        in captured.err
    line = next(t for t in captured.err.splitlines() if t.strip().startswith("edge_width_us"))
    assert line.split()[1] == f"{1e6 * doc['real']['blobs'][0]['edge_width_s']:.3f}"  # µs, not 0.000 s
    m = read_image(tmp_path / "m.png")
    assert m.shape == (160, 324, 3) and np.array_equal(m[:, :160], m[:, 164:])


def test_compare_cli_bad_input_is_one_line_exit_2(tmp_path, capsys):
    assert main(["compare", str(tmp_path / "none.png"), str(tmp_path / "none.png"),
                 "--camera", "generic640"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("vlcsim compare: error: real=")


@pytest.mark.slow
@pytest.mark.skipif(not REAL.is_dir(), reason="real photos not available")
def test_real_small_blob_has_five_leds_with_the_photo_statistics():
    img = read_image(REAL / "small_blob.jpg")
    stats = measure(img, camera="lumia1020", candidates_hz=FREQS)
    by_freq = {}
    for b in stats.blobs:
        by_freq.setdefault(round(b.frequency_hz), []).append(b)
    assert set(by_freq) == set(FREQS)  # all five LEDs
    tau = get_preset("lumia1020").row_time_s
    for f, blobs in by_freq.items():
        b = max(blobs, key=lambda x: x.diameter_50_px)
        assert b.period_px == pytest.approx(1 / (f * tau), rel=0.03)
        assert 1.4 < b.skirt_ratio < 2.6  # the glow skirt of a real LED
        assert b.contrast > 0.9 and b.snr_db > 20
    assert stats.dark_mean_code == pytest.approx(1.0, abs=0.2)
    assert stats.dark_std_code == pytest.approx(0.23, abs=0.1)


def test_edge_jitter_recovers_the_rms_edge_displacement():
    """A banded profile (exact window means of a jittered square wave over 2.85-row exposure
    windows, the Lumia 1020's 60 µs) gives back the declared edge rms in rows; without jitter the
    residual (the sub-row interpolation of the crossings) is ~0."""
    from vlcsim.compare import edge_jitter_rows
    from vlcsim.waveforms import Square

    rows = np.arange(3000.0)
    period_rows, sigma_rows = 13.7, 0.6
    for sigma, expected, tol in ((sigma_rows, sigma_rows, 0.06), (0.0, 0.0, 0.03)):
        w = Square(1 / period_rows, 0.5, jitter_s=sigma, jitter_seed=4)  # time unit: one row
        profile = 20 + 200 * w.mean(rows, rows + 2.85)
        assert edge_jitter_rows(profile, period_rows) == pytest.approx(expected, abs=tol)


def test_edge_width_is_six_tenths_of_the_exposure_window():
    """A step seen through an exposure window of E rows rises linearly over E: 20 % → 80 % takes
    0.6·E (exact once the 20 %/80 % points are a row from the ramp's corners, E ≥ 2.5 rows; the
    row sampling overstates it by < 10 % at 2 rows); jitter moves edges, not their width; a clipped
    plateau shortens the rise and ``saturated`` leaves such edges out."""
    from vlcsim.compare import edge_width_rows
    from vlcsim.waveforms import Square

    rows = np.arange(3000.0)
    w = Square(1 / 13.7, 0.5, jitter_s=0.6, jitter_seed=4)  # time unit: one row
    widths = {}
    for e_rows in (2.0, 2.85, 4.0):
        profile = 20 + 200 * w.mean(rows, rows + e_rows)
        widths[e_rows] = edge_width_rows(profile, 13.7)
        assert widths[e_rows] == pytest.approx(0.6 * e_rows, rel=0.1)
        clipped = np.minimum(20 + 200 * Square(1 / 13.7, 0.5).mean(rows, rows + e_rows), 150.0)
        assert edge_width_rows(clipped, 13.7) < 0.85 * widths[e_rows]  # 0.65 for a ramp
        assert np.isnan(edge_width_rows(clipped, 13.7, saturated=150.0))
    assert widths[4.0] == pytest.approx(2.4, abs=0.01)
    assert widths[2.0] < widths[2.85] < widths[4.0]


def test_row_scatter_recovers_the_row_noise_of_a_flat_frame():
    """Flat frames with white noise σ = 1 and per-row offsets σ_r: the row means scatter by
    √(σ_r² + σ²/cols) and the column means by σ/√rows, so σ_r² = r² − c²·rows/cols (mean over ten
    seeded frames of four 60 × 80 tiles); a bright blob in a tile its detection covers is left out."""
    from types import SimpleNamespace

    from vlcsim.compare import row_scatter

    rows, cols = 60, 80
    for sigma_r in (0.5, 0.0):
        est = []
        for seed in range(10):
            rng = np.random.default_rng(seed)
            g = 10 + rng.standard_normal((120, 160)) + sigma_r * rng.standard_normal((120, 1))
            g[10:20, 10:20] += 200.0  # an LED, inside tile (0, 0)
            r, c = row_scatter(g, [SimpleNamespace(bbox_px=(10, 10, 20, 20))], tile_rows=rows,
                               tile_cols=cols)
            assert c == pytest.approx(1 / np.sqrt(rows), rel=0.35)
            est.append(r**2 - c**2 * rows / cols)
        assert np.mean(est) == pytest.approx(sigma_r**2, abs=0.025)


def test_measured_frequency_carries_its_sigma_and_resolution():
    """Each blob's measured frequency (the detector's least-squares tone fit) comes with its
    Cramér–Rao σ, computed with the fit's residual variance (what the model misses counts as
    noise), so it is not below the frequency's scatter over noise draws, and the Rayleigh
    resolution 1/(N·τ_row) of the blob's N rows."""
    base = _banded_disc(bright=120.0, dark=40.0, skirt=False, radius=40.0)
    freqs, sigmas = [], []
    for seed in range(12):
        img = base + np.random.default_rng(seed).normal(0.0, 8.0, base.shape)
        (b,) = measure(img, camera=CAM, candidates_hz={"a": FREQ_HZ}).blobs
        freqs.append(b.period_hz)
        sigmas.append(b.frequency_sigma_hz)
    (b,) = measure(base, camera=CAM, candidates_hz={"a": FREQ_HZ}).blobs
    from vlcsim.detect import detect

    (d,) = detect(base, camera=CAM, candidates_hz={"a": FREQ_HZ})
    assert b.frequency_resolution_hz == pytest.approx(1 / (d.samples * CAM.row_time_s))
    assert b.named_by == "detector"
    assert np.mean(freqs) == pytest.approx(FREQ_HZ, rel=1e-3)
    assert np.std(freqs) <= np.median(sigmas) < 0.05 * b.frequency_resolution_hz


def test_a_window_around_a_known_led_is_always_measured():
    """Discs under two band periods tall (radius 8–9 rows, period 10) that the blob search finds:
    with the rig's candidate spacing the detector names no candidate (the fitted frequency is
    too far from every one) or the wrong one (1.25); told the window holds LED "1.0", measure
    measures the blob as it, its frequency fitted within 10 % of the candidate
    (``named_by="window"``). Without ``led_id`` no blob of that id. An ``led_id`` that is no
    candidate is a one-line error."""
    from vlcsim.errors import ParameterError

    cands = {str(k): FREQ_HZ * k for k in (0.8, 1.0, 1.25, 1.5)}
    for r, centre_y in ((9, 120.0), (9, 124.0), (8, 122.5)):
        img = _banded_disc(radius=r, skirt=False, centre=(160.0, centre_y))
        plain = measure(img, camera=CAM, candidates_hz=cands)
        assert not any(b.led_id == "1.0" for b in plain.blobs)
        known = measure(img, camera=CAM, candidates_hz=cands, led_id="1.0")
        (b,) = [b for b in known.blobs if b.led_id == "1.0"]
        assert b.named_by == "window" and b.period_hz == pytest.approx(FREQ_HZ, rel=0.1)
        assert b.diameter_50_px == pytest.approx(2 * r, abs=2.5) and b.bright_code == 200.0
        assert np.isfinite(b.frequency_sigma_hz)
    with pytest.raises(ParameterError, match="led_id"):
        measure(img, camera=CAM, candidates_hz=cands, led_id="7")
