"""The flight-winds example campaign end to end, and the T96 findings on its wind set.

Wind set (documented in docs/flight.md): the first 10 cases of the shipped example
(seed 19960701, random sampling) draw 10 of the 99 shipped SYNTHETIC soundings, as T96
drew 10 of 99 Jimsphere winds; standard autopilot (S66 Table 5.4 gains), window
57.5-62.5 s, Sta 412 moment (Atlas/Centaur interface, node 21).
"""

from importlib.resources import files

import numpy as np
import pandas as pd
import pytest

from mcloads.campaign.config import load_config
from mcloads.campaign.events.flight_winds import build_context, titan_station_combination

from t96_findings import findings
from mcloads.campaign.runner import run_campaign
from mcloads.campaign.statistics.combination import dispersion_factor
from mcloads.campaign.statistics.campaign_stats import compute_campaign_statistics

EXAMPLE = files("mcloads.campaign").joinpath("examples/flight-winds.toml")


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("fw") / "run"
    cfg = load_config(str(EXAMPLE), overrides={"cases": 6})
    summary = run_campaign(cfg, out, workers=0, progress_stream=open("/dev/null", "w"))
    return cfg, out, summary


def test_example_runs_end_to_end(campaign):
    cfg, out, summary = campaign
    assert summary.done == 6 and summary.failed == 0
    items = pd.read_parquet(out / "items.parquet")
    for name in ("M_21-22_at21:pitch", "M_21-22_at21:yaw", "M_21-22_at21:pitch:ps",
                 "M_21-22_at21:yaw:man", "M_12-13_at12:pitch:stel", "V_21-22_at21:yaw"):
        assert name in set(items["item"])
    assert {"item", "base", "quantity", "axis", "plane", "part", "node", "station",
            "element", "unit"} <= set(items.columns)
    manifest = pd.read_parquet(out / "manifest.parquet")
    assert "winds.sounding" in manifest.columns and len(manifest) == 6
    assert (out / "model" / "lateral-flight-modes.parquet").exists()


def test_statistics_and_titan_combination(campaign):
    cfg, out, _ = campaign
    stats = compute_campaign_statistics(out)
    assert stats is not None
    comb = titan_station_combination(out)
    assert (out / "combination.parquet").exists()
    assert set(comb["item"]) == {"M_21-22_at21", "M_12-13_at12"}
    row = comb.set_index("item").loc["M_21-22_at21"]
    assert row["factor"] == pytest.approx(dispersion_factor(6), rel=1e-12)
    stel = np.hypot(row["stel_yaw"], row["stel_pitch"])
    semi = np.hypot(row["mean_man_yaw"] + row["dispersed_yaw"],
                    row["mean_man_pitch"] + row["dispersed_pitch"])
    # A5: at least the STEL point's resultant, at most STEL plus the ellipse's half-diagonal
    assert stel < row["total_moment"] <= stel + semi + 1e-6 * stel


@pytest.fixture(scope="module")
def ctx():
    return build_context(load_config(str(EXAMPLE)))


def test_interface_resultants_are_time_consistent(campaign, ctx):
    """M_X:res / V_X:res are |(pitch, yaw)| at the same instant: from a case's rebuilt
    histories exactly, and between the per-plane peaks and their root-sum-square."""
    _, out, _ = campaign
    items = pd.read_parquet(out / "items.parquet").set_index("item")
    assert items.loc["M_21-22_at21:res", "interface"] == "atlas_centaur"
    assert items.loc["V_12-13_at12:res", "interface"] == "centaur_surveyor"
    assert items.loc["M_21-22_at21:yaw", "label"] == "Atlas/Centaur Sta 412 yaw moment"
    from mcloads.campaign.store import CampaignStore

    ext = CampaignStore(out).read_extrema()
    ext = ext.set_index(["case_id", "item"])
    for base in ("M_21-22_at21", "V_21-22_at21", "M_12-13_at12"):
        for case in range(6):
            peak = {pl: max(abs(ext.loc[(case, f"{base}:{pl}"), "max"]),
                            abs(ext.loc[(case, f"{base}:{pl}"), "min"])) for pl in ("pitch", "yaw")}
            res = ext.loc[(case, f"{base}:res"), "max"]
            assert max(peak.values()) <= res * (1 + 1e-12)          # |M(t)| >= each plane
            assert res <= np.hypot(peak["pitch"], peak["yaw"]) * (1 + 1e-12)
    hist, hext, _ = ctx.run_case_histories(3)
    m = np.hypot(hist["M_21-22_at21:pitch"], hist["M_21-22_at21:yaw"]).to_numpy()
    np.testing.assert_array_equal(hist["M_21-22_at21:res"].to_numpy(), m)
    row = hext[hext["item"] == "M_21-22_at21:res"].iloc[0]
    assert row["max"] == m.max() and row["t_max"] == hist["t"].to_numpy()[np.argmax(m)]


