"""Tests of mcloads.models.transient.solve_uncoupled (digest M8(d)).

References are derived here: closed forms of a unit-mass oscillator for each damping regime
(free vibration, step, ramp; zoh ramp as a superposition of steps), and an independent
high-accuracy ODE solve (scipy solve_ivp, DOP853, rtol 1e-11) of the same equations with
the force interpolated linearly. Errors are max|err| / max|response| per signal.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from expm_reference import reference_expm
from mcloads.models import transient
from mcloads.models.transient import recurrence_coefficients, solve_uncoupled

BACKENDS = ["numpy", "numba"]
REGIMES = [0.0, 0.02, 1.0, 2.0]  # undamped, underdamped, critical, overdamped


def rel_err(x, ref):
    scale = np.abs(ref).max()
    return np.abs(x - ref).max() / scale if scale else np.abs(x).max()


# --- closed forms (unit modal mass) -----------------------------------------------------

def free_vibration(t, d0, v0, omega, zeta):
    """(d, v) of q'' + 2 zeta omega q' + omega^2 q = 0 from (d0, v0), every regime."""
    if omega == 0:
        return d0 + v0 * t, np.full_like(t, v0)
    if zeta < 1:
        wd = omega * np.sqrt(1 - zeta**2)
        e, c, s = np.exp(-zeta * omega * t), np.cos(wd * t), np.sin(wd * t)
        d = e * (d0 * c + (v0 + zeta * omega * d0) / wd * s)
        v = e * (v0 * c - (omega**2 * d0 + zeta * omega * v0) / wd * s)
        return d, v
    if zeta == 1:  # critical damping: the double-root limit form
        e = np.exp(-omega * t)
        return e * (d0 + (v0 + omega * d0) * t), e * (v0 - omega * (v0 + omega * d0) * t)
    r = np.sqrt(zeta**2 - 1)
    s1, s2 = -omega * (zeta - r), -omega * (zeta + r)
    c1, c2 = (v0 - s2 * d0) / (s1 - s2), (s1 * d0 - v0) / (s1 - s2)
    e1, e2 = np.exp(s1 * t), np.exp(s2 * t)
    return c1 * e1 + c2 * e2, s1 * c1 * e1 + s2 * c2 * e2


def step_response(t, p0, omega, zeta):
    """(d, v) from rest under p = p0 for t >= 0: static part plus free vibration."""
    if omega == 0:
        return p0 * t**2 / 2, p0 * t
    d, v = free_vibration(t, -p0 / omega**2, 0.0, omega, zeta)
    return p0 / omega**2 + d, v


def ramp_response(t, rate, omega, zeta):
    """(d, v) from rest under p = rate * t: particular (t - 2 zeta/omega) rate/omega^2."""
    if omega == 0:
        return rate * t**3 / 6, rate * t**2 / 2
    d, v = free_vibration(t, 2 * zeta * rate / omega**3, -rate / omega**2, omega, zeta)
    return rate / omega**2 * (t - 2 * zeta / omega) + d, rate / omega**2 + v


def accel(p, d, v, omega, zeta):
    return p - 2 * zeta * omega * v - omega**2 * d


def solve1(omega, zeta, p, dt, backend, **kw):
    d, v, a = solve_uncoupled([omega], [zeta], p[None, :], dt, backend=backend, **kw)
    return d[0], v[0], a[0]


# --- single mode against closed forms ---------------------------------------------------

