"""Wind soundings: the typed object, CSV readers, a seeded synthetic generator, the shipped
database of 99 SYNTHETIC soundings, and the per-case sounding choice.

Public API (stable; the flight-winds and ground-winds layers both use it)
------------------------------------------------------------------------
:class:`WindSounding`
    ``id``, ``altitude`` [length, strictly increasing], ``u`` and ``v`` [velocity] (east and
    north components of the velocity the air moves *toward*), ``units`` (the unit-system
    name the arrays are in), ``source``. Properties ``speed`` [velocity] and ``direction``
    [rad] / ``direction_deg`` [deg] (meteorological: the direction the wind blows *from*,
    clockwise from north, in [0, 360) deg). ``at(altitude) -> (u, v)`` interpolates
    linearly and holds the end values outside the sounding. ``to_system(system)``
    converts.
:func:`read_sounding` (path, system) -> WindSounding
    One CSV sounding, validated (see *File format*). Every problem -> :class:`InputError`
    naming the file and the line (and column), before any case runs.
:func:`read_soundings` (folder or list of paths, system) -> list of WindSounding
    Every ``*.csv`` of a folder, sorted by file name; all files' problems reported together.
:func:`load_database` (name="default", system="m-N-s") -> list of WindSounding
    ``"default"`` is the shipped database ``mcloads/inputs/data/soundings`` (99 SYNTHETIC
    soundings, 0-60 kft at 25 m, see its README); any other name is a folder path.
:func:`generate_sounding` (rng, sounding_id, ...) -> WindSounding
    A synthetic sounding from a ``np.random.Generator`` (reproducible from its seed).
:func:`generate_database` (seed, n=99) -> list; :func:`write_sounding` (sounding, path);
:func:`regenerate_default_database` (folder) rewrites the shipped files bit for bit.
:func:`sounding_choice` (soundings, ids=None, weights=None) -> Choice
    The per-case sounding parameter (a :class:`~mcloads.inputs.distributions.Choice` of
    sounding ids, equal weights by default): put it in a spec's ``parameters`` under
    :data:`SOUNDING_PARAMETER` (``"winds.sounding"``) so the drawn id lands in the manifest.
:func:`parse_winds_section` (table, where, system, base_dir) -> WindsSpec
    The ``[winds]`` table of a campaign file: ``database`` (``"default"`` or a folder,
    relative to the campaign file), optional ``soundings`` (subset of ids) and ``weights``.
    ``WindsSpec.parameters == {"winds.sounding": Choice}``; ``WindsSpec.by_id[id]``.
:func:`draw_sounding` (spec, plan, case_id) -> WindSounding
    The case's sounding, reproducible from (seed, case id) through
    :func:`mcloads.inputs.sampling.draw_case` (pass the whole spec's parameters when the
    sounding is one of several parameters: the draw depends on every parameter's name).

File format
-----------
Comma-separated text. Optional leading comment lines start with ``#``; a comment
``# id: NAME`` sets the sounding id (default: the file stem). The first non-comment line is
the header: one column per quantity, each carrying its unit, either ``name [unit]`` or
``name_unit``::

    altitude [m],u [m/s],v [m/s]
    altitude_ft,speed_kt,direction_deg

Quantities: ``altitude`` (aliases ``alt``, ``height``, ``z``) [length], and either ``u`` and
``v`` [velocity] or ``speed`` [velocity] and ``direction`` [angle, meteorological: from,
clockwise from north]. Units are those of :mod:`mcloads.models.units` (``m``, ``ft``,
``km``, ``m/s``, ``ft/s``, ``kt``, ``deg``, ``rad``); in the ``name_unit`` form ``m_s``,
``ft_s``, ``in_s`` stand for ``m/s``, ``ft/s``, ``in/s``. Checks: known columns and units,
no duplicate or missing column, numbers on every line, no NaN, altitude strictly
increasing, at least 2 levels, ``speed < 150 m/s`` (:data:`MAX_SPEED_M_S`), and
``speed >= 0`` where speed is given.

Synthetic generator (documented in ``docs/winds.md``)
-----------------------------------------------------
A monthly-mean-like profile, a jet whose peak lies between 25 and 40 kft (S66 Sec. 5.5:
peak winds at 25-40 kft) over a power-law boundary layer, with a mean direction near
west (the winter westerlies of a mid-latitude range, ASSUMPTION), plus random shear
(Ornstein-Uhlenbeck detail with a ~1 km correlation length) and small-scale turbulence
(~100 m), on a 25 m grid (the FPS-16 radar / Jimsphere resolution, S66 Sec. 5.5). The
shipped database holds 99 soundings because T96 drew 10 of 99 Jimsphere winds; the
soundings are SYNTHETIC, not measurements.
"""

