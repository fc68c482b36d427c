"""Streamed load recovery: exact extrema, chunk and batch invariance, MA versus MD (seed 001)."""

import numpy as np
import pytest
import scipy.linalg

from mcloads.models import recovery as rc

# Chunk widths of the brief: single steps, a prime not dividing anything, the default, and
# wider than the whole case (one chunk).
N_STEPS = 300
CHUNKS = (1, 7, 1024, N_STEPS + 5)


def _same(a: rc.Extrema, b: rc.Extrema) -> bool:
    keys = ("max", "min", "t_max", "t_min")
    return all(np.array_equal(getattr(a, k), getattr(b, k)) for k in keys)


def _reference_extrema(hist: np.ndarray, t: np.ndarray) -> rc.Extrema:
    """One reduction over the full history; argmax/argmin give the first occurrence."""
    return rc.Extrema(hist.max(axis=2), hist.min(axis=2),
                      t[hist.argmax(axis=2)], t[hist.argmin(axis=2)])


@pytest.fixture
def modal_case():
    """Random modal responses of 3 cases; magnitudes of order 1."""
    rng = np.random.default_rng(20240601)
    n_cases, n_modes, n_forced, n_out = 3, 8, 4, 23
    t = np.linspace(0.0, 1.5, N_STEPS)
    q, qd, qdd = (rng.standard_normal((n_cases, n_modes, N_STEPS)) for _ in range(3))
    return dict(
        t=t, q=q, qd=qd, qdd=qdd, f=rng.standard_normal((n_cases, n_forced, N_STEPS)),
        ltm_md=rng.standard_normal((n_out, n_modes)), ltm_f=rng.standard_normal((n_out, n_forced)),
        ltm_q=rng.standard_normal((n_out, n_modes)), zeta=np.full(n_modes, 0.02),
        omega=np.linspace(0.0, 60.0, n_modes), l0=rng.standard_normal(n_out),
    )


def _md(c, **kw):
    return rc.recover_mode_displacement(c["ltm_md"], c["q"], c["t"], l0=c["l0"], **kw)


def _ma(c, **kw):
    return rc.recover_mode_acceleration(
        c["ltm_f"], c["ltm_q"], c["f"], c["qd"], c["qdd"], c["t"],
        zeta=c["zeta"], omega=c["omega"], l0=c["l0"], **kw,
    )


# --- the accumulator on its own ------------------------------------------------------


@pytest.mark.parametrize("chunk", CHUNKS)
def test_accumulator_equals_full_history_reduction_exactly(chunk):
    rng = np.random.default_rng(7)
    # small integers: many exact ties, so "first occurrence" is exercised across chunk edges
    loads = rng.integers(-4, 5, size=(2, 9, N_STEPS)).astype(float)
    t = np.linspace(0.0, 3.0, N_STEPS)
    acc = rc.ExtremaAccumulator(2, 9)
    for s in range(0, N_STEPS, chunk):
        acc.update(loads[:, :, s : s + chunk], t[s : s + chunk])
    assert acc.n_steps == N_STEPS
    assert _same(acc.result(), _reference_extrema(loads, t))


def test_accumulator_rejects_time_going_back_and_empty_result():
    acc = rc.ExtremaAccumulator(1, 2)
    with pytest.raises(ValueError, match="ExtremaAccumulator.result"):
        acc.result()
    acc.update(np.zeros((1, 2, 3)), [0.0, 0.1, 0.2])
    with pytest.raises(ValueError, match="^t_chunk: expected times >="):
        acc.update(np.zeros((1, 2, 2)), [0.1, 0.3])
    with pytest.raises(ValueError, match="^loads_chunk: expected shape"):
        acc.update(np.zeros((1, 3, 2)), [0.3, 0.4])
    bad = np.zeros((1, 2, 2))
    bad[0, 1, 1] = np.nan
    with pytest.raises(ValueError, match="^loads_chunk: expected finite"):
        acc.update(bad, [0.3, 0.4])


# --- streamed recovery: exactness and invariance ------------------------------------


