"""``mcloads run``: validate, build the models once, dispatch batches, store, summarise.

The output directory defaults to ``./mcloads-campaigns/<campaign-name-slug>`` (see
:func:`default_out_dir`). Running again on an existing directory resumes by case ids: the
completed cases are those in complete extrema parts plus the failed cases recorded in
complete batches; the remaining cases are re-batched with the current batch size and their
parts numbered after the highest part present, so a resumed or extended campaign (more
``cases`` with random sampling) may use another batch size.

Identity: a directory is either resumed (the recorded config hash is the current one: same
results-determining config, same vehicle files, same contents of every user data file the
inputs read, :attr:`CampaignConfig.config_hash`) or refused, with a message naming what
changed (a data file by its full path and kind, or the config keys). ``force=True`` starts
over in the directory: every result of the previous campaign (every entry of DIR whose name
does not start with ``.``: parts, manifest, statistics, reports, histories, stop.json, the
record) is moved aside into ``DIR/.superseded-<UTC timestamp>/`` before any case of the new
campaign runs (:func:`supersede`; nothing is deleted); the directory then holds only the new
campaign, never a mix of two.

Early stop (``[statistics] stop``, :class:`~mcloads.campaign.config.StopConfig`): at the
case-id prefixes N = min_cases, min_cases + every, ..., as soon as every case with id < N is
complete (whatever order the batches complete in), the monitored design values are computed
on that prefix (:class:`~mcloads.campaign.statistics.convergence.StopMonitor`); at the first
N where they have converged the queued batches are cancelled, those in flight discarded,
and ``DIR/stop.json`` records ``stopped_at = N``: from then on the campaign is the prefix
[0, N) for every reader (:meth:`CampaignStore.case_limit`). Resuming a stopped campaign
with the same stop option runs nothing (more ``--cases`` too: the decision on the prefixes
is the same, so it stops at the same N); with another stop option (``--force``, the option
is part of the config hash) or none, the record is dropped and the rule re-evaluated.
"""

from __future__ import annotations

import os
import platform
import re
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from mcloads.models.errors import InputError

from . import __version__
from .config import CampaignConfig, results_hash_input, vehicle_digest
from .dispatch import BatchOutput, Dispatcher, Progress, batch_cases, blas_threads
from .events import get_event
from .memory import memory_batch_size
from .store import FILES, CampaignStore, StoreError, read_campaign_record
from .tomlwrite import dumps

DEFAULT_ROOT = Path("mcloads-campaigns")
SMOKE_CASES = 16
MAX_FAILURE_LINES = 10


def slug(name: str) -> str:
    """A file-system-safe directory name derived from a campaign name."""
    s = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-._").lower()
    return s[:80] or "campaign"


def default_out_dir(cfg: CampaignConfig, smoke: bool = False) -> Path:
    """``./mcloads-campaigns/<slug(name)>`` (``-smoke`` appended for smoke runs)."""
    return DEFAULT_ROOT / (slug(cfg.name) + ("-smoke" if smoke else ""))


