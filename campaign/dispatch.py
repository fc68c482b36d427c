"""Batched dispatch of campaign cases: in-process, a local Dask cluster, or any Dask cluster.

Cases are grouped in batches of consecutive case ids; each batch is one task, running the
module-level :func:`run_batch` on a *context* (the built models and validated inputs) that
is sent once, as a task of its own that the workers fetch from each other, never shipped
with each task (the scheduler keeps that task, so replacement workers rebuild it when every
worker holding it is lost: :func:`_submit_context`). Results come back to the
client process, which alone writes the campaign directory (each batch atomically), so
workers need no shared filesystem.

Modes:

``workers == 0``
    synchronous, in this process (no Dask): the reference for determinism tests. The
    OpenBLAS libraries loaded in this process run with one thread for the duration of the
    run (:func:`blas_threads`), as in the workers: OpenBLAS splits a product differently
    with 2 threads than with 1, which changes the last bits of recovered loads (and, on
    small products, runs many times slower).
``workers >= 1``
    a :class:`distributed.LocalCluster` of that many single-threaded worker processes,
    with BLAS/OpenMP threads per worker set to 1 so workers do not oversubscribe cores.
    A run with a single batch to do (a smoke run) is done in this process instead, as
    with ``workers == 0``: one batch uses one core either way, and the cluster's start-up
    (about 5 s) is skipped (:meth:`Dispatcher.uses_dask`).
``scheduler="tcp://host:port"``
    attach to an existing cluster (``dask scheduler`` / ``dask worker`` on other machines,
    or dask-jobqueue on SLURM/PBS). Start those workers with ``--nthreads 1`` and
    ``OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1`` in their environment (each task also
    pins OpenBLAS to one thread itself, :func:`run_batch`, so a ``--no-nanny`` worker gives
    the same bits; MKL is not pinned at run time). A worker with several threads gives
    the same bits too (each thread has its own liftoff workspace; the pin holds until the
    last running task ends), only slower. The batch size follows the workers' memory
    limits (:meth:`Dispatcher.worker_memory`). ``[run] retries`` reaches any scheduler:
    a batch it gives up on (``KilledWorker``) is resubmitted by the client up to that many
    times. A lost scheduler ends the run with one :class:`SchedulerLostError`.

Determinism: a case's draws depend only on (seed, case id), and every BLAS product of a
case has a fixed shape independent of the batch (see ``mcloads.models.recovery``), so the
extrema and events do not depend on the batch size, the number of workers, the mode, or
the order in which batches complete -- given the same BLAS library, version and thread
count (one).
"""

from __future__ import annotations

import asyncio
import logging
import os
import re
import sys
import time
import uuid
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Iterable, Protocol

import pandas as pd

from mcloads.models.blas import blas_thread_counts, blas_threads  # noqa: F401  (re-exported)
from mcloads.models.errors import InputError

_BLAS_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "BLIS_NUM_THREADS", "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


class BatchContext(Protocol):
    """What a worker needs to run cases: built once on the client, scattered once."""

    def run_batch(self, case_ids: list[int]) -> "BatchOutput": ...


class BatchOutput:
    """One batch's results: long extrema rows, event times, failures (case-id ordered).

    A batch run by :func:`run_batch` comes back *encoded* (``encoded``: its part files'
    bytes and batch record, :func:`~mcloads.campaign.store.encode_batch`): the worker did
    the Parquet encoding and hashing, the client only writes the bytes, and the frames are
    decoded from them only when asked for (``extrema``, ``events``, ``failures``)."""

    def __init__(self, batch: int, extrema: pd.DataFrame | None = None,
                 events: pd.DataFrame | None = None, failures: pd.DataFrame | None = None,
                 seconds: dict | None = None, encoded: dict | None = None):
        self.batch = batch
        self._frames = {"extrema": extrema, "events": events, "failures": failures}
        self.seconds = {} if seconds is None else seconds
        self.encoded = encoded

    def _frame(self, kind: str) -> pd.DataFrame:
        if self._frames[kind] is None and self.encoded is not None:
            from .store import decode_part

            self._frames[kind] = decode_part(self.encoded["parts"][kind])
        return self._frames[kind]

    extrema = property(lambda self: self._frame("extrema"))
    events = property(lambda self: self._frame("events"))
    failures = property(lambda self: self._frame("failures"))

    def case_ids(self, kind: str = "extrema") -> list[int]:
        """The case ids of the batch's ``kind`` rows (from the record when encoded)."""
        if self.encoded is not None:
            return list(self.encoded["record"]["parts"][kind]["case_ids"])
        return sorted({int(c) for c in self._frame(kind)["case_id"]})

    def encode(self, units: dict) -> "BatchOutput":
        """Encode the frames (:func:`~mcloads.campaign.store.encode_batch`) and drop them:
        what a task sends back is the bytes the client writes."""
        from .store import encode_batch

        self.encoded = encode_batch(self.extrema, self.events, self.failures, units)
        self._frames = dict.fromkeys(self._frames)
        return self


