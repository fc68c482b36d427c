"""Liftoff mode-set switching (S66 Sec. 4.3.2, digest M14/M15) against physical references.

The reference is the same lumped model integrated directly in PHYSICAL coordinates with
scipy's ``solve_ivp`` (DOP853, rtol 1e-10, atol 1e-13 m), with terminal events on the
contact displacement and a restart with the other right-hand side at each event
(:func:`physical_reference`, in this file: the script that produces the reference numbers
is the test). The physical damping of each configuration is the one of its modal damping,
``C = M phi diag(2 zeta omega) phi' M`` (full mode sets), so the two formulations are the
same equations. The forcing is piecewise linear with its breakpoints on the time grid,
which the first-order-hold recurrence integrates exactly; the solver is therefore limited
only by the root finding (1e-14 dt) and the reference tolerance. Measured (see the docs):
peak force errors ~1e-9 relative, event times ~1e-10 s (~1e-7 steps); the brief asks 1 %
and one step, and each test also asserts a tighter bound justified by rtol 1e-10.
"""

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.integrate import solve_ivp

from expm_reference import reference_expm
from mcloads.models import liftoff as lo
from mcloads.models.transient import recurrence_coefficients, solve_uncoupled

G = 9.80665  # standard gravity [m/s^2] (SI model)
DT = 1e-3  # [s]; omega_max dt = 0.30
N_STEPS = 1001  # 0 .. 1 s
T_GRID = np.arange(N_STEPS) * DT

# Three-mass chain, m1 on top, m3 on the launcher spring k_L to ground [kg, N/m].
M3 = np.array([1000.0, 2000.0, 3000.0])
K12, K23, KL = 4e7, 8e7, 2e7
WEIGHT = M3.sum() * G  # [N]
ZETA = 0.02


def chain_stiffness(launcher: bool) -> np.ndarray:
    k = np.array([[K12, -K12, 0.0], [-K12, K12 + K23, -K23], [0.0, -K23, K23]])
    if launcher:
        k[2, 2] += KL
    return k


def mode_set(stiffness, mass, n_rigid, name, zeta=ZETA) -> lo.ModeSet:
    """Full, mass-normalised mode set; the first ``n_rigid`` modes are rigid (omega = 0)."""
    w2, phi = sla.eigh(stiffness, mass)
    omega = np.sqrt(np.clip(w2, 0.0, None))
    rigid = np.arange(w2.size) < n_rigid
    omega[rigid] = 0.0
    return lo.ModeSet(phi, omega, np.where(rigid, 0.0, zeta), rigid, name)


def modal_damping(mset, mass):
    return mass @ mset.phi @ np.diag(2 * mset.zeta * mset.omega_solve) @ mset.phi.T @ mass


MASS = np.diag(M3)
PAD = mode_set(chain_stiffness(True), MASS, 0, "pad")
FREE = mode_set(chain_stiffness(False), MASS, 1, "free")
CONTACT = lo.Contact(dof=2, k=KL)


def chain_force(thrust):
    """Gravity on every mass (-m g) plus thrust on m3, shape (3, n_steps) [N]."""
    f = np.repeat((-M3 * G)[:, None], N_STEPS, axis=1)
    f[2] += thrust
    return f


# Thrust ramps through the weight and holds: one clean liftoff near 0.285 s.
THRUST_LIFTOFF = np.interp(T_GRID, [0.0, 0.4, 1.0], [0.0, 1.4 * WEIGHT, 1.4 * WEIGHT])
# Thrust briefly above the weight, then below it: liftoff, fall back, bounces (chatter).
THRUST_CHATTER = np.interp(T_GRID, [0.0, 0.3, 0.36, 0.42, 1.0],
                           [0.0, 1.2 * WEIGHT, 1.2 * WEIGHT, 0.6 * WEIGHT, 0.6 * WEIGHT])