@pytest.mark.parametrize("method", [_md, _ma])
def test_streamed_extrema_equal_full_history_and_do_not_depend_on_chunk(modal_case, method):
    n_out = modal_case["ltm_q"].shape[0]
    runs = [method(modal_case, chunk_steps=c, history_items=range(n_out)) for c in CHUNKS]
    for r in runs:
        # extrema equal one reduction over the full history of the same loads, exactly
        assert _same(r.total, _reference_extrema(r.histories, modal_case["t"]))
        assert _same(r.total, runs[0].total)  # bitwise, whatever the chunk width
        assert np.array_equal(r.histories, runs[0].histories)


@pytest.mark.parametrize("method", [_md, _ma])
def test_many_blocks_and_slabs_do_not_depend_on_chunk(modal_case, method, monkeypatch):
    """Small blocks (64 steps) and slabs (5 rows of 23, tail 3): several per chunk and case."""
    monkeypatch.setattr(rc, "BLOCK_STEPS", 64)
    monkeypatch.setattr(rc, "SLAB_ROWS", 5)
    runs = [method(modal_case, chunk_steps=c, history_items=range(23)) for c in CHUNKS]
    for r in runs:
        assert _same(r.total, _reference_extrema(r.histories, modal_case["t"]))
        assert _same(r.total, runs[0].total)
        assert np.array_equal(r.histories, runs[0].histories)


def test_full_size_blocks_and_slabs_do_not_depend_on_chunk():
    """The real BLOCK_STEPS and SLAB_ROWS, with more steps and rows than one of each."""
    rng = np.random.default_rng(5)
    n_out, n_steps = rc.SLAB_ROWS + 37, rc.BLOCK_STEPS + 300
    ltm, q = rng.standard_normal((n_out, 6)), rng.standard_normal((2, 6, n_steps))
    t = np.linspace(0.0, 1.0, n_steps)
    runs = [rc.recover_mode_displacement(ltm, q, t, chunk_steps=c, history_items=[0, n_out - 1])
            for c in (13, 1000, n_steps)]
    for r in runs[1:]:
        assert _same(r.total, runs[0].total)
        assert np.array_equal(r.histories, runs[0].histories)


def test_new_ltm_object_per_chunk_gives_the_same_bits(modal_case):
    """A fresh LTM object per chunk ends a block per chunk (zero padded): same bits."""
    c = modal_case
    rec = rc.LoadRecovery(3, 23, history_items=range(23))
    for s in range(0, N_STEPS, 7):
        ltms = rc.DisplacementLTM(c["ltm_md"], c["l0"])
        rec.update(ltms, c["t"][s : s + 7], q=c["q"][:, :, s : s + 7])
    r = rec.result()
    ref = _md(c, history_items=range(23))
    assert _same(r.total, ref.total)
    assert np.array_equal(r.histories, ref.histories)


