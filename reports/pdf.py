"""Render a :class:`~mcloads.reports.document.Document` to PDF with matplotlib's PdfPages.

Pages are US letter, portrait; every section starts a page (the first after the contents).
Layout is a simple flow: headings, wrapped paragraphs,
tables (header repeated on page breaks; long cells wrap onto more lines, nothing is cut;
numeric columns are sized to their longest value; a table that fits on one page moves
whole to the next only when less than half a page is left) and figures (the 120 dpi raster embedded as drawn, not
resampled, scaled to the text width).
Layout runs first, so the contents on page 1 carry page numbers. Every string is drawn
literally (``parse_math=False``: a ``$`` in a campaign or engine name is not mathtext).
The PDF is written to a temporary file in the same folder and renamed, so a failed build
never leaves a partial ``report.pdf``. Before the rename an outline (bookmarks: one per
section, subsections as children, each opening at its heading) is appended to the file as
an incremental update (:mod:`.pdfoutline`); a file not laid out as expected keeps no outline.
"""

from __future__ import annotations

import functools
import textwrap
from pathlib import Path

import matplotlib.artist
import matplotlib.text

from .atomic import replace_atomically
from .document import Document, Fig, Para, Table
from .figures import HTML_DPI, Figure, FigureCanvasAgg, discard, matplotlib
from .pdfoutline import OutlineEntry, add_outline

PAGE_W, PAGE_H = 8.5, 11.0
MARGIN_X, MARGIN_TOP, MARGIN_BOTTOM = 0.7, 0.7, 0.75
TEXT_W = PAGE_W - 2 * MARGIN_X
CHAR_W = 0.54 / 72          # average glyph width of DejaVu Sans per pt [in]
BOLD = 1.12                 # bold glyphs are wider
FONT = {"h1": 15, "h2": 12, "body": 8.5, "table": 6.8, "caption": 7.8, "small": 7}


def _lh(size: float) -> float:
    return size * 1.38 / 72


@functools.lru_cache(maxsize=2)
def _font(bold: bool):
    from matplotlib import ft2font
    from matplotlib.font_manager import FontProperties, findfont

    prop = FontProperties(family=matplotlib.rcParams["font.family"],
                          weight="bold" if bold else "normal")
    font = ft2font.FT2Font(findfont(prop))
    font.set_size(72, 72)    # 72 pixels per em: an advance in pixels is in 1/72 em
    return font


@functools.lru_cache(maxsize=8192)
def _advance(c: str, bold: bool = False) -> float:
    """Advance width of ``c`` in the text font (DejaVu Sans, or its bold) at 1 pt [in]."""
    from matplotlib import ft2font

    glyph = _font(bold).load_char(ord(c), flags=ft2font.LoadFlags.NO_HINTING)
    return glyph.linearHoriAdvance / 65536 / 72 / 72


KERN_MARGIN = 1.02
"""Measured widths sum the glyph advances; kerning and the renderer's rounding can add a
little, so a line is kept 2 % short of the width it must fit."""


def text_width(s: str, size: float, bold: bool = False) -> float:
    """Width of ``s`` drawn at ``size`` pt in the text font [in]."""
    return size * KERN_MARGIN * sum(_advance(c, bold) for c in s)


def _wrap(text: str, size: float, width: float = TEXT_W, minimum: int = 10,
          bold: bool = False) -> list[str]:
    """``text`` broken at spaces into lines that fit ``width`` [in] at ``size`` pt, by the
    font's glyph widths (``bold``: the bold face's; a word longer than a line is broken);
    at least ``minimum`` average characters a line."""
    limit = max(width, minimum * CHAR_W * size)
    space = text_width(" ", size, bold)
    out = []
    for para in str(text).split("\n"):
        lines, line, w_line = [], "", 0.0
        for word in para.split():
            w = text_width(word, size, bold)
            if line and w_line + space + w <= limit:
                line, w_line = f"{line} {word}", w_line + space + w
                continue
            if line:
                lines.append(line)
            while w > limit and len(word) > 1:  # a word longer than the line: break it
                k, acc = 0, 0.0
                while k < len(word) - 1 and acc + text_width(word[k], size, bold) <= limit:
                    acc += text_width(word[k], size, bold)
                    k += 1
                lines.append(word[:max(k, 1)])
                word = word[max(k, 1):]
                w = text_width(word, size, bold)
            line, w_line = word, w
        if line:
            lines.append(line)
        out.extend(lines or [""])
    return out


