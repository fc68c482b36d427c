"""The phase progress display of ``mcloads run`` / ``stats`` / ``report`` (issue 17, item 1):
piped lines in phase order with a final timing line, ``--progress json``, ``--quiet``, an
updating line on a terminal, and no Dask dashboard-port warning."""

from __future__ import annotations

import io
import json

import pytest

from mcloads.campaign import cli
from mcloads.campaign.dispatch import Progress
from mcloads.campaign.progress import PhaseReporter

JSON_KEYS = {"phase", "done", "total", "elapsed_s", "rate", "eta_s"}


class _Tty(io.StringIO):
    def isatty(self):
        return True


class _Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _fast_report(monkeypatch):
    """The report phases without building a report (its own test below), one governing
    rerun: keeps the test fast."""
    import mcloads.campaign.rerun as rerun
    import mcloads.reports.build as build

    real_governing = rerun.governing_cases

    def fake_build(out_dir, html=True, pdf=True, figures=True, on_phase=None):
        on_phase("HTML")
        on_phase("PDF")
        return {}

    monkeypatch.setattr(build, "build_report", fake_build)
    monkeypatch.setattr(rerun, "governing_cases", lambda d, *a, **kw: real_governing(d)[:1])


def test_piped_run_shows_every_phase_in_order_and_one_timing_line(small_config_path, tmp_path,
                                                                  capsys, monkeypatch):
    _fast_report(monkeypatch)
    code = cli.main(["run", str(small_config_path), "--out", str(tmp_path / "run"),
                     "--workers", "0", "--cases", "8", "--batch-size", "2"])
    assert code == 0
    cap = capsys.readouterr()
    err = cap.err.splitlines()
    assert "\r" not in cap.err
    labels = ["building models", "cases", "statistics", "governing reruns", "HTML report",
              "PDF report"]
    firsts = [next(i for i, line in enumerate(err) if line.startswith(f"mcloads: {lab} "))
              for lab in labels]
    assert firsts == sorted(firsts), err
    assert err[0] == "mcloads: building models ..."  # the first thing a run says
    # periodic, never one line per batch: 4 batches -> start and end lines only
    assert len([line for line in err if line.startswith("mcloads: cases ")]) == 2
    assert "mcloads: cases 8/8 cases done in " in cap.err and ", 0 failed" in cap.err
    timing = [line for line in err if line.startswith("mcloads: timing: ")]
    assert len(timing) == 1 and err[-1] == timing[0]
    named = [part.split()[0] for part in timing[0][len("mcloads: timing: "):].split(", ")]
    assert named == ["models", "cases", "statistics", "reruns", "HTML", "PDF", "total"]
    assert "mcloads: time in batches:" in cap.out  # the per-case timing summary stays
    assert "mcloads: results in " in cap.out


def test_progress_json_lines_all_parse_and_end_with_the_summary(reference_dir, fresh_copy,
                                                                  capsys):
    d = fresh_copy(reference_dir)
    assert cli.main(["stats", str(d), "--progress", "json"]) == 0
    lines = capsys.readouterr().err.splitlines()
    recs = [json.loads(line) for line in lines]  # every line is one JSON object
    assert all(JSON_KEYS <= set(r) for r in recs[:-1])
    assert [r["phase"] for r in recs[:-1]] == ["statistics"] * (len(recs) - 1)
    assert recs[0]["state"] == "start" and recs[-2]["state"] == "end"
    assert recs[-2]["done"] == recs[-2]["total"] == 7
    assert recs[-1]["phase"] == "summary" and set(recs[-1]["timings"]) == {"statistics"}


