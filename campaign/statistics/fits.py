"""Distribution fits to per-case extremes, vectorised over load items.

Families (parameter names as stored in :attr:`FitResult.params`):

``normal``     mu, sigma                      closed form (sigma by ML, ddof=0)
``lognormal``  mu_log, sigma_log              2-parameter, NO location shift; x > 0 only
``gumbel``     loc, scale                     scipy ``gumbel_r``, ML
``gev``        loc, scale, xi                 ML; ``xi`` is the climate-literature shape
                                              (xi > 0 heavy tail); scipy ``genextreme``
                                              uses ``c = -xi``
``weibull``    c, loc, scale                  3-parameter scipy ``weibull_min``, ML, c >= 1

Fit maxima as they are and minima negated (:func:`fit_maxima_minima`). All maximum
likelihood fits run as one batched Newton iteration over every item at once, started from
L-moment / moment estimates, so 1,000 items cost about as much as a few scipy fits.

Goodness of fit: Anderson-Darling A^2 and the probability-plot correlation coefficient
(Filliben plotting positions). Parameters are estimated from the same data, so A^2 is
smaller than for a fully specified distribution and the standard (case 0) critical values
are optimistic; use A^2 to rank fits, not as a test.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import special, stats

from .extrema import as_2d, moments

P_DEFAULT = 0.99865
FAMILIES = ("normal", "lognormal", "gumbel", "gev", "weibull")
N_PARAMS = {"normal": 2, "lognormal": 2, "gumbel": 2, "gev": 3, "weibull": 3}
EULER = 0.5772156649015329


@dataclass
class FitResult:
    """One family fitted to every item; arrays of shape ``(n_items,)``.

    ``params`` maps parameter name to array; ``loglik`` is the maximised log-likelihood,
    ``aic = 2 k - 2 loglik``; ``ad`` the Anderson-Darling A^2 with estimated parameters
    (optimistic against standard critical values); ``ppcc`` the probability-plot
    correlation; ``quantile`` the fitted quantile at ``p`` [load unit]. Failed items are NaN
    with a message in ``warnings``.
    """

    family: str
    params: dict[str, np.ndarray]
    n: np.ndarray
    loglik: np.ndarray
    aic: np.ndarray
    ad: np.ndarray
    ppcc: np.ndarray
    quantile: np.ndarray
    p: float
    warnings: list[str] = field(default_factory=list)


# --- log-density, log-cdf, log-sf and quantile of each family ----------------------------
# x: (n_cases, n_items); parameters: (n_items,) arrays, broadcast along cases.

def _log1p_over(u):
    """log1p(u)/u, with its series near 0 (evaluated only where needed: this is the hot
    loop of the GEV fits)."""
    small = np.abs(u) < 1e-4
    us = np.where(small, 1.0, u)
    r = np.log1p(us)
    r /= us
    if small.any():
        s = u[small]
        r[small] = 1 - s / 2 + s * s / 3 - s * s * s / 4
    return r


def _gev_parts(x, loc, scale, xi):
    z = (x - loc) / scale
    u = xi * z
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        t = 1 + u
        ok = t > 0
        g = np.where(ok, z * _log1p_over(np.where(ok, u, 0.0)), np.inf)  # -ln w
        w = np.exp(-g)  # t^(-1/xi)
    return z, t, g, w, ok


def _logpdf(family, x, th):
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if family == "normal":
            mu, s = th
            return -0.5 * ((x - mu) / s) ** 2 - np.log(s) - 0.5 * math.log(2 * math.pi)
        if family == "lognormal":
            mu, s = th
            lx = np.log(np.where(x > 0, x, np.nan))
            return np.where(x > 0, -0.5 * ((lx - mu) / s) ** 2 - np.log(s) - lx - 0.5 * math.log(2 * math.pi), -np.inf)
        if family == "gumbel":
            loc, scale = th
            z = (x - loc) / scale
            return -np.log(scale) - z - np.exp(-z)
        if family == "gev":
            loc, scale, xi = th
            z, t, g, w, ok = _gev_parts(x, loc, scale, xi)
            return np.where(ok, -np.log(scale) - np.log(np.where(ok, t, 1.0)) - g - w, -np.inf)
        if family == "weibull":
            c, loc, scale = th
            z = (x - loc) / scale
            ok = z > 0
            zs = np.where(ok, z, 1.0)
            return np.where(ok, np.log(c) - np.log(scale) + (c - 1) * np.log(zs) - zs**c, -np.inf)
    raise KeyError(family)


def _logcdf_logsf(family, x, th):
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if family in ("normal", "lognormal"):
            mu, s = th
            v = x if family == "normal" else np.log(np.where(x > 0, x, np.nan))
            z = (v - mu) / s
            if family == "lognormal":
                z = np.where(x > 0, z, -np.inf)
            return special.log_ndtr(z), special.log_ndtr(-z)
        if family == "gumbel":
            loc, scale = th
            w = np.exp(-(x - loc) / scale)
        elif family == "gev":
            loc, scale, xi = th
            z, t, g, w, ok = _gev_parts(x, loc, scale, xi)
            w = np.where(ok, w, np.where((xi > 0), np.inf, 0.0))  # below / above the support
        elif family == "weibull":
            c, loc, scale = th
            z = np.maximum((x - loc) / scale, 0.0)
            h = z**c
            return np.log(-np.expm1(-h)), -h
        else:
            raise KeyError(family)
        return -w, np.log(-np.expm1(-w))


def _quantile(family, q, th):
    """Quantile at probability q (scalar or (n_q, 1) array) for parameters th."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if family == "normal":
            return th[0] + th[1] * special.ndtri(q)
        if family == "lognormal":
            return np.exp(th[0] + th[1] * special.ndtri(q))
        if family == "gumbel":
            return th[0] - th[1] * np.log(-np.log(q))
        if family == "gev":
            loc, scale, xi = th
            y = -np.log(-np.log(q))  # Gumbel reduced variate
            return loc + scale * y * _expm1_over(xi * y)
        if family == "weibull":
            c, loc, scale = th
            return loc + scale * (-np.log1p(-q)) ** (1 / c)
    raise KeyError(family)


