"""Vehicle files (docs/vehicle.md): a tiny stick vehicle against closed forms, the embedded
vehicle through its folder, and a corpus of bad folders (one defect each)."""

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import mcloads.models
from mcloads.models.errors import InputError
from mcloads.models.library import get_vehicle, is_vehicle_path, list_vehicles, load_vehicle, vehicle_info
from mcloads.models.units import M_N_S
from mcloads.models.vehicle import check_vehicle, read_vehicle

LIBRARY = "atlas-centaur-surveyor"

# -- a tiny stick vehicle: uniform cantilever G-2-1 (root G grounded), m-N-s ---------------
A = 2.0  # node spacing [m]
EI = 1.0e7  # [N m^2]
EA = 5.0e8  # [N]
M1, M2 = 100.0, 200.0  # tip and mid masses [kg]
J2 = 50.0  # rotary inertia at the mid node [kg m^2]

TOML = """format = 1
name = "tiny"
description = "3-node cantilever"
units = "m-N-s"
notes = "test vehicle"

[stick]
grounded = ["G"]

[stick.nodes]
file = "nodes.csv"

[stick.lateral]
file = "lateral.csv"

[stick.longitudinal]
file = "axial.csv"

[conditions.flight]
base = "free"
axes = ["lateral"]
weights = "flight_weights.csv"
damping = "flight_damping.csv"

[roles.launcher]
node = "2"
ground = "G"
contact_stiffness = 1.0e6

[roles.engines.main]
node = "2"
gimbal = "2"
moment_node = "1"
arm = 0.5
thrust = 1000.0

[roles.interfaces.stage]
node = "1"
element = "1-2"
station = 0.0
radius = 0.5
label = "tip"

[roles]
payload_nodes = ["1"]
aero_nodes = ["1", "2"]

[roles.node_groups]
payload = ["1"]
base = ["2", "G"]
"""
NODES = f"node,station,mass,inertia,note\n1,0.0,{M1},,tip\n2,{A},{M2},{J2},mid\nG,{2 * A},0.0,,ground\n"
LATERAL = f"type,n1,n2,ei1,ei2,kag1,kag2,k\nbeam,1,2,{EI},{EI},,,\nbeam,2,G,{EI},{EI},,,\n"
AXIAL = f"type,n1,n2,ea1,ea2,k\nbar,1,2,{EA},{EA},\nbar,2,G,{EA},{EA},\n"
FLIGHT_W = f"node,weight\n1,{50.0 * M_N_S.gravity!r}\n"
FLIGHT_D = "mode,damping_percent_critical\n1,2.0\n2,3.0\n"
FILES = {"vehicle.toml": TOML, "nodes.csv": NODES, "lateral.csv": LATERAL, "axial.csv": AXIAL,
         "flight_weights.csv": FLIGHT_W, "flight_damping.csv": FLIGHT_D}


def write_vehicle(folder: Path, **edits) -> Path:
    """Write the tiny vehicle; ``edits``: file key (``nodes_csv``) -> (old, new) replacement
    or a full new text."""
    folder.mkdir(parents=True, exist_ok=True)
    for name, text in FILES.items():
        key = name.replace(".", "_")
        if key in edits:
            e = edits[key]
            if e is None:
                continue
            if isinstance(e, tuple):
                assert e[0] in text, e[0]
                text = text.replace(*e)
            else:
                text = e
        (folder / name).write_text(text)
    return folder / "vehicle.toml"


def _two_dof_frequencies(f, m):
    """Closed-form eigenfrequencies [Hz] of x = F M x'' (2 DOF, flexibility F), ascending."""
    a = np.asarray(f) @ np.diag(m)
    tr, det = np.trace(a), np.linalg.det(a)
    lam = np.array([(tr + np.sqrt(tr**2 - 4 * det)) / 2, (tr - np.sqrt(tr**2 - 4 * det)) / 2])
    return np.sqrt(1.0 / lam) / (2 * np.pi)


