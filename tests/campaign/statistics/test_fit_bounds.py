"""Tolerance bounds that follow the fitted family (Gumbel exact pivot; GEV and Weibull pivot
at the fitted shape) and the ``auto`` design rule that uses them where N < 1,705.

Coverage: each bound must exceed the true P99.865 quantile in about 90 % of repeated
samples. Bands (docs/statistics.md): 2,000 trials give a binomial sd of 0.0067; the
tabulated factor's own Monte Carlo (10,000 samples for the Gumbel, 2,000 per shape grid
point for the GEV / Weibull, seeded) adds a fixed offset of sd 0.003 / 0.0067. 3 sd of the
two together: 0.022 (Gumbel) and 0.028 (GEV, Weibull); using the fitted instead of the true
shape moved the coverage by at most +2.4 points in the populations measured. Hence 90 %
+/- 2.5 % for the exact Gumbel pivot and 87-93 % for the two shape-estimated pivots.
"""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mcloads.campaign.statistics import fits as F
from mcloads.campaign.statistics import tolerance as T
from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics
from mcloads.campaign.store import CampaignStore, extrema_frame

P, C = 0.99865, 0.90
TRIALS = 2000
POPULATIONS = {
    "gumbel": ("gumbel", stats.gumbel_r(3, 2)),
    "weibull c=1.5": ("weibull", stats.weibull_min(1.5, 2, 3)),
    "gev xi=+0.2": ("gev", stats.genextreme(-0.2, 3, 2)),  # scipy c = -xi
}
BAND = {"gumbel": (0.875, 0.925), "weibull": (0.87, 0.93), "gev": (0.87, 0.93)}
# Measured with this seed (docs/statistics.md), n = 50 / 200: Gumbel 89.8 / 90.0 %,
# Weibull c = 1.5 89.9 / 89.3 %, GEV xi = +0.2 90.9 / 91.3 %.


@pytest.mark.parametrize("n", [50, 200])
@pytest.mark.parametrize("name", list(POPULATIONS))
def test_fit_family_bound_coverage(name, n):
    family, dist = POPULATIONS[name]
    rng = np.random.default_rng(1)
    x = dist.rvs(size=(n, TRIALS), random_state=rng)  # items = trials
    b = T.fit_tolerance_bound(x, family, P, C)
    assert b.method == T.FIT_BOUND_METHODS[family]
    assert np.all(np.isfinite(b.value))
    frac = float(np.mean(b.value >= dist.ppf(P)))
    lo, hi = BAND[family]
    assert lo <= frac <= hi, f"{name}, n = {n}: coverage {frac:.4f}"


def test_scale_normalised_pivot_would_fail_the_band():
    """Why the pivot is normalised by q_p - q_r and not by the scale: the scale-normalised
    statistic (q_hat - q_p)/scale_hat taken at the fitted GEV shape covers only ~78 % at
    n = 50, because its quantile depends strongly on the shape."""
    n, rng = 50, np.random.default_rng(1)
    dist = stats.genextreme(-0.2, 3, 2)
    x = dist.rvs(size=(n, TRIALS), random_state=rng)
    f = F.fit_family("gev", x, P)
    grid = np.array(T.GEV_XI_GRID)

    def t_scale(xi):
        th = T._pivot_params("gev", n, float(xi))
        q_hat = F._quantile("gev", P, tuple(th.T))
        return np.quantile((q_hat - float(T._standard_sample("gev", np.array(P), xi))) / th[:, 1], 1 - C)

    need = (grid >= -0.6) & (grid <= 1.0)
    tab = np.array([t_scale(g) for g in grid[need]])
    u = f.quantile - np.interp(f.params["xi"], grid[need], tab) * f.params["scale"]
    frac = float(np.mean(u >= dist.ppf(P)))
    assert frac < 0.85
    good = float(np.mean(T.fitted_family_bound(f, C).value >= dist.ppf(P)))
    assert BAND["gev"][0] <= good <= BAND["gev"][1]