@pytest.fixture(scope="module")
def wind_set(ctx):
    return findings(ctx, list(range(10)))


@pytest.mark.parametrize("equations", ["eq1", "eq14"])
def test_case_results_do_not_depend_on_the_batch(ctx, equations):
    """Bitwise: a case's extrema and events are the same alone or in a batch, and the
    one-case rerun with histories reproduces them (the campaign determinism contract)."""
    import dataclasses

    if equations == "eq14":
        from mcloads.campaign.events.flight_winds import FlightContext, build_flight_model

        spec = dataclasses.replace(ctx.spec, aeroelastic=dataclasses.replace(
            ctx.spec.aeroelastic, equations="eq14", coupling="elastic"))
        ctx = FlightContext(ctx.cfg, spec, build_flight_model(ctx.cfg, spec), ctx.items)
    many = ctx.run_batch([0, 1, 2])
    one = ctx.run_batch([1])
    pd.testing.assert_frame_equal(many.extrema[many.extrema.case_id == 1].reset_index(drop=True),
                                  one.extrema)
    pd.testing.assert_frame_equal(many.events[many.events.case_id == 1].reset_index(drop=True),
                                  one.events)
    hist, ext, _ = ctx.run_case_histories(1)
    pd.testing.assert_frame_equal(ext, one.extrema)
    assert hist["t"].iloc[0] == 57.5 and "M_21-22_at21:yaw:stel" in hist


def test_t96_findings_on_the_documented_wind_set(wind_set, record_property):
    """T96's findings where the physics implies them (stated tolerances):

    * control force lags aero force: median lag > 0.1 s and >= 80 % of plane-cases > 0
      (T96: 0.3-0.5 s);
    * Eq 1 rigid-body angular acceleration varies about zero: |mean| < 0.25 std in every
      plane-case (T96 Fig. 4), and agrees with the trajectory simulation's (correlation
      > 0.95, median > 0.99, std within 5 %: the model's mass is frozen at 60 s);
    * aerodynamic damping lowers maneuvering loads: Eq 14 + Eq 16 with Ndot only gives a
      lower peak maneuvering moment in every plane-case and >= 5 % lower on average
      (T96 Fig. 8).

    Reported, not asserted (sign and size depend on the vehicle): the aerodynamic-stiffness
    effect on pseudostatic moments (T96: +20 %), the balanced-STEL / pseudostatic ratio
    (T96: ~6 % lag relief) and the net N + Ndot effect (T96: up to -24 %).
    """
    f = wind_set
    lag = f["lag"]
    assert np.median(lag) > 0.1 and np.mean(lag > 0) >= 0.8
    assert np.all(np.abs(f["thdd_mean_over_std"]) < 0.25)
    assert np.all(f["eq1_vs_sim_corr"] > 0.95) and np.median(f["eq1_vs_sim_corr"]) > 0.99
    assert np.all(np.abs(f["eq1_vs_sim_std_ratio"] - 1) < 0.05)
    ratio = f["man_ndot"] / f["man_eq1"]
    assert np.all(ratio < 1.0) and ratio.mean() < 0.95
    report = {
        "lag_s_mean": float(lag.mean()),
        "thdd_mean_over_std_max": float(np.abs(f["thdd_mean_over_std"]).max()),
        "aero_stiffness_ps_ratio": float(np.mean(f["aero_stiffness_ratio"])),
        "stel_over_ps_mean": float(np.mean(f["stel_over_ps"])),
        "man_ratio_ndot": float(ratio.mean()),
        "man_ratio_n": float(np.mean(f["man_n"] / f["man_eq1"])),
        "man_ratio_both": float(np.mean(f["man_both"] / f["man_eq1"])),
    }
    for k, v in report.items():
        record_property(k, v)
    print("T96 findings (Sta 412, 10 winds):", report)


def test_one_minus_cosine_gust_raises_maneuvering_loads(ctx):
    """A 30 ft/s, 100 ft 1-cosine gust (S66 5.4.2, tuned near the 11 Hz payload/Centaur
    modes) through the pipeline: the peak maneuvering moment at Sta 412 rises."""
    import dataclasses

    from mcloads.campaign.events.flight_winds import run_cases
    from mcloads.inputs.flight import Gust

    soundings, factors = ctx._draw([0])
    i = ctx.fm.load_items.index("M_21-22_at21")
    calm = run_cases(ctx.spec, ctx.fm, soundings, factors).man[:, i]
    spec = dataclasses.replace(ctx.spec, gust=Gust(30.0 * 12, 100.0 * 12, 2.0, ("pitch", "yaw")))
    gust = run_cases(spec, ctx.fm, soundings, factors).man[:, i]
    assert np.all(np.abs(gust).max(-1) > 1.2 * np.abs(calm).max(-1))