def run_batch(context: BatchContext, batch: int, case_ids: list[int]) -> BatchOutput:
    """The task function: run one batch of cases on a worker (module level, picklable).

    The task pins its own BLAS threads (one, :func:`blas_threads`): its bits never depend
    on how the worker was started (a ``dask worker --no-nanny`` lacks the nanny's
    ``OPENBLAS_NUM_THREADS=1``). A context with ``extrema_units`` (every event's) gets its
    batch encoded here, on the worker (:meth:`BatchOutput.encode`)."""
    with blas_threads(1):
        out = context.run_batch(list(case_ids))
    out.batch = batch
    units = getattr(context, "extrema_units", None)
    if callable(units):
        t0 = time.perf_counter()
        out.encode(units())
        out.seconds["encode"] = out.seconds.get("encode", 0.0) + time.perf_counter() - t0
    return out


def make_batches(n_cases: int, batch_size: int) -> list[tuple[int, list[int]]]:
    """Consecutive case-id batches ``[(batch_index, [ids...]), ...]``."""
    return [(b, list(range(s, min(s + batch_size, n_cases))))
            for b, s in enumerate(range(0, n_cases, batch_size))]


def batch_cases(case_ids: Iterable[int], batch_size: int,
                first: int = 0) -> list[tuple[int, list[int]]]:
    """Consecutive chunks of ``case_ids`` (ascending), numbered ``first, first + 1, ...``.

    Used on resume: the remaining cases (any set of ids) are re-batched with the current
    batch size and their part numbers continue after the highest existing part.
    """
    if batch_size < 1:
        raise ValueError("batch_size must be >= 1")
    ids = sorted(int(c) for c in case_ids)
    return [(first + k, ids[s:s + batch_size])
            for k, s in enumerate(range(0, len(ids), batch_size))]


def single_thread_blas_env() -> dict:
    """Environment that pins BLAS/OpenMP to one thread per worker process."""
    return {v: "1" for v in _BLAS_VARS}


@contextmanager
def environment(env: dict):
    """``os.environ`` updated with ``env`` within the block, restored after (variables it
    did not have removed again): what a started process inherits."""
    saved = {k: os.environ.get(k) for k in env}
    try:
        os.environ.update(env)
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def worker_environ() -> dict:
    """Environment of local worker processes: one BLAS thread, and glibc malloc kept from
    returning memory to the system after every batch.

    Dask's default ``MALLOC_TRIM_THRESHOLD_=65536`` makes every large array of a batch a
    fresh ``mmap`` that the kernel must fault in and zero; for this workload that made a
    worker 1.7x slower than the same batch in the client process (measured: 0.52 s against
    0.30 s for 16 default-campaign cases). Large thresholds keep the freed memory for the
    next batch; a worker's memory stays at one batch's peak (flat over a campaign).
    """
    return {**single_thread_blas_env(),
            "MALLOC_TRIM_THRESHOLD_": str(1 << 30),
            "MALLOC_MMAP_THRESHOLD_": str(32 << 20)}  # glibc's maximum dynamic threshold


class SchedulerError(InputError):
    """The Dask scheduler given with ``--scheduler`` cannot be used: a malformed address,
    no scheduler answering there, or no worker joining it."""


class SchedulerLostError(SchedulerError):
    """The connection to the Dask scheduler was lost during the run (the scheduler died or
    the network failed), or a batch lost its worker more often than ``[run] retries``
    allows. Every batch handed over before is written and kept; running the same command
    again resumes."""


