"""Campaign statistics over a campaign directory (the layer behind ``mcloads stats DIR``).

Reads ``DIR`` through :class:`mcloads.campaign.store.CampaignStore` (only complete batches
count, so a still-running campaign works), arranges the per-case extrema in **case-id
order** (never completion order) and writes four tables atomically:

``statistics.parquet``   one row per item: moments, extremes, fits, bounds, design values
``ellipses.parquet``     per item pair and side: mean, covariance, ellipse design points
``envelopes.parquet``    per directional family and direction: time-consistent design envelope
``sensitivity.parquet``  Spearman rho of every numeric manifest column vs every item
``convergence.parquet``  statistics on case-id prefixes with bootstrap bands

Bad data never fails the step: an item with NaN extrema, N < 3 or zero variance gets NaN
statistics and a message in its ``warnings``. Column definitions: ``docs/statistics.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import re
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats as sps

from .bivariate import P_ELLIPSE_DEFAULT, ellipse_radius, max_norm_on_ellipse
from .convergence import checkpoints
from .extrema import item_extremes
from .design import N_FIT_MIN, _beyond, design_values, screen_design
from .folding import ZERO_RTOL, fold_items
from .fits import FAMILIES, PARAM_NAMES, choose_fit, chosen_quantile, fit_maxima_minima, max_log_probability
from .sensitivity import DRIVER_PREFIX, categorical_matrix, driver_dimension, share_rank, spearman_matrix
from .tolerance import (CONFIDENCE_DEFAULT, FIT_BOUND_FAMILIES, FIT_BOUND_METHODS, P_DEFAULT, _factors_for,
                        fitted_family_bound, lognormal_bound, normal_bound, order_statistic_bound,
                        order_statistic_rank)
from ..store import FILES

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
    from ..store import read_campaign_record  # one reader: clear errors for a bad record

    path = Path(out_dir) / FILES["record"]
    if not path.exists():
        return {"statistics": {}, "mcloads": {}}
    raw = read_campaign_record(out_dir, require_record=False)
    return {"statistics": dict(raw.get("statistics", {}) or {}), "mcloads": dict(raw.get("mcloads", {}) or {})}


def _read_items(out_dir: Path) -> pd.DataFrame | None:
    path = out_dir / FILES["items"]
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
        dr = design_values(X[side], side, p, c)  # the design rule (design.py)
        q = chosen_quantile(f, chosen)
        qfar = _beyond(q, X[side], side)  # the point quantile follows the 10x screen
        warn.add([f"item {j}: the {chosen[j]} P{p} quantile lies > 10x the observed excursion from "
                  "the mean; q not reported (NaN)" for j in np.flatnonzero(qfar)], f"{side}: ")
        q = np.where(qfar, np.nan, q)
        pars = chosen  # the parsimony choice: the fit_bound_* family below
        if design == "auto":  # fit_ / q_ = the family behind the design value (where fitted)
            by_rule = dr.family != ""
            chosen = np.where(by_rule, dr.family, chosen).astype(object)
            q = np.where(by_rule, dr.quantile, q)
        out[f"fit_{side}"] = chosen
        out[f"q_{side}"] = q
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
        fb_warn = warn if design == "fit-tolerance" else _ItemWarnings(len(items))  # else informative only
        bound_fam = _tail_screened_choice(f, sign * x, pars, rule, side, fb_warn)
        fb = np.full(len(items), np.nan)
        fb_method = np.full(len(items), "", dtype=object)
        for fam in FAMILIES:
            sel = bound_fam == fam
            if not sel.any():
                continue
            if fam in FIT_BOUND_FAMILIES:
                b = fitted_family_bound(f[fam], c, select=sel)
                fb_warn.add(b.warnings, f"{side}: ")
                fb[sel] = sign * b.value[sel]
            else:
                fb[sel] = out[f"{fam}_bound_{side}"][sel]
            fb_method[sel] = FIT_BOUND_METHODS[fam]
        out[f"fit_bound_{side}"] = fb
        out[f"fit_bound_method_{side}"] = fb_method
        bounds = {"normal": out[f"normal_bound_{side}"], "lognormal": out[f"lognormal_bound_{side}"],
                  "order-statistic": out[f"os_bound_{side}"], "fit": out[f"q_{side}"]}
        if design == "auto":
            chosen_design, method, basis, flag = dr.value, dr.method, dr.basis, dr.flag
            raw, raw_method = dr.bound, dr.bound_method
            small = [m for m in dr.warnings if "small-n rule" in m]
            warn.add([m for m in dr.warnings if "small-n rule" not in m], f"{side}: ")
            if small and side == "max":  # one campaign message, not one per item (the basis says it)
                warn.general.append(
                    f"{len(small)} item(s) have fewer than {N_FIT_MIN} cases: their design value is the "
                    "small-n rule, the normal tolerance bound mean + k s (design_basis small-n), not a "
                    f"P{p}/C{c} bound for skewed items; run >= {N_FIT_MIN} cases for the fitted rule")
        else:  # explicit user choice: that bound, floored at the observed extreme, flagged
            if design == "fit-tolerance":
                fit_ok = np.isfinite(fb)  # no family fitted (e.g. zero variance): the normal bound
                raw = np.where(fit_ok, fb, bounds["normal"])
                raw_method = np.where(fit_ok, fb_method, "normal").astype(object)
            else:
                raw = np.asarray(bounds[design], dtype=float)
                raw_method = np.full(len(items), design, dtype=object)
            basis = np.where(np.isfinite(raw), "order-statistic" if design == "order-statistic"
                             else "fitted", "none").astype(object)
            chosen_design, method, basis, flag, w = screen_design(raw, x, side, raw_method, basis)
            warn.add(w, f"{side}: ")
        out[f"design_{side}"] = np.asarray(chosen_design, dtype=float)
        out[f"design_method_{side}"] = np.asarray(method, dtype=object)
        out[f"design_basis_{side}"] = np.asarray(basis, dtype=object)
        out[f"design_flag_{side}"] = np.asarray(flag, dtype=object)
        for name, model in PARAMETRIC_BOUNDS.items():  # parametric bounds: is the model's tail right?
            sel = raw_method == name  # the bound before the observed-extreme floor
            if sel.any():
                b = np.where(sel, np.asarray(raw, dtype=float), np.nan)
                _warn_design_exceeded(warn, side, b, x, name, p, model)
    _raise_resultants(out, items, info, warn)
    out["warnings"] = warn.joined()
    return pd.DataFrame(out)


def _raise_resultants(out, items, info, warn) -> None:
    """A resultant magnitude (``info["components"]``: ";"-joined item names) is >= |component|
    at every instant, so its ``design_max`` is raised to at least max over its components of
    max(|design_max|, |design_min|) (basis and method ``"component"``). Components not among
    ``items`` (e.g. folded zero or duplicate items) are skipped."""
    comps = info.get("components")
    if comps is None:
        return
    index = {n: j for j, n in enumerate(items)}
    d_max, d_min = out["design_max"], out["design_min"]
    for j, spec in enumerate(comps):
        names = [c for c in spec.split(";") if c] if isinstance(spec, str) else []
        found = [c for c in names if c in index]
        if not found:
            continue
        cj = [index[c] for c in found]
        per = np.fmax(np.abs(d_max[cj]), np.abs(d_min[cj]))
        if not np.isfinite(per).any():
            continue
        need = float(np.nanmax(per))
        if not d_max[j] >= need:
            warn.add([f"item {j}: resultant design value raised from {d_max[j]:.4g} to the design value "
                      f"{need:.4g} of its component {found[int(np.nanargmax(per))]}"], "max: ")
            d_max[j] = need
            out["design_method_max"][j] = "component"
            out["design_basis_max"][j] = "component"
            if {"mean_max", "max", "design_flag_max"} <= set(out) and \
                    abs(need - out["mean_max"][j]) > 10 * abs(out["max"][j] - out["mean_max"][j]):  # design.py
                f = out["design_flag_max"][j]
                out["design_flag_max"][j] = "beyond-10x" if not f else (f if "beyond-10x" in f else f + ";beyond-10x")
                warn.add([f"item {j}: raised resultant design value {need:.4g} lies > 10x the observed "
                          "excursion from the mean (flag beyond-10x): its component's design value is "
                          "far beyond this item's observed range"], "max: ")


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


def _envelope_table(stats_df, meta_items, warn_general) -> pd.DataFrame:
    """``envelopes.parquet``: time-consistent design envelopes of the directional peak items.

    One row per (family, direction): the items ``BASE:dirDDD`` (per-case max over time of
    ``pitch(t) cos theta + yaw(t) sin theta``; family and theta from items.parquet
    ``direction_deg`` where present, else the name). Support values: the 1-D design values
    ``design_max`` of the directional items (raised to the observed extreme ``max`` where
    lower, with a warning), giving the design envelope and its design points
    (:func:`directional.envelope`); the observed maxima give the observed envelope. Pure
    function of the statistics table (case-id order already applied there).
    """
    from .directional import directional_families, envelope

    cols = ["base", "interface", "quantity", "unit", "direction_deg", "item", "n", "observed", "observed_case",
            "observed_time", "design", "design_basis", "point_x", "point_y", "point_projection",
            "observed_point_x", "observed_point_y", "envelope_resultant", "observed_envelope_resultant",
            "resultant_design", "resultant_observed", "warnings"]
    if stats_df is None or not len(stats_df):
        return pd.DataFrame(columns=cols)
    st = stats_df.drop_duplicates("item").set_index("item")
    md = meta_items.drop_duplicates("name").set_index("name") if meta_items is not None else None
    dd = None
    if md is not None and "direction_deg" in md.columns:
        dd = pd.to_numeric(md["direction_deg"].reindex(st.index), errors="coerce").to_numpy(float)
    fams = directional_families(list(st.index), dd)

    def get(name, col, default=np.nan):
        return st.at[name, col] if (name in st.index and col in st.columns) else default

    def text(v) -> str:
        return v if isinstance(v, str) else ""

    rows = []
    for fam in fams:
        K = len(fam.items)
        obs = np.array([float(get(n, "max")) for n in fam.items])
        des = np.array([float(get(n, "design_max")) for n in fam.items])
        w = [[] for _ in range(K)]
        h = des.copy()
        for k, n in enumerate(fam.items):
            zero = get(n, "zero", False)
            if isinstance(zero, (bool, np.bool_)) and bool(zero) and np.isfinite(obs[k]):
                h[k] = obs[k]
                w[k].append("numerically-zero item: envelope uses the observed extreme")
            elif np.isfinite(h[k]) and np.isfinite(obs[k]) and h[k] < obs[k]:
                w[k].append(f"design value {h[k]:.6g} below the observed extreme {obs[k]:.6g}; "
                            "envelope uses the observed extreme")
                h[k] = obs[k]
            elif not np.isfinite(h[k]):
                w[k].append("no 1-D design value")
        units = {text(get(n, "unit")) for n in fam.items}
        unit = sorted(units)[0] if len(units) == 1 else ";".join(sorted(units))
        fam_w = [] if len(units) == 1 else [f"mixed units {sorted(units)}: envelope meaningless"]
        env, oenv = envelope(fam.theta_deg, h), envelope(fam.theta_deg, obs)
        for prefix, e in (("", env), ("observed: ", oenv)):
            for m in e.warnings:
                hit = re.match(r"^direction (\d+): (.*)$", m)
                if hit:
                    w[int(hit.group(1))].append(prefix + hit.group(2))
                else:
                    fam_w.append(prefix + m)
        quantity = text(get(fam.items[0], "quantity"))
        if not quantity:
            quantity = {"M": "moment", "V": "shear"}.get(fam.base.split("_", 1)[0], "")
        iface = ""
        if md is not None and "interface" in md.columns:
            for n in fam.items + [fam.base + ":pitch"]:
                if n in md.index and text(md.at[n, "interface"]):
                    iface = md.at[n, "interface"]
                    break
        res = fam.base + ":res"
        for k, n in enumerate(fam.items):
            rows.append({"base": fam.base, "interface": iface, "quantity": quantity, "unit": unit,
                         "direction_deg": float(fam.theta_deg[k]), "item": n, "n": get(n, "n"),
                         "observed": obs[k], "observed_case": get(n, "max_case"),
                         "observed_time": float(get(n, "t_max")), "design": des[k],
                         "design_basis": text(get(n, "design_basis_max", "")),
                         "point_x": env.points[k, 0], "point_y": env.points[k, 1],
                         "point_projection": env.projection[k],
                         "observed_point_x": oenv.points[k, 0], "observed_point_y": oenv.points[k, 1],
                         "envelope_resultant": env.max_norm, "observed_envelope_resultant": oenv.max_norm,
                         "resultant_design": float(get(res, "design_max")),
                         "resultant_observed": float(get(res, "max")),
                         "warnings": "; ".join(fam_w + w[k])})
    if fams:
        n_bad = sum(1 for r in rows if not np.isfinite(r["point_x"]))
        if n_bad:
            warn_general.append(f"envelopes: {n_bad} direction(s) without a design point (see envelopes.parquet)")
    return pd.DataFrame(rows, columns=cols)


SENSITIVITY_COLUMNS = ["item", "side", "input", "input_unit", "kind", "spearman", "eta2", "kruskal_p", "share",
                       "rank"]
"""Exact column order of ``sensitivity.parquet`` (docs/statistics.md, Sensitivity)."""


def _manifest_inputs(out_dir: Path, case_ids, warn_general):
    """The manifest aligned to ``case_ids`` (None if unusable) and its units."""
    path = out_dir / FILES["manifest"]
    if not path.exists():
        warn_general.append("no manifest.parquet; sensitivity not computed")
        return None, {}
    from mcloads.inputs.manifest import read_manifest

    man, units = read_manifest(path)
    if "case_id" not in man.columns:
        warn_general.append("manifest has no case_id column; sensitivity not computed")
        return None, units
    return man.drop_duplicates("case_id").set_index("case_id").reindex(case_ids), units


def _categorical_values(col: pd.Series) -> np.ndarray:
    """Labels of a categorical column as an object array, None where missing."""
    v = col.astype(object).to_numpy()
    return np.array([None if pd.isna(x) else str(x) for x in v], dtype=object)


def _curve_pairs(out_dir: Path, man: pd.DataFrame) -> dict:
    """Derived categorical inputs: the unordered pair of library curves drawn by two engines
    of the same kind (same curve library in campaign.toml), ``curve_pair:<a>|<b>`` ->
    labels like ``"booster_a|booster_c"`` (None where either is missing)."""
    pat = re.compile(r"^engines\.([^.]+)\.buildup\.curve$")
    engines = [(m.group(1), k) for k in man.columns if (m := pat.match(k))]
    if len(engines) < 2:
        return {}
    try:
        from ..store import read_campaign_record

        rec = read_campaign_record(out_dir, require_record=False).get("engines", {}) or {}
    except Exception:  # no or bad record: every curve engine counts as the same kind
        rec = {}

    def library(name):
        b = (rec.get(name) or {}).get("buildup") if isinstance(rec.get(name), dict) else None
        return str(b.get("library", "default")) if isinstance(b, dict) else "default"

    out = {}
    for i, (a, ka) in enumerate(engines):
        for b, kb in engines[i + 1:]:
            if library(a) != library(b):
                continue
            va, vb = _categorical_values(man[ka]), _categorical_values(man[kb])
            out[f"curve_pair:{a}|{b}"] = np.array(
                [None if x is None or y is None else "|".join(sorted((x, y))) for x, y in zip(va, vb)],
                dtype=object)
    return out


def _unit_system_name(out_dir: Path) -> str | None:
    try:
        from ..store import read_campaign_record

        name = read_campaign_record(out_dir, require_record=False).get("units")
    except Exception:
        name = None
    if name is None and (out_dir / FILES["items"]).exists():
        from mcloads.campaign.store import read_metadata

        name = read_metadata(out_dir / FILES["items"]).get("units")
    return name if isinstance(name, str) else None


def _driver_inputs(out_dir: Path, case_ids, warn_general) -> tuple[list, np.ndarray, list]:
    """Derived drivers from the events table (``driver:<name>`` rows, value in ``time``),
    aligned to ``case_ids``: names, values (n_cases, n_drivers) and units (from
    :data:`sensitivity.DRIVER_DIMENSIONS` in the campaign's unit system)."""
    from mcloads.campaign.store import CampaignStore
    from mcloads.models.units import get_system

    ev = CampaignStore(out_dir).read_events()
    if not len(ev):
        return [], np.empty((len(case_ids), 0)), []
    ev = ev[ev["event"].astype(str).str.startswith(DRIVER_PREFIX)]
    if not len(ev):
        return [], np.empty((len(case_ids), 0)), []
    ev = ev.drop_duplicates(["case_id", "event"], keep="first")
    wide = ev.pivot(index="case_id", columns="event", values="time").reindex(case_ids)
    names = sorted(wide.columns)
    sysname = _unit_system_name(out_dir)
    try:
        system = get_system(sysname) if sysname else None
    except Exception:
        system = None
    units = []
    for n in names:
        dim = driver_dimension(n)
        if dim == "-":
            units.append("-")
        elif dim is not None and system is not None:
            units.append(system.label(dim))
        else:
            units.append("")
            warn_general.append(f"sensitivity: unit of derived driver {n} unknown")
    return names, wide[names].to_numpy(dtype=float), units


def _input_named(message: str, names) -> str:
    """``"input 3: ..."`` -> ``"<name of input 3>: ..."``."""
    m = re.match(r"input (\d+):", message)
    return names[int(m.group(1))] + message[m.end() - 1:] if m else message


def _driver_groups(values: np.ndarray):
    """Derived-driver columns grouped by the cases where they are defined: ``(columns,
    row mask)`` (one group when every driver is defined in every case)."""
    ok = np.isfinite(values)
    groups: dict = {}
    for i in range(values.shape[1]):
        groups.setdefault(ok[:, i].tobytes(), []).append(i)
    return [(idx, ok[:, idx[0]]) for idx in groups.values()]


def _sensitivity_table(out_dir: Path, items, case_ids, X, warn_general) -> tuple[pd.DataFrame, dict]:
    """Long sensitivity table: every numeric, categorical and derived input vs every item.

    Numeric manifest columns: Spearman rho; categorical (string and boolean) columns and the
    derived curve pairs (:func:`_curve_pairs`): eta^2 and the Kruskal-Wallis p
    (:func:`sensitivity.categorical_matrix`); derived drivers (``driver:*`` events):
    Spearman rho, each on the cases where it is defined. ``share``: rho^2 (numeric,
    derived) or eta^2 (categorical); ``rank`` 1 = largest share per (item, side).
    """
    cols = SENSITIVITY_COLUMNS
    man, units = _manifest_inputs(out_dir, case_ids, warn_general)
    if man is None:
        return pd.DataFrame(columns=cols), units
    if len(case_ids) < 3:
        warn_general.append("fewer than 3 cases; sensitivity not computed")
        return pd.DataFrame(columns=cols), units
    num = [k for k in man.columns if pd.api.types.is_numeric_dtype(man[k]) and not pd.api.types.is_bool_dtype(man[k])]
    cat = {k: _categorical_values(man[k]) for k in man.columns if k not in num}
    cat.update(_curve_pairs(out_dir, man))
    inputs = man[num].to_numpy(dtype=float)
    with np.errstate(invalid="ignore"):
        constant = np.nanstd(inputs, axis=0) == 0 if num else np.zeros(0, bool)
    const_names = [k for k, c in zip(num, constant) if c]
    const_names += [k for k, v in cat.items() if len({x for x in v if x is not None}) < 2]
    if const_names:  # declared constants carry no sensitivity: leave them out, say so once
        warn_general.append("sensitivity: constant inputs left out: " + ", ".join(const_names))
    num = [k for k, c in zip(num, constant) if not c]
    inputs = inputs[:, ~constant] if len(constant) else inputs
    cat = {k: v for k, v in cat.items() if k not in set(const_names)}
    drv, drv_values, drv_units = _driver_inputs(out_dir, case_ids, warn_general)
    names = num + list(cat) + drv
    if not names:
        warn_general.append("no usable inputs; sensitivity not computed")
        return pd.DataFrame(columns=cols), units
    kinds = ["numeric"] * len(num) + ["categorical"] * len(cat) + ["derived"] * len(drv)
    in_units = [units.get(k, "") for k in num] + [units.get(k, "-") or "-" for k in cat] + drv_units
    cat_values = np.column_stack(list(cat.values())) if cat else np.empty((len(case_ids), 0), dtype=object)
    n_in, n_it = len(names), len(items)
    frames = []
    for side in SIDES:
        rho = np.full((n_in, n_it), np.nan)
        eta2, kp = np.full_like(rho, np.nan), np.full_like(rho, np.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            if num:
                rho[:len(num)], w = spearman_matrix(inputs, X[side])
                warn_general.extend(f"sensitivity ({side}): {m}" for m in w if m.startswith("input"))
            if cat:
                e, pk, w = categorical_matrix(cat_values, X[side])
                eta2[len(num):len(num) + len(cat)], kp[len(num):len(num) + len(cat)] = e, pk
                warn_general.extend(f"sensitivity ({side}): {_input_named(m, list(cat))}" for m in w)
            for idx, ok in _driver_groups(drv_values):  # drivers on the cases where they are defined
                good = [i for i in idx if ok.sum() >= 3 and np.nanstd(drv_values[ok, i]) > 0]
                if side == SIDES[0]:
                    warn_general.extend(f"sensitivity: derived driver {drv[i]} constant or on < 3 cases"
                                        for i in idx if i not in good)
                if good:
                    rho[[len(num) + len(cat) + i for i in good]] = spearman_matrix(
                        drv_values[np.ix_(ok, good)], X[side][ok])[0]
        share = np.where(np.array(kinds)[:, None] == "categorical", eta2, rho * rho)
        rank = share_rank(share)
        frames.append(pd.DataFrame({
            "item": np.tile(np.asarray(items, dtype=object), n_in), "side": side,
            "input": np.repeat(np.asarray(names, dtype=object), n_it),
            "input_unit": np.repeat(np.asarray(in_units, dtype=object), n_it),
            "kind": np.repeat(np.asarray(kinds, dtype=object), n_it),
            "spearman": rho.ravel(), "eta2": eta2.ravel(), "kruskal_p": kp.ravel(), "share": share.ravel(),
            "rank": rank.ravel().astype(np.int64)}))
    df = pd.concat(frames, ignore_index=True)
    df = df.sort_values(["item", "side", "rank"], kind="mergesort").reset_index(drop=True)
    return df[cols], units


def _band_quantiles(arr: np.ndarray, q) -> np.ndarray:
    """``np.nanquantile(arr, q, axis=0)``, same values: the columns without NaN in one
    vectorised ``np.quantile`` (nanquantile takes a per-column Python path for all of them:
    21 of 30 s of the statistics of a 16-case, 1,502-item campaign)."""
    out = np.full((len(q), arr.shape[1]), np.nan)
    full = np.isfinite(arr).all(axis=0)
    if full.any():
        out[:, full] = np.quantile(arr[:, full], q, axis=0)
    if (~full).any():
        with np.errstate(invalid="ignore"):
            out[:, ~full] = np.nanquantile(arr[:, ~full], q, axis=0)
    return out


def _os_exact_band(xs_sorted, n, m, level):
    """Exact bootstrap percentile band of the order statistic X_(m) (no resampling).

    ``P(X*_(m) <= x_(j)) = P(Binom(n, j/n) >= m)`` (Hutson & Ernst 2000).
    """
    lo, hi = _os_band_ranks(int(n), int(m), float(level))
    return xs_sorted[lo], xs_sorted[hi]


@functools.lru_cache(maxsize=256)
def _os_band_ranks(n: int, m: int, level: float) -> tuple[int, int]:
    """The 0-based ranks of :func:`_os_exact_band`'s band: a function of (n, m, level)
    only, so computed once per checkpoint for every item with n valid cases (the binomial
    sf over n points was 60 % of the convergence table of a 20,000-case campaign)."""
    j = np.arange(1, n + 1)
    cdf = sps.binom.sf(m - 1, n, j / n)
    lo = int(np.searchsorted(cdf, (1 - level) / 2))
    hi = int(np.searchsorted(cdf, (1 + level) / 2))
    return min(lo, n - 1), min(hi, n - 1)


DESIGN_BOOT = 40
"""Bootstrap resamples of the design rule per checkpoint (``statistic = "design"`` rows of
convergence.parquet); cost measured in docs/statistics.md (Convergence)."""
CONVERGENCE_COLUMNS = ["item", "side", "unit", "n", "statistic", "value", "lo", "hi", "basis", "family"]
"""Exact column order of ``convergence.parquet``."""


def _design_items(items, meta_items, stats_df) -> list[int]:
    """Indices of the items whose design value convergence.parquet tracks: the interface
    items (items.parquet ``interface`` non-empty, ``direction_deg`` NaN), else the
    :data:`convergence.TOP_ITEMS` items with the largest |design| of ``stats_df``."""
    from .convergence import interface_item_names, top_design_items

    names = set(interface_item_names(meta_items))
    if names:
        return [j for j, n in enumerate(items) if n in names]
    if stats_df is None or not len(stats_df) or "design_max" not in stats_df.columns:
        return []
    st = stats_df.drop_duplicates("item").set_index("item").reindex(items)
    index = {n: j for j, n in enumerate(items)}
    return [index[n] for n in top_design_items(list(items), st["design_max"].to_numpy(float),
                                               st["design_min"].to_numpy(float))]


def _design_plan(items, info, stats_df, sel):
    """Columns for the design rows: the tracked items ``sel`` plus the components of the
    resultants among them, each read from its duplicate's representative (as
    statistics.parquet does); numerically-zero items get no value. Returns (columns of X,
    sub-items, sub-info with ``components``, positions of ``sel`` in the subset, zero mask)."""
    index = {n: j for j, n in enumerate(items)}
    comps = info.get("components")
    sub = list(sel)
    for j in sel:
        spec = comps[j] if comps is not None else ""
        for cname in (spec.split(";") if isinstance(spec, str) else []):
            if cname in index and index[cname] not in sub:
                sub.append(index[cname])
    st = stats_df.drop_duplicates("item").set_index("item") if stats_df is not None and len(stats_df) else None

    def col(name, default):
        if st is None or name not in st.columns:
            return [default] * len(sub)
        return [st.at[items[j], name] if items[j] in st.index else default for j in sub]
    dup = [d if isinstance(d, str) else "" for d in col("duplicate_of", "")]
    cols = np.array([index.get(d, j) if d else j for j, d in zip(sub, dup)], dtype=np.int64)
    zero = np.array([bool(z) if isinstance(z, (bool, np.bool_)) else False for z in col("zero", False)])
    sub_info = {"components": np.array([comps[j] if comps is not None else "" for j in sub], dtype=object)}
    return cols, [items[j] for j in sub], sub_info, np.arange(len(sel)), zero


def _design_rule_subset(x, p, c, sub_items, sub_info, zero):
    """Design rule on the subset columns ``x`` (side -> array), zero items blanked, then the
    resultant raise of statistics.parquet (:func:`_raise_resultants`); returns a dict side ->
    (value, basis, family)."""
    out, fam = {}, {}
    for s in SIDES:
        # the design value, basis and family only: no q_* average (five more fits per call,
        # 41 calls per checkpoint with the bootstrap: 9 of 10 min at 2,000 cases)
        r = design_values(x[s], s, p, c, q_estimator="rule")
        v = np.array(r.value, dtype=float)
        b = np.array(r.basis, dtype=object)
        f = np.array(r.family, dtype=object)
        v[zero], b[zero], f[zero] = np.nan, "none", ""
        out[f"design_{s}"], out[f"design_basis_{s}"] = v, b
        out[f"design_method_{s}"] = np.array(r.method, dtype=object)
        fam[s] = f
    _raise_resultants(out, sub_items, sub_info, _ItemWarnings(len(sub_items)))
    fam["max"] = np.where(out["design_basis_max"] == "component", "", fam["max"]).astype(object)
    return {s: (out[f"design_{s}"], out[f"design_basis_{s}"], fam[s]) for s in SIDES}


DROPBACK_SUBSETS = ("all", "no_recontact", "recontact")
"""Case subsets of ``dropback.parquet``: every case, the cases that never fall back onto
the launcher, the cases with at least one recontact (events table ``recontacts`` > 0)."""
DROPBACK_COLUMNS = ("item", "side", "unit", "subset", "n", "observed", "observed_case",
                    "design", "design_basis")


def recontact_cases(events: pd.DataFrame) -> dict | None:
    """``{case_id: recontact count}`` from the events table, None without ``recontacts``
    rows (an event with no launcher contact)."""
    if not len(events) or "recontacts" not in set(events["event"].astype(str)):
        return None
    rc = events[events["event"] == "recontacts"].drop_duplicates("case_id")
    return dict(zip(rc["case_id"].astype("int64"), rc["time"].astype(float)))


def _dropback_table(events, items, case_ids, X, p, c, info, stats_df, meta_items):
    """The interface design values over every case and conditioned on recontact / no
    recontact (S66 4.3: drop-back cases are part of the population; a reviewer asks
    whether they govern). Same design rule as statistics.parquet's design values (the
    convergence rows' :func:`_design_rule_subset`), on the case subsets; a subset with
    fewer than 3 cases gets no design value. None when the event has no recontact count."""
    counts = recontact_cases(events)
    if counts is None or not len(case_ids):
        return None
    back = np.array([counts.get(int(cid), 0.0) > 0 for cid in case_ids])
    sel = _design_items(items, meta_items, stats_df)
    if not sel:
        return pd.DataFrame({k: [] for k in DROPBACK_COLUMNS})
    cols, sub_items, sub_info, pos, zero = _design_plan(items, info, stats_df, sel)
    rows = []
    for subset, mask in zip(DROPBACK_SUBSETS, (np.ones(back.size, bool), ~back, back)):
        n = int(mask.sum())
        x = {s: X[s][mask][:, cols] for s in SIDES}
        rule = _design_rule_subset(x, p, c, sub_items, sub_info, zero) if n >= 3 else None
        for k, j in zip(pos, sel):
            for s in SIDES:
                col = x[s][:, k]
                ok = np.isfinite(col)
                if ok.any():
                    i = int(np.nanargmax(col) if s == "max" else np.nanargmin(col))
                    obs, obs_case = float(col[i]), int(case_ids[mask][i])
                else:
                    obs, obs_case = np.nan, -1
                rows.append((items[j], s, info["unit"][j], subset, n, obs, obs_case,
                             float(rule[s][0][k]) if rule is not None else np.nan,
                             str(rule[s][1][k]) if rule is not None else "none"))
    return pd.DataFrame(rows, columns=list(DROPBACK_COLUMNS))


def _design_checkpoints(n_cases: int, p: float, c: float) -> list[int]:
    """Prefixes of the design rows: every convergence checkpoint at the default P and C,
    whose GEV pivot factors for n >= 100 ship with the package (``tolerance.
    SHIPPED_PIVOT_FACTORS``). At another P or C, those whose factors are free or shared with
    another prefix -- n < design.N_FIT_MIN (small-n rule, no table), n >=
    tolerance.PIVOT_N_MAX (every such n uses the n = 400 table) -- and the last one (the
    table statistics.parquet needs anyway): each other prefix 100 <= n < 400 would simulate
    its own tables, ~35 s CPU per prefix on the default campaign (docs/statistics.md)."""
    from .design import N_FIT_MIN
    from .tolerance import CONFIDENCE_DEFAULT, P_DEFAULT, PIVOT_N_MAX

    ns = checkpoints(n_cases)
    if float(p) == P_DEFAULT and float(c) == CONFIDENCE_DEFAULT:
        return [int(n) for n in ns]
    return [int(n) for n in ns if n < N_FIT_MIN or n >= PIVOT_N_MAX or n == ns[-1]]


def _design_convergence_rows(items, info, X, p, c, rng, n_boot, level, sel, stats_df) -> list:
    """``statistic = "design"`` rows: the design value (design.py, with the zero-item and
    resultant rules of statistics.parquet), its basis and family on each case-id prefix,
    with a percentile bootstrap band: ``n_boot`` resamples of the prefix's cases (indices
    shared by every item and both sides) through the same rule."""
    if not len(sel) or not X["max"].shape[0]:
        return []
    cols, sub_items, sub_info, pos, zero = _design_plan(items, info, stats_df, sel)
    names = [items[j] for j in sel]
    units = np.asarray(info["unit"], dtype=object)[np.asarray(sel)]
    q = [(1 - level) / 2, (1 + level) / 2]
    frames = []
    from .design import N_FIT_MIN
    from .tolerance import min_cases_for_max

    ns = _design_checkpoints(X["max"].shape[0], p, c)
    need = min_cases_for_max(p, c)
    for n in ns:
        xs = {s: X[s][:n][:, cols] for s in SIDES}
        now = _design_rule_subset(xs, p, c, sub_items, sub_info, zero)
        lo = {s: np.full(len(sel), np.nan) for s in SIDES}
        hi = {s: np.full(len(sel), np.nan) for s in SIDES}
        # bands where the rule is cheap (small-n, order statistic) and at the last prefix; the
        # fitted prefixes between (GEV fits: 2 x n_boot per prefix, 7 of 10 min at 2,000
        # cases) carry the value without a band
        band = n == ns[-1] or not (N_FIT_MIN <= n < need)
        if rng is not None and n_boot > 0 and band:
            idx = rng.integers(0, n, size=(n_boot, n))
            boot = {s: np.full((n_boot, len(sel)), np.nan) for s in SIDES}
            for b in range(n_boot):
                rb = _design_rule_subset({s: xs[s][idx[b]] for s in SIDES}, p, c, sub_items,
                                         sub_info, zero)
                for s in SIDES:
                    boot[s][b] = rb[s][0][pos]
            for s in SIDES:
                fin = np.isfinite(boot[s]).any(axis=0)
                if fin.any():
                    lo[s][fin], hi[s][fin] = _band_quantiles(boot[s][:, fin], q)
        for s in SIDES:
            v, basis, fam = now[s]
            frames.append(pd.DataFrame({"item": names, "side": s, "unit": units, "n": int(n),
                                        "statistic": "design", "value": v[pos], "lo": lo[s], "hi": hi[s],
                                        "basis": basis[pos].astype(object), "family": fam[pos].astype(object)}))
    return frames


def _count_mean_std(x: np.ndarray, ok: np.ndarray):
    """:func:`~mcloads.campaign.statistics.extrema.moments`' ``n``, ``mean`` and ``std`` of a
    2-D float array (``ok = np.isfinite(x)``), by its operations (the same bits), without its
    skewness: the cube of every deviation is ~90 % of ``moments``' time, and the convergence
    rows have no skewness."""
    n = ok.sum(axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(n > 0, np.where(ok, x, 0.0).sum(axis=0) / n, np.nan)
        d = np.where(ok, x - mean, 0.0)
        m2 = (d**2).sum(axis=0)
        std = np.where(n > 1, np.sqrt(m2 / (n - 1)), np.nan)
    return n, mean, std


def _convergence_table(items, info, X, p, c, rng, n_boot, level, design_items=(), stats_df=None,
                       n_boot_design: int = DESIGN_BOOT) -> pd.DataFrame:
    """Prefix statistics (every 10 % of the cases) with bootstrap bands.

    Mean, std and the normal bound are bootstrapped by multinomial case weights shared by
    every item (two matrix products per checkpoint); the order-statistic bound's bootstrap
    distribution is computed exactly from the binomial. ``design_items`` (indices, see
    :func:`_design_items`) also get ``statistic = "design"`` rows: the reported design value
    with its ``basis`` and ``family`` (:func:`_design_convergence_rows`; ``n_boot_design``
    resamples from a generator spawned from ``rng``, so the other bands do not move).
    """
    n_cases, n_items = X["max"].shape
    ns = checkpoints(n_cases)
    design_rng = rng.spawn(1)[0] if rng is not None else None
    frames = []
    for side in SIDES:
        x = X[side]
        sign = 1.0 if side == "max" else -1.0
        for n in ns:
            xp = x[:n]
            ok = np.isfinite(xp)
            cnt, mean, std = _count_mean_std(xp, ok)
            # normal_bound's value from these moments (its operations: the same bits, without
            # computing the moments a second time)
            nb = np.where(cnt >= 3, mean + sign * _factors_for(cnt, p, c, False) * std, np.nan)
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
                            lo[s][fin], hi[s][fin] = _band_quantiles(arr[:, fin], q)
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
                                            "statistic": s, "value": vals[s], "lo": lo[s], "hi": hi[s],
                                            "basis": "", "family": ""}))
    frames += _design_convergence_rows(items, info, X, p, c, design_rng, n_boot_design if n_boot > 0 else 0, level,
                                       list(design_items), stats_df)
    cols = CONVERGENCE_COLUMNS
    if not frames:
        return pd.DataFrame(columns=cols)
    df = pd.concat(frames, ignore_index=True)
    return df.sort_values(["item", "side", "statistic", "n"], kind="mergesort").reset_index(drop=True)[cols]


