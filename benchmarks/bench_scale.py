"""A large campaign through the CLI: client peak RSS, ``mcloads status`` while it runs,
``mcloads stats`` afterwards (issue 18, item 7).

Runs ``mcloads run --cases N --no-report --progress json`` as a subprocess (the embedded
default liftoff campaign unless a config is given), polls the client process's peak RSS
(``VmHWM`` in ``/proc/PID/status``, the client alone) and the largest RSS of its
descendants (the Dask nanny and worker processes), runs ``mcloads status DIR`` when the
run passes 25, 50 and 75 % of its cases and once after it, then ``mcloads stats DIR``. Each
``status`` / ``stats`` is timed, and its peak RSS read from ``wait4`` (the process, or its
largest waited-for child). One JSON line on stdout:

    {"cases": 20000, "workers": 2, "run_s": ..., "cases_per_s": ..., "client_peak_rss_mb": ...,
     "client_rss_mb_at": {"25%": ..., ...}, "worker_peak_rss_mb": ...,
     "status": [{"at": "25%", "s": ..., "peak_rss_mb": ...}, ...],
     "stats_s": ..., "stats_peak_rss_mb": ..., "stats_rc": 0, "load": "<uptime>", ...}

``--mcloads PATH`` runs another installation's ``mcloads`` (a base commit's venv, for a
before/after line in the same session); ``--reuse DIR`` skips the run and measures
``status`` and ``stats`` on a directory already made (``--cases`` is then ignored).

    python benchmarks/bench_scale.py --cases 20000 --dir /tmp/scale20k
    python benchmarks/bench_scale.py --reuse /tmp/scale20k
    python benchmarks/bench_scale.py --cases 2000 --quick-check   # a short try of the script
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

MCLOADS = Path(sys.executable).parent / "mcloads"
PAGE_KB = 1024


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return ""


def _status_kb(pid: int, key: str) -> int:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith(key + ":"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0


def _descendants(pid: int) -> list[int]:
    """Every live descendant of ``pid`` (from /proc/*/stat parent links)."""
    parent: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as fh:
                text = fh.read()
            parent[int(entry)] = int(text.rsplit(")", 1)[1].split()[1])
        except (OSError, ValueError, IndexError):
            continue
    out, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        frontier += kids
    return out


def timed(cmd: list[str], timeout: float | None = None) -> dict:
    """Run ``cmd``; wall seconds, exit code, peak RSS (MB) from wait4, last stderr line."""
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out_chunks: list[bytes] = []
    err_chunks: list[bytes] = []
    readers = [threading.Thread(target=lambda s=s, b=b: b.append(s.read()), daemon=True)
               for s, b in ((proc.stdout, out_chunks), (proc.stderr, err_chunks))]
    for r in readers:
        r.start()
    killer = None
    if timeout is not None:
        killer = threading.Timer(timeout, proc.kill)
        killer.start()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.monotonic() - t0
    if killer is not None:
        killer.cancel()
    for r in readers:
        r.join()
    proc.returncode = os.waitstatus_to_exitcode(status)
    err = b"".join(err_chunks).decode(errors="replace").strip().splitlines()
    return {"s": round(wall, 2), "rc": proc.returncode,
            "peak_rss_mb": round(usage.ru_maxrss / 1024, 1),
            "timed_out": bool(timeout is not None and wall >= timeout),
            "stdout": b"".join(out_chunks).decode(errors="replace"),
            "last_stderr": err[-1][:300] if err else ""}


def run_campaign(args, out: Path, result: dict) -> None:
    cmd = [str(args.mcloads), "run"] + ([str(args.config)] if args.config else []) + [
        "--cases", str(args.cases), "--no-report", "--out", str(out), "--progress", "json",
        "--workers", str(args.workers), "--batch-size", str(args.batch_size)]
    t0 = time.monotonic()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    state = {"done": 0, "cases_t0": None, "cases_t1": None, "summary": None}
    err_tail: list[str] = []

    def read_err():
        for line in proc.stderr:
            err_tail[:] = (err_tail + [line.rstrip("\n")])[-20:]
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if rec.get("phase") == "cases":
                state["done"] = int(rec.get("done") or 0)
                if state["cases_t0"] is None:
                    state["cases_t0"] = time.monotonic()
                if rec.get("state") == "end":
                    state["cases_t1"] = time.monotonic()
            elif rec.get("phase") == "summary":
                state["summary"] = rec
    reader = threading.Thread(target=read_err, daemon=True)
    reader.start()
    hwm = 0
    worker_peak = 0
    rss_at: dict[str, float] = {}
    statuses = []
    marks = [0.25, 0.5, 0.75]
    while proc.poll() is None:
        hwm = max(hwm, _status_kb(proc.pid, "VmHWM"))
        for kid in _descendants(proc.pid):
            worker_peak = max(worker_peak, _status_kb(kid, "VmRSS"))
        if marks and state["done"] >= marks[0] * args.cases:
            label = f"{int(marks.pop(0) * 100)}%"
            rss_at[label] = round(_status_kb(proc.pid, "VmRSS") / 1024, 1)
            st = timed([str(args.mcloads), "status", str(out)])
            statuses.append({"at": label, "s": st["s"], "peak_rss_mb": st["peak_rss_mb"],
                             "rc": st["rc"]})
        time.sleep(args.poll)
    reader.join()
    wall = time.monotonic() - t0
    cases_s = (state["cases_t1"] - state["cases_t0"]
               if state["cases_t0"] is not None and state["cases_t1"] is not None else None)
    result.update({
        "run_rc": proc.returncode, "run_s": round(wall, 1),
        "cases_phase_s": round(cases_s, 1) if cases_s else None,
        "cases_per_s": round(args.cases / cases_s, 2) if cases_s else None,
        "client_peak_rss_mb": round(hwm / 1024, 1), "client_rss_mb_at": rss_at,
        "worker_peak_rss_mb": round(worker_peak / 1024, 1), "status": statuses,
        "run_timings": (state["summary"] or {}).get("timings"),
    })
    if proc.returncode != 0:
        result["run_stderr_tail"] = err_tail


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", nargs="?", help="campaign TOML (default: the embedded one)")
    ap.add_argument("--cases", type=int, default=20000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--dir", type=Path, default=None,
                    help="output directory (default /tmp/mcloads-bench-scale-<cases>)")
    ap.add_argument("--reuse", type=Path, default=None,
                    help="measure status and stats on this directory; no run")
    ap.add_argument("--mcloads", type=Path, default=MCLOADS,
                    help=f"the mcloads executable (default {MCLOADS})")
    ap.add_argument("--stats-timeout", type=float, default=1800.0,
                    help="seconds before `mcloads stats` is killed (default 1800)")
    ap.add_argument("--no-stats", action="store_true", help="skip `mcloads stats`")
    ap.add_argument("--poll", type=float, default=0.2, help="RSS poll interval, s")
    args = ap.parse_args(argv)
    result: dict = {"mcloads": str(args.mcloads), "workers": args.workers,
                    "batch_size": args.batch_size, "cpus": os.cpu_count(),
                    "load_before": uptime()}
    if args.reuse is not None:
        out = args.reuse
    else:
        out = args.dir or Path(f"/tmp/mcloads-bench-scale-{args.cases}")
        if out.exists():
            ap.error(f"{out} exists: remove it, or measure it with --reuse {out}")
        result["cases"] = args.cases
        run_campaign(args, out, result)
    st = timed([str(args.mcloads), "status", str(out)])
    result["status_after"] = {"s": st["s"], "peak_rss_mb": st["peak_rss_mb"], "rc": st["rc"]}
    for line in st["stdout"].splitlines():
        if line.startswith("cases:"):
            result["status_cases_line"] = line
    if not args.no_stats:
        stt = timed([str(args.mcloads), "stats", "--progress", "lines", str(out)],
                    timeout=args.stats_timeout)
        result.update({"stats_s": stt["s"], "stats_rc": stt["rc"],
                       "stats_peak_rss_mb": stt["peak_rss_mb"],
                       "stats_timed_out": stt["timed_out"],
                       "stats_last_line": stt["last_stderr"]})
    result["load_after"] = uptime()
    result["dir"] = str(out)
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