def _expm1_over(u):
    """expm1(u)/u with its series near 0 (GEV quantile ((-ln q)^-xi - 1)/xi = y expm1(xi y)/(xi y))."""
    small = np.abs(u) < 1e-6
    us = np.where(small, 1.0, u)
    return np.where(small, 1 + u / 2 + u * u / 6, np.expm1(us) / us)


# --- score (gradient of the log-likelihood per observation) ------------------------------

def _score(family, x, th):
    """Per-observation gradient of the log-density, list of (n_cases, n_items) arrays."""
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        if family == "gumbel":
            loc, scale = th
            z = (x - loc) / scale
            e = np.exp(-z)
            return [(1 - e) / scale, (-1 + z - z * e) / scale]
        if family == "gev":
            loc, scale, xi = th
            z, t, g, w, ok = _gev_parts(x, loc, scale, xi)
            u = xi * z
            a = (1 + xi - w) / t
            big = np.abs(u) >= 1e-3
            ub = np.where(big, u, 1.0)
            q = np.log1p(np.where(big & ok, ub, 0.0))
            q -= ub / (1 + ub)
            q /= ub * ub
            small = ~big
            if small.any():
                s = u[small]
                q[small] = 0.5 - 2 * s / 3 + 0.75 * s * s - 0.8 * s * s * s
            return [a / scale, (-1 + a * z) / scale, (1 - w) * z * z * q - z / t]
        if family == "weibull":
            c, loc, scale = th
            z = (x - loc) / scale
            lz = np.log(z)
            zc = z**c
            return [1 / c + lz - zc * lz, (c * zc / z - (c - 1) / z) / scale, c * (zc - 1) / scale]
    raise KeyError(family)


_LOWER = {"gumbel": [-np.inf, 0.0], "gev": [-np.inf, 0.0, -1.0], "weibull": [1.0, -np.inf, 0.0]}
_UPPER = {"gumbel": [np.inf, np.inf], "gev": [np.inf, np.inf, 2.0], "weibull": [200.0, np.inf, np.inf]}
_SCALE_INDEX = {"gumbel": 1, "gev": 1, "weibull": 2}


def _sum_ll(family, x, ok, th):
    # A trial step far outside the data's support sums to -inf (an overflow in the
    # reduction); the Newton line search rejects such steps, so the warning is noise.
    with np.errstate(over="ignore", invalid="ignore"):
        return np.where(ok, _logpdf(family, x, th), 0.0).sum(axis=0)


def _sum_grad(family, x, ok, th):
    return np.stack([np.where(ok, g, 0.0).sum(axis=0) for g in _score(family, x, th)], axis=1)


def _project(family, th):
    lo, hi = np.array(_LOWER[family]), np.array(_UPPER[family])
    th = np.clip(th, lo, hi)
    si = _SCALE_INDEX[family]
    th[:, si] = np.maximum(th[:, si], 1e-300)
    return th