from __future__ import annotations

import csv
import io
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Sequence

import numpy as np

from mcloads.inputs.distributions import LABEL, Choice, Problems, check_keys, is_number
from mcloads.models.errors import InputError
from mcloads.models.units import UnitError, UnitSystem, get_system, to_system

SOUNDING_PARAMETER = "winds.sounding"
"""Parameter path of the per-case sounding id in specs and manifests."""
MAX_SPEED_M_S = 150.0
"""Physical range check on a sounding's wind speed [m/s]."""
DEFAULT_DATABASE = "default"
DATABASE_SEED = 19660199
"""Seed of the shipped synthetic database (see :func:`regenerate_default_database`)."""
DATABASE_SIZE = 99
STEP_M = 25.0
"""FPS-16 radar / Jimsphere vertical resolution (S66 Sec. 5.5) [m]."""
TOP_FT = 60000.0

_ALIASES = {"alt": "altitude", "height": "altitude", "z": "altitude", "altitude": "altitude",
            "u": "u", "v": "v", "speed": "speed", "direction": "direction", "dir": "direction"}
_DIMENSION = {"altitude": "length", "u": "velocity", "v": "velocity", "speed": "velocity",
              "direction": "angle"}
_UNIT_ALIASES = {"m_s": "m/s", "ft_s": "ft/s", "in_s": "in/s", "mps": "m/s", "fps": "ft/s",
                 "kts": "kt", "knots": "kt", "knot": "kt"}


# The sounding ---------------------------------------------------------------------------
@dataclass(frozen=True)
class WindSounding:
    """One wind profile: wind components against altitude, in one unit system.

    Parameters
    ----------
    id : str
        Sounding name (file stem or ``# id:`` comment).
    altitude : ndarray, shape (n,)
        Altitude above the launch site, strictly increasing [length].
    u, v : ndarray, shape (n,)
        East and north components of the wind velocity (toward) [velocity].
    units : str
        Unit system of the arrays (``"m-N-s"`` or ``"in-lbf-s"``).
    source : str
        Where it came from (file path, ``"synthetic seed=..."``).
    """

    id: str
    altitude: np.ndarray
    u: np.ndarray
    v: np.ndarray
    units: str = "m-N-s"
    source: str = ""

    def __post_init__(self):
        for name in ("altitude", "u", "v"):
            a = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            a.setflags(write=False)
            object.__setattr__(self, name, a)
        if not (self.altitude.size == self.u.size == self.v.size >= 2):
            raise InputError(f"sounding {self.id!r}", "altitude, u and v of one length >= 2",
                             (self.altitude.size, self.u.size, self.v.size))
        if np.any(np.diff(self.altitude) <= 0):
            raise InputError(f"sounding {self.id!r} altitude", "strictly increasing values")

    @property
    def speed(self) -> np.ndarray:
        """Horizontal wind speed [velocity]."""
        return np.hypot(self.u, self.v)

    @property
    def direction(self) -> np.ndarray:
        """Meteorological direction the wind blows from, clockwise from north [rad]."""
        return np.mod(np.arctan2(-self.u, -self.v), 2.0 * np.pi)

    @property
    def direction_deg(self) -> np.ndarray:
        """:attr:`direction` in [deg]."""
        return np.degrees(self.direction)

    def at(self, altitude) -> tuple[np.ndarray, np.ndarray]:
        """Wind components ``(u, v)`` at ``altitude`` [length] (linear; ends held) [velocity]."""
        h = np.asarray(altitude, dtype=float)
        return np.interp(h, self.altitude, self.u), np.interp(h, self.altitude, self.v)

    def speed_at(self, altitude) -> np.ndarray:
        """Wind speed at ``altitude`` from the interpolated components [velocity]."""
        u, v = self.at(altitude)
        return np.hypot(u, v)

    def to_system(self, system: UnitSystem | str) -> "WindSounding":
        """The same sounding in another unit system."""
        target = get_system(system) if isinstance(system, str) else system
        here = get_system(self.units)
        fl = here.si_factor("length") / target.si_factor("length")
        fv = here.si_factor("velocity") / target.si_factor("velocity")
        return WindSounding(self.id, self.altitude * fl, self.u * fv, self.v * fv,
                            target.name, self.source)


