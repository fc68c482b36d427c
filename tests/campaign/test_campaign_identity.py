"""Campaign identity (issue 18): a directory is resumed (same identity) or refused.

* The config hash covers the contents of every user data file the inputs read (thrust
  curves, soundings, trajectory, aero tables): one changed byte of a curve refuses the
  resume, naming the file; shipped data and library vehicles keep their former hashes.
* ``--force`` starts over: the old campaign is moved aside, every stored case is the new one.
* ``mcloads rerun`` exits 3 when it cannot reproduce the stored extrema.
* ``mcloads status`` calls statistics and reports "stale" that cover fewer cases or
  another identity.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pandas as pd
import pytest

from small_campaign import SMALL_CASES, small_campaign_text

from mcloads.campaign.cli import main
from mcloads.campaign.config import (config_hash, example_names, example_text, load_config,
                                     parse_toml_text, results_hash_input)
from mcloads.campaign.runner import campaign_record, run_campaign
from mcloads.campaign.status import campaign_status
from mcloads.campaign.store import CampaignStore, StoreError
from mcloads.inputs.thrust import write_synthetic_library


def _cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _own_library_campaign(tmp_path: Path, cases: int = 8) -> Path:
    """The small campaign drawing a curve library of its own (``curves/`` next to it)."""
    camp = tmp_path / "campaign"
    (camp / "curves").mkdir(parents=True)
    write_synthetic_library(camp / "curves")
    text = small_campaign_text(cases=cases, batch_size=8).replace('library = "default"',
                                                                  'library = "curves"')
    assert text.count('library = "curves"') == 2
    (camp / "mine.toml").write_text(text)
    return camp


def _flip_one_byte(path: Path) -> None:
    """Change the last digit of the thrust at t = 0.5 s, in the buildup the small campaign
    runs through (one byte; still a valid curve)."""
    data = bytearray(path.read_bytes())
    i = data.index(b"\n0.5000,")
    i = data.index(b"\n", i + 1) - 1
    assert chr(data[i]).isdigit()
    data[i] = ord("1") if data[i] != ord("1") else ord("2")
    path.write_bytes(bytes(data))


# -- the hash ------------------------------------------------------------------------------
@pytest.mark.parametrize("name", [n for n in ("liftoff", "flight-winds", "pad-ground-winds")])
def test_shipped_examples_keep_their_former_hash(name):
    """Library vehicle and shipped data: nothing added, so existing directories resume."""
    assert name in example_names()
    cfg = load_config(None) if name == "liftoff" else None
    if cfg is None:
        raw = parse_toml_text(example_text(name), f"<{name}>")
        from mcloads.campaign.config import config_from_dict
        cfg = config_from_dict(raw, f"<{name}>")
    assert cfg.data_files == {}
    assert cfg.config_hash == config_hash(results_hash_input(cfg.raw, cfg.sampling))


def test_hash_covers_the_curve_files_read(tmp_path):
    camp = _own_library_campaign(tmp_path)
    cfg = load_config(camp / "mine.toml")
    files = cfg.data_files
    assert sorted(files) == sorted(f"curves/{p.name}" for p in (camp / "curves").glob("*.csv"))
    assert all(v["kind"] == "thrust curve" for v in files.values())
    assert files["curves/booster_b.csv"]["path"] == str((camp / "curves/booster_b.csv").resolve())
    before = cfg.config_hash
    assert load_config(camp / "mine.toml").config_hash == before  # unchanged: same identity
    _flip_one_byte(camp / "curves" / "booster_b.csv")
    assert load_config(camp / "mine.toml").config_hash != before
    # the folder moved elsewhere (same names, same bytes): the identity does not change
    moved = tmp_path / "moved"
    shutil.copytree(camp, moved)
    assert load_config(moved / "mine.toml").config_hash == load_config(camp / "mine.toml").config_hash


def test_resume_after_one_curve_byte_changed_is_refused_naming_the_file(tmp_path, capsys):
    camp = _own_library_campaign(tmp_path)
    cfg = load_config(camp / "mine.toml")
    out = tmp_path / "out"
    store = CampaignStore(out)
    store.prepare()
    store.write_config(campaign_record(cfg, smoke=False))  # a campaign started here
    record = (out / "campaign.toml").read_text()
    assert "curves/booster_b.csv" in record and "sha256" in record
    curve = camp / "curves" / "booster_b.csv"
    _flip_one_byte(curve)
    with pytest.raises(StoreError) as info:
        run_campaign(load_config(camp / "mine.toml"), out, workers=0)
    msg = str(info.value)
    assert f"thrust curve {curve.resolve()} changed since the campaign started" in msg
    assert "booster_a" not in msg  # only the file that changed
    assert "--force to start over" in msg and "new directory" in msg
    assert not (out / "extrema").exists()  # nothing ran
    # the command line: one message, exit 2, no traceback
    code, _, err = _cli(capsys, "run", camp / "mine.toml", "--out", out, "--workers", "0",
                        "--no-report")
    assert code == 2 and "Traceback" not in err
    assert str(curve.resolve()) in err and "changed since the campaign started" in err


# -- --force starts over -------------------------------------------------------------------
def test_force_starts_over_every_stored_case_is_the_new_campaign(small_config_path,
                                                                 reference_dir, tmp_path,
                                                                 same_results, null_stream):
    """16 cases of seed A, then --force with seed B and 24 cases: the directory holds
    exactly what a fresh B run writes (the reference run), and the record says B."""
    text_b = small_config_path.read_text()
    seed_b = int(re.search(r"^seed = (\d+)", text_b, flags=re.M).group(1))
    text_a, n = re.subn(r"^seed = \d+", f"seed = {seed_b + 1}", text_b, flags=re.M)
    assert n == 1
    (tmp_path / "a.toml").write_text(text_a)
    out = tmp_path / "dir"
    first = run_campaign(load_config(tmp_path / "a.toml", overrides={"cases": 16}), out,
                         workers=0, progress_stream=null_stream)
    assert first.done == 16
    (out / "statistics.parquet").write_bytes(b"old statistics")  # outputs of campaign A
    (out / "report.html").write_text("old report")
    cfg_b = load_config(small_config_path)
    with pytest.raises(StoreError, match="config keys differ: campaign.seed"):
        run_campaign(cfg_b, out, workers=0, progress_stream=null_stream)
    summary = run_campaign(cfg_b, out, workers=0, force=True, progress_stream=null_stream)
    assert summary.run_cases == SMALL_CASES and summary.resumed_cases == 0
    same_results(out, reference_dir)  # every stored case is B's, bitwise
    assert CampaignStore(out).read_extrema()["case_id"].nunique() == SMALL_CASES
    pd.testing.assert_frame_equal(pd.read_parquet(out / "manifest.parquet"),
                                  pd.read_parquet(reference_dir / "manifest.parquet"))
    record = (out / "campaign.toml").read_text()
    assert re.search(rf"^seed = {seed_b}$", record, flags=re.M)
    assert re.search(rf"^cases = {SMALL_CASES}$", record, flags=re.M)
    assert not (out / "statistics.parquet").exists() and not (out / "report.html").exists()
    # A is kept aside, whole
    aside = summary.superseded
    assert aside.parent == out and aside.name.startswith(".superseded-")
    assert re.search(rf"^seed = {seed_b + 1}$", (aside / "campaign.toml").read_text(),
                     flags=re.M)
    assert CampaignStore(aside).read_extrema()["case_id"].nunique() == 16
    assert (aside / "report.html").read_text() == "old report"
    assert any("moved to" in line and ".superseded-" in line for line in summary.lines())


# -- rerun ---------------------------------------------------------------------------------
def test_rerun_exits_3_when_the_stored_extrema_are_not_reproduced(tmp_path, capsys,
                                                                  null_stream):
    camp = _own_library_campaign(tmp_path, cases=4)
    out = tmp_path / "out"
    run_campaign(load_config(camp / "mine.toml"), out, workers=0, progress_stream=null_stream)
    code, text, _ = _cli(capsys, "rerun", out, 1)
    assert code == 0 and "identical to the campaign's" in text
    assert "identity changed" not in text
    again = run_campaign(load_config(camp / "mine.toml"), out, workers=0,
                         progress_stream=null_stream)  # same files: resumed, nothing to run
    assert again.run_cases == 0 and again.done == 4
    for curve in (camp / "curves").glob("*.csv"):  # whichever curves case 1 drew
        _flip_one_byte(curve)
    code, text, err = _cli(capsys, "rerun", out, 1)
    assert code == 3, (text, err)
    assert "differ by up to" in text and "identity changed since it ran" in text
    assert "does not reproduce" in err and "Traceback" not in err


# -- status ---------------------------------------------------------------------------------
def test_status_calls_outputs_of_fewer_cases_or_another_identity_stale(
        reference_dir, fresh_copy, small_cfg, null_stream):
    from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics
    from mcloads.reports.build import record_report_identity
    from mcloads.reports.data import load_campaign

    out = fresh_copy(reference_dir)
    compute_campaign_statistics(out, n_boot=0)
    # what build_report records after writing report.html (the rendering itself is not
    # needed here: it is tested in tests/reports)
    (out / "report.html").write_text("<html></html>")
    (out / "concurrent_loads.csv").write_text("interface\n")
    record_report_identity(out, load_campaign(out), {"html": out / "report.html",
                                                     "concurrent": out / "concurrent_loads.csv"})
    lines = campaign_status(out)
    assert "statistics.parquet: current" in lines and "report.html: current" in lines
    assert "concurrent_loads.csv: current" in lines
    (out / "report.pdf").write_bytes(b"%PDF-")  # no record: made by an older mcloads
    assert any(line.startswith("report.pdf: present, coverage not recorded")
               for line in campaign_status(out))
    # extended by one batch without statistics or report (run --cases 32 --no-report)
    run_campaign(small_cfg(cases=SMALL_CASES + 8), out, workers=0, progress_stream=null_stream)
    text = "\n".join(campaign_status(out))
    assert re.search(r"^statistics\.parquet: stale: made from 24 cases \(3 of the 4 batches",
                     text, flags=re.M), text
    assert re.search(r"^report\.html: stale: made from 3 of the 4 batches", text, flags=re.M)
    assert re.search(r"^concurrent_loads\.csv: stale: made from 3 of the 4", text, flags=re.M)
    assert "holds 32 cases" in text
    # another identity recorded (e.g. a data file changed and the record was rewritten)
    rec = out / "campaign.toml"
    rec.write_text(re.sub(r'^config_hash = "[0-9a-f]+"', 'config_hash = "0123456789ab"',
                          rec.read_text(), count=1, flags=re.M))
    text = "\n".join(campaign_status(out))
    assert re.search(r"^statistics\.parquet: stale: made from 24 cases of config hash", text,
                     flags=re.M), text
    assert re.search(r"^report\.html: stale: made for config hash", text, flags=re.M)


def test_hash_covers_user_soundings_trajectory_and_aero_tables(tmp_path):
    """flight winds: a user wind database, trajectory and aerodynamic table are hashed by
    contents (the shipped ones are not: test_shipped_examples_keep_their_former_hash)."""
    from mcloads.inputs.flight import default_aero_path, default_trajectory_path
    from mcloads.inputs.winds import default_database_folder

    (tmp_path / "db").mkdir()
    shipped = Path(str(default_database_folder()))
    for name in ("syn_000.csv", "syn_001.csv", "syn_002.csv"):
        shutil.copy(shipped / name, tmp_path / "db" / name)
    shutil.copy(default_trajectory_path(), tmp_path / "traj.csv")
    shutil.copy(default_aero_path(), tmp_path / "aero.csv")
    text = example_text("flight-winds")
    for old, new in (('database = "default"', 'database = "db"'),
                     ('trajectory = "default"', 'trajectory = "traj.csv"'),
                     ('aero_coefficients = "default"', 'aero_coefficients = "aero.csv"')):
        assert text.count(old) == 1
        text = text.replace(old, new)
    (tmp_path / "fw.toml").write_text(text)
    cfg = load_config(tmp_path / "fw.toml")
    kinds = {k: v["kind"] for k, v in cfg.data_files.items()}
    assert kinds == {"db/syn_000.csv": "wind sounding", "db/syn_001.csv": "wind sounding",
                     "db/syn_002.csv": "wind sounding", "traj.csv": "trajectory",
                     "aero.csv": "aerodynamic table"}
    before = cfg.config_hash
    for name in ("db/syn_001.csv", "traj.csv", "aero.csv"):
        path = tmp_path / name
        data = path.read_bytes()
        path.write_bytes(data + b"\n")  # one byte more (a blank line: still valid)
        assert load_config(tmp_path / "fw.toml").config_hash != before, name
        path.write_bytes(data)
        assert load_config(tmp_path / "fw.toml").config_hash == before, name
