"""Liftoff switching with truncated mode sets (issue 15): no artefacts at the switch.

Model: a 20-mass axial stick standing on a compression-only launcher spring (the axial
analogue of a cantilever on a spring): 20 x 100 kg, k = 2e7 N/m between masses, kL = 2e6
N/m under the bottom mass (DOF 19), gravity on every mass, thrust on the bottom mass. Pad
bounce 5 Hz, top elastic mode 142 Hz; dt = 1 ms. The full pad and free sets have 20 modes
each; the truncated runs keep 6 and 3 of them with their exact flexibilities (``flex``:
``K^-1`` on the pad, the inertia-relief flexibility free), as the campaign does.

References (independent of the modal solver):
* the full mode set (20 modes), itself checked against
* ``solve_ivp`` on the physical equations (DOP853, rtol 1e-10, atol 1e-13 m) with terminal
  contact events and a restart with the other right-hand side at each event; the physical
  damping ``C = M phi diag(2 zeta omega) phi' M`` of each full set (same equations).

Thrust: ramp to 1.2 W at 0.3 s, held to 0.36 s, down to 0.6 W at 0.42 s: liftoff near
0.25 s, the vehicle falls back onto the launcher (recontact near 0.50 s) and bounces.
"""

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from mcloads.models import liftoff as lo
from mcloads.models.modes import inertia_relief_flexibility

G = 9.80665
DT = 1e-3
N_STEPS = 1001
T_GRID = np.arange(N_STEPS) * DT
N = 20
M_I, K_I, KL = 100.0, 2e7, 2e6  # [kg], [N/m], [N/m]
MASS = np.eye(N) * M_I
WEIGHT = N * M_I * G
C_DOF = N - 1  # bottom mass: launcher contact and thrust
ZETA = 0.02
X_STATIC = WEIGHT / KL  # static launcher deflection [m]


def stiffness(launcher: bool) -> np.ndarray:
    k = np.zeros((N, N))
    for i in range(N - 1):
        k[np.ix_([i, i + 1], [i, i + 1])] += K_I * np.array([[1.0, -1.0], [-1.0, 1.0]])
    if launcher:
        k[C_DOF, C_DOF] += KL
    return k


def full_sets():
    out = {}
    for name, launcher in (("pad", True), ("free", False)):
        kk = stiffness(launcher)
        w2, phi = sla.eigh(kk, MASS)
        n_rigid = 0 if launcher else 1
        rigid = np.arange(N) < n_rigid
        omega = np.where(rigid, 0.0, np.sqrt(np.clip(w2, 0.0, None)))
        if launcher:
            flex = np.linalg.inv(kk)
        else:
            flex = inertia_relief_flexibility(kk, MASS, phi[:, rigid], [C_DOF])
        out[name] = lo.ModeSet(phi, omega, np.where(rigid, 0.0, ZETA), rigid, name, flex)
    return out


FULL = full_sets()


def truncated(n_modes):
    return {k: lo.ModeSet(s.phi[:, :n_modes], s.omega[:n_modes], s.zeta[:n_modes],
                          s.rigid[:n_modes], k, s.flex) for k, s in FULL.items()}


def contact(sets):
    res = tuple(lo.residual_flexibility_row(sets[k].flex, sets[k], C_DOF) for k in ("pad", "free"))
    return lo.Contact(dof=C_DOF, k=KL, residual=res)


THRUST = np.interp(T_GRID, [0.0, 0.3, 0.36, 0.42, 1.0],
                   [0.0, 1.2 * WEIGHT, 1.2 * WEIGHT, 0.6 * WEIGHT, 0.6 * WEIGHT])


def force():
    f = np.full((N, N_STEPS), -M_I * G)
    f[C_DOF] += THRUST
    return f


F = force()
X0 = np.linalg.solve(stiffness(True), F[:, 0])  # at rest on the pad (exact static)


def solve(sets, **kw):
    return lo.solve_liftoff(sets["pad"], sets["free"], MASS, contact(sets), F, DT, X0,
                            np.zeros(N), **kw)


