"""Vehicles from modal data (the Nastran way): the ``[modal]`` section of ``vehicle.toml``.

One table per axis and condition (docs/vehicle.md, "Modal data")::

    [modal.lateral.pad]
    file = "pad_lateral.op4"       # .op4 (ASCII or binary) or .npz; omit for CSV files
    dofs = "lateral_dofs.csv"      # columns dof ("12:y", "12:rz" / "12:x"), station
    frequencies = "FREQ"           # [Hz], n_modes (row or column)
    shapes = "PHI"                 # n_dof x n_modes, mass-normalised
    mass = "MAA"                   # n_dof x n_dof
    generalized_mass = "GM"        # optional, n_modes: shapes are phi / sqrt(gm)
    stiffness = "KAA"              # optional, n_dof x n_dof
    residual_flexibility = "RFLEX" # optional, n_dof x n_dof
    damping = 0.01                 # a fraction, or a matrix/CSV: one per mode (or elastic mode)
    ltm = "LTMD"                   # optional, n_items x n_dof (loads per unit displacement)
    items = "lateral_items.csv"    # item, quantity, node, station, unit[, element]: LTM rows
    rigid_below_hz = 1.0e-3        # optional: |f| below this is a rigid-body mode (f := 0)

A value ending in ``.csv`` is always a headerless numeric CSV file (relative to the vehicle
folder), even with ``file`` set; any other value names a matrix in ``file``.

Static flexibility ``flex_f`` (mode-acceleration recovery, T96 Eq 4)
----------------------------------------------------------------------
* with ``stiffness``: ``K^-1`` (no rigid modes, :func:`~.modal_model.spd_solve`) or the
  inertia-relief flexibility of a free model (:func:`~.modes.inertia_relief_flexibility`
  with the support :func:`~.modes._support_dofs` picks), exactly as stick models take;
* else ``sum_elastic phi w^-2 phi'`` over the supplied modes plus ``residual_flexibility``;
* with neither, the modal sum only, and the model is *static-incomplete*: its ``notes``
  hold :data:`STATIC_INCOMPLETE` and :func:`static_complete` returns False, so the campaign
  must refuse mode-acceleration recovery. A caller that replaces a model's ``notes``
  must keep that marker (append to them).

Output items
------------
Item names follow the stick models' convention (:mod:`~.fem`), checked exactly, so the
campaign finds interfaces by name: ``V_{element}_at{node}`` (shear), ``M_{element}_at{node}``
(moment), ``P_{element}_at{node}`` (axial), ``F_{element}`` (spring_force), ``MR_{element}``
(spring_moment), ``A_{node}`` (acceleration), ``D_{node}`` (displacement), with
``element = "{n1}-{n2}"``. The node of an element load may be the grounded end of its
element (not in the DOF list); every other node must have a DOF. Acceleration items have
zero LTM rows (recovered by :attr:`~.modal_model.ModalModel.ltm_a`) and a node with the
axis's translational DOF.

Every data problem is recorded in ``problems`` (anything with
``add(where, expected, found, detail=...)``, e.g. ``mcloads.inputs.distributions.Problems``)
naming the file and the matrix / row; nothing is raised for bad data and the model of a
table with a problem is None. Units are those the vehicle declares: nothing is converted.
"""

from __future__ import annotations

import csv
import math
import re
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd

from .blas import blas_threads
from .errors import InputError
from .io import read_op4
from .modal_model import QUANTITIES, ModalModel, OutputItem, spd_solve
from .modes import _support_dofs, cg_station, inertia_relief_flexibility, rigid_body_shapes

AXES = ("lateral", "longitudinal")
MODAL_KEYS = ("file", "dofs", "frequencies", "shapes", "mass", "generalized_mass", "stiffness",
              "residual_flexibility", "damping", "ltm", "items", "rigid_below_hz")
"""Allowed keys of one ``[modal.<axis>.<condition>]`` table."""
REQUIRED_KEYS = ("dofs", "frequencies", "shapes", "mass")
FILE_KEYS = ("file", "dofs", "items")
"""Keys whose value is always a file path (the others name a matrix or a .csv file)."""
MATRIX_KEYS = ("frequencies", "shapes", "mass", "generalized_mass", "stiffness",
               "residual_flexibility", "damping", "ltm")
