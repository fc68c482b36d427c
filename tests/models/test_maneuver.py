"""Maneuvering loads kernels (mcloads.models.maneuver; T96 Eqs 1-16, App. B) and the
flight condition of the library vehicle (S66 Table 5.1)."""

import numpy as np
import pytest

from mcloads.inputs.flight import default_aero_path, read_aero_coefficients
from mcloads.models import maneuver as mv
from mcloads.models.library import load_vehicle
from mcloads.models.library import get_vehicle

ACS = get_vehicle("atlas-centaur-surveyor")
from mcloads.models.transient import solve_uncoupled
from mcloads.models.units import IN_LBF_S

VEHICLE = "atlas-centaur-surveyor"
Q_PSI, V_IN_S, S_IN2 = 674.0 / 144.0, 1128.0 * 12.0, 78.5 * 144.0  # S66 Table 5.4


@pytest.fixture(scope="module")
def flight_model():
    m = load_vehicle(VEHICLE, "lateral", "flight", n_modes=17)
    return m.with_damping(ACS.flight_damping("flight", m.n_modes, m.rigid))


@pytest.fixture(scope="module")
def aero_rows(flight_model):
    nodes, st, cn = read_aero_coefficients(default_aero_path(), IN_LBF_S)
    m = flight_model
    t = np.array([m.dof_index(n, "y") for n in nodes])
    r = np.array([m.dof_index(n, "rz") for n in nodes])
    return nodes, st, cn, t, r


def test_flight_modes_against_table_5_1(flight_model):
    """S66 Table 5.1 (t = 60 s). The masses behind it are not in the report: the burn
    fraction is tuned on mode 5 (first bending, 2.47 cps), so mode 5 must agree within
    0.5 %; the other 14 modes are a loose check: each within 25 % and the mean |error| of
    modes 1-15 below 10 % (the propellant distribution is an ASSUMPTION)."""
    m = flight_model
    assert m.condition == "flight" and m.rigid.sum() == 2
    f = m.frequencies_hz[~m.rigid][:15]
    ref = ACS.reference_table("table_5_1")["frequency_cps"].to_numpy(float)
    err = f / ref - 1.0
    assert abs(err[4]) < 0.005
    assert np.abs(err).max() < 0.25
    assert np.abs(err).mean() < 0.10


def test_pad_and_free_unchanged_by_flight_condition():
    free = load_vehicle(VEHICLE, "lateral", "free")
    assert free.condition == "free" and free.frequencies_hz[6] == pytest.approx(2.309, abs=1e-3)


def test_foh_state_space_equals_uncoupled_recurrence_without_aero(flight_model):
    """With N = Ndot = 0 the FOH matrix-exponential step (M8 last line) is the exact
    piecewise-linear recurrence of solve_uncoupled: agreement to 1e-9 of the peak."""
    m = flight_model
    rng = np.random.default_rng(1)
    p = np.cumsum(rng.standard_normal((2, m.n_modes, 400)), axis=-1)
    d0 = rng.standard_normal((2, m.n_modes))
    disc = mv.discretize_foh(m.omega, m.damping, 0.002)
    d, v, a = mv.solve_state_space(disc, p, d0)
    ref = solve_uncoupled(m.omega, m.damping, p, 0.002, d0)
    for x, y in zip((d, v, a), ref):
        assert np.abs(x - y).max() <= 1e-9 * np.abs(y).max()


