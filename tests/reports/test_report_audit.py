"""Audit fixes of the load report: literal user text, atomic PDF, design-bound methods,
item-warning summary, no PDF truncation, history columns, magnitudes, provenance,
unvalidated inputs, ellipse design points, number formats."""

from __future__ import annotations

import json
import re

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mcloads.reports.build import (PLOTTED_PER_Q, _governing, build_document, build_report,
                                   fmt_warning, method_text)
from mcloads.reports.data import load_campaign

MATH_ENGINE = "b$\\foo{$"
MATH_NAME = "cost $\\foo{ 5$ run"


@pytest.fixture(scope="module")
def audit_built(smoke_report):
    return smoke_report


@pytest.fixture(scope="module")
def audit_html(audit_built):
    return audit_built[1]["html"].read_text(encoding="utf-8")


def _text(html: str) -> str:
    import html as h
    return h.unescape(re.sub(r"<[^>]+>", " ", re.sub(r'src="data:[^"]*"', "", html)))


def _rename_engine(d, old: str, new: str):
    """Rename an engine in the manifest columns and its schema metadata."""
    t = pq.read_table(d / "manifest.parquet")
    names = [c.replace(f"engines.{old}.", f"engines.{new}.") for c in t.column_names]
    esc = json.dumps(new)[1:-1].encode()
    meta = {k: v.replace(f"engines.{old}.".encode(), b"engines." + esc + b".")
            for k, v in (t.schema.metadata or {}).items() if k != b"pandas"}
    t = t.rename_columns(names).replace_schema_metadata(meta)
    pq.write_table(t, d / "manifest.parquet")
    return names


# -- 1. mathtext and atomic PDF ---------------------------------------------------------------
def test_dollar_text_is_literal(copy_campaign):
    d = copy_campaign("math")
    toml = (d / "campaign.toml").read_text()
    toml = re.sub(r'(?m)^name = ".*"$', 'name = "cost $\\\\\\\\foo{ 5$ run"', toml, count=1)
    (d / "campaign.toml").write_text(toml)
    assert load_campaign(d).name == MATH_NAME
    names = _rename_engine(d, "booster_1", MATH_ENGINE)
    assert any(MATH_ENGINE in c for c in names)
    paths = build_report(d)                       # raised ValueError (mathtext) before
    assert paths["pdf"].read_bytes()[:5] == b"%PDF-"
    assert paths["pdf"].read_bytes().rstrip().endswith(b"%%EOF")
    html = paths["html"].read_text(encoding="utf-8")
    assert MATH_ENGINE in _text(html) and MATH_NAME in _text(html)


def test_failed_pdf_leaves_no_partial_file(tmp_path):
    from mcloads.reports.document import Document, Para
    from mcloads.reports.pdf import render_pdf

    doc = Document("t", "s")
    sec = doc.section("a", "A")
    sec.blocks.append(Para("page one"))
    doc.figure(doc.section("b", "B"), "bad", None, np.zeros((4, 4, 7), np.uint8))
    out = tmp_path / "report.pdf"
    with pytest.raises(Exception):
        render_pdf(doc, out)
    assert not out.exists()                       # before: a partial PDF was left
    assert not list(tmp_path.iterdir())           # and no temporary file
    out.write_bytes(b"%PDF-previous")
    with pytest.raises(Exception):
        render_pdf(doc, out)
    assert out.read_bytes() == b"%PDF-previous"   # the previous report is kept


# -- 2. design-bound method -------------------------------------------------------------------
def test_design_method_shown(copy_campaign, rewrite_statistics):
    d = copy_campaign("method")
    data = load_campaign(d)
    gov = _governing(data.item_summary(), PLOTTED_PER_Q)
    t = pq.read_table(d / "statistics.parquet")
    df = t.to_pandas()
    top = gov.iloc[0]
    other = gov.iloc[1]
    df.loc[df["item"] == top["item"], f"design_method_{top['side']}"] = "gev-pivot"
    df.loc[df["item"] == other["item"], f"design_method_{other['side']}"] = "brand-new-x"
    rewrite_statistics(d, df, t)
    html = _text(build_report(d, pdf=False, figures=False)["html"].read_text(encoding="utf-8"))
    assert "Bound method" in html and "GEV tolerance (pivot at fitted shape)" in html
    assert "brand-new-x" in html
    assert re.search(rf"{re.escape(top['item'])}, {top['side']} side \(design value "
                     r"[^)]*method GEV tolerance \(pivot at fitted shape", html)
    assert "histogram with the pdf of the chosen" in html   # the drawn pdf is the chosen fit's
    assert method_text("lognormal") == "lognormal tolerance"
    assert method_text("weibull-pivot") == "Weibull tolerance (pivot at fitted shape)"
    assert method_text("anything") == "anything" and method_text(None) == "—"


