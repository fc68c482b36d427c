"""The campaign directory: the contract between runner, statistics and reports.

Layout::

    DIR/campaign.toml          resolved config + [mcloads] record (seed, versions, config hash)
    DIR/manifest.parquet       every sampled parameter of every case (units in metadata)
    DIR/extrema/part-NNNNN.parquet   long format: case_id, item, max, min, t_max, t_min
    DIR/events/part-NNNNN.parquet    case_id, event, time [s] (release, liftoff, ...)
    DIR/failures/part-NNNNN.parquet  case_id, error, traceback (per batch)
    DIR/batches/part-NNNNN.json      the batch record: per part kind its rows, bytes, sha256
                                     and case ids (written before the extrema part)
    DIR/damaged/                     batches with a damaged part, set aside by a resume
    DIR/.mcloads.lock                the lock of the `mcloads run` writing DIR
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

Every part is verified when read (:meth:`CampaignStore.read_part`): its sha256, row count and
case ids against the batch record (a directory written before records: its Parquet footer);
a damaged part is a :class:`DamagedPartError` naming it, and a resume sets its whole batch
aside and re-runs its cases (:meth:`CampaignStore.set_aside_damaged`). One ``mcloads run`` at
a time writes a directory (:meth:`CampaignStore.lock`).

Resume works by case ids, not batch numbers: the completed cases are the case ids in the
complete extrema parts plus the failed cases recorded in complete batches
(:meth:`CampaignStore.completed_cases`); the runner re-batches the remaining cases and numbers
their parts from :meth:`CampaignStore.next_part` on, so the batch size may change between
runs.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sys
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from mcloads.models.errors import InputError

from mcloads.inputs.manifest import DECLARED_KEY, UNITS_KEY

from .tomlschema import read_toml

# ---- the directory contract: every file and key name the readers (statistics, reports)
# rely on. reports/ imports nothing of ours and keeps its own copy of these names;
# tests/test_directory_contract.py checks the two are equal.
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
"""Files of a campaign directory, by role."""
FOLDERS = {"extrema": "extrema", "events": "events", "failures": "failures",
           "batches": "batches", "damaged": "damaged", "model": "model",
           "histories": "histories"}
"""Folders of a campaign directory, by role."""
HISTORY_FILE = "case-{case_id:06d}.parquet"
"""Name of one rerun case's histories in ``DIR/histories/``."""
MODEL_TABLES = ("{axis}-{condition}-modes.parquet", "{axis}-{condition}-shapes.parquet")
"""Names of a model's mode table and mode shapes in ``DIR/model/``."""
METADATA_KEYS = {"units": UNITS_KEY, "events": b"mcloads.events", "declared": DECLARED_KEY,
                 "case_id": b"mcloads.case_id", "conventions": b"mcloads.conventions"}
"""Parquet schema-metadata keys: item/column units, a history's event times, the
manifest's declared distributions, a history's case id, ``items.parquet``'s units and
sign conventions (:func:`mcloads.campaign.items.sign_conventions`)."""
BASE_MOMENT_LABEL = "Base moment (launcher spring moment)"
"""``items.parquet`` ``label`` prefix of the launcher spring moment items (the base moment
on the pad) that the report tabulates first."""
EXTREMA_COLUMNS = ("case_id", "item", "max", "min", "t_max", "t_min")
"""Columns of the long extrema table (``DIR/extrema/part-*.parquet``)."""
EXTREMA_DTYPES = ("int64", "object", "float64", "float64", "float64", "float64")
EVENT_COLUMNS = ("case_id", "event", "time")
"""Columns of the events table (``DIR/events/part-*.parquet``): case id, name, time [s]."""
EVENT_DTYPES = ("int64", "object", "float64")
FAILURE_COLUMNS = ("case_id", "error", "traceback")
"""Columns of a failures part (``DIR/failures/part-*.parquet``)."""


class StoreError(InputError):
    """The campaign directory cannot be written or does not match the campaign."""


