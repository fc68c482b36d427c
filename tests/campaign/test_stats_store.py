"""The `mcloads stats DIR` layer: tables from a campaign directory, against direct calls."""

import shutil

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mcloads.campaign.statistics import campaign_stats as CS
from mcloads.campaign.statistics.design import design_values
from mcloads.campaign.statistics import (choose_fit, fit_maxima_minima, max_norm_on_ellipse, ellipse_matrix,
                                         normal_bound, spearman_matrix, tangent_point)
from mcloads.campaign.store import CampaignStore, extrema_frame, read_metadata
from mcloads.inputs.manifest import write_manifest

N_CASES, BATCH = 50, 10
ITEMS = ["F_axial@10", "M_21-22_at21:pitch", "M_21-22_at21:yaw", "bad_nan", "const"]


def _make_campaign(root, batches=None, order=None, seed=7, toml=True, items_meta=True):
    """Synthetic campaign: known distributions, extrema parts written per batch of 10 cases."""
    rng = np.random.default_rng(seed)
    case_ids = np.arange(1, N_CASES + 1)
    wind = rng.normal(10, 2, N_CASES)
    mass = rng.uniform(0.9, 1.1, N_CASES)
    mx = np.empty((N_CASES, len(ITEMS)))
    mx[:, 0] = 1000 + 50 * rng.standard_normal(N_CASES)
    mx[:, 1] = 200 + 30 * wind + 5 * rng.standard_normal(N_CASES)
    mx[:, 2] = 150 + 20 * wind + 10 * rng.standard_normal(N_CASES)
    mx[:, 3] = rng.normal(5, 1, N_CASES)
    mx[:, 3][::3] = np.nan  # a third of the cases missing
    mx[:5, 3] = np.nan
    mx[:, 4] = 3.0
    mn = -mx * 0.8 + rng.normal(0, 1, mx.shape)
    mn[:, 4] = -3.0
    mn[:, 3] = np.where(np.isnan(mx[:, 3]), np.nan, mn[:, 3])
    tmx, tmn = rng.uniform(0, 5, mx.shape), rng.uniform(0, 5, mx.shape)
    store = CampaignStore(root)
    store.prepare()
    nb = N_CASES // BATCH
    for b in (order if order is not None else range(nb)):
        if batches is not None and b not in batches:
            continue
        sl = slice(b * BATCH, (b + 1) * BATCH)
        ext = extrema_frame(case_ids[sl], ITEMS, mx[sl], mn[sl], tmx[sl], tmn[sl])
        ev = pd.DataFrame({"case_id": case_ids[sl], "event": "release", "time": 0.0})
        fl = pd.DataFrame({"case_id": pd.Series([], dtype="int64"), "error": pd.Series([], dtype=str),
                           "traceback": pd.Series([], dtype=str)})
        store.write_batch(b, ext, ev, fl, {n: ("N" if n.startswith("F") else "N*m") for n in ITEMS})
    man = pd.DataFrame({"case_id": case_ids, "wind.speed": wind, "mass.scale": mass,
                        "label": ["a"] * N_CASES})
    write_manifest(man, root / "manifest.parquet", {"case_id": "-", "wind.speed": "m/s", "mass.scale": "-",
                                                     "label": "-"})
    if items_meta:
        pd.DataFrame({"name": ITEMS, "quantity": ["force", "moment", "moment", "force", "force"],
                      "axis": "x", "plane": ["", "pitch", "yaw", "", ""], "node": 21, "station": 1.0,
                      "unit": ["N", "N*m", "N*m", "N", "N"]}).to_parquet(root / "items.parquet")
    if toml:
        (root / "campaign.toml").write_text(
            "[statistics]\nprobability = 0.99865\nconfidence = 0.9\n\n[mcloads]\nseed = 42\n")
    return case_ids, mx, mn


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    root = tmp_path_factory.mktemp("camp")
    data = _make_campaign(root)
    out = CS.compute_campaign_statistics(root, n_boot=100)
    return root, data, out


