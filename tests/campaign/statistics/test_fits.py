"""Fits: parameter recovery against scipy's generic fitter, family identification, bad data."""

import numpy as np
import pytest
from scipy import stats

from mcloads.campaign.statistics import fits as F

N, TRIALS = 500, 200

# The identification requirement: n = 500, 200 trials per population, all five families.
POPULATIONS = {
    "normal": ("normal", stats.norm(100, 10)),
    "lognormal s=0.3": ("lognormal", stats.lognorm(0.3, scale=5)),
    "lognormal s=0.5": ("lognormal", stats.lognorm(0.5, scale=5)),
    "lognormal s=0.8": ("lognormal", stats.lognorm(0.8, scale=5)),
    "weibull c=1.5": ("weibull", stats.weibull_min(1.5, 2, 3)),
    "weibull c=2": ("weibull", stats.weibull_min(2, 2, 3)),
    "weibull c=3": ("weibull", stats.weibull_min(3, 2, 3)),
    "gev xi=+0.2": ("gev", stats.genextreme(-0.2, 3, 2)),  # scipy c = -xi
    "gev xi=-0.2": ("gev", stats.genextreme(0.2, 3, 2)),
    "gev xi=+0.5": ("gev", stats.genextreme(-0.5, 3, 2)),
    "gev xi=-0.5": ("gev", stats.genextreme(0.5, 3, 2)),
    "gumbel": ("gumbel", stats.gumbel_r(3, 2)),
}


def _ident_rates(pops, families=F.FAMILIES, seed=2024, rule="parsimony"):
    """Fit every family to TRIALS samples of N per population in one vectorised call."""
    rng = np.random.default_rng(seed)
    x = np.concatenate([d.rvs(size=(N, TRIALS), random_state=rng) for d in pops.values()], axis=1)
    fits = F.fit_all(x, families=families)
    chosen, _ = F.choose_fit(fits, rule=rule)
    return fits, {k: chosen[i * TRIALS:(i + 1) * TRIALS] for i, k in enumerate(pops)}


# The identification requirement ("> 90 % identified at n = 500") and its regression floors
# are WITHDRAWN (issue 12): the design rule no longer rests on the family choice
# (design.py, docs/statistics.md *Design bound*). The Neyman-Pearson tests below keep
# documenting why no rule could meet it.


def test_lognormal_03_vs_gumbel_inseparable_even_with_known_parameters():
    # Neyman-Pearson between the lognormal(s=0.3) and its closest Gumbel, both parameters
    # KNOWN: the per-case log-density ratio d has n E[d] ~ 0.6, sd(n) ~ 1.1 at n = 500, so
    # even the best test is right in only ~70 % (and cannot give > 90 % on both laws).
    rng = np.random.default_rng(5)
    ln = stats.lognorm(0.3, scale=5)
    x = ln.rvs(size=100_000, random_state=rng)
    g = stats.gumbel_r(*stats.gumbel_r.fit(x))
    d = ln.logpdf(x) - g.logpdf(x)
    assert stats.norm.cdf(np.sqrt(N) * d.mean() / d.std()) < 0.80


def _minimax_rate(p_law, q_law, rng, trials=2000):
    """Best equal-error rate of ANY test of p_law against q_law on N draws, both known.

    The Neyman-Pearson likelihood-ratio test with the threshold that equalises the two
    error rates; a point outside one law's support counts for the other law.
    """
    xp = p_law.rvs(size=(trials, N), random_state=rng)
    xq = q_law.rvs(size=(trials, N), random_state=rng)
    with np.errstate(divide="ignore", invalid="ignore"):
        sp = np.sum(p_law.logpdf(xp) - q_law.logpdf(xp), axis=1)
        sq = np.sum(p_law.logpdf(xq) - q_law.logpdf(xq), axis=1)
    sp, sq = np.nan_to_num(sp, nan=np.inf), np.nan_to_num(sq, nan=-np.inf)
    t = np.unique(np.concatenate([sp, sq]))
    right_p = 1.0 - np.searchsorted(np.sort(sp), t, side="right") / trials  # P(sp > t)
    right_q = np.searchsorted(np.sort(sq), t, side="right") / trials  # P(sq <= t)
    return float(np.max(np.minimum(right_p, right_q)))


