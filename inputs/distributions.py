"""Random variables declared in a campaign file, as frozen dataclasses working on uniforms.

A random variable is written in TOML as a table with a ``dist`` key, or as a bare number
(a constant in the campaign unit system)::

    start_delay = {dist = "normal", mean = 0.0, std = 5.0, unit = "ms"}
    rise_time   = {dist = "truncnormal", mean = 0.35, std = 0.03, lower = 0.25, upper = 0.45, unit = "s"}
    overshoot   = {dist = "uniform", lower = 0.02, upper = 0.08}
    frequency   = {dist = "lognormal", median = 9.0, sigma_log = 0.1, unit = "Hz"}
    hold_time   = {dist = "triangular", lower = 1.0, mode = 1.5, upper = 2.5, unit = "s"}
    magnitude   = {dist = "rayleigh", scale = 0.1, unit = "deg"}
    arm_weight  = {dist = "constant", value = 2.0, unit = "kN"}
    curve       = {dist = "choice", choices = ["booster_1", "booster_2"], weights = [1, 1]}
    damping     = 0.3          # bare number: constant, in the campaign system's unit

Values are converted to the campaign unit system at parse time; the caller names the
dimension the parameter must have (``"time"``, ``"force"``, ``"angle"``, ...), or
``LABEL`` for string-valued parameters (curve names). Every distribution has
``ppf(u)`` (inverse CDF on uniforms in (0, 1), vectorised), so all samplers (plain random,
Latin hypercube, Sobol', Gaussian copula) work through uniforms; ``cdf`` and
``scipy_dist()`` are there for tests and reports.

The lognormal is declared by its ``median`` [unit] and ``sigma_log`` [-] (the standard
deviation of the natural log), the only accepted form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy import special, stats

from mcloads.models.errors import InputError, InputErrors, Problems  # noqa: F401 (Problems: re-exported)
from mcloads.models.units import UnitError, UnitSystem, parse_quantity, to_system

LABEL = "label"
"""Pseudo-dimension of string-valued parameters (e.g. thrust-curve names)."""

_U_EPS = 2.0**-53


def _clip_u(u) -> np.ndarray:
    """Uniforms clipped into the open interval (0, 1)."""
    return np.clip(np.asarray(u, dtype=float), _U_EPS, 1.0 - _U_EPS)


# Validation helpers shared by the inputs modules -------------------------------------
def subkey(where: str, key: str) -> str:
    """``"f.toml: [a.b]"`` + ``"c"`` -> ``"f.toml: [a.b.c]"`` (else appends ``" [c]"``)."""
    if where.endswith("]") and "[" in where:
        return f"{where[:-1]}.{key}]"
    return f"{where} [{key}]"


def is_number(x) -> bool:
    """True for int/float (not bool), finite."""
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def check_keys(table: dict, allowed, where: str, problems: Problems, required=()) -> None:
    """Record unknown and missing keys of ``table``."""
    for key in table:
        if key not in allowed:
            problems.add(f"{where} {key}", f"one of the keys {sorted(allowed)}", key,
                         detail="unknown key")
    for key in required:
        if key not in table:
            problems.add(f"{where} {key}", "this key to be present", None, detail="missing key")


REQUIRED = object()
"""``default`` of :func:`name_value` for a required key."""


def choices_text(choices) -> str:
    """``"one of ['a', 'b']"`` (the list in the given order)."""
    return f"one of {list(choices)}"


def name_error(value, choices, where: str, expected: str | None = None,
               missing_detail: str | None = "missing key") -> InputError | None:
    """The one problem of a value that must be a name (a string among ``choices``).

    The type is checked before any lookup, so a list, a table or a number where a name
    belongs is one clear error (``expected a name (one of ['a', 'b']), found ['a']``),
    never a TypeError of an unhashable dict key. ``choices`` None: any string. ``value``
    None: a missing key (``missing_detail``). None when the value is fine.
    """
    what = expected or (choices_text(choices) if choices is not None else "a name (string)")
    if value is None:
        return InputError(where, what, None, detail=missing_detail)
    if not isinstance(value, str):
        return InputError(where, what if what.startswith("a name") else f"a name ({what})",
                          value)
    if choices is not None and value not in choices:
        return InputError(where, what, value)
    return None


def name_value(table, key: str, choices, where: str, problems: Problems, *,
               default=REQUIRED, expected: str | None = None,
               missing_detail: str | None = "missing key"):
    """``table[key]`` checked as a name among ``choices`` (None: any string), or ``default``
    when absent; None (one problem recorded in ``problems``, at ``"<where> <key>"``) when it
    is missing and required, not a string or not a choice. The one reader of every
    name-valued key of the inputs layer (dist, method, model, range, autopilot, ...)."""
    if not isinstance(table, dict) or key not in table:
        if default is not REQUIRED:
            return default
        value = None
    else:
        value = table[key]
    err = name_error(value, choices, f"{where} {key}", expected, missing_detail)
    if err is not None:
        problems.extend(err)
        return None
    return value


KEY_UNIT_ALIASES = {"ft_s": "ft/s", "m_s": "m/s", "in_s": "in/s"}
"""Unit spellings allowed in key names where the unit has a slash (``amplitude_ft_s``)."""


def _key_unit(suffix: str, units) -> str | None:
    """The unit named by a key suffix (``"ms"``, ``"ft_s"`` -> ``"ft/s"``), or None."""
    from mcloads.models.units import UNITS

    if units is not None:
        return units.get(suffix)
    unit = KEY_UNIT_ALIASES.get(suffix, suffix)
    return unit if unit in UNITS else None


def suffixed_keys(table, base: str, units=None) -> list[str]:
    """The keys ``<base>_<unit>`` of ``table`` (``t_start_s``, ``arm_in``), in file order;
    ``units``: ``{suffix: unit}`` allowed (default every unit of :mod:`mcloads.models.units`,
    with :data:`KEY_UNIT_ALIASES`)."""
    if not isinstance(table, dict):
        return []
    n = len(base) + 1
    return [k for k in table if isinstance(k, str) and k.startswith(base + "_")
            and _key_unit(k[n:], units) is not None]


def suffixed_value(table, base: str, dimension: str, system: UnitSystem, where: str,
                   problems: Problems, *, default=REQUIRED, used=None, units=None,
                   power: int = 1, minimum: float | None = None, exclusive: bool = False,
                   what: str = "a number"):
    """The one reader of unit-suffixed keys (``t_start_s``, ``arm_in``, ``diameter_in``,
    ``reference_area_ft2``) of every event: the value converted to ``system``.

    Two spellings of one setting (``t_start_s`` and ``t_start_ms``) are one error; so are
    a unit of another dimension, a value that is not a finite number, and a value below
    ``minimum`` (``exclusive``: at or below it: a length, wavelength, diameter or area
    that must be > 0). On any problem (one message, at ``"<where> <key>"``) the result is
    ``default`` (None for a required key); an absent key gives ``default`` or, required,
    a missing-key problem. ``used`` (a set) collects the keys read; ``units`` restricts the
    suffixes (``{suffix: unit}``); ``power``: the value's dimension is ``dimension **
    power`` (2 for an area given in length units squared).
    """
    from mcloads.models.units import UNITS

    bad = None if default is REQUIRED else default
    found = suffixed_keys(table, base, units)
    if used is not None:
        used.update(found)
    label = system.label(dimension) + ("" if power == 1 else str(power))
    if not found:
        if default is REQUIRED:
            problems.add(f"{where} {base}_<unit>", f"{what} with the unit in the key (a "
                         f"{dimension}{'' if power == 1 else f'^{power}'}), e.g. "
                         f"{base}_{label.replace('/', '_')}", None, detail="missing key")
        return bad
    if len(found) > 1:
        problems.add(f"{where} {', '.join(found)}", f"one key for {base} (one unit)", found,
                     detail="two spellings of one setting")
        return bad
    key = found[0]
    unit, value = _key_unit(key[len(base) + 1:], units), table[key]
    if UNITS[unit][0] != dimension:
        problems.add(f"{where} {key}", f"a unit of a {dimension} in the key name", unit)
        return bad
    if not is_number(value):
        problems.add(f"{where} {key}", f"{what} (finite)", value)
        return bad
    x = float(value) * to_system(unit, system, dimension) ** power
    if minimum is not None and (x <= minimum if exclusive else x < minimum):
        problems.add(f"{where} {key}", f"{what} {'>' if exclusive else '>='} {minimum:g}",
                     value)
        return bad
    return x


def unit_factor(unit, dimension: str, system: UnitSystem, where: str) -> float:
    """Factor from ``unit`` to ``system``; InputError on an unknown or wrong-dimension unit."""
    if not isinstance(unit, str):
        raise InputError(where, f"a unit name (string) of a {dimension}", unit)
    try:
        return to_system(unit, system, dimension)
    except UnitError as err:
        raise InputError(where, f"a unit of a {dimension}", unit, detail=str(err)) from None


# Distributions -----------------------------------------------------------------------
@dataclass(frozen=True)
class Constant:
    """A fixed value (number in system units, or a string label)."""

    value: Any
    unit: str = "-"

    def ppf(self, u):
        u = np.asarray(u, dtype=float)
        if isinstance(self.value, str):
            return np.full(u.shape, self.value, dtype=object)
        return np.full(u.shape, float(self.value))

    def cdf(self, x):
        return (np.asarray(x, dtype=float) >= self.value).astype(float)

    def scipy_dist(self):
        return stats.rv_discrete(values=([float(self.value)], [1.0]))

    @property
    def nominal(self):
        return self.value


@dataclass(frozen=True)
class Normal:
    """Normal with ``mean`` and ``std`` [system unit]."""

    mean: float
    std: float
    unit: str = "-"

    def ppf(self, u):
        return self.mean + self.std * special.ndtri(_clip_u(u))

    def cdf(self, x):
        return self.scipy_dist().cdf(x)

    def scipy_dist(self):
        return stats.norm(self.mean, self.std)

    @property
    def nominal(self):
        return self.mean


@dataclass(frozen=True)
class TruncNormal:
    """Normal(``mean``, ``std``) truncated to [``lower``, ``upper``] (either may be infinite)."""

    mean: float
    std: float
    lower: float
    upper: float
    unit: str = "-"

    def ppf(self, u):
        return self._frozen.ppf(_clip_u(u))

    def cdf(self, x):
        return self._frozen.cdf(x)

    def scipy_dist(self):
        a, b = (self.lower - self.mean) / self.std, (self.upper - self.mean) / self.std
        return stats.truncnorm(a, b, loc=self.mean, scale=self.std)

    @cached_property
    def _frozen(self):
        """:meth:`scipy_dist`, built once: freezing a scipy distribution builds its
        docstring and signature (~2 ms), and every batch draws from it."""
        return self.scipy_dist()

    @property
    def nominal(self):
        return min(max(self.mean, self.lower), self.upper)


@dataclass(frozen=True)
class Uniform:
    """Uniform on [``lower``, ``upper``]."""

    lower: float
    upper: float
    unit: str = "-"

    def ppf(self, u):
        return self.lower + (self.upper - self.lower) * _clip_u(u)

    def cdf(self, x):
        return self.scipy_dist().cdf(x)

    def scipy_dist(self):
        return stats.uniform(self.lower, self.upper - self.lower)

    @property
    def nominal(self):
        return 0.5 * (self.lower + self.upper)


@dataclass(frozen=True)
class LogNormal:
    """Lognormal: ln(X) ~ Normal(ln(``median``), ``sigma_log``)."""

    median: float
    sigma_log: float
    unit: str = "-"

    def ppf(self, u):
        return self.median * np.exp(self.sigma_log * special.ndtri(_clip_u(u)))

    def cdf(self, x):
        return self.scipy_dist().cdf(x)

    def scipy_dist(self):
        return stats.lognorm(s=self.sigma_log, scale=self.median)

    @property
    def nominal(self):
        return self.median


@dataclass(frozen=True)
class Triangular:
    """Triangular on [``lower``, ``upper``] with peak at ``mode``."""

    lower: float
    mode: float
    upper: float
    unit: str = "-"

    def ppf(self, u):
        u = _clip_u(u)
        a, c, b = self.lower, self.mode, self.upper
        fc = (c - a) / (b - a)
        left = a + np.sqrt(u * (b - a) * (c - a))
        right = b - np.sqrt((1.0 - u) * (b - a) * (b - c))
        return np.where(u < fc, left, right)

    def cdf(self, x):
        return self.scipy_dist().cdf(x)

    def scipy_dist(self):
        w = self.upper - self.lower
        return stats.triang((self.mode - self.lower) / w, loc=self.lower, scale=w)

    @property
    def nominal(self):
        return self.mode


@dataclass(frozen=True)
class Rayleigh:
    """Rayleigh with ``scale`` sigma: the magnitude of a 2-D vector of N(0, sigma^2) parts."""

    scale: float
    unit: str = "-"

    def ppf(self, u):
        return self.scale * np.sqrt(-2.0 * np.log1p(-_clip_u(u)))

    def cdf(self, x):
        return self.scipy_dist().cdf(x)

    def scipy_dist(self):
        return stats.rayleigh(scale=self.scale)

    @property
    def nominal(self):
        return self.scale * math.sqrt(math.pi / 2.0)


@dataclass(frozen=True)
class Weibull:
    """Two-parameter Weibull ``F(x) = 1 - exp(-(x/scale)^shape)`` (values in system units)."""

    shape: float
    scale: float
    unit: str = "-"

    def ppf(self, u):
        return self.scale * (-np.log1p(-_clip_u(u))) ** (1.0 / self.shape)

    def cdf(self, x):
        x = np.maximum(np.asarray(x, dtype=float), 0.0)
        return -np.expm1(-((x / self.scale) ** self.shape))

    def scipy_dist(self):
        return stats.weibull_min(self.shape, scale=self.scale)

    @property
    def nominal(self):
        return self.scale * math.gamma(1.0 + 1.0 / self.shape)


@dataclass(frozen=True)
class Choice:
    """Discrete choice among ``choices`` (numbers in system units, or strings).

    ``probabilities`` are the normalised weights. ``scipy_dist()`` and ``cdf`` work on the
    choice *index* 0..k-1 (strings have no order).
    """

    choices: tuple
    probabilities: tuple
    unit: str = "-"

    def index_ppf(self, u):
        cum = np.cumsum(self.probabilities)
        cum[-1] = 1.0
        idx = np.searchsorted(cum, _clip_u(u), side="right")
        return np.minimum(idx, len(self.choices) - 1)

    def ppf(self, u):
        dtype = object if isinstance(self.choices[0], str) else float
        return np.asarray(self.choices, dtype=dtype)[self.index_ppf(u)]

    def cdf(self, k):
        return self.scipy_dist().cdf(k)

    def scipy_dist(self):
        return stats.rv_discrete(values=(np.arange(len(self.choices)), self.probabilities))

    @property
    def nominal(self):
        return self.choices[int(np.argmax(self.probabilities))]


Distribution = Constant | Normal | TruncNormal | Uniform | LogNormal | Triangular | Rayleigh | Choice


# Parsing -----------------------------------------------------------------------------
def _numbers(table, keys, where, problems, scaled, factor):
    """Read numeric keys; those in ``scaled`` are multiplied by ``factor``."""
    out = {}
    for k in keys:
        if k not in table:
            continue
        v = table[k]
        if not is_number(v):
            problems.add(f"{where} {k}", "a finite number", v)
            continue
        out[k] = float(v) * (factor if k in scaled else 1.0)
    return out


def _parse_choice(table, where, problems, factor, dimension, unit):
    choices = table.get("choices")
    if not isinstance(choices, list) or not choices:
        problems.add(f"{where} choices", "a non-empty list", choices)
        return None
    want_str = dimension == LABEL
    for c in choices:
        if want_str and not isinstance(c, str):
            problems.add(f"{where} choices", "a list of names (strings)", choices)
            return None
        if not want_str and not is_number(c):
            problems.add(f"{where} choices", "a list of finite numbers", choices)
            return None
    weights = table.get("weights", [1.0] * len(choices))
    ok = (isinstance(weights, list) and len(weights) == len(choices)
          and all(is_number(w) and w >= 0 for w in weights) and sum(weights) > 0)
    if not ok:
        problems.add(f"{where} weights",
                     f"{len(choices)} numbers >= 0 with a sum > 0 (one per choice)", weights)
        return None
    vals = tuple(choices) if want_str else tuple(float(c) * factor for c in choices)
    total = float(sum(weights))
    return Choice(vals, tuple(float(w) / total for w in weights), unit)


_DIST_KEYS = {
    "constant": ({"value"}, {"value"}, {"value"}),
    "normal": ({"mean", "std"}, {"mean", "std"}, {"mean", "std"}),
    "truncnormal": ({"mean", "std", "lower", "upper"}, {"mean", "std"},
                    {"mean", "std", "lower", "upper"}),
    "uniform": ({"lower", "upper"}, {"lower", "upper"}, {"lower", "upper"}),
    "lognormal": ({"median", "sigma_log"}, {"median", "sigma_log"}, {"median"}),
    "triangular": ({"lower", "mode", "upper"}, {"lower", "mode", "upper"},
                   {"lower", "mode", "upper"}),
    "rayleigh": ({"scale"}, {"scale"}, {"scale"}),
    "choice": ({"choices", "weights"}, {"choices"}, set()),
}
"""dist name -> (allowed value keys, required keys, keys scaled by the unit factor)."""


def _build(name, v, where, problems, unit):
    """Check the constraints of distribution ``name`` on numbers ``v``; build it."""
    lab = unit
    if name == "constant":
        return Constant(v["value"], lab)
    if name in ("normal", "truncnormal") and v["std"] < 0:
        problems.add(f"{where} std", f"a number >= 0 ({lab})", v["std"])
        return None
    if name == "normal":
        return Normal(v["mean"], v["std"], lab)
    if name == "truncnormal":
        lo, hi = v.get("lower", -math.inf), v.get("upper", math.inf)
        if "lower" not in v and "upper" not in v:
            problems.add(f"{where} lower", "a lower and/or an upper bound for a truncnormal")
            return None
        if v["std"] == 0:
            problems.add(f"{where} std", f"a number > 0 ({lab}) for a truncnormal", 0.0)
            return None
        if not lo < hi:
            problems.add(f"{where} lower", f"lower < upper (upper = {hi})", lo)
            return None
        if stats.norm.cdf((hi - v["mean"]) / v["std"]) - stats.norm.cdf((lo - v["mean"]) / v["std"]) < 1e-12:
            problems.add(f"{where}", "bounds holding some probability of the normal",
                         [lo, hi], detail="interval lies far in a tail")
            return None
        return TruncNormal(v["mean"], v["std"], lo, hi, lab)
    if name == "uniform":
        if not v["lower"] < v["upper"]:
            problems.add(f"{where} lower", f"lower < upper (upper = {v['upper']})", v["lower"])
            return None
        return Uniform(v["lower"], v["upper"], lab)
    if name == "lognormal":
        if v["median"] <= 0:
            problems.add(f"{where} median", "a number > 0", v["median"])
        if v["sigma_log"] < 0:
            problems.add(f"{where} sigma_log", "a number >= 0 (-)", v["sigma_log"])
        if v["median"] <= 0 or v["sigma_log"] < 0:
            return None
        return LogNormal(v["median"], v["sigma_log"], lab)
    if name == "triangular":
        a, c, b = v["lower"], v["mode"], v["upper"]
        if not (a <= c <= b and a < b):
            problems.add(f"{where}", "lower <= mode <= upper with lower < upper", [a, c, b])
            return None
        return Triangular(a, c, b, lab)
    if name == "rayleigh":
        if v["scale"] <= 0:
            problems.add(f"{where} scale", f"a number > 0 ({lab})", v["scale"])
            return None
        return Rayleigh(v["scale"], lab)
    raise AssertionError(name)


def parse_distribution(table, where: str, system: UnitSystem, dimension: str = "dimensionless"):
    """Parse one random variable declared in a config file.

    Parameters
    ----------
    table : dict, number or str
        ``{dist = ..., ..., unit = ...}``; a bare number is a constant in ``system``'s unit
        of ``dimension``; a ``"<number> <unit>"`` string is a constant converted to it; a
        bare string is a constant label (``dimension = LABEL`` only).
    where : str
        Location for messages, e.g. ``"liftoff.toml: [engines.booster_1.start_delay]"``.
    system : UnitSystem
        Campaign unit system; all values are converted into it.
    dimension : str
        Expected dimension (``"time"``, ``"force"``, ``"angle"``, ...) or :data:`LABEL`.

    Returns
    -------
    Distribution
        Frozen dataclass with values in ``system`` units; its ``unit`` is the system label.

    Raises
    ------
    InputError
        Unknown key, unknown dist, wrong unit, negative std, lower > upper, bad weights...
    """
    label = "-" if dimension == LABEL else system.label(dimension)
    if dimension == LABEL and isinstance(table, str):
        return Constant(table, label)
    if is_number(table):
        if dimension == LABEL:
            raise InputError(where, "a name or a {dist = \"choice\", ...} table", table)
        return Constant(float(table), label)
    if isinstance(table, str):  # "<number> <unit>": a constant (docs/config.md)
        return Constant(parse_quantity(table, dimension, system, where), label)
    if not isinstance(table, dict):
        raise InputError(where, "a number, a '<number> <unit>' string or a table "
                         "{dist = ..., ...}", table)
    problems = Problems()
    err = name_error(table.get("dist"), sorted(_DIST_KEYS), f"{where} dist",
                     missing_detail=None)
    if err is not None:
        raise err
    name = table["dist"]
    if dimension == LABEL and name not in ("choice", "constant"):
        raise InputError(f"{where} dist", "'choice' or 'constant' for a named (string) parameter", name)
    allowed, required, scaled = _DIST_KEYS[name]
    check_keys(table, allowed | {"dist", "unit"}, where, problems, required)
    factor = 1.0
    if dimension not in (LABEL, "dimensionless"):
        if "unit" not in table:
            problems.add(f"{where} unit", f"a unit of a {dimension} (e.g. {label!r})", None,
                         detail="missing key")
        else:
            factor = problems.capture(unit_factor, table["unit"], dimension, system,
                                      f"{where} unit") or 1.0
    elif "unit" in table and (not isinstance(table["unit"], str)
                              or table["unit"] not in ("-", "1")):
        problems.add(f"{where} unit", "'-' (this parameter is dimensionless)", table["unit"])
    if name == "choice":
        dist = _parse_choice(table, where, problems, factor, dimension, label)
    elif name == "constant" and dimension == LABEL:
        value = table.get("value")
        if not isinstance(value, str):
            problems.add(f"{where} value", "a name (string)", value)
        dist = Constant(value, label)
    else:
        n_before = len(problems.errors)
        values = _numbers(table, allowed, where, problems, scaled, factor)
        complete = len(problems.errors) == n_before and required <= values.keys()
        dist = _build(name, values, where, problems, label) if complete else None
    problems.raise_if_any()
    return dist
