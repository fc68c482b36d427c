"""Interfaces as first-class outputs of the liftoff runner (``[outputs] interfaces``).

The derived items of an interface X = ``{E}_at{N}`` (resultants ``V_X:res``/``M_X:res``,
equivalent axial loads ``PEQ_X:comp``/``:tens``, directional peaks ``M_X:dirNNN``, load
factors ``N_n``, ``N_n:pitch``, ``N_n:yaw``, ``N_n:lat``) are checked against a brute-force
recomputation from a rerun case's full component histories; the radius and standard
gravity are the independent published values (data/README.md "R = 60 in for the
120-in-diameter Atlas, Centaur, interstage, adapter and fairing"; g = 9.80665 m/s^2 =
386.0885826... in/s^2 exactly).
"""

from __future__ import annotations

import io
import re
from functools import lru_cache

import numpy as np
import pandas as pd
import pytest

from small_campaign import small_campaign_text

from mcloads.campaign.config import config_from_dict, load_config, parse_toml_text
from mcloads.campaign.events import build_context
from mcloads.campaign.runner import run_campaign
from mcloads.campaign.store import CampaignStore
from mcloads.models.errors import InputError

G_IN_S2 = 9.80665 / 0.0254  # standard gravity [in/s^2], exact definitions
R_IN = 60.0                 # shell radius at both interfaces [in] (data/README.md)
INTERFACES = {"atlas_centaur": "21-22_at21", "centaur_surveyor": "12-13_at12"}
LOAD_FACTOR_NODES = ("21", "12", "101", "102", "103", "104", "110")
DIRS = tuple(range(0, 360, 5))
CASE = 1
N_CASES = 3


def _text(interfaces=None, cases=N_CASES) -> str:
    text = small_campaign_text(cases=cases, batch_size=cases)
    if interfaces is not None:
        line = "interfaces = [" + ", ".join(f'"{n}"' for n in interfaces) + "]"
        text, n = re.subn(r"^\[outputs\]$", "[outputs]\n" + line, text, flags=re.M)
        assert n == 1
    return text


def _config(text: str, source="test.toml"):
    return config_from_dict(parse_toml_text(text, source), source)


@lru_cache(maxsize=1)
def _default():
    """Context of the small default campaign, one batch of it and a rerun of CASE."""
    ctx = build_context(_config(_text()))
    batch = ctx.run_batch(list(range(N_CASES)))
    hist, ext, _ = ctx.run_case_histories(CASE)
    return ctx, batch.extrema, hist, ext


def _row(ext: pd.DataFrame, item: str, case=CASE) -> pd.Series:
    sel = ext[(ext["item"] == item) & (ext["case_id"] == case)]
    assert len(sel) == 1, item
    return sel.iloc[0]


def _check_extrema(ext, item, x, t):
    """The campaign row of ``item`` equals the brute-force extrema of history ``x``."""
    row = _row(ext, item)
    scale = max(float(np.max(np.abs(x))), 1e-300)
    assert abs(row["max"] - x.max()) <= 1e-12 * scale, item
    assert abs(row["min"] - x.min()) <= 1e-12 * scale, item
    # times: the first occurrence of the (brute-force) extremum, up to ties within 1e-12
    assert abs(x[np.flatnonzero(t == row["t_max"])[0]] - x.max()) <= 1e-12 * scale, item
    assert abs(x[np.flatnonzero(t == row["t_min"])[0]] - x.min()) <= 1e-12 * scale, item