def _cantilever_flexibility():
    """Uniform Euler-Bernoulli cantilever (root G), on (y tip 1, y mid 2, rotation mid 2)
    from the textbook tip-load, mid-load and mid-moment deflection formulas (s from the
    root): y(s) = P s^2 (3L - s) / 6EI, ... (exact for cubic beam elements)."""
    a = A
    return np.array([[8 * a**3 / 3, 5 * a**3 / 6, 3 * a**2 / 2],
                     [5 * a**3 / 6, a**3 / 3, a**2 / 2],
                     [3 * a**2 / 2, a**2 / 2, a]]) / EI


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return write_vehicle(tmp_path_factory.mktemp("tiny") / "tiny")


def test_pad_lateral_matches_cantilever_flexibility(tiny):
    # masses M1 at the tip, M2 and J2 at mid span: omega^2 = 1 / eig(F M)
    lam = np.sort(np.linalg.eigvals(_cantilever_flexibility() @ np.diag([M1, M2, J2])).real)[::-1]
    ref = np.sqrt(1.0 / lam) / (2 * np.pi)
    m = load_vehicle(tiny, "lateral", "pad")
    assert m.n_modes == 3 and not m.rigid.any()
    assert m.frequencies_hz == pytest.approx(ref, rel=1e-10)
    assert m.units == "m-N-s" and m.name == "tiny lateral pad"
    # without the rotary inertia: the 2-DOF closed form on (tip, mid)
    f2 = A**3 / EI * np.array([[8 / 3, 5 / 6], [5 / 6, 1 / 3]])
    g = np.linalg.inv(_cantilever_flexibility())  # stiffness on the 3 DOFs, rotation condensed:
    k2 = g[:2, :2] - np.outer(g[:2, 2], g[2, :2]) / g[2, 2]
    assert np.linalg.inv(k2) == pytest.approx(f2, rel=1e-12)


def test_pad_and_free_longitudinal_match_spring_mass_closed_forms(tiny):
    k = EA / A  # each bar
    ref = _two_dof_frequencies(np.linalg.inv([[k, -k], [-k, 2 * k]]), [M1, M2])
    pad = load_vehicle(tiny, "longitudinal", "pad")
    assert pad.frequencies_hz == pytest.approx(ref, rel=1e-10)
    free = load_vehicle(tiny, "longitudinal", "free")  # bar 2-G removed: 1 rigid + 1 elastic
    w2 = k * (1 / M1 + 1 / M2)
    assert free.rigid.tolist() == [True, False]
    assert free.frequencies_hz[1] == pytest.approx(np.sqrt(w2) / (2 * np.pi), rel=1e-10)


def test_flight_condition_masses_damping_and_roles(tiny):
    v = read_vehicle(tiny)
    fl = v.model("lateral", "flight")
    assert fl.condition == "flight" and fl.rigid.sum() == 2
    assert fl.mass[fl.dof_index("1", "y"), fl.dof_index("1", "y")] == pytest.approx(50.0, rel=1e-15)
    assert v.model("lateral", "free").mass[0, 0] == M1
    z = v.flight_damping("flight", 4, [True, True, False, False])
    assert z.tolist() == [0.0, 0.0, 0.02, 0.03]
    assert v.flight_damping("pad", 2, [False, False]) is None
    assert v.damping_label("flight") == "flight_damping.csv" and v.damping_label("pad") is None
    assert get_vehicle(LIBRARY).damping_label("flight") == "S66 Table 5.3"
    assert v.static_complete("lateral", "pad")
    with pytest.raises(InputError, match="flight.*lateral"):
        v.model("longitudinal", "flight")
    info = v.info
    assert info.axes == ("lateral", "longitudinal") and info.conditions == ("pad", "free", "flight")
    assert info.engines["main"].moment_node == "1" and info.engines["main"].curves == "default"
    assert info.engine_nodes == {"main": "2"} and info.launcher.contact_stiffness == 1.0e6
    assert info.interfaces["stage"].station_in == 0.0 and info.notes == "test vehicle"
    assert info.source == str(tiny) and v.files[0] == tiny and len(v.files) == 6
    assert f"M_1-2_at1" in v.model("lateral", "pad").output_names
    assert v.node_groups("longitudinal") == {"payload": ("1",), "base": ("2", "G")}


