"""Vehicle library: Atlas/Centaur/Surveyor (a vehicle folder) against S66 (seed 000) Table 4.5."""

import numpy as np
import pandas as pd
import pytest

from mcloads.models.modes import mode_table
from mcloads.models.errors import InputError
from mcloads.models.library import get_vehicle, list_vehicles, load_vehicle, vehicle_info
from mcloads.models.units import IN_LBF_S

VEHICLE = "atlas-centaur-surveyor"


def _csv(name, **kw):
    """A data file of the embedded vehicle folder, as shipped."""
    return pd.read_csv(get_vehicle(VEHICLE).path.parent / name, **kw)

# seed 000 Table 4.5 (lateral modes, thrust buildup on the launcher): mode -> (Mg [lb-s^2/in], f [cps])
SEED_TABLE_4_5 = {
    1: (63.12, 0.315), 2: (0.9614, 0.553), 3: (36.05, 0.668), 4: (21.86, 0.675), 5: (10.36, 0.750),
    6: (28.26, 1.85), 7: (19.07, 4.51), 8: (8.666, 6.93), 9: (6.572, 7.70), 10: (0.2075, 8.44),
    11: (7.264, 9.13), 12: (8.944, 10.12), 13: (2.079, 11.88), 14: (8.995, 13.91), 15: (0.07172, 16.83),
}


@pytest.fixture(scope="module")
def pad():
    return load_vehicle(VEHICLE, "lateral", "pad")


@pytest.fixture(scope="module")
def pad_table(pad):
    return mode_table(pad)


def test_shipped_table_4_5_matches_the_seed():
    t = get_vehicle(VEHICLE).reference_table("table_4_5")
    for r in t.itertuples():
        assert (r.generalized_mass_lb_s2_per_in, r.frequency_cps) == SEED_TABLE_4_5[r.mode_no]


@pytest.mark.parametrize("mode", range(2, 16))
def test_table_4_5_frequency_per_mode(pad, mode):
    # Table 4.5 prints 3-4 significant figures; the Table 4.3/4.4 data carry OCR
    # uncertainty (README: a careful reconstruction gave 2.2 % worst, on mode 6) -> 2.5 %
    f_ref = SEED_TABLE_4_5[mode][1]
    assert pad.frequencies_hz[mode - 1] == pytest.approx(f_ref, rel=0.025)


def test_table_4_5_mean_frequency_error(pad):
    err = [abs(pad.frequencies_hz[n - 1] / SEED_TABLE_4_5[n][1] - 1) for n in range(2, 16)]
    assert np.mean(err) < 0.005
    assert max(err) == pytest.approx(err[4], abs=0)  # worst is mode 6 (first bending), as documented


def test_mode_1_open_discrepancy(pad):
    # Mode 1 (launcher rocking) comes out ~0.41 Hz vs 0.315 printed. No launcher spring values
    # reproduce both its frequency and its Mg (data README): documented, deliberately not tuned.
    assert pad.frequencies_hz[0] == pytest.approx(0.408, abs=0.005)


@pytest.mark.xfail(strict=True, reason="open discrepancy: Table 4.5 mode 1 = 0.315 cps, model 0.41 Hz")
def test_mode_1_matches_table_4_5(pad):
    assert pad.frequencies_hz[0] == pytest.approx(SEED_TABLE_4_5[1][1], rel=0.025)


@pytest.mark.parametrize("mode", [2, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15])
def test_table_4_5_generalized_mass(pad_table, mode):
    # Mg of shapes scaled to unit max lateral displacement (the report's convention).
    # Modes 3-4 (near-degenerate Atlas slosh pair 0.668/0.675 cps, whose mixing is
    # sensitive), 5 (+9 %) and 1 (open discrepancy) are left out.
    assert pad_table.generalized_mass[mode - 1] == pytest.approx(SEED_TABLE_4_5[mode][0], rel=0.03)


