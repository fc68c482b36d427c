"""The load report: builds, escapes, self-contained, renders (Chromium, poppler)."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from mcloads.reports.build import build_report
from mcloads.reports.fmt import num

SECTION_IDS = ["interfaces", "inputs", "interface-detail", "envelopes", "bivariate",
               "sensitivity", "governing", "extrema", "statistics", "warnings", "model",
               "provenance"]
SECTION_TITLES = ["Summary and interface design loads", "Inputs",
                  "Interface loads: exceedance, distributions, convergence, histories",
                  "Envelopes along station", "Bivariate design loads", "Sensitivity",
                  "Governing cases", "Extrema", "Statistics", "Statistics warnings", "Model",
                  "Provenance"]
"""A reviewer's order (issue 17): summary and interface loads first, provenance last."""


@pytest.fixture(scope="module")
def built(smoke_report):
    return smoke_report[1]


def _blank_check(png_path, threshold=0.02):
    import matplotlib.image as mi

    img = mi.imread(str(png_path)).astype(float)
    if img.max() > 1.5:
        img = img / 255.0
    return float(img[..., :3].std()) > threshold


def test_builds_html_and_pdf(built):
    assert built["html"].name == "report.html" and built["html"].stat().st_size > 50_000
    assert built["pdf"].read_bytes()[:5] == b"%PDF-"
    html = built["html"].read_text(encoding="utf-8")
    for sid, title in zip(SECTION_IDS, SECTION_TITLES):
        assert f'id="{sid}"' in html and f'href="#{sid}"' in html
        assert title in html
    body = html.index("</nav>")                   # after the contents
    pos = [html.index(f'id="{sid}"', body) for sid in SECTION_IDS]
    assert pos == sorted(pos), "sections out of the reviewer's order"
    assert "SMOKE RUN" in html[body:pos[1]]       # the smoke banner, in the summary
    assert re.search(r"<figure id=\"figure-\d+\"><img src=\"data:image/png;base64,", html)
    assert "history not stored; run mcloads rerun DIR" in html
    assert "Red line: declared" in html           # histograms over the declared pdf
    assert "Pseudostatic and dynamic parts at the interfaces" in html
    # small times in ms, not 82.30e-06 (the mode tables' generalized masses may be tiny)
    assert "e-06" not in re.sub(r'id="model".*?id="provenance"', "", html, flags=re.S)


def test_user_text_is_escaped(copy_campaign):
    d = copy_campaign("escape")
    toml = (d / "campaign.toml").read_text()
    toml = re.sub(r'(?m)^name = ".*"$', 'name = "<script>alert(1)</script>"', toml, count=1)
    toml = re.sub(r'(?m)^description = ".*"$', 'description = "a & b <i>x</i>"', toml,
                  count=1)
    (d / "campaign.toml").write_text(toml)
    paths = build_report(d, pdf=False, figures=False)
    assert set(paths) == {"html"} and not (d / "report.pdf").exists()
    html = paths["html"].read_text(encoding="utf-8")
    assert "<script>alert" not in html
    assert "&lt;script&gt;alert(1)&lt;/script&gt;" in html
    assert "<i>x</i>" not in html and "a &amp; b &lt;i&gt;x&lt;/i&gt;" in html
    assert "<script" not in html.lower()          # no scripts at all


def test_self_contained(built):
    html = built["html"].read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", html, re.I)
    assert "@import" not in html and "url(" not in html
    srcs = re.findall(r'<img[^>]*\ssrc="([^"]*)"', html)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    hrefs = re.findall(r'href="([^"]*)"', html)
    assert hrefs and all(h.startswith("#") for h in hrefs)


def test_number_format():
    assert num(61756.15) == "61,760"
    assert num(0.0041023) == "0.004102"
    assert num(1.23e-6) == "1.230e-06"
    assert num(float("nan")) == "—"


def test_chromium_renders(built, chromium, tmp_path):
    url = built["html"].resolve().as_uri()
    png = tmp_path / "shot.png"
    base = [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
            "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp_path / 'profile'}"]
    subprocess.run(base + [f"--screenshot={png}", "--window-size=1280,4000", url],
                   capture_output=True, timeout=120)
    assert png.exists(), "chromium wrote no screenshot"
    assert _blank_check(png), "screenshot is blank"
    dom = subprocess.run(base + ["--dump-dom", url], capture_output=True, text=True,
                         timeout=120).stdout
    for sid in SECTION_IDS:
        assert f'id="{sid}"' in dom, sid


