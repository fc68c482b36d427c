"""Number and label formats shared by the HTML and PDF reports.

One rule everywhere: 4 significant digits; thousands separators for
1e-4 <= |x| < 1e9, engineering notation (exponent a multiple of 3) outside that range.
Times: rows of unit "s" in the inputs table (and input histogram axes) whose values are
all below 1 s are shown in ms (``figures.time_scale``); see docs/report.md.
"""

from __future__ import annotations

import math

QUANTITY_LABELS = {
    "shear": "Shear",
    "moment": "Bending moment",
    "axial": "Axial force",
    "spring_force": "Spring force",
    "spring_moment": "Spring moment",
    "acceleration": "Acceleration",
    "displacement": "Displacement",
}
QUANTITY_ORDER = ["axial", "shear", "moment", "spring_force", "spring_moment",
                  "acceleration", "displacement"]


def num(x, sig: int = 4, plain: bool = False) -> str:
    """``x`` with ``sig`` significant digits (see the module docstring); '—' for NaN.

    ``plain``: small values (below 1e-4) as plain decimals too (``0.00008230``), for a
    column (event times) whose other rows are plain decimals."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return "—" if x is None else str(x)
    if math.isnan(v):
        return "—"
    if math.isinf(v):
        return "∞" if v > 0 else "−∞"
    if v == 0:
        return "0"
    r = float(f"{v:.{sig}g}")
    a = abs(r)
    e = math.floor(math.log10(a))
    if 1e-4 <= a < 1e9 or (plain and a < 1e-4):
        return f"{r:,.{max(sig - 1 - e, 0)}f}"
    e3 = 3 * (e // 3)
    return f"{r / 10 ** e3:.{max(sig - 1 - (e - e3), 0)}f}e{e3:+03d}"


def integer(x) -> str:
    try:
        return f"{int(x):,}"
    except (TypeError, ValueError):
        return "—"


def unit_label(unit: str | None) -> str:
    """``'[lbf]'``; dimensionless '-' or empty -> '[-]'."""
    u = (unit or "").strip()
    return f"[{u}]" if u else "[-]"


def quantity_label(q: str) -> str:
    return QUANTITY_LABELS.get(q, str(q).replace("_", " ").capitalize())


def ordered_quantities(qs) -> list[str]:
    qs = list(dict.fromkeys(qs))
    return [q for q in QUANTITY_ORDER if q in qs] + sorted(q for q in qs
                                                           if q not in QUANTITY_ORDER)
