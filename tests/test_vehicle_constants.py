"""No vehicle-specific constant in product code: the embedded vehicle lives in its folder.

Issue 13: a second vehicle must not silently inherit the first one's node ids, item names,
damping table or thrust levels. Scans the source (not docstrings or comments) of the four
packages, except the vehicle folders of the library, for string literals that name nodes,
elements or items (``"70"``, ``"21-22"``, ``"MR_70-71"``), collections of node ids, and
imports of a vehicle module.
"""

import ast
import re
from pathlib import Path

import pytest

import mcloads.campaign
import mcloads.inputs
import mcloads.models
import mcloads.reports

PACKAGES = (mcloads.models, mcloads.inputs, mcloads.campaign, mcloads.reports)
LIBRARY = Path(mcloads.models.__file__).parent / "library"
NODE_ID = re.compile(r"^\d{2,3}$")          # "12", "70", "101" ("0"/"1" are units, flags)
ELEMENT = re.compile(r"^\d+-\d+$")          # "21-22"
ITEM = re.compile(r"^(V|M|P|A|D|F|MR|N)_\d")  # "M_21-22_at21", "A_101", "MR_70-71"


def _product_files():
    for pkg in PACKAGES:
        root = Path(pkg.__file__).parent
        for f in sorted(root.rglob("*.py")):
            if LIBRARY in f.parents and f.parent != LIBRARY:
                continue  # a vehicle folder's own (documented) generator scripts
            if "data" in f.relative_to(root).parts:
                continue  # data-generation scripts next to shipped data
            yield f


def _docstring_nodes(tree):
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = getattr(node, "body", [])
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant):
            out.add(id(node.value))  # bare string statements (attribute docs)
    return out


def _violations(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    docs = _docstring_nodes(tree)
    bad = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            names = [a.name for a in node.names] + [getattr(node, "module", None) or ""]
            if any("atlas_centaur" in n for n in names):
                bad.append(f"{path.name}:{node.lineno}: imports a vehicle module")
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs:
            v = node.value
            if NODE_ID.match(v) or ELEMENT.match(v) or ITEM.match(v):
                bad.append(f"{path.name}:{node.lineno}: literal {v!r}")
    return bad


def test_no_vehicle_constants_in_product_code():
    bad = [v for f in _product_files() for v in _violations(f)]
    assert not bad, "\n".join(bad)


@pytest.mark.parametrize("text, n_bad", [
    ('x = t.get("node", "70")', 1), ('NODES = ("1", "22", "23")', 2),
    ('ITEM = "MR_70-71"', 1), ('def f():\n    """Like "M_21-22_at21"."""\n    return 1', 0),
    ('units = {"1": 1.0}', 0)])
def test_the_scan_finds_what_it_should(tmp_path, text, n_bad):
    f = tmp_path / "m.py"
    f.write_text(text)
    assert len(_violations(f)) == n_bad
