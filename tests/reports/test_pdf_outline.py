"""The PDF outline (bookmarks, reports/pdfoutline.py), checked with poppler, not our code.

``pdftohtml -xml`` gives the outline items with their pages and, independently, every text
run with its font: section headings are the runs in the heading colour (#112233, pdf.py),
so a bookmark's page can be compared with the page its heading is drawn on (the contents
on page 1 list every title too, in black, so a plain text search would not do).
``pdfinfo`` (and ``qpdf --check`` when installed) must read the updated file silently.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

HEADING_COLOR = "#112233"

TITLES = {                      # user-influenced titles: escapes, unbalanced parentheses
    "a": "Loads of Atlas (V) \\ Centaur",
    "a1": "Ünïcode Ωμέγα Жж — (ok)",
    "a2": "Unbalanced ) of (( $x$ & <tag>",
    "b": "Second",
    "b1": "B one",
    "c": "Third: 100% of P/C",
}


def _doc(wrong: bool = False):
    from mcloads.reports.document import Document, Para

    doc = Document("Outline test (x)", "sub", footer="foot")
    a = doc.section("a", TITLES["a"])
    a.blocks.append(Para("filler " * 1800))            # pushes 1.1 past page 1
    doc.subsection("a1", TITLES["a1"]).blocks.append(Para("text " * 100))
    doc.subsection("a2", TITLES["a2"]).blocks.append(Para("more " * 900))
    b = doc.section("b", TITLES["b"])                   # level 1: a new page
    doc.table(b, "A table", ["x", "y"], [[str(i), str(i * i)] for i in range(30)],
              ["r", "r"])
    doc.subsection("b1", TITLES["b1"])
    doc.figure(doc.section("c", TITLES["c"]), "fig", None, np.zeros((300, 600, 4), np.uint8))
    return doc


def _run(*cmd) -> subprocess.CompletedProcess:
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=120)


def _xml(pdftohtml, pdf: Path) -> ET.Element:
    r = _run(pdftohtml, "-xml", "-i", "-stdout", "-q", pdf)
    assert r.returncode == 0, r.stderr
    return ET.fromstring(r.stdout)


def _outline(root: ET.Element) -> list[tuple[str, int, int]]:
    """``(title, page, depth)`` of every outline item, in order (depth 1 = top)."""
    out = []

    def walk(node, depth):
        for child in node:
            if child.tag == "item":
                out.append((child.text or "", int(child.get("page", -1)), depth))
            elif child.tag == "outline":
                walk(child, depth + 1)
    top = root.find("outline")
    if top is not None:
        walk(top, 1)
    return out


def _headings(root: ET.Element) -> list[tuple[int, float, str]]:
    """``(page, top [pt from the page top], text)`` of every heading line, in page order:
    the text runs in the heading colour, joined per line."""
    colors = {f.get("id"): f.get("color") for f in root.iter("fontspec")}
    out = []
    for page in root.iter("page"):
        zoom = float(page.get("height")) / 792.0
        lines: dict[int, list] = {}
        for t in page.iter("text"):
            if colors.get(t.get("font")) == HEADING_COLOR:
                lines.setdefault(int(t.get("top")), []).append(
                    (int(t.get("left")), "".join(t.itertext())))
        for top in sorted(lines):
            text = "".join(s for _x, s in sorted(lines[top]))
            if out and out[-1][0] == int(page.get("number")) \
                    and not re.match(r"\d+(\.\d+)*\s", text):
                out[-1] = (*out[-1][:2], out[-1][2] + " " + text)   # a wrapped heading
                continue
            out.append((int(page.get("number")), top / zoom, text))
    return out


def _norm(s: str) -> str:
    return re.sub(r"\s+", "", s)


def _readers_accept(pdf: Path, pdfinfo) -> int:
    r = _run(pdfinfo, pdf)
    assert r.returncode == 0 and not r.stderr.strip(), r.stderr      # no "Syntax Error"
    qpdf = shutil.which("qpdf")
    if qpdf:
        q = _run(qpdf, "--check", pdf)
        assert q.returncode == 0, q.stdout + q.stderr
    return int(re.search(r"^Pages:\s+(\d+)", r.stdout, re.M).group(1))


def _check_against_headings(pdf: Path, pdftohtml, pdftotext, sections) -> list:
    """Every section has one bookmark, in order, "number title", nested by level, on the
    page its heading is drawn on; returns the outline."""
    root = _xml(pdftohtml, pdf)
    items = _outline(root)
    heads = _headings(root)
    assert len(items) == len(sections) == len(heads)
    for (title, page, depth), s, (hpage, _top, htext) in zip(items, sections, heads):
        assert title == f"{s.number} {s.title}"
        assert depth == s.level
        assert _norm(htext) == _norm(f"{s.number} {s.title}")          # the heading ...
        assert page == hpage, (title, page, hpage)                       # ... is on its page
        txt = _run(pdftotext, "-f", page, "-l", page, pdf, "-").stdout
        assert _norm(title) in _norm(txt)
    return items


def test_outline_hand_built(tmp_path, pdftohtml, pdftotext, pdfinfo):
    from mcloads.reports.pdf import _layout, render_pdf

    doc = _doc()
    out = tmp_path / "report.pdf"
    n = render_pdf(doc, out)
    assert _readers_accept(out, pdfinfo) == n
    items = _check_against_headings(out, pdftohtml, pdftotext, doc.sections)
    # the pages are the ones the contents on page 1 print
    _pages, pages_of = _layout(doc)
    assert [p for _t, p, _d in items] == [pages_of[s.sid] for s in doc.sections]
    # the layout is what this test means to check: headings on several pages, children
    # (every section on a page of its own: the first right after the contents page)
    assert len({p for _t, p, _d in items}) >= 4 and items[0][1] == 2
    assert [d for *_x, d in items] == [1, 2, 2, 1, 2, 1]
    data = out.read_bytes()
    assert b"/PageMode /UseOutlines" in data and data.count(b"%%EOF") == 2
    assert b"<FEFF" in data                                  # the non-ASCII title: UTF-16BE


def test_outline_opens_at_the_heading(tmp_path, pdftohtml):
    """Each /Dest's top is just above its heading (not the page top, not below it)."""
    from mcloads.reports.pdf import render_pdf

    doc = _doc()
    out = tmp_path / "r.pdf"
    render_pdf(doc, out)
    data = out.read_bytes()
    update = data[data.index(b"%%EOF") + 5:]
    tops = [float(m.group(1)) for m in
            re.finditer(rb"/Dest \[\d+ \d+ R /XYZ null ([\d.]+) null\]", update)]
    heads = _headings(_xml(pdftohtml, out))
    assert len(tops) == len(heads) == len(doc.sections)
    for top, (_page, htop, text) in zip(tops, heads):
        above = top - (792 - htop)             # pt above the heading's top edge
        assert 0 <= above <= 36, (text, top, htop)


