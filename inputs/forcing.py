"""Liftoff forcing of one Monte Carlo case, rebuilt exactly from (seed, case id).

:func:`parse_liftoff_spec` validates the ``[inputs]``, ``[engines]`` and ``[release]`` tables
of a campaign file into a :class:`LiftoffSpec` (schema: ``docs/inputs.md``).
:func:`make_case` / :func:`make_batch` draw the case parameters (:mod:`.sampling`) and build

* ``axial``: thrust at the engine nodes (``"65:x"``) and the launcher mechanism forces other
  than the holddown clamp at the launcher node (``"70:x"``), +x up, for the longitudinal
  model;
* ``pitch`` / ``yaw``: misalignment lateral forces at each engine's ``lateral_node`` (its
  gimbal, ``"64:y"`` / ``"64:z"``), differential-thrust moments at each engine's
  ``moment_node`` (the thrust structure, ``"57:rz"`` / ``"57:ry"``) and the unsymmetric-
  release moment at the launcher node, for the lateral model (axes in :mod:`.misalignment`),

all on one time grid ``t = k dt``, k = 0..round(duration/dt).

Held-down releases: the holddown clamp force is not in ``axial``. The campaign keeps the
launcher connection bilateral until ``clamp_until`` and from there applies the clamp force
its solver finds at that instant times ``holddown_shape`` (continuous launcher force;
:func:`mcloads.models.liftoff.solve_liftoff` ``hold_release``). ``preload`` is the static
estimate of that clamp force; the unsymmetric-release moment is built with it and
``release_moment_unit`` (the moment per unit clamp tension) lets the campaign rescale it to
the solved clamp force.

Gravity is **not** in these forces: inputs knows no masses. ``LiftoffSpec.gravity`` tells the
campaign to apply ``m_i g`` from the model (and start from the static deflection, M12).
``LiftoffSpec.vehicle_weight`` [force] (the campaign fills it from the model) is needed only
for the holddown preload of held-down releases and the free-liftoff estimate.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pandas as pd

from mcloads.inputs.distributions import (LABEL, REQUIRED, Constant, Problems, check_keys,
                                          is_number, name_value, parse_distribution, subkey,
                                          suffixed_value)
from mcloads.inputs.misalignment import (MisalignmentSpec, axial_force_moments,
                                         engine_position, misalignment_direction,
                                         parse_misalignment)
from mcloads.inputs.release import RELEASE_METHODS, parse_release_method, release_keys
from mcloads.inputs.sampling import (SamplingPlan, campaign_plan, check_plan, draw_cases,
                                     parse_sampling_plan)
from mcloads.inputs.thrust import (ThrustLibrary, default_library, full_thrust_time,
                                   load_library, parametric_buildup)
from mcloads.models.errors import InputError, InputErrors
from mcloads.models.units import UnitSystem, to_system


# Data types ----------------------------------------------------------------------------
@dataclass(frozen=True)
class NodalForces:
    """Forces and moments at named model DOFs on a time grid.

    Parameters
    ----------
    t : ndarray, shape (n_steps,)
        Time [s].
    dof_names : tuple of str
        ``"node:dof"`` with dof in x, y, z (forces) or rx, ry, rz (moments).
    values : ndarray, shape (n_dof, n_steps)
        [force unit] for x/y/z, [moment unit] for rx/ry/rz.
    events : dict
        Event name -> time [s].
    plane : str
        ``"axial"``, ``"pitch"`` or ``"yaw"``.
    """

    t: np.ndarray
    dof_names: tuple
    values: np.ndarray
    events: dict
    plane: str

    def __getitem__(self, dof: str) -> np.ndarray:
        return self.values[self.dof_names.index(dof)]


@dataclass(frozen=True)
class CaseForcing:
    """All forcing of one case plus its sampled parameters (the manifest row)."""

    case_id: int
    axial: NodalForces
    pitch: NodalForces
    yaw: NodalForces
    parameters: dict
    events: dict
    clamp_until: float | None = None
    holddown_shape: np.ndarray | None = None
    preload: float | None = None


@dataclass(frozen=True)
class BatchForcing:
    """Forcing of several cases stacked: ``axial`` has shape (n_cases, n_dof, n_steps).

    Held-down releases also carry ``clamp_until`` (n_cases,) [s], the end of the bilateral
    launcher connection; ``holddown_shape`` (n_cases, n_steps) or None, the fraction of the
    clamp force at ``clamp_until`` the holddown keeps applying; ``preload`` (n_cases,), the
    static estimate of that clamp tension [force]; and ``release_moment_unit``: plane ->
    (dof name, (n_cases, n_steps)), the unsymmetric-release moment per unit clamp tension
    (already in ``values`` times ``preload``).
    """

    case_ids: np.ndarray
    t: np.ndarray
    dofs: dict          # plane -> tuple of dof names
    values: dict        # plane -> ndarray (n_cases, n_dof, n_steps)
    events: dict        # name -> ndarray (n_cases,)
    parameters: pd.DataFrame
    clamp_until: np.ndarray | None = None
    holddown_shape: np.ndarray | None = None
    preload: np.ndarray | None = None
    release_moment_unit: dict = field(default_factory=dict)

    def case(self, k: int) -> CaseForcing:
        """The k-th case of the batch (row k, not case id k)."""
        ev = {n: float(v[k]) for n, v in self.events.items()}
        planes = {p: NodalForces(self.t, self.dofs[p], self.values[p][k], ev, p)
                  for p in ("axial", "pitch", "yaw")}
        row = self.parameters.iloc[k]
        params = {n: (v if isinstance(v, str) else float(v)) for n, v in row.items()
                  if n != "case_id"}
        return CaseForcing(int(self.case_ids[k]), planes["axial"], planes["pitch"],
                           planes["yaw"], params, ev,
                           None if self.clamp_until is None else float(self.clamp_until[k]),
                           None if self.holddown_shape is None else self.holddown_shape[k],
                           None if self.preload is None else float(self.preload[k]))


@dataclass(frozen=True)
class ParametricBuildup:
    """Buildup from :func:`mcloads.inputs.thrust.parametric_buildup`; ``params`` by name."""

    params: dict
    model: str = "parametric"


@dataclass(frozen=True)
class CurveBuildup:
    """Buildup from a library curve chosen by the ``curve`` parameter, scaled in time/amplitude."""

    params: dict
    library: ThrustLibrary
    model: str = "curve"


@dataclass(frozen=True)
class Engine:
    """One engine.

    Parameters
    ----------
    name : str
    node : str
        Longitudinal-model node taking the thrust (e.g. ``"65"``).
    lateral_node : str
        Lateral-model node taking the misalignment lateral force: where the thrust line
        crosses the axis, the gimbal for a gimballed engine (default ``node``).
    moment_node : str
        Lateral-model node taking the moment of the offset thrust (``arm``): where the
        engines' couple enters the vehicle, the thrust structure (default ``lateral_node``).
    arm : float
        Lateral distance of the thrust line from the centerline [length].
    azimuth : float
        Azimuth of the arm from +y toward +z [rad].
    stagger : float
        Deliberate start-signal time [s].
    buildup : ParametricBuildup or CurveBuildup
    start_delay : Distribution
        Start-signal timing tolerance [s].
    misalignment : MisalignmentSpec
    """

    name: str
    node: str
    lateral_node: str
    moment_node: str
    arm: float
    azimuth: float
    stagger: float
    buildup: object
    start_delay: object
    misalignment: MisalignmentSpec = field(default_factory=MisalignmentSpec)

    def parameters(self) -> dict:
        """This engine's random variables keyed by parameter path."""
        pre = f"engines.{self.name}"
        out = {f"{pre}.start_delay": self.start_delay}
        out.update({f"{pre}.buildup.{k}": d for k, d in self.buildup.params.items()})
        out.update({f"{pre}.misalignment.{k}": d for k, d in self.misalignment.params.items()})
        return out


