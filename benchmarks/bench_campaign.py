"""End-to-end campaign throughput: the default liftoff campaign, a pyyeti-style loop on the
same workload, and a computed floor, all in one process (issue 16 item 3).

One BLAS thread everywhere: the script sets ``OPENBLAS_NUM_THREADS=1``, ``OMP_NUM_THREADS=1``
and ``MKL_NUM_THREADS=1`` before numpy is imported (the local workers inherit them and pin
one thread themselves). Measurements, one JSON line each; every line carries ``cpus`` and
the current ``load_avg_1min`` (a load above 0 means other work shared the cores):

``environment``        BLAS threads found, case counts.
``campaign_rate``      cases/s of ``run_campaign`` synchronously in this process
                       (``workers="sync"``), with 1 and with 2 local workers (sampling,
                       forcing, liftoff switching, recovery, storage);
                       ``steady_cases_per_s`` counts the cases written after every worker's
                       first batch (the first ``max(1, workers)`` writes) over the time since
                       the last of those (no cluster start-up, model shipping or first-call
                       compilation); ``done`` / ``failed`` cases.
``campaign_speedup``   2 workers over 1 (target >= 1.8).
``pyyeti_loop``        the pyyeti-style serial loop on the project's per-case workload
                       (below): cases/s, ms per case (median and mean), liftoff steps.
``loop_validation``    case 0 of the loop against the project's own extrema for case 0
                       (``ctx.run_batch([0])``): max relative difference of the max and min of
                       the interface items (the items the items table labels "Sta 412" or
                       "Sta 173": P, V, M at nodes 21 and 12, their parts and derived items)
                       and, for information, of every item, relative to the item's peak
                       ``max(|max|, |min|)``; the same with the plain projection transfer
                       (``plain_projection``); and ``lateral_on_grid``: the loop's lateral
                       solve against the project's ``solve_liftoff(switch="time")`` with the
                       switch on the loop's grid step, which isolates the step-resolution
                       switch as the cause of the remaining difference.
``floor``              computed per-case floor, measured here: (a) the FLOPs of the recovery
                       products of one case (2 rows cols steps per LTM product and segment:
                       the distinct load rows the project recovers, accelerations and the
                       interface items' parts, axial and both lateral planes) at the dgemm
                       rate of a 2048^3 product; (b) one read of
                       every recovered value (items-table rows x steps, float64) at the read
                       bandwidth of ``np.max`` over a 200 MB array; (c) the minimal mode-steps
                       of one case (pad set up to liftoff + free set after it, axial and each
                       lateral plane) at the ns per mode-step of
                       ``mcloads.models.transient.solve_uncoupled`` on a (16, n_modes,
                       n_steps) batch with reused ``out=`` buffers. Each part and the sum, ms.
``round_ratios``       ``speedup_2_vs_loop`` (target >= 5), ``speedup_sync_vs_loop``
                       (>= 3), ``speedup_2_vs_1`` (>= 1.8), ``sync_over_floor`` = sync ms per
                       case / floor ms (<= 2); all from steady rates, within one round.
``ratios``             the medians of the rounds' ratios (``per_round``: each round's) and
                       the median ms per case of each measurement.
``outside_kernels``    share of the wall time (round 0's synchronous and 1-worker runs)
                       outside solve and recovery: sampling, forcing synthesis, transfer and
                       storage (target < 10 %).
``worker_rss``         peak RSS of the single worker process after the first batch and at
                       the end of round 0's 1-worker run (flat = no growth with cases).

``--rounds R`` (default 3): every measurement above (the three campaign runs, the loop, the
floor) once per round, in an order reversed every other round; each line carries its
``round``. This VM's memory bandwidth varies 2x over seconds (a 64 MB copy: 4.3 to 8.6
ms), so measurements minutes apart disagree by 30 % or more; ratios taken within a round,
then their median, are what one run can say.

The pyyeti-style loop, per case, on ``build_context(cfg)`` of the default liftoff campaign:

* forcing ``make_batch(ctx.spec, [cid])``; physical forces at the forced DOFs plus gravity
  by ``ctx._physical_forces``; the static initial state of the pad model under the t = 0
  loads by ``ctx._static_state`` (the project's), ``q0 = phi_pad' M x0``, at rest; modal
  forces ``phi[forced DOFs]' f + phi' gravity``;
* axial: ``pyyeti.ode.SolveUnc`` (unit modal mass, ``2 zeta omega``, ``omega^2``) on the pad
  set over the whole record; liftoff step ``k`` = the first step at or after the holddown
  end (``forcing.clamp_until``) where the launcher contact deflection is >= 0 (spring in
  tension; the deflection by mode acceleration as the project's: contact row of the pad
  modes times q plus the contact's residual-flexibility row times f); the pad state at
  step ``k`` transferred to the free-free set and ``SolveUnc`` on the free set from ``k``
  to the end;
* held-down release: if the spring is in tension at the holddown end, the clamp force there
  ``F_r = -k_c x_c(clamp_until)`` (x_c interpolated linearly in the step) is kept as an
  applied force ``F_r * forcing.holddown_shape`` at the launcher DOF from step ``k`` on (the
  project's ``hold_force``), and the unsymmetric-release moments are rescaled from the
  preload to ``-F_r`` (as the project's ``_release_moments``);
* lateral, pitch and yaw planes one after the other: the same from the lateral pad
  model's static state, the pad set solved over steps ``0..k``, the switch at the axial
  liftoff step ``k``;
* transfer: ``q_free = phi_free' M (phi_pad q_pad + R_pad f - R_free f')`` (velocity with
  ``df/dt`` of step k; ``R`` each set's residual flexibility ``flex - phi_e omega_e^-2
  phi_e'``, ``f'`` with the kept holddown force), as the project's transfer: the plain
  projection ``phi_free' M phi_pad q_pad`` steps the free set's response (see
  ``plain_projection`` in ``loop_validation``);
* recovery by mode acceleration with the project's own matrices
  (``axm.recovery[set].loads``, a DisplacementLTM over ``z = [f at the forced DOFs ;
  a + 2 zeta omega v ; d of the rigid columns]``), per segment ``ltm @ z + l0``; the
  acceleration items ``accel.ltm_md @ a``; the interface items' parts
  ``parts.ltm_f @ f + l0`` and ``parts.ltm_q @ (a + 2 zeta omega v)``; segments joined with
  ``np.hstack``; the derived interface items (resultants, equivalent axial loads, 36
  directions of moment and shear and their negated half turn, load factors) from those
  histories; ``pyyeti.cla.maxmin`` on every history matrix (1502 items, as the project's).

Simplified against the project (the work per case is the same: same models, steps, items,
recovery method, initial state, switching and transfer): switches at step resolution (the
project locates the crossing inside the step on an exact sub-step and integrates the new set
over the rest of that step: this alone moves the loads by up to a few percent, see
``lateral_on_grid``); no contact gap offset and no recontact or re-liftoff check (the free
set runs to the end of the record; the default cases have no recontact); the clamp force
from x_c interpolated in the step, not from the exact sub-step; the axial pad set solved
over the whole record (the project solves a prefix, doubled from 256 steps until the
switch lies inside it).

    python benchmarks/bench_campaign.py             # 384 cases per campaign run, 24 loop cases
    python benchmarks/bench_campaign.py --cases 1000
    python benchmarks/bench_campaign.py --quick     # 32 cases, 6 loop cases, smaller floor probes, 1 round
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # before numpy is imported: one BLAS thread here and in workers

import argparse  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

TARGETS = {"speedup_2_vs_loop": 5.0, "speedup_sync_vs_loop": 3.0, "speedup_2_vs_1": 1.8,
           "sync_over_floor": 2.0}


def emit(**kw):
    kw.setdefault("cpus", os.cpu_count())
    kw["load_avg_1min"] = round(os.getloadavg()[0], 2)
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
    # steady: from the time every worker has written its first batch (each worker's
    # first batch compiles the kernels; with 2 workers the second one's may end ~0.4 s
    # after the first's, and counting from the first write put that inside the window)
    skip = max(1, workers)
    first_t = stamps[skip - 1][0] if len(stamps) > skip else float("nan")
    first_n = sum(n for _, n in stamps[:skip])
    steady = ((s.done - first_n) / (stamps[-1][0] - first_t)
              if len(stamps) > skip and stamps[-1][0] > first_t else float("nan"))
    # dispatch: from Dispatcher.run (cluster start-up, shipping the models, every batch,
    # transfer and the client's writes) to the last write
    return {"summary": s, "wall": wall, "steady": steady, "rss": rss, "stamps": stamps,
            "dispatch_wall": stamps[-1][0] - started[0]}


# ---- the pyyeti-style loop ---------------------------------------------------------------

class AxisLoop:
    """What the loop sets up once per axis: SolveUnc objects, transfer matrices."""

    def __init__(self, ctx, axm):
        from pyyeti import ode

        dt = self.dt = ctx.spec.dt
        self.axm = axm
        # every load item's own LTM row (the project recovers each distinct row once,
        # axm.load_index; a pyyeti user's loop multiplies the whole LTM)
        idx = getattr(axm, "load_index", None)  # None before the distinct rows (cfef028)
        self.loads = {}
        for name, r in axm.recovery.items():
            ltm, l0 = r.loads.ltm_md, r.loads.l0
            if idx is not None:
                ltm, l0 = np.ascontiguousarray(ltm[idx]), None if l0 is None else l0[idx]
            self.loads[name] = (ltm, l0)
        self.pad, self.free = axm.sets["pad"], axm.sets["free"]
        self.mass = mass = np.asarray(axm.mass)
        self.solvers = {}
        for name, s in (("pad", self.pad), ("free", self.free)):
            om = np.asarray(s.omega_solve)
            self.solvers[name] = ode.SolveUnc(np.ones(s.n_modes), 2.0 * s.zeta * om, om ** 2,
                                              h=dt)
        self.project = self.free.phi.T @ mass  # phi_f' M
        self.transfer = self.project @ self.pad.phi  # q_free = phi_f' M phi_p q_pad
        self.residual = {name: self._residual(s) for name, s in (("pad", self.pad),
                                                                  ("free", self.free))}
        self.mode = "residual"  # or "plain": q_free = phi_f' M phi_p q_pad only

    @staticmethod
    def _residual(s):
        """Residual flexibility ``flex - phi_e omega_e^-2 phi_e'`` of a set (None without
        ``flex``), from its public attributes."""
        if s.flex is None:
            return None
        e = ~np.asarray(s.rigid)
        phi_e = np.asarray(s.phi)[:, e]
        return np.asarray(s.flex) - (phi_e / np.asarray(s.omega)[e] ** 2) @ phi_e.T

    @staticmethod
    def modal_force(s, dofs, values, constant):
        """``phi' f`` of the sparse physical force (forced DOFs + a constant)."""
        p = s.phi[dofs].T @ values
        if constant is not None:
            p += (s.phi.T @ constant)[:, None]
        return p

    def dense(self, dofs, col, constant):
        f = np.zeros(self.mass.shape[0])
        f[dofs] = col
        if constant is not None:
            f += constant
        return f

    def transfer_state(self, q, qd, dofs, before, after, k, constant):
        """Pad state at step k onto the free set. ``"residual"``: the project's transfer of
        the mode-acceleration state, ``q' = phi_f' M (phi_p q + R_p f - R_f f')`` (``f'``
        with the kept holddown force), the velocity with ``df/dt`` of step k; ``"plain"``:
        ``q' = phi_f' M phi_p q``."""
        qf, vf = self.transfer @ q, self.transfer @ qd
        r_p, r_f = self.residual["pad"], self.residual["free"]
        if self.mode == "plain" or (r_p is None and r_f is None):
            return qf, vf
        f_old = self.dense(dofs, before[:, k], constant)
        f_new = self.dense(dofs, after[:, k], constant)
        fd = self.dense(dofs, (before[:, k] - before[:, k - 1]) / self.dt, None)
        x, xd = np.zeros_like(f_old), np.zeros_like(f_old)
        if r_p is not None:
            x, xd = x + r_p @ f_old, xd + r_p @ fd
        if r_f is not None:
            x, xd = x - r_f @ f_new, xd - r_f @ fd
        return qf + self.project @ x, vf + self.project @ xd

    def solve(self, force, x0, k_switch=None, switch_rule=None):
        """Pad set from the static state, switch, free set to the end.

        ``switch_rule(d_pad, values) -> (k, values, info)`` picks the switch step from a
        pad solution over the whole record and may change the force values from there on
        (axial); else the switch step ``k_switch`` is imposed and the pad set is solved
        over steps 0..k only (lateral). Returns ``(segments, values, k, info)``, a segment
        ``(set name, start, stop, d, v, a)``."""
        dofs, values, constant = np.asarray(force.dofs), force.values[0], force.constant
        n_steps = values.shape[1]
        q0 = self.pad.phi.T @ (self.mass @ x0)
        stop = n_steps if switch_rule is not None or k_switch is None else \
            min(int(k_switch) + 1, n_steps)
        p_pad = self.modal_force(self.pad, dofs, values[:, :stop], constant)
        sp = self.solvers["pad"].tsolve(p_pad, d0=q0, v0=np.zeros_like(q0))
        info, before = {}, values
        if switch_rule is not None:
            k_switch, values, info = switch_rule(sp.d, values)
        k = n_steps if k_switch is None else int(k_switch)
        segs = [("pad", 0, k, sp.d[:, :k], sp.v[:, :k], sp.a[:, :k])]
        if k < n_steps:
            qf0, vf0 = self.transfer_state(sp.d[:, k], sp.v[:, k], dofs, before, values, k,
                                           constant)
            p_free = self.modal_force(self.free, dofs, values[:, k:], constant)
            sf = self.solvers["free"].tsolve(p_free, d0=qf0, v0=vf0)
            segs.append(("free", k, n_steps, sf.d, sf.v, sf.a))
        return segs, values, k, info

    def recover(self, segs, values):
        """Mode-acceleration recovery per segment with the project's LTMs, joined."""
        axm = self.axm
        loads, accels, ps, dyn = [], [], [], []
        for name, a0, a1, d, v, a in segs:
            r = axm.recovery[name]
            f = values[:, a0:a1]
            qdd = a + r.two_zeta_omega * v
            z = [f, qdd]
            if r.rigid_cols is not None:
                z.append(d[r.rigid_cols])
            ltm, l0 = self.loads[name]
            x = ltm @ np.concatenate(z)
            if l0 is not None:
                x += l0[:, None]
            loads.append(x)
            if r.accel is not None:
                accels.append(r.accel.ltm_md @ a)
            if r.parts is not None:
                p = r.parts.ltm_f @ f
                if r.parts.l0 is not None:
                    p += r.parts.l0[:, None]
                ps.append(p)
                dyn.append(r.parts.ltm_q @ qdd)
        out = {"loads": np.hstack(loads)}
        if accels:
            out["accels"] = np.hstack(accels)
        if ps:
            out["ps"], out["dyn"] = np.hstack(ps), np.hstack(dyn)
        return out


