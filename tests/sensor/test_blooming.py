"""Blooming in the sensor: charge above the full well spills along the column, conserved."""

from __future__ import annotations

import numpy as np

from vlcsim.camera import get_preset
from vlcsim.sensor import NoiseSwitches, expose_photons

CAM = get_preset("generic640").scaled(64)  # 64×48


def _spot(electrons_peak: float) -> np.ndarray:
    """Green photons giving ``electrons_peak`` e⁻ in one pixel (QE divided out)."""
    photons = np.zeros((CAM.height, CAM.width, 3), np.float32)
    photons[24, 30, 1] = electrons_peak / CAM.quantum_efficiency[1]
    return photons


def test_blooming_conserves_the_charge_and_spills_along_the_column():
    """5 full wells in one pixel, no noise: 5 pixels of its column hold one full well each (the
    sum is conserved), and no other column gets any."""
    fw = CAM.full_well_e
    off = NoiseSwitches.off()
    bloom = NoiseSwitches(**{**off.__dict__, "blooming": True})
    out = expose_photons(_spot(5 * fw), camera=CAM, exposure_s=1e-3, noise=bloom)
    e = out.electrons[..., 1]
    assert float(e.sum()) == np.float32(5 * fw) * 1.0
    np.testing.assert_allclose(e[22:27, 30], fw, rtol=1e-6)
    assert float(np.delete(e, 30, axis=1).sum()) == 0.0
    clipped = expose_photons(_spot(5 * fw), camera=CAM, exposure_s=1e-3, noise=off).electrons
    assert float(clipped.sum()) == fw  # without blooming the excess is destroyed


def test_blooming_keeps_the_shot_noisy_charge():
    """With shot and read noise, the bloomed frame's total charge is the Poisson total of the
    spot (mean 20 full wells, std √N), well above the clipped one."""
    fw = CAM.full_well_e
    on = NoiseSwitches.only("shot", "read", "quantization")
    bloom = NoiseSwitches(**{**on.__dict__, "blooming": True})
    total = float(expose_photons(_spot(20 * fw), camera=CAM, exposure_s=1e-3, noise=bloom,
                                 seed=3).electrons[..., 1].sum())
    n = 20 * fw
    read_sum_std = CAM.read_noise_e * np.sqrt(CAM.width * CAM.height)
    assert abs(total - n) < 5 * np.sqrt(n + read_sum_std**2)
