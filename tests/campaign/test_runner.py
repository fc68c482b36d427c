"""run_campaign: resume by case ids (any batch size), hash refusal, extension, summary."""

import re

import pandas as pd
import pytest

from mcloads.campaign.config import load_config
from mcloads.campaign.runner import run_campaign
from mcloads.campaign.store import CampaignStore, StoreError

from small_campaign import SMALL_CASES, small_campaign_text


class Stop(Exception):
    pass


def _stop_after(n_batches):
    seen = []

    def hook(out):
        seen.append(out.batch)
        if len(seen) >= n_batches:
            raise Stop
    return hook


def _parts(out, kind="extrema"):
    return sorted(int(p.stem.split("-")[1]) for p in (out / kind).glob("part-*.parquet"))


def test_resume_by_case_ids_with_another_batch_size(small_cfg, reference_dir, tmp_path,
                                                    same_results, null_stream):
    out = tmp_path / "run"
    with pytest.raises(Stop):  # interrupted after the first batch of 8
        run_campaign(small_cfg(), out, workers=0, after_write=_stop_after(1),
                     progress_stream=null_stream)
    assert CampaignStore(out).completed_cases() == set(range(8))
    # resume with batches of 5: the 16 remaining cases, parts numbered after part 0
    summary = run_campaign(small_cfg(batch_size=5), out, workers=0,
                           progress_stream=null_stream)
    assert summary.resumed_cases == 8 and summary.run_cases == 16
    assert summary.done == SMALL_CASES and summary.failed == 0
    assert _parts(out) == [0, 1, 2, 3, 4]
    ext = CampaignStore(out).read_extrema()
    assert ext.groupby("case_id").size().nunique() == 1  # no case stored twice
    assert any("resumed: 8 cases" in line for line in summary.lines())
    same_results(out, reference_dir)
    # a complete campaign resumed runs nothing
    again = run_campaign(small_cfg(batch_size=3), out, workers=0, progress_stream=null_stream)
    assert again.run_cases == 0 and again.done == SMALL_CASES and _parts(out) == [0, 1, 2, 3, 4]


def test_changed_config_hash_is_refused_unless_forced(small_config_path, reference_dir,
                                                      fresh_copy, tmp_path, null_stream):
    out = fresh_copy(reference_dir)
    text, n = re.subn(r"^damping = \{ default = 0\.01,", "damping = { default = 0.02,",
                      small_campaign_text(), flags=re.M)
    assert n == 1  # a pattern that must match: a plain replace that misses changes nothing
    other = tmp_path / "other.toml"
    other.write_text(text)
    cfg = load_config(other)
    with pytest.raises(StoreError) as info:
        run_campaign(cfg, out, workers=0, progress_stream=null_stream)
    assert "different campaign" in str(info.value) and "--force" in str(info.value)
    assert "config keys differ: model.damping.default" in str(info.value)
    # --force starts over (issue 18): the old campaign moved aside, every case run again
    summary = run_campaign(cfg, out, workers=0, force=True, progress_stream=null_stream)
    assert summary.run_cases == SMALL_CASES and summary.done == SMALL_CASES
    assert summary.superseded is not None and (summary.superseded / "campaign.toml").exists()


def test_existing_directory_without_resume_is_an_error(small_cfg, reference_dir, fresh_copy,
                                                       null_stream):
    out = fresh_copy(reference_dir)
    with pytest.raises(StoreError, match="already there"):
        run_campaign(small_cfg(), out, workers=0, resume=False, progress_stream=null_stream)


def test_hash_ignores_run_and_cases_with_random_sampling(small_cfg):
    a, b = small_cfg(), small_cfg(cases=2000, batch_size=3)
    assert a.cases != b.cases and a.run.batch_size != b.run.batch_size
    assert a.config_hash == b.config_hash


def test_extension_keeps_the_first_cases(small_cfg, reference_dir, tmp_path, same_results,
                                         null_stream):
    """Extending 12 -> 24 cases (the 1,000 -> 2,000 workflow in small): the extended
    campaign's first 12 cases are the original's, and the new ones are those of a campaign
    run with 24 cases from the start."""
    out = tmp_path / "run"
    first = run_campaign(small_cfg(cases=12, batch_size=8), out, workers=0,
                         progress_stream=null_stream)
    assert first.done == 12
    original = CampaignStore(out).read_extrema()
    original_manifest = pd.read_parquet(out / "manifest.parquet")
    ext = run_campaign(small_cfg(cases=24, batch_size=8), out, workers=0,
                       progress_stream=null_stream)
    assert ext.resumed_cases == 12 and ext.run_cases == 12 and ext.done == 24
    extended = CampaignStore(out).read_extrema()
    head = extended[extended["case_id"] < 12].reset_index(drop=True)
    pd.testing.assert_frame_equal(head, original, check_exact=True)
    manifest = pd.read_parquet(out / "manifest.parquet")
    assert len(manifest) == 24
    pd.testing.assert_frame_equal(manifest.head(12), original_manifest, check_exact=True)
    same_results(out, reference_dir)
    record = (out / "campaign.toml").read_text()
    assert re.search(r"^cases = 24$", record, flags=re.M)


