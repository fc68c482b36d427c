"""Nothing lost on faults (issue 18): one lock per campaign directory, part files verified
against their batch record when read (a damaged one named and re-run on resume), atomic
writes with one clear message on a full disk, BLAS threads pinned by the task itself, a
lost scheduler ending the run with one message."""

from __future__ import annotations

import errno
import io
import json
import os
import socket
import subprocess
import sys
import time

import pandas as pd
import pytest

from mcloads.campaign import cli
from mcloads.campaign import store as store_mod
from mcloads.campaign.store import (STALE_LOCK_AGE_S, CampaignStore, DamagedPartError,
                                    LockedError, StoreWriteError)


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


def _write_lock(store: CampaignStore, **info) -> None:
    store.root.mkdir(parents=True, exist_ok=True)
    store.lock_path.write_text(json.dumps(info))


# ---- 1. one lock per campaign directory ---------------------------------------------------
def test_second_run_into_a_locked_directory_is_refused(small_config_path, tmp_path, capsys):
    out = tmp_path / "run"
    with CampaignStore(out).lock():
        code = cli.main(["run", str(small_config_path), "--out", str(out), "--workers", "0",
                         "--cases", "8", "--no-report"])
    err = capsys.readouterr().err
    assert code == 2
    assert f"pid {os.getpid()}" in err and socket.gethostname() in err
    assert str(out / ".mcloads.lock") in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert not (out / "campaign.toml").exists() and not (out / "extrema").exists()
    assert not (out / ".mcloads.lock").exists()  # released by its holder


def test_lock_of_a_dead_pid_on_this_host_is_taken_over(tmp_path):
    store = CampaignStore(tmp_path / "run")
    pid = _dead_pid()
    _write_lock(store, pid=pid, host=socket.gethostname(), since="then", time=time.time())
    msg = io.StringIO()
    with store.lock(stream=msg):
        held = json.loads(store.lock_path.read_text())
        assert held["pid"] == os.getpid()
    assert f"stale lock {store.lock_path}" in msg.getvalue()
    assert f"pid {pid} on this host is not running" in msg.getvalue()
    assert not store.lock_path.exists()


def test_lock_of_another_host_is_stale_only_when_old(tmp_path):
    store = CampaignStore(tmp_path / "run")
    _write_lock(store, pid=1, host="elsewhere.example", since="now", time=time.time())
    with pytest.raises(LockedError, match="pid 1 on host 'elsewhere.example'"):
        with store.lock():
            pass
    old = time.time() - STALE_LOCK_AGE_S - 60
    _write_lock(store, pid=1, host="elsewhere.example", since="long ago", time=old)
    os.utime(store.lock_path, (old, old))
    msg = io.StringIO()
    with store.lock(stream=msg):
        pass
    assert "not refreshed" in msg.getvalue()


def test_lock_held_in_this_process_is_not_taken_twice(tmp_path):
    store = CampaignStore(tmp_path / "run")
    with store.lock():
        with pytest.raises(LockedError, match=f"pid {os.getpid()}"):
            with CampaignStore(store.root).lock():
                pass
        assert store.lock_path.exists()


# ---- 2. part files verified when read ------------------------------------------------------
def _truncate(path, frac=0.5):
    data = path.read_bytes()
    path.write_bytes(data[:int(len(data) * frac)])


def _flip(path, at=0.5):
    data = bytearray(path.read_bytes())
    k = int(len(data) * at)
    data[k] ^= 0x01
    path.write_bytes(bytes(data))


def test_truncated_part_named_by_stats_and_rerun_on_resume(reference_dir, fresh_copy,
                                                           small_config_path, capsys,
                                                           same_results, null_stream):
    from mcloads.campaign.config import load_config
    from mcloads.campaign.runner import run_campaign

    d = fresh_copy(reference_dir)
    part = d / "extrema" / "part-00001.parquet"
    _truncate(part)
    for argv in (["stats", str(d)], ["report", str(d), "--html"]):
        code = cli.main(argv)
        err = capsys.readouterr().err
        assert code == 2, argv
        assert "extrema/part-00001.parquet is damaged (sha256 mismatch" in err
        assert "it will be re-run on resume" in err
        assert "Traceback" not in err and "ArrowInvalid" not in err
    msg = io.StringIO()
    sys_err, sys.stderr = sys.stderr, msg
    try:
        summary = run_campaign(load_config(small_config_path), d, workers=0,
                               progress_stream=null_stream)
    finally:
        sys.stderr = sys_err
    assert "extrema/part-00001.parquet is damaged" in msg.getvalue()
    assert summary.run_cases == 8 and summary.done == 24  # exactly that batch re-run
    same_results(reference_dir, d)
    assert CampaignStore(d).damaged_parts() == []
    assert len(list((d / "damaged").rglob("*.parquet"))) == 3  # kept for inspection


