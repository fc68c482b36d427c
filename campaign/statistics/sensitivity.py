"""Input-to-load sensitivity: Spearman rank correlation, partial rank correlation, drivers.

Numeric inputs: Spearman rho (:func:`spearman_matrix`), share of variance rho^2.
Categorical inputs (strings, e.g. which library buildup curve an engine drew):
:func:`categorical_matrix`, the correlation ratio eta^2 = SS_between / SS_total of the
per-case extrema and the Kruskal-Wallis H test with tie correction (Kruskal & Wallis 1952;
scipy.stats.kruskal), both vectorised over items. Derived drivers (``driver:<name>``
events the pipeline computes per case from its inputs, :data:`DRIVER_DIMENSIONS`) are
numeric inputs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import stats


def _ranks(a: np.ndarray) -> np.ndarray:
    """Average ranks along cases (axis 0), ties averaged.

    Ranked along the rows of the transposed copy, each item's cases contiguous (2,000
    cases x 1,500 items: 0.78 -> 0.43 s), and returned as ``rankdata(a, axis=0)`` returns
    them, the same values in the same (column-major) layout."""
    a = np.asarray(a)
    if a.ndim != 2:
        return stats.rankdata(a, axis=0)
    return stats.rankdata(np.ascontiguousarray(a.T), axis=1).T


def _standardise(r: np.ndarray) -> np.ndarray:
    d = r - r.mean(axis=0)
    norm = np.sqrt((d * d).sum(axis=0))
    with np.errstate(invalid="ignore", divide="ignore"):
        return d / norm


def _groups_by_missing(loads: np.ndarray):
    """Group load columns by their pattern of missing cases (usually one pattern)."""
    miss = ~np.isfinite(loads)
    keys = np.packbits(miss, axis=0).T
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    for g in range(inv.max() + 1):
        cols = np.flatnonzero(inv.ravel() == g)
        yield cols, ~miss[:, cols[0]]


def spearman_matrix(inputs, loads) -> tuple[np.ndarray, list[str]]:
    """Spearman rank correlation of every sampled input with every load, vectorised.

    Parameters
    ----------
    inputs : ndarray, shape (n_cases, n_inputs)
        Sampled input values per case [input units].
    loads : ndarray, shape (n_cases, n_items)
        Per-case load statistic (e.g. per-case maximum) [load unit]; NaN = missing case.

    Returns
    -------
    rho : ndarray, shape (n_inputs, n_items) [-]
        NaN where an input or load is constant, or fewer than 3 cases remain.
    warnings : list of str
    """
    X = np.asarray(inputs, float)
    Y = np.asarray(loads, float)
    X = X[:, None] if X.ndim == 1 else X
    Y = Y[:, None] if Y.ndim == 1 else Y
    rho = np.full((X.shape[1], Y.shape[1]), np.nan)
    warn: list[str] = []
    for cols, rows in _groups_by_missing(Y):
        rows = rows & np.all(np.isfinite(X), axis=1)
        if rows.sum() < 3:
            warn += [f"item {j}: fewer than 3 complete cases; no correlation" for j in cols]
            continue
        zx = _standardise(_ranks(X[rows]))
        zy = _standardise(_ranks(Y[np.ix_(rows, cols)]))
        rho[:, cols] = zx.T @ zy
    warn += [f"input {i}: constant; correlation NaN" for i in np.flatnonzero(np.nanstd(X, axis=0) == 0)]
    return rho, warn


def prcc_matrix(inputs, loads) -> tuple[np.ndarray, list[str]]:
    """Partial rank correlation of each input with each load, given all other inputs.

    From the correlation matrix R of the input ranks and the vector r of input-load rank
    correlations, by the Schur complement: with ``b = R^-1 r``, ``P_yy = 1/(1 - r.b)``,
    ``PRCC_j = b_j P_yy / sqrt(((R^-1)_jj + b_j^2 P_yy) P_yy)``. Needs n_cases > n_inputs + 1
    and non-collinear inputs.
    """
    X = np.asarray(inputs, float)
    X = X[:, None] if X.ndim == 1 else X
    rho, warn = spearman_matrix(X, loads)
    ok = np.all(np.isfinite(X), axis=1)
    if ok.sum() <= X.shape[1] + 1:
        return np.full_like(rho, np.nan), warn + ["fewer cases than inputs + 2; PRCC not formed"]
    R = np.corrcoef(_ranks(X[ok]), rowvar=False).reshape(X.shape[1], X.shape[1])
    Ri = np.linalg.pinv(R)
    b = Ri @ rho
    with np.errstate(invalid="ignore", divide="ignore"):
        pyy = 1.0 / (1.0 - np.sum(rho * b, axis=0))
        pjj = np.diag(Ri)[:, None] + b**2 * pyy
        out = b * pyy / np.sqrt(pjj * pyy)
    return np.clip(out, -1, 1), warn


@dataclass
class Drivers:
    """Top-k inputs per load by |correlation|: arrays of shape (n_items, k)."""

    index: np.ndarray
    value: np.ndarray
    names: np.ndarray | None = None
    warnings: list[str] = field(default_factory=list)


def top_drivers(corr, k: int = 5, input_names=None) -> Drivers:
    """The k inputs with the largest |corr| for each load (NaN sorts last)."""
    c = np.asarray(corr, float)
    k = min(k, c.shape[0])
    key = np.where(np.isfinite(c), -np.abs(c), np.inf)
    idx = np.argsort(key, axis=0, kind="stable")[:k].T
    val = np.take_along_axis(c.T, idx, axis=1)
    names = None if input_names is None else np.asarray(input_names, dtype=object)[idx]
    return Drivers(idx, val, names)


DRIVER_PREFIX = "driver:"
DRIVER_DIMENSIONS = {"peak_differential_thrust": "force", "start_delay_difference": "time",
                     "release_minus_full_thrust": "time", "same_booster_curve": "-"}
"""Derived per-case drivers (event rows ``driver:<name>[:<engine a>|<engine b>]`` of the
events table, value in its ``time`` column) -> dimension of the value (``"-"``: none).
The events table's ``time`` unit (s) does not apply to them: their unit is this dimension
in the campaign's unit system."""