@pytest.mark.parametrize("mode,label", [
    (1, "launcher rocking"), (2, "LH2 slosh"), (5, "Centaur LO2 slosh"), (9, "sustainer engine"),
    (10, "spacecraft"), (12, "booster engines"), (15, "spacecraft"),
])
def test_mode_descriptions(pad_table, mode, label):
    # seed 000 README mode identification: 0.553 LH2 slosh, 7.70 sustainer, 8.44/16.83 spacecraft,
    # 10.12 booster engines
    assert pad_table.description[mode - 1].startswith(label)


def test_corrections_recorded_in_the_data():
    n = _csv("atlas_centaur_surveyor_nodes.csv", dtype={"node": str}).set_index("node")
    assert n.loc["65", "weight_hundreds_lb_printed"] == 1846.0
    assert n.loc["65", "weight_hundreds_lb"] == 18.46
    for node, inertia in (("53", 884400.0), ("61", 28000.0), ("65", 1707288.0)):
        assert n.loc[node, "moment_of_inertia_lb_in2"] == inertia
        assert np.isnan(n.loc[node, "moment_of_inertia_lb_in2_printed"])
        assert len(n.loc[node, "correction"]) > 20
    u = _csv("atlas_centaur_surveyor_unplaced_inertias.csv", dtype=str)
    assert u.set_index("moment_of_inertia_lb_in2").loc["884400", "placed_at_node"] == "53"


def test_masses_and_total_weight(pad):
    g = IN_LBF_S.gravity
    assert g == pytest.approx(386.0886, abs=1e-4)
    m = np.diag(pad.mass)
    assert m[pad.dof_index("65", "y")] == pytest.approx(1846.0 / g, rel=1e-14)
    assert m[pad.dof_index("65", "rz")] == pytest.approx(1707288.0 / g, rel=1e-14)
    total = m[pad.translation_rows()].sum() * g
    assert total == pytest.approx(300984.0 + 1846.0, abs=1.0)  # data README: 300,984 lb without node 65


def test_free_lateral_has_exactly_two_rigid_modes():
    free = load_vehicle(VEHICLE, "lateral", "free")
    assert free.rigid.sum() == 2 and np.all(free.frequencies_hz[:2] == 0.0)
    assert "F_70-71" not in free.output_names and "F_70-71" in load_vehicle(VEHICLE).output_names
    t = mode_table(free)
    assert t.description[0].startswith("rigid translation") and t.description[1].startswith("rigid pitch")
    assert t.generalized_mass[0] == pytest.approx(np.diag(free.mass)[free.translation_rows()].sum())


def test_longitudinal_models_partly_illustrative():
    pad, free = (load_vehicle(VEHICLE, "longitudinal", c) for c in ("pad", "free"))
    assert pad.dof_names[0].endswith(":x") and all(d.endswith(":x") for d in pad.dof_names)
    # calibrated to S66 Table 4.2 (tests/models/test_longitudinal_table_4_2.py); the booster
    # section, thrust ties and launcher are ASSUMED, so the liftoff models stay flagged
    assert "calibrated to S66 Table 4.2" in pad.notes and "ILLUSTRATIVE" in pad.notes
    assert free.notes == pad.notes
    assert not pad.rigid.any() and free.rigid.sum() == 1
    assert 2.0 < pad.frequencies_hz[0] < 6.0  # pad bounce "a few Hz" (launcher 1.0e6 lbf/in)
    desc = mode_table(pad).description
    assert desc[0].startswith("launcher bounce") and all(d.endswith("[illustrative]") for d in desc)
    # same total mass as the lateral model (slosh masses merged into nodes 80-83)
    lat = load_vehicle(VEHICLE)
    assert np.trace(pad.mass) == pytest.approx(np.diag(lat.mass)[lat.translation_rows()].sum(), rel=1e-13)
    assert all(p.startswith("P_") or p[0] in "AD" for p in pad.output_names)


