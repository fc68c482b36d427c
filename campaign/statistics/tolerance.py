"""Statistical tolerance bounds: normal, lognormal, distribution-free (order statistic), and
the bounds that follow a fitted Gumbel (exact pivot), GEV or Weibull (pivot at the fitted
shape) family.

A P/C bound is a value that, with confidence C over repeated campaigns, is not exceeded by
a fraction P of the population (defaults P = 0.99865, the one-sided "3-sigma" point, and
C = 0.90). See ``docs/statistics.md`` for the formulas and the approximations compared.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
from scipy import optimize, special, stats

from .extrema import as_2d, moments, squeeze

P_DEFAULT = 0.99865
CONFIDENCE_DEFAULT = 0.90

_GH_NODES, _GH_WEIGHTS = np.polynomial.hermite_e.hermegauss(96)  # weight exp(-x^2/2)
_GH_WEIGHTS = _GH_WEIGHTS / math.sqrt(2 * math.pi)


def _check_prob(name: str, value: float) -> None:
    if not 0.0 < value < 1.0:
        raise ValueError(f"{name} = {value!r}: expected a probability strictly between 0 and 1")


def _content_radius(xbar: np.ndarray, p: float) -> np.ndarray:
    """r with Phi(xbar + r) - Phi(xbar - r) = p (vectorised Newton, monotone in r)."""
    r = special.ndtri((1 + p) / 2) + np.abs(xbar)
    for _ in range(60):
        f = special.ndtr(xbar + r) - special.ndtr(xbar - r) - p
        fp = np.exp(-0.5 * (xbar + r) ** 2) + np.exp(-0.5 * (xbar - r) ** 2)
        step = f / (fp / math.sqrt(2 * math.pi))
        r = np.maximum(r - step, 0.5 * r)
        if np.max(np.abs(step)) < 1e-13:
            break
    return r


def two_sided_confidence(k: float, p: float, n: int) -> float:
    """Confidence of the two-sided interval mean +/- k std for content p, sample size n.

    Odeh (1978) / Howe (1969) formulation, exact for a normal population:
    ``C(k) = E_xbar[ P(chi2_{n-1} > (n-1) r(xbar)^2 / k^2) ]`` with ``xbar ~ N(0, 1/n)``
    and ``Phi(xbar + r) - Phi(xbar - r) = p``; the expectation is a 96-point Gauss-Hermite
    quadrature.
    """
    xbar = _GH_NODES / math.sqrt(n)
    r = _content_radius(xbar, p)
    return float(np.sum(_GH_WEIGHTS * stats.chi2.sf((n - 1) * r**2 / k**2, n - 1)))


@lru_cache(maxsize=4096)
def _factor_exact(p: float, confidence: float, n: int, two_sided: bool) -> float:
    if not two_sided:
        return float(stats.nct.ppf(confidence, n - 1, special.ndtri(p) * math.sqrt(n)) / math.sqrt(n))
    k0 = _factor_howe(p, confidence, n)
    lo, hi = 0.5 * k0, 2.0 * k0
    return float(optimize.brentq(lambda k: two_sided_confidence(k, p, n) - confidence, lo, hi, xtol=1e-12))


def _factor_howe(p: float, confidence: float, n: int) -> float:
    """Howe (1969): k = z_{(1+p)/2} sqrt((n-1)(1+1/n) / chi2_{1-C, n-1})."""
    chi = stats.chi2.ppf(1 - confidence, n - 1)
    return float(special.ndtri((1 + p) / 2) * math.sqrt((n - 1) * (1 + 1 / n) / chi))


def _factor_guenther(p: float, confidence: float, n: int) -> float:
    """Guenther (1977): Howe's k times sqrt(w), w = 1 + (n - 3 - chi2)/(2 (n+1)^2)."""
    chi = stats.chi2.ppf(1 - confidence, n - 1)
    w = 1 + (n - 3 - chi) / (2 * (n + 1) ** 2)
    return _factor_howe(p, confidence, n) * math.sqrt(w)


def _factor_wald_wolfowitz(p: float, confidence: float, n: int) -> float:
    """Wald & Wolfowitz (1946): k = r(1/sqrt(n), p) sqrt((n-1)/chi2_{1-C, n-1})."""
    chi = stats.chi2.ppf(1 - confidence, n - 1)
    r = float(_content_radius(np.array(1 / math.sqrt(n)), p))
    return r * math.sqrt((n - 1) / chi)