def _interface_column(meta_items, items, column: str = "interface") -> np.ndarray:
    """items.parquet's text ``column`` per item ("" where absent, e.g. not an interface item)."""
    out = np.full(len(items), "", dtype=object)
    if meta_items is not None and column in meta_items.columns:
        col = meta_items.drop_duplicates("name").set_index("name")[column].reindex(items)
        out[:] = [v if isinstance(v, str) else "" for v in col]
    return out


ITEM_TEXT_COLUMNS = ("zero", "duplicate_of", "interface", "label")
"""Item-level columns of statistics.parquet without a unit (from items.parquet and folding)."""


def _length_unit(out_dir: Path) -> str:
    """Label of the campaign's length unit (``station``), "-" where the system is unknown."""
    from mcloads.models.units import get_system

    name = _unit_system_name(out_dir)
    try:
        return get_system(name).label("length") if name else "-"
    except Exception:  # an unknown system name in an old directory: say nothing wrong
        return "-"


def _station_column(meta_items, items) -> np.ndarray:
    """items.parquet's ``station`` per item [length unit] (NaN where absent)."""
    if meta_items is None or "station" not in meta_items.columns:
        return np.full(len(items), np.nan)
    col = meta_items.drop_duplicates("name").set_index("name")["station"].reindex(items)
    return pd.to_numeric(col, errors="coerce").to_numpy(dtype=float)


