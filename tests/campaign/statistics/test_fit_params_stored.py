"""statistics.parquet stores each family's fitted parameters (``<family>_<param>_<side>``);
they reproduce the stored ``<family>_quantile_<side>`` through scipy's ppf."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from mcloads.campaign.statistics import campaign_stats as CS
from mcloads.campaign.statistics.fits import FAMILIES, PARAM_NAMES
from mcloads.campaign.store import read_metadata


def _scipy(fam, th):
    """fits.py parameters -> scipy frozen law (an independent copy of the report's map)."""
    if fam == "normal":
        return stats.norm(loc=th["mu"], scale=th["sigma"])
    if fam == "lognormal":
        return stats.lognorm(s=th["sigma_log"], scale=np.exp(th["mu_log"]))
    if fam == "gumbel":
        return stats.gumbel_r(loc=th["loc"], scale=th["scale"])
    if fam == "gev":
        return stats.genextreme(-th["xi"], loc=th["loc"], scale=th["scale"])
    return stats.weibull_min(th["c"], loc=th["loc"], scale=th["scale"])


@pytest.fixture(scope="module")
def stats_dir(reference_dir, tmp_path_factory):
    import shutil
    d = tmp_path_factory.mktemp("fitparams") / "run"
    shutil.copytree(reference_dir, d)
    CS.compute_campaign_statistics(str(d))
    return d


def test_param_columns_listed():
    cols = CS.statistics_columns()
    for side in CS.SIDES:
        for fam in FAMILIES:
            for pn in PARAM_NAMES[fam]:
                assert f"{fam}_{pn}_{side}" in cols
    assert len(cols) == len(set(cols))
    assert "gev_xi_min" in cols and "weibull_c_max" in cols and "lognormal_mu_log_min" in cols


def test_stored_params_reproduce_quantile(stats_dir):
    path = stats_dir / "statistics.parquet"
    df = pd.read_parquet(path)
    assert list(df.columns) == CS.statistics_columns()
    meta = read_metadata(path)
    p = float(meta["probability"])
    assert "NEGATED minima" in meta["fit_parameters"]
    assert meta["fit_parameter_names"]["gev"] == ["loc", "scale", "xi"]
    assert meta["units"]["gev_xi_max"] == "-" and meta["units"]["weibull_c_min"] == "-"
    assert meta["units"]["gumbel_loc_max"].startswith("unit column")
    for side in CS.SIDES:
        sgn = 1.0 if side == "max" else -1.0
        for fam in FAMILIES:
            th = {pn: df[f"{fam}_{pn}_{side}"].to_numpy(float) for pn in PARAM_NAMES[fam]}
            q = df[f"{fam}_quantile_{side}"].to_numpy(float)
            ok = np.all([np.isfinite(v) for v in th.values()], axis=0)
            assert np.array_equal(ok, np.isfinite(q)), (fam, side)   # params NaN iff not fitted
            assert ok.sum() >= 1, (fam, side)
            for j in np.flatnonzero(ok):
                d = _scipy(fam, {k: v[j] for k, v in th.items()})
                # side min: the law of -x_min, so the minima's lower quantile is -ppf(p)
                want = sgn * d.ppf(p)
                assert want == pytest.approx(q[j], rel=1e-7, abs=1e-9 * max(1.0, abs(q[j]))), \
                    (fam, side, df["item"].iloc[j])
