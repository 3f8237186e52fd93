"""vlcsim.sensor.samplers: the exact Poisson and normal samplers against scipy.stats."""

import numpy as np
import pytest
from scipy import stats

from vlcsim.sensor.samplers import poisson_alias_table, poisson_small, standard_normal


def _alias_pmf(m):
    """The distribution the packed alias row m implies: column j w.p. 1/128, kept if u < prob.

    A full cell is stored as ``0·2¹¹ + j``: prob 0, so it always gives its alias field, j.
    """
    row = poisson_alias_table().reshape(-1, 128)[m]
    keep = (row >> np.uint64(11)).astype(np.float64) / 2.0 ** 53
    alias = (row & np.uint64(127)).astype(int)
    pmf = np.zeros(128)
    np.add.at(pmf, np.arange(128), keep / 128)
    np.add.at(pmf, alias, (1 - keep) / 128)
    return pmf


@pytest.mark.parametrize("m", [0, 1, 7, 80, 255, 399])
def test_poisson_alias_table_is_the_exact_pmf(m):
    pmf = stats.poisson.pmf(np.arange(128), m / 16)
    # float64 precision: scipy's pmf itself sums to 1 within ~2e-15 (the remainder sits on the mode)
    np.testing.assert_allclose(_alias_pmf(m), pmf, rtol=0, atol=5e-15)


@pytest.mark.parametrize("lam", [0.0, 0.03, 0.0624, 0.7, 3.7, 5.06, 12.3, 24.99])
def test_poisson_sampler_matches_scipy(lam):
    lam32 = np.float32(lam)
    x = poisson_small(np.full(200_000, lam32, np.float32), np.random.Generator(np.random.SFC64(1)))
    np.testing.assert_array_equal(x, np.round(x))
    if lam == 0:
        assert not x.any()
        return
    counts = np.bincount(x.astype(int))
    k = np.arange(counts.size)
    expected = stats.poisson.pmf(k, float(lam32)) * x.size
    # pool the sparse tails so every chi-square cell expects >= 20 draws
    keep = expected >= 20
    obs = np.append(counts[keep], x.size - counts[keep].sum())
    exp = np.append(expected[keep], x.size - expected[keep].sum())
    obs, exp = (obs[:-1], exp[:-1]) if exp[-1] < 20 else (obs, exp)
    chi2 = np.sum((obs - exp) ** 2 / exp)
    assert stats.chi2.sf(chi2, max(obs.size - 1, 1)) > 1e-3, (lam, chi2)
    sigma = np.sqrt(lam32 / x.size)
    assert abs(x.mean() - lam32) < 5 * sigma


def test_poisson_sampler_on_a_ramp_has_exact_moments():
    # every λ distinct (grid rows and remainders all exercised): Σx ~ Poisson(Σλ)
    lam = np.linspace(0, 24.999, 400_000, dtype=np.float32)
    x = poisson_small(lam, np.random.Generator(np.random.SFC64(2)))
    total = lam.astype(np.float64).sum()
    assert abs(x.sum() - total) < 5 * np.sqrt(total)
    resid = (x - lam) ** 2 - lam  # E = 0, Var = 2λ² + λ
    assert abs(resid.sum()) < 5 * np.sqrt(np.sum(2 * lam.astype(float) ** 2 + lam))


def test_box_muller_normals_match_scipy():
    z = np.empty(2 ** 20 + 1, np.float32)
    standard_normal(np.random.Generator(np.random.SFC64(3)), out=z)
    assert stats.kstest(z, "norm").pvalue > 1e-3
    h = (z.size + 1) // 2
    pairs = z[:h - 1].astype(float) ** 2 + z[h:].astype(float) ** 2  # chi-square(2) = Exp(2)
    assert stats.kstest(pairs, "expon", args=(0, 2)).pvalue > 1e-3
    assert abs(np.corrcoef(z[:h - 1], z[h:])[0, 1]) < 5 / np.sqrt(h)
    n_tail = np.count_nonzero(np.abs(z) > 4)
    expected = 2 * stats.norm.sf(4) * z.size
    assert abs(n_tail - expected) < 5 * np.sqrt(expected)
