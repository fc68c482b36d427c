"""Benchmark of the uncoupled modal transient solver (mcloads.models.transient).

For N = 50, 200, 500 modes (6 rigid-body), 5,000 steps, 64 cases, all measured in this
process and printed as one JSON line per size:

1. Solve only, per case: ``solve_uncoupled`` on batches of cases (numba kernel with fresh
   outputs, the same with reused ``out=`` buffers, one case per call with fresh outputs,
   and the pure-numpy kernel) against pyyeti's ``SolveUnc.tsolve`` looped over the cases,
   each on (n_modes, n_steps). Coefficient set-up excluded for both (pyyeti's is in the
   constructor; ours is cached after the first call; its cold cost is reported).
   Target: pyyeti / ours >= 5.
2. Whole case, per case: solve + recovery of 2,000 outputs (a random LTM (2000, n_modes)
   times d, then max/min/argmax/argmin over time) against the bare numpy matmul
   ``ltm @ d`` of the same LTM (solve with reused ``out=`` buffers). Target: <= 1.25.
   Also against pyyeti: SolveUnc + matmul + ``pyyeti.cla.maxmin``.

The recovery is :func:`recover_extrema` below, kept deliberately simple (time blocks, so
the block's loads stay in cache); swap it for ``mcloads.models.recovery`` when that settles.
The BLAS thread count is whatever the environment sets; the solve kernels are single-
threaded.

    python benchmarks/bench_transient.py [--quick] [--batch 8]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

from mcloads.models import transient

N_RIGID = 6


def recover_extrema(ltm, d, block=512):
    """Max, min and their step indices over time of ``ltm @ d``, in blocks of steps.

    Parameters: ltm (n_out, n_modes), d (n_modes, n_steps). Returns (max, min, i_max,
    i_min), each (n_out,). Ties resolve to the first step, as np.argmax.
    """
    n_out, n_steps = ltm.shape[0], d.shape[1]
    buf = np.empty((n_out, block))
    vmax = np.full(n_out, -np.inf)
    vmin = np.full(n_out, np.inf)
    imax = np.zeros(n_out, dtype=np.int64)
    imin = np.zeros(n_out, dtype=np.int64)
    rows = np.arange(n_out)
    for k0 in range(0, n_steps, block):
        k1 = min(n_steps, k0 + block)
        y = np.matmul(ltm, d[:, k0:k1], out=buf[:, : k1 - k0])
        jmax, jmin = y.argmax(axis=1), y.argmin(axis=1)
        bmax, bmin = y[rows, jmax], y[rows, jmin]
        up, dn = bmax > vmax, bmin < vmin
        vmax[up], imax[up] = bmax[up], jmax[up] + k0
        vmin[dn], imin[dn] = bmin[dn], jmin[dn] + k0
    return vmax, vmin, imax, imin


def make_problem(n_modes, n_steps, n_cases, dt, rng):
    f_hz = np.geomspace(0.5, 0.2 / dt, n_modes - N_RIGID)  # >= 5 steps per cycle
    omega = np.r_[np.zeros(N_RIGID), 2 * np.pi * f_hz]
    zeta = np.r_[np.zeros(N_RIGID), rng.uniform(0.01, 0.05, n_modes - N_RIGID)]
    force = rng.standard_normal((n_cases, n_modes, n_steps))
    return omega, zeta, force


def _per_case(unit, n_units, cases_per_unit=1):
    """Median over units (a case, or a batch of cases) of the time per case [s].

    The machine may be shared: the median of many short timings is robust to bursts of
    load that would inflate a total.
    """
    unit(0)  # warm-up: JIT, caches, page faults
    times = []
    for i in range(n_units):
        t0 = time.perf_counter()
        unit(i)
        times.append((time.perf_counter() - t0) / cases_per_unit)
    return float(np.median(times))


def bench_size(n_modes, n_steps, n_cases, batch, n_out, dt):
    rng = np.random.default_rng(n_modes)
    omega, zeta, force = make_problem(n_modes, n_steps, n_cases, dt, rng)
    ltm = rng.standard_normal((n_out, n_modes))
    t = np.arange(n_steps) * dt

    transient.recurrence_coefficients(omega, zeta, 2 * dt)  # warm scipy's expm (imports)
    t_coef = []
    for _ in range(5):  # median: a shared VM sometimes stalls a whole second
        transient._cached_coefficients.cache_clear()
        t0 = time.perf_counter()
        transient.recurrence_coefficients(omega, zeta, dt)
        t_coef.append(time.perf_counter() - t0)
    t_coef = float(np.median(t_coef))

    bufs = tuple(np.empty((batch, n_modes, n_steps)) for _ in range(3))

    def ours(backend, out=None, size=batch):
        def unit(i):
            transient.solve_uncoupled(omega, zeta, force[i * size:(i + 1) * size], dt,
                                      backend=backend, out=out)
        return unit

    def ours_whole(i):  # a worker reuses its output buffers from batch to batch
        d = transient.solve_uncoupled(omega, zeta, force[i * batch:(i + 1) * batch], dt,
                                      out=bufs).d
        for dc in d:
            recover_extrema(ltm, dc)

    from pyyeti import cla, ode  # reference only

    ts = ode.SolveUnc(np.ones(n_modes), 2 * zeta * omega, omega**2, dt, rb=np.arange(N_RIGID))

    def pyyeti_solve(i):
        ts.tsolve(force[i])

    def pyyeti_whole(i):
        cla.maxmin(ltm @ ts.tsolve(force[i]).d, t)

    d_ref = transient.solve_uncoupled(omega, zeta, force[0], dt).d
    d_py = ts.tsolve(force[0]).d

    def bare_matmul(i):
        ltm @ d_ref

    res = {
        "bench": "transient", "n_modes": n_modes, "n_rigid": N_RIGID, "n_steps": n_steps,
        "n_cases": n_cases, "batch": batch, "n_out": n_out, "dt_s": dt,
        "coef_cold_ms": 1e3 * t_coef,
    }
    n_batches = n_cases // batch
    times = {
        "ours_solve_ms": _per_case(ours("auto"), n_batches, batch),
        "ours_solve_out_ms": _per_case(ours("auto", bufs), n_batches, batch),
        "ours_solve_1_ms": _per_case(ours("auto", size=1), n_cases),
        "ours_numpy_solve_ms": _per_case(ours("numpy"), n_batches, batch),
        "pyyeti_solve_ms": _per_case(pyyeti_solve, n_cases),
        "matmul_ms": _per_case(bare_matmul, n_cases),
        "ours_whole_ms": _per_case(ours_whole, n_batches, batch),
        "pyyeti_whole_ms": _per_case(pyyeti_whole, n_cases),
    }
    res.update({k: 1e3 * v for k, v in times.items()})
    res["speedup_solve_vs_pyyeti"] = times["pyyeti_solve_ms"] / times["ours_solve_ms"]
    res["speedup_solve_out_vs_pyyeti"] = times["pyyeti_solve_ms"] / times["ours_solve_out_ms"]
    res["speedup_solve_1_vs_pyyeti"] = times["pyyeti_solve_ms"] / times["ours_solve_1_ms"]
    res["speedup_numpy_solve_vs_pyyeti"] = times["pyyeti_solve_ms"] / times["ours_numpy_solve_ms"]
    res["whole_over_matmul"] = times["ours_whole_ms"] / times["matmul_ms"]
    res["speedup_whole_vs_pyyeti"] = times["pyyeti_whole_ms"] / times["ours_whole_ms"]
    res["max_rel_diff_d_vs_pyyeti"] = float(np.abs(d_ref - d_py).max() / np.abs(d_py).max())
    res.update(backend="numba",
               blas_threads=os.environ.get("OPENBLAS_NUM_THREADS") or "default",
               cpus=os.cpu_count(), load_avg_1min=os.getloadavg()[0],
               numpy=np.__version__, python=platform.python_version())
    return {k: (float(f"{v:.4g}") if isinstance(v, float) else v) for k, v in res.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke run: 8 cases, 1,000 steps")
    ap.add_argument("--batch", type=int, default=8, help="cases per solve_uncoupled call")
    args = ap.parse_args(argv)
    n_steps, n_cases = (1000, 8) if args.quick else (5000, 64)
    batch = max(1, min(args.batch, n_cases))
    if n_cases % batch:
        ap.error(f"--batch must divide the {n_cases} cases")
    for n_modes in (50, 200, 500):
        line = bench_size(n_modes, n_steps, n_cases, batch, 2000, 1e-3)
        print(json.dumps(line), flush=True)


if __name__ == "__main__":
    main()
