"""The report and the CLI summary lead with the interfaces' design loads (issue 12).

A smoke campaign directory is given the issue-12 contract columns and files
synthetically (items.parquet ``interface``/``label``/``components``/``direction_deg``;
statistics.parquet ``design_basis_*``, ``design_flag_*``, ``zero``, ``duplicate_of``,
``interface``; resultant, PEQ, load-factor and ``:dirNNN`` rows; convergence 'design'
rows; envelopes.parquet; sensitivity ``kind``/``share``), then the report is checked
against statistics.parquet cell by cell.
"""

from __future__ import annotations

import html as _html
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mcloads.reports.build import build_report, sensitivity_share
from mcloads.reports.data import load_campaign
from mcloads.reports.fmt import integer, num

ITF = {"atlas_centaur": ("21-22", "21", "Atlas/Centaur Sta 412"),
       "centaur_surveyor": ("12-13", "12", "Centaur/Surveyor Sta 173")}
LABEL = {"P": "axial force", "V": "shear", "M": "moment"}
NEW_ITEM_COLS = ["interface", "label", "components", "direction_deg", "zero", "duplicate_of"]
NEW_STAT_COLS = ["design_basis_max", "design_basis_min", "design_flag_max", "design_flag_min",
                 "zero", "duplicate_of", "interface"]


def _write(df: pd.DataFrame, path: Path, like: Path | None = None):
    t = pa.Table.from_pandas(df, preserve_index=False)
    if like is not None and like.exists():
        meta = {k: v for k, v in (pq.read_schema(like).metadata or {}).items()
                if k != b"pandas"}
        t = t.replace_schema_metadata({**(t.schema.metadata or {}), **meta})
    pq.write_table(t, path)


def _derived(st_row: pd.Series, item: str, scale: float, **kw) -> pd.Series:
    r = st_row.copy()
    r["item"] = item
    for c in ("design_max", "max", "mean_max", "os_bound_max"):
        r[c] = abs(float(r[c])) * scale
    for c in ("design_min", "min", "mean_min", "os_bound_min"):
        r[c] = -abs(float(r[c])) * scale
    for k, v in kw.items():
        r[k] = v
    return r