TWO_SIDED_METHODS = {
    "exact": lambda p, c, n: _factor_exact(p, c, n, True),
    "howe": _factor_howe,
    "guenther": _factor_guenther,
    "wald-wolfowitz": _factor_wald_wolfowitz,
}


def tolerance_factor(p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT, n: int = 10,
                     two_sided: bool = False, method: str = "exact") -> float:
    """Normal tolerance factor k: ``mean + k std`` (or ``mean +/- k std``) holds P at C.

    Parameters
    ----------
    p : float
        Content: fraction of the population bounded [-] (one-sided: below the bound;
        two-sided: inside the interval).
    confidence : float
        Confidence level C [-].
    n : int
        Sample size used for the mean and the standard deviation (ddof=1).
    two_sided : bool
        Two-sided interval (the Titan paper's 4.6 is two-sided 99.73 %/90 % at n = 10).
    method : {"exact", "howe", "guenther", "wald-wolfowitz"}
        Two-sided only; the one-sided factor is always the exact noncentral-t value.

    Returns
    -------
    float
        k [-]; NaN for n < 2.

    Notes
    -----
    One-sided: ``k = nct.ppf(C, n-1, z_p sqrt(n)) / sqrt(n)`` (Owen 1963).
    Two-sided exact: root of :func:`two_sided_confidence` (Odeh 1978; Howe 1969).
    Known values: 4.498 (P99.865/90, n=10), 3.686 (n=30), two-sided 99.73/90 n=10: 4.597.
    """
    _check_prob("p", p)
    _check_prob("confidence", confidence)
    n = int(n)
    if n < 2:
        return math.nan
    if not two_sided:
        return _factor_exact(float(p), float(confidence), n, False)
    if method not in TWO_SIDED_METHODS:
        raise ValueError(f"method = {method!r}: expected one of {sorted(TWO_SIDED_METHODS)}")
    return float(TWO_SIDED_METHODS[method](float(p), float(confidence), n))


def min_cases_for_max(p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT) -> int:
    """Smallest N for which the sample maximum bounds the P quantile at confidence C.

    ``1 - P^N >= C``  =>  ``N = ceil(ln(1 - C) / ln P)`` (1,705 for P99.865/90).
    """
    _check_prob("p", p)
    _check_prob("confidence", confidence)
    n = math.log(1 - confidence) / math.log(p)
    return int(math.ceil(n - 1e-9))


@lru_cache(maxsize=4096)
def order_statistic_rank(n: int, p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT) -> int:
    """Rank m (1-based, ascending) of the distribution-free upper P/C bound X_(m).

    m is the smallest rank with ``P(X_(m) >= x_p) = binom.cdf(m - 1, n, p) >= C``; returns
    0 when even the sample maximum does not qualify (n < :func:`min_cases_for_max`).
    """
    if n < 1:
        return 0
    m = int(stats.binom.ppf(confidence, n, p)) + 1  # smallest m-1 with cdf >= C
    while m > 1 and stats.binom.cdf(m - 2, n, p) >= confidence:
        m -= 1
    while m <= n and stats.binom.cdf(m - 1, n, p) < confidence:
        m += 1
    return m if m <= n else 0


@dataclass
class Bound:
    """Per-item tolerance bound; arrays of shape ``(n_items,)`` (scalars for 1-D input).

    ``value`` is the bound [load unit], ``n`` the valid cases used, ``factor`` the
    tolerance factor k (normal, lognormal) or the rank m of the order statistic used.
    """

    value: np.ndarray
    n: np.ndarray
    factor: np.ndarray
    method: str
    p: float
    confidence: float
    warnings: list[str] = field(default_factory=list)


def _factors_for(n: np.ndarray, p: float, confidence: float, two_sided: bool) -> np.ndarray:
    k = np.full(n.shape, np.nan)
    for m in np.unique(n[n >= 2]):
        k[n == m] = tolerance_factor(p, confidence, int(m), two_sided)
    return k