def reference():
    """Physical solve_ivp with contact events: events (t, kind, velocity), x on the grid."""
    minv = 1.0 / M_I
    mats = {}
    for s, name in ((0, "pad"), (1, "free")):
        m = FULL[name]
        c = MASS @ m.phi @ np.diag(2 * m.zeta * m.omega_solve) @ m.phi.T @ MASS
        mats[s] = (stiffness(s == 0), c)
    grav = np.full(N, -M_I * G)

    def rhs(t, y, s):
        k, c = mats[s]
        f = grav.copy()
        f[C_DOF] += np.interp(t, T_GRID, THRUST)
        return np.concatenate([y[N:], minv * (f - c @ y[N:] - k @ y[:N])])

    y, t_a, s, events = np.concatenate([X0, np.zeros(N)]), 0.0, 0, []
    x_out, active = np.zeros((N, N_STEPS)), np.zeros(N_STEPS, int)
    while t_a < T_GRID[-1]:
        def ev(t, y, s=s):
            return y[C_DOF]

        ev.terminal, ev.direction = True, (1 if s == 0 else -1)
        sol = solve_ivp(rhs, (t_a, T_GRID[-1]), y, args=(s,), method="DOP853", rtol=1e-10,
                        atol=1e-13, events=ev, dense_output=True)
        t_b = sol.t[-1]
        sel = (T_GRID <= t_b) & ((T_GRID > t_a) if t_a > 0 else True)
        x_out[:, sel], active[sel] = sol.sol(T_GRID[sel])[:N], s
        if sol.status == 1:
            y = sol.y_events[0][0]
            events.append((t_b, "liftoff" if s == 0 else "recontact", y[N + C_DOF]))
            s = 1 - s
        t_a = t_b
    return events, x_out, active


@pytest.fixture(scope="module")
def full_run():
    return solve(FULL)


@pytest.fixture(scope="module")
def ref():
    return reference()


def test_full_set_matches_physical_reference(full_run, ref):
    events, x_ref, active_ref = ref
    kinds = [e.kind if e.kind != "reliftoff" else "liftoff" for e in full_run.events]
    assert kinds == [k for _, k, _ in events]
    assert len(events) >= 3 and kinds[1] == "recontact"
    for e, (t, _, _) in zip(full_run.events, events):
        assert abs(e.time - t) < 1e-6 * DT  # measured ~1e-9 steps
        assert e.residual < 1e-12 and abs(e.gap_offset) < 1e-12 * X_STATIC
    np.testing.assert_array_equal(full_run.active, active_ref)


@pytest.mark.parametrize("n_modes, steps", [(6, 0.01), (3, 0.2)])
def test_truncated_sets_have_no_spurious_events(full_run, n_modes, steps):
    """Same events as the full set (before issue 15, 3 modes gave 8: four one-step
    liftoff/recontact pairs right after liftoff)."""
    run = solve(truncated(n_modes))
    assert [e.kind for e in run.events] == [e.kind for e in full_run.events]
    assert abs(run.liftoff_time[()] - full_run.liftoff_time[()]) < DT  # the brief
    # measured: liftoff 0.005 (6 modes) / 0.14 steps (3) from the full set, the other
    # events within 0.006 / 0.05 steps
    assert abs(run.liftoff_time[()] - full_run.liftoff_time[()]) < steps * DT
    for mine, full in zip(run.events, full_run.events):
        assert abs(mine.time - full.time) < steps * DT
    gaps = np.diff([e.time for e in run.events])
    assert gaps.min() > 10 * DT  # no one-step pairs (a real bounce lasts ~0.1 s)


def _modal_ode(mset, t0, t1, q0, qd0):
    """Independent step of one set's modal equations from t0 to t1 (either direction)
    with the grid force linear in time: solve_ivp, rtol 1e-12."""
    w, z = mset.omega_solve, mset.zeta
    n = w.size

    def rhs(t, y):
        f = np.array([np.interp(t, T_GRID, fi) for fi in F])
        return np.concatenate([y[n:], mset.phi.T @ f - w * w * y[:n] - 2 * z * w * y[n:]])

    sol = solve_ivp(rhs, (t0, t1), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-12,
                    atol=1e-15)
    return sol.y[:n, -1]