def make_interface_campaign(d: Path) -> dict:
    """Add the issue-12 columns/files to campaign directory ``d``; returns what was set."""
    items = pd.read_parquet(d / "items.parquet")
    st = pd.read_parquet(d / "statistics.parquet")
    # the runner may already write some of these (then they are kept, and only what is
    # missing is added)
    for c in ("interface", "label", "components"):
        items[c] = items[c].fillna("").astype(str) if c in items.columns else ""
    items["direction_deg"] = pd.to_numeric(items["direction_deg"], errors="coerce") \
        if "direction_deg" in items.columns else np.nan
    zero0 = st["zero"].fillna(False).astype(bool) if "zero" in st.columns else False
    dup0 = st["duplicate_of"].fillna("").astype(str) if "duplicate_of" in st.columns else ""
    st = st.assign(zero=zero0, duplicate_of=dup0)
    st = st.drop(columns=[c for c in NEW_STAT_COLS if c in st.columns
                          and c not in ("zero", "duplicate_of")])
    have = set(items["item"])
    new_items, new_stats = [], []
    sti = st.set_index("item", drop=False)
    for name, (el, node, text) in ITF.items():
        base = f"_{el}_at{node}"
        own = [f"P{base}", f"V{base}:pitch", f"V{base}:yaw", f"M{base}:pitch", f"M{base}:yaw"]
        m = items["item"].isin(own)
        items.loc[m, "interface"] = name
        m &= items["label"] == ""
        items.loc[m, "label"] = [f"{text} {LABEL[i[0]]}" + (f" {i.split(':')[1]}"
                                                            if ":" in i else "")
                                 for i in items.loc[m, "item"]]
        ref = items[items["item"] == f"M{base}:pitch"].iloc[0]
        for q, qty, unit, s in (("V", "shear", "lbf", 1.1), ("M", "moment", "lbf-in", 1.2)):
            it = f"{q}{base}:res"
            if it in have:
                continue
            new_items.append({**ref.to_dict(), "item": it, "base": f"{q}{base}", "quantity": qty,
                              "plane": "resultant", "unit": unit, "interface": name,
                              "label": f"{text} resultant {qty}",
                              "components": f"{q}{base}:pitch;{q}{base}:yaw"})
            new_stats.append(_derived(sti.loc[f"{q}{base}:pitch"], it, s, unit=unit,
                                      quantity=qty))
        pref = items[items["item"] == f"P{base}"].iloc[0]
        for suf, s in ((":comp", 1.3), (":tens", 1.05)):
            it = f"PEQ{base}{suf}"
            if it in have:
                continue
            new_items.append({**pref.to_dict(), "item": it, "base": f"PEQ{base}",
                              "interface": name, "label": f"{text} PEQ {suf[1:]}"})
            new_stats.append(_derived(sti.loc[f"P{base}"], it, s))
        for it, s in ((f"N_{node}", 1e-4), (f"N_{node}:lat", 2e-5)):
            if it in have:
                continue
            new_items.append({**pref.to_dict(), "item": it, "base": f"N_{node}",
                              "quantity": "load_factor", "unit": "g", "plane": "axial"
                              if ":" not in it else "resultant", "interface": name,
                              "label": f"{text} load factor"})
            new_stats.append(_derived(sti.loc[f"P{base}"], it, s, unit="g",
                                      quantity="load_factor"))
        if name == "atlas_centaur":     # directional items: in no per-item table
            for a in (0, 45, 90):
                it = f"M{base}:dir{a:03d}"
                if it in have:
                    continue
                new_items.append({**ref.to_dict(), "item": it, "direction_deg": float(a),
                                  "interface": name, "label": f"{text} M at {a} deg"})
                new_stats.append(_derived(sti.loc[f"M{base}:pitch"], it, 50.0))
    items = pd.concat([items, pd.DataFrame(new_items)], ignore_index=True)
    st = pd.concat([st, pd.DataFrame(new_stats)], ignore_index=True)
    st = st.merge(items[["item", "interface"]].drop_duplicates("item"), on="item", how="left")
    st["zero"] = st["zero"].fillna(False).astype(bool)
    st["duplicate_of"] = st["duplicate_of"].fillna("").astype(str)
    st["interface"] = st["interface"].fillna("")
    basis = np.where(st.index % 3 == 0, "order-statistic",
                     np.where(st.index % 3 == 1, "fitted", "small-n"))
    st["design_basis_max"] = basis
    st["design_basis_min"] = np.where(st.index % 2 == 0, "observed-extreme", "fitted")
    st["design_flag_max"], st["design_flag_min"] = "", ""
    flagged = "M_21-22_at21:res"
    st.loc[st["item"] == flagged, "design_flag_max"] = "beyond-10x"
    # the largest internal moment is made "numerically zero", the largest internal shear a
    # duplicate: both would govern otherwise
    internal = st[(st["interface"] == "") & ~st["item"].str.endswith((":ps", ":dyn"))
                  & ~st["item"].str.contains(":dir") & ~st["zero"]
                  & (st["duplicate_of"] == "")]
    mag = np.fmax(internal["design_max"].abs(), internal["design_min"].abs())
    zero = internal.loc[mag[internal["quantity"] == "moment"].idxmax(), "item"]
    dup = internal.loc[mag[internal["quantity"] == "shear"].idxmax(), "item"]
    st["zero"] = st["zero"] | (st["item"] == zero)
    st["duplicate_of"] = np.where(st["item"] == dup, "V_21-22_at21:pitch", st["duplicate_of"])
    items = items.drop(columns=[c for c in ("zero", "duplicate_of") if c in items.columns])
    _write(items, d / "items.parquet", d / "items.parquet")
    _write(st, d / "statistics.parquet", d / "statistics.parquet")
    # convergence: 'design' rows of the headline items
    conv = pd.read_parquet(d / "convergence.parquet")
    conv = conv[conv["statistic"] != "design"]
    rows = []
    for it in ("P_21-22_at21", "V_21-22_at21:res", "M_21-22_at21:res", "P_12-13_at12"):
        r = st[st["item"] == it].iloc[0]
        for side in ("max", "min"):
            for n in (4, 8, 12, 16):
                v = float(r[f"design_{side}"]) * (1 + 4.0 / n)
                rows.append({"item": it, "side": side, "unit": r["unit"], "n": n,
                             "statistic": "design", "value": v, "lo": 0.9 * v, "hi": 1.1 * v,
                             "basis": "fitted", "family": "normal"})
    _write(pd.concat([conv, pd.DataFrame(rows)], ignore_index=True),
           d / "convergence.parquet")
    # envelopes: a 5-deg polygon of M_21-22_at21 (design = 1.3 x observed)
    a = np.arange(0, 360, 5.0)
    rad = np.radians(a)
    obs = 1e5 * (1.5 + np.cos(rad) ** 2)
    des = 1.3 * obs
    _write(pd.DataFrame({
        "base": "M_21-22_at21", "interface": "atlas_centaur", "quantity": "moment",
        "unit": "lbf-in", "direction_deg": a, "n": 16, "observed": obs,
        "observed_case": (np.arange(len(a)) % 16).astype(np.int64),
        "observed_time": 1.0 + a / 1000.0, "design": des, "design_basis": "fitted",
        "point_x": des * np.cos(rad), "point_y": des * np.sin(rad),
        "observed_point_x": obs * np.cos(rad), "observed_point_y": obs * np.sin(rad),
        "warnings": ""}), d / "envelopes.parquet")
    # sensitivity: kind and share
    sens = pd.read_parquet(d / "sensitivity.parquet")
    if "share" not in sens.columns:
        sens["kind"] = "numeric"
        sens["share"] = sens["spearman"].astype(float) ** 2
    _write(sens, d / "sensitivity.parquet")
    return {"zero": zero, "duplicate": dup, "flagged": flagged, "envelope_obs": obs,
            "envelope_design": des}