def _record_folding(path: Path, items, fold) -> None:
    """Keep the zero / duplicate lists in items.parquet (columns ``zero``, ``duplicate_of``)."""
    from mcloads.campaign.store import read_metadata, write_table

    df = pd.read_parquet(path)
    key = "item" if "item" in df.columns else "name"
    zero = dict(zip(items, fold.zero))
    names = np.asarray(items, dtype=object)
    dup = dict(zip(items, np.where(fold.duplicate_of >= 0, names[np.maximum(fold.duplicate_of, 0)], "")))
    df["zero"] = [bool(zero.get(n, False)) for n in df[key]]
    df["duplicate_of"] = [dup.get(n, "") for n in df[key]]
    write_table(df, path, read_metadata(path))


def _subset_info(info: dict, cols: np.ndarray, n_items: int) -> dict:
    return {k: (v[cols] if isinstance(v, np.ndarray) and v.shape[:1] == (n_items,) else v)
            for k, v in info.items()}


def _folded_statistics(items, case_ids, X, T, p, c, rule, design, info, warn, fold) -> pd.DataFrame:
    """:func:`_statistics_table` over the distinct, non-zero items only (``fold``); a duplicate
    item gets its representative's fits and bounds (the same series) with its own extremes,
    a numerically-zero item its extremes and no fit or bound (design basis "none")."""
    n_items = len(items)
    keep = np.flatnonzero(fold.keep)
    sub_warn = _ItemWarnings(len(keep))
    sub_warn.general = warn.general
    sub = _statistics_table([items[j] for j in keep], case_ids, {s: X[s][:, keep] for s in SIDES},
                            {s: T[s][:, keep] for s in SIDES}, p, c, rule, design,
                            _subset_info(info, keep, n_items), sub_warn)
    pos = np.full(n_items, -1, dtype=np.int64)
    pos[keep] = np.arange(len(keep))
    dup = fold.duplicate_of >= 0
    pos[dup] = pos[fold.duplicate_of[dup]]
    df = sub.iloc[np.where(pos >= 0, pos, 0)].reset_index(drop=True)
    ex = item_extremes(case_ids, X["max"], X["min"], T["max"], T["min"])
    own = {"item": list(items), "quantity": info["quantity"], "unit": info["unit"], "n": ex.n,
           "mean_max": ex.mean_max, "std_max": ex.std_max, "skew_max": ex.skew_max,
           "max": ex.max, "max_case": ex.max_case, "t_max": ex.max_time,
           "min": ex.min, "min_case": ex.min_case, "t_min": ex.min_time,
           "mean_min": ex.mean_min, "std_min": ex.std_min, "skew_min": ex.skew_min}
    for k, v in own.items():
        df[k] = v
    zero = fold.zero
    if zero.any():  # no fit, bound or design value: blank every derived column
        derived = [k for k in df.columns if k not in own and k != "warnings"]
        for k in derived:
            if pd.api.types.is_numeric_dtype(df[k]) and not pd.api.types.is_bool_dtype(df[k]):
                df.loc[zero, k] = np.nan
            else:
                df.loc[zero, k] = ""
        for s in SIDES:
            if f"design_basis_{s}" in df.columns:
                df.loc[zero, f"design_basis_{s}"] = "none"
            if f"design_flag_{s}" in df.columns:
                df.loc[zero, f"design_flag_{s}"] = "zero-item"
        warn.general.append(f"{int(zero.sum())} numerically-zero item(s) (every extreme <= {ZERO_RTOL:g} "
                            "x the largest of their quantity) get no fit or design bound: "
                            + ", ".join(np.asarray(items, dtype=object)[zero]))
    if dup.any():
        for s, pick in (("max", np.fmax), ("min", np.fmin)):
            # the same series to 1e-9: never less extreme than the item's own extreme
            col = f"design_{s}"
            df.loc[dup, col] = pick(df.loc[dup, col].to_numpy(dtype=float), df.loc[dup, s].to_numpy(dtype=float))
        for s in SIDES:
            col = f"design_flag_{s}"
            if col in df.columns:
                df.loc[dup, col] = [f"{f};duplicate" if f else "duplicate" for f in df.loc[dup, col]]
        warn.general.append(f"{int(dup.sum())} item(s) are the same series as another item (to "
                            "1e-9 relative) and share its fits and bounds: column duplicate_of")
    w = np.asarray(sub_warn.joined(), dtype=object)
    df["warnings"] = np.where(pos >= 0, w[np.where(pos >= 0, pos, 0)], "")
    df.loc[dup, "warnings"] = ""
    df["zero"] = zero
    df["duplicate_of"] = np.where(dup, np.asarray(items, dtype=object)[np.where(dup, fold.duplicate_of, 0)], "")
    return df


