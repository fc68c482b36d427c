"""Worst-on-worst reference (issue 15 item 6; S66 Sec. 4.5.1/4.5.3).

References: an additive toy response whose worst combination is known in closed form (each
input at its adverse limit: the quantile P or 1 - P of its marginal from scipy, the adverse
direction of a cyclic angle, the adverse choice), where the superposed estimate must equal
the combined case exactly; and on the embedded default campaign, the ordering a
deterministic envelope must satisfy (nominal <= one-at-a-time <= worst-on-worst) and the
superposed estimate against the combined cases.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

from mcloads.campaign.worst import (DIRECTIONS, compare, factors, is_cyclic,
                                    worst_case_table)
from mcloads.inputs.distributions import Choice, Constant, Normal, TruncNormal, Uniform
from mcloads.inputs.sampling import SamplingPlan, draw_cases

P = 0.99865


@dataclass(frozen=True)
class ToySpec:
    parameters: dict
    plan: SamplingPlan


@dataclass
class ToyBatch:
    extrema: pd.DataFrame


@dataclass
class ToyContext:
    """A batch context whose item ``y`` is additive in the inputs:
    y = 3 a - 2 b + 5 cos(theta - 1.0) + {x: 0, y: 4, z: -1}[c] + 7 k."""

    spec: ToySpec
    items: pd.DataFrame

    def run_batch(self, ids):
        d = draw_cases(self.spec.parameters, self.spec.plan, ids)
        y = (3 * d["a"] - 2 * d["b"] + 5 * np.cos(d["theta"] - 1.0)
             + d["c"].map({"x": 0.0, "y": 4.0, "z": -1.0}) + 7 * d["k"])
        # max and min of a "history": the additive response plus/minus a fixed half-range
        return ToyBatch(pd.DataFrame({"case_id": d["case_id"], "item": "y",
                                      "max": y + 1.0, "min": y - 1.0}))


def _toy():
    params = {"a": Normal(0.0, 1.0), "b": TruncNormal(1.0, 0.2, 0.6, 1.4),
              "theta": Uniform(0.0, 2 * np.pi, unit="rad"),
              "c": Choice(("x", "y", "z"), (0.5, 0.25, 0.25)), "k": Constant(2.0)}
    items = pd.DataFrame({"item": ["y"], "label": ["toy load"], "unit": ["lbf"],
                          "part": ["total"], "interface": ["toy"]})
    return ToyContext(ToySpec(params, SamplingPlan("random", 1, 10)), items)


def test_additive_toy_matches_the_closed_form():
    from scipy import stats

    table, meta = worst_case_table(_toy(), P)
    rows = table.set_index("side")
    z = stats.norm.ppf(P)
    b_lo = stats.truncnorm((0.6 - 1) / 0.2, (1.4 - 1) / 0.2, 1.0, 0.2).ppf(1 - P)
    b_hi = stats.truncnorm((0.6 - 1) / 0.2, (1.4 - 1) / 0.2, 1.0, 0.2).ppf(P)
    # cyclic theta at 16 directions k * 22.5 deg: the best is the one nearest 1.0 rad
    ang = np.arange(DIRECTIONS) * 2 * np.pi / DIRECTIONS
    cos_best, cos_worst = np.cos(ang - 1.0).max(), np.cos(ang - 1.0).min()
    nominal = 3 * 0 - 2 * 1.0 + 5 * np.cos(np.pi - 1.0) + 0.0 + 14.0
    hi = 3 * z - 2 * b_lo + 5 * cos_best + 4.0 + 14.0 + 1.0
    lo = -3 * z - 2 * b_hi + 5 * cos_worst - 1.0 + 14.0 - 1.0
    np.testing.assert_allclose(rows.loc["max", "nominal"], nominal + 1.0, rtol=1e-12)
    np.testing.assert_allclose(rows.loc["max", "combined"], hi, rtol=1e-12)
    np.testing.assert_allclose(rows.loc["min", "combined"], lo, rtol=1e-12)
    # additive: the superposed estimate is the combined case exactly
    np.testing.assert_allclose(rows["superposed"], rows["combined"], rtol=1e-12)
    np.testing.assert_allclose(rows["worst"], rows["combined"], rtol=1e-12)
    assert set(rows["n_adverse"]) == {4}  # a, b, theta, c; the constant k is not a factor
    assert "c=y" in rows.loc["max", "settings"] and "c=z" in rows.loc["min", "settings"]
    # stage 1: nominal + 2 + 2 + 16 + 3 candidates
    assert meta["stage1_cases"] == 1 + 2 + 2 + DIRECTIONS + 3
    assert meta["combined_cases"] == 2


def test_factors_and_cyclic_detection():
    params = _toy().spec.parameters
    assert is_cyclic(params["theta"]) and not is_cyclic(Uniform(0.0, 1.0, unit="rad"))
    facs, held = factors({**params, "many": Choice(tuple(f"s{i}" for i in range(80)),
                                                   (1 / 80,) * 80)}, P)
    assert [f.names for f in facs] == [("a",), ("b",), ("theta",), ("c",)]
    assert held and held[0][0] == "many"
    two = factors({"c1": Choice(("p", "q"), (0.5, 0.5)), "c2": Choice(("p", "q"), (0.5, 0.5))},
                  P)[0]
    assert len(two) == 1 and two[0].names == ("c1", "c2") and len(two[0].candidates) == 4


def test_an_input_without_limits_is_not_combined():
    """A choice among many records (a sounding database) has no limits: no reference,
    and the metadata says why (flight winds: 99 soundings)."""
    ctx = _toy()
    params = {**ctx.spec.parameters, "winds.sounding": Choice(tuple(f"s{i}" for i in range(99)),
                                                              (1 / 99,) * 99)}
    table, meta = worst_case_table(ToyContext(ToySpec(params, ctx.spec.plan), ctx.items), P)
    assert not len(table) and "winds.sounding: 99 choices" in meta["not_built"]
    from mcloads.campaign.worst import summary_line

    assert "not built" in summary_line(table, meta)


def test_compare_excursion_ratio():
    table, _ = worst_case_table(_toy(), P)
    t = table.set_index("side")
    st = pd.DataFrame({"item": ["y"], "design_max": [t.loc["max", "nominal"]],
                       "design_min": [t.loc["min", "worst"]], "max": [0.0], "min": [0.0]})
    c = compare(table, st).set_index("side")
    assert c.loc["max", "ratio"] == 0.0 and c.loc["min", "ratio"] == 1.0
    # a design value flagged beyond 10x the observed extreme is not a design value: no ratio
    c = compare(table, st.assign(design_flag_min="beyond-10x")).set_index("side")
    assert c.loc["max", "ratio"] == 0.0 and np.isnan(c.loc["min", "ratio"])


@pytest.fixture(scope="module")
def default_worst(default_campaign_dir):
    from mcloads.campaign.config import load_config
    from mcloads.campaign.events import build_context

    cfg = load_config(None)
    table, meta = worst_case_table(build_context(cfg), cfg.statistics.probability)
    stats = pd.read_parquet(default_campaign_dir / "statistics.parquet")
    return table, meta, stats


def test_default_campaign_envelope_ordering(default_worst):
    """Every interface item and side orders nominal <= one-at-a-time <= worst-on-worst
    (the combined case included), and the statistical P99.865/90 design value of the
    64-case campaign lies inside the larger of the two deterministic references.

    Measured (default vehicle, 48 lateral modes): 101 one-at-a-time cases, 35-37 combined
    ones; design excursion / worst-on-worst excursion 0.25 (Sta 412 pitch shear max) to
    1.26 (Sta 412 compression-side PEQ: one of the 64 random cases, -69,513 lbf, lies beyond
    the worst-on-worst -68,399: the liftoff response is not monotone in the inputs, so the
    greedy combination of limits is not an upper bound); design / superposed 0.23-1.32
    (superposition is not one either: pitch items)."""
    table, meta, stats = default_worst
    assert meta["stage1_cases"] > 60 and meta["combined_cases"] >= 10
    sign = np.where(table["side"] == "max", 1.0, -1.0)
    tol = 1e-9 * table[["nominal", "worst"]].abs().max(axis=1)
    assert np.all(sign * (table["oat_worst"] - table["nominal"]) >= -tol)
    assert np.all(sign * (table["worst"] - table["oat_worst"]) >= -tol)
    assert np.all(sign * (table["worst"] - table["combined"]) >= -tol)
    interfaces = set(stats.loc[stats["interface"].fillna("") != "", "item"])
    assert set(table["item"]) <= interfaces
    assert {"M_21-22_at21:res", "M_12-13_at12:res", "PEQ_21-22_at21:comp"} <= set(table["item"])
    c = compare(table, stats)
    ok = c[np.isfinite(c["ratio"])]
    assert len(ok) > 20
    sup = (ok["design"] - ok["nominal"]) / (ok["superposed"] - ok["nominal"])
    inside = np.minimum(ok["ratio"], sup) <= 1.0
    assert inside.all(), ok.loc[~inside, ["item", "side", "ratio"]]


def test_default_campaign_booster_curve_pairing_is_a_factor(default_worst):
    table, meta, _ = default_worst
    joint = [f for f in meta["factors"] if len(f["names"]) == 2]
    assert joint and len(joint[0]["candidates"]) == 16  # 4 x 4 booster curve pairs
    yaw = table[(table["item"] == "M_21-22_at21:yaw") & (table["side"] == "max")].iloc[0]
    assert "buildup.curve" in yaw["settings"]


def test_the_process_path_writes_the_in_process_table(reference_dir, fresh_copy):
    """``mcloads stats`` runs the reference in a spawned process beside the statistics
    (issue 17 item 5): the same table, metadata and file bytes as ``write_worst_case`` in
    this process (both pin BLAS to one thread), and a stored current table is reused."""
    from mcloads.campaign.store import FILES
    from mcloads.campaign.worst import WorstCaseProcess, stored_worst_case, write_worst_case

    a, b = fresh_copy(reference_dir, "in-process"), fresh_copy(reference_dir, "process")
    for d in (a, b):
        (d / FILES["worst_case"]).unlink(missing_ok=True)
    job = WorstCaseProcess(b)  # starts at once: runs while this process computes its own
    table, meta = write_worst_case(a)
    t2, m2 = job.result()
    assert len(table) and meta["combined_cases"] > 0
    pd.testing.assert_frame_equal(t2, table)
    assert m2 == meta
    assert (a / FILES["worst_case"]).read_bytes() == (b / FILES["worst_case"]).read_bytes()
    stored = stored_worst_case(b)
    assert stored is not None and stored[1] == meta


def test_the_process_path_raises_the_in_process_error(tmp_path):
    """An error in the child reaches the caller as in this process: an InputError stays an
    InputError with its message and attributes (the CLI's exit code and line)."""
    from mcloads.campaign.worst import WorstCaseProcess, write_worst_case
    from mcloads.models.errors import InputError

    with pytest.raises(InputError) as here:
        write_worst_case(tmp_path)
    with pytest.raises(InputError) as there:
        WorstCaseProcess(tmp_path).result()
    assert type(there.value) is type(here.value) and str(there.value) == str(here.value)
    assert (there.value.where, there.value.expected) == (here.value.where, here.value.expected)
    assert "write_worst_case" in str(there.value.__cause__)  # the child's traceback
