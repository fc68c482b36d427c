"""Read a campaign directory for the report: files only, every optional file tolerated.

Nothing here imports :mod:`mcloads.campaign`; the formats are read with pyarrow as they
are documented in the campaign's writers (``docs/report.md`` lists the files used). A
missing or unreadable optional file becomes ``None`` plus a note in
:attr:`CampaignData.notes`, which the report prints.
"""

from __future__ import annotations

import datetime as _dt
import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.dataset as ds
import pyarrow.parquet as pq

# The campaign directory's names. The store (mcloads.campaign.store) owns them; reports
# import nothing of the campaign, so these are a copy that tests/test_directory_contract.py
# checks against the store's.
FILES = {
    "record": "campaign.toml", "manifest": "manifest.parquet", "items": "items.parquet",
    "failures": "failures.parquet", "statistics": "statistics.parquet",
    "ellipses": "ellipses.parquet", "sensitivity": "sensitivity.parquet",
    "envelopes": "envelopes.parquet", "convergence": "convergence.parquet",
    "combination": "combination.parquet", "truncation": "truncation.parquet",
    "worst_case": "worst_case.parquet", "dropback": "dropback.parquet",
    "stop": "stop.json",
    "report_html": "report.html", "report_pdf": "report.pdf", "report_record": "report.json",
    "concurrent": "concurrent_loads.csv",
}
FOLDERS = {"extrema": "extrema", "events": "events", "failures": "failures",
           "batches": "batches", "damaged": "damaged", "model": "model",
           "histories": "histories"}
HISTORY_FILE = "case-{case_id:06d}.parquet"
MODEL_TABLES = ("{axis}-{condition}-modes.parquet", "{axis}-{condition}-shapes.parquet")
METADATA_KEYS = {"units": b"mcloads.units", "events": b"mcloads.events",
                 "declared": b"mcloads.declared", "case_id": b"mcloads.case_id",
                 "conventions": b"mcloads.conventions"}
UNITS_KEY = METADATA_KEYS["units"]
EVENTS_KEY = METADATA_KEYS["events"]
DECLARED_KEY = METADATA_KEYS["declared"]
MODEL_AXES = ("lateral", "longitudinal")
MODEL_CONDITIONS = ("pad", "free", "flight")   # then any other found, sorted


def _meta(schema: pa.Schema) -> dict:
    """Schema metadata as ``{str: decoded JSON (or str)}``, the pandas blob left out."""
    out = {}
    for k, v in (schema.metadata or {}).items():
        if k == b"pandas":
            continue
        key = k.decode(errors="replace")
        txt = v.decode(errors="replace")
        try:
            out[key] = json.loads(txt)
        except ValueError:
            out[key] = txt
    return out


def _parts(path: Path) -> list[Path]:
    """A table stored as one file or as a folder of ``part-*.parquet``."""
    if path.is_dir():
        return sorted(path.glob("part-*.parquet"))
    if path.with_suffix(".parquet").is_file():
        return [path.with_suffix(".parquet")]
    return []


@dataclass
class ModelTable:
    axis: str
    condition: str
    modes: pd.DataFrame
    shapes: pd.DataFrame | None
    meta: dict


