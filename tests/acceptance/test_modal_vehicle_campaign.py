"""A vehicle given as modal data (the Nastran way) runs the same campaign as its stick model.

Issue 13, "Must show": the example beam's four models (lateral/longitudinal, pad/free) are
written as modal data -- frequencies, mass-normalised shapes, physical mass and stiffness,
the LTMD and its item list -- with pyyeti's OP4 writer (binary and ASCII, dense and sparse)
and as CSV files; each folder gets the beam's roles. A small liftoff campaign runs on each
through the CLI and on the stick vehicle itself: the per-case extrema agree to round-off.
A CSV variant without the stiffness matrix (mode displacement, contact stiffness from the
launcher role) runs too, and mode acceleration is refused on it at validation.
"""

import csv
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from mcloads.models.library import get_vehicle

op4 = pytest.importorskip("pyyeti.nastran.op4")

BEAM = Path(__file__).resolve().parents[2] / "campaign" / "examples" / "vehicle-beam"
MCLOADS = [sys.executable, "-m", "mcloads.campaign.cli"]
MODELS = (("lateral", "pad"), ("lateral", "free"), ("longitudinal", "pad"),
          ("longitudinal", "free"))
NAMES = {"frequencies": "FREQ", "shapes": "PHI", "mass": "MAA", "stiffness": "KAA",
         "ltm": "LTMD"}
FORMATS = ("op4-binary-dense", "op4-ascii-nonbigmat", "op4-binary-bigmat", "csv")


def _mcloads(*args, cwd=None, check=True):
    r = subprocess.run(MCLOADS + [str(a) for a in args], capture_output=True, text=True,
                       cwd=cwd, timeout=600)
    if check:
        assert r.returncode == 0, f"mcloads {' '.join(map(str, args))}:\n{r.stdout}\n{r.stderr}"
    return r


def _rows(path, rows):
    with open(path, "w", newline="") as fh:
        csv.writer(fh).writerows(rows)


def _write_model(folder: Path, model, fmt: str, stiffness: bool = True) -> dict:
    """Write one axis/condition model into ``folder``; return its [modal.*] table."""
    folder.mkdir(parents=True)
    _rows(folder / "dofs.csv", [["dof", "station"]] + [
        [d, repr(model.node_station[d.split(":")[0]])] for d in model.dof_names])
    _rows(folder / "items.csv", [["item", "quantity", "node", "station", "unit", "element"]] + [
        [o.name, o.quantity, o.node, repr(o.station), o.unit, o.element or ""]
        for o in model.outputs])
    arrays = {"frequencies": model.frequencies_hz, "shapes": model.phi, "mass": model.mass,
              "ltm": model.ltm_d}
    if stiffness:
        arrays["stiffness"] = model.stiffness
    else:  # the static flexibility the supplied modes miss: that of the massless DOFs
        e = ~model.rigid
        modal = (model.phi[:, e] / (2 * np.pi * model.frequencies_hz[e]) ** 2) @ model.phi[:, e].T
        residual = model.flex_f - modal
        arrays["residual_flexibility"] = 0.5 * (residual + residual.T)
    rel = folder.name
    table = {"dofs": f"{rel}/dofs.csv", "items": f"{rel}/items.csv"}
    if fmt == "csv":
        for key, a in arrays.items():
            _rows(folder / f"{key}.csv", [[repr(float(x)) for x in row] for row in np.atleast_2d(a)])
            table[key] = f"{rel}/{key}.csv"
        return table
    _, kind, sparse = fmt.split("-")
    names = {**NAMES, "residual_flexibility": "RFLEX"}
    op4.write(str(folder / "modes.op4"),
              {names[k]: np.atleast_2d(np.asarray(a, float)) for k, a in arrays.items()},
              binary=kind == "binary", sparse=sparse)
    return {"file": f"{rel}/modes.op4", **table, **{k: names[k] for k in arrays}}


def _toml_value(v) -> str:
    return f'"{v}"'


def write_modal_vehicle(dest: Path, fmt: str, stiffness: bool = True) -> Path:
    """The example beam as a modal-data vehicle folder (its roles copied verbatim)."""
    stick = get_vehicle(str(BEAM / "vehicle.toml"))
    dest.mkdir(parents=True)
    lines = ["format = 1", f'name = "beam-modal-{fmt}"',
             f'description = "the example beam as modal data ({fmt})"', 'units = "in-lbf-s"', ""]
    for axis, condition in MODELS:
        table = _write_model(dest / f"{axis}-{condition}", stick.model(axis, condition), fmt,
                             stiffness)
        lines.append(f"[modal.{axis}.{condition}]")
        lines += [f"{k} = {_toml_value(v)}" for k, v in table.items()]
        lines.append("")
    roles = (BEAM / "vehicle.toml").read_text().split("# ---- roles", 1)[1]
    roles = "# ---- roles" + roles
    if not stiffness:  # no K in the modal data: the launcher role carries the contact stiffness
        roles = roles.replace('ground = "G"', 'ground = "G"\ncontact_stiffness = 1.0e6', 1)
    (dest / "vehicle.toml").write_text("\n".join(lines) + "\n" + roles)
    return dest / "vehicle.toml"


