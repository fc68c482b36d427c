"""The campaign directory: the contract between runner, statistics and reports.

Layout::

    DIR/campaign.toml          resolved config + [mcloads] record (seed, versions, config hash)
    DIR/manifest.parquet       every sampled parameter of every case (units in metadata)
    DIR/extrema/part-NNNNN.parquet   long format: case_id, item, max, min, t_max, t_min
    DIR/events/part-NNNNN.parquet    case_id, event, time [s] (release, liftoff, ...)
    DIR/failures/part-NNNNN.parquet  case_id, error, traceback (per batch)
    DIR/failures.parquet       all failures, gathered at the end, with each failed case's
                               sampled inputs (the manifest row's columns)
    DIR/items.parquet          the output items: name, quantity, axis, plane, node, station, unit
    DIR/model/                 mode tables and mode shapes for each model used
    DIR/histories/             full histories of named items for chosen cases
    DIR/stop.json              an early stop ([statistics] stop): stopped_at = N_stop, reason

After an early stop (``DIR/stop.json``) the campaign is the case-id prefix [0, N_stop):
every reader here (extrema, events, failures, completed cases) leaves out the cases with
id >= N_stop that batches still in flight at the stop may have written.

Every file is written atomically (temporary file in the same directory, then
``os.replace``). A batch is complete when its ``extrema`` part exists; that part is
written last, so a batch is either wholly present or absent: when writing a batch fails
(disk full), the parts of it already written are removed again, and parts of a batch left
incomplete by a killed run are removed when the campaign is resumed
(:meth:`CampaignStore.clean_incomplete`).

Resume works by case ids, not batch numbers: the completed cases are the case ids in the
complete extrema parts plus the failed cases recorded in complete batches
(:meth:`CampaignStore.completed_cases`); the runner re-batches the remaining cases and numbers
their parts from :meth:`CampaignStore.next_part` on, so the batch size may change between
runs.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from mcloads.models.errors import InputError

EXTREMA_COLUMNS = ("case_id", "item", "max", "min", "t_max", "t_min")


class StoreError(InputError):
    """The campaign directory cannot be written or does not match the campaign."""


def _read_umask() -> int:
    mask = os.umask(0o022)  # read once at import (os.umask is process-wide: no later calls)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (tmp file in the same directory + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give what open() would
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def write_table(df: pd.DataFrame, path: Path, metadata: dict | None = None) -> None:
    """Write a DataFrame as Parquet atomically; ``metadata`` goes to the schema as JSON."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    for key, value in (metadata or {}).items():
        meta[key.encode()] = json.dumps(value, sort_keys=True).encode()
    table = table.replace_schema_metadata(meta)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    atomic_write_bytes(path, sink.getvalue().to_pybytes())


def read_metadata(path: Path) -> dict:
    """The JSON metadata stored by :func:`write_table` in a Parquet file's schema."""
    meta = pq.read_schema(path).metadata or {}
    out = {}
    for k, v in meta.items():
        key = k.decode()
        if key == "pandas":
            continue
        try:
            out[key] = json.loads(v)
        except ValueError:
            out[key] = v.decode(errors="replace")
    return out


