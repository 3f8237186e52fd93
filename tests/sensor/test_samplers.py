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


class _Words:
    """A stand-in Generator whose ``bit_generator.random_raw`` returns given words in turn."""

    def __init__(self, *calls):
        self.bit_generator, self._calls = self, list(calls)

    def random_raw(self, size):
        words = np.asarray(self._calls.pop(0), np.uint64)
        assert words.size == size
        return words


def test_poisson_alias_ties_compare_all_53_bits():
    """A 32-bit word whose 21 acceptance bits equal the cell's prob_hi (P = 2⁻²¹) is decided by
    32 fresh bits against prob's low bits: u = prob − 1 keeps the column, u = prob gives the
    alias, as the 53-bit comparison u < prob of the table does."""
    from vlcsim.sensor.samplers import _alias_tables32

    table = poisson_alias_table().reshape(-1, 128)
    m = 80  # λ = 5
    cells = [j for j in range(128) if (table[m, j] >> np.uint64(11)) % (1 << 32) != 0
             and table[m, j] & np.uint64(127) != j][:2]
    assert len(cells) == 2
    prob = [int(table[m, j]) >> 11 for j in cells]
    high, low = _alias_tables32()
    assert all(int(high[m * 128 + j]) >> 11 == p >> 32 and int(low[m * 128 + j]) == p % (1 << 32)
               for j, p in zip(cells, prob, strict=True))
    # both draws: column j, sieve bits 0 (no remainder draw: r = 0), acceptance bits prob_hi
    halves = [((p >> 32) << 11) | j for j, p in zip(cells, prob, strict=True)]
    main = [halves[0] | (halves[1] << 32)]
    fresh = [(prob[0] - 1) % (1 << 32), prob[1] % (1 << 32)]
    x = poisson_small(np.full(2, m / 16, np.float32), _Words(main, fresh))
    assert x.tolist() == [cells[0], int(table[m, cells[1]]) & 127]
