"""Campaign statistics over a campaign directory (the layer behind ``mcloads stats DIR``).

Reads ``DIR`` through :class:`mcloads.campaign.store.CampaignStore` (only complete batches
count, so a still-running campaign works), arranges the per-case extrema in **case-id
order** (never completion order) and writes four tables atomically:

``statistics.parquet``   one row per item: moments, extremes, fits, bounds, design values
``ellipses.parquet``     per item pair and side: mean, covariance, ellipse design points
``sensitivity.parquet``  Spearman rho of every numeric manifest column vs every item
``convergence.parquet``  statistics on case-id prefixes with bootstrap bands

Bad data never fails the step: an item with NaN extrema, N < 3 or zero variance gets NaN
statistics and a message in its ``warnings``. Column definitions: ``docs/statistics.md``.
"""

from __future__ import annotations

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as sps

from .bivariate import P_ELLIPSE_DEFAULT, ellipse_radius, max_norm_on_ellipse
from .convergence import checkpoints
from .extrema import item_extremes, moments
from .fits import FAMILIES, PARAM_NAMES, choose_fit, chosen_quantile, fit_maxima_minima, max_log_probability
from .sensitivity import spearman_matrix
from .tolerance import (CONFIDENCE_DEFAULT, FIT_BOUND_FAMILIES, FIT_BOUND_METHODS, P_DEFAULT, _factors_for,
                        fitted_family_bound, lognormal_bound, normal_bound, order_statistic_bound,
                        order_statistic_rank)

SIDES = ("max", "min")
DESIGN_METHODS = ("auto", "normal", "lognormal", "order-statistic", "fit", "fit-tolerance")
"""``auto``: the distribution-free order-statistic bound where N is large enough for it
(N >= 1,705 at P99.865/90), else the P/C tolerance bound of the item's chosen fit family
(``fit_bound_*``: normal, lognormal, gumbel-tolerance, gev-pivot or weibull-pivot; the
normal bound where no family could be fitted). ``fit-tolerance``: that fit-family bound
whatever N. ``normal``, ``lognormal``, ``order-statistic``: that bound for every item;
``fit``: the chosen fit's P quantile (a point estimate, no confidence)."""
TAIL_SCREEN_LEVEL = 0.01
"""A family's fit is used for the fit-family bound only if the observed extreme is a
plausible maximum of N cases under it: ``F(x_(N))^N >= 0.01`` (see
:func:`fits.max_log_probability`); otherwise the next family by the same choice rule."""
PARAMETRIC_BOUNDS = {"normal": "normal", "lognormal": "lognormal", "gumbel-tolerance": "Gumbel",
                     "gev-pivot": "GEV", "weibull-pivot": "Weibull"}
"""Design methods that rest on a distribution model (name -> model), checked by the tail
warning :func:`_warn_design_exceeded`."""
FIT_METRICS = ("aic", "ad", "ppcc", "quantile")
FIT_PARAMS_NOTE = (
    "<family>_<param>_<side>: the fitted parameters as fits.PARAM_NAMES names them (normal mu, "
    "sigma; lognormal mu_log, sigma_log of ln x; gumbel loc, scale; gev loc, scale, xi with "
    "scipy genextreme c = -xi; weibull c, loc, scale = scipy weibull_min). side max: the law "
    "of the maxima x. side min: the law fitted to the NEGATED minima y = -x_min (not "
    "converted): pdf of the minima f(-x), lower quantile -ppf(p) = <family>_quantile_min")
"""Column metadata (``fit_parameters``) of the parameter columns of statistics.parquet."""


def _param_unit(fam: str, name: str) -> str:
    """Unit of a fitted parameter column (metadata ``units``)."""
    if name in ("xi", "c", "sigma_log"):
        return "-"
    if name == "mu_log":
        return "ln(unit column)"
    return "unit column (per item; of -x for side min)"
CONVERGENCE_STATISTICS = ("mean", "std", "normal_bound", "os_bound")
BOOTSTRAP_LEVEL = 0.90
_SEED_TAG = 0x53544154  # "STAT": bootstrap stream = SeedSequence([campaign seed, tag])
_ITEM_RE = re.compile(r"^item (\d+): (.*)$")


# --- reading the directory ---------------------------------------------------------------

