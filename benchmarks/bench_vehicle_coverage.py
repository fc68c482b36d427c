"""Coverage of the design rule on the vehicle's own loads: disjoint windows of a long campaign.

``bench_coverage.py`` measures the rule on named populations; this script measures it on
the per-case extremes the product actually produces. A long campaign (e.g. 10,000 cases)
is the reference: its empirical P quantile of each item and side stands in for the true
one. Its cases are cut, in case-id order, into disjoint windows of n cases; each window is
a campaign of n cases, and its design value (``design.design_values``, the product rule)
either covers the reference quantile or not. Per item, side and n it prints

* coverage [%]: windows whose design value is at least as extreme as the reference
  quantile (the rule promises the confidence C = 90 % for P = 99.865 %);
* the same against the two ends of a 90 % bootstrap interval of the reference quantile
  (``cov_lo`` / ``cov_hi``: how much the answer depends on the reference's own error);
* median cost (design - reference) / sd of the reference sample [-];
* the share of the reference's tail cases (beyond its P quantile) that recontact the
  launcher (fall back, S66 4.3), when the campaign records recontacts;
* the design bases of the windows.

``--all``: every distinct item instead (columns with zero range or an exact copy of an
earlier column left out), both sides, one window size: the distribution of the coverage
over the item-sides, the share below 50 / 70 / 80 / 85 %, the share of windows per design
basis among the poorly covered ones, and the worst item-sides (a few minutes at
n = 300 for 10,000 cases x 1,143 items: every window's GEV fits).

Usage (the numbers in docs/statistics.md, *Coverage on the default vehicle*)::

    mcloads run --cases 10000 --out /tmp/c10k --no-report
    python benchmarks/bench_vehicle_coverage.py /tmp/c10k --n 100 200 300 500
    python benchmarks/bench_vehicle_coverage.py /tmp/c10k --all --n 300
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path

import numpy as np

from mcloads.campaign.statistics.campaign_stats import recontact_cases
from mcloads.campaign.statistics.design import design_values
from mcloads.campaign.store import CampaignStore

P = 0.99865
#: the interface loads a review asks for first, with the sides that carry their design load
DEFAULT_ITEMS = ("P_21-22_at21:min", "P_21-22_at21:max", "PEQ_21-22_at21:comp:min",
                 "M_21-22_at21:res:max", "V_21-22_at21:res:max", "N_21:max",
                 "P_12-13_at12:min", "PEQ_12-13_at12:comp:min", "M_12-13_at12:res:max",
                 "N_12:max")


def reference_quantile(x, side, p=P, n_boot=400, seed=0):
    """Empirical P quantile of the reference sample in load sign, with a 90 % percentile
    bootstrap interval (lo = less extreme end)."""
    sg = 1.0 if side == "max" else -1.0
    u = sg * x
    q = float(np.quantile(u, p))
    rng = np.random.default_rng(seed)
    qb = np.quantile(u[rng.integers(0, u.size, (n_boot, u.size))], p, axis=1)
    lo, hi = np.quantile(qb, [0.05, 0.95])
    return sg * q, sg * lo, sg * hi


def window_designs(x, n: int, side: str):
    """Design values of the disjoint case-id windows of n cases of each column of x
    (cases x items, or one item's cases): (values (windows, items) in upper-tail sign,
    bases (windows, items)). The windows of all items go through one batched call."""
    x = np.asarray(x, float).reshape(x.shape[0], -1)
    k, m = x.shape[0] // n, x.shape[1]
    w = x[:k * n].reshape(k, n, m).transpose(1, 0, 2).reshape(n, k * m)
    r = design_values(w, side)
    sg = 1.0 if side == "max" else -1.0
    return ((sg * r.value).reshape(k, m),
            np.asarray(r.basis, dtype=object).reshape(k, m))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("campaign", type=Path, help="a long campaign directory (its extrema)")
    ap.add_argument("--n", type=int, nargs="+", default=[100, 200, 300, 500])
    ap.add_argument("--items", nargs="+", default=list(DEFAULT_ITEMS),
                    help="ITEM:SIDE (side max or min)")
    ap.add_argument("--all", action="store_true",
                    help="every distinct item, both sides, at the first --n (a summary)")
    args = ap.parse_args(argv)
    store = CampaignStore(args.campaign)
    case_ids, names, arr, _ = store.extrema_arrays()
    names = list(names)
    if not len(case_ids):
        sys.exit(f"{args.campaign}: no completed batches")
    back = None
    counts = recontact_cases(store.read_events())
    if counts is not None:
        back = np.array([counts.get(int(c), 0.0) > 0 for c in case_ids])
    n_ref = len(case_ids)
    print(json.dumps({"measurement": "reference", "campaign": str(args.campaign),
                      "cases": n_ref, "p": P, "confidence": 0.9,
                      "recontact_share": None if back is None else round(float(back.mean()), 4)}))
    if args.all:
        return all_items(names, arr, args.n[0])
    for spec in args.items:
        item, side = spec.rsplit(":", 1)
        if item not in names or side not in ("max", "min"):
            sys.exit(f"--items {spec}: expected ITEM:max or ITEM:min with ITEM in the campaign")
        x = arr[side][:, names.index(item)]
        sg = 1.0 if side == "max" else -1.0
        q, lo, hi = reference_quantile(x, side)
        tail = sg * x >= sg * q
        share = None if back is None else round(float(back[tail].mean()), 3)
        sd = float(np.std(x))
        for n in args.n:
            k = n_ref // n
            if k < 2:
                continue
            v, basis = window_designs(x, n, side)
            v, basis = v[:, 0], basis[:, 0]
            print(json.dumps({
                "measurement": "window_coverage", "item": item, "side": side, "n": n,
                "windows": k, "reference": round(q, 6),
                "coverage_pct": round(100 * float(np.mean(v >= sg * q)), 1),
                "cov_lo_pct": round(100 * float(np.mean(v >= sg * lo)), 1),
                "cov_hi_pct": round(100 * float(np.mean(v >= sg * hi)), 1),
                "median_cost_sd": round(float(np.median((v - sg * q) / sd)), 2),
                "tail_recontact_share": share,
                "basis": dict(Counter(str(b) for b in basis))}))
    return 0


def distinct_columns(x):
    """Indices of the columns of x with a non-zero range that are not an exact copy of an
    earlier column (the same series under two names)."""
    seen, keep = set(), []
    for j in range(x.shape[1]):
        col = x[:, j]
        if not np.nanmax(col) > np.nanmin(col):
            continue
        key = col.tobytes()
        if key not in seen:
            seen.add(key)
            keep.append(j)
    return keep


def all_items(names, arr, n):
    """The ``--all`` summary: coverage of every distinct item-side at window size n."""
    n_ref = arr["max"].shape[0]
    k = n_ref // n
    if k < 2:
        sys.exit(f"--all --n {n}: fewer than 2 windows of {n} in {n_ref} cases")
    cov, where, bases = [], [], []
    for side in ("max", "min"):
        x = arr[side]
        cols = distinct_columns(x)
        sg = 1.0 if side == "max" else -1.0
        q = sg * np.quantile(sg * x[:, cols], P, axis=0)
        v, basis = window_designs(x[:, cols], n, side)
        cov.append((v >= sg * q[None, :]).mean(axis=0))
        where += [(names[j], side) for j in cols]
        bases.append(basis)
    cov = np.concatenate(cov)
    basis = np.concatenate(bases, axis=1)
    poor = cov < 0.5
    print(json.dumps({
        "measurement": "all_items_coverage", "n": n, "windows": k, "item_sides": int(cov.size),
        "coverage_pct_quantiles": {f"p{a}": round(100 * float(np.percentile(cov, a)), 1)
                                   for a in (5, 10, 25, 50)},
        "share_below_pct": {str(t): round(100 * float(np.mean(cov < t / 100)), 1)
                            for t in (50, 70, 80, 85)},
        "bases_of_poor_windows": dict(Counter(str(b) for b in basis[:, poor].ravel())),
        "worst": [{"item": where[i][0], "side": where[i][1],
                   "coverage_pct": round(100 * float(cov[i]), 1)}
                  for i in np.argsort(cov, kind="stable")[:10]]}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
