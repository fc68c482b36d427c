"""Reading and writing modal models: NPZ + JSON sidecar, CSV modal data, Nastran OP4.

The only module of :mod:`mcloads.models` that opens files.

* :func:`save_modal_model` / :func:`load_modal_model`: arrays in ``<stem>.npz`` (loaded with
  ``allow_pickle=False``), names, units and output items in ``<stem>.json``.
* :func:`read_modal_csv`: modes, shapes, optional LTMD and mass from CSV, validated.
* :func:`read_op4`: Nastran OUTPUT4 files, text or binary (either byte order, 32- or
  64-bit words), dense and column-sparse (non-BIGMAT and BIGMAT string formats), real
  single and double precision. Own reader, no pyNastran dependency.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd

from .errors import InputError
from .modal_model import ModalModel, OutputItem

FORMAT_VERSION = 1
_ARRAYS = ("frequencies_hz", "damping", "rigid", "phi", "ltm_d", "flex_f", "mass", "stiffness")


# ------------------------------------------------------------------------------------
# NPZ + JSON
# ------------------------------------------------------------------------------------
def _stem(path) -> Path:
    path = Path(path)
    return path.with_suffix("") if path.suffix in (".npz", ".json") else path


def save_modal_model(model: ModalModel, path) -> tuple[Path, Path]:
    """Write ``model`` to ``<stem>.npz`` and ``<stem>.json``; returns both paths."""
    stem = _stem(path)
    arrays = {k: getattr(model, k) for k in _ARRAYS if getattr(model, k) is not None}
    npz, js = stem.with_suffix(".npz"), stem.with_suffix(".json")
    np.savez(npz, **arrays)
    meta = {
        "format_version": FORMAT_VERSION, "name": model.name, "axis": model.axis,
        "condition": model.condition, "units": model.units, "dof_names": list(model.dof_names),
        "node_station": model.node_station, "node_groups": {k: list(v) for k, v in model.node_groups.items()},
        "notes": model.notes, "outputs": [vars(o) for o in model.outputs],
    }
    js.write_text(json.dumps(meta, indent=1))
    return npz, js


def load_modal_model(path) -> ModalModel:
    """Read a model written by :func:`save_modal_model`."""
    stem = _stem(path)
    js = stem.with_suffix(".json")
    try:
        meta = json.loads(js.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(str(js), "a readable JSON sidecar of a modal model", detail=str(exc)) from None
    if meta.get("format_version") != FORMAT_VERSION:
        raise InputError(f"{js}: format_version", str(FORMAT_VERSION), meta.get("format_version"))
    with np.load(stem.with_suffix(".npz"), allow_pickle=False) as z:
        arrays = {k: (z[k] if k in z.files else None) for k in _ARRAYS}
    return ModalModel(
        name=meta["name"], axis=meta["axis"], condition=meta["condition"], units=meta["units"],
        dof_names=tuple(meta["dof_names"]), node_station={k: float(v) for k, v in meta["node_station"].items()},
        outputs=tuple(OutputItem(**o) for o in meta["outputs"]),
        node_groups={k: tuple(v) for k, v in meta.get("node_groups", {}).items()}, notes=meta.get("notes", ""),
        **arrays,
    )


# ------------------------------------------------------------------------------------
# CSV modal data
# ------------------------------------------------------------------------------------
def _read_csv(path, required) -> pd.DataFrame:
    try:
        df = pd.read_csv(path, dtype={"dof": str, "item": str, "node": str})
    except (OSError, pd.errors.ParserError) as exc:
        raise InputError(str(path), "a readable CSV file", detail=str(exc)) from None
    missing = [c for c in required if c not in df.columns]
    if missing:
        raise InputError(f"{path}: header", f"columns {required}", list(df.columns))
    return df


def _numeric(df, cols, path) -> np.ndarray:
    try:
        a = df[cols].to_numpy(dtype=float)
    except ValueError as exc:
        raise InputError(f"{path}: columns {cols[:3]}...", "numbers", detail=str(exc)) from None
    bad = np.argwhere(~np.isfinite(a))
    if bad.size:
        r, c = bad[0]
        raise InputError(f"{path} line {r + 2}, column {cols[c]!r}", "a finite number", a[r, c])
    return a


def _read_modes(path):
    df = _read_csv(path, ["mode", "frequency_hz"])
    f = _numeric(df, ["frequency_hz"], path)[:, 0]
    for i, v in enumerate(f):
        if v < 0 or (i and v < f[i - 1] - 1e-12):
            raise InputError(f"{path} line {i + 2}: frequency_hz", "ascending frequencies >= 0 [Hz]", v)
    z = _numeric(df, ["damping"], path)[:, 0] if "damping" in df else np.full(f.size, 0.01)
    if np.any((z < 0) | (z >= 1)):
        raise InputError(f"{path}: damping", "fractions of critical in [0, 1)", z[(z < 0) | (z >= 1)][0])
    rigid = df["rigid"].astype(bool).to_numpy() if "rigid" in df else f == 0.0
    if np.any(rigid != (f == 0.0)):
        raise InputError(f"{path}: rigid", "rigid flags exactly where frequency_hz == 0", rigid.tolist())
    return f, z, rigid


def _read_shapes(path, n_modes):
    df = _read_csv(path, ["dof"])
    mode_cols = [c for c in df.columns if c not in ("dof", "station")]
    if len(mode_cols) != n_modes:
        raise InputError(f"{path}: mode columns", f"{n_modes} columns to match the modes file", len(mode_cols))
    dofs = df["dof"].tolist()
    if len(set(dofs)) != len(dofs) or not all(re.fullmatch(r"[^:]+:(y|rz|x)", d) for d in dofs):
        raise InputError(f"{path}: dof", "unique names like '65:y', '65:rz' or '65:x'", dofs[:5])
    stations = {}
    if "station" in df:
        stations = {d.split(":")[0]: float(s) for d, s in zip(dofs, _numeric(df, ["station"], path)[:, 0])}
    return tuple(dofs), _numeric(df, mode_cols, path), stations


def _read_ltm(path, dofs):
    df = _read_csv(path, ["item", "quantity", "node", "station", "unit"])
    dof_cols = [c for c in df.columns if c not in ("item", "quantity", "node", "station", "unit", "element")]
    unknown = [c for c in dof_cols if c not in dofs]
    if unknown:
        raise InputError(f"{path}: header", "DOF columns that are in the shapes file", unknown[:5])
    ltm = np.zeros((len(df), len(dofs)))
    ltm[:, [dofs.index(c) for c in dof_cols]] = _numeric(df, dof_cols, path)
    elem = df["element"] if "element" in df else [None] * len(df)
    items = tuple(OutputItem(str(r.item), str(r.quantity), str(r.node), float(r.station), str(r.unit),
                             None if (e is None or pd.isna(e)) else str(e)) for r, e in zip(df.itertuples(), elem))
    return items, ltm


def _read_mass(path, dofs, phi):
    df = _read_csv(path, ["dof", "mass"])
    m = np.zeros(len(dofs))
    for i, (d, v) in enumerate(zip(df["dof"], _numeric(df, ["mass"], path)[:, 0])):
        if d not in dofs or v < 0:
            raise InputError(f"{path} line {i + 2}", "a DOF of the shapes file and a mass >= 0", (d, v))
        m[dofs.index(d)] = v
    err = np.max(np.abs(phi.T @ (m[:, None] * phi) - np.eye(phi.shape[1])))
    if err > 1e-6:
        raise InputError(f"{path}", "mode shapes mass-normalised with this mass (|phi'M phi - I| <= 1e-6)", err)
    return np.diag(m)


def read_modal_csv(modes_path, shapes_path, ltm_path=None, mass_path=None, *, name, axis,
                   condition, units="in-lbf-s") -> ModalModel:
    """Read a modal model from CSV files, with validation.

    Parameters
    ----------
    modes_path : path
        Columns ``mode, frequency_hz`` [Hz], optional ``damping`` [fraction of critical]
        (default 0.01) and ``rigid``.
    shapes_path : path
        Column ``dof`` (``"65:y"``), optional ``station`` [length], then one column per mode
        (mass-normalised shapes).
    ltm_path : path, optional
        Columns ``item, quantity, node, station, unit`` [, ``element``], then one column per
        DOF (a subset of the shapes' DOFs; missing ones are zero): LTMD.
    mass_path : path, optional
        Columns ``dof, mass``: diagonal mass [mass]; checks ``phi'M phi = I``.

    Notes
    -----
    Without K, ``flex_f`` is the modal sum over the *given* elastic modes (a truncated,
    hence approximate, flexibility); ``stiffness`` is None.
    """
    f, z, rigid = _read_modes(modes_path)
    dofs, phi, stations = _read_shapes(shapes_path, f.size)
    items, ltm = _read_ltm(ltm_path, dofs) if ltm_path else ((), np.zeros((0, len(dofs))))
    mass = _read_mass(mass_path, dofs, phi) if mass_path else None
    for it in items:
        stations.setdefault(it.node, it.station)
    e = ~rigid
    w2 = (2 * np.pi * f[e]) ** 2
    flex = (phi[:, e] / w2) @ phi[:, e].T
    return ModalModel(name=name, axis=axis, condition=condition, units=units, dof_names=dofs,
                      node_station=stations, mass=mass, stiffness=None, frequencies_hz=f, damping=z,
                      rigid=rigid, phi=phi, outputs=items, ltm_d=ltm, flex_f=flex,
                      notes="read from CSV; flex_f from the given modes only")


# ------------------------------------------------------------------------------------
# Nastran OUTPUT4: shared checks
# ------------------------------------------------------------------------------------
_OP4_BIGMAT_ROWS = 65536  # from this many rows on, sparse strings use the BIGMAT form


def _op4_check_header(where, name, ncol, nrow, mtype):
    """Refuse sizes and types the readers cannot honour; return (nrow, bigmat)."""
    if mtype not in (1, 2, 3, 4):
        raise InputError(f"{where}: matrix {name!r} type", "1 or 2 (real single/double) or "
                         "3 or 4 (complex single/double)", mtype)
    if ncol < 1:
        raise InputError(f"{where}: matrix {name!r} NCOL", "a column count >= 1", ncol)
    if nrow == 0:
        raise InputError(f"{where}: matrix {name!r} NROW", "a row count != 0 (negative: BIGMAT)", nrow)
    bigmat = nrow < 0 or nrow >= _OP4_BIGMAT_ROWS
    return abs(nrow), bigmat


def _op4_zeros(where, name, nrow, ncol, mtype) -> np.ndarray:
    dtype = np.complex128 if mtype > 2 else np.float64
    try:
        return np.zeros((nrow, ncol), dtype)
    except (MemoryError, ValueError):
        raise InputError(f"{where}: matrix {name!r}", f"a size that fits in memory as a dense "
                         f"{np.dtype(dtype).name} array", f"{nrow} x {ncol}") from None


def _op4_as_values(reals: np.ndarray, mtype: int) -> np.ndarray:
    """float64 reals -> the matrix values: themselves, or (re, im) pairs as complex128."""
    reals = np.ascontiguousarray(reals, dtype=np.float64)
    return reals.view(np.complex128) if mtype > 2 else reals


def _op4_put(a, irow, icol, vals, where):
    """Store ``vals`` from 1-based row ``irow`` down 1-based column ``icol``, bounds-checked."""
    nrow, ncol = a.shape
    if not 1 <= icol <= ncol:
        raise InputError(where, f"a column number in 1..{ncol}", icol)
    if irow < 1 or irow - 1 + len(vals) > nrow:
        raise InputError(where, f"{len(vals)} value(s) from row {irow} to fit rows 1..{nrow}",
                         f"rows {irow}..{irow - 1 + len(vals)}")
    a[irow - 1:irow - 1 + len(vals), icol - 1] = vals


def _op4_string_words(where, nw, wper):
    """Number of values in ``nw`` words at ``wper`` words per value; checks whole values."""
    if nw < 0 or nw % wper:
        raise InputError(where, f"a word count >= 0 and a multiple of {wper} (words per value)", nw)
    return nw // wper


# ------------------------------------------------------------------------------------
# Nastran OUTPUT4, ASCII
# ------------------------------------------------------------------------------------
def _op4_number_format(fmt: str, where) -> tuple[int, int]:
    """(values per line, field width) from a Fortran format like ``1P,3E23.16``."""
    m = re.search(r"(\d+)\s*[EDG](\d+)\.\d+", fmt.upper())
    if not m:
        raise InputError(where, "a Fortran number format like '1P,3E23.16'", fmt)
    return int(m.group(1)), int(m.group(2))


class _Op4Text:
    """Line reader over an OP4 text file with fixed-width number parsing."""

    def __init__(self, path, text: str | None = None):
        self.path = str(path)
        self.lines = (Path(path).read_text() if text is None else text).splitlines()
        self.pos = 0

    def line(self) -> str:
        if self.pos >= len(self.lines):
            raise InputError(f"{self.path} line {self.pos + 1}", "more data (file ends inside a matrix)")
        self.pos += 1
        return self.lines[self.pos - 1]

    def ints(self, widths=(8, 8, 8)) -> list[int]:
        text, out, k = self.line(), [], 0
        try:
            for w in widths:
                out.append(int(text[k:k + w] if w else text))
                k += w
        except ValueError:
            raise InputError(f"{self.path} line {self.pos}", "integer record fields", text) from None
        return out

    def values(self, n, perline, width) -> np.ndarray:
        out = []
        while len(out) < n:
            text = self.line()
            for k in range(0, min(perline, n - len(out)) * width, width):
                try:
                    out.append(float(text[k:k + width].replace("D", "E").replace("d", "e")))
                except ValueError:
                    raise InputError(f"{self.path} line {self.pos}", "a number field", text[k:k + width]) from None
        return np.array(out)


def _op4_header(rd: _Op4Text):
    text = rd.line().rstrip()
    wide = text.endswith("|I16")  # 2I16, 2I8, A8 header of matrices with > 9,999,999 rows
    text = text[:-4] if wide else text
    cuts = (0, 16, 32, 40, 48, 56) if wide else (0, 8, 16, 24, 32, 40)
    try:
        ncol, nrow, form, mtype = (int(text[cuts[k]:cuts[k + 1]]) for k in range(4))
    except ValueError:
        raise InputError(f"{rd.path} line {rd.pos}", "an OP4 text header (4I8, A8, format)", text) from None
    name = text[cuts[4]:cuts[5]].strip(" \x00")
    nrow, bigmat = _op4_check_header(f"{rd.path} line {rd.pos}", name, ncol, nrow, mtype)
    fmt = text[cuts[5]:].strip()
    perline, width = _op4_number_format(fmt, f"{rd.path} line {rd.pos}") if fmt else (5, 16)
    return name, ncol, nrow, bigmat, mtype, perline, width


def _op4_sparse_column(rd, a, col, nwords, bigmat, mtype, perline, width):
    """Read the strings of one sparse column (NW words in total)."""
    ncomp = 2 if mtype > 2 else 1
    wper = (1 if mtype % 2 else 2) * ncomp  # words per value
    while nwords > 0:
        if bigmat:
            lp1, irow = rd.ints((8, 8))
            nw = lp1 - 1
            nwords -= nw + 2
        else:
            code = rd.ints((0,))[0]  # 0: the whole line is one integer
            nw = (code >> 16) - 1
            irow = code - ((nw + 1) << 16)
            nwords -= nw + 1
        where = f"{rd.path} line {rd.pos}: column {col + 1} string"
        n = _op4_string_words(where, nw, wper)
        if n == 0 or nwords < 0:
            raise InputError(where, "a value string of >= 1 value within the column's NW words",
                             f"{nw} word(s), {nwords} word(s) left")
        vals = _op4_as_values(rd.values(n * ncomp, perline, width), mtype)
        _op4_put(a, irow, col + 1, vals, where)


def _op4_matrix(rd: _Op4Text):
    name, ncol, nrow, bigmat, mtype, perline, width = _op4_header(rd)
    ncomp = 2 if mtype > 2 else 1
    a = _op4_zeros(f"{rd.path} line {rd.pos}", name, nrow, ncol, mtype)
    while True:
        icol, irow, nw = rd.ints()
        where = f"{rd.path} line {rd.pos}: matrix {name!r} column {icol}"
        if icol > ncol:
            rd.line()  # closing record: one line with a dummy value (NW may say 2 for complex)
            return name, a
        if irow == 0:
            _op4_sparse_column(rd, a, icol - 1, nw, bigmat, mtype, perline, width)
        else:  # text dense columns count numbers (reals), not words
            n = _op4_string_words(where, nw, ncomp)
            _op4_put(a, irow, icol, _op4_as_values(rd.values(n * ncomp, perline, width), mtype), where)


def _read_op4_text(path, text: str) -> list[tuple[str, np.ndarray]]:
    rd = _Op4Text(path, text)
    out = []
    while rd.pos < len(rd.lines):
        if not rd.lines[rd.pos].strip():
            rd.pos += 1
            continue
        out.append(_op4_matrix(rd))
    return out


# ------------------------------------------------------------------------------------
# Nastran OUTPUT4, binary (Fortran unformatted sequential records)
# ------------------------------------------------------------------------------------
_OP4_HEADER_WORD = {24: 4, 48: 8}  # header record length (bytes) -> word size (bytes)


def _op4b_detect(data: bytes):
    """(marker bytes, endian, word bytes) of a binary OP4, or None if it is not one.

    The first record is the header: 4 integers and an 8-character name, 24 bytes with
    32-bit words, 48 with 64-bit words; it must be closed by an equal length marker.
    """
    for marker in (4, 8):
        for endian in ("<", ">"):
            if len(data) < marker:
                continue
            n = int.from_bytes(data[:marker], "little" if endian == "<" else "big")
            if n in _OP4_HEADER_WORD and len(data) >= 2 * marker + n:
                tail = data[marker + n:2 * marker + n]
                if int.from_bytes(tail, "little" if endian == "<" else "big") == n:
                    return marker, endian, _OP4_HEADER_WORD[n]
    return None


class _Op4Binary:
    """Record reader over a binary OP4 file held in memory.

    Parameters
    ----------
    path : path-like
        For messages.
    data : bytes
        The whole file.
    marker, endian, word : int, str, int
        Record-marker size (4 or 8 bytes), byte order (``"<"`` or ``">"``) and word size
        (4 or 8 bytes) as found by :func:`_op4b_detect`.
    """

    def __init__(self, path, data: bytes, marker: int, endian: str, word: int):
        self.path, self.data = str(path), memoryview(data)
        self.marker, self.endian, self.word = marker, endian, word
        self.order = "little" if endian == "<" else "big"
        self.pos, self.nrec = 0, 0

    def at_end(self) -> bool:
        return self.pos >= len(self.data)

    def where(self, what: str) -> str:
        return f"{self.path}: {what} (record {self.nrec + 1}, byte {self.pos})"

    def record(self, what: str) -> memoryview:
        """The next record's payload, its two length markers checked."""
        d, m, p = self.data, self.marker, self.pos
        where = self.where(what)
        if p + m > len(d):
            raise InputError(where, f"a {m}-byte record length marker", f"{len(d) - p} byte(s) left")
        n = int.from_bytes(d[p:p + m], self.order, signed=True)
        if n < 0:
            raise InputError(where, "a record length >= 0", n)
        if p + 2 * m + n > len(d):
            raise InputError(where, f"a {n}-byte record and its closing marker (file truncated?)",
                             f"{len(d) - p - m} byte(s) left")
        tail = int.from_bytes(d[p + m + n:p + 2 * m + n], self.order, signed=True)
        if tail != n:
            raise InputError(where, f"a closing record marker equal to the opening one ({n})", tail)
        self.pos, self.nrec = p + 2 * m + n, self.nrec + 1
        return d[p + m:p + m + n]

    def ints(self, rec: memoryview, count: int, offset: int = 0) -> list[int]:
        """``count`` words of ``rec`` from word ``offset`` as Python ints."""
        w = self.word
        return [int.from_bytes(rec[k:k + w], self.order, signed=True)
                for k in range(offset * w, (offset + count) * w, w)]


def _op4b_name(rd: _Op4Binary, raw: memoryview, where: str) -> str:
    """Matrix name from the two header words (64-bit words: 4 characters in each)."""
    try:
        parts = [bytes(raw[k:k + rd.word]).decode("ascii") for k in (0, rd.word)]
    except UnicodeDecodeError:
        raise InputError(f"{where} name", "an ASCII matrix name", bytes(raw)) from None
    return "".join(p.strip(" \x00") for p in parts) if rd.word == 8 else "".join(parts).strip(" \x00")


def _op4b_header(rd: _Op4Binary):
    where = rd.where("matrix header")
    rec = rd.record("matrix header")
    if len(rec) != 6 * rd.word:
        raise InputError(where, f"a {6 * rd.word}-byte header record (4 integers, 8-character name)",
                         f"{len(rec)} bytes")
    ncol, nrow, _form, mtype = rd.ints(rec, 4)
    name = _op4b_name(rd, rec[4 * rd.word:], where)
    nrow, bigmat = _op4_check_header(where, name, ncol, nrow, mtype)
    return name, ncol, nrow, bigmat, mtype


def _op4b_words_per_value(rd: _Op4Binary, mtype: int) -> int:
    """Words per matrix value: a real takes 1 word, or 2 for double precision in 32-bit words."""
    wreal = 1 if (mtype % 2 or rd.word == 8) else 2
    return wreal * (2 if mtype > 2 else 1)


def _op4b_values(rd: _Op4Binary, body: memoryview, n: int, mtype: int) -> np.ndarray:
    """``n`` values from the start of ``body``: float64 (single precision upcast exactly),
    or complex128 for types 3 and 4. In 64-bit words single precision is stored in 8 bytes."""
    size = 4 if (mtype % 2 and rd.word == 4) else 8
    reals = np.frombuffer(body, dtype=np.dtype(f"{rd.endian}f{size}"), count=n * (2 if mtype > 2 else 1))
    return _op4_as_values(reals, mtype)


def _op4b_sparse_column(rd, a, icol, body, bigmat, mtype, wper, where):
    """Place the value strings of one sparse column record (``body``: its NW words)."""
    w, k, nwords = rd.word, 0, len(body) // rd.word
    while k < nwords:
        head = 2 if bigmat else 1
        swhere = f"{where} string at word {k + 4}"
        if k + head > nwords:
            raise InputError(swhere, "a complete string header", f"{nwords - k} word(s) left")
        if bigmat:
            lp1, irow = rd.ints(body, 2, k)
            nw = lp1 - 1
        else:
            code = rd.ints(body, 1, k)[0]
            nw = (code >> 16) - 1
            irow = code - ((nw + 1) << 16)
        n = _op4_string_words(swhere, nw, wper)
        k += head
        if n == 0 or k + nw > nwords:
            raise InputError(swhere, "a value string of >= 1 value within the column record",
                             f"{nw} word(s), {nwords - k} left")
        _op4_put(a, irow, icol, _op4b_values(rd, body[k * w:(k + nw) * w], n, mtype), swhere)
        k += nw


def _op4b_matrix(rd: _Op4Binary):
    name, ncol, nrow, bigmat, mtype = _op4b_header(rd)
    a = _op4_zeros(rd.where(f"matrix {name!r}"), name, nrow, ncol, mtype)
    wper = _op4b_words_per_value(rd, mtype)
    while True:
        rec = rd.record(f"matrix {name!r} column record")
        where = f"{rd.path}: matrix {name!r} record {rd.nrec}"
        if len(rec) < 3 * rd.word:
            raise InputError(where, "a column record starting with ICOL, IROW, NW", f"{len(rec)} bytes")
        icol, irow, nw = rd.ints(rec, 3)
        if icol > ncol:
            return name, a  # closing record (ICOL = NCOL + 1, one dummy value)
        where += f" (column {icol})"
        body = rec[3 * rd.word:]
        if nw * rd.word != len(body):
            raise InputError(where, f"NW words of data after ICOL, IROW, NW "
                             f"({len(body)} bytes in the record)",
                             f"NW = {nw}")
        if irow == 0:
            _op4b_sparse_column(rd, a, icol, body, bigmat, mtype, wper, where)
        else:
            n = _op4_string_words(where, nw, wper)
            _op4_put(a, irow, icol, _op4b_values(rd, body, n, mtype), where)


def _read_op4_binary(path, data: bytes, fmt) -> list[tuple[str, np.ndarray]]:
    rd = _Op4Binary(path, data, *fmt)
    out = []
    while not rd.at_end():
        out.append(_op4b_matrix(rd))
    return out


# ------------------------------------------------------------------------------------
# Nastran OUTPUT4: entry point
# ------------------------------------------------------------------------------------
def read_op4(path) -> dict[str, np.ndarray]:
    """Read all matrices of a Nastran OUTPUT4 file, text or binary (detected).

    Text: dense columns (``ICOL IROW NW`` + NW values) and sparse columns (IROW = 0,
    strings headed by ``IS = IROW + 65536 (L + 1)``, or ``L+1 IROW`` for BIGMAT files with
    negative NROW or NROW >= 65536), real single (type 1) and double (type 2) precision.

    Binary: Fortran unformatted sequential records, byte order, record-marker size (4 or
    8 bytes) and word size (32 or 64 bit) detected from the header record (24 or 48
    bytes); the same dense and sparse column forms. Single precision values are upcast
    to float64 exactly.

    Returns
    -------
    dict
        Matrix name (as in the header, blanks stripped, case kept) -> dense ndarray
        (nrow, ncol), in file order: float64 for real matrices (types 1, 2), complex128
        for complex ones (types 3, 4; callers needing real data must check the dtype).

    Raises
    ------
    InputError
        For an empty, truncated or malformed file, naming the file and the matrix/record
        (binary) or line (text); for two matrices of one name (ambiguous).
    """
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(str(path), "a readable OP4 file", exc.strerror or str(exc)) from None
    if not data.strip():
        raise InputError(str(path), "an OP4 file (text or binary)", "an empty file")
    fmt = _op4b_detect(data)
    if fmt is not None:
        mats = _read_op4_binary(path, data, fmt)
    else:
        try:
            text = data.decode("ascii")
        except UnicodeDecodeError:
            raise InputError(str(path), "an OP4 file: a text header line or a binary header record "
                             "(24 or 48 bytes between equal length markers)", "neither") from None
        mats = _read_op4_text(path, text)
    out = {}
    for k, (name, a) in enumerate(mats):
        if name in out:
            first = list(out).index(name) + 1
            raise InputError(f"{path}: matrix {name!r}", "unique matrix names",
                             f"matrices {first} and {k + 1} both so named")
        out[name] = a
    if not out:
        raise InputError(str(path), "at least one OP4 matrix")
    return out
