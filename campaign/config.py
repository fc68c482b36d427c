"""Campaign configuration: TOML into frozen, validated dataclasses.

``load_config(path)`` reads a campaign file with :mod:`tomllib`, checks every value (type,
range, unit, choice) and every key (unknown keys are errors), and returns a
:class:`CampaignConfig`. All problems of a file are reported together, each naming the
file, the key path, what was expected and what was found, before any work starts.

The schema is documented in ``docs/config.md``. Sections:

``units``
    the declared unit system, ``"in-lbf-s"`` (mass in lbf-s^2/in) or ``"m-N-s"``.
``[campaign]``
    name, event, seed, number of cases, sampling method.
``[model]``
    the vehicle (library name), retained modes per axis, structural damping.
``[time]``
    time step and duration of each case.
``[outputs]``
    recovery method, monitored items, items whose full histories are kept.
``[statistics]``
    probability and confidence of design bounds, item pairs for ellipses.
``[run]``
    batch size, retries, exit code policy.
``[inputs]``
    the sampled liftoff inputs (engines, release, misalignment), validated by
    :mod:`mcloads.inputs`.
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from mcloads.models.errors import InputError
from mcloads.models.modes import with_damping_source
from mcloads.models.units import SYSTEMS, UnitSystem, get_system

from .events import DEFAULT_EVENT, EVENTS as EVENT_REGISTRY

from .tomlschema import Problems, Table, parse_toml_text, read_toml

EVENTS = tuple(EVENT_REGISTRY)
"""The ``[campaign] event`` choices (:data:`mcloads.campaign.events.EVENTS`)."""
SAMPLING_METHODS = ("random", "lhs", "sobol")
RECOVERY_METHODS = ("acceleration", "displacement")
DESIGN_BOUNDS = ("auto", "normal", "lognormal", "order-statistic", "fit", "fit-tolerance")  # = statistics.campaign_stats.DESIGN_METHODS (tested)
DEFAULT_CAMPAIGN = "liftoff"
INPUT_SECTIONS = tuple(sorted({s for e in EVENT_REGISTRY.values() for s in e.sections}))
MAX_CASES = 1_000_000
"""Largest campaign ``[campaign] cases`` / ``--cases`` accepted (docs/config.md): a million
cases of the default liftoff campaign is ~2 days of one core per 1,000 cases/hour and
tens of GB of extrema; beyond it the client's case tables alone exhaust memory."""
MAX_STEPS = 1_000_000
"""Largest number of time steps per case (``duration / dt + 1``) accepted (docs/config.md)."""
BYTES_PER_STEP_CASE = 2_500
"""Measured peak memory of a liftoff batch per time step and case (~2.5 kB, 8-case batch of
the default campaign), for the memory estimate of the ``MAX_STEPS`` message."""
EXTREMA_BYTES_PER_ROW = 48
"""Memory of one extrema row (case id, four floats and the item), for the cases estimate."""


AUTO_MODES = "auto"
"""``[model] <axis>_modes`` value (the default) asking for every mode the step resolves."""
DAMPING_DEFAULT_KEY = "default"
"""Key of ``[model] damping = { default = ..., <class> = ... }`` for the unclassed modes."""


@dataclass(frozen=True)
class DampingConfig:
    """``[model] damping``: modal damping per mode class [fraction of critical].

    ``damping = 0.01`` (one value for every elastic mode) or ``damping = { default = 0.01,
    slosh = 0.0002 }``: a mode whose kinetic energy lies mostly (> 50 %) in the nodes of a
    class takes that class's value (:func:`mcloads.models.modes.classify_modes`), every
    other elastic mode ``default``; rigid-body modes 0. Classes: ``"slosh"`` (the node
    groups with "slosh" in their names, together) and the vehicle's node groups
    (``VehicleInfo.node_groups``); a group is more specific than ``"slosh"``.

    Attributes
    ----------
    default : float
        Damping of the elastic modes in no listed class [-].
    classes : tuple of (str, float)
        ``(class, damping)`` pairs, in the file's order [-].
    """

    default: float = 0.01
    classes: tuple = ()

    @property
    def by_class(self) -> dict:
        return dict(self.classes)

    def resolve(self, model, default: float | None = None) -> tuple:
        """Per-mode damping of ``model`` and its source per mode (see :meth:`apply`)."""
        from mcloads.models.modes import class_damping

        return class_damping(model, self.default if default is None else default,
                             self.by_class)

    def apply(self, model, default: float | None = None, default_label: str | None = None):
        """``model`` with this damping, and where each mode's value came from.

        ``default``: replaces :attr:`default` (ground winds: ``[ground_winds] damping``),
        with ``default_label`` naming it. The returned model carries
        ``damping_source`` (tuple of str per mode: ``"rigid"``, ``"default"`` or the class),
        which the campaign's mode tables record (:mod:`mcloads.campaign.modeltables`).
        """
        z, labels = self.resolve(model, default)
        if default_label is not None:
            labels = [default_label if c == "default" else c for c in labels]
        return with_damping_source(model.with_damping(z), labels)