@dataclass
class CampaignStore:
    """A campaign directory."""

    root: Path

    def __post_init__(self):
        self.root = Path(self.root)

    # ---- layout -----------------------------------------------------------------
    @property
    def config_path(self) -> Path:
        return self.root / "campaign.toml"

    @property
    def stop_path(self) -> Path:
        return self.root / "stop.json"

    def part_path(self, kind: str, batch: int) -> Path:
        return self.root / kind / f"part-{batch:05d}.parquet"

    def _part_files(self, kind: str) -> list[Path]:
        d = self.root / kind
        return sorted(d.glob("part-*.parquet")) if d.is_dir() else []

    # ---- creation and checks ------------------------------------------------------
    def prepare(self) -> None:
        """Create the directory, checking it is writable before any case runs."""
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            probe = self.root / ".write-probe"
            atomic_write_bytes(probe, b"ok")
            probe.unlink()
        except OSError as exc:
            raise StoreError(str(self.root), "a writable output directory", None,
                             detail=exc.strerror or str(exc)) from None

    def exists(self) -> bool:
        return self.config_path.exists()

    def recorded_hash(self) -> str | None:
        """The config hash of the campaign record (None without a record or hash).

        A record that cannot be read (a directory, not UTF-8, invalid TOML) is a
        :class:`StoreError` naming it: the directory holds something else than a campaign.
        """
        if not self.config_path.exists():
            return None
        from .config import read_campaign_record

        try:
            raw = read_campaign_record(self.root, require_record=False)
        except InputError as err:
            raise StoreError(str(self.root), "an output directory that is new or holds a "
                             "campaign (to resume)", None,
                             detail=f"its campaign.toml is unreadable: {err}; "
                                    "use another --out, or remove that file") from None
        record = raw.get("mcloads", {})
        return record.get("config_hash") if isinstance(record, dict) else None

    def write_config(self, text: str) -> None:
        atomic_write_bytes(self.config_path, text.encode())

    # ---- early stop ---------------------------------------------------------------
    def read_stop(self) -> dict | None:
        """The early-stop record (``stopped_at``, ``reason``, ``rule``, ...) or None.

        An unreadable record is a :class:`StoreError` naming the file (never ignored: it
        decides which cases are the campaign's)."""
        if not self.stop_path.exists():
            return None
        try:
            rec = json.loads(self.stop_path.read_text())
            n = rec["stopped_at"]
            if isinstance(n, bool) or not isinstance(n, int) or n < 0:
                raise ValueError(n)
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise StoreError(str(self.stop_path), "an early-stop record written by mcloads "
                             "run ({'stopped_at': N, ...})", None,
                             detail=f"unreadable: {exc}; remove it to use every case") from None
        return rec

    def write_stop(self, record: dict) -> None:
        """Record an early stop atomically (``record["stopped_at"]``: N_stop)."""
        atomic_write_bytes(self.stop_path, json.dumps(record, indent=1, sort_keys=True).encode())

    def clear_stop(self) -> None:
        self.stop_path.unlink(missing_ok=True)

    def case_limit(self) -> int | None:
        """N_stop of an early-stopped campaign (only case ids < N_stop count), else None."""
        rec = self.read_stop()
        return None if rec is None else int(rec["stopped_at"])

    # ---- batches ----------------------------------------------------------------
    def completed_batches(self) -> set[int]:
        """Part numbers of the complete batches (their extrema part exists)."""
        return {_part_number(p) for p in self._part_files("extrema")}

    def completed_cases(self) -> set[int]:
        """Case ids done: in a complete extrema part, or failed in a complete batch."""
        done: set[int] = set()
        for f in self._part_files("extrema"):
            done.update(int(c) for c in pq.read_table(f, columns=["case_id"])
                        .column("case_id").to_pylist())
        complete = self.completed_batches()
        for f in self._part_files("failures"):
            if _part_number(f) in complete:
                done.update(int(c) for c in pq.read_table(f, columns=["case_id"])
                            .column("case_id").to_pylist())
        limit = self.case_limit()
        return done if limit is None else {c for c in done if c < limit}

    def next_part(self) -> int:
        """The first part number after every part file present (of any kind)."""
        numbers = [_part_number(p) for kind in PART_KINDS for p in self._part_files(kind)]
        return max(numbers) + 1 if numbers else 0

    def clean_incomplete(self) -> list[Path]:
        """Remove parts of incomplete batches and stale temporary files (a killed run's)."""
        complete = self.completed_batches()
        removed = []
        for kind in PART_KINDS:
            d = self.root / kind
            if not d.is_dir():
                continue
            stale = [p for p in d.glob(".part-*.tmp")]
            stale += [p for p in self._part_files(kind) if _part_number(p) not in complete]
            for p in stale:
                p.unlink(missing_ok=True)
                removed.append(p)
        for d in (self.root, self.root / "histories"):  # atomic writes a kill interrupted
            for p in (d.glob(".*.tmp") if d.is_dir() else ()):
                p.unlink(missing_ok=True)
                removed.append(p)
        return removed

    def write_batch(self, batch: int, extrema: pd.DataFrame, events: pd.DataFrame,
                    failures: pd.DataFrame, units: dict) -> None:
        """Write one batch's parts; the extrema part last, as the completion marker.

        When a write fails (disk full, permissions), the parts of this batch already written
        are removed before the error propagates, so the directory holds only complete
        batches.
        """
        written = []
        try:
            for kind, df, meta in (("events", events, {"units": {"time": "s"}}),
                                   ("failures", failures, None),
                                   ("extrema", extrema, {"units": units})):
                path = self.part_path(kind, batch)
                write_table(df, path, meta)
                written.append(path)
        except BaseException:
            for path in written:
                try:
                    path.unlink()
                except OSError:
                    pass
            raise

    def _read_parts(self, kind: str, columns=None) -> pd.DataFrame:
        files = self._part_files(kind)
        if kind != "extrema":  # only parts of completed batches count
            done = self.completed_batches()
            files = [f for f in files if _part_number(f) in done]
        if not files:
            return pd.DataFrame()
        frames = [pq.read_table(f, columns=columns).to_pandas() for f in files]
        limit = self.case_limit()
        if limit is not None:  # an early stop: the campaign is the prefix [0, N_stop)
            frames = [f[f["case_id"] < limit] if "case_id" in f.columns else f for f in frames]
        frames = [f for f in frames if len(f)]
        if not frames:
            return pd.DataFrame(columns=columns) if columns else pd.DataFrame()
        return pd.concat(frames, ignore_index=True)

    def read_extrema(self, items=None) -> pd.DataFrame:
        """All extrema rows, sorted by (case_id, item) so order never depends on completion."""
        df = self._read_parts("extrema")
        if df.empty:
            return pd.DataFrame(columns=list(EXTREMA_COLUMNS))
        if items is not None:
            df = df[df["item"].isin(list(items))]
        return df.sort_values(["case_id", "item"], kind="mergesort").reset_index(drop=True)

    def read_events(self) -> pd.DataFrame:
        df = self._read_parts("events")
        if df.empty:
            return pd.DataFrame(columns=["case_id", "event", "time"])
        return df.sort_values(["case_id", "event"], kind="mergesort").reset_index(drop=True)

    def read_failures(self) -> pd.DataFrame:
        df = self._read_parts("failures")
        if df.empty:
            return pd.DataFrame(columns=["case_id", "error", "traceback"])
        return df.sort_values("case_id", kind="mergesort").reset_index(drop=True)

    def gather_failures(self) -> pd.DataFrame:
        """Write DIR/failures.parquet: every failure with the failed case's sampled inputs.

        Columns: ``case_id, error, traceback`` then the manifest row's columns (one per
        sampled parameter, their units in the ``units`` metadata); a case missing from the
        manifest gets nulls there.
        """
        df = self.read_failures()
        units = {}
        manifest = self.root / "manifest.parquet"
        if manifest.exists():
            from mcloads.inputs.manifest import read_manifest

            man, man_units = read_manifest(manifest)
            units = {k: v for k, v in man_units.items() if k != "case_id"}
            man = man[[c for c in man.columns if c == "case_id" or c not in df.columns]]
            df["case_id"] = df["case_id"].astype("int64")
            df = df.merge(man, on="case_id", how="left", sort=False)
        write_table(df, self.root / "failures.parquet", {"units": units} if units else None)
        return df

    def extrema_units(self) -> dict:
        files = self._part_files("extrema")
        return read_metadata(files[0]).get("units", {}) if files else {}

    def wide(self, column: str, items=None) -> pd.DataFrame:
        """One extrema column as a (case_id x item) table, case ids ascending."""
        df = self.read_extrema(items)
        return df.pivot(index="case_id", columns="item", values=column).sort_index()


PART_KINDS = ("extrema", "events", "failures")


def _part_number(path: Path) -> int:
    return int(Path(path).stem.split("-")[1])


def extrema_frame(case_ids, items, mx, mn, tmx, tmn) -> pd.DataFrame:
    """Long-format extrema table from (n_cases, n_items) arrays."""
    case_ids = np.asarray(case_ids, dtype=np.int64)
    n_c, n_i = len(case_ids), len(items)
    return pd.DataFrame({
        "case_id": np.repeat(case_ids, n_i),
        "item": np.tile(np.asarray(items, dtype=object), n_c),
        "max": np.asarray(mx, dtype=float).reshape(n_c * n_i),
        "min": np.asarray(mn, dtype=float).reshape(n_c * n_i),
        "t_max": np.asarray(tmx, dtype=float).reshape(n_c * n_i),
        "t_min": np.asarray(tmn, dtype=float).reshape(n_c * n_i),
    })
