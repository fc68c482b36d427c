"""A small document model rendered twice: to HTML (html.py) and to PDF (pdf.py).

All text is plain text; each renderer escapes it for its medium. Figures carry their
rendered pixels (PNG for HTML, RGBA for PDF) so each is drawn only once per medium.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Para:
    text: str
    kind: str = "p"          # p | note | warn | banner | mono


@dataclass
class Table:
    caption: str
    columns: list[str]
    rows: list[list[str]]
    align: list[str] | None = None     # 'l' or 'r' per column
    number: int = 0
    widths: list[float] | None = None  # relative widths for the PDF (optional)
    flagged: list[bool] | None = None  # rows drawn highlighted (a flagged design value)


@dataclass
class Fig:
    caption: str
    png: bytes | None
    rgba: np.ndarray | None
    number: int = 0


@dataclass
class Section:
    sid: str
    number: str
    title: str
    level: int = 1
    blocks: list = field(default_factory=list)


@dataclass
class Document:
    title: str
    subtitle: str
    sections: list[Section] = field(default_factory=list)
    footer: str = ""
    draw_figures: bool = True  # False: figures become notes (a text-only report)
    drawer: object = None      # a reports.drawing.FigureDrawer while the figures are drawn
    _tables: int = 0
    _figs: int = 0
    _top: int = 0
    _sub: int = 0

    def section(self, sid: str, title: str) -> Section:
        self._top += 1
        self._sub = 0
        s = Section(sid, str(self._top), title, 1)
        self.sections.append(s)
        return s

    def subsection(self, sid: str, title: str) -> Section:
        self._sub += 1
        s = Section(sid, f"{self._top}.{self._sub}", title, 2)
        self.sections.append(s)
        return s

    def table(self, sec: Section, caption, columns, rows, align=None, widths=None,
              flagged=None) -> Table:
        self._tables += 1
        t = Table(caption, list(columns), [[str(c) for c in r] for r in rows], align,
                  self._tables, widths, list(flagged) if flagged is not None else None)
        sec.blocks.append(t)
        return t

    def figure(self, sec: Section, caption: str, png, rgba) -> Fig:
        self._figs += 1
        f = Fig(caption, png, rgba, self._figs)
        sec.blocks.append(f)
        return f

    @property
    def n_figures(self) -> int:
        return self._figs
