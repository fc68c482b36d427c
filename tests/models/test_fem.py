"""FE elements, assembly, condensation and model validation (digest M2, M3)."""

import numpy as np
import pytest
from scipy.integrate import quad

from mcloads.models.errors import InputError
from mcloads.models.fem import (
    AxialBar, Beam, Node, Spring, Structure, assemble, bar_stiffness, beam_recovery,
    beam_stiffness, condense, taper_integrals, tapered_flexibility, validate_matrices,
)
from mcloads.models.library import get_vehicle


def timoshenko(ei, kag, length):
    """Textbook prismatic Timoshenko beam on (y1, th1, y2, th2), P = 12 EI / (KAG L^2)."""
    p, L = 12 * ei / (kag * length**2), length
    c = ei / (L**3 * (1 + p))
    return c * np.array([
        [12, 6 * L, -12, 6 * L],
        [6 * L, (4 + p) * L**2, -6 * L, (2 - p) * L**2],
        [-12, -6 * L, 12, -6 * L],
        [6 * L, (2 - p) * L**2, -6 * L, (4 + p) * L**2],
    ])


@pytest.mark.parametrize("kag", [2.9e7, 4.55e7, 1e12])
def test_prismatic_element_is_timoshenko(kag):
    # digest M2 unit test [C]: 12EI/(L^3(1+P)), P = 12EI/(KAG L^2); Atlas-like numbers
    ei, L = 25.6e10, 30.0
    k = beam_stiffness(L, ei, ei, kag, kag)
    np.testing.assert_allclose(k, timoshenko(ei, kag, L), rtol=1e-12, atol=1e-12 * np.abs(k).max())


def test_pure_bending_element_is_euler_bernoulli():
    ei, L = 1.95251e8, 102.76
    k = beam_stiffness(L, ei, ei)
    np.testing.assert_allclose(k[0, 0], 12 * ei / L**3, rtol=1e-13)
    np.testing.assert_allclose(k[1, 1], 4 * ei / L, rtol=1e-13)


@pytest.mark.parametrize("ei1,ei2,kag1,kag2", [
    (14e10, 25.5e10, 22.58e6, 29.0e6), (56.5e10, 6.28e10, 214e6, 21.4e6), (4.5e10, 4.5e10, None, None),
    (1.0, 30.0, 1.0, 5.0),
])
def test_element_annihilates_rigid_motion(ei1, ei2, kag1, kag2):
    # digest M2: rigid translation (1,0,1,0) and rotation (0,1,L,1) give no load
    L = 24.0
    k = beam_stiffness(L, ei1, ei2, kag1, kag2)
    scale = np.abs(k).max() * L
    for u in (np.array([1.0, 0, 1, 0]), np.array([0.0, 1, L, 1])):
        assert np.abs(k @ u).max() < 1e-12 * scale
        assert np.abs(beam_recovery(L, ei1, ei2, kag1, kag2) @ u).max() < 1e-12 * scale
    np.testing.assert_array_equal(k, k.T)


@pytest.mark.parametrize("ratio", [0.05, 0.3, 0.78, 0.9999, 1.0, 1.001, 1.2, 1.26, 3.0, 20.0])
def test_tapered_flexibility_matches_quadrature(ratio):
    # S66 Eqs 2.9-2.13 as integrals over the cantilever (s = distance from the tip / L)
    L, e, g = 33.0, 7.5e10, 1.5e6
    ei = lambda s: e * (1 + (ratio - 1) * s)  # EI(s): e at the tip (node 2), ratio*e at root
    kag = lambda s: g * (1 + (ratio - 1) * s)
    c = tapered_flexibility(L, ratio * e, e, ratio * g, g)
    c11 = quad(lambda s: (L * s) ** 2 * L / ei(s), 0, 1, epsabs=0, epsrel=1e-13)[0] + \
        quad(lambda s: L / kag(s), 0, 1, epsabs=0, epsrel=1e-13)[0]
    c12 = quad(lambda s: L * s * L / ei(s), 0, 1, epsabs=0, epsrel=1e-13)[0]
    c22 = quad(lambda s: L / ei(s), 0, 1, epsabs=0, epsrel=1e-13)[0]
    np.testing.assert_allclose(c, [[c11, c12], [c12, c22]], rtol=1e-11)