class StoreWriteError(StoreError, OSError):
    """Writing a file of the campaign directory failed (disk full, permissions): one clear
    message naming the file; the previous version of the file (if any) is unchanged.

    Both a :class:`StoreError` (the CLI prints it and exits with status 2) and an
    :class:`OSError` (``errno`` kept) for callers that handle OSErrors."""

    def __init__(self, path, exc: OSError):
        path = Path(path)
        cause = exc.strerror or str(exc)
        if exc.errno:
            cause += f" [errno {exc.errno}]"
        StoreError.__init__(self, str(path), "space and permission to write this file", None,
                            detail=f"{cause}; nothing was replaced: the previous "
                                   f"{path.name} (if any) is unchanged; free space and "
                                   "run the command again")
        self.errno, self.strerror, self.filename = exc.errno, exc.strerror, str(path)

    def __str__(self) -> str:
        return str(self.args[0])


class DamagedPartError(StoreError):
    """Part files of complete batches fail verification (content hash, size, footer, row
    count or case ids against the batch record); ``damaged`` lists ``(path, reason)``."""

    def __init__(self, root: Path, damaged: list[tuple[Path, str]]):
        self.damaged = list(damaged)
        root = Path(root)
        names = [f"{_rel(root, p)} is damaged ({why})" for p, why in self.damaged[:10]]
        more = f"; ... and {len(self.damaged) - 10} more" if len(self.damaged) > 10 else ""
        it = "it" if len(self.damaged) == 1 else "their batches"
        msg = (f"{root}: " + "; ".join(names) + more +
               f": {it} will be re-run on resume (run the campaign again into this directory: "
               "`mcloads run CONFIG --out " + str(root) + "`)")
        ValueError.__init__(self, msg)
        self.where, self.expected, self.found = str(root), "undamaged part files", None


class LockedError(StoreError):
    """Another ``mcloads run`` holds the campaign directory's lock."""


def _rel(root: Path, path: Path) -> str:
    try:
        return str(Path(path).relative_to(root))
    except ValueError:
        return str(path)


def _read_umask() -> int:
    mask = os.umask(0o022)  # read once at import (os.umask is process-wide: no later calls)
    os.umask(mask)
    return mask


