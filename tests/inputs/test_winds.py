"""Wind soundings (readers, checks, synthetic database, sampling) and ground-wind inputs."""

import filecmp
import math

import numpy as np
import pytest

from mcloads.inputs import winds
from mcloads.inputs.ground_winds import (TABLE_3_1_KT, fit_weibull_to_percentiles,
                                        parse_ground_wind_spec, table_3_1_weibull)
from mcloads.inputs.sampling import SamplingPlan
from mcloads.models.errors import InputError
from mcloads.models.library import get_vehicle
from mcloads.models.units import IN_LBF_S, M_N_S

GOOD = "altitude [m],u [m/s],v [m/s]\n0,1.0,2.0\n25,1.5,2.5\n50,2.0,3.0\n"


def write(tmp_path, text, name="snd.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_read_good_sounding_and_units(tmp_path):
    s = winds.read_sounding(write(tmp_path, "# id: jim_01\n" + GOOD))
    assert s.id == "jim_01"
    assert s.altitude.tolist() == [0, 25, 50]
    u, v = s.at(12.5)
    assert (u, v) == pytest.approx((1.25, 2.25))
    si = s.to_system(IN_LBF_S)
    assert si.altitude[1] == pytest.approx(25 / 0.0254)
    assert si.to_system(M_N_S).u == pytest.approx(s.u)


def test_speed_direction_columns(tmp_path):
    # a 10 kt wind from the west (270 deg) blows toward the east: u > 0, v = 0
    s = winds.read_sounding(write(tmp_path, "altitude_ft,speed_kt,direction_deg\n"
                                  "0,10,270\n1000,20,270\n"))
    assert s.u == pytest.approx([10 * 1852 / 3600, 20 * 1852 / 3600])
    assert s.v == pytest.approx([0, 0], abs=1e-12)
    assert s.direction_deg == pytest.approx([270, 270])
    assert s.altitude[1] == pytest.approx(304.8)
    assert s.speed == pytest.approx(s.u)


@pytest.mark.parametrize("text, where, what", [
    # decreasing altitude on data line 3 (file line 4)
    ("altitude [m],u [m/s],v [m/s]\n0,1,1\n50,1,1\n25,1,1\n", "line 4", "strictly increasing"),
    ("altitude [m],u [m/s],v [m/s]\n0,1,1\n25,nan,1\n", "line 3 column 2", "finite number"),
    ("altitude [m],u [m/s]\n0,1\n25,1\n", "line 1", "missing column"),
    ("altitude [furlong],u [m/s],v [m/s]\n0,1,1\n25,1,1\n", "line 1 column 1", "unknown unit"),
    ("altitude [m],u [m/s],v [m/s]\n0,1,1\n25,200,1\n", "line 3", "150 m/s"),
    ("altitude [m],u [m/s],v [m/s]\n0,1,1\n25,1\n", "line 3", "missing values"),
])
def test_bad_sounding_names_file_and_line(tmp_path, text, where, what):
    p = write(tmp_path, text, "bad_sounding.csv")
    with pytest.raises(InputError) as exc:
        winds.read_sounding(p)
    msg = str(exc.value)
    assert "bad_sounding.csv" in msg and where in msg and what in msg, msg


@pytest.mark.parametrize("text, quoted, not_quoted", [
    # altitude in ft: the previous line's 1000 ft and the found 900 ft, not 304.8 / 274.32 m
    ("altitude_ft,speed_kt,direction_deg\n0,10,270\n1000,20,270\n900,20,270\n",
     ["previous line's 1000 ft", "found '900 ft'"], ["304.8", "274.3"]),
    # 400 kt where the limit is 150 m/s = 291.6 kt
    ("altitude_ft,speed_kt,direction_deg\n0,10,270\n1000,400,270\n",
     ["400 kt", "291.6 kt", "150 m/s"], ["205.8"]),
    ("altitude [ft],speed [kt],direction [deg]\n0,-3,270\n1000,20,270\n",
     ["found '-3 kt'"], ["-1.54"]),
    ("altitude [m],u [ft/s],v [ft/s]\n0,1,1\n25,600,0\n", ["u = 600", "ft/s"], ["182.9"]),
])
def test_sounding_messages_quote_the_file_units(tmp_path, text, quoted, not_quoted):
    """A sounding's errors quote its values as the file writes them (issue 18), not after
    the conversion to SI."""
    with pytest.raises(InputError) as exc:
        winds.read_sounding(write(tmp_path, text, "ft_sounding.csv"))
    msg = str(exc.value)
    for q in quoted:
        assert q in msg, msg
    for q in not_quoted:
        assert q not in msg, msg


def test_bad_sounding_in_database_fails_parse(tmp_path):
    """A bad file in a campaign's database is reported while the config is parsed."""
    db = tmp_path / "db"
    db.mkdir()
    write(db, GOOD, "a.csv")
    write(db, "altitude [m],u [m/s],v [m/s]\n0,1,1\n0,1,1\n", "b.csv")
    with pytest.raises(InputError) as exc:
        winds.parse_winds_section({"database": "db"}, "c.toml", M_N_S, base_dir=tmp_path)
    assert "b.csv line 3" in str(exc.value) and "[winds] database" in str(exc.value)


def test_database_loads_99_synthetic_soundings():
    db = winds.load_database()
    assert len(db) == 99 and len({s.id for s in db}) == 99
    for s in db[:5]:
        assert s.altitude[0] == 0 and np.all(np.diff(s.altitude) == pytest.approx(25.0))
        assert s.altitude[-1] == pytest.approx(18300.0)  # 60 kft
        top = s.altitude[np.argmax(s.speed)] / 0.3048
        assert 15000 < top < 50000  # jet peak near the S66 25-40 kft band (plus detail)


def test_generator_reproducible_and_matches_shipped_files(tmp_path):
    a = winds.generate_sounding(np.random.default_rng(5), "x")
    b = winds.generate_sounding(np.random.default_rng(5), "x")
    c = winds.generate_sounding(np.random.default_rng(6), "x")
    assert np.array_equal(a.u, b.u) and np.array_equal(a.v, b.v)
    assert not np.array_equal(a.u, c.u)
    paths = winds.regenerate_default_database(tmp_path, n=3)
    shipped = winds.default_database_folder()
    for p in paths:
        assert filecmp.cmp(p, str(shipped / p.name), shallow=False), p.name


def test_sounding_sampling_reproducible_from_seed_and_case():
    spec = winds.parse_winds_section({"database": "default"}, "c.toml", M_N_S)
    plan = SamplingPlan("random", 42, 20)
    ids = [winds.draw_sounding(spec, plan, c).id for c in range(20)]
    again = [winds.draw_sounding(spec, plan, c).id for c in reversed(range(20))][::-1]
    assert ids == again
    assert len(set(ids)) > 10  # 20 draws from 99 equal-weight soundings
    other = [winds.draw_sounding(spec, SamplingPlan("random", 43, 20), c).id for c in range(20)]
    assert ids != other


def test_winds_section_subset_and_errors():
    spec = winds.parse_winds_section({"soundings": ["syn_001", "syn_002"], "weights": [1, 3]},
                                     "c.toml", M_N_S)
    ch = spec.parameters[winds.SOUNDING_PARAMETER]
    assert ch.choices == ("syn_001", "syn_002") and ch.probabilities == (0.25, 0.75)
    with pytest.raises(InputError, match=r"c.toml: \[winds\] soundings.*nope"):
        winds.parse_winds_section({"soundings": ["nope"]}, "c.toml", M_N_S)


def test_weibull_fits_table_3_1():
    # S66 Table 3.1 ETR, three points: least-squares Weibull within 4 % of each value
    w = table_3_1_weibull("ETR", M_N_S)
    kt = 1852 / 3600
    for pct, v in TABLE_3_1_KT["ETR"].items():
        assert w.ppf(pct / 100) / kt == pytest.approx(v, rel=0.04)
    # WTR, two points: exact
    shape, scale = fit_weibull_to_percentiles([95, 99], [16.0, 20.0])
    for p, v in ((0.95, 16.0), (0.99, 20.0)):
        assert scale * (-math.log(1 - p)) ** (1 / shape) == pytest.approx(v)


CAMPAIGN = {"dt": 0.001, "duration": 1.0, "sampling": "random", "seed": 1, "n_cases": 4}


ACS = get_vehicle("atlas-centaur-surveyor")


def test_ground_wind_spec_parameters_and_errors():
    # the vehicle's aero_nodes role is the default node list
    spec = parse_ground_wind_spec({"ground_winds": {"pad_height_ft": 20.0}}, "g.toml", IN_LBF_S,
                                  campaign=CAMPAIGN, vehicle=ACS)
    assert set(spec.parameters) == {"ground_winds.reference_speed", "ground_winds.direction",
                                    "ground_winds.drag_coefficient", "ground_winds.lift_coefficient"}
    assert spec.pad_height == pytest.approx(240.0) and spec.reference_height == pytest.approx(120.0)
    const = parse_ground_wind_spec({"ground_winds": {"pad_height_m": 0.0, "reference_speed": {
        "dist": "table_3_1", "range": "WTR", "percentile": 99}}}, "g.toml", IN_LBF_S,
        campaign=CAMPAIGN, vehicle=ACS)
    assert const.parameters["ground_winds.reference_speed"].value == pytest.approx(20 * 20.2537, rel=1e-4)
    with pytest.raises(InputError) as exc:
        parse_ground_wind_spec({"ground_winds": {"pad_height_ft": -1, "strouhal": 2,
                                                 "nodes": ["1", "zz"], "bogus": 1}},
                               "g.toml", IN_LBF_S, model_nodes={"1", "2"}, campaign=CAMPAIGN)
    msg = str(exc.value)
    for part in ("pad_height_ft", "strouhal", "unknown node", "bogus"):
        assert part in msg, msg
    with_winds = parse_ground_wind_spec({"ground_winds": {"pad_height_ft": 0.0,
                                                          "direction": "sounding"},
                                         "winds": {"database": "default"}}, "g.toml", IN_LBF_S,
                                        campaign=CAMPAIGN, vehicle=ACS)
    assert winds.SOUNDING_PARAMETER in with_winds.parameters
    assert "ground_winds.direction" not in with_winds.parameters
