"""Bad input found by the CLI audit: each is one clear error (exit 2) before any work.

Scalars where a table belongs, non-UTF-8 data files, output item names the model lacks,
unreadable campaign records, bad example targets, unusable ``--scheduler`` addresses,
absurd sizes, an unknown vehicle (one error, not a cascade), thrust-library paths and
per-key gimbal errors. Every check runs through ``mcloads.campaign.cli.main`` (a
traceback there is an exception escaping it) or the function the CLI calls.
"""

from __future__ import annotations

import json
import os
import re
import signal
import socket
import subprocess
import time
from pathlib import Path

import pytest

from mcloads.campaign.cli import main
from mcloads.campaign.config import (MAX_CASES, MAX_STEPS, config_from_dict, example_text,
                                     parse_toml_text)
from mcloads.campaign.events import EVENTS
from mcloads.campaign.store import read_campaign_record
from mcloads.campaign.dispatch import SchedulerError, check_scheduler_address
from mcloads.models.errors import InputError

from small_campaign import VENV_BIN

NON_UTF8 = b"\xff\xfe not text"


def run_cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def write(tmp_path, text, name="c.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def sub(text: str, pattern: str, repl: str, count: int = 1) -> str:
    """``re.sub`` that must match (the examples change; a silent no-op would test nothing)."""
    out, n = re.subn(pattern, repl, text, count=count, flags=re.M)
    assert n >= 1, pattern
    return out


def validate(capsys, tmp_path, text):
    code, out, err = run_cli(capsys, "validate", write(tmp_path, text))
    assert "Traceback" not in err
    return code, err


# ---- 1. a scalar where a table belongs ------------------------------------------------------
@pytest.mark.parametrize("key, value", [("campaign", 5), ("time", "fast"), ("outputs", [1])])
def test_scalar_where_a_table_belongs_is_one_error(key, value):
    raw = parse_toml_text(example_text("liftoff"), "c.toml")
    raw[key] = value
    with pytest.raises(InputError) as exc:
        config_from_dict(raw, "c.toml")
    msg = str(exc.value)
    assert f"c.toml: [{key}]: expected a table, found {value!r}" in msg
    assert "missing" not in msg  # its keys are not each reported missing


def test_scalar_table_through_the_cli(capsys, tmp_path):
    text = sub(example_text("liftoff"), r"^\[campaign\]$", "campaign = 5\n[campaign_x]")
    code, err = validate(capsys, tmp_path, text)
    assert code == 2 and "[campaign]: expected a table, found 5" in err


# ---- 2. non-UTF-8 data files -------------------------------------------------------------
def _bad_text(tmp_path, name, first_line):
    path = tmp_path / name
    path.write_bytes(first_line.encode() + b"\n" + NON_UTF8 + b"\n")
    return path


@pytest.mark.parametrize("reader", ["thrust", "sounding", "trajectory", "aero"])
def test_non_utf8_data_file_names_path_and_line(tmp_path, reader):
    from mcloads.inputs.flight import read_aero_coefficients, read_trajectory
    from mcloads.inputs.thrust import read_thrust_curve
    from mcloads.inputs.winds import read_sounding
    from mcloads.models.units import get_system

    system = get_system("in-lbf-s")
    path = _bad_text(tmp_path, f"{reader}.csv", "# comment")
    call = {"thrust": lambda: read_thrust_curve(path, system),
            "sounding": lambda: read_sounding(path, system),
            "trajectory": lambda: read_trajectory(path, system),
            "aero": lambda: read_aero_coefficients(path, system)}[reader]
    with pytest.raises(InputError) as exc:
        call()
    msg = str(exc.value)
    assert f"{path} line 2" in msg and "not UTF-8 text" in msg


def test_non_utf8_curve_in_a_library_through_the_cli(capsys, tmp_path):
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "c1.csv").write_bytes(b"time_s,thrust_lbf\n0,0\n" + NON_UTF8 + b"\n")
    text = sub(example_text("liftoff"), r'library = "default"', f'library = "{lib}"')
    code, err = validate(capsys, tmp_path, text)
    assert code == 2 and f"{lib / 'c1.csv'} line 3" in err and "not UTF-8 text" in err


