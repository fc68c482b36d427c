"""Shared fixtures: a small, fast liftoff campaign and its synchronous reference run.

The small campaign is the default ``liftoff.toml`` with a 1.2 s duration, a short hold
(release near 0.53 s, so release and liftoff happen inside the run), 24 cases in batches
of 8. ``cases`` and ``[run]`` do not enter the config hash, so runs with other case counts
or batch sizes are the same campaign (resume and extension).
"""

from __future__ import annotations

import io
import os
import shutil
from pathlib import Path

import pandas as pd
import pytest

from small_campaign import DEFAULT_CASES, SMALL_BATCH, SMALL_CASES, VENV_BIN, small_campaign_text  # noqa: F401

# The suite runs two test processes on two cores already: reports draw their figures in
# their own process (no drawing helper, mcloads.reports.drawing); tests/reports/
# test_drawing.py turns the helper on where it is the subject.
os.environ.setdefault("MCLOADS_REPORT_WORKERS", "0")


@pytest.fixture(scope="session")
def small_config_path(tmp_path_factory) -> Path:
    """Path of the small campaign TOML (24 cases, batches of 8, 1.2 s)."""
    path = tmp_path_factory.mktemp("config") / "small.toml"
    path.write_text(small_campaign_text())
    return path


@pytest.fixture
def small_cfg(small_config_path):
    """``load_config(overrides)`` of the small campaign, as a function."""
    from mcloads.campaign.config import load_config

    def make(**overrides):
        return load_config(small_config_path, overrides=overrides or None)
    return make


@pytest.fixture(scope="session")
def reference_dir(small_config_path, tmp_path_factory) -> Path:
    """The small campaign run synchronously (workers=0) once per session: the reference."""
    from mcloads.campaign.config import load_config
    from mcloads.campaign.runner import run_campaign

    out = tmp_path_factory.mktemp("reference") / "run"
    summary = run_campaign(load_config(small_config_path), out, workers=0,
                           progress_stream=io.StringIO())
    assert summary.done == SMALL_CASES and summary.failed == 0
    return out


@pytest.fixture(scope="session")
def default_campaign_dir(tmp_path_factory) -> Path:
    """The embedded default liftoff campaign (``mcloads run`` with no config: 3.5 s, every
    item) at 64 cases, run synchronously once per session, with its statistics written
    (no bootstrap bands). Shared read-only by the end-to-end statistics tests."""
    from mcloads.campaign.config import load_config
    from mcloads.campaign.runner import run_campaign
    from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics

    out = tmp_path_factory.mktemp("default-campaign") / "run"
    summary = run_campaign(load_config(None, overrides={"cases": DEFAULT_CASES}), out, workers=0,
                           progress_stream=io.StringIO())
    assert summary.done == DEFAULT_CASES and summary.failed == 0
    compute_campaign_statistics(out, n_boot=0)
    return out


@pytest.fixture
def fresh_copy(tmp_path):
    """Copy a campaign directory to a new place (tests that modify it)."""
    def copy(src: Path, name: str = "copy") -> Path:
        dst = tmp_path / name
        shutil.copytree(src, dst)
        return dst
    return copy


def results(out_dir: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    from mcloads.campaign.store import CampaignStore

    store = CampaignStore(out_dir)
    return store.read_extrema(), store.read_events()


def assert_same_results(a: Path, b: Path, cases=None) -> None:
    """Bitwise-identical extrema and events of two campaign directories (optionally of a
    subset of case ids)."""
    (ea, va), (eb, vb) = results(a), results(b)
    if cases is not None:
        cases = set(cases)
        ea, eb = (x[x["case_id"].isin(cases)].reset_index(drop=True) for x in (ea, eb))
        va, vb = (x[x["case_id"].isin(cases)].reset_index(drop=True) for x in (va, vb))
    assert len(ea) > 0
    pd.testing.assert_frame_equal(ea, eb, check_exact=True)
    pd.testing.assert_frame_equal(va, vb, check_exact=True)


@pytest.fixture
def same_results():
    return assert_same_results


@pytest.fixture
def null_stream():
    return io.StringIO()