@pytest.mark.parametrize("pop, family", [("lognormal s=0.3", "gumbel"), ("weibull c=3", "gev")])
def test_requirement_pairs_inseparable_even_with_known_parameters(pop, family):
    # Two populations the requirement names, closer than n = 500 can tell apart: no rule,
    # whatever it knows, is right > 90 % on both. Closest law (min KL) by scipy's ML fit to
    # 10^5 draws. Measured: lognormal 0.3 vs Gumbel 0.72; Weibull c=3 vs GEV xi=-0.21 0.82.
    rng = np.random.default_rng(5)
    p_law = POPULATIONS[pop][1]
    ref = {"gumbel": stats.gumbel_r, "gev": stats.genextreme}[family]
    q_law = ref(*ref.fit(p_law.rvs(size=100_000, random_state=rng)))
    if family == "gev":  # the closest GEV is itself a required population (|xi| >= 0.2)
        assert abs(q_law.args[0]) >= 0.2
    assert _minimax_rate(p_law, q_law, rng) < 0.88


def test_minimax_rate_separates_distinct_laws():
    # Analytic check: N(0, 1) against N(delta, 1) on N draws, best rate Phi(sqrt(N) delta / 2)
    # (0.868 for delta = 0.1); and distinct families are told apart always.
    rng = np.random.default_rng(6)
    exact = stats.norm.cdf(np.sqrt(N) * 0.1 / 2)
    assert _minimax_rate(stats.norm(0, 1), stats.norm(0.1, 1), rng) == pytest.approx(exact, abs=0.015)
    assert _minimax_rate(stats.lognorm(0.8, scale=5), stats.weibull_min(1.5, 0, 5), rng) > 0.99


def test_choose_fit_rules():
    fits = F.fit_all(stats.norm(100, 10).rvs(size=(500, 50), random_state=np.random.default_rng(9)))
    a, _ = F.choose_fit(fits, rule="aic")
    aic = np.stack([fits[f].aic for f in fits])
    assert np.all(a == np.array(list(fits), dtype=object)[np.argmin(aic, axis=0)])
    p, _ = F.choose_fit(fits)
    k = {f: F.N_PARAMS[f] for f in fits}
    for j in range(50):  # chosen: within 2 of the minimum, no supported family has fewer params
        sup = [f for f in fits if fits[f].aic[j] <= aic[:, j].min() + 2]
        assert p[j] in sup and k[p[j]] == min(k[f] for f in sup)
    assert np.all(F.choose_fit(fits, delta=0.0)[0] == a)
    with pytest.raises(ValueError):
        F.choose_fit(fits, rule="bic")


def test_ml_matches_scipy_fit():
    rng = np.random.default_rng(11)
    cases = [("gev", stats.genextreme(-0.25, 3, 2)), ("gev", stats.genextreme(0.3, 3, 2)),
             ("weibull", stats.weibull_min(1.8, 2, 3)), ("gumbel", stats.gumbel_r(3, 2))]
    for fam, d in cases:
        x = d.rvs(size=1000, random_state=rng)
        r = F.fit_family(fam, x)
        ref = {"gev": stats.genextreme, "weibull": stats.weibull_min, "gumbel": stats.gumbel_r}[fam]
        par = ref.fit(x)
        ll_ref = ref.logpdf(x, *par).sum()
        assert r.loglik[0] >= ll_ref - 1e-6  # at least as good as scipy's optimum
        assert r.loglik[0] == pytest.approx(ll_ref, abs=1e-3)
    # scipy genextreme shape c = -xi
    x = stats.genextreme(0.3, 3, 2).rvs(size=1000, random_state=rng)
    assert F.fit_family("gev", x).params["xi"][0] == pytest.approx(-stats.genextreme.fit(x)[0], abs=1e-3)


def test_quantiles_and_gof_normal():
    x = stats.norm(10, 2).rvs(size=(400, 1), random_state=np.random.default_rng(1))
    r = F.fit_family("normal", x, p=0.99865)
    assert r.quantile[0] == pytest.approx(r.params["mu"][0] + 2.99998 * r.params["sigma"][0], rel=1e-5)
    # textbook A^2 (Stephens 1974) with the reversed-order sum, scipy's cdf
    f = np.sort(stats.norm.cdf(x[:, 0], r.params["mu"][0], r.params["sigma"][0]))
    i = np.arange(1, f.size + 1)
    a2 = -f.size - np.mean((2 * i - 1) * (np.log(f) + np.log(1 - f[::-1])))
    assert r.ad[0] == pytest.approx(a2, rel=1e-9)
    assert r.ppcc[0] > 0.995 and r.ad[0] < 1.0


def test_chosen_quantile_accurate_when_family_confused():
    # The engineering consequence of the confusion above is small: P99.865 quantile error.
    d = stats.norm(100, 10)
    fits, ch = _ident_rates({"normal": d}, seed=3)
    q = F.chosen_quantile(fits, ch["normal"])
    q_aic = F.chosen_quantile(fits, F.choose_fit(fits, rule="aic")[0])
    assert np.sqrt(np.mean((q_aic / d.ppf(0.99865) - 1) ** 2)) < 0.03
    err = q / d.ppf(0.99865) - 1
    assert np.sqrt(np.mean(err**2)) < 0.03


