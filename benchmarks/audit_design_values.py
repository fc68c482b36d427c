"""Audit the design values of campaign directories: what a loads engineer checks first.

For each campaign directory (``mcloads stats`` already run), per side over the distinct,
non-zero items: how many design values lie beyond 10x the observed extreme from the mean
without the ``beyond-10x`` flag (must be 0), how many are less extreme than the observed
extreme (must be 0), the design bases, and the first lines of the governing list that
``mcloads stats`` prints (the interfaces' design loads come first). Exit status 1 when a
"must be 0" count is not 0. Usage::

    mcloads run --smoke --out /tmp/a16 --no-report && mcloads stats /tmp/a16
    mcloads run --cases 300 --out /tmp/a300 --no-report && mcloads stats /tmp/a300
    python benchmarks/audit_design_values.py /tmp/a16 /tmp/a300
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from mcloads.campaign.statistics.campaign_stats import summary_lines

BEYOND = 10.0


def audit(st: pd.DataFrame) -> dict:
    """Counts per side over the distinct, non-zero items of a statistics table."""
    keep = np.ones(len(st), dtype=bool)
    if "zero" in st.columns:
        keep &= ~st["zero"].astype(bool).to_numpy()
    if "duplicate_of" in st.columns:
        keep &= st["duplicate_of"].fillna("").astype(str).to_numpy() == ""
    d = st[keep]
    out = {"items": len(st), "distinct": int(keep.sum())}
    for side, sign in (("max", 1.0), ("min", -1.0)):
        design = d[f"design_{side}"].to_numpy(float)
        ext = d[side].to_numpy(float)
        mean = d[f"mean_{side}"].to_numpy(float)
        flag = d.get(f"design_flag_{side}", pd.Series([""] * len(d))).fillna("").astype(str).to_numpy()
        with np.errstate(invalid="ignore"):
            far = np.abs(design - mean) > BEYOND * np.abs(ext - mean)
            inside = sign * design < sign * ext
        flagged = np.array(["beyond-10x" in f for f in flag])
        out[side] = {"beyond_10x_unflagged": int(np.sum(far & ~flagged)),
                     "beyond_10x_flagged": int(np.sum(far & flagged)),
                     "less_extreme_than_observed": int(np.sum(inside)),
                     "basis": d.get(f"design_basis_{side}", pd.Series(dtype=str)).value_counts().to_dict()}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", type=Path)
    ap.add_argument("--lines", type=int, default=14, help="governing lines shown per directory")
    args = ap.parse_args(argv)
    bad = False
    for d in args.dirs:
        if not (d / "statistics.parquet").is_file():
            print(f"## {d}: no statistics.parquet (run `mcloads stats {d}` first)")
            bad = True
            continue
        st = pd.read_parquet(d / "statistics.parquet")
        a = audit(st)
        n = int(np.nanmax(st["n"].to_numpy(float))) if len(st) else 0
        print(f"## {d}: N = {n}, {a['items']} items, {a['distinct']} distinct non-zero")
        for side in ("max", "min"):
            s = a[side]
            print(f"  {side}: beyond 10x unflagged {s['beyond_10x_unflagged']}, flagged "
                  f"{s['beyond_10x_flagged']}; less extreme than observed {s['less_extreme_than_observed']}; "
                  f"basis {s['basis']}")
            bad |= s["beyond_10x_unflagged"] > 0 or s["less_extreme_than_observed"] > 0
        for line in summary_lines({"statistics": st})[:args.lines]:
            print("  |", line)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