class PyyetiLoop:
    """The pyyeti-style per-case loop (module notes); ``case(cid)`` -> {item: (max, min)}."""

    def __init__(self, ctx):
        from mcloads.campaign.events import liftoff as pipeline
        from mcloads.campaign.interfaces import DIRECTIONS_DEG, direction_cosines, half_turn

        self.ctx, self.pl = ctx, pipeline
        self.ax, self.lat = AxisLoop(ctx, ctx.axial), AxisLoop(ctx, ctx.lateral)
        c = self.contact = ctx.axial.contact
        self.row_pad = np.asarray(self.ax.pad.phi)[c.dof]
        self.r_pad = None if c.residual is None else np.asarray(c.residual[0], float)
        self.contact_col = self._contact_column(ctx)
        half = half_turn(DIRECTIONS_DEG)
        self.own = np.array([i for i, (_, neg) in enumerate(half) if not neg], dtype=int)
        self.src = np.array([j if neg else int(np.flatnonzero(self.own == i)[0])
                             for i, (j, neg) in enumerate(half)], dtype=int)
        self.neg = np.array([neg for _, neg in half], dtype=bool)
        self.cos, self.sin = direction_cosines(np.asarray(DIRECTIONS_DEG)[self.own])
        self.g = ctx.cfg.system.gravity
        self.t = None
        self.liftoff_steps = []
        self.n_values = 0

    @staticmethod
    def _contact_column(ctx):
        """Column of the launcher DOF among the axial forced DOFs."""
        axm = ctx.axial
        for j, name in enumerate(axm.forced_dofs):
            if axm.dof_index(name) == axm.contact.dof:
                return j
        raise RuntimeError("the launcher DOF is not a forced DOF of the axial model")

    def case(self, cid):
        from pyyeti import cla

        from mcloads.inputs.forcing import make_batch

        ctx, pl, dt = self.ctx, self.pl, self.ctx.spec.dt
        forcing = make_batch(ctx.spec, [cid])
        n_steps = forcing.values["axial"].shape[-1]
        if self.t is None or self.t.size != n_steps:
            self.t = np.arange(n_steps) * dt
        t = self.t
        # ---- axial: static state, pad set, liftoff at the contact, free set
        f_ax = ctx._physical_forces(ctx.axial, forcing.dofs["axial"], forcing.values["axial"], {})
        x0 = ctx._static_state(ctx.axial, f_ax)[0]
        hold = None if forcing.clamp_until is None else float(forcing.clamp_until[0])
        shape = None if forcing.holddown_shape is None else forcing.holddown_shape[0]

        def switch_rule(d, values):
            xc = self.row_pad @ d
            if self.r_pad is not None:
                xc = xc + self.r_pad[f_ax.dofs] @ values
                if f_ax.constant is not None:
                    xc += float(self.r_pad @ f_ax.constant)
            k_hold = 1 if hold is None else max(int(np.ceil(hold / dt - 1e-12)), 1)
            f_r = np.nan  # clamp force at the hold end (tension <= 0), the project's release_force
            if hold is not None and k_hold < n_steps:
                xh = xc[k_hold - 1] + (xc[k_hold] - xc[k_hold - 1]) * (hold / dt - (k_hold - 1))
                f_r = -self.contact.k * xh if xh >= 0.0 else 0.0
            ok = np.flatnonzero(xc[k_hold:] >= 0.0)
            if not ok.size:
                return None, values, {"release_force": f_r}
            k = k_hold + int(ok[0])
            if shape is not None and k == k_hold and f_r != 0.0:
                values = values.copy()
                values[self.contact_col, k:] += f_r * shape[k:]
            return k, values, {"release_force": f_r}

        segs, v_ax, k, info = self.ax.solve(f_ax, x0, switch_rule=switch_rule)
        self.liftoff_steps.append(k)
        rec = {"": self.ax.recover(segs, v_ax)}
        # ---- lateral: release moments rescaled to the clamp force, switch at step k
        values = {p: forcing.values[p] for p in pl.PLANES}
        f_r = info.get("release_force", np.nan)
        if forcing.release_moment_unit and np.isfinite(f_r):
            delta = -f_r - float(np.asarray(forcing.preload).reshape(-1)[0])
            for p in pl.PLANES:
                name, unit = forcing.release_moment_unit[p]
                j = forcing.dofs[p].index(name)
                values[p] = values[p].copy()
                values[p][:, j, :] += delta * unit
        for p in pl.PLANES:
            f = ctx._physical_forces(ctx.lateral, forcing.dofs[p], values[p], pl.LATERAL_DOF_MAP[p])
            x0 = ctx._static_state(ctx.lateral, f)[0]
            segs, v_lat, _, _ = self.lat.solve(f, x0, k_switch=k)
            rec[":" + p] = self.lat.recover(segs, v_lat)
        # ---- extrema: pyyeti.cla.maxmin on every history matrix
        out = {}

        def put(names, x):
            out.update(zip(names, map(tuple, cla.maxmin(x, t).ext)))
            self.n_values += x.size

        for suffix, r in rec.items():
            axm = ctx.axial if suffix == "" else ctx.lateral
            put([n + suffix for n in axm.load_items], r["loads"])
            if "accels" in r:
                put([n + suffix for n in axm.accel_items], r["accels"])
            if "ps" in r:
                put([n + suffix + ":ps" for n in axm.parts_items], r["ps"])
                put([n + suffix + ":dyn" for n in axm.parts_items], r["dyn"])
        self._derived(rec, out, t)
        return out

    def _derived(self, rec, out, t):
        """The derived interface items from the recovered histories, in the project's order
        (``ctx.derived_items``); the second half turn of the directions is the first
        negated."""
        from pyyeti import cla

        ctx = self.ctx
        ax, lat = ctx.axial, ctx.lateral
        ia = {n: i for i, n in enumerate(ax.load_items)}
        il = {n: i for i, n in enumerate(lat.load_items)}
        aa = {n: i for i, n in enumerate(ax.accel_items)}
        al = {n: i for i, n in enumerate(lat.accel_items)}
        L, P, Y = rec[""]["loads"], rec[":pitch"]["loads"], rec[":yaw"]["loads"]
        ext = []
        for itf in ctx.interfaces:
            vs, ms = il[itf.shear], il[itf.moment]
            v_res, m_res = np.hypot(P[vs], Y[vs]), np.hypot(P[ms], Y[ms])
            bend = 2.0 * m_res / itf.radius
            pax = L[ia[itf.axial]]
            ext.append(cla.maxmin(np.vstack([v_res, m_res, pax - bend, pax + bend]), t).ext)
            self.n_values += 4 * t.size
            for j in (ms, vs):
                dirs = self.cos[:, None] * P[j][None] + self.sin[:, None] * Y[j][None]
                e = cla.maxmin(dirs, t).ext[self.src]
                e[self.neg] = -e[self.neg][:, ::-1]
                ext.append(e)
                self.n_values += dirs.size
        A, AP, AY = rec[""]["accels"], rec[":pitch"]["accels"], rec[":yaw"]["accels"]
        for node, _ in ctx.load_factor_nodes:
            names = ctx.accel_names[node]
            i, j = aa[names["longitudinal"]], al[names["lateral"]]
            n_p, n_y = AP[j] / self.g, AY[j] / self.g
            lf = np.vstack([1.0 + A[i] / self.g, n_p, n_y, np.hypot(n_p, n_y)])
            ext.append(cla.maxmin(lf, t).ext)
            self.n_values += lf.size
        ext = np.vstack(ext)
        if ext.shape[0] != len(ctx.derived_items):
            raise RuntimeError(f"{ext.shape[0]} derived rows for {len(ctx.derived_items)} items")
        out.update(zip(ctx.derived_items, map(tuple, ext)))