def test_memory_batch_size_rule(monkeypatch):
    """The largest batch not above the given size whose estimate fits MEMORY_SHARE of the
    available memory per local process and BATCH_BYTES_MAX; an external scheduler
    (processes None): BATCH_BYTES_MAX only; no estimate: as given."""
    from types import SimpleNamespace

    from mcloads.campaign import memory

    gb = 2 ** 30
    monkeypatch.setattr(memory, "BATCH_BYTES_MAX", 8 * gb)
    ctx = SimpleNamespace(batch_bytes=lambda n: n * gb + gb // 2)  # 1 GB a case + 0.5
    n, line = memory.memory_batch_size(ctx, 16, 2, available=10 * gb)
    assert n == 2 and memory.MEMORY_SHARE == 0.5  # 2.5 GB a process: 2 cases (2.5 GB)
    assert "batches of 2 cases, not 16" in line and "16.5 GB" in line
    assert "50% of the 10.0 GB available, for 2 processes" in line
    assert memory.memory_batch_size(ctx, 16, 1, available=10 * gb)[0] == 4
    assert memory.memory_batch_size(ctx, 16, 2, available=100 * gb)[0] == 7  # 8 GB a batch
    assert memory.memory_batch_size(ctx, 4, 2, available=100 * gb) == (4, "")
    assert memory.memory_batch_size(ctx, 16, 8, available=gb)[0] == 1  # at least 1
    n, line = memory.memory_batch_size(ctx, 16, None, available=gb)  # a scheduler's workers
    assert n == 7 and "at most 8.0 GB a batch" in line
    # a scheduler whose smallest worker limit is 6 GB a thread: 3 GB a batch, 2 cases
    n, line = memory.memory_batch_size(ctx, 16, None, available=gb, worker_limit=6 * gb)
    assert n == 2 and "50% of the scheduler's smallest worker memory limit, 6.0 GB" in line
    assert memory.memory_batch_size(ctx, 16, None, worker_limit=100 * gb)[0] == 7
    assert memory.memory_batch_size(ctx, 16, 2, available=100 * gb,
                                    worker_limit=gb)[0] == 7  # local: the machine's
    assert memory.memory_batch_size(SimpleNamespace(), 16, 2, available=gb) == (16, "")


def test_scheduler_workers_memory_limit_caps_the_batches(small_cfg, reference_dir, tmp_path,
                                                        same_results, null_stream):
    """On an external scheduler the batch follows the smallest worker memory limit per
    thread (Dask's ``memory_limit``): the same results, more parts, and the line says so."""
    import dask
    from distributed import LocalCluster

    from mcloads.campaign import memory
    from mcloads.campaign.dispatch import Dispatcher
    from mcloads.campaign.events import build_context

    cfg = small_cfg()
    limit = int(build_context(cfg).batch_bytes(3) / memory.MEMORY_SHARE) + 1
    off = {f"distributed.worker.memory.{k}": False for k in ("target", "spill", "pause",
                                                               "terminate")}
    with dask.config.set(off):  # a limit far below this process's RSS: never pause
        cluster = LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                               memory_limit=2 * limit, dashboard_address=None,
                               silence_logs=50)
    try:
        d = Dispatcher(scheduler=cluster.scheduler_address)
        assert d.worker_memory() is None  # not connected
        d.connect()
        assert d.worker_memory() == limit  # two threads share the worker's limit
        d.close()
        out = tmp_path / "run"
        summary = run_campaign(cfg, out, scheduler=cluster.scheduler_address,
                               progress_stream=null_stream)
    finally:
        cluster.close()
    assert summary.done == SMALL_CASES and summary.failed == 0
    assert len(_parts(out)) == -(-SMALL_CASES // 3)  # batches of 3, not 8
    assert any(line.startswith(f"mcloads: batches of 3 cases, not {cfg.run.batch_size}:")
               and "worker memory limit" in line for line in summary.lines())
    same_results(out, reference_dir)


def test_batches_made_smaller_to_fit_memory_give_the_same_results(
        small_cfg, reference_dir, tmp_path, same_results, null_stream, monkeypatch):
    """A machine with little memory runs the batches the campaign's estimate allows: the
    same results as [run] batch_size, more parts, and the summary says why."""
    from mcloads.campaign import memory
    from mcloads.campaign.events import build_context

    cfg = small_cfg()
    per_three = build_context(cfg).batch_bytes(3)
    monkeypatch.setattr(memory, "available_memory", lambda: int(per_three / memory.MEMORY_SHARE))
    import io

    from mcloads.campaign.progress import PhaseReporter

    out, shown = tmp_path / "run", io.StringIO()
    summary = run_campaign(cfg, out, workers=0, progress_stream=null_stream,
                           reporter=PhaseReporter(stream=shown, mode="lines"))
    assert summary.done == SMALL_CASES and summary.failed == 0
    assert len(_parts(out)) == -(-SMALL_CASES // 3)  # batches of 3, not 8
    line = f"mcloads: batches of 3 cases, not {cfg.run.batch_size}:"
    assert any(x.startswith(line) for x in summary.lines())
    shown = shown.getvalue().splitlines()  # said before the cases start, too
    first_case = next(i for i, x in enumerate(shown) if x.startswith("mcloads: cases"))
    assert any(x.startswith(line) for x in shown[:first_case])
    same_results(out, reference_dir)


def test_batch_bytes_estimate_covers_the_liftoff_workspace():
    """The liftoff context's estimate of a batch's memory is at least what the solves'
    workspace holds after the batch, and not far above it."""
    from mcloads.campaign.dispatch import blas_threads
    from mcloads.campaign.events import build_context

    ctx = build_context(load_config(None, overrides={"cases": 8}))
    with blas_threads(1):
        ctx.run_batch(list(range(4)))
    held = sum(a.nbytes for a in ctx.workspace()._arrays.values())
    assert held <= ctx.batch_bytes(4) <= 2.5 * held