def test_tables_written_with_exact_columns(campaign):
    root, _, out = campaign
    for name in ("statistics", "ellipses", "sensitivity", "convergence"):
        df = pd.read_parquet(root / f"{name}.parquet")
        assert list(df.columns) == list(out[name].columns)
    assert list(out["statistics"].columns) == CS.statistics_columns()
    for col in ["item", "quantity", "unit", "n", "mean_max", "std_max", "skew_max", "max", "max_case", "t_max",
                "min", "min_case", "t_min", "mean_min", "std_min", "fit_max", "q_max", "gev_aic_max",
                "weibull_ppcc_min", "normal_quantile_max", "normal_bound_max", "lognormal_bound_max",
                "os_bound_max", "design_max", "normal_bound_min", "design_min", "warnings"]:
        assert col in out["statistics"].columns
    meta = read_metadata(root / "statistics.parquet")
    assert meta["probability"] == 0.99865 and meta["confidence"] == 0.9 and meta["units"]["t_max"] == "s"
    assert meta["n_cases"] == N_CASES
    assert list(out["convergence"].columns) == ["item", "side", "unit", "n", "statistic", "value", "lo", "hi",
                                                "basis", "family"]
    assert list(out["sensitivity"].columns) == ["item", "side", "input", "input_unit", "kind", "spearman", "eta2",
                                                "kruskal_p", "share", "rank"]


def test_statistics_match_direct_calls(campaign):
    _, (case_ids, mx, mn), out = campaign
    st = out["statistics"].set_index("item")
    j = 0
    x = mx[:, j]
    r = st.loc[ITEMS[j]]
    assert r["n"] == N_CASES and r["unit"] == "N" and r["quantity"] == "force"
    assert r["mean_max"] == pytest.approx(x.mean(), rel=1e-12)
    assert r["std_max"] == pytest.approx(x.std(ddof=1), rel=1e-12)
    assert r["max"] == x.max() and r["max_case"] == case_ids[np.argmax(x)]
    assert r["min"] == mn[:, j].min() and r["min_case"] == case_ids[np.argmin(mn[:, j])]
    nb = normal_bound(x)
    assert r["normal_bound_max"] == pytest.approx(float(nb.value), rel=1e-12)
    # design rule (design.py): at N = 50 < N_FIT_MIN = 100 the small-n rule, the normal bound
    assert r["design_max"] == pytest.approx(float(design_values(x, "max").value[0]), rel=1e-12)
    assert r["design_max"] == max(r["normal_bound_max"], r["max"]) and r["design_basis_max"] in (
        "small-n", "observed-extreme")
    # the fitted rule on the same data (N >= 100 in a campaign) is the GEV / normal rule
    fitted = design_values(x, "max", n_fit_min=3)
    assert fitted.basis[0] in ("fitted", "observed-extreme") and fitted.value[0] >= r["normal_bound_max"]
    assert r["normal_bound_min"] == pytest.approx(float(normal_bound(mn[:, j], side="lower").value), rel=1e-12)
    assert r["lognormal_bound_max"] > r["mean_max"]
    assert np.isnan(r["os_bound_max"])  # N = 50 < 1,705
    fits = fit_maxima_minima(mx[:, :3], mn[:, :3])
    assert list(st["fit_max"].iloc[:3]) == list(design_values(mx[:, :3], "max").family)  # behind design_max
    assert st["gev_aic_max"].iloc[:3].to_numpy() == pytest.approx(fits["max"]["gev"].aic)
    assert st["normal_quantile_min"].iloc[:3].to_numpy() == pytest.approx(fits["min"]["normal"].quantile)
    assert np.all(st["q_min"].iloc[:3] < st["mean_min"].iloc[:3])  # min side back in load sign


def test_bad_items_warn_not_fail(campaign):
    _, (case_ids, mx, _), out = campaign
    st = out["statistics"].set_index("item")
    assert "zero variance" in st.loc["const", "warnings"]
    assert np.isnan(st.loc["const", "normal_quantile_max"]) and st.loc["const", "fit_max"] == ""
    assert "missing (NaN)" in st.loc["bad_nan", "warnings"]
    assert st.loc["bad_nan", "n"] == np.isfinite(mx[:, 3]).sum()
    assert st.loc["F_axial@10", "warnings"] == ""