def loop_rate(loop, n_cases):
    """Cases/s of the loop over cases 0..n-1 (case 0 run once before: warm-up)."""
    loop.case(0)
    loop.n_values = 0
    times = []
    for cid in range(n_cases):
        t0 = time.perf_counter()
        loop.case(cid)
        times.append(time.perf_counter() - t0)
    times = np.asarray(times)
    return n_cases / times.sum(), times


def lateral_on_grid(ctx, loop, k):
    """The loop's lateral solve of case 0 (both planes) against the project's
    ``solve_liftoff(switch="time")`` with the switch put on the loop's grid step
    (``switch_time = k dt``): max relative difference of the free segment's modal d and a.
    Isolates what the step-resolution switch alone accounts for in ``loop_validation``."""
    from mcloads.inputs.forcing import make_batch
    from mcloads.models.liftoff import solve_liftoff

    pl, lat = loop.pl, ctx.lateral
    forcing = make_batch(ctx.spec, [0])
    worst = {"d": 0.0, "a": 0.0}
    for p in pl.PLANES:  # the release moment rescaling is left out on both sides
        f = ctx._physical_forces(lat, forcing.dofs[p], forcing.values[p], pl.LATERAL_DOF_MAP[p])
        x0 = ctx._static_state(lat, f)
        ref = solve_liftoff(lat.sets["pad"], lat.sets["free"], lat.mass, None, f, ctx.spec.dt,
                            d0=x0, switch="time", switch_time=np.array([k * ctx.spec.dt]))
        segs, _, _, _ = loop.lat.solve(f, x0[0], k_switch=k)
        theirs = [g for g in ref.segments if g.set_name == "free"]
        if not theirs or len(segs) < 2 or theirs[0].start != segs[1][1]:
            return {"error": "the free segments do not start on the same step"}
        for key, j in (("d", 3), ("a", 5)):
            y = np.asarray(getattr(theirs[0], key))
            worst[key] = max(worst[key], float(np.abs(segs[1][j] - y).max() / np.abs(y).max()))
    return {f"max_rel_diff_free_{key}": float(f"{v:.3g}") for key, v in worst.items()}


