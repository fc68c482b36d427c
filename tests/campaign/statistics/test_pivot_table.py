"""The pivot factors shipped with the package (``pivot_factors.json``, written by
``python -m mcloads.campaign.statistics.pivot_table``) are the simulation's numbers, cover
the whole default grid, and are used before the user cache: they change no result, only the
time of a first campaign on a new machine."""

from __future__ import annotations

import math

import pytest

from mcloads.campaign.statistics import pivot_table
from mcloads.campaign.statistics import tolerance as T


def test_the_shipped_grid_is_whole():
    shipped = T._shipped_pivot_factors()
    want = {T.pivot_key(*pt) for pt in pivot_table.grid_points()}
    assert len(want) == 31 * (1 + len(T.GEV_XI_GRID) + len(T.WEIBULL_C_GRID))
    assert set(shipped) == want, "regenerate: python -m mcloads.campaign.statistics.pivot_table"
    assert all(math.isfinite(k) and abs(k) < 10.0 for k in shipped.values())


@pytest.mark.parametrize("point", [("gumbel", 100, 0.0), ("gev", 100, 0.1), ("gev", 100, 2.0),
                                   ("weibull", 110, 3.0)])
def test_shipped_factors_are_the_simulated_ones(point):
    """A shipped factor is what the simulation gives for its key: bit for bit on the machine
    that wrote the file (and on this development machine: the 105 user-cache entries it
    shared with the file were equal); to 1e-9 wherever another CPU or libm rounds the fits'
    last bits differently (the factor's Monte Carlo error is ~1e-2)."""
    args = (*point, T.P_DEFAULT, T.CONFIDENCE_DEFAULT)
    shipped = T._shipped_pivot_factors()[T.pivot_key(*args)]
    assert shipped == pytest.approx(T._simulate_pivot_factor(*args), rel=1e-9, abs=0.0)


def test_shipped_factors_come_before_the_cache_and_other_points_are_simulated(tmp_path,
                                                                           monkeypatch):
    monkeypatch.setenv("MCLOADS_CACHE", str(tmp_path))
    simulated = []

    def simulate(*args):
        simulated.append(args)
        return 1.25

    monkeypatch.setattr(T, "_simulate_pivot_factor", simulate)
    T._pivot_factor_at.cache_clear()
    try:
        # n = 300, xi = 0.15: the shipped points xi = 0.1 and 0.2 of n = 300
        k = T.pivot_factor("gev", 300, 0.15)
        a, b = (T._shipped_pivot_factors()[T.pivot_key("gev", 300, xi, T.P_DEFAULT,
                                                       T.CONFIDENCE_DEFAULT)]
                for xi in (0.1, 0.2))
        assert k == pytest.approx(0.5 * (a + b), rel=1e-12)
        # n = 1,000 uses the n = 400 table scaled by sqrt(400 / 1000): shipped too
        T.pivot_factor("weibull", 1000, 2.0)
        T.pivot_factor("gumbel", 255)
        assert simulated == [] and not (tmp_path / "pivot").exists()
        # a point off the shipped grid (n < 100, another confidence) is simulated and cached
        assert T.pivot_factor("gev", 50, 0.1) == 1.25
        assert T.pivot_factor("gumbel", 200, confidence=0.95) == 1.25
        # (xi = 0.1 and its upper neighbour 0.2 for the interpolation)
        assert [s[:3] for s in simulated] == [("gev", 50, 0.1), ("gev", 50, 0.2),
                                              ("gumbel", 200, 0.0)]
        assert len(list((tmp_path / "pivot").glob("*.json"))) == 3
    finally:
        T._pivot_factor_at.cache_clear()


def test_a_shipped_file_of_another_version_is_not_used(monkeypatch):
    class Files:
        def joinpath(self, name):
            return self

        def read_text(self):
            return '{"version": -1, "factors": {"x": 1.0}}'

    import importlib.resources

    monkeypatch.setattr(importlib.resources, "files", lambda pkg: Files())
    T._shipped_pivot_factors.cache_clear()
    try:
        assert T._shipped_pivot_factors() == {}
    finally:
        monkeypatch.undo()
        T._shipped_pivot_factors.cache_clear()


def test_the_writer_makes_a_file_the_reader_takes(tmp_path, monkeypatch):
    """``python -m mcloads.campaign.statistics.pivot_table`` on a two-point grid: the file
    has the current version and the simulated factors under their keys, and the reader
    returns them."""
    import importlib.resources
    import json

    points = [("gumbel", 30, 0.0, T.P_DEFAULT, T.CONFIDENCE_DEFAULT),
              ("gev", 30, 0.1, T.P_DEFAULT, T.CONFIDENCE_DEFAULT)]
    monkeypatch.setattr(pivot_table, "grid_points", lambda: list(points))
    out = tmp_path / T.SHIPPED_PIVOT_FACTORS
    assert pivot_table.main(["--workers", "1", "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["version"] == T.PIVOT_CACHE_VERSION
    assert data["factors"] == {T.pivot_key(*pt): T._simulate_pivot_factor(*pt) for pt in points}
    monkeypatch.setattr(importlib.resources, "files", lambda pkg: tmp_path)
    T._shipped_pivot_factors.cache_clear()
    try:
        assert T._shipped_pivot_factors() == data["factors"]
    finally:
        monkeypatch.undo()
        T._shipped_pivot_factors.cache_clear()
