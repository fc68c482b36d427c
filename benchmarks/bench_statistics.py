"""Benchmark: 1,000 items x 1,000 cases, all fits + bounds + sensitivity; prints one JSON line.

``fit_bounds_s`` is the chosen-family P/C bounds (Gumbel / GEV / Weibull pivots, Monte
Carlo factor tables computed cold in this process, then cached); ``design_methods`` in the
campaign mode counts the bound the ``auto`` rule gave each item's max side.

Run: ``python benchmarks/bench_statistics.py [n_items] [n_cases]`` (array functions), or
``python benchmarks/bench_statistics.py campaign [n_items] [n_cases]``: build a synthetic
campaign directory (extrema parts via ``CampaignStore.write_batch``, a manifest via
``write_manifest``) and time ``compute_campaign_statistics`` on it (target: 1,000 x 1,000
in < 60 s on 2 cores).
"""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np
from scipy import stats

from mcloads.campaign.statistics import (choose_fit, fit_all, lognormal_bound, normal_bound,
                                         order_statistic_bound, spearman_matrix, top_drivers)
from mcloads.campaign.statistics.tolerance import FIT_BOUND_FAMILIES, fitted_family_bound


def _env() -> dict:
    """CPU count and 1-minute load average (a shared machine inflates the times)."""
    return {"cpus": os.cpu_count(), "load_avg_1min": round(os.getloadavg()[0], 2)}


def main(n_items: int = 1000, n_cases: int = 1000, n_inputs: int = 20, seed: int = 0) -> dict:
    rng = np.random.default_rng(seed)
    inputs = rng.normal(size=(n_cases, n_inputs))
    w = rng.normal(size=(n_inputs, n_items)) / np.sqrt(n_inputs)
    base = inputs @ w  # loads depend linearly on the inputs ...
    loads = 100.0 + 10.0 * base + stats.gumbel_r.rvs(size=(n_cases, n_items), random_state=rng)
    t = {}
    t0 = time.perf_counter()
    fits = fit_all(loads)
    chosen, _ = choose_fit(fits)
    t["fits"] = time.perf_counter() - t0
    t1 = time.perf_counter()
    normal_bound(loads), lognormal_bound(loads), order_statistic_bound(loads)
    t["bounds"] = time.perf_counter() - t1
    t3 = time.perf_counter()
    for fam in FIT_BOUND_FAMILIES:
        if np.any(chosen == fam):
            fitted_family_bound(fits[fam], select=chosen == fam)
    t["fit_bounds"] = time.perf_counter() - t3
    t2 = time.perf_counter()
    rho, _ = spearman_matrix(inputs, loads)
    top_drivers(rho, k=5)
    t["sensitivity"] = time.perf_counter() - t2
    total = time.perf_counter() - t0
    out = {"n_items": n_items, "n_cases": n_cases, "seconds": round(total, 3),
           "per_item_ms": round(1e3 * total / n_items, 3), **{f"{k}_s": round(v, 3) for k, v in t.items()},
           "chosen": {k: int(v) for k, v in zip(*np.unique(chosen, return_counts=True))}, **_env()}
    print(json.dumps(out))
    return out


def campaign(n_items: int = 1000, n_cases: int = 1000, n_inputs: int = 20, batch: int = 100,
             seed: int = 0, root=None) -> dict:
    """Time :func:`compute_campaign_statistics` on a synthetic campaign directory."""
    import tempfile
    from pathlib import Path

    import pandas as pd

    from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics
    from mcloads.campaign.store import CampaignStore, extrema_frame
    from mcloads.inputs.manifest import write_manifest

    rng = np.random.default_rng(seed)
    tmp = tempfile.TemporaryDirectory() if root is None else None
    root = Path(tmp.name if tmp else root)
    names = [f"M_{j // 2}_at{j // 2}:{'pitch' if j % 2 == 0 else 'yaw'}" for j in range(n_items)]
    inputs = rng.normal(size=(n_cases, n_inputs))
    w = rng.normal(size=(n_inputs, n_items)) / np.sqrt(n_inputs)
    mx = 100.0 + 10.0 * (inputs @ w) + stats.gumbel_r.rvs(size=(n_cases, n_items), random_state=rng)
    mn = -mx + stats.norm.rvs(size=mx.shape, random_state=rng)
    t0 = time.perf_counter()
    store = CampaignStore(root)
    store.prepare()
    ids = np.arange(n_cases)
    for b in range(0, n_cases, batch):
        sl = slice(b, b + batch)
        store.write_batch(b // batch, extrema_frame(ids[sl], names, mx[sl], mn[sl], mx[sl] * 0, mx[sl] * 0),
                          pd.DataFrame({"case_id": ids[sl], "event": "liftoff", "time": 0.0}),
                          pd.DataFrame({"case_id": pd.Series([], dtype="int64")}), {n: "N*m" for n in names})
    man = pd.DataFrame({"case_id": ids, **{f"in{i:02d}": inputs[:, i] for i in range(n_inputs)}})
    write_manifest(man, root / "manifest.parquet", {c: "-" for c in man.columns})
    (root / "campaign.toml").write_text("[statistics]\nprobability = 0.99865\nconfidence = 0.9\n"
                                        "[mcloads]\nseed = 1\n")
    t_build = time.perf_counter() - t0
    t1 = time.perf_counter()
    out = compute_campaign_statistics(root)
    secs = time.perf_counter() - t1
    methods = out["statistics"]["design_method_max"].value_counts()
    res = {"mode": "campaign", "n_items": n_items, "n_cases": n_cases, "seconds": round(secs, 3),
           "build_s": round(t_build, 3), "rows": {k: int(len(v)) for k, v in out.items()},
           "design_methods": {str(k): int(v) for k, v in methods.items()}, **_env()}
    print(json.dumps(res))
    if tmp:
        tmp.cleanup()
    return res


if __name__ == "__main__":
    if sys.argv[1:2] == ["campaign"]:
        campaign(*(int(a) for a in sys.argv[2:4]))
    else:
        main(*(int(a) for a in sys.argv[1:3]))
