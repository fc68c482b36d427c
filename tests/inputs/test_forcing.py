"""Liftoff spec parsing, per-case forcing rebuild and the manifest (mcloads.inputs.forcing)."""

import copy
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

from mcloads.inputs.forcing import make_batch, make_case, parse_liftoff_spec
from mcloads.inputs.manifest import manifest_units, read_manifest, write_manifest
from mcloads.inputs.sampling import draw_all
from mcloads.models.errors import InputError
from mcloads.models.units import IN_LBF_S

DOC = Path(__file__).resolve().parents[2] / "docs" / "inputs.md"
NODES = [str(n) for n in range(1, 80)]
WEIGHT_LBF = 301_000.0  # model weight, atlas-centaur-surveyor README "Public figures"


@pytest.fixture(scope="module")
def example():
    """The full example TOML of docs/inputs.md (kept in sync by this test)."""
    text = re.search(r"```toml\n(.*?)```", DOC.read_text(), re.S).group(1)
    return tomllib.loads(text)


@pytest.fixture(scope="module")
def spec(example):
    return parse_liftoff_spec(example, "liftoff.toml", IN_LBF_S, NODES, WEIGHT_LBF)


def _with(example, path, value):
    t = copy.deepcopy(example)
    *head, last = path
    d = t
    for k in head:
        d = d[k]
    if value is None:
        del d[last]
    else:
        d[last] = value
    return t


def test_example_parses(spec):
    assert [e.name for e in spec.engines] == ["booster_1", "booster_2", "sustainer"]
    assert spec.dt == 0.002 and spec.time[-1] == pytest.approx(3.0)
    assert spec.release.method.name == "controlled"
    assert spec.engines[0].arm == 36.0 and spec.engines[0].azimuth == pytest.approx(np.pi / 2)
    assert spec.engines[2].buildup.params["ignition_delay"].lower == pytest.approx(0.04)


def test_case_rebuilt_alone_equals_batch_and_larger_campaign(spec):
    batch = make_batch(spec, np.arange(130, 140))
    alone = make_case(spec, 137)
    from_batch = batch.case(7)
    bigger = make_case(type(spec)(**{**spec.__dict__, "plan": type(spec.plan)(
        "random", spec.plan.seed, 2000, spec.plan.correlations)}), 137)
    for other in (from_batch, bigger):
        assert other.parameters == alone.parameters
        for plane in ("axial", "pitch", "yaw"):
            a, b = getattr(alone, plane), getattr(other, plane)
            assert a.dof_names == b.dof_names
            np.testing.assert_array_equal(a.values, b.values)
    assert alone.events == from_batch.events
    assert alone.parameters == {k: v for k, v in draw_all(spec.parameters, spec.plan)
                                .iloc[137].items() if k != "case_id"}


def test_case_forces_physics(spec):
    c = make_case(spec, 5)
    p = c.parameters
    assert c.axial.dof_names == ("65:x", "53:x", "70:x")
    t = c.axial.t
    end = -1
    # steady thrust of the two boosters on node 65 (curve final value x amplitude scale)
    assert c.axial["65:x"][end] == pytest.approx(2 * 165_000.0, rel=0.02)
    # sustainer misalignment: lateral force = T sin(pitch), T = axial / cos, at its gimbal
    sy = np.sin(p["engines.sustainer.misalignment.pitch"])
    sz = np.sin(p["engines.sustainer.misalignment.yaw"])
    tot = c.axial["53:x"] / np.sqrt(1 - sy**2 - sz**2)
    np.testing.assert_allclose(c.pitch["52:y"], sy * tot, rtol=1e-12, atol=1e-9)
    assert "53:y" not in c.pitch.dof_names
    # controlled release: the clamp holds until motion start; its static estimate P makes
    # thrust + the whole launcher force (70:x holds aux arm + rise-off - arm weight, the
    # clamp is -P) equal the weight there: no net force before the vehicle moves (the old
    # preload, thrust - weight, left the 3,000 lbf arm weight unbalanced)
    assert c.clamp_until == pytest.approx(c.events["motion_start"])
    assert c.events["motion_start"] == pytest.approx(c.events["release"]
                                                     + p["release.motion_delay"])
    k = int(np.searchsorted(t, c.events["motion_start"])) - 1  # last step before motion
    thrust_m = np.interp(c.clamp_until, t, c.axial["65:x"] + c.axial["53:x"])
    other = c.axial["70:x"][k]
    assert other == pytest.approx(p["release.aux_arm_force"] + p["release.riseoff_force"]
                                  - p["release.arm_weight"])
    assert thrust_m + other - c.preload == pytest.approx(WEIGHT_LBF, rel=1e-12)
    # the holddown keeps the clamp force until motion start, then bleeds it off
    shape = c.holddown_shape
    assert np.all(shape[t <= c.events["motion_start"] - spec.dt] == 1.0)
    j = int(np.searchsorted(t, c.events["arm_disconnect"])) - 2
    assert 0.0 < shape[j] < 0.1 and shape[-1] == 0.0
    assert c.axial["70:x"][-1] == 0.0
    # boosters at +/-z: differential thrust moment in the yaw plane only, at the thrust
    # structure node (moment_node 57); the misalignment forces at the gimbal (64)
    assert np.abs(c.pitch["57:rz"]).max() < 1e-6 * np.abs(c.yaw["57:ry"]).max()  # cos(90 deg) ~ 6e-17
    assert "65:ry" not in c.yaw.dof_names and "64:ry" not in c.yaw.dof_names
    assert np.abs(c.yaw["64:z"]).max() > 0
    # unsymmetric release: moment only while one arm still holds
    m = c.pitch["70:rz"]
    on = t[np.abs(m) > 0]
    if p["release.unsymmetric.delay"] > spec.dt:
        assert on.min() >= c.events["motion_start"] - spec.dt
        assert on.max() <= c.events["arm_disconnect"] + p["release.unsymmetric.delay"] + spec.dt


