"""Write the simulated pivot factors shipped with mcloads (``pivot_factors.json``).

The fitted-family bounds (:func:`.tolerance.pivot_factor`) need a Monte Carlo factor per
(family, n, shape, P, C) grid point: 0.3-2.5 s of batched fits each. A campaign of 100 to
1,704 cases needs tens of them (its size and the convergence checkpoints, each side's
fitted shapes), which on a new machine, before the user cache (``~/.cache/mcloads``) holds
them, made the statistics of a 300-case default campaign take 78 s instead of 15 s.
The package therefore ships the whole grid of the default P and C
(:data:`.tolerance.P_DEFAULT`, :data:`.tolerance.CONFIDENCE_DEFAULT`) for every simulated
n >= 100 (100, 110, ..., :data:`.tolerance.PIVOT_N_MAX`) and every family: the numbers the
simulation gives (each factor is a pure function of its key; ``tests/campaign/statistics/
test_pivot_table.py`` recomputes some and checks the grid is whole). Other P, C or n < 100
are simulated and cached as before.

Regenerate after any change to the simulation (and bump
:data:`.tolerance.PIVOT_CACHE_VERSION`)::

    python -m mcloads.campaign.statistics.pivot_table            # two processes
    python -m mcloads.campaign.statistics.pivot_table --workers 1
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from . import tolerance as T


def grid_points(p: float = T.P_DEFAULT, confidence: float = T.CONFIDENCE_DEFAULT) -> list[tuple]:
    """``(family, n, shape, p, confidence)`` of every shipped point: each family, n = 100,
    110, ..., PIVOT_N_MAX, each shape of the family's grid (0.0 for the Gumbel)."""
    shapes = {"gumbel": (0.0,), "gev": T.GEV_XI_GRID, "weibull": T.WEIBULL_C_GRID}
    return [(fam, n, float(s), float(p), float(confidence))
            for fam in T.FIT_BOUND_FAMILIES
            for n in range(100, T.PIVOT_N_MAX + 1, 10)
            for s in shapes[fam]]


def _factor(point: tuple) -> tuple[str, float]:
    return T.pivot_key(*point), T._simulate_pivot_factor(*point)


def build(workers: int = 2) -> dict:
    """``{pivot_key: factor}`` of :func:`grid_points`, simulated (``workers`` processes)."""
    points = grid_points()
    # the largest n first: the slowest points start early and the processes end together
    points.sort(key=lambda q: (-q[1], q[0], q[2]))
    if workers <= 1:
        return dict(map(_factor, points))
    import multiprocessing

    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        return dict(pool.imap_unordered(_factor, points, chunksize=4))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m mcloads.campaign.statistics.pivot_table",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", type=Path,
                    default=Path(__file__).with_name(T.SHIPPED_PIVOT_FACTORS))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    factors = build(args.workers)
    data = {"version": T.PIVOT_CACHE_VERSION,
            "about": "mcloads simulated pivot factors k (tolerance.pivot_factor) at the "
                     "default P and C: written by python -m "
                     "mcloads.campaign.statistics.pivot_table; keys are tolerance.pivot_key",
            "factors": dict(sorted(factors.items()))}
    tmp = args.out.with_name(f".{args.out.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(data, indent=0) + "\n")
    os.replace(tmp, args.out)
    print(f"{len(factors)} factors in {time.perf_counter() - t0:.0f} s: {args.out}",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
