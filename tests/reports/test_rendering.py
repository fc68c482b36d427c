"""The reports of the shipped examples, checked as drawn (matplotlib), in a real browser
(headless Chromium) and as PDF pages (poppler): issue 17, item 6.

Examples: liftoff (the default campaign: the session smoke report), flight-winds,
pad-ground-winds (the session 6-case runs) and engine-shutdown (a 6-case run here). The
figure checks read :class:`figure_probe.FigureSnapshot` s recorded while each report was
built (the report's own ``render``, layout and dpi), so they see every figure it drew.
"""

from __future__ import annotations

import base64
import io
import re
import subprocess
from html.parser import HTMLParser

import numpy as np
import pandas as pd
import pytest

EXAMPLES = ["liftoff", "flight-winds", "pad-ground-winds", "engine-shutdown"]
TOL = 1.0          # px: extents touching within a pixel do not count as overlapping
ENVELOPES = ("envelope", "design_envelopes", "design_envelope", "combination_planes")
"""Figure kinds whose legends must lie outside every axes (loc="best" is not enough)."""


@pytest.fixture(scope="module")
def engine_shutdown_report(tmp_path_factory):
    from conftest import _run_example, build_probed

    d = _run_example("engine-shutdown", tmp_path_factory.mktemp("es") / "camp")
    return build_probed(d)


@pytest.fixture(params=EXAMPLES)
def built(request):
    """The example's report (conftest.BuiltReport), built once per session."""
    name = {"liftoff": "smoke_built", "flight-winds": "flight_winds_report",
            "pad-ground-winds": "ground_winds_report",
            "engine-shutdown": "engine_shutdown_report"}[request.param]
    b = request.getfixturevalue(name)
    assert b.figures, f"{request.param}: the report drew no figure"
    return b


# -- geometry ----------------------------------------------------------------------------
def _overlap(a, b, tol=TOL) -> bool:
    return (min(a[2], b[2]) - max(a[0], b[0]) > tol
            and min(a[3], b[3]) - max(a[1], b[1]) > tol)


def _r(box):
    return tuple(int(round(v)) for v in box)


def _corners(t) -> np.ndarray:
    """The 4 corners (display px) of a drawn text's rotated box: its unrotated size
    turned by its rotation and placed in its window extent (the extent is their hull)."""
    w, h = t.size
    th = np.radians(t.rotation)
    c, s = np.cos(th), np.sin(th)
    pts = np.array([[0, 0], [w, 0], [w, h], [0, h]], float) @ np.array([[c, s], [-s, c]])
    return pts - pts.min(axis=0) + np.array(t.box[:2])


def _rotated_overlap(t, u) -> bool:
    """Whether two drawn texts' rotated boxes overlap (separating axes; for rotated tick
    labels the axis-aligned extents overlap though the glyphs never touch)."""
    if not (t.rotation % 90 or u.rotation % 90) or not (t.size and u.size):
        return _overlap(t.box, u.box)
    a, b = _corners(t), _corners(u)
    for poly in (a, b):
        for k in range(4):
            edge = poly[(k + 1) % 4] - poly[k]
            n = np.array([-edge[1], edge[0]])
            n = n / (np.hypot(*n) or 1.0)
            pa, pb = a @ n, b @ n
            if min(pa.max(), pb.max()) - max(pa.min(), pb.min()) <= TOL:
                return False
    return True


def _hits(art, box) -> bool:
    """Whether a plotted artist (display coordinates) reaches into ``box``."""
    from matplotlib.path import Path
    from matplotlib.transforms import Bbox

    xy = art.xy
    good = np.isfinite(xy).all(axis=1)
    x0, y0, x1, y1 = box
    p = art.pad
    inside = good & (xy[:, 0] > x0 - p) & (xy[:, 0] < x1 + p) & (xy[:, 1] > y0 - p) \
        & (xy[:, 1] < y1 + p)
    if inside.any():
        return True
    if not (art.joined or art.filled):
        return False
    bb = Bbox([[x0, y0], [x1, y1]])
    cuts = np.flatnonzero(~good)
    for run in np.split(xy, cuts):
        run = run[np.isfinite(run).all(axis=1)]
        if len(run) >= 2 and Path(run).intersects_bbox(bb, filled=art.filled):
            return True
    return False