@dataclass(frozen=True)
class UnsymmetricRelease:
    """Two holddown arms at +/- ``arm`` [length] along ``azimuth`` [rad]; the second lets go
    ``delay`` [s] (a random variable) after the first."""

    arm: float
    azimuth: float
    delay: object


@dataclass(frozen=True)
class ReleaseSpec:
    """Release method (registry object), launcher nodes and optional unsymmetric release."""

    method: object
    node: str
    lateral_node: str
    full_thrust_fraction: float = 0.95
    unsymmetric: UnsymmetricRelease | None = None

    def parameters(self) -> dict:
        out = {f"release.{k}": d for k, d in self.method.params.items()}
        if self.unsymmetric is not None:
            out["release.unsymmetric.delay"] = self.unsymmetric.delay
        return out


@dataclass(frozen=True)
class LiftoffSpec:
    """Validated liftoff inputs of a campaign (see module docstring and docs/inputs.md).

    Parameters
    ----------
    system : UnitSystem
    dt, duration : float
        Time step and duration of the forcing grid [s].
    gravity : bool
        Whether the campaign applies gravity (m_i g from the model).
    engines : tuple of Engine
    release : ReleaseSpec
    plan : SamplingPlan
    vehicle_weight : float or None
        Vehicle weight on the launcher [force]; filled in by the campaign from the model.
    where : str
        Config file name, for messages.
    """

    system: UnitSystem
    dt: float
    duration: float
    gravity: bool
    engines: tuple
    release: ReleaseSpec
    plan: SamplingPlan
    vehicle_weight: float | None = None
    where: str = ""
    data_files: tuple = ()  # (config name, full path, kind) of the user curve files read

    @property
    def parameters(self) -> dict:
        """All random variables, keyed by parameter path (the manifest columns)."""
        out = {}
        for e in self.engines:
            out.update(e.parameters())
        out.update(self.release.parameters())
        return out

    @property
    def time(self) -> np.ndarray:
        """The forcing time grid [s]."""
        return np.arange(int(round(self.duration / self.dt)) + 1) * self.dt

    def with_vehicle_weight(self, weight: float) -> "LiftoffSpec":
        return replace(self, vehicle_weight=float(weight))


