"""What a loads engineer receives from the default campaign: signable design values, with
the interfaces' design loads first (issue 12). The 16-case smoke run is checked in
test_smoke_cli.py; larger runs by ``benchmarks/audit_design_values.py``."""

from __future__ import annotations

import pandas as pd

from mcloads.campaign.statistics.campaign_stats import summary_lines
from small_campaign import DEFAULT_CASES, design_value_problems


def test_no_absurd_and_no_unconservative_design_value(default_campaign_dir):
    st = pd.read_parquet(default_campaign_dir / "statistics.parquet")
    assert int(st["n"].max()) == DEFAULT_CASES
    problems = design_value_problems(st)
    for side in ("max", "min"):
        assert problems[side] == {"beyond": [], "inside": [], "no_value": []}, side
    # the rule below N_FIT_MIN is the small-n one, and says so on every row
    assert set(st.loc[~st["zero"], "design_basis_max"]) <= {"small-n", "observed-extreme", "component"}


def test_governing_list_opens_with_the_interfaces_design_loads(default_campaign_dir):
    st = pd.read_parquet(default_campaign_dir / "statistics.parquet")
    lines = summary_lines({"statistics": st})
    assert lines[1].strip() == "interface atlas_centaur (Sta 412) design loads:"
    block = lines[2:lines.index("  interface centaur_surveyor (Sta 173) design loads:")]
    first = [ln.split(":")[0].strip() for ln in block[:6]]
    assert first[:2] == ["P_21-22_at21", "P_21-22_at21"]  # compression, then tension side
    text = "\n".join(block)
    for item in ("M_21-22_at21:res", "V_21-22_at21:res", "PEQ_21-22_at21:comp", "PEQ_21-22_at21:tens"):
        assert f"{item}:" in text, item
    by_item = st.set_index("item")
    for ln in block[:6]:  # each line: design value, basis, observed extreme with case and time
        name = ln.strip().split(": ")[0]
        side = "min" if "(min," in ln else "max"
        r = by_item.loc[name]
        assert f"{r[f'design_{side}']:.4g}" in ln and f"case {int(r[f'{side}_case'])}" in ln
        assert f"t = {r[f't_{side}']:.4g} s" in ln and r[f"design_basis_{side}"] in ln


def test_vehicle_coverage_benchmark_runs_on_a_campaign(default_campaign_dir, capsys):
    """benchmarks/bench_vehicle_coverage.py (the coverage of the rule on the vehicle's own
    loads, docs/statistics.md) on the session campaign: 4 windows of 16 cases, each a
    campaign's design value from the same rule as statistics.parquet."""
    import json
    import sys
    from pathlib import Path

    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    try:
        import bench_vehicle_coverage as bvc
    finally:
        sys.path.pop(0)
    from mcloads.campaign.statistics.design import design_values
    from mcloads.campaign.store import CampaignStore

    assert bvc.main([str(default_campaign_dir), "--n", "16",
                     "--items", "P_21-22_at21:min", "M_21-22_at21:res:max"]) == 0
    rows = [json.loads(ln) for ln in capsys.readouterr().out.splitlines()]
    assert rows[0]["measurement"] == "reference" and rows[0]["cases"] == DEFAULT_CASES
    cov = {(r["item"], r["side"]): r for r in rows[1:]}
    assert set(cov) == {("P_21-22_at21", "min"), ("M_21-22_at21:res", "max")}
    # the same numbers by hand: the windows' design values against the empirical quantile
    _, names, arr, _ = CampaignStore(default_campaign_dir).extrema_arrays()
    x = arr["min"][:, list(names).index("P_21-22_at21")]
    q = -np.quantile(-x, bvc.P)
    d = design_values(x.reshape(4, 16).T, "min").value
    r = cov[("P_21-22_at21", "min")]
    assert r["windows"] == 4 and r["reference"] == round(q, 6)
    assert r["coverage_pct"] == round(100 * float(np.mean(d <= q)), 1)
    assert r["basis"] == {"small-n": 4} or set(r["basis"]) <= {"small-n", "observed-extreme"}


def test_vehicle_coverage_benchmark_all_items_mode(default_campaign_dir, capsys):
    """``--all``: every distinct item-side (zero-range columns and exact copies left out)."""
    import json
    import sys
    from pathlib import Path

    import numpy as np

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    try:
        import bench_vehicle_coverage as bvc
    finally:
        sys.path.pop(0)
    x = np.array([[1.0, 1.0, 2.0, 5.0], [2.0, 2.0, 2.0, 6.0], [3.0, 3.0, 2.0, 5.0]])
    assert bvc.distinct_columns(x) == [0, 3]  # column 1 copies 0, column 2 is constant
    assert bvc.main([str(default_campaign_dir), "--all", "--n", "16"]) == 0
    out = json.loads(capsys.readouterr().out.splitlines()[-1])
    assert out["measurement"] == "all_items_coverage" and out["windows"] == 4
    assert 1000 < out["item_sides"] < 2 * 1502  # distinct, both sides
    shares = [out["share_below_pct"][t] for t in ("50", "70", "80", "85")]
    assert shares == sorted(shares) and 0 <= shares[0] and shares[-1] <= 100