def _xc(mset, r, q, t, offset):
    f = np.array([np.interp(t, T_GRID, fi) for fi in F])
    return mset.phi[C_DOF] @ q + r @ f + offset


@pytest.mark.parametrize("n_modes, offset_bound", [(20, 1e-12), (6, 2e-4), (3, 2e-3)])
def test_contact_deflection_continuous_at_the_transfer(n_modes, offset_bound):
    """At each switch instant t_s: the old set stepped forward from its last grid state
    and the new set stepped BACKWARD from its first grid state, both by an independent ODE
    solve, give the same contact deflection (0 at a contact switch) to the ODE tolerance;
    the part the gap offset carries (the raw transfer loss at the contact) is round-off
    for all modes and bounded (measured max 1.3e-4 / 1.5e-3 of the static deflection at
    6 / 3 modes) when truncated."""
    sets = FULL if n_modes == N else truncated(n_modes)
    run, ct = solve(sets), contact(sets)
    segs = {g.start: g for g in run.segments}
    for e in run.events:
        new = segs[e.step]
        old = next(g for g in run.segments if g.stop == e.step)
        s_old, s_new = run.sets[old.set_name], run.sets[new.set_name]
        r_old, r_new = (ct.residual[lo.SET_NAMES.index(g.set_name)] for g in (old, new))
        t_lo, t_hi = (e.step - 1) * DT, e.step * DT
        q_old = _modal_ode(s_old, t_lo, e.time, old.d[:, -1], old.v[:, -1])
        q_new = _modal_ode(s_new, t_hi, e.time, new.d[:, 0], new.v[:, 0])
        xc_old = _xc(s_old, r_old, q_old, e.time, old.offset)
        xc_new = _xc(s_new, r_new, q_new, e.time, new.offset)
        assert abs(xc_old) < 1e-8 * X_STATIC  # the located crossing
        assert abs(xc_new - xc_old) < 1e-8 * X_STATIC  # continuous (ODE tolerance)
        assert new.offset == e.gap_offset
        assert abs(e.gap_offset) < offset_bound * X_STATIC


def test_truncated_transfer_without_flexibility_breaks_continuity():
    """The same check on the mass-weighted projection alone (no ``flex``): the contact
    deflection of the new set is off by the projection loss, which the gap offset carries."""
    sets = {k: lo.ModeSet(s.phi, s.omega, s.zeta, s.rigid, k) for k, s in truncated(6).items()}
    run = lo.solve_liftoff(sets["pad"], sets["free"], MASS, contact(truncated(6)), F, DT, X0,
                           np.zeros(N))
    offsets = np.abs([e.gap_offset for e in run.events]) / X_STATIC
    with_flex = np.abs([e.gap_offset for e in solve(truncated(6)).events]) / X_STATIC
    assert offsets.max() > 10 * with_flex.max()  # measured: 100x
    assert [e.kind for e in run.events] == [e.kind for e in solve(FULL).events]


def test_drop_back_matches_physical_reference(full_run, ref):
    events, x_ref, active_ref = ref
    rec_ref = [(t, -v) for t, k, v in events if k == "recontact"]
    assert len(full_run.contacts) == len(rec_ref) >= 1
    for phase, (t, v) in zip(full_run.contacts, rec_ref):
        assert abs(phase.time - t) < 1e-6 * DT
        assert phase.impact_velocity > 0
        assert phase.impact_velocity == pytest.approx(v, rel=1e-6)
        # the phase's peak of the reference contact force on the same grid steps
        stop = next(g.stop for g in full_run.segments
                    if g.set_name == "pad" and g.start * DT > t - DT and g.start * DT >= t)
        start = int(np.ceil(t / DT - 1e-12))
        fc_ref = -KL * x_ref[C_DOF, start:stop]
        assert phase.peak_force == pytest.approx(fc_ref.max(), rel=1e-6)
        assert phase.peak_force > WEIGHT  # an impact
    np.testing.assert_allclose(full_run.impact_velocities(0), [v for _, v in rec_ref], rtol=1e-6)
    # the truncated sets see the same impact to within a few per cent
    for n_modes, tol in ((6, 0.02), (3, 0.05)):
        run = solve(truncated(n_modes))
        np.testing.assert_allclose(run.impact_velocities(0), full_run.impact_velocities(0),
                                   rtol=tol)
        np.testing.assert_allclose(run.launcher_force_peaks(0), full_run.launcher_force_peaks(0),
                                   rtol=tol)
        assert np.nanmax(run.transfer_residual) > 0


