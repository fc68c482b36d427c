"""Readers whose memory and time do not grow with the long extrema table (issue 18, item 7):
the dense streamed reader the statistics use, and the batch-record summaries that
``mcloads status`` and the end of a run read instead of the parts."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from mcloads.campaign import store as store_mod
from mcloads.campaign.status import campaign_status
from mcloads.campaign.store import CampaignStore, DamagedPartError, extrema_frame

COLS = ("max", "min", "t_max", "t_min")


def _frame(ids, items, rng):
    shape = (len(ids), len(items))
    return extrema_frame(ids, items, rng.normal(size=shape), rng.normal(size=shape),
                         rng.uniform(size=shape), rng.uniform(size=shape))


def _write(st, part, ext, events=None):
    ids = sorted(set(ext["case_id"]))
    ev = events if events is not None else pd.DataFrame(
        {"case_id": ids, "event": "liftoff", "time": [0.1 * c for c in ids]})
    fl = pd.DataFrame({"case_id": pd.Series([], dtype="int64"), "error": [], "traceback": []})
    st.write_batch(part, ext, ev, fl, units={})


def _pivoted(st, order):
    """What the statistics built before: the long table, deduplicated, pivoted."""
    ext = st.read_extrema()
    ext = ext[~ext.duplicated(["case_id", "item"], keep="first")]
    present = sorted(ext["item"].unique())
    items = [n for n in order if n in set(present)]
    items += [n for n in present if n not in set(items)]
    wide = ext.pivot(index="case_id", columns="item", values=list(COLS)).sort_index()
    return (wide.index.to_numpy(), items,
            {c: wide[c].reindex(columns=items).to_numpy(dtype=float) for c in COLS})


def _assert_same(st, order):
    ids, items, arrays, _ = st.extrema_arrays(order=order)
    ref_ids, ref_items, ref = _pivoted(st, order)
    assert ids.tolist() == ref_ids.tolist()
    assert items == ref_items
    for c in COLS:
        np.testing.assert_array_equal(arrays[c], ref[c])  # bits, NaN where a case lacks one
        assert arrays[c].dtype == np.float64
        assert arrays[c].flags["F_CONTIGUOUS"]  # one layout: reductions over cases pairwise


def test_dense_reader_equals_the_pivoted_long_table(tmp_path):
    rng = np.random.default_rng(1)
    st = CampaignStore(tmp_path)
    st.prepare()
    # parts out of case order, an item missing from one part, an item the order lacks
    _write(st, 0, _frame([5, 3, 4], ["b", "a", "c"], rng))
    _write(st, 1, _frame([0, 2], ["a", "b"], rng))
    _write(st, 2, _frame([1, 7], ["c", "z", "a", "b"], rng))
    _assert_same(st, order=["c", "a", "b"])
    _assert_same(st, order=["a"])  # "b", "c", "z" follow by name
    _assert_same(st, order=())
    _assert_same(st, order=["q", "b", "a", "c"])  # an ordered item with no rows is left out


def test_dense_reader_keeps_the_first_of_repeated_rows_in_part_order(tmp_path):
    rng = np.random.default_rng(2)
    st = CampaignStore(tmp_path)
    st.prepare()
    first = _frame([0, 1], ["a", "b"], rng)
    again = _frame([1, 2], ["a", "b"], rng)  # case 1 a second time, in a later part
    within = pd.concat([_frame([3], ["a", "b"], rng), _frame([3], ["a"], rng)])
    _write(st, 0, first)
    _write(st, 1, again)
    _write(st, 2, within.reset_index(drop=True))
    ids, items, arrays, dup = st.extrema_arrays(order=["a", "b"])
    assert dup == 3  # case 1: a and b; case 3: a
    assert arrays["max"][1, 0] == first["max"].iloc[2]  # case 1, item a, from part 0
    _assert_same(st, order=["a", "b"])


def test_dense_reader_honours_an_early_stop(tmp_path):
    rng = np.random.default_rng(3)
    st = CampaignStore(tmp_path)
    st.prepare()
    _write(st, 0, _frame([0, 1, 2], ["a", "b"], rng))
    _write(st, 1, _frame([3, 4, 5], ["a", "b"], rng))
    st.write_stop({"stopped_at": 4, "reason": "converged"})
    ids, _, arrays, _ = st.extrema_arrays(order=["a", "b"])
    assert ids.tolist() == [0, 1, 2, 3] and arrays["max"].shape == (4, 2)
    _assert_same(st, order=["a", "b"])


def test_dense_reader_reads_a_directory_written_before_batch_records(tmp_path):
    rng = np.random.default_rng(4)
    st = CampaignStore(tmp_path)
    st.prepare()
    _write(st, 0, _frame([2, 0], ["a", "b"], rng))
    _write(st, 1, _frame([1], ["b", "a"], rng))
    for b in (0, 1):
        st.record_path(b).unlink()
    _assert_same(st, order=["b"])


def test_dense_reader_names_a_damaged_part(tmp_path):
    rng = np.random.default_rng(5)
    st = CampaignStore(tmp_path)
    st.prepare()
    _write(st, 0, _frame([0, 1], ["a"], rng))
    _write(st, 1, _frame([2, 3], ["a"], rng))
    path = st.part_path("extrema", 1)
    data = bytearray(path.read_bytes())
    data[len(data) // 2] ^= 0xFF
    path.write_bytes(bytes(data))
    with pytest.raises(DamagedPartError, match="part-00001.parquet"):
        st.extrema_arrays()


def test_empty_directory_gives_empty_arrays(tmp_path):
    st = CampaignStore(tmp_path)
    st.prepare()
    ids, items, arrays, dup = st.extrema_arrays(order=["a"])
    assert len(ids) == 0 and items == [] and dup == 0
    assert arrays["max"].shape == (0, 0)


def test_status_reads_batch_records_not_parts(tmp_path, monkeypatch):
    """``mcloads status`` on a running campaign: case counts and liftoff times from the batch
    records, so it costs the same whatever the number of items; the numbers equal those
    read from the parts."""
    rng = np.random.default_rng(6)
    st = CampaignStore(tmp_path)
    st.prepare()
    (tmp_path / "campaign.toml").write_text(
        '[mcloads]\ncases = 12\nseed = 1\nconfig_hash = "abc"\nunits = "in-lbf-s"\n'
        '[campaign]\nname = "scale"\n')
    times = {}
    for part, ids in enumerate(([0, 1, 2], [3, 4], [7, 5])):
        ev = pd.DataFrame({"case_id": ids, "event": "liftoff",
                           "time": rng.uniform(0.2, 0.5, len(ids))})
        times.update(zip(ids, ev["time"]))
        _write(st, part, _frame(ids, ["a", "b"], rng), events=ev)

    def no_part_reads(*a, **k):
        raise AssertionError("status read a part file")
    monkeypatch.setattr(CampaignStore, "_check_part", no_part_reads)
    lines = campaign_status(tmp_path)
    monkeypatch.undo()
    assert "cases: 7 done, 0 failed, 5 to go of 12 (running or interrupted)" in lines
    t = np.array(list(times.values()))
    assert (f"liftoff time [s]: mean {t.mean():.3f}, min {t.min():.3f}, max {t.max():.3f}"
            in lines)
    # a batch record written before the summaries existed: that batch's events part is read
    rec = json.loads(st.record_path(1).read_text())
    del rec["event_times"]
    st.record_path(1).write_text(json.dumps(rec))
    assert st.event_times("liftoff")["n"] == 7
    assert st.event_times("liftoff")["max"] == pytest.approx(t.max(), abs=0)


def test_event_summary_of_a_batch():
    ev = pd.DataFrame({"case_id": [0, 1, 1, 2], "event": ["liftoff", "liftoff", "release",
                                                           "liftoff"],
                       "time": [0.3, 0.1, 0.05, np.nan]})
    s = store_mod.event_summary(ev)
    assert s == {"liftoff": {"n": 2, "sum": pytest.approx(0.4), "min": 0.1, "max": 0.3},
                 "release": {"n": 1, "sum": 0.05, "min": 0.05, "max": 0.05}}
    assert store_mod.event_summary(ev.iloc[:0]) == {}


def test_a_batch_encoded_on_the_worker_is_written_byte_for_byte(tmp_path):
    """``dispatch.run_batch`` encodes the batch on the worker (the client then writes bytes
    only); the directory is the same bytes as a batch written from its frames."""
    from mcloads.campaign.dispatch import BatchOutput

    rng = np.random.default_rng(9)
    ext = _frame([4, 5, 6], ["a", "b", "c"], rng)
    ev = pd.DataFrame({"case_id": [4, 5, 6], "event": "liftoff", "time": [0.3, 0.31, 0.29]})
    fl = pd.DataFrame({"case_id": pd.Series([7], dtype="int64"), "error": ["RuntimeError: x"],
                       "traceback": ["tb"]})
    units = {"a": "lbf", "b": "lbf", "c": "lbf-in"}
    one, two = CampaignStore(tmp_path / "frames"), CampaignStore(tmp_path / "encoded")
    for st in (one, two):
        st.prepare()
    one.write_batch(3, ext, ev, fl, units)
    out = BatchOutput(batch=3, extrema=ext, events=ev, failures=fl).encode(units)
    assert out._frames == {"extrema": None, "events": None, "failures": None}  # bytes only
    assert out.case_ids() == [4, 5, 6] and out.case_ids("failures") == [7]
    two.write_encoded(out.batch, out.encoded)
    for kind in ("extrema", "events", "failures"):
        assert one.part_path(kind, 3).read_bytes() == two.part_path(kind, 3).read_bytes()
    assert one.record_path(3).read_bytes() == two.record_path(3).read_bytes()
    pd.testing.assert_frame_equal(out.extrema, ext)  # decoded on demand (early stop)
    pd.testing.assert_frame_equal(out.failures, fl)