def validate(ctx, loop):
    """Case 0: the loop's extrema against the project's (``ctx.run_batch([0])``), with the
    residual-corrected transfer the loop is timed with and with the plain projection."""
    mine = loop.case(0)
    k = loop.liftoff_steps[-1]
    for axis in (loop.ax, loop.lat):
        axis.mode = "plain"
    try:
        plain = loop.case(0)
    finally:
        for axis in (loop.ax, loop.lat):
            axis.mode = "residual"
    out = ctx.run_batch([0])
    ext, ev = out.extrema, out.events
    lift = ev.loc[ev["event"] == "liftoff", "time"]
    recontacts = ev.loc[ev["event"] == "recontacts", "time"]
    label = ctx.items["label"].fillna("").astype(str)
    itf = set(ctx.items.loc[label.str.contains("Sta 412|Sta 173"), "item"])
    every = set(ext["item"])

    def rel(names, res):
        worst, name, n = 0.0, None, 0
        sel = ext[ext["item"].isin(names)]
        for item, mx, mn in zip(sel["item"], sel["max"], sel["min"]):
            m = res.get(item)
            if m is None:
                continue
            n += 1
            scale = max(abs(mx), abs(mn))
            d = max(abs(m[0] - mx), abs(m[1] - mn)) / scale if scale > 0 else 0.0
            if d > worst:
                worst, name = d, item
        return float(f"{worst:.3g}"), name, n

    w_itf, itf_name, n_itf = rel(itf, mine)
    w_all, all_name, n_all = rel(every, mine)
    p_itf, p_itf_name, _ = rel(itf, plain)
    p_all, p_all_name, _ = rel(every, plain)
    return {"max_rel_diff_interface": w_itf, "worst_interface_item": itf_name,
            "interface_items": n_itf, "max_rel_diff_all": w_all, "worst_item": all_name,
            "items_compared": n_all,
            "plain_projection": {"max_rel_diff_interface": p_itf,
                                 "worst_interface_item": p_itf_name,
                                 "max_rel_diff_all": p_all, "worst_item": p_all_name},
            "lateral_on_grid": lateral_on_grid(ctx, loop, k),
            "items_project": len(every), "items_loop": len(mine),
            "loop_liftoff_s": round(k * ctx.spec.dt, 6),
            "project_liftoff_s": round(float(lift.iloc[0]), 6) if len(lift) else None,
            "project_recontacts": int(recontacts.iloc[0]) if len(recontacts) else None}


