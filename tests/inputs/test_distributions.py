"""Random-variable parsing, unit conversion and validation (mcloads.inputs.distributions)."""

import numpy as np
import pytest
from scipy import stats

from mcloads.inputs.distributions import (LABEL, Choice, Constant, LogNormal, Normal, Rayleigh,
                                          Triangular, TruncNormal, Uniform, parse_distribution)
from mcloads.models.errors import InputError
from mcloads.models.units import IN_LBF_S, M_N_S

W = "liftoff.toml: [engines.booster_1.start_delay]"


def test_normal_converts_ms_to_s():
    d = parse_distribution({"dist": "normal", "mean": 0.0, "std": 5.0, "unit": "ms"}, W,
                           IN_LBF_S, "time")
    assert d == Normal(0.0, 0.005, "s")


def test_force_in_kn_to_lbf():
    d = parse_distribution({"dist": "uniform", "lower": 1.0, "upper": 2.0, "unit": "kN"}, W,
                           IN_LBF_S, "force")
    assert d.lower == pytest.approx(1000.0 / 4.4482216152605, rel=1e-12)
    assert d.unit == "lbf"


def test_bare_number_is_constant_in_system_units():
    assert parse_distribution(0.25, W, M_N_S, "time") == Constant(0.25, "s")
    assert parse_distribution("booster_a", W, IN_LBF_S, LABEL) == Constant("booster_a", "-")


@pytest.mark.parametrize("table, cls", [
    ({"dist": "truncnormal", "mean": 1, "std": 0.1, "lower": 0.9, "upper": 1.2}, TruncNormal),
    ({"dist": "lognormal", "median": 2, "sigma_log": 0.2}, LogNormal),
    ({"dist": "triangular", "lower": 0, "mode": 1, "upper": 3}, Triangular),
    ({"dist": "rayleigh", "scale": 0.5}, Rayleigh),
    ({"dist": "constant", "value": 3}, Constant),
])
def test_ppf_matches_scipy(table, cls):
    d = parse_distribution(table, W, IN_LBF_S, "dimensionless")
    assert isinstance(d, cls)
    u = np.linspace(0.01, 0.99, 17)
    if cls is Constant:
        assert np.all(d.ppf(u) == 3.0)
    else:
        np.testing.assert_allclose(d.ppf(u), d.scipy_dist().ppf(u), rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(d.cdf(d.ppf(u)), u, rtol=1e-9)


def test_choice_of_names_and_weights():
    d = parse_distribution({"dist": "choice", "choices": ["a", "b", "c"], "weights": [1, 0, 3]},
                           W, IN_LBF_S, LABEL)
    assert isinstance(d, Choice) and d.probabilities == (0.25, 0.0, 0.75)
    assert list(d.ppf([0.1, 0.3, 0.99])) == ["a", "c", "c"]


def test_negative_std_rejected_naming_key():
    with pytest.raises(InputError, match=r"start_delay\] std: expected a number >= 0 \(s\), found -0.01"):
        parse_distribution({"dist": "normal", "mean": 0.0, "std": -0.01, "unit": "s"}, W,
                           IN_LBF_S, "time")


def test_lower_above_upper_rejected():
    with pytest.raises(InputError, match=r"start_delay\] lower: expected lower < upper"):
        parse_distribution({"dist": "uniform", "lower": 2.0, "upper": 1.0, "unit": "s"}, W,
                           IN_LBF_S, "time")
    with pytest.raises(InputError, match="lower < upper"):
        parse_distribution({"dist": "truncnormal", "mean": 0, "std": 1, "lower": 1, "upper": 0,
                            "unit": "s"}, W, IN_LBF_S, "time")


@pytest.mark.parametrize("table, text", [
    ({"dist": "normal", "mean": 0, "std": 1, "unit": "s", "sd": 1}, r"\] sd: expected one of the keys"),
    ({"dist": "gauss", "mean": 0}, r"\] dist: expected one of"),
    ({"dist": "normal", "mean": 0, "std": 1}, r"\] unit: expected a unit of a time"),
    ({"dist": "normal", "mean": 0, "std": 1, "unit": "lbf"}, r"\] unit: expected a unit of a time"),
    ({"dist": "normal", "mean": "x", "std": 1, "unit": "s"}, r"\] mean: expected a finite number"),
    ({"dist": "choice", "choices": [1, 2], "weights": [0, 0], "unit": "s"}, r"\] weights: expected 2 numbers"),
    ({"dist": "triangular", "lower": 0, "mode": 3, "upper": 2, "unit": "s"}, "lower <= mode <= upper"),
    ({"dist": "lognormal", "median": -1, "sigma_log": 0.1, "unit": "s"}, r"\] median: expected a number > 0"),
])
def test_bad_tables_rejected(table, text):
    with pytest.raises(InputError, match=text):
        parse_distribution(table, W, IN_LBF_S, "time")


def test_several_problems_reported_together():
    with pytest.raises(InputError) as err:
        parse_distribution({"dist": "normal", "mean": 0, "std": 1, "foo": 1, "bar": 2}, W,
                           IN_LBF_S, "time")
    assert "foo" in str(err.value) and "bar" in str(err.value) and "unit" in str(err.value)


def test_quantity_string_is_a_converted_constant():
    from mcloads.inputs.distributions import Constant, parse_distribution
    from mcloads.models.units import IN_LBF_S

    d = parse_distribution("734 kN", "f.toml: [engines.s.buildup] steady_thrust", IN_LBF_S, "force")
    assert isinstance(d, Constant) and d.unit == "lbf"
    assert d.value == pytest.approx(734e3 / 4.4482216152605)
    with pytest.raises(Exception, match=r"steady_thrust: expected a force unit"):
        parse_distribution("734 s", "f.toml: [engines.s.buildup] steady_thrust", IN_LBF_S, "force")


def test_truncated_normal_freezes_its_scipy_law_once_with_the_same_draws():
    """The frozen scipy law is built once per distribution (freezing costs ~2 ms a batch)
    and survives pickling; draws are the bits of a freshly frozen law's."""
    import pickle

    import numpy as np

    from mcloads.inputs.distributions import TruncNormal

    d = TruncNormal(1.0, 2.0, -1.0, 3.0)
    u = np.linspace(0.01, 0.99, 17)
    assert d._frozen is d._frozen
    np.testing.assert_array_equal(d.ppf(u), d.scipy_dist().ppf(u))
    e = pickle.loads(pickle.dumps(d))
    assert e == d and hash(e) == hash(d)
    np.testing.assert_array_equal(e.ppf(u), d.ppf(u))
