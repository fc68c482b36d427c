"""The PDF's strings are drawn by one artist per page (``reports.pdf._PageText``): the same
``draw_text`` calls (position, string, font, colour) that ``Figure.text(..., va="baseline",
parse_math=False)`` makes for each of them, which the page writer used before."""

import io

import pytest
from matplotlib.backends.backend_pdf import PdfPages, RendererPdf

from mcloads.reports import pdf as P
from mcloads.reports.figures import Figure, FigureCanvasAgg

# (x, y from the top [in], string, size, weight, colour, family, ha): every kind of string
# the layout emits (text, rtext, ctext), bold and monospace faces, colours, non-ASCII and
# strings that look like mathtext
TEXTS = [
    (0.7, 0.9, "Load report: Atlas/Centaur — 1966", 15, "bold", None, None, "left"),
    (0.7, 1.3, "Sta 412 (atlas_centaur), P99.865/90 ≤ design", 8.5, "normal", "#333333",
     None, "left"),
    (0.73, 2.0, "M_21-22_at21:res  $x$ 50% {a}", 6.8, "normal", "#c0392b", "monospace",
     "left"),
    (7.8, 2.0, "-1.234e+06", 6.8, "normal", None, None, "right"),
    (7.8, 2.2, "455,200", 6.8, "bold", None, None, "right"),
    (4.25, 3.0, "SMOKE RUN — not for design use", 12, "bold", "white", None, "center"),
    (4.25, 10.6, "mcloads load report — x  —  page 3 of 61", 6.5, "normal", "#555555",
     None, "center"),
    (0.7, 4.0, "", 8.5, "normal", None, None, "left"),
]


def _calls(draw, monkeypatch):
    """The ``draw_text`` calls of one PDF page drawn by ``draw(fig)``."""
    calls = []
    original = RendererPdf.draw_text

    def record(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        calls.append((round(x, 9), round(y, 9), s, prop.get_size_in_points(),
                      prop.get_weight(), tuple(prop.get_family()), tuple(gc.get_rgb()),
                      angle, ismath))
        return original(self, gc, x, y, s, prop, angle, ismath=ismath, mtext=mtext)

    monkeypatch.setattr(RendererPdf, "draw_text", record)
    fig = Figure(figsize=(P.PAGE_W, P.PAGE_H))
    FigureCanvasAgg(fig)
    draw(fig)
    with PdfPages(io.BytesIO()) as pdf:
        pdf.savefig(fig)
    monkeypatch.setattr(RendererPdf, "draw_text", original)
    return calls


def _as_figure_text(fig):
    for x, y, s, size, weight, color, family, ha in TEXTS:
        kw = {"family": family} if family else {}
        if color:
            kw["color"] = color
        fig.text(x / P.PAGE_W, 1.0 - y / P.PAGE_H, s, fontsize=size, weight=weight,
                 va="baseline", ha=ha, parse_math=False, **kw)


def test_page_text_makes_the_calls_of_figure_text(monkeypatch):
    want = _calls(_as_figure_text, monkeypatch)
    got = _calls(lambda fig: fig.add_artist(P._PageText(TEXTS)), monkeypatch)
    assert len(want) == len(TEXTS) - 1          # the empty string draws nothing
    assert got == want


def test_a_string_with_a_line_break_is_set_on_lines(monkeypatch):
    two = [(1.0, 2.0, "first line\nsecond line", 8.5, "normal", None, None, "left")]
    got = _calls(lambda fig: fig.add_artist(P._PageText(two)), monkeypatch)
    assert [c[2] for c in got] == ["first line", "second line"]
    assert got[0][1] > got[1][1]                # the second line below the first
    assert got[0][0] == pytest.approx(1.0 * 72)
