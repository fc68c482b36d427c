"""Envelopes along station: the line follows the main load path, each branch its own line."""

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
    """(main-path lines, "other items" markers, branch lines) of an envelope figure."""
    ax = fig.axes[0]
    zero = [ln for ln in ax.get_lines() if list(ln.get_xdata()) == [0, 1]
            and set(ln.get_ydata()) == {0}]                           # the axhline(0)
    marks = [ln for ln in ax.get_lines() if ln.get_label() == "other items"]
    branches = [ln for ln in ax.get_lines() if ln.get_gid() == "branch"]
    joined = [ln for ln in ax.get_lines() if ln.get_linestyle() not in ("None", "none", "")
              and ln not in zero and ln not in marks and ln not in branches]
    return joined, marks, branches


def test_envelope_line_through_main_path_and_branches_as_lines():
    s = _items()
    fig = F.envelope(s, "moment", "pitch", "lbf-in", F.beam_elements(s))
    joined, marks, branches = _lines(fig)
    assert len(joined) >= 6                       # design, max, mean on both sides
    for ln in joined:
        x = np.asarray(ln.get_xdata(), float)
        assert set(x) <= MAIN and set(x) == MAIN
        assert np.all(np.diff(x) >= 0)            # path order, nose first, no zig-zag
    assert not marks                              # every item is on an element chain
    # each branch (3-9, 3-10) its own line from the junction out, max and min sides
    got = sorted(tuple(np.asarray(ln.get_xdata(), float)) for ln in branches)
    assert got == [(200.0, 250.0), (200.0, 250.0), (200.0, 350.0), (200.0, 350.0)]
    tops = sorted(max(ln.get_ydata()) for ln in branches)
    assert tops[-1] == 5.0 * (1 + 350 / 100)      # the branch's own max, not the stack's
    # the legend sits below the axes (a figure legend: an envelope fills its axes)
    assert "branch: max/min over cases" in [t.get_text() for t in fig.legends[0].get_texts()]
    # each element end is its own point: 5 elements x 2 ends on the line
    line, branch = F.envelope_split(s, F.beam_elements(s))
    assert len(line) == 10 and len(branch) == 4
    assert set(branch["item"]) == {"M_3-9_at3", "M_3-9_at9", "M_3-10_at3", "M_3-10_at10"}


def test_envelope_elements_from_item_names_and_fallback():
    # no element/node columns: the ends come from the item names X_a-b_atN
    fig = F.envelope(_items(with_meta=False), "moment", "pitch", "lbf-in")
    joined, marks, branches = _lines(fig)
    assert joined and all(set(np.asarray(ln.get_xdata(), float)) == MAIN for ln in joined)
    assert len(branches) == 4 and not marks
    # no chain at all (unstructured names): the per-station worst-item envelope
    s = _items(with_meta=False).assign(item=lambda d: [f"I{k}" for k in range(len(d))])
    fig = F.envelope(s, "moment", "pitch", "lbf-in")
    joined, marks, branches = _lines(fig)
    assert not marks and not branches
    assert set(np.asarray(joined[0].get_xdata(), float)) == set(STATION.values())


def test_branch_chains_split_at_junctions():
    """A chain never runs through a drawn node: two branches at one junction are two
    lines; a sub-branch starts where its branch was drawn; every element is drawn once."""
    E = [("1", "2"), ("2", "3"), ("3", "4"), ("4", "5"), ("5", "6"), ("3", "9"), ("3", "10"),
         ("9", "11"), ("11", "12"), ("9", "13")]
    main = F._main_path(E, {n for e in E for n in e})
    chains = F.branch_chains(E, main)
    drawn = [frozenset(e) for c in [main] + chains for e in zip(c[:-1], c[1:])]
    assert sorted(drawn, key=sorted) == sorted({frozenset(e) for e in E}, key=sorted)
    assert len(drawn) == len(set(drawn))
    for c in chains:
        assert c[0] in set(main) | {n for d in chains[:chains.index(c)] for n in d}
        assert not set(c[1:]) & set(main)