# Synthesis -----------------------------------------------------------------------------
def _col(df, name):
    return df[name].to_numpy()


def engine_thrust(engine: Engine, t: np.ndarray, df: pd.DataFrame):
    """Thrust magnitude (n_cases, n_steps), steady thrust and start time (n_cases,) [force], [s]."""
    pre = f"engines.{engine.name}"
    start = engine.stagger + _col(df, f"{pre}.start_delay").astype(float)
    b = engine.buildup
    if isinstance(b, ParametricBuildup):
        g = {k: _col(df, f"{pre}.buildup.{k}").astype(float)[:, None] for k in b.params}
        thrust = parametric_buildup(t, start[:, None] + g["ignition_delay"], g["rise_time"],
                                    g["steady_thrust"], g["overshoot"], g["frequency"],
                                    g["damping"])
        return thrust, g["steady_thrust"][:, 0], start
    names = _col(df, f"{pre}.buildup.curve")
    ts = _col(df, f"{pre}.buildup.time_scale").astype(float)
    amp = _col(df, f"{pre}.buildup.amplitude_scale").astype(float)
    thrust = np.stack([b.library[n].evaluate(t, s0, k, a) for n, s0, k, a in zip(names, start, ts, amp)])
    steady = np.array([a * b.library[n].final_thrust for n, a in zip(names, amp)])
    return thrust, steady, start


def _direction(engine: Engine, df: pd.DataFrame):
    pre = f"engines.{engine.name}.misalignment"
    vals = {k: _col(df, f"{pre}.{k}").astype(float)[:, None] for k in engine.misalignment.params}
    return misalignment_direction(engine.misalignment.model, vals)


def engine_axial_force(engine: Engine, t: np.ndarray, df: pd.DataFrame) -> np.ndarray:
    """Axial force of ``engine`` on its node, ``cos(misalignment) * thrust`` (n_cases,
    n_steps) [force unit]: exactly the term :func:`make_batch` adds at ``<node>:x``."""
    thrust, _, _ = engine_thrust(engine, t, df)
    c_x, _, _ = _direction(engine, df)
    return c_x * thrust


class _Dofs:
    """Accumulates (n_cases, n_steps) histories per DOF name, keeping first-seen order."""

    def __init__(self, n_cases, n_steps):
        self.names: list[str] = []
        self.rows: dict[str, np.ndarray] = {}
        self.shape = (n_cases, n_steps)

    def add(self, name, values):
        if name not in self.rows:
            self.names.append(name)
            self.rows[name] = np.zeros(self.shape)
        self.rows[name] += np.broadcast_to(values, self.shape)

    def stacked(self):
        if not self.names:
            return (), np.zeros((self.shape[0], 0, self.shape[1]))
        return tuple(self.names), np.stack([self.rows[n] for n in self.names], axis=1)


