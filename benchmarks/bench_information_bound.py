"""Information bound of the design-rule panel (issue 12 items 1 and 9): the least cost and
the least quantile error any estimator can reach on each line, with the family known.

For each population of ``bench_coverage.py`` the Fisher information per observation,
``I = E[s s^T]`` with ``s`` the score (the gradient of the log density in the family's
parameters), is integrated on the probability scale (``u = expit(t)``, ``t`` on a uniform
grid, ``x = F^-1(u)``; the score by central differences of scipy's ``logpdf``). With
``g`` the gradient of the true P quantile in the same parameters, the Cramer-Rao bound on
the sd of any asymptotically unbiased estimator of the quantile at sample size n is

    sd_CR(n) = sqrt(g^T I^-1 g / n),

printed in population standard deviations. A one-sided bound at confidence C built on such
an estimator lies about ``z_C sd_CR`` above the true quantile at the median, so
``z_C sd_CR`` is a first-order floor for the cost of item 1 (median (design - true
quantile)/sd) at coverage C, and ``sd_CR`` is one for the rms of item 9.

The family is the population's own, with every parameter the rule cannot know from
location-scale equivariance unknown: location and scale always, and the shape for the
lognormal (3-parameter, shifted: an equivariant rule cannot know the origin), GEV and
3-parameter Weibull. A rule that must also cover the other families of the panel cannot
know the family, so its floor is at least this one (a model with more unknowns has a
larger bound): the line "Gumbel, as a GEV of unknown shape" is that floor for the Gumbel
population under the rule's GEV. The 3-parameter Weibull with c <= 2 is not a regular model (the threshold's
information is infinite) and has no such bound; the line is printed as ``non-regular``.
Usage::

    python benchmarks/bench_information_bound.py --n 100 200 500
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import special, stats

P_DEFAULT = 0.99865

# name -> (scipy law, its shape arguments at the population)
PANEL = {
    "normal": (stats.norm, ()),
    "lognormal sigma 0.3": (stats.lognorm, (0.3,)),
    "lognormal sigma 0.5": (stats.lognorm, (0.5,)),
    "Gumbel": (stats.gumbel_r, ()),
    "Gumbel, as a GEV of unknown shape": (stats.genextreme, (0.0,)),
    "GEV xi -0.2": (stats.genextreme, (0.2,)),
    "GEV xi +0.1": (stats.genextreme, (-0.1,)),
    "GEV xi +0.2": (stats.genextreme, (-0.2,)),
    "Weibull c 2": (stats.weibull_min, (2.0,)),
    "Weibull c 3": (stats.weibull_min, (3.0,)),
}


def _theta0(shape_args):
    """Parameters (shape..., location, log scale) at the population."""
    return np.array([*shape_args, 0.0, 0.0])


def _logpdf(law, n_shape, x, theta):
    return law.logpdf(x, *theta[:n_shape], loc=theta[n_shape], scale=np.exp(theta[n_shape + 1]))


def _ppf(law, n_shape, u, theta):
    return law.ppf(u, *theta[:n_shape], loc=theta[n_shape], scale=np.exp(theta[n_shape + 1]))


def fisher_information(law, shape_args, n_grid: int = 40001, h: float = 1e-5) -> np.ndarray:
    """Fisher information per observation of (shape..., location, log scale), by
    integration over ``u = expit(t)``, ``t`` uniform on [-36, 36]."""
    n_shape = len(shape_args)
    theta = _theta0(shape_args)
    t = np.linspace(-36.0, 36.0, n_grid)
    u = special.expit(t)
    w = u * (1.0 - u) * (t[1] - t[0])
    x = _ppf(law, n_shape, u, theta)
    keep = np.isfinite(x) & (law.pdf(x, *shape_args) > 0)
    x, w = x[keep], w[keep]
    scores = []
    for i in range(theta.size):
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        scores.append((_logpdf(law, n_shape, x, tp) - _logpdf(law, n_shape, x, tm)) / (2 * h))
    s = np.array(scores)
    ok = np.all(np.isfinite(s), axis=0)
    return (s[:, ok] * w[ok]) @ s[:, ok].T


def quantile_gradient(law, shape_args, p: float, h: float = 1e-6) -> np.ndarray:
    n_shape = len(shape_args)
    theta = _theta0(shape_args)
    g = np.empty(theta.size)
    for i in range(theta.size):
        tp, tm = theta.copy(), theta.copy()
        tp[i] += h
        tm[i] -= h
        g[i] = (_ppf(law, n_shape, p, tp) - _ppf(law, n_shape, p, tm)) / (2 * h)
    return g


def cr_sd_per_root_n(name: str, p: float = P_DEFAULT) -> float:
    """sqrt(n) sd_CR of the P quantile in population sd; NaN for a non-regular model."""
    law, shape_args = PANEL[name]
    if law is stats.weibull_min and shape_args[0] <= 2.0:
        return float("nan")
    info = fisher_information(law, shape_args)
    g = quantile_gradient(law, shape_args, p)
    return float(np.sqrt(g @ np.linalg.solve(info, g)) / law(*shape_args).std())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, nargs="+", default=[100, 200, 500])
    ap.add_argument("--p", type=float, default=P_DEFAULT)
    ap.add_argument("--coverage", type=float, nargs="+", default=[0.90, 0.85])
    a = ap.parse_args(argv)
    zs = [stats.norm.ppf(c) for c in a.coverage]
    cols = [f"sd_CR n={n}" for n in a.n]
    cols += [f"z{100 * c:.0f} sd_CR n={n}" for n in a.n for c in a.coverage]
    print(f"Cramer-Rao floor of the P{100 * a.p:g} quantile, family known, in population sd\n")
    print("| population | " + " | ".join(cols) + " |")
    print("|---|" + "---|" * len(cols))
    for name in PANEL:
        r = cr_sd_per_root_n(name, a.p)
        if not np.isfinite(r):
            print(f"| {name} | " + " | ".join(["non-regular"] * len(cols)) + " |")
            continue
        cells = [f"{r / np.sqrt(n):.2f}" for n in a.n]
        cells += [f"{z * r / np.sqrt(n):.2f}" for n in a.n for z in zs]
        print(f"| {name} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
