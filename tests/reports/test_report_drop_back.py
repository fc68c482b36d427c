"""The report's drop-back section: cases that fall back onto the launcher, and the
interface loads over all cases, without and with recontact (default campaign, 64 cases)."""

import numpy as np
import pandas as pd

from mcloads.reports.build import build_report

from report_text import page_text


def test_drop_back_counts_and_conditioned_extremes(default_campaign_dir, fresh_copy):
    d = fresh_copy(default_campaign_dir)
    paths = build_report(d, pdf=False, figures=False)
    text = page_text(paths["html"])
    ev = pd.concat([pd.read_parquet(p) for p in sorted((d / "events").glob("part-*.parquet"))])
    rc = ev[ev["event"] == "recontacts"].set_index("case_id")["time"]
    back = set(rc.index[rc > 0])
    if not back:
        assert "No case of the 64 falls back onto the launcher" in text
        return
    assert f"{len(back)} of 64 cases ({100 * len(back) / 64:.1f} %) fall back" in text
    # the axial force at Sta 412: the three columns from the extrema, independently
    item = "P_21-22_at21"
    st = pd.read_parquet(d / "statistics.parquet").set_index("item")
    ext = pd.concat([pd.read_parquet(p) for p in sorted((d / "extrema").glob("part-*.parquet"))])
    e = ext[ext["item"] == item]
    side = "max" if abs(st.loc[item, "max"]) >= abs(st.loc[item, "min"]) else "min"
    pick = np.max if side == "max" else np.min
    is_back = e["case_id"].isin(back).to_numpy()
    want = [pick(e[side]), pick(e[side][~is_back]), pick(e[side][is_back])]
    sec = text[text.index("Drop-back: cases that fall back onto the launcher"):]
    row = sec[sec.index(item + " Atlas/Centaur Sta 412 axial force"):][:400]
    from mcloads.reports.fmt import num
    for v in want:
        assert num(v) in row, (num(v), row)
    assert pick(want[1:]) == want[0]  # all cases = the more extreme group


def test_drop_back_design_values_per_subset(default_campaign_dir, fresh_copy):
    """With dropback.parquet the table adds the design value of each subset with its case
    count, as stored."""
    d = fresh_copy(default_campaign_dir, "design")
    drop = pd.read_parquet(d / "dropback.parquet")
    text = page_text(build_report(d, pdf=False, figures=False)["html"])
    sec = text[text.index("Drop-back: cases that fall back onto the launcher"):]
    if "No case of the 64" in sec[:200]:
        return
    n = drop.groupby("subset")["n"].first()
    assert f"Design, no recontact (n = {int(n['no_recontact'])})" in sec
    assert f"Design, recontact (n = {int(n['recontact'])})" in sec
    from mcloads.reports.fmt import num
    row = sec[sec.index("M_21-22_at21:res Atlas/Centaur Sta 412 resultant moment"):][:500]
    for subset in ("all", "no_recontact", "recontact"):
        r = drop[(drop["item"] == "M_21-22_at21:res") & (drop["side"] == "max")
                 & (drop["subset"] == subset)].iloc[0]
        assert num(r["design"]) in row, (subset, row)


def test_tail_share_counts_the_most_extreme_cases_ties_to_the_lower_case_id():
    from mcloads.reports.build import tail_share

    v = np.array([1.0, 5.0, np.nan, 5.0, 3.0, -2.0])
    back = np.array([0, 0, 1, 1, 1, 1], bool)
    # max side: 5.0 (case 1, first of the tie), 5.0 (case 3), 3.0 (case 4)
    assert tail_share(v, back, "max", 3) == 2 / 3
    assert tail_share(v, back, "max", 1) == 0.0  # the tie goes to case 1 (no drop-back)
    assert tail_share(v, back, "min", 2) == 0.5  # -2.0 (case 5), 1.0 (case 0); NaN never
    assert tail_share(v, back, "max", 99) == 3 / 5  # at most the finite values
    assert np.isnan(tail_share(np.full(3, np.nan), back[:3], "max", 2))