@pytest.mark.parametrize("beta", [0.5 - 1e-9, 0.5, -0.5 + 1e-9, -0.5, 1e-7, -1e-7, 0.0])
def test_taper_series_and_closed_form_both_accurate_at_the_switch(beta):
    # series below |beta| = 0.5, closed forms above: both agree with quadrature to 1e-13
    got = taper_integrals(beta)
    for n in range(3):
        ref = quad(lambda s: s**n / (1 + beta * s), 0, 1, epsabs=0, epsrel=1e-13)[0]
        assert got[n] == pytest.approx(ref, rel=1e-13)


def test_bar_stiffness_prismatic_and_tapered():
    assert bar_stiffness(10.0, 5e6, 5e6) == pytest.approx(5e5, rel=1e-14)
    # linear EA from 1 to 3: k = 1 / int dx/EA = 2 / (L ln 3)
    assert bar_stiffness(4.0, 1.0, 3.0) == pytest.approx(2.0 / (4.0 * np.log(3.0)), rel=1e-13)


def cantilever(n=4, length=20.0, ei=1e9, kag=1e7, tip_mass=2.0):
    nodes = tuple(Node(str(i), i * length) for i in range(n + 1))
    beams = tuple(Beam(str(i), str(i + 1), ei, ei, kag, kag) for i in range(n))
    masses = {str(i): 1.0 for i in range(1, n)} | {str(n): tip_mass}
    return Structure("cantilever", "lateral", nodes, beams, masses=masses, grounded=(str(n),))


def test_section_loads_sign_convention_and_continuity():
    # grounded at the aft end (node 4); unit +y load at node 0 (forward tip)
    asm = assemble(cantilever())
    f = np.zeros(len(asm.dof_names))
    f[asm.dof_names.index("0:y")] = 1.0
    loads = dict(zip([o.name for o in asm.outputs], asm.ltm_d @ np.linalg.solve(asm.stiffness, f)))
    # the aft part pushes the forward part with -1; moment = (x_cut - x_tip) * 1
    for i in range(4):
        for n in (i, i + 1):
            assert loads[f"V_{i}-{i + 1}_at{n}"] == pytest.approx(-1.0, rel=1e-9)
            assert loads[f"M_{i}-{i + 1}_at{n}"] == pytest.approx(20.0 * n, rel=1e-9)
    assert loads["D_3"] > 0 and loads["A_3"] == 0.0


def test_condensation_is_exact_for_statics_and_drops_dead_rotations():
    s = get_vehicle("atlas-centaur-surveyor").structure("lateral", "pad")
    asm = assemble(s)
    assert "76:rz" not in asm.dof_names and "76:y" in asm.dof_names  # slosh mass rotation dropped
    assert "71:y" not in asm.dof_names  # grounded
    red = condense(asm.stiffness, asm.mass, asm.dof_names)
    f = np.zeros(len(asm.dof_names))
    f[red.retained] = np.linspace(1.0, 2.0, red.retained.size)
    x = np.linalg.solve(asm.stiffness, f)
    xr = np.linalg.solve(red.stiffness, red.transform.T @ f)
    np.testing.assert_allclose(red.transform @ xr, x, rtol=1e-7, atol=1e-9 * np.abs(x).max())
    assert "80:y" in [asm.dof_names[i] for i in red.condensed]  # massless slosh-spring node


def test_closed_loop_and_branches_assemble_symmetric():
    asm = assemble(get_vehicle("atlas-centaur-surveyor").structure("lateral", "free"))
    k = asm.stiffness
    np.testing.assert_allclose(k, k.T, rtol=0, atol=1e-12 * np.abs(k).max())
    names = {o.name for o in asm.outputs}
    assert {"F_54-60", "F_56-62", "V_21-22_at21", "M_21-22_at22", "MR_63-64", "A_65", "D_65"} <= names
    assert "F_70-71" not in names  # free: launcher springs removed


