"""The case manifest: every sampled parameter of every case, as one Parquet table.

Columns: ``case_id`` plus one column per parameter path (sorted), values in the campaign
unit system. Units travel in the Parquet schema metadata (key ``b"mcloads.units"``, a JSON
object column -> unit label) and in each field's metadata (key ``b"unit"``).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

UNITS_KEY = b"mcloads.units"
DECLARED_KEY = b"mcloads.declared"
"""Schema metadata key of the declared distributions (see :func:`declared_distributions`)."""


def declared_distributions(params: dict, n_points: int = 101) -> dict:
    """What each parameter was declared to follow, for reports (JSON-able).

    Per parameter path: ``{"dist": class name, "kind": "continuous", "x": [...],
    "pdf": [...]}`` (the declared density on a grid between its 0.1 % and 99.9 %
    quantiles, in campaign units), ``{"kind": "choice", "choices": [...],
    "probabilities": [...]}`` or ``{"kind": "constant", "value": v}``.
    """
    import numpy as np

    out = {}
    for name, d in params.items():
        kind = type(d).__name__
        if hasattr(d, "choices"):
            out[name] = {"dist": kind, "kind": "choice",
                         "choices": [c if isinstance(c, str) else float(c) for c in d.choices],
                         "probabilities": [float(p) for p in d.probabilities]}
        elif hasattr(d, "value"):
            value = d.value if isinstance(d.value, str) else float(d.value)  # a curve name
            out[name] = {"dist": kind, "kind": "constant", "value": value}
        else:
            dist = d.scipy_dist()
            lo, hi = dist.ppf(1e-3), dist.ppf(1 - 1e-3)
            x = np.linspace(lo, hi, n_points)
            out[name] = {"dist": kind, "kind": "continuous", "x": x.tolist(),
                         "pdf": dist.pdf(x).tolist()}
    return out


def manifest_units(params: dict) -> dict:
    """Unit label per parameter path, from the distributions' ``unit`` (``case_id``: ``"-"``)."""
    return {"case_id": "-", **{name: getattr(d, "unit", "-") for name, d in params.items()}}


def write_manifest(df: pd.DataFrame, path, units: dict, declared: dict | None = None) -> Path:
    """Write the manifest atomically (temporary file + ``os.replace``) as Parquet.

    Parameters
    ----------
    df : pandas.DataFrame
        ``case_id`` plus one column per parameter.
    path : str or Path
        Target file.
    units : dict
        Column -> unit label; every column must have one.
    declared : dict, optional
        :func:`declared_distributions` of the parameters, stored under ``mcloads.declared``.

    Returns
    -------
    Path
    """
    missing = [c for c in df.columns if c not in units]
    if missing:
        raise ValueError(f"write_manifest: no unit for columns {missing}")
    table = pa.Table.from_pandas(df, preserve_index=False)
    fields = [f.with_metadata({b"unit": str(units[f.name]).encode()}) for f in table.schema]
    meta = dict(table.schema.metadata or {})
    meta[UNITS_KEY] = json.dumps({c: str(units[c]) for c in df.columns}).encode()
    if declared is not None:
        meta[DECLARED_KEY] = json.dumps(declared).encode()
    table = table.cast(pa.schema(fields, metadata=meta))
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        pq.write_table(table, tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def read_manifest(path) -> tuple[pd.DataFrame, dict]:
    """Read a manifest: ``(DataFrame, units dict)``."""
    table = pq.read_table(path)
    raw = (table.schema.metadata or {}).get(UNITS_KEY)
    units = json.loads(raw) if raw else {f.name: (f.metadata or {}).get(b"unit", b"").decode()
                                         for f in table.schema}
    return table.to_pandas(), units