def components_from_speed_direction(speed, direction_rad) -> tuple[np.ndarray, np.ndarray]:
    """East/north components of a wind of ``speed`` from meteorological ``direction`` [rad]."""
    speed = np.asarray(speed, dtype=float)
    direction_rad = np.asarray(direction_rad, dtype=float)
    return -speed * np.sin(direction_rad), -speed * np.cos(direction_rad)


# Reading ---------------------------------------------------------------------------------
def _parse_header_cell(cell: str, where: str, problems: Problems):
    """``"altitude [m]"`` / ``"altitude_ft"`` -> (quantity, SI factor, unit) or None."""
    text = cell.strip()
    m = re.fullmatch(r"([A-Za-z]+)\s*\[\s*([^\]]+?)\s*\]", text)
    if m:
        name, unit = m.group(1).lower(), m.group(2)
    else:
        m = re.fullmatch(r"([A-Za-z]+)_(.+)", text)
        if not m:
            problems.add(where, "a column 'quantity [unit]' or 'quantity_unit' "
                         "(e.g. 'altitude [m]', 'speed_kt')", text)
            return None
        name, unit = m.group(1).lower(), m.group(2)
        unit = _UNIT_ALIASES.get(unit.lower(), unit)
    quantity = _ALIASES.get(name)
    if quantity is None:
        problems.add(where, f"a quantity among {sorted(set(_ALIASES))}", name,
                     detail="unknown column")
        return None
    try:
        factor = to_system(unit, "m-N-s", _DIMENSION[quantity])
    except UnitError as err:
        problems.add(where, f"a unit of a {_DIMENSION[quantity]} for {quantity!r}", unit,
                     detail=str(err))
        return None
    return quantity, factor, unit


