"""A campaign's results do not depend on the BLAS thread count of the process running it.

OpenBLAS splits a product differently over 2 threads than over 1, which changes the last
bits; every product whose result is stored runs with one thread (``mcloads.models.blas``).
Two processes started with ``OPENBLAS_NUM_THREADS`` 1 and 2 must write identical results,
so a campaign resumed in another shell never mixes two sets of bits.
"""

from __future__ import annotations

import os
import subprocess

from small_campaign import SMALL_CASES, VENV_BIN


def _run(config, out, threads):
    env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
    cmd = [str(VENV_BIN / "mcloads"), "run", str(config), "--out", str(out), "--workers", "0",
           "--cases", str(SMALL_CASES // 2), "--no-report"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


def test_results_identical_with_one_or_two_blas_threads(small_config_path, tmp_path,
                                                         same_results):
    _run(small_config_path, tmp_path / "one", "1")
    _run(small_config_path, tmp_path / "two", "2")
    same_results(tmp_path / "one", tmp_path / "two")


def test_statistics_identical_with_one_or_two_blas_threads(reference_dir, tmp_path):
    # Spearman correlations and bootstrap bands are matrix products: pinned as well.
    import shutil

    import pandas as pd

    tables = {}
    for threads in ("1", "2"):
        d = tmp_path / threads
        shutil.copytree(reference_dir, d)
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads)
        proc = subprocess.run([str(VENV_BIN / "mcloads"), "stats", str(d)], env=env,
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, proc.stderr
        tables[threads] = {k: pd.read_parquet(d / f"{k}.parquet")
                           for k in ("statistics", "sensitivity", "convergence", "ellipses")}
    for k, a in tables["1"].items():
        assert len(a) > 0, k
        pd.testing.assert_frame_equal(a, tables["2"][k], check_exact=True)