# --- entry points --------------------------------------------------------------------------

def compute_campaign_statistics(out_dir, p: float | None = None, confidence: float | None = None,
                                pairs=None, write: bool = True, *, rule: str = "parsimony",
                                design: str | None = None, ellipse_probability: float | None = None,
                                n_boot: int = 200, level: float = BOOTSTRAP_LEVEL,
                                progress=None) -> dict[str, pd.DataFrame]:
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
    progress : callable, optional
        ``progress(done, total)`` after each of the :data:`STAT_STEPS` steps (read, fits and
        bounds, ellipses, envelopes, sensitivity, convergence, write); it reads nothing.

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
                                            n_boot=n_boot, level=level, progress=progress)


#: the steps reported to ``compute_campaign_statistics(progress=...)``
STAT_STEPS = ("read", "fits", "ellipses", "envelopes", "sensitivity", "convergence", "write")


def _compute_campaign_statistics(out_dir, p: float | None = None, confidence: float | None = None,
                                 pairs=None, write: bool = True, *, rule: str = "parsimony",
                                 design: str | None = None, ellipse_probability: float | None = None,
                                 n_boot: int = 200, level: float = BOOTSTRAP_LEVEL,
                                 progress=None) -> dict[str, pd.DataFrame]:
    from mcloads.campaign.store import CampaignStore, write_table

    def step(name: str) -> None:
        if progress is not None:
            progress(STAT_STEPS.index(name) + 1, len(STAT_STEPS))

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

    meta_items = _read_items(out_dir)
    # dense (case x item) arrays streamed part by part: no long table of every row
    case_ids, items, arr, dup = store.extrema_arrays(
        order=list(meta_items["name"]) if meta_items is not None else ())
    if dup:
        general.append(f"{dup} duplicate (case_id, item) extrema rows ignored (first kept)")
    if len(case_ids):
        X = {"max": arr["max"], "min": arr["min"]}
        T = {"max": arr["t_max"], "min": arr["t_min"]}
        del arr
    else:
        general.append("no completed batches: nothing to do")
        case_ids = np.array([], dtype=np.int64)
        X = {s: np.empty((0, 0)) for s in SIDES}
        T = dict(X)
    n_items = len(items)
    # item metadata
    units_ext = store.extrema_units() or {}
    info = {"quantity": np.full(n_items, np.nan, dtype=object), "unit": np.full(n_items, np.nan, dtype=object),
            "components": np.full(n_items, "", dtype=object)}  # resultant magnitudes (design.py)
    if meta_items is not None:
        md = meta_items.drop_duplicates("name").set_index("name")
        for key in ("quantity", "unit", "components"):
            if key in md.columns:
                info[key] = md[key].reindex(items).to_numpy(dtype=object)
    for j, name in enumerate(items):
        if (info["unit"][j] is None or (isinstance(info["unit"][j], float) and math.isnan(info["unit"][j]))) \
                and isinstance(units_ext.get(name), str):
            info["unit"][j] = units_ext[name]

    step("read")
    warn = _ItemWarnings(n_items)
    warn.general = general
    fold = None
    if n_items and len(case_ids):
        fold = fold_items(X["max"], X["min"], info["quantity"], info["unit"],
                          prefer=_interface_column(meta_items, items) != "")
        stats_df = _folded_statistics(items, case_ids, X, T, p, c, rule, design, info, warn, fold)
        stats_df["interface"] = _interface_column(meta_items, items)
        stats_df["label"] = _interface_column(meta_items, items, "label")
        stats_df["station"] = _station_column(meta_items, items)
    else:
        stats_df = pd.DataFrame(columns=statistics_columns())
    stats_df = stats_df[statistics_columns()]
    step("fits")

    seed = rec.get("seed")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed) if seed is not None else 0, _SEED_TAG]))
    # The convergence rows (the longest step after the fits) run in a second thread beside
    # the ellipses, envelopes, sensitivity and drop-back tables: they read X, info and their
    # own copy of stats_df, append to no shared list and draw from their own generator, so
    # every value is that of the serial order (numpy's loops and the one-thread BLAS release
    # the GIL: the two use both cores).
    conv_args = ((items, info, X, p, c, rng, n_boot, level, _design_items(items, meta_items, stats_df),
                  stats_df.copy()) if n_items else
                 ([], info, {s: np.empty((0, 0)) for s in SIDES}, p, c, None, 0, level))
    with ThreadPoolExecutor(1, thread_name_prefix="mcloads-convergence") as pool:
        conv = pool.submit(_convergence_table, *conv_args)
        if pairs is None:
            raw_pairs = scfg.get("pairs") or []
            pairs = [tuple(pr) for pr in raw_pairs] if raw_pairs else _auto_pairs(items)
        index = {n: j for j, n in enumerate(items)}
        ell_df = _ellipse_table([tuple(pr) for pr in pairs], index, X, info, p_ell, general)
        step("ellipses")
        env_df = _envelope_table(stats_df, meta_items, general)  # time-consistent envelopes
        step("envelopes")
        sens_df, _ = _sensitivity_table(out_dir, items, case_ids, X, general) if n_items else \
            (pd.DataFrame(columns=SENSITIVITY_COLUMNS), {})
        step("sensitivity")
        if seed is None:
            general.append("no [mcloads] seed in campaign.toml; bootstrap seeded with 0")
        drop_df = _dropback_table(store.read_events(), items, case_ids, X, p, c, info, stats_df,
                                  meta_items) if n_items else None
        conv_df = conv.result()
    step("convergence")

    n_done = int(len(case_ids))
    m_os = order_statistic_rank(n_done, p, c)  # 0 below the order-statistic N
    common = {"probability": p, "confidence": c, "n_cases": n_done,
              # the distribution-free bound of a full-N item: X_(m) of the N per-case extremes
              "order_statistic": {"rank": int(m_os), "of": n_done, "confidence": float(
                  sps.binom.cdf(m_os - 1, n_done, p)) if m_os else None},
              "case_id_range": [int(case_ids.min()), int(case_ids.max())] if len(case_ids) else [],
              "completed_batches": sorted(store.completed_batches()), "campaign_seed": seed,
              "config_hash": rec.get("config_hash"), "warnings": general}
    param_units = {f"{fam}_{pn}_{side}": _param_unit(fam, pn) for side in SIDES for fam in FAMILIES
                   for pn in PARAM_NAMES[fam]}
    load_cols = [k for k in statistics_columns() if k not in
                 ("item", "quantity", "unit", "n", "max_case", "min_case", "t_max", "t_min", "warnings",
                  "fit_max", "fit_min", "skew_max", "skew_min") + ITEM_TEXT_COLUMNS + ("station",)
                 and not re.search(r"_(aic|ad|ppcc)_|_method_|_basis_|_flag_", k) and k not in param_units]
    out = {"statistics": stats_df, "ellipses": ell_df, "sensitivity": sens_df, "convergence": conv_df,
           "warnings": pd.DataFrame({"warning": general})}
    out["envelopes"] = env_df
    if drop_df is not None:
        out["dropback"] = drop_df
    if write and fold is not None and (out_dir / FILES["items"]).exists():
        _record_folding(out_dir / FILES["items"], items, fold)
    if write:
        units_meta = {k: "unit column (per item)" for k in load_cols}
        units_meta.update({"t_max": "s", "t_min": "s", "n": "-", "skew_max": "-", "skew_min": "-"})
        units_meta.update({k: "-" for k in statistics_columns()
                           if re.search(r"_(aic|ad|ppcc)_|_method_|_basis_|_flag_", k) or k in ITEM_TEXT_COLUMNS})
        units_meta.update(param_units)
        units_meta["station"] = _length_unit(out_dir)
        write_table(stats_df, out_dir / FILES["statistics"],
                    {**common, "units": units_meta, "rule": rule, "design": design,
                     "families": list(FAMILIES), "fit_parameters": FIT_PARAMS_NOTE,
                     "fit_parameter_names": {fam: list(PARAM_NAMES[fam]) for fam in FAMILIES}})
        write_table(ell_df, out_dir / FILES["ellipses"],
                    {**common, "units": {"mean_x": "unit_x", "mean_y": "unit_y", "cov_xx": "unit_x^2",
                                         "cov_xy": "unit_x*unit_y", "cov_yy": "unit_y^2", "radius": "-",
                                         "probability": "-", "*_x": "unit_x", "*_y": "unit_y",
                                         "maxres": "unit_x (= unit_y)"},
                     "ellipse_probability": p_ell, "scatter": "per-case max (side max) / min (side min) columns"})
        write_table(sens_df, out_dir / FILES["sensitivity"],
                    {**common, "units": {"spearman": "-", "eta2": "-", "kruskal_p": "-", "share": "-",
                                          "rank": "-", "input": "input_unit column"},
                     "method": "numeric, derived: spearman (share rho^2); categorical: eta^2 "
                               "(share) and Kruskal-Wallis p"})
        write_table(conv_df, out_dir / FILES["convergence"],
                    {**common, "units": {"value": "unit column", "lo": "unit column", "hi": "unit column",
                                         "n": "-"}, "n_boot": n_boot, "level": level,
                     "bootstrap_seed": [int(seed) if seed is not None else 0, _SEED_TAG]})
        write_table(env_df, out_dir / FILES["envelopes"],
                    {**common, "units": {k: "unit column" for k in (
                        "observed", "design", "point_x", "point_y", "point_projection", "observed_point_x",
                        "observed_point_y", "envelope_resultant", "observed_envelope_resultant",
                        "resultant_design", "resultant_observed")} | {"direction_deg": "deg", "observed_time": "s",
                                                                      "n": "-"},
                     "direction": "theta from the pitch axis toward yaw: peak of pitch cos(theta) + yaw sin(theta)",
                     "support": "design_max of BASE:dirDDD (raised to the observed max where lower)",
                     "point": "vertex of the design envelope maximising u(theta) . v (x = pitch, y = yaw)"})
        if drop_df is not None:
            write_table(drop_df, out_dir / FILES["dropback"],
                        {**common, "units": {"observed": "unit column", "design": "unit column",
                                             "n": "-"},
                         "subsets": {"all": "every case", "no_recontact": "recontacts = 0",
                                     "recontact": "recontacts > 0 (falls back onto the launcher)"}})
        elif (out_dir / FILES["dropback"]).exists():
            (out_dir / FILES["dropback"]).unlink()  # no recontact count now: none stale
    step("write")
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
                 f"fit_bound_method_{side}", f"design_{side}", f"design_method_{side}",
                 f"design_basis_{side}", f"design_flag_{side}"]
    return cols + ["zero", "duplicate_of", "interface", "label", "station", "warnings"]


