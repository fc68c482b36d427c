"""Concurrent interface loads: each headline design row's load set, every load of the
interface at the instant of its observed extreme, from the governing rerun of that case.

The smoke campaign (real statistics) gets its governing reruns as ``mcloads report`` runs
them; the load sets are then checked against the campaign's own extrema (the governing
column is the observed extreme, to the bit) and against the interface identities that hold
only at one instant: V res = hypot(V pitch, V yaw), M res = hypot(M pitch, M yaw),
PEQ comp + PEQ tens = 2 P and (PEQ tens - PEQ comp) / (4 M res) = 1 / R, one R per
interface.
"""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mcloads.reports import interfaces as I
from mcloads.reports.build import _concurrent_table, _interfaces_section, concurrent_rows
from mcloads.reports.loadsets import CSV_FIXED, write_concurrent_csv
from mcloads.reports.data import load_campaign
from mcloads.reports.document import Document, Para, Table


@pytest.fixture(scope="module")
def rerun_dir(copy_campaign):
    """A smoke campaign copy with the report's governing reruns written."""
    from mcloads.campaign.rerun import governing_cases, report_history_items, rerun_case
    from mcloads.campaign.rerun import load_campaign_config
    from mcloads.campaign.runner import build_campaign_context

    d = copy_campaign("concurrent")
    ctx = build_campaign_context(load_campaign_config(d))
    keep = report_history_items(d)
    for case in governing_cases(d):
        rerun_case(d, case, ctx, items=keep)
    return d


def _by_kind(summary, name):
    """kind -> item of an interface; per-plane shear and moment as "V pitch", ..."""
    d = I.interface_items(summary, name)
    return {k + (f" {r['plane']}" if k in ("V", "M", "N") else ""): str(r["item"])
            for k, (_, r) in zip(d["kind"], d.iterrows())}


def test_load_sets_are_one_instant_of_the_governing_case(rerun_dir):
    data = load_campaign(rerun_dir)
    summary = data.item_summary()
    names = I.interface_names(I.distinct(summary))
    assert names == ["atlas_centaur", "centaur_surveyor"]
    for name in names:
        columns, rows, missing, mismatched = concurrent_rows(data, summary, name)
        assert missing == [] and mismatched == []
        # P both sides, V res, M res, PEQ compression and tension
        assert len(rows) == 6, [r[:3] for r in rows]
        item = _by_kind(summary, name)
        p, vr, mr = item["P"], item["V_res"], item["M_res"]
        vp, vy, mp, my = item["V pitch"], item["V yaw"], item["M pitch"], item["M yaw"]
        comp, tens = item["PEQ_comp"], item["PEQ_tens"]
        nax = item["N axial"]
        assert [c for c, _ in columns] == [p, vr, mr, comp, tens, vp, vy, mp, my, nax]
        inv_r = []
        for load, gov, side, _, case, t, got in rows:
            row = summary.set_index("item").loc[gov]
            assert got[gov] == float(row[side])            # the observed extreme, bitwise
            assert int(row[f"{side}_case"]) == case and float(row[f"t_{side}"]) == t
            np.testing.assert_allclose(got[vr], np.hypot(got[vp], got[vy]), rtol=1e-12)
            np.testing.assert_allclose(got[mr], np.hypot(got[mp], got[my]), rtol=1e-12)
            np.testing.assert_allclose(got[comp] + got[tens], 2 * got[p], rtol=1e-12,
                                       atol=1e-9 * abs(got[mr]))
            inv_r.append((got[tens] - got[comp]) / (4 * got[mr]))
            assert 0 < got[nax] < 5                  # 1 + a_x/g on a liftoff
        # one radius per interface: the one items.parquet's label states ("R = 60")
        label = str(summary.set_index("item").loc[comp, "label"])
        radius = float(re.search(r"R = ([\d.]+)", label).group(1))
        np.testing.assert_allclose(1 / np.asarray(inv_r), radius, rtol=1e-9)


def _section_blocks(data):
    doc = Document("t", "s")
    _interfaces_section(doc, data, data.item_summary())
    return [b for s in doc.sections for b in s.blocks]