def read_campaign_config(out_dir) -> dict:
    """``[statistics]`` and ``[mcloads]`` tables of ``DIR/campaign.toml`` (empty if absent)."""
    from ..config import read_campaign_record  # one reader: clear errors for a bad record

    path = Path(out_dir) / "campaign.toml"
    if not path.exists():
        return {"statistics": {}, "mcloads": {}}
    raw = read_campaign_record(out_dir, require_record=False)
    return {"statistics": dict(raw.get("statistics", {}) or {}), "mcloads": dict(raw.get("mcloads", {}) or {})}


def _read_items(out_dir: Path) -> pd.DataFrame | None:
    path = out_dir / "items.parquet"
    if not path.exists():
        return None
    df = pd.read_parquet(path)
    key = "name" if "name" in df.columns else ("item" if "item" in df.columns else None)
    return None if key is None else df.rename(columns={key: "name"})


def _auto_pairs(items) -> list[tuple[str, str]]:
    """Pairs of items whose names differ only by a ``:pitch`` / ``:yaw`` suffix (x = pitch)."""
    names = set(items)
    return [(n, n[:-len(":pitch")] + ":yaw") for n in items
            if n.endswith(":pitch") and n[:-len(":pitch")] + ":yaw" in names]


class _ItemWarnings:
    """Per-item warning lists; takes the ``"item j: ..."`` messages of the array functions."""

    def __init__(self, n_items: int):
        self.w: list[list[str]] = [[] for _ in range(n_items)]
        self.general: list[str] = []

    def add(self, messages, prefix: str = "", cols=None):
        for m in messages:
            hit = _ITEM_RE.match(m)
            if hit is None:
                self.general.append(prefix + m)
                continue
            j = int(hit.group(1))
            j = cols[j] if cols is not None else j
            text = prefix + hit.group(2)
            if text not in self.w[j]:
                self.w[j].append(text)

    def joined(self) -> list[str]:
        return ["; ".join(w) for w in self.w]


# --- the four tables -----------------------------------------------------------------------

def _warn_design_exceeded(warn, side, bound, x, design, p, model=None) -> None:
    """Item warning where more cases lie past the design bound than chance allows.

    With N cases about N (1 - p) of them lie beyond the true P-quantile (at N = 2,000 and
    P = 0.99865 the sample maximum does, 93 % of the time), so one case past the bound is
    no evidence against it. More than the binomial 99 % point of Binomial(N, 1 - p) is:
    the bound's distribution model (``model``, default ``design``) then underestimates this
    item's tail. A P/C bound lies above the true P-quantile with probability C, so the
    count past it is at most Binomial(N, 1 - p) in that event: the test holds for every
    parametric bound (normal, lognormal, Gumbel, GEV, Weibull) alike.
    """
    from scipy.stats import binom

    x = np.asarray(x, dtype=float)
    n = np.sum(np.isfinite(x), axis=0)
    with np.errstate(invalid="ignore"):
        past = np.sum(x > bound if side == "max" else x < bound, axis=0)
    limit = binom.ppf(0.99, n, 1.0 - p)
    for j in np.flatnonzero(np.isfinite(bound) & (past > limit)):
        warn.add([f"item {j}: {int(past[j])} of {int(n[j])} cases lie past the design bound "
                  f"({design}) {bound[j]:.4g}, more than the {int(limit[j])} chance allows at "
                  f"P = {p}: the {model or design} model underestimates this tail"], f"{side}: ")


def _tail_screened_choice(f, x, chosen, rule, side, warn) -> np.ndarray:
    """Family per item for the fit-family bound: :func:`choose_fit` over the families whose
    fit passes the tail screen ``F(x_(N))^N >= TAIL_SCREEN_LEVEL`` (``x``: the fitted
    variable, i.e. the maxima or the negated minima); the chosen family where none passes."""
    lim = math.log(TAIL_SCREEN_LEVEL)
    logp = {fam: max_log_probability(r, x) for fam, r in f.items()}
    with np.errstate(invalid="ignore"):
        screened = {fam: dataclasses.replace(r, aic=np.where(logp[fam] < lim, np.nan, r.aic))
                    for fam, r in f.items()}
    fam2, _ = choose_fit(screened, rule=rule)
    fam2 = np.where(fam2 == "", chosen, fam2).astype(object)
    for j in np.flatnonzero((fam2 != chosen) & (chosen != "")):
        warn.add([f"item {j}: the {chosen[j]} fit's tail is too heavy for the observed extreme "
                  f"(P(all {int(f[chosen[j]].n[j])} cases below it) = {math.exp(logp[chosen[j]][j]):.2g} "
                  f"< {TAIL_SCREEN_LEVEL} under the fit); fit-family bound from the {fam2[j]} fit"],
                 f"{side}: ")
    return fam2


