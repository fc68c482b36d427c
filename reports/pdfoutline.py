"""Add a document outline (bookmarks) to a finished PDF by an incremental update.

matplotlib's PdfPages writes no outline. :func:`add_outline` appends to the file, after
its ``%%EOF``, a PDF *incremental update* (PDF 1.7 reference, 7.5.6): the outline objects
(a ``/Type /Outlines`` root and one item per entry, nested by level), a new version of the
Catalog object (same object number; its old dictionary plus ``/Outlines`` and ``/PageMode
/UseOutlines``), a classic xref section for those objects only and a trailer whose
``/Prev`` points at the previous xref. Nothing already in the file is changed, so a reader
that ignored the update would still see the original document.

What is read from the existing file: the last ``startxref``, the xref tables (classic
tables only; the ``/Prev`` chain is followed), the trailer's ``/Size``, ``/Root`` and
``/Info``, the Catalog dictionary and the page objects in order (the ``/Kids`` of the
``/Pages`` tree, nested trees walked). When anything is not as expected (an xref stream,
an encrypted file, a Catalog that already has an outline, a page count that is not the one
the caller laid out, ...) the file is left untouched and ``False`` is returned: the PDF is
still a valid report, only without bookmarks.

Titles are PDF text strings: a literal string with ``\\``, ``(``, ``)`` escaped when the
title is printable ASCII, else a hex string of UTF-16BE with its byte order mark (a hex
string needs no escapes at all); control characters become spaces.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class OutlineEntry:
    """One bookmark: ``title``; ``level`` 1 (top), 2 (child of the previous level 1
    entry), ...; ``page`` 1-based; ``top``: the y [pt from the page bottom] the view opens
    at (``None``: the whole page, ``/Fit``)."""

    title: str
    level: int
    page: int
    top: float | None = None


class _Unexpected(ValueError):
    """The file is not laid out as this module expects: no outline is written."""


_REF = rb"(\d+)\s+(\d+)\s+R\b"
_WS = b" \t\r\n\f\x00"


def add_outline(path: Path, entries: list[OutlineEntry], n_pages: int | None = None) -> bool:
    """Append the outline ``entries`` to the PDF at ``path``; returns whether it was added.

    ``n_pages``: the page count the caller wrote; a file with another count is left as it
    is. I/O errors propagate (the caller writes to a temporary file it removes on error).
    """
    path = Path(path)
    if not entries:
        return False
    data = path.read_bytes()
    try:
        update = _update(data, entries, n_pages)
    except (ValueError, KeyError, IndexError):       # _Unexpected is a ValueError
        return False
    with open(path, "ab") as fh:
        fh.write(update)
    return True


# -- reading the existing file ----------------------------------------------------------------
def _skip_ws(data: bytes, i: int) -> int:
    """Index of the first byte at or after ``i`` that is neither white space nor in a
    comment."""
    while i < len(data):
        if data[i] == 0x25:                       # '%': a comment, to the end of the line
            while i < len(data) and data[i] not in (0x0A, 0x0D):
                i += 1
        elif data[i] in _WS:
            i += 1
        else:
            return i
    return i


def _dict_end(data: bytes, i: int) -> int:
    """Index just past the dictionary that starts at ``data[i] == b'<<'``; literal and hex
    strings, nested dictionaries and comments are skipped whole."""
    if data[i:i + 2] != b"<<":
        raise _Unexpected("not a dictionary")
    depth = 0
    n = len(data)
    while i < n:
        c = data[i:i + 1]
        if data[i:i + 2] == b"<<":
            depth += 1
            i += 2
        elif data[i:i + 2] == b">>":
            depth -= 1
            i += 2
            if depth == 0:
                return i
        elif c == b"<":                           # hex string
            j = data.find(b">", i)
            if j < 0:
                raise _Unexpected("unterminated hex string")
            i = j + 1
        elif c == b"(":                           # literal string, balanced parentheses
            level, i = 1, i + 1
            while i < n and level:
                b = data[i:i + 1]
                if b == b"\\":
                    i += 2
                    continue
                level += {b"(": 1, b")": -1}.get(b, 0)
                i += 1
        elif c == b"%":
            i = _skip_ws(data, i)
        else:
            i += 1
    raise _Unexpected("unterminated dictionary")


def _xref(data: bytes, start: int) -> tuple[dict[int, tuple[int, int]], bytes]:
    """The classic xref section at ``start``: ``({obj: (offset, gen)}, trailer dict)``."""
    if data[start:start + 4] != b"xref":
        raise _Unexpected("no classic xref table (an xref stream?)")
    t = data.find(b"trailer", start)
    if t < 0:
        raise _Unexpected("no trailer")
    tokens = data[start + 4:t].split()
    table: dict[int, tuple[int, int]] = {}
    k = 0
    while k < len(tokens):
        first, count = int(tokens[k]), int(tokens[k + 1])
        k += 2
        for num in range(first, first + count):
            off, gen, kind = tokens[k:k + 3]
            if kind not in (b"n", b"f"):
                raise _Unexpected("bad xref entry")
            if kind == b"n":
                table[num] = (int(off), int(gen))
            k += 3
    d = _skip_ws(data, t + len(b"trailer"))
    return table, data[d:_dict_end(data, d)]


def _object(data: bytes, table: dict, num: int) -> tuple[int, bytes]:
    """``(generation, dictionary bytes)`` of the indirect object ``num``."""
    if num not in table:
        raise _Unexpected(f"object {num} not in the xref table")
    off, gen = table[num]
    m = re.compile(rb"(\d+)\s+(\d+)\s+obj\b").match(data, off)
    if not m or int(m.group(1)) != num or int(m.group(2)) != gen:
        raise _Unexpected(f"object {num} is not at its xref offset")
    i = _skip_ws(data, m.end())
    return gen, data[i:_dict_end(data, i)]


def _key_ref(d: bytes, key: bytes) -> tuple[int, int]:
    m = re.search(rb"/" + key + rb"\s+" + _REF, d)
    if not m:
        raise _Unexpected(f"no /{key.decode()} reference")
    return int(m.group(1)), int(m.group(2))


def _pages(data: bytes, table: dict, num: int, depth: int = 0) -> list[tuple[int, int]]:
    """The page objects ``(num, gen)`` under the page-tree node ``num``, in order."""
    if depth > 32:
        raise _Unexpected("page tree too deep")
    _gen, d = _object(data, table, num)
    m = re.search(rb"/Kids\s*\[([^\]]*)\]", d)
    if not re.search(rb"/Type\s*/Pages\b", d) or not m:
        raise _Unexpected("not a page tree node")
    out = []
    for k in re.finditer(_REF, m.group(1)):
        kid = (int(k.group(1)), int(k.group(2)))
        _g, kd = _object(data, table, kid[0])
        if re.search(rb"/Type\s*/Pages\b", kd):
            out.extend(_pages(data, table, kid[0], depth + 1))
        elif re.search(rb"/Type\s*/Page\b", kd):
            out.append(kid)
        else:
            raise _Unexpected("a /Kids entry is neither a page nor a page tree")
    return out


# -- writing the update -----------------------------------------------------------------------
def pdf_text(s: str) -> bytes:
    """``s`` as a PDF text string (literal ASCII with escapes, else hex UTF-16BE + BOM)."""
    s = "".join(" " if (ord(c) < 32 or 0x7F <= ord(c) < 0xA0) else
                "\ufffd" if 0xD800 <= ord(c) <= 0xDFFF else c for c in str(s))
    if s.isascii():
        esc = s.replace("\\", "\\\\").replace("(", "\\(").replace(")", "\\)")
        return b"(" + esc.encode("ascii") + b")"
    return b"<FEFF" + s.encode("utf-16-be").hex().upper().encode("ascii") + b">"


def _update(data: bytes, entries: list[OutlineEntry], n_pages: int | None) -> bytes:
    m = re.search(rb"startxref\s+(\d+)\s*%%EOF\s*\Z", data[-1024:])
    if not m:
        raise _Unexpected("no startxref at the end")
    last_xref = int(m.group(1))
    table, trailer = _xref(data, last_xref)
    if re.search(rb"/Encrypt\b", trailer):
        raise _Unexpected("encrypted")
    newest, seen, prev = trailer, {last_xref}, re.search(rb"/Prev\s+(\d+)", trailer)
    while prev:                                   # older sections: newer entries win
        off = int(prev.group(1))
        if off in seen:
            raise _Unexpected("xref /Prev loop")
        seen.add(off)
        older, trailer = _xref(data, off)
        table = {**older, **table}
        prev = re.search(rb"/Prev\s+(\d+)", trailer)
    sm = re.search(rb"/Size\s+(\d+)", newest)
    if not sm:
        raise _Unexpected("no /Size")
    size = int(sm.group(1))
    root, root_gen = _key_ref(newest, b"Root")
    gen, catalog = _object(data, table, root)
    if gen != root_gen or not re.search(rb"/Type\s*/Catalog\b", catalog):
        raise _Unexpected("/Root is not a Catalog")
    if re.search(rb"/(Outlines|PageMode)\b", catalog):
        raise _Unexpected("the Catalog already has an outline or page mode")
    pages = _pages(data, table, _key_ref(catalog, b"Pages")[0])
    if n_pages is not None and len(pages) != n_pages:
        raise _Unexpected(f"{len(pages)} pages in the file, {n_pages} laid out")
    if any(not 1 <= e.page <= len(pages) for e in entries):
        raise _Unexpected("a bookmark on a page that does not exist")

    # the tree: parent index (-1 = the outline root) and children of every node
    n = len(entries)
    parent, stack = [], []                        # stack: (level, index)
    for i, e in enumerate(entries):
        while stack and stack[-1][0] >= e.level:
            stack.pop()
        parent.append(stack[-1][1] if stack else -1)
        stack.append((e.level, i))
    kids: dict[int, list[int]] = {k: [] for k in range(-1, n)}
    for i, p in enumerate(parent):
        kids[p].append(i)

    def descendants(k):                           # every item is open: all are visible
        return sum(1 + descendants(c) for c in kids[k])

    onum = size                                   # the outline root; items follow
    num = [size + 1 + i for i in range(n)]

    def ref(k):
        return b"%d 0 R" % (onum if k == -1 else num[k])

    objs: list[tuple[int, int, bytes]] = []
    objs.append((onum, 0, b"<< /Type /Outlines /First %s /Last %s /Count %d >>" % (
        ref(kids[-1][0]), ref(kids[-1][-1]), descendants(-1))))
    for i, e in enumerate(entries):
        sib = kids[parent[i]]
        j = sib.index(i)
        pg, pgen = pages[e.page - 1]
        if e.top is None:
            dest = b"[%d %d R /Fit]" % (pg, pgen)
        else:
            dest = b"[%d %d R /XYZ null %.2f null]" % (pg, pgen, float(e.top))
        d = [b"/Title " + pdf_text(e.title), b"/Parent " + ref(parent[i]), b"/Dest " + dest]
        if j > 0:
            d.append(b"/Prev " + ref(sib[j - 1]))
        if j + 1 < len(sib):
            d.append(b"/Next " + ref(sib[j + 1]))
        if kids[i]:
            d += [b"/First " + ref(kids[i][0]), b"/Last " + ref(kids[i][-1]),
                  b"/Count %d" % descendants(i)]
        objs.append((num[i], 0, b"<< " + b" ".join(d) + b" >>"))
    objs.append((root, gen, catalog[:-2].rstrip() + b" /Outlines %d 0 R /PageMode "
                 b"/UseOutlines >>" % onum))

    out = bytearray(b"" if data.endswith((b"\n", b"\r")) else b"\n")
    offsets = {}
    for k, g, body in objs:
        offsets[k] = (len(data) + len(out), g)
        out += b"%d %d obj\n%s\nendobj\n" % (k, g, body)
    xref_at = len(data) + len(out)
    out += b"xref\n"
    ks = sorted(offsets)
    runs, r = [], [ks[0]]
    for k in ks[1:]:
        if k == r[-1] + 1:
            r.append(k)
        else:
            runs.append(r)
            r = [k]
    runs.append(r)
    for r in runs:
        out += b"%d %d\n" % (r[0], len(r))
        for k in r:
            out += b"%010d %05d n \n" % offsets[k]
    extra = b""
    for key in (rb"/Info\s+" + _REF, rb"/ID\s*\[[^\]]*\]"):
        km = re.search(key, newest)
        if km:
            extra += b" " + km.group(0)
    out += b"trailer\n<< /Size %d /Root %d %d R%s /Prev %d >>\nstartxref\n%d\n%%%%EOF\n" % (
        size + 1 + n, root, gen, extra, last_xref, xref_at)
    return bytes(out)
