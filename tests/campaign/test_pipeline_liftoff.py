"""The default liftoff campaign end to end, against independent calculations.

* Load paths (S66 Sec. 4.4.3): the boosters' offset-thrust couple goes into the thrust
  structure at Mass 57, the misalignment force to the gimbals (VehicleInfo gimbal nodes).
  The yaw response of a default case is checked against an independent solve: the full
  physical lateral model (every DOF, massless DOFs statically condensed, no modal
  truncation), integrated exactly for the piecewise-linear forcing by an augmented matrix
  exponential of the first-order system, launcher springs removed at the case's liftoff;
  the Sta 412 moment from the D'Alembert free body of everything forward of the cut (masses,
  stations and accelerations only: no load transformation matrix).
* Controlled release (S66 Fig. 4.13): the launcher force is continuous at the release, the
  vehicle's liftoff is its motion start, the unsymmetric-release moment follows the clamp
  force the longitudinal solve found.
"""

import csv
from pathlib import Path
from collections import defaultdict
from functools import lru_cache

import numpy as np
import pytest
import scipy.linalg as sla

from mcloads.campaign.config import load_config
from mcloads.campaign.events import build_context
from mcloads.campaign.events.liftoff import LATERAL_DOF_MAP
from mcloads.inputs.forcing import make_batch, make_case
from mcloads.models.library import get_vehicle, load_vehicle, vehicle_info
from mcloads.models.liftoff import solve_liftoff

G = 386.08858267716535  # [in/s^2]
CASE = 3


@lru_cache(maxsize=1)
def context():
    cfg = load_config(None)  # the embedded default campaign (campaign/examples/liftoff.toml)
    return cfg, build_context(cfg)


@lru_cache(maxsize=None)
def histories(case_id):
    _, ctx = context()
    hist, ext, events = ctx.run_case_histories(case_id)
    return hist, ext, {n: v for _, n, v in events}


def test_default_example_load_paths():
    cfg, ctx = context()
    info = vehicle_info(cfg.model.vehicle)
    lateral = set(load_vehicle(cfg.model.vehicle, axis="lateral", condition="pad").dof_names)
    eng = {e.name: e for e in ctx.spec.engines}
    for name in ("booster_1", "booster_2"):
        e = eng[name]
        assert e.node == info.engine_nodes["booster"] == "65"
        assert e.lateral_node == info.gimbal_nodes["booster"] == "64"
        assert e.moment_node == "57"  # S66 4.4.3: "Applying this moment at Mass 57"
        assert e.arm == 36.0
    assert eng["sustainer"].lateral_node == info.gimbal_nodes["sustainer"] == "52"
    for node in ("64", "57", "52"):
        assert {f"{node}:y", f"{node}:rz"} <= lateral
    c = make_case(ctx.spec, CASE)
    assert {"57:ry", "64:z", "52:z"} <= set(c.yaw.dof_names)
    assert not {"65:ry", "65:z"} & set(c.yaw.dof_names)


# -- independent lateral solve -------------------------------------------------------------

def _elements():
    path = get_vehicle("atlas-centaur-surveyor").path.parent / "atlas_centaur_surveyor_lateral_elements.csv"
    with path.open() as fh:
        return [(r["beginning_node"], r["ending_node"]) for r in csv.DictReader(fh)]


def forward_of_cut(node="21", aft="22", ground="71"):
    """Nodes of the free body on ``node``'s side of element node-aft (D'Alembert)."""
    adj = defaultdict(set)
    for a, b in _elements():
        if {a, b} == {node, aft} or ground in (a, b):
            continue
        adj[a].add(b)
        adj[b].add(a)
    seen, todo = {node}, [node]
    while todo:
        for m in adj[todo.pop()] - seen:
            seen.add(m)
            todo.append(m)
    assert aft not in seen
    return seen


def _foh_step(a_cont, b_cont, h):
    """Exact step of x' = A x + B u for u linear over [0, h]: x1 = P x0 + G0 u0 + G1 u1."""
    n, m = b_cont.shape
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n], big[:n, n:n + m] = a_cont * h, b_cont * h
    big[n:n + m, n + m:] = np.eye(m)
    e = sla.expm(big)
    p, g_u, g_du = e[:n, :n], e[:n, n:n + m], e[:n, n + m:]
    return p, g_u - g_du, g_du  # u(tau) = u0 + (u1 - u0) tau/h