def make_batch(spec: LiftoffSpec, case_ids) -> BatchForcing:
    """Forcing of several cases at once (stacked arrays); same results as :func:`make_case`."""
    ids = np.asarray(case_ids, dtype=np.int64).reshape(-1)
    df = draw_cases(spec.parameters, spec.plan, ids)
    t = spec.time
    axial, pitch, yaw = (_Dofs(ids.size, t.size) for _ in range(3))
    events: dict[str, np.ndarray] = {}
    total, t_full = np.zeros((ids.size, t.size)), np.full(ids.size, -np.inf)
    for e in spec.engines:
        thrust, steady, start = engine_thrust(e, t, df)
        c_x, s_y, s_z = _direction(e, df)
        fx = c_x * thrust
        y, z = engine_position(e.arm, e.azimuth)
        m_z, m_y = axial_force_moments(fx, y, z)
        axial.add(f"{e.node}:x", fx)
        pitch.add(f"{e.lateral_node}:y", s_y * thrust)
        pitch.add(f"{e.moment_node}:rz", m_z)
        yaw.add(f"{e.lateral_node}:z", s_z * thrust)
        yaw.add(f"{e.moment_node}:ry", m_y)
        total += fx
        t_full = np.maximum(t_full, full_thrust_time(t, thrust, steady,
                                                     spec.release.full_thrust_fraction))
        events[f"start_signal:{e.name}"] = start
    rel = spec.release
    rvals = {k: _col(df, f"release.{k}").astype(float) for k in rel.method.params}
    unsym = rel.unsymmetric
    delay = _col(df, "release.unsymmetric.delay").astype(float) if unsym else 0.0
    hist = rel.method.realize(t, rvals, total, spec.vehicle_weight, t_full, delay)
    # the clamp force itself is solved for (continuous at the release): only the other
    # mechanism forces are applied here
    axial.add(f"{rel.node}:x", hist.applied_force)
    unit_moments = {}
    if unsym is not None:
        # each arm holds half the clamp tension; the second lets go ``delay`` later
        y, z = engine_position(unsym.arm, unsym.azimuth)
        mz_a, my_a = axial_force_moments(-0.5 * hist.holddown, y, z)
        mz_b, my_b = axial_force_moments(-0.5 * hist.holddown_delayed, -y, -z)
        preload = np.asarray(hist.preload, dtype=float).reshape(-1, 1)
        unit_moments = {"pitch": (f"{rel.lateral_node}:rz", np.broadcast_to(
                            mz_a + mz_b, (ids.size, t.size)).copy()),
                        "yaw": (f"{rel.lateral_node}:ry", np.broadcast_to(
                            my_a + my_b, (ids.size, t.size)).copy())}
        pitch.add(f"{rel.lateral_node}:rz", preload * unit_moments["pitch"][1])
        yaw.add(f"{rel.lateral_node}:ry", preload * unit_moments["yaw"][1])
    events.update({k: np.broadcast_to(np.asarray(v, dtype=float).reshape(-1), (ids.size,))
                   for k, v in hist.events.items()})
    dofs, values = {}, {}
    for plane, acc in (("axial", axial), ("pitch", pitch), ("yaw", yaw)):
        dofs[plane], values[plane] = acc.stacked()
    clamp = None if hist.clamp_until is None else \
        np.broadcast_to(np.asarray(hist.clamp_until, dtype=float).reshape(-1), (ids.size,)).copy()
    shape = None if hist.holddown_shape is None else \
        np.broadcast_to(hist.holddown_shape, (ids.size, t.size)).copy()
    preload = None if clamp is None else \
        np.broadcast_to(np.asarray(hist.preload, dtype=float).reshape(-1), (ids.size,)).copy()
    return BatchForcing(ids, t, dofs, values, events, df, clamp, shape, preload, unit_moments)


def make_case(spec: LiftoffSpec, case_id: int) -> CaseForcing:
    """Rebuild the forcing of one case exactly from (plan seed, case id)."""
    return make_batch(spec, [case_id]).case(0)


# Parsing -------------------------------------------------------------------------------
def _suffixed(table, base, dimension, system, where, problems, used, default=None, **kw):
    """Read ``base_<unit>`` (e.g. ``arm_in``) as a number converted to ``system`` (the one
    reader of unit-suffixed keys, :func:`~mcloads.inputs.distributions.suffixed_value`)."""
    return suffixed_value(table, base, dimension, system, where, problems, used=used,
                          default=REQUIRED if default is None else default, **kw)


def _unknown(table, used, where, problems):
    for k in table:
        if k not in used:
            problems.add(f"{where} {k}", "a known key", k, detail="unknown key")


def _check_support(d, where, lo=None, hi=None, lo_open=False, hi_open=False):
    """InputError text if a distribution's 1e-9..1-1e-9 quantile range leaves [lo, hi]."""
    a, b = (float(np.min(d.ppf(np.array([1e-9, 1 - 1e-9])))),
            float(np.max(d.ppf(np.array([1e-9, 1 - 1e-9])))))
    bad = (lo is not None and (a < lo or (lo_open and a == lo))) or \
          (hi is not None and (b > hi or (hi_open and b == hi)))
    if bad:
        rng = f"{'(' if lo_open else '['}{lo if lo is not None else '-inf'}, " \
              f"{hi if hi is not None else 'inf'}{')' if hi_open else ']'}"
        return InputError(where, f"values within {rng} (bound the distribution, e.g. truncnormal)",
                          [a, b], detail="1e-9 and 1-1e-9 quantiles")
    return None


