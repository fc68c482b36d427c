"""Time-consistent directional design envelopes (campaign/statistics/directional.py).

Geometry checked against analytic polygons (circumscribed regular 72-gon, triangle, hexagon,
square), against an independent support function (max over known vertices), and
realisability on random clouds of time histories: every design point lies on or outside
every history point in its own direction.
"""

from __future__ import annotations

import io
import math

import numpy as np
import pandas as pd
import pytest

from small_campaign import DEFAULT_CASES
from mcloads.campaign.statistics.campaign_stats import _envelope_table
from mcloads.campaign.statistics.directional import (directional_families, directional_peaks, envelope,
                                                     support_vertices, unit_vectors)

TH = np.arange(0.0, 360.0, 5.0)  # the runner's 72 directions


def _support_of(vertices, theta_deg):
    """Independent support function of a vertex set: max_i u . v_i."""
    return (unit_vectors(theta_deg) @ np.asarray(vertices, float).T).max(axis=1)


def _same_point_set(a, b, tol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = np.hypot(a[:, None, 0] - b[None, :, 0], a[:, None, 1] - b[None, :, 1])
    return bool((d.min(axis=1) < tol).all() and (d.min(axis=0) < tol).all())


# --- analytic geometry ------------------------------------------------------------------------

def test_circle_gives_circumscribed_72gon():
    r = 3.7
    h = np.full(TH.size, r)
    v, w = support_vertices(TH, h)
    assert w == []
    R = r / math.cos(math.pi / 72)  # circumradius of the regular 72-gon of apothem r
    np.testing.assert_allclose(np.hypot(v[:, 0], v[:, 1]), R, rtol=1e-13)
    np.testing.assert_allclose(np.degrees(np.arctan2(v[:, 1], v[:, 0])) % 360.0, TH + 2.5, atol=1e-10)
    e = envelope(TH, h)
    assert e.warnings == [] and e.active.all() and len(e.polygon) == 72
    assert _same_point_set(e.polygon, v, 1e-12)
    # design points: vertices of that polygon, tangent in their own direction
    np.testing.assert_allclose(np.hypot(e.points[:, 0], e.points[:, 1]), R, rtol=1e-13)
    np.testing.assert_allclose(e.projection, r, rtol=1e-13)
    assert _same_point_set(e.points, e.polygon, 1e-12)
    assert e.max_norm == pytest.approx(R, rel=1e-13)


def test_known_polygons_reproduced_from_their_support_function():
    tri = np.array([[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]])  # edge normals 270, 45, 180 deg
    c, a = np.array([10.0, -4.0]), 2.0  # regular hexagon, apothem 2, edge normals 0, 60, ..., 300
    hexa = c + a / math.cos(math.pi / 6) * unit_vectors(30.0 + 60.0 * np.arange(6))
    square = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    for poly in (tri, hexa, square):
        h = _support_of(poly, TH)
        e = envelope(TH, h)
        assert e.warnings == []
        assert len(e.polygon) == len(poly)
        assert _same_point_set(e.polygon, poly, 1e-9)
        np.testing.assert_allclose(e.projection, h, rtol=0, atol=1e-9)  # consistent support: all touch
        assert e.max_norm == pytest.approx(np.hypot(poly[:, 0], poly[:, 1]).max(), rel=1e-12)
    # the hexagon's vertex at 30 deg is the design point of every direction in (0, 60) deg
    e = envelope(TH, _support_of(hexa, TH))
    for k in np.flatnonzero((TH > 0) & (TH < 60)):
        np.testing.assert_allclose(e.points[k], hexa[0], atol=1e-9)


def test_polygon_with_unsampled_edge_normals_is_enclosed():
    rng = np.random.default_rng(3)
    pts = rng.normal(size=(9, 2)) * [5.0, 2.0] + [1.0, -3.0]
    h = _support_of(pts, TH)
    e = envelope(TH, h)
    assert e.warnings == []
    np.testing.assert_allclose(e.projection, h, atol=1e-9)  # every sampled line touches a point
    # the envelope contains the points (every polygon vertex satisfies every constraint)
    u = unit_vectors(TH)
    assert (u @ e.polygon.T <= h[:, None] + 1e-9).all()
    assert (u @ pts.T <= h[:, None] + 1e-12).all()


def test_square_cloud_design_points_are_the_corners():
    rng = np.random.default_rng(11)
    cloud = np.vstack([rng.uniform(-1, 1, size=(2000, 2)), [[1, 1], [-1, 1], [-1, -1], [1, -1]]])
    h = _support_of(cloud, TH)
    np.testing.assert_allclose(h, np.abs(np.cos(np.radians(TH))) + np.abs(np.sin(np.radians(TH))), rtol=1e-12)
    e = envelope(TH, h)
    assert _same_point_set(e.polygon, [[1, 1], [-1, 1], [-1, -1], [1, -1]], 1e-9)
    i = {d: int(np.flatnonzero(TH == d)[0]) for d in (0, 45, 90, 135, 200, 315)}
    np.testing.assert_allclose(e.points[i[45]], [1, 1], atol=1e-12)
    np.testing.assert_allclose(e.points[i[135]], [-1, 1], atol=1e-12)
    np.testing.assert_allclose(e.points[i[200]], [-1, -1], atol=1e-12)
    np.testing.assert_allclose(e.points[i[315]], [1, -1], atol=1e-12)
    # along an edge both corners tie (same projection and |v|): the counter-clockwise one
    np.testing.assert_allclose(e.points[i[0]], [1, 1], atol=1e-12)
    np.testing.assert_allclose(e.points[i[90]], [-1, 1], atol=1e-12)
    assert e.max_norm == pytest.approx(math.sqrt(2.0), rel=1e-12)


def test_redundant_direction_takes_the_envelope_vertex():
    h = np.full(TH.size, 1.0)
    h[10] = 5.0  # far outside its neighbours' crossing: the line does not touch the polygon
    e = envelope(TH, h)
    assert not e.active[10] and e.active.sum() == 71
    # its design point is the crossing of lines 9 and 11 (the polygon's farthest vertex there)
    v = np.linalg.solve(unit_vectors(TH[[9, 11]]), [1.0, 1.0])
    np.testing.assert_allclose(e.points[10], v, atol=1e-12)
    assert e.projection[10] < h[10]
    assert e.projection[10] == pytest.approx(1.0 / math.cos(math.radians(5.0)), rel=1e-12)


def test_ties_prefer_the_farther_vertex():
    # rectangle offset from the origin: the edge at 0 deg runs from (4, -1) to (4, 3)
    rect = np.array([[4.0, -1.0], [4.0, 3.0], [-2.0, 3.0], [-2.0, -1.0]])
    e = envelope(TH, _support_of(rect, TH))
    np.testing.assert_allclose(e.points[0], [4.0, 3.0], atol=1e-12)
    np.testing.assert_allclose(e.points[int(np.flatnonzero(TH == 270)[0])], [4.0, -1.0], atol=1e-12)


# --- bad data: NaN and warnings, never an exception -------------------------------------------

def test_nan_directions_give_nan_and_warning():
    h = np.full(TH.size, 2.0)
    h[[3, 40]] = np.nan
    v, w = support_vertices(TH, h)
    assert np.isnan(v[[2, 3, 39, 40]]).all() and np.isfinite(np.delete(v, [2, 3, 39, 40], axis=0)).all()
    assert len(w) == 4 and all("NaN" in m for m in w)
    e = envelope(TH, h)
    assert np.isnan(e.points[[3, 40]]).all() and np.isnan(e.projection[[3, 40]]).all()
    assert sorted(int(m.split()[1].rstrip(":")) for m in e.warnings) == [3, 40]
    ok = np.isfinite(h)
    assert np.isfinite(e.points[ok]).all()
    assert (e.projection[ok] >= 2.0 - 1e-12).all()  # still realisable


@pytest.mark.parametrize("theta, h, phrase", [
    (TH, np.full(TH.size, np.nan), "< 3"),
    (np.arange(0.0, 180.0, 5.0), np.ones(36), "unbounded"),  # gap of 185 deg
    (np.array([0.0, 90.0, 180.0]), np.ones(3), "unbounded"),  # gap of exactly 180 deg
    (np.array([0.0, 90.0, 180.0, 270.0]), np.array([1.0, 1.0, -2.0, 1.0]), "empty"),
    (np.array([0.0, 120.0, 240.0]), np.array([-1.0, -1.0, -1.0]), "empty"),
    (TH, np.ones(5), "support values"),
])
def test_degenerate_inputs_warn(theta, h, phrase):
    e = envelope(theta, h)
    assert np.isnan(e.points).all() and math.isnan(e.max_norm)
    assert any(phrase in m for m in e.warnings), e.warnings


def test_parallel_lines_and_zero_envelope():
    th = np.array([0.0, 0.0, 90.0, 180.0, 270.0])
    v, w = support_vertices(th, np.array([1.0, 2.0, 1.0, 1.0, 1.0]))
    assert np.isnan(v[0]).all() and any("parallel" in m for m in w)
    e = envelope(th, np.array([1.0, 2.0, 1.0, 1.0, 1.0]))  # the tighter duplicate bounds
    assert not e.active[1] and e.active[0]
    assert _same_point_set(e.polygon, [[1, 1], [-1, 1], [-1, -1], [1, -1]], 1e-12)
    assert e.projection[1] == pytest.approx(1.0)
    z = envelope(TH, np.zeros(TH.size))  # a numerically-zero family: a single point
    assert z.warnings == [] and np.all(z.points == 0.0) and z.max_norm == 0.0


# --- realisability on random clouds of time histories ----------------------------------------

def _histories(rng, n_cases=25, n_t=300):
    t = np.linspace(0.0, 3.0, n_t)
    x = np.zeros((n_cases, n_t))
    y = np.zeros((n_cases, n_t))
    for _ in range(4):  # a few modes with random amplitude, frequency, phase and coupling
        f = rng.uniform(0.3, 4.0, size=(n_cases, 1))
        a = rng.lognormal(0.0, 0.6, size=(n_cases, 1))
        ph = rng.uniform(0, 2 * np.pi, size=(n_cases, 2))
        ang = rng.uniform(0, np.pi)
        s = np.sin(2 * np.pi * f * t + ph[:, :1]) * a
        x += s * math.cos(ang) + 0.3 * a * np.sin(2 * np.pi * f * t + ph[:, 1:])
        y += s * math.sin(ang)
    return x + rng.normal(0.0, 0.5), y + rng.normal(0.0, 0.5) + 1.0


def test_directional_peaks_match_brute_force():
    rng = np.random.default_rng(5)
    x, y = _histories(rng, n_cases=4, n_t=50)
    x[1, 7] = np.nan
    pk = directional_peaks(x, y, TH)
    for c in range(4):
        for k in (0, 17, 50):
            th = math.radians(TH[k])
            ref = max(x[c, i] * math.cos(th) + y[c, i] * math.sin(th) for i in range(50)
                      if np.isfinite(x[c, i]))
            assert pk[c, k] == pytest.approx(ref, rel=1e-14, abs=1e-14)
    np.testing.assert_allclose(pk[:, 0], np.nanmax(x, axis=1), rtol=1e-15)  # theta = 0: the pitch peak
    np.testing.assert_allclose(pk[:, 36], -np.nanmin(x, axis=1), rtol=1e-12)  # 180 deg: minus the pitch min
    assert np.isnan(directional_peaks(np.full((1, 3), np.nan), np.zeros((1, 3)), TH)).all()


@pytest.mark.parametrize("seed", range(6))
def test_design_points_realisable_on_random_history_clouds(seed):
    rng = np.random.default_rng(seed)
    x, y = _histories(rng)
    pk = directional_peaks(x, y, TH)  # (cases, 72)
    observed = pk.max(axis=0)
    # 1-D design values >= the observed extreme (as the design rule guarantees); noisy margins
    design = observed + rng.exponential(0.3, size=TH.size) * np.abs(observed).mean() * (seed % 3 != 0)
    u = unit_vectors(TH)
    cloud = np.stack([x.ravel(), y.ravel()], axis=-1)
    proj_all = u @ cloud.T  # (72, n_points)
    for h in (design, observed):
        e = envelope(TH, h)
        assert e.warnings == []
        proj = np.einsum("kd,kd->k", u, e.points)
        np.testing.assert_allclose(proj, e.projection, rtol=1e-13, atol=1e-12)
        assert (proj >= proj_all.max(axis=1) - 1e-9).all()  # on or outside every history point
        assert (proj >= pk.max(axis=0) - 1e-9).all()
        # the design points belong to the envelope (realisable pairs on its boundary)
        assert (u @ e.points.T <= h[:, None] + 1e-9).all()
        assert (proj_all <= h[:, None] + 1e-12).all()  # the envelope contains the whole cloud
    # the observed envelope touches the cloud in every direction and bounds its resultant
    eo = envelope(TH, observed)
    np.testing.assert_allclose(eo.projection, observed, rtol=1e-12)
    r_max = np.hypot(cloud[:, 0], cloud[:, 1]).max()
    assert r_max - 1e-9 <= eo.max_norm <= r_max / math.cos(math.pi / 72) + 1e-9


# --- families and the table --------------------------------------------------------------------

def test_families_from_names_and_direction_column():
    names = ["M_a:pitch", "M_a:dir010", "M_a:dir000", "V_b:dir000", "M_a:dir350", "X:res"]
    f = directional_families(names)
    assert [x.base for x in f] == ["M_a", "V_b"]
    assert f[0].items == ["M_a:dir000", "M_a:dir010", "M_a:dir350"]
    np.testing.assert_array_equal(f[0].theta_deg, [0.0, 10.0, 350.0])
    g = directional_families(["Q:d1", "Q:d2", "Q:pitch"], direction_deg=[90.0, 0.0, np.nan])
    assert g[0].base == "Q" and g[0].items == ["Q:d2", "Q:d1"]


def _stats_rows(base, theta, observed, design, unit="lbf-in", extra=None):
    rows = [{"item": f"{base}:dir{int(t):03d}", "quantity": "moment", "unit": unit, "n": 30, "max": o,
             "max_case": 100 + i, "t_max": 0.01 * i, "design_max": d, "design_basis_max": "fitted",
             "zero": False} for i, (t, o, d) in enumerate(zip(theta, observed, design))]
    return rows + (extra or [])


def test_envelope_table_rows_units_and_warnings():
    r = 1000.0
    obs = np.full(TH.size, r)
    des = np.full(TH.size, 1.2 * r)
    des[5] = 0.9 * r  # below the observed extreme: raised, with a warning
    des[7] = np.nan
    res = {"item": "M_x:res", "quantity": "moment", "unit": "lbf-in", "n": 30, "max": 1005.0,
           "max_case": 3, "t_max": 0.2, "design_max": 1300.0, "design_basis_max": "fitted", "zero": False}
    st = pd.DataFrame(_stats_rows("M_x", TH, obs, des, extra=[res]))
    items = pd.DataFrame({"name": st["item"], "interface": ["Atlas/Centaur"] * len(st)})
    general: list[str] = []
    df = _envelope_table(st, items, general)
    assert len(df) == 72 and (df["base"] == "M_x").all() and (df["interface"] == "Atlas/Centaur").all()
    assert (df["unit"] == "lbf-in").all() and (df["quantity"] == "moment").all()
    assert "design value 900 below the observed extreme" in df.loc[5, "warnings"]
    assert np.isnan(df.loc[7, "point_x"]) and "no 1-D design value" in df.loc[7, "warnings"]
    ok = df["point_x"].notna()
    u = unit_vectors(df["direction_deg"])
    proj = u[:, 0] * df["point_x"] + u[:, 1] * df["point_y"]
    assert (proj[ok] >= df["observed"][ok] - 1e-9).all()
    h = np.fmax(df["design"], df["observed"]).to_numpy()
    assert (proj[ok] <= h[ok] * (1 + 1e-12)).all()  # design points inside the half-planes: on the envelope
    far = (df["direction_deg"] >= 90) & (df["direction_deg"] <= 320)  # untouched by the cut at 25 deg
    np.testing.assert_allclose(proj[far], 1.2 * r, rtol=1e-12)
    np.testing.assert_allclose(df.loc[5, "point_projection"], r, rtol=1e-12)
    np.testing.assert_allclose(df["observed_point_x"] ** 2 + df["observed_point_y"] ** 2,
                               (r / math.cos(math.pi / 72)) ** 2, rtol=1e-12)
    assert df.loc[0, "resultant_design"] == 1300.0 and df.loc[0, "resultant_observed"] == 1005.0
    assert df.loc[0, "observed_envelope_resultant"] == pytest.approx(r / math.cos(math.pi / 72))
    assert (df["design_basis"] == "fitted").all() and df.loc[3, "observed_case"] == 103
    assert any("1 direction(s) without a design point" in m for m in general)


def test_envelope_table_bad_family_never_fails():
    st = pd.DataFrame(_stats_rows("V_y", [0, 90], [1.0, 1.0], [np.nan, 2.0]))
    df = _envelope_table(st, None, [])
    assert len(df) == 2 and df["point_x"].isna().all() and (df["quantity"] == "moment").all()
    assert all("< 3" in w for w in df["warnings"])
    assert _envelope_table(pd.DataFrame(columns=["item"]), None, []).empty


# --- end to end: the default liftoff campaign --------------------------------------------------

@pytest.fixture(scope="module")
def liftoff_dir(default_campaign_dir):
    """The session's default liftoff campaign (tests/conftest.py, 64 cases, statistics written)."""
    return default_campaign_dir


def test_liftoff_envelopes_realisable(liftoff_dir):
    from mcloads.campaign.store import CampaignStore, read_metadata

    items = pd.read_parquet(liftoff_dir / "items.parquet")
    assert items["item"].str.endswith(":dir000").any(), "runner writes the BASE:dirDDD items"
    assert items["direction_deg"].notna().sum() == 72 * items.loc[items["direction_deg"].notna(), "base"].nunique()
    env = pd.read_parquet(liftoff_dir / "envelopes.parquet")
    meta = read_metadata(liftoff_dir / "envelopes.parquet")
    assert meta["units"]["direction_deg"] == "deg" and meta["units"]["point_x"] == "unit column"
    assert len(env) and (env.groupby("base").size() == 72).all()
    assert env["unit"].isin(["lbf-in", "lbf"]).all()
    assert env["point_x"].notna().all(), env.loc[env["point_x"].isna(), "warnings"].head().tolist()
    u = unit_vectors(env["direction_deg"])
    proj = u[:, 0] * env["point_x"].to_numpy() + u[:, 1] * env["point_y"].to_numpy()
    scale = env.groupby("base")["observed"].transform(lambda s: s.abs().max()).to_numpy()
    assert (proj >= env["observed"].to_numpy() - 1e-9 * scale).all()
    # >= every case's directional peak (read back from the extrema, case by case)
    ext = CampaignStore(liftoff_dir).read_extrema()
    peak = ext[ext["item"].isin(set(env["item"]))].pivot(index="case_id", columns="item", values="max")
    per_case = peak[env["item"]].to_numpy()
    assert per_case.shape == (DEFAULT_CASES, len(env))
    assert (proj[None, :] >= per_case - 1e-9 * scale[None, :]).all()
    # the observed envelope touches every observed peak; its max |v| brackets the resultant peak
    uo = u[:, 0] * env["observed_point_x"].to_numpy() + u[:, 1] * env["observed_point_y"].to_numpy()
    np.testing.assert_allclose(uo, env["observed"], rtol=1e-9, atol=1e-9 * scale.max())
    fam = env.groupby("base").first()
    assert fam["resultant_observed"].notna().all()
    assert (fam["observed_envelope_resultant"] >= fam["resultant_observed"] * (1 - 1e-9)).all()
    assert (fam["observed_envelope_resultant"] <= fam["resultant_observed"] / math.cos(math.pi / 72) * (1 + 1e-9)).all()
    assert (fam["envelope_resultant"] >= fam["observed_envelope_resultant"]).all()
    # direction 0 / 90 / 180 of the observed envelope: the pitch and yaw peaks
    st = pd.read_parquet(liftoff_dir / "statistics.parquet").set_index("item")
    for base, g in env.groupby("base"):
        g = g.set_index("direction_deg")
        if base + ":pitch" in st.index:
            assert g.loc[0.0, "observed"] == pytest.approx(st.at[base + ":pitch", "max"], rel=1e-9)
            assert g.loc[180.0, "observed"] == pytest.approx(-st.at[base + ":pitch", "min"], rel=1e-9)
        if base + ":yaw" in st.index:
            assert g.loc[90.0, "observed"] == pytest.approx(st.at[base + ":yaw", "max"], rel=1e-9)


def test_envelope_table_zero_items_and_direction_column():
    th = np.arange(0.0, 360.0, 90.0)
    st = pd.DataFrame(_stats_rows("M_z", th, [0.0] * 4, [np.nan] * 4))
    st["zero"] = True  # numerically zero: no design value, the observed extreme stands
    st["item"] = ["M_z:a", "M_z:b", "M_z:c", "M_z:d"]  # names without the pattern
    items = pd.DataFrame({"name": st["item"], "direction_deg": th, "interface": ["i"] * 4})
    df = _envelope_table(st, items, [])
    assert list(df["direction_deg"]) == [0.0, 90.0, 180.0, 270.0] and (df["base"] == "M_z").all()
    assert (df[["point_x", "point_y"]].to_numpy() == 0.0).all()
    assert all("numerically-zero" in w for w in df["warnings"])
