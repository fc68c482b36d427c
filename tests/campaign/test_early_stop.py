"""Early stop of ``mcloads run`` on converged interface design values ([statistics] stop).

The stop N must not depend on the dispatch (workers, batch size, completion order), the
campaign's results must be exactly the case-id prefix [0, N_stop), and a stop option that
never triggers must run every case. The expected N is recomputed here independently, from
a full run's extrema with the design rule and the relative-change definition.
"""

import io
import shutil

import numpy as np
import pandas as pd
import pytest

from mcloads.campaign.config import load_config
from mcloads.campaign.runner import run_campaign
from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics
from mcloads.campaign.statistics.convergence import interface_item_names
from mcloads.campaign.statistics.design import design_values
from mcloads.campaign.status import campaign_status
from mcloads.campaign.store import CampaignStore
from mcloads.models.errors import InputError

from small_campaign import small_campaign_text

CASES = 48
STOP = "stop = { tolerance = 0.3, checkpoints = 2, every = 8, min_cases = 8 }"
NEVER = "stop = { tolerance = 1e-9, checkpoints = 2, every = 8, min_cases = 8 }"


def _config(tmp_path, stop_line, name="c.toml", cases=CASES, batch_size=8):
    text = small_campaign_text(cases=cases, batch_size=batch_size)
    text = text.replace("[statistics]\n", f"[statistics]\n{stop_line}\n", 1)
    path = tmp_path / name
    path.write_text(text)
    return load_config(path)


def _expected_stop(out_dir, tol, k, every, min_cases, n_cases):
    """The first N = min_cases + j every at which every monitored design value (both sides)
    moved by less than tol, relative to the newer value, over each of the last k steps."""
    store = CampaignStore(out_dir)
    names = interface_item_names(pd.read_parquet(out_dir / "items.parquet"))
    assert len(names) >= 10
    ext = store.read_extrema(items=names)
    hist, ns = [], list(range(min_cases, n_cases + 1, every))
    for n in ns:
        e = ext[ext["case_id"] < n]
        w = e.pivot(index="case_id", columns="item", values=["max", "min"]).sort_index()
        hist.append(np.concatenate([design_values(w["max"][names].to_numpy(float), "max").value,
                                    design_values(w["min"][names].to_numpy(float), "min").value]))
    h = np.array(hist)
    for i in range(k, len(ns)):
        win = h[i - k:i + 1]
        keep = ~np.all(np.isnan(win), axis=0)
        b = win[:, keep]
        ok = all(np.all((np.abs(b[j + 1] - b[j]) == 0) | (np.abs(b[j + 1] - b[j]) < tol * np.abs(b[j + 1])))
                 for j in range(k))
        if ok:
            return ns[i]
    return None


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("early")
    out = {}
    never = _config(tmp, NEVER, "never.toml")
    out["never"] = (run_campaign(never, tmp / "never", workers=0, progress_stream=io.StringIO()),
                    tmp / "never")
    for name, workers, batch in (("sync", 0, 8), ("one", 1, 8), ("two", 2, 6)):
        cfg = _config(tmp, STOP, f"{name}.toml", batch_size=batch)
        out[name] = (run_campaign(cfg, tmp / name, workers=workers, progress_stream=io.StringIO()),
                     tmp / name)
    out["tmp"] = tmp
    return out


def test_stop_never_triggering_runs_every_case(runs):
    summary, d = runs["never"]
    assert summary.stopped_at is None and summary.done == CASES
    assert not CampaignStore(d).stop_path.exists()
    assert len(CampaignStore(d).completed_cases()) == CASES


def test_stop_n_is_the_independent_one_and_the_same_for_every_dispatch(runs):
    expected = _expected_stop(runs["never"][1], 0.3, 2, 8, 8, CASES)
    assert expected is not None and expected < CASES  # the option triggers on this campaign
    for name in ("sync", "one", "two"):
        summary, d = runs[name]
        assert summary.stopped_at == expected, name
        assert f"early stop at N = {expected}" in "\n".join(summary.lines())
        rec = CampaignStore(d).read_stop()
        assert rec["stopped_at"] == expected and rec["rule"]["tolerance"] == 0.3
        # the campaign is exactly the prefix [0, N_stop), whatever was in flight
        assert CampaignStore(d).completed_cases() == set(range(expected))
        ext = CampaignStore(d).read_extrema()
        assert sorted(ext["case_id"].unique()) == list(range(expected))


def test_statistics_of_a_stopped_campaign_identical_across_dispatch(runs):
    n_stop = runs["sync"][0].stopped_at
    a = compute_campaign_statistics(runs["sync"][1], n_boot=0)["statistics"]
    assert int(a["n"].max()) == n_stop
    for other in ("one", "two"):  # 1 and 2 Dask workers (other batch size) against in-process
        b = compute_campaign_statistics(runs[other][1], n_boot=0)["statistics"]
        pd.testing.assert_frame_equal(a, b, check_exact=True)
        for s in ("max", "min"):
            assert np.array_equal(a[f"design_{s}"].to_numpy(float), b[f"design_{s}"].to_numpy(float),
                                  equal_nan=True)
            assert list(a[f"design_basis_{s}"]) == list(b[f"design_basis_{s}"])
    # and equal to the statistics of the full (never-stopping) run cut to the same prefix
    cut = runs["tmp"] / "cut"
    shutil.copytree(runs["never"][1], cut)
    CampaignStore(cut).write_stop({"stopped_at": n_stop, "reason": "test"})
    c = compute_campaign_statistics(cut, n_boot=0, write=False)["statistics"]
    pd.testing.assert_frame_equal(c, a, check_exact=True)


def test_resume_of_a_stopped_campaign_does_nothing_and_says_so(runs):
    tmp = runs["tmp"]
    n_stop = runs["sync"][0].stopped_at
    before = sorted(CampaignStore(runs["sync"][1]).completed_batches())
    cfg = _config(tmp, STOP, "sync-more.toml", cases=CASES + 16)  # more cases, same stop option
    s = run_campaign(cfg, runs["sync"][1], workers=0, progress_stream=io.StringIO())
    assert s.stopped_at == n_stop and s.run_cases == 0 and s.cases == n_stop
    assert "nothing to run" in "\n".join(s.lines())
    assert sorted(CampaignStore(runs["sync"][1]).completed_batches()) == before
    status = "\n".join(campaign_status(runs["sync"][1]))
    assert f"early stop at N = {n_stop}" in status and "0 to go" in status


@pytest.mark.parametrize("stop, key, expected", [
    ("stop = { tolerance = 0.0 }", "tolerance", "a number > 0.0"),
    ("stop = { tolerance = \"1 %\" }", "tolerance", "a number"),
    ("stop = { checkpoints = 0 }", "checkpoints", "an integer >= 1"),
    ("stop = { every = 2.5 }", "every", "an integer"),
    ("stop = { min_cases = 2 }", "min_cases", "an integer >= 3"),
    ("stop = { patience = 3 }", "patience", "unknown key"),
    ("stop = 0.01", "[statistics.stop]", "a table"),
])
def test_bad_stop_keys_are_input_errors_naming_file_and_key(tmp_path, stop, key, expected):
    with pytest.raises(InputError) as err:
        _config(tmp_path, stop)
    msg = str(err.value)
    assert "c.toml" in msg and key in msg and expected in msg


def test_stop_defaults(tmp_path):
    cfg = _config(tmp_path, "stop = {}")
    assert cfg.statistics.stop.as_dict() == {"tolerance": 0.01, "checkpoints": 3, "every": 100,
                                             "min_cases": 300}
    assert _config(tmp_path, "", "none.toml").statistics.stop is None