def write_campaign(folder: Path, vehicle: Path, recovery: str = "acceleration") -> Path:
    text = (BEAM / "liftoff.toml").read_text()
    text = re.sub(r'(?m)^vehicle = "vehicle.toml"', f'vehicle = "{vehicle.as_posix()}"', text)
    text = re.sub(r'(?m)^duration = .*$', 'duration = "1.2 s"', text)
    text = re.sub(r'(?m)^recovery = "acceleration"', f'recovery = "{recovery}"', text)
    text = text.replace('library = "curves"', f'library = "{(BEAM / "curves").as_posix()}"')
    path = folder / f"campaign-{vehicle.parent.name}-{recovery}.toml"
    path.write_text(text)
    return path


def extrema(out: Path) -> pd.DataFrame:
    parts = sorted((out / "extrema").glob("part-*.parquet"))
    df = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    return df.sort_values(["case_id", "item"]).reset_index(drop=True)


def run_case_set(tmp: Path, campaign: Path) -> pd.DataFrame:
    out = tmp / f"out-{campaign.stem}"
    _mcloads("run", campaign, "--cases", "3", "--workers", "0", "--no-report", "--out", out)
    return extrema(out)


@pytest.fixture(scope="module")
def stick_extrema(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("stick")
    return run_case_set(tmp, write_campaign(tmp, BEAM / "vehicle.toml"))


def _same(a: pd.DataFrame, b: pd.DataFrame, rtol: float) -> None:
    assert list(a["item"]) == list(b["item"]) and list(a["case_id"]) == list(b["case_id"])
    for col in ("max", "min"):
        x, y = a[col].to_numpy(float), b[col].to_numpy(float)
        scale = np.maximum(np.abs(x), 1e-6 * np.nanmax(np.abs(x)))
        assert np.all(np.abs(x - y) <= rtol * scale), (col, np.nanmax(np.abs(x - y) / scale))


@pytest.mark.parametrize("fmt", FORMATS)
def test_modal_vehicle_gives_the_stick_extrema(tmp_path, stick_extrema, fmt):
    vehicle = write_modal_vehicle(tmp_path / f"beam-{fmt}", fmt)
    assert "OK" in _mcloads("model", "check", vehicle).stdout
    got = run_case_set(tmp_path, write_campaign(tmp_path, vehicle))
    _same(stick_extrema, got, rtol=1e-9)


def test_modal_vehicle_without_stiffness(tmp_path, stick_extrema):
    vehicle = write_modal_vehicle(tmp_path / "beam-nok", "csv", stiffness=False)
    # mode acceleration works from the supplied residual flexibility (every mode is given:
    # what the modes miss is the local flexibility of the massless DOFs)
    got = run_case_set(tmp_path, write_campaign(tmp_path, vehicle))
    _same(stick_extrema, got, rtol=1e-7)
    # without K and without residual flexibility, mode acceleration is refused at validation
    for p in (tmp_path / "beam-nok").glob("*/residual_flexibility.csv"):
        p.unlink()
    text = (tmp_path / "beam-nok" / "vehicle.toml").read_text()
    text = re.sub(r'(?m)^residual_flexibility = .*\n', "", text)
    (tmp_path / "beam-nok" / "vehicle.toml").write_text(text)
    r = _mcloads("validate", write_campaign(tmp_path, vehicle), check=False)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "[outputs] recovery: expected 'displacement' (mode displacement)" in r.stderr
    # ... and mode displacement runs
    _mcloads("validate", write_campaign(tmp_path, vehicle, "displacement"))
    shutil.rmtree(tmp_path / "beam-nok")


@pytest.mark.parametrize("defect, pattern", [
    ("asymmetric mass", r"lateral-pad/modes\.op4.*MAA.*symmetric"),
    ("missing matrix", r"lateral-pad/modes\.op4.*'KAA'"),
])
def test_model_check_names_the_file_and_matrix(tmp_path, capsys, defect, pattern):
    from mcloads.campaign.cli import main

    vehicle = write_modal_vehicle(tmp_path / "beam", "op4-binary-dense")
    m = get_vehicle(str(BEAM / "vehicle.toml")).model("lateral", "pad")
    arrays = {"FREQ": np.atleast_2d(m.frequencies_hz), "PHI": m.phi, "MAA": np.array(m.mass),
              "KAA": m.stiffness, "LTMD": m.ltm_d}
    if defect == "asymmetric mass":
        arrays["MAA"][0, 1] += 1e-3 * np.max(np.abs(arrays["MAA"]))
    else:
        arrays.pop("KAA")
    op4.write(str(tmp_path / "beam" / "lateral-pad" / "modes.op4"),
              {k: np.atleast_2d(np.asarray(v, float)) for k, v in arrays.items()}, binary=True)
    capsys.readouterr()
    assert main(["model", "check", str(vehicle)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.splitlines()) == 2, err  # the problem + count
    assert re.search(pattern, err.splitlines()[0]), err