def physical_reference(mass, k_pad, k_free, c_pad, c_free, row, force, x0, switch_time=None):
    """Direct physical integration with switching right-hand sides.

    ``row @ x`` is the contact displacement: pad -> free when it rises through 0, free ->
    pad when it falls through 0 (or one pad -> free switch at ``switch_time``). Returns
    x, xd on the grid (n_dof, n_steps), the active set per step and the event list.
    """
    n = mass.shape[0]
    minv = np.linalg.inv(mass)
    mats = {0: (k_pad, c_pad), 1: (k_free, c_free)}

    def rhs(t, y, s):
        k, c = mats[s]
        f = np.array([np.interp(t, T_GRID, fi) for fi in force])
        return np.concatenate([y[n:], minv @ (f - c @ y[n:] - k @ y[:n])])

    y, t_a, s, events = np.concatenate([x0, np.zeros(n)]), 0.0, 0, []
    out, active = np.zeros((2 * n, N_STEPS)), np.zeros(N_STEPS, int)
    while t_a < T_GRID[-1]:
        t_b = T_GRID[-1] if switch_time is None or s == 1 else min(switch_time, T_GRID[-1])

        def ev(t, y, s=s):
            return row @ y[:n]

        ev.terminal, ev.direction = True, (1 if s == 0 else -1)
        sol = solve_ivp(rhs, (t_a, t_b), y, args=(s,), method="DOP853", rtol=1e-10,
                        atol=1e-13, events=None if switch_time is not None else ev,
                        dense_output=True)
        t_b = sol.t[-1]
        sel = (T_GRID <= t_b) & ((T_GRID > t_a) if t_a > 0 else True)
        out[:, sel], active[sel] = sol.sol(T_GRID[sel]), s
        if t_b < T_GRID[-1]:
            events.append((t_b, s))
            y = sol.y_events[0][0] if switch_time is None else sol.y[:, -1]
            s = 1 - s
        t_a = t_b
    return out[:n], out[n:], active, events


def chain_reference(force, x0, switch_time=None):
    return physical_reference(MASS, chain_stiffness(True), chain_stiffness(False),
                              modal_damping(PAD, MASS), modal_damping(FREE, MASS),
                              np.eye(3)[2], force, x0, switch_time)


def peak_rel_error(a, b):
    return abs(np.abs(a).max() / np.abs(b).max() - 1.0)


def at_rest_on_pad(force):
    return lo.pad_static_state(PAD, force[..., 0])


# -- contact-driven liftoff ----------------------------------------------------------------

@pytest.fixture(scope="module")
def liftoff_case():
    f = chain_force(THRUST_LIFTOFF)
    x0 = at_rest_on_pad(f)
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros(3))
    return res, chain_reference(f, x0)


@pytest.fixture(scope="module")
def chatter_case():
    f = chain_force(THRUST_CHATTER)
    x0 = at_rest_on_pad(f)
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros(3))
    return res, chain_reference(f, x0)


def _check_against_reference(res, ref, n_events):
    x_ref, xd_ref, active_ref, ev_ref = ref
    assert len(res.events) == len(ev_ref) == n_events
    kinds = ["liftoff"] + ["recontact" if s == 1 else "reliftoff" for _, s in ev_ref[1:]]
    assert [ev.kind for ev in res.events] == kinds
    for ev, (t_ref, _) in zip(res.events, ev_ref):
        assert abs(ev.time - t_ref) < DT  # the brief: within one step
        assert abs(ev.time - t_ref) < 1e-6 * DT  # measured ~1e-7 steps
        assert ev.residual < 1e-12  # full mode sets: exact transfer
    np.testing.assert_array_equal(res.active, active_ref)
    x = lo.physical(res)
    fc_ref = np.where(active_ref == 0, -KL * x_ref[2], 0.0)
    for mine, theirs in ((res.contact_force, fc_ref),
                         (K12 * (x[0] - x[1]), K12 * (x_ref[0] - x_ref[1]))):
        assert peak_rel_error(mine, theirs) < 0.01  # the brief: 1 % on peaks
        assert peak_rel_error(mine, theirs) < 1e-6
        assert np.abs(mine - theirs).max() < 1e-6 * np.abs(theirs).max()  # whole history
    assert np.abs(lo.physical(res, "v") - xd_ref).max() < 1e-6 * np.abs(xd_ref).max()


def test_liftoff_matches_physical_reference(liftoff_case):
    res, ref = liftoff_case
    _check_against_reference(res, ref, 1)
    # quasi-static estimate: T(t) = W at t = 0.4/1.4 s; dynamics shift it slightly
    assert res.liftoff_time[()] == pytest.approx(0.4 / 1.4, abs=0.01)
    assert np.all(res.contact_force[res.active == 1] == 0.0)


def test_recontact_matches_physical_reference(chatter_case):
    res, ref = chatter_case
    _check_against_reference(res, ref, 5)  # liftoff, 2 x (recontact, reliftoff)
    assert len(res.recontact_times(0)) == 2 and len(res.reliftoff_times(0)) == 2
    # the impact exceeds the static weight on the launcher
    assert res.contact_force.max() > 2 * WEIGHT


