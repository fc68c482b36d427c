"""Numerically-zero and duplicate items: found once, folded, kept in items.parquet."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics
from mcloads.campaign.statistics.folding import fold_items


def _data(seed=0, n=40):
    rng = np.random.default_rng(seed)
    a = rng.normal(1e5, 2e4, n)
    b = rng.normal(-3e4, 1e4, n)
    x_max = np.column_stack([
        a,                                   # 0 load
        a * (1 + 1e-13 * rng.standard_normal(n)),  # 1 same series, round-off apart
        a * (1 + 1e-6),                      # 2 close, but not the same series
        1e-11 * rng.standard_normal(n),      # 3 numerically zero (moment at a free end)
        a,                                   # 4 same numbers, another quantity
        b,                                   # 5 another load
    ])
    x_min = x_max - np.abs(rng.normal(5e3, 1e3, (n, 1)))
    x_min[:, 3] = -1e-11
    return x_max, x_min


QUANTITY = ["moment", "moment", "moment", "moment", "shear", "moment"]
UNIT = ["lbf-in"] * 4 + ["lbf", "lbf-in"]


def test_zero_and_duplicates_found_with_their_tolerances():
    x_max, x_min = _data()
    f = fold_items(x_max, x_min, QUANTITY, UNIT)
    assert f.zero.tolist() == [False, False, False, True, False, False]
    assert f.duplicate_of.tolist() == [-1, 0, -1, -1, -1, -1]
    assert f.keep.tolist() == [True, False, True, False, True, True]


def test_preferred_items_represent_their_series():
    x_max, x_min = _data()
    f = fold_items(x_max, x_min, QUANTITY, UNIT, prefer=[False, True, False, False, False, False])
    assert f.duplicate_of.tolist() == [1, -1, -1, -1, -1, -1]


def test_missing_cases_must_agree_and_all_nan_items_are_left_alone():
    x_max, x_min = _data()
    x_max[3, 1] = x_min[3, 1] = np.nan   # item 1 lacks a case item 0 has
    x_max[:, 5] = x_min[:, 5] = np.nan   # no finite extreme at all
    f = fold_items(x_max, x_min, QUANTITY, UNIT)
    assert f.duplicate_of[1] == -1
    assert not f.zero[5] and f.duplicate_of[5] == -1


def test_zero_is_relative_to_the_largest_item_of_the_quantity():
    # every item of a quantity at round-off: all zero relative to the largest, except the largest
    x = np.full((10, 2), 1e-11)
    x[:, 1] = 1e-30
    f = fold_items(x, -x, ["moment"] * 2, ["lbf-in"] * 2)
    assert f.zero.tolist() == [False, True]


@pytest.fixture(scope="module")
def folded_dir(reference_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("folding") / "run"
    shutil.copytree(reference_dir, d)
    out = compute_campaign_statistics(d, n_boot=0)
    return d, out["statistics"]


def test_campaign_statistics_fold_duplicates_and_zero_items(folded_dir):
    d, st = folded_dir
    items = pd.read_parquet(d / "items.parquet")
    assert {"zero", "duplicate_of"} <= set(items.columns)
    assert items["zero"].any() and (items["duplicate_of"] != "").any()
    by_item = st.set_index("item")
    # the kept lists agree with the statistics rows
    merged = items.set_index("item")[["zero", "duplicate_of"]].merge(by_item[["zero", "duplicate_of"]], left_index=True, right_index=True,
                                                                   suffixes=("", "_st"))
    assert (merged["zero"] == merged["zero_st"]).all()
    assert (merged["duplicate_of"] == merged["duplicate_of_st"]).all()
    # the axial force at both ends of an element without distributed load is one series
    assert by_item.loc["P_21-22_at22", "duplicate_of"] == "P_21-22_at21"
    for name, row in by_item[by_item["duplicate_of"] != ""].iterrows():
        rep = by_item.loc[row["duplicate_of"]]
        assert rep["duplicate_of"] == "" and not rep["zero"]
        for side, pick in (("max", max), ("min", min)):
            np.testing.assert_allclose(row[side], rep[side], rtol=1e-9, atol=0)
            # the representative's design value, never less extreme than the item's own extreme
            assert row[f"design_{side}"] == pick(rep[f"design_{side}"], row[side])
            assert "duplicate" in row[f"design_flag_{side}"]
    zero = by_item[by_item["zero"]]
    assert len(zero) and zero["design_max"].isna().all() and zero["fit_max"].eq("").all()
    # the moment at a free end (the nose tip) is round-off
    assert by_item.loc["M_1-2_at1:pitch", "zero"]


def test_interface_items_are_never_folded_into_internal_ones(folded_dir):
    d, st = folded_dir
    by_item = st.set_index("item")
    for name in ("P_21-22_at21", "M_21-22_at21:pitch", "M_21-22_at21:yaw", "V_12-13_at12:yaw"):
        assert by_item.loc[name, "duplicate_of"] == "" and not by_item.loc[name, "zero"]


def _fold_every_row(x_max, x_min, quantity, unit, prefer=None, zero_rtol=1e-9,
                    duplicate_rtol=1e-9):
    """The duplicate search without the probe rows: each item against every
    representative on every row (the reference :func:`fold_items` must equal)."""
    both = np.vstack([x_max, x_min])
    finite = np.isfinite(both)
    has = finite.any(axis=0)
    n_items = both.shape[1]
    scale = np.zeros(n_items)
    scale[has] = np.max(np.where(finite[:, has], np.abs(both[:, has]), 0.0), axis=0)
    zero, dup = np.zeros(n_items, bool), np.full(n_items, -1)
    keys = [f"{a}\x00{b}" for a, b in zip(quantity, unit)]
    for key in dict.fromkeys(keys):
        cols = np.flatnonzero([k == key for k in keys])
        cols = cols[has[cols]]
        if prefer is not None:
            cols = cols[np.argsort(~np.asarray(prefer)[cols], kind="stable")]
        if not cols.size:
            continue
        z = scale[cols] <= zero_rtol * scale[cols].max()
        zero[cols[z]] = True
        reps = []
        for j in cols[~z]:
            for r in reps:
                same = np.array_equal(finite[:, r], finite[:, j])
                with np.errstate(invalid="ignore"):
                    d = np.where(finite[:, j], np.abs(both[:, r] - both[:, j]), 0.0)
                if same and np.all(d <= duplicate_rtol * max(scale[r], scale[j])):
                    dup[j] = r
                    break
            else:
                reps.append(j)
    return zero, dup


@pytest.mark.parametrize("seed", range(6))
def test_probe_rows_find_the_duplicates_of_the_whole_comparison(seed):
    """Copies, round-off copies, near-copies that differ only after the probe rows (late
    cases, or the minima), missing cases that differ only late, zero items, preferred
    items: the same zero flags and representatives as comparing every row."""
    from mcloads.campaign.statistics.folding import PROBE_ROWS

    rng = np.random.default_rng(seed)
    # fewer cases than probe rows (the probe holds minima too), and more (late differences)
    n_cases, n_base = (5, 12, 40, 40, 60, 60)[seed], 12
    assert (n_cases > PROBE_ROWS) == (seed >= 2)
    base_max = rng.normal(1e4, 3e3, (n_cases, n_base))
    base_min = base_max - np.abs(rng.normal(2e3, 5e2, (n_cases, n_base)))
    cols_max, cols_min = [base_max], [base_min]
    for _ in range(30):
        k = int(rng.integers(n_base))
        a, b = base_max[:, k].copy(), base_min[:, k].copy()
        kind = rng.integers(5)
        if kind == 1:
            a *= 1 + 1e-13 * rng.standard_normal(n_cases)     # round-off copy
        elif kind == 2:                                       # differs after the probe rows
            a[-1] *= 1 + 1e-6
        elif kind == 3:
            b[int(rng.integers(n_cases))] *= 1 + 1e-6          # differs in a minimum only
        elif kind == 4:
            a[-1] = b[-1] = np.nan                           # a late case missing
        cols_max.append(a[:, None])
        cols_min.append(b[:, None])
    x_max, x_min = np.hstack(cols_max), np.hstack(cols_min)
    x_max[:, 3] = x_min[:, 3] = 1e-12 * rng.standard_normal(n_cases)   # a zero item
    n = x_max.shape[1]
    quantity = list(rng.choice(["moment", "shear"], n, p=[0.8, 0.2]))
    unit = ["lbf-in" if q == "moment" else "lbf" for q in quantity]
    prefer = rng.random(n) < 0.2
    for pre in (None, prefer):
        f = fold_items(x_max, x_min, quantity, unit, prefer=pre)
        zero, dup = _fold_every_row(x_max, x_min, quantity, unit, prefer=pre)
        np.testing.assert_array_equal(f.zero, zero)
        np.testing.assert_array_equal(f.duplicate_of, dup)
    assert (f.duplicate_of >= 0).sum() >= 5            # copies were found
