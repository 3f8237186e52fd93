"""A sweep with ``sensor_engine = "drjit"``: the basis composed inside the sensor kernel gives
the same points as the host composition, and the same physics as the numpy sensor."""

from __future__ import annotations

import numpy as np
import pytest

from vlcsim.errors import ParameterError
from vlcsim.sweep.pipeline import evaluate_point, prepare_group, render_params


@pytest.mark.slow
def test_drjit_sweep_points_match_host_composition_and_the_numpy_sensor(make):
    metrics = ["detected", "snr_db", "contrast", "contrast_model", "saturated_fraction"]
    axes = {"frequency_hz": [300.0, 700.0], "exposure_s": [1e-4, 2e-3]}
    cfg = {engine: make(sweep={"sensor_engine": engine, "metrics": metrics}, axes=axes)
           for engine in ("numpy", "drjit")}
    setup = prepare_group(cfg["numpy"], render_params(cfg["numpy"], cfg["numpy"].point((0, 0))))
    host = make(sweep={"sensor_engine": "drjit", "metrics": metrics + ["contrast_radiance"]},
                axes=axes)  # contrast_radiance needs the radiance: composed on the host
    for index in [(0, 1), (1, 0)]:
        point = cfg["numpy"].point(index)
        ref, dev, on_host = (evaluate_point(c, setup, point)
                             for c in (cfg["numpy"], cfg["drjit"], host))
        assert dev["detected"] == ref["detected"] == on_host["detected"]
        # same draws, λ equal to an ulp: the composition's place changes (almost) nothing
        assert abs(dev["snr_db"] - on_host["snr_db"]) < 0.05
        assert abs(dev["contrast"] - on_host["contrast"]) < 1e-3
        # another generator, the same model: within the noise of one frame
        assert abs(dev["snr_db"] - ref["snr_db"]) < 3.0
        np.testing.assert_allclose(dev["contrast"], ref["contrast_model"], rtol=0.06, atol=0.02)
        assert dev["contrast_model"] == ref["contrast_model"]


def test_sensor_engine_is_checked(make):
    with pytest.raises(ParameterError, match="sweep.sensor_engine"):
        make(sweep={"sensor_engine": "cuda"})
    assert make(sweep={"sensor_engine": "drjit"}).to_dict()["sweep"]["sensor_engine"] == "drjit"
    assert "sensor_engine" not in make().to_dict()["sweep"]


@pytest.mark.slow
def test_led_windows_give_the_full_frames_metrics():
    """Office ceiling (4 tags in view): each tag's window (its box grown by its size) exposed
    and searched alone gives the full frame's detections, so every metric agrees."""
    from vlcsim.sweep import config_from_dict
    from vlcsim.sweep.pipeline import led_windows

    def config(pixels):
        return config_from_dict({
            "sweep": {"scene": "office", "camera": "generic640", "width": 320, "height": 240,
                      "led": "A", "seed": 3, "sensor_engine": "drjit", "pixels": pixels,
                      "background_every": 1,
                      "metrics": ["detected", "snr_db", "contrast", "detection_rate",
                                  "position_error_m", "false_ids"]},
            "fixed": {"spp": 2},
            "axes": {"exposure_s": [1e-4, 4e-4], "frequency_hz": [1000.0, 2500.0]}})

    frame, leds = config("frame"), config("leds")
    setup = prepare_group(frame, render_params(frame, frame.point((0, 0))))
    windows = led_windows(leds, setup, setup.camera)
    assert sorted(windows) == ["A", "B", "C", "D"]
    area = sum(w.width * w.height for w in set(windows.values()))
    assert area < 0.8 * 320 * 240  # the windows leave part of the frame out (72% here)
    for index in [(0, 0), (1, 1)]:
        point = frame.point(index)
        a, b = evaluate_point(frame, setup, point), evaluate_point(leds, setup, point)
        for name in frame.metrics:  # the PnP fix to float rounding of the shifted centroids
            rel = 1e-4 if name == "position_error_m" else 1e-9
            assert a[name] == pytest.approx(b[name], rel=rel, nan_ok=True), (index, name)


def test_false_ids_count_ids_where_their_led_gives_no_light():
    from types import SimpleNamespace

    from vlcsim.detect import Detection
    from vlcsim.render import Basis
    from vlcsim.sweep.metrics import background_sampled, false_ids
    from vlcsim.waveforms import Square

    a = np.zeros((20, 30, 3), np.float32)
    a[:, :10] = 1.0  # LED a lights the left third, b the right third, ambient everywhere
    b = a[:, ::-1].copy()
    basis = Basis(leds={"a": a, "b": b}, ambient=np.full_like(a, 0.05), metadata={})

    def det(led_id, x, snr=30.0):
        return Detection(led_id=led_id, frequency_hz=1.0, peak_frequency_hz=1.0, snr_db=snr,
                         centroid_px=(x, 10.0), bbox_px=(0, 0, 1, 1), area_px=1, samples=20,
                         readout_axis=0)

    waves = {"a": Square(frequency_hz=500.0), "b": Square(frequency_hz=900.0)}
    ctx = SimpleNamespace(
        window=None, setup=SimpleNamespace(basis=basis), waveforms=waves, threshold_db=14.0,
        candidates_hz={"a": 500.0, "b": 900.0},
        detections=[det("a", 5), det("b", 25), det("a", 25), det("b", 15), det("a", 28, 3.0)])
    # a at x=25 (b's light only) and b at x=15 (ambient only) are false; the 3 dB one is below
    assert false_ids(ctx) == 2.0
    picked = [background_sampled({"x": float(i)}, 4) for i in range(400)]
    assert 60 < sum(picked) < 140  # about 1 point in 4, by a hash of the parameters
    assert picked == [background_sampled({"x": float(i)}, 4) for i in range(400)]
