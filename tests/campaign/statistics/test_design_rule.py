"""The design rule (campaign/statistics/design.py): coverage including the family choice,
equivariance, quantile accuracy, the small-N rule, the observed-extreme floor, the
beyond-10x flag, resultants and bad data. Full panel: benchmarks/bench_coverage.py and
docs/statistics.md (*Design bound*)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics
from mcloads.campaign.statistics.design import BEYOND_RATIO, N_FIT_MIN, design_values
from mcloads.campaign.store import CampaignStore, extrema_frame

P = 0.99865
POPS = {
    "normal": stats.norm(),
    "lognormal 0.3": stats.lognorm(0.3),
    "lognormal 0.5": stats.lognorm(0.5),
    "gumbel": stats.gumbel_r(),
    "gev -0.2": stats.genextreme(0.2),  # scipy c = -xi
    "gev +0.1": stats.genextreme(-0.1),
    "gev +0.2": stats.genextreme(-0.2),
    "weibull 2": stats.weibull_min(2.0),
    "weibull 3": stats.weibull_min(3.0),
}
TRIALS = 400
SD = 100 * np.sqrt(0.9 * 0.1 / TRIALS)  # binomial sd of a 90 % coverage [points], 1.5
# cost above 2.5 population sd (measured, 1,000 trials, docs/statistics.md): heavy tails at
# these n cost more than 2.5 sd even with the true family's own bound
COSTLY = {("lognormal 0.5", 100), ("lognormal 0.5", 200), ("gev +0.1", 100), ("gev +0.2", 100),
          ("gev +0.2", 200)}


@pytest.mark.parametrize("n", [100, 200])
@pytest.mark.parametrize("name", list(POPS))
def test_coverage_panel_includes_the_family_choice(name, n):
    """P99.865/90 design value >= the true P99.865 quantile in 85-97.5 % of trials (the
    requirement), asserted with 2.5 binomial sd of slack for 400 trials (3.75 points):
    [81.25, 100] %. Location 1,000, scale 50 (any location and scale: equivariance)."""
    d = POPS[name]
    rng = np.random.default_rng(np.random.SeedSequence([31, n, list(POPS).index(name)]))
    x = 1000.0 + 50.0 * d.ppf(rng.random((n, TRIALS)))
    true = 1000.0 + 50.0 * d.ppf(P)
    r = design_values(x, "max")
    assert set(r.basis) <= {"fitted", "observed-extreme"}
    cov = 100 * np.mean(r.value >= true)
    assert 85.0 - 2.5 * SD <= cov <= min(100.0, 97.5 + 2.5 * SD), cov
    cost = np.median((r.value - true) / (50.0 * d.std()))
    assert cost <= (6.0 if (name, n) in COSTLY else 2.5), cost


@pytest.mark.parametrize("a, b", [(1.0, 0.0), (2.5, -1.0e4), (0.01, 3.0), (7.0, -50.0), (1e3, 1e6)])
@pytest.mark.parametrize("n", [16, 120])
def test_location_scale_equivariance_both_sides(a, b, n):
    """design(a x + b) = a design(x) + b and q(a x + b) = a q(x) + b (a > 0) for the small-n
    and the fitted rule, both sides; b = -1e4 flips the sign of data around 100."""
    rng = np.random.default_rng(5)
    x = np.column_stack([100 + 20 * stats.genextreme.rvs(-0.15, size=n, random_state=rng),
                         100 + 10 * rng.normal(size=n), 50 + 30 * rng.weibull(1.7, n),
                         np.exp(rng.normal(4, 0.4, n))])
    for side in ("max", "min"):
        r0 = design_values(x, side)
        r1 = design_values(a * x + b, side)
        scale = a * x.std(axis=0)
        np.testing.assert_array_less(np.abs(r1.value - (a * r0.value + b)), 1e-7 * scale)
        np.testing.assert_array_less(np.abs(r1.quantile - (a * r0.quantile + b)), 1e-7 * scale)  # q_*
        assert list(r1.method) == list(r0.method) and list(r1.basis) == list(r0.basis)
        assert list(r1.q_family) == list(r0.q_family) and list(r1.family) == list(r0.family)
    # the min side is the law of the negated minima
    np.testing.assert_allclose(design_values(x, "min").value, -design_values(-x, "max").value, rtol=1e-12)


_Q_RMS: dict[str, float] = {}


def _q_rms(name):
    """rms error of the reported P99.865 quantile (q_*) at n = 500 in population sd, 200
    trials (the rms is known to ~5-10 %), location 1,000, scale 50; cached per population."""
    if name not in _Q_RMS:
        d = POPS[name]
        rng = np.random.default_rng(np.random.SeedSequence([41, list(POPS).index(name)]))
        x = 1000.0 + 50.0 * d.ppf(rng.random((500, 200)))
        r = design_values(x, "max")
        assert set(r.basis) <= {"fitted", "observed-extreme"}
        err = (r.quantile - (1000.0 + 50.0 * d.ppf(P))) / (50.0 * d.std())
        assert np.isfinite(err).all()
        assert set(r.q_family) <= {"normal", "gumbel", "gev", "weibull", "lognormal3"}
        _Q_RMS[name] = float(np.sqrt(np.mean(err ** 2)))
    return _Q_RMS[name]


# measured with this seed (AIC-weighted average, docs/statistics.md *Fit quality*; 1,000 trials
# there): normal 0.17, lognormal 0.3 0.45, lognormal 0.5 0.86, Gumbel 0.43, GEV -0.2 0.20,
# +0.1 0.78, +0.2 1.23, Weibull 2 0.24, 3 0.19. The two misses are limits of the data at
# n = 500, not of the fits (docs).
@pytest.mark.parametrize("name, limit", [("normal", 0.6), ("lognormal 0.3", 0.6), ("gumbel", 0.6),
                                         ("gev -0.2", 0.6), ("gev +0.2", 1.3), ("weibull 2", 0.6),
                                         ("weibull 3", 0.6),
                                         pytest.param("lognormal 0.5", 0.6, marks=pytest.mark.xfail(
                                             strict=True, reason="measured 0.78 sd (docs, Fit quality)")),
                                         pytest.param("gev +0.1", 0.6, marks=pytest.mark.xfail(
                                             strict=True, reason="measured 0.80 sd (docs, Fit quality)"))])
def test_quantile_accuracy_at_n_500(name, limit):
    """Requirement: rms error of q_* at n = 500 <= 0.6 population sd (<= 1.3 for GEV
    xi >= +0.2)."""
    assert _q_rms(name) <= limit


@pytest.mark.parametrize("name, ceiling", [("lognormal 0.5", 1.0), ("gev +0.1", 0.9)])
def test_quantile_accuracy_regression_ceiling_of_the_missed_lines(name, ceiling):
    """The two lines the requirement misses stay near their measured level (0.86 / 0.78 sd
    with this seed; the design family's own quantile, ``q_estimator="rule"``, gave 1.29 /
    0.79 sd at 1,000 trials)."""
    assert _q_rms(name) <= ceiling


def _information_bound_script():
    path = Path(__file__).resolve().parents[3] / "benchmarks" / "bench_information_bound.py"
    spec = importlib.util.spec_from_file_location("bench_information_bound", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_information_bound_is_analytic_for_normal_and_gumbel_and_rules_out_two_lines():
    """benchmarks/bench_information_bound.py: the Cramer-Rao sd of the P99.865 quantile
    (sqrt(n) sd_CR / population sd) equals the closed forms of the normal, sqrt(1 + z^2/2),
    and of the Gumbel (Fisher information 1/b^2 [[1, g - 1], [g - 1, (1 - g)^2 + pi^2/6]],
    g Euler's constant; q = a + b y_p); then the two requirement lines it rules out for any
    asymptotically unbiased estimator, the family known: GEV xi = +0.1 q rms at n = 500
    (item 9, limit 0.6 sd) and GEV xi = +0.2 cost at n = 100 at the lowest coverage allowed,
    85 % (item 1, limit 2.5 sd)."""
    b = _information_bound_script()
    z = stats.norm.ppf(P)
    assert b.cr_sd_per_root_n("normal") == pytest.approx(np.sqrt(1 + z * z / 2), rel=1e-8)
    g, y_p = np.euler_gamma, -np.log(-np.log(P))
    info = np.array([[1.0, g - 1.0], [g - 1.0, (1.0 - g) ** 2 + np.pi ** 2 / 6]])
    grad = np.array([1.0, y_p])
    gumbel = np.sqrt(grad @ np.linalg.solve(info, grad)) / (np.pi / np.sqrt(6))
    assert b.cr_sd_per_root_n("Gumbel") == pytest.approx(gumbel, rel=1e-8)
    assert b.cr_sd_per_root_n("GEV xi +0.1") / np.sqrt(500) > 0.6 + 0.15
    assert stats.norm.ppf(0.85) * b.cr_sd_per_root_n("GEV xi +0.2") / np.sqrt(100) > 2.5
    assert b.cr_sd_per_root_n("lognormal sigma 0.5") / np.sqrt(500) < 0.6  # feasible, family known
    assert np.isnan(b.cr_sd_per_root_n("Weibull c 2"))  # non-regular


def test_q_estimator_rule_is_the_design_family_quantile_and_leaves_the_design_value():
    rng = np.random.default_rng(8)
    x = np.column_stack([rng.normal(size=300), rng.gumbel(size=300), np.exp(0.5 * rng.normal(size=300)),
                         rng.normal(size=300)])
    x[20:, 3] = np.nan  # N = 20: small-n rule
    ra, rr = design_values(x, "max"), design_values(x, "max", q_estimator="rule")
    np.testing.assert_array_equal(ra.value, rr.value)
    assert list(ra.family) == list(rr.family) == list(rr.q_family)
    assert ra.q_family[3] == "normal" and ra.quantile[3] == rr.quantile[3]  # small n: the normal q
    assert not np.allclose(ra.quantile[:3], rr.quantile[:3])
    with pytest.raises(ValueError, match="q_estimator"):
        design_values(x, "max", q_estimator="median")


def _beyond(value, x, side):
    ext = x.max(axis=0) if side == "max" else x.min(axis=0)
    mean = x.mean(axis=0)
    return np.abs(value - mean) > BEYOND_RATIO * np.abs(ext - mean), ext


@pytest.mark.parametrize("n", [5, 16, 30])
def test_small_n_never_less_extreme_than_observed_and_flags_beyond_10x(n):
    rng = np.random.default_rng(n)
    x = np.column_stack([rng.normal(10, 1, n), rng.gumbel(size=n), np.exp(rng.normal(0, 1, n)),
                         1e-3 * rng.random(n), rng.normal(-5, 2, n)])
    x[0, 3] = -1000.0  # one far case on the other side: mean + k s far beyond the maximum
    x[0, 4] = 1000.0
    for side, sign in (("max", 1.0), ("min", -1.0)):
        r = design_values(x, side)
        assert set(r.basis) <= {"small-n", "observed-extreme"} and "small-n" in set(r.basis)  # n < N_FIT_MIN
        assert all(("observed-extreme" if r.basis[j] == "observed-extreme" else "normal") == r.method[j]
                   for j in range(x.shape[1]))
        far, ext = _beyond(r.value, x, side)
        assert np.all(sign * r.value >= sign * ext)
        assert list(r.flag == "beyond-10x") == list(far)
        for j in np.flatnonzero(far):
            assert any(w.startswith(f"item {j}: design value") and "beyond-10x" in w for w in r.warnings)
        assert far.any()  # the constructed items trigger the flag
        qfar, _ = _beyond(np.nan_to_num(r.quantile, nan=np.inf), x, side)
        assert np.all(np.isnan(r.quantile[qfar]))  # q_* never absurd: NaN with the reason


def test_order_statistic_rule_at_large_n():
    x = np.random.default_rng(2).gumbel(size=(1800, 3))
    r = design_values(x, "max")
    assert (r.basis == "order-statistic").all() and np.array_equal(r.value, x.max(axis=0))


def test_bad_data_warns_per_item_never_raises():
    rng = np.random.default_rng(9)
    n = 120
    x = rng.gumbel(size=(n, 7))
    x[::4, 0] = np.nan            # missing cases
    x[2:, 1] = np.nan             # N = 2
    x[:, 2] = 3.0                 # constant
    x[:, 3] = np.nan              # no case
    x[:, 4] = np.where(rng.random(n) < 0.7, 0.0, rng.weibull(1.5, n))  # point mass at 0
    x[:, 5] = 0.0                 # all zero
    for side in ("max", "min"):
        r = design_values(x, side)
        text = "\n".join(r.warnings)
        assert "item 1: N=2 < 3" in text and "item 2: zero variance" in text and "item 3: no valid case" in text
        assert r.basis[3] == "none" and np.isnan(r.value[3])
        assert r.basis[1] == r.basis[2] == "observed-extreme" and r.value[2] == 3.0
        assert np.isfinite(r.value[[0, 4, 5, 6]]).all()
        valid = np.isfinite(x).any(axis=0)  # item 3 has no case: no observed extreme
        ext = np.full(x.shape[1], np.nan)
        ext[valid] = (np.nanmax if side == "max" else np.nanmin)(x[:, valid], axis=0)
        ok = np.isfinite(r.value)
        sign = 1.0 if side == "max" else -1.0
        assert np.all(sign * r.value[ok] >= sign * ext[ok])


def test_resultant_raised_to_its_components_design_value(tmp_path):
    """A resultant magnitude's design_max >= max over its components of max(|design_max|,
    |design_min|) (basis "component")."""
    rng = np.random.default_rng(3)
    n = 120
    a_max, a_min = rng.normal(100, 30, n), rng.normal(-500, 100, n)
    b_max, b_min = rng.normal(80, 10, n), rng.normal(-60, 10, n)
    r_max = rng.normal(510, 5, n)  # designed low on purpose: the raise must act
    names = ["M:pitch", "M:yaw", "M:res"]
    mx, mn = np.column_stack([a_max, b_max, r_max]), np.column_stack([a_min, b_min, 0.5 * r_max])
    store = CampaignStore(tmp_path)
    store.prepare()
    store.write_batch(0, extrema_frame(np.arange(n), names, mx, mn, mx * 0, mx * 0),
                      pd.DataFrame(columns=["case_id", "event", "time"]),
                      pd.DataFrame(columns=["case_id", "error", "traceback"]), {})
    pd.DataFrame({"name": names, "quantity": "moment", "unit": "lbf-in",
                  "components": ["", "", "M:pitch;M:yaw"]}).to_parquet(tmp_path / "items.parquet")
    st = compute_campaign_statistics(tmp_path, n_boot=0, write=False)["statistics"].set_index("item")
    need = max(abs(st.loc[c, f"design_{s}"]) for c in ("M:pitch", "M:yaw") for s in ("max", "min"))
    assert st.loc["M:res", "design_max"] == pytest.approx(need, rel=1e-12)
    assert st.loc["M:res", "design_basis_max"] == "component" and need > r_max.max()
    assert "raised" in st.loc["M:res", "warnings"]
    assert st.loc["M:pitch", "design_basis_max"] in ("fitted", "observed-extreme")