RIGID_BELOW_HZ = 1.0e-3
"""Default ``rigid_below_hz`` [Hz]: Nastran prints tiny or negative rigid frequencies."""
ORTHO_TOL = 1.0e-6
"""``max |phi' M phi - I|`` and ``max |phi' K phi - diag(w^2)| / max(w^2)`` allowed."""
RIGID_TOL = 1.0e-6
"""Relative distance of a rigid mode from the span of the rigid-body shapes allowed."""
SYM_TOL = 1.0e-10
"""``max |A - A'| / max |A|`` allowed for mass, stiffness, residual flexibility (as
:func:`~.fem.validate_matrices`)."""
N_RIGID = {"lateral": 2, "longitudinal": 1}
"""Rigid-body modes of a free model: lateral y translation + rz rotation; axial x."""
DOF_KINDS = {"lateral": ("y", "rz"), "longitudinal": ("x",)}
STATIC_INCOMPLETE = "static-incomplete"
"""Marker in ``ModalModel.notes``: flex_f is the modal sum of the supplied modes only."""
_LEGACY_INCOMPLETE = "flex_f from the given modes only"  # io.read_modal_csv's notes


# ------------------------------------------------------------------------------------
# Public API
# ------------------------------------------------------------------------------------
def static_complete(model: ModalModel) -> bool:
    """True when ``model.flex_f`` is the exact static flexibility (K or residual given).

    False for a model built from modal data with neither ``stiffness`` nor
    ``residual_flexibility`` (``notes`` hold :data:`STATIC_INCOMPLETE`), and for the CSV
    models of :func:`~.io.read_modal_csv`: mode-acceleration recovery of truncated modes
    would silently lose the static part of the response.
    """
    return STATIC_INCOMPLETE not in model.notes and _LEGACY_INCOMPLETE not in model.notes


def modal_files(table, folder) -> list[Path]:
    """Every file a ``[modal]`` table names (``file``, ``dofs``, ``items``, ``*.csv``).

    For the vehicle digest; paths are ``folder / value`` in order of appearance, each once.
    Malformed entries are skipped (:func:`read_modal_section` reports them).
    """
    out: list[Path] = []
    for conds in (table.values() if isinstance(table, dict) else ()):
        for spec in (conds.values() if isinstance(conds, dict) else ()):
            for key, value in (spec.items() if isinstance(spec, dict) else ()):
                if isinstance(value, str) and (key in FILE_KEYS or _is_csv(value)):
                    path = Path(folder) / value
                    if path not in out:
                        out.append(path)
    return out


def read_modal_section(table: dict, folder, where: str, units: str, problems,
                       name: str = "vehicle", node_groups: dict | None = None
                       ) -> dict[tuple[str, str], ModalModel | None]:
    """Read and validate the ``[modal]`` section of a vehicle file.

    Parameters
    ----------
    table : dict
        The parsed ``[modal]`` TOML table, ``{axis: {condition: {key: value}}}``.
    folder : path
        The vehicle folder; file names are relative to it.
    where : str
        Where the table is, for messages: ``"my-vehicle/vehicle.toml: [modal]"``.
    units : str
        The vehicle's unit system name (stored on the models; nothing is converted).
    problems : Problems
        Collector with ``add(where, expected, found=None, detail=None)``; every problem
        found is recorded there, none is raised.
    name : str
        Model name (``ModalModel.name``).
    node_groups : dict, optional
        Group label -> node ids, stored on every model.

    Returns
    -------
    dict
        ``(axis, condition) -> ModalModel``, or None for a table with a problem.
        ``condition`` is any name: ``"pad"`` must have no rigid-body mode, ``"free"``
        exactly :data:`N_RIGID` of them, any other condition none or that many.
    """
    out: dict = {}
    if not isinstance(table, dict):
        problems.add(where, "a table of axes ([modal.lateral.pad], ...)", type(table).__name__)
        return out
    groups = {str(k): tuple(str(n) for n in v) for k, v in (node_groups or {}).items()}
    for axis, conds in table.items():
        w_axis = _subkey(where, axis)
        if axis not in AXES:
            problems.add(w_axis, f"an axis, one of {list(AXES)}", axis, detail="unknown key")
            continue
        if not isinstance(conds, dict) or not conds:
            problems.add(w_axis, "a table of conditions ([modal.<axis>.pad], ...)", conds)
            continue
        for cond, spec in conds.items():
            w = _subkey(w_axis, cond)
            if not isinstance(spec, dict):
                problems.add(w, "a table of modal-data keys", spec)
                out[(axis, cond)] = None
                continue
            before = len(problems.errors)
            sec = _Section(spec, Path(folder), w, axis, str(cond), problems)
            model = sec.read(name, units, groups)
            out[(axis, cond)] = model if len(problems.errors) == before else None
    return out


