"""``mcloads rerun DIR CASE_ID``: rebuild one case from (seed, case id) with full histories.

The case is rebuilt from the campaign record ``DIR/campaign.toml`` (the resolved config),
so it needs nothing but the directory. Its extrema are recomputed exactly as in the
campaign and compared with the stored ones; the histories go to
``DIR/histories/case-NNNNNN.parquet``: ``t`` [s], the case's other non-item columns
(liftoff: ``thrust:<engine>``, ``launcher_force``; flight winds: ``alpha:<plane>``,
``wind:<plane>``, ...) and the output items of ``[outputs] histories`` (each item's column
and its parts' columns ``<item>:...``), every recovered item when that list is empty;
with units (``mcloads.units``) and the case's event times (``mcloads.events``) in the
schema metadata. The rule is the same for every event.

``mcloads rerun`` exits with status 3 (:data:`EXIT_NOT_REPRODUCED`) when the rebuilt
extrema differ from the stored ones in any bit (or an item is present in one and not the
other): the directory's results cannot be reproduced from its record (e.g. a data file
changed since, or the directory mixes campaigns). A case without stored extrema (failed or
not run yet) is rebuilt and exits 0.
"""

from __future__ import annotations

import inspect
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from mcloads.models.errors import InputError

from .config import config_from_dict
from .store import (FILES, FOLDERS, HISTORY_FILE, METADATA_KEYS, CampaignStore,
                    read_campaign_record, write_table)

EXIT_NOT_REPRODUCED = 3


def load_campaign_config(out_dir: Path):
    """The validated config recorded in ``DIR/campaign.toml`` (its [mcloads] record removed)."""
    store = CampaignStore(out_dir)
    raw = read_campaign_record(out_dir)  # InputError: no directory, no or bad record
    record = raw.pop("mcloads")
    # relative input paths resolve where the original campaign file was, as in the run
    return config_from_dict(raw, str(store.config_path), base_dir=record.get("base_dir"))


def history_path(out_dir: Path, case_id: int) -> Path:
    return Path(out_dir) / FOLDERS["histories"] / HISTORY_FILE.format(case_id=int(case_id))


@dataclass
class RerunResult:
    case_id: int
    path: Path
    n_items: int
    max_abs_difference: float   # vs the stored extrema (0 when bitwise equal)
    stored: bool                # the campaign had extrema for this case
    no_history: tuple = ()      # [outputs] histories items without a time history
    identity_note: str = ""     # the record's config hash is not today's (a file changed)

    @property
    def reproduced(self) -> bool:
        """False when the campaign has extrema for the case and the rebuilt ones differ."""
        return not self.stored or self.max_abs_difference == 0.0

    def lines(self) -> list[str]:
        items = f"{self.n_items} item" + ("" if self.n_items == 1 else "s")
        out = [f"mcloads: case {self.case_id}: histories of {items} in {self.path}"]
        if self.no_history:
            out.append(f"mcloads: case {self.case_id}: no time history for "
                       f"{', '.join(self.no_history)} of [outputs] histories (only their "
                       "extrema are computed: parts, combined resultants)")
        if self.identity_note:
            out.append(f"mcloads: case {self.case_id}: {self.identity_note}")
        if self.stored:
            verdict = ("identical to" if self.max_abs_difference == 0.0
                       else f"differ by up to {self.max_abs_difference:.3g} from")
            out.append(f"mcloads: case {self.case_id}: extrema {verdict} the campaign's")
            if not self.reproduced:
                out.append(f"mcloads: error: case {self.case_id} does not reproduce the "
                           "campaign's stored extrema (exit status 3)")
        else:
            out.append(f"mcloads: case {self.case_id}: the campaign has no stored extrema "
                       "for this case (failed or not run yet)")
        return out