def _summary_text(r, c: str) -> str:
    v = r.get(c, "")
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return ""
    v = str(v).strip()
    return "" if v.lower() in ("nan", "none") else v


def _summary_line(r, side: str, what: str = "") -> str:
    """One design value: value, unit, side, basis/method (the fit only when it produced the
    value), case and time of the observed extreme, flags (beyond-10x never plain)."""
    unit = r["unit"] if isinstance(r.get("unit"), str) else ""
    basis = _summary_text(r, f"design_basis_{side}")
    method = _summary_text(r, f"design_method_{side}") or "-"
    fit = _summary_text(r, f"fit_{side}")
    how = f"{basis}: {method}" if basis else f"bound {method}"
    if fit and (basis == "fitted" or not basis):
        how += f" [{fit}]" if basis else f", fit {fit}"
    flags = _summary_text(r, f"design_flag_{side}")
    val = r.get(f"design_{side}", np.nan)
    t = r.get(f"t_{side}", np.nan)
    at = f" at t = {t:.4g} s" if isinstance(t, (int, float)) and np.isfinite(t) else ""
    head = "FLAGGED " if "beyond-10x" in flags else ""
    return (f"    {r['item']}{what}: {head}{val:.4g} {unit} ({side}, {how}; observed "
            f"{r.get(side, np.nan):.4g} in case {r.get(f'{side}_case')}{at})"
            + (f" [flags: {flags}]" if flags else ""))


