"""Coverage and cost of the design rule, family choice included (``design.design_values``).

For each population and sample size n: ``--trials`` samples of size n (the columns of one
(n, trials) matrix, fitted in one batched call), the P/C design value of each, and

* coverage: the fraction of trials whose design value >= the true P quantile [%];
* cost: median (design - true quantile) / population sd [-];
* q rms: rms (q - true quantile) / population sd of the reported point quantile [-]
  (``--q``: the q estimator, ``design.Q_ESTIMATORS``; the design value does not depend on it);
* the bound (``design_method``) frequencies.

Every population is drawn at location 1,000 and scale 50 (the rule is location-scale
equivariant, so any location and scale give the same numbers). Usage::

    python benchmarks/bench_coverage.py --trials 1000 --n 100 200 --seed 777 --rule gev
    python benchmarks/bench_coverage.py --trials 1000 --n 200 500 --seed 777 --q rule
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np
from scipy import stats

from mcloads.campaign.statistics.design import DESIGN_RULES, N_FIT_MIN, Q_ESTIMATORS, design_values

LOC, SCALE = 1000.0, 50.0
POPULATIONS = {
    "normal": stats.norm(),
    "lognormal sigma 0.3": stats.lognorm(0.3),
    "lognormal sigma 0.5": stats.lognorm(0.5),
    "Gumbel": stats.gumbel_r(),
    "GEV xi -0.2": stats.genextreme(0.2),
    "GEV xi +0.1": stats.genextreme(-0.1),
    "GEV xi +0.2": stats.genextreme(-0.2),
    "Weibull c 2": stats.weibull_min(2.0),
    "Weibull c 3": stats.weibull_min(3.0),
}


def run_line(dist, n, trials, rng, p, c, rule, n_fit_min, q_estimator="aic-average"):
    x = LOC + SCALE * dist.ppf(rng.random((n, trials)))
    true = LOC + SCALE * dist.ppf(p)
    sd = SCALE * dist.std()
    r = design_values(x, "max", p, c, rule=rule, n_fit_min=n_fit_min, q_estimator=q_estimator)
    cov = 100.0 * np.mean(r.value >= true)
    cost = float(np.median((r.value - true) / sd))
    q = r.quantile[np.isfinite(r.quantile)]
    rms = float(np.sqrt(np.mean(((q - true) / sd) ** 2))) if q.size else float("nan")
    freq = Counter(r.method.tolist())
    return cov, cost, rms, freq


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000)
    ap.add_argument("--n", type=int, nargs="+", default=[30, 50, 100, 200, 500, 1000])
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--rule", default="gev", choices=DESIGN_RULES)
    ap.add_argument("--n-fit-min", type=int, default=N_FIT_MIN)
    ap.add_argument("--q", default="aic-average", choices=Q_ESTIMATORS, help="point-quantile (q rms) estimator")
    ap.add_argument("--p", type=float, default=0.99865)
    ap.add_argument("--confidence", type=float, default=0.90)
    ap.add_argument("--populations", nargs="*", default=None, help="subset of population names")
    a = ap.parse_args(argv)
    pops = {k: v for k, v in POPULATIONS.items() if not a.populations or k in a.populations}
    print(f"rule {a.rule}, q {a.q}, P{a.p}/C{a.confidence}, {a.trials} trials, seed {a.seed}, "
          f"n_fit_min {a.n_fit_min}; binomial sd {100 * np.sqrt(0.09 / a.trials):.1f} points\n")
    print("| population | " + " | ".join(f"n = {n}" for n in a.n) + " |")
    print("|---|" + "---|" * len(a.n))
    freqs = {}
    t0 = time.perf_counter()
    for name, dist in pops.items():
        cells = []
        for n in a.n:
            rng = np.random.default_rng(np.random.SeedSequence([a.seed, n, list(POPULATIONS).index(name)]))
            cov, cost, rms, freq = run_line(dist, n, a.trials, rng, a.p, a.confidence, a.rule, a.n_fit_min, a.q)
            cells.append(f"{cov:.1f} % / {cost:.2f} / {rms:.2f}")
            freqs[(name, n)] = freq
        print(f"| {name} | " + " | ".join(cells) + " |", flush=True)
    print("\ncells: coverage / median cost (design - q_true)/sd / rms (q - q_true)/sd\n")
    print("bound frequencies (design_method):")
    for (name, n), f in freqs.items():
        tot = sum(f.values())
        print(f"  {name}, n = {n}: " + ", ".join(f"{k or 'none'} {100 * v / tot:.1f} %" for k, v in f.most_common()))
    print(f"\nelapsed {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
