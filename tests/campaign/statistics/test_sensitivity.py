"""Spearman and partial rank correlations against scipy / the regression definition."""

import numpy as np
import pytest
from scipy import stats

from mcloads.campaign.statistics import sensitivity as S


def _data(seed=0, n=400):
    rng = np.random.default_rng(seed)
    X = rng.normal(size=(n, 4))
    X[:, 1] += 0.6 * X[:, 0]  # correlated inputs make PRCC differ from Spearman
    Y = np.column_stack([np.exp(X[:, 0]) + 0.2 * rng.normal(size=n), X[:, 2] ** 3 - X[:, 1],
                         rng.normal(size=n)])
    return X, Y


def test_spearman_matches_scipy_with_missing_cases():
    X, Y = _data()
    Y[5, 1] = np.nan
    rho, _ = S.spearman_matrix(X, Y)
    for i in range(4):
        for j in range(3):
            ok = np.isfinite(Y[:, j])
            assert rho[i, j] == pytest.approx(stats.spearmanr(X[ok, i], Y[ok, j])[0], abs=1e-12)


def test_prcc_matches_residual_definition():
    X, Y = _data(1)
    prcc, _ = S.prcc_matrix(X, Y)
    RX, RY = stats.rankdata(X, axis=0), stats.rankdata(Y, axis=0)
    for i in range(4):
        others = np.column_stack([np.ones(len(X)), np.delete(RX, i, axis=1)])
        for j in range(3):
            ex = RX[:, i] - others @ np.linalg.lstsq(others, RX[:, i], rcond=None)[0]
            ey = RY[:, j] - others @ np.linalg.lstsq(others, RY[:, j], rcond=None)[0]
            assert prcc[i, j] == pytest.approx(np.corrcoef(ex, ey)[0, 1], abs=1e-10)


def test_top_drivers():
    X, Y = _data(2)
    rho, _ = S.spearman_matrix(X, Y)
    d = S.top_drivers(rho, k=2, input_names=["a", "b", "c", "d"])
    assert d.index.shape == (3, 2)
    assert d.names[0, 0] == "a" and d.names[1, 0] == "c"
    assert np.all(np.abs(d.value[:, 0]) >= np.abs(d.value[:, 1]))


def test_constant_input_and_too_few_cases():
    X = np.column_stack([np.ones(10), np.arange(10.0)])
    rho, warn = S.spearman_matrix(X, np.arange(10.0)[:, None])
    assert np.isnan(rho[0, 0]) and rho[1, 0] == pytest.approx(1.0) and warn
    rho, warn = S.spearman_matrix(X[:2], np.arange(2.0)[:, None])
    assert np.all(np.isnan(rho)) and warn


def test_ranks_are_scipys_values_and_layout():
    """The transposed ranking gives scipy's rankdata(a, axis=0): its values (ties averaged,
    NaN rows as scipy ranks them) and its column-major layout, so every later sum sees the
    same array."""
    from scipy import stats

    from mcloads.campaign.statistics.sensitivity import _ranks

    rng = np.random.default_rng(3)
    a = rng.standard_normal((300, 40))
    a[:, ::3] = np.round(a[:, ::3], 1)                        # ties
    for x in (a, a[:, :1], a[:5], np.asfortranarray(a)):
        got, ref = _ranks(x), stats.rankdata(x, axis=0)
        np.testing.assert_array_equal(got, ref)
        assert got.strides == ref.strides and got.shape == ref.shape
    np.testing.assert_array_equal(_ranks(a[:, 0]), stats.rankdata(a[:, 0]))