def test_derived_extrema_equal_brute_force_from_rerun_histories():
    ctx, batch, hist, _ = _default()
    t = hist["t"].to_numpy()
    for x in INTERFACES.values():
        p = hist[f"P_{x}"].to_numpy()
        for q in ("V", "M"):
            pitch, yaw = hist[f"{q}_{x}:pitch"].to_numpy(), hist[f"{q}_{x}:yaw"].to_numpy()
            res = np.sqrt(pitch ** 2 + yaw ** 2)
            _check_extrema(batch, f"{q}_{x}:res", res, t)
            for deg in DIRS:
                th = np.deg2rad(deg)
                _check_extrema(batch, f"{q}_{x}:dir{deg:03d}",
                               pitch * np.cos(th) + yaw * np.sin(th), t)
            # theta = 0 is the pitch item, 90 the yaw item, 180 the negated pitch: bitwise
            for deg, item, sign in ((0, f"{q}_{x}:pitch", 1), (90, f"{q}_{x}:yaw", 1),
                                    (180, f"{q}_{x}:pitch", -1)):
                d, c = _row(batch, f"{q}_{x}:dir{deg:03d}"), _row(batch, item)
                want = (c["max"], c["t_max"]) if sign > 0 else (-c["min"], c["t_min"])
                assert (d["max"], d["t_max"]) == want
            # the resultant peak is within the 5-deg discretisation of the directional peaks
            r_max = _row(batch, f"{q}_{x}:res")["max"]
            d_max = max(_row(batch, f"{q}_{x}:dir{deg:03d}")["max"] for deg in DIRS)
            assert r_max * np.cos(np.deg2rad(2.5)) <= d_max <= r_max * (1 + 1e-12)
            if q == "M":
                _check_extrema(batch, f"PEQ_{x}:comp", p - 2.0 * res / R_IN, t)
                _check_extrema(batch, f"PEQ_{x}:tens", p + 2.0 * res / R_IN, t)
        assert _row(batch, f"M_{x}:res")["max"] > 0.0  # a real lateral response was checked
    for node in LOAD_FACTOR_NODES:
        ax = 1.0 + hist[f"A_{node}"].to_numpy() / G_IN_S2
        pitch = hist[f"A_{node}:pitch"].to_numpy() / G_IN_S2
        yaw = hist[f"A_{node}:yaw"].to_numpy() / G_IN_S2
        _check_extrema(batch, f"N_{node}", ax, t)
        _check_extrema(batch, f"N_{node}:pitch", pitch, t)
        _check_extrema(batch, f"N_{node}:yaw", yaw, t)
        _check_extrema(batch, f"N_{node}:lat", np.hypot(pitch, yaw), t)
    # the thrust lifts the vehicle: more than 1 g somewhere, less than 1 g nowhere at rest
    assert _row(batch, "N_110")["max"] > 1.0


def test_rerun_returns_derived_histories_and_the_campaign_extrema_bit_for_bit():
    ctx, batch, hist, ext = _default()
    derived = list(ctx.derived_items)
    assert {"M_21-22_at21:res", "PEQ_12-13_at12:tens", "V_21-22_at21:dir355", "N_101:lat"} \
        <= set(derived)
    assert set(derived) <= set(hist.columns)
    a = batch[batch["case_id"] == CASE].set_index("item").loc[derived]
    b = ext.set_index("item").loc[derived]
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    # the histories' own extrema are the stored ones
    for item in ("M_21-22_at21:res", "PEQ_21-22_at21:comp", "M_21-22_at21:dir225", "N_12"):
        assert hist[item].max() == b.loc[item, "max"] and hist[item].min() == b.loc[item, "min"]


