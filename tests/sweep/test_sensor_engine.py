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
    for index in [(0, 0), (0, 1), (1, 0), (1, 1)]:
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