def _cell_lines(s: str, n: int, numeric: bool) -> list[str]:
    """A table cell as lines of at most ``n`` characters: wrapped at spaces (long words
    broken), never cut. Numeric (right-aligned) cells stay on one line whole."""
    s = str(s)
    if numeric or len(s) <= n:
        return [s]
    out = []
    for para in s.split("\n"):
        out.extend(textwrap.wrap(para, max(n, 3), break_on_hyphens=False) or [""])
    return out or [""]


MIN_TAIL_ROWS = 3          # a table page break never leaves fewer rows than this


class _Layout:
    """Pages as lists of draw operations ``(kind, args)``; y measured from the top [in]."""

    def __init__(self):
        self.pages: list[list] = []
        self.new_page()

    def new_page(self):
        self.pages.append([])
        self.y = MARGIN_TOP

    @property
    def room(self) -> float:
        return PAGE_H - MARGIN_BOTTOM - self.y

    def need(self, h: float):
        if h > self.room and self.y > MARGIN_TOP + 1e-9:
            self.new_page()

    def text(self, s, size, x=MARGIN_X, weight="normal", color="black", family=None):
        self.pages[-1].append(("text", (x, self.y, s, size, weight, color, family)))

    def lines(self, lines, size, **kw):
        for ln in lines:
            self.need(_lh(size))
            self.y += _lh(size)
            self.text(ln, size, **kw)

    def rect(self, x, y, w, h, color):
        self.pages[-1].append(("rect", (x, y, w, h, color)))


def _table_widths(t: Table, size: float) -> list[float]:
    """Column widths [in]: from the content (or ``t.widths``), right-aligned (numeric)
    columns at least as wide as their longest value, the rest shrunk to fit."""
    ncol = len(t.columns)
    align = t.align or ["l"] * ncol
    cw = CHAR_W * size
    want = []
    for j, c in enumerate(t.columns):
        cells = [len(r[j]) for r in t.rows[:200]] + [min(len(c), 14)]
        want.append(min(max(cells), 60) + 1.5)
    if t.widths:
        want = [w * sum(want) / sum(t.widths) for w in t.widths]
    scale = TEXT_W / (sum(want) * cw)
    widths = [w * cw * min(scale, 1.6) for w in want]
    # minimum widths: numeric columns hold their longest value whole, text columns their
    # longest word (up to 14 characters), both the longest header word (up to 12
    # characters, by its bold glyph widths: the header is wrapped by them)
    minw = []
    for j in range(ncol):
        hw = max((text_width(w[:12], size, bold=True) for w in t.columns[j].split()),
                 default=0.0)
        if align[j] == "r":
            longest = max([len(r[j]) for r in t.rows] + [0])
        else:
            longest = min(max([len(w) for r in t.rows for w in r[j].split()] + [0]), 14)
        minw.append(max((longest + 1.5) * cw + 0.06, hw + 0.09))
    widths = [max(w, m) for w, m in zip(widths, minw)]
    tot = sum(widths)
    if tot > TEXT_W:
        slack = sum(w - m for w, m in zip(widths, minw))
        cut = tot - TEXT_W
        if slack >= cut:
            widths = [w - (w - m) * cut / slack for w, m in zip(widths, minw)]
        else:
            widths = [m * TEXT_W / sum(minw) for m in minw]
    return widths


def _table_prep(t: Table):
    size = FONT["table"]
    lh = _lh(size) * 1.05
    ncol = len(t.columns)
    align = t.align or ["l"] * ncol
    widths = _table_widths(t, size)
    maxch = [max(int((w - 0.08) / (CHAR_W * size)), 3) for w in widths]
    head = [_wrap(c, size, w - 0.08, minimum=3, bold=True) for c, w in zip(t.columns, widths)]
    hrows = max(len(h) for h in head)
    cells = [[_cell_lines(v, maxch[j], align[j] == "r") for j, v in enumerate(row)]
             for row in t.rows]
    heights = [max(len(c) for c in row) * lh for row in cells] if cells else []
    head_h = hrows * lh + 0.05
    cap = _wrap(f"Table {t.number}. {t.caption}", FONT["caption"], bold=True)
    cap_h = len(cap) * _lh(FONT["caption"]) + 0.04
    return size, lh, align, widths, head, hrows, cells, heights, head_h, cap, cap_h


SPLIT_ROOM = 0.5
"""A table that fits on a page moves whole to the next one only when less than this share
of a page is left; with more room it starts here and breaks (its header repeated), rather
than leave a half-empty page."""


