"""Vehicle files: a ``vehicle.toml`` and the data files beside it (docs/vehicle.md).

A vehicle folder holds one ``vehicle.toml`` (format, unit system, roles, which file holds
what) and either stick tables (``[stick]``: nodes, lateral beams/springs, axial
bars/springs, CSV) or modal data (``[modal]``, read by :mod:`mcloads.models.vehicle_modal`).
:func:`read_vehicle` checks everything it can without solving a model and raises one
:class:`~mcloads.models.errors.InputError` listing every problem, one per line, each naming
the file and the key or the CSV line (header = line 1); :func:`check_vehicle` returns the
same problems as strings and also builds every axis/condition model.

Every number in the folder is in the one unit system ``units`` names; nothing is converted
(``weight`` columns are divided by that system's standard gravity, as documented).

>>> v = read_vehicle("my-vehicle/vehicle.toml")
>>> pad = v.model("lateral", "pad")
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .blas import blas_threads
from .errors import InputError, InputErrors, Problems
from .fem import AxialBar, Beam, Node, Spring, Structure
from .modal_model import ModalModel
from .modes import modal_model_from_structure
from .units import SYSTEMS, get_system, weight_to_mass

FORMAT = 1
AXES = ("lateral", "longitudinal")
BUILTIN_CONDITIONS = ("pad", "free")
DEFAULT_DAMPING = 0.01  # fraction of critical of the cached all-mode models
LATERAL_TYPES = {"beam": "beam", "b": "beam", "translational": "translational", "ts": "translational",
                 "rotational": "rotational", "rs": "rotational"}
# "AX" is the longitudinal spring code of the embedded vehicle's table (kept as it is)
AXIAL_TYPES = {"bar": "bar", "axial": "axial", "as": "axial", "ax": "axial"}
NODE_COLUMNS = ("node", "station", "mass", "weight", "inertia", "weight_inertia")
LATERAL_COLUMNS = ("type", "n1", "n2", "ei1", "ei2", "kag1", "kag2", "k")
AXIAL_COLUMNS = ("type", "n1", "n2", "ea1", "ea2", "k")
DAMPING_COLUMN = "damping_percent_critical"

_TOP_KEYS = ("format", "name", "description", "units", "notes", "stick", "modal", "conditions",
             "roles", "reference")
_STICK_KEYS = ("grounded", "nodes", "lateral", "longitudinal")
_TABLE_KEYS = ("file", "columns", "scale")
_CONDITION_KEYS = ("base", "axes", "weights", "damping", "damping_label", "notes")
_ROLE_KEYS = ("launcher", "engines", "interfaces", "payload_nodes", "aero_nodes", "node_groups")
_ENGINE_KEYS = ("node", "gimbal", "moment_node", "arm", "thrust", "curves")
_LAUNCHER_KEYS = ("node", "ground", "contact_stiffness")
_INTERFACE_KEYS = ("node", "element", "station", "radius", "label")


# ------------------------------------------------------------------------------------
# Roles and metadata
# ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Interface:
    """A structural interface: node, station, the element just aft of it, the shell
    radius and a human label.

    Attributes
    ----------
    node : str
        Interface node (the loads are recovered at this end of ``element_aft``).
    station_in : float
        Station of the node [length of the vehicle's unit system].
    element_aft : str
        The element just aft of the node (``"n1-n2"``).
    radius_in : float
        Radius of the cylindrical shell at the interface [length], for the equivalent
        axial loads ``P -+ 2 M / R``; NaN when not given.
    label : str
        Human name (``"Stage/payload interface"``).
    """

    node: str
    station_in: float
    element_aft: str
    radius_in: float = float("nan")
    label: str = ""


@dataclass(frozen=True)
class EngineRole:
    """Defaults of a campaign engine with ``role = name`` ([roles.engines.NAME]).

    Attributes
    ----------
    name : str
    node : str
        Thrust (axial) node, where the engine mass is lumped.
    gimbal : str
        Lateral force node (thrust line); default ``node``.
    moment_node : str
        Where the differential-thrust couple acts; default ``node``.
    arm : float
        Lateral arm of the engine [length] (differential couple); default 0.
    thrust : float or None
        Nominal thrust [force] (flight-winds control default).
    curves : str
        Thrust-curve library of its buildup; default ``"default"``.
    """

    name: str
    node: str
    gimbal: str
    moment_node: str
    arm: float = 0.0
    thrust: float | None = None
    curves: str = "default"


@dataclass(frozen=True)
class LauncherRole:
    """The launcher: vehicle node it holds, the grounded node, axial contact stiffness
    [force/length] (None when not given)."""

    node: str
    ground: str
    contact_stiffness: float | None = None


@dataclass(frozen=True)
class VehicleInfo:
    """Node roles and metadata of a vehicle.

    Attributes
    ----------
    name, description : str
    axes, conditions : tuple of str
        Axes with a model; conditions (``"pad"``, ``"free"``, then ``[conditions.*]``).
    units : str
        Unit-system name.
    engine_nodes : dict
        Engine -> node where its mass is lumped (``{"main": "E"}``).
    gimbal_nodes : dict
        Engine -> gimbal node where thrust acts (``{"main": "E"}``).
    launcher_node : str or None
        Vehicle node held by the launcher.
    ground_node : str or None
        Grounded launcher node.
    interfaces : dict
        Name -> :class:`Interface`.
    payload_nodes : tuple of str
        Nodes whose load factors a campaign reports.
    node_groups : dict
        Subsystem label -> node ids (mode descriptions, damping classes), file order.
    notes : str
    engines : dict
        Name -> :class:`EngineRole`.
    launcher : LauncherRole or None
    aero_nodes : tuple of str
        Outer mould line nodes for ground winds, nose to base.
    source : str
        Path of the ``vehicle.toml``, or ``"library:<name>"``.
    """

    name: str
    description: str
    axes: tuple
    conditions: tuple
    units: str
    engine_nodes: dict
    gimbal_nodes: dict
    launcher_node: str | None
    ground_node: str | None
    interfaces: dict
    payload_nodes: tuple = ()
    node_groups: dict = field(default_factory=dict)
    notes: str = ""
    engines: dict = field(default_factory=dict)
    launcher: LauncherRole | None = None
    aero_nodes: tuple = ()
    source: str = ""


def _keys(table: dict, allowed, where: str, p: Problems) -> None:
    for key in table:
        if key not in allowed:
            p.add(f"{where} {key}", f"one of the keys {sorted(allowed)}", key, detail="unknown key")


def _missing(where: str, key: str, p: Problems) -> None:
    p.add(f"{where} {key}", "this key to be present", None, detail="missing key")


def _get_str(t: dict, key: str, where: str, p: Problems, default=None, required=False):
    if key not in t:
        if required:
            _missing(where, key, p)
        return default
    v = t[key]
    if not isinstance(v, str) or not v.strip():
        p.add(f"{where} {key}", "a non-empty string", v)
        return default
    return v


def _get_num(t: dict, key: str, where: str, p: Problems, default=None, positive=False):
    if key not in t:
        return default
    v = t[key]
    ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    if not ok or (positive and v <= 0):
        p.add(f"{where} {key}", "a number > 0" if positive else "a finite number", v)
        return default
    return float(v)


def _get_table(t: dict, key: str, where: str, p: Problems, required=False):
    if key not in t:
        if required:
            _missing(where, key, p)
        return None
    v = t[key]
    if not isinstance(v, dict):
        p.add(f"{where} {key}", "a table", v)
        return None
    return v


def _get_str_list(t: dict, key: str, where: str, p: Problems) -> tuple:
    if key not in t:
        return ()
    v = t[key]
    if not isinstance(v, list) or not all(isinstance(x, str) and x.strip() for x in v):
        p.add(f"{where} {key}", "a list of node ids (strings)", v)
        return ()
    if len(set(v)) != len(v):
        p.add(f"{where} {key}", "each node once", v)
    return tuple(v)


# ------------------------------------------------------------------------------------
# Files
# ------------------------------------------------------------------------------------
class _Files:
    """Reads each file once as bytes, in order; the digest covers exactly what was read."""

    def __init__(self, folder: Path):
        self.folder = folder
        self.read: dict[Path, bytes] = {}

    def get(self, name, where: str, p: Problems) -> tuple[Path, bytes] | None:
        if not isinstance(name, str) or not name.strip():
            p.add(where, "a file name (string)", name)
            return None
        path = self.folder / name
        if path in self.read:
            return path, self.read[path]
        if not path.is_file():
            p.add(where, "an existing file in the vehicle folder", name, detail=f"{path} not found")
            return None
        data = path.read_bytes()
        self.read[path] = data
        return path, data


def file_digest(paths, folder: Path) -> str:
    """sha256 over the names (relative to ``folder``) and bytes of ``paths``, in order."""
    h = hashlib.sha256()
    for path in paths:
        data = Path(path).read_bytes()
        _digest_add(h, Path(path), data, folder)
    return h.hexdigest()


def _digest_add(h, path: Path, data: bytes, folder: Path) -> None:
    try:
        name = path.relative_to(folder).as_posix()
    except ValueError:
        name = path.name
    h.update(name.encode("utf-8") + b"\0" + str(len(data)).encode() + b"\0" + data)


@dataclass
class _Csv:
    """A CSV file as read: header, rows of raw strings, the line number of each row."""

    path: Path
    header: list
    rows: list
    lines: list


def _read_csv(path: Path, data: bytes, p: Problems) -> _Csv | None:
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        p.add(f"{path}", "a UTF-8 text CSV file", None, detail=str(exc))
        return None
    reader = csv.reader(io.StringIO(text, newline=""))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        p.add(f"{path} line 1", "a header line", "an empty file")
        return None
    except csv.Error as exc:
        p.add(f"{path} line 1", "a CSV header line", None, detail=str(exc))
        return None
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        p.add(f"{path} line 1", "unique column names", dup)
    rows, lines, prev = [], [], reader.line_num
    try:
        for row in reader:
            start, prev = prev + 1, reader.line_num
            if not row or all(not c.strip() for c in row):
                continue
            if len(row) > len(header):
                p.add(f"{path} line {start}", f"at most {len(header)} cells (the header's)", len(row))
                continue
            rows.append(dict(zip(header, [c.strip() for c in row] + [""] * (len(header) - len(row)))))
            lines.append(start)
    except csv.Error as exc:
        p.add(f"{path} line {reader.line_num}", "valid CSV", None, detail=str(exc))
        return None
    return _Csv(path, header, rows, lines)


class _Columns:
    """Standard column -> file column and scale, from a file's table in vehicle.toml."""

    def __init__(self, table: dict, standard, where: str, csvf: _Csv, p: Problems):
        self.csv, self.p = csvf, p
        self.map = {c: c for c in standard}
        self.scale = {}
        cols = _get_table(table, "columns", where, p) or {}
        for std, col in cols.items():
            if std not in standard:
                p.add(f"{where} columns.{std}", f"one of the standard columns {list(standard)}", std,
                      detail="unknown column")
            elif not isinstance(col, str) or not col.strip():
                p.add(f"{where} columns.{std}", "a column name of the file (string)", col)
            elif col not in csvf.header:
                p.add(f"{where} columns.{std}", f"a column of {csvf.path.name} {csvf.header}", col)
            else:
                self.map[std] = col
        for std, s in (_get_table(table, "scale", where, p) or {}).items():
            if std not in standard:
                p.add(f"{where} scale.{std}", f"one of the standard columns {list(standard)}", std,
                      detail="unknown column")
            elif isinstance(s, bool) or not isinstance(s, (int, float)) or not math.isfinite(s) or s <= 0:
                p.add(f"{where} scale.{std}", "a number > 0", s)
            else:
                self.scale[std] = float(s)

    def has(self, std: str) -> bool:
        return self.map[std] in self.csv.header

    def label(self, std: str) -> str:
        col = self.map[std]
        return col if col == std else f"{col} ({std})"

    def require(self, std: str) -> bool:
        if self.has(std):
            return True
        col = self.map[std]
        self.p.add(f"{self.csv.path} line 1", f"a column {col!r}" + (f" ({std})" if col != std else ""),
                   self.csv.header, detail="missing column")
        return False

    def text(self, i: int, std: str) -> str:
        return self.csv.rows[i].get(self.map[std], "") if self.has(std) else ""

    def where(self, i: int, std: str) -> str:
        return f"{self.csv.path} line {self.csv.lines[i]} {self.label(std)}"

    def node(self, i: int, std: str):
        s = self.text(i, std)
        if not s:
            self.p.add(self.where(i, std), "a node id", "")
            return None
        return s

    def number(self, i: int, std: str, *, required=True, minimum=None, strict=False):
        """The cell as a float times its scale; None for a blank optional cell or on a
        problem (recorded). ``minimum``: the value must be >= it (> it when ``strict``)."""
        s = self.text(i, std)
        if not s:
            if required:
                self.p.add(self.where(i, std), "a number", "", detail="blank cell")
            return None
        try:
            x = float(s)
        except ValueError:
            self.p.add(self.where(i, std), "a number", s)
            return None
        if not math.isfinite(x):
            self.p.add(self.where(i, std), "a finite number", s)
            return None
        if std in self.scale:
            x = x * self.scale[std]
        if minimum is not None and (x < minimum or (strict and x == minimum)):
            self.p.add(self.where(i, std), f"a number {'>' if strict else '>='} {minimum:g}", s)
            return None
        return x


# ------------------------------------------------------------------------------------
# Parsed description (internal)
# ------------------------------------------------------------------------------------
@dataclass
class _Condition:
    name: str
    base: str
    axes: tuple
    masses: dict = field(default_factory=dict)  # node -> mass override [mass]
    damping_pct: np.ndarray | None = None
    damping_label: str = ""
    notes: str = ""


@dataclass
class _Stick:
    nodes: list = field(default_factory=list)  # Node, file order
    masses: dict = field(default_factory=dict)
    inertias: dict = field(default_factory=dict)
    node_lines: dict = field(default_factory=dict)  # node -> (file, line)
    grounded: tuple = ()
    lateral: tuple | None = None  # (beams, springs)
    lateral_names: dict = field(default_factory=dict)  # element name -> ends, every valid row
    longitudinal: tuple | None = None  # (bars, springs)
    merge: dict = field(default_factory=dict)  # longitudinal: merged node -> host

    def axis_nodes(self, axis: str) -> list:
        if axis == "longitudinal":
            return [n for n in self.nodes if n.id not in self.merge]
        return list(self.nodes)


@dataclass
class _Spec:
    toml: Path
    name: str
    system: object
    stick: _Stick | None
    modal: dict | None  # (axis, condition) -> ModalModel | None
    modal_table: dict | None
    conditions: dict  # name -> _Condition (beyond pad/free)
    model_notes: dict  # (axis, condition) -> str
    references: dict  # name -> (path, bytes)


# ------------------------------------------------------------------------------------
# Stick tables
# ------------------------------------------------------------------------------------
def _read_nodes(table: dict, where: str, files: _Files, system, p: Problems, st: _Stick) -> None:
    _keys(table, _TABLE_KEYS, where, p)
    got = files.get(table.get("file"), f"{where} file", p) if "file" in table else _missing(where, "file", p)
    if not got:
        return
    csvf = _read_csv(*got, p)
    if csvf is None:
        return
    c = _Columns(table, NODE_COLUMNS, where, csvf, p)
    ok = c.require("node") & c.require("station")
    kind = [k for k in ("mass", "weight") if c.has(k)]
    if len(kind) != 1:
        p.add(f"{csvf.path} line 1", "exactly one of the columns 'mass' or 'weight'", csvf.header)
        ok = False
    rot = [k for k in ("inertia", "weight_inertia") if c.has(k)]
    if len(rot) > 1:
        p.add(f"{csvf.path} line 1", "at most one of the columns 'inertia' or 'weight_inertia'", csvf.header)
        ok = False
    if not ok:
        return
    for i, line in enumerate(csvf.lines):
        nid = c.node(i, "node")
        station = c.number(i, "station")
        m = c.number(i, kind[0], required=False, minimum=0.0)
        r = c.number(i, rot[0], required=False, minimum=0.0) if rot else None
        if nid is None:
            continue
        if nid in st.node_lines:
            p.add(c.where(i, "node"), "each node once", nid,
                  detail=f"also on line {st.node_lines[nid][1]}")
            continue
        st.node_lines[nid] = (csvf.path, line)
        st.nodes.append(Node(nid, station if station is not None else float("nan")))
        if m is not None:
            st.masses[nid] = float(weight_to_mass(m, system)) if kind[0] == "weight" else m
        if r is not None:
            st.inertias[nid] = float(weight_to_mass(r, system)) if rot[0] == "weight_inertia" else r


def _element_nodes(c: _Columns, i: int, st: _Stick, axis: str, p: Problems):
    n1, n2 = c.node(i, "n1"), c.node(i, "n2")
    bad = False
    for std, n in (("n1", n1), ("n2", n2)):
        if n is None:
            bad = True
        elif n not in st.node_lines:
            p.add(c.where(i, std), "a node of the nodes table", n)
            bad = True
        elif axis == "longitudinal" and n in st.merge:
            p.add(c.where(i, std), "a node of the longitudinal model (not a merged node)", n)
            bad = True
    if not bad and n1 == n2:
        p.add(c.where(i, "n2"), "a node other than n1", n2)
        bad = True
    return None if bad else (n1, n2)


def _station_gap(c: _Columns, i: int, st: _Stick, ends, p: Problems) -> bool:
    stations = {n.id: n.station for n in st.nodes}
    if ends[0] in stations and ends[1] in stations and stations[ends[0]] == stations[ends[1]]:
        p.add(c.where(i, "n2"), "nodes at different stations (an element with a length)",
              f"both at station {stations[ends[0]]:g}")
        return False
    return True


def _lateral_row(c: _Columns, i: int, kind: str, ends, st: _Stick, p: Problems, out) -> None:
    if kind != "beam":
        k = c.number(i, "k", minimum=0.0, strict=True) if c.require("k") else None
        if k is not None:
            out[1].append(Spring(*ends, k, kind))
        return
    if not (c.require("ei1") & c.require("ei2")):
        return
    ei1 = c.number(i, "ei1", minimum=0.0, strict=True)
    ei2 = c.number(i, "ei2", minimum=0.0, strict=True)
    kag1 = c.number(i, "kag1", required=False, minimum=0.0, strict=True)
    kag2 = c.number(i, "kag2", required=False, minimum=0.0, strict=True)
    if (c.text(i, "kag1") == "") != (c.text(i, "kag2") == ""):
        p.add(c.where(i, "kag2"), "KAG at both ends or at neither (blank: no shear flexibility)",
              (c.text(i, "kag1"), c.text(i, "kag2")))
        return
    if None in (ei1, ei2) or (c.text(i, "kag1") and None in (kag1, kag2)):
        return
    if _station_gap(c, i, st, ends, p):
        out[0].append(Beam(*ends, ei1, ei2, kag1, kag2))


def _axial_row(c: _Columns, i: int, kind: str, ends, st: _Stick, p: Problems, out) -> None:
    if kind == "axial":
        k = c.number(i, "k", minimum=0.0, strict=True) if c.require("k") else None
        if k is not None:
            out[1].append(Spring(*ends, k, "axial"))
        return
    if not (c.require("ea1") & c.require("ea2")):
        return
    ea1 = c.number(i, "ea1", minimum=0.0, strict=True)
    ea2 = c.number(i, "ea2", minimum=0.0, strict=True)
    if None not in (ea1, ea2) and _station_gap(c, i, st, ends, p):
        out[0].append(AxialBar(*ends, ea1, ea2))


def _read_elements(table: dict, axis: str, where: str, files: _Files, p: Problems, st: _Stick):
    """(beams or bars, springs) of one axis, in file order; None when the file is unusable.
    Names of every row with valid ends go to ``st.lateral_names`` (lateral axis)."""
    allowed = _TABLE_KEYS + (("merge_masses",) if axis == "longitudinal" else ())
    _keys(table, allowed, where, p)
    if "file" not in table:
        _missing(where, "file", p)
        return None
    got = files.get(table["file"], f"{where} file", p)
    csvf = _read_csv(*got, p) if got else None
    if csvf is None:
        return None
    standard, types = (LATERAL_COLUMNS, LATERAL_TYPES) if axis == "lateral" else (AXIAL_COLUMNS, AXIAL_TYPES)
    c = _Columns(table, standard, where, csvf, p)
    if not (c.require("type") & c.require("n1") & c.require("n2")):
        return None
    out, names = ([], []), {}
    for i, line in enumerate(csvf.lines):
        t = c.text(i, "type")
        kind = types.get(t.lower())
        if kind is None:
            codes = sorted(k.upper() for k in types if k not in types.values())
            p.add(c.where(i, "type"), f"an element type, one of {sorted(set(types.values()))} "
                  f"(or the codes {codes})", t)
            continue
        ends = _element_nodes(c, i, st, axis, p)
        if ends is None:
            continue
        name = f"{ends[0]}-{ends[1]}"
        if (name, kind) in names:
            p.add(c.where(i, "n1"), f"each {kind} element (n1-n2) once per file", name,
                  detail=f"also on line {names[name, kind]}")
            continue
        names[name, kind] = line
        if axis == "lateral":
            st.lateral_names[name] = ends
        (_lateral_row if axis == "lateral" else _axial_row)(c, i, kind, ends, st, p, out)
    return tuple(out[0]), tuple(out[1])


def _read_merge(table: dict, where: str, st: _Stick, p: Problems) -> None:
    merge = _get_table(table, "merge_masses", where, p) or {}
    for node, host in merge.items():
        w = f"{where} merge_masses.{node}"
        if not isinstance(host, str):
            p.add(w, "a node id (string) carrying the mass", host)
        elif node not in st.node_lines:
            p.add(w, "a node of the nodes table to merge", node)
        elif host not in st.node_lines or host in merge:
            p.add(w, "a node of the nodes table (not itself merged) to carry the mass", host)
        else:
            st.merge[node] = host


def _check_connected(st: _Stick, p: Problems) -> None:
    """A node with mass and no element of an axis makes that model singular."""
    lacking: dict = {}
    for axis in AXES:
        elements = getattr(st, axis)
        if elements is None:
            continue
        touched = {n for e in (*elements[0], *elements[1]) for n in (e.n1, e.n2)}
        for n in st.axis_nodes(axis):
            heavy = st.masses.get(n.id, 0.0) > 0 or (axis == "lateral" and st.inertias.get(n.id, 0.0) > 0)
            if heavy and n.id not in touched and n.id not in st.grounded:
                lacking.setdefault(n.id, []).append(axis)
    for node, axes in lacking.items():
        path, line = st.node_lines[node]
        p.add(f"{path} line {line}", f"a node with mass connected by an element of the {' and '.join(axes)} "
              f"model{'s' if len(axes) > 1 else ''}", node, detail="unconnected mass")
    for axis in AXES:  # a group of nodes joined to the rest by no element: a mechanism
        elements = getattr(st, axis)
        if elements is None:
            continue
        for group in _floating_groups(st, axis, elements, set(lacking)):
            path, line = st.node_lines[group[0]]
            shown = ", ".join(group[:8]) + (f", ... ({len(group)} nodes)" if len(group) > 8 else "")
            p.add(f"{path} line {line}", f"every node with mass of the {axis} model joined to the "
                  "rest of the structure by its elements", f"nodes {shown}",
                  detail="no element joins them to the rest: a free mechanism")


def _floating_groups(st: _Stick, axis: str, elements, skip: set) -> list:
    """Groups of nodes (lists of node names, file order) that carry mass, hold no grounded
    node and are joined by no element of the axis to the component of the heaviest mass:
    each would be a zero-frequency mechanism of the axis model."""
    host = st.merge if axis == "longitudinal" else {}
    ids = [n.id for n in st.axis_nodes(axis)]
    parent = {n: n for n in ids}

    def find(n):
        n = host.get(n, n)
        while parent.setdefault(n, n) != n:
            parent[n] = parent[parent[n]]
            n = parent[n]
        return n

    for e in (*elements[0], *elements[1]):
        a, b = find(e.n1), find(e.n2)
        if a != b:
            parent[a] = b
    groups: dict = {}
    for n in ids:
        groups.setdefault(find(n), []).append(n)

    def mass(g):
        return sum(st.masses.get(n, 0.0) + (st.inertias.get(n, 0.0) if axis == "lateral" else 0.0)
                   for n in g)

    heavy = [g for g in groups.values() if mass(g) > 0 and not set(g) <= skip]
    if len(heavy) < 2:
        return []
    main = max(heavy, key=mass)
    grounded = set(st.grounded)
    return [g for g in heavy if g is not main and not grounded & set(g)]


def _read_stick(table: dict, where: str, files: _Files, system, p: Problems) -> _Stick:
    st = _Stick()
    _keys(table, _STICK_KEYS, where, p)
    nodes = _get_table(table, "nodes", where, p, required=True)
    if nodes is not None:
        _read_nodes(nodes, f"{where[:-1]}.nodes]", files, system, p, st)
    st.grounded = _get_str_list(table, "grounded", where, p)
    for g in st.grounded:
        if st.node_lines and g not in st.node_lines:
            p.add(f"{where} grounded", "node ids of the nodes table", g)
    axes = {a: _get_table(table, a, where, p) for a in AXES}
    if not any(axes.values()):
        p.add(f"{where} lateral", "a [stick.lateral] and/or a [stick.longitudinal] table", None,
              detail="no axis model")
    for axis, t in axes.items():
        if t is None:
            continue
        w = f"{where[:-1]}.{axis}]"
        if axis == "longitudinal":
            _read_merge(t, w, st, p)
        elements = _read_elements(t, axis, w, files, p, st) if st.node_lines else None
        if elements is not None:
            setattr(st, axis, elements)
    if not p.errors:  # a dropped bad row would show as an unconnected node
        _check_connected(st, p)
    return st


# ------------------------------------------------------------------------------------
# Conditions, notes, references
# ------------------------------------------------------------------------------------
def _read_weights(name, where: str, files: _Files, system, st: _Stick | None, p: Problems) -> dict:
    got = files.get(name, where, p)
    csvf = _read_csv(*got, p) if got else None
    if csvf is None:
        return {}
    c = _Columns({}, ("node", "mass", "weight"), where, csvf, p)
    kind = [k for k in ("mass", "weight") if c.has(k)]
    if not c.require("node") or len(kind) != 1:
        if len(kind) != 1:
            p.add(f"{csvf.path} line 1", "exactly one of the columns 'mass' or 'weight'", csvf.header)
        return {}
    out = {}
    for i, _ in enumerate(csvf.lines):
        nid, m = c.node(i, "node"), c.number(i, kind[0], minimum=0.0)
        if nid is None or m is None:
            continue
        if st is not None and st.node_lines and nid not in st.node_lines:
            p.add(c.where(i, "node"), "a node of the nodes table", nid)
        elif nid in out:
            p.add(c.where(i, "node"), "each node once", nid)
        else:
            out[nid] = float(weight_to_mass(m, system)) if kind[0] == "weight" else m
    return out


def _read_damping(name, where: str, files: _Files, p: Problems) -> np.ndarray | None:
    got = files.get(name, where, p)
    csvf = _read_csv(*got, p) if got else None
    if csvf is None:
        return None
    c = _Columns({}, (DAMPING_COLUMN,), where, csvf, p)
    if not c.require(DAMPING_COLUMN):
        return None
    if not csvf.rows:
        p.add(f"{csvf.path} line 2", "one damping value per elastic mode", "no rows")
        return None
    values = [c.number(i, DAMPING_COLUMN, minimum=0.0) for i in range(len(csvf.rows))]
    return None if None in values else np.array(values, dtype=float)


def _read_conditions(table: dict, toml: Path, files: _Files, system, axes, st, p: Problems) -> dict:
    out = {}
    for name, t in table.items():
        where = f"{toml}: [conditions.{name}]"
        if name in BUILTIN_CONDITIONS:
            p.add(where, "a condition name other than the built-in 'pad' and 'free'", name)
            continue
        if not isinstance(t, dict):
            p.add(where, "a table", t)
            continue
        _keys(t, _CONDITION_KEYS, where, p)
        base = _get_str(t, "base", where, p, required=st is not None)
        if base is not None and base not in BUILTIN_CONDITIONS:
            p.add(f"{where} base", f"one of {list(BUILTIN_CONDITIONS)}", base)
        cond_axes = _get_str_list(t, "axes", where, p) or tuple(axes)
        for a in cond_axes if axes else ():  # no axes: the model's own problems say why
            if a not in axes:
                p.add(f"{where} axes", f"axes with a model, of {list(axes)}", a)
        cond = _Condition(name, base or "free", tuple(a for a in AXES if a in cond_axes),
                          notes=_get_str(t, "notes", where, p, default=""))
        if "weights" in t:
            if st is None:
                p.add(f"{where} weights", "a [stick] model (weights replace stick-node masses)", t["weights"])
            else:
                cond.masses = _read_weights(t["weights"], f"{where} weights", files, system, st, p)
        if "damping" in t:
            cond.damping_pct = _read_damping(t["damping"], f"{where} damping", files, p)
            cond.damping_label = _get_str(t, "damping_label", where, p,
                                          default=f"{t['damping']}" if isinstance(t["damping"], str) else "")
        elif "damping_label" in t:
            p.add(f"{where} damping_label", "a damping table (key damping) to label", t["damping_label"])
        out[name] = cond
    return out


def _read_notes(t, toml: Path, p: Problems) -> tuple[str, dict]:
    """Top-level ``notes``: a string (vehicle notes) or a table with an optional
    ``vehicle`` string and per-axis tables ``condition = "..."`` (model notes)."""
    where = f"{toml}: [notes]"
    if isinstance(t, str):
        return t, {}
    if not isinstance(t, dict):
        p.add(f"{toml}: notes", "a string, or a table of per axis/condition notes", t)
        return "", {}
    _keys(t, ("vehicle", *AXES), where, p)
    text = _get_str(t, "vehicle", where, p, default="")
    out = {}
    for axis in AXES:
        for cond, s in (_get_table(t, axis, where, p) or {}).items():
            if isinstance(s, str):
                out[(axis, cond)] = s
            else:
                p.add(f"{where} {axis}.{cond}", "a string", s)
    return text, out


def _read_references(t: dict, toml: Path, files: _Files, p: Problems) -> dict:
    out = {}
    for name, f in t.items():
        got = files.get(f, f"{toml}: [reference] {name}", p)
        if got:
            out[name] = got
    return out


# ------------------------------------------------------------------------------------
# Roles
# ------------------------------------------------------------------------------------
def _named_tables(t: dict, where: str, allowed, p: Problems):
    """``(name, table, where)`` of each sub-table of ``t`` (``[roles.engines.<name>]``),
    unknown keys reported; a value that is not a table is one problem and skipped."""
    for name, sub in t.items():
        w = f"{where[:-1]}.{name}]"
        if not isinstance(sub, dict):
            p.add(w, "a table", sub)
            continue
        _keys(sub, allowed, w, p)
        yield name, sub, w


def _read_engines(t: dict, where: str, p: Problems) -> dict:
    out = {}
    for name, e, w in _named_tables(t, where, _ENGINE_KEYS, p):
        node = _get_str(e, "node", w, p, required=True)
        if node is None:
            continue
        out[name] = EngineRole(
            name, node, _get_str(e, "gimbal", w, p, default=node),
            _get_str(e, "moment_node", w, p, default=node), _get_num(e, "arm", w, p, default=0.0),
            _get_num(e, "thrust", w, p, positive=True), _get_str(e, "curves", w, p, default="default"))
    return out


def _read_launcher(t: dict, where: str, p: Problems) -> LauncherRole | None:
    _keys(t, _LAUNCHER_KEYS, where, p)
    node = _get_str(t, "node", where, p, required=True)
    ground = _get_str(t, "ground", where, p, required=True)
    k = _get_num(t, "contact_stiffness", where, p, positive=True)
    return None if node is None or ground is None else LauncherRole(node, ground, k)


def _read_interfaces(t: dict, where: str, p: Problems) -> dict:
    out = {}
    for name, it, w in _named_tables(t, where, _INTERFACE_KEYS, p):
        node = _get_str(it, "node", w, p, required=True)
        element = _get_str(it, "element", w, p, required=True)
        station = _get_num(it, "station", w, p, default=float("nan"))
        radius = _get_num(it, "radius", w, p, default=float("nan"), positive=True)
        label = _get_str(it, "label", w, p, default=name)
        if node is not None and element is not None:
            out[name] = Interface(node, station, element, radius, label)
    return out


def _read_groups(t: dict, where: str, p: Problems) -> dict:
    out = {}
    for name, nodes in t.items():
        if not isinstance(nodes, list) or not nodes or not all(isinstance(n, str) for n in nodes):
            p.add(f"{where} {name}", "a non-empty list of node ids (strings)", nodes)
        else:
            out[name] = tuple(nodes)
    return out


def _read_roles(t: dict, toml: Path, p: Problems) -> dict:
    where = f"{toml}: [roles]"
    _keys(t, _ROLE_KEYS, where, p)
    sub = {k: _get_table(t, k, where, p) for k in ("engines", "launcher", "interfaces", "node_groups")}
    return {
        "engines": _read_engines(sub["engines"] or {}, f"{toml}: [roles.engines]", p),
        "launcher": _read_launcher(sub["launcher"], f"{toml}: [roles.launcher]", p) if sub["launcher"] else None,
        "interfaces": _read_interfaces(sub["interfaces"] or {}, f"{toml}: [roles.interfaces]", p),
        "node_groups": _read_groups(sub["node_groups"] or {}, f"{toml}: [roles.node_groups]", p),
        "payload_nodes": _get_str_list(t, "payload_nodes", where, p),
        "aero_nodes": _get_str_list(t, "aero_nodes", where, p),
    }


def _role_nodes(roles: dict, toml: Path) -> list:
    """(where, node, axes it must exist on) of every role node."""
    out = []
    for e in roles["engines"].values():
        w = f"{toml}: [roles.engines.{e.name}]"
        out += [(f"{w} node", e.node, AXES), (f"{w} gimbal", e.gimbal, AXES),
                (f"{w} moment_node", e.moment_node, AXES)]
    if roles["launcher"] is not None:
        out.append((f"{toml}: [roles.launcher] node", roles["launcher"].node, AXES))
    for name, itf in roles["interfaces"].items():
        out.append((f"{toml}: [roles.interfaces.{name}] node", itf.node, AXES))
    out += [(f"{toml}: [roles] payload_nodes", n, AXES) for n in roles["payload_nodes"]]
    out += [(f"{toml}: [roles] aero_nodes", n, ("lateral",)) for n in roles["aero_nodes"]]
    return out


def _check_roles(roles: dict, toml: Path, axis_nodes: dict, elements: dict, stations: dict,
                 grounded, p: Problems) -> None:
    """Role nodes exist on every axis model; interfaces sit on a lateral element's end.

    ``axis_nodes``: axis -> set of node ids; ``elements``: lateral element names;
    ``stations``: node -> station; ``grounded``: ground node ids (None: not known).
    """
    for where, node, axes in _role_nodes(roles, toml):
        lacking = [a for a in axes if a in axis_nodes and node not in axis_nodes[a]]
        if lacking:
            p.add(where, f"a node of the {' and '.join(lacking)} model{'s' if len(lacking) > 1 else ''}", node)
    launcher = roles["launcher"]
    if launcher is not None and grounded is not None and launcher.ground not in grounded:
        p.add(f"{toml}: [roles.launcher] ground", f"a grounded node of [stick] grounded {list(grounded)}",
              launcher.ground)
    known = set().union(*axis_nodes.values()) if axis_nodes else set()
    for name, nodes in roles["node_groups"].items():
        if not known:
            continue
        if grounded is None:  # modal data: grounded and condensed nodes carry no DOF
            if not set(nodes) & known:
                p.add(f"{toml}: [roles.node_groups] {name}", "at least one node with a DOF in the modal data",
                      list(nodes))
            continue
        for n in nodes:
            if n not in known:
                p.add(f"{toml}: [roles.node_groups] {name}", "node ids of the nodes table", n)
    for name, itf in roles["interfaces"].items():
        w = f"{toml}: [roles.interfaces.{name}]"
        if elements is None:
            continue
        if itf.element_aft not in elements:
            p.add(f"{w} element", "an element of the lateral model (n1-n2 as in its file)", itf.element_aft)
        elif itf.node not in elements[itf.element_aft]:
            p.add(f"{w} node", f"an end of element {itf.element_aft}", itf.node)
            continue
        known = stations.get(itf.node, float("nan"))
        if math.isfinite(known) and math.isfinite(itf.station_in) and itf.station_in != known:
            p.add(f"{w} station", f"the station of node {itf.node} ({known:g})", itf.station_in)


def _finish_interfaces(interfaces: dict, stations: dict) -> dict:
    """Interfaces without ``station`` take their node's."""
    return {k: (replace(v, station_in=float(stations[v.node]))
                if not math.isfinite(v.station_in) and v.node in stations else v)
            for k, v in interfaces.items()}


# ------------------------------------------------------------------------------------
# Modal data (mcloads.models.vehicle_modal, the other reader)
# ------------------------------------------------------------------------------------
def _read_modal(table: dict, folder: Path, toml: Path, name: str, units: str, groups: dict,
                files: _Files, p: Problems) -> dict:
    try:
        from . import vehicle_modal
    except ModuleNotFoundError as exc:
        if exc.name and exc.name.endswith("vehicle_modal"):
            raise InputError(f"{toml}: [modal]", "a [stick] model (modal data not supported yet)") from None
        raise
    models = vehicle_modal.read_modal_section(table, folder, f"{toml}: [modal]", units, p,
                                              name=name, node_groups=groups)
    named = getattr(vehicle_modal, "modal_files", None)
    paths = named(table, folder) if named else [folder / s for s in _strings(table)]
    for path in paths:
        path = Path(path)
        if path.is_file() and path not in files.read:
            files.read[path] = path.read_bytes()
    return models


def _strings(value) -> list:
    if isinstance(value, str):
        return [value]
    if isinstance(value, dict):
        return [s for v in value.values() for s in _strings(v)]
    if isinstance(value, list):
        return [s for v in value for s in _strings(v)]
    return []


# ------------------------------------------------------------------------------------
# The vehicle
# ------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Vehicle:
    """A vehicle read from its folder (immutable; models built on demand and cached).

    Attributes
    ----------
    info : VehicleInfo
    path : Path
        The ``vehicle.toml``.
    files : tuple of Path
        Every file read, ``vehicle.toml`` first.
    digest : str
        sha256 over the names and bytes of ``files``, in order.
    """

    info: VehicleInfo
    path: Path
    files: tuple
    digest: str
    _spec: _Spec = field(repr=False)
    _cache: dict = field(default_factory=dict, repr=False)

    # -- choices ------------------------------------------------------------------------
    def _check_choice(self, axis: str, condition: str) -> None:
        name, info = self.info.name, self.info
        if axis not in info.axes:
            raise InputError(f"vehicle {name!r}: axis", f"one of {list(info.axes)}", axis)
        if condition not in info.conditions:
            raise InputError(f"vehicle {name!r}: condition", f"one of {list(info.conditions)}", condition)
        cond = self._spec.conditions.get(condition)
        if self._spec.modal is not None:
            if (axis, condition) not in self._spec.modal:
                have = sorted(a for a, c in self._spec.modal if c == condition)
                raise InputError(f"vehicle {name!r}: condition {condition!r}", f"axis one of {have} "
                                 "(modal data given for those only)", axis)
        elif cond is not None and axis not in cond.axes:
            raise InputError(f"vehicle {name!r}: condition {condition!r}", f"axis one of {list(cond.axes)} "
                             f"(the {condition!r} condition is defined for those only)", axis)

    def pairs(self) -> list:
        """Every (axis, condition) with a model, axes first."""
        spec = self._spec
        if spec.modal is not None:
            return [(a, c) for a in self.info.axes for c in self.info.conditions if (a, c) in spec.modal]
        return [(a, c) for a in self.info.axes for c in self.info.conditions
                if c not in spec.conditions or a in spec.conditions[c].axes]

    # -- stick models ----------------------------------------------------------------------
    def structure(self, axis: str, condition: str) -> Structure:
        """The stick model of ``axis`` in ``condition`` (stick vehicles only).

        ``"pad"`` keeps the grounded nodes and their elements, ``"free"`` removes every
        element touching a grounded node; a ``[conditions.X]`` condition is its base with
        the ``weights`` masses.
        """
        self._check_choice(axis, condition)
        st = self._spec.stick
        if st is None:
            raise InputError(f"vehicle {self.info.name!r}: structure", "a [stick] vehicle", "modal data")
        cond = self._spec.conditions.get(condition)
        base = cond.base if cond is not None else condition
        masses = dict(st.masses)
        if cond is not None:
            masses.update(cond.masses)
        if axis == "longitudinal":
            for node, host in st.merge.items():
                masses[host] = masses.get(host, 0.0) + masses.pop(node, 0.0)
        ground = set(st.grounded)
        keep = [e for e in (*getattr(st, axis)[0], *getattr(st, axis)[1])
                if base == "pad" or not ({e.n1, e.n2} & ground)]
        elements = {"beams" if axis == "lateral" else "bars": tuple(e for e in keep if not isinstance(e, Spring)),
                    "springs": tuple(e for e in keep if isinstance(e, Spring))}
        return Structure(
            name=f"{self.info.name} {axis} {condition}", axis=axis, nodes=tuple(st.axis_nodes(axis)),
            masses=masses, inertias=dict(st.inertias) if axis == "lateral" else {},
            grounded=tuple(st.grounded), units=self._spec.system, **elements,
        )

    def node_groups(self, axis: str) -> dict:
        """The node groups with at least one node in ``axis``'s model, in file order."""
        st = self._spec.stick
        if st is not None:
            nodes = {n.id for n in st.axis_nodes(axis)}
        else:
            nodes = {n for (a, _), m in self._spec.modal.items() if a == axis and m is not None
                     for n in m.node_station}
        return {k: v for k, v in self.info.node_groups.items() if any(n in nodes for n in v)}

    def _notes(self, axis: str, condition: str) -> str:
        cond = self._spec.conditions.get(condition)
        return self._spec.model_notes.get((axis, condition), cond.notes if cond is not None else "")

    def _build(self, axis: str, condition: str) -> ModalModel:
        groups, notes = self.node_groups(axis), self._notes(axis, condition)
        if self._spec.modal is not None:
            model = self._spec.modal[(axis, condition)]
            extra = {}
            if model.node_groups != groups:
                extra["node_groups"] = groups
            if not model.notes and notes:
                extra["notes"] = notes
            return replace(model, **extra) if extra else model
        cond = self._spec.conditions.get(condition)
        base = cond.base if cond is not None else condition
        model = modal_model_from_structure(self.structure(axis, condition), base, DEFAULT_DAMPING,
                                           groups, notes)
        return replace(model, condition=condition) if condition != base else model

    def model(self, axis: str, condition: str) -> ModalModel:
        """All-mode model (damping 0.01 for stick models) of ``axis`` in ``condition``; cached.

        Built with one BLAS thread, so the cached modes are bitwise the same in every
        process whatever its ``OPENBLAS_NUM_THREADS``.
        """
        self._check_choice(axis, condition)
        key = (axis, condition)
        if key not in self._cache:
            with blas_threads(1):
                self._cache[key] = self._build(axis, condition)
        return self._cache[key]

    # -- condition data ------------------------------------------------------------------
    def flight_damping(self, condition: str, n_modes: int, rigid) -> np.ndarray | None:
        """Damping per mode [fraction] from ``[conditions.<condition>] damping``: 0 for
        rigid modes, the table's values (% / 100) for the elastic modes in order, its
        last value beyond; None when the condition has no damping table."""
        cond = self._spec.conditions.get(condition)
        if cond is None or cond.damping_pct is None:
            return None
        pct = cond.damping_pct / 100.0
        out = np.zeros(n_modes)
        k = 0
        for i in range(n_modes):
            if not rigid[i]:
                out[i] = pct[min(k, pct.size - 1)]
                k += 1
        return out

    def damping_label(self, condition: str) -> str | None:
        """Source label of ``[conditions.<condition>] damping`` (``damping_label``, default
        the file name) for reports; None when the condition has no damping table."""
        cond = self._spec.conditions.get(condition)
        if cond is None or cond.damping_pct is None:
            return None
        return cond.damping_label

    def static_complete(self, axis: str, condition: str) -> bool:
        """True when the model's static flexibility is known (a stiffness matrix or the
        residual flexibility of the modes not supplied): mode acceleration is exact."""
        self._check_choice(axis, condition)
        if self._spec.modal is None:
            return True
        from . import vehicle_modal

        return vehicle_modal.static_complete(self._spec.modal[(axis, condition)])

    def reference_table(self, name: str):
        """The CSV named ``name`` under ``[reference]`` as a pandas DataFrame."""
        import pandas as pd

        refs = self._spec.references
        if name not in refs:
            raise InputError(f"{self.path}: [reference]", f"one of {sorted(refs)}", name)
        return pd.read_csv(io.BytesIO(refs[name][1]))


# ------------------------------------------------------------------------------------
# Reading
# ------------------------------------------------------------------------------------
def _load_toml(path: Path, p: Problems) -> tuple[dict | None, bytes | None]:
    if not path.is_file():
        p.add(f"{path}", "an existing vehicle.toml", None, detail="file not found")
        return None, None
    data = path.read_bytes()
    try:
        return tomllib.loads(data.decode("utf-8")), data
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        p.add(f"{path}", "a valid UTF-8 TOML file", None, detail=str(exc))
        return None, data


def _read_head(doc: dict, toml: Path, p: Problems):
    where = f"{toml}:"
    _keys(doc, _TOP_KEYS, where, p)
    fmt = doc.get("format")
    if "format" not in doc:
        _missing(where, "format", p)
    elif isinstance(fmt, bool) or fmt != FORMAT:
        p.add(f"{where} format", f"the format version {FORMAT}", fmt)
    name = _get_str(doc, "name", where, p, default=toml.parent.name, required=True)
    units = _get_str(doc, "units", where, p, required=True)
    system = None
    if units is not None:
        if units in SYSTEMS:
            system = get_system(units)
        else:
            p.add(f"{where} units", f"a unit system, one of {sorted(SYSTEMS)}", units)
    if ("stick" in doc) == ("modal" in doc):
        p.add(f"{where} stick", "exactly one of a [stick] or a [modal] section",
              "both" if "stick" in doc else "neither")
    return name, units, system


def _read(path, source: str | None = None) -> tuple[Vehicle | None, Problems]:
    p = Problems()
    toml = Path(path)
    toml = toml / "vehicle.toml" if toml.is_dir() else toml
    doc, data = _load_toml(toml, p)
    if doc is None:
        return None, p
    folder = toml.parent
    files = _Files(folder)
    name, units, system = _read_head(doc, toml, p)
    if system is None:
        return None, p  # every number depends on the units: nothing more to check safely
    roles = _read_roles(_get_table(doc, "roles", f"{toml}:", p) or {}, toml, p)
    st, modal, modal_table = None, None, None
    if "stick" in doc and "modal" not in doc:
        t = _get_table(doc, "stick", f"{toml}:", p)
        st = _read_stick(t, f"{toml}: [stick]", files, system, p) if t is not None else None
    elif "modal" in doc and "stick" not in doc:
        modal_table = _get_table(doc, "modal", f"{toml}:", p)
        if modal_table is not None:
            modal = _read_modal(modal_table, folder, toml, name, units, roles["node_groups"], files, p)
    axes = _axes(st, modal)
    conditions = _read_conditions(_get_table(doc, "conditions", f"{toml}:", p) or {}, toml, files,
                                  system, axes, st, p)
    vnotes, model_notes = _read_notes(doc.get("notes", ""), toml, p)
    refs = _read_references(_get_table(doc, "reference", f"{toml}:", p) or {}, toml, files, p)
    stations = _stations(st, modal)
    _check_roles(roles, toml, _axis_nodes(st, modal, axes), _element_ends(st, modal), stations,
                 st.grounded if st is not None else None, p)
    if p.errors:
        return None, p
    info = _info(doc, name, units, axes, _conditions(modal, conditions), roles, stations, vnotes,
                 source or str(toml))
    spec = _Spec(toml, name, system, st, modal, modal_table, conditions, model_notes, refs)
    h = hashlib.sha256()
    _digest_add(h, toml, data, folder)
    for f, b in files.read.items():
        _digest_add(h, f, b, folder)
    return Vehicle(info, toml, (toml, *files.read), h.hexdigest(), spec), p


def _axes(st: _Stick | None, modal: dict | None) -> tuple:
    if st is not None:
        return tuple(a for a in AXES if getattr(st, a) is not None)
    return tuple(a for a in AXES if any(k[0] == a for k in (modal or {})))


def _conditions(modal: dict | None, conditions: dict) -> tuple:
    if modal is None:
        return (*BUILTIN_CONDITIONS, *conditions)
    have = [c for _, c in modal]
    return tuple(dict.fromkeys([c for c in BUILTIN_CONDITIONS if c in have] + have))


def _stations(st: _Stick | None, modal: dict | None) -> dict:
    if st is not None:
        return {n.id: n.station for n in st.nodes}
    out = {}
    for m in (modal or {}).values():
        if m is not None:
            out.update(m.node_station)
    return out


def _axis_nodes(st: _Stick | None, modal: dict | None, axes) -> dict:
    if st is not None:
        return {a: {n.id for n in st.axis_nodes(a)} for a in axes}
    out: dict = {}
    for (a, _), m in (modal or {}).items():
        if m is not None:
            out.setdefault(a, set()).update(d.split(":")[0] for d in m.dof_names)
    return out


def _element_ends(st: _Stick | None, modal: dict | None) -> dict | None:
    """Lateral element name -> its end nodes (None when unknown: no lateral model)."""
    if st is not None:
        return dict(st.lateral_names) if st.lateral_names else None
    out = {}
    for (a, _), m in (modal or {}).items():
        if a == "lateral" and m is not None:
            out.update({o.element: tuple(o.element.split("-", 1)) for o in m.outputs if o.element})
    return out or None


def _info(doc, name, units, axes, conditions, roles, stations, notes, source) -> VehicleInfo:
    launcher = roles["launcher"]
    engines = roles["engines"]
    return VehicleInfo(
        name=name, description=doc.get("description", "") if isinstance(doc.get("description"), str) else "",
        axes=axes, conditions=conditions, units=units,
        engine_nodes={k: e.node for k, e in engines.items()},
        gimbal_nodes={k: e.gimbal for k, e in engines.items()},
        launcher_node=launcher.node if launcher else None, ground_node=launcher.ground if launcher else None,
        interfaces=_finish_interfaces(roles["interfaces"], stations),
        payload_nodes=roles["payload_nodes"], node_groups=roles["node_groups"], notes=notes,
        engines=engines, launcher=launcher, aero_nodes=roles["aero_nodes"], source=source,
    )


def read_vehicle(path, source: str | None = None) -> Vehicle:
    """Read and check a vehicle folder's ``vehicle.toml`` and its files (docs/vehicle.md).

    Parameters
    ----------
    path : str or Path
        The ``vehicle.toml`` (or the folder holding it).
    source : str, optional
        :attr:`VehicleInfo.source` (default: ``str(path)``; the library passes
        ``"library:<name>"``).

    Raises
    ------
    InputError
        Listing every problem found, one per line (file and key or CSV line, expected,
        found). Models are not solved here: :func:`check_vehicle` also builds them.
    """
    vehicle, p = _read(path, source)
    p.raise_if_any()
    return vehicle


def check_vehicle(path) -> list[str]:
    """Every problem of the vehicle at ``path`` as one string each (``[]`` when fine).

    Beyond :func:`read_vehicle`'s checks, builds every axis/condition model so that
    model-level problems (singular stiffness, bad modes) show too.
    """
    vehicle, p = _read(path)
    if vehicle is None:
        return [str(e) for e in p.errors]
    out = []
    for axis, cond in vehicle.pairs():
        try:
            vehicle.model(axis, cond)
        except InputError as exc:
            errs = exc.errors if isinstance(exc, InputErrors) else [exc]
            out += [f"{vehicle.path}: model {axis}/{cond}: {e}" for e in errs]
        except (ValueError, np.linalg.LinAlgError) as exc:
            out.append(f"{vehicle.path}: model {axis}/{cond}: expected a model that builds, "
                       f"found {type(exc).__name__}: {exc}")
    return out


__all__ = ["EngineRole", "Interface", "LauncherRole", "Vehicle", "VehicleInfo", "check_vehicle",
           "file_digest", "read_vehicle"]