# -- figures: text fits, nothing overlaps ---------------------------------------------------
def text_outside_canvas(snap) -> list[str]:
    w, h = snap.size
    return [f"{snap.label()}: {t.role} {t.text!r} at {_r(t.box)} outside the "
            f"{int(w)}x{int(h)} canvas" for t in snap.texts
            if t.box[0] < -TOL or t.box[1] < -TOL or t.box[2] > w + TOL
            or t.box[3] > h + TOL]


def text_overlaps(snap) -> list[str]:
    """Axes texts (titles, labels, tick labels) on another axes or on its texts; figure
    texts (suptitle, figure legend) on an axes' texts; tick labels of one axis on each
    other."""
    out = []
    for i, t in enumerate(snap.texts):
        for j, ab in enumerate(snap.axes):
            if t.owner >= 0 and j != t.owner and t.role != "legend" \
                    and snap.axes_kind[j] == "axes" and _overlap(t.box, ab):
                out.append(f"{snap.label()}: {t.role} {t.text!r} of axes {t.owner} "
                           f"overlaps axes {j}")
        for u in snap.texts[i + 1:]:
            if t.owner != u.owner or (t.role == "legend") != (u.role == "legend"):
                if _overlap(t.box, u.box):
                    out.append(f"{snap.label()}: {t.role} {t.text!r} (axes {t.owner}) "
                               f"overlaps {u.role} {u.text!r} (axes {u.owner})")
            elif t.role == u.role == "tick" and t.axis == u.axis and _rotated_overlap(t, u):
                out.append(f"{snap.label()}: tick labels {t.text!r} and {u.text!r} of "
                           f"axes {t.owner} overlap")
    return out


def label_taller_than_axes(snap) -> list[str]:
    """A y label longer than its axes is tall runs into the neighbouring panels' labels
    (a stacked figure's ylabels are aligned in one column); a colorbar's label stands
    alone beside it."""
    return [f"{snap.label()}: ylabel {t.text!r} is {t.box[3] - t.box[1]:.0f} px tall, its "
            f"axes {snap.axes[t.owner][3] - snap.axes[t.owner][1]:.0f} px"
            for t in snap.texts if t.role == "ylabel" and t.owner >= 0
            and snap.axes_kind[t.owner] == "axes"
            and t.box[3] - t.box[1] > snap.axes[t.owner][3] - snap.axes[t.owner][1] + TOL]


MATH = re.compile(r"\\math|\$.*\\[a-zA-Z]+")
NUMBER = re.compile(r"^[-−]?[\d,]*\.?\d+(e[-+]?\d+)?$")


def tick_format_problems(snap) -> list[str]:
    """Drawn text with unparsed mathtext (the report draws text with parse_math off);
    the numeric tick labels of one axis mixing trailing-zero decimals with other counts
    of decimals (500.0 next to 1,000)."""
    out = [f"{snap.label()}: {t.role} {t.text!r} is mathtext drawn literally"
           for t in snap.texts if MATH.search(t.text)]
    axes: dict = {}
    for t in snap.texts:
        if t.role == "tick" and NUMBER.match(t.text.strip()):
            axes.setdefault((t.owner, t.axis), []).append(t.text.strip())
    for (owner, axis), labels in axes.items():
        decimals = {len(s.split(".")[1]) if "." in s and "e" not in s else 0
                    for s in labels}
        padded = [s for s in labels if "." in s and "e" not in s and s.endswith("0")]
        if len(decimals) > 1 and padded:
            out.append(f"{snap.label()}: {axis} tick labels of axes {owner} mix formats "
                       f"{labels}")
    return out