def _statistics_table(items, case_ids, X, T, p, c, rule, design, info, warn) -> pd.DataFrame:
    ex = item_extremes(case_ids, X["max"], X["min"], T["max"], T["min"])
    warn.add(ex.warnings)
    out = {"item": list(items), "quantity": info["quantity"], "unit": info["unit"], "n": ex.n,
           "mean_max": ex.mean_max, "std_max": ex.std_max, "skew_max": ex.skew_max,
           "max": ex.max, "max_case": ex.max_case, "t_max": ex.max_time,
           "min": ex.min, "min_case": ex.min_case, "t_min": ex.min_time,
           "mean_min": ex.mean_min, "std_min": ex.std_min, "skew_min": ex.skew_min}
    fits = fit_maxima_minima(X["max"], X["min"], p, FAMILIES)
    for side in SIDES:
        f = fits[side]
        sign = 1.0 if side == "max" else -1.0
        for r in f.values():  # lognormal "where applicable": x <= 0 is not a data problem
            warn.add([m for m in r.warnings if "values <= 0" not in m], f"{side}: ")
        chosen, w = choose_fit(f, rule=rule)
        warn.add(w, f"{side}: ")
        out[f"fit_{side}"] = chosen
        out[f"q_{side}"] = chosen_quantile(f, chosen)
        for fam in FAMILIES:
            for m in FIT_METRICS:
                out[f"{fam}_{m}_{side}"] = getattr(f[fam], m)
        for fam in FAMILIES:  # side min: parameters of the law of -x_min (see FIT_PARAMS_NOTE)
            for pn in PARAM_NAMES[fam]:
                out[f"{fam}_{pn}_{side}"] = f[fam].params[pn]
        x = X[side]
        nb = normal_bound(x, p, c, "upper" if side == "max" else "lower")
        warn.add(nb.warnings, f"{side}: ")
        # lognormal bound on the positive quantity (maxima; negated minima), back in load sign
        with np.errstate(invalid="ignore"):
            lb = lognormal_bound(sign * x, p, c, "upper")
        ob = order_statistic_bound(x, p, c, "upper" if side == "max" else "lower")
        if ob.warnings and side == "max":  # N < 1,705: normal for most campaigns, said once
            warn.general.append(f"order-statistic P{p}/C{c} bound needs N >= "
                                f"{math.ceil(math.log(1 - c) / math.log(p) - 1e-9)} cases; "
                                f"os_bound is NaN for {len(ob.warnings)} item(s)")
        out[f"normal_bound_{side}"] = np.atleast_1d(nb.value)
        out[f"lognormal_bound_{side}"] = sign * np.atleast_1d(lb.value)
        out[f"os_bound_{side}"] = np.atleast_1d(ob.value)
        # the P/C bound of the chosen family (normal and lognormal: the closed forms above),
        # among the families whose fitted tail is not too heavy for the observed extreme
        bound_fam = _tail_screened_choice(f, sign * x, chosen, rule, side, warn)
        fb = np.full(len(items), np.nan)
        fb_method = np.full(len(items), "", dtype=object)
        for fam in FAMILIES:
            sel = bound_fam == fam
            if not sel.any():
                continue
            if fam in FIT_BOUND_FAMILIES:
                b = fitted_family_bound(f[fam], c, select=sel)
                warn.add(b.warnings, f"{side}: ")
                fb[sel] = sign * b.value[sel]
            else:
                fb[sel] = out[f"{fam}_bound_{side}"][sel]
            fb_method[sel] = FIT_BOUND_METHODS[fam]
        out[f"fit_bound_{side}"] = fb
        out[f"fit_bound_method_{side}"] = fb_method
        bounds = {"normal": out[f"normal_bound_{side}"], "lognormal": out[f"lognormal_bound_{side}"],
                  "order-statistic": out[f"os_bound_{side}"], "fit": out[f"q_{side}"]}
        if design in ("auto", "fit-tolerance"):
            fit_ok = np.isfinite(fb)  # no family fitted (e.g. zero variance): the normal bound
            chosen_design = np.where(fit_ok, fb, bounds["normal"])
            method = np.where(fit_ok, fb_method, "normal").astype(object)
            if design == "auto":
                os_ok = np.isfinite(np.asarray(bounds["order-statistic"], dtype=float))
                chosen_design = np.where(os_ok, bounds["order-statistic"], chosen_design)
                method = np.where(os_ok, "order-statistic", method).astype(object)
        else:
            chosen_design = np.asarray(bounds[design], dtype=float)
            method = np.full(len(items), design, dtype=object)
        out[f"design_{side}"] = chosen_design
        out[f"design_method_{side}"] = method.astype(object)
        for name, model in PARAMETRIC_BOUNDS.items():  # parametric bounds: is the model's tail right?
            sel = method == name
            if sel.any():
                b = np.where(sel, np.asarray(chosen_design, dtype=float), np.nan)
                _warn_design_exceeded(warn, side, b, x, name, p, model)
    out["warnings"] = warn.joined()
    return pd.DataFrame(out)