def test_longitudinal_ea_follows_documented_rule():
    lat = _csv("atlas_centaur_surveyor_lateral_elements.csv", dtype={"beginning_node": str, "ending_node": str})
    lon = _csv("atlas_centaur_surveyor_longitudinal_elements.csv", dtype={"n1": str, "n2": str})
    assert "illustrative" not in lon.columns  # replaced by `assumed` (1) / calibrated (0)
    assert set(lon.assumed) == {0, 1} and ((lon.assumed == 1) == (lon.factor == 1.0)).all()
    beams = lat[lat.type == "B"].reset_index(drop=True)
    bars = lon[lon.type == "BAR"].reset_index(drop=True)
    assert len(beams) == len(bars)
    for b, a in zip(beams.itertuples(), bars.itertuples()):
        r = 30.0 if b.beginning_node in {"101", "102", "103", "104", "110"} else 60.0
        # EA = factor x 2 EI / R^2 (factor 1 where assumed, make_longitudinal.py)
        assert a.ea1_lbf == pytest.approx(a.factor * 2 * b.EI_begin_or_spring_constant / r**2, rel=1e-12)
        assert a.ea2_lbf == pytest.approx(a.factor * 2 * b.EI_end_lb_in2 / r**2, rel=1e-12)
    assert dict(lon.groupby("section").factor.first()[["spacecraft", "centaur_aft", "atlas", "sustainer"]]) == {
        "spacecraft": 0.8601, "centaur_aft": 1.661, "atlas": 0.9731, "sustainer": 0.945}


def test_vehicle_info_roles_exist_in_the_models():
    info = vehicle_info(VEHICLE)
    lat = load_vehicle(VEHICLE)
    assert info.engine_nodes == {"booster": "65", "sustainer": "53"}
    assert info.gimbal_nodes == {"booster": "64", "sustainer": "52"}
    assert info.launcher_node == "70" and lat.node_station["70"] == 1190.0
    for itf in info.interfaces.values():
        assert lat.node_station[itf.node] == itf.station_in
        assert f"M_{itf.element_aft}_at{itf.node}" in lat.output_names
    for node in (*info.engine_nodes.values(), *info.gimbal_nodes.values(), info.launcher_node):
        lat.dof_index(node, "y")
        load_vehicle(VEHICLE, "longitudinal").dof_index(node, "x")


def test_load_vehicle_options_and_bad_choices():
    assert list_vehicles() == [VEHICLE]
    m = load_vehicle(VEHICLE, n_modes=15, damping=np.linspace(0.01, 0.03, 15))
    assert m.n_modes == 15 and m.damping[-1] == pytest.approx(0.03)
    with pytest.raises(InputError, match="atlas-centaur-surveyor"):
        load_vehicle("saturn-v")
    with pytest.raises(InputError, match="lateral.*longitudinal"):
        load_vehicle(VEHICLE, axis="torsion")
    with pytest.raises(InputError, match="pad.*free"):
        load_vehicle(VEHICLE, condition="orbit")
    with pytest.raises(InputError, match="damping"):
        load_vehicle(VEHICLE, n_modes=3, damping=[0.01, 0.02])


def test_library_modes_do_not_depend_on_blas_threads():
    # The cached models are built with one BLAS thread whatever the environment says, so a
    # campaign's client, its workers and a resumed run in a new process share their bits.
    import hashlib
    import os
    import subprocess
    import sys

    # every float array of every model and its lazy LTMs (flex_f and ltm_f, products,
    # differ with two threads when they are not pinned)
    code = ("import dataclasses, hashlib, numpy as np\n"
            "from mcloads.models.library import load_vehicle\n"
            "h = hashlib.sha256()\n"
            "for c in ('pad', 'free', 'flight'):\n"
            "    for n in (None, 15):\n"
            "        m = load_vehicle('atlas-centaur-surveyor', condition=c, n_modes=n)\n"
            "        for f in dataclasses.fields(m):\n"
            "            v = getattr(m, f.name)\n"
            "            if isinstance(v, np.ndarray) and v.dtype.kind == 'f':\n"
            "                h.update(np.ascontiguousarray(v).tobytes())\n"
            "        for v in (m.ltm_f, m.ltm_md, m.ltm_q):  # lazy LTM products\n"
            "            h.update(np.ascontiguousarray(v).tobytes())\n"
            "print(h.hexdigest())")
    digests = set()
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
        out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, check=True)
        digests.add(out.stdout.strip())
    assert len(digests) == 1
    assert hashlib.sha256(b"").hexdigest() not in digests