def legend_problems(snap) -> list[str]:
    """A legend over plotted data (lines, markers, bars, bands, images, annotations) of
    its axes; a figure legend on any axes; in envelope figures any legend inside an axes."""
    out = []
    for lg in snap.legends:
        if lg.owner < 0 or snap.kind in ENVELOPES:
            for j, ab in enumerate(snap.axes):
                if _overlap(lg.box, ab, 0.0) and (lg.owner < 0 or j == lg.owner):
                    out.append(f"{snap.label()}: legend at {_r(lg.box)} inside axes {j}")
            if lg.owner < 0:
                continue
        ab = snap.axes[lg.owner]
        clip = (max(lg.box[0], ab[0]), max(lg.box[1], ab[1]), min(lg.box[2], ab[2]),
                min(lg.box[3], ab[3]))
        if clip[2] <= clip[0] or clip[3] <= clip[1]:
            continue                                   # outside its axes: nothing under it
        for art in snap.data.get(lg.owner, []):
            if _hits(art, clip):
                out.append(f"{snap.label()}: legend of axes {lg.owner} over {art.what}")
        for t in snap.texts:
            if t.owner == lg.owner and t.role == "text" and _overlap(t.box, clip):
                out.append(f"{snap.label()}: legend of axes {lg.owner} over text {t.text!r}")
    return out


@pytest.mark.parametrize("check", [text_outside_canvas, text_overlaps, tick_format_problems,
                                   legend_problems, label_taller_than_axes],
                         ids=lambda f: f.__name__)