OMEGAS = [0.0, 2 * np.pi * 3.0]
DT, N = 0.005, 400  # 2 s; 67 steps per cycle of the 3 Hz mode


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("hold", ["foh", "zoh"])
@pytest.mark.parametrize("zeta", REGIMES)
@pytest.mark.parametrize("omega", OMEGAS)
def test_step_matches_closed_form(omega, zeta, hold, backend):
    # A constant force is the same signal under both holds.
    t = np.arange(N) * DT
    p = np.full(N, 7.5)
    d, v, a = solve1(omega, zeta, p, DT, backend, hold=hold)
    dr, vr = step_response(t, 7.5, omega, zeta)
    for x, ref in ((d, dr), (v, vr), (a, accel(p, dr, vr, omega, zeta))):
        assert rel_err(x, ref) < 1e-10


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("zeta", REGIMES)
@pytest.mark.parametrize("omega", OMEGAS)
def test_ramp_foh_matches_closed_form(omega, zeta, backend):
    t = np.arange(N) * DT
    p = 40.0 * t  # linear between samples: foh is exact
    d, v, a = solve1(omega, zeta, p, DT, backend)
    dr, vr = ramp_response(t, 40.0, omega, zeta)
    for x, ref in ((d, dr), (v, vr), (a, accel(p, dr, vr, omega, zeta))):
        assert rel_err(x, ref) < 1e-10


@pytest.mark.parametrize("zeta", REGIMES)
@pytest.mark.parametrize("omega", OMEGAS)
def test_ramp_zoh_matches_staircase_superposition(omega, zeta):
    # zoh holds p_k = rate t_k over [t_k, t_k+1): a staircase, i.e. steps of rate*dt at
    # every t_k (k >= 1). Its exact response is the superposition of step responses.
    n, rate = 150, 40.0
    t = np.arange(n) * DT
    d, v, _ = solve1(omega, zeta, rate * t, DT, "numpy", hold="zoh")
    dr, vr = np.zeros(n), np.zeros(n)
    for k in range(1, n):
        ds, vs = step_response(t[k:] - t[k], rate * DT, omega, zeta)
        dr[k:] += ds
        vr[k:] += vs
    assert rel_err(d, dr) < 1e-10
    assert rel_err(v, vr) < 1e-10


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("zeta", REGIMES)
@pytest.mark.parametrize("omega", OMEGAS)
def test_free_vibration_from_d0_v0(omega, zeta, backend):
    t = np.arange(N) * DT
    d, v, a = solve_uncoupled([omega], [zeta], np.zeros((1, N)), DT, d0=[0.3], v0=[-2.0],
                              backend=backend)
    dr, vr = free_vibration(t, 0.3, -2.0, omega, zeta)
    assert d[0, 0] == 0.3 and v[0, 0] == -2.0
    assert rel_err(d[0], dr) < 1e-10
    assert rel_err(v[0], vr) < 1e-10
    assert rel_err(a[0], accel(0.0, dr, vr, omega, zeta)) < 1e-10


@pytest.mark.parametrize("zeta", [1 - 1e-9, 1 + 1e-9])
def test_near_critical_is_continuous_with_critical(zeta):
    # The physics moves by O(|zeta - 1|) = 1e-9; nothing may blow up near zeta = 1.
    t = np.arange(N) * DT
    omega = 2 * np.pi * 3.0
    d, v, _ = solve1(omega, zeta, 40.0 * t, DT, "numpy")
    dr, vr = ramp_response(t, 40.0, omega, 1.0)
    assert rel_err(d, dr) < 1e-8
    assert rel_err(v, vr) < 1e-8