def test_min_dwell_default_and_physical_closure():
    run = solve(truncated(3))
    assert lo.DWELL_STEPS == 3
    # a dwell longer than the bounce keeps the case free until the dwell end, where the
    # gap is closed, so the recontact happens exactly there
    lift = run.events[0].time
    late = solve(truncated(3), min_dwell=0.3)
    assert late.events[1].kind == "recontact"
    assert late.events[1].time == pytest.approx(lift + 0.3, abs=1e-12)


def test_truncated_batch_equals_cases_one_by_one():
    """Gap offsets, dwell rule and contact history are per case: a batch of two (the
    second with 0.9 x the thrust) equals the two cases solved alone, bit for bit."""
    sets = truncated(3)
    f2 = np.stack([F, F + np.eye(N)[:, [C_DOF]] * (-0.1 * THRUST)])
    x2 = np.stack([X0, np.linalg.solve(stiffness(True), f2[1][:, 0])])
    both = lo.solve_liftoff(sets["pad"], sets["free"], MASS, contact(sets), f2, DT, x2)
    for c in range(2):
        one = lo.solve_liftoff(sets["pad"], sets["free"], MASS, contact(sets), f2[c], DT, x2[c])
        mine = [e._replace(case=0) for e in both.events if e.case == c]
        assert mine == one.events
        np.testing.assert_array_equal(both.contact_force[c], one.contact_force)
        assert [p._replace(case=0) for p in both.contacts if p.case == c] == one.contacts


def _same_result(a, b):
    assert a.events == b.events and a.contacts == b.contacts
    np.testing.assert_array_equal(a.active, b.active)
    for x, y in ((a.contact_force, b.contact_force), (a.hold_force, b.hold_force)):
        assert (x is None) == (y is None)
        if x is not None:
            np.testing.assert_array_equal(x, y)
    assert [(g.case, g.set_name, g.start, g.stop) for g in a.segments] == \
        [(g.case, g.set_name, g.start, g.stop) for g in b.segments]
    for g, h in zip(a.segments, b.segments):
        for x, y in ((g.d, h.d), (g.v, h.v), (g.a, h.a)):
            np.testing.assert_array_equal(x, y)
        assert g.offset == h.offset


@pytest.mark.parametrize("prefix", [1, 7, 64])
def test_prefix_rounds_equal_whole_record_rounds(monkeypatch, prefix):
    """A round solves a prefix of the record, extended until every case's switch (and hold
    end) is inside it; the result is bit for bit that of rounds over the whole record:
    liftoff, recontact and bounces (contact switch), a held-down release in a batch of
    two, and an imposed switch time."""
    sets = truncated(3)
    f2 = np.stack([F, F + np.eye(N)[:, [C_DOF]] * (-0.1 * THRUST)])
    x2 = np.stack([X0, np.linalg.solve(stiffness(True), f2[1][:, 0])])
    runs = {
        "bounce": lambda: solve(sets),
        "held": lambda: lo.solve_liftoff(sets["pad"], sets["free"], MASS, contact(sets), f2,
                                         DT, x2, hold_until=np.array([0.2, 0.31]),
                                         hold_release=np.ones((2, N_STEPS))),
        "time": lambda: lo.solve_liftoff(sets["pad"], sets["free"], MASS, None, f2, DT, x2,
                                         switch="time", switch_time=np.array([0.25, 0.5])),
    }
    monkeypatch.setattr(lo, "PREFIX_STEPS", 10 ** 6)  # every round over the whole record
    whole = {k: run() for k, run in runs.items()}
    assert [e.kind for e in whole["bounce"].events].count("recontact") >= 1
    assert whole["held"].release_force is not None
    monkeypatch.setattr(lo, "PREFIX_STEPS", prefix)
    for k, run in runs.items():
        _same_result(run(), whole[k])