def test_segments_tile_the_grid_and_match_modal_helper(chatter_case):
    res, _ = chatter_case
    stops = [0]
    for seg in res.segments:
        assert seg.start == stops[-1] and seg.stop > seg.start
        assert seg.d.shape == (res.sets[seg.set_name].n_modes, seg.stop - seg.start)
        stops.append(seg.stop)
    assert stops[-1] == N_STEPS
    assert [s.set_name for s in res.segments] == ["pad", "free", "pad", "free", "pad", "free"]
    q_free = lo.modal(res, "free", "a")
    assert np.all(np.isnan(q_free[:, res.active == 0]))
    np.testing.assert_allclose(FREE.phi @ q_free[:, res.active == 1],
                               lo.physical(res, "a")[:, res.active == 1], rtol=0, atol=0)


def test_at_rest_on_pad_has_no_transient():
    f = chain_force(np.zeros(N_STEPS))
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, at_rest_on_pad(f), np.zeros(3))
    assert res.events == [] and np.isnan(res.liftoff_time[()])
    assert np.abs(res.contact_force / WEIGHT - 1.0).max() < 1e-9


def test_batch_equals_cases_one_by_one():
    """Cases switching at different steps share each round's solve (forcing shifted)."""
    thrusts = np.stack([THRUST_LIFTOFF, THRUST_CHATTER, 1.1 * THRUST_LIFTOFF, 0.5 * THRUST_LIFTOFF])
    f = np.stack([chain_force(t) for t in thrusts]).reshape(2, 2, 3, N_STEPS)
    x0 = at_rest_on_pad(f)
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros_like(x0))
    assert res.active.shape == (2, 2, N_STEPS) and res.liftoff_time.shape == (2, 2)
    x = lo.physical(res)
    assert x.shape == (2, 2, 3, N_STEPS)
    for c, idx in enumerate(np.ndindex(2, 2)):
        one = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f[idx], DT, x0[idx], np.zeros(3))
        np.testing.assert_allclose(x[idx], lo.physical(one), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(res.active[idx], one.active)
        assert [e.time for e in res.events if e.case == c] == [e.time for e in one.events]
    assert np.isnan(res.liftoff_time[1, 1])  # half thrust never lifts off


def test_sparse_force_equals_dense_force():
    """SparseForce (thrust on m3 + constant gravity) gives the dense-force solution."""
    thrusts = np.stack([THRUST_LIFTOFF, THRUST_CHATTER])
    dense = np.stack([chain_force(t) for t in thrusts])
    sparse = lo.SparseForce(np.array([2]), thrusts[:, None, :], -M3 * G)
    np.testing.assert_array_equal(sparse.dense(3), dense)
    x0 = at_rest_on_pad(dense)
    a = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, dense, DT, x0, np.zeros_like(x0))
    b = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, sparse, DT, x0, np.zeros_like(x0))
    scale = np.abs(lo.physical(a)).max()
    np.testing.assert_allclose(lo.physical(b), lo.physical(a), rtol=0, atol=1e-12 * scale)
    assert [e.kind for e in a.events] == [e.kind for e in b.events]
    np.testing.assert_allclose([e.time for e in b.events], [e.time for e in a.events],
                               rtol=0, atol=1e-9 * DT)
    with pytest.raises(ValueError, match="force.dofs"):
        lo.solve_liftoff(PAD, FREE, MASS, CONTACT, lo.SparseForce(np.array([5]), thrusts[:, None, :]),
                         DT, x0, np.zeros_like(x0))


# -- imposed switch time -------------------------------------------------------------------

def test_imposed_switch_time_and_state_continuity():
    f = chain_force(THRUST_LIFTOFF)
    x0 = at_rest_on_pad(f)
    t_s = 0.2345678  # off-grid, before the contact would release: the launcher force steps
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros(3),
                           switch="time", switch_time=t_s)
    (ev,) = res.events
    assert ev.kind == "liftoff" and abs(ev.time - t_s) < 1e-15
    assert ev.residual < 1e-10
    # Independent continuity check: x(t_s-) by a pad sub-step from step k-1; x(t_s+) by
    # inverting the free recurrence from step k back over dt - h.
    k, h = ev.step, t_s - (ev.step - 1) * DT
    pad_seg, free_seg = res.segments
    p_pad, p_free = PAD.phi.T @ f, FREE.phi.T @ f
    p_s = p_pad[:, k - 1] + (p_pad[:, k] - p_pad[:, k - 1]) * h / DT
    d, v, _ = solve_uncoupled(PAD.omega_solve, PAD.zeta, np.stack([p_pad[:, k - 1], p_s], -1),
                              h, pad_seg.d[:, -1], pad_seg.v[:, -1])
    x_minus, xd_minus = PAD.phi @ d[:, -1], PAD.phi @ v[:, -1]
    c = recurrence_coefficients(FREE.omega_solve, FREE.zeta, DT - h)
    pf_s = p_free[:, k - 1] + (p_free[:, k] - p_free[:, k - 1]) * h / DT
    rd = free_seg.d[:, 0] - c.g0d * pf_s - c.g1d * p_free[:, k]
    rv = free_seg.v[:, 0] - c.g0v * pf_s - c.g1v * p_free[:, k]
    det = c.f11 * c.f22 - c.f12 * c.f21
    q_plus, qd_plus = (c.f22 * rd - c.f12 * rv) / det, (c.f11 * rv - c.f21 * rd) / det
    x_plus, xd_plus = FREE.phi @ q_plus, FREE.phi @ qd_plus
    assert np.abs(x_plus - x_minus).max() < 1e-10 * np.abs(x_minus).max()
    assert np.abs(xd_plus - xd_minus).max() < 1e-10 * np.abs(xd_minus).max()
    # and the whole history agrees with the physical model switched at t_s
    x_ref, _, active_ref, ev_ref = chain_reference(f, x0, switch_time=t_s)
    np.testing.assert_array_equal(res.active, active_ref)
    x = lo.physical(res)
    assert peak_rel_error(K12 * (x[0] - x[1]), K12 * (x_ref[0] - x_ref[1])) < 1e-6
    assert np.abs(x - x_ref).max() < 1e-6 * np.abs(x_ref).max()