def _keep_whole(total: float, room: float) -> bool:
    usable = PAGE_H - MARGIN_TOP - MARGIN_BOTTOM
    return total <= usable and room < SPLIT_ROOM * usable


def _table_start_height(t: Table, room: float) -> float:
    """Height [in] a table needs where it starts (``room`` left on the page): whole when it
    is kept whole (:func:`_keep_whole`), else its caption, header and first rows."""
    *_, cells, heights, head_h, cap, cap_h = _table_prep(t)
    total = cap_h + head_h + sum(heights)
    if _keep_whole(total, room):
        return total
    return cap_h + head_h + sum(heights[:MIN_TAIL_ROWS])


def _table(lay: _Layout, t: Table, after_heading: bool = False):
    """Draw ``t``; ``after_heading``: the table is its section's first block, right under
    the heading (kept with it: split here rather than moved whole to the next page, which
    would leave the heading alone on a page)."""
    size, lh, align, widths, head, hrows, cells, heights, head_h, cap, cap_h = _table_prep(t)

    def header():
        lay.rect(MARGIN_X, lay.y, sum(widths), head_h, "#e4e9f0")
        for k in range(hrows):
            lay.y += lh
            x = MARGIN_X
            for j, h in enumerate(head):
                if k < len(h):
                    lay.text(h[k], size, x=x + 0.03, weight="bold")
                x += widths[j]
        lay.y += 0.05

    total = cap_h + head_h + sum(heights)
    # keep a table whole when it fits on a page and little room is left here
    first = min(len(heights), MIN_TAIL_ROWS)
    if total > lay.room and _keep_whole(total, lay.room) and not after_heading:
        lay.new_page() if lay.y > MARGIN_TOP + 1e-9 else None
    else:
        lay.need(cap_h + head_h + sum(heights[:first]) + 0.02)
    lay.lines(cap, FONT["caption"], weight="bold")
    lay.y += 0.04
    header()
    i = 0
    shade = 0
    while i < len(cells):
        # rows that fit on this page
        k, h = i, 0.0
        while k < len(cells) and h + heights[k] + 0.02 <= lay.room:
            h += heights[k]
            k += 1
        if k == i:                              # not even one row: next page
            k = i + 1
        if k < len(cells):                      # a break: no tiny tail on the next page
            rest = len(cells) - k
            if rest < MIN_TAIL_ROWS and k - i > MIN_TAIL_ROWS:
                k = max(i + 1, len(cells) - MIN_TAIL_ROWS)
        marks = t.flagged or [False] * len(cells)
        for row, rh, fl in zip(cells[i:k], heights[i:k], marks[i:k]):
            if fl:
                lay.rect(MARGIN_X, lay.y + 0.02, sum(widths), rh, "#ffd9d9")
            elif shade % 2:
                lay.rect(MARGIN_X, lay.y + 0.02, sum(widths), rh, "#f4f6f8")
            shade += 1
            y0 = lay.y
            x = MARGIN_X
            for j, lines in enumerate(row):
                for m, s in enumerate(lines):
                    yy = y0 + (m + 1) * lh
                    if align[j] == "r":
                        lay.pages[-1].append(("rtext", (x + widths[j] - 0.04, yy, s, size)))
                    else:
                        lay.pages[-1].append(("text", (x + 0.03, yy, s, size, "normal",
                                                       "black", None)))
                x += widths[j]
            lay.y = y0 + rh
        i = k
        if i < len(cells):
            lay.new_page()
            lay.lines([f"Table {t.number} (continued)"], FONT["caption"], weight="bold")
            lay.y += 0.04
            header()
    lay.y += 0.16


def _figure_size(f: Fig):
    """``(w, h, caption lines, caption height)`` of figure ``f`` on the page [in]."""
    h_px, w_px = f.rgba.shape[:2]
    w = min(TEXT_W, w_px / float(HTML_DPI))
    h = w * h_px / w_px
    cap = _wrap(f"Figure {f.number}. {f.caption}", FONT["caption"])
    caph = len(cap) * _lh(FONT["caption"]) + 0.1
    avail = PAGE_H - MARGIN_TOP - MARGIN_BOTTOM - caph
    if h > avail:                       # taller than a page: shrink to fit
        w, h = w * avail / h, avail
    return w, h, cap, caph


def _figure(lay: _Layout, f: Fig):
    if f.rgba is None:
        return
    w, h, cap, caph = _figure_size(f)
    lay.need(h + caph)
    x = MARGIN_X + (TEXT_W - w) / 2
    lay.pages[-1].append(("image", (x, lay.y, w, h, f.rgba)))
    lay.y += h + 0.04
    lay.lines(cap, FONT["caption"])
    lay.y += 0.15