def driver_dimension(event: str) -> str | None:
    """Dimension of a derived-driver event name (None if it is not a known driver)."""
    if not event.startswith(DRIVER_PREFIX):
        return None
    return DRIVER_DIMENSIONS.get(event[len(DRIVER_PREFIX):].split(":")[0])


def _codes(values) -> tuple[np.ndarray, np.ndarray]:
    """Integer group codes of a categorical column (-1 = missing) and the level names."""
    v = np.asarray(values, dtype=object)
    missing = np.array([x is None or (isinstance(x, float) and not np.isfinite(x)) for x in v], dtype=bool)
    levels, inv = np.unique(v[~missing].astype(str), return_inverse=True)
    codes = np.full(v.shape[0], -1, dtype=np.int64)
    codes[~missing] = inv.ravel()
    return codes, levels


def _tie_sums(r: np.ndarray) -> np.ndarray:
    """Per column: sum over tie groups of t^3 - t (t = tie-group size), vectorised."""
    n, m = r.shape
    if n == 0:
        return np.zeros(m)
    s = np.sort(r, axis=0)
    new = np.vstack([np.ones((1, m), dtype=bool), s[1:] != s[:-1]])
    run = np.cumsum(new, axis=0) - 1 + np.arange(m) * n  # run id, unique over columns
    t = np.bincount(run.T.ravel(), minlength=n * m).reshape(m, n).astype(float)
    return (t**3 - t).sum(axis=1)


def _centred_ranked(y):
    """What eta^2 and H need of load columns on one set of cases: centred values, total
    sum of squares, ranks (ties averaged) and the tie correction factor."""
    n = y.shape[0]
    d = y - y.mean(axis=0)
    r = _ranks(y)
    return d, (d * d).sum(axis=0), r, 1.0 - _tie_sums(r) / (n**3 - n)