def _ellipse_table(pairs, index, X, info, p_ell, warn_general) -> pd.DataFrame:
    rows = []
    r = ellipse_radius(p_ell)
    for (ix, iy) in pairs:
        missing = [n for n in (ix, iy) if n not in index]
        if missing:
            warn_general.append(f"pair ({ix}, {iy}): item(s) {missing} not in the campaign; skipped")
            continue
        jx, jy = index[ix], index[iy]
        for side in SIDES:
            a, b = X[side][:, jx], X[side][:, jy]
            ok = np.isfinite(a) & np.isfinite(b)
            a, b = a[ok], b[ok]
            n = int(ok.sum())
            row = {"item_x": ix, "item_y": iy, "side": side, "unit_x": info["unit"][jx],
                   "unit_y": info["unit"][jy], "n": n, "probability": p_ell, "radius": r}
            w = []
            if n >= 3:
                mx, my = a.mean(), b.mean()
                S = np.cov(a, b, ddof=1)
            else:
                mx = my = np.nan
                S = np.full((2, 2), np.nan)
                w.append(f"N={n} < 3 complete cases")
            row.update(mean_x=mx, mean_y=my, cov_xx=S[0, 0], cov_xy=S[0, 1], cov_yy=S[1, 1])
            det = S[0, 0] * S[1, 1] - S[0, 1] ** 2
            good = n >= 3 and np.all(np.isfinite(S)) and S[0, 0] > 0 and S[1, 1] > 0 and \
                det > 1e-12 * S[0, 0] * S[1, 1]
            if n >= 3 and not good:
                w.append("singular covariance (zero variance or perfect correlation); no ellipse")
            m = np.array([mx, my])
            for name, cvec in (("xpos", (1, 0)), ("xneg", (-1, 0)), ("ypos", (0, 1)), ("yneg", (0, -1))):
                if good:
                    cc = np.array(cvec, float)
                    v = m + r * (S @ cc) / math.sqrt(float(cc @ S @ cc))
                else:
                    v = (np.nan, np.nan)
                row[f"{name}_x"], row[f"{name}_y"] = v[0], v[1]
            if good:
                A = r * np.linalg.cholesky(S)
                v, norm = max_norm_on_ellipse(m, A)
            else:
                v, norm = (np.nan, np.nan), np.nan
            row.update(maxres_x=v[0], maxres_y=v[1], maxres=float(norm))
            row["warnings"] = "; ".join(w)
            rows.append(row)
    cols = ["item_x", "item_y", "side", "unit_x", "unit_y", "n", "mean_x", "mean_y", "cov_xx", "cov_xy",
            "cov_yy", "probability", "radius", "xpos_x", "xpos_y", "xneg_x", "xneg_y", "ypos_x", "ypos_y",
            "yneg_x", "yneg_y", "maxres_x", "maxres_y", "maxres", "warnings"]
    return pd.DataFrame(rows, columns=cols)