def test_section_1_shows_the_load_sets_after_each_design_table(rerun_dir):
    blocks = _section_blocks(load_campaign(rerun_dir))
    tables = [b for b in blocks if isinstance(b, Table)]
    caps = [t.caption.split(":")[0] for t in tables]
    assert caps == ["Design loads at interface Atlas/Centaur Sta 412 (atlas_centaur)",
                    "Concurrent loads at interface Atlas/Centaur Sta 412 (atlas_centaur)",
                    "Design loads at interface Centaur/Surveyor Sta 173 (centaur_surveyor)",
                    "Concurrent loads at interface Centaur/Surveyor Sta 173 (centaur_surveyor)"]
    conc = tables[1]
    assert conc.columns[:4] == ["Load", "Side", "Case", "Time [s]"]
    assert conc.columns[4:7] == ["P [lbf]", "V res [lbf]", "M res [lbf-in]"]
    assert conc.columns[-1] == "N [g]"
    assert [r[:2] for r in conc.rows][:2] == [["Axial force P", "compression"],
                                              ["Axial force P", "least compression"]]
    assert not any(isinstance(b, Para) and "Concurrent loads:" in b.text for b in blocks)


def test_missing_and_mismatched_histories_are_said(rerun_dir, tmp_path):
    import shutil

    d = tmp_path / "camp"
    shutil.copytree(rerun_dir, d)
    data = load_campaign(d)
    summary = data.item_summary()
    _, rows, _, _ = concurrent_rows(data, summary, "atlas_centaur")
    (_, gov, _, _, case, t, _), (_, _, _, _, case2, _, _) = rows[0], rows[2]
    assert case2 != case
    # a history that no longer reproduces the observed extreme at its instant
    path = data.history_path(case)
    tab = pq.read_table(path)
    col = tab.column(gov).to_numpy().copy()
    k = int(np.flatnonzero(tab.column("t").to_numpy() == t)[0])
    col[k] *= 1.5
    tab = tab.set_column(tab.schema.get_field_index(gov), gov, pa.array(col))
    pq.write_table(tab, path)
    data.history_path(case2).unlink()                 # and one without its history
    data = load_campaign(d)
    _, rows, missing, mismatched = concurrent_rows(data, summary, "atlas_centaur")
    assert case2 in missing and case2 not in [r[4] for r in rows]
    assert [(i, c) for i, c, _, _ in mismatched] == [(gov, case)]
    text = " ".join(b.text for b in _section_blocks(data) if isinstance(b, Para))
    assert f"{gov} in case {case}" in text and "do not use these rows" in text
    assert f"{case2}" in text and "have no history at their instant" in text


def test_history_at_reads_one_grid_step(rerun_dir):
    data = load_campaign(rerun_dir)
    case = int(sorted(p.stem for p in (rerun_dir / "histories").glob("case-*"))[0][5:])
    df = pd.read_parquet(data.history_path(case))
    item = [c for c in df.columns if c.startswith("P_")][0]
    k = len(df) // 3
    t = float(df["t"].iloc[k])
    assert data.history_at(case, [item, "no-such-item"], t) == {item: float(df[item].iloc[k])}
    assert data.history_at(case, [item], t + 0.4 * (df["t"].iloc[1] - df["t"].iloc[0])) is None
    assert data.history_at(case + 10**6, [item], t) is None      # no history file


def test_an_interface_with_one_load_has_no_load_set_table(rerun_dir):
    """An axial-only event (engine shutdown) records P alone at its interfaces: a "set" of
    one load would repeat the design table, so none is shown."""
    data = load_campaign(rerun_dir)
    summary = data.item_summary()
    p_only = summary[(summary["interface"].fillna("") != "atlas_centaur")
                     | (summary["item"] == "P_21-22_at21")]
    doc = Document("t", "s")
    sub = doc.section("x", "x")
    _concurrent_table(doc, sub, data, p_only, "atlas_centaur", "Sta 412")
    assert sub.blocks == []
    _concurrent_table(doc, sub, data, summary, "atlas_centaur", "Sta 412")
    assert [type(b) for b in sub.blocks] == [Table]


def test_a_damaged_history_is_noted_once_never_fatal(rerun_dir, tmp_path):
    import shutil

    d = tmp_path / "camp"
    shutil.copytree(rerun_dir, d)
    data = load_campaign(d)
    path = sorted((d / "histories").glob("case-*.parquet"))[0]
    case = int(path.stem[5:])
    path.write_bytes(b"not a parquet file")
    assert data.history_at(case, ["P_21-22_at21"], 0.5) is None
    assert data.history(case, "P_21-22_at21") is None
    hits = [n for n in data.notes if path.name in n]
    assert len(hits) == 1 and "unreadable" in hits[0]