# ---- the floor ---------------------------------------------------------------------------

def _best(fn, repeat):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def floor(ctx, liftoff_steps, n_steps, quick=False):
    """Per-case floor in ms: the recovery FLOPs at the dgemm rate, one read of every
    recovered value at the read bandwidth, the minimal mode-steps at the kernel rate."""
    from mcloads.models.transient import solve_uncoupled

    rng = np.random.default_rng(0)
    nd = 1024 if quick else 2048
    a, b = rng.standard_normal((nd, nd)), rng.standard_normal((nd, nd))
    a @ b
    gflops = 2.0 * nd ** 3 / _best(lambda: a @ b, 3) / 1e9
    a = b = None  # free the memory
    big = rng.standard_normal((50 if quick else 200) * 2 ** 20 // 8)
    big.max()
    read_gbps = big.nbytes / _best(big.max, 5) / 1e9
    big = None
    lat = ctx.lateral.sets["pad"]
    force = rng.standard_normal((16, lat.n_modes, min(n_steps, 1000) if quick else n_steps))
    buf = tuple(np.empty_like(force) for _ in range(3))
    om, ze, dt = lat.omega_solve, lat.zeta, ctx.spec.dt
    solve_uncoupled(om, ze, force, dt, out=buf)
    ns_ms = _best(lambda: solve_uncoupled(om, ze, force, dt, out=buf), 5) / force.size * 1e9
    force = buf = None
    k = float(np.mean(liftoff_steps))  # mean liftoff step of the loop's cases

    def products(axm, planes):
        """FLOPs of the recovery products of one case (pad segment k steps, free n - k)."""
        flops = 0.0
        for name, steps in (("pad", k), ("free", n_steps - k)):
            r = axm.recovery[name]
            mats = [r.loads.ltm_md]
            if r.accel is not None:
                mats.append(r.accel.ltm_md)
            if r.parts is not None:
                mats += [r.parts.ltm_f, r.parts.ltm_q]
            flops += sum(2.0 * m.shape[0] * m.shape[1] * steps for m in mats) * planes
        return flops

    flops = products(ctx.axial, 1) + products(ctx.lateral, 2)
    values = len(ctx.items) * n_steps
    ax = ctx.axial.sets
    mode_steps = (ax["pad"].n_modes * k + ax["free"].n_modes * (n_steps - k)
                  + 2 * (lat.n_modes * k + ctx.lateral.sets["free"].n_modes * (n_steps - k)))
    parts = {"flops_ms": flops / (gflops * 1e9) * 1e3,
             "read_ms": values * 8.0 / (read_gbps * 1e9) * 1e3,
             "recurrence_ms": mode_steps * ns_ms * 1e-6}
    return {"dgemm_gflops": round(gflops, 2), "dgemm_n": nd, "read_gb_per_s": round(read_gbps, 2),
            "kernel_ns_per_mode_step": round(ns_ms, 3),
            "recovery_mflop_per_case": round(flops / 1e6, 2), "values_per_case": int(values),
            "items": len(ctx.items), "mode_steps_per_case": int(mode_steps),
            "mean_liftoff_step": round(k, 1), "steps": n_steps,
            **{key: round(v, 3) for key, v in parts.items()},
            "floor_ms": round(sum(parts.values()), 3)}


def _ratios(sync, one, two, rate, floor_ms):
    """The four target ratios of one set of measurements (steady rates, cases/s)."""
    return {"speedup_2_vs_loop": two / rate, "speedup_sync_vs_loop": sync / rate,
            "speedup_2_vs_1": two / one, "sync_over_floor": 1e3 / sync / floor_ms}


def _met(ratios):
    return {k: bool(v <= TARGETS[k] if k == "sync_over_floor" else v >= TARGETS[k])
            for k, v in ratios.items()}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=384)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--loop-cases", type=int, default=24)
    ap.add_argument("--rounds", type=int, default=3,
                    help="interleaved rounds of every measurement (the ratios: medians over "
                         "the rounds' own ratios)")
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--rates-only", action="store_true",
                    help="only the campaign rates (no pyyeti needed): run it with another "
                         "installation's python for a before/after line")
    args = ap.parse_args(argv)
    if args.quick:
        args.cases, args.batch_size, args.loop_cases, args.rounds = 32, 8, 6, 1
    if args.rounds < 1:
        ap.error("--rounds must be >= 1")

    from mcloads.campaign.config import load_config
    from mcloads.campaign.events import liftoff as pipeline
    from mcloads.models.blas import blas_thread_counts

    cfg = load_config(None, overrides={"cases": args.cases, "batch_size": args.batch_size})
    np.ones(2) @ np.ones(2)  # OpenBLAS loaded before its threads are counted
    emit(measurement="environment", cases=args.cases, batch_size=args.batch_size,
         loop_cases=args.loop_cases, rounds=args.rounds,
         blas_threads=sorted(set(blas_thread_counts().values())),
         blas_env="OPENBLAS_NUM_THREADS=OMP_NUM_THREADS=MKL_NUM_THREADS=1 (set by this script)")
    loop = ctx = None
    if not args.rates_only:
        ctx = pipeline.build_context(cfg)
        loop = PyyetiLoop(ctx)
    rounds = []
    for rnd in range(args.rounds):
        # each round measures everything once, in an order reversed every other round, so
        # that this VM's drifts (memory bandwidth varies 2x over seconds) fall on every
        # measurement alike; the ratios are taken within a round
        got = {}
        steps = ["sync", "1", "2"] + ([] if args.rates_only else ["loop", "floor"])
        with tempfile.TemporaryDirectory() as tmp:
            for what in (steps if rnd % 2 == 0 else steps[::-1]):
                if what in ("sync", "1", "2"):
                    w = {"sync": 0, "1": 1, "2": 2}[what]
                    got[what] = run(cfg, Path(tmp) / what, w, rss_probe=(w == 1 and rnd == 0))
                elif what == "loop":
                    got["loop"] = loop_rate(loop, args.loop_cases)
                else:
                    got["floor"] = floor(ctx, loop.liftoff_steps, loop.t.size,
                                         quick=args.quick)
        for name in ("sync", "1", "2"):
            r = got[name]
            s = r["summary"]
            emit(measurement="campaign_rate", round=rnd, workers=name,
                 wall_s=round(r["wall"], 3), cases_per_s=round(s.done / r["wall"], 3),
                 done=s.done, failed=s.failed, steady_cases_per_s=round(r["steady"], 3),
                 steady_ms_per_case=round(1e3 / r["steady"], 2), cases=args.cases)
        emit(measurement="campaign_speedup", round=rnd,
             speedup_2_vs_1_steady=round(got["2"]["steady"] / got["1"]["steady"], 3),
             speedup_2_vs_1_wall=round(got["1"]["wall"] / got["2"]["wall"], 3), target=1.8)
        if not args.rates_only:
            rate, times = got["loop"]
            emit(measurement="pyyeti_loop", round=rnd, cases=args.loop_cases,
                 cases_per_s=round(rate, 3),
                 ms_per_case_median=round(float(np.median(times)) * 1e3, 2),
                 ms_per_case_mean=round(float(times.mean()) * 1e3, 2), steps=loop.t.size,
                 values_per_case=loop.n_values // args.loop_cases,
                 liftoff_steps=sorted(set(loop.liftoff_steps)))
            emit(measurement="floor", round=rnd, **got["floor"])
            ratios = _ratios(got["sync"]["steady"], got["1"]["steady"], got["2"]["steady"],
                             rate, got["floor"]["floor_ms"])
            emit(measurement="round_ratios", round=rnd,
                 **{k: round(v, 3) for k, v in ratios.items()}, met=_met(ratios))
            got["ratios"] = ratios
        rounds.append(got)
    first = rounds[0]
    if args.rates_only:
        return

    emit(measurement="loop_validation", case=0, **validate(ctx, loop))

    def med(values):
        return float(np.median(values))
    ratios = {k: med([g["ratios"][k] for g in rounds]) for k in TARGETS}
    sync_ms = med([1e3 / g["sync"]["steady"] for g in rounds])
    loop_ms = med([1e3 / g["loop"][0] for g in rounds])
    floor_ms = med([g["floor"]["floor_ms"] for g in rounds])
    emit(measurement="ratios", rounds=args.rounds,
         **{k: round(v, 3) for k, v in ratios.items()},
         per_round={k: [round(g["ratios"][k], 3) for g in rounds] for k in TARGETS},
         speedup_1_vs_loop=round(med([g["1"]["steady"] / g["loop"][0] for g in rounds]), 3),
         sync_ms_per_case=round(sync_ms, 2), loop_ms_per_case=round(loop_ms, 2),
         one_ms_per_case=round(med([1e3 / g["1"]["steady"] for g in rounds]), 2),
         two_ms_per_case=round(med([1e3 / g["2"]["steady"] for g in rounds]), 2),
         floor_ms=round(floor_ms, 3), loop_over_floor=round(loop_ms / floor_ms, 3),
         targets=TARGETS, met=_met(ratios))

    for name in ("sync", "1"):
        r = first[name]
        t = r["summary"].timings
        kernels = t.get("solve", 0.0) + t.get("recovery", 0.0)
        loop_wall = r["dispatch_wall"]
        emit(measurement="outside_kernels", workers=name, loop_wall_s=round(loop_wall, 3),
             kernel_s=round(kernels, 3),
             sampling_forcing_s=round(t.get("sampling+forcing", 0.0), 3),
             tables_s=round(t.get("tables", 0.0), 3),
             share_outside=round(1.0 - kernels / loop_wall, 4),
             share_outside_in_batches=round(1.0 - kernels / max(sum(t.values()), 1e-12), 4),
             target=0.10)
    one = first["1"]
    if one["rss"]:
        (n0, r0), (n1, r1) = one["rss"][0], one["rss"][-1]
        emit(measurement="worker_rss", cases_first=n0, peak_rss_mb_first=round(r0, 1),
             cases_last=n1, peak_rss_mb_last=round(r1, 1), growth_mb=round(r1 - r0, 1),
             per_1000_cases_mb=round((r1 - r0) / max(n1 - n0, 1) * 1000, 2))


if __name__ == "__main__":
    main()
