"""Items worth a statistic: numerically-zero items and exact duplicates.

A recovered item whose every per-case extreme is round-off (the moment at a free end, the
bending moment at a pinned node) carries no load, and two items with the same series under two
names (the axial force at both ends of an element without distributed load, the moment at a
node from both adjacent elements) carry one load. Fitting and ranking them anyway puts noise
(fits of 1e-11 lbf-in) and double rows into the governing tables. :func:`fold_items` finds
both from the per-case extrema themselves, so it holds for any model and recovery method.

Pure functions over numpy arrays; data convention as the rest of the package: per-case extrema
of shape ``(n_cases, n_items)`` in case-id order, NaN = missing case.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ZERO_RTOL = 1e-9
"""An item is numerically zero when its largest absolute extreme is at most ``ZERO_RTOL``
times the largest absolute extreme of all items of its quantity and unit (the quantity's
scale in the model): 1e-9 keeps six or more orders of magnitude between round-off (1e-11
lbf-in moments beside 1e5-1e6 lbf-in loads in the default liftoff campaign) and any load."""
DUPLICATE_RTOL = 1e-9
"""Two items of one quantity and unit are the same series when every per-case max and min
agrees to ``DUPLICATE_RTOL`` times the larger of the two items' scales (their largest absolute
extreme): round-off of two recovery rows that are algebraically equal, never a coincidence of
continuous data."""


@dataclass
class Folding:
    """Result of :func:`fold_items`.

    Attributes
    ----------
    zero : ndarray of bool, (n_items,)
        Numerically-zero items.
    duplicate_of : ndarray of int, (n_items,)
        Index of the item this one duplicates (the representative of its series: preferred
        items first, then item order), -1 for
        distinct items and for zero items.
    """

    zero: np.ndarray
    duplicate_of: np.ndarray

    @property
    def keep(self) -> np.ndarray:
        """Distinct, non-zero items (the ones that get fits and design bounds)."""
        return ~self.zero & (self.duplicate_of < 0)


def _text(values, n_items) -> list[str]:
    if values is None:
        return [""] * n_items
    return ["" if v is None or (isinstance(v, float) and np.isnan(v)) else str(v) for v in values]


def fold_items(x_max, x_min, quantity=None, unit=None, *, prefer=None,
               zero_rtol: float = ZERO_RTOL, duplicate_rtol: float = DUPLICATE_RTOL) -> Folding:
    """Numerically-zero and duplicate items from their per-case extrema.

    Parameters
    ----------
    x_max, x_min : ndarray, (n_cases, n_items)
        Per-case maxima and minima, case-id order, NaN = missing case.
    quantity, unit : sequence, optional
        Per item; items are compared only within one (quantity, unit) group, and the zero
        test is relative to that group's scale.
    prefer : array of bool, optional
        Items to keep as the representative of their series where they have a duplicate
        (e.g. the interface items, so the moment at Sta 412 is not folded into the moment at
        the same node from the element above); otherwise the first in item order.
    zero_rtol, duplicate_rtol : float
        See :data:`ZERO_RTOL`, :data:`DUPLICATE_RTOL`.

    Returns
    -------
    Folding
        An item with no finite extreme is neither zero nor a duplicate (its statistics say
        why). Duplicates must agree on which cases are missing.
    """
    x_max = np.asarray(x_max, dtype=float)
    x_min = np.asarray(x_min, dtype=float)
    n_items = x_max.shape[1] if x_max.ndim == 2 else 0
    zero = np.zeros(n_items, dtype=bool)
    dup = np.full(n_items, -1, dtype=np.int64)
    if n_items == 0 or x_max.shape[0] == 0:
        return Folding(zero, dup)
    both = np.vstack([x_max, x_min])                       # (2 n_cases, n_items)
    finite = np.isfinite(both)
    has = finite.any(axis=0)
    scale = np.zeros(n_items)
    scale[has] = np.max(np.where(finite[:, has], np.abs(both[:, has]), 0.0), axis=0)
    keys = [f"{a}\x00{b}" for a, b in zip(_text(quantity, n_items), _text(unit, n_items))]
    for key in dict.fromkeys(keys):
        cols = np.flatnonzero([k == key for k in keys])
        cols = cols[has[cols]]
        if prefer is not None:  # preferred items first, item order within each
            cols = cols[np.argsort(~np.asarray(prefer, dtype=bool)[cols], kind="stable")]
        if cols.size == 0:
            continue
        z = scale[cols] <= zero_rtol * float(np.max(scale[cols]))
        zero[cols[z]] = True
        reps: list[int] = []  # the first item of each distinct series, in item order
        for j in cols[~z]:
            if reps:
                r = np.asarray(reps)
                # the test on PROBE_ROWS rows first: a duplicate passes it (it is the same
                # test on fewer rows), so only its survivors need every row; the first
                # full hit in representative order is the one the whole test finds
                r = r[_same_series(both[:PROBE_ROWS], finite[:PROBE_ROWS], r, j, scale,
                                   duplicate_rtol)]
                if r.size:
                    r = r[_same_series(both, finite, r, j, scale, duplicate_rtol)]
                if r.size:
                    dup[j] = r[0]
                    continue
            reps.append(int(j))
    return Folding(zero, dup)


PROBE_ROWS = 16
"""Rows (per-case maxima, in case order) of the first, cheap duplicate test: distinct
series differ there already, so the test on every row runs on a few candidates only (2,000
cases x 1,502 items: 4.0-4.7 s -> 0.16-0.30 s; the same result, tested)."""


def _same_series(both, finite, r, j, scale, rtol) -> np.ndarray:
    """Which items ``r`` hold the same series as item ``j`` on the rows of ``both``: the
    same missing cases, and every finite value within ``rtol`` of the larger scale."""
    same_missing = np.all(finite[:, r] == finite[:, [j]], axis=0)
    tol = rtol * np.maximum(scale[r], scale[j])
    with np.errstate(invalid="ignore"):
        d = np.where(finite[:, [j]], np.abs(both[:, r] - both[:, [j]]), 0.0)
    return same_missing & np.all(d <= tol, axis=0)
