"""Statistics and files a resumed or extended campaign must not reuse stale or leave behind."""

from __future__ import annotations

import os
import stat
import shutil

import pandas as pd

from mcloads.campaign import cli
from mcloads.campaign.runner import run_campaign
from mcloads.campaign.store import CampaignStore, write_table


def test_statistics_recomputed_after_extension_and_partial_stats_said(small_cfg, reference_dir,
                                                                      tmp_path, null_stream, capsys):
    out = tmp_path / "run"
    shutil.copytree(reference_dir, out)  # 24 cases, no statistics yet
    for p in sorted((out / "extrema").glob("part-*.parquet"))[1:]:  # keep batch 0 (8 cases)
        for kind in ("extrema", "events", "failures"):
            (out / kind / p.name).unlink(missing_ok=True)
    assert cli.main(["stats", str(out)]) in (0, None)
    text = capsys.readouterr().out
    assert "PARTIAL statistics: 8 of 24 planned cases completed" in text
    assert cli._statistics_current(out)  # just computed: current
    run_campaign(small_cfg(), out, workers=0, progress_stream=null_stream)  # like --no-report
    assert cli._statistics_current(out) is False  # 24 cases now, statistics of 8
    cli._stats(out)
    assert cli._statistics_current(out)
    assert int(pd.read_parquet(out / "statistics.parquet")["n"].max()) == 24
    assert "PARTIAL" not in capsys.readouterr().out


def test_atomic_files_get_the_umask_mode(tmp_path):
    path = tmp_path / "t.parquet"
    write_table(pd.DataFrame({"a": [1.0]}), path)
    mask = os.umask(0o022)
    os.umask(mask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask


def test_resume_cleanup_removes_interrupted_history_and_table_writes(reference_dir, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(reference_dir, out)
    (out / "histories").mkdir(exist_ok=True)
    junk = [out / "histories" / ".case-000003.parquet.abc123.tmp", out / ".statistics.parquet.x.tmp"]
    for p in junk:
        p.write_bytes(b"partial")
    keep = out / "histories" / "case-000003.parquet"
    keep.write_bytes(b"x")
    removed = CampaignStore(out).clean_incomplete()
    assert all(not p.exists() for p in junk) and set(junk) <= set(removed)
    assert keep.exists()


def test_report_of_a_directory_without_completed_cases_is_a_clear_error(reference_dir, tmp_path,
                                                                        capsys):
    out = tmp_path / "run"
    shutil.copytree(reference_dir, out)
    for kind in ("extrema", "events", "failures"):
        shutil.rmtree(out / kind, ignore_errors=True)
    assert cli.main(["report", str(out)]) == 2
    assert "no completed case" in capsys.readouterr().err
    cli._post_run(out)  # the end of a run where every case failed: said, no traceback
    assert "no case completed" in capsys.readouterr().err
    assert not (out / "report.html").exists()
