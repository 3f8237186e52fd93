"""vlcsim.sensor.photon_transfer: the EMVA 1288 method, on exact data and on the simulated sensor."""

import numpy as np
import pytest

from vlcsim.sensor.photon_transfer import emva_analysis, evaluate


def test_emva_analysis_recovers_an_exact_linear_camera():
    # noise-free photon-transfer data of a linear camera, saturating after step 8 of 10
    k, eta, read_e, dark_e_per_s, black = 0.8, 0.6, 3.0, 40.0, 64.0
    t = np.linspace(0.1, 1.0, 10)
    u_p = 5000.0 * t
    signal_e = eta * u_p + dark_e_per_s * t
    s2_y = k ** 2 * (signal_e + read_e ** 2) + 1 / 12
    s2_y[8:] = [0.5 * s2_y[7], 0.1]  # clipped: the variance collapses past saturation
    d = {"texp_s": t, "u_p": u_p, "u_y": k * signal_e + black, "s2_y": s2_y,
         "u_ydark": k * dark_e_per_s * t + black,
         "s2_ydark": k ** 2 * (dark_e_per_s * t + read_e ** 2) + 1 / 12}
    res = emva_analysis(d)
    assert res["gain_dn_per_e"] == pytest.approx(k, rel=1e-12)
    assert res["read_noise_e"] == pytest.approx(read_e, rel=1e-9)
    assert res["dark_current_e_per_s"] == pytest.approx(dark_e_per_s, rel=1e-9)
    assert res["saturation_capacity_e"] == pytest.approx(eta * u_p[7], rel=1e-12)


@pytest.mark.slow
def test_evaluate_recovers_the_configured_sensor():
    res = evaluate(camera_name="iphone6", size=64, steps=30)
    # reached here: 0.7 %, 0.6 %, 1.0 %, 1.8 % (at most 1.3 % and 1.8 % over seeds 1, 2, 1288)
    bounds = {"gain_dn_per_e": 0.02, "read_noise_e": 0.02, "dark_signal_e": 0.02,
              "saturation_capacity_e": 0.03}
    for q, bound in bounds.items():
        r = res[q]
        assert abs(r["recovered"] - r["configured"]) <= bound * r["configured"], (q, r)
    # the EMVA saturation point sits 2–4 shot-noise σ below the hard clip (3.1 σ here)
    sat = res["saturation_capacity_e"]
    assert sat["clip_e"] - 4 * np.sqrt(sat["clip_e"]) < sat["configured"] \
        < sat["clip_e"] - 2 * np.sqrt(sat["clip_e"])