def _summary_sides(item: str) -> tuple[str, ...]:
    """The sides the interface summary shows (as rerun.interface_sides / the report)."""
    if item.endswith(":comp"):
        return ("min",)
    if item.endswith((":res", ":lat", ":tens", ":resultant", ":resultant_eq")):
        return ("max",)
    return ("min", "max")


def _summary_rank(item: str) -> int:
    """Interface rows in the report's order: P, resultants, PEQ, per-plane, load factors."""
    if item.startswith("P_"):
        return 0
    if item.startswith(("V_", "M_")) and item.endswith(":res"):
        return 1 if item.startswith("V_") else 2
    if item.startswith("PEQ_"):
        return 3
    if item.startswith("N_"):
        return 5
    return 4


def summary_lines(stats: dict, top: int = 5) -> list[str]:
    """Short text for the CLI: case count, warnings, the interfaces' design loads, then the
    governing internal items per quantity (distinct, non-zero, non-directional items)."""
    df = stats["statistics"]
    if df is None or df.empty:
        return ["mcloads stats: no completed cases"]
    n = int(np.nanmax(df["n"].to_numpy(dtype=float))) if len(df) else 0
    n_warn = int((df["warnings"].astype(str) != "").sum())
    out = [f"mcloads stats: {len(df)} items over up to {n} cases; {n_warn} item(s) with warnings"]
    keep = ~df["item"].astype(str).str.contains(r":dir\d+$")
    if "zero" in df.columns:
        keep &= ~df["zero"].fillna(False).astype(bool)
    if "duplicate_of" in df.columns:
        keep &= df["duplicate_of"].fillna("").astype(str).str.strip() == ""
    if "part" in df.columns:
        keep &= df["part"].fillna("").astype(str).replace("", "total") == "total"
    else:
        keep &= ~df["item"].astype(str).str.endswith((":ps", ":dyn"))
    n_fold = int((~keep).sum())
    df = df[keep]
    itf = df["interface"].fillna("").astype(str).str.strip() if "interface" in df.columns \
        else pd.Series("", index=df.index)
    names = list(dict.fromkeys(x for x in itf if x))
    if "station" in df.columns:  # aft first: the interface carrying the most of the vehicle
        sta = {nm: np.nanmedian(np.r_[df.loc[itf == nm, "station"].to_numpy(dtype=float), np.nan])
               if df.loc[itf == nm, "station"].notna().any() else -np.inf for nm in names}
        names.sort(key=lambda nm: -sta[nm])
    for name in names:
        g = df[itf == name]
        where = (f" (Sta {np.nanmedian(g['station'].to_numpy(dtype=float)):.0f})"
                 if "station" in g.columns and g["station"].notna().any() else "")
        out.append(f"  interface {name}{where} design loads:")
        g = g.iloc[np.argsort([_summary_rank(str(i)) for i in g["item"]], kind="stable")]
        for _, r in g.iterrows():
            for side in _summary_sides(str(r["item"])):
                if np.isfinite(float(r.get(f"design_{side}", np.nan))):
                    out.append(_summary_line(r, side))
    mag = np.fmax(np.abs(df["design_max"].to_numpy(dtype=float)), np.abs(df["design_min"].to_numpy(dtype=float)))
    d = df.assign(_mag=mag)[(itf == "").to_numpy(bool)]
    groups = d.groupby(d["quantity"].fillna("-").astype(str), sort=True)
    for q, g in groups:
        g = g[np.isfinite(g["_mag"])].sort_values("_mag", ascending=False, kind="mergesort").head(top)
        if g.empty:
            continue
        label = q if q != "-" else "items"
        out.append(f"  governing {'internal ' if (itf != '').any() else ''}{label} (design bound):")
        for _, r in g.iterrows():
            side = "max" if abs(r["design_max"]) >= abs(np.nan_to_num(r["design_min"])) else "min"
            out.append(_summary_line(r, side))
    if n_fold:
        out.append(f"  ({n_fold} zero, duplicate, directional or part items not listed)")
    for w in stats.get("warnings", pd.DataFrame({"warning": []}))["warning"]:
        out.append(f"  warning: {w}")
    return out
