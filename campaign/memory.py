"""Batches that fit the memory of the machine that runs them.

A batch's working memory grows with its cases (the liftoff solves hold the modal forces
and responses of every case of the batch); at Nastran size a 16-case batch needs ~12 GB.
:func:`memory_batch_size` caps a batch size, by the context's own estimate
(``context.batch_bytes(n)``), so that a batch takes at most :data:`BATCH_BYTES_MAX` and
the batches in flight fit :data:`MEMORY_SHARE` of the memory they run in: on a local
machine its available memory, on an external scheduler the smallest memory limit per
worker thread among its workers. Results never depend on the batch size.
"""

from __future__ import annotations

MEMORY_SHARE = 0.5
"""Share of the memory available at the start (``MemAvailable``) that the batches in
flight may take together, one per local process (the rest: the contexts the processes
hold, the client, the system)."""

BATCH_BYTES_MAX = 2 ** 30
"""A batch's memory is kept under this whatever the machine: batching saves per-call
overhead, which is nothing once a case takes seconds (a Nastran-size case, ~0.7 GB, is
8 s of recovery products); the default campaign's 16-case batch is 0.3 GB."""


def available_memory() -> int | None:
    """``MemAvailable`` of this machine [bytes] (Linux ``/proc/meminfo``), else None."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        return None
    return None


def memory_batch_size(context, batch_size: int, processes: int | None,
                      available: int | None = None,
                      worker_limit: int | None = None) -> tuple[int, str]:
    """``(batch size, line)``: ``batch_size``, or the largest smaller one whose batch fits,
    with the line that says so.

    A batch's memory is the context's estimate (``context.batch_bytes(n)``, when it has
    one). The budget of a batch is :data:`MEMORY_SHARE` of the memory available on this
    machine shared by ``processes`` local processes running a batch each, and at most
    :data:`BATCH_BYTES_MAX`. ``processes=None`` (an external scheduler) applies the
    second, and with ``worker_limit`` (bytes: the smallest Dask ``memory_limit`` per
    worker thread, :meth:`~mcloads.campaign.dispatch.Dispatcher.worker_memory`; each
    thread runs a batch) also :data:`MEMORY_SHARE` of that limit.
    """
    estimate = getattr(context, "batch_bytes", None)
    if estimate is None:
        return batch_size, ""
    budget, why = float(BATCH_BYTES_MAX), f"at most {BATCH_BYTES_MAX / 2 ** 30:.1f} GB a batch"
    if processes is not None:
        available = available_memory() if available is None else available
        procs = max(1, int(processes))
        if available and MEMORY_SHARE * available / procs < budget:
            budget = MEMORY_SHARE * available / procs
            why = (f"{MEMORY_SHARE:.0%} of the {available / 2 ** 30:.1f} GB available, for "
                   f"{procs} process{'es' if procs > 1 else ''}")
    elif worker_limit and MEMORY_SHARE * worker_limit < budget:
        budget = MEMORY_SHARE * worker_limit
        why = (f"{MEMORY_SHARE:.0%} of the scheduler's smallest worker memory limit, "
               f"{worker_limit / 2 ** 30:.1f} GB a thread")
    n = batch_size
    while n > 1 and estimate(n) > budget:
        n = max(1, min(n - 1, int(n * budget / estimate(n))))
    if n == batch_size:
        return batch_size, ""
    return n, (f"mcloads: batches of {n} case{'s' if n > 1 else ''}, not {batch_size}: a "
               f"batch of {batch_size} needs about {estimate(batch_size) / 2 ** 30:.1f} GB "
               f"(this campaign's estimate; {why}); results do not depend on the batch size")
