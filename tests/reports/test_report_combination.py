"""Flight winds: one design value per interface station, the T96 M_T beside it (issue 17)."""

from __future__ import annotations

import html as _html
import re
import shutil

import numpy as np
import pandas as pd
import pytest

from report_text import table_after

from mcloads.reports.build import build_report
from mcloads.reports.fmt import integer, num


@pytest.fixture(scope="module")
def fw_text(flight_winds_dir, tmp_path_factory):
    d = tmp_path_factory.mktemp("fwc") / "camp"
    shutil.copytree(flight_winds_dir, d, ignore=shutil.ignore_patterns("report.*"))
    page = build_report(d, pdf=False, figures=False)["html"].read_text(encoding="utf-8")
    return d, page


def test_design_value_is_the_statistical_one_with_m_t_beside_it(fw_text):
    d, page = fw_text
    rows = table_after(page, "combination-design")
    comb = pd.read_parquet(d / "combination.parquet").set_index("item")
    st = pd.read_parquet(d / "statistics.parquet").set_index("item")
    from mcloads.campaign.store import CampaignStore

    ext = CampaignStore(d).read_extrema()
    assert [r[0] for r in rows] == [f"{i}:res" for i in
                                    comb.sort_values("station").index]
    for r in rows:
        base = r[0].rsplit(":", 1)[0]
        s, c = st.loc[r[0]], comb.loc[base]
        assert r[3] == num(s["design_max"]) and r[4] == s["design_basis_max"]
        assert r[5] == num(s["max"]) and r[6] == integer(s["max_case"])
        assert r[7] == num(c["total_moment"])
        assert r[8] == num(100 * c["total_moment"] / s["design_max"])
        peaks = ext.loc[ext["item"] == r[0], "max"].to_numpy(float)
        assert r[9] == f"{integer(int(np.sum(peaks > c['total_moment'])))} of {len(peaks)}"
        # the design value bounds every case; the statement says which value is design
        assert s["design_max"] >= peaks.max()
    text = _html.unescape(re.sub(r"<[^>]+>", " ", page))
    assert "The design value is the statistical one" in text
    assert "shown beside it for comparison, not as a design value" in text
    # the summary points at the comparison
    first = text[text.index("1 Summary and interface design loads", text.index("Contents") + 40):]
    assert "Load combination (T96 App. A)" in first[:3000]


def test_cases_above_m_t_are_named(fw_text, tmp_path):
    """A combination whose M_T lies below every case: the warning names each station."""
    d, _ = fw_text
    e = tmp_path / "camp"
    shutil.copytree(d, e, ignore=shutil.ignore_patterns("report.*"))
    comb = pd.read_parquet(e / "combination.parquet")
    from mcloads.campaign.store import read_metadata, write_table

    meta = read_metadata(e / "combination.parquet")
    write_table(comb.assign(total_moment=1.0), e / "combination.parquet", meta)
    page = build_report(e, pdf=False, figures=False)["html"].read_text(encoding="utf-8")
    text = _html.unescape(re.sub(r"<[^>]+>", " ", page))
    n = len(pd.read_parquet(e / "manifest.parquet"))
    for item in comb["item"]:
        assert f"{item} ({n} of {n} cases" in text
    assert "it is not a design value for the sampled winds" in text