def lateral_reference(case, t_lift, plane="yaw", zeta=0.01):
    """Physical yaw response: accelerations of the mass DOFs on the grid, and their names."""
    cfg, _ = context()
    pad = load_vehicle(cfg.model.vehicle, axis="lateral", condition="pad")
    free = load_vehicle(cfg.model.vehicle, axis="lateral", condition="free")
    names = list(pad.dof_names)
    m_diag = np.diag(np.asarray(pad.mass))
    im, i0 = np.flatnonzero(m_diag > 0), np.flatnonzero(m_diag == 0)
    mc = m_diag[im]
    t = case.yaw.t
    dt = t[1] - t[0]
    f = np.zeros((len(names), t.size))
    nf = getattr(case, plane)
    for j, dn in enumerate(nf.dof_names):  # the inputs' axes onto the beam (docs/liftoff.md)
        node, dof = dn.split(":")
        d2, sign = LATERAL_DOF_MAP[plane][dof]
        f[names.index(f"{node}:{d2}")] += sign * nf.values[j]
    systems = []
    for model in (pad, free):
        k = np.asarray(model.stiffness)
        tr = -np.linalg.solve(k[np.ix_(i0, i0)], k[np.ix_(i0, im)])  # massless DOFs follow
        kc = k[np.ix_(im, im)] + k[np.ix_(im, i0)] @ tr
        fc = f[im] + tr.T @ f[i0]
        w2, phi = sla.eigh(kc, np.diag(mc))  # damping: zeta on every elastic mode
        w = np.sqrt(np.clip(w2, 0.0, None))
        z = np.where(w > 1e-3, zeta, 0.0)
        cc = (mc[:, None] * phi) @ np.diag(2 * z * w) @ (phi.T * mc[None, :])
        n = im.size
        a_cont = np.block([[np.zeros((n, n)), np.eye(n)],
                           [-kc / mc[:, None], -cc / mc[:, None]]])
        b_cont = np.vstack([np.zeros((n, n)), np.diag(1 / mc)])
        systems.append((kc, cc, fc, a_cont, b_cont))
    n = im.size
    kc, cc, fc, a_c, b_c = systems[0]
    y = np.concatenate([np.linalg.solve(kc, fc[:, 0]), np.zeros(n)])  # static on the pad
    acc = np.zeros((n, t.size))
    k_lift = int(np.ceil(t_lift / dt))
    s = 0
    step = _foh_step(a_c, b_c, dt)
    for k in range(t.size):
        if k:
            kc, cc, fc, a_c, b_c = systems[s]
            if k == k_lift:  # pad to t_lift, then free to t_k: state continuous
                h = t_lift - (k - 1) * dt
                u_s = fc[:, k - 1] + (fc[:, k] - fc[:, k - 1]) * h / dt
                p, g0, g1 = _foh_step(a_c, b_c, h)
                y = p @ y + g0 @ fc[:, k - 1] + g1 @ u_s
                s = 1
                kc, cc, fc, a_c, b_c = systems[1]
                u_s = systems[1][2][:, k - 1] + (fc[:, k] - systems[1][2][:, k - 1]) * h / dt
                p, g0, g1 = _foh_step(a_c, b_c, dt - h)
                y = p @ y + g0 @ u_s + g1 @ fc[:, k]
                step = _foh_step(a_c, b_c, dt)
            else:
                p, g0, g1 = step
                y = p @ y + g0 @ fc[:, k - 1] + g1 @ fc[:, k]
        acc[:, k] = (fc[:, k] - cc @ y[n:] - kc @ y[:n]) / mc
    return acc, [names[i] for i in im], mc, pad.node_station


def _reference_loads(case_id):
    cfg, ctx = context()
    _, _, ev = histories(case_id)
    acc, dofs, mc, station = lateral_reference(make_case(ctx.spec, case_id), ev["liftoff"])
    # Sta 412 moment: D'Alembert on everything forward of the cut 21-22 (no applied loads
    # there): M = sum over the free body of -m y'' (s - 412) - I theta''
    body = forward_of_cut()
    m_ref = np.zeros(acc.shape[1])
    for j, dn in enumerate(dofs):
        node, dof = dn.split(":")
        if node in body:
            m_ref -= mc[j] * acc[j] * (station[node] - 412.0 if dof == "y" else 1.0)
    return acc[dofs.index("101:y")], m_ref