# ------------------------------------------------------------------------------------
# Helpers
# ------------------------------------------------------------------------------------
def _subkey(where: str, key) -> str:
    """``"f.toml: [a.b]"`` + ``"c"`` -> ``"f.toml: [a.b.c]"`` (else appends ``" [c]"``)."""
    if where.endswith("]") and "[" in where:
        return f"{where[:-1]}.{key}]"
    return f"{where} [{key}]"


def _is_csv(value) -> bool:
    return isinstance(value, str) and value.lower().endswith(".csv")


def _is_number(x) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _read_numeric_csv(path: Path, label: str, problems) -> np.ndarray | None:
    """A headerless numeric CSV file as a 2-D float array (blank lines skipped)."""
    try:
        with open(path, newline="") as fh:
            rows = [r for r in csv.reader(fh)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        problems.add(label, "a readable headerless numeric CSV file", detail=str(exc))
        return None
    data, width = [], None
    for line, row in enumerate(rows, start=1):
        cells = [c.strip() for c in row]
        if not any(cells):
            continue
        if width is not None and len(cells) != width:
            problems.add(f"{label} line {line}", f"{width} values (as the first row)", len(cells))
            return None
        width = len(cells)
        try:
            data.append([float(c) for c in cells])
        except ValueError:
            col = next(j for j, c in enumerate(cells) if not _float_ok(c))
            problems.add(f"{label} line {line}, column {col + 1}", "a number (headerless CSV)",
                         cells[col])
            return None
    if not data:
        problems.add(label, "a headerless numeric CSV file with at least one value", "no data")
        return None
    return np.array(data, dtype=float)


def _float_ok(text) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _vector(a: np.ndarray, n, label, problems, what) -> np.ndarray | None:
    """``a`` as a vector: (n,), (n, 1) or (1, n); ``n=None`` accepts any length."""
    if a.ndim == 1 or (a.ndim == 2 and 1 in a.shape):
        v = a.reshape(-1)
        if n is None or v.size == n:
            return v
    problems.add(label, f"a vector of {n if n is not None else 'n_modes'} {what} "
                 "(a row or a column)", f"shape {a.shape}")
    return None


def _symmetric(a, label, problems, scale=None) -> bool:
    """``scale``: the magnitude asymmetry is measured against (default max |A|)."""
    scale = (scale or np.max(np.abs(a))) or 1.0
    diff = np.abs(a - a.T)
    asym = float(np.max(diff)) / scale
    if asym > SYM_TOL:
        i, j = np.unravel_index(np.argmax(diff), a.shape)
        problems.add(label, f"a symmetric matrix (max |A - A'| / max |A| <= {SYM_TOL:g})",
                     f"{asym:.3g}", detail=f"worst at row {i + 1}, column {j + 1}")
        return False
    return True


def _psd(a, label, problems, scale=None) -> bool:
    """``scale``: the magnitude a negative eigenvalue is round-off against (default the
    largest eigenvalue)."""
    ev = np.linalg.eigvalsh(0.5 * (a + a.T))
    if ev[0] < -1e-10 * max(scale or ev[-1], 0.0):
        problems.add(label, "a positive semi-definite matrix", f"min eigenvalue {ev[0]:.6g}",
                     detail=f"max eigenvalue {ev[-1]:.6g}")
        return False
    return True


def _modal_flexibility_scale(f, phi, rigid_below_hz) -> float | None:
    """Largest diagonal term of ``sum_elastic phi w^-2 phi'`` (None if it cannot be formed)."""
    try:
        f = np.asarray(f, float).ravel()
        e = np.abs(f) >= rigid_below_hz
        if not e.any() or phi.shape[1] != f.size:
            return None
        return float(np.max(np.sum(phi[:, e] ** 2 / (2 * np.pi * f[e]) ** 2, axis=1)))
    except (ValueError, TypeError):
        return None


class _Section:
    """One ``[modal.<axis>.<condition>]`` table being read (private helper)."""

    def __init__(self, spec: dict, folder: Path, where: str, axis: str, condition: str, problems):
        self.spec, self.folder, self.where = spec, folder, where
        self.axis, self.condition, self.problems = axis, condition, problems
        self.container: dict | None = None
        self.container_path: Path | None = None
        self.container_bad = False
        self.labels: dict = {}

    def add(self, where, expected, found=None, **kw):
        self.problems.add(where, expected, found, **kw)

    # -- keys and files ----------------------------------------------------------------
    def _check_keys(self) -> bool:
        ok = True
        for key in self.spec:
            if key not in MODAL_KEYS:
                self.add(_subkey(self.where, key), f"one of the keys {sorted(MODAL_KEYS)}", key,
                         detail="unknown key")
                ok = False
        for key in REQUIRED_KEYS:
            if key not in self.spec:
                self.add(_subkey(self.where, key), "this key to be present", None, detail="missing key")
                ok = False
        if ("ltm" in self.spec) != ("items" in self.spec):
            have, miss = ("ltm", "items") if "ltm" in self.spec else ("items", "ltm")
            self.add(_subkey(self.where, miss), f"this key to be present (with {have!r})", None,
                     detail="missing key")
            ok = False
        return ok

    def _path(self, key) -> Path | None:
        value = self.spec[key]
        if not isinstance(value, str) or not value:
            self.add(_subkey(self.where, key), "a file name (string)", value)
            return None
        path = self.folder / value
        if not path.is_file():
            self.add(_subkey(self.where, key), "an existing file (relative to the vehicle folder)",
                     str(path))
            return None
        return path

    def _open_container(self) -> None:
        if "file" not in self.spec:
            return
        path = self._path("file")
        self.container_bad = True
        if path is None:
            return
        self.container_path = path
        suffix = path.suffix.lower()
        if suffix == ".op4":
            try:
                self.container = read_op4(path)
            except InputError as err:
                self.add(err.where, err.expected, err.found)
                return
            except (OSError, ValueError, UnicodeDecodeError) as exc:
                self.add(str(path), "a readable Nastran OUTPUT4 file", detail=str(exc))
                return
        elif suffix == ".npz":
            try:
                with np.load(path, allow_pickle=False) as z:
                    self.container = {k: z[k] for k in z.files}
            except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
                self.add(str(path), "a readable .npz file of numeric arrays (no pickled objects)",
                         detail=str(exc))
                return
        else:
            self.add(_subkey(self.where, "file"), "a .op4 or .npz file", str(path))
            return
        self.container_bad = False

    def matrix(self, key) -> np.ndarray | None:
        """The matrix ``key`` names (finite, real), or None with a problem recorded."""
        value = self.spec[key]
        w = _subkey(self.where, key)
        if not isinstance(value, str) or not value:
            self.add(w, "a matrix name in `file` or a .csv file name", value)
            return None
        if _is_csv(value):
            path = self._path(key)
            if path is None:
                return None
            label = f"{path} ({key})"
            a = _read_numeric_csv(path, label, self.problems)
        elif "file" not in self.spec:
            self.add(w, "a .csv file name (no `file` is given to hold matrices)", value)
            return None
        elif self.container_bad:
            return None  # the container's problem is already recorded
        else:
            a = self._from_container(value, key)
            label = f"{self.container_path}: matrix {value!r} ({key})"
        if a is None:
            return None
        self.labels[key] = label
        return self._finite(a, label)

    def _from_container(self, value, key) -> np.ndarray | None:
        names = list(self.container)
        if value in self.container:
            a = self.container[value]
        else:
            hits = [n for n in names if n.lower() == value.lower()]
            if len(hits) != 1:
                self.add(f"{self.container_path}: matrix {value!r} ({key})",
                         f"a matrix of the file, one of {names}", value, detail="no such matrix")
                return None
            a = self.container[hits[0]]
        a = np.asarray(a)
        if a.dtype.kind not in "biuf" or a.ndim > 2:
            self.add(f"{self.container_path}: matrix {value!r} ({key})",
                     "a real numeric vector or 2-D matrix", f"dtype {a.dtype}, shape {a.shape}")
            return None
        return np.atleast_1d(a.astype(float))

    def _finite(self, a, label) -> np.ndarray | None:
        bad = np.argwhere(~np.isfinite(a))
        if bad.size:
            idx = tuple(int(i) for i in bad[0])
            pos = (f"row {idx[0] + 1}, column {idx[1] + 1}" if len(idx) == 2 else f"entry {idx[0] + 1}")
            self.add(f"{label} {pos}", "finite numbers", float(a[idx]),
                     detail=f"{len(bad)} non-finite value(s)")
            return None
        return a

    # -- DOF list ----------------------------------------------------------------------
    def read_dofs(self):
        """(dof names, node -> station) from the ``dofs`` CSV, or (None, None)."""
        path = self._path("dofs")
        if path is None:
            return None, None
        try:
            df = pd.read_csv(path, dtype={"dof": str})
        except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            self.add(str(path), "a readable CSV file with columns dof, station", detail=str(exc))
            return None, None
        missing = [c for c in ("dof", "station") if c not in df.columns]
        if missing:
            self.add(f"{path}: header", "columns ['dof', 'station']", list(df.columns))
            return None, None
        if df.empty:
            self.add(str(path), "at least one DOF row", "no rows")
            return None, None
        kinds = DOF_KINDS[self.axis]
        pattern = re.compile(r"([^:\s]+):(" + "|".join(kinds) + r")")
        dofs, stations, seen = [], {}, set()
        st = pd.to_numeric(df["station"], errors="coerce").to_numpy(dtype=float)
        for i, (dof, s) in enumerate(zip(df["dof"], st)):
            line = f"{path} line {i + 2}"
            dof = "" if pd.isna(dof) else str(dof).strip()
            if not pattern.fullmatch(dof):
                self.add(f"{line}: dof", f"a {self.axis} DOF 'node:{'|'.join(kinds)}' (e.g. '12:{kinds[0]}')",
                         dof)
                return None, None
            if dof in seen:
                self.add(f"{line}: dof", "each DOF once", dof, detail="duplicate")
                return None, None
            if not math.isfinite(s):
                self.add(f"{line}: station", "a finite number [length]", df["station"].iloc[i])
                return None, None
            node = dof.split(":", 1)[0]
            if node in stations and stations[node] != s:
                self.add(f"{line}: station", f"the station of node {node} on its other DOF rows",
                         float(s), detail=f"earlier {stations[node]!r}")
                return None, None
            seen.add(dof)
            dofs.append(dof)
            stations[node] = float(s)
        return tuple(dofs), stations

    # -- the whole table ---------------------------------------------------------------
    def read(self, name, units, groups) -> ModalModel | None:
        before = len(self.problems.errors)
        if not self._check_keys():
            return None
        thr = self.spec.get("rigid_below_hz", RIGID_BELOW_HZ)
        if not _is_number(thr) or thr <= 0:
            self.add(_subkey(self.where, "rigid_below_hz"), "a frequency > 0 [Hz]", thr)
            return None
        self._open_container()
        dofs, stations = self.read_dofs()
        m = {key: self.matrix(key) for key in MATRIX_KEYS
             if key in self.spec and not (key == "damping" and _is_number(self.spec[key]))}
        if len(self.problems.errors) != before or dofs is None:
            return None
        return self._build(name, units, groups, dofs, stations, m, float(thr))

    def _shape(self, key, a, shape) -> bool:
        if a.shape != shape:
            self.add(self.labels[key], f"shape {shape} (n_dof = {shape[-1]} DOFs of the dofs file"
                     + (f", n_modes = {shape[1]}" if key == "shapes" else "") + ")", a.shape)
            return False
        return True

    def _build(self, name, units, groups, dofs, stations, m, thr) -> ModalModel | None:
        nd = len(dofs)
        f = _vector(m["frequencies"], None, self.labels["frequencies"], self.problems, "frequencies [Hz]")
        if f is None:
            return None
        nm = f.size
        ok = self._shape("shapes", m["shapes"], (nd, nm)) & self._shape("mass", m["mass"], (nd, nd))
        for key in ("stiffness", "residual_flexibility"):
            if key in m:
                ok &= self._shape(key, m[key], (nd, nd))
        if "ltm" in m and m["ltm"].ndim == 2 and m["ltm"].shape[1] == nd:
            pass
        elif "ltm" in m:
            self.add(self.labels["ltm"], f"shape (n_items, {nd}) (one column per DOF of the dofs file)",
                     m["ltm"].shape)
            ok = False
        if not ok:
            return None
        f, rigid = self._frequencies(f, thr)
        phi = self._shapes(m["shapes"], m.get("generalized_mass"), nm)
        mass = m["mass"] if self._mass(m["mass"], dofs) else None
        k = m.get("stiffness")
        if k is not None and not _symmetric(k, self.labels["stiffness"], self.problems):
            k = None
        r = m.get("residual_flexibility")
        if r is not None:
            # R = F - (modal flexibility of the supplied modes) carries the round-off of
            # that difference: judged against the scale of the modal flexibility
            lab = self.labels["residual_flexibility"]
            scale = _modal_flexibility_scale(f, phi, thr) if phi is not None else None
            r = r if (_symmetric(r, lab, self.problems, scale)
                      and _psd(r, lab, self.problems, scale)) else None
        z = self._damping(m.get("damping"), rigid) if f is not None else None
        if f is None or phi is None or mass is None or z is None or ("stiffness" in m and k is None) \
                or ("residual_flexibility" in m and r is None):
            return None
        if not (self._orthonormal(phi, mass) and self._rigid_modes(phi, rigid, dofs, stations, mass)
                and self._consistent_k(phi, f, rigid, k)):
            return None
        outputs, ltm = self._items(m.get("ltm"), dofs, stations)
        if outputs is None:
            return None
        with blas_threads(1):  # as the library builds: bits independent of the thread count
            flex, how = self._flexibility(phi, f, rigid, mass, k, r, dofs)
        if flex is None:
            return None
        node_station = dict(stations)
        for o in outputs:
            node_station.setdefault(o.node, o.station)
        source = self.container_path.name if self.container_path else "CSV files"
        try:
            return ModalModel(name=name, axis=self.axis, condition=self.condition, units=units,
                              dof_names=dofs, node_station=node_station, mass=mass, stiffness=k,
                              frequencies_hz=f, damping=z, rigid=rigid, phi=phi, outputs=outputs,
                              ltm_d=ltm, flex_f=flex, node_groups=groups,
                              notes=f"modal data from {source}; {how}")
        except InputError as err:
            self.add(err.where, err.expected, err.found)
            return None

    # -- checks ------------------------------------------------------------------------
    def _frequencies(self, f, thr):
        lab = self.labels["frequencies"]
        f = f.copy()
        rigid = np.abs(f) < thr
        f[rigid] = 0.0
        for i, v in enumerate(f):
            if v < 0:
                self.add(f"{lab} mode {i + 1}", f"a frequency >= 0 [Hz] (|f| < rigid_below_hz = {thr:g} "
                         "is a rigid-body mode)", float(v))
                return None, rigid
            if i and v < f[i - 1]:
                self.add(f"{lab} mode {i + 1}", f"ascending frequencies (mode {i}: {f[i - 1]!r} Hz)",
                         float(v))
                return None, rigid
        n_r, want = int(rigid.sum()), N_RIGID[self.axis]
        allowed = {"pad": (0,), "free": (want,)}.get(self.condition, (0, want))
        if n_r not in allowed:
            what = " or ".join(str(a) for a in allowed)
            self.add(lab, f"{what} rigid-body mode(s) (|f| < {thr:g} Hz) in a {self.axis} "
                     f"{self.condition!r} model", n_r)
            return None, rigid
        return f, rigid

    def _shapes(self, phi, gm, nm):
        if gm is None:
            return phi
        lab = self.labels["generalized_mass"]
        g = _vector(gm, nm, lab, self.problems, "generalized masses [mass]")
        if g is None:
            return None
        if np.any(g <= 0):
            i = int(np.argmax(g <= 0))
            self.add(f"{lab} mode {i + 1}", "a generalized mass > 0", float(g[i]))
            return None
        return phi / np.sqrt(g)[None, :]

    def _mass(self, mass, dofs) -> bool:
        lab = self.labels["mass"]
        if not (_symmetric(mass, lab, self.problems) and _psd(mass, lab, self.problems)):
            return False
        d = np.diag(mass)
        for i, v in enumerate(d):
            if v < 0 or (v == 0 and np.any(mass[i] != 0)):
                self.add(f"{lab} row {i + 1} ({dofs[i]!r})", "a diagonal mass > 0, or 0 with a zero "
                         "row (a massless DOF)", float(v))
                return False
        t = DOF_KINDS[self.axis][0]
        if not np.sum(d[[i for i, x in enumerate(dofs) if x.endswith(":" + t)]]) > 0:
            self.add(lab, f"a positive mass on the translational ({t}) DOFs", 0.0)
            return False
        return True

    def _orthonormal(self, phi, mass) -> bool:
        err = np.abs(phi.T @ mass @ phi - np.eye(phi.shape[1]))
        worst = float(np.max(err))
        if worst > ORTHO_TOL:
            i, j = np.unravel_index(np.argmax(err), err.shape)
            src = "shapes / generalized_mass" if "generalized_mass" in self.spec else "shapes"
            self.add(f"{self.labels['shapes']}", f"mass-normalised {src} (max |phi' M phi - I| <= "
                     f"{ORTHO_TOL:g} with the mass matrix)", f"{worst:.3g}",
                     detail=f"worst at modes {i + 1}, {j + 1}")
            return False
        return True

    def _rigid_modes(self, phi, rigid, dofs, stations, mass) -> bool:
        """Rigid modes lie in the span of the unit rigid-body shapes (stations of dofs)."""
        if not rigid.any():
            return True
        shapes = rigid_body_shapes(dofs, stations, self.axis, cg_station(dofs, stations, mass))
        pr = phi[:, rigid]
        coef = np.linalg.lstsq(shapes, pr, rcond=None)[0]
        rel = np.max(np.abs(pr - shapes @ coef), axis=0) / np.max(np.abs(pr), axis=0)
        if np.any(rel > RIGID_TOL):
            j = int(np.flatnonzero(rigid)[np.argmax(rel)])
            self.add(f"{self.labels['shapes']} mode {j + 1}", "a rigid-body shape (y = a + b x, rz = b "
                     "with x the stations of the dofs file)" if self.axis == "lateral" else
                     "a rigid-body shape (equal x on every DOF)", f"relative residual {np.max(rel):.3g}")
            return False
        return True

    def _consistent_k(self, phi, f, rigid, k) -> bool:
        if k is None:
            return True
        w2 = (2.0 * np.pi * f) ** 2
        err = np.abs(phi.T @ k @ phi - np.diag(w2)) / max(float(np.max(w2)), 1.0)
        if np.max(err) > ORTHO_TOL:
            i, j = np.unravel_index(np.argmax(err), err.shape)
            self.add(self.labels["stiffness"], f"the stiffness of the modes (max |phi' K phi - "
                     f"diag(w^2)| / max w^2 <= {ORTHO_TOL:g})", f"{float(np.max(err)):.3g}",
                     detail=f"worst at modes {i + 1}, {j + 1}")
            return False
        return True

    def _damping(self, a, rigid):
        n, ne = rigid.size, int((~rigid).sum())
        if a is None:
            value = self.spec.get("damping", 0.01)
            if not 0 <= value < 1:
                self.add(_subkey(self.where, "damping"), "a fraction of critical in [0, 1)", value)
                return None
            z = np.full(n, float(value))
        else:
            lab = self.labels["damping"]
            v = _vector(a, None, lab, self.problems, "damping fractions")
            if v is None:
                return None
            if v.size == n:
                z = v.copy()
            elif v.size == ne:
                z = np.zeros(n)
                z[~rigid] = v
            else:
                self.add(lab, f"{n} values (one per mode) or {ne} (one per elastic mode)", v.size)
                return None
            bad = np.flatnonzero((z < 0) | (z >= 1))
            if bad.size:
                self.add(f"{lab} value {bad[0] + 1}", "a fraction of critical in [0, 1)", float(z[bad[0]]))
                return None
        z[rigid] = 0.0
        return z

    def _items(self, ltm, dofs, stations):
        """(OutputItems, LTMD) from ``items`` and ``ltm``; ((), empty) without them."""
        if ltm is None:
            return (), np.zeros((0, len(dofs)))
        path = self._path("items")
        if path is None:
            return None, None
        cols = ["item", "quantity", "node", "station", "unit"]
        try:
            df = pd.read_csv(path, dtype={c: str for c in ("item", "quantity", "node", "unit", "element")})
        except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            self.add(str(path), f"a readable CSV file with columns {cols}[, element]", detail=str(exc))
            return None, None
        if [c for c in cols if c not in df.columns]:
            self.add(f"{path}: header", f"columns {cols}[, 'element']", list(df.columns))
            return None, None
        if len(df) != ltm.shape[0]:
            self.add(f"{self.labels['ltm']}", f"{len(df)} rows, one per item of {path.name}", ltm.shape[0])
            return None, None
        index = {d: i for i, d in enumerate(dofs)}
        t = DOF_KINDS[self.axis][0]
        items, names = [], set()
        for i, row in enumerate(df.to_dict("records")):
            item = self._item(row, f"{path} line {i + 2}", stations, index, t, ltm[i], names, i)
            if item is None:
                return None, None
            items.append(item)
            names.add(item.name)
        return tuple(items), ltm

    def _item(self, row, line, stations, index, t, ltm_row, names, i):
        def text(key):
            v = row.get(key)
            return None if v is None or (isinstance(v, float) and math.isnan(v)) else str(v).strip()

        item, quantity, node, unit, element = (text(k) for k in ("item", "quantity", "node", "unit", "element"))
        if quantity not in QUANTITIES:
            self.add(f"{line}: quantity", f"one of {list(QUANTITIES)}", quantity)
            return None
        try:
            station = float(row["station"])
        except (TypeError, ValueError):
            station = math.nan
        if not math.isfinite(station):
            self.add(f"{line}: station", "a finite number [length]", row["station"])
            return None
        if not node or not unit:
            self.add(f"{line}: {'node' if not node else 'unit'}", "a non-empty value", None)
            return None
        element_load = quantity in ("shear", "moment", "axial", "spring_force", "spring_moment")
        if element_load and not element:
            self.add(f"{line}: element", f"the element 'n1-n2' of a {quantity} item", None)
            return None
        at_end = element_load and (element.startswith(node + "-") or element.endswith("-" + node))
        if node not in stations and not at_end:
            self.add(f"{line}: node", "a node of the dofs file (or the grounded end of the item's element)",
                     node)
            return None
        if node in stations and abs(station - stations[node]) > 1e-9 * max(1.0, abs(stations[node])):
            self.add(f"{line}: station", f"the station of node {node} in the dofs file", station,
                     detail=f"dofs file: {stations[node]!r}")
            return None
        want = {"shear": f"V_{element}_at{node}", "moment": f"M_{element}_at{node}",
                "axial": f"P_{element}_at{node}", "spring_force": f"F_{element}",
                "spring_moment": f"MR_{element}", "acceleration": f"A_{node}",
                "displacement": f"D_{node}"}[quantity]
        if item != want:
            self.add(f"{line}: item", f"the name {want!r} of a {quantity} item at node {node}"
                     + (f" of element {element}" if element_load else ""), item)
            return None
        if item in names:
            self.add(f"{line}: item", "each item name once", item, detail="duplicate")
            return None
        if quantity == "acceleration":
            if f"{node}:{t}" not in index:
                self.add(f"{line}: node", f"a node with a {t} DOF in the dofs file (acceleration item)", node)
                return None
            if np.any(ltm_row != 0):
                self.add(f"{self.labels['ltm']} row {i + 1} ({item})",
                         "a zero row (acceleration items are recovered from accelerations)",
                         f"max |value| {float(np.max(np.abs(ltm_row))):.3g}")
                return None
        return OutputItem(item, quantity, node, station, unit, element if element else None)

    # -- static flexibility ------------------------------------------------------------
    def _flexibility(self, phi, f, rigid, mass, k, r, dofs):
        """(flex_f, note) as docs say; (None, "") with a problem recorded."""
        if k is not None:
            lab = self.labels["stiffness"]
            try:
                if not rigid.any():
                    if np.any(np.diag(k) <= 0):
                        raise np.linalg.LinAlgError
                    return spd_solve(k, np.eye(k.shape[0])), "flex_f = K^-1"
                support = _support_dofs(dofs, mass, self.axis)
                return (inertia_relief_flexibility(k, mass, phi[:, rigid], support),
                        "flex_f = inertia-relief flexibility of K")
            except (np.linalg.LinAlgError, KeyError, ValueError):
                what = ("positive definite (no rigid-body modes)" if not rigid.any() else
                        "positive definite with a statically determinate support fixed (free model)")
                self.add(lab, f"a stiffness matrix {what}", "a singular or indefinite matrix")
                return None, ""
        e = ~rigid
        w2 = (2.0 * np.pi * f[e]) ** 2
        flex = (phi[:, e] / w2) @ phi[:, e].T
        if r is not None:
            return flex + r, "flex_f = modal sum + residual flexibility"
        return flex, f"flex_f = modal sum of the supplied modes only ({STATIC_INCOMPLETE})"
