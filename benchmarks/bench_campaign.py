"""End-to-end campaign throughput: the default liftoff campaign through ``run_campaign``.

Measurements (one JSON line each, all in this process so a busier machine moves both sides):

``campaign_rate``        cases/s with 1 and with 2 local workers (sampling, forcing, liftoff
                         switching, recovery, storage); ``steady_cases_per_s`` counts the
                         cases after the first written batch over the time since it (no
                         cluster start-up, model shipping or first-call compilation);
                         ``speedup_2_vs_1`` (target >= 1.8).
``pyyeti_serial``        the pyyeti-style serial loop on the same models and forcing: per
                         case ``pyyeti.ode.SolveUnc`` on the pad models only (no switching),
                         ``LTM @ d`` and ``pyyeti.cla.maxmin``; ``speedup_*_vs_pyyeti``
                         (target >= 5).
``outside_kernels``      share of the wall time (a synchronous in-process run, and the 1-worker
                         run) outside solve and recovery: sampling, forcing synthesis,
                         transfer and storage (target < 10 %).
``worker_rss``           peak RSS of the single worker process after the first batch and at
                         the end of the 1-worker run (flat = no growth with cases).

    python benchmarks/bench_campaign.py             # 192 cases (RSS at 16 and 192 cases)
    python benchmarks/bench_campaign.py --cases 1000
    python benchmarks/bench_campaign.py --quick     # 32 cases, 8 pyyeti cases
"""

from __future__ import annotations

import argparse
import io
import json
import os
import tempfile
import time
from pathlib import Path

import numpy as np


def emit(**kw):
    print(json.dumps(kw, sort_keys=True), flush=True)


def run(cfg, out, workers, rss_probe=False):
    """run_campaign with per-batch timestamps; returns a dict of measurements."""
    from mcloads.campaign import runner
    from mcloads.campaign.runner import run_campaign

    stamps, rss, started = [], [], []

    class TimedDispatcher(runner.Dispatcher):
        def run(self, *a, **kw):
            started.append(time.perf_counter())
            return super().run(*a, **kw)

    def hook(o):
        n = len(o.case_ids()) + len(o.case_ids("failures"))
        stamps.append((time.perf_counter(), n))
        if rss_probe and workers >= 1:
            from distributed import default_client

            def peak_rss_mb():
                import resource
                return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
            cases = sum(k for _, k in stamps)
            rss.append((cases, max(default_client().run(peak_rss_mb).values())))

    t0 = time.perf_counter()
    real, runner.Dispatcher = runner.Dispatcher, TimedDispatcher
    try:
        s = run_campaign(cfg, out, workers=workers, progress_stream=io.StringIO(), after_write=hook)
    finally:
        runner.Dispatcher = real
    wall = time.perf_counter() - t0
    first_t, first_n = stamps[0]
    steady = ((s.done - first_n) / (stamps[-1][0] - first_t)
              if len(stamps) > 1 and stamps[-1][0] > first_t else float("nan"))
    # dispatch: from Dispatcher.run (cluster start-up, shipping the models, every batch,
    # transfer and the client's writes) to the last write
    return {"summary": s, "wall": wall, "steady": steady, "rss": rss, "stamps": stamps,
            "dispatch_wall": stamps[-1][0] - started[0]}