def _compare(hist, a_ref, m_ref):
    a_pipe = hist["A_101:yaw"].to_numpy()
    m_pipe = hist["M_21-22_at21:yaw"].to_numpy()
    sign = np.sign(m_ref @ m_pipe)  # the item's sign convention
    return (abs(np.abs(a_pipe).max() / np.abs(a_ref).max() - 1),
            np.abs(a_pipe - a_ref).max() / np.abs(a_ref).max(),
            abs(np.abs(m_pipe).max() / np.abs(m_ref).max() - 1),
            np.abs(m_pipe - sign * m_ref).max() / np.abs(m_ref).max())


def test_yaw_response_matches_an_independent_physical_solve(tmp_path):
    hist, _, _ = histories(CASE)
    a_ref, m_ref = _reference_loads(CASE)
    # the default "auto" set (48 lateral modes at 1 ms) converges on the full model
    a_pk, a_h, m_pk, m_h = _compare(hist, a_ref, m_ref)
    assert a_pk < 0.002 and a_h < 0.005
    assert m_pk < 0.01 and m_h < 0.04
    # S66's 15 lateral modes: the difference is the truncation, not the load path (measured
    # before the "auto" default: node 101 peak 0.1 %, history 2.8 %; Sta 412 peak 4.5 %
    # low, history 7.6 %)
    text = (Path(__file__).resolve().parents[2] / "campaign" / "examples" / "liftoff.toml"
            ).read_text().replace('lateral_modes = "auto"', "lateral_modes = 15", 1)
    assert "lateral_modes = 15" in text
    (tmp_path / "c.toml").write_text(text)
    hist15, _, _ = build_context(load_config(tmp_path / "c.toml")).run_case_histories(CASE)
    a_pk, a_h, m_pk, m_h = _compare(hist15, a_ref, m_ref)
    assert a_pk < 0.005 and a_h < 0.04
    assert 0.02 < m_pk < 0.06 and m_h < 0.09
    # the S66 Fig. 4.21 class (a couple at 57, not behind the actuator spring at 65):
    # ~1 g at the spacecraft, Sta 412 yaw moment ~1e5 lbf-in
    assert np.abs(a_ref).max() < 2 * G
    assert np.abs(m_ref).max() < 1e6


# -- controlled release ----------------------------------------------------------------------

@pytest.mark.parametrize("case_id", [3, 17, 53])
def test_launcher_force_continuous_at_release_and_liftoff_is_motion_start(case_id):
    cfg, ctx = context()
    hist, _, ev = histories(case_id)
    dt = cfg.time.dt
    assert ev["liftoff"] == pytest.approx(ev["motion_start"], abs=1e-12)
    assert ev["release"] < ev["liftoff"]
    f = hist["launcher_force"].to_numpy()
    k = int(np.ceil(ev["liftoff"] / dt - 1e-9))
    preload = float(make_batch(ctx.spec, [case_id]).preload[0])
    jump = abs(f[k] - f[k - 1])
    # the old switch to the static preload stepped by up to 35 % of it; now the change
    # over the release step is that of a neighbouring step (bounce + bleed, < 1 %)
    assert jump < 0.01 * preload
    assert jump < 3 * np.abs(np.diff(f[k - 20:k - 1])).max() + 0.002 * preload


def test_unsymmetric_release_moment_follows_the_solved_clamp_force():
    cfg, ctx = context()
    forcing = make_batch(ctx.spec, [CASE, 17])
    ax = ctx.axial
    f_ax = ctx._physical_forces(ax, forcing.dofs["axial"], forcing.values["axial"], {})
    res = solve_liftoff(ax.sets["pad"], ax.sets["free"], ax.mass, ax.contact, f_ax, cfg.time.dt,
                        d0=ctx._static_state(ax, f_ax), hold_until=forcing.clamp_until,
                        hold_release=forcing.holddown_shape)
    values = ctx._release_moments(forcing, res)
    j = forcing.dofs["pitch"].index("70:rz")
    ratio = -res.release_force / forcing.preload
    assert np.all(np.abs(ratio - 1) > 1e-3)  # the bounce at release moves it off the static
    np.testing.assert_allclose(values["pitch"][:, j], forcing.values["pitch"][:, j]
                               * ratio[:, None], rtol=1e-12, atol=1e-9)