@pytest.mark.parametrize("h", [0.0, 1e-8, 1e-5, 1e-2, 0.5, 3.0])
@pytest.mark.parametrize("zeta", [0.0, 0.3, 1.0 - 1e-12, 1.0, 1.0 + 1e-12, 3.0])
def test_coefficients_entrywise_accurate(h, zeta):
    # Each coefficient, not just the response, must be accurate to a few ulps for small
    # omega*dt and zeta ~ 1, where the closed forms of M8(d) cancel. Reference: the
    # augmented dimensionless exponential in extended precision. Tolerance: 4e-15
    # relative per entry, or 1e-16 of the entry's O(1) dimensionless scale (entries that
    # are small by cancellation, e.g. f22 when overdamped, are normwise-accurate only).
    dt = 1e-3
    c = recurrence_coefficients([h / dt], [zeta], dt, "foh")
    m = np.zeros((4, 4))
    m[0, 1], m[1, 0], m[1, 1], m[1, 2], m[2, 3] = 1.0, -h * h, -2 * zeta * h, 1.0, 1.0
    e = reference_expm(m)
    ref = {  # name: (reference, dimensional scale)
        "f11": (e[0, 0], 1.0), "f12": (e[0, 1] * dt, dt),
        "f21": (e[1, 0] / dt, 1 / dt), "f22": (e[1, 1], 1.0),
        "g0d": ((e[0, 2] - e[0, 3]) * dt**2, dt**2), "g1d": (e[0, 3] * dt**2, dt**2),
        "g0v": ((e[1, 2] - e[1, 3]) * dt, dt), "g1v": (e[1, 3] * dt, dt),
    }
    entrywise = h <= 0.5 and zeta <= 1.0 + 1e-12
    for name, (r, scale) in ref.items():
        r = float(r)
        tol = 4e-15 * abs(r) if entrywise else 3e-14 * scale * max(1.0, h * h)
        assert abs(getattr(c, name)[0] - r) <= tol, name


# --- multi-mode against an independent ODE solve ----------------------------------------

def random_problem(rng, n_modes=10, n_steps=801, dt=1e-3):
    omega = rng.uniform(0.0, 200.0, n_modes)
    omega[0] = 0.0  # one rigid-body mode
    zeta = rng.uniform(0.0, 0.3, n_modes)
    t = np.arange(n_steps) * dt
    freqs = rng.uniform(0.2, 15.0, (n_modes, 3))
    amps = rng.standard_normal((n_modes, 3))
    phases = rng.uniform(0, 2 * np.pi, (n_modes, 3))
    waves = np.sin(2 * np.pi * freqs[..., None] * t + phases[..., None])
    force = np.einsum("mj,mjt->mt", amps, waves)
    return omega, zeta, force, dt, t


def reference_ivp(omega, zeta, force, dt, t, d0, v0):
    def rhs(tt, y):
        k = min(int(tt / dt), force.shape[1] - 2)
        frac = tt / dt - k
        p = force[:, k] + (force[:, k + 1] - force[:, k]) * frac  # linear interpolation
        d, v = y[: omega.size], y[omega.size:]
        return np.concatenate([v, p - 2 * zeta * omega * v - omega**2 * d])

    sol = solve_ivp(rhs, (t[0], t[-1]), np.concatenate([d0, v0]), method="DOP853",
                    t_eval=t, rtol=1e-11, atol=1e-14)
    assert sol.success
    return sol.y[: omega.size], sol.y[omega.size:]


@pytest.mark.parametrize("backend", BACKENDS)
def test_random_modes_match_solve_ivp(backend):
    rng = np.random.default_rng(20240611)
    omega, zeta, force, dt, t = random_problem(rng)
    d0, v0 = rng.standard_normal(10) * 1e-3, rng.standard_normal(10) * 1e-2
    d, v, a = solve_uncoupled(omega, zeta, force, dt, d0, v0, backend=backend)
    dr, vr = reference_ivp(omega, zeta, force, dt, t, d0, v0)
    ar = force - 2 * (zeta * omega)[:, None] * vr - (omega**2)[:, None] * dr
    for m in range(omega.size):
        assert rel_err(d[m], dr[m]) < 1e-7, m
        assert rel_err(v[m], vr[m]) < 1e-7, m
        assert rel_err(a[m], ar[m]) < 1e-7, m