def _sensitivity_table(out_dir: Path, items, case_ids, X, warn_general) -> tuple[pd.DataFrame, dict]:
    cols = ["item", "side", "input", "input_unit", "spearman", "rank"]
    path = out_dir / "manifest.parquet"
    if not path.exists():
        warn_general.append("no manifest.parquet; sensitivity not computed")
        return pd.DataFrame(columns=cols), {}
    from mcloads.inputs.manifest import read_manifest

    man, units = read_manifest(path)
    if "case_id" not in man.columns:
        warn_general.append("manifest has no case_id column; sensitivity not computed")
        return pd.DataFrame(columns=cols), units
    man = man.drop_duplicates("case_id").set_index("case_id").reindex(case_ids)
    num = [k for k in man.columns if pd.api.types.is_numeric_dtype(man[k]) and not pd.api.types.is_bool_dtype(man[k])]
    num += [k for k in man.columns if pd.api.types.is_bool_dtype(man[k])]
    if not num or len(case_ids) < 3:
        warn_general.append("no numeric manifest columns or fewer than 3 cases; sensitivity not computed")
        return pd.DataFrame(columns=cols), units
    inputs = man[num].to_numpy(dtype=float)
    with np.errstate(invalid="ignore"):
        constant = np.nanstd(inputs, axis=0) == 0
    if constant.any():  # declared constants carry no sensitivity: leave them out, say so once
        warn_general.append("sensitivity: constant inputs left out: "
                            + ", ".join(k for k, c in zip(num, constant) if c))
        num = [k for k, c in zip(num, constant) if not c]
        inputs = inputs[:, ~constant]
    if not num:
        return pd.DataFrame(columns=cols), units
    n_in, n_it = len(num), len(items)
    frames = []
    for side in SIDES:
        with np.errstate(invalid="ignore", divide="ignore"):
            rho, w = spearman_matrix(inputs, X[side])
        warn_general.extend(f"sensitivity ({side}): {m}" for m in w if m.startswith("input"))
        key = np.where(np.isfinite(rho), -np.abs(rho), np.inf)
        order = np.argsort(key, axis=0, kind="stable")
        rank = np.empty_like(order)
        np.put_along_axis(rank, order, np.arange(1, n_in + 1)[:, None].repeat(n_it, axis=1), axis=0)
        frames.append(pd.DataFrame({
            "item": np.tile(np.asarray(items, dtype=object), n_in), "side": side,
            "input": np.repeat(np.asarray(num, dtype=object), n_it),
            "input_unit": np.repeat(np.asarray([units.get(k, "") for k in num], dtype=object), n_it),
            "spearman": rho.ravel(), "rank": rank.ravel().astype(np.int64)}))
    df = pd.concat(frames, ignore_index=True)
    df = df.sort_values(["item", "side", "rank"], kind="mergesort").reset_index(drop=True)
    return df[cols], units


def _os_exact_band(xs_sorted, n, m, level):
    """Exact bootstrap percentile band of the order statistic X_(m) (no resampling).

    ``P(X*_(m) <= x_(j)) = P(Binom(n, j/n) >= m)`` (Hutson & Ernst 2000).
    """
    j = np.arange(1, n + 1)
    cdf = sps.binom.sf(m - 1, n, j / n)
    lo = int(np.searchsorted(cdf, (1 - level) / 2))
    hi = int(np.searchsorted(cdf, (1 + level) / 2))
    return xs_sorted[min(lo, n - 1)], xs_sorted[min(hi, n - 1)]


def _convergence_table(items, info, X, p, c, rng, n_boot, level) -> pd.DataFrame:
    """Prefix statistics (every 10 % of the cases) with bootstrap bands.

    Mean, std and the normal bound are bootstrapped by multinomial case weights shared by
    every item (two matrix products per checkpoint); the order-statistic bound's bootstrap
    distribution is computed exactly from the binomial.
    """
    n_cases, n_items = X["max"].shape
    ns = checkpoints(n_cases)
    frames = []
    for side in SIDES:
        x = X[side]
        sign = 1.0 if side == "max" else -1.0
        for n in ns:
            xp = x[:n]
            ok = np.isfinite(xp)
            cnt, mean, std, _ = moments(xp)
            nb = np.atleast_1d(normal_bound(xp, p, c, "upper" if side == "max" else "lower").value)
            ob = np.atleast_1d(order_statistic_bound(xp, p, c, "upper" if side == "max" else "lower").value)
            vals = {"mean": mean, "std": std, "normal_bound": nb, "os_bound": ob}
            lo = {s: np.full(n_items, np.nan) for s in vals}
            hi = {s: np.full(n_items, np.nan) for s in vals}
            if rng is not None and n_boot > 0:
                W = rng.multinomial(n, np.full(n, 1.0 / n), size=n_boot).astype(float)  # (n_boot, n)
                centre = np.where(np.isfinite(mean), mean, 0.0)
                d = np.where(ok, xp - centre, 0.0)
                nb_ = W @ ok.astype(float)
                with np.errstate(invalid="ignore", divide="ignore"):
                    s1 = W @ d
                    s2 = W @ (d * d)
                    bm = s1 / nb_
                    bv = (s2 - nb_ * bm * bm) / (nb_ - 1)
                    bs = np.sqrt(np.maximum(bv, 0.0))
                    bm = np.where(nb_ >= 1, bm + centre, np.nan)
                    bs = np.where(nb_ >= 2, bs, np.nan)
                    k = _factors_for(nb_.astype(int).ravel(), p, c, False).reshape(nb_.shape)
                    bb = np.where(nb_ >= 3, bm + sign * k * bs, np.nan)
                    q = [(1 - level) / 2, (1 + level) / 2]
                    for s, arr in (("mean", bm), ("std", bs), ("normal_bound", bb)):
                        fin = np.isfinite(arr).any(axis=0)
                        if fin.any():
                            lo[s][fin], hi[s][fin] = np.nanquantile(arr[:, fin], q, axis=0)
                fin = np.flatnonzero(np.isfinite(ob))
                if fin.size:
                    srt = np.sort(sign * xp[:, fin], axis=0)
                    for i, jcol in enumerate(fin):
                        nv = int(cnt[jcol])
                        m = order_statistic_rank(nv, p, c)
                        a_, b_ = _os_exact_band(srt[:nv, i], nv, m, level)
                        lo["os_bound"][jcol], hi["os_bound"][jcol] = sorted((sign * a_, sign * b_))
            for s in CONVERGENCE_STATISTICS:
                frames.append(pd.DataFrame({"item": items, "side": side, "unit": info["unit"], "n": int(n),
                                            "statistic": s, "value": vals[s], "lo": lo[s], "hi": hi[s]}))
    cols = ["item", "side", "unit", "n", "statistic", "value", "lo", "hi"]
    if not frames:
        return pd.DataFrame(columns=cols)
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values(["item", "side", "statistic", "n"], kind="mergesort").reset_index(drop=True)[cols]