@dataclass
class CampaignData:
    """Everything the report shows, read lazily where the table can be large."""

    root: Path
    config: dict = field(default_factory=dict)
    record: dict = field(default_factory=dict)          # the [mcloads] table
    manifest: pd.DataFrame | None = None
    manifest_units: dict = field(default_factory=dict)
    manifest_declared: dict | None = None      # manifest ``mcloads.declared``, if written
    items: pd.DataFrame | None = None
    conventions: dict = field(default_factory=dict)  # items.parquet mcloads.conventions
    statistics: pd.DataFrame | None = None
    statistics_meta: dict = field(default_factory=dict)
    ellipses: pd.DataFrame | None = None
    failures: pd.DataFrame | None = None
    models: list[ModelTable] = field(default_factory=list)
    extrema_files: list[Path] = field(default_factory=list)
    event_files: list[Path] = field(default_factory=list)
    extrema_units: dict = field(default_factory=dict)
    combination: pd.DataFrame | None = None    # combination.parquet (flight-winds)
    truncation: pd.DataFrame | None = None     # truncation.parquet (mode-set check)
    truncation_meta: dict = field(default_factory=dict)
    worst_case: pd.DataFrame | None = None     # worst_case.parquet (worst-on-worst)
    worst_case_meta: dict = field(default_factory=dict)
    dropback: pd.DataFrame | None = None       # dropback.parquet (recontact subsets)
    dropback_meta: dict = field(default_factory=dict)
    combination_meta: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    _summary: pd.DataFrame | None = None
    _done: np.ndarray | None = None            # case_ids_done(), read once

    # -- provenance ---------------------------------------------------------------
    @property
    def name(self) -> str:
        return str(self.config.get("campaign", {}).get("name", self.root.name))

    @property
    def description(self) -> str:
        return str(self.config.get("campaign", {}).get("description", ""))

    @property
    def event(self) -> str:
        """The campaign event: 'liftoff' (also when not recorded), 'flight-winds', ..."""
        ev = self.record.get("event") or self.config.get("campaign", {}).get("event")
        return str(ev or "liftoff")

    def event_label(self, key: str, default: str = "") -> str:
        """A label the campaign's event wrote into the record (``[mcloads.event_labels]``:
        ``title``, ``time``, ``time_origin``, ``events_origin``, ``history``)."""
        labels = self.record.get("event_labels")
        value = labels.get(key) if isinstance(labels, dict) else None
        return str(value) if isinstance(value, str) else default

    def steady_state(self) -> bool:
        """True when every finite extremum time is 0 (ground winds: steady state)."""
        s = self.item_summary()
        t = pd.concat([pd.to_numeric(s["t_max"], errors="coerce"),
                       pd.to_numeric(s["t_min"], errors="coerce")]).to_numpy(float)
        t = t[np.isfinite(t)]
        return bool(len(t)) and bool(np.all(t == 0))

    @property
    def smoke(self) -> bool:
        return bool(self.record.get("smoke", False))

    @property
    def units(self) -> str:
        return str(self.record.get("units", self.config.get("units", "")))

    def illustrative_axes(self) -> dict[str, str]:
        """``{axis: note}`` of the models whose notes call them illustrative."""
        out: dict[str, str] = {}
        for m in self.models:
            note = str(m.meta.get("notes", "") or "")
            if "illustrative" in note.lower():
                out.setdefault(m.axis, note)
        return out

    def campaign_toml_labels(self, words=("ASSUMPTION", "SYNTHETIC", "ILLUSTRATIVE")
                             ) -> list[tuple[str, str]]:
        """``(key or table, comment)`` for comment lines of DIR/campaign.toml that carry a
        label (ASSUMPTION, SYNTHETIC, ILLUSTRATIVE), attached to the next key line (or the
        key on the same line). Empty when campaign.toml carries no such comments."""
        p = self.root / FILES["record"]
        try:
            lines = p.read_text(encoding="utf-8").splitlines()
        except (OSError, UnicodeDecodeError):
            return []
        out, pending, table = [], [], ""

        def hit(c):
            return any(w in c.upper() for w in words)
        for ln in lines:
            st = ln.strip()
            if not st:
                continue
            if st.startswith("#"):
                if hit(st):
                    pending.append(st.lstrip("#").strip())
                continue
            body, _, comment = st.partition("#")    # a '#' inside a string: label missed
            body = body.strip()
            if body.startswith("["):
                table = body.strip("[]").strip()
                where = table
            else:
                key = body.split("=", 1)[0].strip()
                where = f"{table}.{key}" if table else key
            if hit(comment):
                pending.append(comment.strip())
            out.extend((where, c) for c in pending)
            pending = []
        return out

    def campaign_date(self) -> str:
        p = self.root / FILES["record"]
        if not p.exists():
            return "unknown"
        t = _dt.datetime.fromtimestamp(p.stat().st_mtime, tz=_dt.timezone.utc)
        return t.strftime("%Y-%m-%d %H:%M UTC")

    # -- large tables, read on demand -------------------------------------------------
    def _dataset(self, files):
        return ds.dataset([str(f) for f in files], format="parquet")

    def case_ids_done(self) -> np.ndarray:
        """The case ids with extrema (read once: a column of every extrema part)."""
        if self._done is None:
            if not self.extrema_files:
                self._done = np.array([], dtype=np.int64)
            else:
                tab = self._dataset(self.extrema_files).to_table(columns=["case_id"])
                self._done = np.asarray(pc.unique(tab["case_id"]).to_numpy(zero_copy_only=False))
        return self._done

    def extrema_for(self, items) -> pd.DataFrame:
        """Long extrema rows (case_id, item, max, min, t_max, t_min) of ``items`` only."""
        cols = ["case_id", "item", "max", "min", "t_max", "t_min"]
        if not self.extrema_files or not len(items):
            return pd.DataFrame(columns=cols)
        d = self._dataset(self.extrema_files)
        tab = d.to_table(columns=cols, filter=ds.field("item").isin(list(items)))
        return tab.to_pandas()

    def events(self) -> pd.DataFrame:
        if not self.event_files:
            return pd.DataFrame(columns=["case_id", "event", "time"])
        return self._dataset(self.event_files).to_table().to_pandas()

    def item_summary(self) -> pd.DataFrame:
        """One row per item: quantity, plane, part, station, unit and the extremes.

        From statistics.parquet when present (with the design bounds), else computed from
        the extrema (no bounds, a note is added by the caller).
        """
        if self._summary is not None:
            return self._summary
        if self.statistics is not None:
            s = self.statistics.copy()
        elif self.extrema_files:
            s = self._summary_from_extrema()
        else:
            s = pd.DataFrame(columns=["item", "quantity", "unit", "max", "min"])
        if self.items is not None:
            meta = self.items[[c for c in ("item", "base", "quantity", "axis", "plane", "part",
                                           "node",
                                           "station", "element", "unit") + ITEM_EXTRA
                               if c in self.items.columns]]
            # statistics.parquet's own zero / duplicate_of / interface win over items.parquet's
            meta = meta.drop(columns=[c for c in STATS_FIRST if c in meta.columns
                                      and c in s.columns])
            drop = [c for c in meta.columns if c in s.columns and c != "item"]
            s = s.drop(columns=drop).merge(meta.drop_duplicates("item"), on="item",
                                           how="left")
        for c in ("design_max", "design_min", "mean_max", "mean_min", "std_max", "std_min",
                  "os_bound_max", "os_bound_min", "max_case", "min_case", "t_max", "t_min"):
            if c not in s.columns:
                s[c] = np.nan
        for c in ("quantity", "plane", "part", "unit", "fit_max", "fit_min", "warnings",
                  "design_method_max", "design_method_min", "design_basis_max",
                  "design_basis_min", "design_flag_max", "design_flag_min", "interface",
                  "label", "components", "duplicate_of"):
            if c not in s.columns:
                s[c] = ""
            elif c in NEW_TEXT:
                s[c] = s[c].fillna("").astype(str)
        s["zero"] = s["zero"].fillna(False).astype(bool) if "zero" in s.columns else False
        s["direction_deg"] = pd.to_numeric(s["direction_deg"], errors="coerce") \
            if "direction_deg" in s.columns else np.nan
        # magnitudes (resultants) are >= 0: their min side has no design meaning
        s["is_magnitude"] = is_magnitude(s)
        mag = s["is_magnitude"].to_numpy(bool)
        if mag.any():
            for c in [c for c in s.columns if c == "design_min" or c == "q_min"
                      or c.endswith(("_bound_min", "_quantile_min"))]:
                s.loc[mag, c] = np.nan
            s.loc[mag, "design_method_min"] = ""
        if "station" not in s.columns:
            s["station"] = np.nan
        if self.extrema_units:
            miss = s["unit"].isna() | (s["unit"] == "")
            s.loc[miss, "unit"] = s.loc[miss, "item"].map(self.extrema_units)
        s["unit"] = s["unit"].fillna("")
        s["quantity"] = s["quantity"].fillna("other").replace("", "other")
        bound = np.fmax(s["design_max"].abs(), s["design_min"].abs())
        raw = np.fmax(s["max"].abs(), s["min"].abs())
        s["magnitude"] = np.where(np.isfinite(bound), bound, raw)
        s["side"] = np.where(
            mag, "max", np.where(
            np.isfinite(bound),
            np.where(s["design_max"].abs().fillna(-1) >= s["design_min"].abs().fillna(-1),
                     "max", "min"),
            np.where(s["max"].abs().fillna(-1) >= s["min"].abs().fillna(-1), "max", "min")))
        s.loc[mag, "magnitude"] = np.where(np.isfinite(s.loc[mag, "design_max"]),
                                           s.loc[mag, "design_max"].abs(),
                                           s.loc[mag, "max"].abs())
        self._summary = s.reset_index(drop=True)
        return self._summary

    def _summary_from_extrema(self) -> pd.DataFrame:
        d = self._dataset(self.extrema_files)
        tab = d.to_table(columns=["case_id", "item", "max", "min", "t_max", "t_min"])
        df = tab.to_pandas()
        df["item"] = df["item"].astype("category")
        g = df.groupby("item", observed=True)
        out = pd.DataFrame({
            "n": g["max"].count(),
            "mean_max": g["max"].mean(), "std_max": g["max"].std(),
            "mean_min": g["min"].mean(), "std_min": g["min"].std(),
        })
        imax = g["max"].idxmax().dropna().astype(int)
        imin = g["min"].idxmin().dropna().astype(int)
        out["max"] = df.loc[imax.values, "max"].to_numpy()
        out["max_case"] = df.loc[imax.values, "case_id"].to_numpy()
        out["t_max"] = df.loc[imax.values, "t_max"].to_numpy()
        out["min"] = df.loc[imin.values, "min"].to_numpy()
        out["min_case"] = df.loc[imin.values, "case_id"].to_numpy()
        out["t_min"] = df.loc[imin.values, "t_min"].to_numpy()
        out.index = out.index.astype(str)
        return out.rename_axis("item").reset_index()

    # -- histories --------------------------------------------------------------------
    def history_path(self, case_id: int) -> Path:
        return self.root / FOLDERS["histories"] / HISTORY_FILE.format(case_id=int(case_id))

    def _history_table(self, case_id: int, select):
        """``(DataFrame of the columns select(names) picks, schema)`` of the case's history
        file, or None: no file, or a damaged one (noted once in ``notes``, not fatal)."""
        p = self.history_path(case_id)
        if not p.exists():
            return None
        try:
            schema = pq.read_schema(p)
            df = pq.read_table(p, columns=select(schema.names)).to_pandas()
        except Exception as exc:
            note = f"history file {p.name} unreadable: {exc}"
            if note not in self.notes:
                self.notes.append(note)
            return None
        return df, schema

    def history(self, case_id: int, item: str | None):
        """``(DataFrame of t, thrust:*, launcher_force, item, units, events)`` or None."""
        got = self._history_table(case_id, lambda names: [
            c for c in names if c == "t" or c.startswith("thrust:") or c == "launcher_force"
            or c == item])
        if got is None:
            return None
        df, schema = got
        meta = _meta(schema)
        units = meta.get(UNITS_KEY.decode()) or {}
        events = meta.get(EVENTS_KEY.decode()) or {}
        return df, (units if isinstance(units, dict) else {}), \
            (events if isinstance(events, dict) else {})

    def history_at(self, case_id: int, items, t: float) -> dict | None:
        """``{item: value}`` of the case's history file at time ``t`` [s], for those of
        ``items`` the file holds: the step whose time is ``t`` (an extreme's time is a step
        of the history's own grid), else None (no readable history, or ``t`` off its grid by
        more than 1e-9 of the record)."""
        if not np.isfinite(float(t)):
            return None
        got = self._history_table(case_id, lambda names: ["t"] * ("t" in names) + [
            c for c in dict.fromkeys(items) if c in names and c != "t"])
        if got is None or "t" not in got[0].columns or not len(got[0]):
            return None
        df = got[0]
        want = [c for c in df.columns if c != "t"]
        times = df["t"].to_numpy(float)
        k = int(np.argmin(np.abs(times - float(t))))
        span = max(abs(times[-1] - times[0]), 1.0)
        if abs(times[k] - float(t)) > 1e-9 * span:
            return None
        return {c: float(df[c].iloc[k]) for c in want}

    def history_columns(self, case_id: int) -> list[str] | None:
        """Column names of the case's history file (schema only), None when absent."""
        p = self.history_path(case_id)
        if not p.exists():
            return None
        try:
            return list(pq.read_schema(p).names)
        except Exception:
            return None

    def history_has(self, case_id: int, item: str) -> bool:
        """True when the case's history file exists AND holds the item's column."""
        cols = self.history_columns(case_id)
        return cols is not None and item in cols

    # -- the remaining small tables ----------------------------------------------------
    def sensitivity_for(self, items) -> pd.DataFrame | None:
        return self._rows_for(FILES["sensitivity"], items)

    def _rows_for(self, name: str, items) -> pd.DataFrame | None:
        """Rows of ``name`` whose ``item`` is in ``items`` (None without the file; an empty
        table -- nothing dispersed, too few cases -- gives its empty frame, not an error)."""
        import pyarrow as pa

        p = self.root / name
        if not p.exists():
            return None
        schema = pq.read_schema(p)
        if "item" not in schema.names or pa.types.is_null(schema.field("item").type):
            return pq.read_table(p).to_pandas()  # empty: its item column has no type
        return pq.read_table(p, filters=[("item", "in", list(items))]).to_pandas()

    def envelopes(self) -> pd.DataFrame | None:
        """envelopes.parquet (time-consistent bivariate design envelopes), None if absent."""
        p = self.root / FILES["envelopes"]
        if not p.exists():
            return None
        try:
            return pq.read_table(p).to_pandas()
        except Exception as exc:  # a damaged optional file is reported, not fatal
            self.notes.append(f"envelopes.parquet unreadable ({exc}): design envelopes not "
                              "shown.")
            return None

    def convergence_for(self, items) -> pd.DataFrame | None:
        return self._rows_for(FILES["convergence"], items)


