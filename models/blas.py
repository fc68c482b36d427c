"""Thread count of the OpenBLAS libraries loaded in this process, set at run time.

LAPACK's and BLAS's results depend in the last bits on the number of threads a product is
split over. Everything whose bits must not depend on the environment (the library's eigen
solutions, every case of a campaign) runs inside :func:`blas_threads` with one thread.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
import threading
from contextlib import contextmanager

# OpenBLAS thread control without threadpoolctl (not a dependency): the set/get functions
# of every OpenBLAS build loaded in this process (numpy's and scipy's wheels bundle their
# own, with prefixed symbol names).
_OPENBLAS_SYMBOLS = (  # (set, get)
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
    ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
    ("openblas_set_num_threads", "openblas_get_num_threads"),
)


_FOUND: dict = {}  # path -> (path, set_fn, get_fn): a library stays loaded once loaded


_SCAN: dict = {"modules": -1, "libs": []}  # the last scan, and len(sys.modules) then


def _loaded_openblas(refresh: bool = False) -> list[tuple[str, object, object]]:
    """``(path, set_fn, get_fn)`` of each OpenBLAS shared library loaded in this process.

    Reading ``/proc/self/maps`` takes ~3 ms in a campaign process (1,300 mappings), and
    every batch pins its threads: the scan is redone only when a module was imported
    since the last one (numpy's and scipy's OpenBLAS come with their modules), or with
    ``refresh``."""
    if not refresh and len(sys.modules) == _SCAN["modules"]:
        return list(_SCAN["libs"])
    n_modules = len(sys.modules)
    paths: list[str] = []
    try:
        with open("/proc/self/maps") as fh:
            text = fh.read()  # one read; only the few lines naming openblas are parsed
        for line in text.splitlines():
            if "openblas" in line.lower():
                parts = line.split()
                if len(parts) >= 6 and "openblas" in os.path.basename(parts[-1]).lower():
                    if parts[-1] not in paths:
                        paths.append(parts[-1])
    except OSError:  # not Linux: look where the wheels put them
        import numpy

        for mod in (numpy,):
            base = os.path.dirname(os.path.dirname(mod.__file__))
            paths += glob.glob(os.path.join(base, "*.libs", "*openblas*"))
            paths += glob.glob(os.path.join(base, "*", ".dylibs", "*openblas*"))
    out = []
    for path in paths:
        if path in _FOUND:
            out.append(_FOUND[path])
            continue
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for set_name, get_name in _OPENBLAS_SYMBOLS:
            set_fn, get_fn = getattr(lib, set_name, None), getattr(lib, get_name, None)
            if set_fn is not None and get_fn is not None:
                set_fn.argtypes, set_fn.restype = [ctypes.c_int], None
                get_fn.argtypes, get_fn.restype = [], ctypes.c_int
                _FOUND[path] = (path, set_fn, get_fn)
                out.append(_FOUND[path])
                break
    _SCAN.update(modules=n_modules, libs=list(out))
    return out


def blas_thread_counts() -> dict[str, int]:
    """Threads of each loaded OpenBLAS library (path -> count); empty when none is found."""
    return {path: int(get()) for path, _, get in _loaded_openblas(refresh=True)}


_LOCK = threading.Lock()
_ACTIVE: list = []  # (token, n) of the blocks running now, in any thread, oldest first
_SAVED: list = []  # (set_fn, count) before the first of them


def _set_all(n: int, libs) -> None:
    for _, set_fn, get_fn in libs:
        if int(get_fn()) != n:  # no call while another thread's product may be running
            set_fn(n)


@contextmanager
def blas_threads(n: int = 1):
    """Run the block with ``n`` threads in every loaded OpenBLAS, then restore the counts.

    The counts are per process: with blocks running in several threads at once (a Dask
    worker with ``--nthreads 2`` runs two batches), the latest block's ``n`` holds until
    it ends, and the counts from before the first block come back only when the last one
    ends (one thread's end never gives another thread's products more threads).

    Other BLAS libraries (MKL, Accelerate) are left alone: set ``OMP_NUM_THREADS=1`` /
    ``MKL_NUM_THREADS=1`` before starting Python there.
    """
    token, n = object(), int(n)
    with _LOCK:
        libs = _loaded_openblas()
        if not _ACTIVE:
            _SAVED[:] = [(set_fn, int(get_fn())) for _, set_fn, get_fn in libs]
        _ACTIVE.append((token, n))
        _set_all(n, libs)
    try:
        yield len(libs)
    finally:
        with _LOCK:
            _ACTIVE[:] = [a for a in _ACTIVE if a[0] is not token]
            if _ACTIVE:
                _set_all(_ACTIVE[-1][1], _loaded_openblas())
            else:
                for set_fn, count in _SAVED:
                    set_fn(count)
                _SAVED.clear()


__all__ = ["blas_thread_counts", "blas_threads"]
