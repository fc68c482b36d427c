"""A smoke campaign directory, built once per session, and report tools (chromium, poppler)."""

from __future__ import annotations

import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path

import pytest


def _run_smoke(out: Path) -> Path:
    """Run the embedded liftoff campaign as a smoke run (workers=0) and its statistics."""
    import io

    from mcloads.campaign.config import load_config
    from mcloads.campaign.runner import run_campaign
    from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics

    cfg = load_config(None, overrides={"cases": 16, "batch_size": 16})   # as `--smoke`
    from mcloads.campaign.truncation import write_truncation_check

    run_campaign(cfg, out, workers=0, smoke=True, progress_stream=io.StringIO())
    compute_campaign_statistics(str(out))
    write_truncation_check(out)  # as `mcloads stats` does after the statistics
    return out


@pytest.fixture(scope="session")
def smoke_dir(tmp_path_factory) -> Path:
    """A finished smoke campaign with statistics (no histories)."""
    root = tmp_path_factory.mktemp("smoke")
    return _run_smoke(root / "camp")


def _copy(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("report.*"))
    return dst


@dataclass
class BuiltReport:
    """A report built once per session: its directory, ``{"html": path, "pdf": path}``,
    a :class:`figure_probe.FigureSnapshot` per figure it drew (in figure order) and the
    warnings the build raised."""
    dir: Path
    paths: dict
    figures: list
    warnings: list


def build_probed(d: Path, **kw) -> BuiltReport:
    """``build_report(d, **kw)`` with every figure recorded (figure_probe.probing)."""
    import warnings

    from figure_probe import probing

    from mcloads.reports.build import build_report

    with warnings.catch_warnings(record=True) as caught, probing() as figures:
        warnings.simplefilter("always")
        paths = build_report(d, **kw)
    return BuiltReport(Path(d), paths, list(figures), list(caught))


@pytest.fixture(scope="session")
def smoke_built(smoke_dir, tmp_path_factory) -> BuiltReport:
    """The smoke campaign's full report (a copy: smoke_dir itself stays report-free)."""
    return build_probed(_copy(smoke_dir, tmp_path_factory.mktemp("report") / "camp"))


@pytest.fixture(scope="session")
def smoke_report(smoke_built):
    """``(dir, {"html": path, "pdf": path})``: the smoke campaign's full report, built once
    for every module that only reads it (a copy: smoke_dir itself stays report-free)."""
    return smoke_built.dir, smoke_built.paths


@pytest.fixture(scope="session")
def copy_campaign(smoke_dir, tmp_path_factory):
    """Factory: a private copy of the smoke campaign (for edits)."""
    def make(tag: str) -> Path:
        return _copy(smoke_dir, tmp_path_factory.mktemp(tag) / "camp")
    return make


def _want_install() -> bool:
    root = hasattr(os, "geteuid") and os.geteuid() == 0
    ci = os.environ.get("CI", "").lower() == "true"
    return root and (ci or os.environ.get("MCLOADS_INSTALL_TEST_DEPS") == "1")


def _install(pkgs: list[str]) -> None:
    subprocess.run(["apt-get", "update", "-qq"], check=False, capture_output=True,
                   timeout=600)
    subprocess.run(["apt-get", "install", "-y", "-qq", *pkgs], check=False,
                   capture_output=True, timeout=1200)


def _tool(names: list[str], pkg: str) -> str:
    for n in names:
        p = shutil.which(n)
        if p:
            return p
    if _want_install():
        _install([pkg])
        for n in names:
            p = shutil.which(n)
            if p:
                return p
    pytest.skip(f"{names[0]} not installed (apt-get install {pkg}); set CI=true or "
                "MCLOADS_INSTALL_TEST_DEPS=1 as root to install it in the test setup")


@pytest.fixture(scope="session")
def chromium() -> str:
    return _tool(["chromium", "chromium-browser", "google-chrome"], "chromium")


@pytest.fixture(scope="session")
def pdftoppm() -> str:
    return _tool(["pdftoppm"], "poppler-utils")


@pytest.fixture(scope="session")
def pdfinfo() -> str:
    return _tool(["pdfinfo"], "poppler-utils")


@pytest.fixture(scope="session")
def pdftohtml() -> str:
    return _tool(["pdftohtml"], "poppler-utils")


@pytest.fixture(scope="session")
def pdftotext() -> str:
    return _tool(["pdftotext"], "poppler-utils")


def _run_example(name: str, out: Path, combination: bool = False) -> Path:
    """A small (6-case) run of an embedded example campaign plus its statistics."""
    import io

    import mcloads.campaign as campaign
    from mcloads.campaign.config import load_config
    from mcloads.campaign.runner import run_campaign
    from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics

    path = Path(campaign.__file__).parent / "examples" / f"{name}.toml"
    cfg = load_config(path, overrides={"cases": 6})
    run_campaign(cfg, out, workers=0, progress_stream=io.StringIO())
    compute_campaign_statistics(str(out))
    if combination:
        from mcloads.campaign.events.flight_winds import titan_station_combination

        titan_station_combination(out)
    return out


@pytest.fixture(scope="session")
def flight_winds_dir(tmp_path_factory) -> Path:
    """A finished 6-case flight-winds campaign with statistics and combination.parquet."""
    return _run_example("flight-winds", tmp_path_factory.mktemp("fw") / "camp",
                        combination=True)


@pytest.fixture(scope="session")
def ground_winds_dir(tmp_path_factory) -> Path:
    """A finished 6-case pad ground-winds campaign with statistics."""
    return _run_example("pad-ground-winds", tmp_path_factory.mktemp("gw") / "camp")


@pytest.fixture(scope="session")
def flight_winds_report(flight_winds_dir) -> BuiltReport:
    """The flight-winds campaign's full report (HTML and PDF), in flight_winds_dir."""
    return build_probed(flight_winds_dir)


@pytest.fixture(scope="session")
def ground_winds_report(ground_winds_dir) -> BuiltReport:
    """The pad ground-winds campaign's full report (HTML and PDF), in ground_winds_dir."""
    return build_probed(ground_winds_dir)


def _rewrite_statistics(d: Path, df, table) -> None:
    """Write ``df`` as ``d/statistics.parquet``, keeping ``table``'s mcloads metadata."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    out = pa.Table.from_pandas(df, preserve_index=False)
    meta = {k: v for k, v in (table.schema.metadata or {}).items() if k != b"pandas"}
    pq.write_table(out.replace_schema_metadata({**(out.schema.metadata or {}), **meta}),
                   d / "statistics.parquet")


@pytest.fixture(scope="session")
def rewrite_statistics():
    """``rewrite(d, df, table)``: a test's edited statistics table, metadata kept."""
    return _rewrite_statistics
