"""Liftoff input errors in a campaign file: one line per problem, at the key the file has.

Every check writes the liftoff example with ``mcloads example write liftoff x.toml``,
breaks one thing and runs ``mcloads validate x.toml`` through ``cli.main`` (exit 2, no
traceback), then reads the error lines.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mcloads.campaign.cli import main
from mcloads.inputs.forcing import parse_liftoff_spec
from mcloads.models.errors import InputError
from mcloads.models.units import IN_LBF_S


def sub(text: str, pattern: str, repl: str, count: int = 1) -> str:
    """``re.sub`` that must match (the example changes; a silent no-op would test nothing)."""
    out, n = re.subn(pattern, repl, text, count=count, flags=re.M)
    assert n >= 1, pattern
    return out


@pytest.fixture
def example(tmp_path, monkeypatch, capsys) -> str:
    """The liftoff example as written by ``mcloads example write liftoff x.toml``."""
    monkeypatch.chdir(tmp_path)
    assert main(["example", "write", "liftoff", "x.toml"]) == 0
    capsys.readouterr()
    return (tmp_path / "x.toml").read_text()


def validate(capsys, text: str) -> list[str]:
    """The error lines of ``mcloads validate x.toml`` (exit status 2, no traceback)."""
    Path("x.toml").write_text(text)
    code = main(["validate", "x.toml"])
    err = capsys.readouterr().err
    assert code == 2, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert lines and lines[0].startswith("mcloads: error: ")
    return [lines[0][len("mcloads: error: "):]] + lines[1:]


# ---- 1. thrust-library problems under the key naming the library ----------------------------
def test_thrust_library_error_names_campaign_file_key_and_full_path(example, capsys, tmp_path):
    lib = tmp_path / "curves"
    lib.mkdir()
    (lib / "c1.csv").write_text("time_s,thrust_lbf\n0,0\n0.05,10\n0.1,abc\n")
    text = sub(example, r'library = "default", curve = \{[^}]*\}', 'library = "curves", curve = "c1"',
               count=0)
    lines = validate(capsys, text)
    # both boosters name the library: it is read (and reported) once
    assert lines == [f"x.toml: [engines.booster_1.buildup] library: {lib / 'c1.csv'} line 4: "
                     "expected two numbers 'time,thrust', found '0.1,abc'"]


def test_missing_thrust_library_folder_names_the_key(example, capsys, tmp_path):
    text = sub(example, r'library = "default"', 'library = "no_such_dir"')
    lines = validate(capsys, text)
    assert lines == [f"x.toml: [engines.booster_1.buildup] library: {tmp_path / 'no_such_dir'}: "
                     "expected a folder holding thrust-curve *.csv files (the folder does not "
                     "exist)"]


# ---- 2. a missing required key says so --------------------------------------------------------
def test_renamed_unsymmetric_delay_is_unknown_key_and_missing_key(example, capsys):
    text = sub(example, r"^delay = ", "dlay = ")
    lines = validate(capsys, text)
    assert len(lines) == 2, lines
    assert lines[0].startswith("x.toml: [release.unsymmetric] dlay: ") and "(unknown key)" in lines[0]
    assert lines[1].startswith("x.toml: [release.unsymmetric] delay: expected a random variable "
                               "(time)") and lines[1].endswith("(missing key)")


def test_missing_release_method_says_missing_key(example, capsys):
    lines = validate(capsys, sub(example, r'^method = "controlled"\n', ""))
    assert lines == ["x.toml: [release] method: expected one of ['controlled', 'free', "
                     "'instantaneous'] (missing key)"]


def test_missing_buildup_and_buildup_model_say_missing_key(example, capsys):
    text = sub(example, r'^buildup = \{ model = "curve", ', "buildup = { ")
    assert validate(capsys, text) == [
        "x.toml: [engines.booster_1.buildup] model: expected one of ['curve', 'parametric'] "
        "(missing key)"]
    text = sub(example, r"^\[engines\.sustainer\.buildup\]$", "[engines.sustainer.bld]")
    lines = validate(capsys, text)
    assert lines[-1] == ("x.toml: [engines.sustainer.buildup]: expected a table with model = "
                         "'parametric' | 'curve' (missing key)"), lines


# ---- 3. [time] dt / duration reported once, as [time] -----------------------------------------
@pytest.mark.parametrize("dt", ["-0.001", '"5 s"'])
def test_bad_time_step_is_not_reported_again_as_inputs(example, capsys, dt):
    lines = validate(capsys, sub(example, r"^dt = .*$", f"dt = {dt}"))
    assert all(ln.startswith("x.toml: [time] dt: ") for ln in lines), lines
    assert not any("[inputs]" in ln for ln in lines)


def test_stand_alone_spec_still_checks_its_own_time_grid():
    table = {"inputs": {"dt_s": -0.001, "duration_s": 1.0, "sampling": {"seed": 1, "n_cases": 2}},
             "engines": {"e": {"node": "65", "buildup": {
                 "model": "parametric", "rise_time": 0.3, "steady_thrust": 1000.0}}},
             "release": {"method": "free"}}
    with pytest.raises(InputError, match=r"f.toml: \[inputs\] dt: expected a time step > 0"):
        parse_liftoff_spec(table, "f.toml", IN_LBF_S)


# ---- 4. correlated groups at their real key path ----------------------------------------------
def test_correlate_unknown_parameter_is_named_at_inputs_correlate(example, capsys):
    text = sub(example, r'^(parameters = \["engines\.booster_1\.start_delay", )"[^"]*"',
               r'\1"engines.booster_3.start_delay"')
    lines = validate(capsys, text)
    assert lines == ["x.toml: [inputs] correlate[0] parameters: expected names of declared "
                     "random parameters, found 'engines.booster_3.start_delay' (no such "
                     "parameter)"]


def test_correlate_matrix_error_uses_the_same_path(example, capsys):
    text = sub(example, r"^rank_correlation = .*$", "rank_correlation = [[1.0, 0.5], [0.7, 1.0]]")
    lines = validate(capsys, text)
    assert len(lines) == 1 and lines[0].startswith(
        "x.toml: [inputs] correlate[0] rank_correlation: expected a symmetric matrix"), lines


# ---- 5. release method and the keys of other methods ------------------------------------------
def test_unknown_release_method_is_the_only_error(example, capsys):
    lines = validate(capsys, sub(example, r'^method = "controlled"', 'method = "explosive"'))
    assert lines == ["x.toml: [release] method: expected one of ['controlled', 'free', "
                     "'instantaneous'], found 'explosive'"]


def test_free_release_with_controlled_keys_is_one_error_listing_them(example, capsys):
    lines = validate(capsys, sub(example, r'^method = "controlled"', 'method = "free"'))
    assert len(lines) == 1, lines
    line = lines[0]
    assert line.startswith("x.toml: [release] hold_time, motion_delay, ")
    assert "unsymmetric" in line and "residual_fraction" in line
    assert "expected only keys of method 'free'" in line
    assert "found keys of method 'controlled'" in line
    assert "unknown key" not in line


def test_instantaneous_release_with_controlled_keys(example, capsys):
    lines = validate(capsys, sub(example, r'^method = "controlled"', 'method = "instantaneous"'))
    assert len(lines) == 1, lines
    assert lines[0].startswith("x.toml: [release] motion_delay, ")
    assert "hold_time," not in lines[0].split(":")[1]  # instantaneous's own key is not listed
    assert "found keys of method 'controlled' (remove them, or set method = 'controlled')" \
        in lines[0]


def test_typo_in_release_key_is_still_an_unknown_key(example, capsys):
    lines = validate(capsys, sub(example, r"^motion_delay = ", "motion_dealy = "))
    assert lines == ["x.toml: [release] motion_dealy: expected a known key, found "
                     "'motion_dealy' (unknown key)"]