# --- batching and backends --------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("n_modes", [7, 8])  # odd and even rows per case
def test_batch_equals_one_by_one_exactly(backend, n_modes):
    rng = np.random.default_rng(5)
    omega = np.r_[0.0, rng.uniform(1, 300, n_modes - 1)]
    zeta = rng.uniform(0, 1.5, n_modes)
    force = rng.standard_normal((2, 3, n_modes, 300))
    d0 = rng.standard_normal((2, 3, n_modes))
    v0 = rng.standard_normal((2, 3, n_modes))
    batch = solve_uncoupled(omega, zeta, force, 2e-3, d0, v0, backend=backend)
    for i in range(2):
        for j in range(3):
            alone = solve_uncoupled(omega, zeta, force[i, j], 2e-3, d0[i, j], v0[i, j],
                                    backend=backend)
            for x, y in zip(batch, alone):
                assert np.array_equal(x[i, j], y)
    single = solve_uncoupled(omega, zeta, force[:1, 2], 2e-3, d0[:1, 2], v0[:1, 2],
                             backend=backend)
    for x, y in zip(batch, single):
        assert np.array_equal(x[:1, 2], y)


def test_default_install_uses_the_compiled_kernel():
    # numba is a core requirement (no extra marker), and "auto" is the compiled kernel.
    from importlib.metadata import requires

    from numba.core.registry import CPUDispatcher
    from packaging.requirements import Requirement

    reqs = [Requirement(r) for r in requires("mcloads")]
    core = {r.name for r in reqs if r.marker is None}
    assert "numba" in core, sorted(core)
    kernel = transient._select_kernel("auto")
    assert kernel is transient._kernel_numba and isinstance(kernel, CPUDispatcher)
    assert transient._select_kernel("numpy") is transient._kernel_numpy


@pytest.mark.parametrize("hold", ["foh", "zoh"])
def test_numba_equals_numpy(hold):
    # Same operations in the same order (no fastmath): expect identical bits, and the
    # brief's 1e-12 relative bound holds a fortiori.
    rng = np.random.default_rng(11)
    omega = np.r_[0.0, 0.0, rng.uniform(0.01, 2000, 9)]
    zeta = np.r_[0.0, 0.5, rng.uniform(0, 2.5, 9)]
    force = rng.standard_normal((3, 11, 700))
    d0, v0 = rng.standard_normal((3, 11)), rng.standard_normal((3, 11))
    a = solve_uncoupled(omega, zeta, force, 1e-3, d0, v0, hold=hold, backend="numba")
    b = solve_uncoupled(omega, zeta, force, 1e-3, d0, v0, hold=hold, backend="numpy")
    for x, y in zip(a, b):
        assert np.abs(x - y).max() <= 1e-12 * np.abs(y).max()
        assert np.array_equal(x, y)


def test_shapes_defaults_and_single_step():
    d, v, a = solve_uncoupled([0.0, 10.0], [0.0, 0.1], np.ones((2, 1)), 0.01)
    assert d.shape == v.shape == a.shape == (2, 1)
    assert np.all(d == 0) and np.all(v == 0) and np.array_equal(a, np.ones((2, 1)))
    d, v, a = solve_uncoupled([1.0], [0.0], np.ones((4, 1, 5)), 0.01, d0=[2.0])  # broadcast
    assert d.shape == (4, 1, 5) and np.all(d[..., 0] == 2.0)
    d, v, a = solve_uncoupled([1.0], [0.0], np.ones((0, 1, 5)), 0.01)
    assert d.shape == (0, 1, 5)


@pytest.mark.parametrize("backend", BACKENDS)
def test_out_buffers_reused_and_identical(backend):
    rng = np.random.default_rng(8)
    omega, zeta = np.array([0.0, 3.0, 40.0]), np.array([0.0, 0.05, 1.0])
    force = rng.standard_normal((2, 3, 50))
    ref = solve_uncoupled(omega, zeta, force, 1e-2, backend=backend)
    bufs = tuple(np.full(force.shape, np.nan) for _ in range(3))
    got = solve_uncoupled(omega, zeta, force, 1e-2, backend=backend, out=bufs)
    for g, b, r in zip(got, bufs, ref):
        assert g is b and np.array_equal(g, r)