def test_workspace_reused_across_calls_gives_the_same_bits():
    """A campaign passes one Workspace to batch after batch: stale contents from an earlier
    call (another batch size, other switch steps) never reach a result."""
    sets = truncated(3)
    f2 = np.stack([F, F + np.eye(N)[:, [C_DOF]] * (-0.1 * THRUST)])
    x2 = np.stack([X0, np.linalg.solve(stiffness(True), f2[1][:, 0])])

    def run(f, x, ws=None):
        return lo.solve_liftoff(sets["pad"], sets["free"], MASS, contact(sets), f, DT, x,
                                hold_until=0.2 * np.ones(f.shape[:-2]),
                                hold_release=np.ones(f.shape[:-2] + (N_STEPS,)), workspace=ws)
    ws = lo.Workspace()
    fresh = [run(f2, x2), run(f2[1:], x2[1:]), run(f2[:1] * 1.05, x2[:1] * 1.05)]
    reused = []
    for f, x in ((f2, x2), (f2[1:], x2[1:]), (f2[:1] * 1.05, x2[:1] * 1.05)):
        r = run(f, x, ws)
        # copy before the next call: the segments are views of the workspace
        reused.append((r.events, [(g.set_name, g.start, g.stop, g.d.copy(), g.a.copy())
                                  for g in r.segments]))
    for a, (events, segs) in zip(fresh, reused):
        assert a.events == events
        for g, (name, start, stop, d, acc) in zip(a.segments, segs):
            assert (g.set_name, g.start, g.stop) == (name, start, stop)
            np.testing.assert_array_equal(g.d, d)
            np.testing.assert_array_equal(g.a, acc)


def test_workspace_keeps_per_set_constants_for_the_same_sets(monkeypatch):
    """With a workspace the normalisation check and the residual flexibility are computed
    once per (set, mass) the caller passes batch after batch; other sets are checked anew
    (a set that is not mass-normalised still fails)."""
    sets = truncated(3)
    calls = []
    real = lo.ModeSet.residual_flexibility

    def counted(self):
        calls.append(self.name)
        return real(self)
    monkeypatch.setattr(lo.ModeSet, "residual_flexibility", counted)
    ws = lo.Workspace()
    first = lo.solve_liftoff(sets["pad"], sets["free"], MASS, contact(sets), F, DT, X0,
                             workspace=ws)
    events = list(first.events)
    again = lo.solve_liftoff(sets["pad"], sets["free"], MASS, contact(sets), F, DT, X0,
                             workspace=ws)
    assert calls == ["pad", "free"] and again.events == events
    # a second model on the same workspace (the other axis of a campaign): its own entries,
    # and the first model's are kept
    six = truncated(6)
    for _ in range(2):
        for st in (six, sets):
            lo.solve_liftoff(st["pad"], st["free"], MASS, contact(st), F, DT, X0, workspace=ws)
    assert calls == ["pad", "free"] * 2
    bad = lo.ModeSet(2.0 * sets["pad"].phi, sets["pad"].omega, sets["pad"].zeta,
                     sets["pad"].rigid, "pad", sets["pad"].flex)
    with pytest.raises(lo.InputError, match="mass-normalised"):
        lo.solve_liftoff(bad, sets["free"], MASS, contact(sets), F, DT, X0, workspace=ws)