def _effects_one(codes, y, cache):
    """eta^2, Kruskal-Wallis H, its degrees of freedom and the number of one-case groups
    left out, of one categorical input (codes >= 0) vs columns ``y`` that share their
    complete cases. ``cache``: dict of :func:`_centred_ranked` results by row set, shared
    by the inputs (ranks once per item and case set)."""
    k = int(codes.max()) + 1 if codes.size else 0
    cnt = np.bincount(codes, minlength=k).astype(float)
    keep = cnt >= 2  # groups of one case: left out (a singleton "explains" its own deviation)
    n_single = int((cnt == 1).sum())
    rows = keep[codes]
    n = int(rows.sum())
    if keep.sum() < 2 or n < 3:
        return np.full(y.shape[1], np.nan), np.full(y.shape[1], np.nan), 0, n_single
    key = np.packbits(rows).tobytes()
    if key not in cache:
        cache[key] = _centred_ranked(y[rows])
    d, sst, r, tie = cache[key]
    remap = np.cumsum(keep) - 1
    G = np.zeros((n, int(keep.sum())))
    G[np.arange(n), remap[codes[rows]]] = 1.0      # indicator matrix of the kept groups
    cnt = cnt[keep][:, None]
    gs = G.T @ d                                   # (k, m) group sums of the centred values
    ssb = (gs * gs / cnt).sum(axis=0)
    rs = G.T @ r                                   # rank sums per group
    h = 12.0 / (n * (n + 1)) * (rs * rs / cnt).sum(axis=0) - 3.0 * (n + 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        eta2 = np.where(sst > 0, ssb / sst, np.nan)
        h = np.where(tie > 0, h / tie, np.nan)
    return np.clip(eta2, 0.0, 1.0), h, int(keep.sum()) - 1, n_single


def categorical_matrix(inputs, loads) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Correlation ratio eta^2 and Kruskal-Wallis p of every categorical input vs every load.

    ``eta^2 = SS_between / SS_total`` (the share of the load's variance explained by the
    group means; group sums by one indicator-matrix product for all items). Kruskal-Wallis
    ``H = 12 / (N (N + 1)) sum_g R_g^2 / n_g - 3 (N + 1)`` on the ranks (ties averaged),
    divided by the tie correction ``1 - sum(t^3 - t) / (N^3 - N)``, ``p = chi2.sf(H, k - 1)``
    (= scipy.stats.kruskal). Per item, cases with a missing load or input are dropped, then
    groups with fewer than 2 cases (with a warning); at least 2 groups and 3 cases must
    remain. Under no effect, E[eta^2] = (k - 1) / (N - 1) (rho^2: 1 / (N - 1)).

    Parameters
    ----------
    inputs : array-like, shape (n_cases, n_inputs)
        Category labels per case (anything ``str`` can name; None / NaN = missing).
    loads : ndarray, shape (n_cases, n_items)
        Per-case load statistic [load unit]; NaN = missing case.

    Returns
    -------
    eta2 : ndarray, shape (n_inputs, n_items) [-]
    p : ndarray, shape (n_inputs, n_items) [-]
        Kruskal-Wallis p-value; NaN where eta^2 is NaN or every kept load value is tied.
    warnings : list of str
    """
    C = np.asarray(inputs, dtype=object)
    C = C[:, None] if C.ndim == 1 else C
    Y = np.asarray(loads, float)
    Y = Y[:, None] if Y.ndim == 1 else Y
    eta2 = np.full((C.shape[1], Y.shape[1]), np.nan)
    pval = np.full_like(eta2, np.nan)
    warn: list[str] = []
    coded = [_codes(C[:, i]) for i in range(C.shape[1])]
    for i, (_, levels) in enumerate(coded):
        if len(levels) < 2:
            warn.append(f"input {i}: fewer than 2 categories; eta^2 NaN")
    dropped = np.zeros(C.shape[1], dtype=int)
    for cols, ok in _groups_by_missing(Y):
        cache: dict = {}
        y = Y[np.ix_(ok, cols)]
        for i, (codes, levels) in enumerate(coded):
            if len(levels) < 2:
                continue
            sub = codes[ok]
            have = sub >= 0
            if not have.all():  # cases with a missing category: their own case set
                e, h, df, nd = _effects_one(sub[have], y[have], {})
            else:
                e, h, df, nd = _effects_one(sub, y, cache)
            dropped[i] = max(dropped[i], nd)
            eta2[i, cols] = e
            if df > 0:
                pval[i, cols] = stats.chi2.sf(h, df)
    warn += [f"input {i}: up to {d} categor(ies) with fewer than 2 cases left out"
             for i, d in enumerate(dropped) if d]
    return eta2, pval, warn


def share_rank(share) -> np.ndarray:
    """Rank 1..n of the inputs (axis 0) by decreasing share per item; NaN ranked last,
    ties in input order."""
    s = np.asarray(share, float)
    key = np.where(np.isfinite(s), -s, np.inf)
    order = np.argsort(key, axis=0, kind="stable")
    rank = np.empty_like(order)
    np.put_along_axis(rank, order, np.arange(1, s.shape[0] + 1)[:, None].repeat(s.shape[1], axis=1), axis=0)
    return rank
