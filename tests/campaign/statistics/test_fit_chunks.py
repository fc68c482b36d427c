"""The fits of a large campaign in item chunks (issue 18, item 7): the same bits as
fitting every item at once, warnings renumbered."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from mcloads.campaign.statistics import fits as fits_mod
from mcloads.campaign.statistics.fits import FAMILIES, fit_all

FIELDS = ("n", "loglik", "aic", "ad", "ppcc", "quantile")


def _panel(n_cases=300, n_items=300, seed=7):
    """Columns from every family's law (and shifted / scaled), plus the screened cases: a
    zero-variance column, one with 2 valid cases, one with missing cases, negative data."""
    rng = np.random.default_rng(seed)
    laws = [stats.norm(), stats.lognorm(0.5), stats.gumbel_r(), stats.genextreme(-0.2),
            stats.genextreme(0.2), stats.weibull_min(2.0)]
    cols = []
    for j in range(n_items):
        x = laws[j % len(laws)].rvs(size=n_cases, random_state=rng)
        cols.append(x * (1 + j % 5) - 40.0 * (j % 3))
    x = np.asfortranarray(np.column_stack(cols))  # column-major, as the campaign reader gives
    if n_items > 250:
        x[:, 3] = 2.5
        x[2:, 130] = np.nan
        x[:17, 250] = np.nan
    return x


def _assert_same_fits(a, b):
    for fam in a:
        for k in a[fam].params:
            np.testing.assert_array_equal(a[fam].params[k], b[fam].params[k], err_msg=f"{fam} {k}")
        for k in FIELDS:
            np.testing.assert_array_equal(getattr(a[fam], k), getattr(b[fam], k),
                                          err_msg=f"{fam} {k}")
        assert sorted(a[fam].warnings) == sorted(b[fam].warnings), fam


@pytest.mark.parametrize("chunk", [7, 128, 299])  # 299: a lone last item
def test_chunked_fits_are_the_same_bits(chunk):
    x = _panel()
    whole = fit_all(x, chunk=None)
    _assert_same_fits(whole, fit_all(x, chunk=chunk))
    # the screened items keep their own numbers in the messages
    first = next(iter(whole.values())).warnings
    assert "item 3: zero variance over 300 cases; not fitted" in first
    assert "item 130: N=2 < 3 valid cases; not fitted" in first
    assert "item 250: 17 missing (NaN) case(s) ignored" in first


def test_a_chunk_with_one_fittable_item_gives_the_same_bits():
    """Within a chunk a family may fit one item only (the lognormal: the others have
    values <= 0); its goodness of fit and starting values are the same bits as among many
    (160 cases of the default campaign gave 2 lognormal A^2 values apart in the last bit
    between chunks of 16 and all at once, before the sums were column-major)."""
    x = _panel(n_cases=160, n_items=64, seed=11)
    x[:, :32] = np.abs(x[:, :32]) + 1.0  # positive: lognormal-fittable
    x[:, 32:] -= 1e3  # negative: not
    perm = np.r_[np.arange(32, 47), 0, np.arange(47, 64), np.arange(1, 32)]
    y = np.asfortranarray(x[:, perm])  # chunk 1 of 16: fifteen negative items and one
    whole = fit_all(y, chunk=None)
    _assert_same_fits(whole, fit_all(y, chunk=16))
    _assert_same_fits(whole, fit_all(y, chunk=5))


def test_chunk_bounds_cover_every_item_once():
    # a lone last item is a chunk of its own: test_chunked_fits_are_the_same_bits[299]
    assert fits_mod.chunk_bounds(257, 128) == [(0, 128), (128, 256), (256, 257)]
    assert fits_mod.chunk_bounds(1, 128) == [(0, 1)]
    assert fits_mod.chunk_bounds(128, 128) == [(0, 128)]


def test_chunk_width_follows_the_number_of_cases():
    assert fits_mod.fit_chunk(20_000) == 16  # the measured best of 8, 16, 32, 128
    assert fits_mod.fit_chunk(2_000) == 160
    assert fits_mod.fit_chunk(16) == 20_000  # a smoke campaign: every item at once
    x = _panel(n_cases=300, n_items=300)
    _assert_same_fits(fit_all(x, chunk=None), fit_all(x))  # "auto": 1,066 items, at once
    _assert_same_fits(fit_all(x, chunk=None), fit_all(x, chunk=fits_mod.fit_chunk(20_000)))


def test_ppcc_of_an_item_does_not_depend_on_the_other_items():
    """Each item's ppcc sums run along its own column: the same bits in a panel of 2 and
    of 300 (before, row-major positions gave sums that numpy ordered by the panel's width:
    15 of these 400 items moved in the last bits)."""
    rng = np.random.default_rng(0)
    x = np.asfortranarray(np.sort(rng.gumbel(size=(3000, 400)), axis=0))
    n = np.full(x.shape[1], x.shape[0])
    th = (x.mean(axis=0), x.std(axis=0))
    wide = fits_mod.ppcc("normal", x, n, th)
    for a, b in ((0, 2), (0, 128), (128, 256), (384, 400)):
        some = fits_mod.ppcc("normal", np.asfortranarray(x[:, a:b]), n[a:b],
                             tuple(t[a:b] for t in th))
        np.testing.assert_array_equal(some, wide[a:b])
