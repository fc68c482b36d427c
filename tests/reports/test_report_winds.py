"""The load report for the flight-winds and ground-winds events (small campaigns)."""

from __future__ import annotations

import re
import subprocess
import warnings

import numpy as np
import pandas as pd
import pytest


def _built(b):
    """``(paths, html text)`` of a session report (conftest.BuiltReport); no legend or
    other UserWarning raised while it was built."""
    bad = [w for w in b.warnings if issubclass(w.category, UserWarning)
           or "legend" in str(w.message)]
    assert not bad, [str(w.message) for w in bad]
    return b.paths, b.paths["html"].read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def fw_built(flight_winds_report):
    return _built(flight_winds_report)


@pytest.fixture(scope="module")
def gw_built(ground_winds_report):
    return _built(ground_winds_report)


def test_flight_winds_combination_section(fw_built, flight_winds_dir):
    paths, html = fw_built
    assert paths["pdf"].read_bytes()[:5] == b"%PDF-"
    for sid in ("combination", "combination-table", "combination-planes"):
        assert f'id="{sid}"' in html and f'href="#{sid}"' in html, sid
    assert "Load combination (T96 App. A)" in html
    assert "flight-winds" in html                            # the event in the title block
    comb = pd.read_parquet(flight_winds_dir / "combination.parquet")
    for item in comb["item"]:
        assert item in html
    for label in ("k(N)", "Mbar_m yaw", "Mtil pitch", "STEL yaw", "Design point pitch",
                  "M_T", "lbf-in"):
        assert label in html, label
    assert "Columns of combination.parquet." in html
    # flight histories have no thrust/launcher columns: the caption says the load only
    assert "thrust per engine" not in html
    assert 'id="model-shapes"' in html                      # the flight model is found


def test_no_combination_section_without_file(ground_winds_dir, gw_built):
    _paths, html = gw_built
    assert not (ground_winds_dir / "combination.parquet").exists()
    assert 'id="combination"' not in html


def test_ground_winds_steady_state(gw_built, ground_winds_dir):
    _paths, html = gw_built
    assert "ground-winds" in html
    assert 'id="ground-winds"' in html and "Ground winds: base moment" in html
    for label in ("MR_70-71:drag", "MR_70-71:lift", "MR_70-71:resultant",
                  "MR_70-71:resultant_eq", "Resultant (combined probability)",
                  "Resultant (equal probability)"):
        assert label in html, label
    assert "steady-state" in html
    assert "t max [s]" not in html and "Time [s]</th>" not in html
    assert "extreme at 0 s" not in html
    assert "thrust per engine" not in html


def test_history_figure_without_thrust_has_one_panel():
    from mcloads.reports import figures as F

    t = np.linspace(0, 1, 50)
    df = pd.DataFrame({"t": t, "M:pitch": np.sin(t)})
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fig = F.history_figure(df, {"M:pitch": "lbf-in"}, {}, "M:pitch", "x", None,
                               xlabel="Flight time [s]")
        assert len(fig.axes) == 1
        fig = F.history_figure(df.assign(**{"thrust:a": t}), {}, {}, "M:pitch", "x", 0.5)
        assert len(fig.axes) == 3
        fig = F.history_figure(df, {}, {}, "other", "x", None)     # nothing labelled
        F.render(fig, True, False)


def test_chromium_renders_winds(fw_built, gw_built, chromium, tmp_path):
    from test_report import _blank_check

    base = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
            "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}"]
    for tag, (paths, _html) in (("fw", fw_built), ("gw", gw_built)):
        url = paths["html"].resolve().as_uri()
        png = tmp_path / f"{tag}.png"
        subprocess.run(base + [f"--screenshot={png}", "--window-size=1280,3000", url],
                       capture_output=True, timeout=120)
        assert png.exists() and _blank_check(png), tag
        dom = subprocess.run(base + ["--dump-dom", url], capture_output=True, text=True,
                             timeout=120).stdout
        sid = "combination" if tag == "fw" else "ground-winds"
        assert re.search(rf'id="{sid}"', dom), tag