def rerun_case(out_dir: Path, case_id: int, context=None, items=None) -> RerunResult:
    """Rebuild ``case_id``, write its histories, compare its extrema with the stored ones.

    ``items``: keep the histories of these items too (the report's governing reruns,
    :func:`report_history_items`); with ``[outputs] histories = []`` (every item) only these.
    """
    cfg = load_campaign_config(out_dir)
    if not 0 <= int(case_id) < cfg.cases:
        raise InputError("CASE_ID", f"a case id in 0..{cfg.cases - 1}", case_id)
    from .dispatch import blas_threads

    if context is None:
        from .runner import build_campaign_context

        context = build_campaign_context(cfg)
    histories = tuple(cfg.outputs.histories)
    if items is not None:
        histories = tuple(dict.fromkeys((*histories, *items))) if histories else tuple(items)
    run = context.run_case_histories
    kw = {}
    if histories and "keep" in inspect.signature(run).parameters:
        kw["keep"] = history_filter(histories)  # the others' histories are never formed
    with blas_threads(1):  # as the campaign's workers ran
        hist, ext, events = run(int(case_id), **kw)
    item_units = context.extrema_units()
    hist, no_history = select_histories(hist, item_units, histories)
    if items is not None:  # only the user's listed items are worth a note
        no_history = tuple(h for h in no_history if h in cfg.outputs.histories)
    units = {"t": "s"}
    force = cfg.system.label("force")
    for col in hist.columns:
        if col.startswith("thrust:") or col == "launcher_force":
            units[col] = force
        elif col in item_units:
            units[col] = item_units[col]
    ev = {name: t for _, name, t in events}
    path = history_path(out_dir, case_id)
    keys = {k: v.decode() for k, v in METADATA_KEYS.items()}
    write_table(hist, path, {keys["units"]: units, keys["events"]: ev,
                             keys["case_id"]: int(case_id)})
    store = CampaignStore(out_dir)
    stored = store.read_extrema(cases=[int(case_id)])  # the case's batch part only
    diff = float("nan")
    if len(stored):
        diff = extrema_difference(stored, ext)
    n_items = sum(1 for c in hist.columns if _is_item_column(c, item_units))
    recorded = store.recorded_hash()
    note = ""
    if recorded and recorded != cfg.config_hash:
        note = (f"the campaign's identity changed since it ran (config hash {recorded[:12]} "
                f"recorded, {cfg.config_hash[:12]} now: a vehicle or data file it reads "
                "changed); the case was rebuilt from today's files")
    return RerunResult(int(case_id), path, n_items, diff, bool(len(stored)), no_history, note)


def extrema_difference(stored: pd.DataFrame, rebuilt: pd.DataFrame) -> float:
    """Largest |stored - rebuilt| over the extrema and their times of one case's items
    (0.0 when bitwise equal). An item stored twice, missing from either side, or NaN on one
    side only counts as an infinite difference."""
    cols = ["max", "min", "t_max", "t_min"]
    if stored["item"].duplicated().any() or set(stored["item"]) != set(rebuilt["item"]):
        return float("inf")
    a = stored.set_index("item")[cols].to_numpy(dtype=float)
    b = rebuilt.set_index("item")[cols].reindex(stored["item"]).to_numpy(dtype=float)
    if not a.size:
        return 0.0
    nan_a, nan_b = np.isnan(a), np.isnan(b)
    if (nan_a != nan_b).any():
        return float("inf")
    both = ~nan_a
    return float(np.max(np.abs(a[both] - b[both]))) if both.any() else 0.0


def _is_item_column(col: str, item_units) -> bool:
    """A history column of an output item (an item, or a part of one: ``<item>:...``)."""
    return col in item_units or any(col.startswith(f"{i}:") for i in _prefixes(col)
                                    if i in item_units)


def _prefixes(col: str):
    parts = col.split(":")
    return (":".join(parts[:k]) for k in range(1, len(parts)))


def history_filter(histories):
    """``keep(name)``: whether item ``name``'s history is one :func:`select_histories`
    keeps for the listed ``histories`` (the item itself or one of its parts)."""
    listed = set(histories)
    return lambda name: name in listed or any(p in listed for p in _prefixes(name))


def select_histories(hist: pd.DataFrame, item_units, histories) -> tuple:
    """The columns of a case's histories that ``[outputs] histories`` keeps.

    Non-item columns (``t``, liftoff ``thrust:<engine>`` and ``launcher_force``, the flight
    state of a flight-winds case) are always kept. Item columns are kept when ``histories``
    is empty, else only those of the listed items: the item's own column and its parts'
    (``<item>:<part>``). Returns ``(frame, listed items with no column)``.
    """
    if not histories:
        return hist, ()
    wanted = history_filter(histories)

    def keep(col):
        return not _is_item_column(col, item_units) or wanted(col)

    cols = [c for c in hist.columns if keep(c)]
    missing = tuple(h for h in histories
                    if h not in hist.columns and not any(c.startswith(f"{h}:") for c in cols))
    return hist[cols], missing


ITEM_COLUMNS = ("part", "interface", "direction_deg", "zero", "duplicate_of")


def _governing_table(out_dir: Path) -> pd.DataFrame | None:
    """statistics.parquet with the items.parquet columns governing needs (each optional:
    ``part``, ``interface``, ``direction_deg``; ``zero``, ``duplicate_of`` when the
    statistics lack them)."""
    path = Path(out_dir) / FILES["statistics"]
    if not path.exists():
        return None
    st = pd.read_parquet(path)
    items_path = Path(out_dir) / FILES["items"]
    if items_path.exists():
        try:
            it = pd.read_parquet(items_path)
            cols = [c for c in ITEM_COLUMNS if c in it.columns and c not in st.columns]
            if cols and "item" in it.columns:
                st = st.merge(it[["item"] + cols].drop_duplicates("item"), on="item",
                              how="left")
        except (KeyError, ValueError, OSError):
            pass
    return st