# --- entry points --------------------------------------------------------------------------

def compute_campaign_statistics(out_dir, p: float | None = None, confidence: float | None = None,
                                pairs=None, write: bool = True, *, rule: str = "parsimony",
                                design: str | None = None, ellipse_probability: float | None = None,
                                n_boot: int = 200, level: float = BOOTSTRAP_LEVEL) -> dict[str, pd.DataFrame]:
    """Campaign statistics of ``out_dir``; returns and (by default) writes the four tables.

    Parameters
    ----------
    out_dir : str or Path
        Campaign directory (complete or partial).
    p, confidence : float, optional
        Content and confidence of the tolerance bounds; default from ``[statistics]`` of
        ``campaign.toml``, else 0.99865 / 0.90.
    pairs : list of (str, str), optional
        Item pairs for ellipses; default ``[statistics] pairs``, else automatic
        ``NAME:pitch`` / ``NAME:yaw`` pairs.
    write : bool
        Write ``statistics.parquet``, ``ellipses.parquet``, ``sensitivity.parquet`` and
        ``convergence.parquet`` into ``out_dir`` (atomically).
    rule : {"parsimony", "aic"}
        Family choice, see :func:`mcloads.campaign.statistics.fits.choose_fit`.
    design : {"auto", "normal", "lognormal", "order-statistic", "fit", "fit-tolerance"}, optional
        Which bound is copied to ``design_max`` / ``design_min``; default ``[statistics]
        design`` of ``campaign.toml``, else ``"auto"`` (order-statistic where N allows it,
        else the chosen fit family's P/C bound, see :data:`DESIGN_METHODS`).
        ``design_method_max`` / ``_min`` say which one each item got.
    ellipse_probability : float, optional
        Probability held by the ellipses (default 0.9973, r = 3.44, S66).
    n_boot : int
        Bootstrap resamples for the convergence bands (0: no bands).
    level : float
        Two-sided level of the bootstrap bands.

    Returns
    -------
    dict
        ``{"statistics", "ellipses", "sensitivity", "convergence"}`` DataFrames, plus
        ``"warnings"``: a one-column DataFrame of campaign-level messages.
    """
    from mcloads.models.blas import blas_threads

    with blas_threads(1):  # Spearman and bootstrap products: bits independent of the threads
        return _compute_campaign_statistics(out_dir, p, confidence, pairs, write, rule=rule,
                                            design=design, ellipse_probability=ellipse_probability,
                                            n_boot=n_boot, level=level)