def test_imposed_switch_without_contact_and_per_case_times():
    f = np.stack([chain_force(THRUST_LIFTOFF)] * 3)
    x0 = at_rest_on_pad(f)
    times = np.array([0.0, 0.5, np.inf])
    res = lo.solve_liftoff(PAD, FREE, MASS, None, f, DT, x0, np.zeros_like(x0),
                           switch="time", switch_time=times)
    assert res.contact_force is None
    np.testing.assert_array_equal(res.liftoff_time, [0.0, 0.5, np.nan])
    assert res.active[0, 1:].all() and not res.active[2].any()
    # t_s = 0.5 s is on the grid: steps with t_k >= t_s belong to the new set
    assert res.active[1, 499] == 0 and res.active[1, 500] == 1
    assert res.events[1].step == 500


# -- launcher with its own mass: S66 Fig 4.6, Phi_L not empty ------------------------------

def test_launcher_mass_relative_contact_and_launcher_modes():
    """Vehicle chain on K1 (compression only) to a launcher mass m4 on K4 to ground.

    Free set = blockdiag(vehicle free-free, launcher-alone fixed mode) on the same 4 DOFs
    (S66 Eq 4.7); contact deflection x3 - x4 (masses 2 and 5 in the seed's figure).
    """
    m4, k4 = 1500.0, 5e7
    mass = np.diag(np.append(M3, m4))
    k_free = sla.block_diag(chain_stiffness(False), [[k4]])
    k_pad = k_free.copy()
    k_pad[np.ix_([2, 3], [2, 3])] += KL * np.array([[1.0, -1.0], [-1.0, 1.0]])
    pad = mode_set(k_pad, mass, 0, "pad")
    veh = mode_set(chain_stiffness(False), MASS, 1, "vehicle")
    phi = sla.block_diag(veh.phi, [[1 / np.sqrt(m4)]])
    free = lo.ModeSet(phi, np.append(veh.omega, np.sqrt(k4 / m4)), np.append(veh.zeta, ZETA),
                      np.append(veh.rigid, False), "free")
    contact = lo.Contact(dof=2, k=KL, ref_dof=3)
    f = np.vstack([chain_force(THRUST_CHATTER), np.full((1, N_STEPS), -m4 * G)])
    x0 = lo.pad_static_state(pad, f[:, 0])
    res = lo.solve_liftoff(pad, free, mass, contact, f, DT, x0, np.zeros(4))
    x_ref, _, active_ref, ev_ref = physical_reference(
        mass, k_pad, k_free, modal_damping(pad, mass), modal_damping(free, mass),
        np.array([0.0, 0.0, 1.0, -1.0]), f, x0)
    assert len(res.events) == len(ev_ref) >= 3
    for ev, (t_ref, _) in zip(res.events, ev_ref):
        assert abs(ev.time - t_ref) < 1e-6 * DT
    x = lo.physical(res)
    fc_ref = np.where(active_ref == 0, -KL * (x_ref[2] - x_ref[3]), 0.0)
    assert peak_rel_error(res.contact_force, fc_ref) < 1e-6
    assert np.abs(x - x_ref).max() < 1e-6 * np.abs(x_ref).max()


# -- simpler launch methods ----------------------------------------------------------------