def test_figures(built, check):
    """Every figure the report drew passes ``check`` (text inside the canvas; no text on a
    neighbouring axes or its texts; plain, consistent tick labels; legends clear of data)."""
    bad = [p for snap in built.figures for p in check(snap)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("item, unit", [("P_21-22_at21", "lbf"), ("M_21-22_at21:res", "lbf-in"),
                                        ("PEQ_21-22_at21:comp", "lbf"),
                                        ("M_1001-1002_at1001:pitch", "lbf-in")])
def test_liftoff_history_figure_labels_fit(item, unit):
    """The governing-case history of a liftoff (thrust, launcher force, the load: three
    stacked panels) with the interface items' names and a long user-vehicle name. The
    session reports hold no histories (no reruns), so this figure is drawn here: before
    the labels were fitted, "Launcher force [lbf]" and "M_21-22_at21:res [lbf-in]" ran
    into each other (PDF page of the 300-case report)."""
    from figure_probe import probing

    from mcloads.reports import figures as F

    t = np.linspace(0.0, 3.5, 400)
    df = {"t": t, "thrust:booster_1": 1.6e5 * np.minimum(t, 0.5) / 0.5,
          "thrust:sustainer": 6e4 * np.minimum(t, 0.5) / 0.5,
          "launcher_force": 3e5 * np.cos(t), item: 4e5 * np.sin(3 * t)}
    units = {"thrust:booster_1": "lbf", "thrust:sustainer": "lbf", "launcher_force": "lbf",
             item: unit}
    with probing() as snaps:
        fig = F.history_figure(pd.DataFrame(df), units, {"release": 0.71, "liftoff": 0.81},
                               item, f"Load: {item}, case 169", 0.9)
        fig._probe_kind = "history_figure"
        F.render(fig, True, True)
    (snap,) = snaps
    bad = [p for check in (text_outside_canvas, text_overlaps, label_taller_than_axes)
           for p in check(snap)]
    assert not bad, "\n".join(bad)
    labels = [t.text for t in snap.texts if t.role == "ylabel"]
    assert len(labels) == 3 and all(f"[{u}]" in lab for u, lab in
                                    zip(("lbf", "lbf", unit), labels)), labels
    assert item in labels[2] or labels[2] == f"Load [{unit}]", labels  # the legend names it
    assert item in [t.text for t in snap.texts if t.role == "legend"]


# -- HTML: self-contained, every figure decoded by Chromium ----------------------------------
class _Refs(HTMLParser):
    """Every tag, URL-bearing attribute and style text of an HTML page."""

    URL_ATTRS = {"src", "href", "srcset", "data", "poster", "action", "formaction",
                 "background", "xlink:href", "manifest", "cite", "ping", "longdesc"}

    def __init__(self):
        super().__init__()
        self.tags: list[str] = []
        self.urls: list[tuple[str, str, str]] = []
        self.styles: list[str] = []
        self._in_style = False

    def handle_starttag(self, tag, attrs):
        self.tags.append(tag)
        for k, v in attrs:
            if k in self.URL_ATTRS and v is not None:
                self.urls.append((tag, k, v))
            if k == "style" and v:
                self.styles.append(v)
        self._in_style = tag == "style"

    def handle_endtag(self, tag):
        self._in_style = False

    def handle_data(self, data):
        if self._in_style:
            self.styles.append(data)


def external_references(html: str) -> list[str]:
    """What makes the page not self-contained: a URL other than an in-page anchor or an
    image data URI; a url()/@import in CSS other than a data URI; a tag that loads or runs
    something (script, link, base, iframe, object, embed)."""
    p = _Refs()
    p.feed(html)
    out = [f"<{t}>" for t in p.tags
           if t in ("script", "link", "base", "iframe", "object", "embed", "frame")]
    for tag, k, v in p.urls:
        v = v.strip()
        ok = v.startswith("#") if k == "href" else v.startswith("data:image/")
        if not ok:
            out.append(f"<{tag} {k}={v[:80]!r}>")
    for css in p.styles:
        out += [f"CSS url({u[:80]})" for u in re.findall(r"url\(\s*['\"]?([^'\")]*)", css)
                if not u.startswith("data:")]
        out += ["CSS @import"] * css.count("@import")
    return out


def _pngs(html: str) -> list[tuple[int, int]]:
    """(width, height) of every embedded figure image, decoded."""
    from PIL import Image

    sizes = []
    for b64 in re.findall(r'<img[^>]*\ssrc="data:image/png;base64,([^"]*)"', html):
        with Image.open(io.BytesIO(base64.b64decode(b64, validate=True))) as im:
            im.load()
            sizes.append(im.size)
    return sizes


def _pdfimages(path) -> list[tuple[int, int, int]]:
    """(page, width, height) of every image placed in a PDF (pdfimages -list)."""
    lst = subprocess.run(["pdfimages", "-list", str(path)], capture_output=True, text=True,
                         timeout=120, check=True).stdout.splitlines()[2:]
    return [(int(c[0]), int(c[3]), int(c[4])) for c in (ln.split() for ln in lst)
            if len(c) > 4 and c[2] == "image"]


def test_html_is_self_contained(built):
    html = built.paths["html"].read_text(encoding="utf-8")
    bad = external_references(html)
    assert not bad, bad


def test_chromium_shows_every_figure(built, chromium, pdfinfo, tmp_path):
    """Chromium prints the page with every figure as an image at its own pixel size (a
    figure that failed to decode prints as alt text, not as an image), as many as the
    document drew, nothing outside the printed pages."""
    html = built.paths["html"].read_text(encoding="utf-8")
    sizes = _pngs(html)
    assert len(sizes) == len(re.findall(r"<figure\b", html)) == len(built.figures)
    assert all(w > 0 and h > 0 for w, h in sizes)
    out = tmp_path / "print.pdf"
    subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu",
                    "--no-first-run", "--disable-background-networking",
                    "--disable-component-update", "--disable-sync",
                    f"--user-data-dir={tmp_path / 'profile'}", "--no-pdf-header-footer",
                    f"--print-to-pdf={out}", built.paths["html"].resolve().as_uri()],
                   capture_output=True, timeout=180)
    assert out.exists() and out.read_bytes()[:5] == b"%PDF-", "chromium printed nothing"
    printed = sorted((w, h) for _p, w, h in _pdfimages(out))
    assert printed == sorted(sizes)
    assert not words_outside_page(out, margin=0), words_outside_page(out, margin=0)


