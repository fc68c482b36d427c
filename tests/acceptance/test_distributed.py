"""Determinism across dispatch modes, and a run on an external Dask cluster
(``dask scheduler`` + two ``dask worker`` processes on 127.0.0.1)."""

import json
import os
import signal
import subprocess
import time

import pytest

from mcloads.campaign.runner import run_campaign

from small_campaign import VENV_BIN

SINGLE_THREAD = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


def test_bitwise_identical_across_modes_and_batch_sizes(small_cfg, tmp_path, same_results,
                                                        null_stream):
    """workers=0 (batches of 8) == 1 worker (batches of 8) == 2 workers (batches of 32)."""
    n = 40  # two batches of 32 (32 + 8), so both workers work
    runs = {}
    for name, workers, batch in (("sync", 0, 8), ("one", 1, 8), ("two", 2, 32)):
        out = tmp_path / name
        s = run_campaign(small_cfg(cases=n, batch_size=batch), out, workers=workers,
                         progress_stream=null_stream)
        assert s.done == n and s.failed == 0
        runs[name] = out
    same_results(runs["sync"], runs["one"])
    same_results(runs["sync"], runs["two"])


@pytest.fixture
def dask_cluster(tmp_path):
    """A scheduler and two workers, each its own process group: one single-threaded, one
    with two threads (Dask's default on a multi-core machine is one thread per core; two
    batches then run in one process at once)."""
    env = dict(os.environ, **SINGLE_THREAD)
    sched_file = tmp_path / "scheduler.json"
    procs = []
    log = open(tmp_path / "cluster.log", "w")

    def start(args):
        procs.append(subprocess.Popen([str(VENV_BIN / "dask"), *args], env=env, stdout=log,
                                      stderr=subprocess.STDOUT, start_new_session=True,
                                      cwd=tmp_path))
    try:
        start(["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
               "--scheduler-file", str(sched_file)])
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            assert procs[0].poll() is None, (tmp_path / "cluster.log").read_text()
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for threads in ("1", "2"):
            start(["worker", address, "--nworkers", "1", "--nthreads", threads,
                   "--no-dashboard", "--local-directory", str(tmp_path / "dask-worker")])
        yield address
    finally:
        for p in reversed(procs):  # workers first, then the scheduler
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        log.close()


def test_run_on_an_external_cluster_matches_the_local_run(dask_cluster, small_config_path,
                                                          reference_dir, tmp_path,
                                                          same_results):
    out = tmp_path / "run"
    cmd = [str(VENV_BIN / "mcloads"), "run", str(small_config_path), "--scheduler",
           dask_cluster, "--out", str(out), "--no-report"]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300,
                          env=dict(os.environ, **SINGLE_THREAD))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "24 of 24 cases done, 0 failed" in done.stdout
    same_results(out, reference_dir)