def test_histories_match_a_plain_matmul(modal_case):
    c = modal_case
    md = _md(c, history_items=range(c["ltm_md"].shape[0]))
    ref = np.matmul(c["ltm_md"], c["q"]) + c["l0"][:, None]
    # same sums in another BLAS kernel: equal to a few ulps of the largest term
    np.testing.assert_allclose(md.histories, ref, rtol=0, atol=1e-13 * np.abs(ref).max())
    ma = _ma(c, history_items=range(c["ltm_q"].shape[0]))
    q_eff = c["qdd"] + 2 * c["zeta"][:, None] * c["omega"][:, None] * c["qd"]
    ref = np.matmul(c["ltm_f"], c["f"]) + c["l0"][:, None] + np.matmul(c["ltm_q"], q_eff)
    np.testing.assert_allclose(ma.histories, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


@pytest.mark.parametrize("method", [_md, _ma])
def test_batch_of_cases_equals_one_by_one_bitwise(modal_case, method):
    batch = method(modal_case, chunk_steps=100, history_items=[0, 5])
    for i in range(modal_case["q"].shape[0]):
        one = dict(modal_case, **{k: modal_case[k][i : i + 1] for k in ("q", "qd", "qdd", "f")})
        r = method(one, chunk_steps=100, history_items=[0, 5])
        for k in ("max", "min", "t_max", "t_min"):
            assert np.array_equal(getattr(r.total, k)[0], getattr(batch.total, k)[i])
        assert np.array_equal(r.histories[0], batch.histories[i])


def test_history_subset_equals_rows_of_the_full_recovery(modal_case):
    items = [17, 0, 4, 4]
    full = _ma(modal_case, history_items=range(23))
    sub = _ma(modal_case, history_items=items, chunk_steps=64)
    assert sub.histories.shape == (3, 4, N_STEPS)
    assert np.array_equal(sub.history_items, items)
    assert np.array_equal(sub.histories, full.histories[:, items])


def test_pseudostatic_plus_dynamic_is_the_total_exactly(modal_case):
    r = _ma(modal_case, parts=True, history_items=range(23), chunk_steps=33)
    assert np.array_equal(r.histories_pseudostatic + r.histories_dynamic, r.histories)
    t = modal_case["t"]
    assert _same(r.pseudostatic, _reference_extrema(r.histories_pseudostatic, t))
    assert _same(r.dynamic, _reference_extrema(r.histories_dynamic, t))
    # l0 belongs to the pseudostatic part (Eq 8), and asking for parts changes no bit of the total
    ref = np.matmul(modal_case["ltm_f"], modal_case["f"]) + modal_case["l0"][:, None]
    np.testing.assert_allclose(r.histories_pseudostatic, ref, rtol=0,
                               atol=1e-13 * np.abs(ref).max())
    assert _same(r.total, _ma(modal_case).total)


def test_acceleration_outputs_are_mode_rows_times_qdd(modal_case):
    c = modal_case
    r = rc.recover_accelerations(c["ltm_md"], c["qdd"], c["t"], history_items=[1, 2])
    ref = np.matmul(c["ltm_md"][[1, 2]], c["qdd"])
    np.testing.assert_allclose(r.histories, ref, rtol=0, atol=1e-13 * np.abs(ref).max())


def test_segments_with_different_mode_sets(modal_case):
    """Pad modes (6) before release, free modes (8) after; the release time is repeated."""
    c = modal_case
    rng = np.random.default_rng(3)
    n_out, k = 23, 120
    pad = rc.DisplacementLTM(rng.standard_normal((n_out, 6)))
    free = rc.DisplacementLTM(c["ltm_md"], c["l0"])
    q_pad = rng.standard_normal((3, 6, k + 1))
    t_pad = c["t"][: k + 1]
    t_free = c["t"][k:]
    q_free = c["q"][:, :, k:]

    def run(chunk):
        rec = rc.LoadRecovery(3, n_out, history_items=range(n_out))
        for ltms, q, t in ((pad, q_pad, t_pad), (free, q_free, t_free)):
            for s in range(0, t.size, chunk):
                rec.update(ltms, t[s : s + chunk], q=q[:, :, s : s + chunk])
        return rec.result()

    runs = [run(ch) for ch in (1, 50, 1000)]
    t_all = np.concatenate([t_pad, t_free])
    for r in runs:
        assert r.histories.shape == (3, n_out, t_all.size)
        assert _same(r.total, _reference_extrema(r.histories, t_all))
        assert _same(r.total, runs[0].total)
    with pytest.raises(ValueError, match="^ltms: expected n_out=23"):
        rc.LoadRecovery(3, n_out).update(rc.DisplacementLTM(np.ones((5, 6))), t_pad, q=q_pad)


# --- mode acceleration versus mode displacement on an FE-like system ------------------


@pytest.fixture(scope="module")
def fe_system():
    """Random 14-DOF SPD K, diagonal M, full eigen-solution (mass-orthonormal phi).

    K = Q diag(k_i) Q' with Q random orthogonal and k_i spread over three decades, so the
    frequencies spread as in an FE model (a shifted A A' would cluster them).

    Forced at 3 DOFs by two harmonics well below the first mode (a maneuvering-like, mostly
    quasi-static load); q, q', q'' are the exact steady state of each modal equation
    q'' + 2 zeta omega q' + omega^2 q = phi_f' f, so both methods see an exact response.
    """
    rng = np.random.default_rng(11)
    n_dof, n_out = 14, 6
    basis = np.linalg.qr(rng.standard_normal((n_dof, n_dof)))[0]
    k = (basis * np.logspace(0.0, 3.0, n_dof)) @ basis.T
    k = 0.5 * (k + k.T)
    m = np.diag(rng.uniform(0.5, 2.0, n_dof))
    lam, phi = scipy.linalg.eigh(k, m)  # phi' M phi = I
    omega, zeta = np.sqrt(lam), np.full(n_dof, 0.03)
    forced = np.array([2, 7, 11])
    ltmd = rng.standard_normal((n_out, n_dof))
    t = np.linspace(0.0, 60.0, 800)  # about two periods of the slower harmonic
    w = np.array([0.15, 0.4]) * omega[0]  # forcing circular frequencies [rad/s]
    amp = rng.standard_normal((2, forced.size)) + 1j * rng.standard_normal((2, forced.size))
    e = np.exp(1j * w[:, None] * t)  # (2, n_steps)
    f = np.real(amp.T @ e)  # (n_forced, n_steps)
    p = phi[forced].T @ amp.T  # modal force amplitudes (n_modes, 2)
    h = 1.0 / (omega[:, None] ** 2 - w**2 + 2j * zeta[:, None] * omega[:, None] * w)
    q = np.real((h * p) @ e)
    qd = np.real((1j * w * h * p) @ e)
    qdd = np.real((-(w**2) * h * p) @ e)
    return dict(k=k, phi=phi, omega=omega, zeta=zeta, forced=forced, ltmd=ltmd, t=t,
                f=f[None], q=q[None], qd=qd[None], qdd=qdd[None])


def _md_fe(s, n):
    ltm_md = s["ltmd"] @ s["phi"][:, :n]
    return rc.recover_mode_displacement(ltm_md, s["q"][:, :n], s["t"], history_items=range(6))


def _ma_fe(s, n):
    ltm_f = (s["ltmd"] @ np.linalg.inv(s["k"]))[:, s["forced"]]  # exact flexibility, Eq 3
    ltm_q = -s["ltmd"] @ s["phi"][:, :n] / s["omega"][:n] ** 2  # Eq 7
    return rc.recover_mode_acceleration(
        ltm_f, ltm_q, s["f"], s["qd"][:, :n], s["qdd"][:, :n], s["t"],
        zeta=s["zeta"][:n], omega=s["omega"][:n], history_items=range(6),
    )


def test_mode_acceleration_with_all_modes_equals_mode_displacement(fe_system):
    md, ma = _md_fe(fe_system, 14), _ma_fe(fe_system, 14)
    scale = np.abs(md.histories).max()
    # identical in exact arithmetic; the difference is rounding of K^-1 and of phi
    assert np.abs(ma.histories - md.histories).max() <= 1e-10 * scale
    np.testing.assert_allclose(ma.total.max, md.total.max, rtol=0, atol=1e-10 * scale)


def test_mode_acceleration_converges_faster_under_truncation(fe_system):
    ref = _md_fe(fe_system, 14).histories
    err_md = np.abs(_md_fe(fe_system, 3).histories - ref).max()
    err_ma = np.abs(_ma_fe(fe_system, 3).histories - ref).max()
    # measured with this seed: err_md = 0.21 max|l|, err_ma = 0.0045 max|l| (ratio ~ 46)
    assert err_md > 0.1 * np.abs(ref).max()
    assert err_ma < 0.05 * err_md


# --- bad input ------------------------------------------------------------------------


def _with(c, **kw):
    return dict(c, **kw)


@pytest.mark.parametrize(
    "change, name",
    [
        (lambda c: _with(c, q=c["q"][:, :-1]), "q"),
        (lambda c: _with(c, q=c["q"][0]), "q"),
        (lambda c: _with(c, t=c["t"][:-1]), "q"),  # q no longer matches n_steps
        (lambda c: _with(c, t=c["t"][::-1].copy()), "t"),
        (lambda c: _with(c, l0=c["l0"][:-1]), "l0"),
        (lambda c: _with(c, ltm_md=np.where(np.eye(23, 8) > 0, np.nan, c["ltm_md"])), "ltm_md"),
        (lambda c: _with(c, q=np.where(c["q"] > 2.5, np.nan, c["q"])), "q"),
        (lambda c: _with(c, t=np.r_[c["t"][:-1], np.inf]), "t"),
    ],
)
def test_mode_displacement_bad_input_names_the_argument(modal_case, change, name):
    with pytest.raises(ValueError, match=f"^{name}: expected"):
        _md(change(modal_case))


@pytest.mark.parametrize(
    "change, name",
    [
        (lambda c: _with(c, f=c["f"][:, :-1]), "f"),
        (lambda c: _with(c, qd=c["qd"][:-1]), "qd"),
        (lambda c: _with(c, qdd=np.where(c["qdd"] > 2.5, np.nan, c["qdd"])), "qdd"),
        (lambda c: _with(c, ltm_q=c["ltm_q"][:-1]), "ltm_q"),
        (lambda c: _with(c, zeta=c["zeta"][:-1]), "zeta"),
        (lambda c: _with(c, omega=-c["omega"]), "omega"),
        (lambda c: _with(c, f=np.where(c["f"] > 2.5, np.nan, c["f"])), "f"),
    ],
)
def test_mode_acceleration_bad_input_names_the_argument(modal_case, change, name):
    with pytest.raises(ValueError, match=f"^{name}: expected"):
        _ma(change(modal_case))


def test_bad_options_name_the_argument(modal_case):
    with pytest.raises(ValueError, match="^chunk_steps: expected"):
        _md(modal_case, chunk_steps=0)
    with pytest.raises(ValueError, match="^history_items: expected indices"):
        _md(modal_case, history_items=[23])
    with pytest.raises(ValueError, match="^history_items: expected a 1-D"):
        _md(modal_case, history_items=[0.5])
    rec = rc.LoadRecovery(3, 23, parts=True)
    with pytest.raises(ValueError, match="^ltms: expected an AccelerationLTM"):
        rec.update(rc.DisplacementLTM(modal_case["ltm_md"]), modal_case["t"], q=modal_case["q"])
    rec = rc.LoadRecovery(3, 23)
    with pytest.raises(ValueError, match="^qd: expected an array"):
        ltms = rc.AccelerationLTM(modal_case["ltm_f"], modal_case["ltm_q"], modal_case["zeta"],
                                  modal_case["omega"])
        rec.update(ltms, modal_case["t"], f=modal_case["f"], qdd=modal_case["qdd"])


def _segments(rng, n_out, n_modes, lengths):
    """Alternating LTM sets (a new object per segment, as pad/free) and their responses."""
    out = []
    for j, n in enumerate(lengths):
        ltm = rng.standard_normal((n_out, n_modes)) * 10.0 ** rng.integers(-3, 4, (n_out, 1))
        l0 = rng.standard_normal(n_out) if j % 2 else None
        out.append((rc.DisplacementLTM(ltm, l0), rng.standard_normal((n_modes, n))))
    return out


@pytest.mark.parametrize("n_out, lengths", [(7, [5, 1, 30]), (300, [1500, 700, 2049]),
                                            (40, [1024, 1023, 1025])])
def test_case_extrema_equal_load_recovery_bitwise(n_out, lengths):
    """The lean one-case recovery (block filler, fused extrema kernel) gives the bits of
    LoadRecovery fed the same segments: extrema, times of extrema and kept histories,
    over segments shorter and longer than a block and more than one slab of rows."""
    rng = np.random.default_rng(5)
    segs = _segments(rng, n_out, 6, lengths)
    t = np.arange(sum(lengths)) * 1e-3
    items = [0, n_out - 1, n_out // 2]
    ref = rc.LoadRecovery(1, n_out, history_items=items)
    lean = rc.CaseExtrema(n_out, history_items=items)
    k = 0
    for ltm, z in segs:
        ts = t[k:k + z.shape[1]]
        ref.update(ltm, ts, q=z[None])

        def fill(dst, k0, k1, z=z):
            dst[...] = z[:, k0:k1]
        lean.segment(ltm, ts, fill)
        k += z.shape[1]
    a, b = ref.result(), lean.result()
    for key in ("max", "min", "t_max", "t_min"):
        np.testing.assert_array_equal(getattr(a.total, key), getattr(b, key))
    np.testing.assert_array_equal(a.histories[0], lean.histories())


def test_case_extrema_ties_keep_the_first_time_like_load_recovery():
    """Values repeated within and across blocks and segments (integer loads): the first
    occurrence's time, as LoadRecovery's fold (only a strictly larger value replaces)."""
    rng = np.random.default_rng(9)
    n_out, lengths = 9, [700, 1500, 40]
    t = np.arange(sum(lengths)) * 1e-3
    ref, lean, k = rc.LoadRecovery(1, n_out), rc.CaseExtrema(n_out), 0
    for n in lengths:
        ltm = rc.DisplacementLTM(rng.integers(-2, 3, (n_out, 4)).astype(float),
                                 rng.integers(-3, 4, n_out).astype(float))
        z = rng.integers(-1, 2, (4, n)).astype(float)
        ref.update(ltm, t[k:k + n], q=z[None])
        lean.segment(ltm, t[k:k + n], lambda dst, k0, k1, z=z: dst.__setitem__(..., z[:, k0:k1]))
        k += n
    a, b = ref.result().total, lean.result()
    assert len(np.unique(a.max)) < n_out  # ties indeed
    for key in ("max", "min", "t_max", "t_min"):
        np.testing.assert_array_equal(getattr(a, key), getattr(b, key))


@pytest.mark.parametrize("rigid", [None, [1], [0, 3]])
def test_fill_mode_acceleration_has_the_bits_of_numpy(rigid):
    """The compiled block filler against forming ``[f ; a + 2 zeta omega v ; d[rigid]]``
    with numpy's element operations (views of larger arrays, as the campaign passes)."""
    rng = np.random.default_rng(11)
    f, d, v, a = (rng.standard_normal((n, 3000))[:, 500:1524] for n in (5, 7, 7, 7))
    tzo = rng.uniform(0.01, 9.0, (7, 1))
    want = np.concatenate([f, tzo * v + a] + ([] if rigid is None else [d[rigid]]))
    got = np.full((want.shape[0] + 2, 1024), np.nan)[:want.shape[0]]
    rc.fill_mode_acceleration(got, f, v, a, tzo, d, rigid)
    np.testing.assert_array_equal(got, want)


def test_add_row_offsets_has_the_bits_of_numpy():
    """The compiled ``x += l0[:, None]`` of the hot loop on a strided view (a slab of the
    block buffer), with signed zeros, subnormals, infinities and NaN among the values."""
    rng = np.random.default_rng(12)
    buf = rng.standard_normal((300, 1024)) * 10.0 ** rng.integers(-300, 300, (300, 1024))
    buf[0, :4] = [0.0, -0.0, np.inf, np.nan]
    buf[1, :3] = [5e-324, -5e-324, 1e308]
    l0 = np.concatenate([[-0.0, 0.0, 1e308], rng.standard_normal(297)])
    before = buf.copy()
    x, want = buf[:290, :832], buf[:290, :832].copy()
    want += l0[:290, None]
    rc.add_row_offsets(x, l0[:290])
    np.testing.assert_array_equal(x, want)
    assert np.array_equal(np.signbit(x), np.signbit(want))
    np.testing.assert_array_equal(buf[:, 832:], before[:, 832:])  # the rest untouched
    np.testing.assert_array_equal(buf[290:], before[290:])
    with pytest.raises(rc.InputError, match="l0"):
        rc.add_row_offsets(x, l0)


def test_add_outer_has_the_bits_of_numpy():
    """The compiled ``x += r[:, None] * h[None, :]`` of the liftoff holddown force: a
    rounded product then a rounded sum, no FMA (values chosen so that a fused
    multiply-add would round differently), on a strided view."""
    rng = np.random.default_rng(13)
    buf = rng.standard_normal((50, 3501))
    r, h = rng.standard_normal(48), rng.standard_normal(2600) * 1e3
    r[0], h[0] = 1.0 + 2.0**-30, 1.0 - 2.0**-30  # fma(r, h, -1) != r*h - 1
    buf[0, 901] = -1.0
    before = buf.copy()
    x = buf[:48, 901:]
    want = x + r[:, None] * h[None, :]
    rc.add_outer(x, r, h)
    np.testing.assert_array_equal(x, want)
    assert x[0, 0] == 0.0  # the product rounds to 1 first; a fused one gives -2^-60
    np.testing.assert_array_equal(buf[:, :901], before[:, :901])
    np.testing.assert_array_equal(buf[48:], before[48:])
    with pytest.raises(rc.InputError, match="add_outer"):
        rc.add_outer(x, r[:3], h)


def test_case_extrema_parts_equal_load_recovery_bitwise():
    rng = np.random.default_rng(6)
    n_out, n_f, n_m, n = 5, 3, 4, 2500
    ltms = [rc.AccelerationLTM(rng.standard_normal((n_out, n_f)), rng.standard_normal((n_out, n_m)),
                               np.full(n_m, 0.02), rng.uniform(1, 50, n_m),
                               rng.standard_normal(n_out)) for _ in range(2)]
    t = np.arange(n) * 1e-3
    f, qd, qdd = (rng.standard_normal((r, n)) for r in (n_f, n_m, n_m))
    ref = rc.LoadRecovery(1, n_out, parts=True)
    lean = rc.CaseExtrema(n_out, parts=True)
    for ltm, sl in zip(ltms, (slice(0, 900), slice(900, n))):
        ref.update(ltm, t[sl], f=f[None, :, sl], qd=qd[None, :, sl], qdd=qdd[None, :, sl])
        lean.parts_segment(ltm, t[sl], f[:, sl], qd[:, sl], qdd[:, sl])
    # the campaign's form: the parts read the rows [f ; q'' + 2 zeta omega q'] of the
    # one-product block of the totals
    totals = rc.CaseExtrema(n_out)
    shared = rc.CaseExtrema(n_out, parts=True)
    for ltm, sl in zip(ltms, (slice(0, 900), slice(900, n))):
        z = np.concatenate([f[:, sl], qdd[:, sl] + ltm.two_zeta_omega * qd[:, sl]])
        one = rc.DisplacementLTM(np.hstack([ltm.ltm_f, ltm.ltm_q]), ltm.l0)
        totals.segment(one, t[sl], lambda dst, k0, k1, z=z: dst.__setitem__(..., z[:, k0:k1]),
                       parts=(ltm, shared))
    a = ref.result()
    for part in ("pseudostatic", "dynamic"):
        for key in ("max", "min", "t_max", "t_min"):
            np.testing.assert_array_equal(getattr(getattr(a, part), key),
                                          getattr(lean.result(part), key))
            np.testing.assert_array_equal(getattr(getattr(a, part), key),
                                          getattr(shared.result(part), key))


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_case_extrema_rejects_non_finite_loads():
    ltm = rc.DisplacementLTM(np.eye(3))
    for bad in (np.nan, np.inf, -np.inf):
        z = np.ones((3, 50))
        z[1, 7] = bad
        rec = rc.CaseExtrema(3)
        with pytest.raises(rc.InputError, match="finite"):
            rec.segment(ltm, np.arange(50.0), lambda dst, k0, k1, z=z: dst.__setitem__(..., z[:, k0:k1]))


def _openblas_cores() -> set:
    import ctypes

    from mcloads.models.blas import _loaded_openblas

    cores = set()
    for path, _, _ in _loaded_openblas():
        lib = ctypes.CDLL(path)
        for name in ("scipy_openblas_get_corename64_", "scipy_openblas_get_corename",
                     "openblas_get_corename64_", "openblas_get_corename"):
            fn = getattr(lib, name, None)
            if fn is not None:
                fn.restype = ctypes.c_char_p
                cores.add(fn().decode())
                break
    return cores


@pytest.mark.parametrize("m", [1, 5, 16, 17, 333, 1000, 1023])
def test_tail_block_width_gives_the_bits_of_a_full_block(m):
    """A segment's last block is a product of its length rounded up to TAIL_STEPS, not of
    BLOCK_STEPS. With the campaign's one BLAS thread, OpenBLAS's Haswell kernels give the
    columns it shares with a full-width product the same bits: the property under which
    this change kept every bit of the shipped examples (benchmarks/example_hashes.py).
    Other kernels may differ in the last bits; the invariance over batches and chunking
    holds by construction either way (the width depends on the segment length only)."""
    from mcloads.models.blas import blas_threads

    cores = _openblas_cores()
    if cores != {"Haswell"}:
        pytest.skip(f"measured on OpenBLAS Haswell kernels; this process has {sorted(cores)}")
    rng = np.random.default_rng(m)
    with blas_threads(1):
        for rows, k in ((221, 22), (256, 53), (109, 53), (69, 48), (2, 3)):
            a, b = rng.standard_normal((rows, k)), np.zeros((k, rc.BLOCK_STEPS))
            b[:, :m] = rng.standard_normal((k, m))
            w = rc._block_width(m)
            assert w % rc.TAIL_STEPS == 0 and m <= w <= rc.BLOCK_STEPS
            np.testing.assert_array_equal((a @ b)[:, :m],
                                          (a @ np.ascontiguousarray(b[:, :w]))[:, :m])