# ---- 3. output item names against the model ------------------------------------------------
def _with_outputs(event: str, monitor=None, histories=None, pairs=None) -> str:
    name = {"liftoff": "liftoff", "flight-winds": "flight-winds",
            "ground-winds": "pad-ground-winds"}[event]
    text = example_text(name)
    if monitor is not None:
        text = sub(text, r"^monitor = \[[^\]]*\]", f"monitor = {json.dumps(monitor)}")
    if histories is not None:
        text = sub(text, r"^histories = \[[^\]]*\]", f"histories = {json.dumps(histories)}")
    if pairs is not None:
        text = sub(text, r"^pairs = \[(\[[^\]]*\],?\s*)*\]", f"pairs = {json.dumps(pairs)}")
    return text


@pytest.mark.parametrize("event, bad, hint", [
    ("liftoff", "M_99-100:pitch", None),
    ("liftoff", "M_21-22_at21:pich", "M_21-22_at21:pitch"),
    ("flight-winds", "M_99-98:pitch", None),
    ("ground-winds", "F_70-71:dreg", "F_70-71:drag"),
])
def test_unknown_monitor_item_is_an_error(capsys, tmp_path, event, bad, hint):
    code, err = validate(capsys, tmp_path, _with_outputs(event, monitor=[bad], histories=[],
                                                         pairs=[]))
    assert code == 2
    assert "[outputs] monitor: expected" in err and repr(bad) in err and "unknown item" in err
    assert f"output items of the {event} model" in err
    if hint:
        assert f"did you mean {hint!r}" in err


def test_empty_monitor_list_is_an_error(capsys, tmp_path):
    code, err = validate(capsys, tmp_path, _with_outputs("liftoff", monitor=[]))
    assert code == 2 and "[outputs] monitor: expected at least one output item" in err


def test_unknown_histories_and_pairs_are_errors(capsys, tmp_path):
    text = _with_outputs("liftoff", histories=["P_nonexistent", "M_21-22_at21:pitch"],
                         pairs=[["M_21-22_at21:pitch", "M_21-22_at21:yaw"],
                                ["M_21-22_at21:pitch", "NOPE:yaw"]])
    code, err = validate(capsys, tmp_path, text)
    assert code == 2
    assert "[outputs] histories: expected" in err and "'P_nonexistent'" in err
    assert "[statistics] pairs[1]: expected" in err and "'NOPE:yaw'" in err
    assert "pairs[0]" not in err


def test_item_not_monitored_is_named_as_such(capsys, tmp_path):
    # not an interface item: the interface items are recorded whatever monitor says
    text = _with_outputs("liftoff", monitor=["M_21-22_at21:pitch"],
                         histories=["M_13-14_at13:pitch"], pairs=[])
    code, err = validate(capsys, tmp_path, text)
    assert code == 2 and "not monitored: 'M_13-14_at13:pitch'" in err


@pytest.mark.parametrize("event, monitor", [
    ("liftoff", ["M_21-22_at21:pitch", "P_21-22_at21", "A_3", "V_12-13_at12:yaw"]),
    ("flight-winds", ["M_21-22_at21:yaw", "V_30-31_at30:pitch"]),
    ("ground-winds", ["MR_70-71:lift", "M_21-22_at21:drag"]),
])
def test_config_items_are_those_the_pipelines_record(tmp_path, event, monitor):
    """The names validation accepts are exactly the items each event's context records."""
    from mcloads.campaign.config import load_config
    from mcloads.campaign.runner import build_campaign_context

    for mon in (["all"], monitor):
        cfg = load_config(write(tmp_path, _with_outputs(event, monitor=mon, histories=[],
                                                         pairs=[])))
        got = set(build_campaign_context(cfg).items["item"])
        want = EVENTS[event].items(cfg.model.vehicle, None).recorded(tuple(mon), cfg.outputs.recovery)
        assert got == set(want) and len(want) == len(set(want))
    assert set(monitor) <= set(EVENTS[event].items(cfg.model.vehicle, None).monitorable)