def _context_value(context):
    """The task that holds the batch context on the cluster (its result is the context)."""
    return context


def _submit_context(client, context, run: str, retries: int):
    """The batch context as a task of its own, computed once on a worker and fetched from
    there by the others (not scattered: scattered data is lost with its workers, while the
    scheduler keeps this task's definition and computes it again on a replacement worker
    when every worker holding it is gone). Returns once a worker holds it."""
    import warnings

    from distributed import wait

    with warnings.catch_warnings():  # "large object in task graph": once, on purpose
        warnings.simplefilter("ignore", UserWarning)
        ctx = client.submit(_context_value, context, key=f"mcloads-context-{run}",
                            pure=False, retries=retries)
    wait(ctx)
    if ctx.status == "error":
        ctx.result()  # raise the worker's error here (e.g. the context does not unpickle)
    return ctx


def _is_connection_loss(exc: BaseException, client) -> bool:
    """True when ``exc`` (raised while waiting for a result) means the scheduler is gone,
    not that the task itself raised."""
    from asyncio import CancelledError as AsyncCancelled
    from concurrent.futures import CancelledError

    from distributed.comm.core import CommClosedError

    if isinstance(exc, (CancelledError, AsyncCancelled, CommClosedError, ConnectionError)):
        return True
    if "scheduler-connection-lost" in str(exc) or "already forgotten" in str(exc):
        return True
    status = str(getattr(client, "status", "running"))
    return isinstance(exc, (OSError, TimeoutError)) and status != "running"


_SCHEDULER_FORM = "a Dask scheduler address 'tcp://host:port' (e.g. tcp://10.0.0.5:8786)"
_HOST = re.compile(r"^[A-Za-z0-9]([A-Za-z0-9._-]*[A-Za-z0-9])?$")


def check_scheduler_address(address) -> str:
    """``address`` if it is a well-formed scheduler address, else :class:`SchedulerError`.

    ``scheme://host:port`` with a scheme Dask knows (``tcp``, ``tls``, ``ws``, ``wss``,
    ``ucx``; ``inproc://...`` too), or ``host:port`` (tcp). Only the form is checked;
    :meth:`Dispatcher.connect` checks that a scheduler answers there.
    """
    from distributed.comm.addressing import parse_address, parse_host_port
    from distributed.comm.registry import backends

    if not isinstance(address, str) or not address.strip():
        raise SchedulerError("--scheduler", _SCHEDULER_FORM, address)
    scheme, loc = parse_address(address.strip())
    if scheme not in backends:
        raise SchedulerError("--scheduler", _SCHEDULER_FORM, address,
                             detail=f"unknown scheme {scheme!r}; one of {sorted(backends)}")
    if scheme == "inproc":
        return address
    try:
        host, port = parse_host_port(loc)
    except (ValueError, TypeError):
        raise SchedulerError("--scheduler", _SCHEDULER_FORM, address,
                             detail="no ':port'" if ":" not in loc else "no host:port") from None
    if not (_HOST.match(host) or (":" in host and re.fullmatch(r"[0-9A-Fa-f:.]+", host))):
        raise SchedulerError("--scheduler", _SCHEDULER_FORM, address,
                             detail=f"not a host name or IP address: {host!r}")
    if not 1 <= port <= 65535:
        raise SchedulerError("--scheduler", _SCHEDULER_FORM, address,
                             detail=f"port {port} outside 1..65535")
    return address


def _seconds(timeout) -> float:
    from dask.utils import parse_timedelta

    return float(parse_timedelta(timeout, default="seconds"))


_QUIET_INTERVALS = {"distributed.admin.tick.interval": "1s",
                    "distributed.worker.memory.monitor-interval": "500ms",
                    "distributed.admin.system-monitor.interval": "2s"}
"""Dask's periodic callbacks, slowed from their defaults (20 ms, 100 ms, 500 ms) for the
campaign's clusters: their cost is the batches' on a machine with few cores."""


