"""Binary Nastran OUTPUT4 reader: bit-for-bit against pyyeti's writer and reader, against
Nastran-written files, against an independent record writer (single precision, 8-byte
markers, 64-bit words), and clear errors for malformed files."""

import struct
from pathlib import Path

import numpy as np
import pytest

from mcloads.models.errors import InputError
from mcloads.models.io import read_op4

op4 = pytest.importorskip("pyyeti.nastran.op4")  # reference writer/reader, test-only

NASTRAN_DATA = Path(op4.__file__).parent.parent / "tests"


def _matrices(big=1e300):
    """1x1, column vector, all-zero columns (and gaps inside columns), all-zero matrix,
    200x150 random with ~40 % zeros (many sparse strings). ``big``: the extreme value
    (1e300 for double precision; single precision tests use one in float32 range)."""
    rng = np.random.default_rng(13)
    zcols = np.zeros((9, 6))
    zcols[[0, 1, 4, 8], 1] = [1.5, -2.0, 3.0 / big, 7.0]
    zcols[3:6, 4] = [np.pi, -np.e, big]
    rand = rng.normal(size=(200, 150)) * (rng.random((200, 150)) < 0.6)
    return {"ONE": np.array([[-0.1]]), "COL": rng.normal(size=(7, 1)), "ZCOLS": zcols,
            "ZERO": np.zeros((3, 2)), "RAND": rand}


def _assert_same(got: dict, expect: dict):
    assert list(got) == list(expect)
    for name, a in expect.items():
        assert got[name].dtype == a.dtype, name
        assert got[name].shape == a.shape, name
        assert np.array_equal(got[name], a), name


def _pyyeti_read(path) -> dict:
    names, mats = op4.read(str(path), into="list")[:2]
    return dict(zip(names, (np.asarray(m) for m in mats)))


# -- pyyeti's writer (double precision, 32-bit words) ---------------------------------
@pytest.mark.parametrize("endian", ["<", ">"])
@pytest.mark.parametrize("sparse", ["dense", "nonbigmat", "bigmat"])
def test_pyyeti_written_binary_bit_for_bit(tmp_path, endian, sparse):
    mats = _matrices()
    path = tmp_path / f"m{sparse}.op4"
    op4.write(str(path), mats, binary=True, endian=endian, sparse=sparse)
    assert path.read_bytes()[:4] == struct.pack(endian + "i", 24)  # really that byte order
    got = read_op4(path)
    _assert_same(got, mats)
    ref = _pyyeti_read(path)  # pyyeti's own reader on the same file
    assert [n.upper() for n in ref] == list(got)
    for (n, a), b in zip(ref.items(), got.values()):
        assert np.array_equal(a, b), n


@pytest.mark.parametrize("sparse", ["dense", "bigmat"])
def test_pyyeti_written_complex(tmp_path, sparse):
    rng = np.random.default_rng(3)
    c = (rng.normal(size=(5, 4)) + 1j * rng.normal(size=(5, 4))) * (rng.random((5, 4)) < 0.7)
    path = tmp_path / "c.op4"
    op4.write(str(path), {"C": c, "R": np.eye(2)}, binary=True, endian=">", sparse=sparse)
    got = read_op4(path)
    assert got["C"].dtype == np.complex128 and np.array_equal(got["C"], c)
    assert got["R"].dtype == np.float64 and np.array_equal(got["R"], np.eye(2))


def test_ascii_and_binary_detected(tmp_path):
    a = _matrices()["ZCOLS"]
    op4.write(str(tmp_path / "t.op4"), {"A": a}, binary=False)
    op4.write(str(tmp_path / "b.op4"), {"A": a}, binary=True)
    text, binary = read_op4(tmp_path / "t.op4")["A"], read_op4(tmp_path / "b.op4")["A"]
    assert np.array_equal(binary, a)
    np.testing.assert_allclose(text, a, rtol=1e-15)