def test_roles_come_from_the_vehicle_file():
    info = vehicle_info(VEHICLE)
    b, s = info.engines["booster"], info.engines["sustainer"]
    assert (b.node, b.gimbal, b.moment_node, b.arm, b.thrust) == ("65", "64", "57", 36.0, 352900.0)
    assert (s.node, s.gimbal, s.moment_node, s.arm, s.thrust) == ("53", "52", "53", 0.0, 72176.0)
    assert info.payload_nodes == info.node_groups["spacecraft"] == ("101", "102", "103", "104", "110")
    assert info.aero_nodes[:3] == ("1", "2", "3") and len(info.aero_nodes) == 46
    lon = _csv("atlas_centaur_surveyor_longitudinal_elements.csv", dtype={"n1": str, "n2": str})
    launcher = lon[(lon.n1 == "70") & (lon.n2 == "71")]
    assert info.launcher.contact_stiffness == float(launcher.k_lbf_per_in.iloc[0]) == 1.0e6
    assert info.source == f"library:{VEHICLE}" and info.conditions == ("pad", "free", "flight")


def test_flight_weights_file_is_the_generator_output():
    import subprocess
    import sys

    script = get_vehicle(VEHICLE).path.parent / "make_flight_weights.py"
    assert subprocess.run([sys.executable, str(script), "--check"]).returncode == 0


def test_flight_condition_against_table_5_1_and_5_3():
    v = get_vehicle(VEHICLE)
    fl = v.model("lateral", "flight")
    assert fl.condition == "flight" and fl.rigid.sum() == 2
    # ASSUMED burn-down tuned so that elastic mode 5 (first bending) is Table 5.1's 2.47 cps
    t51 = v.reference_table("table_5_1")
    assert t51.frequency_cps[4] == 2.47
    assert fl.frequencies_hz[2 + 4] == pytest.approx(2.47, abs=0.005)
    weight = np.diag(fl.mass)[fl.translation_rows()].sum() * IN_LBF_S.gravity
    assert weight == pytest.approx(235000.0, rel=0.01)  # Table 5.1 vehicle weight
    z = v.flight_damping("flight", fl.n_modes, fl.rigid)
    pct = v.reference_table("table_5_3").damping_percent_critical.to_numpy(float) / 100.0
    assert np.all(z[:2] == 0.0) and np.array_equal(z[2:17], pct) and np.all(z[17:] == pct[-1])


def test_pickled_model_leaves_out_derived_matrices_and_rebuilds_the_same_bits():
    """A campaign ships its models to the workers: the cached derived LTMs (n_out x n_dof
    each at Nastran size) stay behind and are rebuilt on demand, bit for bit."""
    import pickle

    from mcloads.models.library import load_vehicle

    model = load_vehicle("atlas-centaur-surveyor", axis="lateral", condition="pad")
    derived = {k: np.array(getattr(model, k)) for k in model._DERIVED}  # cached now
    assert all(k in model.__dict__ for k in model._DERIVED)
    copy = pickle.loads(pickle.dumps(model))
    assert not any(k in copy.__dict__ for k in model._DERIVED)
    with_derived = len(pickle.dumps(dict(model.__dict__)))  # what the default state was
    assert len(pickle.dumps(model)) <= with_derived - sum(a.nbytes for a in derived.values())
    for k, a in derived.items():
        np.testing.assert_array_equal(getattr(copy, k), a)