# -- 3. item-warning summary ------------------------------------------------------------------
def test_item_warning_summary(copy_campaign, rewrite_statistics):
    d = copy_campaign("warn")
    t = pq.read_table(d / "statistics.parquet")
    df = t.to_pandas()
    w = ("max: 9 of 200 cases lie past the design bound (normal) 4.309e+04, more than the 2 "
         "chance allows at P = 0.99865: the normal model underestimates this tail")
    tail = df.index[-5:]                          # items far from the top-8 tables
    df.loc[tail, "warnings"] = w
    rewrite_statistics(d, df, t)
    html = _text(build_report(d, pdf=False, figures=False)["html"].read_text(encoding="utf-8"))
    # the warnings box: its own section, after the internal items and before the model
    heading = list(re.finditer(r"\d+ Statistics warnings", html))[-1]  # not the contents
    body = html[heading.start():]
    prov = body[:re.search(r"\d+ Model", body).start()]
    assert re.search(r"cases past the design bound \([^)]*\): 5 items", prov)
    assert "5 items have more cases past their design bound" in prov
    assert all(str(df.loc[i, "item"]) in html for i in tail[:1])
    assert "4.309e+04" not in html
    assert fmt_warning(w).count("43,090") == 1 and "0.99865" in fmt_warning(w)
    assert "os_bound is NaN" not in html


# -- 4. PDF: wrap, never cut ------------------------------------------------------------------
def test_pdf_table_wraps_not_cuts():
    from mcloads.reports.document import Document
    from mcloads.reports.pdf import _layout

    doc = Document("t", "s")
    sec = doc.section("a", "A")
    long = ("max: 9 of 200 cases lie past the design bound (normal) 1,853, more than the 2 "
            "chance allows at P = 0.99865: the normal model underestimates this tail")
    rows = [["engines.booster_1.buildup.amplitude_scale", "1,234,567,890.1234", long,
             "booster_a 60, booster_b 42, booster_c 51, booster_d 47"]] * 3
    doc.table(sec, "c", ["Parameter", "Design bound [lbf]", "Warnings", "Counts"], rows,
              ["l", "r", "l", "l"], widths=[1, 1, 1, 1])
    pages, _ = _layout(doc)
    texts = [a[2] for pg in pages for k, a in pg if k in ("text", "rtext")]
    assert not any("…" in s for s in texts)
    joined = " ".join(texts)
    assert "1,234,567,890.1234" in texts          # numbers whole, on one line
    for word in ("underestimates", "booster_d", "0.99865:"):
        assert word in joined


def test_pdf_headers_do_not_overlap(audit_built):
    from mcloads.reports.pdf import FONT, _table_prep, _table_widths, text_width

    doc = build_document(load_campaign(audit_built[0]), html=False, pdf=False, figures=False)
    from mcloads.reports.document import Table
    for b in (b for s in doc.sections for b in s.blocks if isinstance(b, Table)):
        widths = _table_widths(b, FONT["table"])
        _size, _lh, _al, _w, head, *_ = _table_prep(b)
        for lines, w in zip(head, widths):   # by the bold glyphs' widths, as drawn
            assert max(text_width(x, FONT["table"], bold=True) for x in lines) <= w + 1e-6, \
                (b.caption, lines)


# -- 5. history column ------------------------------------------------------------------------
def test_history_without_item_column(copy_campaign):
    d = copy_campaign("histcol")
    data = load_campaign(d)
    gov = _governing(data.item_summary(), PLOTTED_PER_Q)
    row = gov.iloc[0]
    case = int(row[f"{row['side']}_case"])
    (d / "histories").mkdir(exist_ok=True)
    t = np.arange(0, 1.0, 0.01)
    pq.write_table(pa.table({"t": t, "SOME_OTHER_ITEM": np.sin(t)}),
                   d / "histories" / f"case-{case:06d}.parquet")
    html = _text(build_report(d, pdf=False, figures=False)["html"].read_text(encoding="utf-8"))
    assert f"does not hold {row['item']}" in html
    assert f"mcloads rerun DIR {case}" in html
    assert f"Case {case}, governing for {row['item']}" not in html   # no empty plot
    doc = build_document(load_campaign(d), html=False, pdf=False, figures=False)
    from mcloads.reports.document import Table
    tab = next(b for s in doc.sections for b in s.blocks
               if isinstance(b, Table) and b.caption.startswith("Governing items: design"))
    k = tab.columns.index("History")
    i = tab.columns.index("Item")             # issue 12: an Interface column leads
    r = next(r for r in tab.rows if r[i] == row["item"])
    assert r[k] == "no"