def _layout(doc: Document, anchors: list | None = None) -> tuple[list[list], dict]:
    """``(pages, {sid: page})``; ``anchors`` (a list), when given, gets one
    ``(section, page, baseline y [in from the top])`` per section heading, in order."""
    lay = _Layout()
    # page 1: title, subtitle, contents (page numbers filled in at draw time)
    lay.lines(_wrap(doc.title, FONT["h1"], bold=True), FONT["h1"], weight="bold")
    lay.y += 0.05
    lay.lines(_wrap(doc.subtitle, FONT["body"]), FONT["body"], color="#333333")
    lay.y += 0.15
    lay.lines(["Contents"], FONT["h2"], weight="bold")
    toc_y = []
    for s in doc.sections:
        lay.y += _lh(FONT["body"])
        toc_y.append((lay.y, s))
    lay.y += 0.25
    pages_of: dict[str, int] = {}
    for s in doc.sections:
        size = FONT["h1"] - 1 if s.level == 1 else FONT["h2"]
        if s.level == 1:   # every section on a page of its own (the first after the contents)
            lay.new_page()
        first = s.blocks[0] if s.blocks else None
        if isinstance(first, Fig) and first.rgba is not None:   # keep heading with figure
            _w, fh, _c, ch = _figure_size(first)
            lay.need(_lh(size) * 1.5 + 0.3 + fh + ch)
        elif isinstance(first, Table):                        # ... or with its table
            lay.need(min(_lh(size) * 1.5 + 0.3 + _table_start_height(first, lay.room),
                         PAGE_H - MARGIN_TOP - MARGIN_BOTTOM))
        else:
            lay.need(_lh(size) * 3)
        lay.y += 0.1
        head = _wrap(f"{s.number}  {s.title}", size, bold=True)
        lay.lines(head[:1], size, weight="bold", color="#112233")
        if anchors is not None:   # the bookmark opens at the heading's first line
            anchors.append((s, len(lay.pages), lay.y))
        lay.lines(head[1:], size, weight="bold", color="#112233")
        if s.level == 1:
            lay.rect(MARGIN_X, lay.y + 0.05, TEXT_W, 0.015, "#223344")
        lay.y += 0.14
        pages_of[s.sid] = len(lay.pages)
        for b in s.blocks:
            if isinstance(b, Para):
                if b.kind == "banner":
                    lay.need(0.45)
                    lay.rect(MARGIN_X, lay.y, TEXT_W, 0.36, "#b00020")
                    lay.y += 0.25
                    lay.pages[-1].append(("ctext", (PAGE_W / 2, lay.y, b.text, 12)))
                    lay.y += 0.2
                    continue
                size = FONT["small"] if b.kind == "mono" else FONT["body"]
                prefix = {"note": "Note: ", "warn": "Warning: "}.get(b.kind, "")
                color = {"warn": "#8a4b00", "note": "#1d3d5e"}.get(b.kind, "black")
                lay.lines(_wrap(prefix + b.text, size), size, color=color,
                          family="DejaVu Sans Mono" if b.kind == "mono" else None)
                lay.y += 0.08
            elif isinstance(b, Table):
                _table(lay, b, after_heading=b is first)
            elif isinstance(b, Fig):
                _figure(lay, b)
    # contents entries
    for y, s in toc_y:
        indent = 0.0 if s.level == 1 else 0.3
        label = f"{s.number}  {s.title}"
        lay.pages[0].append(("text", (MARGIN_X + indent, y, label, FONT["body"],
                                      "bold" if s.level == 1 else "normal", "black", None)))
        lay.pages[0].append(("rtext", (PAGE_W - MARGIN_X, y, str(pages_of.get(s.sid, "")),
                                       FONT["body"])))
    return lay.pages, pages_of


def render_pdf(doc: Document, path: Path) -> int:
    """Write ``path`` (atomically: a temporary file renamed); returns the number of pages.

    On any error the temporary file is removed and ``path`` is left as it was (absent or
    the previous report), never a partial PDF.
    """
    anchors: list = []
    pages, _ = _layout(doc, anchors)
    outline = _outline_entries(anchors)

    def write(tmp: Path) -> int:
        n = _write_pages(doc, pages, tmp)
        add_outline(tmp, outline, n)         # False (no outline) on an unexpected file
        return n
    return replace_atomically(path, write)