def test_instantaneous_release_equals_physical_free_model_from_pad_deflection():
    """Held down (bilateral) at 1.2 W thrust, released at t = 0: the launcher force steps off."""
    thrust = np.interp(T_GRID, [0.0, 0.3, 1.0], [1.2 * WEIGHT, 1.5 * WEIGHT, 1.5 * WEIGHT])
    f = chain_force(thrust)
    x_pad = np.linalg.solve(chain_stiffness(True), f[:, 0])  # launcher carries tension
    f_launcher = -KL * x_pad[2]
    f_init = f[:, 0] + np.array([0.0, 0.0, f_launcher])
    d, v, a = lo.solve_instantaneous_release(FREE, MASS, f, f_init, DT)
    x_ref, xd_ref, _, _ = physical_reference(
        MASS, chain_stiffness(False), chain_stiffness(False), modal_damping(FREE, MASS),
        modal_damping(FREE, MASS), np.zeros(3), f, x_pad, switch_time=np.inf)
    # the free static state has zero rigid displacement: the pad one differs by a translation
    offset = FREE.phi[:, FREE.rigid] @ (FREE.phi[:, FREE.rigid].T @ MASS @ x_pad)
    x, xd = FREE.phi @ d + offset[:, None], FREE.phi @ v
    assert np.abs(x - x_ref).max() < 1e-6 * np.abs(x_ref).max()
    assert np.abs(xd - xd_ref).max() < 1e-6 * np.abs(xd_ref).max()
    s, s_ref = K12 * (x[0] - x[1]), K12 * (x_ref[0] - x_ref[1])
    assert np.abs(s - s_ref).max() < 1e-6 * np.abs(s_ref).max()
    # rigid acceleration at release: (T - W) / m_total
    a_rigid = FREE.phi[:, FREE.rigid] @ a[FREE.rigid, 0]
    np.testing.assert_allclose(a_rigid, 0.2 * WEIGHT / M3.sum(), rtol=1e-12)


def test_controlled_release_starts_without_transient_when_forces_balance():
    f = chain_force(np.zeros(N_STEPS))
    f[2] += WEIGHT  # launcher force holds the vehicle up; nothing is released
    d, v, a = lo.solve_controlled_release(FREE, f, DT)
    assert np.abs(v).max() < 1e-12 and np.abs(a).max() < 1e-9
    np.testing.assert_allclose(d, d[:, :1] * np.ones(N_STEPS), rtol=1e-12, atol=0)


# -- bad input -----------------------------------------------------------------------------

def _call(**over):
    f = chain_force(THRUST_LIFTOFF)
    kw = dict(pad=PAD, free=FREE, mass=MASS, contact=CONTACT, force=f, dt=DT,
              d0=np.zeros(3), v0=np.zeros(3))
    kw.update(over)
    return lo.solve_liftoff(**kw)


@pytest.mark.parametrize("over, name", [
    (dict(force=np.zeros((4, N_STEPS))), "force"),
    (dict(force=np.zeros((3, 1))), "force"),
    (dict(d0=np.zeros(4)), "d0"),
    (dict(v0=np.zeros((2, 3))), "v0"),
    (dict(mass=np.eye(4)), "mass"),
    (dict(free=lo.ModeSet(np.eye(4), np.ones(4), np.zeros(4))), "free.phi"),
    (dict(mass=2 * MASS), "pad.phi"),
    (dict(contact=lo.Contact(dof=3, k=KL)), "contact.dof"),
    (dict(contact=lo.Contact(dof=-1, k=KL)), "contact.dof"),
    (dict(contact=None), "contact"),
    (dict(dt=0.0), "dt"),
    (dict(switch="sometimes"), "switch"),
    (dict(switch="time"), "switch_time"),
    (dict(min_dwell=-1.0), "min_dwell"),
])
def test_bad_input_names_the_argument(over, name):
    with pytest.raises(ValueError, match=f"^{name}:"):
        _call(**over)


@pytest.mark.parametrize("k", [0.0, -1.0, np.inf])
def test_non_positive_stiffness(k):
    with pytest.raises(ValueError, match="^contact.k:"):
        lo.Contact(dof=2, k=k)


def test_mode_set_shapes():
    with pytest.raises(ValueError, match="^free.omega:"):
        lo.ModeSet(FREE.phi, np.ones(2), np.zeros(3), name="free")
    with pytest.raises(ValueError, match="^pad.zeta:"):
        lo.ModeSet(PAD.phi, PAD.omega, -np.ones(3), name="pad")


def test_min_dwell_defers_the_reverse_switch_and_recontact_can_be_off():
    f = chain_force(THRUST_CHATTER)
    x0 = at_rest_on_pad(f)
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros(3), min_dwell=0.5)
    lift, back = res.events[0], res.events[1]
    # the gap closes at ~0.554 s (< liftoff + 0.5 s); the switch waits for the dwell end,
    # where the condition already holds, so it happens exactly there
    assert back.kind == "recontact" and back.time == pytest.approx(lift.time + 0.5, abs=1e-12)
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros(3), recontact=False)
    assert [e.kind for e in res.events] == ["liftoff"] and res.active[-1] == 1