def strip_interface_columns(d: Path):
    """An 'old' directory: none of the issue-12 columns or files."""
    items = pd.read_parquet(d / "items.parquet")
    _write(items.drop(columns=[c for c in NEW_ITEM_COLS if c in items.columns]),
           d / "items.parquet", d / "items.parquet")
    st = pd.read_parquet(d / "statistics.parquet")
    _write(st.drop(columns=[c for c in NEW_STAT_COLS if c in st.columns]),
           d / "statistics.parquet", d / "statistics.parquet")
    conv = pd.read_parquet(d / "convergence.parquet")
    _write(conv[conv["statistic"] != "design"].drop(
        columns=[c for c in ("basis", "family") if c in conv.columns]),
        d / "convergence.parquet")
    (d / "envelopes.parquet").unlink(missing_ok=True)


@pytest.fixture(scope="module")
def itf_dir(copy_campaign):
    d = copy_campaign("itf")
    info = make_interface_campaign(d)
    return d, info


@pytest.fixture(scope="module")
def itf_report(itf_dir):
    d, info = itf_dir
    # text-only: these tests read tables, captions and section order (the figures of the
    # same report are rendered and checked in test_report.py)
    paths = build_report(d, figures=False)
    return d, info, paths["html"].read_text(encoding="utf-8"), paths