def test_a_round_from_one_start_reads_its_modal_forces_in_place():
    """Consecutive cases that switch on one step (a one-case batch's pitch and yaw) solve
    their free round on the set's modal forces in place, with no round copy of them (the
    memory of a Nastran-size case); cases that switch apart get the copy. The in-place
    rounds give bit for bit the segments of the copied ones (same forces, same switch)."""
    sets = truncated(3)
    f3 = np.stack([F, 1.01 * F, 0.99 * F])
    x3 = np.stack([np.linalg.solve(stiffness(True), f[:, 0]) for f in f3])

    def run(order, times):
        ws = lo.Workspace()
        r = lo.solve_liftoff(sets["pad"], sets["free"], MASS, None, f3[order], DT, x3[order],
                             switch="time", switch_time=np.array(times), workspace=ws)
        segs = {}
        for g in r.segments:
            segs.setdefault(g.case, []).append((g.set_name, g.start, g.stop, g.d.copy(),
                                                g.v.copy(), g.a.copy()))
        return segs, [k for k in ws._arrays if k[0] == "round" and k[2] == 0]

    apart, copied = run([0, 2, 1], [0.25, 0.4, 0.25])
    assert copied  # the free round of starts 250, 400, 250 copies its forces
    together, copied = run([0, 1], [0.25, 0.25])
    assert copied == []
    alone, copied = run([1], [0.25])
    assert copied == []
    for mine, ref in ((together[0], apart[0]), (together[1], apart[2]), (alone[0], apart[2])):
        assert [g[:3] for g in mine] == [g[:3] for g in ref]
        assert [g[0] for g in mine] == ["pad", "free"]
        for g, h in zip(mine, ref):
            for x, y in zip(g[3:], h[3:]):
                np.testing.assert_array_equal(x, y)


@pytest.mark.parametrize("window", [7, 4096])
def test_streamed_free_round_has_the_bits_of_the_whole_round(monkeypatch, window):
    """``stream_above``: a free-set round of an imposed switch time is streamed (columns on
    demand in windows, the recurrence continued from the window's last state). Read in
    blocks of any width, restarted from 0, or whole, every column has the bits of the round
    solved whole; reads must go forward."""
    monkeypatch.setattr(lo.SegmentStream, "WINDOW", window)
    sets = truncated(3)
    f2 = np.stack([F, 1.01 * F])
    x2 = np.stack([np.linalg.solve(stiffness(True), f[:, 0]) for f in f2])

    def run(**kw):
        return lo.solve_liftoff(sets["pad"], sets["free"], MASS, None, f2, DT, x2,
                                switch="time", switch_time=np.array([0.25, 0.4]), **kw)
    whole, streamed = run(), run(stream_above=0)
    assert run(stream_above=1e12).segments[1].stream is None  # below the size: solved whole
    assert whole.events == streamed.events
    for g, h in zip(whole.segments, streamed.segments):
        assert (g.case, g.set_name, g.start, g.stop) == (h.case, h.set_name, h.start, h.stop)
        if g.set_name == "pad":
            assert h.stream is None
            continue
        assert h.stream is not None and h.d is None
        n = g.stop - g.start
        for width in (1, 5, 64, n):
            for k0 in range(0, n, width):  # forward, then again from column 0
                k1 = min(n, k0 + width)
                for x, y in zip(g.columns(k0, k1), h.columns(k0, k1)):
                    np.testing.assert_array_equal(x, y)
        for x, y in zip((g.d, g.v, g.a), h.stream.whole()):
            np.testing.assert_array_equal(x, y)
        fresh = run(stream_above=0).segments[g.case * 2 + 1]
        fresh.columns(0, 3)  # one window from column 0
        if window < n:
            with pytest.raises(ValueError, match="read forward"):
                fresh.columns(n - 2, n)  # beyond the window: the steps between are unsolved
    for which in "dva":
        np.testing.assert_array_equal(lo.physical(whole, which), lo.physical(streamed, which))
        np.testing.assert_array_equal(lo.modal(whole, "free", which),
                                      lo.modal(streamed, "free", which))
    with pytest.raises(lo.InputError, match="stream_above"):
        run(stream_above=-1)
