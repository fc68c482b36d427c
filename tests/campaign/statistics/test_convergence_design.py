"""convergence.parquet tracks the reported design value ("design" rows: value, basis, family,
bootstrap band) of the interface items over case-id prefixes."""

import re
import shutil
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mcloads.campaign.statistics import campaign_stats as CS
from mcloads.campaign.statistics.convergence import (early_stop_index, interface_item_names,
                                                     relative_changes, stop_schedule,
                                                     top_design_items)
from mcloads.campaign.statistics.design import design_values

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from test_stats_store import N_CASES, _make_campaign  # noqa: E402


@pytest.fixture(scope="module")
def small(reference_dir, tmp_path_factory):
    """The small liftoff campaign (24 cases, interface items in items.parquet)."""
    d = tmp_path_factory.mktemp("convd") / "run"
    shutil.copytree(reference_dir, d)
    out = CS.compute_campaign_statistics(d, n_boot=20)
    return d, out


def _design_rows(conv):
    return conv[conv["statistic"] == "design"]


def test_design_rows_are_the_interface_items_without_directions(small):
    d, out = small
    items = pd.read_parquet(d / "items.parquet")
    names = interface_item_names(items)
    rows = _design_rows(out["convergence"])
    assert set(rows["item"]) == set(names) and len(names) >= 10
    assert not any(":dir" in n for n in rows["item"])
    assert set(rows["side"]) == {"max", "min"}
    assert sorted(rows["n"].unique()) == list(CS.checkpoints(24))
    other = out["convergence"][out["convergence"]["statistic"] != "design"]
    assert (other["basis"] == "").all() and (other["family"] == "").all()
    assert set(rows["basis"]) <= {"order-statistic", "fitted", "small-n", "observed-extreme", "component", "none"}


def test_last_checkpoint_equals_statistics_design_values(small):
    d, out = small
    st = pd.read_parquet(d / "statistics.parquet").set_index("item")
    rows = _design_rows(pd.read_parquet(d / "convergence.parquet"))
    last = rows[rows["n"] == rows["n"].max()]
    assert rows["n"].max() == st["n"].max()
    for side in ("max", "min"):
        r = last[last["side"] == side].set_index("item")
        assert np.array_equal(r["value"].to_numpy(float), st.loc[r.index, f"design_{side}"].to_numpy(float),
                              equal_nan=True)
        assert list(r["basis"]) == list(st.loc[r.index, f"design_basis_{side}"])
        assert list(r["unit"]) == list(st.loc[r.index, "unit"])


def test_design_value_on_a_prefix_is_the_rule_on_the_first_n_cases(small):
    d, out = small
    from mcloads.campaign.store import CampaignStore

    rows = _design_rows(out["convergence"])
    item = "M_21-22_at21:pitch"
    w = CampaignStore(d).wide("max", items=[item])
    for n in sorted(rows["n"].unique())[:3]:
        r = rows[(rows["item"] == item) & (rows["side"] == "max") & (rows["n"] == n)].iloc[0]
        dr = design_values(w[item].to_numpy(float)[:n, None], "max")
        assert r["value"] == dr.value[0] and r["basis"] == dr.basis[0] and r["family"] == dr.family[0]


def test_bands_contain_the_value_and_are_seeded(small, tmp_path):
    d, out = small
    rows = _design_rows(out["convergence"])
    fin = rows[np.isfinite(rows["lo"])]
    assert len(fin) > 0.9 * len(rows)
    assert ((fin["lo"] <= fin["value"]) & (fin["value"] <= fin["hi"])).all()
    assert (fin["hi"] > fin["lo"]).mean() > 0.9  # a real band, not a point
    # deterministic: same directory -> same table; another campaign seed -> other design bands
    again = CS.compute_campaign_statistics(d, n_boot=20, write=False)["convergence"]
    pd.testing.assert_frame_equal(again, out["convergence"], check_exact=True)
    other = tmp_path / "other"
    shutil.copytree(d, other)
    toml = (other / "campaign.toml").read_text()
    head, rec = toml.split("[mcloads]", 1)  # the record's seed seeds the bootstrap
    (other / "campaign.toml").write_text(head + "[mcloads]" + re.sub(r"\nseed = (\d+)", r"\nseed = 1\1", rec, 1))
    o = _design_rows(CS.compute_campaign_statistics(other, n_boot=20, write=False)["convergence"])
    assert np.array_equal(o["value"].to_numpy(), rows["value"].to_numpy(), equal_nan=True)
    assert not np.allclose(o["lo"].fillna(0), rows["lo"].fillna(0))
    # the other statistics' bands do not move with the design rows
    base = out["convergence"][out["convergence"]["statistic"] == "mean"]
    nob = CS.compute_campaign_statistics(d, n_boot=20, write=False)["convergence"]
    pd.testing.assert_frame_equal(nob[nob["statistic"] == "mean"], base, check_exact=True)