@pytest.mark.parametrize("kind", ["extrema", "events", "failures"])
def test_one_flipped_byte_is_detected(reference_dir, fresh_copy, kind):
    d = fresh_copy(reference_dir)
    _flip(d / kind / "part-00002.parquet")
    st = CampaignStore(d)
    damaged = st.damaged_parts()
    assert [(p.relative_to(d).as_posix(), why.split(",")[0]) for p, why in damaged] == \
        [(f"{kind}/part-00002.parquet", "sha256 mismatch")]
    reader = {"extrema": st.read_extrema, "events": st.read_events,
              "failures": st.read_failures}[kind]
    with pytest.raises(DamagedPartError, match=f"{kind}/part-00002.parquet is damaged"):
        reader()
    st.clean_incomplete()  # a resume sets the whole batch aside
    assert st.completed_batches() == {0, 1}
    assert st.completed_cases() == set(range(16))


def test_rows_and_case_ids_are_checked_against_the_record(reference_dir, fresh_copy):
    d = fresh_copy(reference_dir)
    st = CampaignStore(d)
    part = d / "events" / "part-00000.parquet"
    df = pd.read_parquet(part)
    store_mod.write_table(df.iloc[:-1], part)  # a valid file, one row short
    rec_path = st.record_path(0)
    rec = json.loads(rec_path.read_text())
    data = part.read_bytes()
    import hashlib

    rec["parts"]["events"].update(bytes=len(data), sha256=hashlib.sha256(data).hexdigest())
    rec_path.write_text(json.dumps(rec))
    assert [why for _, why in st.damaged_parts()] == \
        [f"{len(df) - 1} rows where {len(df)} were written"]


def test_directory_without_batch_records_still_reads(reference_dir, fresh_copy):
    d = fresh_copy(reference_dir)
    import shutil

    shutil.rmtree(d / "batches")  # a directory written before batch records existed
    st = CampaignStore(d)
    pd.testing.assert_frame_equal(st.read_extrema(), CampaignStore(reference_dir).read_extrema())
    assert st.completed_cases() == set(range(24)) and st.damaged_parts() == []
    _truncate(d / "extrema" / "part-00001.parquet")  # its footer is still verified
    with pytest.raises(DamagedPartError, match="extrema/part-00001.parquet is damaged "
                                               r"\(not a readable Parquet file"):
        st.completed_cases()


def test_record_of_an_incomplete_batch_is_removed(tmp_path):
    import numpy as np

    from mcloads.campaign.store import extrema_frame

    st = CampaignStore(tmp_path)
    ext = extrema_frame([0, 1], ["a"], np.ones((2, 1)), np.ones((2, 1)), np.zeros((2, 1)),
                        np.zeros((2, 1)))
    ev = pd.DataFrame({"case_id": [0, 1], "event": "liftoff", "time": 0.5})
    fl = pd.DataFrame({"case_id": pd.Series([], dtype="int64"), "error": [], "traceback": []})
    st.write_batch(0, ext, ev, fl, {"a": "lbf"})
    assert st.record_path(0).exists()
    st.part_path("extrema", 0).unlink()  # killed between the record and the marker
    removed = st.clean_incomplete()
    assert st.record_path(0) in removed and not st.record_path(0).exists()


# ---- 3. atomic writes, full disk ---------------------------------------------------------
def _enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_full_disk_in_stats_is_one_message_and_keeps_the_old_file(reference_dir, fresh_copy,
                                                                  capsys, monkeypatch):
    d = fresh_copy(reference_dir)
    before = b"the previous complete statistics"
    (d / "statistics.parquet").write_bytes(before)
    monkeypatch.setattr(store_mod.os, "fsync", _enospc)
    code = cli.main(["stats", str(d)])
    err = capsys.readouterr().err
    assert code == 2
    lines = [line for line in err.strip().splitlines()  # but the progress of its phase
             if not line.startswith("mcloads: statistics ")]
    assert len(lines) == 1 and "Traceback" not in err
    assert "No space left on device [errno 28]" in err and ".parquet" in err
    assert "is unchanged" in err
    assert (d / "statistics.parquet").read_bytes() == before
    assert not list(d.glob(".*.tmp"))