def test_aero_damping_damps_bending_and_stiffness_is_not_symmetric(flight_model, aero_rows):
    """B11/B12 in this code's axes: Ndot is symmetric and adds damping to the first bending
    mode (its damping ratio rises from Table 5.3's 1.25 %), and the elastic Eq 14 + Eq 16
    system with Ndot stays stable (every eigenvalue Re < 0). C' has negative lobes, so Ndot
    is not positive definite on every mode. B9/B10: N is not symmetric (hence state space)."""
    m = flight_model
    _, _, cn, t, r = aero_rows
    phi = np.asarray(m.phi)
    am = mv.aero_matrices(phi[t], phi[r], cn, Q_PSI * S_IN2, V_IN_S)
    e = ~m.rigid
    np.testing.assert_allclose(am.ndot, am.ndot.T, atol=1e-12 * np.abs(am.ndot).max())
    assert np.abs(am.n - am.n.T).max() > 1e-3 * np.abs(am.n).max()

    def eig(nd):
        w = m.omega[e]
        c = np.diag(2 * m.damping[e] * w) + nd
        a = np.block([[np.zeros((w.size, w.size)), np.eye(w.size)], [-np.diag(w**2), -c]])
        return np.linalg.eigvals(a)

    lam0 = eig(0.0)
    lam = eig(am.ndot[np.ix_(e, e)])
    assert lam.real.max() < 0
    bend = 2 * np.pi * 2.4677                  # first bending (Table 5.1 mode 5)
    z0 = -lam0.real[np.argmin(np.abs(np.abs(lam0) - bend))] / bend
    z1 = -lam.real[np.argmin(np.abs(np.abs(lam) - bend))] / bend
    assert z0 == pytest.approx(0.0125, rel=1e-3) and z1 > z0 + 0.002


def test_coupling_switches_zero_the_right_blocks():
    rigid = np.array([True, True, False, False])
    a = np.arange(16.0).reshape(4, 4) + 1
    full = mv.apply_coupling(a, rigid, "full")
    eq15 = mv.apply_coupling(a, rigid, "no-coupling")
    eq16 = mv.apply_coupling(a, rigid, "elastic")
    np.testing.assert_array_equal(full, a)
    assert not eq15[:2, 2:].any() and not eq15[2:, :2].any() and (eq15[:2, :2] == a[:2, :2]).all()
    assert not eq16[:2].any() and not eq16[:, :2].any() and (eq16[2:, 2:] == a[2:, 2:]).all()
    with pytest.raises(ValueError):
        mv.apply_coupling(a, rigid, "some")


def test_modal_ltmf_converges_to_the_exact_pseudostatic_ltm(aero_rows):
    """Eq 6 with all elastic modes equals the model's inertia-relief LTMF at DOFs with
    mass (to 1e-6 of its largest entry)."""
    m = load_vehicle(VEHICLE, "lateral", "flight")
    _, _, _, t, _ = aero_rows
    e = ~m.rigid
    idx = m.output_index("M_21-22_at21")
    ld = np.asarray(m.ltm_d)[[idx]] @ np.asarray(m.phi)[:, e]
    ltmf = mv.ltm_f_modal(ld, np.asarray(m.phi)[t][:, e], m.omega[e])
    exact = np.asarray(m.ltm_f)[[idx]][:, t]
    assert np.abs(ltmf - exact).max() <= 1e-6 * np.abs(exact).max()


def test_balanced_forces_carry_no_moment_and_stel_is_linear():
    """S66 Eq 5.12 trim: the balanced unit forces have zero moment about the cg; Eqs 12-13
    scale with Q alpha."""
    cn = np.array([0.02, 0.01, 0.03])
    arm_a = np.array([300.0, 100.0, -200.0])
    arm_c = np.array([-450.0, -440.0])
    f = mv.balanced_unit_forces(4.68, 11304.0, cn, 425076.0, np.array([0.83, 0.17]), arm_a, arm_c)
    assert abs(f @ np.concatenate([arm_a, arm_c])) < 1e-9 * np.abs(f).max() * 450
    c = np.array([2.0, -1.0])
    h = mv.balanced_stel(c, np.array([1.0, 2.0]), 1.0, np.array([[0.1, 0.1]]))
    np.testing.assert_allclose(h[0], [[0.2, 0.4], [-0.1, -0.2]])


def test_quasi_static_start_has_no_transient(flight_model):
    """A constant modal force started at the quasi-static state stays there (no ringing)."""
    m = flight_model
    e = ~m.rigid
    p = np.zeros((1, m.n_modes, 200))
    p[:, e] = 1.0
    d0 = np.zeros((1, m.n_modes))
    v0 = np.zeros((1, m.n_modes))
    d0[:, e], v0[:, e] = mv.quasi_static_start(np.diag(m.omega[e] ** 2), p[:, e, 0], p[:, e, 1], 0.002)
    _, _, a = solve_uncoupled(m.omega, m.damping, p, 0.002, d0, v0)
    assert np.abs(a[:, e]).max() < 1e-9