def test_engine_load_path_nodes(example):
    """The misalignment force goes to ``lateral_node``, the offset-thrust moment to
    ``moment_node`` (default ``lateral_node``, which defaults to ``node``)."""
    t = _with(example, ("engines", "booster_1", "moment_node"), None)
    t = _with(t, ("engines", "booster_1", "lateral_node"), None)
    spec = parse_liftoff_spec(t, "liftoff.toml", IN_LBF_S, NODES, WEIGHT_LBF)
    e1, e2 = spec.engines[0], spec.engines[1]
    assert (e1.node, e1.lateral_node, e1.moment_node) == ("65", "65", "65")
    assert (e2.node, e2.lateral_node, e2.moment_node) == ("65", "64", "57")
    c = make_case(spec, 3)
    # each booster's arm x axial thrust lands on its own moment node: booster_1 (+z) on
    # 65, booster_2 (-z) on 57; M_y = +z F_x
    assert c.yaw["65:ry"] == pytest.approx(36.0 * _engine_axial(spec, 0, c), rel=1e-12)
    assert c.yaw["57:ry"] == pytest.approx(-36.0 * _engine_axial(spec, 1, c), rel=1e-12)
    bad = _with(example, ("engines", "booster_1", "moment_node"), "999")
    with pytest.raises(InputError, match=r"\[engines.booster_1\] moment_node: expected a node "
                                         r"of the model .*found '999'"):
        parse_liftoff_spec(bad, "liftoff.toml", IN_LBF_S, NODES, WEIGHT_LBF)


def _engine_axial(spec, k, case):
    """Axial thrust of engine k of a one-case forcing (thrust x misalignment cosine)."""
    from mcloads.inputs.forcing import _direction, engine_thrust
    from mcloads.inputs.sampling import draw_cases

    df = draw_cases(spec.parameters, spec.plan, np.array([case.case_id]))
    thrust, _, _ = engine_thrust(spec.engines[k], spec.time, df)
    c_x, _, _ = _direction(spec.engines[k], df)
    return (np.asarray(c_x) * thrust)[0]


def test_engine_node_not_in_model_rejected(example):
    bad = _with(example, ("engines", "sustainer", "node"), "99")
    with pytest.raises(InputError, match=r"liftoff.toml: \[engines.sustainer\] node: expected a node "
                                         r"of the model .*found '99'"):
        parse_liftoff_spec(bad, "liftoff.toml", IN_LBF_S, NODES, WEIGHT_LBF)


def test_unknown_keys_rejected(example):
    bad = _with(example, ("engines", "booster_1", "arm_parsec"), 1.0)
    bad = _with(bad, ("release", "hold"), 1.0)
    with pytest.raises(InputError) as err:
        parse_liftoff_spec(bad, "liftoff.toml", IN_LBF_S, NODES, WEIGHT_LBF)
    msg = str(err.value)
    assert "[engines.booster_1] arm_parsec" in msg and "[release] hold" in msg


def test_nested_distribution_error_names_key_path(example):
    bad = _with(example, ("engines", "booster_1", "start_delay"),
                {"dist": "normal", "mean": 0.0, "std": -0.01, "unit": "s"})
    with pytest.raises(InputError, match=re.escape(
            "liftoff.toml: [engines.booster_1.start_delay] std: expected a number >= 0 (s), "
            "found -0.01")):
        parse_liftoff_spec(bad, "liftoff.toml", IN_LBF_S, NODES, WEIGHT_LBF)