@dataclass
class Dispatcher:
    """Runs batches and hands each finished one to ``on_result`` as it completes.

    With ``scheduler``, call :meth:`connect` before any work (the runner does, before it
    builds a model or writes the campaign directory): it attaches to the scheduler and waits
    for a worker, and turns every failure into one :class:`SchedulerError`; :meth:`close`
    detaches (``run`` does at its end).
    """

    workers: int = 2
    scheduler: str | None = None
    retries: int = 2
    worker_timeout_s: float = 120.0  # wait this long for a worker of an existing cluster
    connect_timeout_s: float | str | None = None  # None: Dask's comm.timeouts.connect (30 s)
    _client: object = field(default=None, init=False, repr=False, compare=False)

    def connect(self) -> None:
        """Attach to ``scheduler`` and wait for one worker (nothing without a scheduler).

        Raises :class:`SchedulerError` for a malformed address, when no scheduler answers
        within the connect timeout, and when no worker joins within ``worker_timeout_s``.
        """
        if self.scheduler is None or self._client is not None:
            return
        import dask
        from distributed import Client

        address = check_scheduler_address(self.scheduler)
        timeout = (self.connect_timeout_s if self.connect_timeout_s is not None
                   else dask.config.get("distributed.comm.timeouts.connect"))
        where = f"--scheduler {address}"
        try:
            client = Client(address, timeout=timeout)
        except Exception as exc:  # refused, timed out, not a Dask scheduler answering
            raise SchedulerError(where, "a Dask scheduler answering at that address", None,
                                 detail=f"none after {_seconds(timeout):g} s: "
                                        f"{type(exc).__name__}: {_first_line(exc)}") from None
        try:
            client.wait_for_workers(1, timeout=self.worker_timeout_s)
        except Exception:
            client.close()
            raise SchedulerError(where, "a scheduler with at least one worker", None,
                                 detail=f"no worker joined within {self.worker_timeout_s:g} s; "
                                        f"start workers with 'dask worker {address} "
                                        "--nthreads 1'") from None
        except BaseException:
            client.close()
            raise
        self._client = client

    def worker_memory(self) -> int | None:
        """The smallest Dask ``memory_limit`` per worker thread among the connected
        scheduler's workers [bytes] (each thread runs one batch at a time); None without a
        connected scheduler or when no worker has a limit. Workers that join later are not
        seen: the batch size is chosen once, before the cases start."""
        if self._client is None:
            return None
        try:
            workers = self._client.scheduler_info().get("workers", {}).values()
        except Exception:  # the scheduler's answer is advice here, never a failure
            return None
        limits = [int(w["memory_limit"]) // max(1, int(w.get("nthreads") or 1))
                  for w in workers if w.get("memory_limit")]
        return min(limits) if limits else None

    def close(self) -> None:
        """Detach from the scheduler (if attached)."""
        client, self._client = self._client, None
        if client is not None:
            client.close()

    def uses_dask(self, n_batches: int) -> bool:
        """Whether ``n_batches`` batches go to Dask workers: always with a scheduler;
        locally with ``workers > 0`` and more than one batch (one batch runs on one core
        either way: in this process it skips the cluster's start-up, ~5 s, with the same
        results, one BLAS thread as on a worker)."""
        return self.scheduler is not None or (self.workers > 0 and n_batches > 1)

    def run(self, context: BatchContext, batches: Iterable[tuple[int, list[int]]],
            on_result: Callable[[BatchOutput], bool | None],
            on_start: Callable[[], None] | None = None) -> None:
        """Run ``batches``, handing each result to ``on_result`` in completion order.

        When ``on_result`` returns True (an early stop) the remaining batches are cancelled:
        queued ones never start, those in flight are discarded (their results are never
        handed over), and ``run`` returns. ``on_start()`` is called once the workers hold
        the context, before the first batch runs (the progress display's "cases" phase).
        """
        on_start = on_start or (lambda: None)
        batches = list(batches)
        if not batches:
            self.close()
            return
        if not self.uses_dask(len(batches)):
            on_start()
            with blas_threads(1):
                for b, ids in batches:
                    if on_result(run_batch(context, b, ids)):
                        return
            return
        self._run_dask(context, batches, on_result, on_start)

    def _run_dask(self, context, batches, on_result, on_start=lambda: None) -> None:
        import dask
        from distributed import Client, LocalCluster, as_completed

        cluster = None
        with _quiet_client_log(), \
                dask.config.set({"distributed.scheduler.allowed-failures": self.retries,
                              "distributed.worker.daemon": False,
                              "distributed.admin.system-monitor.gil.enabled": False,
                              # the statistical profiler takes the GIL every 10 ms from
                              # the batch's thread: 7-12 % of a local worker's time on
                              # the default campaign (alternated runs); nothing reads it
                              "distributed.worker.profile.enabled": False,
                              # the event-loop watchdog (20 ms), the memory monitor
                              # (100 ms) and the system monitor (500 ms) of the client,
                              # scheduler, nannies and workers took 12 % of a core on an
                              # idle 2-worker cluster (2 % with these); the watchdog still
                              # warns of a loop blocked for 3 s, the memory limits still act
                              **_QUIET_INTERVALS,
                              "distributed.nanny.pre-spawn-environ": worker_environ()}):
            if self.scheduler:
                self.connect()
                client, self._client = self._client, None
            else:
                with environment(single_thread_blas_env()):
                    cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1,
                                           processes=True, dashboard_address=None,
                                           worker_dashboard_address=None,
                                           # no dashboard; the scheduler's HTTP server
                                           # (health routes) on a free port: never the
                                           # "Port 8787 is already in use" warning
                                           scheduler_kwargs={"dashboard_address": ":0"},
                                           # workers' own log lines (a heartbeat lost
                                           # while the cluster shuts down prints a
                                           # traceback) stay out of the user's terminal;
                                           # failures reach the run through the futures
                                           silence_logs=logging.CRITICAL)
                client = Client(cluster)
            where = self.scheduler or "the local cluster"
            written = 0
            try:
                run = uuid.uuid4().hex[:8]  # two campaigns may share a scheduler
                try:
                    ctx = _submit_context(client, context, run, self.retries)
                except Exception as exc:
                    if _is_connection_loss(exc, client):
                        raise self._lost(where, exc, 0, len(batches)) from None
                    raise
                on_start()
                ids_of = dict(batches)
                lost = {b: 0 for b in ids_of}  # resubmissions after KilledWorker

                def submit(b):
                    suffix = f"-r{lost[b]}" if lost[b] else ""
                    fut = client.submit(run_batch, ctx, b, ids_of[b], pure=False,
                                        retries=self.retries,
                                        key=f"mcloads-batch-{b}-{run}{suffix}")
                    batch_of[fut.key] = b
                    return fut

                batch_of: dict = {}
                futures = [submit(b) for b, _ in batches]
                pending = set(futures)
                queue = as_completed(futures)
                for fut in _guarded(queue, lambda exc: (self._lost(where, exc, written,
                                                                   len(batches))
                                                        if _is_connection_loss(exc, client)
                                                        else None)):
                    pending.discard(fut)
                    try:
                        result = fut.result()
                    except (Exception, asyncio.CancelledError) as exc:
                        b = batch_of.get(fut.key)
                        if type(exc).__name__ == "KilledWorker" and b is not None:
                            # [run] retries on any scheduler (its allowed-failures is its own)
                            if self.scheduler and lost[b] < self.retries:
                                lost[b] += 1
                                again = submit(b)
                                pending.add(again)
                                queue.add(again)
                                continue
                            raise self._killed(b, ids_of[b], exc, written,
                                               len(batches)) from None
                        if _is_connection_loss(exc, client):
                            raise self._lost(where, exc, written, len(batches)) from None
                        raise
                    stop = on_result(result)
                    written += 1
                    fut.release()
                    if stop:  # early stop: queued batches never start, in-flight ones are dropped
                        client.cancel(list(pending), force=True)
                        break
            finally:
                try:
                    client.close(timeout=10)
                except Exception:  # a lost scheduler: nothing to detach from
                    pass
                if cluster is not None:
                    cluster.close()

    def _lost(self, where, exc, written, total) -> SchedulerLostError:
        return SchedulerLostError(
            f"--scheduler {where}" if self.scheduler else where,
            "a Dask scheduler connected until the end of the run", None,
            detail=f"the connection was lost ({type(exc).__name__}: {_first_line(exc)}) after "
                   f"{written} of the {total} batches of this run were written; they are kept "
                   "in the campaign directory; start the scheduler and workers again and run "
                   "the same command to resume the remaining cases")

    def _killed(self, b, ids, exc, written, total) -> SchedulerLostError:
        where = f"--scheduler {self.scheduler}" if self.scheduler else "the local cluster"
        return SchedulerLostError(
            where, f"workers that survive batch {b} (cases {ids[0]}..{ids[-1]}) within "
                   f"[run] retries = {self.retries}", None,
            detail=f"{_first_line(exc)}; {written} of the {total} batches of this run were "
                   "written and are kept; check the workers' memory and logs, then run the "
                   "same command to resume")


