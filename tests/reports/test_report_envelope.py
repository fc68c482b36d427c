"""Envelopes along station: the line follows the main load path, branches are markers."""

from __future__ import annotations

import numpy as np
import pandas as pd

from mcloads.reports import figures as F

# main stack 1-2-3-4-5-6 (stations 0..500), a branch 3-9, 3-10 whose stations (250, 350) lie
# inside the main stack's range, as the engine section / spacecraft branches do
STATION = {"1": 0.0, "2": 100.0, "3": 200.0, "4": 300.0, "5": 400.0, "6": 500.0,
           "9": 250.0,
           "10": 350.0}
ELEMENTS = [("1", "2"), ("2", "3"), ("3", "4"), ("4", "5"), ("5", "6"),
            ("3", "9"), ("3", "10")]
MAIN = {0.0, 100.0, 200.0, 300.0, 400.0, 500.0}


def _items(with_meta: bool = True) -> pd.DataFrame:
    rows = []
    for a, b in ELEMENTS:
        for n in (a, b):
            big = 5.0 if a == "3" and b != "4" else 1.0     # branch items far off the stack
            rows.append({"item": f"M_{a}-{b}_at{n}", "quantity": "moment",
                         "plane": "pitch", "part": "total", "unit": "lbf-in",
                         "node": n, "element": f"{a}-{b}", "station": STATION[n],
                         "max": big * (1 + STATION[n] / 100), "min": -big,
                         "mean_max": 0.5, "mean_min": -0.5,
                         "design_max": big * 2, "design_min": -big * 2})
    df = pd.DataFrame(rows)
    return df if with_meta else df.drop(columns=["node", "element"])


def _lines(fig):
    ax = fig.axes[0]
    zero = [ln for ln in ax.get_lines() if list(ln.get_xdata()) == [0, 1]
            and set(ln.get_ydata()) == {0}]                           # the axhline(0)
    joined = [ln for ln in ax.get_lines() if ln.get_linestyle() not in ("None", "none", "")
              and ln not in zero and ln.get_label() != "branch items"]
    marks = [ln for ln in ax.get_lines() if ln.get_label() == "branch items"]
    return joined, marks


def test_envelope_line_only_through_main_path():
    s = _items()
    fig = F.envelope(s, "moment", "pitch", "lbf-in", F.beam_elements(s))
    joined, marks = _lines(fig)
    assert len(joined) >= 6                       # design, max, mean on both sides
    for ln in joined:
        x = np.asarray(ln.get_xdata(), float)
        assert set(x) <= MAIN and set(x) == MAIN
        assert np.all(np.diff(x) >= 0)            # path order, nose first, no zig-zag
    assert len(marks) == 1 and marks[0].get_marker() == "x"
    assert set(np.asarray(marks[0].get_xdata(), float)) == {200.0, 250.0, 350.0}
    # the legend sits below the axes (a figure legend: an envelope fills its axes)
    assert "branch items" in [t.get_text() for t in fig.legends[0].get_texts()]
    # each element end is its own point: 5 elements x 2 ends on the line
    line, branch = F.envelope_split(s, F.beam_elements(s))
    assert len(line) == 10 and len(branch) == 4
    assert set(branch["item"]) == {"M_3-9_at3", "M_3-9_at9", "M_3-10_at3", "M_3-10_at10"}


def test_envelope_elements_from_item_names_and_fallback():
    # no element/node columns: the ends come from the item names X_a-b_atN
    fig = F.envelope(_items(with_meta=False), "moment", "pitch", "lbf-in")
    joined, marks = _lines(fig)
    assert joined and all(set(np.asarray(ln.get_xdata(), float)) == MAIN for ln in joined)
    assert len(marks) == 1
    # no chain at all (unstructured names): the per-station worst-item envelope
    s = _items(with_meta=False).assign(item=lambda d: [f"I{k}" for k in range(len(d))])
    fig = F.envelope(s, "moment", "pitch", "lbf-in")
    joined, marks = _lines(fig)
    assert not marks
    assert set(np.asarray(joined[0].get_xdata(), float)) == set(STATION.values())