def normal_bound(x, p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT,
                 side: str = "upper") -> Bound:
    """Normal P/C tolerance bound ``mean + k std`` (upper) or ``mean - k std`` (lower).

    Parameters
    ----------
    x : ndarray, shape (n_cases,) or (n_cases, n_items)
        Per-case values [load unit]; NaN = missing case.
    side : {"upper", "lower"}
        Which one-sided bound. (For a two-sided interval use :func:`tolerance_factor`.)
    """
    if side not in ("upper", "lower"):
        raise ValueError(f"side = {side!r}: expected 'upper' or 'lower'")
    a, one = as_2d(x)
    n, mean, std, _ = moments(a)
    k = _factors_for(n, p, confidence, False)
    sign = 1.0 if side == "upper" else -1.0
    value = np.where(n >= 3, mean + sign * k * std, np.nan)
    warn = _small_n_warnings(n, std, "normal bound")
    return Bound(squeeze(value, one), squeeze(n, one), squeeze(k, one), "normal", p, confidence, warn)


def lognormal_bound(x, p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT,
                    side: str = "upper") -> Bound:
    """Lognormal P/C bound: the normal bound of ``ln x``, exponentiated (2 parameters, no shift).

    Items with any value <= 0 get NaN and a warning (negate minima first if needed).
    """
    a, one = as_2d(x)
    bad = np.any(a <= 0, axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        b = normal_bound(np.log(np.where(a > 0, a, np.nan)), p, confidence, side)
    value = np.where(bad, np.nan, np.exp(np.atleast_1d(b.value)))
    warn = [f"item {j}: values <= 0; lognormal bound not formed" for j in np.flatnonzero(bad)]
    return Bound(squeeze(value, one), b.n, b.factor, "lognormal", p, confidence, warn + b.warnings)


def order_statistic_bound(x, p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT,
                          side: str = "upper") -> Bound:
    """Distribution-free P/C bound: the order statistic X_(m) of :func:`order_statistic_rank`.

    Upper: ascending rank m. Lower: the m-th smallest, by symmetry. Items with fewer than
    :func:`min_cases_for_max` valid cases get NaN and a warning.
    """
    a, one = as_2d(x)
    s = np.sort(a if side == "upper" else -a, axis=0)  # NaN sort last
    n = np.sum(np.isfinite(a), axis=0)
    m = np.array([order_statistic_rank(int(v), p, confidence) for v in n], dtype=int)
    cols = np.arange(a.shape[1])
    value = np.where(m > 0, s[np.maximum(m - 1, 0), cols], np.nan)
    value = value if side == "upper" else -value
    need = min_cases_for_max(p, confidence)
    warn = [f"item {j}: N={n[j]} < {need} cases; the order-statistic P{p}/C{confidence} bound "
            "does not exist" for j in np.flatnonzero(m == 0)]
    return Bound(squeeze(value, one), squeeze(n, one), squeeze(m, one), "order-statistic", p,
                 confidence, warn)


def _small_n_warnings(n: np.ndarray, std: np.ndarray, what: str) -> list[str]:
    warn = [f"item {j}: N={n[j]} < 3 valid cases; {what} not formed" for j in np.flatnonzero(n < 3)]
    warn += [f"item {j}: zero variance over {n[j]} cases; {what} equals the mean"
             for j in np.flatnonzero((n >= 3) & (std == 0))]
    warn += [f"item {j}: N={n[j]} < 10; {what} relies heavily on the normal assumption and k is "
             "large" for j in np.flatnonzero((n >= 3) & (n < 10))]
    return warn


BOUND_METHODS = {"normal": normal_bound, "lognormal": lognormal_bound,
                 "order-statistic": order_statistic_bound,
                 "gumbel-tolerance": lambda x, p, c, side: fit_tolerance_bound(x, "gumbel", p, c, side),
                 "gev-pivot": lambda x, p, c, side: fit_tolerance_bound(x, "gev", p, c, side),
                 "weibull-pivot": lambda x, p, c, side: fit_tolerance_bound(x, "weibull", p, c, side)}


def tolerance_bound(x, method: str = "normal", p: float = P_DEFAULT,
                    confidence: float = CONFIDENCE_DEFAULT, side: str = "upper") -> Bound:
    """Dispatch to a bound by name: ``"normal"``, ``"lognormal"``, ``"order-statistic"``,
    ``"gumbel-tolerance"``, ``"gev-pivot"`` or ``"weibull-pivot"``."""
    if method not in BOUND_METHODS:
        raise ValueError(f"method = {method!r}: expected one of {sorted(BOUND_METHODS)}")
    return BOUND_METHODS[method](x, p, confidence, side)


@dataclass
class BootstrapInterval:
    """Percentile bootstrap interval of a fitted quantile, arrays of shape ``(n_items,)``."""

    estimate: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    level: float
    family: str
    n_boot: int
    warnings: list[str] = field(default_factory=list)


def bootstrap_quantile_ci(x, rng: np.random.Generator, p: float = P_DEFAULT, family: str = "normal",
                          n_boot: int = 1000, level: float = CONFIDENCE_DEFAULT,
                          max_elements: int = 20_000_000) -> BootstrapInterval:
    """Percentile bootstrap confidence interval on the fitted P quantile, per item.

    Cases are resampled with replacement (the same resample indices for every item, so
    cross-item correlation is kept); each resample is refitted with :func:`fits.fit_family`
    (closed forms for normal/lognormal, batched ML otherwise), items in chunks of at most
    ``max_elements`` values. Missing cases (NaN) stay missing in the resamples.

    Parameters
    ----------
    x : ndarray, shape (n_cases,) or (n_cases, n_items) [load unit]
    rng : numpy.random.Generator
        Source of the resample indices (pass a seeded Generator for reproducibility).
    level : float
        Two-sided interval level [-]: quantiles (1-level)/2 and (1+level)/2.
    """
    from . import fits

    a, one = as_2d(x)
    n_cases, n_items = a.shape
    idx = rng.integers(0, n_cases, size=(n_boot, n_cases))
    est = fits.fit_family(family, a, p)
    q = np.full((n_boot, n_items), np.nan)
    chunk = max(1, max_elements // (n_boot * n_cases))
    for j0 in range(0, n_items, chunk):
        sub = a[:, j0:j0 + chunk]
        rs = sub[idx]  # (n_boot, n_cases, m)
        flat = np.moveaxis(rs, 1, 0).reshape(n_cases, -1)
        r = fits.fit_family(family, flat, p)
        q[:, j0:j0 + chunk] = r.quantile.reshape(n_boot, -1)
    with np.errstate(invalid="ignore"):
        lo, hi = np.nanquantile(q, [(1 - level) / 2, (1 + level) / 2], axis=0) if np.isfinite(q).any() \
            else (np.full(n_items, np.nan),) * 2
    n = np.sum(np.isfinite(a), axis=0)
    warn = list(est.warnings)
    warn += [f"item {j}: N={n[j]} < 20; bootstrap intervals are unreliable" for j in np.flatnonzero(n < 20)]
    return BootstrapInterval(squeeze(est.quantile, one), squeeze(lo, one), squeeze(hi, one), level,
                             family, n_boot, warn)


# --- tolerance bounds that follow the fitted family (Gumbel, GEV, Weibull) ----------------
#
# All three families are location-scale families (GEV and Weibull with a shape on top), and
# their ML estimates are location-scale equivariant. With q_p the P-quantile and q_r a lower
# reference quantile, the statistic
#     R = (q_hat_p - q_p) / (q_hat_p - q_hat_r)
# therefore has a distribution free of location and scale: for the Gumbel it depends on n
# only (an exact pivot), for the GEV and Weibull on n and the true shape. The upper P/C
# bound is  U = q_hat_p + k (q_hat_p - q_hat_r),  k = -(1 - C)-quantile of R, found once
# per (family, n, shape) by Monte Carlo with the package's own batched ML fitter and cached.
# For the GEV and Weibull k is tabulated on a shape grid and interpolated at the *fitted*
# shape (a parametric bootstrap-t). The reference quantile q_r (0.9865 at P = 0.99865) makes
# k nearly flat in the shape, so using the fitted shape costs little coverage; measured
# coverage and cost: docs/statistics.md.

FIT_BOUND_FAMILIES = ("gumbel", "gev", "weibull")
FIT_BOUND_METHODS = {"normal": "normal", "lognormal": "lognormal", "gumbel": "gumbel-tolerance",
                     "gev": "gev-pivot", "weibull": "weibull-pivot"}
"""Name of the P/C bound that follows each fitted family (``design_method_*`` values)."""
PIVOT_SAMPLES = {"gumbel": 10_000, "gev": 2_000, "weibull": 2_000}
"""Monte Carlo samples per (family, n, shape) grid point."""
PIVOT_N_MAX = 400
"""Largest sample size simulated. For n > 400 (and n >= 100 not a multiple of 10) the factor
of the next smaller simulated size m is used, scaled by sqrt(m/n): sqrt(n) k falls with n
(the pivot's skewness fades), so the scaled factor is slightly conservative."""
GEV_XI_GRID = (-1.0, -0.8, -0.6, -0.5, -0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5,
               0.6, 0.8, 1.0, 1.25, 1.5, 2.0)
"""GEV shapes xi at which the factor is simulated (the fitter's range is [-1, 2]); linear
interpolation in xi."""
WEIBULL_C_GRID = (1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 10.0, 20.0, 200.0)
"""Weibull shapes c at which the factor is simulated (the fitter's range is [1, 200]); linear
interpolation in ln c."""
_PIVOT_TAG = 0x50495654  # "PIVT": SeedSequence([tag, family, n]) per simulated sample size
_PIVOT_CHUNK = 1_000_000  # values per batched fit call (memory)


def pivot_reference_probability(p: float) -> float:
    """Reference probability r of the pivot's scale ``q_p - q_r``: ``1 - r = min(10 (1 - p),
    (2 - p)/2)`` (0.9865 at p = 0.99865; always below p)."""
    return 1.0 - min(10.0 * (1.0 - p), (2.0 - p) / 2.0)


def _pivot_n(n: int) -> int:
    """Simulated sample size for n cases (n itself below 100, else n rounded down to a
    multiple of 10, at most :data:`PIVOT_N_MAX`)."""
    return int(n) if n < 100 else min(PIVOT_N_MAX, 10 * (int(n) // 10))


def _standard_sample(family: str, u: np.ndarray, shape: float) -> np.ndarray:
    from . import fits

    th = {"gumbel": (0.0, 1.0), "gev": (0.0, 1.0, shape), "weibull": (shape, 0.0, 1.0)}[family]
    return fits._quantile(family, u, th)


@lru_cache(maxsize=256)
def _pivot_params(family: str, n: int, shape: float) -> np.ndarray:
    """ML parameters, shape (samples, n_params), of standardised samples of size n.

    The same uniforms (seeded by family and n) for every shape, so the tabulated factor is
    smooth in the shape. Fitted with the batched fitter the data are fitted with.
    """
    from . import fits

    m = PIVOT_SAMPLES[family]
    rng = np.random.default_rng(np.random.SeedSequence([_PIVOT_TAG, FIT_BOUND_FAMILIES.index(family), n]))
    u = rng.random((n, m))
    x = _standard_sample(family, u, shape)
    out = np.empty((m, fits.N_PARAMS[family]))
    step = max(1, _PIVOT_CHUNK // n)
    for j0 in range(0, m, step):
        pr = fits.prepare(x[:, j0:j0 + step])
        cols = np.flatnonzero(pr.fit_ok)
        th = np.full((pr.xs.shape[1], fits.N_PARAMS[family]), np.nan)
        if cols.size:
            th[cols], _ = fits._fit_params(family, pr, cols)
        out[j0:j0 + step] = th
    out.flags.writeable = False  # cached: shared by every caller
    return out


PIVOT_CACHE_VERSION = 1
"""Bumped whenever the simulation behind a factor changes (samples, seeds, fitter)."""


def _pivot_cache_dir():
    """``$MCLOADS_CACHE`` or ``$XDG_CACHE_HOME/mcloads`` (default ``~/.cache/mcloads``), then
    ``pivot/``: simulated pivot factors, one small JSON file per (family, n, shape, P, C)."""
    import os
    from pathlib import Path

    root = os.environ.get("MCLOADS_CACHE") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "mcloads")
    return Path(root) / "pivot"


def pivot_key(family: str, n: int, shape: float, p: float, confidence: float) -> str:
    """Name of one simulated grid point: family, n, shape, P, C, samples and
    :data:`PIVOT_CACHE_VERSION` (the cache file is this name plus ``.json``)."""
    return (f"{family}-n{int(n)}-s{float(shape)!r}-p{float(p)!r}-c{float(confidence)!r}"
            f"-m{PIVOT_SAMPLES[family]}-v{PIVOT_CACHE_VERSION}")


SHIPPED_PIVOT_FACTORS = "pivot_factors.json"
"""Package file of simulated factors (:mod:`.pivot_table` writes it): the whole grid of the
default P and C for 100 <= n <= 400, so that a first campaign on a new machine does not
spend a minute simulating them (the same numbers: each factor is a pure function of its key,
and a test recomputes some)."""


@lru_cache(maxsize=1)
def _shipped_pivot_factors() -> dict:
    """``{pivot_key: factor}`` of :data:`SHIPPED_PIVOT_FACTORS`; empty when the file is
    missing or of another :data:`PIVOT_CACHE_VERSION`."""
    import json
    from importlib.resources import files

    try:
        data = json.loads(files(__package__).joinpath(SHIPPED_PIVOT_FACTORS).read_text())
    except (OSError, ValueError):
        return {}
    if not isinstance(data, dict) or data.get("version") != PIVOT_CACHE_VERSION:
        return {}
    return dict(data.get("factors", {}))


@lru_cache(maxsize=8192)
def _pivot_factor_at(family: str, n: int, shape: float, p: float, confidence: float) -> float:
    """The simulated factor of one grid point: shipped (:data:`SHIPPED_PIVOT_FACTORS`), else
    kept on disk (:func:`_pivot_cache_dir`).

    The factor is a pure function of its key (the simulation is seeded by family and n), so
    the cache changes no result, only the time: a point costs 0.3-2.5 s of fits, and every
    ``mcloads stats``, report, convergence checkpoint and early-stop decision needs the same
    points again. An unreadable or unwritable cache is ignored.
    """
    import json
    import os

    stem = pivot_key(family, n, shape, p, confidence)
    k = _shipped_pivot_factors().get(stem)
    if k is not None:
        return float(k)
    key = stem + ".json"
    path = _pivot_cache_dir() / key
    try:
        return float(json.loads(path.read_text())["k"])
    except (OSError, ValueError, KeyError, TypeError):
        pass
    k = _simulate_pivot_factor(family, n, shape, p, confidence)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{key}.{os.getpid()}.tmp")
        tmp.write_text(json.dumps({"k": k}))
        os.replace(tmp, path)
    except OSError:
        pass
    return k


def _simulate_pivot_factor(family: str, n: int, shape: float, p: float, confidence: float) -> float:
    from . import fits

    th = _pivot_params(family, n, shape)
    t = tuple(th.T)
    r = pivot_reference_probability(p)
    q_hat, q_ref = fits._quantile(family, p, t), fits._quantile(family, r, t)
    q_true = float(_standard_sample(family, np.array(p), shape))
    with np.errstate(invalid="ignore", divide="ignore"):
        stat = (q_hat - q_true) / (q_hat - q_ref)
    stat = stat[np.isfinite(stat)]
    return float(-np.quantile(stat, 1.0 - confidence)) if stat.size else math.nan


def _shape_grid(family: str) -> tuple[np.ndarray, np.ndarray]:
    """(grid values, interpolation coordinate) of the shape."""
    if family == "gev":
        g = np.array(GEV_XI_GRID)
        return g, g
    g = np.array(WEIBULL_C_GRID)
    return g, np.log(g)


def pivot_factor(family: str, n, shape=None, p: float = P_DEFAULT,
                 confidence: float = CONFIDENCE_DEFAULT) -> np.ndarray:
    """Factor k of the fitted-family bound ``q_hat_p + k (q_hat_p - q_hat_r)``, per item.

    Parameters
    ----------
    family : {"gumbel", "gev", "weibull"}
    n : int or array of int
        Valid cases per item (NaN factor below 3); a float is returned for a scalar n.
    shape : float or array, optional
        Fitted shape per item: GEV xi, Weibull c (ignored for the Gumbel). Interpolated on
        :data:`GEV_XI_GRID` (in xi) / :data:`WEIBULL_C_GRID` (in ln c), clipped to the grid.

    Notes
    -----
    Exact (up to Monte Carlo error) for the Gumbel; for the GEV and Weibull exact at the true
    shape and used at the fitted one. Only the grid points the items need are simulated.
    """
    if family not in FIT_BOUND_FAMILIES:
        raise ValueError(f"family = {family!r}: expected one of {list(FIT_BOUND_FAMILIES)}")
    _check_prob("p", p)
    _check_prob("confidence", confidence)
    scalar = np.ndim(n) == 0
    n = np.atleast_1d(np.asarray(n, dtype=int))
    k = np.full(n.shape, np.nan)
    if family == "gumbel":
        for v in np.unique(n[n >= 3]):
            m = _pivot_n(int(v))
            k[n == v] = _pivot_factor_at(family, m, 0.0, float(p), float(confidence)) * math.sqrt(m / v)
        return float(k[0]) if scalar else k
    shape = np.broadcast_to(np.asarray(shape, dtype=float), n.shape)
    grid, coord = _shape_grid(family)
    ok = (n >= 3) & np.isfinite(shape)
    s = np.clip(np.where(ok, shape, grid[0]), grid[0], grid[-1])
    x = np.log(s) if family == "weibull" else s
    hi = np.clip(np.searchsorted(coord, x, side="right"), 1, len(grid) - 1)
    lo = hi - 1
    w = np.clip((x - coord[lo]) / (coord[hi] - coord[lo]), 0.0, 1.0)
    for v in np.unique(n[ok]):
        m = _pivot_n(int(v))
        sel = ok & (n == v)
        need = np.unique(np.r_[lo[sel], hi[sel]])
        kg = np.full(len(grid), np.nan)
        for i in need:
            kg[i] = _pivot_factor_at(family, m, float(grid[i]), float(p), float(confidence))
        k[sel] = ((1 - w[sel]) * kg[lo[sel]] + w[sel] * kg[hi[sel]]) * math.sqrt(m / v)
    return float(k[0]) if scalar else k


def fitted_family_bound(fit, confidence: float = CONFIDENCE_DEFAULT, select=None) -> Bound:
    """Upper P/C tolerance bound of the variable a Gumbel, GEV or Weibull fit was made to.

    ``fit`` is a :class:`fits.FitResult` (P is ``fit.p``); the bound is
    ``q_hat_p + k (q_hat_p - q_hat_r)`` with k from :func:`pivot_factor`, computed from
    ``fit.params`` (for the negated minima of :func:`fits.fit_maxima_minima` it bounds
    ``-x_min``: negate it for the lower bound of the minima). ``select`` (boolean, per
    item): form the bound for these items only (NaN elsewhere), so that only the shapes
    they need are simulated.
    """
    from . import fits

    family = fit.family
    if family not in FIT_BOUND_FAMILIES:
        raise ValueError(f"family = {family!r}: expected one of {list(FIT_BOUND_FAMILIES)}")
    p = float(fit.p)
    th = tuple(fit.params[k] for k in fits.PARAM_NAMES[family])
    n = np.asarray(fit.n, dtype=int)
    shape = {"gumbel": None, "gev": fit.params.get("xi"), "weibull": fit.params.get("c")}[family]
    good = np.all(np.isfinite(np.stack(th)), axis=0) & (n >= 3)
    if select is not None:
        good &= np.asarray(select, dtype=bool)
    k = pivot_factor(family, np.where(good, n, 0), None if shape is None else np.where(good, shape, np.nan),
                     p, confidence)
    q = fits._quantile(family, p, th)
    q_ref = fits._quantile(family, pivot_reference_probability(p), th)
    with np.errstate(invalid="ignore"):
        value = np.where(good, q + k * (q - q_ref), np.nan)
    warn = []
    if family != "gumbel":
        warn = [f"item {j}: N={n[j]} < 20; the {FIT_BOUND_METHODS[family]} bound (shape estimated) "
                "is unreliable" for j in np.flatnonzero(good & (n < 20))]
    return Bound(value, n, k, FIT_BOUND_METHODS[family], p, confidence, warn)


def fit_tolerance_bound(x, family: str, p: float = P_DEFAULT, confidence: float = CONFIDENCE_DEFAULT,
                        side: str = "upper") -> Bound:
    """P/C tolerance bound under a named family: ``"normal"``, ``"lognormal"`` (the closed
    forms above), ``"gumbel"`` (exact pivot), ``"gev"`` or ``"weibull"`` (pivot at the fitted
    shape). The lower bound is the negated upper bound of ``-x``.
    """
    if side not in ("upper", "lower"):
        raise ValueError(f"side = {side!r}: expected 'upper' or 'lower'")
    if family == "normal":
        return normal_bound(x, p, confidence, side)
    if family == "lognormal":
        return lognormal_bound(x, p, confidence, side)
    from . import fits

    a, one = as_2d(x)
    sign = 1.0 if side == "upper" else -1.0
    f = fits.fit_family(family, sign * a, p)
    b = fitted_family_bound(f, confidence)
    return Bound(squeeze(sign * b.value, one), squeeze(b.n, one), squeeze(b.factor, one), b.method, p,
                 confidence, f.warnings + b.warnings)