def test_gumbel_factor_against_an_independent_monte_carlo():
    """The Gumbel factor is exact: a fresh 40,000-sample simulation of the pivot (another
    seed, scipy's sampler) gives the same (1 - C)-quantile within its sampling error."""
    n = 30
    k = float(T.pivot_factor("gumbel", n))
    x = stats.gumbel_r.rvs(size=(n, 40_000), random_state=np.random.default_rng(99))
    f = F.fit_family("gumbel", x, P)
    r = T.pivot_reference_probability(P)
    q_ref = f.params["loc"] - f.params["scale"] * np.log(-np.log(r))
    stat = (f.quantile - stats.gumbel_r.ppf(P)) / (f.quantile - q_ref)
    # coverage of k in the fresh sample: 90 % +/- 3 sd of (4e4 fresh, 1e4 table) samples
    cov = np.mean(stat >= -k)
    assert abs(cov - C) < 3 * math.sqrt(C * (1 - C) * (1 / 40_000 + 1 / T.PIVOT_SAMPLES["gumbel"]))


@pytest.mark.parametrize("family", T.FIT_BOUND_FAMILIES)
def test_bounds_are_location_scale_equivariant_and_lower_by_symmetry(family):
    dist = {"gumbel": stats.gumbel_r(0, 1), "gev": stats.genextreme(-0.1),
            "weibull": stats.weibull_min(2.0)}[family]
    x = dist.rvs(size=(80, 5), random_state=np.random.default_rng(4))
    b = T.fit_tolerance_bound(x, family)
    b2 = T.fit_tolerance_bound(10.0 + 3.0 * x, family)
    assert np.allclose(b2.value, 10.0 + 3.0 * b.value, rtol=1e-6)
    lo = T.fit_tolerance_bound(-x, family, side="lower")
    assert np.allclose(lo.value, -b.value)
    q = F.fit_family(family, x).quantile
    assert np.all(b.value > q)  # a 90 % bound lies above the point estimate


def test_factor_cache_interpolation_and_large_n_scaling():
    k1 = T.pivot_factor("gev", [200, 200], [0.15, 0.2])
    hits = T._pivot_factor_at.cache_info().hits
    k2 = T.pivot_factor("gev", [200, 200], [0.15, 0.2])
    assert np.array_equal(k1, k2) and T._pivot_factor_at.cache_info().hits > hits
    a, b = (T._pivot_factor_at("gev", 200, xi, P, C) for xi in (0.1, 0.2))
    assert k1[0] == pytest.approx(0.5 * (a + b)) and k1[1] == pytest.approx(b)
    # beyond the largest simulated size: the factor of n = 400 scaled by sqrt(400 / n)
    k400 = T.pivot_factor("weibull", 400, 3.0)
    assert T.pivot_factor("weibull", 1600, 3.0) == pytest.approx(k400 / 2)
    assert T.pivot_factor("gumbel", 127) == pytest.approx(T.pivot_factor("gumbel", 120) * math.sqrt(120 / 127))
    assert np.isnan(T.pivot_factor("gumbel", 2))
    with pytest.raises(ValueError):
        T.pivot_factor("normal", 10)


def test_scaled_factor_is_conservative_at_n_1000():
    """n > 400 uses the n = 400 factor scaled by sqrt(400/n); sqrt(n) k falls with n, so
    the coverage at n = 1,000 is at or a little above 90 % (measured 91.2 %, Weibull c = 1.5)."""
    dist = stats.weibull_min(1.5, 2, 3)
    x = dist.rvs(size=(1000, 1000), random_state=np.random.default_rng(5))
    frac = float(np.mean(T.fit_tolerance_bound(x, "weibull").value >= dist.ppf(P)))
    assert 0.88 <= frac <= 0.95


def test_bad_items_are_nan_not_errors():
    x = np.random.default_rng(0).gumbel(size=(30, 3))
    x[:, 1] = 2.0  # zero variance
    x[2:, 2] = np.nan  # two valid cases
    b = T.fit_tolerance_bound(x, "gev")
    assert np.isfinite(b.value[0]) and np.isnan(b.value[1]) and np.isnan(b.value[2])
    text = " ".join(b.warnings)
    assert "item 1: zero variance" in text and "item 2: N=2 < 3" in text
    small = T.fit_tolerance_bound(x[:12, :1], "weibull")
    assert any("N=12 < 20" in w for w in small.warnings)


# --- the auto design rule on campaign directories ---------------------------------------

def _write_campaign(root, names, mx, mn):
    store = CampaignStore(root)
    store.prepare()
    n = mx.shape[0]
    store.write_batch(0, extrema_frame(np.arange(n), names, mx, mn, mx * 0, mx * 0),
                      pd.DataFrame(columns=["case_id", "event", "time"]),
                      pd.DataFrame(columns=["case_id", "error", "traceback"]), {})