_BUILDUP = {  # name: (dimension, default (unit, value) or None, support (lo, hi, lo_open, hi_open))
    "ignition_delay": ("time", ("s", 0.0), (0.0, None, False, False)),
    "rise_time": ("time", None, (0.0, None, True, False)),
    "steady_thrust": ("force", None, (0.0, None, True, False)),
    "overshoot": ("dimensionless", ("-", 0.0), (0.0, 1.0, False, False)),
    "frequency": ("frequency", ("Hz", 10.0), (0.0, None, True, False)),
    "damping": ("dimensionless", ("-", 0.3), (0.0, 1.0, False, True)),
}
_CURVE = {
    "curve": (LABEL, None, None),
    "time_scale": ("dimensionless", ("-", 1.0), (0.0, None, True, False)),
    "amplitude_scale": ("dimensionless", ("-", 1.0), (0.0, None, False, False)),
}
_SUPPORT_RELEASE = {"hold_time": (0.0, None), "motion_delay": (0.0, None),
                    "aux_arm_duration": (0.0, None), "riseoff_duration": (0.0, None),
                    "arm_disconnect": (0.0, None), "arm_weight_duration": (0.0, None),
                    "aux_arm_force": (0.0, None), "riseoff_force": (0.0, None),
                    "arm_weight": (0.0, None), "residual_fraction": (0.0, 1.0)}


def _parse_params(table, schema, where, system, problems):
    out = {}
    for key, (dim, default, support) in schema.items():
        if key not in table:
            if default is None:
                problems.add(f"{where} {key}", f"a random variable ({dim})", None,
                             detail="missing key")
            else:
                unit, val = default
                f = 1.0 if dim == "dimensionless" else to_system(unit, system, dim)
                out[key] = Constant(val * f, system.label(dim))
            continue
        d = problems.capture(parse_distribution, table[key], subkey(where, key), system, dim)
        if d is None:
            continue
        if support is not None:
            err = _check_support(d, subkey(where, key), *support)
            if err is not None:
                problems.extend(err)
                continue
        out[key] = d
    return out


def _parse_buildup(table, where, system, problems, base_dir, libraries):
    if table is None:
        problems.add(where, "a table with model = 'parametric' | 'curve'", None,
                     detail="missing key")
        return None
    if not isinstance(table, dict):
        problems.add(where, "a table with model = 'parametric' | 'curve'", table)
        return None
    model = name_value(table, "model", ["curve", "parametric"], where, problems)
    if model is None:
        return None
    if model == "parametric":
        check_keys(table, {"model", *_BUILDUP}, where, problems)
        return ParametricBuildup(_parse_params(table, _BUILDUP, where, system, problems))
    check_keys(table, {"model", "library", *_CURVE}, where, problems)
    lib_name = name_value(table, "library", None, where, problems, default="default",
                          expected="a name: 'default' or a folder of curve CSVs")
    if lib_name is None:
        return None
    if lib_name not in libraries:
        try:
            libraries[lib_name] = (default_library(system) if lib_name == "default" else
                                   load_library(os.path.abspath(Path(base_dir) / lib_name),
                                                system))
        except InputError as err:  # each problem of the library, prefixed with this key
            libraries[lib_name] = None
            for e in (err.errors if isinstance(err, InputErrors) else [err]):
                problems.errors.append(_prefixed(e, f"{where} library"))
    lib = libraries[lib_name]
    params = _parse_params(table, _CURVE, where, system, problems)
    if lib is None or "curve" not in params:
        return None
    d = params["curve"]
    names = d.choices if hasattr(d, "choices") else (d.value,)
    missing = [n for n in names if n not in lib]
    if missing:
        problems.add(f"{subkey(where, 'curve')}", f"curve names of library {lib_name!r}: "
                     f"{list(lib.names)}", missing)
        return None
    return CurveBuildup(params, lib)


def _library_files(libraries: dict) -> tuple:
    """``(config name, full path, kind)`` of every CSV read from the user curve libraries (the
    shipped ``"default"`` library belongs to the installed version: not listed)."""
    out = []
    for lib_name, lib in sorted(libraries.items()):
        if lib_name == "default" or lib is None:
            continue
        out += [(f"{lib_name.rstrip('/')}/{Path(f).name}", str(Path(f).resolve()),
                 "thrust curve") for f in lib.files]
    return tuple(out)