def test_pdf_pages(built, pdftoppm, pdfinfo, tmp_path):
    info = subprocess.run([pdfinfo, str(built["pdf"])], capture_output=True, text=True,
                          timeout=60).stdout
    pages = int(re.search(r"Pages:\s+(\d+)", info).group(1))
    # issue 12 added the interface design-load tables, design envelopes, the interface
    # convergence figure and the interface items' distributions (44 pages on the smoke run);
    # issue 15/17 the truncation check, drop-back and worst-on-worst sections, the units
    # table and one exceedance figure per interface (51 pages)
    assert 12 <= pages <= 60, pages
    subprocess.run([pdftoppm, "-r", "30", "-png", str(built["pdf"]), str(tmp_path / "p")],
                   check=True, timeout=120)
    pngs = sorted(tmp_path.glob("p-*.png"))
    assert len(pngs) == pages
    assert all(_blank_check(p, 0.01) for p in pngs), "a blank PDF page"


def test_missing_optional_files(copy_campaign):
    d = copy_campaign("missing")
    for name in ("statistics.parquet", "ellipses.parquet", "sensitivity.parquet",
                 "convergence.parquet"):
        (d / name).unlink()
    shutil.rmtree(d / "histories", ignore_errors=True)
    paths = build_report(d)
    html = paths["html"].read_text(encoding="utf-8")
    assert "statistics.parquet not found" in html
    assert "histories/ not found" in html
    assert paths["pdf"].stat().st_size > 10_000


def test_history_plotted_when_stored(copy_campaign):
    """A synthetic history file for the governing case is drawn, not noted as missing."""
    from mcloads.reports.build import PLOTTED_PER_Q, _governing
    from mcloads.reports.data import load_campaign

    d = copy_campaign("hist")
    data = load_campaign(d)
    gov = _governing(data.item_summary(), PLOTTED_PER_Q)
    row = gov.iloc[0]
    case = int(row[f"{row['side']}_case"])
    t = np.arange(0, 2.0, 0.01)
    cols = {"t": t, "thrust:booster_1": np.minimum(t, 1) * 1.6e5,
            "launcher_force": 3e5 * np.exp(-3 * t), row["item"]: np.sin(8 * t) * 1e3}
    tab = pa.table(cols)
    import json
    units = {"t": "s", "thrust:booster_1": "lbf", "launcher_force": "lbf",
             row["item"]: row["unit"]}
    tab = tab.replace_schema_metadata({"mcloads.units": json.dumps(units),
                                       "mcloads.events": json.dumps(
                                           {"release": 0.7, "motion_start": 0.8,
                                            "liftoff": 0.7})})
    (d / "histories").mkdir(exist_ok=True)
    pq.write_table(tab, d / "histories" / f"case-{case:06d}.parquet")
    html = build_report(d, pdf=False)["html"].read_text(encoding="utf-8")
    assert f"Case {case}, governing for {row['item']}" in html


def test_reports_never_imports_campaign():
    import ast
    from pathlib import Path

    import mcloads.reports as r

    for f in Path(r.__file__).parent.glob("*.py"):
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert not node.module.startswith("mcloads.campaign"), f
            if isinstance(node, ast.Import):
                assert not any(a.name.startswith("mcloads.campaign") for a in node.names), f


def test_polish_helpers():
    from mcloads.reports import figures as F

    assert F.time_scale([8.23e-5, 0.02], "s") == (1e3, "ms")
    assert F.time_scale([0.5, 1.5], "s") == (1.0, "s")
    assert F.time_scale([1e-5], "rad") == (180.0 / np.pi, "deg")  # angles in degrees
    t = F.wrap_path(F.short_param("engines.booster_1.buildup.amplitude_scale"))
    assert t.count("\n") == 1 and not t.startswith("engines.")
    assert F.tick_num(0.9925) == "0.9925" and F.tick_num(1.0) == "1"
    # a main stack 1-2-3-4-5 with a branch 3-9: the branch is not on the path
    path = F._main_path([("1", "2"), ("2", "3"), ("3", "4"), ("4", "5"), ("3", "9")],
                        ["1", "2", "3", "4", "5", "9"])
    assert path in (["1", "2", "3", "4", "5"], ["5", "4", "3", "2", "1"])


def test_parts_never_govern(tmp_path):
    import pandas as pd

    from mcloads.campaign.rerun import governing_cases
    from mcloads.reports.build import _governing

    st = pd.DataFrame({"item": ["M_a:yaw", "M_a:yaw:dyn", "M_b:yaw"],
                       "quantity": ["moment"] * 3, "design_max": [10.0, 11.0, 5.0],
                       "design_min": [-1.0] * 3, "max_case": [1, 2, 3],
                       "min_case": [4, 5, 6]})
    st.to_parquet(tmp_path / "statistics.parquet")
    pd.DataFrame({"item": st["item"], "part": ["total", "dyn", "total"]}).to_parquet(
        tmp_path / "items.parquet")
    assert governing_cases(tmp_path, top=1) == [1]
    summ = st.assign(part=["total", "dyn", "total"], magnitude=[10.0, 11.0, 5.0])
    assert _governing(summ, 2)["item"].tolist() == ["M_a:yaw", "M_b:yaw"]