def read_text_file(path, what: str = "CSV file") -> str:
    """The text of ``path``; :class:`InputError` naming the full path when it cannot be read
    or is not UTF-8 text (with the line of the first bad byte). Shared by the input readers
    (soundings, thrust curves, trajectory and aerodynamic tables)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except IsADirectoryError:
        raise InputError(str(path), f"a readable {what}", None,
                         detail="a directory, not a file") from None
    except OSError as exc:
        raise InputError(str(path), f"a readable {what}", None,
                         detail=exc.strerror or str(exc)) from None
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise InputError(f"{path} line {line}", f"UTF-8 text (a {what})", None,
                         detail=f"not UTF-8 text: byte 0x{data[exc.start]:02x} at offset "
                                f"{exc.start}; save the file as UTF-8") from None


def _read_lines(path: Path):
    """(comment metadata, header (line no, cells), data rows [(line no, cells)])."""
    meta, header, rows = {}, None, []
    text = read_text_file(path, "CSV wind sounding")
    for lineno, cells in enumerate(csv.reader(io.StringIO(text, newline="")), start=1):
        if not cells or all(not c.strip() for c in cells):
            continue
        first = cells[0].strip()
        if header is None and first.startswith("#"):
            m = re.fullmatch(r"#\s*([A-Za-z_]+)\s*[:=]\s*(.*)", ",".join(cells).strip())
            if m:
                meta[m.group(1).lower()] = m.group(2).strip()
            continue
        if header is None:
            header = (lineno, cells)
        else:
            rows.append((lineno, cells))
    return meta, header, rows


def _columns(header, name, problems):
    """Map quantity -> (column index, SI factor, unit as written) from the header; checks
    the column set."""
    lineno, cells = header
    cols = {}
    for j, cell in enumerate(cells):
        parsed = _parse_header_cell(cell, f"{name} line {lineno} column {j + 1}", problems)
        if parsed is None:
            continue
        q, f, unit = parsed
        if q in cols:
            problems.add(f"{name} line {lineno} column {j + 1}", "each quantity once", cell,
                         detail="duplicate column")
        cols[q] = (j, f, unit)
    have = set(cols)
    if problems.errors:
        return None
    if "altitude" not in have:
        problems.add(f"{name} line {lineno}", "an 'altitude' column", ",".join(cells),
                     detail="missing column")
    pairs = ({"u", "v"}, {"speed", "direction"})
    if not any(p <= have for p in pairs) or all(p & have for p in pairs):
        problems.add(f"{name} line {lineno}",
                     "columns 'u' and 'v', or 'speed' and 'direction' (not both)",
                     ",".join(cells), detail="missing column")
    return None if problems.errors else cols


def _values(rows, cols, name, problems) -> dict:
    """Numbers of every column (SI), checked for count, format and NaN, with line numbers."""
    width = max(j for j, _, _ in cols.values()) + 1
    out = {q: np.empty(len(rows)) for q in cols}
    for i, (lineno, cells) in enumerate(rows):
        if len(cells) < width:
            problems.add(f"{name} line {lineno}", f"{width} comma-separated values",
                         ",".join(cells), detail="missing values")
            continue
        for q, (j, f, _) in cols.items():
            text = cells[j].strip()
            try:
                x = float(text)
            except ValueError:
                x = None
            if x is None or not math.isfinite(x):
                problems.add(f"{name} line {lineno} column {j + 1} ({q})", "a finite number",
                             text)
                x = math.nan
            out[q][i] = x * f
        if len(problems.errors) > 20:
            break
    return out


def _check_profile(vals, rows, cols, name, problems) -> None:
    """Altitudes strictly increasing, speeds >= 0 and physical; every value quoted as the
    file writes it (its number in its column's unit), the limit in that unit too."""
    lines = [r[0] for r in rows]
    alt = vals["altitude"]
    _, f_alt, u_alt = cols["altitude"]
    for i in np.flatnonzero(np.diff(alt) <= 0)[:5]:
        problems.add(f"{name} line {lines[i + 1]} (altitude)",
                     f"an altitude above the previous line's {alt[i] / f_alt:g} {u_alt} "
                     "(strictly increasing)", f"{alt[i + 1] / f_alt:g} {u_alt}",
                     detail=f"{'repeated' if alt[i + 1] == alt[i] else 'unsorted'} altitude")
    if "speed" in vals:
        speed = vals["speed"]
        _, f_sp, u_sp = cols["speed"]
        for i in np.flatnonzero(speed < 0)[:5]:
            problems.add(f"{name} line {lines[i]} (speed)", "a speed >= 0",
                         f"{speed[i] / f_sp:g} {u_sp}")
    else:
        speed = np.hypot(vals["u"], vals["v"])
        _, f_sp, u_sp = cols["u"]
    for i in np.flatnonzero(np.abs(speed) >= MAX_SPEED_M_S)[:5]:
        shown = (f"{speed[i] / f_sp:.4g} {u_sp}" if "speed" in vals else
                 f"u = {vals['u'][i] / f_sp:.4g}, v = {vals['v'][i] / cols['v'][1]:.4g} "
                 f"({float(speed[i]) / f_sp:.4g} {u_sp} in all)")
        problems.add(f"{name} line {lines[i]} (speed)",
                     f"a wind speed below {MAX_SPEED_M_S / f_sp:.4g} {u_sp} "
                     f"({MAX_SPEED_M_S:g} m/s, physical range)", shown)


def read_sounding(path, system: UnitSystem | str = "m-N-s", *,
                  sounding_id: str | None = None) -> WindSounding:
    """Read and validate one CSV wind sounding (format in the module notes).

    Parameters
    ----------
    path : str or Path
        CSV file.
    system : UnitSystem or str
        Unit system of the returned arrays.
    sounding_id : str, optional
        Overrides the ``# id:`` comment and the file stem.

    Returns
    -------
    WindSounding

    Raises
    ------
    InputError or InputErrors
        Each naming the file and the line (and column): unknown column or unit, missing
        column, non-numeric or NaN value, non-increasing altitude, speed out of range.
    """
    path = Path(path)
    name = str(path)
    if not path.is_file():
        raise InputError(name, "a wind-sounding CSV file", None, detail="no such file")
    problems = Problems()
    meta, header, rows = _read_lines(path)
    if header is None:
        raise InputError(name, "a header line and data lines", "an empty file")
    cols = _columns(header, name, problems)
    problems.raise_if_any()
    if len(rows) < 2:
        raise InputError(f"{name} line {header[0] if not rows else rows[0][0]}",
                         "a header line and at least 2 data lines", len(rows),
                         detail="header only" if not rows else None)
    vals = _values(rows, cols, name, problems)
    problems.raise_if_any()
    _check_profile(vals, rows, cols, name, problems)
    problems.raise_if_any()
    if "u" in vals:
        u, v = vals["u"], vals["v"]
    else:
        u, v = components_from_speed_direction(vals["speed"], vals["direction"])
    sid = sounding_id or meta.get("id") or path.stem
    return WindSounding(sid, vals["altitude"], u, v, "m-N-s", name).to_system(system)


def read_soundings(paths, system: UnitSystem | str = "m-N-s") -> list[WindSounding]:
    """Read a folder's ``*.csv`` (sorted) or a list of files; all problems reported together.

    Raises InputError when two soundings share an id or there is no file.
    """
    if isinstance(paths, (str, Path)) and Path(paths).is_dir():
        files = sorted(Path(paths).glob("*.csv"))
        if not files:
            raise InputError(str(paths), "a folder holding *.csv wind soundings", None,
                             detail="no CSV file")
    else:
        files = [Path(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths)]
    problems = Problems()
    out, seen = [], {}
    for f in files:
        s = problems.capture(read_sounding, f, system)
        if s is None:
            continue
        if s.id in seen:
            problems.add(str(f), "a sounding id not used by another file", s.id,
                         detail=f"also in {seen[s.id]}")
        seen[s.id] = str(f)
        out.append(s)
    problems.raise_if_any()
    return out


def default_database_folder():
    """The shipped database folder (a :mod:`importlib.resources` traversable)."""
    return resources.files("mcloads.inputs") / "data" / "soundings"


_DB_CACHE: dict = {}


def load_database(name: str = DEFAULT_DATABASE, system: UnitSystem | str = "m-N-s",
                  base_dir=".") -> list[WindSounding]:
    """The soundings of a database: ``"default"`` (shipped, 99 SYNTHETIC) or a folder path.

    Relative folder paths are resolved against ``base_dir``. Results are cached per
    (folder, system); the soundings are immutable.
    """
    sysname = system if isinstance(system, str) else system.name
    if name == DEFAULT_DATABASE:
        folder = Path(str(default_database_folder()))
    else:
        folder = Path(name)
        if not folder.is_absolute():
            folder = Path(base_dir) / folder
        folder = folder.resolve()  # soundings are named by their full path in messages
        if not folder.is_dir():
            raise InputError(f"wind database {name!r}", "'default' or a folder of CSV soundings",
                             str(folder), detail="no such folder")
    key = (str(folder.resolve()), sysname)
    if key not in _DB_CACHE:
        _DB_CACHE[key] = tuple(read_soundings(folder, sysname))
    return list(_DB_CACHE[key])


# Writing and generating -------------------------------------------------------------------
def write_sounding(sounding: WindSounding, path, comments: Sequence[str] = (),
                   decimals: int = 2) -> Path:
    """Write a sounding as ``altitude [m],u [m/s],v [m/s]`` CSV (``# id:`` comment first)."""
    s = sounding.to_system("m-N-s")
    path = Path(path)
    lines = [f"# id: {s.id}"] + [f"# {c}" for c in comments] + ["altitude [m],u [m/s],v [m/s]"]
    for h, u, v in zip(s.altitude, s.u, s.v):
        lines.append(f"{h:.1f},{u:.{decimals}f},{v:.{decimals}f}")
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def mean_wind_profile(altitude_m, jet_speed_m_s, jet_altitude_m, jet_width_m,
                      surface_speed_m_s=5.0, boundary_layer_m=300.0, exponent=1.0 / 7.0):
    """Mean wind speed: power-law boundary layer plus a Gaussian jet [m/s].

    ``V(h) = V_s (min(h, h_bl)/h_bl)^k + (V_jet - V_s) exp(-((h - h_jet)/w)^2)`` for
    ``h >= 0`` (``k = 1/7``, the standard open-terrain power law; ASSUMPTION). The jet peak
    ``h_jet`` is drawn between 25 and 40 kft (S66 Sec. 5.5).
    """
    h = np.maximum(np.asarray(altitude_m, dtype=float), 0.0)
    boundary = surface_speed_m_s * (np.clip(h, 1.0, boundary_layer_m) / boundary_layer_m) ** exponent
    jet = (jet_speed_m_s - surface_speed_m_s) * np.exp(-(((h - jet_altitude_m) / jet_width_m) ** 2))
    return boundary + np.maximum(jet, 0.0)


def ou_detail(rng: np.random.Generator, n: int, step_m: float, length_m: float,
              std: float) -> np.ndarray:
    """Ornstein-Uhlenbeck (exponentially correlated) random detail on a uniform grid.

    Exact discretisation: ``x_k = a x_{k-1} + std sqrt(1 - a^2) e_k``, ``a = exp(-dz/L)``,
    stationary from the first point [same unit as ``std``].
    """
    a = math.exp(-step_m / length_m)
    e = rng.standard_normal(n)
    x = np.empty(n)
    x[0] = std * e[0]
    b = std * math.sqrt(1.0 - a * a)
    for k in range(1, n):
        x[k] = a * x[k - 1] + b * e[k]
    return x


def generate_sounding(rng: np.random.Generator, sounding_id: str, *, top_m: float = TOP_FT * 0.3048,
                      step_m: float = STEP_M, mean_direction_deg: float = 270.0,
                      system: UnitSystem | str = "m-N-s") -> WindSounding:
    """One synthetic sounding drawn from ``rng`` (reproducible from its seed).

    Draws, in this order: jet speed ~ U(25, 75) m/s, jet-peak altitude ~ U(25, 40) kft
    (S66 Sec. 5.5), jet half-width ~ U(2.5, 4.5) km, surface speed ~ U(2, 8) m/s, mean
    direction ``mean_direction_deg`` + N(0, 20 deg) with a linear veer of N(0, 15 deg)
    over the column, then shear detail (OU, L = 1 km, std 3 m/s per component) and
    turbulence (OU, L = 100 m, std 1 m/s per component). All ranges are ASSUMPTIONS
    (monthly-mean-like winter profiles of a mid-latitude range). Speeds are capped at
    120 m/s. Grid ``0, step_m, ..., <= top_m`` [m].
    """
    h = np.arange(0.0, top_m + 0.5 * step_m, step_m)
    n = h.size
    jet_speed = rng.uniform(25.0, 75.0)
    jet_alt = rng.uniform(25000.0, 40000.0) * 0.3048
    width = rng.uniform(2500.0, 4500.0)
    surface = rng.uniform(2.0, 8.0)
    d0 = math.radians(mean_direction_deg + rng.normal(0.0, 20.0))
    veer = math.radians(rng.normal(0.0, 15.0))
    speed = mean_wind_profile(h, jet_speed, jet_alt, width, surface)
    direction = d0 + veer * h / h[-1]
    u, v = components_from_speed_direction(speed, direction)
    u = u + ou_detail(rng, n, step_m, 1000.0, 3.0) + ou_detail(rng, n, step_m, 100.0, 1.0)
    v = v + ou_detail(rng, n, step_m, 1000.0, 3.0) + ou_detail(rng, n, step_m, 100.0, 1.0)
    s = np.hypot(u, v)
    cap = np.where(s > 120.0, 120.0 / np.maximum(s, 1e-12), 1.0)
    return WindSounding(sounding_id, h, u * cap, v * cap, "m-N-s",
                        f"synthetic ({sounding_id})").to_system(system)


def database_ids(n: int = DATABASE_SIZE) -> list[str]:
    """Ids of the shipped soundings: ``syn_000`` ... ``syn_098``."""
    return [f"syn_{k:03d}" for k in range(n)]


def generate_database(seed: int = DATABASE_SEED, n: int = DATABASE_SIZE,
                      system: UnitSystem | str = "m-N-s") -> list[WindSounding]:
    """``n`` synthetic soundings; sounding k from ``SeedSequence(seed, spawn_key=(k,))``."""
    out = []
    for k, sid in enumerate(database_ids(n)):
        rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(k,)))
        out.append(generate_sounding(rng, sid, system=system))
    return out


