"""What the report's figures drew, for the rendering tests (tests/reports/test_rendering.py).

:func:`probing` wraps ``mcloads.reports.figures.render`` (the one place a report figure
is drawn) for the duration of a report build. Each figure is drawn by the report's own
``render``, with the report's layout and dpi; just before ``render`` empties it, a
:class:`FigureSnapshot` is taken: the window extent of every text artist that was actually
drawn (a patched ``Text.draw`` records them, so tick labels outside the view, hidden axes
and empty strings are not counted), the axes' boxes, the legends' boxes and the plotted
data of each axes in display coordinates (pixels, origin bottom left). The figure-making
function is recorded too (``kind``: ``envelope``, ``design_envelopes``, ...).
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import os
from dataclasses import dataclass, field

import numpy as np

Box = tuple  # (x0, y0, x1, y1) in display pixels


@dataclass
class TextBox:
    text: str
    box: Box
    owner: int          # index into FigureSnapshot.axes; -1: the figure itself
    role: str           # title | xlabel | ylabel | tick | legend | suptitle | text
    axis: str = ""      # tick labels: "x" or "y"
    rotation: float = 0.0   # degrees
    size: tuple = ()    # (width, height) px of the unrotated text box


@dataclass
class DataArtist:
    what: str           # e.g. "Line2D 'design bound'"
    xy: np.ndarray      # (n, 2) display coordinates
    joined: bool        # consecutive points joined by segments (a line, a patch edge)
    filled: bool        # a closed, filled region (fill_between, bars)
    pad: float          # marker radius [px] around each point


@dataclass
class LegendBox:
    owner: int          # axes index; -1: a figure legend
    box: Box


@dataclass
class FigureSnapshot:
    number: int                       # 1-based order of drawing (the report's numbering)
    kind: str                         # the reports.figures function that made it
    size: tuple                       # (width, height) px
    axes: list                        # Box per visible axes, in fig.axes order
    axes_kind: list                   # "axes" | "colorbar" per entry of axes
    texts: list = field(default_factory=list)
    legends: list = field(default_factory=list)
    data: dict = field(default_factory=dict)   # axes index -> [DataArtist]

    def label(self) -> str:
        return f"figure {self.number} ({self.kind})"


def _box(bb) -> Box:
    return (float(bb.x0), float(bb.y0), float(bb.x1), float(bb.y1))


def _no_line(ls) -> bool:
    return ls in (None, "None", "none", "", " ")


def _data_of(ax, dpi: float) -> list[DataArtist]:
    out = []
    for ln in ax.lines:
        if not ln.get_visible():
            continue
        xy = ln.get_transform().transform(np.asarray(ln.get_xydata(), float))
        mk = ln.get_marker()
        pad = 0.0 if _no_line(mk) else float(ln.get_markersize()) * dpi / 72.0 / 2.0
        out.append(DataArtist(f"Line2D {ln.get_label()!r}", xy,
                              joined=not _no_line(ln.get_linestyle()), filled=False,
                              pad=pad))
    for p in ax.patches:
        if not p.get_visible():
            continue
        xy = p.get_transform().transform(p.get_path().vertices)
        out.append(DataArtist(f"{type(p).__name__} {p.get_label()!r}", xy, joined=True,
                              filled=bool(p.get_fill()), pad=0.0))
    for c in ax.collections:
        if not c.get_visible():
            continue
        offs = np.asarray(c.get_offsets(), float)
        paths = c.get_paths()
        if len(offs) > 1 or (len(offs) == 1 and len(paths) <= 1 and offs.any()):
            xy = c.get_offset_transform().transform(offs)     # scatter-like markers
            out.append(DataArtist(f"{type(c).__name__} (points)", xy, joined=False,
                                  filled=False, pad=3.0))
            continue
        for path in paths:
            xy = c.get_transform().transform(path.vertices)
            out.append(DataArtist(f"{type(c).__name__} {c.get_label()!r}", xy, joined=True,
                                  filled=True, pad=0.0))
    for im in ax.images:
        if im.get_visible():
            b = im.get_window_extent()
            xy = np.array([[b.x0, b.y0], [b.x1, b.y0], [b.x1, b.y1], [b.x0, b.y1],
                           [b.x0, b.y0]])
            out.append(DataArtist("image", xy, joined=True, filled=True, pad=0.0))
    return out


def _roles(fig) -> dict:
    """id(text artist) -> (owner axes index, role) for every text the figure holds."""
    roles: dict = {}
    for i, ax in enumerate(fig.axes):
        named = {id(ax.title): "title", id(ax._left_title): "title",
                 id(ax._right_title): "title", id(ax.xaxis.label): "xlabel",
                 id(ax.yaxis.label): "ylabel",
                 id(ax.xaxis.offsetText): "tick", id(ax.yaxis.offsetText): "tick"}
        axis_of = {}
        for name, axis in (("x", ax.xaxis), ("y", ax.yaxis)):
            for t in axis.get_majorticklabels() + axis.get_minorticklabels():
                named[id(t)] = "tick"
                axis_of[id(t)] = name
        leg = ax.get_legend()
        if leg is not None:
            for t in leg.get_texts() + [leg.get_title()]:
                named[id(t)] = "legend"
        from matplotlib.text import Text
        for t in ax.findobj(Text):
            roles.setdefault(id(t), (i, named.get(id(t), "text"), axis_of.get(id(t), "")))
    sup = getattr(fig, "_suptitle", None)
    for leg in fig.legends:
        for t in leg.get_texts() + [leg.get_title()]:
            roles.setdefault(id(t), (-1, "legend", ""))
    for t in fig.texts:
        roles.setdefault(id(t), (-1, "suptitle" if t is sup else "text", ""))
    if sup is not None:
        roles.setdefault(id(sup), (-1, "suptitle", ""))
    return roles


def snapshot(fig, drawn: list, number: int, kind: str) -> FigureSnapshot:
    """A :class:`FigureSnapshot` of ``fig`` just drawn; ``drawn``: ``[(text, box,
    (w, h) unrotated)]``."""
    roles = _roles(fig)
    index = {}
    axes, kinds = [], []
    for i, ax in enumerate(fig.axes):
        if ax.get_visible():
            index[i] = len(axes)
            axes.append(_box(ax.bbox))
            kinds.append("colorbar" if hasattr(ax, "_colorbar") else "axes")
    snap = FigureSnapshot(number, kind, (float(fig.bbox.width), float(fig.bbox.height)),
                          axes, kinds)
    for t, box, size in drawn:
        owner, role, axis = roles.get(id(t), (-1, "text", ""))
        if owner >= 0:
            if owner not in index:
                continue
            owner = index[owner]
        snap.texts.append(TextBox(t.get_text(), box, owner, role, axis,
                                  float(t.get_rotation()), size))
    dpi = float(fig.dpi)
    for i, ax in enumerate(fig.axes):
        if i not in index:
            continue
        snap.data[index[i]] = _data_of(ax, dpi)
        leg = ax.get_legend()
        if leg is not None and leg.get_visible():
            snap.legends.append(LegendBox(index[i], _box(leg.get_window_extent())))
    for leg in fig.legends:
        if leg.get_visible():
            snap.legends.append(LegendBox(-1, _box(leg.get_window_extent())))
    return snap


def _text_size(t, renderer) -> tuple:
    """(width, height) px of a text's unrotated box (matplotlib's private layout: () when
    it is not available, and the checks fall back to the window extent)."""
    try:
        _bbox, _lines, (_xy, (w, h)) = t._get_layout(renderer)
        return (float(w), float(h))
    except (AttributeError, TypeError, ValueError):
        return ()


def _figure_functions(F) -> list[str]:
    """Names of the public functions of reports.figures that return a Figure."""
    out = []
    for name, f in vars(F).items():
        if name.startswith("_") or name.startswith("new_") or not inspect.isfunction(f):
            continue
        if f.__module__ == F.__name__ and "Figure" in str(
                inspect.signature(f).return_annotation):
            out.append(name)
    return out


@contextlib.contextmanager
def probing():
    """Within the block every figure the report renders is recorded; yields the list of
    :class:`FigureSnapshot` (in drawing order, so figure k is ``snaps[k - 1]``)."""
    from matplotlib.text import Text

    from mcloads.reports import figures as F

    snaps: list[FigureSnapshot] = []
    saved = {"render": F.render, "discard": F.discard, "Text.draw": Text.draw}
    drawn: list = []

    def text_draw(self, renderer):
        saved["Text.draw"](self, renderer)
        if self.get_visible() and self.get_text().strip():
            drawn.append((self, _box(self.get_window_extent(renderer)),
                          _text_size(self, renderer)))

    def tagging(name, f):
        @functools.wraps(f)
        def wrapper(*a, **kw):
            fig = f(*a, **kw)
            if fig is not None and not hasattr(fig, "_probe_kind"):
                fig._probe_kind = name
            return fig
        return wrapper

    def render(fig, html, pdf):
        drawn.clear()
        number = len(snaps) + 1
        kind = getattr(fig, "_probe_kind", "?")

        def discard(f):          # render empties the figure right after drawing it
            if f is fig:
                snaps.append(snapshot(fig, list(drawn), number, kind))
            return saved["discard"](f)

        F.discard = discard
        Text.draw = text_draw
        try:
            return saved["render"](fig, html, pdf)
        finally:
            Text.draw = saved["Text.draw"]
            F.discard = saved["discard"]

    names = _figure_functions(F)
    for n in names:
        saved[n] = getattr(F, n)
        setattr(F, n, tagging(n, saved[n]))
    F.render = render
    # every figure drawn in this process, in figure order (no drawing helper process,
    # reports.drawing: the probe sees only what this process draws)
    workers = os.environ.get("MCLOADS_REPORT_WORKERS")
    os.environ["MCLOADS_REPORT_WORKERS"] = "0"
    try:
        yield snaps
    finally:
        F.render = saved["render"]
        Text.draw = saved["Text.draw"]
        for n in names:
            setattr(F, n, saved[n])
        if workers is None:
            os.environ.pop("MCLOADS_REPORT_WORKERS", None)
        else:
            os.environ["MCLOADS_REPORT_WORKERS"] = workers