def test_auto_design_follows_the_fit_family_on_a_campaign_directory(tmp_path):
    """N = 200 per-case extremes from skewed populations (the audit's situation): the normal
    bound lies below the sample extreme on most items and never covers the true P99.865.
    ``fit-tolerance`` gives each item's fit-family bound (floored at the observed extreme);
    the ``auto`` design rule (design.py) is never below the sample extreme, covers the true
    quantile on most items and is location-scale equivariant (min side = -2 x max side)."""
    rng = np.random.default_rng(20261213)
    n, per = 200, 40
    pops = {"weibull": stats.weibull_min(1.5, 2, 3), "gev": stats.genextreme(-0.2, 3, 2),
            "gumbel": stats.gumbel_r(3, 2), "normal": stats.norm(100, 10)}
    names = [f"{k}_{j}" for k in pops for j in range(per)]
    mx = np.column_stack([d.rvs(size=n, random_state=rng) for d in pops.values() for _ in range(per)])
    mn = -2.0 * mx  # min side: the same shapes, negated
    _write_campaign(tmp_path, names, mx, mn)
    ft = compute_campaign_statistics(tmp_path, n_boot=0, write=False, design="fit-tolerance")["statistics"]
    for side in ("max", "min"):
        expected = [T.FIT_BOUND_METHODS[f] for f in ft[f"fit_{side}"]]
        assert list(ft[f"fit_bound_method_{side}"]) == expected  # clean data: the tail screen passes
        fitted = (ft[f"design_basis_{side}"] == "fitted").to_numpy()
        assert list(ft[f"design_method_{side}"][fitted]) == list(np.array(expected, dtype=object)[fitted])
        red = np.fmax if side == "max" else np.fmin
        assert np.array_equal(ft[f"design_{side}"], red(ft[f"fit_bound_{side}"], ft[side]))
    assert set(ft["fit_bound_method_max"]) >= {"gev-pivot", "weibull-pivot", "gumbel-tolerance", "normal"}
    st = compute_campaign_statistics(tmp_path, n_boot=0)["statistics"]
    assert np.allclose(st["design_min"], -2.0 * st["design_max"], rtol=1e-9)  # equivariance
    assert set(st["design_basis_max"]) <= {"fitted", "observed-extreme"}
    pop = st["item"].str.split("_").str[0].to_numpy()
    skewed = pop != "normal"
    q_true = np.array([pops[p_].ppf(P) for p_ in pop])
    below_normal = np.mean((st["normal_bound_max"] < st["max"]).to_numpy()[skewed])
    assert below_normal > 0.7 and (st["design_max"] >= st["max"]).all()
    cover_design = np.mean((st["design_max"].to_numpy() >= q_true)[skewed])
    cover_normal = np.mean((st["normal_bound_max"].to_numpy() >= q_true)[skewed])
    assert cover_normal < 0.1 and cover_design > 0.8


def test_auto_design_on_the_small_liftoff_campaign(reference_dir):
    """The real (small, 24-case) liftoff campaign: N < N_FIT_MIN, so every item is on the
    small-n rule (normal tolerance bound), never less extreme than its observed extreme,
    and flagged beyond-10x exactly where the criterion holds."""
    from mcloads.campaign.statistics.design import N_FIT_MIN

    st = compute_campaign_statistics(reference_dir, n_boot=0, write=False)["statistics"]
    assert len(st) > 0 and (st["n"] < N_FIT_MIN).all()
    for side, sign in (("max", 1.0), ("min", -1.0)):
        d = st[f"design_{side}"].to_numpy(dtype=float)
        ext = st[side].to_numpy(dtype=float)
        live = np.isfinite(d)
        assert set(st[f"design_basis_{side}"]) <= {"small-n", "observed-extreme", "none", "component"}
        assert np.all(sign * d[live] >= sign * ext[live] - 1e-9 * np.abs(ext[live]))
        mean = st[f"mean_{side}"].to_numpy(dtype=float)
        far = live & (np.abs(d - mean) > 10 * np.abs(ext - mean))
        flagged = st[f"design_flag_{side}"].str.contains("beyond-10x").to_numpy()
        assert np.array_equal(far & (st[f"design_basis_{side}"] != "none").to_numpy(), flagged)