def _compute_campaign_statistics(out_dir, p: float | None = None, confidence: float | None = None,
                                 pairs=None, write: bool = True, *, rule: str = "parsimony",
                                 design: str | None = None, ellipse_probability: float | None = None,
                                 n_boot: int = 200, level: float = BOOTSTRAP_LEVEL) -> dict[str, pd.DataFrame]:
    from mcloads.campaign.store import CampaignStore, write_table

    out_dir = Path(out_dir)
    store = CampaignStore(out_dir)
    cfg = read_campaign_config(out_dir)
    scfg, rec = cfg["statistics"], cfg["mcloads"]
    design = design if design is not None else scfg.get("design", "auto")
    if design not in DESIGN_METHODS:
        raise ValueError(f"design = {design!r}: expected one of {list(DESIGN_METHODS)}")
    p = float(p if p is not None else scfg.get("probability", P_DEFAULT))
    c = float(confidence if confidence is not None else scfg.get("confidence", CONFIDENCE_DEFAULT))
    p_ell = float(ellipse_probability if ellipse_probability is not None else P_ELLIPSE_DEFAULT)
    general: list[str] = []

    ext = store.read_extrema()
    dup = ext.duplicated(["case_id", "item"], keep="first")
    if dup.any():
        general.append(f"{int(dup.sum())} duplicate (case_id, item) extrema rows ignored (first kept)")
        ext = ext[~dup]
    meta_items = _read_items(out_dir)
    present = sorted(ext["item"].unique()) if len(ext) else []
    if meta_items is not None:
        order = [n for n in meta_items["name"] if n in set(present)]
        items = order + [n for n in present if n not in set(order)]
    else:
        items = present
    if len(ext):
        wide = ext.pivot(index="case_id", columns="item", values=["max", "min", "t_max", "t_min"]).sort_index()
        case_ids = wide.index.to_numpy()
        get = lambda col: wide[col].reindex(columns=items).to_numpy(dtype=float)  # noqa: E731
        X = {"max": get("max"), "min": get("min")}
        T = {"max": get("t_max"), "min": get("t_min")}
    else:
        general.append("no completed batches: nothing to do")
        case_ids = np.array([], dtype=np.int64)
        X = {s: np.empty((0, 0)) for s in SIDES}
        T = dict(X)
    n_items = len(items)
    # item metadata
    units_ext = store.extrema_units() or {}
    info = {"quantity": np.full(n_items, np.nan, dtype=object), "unit": np.full(n_items, np.nan, dtype=object)}
    if meta_items is not None:
        md = meta_items.drop_duplicates("name").set_index("name")
        for key in ("quantity", "unit"):
            if key in md.columns:
                info[key] = md[key].reindex(items).to_numpy(dtype=object)
    for j, name in enumerate(items):
        if (info["unit"][j] is None or (isinstance(info["unit"][j], float) and math.isnan(info["unit"][j]))) \
                and isinstance(units_ext.get(name), str):
            info["unit"][j] = units_ext[name]

    warn = _ItemWarnings(n_items)
    warn.general = general
    if n_items and len(case_ids):
        stats_df = _statistics_table(items, case_ids, X, T, p, c, rule, design, info, warn)
    else:
        stats_df = pd.DataFrame(columns=statistics_columns())
    stats_df = stats_df[statistics_columns()]

    if pairs is None:
        raw_pairs = scfg.get("pairs") or []
        pairs = [tuple(pr) for pr in raw_pairs] if raw_pairs else _auto_pairs(items)
    index = {n: j for j, n in enumerate(items)}
    ell_df = _ellipse_table([tuple(pr) for pr in pairs], index, X, info, p_ell, general)
    sens_df, _ = _sensitivity_table(out_dir, items, case_ids, X, general) if n_items else \
        (pd.DataFrame(columns=["item", "side", "input", "input_unit", "spearman", "rank"]), {})
    seed = rec.get("seed")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) if seed is not None else 0, _SEED_TAG]))
    if seed is None:
        general.append("no [mcloads] seed in campaign.toml; bootstrap seeded with 0")
    conv_df = _convergence_table(items, info, X, p, c, rng, n_boot, level) if n_items else \
        _convergence_table([], info, {s: np.empty((0, 0)) for s in SIDES}, p, c, None, 0, level)

    common = {"probability": p, "confidence": c, "n_cases": int(len(case_ids)),
              "case_id_range": [int(case_ids.min()), int(case_ids.max())] if len(case_ids) else [],
              "completed_batches": sorted(store.completed_batches()), "campaign_seed": seed,
              "config_hash": rec.get("config_hash"), "warnings": general}
    param_units = {f"{fam}_{pn}_{side}": _param_unit(fam, pn) for side in SIDES for fam in FAMILIES
                   for pn in PARAM_NAMES[fam]}
    load_cols = [k for k in statistics_columns() if k not in
                 ("item", "quantity", "unit", "n", "max_case", "min_case", "t_max", "t_min", "warnings",
                  "fit_max", "fit_min", "skew_max", "skew_min") and not re.search(r"_(aic|ad|ppcc)_|_method_", k)
                 and k not in param_units]
    out = {"statistics": stats_df, "ellipses": ell_df, "sensitivity": sens_df, "convergence": conv_df,
           "warnings": pd.DataFrame({"warning": general})}
    if write:
        units_meta = {k: "unit column (per item)" for k in load_cols}
        units_meta.update({"t_max": "s", "t_min": "s", "n": "-", "skew_max": "-", "skew_min": "-"})
        units_meta.update({k: "-" for k in statistics_columns() if re.search(r"_(aic|ad|ppcc)_|_method_", k)})
        units_meta.update(param_units)
        write_table(stats_df, out_dir / "statistics.parquet",
                    {**common, "units": units_meta, "rule": rule, "design": design,
                     "families": list(FAMILIES), "fit_parameters": FIT_PARAMS_NOTE,
                     "fit_parameter_names": {fam: list(PARAM_NAMES[fam]) for fam in FAMILIES}})
        write_table(ell_df, out_dir / "ellipses.parquet",
                    {**common, "units": {"mean_x": "unit_x", "mean_y": "unit_y", "cov_xx": "unit_x^2",
                                         "cov_xy": "unit_x*unit_y", "cov_yy": "unit_y^2", "radius": "-",
                                         "probability": "-", "*_x": "unit_x", "*_y": "unit_y",
                                         "maxres": "unit_x (= unit_y)"},
                     "ellipse_probability": p_ell, "scatter": "per-case max (side max) / min (side min) columns"})
        write_table(sens_df, out_dir / "sensitivity.parquet",
                    {**common, "units": {"spearman": "-", "rank": "-"}, "method": "spearman"})
        write_table(conv_df, out_dir / "convergence.parquet",
                    {**common, "units": {"value": "unit column", "lo": "unit column", "hi": "unit column",
                                         "n": "-"}, "n_boot": n_boot, "level": level,
                     "bootstrap_seed": [int(seed) if seed is not None else 0, _SEED_TAG]})
    return out


