"""A screenshot set of a campaign's report, for a human to look at (issue 17, item 6).

    python benchmarks/report_screenshots.py CAMPAIGN_DIR [--out DIR] [--dpi 80]

Writes into DIR (default CAMPAIGN_DIR/screenshots):

* ``html-NN.png``: report.html in headless Chromium at 1280 px wide, the whole page in
  tiles of ``--tile`` px (default 6000; Chromium draws nothing beyond about 44,000 px of a
  single screenshot, so a long report is cut into tiles: each tile is the page shifted up
  by the tiles before it, in a temporary copy of the HTML with one CSS rule added);
* ``pdf-NN.png`` (pdftoppm numbering): every page of report.pdf via pdftoppm at ``--dpi`` (default 80).

Prints each file written. Needs chromium (or chromium-browser, google-chrome) and
poppler-utils (pdftoppm, pdfinfo); a missing tool or report file is reported and skipped.
The tests (tests/reports/test_rendering.py) check the same report automatically; this
script is for looking at it.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

WIDTH = 1280


def _chromium() -> str | None:
    for n in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(n):
            return shutil.which(n)
    return None


def _chrome_cmd(exe: str, profile: Path) -> list[str]:
    return [exe, "--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
            "--disable-background-networking", "--disable-component-update",
            "--disable-sync", "--hide-scrollbars", f"--user-data-dir={profile}"]


def page_height(exe: str, html: str, tmp: Path) -> int:
    """The page's full height in CSS px at WIDTH (a copy of the page that writes its
    scroll height into the DOM, read back with --dump-dom)."""
    probe = tmp / "height.html"
    js = ("<script>addEventListener('load',function(){var p=document.createElement('pre');"
          "p.id='mcloads-height';p.textContent='H='+document.documentElement.scrollHeight;"
          "document.body.appendChild(p);});</script>")
    probe.write_text(html.replace("</body>", js + "</body>", 1), encoding="utf-8")
    dom = subprocess.run(_chrome_cmd(exe, tmp / "profile")
                         + [f"--window-size={WIDTH},1000", "--dump-dom", probe.as_uri()],
                         capture_output=True, text=True, timeout=300).stdout
    m = re.search(r"H=(\d+)", dom)
    return int(m.group(1)) if m else 0


def html_tiles(exe: str, html_path: Path, out: Path, tile: int) -> list[Path]:
    """Full-page screenshots of report.html in tiles of ``tile`` px."""
    html = html_path.read_text(encoding="utf-8")
    written = []
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        height = page_height(exe, html, tmp) or tile
        n = max(1, -(-height // tile))
        for k in range(n):
            page = tmp / f"tile-{k}.html"
            shift = f"<style>body{{margin-top:-{k * tile}px !important}}</style>"
            page.write_text(html.replace("</head>", shift + "</head>", 1), encoding="utf-8")
            png = out / f"html-{k + 1:02d}.png"
            last = height - k * tile
            h = min(tile, last) if k == n - 1 else tile
            subprocess.run(_chrome_cmd(exe, tmp / "profile")
                           + [f"--screenshot={png}", f"--window-size={WIDTH},{max(h, 100)}",
                              page.as_uri()], capture_output=True, timeout=300)
            if png.exists():
                written.append(png)
    return written


def pdf_pages(pdf: Path, out: Path, dpi: int) -> list[Path]:
    """Every page of report.pdf as PNG (pdftoppm)."""
    for old in out.glob("pdf-*.png"):
        old.unlink()
    subprocess.run(["pdftoppm", "-r", str(dpi), "-png", str(pdf), str(out / "pdf")],
                   check=True, timeout=600)
    return sorted(out.glob("pdf-*.png"))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("campaign_dir", type=Path, help="a campaign directory with report.html "
                    "and/or report.pdf (mcloads report DIR)")
    ap.add_argument("--out", type=Path, default=None,
                    help="where to write the PNGs (default CAMPAIGN_DIR/screenshots)")
    ap.add_argument("--dpi", type=int, default=80, help="PDF page resolution (default 80)")
    ap.add_argument("--tile", type=int, default=6000,
                    help="height of one HTML screenshot tile [px] (default 6000)")
    a = ap.parse_args(argv)
    d = a.campaign_dir
    out = a.out or d / "screenshots"
    out.mkdir(parents=True, exist_ok=True)
    html, pdf = d / "report.html", d / "report.pdf"
    written: list[Path] = []
    status = 0
    if not html.exists():
        print(f"no {html}: run `mcloads report {d}` first", file=sys.stderr)
        status = 1
    elif not (exe := _chromium()):
        print("chromium not found (apt-get install chromium): HTML screenshots skipped",
              file=sys.stderr)
        status = 1
    else:
        for old in out.glob("html-*.png"):
            old.unlink()
        written += html_tiles(exe, html, out, a.tile)
    if not pdf.exists():
        print(f"no {pdf}", file=sys.stderr)
        status = 1
    elif not shutil.which("pdftoppm"):
        print("pdftoppm not found (apt-get install poppler-utils): PDF pages skipped",
              file=sys.stderr)
        status = 1
    else:
        written += pdf_pages(pdf, out, a.dpi)
    for p in written:
        print(p)
    print(f"{len(written)} files in {out}", file=sys.stderr)
    return status if not written else 0


if __name__ == "__main__":
    sys.exit(main())
