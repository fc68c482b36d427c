"""The on-disk cache of simulated pivot factors changes no result, only the time."""

from __future__ import annotations

from mcloads.campaign.statistics import tolerance as T


def test_cached_factor_equals_the_simulation_and_a_bad_file_is_ignored(tmp_path, monkeypatch):
    monkeypatch.setenv("MCLOADS_CACHE", str(tmp_path))
    args = ("gumbel", 30, 0.0, 0.99865, 0.90)
    T._pivot_factor_at.cache_clear()
    first = T._pivot_factor_at(*args)
    files = list((tmp_path / "pivot").glob("gumbel-n30-*.json"))
    assert len(files) == 1
    assert first == T._simulate_pivot_factor(*args)  # bit for bit
    T._pivot_factor_at.cache_clear()
    assert T._pivot_factor_at(*args) == first  # read back from disk
    files[0].write_text("{not json")  # a damaged entry is recomputed and rewritten
    T._pivot_factor_at.cache_clear()
    assert T._pivot_factor_at(*args) == first
    assert '"k"' in files[0].read_text()
    T._pivot_factor_at.cache_clear()


def test_an_unwritable_cache_is_ignored(tmp_path, monkeypatch):
    blocker = tmp_path / "file"
    blocker.write_text("")
    monkeypatch.setenv("MCLOADS_CACHE", str(blocker / "below-a-file"))
    T._pivot_factor_at.cache_clear()
    assert T._pivot_factor_at("gumbel", 20, 0.0, 0.99865, 0.90) == \
        T._simulate_pivot_factor("gumbel", 20, 0.0, 0.99865, 0.90)
    T._pivot_factor_at.cache_clear()
