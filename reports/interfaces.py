"""Which items the report leads with: the interfaces' design loads, then distinct internal
items (issue 12). Pure table logic on :meth:`CampaignData.item_summary`; no drawing.

Every column used here is optional (older campaign directories lack them):
``interface``, ``label``, ``direction_deg`` (items.parquet), ``zero``, ``duplicate_of``,
``design_basis_*``, ``design_flag_*`` (statistics.parquet). Without ``interface`` there
are no interface items and the report behaves as before.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from .fmt import ordered_quantities, quantity_label

BEYOND = "beyond-10x"
_DIR = re.compile(r":dir\d+$")

# the row kinds of an interface block, in table order: (key, text); sides per kind below
KIND_ORDER = ["P", "V_res", "M_res", "PEQ_comp", "PEQ_tens", "PEQ", "V", "M", "N", "N_lat",
              "other"]
KIND_TEXT = {"P": "Axial force P", "V_res": "Resultant shear V", "M_res": "Resultant moment M",
             "PEQ_comp": "Equivalent axial load PEQ", "PEQ_tens": "Equivalent axial load PEQ",
             "PEQ": "Equivalent axial load PEQ", "V": "Shear V", "M": "Bending moment M",
             "N": "Axial load factor N", "N_lat": "Lateral load factor N", "other": ""}
HEADLINE = ("P", "V_res", "M_res", "PEQ_comp", "PEQ_tens")


def _col(s: pd.DataFrame, c: str, default="") -> pd.Series:
    if c in s.columns:
        return s[c]
    return pd.Series(default, index=s.index)


def is_directional(s: pd.DataFrame) -> pd.Series:
    """``:dirNNN`` items (items.parquet ``direction_deg`` finite, or the name)."""
    d = pd.to_numeric(_col(s, "direction_deg", np.nan), errors="coerce")
    return d.notna() | _col(s, "item").astype(str).str.contains(_DIR)


def is_zero(s: pd.DataFrame) -> pd.Series:
    return _col(s, "zero", False).fillna(False).astype(bool)


def duplicate_of(s: pd.DataFrame) -> pd.Series:
    return _col(s, "duplicate_of").fillna("").astype(str).str.strip()


def distinct(s: pd.DataFrame) -> pd.DataFrame:
    """Items shown in per-item tables: not numerically zero, not a duplicate, not a
    directional ``:dirNNN`` item (those are in the design envelopes)."""
    keep = ~is_zero(s) & (duplicate_of(s) == "") & ~is_directional(s)
    return s[keep.to_numpy(bool)]


def folded(s: pd.DataFrame) -> tuple[list[str], list[tuple[str, str]]]:
    """``(zero items, [(duplicate, item it duplicates)])`` in the summary's order."""
    z = s[is_zero(s).to_numpy(bool)]["item"].astype(str).tolist()
    d = duplicate_of(s)
    dup = s[(d != "").to_numpy(bool)]
    return z, list(zip(dup["item"].astype(str), d[d != ""]))


def interface_of(s: pd.DataFrame) -> pd.Series:
    return _col(s, "interface").fillna("").astype(str).str.strip()


def interface_names(s: pd.DataFrame) -> list[str]:
    """Interface names from the vehicle's base up (highest station first, stations grow
    aft from the nose), then in the order of their first item."""
    v = interface_of(s)
    names = list(dict.fromkeys(x for x in v if x))
    st = pd.to_numeric(_col(s, "station", np.nan), errors="coerce")
    top = {n: st[(v == n).to_numpy(bool)].max() for n in names}
    return sorted(names, key=lambda n: -top[n] if np.isfinite(top[n]) else np.inf)


def kind(row) -> str:
    """The row kind of an interface item (see ``KIND_ORDER``), from name and quantity."""
    item = str(row.get("item", ""))
    q = str(row.get("quantity", "") or "")
    mag = bool(row.get("is_magnitude", False)) or item.endswith(":res")
    if item.startswith("PEQ_"):
        return "PEQ_comp" if item.endswith(":comp") else (
            "PEQ_tens" if item.endswith(":tens") else "PEQ")
    if item.startswith("N_") or q in ("load_factor", "load factor"):
        return "N_lat" if item.endswith(":lat") or mag else "N"
    if q == "axial" or item.startswith("P_"):
        return "P"
    if q == "shear" or item.startswith("V_"):
        return "V_res" if mag else "V"
    if q == "moment" or item.startswith("M_"):
        return "M_res" if mag else "M"
    return "other"


def sides_of(k: str, row) -> tuple[str, ...]:
    """The sides an interface row shows: magnitudes the max side, PEQ its own side."""
    if k in ("V_res", "M_res", "N_lat", "PEQ_tens"):
        return ("max",)
    if k == "PEQ_comp":
        return ("min",)
    if k == "P":
        return ("min", "max")           # compression first
    if bool(row.get("is_magnitude", False)):
        return ("max",)
    return ("max", "min")


def _number(x) -> float:
    """``float(x)``, NaN for a missing or non-numeric cell."""
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


AXIAL_KINDS = ("P", "PEQ", "PEQ_comp", "PEQ_tens")
"""Kinds whose sides are named by the load sign (tension positive)."""


