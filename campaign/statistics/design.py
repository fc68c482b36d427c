"""The design rule: one P/C design value per item and side, with its basis and flags.

``design_values(x, side, p, confidence)`` is the single rule behind ``design_{side}`` of
``statistics.parquet`` (``[statistics] design = "auto"``). Per item:

1. N >= :func:`tolerance.min_cases_for_max` (1,705 at P99.865/90): the distribution-free
   order-statistic bound (basis ``"order-statistic"``).
2. :data:`N_FIT_MIN` <= N < 1,705: the larger of the GEV pivot bound at the fitted shape
   (``gev-pivot``) and the normal tolerance bound (``normal``), basis ``"fitted"``, family
   the one that gave it. The GEV is fitted to the standardised item ``z = (x - mean)/sd``
   and mapped back, so ``design(a x + b) = a design(x) + b`` for a > 0. No data-driven
   family choice: the normal bound only guards the light-tailed populations the GEV fit
   under-covers (normal: 72-76 % alone). Coverage measured in ``docs/statistics.md``
   (*Design bound*, ``benchmarks/bench_coverage.py``).
3. 3 <= N < :data:`N_FIT_MIN`: the one-sided normal tolerance bound mean + k s (Owen 1963;
   T96 App. A), basis ``"small-n"``.
4. Never less extreme than the observed extreme: otherwise the observed extreme, basis
   ``"observed-extreme"``. N < 3: the observed extreme (N >= 1) or NaN (basis ``"none"``).
5. ``|design - mean| > 10 |extreme - mean|`` (mean of that side's per-case extrema):
   flag ``"beyond-10x"`` and an item warning with the ratio and the reason.

The min side is the law of the negated minima: ``design_min(x) = -design_max(-x)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.special import log_ndtr as special_log_ndtr
from scipy.special import ndtri

from . import fits
from .extrema import as_2d
from .tolerance import (CONFIDENCE_DEFAULT, P_DEFAULT, _factors_for, min_cases_for_max, order_statistic_rank,
                        pivot_factor, pivot_reference_probability)

N_FIT_MIN = 100
"""Smallest N at which the fitted (GEV pivot) rule is used; below it the small-n normal
tolerance bound (coverage and cost of both measured in ``docs/statistics.md``). 100, not 50:
at n = 50 the fitted rule covers every population of the panel but costs 4-9 population sd
on the skewed ones (median (bound - true quantile)/sd: Gumbel 4.0, GEV xi = +0.1 5.8,
+0.2 9.3, lognormal sigma = 0.5 7.7), and on the default liftoff campaign at 64 cases it put
tension design loads of 3,000-12,000 lbf on members that are in compression in every case;
from n = 100 the cost is <= 2.5 sd on six of the nine populations."""
BEYOND_RATIO = 10.0
"""Flag ``beyond-10x`` where ``|design - mean| > BEYOND_RATIO |observed extreme - mean|``."""
DESIGN_RULES = ("gev-normal", "gev", "gev-weibull")
"""Fitted rules measured by ``benchmarks/bench_coverage.py``: ``gev-normal`` (the product
rule: the larger of the GEV pivot and the normal tolerance bound), ``gev`` (GEV pivot
alone), ``gev-weibull`` (the larger of the GEV and the 3-parameter Weibull pivot)."""
TAIL_SCREEN_LEVEL = 0.01
"""The GEV fit gives the fitted bound only if ``F(x_(N))^N >= 0.01`` under it (the
observed maximum is a plausible maximum of N cases; rejects <= 0.3 % of samples of a
correctly specified fit, docs/statistics.md); otherwise the normal tolerance bound."""
BASES = ("order-statistic", "fitted", "small-n", "observed-extreme", "component", "none")
Q_ESTIMATORS = ("aic-average", "rule")
"""Point estimate ``q_*`` (``DesignResult.quantile``) of a ``fitted`` item: ``aic-average``
(default): the Akaike-weighted average of the P-quantiles of :data:`Q_FAMILIES`, each fitted
to the standardised item; ``rule``: the quantile of the design value's family (GEV or
normal). Measured rms at n = 200 and 500: docs/statistics.md (*Fit quality*)."""
Q_FAMILIES = ("normal", "gumbel", "gev", "weibull", "lognormal3")
"""Location-scale equivariant families averaged by ``aic-average`` (``lognormal3``: the
3-parameter lognormal, :func:`fits.fit_lognormal3`; 3-parameter Weibull)."""
Q_N_PARAMS = {"normal": 2, "gumbel": 2, "gev": 3, "weibull": 3, "lognormal3": 3}


@dataclass
class DesignResult:
    """Per-item design values of one side, arrays of length n_items.

    ``value``: design value [load unit, load sign]; ``method``: the bound that gave it
    (``order-statistic``, ``gev-pivot``, ``weibull-pivot``, ``normal``,
    ``observed-extreme``, ``""``); ``basis``: one of :data:`BASES`; ``flag``: ``""`` or
    ``;``-joined flags; ``family``: the fitted family behind a ``fitted`` value (else
    ``"normal"`` for small-n, ``""``); ``quantile``: the fitted P-quantile, the point
    estimate reported as ``q_{side}`` (``fitted`` items: the Akaike-weighted average over
    :data:`Q_FAMILIES`, or ``family``'s with ``q_estimator="rule"``; NaN where it would be
    beyond 10x, with a warning); ``q_family``: the family behind ``quantile`` (largest
    Akaike weight; ``family`` with ``q_estimator="rule"``, small-n and fallback items);
    ``shape``: fitted GEV xi (NaN where not fitted); ``n``: valid cases;
    ``bound``, ``bound_method``: the rule's bound before the observed-extreme floor [load
    sign] and its name (for the tail warning); ``warnings``: ``"item j: ..."``.
    """

    value: np.ndarray
    method: np.ndarray
    basis: np.ndarray
    flag: np.ndarray
    family: np.ndarray
    quantile: np.ndarray
    shape: np.ndarray
    n: np.ndarray
    bound: np.ndarray
    bound_method: np.ndarray
    warnings: list[str] = field(default_factory=list)
    q_family: np.ndarray | None = None


def _standardise(a: np.ndarray):
    """Per-item count, mean, sd (ddof = 1) and z = (x - mean)/sd (NaN kept)."""
    ok = np.isfinite(a)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.where(ok, a, 0.0).sum(axis=0) / np.maximum(n, 1), np.nan)
        var = np.where(ok, (a - mean) ** 2, 0.0).sum(axis=0) / np.maximum(n - 1, 1)
        sd = np.where(n >= 2, np.sqrt(var), np.nan)
        z = np.where(ok, (a - mean) / sd, np.nan)
    return n, mean, sd, z


def _pivot_bound_z(family: str, z: np.ndarray, cols: np.ndarray, p: float, c: float):
    """P/C pivot bound, fitted quantile, shape and convergence of ``family`` on the
    standardised columns ``cols`` of z (the pivot: docs/statistics.md)."""
    pr = fits.prepare(z[:, cols])
    m = len(cols)
    value, q, shape = np.full(m, np.nan), np.full(m, np.nan), np.full(m, np.nan)
    conv = np.zeros(m, dtype=bool)
    good = np.flatnonzero(pr.fit_ok)
    if good.size == 0:
        return value, q, shape, conv, np.full(m, np.nan)
    th, w = fits._fit_params(family, pr, good)
    bad = {int(s.split(":")[0].split()[1]) for s in w if "did not converge" in s}
    conv[good] = [i not in bad for i in good]
    t = tuple(th.T)
    q[good] = fits._quantile(family, p, t)
    q_ref = fits._quantile(family, pivot_reference_probability(p), t)
    s = th[:, 2] if family == "gev" else th[:, 0]
    shape[good] = s
    k = pivot_factor(family, pr.n[good], s, p, c)
    value[good] = q[good] + k * (q[good] - q_ref)
    # tail screen: N ln F(z_(N)) under the fit (fits.max_log_probability)
    zmax = np.nanmax(pr.xs[:, good], axis=0)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        lf, _ = fits._logcdf_logsf(family, zmax[None, :], t)
    logp = np.full(m, np.nan)
    logp[good] = pr.n[good] * lf[0]
    return value, q, shape, conv, logp


def _fitted(z, cols, rule, p, c, warn, idx):
    """Fitted-rule bound on standardised data: (value, method, family, quantile, shape)."""
    v, q, xi, conv, logp = _pivot_bound_z("gev", z, cols, p, c)
    method = np.full(len(cols), "gev-pivot", dtype=object)
    family = np.full(len(cols), "gev", dtype=object)
    # GEV tail too heavy for the data: the observed maximum is implausibly small under the fit
    # AND the bound lies beyond 10x the observed excursion from the mean (z has mean 0); a
    # heavy but plausible GEV bound is kept (conservative)
    with np.errstate(invalid="ignore"):
        zmax = np.nanmax(np.where(np.isfinite(z[:, cols]), z[:, cols], -np.inf), axis=0)
        absurd = np.abs(v) > BEYOND_RATIO * np.abs(zmax)
    heavy = conv & (logp < np.log(TAIL_SCREEN_LEVEL)) & absurd
    for i in np.flatnonzero(heavy):
        warn.append(f"item {idx[cols[i]]}: the GEV fit (xi = {xi[i]:.2f}) is too heavy-tailed for the "
                    f"observed extreme (P(all cases below it) = {np.exp(logp[i]):.2g} < {TAIL_SCREEN_LEVEL} "
                    f"under the fit, and its bound lies beyond {BEYOND_RATIO:g}x the observed excursion: "
                    "e.g. a point mass or a cluster of values); normal tolerance bound used")
    conv = conv & ~heavy
    if rule == "gev-normal":  # standardised data: the normal bound mean + k s is k
        from .tolerance import _factors_for as _k
        kn = _k(np.sum(np.isfinite(z[:, cols]), axis=0), p, c, False)
        use_n = conv & (kn > v)
        v = np.where(use_n, kn, v)
        nn = np.maximum(np.sum(np.isfinite(z[:, cols]), axis=0), 1)
        q = np.where(use_n, ndtri(p) * np.sqrt((nn - 1) / nn), q)  # normal ML quantile
        method[use_n], family[use_n] = "normal", "normal"
    if rule == "gev-weibull":
        vw, qw, _, convw, _ = _pivot_bound_z("weibull", z, cols, p, c)
        use_w = convw & (np.isnan(v) | (vw > v))
        v, q = np.where(use_w, vw, v), np.where(use_w, qw, q)
        method[use_w], family[use_w] = "weibull-pivot", "weibull"
        conv = conv | convw
    bad = ~conv | ~np.isfinite(v)
    for i in np.flatnonzero(bad & ~heavy):
        warn.append(f"item {idx[cols[i]]}: GEV ML fit did not converge; normal tolerance bound used "
                    "(basis fitted, method normal)")
    return v, method, family, q, xi, bad


def _aic_average_quantile(z, cols, p):
    """Akaike-weighted P-quantile over :data:`Q_FAMILIES` on the standardised columns
    ``cols`` of z: (q, family of largest weight), NaN / ``""`` where no family qualifies.

    A family takes part where its fit converged, its quantile is finite and it passes the
    tail screen (``N ln F(z_(N)) >= ln TAIL_SCREEN_LEVEL``); weights exp(-(AIC -
    AIC_min)/2), AIC = 2 k - 2 ln L (Burnham & Anderson 2002, Sec. 4.2). Every fit is made
    to z, so q(a x + b) = a q(x) + b (a > 0)."""
    pr = fits.prepare(z[:, cols])
    m = len(cols)
    good = np.flatnonzero(pr.fit_ok)
    nn = pr.n[good].astype(float)
    zmax = np.nanmax(pr.xs[:, good], axis=0) if good.size else np.zeros(0)
    aic = np.full((len(Q_FAMILIES), good.size), np.inf)
    qq = np.full((len(Q_FAMILIES), good.size), np.nan)
    lscreen = np.log(TAIL_SCREEN_LEVEL)
    for i, fam in enumerate(Q_FAMILIES):
        if good.size == 0:
            break
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            if fam == "normal":  # ML: mean, sd sqrt((n-1)/n) of z (mean 0, sd 1)
                s2 = (nn - 1) / nn
                q = ndtri(p) * np.sqrt(s2)
                ll = -0.5 * nn * (np.log(2 * np.pi * s2) + 1)
                lf = special_log_ndtr(zmax / np.sqrt(s2))
                conv = np.ones(good.size, bool)
            elif fam == "lognormal3":
                th, ll, _ = fits.fit_lognormal3(pr, good)
                t = tuple(th.T)
                q = fits.lognormal3_quantile(p, t)
                lf = fits.lognormal3_logcdf(zmax, t)
                conv = np.all(np.isfinite(th), axis=1)
            else:
                th, w = fits._fit_params(fam, pr, good)
                bad = {int(x.split(":")[0].split()[1]) for x in w if "did not converge" in x}
                conv = np.array([g not in bad for g in good], dtype=bool)
                t = tuple(th.T)
                q = fits._quantile(fam, p, t)
                ll = fits._sum_ll(fam, pr.xs[:, good], np.isfinite(pr.xs[:, good]), t)
                lf = fits._logcdf_logsf(fam, zmax[None, :], t)[0][0]
            use = conv & np.isfinite(q) & np.isfinite(ll) & (nn * lf >= lscreen)
        aic[i] = np.where(use, 2 * Q_N_PARAMS[fam] - 2 * ll, np.inf)
        qq[i] = q
    out_q, out_f = np.full(m, np.nan), np.full(m, "", dtype=object)
    if good.size:
        amin = aic.min(axis=0)
        some = np.isfinite(amin)
        with np.errstate(invalid="ignore"):
            w = np.where(np.isfinite(aic), np.exp(-0.5 * (aic - np.where(some, amin, 0.0))), 0.0)
            w /= np.where(some, w.sum(axis=0), 1.0)
        qa = np.where(w > 0, w * np.nan_to_num(qq), 0.0).sum(axis=0)
        out_q[good[some]] = qa[some]
        out_f[good[some]] = np.array(Q_FAMILIES, dtype=object)[np.argmax(w, axis=0)][some]
    return out_q, out_f


def design_values(x, side: str = "max", p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT,
                  *, rule: str = "gev-normal", n_fit_min: int = N_FIT_MIN,
                  q_estimator: str = "aic-average") -> DesignResult:
    """Design value per item for one side (module docstring; docs/statistics.md).

    Parameters
    ----------
    x : ndarray, shape (n_cases,) or (n_cases, n_items)
        Per-case extrema of that side in load sign (maxima for ``"max"``, minima for
        ``"min"``) [load unit]; NaN = missing case.
    side : {"max", "min"}
    p, confidence : float
        Content and confidence of the bound (defaults 0.99865 / 0.90).
    rule : str
        Fitted rule (:data:`DESIGN_RULES`); ``"gev-normal"`` is the product rule.
    n_fit_min : int
        N from which the fitted rule replaces the small-n normal bound.
    q_estimator : str
        Point quantile ``quantile`` of ``fitted`` items (:data:`Q_ESTIMATORS`); the design
        value does not depend on it.
    """
    if side not in ("max", "min"):
        raise ValueError(f"side = {side!r}: expected 'max' or 'min'")
    if rule not in DESIGN_RULES:
        raise ValueError(f"rule = {rule!r}: expected one of {list(DESIGN_RULES)}")
    if q_estimator not in Q_ESTIMATORS:
        raise ValueError(f"q_estimator = {q_estimator!r}: expected one of {list(Q_ESTIMATORS)}")
    for name, v in (("p", p), ("confidence", confidence)):
        if not 0.0 < v < 1.0:
            raise ValueError(f"{name} = {v!r}: expected a probability strictly between 0 and 1")
    a, _ = as_2d(x)
    a = np.where(np.isfinite(a), a, np.nan)
    sign = 1.0 if side == "max" else -1.0
    u = sign * a  # upper-tail variable
    n_items = u.shape[1]
    n, mean, sd, z = _standardise(u)
    value = np.full(n_items, np.nan)
    qz = np.full(n_items, np.nan)
    shape = np.full(n_items, np.nan)
    method = np.full(n_items, "", dtype=object)
    basis = np.full(n_items, "none", dtype=object)
    family = np.full(n_items, "", dtype=object)
    q_family = np.full(n_items, "", dtype=object)
    warn: list[str] = []
    idx = np.arange(n_items)
    for j in np.flatnonzero(n == 0):
        warn.append(f"item {j}: no valid case; no design value")
    tiny = ~(sd > 1e-12 * np.maximum(np.abs(mean), 1e-300))
    few = (n > 0) & (n < 3)
    const = (n >= 3) & tiny
    for j in np.flatnonzero(few):
        warn.append(f"item {j}: N={n[j]} < 3 valid cases; no bound, the observed extreme is reported")
    for j in np.flatnonzero(const):
        warn.append(f"item {j}: zero variance over {n[j]} cases (constant item); the observed value is reported")
    live = (n >= 3) & ~tiny
    need = min_cases_for_max(p, confidence)
    # 1. order statistic (distribution free)
    os_sel = live & (n >= need)
    if os_sel.any():
        us = np.sort(u, axis=0)  # NaN last
        for j in np.flatnonzero(os_sel):
            m = order_statistic_rank(int(n[j]), p, confidence)
            value[j] = us[m - 1, j]
        method[os_sel], basis[os_sel] = "order-statistic", "order-statistic"
    # 2. fitted rule (standardised, mapped back)
    fit_sel = live & (n >= n_fit_min) & (n < need)
    fallback = live & (n < n_fit_min)
    if fit_sel.any():
        cols = np.flatnonzero(fit_sel)
        v, meth, fam, q, xi, bad = _fitted(z, cols, rule, p, confidence, warn, idx)
        ok = ~bad
        value[cols[ok]] = mean[cols[ok]] + sd[cols[ok]] * v[ok]
        qz[cols[ok]] = mean[cols[ok]] + sd[cols[ok]] * q[ok]
        shape[cols] = xi
        method[cols[ok]], family[cols[ok]], basis[cols[ok]] = meth[ok], fam[ok], "fitted"
        fallback[cols[bad]] = True
        q_family[cols[ok]] = fam[ok]
        if q_estimator == "aic-average":
            qa, fa = _aic_average_quantile(z, cols, p)
            got = ok & np.isfinite(qa)
            qz[cols[got]] = mean[cols[got]] + sd[cols[got]] * qa[got]
            q_family[cols[got]] = fa[got]
    # 3. small n (and non-converged fits): one-sided normal tolerance bound (Owen 1963)
    if fallback.any():
        k = _factors_for(n, p, confidence, False)
        value[fallback] = mean[fallback] + k[fallback] * sd[fallback]
        qz[fallback] = mean[fallback] + ndtri(p) * sd[fallback] * np.sqrt((n[fallback] - 1) / n[fallback])
        method[fallback], family[fallback], q_family[fallback] = "normal", "normal", "normal"
        basis[fallback & (n < n_fit_min)] = "small-n"
        basis[fallback & (n >= n_fit_min)] = "fitted"
        for j in np.flatnonzero(fallback & (n < n_fit_min)):
            warn.append(f"item {j}: N={n[j]} < {n_fit_min}; small-n rule: normal tolerance bound "
                        f"mean + {k[j]:.3f} s")
    bound, bound_method = sign * value, method.copy()
    value, method, basis, flag, w = screen_design(sign * value, sign * u, side, method, basis, family, shape)
    warn += w
    qz = sign * qz
    qfar = _beyond(qz, sign * u, side)
    for j in np.flatnonzero(qfar):
        warn.append(f"item {j}: the {q_family[j]} P{p} quantile lies > {BEYOND_RATIO:g}x the observed "
                    "excursion from the mean; q not reported (NaN)")
    qz[qfar] = np.nan
    return DesignResult(value, method, basis, flag, family, qz, shape, n, bound, bound_method, warn, q_family)


def _side_stats(x, side):
    """(n, mean, observed extreme) per item of per-case extrema ``x`` in load sign."""
    a, _ = as_2d(x)
    ok = np.isfinite(a)
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.where(ok, a, 0.0).sum(axis=0) / np.maximum(n, 1), np.nan)
        fill = -np.inf if side == "max" else np.inf
        red = np.max if side == "max" else np.min
        ext = np.where(n > 0, red(np.where(ok, a, fill), axis=0), np.nan)
    return n, mean, ext


def _beyond(value, x, side):
    """``|value - mean| > BEYOND_RATIO |extreme - mean|`` per item (False where NaN)."""
    n, mean, ext = _side_stats(x, side)
    with np.errstate(invalid="ignore"):
        return (n >= 3) & (np.abs(value - mean) > BEYOND_RATIO * np.abs(ext - mean))


def screen_design(value, x, side, method, basis, family=None, shape=None):
    """Floor a design value at the observed extreme and flag it beyond 10x.

    ``value`` [load sign] per item, ``x`` the per-case extrema of that side (load sign).
    Less extreme than the observed extreme (or NaN with N >= 1 case): the observed extreme,
    method and basis ``"observed-extreme"``. ``|value - mean| > 10 |extreme - mean|``:
    flag ``"beyond-10x"`` and an item warning. Returns (value, method, basis, flag, warnings).
    """
    value = np.array(value, dtype=float)
    method, basis = np.array(method, dtype=object), np.array(basis, dtype=object)
    n, mean, ext = _side_stats(x, side)
    sign = 1.0 if side == "max" else -1.0
    warn: list[str] = []
    floor = (n > 0) & ~(sign * value >= sign * ext)
    for j in np.flatnonzero(floor & np.isfinite(value)):
        warn.append(f"item {j}: the {method[j]} bound {value[j]:.4g} is less extreme than the "
                    f"observed extreme {ext[j]:.4g}; the observed extreme is reported")
    value[floor] = ext[floor]
    method[floor], basis[floor] = "observed-extreme", "observed-extreme"
    far = _beyond(value, x, side)
    flag = np.where(far, "beyond-10x", "").astype(object)
    for j in np.flatnonzero(far):
        ratio = abs(value[j] - mean[j]) / max(abs(ext[j] - mean[j]), 1e-300)
        why = (f"fitted GEV shape xi = {shape[j]:.2f} (heavy tail)"
               if family is not None and family[j] == "gev" and shape is not None
               else f"{method[j]} bound with N = {n[j]}")
        warn.append(f"item {j}: design value {value[j]:.4g} lies {ratio:.3g} x the observed "
                    f"excursion from the mean (> {BEYOND_RATIO:g}x, flag beyond-10x): {why}; the per-case "
                    "extremes are far from the fitted law (e.g. a point mass or a few outliers)")
    return value, method, basis, flag, warn
