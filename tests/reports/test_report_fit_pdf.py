"""The governing items' histograms draw the chosen fit's pdf from the parameters stored in
statistics.parquet (normal pdf of mean and std only as the fallback for older directories)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from mcloads.campaign.statistics import fits as FI
from mcloads.reports import figures as F
from mcloads.reports.build import PLOTTED_PER_Q, _governing, build_report
from mcloads.reports.data import load_campaign


def _text(html: str) -> str:
    import html as h
    return h.unescape(re.sub(r"<[^>]+>", " ", re.sub(r'src="data:[^"]*"', "", html)))


def test_param_names_match_fits():
    assert F.FIT_PARAM_NAMES == FI.PARAM_NAMES


def test_scipy_mapping_matches_fits_logpdf_and_quantile():
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.gumbel(10, 2, 400), 1 + 3 * rng.weibull(2.5, 400),
                         rng.lognormal(1, 0.3, 400), rng.normal(5, 1, 400),
                         20 - 3 * rng.weibull(4.0, 400), rng.pareto(4.0, 400)])
    for fam, r in FI.fit_all(x).items():
        for j in range(x.shape[1]):
            th = {k: r.params[k][j] for k in FI.PARAM_NAMES[fam]}
            d = F.fit_distribution(fam, th)
            assert d is not None, (fam, j)
            xx = np.quantile(x[:, j], [0.05, 0.3, 0.5, 0.8, 0.97])
            lp = FI._logpdf(fam, xx[:, None], tuple(np.array([v]) for v in th.values()))[:, 0]
            np.testing.assert_allclose(d.logpdf(xx), lp, rtol=1e-9, atol=1e-9)
            assert d.ppf(r.p) == pytest.approx(r.quantile[j], rel=1e-8)
    assert F.fit_distribution("gev", {"loc": 0.0, "scale": np.nan, "xi": 0.1}) is None
    assert F.fit_distribution("nope", {}) is None


def _legend_texts(fig):
    """Texts of the histogram's legend: its own, or the figure's shared one (below the
    axes, where the figures keep legends off the data)."""
    leg = fig.axes[0].get_legend() or (fig.legends[0] if fig.legends else None)
    assert leg is not None, "no legend"
    return [t.get_text() for t in leg.get_texts()]


def test_min_side_pdf_mirrored_and_scaled():
    rng = np.random.default_rng(5)
    x_min = -(50.0 + 4.0 * rng.gumbel(size=600))          # minima: mirrored Gumbel
    x_max = 50.0 + 4.0 * rng.gumbel(size=600)
    f = FI.fit_maxima_minima(x_max, x_min, families=("gumbel",))["min"]["gumbel"]
    row = pd.Series({"fit_min": "gumbel", "gumbel_loc_min": f.params["loc"][0],
                     "gumbel_scale_min": f.params["scale"][0], "mean_min": x_min.mean(),
                     "std_min": x_min.std(ddof=1), "design_min": np.nan})
    fig = F.item_statistics(x_min, row, "min", "lbf", None)
    assert "gumbel pdf (chosen fit)" in _legend_texts(fig)
    line = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "gumbel pdf (chosen fit)"][0]
    xs, ys = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
    assert xs.max() < 0                                   # drawn over the (negative) minima
    # the minima's mode is -loc (the Gumbel of -x peaks at loc)
    assert xs[np.nanargmax(ys)] == pytest.approx(-f.params["loc"][0], abs=0.05 * 4.0)
    # scaled to counts: integral = n x bin width (nearly all the mass is in the range)
    patches = fig.axes[0].patches
    bw = patches[0].get_width()
    assert np.trapezoid(np.nan_to_num(ys), xs) == pytest.approx(len(x_min) * bw, rel=0.02)
    # fallback: no parameter columns -> the normal pdf of mean and std, labelled as before
    old = row.drop(["gumbel_loc_min", "gumbel_scale_min"])
    assert F.chosen_fit_distribution(old, "min") is None
    assert "normal pdf (mean, std)" in _legend_texts(F.item_statistics(x_min, old, "min", "lbf", None))


def test_report_names_chosen_family(copy_campaign, rewrite_statistics):
    d = copy_campaign("fitpdf")
    data = load_campaign(d)
    gov = _governing(data.item_summary(), PLOTTED_PER_Q)
    t = pq.read_table(d / "statistics.parquet")
    df = t.to_pandas()
    top = gov.iloc[0]
    side = top["side"]
    sel = df["item"] == top["item"]
    # make the (genuinely fitted) GEV the chosen fit of the top governing item
    assert np.isfinite(df.loc[sel, f"gev_xi_{side}"]).all()
    df.loc[sel, f"fit_{side}"] = "gev"
    rewrite_statistics(d, df, t)
    html = _text(build_report(d, pdf=False, figures=False)["html"].read_text(encoding="utf-8"))
    assert re.search(rf"{re.escape(top['item'])}, {side} side \(design value .{{0,200}}?fit family "
                     r"gev[^)]*\): histogram with the pdf of the chosen gev fit", html)
    row = load_campaign(d).item_summary().set_index("item").loc[top["item"]]
    fam, dist = F.chosen_fit_distribution(row, side)
    assert fam == "gev" and dist.dist.name == "genextreme"
    vals = load_campaign(d).extrema_for([top["item"]])[side].to_numpy(float)
    assert "gev pdf (chosen fit)" in _legend_texts(F.item_statistics(vals, row, side, "", None))


def test_old_statistics_without_params_falls_back(copy_campaign, rewrite_statistics):
    d = copy_campaign("fitpdf_old")
    t = pq.read_table(d / "statistics.parquet")
    df = t.to_pandas()
    params = [f"{fam}_{pn}_{s}" for s in ("max", "min") for fam, names in FI.PARAM_NAMES.items()
              for pn in names]
    assert all(c in df.columns for c in params)
    rewrite_statistics(d, df.drop(columns=params), t)
    html = _text(build_report(d, pdf=False, figures=False)["html"].read_text(encoding="utf-8"))
    assert "histogram with the NORMAL pdf of the sample mean and std" in html
    assert "histogram with the pdf of the chosen" not in html