def test_all_nan_and_tiny_items(tmp_path):
    store = CampaignStore(tmp_path)
    store.prepare()
    ids = np.arange(1, 5)
    mx = np.column_stack([np.full(4, np.nan), [1.0, 2.0, np.nan, np.nan], [1.0, 2.0, 4.0, 3.0]])
    store.write_batch(0, extrema_frame(ids, ["a", "b", "c"], mx, -mx, mx * 0, mx * 0),
                      pd.DataFrame({"case_id": ids, "event": "x", "time": 0.0}),
                      pd.DataFrame({"case_id": pd.Series([], dtype="int64")}), {})
    out = CS.compute_campaign_statistics(tmp_path, n_boot=20)
    st = out["statistics"].set_index("item")
    assert "no valid cases" in st.loc["a", "warnings"] and "N=2 < 3" in st.loc["b", "warnings"]
    assert np.isfinite(st.loc["c", "normal_bound_max"])
    assert np.isnan(st.loc["a", "quantity"]) and np.isnan(st.loc["a", "unit"])  # no items.parquet
    assert "no manifest.parquet; sensitivity not computed" in list(out["warnings"]["warning"])
    assert len(CS.summary_lines(out)) >= 2


def test_shuffled_part_order_gives_identical_statistics(tmp_path, campaign):
    _, _, ref = campaign
    _make_campaign(tmp_path, order=[3, 0, 4, 2, 1])
    out = CS.compute_campaign_statistics(tmp_path, n_boot=100)
    for name in ("statistics", "ellipses", "sensitivity", "convergence"):
        pd.testing.assert_frame_equal(out[name], ref[name])


def test_partial_campaign(tmp_path):
    case_ids, mx, _ = _make_campaign(tmp_path, batches={0, 2})  # batches 1, 3, 4 not done
    (tmp_path / "events" / "part-00009.parquet").write_bytes(b"")  # stray part of an unfinished batch
    out = CS.compute_campaign_statistics(tmp_path, n_boot=50)
    st = out["statistics"].set_index("item")
    sel = np.r_[0:10, 20:30]
    assert st.loc["F_axial@10", "n"] == 20
    assert st.loc["F_axial@10", "mean_max"] == pytest.approx(mx[sel, 0].mean())
    conv = out["convergence"]
    assert sorted(conv["n"].unique()) == [4, 6, 8, 10, 12, 14, 16, 18, 20]
    c = conv[(conv.item == "F_axial@10") & (conv.side == "max") & (conv.statistic == "mean") & (conv.n == 10)]
    assert c["value"].iloc[0] == pytest.approx(mx[:10, 0].mean())  # case-id prefix


def test_ellipses_auto_pairs_and_design_points(campaign):
    _, (_, mx, mn), out = campaign
    el = out["ellipses"]
    assert set(zip(el.item_x, el.item_y, el.side)) == {("M_21-22_at21:pitch", "M_21-22_at21:yaw", "max"),
                                                        ("M_21-22_at21:pitch", "M_21-22_at21:yaw", "min")}
    r = el[el.side == "max"].iloc[0]
    x, y = mx[:, 1], mx[:, 2]
    S = np.cov(x, y)
    m = np.array([x.mean(), y.mean()])
    assert r["cov_xy"] == pytest.approx(S[0, 1]) and r["mean_y"] == pytest.approx(m[1])
    assert r["probability"] == 0.9973 and r["radius"] == pytest.approx(3.4393, abs=1e-4)
    pt, _ = tangent_point(m, S, (0, -1), r["probability"])
    assert (r["yneg_x"], r["yneg_y"]) == pytest.approx(tuple(pt))
    v, norm = max_norm_on_ellipse(m, ellipse_matrix(S, r["probability"]))
    assert r["maxres"] == pytest.approx(float(norm)) and r["maxres_x"] == pytest.approx(v[0])
    assert r["xpos_x"] == pytest.approx(m[0] + r["radius"] * np.sqrt(S[0, 0]))


