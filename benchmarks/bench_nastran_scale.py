"""A Nastran-size modal vehicle through the vehicle-file path: worker peak RSS and time per
case of a small liftoff campaign, against pyyeti SolveUnc + LTM product + maxmin on the same
cases (issue 16 item 4: worker peak RSS < 2 GB, >= 2x the pyyeti route).

One BLAS thread everywhere (``OPENBLAS_NUM_THREADS=OMP_NUM_THREADS=MKL_NUM_THREADS=1`` set
before numpy is imported; the CLI's worker pins one thread itself).

1. **Vehicle** (written into a temporary folder, or ``--dir``; ``--reuse`` keeps one made
   before): a SYNTHETIC two-stage launcher, in-lbf-s, as the Nastran way of
   ``docs/vehicle.md`` (``[modal]`` tables, one binary OP4 file per axis and condition).
   Physical model, assembled by ``mcloads.models.fem.assemble`` so that item names, signs
   and LTM rows follow the stick convention: a 200-node primary beam (10-in elements,
   y + rz with rotary inertia on every node; bars on the axial axis) and 1,700 secondary
   masses (brackets, lines, boxes: 5-100 lbf each on a spring to a primary node, fixed-base
   frequencies 496 of them log-uniform in 2-80 Hz, the others 130-2,500 Hz, drawn
   separately for the lateral and the axial axis); ``pad`` adds the launcher springs at
   node 191 (Sta 1900) to ground G, ``free`` leaves them out. Lateral 2,100 DOFs, axial
   1,900. Every mode by a full dense eigen-solution; the files hold the lowest 500 modes
   (``FREQ``, mass-normalised ``PHI``), the diagonal mass (``MAA``, sparse), the residual
   flexibility of the modes left out (``RFLEX``, dense: with it the static flexibility is
   exact, so mode-acceleration recovery is allowed) and the LTM (``LTMD``, sparse). No
   stiffness matrix: with ``KAA`` (a small sparse file) the reader and ``ModalModel.ltm_f``
   take ``spd_solve``'s extended-precision refinement, O(n_dof^2 (n_dof + n_items))
   ``np.longdouble`` products (~0.2 GFlop/s here), many minutes at this size. The
   launcher contact stiffness then comes from ``[roles.launcher] contact_stiffness``.
   Items (the fem convention): lateral V/M at both ends of every beam, F of every spring,
   MR of the launcher's rotational spring, A and D of every mass: 6,298 (pad), recovered
   in pitch and yaw; axial P at both ends of every bar and spring, A, D: 7,600. With the
   interface items' parts and derived items the campaign records 20,528 items.
   Campaign: two engines of role ``main`` (420,000 lbf each, T/W 1.32), parametric
   buildups, controlled release, ``dt = 1 ms``, ``duration = 19.999 s`` (20,000 steps),
   500 modes on every model (the 500th at most 100 Hz: 10 steps per period), mode
   acceleration (``--recovery displacement`` for mode displacement), every item monitored.
2. **CLI**: ``mcloads run CONFIG --cases N --batch-size 1 --workers 1 --no-report
   --progress json`` as a subprocess; every 0.2 s the client's ``VmHWM`` / ``VmRSS`` and
   those of its descendants (nanny, worker) from ``/proc``. Steady seconds per case = time
   between the first and the last case's progress update / (N - 1).
3. **In process** (a child of this script, so its peak is its own): ``build_context`` of
   the same campaign, then per case (case 0 is the warm-up, the others are measured):
   ``ctx.run_batch([cid])`` and the pyyeti route on the same case, alternately. Peak memory
   of each case = ``VmHWM`` after it (reset before it through ``/proc/self/clear_refs``)
   less ``VmRSS`` before it. The pyyeti route is ``bench_campaign.PyyetiLoop`` (SolveUnc on
   the pad set up to the liftoff step, the state transferred, SolveUnc on the free set to
   the end; axial and both lateral planes; the same recovery matrices ``ltm @ z`` per
   segment joined with ``np.hstack``; ``pyyeti.cla.maxmin`` of every history matrix; the
   derived interface items), with every item's own LTM row (the project recovers each
   distinct row once, ``liftoff.distinct_rows``; a pyyeti user has the full LTM).

JSON lines: ``vehicle`` (sizes, files, frequencies), ``cli_run`` (steady s per case,
phases, worker / client peak RSS), ``inprocess`` (ms per case, per-case peak memory,
agreement of the two routes), ``ratios`` (speedup vs the >= 2 target, worker peak vs 2 GB).

    python benchmarks/bench_nastran_scale.py                 # 3 CLI cases, 3 in-process
    python benchmarks/bench_nastran_scale.py --dir /tmp/nv --reuse   # keep / reuse the vehicle
    python benchmarks/bench_nastran_scale.py --quick         # small vehicle, plumbing only

Last result (2026-12-25 05:57, 2-core VM, load 0.5-1.1, reused vehicle): 162.7 MB of
files, 500th mode 74.8-77.1 Hz; CLI steady 8.6 s per case, worker peak RSS 1.61 GB (0.60 GB
at the start of the cases: the context; target < 2 GB met), client 3.11 GB; in process
8.4 s per case against 21.8 s for the pyyeti route: 2.59x (target >= 2 met; 2.52x against
the CLI's steady time). benchmarks/README.md has the history (4.67 GB at first) and where
the worker's memory goes.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy is imported: one BLAS thread here and in workers

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
MCLOADS = Path(sys.executable).parent / "mcloads"
GB = 1024.0 ** 3
TARGETS = {"speedup_vs_pyyeti": 2.0, "worker_peak_rss_gb": 2.0}
G_IN = 386.08858267716535  # standard gravity [in/s^2]


def emit(**kw):
    kw.setdefault("cpus", os.cpu_count())
    kw["load_avg_1min"] = round(os.getloadavg()[0], 2)
    print(json.dumps(kw, sort_keys=True), flush=True)


# ---- the vehicle -------------------------------------------------------------------------

FULL = {"nb": 200, "na": 1700, "low": 496, "modes": 500, "duration": "19.999 s"}
QUICK = {"nb": 40, "na": 150, "low": 56, "modes": 60, "duration": "1.999 s"}


def _primary(nb):
    """Stations [in], weights [lbf], EI [lbf-in^2], EA [lbf] of the primary nodes 1..nb."""
    s = np.arange(nb) * (2000.0 / nb)
    frac = s / 2000.0
    w = np.select([frac < 0.10, frac < 0.15, frac < 0.40, frac < 0.425, frac < 0.95, frac < 0.995],
                  [300.0, 1500.0, 2600.0, 800.0, 3800.0, 1200.0], 16000.0) * (200.0 / nb)
    ei = np.select([frac < 0.10, frac < 0.15, frac < 0.40, frac < 0.425, frac < 0.95],
                   [4e11, 1e12, 2e12, 2.5e12, 4e12], 5e12)
    ea = np.select([frac < 0.10, frac < 0.15, frac < 0.40, frac < 0.425, frac < 0.95],
                   [2e8, 5e8, 8e8, 9e8, 1.1e9], 1.2e9)
    return s, w, ei, ea


def structures(p, seed=16):
    """The four ``mcloads.models.fem.Structure`` (axis, condition) of the vehicle."""
    from mcloads.models.fem import AxialBar, Beam, Node, Spring, Structure

    rng = np.random.default_rng(seed)
    nb, na = p["nb"], p["na"]
    st, w, ei, ea = _primary(nb)
    ids = [str(i + 1) for i in range(nb)]
    launcher = ids[int(round(0.95 * nb))]  # Sta 1900, aft skirt
    host = rng.integers(1, nb - 1, size=na)  # nodes 2 .. nb-1
    app = [f"a{j + 1}" for j in range(na)]
    w_app = np.exp(rng.uniform(np.log(5.0), np.log(100.0), na))
    m_app = w_app / G_IN

    def freqs():
        f = np.concatenate([np.exp(rng.uniform(np.log(2.0), np.log(80.0), p["low"])),
                            np.exp(rng.uniform(np.log(130.0), np.log(2500.0), na - p["low"]))])
        return rng.permutation(f)

    f_lat, f_ax = freqs(), freqs()
    nodes = tuple(Node(i, float(s)) for i, s in zip(ids, st))
    nodes += tuple(Node(a, float(st[h])) for a, h in zip(app, host))
    nodes += (Node("G", float(st[int(ids.index(launcher))])),)
    masses = {i: float(x / G_IN) for i, x in zip(ids, w)}
    masses.update({a: float(m) for a, m in zip(app, m_app)})
    inertias = {i: float(x / G_IN * 1800.0) for i, x in zip(ids, w)}  # r_g^2 = R^2/2, R = 60 in
    k_lat = m_app * (2 * np.pi * f_lat) ** 2
    k_ax = m_app * (2 * np.pi * f_ax) ** 2
    beams = tuple(Beam(ids[i], ids[i + 1], float(ei[i]), float(ei[i + 1]))
                  for i in range(nb - 1))
    bars = tuple(AxialBar(ids[i], ids[i + 1], float(ea[i]), float(ea[i + 1])) for i in range(nb - 1))
    sec_lat = tuple(Spring(ids[h], a, float(k), "translational") for h, a, k in zip(host, app, k_lat))
    sec_ax = tuple(Spring(ids[h], a, float(k), "axial") for h, a, k in zip(host, app, k_ax))
    pad_lat = (Spring(launcher, "G", 2.0e6, "translational"), Spring(launcher, "G", 5.0e10, "rotational"))
    pad_ax = (Spring(launcher, "G", 3.0e6, "axial"),)
    out = {}
    for cond in ("pad", "free"):
        out[("lateral", cond)] = Structure(
            "nastran-scale", "lateral", nodes, beams=beams,
            springs=sec_lat + (pad_lat if cond == "pad" else ()), masses=masses,
            inertias=inertias, grounded=("G",))
        out[("longitudinal", cond)] = Structure(
            "nastran-scale", "longitudinal", nodes, bars=bars,
            springs=sec_ax + (pad_ax if cond == "pad" else ()), masses=masses, grounded=("G",))
    info = {"launcher": launcher, "ids": ids, "stations": st, "contact_stiffness": 3.0e6,
            "weight_lbf": float(w.sum() + w_app.sum())}
    return out, info


def modes(asm, axis, condition, n_keep):
    """All modes of an assembly (M diagonal, every DOF with mass); the first ``n_keep``
    (rigid modes exact) and the residual flexibility of the others."""
    import scipy.linalg as sla

    from mcloads.models.modes import cg_station, mass_orthonormalize, rigid_body_shapes

    m = np.diag(asm.mass)
    if np.any(m <= 0) or np.count_nonzero(asm.mass - np.diag(m)):
        raise RuntimeError("expected a diagonal mass with every DOF massed")
    d = 1.0 / np.sqrt(m)
    w2, v = sla.eigh(d[:, None] * asm.stiffness * d[None, :], driver="evd")
    phi = d[:, None] * v
    n_r = {"pad": 0, "free": 2 if axis == "lateral" else 1}[condition]
    if n_r:
        dofs, stations = list(asm.dof_names), asm.node_station
        rig = mass_orthonormalize(rigid_body_shapes(dofs, stations, axis,
                                                    cg_station(dofs, stations, asm.mass)), asm.mass)
        el = phi[:, n_r:]
        el = el - rig @ (rig.T @ (m[:, None] * el))
        phi = np.hstack([rig, el])
        w2 = np.concatenate([np.zeros(n_r), w2[n_r:]])
    f = np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
    f[:n_r] = 0.0
    hi = slice(n_keep, None)
    resid = (phi[:, hi] / w2[hi]) @ phi[:, hi].T
    resid = 0.5 * (resid + resid.T)
    return f[:n_keep], phi[:, :n_keep], resid, f


def write_vehicle(folder: Path, p) -> dict:
    """Vehicle files and the campaign into ``folder``; returns facts for the JSON line."""
    import csv

    import scipy.sparse as sp
    from pyyeti.nastran import op4

    from mcloads.models.fem import assemble

    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    structs, info = structures(p)
    facts = {"primary_nodes": p["nb"], "secondary_masses": p["na"], "modes_kept": p["modes"],
             "weight_lbf": round(info["weight_lbf"]), "models": {}}
    tables, dofs_of = [], {}
    for (axis, cond), s in structs.items():
        asm = assemble(s)
        f, phi, resid, f_all = modes(asm, axis, cond, p["modes"])
        if f[-1] > 100.0:
            raise RuntimeError(f"{axis} {cond}: mode {p['modes']} at {f[-1]:.1f} Hz > 100 Hz")
        tag = f"{axis}_{cond}"
        if axis in dofs_of and dofs_of[axis] != asm.dof_names:
            raise RuntimeError(f"{axis}: pad and free DOFs differ")
        if axis not in dofs_of:
            dofs_of[axis] = asm.dof_names
            with open(folder / f"{axis}_dofs.csv", "w", newline="") as fh:
                wr = csv.writer(fh)
                wr.writerow(["dof", "station"])
                wr.writerows([d, repr(asm.node_station[d.split(":")[0]])] for d in asm.dof_names)
        with open(folder / f"{tag}_items.csv", "w", newline="") as fh:
            wr = csv.writer(fh)
            wr.writerow(["item", "quantity", "node", "station", "unit", "element"])
            wr.writerows([o.name, o.quantity, o.node, repr(o.station), o.unit, o.element or ""]
                         for o in asm.outputs)
        op4.write(str(folder / f"{tag}.op4"),
                  {"FREQ": f[None, :], "PHI": phi, "MAA": sp.csc_matrix(asm.mass),
                   "RFLEX": resid, "LTMD": sp.csc_matrix(asm.ltm_d)}, binary=True)
        tables.append(f'[modal.{axis}.{cond}]\nfile = "{tag}.op4"\ndofs = "{axis}_dofs.csv"\n'
                      'frequencies = "FREQ"\nshapes = "PHI"\nmass = "MAA"\n'
                      'residual_flexibility = "RFLEX"\ndamping = 0.01\nltm = "LTMD"\n'
                      f'items = "{tag}_items.csv"\n')
        facts["models"][tag] = {
            "dofs": len(asm.dof_names), "items": len(asm.outputs), "all_modes": int(f_all.size),
            "modes_below_100hz": int(np.sum(f_all < 100.0)), "f_first_elastic_hz":
            round(float(f[f > 0][0]), 3), "f_kept_max_hz": round(float(f[-1]), 2),
            "ltm_nonzeros": int(np.count_nonzero(asm.ltm_d))}
    ids, st = info["ids"], info["stations"]
    nb = len(ids)
    pay = [ids[i] for i in range(nb) if 0.10 <= st[i] / 2000.0 < 0.15]
    ss = next(i for i in range(nb) if st[i] / 2000.0 >= 0.425) - 1  # forward ring of stage 1
    sp_ = len([i for i in range(nb) if st[i] / 2000.0 < 0.15]) - 1  # payload adapter
    engines, gimbal = ids[-1], ids[-6]
    (folder / "vehicle.toml").write_text(f"""# SYNTHETIC Nastran-size modal vehicle written by benchmarks/bench_nastran_scale.py