# ---- 4. campaign records of output directories ------------------------------------------------
@pytest.fixture(params=["invalid-toml", "directory", "not-utf8", "no-record"])
def bad_campaign_dir(request, tmp_path):
    d = tmp_path / "out"
    d.mkdir()
    rec = d / "campaign.toml"
    if request.param == "invalid-toml":
        rec.write_text("this is not toml\n")
    elif request.param == "directory":
        rec.mkdir()
    elif request.param == "not-utf8":
        rec.write_bytes(b"x = 1\n" + NON_UTF8)
    else:
        rec.write_text('[campaign]\nname = "x"\n')
    return d, request.param


@pytest.mark.parametrize("command", ["status", "stats", "report", "rerun"])
def test_bad_campaign_record_is_one_clear_error(capsys, bad_campaign_dir, command):
    d, kind = bad_campaign_dir
    code, out, err = run_cli(capsys, command, d, *(["0"] if command == "rerun" else []))
    assert code == 2, out + err
    assert "Traceback" not in err and "campaign: ?" not in out
    assert str(d / "campaign.toml") in err
    if kind == "no-record":
        assert "[mcloads]" in err


def test_run_into_a_directory_with_a_bad_record(capsys, bad_campaign_dir):
    d, kind = bad_campaign_dir
    code, out, err = run_cli(capsys, "run", "--smoke", "--no-report", "--workers", "0",
                             "--out", d)
    assert "Traceback" not in err
    assert code == 2
    assert str(d) in err
    assert sorted(p.name for p in d.iterdir()) == ["campaign.toml"]  # nothing written


def test_read_campaign_record_is_the_shared_reader(tmp_path):
    with pytest.raises(InputError, match="no such directory"):
        read_campaign_record(tmp_path / "nope")
    with pytest.raises(InputError, match="no campaign.toml"):
        read_campaign_record(tmp_path)
    (tmp_path / "campaign.toml").write_text("[statistics]\nprobability = 0.9\n")
    assert read_campaign_record(tmp_path, require_record=False)["statistics"]["probability"] == 0.9
    with pytest.raises(InputError, match=r"\[mcloads\]"):
        read_campaign_record(tmp_path)


# ---- 5. example write targets ------------------------------------------------------------
def test_example_write_into_a_missing_folder_or_a_directory(capsys, tmp_path):
    code, _, err = run_cli(capsys, "example", "write", "liftoff", tmp_path / "no" / "x.toml")
    assert code == 2 and "no folder" in err and "Traceback" not in err
    code, _, err = run_cli(capsys, "example", "write", "liftoff", tmp_path, "--force")
    assert code == 2 and "a directory" in err and "Traceback" not in err


# ---- 6. --scheduler -----------------------------------------------------------------------
@pytest.mark.parametrize("address", ["not a url", "tcp://host", "tcp://h:99999", "foo://h:1",
                                     "tcp://:8786"])
def test_malformed_scheduler_address_is_rejected_before_any_work(capsys, tmp_path, address):
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", "--smoke", "--no-report", "--out", out,
                           "--scheduler", address)
    assert code == 2 and "--scheduler: expected a Dask scheduler address" in err
    assert not out.exists()


