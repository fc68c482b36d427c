"""Worst-on-worst deterministic reference: every dispersion at its limit, adverse per load.

S66 (seed 000) Sec. 4.5.1 and 4.5.3 recommend checking a statistical loads analysis against
the deterministic combination of the dispersions: "worst-case" conditions obtained by
setting each input at its tolerance limit in the direction that increases the load and
adding them. This module builds that reference from the campaign's own marginals, runs it
through the event unchanged (a plan of given uniforms, :func:`mcloads.inputs.sampling.fixed_plan`),
and tabulates it per interface item and side against the statistical design value.

Limits and candidates, per sampled parameter (``spec.parameters``; constants are skipped):

* continuous marginal: the quantiles ``1 - P`` and ``P`` (``P`` = the campaign's design
  probability, 0.99865 by default: the 3-sigma limits of a normal);
* cyclic angle (a uniform spanning one turn, e.g. misalignment azimuth, wind direction):
  :data:`DIRECTIONS` equally spaced directions;
* choice (e.g. which buildup curve an engine draws): every choice; the choices of all
  choice parameters jointly (every combination) when there are at most
  :data:`MAX_JOINT` combinations, since a pairing (equal or different booster curves) is
  itself a driver. A choice among more than :data:`MAX_CHOICES` records (a database of
  wind soundings) has no limits: the reference is then not built (the table is empty and
  its metadata says why), rather than built with the main dispersion held at one record.

Nominal: the median (``u = 0.5``) of every continuous or cyclic parameter and the most
probable choice. Stage 1 runs the nominal case and one case per candidate (the others
nominal). Stage 2, per interface item and side (``max``: largest maximum over the cases;
``min``: smallest minimum): each parameter (or the joint choice group) takes its most
adverse candidate for that item and side, or stays nominal when none is adverse, and the
combined case runs. Identical combinations run once. Two numbers per item and side:

* ``worst``: the combined case's extreme (the loads of an inputs set the structure could
  see, all limits at once);
* ``superposed``: nominal + the sum of the one-at-a-time adverse increments (S66 4.5.3's
  "adding"), exact for a linear response and an upper estimate otherwise.

Rank correlations between inputs are not applied (each input at its own limit); the
combination is independent of the seed. ``mcloads run`` writes ``DIR/worst_case.parquet``
(reused while the config hash is unchanged) and the report compares it with the design
values.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from mcloads.inputs.distributions import Choice, Constant, Uniform
from mcloads.inputs.sampling import fixed_plan

from .memory import memory_batch_size
from .rerun import distinct_totals, interface_sides

DIRECTIONS = 16
"""Directions tried for a cyclic angle (every 22.5 degrees)."""
MAX_CHOICES = 64
"""A choice parameter with more choices than this stays at its nominal choice."""
MAX_JOINT = 64
"""Choice parameters are combined jointly when their product of choices is at most this."""
CHUNK = 16
"""Cases per run_batch call (fewer where a batch would not fit: :func:`memory_batch_size`)."""
COLUMNS = (("item", object), ("label", object), ("unit", object), ("side", object),
           ("nominal", float), ("oat_worst", float), ("combined", float),
           ("combined_case", "int64"), ("worst", float), ("worst_case", "int64"),
           ("superposed", float), ("n_adverse", "int64"), ("settings", object))
"""Columns of ``worst_case.parquet``: the item, its label and unit, the side (``max`` /
``min``); the extreme of the nominal case, of the most adverse one-at-a-time case
(``oat_worst``), of the item's combined case (``combined``, deterministic case id
``combined_case``), the most adverse over every deterministic case run (``worst``, case
``worst_case``), the superposed estimate; the number of parameters the combined case moves
from nominal and their settings (``settings``: ``name=limit`` joined by ``; ``; every case's
settings are in the ``cases`` metadata)."""


@dataclass(frozen=True)
class Factor:
    """One set of candidate settings: a parameter (or the joint choice group).

    ``names``: parameter paths; ``candidates``: uniform rows (len(names) each);
    ``labels``: the setting each candidate stands for (``"P99.865"``, ``"135 deg"``, a
    choice name)."""

    names: tuple
    candidates: tuple
    labels: tuple


def is_cyclic(dist) -> bool:
    """A uniform spanning one full turn of an angle (its unit ``rad`` or ``deg``)."""
    if not isinstance(dist, Uniform) or dist.unit not in ("rad", "deg"):
        return False
    turn = 2 * np.pi if dist.unit == "rad" else 360.0
    return bool(np.isclose(dist.upper - dist.lower, turn, rtol=1e-9))


def choice_u(dist: Choice, k: int) -> float:
    """The uniform that draws choice ``k`` (the middle of its cumulative interval)."""
    cum = np.concatenate([[0.0], np.cumsum(dist.probabilities)])
    cum[-1] = 1.0
    return float(0.5 * (cum[k] + cum[k + 1]))


def nominal_u(dist) -> float:
    if isinstance(dist, Choice):
        return choice_u(dist, int(np.argmax(dist.probabilities)))
    return 0.5


def _pct(p: float) -> str:
    return f"P{100 * p:.6g}"


def _value(dist, u: float) -> str:
    """The value at quantile ``u`` with its unit (angles in degrees)."""
    x = float(dist.ppf(np.array([u]))[0])
    if dist.unit == "rad":
        return f"{np.degrees(x):.4g} deg"
    return f"{x:.4g}" + ("" if dist.unit in ("-", "") else f" {dist.unit}")


def factors(params: dict, probability: float) -> tuple[list, list]:
    """The candidate sets (:class:`Factor`) of ``params`` and the names held nominal
    with the reason (``[(name, reason)]``)."""
    out, held = [], []
    choices = []
    for name in sorted(params):
        d = params[name]
        if isinstance(d, Constant):
            continue
        if isinstance(d, Choice):
            if len(d.choices) > MAX_CHOICES:
                held.append((name, f"{len(d.choices)} choices (more than {MAX_CHOICES})"))
            else:
                choices.append(name)
            continue
        if is_cyclic(d):
            k = np.arange(DIRECTIONS)
            u = k / DIRECTIONS
            ang = d.lower + (d.upper - d.lower) * u
            deg = np.degrees(ang) if d.unit == "rad" else ang
            out.append(Factor((name,), tuple((float(x),) for x in u),
                              tuple(f"{x:.4g} deg" for x in deg)))
            continue
        lims = (1.0 - probability, probability)
        out.append(Factor((name,), tuple((u,) for u in lims),
                          tuple(f"{_pct(u)} ({_value(d, u)})" for u in lims)))
    if choices:
        sizes = [len(params[n].choices) for n in choices]
        if len(choices) > 1 and int(np.prod(sizes)) <= MAX_JOINT:
            grid = np.array(np.meshgrid(*[np.arange(s) for s in sizes], indexing="ij"))
            combos = grid.reshape(len(choices), -1).T
            out.append(Factor(tuple(choices), tuple(
                tuple(choice_u(params[n], int(k)) for n, k in zip(choices, row)) for row in combos),
                tuple("/".join(str(params[n].choices[int(k)]) for n, k in zip(choices, row))
                      for row in combos)))
        else:
            for n in choices:
                d = params[n]
                out.append(Factor((n,), tuple((choice_u(d, k),) for k in range(len(d.choices))),
                                  tuple(str(c) for c in d.choices)))
    return out, held


def _run(context, uniforms: np.ndarray) -> pd.DataFrame:
    """Extrema of the cases given by rows of ``uniforms`` (case id = row)."""
    ctx = replace(context, spec=replace(context.spec, plan=fixed_plan(uniforms)))
    n = uniforms.shape[0]
    chunk = memory_batch_size(context, CHUNK, 1)[0]  # a Nastran-size case: ~0.7 GB
    parts = [ctx.run_batch(list(range(i, min(i + chunk, n)))).extrema for i in range(0, n, chunk)]
    return pd.concat(parts, ignore_index=True)  # a failed case has no rows: NaN below


def chosen_items(items: pd.DataFrame) -> pd.DataFrame:
    """The interface items, whole loads only (no quasi-static/dynamic parts, no
    directional ``:dirNNN`` peaks); every whole item when the event has no interface."""
    whole = distinct_totals(items)
    it = whole[whole["interface"].astype(str) != ""] if "interface" in whole.columns else whole[:0]
    return it if len(it) else whole


def worst_case_table(context, probability: float) -> tuple[pd.DataFrame, dict]:
    """Run the worst-on-worst reference on ``context`` (a campaign batch context).

    Returns ``(table, metadata)``: the table has :data:`COLUMNS`; the metadata lists the
    factors (names, candidates), the held parameters, the probability, and every
    deterministic case's settings (``cases``: case id -> ``name=limit`` list; ids 0 ..
    ``stage1_cases - 1`` are the nominal (0) and one-at-a-time cases, the rest combined).
    """
    params = context.spec.parameters
    names = sorted(params)
    col = {n: j for j, n in enumerate(names)}
    facs, held = factors(params, probability)
    if held:  # e.g. a sounding database: its records are not limits of a dispersion
        reason = "; ".join(f"{n}: {r}" for n, r in held)
        return empty_table(), {"probability": probability, "directions": DIRECTIONS,
                               "factors": [], "held": [{"name": n, "reason": r} for n, r in held],
                               "stage1_cases": 0, "combined_cases": 0, "cases": {},
                               "not_built": f"an input without limits ({reason}): the "
                                            "deterministic combination would hold it at "
                                            "one record"}
    nominal = np.array([nominal_u(params[n]) for n in names])
    rows, owner, labels = [nominal], [(-1, -1)], [["nominal"]]
    for f_i, f in enumerate(facs):
        for c_i, cand in enumerate(f.candidates):
            u = nominal.copy()
            for n, x in zip(f.names, cand):
                u[col[n]] = x
            rows.append(u)
            owner.append((f_i, c_i))
            labels.append([f"{'/'.join(f.names)}={f.labels[c_i]}"])
    n1 = len(rows)
    ext1 = _run(context, np.array(rows))
    mx1 = ext1.pivot(index="item", columns="case_id", values="max")
    mn1 = ext1.pivot(index="item", columns="case_id", values="min")
    items = chosen_items(context.items).drop_duplicates("item")
    items = items[items["item"].isin(mx1.index)]
    owner = np.array(owner)

    keys, picks = {}, []
    for _, it in items.iterrows():
        for side in interface_sides(it["item"]):  # the interface table's sides
            sign = 1.0 if side == "max" else -1.0
            vals = sign * (mx1 if side == "max" else mn1).loc[it["item"]].reindex(
                range(n1)).to_numpy(float)
            u, inc, chosen = nominal.copy(), 0.0, []
            for f_i, f in enumerate(facs):
                idx = np.flatnonzero(owner[:, 0] == f_i)
                v = vals[idx]
                if not np.isfinite(v).any() or np.nanmax(v) <= vals[0]:
                    continue  # no candidate more adverse than nominal: stays nominal
                k = int(np.nanargmax(v))
                inc += v[k] - vals[0]
                for n, x in zip(f.names, f.candidates[owner[idx[k], 1]]):
                    u[col[n]] = x
                chosen.append(labels[idx[k]][0])
            key = u.tobytes()
            if key not in keys:
                keys[key] = len(rows)
                rows.append(u)
                labels.append(chosen or ["nominal"])
            picks.append((it, side, keys[key], inc, len(chosen), vals))
    ext2 = _run(context, np.array(rows[n1:])) if len(rows) > n1 else ext1[:0]
    ext2 = ext2.assign(case_id=ext2["case_id"] + n1)
    ext = pd.concat([ext1, ext2], ignore_index=True)
    mx = ext.pivot(index="item", columns="case_id", values="max")
    mn = ext.pivot(index="item", columns="case_id", values="min")
    out = []
    for it, side, j, inc, n_adv, vals in picks:
        sign = 1.0 if side == "max" else -1.0
        every = sign * (mx if side == "max" else mn).loc[it["item"]]
        comb = float(every.get(j, np.nan))
        k = every.idxmax() if every.notna().any() else j
        out.append({"item": it["item"], "label": str(it.get("label", "")),
                    "unit": str(it.get("unit", "")), "side": side,
                    "nominal": sign * vals[0], "oat_worst": sign * float(np.nanmax(vals)),
                    "combined": sign * comb, "combined_case": int(j),
                    "worst": sign * float(every.max()), "worst_case": int(k),
                    "superposed": sign * (vals[0] + inc), "n_adverse": n_adv,
                    "settings": "; ".join(labels[j])})
    table = pd.DataFrame(out, columns=[c for c, _ in COLUMNS]) if out else empty_table()
    for c, t in COLUMNS:
        table[c] = table[c].astype(t)
    meta = {"probability": probability, "directions": DIRECTIONS,
            "factors": [{"names": list(f.names), "candidates": list(f.labels)} for f in facs],
            "held": [{"name": n, "reason": r} for n, r in held],
            "stage1_cases": n1, "combined_cases": len(rows) - n1,
            "cases": {str(j): s for j, s in enumerate(labels)}}
    return table, meta


def empty_table() -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=t) for c, t in COLUMNS})


def summary_line(table: pd.DataFrame, meta: dict, statistics: pd.DataFrame | None = None) -> str:
    """One CLI line: how many deterministic cases ran, and the range of the statistical
    design excursions as fractions of the worst-on-worst ones (:func:`compare`)."""
    if meta.get("not_built"):
        return f"mcloads: worst-on-worst reference: not built: {meta['not_built']}"
    head = (f"mcloads: worst-on-worst reference: {meta.get('stage1_cases', 0)} one-at-a-time + "
            f"{meta.get('combined_cases', 0)} combined cases")
    cmp = compare(table, statistics)
    if cmp is None or not np.isfinite(cmp["ratio"]).any():
        return head
    ok = cmp[np.isfinite(cmp["ratio"])]
    lo, hi = ok.loc[ok["ratio"].idxmin()], ok.loc[ok["ratio"].idxmax()]
    return (f"{head}; statistical design excursion / worst-on-worst excursion (from nominal) "
            f"{lo['ratio']:.2f} ({lo['item']} {lo['side']}) to {hi['ratio']:.2f} "
            f"({hi['item']} {hi['side']})")


def compare(table: pd.DataFrame, statistics: pd.DataFrame | None) -> pd.DataFrame | None:
    """The table joined with the statistical design value and observed extreme per item
    and side: columns ``design``, ``observed`` and ``ratio`` = (design - nominal) /
    (worst - nominal), the design value's excursion from the nominal case as a fraction of
    the worst-on-worst one (1: the statistical value reaches the deterministic worst; NaN
    when the worst does not move from nominal, the item has no design value, or its value
    is flagged ``beyond-10x``: not a design value)."""
    if statistics is None or not len(table):
        return None
    st = statistics.drop_duplicates("item").set_index("item")
    rows = []
    for _, r in table.iterrows():
        if r["item"] not in st.index:
            continue
        s = st.loc[r["item"]]
        design = float(pd.to_numeric(s.get(f"design_{r['side']}"), errors="coerce"))
        observed = float(pd.to_numeric(s.get(r["side"]), errors="coerce"))
        flag = str(s.get(f"design_flag_{r['side']}", "") or "")
        span = r["worst"] - r["nominal"]
        scale = max(abs(r["worst"]), abs(r["nominal"]))
        ratio = ((design - r["nominal"]) / span
                 if abs(span) > 1e-9 * scale and "beyond-10x" not in flag else np.nan)
        rows.append({**r.to_dict(), "design": design, "observed": observed, "ratio": ratio})
    return pd.DataFrame(rows) if rows else None


def stored_worst_case(out_dir, cfg=None) -> tuple | None:
    """``(table, metadata)`` of ``DIR/worst_case.parquet`` when it was written for the
    campaign's config hash (``cfg``: its :func:`~mcloads.campaign.rerun.load_campaign_config`,
    loaded when not given) and this :data:`VERSION`; None when it must be (re)built."""
    from pathlib import Path

    from .rerun import load_campaign_config
    from .store import FILES, read_metadata

    out_dir = Path(out_dir)
    cfg = cfg if cfg is not None else load_campaign_config(out_dir)
    path = out_dir / FILES["worst_case"]
    if not path.exists():
        return None
    try:
        meta = read_metadata(path)
    except (OSError, ValueError):
        return None
    if meta.get("config_hash") == cfg.config_hash and meta.get("version") == VERSION:
        return pd.read_parquet(path), meta
    return None


def write_worst_case(out_dir) -> tuple:
    """Compute (or reuse) ``DIR/worst_case.parquet`` for the campaign recorded in ``DIR``.

    Reused when it was written for the same config hash (:func:`stored_worst_case`).
    The cases run with one OpenBLAS thread (:func:`mcloads.models.blas.blas_threads`), as
    a campaign's batches do: the table's bits do not depend on the caller's threads.
    Returns ``(table, metadata)``.
    """
    from pathlib import Path

    from mcloads.models.blas import blas_threads

    from .rerun import load_campaign_config
    from .runner import build_campaign_context
    from .store import FILES, write_table

    out_dir = Path(out_dir)
    cfg = load_campaign_config(out_dir)
    stored = stored_worst_case(out_dir, cfg)
    if stored is not None:
        return stored
    with blas_threads(1):  # numpy's and scipy's OpenBLAS are loaded by now (the imports above)
        table, meta = worst_case_table(build_campaign_context(cfg), cfg.statistics.probability)
    meta = {**meta, "config_hash": cfg.config_hash, "version": VERSION}
    write_table(table, out_dir / FILES["worst_case"], meta)
    return table, meta


class WorstCaseProcess:
    """:func:`write_worst_case` of ``out_dir`` in a spawned process, started at once, so
    that the reference runs beside the campaign statistics (``mcloads stats`` / the end of
    ``mcloads run``).

    :meth:`result` waits and returns ``(table, metadata)`` or raises the child's exception
    (the same type, arguments and attributes: an :class:`~mcloads.models.errors.InputError`
    stays one, with its message; the child's traceback is its ``__cause__``). A child that
    dies without an answer (killed, out of memory) gives None: the caller runs
    :func:`write_worst_case` itself. :meth:`close` stops a child still running (the caller
    failed or was interrupted). The child runs with one BLAS thread and the local Dask
    workers' malloc settings (:func:`~mcloads.campaign.dispatch.worker_environ`) and
    ignores Ctrl-C (the parent stops it).
    """

    def __init__(self, out_dir):
        import multiprocessing
        import signal
        import threading

        from .dispatch import environment, worker_environ

        ctx = multiprocessing.get_context("spawn")
        self._conn, child_conn = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_worst_case_child, args=(str(out_dir), child_conn),
                                 name="mcloads-worst-case", daemon=True)
        main = threading.current_thread() is threading.main_thread()
        sigint = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None  # inherited
        try:
            with environment(worker_environ()):
                self._proc.start()
        finally:
            if main:
                signal.signal(signal.SIGINT, sigint)
            child_conn.close()

    def result(self) -> tuple | None:
        try:
            ok, payload = self._conn.recv()
        except (EOFError, OSError):
            self.close()
            return None
        self.close()
        if ok:
            return payload
        cls, args, state, text = payload
        exc = cls.__new__(cls, *args)
        exc.__dict__.update(state)
        raise exc from _RemoteTraceback(text)

    def close(self) -> None:
        if self._proc.is_alive():
            self._proc.terminate()
        self._proc.join()
        self._conn.close()


class _RemoteTraceback(Exception):
    """The traceback of an exception raised in :class:`WorstCaseProcess`'s child."""

    def __str__(self) -> str:
        return "\n" + self.args[0]


def _worst_case_child(out_dir: str, conn) -> None:
    """:class:`WorstCaseProcess`'s target: send ``(True, (table, meta))`` or ``(False,
    (type, args, __dict__, traceback text))``; rebuilt without calling ``__init__`` (an
    :class:`~mcloads.models.errors.InputError`'s arguments are not its ``args``)."""
    import pickle
    import traceback

    try:
        out = (True, write_worst_case(out_dir))
    except BaseException as exc:  # noqa: B902 -- every failure goes to the parent
        text = traceback.format_exc()
        payload = (type(exc), exc.args, dict(exc.__dict__), text)
        try:
            pickle.dumps(payload)
        except Exception:  # an unpicklable argument: its text only
            payload = (RuntimeError, (f"{type(exc).__name__}: {exc}",), {}, text)
        out = (False, payload)
    conn.send(out)
    conn.close()


VERSION = 3
"""Bumped when the construction changes (a stored table of another version is rebuilt)."""