def pyyeti_serial(cfg, n_cases):
    """Per case: SolveUnc on the pad models (axial + both lateral planes), LTM @ d, maxmin."""
    from pyyeti import cla, ode

    from mcloads.campaign.events import liftoff as pipeline
    from mcloads.inputs.forcing import make_batch

    ctx = pipeline.build_context(cfg)
    dt = cfg.time.dt

    def prep(axm):
        m = axm.pad
        phi = np.asarray(m.phi)
        gm = np.einsum("ij,ik,kj->j", phi, np.asarray(m.mass), phi)
        om = np.asarray(m.omega)
        zeta = np.asarray(m.damping)
        ltm = np.asarray(m.ltm_d) @ phi  # mode-displacement LTM of every output
        return ode.SolveUnc(gm, 2 * zeta * om * gm, om ** 2 * gm, h=dt), phi, ltm

    solvers = {"axial": prep(ctx.axial), "lateral": prep(ctx.lateral)}
    t0 = time.perf_counter()
    for cid in range(n_cases):
        forcing = make_batch(ctx.spec, [cid])
        f_ax = ctx._physical_forces(ctx.axial, forcing.dofs["axial"], forcing.values["axial"], {})
        jobs = [("axial", f_ax.dense(ctx.axial.pad.n_dof)[0])]
        for p in pipeline.PLANES:
            f = ctx._physical_forces(ctx.lateral, forcing.dofs[p], forcing.values[p],
                                     pipeline.LATERAL_DOF_MAP[p])
            jobs.append(("lateral", f.dense(ctx.lateral.pad.n_dof)[0]))
        for axis, f in jobs:
            ts, phi, ltm = solvers[axis]
            sol = ts.tsolve(phi.T @ f)
            cla.maxmin(ltm @ sol.d, np.arange(f.shape[1]) * dt)
    return n_cases / (time.perf_counter() - t0)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=192)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--pyyeti-cases", type=int, default=24)
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.cases, args.batch_size, args.pyyeti_cases = 32, 8, 8

    from mcloads.campaign.config import load_config

    cfg = load_config(None, overrides={"cases": args.cases, "batch_size": args.batch_size})
    env = {"cpus": os.cpu_count(), "load_avg_1min": round(os.getloadavg()[0], 2),
           "cases": args.cases, "batch_size": args.batch_size,
           "steps": cfg.time.n_steps if hasattr(cfg.time, "n_steps") else None}
    with tempfile.TemporaryDirectory() as tmp:
        sync = run(cfg, Path(tmp) / "sync", 0)
        one = run(cfg, Path(tmp) / "one", 1, rss_probe=True)
        two = run(cfg, Path(tmp) / "two", 2)
    for name, r in (("sync", sync), ("1", one), ("2", two)):
        emit(measurement="campaign_rate", workers=name, wall_s=round(r["wall"], 3),
             cases_per_s=round(r["summary"].done / r["wall"], 3),
             steady_cases_per_s=round(r["steady"], 3), **env)
    emit(measurement="campaign_speedup", speedup_2_vs_1_steady=round(two["steady"] / one["steady"], 3),
         speedup_2_vs_1_wall=round(one["wall"] / two["wall"], 3), target=1.8, **env)

    py = pyyeti_serial(cfg, args.pyyeti_cases)
    emit(measurement="pyyeti_serial", cases_per_s=round(py, 3), cases=args.pyyeti_cases,
         speedup_sync_vs_pyyeti=round(sync["steady"] / py, 3),
         speedup_1_vs_pyyeti=round(one["steady"] / py, 3),
         speedup_2_vs_pyyeti=round(two["steady"] / py, 3), target=5.0)

    for name, r in (("sync", sync), ("1", one)):
        t = r["summary"].timings
        kernels = t.get("solve", 0.0) + t.get("recovery", 0.0)
        loop = r["dispatch_wall"]
        emit(measurement="outside_kernels", workers=name, loop_wall_s=round(loop, 3),
             kernel_s=round(kernels, 3),
             sampling_forcing_s=round(t.get("sampling+forcing", 0.0), 3),
             tables_s=round(t.get("tables", 0.0), 3),
             share_outside=round(1.0 - kernels / loop, 4),
             share_outside_in_batches=round(1.0 - kernels / max(sum(t.values()), 1e-12), 4),
             target=0.10)
    if one["rss"]:
        (n0, r0), (n1, r1) = one["rss"][0], one["rss"][-1]
        emit(measurement="worker_rss", cases_first=n0, peak_rss_mb_first=round(r0, 1),
             cases_last=n1, peak_rss_mb_last=round(r1, 1), growth_mb=round(r1 - r0, 1),
             per_1000_cases_mb=round((r1 - r0) / max(n1 - n0, 1) * 1000, 2))


if __name__ == "__main__":
    main()
