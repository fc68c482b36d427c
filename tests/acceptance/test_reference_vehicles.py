"""Reference vehicles built from files only, run through the CLI (issue 13, build item 5).

* ``tests/data/vehicle-3mass/``: a 3-mass vertical chain m1-k1-m2-k2-m3 on a
  compression-only launcher spring kc (m-N-s), a free launch with a thrust that lifts it
  off, dips below its weight (it falls back onto the launcher once) and lifts it off again;
  no dispersion, no damping, every mode. Its liftoff, recontact and re-liftoff times and
  its peak launcher and k1 forces are compared with an independent integration of the
  physical 3-DOF equations (scipy ``solve_ivp``, DOP853, with contact events), built from
  the same CSV files read here with the ``csv`` module.
* ``campaign/examples/vehicle-beam/``: the shipped example vehicle (20-node beam) and its
  liftoff campaign: validate, run, stats and report through the console script.
"""

from __future__ import annotations

import csv
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parents[2]
THREE_MASS = ROOT / "tests" / "data" / "vehicle-3mass"
BEAM = ROOT / "campaign" / "examples" / "vehicle-beam"
EXE = Path(sys.executable).with_name("mcloads")
G_STD = 9.80665  # standard gravity [m/s^2] (m-N-s)
DT = 1e-3        # [time] dt of tests/data/vehicle-3mass/liftoff.toml [s]
DURATION = 1.0   # [time] duration [s]


def _mcloads(*args, cwd=None) -> subprocess.CompletedProcess:
    if not EXE.exists():
        pytest.skip("mcloads console script not next to this interpreter")
    return subprocess.run([str(EXE), *map(str, args)], capture_output=True, text=True,
                          timeout=600, cwd=cwd)


