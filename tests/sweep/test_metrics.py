"""Metrics: the sampled tone-depth model against the noise-free composed radiance, the tone depth
of a known sinusoid, and the SNR/detection/position metrics of a rendered sweep."""

from __future__ import annotations

import numpy as np
import pytest

from vlcsim.render import Basis
from vlcsim.scene import parse_leds
from vlcsim.sweep.config import sweep_camera
from vlcsim.sweep.metrics import contrast_model, contrast_radiance, tone_depth
from vlcsim.sweep.pipeline import GroupSetup, PointContext, compose_point


@pytest.fixture(scope="module")
def context(make):
    cfg = make(axes={"duty": [0.3, 0.5]})
    return lambda *args: _context(cfg, *args)


def _context(cfg, nu, exposure_rows, duty, ambient):
    """A point on a flat synthetic basis (tag 2.0, ambient ``ambient`` everywhere): its frame is
    exactly ``ambient + 2·M(r)`` with M(r) the exact window means."""
    cam = sweep_camera(cfg)
    shape = (cam.height, cam.width, 3)
    basis = Basis(leds={"tag": np.full(shape, 2.0, np.float32)},
                  ambient=np.full(shape, ambient, np.float32), metadata={})
    setup = GroupSetup(key=(), basis=basis, leds=tuple(parse_leds("wall_plain")), camera=cam,
                       world_from_camera=np.eye(4), variant="")
    point = {"frequency_hz": nu / cam.row_time_s, "exposure_s": exposure_rows * cam.row_time_s,
             "duty": duty, "t0_s": 1.3e-3}
    camera, timing, waveforms, radiance = compose_point(cfg, setup, point)
    return PointContext(config=cfg, point=point, setup=setup, camera=camera, timing=timing,
                        waveforms=waveforms, radiance=radiance, sensor=None, detections=[],
                        threshold_db=14.0, seed=0)


@pytest.mark.slow
@pytest.mark.parametrize("nu", [1 / 4, 1 / 3, 1 / 5, 2 / 5, 0.1234567, 0.3141592])
@pytest.mark.parametrize("exposure_rows", [0.3, 1.0, 2.2])
@pytest.mark.parametrize("duty, ambient", [(0.5, 0.0), (0.3, 1.5)])
def test_sampled_model_equals_noise_free_radiance(context, nu, exposure_rows, duty, ambient):
    """contrast_model (harmonic series) = contrast_radiance (exact row means composed) at 1e-3,
    including τ_exp < τ_row, where harmonics alias onto the fundamental (ν = 1/4, 1/3, 1/5,
    2/5 exactly)."""
    ctx = context(nu, exposure_rows, duty, ambient)
    measured = contrast_radiance(ctx)
    assert measured > 0.01
    np.testing.assert_allclose(contrast_model(ctx), measured, rtol=1e-3)


def test_continuous_fundamental_misses_the_aliased_harmonics(context):
    """Why the model is sampled: at ν = 1/3 with τ_exp = 0.3 τ_row the continuous-time
    fundamental (2/π)·sin(πD)·|sinc(f·τ_exp)|/D is 5 % off the frame's tone depth."""
    ctx = context(1 / 3, 0.3, 0.5, 0.0)
    f, tau = ctx.point["frequency_hz"], ctx.point["exposure_s"]
    continuous = 2 / np.pi * np.abs(np.sinc(f * tau)) / 0.5
    assert abs(continuous / contrast_radiance(ctx) - 1) > 0.05


def test_tone_depth_of_a_known_sinusoid():
    """Row profile 5·(1 + 0.3 cos(2πνr + 0.4)) on a quadratic illumination: depth 0.3."""
    r = np.arange(240.0)
    light = 1 + 0.4 * (r / 240) ** 2
    profile = 5 * light * (1 + 0.3 * np.cos(2 * np.pi * 0.2 * r + 0.4))
    depth = tone_depth(np.repeat(profile[:, None], 4, axis=1), frequency_hz=200.0,
                       row_time_s=1e-3)
    np.testing.assert_allclose(depth, 0.3, rtol=2e-3)


def test_rendered_sweep_metrics(serial):
    """wall_plain lit only by the tag: the sampled model tracks the rendered (Monte Carlo) tone
    depth; the null at f·τ_exp = 1 (500 Hz × 2 ms) is undetectable; short exposures detect
    every tag well above the threshold."""
    strong = serial["contrast_model"].values > 0.2
    np.testing.assert_allclose(serial["contrast_radiance"].values[strong],
                               serial["contrast_model"].values[strong], rtol=0.02)
    assert serial["detected"].values[:, 0].all()
    null = serial.sel(frequency_hz=500.0, exposure_s=2e-3)
    assert null["detected"] == 0 and null["contrast_radiance"] < 0.05
    assert (serial["snr_db"].values[:, 0] > 20).all()


def test_position_error_is_the_chain_pose():
    """Office ceiling at 160×120: two LEDs' hidden readout edges are placed from their projected
    size, and the stored metric is process_frame's own position error (the refined pose), not
    the PnP fix from the detector's raw centroids."""
    from vlcsim.chain import process_frame
    from vlcsim.sweep import config_from_dict
    from vlcsim.sweep.pipeline import evaluate_point, noise_seed, prepare_group, render_params

    cfg = config_from_dict({
        "sweep": {"scene": "office", "camera": "generic640", "width": 160, "height": 120,
                  "led": "A", "seed": 2},
        "fixed": {"spp": 4, "exposure_s": 1e-4},
        "axes": {"camera_dx_m": [0.0]},
    })
    point = cfg.point((0,))
    setup = prepare_group(cfg, render_params(cfg, point))
    camera, timing, waveforms, radiance = compose_point(cfg, setup, point)
    chain = process_frame(radiance, camera=camera, exposure_s=timing.exposure_s,
                          waveforms=waveforms, seed=noise_seed(cfg, point),
                          detect_options={"readout_axis": 0, "decision": "snr"}, leds=setup.leds,
                          world_from_camera=setup.world_from_camera)
    assert chain.refined_centroids_px  # the refinement moves centroids at this point
    assert evaluate_point(cfg, setup, point)["position_error_m"] == chain.position_error_m
