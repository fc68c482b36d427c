"""docs/vehicle.md's worked example, run as written: from nothing to a report on a beam.

The files of the section (each fenced block after ``<!-- file: PATH -->``) are written into
an empty folder, then every command of the ``<!-- run -->`` block runs there. The vehicle
files the doc shows are the shipped example ``vehicle-beam``'s, byte for byte (so
``mcloads example write vehicle-beam`` and the doc agree).
"""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "vehicle.md"
BEAM = ROOT / "campaign" / "examples" / "vehicle-beam"
BLOCK = re.compile(r"<!-- (file: (?P<path>\S+)|run) -->\n```\w*\n(?P<body>.*?)```", re.S)


def doc_blocks():
    files, commands = {}, []
    for m in BLOCK.finditer(DOC.read_text()):
        if m.group("path"):
            files[m.group("path")] = m.group("body")
        else:
            commands += [line for line in m.group("body").splitlines() if line.strip()]
    return files, commands


def test_doc_shows_the_shipped_example_vehicle():
    files, commands = doc_blocks()
    assert {"my-beam/vehicle.toml", "my-beam/nodes.csv", "my-beam/lateral_elements.csv",
            "my-beam/axial_elements.csv", "my-beam/liftoff.toml"} <= set(files)
    for name in ("vehicle.toml", "nodes.csv", "lateral_elements.csv", "axial_elements.csv"):
        assert files[f"my-beam/{name}"] == (BEAM / name).read_text(), name
    assert commands and all(c.startswith("mcloads ") for c in commands)


def test_doc_example_runs_as_written(tmp_path):
    files, commands = doc_blocks()
    for rel, text in files.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    for cmd in commands:
        args = shlex.split(cmd)[1:]
        r = subprocess.run([sys.executable, "-m", "mcloads.campaign.cli", *args], cwd=tmp_path,
                           capture_output=True, text=True, timeout=900)
        assert r.returncode == 0, f"{cmd}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
        assert "Traceback" not in r.stderr
        if args[:2] == ["model", "show"]:
            assert "0.6649" in r.stdout and "0.806" in r.stdout  # the modes the doc quotes
    out = tmp_path / "my-beam-run"
    html = (out / "report.html").read_text()
    for label in ("Stage/payload Sta 240", "Stage/stage Sta 600"):
        assert label in html
    stats = pd.read_parquet(out / "statistics.parquet")
    assert set(stats["interface"]) >= {"stage_payload", "stage_stage"}
    # both planes are loaded (misaligned engines in yaw and pitch)
    for plane in ("pitch", "yaw"):
        m = stats[stats["item"] == f"M_11-12_at11:{plane}"].iloc[0]
        assert max(abs(m["max"]), abs(m["min"])) > 1e3  # lbf-in