def _newton_step(family, x, ok, th, g):
    """Newton direction from a forward-difference Hessian of the analytic gradient."""
    n_items, n_par = th.shape
    h = np.empty_like(th)
    scale = th[:, _SCALE_INDEX[family]]
    for j in range(n_par):
        hj = 1e-6 * (scale if j != (0 if family == "weibull" else 2) else np.maximum(1.0, np.abs(th[:, j])))
        h[:, j] = hj
    hess = np.empty((n_items, n_par, n_par))
    for j in range(n_par):
        tj = th.copy()
        tj[:, j] += h[:, j]
        gj = _sum_grad(family, x, ok, tuple(tj.T))
        bad = ~np.all(np.isfinite(gj), axis=1)
        if bad.any():  # stepped out of the support: difference backwards
            tb = th[bad].copy()
            tb[:, j] -= h[bad, j]
            gj[bad] = 2 * g[bad] - _sum_grad(family, x[:, bad], ok[:, bad], tuple(tb.T))
        hess[:, :, j] = (gj - g) / h[:, [j]]
    hess = 0.5 * (hess + np.swapaxes(hess, 1, 2))
    neg = -hess
    good = np.all(np.isfinite(neg), axis=(1, 2))
    neg = np.where(good[:, None, None], neg, np.eye(n_par))
    pd = np.all(np.linalg.eigvalsh(neg) > 0, axis=1) & good
    d = np.empty_like(th)
    if pd.any():
        d[pd] = np.linalg.solve(neg[pd], g[pd][:, :, None])[:, :, 0]
    if (~pd).any():  # steepest ascent scaled by the curvature magnitude
        diag = np.abs(np.diagonal(neg[~pd], axis1=1, axis2=2))
        d[~pd] = g[~pd] / np.where(diag > 0, diag, 1.0) * 0.5
    return d


def _newton_ml(family, x, ok, th0, max_iter=60, tol=1e-9):
    """Batched damped Newton maximisation of the log-likelihood; returns (theta, ll, converged)."""
    th = _project(family, th0.copy())
    ll = _sum_ll(family, x, ok, tuple(th.T))
    done = ~np.isfinite(ll)
    conv = np.zeros(len(th), bool)
    for _ in range(max_iter):
        act = np.flatnonzero(~done)
        if act.size == 0:
            break
        xa, oka, ta, la = x[:, act], ok[:, act], th[act], ll[act]
        g = _sum_grad(family, xa, oka, tuple(ta.T))
        d = _newton_step(family, xa, oka, ta, g)
        alpha = np.ones(act.size)
        accepted = np.zeros(act.size, bool)
        t_new, l_new = ta.copy(), la.copy()
        for _ls in range(40):
            todo = np.flatnonzero(~accepted)
            if todo.size == 0:
                break
            cand = _project(family, ta[todo] + alpha[todo, None] * d[todo])
            lc = _sum_ll(family, xa[:, todo], oka[:, todo], tuple(cand.T))
            okc = np.isfinite(lc) & (lc >= la[todo] - 1e-12 * np.abs(la[todo]))
            t_new[todo[okc]], l_new[todo[okc]] = cand[okc], lc[okc]
            accepted[todo[okc]] = True
            alpha[todo[~okc]] *= 0.5
        ref = np.abs(ta) + np.abs(ta[:, [_SCALE_INDEX[family]]])
        small = np.all(np.abs(t_new - ta) <= tol * ref, axis=1) | (np.abs(l_new - la) < 1e-12 * np.abs(la))
        th[act], ll[act] = t_new, l_new
        conv[act] = small & accepted
        done[act] = small | ~accepted
    return th, ll, conv


# --- starting values ---------------------------------------------------------------------