def software_versions() -> dict:
    """Versions of mcloads, Python and the numerical stack, for the campaign record."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"mcloads": __version__, "python": platform.python_version()}
    for dist in ("numpy", "scipy", "pandas", "pyarrow", "dask", "distributed"):
        try:
            out[dist] = version(dist)
        except PackageNotFoundError:
            out[dist] = "not installed"
    return out


def campaign_record(cfg: CampaignConfig, smoke: bool) -> str:
    """Text of DIR/campaign.toml: the resolved config plus the [mcloads] record."""
    raw = dict(cfg.raw)
    raw.pop("mcloads", None)
    files = cfg.data_files
    vehicle = vehicle_digest(cfg.model.vehicle)
    raw["mcloads"] = {
        "config_hash": cfg.config_hash,
        "seed": cfg.seed,
        "cases": cfg.cases,
        "smoke": bool(smoke),
        "units": cfg.units,
        "event": cfg.event,
        "source": cfg.source,
        # relative input paths (curve libraries, soundings) resolve against this folder
        "base_dir": (str(Path(cfg.source).resolve().parent) if not cfg.source.startswith("<")
                     else str(Path.cwd())),
        "versions": software_versions(),
    }
    # the values the run used where the file left a key to its default (for the report;
    # [mcloads] is not part of the config hash)
    raw["mcloads"]["resolved"] = {"campaign.sampling": cfg.sampling,
                                  "outputs.recovery": cfg.outputs.recovery,
                                  "model.vehicle": cfg.model.vehicle,
                                  **{f"model.{axis}_modes": rule
                                     for axis, rule in cfg.model.mode_rule}}
    # what the report says of the event (reports/ reads files only, never the registry)
    event = get_event(cfg.event)
    raw["mcloads"]["event_labels"] = {"title": event.title, **event.labels}
    if vehicle is not None:
        raw["mcloads"]["vehicle_sha256"] = vehicle
    if files:  # the user data files read, by their name in the config (part of the hash)
        raw["mcloads"]["data_files"] = files
    return dumps(raw)


@dataclass
class RunSummary:
    out_dir: Path
    cases: int
    done: int
    failed: int
    skipped_batches: int
    seconds: float
    smoke: bool
    timings: dict = field(default_factory=dict)
    resumed_cases: int = 0   # cases found complete (or failed) in the directory at start
    run_cases: int = 0       # cases dispatched by this run
    failures: list = field(default_factory=list)  # (case_id, error) of every failed case
    stopped_at: int | None = None  # early stop: the campaign is the case-id prefix [0, N)
    stop_line: str = ""
    superseded: Path | None = None  # --force: where the previous campaign was moved
    memory_line: str = ""  # batches made smaller than [run] batch_size to fit the memory

    def lines(self) -> list[str]:
        rate = (self.done / self.seconds) if self.seconds > 0 else 0.0
        out = [f"mcloads: campaign {'(SMOKE RUN) ' if self.smoke else ''}finished in "
               f"{self.seconds:.1f} s: {self.done} of {self.cases} cases done, "
               f"{self.failed} failed ({rate:.1f} cases/s)"]
        if self.stop_line:
            out.append(self.stop_line)
        if self.memory_line:
            out.append(self.memory_line)
        if self.superseded is not None:
            out.append(f"mcloads: --force: the previous campaign of this directory was moved "
                       f"to {self.superseded}")
        if self.resumed_cases or self.skipped_batches:
            out.append(f"mcloads: resumed: {self.resumed_cases} cases of "
                       f"{self.skipped_batches} completed batches were kept, "
                       f"{self.run_cases} cases run now")
        if self.timings:
            total = sum(self.timings.values()) or 1.0
            parts = ", ".join(f"{k} {v:.2f} s ({100 * v / total:.0f} %)"
                              for k, v in sorted(self.timings.items(), key=lambda kv: -kv[1]))
            out.append(f"mcloads: time in batches: {parts}")
        if self.failed:
            out.append(f"mcloads: {self.failed} cases failed; see {self.out_dir / FILES['failures']}")
            for cid, err in self.failures[:MAX_FAILURE_LINES]:
                out.append(f"mcloads:   case {cid}: {err}")
            if len(self.failures) > MAX_FAILURE_LINES:
                out.append(f"mcloads:   ... and {len(self.failures) - MAX_FAILURE_LINES} more")
        out.append(f"mcloads: results in {self.out_dir}")
        return out


def run_campaign(cfg: CampaignConfig, out_dir: Path | None = None, *, workers: int = 2,
                 scheduler: str | None = None, resume: bool = True, force: bool = False,
                 smoke: bool = False, build_context=None, progress_stream=None,
                 after_write=None, connect_timeout_s=None,
                 worker_timeout_s: float = 120.0, reporter=None) -> RunSummary:
    """Run (or resume) a campaign into ``out_dir``.

    Parameters
    ----------
    cfg : CampaignConfig
        Validated campaign (apply ``--cases`` / ``--batch-size`` overrides first).
    out_dir : Path, optional
        Output directory (default :func:`default_out_dir`).
    workers : int
        Local worker processes; 0 runs synchronously in this process.
    scheduler : str, optional
        Address of an existing Dask scheduler (``tcp://host:port``).
    resume : bool
        Keep completed batches of an existing directory (default). With False an existing
        campaign directory is an error.
    force : bool
        Start over in an existing directory: the previous campaign's results are moved
        aside (:func:`supersede`) before any case runs, whatever its config hash.
    build_context : callable, optional
        ``build_context(cfg) -> BatchContext``; default :func:`mcloads.campaign.events.build_context`.
    after_write : callable, optional
        Called with each written :class:`BatchOutput` (tests use it to interrupt runs).
    connect_timeout_s, worker_timeout_s : optional
        With ``scheduler``: how long to wait for the scheduler to answer (default Dask's
        ``distributed.comm.timeouts.connect``, 30 s) and for its first worker (120 s). The
        scheduler is attached before any model is built or file written; a failure is a
        :class:`~mcloads.campaign.dispatch.SchedulerError`.
    reporter : PhaseReporter, optional
        The live display of the run's phases (:mod:`mcloads.campaign.progress`): models,
        workers, cases. Without it, ``progress_stream`` gets the cases' progress only.
    """
    t0 = time.monotonic()
    out_dir = Path(out_dir) if out_dir is not None else default_out_dir(cfg, smoke)
    store = CampaignStore(out_dir)
    resuming = store.exists()
    if resuming:
        if not resume:
            raise StoreError(str(out_dir), "a new directory (or --resume)", None,
                             detail="a campaign is already there")
        recorded = store.recorded_hash()
        if recorded != cfg.config_hash and not force:
            raise identity_error(cfg, store, recorded)
    dispatcher = Dispatcher(workers=workers, scheduler=scheduler, retries=cfg.run.retries,
                            worker_timeout_s=worker_timeout_s,
                            connect_timeout_s=connect_timeout_s)
    if reporter is not None and scheduler is not None:
        reporter.phase("workers", label=f"connecting to {scheduler}")
    dispatcher.connect()  # an external cluster answers, with a worker, before any work
    try:
        with store.lock():  # one run per directory: a second one is refused (LockedError)
            return _run(cfg, store, out_dir, resuming, dispatcher, t0, smoke, build_context,
                        progress_stream, after_write, force, reporter)
    finally:
        dispatcher.close()


def _run(cfg, store, out_dir, resuming, dispatcher, t0, smoke, build_context,
         progress_stream, after_write, force=False, reporter=None) -> RunSummary:
    store.prepare()  # writable? (before any model is built or case runs)
    if reporter is not None:
        reporter.phase("models")
    if build_context is None:
        from .events import build_context
    # The models (eigen solutions, static flexibility) are built once here and shipped to
    # every worker. LAPACK's results depend in the last bits on its thread count, so they
    # are built with one BLAS thread, as the workers run: a resumed run in another process
    # (with another OPENBLAS_NUM_THREADS) then builds bitwise the same models.
    context = build_campaign_context(cfg, build_context)

    superseded = None
    if resuming and force:  # start over: the previous campaign moved aside, nothing mixed
        with _store_errors(out_dir):
            superseded = supersede(out_dir)
        resuming = False
    rule = cfg.statistics.stop
    with _store_errors(out_dir):
        if resuming:
            store.clean_incomplete()  # parts of a batch a killed run left half written
        prior = store.read_stop()  # StoreError when unreadable
        if prior is not None and (rule is None or prior.get("rule") != rule.as_dict()):
            store.clear_stop()  # another stop option, or none: the rule decides again
            prior = None
        store.write_config(campaign_record(cfg, smoke))
        context.write_static_outputs(store)
        complete_batches = len(store.completed_batches())
        done_cases = {c for c in store.completed_cases() if 0 <= c < cfg.cases}
        first_part = store.next_part()
    stop = _EarlyStop(cfg, store, context, done_cases) if rule is not None and prior is None \
        else None
    stopped_at = prior["stopped_at"] if prior is not None else None
    stop_line = (f"mcloads: campaign stopped early at N = {stopped_at} ({store.stop_path.name}: "
                 f"{prior.get('reason', '')}); nothing to run: the campaign is cases 0 .. "
                 f"{stopped_at - 1}" if prior is not None else "")
    if stop is not None:
        with _store_errors(out_dir):
            if stop.advance(()):  # a resumed campaign may have converged already
                stopped_at, stop_line = stop.n, stop.line()
    remaining = [c for c in range(cfg.cases) if c not in done_cases
                 and (stopped_at is None or c < stopped_at)]
    external = dispatcher.scheduler is not None
    batch_size, memory_line = memory_batch_size(
        context, cfg.run.batch_size, None if external else max(1, dispatcher.workers),
        worker_limit=dispatcher.worker_memory() if external else None)
    if memory_line and reporter is not None:
        reporter.note(memory_line)  # at the start, not only in the closing summary
    todo = batch_cases(remaining, batch_size, first=first_part)
    progress = Progress(cfg.cases, done=len(done_cases), stream=progress_stream,
                        reporter=reporter)

    def start_cases() -> None:  # the dispatcher's workers are up: the cases phase
        if reporter is not None:
            reporter.phase("cases", total=cfg.cases, done=progress.done)
    timings: dict[str, float] = {}
    units = context.extrema_units()

    def on_result(out: BatchOutput) -> bool:
        nonlocal stopped_at, stop_line
        with _store_errors(out_dir):
            if out.encoded is not None:  # encoded by the worker: the client writes bytes
                store.write_encoded(out.batch, out.encoded)
            else:
                store.write_batch(out.batch, out.extrema, out.events, out.failures, units)
        for k, v in out.seconds.items():
            timings[k] = timings.get(k, 0.0) + v
        failed = len(out.case_ids("failures"))
        progress.update(len(out.case_ids()) + failed, failed=failed)
        if after_write is not None:
            after_write(out)
        if stop is not None and stopped_at is None:
            with _store_errors(out_dir):
                if stop.advance([out]):
                    stopped_at, stop_line = stop.n, stop.line()
                    return True
        return False

    if reporter is not None:
        if todo and dispatcher.uses_dask(len(todo)):
            reporter.phase("workers", label=(
                f"connecting to {dispatcher.scheduler}" if dispatcher.scheduler is not None
                else f"starting {dispatcher.workers} Dask worker"
                     f"{'s' if dispatcher.workers != 1 else ''}"))
        else:
            start_cases()
    try:
        dispatcher.run(context, todo, on_result, on_start=start_cases)
    finally:
        progress.close()
        if reporter is not None:
            reporter.end()
    with _store_errors(out_dir):
        failures = store.gather_failures()
        with_results = store.case_ids(("extrema",))  # the batch records: no part is read
    n_cases = cfg.cases if stopped_at is None else min(cfg.cases, stopped_at)
    done = sum(1 for c in with_results if c < n_cases)
    failures = failures[failures["case_id"] < n_cases] if len(failures) else failures
    return RunSummary(out_dir=out_dir, cases=n_cases, done=done, failed=len(failures),
                      stopped_at=stopped_at, stop_line=stop_line, memory_line=memory_line,
                      skipped_batches=complete_batches, seconds=time.monotonic() - t0,
                      superseded=superseded,
                      smoke=smoke, timings=timings, resumed_cases=len(done_cases),
                      run_cases=len(remaining),
                      failures=[(int(c), str(e)) for c, e in
                                zip(failures.get("case_id", []), failures.get("error", []))])


class _EarlyStop:
    """The ``[statistics] stop`` rule during a run: feeds the case-id prefixes to a
    :class:`~mcloads.campaign.statistics.convergence.StopMonitor` as they complete and
    writes ``DIR/stop.json`` when it stops.

    Only the per-case extrema of the monitored items are kept in memory (of every item until
    the first checkpoint when no item names an interface). Completion order never matters:
    a checkpoint N is evaluated once every case id < N is complete (done or failed), and the
    checkpoints in increasing order.
    """

    def __init__(self, cfg: CampaignConfig, store: CampaignStore, context, done_cases):
        from .statistics.convergence import StopMonitor, interface_item_names

        rule = cfg.statistics.stop
        items = getattr(context, "items", None)
        key = "item" if items is not None and "item" in items.columns else "name"
        all_items = [str(n) for n in items[key]] if items is not None else []
        self.rule, self.store = rule, store
        self.monitor = StopMonitor(rule.tolerance, rule.checkpoints, rule.every, rule.min_cases,
                                   cfg.cases, interface_item_names(items), all_items,
                                   cfg.statistics.probability, cfg.statistics.confidence)
        self.done = set(int(c) for c in done_cases)
        self.below = 0  # every case id < below is complete
        self.frames = []
        if self.done:  # resumed cases
            keep = self.monitor.items or None
            ext = store.read_extrema(items=keep)
            self.frames.append(ext[ext["case_id"] < cfg.cases])
        self.n: int | None = None

    def _frame_for(self, items, n):
        df = pd.concat(self.frames, ignore_index=True) if self.frames else \
            pd.DataFrame(columns=["case_id", "item", "max", "min"])
        if self.monitor.items:  # the monitored items are known: keep only theirs
            df = df[df["item"].isin(self.monitor.items)]
        self.frames = [df]
        df = df[(df["case_id"] < n) & df["item"].isin(items)]
        if not len(df):
            return np.empty((0, len(items))), np.empty((0, len(items)))
        wide = df.pivot(index="case_id", columns="item", values=["max", "min"]).sort_index()
        return (wide["max"].reindex(columns=items).to_numpy(dtype=float),
                wide["min"].reindex(columns=items).to_numpy(dtype=float))

    def advance(self, outputs) -> bool:
        """Take finished batches; evaluate every checkpoint whose prefix is now complete.
        True when the rule stops (``self.n`` = N_stop, ``DIR/stop.json`` written)."""
        for out in outputs:
            ids = [int(c) for c in out.extrema["case_id"].unique()]
            self.done.update(ids)
            if len(out.failures):
                self.done.update(int(c) for c in out.failures["case_id"])
            ext = out.extrema
            if self.monitor.items:
                ext = ext[ext["item"].isin(self.monitor.items)]
            self.frames.append(ext[["case_id", "item", "max", "min"]])
        while self.below in self.done:
            self.below += 1
        for n in self.monitor.pending(self.below):
            d = self.monitor.evaluate(n, self._frame_for)
            if d.stop:
                self.n = n
                self.store.write_stop(self.record())
                return True
        return False

    def reason(self) -> str:
        r = self.rule
        return (f"every monitored design value moved < {r.tolerance:g} over the last "
                f"{r.checkpoints} checkpoints")

    def line(self) -> str:
        return (f"mcloads: early stop at N = {self.n}, {self.reason()} "
                f"({len(self.monitor.value_names())} values: {len(self.monitor.items)} items x "
                f"2 sides); the campaign is cases 0 .. {self.n - 1}")

    def record(self) -> dict:
        def num(x):
            return None if not np.isfinite(x) else float(x)
        return {"stopped_at": int(self.n), "reason": self.reason(), "rule": self.rule.as_dict(),
                "items": list(self.monitor.items),
                "checkpoints": [d.n for d in self.monitor.decisions],
                "max_change": [num(d.max_change) for d in self.monitor.decisions],
                "values": self.monitor.value_names(),
                "history": [[num(v) for v in d.values] for d in self.monitor.decisions]}


SUPERSEDED_PREFIX = ".superseded-"


def supersede(out_dir: Path) -> Path:
    """Move the previous campaign of ``out_dir`` aside (``--force``): every entry whose name
    does not start with ``.`` goes into a new ``out_dir/.superseded-<UTC timestamp>/``
    (renames inside one file system: nothing is copied or deleted). The campaign record
    ``campaign.toml`` moves last, so an interrupted move leaves the old record with part of
    its own results (refused or resumed as that campaign), never another campaign's record
    over old results. Returns the folder."""
    out_dir = Path(out_dir)
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime())
    dest = out_dir / f"{SUPERSEDED_PREFIX}{stamp}"
    n = 1
    while dest.exists():
        dest = out_dir / f"{SUPERSEDED_PREFIX}{stamp}-{n}"
        n += 1
    dest.mkdir()
    entries = [e for e in sorted(out_dir.iterdir(), key=lambda e: (e.name == FILES["record"],
                                                                    e.name))
               if not e.name.startswith(".")]
    for entry in entries:
        os.replace(entry, dest / entry.name)
    return dest


def identity_error(cfg: CampaignConfig, store: CampaignStore, recorded: str | None) -> StoreError:
    """The refusal to resume a directory that holds another campaign, naming what changed:
    each user data file whose contents changed (kind, full path, digests), the vehicle
    files, or the config keys that differ."""
    try:
        record = read_campaign_record(store.root, require_record=False)
    except InputError:
        record = {}
    meta = record.get("mcloads") if isinstance(record.get("mcloads"), dict) else {}
    changes = []
    before = meta.get("data_files") if isinstance(meta.get("data_files"), dict) else {}
    now = cfg.data_files
    for name in sorted(set(before) | set(now)):
        b, a = before.get(name), now.get(name)
        b = b if isinstance(b, dict) else {}
        if not b and a:
            if before:  # an old record (no data files recorded) cannot tell
                changes.append(f"{a['kind']} {a['path']} is read now but was not when the "
                               "campaign started")
        elif b and not a:
            changes.append(f"{b.get('kind', 'data file')} {b.get('path', name)} was read when "
                           "the campaign started but is not now")
        elif b.get("sha256") != a["sha256"]:
            changes.append(f"{a['kind']} {a['path']} changed since the campaign started "
                           f"(sha256 {str(b.get('sha256'))[:16]} then, {a['sha256'][:16]} now)")
    vehicle = vehicle_digest(cfg.model.vehicle)
    if vehicle is not None and meta.get("vehicle_sha256") not in (None, vehicle):
        changes.append(f"the files of vehicle {cfg.model.vehicle} changed since the campaign "
                       f"started (sha256 {str(meta['vehicle_sha256'])[:16]} then, "
                       f"{vehicle[:16]} now)")
    old_raw = {k: v for k, v in record.items() if k != "mcloads"}
    keys = _differing_keys(results_hash_input(old_raw, cfg.sampling),
                           results_hash_input(cfg.raw, cfg.sampling))
    if keys:
        shown = ", ".join(keys[:5]) + (f" and {len(keys) - 5} more" if len(keys) > 5 else "")
        changes.append(f"config keys differ: {shown}")
    if not changes and now and "data_files" not in meta:
        changes.append("its record was written by an mcloads whose config hash did not "
                       f"cover the contents of data files ({len(now)} read now, e.g. "
                       f"{next(iter(now.values()))['path']}), so they cannot be compared")
    why = "; ".join(changes) if changes else "another config, seed, vehicle or data files"
    return StoreError(str(store.config_path), f"config hash {cfg.config_hash[:12]} "
                      "(the campaign being run)", (recorded or "")[:12],
                      detail=f"the directory holds a different campaign: {why}; run in a new "
                             "directory (--out), or --force to start over in this one (the "
                             "previous results are moved aside)")


def _differing_keys(a, b, prefix: str = "") -> list[str]:
    """Dotted keys whose values differ between two parsed configs (tables compared
    key by key)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = []
        for k in sorted(set(a) | set(b), key=str):
            out += _differing_keys(a.get(k), b.get(k), f"{prefix}.{k}" if prefix else str(k))
        return out
    return [] if a == b else [prefix or "(top level)"]


def build_campaign_context(cfg: CampaignConfig, build_context=None):
    """The campaign's batch context, built with one BLAS thread.

    Every process that builds a context (a run, a resumed run, ``mcloads rerun``) gets the
    same bits this way, whatever its ``OPENBLAS_NUM_THREADS`` (the library's cached models
    are built with one thread too: ``mcloads.models.blas``).
    """
    if build_context is None:
        from .events import build_context
    with blas_threads(1):
        return build_context(cfg)


@contextmanager
def _store_errors(out_dir: Path):
    """Turn an OSError while writing the campaign directory into a clear StoreError."""
    try:
        yield
    except StoreError:
        raise
    except OSError as exc:
        where = exc.filename or out_dir
        raise StoreError(str(out_dir), "space and permission to write campaign results",
                         None, detail=f"{exc.strerror or exc} ({where})") from None


def print_summary(summary: RunSummary, stream=None) -> None:
    stream = stream or sys.stdout
    for line in summary.lines():
        print(line, file=stream)