def test_bad_data_gives_nan_and_warnings():
    x = np.column_stack([
        [1.0, 2.0, np.nan, np.nan, np.nan],  # N = 2
        [5.0] * 5,  # zero variance
        [np.nan] * 5,  # all missing
        [1.0, 2.5, 2.0, np.nan, 4.0],  # fine, one NaN
        [-1.0, 2.5, 2.0, 3.0, 4.0],  # lognormal impossible
    ])
    fits = F.fit_all(x)
    for r in fits.values():
        assert np.all(np.isnan(r.quantile[:3]))
    assert np.isfinite(fits["normal"].quantile[3])
    text = " ".join(w for r in fits.values() for w in r.warnings)
    for msg in ["item 0: N=2 < 3", "item 1: zero variance", "item 2: N=0", "item 3: 1 missing",
                "item 4: values <= 0"]:
        assert msg in text
    chosen, warn = F.choose_fit(fits)
    assert chosen[0] == "" and "item 0: no family" in warn[0]


def test_maxima_minima_separately():
    rng = np.random.default_rng(4)
    hi = stats.gumbel_r(10, 1).rvs(size=(300, 2), random_state=rng)
    lo = -stats.gumbel_r(10, 1).rvs(size=(300, 2), random_state=rng)
    r = F.fit_maxima_minima(hi, lo, families=("gumbel",))
    assert np.all(r["min"]["gumbel"].quantile < -14) and np.all(r["max"]["gumbel"].quantile > 14)


def test_maxima_minima_concurrent_sides_are_the_serial_bits():
    """The min side fitted in a second thread (issue 17 item 5) gives the serial fits to
    the bit: every parameter, metric, quantile and warning of both sides, on a panel of
    skewed, heavy-tailed, negative, missing-case and constant items."""
    rng = np.random.default_rng(17)
    n = 400
    cols = [stats.genextreme(-0.2, 3, 2).rvs(size=(n, 8), random_state=rng),
            stats.weibull_min(1.5, 2, 3).rvs(size=(n, 6), random_state=rng),
            stats.norm(-50, 4).rvs(size=(n, 6), random_state=rng),
            stats.lognorm(0.5, scale=5).rvs(size=(n, 6), random_state=rng),
            np.full((n, 1), 2.5)]
    x_max = np.concatenate(cols, axis=1)
    x_max[rng.random(x_max.shape) < 0.01] = np.nan
    x_min = x_max - np.abs(stats.gumbel_r(1, 2).rvs(size=x_max.shape, random_state=rng))
    serial = F.fit_maxima_minima(x_max, x_min, concurrent=False)
    both = F.fit_maxima_minima(x_max, x_min, concurrent=True)
    for side in ("max", "min"):
        for fam in F.FAMILIES:
            a, b = serial[side][fam], both[side][fam]
            for k in ("n", "loglik", "aic", "ad", "ppcc", "quantile"):
                np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=f"{side} {fam} {k}")
            for k in a.params:
                np.testing.assert_array_equal(a.params[k], b.params[k], err_msg=f"{side} {fam} {k}")
            assert a.warnings == b.warnings
    assert serial["min"]["gev"].warnings or serial["max"]["normal"].warnings  # the constant item


def test_gev_at_its_upper_shape_bound_says_why():
    """A point mass (most cases at one value, a few above: the per-case maximum of a load
    whose peak is its static value in most cases) drives the GEV shape to its upper bound
    xi = 2; the fit says so beside 'did not converge' (which the design rule reads: its
    behaviour is unchanged), and an interior fit says neither."""
    rng = np.random.default_rng(0)
    x = np.full(500, 1000.0) + 1e-9 * rng.standard_normal(500)
    k = rng.choice(500, 40, replace=False)
    x[k] += 5 * np.abs(rng.standard_normal(40))
    good = stats.genextreme.rvs(-0.1, loc=10, scale=2, size=500, random_state=1)
    r = F.fit_family("gev", np.column_stack([x, good]))
    assert r.params["xi"][0] == 2.0 and abs(r.params["xi"][1] - 0.1) < 0.1
    assert "item 0: gev ML did not converge" in r.warnings
    assert any(w.startswith("item 0: gev shape at its bound xi = 2 (") and "point mass" in w
               for w in r.warnings)
    assert not any(w.startswith("item 1:") for w in r.warnings)