def _prefixed(err: InputError, where: str) -> InputError:
    """``err`` (a problem inside a file the config names) placed under the config key:
    ``"x.toml: [engines.e.buildup] library: /abs/c1.csv line 4: expected ..."``."""
    out = InputError.__new__(InputError)
    ValueError.__init__(out, f"{where}: {err}")
    out.where, out.expected, out.found = f"{where}: {err.where}", err.expected, err.found
    return out


def _check_node(node, where, model_nodes, problems):
    if not isinstance(node, str):
        problems.add(where, "a node name (string)", node)
        return False
    if model_nodes is not None and node not in model_nodes:
        shown = sorted(model_nodes)[:12]
        problems.add(where, f"a node of the model (e.g. {shown})", node, detail="not in the model")
        return False
    return True


def _engine_role(table, w, problems, vehicle):
    """The vehicle's engine role named by ``role`` (``[roles.engines.<role>]`` of the
    vehicle file, docs/vehicle.md), or None."""
    if "role" not in table or vehicle is None:
        return None  # no vehicle: its problems were reported where it is named
    name = table["role"]
    roles = dict(vehicle.info.engines) if vehicle is not None else {}
    if not isinstance(name, str) or name not in roles:
        problems.add(f"{w} role", "an engine role of the vehicle ("
                     + (", ".join(map(repr, roles)) or "it names none") + ")", name)
        return None
    return roles[name]


def _role_buildup(buildup, role, vehicle):
    """``buildup`` with the engine role's thrust-curve library (``[roles.engines.*] curves``,
    a folder relative to the vehicle file, or ``"default"``) where a curve buildup names
    none."""
    if role is None or not isinstance(buildup, dict) or buildup.get("model") != "curve":
        return buildup
    if "library" in buildup or not role.curves:
        return buildup
    lib = role.curves
    if lib != "default" and not Path(lib).is_absolute():
        lib = str(Path(vehicle.path).parent / lib)
    return {**buildup, "library": lib}


def _parse_engine(name, table, where, system, problems, model_nodes, base_dir, libraries,
                  vehicle=None):
    w = f"{where}: [engines.{name}]"
    if not isinstance(table, dict):
        problems.add(w, "a table", table)
        return None
    used = {"node", "lateral_node", "moment_node", "start_delay", "buildup", "misalignment",
            "role"}
    role = _engine_role(table, w, problems, vehicle)
    node = table.get("node", role.node if role is not None else None)
    if node is None and "role" in table:
        node = ""  # an unusable role or vehicle, reported already: no cascade
    elif node is None:
        problems.add(f"{w} node", "a node name (or role = an engine role of the vehicle)", None,
                     detail="missing key")
    else:
        _check_node(node, f"{w} node", model_nodes, problems)
    lateral = table.get("lateral_node", role.gimbal if role is not None else node)
    if "lateral_node" in table:
        _check_node(lateral, f"{w} lateral_node", model_nodes, problems)
    moment = table.get("moment_node", role.moment_node if role is not None else lateral)
    if "moment_node" in table:
        _check_node(moment, f"{w} moment_node", model_nodes, problems)
    arm = _suffixed(table, "arm", "length", system, w, problems, used,
                    default=float(role.arm) if role is not None else 0.0, minimum=0.0,
                    what="a length")
    az = _suffixed(table, "azimuth", "angle", system, w, problems, used, default=0.0)
    stagger = _suffixed(table, "stagger", "time", system, w, problems, used, default=0.0)
    _unknown(table, used, w, problems)
    delay = problems.capture(parse_distribution, table.get("start_delay", 0.0),
                             f"{where}: [engines.{name}.start_delay]", system, "time")
    buildup = _parse_buildup(_role_buildup(table.get("buildup"), role, vehicle),
                             f"{where}: [engines.{name}.buildup]", system, problems, base_dir,
                             libraries)
    mis = parse_misalignment(table.get("misalignment"),
                             f"{where}: [engines.{name}.misalignment]", system, problems)
    if buildup is None or delay is None:
        return None
    return Engine(name, str(node), str(lateral), str(moment), arm, az, stagger, buildup, delay,
                  mis)


