"""The figure-drawing helper process (reports.drawing): the same pixels, and every
figure even when the helper dies."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from mcloads.reports import drawing as D
from mcloads.reports import figures as F
from mcloads.reports.document import Fig


def _make_figures() -> list:
    """Report figures of several kinds (an envelope with branches and a legend below, a
    one-panel exceedance figure with a log axis, histories) on fixed data."""
    rng = np.random.default_rng(7)
    rows = []
    for a, b, st in (("1", "2", (0.0, 100.0)), ("2", "3", (100.0, 200.0)),
                     ("2", "9", (100.0, 150.0))):
        for n, x in zip((a, b), st):
            rows.append({"item": f"M_{a}-{b}_at{n}", "quantity": "moment", "plane": "pitch",
                         "part": "total", "unit": "lbf-in", "node": n, "element": f"{a}-{b}",
                         "station": x, "max": 1 + x, "min": -1 - x, "mean_max": 0.5,
                         "mean_min": -0.5, "design_max": 2 + x, "design_min": -2 - x})
    env = pd.DataFrame(rows)
    figs = [F.envelope(env, "moment", "pitch", "lbf-in") for _ in range(2)]
    row = pd.Series({"design_max": 4.0, "fit_max": "normal"})
    figs += [F.exceedance([("M_1-2_at1 (max)", "lbf-in", rng.normal(size=200), row, "max")],
                          0.99865) for _ in range(2)]
    t = np.linspace(0.0, 2.0, 400)
    for k in range(3):
        df = pd.DataFrame({"t": t, "M:pitch": np.sin((k + 1) * t)})
        figs.append(F.history_figure(df, {"M:pitch": "lbf-in"}, {"release": 0.5}, "M:pitch",
                                     f"case {k}", 1.0, xlabel="Time [s]"))
    return figs


@pytest.fixture(scope="module")
def reference():
    return [F.render(f, True, True) for f in _make_figures()]


def _draw(monkeypatch, kill_after: int | None = None):
    monkeypatch.setenv("MCLOADS_REPORT_WORKERS", "1")
    drawer = D.FigureDrawer(True, True)
    assert drawer._proc is not None, "no helper process started"
    blocks = []
    for k, fig in enumerate(_make_figures()):
        block = Fig(f"figure {k}", None, None, k + 1)
        drawer.submit(block, fig)
        blocks.append(block)
        if kill_after is not None and k + 1 == kill_after:
            drawer._proc.kill()
            drawer._proc.join()
    drawer.finish()
    return drawer, blocks


def test_helper_draws_the_same_pixels(reference, monkeypatch):
    drawer, blocks = _draw(monkeypatch)
    assert drawer.drawn_by_helper > 0, "the helper drew no figure"
    for (png, rgba), b in zip(reference, blocks):
        assert b.png == png and (b.rgba == rgba).all(), b.caption


def test_a_dead_helper_still_gives_every_figure(reference, monkeypatch):
    """The helper killed after two figures were sent: what it held is drawn here."""
    _drawer, blocks = _draw(monkeypatch, kill_after=2)
    for (png, _rgba), b in zip(reference, blocks):
        assert b.png == png, b.caption


def test_no_helper_from_a_script_without_a_file(monkeypatch):
    import sys
    import types

    monkeypatch.delenv("MCLOADS_REPORT_WORKERS", raising=False)
    monkeypatch.setitem(sys.modules, "__main__", types.SimpleNamespace(__file__="<stdin>"))
    assert D.helper_wanted() is False
    monkeypatch.setenv("MCLOADS_REPORT_WORKERS", "0")
    assert D.helper_wanted() is False
    monkeypatch.setenv("MCLOADS_REPORT_WORKERS", "1")
    assert D.helper_wanted() is True


def test_render_empties_the_figure_and_draws_the_same_pixels():
    """``render`` empties the figure it drew (``figures.discard``: its Axes removed without
    ``Axes.clear``); the raster is the one a second, untouched copy of the figure gives."""
    import pickle

    fig = _make_figures()[0]
    twin = pickle.loads(pickle.dumps(fig))  # the helper process receives figures so
    F.FigureCanvasAgg(twin)
    png, rgba = F.render(fig, True, True)
    assert fig.axes == [] and fig.texts == [] and fig.legends == []
    png2, rgba2 = F.render(twin, True, True)
    assert png == png2 and np.array_equal(rgba, rgba2)