def test_quiet_prints_no_progress_and_no_timing(reference_dir, capsys, monkeypatch):
    import mcloads.campaign.rerun as rerun

    _fast_report(monkeypatch)  # nothing written into the shared reference directory:
    monkeypatch.setattr(rerun, "governing_cases", lambda d, *a, **kw: [])
    monkeypatch.setattr(cli, "_statistics_current", lambda d: True)
    assert cli.main(["run", str(reference_dir.parent / "none.toml"), "--quiet"]) == 2
    assert cli.main(["report", str(reference_dir), "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.err.startswith("mcloads: error:") and cap.err.count("\n") == 1  # errors stay
    assert cap.out == ""
    assert cli.main(["report", str(reference_dir)]) == 0  # the same, not quiet: it would say
    err = capsys.readouterr().err
    assert "mcloads: HTML report ..." in err and "mcloads: timing: HTML" in err


def test_build_report_names_its_phases_in_order(tmp_path, monkeypatch):
    import mcloads.reports.build as build

    calls = []
    monkeypatch.setattr(build, "load_campaign", lambda d: calls.append("load"))
    monkeypatch.setattr(build, "build_document", lambda *a, **kw: calls.append("document"))
    monkeypatch.setattr(build, "render_html", lambda doc: calls.append("html") or "")
    monkeypatch.setattr(build, "write_atomic", lambda p, data: None)
    monkeypatch.setattr(build, "render_pdf", lambda doc, p: calls.append("pdf"))
    monkeypatch.setattr(build, "record_report_identity", lambda *a: None)
    monkeypatch.setattr(build, "_write_load_sets", lambda *a: calls.append("csv"))
    build.build_report(tmp_path, on_phase=calls.append)
    assert calls == ["HTML", "load", "document", "html", "PDF", "pdf", "csv"]
    calls.clear()
    build.build_report(tmp_path, html=False, on_phase=calls.append)
    assert calls == ["PDF", "load", "document", "pdf", "csv"]
    build.build_report(tmp_path)  # no callback: as before


def test_quiet_and_json_are_exclusive(capsys):
    with pytest.raises(SystemExit) as exc:
        cli.main(["stats", "x", "--quiet", "--progress", "json"])
    assert exc.value.code == 2


def test_a_terminal_gets_one_updating_line_per_phase():
    out, clock = _Tty(), _Clock()
    rep = PhaseReporter(stream=out, clock=clock)
    assert rep.mode == "tty"
    rep.phase("models")
    clock.t = 2.0
    progress = Progress(16, stream=io.StringIO(), reporter=rep)
    rep.phase("cases", total=16)
    for _ in range(4):
        clock.t += 1.0
        progress.update(4, failed=1)
    progress.close()
    rep.summary()
    text = out.getvalue()
    cases = text[text.index("mcloads: cases"):text.index("mcloads: timing")]
    assert cases.count("\r") == 5 and cases.count("\n") == 1  # (start,) 4 updates, end
    assert "12/16 cases" in cases and "cases/s" in cases and "ETA" in cases
    assert "4 failed" in cases
    assert text.endswith("mcloads: timing: models 2.0 s, cases 4.0 s, total 6.0 s\n")


def test_piped_lines_are_periodic_within_a_phase():
    out, clock = io.StringIO(), _Clock()
    rep = PhaseReporter(stream=out, clock=clock, interval_s=10.0)
    rep.phase("cases", total=100)
    for _ in range(100):  # one update a second: a line every 10 s, not one per update
        clock.t += 1.0
        rep.update(advance=1)
    rep.end()
    lines = out.getvalue().splitlines()
    assert len(lines) == 1 + 10 + 1
    assert lines[-1].startswith("mcloads: cases 100/100 cases done in 100.0 s")


def test_a_note_is_its_own_line_in_every_mode():
    """``note``: a line of its own, piped or on a terminal (the phase's line drawn again
    below it), one JSON object in json mode, nothing when quiet."""
    note = "mcloads: batches of 1 case, not 16: ..."
    out, clock = _Tty(), _Clock()
    rep = PhaseReporter(stream=out, clock=clock)
    rep.phase("models")
    rep.note(note)
    rep.end()
    lines = out.getvalue().split("\n")
    assert lines[0].endswith(note) and "\r" in lines[0]  # the models line erased first
    assert lines[1].startswith("\rmcloads: building models")  # drawn again, then ended
    piped = io.StringIO()
    rep = PhaseReporter(stream=piped, clock=clock)
    rep.phase("models")
    rep.note(note)
    assert piped.getvalue().splitlines() == ["mcloads: building models ...", note]
    js = io.StringIO()
    rep = PhaseReporter(stream=js, mode="json", clock=clock)
    rep.note(note)
    assert json.loads(js.getvalue()) == {"phase": "note", "text": note}
    quiet = io.StringIO()
    PhaseReporter(stream=quiet, mode="quiet").note(note)
    assert quiet.getvalue() == ""


def test_local_cluster_starts_without_the_dashboard_port(monkeypatch):
    """A second concurrent run must not see "Port 8787 is already in use": the scheduler's
    HTTP server asks for a free port (":0"), no dashboard."""
    import distributed

    from mcloads.campaign.dispatch import Dispatcher

    seen = {}

    class _Stop(Exception):
        pass

    def fake_cluster(**kw):
        seen.update(kw)
        raise _Stop

    monkeypatch.setattr(distributed, "LocalCluster", fake_cluster)
    with pytest.raises(_Stop):
        Dispatcher(workers=1).run(object(), [(0, [0]), (1, [1])], lambda out: None)
    assert seen["dashboard_address"] is None
    assert seen["scheduler_kwargs"]["dashboard_address"] == ":0"