def test_release_bad_input():
    f = chain_force(THRUST_LIFTOFF)
    with pytest.raises(ValueError, match="^force_initial:"):
        lo.solve_instantaneous_release(FREE, MASS, f, np.zeros(4), DT)
    with pytest.raises(ValueError, match="^force_response:"):
        lo.solve_instantaneous_release(FREE, MASS, f[:2], np.zeros(3), DT)
    with pytest.raises(ValueError, match="^mass:"):
        lo.solve_instantaneous_release(FREE, np.ones(2), f, np.zeros(3), DT)
    with pytest.raises(ValueError, match="^d0:"):
        lo.solve_controlled_release(FREE, f, DT, d0=np.zeros(2))


# -- held-down release: clamp until hold_until, then the clamp force kept and bled off ------

T_HOLD = 0.4123457  # off-grid release instant [s]
# thrust ramps to 1.4 W in 0.2 s and holds: the clamped vehicle rings on the launcher spring
THRUST_HELD = np.interp(T_GRID, [0.0, 0.2, 1.0], [0.0, 1.4 * WEIGHT, 1.4 * WEIGHT])
# kept fraction of the clamp force: linear bleed to 0.1 over 0.3 s, then a step to 0 (at an
# off-grid time, as a sampled shape), Fig. 4.13-like
HOLD_SHAPE = np.where(T_GRID < T_HOLD + 0.3,
                      1.0 - 0.9 * np.clip((T_GRID - T_HOLD) / 0.3, 0.0, 1.0), 0.0)


def held_release_reference(force, x0, t_hold, shape):
    """Physical reference of a held-down release, independent of the modal solver.

    Bilateral pad model until ``t_hold``; the clamp force there is taken from the
    reference's own state, ``F_r = -k_L x3(t_hold)``; then the free model with ``F_r s(t)``
    on m3, ``s`` = 1 at ``t_hold`` and ``shape`` on the later grid steps, linear between
    (the definition of ``hold_release``), a terminal event if the gap closed.
    """
    n = 3
    minv = np.linalg.inv(MASS)
    k_pad, k_free = chain_stiffness(True), chain_stiffness(False)
    c_pad, c_free = modal_damping(PAD, MASS), modal_damping(FREE, MASS)

    def f_at(t):
        return np.array([np.interp(t, T_GRID, fi) for fi in force])

    def rhs_pad(t, y):
        return np.concatenate([y[n:], minv @ (f_at(t) - c_pad @ y[n:] - k_pad @ y[:n])])

    tol = dict(method="DOP853", rtol=1e-10, atol=1e-13, dense_output=True)
    s1 = solve_ivp(rhs_pad, (0.0, t_hold), np.concatenate([x0, np.zeros(n)]), **tol)
    y_h = s1.y[:, -1]
    f_r = -KL * y_h[2]
    k = int(np.ceil(t_hold / DT))
    tt, ss = np.concatenate([[t_hold], T_GRID[k:]]), np.concatenate([[1.0], shape[k:]])

    def rhs_free(t, y):
        f = f_at(t)
        f[2] += f_r * np.interp(t, tt, ss)
        return np.concatenate([y[n:], minv @ (f - c_free @ y[n:] - k_free @ y[:n])])

    def gap(t, y):
        return y[2]

    gap.terminal, gap.direction = True, -1
    s2 = solve_ivp(rhs_free, (t_hold, T_GRID[-1]), y_h, events=gap, **tol)
    assert s2.status == 0, "the reference vehicle came back onto the launcher"
    pre = T_GRID <= t_hold
    x = np.concatenate([s1.sol(T_GRID[pre]), s2.sol(T_GRID[~pre])], axis=1)
    held = np.where(pre, 0.0, f_r * np.interp(T_GRID, tt, ss))
    launcher = np.where(pre, -KL * x[2], held)
    return x[:n], x[n:], f_r, launcher, held