def _read_csv(path):
    import csv

    with open(path, newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], rows[1:]


def test_load_sets_file_holds_the_report_rows_at_full_precision(rerun_dir, tmp_path):
    """``concurrent_loads.csv``: the rows of every interface's load-set table, each value
    read back the same double as the history's (so the governing column is the observed
    extreme, bitwise), units in every load heading; a label with a comma and quotes stays
    one field."""
    data = load_campaign(rerun_dir)
    summary = data.item_summary()
    titles = {"atlas_centaur": 'Sta 412, "A/C"', "centaur_surveyor": "=HYPERLINK(\"x\")"}
    path = write_concurrent_csv(tmp_path, data, summary, titles)
    assert path == tmp_path / "concurrent_loads.csv"
    header, body = _read_csv(path)
    assert header[:len(CSV_FIXED)] == list(CSV_FIXED)
    loads = header[len(CSV_FIXED):]
    assert loads[:5] == ["P [lbf]", "V res [lbf]", "M res [lbf-in]", "PEQ comp [lbf]",
                         "PEQ tens [lbf]"] and loads[-1] == "N [g]"
    assert all(re.search(r" \[[^\]]+\]$", h) for h in loads), loads
    by_item = summary.set_index("item")
    seen = 0
    for name, title in titles.items():
        columns, rows, _, _ = concurrent_rows(data, summary, name)
        mine = [r for r in body if r[header.index("interface")] == name]
        assert len(mine) == len(rows) == 6
        for r, (load, gov, side, side_text, case, t, got) in zip(mine, rows):
            rec = dict(zip(header, r))
            label = "'" + title if title.startswith("=") else title    # never a formula
            assert (rec["interface_label"], rec["load"], rec["side"], rec["governing_item"],
                    int(rec["case_id"]), float(rec["time [s]"])) == (label, load, side_text,
                                                                     gov, case, t)
            assert rec["reproduces_extreme"] == "True"
            # the campaign, flagged a smoke run on every row, and the row's design value
            assert (rec["campaign"], rec["smoke_run"], rec["config_hash"], rec["n_cases"]) \
                == (data.name, "True", data.record["config_hash"],
                    str(data.statistics_meta["n_cases"]))
            assert float(rec["design_value"]) == float(by_item.loc[gov, f"design_{side}"])
            assert rec["design_unit"] == by_item.loc[gov, "unit"]
            assert rec["design_basis"] == by_item.loc[gov, f"design_basis_{side}"]
            for item, head in columns:
                assert float(rec[head]) == got[item]          # the same double
            gov_head = dict(columns)[gov]
            assert float(rec[gov_head]) == float(by_item.loc[gov, side])
            seen += 1
    assert seen == len(body) == 12


def test_load_sets_file_flags_a_history_that_differs_and_is_removed_when_empty(
        rerun_dir, tmp_path):
    import shutil

    d = tmp_path / "camp"
    shutil.copytree(rerun_dir, d)
    data = load_campaign(d)
    summary = data.item_summary()
    _, rows, _, _ = concurrent_rows(data, summary, "atlas_centaur")
    _, gov, _, _, case, t, _ = rows[0]
    path = data.history_path(case)
    tab = pq.read_table(path)
    col = tab.column(gov).to_numpy().copy()
    col[int(np.flatnonzero(tab.column("t").to_numpy() == t)[0])] *= 1.5
    pq.write_table(tab.set_column(tab.schema.get_field_index(gov), gov, pa.array(col)), path)
    data = load_campaign(d)
    out = write_concurrent_csv(d, data, summary, {"atlas_centaur": "Sta 412"})
    header, body = _read_csv(out)
    col = header.index
    flags = {(r[col("governing_item")], int(r[col("case_id")])): r[col("reproduces_extreme")]
             for r in body}
    assert flags[(gov, case)] == "False"
    assert sum(v == "False" for v in flags.values()) == 1
    # no interface with a load set: no file, and the earlier one is gone (it would
    # disagree with the report)
    assert write_concurrent_csv(d, data, summary, {}) is None
    assert not out.exists()