@pytest.mark.parametrize("path, value, text", [
    (("engines", "sustainer", "buildup", "damping"), {"dist": "uniform", "lower": 0.5, "upper": 1.5},
     r"\[engines.sustainer.buildup.damping\]: expected values within \[0.0, 1.0\)"),
    (("engines", "booster_1", "buildup", "curve"), {"dist": "choice", "choices": ["booster_z"]},
     r"\[engines.booster_1.buildup.curve\]: expected curve names"),
    (("release", "method"), "catapult", r"\[release\] method: expected one of"),
    (("release", "aux_arm_force"), None, r"\[release\] aux_arm_force: expected a random variable"),
    (("inputs", "sampling", "correlate"), [{"parameters": ["engines.x.y", "release.hold_time"],
                                            "rank_correlation": [[1, 0.2], [0.2, 1]]}],
     r"correlate\[0\] parameters: expected names of declared random parameters"),
])
def test_bad_spec_values_rejected(example, path, value, text):
    with pytest.raises(InputError, match=text):
        parse_liftoff_spec(_with(example, path, value), "liftoff.toml", IN_LBF_S, NODES, WEIGHT_LBF)


def test_free_release_case(example):
    t = _with(example, ("release",), {"method": "free", "node": "70"})
    spec = parse_liftoff_spec(t, "liftoff.toml", IN_LBF_S, NODES, WEIGHT_LBF)
    c = make_case(spec, 0)
    assert not c.axial["70:x"].any()
    total = c.axial["65:x"] + c.axial["53:x"]
    k = np.searchsorted(c.axial.t, c.events["liftoff_estimate"])
    assert total[k - 1] < WEIGHT_LBF <= total[k]


def test_manifest_round_trip(spec, tmp_path):
    df = draw_all(spec.parameters, spec.plan)
    units = manifest_units(spec.parameters)
    path = write_manifest(df, tmp_path / "manifest.parquet", units)
    back, units_back = read_manifest(path)
    assert units_back == units and units["release.hold_time"] == "s"
    assert list(back.columns) == list(df.columns)
    for col in df.columns:
        assert back[col].tolist() == df[col].tolist()
    assert [p.name for p in tmp_path.iterdir()] == ["manifest.parquet"]  # no temp file left


def test_manifest_records_the_declared_distributions(tmp_path):
    import json

    import pandas as pd
    import pyarrow.parquet as pq
    from scipy import stats

    from mcloads.inputs.distributions import Choice, Constant, Normal
    from mcloads.inputs.manifest import DECLARED_KEY, declared_distributions, write_manifest

    params = {"a": Normal(0.0, 2.0, "s"), "b": Choice(("x", "y"), (0.25, 0.75), "-"),
              "c": Constant(3.0, "lbf"), "d": Constant("curve_a", "-")}
    decl = declared_distributions(params)
    assert decl["a"]["kind"] == "continuous"
    x = np.array(decl["a"]["x"])
    np.testing.assert_allclose(decl["a"]["pdf"], stats.norm(0, 2).pdf(x))
    assert x[0] == pytest.approx(stats.norm(0, 2).ppf(1e-3))
    assert decl["b"] == {"dist": "Choice", "kind": "choice", "choices": ["x", "y"],
                         "probabilities": [0.25, 0.75]}
    assert decl["c"]["value"] == 3.0
    assert decl["d"]["value"] == "curve_a"  # a constant curve name (was float(): a traceback)
    df = pd.DataFrame({"case_id": [0], "a": [0.1], "b": ["x"], "c": [3.0], "d": ["curve_a"]})
    path = write_manifest(df, tmp_path / "m.parquet", {"case_id": "-", "a": "s", "b": "-", "c": "lbf",
                                                       "d": "-"},
                          decl)
    assert json.loads(pq.read_schema(path).metadata[DECLARED_KEY]) == decl


def test_release_node_missing_without_a_vehicle_is_an_error(example):
    # no node and no vehicle whose launcher role could give it: an error, also without
    # model nodes; only a campaign whose vehicle file failed (its own error) is spared it
    bad = _with(example, ("release", "node"), None)
    for nodes in (NODES, None):
        with pytest.raises(InputError, match=r"\[release\] node: expected a node name \(the "
                                             r"vehicle names no launcher node\)"):
            parse_liftoff_spec(bad, "liftoff.toml", IN_LBF_S, nodes, WEIGHT_LBF)