class Progress:
    """A bar on a terminal; periodic plain log lines otherwise (CI, nohup).

    On a terminal every update redraws ``[#####-----] done/total cases  rate cases/s  ETA``
    in place; off a terminal a line ``mcloads: done/total cases done, rate cases/s, ETA``
    is written on the first update, then at most every ``interval_s`` seconds, and when the
    campaign is done. The rate counts only the cases of this run (not those resumed).

    With ``reporter`` (a :class:`~mcloads.campaign.progress.PhaseReporter`) the updates go to
    its "cases" phase instead (one display for every phase of a run; failures counted).
    """

    def __init__(self, total: int, done: int = 0, stream=None, interval_s: float = 10.0,
                 clock=time.monotonic, reporter=None):
        self.total, self.done = total, done
        self.start_done = done
        self.failed = 0
        self.reporter = reporter
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and bool(self.stream.isatty())
        self.clock = clock
        self.t0 = clock()
        self.interval = interval_s
        self.last = None

    def rate(self, now: float | None = None) -> float:
        dt = (self.clock() if now is None else now) - self.t0
        return (self.done - self.start_done) / dt if dt > 0 else 0.0

    def update(self, n: int, failed: int = 0) -> None:
        self.done += n
        self.failed += failed
        if self.reporter is not None:
            self.reporter.update(done=self.done, failed=self.failed, total=self.total)
            return
        now = self.clock()
        rate = self.rate(now)
        eta = (self.total - self.done) / rate if rate > 0 else float("nan")
        if self.tty:
            width = 30
            filled = int(width * min(self.done, self.total) / max(self.total, 1))
            bar = "#" * filled + "-" * (width - filled)
            self.stream.write(f"\r[{bar}] {self.done}/{self.total} cases  "
                              f"{rate:6.1f} cases/s  ETA {_fmt_eta(eta)}   ")
            self.stream.flush()
        elif (self.last is None or now - self.last >= self.interval
              or self.done >= self.total):
            self.last = now
            self.stream.write(f"mcloads: {self.done}/{self.total} cases done, "
                              f"{rate:.1f} cases/s, ETA {_fmt_eta(eta)}\n")
            self.stream.flush()

    def close(self) -> None:
        if self.reporter is not None:
            return
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


@contextmanager
def _quiet_client_log():
    """Keep Dask's client logger from printing tracebacks when the scheduler goes away
    (the run ends with one :class:`SchedulerLostError` instead)."""
    log = logging.getLogger("distributed.client")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        log.setLevel(level)


def _guarded(iterable, translate):
    """Iterate ``iterable``; an exception raised by the iteration itself for which
    ``translate(exc)`` gives an exception is raised as that one instead."""
    it = iter(iterable)
    while True:
        try:
            item = next(it)
        except StopIteration:
            return
        except (Exception, asyncio.CancelledError) as exc:
            mapped = translate(exc)
            if mapped is None:
                raise
            raise mapped from None
        yield item


def _first_line(exc: BaseException, limit: int = 200) -> str:
    text = (str(exc).strip().splitlines() or [""])[0]
    return text if len(text) <= limit else text[:limit] + " ..."


def _fmt_eta(seconds: float) -> str:
    if seconds != seconds:  # NaN
        return "--:--"
    seconds = int(round(seconds))
    h, rem = divmod(seconds, 3600)
    m, s = divmod(rem, 60)
    return f"{h:d}:{m:02d}:{s:02d}" if h else f"{m:02d}:{s:02d}"