# -- 6. magnitudes ----------------------------------------------------------------------------
def test_resultants_have_no_min_bound(ground_winds_dir):
    s = load_campaign(ground_winds_dir).item_summary()
    res = s[s["item"].str.contains(":resultant")]
    assert len(res) and res["is_magnitude"].all()
    assert res["design_min"].isna().all() and (res["side"] == "max").all()
    other = s[~s["item"].str.contains(":resultant")]
    assert not other["is_magnitude"].any()
    paths = build_report(ground_winds_dir, pdf=False, figures=False)
    html = _text(paths["html"].read_text("utf-8"))
    assert "n/a (magnitude)" in html


# -- 7, 8. provenance and unvalidated inputs --------------------------------------------------
def test_provenance_settings(audit_html):
    html = _text(audit_html)
    for label in ("Time step dt", "Duration", "Sampling design", "Load recovery",
                  "mode acceleration", "Gravity", "Release method", "controlled",
                  "Modes retained per model", "Generalized-mass normalisation",
                  "Design-bound methods used",
                  "default 0.01, slosh 0.0002 (fraction of critical)"):  # not a dict repr
        assert label in html, label


def test_unvalidated_inputs_disclosed(audit_built, audit_html):
    html = _text(audit_html)
    assert "Unvalidated inputs" in html
    assert "SYNTHETIC curves" in html                    # default thrust library
    assert "ILLUSTRATIVE longitudinal model" in html
    doc = build_document(load_campaign(audit_built[0]), html=False, pdf=False, figures=False)
    from mcloads.reports.document import Table
    tab = next(b for s in doc.sections for b in s.blocks
               if isinstance(b, Table) and b.caption.startswith("Governing items: design"))
    q = tab.columns.index("Quantity")         # issue 12: an Interface column leads
    axial = [r for r in tab.rows if r[q] == "Axial force"]
    assert axial and all("ILLUSTRATIVE" in r[-1] for r in axial)


def test_unvalidated_soundings(flight_winds_dir):
    paths = build_report(flight_winds_dir, pdf=False, figures=False)
    html = _text(paths["html"].read_text("utf-8"))
    assert "SYNTHETIC soundings" in html


def test_toml_labels_are_read(copy_campaign):
    d = copy_campaign("labels")
    toml = (d / "campaign.toml").read_text()
    toml = toml.replace("[time]", "[time]\n# ASSUMPTION: a step of our choosing", 1)
    (d / "campaign.toml").write_text(toml)
    labels = load_campaign(d).campaign_toml_labels()
    assert ("time.dt", "ASSUMPTION: a step of our choosing") in labels


# -- 9, 10. ellipses and formats --------------------------------------------------------------
def test_ellipse_design_points_and_formats(audit_built, audit_html):
    html = _text(audit_html)
    if load_campaign(audit_built[0]).ellipses is not None:
        assert "Design points of the P =" in html and "No confidence level" in html
    assert "os_bound is NaN" not in html
    m = re.search(r"recontacts\s+count\s+\S+\s+(\S+)\s+(\S+)\s", html)
    assert m is None or all(re.fullmatch(r"[\d,]+", g) for g in m.groups()), m
    # (the mode tables' generalized masses may be tiny: the model section is left out)
    assert "e-06" not in _text(re.sub(r'id="model".*?id="provenance"', "", audit_html, flags=re.S))


def test_pdf_heading_never_alone_on_a_page():
    """A subsection whose table fits a page alone but not under its heading where the page
    is half full (66 rows: 9.4 of the 9.55 in a page holds): the heading moves with the
    table, or the table starts under it (before:
    the heading was left alone at the bottom or top of a page, e.g. "2.1 Atlas/Centaur
    Sta 412" on page 4 of the default 2,000-case report, its table on page 5)."""
    from mcloads.reports.document import Document, Para
    from mcloads.reports.pdf import _layout

    doc = Document(title="t", subtitle="s", footer="f")
    sec = doc.section("a", "Section")
    sec.blocks.append(Para("filler " * 900))
    for k in range(3):
        sub = doc.subsection(f"a{k}", f"Interface {k}")
        doc.table(sub, "a tall table", ["x", "y"], [(str(i), str(i)) for i in range(66)])
    pages, _ = _layout(doc)

    def texts(ops):
        return [o[1][2] for o in ops if o[0] == "text"]
    for n, ops in enumerate(pages[1:], start=1):  # page 0: title and contents
        t = texts(ops)
        heads = [x for x in t if x.startswith(("1.", "2.")) and "Interface" in x]
        if heads:  # a page with a subsection heading also holds its table's caption
            assert any(x.startswith("Table ") and "a tall table" in x for x in t), (n, t[-5:])