def test_distinct_rows_bitwise_first_occurrence():
    from mcloads.campaign.events.liftoff import distinct_rows
    from mcloads.models.recovery import DisplacementLTM

    a = np.array([[1.0, 2.0], [3.0, 4.0], [1.0, 2.0], [0.0, 1.0], [-0.0, 1.0], [3.0, 4.0]])
    b = a.copy()
    b[5, 0] = 3.0 + 1e-15  # differs on the other set: a distinct row
    keep, index = distinct_rows([DisplacementLTM(a), DisplacementLTM(b, np.zeros(6))])
    assert keep.tolist() == [0, 1, 3, 4, 5]  # 0.0 and -0.0 are not the same bits
    assert index.tolist() == [0, 1, 0, 2, 3, 4]
    np.testing.assert_array_equal(a[keep][index], a)


def test_distinct_load_rows_change_extrema_by_round_off_only(monkeypatch):
    """Each distinct load row is recovered once (liftoff.distinct_rows); against every row
    recovered on its own the extrema agree to round-off of the item's peak and every time
    of an extreme is the same; items sharing a row get the same bits."""
    from mcloads.campaign.events import liftoff as pipeline

    cfg, ctx = context()
    ids = [0, 1, 2]
    forcing = make_batch(ctx.spec, ids)
    frames, _ = ctx._solve_and_recover(ids, forcing, {"solve": 0.0, "recovery": 0.0})
    lean = pd_concat(frames)
    assert ctx.lateral.load_index is not None
    assert int(ctx.lateral.load_index.max()) + 1 < len(ctx.lateral.load_items)  # fewer rows

    def every_row(ltms):
        n = ltms[0].n_out
        return np.arange(n), np.arange(n)
    monkeypatch.setattr(pipeline, "distinct_rows", every_row)
    ctx_all = build_context(cfg)
    frames, _ = ctx_all._solve_and_recover(ids, forcing, {"solve": 0.0, "recovery": 0.0})
    full = pd_concat(frames)
    assert (lean.item.values == full.item.values).all()
    peak = np.maximum(np.abs(full["max"].values), np.abs(full["min"].values))
    for col in ("max", "min"):
        assert np.all(np.abs(lean[col].values - full[col].values) <= 1e-15 * peak)
    for col in ("t_max", "t_min"):
        np.testing.assert_array_equal(lean[col].values, full[col].values)
    # items of one distinct row: the same bits
    lat = ctx.lateral
    names = np.asarray(lat.load_items)
    groups = defaultdict(list)
    for name, row in zip(names, lat.load_index):
        groups[int(row)].append(name + ":yaw")
    sel = lean[lean.case_id == 0].set_index("item")
    shared = [g for g in groups.values() if len(g) > 1]
    assert shared
    for g in shared:
        assert (sel.loc[g, "max"].values == sel.loc[g[0], "max"]).all()


def pd_concat(frames):
    import pandas as pd

    return pd.concat(frames, ignore_index=True).sort_values(["case_id", "item"],
                                                            kind="mergesort").reset_index(drop=True)


def test_shipped_context_leaves_the_physical_models_and_gives_the_same_bits():
    """What a worker receives (the pickled context): the pad model reduced to its DOFs and
    static flexibility, no physical LTM (n_items x n_dof) and no free model; its batches,
    solved axis by axis on one shared workspace batch after batch, give the bits of a
    fresh context's."""
    import pickle

    import pandas as pd

    from mcloads.campaign.events.liftoff import PadStatics

    cfg, ctx = context()
    shipped = pickle.loads(pickle.dumps(ctx))
    for axm, mine in ((shipped.axial, ctx.axial), (shipped.lateral, ctx.lateral)):
        assert isinstance(axm.pad, PadStatics) and axm.free is None
        assert not hasattr(axm.pad, "ltm_d")
        np.testing.assert_array_equal(axm.pad.flex_f, mine.pad.flex_f)
        assert axm.dof_index("12:" + ("x" if axm.axis == "longitudinal" else "y")) == \
            mine.dof_index("12:" + ("x" if mine.axis == "longitudinal" else "y"))
    batches = ([0, 1, 2], [5], [3, 4, 6, 7])
    for ids in batches + batches[:1]:  # the workspace grows, shrinks and is reused
        a = shipped.run_batch(ids)
        b = build_context(cfg).run_batch(ids)
        for kind in ("extrema", "events"):
            pd.testing.assert_frame_equal(a._frame(kind), b._frame(kind))


