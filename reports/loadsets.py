"""Concurrent interface load sets: every load of an interface at the instant of each
headline design row's observed extreme, from that case's governing-rerun history.

The report shows them after each interface's design table (:mod:`.build`); the same rows
go to ``DIR/concurrent_loads.csv`` at full precision (:func:`write_concurrent_csv`): the
load sets a stress check combines, for the hand-off to stress.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pandas as pd

from . import interfaces as I
from .atomic import write_atomic
from .data import FILES, CampaignData
from .fmt import unit_label


CONCURRENT_KINDS = ("P", "V", "M", "V_res", "M_res", "PEQ_comp", "PEQ_tens", "N")
"""The interface loads a concurrent load set shows (per-plane V and M: one column each;
of the load factors the axial one, whose table column stays readable in the PDF)."""
KIND_SHORT = {"P": "P", "V": "V", "M": "M", "V_res": "V res", "M_res": "M res",
              "PEQ_comp": "PEQ comp", "PEQ_tens": "PEQ tens", "N": "N"}
"""Column headings of those loads (with the plane and the unit)."""


def concurrent_rows(data: CampaignData, summary: pd.DataFrame, name: str):
    """The load sets of interface ``name``'s headline rows (P compression and tension,
    resultant V and M, PEQ): every load of the interface at the instant of the row's
    observed extreme, read from that case's governing-rerun history.

    Returns ``(columns, rows, missing, mismatched)``: ``columns`` the value columns'
    ``(item, header)``; ``rows`` ``(load text, item, side ("max"/"min"), side text, case,
    time, {item: value})`` for the rows whose history holds that instant; ``missing`` the
    cases without one; ``mismatched`` ``(item, case, history value, observed extreme)``
    where the history does not reproduce the extreme it should (a rerun that differs from
    the campaign).
    """
    d = I.interface_items(summary, name)
    plane = d["plane"].fillna("").astype(str) if "plane" in d.columns else pd.Series("", d.index)
    comp = d[d["kind"].isin(CONCURRENT_KINDS) & ((d["kind"] != "N") | (plane == "axial"))]
    columns = []
    for _, r in comp.iterrows():
        head = KIND_SHORT[r["kind"]]
        plane = str(r.get("plane", "") or "")
        if r["kind"] in ("V", "M") and plane and plane != "axial":
            head += f" {plane}"
        columns.append((str(r["item"]), f"{head} {unit_label(r.get('unit'))}"))
    rows, missing, mismatched = [], [], []
    items = [c for c, _ in columns]
    for _, r in d[d["kind"].isin(I.HEADLINE)].iterrows():
        for side in I.sides_of(r["kind"], r):
            case, t = r.get(f"{side}_case"), r.get(f"t_{side}")
            if pd.isna(case) or pd.isna(t):
                continue
            got = data.history_at(int(case), items, float(t))
            if got is None or str(r["item"]) not in got:
                missing.append(int(case))
                continue
            if got[str(r["item"])] != float(r.get(side)):
                mismatched.append((str(r["item"]), int(case), got[str(r["item"])],
                                   float(r.get(side))))
            rows.append((I.load_text(r["kind"], r, side), str(r["item"]), side,
                         I.side_text(r["kind"], side, r), int(case), float(t), got))
    return columns, rows, sorted(set(missing)), mismatched


CSV_FIXED = ("campaign", "smoke_run", "config_hash", "n_cases", "interface",
             "interface_label", "load", "side", "governing_item", "design_value",
             "design_unit", "design_basis", "case_id", "time [s]", "reproduces_extreme")
"""The leading columns of ``concurrent_loads.csv``: what campaign (a smoke run says so on
every row: not for design use), then the set's headline row with its design value (unit
and basis: statistics.parquet ``design_{side}``, ``design_basis_{side}``) and the case and
instant of its observed extreme; the load columns follow ("P [lbf]",
"M res [lbf-in]", ...: heading and unit of each, the union over the interfaces in their
first interface's order; empty where an interface has no such load)."""


def concurrent_csv_rows(data: CampaignData, summary: pd.DataFrame, titles: dict):
    """``(header, rows)`` of ``concurrent_loads.csv`` for the interfaces ``titles`` (name ->
    label) that have a load set (two loads or more, a transient event): one row per
    headline row whose governing history holds its instant. ``reproduces_extreme`` is
    False where the history's governing value is not the observed extreme (a rerun that
    differs from the campaign: the report says not to use the row)."""
    if data.steady_state():
        return list(CSV_FIXED), []
    loads: list[str] = []
    out = []
    by_item = summary.drop_duplicates("item").set_index("item")
    st = data.statistics_meta or {}
    campaign = (data.name, bool(data.smoke), str(data.record.get("config_hash", "")),
            st.get("n_cases", ""))
    for name, title in titles.items():
        columns, rows, _missing, mismatched = concurrent_rows(data, summary, name)
        if len(columns) < 2:
            continue
        bad = {(item, case) for item, case, _v, _x in mismatched}
        for _, head in columns:
            if head not in loads:
                loads.append(head)
        for load, item, side, side_name, case, t, got in rows:
            values = {h: got[c] for c, h in columns if c in got}
            row = by_item.loc[item]
            design = (_value(row.get(f"design_{side}")), str(row.get("unit") or ""),
                      str(row.get(f"design_basis_{side}") or ""))
            out.append((campaign + (name, title, load, side_name, item) + design
                        + (case, t, (item, case) not in bad), values))
    header = list(CSV_FIXED) + loads
    return header, [list(fixed) + [v.get(h, "") for h in loads] for fixed, v in out]


def _value(x):
    """A float cell, "" when missing or not finite."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return ""
    return v if v == v and abs(v) != float("inf") else ""


FORMULA_START = ("=", "+", "-", "@", "\t", "\r")
"""A text cell starting with one of these would be a formula in a spreadsheet."""


def _text_cell(v):
    """A text cell as written: user text (interface labels, the campaign name) that a
    spreadsheet would run as a formula gets a leading apostrophe (OWASP's CSV-injection
    rule); numbers, booleans and other text as they are."""
    if isinstance(v, str) and v.startswith(FORMULA_START):
        return "'" + v
    return v


def write_concurrent_csv(out_dir, data: CampaignData, summary: pd.DataFrame,
                         titles: dict) -> Path | None:
    """Write ``out_dir/concurrent_loads.csv`` (atomically) and return its path; None, with
    any earlier file of that name removed (it would disagree with the report), when no
    interface has a load set. Values are the doubles of the histories, written with
    Python's shortest round-trip repr (reading the file back gives the same bits); text
    that a spreadsheet would take for a formula is quoted (:func:`_text_cell`)."""
    path = Path(out_dir) / FILES["concurrent"]
    header, rows = concurrent_csv_rows(data, summary, titles)
    if not rows:
        path.unlink(missing_ok=True)
        return None
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([repr(float(v)) if isinstance(v, float) else _text_cell(v) for v in r])
    write_atomic(path, buf.getvalue().encode("utf-8"))
    return path