def test_well_formed_scheduler_addresses_pass_the_form_check():
    for a in ("tcp://127.0.0.1:8786", "tcp://head:8786", "head.cluster:8786",
              "tls://10.0.0.5:8786", "tcp://[::1]:8786"):
        assert check_scheduler_address(a) == a


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_unreachable_scheduler_fails_before_any_work(small_cfg, tmp_path):
    from mcloads.campaign.runner import run_campaign

    out = tmp_path / "out"
    built = []
    t0 = time.monotonic()
    with pytest.raises(SchedulerError) as exc:
        run_campaign(small_cfg(), out, scheduler=f"tcp://127.0.0.1:{_free_port()}",
                     connect_timeout_s=0.5, build_context=lambda cfg: built.append(cfg))
    assert time.monotonic() - t0 < 20
    assert "expected a Dask scheduler answering" in str(exc.value)
    assert "\n" not in str(exc.value)
    assert not out.exists() and not built


def test_unreachable_scheduler_through_the_cli(tmp_path, small_config_path):
    exe = VENV_BIN / "mcloads"
    if not exe.exists():
        pytest.skip("mcloads console script not next to this interpreter")
    out = tmp_path / "out"
    env = dict(os.environ, DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT="1s")
    proc = subprocess.run([str(exe), "run", str(small_config_path), "--no-report", "--out",
                           str(out), "--scheduler", f"tcp://127.0.0.1:{_free_port()}"],
                          capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = [line for line in proc.stderr.splitlines() if line.startswith("mcloads: error:")]
    assert len(lines) == 1 and "Dask scheduler answering" in lines[0]
    assert not out.exists()


@pytest.fixture
def scheduler_without_workers(tmp_path):
    sched_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "scheduler.log", "w")
    proc = subprocess.Popen([str(VENV_BIN / "dask"), "scheduler", "--host", "127.0.0.1",
                             "--port", "0", "--no-dashboard", "--scheduler-file",
                             str(sched_file)], stdout=log, stderr=subprocess.STDOUT,
                            start_new_session=True, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            assert proc.poll() is None, (tmp_path / "scheduler.log").read_text()
            time.sleep(0.1)
        time.sleep(0.2)  # the file is written before it is complete on slow machines
        yield json.loads(sched_file.read_text())["address"]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()


def test_scheduler_without_workers_fails_before_any_work(small_cfg, tmp_path,
                                                         scheduler_without_workers):
    if not (VENV_BIN / "dask").exists():
        pytest.skip("dask console script not next to this interpreter")
    from mcloads.campaign.runner import run_campaign

    out = tmp_path / "out"
    built = []
    with pytest.raises(SchedulerError) as exc:
        run_campaign(small_cfg(), out, scheduler=scheduler_without_workers,
                     worker_timeout_s=0.5, build_context=lambda cfg: built.append(cfg))
    assert "at least one worker" in str(exc.value) and "dask worker" in str(exc.value)
    assert not out.exists() and not built


# ---- 7. absurd sizes ------------------------------------------------------------------------
def test_absurd_duration_is_rejected_with_the_memory_it_needs(capsys, tmp_path):
    text = sub(example_text("liftoff"), r'^duration = "[^"]*"', 'duration = "1e9 s"')
    code, err = validate(capsys, tmp_path, text)
    assert code == 2
    assert f"[time] duration, dt: expected at most {MAX_STEPS:,} time steps" in err
    assert "1000000000001" in err and "PB of memory" in err


def test_absurd_case_count_is_rejected(capsys, tmp_path):
    text = sub(example_text("liftoff"), r"^cases = \d+", "cases = 9223372036854775807")
    code, err = validate(capsys, tmp_path, text)
    assert code == 2
    assert f"[campaign] cases: expected at most {MAX_CASES:,} cases" in err
    assert "items of extrema would take about" in err


def test_absurd_cases_override_is_rejected_before_any_work(capsys, tmp_path):
    out = tmp_path / "out"
    code, _, err = run_cli(capsys, "run", "--smoke", "--no-report", "--workers", "0",
                           "--cases", "1000000000000", "--out", out)
    assert code == 2 and f"--cases: expected at most {MAX_CASES:,} cases" in err
    assert "TB" in err and not out.exists()


# ---- 8. an unknown vehicle: one error ------------------------------------------------------
def test_unknown_vehicle_is_one_error_not_a_cascade(capsys, tmp_path):
    text = sub(example_text("liftoff"), r'^vehicle = "[^"]*"', 'vehicle = "saturn-v"')
    code, err = validate(capsys, tmp_path, text)
    assert code == 2
    assert err.count("\n") == 1, err
    assert ("[model] vehicle: expected a library vehicle (one of 'atlas-centaur-surveyor') or "
            "the path of a vehicle.toml (docs/vehicle.md), found 'saturn-v'") in err


def test_bad_vehicle_file_is_its_own_errors_not_a_cascade(capsys, tmp_path):
    # a vehicle file with one bad row: that one line, no node errors of the inputs after it
    from mcloads.campaign.config import example_folder_files

    for rel, data in example_folder_files("vehicle-beam").items():
        (tmp_path / "v" / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / "v" / rel).write_bytes(data)
    nodes = tmp_path / "v" / "nodes.csv"
    nodes.write_text(nodes.read_text().replace("5,240,800,", "5,240,heavy,"))
    text = sub(example_text("liftoff"), r'^vehicle = "[^"]*"', 'vehicle = "v/vehicle.toml"')
    code, err = validate(capsys, tmp_path, text)
    assert code == 2 and "Traceback" not in err
    assert err.count("\n") == 1, err
    assert "v/nodes.csv line 6 weight" in err and "'heavy'" in err


def test_bad_vehicle_file_under_its_own_campaign_is_one_error(capsys, tmp_path):
    # the vehicle-beam folder's own liftoff.toml takes the release node from the vehicle's
    # launcher role: an unreadable vehicle must not add "the vehicle names no launcher node"
    from mcloads.campaign.cli import main
    from mcloads.campaign.config import example_folder_files

    for rel, data in example_folder_files("vehicle-beam").items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_bytes(data)
    vt = tmp_path / "vehicle.toml"
    vt.write_text(vt.read_text().replace("format = 1", "format = 1\nbogus = 2", 1))
    assert main(["validate", str(tmp_path / "liftoff.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert "vehicle.toml: bogus: expected one of the keys" in err and "launcher" not in err


# ---- 9. thrust libraries -------------------------------------------------------------------
def test_library_errors_name_the_full_path(tmp_path):
    from mcloads.inputs.thrust import load_library

    with pytest.raises(InputError, match="does not exist"):
        load_library(tmp_path / "nope")
    lib = tmp_path / "lib"
    lib.mkdir()
    (lib / "c1.csv").write_text("time_s,thrust_lbf\n0,0\n0.1,abc\n")
    with pytest.raises(InputError) as exc:
        load_library(lib)
    assert f"{lib / 'c1.csv'} line 3:" in str(exc.value)
    f = tmp_path / "afile"
    f.write_text("x")
    with pytest.raises(InputError, match="a file, not a folder"):
        load_library(f)


def test_missing_library_folder_through_the_cli(capsys, tmp_path):
    text = sub(example_text("liftoff"), r'library = "default"', f'library = "{tmp_path / "nope"}"')
    code, err = validate(capsys, tmp_path, text)
    assert code == 2 and f"{tmp_path / 'nope'}" in err and "does not exist" in err


# ---- 10. gimbal values name their key ------------------------------------------------------
def test_bad_gimbal_value_names_its_node(capsys, tmp_path):
    text = sub(example_text("flight-winds"), r"^64 = [0-9.]+", '64 = "lots"')
    code, err = validate(capsys, tmp_path, text)
    assert code == 2 and "[flight.gimbals] 64: expected a thrust share or thrust >= 0" in err
    assert "found 'lots'" in err


def test_description_must_be_text(capsys, tmp_path):
    text = sub(example_text("liftoff"), r'^description = .*$', "description = 42")
    code, err = validate(capsys, tmp_path, text)
    assert code == 2 and "[campaign] description: expected a string, found 42" in err