def _tables(html: str) -> list[tuple[int, str, list[list[str]]]]:
    """``(position, caption, rows of cell text)`` of every table."""
    out = []
    for m in re.finditer(r"<table id=\"table-\d+\"><caption>(.*?)</caption>(.*?)</table>",
                         html, re.S):
        rows = [[_html.unescape(re.sub(r"<[^>]+>", "", c)) for c in
                 re.findall(r"<td[^>]*>(.*?)</td>", tr, re.S)]
                for tr in re.findall(r"<tr[^>]*>(.*?)</tr>", m.group(2), re.S)]
        out.append((m.start(), _html.unescape(m.group(1)), [r for r in rows if r]))
    return out


def _section_pos(html: str, sid: str) -> int:
    return html.index(f'id="{sid}"', html.index("</nav>"))


def test_report_opens_with_the_interface_table_equal_to_statistics(itf_report):
    d, info, html, _ = itf_report
    tables = _tables(html)
    after = [t for t in tables if t[0] > _section_pos(html, "interfaces")]
    first = after[0]
    assert first is tables[0]                      # the report's first table
    assert first[1].startswith("Table ") \
        and "Design loads at interface Atlas/Centaur Sta 412 (atlas_centaur)" in first[1]
    sections = re.findall(r'<section id="([^"]+)"', html[html.index("</nav>"):])
    assert sections[0] == "interfaces"             # the report opens with the summary
    assert _section_pos(html, "interfaces") < _section_pos(html, "model") \
        < _section_pos(html, "provenance")
    st = pd.read_parquet(d / "statistics.parquet").set_index("item")
    rows = first[2]
    items_shown = [re.search(r"\(([^()]+)\)$", r[1]).group(1) if r[1].endswith(")")
                   else r[1] for r in rows]
    # the row order: P (compression, tension), resultant V, resultant M, PEQ comp, tens
    assert items_shown[:6] == ["P_21-22_at21", "P_21-22_at21", "V_21-22_at21:res",
                               "M_21-22_at21:res", "PEQ_21-22_at21:comp",
                               "PEQ_21-22_at21:tens"]
    def tension_side(item):  # at Sta 412 P and PEQ tension stay below 0: least compression
        return "least compression" if st.loc[item, "design_max"] <= 0 else "tension"
    assert [r[2] for r in rows[:2]] == ["compression", tension_side("P_21-22_at21")]
    assert rows[4][2] == "compression" and rows[5][2] == tension_side("PEQ_21-22_at21:tens")
    assert st.loc["P_21-22_at21", "design_max"] <= 0 and rows[1][2] == "least compression"
    assert "M_21-22_at21:dir000" not in items_shown          # directional: envelopes only
    assert {"N_21", "N_21:lat", "V_21-22_at21:pitch", "M_21-22_at21:yaw"} <= set(items_shown)
    sides = {"compression": "min", "tension": "max", "max": "max", "min": "min",
             "least compression": "max", "least tension": "min"}
    for r, it in zip(rows, items_shown):
        s = st.loc[it]
        side = sides[r[2]]
        assert r[3].replace("FLAGGED ", "") == num(s[f"design_{side}"]), (it, side)
        assert r[5] == s[f"design_basis_{side}"]
        assert r[8] == num(s[side]) and r[9] == integer(s[f"{side}_case"])
        assert r[10] == num(s[f"t_{side}"]) and r[11] == integer(s["n"])
        assert r[4] == s["unit"]
    assert [r[4] for r in rows if r[0].startswith(("Axial load factor", "Lateral load"))] \
        == ["g"] * 3                                           # load factors in g
    # the second interface follows as its own table
    assert "Design loads at interface Centaur/Surveyor Sta 173 (centaur_surveyor)" in after[1][1]
    lab = pd.read_parquet(d / "items.parquet").set_index("item").loc["P_21-22_at21", "label"]
    assert lab.startswith("Atlas/Centaur Sta 412 axial force")
    assert first[2][0][1] == f"{lab.split(' (')[0][len('Atlas/Centaur Sta 412 '):]} " \
        "(P_21-22_at21)"                       # the block's prefix and details dropped
    assert _html.escape(lab.split("Atlas/Centaur Sta 412 ", 1)[1]) in html  # definitions