def side_text(k: str, side: str, row=None) -> str:
    """'compression' / 'tension' for axial loads (load sign: tension positive).

    With the item's ``row``: a side whose value never reaches that sign says so, 'least
    compression' for a tension side at or below 0 (a member in compression in every case
    and by its design bound: its smallest compression) and 'least tension' for a
    compression side at or above 0. The value is the side's design value, else its
    observed extreme."""
    if k not in AXIAL_KINDS:
        return side
    if row is not None:
        v = _number(row.get(f"design_{side}"))
        if not np.isfinite(v):
            v = _number(row.get(side))
        if side == "max" and np.isfinite(v) and v <= 0:
            return "least compression"
        if side == "min" and np.isfinite(v) and v >= 0:
            return "least tension"
    return {"min": "compression", "max": "tension"}[side]


def load_text(k: str, row, side: str) -> str:
    base = KIND_TEXT.get(k) or quantity_label(row.get("quantity", ""))
    plane = str(row.get("plane", "") or "")
    if k in ("V", "M") and plane and plane not in ("axial",):
        base += f", {plane} plane"
    if k == "N" and plane in ("pitch", "yaw"):
        base = f"Load factor N, {plane} plane"
    return base


WHOLE_PARTS = ("total", "combined")
"""Parts that are a whole load: the total, and a design combination of an item's components
(ground winds' ``X:resultant``, the combined-probability resultant of drag and lift)."""


def _totals(s: pd.DataFrame) -> pd.DataFrame:
    part = _col(s, "part").fillna("").astype(str).replace("", "total")
    return s[part.isin(WHOLE_PARTS).to_numpy(bool)]


def interface_items(s: pd.DataFrame, name: str) -> pd.DataFrame:
    """The distinct 'total' items of interface ``name``, in table order (kind, then the
    summary's order), with a ``kind`` column."""
    d = distinct(_totals(s))
    d = d[(interface_of(d) == name).to_numpy(bool)]
    if not len(d):
        return d.assign(kind=pd.Series(dtype=str))
    k = [kind(d.loc[i]) for i in d.index]
    d = d.assign(kind=k, _o=[KIND_ORDER.index(x) for x in k], _i=np.arange(len(d)))
    return d.sort_values(["_o", "_i"], kind="mergesort").drop(columns=["_o", "_i"])


def interface_rows(s: pd.DataFrame, name: str) -> list[tuple[pd.Series, str]]:
    """``(summary row, side)`` of every row of interface ``name``'s design-load table."""
    out = []
    d = interface_items(s, name)
    for i in d.index:
        row = d.loc[i]
        out += [(row, side) for side in sides_of(row["kind"], row)]
    return out


PLOTTED = ("P", "V_res", "M_res")


def headline_items(s: pd.DataFrame, name: str, kinds=HEADLINE) -> pd.DataFrame:
    """P, resultant V and M (and PEQ, in ``HEADLINE``) of an interface, per-plane V and M
    when it has no resultants: the few items plotted (convergence: ``HEADLINE``;
    histories and distributions: ``PLOTTED``)."""
    d = interface_items(s, name)
    h = d[d["kind"].isin(kinds)]
    if not (h["kind"].isin(("V_res", "M_res"))).any():
        h = d[d["kind"].isin(tuple(kinds) + ("V", "M"))]
    return h


def _top(s: pd.DataFrame, q: str, n: int) -> pd.DataFrame:
    x = s[s["quantity"] == q]
    return x.sort_values("magnitude", ascending=False, kind="mergesort").head(n)


def one_sided(d: pd.DataFrame) -> pd.DataFrame:
    """Items of one side in the interface table (PEQ comp/tens, magnitudes) govern on it:
    their ``side`` set to it (a copy; the ``kind`` column is computed when absent)."""
    d = d.copy()
    for i in d.index:
        k = d.at[i, "kind"] if "kind" in d.columns else kind(d.loc[i])
        sides = sides_of(k, d.loc[i])
        if len(sides) == 1 and "side" in d.columns:
            d.at[i, "side"] = sides[0]
    return d


def governing(s: pd.DataFrame, per_q: int, headline: bool = False) -> pd.DataFrame:
    """The governing items: interface items first (every distinct 'total' item of each
    interface; ``headline="table"``: P, resultants and PEQ; ``True``: P and resultants),
    then the top ``per_q`` distinct 'total' internal
    items per quantity by magnitude. The rule of ``rerun.governing_cases``."""
    tot = distinct(_totals(s))
    names = interface_names(tot)
    kinds = PLOTTED if headline is True else (HEADLINE if headline == "table" else None)
    parts = [headline_items(s, n, kinds) if kinds else interface_items(s, n)
             for n in names]
    parts = [one_sided(p).drop(columns=["kind"]) for p in parts if len(p)]
    internal = tot[(interface_of(tot) == "").to_numpy(bool)]
    parts += [_top(internal, q, per_q) for q in ordered_quantities(internal["quantity"])]
    parts = [p for p in parts if len(p)]
    return pd.concat(parts) if parts else tot.head(0)


def flags(row, side: str) -> list[str]:
    """The ``design_flag_{side}`` flags of a row (``;``-joined in statistics.parquet)."""
    v = row.get(f"design_flag_{side}", "")
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return []
    return [f.strip() for f in str(v).split(";") if f.strip() and f.strip().lower() != "nan"]


def is_flagged(row, side: str) -> bool:
    return BEYOND in flags(row, side)


def text(row, c: str) -> str:
    v = row.get(c, "")
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return ""
    v = str(v).strip()
    return "" if v.lower() in ("nan", "none") else v