def test_order_statistic_cases_is_the_campaigns_rule():
    from mcloads.campaign.statistics.tolerance import min_cases_for_max
    from mcloads.reports.build import order_statistic_cases

    for p, c in ((0.99865, 0.9), (0.99, 0.95), (0.999, 0.5), (0.9, 0.9), (0.97725, 0.5)):
        assert order_statistic_cases(p, c) == min_cases_for_max(p, c), (p, c)
    assert order_statistic_cases(0.99865, 0.9) == 1705


def test_drop_back_tail_share_and_the_model_based_caveat(default_campaign_dir, fresh_copy):
    """The share of each side's most extreme cases that fall back (3 of 64 cases here), from
    the extrema independently, and at 64 < 1,705 cases the caveat on model-based values."""
    d = fresh_copy(default_campaign_dir, "tail")
    text = page_text(build_report(d, pdf=False, figures=False)["html"])
    sec = text[text.index("Drop-back: cases that fall back onto the launcher"):]
    if "No case of the 64" in sec[:200]:
        return
    ev = pd.concat([pd.read_parquet(p) for p in sorted((d / "events").glob("part-*.parquet"))])
    rc = ev[ev["event"] == "recontacts"].set_index("case_id")["time"]
    back = set(rc.index[rc > 0])
    ext = pd.concat([pd.read_parquet(p) for p in sorted((d / "extrema").glob("part-*.parquet"))])
    e = ext[ext["item"] == "P_21-22_at21"].sort_values("case_id")
    top = e.sort_values(["min", "case_id"], kind="stable").head(3)  # the min side: compression
    share = np.mean(top["case_id"].isin(back))
    assert "Drop-back in tail" in sec and "the share of the side's 3 most extreme cases" in sec
    row = sec[sec.index("P_21-22_at21 Atlas/Centaur Sta 412 axial force"):][:400]
    assert f" {100 * share:.0f} % " in row, (share, row)
    assert "64 cases is below the 1,705 of the distribution-free P0.99865/0.9 bound" in sec
    title = "Drop-back: cases that fall back onto the launcher"
    head = text[:text.index(title, text.index(title) + 1)]  # before the section (not the TOC)
    assert ("64 cases is below the 1,705 of the distribution-free bound: the design values "
            "are model-based (Basis column); where drop-back cases make a load's tail they "
            "cover less than stated (Section 'Drop-back').") in head  # Section 1's lines
    # the observed-extreme rows and their confidence as P bounds: 1 - 0.99865^64 = 8 %
    from mcloads.reports import interfaces as I
    st = I.distinct(pd.read_parquet(d / "statistics.parquet"))
    n_obs = int(sum((st[f"design_basis_{s}"] == "observed-extreme").sum() for s in ("max", "min")))
    assert n_obs > 0
    assert (f"{n_obs:,} design value(s) of distinct items are the observed extreme" in head
            and "the largest of 64 cases has a confidence of only 1 - P^N = 8 %." in head), n_obs
    assert "For sign-off, run at least 1,705 cases." in sec


def test_drop_back_rows_take_the_interface_tables_sides(default_campaign_dir, fresh_copy):
    """A load with one side in the interface table keeps it here: PEQ tension its max
    (tension) side, PEQ compression its min, the resultants their max; before, the
    tension-side PEQ showed its min (compression) side, the larger in magnitude, a value
    no design check uses. Signed loads (P) keep their governing side."""
    d = fresh_copy(default_campaign_dir)
    text = page_text(build_report(d, pdf=False, figures=False)["html"])
    sec = text[text.index("Drop-back: cases that fall back onto the launcher"):]
    if "No case of the 64 falls back" in sec:
        return
    st = pd.read_parquet(d / "statistics.parquet").set_index("item")
    for item, side in (("PEQ_21-22_at21:tens", "max"), ("PEQ_21-22_at21:comp", "min"),
                       ("M_21-22_at21:res", "max"), ("PEQ_12-13_at12:tens", "max")):
        row = sec[sec.index(item + " "):][:300]
        from mcloads.reports.fmt import num
        assert f"] {side} {num(st.loc[item, side])} " in row, (item, row)
    gov = "max" if abs(st.loc["P_21-22_at21", "max"]) >= abs(st.loc["P_21-22_at21", "min"]) \
        else "min"
    assert f"] {gov} " in sec[sec.index("P_21-22_at21 "):][:300]