def _parse_release(table, where, system, problems, model_nodes, vehicle=None,
                   vehicle_failed=False):
    w = f"{where}: [release]"
    if not isinstance(table, dict):
        problems.add(w, "a [release] table with method = 'free' | 'instantaneous' | 'controlled'",
                     table)
        return None
    method = parse_release_method(table, w, system, problems)
    _release_keys(table, w, problems)
    launcher = vehicle.info.launcher_node if vehicle is not None else None
    node = table.get("node", launcher)
    if node is None and vehicle_failed:
        node = ""  # the vehicle could not be read (its own error): nothing to take it from
    elif node is None:
        problems.add(f"{w} node", "a node name (the vehicle names no launcher node)", None,
                     detail="missing key")
        node = ""
    else:
        _check_node(node, f"{w} node", model_nodes, problems)
    lateral = table.get("lateral_node", node)
    if "lateral_node" in table:
        _check_node(lateral, f"{w} lateral_node", model_nodes, problems)
    frac = table.get("full_thrust_fraction", 0.95)
    if not (is_number(frac) and 0 < frac <= 1):
        problems.add(f"{w} full_thrust_fraction", "a number in (0, 1]", frac)
    if method is not None:
        for key, (lo, hi) in _SUPPORT_RELEASE.items():
            if key in method.params:
                err = _check_support(method.params[key], subkey(w, key), lo, hi)
                if err is not None:
                    problems.extend(err)
    unsym = None
    if "unsymmetric" in table:
        uw = f"{where}: [release.unsymmetric]"
        ut = table["unsymmetric"]
        if table.get("method") == "free":
            pass  # reported by _release_keys: a key of the held-down methods
        elif not isinstance(ut, dict):
            problems.add(uw, "a table {arm_<unit>, azimuth_deg, delay}", ut)
        else:
            uused = {"delay"}
            arm = _suffixed(ut, "arm", "length", system, uw, problems, uused, minimum=0.0,
                            exclusive=True, what="a length")
            az = _suffixed(ut, "azimuth", "angle", system, uw, problems, uused, default=0.0)
            _unknown(ut, uused, uw, problems)
            if "delay" not in ut:
                problems.add(f"{uw} delay", "a random variable (time): how much later the "
                             "second arm lets go", None, detail="missing key")
                d = None
            else:
                d = problems.capture(parse_distribution, ut["delay"],
                                     f"{where}: [release.unsymmetric.delay]", system, "time")
            if d is not None:
                err = _check_support(d, f"{where}: [release.unsymmetric.delay]", 0.0, None)
                if err is not None:
                    problems.extend(err)
                elif arm is not None:
                    unsym = UnsymmetricRelease(arm, az, d)
    if method is None:
        return None
    return ReleaseSpec(method, str(node), str(lateral), float(frac) if is_number(frac) else 0.95,
                       unsym)


_RELEASE_COMMON = ("method", "node", "lateral_node", "full_thrust_fraction")


def _method_keys(name) -> frozenset:
    """``[release]`` keys specific to a method: its parameters, and ``unsymmetric`` for the
    held-down methods."""
    keys = release_keys(name)
    return (keys | {"unsymmetric"} if isinstance(name, str) and name in RELEASE_METHODS
            and name != "free" else keys)


def _release_keys(table, w, problems):
    """Unknown ``[release]`` keys, and in one problem the keys of another method than the
    chosen one. With an unknown method the method's own error is the only one about the
    method keys (which keys belong is not known)."""
    name = table.get("method")
    every = set(_RELEASE_COMMON).union(*(_method_keys(m) for m in RELEASE_METHODS))
    _unknown(table, every, w, problems)
    if not isinstance(name, str) or name not in RELEASE_METHODS:
        return  # reported by parse_release_method (name_value)
    own = set(_RELEASE_COMMON) | _method_keys(name)
    foreign = [k for k in table if k in every and k not in own]
    if not foreign:
        return
    owners = [m for m in RELEASE_METHODS if set(foreign) <= _method_keys(m)]
    whose = (f"method {owners[0]!r}" if len(owners) == 1 else
             "methods " + " or ".join(repr(m) for m in owners))
    mine = [k for k in sorted(_method_keys(name)) if k != "unsymmetric"]
    mine += ["[release.unsymmetric]"] if "unsymmetric" in _method_keys(name) else []
    them = "them" if len(foreign) > 1 else "it"
    problems.add(f"{w} {', '.join(foreign)}",
                 f"only keys of method {name!r} ("
                 + (", ".join(mine) if mine else "it has no method keys")
                 + f"), found {'keys' if len(foreign) > 1 else 'a key'} of {whose}", None,
                 detail=f"remove {them}, or set method = {owners[-1]!r}")