def test_explicit_design_options_still_work(tmp_path):
    """The explicit [statistics] design choices give that bound, floored at the observed
    extreme (then method observed-extreme)."""
    x = stats.weibull_min.rvs(1.5, 2, 3, size=(200, 2), random_state=np.random.default_rng(8))
    _write_campaign(tmp_path, ["a", "b"], x, -x)
    for design, col in (("normal", "normal_bound"), ("lognormal", "lognormal_bound"), ("fit", "q"),
                        ("order-statistic", "os_bound"), ("fit-tolerance", "fit_bound")):
        st = compute_campaign_statistics(tmp_path, n_boot=0, write=False, design=design)["statistics"]
        st = st.set_index("item")
        assert np.array_equal(st["design_max"], np.fmax(st[f"{col}_max"], st["max"])), design
        floored = ~(st[f"{col}_max"] >= st["max"])
        assert (st["design_method_max"][floored] == "observed-extreme").all()
        assert set(st["design_method_max"][~floored]) <= ({design} if design != "fit-tolerance"
                                                          else {T.FIT_BOUND_METHODS[f] for f in st["fit_max"]})
    with pytest.raises(ValueError):
        compute_campaign_statistics(tmp_path, design="weibull")


def test_tail_screen_moves_an_implausibly_heavy_fit_to_the_next_family(tmp_path):
    """Per-case extremes with a point mass (a load that is ~0 in 60 % of the cases, as some
    pad-separation items of the liftoff campaign): the lognormal / GEV fit of such data has
    an enormous upper tail (the fitted law expects a far larger maximum than observed).
    The design bound then comes from the next family whose fit is consistent with the
    observed extreme, and stays within a few times the observed spread."""
    rng = np.random.default_rng(12)
    n = 200
    x = np.where(rng.random(n) < 0.6, 1e-9 * rng.random(n), stats.weibull_min.rvs(1.8, 0, 100, size=n,
                                                                                 random_state=rng))
    _write_campaign(tmp_path, ["ps"], x[:, None], -x[:, None])
    st = compute_campaign_statistics(tmp_path, n_boot=0, write=False,
                                     design="fit-tolerance")["statistics"].set_index("item").loc["ps"]
    f = F.fit_all(x)
    chosen, _ = F.choose_fit(f)
    assert st["fit_max"] == chosen[0]
    assert F.max_log_probability(f[chosen[0]], x)[0] < math.log(0.01)  # the chosen fit fails
    assert st["fit_bound_method_max"] != T.FIT_BOUND_METHODS[chosen[0]]
    assert st["design_method_max"] == st["fit_bound_method_max"]
    assert x.max() < st["design_max"] < x.max() + 3 * (x.max() - x.mean())
    assert "max: the " + chosen[0] + " fit's tail is too heavy for the observed extreme" in st["warnings"]


def test_max_log_probability_is_uniform_under_the_true_law():
    """N ln F(x_(N)) of the fit: under the fitted true family F(X_(N))^N is close to
    uniform, so the 1 % screen rejects a correctly specified fit rarely (measured <= 0.3 %
    at n = 50 and 200)."""
    x = stats.gumbel_r.rvs(size=(200, 2000), random_state=np.random.default_rng(3))
    lp = F.max_log_probability(F.fit_family("gumbel", x), x)
    assert np.mean(lp < math.log(0.01)) < 0.01
    assert 0.3 < np.median(np.exp(lp)) < 0.7


def test_tail_warning_for_a_fit_family_bound(tmp_path):
    """300 Weibull cases plus a cluster of 4 at 3.5 (a second mechanism): the chosen Gumbel
    fit's bound lies below all 4, more than Binomial(304, 0.00135) allows at 99 % (2): the
    tail warning names the bound and the model."""
    rng = np.random.default_rng(4)
    body = stats.weibull_min.rvs(3, size=300, random_state=rng)
    x = np.r_[body, [3.5] * 4][:, None]
    _write_campaign(tmp_path, ["w"], x, -x)
    st = compute_campaign_statistics(tmp_path, n_boot=0, write=False,
                                     design="fit-tolerance")["statistics"].set_index("item").loc["w"]
    assert st["fit_bound_method_max"] == "gumbel-tolerance" and st["fit_bound_max"] < 3.5
    assert st["design_max"] == 3.5 and st["design_basis_max"] == "observed-extreme"  # floored
    assert ("max: 4 of 304 cases lie past the design bound (gumbel-tolerance)" in st["warnings"]
            and "the Gumbel model underestimates this tail" in st["warnings"])