def test_beyond_10x_is_flagged_never_plain(itf_report):
    d, info, html, _ = itf_report
    flagged_rows = re.findall(r'<tr class="flag">(.*?)</tr>', html, re.S)
    hit = [r for r in flagged_rows if info["flagged"] in r]
    assert hit and all("FLAGGED" in r and "BEYOND 10x" in r for r in hit)
    st = pd.read_parquet(d / "statistics.parquet").set_index("item")
    plain = num(st.loc[info["flagged"], "design_max"])
    for _, cap, rows in _tables(html):
        for r in rows:
            if any(info["flagged"] in c for c in r):
                assert plain not in r or f"FLAGGED {plain}" in r, (cap, r)
    assert "Flagged design values" in html


def test_zero_and_duplicate_items_in_no_governing_or_item_table(itf_report):
    d, info, html, _ = itf_report
    for _, cap, rows in _tables(html):
        if cap.startswith(("Table ",)) and ("Governing items" in cap or "Design loads at"
                                            in cap or "statistics of the per-case" in cap
                                            or "extremes over all cases" in cap):
            cells = {c for r in rows for c in r}
            assert info["zero"] not in cells and info["duplicate"] not in cells, cap
            assert not any(":dir0" in c for c in cells), cap
    # listed once, compactly, with counts
    st = pd.read_parquet(d / "statistics.parquet")
    assert f"{integer(st['zero'].sum())} numerically zero items" in html
    assert f"{integer((st['duplicate_of'] != '').sum())} exact duplicates folded" in html


def test_governing_table_leads_with_interface_items(itf_report):
    d, info, html, _ = itf_report
    gov = [t for t in _tables(html) if "Governing items: design bound" in t[1]][0][2]
    kinds = [r[0] for r in gov]
    n_itf = sum(k != "internal" for k in kinds)
    assert n_itf >= 10 and all(k != "internal" for k in kinds[:n_itf])
    assert "internal" in kinds[n_itf:]


def test_envelope_and_convergence_and_sensitivity(itf_report):
    d, info, html, _ = itf_report
    assert "Time-consistent design envelopes" in html
    env = [t for t in _tables(html) if "design points at 45 deg steps" in t[1]][0][2]
    assert [r[0] for r in env] == ["0", "45", "90", "135", "180", "225", "270", "315"]
    k = [0, 9, 18, 27, 36, 45, 54, 63]                 # 5-deg rows of 0, 45, ...
    assert [r[1] for r in env] == [num(info["envelope_design"][i]) for i in k]
    assert [r[3] for r in env] == [num(info["envelope_obs"][i]) for i in k]
    assert "Convergence of the interface design values" in html
    assert "normal-theory view of per-case peaks (not time-consistent)" in html
    sens = [t for t in _tables(html) if "Top three inputs per governing item" in t[1]][0][2]
    assert sens[0][0] == "atlas_centaur"
    ref = pd.read_parquet(d / "sensitivity.parquet")
    r = ref[(ref["item"] == sens[0][1]) & (ref["side"] == sens[0][2])
            & (ref["input"] == sens[0][3])].iloc[0]
    assert sens[0][5] == num(100 * r["share"]) and sens[0][4] == r["kind"]
    shares = [float(x[5].replace(",", "")) for x in sens[:3] if x[5] != "—"]
    assert shares == sorted(shares, reverse=True)


def test_sensitivity_share_rule():
    s = pd.DataFrame({"spearman": [0.5, np.nan, -0.3], "eta2": [np.nan, 0.4, np.nan],
                      "share": [np.nan, np.nan, 0.2]})
    assert np.allclose(sensitivity_share(s), [0.25, 0.4, 0.2])
    assert np.allclose(sensitivity_share(s[["spearman"]].iloc[[0, 2]]), [0.25, 0.09])