def test_cache_follows_the_files(tmp_path):
    path = write_vehicle(tmp_path / "v")
    v1 = get_vehicle(path)
    assert get_vehicle(tmp_path / "v") is v1  # folder or file, same vehicle
    f1 = load_vehicle(path).frequencies_hz[0]
    (tmp_path / "v" / "nodes.csv").write_text(NODES.replace(f"1,0.0,{M1}", f"1,0.0,{4 * M1}"))
    v2 = get_vehicle(path)
    assert v2 is not v1 and v2.digest != v1.digest
    assert load_vehicle(path).frequencies_hz[0] < f1


def test_is_vehicle_path_and_unknown_name():
    assert is_vehicle_path("my.toml") and is_vehicle_path("dir/v") and is_vehicle_path(Path("v"))
    assert not is_vehicle_path(LIBRARY)
    with pytest.raises(InputError, match="atlas-centaur-surveyor"):
        get_vehicle("saturn-v")


# -- the embedded vehicle through its folder ------------------------------------------------
def _same_model(a, b):
    for k in ("frequencies_hz", "damping", "rigid", "phi", "ltm_d", "flex_f", "mass", "stiffness"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    assert (a.dof_names, a.outputs, a.node_groups, a.notes, a.condition, a.name) == \
        (b.dof_names, b.outputs, b.node_groups, b.notes, b.condition, b.name)


def test_embedded_folder_by_path_equals_library_name(tmp_path):
    lib = get_vehicle(LIBRARY)
    assert list_vehicles() == [LIBRARY] and lib.info.source == f"library:{LIBRARY}"
    copy = tmp_path / "copy"
    shutil.copytree(lib.path.parent, copy)
    by_path = get_vehicle(str(copy / "vehicle.toml"))
    assert by_path.digest == lib.digest  # names relative to the folder, bytes identical
    for axis, cond in (("lateral", "pad"), ("lateral", "flight"), ("longitudinal", "free")):
        _same_model(load_vehicle(LIBRARY, axis, cond), load_vehicle(copy, axis, cond))
    a, b = vehicle_info(LIBRARY), vehicle_info(copy)
    assert a.source != b.source
    fields = [f for f in vars(a) if f != "source"]
    assert [getattr(a, f) for f in fields] == [getattr(b, f) for f in fields]
    assert check_vehicle(copy / "vehicle.toml") == []


# -- bad vehicle folders: one defect, one line naming the file and row/key ----------------
BAD = {
    "missing file": ({"vehicle_toml": ('file = "nodes.csv"', 'file = "nodez.csv"')},
                     r"vehicle\.toml: \[stick\.nodes\] file.*nodez\.csv"),
    "missing column": ({"nodes_csv": ("node,station,mass", "node,stn,mass")},
                       r"nodes\.csv line 1: expected a column 'station'"),
    "NaN cell": ({"lateral_csv": (f"beam,2,G,{EI}", "beam,2,G,nan")}, r"lateral\.csv line 3 ei1.*finite"),
    "non-numeric cell": ({"nodes_csv": (f"2,{A},{M2}", f"2,{A},heavy")}, r"nodes\.csv line 3 mass.*'heavy'"),
    "negative mass": ({"nodes_csv": (f"2,{A},{M2}", f"2,{A},-{M2}")}, r"nodes\.csv line 3 mass.*>= 0"),
    "zero stiffness": ({"axial_csv": (f"bar,1,2,{EA},{EA}", f"bar,1,2,0.0,{EA}")}, r"axial\.csv line 2 ea1.*> 0"),
    "duplicate node": ({"nodes_csv": (NODES, NODES + "2,9.0,1.0,,again\n")},
                       r"nodes\.csv line 5 node.*each node once.*'2'.*also on line 3"),
    "unknown element node": ({"lateral_csv": ("beam,2,G", "beam,2,H")}, r"lateral\.csv line 3 n2.*'H'"),
    "role node missing": ({"vehicle_toml": ('gimbal = "2"', 'gimbal = "9"')},
                          r"\[roles\.engines\.main\] gimbal: expected a node of the lateral and longitudinal models, found '9'"),
    "interface element": ({"vehicle_toml": ('element = "1-2"', 'element = "1-3"')},
                          r"\[roles\.interfaces\.stage\] element.*'1-3'"),
    "interface node": ({"vehicle_toml": ('node = "1"\nelement', 'node = "G"\nelement')},
                       r"\[roles\.interfaces\.stage\] node: expected an end of element 1-2"),
    "units missing": ({"vehicle_toml": ('units = "m-N-s"\n', "")}, r"vehicle\.toml: units.*missing key"),
    "units unknown": ({"vehicle_toml": ('units = "m-N-s"', 'units = "furlong"')},
                      r"vehicle\.toml: units: expected a unit system.*'furlong'"),
    "condition axis": ({"vehicle_toml": ('axes = ["lateral"]', 'axes = ["torsion"]')},
                       r"\[conditions\.flight\] axes.*'torsion'"),
    "unknown key": ({"vehicle_toml": ("[roles.launcher]\n", "[roles.launcher]\nheight = 3\n")},
                    r"\[roles\.launcher\] height.*unknown key"),
    "table for a string": ({"vehicle_toml": ('name = "tiny"', 'name = { a = 1 }')},
                           r"vehicle\.toml: name: expected a non-empty string"),
    "list for a number": ({"vehicle_toml": ("arm = 0.5", "arm = [0.5]")}, r"\[roles\.engines\.main\] arm"),
    "bad element type": ({"axial_csv": ("bar,2,G", "rod,2,G")}, r"axial\.csv line 3 type.*'rod'"),
    "blank cell": ({"nodes_csv": (f"1,0.0,{M1}", f"1,,{M1}")}, r"nodes\.csv line 2 station.*blank"),
    "unconnected mass": ({"nodes_csv": (NODES, NODES + "9,1.0,5.0,,loose\n")},
                         r"nodes\.csv line 5: expected a node with mass connected"),
    "floating group": ({"nodes_csv": (NODES, NODES + f"3,{3 * A},5.0,,loose\n4,{4 * A},5.0,,loose\n"),
                        "axial_csv": (AXIAL, AXIAL + f"bar,3,4,{EA},{EA},\n"),
                        "lateral_csv": (LATERAL, LATERAL + f"beam,3,4,{EI},{EI},,,\n")},
                       r"nodes\.csv line 5: expected every node with mass of the lateral model joined "
                       r"to the rest.*'nodes 3, 4'.*free mechanism", 2),  # one line per axis
    "weights node": ({"flight_weights_csv": ("\n1,", "\n7,")}, r"flight_weights\.csv line 2 node.*'7'"),
    "launcher ground not grounded": ({"vehicle_toml": ('ground = "G"', 'ground = "1"')},
                                     r"\[roles\.launcher\] ground.*grounded"),
    "format": ({"vehicle_toml": ("format = 1", "format = 2")}, r"vehicle\.toml: format.*version 1"),
    "toml syntax": ({"vehicle_toml": ('name = "tiny"', 'name = "tiny')}, r"vehicle\.toml: expected a valid"),
    "kag one end": ({"lateral_csv": (f"beam,1,2,{EI},{EI},,,", f"beam,1,2,{EI},{EI},1e9,,")},
                    r"lateral\.csv line 2 kag2.*both ends"),
    "same station": ({"nodes_csv": (f"2,{A},", f"2,0.0,")}, r"lateral\.csv line 2 n2.*different stations",
                     2),  # element 1-2 of both files: one line each
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_vehicle_gives_one_line_naming_file_and_row_or_key(tmp_path, case):
    edits, pattern, *count = BAD[case]
    path = write_vehicle(tmp_path / "bad", **edits)
    problems = check_vehicle(path)
    assert len(problems) == (count[0] if count else 1), problems
    assert all("\n" not in s and str(tmp_path) in s for s in problems)
    assert re.search(pattern, problems[0]), problems[0]
    with pytest.raises(InputError) as err:
        read_vehicle(path)
    assert str(err.value) == "\n".join(problems)


def test_every_problem_is_listed_at_once(tmp_path):
    path = write_vehicle(tmp_path / "bad", nodes_csv=NODES.replace(f"{M2}", "x"),
                         axial_csv=AXIAL.replace("bar,2,G", "rod,2,G"),
                         vehicle_toml=TOML.replace('gimbal = "2"', 'gimbal = "9"'))
    with pytest.raises(InputError) as err:
        read_vehicle(path)
    lines = str(err.value).splitlines()
    assert len(lines) == 3  # mass cell, element type, gimbal (missing on both axes: one line)
    assert "nodes.csv line 3 mass" in lines[0] and "axial.csv line 3 type" in lines[1]


def test_model_level_problem_is_reported_by_check(tmp_path):
    # a massless mid node with the tip beam only -> free lateral: fine; here the bar 1-2 is
    # removed so tip node 1 is held by nothing axially: caught before any solve
    path = write_vehicle(tmp_path / "bad", axial_csv=AXIAL.replace(f"bar,1,2,{EA},{EA},\n", ""))
    problems = check_vehicle(path)
    assert len(problems) == 1 and "nodes.csv line 2" in problems[0] and "longitudinal" in problems[0]


# -- no vehicle constants in models/ (the lead extends this to the other packages) ---------
def test_no_vehicle_constants_in_models():
    root = Path(mcloads.models.__file__).parent
    vehicle_dirs = [p.parent for p in (root / "library").glob("*/vehicle.toml")]
    assert vehicle_dirs
    node_tuple = re.compile(r"""["']\d{1,3}["']\s*,\s*["']\d{1,3}["']""")  # ("64", "52", ...
    role_literal = re.compile(r"""["'](64|65|52|53|57|70|71|21-22|12-13)["']""")
    bad = []
    for f in sorted(root.rglob("*")):
        if not f.is_file() or f.suffix not in (".py", ".toml", ".csv", ".md"):
            continue
        if any(d in f.parents for d in vehicle_dirs) or "__pycache__" in f.parts:
            continue
        text = f.read_text(encoding="utf-8", errors="replace")
        for pat in ("atlas_centaur_surveyor", node_tuple, role_literal):
            hit = text.find(pat) >= 0 if isinstance(pat, str) else pat.search(text)
            if hit:
                bad.append(f"{f.relative_to(root)}: {pat if isinstance(pat, str) else pat.pattern}")
    assert not bad, bad


# -- the [modal] door: the tiny vehicle's own models written as modal CSV data -------------
def _write_modal(folder: Path, models: dict, stiffness=True) -> Path:
    """vehicle.toml with [modal] tables holding ``models`` ((axis, condition) -> ModalModel)."""
    import csv

    def rows(path, data):
        with open(path, "w", newline="") as fh:
            csv.writer(fh).writerows(data)

    folder.mkdir(parents=True, exist_ok=True)
    lines = TOML.split("[stick]")[0].replace("[conditions.flight]", "#") + "\n"
    for (axis, cond), m in models.items():
        tag = f"{axis}_{cond}"
        rows(folder / f"{tag}_dofs.csv", [["dof", "station"]] +
             [[d, repr(m.node_station[d.split(":")[0]])] for d in m.dof_names])
        rows(folder / f"{tag}_items.csv", [["item", "quantity", "node", "station", "unit", "element"]] +
             [[o.name, o.quantity, o.node, repr(o.station), o.unit, o.element or ""] for o in m.outputs])
        arrays = {"frequencies": m.frequencies_hz, "shapes": m.phi, "mass": m.mass, "ltm": m.ltm_d}
        if stiffness:
            arrays["stiffness"] = m.stiffness
        lines += f"[modal.{axis}.{cond}]\ndofs = \"{tag}_dofs.csv\"\nitems = \"{tag}_items.csv\"\n"
        for key, a in arrays.items():
            rows(folder / f"{tag}_{key}.csv", [[repr(float(x)) for x in r] for r in np.atleast_2d(a)])
            lines += f"{key} = \"{tag}_{key}.csv\"\n"
    tail = TOML[TOML.index("[roles.launcher]"):]
    (folder / "vehicle.toml").write_text(lines + tail)
    return folder / "vehicle.toml"


def test_modal_vehicle_reads_like_the_stick_one(tiny, tmp_path):
    stick = read_vehicle(tiny)
    models = {(a, c): stick.model(a, c) for a in ("lateral", "longitudinal") for c in ("pad", "free")}
    path = _write_modal(tmp_path / "modal", models)
    assert check_vehicle(path) == []
    v = read_vehicle(path)
    assert v.info.axes == ("lateral", "longitudinal") and v.info.conditions == ("pad", "free")
    assert v.info.engines == stick.info.engines and v.info.interfaces == stick.info.interfaces
    assert len(v.files) == 1 + 4 * 7 and v.files[0] == path
    for (a, c), ref in models.items():
        m = v.model(a, c)
        assert np.array_equal(m.frequencies_hz, ref.frequencies_hz) and np.array_equal(m.phi, ref.phi)
        assert m.output_names == ref.output_names and m.node_groups == ref.node_groups
        assert v.static_complete(a, c)
    nok = read_vehicle(_write_modal(tmp_path / "nok", models, stiffness=False))
    assert not nok.static_complete("lateral", "pad")


def test_modal_vehicle_roles_checked_against_its_dofs(tiny, tmp_path):
    stick = read_vehicle(tiny)
    path = _write_modal(tmp_path / "modal", {("lateral", "pad"): stick.model("lateral", "pad")})
    text = path.read_text().replace('gimbal = "2"', 'gimbal = "9"')
    path.write_text(text)
    problems = check_vehicle(path)
    assert len(problems) == 1 and "[roles.engines.main] gimbal: expected a node of the lateral model" in problems[0]


# -- the same corpus through the command line: `mcloads model check` ------------------------
def test_model_check_cli_on_the_bad_corpus(tmp_path, capsys):
    """Every bad vehicle of the corpus: exit 2, its one-line problems on stderr, each naming
    the file (and row or key), a count line, no traceback; the good vehicle: exit 0, OK."""
    from mcloads.campaign.cli import main

    good = write_vehicle(tmp_path / "good")
    assert main(["model", "check", str(good.parent)]) == 0
    assert f"{good}: OK" in capsys.readouterr().out
    for case in sorted(BAD):
        edits, pattern, *count = BAD[case]
        path = write_vehicle(tmp_path / case.replace(" ", "_"), **edits)
        assert main(["model", "check", str(path)]) == 2, case
        err = capsys.readouterr().err.splitlines()
        assert "Traceback" not in "\n".join(err), case
        lines, summary = err[:-1], err[-1]
        assert len(lines) == (count[0] if count else 1), (case, err)
        assert all(s.startswith("mcloads: error: ") and str(path.parent) in s for s in lines)
        assert re.search(pattern, lines[0]), (case, lines[0])
        assert summary.startswith("mcloads: ") and "problem" in summary and str(path) in summary