def _outline_entries(anchors: list) -> list[OutlineEntry]:
    """The bookmarks: "number title" per heading, the view opening a line above it."""
    out = []
    for s, page, y in anchors:
        size = FONT["h1"] - 1 if s.level == 1 else FONT["h2"]
        top = 72 * (PAGE_H - max(y - 1.5 * _lh(size), 0.0))
        out.append(OutlineEntry(f"{s.number} {s.title}", s.level, page, round(top, 2)))
    return out


def _write_pages(doc: Document, pages: list, path: Path) -> int:
    from matplotlib.backends.backend_pdf import PdfPages

    n = len(pages)
    with matplotlib.rc_context({"pdf.compression": 6}):
        with PdfPages(path, metadata={"Title": doc.title, "Creator": "mcloads report",
                                      "Subject": doc.subtitle[:200]}) as pdf:
            for k, ops in enumerate(pages, start=1):
                fig = Figure(figsize=(PAGE_W, PAGE_H))
                FigureCanvasAgg(fig)
                texts = []  # (x, y [in from the top], string, size, weight, color, family, ha)
                for kind, a in ops:
                    if kind == "text":
                        x, y, s, size, weight, color, family = a
                        texts.append((x, y, s, size, weight, color, family, "left"))
                    elif kind == "rtext":
                        x, y, s, size = a
                        texts.append((x, y, s, size, "normal", None, None, "right"))
                    elif kind == "ctext":
                        x, y, s, size = a
                        texts.append((x, y, s, size, "bold", "white", None, "center"))
                    elif kind == "rect":
                        x, y, w, h, color = a
                        fig.patches.append(matplotlib.patches.Rectangle(
                            (x / PAGE_W, _figure_y(y + h)), w / PAGE_W, h / PAGE_H,
                            transform=fig.transFigure, color=color, lw=0, zorder=-1))
                    elif kind == "image":
                        x, y, w, h, rgba = a
                        ax = fig.add_axes((x / PAGE_W, _figure_y(y + h), w / PAGE_W, h / PAGE_H))
                        ax.imshow(rgba, interpolation="none")  # embedded as drawn (no resampling)
                        ax.set_axis_off()
                texts.append((PAGE_W / 2, PAGE_H - 0.4, f"{doc.footer}  —  page {k} of {n}",
                              6.5, "normal", "#555555", None, "center"))
                fig.add_artist(_PageText(texts))
                pdf.savefig(fig)
                discard(fig)
    return n


def _figure_y(y: float) -> float:
    """A page position ``y`` [in from the top] as a figure fraction from the bottom."""
    return 1.0 - y / PAGE_H


class _PageText(matplotlib.artist.Artist):
    """Every string of one page as one artist: one ``draw_text`` call per string, at its
    baseline, aligned left, right or centred; the calls ``Figure.text(..., va="baseline",
    parse_math=False)`` makes for one line of text, without a Text object and its layout
    per string (which was most of the PDF's time). A string with a line break, which a
    Text would set on several lines, is drawn as a Text."""

    zorder = 3  # where Figure.text puts its strings: above the rectangles and images

    def __init__(self, texts):
        super().__init__()
        self._texts = texts

    def draw(self, renderer):
        if not self.get_visible():
            return
        from matplotlib.colors import to_rgba
        from matplotlib.font_manager import FontProperties

        fig = self.get_figure(root=True)
        trans = fig.transFigure
        props: dict = {}
        gc = renderer.new_gc()
        gc.set_antialiased(matplotlib.rcParams["text.antialiased"])
        for x, y, s, size, weight, color, family, ha in self._texts:
            if not s:
                continue
            if "\n" in s:
                t = matplotlib.text.Text(x / PAGE_W, _figure_y(y), s, fontsize=size,
                                         weight=weight, va="baseline", ha=ha,
                                         parse_math=False, transform=trans,
                                         **({"family": family} if family else {}),
                                         **({"color": color} if color else {}))
                t.set_figure(fig)
                t.draw(renderer)
                continue
            key = (size, weight, family)
            prop = props.get(key)
            if prop is None:
                prop = props[key] = FontProperties(
                    **({"family": family} if family else {}), size=size, weight=weight)
            px, py = trans.transform((x / PAGE_W, _figure_y(y)))
            if ha != "left":
                w = renderer.get_text_width_height_descent(s, prop, ismath=False)[0]
                px -= w if ha == "right" else w / 2
            gc.set_foreground(to_rgba(color or matplotlib.rcParams["text.color"]), isRGBA=True)
            renderer.draw_text(gc, px, py, s, prop, 0.0, ismath=False)
        gc.restore()