def test_design_convergence_figure_none_without_rows():
    from mcloads.reports import figures as F

    assert F.design_convergence([]) is None
    c = pd.DataFrame({"n": [4, 8], "value": [1.0, 2.0], "lo": [0.5, 1.5], "hi": [1.5, 2.5]})
    fig = F.design_convergence([("P", "lbf", c), ("V", "lbf", c.iloc[:0])])
    assert fig is not None and sum(ax.get_visible() for ax in fig.axes) == 1


def test_design_convergence_draws_each_basis_apart():
    """A change of the design rule's basis (small-n below 100 cases, fitted at 300, the
    prefixes between not computed) is drawn as separate lines, never one line sloping from
    90 to 300 cases; a one-prefix band is a bar; the legend names every basis drawn."""
    from matplotlib.collections import LineCollection

    from mcloads.reports import figures as F

    c = pd.DataFrame({"n": [30, 60, 90, 300], "value": [-63.4, -62.7, -62.8, -66.2],
                      "lo": [-64.1, -63.4, -63.4, -68.6], "hi": [-62.0, -61.5, -62.1, -64.2],
                      "basis": ["small-n", "small-n", "small-n", "fitted"]})
    d = c.assign(basis=["small-n"] * 3 + ["order-statistic"])
    fig = F.design_convergence([("P min", "klbf", c), ("P max", "klbf", d)])
    ax = fig.axes[0]
    lines = [ln for ln in ax.get_lines()]
    assert [list(ln.get_xdata()) for ln in lines] == [[30, 60, 90], [300]]
    assert [ln.get_color() for ln in lines] == [F.CONVERGENCE_BASIS["small-n"],
                                                F.CONVERGENCE_BASIS["fitted"]]
    bars = [col for col in ax.collections if isinstance(col, LineCollection)]
    assert len(bars) == 1 and np.allclose(bars[0].get_segments()[0], [[300, -68.6],
                                                                      [300, -64.2]])
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert labels == ["design value (small-n)", "design value (fitted)",
                      "design value (order-statistic)"]
    old = c.drop(columns="basis")           # a directory written before the basis column
    fig = F.design_convergence([("P min", "klbf", old)])
    assert [list(ln.get_xdata()) for ln in fig.axes[0].get_lines()] == [[30, 60, 90, 300]]


def test_design_convergence_colours_every_basis_apart():
    """Every basis with a design value has its own colour (a resultant's ``component``
    points at 200 cases of the 2,000-case default were drawn in the fitted colour)."""
    from mcloads.campaign.statistics.design import BASES
    from mcloads.reports import figures as F

    bases = [b for b in BASES if b != "none"]    # "none": no value, nothing drawn
    assert set(bases) <= set(F.CONVERGENCE_BASIS)
    assert len({F.CONVERGENCE_BASIS[b] for b in bases}) == len(bases)
    c = pd.DataFrame({"n": [50, 200, 400, 1800, 2000], "value": [5.0, 5.5, 5.2, 4.9, 4.9],
                      "lo": np.nan, "hi": np.nan,
                      "basis": ["small-n", "component", "fitted", "observed-extreme",
                                "order-statistic"]})
    fig = F.design_convergence([("M res max", "lbf-in", c)])
    colours = [ln.get_color() for ln in fig.axes[0].get_lines()]
    assert colours == [F.CONVERGENCE_BASIS[b] for b in c["basis"]]


def test_old_directory_without_new_columns_builds(copy_campaign):
    d = copy_campaign("itf-old")
    strip_interface_columns(d)
    paths = build_report(d, pdf=False, figures=False)
    html = paths["html"].read_text(encoding="utf-8")
    assert "No interface items recorded" in html
    assert "Governing items: design bound" in html
    assert "Time-consistent design envelopes" not in html