def test_full_disk_in_report_is_one_message_and_keeps_the_old_report(reference_dir,
                                                                    fresh_copy, capsys,
                                                                    monkeypatch):
    import mcloads.campaign.rerun as rerun_mod
    import mcloads.reports.build as build_mod
    from mcloads.reports.document import Document

    d = fresh_copy(reference_dir)
    (d / "report.html").write_text("the previous complete report")
    monkeypatch.setattr(cli, "_statistics_current", lambda out_dir: True)
    monkeypatch.setattr(rerun_mod, "governing_cases", lambda out_dir: [])
    monkeypatch.setattr(build_mod, "build_document",
                        lambda data, **kw: Document(title="t", subtitle="s", footer="f"))
    monkeypatch.setattr(build_mod.os, "fsync", _enospc)
    code = cli.main(["report", str(d), "--html"])
    err = capsys.readouterr().err
    assert code == 2
    progress = [line for line in err.splitlines() if line.startswith("mcloads: HTML report")]
    assert progress == ["mcloads: HTML report ..."]  # the phase it failed in (stderr progress)
    assert len(err.strip().splitlines()) == 1 + len(progress) and "Traceback" not in err
    assert f"{d / 'report.html'}: expected space" in err and "No space left" in err
    assert (d / "report.html").read_text() == "the previous complete report"
    assert not list(d.glob(".report.html*"))


def test_report_writer_is_atomic(tmp_path, monkeypatch):
    import mcloads.reports.build as build_mod

    p = tmp_path / "report.html"
    build_mod.write_atomic(p, b"one")
    assert p.read_bytes() == b"one"
    monkeypatch.setattr(build_mod.os, "fsync", _enospc)
    with pytest.raises(OSError):
        build_mod.write_atomic(p, b"two, half written")
    assert p.read_bytes() == b"one" and sorted(x.name for x in tmp_path.iterdir()) == \
        ["report.html"]


def test_store_write_error_is_an_oserror_and_a_store_error(tmp_path, monkeypatch):
    monkeypatch.setattr(store_mod.os, "fsync", _enospc)
    with pytest.raises(StoreWriteError) as info:
        store_mod.atomic_write_bytes(tmp_path / "x.json", b"{}")
    assert isinstance(info.value, OSError) and info.value.errno == errno.ENOSPC
    assert str(info.value).startswith(f"{tmp_path / 'x.json'}: expected space")


# ---- 4. dispatch: BLAS threads, retries, a lost scheduler --------------------------------
class _ThreadsContext:
    def run_batch(self, ids):
        from mcloads.campaign.dispatch import BatchOutput, blas_thread_counts

        counts = blas_thread_counts()
        return BatchOutput(0, pd.DataFrame({"case_id": ids, "threads": [max(counts.values())]
                                            * len(ids)}), pd.DataFrame(), pd.DataFrame())


def test_the_task_pins_one_blas_thread():
    from mcloads.campaign.dispatch import blas_thread_counts, blas_threads, run_batch

    import numpy  # noqa: F401  (loads OpenBLAS)

    assert blas_thread_counts(), "no OpenBLAS loaded: the test cannot tell"
    with blas_threads(2):  # a worker started without OPENBLAS_NUM_THREADS=1
        assert max(blas_thread_counts().values()) == 2
        out = run_batch(_ThreadsContext(), 0, [0])
        assert max(blas_thread_counts().values()) == 2  # restored after the task
    assert out.extrema["threads"].tolist() == [1]


class _GoneWorker:
    address = "tcp://192.0.2.9:40000"


class _SleepContext:
    def __init__(self, marker=None, kill_batch=None):
        self.marker, self.kill_batch = marker, kill_batch

    def run_batch(self, ids):
        from mcloads.campaign.dispatch import BatchOutput

        if self.marker is not None and ids == [self.kill_batch]:
            tries = int(self.marker.read_text()) if self.marker.exists() else 0
            self.marker.write_text(str(tries + 1))
            if tries < 2:
                from distributed.scheduler import KilledWorker

                raise KilledWorker(f"batch-{ids[0]}", _GoneWorker(), 0)
        time.sleep(0.05)
        return BatchOutput(0, pd.DataFrame({"case_id": ids}), pd.DataFrame(), pd.DataFrame())


@pytest.fixture
def inproc_cluster():
    from distributed import LocalCluster

    cluster = LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                           dashboard_address=None, silence_logs=50)
    yield cluster
    cluster.close()