@dataclass(frozen=True)
class ModelConfig:
    """Structural model choice.

    Attributes
    ----------
    vehicle : str
        Library name (``mcloads model list``).
    lateral_modes, longitudinal_modes : int or "auto"
        Modes retained per axis (rigid-body modes included). ``"auto"`` (the default):
        every mode the time step resolves, up to ``1 / (MIN_STEPS_PER_PERIOD dt)``, of the
        models the event integrates in time (all modes of a model it does not integrate in
        time); resolved to a number by validation (:func:`resolve_mode_counts`), so a
        :class:`CampaignConfig` always holds numbers. ``mode_rule`` says how each was set.
    damping : DampingConfig
        Modal damping, fraction of critical, per mode class; rigid modes 0 [-].
    """

    vehicle: str = "atlas-centaur-surveyor"
    lateral_modes: int | str = AUTO_MODES
    longitudinal_modes: int | str = AUTO_MODES
    damping: DampingConfig = DampingConfig()
    mode_rule: tuple = ()    # ((axis, "how the count was set"), ...), filled by validation


@dataclass(frozen=True)
class TimeConfig:
    """Time grid of each case: ``t = 0, dt, ..., duration`` [s] from ignition command."""

    dt: float = 0.001
    duration: float = 2.0

    @property
    def n_steps(self) -> int:
        return int(round(self.duration / self.dt)) + 1


@dataclass(frozen=True)
class OutputsConfig:
    """Which loads are recovered and kept.

    Attributes
    ----------
    recovery : str
        ``"acceleration"`` (mode acceleration, pseudostatic and dynamic parts kept
        separately) or ``"displacement"``.
    monitor : tuple of str
        Output item names, or ``("all",)``.
    histories : tuple of str
        Items whose full time histories are stored for governing cases.
    interfaces : tuple of str or None
        Names of the vehicle's interfaces (``VehicleInfo.interfaces``) whose resultant,
        equivalent axial, directional and load-factor items a liftoff campaign recovers;
        None (the default) for all of them, ``()`` for none.
    """

    recovery: str = "acceleration"
    monitor: tuple[str, ...] = ("all",)
    histories: tuple[str, ...] = ()
    interfaces: tuple[str, ...] | None = None


@dataclass(frozen=True)
class StopConfig:
    """``[statistics] stop``: early stop of ``mcloads run`` on converged design values.

    At the case-id prefixes N = ``min_cases``, ``min_cases + every``, ... the monitored
    design values (interface items) are computed on the cases with id < N; the run stops
    at the first N where every one moved by less than ``tolerance`` (relative to the newer
    value) over each of the last ``checkpoints`` steps (``convergence.early_stop_index``).
    """

    tolerance: float = 0.01
    checkpoints: int = 3
    every: int = 100
    min_cases: int = 300

    def as_dict(self) -> dict:
        return {"tolerance": self.tolerance, "checkpoints": self.checkpoints,
                "every": self.every, "min_cases": self.min_cases}


@dataclass(frozen=True)
class StatisticsConfig:
    """Design-bound settings: probability ``p`` and confidence of tolerance bounds;
    ``stop``: the early-stop rule (None: run every case)."""

    probability: float = 0.99865
    confidence: float = 0.90
    pairs: tuple[tuple[str, str], ...] = ()
    design: str = "auto"
    stop: StopConfig | None = None


@dataclass(frozen=True)
class RunConfig:
    """Dispatch settings."""

    batch_size: int = 16
    retries: int = 2
    fail_on_case_errors: bool = True


@dataclass(frozen=True)
class CampaignConfig:
    """A whole validated campaign.

    Attributes
    ----------
    name : str
        Campaign name (free text; escaped wherever shown).
    event : str
        ``"liftoff"``.
    units : str
        Declared unit system name.
    seed : int
        Master seed; case ``i``'s draws come from ``SeedSequence(seed, spawn_key=(i,))``.
    cases : int
        Number of cases.
    sampling : str
        ``"random"``, ``"lhs"`` or ``"sobol"``.
    source : str
        Path (or ``"<embedded liftoff>"``) the config was read from.
    raw : dict
        The parsed TOML, for hashing and for the campaign record.
    inputs : object
        The validated inputs specification (:mod:`mcloads.inputs`), or None.
    """

    name: str
    event: str
    units: str
    seed: int
    cases: int
    sampling: str
    model: ModelConfig
    time: TimeConfig
    outputs: OutputsConfig
    statistics: StatisticsConfig
    run: RunConfig
    source: str
    raw: dict = field(repr=False, compare=False)
    inputs: Any = field(default=None, repr=False, compare=False)

    @property
    def system(self) -> UnitSystem:
        return get_system(self.units)

    @property
    def config_hash(self) -> str:
        """SHA-256 identifying the campaign's results (see :func:`results_hash_input`); for
        a vehicle file, the digest of the bytes of every file of the vehicle counts too, and
        so do the contents of every user data file the inputs read (:attr:`data_files`:
        thrust curves, wind soundings, trajectory, aerodynamic table). The shipped data and
        library vehicles belong to the installed version (recorded in the campaign record):
        they add nothing, so those campaigns keep their hashes."""
        hashed = results_hash_input(self.raw, self.sampling)
        digest = vehicle_digest(self.model.vehicle)
        if digest is not None:
            hashed = {**hashed, "vehicle_files_sha256": digest}
        files = self.data_files
        if files:
            hashed = {**hashed, "data_files_sha256": {k: v["sha256"] for k, v in files.items()}}
        return config_hash(hashed)

    @property
    def data_files(self) -> dict:
        """``{config name: {"path": full path, "kind": ..., "sha256": digest of its bytes
        now}}`` of the user data files the inputs read (``data_files`` of the parsed spec:
        ``(config name, full path, kind)``), sorted by name."""
        triples = getattr(self.inputs, "data_files", ()) or ()
        return {name: {"path": path, "kind": kind, "sha256": file_sha256(path)}
                for name, path, kind in sorted(triples)}


