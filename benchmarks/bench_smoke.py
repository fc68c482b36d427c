"""`mcloads run --smoke` end to end: wall time, time to the first progress line, phases.

Runs ``mcloads run --smoke`` (the embedded default campaign, default workers: the number of
cores) as a subprocess into a temporary directory, its stderr piped (the periodic-line
progress), and prints one JSON line on stdout:

    {"wall_s": ..., "first_progress_s": ..., "timing": "mcloads: timing: models ...",
     "phases": {"models": ..., ...}, "load": "<uptime>", "cases": 16, "workers": "default"}

``first_progress_s`` is measured from the start of the subprocess to the first stderr line
(``mcloads: building models ...``); ``cases_start_s`` to the line that starts the cases
phase (``mcloads: cases 0/16 cases ...``, written when the first batch is submitted: the
models are built and the workers are up), the issue-16 start-up measure (target < 5 s).
The issue-17 target: ``wall_s`` under 60 s on the 2-core development machine.

    python benchmarks/bench_smoke.py                # the default smoke run
    python benchmarks/bench_smoke.py --workers 0    # in-process (no Dask start-up)
    python benchmarks/bench_smoke.py --cases 96     # 6 batches: with the Dask start-up
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

MCLOADS = Path(sys.executable).parent / "mcloads"


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return ""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=None, help="default: mcloads' default")
    ap.add_argument("--keep", type=Path, help="run into this directory (kept) instead")
    ap.add_argument("--cases", type=int, default=None,
                    help="run N cases without a report instead of --smoke (more than one "
                         "batch: the local Dask cluster starts)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="mcloads-bench-smoke-") as tmp:
        out = args.keep or Path(tmp) / "smoke"
        cmd = [str(MCLOADS), "run", "--out", str(out)]
        cmd += ["--smoke"] if args.cases is None else ["--cases", str(args.cases), "--no-report"]
        if args.workers is not None:
            cmd += ["--workers", str(args.workers)]
        load_before = uptime()
        t0 = time.monotonic()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        first: list[float] = []
        err_lines: list[str] = []
        cases_start: list[float] = []

        def read_err():
            for line in proc.stderr:
                now = time.monotonic() - t0
                if not first:
                    first.append(now)
                if not cases_start and line.startswith("mcloads: cases ") and "..." in line:
                    cases_start.append(now)
                err_lines.append(line.rstrip("\n"))

        reader = threading.Thread(target=read_err)
        reader.start()
        stdout = proc.stdout.read()
        proc.wait()
        reader.join()
        wall = time.monotonic() - t0
    if proc.returncode != 0:
        sys.stderr.write(stdout + "\n".join(err_lines) + "\n")
        print(json.dumps({"error": f"exit {proc.returncode}"}))
        return 1
    timing = next((line for line in err_lines if line.startswith("mcloads: timing: ")), "")
    phases = {}
    for part in timing[len("mcloads: timing: "):].split(", "):
        name, _, rest = part.partition(" ")
        if rest.endswith(" s"):
            phases[name] = float(rest[:-2])
    print(json.dumps({"wall_s": round(wall, 1),
                      "first_progress_s": round(first[0], 2) if first else None,
                      "cases_start_s": round(cases_start[0], 2) if cases_start else None,
                      "timing": timing, "phases": phases, "load": load_before,
                      "cases": args.cases or 16, "workers": args.workers if args.workers is not None
                      else "default"}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