def l_moments(xs: np.ndarray, n: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """First three sample L-moments from data sorted ascending along cases (NaN last).

    Unbiased probability-weighted moments b0, b1, b2 (Hosking 1990); returns l1, l2, t3.
    """
    j = np.arange(1, xs.shape[0] + 1)[:, None].astype(float)
    nn = n[None, :].astype(float)
    v = np.where(j <= nn, np.nan_to_num(xs), 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        b0 = _row_sums(v) / n
        b1 = _row_sums(v * (j - 1) / (nn - 1)) / n
        b2 = _row_sums(v * (j - 1) * (j - 2) / ((nn - 1) * (nn - 2))) / n
        l2 = 2 * b1 - b0
        t3 = (6 * b2 - 6 * b1 + b0) / l2
    return b0, l2, t3


def gev_lmoment_estimate(l1, l2, t3):
    """GEV (loc, scale, xi) from L-moments, Hosking, Wallis & Wood (1985) approximation.

    ``c = 2/(3 + t3) - ln 2/ln 3``, ``k = 7.8590 c + 2.9554 c^2`` (Hosking's k = -xi),
    ``scale = l2 k / ((1 - 2^-k) Gamma(1 + k))``, ``loc = l1 - scale (1 - Gamma(1 + k))/k``.
    """
    c = 2 / (3 + t3) - math.log(2) / math.log(3)
    k = np.clip(7.8590 * c + 2.9554 * c * c, -0.9, 0.95)
    k = np.where(np.abs(k) < 1e-6, 1e-6, k)
    gam = special.gamma(1 + k)
    scale = l2 * k / ((1 - 2.0**-k) * gam)
    loc = l1 - scale * (1 - gam) / k
    return loc, scale, -k


def gumbel_moment_estimate(mean, std):
    """Gumbel (loc, scale) by moments: scale = std sqrt(6)/pi, loc = mean - gamma_E scale."""
    scale = std * math.sqrt(6) / math.pi
    return mean - EULER * scale, scale


_C_GRID = np.geomspace(1.0, 200.0, 600)
_SKEW_GRID = np.array(stats.weibull_min.stats(_C_GRID, moments="s"), dtype=float)


def weibull_moment_estimate(mean, std, skew):
    """3-parameter Weibull (c, loc, scale) by moments; c from skewness (table inversion)."""
    c = np.interp(-np.nan_to_num(skew), -_SKEW_GRID, _C_GRID)  # skewness falls with c
    g1, g2 = special.gamma(1 + 1 / c), special.gamma(1 + 2 / c)
    scale = std / np.sqrt(g2 - g1 * g1)
    return c, mean - scale * g1, scale


def _start(family, xs, n, mean, std, skew, xmin):
    if family == "gumbel":
        return np.stack(gumbel_moment_estimate(mean, std), axis=1)
    if family == "gev":
        l1, l2, t3 = l_moments(xs, n)
        th = np.stack(gev_lmoment_estimate(l1, l2, t3), axis=1)
        ll = _sum_ll("gev", xs, np.isfinite(xs), tuple(th.T))
        loc, scale = gumbel_moment_estimate(mean, std)
        fall = ~np.isfinite(ll)
        th[fall] = np.stack([loc, scale, np.zeros_like(loc)], axis=1)[fall]
        return th
    if family == "weibull":
        c, loc, scale = weibull_moment_estimate(mean, std, skew)
        loc = np.minimum(loc, xmin - 0.05 * std)
        return np.stack([c, loc, scale], axis=1)
    raise KeyError(family)


# --- goodness of fit -----------------------------------------------------------------------

def anderson_darling(family, xs, n, th):
    """A^2 = -n - (1/n) sum_j [(2j-1) ln F(x_(j)) + (2n-2j+1) ln(1 - F(x_(j)))], per item.

    ``xs`` sorted ascending along cases with NaN last; ``n`` valid cases per item.

    The terms are summed by :func:`_row_sums`, so an item's value does not depend on how
    many items are computed beside it.
    """
    j = np.arange(1, xs.shape[0] + 1)[:, None].astype(float)
    lf, ls = _logcdf_logsf(family, xs, th)
    lf, ls = np.maximum(lf, -745.0), np.maximum(ls, -745.0)
    terms = np.where(j <= n, (2 * j - 1) * lf + (2 * n - 2 * j + 1) * ls, 0.0)
    return -n - _row_sums(terms) / n


def _row_sums(a: np.ndarray) -> np.ndarray:
    """``a.sum(axis=0)`` of a row-major ``(n_cases, n_items)`` array, one row added after
    another for every item: what numpy does for two items or more, and also for a lone
    item (which numpy would sum pairwise, changing its last bits: a chunk of the fits in
    which a family fits one item only, e.g. the lognormal beside items with values <= 0)."""
    a = np.ascontiguousarray(a)
    if a.ndim == 2 and a.shape[1] == 1:
        return np.ascontiguousarray(np.repeat(a, 2, axis=1)).sum(axis=0)[:1]
    return a.sum(axis=0)


def filliben_positions(n_rows: int, n: np.ndarray) -> np.ndarray:
    """Filliben (1975) median plotting positions, shape (n_rows, n_items); NaN beyond n."""
    j = np.arange(1, n_rows + 1)[:, None].astype(float)
    nn = n[None, :].astype(float)
    last = 0.5 ** (1 / nn)
    m = np.where(j == 1, 1 - last, np.where(j == nn, last, (j - 0.3175) / (nn + 0.365)))
    return np.where(j <= nn, m, np.nan)


def ppcc(family, xs, n, th):
    """Probability-plot correlation coefficient of sorted data against fitted quantiles.

    Every array is column-major, as ``xs`` is, so each item's sums run along its own column
    in one order whatever the other items (the positions' broadcast gave a row-major array,
    whose sums numpy ordered by the number of items: the last bits moved with it)."""
    q = _quantile(family, np.asfortranarray(filliben_positions(xs.shape[0], n)), th)
    ok = np.isfinite(xs) & np.isfinite(q)
    k = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        xm = np.where(ok, xs, 0).sum(axis=0) / k
        qm = np.where(ok, q, 0).sum(axis=0) / k
        dx, dq = np.where(ok, xs - xm, 0), np.where(ok, q - qm, 0)
        return (dx * dq).sum(axis=0) / np.sqrt((dx * dx).sum(axis=0) * (dq * dq).sum(axis=0))


# --- fitting -------------------------------------------------------------------------------

PARAM_NAMES = {"normal": ("mu", "sigma"), "lognormal": ("mu_log", "sigma_log"),
               "gumbel": ("loc", "scale"), "gev": ("loc", "scale", "xi"),
               "weibull": ("c", "loc", "scale")}


@dataclass
class _Prepared:
    xs: np.ndarray  # sorted ascending along cases, NaN last
    n: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    skew: np.ndarray
    fit_ok: np.ndarray
    warnings: list[str]


def prepare(x) -> _Prepared:
    """Sort, count and screen the data once for every family (N < 3, zero variance, NaN)."""
    a, _ = as_2d(x)
    a = np.where(np.isfinite(a), a, np.nan)
    xs = np.sort(a, axis=0)
    n, mean, std, skew = moments(xs)
    zero = (n >= 3) & ~(std > 1e-12 * np.maximum(np.abs(mean), 1e-300))
    fit_ok = (n >= 3) & ~zero
    warn = [f"item {j}: N={n[j]} < 3 valid cases; not fitted" for j in np.flatnonzero(n < 3)]
    warn += [f"item {j}: zero variance over {n[j]} cases; not fitted" for j in np.flatnonzero(zero)]
    n_nan = a.shape[0] - n
    warn += [f"item {j}: {n_nan[j]} missing (NaN) case(s) ignored" for j in np.flatnonzero((n_nan > 0) & (n > 0))]
    return _Prepared(xs, n, mean, std, skew, fit_ok, warn)


def _fit_params(family, pr: _Prepared, cols: np.ndarray):
    """Parameter array (len(cols), n_par) for the good columns, and per-item warnings."""
    xs, n = pr.xs[:, cols], pr.n[cols]
    ok = np.isfinite(xs)
    warn: list[str] = []
    if family in ("normal", "lognormal"):
        v = xs if family == "normal" else np.log(xs)
        mu = np.where(ok, v, 0).sum(axis=0) / n
        sd = np.sqrt(np.where(ok, (v - mu) ** 2, 0).sum(axis=0) / n)  # ML, ddof=0
        return np.stack([mu, sd], axis=1), warn
    th0 = _start(family, xs, n, pr.mean[cols], pr.std[cols], pr.skew[cols], xs[0])
    th, _, conv = _newton_ml(family, xs, ok, th0)
    warn += [f"item {cols[i]}: {family} ML did not converge" for i in np.flatnonzero(~conv)]
    if family == "weibull":
        warn += [f"item {cols[i]}: weibull shape at its bound c = 1 (the 3-parameter likelihood is "
                 "unbounded for c < 1)" for i in np.flatnonzero(th[:, 0] <= 1.0 + 1e-9)]
    if family == "gev":
        warn += [f"item {cols[i]}: gev shape at its bound xi = -1" for i in np.flatnonzero(th[:, 2] <= -1 + 1e-9)]
        hi = _UPPER["gev"][2]
        warn += [f"item {cols[i]}: gev shape at its bound xi = {hi:g} (the data ask for a heavier "
                 "tail than the fit allows, e.g. many cases at one extreme: a point mass)"
                 for i in np.flatnonzero(th[:, 2] >= hi - 1e-9)]
    return th, warn


def fit_family(family: str, x, p: float = P_DEFAULT, prepared: _Prepared | None = None) -> FitResult:
    """Fit one family to every item of ``x`` (shape (n_cases,) or (n_cases, n_items)).

    Returns a :class:`FitResult`; items that cannot be fitted are NaN with a warning.
    """
    if family not in PARAM_NAMES:
        raise ValueError(f"family = {family!r}: expected one of {list(PARAM_NAMES)}")
    pr = prepared if prepared is not None else prepare(x)
    n_items = pr.xs.shape[1]
    ok = pr.fit_ok.copy()
    warn = [] if prepared is not None else list(pr.warnings)
    if family == "lognormal":
        nonpos = ok & (pr.xs[0] <= 0)
        warn += [f"item {j}: values <= 0; lognormal (no location shift) not fitted" for j in np.flatnonzero(nonpos)]
        ok &= ~nonpos
    cols = np.flatnonzero(ok)
    th = np.full((n_items, N_PARAMS[family]), np.nan)
    if cols.size:
        th[cols], w = _fit_params(family, pr, cols)
        warn += w
    out = {k: np.full(n_items, np.nan) for k in ("loglik", "ad", "ppcc", "quantile")}
    if cols.size:
        xs, n, t = pr.xs[:, cols], pr.n[cols], tuple(th[cols].T)
        out["loglik"][cols] = _sum_ll(family, xs, np.isfinite(xs), t)
        out["ad"][cols] = anderson_darling(family, xs, n, t)
        out["ppcc"][cols] = ppcc(family, xs, n, t)
        out["quantile"][cols] = _quantile(family, p, t)
    aic = 2 * N_PARAMS[family] - 2 * out["loglik"]
    params = dict(zip(PARAM_NAMES[family], th.T))
    return FitResult(family, params, pr.n.copy(), out["loglik"], aic, out["ad"], out["ppcc"],
                     out["quantile"], p, warn)


FIT_CHUNK_VALUES = 320_000
"""Data values (cases x items) fitted per pass by :func:`fit_all`: its temporaries (sorted
data, masks, the scores and the Hessian's trial gradients, each ``(n_cases, items)``) are
those of one chunk that stays in cache, not of every item. 20,000 cases x 128 items: 9.35
s at once, 4.64 s in chunks of 16 (6.28 s at 32, 5.39 s at 8); 2,000 cases x 1,100 items:
10.1 s at once, 2.9-4.4 s in chunks of 80-160; a 20,000-case campaign of 1,100 distinct
items peaked at 7.5 GB fitted at once, 3 GB in chunks. Small campaigns fit at once (each
chunk costs its Python overhead: 16 cases x 1,100 items took 0.49 s at once, 5.8 s in
chunks of 16)."""
FIT_CHUNK = 16
"""The fewest items per chunk (:func:`fit_chunk`)."""


def fit_chunk(n_cases: int) -> int:
    """Items per pass of :func:`fit_all` for ``n_cases`` cases: :data:`FIT_CHUNK_VALUES`
    values, at least :data:`FIT_CHUNK` items."""
    return max(FIT_CHUNK, FIT_CHUNK_VALUES // max(int(n_cases), 1))


def fit_all(x, p: float = P_DEFAULT, families=FAMILIES,
            chunk: int | str | None = "auto") -> dict[str, FitResult]:
    """Fit every family in ``families`` to every item; returns ``{family: FitResult}``.

    Data-screening warnings (N < 3, zero variance, NaN) are attached once, to the first
    family's result. The items are fitted ``chunk`` at a time (``"auto"``:
    :func:`fit_chunk` of the number of cases; None: all at once); every operation is per
    item (reductions along cases, per-item Newton iterations and 3x3 solves), so the
    results are the same bits whatever the chunk.
    """
    a, _ = as_2d(x)
    chunk = fit_chunk(a.shape[0]) if chunk == "auto" else chunk
    if chunk is None or a.shape[1] <= chunk:
        return _fit_all(a, p, families)
    pieces = [(j, _fit_all(a[:, j:k], p, families)) for j, k in chunk_bounds(a.shape[1], chunk)]
    return _merge_chunks(pieces, families)


def chunk_bounds(n_items: int, chunk: int) -> list[tuple[int, int]]:
    """``[(start, stop), ...]`` of ``chunk`` items (the last may be shorter, one item
    included: its sums are those of a wider chunk, :func:`_row_sums`)."""
    return [(j, min(j + chunk, n_items)) for j in range(0, n_items, chunk)]


def _merge_chunks(pieces, families) -> dict[str, FitResult]:
    """One ``{family: FitResult}`` from ``[(first item, {family: FitResult}), ...]``."""
    if len(pieces) == 1 and pieces[0][0] == 0:
        return pieces[0][1]
    out = {}
    for fam in families:
        parts = [(j, fits[fam]) for j, fits in pieces]
        first = parts[0][1]
        cat = lambda name: np.concatenate([getattr(r, name) for _, r in parts])  # noqa: E731
        out[fam] = FitResult(
            fam, {k: np.concatenate([r.params[k] for _, r in parts]) for k in first.params},
            cat("n"), cat("loglik"), cat("aic"), cat("ad"), cat("ppcc"), cat("quantile"),
            first.p, [_shift_item(m, j) for j, r in parts for m in r.warnings])
    return out


def _shift_item(message: str, offset: int) -> str:
    """An ``"item j: ..."`` message of a chunk starting at ``offset``, renumbered."""
    if offset and message.startswith("item "):
        head, sep, rest = message[5:].partition(":")
        if sep and head.isdigit():
            return f"item {int(head) + offset}:{rest}"
    return message


def _fit_all(x, p, families) -> dict[str, FitResult]:
    pr = prepare(x)
    fits = {f: fit_family(f, x, p, prepared=pr) for f in families}
    first = next(iter(fits.values()))
    first.warnings[:0] = pr.warnings
    return fits


CHOICE_RULES = ("parsimony", "aic")
AIC_DELTA_DEFAULT = 2.0


def choose_fit(fits: dict[str, FitResult], rule: str = "parsimony",
               delta: float = AIC_DELTA_DEFAULT) -> tuple[np.ndarray, list[str]]:
    """Chosen family per item (``""`` where nothing could be fitted).

    Parameters
    ----------
    fits : dict
        ``{family: FitResult}`` from :func:`fit_all`.
    rule : {"parsimony", "aic"}
        ``"parsimony"`` (default): among the families whose AIC is within ``delta`` of the
        minimum ("substantial support", Burnham & Anderson 2002, Sec. 2.6), take the one
        with the fewest parameters; ties by lowest AIC. ``"aic"``: plain minimum AIC.
    delta : float
        AIC window of the parsimony rule [-] (2 = Burnham & Anderson's threshold; the same
        for every family).

    Notes
    -----
    Measured identification rates at n = 500 for both rules: ``docs/statistics.md``.
    """
    if rule not in CHOICE_RULES:
        raise ValueError(f"rule = {rule!r}: expected one of {list(CHOICE_RULES)}")
    if not delta >= 0:
        raise ValueError(f"delta = {delta!r}: expected a number >= 0")
    names = list(fits)
    aic = np.stack([np.where(np.isfinite(fits[f].aic), fits[f].aic, np.inf) for f in names])
    none = ~np.isfinite(aic.min(axis=0))
    if rule == "parsimony":
        k = np.array([N_PARAMS.get(f, len(fits[f].params)) for f in names])[:, None]
        with np.errstate(invalid="ignore"):
            supported = np.isfinite(aic) & (aic <= aic.min(axis=0) + delta)
        kk = np.where(supported, k, np.iinfo(np.int64).max)
        aic = np.where(supported & (kk == kk.min(axis=0)), aic, np.inf)
    best = np.argmin(aic, axis=0)
    chosen = np.where(none, "", np.array(names, dtype=object)[best])
    warn = [f"item {j}: no family could be fitted" for j in np.flatnonzero(none)]
    return chosen, warn


def chosen_quantile(fits: dict[str, FitResult], chosen: np.ndarray) -> np.ndarray:
    """The fitted quantile of the chosen family per item (NaN where none)."""
    q = np.full(chosen.shape, np.nan)
    for f, r in fits.items():
        sel = chosen == f
        q[sel] = r.quantile[sel]
    return q


def max_log_probability(fit: FitResult, x) -> np.ndarray:
    """``N ln F(x_(N))`` per item: the log-probability, under the fitted law, that all N
    valid cases lie at or below the observed maximum (the same data the fit was made to;
    for the minima of :func:`fit_maxima_minima` pass ``-x_min``).

    Under the true law ``F(X_(N))^N`` is uniform on (0, 1). A value below ``ln 0.01`` means
    the fit expects a clearly larger maximum than observed: its upper tail is too heavy for
    these data (typical of a 3-parameter or lognormal fit dragged by a cluster of tied or
    near-zero values). NaN where the family was not fitted.
    """
    a, _ = as_2d(x)
    n = np.sum(np.isfinite(a), axis=0)
    with np.errstate(invalid="ignore"):
        xmax = np.where(n > 0, np.nanmax(np.where(np.isfinite(a), a, -np.inf), axis=0), np.nan)
    th = tuple(fit.params[k] for k in PARAM_NAMES[fit.family])
    fitted = np.all(np.isfinite(np.stack(th)), axis=0) & (n > 0)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        lf, _ = _logcdf_logsf(fit.family, xmax[None, :], th)
        return np.where(fitted, n * lf[0], np.nan)


def fit_maxima_minima(x_max, x_min, p: float = P_DEFAULT, families=FAMILIES,
                      concurrent: bool = True) -> dict[str, dict[str, FitResult]]:
    """Fit maxima and negated minima separately: ``{"max": fits, "min": fits}``.

    In ``"min"`` every field refers to ``-x_min`` except ``quantile``, which is negated back:
    it is the lower quantile at probability ``1 - p`` of the minima [load unit].

    ``concurrent``: the min side is fitted in a second thread while this one fits the max
    side (numpy releases the GIL in its array loops; the Newton steps' Python and small
    arrays hold it: 1.16-1.29x on the default campaign's 2,000 x 1,500 panel, two cores,
    benchmarks/README.md). The two sides share no data and every operation is the serial
    one, so the bits are the same either way. (Two spawned processes fitting the chunks
    of both sides measured the same as the two threads on this 2-core machine, 38.5 s
    against 37.2 s for 20,000 cases x 384 items, so there are none.)
    """
    neg = -np.asarray(x_min, dtype=float)
    if concurrent:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(1, thread_name_prefix="mcloads-fits-min") as pool:
            lo_future = pool.submit(fit_all, neg, p, families)
            hi = fit_all(x_max, p, families)
            lo = lo_future.result()
    else:
        hi = fit_all(x_max, p, families)
        lo = fit_all(neg, p, families)
    for r in lo.values():
        r.quantile = -r.quantile
    return {"max": hi, "min": lo}


# --- 3-parameter (shifted) lognormal, for the point quantile of the design rule -------------
# Not one of FAMILIES (statistics.parquet columns): used by design.py's q estimator only.
# x = tau + exp(mu + s Z), Z standard normal: location-scale equivariant (a x + b has
# tau' = a tau + b, mu' = mu + ln a, s' = s), unlike the 2-parameter ``lognormal``.

LN3_U_GRID = np.arange(-12.0, 8.0 + 1e-9, 0.25)
"""Profile grid of u = ln((x_(1) - tau)/sd) (threshold tau below the smallest value). The
3-parameter lognormal likelihood is unbounded only as tau -> x_(1) within ~exp(-N) sd (a
single point's log-density), far below the grid; u = 8 (tau 3,000 sd below) is the normal
limit."""


def _ln3_profile(xs, ok, n, x1, sd, u):
    """Profile log-likelihood of the threshold tau = x1 - sd e^u: (ll, tau, mu, s) per item."""
    tau = x1 - sd * np.exp(u)
    with np.errstate(invalid="ignore", divide="ignore"):
        y = np.where(ok, np.log(np.where(ok, xs - tau, 1.0)), 0.0)
        mu = y.sum(axis=0) / n
        s = np.sqrt(np.where(ok, (y - mu) ** 2, 0.0).sum(axis=0) / n)
        ll = -y.sum(axis=0) - n * np.log(s) - 0.5 * n * (math.log(2 * math.pi) + 1)
    return ll, tau, mu, s


def _ln3_slope(xs, ok, n, x1, sd, u):
    """d ll / d tau of the profile log-likelihood: sum r_i (1 + (y_i - mu)/s^2), r_i =
    1/(x_i - tau), y_i = ln(x_i - tau)."""
    tau = x1 - sd * np.exp(u)
    with np.errstate(invalid="ignore", divide="ignore"):
        d = np.where(ok, xs - tau, 1.0)
        y = np.where(ok, np.log(d), 0.0)
        mu = y.sum(axis=0) / n
        s2 = np.where(ok, (y - mu) ** 2, 0.0).sum(axis=0) / n
        return np.where(ok, (1 + (y - mu) / s2) / d, 0.0).sum(axis=0)


def fit_lognormal3(pr: _Prepared, cols: np.ndarray):
    """ML fit of the 3-parameter lognormal (tau, mu, s) to the columns ``cols`` of prepared
    data: profile likelihood in the threshold (closed-form mu, s given tau), grid search
    over :data:`LN3_U_GRID` and bisection on the profile's slope, batched over items.

    Returns (theta of shape (len(cols), 3), loglik, at_bound) where ``at_bound`` marks a
    maximum at the grid's upper end (the normal limit, tau -> -inf).
    """
    xs, n = pr.xs[:, cols], pr.n[cols].astype(float)
    ok = np.isfinite(xs)
    x1, sd = xs[0], pr.std[cols]
    m = len(cols)
    lls = np.stack([_ln3_profile(xs, ok, n, x1, sd, np.full(m, u))[0] for u in LN3_U_GRID])
    lls = np.where(np.isfinite(lls), lls, -np.inf)
    k = np.argmax(lls, axis=0)
    a = LN3_U_GRID[np.maximum(k - 1, 0)]
    b = LN3_U_GRID[np.minimum(k + 1, len(LN3_U_GRID) - 1)]
    for _ in range(52):  # bisection on the sign of d ll / d tau: bracket 0.5 -> 1e-16
        mid = 0.5 * (a + b)
        up = _ln3_slope(xs, ok, n, x1, sd, mid) > 0  # ll rises with tau, i.e. as u falls
        b, a = np.where(up, mid, b), np.where(up, a, mid)
    u = 0.5 * (a + b)
    ll, tau, mu, s = _ln3_profile(xs, ok, n, x1, sd, u)
    at_bound = k == len(LN3_U_GRID) - 1
    return np.stack([tau, mu, s], axis=1), ll, at_bound


def lognormal3_quantile(q, th):
    """Quantile of the 3-parameter lognormal at probability q; th = (tau, mu, s)."""
    tau, mu, s = th
    with np.errstate(over="ignore"):
        return tau + np.exp(mu + s * special.ndtri(q))


def lognormal3_logcdf(x, th):
    """ln F(x) of the 3-parameter lognormal (-inf at or below tau)."""
    tau, mu, s = th
    with np.errstate(invalid="ignore", divide="ignore"):
        d = x - tau
        return np.where(d > 0, special.log_ndtr((np.log(np.where(d > 0, d, 1.0)) - mu) / s), -np.inf)