format = 1
name = "nastran-scale"
description = "SYNTHETIC {nb}-node primary beam + {p['na']} secondary masses, {p['modes']} modes per model"
units = "in-lbf-s"

{chr(10).join(tables)}
[roles.launcher]
node = "{info['launcher']}"
ground = "G"
contact_stiffness = {info['contact_stiffness']!r}

[roles.engines.main]
node = "{engines}"
gimbal = "{gimbal}"
moment_node = "{gimbal}"
arm = 40.0
thrust = 420000.0

[roles.interfaces.stage_payload]
node = "{ids[sp_]}"
element = "{ids[sp_]}-{ids[sp_ + 1]}"
radius = 50.0
label = "Stage/payload Sta {st[sp_]:g}"

[roles.interfaces.stage_stage]
node = "{ids[ss]}"
element = "{ids[ss]}-{ids[ss + 1]}"
radius = 60.0
label = "Stage/stage Sta {st[ss]:g}"

[roles]
payload_nodes = {json.dumps(pay[len(pay) // 2:len(pay) // 2 + 2])}

[roles.node_groups]
payload = {json.dumps(pay)}
engines = ["{engines}"]
""")
    write_campaign(folder / "liftoff.toml", p)
    facts["generate_s"] = round(time.perf_counter() - t0, 1)
    facts["files_mb"] = {q.name: round(q.stat().st_size / 1e6, 2) for q in sorted(folder.iterdir())
                         if q.is_file()}
    facts["files_total_mb"] = round(sum(facts["files_mb"].values()), 1)
    (folder / "facts.json").write_text(json.dumps(facts))
    return facts


def write_campaign(path: Path, p, recovery="acceleration"):
    eng = """role = "main"
start_delay = {{ dist = "normal", mean = 0.0, std = 5.0, unit = "ms" }}
buildup = {{ model = "parametric", ignition_delay = {{ dist = "uniform", lower = 40.0, upper = 70.0, unit = "ms" }}, rise_time = {{ dist = "truncnormal", mean = 0.35, std = 0.03, lower = 0.25, upper = 0.45, unit = "s" }}, steady_thrust = {{ dist = "normal", mean = 420000.0, std = 4000.0, unit = "lbf" }}, overshoot = {{ dist = "uniform", lower = 0.0, upper = 0.08 }} }}
misalignment = {{ model = "rayleigh", magnitude = {{ dist = "rayleigh", scale = 0.1, unit = "deg" }}, azimuth = {{ dist = "uniform", lower = 0.0, upper = 360.0, unit = "deg" }} }}
azimuth_deg = {az}
"""
    path.write_text(f"""# SYNTHETIC liftoff campaign on the Nastran-size vehicle (bench_nastran_scale.py)
units = "in-lbf-s"

[campaign]
name = "nastran-scale liftoff"
event = "liftoff"
seed = 20261216
cases = 4

[model]
vehicle = "vehicle.toml"
lateral_modes = {p['modes']}
longitudinal_modes = {p['modes']}
damping = 0.01

[time]
dt = "1 ms"
duration = "{p['duration']}"

[outputs]
recovery = "{recovery}"
monitor = ["all"]

[run]
batch_size = 1

[inputs]
gravity = true

[engines.main_1]
{eng.format(az=90.0)}
[engines.main_2]
{eng.format(az=270.0)}
[release]
method = "controlled"
hold_time = {{ dist = "triangular", lower = 0.2, mode = 0.3, upper = 0.4, unit = "s" }}
motion_delay = {{ dist = "normal", mean = 0.100, std = 0.005, unit = "s" }}
aux_arm_duration = {{ dist = "normal", mean = 0.102, std = 0.003, unit = "s" }}
riseoff_duration = {{ dist = "normal", mean = 0.164, std = 0.004, unit = "s" }}
arm_disconnect = {{ dist = "normal", mean = 0.600, std = 0.010, unit = "s" }}
arm_weight_duration = 1.0
aux_arm_force = {{ dist = "uniform", lower = 8000.0, upper = 12000.0, unit = "lbf" }}
riseoff_force = {{ dist = "uniform", lower = 2000.0, upper = 4000.0, unit = "lbf" }}
arm_weight = {{ dist = "constant", value = 5000.0, unit = "lbf" }}
residual_fraction = {{ dist = "uniform", lower = 0.02, upper = 0.06 }}
""")


# ---- memory probes -----------------------------------------------------------------------

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_scale import _descendants, _status_kb  # noqa: E402  (the same /proc probes)


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def reset_peak() -> None:
    """Start this process's VmHWM afresh (Linux: 5 > /proc/self/clear_refs)."""
    with open("/proc/self/clear_refs", "w") as fh:
        fh.write("5")


# ---- 2. the campaign through the CLI -------------------------------------------------------

def cli_run(config: Path, out: Path, cases: int) -> dict:
    """``mcloads run`` (1 worker, batches of 1, no report) polled for the RSS of the client
    and of its descendants; the progress JSON lines time the cases."""
    cmd = [str(MCLOADS), "run", str(config), "--out", str(out), "--cases", str(cases),
           "--batch-size", "1", "--workers", "1", "--no-report", "--progress", "json", "--force"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    events, stdout = [], []

    def read_err():
        for line in proc.stderr:
            try:
                events.append((time.perf_counter() - t0, json.loads(line)))
            except ValueError:
                events.append((time.perf_counter() - t0, {"text": line.rstrip()}))

    def read_out():
        stdout.extend(proc.stdout)

    threads = [threading.Thread(target=f, daemon=True) for f in (read_err, read_out)]
    for th in threads:
        th.start()
    client_hwm, kids = 0, {}  # pid -> {"hwm", "cmd", "rss": [(t, rss)]}
    try:
        while proc.poll() is None:
            client_hwm = max(client_hwm, _status_kb(proc.pid, "VmHWM"))
            now = time.perf_counter() - t0
            for pid in _descendants(proc.pid):
                k = kids.setdefault(pid, {"hwm": 0, "cmd": _cmdline(pid), "rss": []})
                k["hwm"] = max(k["hwm"], _status_kb(pid, "VmHWM"))
                k["rss"].append((round(now, 1), _status_kb(pid, "VmRSS")))
            time.sleep(0.2)
    finally:
        if proc.poll() is None:  # this script failed: end the run it started
            proc.terminate()
            proc.wait(timeout=30)
    for th in threads:
        th.join(timeout=10)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"mcloads run failed ({proc.returncode}): {''.join(stdout)[-2000:]} "
                           f"{[e for _, e in events][-5:]}")
    done = [(t, e) for t, e in events if e.get("phase") == "cases" and e.get("state") == "update"]
    steady = ((done[-1][1]["elapsed_s"] - done[0][1]["elapsed_s"]) / (len(done) - 1)
              if len(done) > 1 else float("nan"))
    summary = next((e for _, e in events if e.get("phase") == "summary"), {})
    first_line = min((t for t, _ in events), default=float("nan"))
    # the worker: the descendant with the largest peak (the nanny and the spawned
    # helpers are small); its RSS when the first case finished (context held, one case run)
    worker_pid = max(kids, key=lambda p: kids[p]["hwm"]) if kids else None
    w = kids.get(worker_pid, {"hwm": 0, "rss": [], "cmd": ""})
    t_first = done[0][0] if done else float("inf")
    t_start = next((t for t, e in events if e.get("phase") == "cases" and e.get("state") == "start"),
                   float("inf"))
    before = [r for t, r in w["rss"] if t <= t_start]
    batches = next((line.strip() for line in stdout if "time in batches" in line), "")
    return {"wall_s": round(wall, 2), "steady_s_per_case": round(steady, 3),
            "first_case_s": round(done[0][1]["elapsed_s"], 3) if done else None,
            "cases_done": done[-1][1]["done"] if done else 0,
            "startup_to_first_progress_s": round(first_line, 2),
            "phases_s": summary.get("timings", {}), "total_s": summary.get("total_s"),
            "time_in_batches": batches.replace("mcloads: time in batches: ", ""),
            "client_peak_rss_gb": round(client_hwm / 2 ** 20, 3),
            "worker_peak_rss_gb": round(w["hwm"] / 2 ** 20, 3),
            "worker_rss_at_cases_start_gb": round(before[-1] / 2 ** 20, 3) if before else None,
            "worker_rss_after_case_1_gb": round(max((r for t, r in w["rss"] if t <= t_first),
                                                    default=0) / 2 ** 20, 3),
            "other_descendants_peak_gb": {str(p): round(k["hwm"] / 2 ** 20, 3)
                                          for p, k in kids.items() if p != worker_pid},
            "worker_cmd": w["cmd"][:120], "command": " ".join(cmd)}


# ---- 3. in process: the project's case against the pyyeti route ---------------------------

def _pyyeti_loop(ctx):
    """``bench_campaign.PyyetiLoop`` on ``ctx`` with every item's own LTM row."""
    sys.path.insert(0, str(HERE))
    from bench_campaign import AxisLoop, PyyetiLoop

    class FullAxisLoop(AxisLoop):
        """AxisLoop recovering every load item (the distinct-row LTMs expanded back)."""

        def __init__(self, ctx, axm):
            super().__init__(ctx, axm)
            from dataclasses import replace

            from mcloads.models.recovery import DisplacementLTM

            idx = axm.load_index
            rec = {}
            for name, r in axm.recovery.items():
                ltm = r.loads.ltm_md if idx is None else np.ascontiguousarray(r.loads.ltm_md[idx])
                l0 = None if r.loads.l0 is None or idx is None else r.loads.l0[idx]
                rec[name] = replace(r, loads=DisplacementLTM(ltm, l0 if idx is not None else r.loads.l0))
            self.axm = replace(axm, recovery=rec)

    loop = PyyetiLoop(ctx)
    loop.ax, loop.lat = FullAxisLoop(ctx, ctx.axial), FullAxisLoop(ctx, ctx.lateral)
    return loop


def _agreement(ext, mine, items) -> dict:
    """Max / 99th-percentile / median of max(|d max|, |d min|) / max(|max|, |min|) of the
    pyyeti route's extrema against the project's, all items and the interface items."""
    itf = set(items.loc[items["interface"].fillna("").astype(str) != "", "item"]) \
        if "interface" in items else set()
    rel, names = [], []
    for item, mx, mn in zip(ext["item"], ext["max"], ext["min"]):
        m = mine.get(item)
        if m is None:
            continue
        scale = max(abs(mx), abs(mn))
        rel.append(max(abs(m[0] - mx), abs(m[1] - mn)) / scale if scale > 0 else 0.0)
        names.append(item)
    rel = np.asarray(rel)
    is_itf = np.array([n in itf for n in names], dtype=bool)
    out = {"items_compared": int(rel.size), "items_project": int(len(ext)),
           "items_pyyeti": len(mine)}
    for tag, sel in (("all", slice(None)), ("interface", is_itf)):
        r = rel[sel]
        if r.size:
            j = int(np.argmax(r))
            out[tag] = {"max": float(f"{r[j]:.3g}"), "p99": float(f"{np.quantile(r, 0.99):.3g}"),
                        "median": float(f"{np.median(r):.3g}"),
                        "worst": np.asarray(names)[sel][j]}
    return out


def inprocess(config: Path, n_cases: int) -> None:
    """The child process: build the context, then per case the project's batch of one and
    the pyyeti route, alternately; one JSON line."""
    from mcloads.campaign.config import load_config
    from mcloads.campaign.events import liftoff as pipeline
    from mcloads.models.blas import blas_thread_counts, blas_threads

    gb = lambda kb: round(kb / 2 ** 20, 3)  # noqa: E731
    cfg = load_config(config, overrides={"cases": n_cases})
    rss_cfg = _status_kb("self", "VmRSS")
    t0 = time.perf_counter()
    ctx = pipeline.build_context(cfg)
    build_s = time.perf_counter() - t0
    rss_ctx = _status_kb("self", "VmRSS")
    loop = _pyyeti_loop(ctx)
    rss_loop = _status_kb("self", "VmRSS")
    rows = []
    with blas_threads(1):
        for cid in range(n_cases):
            for route in ("project", "pyyeti"):
                before = _status_kb("self", "VmRSS")
                reset_peak()
                t = time.perf_counter()
                if route == "project":
                    out = ctx.run_batch([cid])
                    res, seconds = out, dict(out.seconds)
                    if len(out.failures):
                        raise RuntimeError(f"case {cid} failed: {out.failures['error'].iloc[0]}")
                else:
                    res, seconds = loop.case(cid), {}
                dt = time.perf_counter() - t
                rows.append({"case": cid, "route": route, "s": dt, "seconds": seconds,
                             "peak_gb": gb(_status_kb("self", "VmHWM") - before),
                             "rss_before_gb": gb(before), "result": res})
    proj = [r for r in rows if r["route"] == "project"]
    pyy = [r for r in rows if r["route"] == "pyyeti"]
    steady = slice(1, None) if n_cases > 1 else slice(None)
    p_s = float(np.median([r["s"] for r in proj[steady]]))
    y_s = float(np.median([r["s"] for r in pyy[steady]]))
    last = n_cases - 1
    agree = _agreement(proj[last]["result"].extrema, pyy[last]["result"], ctx.items)
    phases = {k: round(float(np.median([r["seconds"].get(k, 0.0) for r in proj[steady]])), 3)
              for k in proj[-1]["seconds"]}
    emit(measurement="inprocess", cases=n_cases, steady_cases=list(range(n_cases))[steady],
         blas_threads=sorted(set(blas_thread_counts().values())),
         build_context_s=round(build_s, 2), rss_after_config_gb=gb(rss_cfg),
         rss_after_context_gb=gb(rss_ctx), rss_after_pyyeti_setup_gb=gb(rss_loop),
         project_s_per_case=round(p_s, 3), pyyeti_s_per_case=round(y_s, 3),
         speedup_vs_pyyeti=round(y_s / p_s, 3), project_phases_s=phases,
         project_s=[round(r["s"], 3) for r in proj], pyyeti_s=[round(r["s"], 3) for r in pyy],
         project_case_peak_gb=[r["peak_gb"] for r in proj],
         pyyeti_case_peak_gb=[r["peak_gb"] for r in pyy],
         peak_rss_gb=gb(max(_status_kb("self", "VmHWM"), 0)),
         items=len(ctx.items), steps=int(cfg.time.n_steps),
         liftoff_steps=sorted(set(loop.liftoff_steps)),
         agreement_case=last, agreement=agree)


# ---- main ----------------------------------------------------------------------------------

def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=3, help="CLI campaign cases (default 3)")
    ap.add_argument("--inprocess-cases", type=int, default=3,
                    help="in-process cases, the first a warm-up (default 3; 0: skip)")
    ap.add_argument("--dir", type=Path, help="folder for the vehicle and the run (kept)")
    ap.add_argument("--reuse", action="store_true", help="reuse the vehicle in --dir")
    ap.add_argument("--recovery", choices=("acceleration", "displacement"), default="acceleration")
    ap.add_argument("--skip-cli", action="store_true")
    ap.add_argument("--quick", action="store_true", help="a small vehicle (plumbing check)")
    ap.add_argument("--child", type=Path, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child is not None:
        inprocess(args.child, args.inprocess_cases)
        return 0
    p = QUICK if args.quick else FULL
    tmp = None
    if args.dir is None:
        tmp = tempfile.TemporaryDirectory(prefix="nastran-scale-")
        args.dir = Path(tmp.name)
    folder = args.dir / "vehicle"
    try:
        if args.reuse and (folder / "facts.json").is_file():
            facts = json.loads((folder / "facts.json").read_text()) | {"reused": True}
        else:
            facts = write_vehicle(folder, p)
        config = folder / f"liftoff-{args.recovery}.toml"
        write_campaign(config, p, args.recovery)
        emit(measurement="vehicle", folder=str(folder), path="vehicle file ([modal], binary OP4)",
             recovery=args.recovery, steps=int(round(float(p["duration"].split()[0]) / 1e-3)) + 1,
             **facts)
        cli = None
        if not args.skip_cli:
            cli = cli_run(config, args.dir / f"run-{args.recovery}", args.cases)
            emit(measurement="cli_run", cases=args.cases, workers=1, batch_size=1, **cli)
        line = {}
        if args.inprocess_cases > 0:
            child = subprocess.run([sys.executable, __file__, "--child", str(config),
                                    "--inprocess-cases", str(args.inprocess_cases)],
                                   capture_output=True, text=True)
            if child.returncode != 0:
                raise RuntimeError(f"in-process child failed: {child.stderr[-3000:]}")
            sys.stdout.write(child.stdout)
            line = json.loads(child.stdout.strip().splitlines()[-1])
        ratios = {}
        if line:
            ratios["speedup_vs_pyyeti"] = line["speedup_vs_pyyeti"]
        if cli is not None:
            ratios["worker_peak_rss_gb"] = cli["worker_peak_rss_gb"]
            if line:
                ratios["speedup_vs_pyyeti_cli_steady"] = round(line["pyyeti_s_per_case"]
                                                               / cli["steady_s_per_case"], 3)
        met = {"speedup_vs_pyyeti": ratios.get("speedup_vs_pyyeti", 0) >= 2.0,
               "worker_peak_rss_gb": 0 < ratios.get("worker_peak_rss_gb", 1e9) < 2.0}
        emit(measurement="ratios", recovery=args.recovery, targets=TARGETS, met=met, **ratios)
    finally:
        if tmp is not None:
            tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