# -- independent writer: single precision, 8-byte markers, 64-bit words ----------------
def _write_op4(path, mats, *, endian="<", mtype=1, form="dense", marker=4, word=4, signed_rows=True):
    """Minimal OUTPUT4 binary writer, written from the format description (not pyyeti).
    ``signed_rows=False``: BIGMAT strings with a positive NROW (only valid from 65536 rows)."""
    mk, it = {4: "i", 8: "q"}[marker], {4: "i", 8: "q"}[word]
    real = "f" if (mtype == 1 and word == 4) else "d"
    wper = 1 if (mtype == 1 or word == 8) else 2  # words per value
    out = bytearray()

    def record(payload: bytes):
        out.extend(struct.pack(endian + mk, len(payload)) + payload + struct.pack(endian + mk, len(payload)))

    for name, a in mats.items():
        nrow, ncol = a.shape
        raw = f"{name:<8}".encode()
        # 64-bit words hold 4 characters each, blank padded (as MSC Nastran writes them)
        raw = raw if word == 4 else raw[:4] + b"    " + raw[4:] + b"    "
        hrow = -nrow if form == "bigmat" and signed_rows else nrow
        record(struct.pack(f"{endian}4{it}", ncol, hrow, 2, mtype) + raw)
        for c in range(ncol):
            nz = np.nonzero(a[:, c])[0]
            if not nz.size:
                continue
            if form == "dense":
                v = a[nz[0]:nz[-1] + 1, c]
                body = struct.pack(f"{endian}{len(v)}{real}", *v)
                record(struct.pack(f"{endian}3{it}", c + 1, nz[0] + 1, len(v) * wper) + body)
                continue
            strings, body = np.split(nz, np.nonzero(np.diff(nz) > 1)[0] + 1), b""
            for s in strings:
                nw = len(s) * wper
                head = ((nw + 1, s[0] + 1) if form == "bigmat" else (s[0] + 1 + ((nw + 1) << 16),))
                body += struct.pack(f"{endian}{len(head)}{it}", *head)
                body += struct.pack(f"{endian}{len(s)}{real}", *a[s, c])
            record(struct.pack(f"{endian}3{it}", c + 1, 0, len(body) // word) + body)
        record(struct.pack(f"{endian}3{it}", ncol + 1, 1, wper) + struct.pack(endian + real, 1.0))
    Path(path).write_bytes(bytes(out))


@pytest.mark.parametrize("endian", ["<", ">"])
@pytest.mark.parametrize("form", ["dense", "nonbigmat", "bigmat"])
@pytest.mark.parametrize("marker,word", [(4, 4), (8, 4), (4, 8)])
def test_single_precision_upcast_exactly(tmp_path, endian, form, marker, word):
    mats = _matrices(big=1e30)
    path = tmp_path / "s.op4"
    _write_op4(path, mats, endian=endian, mtype=1, form=form, marker=marker, word=word)
    got = read_op4(path)
    # 32-bit words store singles in 4 bytes: the float32 values, upcast exactly
    expect = {n: (a.astype(np.float32).astype(np.float64) if word == 4 else a) for n, a in mats.items()}
    _assert_same(got, expect)
    assert not np.array_equal(got["RAND"], mats["RAND"]) or word == 8  # precision really single
    if marker == 4:  # pyyeti reads 4-byte markers only
        for (n, a), b in zip(_pyyeti_read(path).items(), got.values()):
            assert np.array_equal(a, b), n


@pytest.mark.parametrize("endian", ["<", ">"])
@pytest.mark.parametrize("form", ["dense", "nonbigmat", "bigmat"])
def test_double_precision_independent_writer(tmp_path, endian, form):
    mats = _matrices()
    path = tmp_path / "d.op4"
    _write_op4(path, mats, endian=endian, mtype=2, form=form, marker=8)
    _assert_same(read_op4(path), mats)


def test_bigmat_strings_implied_by_65536_rows(tmp_path):
    a = np.zeros((70000, 2))
    a[[0, 1, 65535, 65536, 69999], 1] = [1.0, 2.0, 3.0, 4.0, 5.0]
    path = tmp_path / "big.op4"
    _write_op4(path, {"BIG": a}, mtype=2, form="bigmat", signed_rows=False)
    assert struct.unpack("<i", path.read_bytes()[8:12])[0] == 70000  # positive NROW
    got = read_op4(path)["BIG"]
    assert np.array_equal(got, a)
    assert np.array_equal(_pyyeti_read(path)["big"], got)


# -- files written by Nastran (shipped with pyyeti's tests) ----------------------------
_NASTRAN_FILES = [f"nastran_op4_data/{p}_{f}_{e}.op4" for p in ("single", "double")
                  for f in ("dense", "nonbigmat", "bigmat") for e in ("le", "be")] + [
    "nastran_op4_data/binary_fabiola.op4",  # 64-bit words, single precision in 8 bytes
    "nastran_op4_data/rsbin.op4",           # 64-bit words, big-endian
    "nastran_op4_data/cdbin.op4",           # complex
    "nastran_op4_data/big_bigmat_binary.op4",  # 66001 rows, all-zero (closing record only)
    "nas2cam/bigend_nas2cam.op4",
    "nastran_op4_data/rs.op4",  # text, no number format in the header (default 5E16.9)
    "nastran_op4_data/cdbin_ascii_sparse_nonbigmat.op4",  # text, complex, sparse
]


@pytest.mark.parametrize("rel", _NASTRAN_FILES)
def test_nastran_written_files_match_pyyeti_reader(rel):
    path = NASTRAN_DATA / rel
    if not path.exists():
        pytest.skip(f"{rel} not shipped with this pyyeti")
    got = read_op4(path)
    ref = _pyyeti_read(path)
    assert [n.upper() for n in ref] == list(got)
    for (n, a), b in zip(ref.items(), got.values()):
        assert b.dtype == (np.complex128 if np.iscomplexobj(a) else np.float64)
        assert np.array_equal(a, b), n


def test_single_precision_nastran_file_is_float32_exact():
    path = NASTRAN_DATA / "nastran_op4_data/single_dense_le.op4"
    if not path.exists():
        pytest.skip("not shipped with this pyyeti")
    a = read_op4(path)["RMATS"]
    assert a.dtype == np.float64 and np.array_equal(a.astype(np.float32).astype(np.float64), a)


# -- malformed files --------------------------------------------------------------------
def _raises_naming(path, match=None):
    with pytest.raises(InputError) as err:
        read_op4(path)
    assert str(path) in str(err.value)
    if match:
        assert match in str(err.value), str(err.value)
    return str(err.value)


def test_empty_and_garbage_files(tmp_path):
    bad = tmp_path / "bad.op4"
    bad.write_bytes(b"")
    _raises_naming(bad, "empty")
    bad.write_bytes(b" \n\n")
    _raises_naming(bad, "empty")
    bad.write_bytes(np.random.default_rng(1).integers(0, 256, 400, dtype=np.uint8).tobytes() + b"\xff")
    _raises_naming(bad, "neither")
    bad.write_bytes(b"\x00" * 64)  # binary-looking, no valid header record
    _raises_naming(bad)
    _raises_naming(tmp_path / "missing.op4", "readable")


def test_truncated_at_every_offset(tmp_path):
    src = tmp_path / "full.op4"
    mats = {"A": _matrices()["ZCOLS"], "B": np.eye(2)}
    op4.write(str(src), mats, binary=True, sparse="bigmat")
    data = src.read_bytes()
    op4.write(str(tmp_path / "a.op4"), {"A": mats["A"]}, binary=True, sparse="bigmat")
    first_len = len((tmp_path / "a.op4").read_bytes())  # where matrix B starts
    bad, boundaries = tmp_path / "cut.op4", []
    for cut in range(1, len(data)):
        bad.write_bytes(data[:cut])
        try:
            got = read_op4(bad)
        except InputError as err:
            assert str(bad) in str(err)
            continue
        boundaries.append(cut)  # a clean cut between matrices is a valid, shorter file
        _assert_same(got, {"A": mats["A"]})
    assert boundaries == [first_len]
    # and the messages say what is wrong
    bad.write_bytes(data[:len(data) - 2])
    _raises_naming(bad, "truncated")
    bad.write_bytes(data[:2])
    _raises_naming(bad)


def test_byte_corruption_never_raw(tmp_path):
    """Flip every byte after the first header: a clear InputError or a readable file."""
    src = tmp_path / "full.op4"
    op4.write(str(src), {"A": _matrices()["ZCOLS"]}, binary=True, sparse="nonbigmat")
    data = bytearray(src.read_bytes())
    bad = tmp_path / "flip.op4"
    errors = 0
    for k in range(32, len(data)):
        flipped = bytearray(data)
        flipped[k] ^= 0x5A
        bad.write_bytes(bytes(flipped))
        try:
            read_op4(bad)
        except InputError as err:
            assert str(bad) in str(err)
            errors += 1
    assert errors > len(data) // 4  # markers, counts and row codes are all checked


def _header(ncol, nrow, mtype=2, name=b"BAD     "):
    payload = struct.pack("<4i", ncol, nrow, 2, mtype) + name
    return struct.pack("<i", 24) + payload + struct.pack("<i", 24)


def _rec(payload):
    return struct.pack("<i", len(payload)) + payload + struct.pack("<i", len(payload))


@pytest.mark.parametrize("data,match", [
    (_header(-3, 2), "NCOL"),
    (_header(2, 0), "NROW"),
    (_header(2, 2, mtype=9), "type"),
    (_header(2, 2, name=b"\xffAD     "), "name"),
    (_header(2**31 - 1, 2**31 - 1), "memory"),
    (_header(1, 2) + struct.pack("<i", 20) + struct.pack("<3id", 1, 1, 2, 1.0) + struct.pack("<i", 21),
     "closing record marker"),
    (_header(1, 2) + _rec(struct.pack("<3i2d", 1, 1, 2, 1.0, 2.0)), "NW"),
    (_header(1, 2) + _rec(struct.pack("<3i2d", 1, 2, 4, 1.0, 2.0)), "to fit rows 1..2"),
    (_header(2, 2) + _rec(struct.pack("<3i2d", 0, 1, 4, 1.0, 2.0)), "column number"),
    (_header(1, 2) + _rec(struct.pack("<3if", 1, 1, 1, 1.0)), "multiple of 2"),
    (_header(1, 2) + _rec(struct.pack("<3iid", 1, 0, 3, 5 + (3 << 16), 1.0)), "to fit rows"),
    (_header(1, 2) + _rec(struct.pack("<3iid", 1, 0, 3, 1 + (1 << 16), 1.0)), "value string"),
    (_header(1, 2), "column record"),
    (_header(1, 2) + struct.pack("<i", -8), "record length >= 0"),
])
def test_malformed_records(tmp_path, data, match):
    bad = tmp_path / "bad.op4"
    bad.write_bytes(data)
    msg = _raises_naming(bad, match)
    assert "'BAD'" in msg or "name" in msg  # the matrix is named


def test_duplicate_names_refused(tmp_path):
    path = tmp_path / "dup.op4"
    op4.write(str(path), ["K", "M", "K"], [np.eye(2), np.eye(2), np.eye(3)], binary=True)
    _raises_naming(path, "matrices 1 and 3")