def test_held_release_keeps_the_clamp_force_and_matches_physical_reference():
    f = chain_force(THRUST_HELD)
    x0 = at_rest_on_pad(f)
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros(3),
                           hold_until=T_HOLD, hold_release=HOLD_SHAPE)
    x_ref, xd_ref, f_r_ref, launcher_ref, held_ref = held_release_reference(f, x0, T_HOLD,
                                                                            HOLD_SHAPE)
    (ev,) = res.events
    assert ev.kind == "liftoff" and abs(ev.time - T_HOLD) < 1e-12
    assert res.liftoff_time[()] == pytest.approx(T_HOLD, abs=1e-12)
    # the clamp force at the release instant, against the reference's own state
    assert res.release_force[()] == pytest.approx(f_r_ref, rel=1e-8)
    # the test is not trivial: the ringing makes it differ from the static tension T - W
    # by 3.1 % (the step a static preload would make)
    assert abs(-res.release_force[()] / (0.4 * WEIGHT) - 1.0) > 0.02
    # continuity at the release, independent of the free segment: the launcher force at
    # t_hold- from an exact pad sub-step of the last pad step, vs the kept force at t_hold+
    k, h = ev.step, T_HOLD - (ev.step - 1) * DT
    pad_seg = res.segments[0]
    p_pad = PAD.phi.T @ f
    p_s = p_pad[:, k - 1] + (p_pad[:, k] - p_pad[:, k - 1]) * h / DT
    d, _, _ = solve_uncoupled(PAD.omega_solve, PAD.zeta, np.stack([p_pad[:, k - 1], p_s], -1),
                              h, pad_seg.d[:, -1], pad_seg.v[:, -1])
    f_minus = -KL * (PAD.phi @ d[:, -1])[2]
    assert abs(res.release_force[()] * 1.0 - f_minus) < 1e-12 * abs(f_minus)
    # the launcher force history on the grid: spring on the pad, kept force when free
    launcher = res.contact_force + res.hold_force
    assert np.abs(launcher - launcher_ref).max() < 1e-8 * np.abs(launcher_ref).max()
    assert np.abs(res.hold_force - held_ref).max() < 1e-8 * np.abs(held_ref).max()
    # and the motion
    x = lo.physical(res)
    assert np.abs(x - x_ref).max() < 1e-6 * np.abs(x_ref).max()
    assert np.abs(lo.physical(res, "v") - xd_ref).max() < 1e-6 * np.abs(xd_ref).max()
    s, s_ref = K12 * (x[0] - x[1]), K12 * (x_ref[0] - x_ref[1])
    assert peak_rel_error(s, s_ref) < 1e-6


def test_hold_release_batch_equals_cases_one_by_one():
    f = np.stack([chain_force(THRUST_HELD), chain_force(1.1 * THRUST_HELD)])
    x0 = at_rest_on_pad(f)
    hold = np.array([T_HOLD, 0.5])
    shape = np.stack([HOLD_SHAPE, HOLD_SHAPE ** 2])
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros_like(x0),
                           hold_until=hold, hold_release=shape)
    for c in range(2):
        one = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f[c], DT, x0[c], np.zeros(3),
                               hold_until=hold[c], hold_release=shape[c])
        np.testing.assert_allclose(lo.physical(res)[c], lo.physical(one), rtol=0, atol=1e-15)
        np.testing.assert_array_equal(res.hold_force[c], one.hold_force)
        assert res.release_force[c] == one.release_force[()]


def test_hold_end_in_compression_keeps_nothing_and_lifts_off_at_the_crossing():
    # thrust reaches the weight at 0.2857 s, after the hold ends at 0.2 s: the holddown
    # carries no tension at its end, the launch is a free one from there
    f = chain_force(THRUST_LIFTOFF)
    x0 = at_rest_on_pad(f)
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros(3),
                           hold_until=0.2, hold_release=np.ones(N_STEPS))
    _, _, _, ev_ref = chain_reference(f, x0)
    assert res.release_force[()] == 0.0 and not res.hold_force.any()
    assert abs(res.liftoff_time[()] - ev_ref[0][0]) < 1e-6 * DT