def test_load_factor_is_one_g_at_rest_and_items_carry_the_contract_columns():
    ctx, _, hist, _ = _default()
    assert hist["t"].iloc[0] == 0.0
    assert (hist.filter(like="thrust:").iloc[0] == 0.0).all()  # before ignition
    for node in LOAD_FACTOR_NODES:  # the vehicle rests on the pad: 1 g (gravity included)
        # to ~1e-9 g: the static initial state (full flexibility, S66 Eq 4.5) is not exactly
        # static in the 15 retained modes (measured |a_x| <= 5e-7 in/s^2 at t = 0)
        assert hist[f"N_{node}"].iloc[0] == pytest.approx(1.0, abs=1e-8)
        assert hist[f"N_{node}:lat"].iloc[0] == pytest.approx(0.0, abs=1e-8)
    items = ctx.items.set_index("item")
    for col in ("interface", "label", "components", "direction_deg"):
        assert col in items.columns
    assert (items.loc[[f"N_{n}" for n in LOAD_FACTOR_NODES], "unit"] == "g").all()
    assert (items.loc[items["quantity"] == "load_factor", "unit"] == "g").all()
    m = items.loc["M_21-22_at21:res"]
    assert m["label"] == ("Atlas/Centaur Sta 412 resultant moment (pitch/yaw magnitude at the "
                          "same instant)")
    assert m["components"] == "M_21-22_at21:pitch;M_21-22_at21:yaw"
    assert m["interface"] == "atlas_centaur" and m["unit"] == "lbf-in"
    assert items.loc["N_101:lat", "components"] == "N_101:pitch;N_101:yaw"
    assert items.loc["N_101", "interface"] == "" and items.loc["N_12", "interface"] == \
        "centaur_surveyor"
    assert "includes gravity" in items.loc["N_21", "label"]
    peq = items.loc["PEQ_12-13_at12:comp"]
    assert peq["quantity"] == "equivalent_axial" and peq["unit"] == "lbf"
    assert "compression is negative" in peq["label"] and "Centaur/Surveyor Sta 173" in peq["label"]
    assert items.loc["M_12-13_at12:dir045", "direction_deg"] == 45.0
    assert np.isnan(items.loc["M_12-13_at12:res", "direction_deg"])
    for name in ("P_21-22_at21", "P_21-22_at21:ps", "M_21-22_at21:yaw:dyn", "V_12-13_at12:pitch"):
        assert items.loc[name, "interface"] in INTERFACES and items.loc[name, "label"]
    assert items.loc["M_20-21_at21:pitch", "interface"] == ""
    assert items.loc["M_20-21_at21:pitch", "label"] == ""
    assert items.loc["M_21-22_at21:pitch", "components"] == ""
    n_dir = len(DIRS)
    assert len(ctx.derived_items) == 2 * (4 + 2 * n_dir) + 4 * len(LOAD_FACTOR_NODES)


def test_unknown_interface_is_an_input_error_naming_key_and_known_names():
    with pytest.raises(InputError) as err:
        _config(_text(["nope", "atlas_centaur"]), "mine.toml")
    msg = str(err.value)
    assert "mine.toml: [outputs] interfaces" in msg
    assert "'atlas_centaur'" in msg and "'centaur_surveyor'" in msg and "nope" in msg


def test_empty_interfaces_record_none_of_the_new_items():
    cfg = _config(_text([]))
    assert cfg.outputs.interfaces == ()
    ctx = build_context(cfg)
    assert ctx.derived_items == ()
    names = set(ctx.items["item"])
    assert not any(n.endswith(":res") or n.startswith(("PEQ_", "N_")) or ":dir" in n
                   for n in names)
    ext = ctx.run_batch([0]).extrema
    assert set(ext["item"]) == names
    # one interface: its items and the payload load factors only
    one = build_context(_config(_text(["centaur_surveyor"])))
    assert "M_12-13_at12:res" in one.derived_items and "N_101" in one.derived_items
    assert not any("21-22" in n or n.startswith("N_21") for n in one.derived_items)


def test_monitor_histories_and_pairs_accept_the_new_names():
    text = _text(["atlas_centaur"])
    text = re.sub(r"^monitor = .*$", 'monitor = ["M_21-22_at21:res", "M_20-21_at21:pitch"]',
                  text, flags=re.M)
    text = re.sub(r"^histories = .*$", 'histories = ["M_21-22_at21:res", "N_110"]', text,
                  flags=re.M)
    text = re.sub(r"^pairs = .*$", 'pairs = [["PEQ_21-22_at21:comp", "N_110:lat"]]', text,
                  flags=re.M)
    cfg = _config(text)
    ctx = build_context(cfg)
    names = set(ctx.items["item"])
    # the derived items and the items they are computed from are recorded whatever monitor
    assert {"M_21-22_at21:res", "M_21-22_at21:pitch", "P_21-22_at21", "A_110",
            "A_110:yaw", "M_20-21_at21:pitch", "N_110:lat"} <= names
    assert "M_20-21_at21:yaw" in names and "M_19-20_at20:pitch" not in names
    hist, ext, _ = ctx.run_case_histories(0)
    assert set(ext["item"]) == names
    # the interface not selected: its names are errors
    bad = re.sub(r'^pairs = .*$', 'pairs = [["PEQ_12-13_at12:comp", "N_110:lat"]]', text,
                 flags=re.M)
    with pytest.raises(InputError, match=r"\[statistics\] pairs\[0\]"):
        _config(bad)