@pytest.mark.parametrize("bad", [
    "short", "dtype", "shape", "fortran", "alias",
])
def test_bad_out_raises(bad):
    force = np.zeros((3, 10))
    bufs = [np.empty((3, 10)) for _ in range(3)]
    if bad == "short":
        bufs = bufs[:2]
    elif bad == "dtype":
        bufs[1] = np.empty((3, 10), dtype=np.float32)
    elif bad == "shape":
        bufs[2] = np.empty((3, 11))
    elif bad == "fortran":
        bufs[0] = np.asfortranarray(np.empty((3, 10)))
    else:
        bufs[2] = bufs[0]
    with pytest.raises(ValueError, match="out"):
        solve_uncoupled([0.0, 1.0, 2.0], [0.0, 0.0, 0.0], force, 0.1, out=tuple(bufs))


# --- input validation -------------------------------------------------------------------

def good():
    return dict(omega=np.array([0.0, 5.0, 9.0]), zeta=np.array([0.0, 0.02, 0.05]),
                force=np.zeros((2, 3, 10)), dt=0.01, d0=np.zeros((2, 3)), v0=np.zeros((2, 3)))


def _set(kw, name, index, value):
    x = np.array(kw[name], dtype=float)
    x[index] = value
    kw[name] = x
    return kw


BAD = [
    ("force nan", lambda k: _set(k, "force", (1, 2, 7), np.nan), r"force.*index \(1, 2, 7\)"),
    ("force inf", lambda k: _set(k, "force", (0, 0, 0), np.inf), r"force.*finite"),
    ("d0 nan", lambda k: _set(k, "d0", (1, 1), np.nan), r"d0.*index \(1, 1\)"),
    ("v0 inf", lambda k: _set(k, "v0", (0, 2), -np.inf), r"v0.*index \(0, 2\)"),
    ("omega negative", lambda k: _set(k, "omega", 2, -1.0), r"omega.*>= 0.*index 2"),
    ("omega nan", lambda k: _set(k, "omega", 1, np.nan), r"omega.*finite.*index 1"),
    ("zeta negative", lambda k: _set(k, "zeta", 1, -0.01), r"zeta.*>= 0.*index 1"),
    ("zeta shape", lambda k: {**k, "zeta": np.zeros(2)}, r"zeta.*shape"),
    ("omega 2d", lambda k: {**k, "omega": np.zeros((3, 1))}, r"omega.*shape"),
    ("force modes", lambda k: {**k, "force": np.zeros((2, 4, 10))}, r"force.*shape"),
    ("force 1d", lambda k: {**k, "force": np.zeros(10)}, r"force.*shape"),
    ("force no steps", lambda k: {**k, "force": np.zeros((2, 3, 0))}, r"force.*shape"),
    ("d0 shape", lambda k: {**k, "d0": np.zeros((3, 3))}, r"d0.*shape"),
    ("v0 shape", lambda k: {**k, "v0": np.zeros(4)}, r"v0.*shape"),
    ("dt zero", lambda k: {**k, "dt": 0.0}, r"dt.*> 0"),
    ("dt negative", lambda k: {**k, "dt": -1e-3}, r"dt.*> 0"),
    ("dt nan", lambda k: {**k, "dt": np.nan}, r"dt.*finite"),
    ("dt inf", lambda k: {**k, "dt": np.inf}, r"dt.*finite"),
    ("dt text", lambda k: {**k, "dt": "fast"}, r"dt"),
]


@pytest.mark.parametrize("make, match", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_input_raises_value_error(make, match):
    with pytest.raises(ValueError, match=match):
        solve_uncoupled(**make(good()))


def test_bad_hold_and_backend():
    with pytest.raises(ValueError, match="hold"):
        solve_uncoupled(**good(), hold="linear")
    with pytest.raises(ValueError, match="backend"):
        solve_uncoupled(**good(), backend="cuda")