_UMASK = _read_umask()


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (tmp file in the same directory, fsync, rename).

    An OSError (disk full, permissions) leaves ``path`` as it was and is raised as a
    :class:`StoreWriteError` naming the file."""
    path = Path(path)
    try:
        _atomic_write(path, data)
    except StoreWriteError:
        raise
    except OSError as exc:
        raise StoreWriteError(path, exc) from None


def _atomic_write(path: Path, data: bytes) -> None:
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


def table_bytes(df: pd.DataFrame, metadata: dict | None = None) -> bytes:
    """The Parquet file :func:`write_table` writes, as bytes."""
    table = pa.Table.from_pandas(df, preserve_index=False)
    meta = dict(table.schema.metadata or {})
    for key, value in (metadata or {}).items():
        meta[key.encode()] = json.dumps(value, sort_keys=True).encode()
    table = table.replace_schema_metadata(meta)
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, compression="zstd")
    return sink.getvalue().to_pybytes()


def write_table(df: pd.DataFrame, path: Path, metadata: dict | None = None) -> None:
    """Write a DataFrame as Parquet atomically; ``metadata`` goes to the schema as JSON."""
    atomic_write_bytes(path, table_bytes(df, metadata))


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
        return self.root / FILES["record"]

    @property
    def stop_path(self) -> Path:
        return self.root / FILES["stop"]

    def part_path(self, kind: str, batch: int) -> Path:
        return self.root / kind / f"part-{batch:05d}.parquet"

    def _part_files(self, kind: str) -> list[Path]:
        d = self.root / kind
        return sorted(d.glob("part-*.parquet")) if d.is_dir() else []

    def record_path(self, batch: int) -> Path:
        """The batch record ``DIR/batches/part-NNNNN.json``: per part kind its row count,
        byte size, sha256 and case ids (written before the extrema part)."""
        return self.root / RECORD_DIR / f"part-{batch:05d}.json"

    @property
    def lock_path(self) -> Path:
        return self.root / LOCK_NAME

    # ---- the lock: one run per directory ----------------------------------------------
    @contextmanager
    def lock(self, stream=None):
        """Hold ``DIR/.mcloads.lock`` for the block: one ``mcloads run`` per directory.

        The lock file (created atomically with ``os.link``, so it is never seen half
        written) records the holder's pid, host, process start and time. A lock held by a
        live process is a :class:`LockedError` naming the holder and the file. A stale
        lock is taken over with a message on ``stream`` (stderr): on this host when its
        pid is not alive (or is another process than the one that took it); from another
        host when it was neither taken nor refreshed (each written batch refreshes it) for
        :data:`STALE_LOCK_AGE_S` seconds.
        """
        stream = stream if stream is not None else sys.stderr
        self.prepare()  # the directory exists and is writable (else one StoreError)
        mine = json.dumps(_lock_info(), sort_keys=True).encode()
        for attempt in range(3):
            if self._try_lock(mine):
                break
            held, text = self._lock_holder()
            stale = _lock_stale(held)
            if stale is None:
                raise LockedError(str(self.lock_path), "a campaign directory no other "
                                  "`mcloads run` is writing", None,
                                  detail=f"locked by pid {held.get('pid')} on host "
                                         f"{held.get('host')!r} since {held.get('since')}; "
                                         "wait for that run to end (or stop it); a lock "
                                         "left by a dead run is taken over automatically")
            if self._take_over(text):
                print(f"mcloads: taking over the stale lock {self.lock_path} ({stale})",
                      file=stream)
        else:
            raise LockedError(str(self.lock_path), "a lock file this run can take", None,
                              detail="other runs keep taking it; try again")
        self._held = mine
        try:
            yield self
        finally:
            self._held = None
            try:
                if self.lock_path.read_bytes() == mine:
                    self.lock_path.unlink()
            except OSError:
                pass

    def _try_lock(self, content: bytes) -> bool:
        fd, tmp = tempfile.mkstemp(prefix=".mcloads.lock.", suffix=".tmp", dir=self.root)
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(content)
                fh.flush()
                os.fsync(fh.fileno())
            try:
                os.link(tmp, self.lock_path)
                return True
            except FileExistsError:
                return False
        except OSError as exc:
            raise StoreWriteError(self.lock_path, exc) from None
        finally:
            try:
                os.unlink(tmp)
            except OSError:
                pass

    def _lock_holder(self) -> tuple[dict, bytes]:
        try:
            text = self.lock_path.read_bytes()
        except FileNotFoundError:
            return {"gone": True}, b""
        try:
            held = json.loads(text)
            if not isinstance(held, dict):
                raise ValueError
        except ValueError:
            held = {"unreadable": True}
        try:
            held["mtime"] = self.lock_path.stat().st_mtime
        except OSError:
            held["mtime"] = 0.0
        return held, text

    def _take_over(self, text: bytes) -> bool:
        """Move the stale lock (whose content was ``text``) aside; False when it changed."""
        aside = self.root / f".mcloads.lock.stale-{os.getpid()}-{time.time_ns()}"
        try:
            os.rename(self.lock_path, aside)
        except FileNotFoundError:
            return False
        try:
            if aside.read_bytes() != text:  # another run took it meanwhile: put it back
                try:
                    os.link(aside, self.lock_path)
                except FileExistsError:
                    pass
                return False
            return True
        finally:
            aside.unlink(missing_ok=True)

    def refresh_lock(self) -> None:
        """Touch the lock file held by this store (a heartbeat for other hosts)."""
        if getattr(self, "_held", None):
            try:
                os.utime(self.lock_path)
            except OSError:
                pass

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
        """Case ids done: in a complete extrema part, or failed in a complete batch.

        The case ids come from the batch records (no part file is read); a part without a
        record (a directory written before records existed) is read, verified."""
        return self.case_ids(("extrema", "failures"))

    def case_ids(self, kinds=("extrema",)) -> set[int]:
        """Case ids in the complete batches' parts of ``kinds`` (``"extrema"``: the cases
        with results; ``"failures"``: the failed cases), from the batch records: the cost
        is one small JSON file per batch, whatever the number of items."""
        done: set[int] = set()
        complete = self.completed_batches()
        damaged = []
        for kind in kinds:
            for f in self._part_files(kind):
                b = _part_number(f)
                if b not in complete:
                    continue
                rec = self.read_record(b).get(kind)
                if rec is not None and "case_ids" in rec:
                    done.update(int(c) for c in rec["case_ids"])
                    continue
                try:
                    table = self.read_part(f, columns=["case_id"])
                except DamagedPartError as err:
                    damaged += err.damaged
                    continue
                done.update(int(c) for c in table.column("case_id").to_pylist())
        if damaged:
            raise DamagedPartError(self.root, damaged)
        limit = self.case_limit()
        return done if limit is None else {c for c in done if c < limit}

    # ---- batch records and verification ----------------------------------------------
    def read_record(self, batch: int) -> dict:
        """``{kind: {"rows", "bytes", "sha256", "case_ids"}}`` of a batch ({} without a
        record: a directory written before records, or a record that is unreadable)."""
        parts = self._record(batch).get("parts")
        return parts if isinstance(parts, dict) else {}

    def _record(self, batch: int) -> dict:
        """The whole batch record (``{}`` when missing or unreadable)."""
        try:
            rec = json.loads(self.record_path(batch).read_bytes())
        except (OSError, ValueError):
            return {}
        return rec if isinstance(rec, dict) else {}

    def _check_part(self, path: Path, columns=None, record: dict | None = None):
        """``(table, None)`` or ``(None, reason)`` for one part file."""
        path = Path(path)
        kind = path.parent.name
        rec = (self.read_record(_part_number(path)) if record is None else record).get(kind)
        try:
            data = path.read_bytes()
        except OSError as exc:
            return None, f"unreadable: {exc.strerror or exc}"
        if rec is not None:
            if hashlib.sha256(data).hexdigest() != rec.get("sha256"):
                size = ("" if len(data) == rec.get("bytes") else
                        f", {len(data)} bytes where {rec.get('bytes')} were written")
                return None, f"sha256 mismatch{size}"
        try:
            table = pq.read_table(pa.BufferReader(data), columns=columns)
        except (pa.ArrowException, OSError, ValueError) as exc:
            text = (str(exc).strip().splitlines() or [""])[0][:160]
            return None, f"not a readable Parquet file: {text}"
        if rec is not None:
            if "rows" in rec and table.num_rows != rec["rows"]:
                return None, f"{table.num_rows} rows where {rec['rows']} were written"
            if "case_ids" in rec and "case_id" in table.column_names:
                ids = np.unique(table.column("case_id").to_numpy()).tolist()
                if ids != sorted(int(c) for c in rec["case_ids"]):
                    return None, "case ids differ from its batch record"
        return table, None

    def read_part(self, path: Path, columns=None) -> pa.Table:
        """One part file, verified (against its batch record when there is one: sha256,
        rows, case ids; else its Parquet footer); :class:`DamagedPartError` otherwise."""
        table, why = self._check_part(path, columns)
        if why is not None:
            raise DamagedPartError(self.root, [(Path(path), why)])
        return table

    def damaged_parts(self) -> list[tuple[Path, str]]:
        """``(path, reason)`` of every part of a complete batch that fails verification."""
        complete = self.completed_batches()
        out = []
        for kind in PART_KINDS:
            for f in self._part_files(kind):
                if _part_number(f) in complete:
                    _, why = self._check_part(f, columns=["case_id"])
                    if why is not None:
                        out.append((f, why))
        return out

    def verify_parts(self) -> None:
        """:class:`DamagedPartError` naming every damaged part of a complete batch."""
        damaged = self.damaged_parts()
        if damaged:
            raise DamagedPartError(self.root, damaged)

    def set_aside_damaged(self, stream=None) -> list[Path]:
        """Move every batch with a damaged part (all its parts and its record) to
        ``DIR/damaged/``, so a resume re-runs its cases; one message per batch on
        ``stream`` (stderr). Returns the moved files (their old paths)."""
        stream = stream if stream is not None else sys.stderr
        damaged = self.damaged_parts()
        moved: list[Path] = []
        stamp = time.strftime("%Y%m%dT%H%M%S")
        for batch in sorted({_part_number(f) for f, _ in damaged}):
            why = "; ".join(f"{_rel(self.root, f)} is damaged ({r})"
                            for f, r in damaged if _part_number(f) == batch)
            dest = self.root / DAMAGED_DIR / f"{stamp}-batch-{batch:05d}"
            for path in [self.part_path(k, batch) for k in PART_KINDS] + \
                    [self.record_path(batch)]:
                if path.exists():
                    dest.mkdir(parents=True, exist_ok=True)
                    os.replace(path, dest / f"{path.parent.name}-{path.name}")
                    moved.append(path)
            print(f"mcloads: {why}: its batch is moved to {dest} and its cases re-run",
                  file=stream)
        return moved

    def next_part(self) -> int:
        """The first part number after every part file present (of any kind)."""
        numbers = [_part_number(p) for kind in PART_KINDS for p in self._part_files(kind)]
        return max(numbers) + 1 if numbers else 0

    def clean_incomplete(self) -> list[Path]:
        """Remove parts of incomplete batches and stale temporary files (a killed run's),
        and set aside batches with a damaged part (:meth:`set_aside_damaged`), so that a
        resume re-runs their cases."""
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
        d = self.root / RECORD_DIR
        if d.is_dir():
            stale = list(d.glob(".part-*.tmp"))
            stale += [p for p in sorted(d.glob("part-*.json")) if _part_number(p) not in complete]
            for p in stale:
                p.unlink(missing_ok=True)
                removed.append(p)
        removed += self.set_aside_damaged()
        for d in (self.root, self.root / "histories"):  # atomic writes a kill interrupted
            for p in (d.glob(".*.tmp") if d.is_dir() else ()):
                p.unlink(missing_ok=True)
                removed.append(p)
        return removed

    def write_batch(self, batch: int, extrema: pd.DataFrame, events: pd.DataFrame,
                    failures: pd.DataFrame, units: dict) -> None:
        """Write one batch's parts (:func:`encode_batch`, then :meth:`write_encoded`)."""
        self.write_encoded(batch, encode_batch(extrema, events, failures, units))

    def write_encoded(self, batch: int, encoded: dict) -> None:
        """Write one batch encoded by :func:`encode_batch` (on a worker, or here): its
        record, then its parts, the extrema part last, as the completion marker.

        When a write fails (disk full, permissions), the parts of this batch already written
        are removed before the error propagates, so the directory holds only complete
        batches.
        """
        written = []
        record = {"batch": int(batch), **encoded["record"]}
        record_bytes = json.dumps(record, sort_keys=True).encode()
        try:
            for kind in ("events", "failures", "extrema"):
                if kind == "extrema":  # the record before the completion marker
                    atomic_write_bytes(self.record_path(batch), record_bytes)
                    written.append(self.record_path(batch))
                path = self.part_path(kind, batch)
                atomic_write_bytes(path, encoded["parts"][kind])
                written.append(path)
            self.refresh_lock()
        except BaseException:
            for path in written:
                try:
                    path.unlink()
                except OSError:
                    pass
            raise

    def _read_parts(self, kind: str, columns=None, cases=None) -> pd.DataFrame:
        files = self._part_files(kind)
        if kind != "extrema":  # only parts of completed batches count
            done = self.completed_batches()
            files = [f for f in files if _part_number(f) in done]
        if cases is not None:  # only the parts whose batch record lists one of the cases
            want = {int(c) for c in cases}

            def holds(f):
                ids = self.read_record(_part_number(f)).get(kind, {}).get("case_ids")
                return ids is None or not want.isdisjoint(int(c) for c in ids)
            files = [f for f in files if holds(f)]
        if not files:
            return pd.DataFrame()
        frames, damaged = [], []
        for f in files:
            table, why = self._check_part(f, columns)
            if why is not None:
                damaged.append((f, why))
            elif not damaged:
                frames.append(table.to_pandas())
        if damaged:
            raise DamagedPartError(self.root, damaged)
        limit = self.case_limit()
        if limit is not None:  # an early stop: the campaign is the prefix [0, N_stop)
            frames = [f[f["case_id"] < limit] if "case_id" in f.columns else f for f in frames]
        frames = [f for f in frames if len(f)]
        if not frames:
            return pd.DataFrame(columns=columns) if columns else pd.DataFrame()
        return pd.concat(frames, ignore_index=True)

    def read_extrema(self, items=None, cases=None) -> pd.DataFrame:
        """All extrema rows, sorted by (case_id, item) so order never depends on completion.

        ``items`` / ``cases``: only these items / case ids (``cases`` reads only the parts
        whose batch record lists them, each verified as always)."""
        df = self._read_parts("extrema", cases=cases)
        if df.empty:
            return pd.DataFrame(columns=list(EXTREMA_COLUMNS))
        if items is not None:
            df = df[df["item"].isin(list(items))]
        if cases is not None:
            df = df[df["case_id"].isin([int(c) for c in cases])]
        return df.sort_values(["case_id", "item"], kind="mergesort").reset_index(drop=True)

    def extrema_arrays(self, order=(), columns=("max", "min", "t_max", "t_min")):
        """The extrema as dense ``(n_cases, n_items)`` arrays, streamed part by part.

        Returns ``(case_ids, items, arrays, duplicates)``: the case ids with extrema,
        ascending; the items present, those of ``order`` first in its order, then the rest
        sorted by name; ``{column: float64 array}`` (NaN where a case lacks an item); the
        number of repeated ``(case_id, item)`` rows left out (the first row in part order
        is kept). The values are those of :meth:`read_extrema` pivoted, without its long
        table: the memory is the dense arrays and one part at a time, which a 20,000-case
        campaign of 1,178 items needs 0.75 GB for where the long table took several GB.
        Each part is verified as :meth:`read_part` does.
        """
        files = self._part_files("extrema")
        limit = self.case_limit()
        ids: set[int] = set()
        for f in files:  # the case ids from the batch records: no part read for them
            rec = self.read_record(_part_number(f)).get("extrema")
            if rec is None or "case_ids" not in rec:
                ids = None
                break
            ids.update(int(c) for c in rec["case_ids"])
        tables = {}
        if ids is None:  # a directory written before batch records: read the ids once
            ids = set()
            for f in files:
                tables[f] = self.read_part(f)
                ids.update(tables[f].column("case_id").to_numpy().tolist())
        if limit is not None:
            ids = {c for c in ids if c < limit}
        case_ids = np.array(sorted(ids), dtype=np.int64)
        names = list(dict.fromkeys(str(n) for n in order))
        index = {n: j for j, n in enumerate(names)}
        cap = max(len(names), 1)

        def alloc(n_cols):  # F-ordered, as the pivoted frame's to_numpy() gives
            return np.full((n_cols, len(case_ids)), np.nan).T

        arrays = {c: alloc(cap) for c in columns}
        filled = np.zeros((len(case_ids), cap), dtype=bool)
        duplicates = 0
        damaged = []
        for f in files:
            table = tables.pop(f, None)
            if table is None:
                table, why = self._check_part(f)
                if why is not None:
                    damaged.append((f, why))
                    continue
            if damaged or not table.num_rows:
                continue
            cid = table.column("case_id").to_numpy()
            keep = np.ones(len(cid), dtype=bool) if limit is None else cid < limit
            item_col = table.column("item").combine_chunks()
            if not pa.types.is_dictionary(item_col.type):
                item_col = item_col.dictionary_encode()
            local = [str(n) for n in item_col.dictionary.to_pylist()]
            for n in local:
                if n not in index:
                    index[n] = len(names)
                    names.append(n)
            if len(names) > cap:  # an item the order did not name: widen the arrays
                grow = max(len(names), 2 * cap) - cap
                for c in columns:
                    wider = alloc(cap + grow)
                    wider[:, :cap] = arrays[c]
                    arrays[c] = wider
                filled = np.concatenate([filled, np.zeros((len(case_ids), grow), bool)], 1)
                cap += grow
            to_global = np.array([index[n] for n in local], dtype=np.int64)
            cols = to_global[item_col.indices.to_numpy(zero_copy_only=False)]
            rows = np.minimum(np.searchsorted(case_ids, cid), max(len(case_ids) - 1, 0))
            keep &= case_ids[rows] == cid if len(case_ids) else False
            flat = rows * cap + cols
            first = np.zeros(len(cid), dtype=bool)  # the first row of each (case, item)
            _, at = np.unique(np.where(keep, flat, -1), return_index=True)
            first[at] = True
            sel = keep & first
            sel[sel] &= ~filled[rows[sel], cols[sel]]
            duplicates += int(keep.sum() - sel.sum())
            r, k = rows[sel], cols[sel]
            filled[r, k] = True
            for c in columns:
                arrays[c][r, k] = table.column(c).to_numpy()[sel]
        if damaged:
            raise DamagedPartError(self.root, damaged)
        present = filled[:, :len(names)].any(axis=0)
        has_rows = filled.any(axis=1)
        named = set(index) & {str(n) for n in order}
        ordered = [j for j in range(len(names)) if present[j] and names[j] in named]
        extra = sorted((j for j in range(len(names)) if present[j] and names[j] not in named),
                       key=lambda j: names[j])
        pick = ordered + extra
        if pick != list(range(cap)) or not has_rows.all():
            rows = np.flatnonzero(has_rows)
            for c in columns:
                sub = alloc(len(pick)) if len(rows) == len(case_ids) else \
                    np.full((len(pick), len(rows)), np.nan).T
                sub[:] = arrays[c][np.ix_(rows, pick)]
                arrays[c] = sub
            case_ids = case_ids[rows]
        return case_ids, [names[j] for j in pick], arrays, duplicates

    def event_times(self, event: str) -> dict | None:
        """``{"n", "mean", "min", "max"}`` of one event's times [s] over the complete
        batches (None when no case has it), from the batch records; a batch whose record
        predates these summaries has its events part read (verified)."""
        n, total, lo, hi = 0, 0.0, np.inf, -np.inf
        limit = self.case_limit()
        for b in sorted(self.completed_batches()):
            summary = self._record(b).get("event_times")
            if limit is not None or not isinstance(summary, dict):
                part = self.part_path("events", b)
                if not part.exists():
                    continue
                df = self.read_part(part).to_pandas()
                if limit is not None and len(df):
                    df = df[df["case_id"] < limit]
                summary = event_summary(df)
            s = summary.get(event)
            if isinstance(s, dict):
                n += int(s["n"])
                total += float(s["sum"])
                lo, hi = min(lo, float(s["min"])), max(hi, float(s["max"]))
        return None if n == 0 else {"n": n, "mean": total / n, "min": lo, "max": hi}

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
        manifest = self.root / FILES["manifest"]
        if manifest.exists():
            from mcloads.inputs.manifest import read_manifest

            man, man_units = read_manifest(manifest)
            units = {k: v for k, v in man_units.items() if k != "case_id"}
            man = man[[c for c in man.columns if c == "case_id" or c not in df.columns]]
            df["case_id"] = df["case_id"].astype("int64")
            df = df.merge(man, on="case_id", how="left", sort=False)
        write_table(df, self.root / FILES["failures"], {"units": units} if units else None)
        return df

    def extrema_units(self) -> dict:
        files = self._part_files("extrema")
        if not files:
            return {}
        try:
            return read_metadata(files[0]).get("units", {})
        except (pa.ArrowException, OSError, ValueError) as exc:
            raise DamagedPartError(self.root, [(files[0], f"not a readable Parquet file: "
                                                f"{str(exc)[:160]}")]) from None

    def wide(self, column: str, items=None) -> pd.DataFrame:
        """One extrema column as a (case_id x item) table, case ids ascending."""
        df = self.read_extrema(items)
        return df.pivot(index="case_id", columns="item", values=column).sort_index()


PART_KINDS = ("extrema", "events", "failures")
RECORD_DIR = "batches"     # DIR/batches/part-NNNNN.json: the batch records
DAMAGED_DIR = "damaged"    # damaged parts moved here on resume (kept for inspection)
LOCK_NAME = ".mcloads.lock"
STALE_LOCK_AGE_S = 12 * 3600  # a lock from another host, not refreshed this long, is stale


def _proc_start(pid: int) -> str | None:
    """The start time of process ``pid`` (Linux clock ticks since boot) or None."""
    try:
        with open(f"/proc/{int(pid)}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError, ValueError):
        return None


def _lock_info() -> dict:
    return {"pid": os.getpid(), "host": socket.gethostname(), "start": _proc_start(os.getpid()),
            "since": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "time": time.time()}


def _lock_stale(held: dict) -> str | None:
    """Why the lock described by ``held`` is stale, or None when its holder may be alive."""
    if held.get("gone"):
        return "released meanwhile"
    if held.get("unreadable"):
        age = time.time() - float(held.get("mtime", 0.0))
        return f"unreadable, {age:.0f} s old" if age > 60 else None
    pid, host = held.get("pid"), held.get("host")
    if host == socket.gethostname() and isinstance(pid, int):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return f"pid {pid} on this host is not running"
        except PermissionError:
            pass  # alive, another user's
        start = held.get("start")
        now = _proc_start(pid)
        if start is not None and now is not None and start != now:
            return f"pid {pid} on this host is another process now"
        return None
    age = time.time() - max(float(held.get("mtime", 0.0)), float(held.get("time", 0.0) or 0.0))
    if age > STALE_LOCK_AGE_S:
        return (f"held by pid {pid} on host {host!r}, not refreshed for {age / 3600:.1f} h "
                f"(> {STALE_LOCK_AGE_S / 3600:g} h)")
    return None


def encode_batch(extrema: pd.DataFrame, events: pd.DataFrame, failures: pd.DataFrame,
                 units: dict) -> dict:
    """One batch's part files as bytes and its record (without the batch number):
    ``{"parts": {kind: bytes}, "record": {"parts": {kind: {rows, bytes, sha256, case_ids}},
    "event_times": ...}}``. A worker encodes its own batch (``dispatch.run_batch``), so the
    client, which alone writes the directory, only writes bytes
    (:meth:`CampaignStore.write_encoded`)."""
    frames = {"events": (events, {"units": {"time": "s"}}), "failures": (failures, None),
              "extrema": (extrema, {"units": units})}
    parts = {kind: table_bytes(df, meta) for kind, (df, meta) in frames.items()}
    record = {"parts": {
        kind: {"rows": int(len(df)), "bytes": len(parts[kind]),
               "sha256": hashlib.sha256(parts[kind]).hexdigest(),
               "case_ids": np.unique(df["case_id"].to_numpy(dtype=np.int64)).tolist()
               if "case_id" in df.columns else []}
        for kind, (df, _) in frames.items()}, "event_times": event_summary(events)}
    return {"parts": parts, "record": record}


def decode_part(data: bytes) -> pd.DataFrame:
    """A part file's bytes (:func:`encode_batch`) as the frame they encode."""
    return pq.read_table(pa.BufferReader(data)).to_pandas()


def event_summary(events: pd.DataFrame) -> dict:
    """``{event: {"n", "sum", "min", "max"}}`` of a batch's event times [s] (the batch
    record keeps it, so ``mcloads status`` reads no events part)."""
    out = {}
    if not len(events) or "event" not in events.columns:
        return out
    names = events["event"].to_numpy(dtype=object).astype(str)
    times = events["time"].to_numpy(dtype=float)
    for name in np.unique(names):
        t = times[(names == name) & np.isfinite(times)]
        if len(t):
            out[str(name)] = {"n": int(len(t)), "sum": float(t.sum()), "min": float(t.min()),
                              "max": float(t.max())}
    return out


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


RECORD = FILES["record"]


def read_campaign_record(out_dir: str | Path, *, require_record: bool = True) -> dict:
    """The parsed ``DIR/campaign.toml`` of a campaign directory (written by ``mcloads run``).

    The one reader of campaign records (run's resume check, ``status``, ``stats``,
    ``rerun``, ``report``): a missing directory or record, a record that is a directory,
    not UTF-8 or not valid TOML, and (``require_record``) one without the ``[mcloads]``
    table are :class:`InputError` s naming the path, never tracebacks.
    """
    out_dir = Path(out_dir)
    path = out_dir / RECORD
    if not out_dir.is_dir():
        raise InputError(str(out_dir), "a campaign directory (written by mcloads run)", None,
                         detail="not a directory" if out_dir.exists() else "no such directory")
    if not path.exists():
        raise InputError(str(out_dir), f"a campaign directory (with {RECORD}, written by "
                         "mcloads run)", None, detail=f"no {RECORD} there")
    raw = read_toml(path, "campaign record (written by mcloads run)")
    if require_record and not isinstance(raw.get("mcloads"), dict):
        raise InputError(f"{path}: [mcloads]", "the campaign record table written by mcloads "
                         "run (config_hash, seed, cases, event, ...)", None,
                         detail="missing: not a campaign directory written by mcloads run, "
                                "or its campaign.toml was replaced")
    return raw