def test_outline_on_the_smoke_report(smoke_report, pdftohtml, pdftotext, pdfinfo):
    """The real report: one bookmark per section heading, on the heading's page."""
    from mcloads.reports.build import build_document
    from mcloads.reports.data import load_campaign

    d, paths = smoke_report
    pdf = paths["pdf"]
    n = _readers_accept(pdf, pdfinfo)
    doc = build_document(load_campaign(d), html=False, pdf=False, figures=False)
    items = _check_against_headings(pdf, pdftohtml, pdftotext, doc.sections)
    assert len(items) > 5 and max(p for _t, p, _d in items) <= n
    assert any(dep == 2 for *_x, dep in items)


def test_update_appends_only(tmp_path):
    """The update leaves every byte matplotlib wrote in place; a second outline, a page
    count that is not the laid-out one, an xref stream or a non-PDF are left untouched."""
    from mcloads.reports.pdf import _layout, _write_pages
    from mcloads.reports.pdfoutline import OutlineEntry, add_outline

    doc = _doc()
    pages, _ = _layout(doc)
    p = tmp_path / "a.pdf"
    n = _write_pages(doc, pages, p)
    before = p.read_bytes()
    assert b"/Outlines" not in before
    entries = [OutlineEntry("one", 1, 1, 700.0), OutlineEntry("two", 2, n)]
    assert not add_outline(p, entries, n + 1) and p.read_bytes() == before
    assert not add_outline(p, [OutlineEntry("x", 1, n + 1)], n) and p.read_bytes() == before
    assert add_outline(p, entries, n)
    after = p.read_bytes()
    assert after.startswith(before)
    assert b"/Fit]" in after[len(before):]                       # no top: the whole page
    assert not add_outline(p, entries, n) and p.read_bytes() == after   # already has one
    q = tmp_path / "b.pdf"
    m = re.search(rb"startxref\s+(\d+)", before)
    off = int(m.group(1))
    q.write_bytes(before[:off] + b"XREF" + before[off + 4:])     # not a classic xref
    assert not add_outline(q, entries, n)
    q.write_bytes(b"not a pdf")
    assert not add_outline(q, entries, n) and q.read_bytes() == b"not a pdf"


def test_pdf_text_strings():
    from mcloads.reports.pdfoutline import pdf_text

    assert pdf_text("a (b) \\ c") == b"(a \\(b\\) \\\\ c)"
    assert pdf_text(")(") == b"(\\)\\()"
    assert pdf_text("x\ny\x00") == b"(x y )"
    h = pdf_text("Ω (é)")
    assert h.startswith(b"<FEFF") and h.endswith(b">")
    assert bytes.fromhex(h[1:-1].decode()).decode("utf-16") == "Ω (é)"
    assert bytes.fromhex(pdf_text("\ud800é")[1:-1].decode()).decode("utf-16") == "\ufffdé"
    assert bytes.fromhex(pdf_text("😀")[1:-1].decode()).decode("utf-16") == "😀"