MAGNITUDE_PLANES = ("resultant", "magnitude")
MAGNITUDE_SUFFIXES = (":resultant", ":resultant_eq", ":magnitude", ":abs", ":res")
# optional items.parquet columns (issue 12 contract; absent in older directories)
ITEM_EXTRA = ("interface", "label", "components", "direction_deg", "zero", "duplicate_of")
STATS_FIRST = ("zero", "duplicate_of", "interface")
NEW_TEXT = ("design_basis_max", "design_basis_min", "design_flag_max", "design_flag_min",
            "interface", "label", "components", "duplicate_of")


def is_magnitude(s: pd.DataFrame) -> pd.Series:
    """Items that are magnitudes (>= 0 by construction): resultants.

    From items.parquet ``plane`` ('resultant'), ``quantity`` (containing 'resultant' or
    'magnitude') or the item name (``...:resultant``, ``...:resultant_eq``).
    """
    out = pd.Series(False, index=s.index)
    for c in ("plane", "quantity"):
        if c in s.columns:
            v = s[c].fillna("").astype(str).str.lower()
            out |= v.isin(MAGNITUDE_PLANES) | v.str.contains("resultant|magnitude")
    if "item" in s.columns:
        out |= s["item"].astype(str).str.lower().str.endswith(MAGNITUDE_SUFFIXES)
    return out