def test_batches_of_one_context_in_two_threads_give_their_own_bits():
    """A worker with two threads (``dask worker --nthreads 2``) runs two batches of one
    context at the same time: each thread solves in its own workspace, so both batches
    give the bits they give alone (a shared workspace mixed the two batches' arrays), and
    a finished thread's workspace is freed with it."""
    import gc
    import threading
    import weakref

    import pandas as pd

    cfg, _ = context()
    shipped = pickle_round_trip(build_context(cfg))
    batches = ([0, 1, 2], [3, 4, 5])  # the same size: the same workspace arrays
    alone = [build_context(cfg).run_batch(ids) for ids in batches]
    start, got, errors, used = threading.Barrier(2), {}, [], []

    def run(k):
        try:
            start.wait()
            for _ in range(3):  # again and again, while the other thread solves
                got[k] = shipped.run_batch(list(batches[k]))
            used.append(weakref.ref(shipped.workspace()))
        except Exception as exc:  # pragma: no cover - reported below
            errors.append(exc)
    threads = [threading.Thread(target=run, args=(k,)) for k in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    for k in range(2):
        for kind in ("extrema", "events"):
            pd.testing.assert_frame_equal(got[k]._frame(kind), alone[k]._frame(kind))
    gc.collect()
    assert len(used) == 2 and all(w() is None for w in used)  # a thread's arrays go with it


def pickle_round_trip(obj):
    import pickle

    return pickle.loads(pickle.dumps(obj))


def test_streamed_lateral_free_round_gives_the_same_extrema(monkeypatch):
    """A lateral free-set round above ``STREAM_ABOVE`` bytes is streamed into the recovery
    (a Nastran-size case never holds its histories whole): made to stream on the default
    campaign, a batch's extrema, events and kept interface histories are the same bits."""
    import pandas as pd

    from mcloads.campaign.events import liftoff as pipeline
    from mcloads.models import liftoff as lo

    cfg, _ = context()
    ids = [0, 3, 4]
    whole = build_context(cfg).run_batch(ids)
    streamed_segments = []
    real = lo._stream_round

    def spy(ctx, s, idx, cases, segments):
        real(ctx, s, idx, cases, segments)
        streamed_segments.extend(g for g in segments if g.stream is not None)
    monkeypatch.setattr(lo, "_stream_round", spy)
    monkeypatch.setattr(pipeline, "STREAM_ABOVE", 0)
    ctx = build_context(cfg)
    streamed = ctx.run_batch(ids)
    assert len(streamed_segments) == 2 * len(ids)  # pitch and yaw of every case
    for kind in ("extrema", "events"):
        pd.testing.assert_frame_equal(whole._frame(kind), streamed._frame(kind))
    hist, ext, _ = ctx.run_case_histories(3)  # every item's history from the stream
    ref_hist, ref_ext, _ = histories(3)
    pd.testing.assert_frame_equal(hist, ref_hist)
    pd.testing.assert_frame_equal(ext, ref_ext)


def test_rerun_keeps_only_the_wanted_histories_with_the_same_bits():
    """``run_case_histories(keep=)`` (the report's governing reruns) forms only the
    histories a rerun writes (an item and its parts, loads, accelerations, derived
    interface items, either plane): the same columns and bits as selecting them from every
    item's histories, and the same extrema."""
    import pandas as pd

    from mcloads.campaign.rerun import history_filter, select_histories

    _, ctx = context()
    full, ext, _ = histories(3)
    units = ctx.extrema_units()
    lat, ax = ctx.lateral, ctx.axial
    listed = (lat.load_items[5] + ":yaw", lat.load_items[-1] + ":pitch",
              ax.load_items[2], ax.accel_items[0], lat.accel_items[1] + ":yaw",
              ctx.derived_items[1], ctx.derived_items[-1], "no_such_item")
    lean, lean_ext, _ = ctx.run_case_histories(3, keep=history_filter(listed))
    want, missing = select_histories(full, units, listed)
    assert missing == ("no_such_item",)
    assert len(lean.columns) < 0.1 * len(full.columns)
    pd.testing.assert_frame_equal(select_histories(lean, units, listed)[0], want)
    pd.testing.assert_frame_equal(lean_ext, ext)
