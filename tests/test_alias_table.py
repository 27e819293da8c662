import numpy as np
import pytest
from scipy import stats

from arlight.core.alias_table import AliasTable
from arlight.core.backend import mitsuba


@pytest.mark.parametrize("weights", [np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.0, 5.0, 0.0, 1e-6, 1.0]),
                                     np.random.default_rng(3).pareto(1.5, 2000)])
def test_the_table_holds_the_weights_normalised(weights):
    """Slot i keeps i with probability[i] and gives alias[i] otherwise: summed over the slots,
    each outcome's chance is its weight over the total (zero weights never drawn)."""
    table = AliasTable(weights)
    np.testing.assert_allclose(table.pmf(), weights / weights.sum(), rtol=1e-9, atol=1e-15)
    assert np.all((table.probability >= 0) & (table.probability <= 1))


def test_device_draws_follow_the_weights():
    """Four million draws from uniform 32-bit integers against the weights by Pearson's test; an
    outcome of 1e-4 of the total drawn as often as it should be, one of weight 0 never."""
    from arlight.core.lanes import lane_rng

    mi = mitsuba()
    weights = np.concatenate([np.random.default_rng(1).uniform(0.5, 2.0, 300), [0.0, 1e-4 * 376.0]])
    table = AliasTable(weights)
    draws = 1 << 22
    counts = np.bincount(np.asarray(table.sample(lane_rng(draws, 9).next_uint32())), minlength=len(weights))
    assert counts[300] == 0
    expected = weights / weights.sum() * draws
    assert stats.chisquare(counts[:300], expected[:300] * counts[:300].sum() / expected[:300].sum()).pvalue > 1e-3
    assert abs(counts[301] - expected[301]) < 4 * np.sqrt(expected[301])
    assert isinstance(table.sample(mi.UInt32(0)), mi.UInt32)


@pytest.mark.parametrize("weights", [np.zeros(3), np.array([1.0, -1.0]), np.array([1.0, np.nan]), np.zeros(0),
                                     np.ones((2, 2))])
def test_bad_weights_are_refused(weights):
    with pytest.raises(ValueError, match="alias table"):
        AliasTable(weights)