def file_sha256(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes; :class:`InputError` naming it when unreadable."""
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError as exc:
        raise InputError(str(path), "a readable data file of the campaign", None,
                         detail=exc.strerror or str(exc)) from None


def vehicle_digest(vehicle: str) -> str | None:
    """SHA-256 over the files of a vehicle file (None for a library vehicle: its data is
    part of the installed mcloads version, recorded in the campaign record)."""
    from mcloads.models.library import get_vehicle, list_vehicles

    if vehicle in list_vehicles():
        return None
    return get_vehicle(vehicle).digest


def results_hash_input(raw: dict, sampling: str) -> dict:
    """The part of a config that determines each case's results.

    Dispatch settings (``[run]``: batch size, retries) never change a case's results, and
    with plain random sampling neither does the number of cases (case ``i``'s draws depend
    only on the seed and ``i``), so a campaign can be resumed with other batch sizes or
    extended to more cases. With LHS or Sobol the design depends on N, so ``cases`` counts.
    """
    out = {k: v for k, v in raw.items() if k not in ("run", "mcloads")}
    if sampling == "random" and isinstance(out.get("campaign"), dict):
        out["campaign"] = {k: v for k, v in out["campaign"].items() if k != "cases"}
    return out


def config_hash(raw: dict) -> str:
    """SHA-256 hex digest of a parsed config, independent of key order and formatting."""
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


def example_names() -> list[str]:
    """Names of the shipped example campaigns (``campaign/examples/*.toml``) and example
    folders (``campaign/examples/<name>/``, e.g. a vehicle with its campaign)."""
    files = resources.files("mcloads.campaign").joinpath("examples")
    return sorted([p.name[:-5] for p in files.iterdir() if p.name.endswith(".toml")]
                  + example_folders())


def example_folders() -> list[str]:
    """Names of the shipped example folders (a vehicle file with its campaigns)."""
    files = resources.files("mcloads.campaign").joinpath("examples")
    return sorted(p.name for p in files.iterdir()
                  if p.is_dir() and not p.name.startswith(("_", ".")))


def example_folder_files(name: str) -> dict:
    """``{relative path: bytes}`` of the shipped example folder ``name``."""
    if name not in example_folders():
        raise InputError("example name", "one of " + ", ".join(example_folders()), name)
    root = resources.files("mcloads.campaign").joinpath("examples", name)
    out = {}

    def walk(node, prefix):
        for child in sorted(node.iterdir(), key=lambda c: c.name):
            if child.name.startswith((".", "_")):
                continue
            if child.is_dir():
                walk(child, f"{prefix}{child.name}/")
            else:
                out[f"{prefix}{child.name}"] = child.read_bytes()

    walk(root, "")
    return out


def example_text(name: str) -> str:
    """TOML text of a shipped example campaign (not of an example folder)."""
    if name in example_folders():
        raise InputError("example name", f"a campaign file example ({name!r} is a folder: "
                         f"`mcloads example write {name} DIR` writes it into DIR)", name)
    if name not in example_names():
        raise InputError("example name", "one of " + ", ".join(example_names()), name)
    return resources.files("mcloads.campaign").joinpath("examples", f"{name}.toml").read_text()


def load_config(path: str | Path | None = None, *, overrides: dict | None = None,
                model_nodes=None) -> CampaignConfig:
    """Read and validate a campaign file (the embedded default liftoff campaign if None).

    Parameters
    ----------
    path : str or Path, optional
        Campaign TOML file.
    overrides : dict, optional
        ``{"cases": N, "batch_size": B}`` command-line overrides, applied before validation.
    model_nodes : callable, optional
        ``model_nodes(vehicle) -> set of node names``, to check node references of the
        inputs; by default read from the vehicle library.

    Raises
    ------
    InputError
        Every problem found, reported together.
    """
    if path is None:
        source = f"<embedded {DEFAULT_CAMPAIGN}.toml>"
        raw = parse_toml_text(example_text(DEFAULT_CAMPAIGN), source)
    else:
        source = str(path)
        raw = read_toml(path)
    if overrides:
        raw = apply_overrides(raw, overrides)
    return config_from_dict(raw, source, model_nodes=model_nodes)


def config_from_dict(raw: dict, source: str, *, model_nodes=None,
                     base_dir: str | Path | None = None) -> CampaignConfig:
    """Validate a parsed TOML dict (see :func:`load_config`).

    ``base_dir``: folder that relative input paths (thrust-curve libraries, sounding
    folders) are resolved against; default the folder of ``source``.
    """
    problems = Problems()
    root = Table(raw, source, None, problems)
    units = root.string("units", "in-lbf-s", choices=tuple(SYSTEMS))
    system = get_system(units if units in SYSTEMS else "in-lbf-s")
    root.system = system

    camp = root.table("campaign", required=True)
    name = camp.string("name")
    event = camp.string("event", DEFAULT_EVENT, choices=EVENTS)
    seed = camp.integer("seed", minimum=0)
    cases = camp.integer("cases", 1000, minimum=1)
    sampling = camp.string("sampling", "random", choices=SAMPLING_METHODS)
    camp.string("description", "")
    camp.finish()

    if base_dir is None:
        base_dir = Path(source).parent if not source.startswith("<") else Path(".")
    model = _model(root.table("model"), base_dir)
    time = _time(root.table("time"))
    outputs = _outputs(root.table("outputs"))
    statistics = _statistics(root.table("statistics"))
    run = _run(root.table("run"))
    sections = EVENT_REGISTRY[event].sections if event in EVENTS else ()
    # validated by mcloads.inputs below; with an unusable event (reported) no input
    # section is reported unknown: one error for one mistake
    for key in (sections if event in EVENTS else INPUT_SECTIONS):
        root.raw(key, None)
    root.finish()
    steps_ok = _check_steps(problems, source, time, run)
    # Model-dependent checks (time step against the modes, output items, input nodes) only
    # for a usable vehicle: an unknown one is one error, not a cascade of node errors.
    vehicle_ok = _vehicle_usable(model.vehicle)
    if vehicle_ok and event in EVENTS:
        vehicle_ok = problems.capture(check_vehicle_for_event, model.vehicle, event, units,
                                      outputs, source) is not None
    counts_given = model.lateral_modes is not None and model.longitudinal_modes is not None
    if vehicle_ok and event in EVENTS and counts_given:  # "auto" -> every mode dt resolves
        model = resolve_mode_counts(model, event, time.dt if steps_ok else None)
    model_ok = (vehicle_ok and all(isinstance(n, int) and n >= 1 for n in
                                   (model.lateral_modes, model.longitudinal_modes)))
    if model_ok and event in EVENTS:  # its own check, for every event (ground winds too)
        model_ok = problems.capture(check_mode_counts, model, event, source) is not None
    if model_nodes is None and model_ok:  # a real vehicle: the step against its modes
        problems.capture(check_time_step, model, time, source,
                         EVENT_REGISTRY[event].time_models if event in EVENT_REGISTRY else ())
    n_items = None
    if model_nodes is None and vehicle_ok and event in EVENTS:
        n_items = problems.capture(check_output_items, event, model.vehicle, outputs,
                                   statistics, source)
    cases_ok = isinstance(cases, int) and 1 <= cases <= MAX_CASES
    if isinstance(cases, int) and cases > MAX_CASES:
        problems.add(cases_error(camp.key_where("cases"), cases, n_items))
    # The inputs need a valid seed, case count and design; other problems are listed too.
    core_ok = (isinstance(seed, int) and cases_ok and seed >= 0
               and sampling in SAMPLING_METHODS and steps_ok)
    inputs = None
    if core_ok and event in EVENTS and any(key in raw for key in sections):
        inputs = problems.capture(_parse_inputs, raw, source, system, event, model.vehicle,
                                  model_nodes if vehicle_ok else (lambda v: None), seed, cases,
                                  sampling, time, base_dir)
    problems.raise_if_any()

    return CampaignConfig(name=name, event=event, units=units, seed=seed, cases=cases,
                          sampling=sampling, model=model, time=time, outputs=outputs,
                          statistics=statistics, run=run, source=source, raw=raw, inputs=inputs)


def _bytes(n: float) -> str:
    """``n`` bytes in a readable unit (``"7.3 TB"``)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if n < 1000 or unit == "PB":
            return f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n:.3g} PB"  # pragma: no cover


def cases_error(where: str, cases: int, n_items: int | None = None) -> InputError:
    """The InputError for a case count above :data:`MAX_CASES`, with the memory it needs."""
    if n_items:
        need = (f"{cases:,} cases x {n_items:,} items of extrema would take about "
                f"{_bytes(float(cases) * n_items * EXTREMA_BYTES_PER_ROW)}")
    else:
        need = f"the case ids alone would take {_bytes(8.0 * cases)}"
    return InputError(where, f"at most {MAX_CASES:,} cases (the largest campaign mcloads "
                      "runs, docs/config.md)", cases, detail=need)


def _check_steps(problems: Problems, source: str, time: TimeConfig, run: RunConfig) -> bool:
    """Record an error when a case has more than :data:`MAX_STEPS` time steps."""
    n = time.duration / time.dt + 1
    if n <= MAX_STEPS:
        return True
    batch = run.batch_size if isinstance(run.batch_size, int) and run.batch_size >= 1 else 1
    problems.add(InputError(
        f"{source}: [time] duration, dt", f"at most {MAX_STEPS:,} time steps per case "
        f"(duration / dt + 1; docs/config.md)", int(n),
        detail=f"duration {time.duration:g} s / dt {time.dt:g} s; a batch of {batch} cases "
               "would need about "
               f"{_bytes(n * batch * BYTES_PER_STEP_CASE)} of memory; shorten the duration "
               "or lengthen dt"))
    return False


def apply_overrides(raw: dict, overrides: dict) -> dict:
    """A copy of the parsed TOML with command-line overrides applied before validation.

    ``{"cases": N, "batch_size": B}``; values of None are ignored. The campaign record
    (``DIR/campaign.toml``) then shows what was actually run.
    """
    raw = json.loads(json.dumps(raw))
    for key, section, name in (("cases", "campaign", "cases"), ("batch_size", "run", "batch_size")):
        value = overrides.get(key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise InputError(f"--{key.replace('_', '-')}", "an integer >= 1", value)
        if key == "cases" and value > MAX_CASES:
            raise cases_error("--cases", value)
        if not isinstance(raw.get(section, {}), dict):
            continue  # reported by validation
        raw.setdefault(section, {})[name] = value
    return raw


def _model(t: Table, base_dir) -> ModelConfig:
    d = ModelConfig()
    vehicle, ok = _vehicle(t, d.vehicle, base_dir)
    out = ModelConfig(
        vehicle=vehicle,
        lateral_modes=_mode_count(t, "lateral_modes"),
        longitudinal_modes=_mode_count(t, "longitudinal_modes"),
        damping=_damping(t, vehicle if ok else None),
    )
    t.finish()
    return out


def _mode_count(t: Table, key: str):
    """``[model] <axis>_modes``: an integer >= 1 or ``"auto"`` (default)."""
    value = t.raw(key, AUTO_MODES)
    if value == AUTO_MODES:
        return AUTO_MODES
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        t.problems.add(InputError(t.key_where(key), f'an integer >= 1 or "{AUTO_MODES}" (every '
                                  "mode the time step resolves)", value))
        return None
    return value


def resolve_mode_counts(model: ModelConfig, event: str, dt: float | None) -> ModelConfig:
    """``model`` with ``"auto"`` mode counts resolved to numbers, and ``mode_rule`` set.

    ``"auto"`` on an axis the event integrates in time (``Event.time_models``): every mode
    of frequency <= ``f_cut = 1 / (MIN_STEPS_PER_PERIOD dt)`` in each of those models
    (the fewest over them), so the step resolves every kept mode; on an axis whose models
    the event does not integrate in time (ground winds' steady and harmonic responses):
    every mode; on an axis the event does not use: the count of the vehicle's pad model (a
    number nothing reads). An explicit count is kept as given.
    """
    from dataclasses import replace

    from mcloads.models.library import load_vehicle, vehicle_info

    ev = EVENT_REGISTRY[event]
    rules, counts = [], {}
    for axis in ("lateral", "longitudinal"):
        given = getattr(model, f"{axis}_modes")
        if given != AUTO_MODES:
            counts[axis] = given
            rules.append((axis, f"{given} (as given)"))
            continue
        timed = [c for a, c in ev.time_models if a == axis]
        used = [c for a, c in ev.models if a == axis]
        if timed and dt is not None and dt > 0:
            f_cut = 1.0 / (MIN_STEPS_PER_PERIOD * dt)
            n = min(sum(1 for f in load_vehicle(model.vehicle, axis=axis, condition=c)
                        .frequencies_hz if f <= f_cut) for c in timed)
            n = max(n, 1)
            counts[axis] = n
            rules.append((axis, f"{n} (auto: every mode <= {f_cut:.4g} Hz, "
                                f"{MIN_STEPS_PER_PERIOD} steps per period at dt = {dt:g} s)"))
        elif used:
            n = min(load_vehicle(model.vehicle, axis=axis, condition=c).n_modes for c in used)
            counts[axis] = n
            rules.append((axis, f"{n} (auto: all modes; the event integrates no {axis} "
                                "model in time)"))
        else:
            info = vehicle_info(model.vehicle)
            n = (load_vehicle(model.vehicle, axis=axis, condition="pad").n_modes
                 if axis in info.axes and "pad" in info.conditions else 1)
            counts[axis] = n
            rules.append((axis, f"{n} (auto; unused by event {event!r})"))
    return replace(model, lateral_modes=counts["lateral"],
                   longitudinal_modes=counts["longitudinal"], mode_rule=tuple(rules))


def check_vehicle_for_event(vehicle: str, event: str, units: str, outputs, source: str) -> bool:
    """InputError (every problem) when the vehicle cannot run ``event``: its unit system is
    not the campaign's, it lacks a model the event needs, mode-acceleration recovery is
    asked of a model with neither stiffness nor residual flexibility, or a liftoff on modal
    data has no launcher contact stiffness."""
    from mcloads.models.library import get_vehicle

    v = get_vehicle(vehicle)
    where = f"{source}: [model] vehicle"
    problems = Problems()
    if units in SYSTEMS and v.info.units != units:  # an unknown system: reported as units
        problems.add(InputError(where, f"a vehicle in the campaign's unit system {units!r} "
                                "(mcloads converts nothing inside a vehicle)",
                                v.info.units, detail=f"{v.path} declares {v.info.units!r}"))
    ev = EVENT_REGISTRY[event]
    for axis, condition in ev.models:
        if axis not in v.info.axes or condition not in v.info.conditions:
            problems.add(InputError(where, f"a vehicle with a {axis} {condition!r} model (for "
                                    f"event {event!r})", str(v.path), detail="missing"))
        elif outputs.recovery == "acceleration" and not v.static_complete(axis, condition):
            problems.add(InputError(
                f"{source}: [outputs] recovery", "'displacement' (mode displacement), or a "
                f"{axis} {condition!r} model with a stiffness matrix or residual_flexibility "
                f"in {v.path}: mode acceleration needs the static flexibility of the modes "
                "not supplied", outputs.recovery))
    if ev.check_vehicle is not None:
        for err in ev.check_vehicle(v, source):
            problems.add(err)
    problems.raise_if_any()
    return True


def _vehicle_usable(vehicle: str) -> bool:
    """Whether ``vehicle`` (a :attr:`ModelConfig.vehicle`) is a library name or a readable,
    valid vehicle file (its problems were reported by :func:`_vehicle`)."""
    from mcloads.models.library import get_vehicle, list_vehicles

    if vehicle in list_vehicles():
        return True
    try:
        get_vehicle(vehicle)
    except InputError:
        return False
    return True


def _vehicle(t: Table, default: str, base_dir) -> tuple[str, bool]:
    """``[model] vehicle``: a library name, or the path of a ``vehicle.toml`` (or of its
    folder) relative to the campaign file's folder. Returns the library name or the
    resolved absolute path, and whether it is usable; every problem of a vehicle file is
    reported here (file, row/key), once."""
    from mcloads.models.library import get_vehicle, is_vehicle_path, list_vehicles, vehicle_file

    value = t.string("vehicle", default)
    if not isinstance(value, str):
        return default, False  # a list/table/number: reported by t.string
    if value in list_vehicles():
        return value, True
    if not is_vehicle_path(value):
        t.problems.add(InputError(t.key_where("vehicle"), "a library vehicle (one of "
                                  + ", ".join(map(repr, list_vehicles())) + ") or the path of "
                                  "a vehicle.toml (docs/vehicle.md)", value))
        return value, False
    path = vehicle_file(value, base_dir)
    if not path.is_file():
        t.problems.add(InputError(t.key_where("vehicle"), "the path of an existing vehicle.toml "
                                  "(relative to the campaign file's folder)", value,
                                  detail=f"{path} not found"))
        return str(path), False
    try:
        get_vehicle(str(path))
    except InputError as exc:
        t.problems.add(exc)
        return str(path), False
    return str(path), True


DAMPING_EXPECTED = "a fraction of critical damping >= 0 and < 1"


def damping_classes(vehicle: str) -> tuple:
    """The mode classes ``[model] damping`` may name for library ``vehicle``."""
    from mcloads.models.library import vehicle_info
    from mcloads.models.modes import class_names

    return class_names(vehicle_info(vehicle).node_groups)


def _damping(t: Table, vehicle: str | None) -> DampingConfig:
    """``[model] damping``: a number or ``{ default = ..., <class> = ... }`` (docs/config.md).

    ``vehicle`` None (an unknown vehicle, reported already): class names are not checked.
    """
    d = ModelConfig().damping
    where = t.key_where("damping")
    value = t.raw("damping", None)
    problems = t.problems

    def fraction(at, v):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            problems.add(InputError(at, DAMPING_EXPECTED, v))
            return None
        if not 0.0 <= v < 1.0:
            problems.add(InputError(at, DAMPING_EXPECTED, v))
            return None
        return float(v)

    if value is None:
        return d
    if not isinstance(value, dict):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.add(InputError(where, f"{DAMPING_EXPECTED} (every elastic mode), or a "
                                    "table { default = <fraction>, <mode class> = <fraction>"
                                    ", ... }", value))
            return d
        z = fraction(where, value)
        return d if z is None else DampingConfig(default=z)
    valid = damping_classes(vehicle) if vehicle is not None else None
    keys = f"{DAMPING_DEFAULT_KEY!r} and mode classes" + (
        f" of vehicle {vehicle!r}: " + ", ".join(map(repr, valid)) if valid is not None else "")
    default, classes = d.default, []
    if DAMPING_DEFAULT_KEY not in value:
        problems.add(InputError(f"{where}.{DAMPING_DEFAULT_KEY}", "this key (required in a "
                                "damping table: the damping of the modes in no listed "
                                "class)", None, detail="missing"))
    for key, v in value.items():
        at = f"{where}.{key}" if _plain_key(key) else f"{where}.{json.dumps(key)}"
        if key != DAMPING_DEFAULT_KEY and valid is not None and key not in valid:
            close = _close_names(key, valid)
            problems.add(InputError(at, f"keys {keys}", key, detail="unknown key" + (
                f"; did you mean {' or '.join(map(repr, close))}?" if close else "")))
            continue
        z = fraction(at, v)
        if z is None:
            continue
        if key == DAMPING_DEFAULT_KEY:
            default = z
        else:
            classes.append((key, z))
    return DampingConfig(default=default, classes=tuple(classes))


def _close_names(key: str, valid) -> list:
    """Up to 3 of ``valid`` that ``key`` probably meant: same letters in another case, a
    part of one name (``"LH2"``), or a close spelling."""
    import difflib

    low = {v.lower(): v for v in valid}
    k = str(key).lower().replace("_", " ").strip()
    if k in low:
        return [low[k]]
    part = [v for lv, v in low.items() if k and (k in lv.split() or lv.startswith(k))]
    if 0 < len(part) <= 3:
        return part
    return [low[c] for c in difflib.get_close_matches(k, list(low), n=2, cutoff=0.6)]


def _plain_key(key: str) -> bool:
    return bool(key) and all(c.isalnum() or c in "-_" for c in key)


def _time(t: Table) -> TimeConfig:
    d = TimeConfig()
    dt = t.number("dt", d.dt, minimum=0.0, exclusive_min=True, dimension="time")
    duration = t.number("duration", d.duration, minimum=0.0, exclusive_min=True, dimension="time")
    t.finish()
    if dt and duration and dt > duration:
        t.problems.add(InputError(t.key_where("dt"), f"a step smaller than duration = {duration} s", dt))
    return TimeConfig(dt=dt or d.dt, duration=duration or d.duration)


def _outputs(t: Table) -> OutputsConfig:
    d = OutputsConfig()
    monitor = t.string_list("monitor", list(d.monitor))
    if monitor is not None and not monitor:
        t.problems.add(InputError(t.key_where("monitor"), "at least one output item name, or "
                                  "[\"all\"] for every item", monitor, detail="empty list"))
    elif monitor is not None and "all" in monitor and len(monitor) > 1:
        t.problems.add(InputError(t.key_where("monitor"), "[\"all\"] alone or a list of "
                                  "output item names", monitor))
        monitor = None
    out = OutputsConfig(
        recovery=t.string("recovery", d.recovery, choices=RECOVERY_METHODS),
        # an invalid list is reported above or by string_list; keep the default for the
        # model checks so one mistake is one error
        monitor=tuple(monitor) if monitor else d.monitor,
        histories=tuple(t.string_list("histories", list(d.histories)) or ()),
        interfaces=_interfaces(t),
    )
    t.finish()
    return out


def _interfaces(t: Table) -> tuple | None:
    """``[outputs] interfaces``: None when absent (all the vehicle's), else the listed names
    (checked against the vehicle by :func:`check_interfaces`)."""
    value = t.string_list("interfaces", None)
    return None if value is None else tuple(dict.fromkeys(value))


def check_interfaces(vehicle: str, outputs: OutputsConfig, source: str) -> tuple:
    """The interface names ``[outputs] interfaces`` selects; InputError for unknown ones."""
    from mcloads.models.library import vehicle_info

    known = tuple(vehicle_info(vehicle).interfaces)
    if outputs.interfaces is None:
        return known
    bad = [n for n in outputs.interfaces if n not in known]
    if bad:
        raise InputError(f"{source}: [outputs] interfaces",
                         f"interface names of vehicle {vehicle!r}: "
                         + ", ".join(map(repr, known)) + " (or [] for none)",
                         bad if len(bad) > 1 else bad[0], detail="unknown interface"
                         + ("s" if len(bad) > 1 else ""))
    return tuple(outputs.interfaces)


def _statistics(t: Table) -> StatisticsConfig:
    d = StatisticsConfig()
    p = t.number("probability", d.probability, minimum=0.0, maximum=1.0, exclusive_min=True)
    c = t.number("confidence", d.confidence, minimum=0.0, maximum=1.0, exclusive_min=True)
    design = t.string("design", d.design, choices=DESIGN_BOUNDS)
    pairs_raw = t.raw("pairs", [])
    pairs: list[tuple[str, str]] = []
    if not isinstance(pairs_raw, list):
        t.problems.add(InputError(t.key_where("pairs"), "a list of [item, item] pairs", pairs_raw))
    else:
        for i, pair in enumerate(pairs_raw):
            if (isinstance(pair, list) and len(pair) == 2 and all(isinstance(s, str) for s in pair)):
                pairs.append((pair[0], pair[1]))
            else:
                t.problems.add(InputError(f"{t.key_where('pairs')}[{i}]",
                                          "a pair of output item names", pair))
    stop = _stop(t.table("stop")) if t.has("stop") else None
    t.finish()
    if p is not None and p >= 1.0:
        t.problems.add(InputError(t.key_where("probability"), "a probability < 1", p))
    if c is not None and c >= 1.0:
        t.problems.add(InputError(t.key_where("confidence"), "a confidence < 1", c))
    return StatisticsConfig(probability=p, confidence=c, pairs=tuple(pairs), design=design,
                            stop=stop)


def _stop(t: Table) -> StopConfig | None:
    """``[statistics] stop = { tolerance, checkpoints, every, min_cases }`` (every key
    optional, defaults of :class:`StopConfig`); None when the value is not a table."""
    if not t.valid:
        return None
    d = StopConfig()
    tol = t.number("tolerance", d.tolerance, minimum=0.0, maximum=1.0, exclusive_min=True)
    k = t.integer("checkpoints", d.checkpoints, minimum=1)
    every = t.integer("every", d.every, minimum=1)
    min_cases = t.integer("min_cases", d.min_cases, minimum=3)
    t.finish()
    return StopConfig(tolerance=tol, checkpoints=k, every=every, min_cases=min_cases)


def _run(t: Table) -> RunConfig:
    d = RunConfig()
    out = RunConfig(
        batch_size=t.integer("batch_size", d.batch_size, minimum=1),
        retries=t.integer("retries", d.retries, minimum=0),
        fail_on_case_errors=t.boolean("fail_on_case_errors", d.fail_on_case_errors),
    )
    t.finish()
    return out


MIN_STEPS_PER_PERIOD = 10
"""Time steps per period of the highest retained mode required by validation. The
recurrence is exact at any step; sampling a sine's peak with n points per period misses
it by at most 1 - cos(pi/n) (4.9 % at n = 10, 2 % at n = 16)."""


def check_mode_counts(model: ModelConfig, event: str, source: str) -> bool:
    """InputError when ``[model] <axis>_modes`` exceeds the mode count of a model the event
    runs on (``Event.models``: ground winds' lateral pad model too, which no time step
    is checked against); a check of its own, whatever the other checks find."""
    from mcloads.models.library import load_vehicle

    problems = Problems()
    counts = {"lateral": model.lateral_modes, "longitudinal": model.longitudinal_modes}
    limit: dict = {}
    for axis, condition in (EVENT_REGISTRY[event].models if event in EVENT_REGISTRY else ()):
        m = load_vehicle(model.vehicle, axis=axis, condition=condition)
        limit[axis] = min(limit.get(axis, m.n_modes), m.n_modes)
    for axis, most in limit.items():
        n = counts[axis]
        if isinstance(n, int) and n > most:
            problems.add(InputError(f"{source}: [model] {axis}_modes",
                                    f"at most {most} (the {axis} model's mode count)", n))
    problems.raise_if_any()
    return True


def check_time_step(model: ModelConfig, time: TimeConfig, source: str,
                    axes=(("lateral", "pad"), ("longitudinal", "pad"))) -> None:
    """InputError when ``dt`` does not resolve the highest retained mode of ``axes``
    (mode counts above a model's are :func:`check_mode_counts`' error, skipped here)."""
    from mcloads.models.library import load_vehicle

    problems = Problems()
    counts = {"lateral": model.lateral_modes, "longitudinal": model.longitudinal_modes}
    for axis, condition in axes:
        n = counts[axis]
        m = load_vehicle(model.vehicle, axis=axis, condition=condition)
        if n > m.n_modes:
            continue
        f_max = float(m.frequencies_hz[n - 1])
        if f_max > 0 and time.dt > 1.0 / (MIN_STEPS_PER_PERIOD * f_max):
            problems.add(InputError(
                f"{source}: [time] dt",
                f"a step <= {1.0 / (MIN_STEPS_PER_PERIOD * f_max):.4g} s "
                f"({MIN_STEPS_PER_PERIOD} steps per period of {axis} mode {n} at "
                f"{f_max:.4g} Hz)", time.dt))
    problems.raise_if_any()


def _unknown_items(where: str, names, valid, expected: str,
                   unmonitored=()) -> InputError | None:
    """InputError listing the ``names`` not in ``valid``, with close matches.

    ``unmonitored``: items the model has but the campaign does not record (not monitored).
    """
    import difflib

    valid_set, elsewhere = set(valid), set(unmonitored)
    bad = list(dict.fromkeys(n for n in names if n not in valid_set))
    if not bad:
        return None
    notes = []
    missing = [n for n in bad if n in elsewhere]
    if missing:
        notes.append(f"not monitored: {', '.join(map(repr, missing[:4]))}"
                     f"{' ...' if len(missing) > 4 else ''}; add to [outputs] monitor")
    unknown = [n for n in bad if n not in elsewhere]
    if unknown:
        notes.append("unknown item" + ("s" if len(unknown) > 1 else ""))
    for n in unknown[:3]:
        close = difflib.get_close_matches(n, list(valid), n=3, cutoff=0.75)
        if close:
            notes.append(f"{n!r}: did you mean {' or '.join(map(repr, close))}?")
    return InputError(where, expected, bad if len(bad) > 1 else bad[0], detail="; ".join(notes))


def check_output_items(event: str, vehicle: str, outputs: OutputsConfig,
                       statistics: StatisticsConfig, source: str) -> int:
    """InputError for item names of ``[outputs]`` / ``[statistics] pairs`` the model lacks.

    ``monitor`` must name items of the event's model (``Event.items``); ``histories``
    and ``pairs`` items the campaign records (the monitored items and their parts). Returns
    the number of recorded items.
    """
    problems = Problems()
    try:
        interfaces = check_interfaces(vehicle, outputs, source)
    except InputError as err:
        problems.add(err)
        interfaces = tuple(n for n in outputs.interfaces or ()
                           if n in set(check_interfaces(vehicle, OutputsConfig(), source)))
    items = EVENT_REGISTRY[event].items(vehicle, interfaces)
    monitor = tuple(outputs.monitor)
    if monitor != ("all",):
        err = _unknown_items(f"{source}: [outputs] monitor",
                             monitor, items.monitorable,
                             f"\"all\" or output items of the {event} model: {items.pattern}")
        if err is not None:
            problems.add(err)
            monitor = tuple(m for m in monitor if m in set(items.monitorable)) or ("all",)
    recorded = items.recorded(monitor, outputs.recovery)
    every = items.recorded(("all",), outputs.recovery)
    what = f"items the campaign records ({items.recorded_note})"
    if outputs.histories:
        err = _unknown_items(f"{source}: [outputs] histories", outputs.histories, recorded,
                             f"{what}; {items.pattern}", every)
        if err is not None:
            problems.add(err)
    for i, pair in enumerate(statistics.pairs):
        err = _unknown_items(f"{source}: [statistics] pairs[{i}]", pair, recorded,
                             f"a pair of {what}; {items.pattern}", every)
        if err is not None:
            problems.add(err)
    problems.raise_if_any()
    return len(recorded)


def vehicle_nodes(vehicle: str) -> set[str]:
    """Node names present in every axis model (pad) of a vehicle (library name or path)."""
    from mcloads.models.library import load_vehicle, vehicle_info

    if not _vehicle_usable(vehicle):
        return set()  # reported as a [model] vehicle error by the caller
    nodes = None
    for axis in vehicle_info(vehicle).axes:
        here = set(load_vehicle(vehicle, axis=axis, condition="pad").node_station)
        nodes = here if nodes is None else nodes & here
    return nodes or set()


def _parse_inputs(raw, source, system, event, vehicle, model_nodes, seed, cases, sampling,
                  time, base_dir=None):
    """Validate the event's input sections (``Event.sections``) with its parser."""
    event = EVENT_REGISTRY[event]
    sections, parse = event.sections, event.parse_inputs

    from mcloads.models.library import get_vehicle

    nodes = (model_nodes or vehicle_nodes)(vehicle)
    if base_dir is None:
        base_dir = Path(source).parent if not source.startswith("<") else Path(".")
    table = {k: raw[k] for k in sections if k in raw}
    # the vehicle's roles (launcher node, engine roles, aero nodes) give input defaults
    usable = _vehicle_usable(vehicle)
    roles = get_vehicle(vehicle) if usable else None
    # "vehicle_readable": False when the vehicle file failed (its own errors are reported):
    # no input error for what its roles would have given
    return parse(table, source, system, model_nodes=nodes, base_dir=base_dir,
                 campaign={"dt": time.dt, "duration": time.duration,
                           "sampling": sampling, "seed": seed, "n_cases": cases,
                           "vehicle_readable": usable},
                 vehicle=roles)
