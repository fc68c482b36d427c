"""CI's smoke campaign: `mcloads run --smoke` through the console script, end to end.

The default campaign on 16 cases with local Dask workers: run, statistics, governing-case
reruns and the report; every output says it is a smoke run; the CLI says where the
results are and how long it took.
"""

import subprocess
import sys
import tomllib
from pathlib import Path

import pandas as pd
import pytest


def test_smoke_run_through_the_cli(tmp_path):
    exe = Path(sys.executable).with_name("mcloads")
    if not exe.exists():
        pytest.skip("mcloads console script not next to this interpreter")
    out = tmp_path / "smoke"
    proc = subprocess.run([str(exe), "run", "--smoke", "--workers", "2", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    text = proc.stdout
    assert "(SMOKE RUN)" in text and "16 of 16 cases done" in text
    assert f"results in {out}" in text
    assert "finished in" in text and "cases/s" in text  # the CLI's own timing summary
    record = tomllib.loads((out / "campaign.toml").read_text())["mcloads"]
    assert record["smoke"] is True and record["cases"] == 16
    for name in ("manifest.parquet", "items.parquet", "statistics.parquet", "ellipses.parquet", "envelopes.parquet",
                 "sensitivity.parquet", "convergence.parquet", "report.html", "report.pdf"):
        assert (out / name).exists(), name
    ext = pd.read_parquet(out / "extrema")
    assert ext["case_id"].nunique() == 16
    assert list((out / "histories").glob("case-*.parquet"))  # governing cases rerun
    html = (out / "report.html").read_text()
    assert "SMOKE RUN" in html
    # the interfaces' load sets for stress, each row saying it is a smoke run
    loads = pd.read_csv(out / "concurrent_loads.csv")
    assert f"mcloads: concurrent load sets: {out / 'concurrent_loads.csv'}" in text
    assert len(loads) == 12 and loads["smoke_run"].all() and (loads["n_cases"] == 16).all()
    assert set(loads["interface"]) == {"atlas_centaur", "centaur_surveyor"}
    # what the smoke run hands a reviewer: no absurd and no unconservative design value, the
    # interfaces' design loads first in the printed governing list (issue 12)
    from small_campaign import design_value_problems

    st = pd.read_parquet(out / "statistics.parquet")
    for side, found in design_value_problems(st).items():
        assert found == {"beyond": [], "inside": [], "no_value": []}, side
    assert "interface atlas_centaur (Sta 412) design loads:" in text
    assert text.index("interface atlas_centaur") < text.index("governing internal")