def statistics_columns() -> list[str]:
    """Exact column order of ``statistics.parquet``."""
    cols = ["item", "quantity", "unit", "n", "mean_max", "std_max", "skew_max", "max", "max_case", "t_max",
            "min", "min_case", "t_min", "mean_min", "std_min", "skew_min"]
    for side in SIDES:
        cols += [f"fit_{side}", f"q_{side}"]
        cols += [f"{fam}_{m}_{side}" for fam in FAMILIES for m in FIT_METRICS]
        cols += [f"{fam}_{pn}_{side}" for fam in FAMILIES for pn in PARAM_NAMES[fam]]
        cols += [f"normal_bound_{side}", f"lognormal_bound_{side}", f"os_bound_{side}", f"fit_bound_{side}",
                 f"fit_bound_method_{side}", f"design_{side}", f"design_method_{side}"]
    return cols + ["warnings"]


def summary_lines(stats: dict, top: int = 5) -> list[str]:
    """Short text for the CLI: case count, warnings, and the governing items per quantity."""
    df = stats["statistics"]
    if df is None or df.empty:
        return ["mcloads stats: no completed cases"]
    n = int(np.nanmax(df["n"].to_numpy(dtype=float))) if len(df) else 0
    n_warn = int((df["warnings"].astype(str) != "").sum())
    out = [f"mcloads stats: {len(df)} items over up to {n} cases; {n_warn} item(s) with warnings"]
    mag = np.fmax(np.abs(df["design_max"].to_numpy(dtype=float)), np.abs(df["design_min"].to_numpy(dtype=float)))
    d = df.assign(_mag=mag)
    groups = d.groupby(d["quantity"].fillna("-").astype(str), sort=True)
    for q, g in groups:
        g = g[np.isfinite(g["_mag"])].sort_values("_mag", ascending=False, kind="mergesort").head(top)
        if g.empty:
            continue
        label = q if q != "-" else "items"
        out.append(f"  governing {label} (design bound):")
        for _, r in g.iterrows():
            side = "max" if abs(r["design_max"]) >= abs(np.nan_to_num(r["design_min"])) else "min"
            unit = r["unit"] if isinstance(r["unit"], str) else ""
            out.append(f"    {r['item']}: {r[f'design_{side}']:.4g} {unit} ({side}, fit {r[f'fit_{side}'] or '-'}, "
                       f"bound {r[f'design_method_{side}']}, "
                       f"case {r[f'{side}_case']} reached {r[side]:.4g})")
    for w in stats.get("warnings", pd.DataFrame({"warning": []}))["warning"]:
        out.append(f"  warning: {w}")
    return out