def distinct_totals(st: pd.DataFrame) -> pd.DataFrame:
    """'total' items that are not numerically zero, not duplicates, not ``:dirNNN``."""
    keep = pd.Series(True, index=st.index)
    if "part" in st.columns:
        keep &= st["part"].fillna("").astype(str).replace("", "total") == "total"
    if "zero" in st.columns:
        keep &= ~st["zero"].fillna(False).astype(bool)
    if "duplicate_of" in st.columns:
        keep &= st["duplicate_of"].fillna("").astype(str).str.strip() == ""
    if "direction_deg" in st.columns:
        keep &= pd.to_numeric(st["direction_deg"], errors="coerce").isna()
    keep &= ~st["item"].astype(str).str.contains(r":dir\d+$")
    return st[keep]


def interface_sides(item: str) -> tuple[str, ...]:
    """Sides of an interface item in the report's interface table: magnitudes (``:res``,
    ``:lat``, ``:resultant``) and ``PEQ_..:tens`` the max side, ``PEQ_..:comp`` the min
    side, signed items both (compression first for axial forces)."""
    if item.endswith(":comp"):
        return ("min",)
    if item.endswith((":res", ":lat", ":tens", ":resultant", ":resultant_eq")):
        return ("max",)
    return ("min", "max")


def _headline(item: str, quantity) -> bool:
    """The interface items the report's governing table shows and the reruns cover: the
    axial force, the resultant shear and moment and the equivalent axial loads (the per-plane
    components and load factors are in the interface table with their case and time)."""
    if item.startswith("PEQ_") or item.endswith(":res"):
        return True
    return quantity == "axial" or (item.startswith("P_") and ":" not in item)


def _governing_side(row) -> str:
    dmax, dmin = row.get("design_max", np.nan), row.get("design_min", np.nan)
    dmax = 0.0 if pd.isna(dmax) else abs(dmax)
    dmin = 0.0 if pd.isna(dmin) else abs(dmin)
    return "max" if dmax >= dmin else "min"


REPORT_HISTORY_TOP = 8
"""Internal items per quantity whose histories the report's governing reruns keep."""


def report_history_items(out_dir: Path, top: int = REPORT_HISTORY_TOP) -> tuple | None:
    """The items whose histories the report's governing reruns keep: every distinct
    'total' interface item and the ``top`` internal items per quantity by |design bound|
    (the report's governing table shows 3). None without statistics (then every item):
    1,502 items' histories are 47 MB a case on the default vehicle, these about 5x less."""
    st = _governing_table(out_dir)
    if st is None or not len(st):
        return None
    st = distinct_totals(st)
    itf = st["interface"].fillna("").astype(str).str.strip() if "interface" in st.columns \
        else pd.Series("", index=st.index)
    out = list(st.loc[itf != "", "item"].astype(str))
    out += [str(row["item"]) for row in _top_internal(st[itf == ""], top)]
    return tuple(dict.fromkeys(out))


def _top_internal(internal: pd.DataFrame, top: int):
    """The ``top`` internal items per quantity by |design bound| (rows, quantity order)."""
    for _, grp in internal.groupby("quantity", sort=True):
        mag = np.maximum(grp["design_max"].abs().fillna(0), grp["design_min"].abs().fillna(0))
        order = mag.sort_values(ascending=False, kind="mergesort").index[:top]
        for _, row in grp.loc[order].iterrows():
            yield row


def governing_cases(out_dir: Path, top: int = 3) -> list[int]:
    """Case ids of the interface items' worst cases, then of the top internal items.

    Interface items (``interface`` non-empty in statistics.parquet or items.parquet): the
    axial force, resultant shear and moment and PEQ (:func:`_headline`), the case of the
    extreme on each side the interface table shows (compression and tension for P). Internal items: the worst case (governing side, by
    |design bound|) of the top ``top`` items per quantity. Only distinct 'total' items
    govern: the pseudostatic / dynamic parts (``part`` = ``ps`` / ``dyn``), numerically
    zero items (``zero``), duplicates (``duplicate_of``) and directional ``:dirNNN`` items
    are excluded, as in the load report.
    """
    st = _governing_table(out_dir)
    if st is None or not len(st):
        return []
    st = distinct_totals(st)
    cases: list[int] = []

    def add(c):
        if pd.notna(c) and int(c) not in cases:
            cases.append(int(c))
    itf = st["interface"].fillna("").astype(str).str.strip() if "interface" in st.columns \
        else pd.Series("", index=st.index)
    for _, row in st[itf != ""].iterrows():
        if not _headline(str(row["item"]), row.get("quantity")):
            continue
        for side in interface_sides(str(row["item"])):
            add(row.get(f"{side}_case"))
    for row in _top_internal(st[itf == ""], top):
        add(row.get(f"{_governing_side(row)}_case"))
    return cases