# -- PDF: pages, figures, text inside the page --------------------------------------------------
def _pages(path) -> int:
    info = subprocess.run(["pdfinfo", str(path)], capture_output=True, text=True,
                          timeout=60, check=True).stdout
    return int(re.search(r"Pages:\s+(\d+)", info).group(1))


WORD = re.compile(r'<word xMin="([-\d.]+)" yMin="([-\d.]+)" xMax="([-\d.]+)" '
                  r'yMax="([-\d.]+)">([^<]*)</word>')


def pdf_words(path):
    """``[(page, width, height, [(x0, y0, x1, y1, word)])]`` (pdftotext -bbox, in pt)."""
    xml = subprocess.run(["pdftotext", "-bbox", str(path), "-"], capture_output=True,
                         text=True, timeout=120, check=True).stdout
    out = []
    for k, pg in enumerate(xml.split("<page ")[1:], start=1):
        w, h = (float(v) for v in re.match(r'width="([\d.]+)" height="([\d.]+)"',
                                           pg).groups())
        out.append((k, w, h, [(*map(float, m[:4]), m[4]) for m in WORD.findall(pg)]))
    return out


def words_outside_page(path, margin: float, right: float | None = None) -> list[str]:
    """Words closer than ``margin`` pt to a page edge (``right``: to the right edge)."""
    right = margin if right is None else right
    return [f"page {k}: {s!r} at {_r((x0, y0, x1, y1))} ({w:.0f}x{h:.0f} pt)"
            for k, w, h, words in pdf_words(path) for x0, y0, x1, y1, s in words
            if x0 < margin or y0 < margin or x1 > w - right or y1 > h - margin]


def test_pdf_pages_figures(built, pdftoppm, pdfinfo, tmp_path):
    """Every page renders (pdftoppm) and none is blank; the PDF places one image per
    figure the document drew."""
    from test_report import _blank_check

    pdf = built.paths["pdf"]
    n = _pages(pdf)
    subprocess.run([pdftoppm, "-r", "20", "-png", str(pdf), str(tmp_path / "p")],
                   check=True, timeout=180)
    pngs = sorted(tmp_path.glob("p-*.png"))
    assert len(pngs) == n
    blank = [p.name for p in pngs if not _blank_check(p, 0.01)]
    assert not blank, blank
    images = _pdfimages(pdf)
    assert len(images) == len(built.figures)
    assert all(w > 0 and h > 0 for _p, w, h in images)


def test_pdf_text_inside_page(built, pdfinfo):
    """No word of the PDF is cut: every word lies on the page, 1/8 in clear of its edges,
    and no line runs into the right margin (text is wrapped by the font's glyph widths;
    2 pt of tolerance)."""
    from mcloads.reports.pdf import MARGIN_X

    bad = words_outside_page(built.paths["pdf"], margin=9.0, right=72 * MARGIN_X - 2.0)
    assert not bad, "\n".join(bad[:20])


def test_no_placeholder_in_any_warning(built):
    """No "#" stands in for a number in the report's text (warnings grouped by kind keep
    their words and real numbers): the visible text of the HTML has no "#" at all."""
    import html as _html

    page = built.paths["html"].read_text(encoding="utf-8")
    page = re.sub(r"<style.*?</style>", "", page, flags=re.S)
    text = _html.unescape(re.sub(r"<[^>]+>", " ", page))
    hits = [text[max(0, m.start() - 60):m.end() + 60] for m in re.finditer("#", text)]
    assert not hits, hits[:5]