def _ok(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 0, (proc.stdout[-2000:], proc.stderr[-3000:])
    assert "Traceback" not in proc.stderr
    return proc.stdout


def _rows(path: Path) -> list[dict]:
    lines = [ln for ln in path.read_text().splitlines() if ln and not ln.startswith("#")]
    return list(csv.DictReader(lines))


# ------------------------------------------------------------------------------------
# Independent reference: the 3-mass chain in physical coordinates
# ------------------------------------------------------------------------------------
def _three_mass_model(folder: Path):
    """Masses [kg], the free chain's K [N/m] (x positive up, node order 1, 2, 3), the
    launcher contact stiffness kc [N/m] and the thrust knots (t [s], T [N]), read from the
    vehicle's own CSV files."""
    nodes = [r for r in _rows(folder / "nodes.csv") if r["mass"]]
    order = [r["node"] for r in nodes]
    m = np.array([float(r["mass"]) for r in nodes])
    k = np.zeros((3, 3))
    kc = None
    for r in _rows(folder / "axial_elements.csv"):
        if "G" in (r["n1"], r["n2"]):
            kc = float(r["k"])
            continue
        i, j = order.index(r["n1"]), order.index(r["n2"])
        s = float(r["k"])
        k[[i, j], [i, j]] += s
        k[i, j] -= s
        k[j, i] -= s
    curve = np.array([[float(v) for v in r.values()] for r in _rows(folder / "curves" / "dip.csv")])
    return m, k, kc, curve[:, 0], curve[:, 1]


def _reference(folder: Path):
    """Integrate ``M x'' = -K x - m g + T(t) e3 + kc max(-x3, 0) e3`` from the static pad
    deflection (thrust 0 at t = 0), switching the right-hand side at every ``x3 = 0``
    crossing (terminal events) and at every thrust knot (kinks of the piecewise-linear
    thrust). Returns the event list ``[(kind, t)]`` and x (3, n_steps) on the grid."""
    m, k, kc, t_knots, thrust = _three_mass_model(folder)
    grid = np.round(np.arange(0.0, DURATION + DT / 2, DT), 12)

    def rhs(t, y, contact):
        x, v = y[:3], y[3:]
        f = -k @ x - m * G_STD
        f[2] += np.interp(t, t_knots, thrust)
        if contact:
            f[2] -= kc * x[2]
        return np.concatenate([v, f / m])

    def gap(t, y, contact):
        return y[2]
    gap.terminal = True

    k_pad = k.copy()
    k_pad[2, 2] += kc
    y = np.concatenate([np.linalg.solve(k_pad, -m * G_STD), np.zeros(3)])
    t, contact, events = 0.0, True, []
    x = np.full((3, grid.size), np.nan)
    stops = sorted({*t_knots[(t_knots > 0) & (t_knots < DURATION)], DURATION})
    while t < DURATION - 1e-14:
        t_end = min(s for s in stops if s > t + 1e-14)
        gap.direction = 1.0 if contact else -1.0
        sol = solve_ivp(rhs, (t, t_end), y, args=(contact,), method="DOP853", rtol=1e-12,
                        atol=1e-15, events=gap, dense_output=True)
        stop = sol.t[-1]
        inside = (grid >= t) & (grid <= stop)
        x[:, inside] = sol.sol(grid[inside])[:3]
        y = sol.y[:, -1]
        if sol.status == 1:
            events.append(("liftoff" if contact else "recontact", float(stop)))
            contact = not contact
        t = stop
    return events, x, m, k, kc


# ------------------------------------------------------------------------------------
# 3-mass vehicle through the CLI
# ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def three_mass_run(tmp_path_factory):
    """The 3-mass campaign copied to a tmp folder and run through the CLI: validate, run
    (2 cases, no workers), stats, rerun of case 0 (histories). The report is its own test
    (below)."""
    work = tmp_path_factory.mktemp("vehicle-3mass") / "vehicle-3mass"
    shutil.copytree(THREE_MASS, work)
    out = work.parent / "run"
    assert "OK" in _ok(_mcloads("validate", work / "liftoff.toml"))
    _ok(_mcloads("run", work / "liftoff.toml", "--workers", "0", "--cases", "2", "--out", out,
                 "--no-report"))
    _ok(_mcloads("stats", out))
    _ok(_mcloads("rerun", out, "0"))
    return out


def test_three_mass_report(three_mass_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(three_mass_run, out)
    _ok(_mcloads("report", out, "--html"))
    html = (out / "report.html").read_text()
    assert "Mid-body Sta 2" in html


def test_three_mass_reference_has_one_recontact():
    """The reference itself: liftoff, one recontact, re-liftoff, then free to the end."""
    events, x, *_ = _reference(THREE_MASS)
    assert [kind for kind, _ in events] == ["liftoff", "recontact", "liftoff"]
    assert np.isfinite(x).all()
    # the dip: the vehicle is free while the thrust is below its weight (0.32-0.5 s)
    assert 0.32 < events[1][1] < 0.55


def test_three_mass_events_match_solve_ivp(three_mass_run):
    from mcloads.campaign.store import CampaignStore

    events, *_ = _reference(THREE_MASS)
    ev = CampaignStore(three_mass_run).read_events()
    (lift_ref, recontact_ref, relift_ref) = (t for _, t in events)
    for case in (0, 1):
        rows = ev[ev["case_id"] == case].set_index("event")["time"]
        # liftoff: located on an exact sub-step by the product; one step is the brief's bound
        assert abs(rows["liftoff"] - lift_ref) < DT
        assert abs(rows["liftoff"] - lift_ref) < 1e-6 * DT
        assert rows["recontacts"] == 1.0
    # recontact and re-liftoff times from the histories of case 0: the launcher spring
    # force P_3-G_at3 is nonzero exactly on the pad segments (the free set has no spring)
    h = pd.read_parquet(three_mass_run / "histories" / "case-000000.parquet")
    t, on_pad = h["t"].to_numpy(), h["P_3-G_at3"].to_numpy() != 0.0
    k_lift = np.flatnonzero(~on_pad)[0]
    k_back = k_lift + np.flatnonzero(on_pad[k_lift:])[0]
    k_relift = k_back + np.flatnonzero(~on_pad[k_back:])[0]
    assert on_pad[k_relift:].sum() == 0  # no second recontact
    for k_step, t_ref in ((k_lift, lift_ref), (k_back, recontact_ref), (k_relift, relift_ref)):
        # the event lies in (t_{k-1}, t_k] of the first step of the new segment
        assert t[k_step] - DT < t_ref <= t[k_step] + 1e-12
    # the launcher force history is the contact force (compression: -P), not the thrust of
    # the engine that acts at the same node (free release: no mechanism force)
    p = h["P_3-G_at3"].to_numpy()
    np.testing.assert_allclose(h["launcher_force"], -p, rtol=0, atol=1e-9 * np.abs(p).max())


def test_three_mass_peak_forces_match_solve_ivp(three_mass_run):
    from mcloads.campaign.store import CampaignStore

    _, x, m, k, kc = _reference(THREE_MASS)
    ext = CampaignStore(three_mass_run).read_extrema()
    ext = ext[ext["case_id"] == 0].set_index("item")
    # peak launcher force (compression, at the impact of the recontact) on the grid
    launcher_ref = kc * np.maximum(-x[2], 0.0)
    np.testing.assert_allclose(-ext.loc["P_3-G_at3", "min"], launcher_ref.max(), rtol=1e-6)
    # k1 force, tension positive: k1 (x1 - x2) (x positive forward)
    k1 = -k[0, 1]
    p12 = k1 * (x[0] - x[1])
    np.testing.assert_allclose(ext.loc["P_1-2_at1", "max"], p12.max(), rtol=1e-6)
    np.testing.assert_allclose(ext.loc["P_1-2_at1", "min"], p12.min(), rtol=1e-6)
    # and the whole k1 history of the rerun (every grid step), relative to its peak
    h = pd.read_parquet(three_mass_run / "histories" / "case-000000.parquet")
    err = np.abs(h["P_1-2_at1"].to_numpy() - p12).max() / np.abs(p12).max()
    assert err < 1e-6
    # static start: the launcher carries the weight at t = 0
    np.testing.assert_allclose(launcher_ref[0], m.sum() * G_STD, rtol=1e-12)


# ------------------------------------------------------------------------------------
# The shipped 20-node beam
# ------------------------------------------------------------------------------------
def test_beam_vehicle_modes_are_sensible():
    """The example's modes (all modes of its stick tables) in the ranges it documents, and
    its mass is the nodes.csv weight over g (in-lbf-s)."""
    from mcloads.models.units import IN_LBF_S
    from mcloads.models.vehicle import read_vehicle

    v = read_vehicle(BEAM / "vehicle.toml")
    f = {(a, c): v.model(a, c).frequencies_hz for a in ("lateral", "longitudinal")
         for c in ("pad", "free")}
    assert 0.5 < f["lateral", "pad"][0] < 3.0          # launcher rocking
    assert np.all(f["lateral", "free"][:2] == 0.0)      # two rigid lateral modes
    bending = [fi for fi in f["lateral", "free"][2:] if fi > 1.0][0]  # above the slosh mode
    assert 3.0 < bending < 8.0
    assert 10.0 < f["longitudinal", "free"][1] < 30.0  # first free axial mode
    weight = sum(float(r["weight"]) for r in _rows(BEAM / "nodes.csv") if r["weight"])
    total = np.trace(np.asarray(v.model("longitudinal", "free").mass))
    np.testing.assert_allclose(total, weight / IN_LBF_S.gravity, rtol=1e-12)


def test_beam_campaign_through_the_cli(tmp_path):
    """`mcloads example write vehicle-beam DIR` gives a folder that checks, validates and
    runs (statistics and report of a beam campaign: tests/test_docs_vehicle.py)."""
    work = tmp_path / "vehicle-beam"
    assert "files into" in _ok(_mcloads("example", "write", "vehicle-beam", work))
    assert sorted(p.name for p in work.iterdir()) == sorted(p.name for p in BEAM.iterdir())
    assert "OK" in _ok(_mcloads("model", "check", work))
    out = tmp_path / "run"
    assert "OK" in _ok(_mcloads("validate", work / "liftoff.toml"))
    text = _ok(_mcloads("run", work / "liftoff.toml", "--workers", "0", "--cases", "8", "--out",
                        out, "--no-report"))
    assert "8 of 8 cases done, 0 failed" in text

    from mcloads.campaign.store import CampaignStore

    ev = CampaignStore(out).read_events().pivot(index="case_id", columns="event", values="time")
    # controlled release: liftoff at motion start, 0.1 s after the release
    assert np.isfinite(ev["liftoff"]).all() and len(ev) == 8
    np.testing.assert_allclose(ev["liftoff"], ev["motion_start"], rtol=0, atol=1e-12)
    assert ((ev["liftoff"] > 0.6) & (ev["liftoff"] < 1.0)).all()
