"""Monte Carlo evaluation: NEES consistency with the χ² band of the actual trial count, which a
mis-tuned filter fails; error levels; the blocked gap; reproducibility; short runs."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.stats import chi2

from vlcsim.positioning.montecarlo import MonteCarloConfig, run_monte_carlo

TRIALS = 20
BASE = MonteCarloConfig(trials=TRIALS, duration_s=20.0, seed=4, blocked_s=((8.0, 10.0),))


def _mistuned(scale: float) -> MonteCarloConfig:
    """The filter assumes IMU noise densities ``scale`` × the simulated ones."""
    n = BASE.noise
    return replace(BASE, filter_noise=replace(n, accel_density_m_s2_rt_hz=scale
                                              * n.accel_density_m_s2_rt_hz,
                                              gyro_density_rad_s_rt_hz=scale
                                              * n.gyro_density_rad_s_rt_hz))


def in_band_fractions(result, probability: float = 0.99) -> tuple[float, float]:
    """Fractions of steps whose trial-averaged NEES (position, orientation; 3 dof each) lies in
    the two-sided χ² interval of a consistent filter: ``χ²_{(1∓p)/2}(3N) / N`` for N trials."""
    n = result.position_error_m.shape[0]
    lo, hi = (chi2.ppf(q, 3 * n) / n for q in ((1 - probability) / 2, (1 + probability) / 2))
    return tuple(float(np.mean((x >= lo) & (x <= hi)))
                 for x in (result.nees_position, result.nees_orientation))


def consistent(result) -> bool:
    """A consistent filter keeps both NEES inside the 99% band on ≥ 80% of the steps (steps are
    correlated, so not on 99%: 8 seeds of this setting gave ≥ 88% position, ≥ 95% orientation)."""
    return min(in_band_fractions(result)) >= 0.8


@pytest.fixture(scope="module")
def well_tuned():
    return run_monte_carlo(BASE)


def test_well_tuned_filter_is_consistent(well_tuned):
    assert consistent(well_tuned)
    s = well_tuned.summary
    # The summary's band is the 95% one for the same N and 3 dof.
    assert s["nees_band"] == pytest.approx([chi2.ppf(0.025, 3 * TRIALS) / TRIALS,
                                            chi2.ppf(0.975, 3 * TRIALS) / TRIALS], rel=1e-12)


@pytest.mark.parametrize("scale", [3.0, 1 / 3])
def test_mistuned_filter_fails_the_same_check(scale):
    """3× the IMU noise: NEES too small (orientation in band on 17% of steps); ⅓×: too large."""
    result = run_monte_carlo(_mistuned(scale))
    assert not consistent(result)
    ori = result.nees_orientation.mean()
    assert ori < 3 / 1.5 if scale > 1 else ori > 3 * 1.5


def test_errors_match_the_filter_sigma_and_the_gap_grows_it(well_tuned):
    res, s = well_tuned, well_tuned.summary
    assert s["trials"] == TRIALS and s["duration_s"] == pytest.approx(20.0)
    assert 0.0 < s["frames_with_led_fraction"] < 1.0      # includes the blocked gap
    # The 0.1 m initial error is corrected to the filter's own final σ (4.5 cm, height mostly).
    final_sigma = np.sqrt((res.position_sigma_m[:, -1] ** 2).sum(-1)).mean()
    assert s["final_position_error_rmse_m"] == pytest.approx(final_sigma, rel=0.35)
    assert s["final_position_error_rmse_m"] < 0.06
    # Gaussian: 99.73% of components inside ±3σ.
    assert s["position_within_3sigma_fraction"] > 0.99
    assert s["orientation_within_3sigma_fraction"] > 0.99
    # During the blocked gap the covariance grows (propagation only).
    gap = (res.t_s > 8.0) & (res.t_s < 10.0)
    before = np.searchsorted(res.t_s, 8.0) - 1
    assert res.position_sigma_m[:, gap].max() > res.position_sigma_m[:, before].max()


def test_same_seed_same_result(well_tuned):
    assert run_monte_carlo(replace(BASE)).summary == well_tuned.summary


def test_short_runs_report_no_after_10s_maximum():
    s = run_monte_carlo(MonteCarloConfig(trials=2, duration_s=3.0, seed=1)).summary
    assert s["duration_s"] == 3.0 and s["max_position_error_after_10s_m"] is None
    assert s["max_position_error_m"] > 0
