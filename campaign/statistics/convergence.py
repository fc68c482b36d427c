"""Convergence of campaign statistics with the number of cases, and an early-stop rule.

Statistics are evaluated on case-id-ordered prefixes of the cases (the first N_j cases),
so a campaign that is extended with more cases reproduces its earlier checkpoints exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .extrema import as_2d, moments
from .tolerance import CONFIDENCE_DEFAULT, P_DEFAULT, lognormal_bound, normal_bound, order_statistic_bound


def _stat_mean(x, p, c):
    return moments(x)[1]


def _stat_std(x, p, c):
    return moments(x)[2]


STATISTICS = {
    "mean": _stat_mean,
    "std": _stat_std,
    "normal_bound": lambda x, p, c: np.atleast_1d(normal_bound(x, p, c).value),
    "lognormal_bound": lambda x, p, c: np.atleast_1d(lognormal_bound(x, p, c).value),
    "order_statistic_bound": lambda x, p, c: np.atleast_1d(order_statistic_bound(x, p, c).value),
}


def checkpoints(n_cases: int, fractions=np.linspace(0.1, 1.0, 10), n_min: int = 3) -> np.ndarray:
    """Prefix sizes ``round(f n_cases)`` for each fraction, unique, at least ``n_min``."""
    n = np.unique(np.round(np.asarray(fractions, float) * n_cases).astype(int))
    return n[(n >= n_min) & (n <= n_cases)]


@dataclass
class ConvergenceTable:
    """Each statistic against N: ``values[s]``, ``lower[s]``, ``upper[s]`` have shape
    ``(n_checkpoints, n_items)``; ``n`` holds the prefix sizes."""

    n: np.ndarray
    values: dict[str, np.ndarray]
    lower: dict[str, np.ndarray]
    upper: dict[str, np.ndarray]
    level: float
    warnings: list[str] = field(default_factory=list)


def _bootstrap_band(fn, xp, rng, n_boot, level, p, c, max_elements=20_000_000):
    n, m = xp.shape
    idx = rng.integers(0, n, size=(n_boot, n))
    out = np.empty((n_boot, m))
    chunk = max(1, max_elements // (n_boot * n))
    for j0 in range(0, m, chunk):
        rs = np.moveaxis(xp[:, j0:j0 + chunk][idx], 1, 0).reshape(n, -1)
        out[:, j0:j0 + chunk] = fn(rs, p, c).reshape(n_boot, -1)
    with np.errstate(invalid="ignore"):
        return np.nanquantile(out, [(1 - level) / 2, (1 + level) / 2], axis=0)


def convergence_table(x, rng: np.random.Generator | None = None, statistics=("mean", "std", "normal_bound"),
                      fractions=np.linspace(0.1, 1.0, 10), n_boot: int = 200, level: float = 0.90,
                      p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT) -> ConvergenceTable:
    """Statistics over case-id-ordered prefixes with percentile bootstrap bands.

    Parameters
    ----------
    x : ndarray, shape (n_cases,) or (n_cases, n_items) [load unit]
    rng : numpy.random.Generator or None
        Resampling source; ``None`` or ``n_boot = 0`` skips the bands (NaN).
    statistics : names from :data:`STATISTICS`
    """
    a, _ = as_2d(x)
    unknown = [s for s in statistics if s not in STATISTICS]
    if unknown:
        raise ValueError(f"statistics {unknown}: expected names from {sorted(STATISTICS)}")
    ns = checkpoints(a.shape[0], fractions)
    shape = (len(ns), a.shape[1])
    vals = {s: np.full(shape, np.nan) for s in statistics}
    lo = {s: np.full(shape, np.nan) for s in statistics}
    hi = {s: np.full(shape, np.nan) for s in statistics}
    for i, n in enumerate(ns):
        for s in statistics:
            vals[s][i] = STATISTICS[s](a[:n], p, confidence)
            if rng is not None and n_boot > 0:
                lo[s][i], hi[s][i] = _bootstrap_band(STATISTICS[s], a[:n], rng, n_boot, level, p, confidence)
    warn = [f"statistic {s}: NaN at N={ns[i]} for some items" for s in statistics
            for i in range(len(ns)) if np.isnan(vals[s][i]).any()]
    return ConvergenceTable(ns, vals, lo, hi, level, warn)


def early_stop_index(history, rel_tol: float = 0.01, k: int = 3) -> int | None:
    """First checkpoint index i at which every item's bound changed by less than ``rel_tol``
    (relative) over each of the last ``k`` checkpoint steps; None if never.

    ``history`` has shape (n_checkpoints, n_items). The change at step j is
    ``|b_j - b_{j-1}| / |b_j|`` (0 for an unchanged value, also an exact zero: see
    :func:`relative_changes`); a NaN change (missing bound) never counts as converged.
    """
    rel = relative_changes(history)
    ok = np.all(rel < rel_tol, axis=1)  # step j -> j+1, NaN compares False
    run = 0
    for j, good in enumerate(ok):
        run = run + 1 if good else 0
        if run >= k:
            return j + 1
    return None


@dataclass
class EarlyStop:
    """Result of :func:`monitor_bounds`: ``stop_index``/``stop_n`` are None if not converged."""

    n: np.ndarray
    bounds: np.ndarray
    stop_index: int | None
    stop_n: int | None
    rel_tol: float
    k: int


def monitor_bounds(x, schedule, rel_tol: float = 0.01, k: int = 3, statistic: str = "normal_bound",
                   p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT) -> EarlyStop:
    """Evaluate the P-bound of every item at each prefix size in ``schedule`` and apply
    :func:`early_stop_index`. Deterministic: it depends only on the data and the schedule."""
    a, _ = as_2d(x)
    ns = np.asarray(schedule, int)
    b = np.stack([STATISTICS[statistic](a[:n], p, confidence) for n in ns])
    i = early_stop_index(b, rel_tol, k)
    return EarlyStop(ns, b, i, None if i is None else int(ns[i]), rel_tol, k)


# --- design values over case-id prefixes, and the early stop of ``mcloads run`` ----------

TOP_ITEMS = 10
"""Items of interest when no item names an interface: the largest |design| values."""


def design_rule():
    """The campaign design rule ``design_values(x, side, p, confidence)``
    (:mod:`mcloads.campaign.statistics.design`), imported when first needed."""
    from .design import design_values

    return design_values


def _is_missing(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v)) or str(v).strip() == ""


def interface_item_names(items) -> list[str]:
    """Names of the interface items of an items table, without directional items.

    ``items``: the ``items.parquet`` table (name column ``item`` or ``name``). An item is
    of interest when its ``interface`` is non-empty and its ``direction_deg`` is NaN (the
    ``:dirNNN`` directional items are left out). Empty when the table has no ``interface``
    column or no item names an interface (callers then fall back to :func:`top_design_items`).
    """
    if items is None or "interface" not in getattr(items, "columns", ()):
        return []
    key = "item" if "item" in items.columns else "name"
    names = items[key].to_numpy(dtype=object)
    itf = items["interface"].to_numpy(dtype=object)
    direc = (items["direction_deg"].to_numpy(dtype=float) if "direction_deg" in items.columns
             else np.full(len(items), np.nan))
    return [str(n) for n, i, d in zip(names, itf, direc) if not _is_missing(i) and np.isnan(d)]


def top_design_items(names, design_max, design_min, top: int = TOP_ITEMS) -> list[str]:
    """The ``top`` items with the largest ``max(|design_max|, |design_min|)`` (NaN last; ties
    in the given item order), returned in the given item order."""
    with np.errstate(invalid="ignore"):
        mag = np.fmax(np.abs(np.asarray(design_max, float)), np.abs(np.asarray(design_min, float)))
    key = np.where(np.isfinite(mag), -mag, np.inf)
    pick = np.sort(np.argsort(key, kind="stable")[:top])
    return [names[j] for j in pick if np.isfinite(mag[j])]


def stop_schedule(min_cases: int, every: int, n_cases: int) -> np.ndarray:
    """Early-stop checkpoints ``N = min_cases, min_cases + every, ... <= n_cases``."""
    if n_cases < min_cases:
        return np.zeros(0, dtype=int)
    return np.arange(min_cases, n_cases + 1, every, dtype=int)


def relative_changes(history) -> np.ndarray:
    """``|b_j - b_{j-1}| / |b_j|`` per step (rows) and value (columns) of a history
    ``(n_checkpoints, n_values)``; an unchanged value (also an exact zero) has change 0,
    a NaN value gives NaN."""
    b = np.asarray(history, float)
    if b.ndim == 1:
        b = b[:, None]
    d = np.abs(np.diff(b, axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(d == 0, 0.0, d / np.abs(b[1:]))


@dataclass
class StopDecision:
    """One evaluated early-stop checkpoint: the prefix size, the monitored values (both
    sides, ``"item:side"`` names), the largest relative change over the last k steps, and
    whether the run stops there."""

    n: int
    values: np.ndarray
    max_change: float
    stop: bool


class StopMonitor:
    """The early-stop rule of ``mcloads run``, fed with case-id prefixes.

    The checkpoints are N = ``min_cases``, ``min_cases + every``, ... ``<= n_cases``; at each
    one the design values of the monitored items (both sides) are computed on the cases
    with id < N, in case-id order. The run stops at the first checkpoint where every
    monitored value changed by less than ``tolerance`` (relative to the newer value, see
    :func:`relative_changes`) over each of the last ``k`` checkpoint steps
    (:func:`early_stop_index` on the last k + 1 rows). A value that is NaN at every one of
    those checkpoints (no design value, e.g. no valid case) is left out; a value NaN at some
    of them only counts as moved. The decision depends only on the data of the prefixes, not
    on the order in which cases complete.

    ``items``: the monitored item names, or empty: then the :data:`TOP_ITEMS` items with the
    largest |design| at the first checkpoint (all ``all_items`` evaluated once) are
    monitored from there on.
    """

    def __init__(self, tolerance: float, k: int, every: int, min_cases: int, n_cases: int,
                 items, all_items, p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT):
        self.tolerance, self.k = float(tolerance), int(k)
        self.schedule = stop_schedule(int(min_cases), int(every), int(n_cases))
        self.items = list(items)
        self.all_items = list(all_items)
        self.p, self.confidence = p, confidence
        self.history: list[np.ndarray] = []
        self.decisions: list[StopDecision] = []
        self.next = 0  # index into schedule of the next checkpoint to evaluate
        self.stop_n: int | None = None

    def pending(self, complete_below: int) -> list[int]:
        """Checkpoints not yet evaluated whose cases (ids < N) are all complete."""
        if self.stop_n is not None:
            return []
        return [int(n) for n in self.schedule[self.next:] if n <= complete_below]

    def value_names(self) -> list[str]:
        return [f"{n}:{s}" for s in ("max", "min") for n in self.items]

    def evaluate(self, n: int, frame_for) -> StopDecision:
        """Evaluate checkpoint ``n``; ``frame_for(items, n)`` returns ``(xmax, xmin)``, the
        per-case extrema ``(n_done_cases, n_items)`` of those items on the cases with
        id < n, case-id ordered."""
        assert self.stop_n is None and n == int(self.schedule[self.next])
        rule = design_rule()
        if not self.items:  # fallback: the largest design values at the first checkpoint
            xmax, xmin = frame_for(self.all_items, n)
            dmax = rule(xmax, "max", self.p, self.confidence).value
            dmin = rule(xmin, "min", self.p, self.confidence).value
            self.items = top_design_items(self.all_items, dmax, dmin)
        xmax, xmin = frame_for(self.items, n)
        v = np.concatenate([np.asarray(rule(xmax, "max", self.p, self.confidence).value, float),
                            np.asarray(rule(xmin, "min", self.p, self.confidence).value, float)])
        self.history.append(v)
        self.next += 1
        h = np.stack(self.history[-(self.k + 1):])
        stop, worst = False, float("nan")
        if len(h) == self.k + 1 and h.shape[1]:
            keep = ~np.all(np.isnan(h), axis=0)
            rel = relative_changes(h[:, keep])
            stop = bool(keep.any()) and early_stop_index(h[:, keep], self.tolerance, self.k) == self.k
            worst = float(np.nanmax(rel)) if keep.any() and np.isfinite(rel).any() else float("nan")
        d = StopDecision(int(n), v, worst, stop)
        self.decisions.append(d)
        if stop:
            self.stop_n = int(n)
        return d