def test_summary_lines_print_interface_design_loads_first(itf_dir):
    from mcloads.campaign.statistics.campaign_stats import summary_lines

    d, info = itf_dir
    st = pd.read_parquet(d / "statistics.parquet")
    lines = summary_lines({"statistics": st})
    assert lines[1] == "  interface atlas_centaur (Sta 412) design loads:"  # aft interface first
    k = 1
    first_gov = next(i for i, ln in enumerate(lines) if ln.startswith("  governing"))
    assert all("governing" not in ln for ln in lines[:first_gov])
    assert lines[first_gov].startswith("  governing internal ")
    assert lines[k + 1].startswith("    P_21-22_at21: ") and "(min, " in lines[k + 1]
    assert lines[k + 2].startswith("    P_21-22_at21: ") and "(max, " in lines[k + 2]
    assert lines[k + 3].startswith("    V_21-22_at21:res: ")
    flagged = [ln for ln in lines if ln.startswith(f"    {info['flagged']}: ")]
    assert flagged and all("FLAGGED" in ln and "beyond-10x" in ln for ln in flagged)
    body = "\n".join(lines)
    assert f"    {info['zero']}:" not in body and f"    {info['duplicate']}:" not in body
    assert ":dir000" not in body
    r = st.set_index("item").loc["P_21-22_at21"]
    assert f"{r['design_min']:.4g} lbf" in lines[k + 1]
    assert f"case {r['min_case']}" in lines[k + 1]


def test_governing_cases_include_interface_cases(itf_dir):
    from mcloads.campaign.rerun import governing_cases
    from mcloads.reports.build import _governing

    d, info = itf_dir
    cases = governing_cases(d)
    st = pd.read_parquet(d / "statistics.parquet").set_index("item")
    for it, sides in (("P_21-22_at21", ("min", "max")), ("M_21-22_at21:res", ("max",)),
                      ("PEQ_12-13_at12:comp", ("min",))):
        for side in sides:
            assert int(st.loc[it, f"{side}_case"]) in cases, (it, side)
    z = st.loc[info["zero"]]
    # the report's governing rows (and so its History column) are covered by the cases
    data = load_campaign(d)
    gov = _governing(data.item_summary(), 3)
    for _, r in gov.iterrows():
        assert int(r[f"{r['side']}_case"]) in cases, r["item"]
    assert info["zero"] not in set(gov["item"]) and info["duplicate"] not in set(gov["item"])
    assert np.isfinite(z["design_max"])           # it had a value: excluded by the flag only


def test_pdf_builds_with_interface_section(itf_report):
    d, info, html, paths = itf_report
    assert paths["pdf"].read_bytes()[:5] == b"%PDF-"
    assert _section_pos(html, "interfaces") < _section_pos(html, "model")


def test_axial_side_names_say_when_a_load_never_reaches_its_sign():
    """A tension side at or below zero (a member in compression in every case and by its
    design bound) is its least compression, not a tension load; likewise a compression
    side at or above zero. The design value decides, else the observed extreme; other
    kinds keep max/min."""
    from mcloads.reports.interfaces import side_text

    row = {"design_max": -19_260.0, "max": -19_255.8, "design_min": -68_920.0, "min": -68_923.0}
    assert side_text("P", "max", row) == "least compression"
    assert side_text("P", "min", row) == "compression"
    assert side_text("PEQ_tens", "max", {"design_max": -17_060.0}) == "least compression"
    assert side_text("P", "max", {"design_max": 12.5, "max": -3.0}) == "tension"  # bound > 0
    assert side_text("P", "max", {"design_max": None, "max": 0.0}) == "least compression"
    assert side_text("P", "min", {"design_min": 349.9}) == "least tension"
    assert side_text("P", "max") == "tension" and side_text("P", "min") == "compression"
    assert side_text("M", "max", {"design_max": -1.0}) == "max"
    assert side_text("N", "min", {"design_min": 0.53}) == "min"