def regenerate_default_database(folder, seed: int = DATABASE_SEED,
                                n: int = DATABASE_SIZE) -> list[Path]:
    """Write the shipped database files into ``folder`` (identical to the package data)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for s in generate_database(seed, n):
        paths.append(write_sounding(s, folder / f"{s.id}.csv", comments=(
            f"SYNTHETIC sounding (mcloads.inputs.winds.generate_database(seed={seed}))",
            "not a measurement; see README.md")))
    return paths


# Per-case choice -----------------------------------------------------------------------------
def sounding_choice(soundings: Sequence[WindSounding], ids: Sequence[str] | None = None,
                    weights: Sequence[float] | None = None) -> Choice:
    """The per-case sounding parameter: a Choice of ids (equal weights by default)."""
    ids = [s.id for s in soundings] if ids is None else list(ids)
    w = [1.0] * len(ids) if weights is None else [float(x) for x in weights]
    total = sum(w)
    return Choice(tuple(ids), tuple(x / total for x in w), "-")


@dataclass(frozen=True)
class WindsSpec:
    """The validated ``[winds]`` table: the soundings and the per-case choice."""

    database: str
    soundings: tuple
    parameters: dict = field(default_factory=dict)
    data_files: tuple = ()  # (config name, full path, kind) of a user database's CSVs

    @property
    def by_id(self) -> dict:
        return {s.id: s for s in self.soundings}


def parse_winds_section(table: dict, where: str, system: UnitSystem | str,
                        base_dir=".") -> WindsSpec:
    """Validate ``[winds]``: ``database``, optional ``soundings`` (ids) and ``weights``.

    Returns a :class:`WindsSpec` whose ``parameters`` are ``{"winds.sounding": Choice}``.
    Every sounding of the database is read and validated here, before any case runs.
    """
    w = f"{where}: [winds]"
    if not isinstance(table, dict):
        raise InputError(w, "a [winds] table", table)
    problems = Problems()
    check_keys(table, {"database", "soundings", "weights"}, w, problems)
    name = table.get("database", DEFAULT_DATABASE)
    if not isinstance(name, str):
        problems.add(f"{w} database", "'default' or a folder path (string)", name)
        name = DEFAULT_DATABASE
    problems.raise_if_any()
    try:
        soundings = load_database(name, system, base_dir)
    except InputError as err:
        raise InputError(f"{w} database", "a readable wind database", name,
                         detail=str(err)) from None
    ids = table.get("soundings")
    known = [s.id for s in soundings]
    if ids is not None:
        if not (isinstance(ids, list) and ids and all(isinstance(i, str) for i in ids)):
            problems.add(f"{w} soundings", "a non-empty list of sounding ids", ids)
            ids = None
        else:
            for i in ids:
                if i not in known:
                    problems.add(f"{w} soundings", f"ids of database {name!r} "
                                 f"(e.g. {known[:3]})", i, detail="no such sounding")
    weights = table.get("weights")
    n = len(ids) if ids else len(known)
    if weights is not None and not (isinstance(weights, list) and len(weights) == n
                                    and all(is_number(x) and x >= 0 for x in weights)
                                    and sum(weights) > 0):
        problems.add(f"{w} weights", f"{n} numbers >= 0 with a sum > 0", weights)
    problems.raise_if_any()
    choice = sounding_choice(soundings, ids, weights)
    return WindsSpec(name, tuple(soundings), {SOUNDING_PARAMETER: choice},
                     database_files(name, base_dir))


def database_files(name: str, base_dir=".") -> tuple:
    """``(config name, full path, kind)`` of the CSV files of a user wind database (``()`` for the
    shipped ``"default"``: it belongs to the installed version), as :func:`load_database`
    reads them; the campaign identity hashes their contents."""
    if name == DEFAULT_DATABASE:
        return ()
    folder = Path(name) if Path(name).is_absolute() else Path(base_dir) / name
    return tuple((f"{name.rstrip('/')}/{f.name}", str(f.resolve()), "wind sounding")
                 for f in sorted(folder.glob("*.csv")))


def draw_sounding(spec, plan, case_id: int) -> WindSounding:
    """The sounding of case ``case_id`` (reproducible from (plan.seed, case id)).

    ``spec`` has ``parameters`` (including ``"winds.sounding"``) and ``soundings`` (or
    ``by_id``); ``plan`` is the campaign's :class:`~mcloads.inputs.sampling.SamplingPlan`.
    """
    from mcloads.inputs.sampling import draw_case

    sid = draw_case(spec.parameters, plan, case_id)[SOUNDING_PARAMETER]
    return spec.by_id[sid]


__all__ = [
    "WindSounding", "WindsSpec", "read_sounding", "read_soundings", "load_database",
    "generate_sounding", "generate_database", "regenerate_default_database", "write_sounding",
    "sounding_choice", "parse_winds_section", "draw_sounding", "mean_wind_profile",
    "components_from_speed_direction", "SOUNDING_PARAMETER", "MAX_SPEED_M_S", "LABEL",
]