def test_axial_chain_to_ground():
    nodes = (Node("a", 0.0), Node("b", 10.0), Node("g", 10.0))
    s = Structure("chain", "longitudinal", nodes, springs=(Spring("b", "g", 100.0, "axial"),),
                  bars=(AxialBar("a", "b", 1000.0, 1000.0),), masses={"a": 1.0, "b": 1.0}, grounded=("g",))
    asm = assemble(s)
    f = np.array([1.0, 0.0])  # forward (+x) force on node a
    loads = dict(zip([o.name for o in asm.outputs], asm.ltm_d @ np.linalg.solve(asm.stiffness, f)))
    assert loads["P_a-b_ata"] == pytest.approx(1.0) and loads["P_a-b_atb"] == pytest.approx(1.0)  # tension
    assert loads["P_b-g_atb"] == pytest.approx(1.0)


# -- bad input: InputError naming the item --------------------------------------------
def _tiny(**kw):
    base = dict(name="m", axis="lateral", nodes=(Node("1", 0.0), Node("2", 10.0)),
                beams=(Beam("1", "2", 1e6, 1e6),), masses={"1": 1.0, "2": 1.0})
    return Structure(**(base | kw))


@pytest.mark.parametrize("kw,needle", [
    (dict(beams=(Beam("1", "3", 1e6, 1e6),)), "element 1-3"),
    (dict(masses={"1": 1.0, "9": 1.0}), "node 9"),
    (dict(masses={"1": -1.0}), "mass at node 1"),
    (dict(inertias={"2": -5.0}), "inertia at node 2"),
    (dict(beams=(Beam("1", "2", 0.0, 1e6),)), "beam 1-2"),
    (dict(beams=(Beam("1", "2", 1e6, 1e6, 1e5, None),)), "beam 1-2"),
    (dict(springs=(Spring("1", "2", -3.0, "translational"),)), "spring 1-2"),
    (dict(springs=(Spring("1", None, 1.0, "axial"),)), "spring 1-ground"),
    (dict(grounded=("7",)), "grounded node"),
])
def test_bad_structure_raises_input_error_naming_item(kw, needle):
    with pytest.raises(InputError) as err:
        assemble(_tiny(**kw))
    assert needle in str(err.value)


def test_bad_matrices_raise_input_error():
    dofs = ("1:y", "2:y")
    k_ok, m_ok = np.array([[2.0, -1.0], [-1.0, 2.0]]), np.eye(2)
    validate_matrices(k_ok, m_ok, dofs)
    with pytest.raises(InputError, match="stiffness matrix.*symmetric"):
        validate_matrices(np.array([[2.0, -1.0], [-0.5, 2.0]]), m_ok, dofs)
    with pytest.raises(InputError, match="stiffness matrix.*positive semi-definite"):
        validate_matrices(np.array([[1.0, 2.0], [2.0, 1.0]]), m_ok, dofs)
    with pytest.raises(InputError, match="mass matrix.*shape"):
        validate_matrices(k_ok, np.eye(3), dofs)
    with pytest.raises(InputError, match="mass matrix.*positive semi-definite"):
        validate_matrices(k_ok, -np.eye(2), dofs)
    with pytest.raises(InputError, match="positive definite"):
        validate_matrices(np.ones((2, 2)), m_ok, dofs, singular_ok=False)


def test_modal_model_from_matrices_rejects_mismatched_ltm():
    from mcloads.models.modes import modal_model_from_matrices
    from mcloads.models.modal_model import OutputItem
    k, m = np.array([[2.0, -1.0], [-1.0, 2.0]]), np.eye(2)
    item = OutputItem("F_1-2", "spring_force", "1", 0.0, "lbf", "1-2")
    with pytest.raises(InputError, match="ltm_d"):
        modal_model_from_matrices("m", "longitudinal", "pad", ("1:x", "2:x"), {"1": 0.0, "2": 1.0},
                                  k, m, outputs=(item,), ltm_d=np.ones((1, 3)))
    with pytest.raises(InputError, match="stiffness matrix"):
        modal_model_from_matrices("m", "longitudinal", "pad", ("1:x", "2:x"), {"1": 0.0, "2": 1.0},
                                  np.eye(3), m)
