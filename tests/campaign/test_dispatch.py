"""Dispatch helpers: batching, synchronous mode, BLAS thread pinning, progress output."""

import io

import numpy as np
import pandas as pd
import pytest

from mcloads.campaign import dispatch
from mcloads.campaign.dispatch import (BatchOutput, Dispatcher, Progress, batch_cases,
                                       blas_thread_counts, blas_threads, make_batches)


def test_make_batches_consecutive():
    assert make_batches(5, 2) == [(0, [0, 1]), (1, [2, 3]), (2, [4])]


def test_batch_cases_rebatches_any_ids_from_a_first_part():
    assert batch_cases([9, 3, 4, 5, 8], 2, first=7) == [(7, [3, 4]), (8, [5, 8]), (9, [9])]
    assert batch_cases([], 4, first=3) == []
    with pytest.raises(ValueError):
        batch_cases([1], 0)


class _Ctx:
    def run_batch(self, ids):
        ext = pd.DataFrame({"case_id": ids, "item": "x", "max": 1.0, "min": 0.0,
                            "t_max": 0.0, "t_min": 0.0})
        empty = pd.DataFrame(columns=["case_id"])
        return BatchOutput(-1, ext, empty, empty, {"solve": 0.1})


def test_synchronous_mode_runs_batches_in_order_with_their_numbers():
    got = []
    Dispatcher(workers=0).run(_Ctx(), [(4, [0, 1]), (5, [2])], got.append)
    assert [o.batch for o in got] == [4, 5]
    assert [list(o.extrema["case_id"]) for o in got] == [[0, 1], [2]]


def test_blas_threads_pins_and_restores():
    np.ones((64, 64)) @ np.ones((64, 64))
    before = blas_thread_counts()
    if not before:
        pytest.skip("no OpenBLAS loaded (another BLAS: pin it with OMP_NUM_THREADS=1)")
    with blas_threads(1) as n:
        assert n == len(before)
        assert set(blas_thread_counts().values()) == {1}
    assert blas_thread_counts() == before


def test_openblas_scan_is_redone_after_an_import_only():
    """The /proc/self/maps scan (~3 ms) is kept until a module is imported."""
    import sys
    import types

    from mcloads.models import blas

    np.ones((8, 8)) @ np.ones((8, 8))
    first = blas._loaded_openblas(refresh=True)
    n = blas._SCAN["modules"]
    assert blas._loaded_openblas() == first and blas._SCAN["modules"] == n
    sys.modules["_mcloads_probe"] = types.ModuleType("_mcloads_probe")
    try:
        assert blas._loaded_openblas() == first and blas._SCAN["modules"] == n + 1
    finally:
        del sys.modules["_mcloads_probe"]


def test_blas_threads_in_overlapping_threads_restore_only_at_the_last_end():
    """Two threads' blocks overlap (a worker with two threads): the first to end leaves
    the other's one thread in place; the counts from before come back at the last end;
    a nested block with another count is undone at its own end."""
    import threading

    np.ones((64, 64)) @ np.ones((64, 64))
    before = blas_thread_counts()
    if not before:
        pytest.skip("no OpenBLAS loaded (another BLAS: pin it with OMP_NUM_THREADS=1)")
    inside, first_done, seen = threading.Event(), threading.Event(), []

    def other():
        with blas_threads(1):
            inside.set()
            first_done.wait(10)
            seen.append(set(blas_thread_counts().values()))
    t = threading.Thread(target=other)
    with blas_threads(2):
        with blas_threads(1):
            t.start()
            inside.wait(10)
        assert set(blas_thread_counts().values()) == {1}  # the other thread's block runs
    first_done.set()
    t.join()
    assert seen == [{1}]
    assert blas_thread_counts() == before
    with blas_threads(1):
        with blas_threads(2):
            assert set(blas_thread_counts().values()) == {2}
        assert set(blas_thread_counts().values()) == {1}
    assert blas_thread_counts() == before


def test_progress_off_a_terminal_writes_plain_lines():
    out = io.StringIO()
    p = Progress(24, stream=out, interval_s=0.0)
    for _ in range(3):
        p.update(8)
    p.close()
    lines = out.getvalue().splitlines()
    assert len(lines) == 3
    assert lines[-1].startswith("mcloads: 24/24 cases done, ")
    assert "cases/s" in lines[0] and "ETA" in lines[0]
    assert "\r" not in out.getvalue()


def test_progress_off_a_terminal_is_periodic():
    clock = iter([0.0, 1.0, 2.0, 30.0, 31.0])
    out = io.StringIO()
    p = Progress(40, stream=out, interval_s=10.0, clock=lambda: next(clock))  # t0 = 0
    p.update(10)  # t = 1: first line
    p.update(10)  # t = 2: within the interval, nothing
    p.update(10)  # t = 30: a line
    p.update(10)  # t = 31: done, always a line
    lines = out.getvalue().splitlines()
    assert [l.split()[1] for l in lines] == ["10/40", "30/40", "40/40"]


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_progress_on_a_terminal_draws_a_bar():
    out = _Tty()
    p = Progress(16, done=4, stream=out)
    p.update(4)
    p.close()
    text = out.getvalue()
    assert text.startswith("\r[") and "8/16 cases" in text
    assert "cases/s" in text and "ETA" in text and text.endswith("\n")
