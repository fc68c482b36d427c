"""The default campaign end to end: the after-run phases against the cases (issue 17 item 5).

Runs ``mcloads run --out TMP --progress json`` (the embedded default liftoff campaign,
``--cases`` cases, ``--workers`` local Dask workers) as a subprocess into a temporary
directory, reads the phase timings from its final JSON summary line and prints one line per
phase with its time over the cases phase, then

    after-run / cases = X.XX

the time of the phases after the cases (statistics, governing reruns, HTML and PDF report)
over the time of the cases phase, both from the same run (target < 1), and last one JSON
line with every number, the command and the machine load just before.

    python benchmarks/bench_after_run.py                      # 2,000 cases, 2 workers
    python benchmarks/bench_after_run.py --cases 300 --workers 2
    python benchmarks/bench_after_run.py --cold-cache         # no stored pivot factors

The statistics phase reads the simulated pivot factors of the fit-family bounds from the
user's cache (``$MCLOADS_CACHE``, default ``~/.cache/mcloads``) as a user's run does;
``--cold-cache`` points it at an empty temporary folder instead (the first run on a
machine).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MCLOADS = Path(sys.executable).parent / "mcloads"
AFTER_RUN = ("statistics", "reruns", "HTML", "PDF")
"""The phases after the cases (``mcloads.campaign.progress.PHASES``)."""


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return ""


def summary_timings(stderr: str) -> tuple[dict, float | None]:
    """``(phase -> seconds, total seconds)`` of the ``--progress json`` summary object."""
    for line in reversed(stderr.splitlines()):
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if isinstance(rec, dict) and rec.get("phase") == "summary":
            return dict(rec.get("timings", {})), rec.get("total_s")
    return {}, None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--keep", type=Path, help="run into this directory (kept) instead")
    ap.add_argument("--cold-cache", action="store_true",
                    help="an empty pivot-factor cache (MCLOADS_CACHE in a temporary folder)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="mcloads-bench-after-run-") as tmp:
        out = args.keep or Path(tmp) / "run"
        cmd = [str(MCLOADS), "run", "--out", str(out), "--cases", str(args.cases),
               "--workers", str(args.workers), "--progress", "json"]
        env = dict(os.environ)
        if args.cold_cache:
            env["MCLOADS_CACHE"] = str(Path(tmp) / "cache")
        load_before = uptime()
        t0 = time.monotonic()
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.monotonic() - t0
    if proc.returncode != 0:
        sys.stderr.write(proc.stdout + proc.stderr)
        print(json.dumps({"error": f"exit {proc.returncode}", "command": cmd}))
        return 1
    phases, total = summary_timings(proc.stderr)
    cases = phases.get("cases")
    if not cases:
        sys.stderr.write(proc.stderr)
        print(json.dumps({"error": "no cases phase in the timing summary", "command": cmd}))
        return 1
    after = sum(phases.get(k, 0.0) for k in AFTER_RUN)
    for name, sec in phases.items():
        print(f"{name:<11} {sec:7.1f} s  ({sec / cases:.2f} x cases)")
    print(f"after-run   {after:7.1f} s  ({' + '.join(k for k in AFTER_RUN if k in phases)})")
    print(f"after-run / cases = {after / cases:.2f}  (target < 1)")
    print(json.dumps({"phases": phases, "total_s": total, "wall_s": round(wall, 1),
                      "after_run_s": round(after, 3), "cases_s": cases,
                      "after_run_over_cases": round(after / cases, 3), "cases": args.cases,
                      "workers": args.workers, "cold_cache": args.cold_cache,
                      "cpus": os.cpu_count(), "load": load_before, "command": cmd}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
