"""The report's campaign line on the distribution-free bound: which order statistic of the
N per-case extremes it is and the confidence it reaches (statistics.parquet metadata
``order_statistic``), and the order-statistic N of the campaign's own P and C."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mcloads.reports.build import _campaign_lines, _design_text, _order_statistic_text
from mcloads.reports.data import load_campaign


def test_order_statistic_sentence():
    assert _order_statistic_text(None) == ""
    assert _order_statistic_text({"rank": 0, "of": 300, "confidence": None}) == ""
    t = _order_statistic_text({"rank": 2000, "of": 2000, "confidence": 1 - 0.99865 ** 2000})
    assert "the most extreme of the 2,000 per-case extremes, X_(2,000) (confidence 93.3 %)" in t
    t = _order_statistic_text({"rank": 2999, "of": 3000, "confidence": 0.92})
    assert "the 2nd most extreme of the 3,000" in t and "X_(2,999)" in t
    assert "the 11th most extreme" in _order_statistic_text({"rank": 90, "of": 100})
    assert "the 21st most extreme" in _order_statistic_text({"rank": 80, "of": 100})
    assert "(1,705 cases at P99.865/90)" in _design_text("auto")
    assert "(7 cases at P70/90)" in _design_text("auto", "0.7", "0.9")


@pytest.fixture(scope="module")
def p70_dir(copy_campaign):
    """The smoke campaign (16 cases) with its statistics at P = 0.7 / C = 0.9, where the
    order-statistic N is 7 and 16 cases give the bound X_(14)."""
    from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics

    d = copy_campaign("p70")
    compute_campaign_statistics(str(d), p=0.7)
    return d


def test_statistics_record_the_rank_and_the_line_says_it(p70_dir):
    data = load_campaign(p70_dir)
    m = 14   # the smallest m with P(X_(m) >= x_0.7) = binom.cdf(m - 1, 16, 0.7) >= 0.9
    assert stats.binom.cdf(m - 1, 16, 0.7) >= 0.9 > stats.binom.cdf(m - 2, 16, 0.7)
    os_meta = data.statistics_meta["order_statistic"]
    assert os_meta["rank"] == m and os_meta["of"] == 16
    assert os_meta["confidence"] == pytest.approx(stats.binom.cdf(m - 1, 16, 0.7), rel=1e-12)
    line = _campaign_lines(data, data.item_summary())[1]
    assert "(7 cases at P70/90)" in line
    assert "the 3rd most extreme of the 16 per-case extremes, X_(14) (confidence 90.1 %)" in line
    assert "the row gives the observed extreme (basis observed-extreme)" in line
    # what the sentence claims: X_(14), the 3rd largest per-case maximum, is floored at the
    # largest, so an order-statistic or observed-extreme row is one case's load
    st = pd.read_parquet(p70_dir / "statistics.parquet").set_index("item")
    ext = pd.concat([pd.read_parquet(p) for p in sorted((p70_dir / "extrema").glob("*.parquet"))])
    own = st["duplicate_of"].fillna("") == ""     # a duplicate takes its twin's bounds
    rows = st[own & st["design_basis_max"].isin(["order-statistic", "observed-extreme"])].index
    assert len(rows) > 1000
    for item in rows[::25]:
        x = np.sort(ext.loc[ext["item"] == item, "max"].to_numpy(float))
        assert st.loc[item, "design_max"] == x[-1] >= x[-3], item
        assert st.loc[item, "os_bound_max"] == x[-3], item        # the bound itself: X_(14)