def test_lost_scheduler_is_one_clear_error(inproc_cluster):
    from mcloads.campaign.dispatch import Dispatcher, SchedulerLostError

    got = []

    def on_result(out):
        got.append(out.batch)
        if len(got) == 1:
            inproc_cluster.close()  # the scheduler dies mid-run

    d = Dispatcher(scheduler=inproc_cluster.scheduler_address, retries=1)
    with pytest.raises(SchedulerLostError) as info:
        d.run(_SleepContext(), [(b, [b]) for b in range(10)], on_result)
    msg = str(info.value)
    assert "connection was lost" in msg and "after 1 of the 10 batches" in msg
    assert "run the same command to resume" in msg
    assert got == [0]


def test_retries_reach_an_external_scheduler(inproc_cluster, tmp_path):
    """A batch whose worker is lost (KilledWorker: the scheduler's own allowed-failures ran
    out) is resubmitted by the client up to [run] retries times, whatever the scheduler."""
    from mcloads.campaign.dispatch import Dispatcher, SchedulerLostError

    marker = tmp_path / "tries"  # attempts 1 and 2 of batch 3 fail with KilledWorker
    got = []
    d = Dispatcher(scheduler=inproc_cluster.scheduler_address, retries=1)
    d.run(_SleepContext(marker, kill_batch=3), [(b, [b]) for b in range(5)],
          lambda out: got.append(out.batch))
    assert sorted(got) == [0, 1, 2, 3, 4] and marker.read_text() == "3"
    marker.unlink()
    got.clear()
    d = Dispatcher(scheduler=inproc_cluster.scheduler_address, retries=0)
    with pytest.raises(SchedulerLostError, match=r"batch 3 \(cases 3..3\) within \[run\] "
                                                 "retries = 0"):
        d.run(_SleepContext(marker, kill_batch=3), [(b, [b]) for b in range(5)],
              lambda out: got.append(out.batch))


def test_connection_loss_is_told_from_a_task_error():
    from distributed.client import FutureCancelledError
    from distributed.comm.core import CommClosedError

    from mcloads.campaign.dispatch import _is_connection_loss

    class Running:
        status = "running"

    class Gone:
        status = "closed"

    assert _is_connection_loss(FutureCancelledError("k", "scheduler-connection-lost"), Running())
    assert _is_connection_loss(CommClosedError("closed"), Running())
    assert _is_connection_loss(OSError("timed out"), Gone())
    assert not _is_connection_loss(OSError("a task's own error"), Running())
    assert not _is_connection_loss(ValueError("a task's own error"), Gone())


def test_scheduler_killed_mid_run_then_resume_is_identical(inproc_cluster, small_cfg, tmp_path,
                                                           reference_dir, same_results,
                                                           null_stream):
    from mcloads.campaign.dispatch import SchedulerLostError
    from mcloads.campaign.runner import run_campaign

    out = tmp_path / "run"

    def kill_scheduler(_out):
        inproc_cluster.close()

    with pytest.raises(SchedulerLostError, match="run the same command to resume"):
        run_campaign(small_cfg(), out, scheduler=inproc_cluster.scheduler_address,
                     after_write=kill_scheduler, progress_stream=null_stream)
    kept = CampaignStore(out).completed_batches()
    assert 1 <= len(kept) < 3 and not CampaignStore(out).lock_path.exists()
    summary = run_campaign(small_cfg(), out, workers=0, progress_stream=null_stream)
    assert summary.done == 24 and summary.resumed_cases == 8 * len(kept)
    same_results(reference_dir, out)


def test_all_workers_lost_at_once_with_replacements_arriving(inproc_cluster):
    """Every worker leaves after the first batch and a new one arrives: the batch context
    (built once on the client) is rebuilt on the newcomer from the scheduler's copy, and
    every batch is done (issue 18: the scattered models were lost with their workers)."""
    from mcloads.campaign.dispatch import Dispatcher

    got = []

    def on_result(out):
        got.append(out.batch)
        if len(got) == 1:  # all workers at once, then a replacement
            inproc_cluster.scale(0)
            deadline = time.monotonic() + 20
            while inproc_cluster.scheduler_info["workers"] and time.monotonic() < deadline:
                time.sleep(0.05)
            assert not inproc_cluster.scheduler_info["workers"], "workers did not leave"
            inproc_cluster.scale(1)

    d = Dispatcher(scheduler=inproc_cluster.scheduler_address, retries=2)
    d.run(_SleepContext(), [(b, [b]) for b in range(6)], on_result)
    assert sorted(got) == list(range(6))  # (scattered models: "already forgotten")