def test_ground_winds_resultants_name_their_components(tmp_path):
    from mcloads.campaign.cli import main

    path = tmp_path / "gw.toml"
    assert main(["example", "write", "pad-ground-winds", str(path)]) == 0
    ctx = build_context(load_config(path))
    items = ctx.items.set_index("item")
    base = "MR_70-71" if "MR_70-71:resultant" in items.index else items["base"].iloc[0]
    assert items.loc[f"{base}:resultant", "components"] == f"{base}:drag;{base}:lift"
    assert items.loc[f"{base}:resultant_eq", "components"] == f"{base}:drag;{base}:lift"
    assert items.loc[f"{base}:pitch", "components"] == ""
    assert items["direction_deg"].isna().all()
    # the loads at the vehicle's interfaces carry the interface; the launcher's do not
    itf = items.loc[items["interface"] != ""]
    assert set(itf["base"]) == {"V_21-22_at21", "M_21-22_at21", "V_12-13_at12",
                                "M_12-13_at12"} & set(items["base"])
    assert set(itf["interface"]) == {"atlas_centaur", "centaur_surveyor"}
    assert (items.loc[items["base"] == base, "interface"] == "").all()


def test_derived_items_identical_with_zero_and_two_workers(tmp_path):
    """Bitwise the same extrema of the new items, synchronous or on 2 Dask workers."""
    path = tmp_path / "c.toml"
    path.write_text(small_campaign_text(cases=4, batch_size=2))
    cfg = load_config(path)
    outs = {}
    for workers in (0, 2):
        out = tmp_path / f"w{workers}"
        s = run_campaign(cfg, out, workers=workers, progress_stream=io.StringIO())
        assert s.done == 4 and s.failed == 0
        outs[workers] = out
    items = pd.read_parquet(outs[0] / "items.parquet")
    derived = items.loc[items["quantity"].isin(["load_factor", "equivalent_axial"])
                        | items["plane"].isin(["resultant", "direction"]), "item"]
    assert len(derived) == 2 * (4 + 2 * len(DIRS)) + 4 * len(LOAD_FACTOR_NODES)
    assert (items.loc[items["quantity"] == "load_factor", "unit"] == "g").all()
    frames = []
    for w in (0, 2):
        ext = CampaignStore(outs[w]).read_extrema(items=list(derived))
        ext = ext.sort_values(["case_id", "item"], kind="mergesort")
        frames.append(ext.reset_index(drop=True)[["case_id", "item", "max", "min", "t_max",
                                                   "t_min"]])
    assert len(frames[0]) == 4 * len(derived)
    pd.testing.assert_frame_equal(frames[0], frames[1], check_exact=True)


def test_project_directions_has_the_bits_of_numpy():
    """The compiled direction projection against numpy's element operations, with the
    exact 0 / 90 deg cosines and signed zeros in the histories."""
    from mcloads.campaign.interfaces import direction_cosines, project_directions

    rng = np.random.default_rng(4)
    deg = np.arange(0, 180, 5.0)
    c, s = direction_cosines(deg)
    a, b = rng.standard_normal(3000) * 1e5, rng.standard_normal(3000) * 1e5
    a[::7], b[::11] = -0.0, 0.0
    want = c[:, None] * a[None] + s[:, None] * b[None]
    got = project_directions(np.empty((deg.size, a.size)), c, s, a, b)
    assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    np.testing.assert_array_equal(got[0], a + 0.0 * b)  # 0 deg: the pitch history
