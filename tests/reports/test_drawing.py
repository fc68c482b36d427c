"""The figure-drawing helper process (reports.drawing): the same pixels, and a report
even when the helper dies."""

from __future__ import annotations

import pytest

from mcloads.reports import drawing as D
from mcloads.reports.build import build_document, load_campaign
from mcloads.reports.document import Fig


def _figures(doc) -> list[Fig]:
    return [b for s in doc.sections for b in s.blocks if isinstance(b, Fig)]


@pytest.fixture(scope="module")
def serial(smoke_dir):
    data = load_campaign(smoke_dir)
    return data, _figures(build_document(data, drawer=False))


def test_helper_draws_the_same_pixels(serial, monkeypatch):
    data, ref = serial
    used = []
    finish = D.FigureDrawer.finish

    def spy(self):
        finish(self)
        used.append(self.drawn_by_helper)
    monkeypatch.setattr(D.FigureDrawer, "finish", spy)
    monkeypatch.setenv("MCLOADS_REPORT_WORKERS", "1")
    got = _figures(build_document(data, drawer=True))
    assert used and used[0] > 0, "the helper drew no figure"
    assert len(got) == len(ref) and [f.number for f in got] == [f.number for f in ref]
    for a, b in zip(ref, got):
        assert a.png == b.png and (a.rgba == b.rgba).all(), a.number


def test_a_dead_helper_still_gives_the_whole_report(serial, monkeypatch):
    """The helper killed after its first figure: its figures are drawn here, every
    figure is there and identical."""
    data, ref = serial
    submit = D.FigureDrawer.submit
    state = {"n": 0}

    def killing(self, block, fig):
        submit(self, block, fig)
        state["n"] += 1
        if state["n"] == 2 and self._proc is not None:
            self._proc.kill()
            self._proc.join()
    monkeypatch.setattr(D.FigureDrawer, "submit", killing)
    monkeypatch.setenv("MCLOADS_REPORT_WORKERS", "1")
    got = _figures(build_document(data, drawer=True))
    assert len(got) == len(ref)
    for a, b in zip(ref, got):
        assert a.png == b.png, a.number


def test_no_helper_from_a_script_without_a_file(monkeypatch):
    import sys
    import types

    monkeypatch.delenv("MCLOADS_REPORT_WORKERS", raising=False)
    monkeypatch.setitem(sys.modules, "__main__", types.SimpleNamespace(__file__="<stdin>"))
    assert D.helper_wanted() is False
    monkeypatch.setenv("MCLOADS_REPORT_WORKERS", "1")
    assert D.helper_wanted() is True