def _read(path: Path, notes: list[str], what: str):
    if not path.exists():
        notes.append(f"{path.name} not found: {what} not shown.")
        return None
    try:
        return pq.read_table(path)
    except Exception as exc:
        notes.append(f"{path.name} unreadable ({exc}): {what} not shown.")
        return None


def load_campaign(root) -> CampaignData:
    """Read the small tables of campaign directory ``root``; large ones stay on disk."""
    root = Path(root)
    data = CampaignData(root=root)
    notes = data.notes
    cfg_path = root / FILES["record"]
    if cfg_path.exists():
        try:
            data.config = tomllib.loads(cfg_path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            notes.append(f"campaign.toml unreadable: {exc}")
    else:
        notes.append("campaign.toml not found: provenance is incomplete.")
    data.record = dict(data.config.get("mcloads", {}))

    t = _read(root / FILES["manifest"], notes, "input distributions")
    if t is not None:
        raw = (t.schema.metadata or {}).get(UNITS_KEY)
        if raw:
            data.manifest_units = json.loads(raw)
        else:
            data.manifest_units = {f.name: (f.metadata or {}).get(b"unit", b"").decode()
                                   for f in t.schema}
        data.manifest = t.to_pandas()
        raw = (t.schema.metadata or {}).get(DECLARED_KEY)
        if raw:
            try:
                dec = json.loads(raw)
                data.manifest_declared = dec if isinstance(dec, dict) else None
            except ValueError:
                data.manifest_declared = None

    t = _read(root / FILES["items"], notes, "item stations")
    if t is not None:
        data.items = t.to_pandas()
        conv = _meta(t.schema).get(METADATA_KEYS["conventions"].decode())
        data.conventions = conv if isinstance(conv, dict) else {}  # older directories: none

    p = root / FILES["statistics"]
    if p.exists():
        t = pq.read_table(p)
        data.statistics = t.to_pandas()
        data.statistics_meta = _meta(t.schema)
    else:
        notes.append("statistics.parquet not found: design bounds, fits and statistics are "
                     "not shown (run the campaign statistics, e.g. `mcloads report DIR`).")

    p = root / FILES["ellipses"]
    if p.exists():
        data.ellipses = pq.read_table(p).to_pandas()

    for key, shown in (("truncation", "no truncation check shown"),
                       ("worst_case", "no worst-on-worst comparison shown"),
                       ("dropback", "no design values conditioned on recontact shown"),
                       ("combination", "load combination not shown")):
        p = root / FILES[key]
        if p.exists():
            try:
                t = pq.read_table(p)
                setattr(data, key, t.to_pandas())
                setattr(data, f"{key}_meta", _meta(t.schema))
            except (OSError, ValueError, pa.ArrowException) as exc:
                notes.append(f"{FILES[key]} unreadable ({exc}): {shown}.")

    p = root / FILES["failures"]
    fparts = _parts(root / "failures")
    if p.exists():
        data.failures = pq.read_table(p).to_pandas()
    elif fparts:
        data.failures = ds.dataset([str(f) for f in fparts]).to_table().to_pandas()

    found = sorted(f.name[:-len("-modes.parquet")].split("-", 1)[1]
                   for f in (root / FOLDERS["model"]).glob("*-modes.parquet")
                   if "-" in f.name[:-len("-modes.parquet")]) if (root / FOLDERS["model"]).is_dir() \
        else []
    conditions = list(MODEL_CONDITIONS) + [c for c in dict.fromkeys(found)
                                           if c not in MODEL_CONDITIONS]
    for axis in MODEL_AXES:
        for cond in conditions:
            mp = root / FOLDERS["model"] / f"{axis}-{cond}-modes.parquet"
            if not mp.exists():
                continue
            mt = pq.read_table(mp)
            sp = root / FOLDERS["model"] / f"{axis}-{cond}-shapes.parquet"
            shapes = pq.read_table(sp).to_pandas() if sp.exists() else None
            data.models.append(ModelTable(axis, cond, mt.to_pandas(), shapes, _meta(mt.schema)))
    if not data.models:
        notes.append("model/ tables not found: the model section is empty.")

    data.extrema_files = _parts(root / FOLDERS["extrema"])
    if not data.extrema_files:
        notes.append("extrema/ not found: no per-case extrema.")
    else:
        data.extrema_units = _meta(pq.read_schema(data.extrema_files[0])).get(
            UNITS_KEY.decode(), _meta(pq.read_schema(data.extrema_files[0])).get("units", {})) or {}
        if not isinstance(data.extrema_units, dict):
            data.extrema_units = {}
    data.event_files = _parts(root / FOLDERS["events"])
    if not (root / FOLDERS["histories"]).is_dir():
        notes.append("histories/ not found: no time histories are stored "
                     "(run `mcloads rerun DIR CASE` for a governing case).")
    return data