def test_explicit_pairs_and_singular(tmp_path):
    _make_campaign(tmp_path)
    out = CS.compute_campaign_statistics(tmp_path, pairs=[("F_axial@10", "const"), ("F_axial@10", "nope")],
                                         write=False, n_boot=0)
    el = out["ellipses"]
    assert len(el) == 2 and el["maxres"].isna().all() and "singular" in el["warnings"].iloc[0]
    assert any("nope" in w for w in out["warnings"]["warning"])
    assert not (tmp_path / "statistics.parquet").exists()


def test_sensitivity_long_table(campaign):
    _, (_, mx, _), out = campaign
    s = out["sensitivity"]
    assert set(s["input"]) == {"wind.speed", "mass.scale"}  # the constant text column is left out
    top = s[(s["rank"] == 1) & (s.side == "max")].set_index("item")
    assert top.loc["M_21-22_at21:pitch", "input"] == "wind.speed"
    assert top.loc["M_21-22_at21:pitch", "input_unit"] == "m/s"
    rng = np.random.default_rng(7)
    wind = rng.normal(10, 2, N_CASES)
    rho, _ = spearman_matrix(wind[:, None], mx[:, 1])
    assert top.loc["M_21-22_at21:pitch", "spearman"] == pytest.approx(rho[0, 0])


def test_convergence_bands_seeded_and_sane(campaign, tmp_path):
    root, (_, mx, _), out = campaign
    c = out["convergence"]
    full = c[(c.item == "F_axial@10") & (c.side == "max") & (c.n == N_CASES)].set_index("statistic")
    assert full.loc["normal_bound", "value"] == pytest.approx(float(normal_bound(mx[:, 0]).value))
    for s in ("mean", "std", "normal_bound"):
        assert full.loc[s, "lo"] < full.loc[s, "value"] < full.loc[s, "hi"]
    assert np.isnan(full.loc["os_bound", "value"])
    # same seed -> same bands; another campaign seed -> different bands
    shutil.copytree(root, tmp_path / "c2")
    again = CS.compute_campaign_statistics(tmp_path / "c2", n_boot=100, write=False)
    pd.testing.assert_frame_equal(again["convergence"], c)
    (tmp_path / "c2" / "campaign.toml").write_text("[mcloads]\nseed = 43\n")
    other = CS.compute_campaign_statistics(tmp_path / "c2", n_boot=100, write=False)["convergence"]
    assert not np.allclose(other["lo"].fillna(0), c["lo"].fillna(0))


def test_os_bound_exact_bootstrap_band():
    # the binomial band equals the resampling band of X_(m) (Hutson & Ernst 2000)
    rng = np.random.default_rng(3)
    n, m = 200, 190
    xs = np.sort(rng.normal(size=n))
    lo, hi = CS._os_exact_band(xs, n, m, 0.9)
    boots = np.sort(xs[rng.integers(0, n, (20000, n))], axis=1)[:, m - 1]
    qlo, qhi = np.quantile(boots, [0.05, 0.95])
    assert np.searchsorted(xs, lo) == pytest.approx(np.searchsorted(xs, qlo), abs=1)
    assert np.searchsorted(xs, hi) == pytest.approx(np.searchsorted(xs, qhi), abs=1)


def test_config_overrides_and_summary(campaign, tmp_path):
    root, _, out = campaign
    o = CS.compute_campaign_statistics(root, p=0.99, confidence=0.5, write=False, n_boot=0, design="fit")
    st, ref = o["statistics"].set_index("item"), out["statistics"].set_index("item")
    assert st.loc["F_axial@10", "normal_bound_max"] < ref.loc["F_axial@10", "normal_bound_max"]
    r = st.loc["F_axial@10"]  # a point estimate, floored at the observed extreme
    assert r["design_max"] == max(r["q_max"], r["max"])
    lines = CS.summary_lines(out)
    assert lines[0].startswith("mcloads stats: 5 items") and any("governing moment" in ln for ln in lines)
    empty = tmp_path / "empty"
    CampaignStore(empty).prepare()
    e = CS.compute_campaign_statistics(empty, write=True)
    assert e["statistics"].empty and CS.summary_lines(e)[0] == "mcloads stats: no completed cases"