def test_clamped_vehicle_does_not_move_before_motion_start():
    """Controlled release (Fig. 4.13 composition) on the chain at steady thrust.

    The held vehicle starts at rest; its centre of mass must not accelerate before motion
    start (the old preload thrust - weight left the launcher-arm weight unbalanced:
    -W_arm / M). Both routes: the campaign's (clamp until motion start, the clamp force
    then kept and bled off) and S66's approximation (the whole history, static preload,
    on the free-free modes).
    """
    from mcloads.inputs.release import ControlledRelease

    thrust = np.full(N_STEPS, 1.3 * WEIGHT)
    v = {"hold_time": 0.2, "motion_delay": 0.1, "aux_arm_duration": 0.102,
         "riseoff_duration": 0.164, "arm_disconnect": 0.6, "arm_weight_duration": 1.0,
         "aux_arm_force": 0.02 * WEIGHT, "riseoff_force": 0.008 * WEIGHT,
         "arm_weight": 0.01 * WEIGHT, "residual_fraction": 0.05}
    h = ControlledRelease({}).realize(T_GRID, {k: np.array([x]) for k, x in v.items()},
                                      thrust, WEIGHT, np.array([0.0]))
    t_m = h.clamp_until[0]
    assert t_m == pytest.approx(0.3)
    before = T_GRID < t_m - DT
    m_tot = M3.sum()

    def a_cg(x_acc):
        return (M3 @ x_acc) / m_tot

    # campaign route
    f = chain_force(thrust)
    f[2] += h.other_force[0]
    x0 = at_rest_on_pad(f)
    res = lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, x0, np.zeros(3),
                           hold_until=t_m, hold_release=h.holddown_shape[0])
    acc = a_cg(lo.physical(res, "a"))
    assert np.abs(acc[before]).max() < 1e-9 * G
    assert res.liftoff_time[()] == pytest.approx(t_m, abs=1e-12)
    # the clamp force at motion start is the static tension (at rest): the static preload
    assert -res.release_force[()] == pytest.approx(h.preload[0], rel=1e-9)
    # after motion start the rigid acceleration is the net force: grows with the bleed
    k = res.events[0].step
    net = thrust[k] - WEIGHT + h.other_force[0][k] + res.hold_force[k]
    assert acc[k] == pytest.approx(net / m_tot, rel=1e-9)
    assert acc[k + 50] > 0.0
    # S66 route: the whole Fig. 4.13 history on the free modes from the release
    g = chain_force(thrust)
    g[2] += h.force[0]
    d, _, a = lo.solve_controlled_release(FREE, g, DT)
    acc = a_cg(FREE.phi @ a)
    assert np.abs(acc[before]).max() < 1e-9 * G
    assert np.abs(acc[before]).max() < 1e-6 * v["arm_weight"] / m_tot  # the old error


def test_hold_release_bad_input():
    f = chain_force(THRUST_HELD)
    with pytest.raises(ValueError, match="^hold_release:"):
        lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, hold_release=HOLD_SHAPE)
    with pytest.raises(ValueError, match="^hold_release:"):
        lo.solve_liftoff(PAD, FREE, MASS, CONTACT, f, DT, hold_until=T_HOLD,
                         hold_release=HOLD_SHAPE[:-1])


def _substep_matrices(rng, n):
    """Sub-step matrices of :func:`lo._substep` for n modes: h = omega tau over the range a
    campaign sees (rigid-body 0 to well above a step), zeta 0-20 %."""
    h = np.concatenate([[0.0], np.exp(rng.uniform(-9.0, 2.5, n - 1))])
    zeta = rng.uniform(0.0, 0.2, n)
    m = np.zeros((n, 4, 4))
    m[:, 0, 1] = 1.0
    m[:, 1, 0] = -(h * h)
    m[:, 1, 1] = -2.0 * zeta * h
    m[:, 1, 2] = 1.0
    m[:, 2, 3] = 1.0
    return m


def test_compiled_expm_has_the_bits_of_the_numpy_form():
    """The sub-step exponential (compiled) equals its numpy form bit for bit: the event
    times, sub-step states and so every liftoff result are unchanged by compiling it. Over
    sub-step matrices of 1-60 modes and general 4 x 4 stacks (norms 0.01-40: 0 to 7
    squarings), signed zeros included (the comparison is of the bit patterns)."""
    rng = np.random.default_rng(11)
    stacks = [_substep_matrices(rng, int(rng.integers(1, 61))) for _ in range(300)]
    stacks += [rng.standard_normal((int(rng.integers(1, 40)), 4, 4)) * rng.uniform(0.01, 10)
               for _ in range(300)]
    stacks.append(np.zeros((0, 4, 4)))
    squarings = set()
    for m in stacks:
        got, ref = lo._expm_small(m), lo._expm_small_numpy(m)
        assert got.shape == ref.shape == m.shape
        np.testing.assert_array_equal(got.view(np.int64), ref.view(np.int64))
        squarings.add(lo._scaling(m))
    assert {0, 1, 4, 7} <= squarings  # every branch of the scaling was exercised


def test_expm_small_is_exact_to_round_off():
    """Against an extended-precision exponential, per sub-step matrix: within 2e-13 of its
    largest entry (measured 7.7e-14; scipy.linalg.expm, Pade, 4.2e-14 on the same)."""
    rng = np.random.default_rng(5)
    m = _substep_matrices(rng, 60)
    got = lo._expm_small(m)
    for k in range(m.shape[0]):
        ref = reference_expm(m[k], squarings=10, terms=40).astype(float)
        scale = np.max(np.abs(ref))
        assert np.max(np.abs(got[k] - ref)) <= 2e-13 * scale
        assert np.max(np.abs(sla.expm(m[k]) - ref)) <= 2e-13 * scale