def test_without_interface_column_the_top_design_items(tmp_path):
    _make_campaign(tmp_path)  # items.parquet without an interface column; 5 items
    out = CS.compute_campaign_statistics(tmp_path, n_boot=10, write=False)
    st = out["statistics"].set_index("item")
    rows = _design_rows(out["convergence"])
    finite = [n for n in st.index if np.isfinite(st.loc[n, ["design_max", "design_min"]].astype(float)).any()]
    assert set(rows["item"]) == set(finite)
    last = rows[rows["n"] == N_CASES]
    for side in ("max", "min"):
        r = last[last["side"] == side].set_index("item")
        assert np.array_equal(r["value"].to_numpy(float), st.loc[r.index, f"design_{side}"].to_numpy(float),
                              equal_nan=True)


def test_top_items_and_schedule():
    names = ["a", "b", "c", "d"]
    assert top_design_items(names, [1.0, -5.0, np.nan, 2.0], [-3.0, 0.0, np.nan, -0.5], top=2) == ["a", "b"]
    assert list(stop_schedule(300, 100, 650)) == [300, 400, 500, 600]
    assert list(stop_schedule(300, 100, 200)) == []


def test_relative_change_of_zero_values_and_nan():
    h = np.array([[0.0, 100.0, np.nan], [0.0, 100.5, np.nan], [0.0, 100.6, 1.0]])
    rel = relative_changes(h)
    assert rel[0, 0] == 0.0 and rel[0, 1] == pytest.approx(0.5 / 100.5) and np.isnan(rel[1, 2])
    assert early_stop_index(h[:, :2], 0.01, 2) == 2
    assert early_stop_index(h, 0.01, 2) is None  # a NaN never counts as converged


def test_band_quantiles_equal_nanquantile():
    import warnings

    from mcloads.campaign.statistics.campaign_stats import _band_quantiles

    rng = np.random.default_rng(3)
    a = rng.normal(size=(200, 300))
    a[rng.random(a.shape) < 0.01] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        ref = np.nanquantile(a, [0.05, 0.95], axis=0)
    assert np.array_equal(_band_quantiles(a, [0.05, 0.95]), ref, equal_nan=True)
    b = rng.normal(size=(50, 7))
    assert np.array_equal(_band_quantiles(b, [0.05, 0.95]), np.quantile(b, [0.05, 0.95], axis=0))


def test_design_rows_at_every_checkpoint_where_the_pivot_factors_ship():
    """At the default P99.865/90 the GEV pivot factors of n >= 100 ship with the package, so
    every convergence checkpoint gets its design row; at another P or C a prefix
    100 <= n < 400 would simulate its own tables and only the cheap ones and the last are
    kept."""
    assert CS._design_checkpoints(300, 0.99865, 0.90) == list(CS.checkpoints(300))
    assert CS._design_checkpoints(300, 0.99865, 0.95) == [30, 60, 90, 300]
    assert CS._design_checkpoints(1000, 0.999, 0.90) == [400, 500, 600, 700, 800, 900, 1000]


def test_fitted_prefixes_carry_the_rule_on_their_cases(tmp_path, monkeypatch):
    """A 200-case campaign: the prefixes 100..200 are fitted (GEV pivot or normal bound) and
    each row is the design rule on the first n cases; no pivot factor is simulated."""
    import test_stats_store as S

    from mcloads.campaign.statistics import tolerance as T

    monkeypatch.setattr(S, "N_CASES", 200)
    S._make_campaign(tmp_path)
    monkeypatch.setenv("MCLOADS_CACHE", str(tmp_path / "cache"))
    monkeypatch.setattr(T, "_simulate_pivot_factor",
                        lambda *a: pytest.fail(f"pivot factor simulated: {a}"))
    T._pivot_factor_at.cache_clear()
    try:
        out = CS.compute_campaign_statistics(tmp_path, n_boot=10, write=False)
    finally:
        T._pivot_factor_at.cache_clear()
    rows = _design_rows(out["convergence"])
    assert sorted(rows["n"].unique()) == list(CS.checkpoints(200))
    from mcloads.campaign.store import CampaignStore

    item = "M_21-22_at21:pitch"
    w = CampaignStore(tmp_path).wide("max", items=[item])[item].to_numpy(float)
    for n in (100, 140, 180):
        r = rows[(rows["item"] == item) & (rows["side"] == "max") & (rows["n"] == n)].iloc[0]
        dr = design_values(w[:n, None], "max")
        assert r["basis"] == "fitted" == dr.basis[0]
        assert r["value"] == dr.value[0] and r["family"] == dr.family[0]
        assert np.isnan(r["lo"]) and np.isnan(r["hi"])  # fitted prefixes carry no band