def test_more_cases_past_the_design_bound_than_chance_is_warned(tmp_path):
    """A heavy-tailed item: several cases beyond its normal P99.865/90 bound (about 0.08
    expected in 60 cases) is evidence that the normal model underestimates the tail; a
    normal item whose maximum alone passes the bound is not warned."""
    from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics
    from mcloads.campaign.store import CampaignStore, extrema_frame

    rng = np.random.default_rng(3)
    n = 60
    heavy = np.exp(rng.normal(0.0, 0.3, n))
    heavy[[7, 19, 33]] = [60.0, 61.0, 62.0]  # three cases far out in the tail
    tame = rng.normal(10.0, 1.0, n)
    tame[5] = 14.5  # one case past the bound: chance allows one at N = 60
    mx = np.column_stack([heavy, tame])
    store = CampaignStore(tmp_path)
    store.prepare()
    store.write_batch(0, extrema_frame(np.arange(n), ["heavy", "tame"], mx, -mx, mx * 0, mx * 0),
                      pd.DataFrame(columns=["case_id", "event", "time"]),
                      pd.DataFrame(columns=["case_id", "error", "traceback"]), {})
    # design="normal": the default auto rule now takes the chosen fit's bound (a GEV pivot
    # above the three outliers here, tests/campaign/statistics/test_fit_bounds.py)
    st = compute_campaign_statistics(tmp_path, design="normal")["statistics"].set_index("item")
    assert st.loc["heavy", "normal_bound_max"] < 60.0  # reported: the observed extreme
    assert st.loc["heavy", "design_max"] == 62.0 and st.loc["heavy", "design_basis_max"] == "observed-extreme"
    assert "3 of 60 cases lie past the design bound (normal)" in st.loc["heavy", "warnings"]
    assert st.loc["tame", "max"] > st.loc["tame", "normal_bound_max"]
    assert st.loc["tame", "design_max"] == st.loc["tame", "max"]  # floored at the observed extreme
    assert "past the design bound" not in st.loc["tame", "warnings"]


def test_auto_design_takes_the_order_statistic_bound_when_n_allows(tmp_path):
    """N >= 1,705 at P99.865/90: the design load is the distribution-free bound (here the
    sample maximum); below that, the tolerance bound of the chosen fit family."""
    from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics
    from mcloads.campaign.statistics.tolerance import FIT_BOUND_METHODS
    from mcloads.campaign.store import CampaignStore, extrema_frame

    rng = np.random.default_rng(11)
    for n, expected in ((1800, "order-statistic"), (200, "fit family")):
        d = tmp_path / str(n)
        x = rng.gamma(2.0, 1.0, n)[:, None]  # skewed: a normal bound would be too low
        store = CampaignStore(d)
        store.prepare()
        store.write_batch(0, extrema_frame(np.arange(n), ["g"], x, -x, x * 0, x * 0),
                          pd.DataFrame(columns=["case_id", "event", "time"]),
                          pd.DataFrame(columns=["case_id", "error", "traceback"]), {})
        st = compute_campaign_statistics(d, n_boot=0)["statistics"].set_index("item").loc["g"]
        if expected == "order-statistic":
            assert st["design_method_max"] == expected
            assert st["design_max"] == st["os_bound_max"] == x.max()
        else:
            assert st["design_basis_max"] in ("fitted", "observed-extreme")
            assert st["fit_max"] in ("gev", "normal") and st["design_max"] >= x.max()
            assert st["design_max"] == pytest.approx(float(design_values(x, "max").value[0]), rel=1e-12)