def _parse_inputs(table, where, system, problems, campaign=None):
    w = f"{where}: [inputs]"
    if not isinstance(table, dict):
        problems.add(w, "an [inputs] table", table)
        return None, None, None, None
    if campaign is not None:
        # Inside a campaign file the time grid and the sampling design are the
        # campaign's ([time], [campaign]); [inputs] holds gravity and correlated groups.
        used = {"gravity", "correlate"}
        dt, duration = campaign["dt"], campaign["duration"]
    else:
        used = {"gravity", "sampling"}
        dt = _suffixed(table, "dt", "time", system, w, problems, used)
        duration = _suffixed(table, "duration", "time", system, w, problems, used)
    _unknown(table, used, w, problems)
    if campaign is None:  # a campaign's [time] dt and duration are checked (and named) there
        if dt is not None and dt <= 0:
            problems.add(f"{w} dt", "a time step > 0", dt)
        if duration is not None and dt is not None and duration < dt:
            problems.add(f"{w} duration", f"a duration >= dt ({dt})", duration)
    gravity = table.get("gravity", True)
    if not isinstance(gravity, bool):
        problems.add(f"{w} gravity", "true or false", gravity)
    if campaign is not None:  # the campaign file's [campaign] table
        plan = problems.capture(campaign_plan, campaign, table.get("correlate", []),
                                _sampling_where(where, campaign))
    else:  # a stand-alone inputs file: [inputs.sampling]
        plan = problems.capture(parse_sampling_plan, table.get("sampling", {}),
                                _sampling_where(where, campaign))
    return dt, duration, gravity, plan


def _sampling_where(where, campaign) -> str:
    """Where the correlated groups are: ``[[inputs.correlate]]`` in a campaign file
    (messages ``[inputs] correlate[k] ...``, as the other events'), else
    ``[[inputs.sampling.correlate]]`` (``[inputs.sampling] correlate[k] ...``)."""
    return f"{where}: [inputs]" if campaign is not None else f"{where}: [inputs.sampling]"


def parse_liftoff_spec(table: dict, where: str, system: UnitSystem, model_nodes=None,
                       vehicle_weight: float | None = None, base_dir=".",
                       campaign: dict | None = None, vehicle=None) -> LiftoffSpec:
    """Validate the ``[inputs]``, ``[engines]`` and ``[release]`` tables of a campaign file.

    Parameters
    ----------
    table : dict
        The parsed TOML (other top-level tables are ignored: they belong to other layers).
    where : str
        File name for messages (``"liftoff.toml"``).
    system : UnitSystem
        Campaign unit system.
    model_nodes : collection of str, optional
        Node names of the structural models; engine and launcher nodes must be among them.
    vehicle_weight : float, optional
        Vehicle weight on the launcher [force unit] (may be set later with
        :meth:`LiftoffSpec.with_vehicle_weight`).
    base_dir : path
        Folder that relative thrust-library paths are resolved against.
    campaign : dict, optional
        ``{"dt", "duration", "sampling", "seed", "n_cases"}`` from the campaign's own
        ``[time]`` and ``[campaign]`` tables. When given, ``[inputs]`` may hold only
        ``gravity`` and ``[[inputs.correlate]]`` groups (no time grid or sampling keys).
        ``"vehicle_readable": False`` (optional): the campaign's vehicle file failed to
        read (its errors are reported), so no default its roles give is asked for.
    vehicle : mcloads.models.vehicle.Vehicle, optional
        The campaign's vehicle: its roles give the defaults of ``[release] node`` (the
        launcher node) and of ``[engines.*]`` with ``role = ...``.

    Returns
    -------
    LiftoffSpec

    Raises
    ------
    InputError or InputErrors
        Every problem found in one pass, each naming file and key path.
    """
    problems = Problems()
    model_nodes = None if model_nodes is None else {str(n) for n in model_nodes}
    required = ("engines", "release") if campaign is not None else ("inputs", "engines", "release")
    for key in required:
        if key not in table:
            problems.add(f"{where}: [{key}]", "this table to be present", None,
                         detail="missing table")
    problems.raise_if_any()
    dt, duration, gravity, plan = _parse_inputs(table.get("inputs", {}), where, system, problems,
                                                campaign)
    engines, libraries = [], {}
    eng_table = table["engines"]
    if not isinstance(eng_table, dict) or not eng_table:
        problems.add(f"{where}: [engines]", "one sub-table per engine", eng_table)
        eng_table = {}
    for name, et in eng_table.items():
        e = _parse_engine(name, et, where, system, problems, model_nodes, base_dir, libraries,
                          vehicle)
        if e is not None:
            engines.append(e)
    release = _parse_release(table["release"], where, system, problems, model_nodes, vehicle,
                             vehicle_failed=campaign is not None
                             and campaign.get("vehicle_readable") is False)
    problems.raise_if_any()
    spec = LiftoffSpec(system, dt, duration, gravity, tuple(engines), release, plan,
                       vehicle_weight, where, data_files=_library_files(libraries))
    check_plan(spec.parameters, plan, _sampling_where(where, campaign))
    return spec
