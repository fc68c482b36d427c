"""``build_report(out_dir)``: the campaign load report, HTML and PDF, from DIR's files.

The report summarises (top-N items per quantity, envelopes along station, a few
governing items); it never draws one plot per item, so its cost is nearly independent of
the number of items (see ``benchmarks/bench_report.py``).
"""

from __future__ import annotations

import datetime as _dt
import os
import re
from pathlib import Path

import numpy as np
import pandas as pd

from . import figures as F
from . import interfaces as I
from .atomic import write_atomic
from .data import FILES, CampaignData, load_campaign
from .document import Document, Para
from .fmt import integer, num, ordered_quantities, quantity_label, unit_label
from .html import render_html
from .loadsets import concurrent_rows, write_concurrent_csv
from .pdf import render_pdf

TOP_N = 8              # items per quantity in the tables
GOVERNING_PER_Q = 3    # items per quantity in the governing-case table
PLOTTED_PER_Q = 1      # governing items per quantity with histories / statistics plots
MAX_ELLIPSES = 6


def _fig(doc, sec, fig, caption, html, pdf):
    if fig is None:
        sec.blocks.append(Para(f"(figure not available: {caption})", "note"))
        return
    if not doc.draw_figures:  # a text-only report (build_report(figures=False))
        F.discard(fig)
        sec.blocks.append(Para(f"(figure omitted in this text-only report: {caption})", "note"))
        return
    block = doc.figure(sec, caption, None, None)
    if doc.drawer is not None:  # drawn beside the build (two cores), complete at its end
        doc.drawer.submit(block, fig)
    else:
        block.png, block.rgba = F.render(fig, html, pdf)


def _design_text(design: str, p=0.99865, c=0.90) -> str:
    """What the statistics' ``design`` setting means, for the report's reader (``p``, ``c``:
    the campaign's probability and confidence, which set the order-statistic N)."""
    n_os = order_statistic_cases(float(p), float(c))
    pc = f"P{100 * float(p):.10g}/{100 * float(c):.10g}"
    return {"auto": f"the design rule: order-statistic bound where N allows it ({integer(n_os)} "
                    f"cases at {pc}); from 100 cases the larger of the GEV pivot bound at the "
                    "fitted shape and the normal tolerance bound; below 100 cases the normal "
                    "tolerance bound (small-n); never less extreme than the observed extreme",
            "normal": "normal tolerance bound", "lognormal": "lognormal tolerance bound",
            "order-statistic": "order-statistic bound",
            "fit": "chosen fit's P-quantile (no confidence)",
            "fit-tolerance": "chosen fit family's P/C tolerance bound"}.get(design, str(design))


METHOD_TEXT = {
    # design_method_* value -> short text for tables (any other string is shown as is)
    "normal": "normal tolerance",
    "lognormal": "lognormal tolerance",
    "order-statistic": "order statistic",
    "gumbel-tolerance": "Gumbel tolerance",
    "gev-pivot": "GEV tolerance (pivot at fitted shape)",
    "weibull-pivot": "Weibull tolerance (pivot at fitted shape)",
    "fit": "fit P-quantile (no confidence)",
}


def method_text(m) -> str:
    """The design-bound method (statistics.parquet ``design_method_*``) for the reader."""
    if m is None or (isinstance(m, float) and not np.isfinite(m)):
        return "—"
    m = str(m).strip()
    if not m or m.lower() in ("nan", "none"):
        return "—"
    return METHOD_TEXT.get(m, m)


def _method_of(row, side: str) -> str:
    """Method of the design bound on ``side``; '—' without a bound."""
    if not np.isfinite(_f(row.get(f"design_{side}"))):
        return "—"
    m = method_text(row.get(f"design_method_{side}"))
    return m if m != "—" else "not recorded"


def _f(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


_EXP_NUM = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?[eE][-+]?\d+(?![\w.])")
_LONG_NUM = re.compile(r"(?<![\w.=/])[-+]?\d{4,}(?:\.\d+)?(?![\w.])|"
                       r"(?<![\w.=/])[-+]?\d+\.\d{5,}(?![\w.])")


def fmt_warning(text) -> str:
    """A statistics warning in the report's number format (``4.309e+04`` -> ``43,090``)
    and words for internal names (``os_bound is NaN`` -> order-statistic bound not
    available). Probabilities like ``P = 0.99865`` keep their digits."""
    t = str(text or "")
    t = re.sub(r"os_bound is NaN", "order-statistic bound not available", t)
    t = re.sub(r"\bos_bound\b", "order-statistic bound", t)
    t = _EXP_NUM.sub(lambda m: num(float(m.group(0))), t)

    def _long(m):
        before = t[max(0, m.start() - 4):m.start()]
        if re.search(r"P\s*=?\s*$|C\s*$|P$", before):
            return m.group(0)
        return num(float(m.group(0)))
    return _LONG_NUM.sub(_long, t)


_WARN_KINDS = [
    (re.compile(r"cases lie past the design bound"),
     "cases past the design bound (the bound's model underestimates the tail)"),
    (re.compile(r"(\w+) ML (?:fit )?did not converge"), "{0} fit: ML did not converge"),
    (re.compile(r"(\w+) shape at its bound"), "{0} fit: shape parameter at its bound"),
    (re.compile(r"the (\w+) P[\d.]+ quantile lies > ([\d.]+)x the observed excursion"),
     "{0} P-quantile beyond {1}x the observed excursion from the mean (not reported)"),
    (re.compile(r"zero variance over \d+ cases"), "zero variance (a constant item)"),
    (re.compile(r"resultant design value raised .* of its component"),
     "resultant design value raised to a component's design value"),
    (re.compile(r"design value \S+ lies \S+ x the observed"),
     "design value beyond 10x the observed extreme (flagged)"),
    (re.compile(r"the ([\w -]+?) bound \S+ is less extreme than the"),
     "{0} bound less extreme than the observed extreme (the observed extreme is reported)"),
    (re.compile(r"GEV fit \(xi = \S+\) is too heavy-tailed"),
     "GEV fit too heavy-tailed (normal tolerance bound used)"),
    (re.compile(r"N=\d+ < (\d+); small-n rule"), "small-n rule (N < {0})"),
    (re.compile(r"N=\d+ < 3 valid cases"), "fewer than 3 valid cases (the observed extreme is "
                                          "reported)"),
    (re.compile(r"N=\d+ < (\d+); bootstrap"), "N < {0}: bootstrap intervals unreliable"),
    (re.compile(r"N=\d+ < (\d+); (.*) relies heavily on the normal assumption"),
     "N < {0}: the {1} relies heavily on the normal assumption"),
    (re.compile(r"missing \(NaN\) case"), "missing (NaN) cases ignored"),
    (re.compile(r"valid case\(s\); std/skewness"), "too few cases for std/skewness"),
    (re.compile(r"values <= 0; lognormal"), "values <= 0: 2-parameter lognormal not fitted"),
]


def warning_kind(part: str) -> str:
    """The kind of one item warning ('max: 9 of 200 cases lie past ...' -> a label); a
    warning of no known kind is its own kind, its numbers in the report's format."""
    body = re.sub(r"^(max|min):\s*", "", str(part).strip())
    body = re.sub(r"^item \d+:\s*", "", body)
    for rx, label in _WARN_KINDS:
        m = rx.search(body)
        if m:
            return label.format(*m.groups())
    return fmt_warning(body)


def short_warning(part: str) -> str:
    """One item warning in a few words for a table cell; numbers kept whole."""
    body = re.sub(r"^(max|min):\s*", "", str(part).strip())
    m = re.search(r"(\d+) of (\d+) cases lie past the design bound \(([^)]*)\) ([-+\d.,e]+), "
                  r"more than the (\d+) chance allows", body)
    if m:
        k, n, meth, b, allow = m.groups()
        return (f"{k} of {n} cases past the {meth} bound {fmt_warning(b).rstrip(',')} "
                f"(chance allows {allow})")
    m = re.search(r"(\w+) ML did not converge", body)
    if m:
        return f"{m.group(1)} fit not converged"
    m = re.search(r"(\w+) shape at its bound (\w+ = [-+\d.e]+)", body)
    if m:
        return f"{m.group(1)} shape at bound {m.group(2)}"
    return fmt_warning(body)


def item_warnings(row, side: str | None = None) -> list[str]:
    """The ``;``-separated item warnings of a statistics row (of one side, if given)."""
    parts = [w.strip() for w in str(row.get("warnings") or "").split("; ") if w.strip()]
    if side is not None:
        parts = [w for w in parts if w.startswith(side + ":")]
    return parts


def _flags(row, side: str, illus: dict) -> str:
    """'illustrative model; 2 warnings' for a table row ('' when none)."""
    out = []
    if illus and str(row.get("axis") or "") in illus:
        out.append("ILLUSTRATIVE model")
    n = len(item_warnings(row, side))
    if n:
        out.append(f"{n} warning{'s' if n > 1 else ''}")
    return "; ".join(out)


def _illus_note(data: CampaignData, items: pd.DataFrame) -> str:
    """A caption sentence when some of ``items`` come from an ILLUSTRATIVE model."""
    illus = data.illustrative_axes()
    if not illus or "axis" not in items.columns or not len(items):
        return ""
    axes = sorted(set(items["axis"].dropna().astype(str)) & set(illus))
    if not axes:
        return ""
    return (f" Items of the {' and '.join(axes)} axis come from an ILLUSTRATIVE model "
            "(not from the report, not validated; see Section 'Provenance', unvalidated "
            "inputs).")


def _top(summary: pd.DataFrame, q: str, n: int) -> pd.DataFrame:
    s = summary[summary["quantity"] == q]
    return s.sort_values("magnitude", ascending=False, kind="mergesort").head(n)


def _totals(summary: pd.DataFrame) -> pd.DataFrame:
    """Items whose part is 'total' (or unknown): the ps/dyn parts never govern."""
    part = summary["part"].fillna("").astype(str).replace("", "total")
    return summary[part == "total"]


def _governing(summary: pd.DataFrame, per_q: int, headline: bool = False) -> pd.DataFrame:
    """The interface items first, then the top ``per_q`` distinct 'total' internal items
    per quantity (the rule of rerun.governing_cases; see ``interfaces.governing``)."""
    return I.governing(summary, per_q, headline=headline)


def _case_of(row) -> tuple[float, float, float]:
    side = row["side"]
    return row.get(f"{side}_case", np.nan), row.get(f"t_{side}", np.nan), row.get(side, np.nan)


def _time_label(data: CampaignData) -> str:
    return data.event_label("time", "Time [s]")


def _time_origin(data: CampaignData) -> str:
    if data.steady_state():
        return ("The extrema are steady-state responses (every t_max = t_min = 0): no time "
                "of the extreme is given.")
    return data.event_label("time_origin")


# -- sections -------------------------------------------------------------------------------
def _case_counts(data: CampaignData) -> tuple[int, int]:
    """(cases done, cases failed) of the directory."""
    failed = 0 if data.failures is None else int(data.failures["case_id"].nunique())
    return len(data.case_ids_done()), failed


def _provenance(doc, data: CampaignData, summary):
    sec = doc.section("provenance", "Provenance")
    rec = data.record
    done, failed = _case_counts(data)
    st = data.statistics_meta
    versions = rec.get("versions", {}) if isinstance(rec.get("versions"), dict) else {}
    rows = [
        ("Campaign", data.name),
        ("Event", data.event),
        ("Description", data.description or "—"),
        ("Campaign date (campaign.toml written)", data.campaign_date()),
        ("Report generated", _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")),
        ("mcloads version", str(versions.get("mcloads", "unknown"))),
        ("Config hash", str(rec.get("config_hash", "unknown"))),
        ("Seed", str(rec.get("seed", data.config.get("campaign", {}).get("seed", "—")))),
        ("Cases planned", integer(rec.get("cases", data.config.get("campaign", {})
                                          .get("cases")))),
        ("Cases done", integer(done)),
        ("Cases failed", integer(failed)),
        ("Unit system", data.units or "—"),
        ("Vehicle model", _vehicle_text(data.config)),
        ("Statistics: probability / confidence",
         f"{st.get('probability', data.config.get('statistics', {}).get('probability', '—'))}"
         f" / {st.get('confidence', data.config.get('statistics', {}).get('confidence', '—'))}"
         + (f" (design bound: {_design_text(st['design'], *_pc(data))}"
            + (f"; family choice for the fit-tolerance bound: {st['rule']})" if st["design"] == "fit-tolerance"
               else ")") if "design" in st and "rule" in st else "")),
        ("Items monitored", integer(len(summary))),
        ("Config source", str(rec.get("source", "—"))),
        ("Other versions", ", ".join(f"{k} {v}" for k, v in versions.items()
                                     if k != "mcloads") or "—"),
    ]
    rows += _run_settings(data)
    rows += [("Design-bound methods used", _methods_used(summary))]
    doc.table(sec, "Campaign record (campaign.toml [mcloads], [campaign], [time], "
                   "[outputs], [model], [inputs], [release]; model/ tables; "
                   "statistics.parquet).",
              ["Field", "Value"], rows, ["l", "l"], widths=[1.45, 3])
    if data.failures is not None and len(data.failures):
        f = data.failures.head(10)
        doc.table(sec, f"Failed cases (first {len(f)} of {failed}; full list in "
                       "failures.parquet).", ["Case", "Error"],
                  [(integer(r.case_id), str(r.error)) for r in f.itertuples()], ["r", "l"],
                  widths=[1, 8])
    _unvalidated(doc, sec, data, summary)
    for n in data.notes:
        sec.blocks.append(Para(n, "note"))


def _get(cfg: dict, dotted: str, default=None):
    cur = cfg
    for k in dotted.split("."):
        if not isinstance(cur, dict) or k not in cur:
            return default
        cur = cur[k]
    return cur


def _vehicle_text(cfg: dict) -> str:
    """``[model] vehicle`` as written, with the file it resolved to when that differs."""
    given = _get(cfg, "model.vehicle")
    resolved = _get(cfg, "mcloads.resolved", {}).get("model.vehicle")
    if given is None:
        return str(resolved or "—")
    return str(given) if not resolved or resolved == given else f"{given} ({resolved})"


def _setting(cfg: dict, dotted: str):
    """A campaign setting as the file gives it, else the value the run resolved for it
    (``[mcloads] resolved`` of campaign.toml: the default), else None."""
    value = _get(cfg, dotted)
    if value is None:
        value = _get(cfg, "mcloads.resolved", {}).get(dotted)
    return value


RECOVERY_TEXT = {"acceleration": "mode acceleration", "displacement": "mode displacement",
                 "mode-acceleration": "mode acceleration",
                 "mode-displacement": "mode displacement"}


def _gm_normalisation(m) -> str:
    """How the model's shapes (and so generalised masses) are normalised, from the data."""
    sh, modes = m.shapes, m.modes
    if sh is None or not len(sh) or "generalized_mass" not in modes.columns:
        return "not determinable (no shapes)"
    t = sh
    if "dof" in sh.columns:
        tr = sh["dof"].astype(str).isin(("y", "x", "1", "2", "3")) | sh["dof"].astype(
            str).str.endswith((":y", ":x"))
        t = sh[tr] if tr.any() else sh
    peak = t.assign(a=t["value"].abs()).groupby("mode")["a"].max()
    gm = modes.set_index("mode")["generalized_mass"].astype(float)
    common = peak.index.intersection(gm.index)
    if not len(common):
        return "not determinable"
    pk = peak.loc[common].to_numpy(float)
    g = gm.loc[common].to_numpy(float)
    if np.allclose(g * pk ** 2, 1.0, rtol=1e-3) and not np.allclose(pk, 1.0, rtol=1e-3):
        return ("table: generalized mass of each shape scaled to max |translation| = 1; "
                "stored shapes (model/*-shapes) mass-normalised (unit generalized mass)")
    if np.allclose(pk, 1.0, rtol=1e-3):
        return "shapes scaled to max |translation| = 1 (generalized mass of that shape)"
    if np.allclose(g, 1.0, rtol=1e-3):
        return "unit generalized mass (mass-normalised shapes)"
    return "as stored (shapes neither unit-peak nor mass-normalised)"


def _run_settings(data: CampaignData) -> list[tuple[str, str]]:
    """Provenance rows of the run settings read from DIR's campaign.toml and model/."""
    cfg = data.config
    rows = []

    def add(label, val):
        rows.append((label, "—" if val is None or val == "" else str(val)))
    add("Time step dt", _get(cfg, "time.dt"))
    add("Duration", _get(cfg, "time.duration"))
    samp = _setting(cfg, "campaign.sampling")
    add("Sampling design", f"{samp} (case i's draws depend only on the seed and i)"
        if samp == "random" else samp)
    rec = _setting(cfg, "outputs.recovery")
    add("Load recovery", f"{RECOVERY_TEXT.get(str(rec), rec)} ({rec})" if rec else None)
    grav = _get(cfg, "inputs.gravity")
    add("Gravity", "not set in campaign.toml" if grav is None else ("on (m g on every mass, static deflection at "
                                              "t = 0)" if grav else "off"))
    if isinstance(cfg.get("release"), dict):
        add("Release method", _get(cfg, "release.method"))
    dmp = _get(cfg, "model.damping")
    if isinstance(dmp, dict):  # per mode class: "default 0.01, slosh 0.0002" (fraction of critical)
        dmp = ", ".join(f"{k} {v:g}" if isinstance(v, (int, float)) else f"{k} {v}"
                        for k, v in dmp.items()) + " (fraction of critical)"
    elif isinstance(dmp, (int, float)):
        dmp = f"{dmp:g} (fraction of critical, every elastic mode)"
    if dmp is not None:
        add("Modal damping (config)", dmp)
    want = {ax: _get(cfg, f"model.{ax}_modes") for ax in ("lateral", "longitudinal")}
    rule = _get(cfg, "mcloads.resolved", {})
    kept = []
    for m in data.models:
        n_el = int((~m.modes.get("rigid", pd.Series(False, index=m.modes.index))
                    .astype(bool)).sum())
        how = rule.get(f"model.{m.axis}_modes")  # the count and how it was set
        req = how if how is not None else want.get(m.axis)
        kept.append(f"{m.axis} {m.condition}: {len(m.modes)} modes ({n_el} elastic)"
                    + (f", {req}" if how is not None else
                       f", {req} requested" if req is not None else ""))
    add("Modes retained per model", "; ".join(kept) if kept else
        ", ".join(f"{k} {v}" for k, v in want.items() if v is not None) or None)
    norms = dict.fromkeys(f"{m.axis} {m.condition}: {_gm_normalisation(m)}"
                          for m in data.models)
    gm = {_gm_normalisation(m) for m in data.models}
    add("Generalized-mass normalisation", (next(iter(gm)) if len(gm) == 1
                                           else "; ".join(norms)) if data.models else None)
    return rows


def _methods_used(summary: pd.DataFrame) -> str:
    cnt: dict[str, int] = {}
    for side in ("max", "min"):
        d = summary[np.isfinite(pd.to_numeric(summary[f"design_{side}"], errors="coerce"))]
        for m in d[f"design_method_{side}"].fillna("").astype(str):
            k = method_text(m) if m else "not recorded"
            cnt[k] = cnt.get(k, 0) + 1
    if not cnt:
        return "— (no design bounds)"
    return ", ".join(f"{k}: {integer(v)} item sides" for k, v in
                     sorted(cnt.items(), key=lambda kv: -kv[1]))


def _warnings_box(doc, sec, data: CampaignData, summary: pd.DataFrame):
    """General statistics warnings, the item-warning counts by kind, the governing items
    that carry warnings."""
    st = data.statistics_meta
    warns = [fmt_warning(w) for w in (st.get("warnings", []) or [])]
    kinds: dict[str, set] = {}
    for r in summary.itertuples():
        for w in item_warnings({"warnings": r.warnings}):
            kinds.setdefault(warning_kind(w), set()).add(r.item)
    if kinds:
        warns.append(
            f"Item warnings ({integer(sum(len(v) for v in kinds.values()))} item-kind "
            f"pairs over {integer(len(set().union(*kinds.values())))} of "
            f"{integer(len(summary))} items; the full text is in statistics.parquet "
            "column warnings): " + "; ".join(
                f"{k}: {integer(len(v))} items" for k, v in
                sorted(kinds.items(), key=lambda kv: -len(kv[1]))))
    for w in warns:
        sec.blocks.append(Para("Statistics warning: " + w, "warn"))
    past = [k for k in kinds if k.startswith("cases past the design bound")]
    if past:
        hit = summary[summary["item"].isin(kinds[past[0]])]
        hit = hit.sort_values("magnitude", ascending=False, kind="mergesort")
        parts = []
        for q in ordered_quantities(hit["quantity"]):
            h = hit[hit["quantity"] == q]
            parts.append(f"{quantity_label(q)} {integer(len(h))} (largest: "
                         + ", ".join(h["item"].head(3).astype(str)) + ")")
        sec.blocks.append(Para(
            f"{integer(len(hit))} items have more cases past their design bound than P "
            "allows (the bound's model underestimates that tail; consider the OS bound "
            "with more cases, or another bound method): " + "; ".join(parts) + ".",
            "warn"))
    gov = _governing(summary, GOVERNING_PER_Q, headline="table")
    rows = []
    for r in gov.itertuples():
        row = gov.loc[r.Index]
        ws = item_warnings(row, r.side)
        if ws:
            rows.append((quantity_label(r.quantity), r.item, r.side,
                         "; ".join(dict.fromkeys(short_warning(w) for w in ws))))
    if rows:
        doc.table(sec, "Governing items (Section 'Governing cases') whose governing side "
                       "carries a statistics warning (short form; full text in "
                       "statistics.parquet column warnings).", ["Quantity", "Item", "Side", "Warnings"],
                  rows, ["l", "l", "l", "l"], widths=[1.1, 1.7, 0.45, 6])


def _unvalidated(doc, sec, data: CampaignData, summary: pd.DataFrame):
    """Inputs that are not validated data, as the campaign directory labels them."""
    cfg = data.config
    found = []
    curves = []
    for name, e in (cfg.get("engines", {}) or {}).items():
        b = e.get("buildup", {}) if isinstance(e, dict) else {}
        if isinstance(b, dict) and b.get("model") == "curve" \
                and str(b.get("library", "default")) == "default":
            curves.append(str(name))
    if curves:
        found.append("Thrust buildup curves of " + ", ".join(curves) + ": the shipped "
                     "default library, SYNTHETIC curves (inputs/data/thrust_curves, "
                     "'NOT engine test data').")
    snd = None
    if data.manifest is not None:
        for c in data.manifest.columns:
            if c.endswith("sounding") and data.manifest[c].dtype == object:
                v = data.manifest[c].astype(str)
                if v.str.startswith("syn_").any():
                    snd = int(v.str.startswith("syn_").sum())
    db = _get(cfg, "winds.database")
    if db == "default" or snd:
        found.append("Wind soundings: the shipped default database of SYNTHETIC "
                     "soundings (not measurements)"
                     + (f"; {integer(snd)} cases drew a syn_* sounding." if snd else "."))
    illus = data.illustrative_axes()
    for axis, note in illus.items():
        it = summary[summary.get("axis", pd.Series("", index=summary.index)) == axis] \
            if "axis" in summary.columns else summary.head(0)
        qs = ", ".join(quantity_label(q) for q in ordered_quantities(it["quantity"])) \
            if len(it) else ""
        found.append(f"ILLUSTRATIVE {axis} model (model/ notes: {note})"
                     + (f" — its {integer(len(it))} items ({qs}) are marked "
                        "'illustrative model' where they appear." if len(it) else "."))
    labels = data.campaign_toml_labels()
    if labels:
        found.append("Labelled in campaign.toml: " + "; ".join(
            f"{k}: {c}" for k, c in labels))
    else:
        found.append("campaign.toml in DIR carries no ASSUMPTION labels (comments are not "
                     "kept when the campaign writes it): parameters the example "
                     "configurations mark as ASSUMPTION cannot be listed here; see the "
                     "source configuration "
                     f"({data.record.get('source', 'unknown')}).")
    sec.blocks.append(Para("Unvalidated inputs: " + " | ".join(found), "warn"))


def _model(doc, data: CampaignData, html, pdf):
    doc.section("model", "Model")
    doc.sections[-1].blocks.append(Para("Vehicle stations increase from the nose "
                                        "(low station) aft; all stations in inches."))
    sec = doc.subsection("model-modes", "Conditions and modes")
    if not data.models:
        sec.blocks.append(Para("No model tables in DIR/model/.", "note"))
        return
    conds = ", ".join(f"{m.axis} {m.condition}" for m in data.models)
    meaning = {"pad": "pad: vehicle on the launcher (before release)",
               "free": "free: after liftoff",
               "flight": "flight: free-free vehicle in flight (flight winds)"}
    used = [meaning[c] for c in dict.fromkeys(m.condition for m in data.models)
            if c in meaning]
    sec.blocks.append(Para(f"Model conditions used: {conds}. "
                           + ("; ".join(used).capitalize() + ". " if used else "")
                           + "Frequencies and generalised masses as written by the "
                           "campaign."))
    notes = {str(m.meta.get("notes", "")) for m in data.models if m.meta.get("notes")}
    for n in sorted(notes):
        sec.blocks.append(Para(n, "note"))
    for m in data.models:
        gm_u = unit_label(m.meta.get("generalized_mass_unit", ""))
        rows = []
        for r in m.modes.itertuples():
            rows.append((integer(r.mode), num(r.frequency_hz), num(r.generalized_mass),
                         "rigid" if getattr(r, "rigid", False) else "",
                         num(getattr(r, "damping", np.nan)), str(r.description)))
        doc.table(sec, f"Modes of the {m.axis} {m.condition} model "
                       f"({m.meta.get('model', '')}).",
                  ["Mode", "Frequency [Hz]", f"Generalized mass {gm_u}", "Rigid",
                   "Damping [-]", "Description"], rows, ["r", "r", "r", "l", "r", "l"],
                  widths=[0.6, 1.1, 1.4, 0.6, 0.9, 5])
    _truncation_check(doc, data)
    _conventions(doc, data)
    sec = doc.subsection("model-shapes", "Mode shapes")
    elements = F.beam_elements(data.items)
    _fig(doc, sec, F.mode_shapes(data.models, elements),
         "First four flexible non-slosh mode shapes of each model along vehicle station "
         "(nose at the low station), each normalised to max |φ| = 1. Line with small "
         "dots: the main load path (the longest chain of beam elements in items.parquet, "
         "in path order); open circles: nodes off it (branches, engines, spacecraft, "
         "slosh and offset masses), not joined by lines.", html, pdf)


def _conventions(doc, data: CampaignData):
    """The units and sign conventions the campaign wrote into items.parquet's metadata
    (``data.conventions``: rows and the note on where they hold), with the event's time
    origin after the unit system; nothing for a directory written before they were."""
    rows = [(str(r[0]), str(r[1])) for r in data.conventions.get("rows", [])
            if isinstance(r, (list, tuple)) and len(r) == 2]
    if not rows:
        return
    sec = doc.subsection("model-conventions", "Units and sign conventions")
    time = data.event_label("time_origin") or "Times in seconds on the case's time grid."
    rows.insert(1 if rows[0][0] == "Unit system" else 0, ("Time", time))
    note = str(data.conventions.get("note", "") or "")
    doc.table(sec, "Units and sign conventions of the items" + (f" ({note})." if note else "."),
              ["Quantity", "Convention"], rows, ["l", "l"], widths=[2.0, 8.0])


TRUNCATION_ROWS = 12
"""Rows of the truncation table: the items farthest from the all-modes peak."""


def _truncation_check(doc, data: CampaignData):
    """Kept modes against every mode (``truncation.parquet``): the verdict, then the items
    farthest from the all-modes peak."""
    sec = doc.subsection("model-truncation", "Mode-set truncation check")
    meta, t = data.truncation_meta, data.truncation
    if t is None:
        sec.blocks.append(Para("No truncation check in DIR (truncation.parquet is written "
                               "with the statistics: `mcloads stats DIR`).", "note"))
        return
    kept = meta.get("kept_modes", {}) or {}
    full = meta.get("full_modes", {}) or {}
    cases = meta.get("reference_cases", []) or []
    tol = float(meta.get("tolerance", 0.01))
    what = ", ".join(f"{a} {kept.get(a)} of {full.get(a)}" for a in kept)
    if not meta.get("truncated", True) or not len(t):
        sec.blocks.append(Para(f"Every mode of the vehicle's models is kept ({what}): "
                               "nothing is truncated.", "note"))
        return
    dev = (t["ratio"] - 1.0).abs()
    bad = int((dev > tol).sum())
    sec.blocks.append(Para(
        f"Kept modes ({what}) against every mode, on {len(cases)} reference cases (case ids "
        f"{', '.join(str(int(c)) for c in cases)}: cases 0-2 and the cases of the interface "
        "items' observed extremes), on the same time grid: the recurrence is exact at any "
        "step and both runs sample their peaks at the same instants, so the difference is "
        "the truncation alone. Mode acceleration keeps the static part of the modes left "
        "out, not their dynamic response. "
        + (f"Every interface item is within {100 * tol:g} % of its all-modes peak."
           if bad == 0 else
           f"{bad} item(s) differ by more than {100 * tol:g} %: keep more modes or use a "
           "smaller dt ([model] *_modes, [time] dt)."), "note" if bad == 0 else "warn"))
    order = dev.sort_values(ascending=False).index[:TRUNCATION_ROWS]
    rows = []
    for i in order:
        r = t.loc[i]
        rows.append((str(r["item"]), str(r.get("label", "")), unit_label(str(r["unit"])),
                     num(r["kept_peak"]), num(r["full_peak"]),
                     f"{100 * (float(r['ratio']) - 1):+.2f}",
                     f"{integer(r['worst_case'])}: {100 * (float(r['worst_case_ratio']) - 1):+.2f}"))
    doc.table(sec, f"The {len(rows)} interface items farthest from their all-modes peak "
                   "(peak = max over the reference cases of max(|max|, |min|)).",
              ["Item", "Label", "Unit", "Peak, kept modes", "Peak, all modes",
               "Kept / all - 1 [%]", "Worst case: its own [%]"], rows,
              ["l", "l", "l", "r", "r", "r", "r"], widths=[2.2, 3.2, 0.8, 1.2, 1.2, 1, 1.3])


def _choice_counts(cnt: pd.Series) -> str:
    """'booster_a 6, booster_b 2, booster_c 3': every choice by its full name and count."""
    return ", ".join(f"{n} {integer(v)}" for n, v in zip((str(k) for k in cnt.index),
                                                          cnt.to_numpy()))


def _inputs(doc, data: CampaignData, html, pdf):
    doc.section("inputs", "Inputs")
    sec = doc.subsection("inputs-distributions", "Sampled parameters")
    if data.manifest is None or data.manifest.shape[1] <= 1:
        sec.blocks.append(Para("No manifest: the sampled inputs are not shown.", "note"))
        return
    m = data.manifest
    cols = [c for c in m.columns if c != "case_id"]
    rows = []
    for c in cols:
        x = m[c]
        u = data.manifest_units.get(c, "")
        if pd.api.types.is_numeric_dtype(x):
            vals = (x.mean(), x.std(), x.min(), x.max())
            k, u = F.time_scale(vals, u)
            rows.append((c, u or "-", *(num(v * k) for v in vals)))
        else:
            cnt = x.astype(str).value_counts().sort_index()
            rows.append((c, "choice", _choice_counts(cnt), "", "", ""))
    doc.table(sec, f"Sampled parameters over {integer(len(m))} cases (manifest.parquet; "
                   "values in the unit system of the campaign, except times below 1 s, "
                   "given in ms, and angles, in degrees).",
              ["Parameter", "Unit", "Mean (choice: counts)", "Std", "Min", "Max"], rows,
              ["l", "l", "r", "r", "r", "r"], widths=[3.4, 0.6, 2.2, 1, 1, 1])
    dec = data.manifest_declared
    pre = ("; the common 'engines.' prefix dropped from the titles"
           if any(str(c).startswith("engines.") for c in cols) else "")
    if dec:
        cap = (f"Histograms of the sampled parameters (case counts{pre}) over their "
               "declared distribution. "
               "Red line: declared — the declared pdf scaled to counts (n × bin width × "
               "pdf); choice parameters as bar charts of counts, black diamonds: declared "
               "— expected counts n × p. Axis unit in brackets; times below 1 s in ms, angles "
               "in degrees.")
    else:
        sec.blocks.append(Para("manifest.parquet has no declared distributions "
                               "(mcloads.declared): histograms shown without them.",
                               "note"))
        cap = (f"Histograms of the sampled parameters (case counts{pre}); choice "
               "parameters as bar charts of counts. Axis unit in brackets; times below 1 s "
               "in ms, angles in degrees.")
    _fig(doc, sec, F.input_histograms(m, data.manifest_units, dec), cap, html, pdf)
    sec = doc.subsection("inputs-correlation", "Input correlation")
    corr = F.spearman(m)
    if corr.empty:
        sec.blocks.append(Para("Fewer than two varying numeric inputs: no correlation map.",
                               "note"))
        return
    _fig(doc, sec, F.correlation_map(corr),
         "Spearman rank correlation of the numeric sampled inputs (constant inputs "
         "omitted); values with |ρ| ≥ 0.2 printed. Imposed correlations should appear, "
         "everything else should be near zero.", html, pdf)


EVENT_DIMENSIONS = {"impact_velocity": "velocity", "launcher_force_peak": "force",
                    "transfer_residual": "-", "control_lag": "time",
                    "driver:peak_differential_thrust": "force",
                    "driver:same_booster_curve": "-"}
"""Events-table rows whose value is not a time [s], by name (before any ``:<index>`` or
``:<engines>`` suffix): the dimension of the value (``"-"``: none). The drivers' entries
equal the campaign's ``DRIVER_DIMENSIONS`` (tests/test_directory_contract.py)."""


def event_unit(name: str, units: str) -> str:
    """Unit label of an events-table value: ``EVENT_DIMENSIONS`` in the campaign's unit
    system ``units`` (``"<length>-<force>-<time>"``), ``Hz`` for names ending in ``_hz``,
    else seconds."""
    if name.endswith("_hz"):
        return "Hz"
    key = name if name in EVENT_DIMENSIONS else name.split(":")[0]
    if name.startswith("driver:"):
        key = ":".join(name.split(":")[:2])
    dim = EVENT_DIMENSIONS.get(key, "time")
    if dim == "-":
        return "-"
    return (None if dim == "time" else system_unit(dim, units)) or "s"


def system_unit(dim: str, units: str) -> str | None:
    """Unit of a ``"force"`` or ``"velocity"`` value in the unit system ``units``
    (``"<length>-<force>-<time>"``, e.g. ``in-lbf-s``); None for another dimension or a
    system not of that form."""
    parts = str(units or "").split("-")
    if len(parts) != 3:
        return None
    return {"force": parts[1], "velocity": f"{parts[0]}/{parts[2]}"}.get(dim)


def _events_table(doc, sec, data: CampaignData):
    ev = data.events()
    if not len(ev):
        sec.blocks.append(Para("No event table (events/).", "note"))
        return
    g = ev.groupby("event", sort=False)["time"]
    rows = []
    for name, v in g:
        if name == "recontacts":
            rows.append((name, "count", num(v.mean()), integer(v.min()),
                         integer(v.max()), integer((v > 0).sum())))
        else:
            unit = event_unit(str(name), data.units)
            rows.append((name, unit, num(v.mean(), plain=True), num(v.min(), plain=True),
                         num(v.max(), plain=True), integer(v.notna().sum())))
    origin = data.event_label("events_origin")
    doc.table(sec, f"Events over all cases{origin} (recontacts: count per case; last "
                   "column: cases with the event, for recontacts with at least one).",
              ["Event", "Unit", "Mean", "Min", "Max", "Cases"], rows,
              ["l", "l", "r", "r", "r", "r"], widths=[2.4, 0.8, 1, 1, 1, 0.8])


def _governing_section(doc, data: CampaignData, summary, gov, html, pdf):
    doc.section("governing", "Governing cases")
    sec = doc.subsection("governing-table", "Governing items and cases")
    has_bounds = np.isfinite(summary["design_max"]).any()
    basis = "largest |design bound|" if has_bounds else "largest |extreme| (no statistics)"
    has_itf = bool(I.interface_names(I.distinct(summary)))
    sec.blocks.append(Para(("The interface items first (axial force P, resultant shear "
                            "and moment and PEQ of each interface, on the governing side; "
                            "all interface items are in Section 1), then the internal "
                            "items: "
                            if has_itf else "")
                           + f"top {GOVERNING_PER_Q} items per quantity by {basis}, "
                           "total loads only (the pseudostatic 'ps' and dynamic 'dyn' parts "
                           "at the interfaces are listed in the Extrema section, never "
                           "governing), numerically zero and duplicate items left out; the "
                           "worst case is the case of the extreme on the governing side. "
                           "A design value flagged beyond-10x is shown as FLAGGED."))
    _folded_note(sec, summary)
    steady = data.steady_state()
    if steady:
        sec.blocks.append(Para("Steady-state loads (ground winds): every extreme is the "
                               "steady-state response of its case (t_max = t_min = 0), so "
                               "no time of the extreme is listed."))
    illus = data.illustrative_axes()
    rows, flagged = [], []
    for r in gov.itertuples():
        row = gov.loc[r.Index]
        case, t, ext = _case_of(row)
        stored = "yes" if np.isfinite(case) and data.history_has(int(case), r.item) \
            else "no"
        fl = "; ".join(x for x in (_flags(row, r.side, illus), _flag_cell(row, r.side)) if x)
        cells = [I.text(row, "interface") or "internal", quantity_label(r.quantity), r.item,
                 num(r.station), r.side, _design_cell(row, r.side), _method_of(row, r.side),
                 num(ext), integer(case)]
        cells += ([] if steady else [num(t)]) + [r.unit or "-", stored, fl]
        rows.append(tuple(cells))
        flagged.append(I.is_flagged(row, r.side))
    cols = ["Interface", "Quantity", "Item", "Station [in]", "Side", "Design bound",
            "Bound method", "Extreme", "Worst case"] + ([] if steady else ["Time [s]"]) + \
        ["Unit", "History", "Flags"]
    align = ["l", "l", "l", "r", "l", "r", "l", "r", "r"] + ([] if steady else ["r"]) + \
        ["l", "l", "l"]
    widths = [0.9, 1.0, 1.8, 0.7, 0.45, 1.0, 1.1, 1.0, 0.7] + ([] if steady else [0.6]) + \
        [0.55, 0.55, 1.3]
    doc.table(sec, "Governing items: design bound (with the method behind it, from "
                   "statistics.parquet design_method_*) and worst case (values in the unit "
                   "of the Unit column; History: the case's stored history holds the item; "
                   "Flags: items from an ILLUSTRATIVE model, statistics warnings on the "
                   "governing side, design flags).", cols, rows, align, widths=widths,
              flagged=flagged)
    _events_table(doc, sec, data)


def _governing_histories(doc, data: CampaignData, summary, html, pdf):
    sec = doc.subsection("governing-histories", "Time histories of governing cases")
    steady = data.steady_state()
    plotted = _governing(summary, PLOTTED_PER_Q, headline=True)
    for r in plotted.itertuples():
        row = plotted.loc[r.Index]
        case, t, ext = _case_of(row)
        if not np.isfinite(case):
            continue
        case = int(case)
        cols = data.history_columns(case)
        if cols is None:
            sec.blocks.append(Para(
                f"{quantity_label(r.quantity)} — {r.item}, case {case}: history not "
                f"stored; run mcloads rerun DIR {case}", "note"))
            continue
        if r.item not in cols:
            sec.blocks.append(Para(
                f"{quantity_label(r.quantity)} — {r.item}, case {case}: the case's history "
                f"file is stored but does not hold {r.item} (it holds "
                f"{', '.join(c for c in cols if c != 't') or 'no load columns'}): no plot. "
                f"To get it, run mcloads rerun DIR {case} (it writes the recovered items "
                "of the campaign's [outputs] histories; list the item there if it is "
                "missing).", "note"))
            continue
        h = data.history(case, r.item)
        if h is None:
            sec.blocks.append(Para(
                f"{quantity_label(r.quantity)} — {r.item}, case {case}: history not "
                f"readable; run mcloads rerun DIR {case}", "note"))
            continue
        df, units, events = h
        title = (f"{quantity_label(r.quantity)}: {r.item} (station {num(r.station)} in), "
                 f"case {case}, {r.side} {num(ext)} {r.unit}")
        liftoff = any(c.startswith("thrust:") for c in df.columns) \
            or "launcher_force" in df.columns
        t_mark = None if steady else t
        if liftoff:
            what = ("thrust per engine, launcher force and the load; vertical lines: "
                    "release, motion start, liftoff")
        else:  # what the event says its histories show
            what = data.event_label("history", "the load history")
        what += ("; the extremes are steady-state, no time marked" if t_mark is None
                 else "; triangle: the extreme")
        _fig(doc, sec, F.history_figure(df, units, events, r.item, title, t_mark,
                                        xlabel=_time_label(data),
                                        level=ext if t_mark is None else None),
             f"Case {case}, governing for {r.item} ({r.side} side): {what}."
             + _illus_note(data, plotted.loc[[r.Index]]), html, pdf)


def _total_of(summary: pd.DataFrame, row) -> pd.Series | None:
    """The 'total' item of a ps/dyn part item: same base, quantity and plane."""
    tot = _totals(summary)
    if "base" in summary.columns and pd.notna(row.get("base")) and row.get("base"):
        m = tot[(tot["base"] == row["base"]) & (tot["quantity"] == row["quantity"])
                & (tot["plane"].fillna("") == (row.get("plane") or ""))]
        if len(m):
            return m.iloc[0]
    name = str(row["item"]).rsplit(":", 1)[0]              # 'M_..:yaw:dyn' -> 'M_..:yaw'
    m = tot[tot["item"] == name]
    return m.iloc[0] if len(m) else None


def _parts_table(doc, summary: pd.DataFrame):
    part = summary["part"].fillna("").astype(str)
    parts = summary[part.isin(("ps", "dyn"))]
    if not len(parts):
        return
    sec = doc.subsection("extrema-parts", "Pseudostatic and dynamic parts at the interfaces")
    bounds = np.isfinite(summary["design_max"]).any()
    hi, lo = ("design_max", "design_min") if bounds else ("max", "min")
    what = "design bound" if bounds else "extreme over cases (no statistics)"
    groups: dict[str, dict] = {}
    for _, r in parts.iterrows():
        t = _total_of(summary, r)
        key = str(t["item"]) if t is not None else str(r["item"]).rsplit(":", 1)[0]
        g = groups.setdefault(key, {"total": t, "row": r})
        g[r["part"]] = r
    rows = []
    for key, g in groups.items():
        r, t = g["row"], g["total"]
        cells = [key, quantity_label(r["quantity"]), num(r.get("station")), r["unit"] or "-"]
        for p in ("total", "ps", "dyn"):
            x = g.get(p)
            cells += [num(x.get(hi)), num(x.get(lo))] if x is not None else ["—", "—"]
        rows.append(tuple(cells))
    qorder = {quantity_label(q): k for k, q in enumerate(ordered_quantities(parts["quantity"]))}
    rows.sort(key=lambda c: (qorder.get(c[1], 99), c[0]))
    sec.blocks.append(Para(
        "Interface items that also carry the pseudostatic (ps) and dynamic (dyn) parts of "
        f"the load: max/min {what} of each part beside the total's. Parts are bounded "
        "separately, so ps + dyn bounds need not add up to the total's; only totals "
        "govern."))
    doc.table(sec, f"Pseudostatic and dynamic parts at the interfaces: max/min {what} "
                   "(values in the unit of the Unit column).",
              ["Item (total)", "Quantity", "Station [in]", "Unit", "Total max", "Total min",
               "ps max", "ps min", "dyn max", "dyn min"], rows,
              ["l", "l", "r", "l"] + ["r"] * 6,
              widths=[1.7, 1.1, 0.7, 0.6, 1, 1, 1, 1, 1, 1])


def _extrema_section(doc, data: CampaignData, summary, html, pdf):
    doc.section("extrema", "Extrema")
    sec = doc.subsection("extrema-tables", "Largest items per quantity")
    sec.blocks.append(Para(f"Top {TOP_N} items per quantity ranked by "
                           + ("|design bound|" if np.isfinite(summary["design_max"]).any()
                              else "|extreme|")
                           + f"; all {integer(len(summary))} items are in statistics.parquet "
                           "(columns max, max_case, t_max, min, min_case, t_min). "
                           + _time_origin(data)))
    steady = data.steady_state()
    for q in ordered_quantities(summary["quantity"]):
        top = _top(summary, q, TOP_N)
        u = unit_label(top["unit"].iloc[0] if len(top) else "")
        if steady:
            rows = [(r.item, num(r.station), num(r.max), integer(r.max_case), num(r.min),
                     integer(r.min_case)) for r in top.itertuples()]
            doc.table(sec, f"{quantity_label(q)}: extremes over all cases (steady-state)."
                      + _illus_note(data, top),
                      ["Item", "Station [in]", f"Max {u}", "Case", f"Min {u}", "Case"],
                      rows, ["l"] + ["r"] * 5, widths=[2.4, 1, 1.3, 0.7, 1.3, 0.7])
            continue
        rows = [(r.item, num(r.station), num(r.max), integer(r.max_case), num(r.t_max),
                 num(r.min), integer(r.min_case), num(r.t_min)) for r in top.itertuples()]
        doc.table(sec, f"{quantity_label(q)}: extremes over all cases."
                  + _illus_note(data, top),
                  ["Item", "Station [in]", f"Max {u}", "Case", "t max [s]", f"Min {u}",
                   "Case", "t min [s]"], rows, ["l"] + ["r"] * 7,
                  widths=[2.4, 1, 1.3, 0.7, 0.8, 1.3, 0.7, 0.8])
    _parts_table(doc, summary)


def _station_envelopes(doc, data: CampaignData, summary, html, pdf):
    doc.section("envelopes", "Envelopes along station")
    sec = doc.subsection("extrema-envelopes", "Envelopes along station")
    sec.blocks.append(Para("Lateral items: the 'total' part only (ps/dyn parts excluded). "
                           "The lines follow the main load path (the longest chain of beam "
                           "elements, as in the mode shapes), in path order, one point per "
                           "element end, so a load entering at a node shows as a step; "
                           "every branch off it (engine section, thrust structure, tanks, "
                           "spacecraft) is a line of its own from its junction out (orange: "
                           "max and min over cases), so the loads of the booster thrust "
                           "path show where they are; items at no element end are grey "
                           "'x' markers. Without a chain of elements the envelope takes at "
                           "each station the worst item there."))
    s = summary[summary["part"].fillna("total") == "total"]
    elements = F.beam_elements(data.items)
    done = 0
    for q, plane in (("axial", "axial"), ("shear", "pitch"), ("shear", "yaw"),
                     ("moment", "pitch"), ("moment", "yaw")):
        sub = s[(s["quantity"] == q) & (s["plane"] == plane)]
        if not len(sub):
            continue
        unit = sub["unit"].iloc[0]
        _fig(doc, sec, F.envelope(sub, q, plane, unit, elements or None),
             f"{quantity_label(q)} envelope, {plane} plane: design bound, maximum over "
             "cases and mean of the per-case extremes along the main load path, max side "
             "above and min side below zero; orange: each branch's max and min over "
             "cases; grey x: items at no element end." + _illus_note(data, sub), html, pdf)
        done += 1
    if not done:
        sec.blocks.append(Para("No shear, moment or axial items with stations.", "note"))


def _statistics_section(doc, data: CampaignData, summary, html, pdf):
    doc.section("statistics", "Statistics")
    if data.statistics is None:
        doc.sections[-1].blocks.append(Para(
            "statistics.parquet not found: no fits, bounds, ellipses, convergence or "
            "sensitivity. Compute the statistics and rebuild the report.", "note"))
        return
    st = data.statistics_meta
    sec = doc.subsection("statistics-tables", "Per-item statistics")
    sec.blocks.append(Para(
        f"Design bound: P = {st.get('probability', '?')}, confidence "
        f"{st.get('confidence', '?')}, design setting '{st.get('design', '?')}' "
        f"({_design_text(st.get('design', '?'), *_pc(data))}); the method actually used "
        "for each bound "
        "is in the Bound method column (statistics.parquet design_method_max/min) and its "
        "category in the Basis column (design_basis_max/min: order-statistic, fitted, "
        "small-n, observed-extreme, component, none). Fit family: the family chosen by "
        f"the '{st.get('rule', '?')}' rule among {', '.join(st.get('families', []) or [])}; "
        "it produced the design value only where the Basis is 'fitted', otherwise it "
        "describes the sample. OS bound: "
        "distribution-free order-statistic bound ('—' when N is too small). Magnitudes "
        "(resultants) have no min-side bound. Warnings in short form: 'k of n cases "
        "past the normal bound b (m expected)': more cases beyond the bound than P allows, "
        "the bound's model underestimates that tail; 'fit not converged' / 'shape at "
        "bound': that family's fit is unreliable (it is then not the chosen fit's "
        "basis). Full text in statistics.parquet column warnings."))
    illus = data.illustrative_axes()
    for q in ordered_quantities(summary["quantity"]):
        top = _top(summary, q, TOP_N)
        u = unit_label(top["unit"].iloc[0] if len(top) else "")
        rows, flagged = [], []
        notes = []
        for r in top.itertuples():
            row = top.loc[r.Index]
            mag = bool(row.get("is_magnitude", False))
            for side in ("max", "min"):
                first = side == "max"
                name = r.item if first else ""
                if first and illus and str(row.get("axis") or "") in illus:
                    name += " (ILLUSTRATIVE model)"
                if mag and side == "min":
                    rows.append(("", "min", "", "—", "—", "—", "—", "—", "n/a (magnitude)",
                                 "—", ""))
                    flagged.append(False)
                    continue
                ws = item_warnings(row, side)
                rows.append((name, side, integer(row.get("n")) if first else "",
                             num(row.get(f"mean_{side}")), num(row.get(f"std_{side}")),
                             str(row.get(f"fit_{side}") or "—"),
                             _design_cell(row, side), _basis_of(row, side),
                             _method_of(row, side), num(row.get(f"os_bound_{side}")),
                             "; ".join([_flag_cell(row, side)] * bool(I.flags(row, side))
                                       + [short_warning(w) for w in ws])))
                flagged.append(bool(I.flags(row, side)))
        doc.table(sec, f"{quantity_label(q)}: statistics of the per-case extremes."
                  + _illus_note(data, top),
                  ["Item", "Side", "n", f"Mean {u}", f"Std {u}", "Fit family",
                   f"Design bound {u}", "Basis", "Bound method", f"OS bound {u}",
                   "Flags / warnings"], rows,
                  ["l", "l", "r", "r", "r", "l", "r", "l", "l", "r", "l"],
                  widths=[1.8, 0.4, 0.45, 0.95, 0.9, 0.75, 1.0, 0.85, 1.0, 0.9, 2.6],
                  flagged=flagged)
        for n_ in notes:
            sec.blocks.append(Para(n_, "note"))



def _distributions(doc, data: CampaignData, summary, html, pdf):
    if data.statistics is None:
        return
    gov = _governing(summary, PLOTTED_PER_Q, headline=True)
    sec = doc.subsection("statistics-distributions", "Distributions of governing items")
    ext = data.extrema_for(gov["item"].tolist())
    conv = data.convergence_for(gov["item"].tolist())
    for r in gov.itertuples():
        row = gov.loc[r.Index]
        vals = ext.loc[ext["item"] == r.item, r.side].to_numpy(float)
        c = None if conv is None else conv[(conv["item"] == r.item) & (conv["side"] == r.side)]
        fit = str(row.get(f"fit_{r.side}") or "—")
        if F.chosen_fit_distribution(row, r.side) is not None:
            pdf_txt = (f"histogram with the pdf of the chosen {fit} fit (fitted parameters "
                       "of statistics.parquet"
                       + ("; fitted to the negated minima, drawn mirrored" if r.side == "min"
                          else "")
                       + "; scaled to counts: n × bin width × pdf"
                       + ("; dotted: its P-quantile where in range" if fit != "normal" else "")
                       + ")")
        else:   # statistics.parquet without the parameter columns (older directories)
            pdf_txt = ("histogram with the NORMAL pdf of the sample mean and std"
                       + (" (statistics.parquet stores no fit parameters, so the chosen "
                          f"{fit} fit's pdf is not drawn; dotted: its P-quantile where in "
                          "range)" if fit not in ("normal", "—") else ""))
        _fig(doc, sec, F.item_statistics(vals, row, r.side, r.unit, c),
             f"{quantity_label(r.quantity)} {r.item}, {r.side} side (design value "
             f"{_design_cell(row, r.side)} {r.unit}, basis {_basis_of(row, r.side)}, "
             f"method {_method_of(row, r.side)}; fit family {fit}"
             + {"fitted": ", the family of the design value's fitted rule",
                "not recorded": "", "—": ""}.get(
                 _basis_of(row, r.side),
                 ", which describes the sample and is not the basis of the design value")
             + f"): {pdf_txt}"
             + ", normal probability plot (straight line = normal), and convergence of "
             "mean, normal bound and OS bound with the number of cases (band: bootstrap)."
             + _illus_note(data, gov.loc[[r.Index]]), html, pdf)


def _bivariate_section(doc, data: CampaignData, summary, html, pdf):
    """Section 5: the time-consistent design envelopes, then the normal-theory ellipses."""
    doc.section("bivariate", "Bivariate design loads")
    _envelopes_section(doc, data, summary, html, pdf)
    sec = doc.subsection("statistics-ellipses", "Load ellipses: normal-theory view of "
                                                "per-case peaks (not time-consistent)")
    el = data.ellipses
    if el is None or not len(el):
        sec.blocks.append(Para("No ellipses (no [statistics] pairs or ellipses.parquet "
                               "absent).", "note"))
    else:
        pairs = el[["item_x", "item_y"]].drop_duplicates().head(MAX_ELLIPSES)
        if len(el[["item_x", "item_y"]].drop_duplicates()) > MAX_ELLIPSES:
            sec.blocks.append(Para(f"First {MAX_ELLIPSES} pairs shown; all in "
                                   "ellipses.parquet.", "note"))
        _ellipse_table(doc, sec, el, pairs)
        items = sorted(set(pairs["item_x"]) | set(pairs["item_y"]))
        ex = data.extrema_for(items)
        for p, side, row in _ellipse_rows(el, pairs):
            a = ex[ex["item"] == p.item_x].set_index("case_id")[side]
            b = ex[ex["item"] == p.item_y].set_index("case_id")[side]
            j = a.to_frame("x").join(b.to_frame("y"), how="inner")
            _fig(doc, sec, F.ellipse(row, j["x"].to_numpy(), j["y"].to_numpy()),
                 f"{p.item_x} vs {p.item_y}, per-case {side}: cases, the "
                 f"P = {row['probability']} ellipse (mean, covariance, radius "
                 f"{num(row['radius'])}; a probability content of the fitted normal, "
                 "no confidence level) and its design points (Table above).", html, pdf)
            if row.get("warnings"):
                sec.blocks.append(Para(str(row["warnings"]), "warn"))
    if el is not None and len(el):
        sec.blocks.append(Para(
            "These ellipses fit a bivariate normal to each case's separate peaks of x and "
            "y, which need not occur at the same instant: a normal-theory view, not a "
            "time-consistent envelope (see the time-consistent design envelopes in the "
            "interface section where envelopes.parquet exists).", "note"))



def _sensitivity_section(doc, data: CampaignData, summary):
    doc.section("sensitivity", "Sensitivity")
    sec = doc.subsection("statistics-sensitivity", "Sensitivity: top drivers")
    gov = _governing(summary, PLOTTED_PER_Q, headline=True)
    sens = data.sensitivity_for(gov["item"].tolist()) if data.statistics is not None else None
    if sens is None or not len(sens):
        sec.blocks.append(Para("sensitivity.parquet not found or empty.", "note"))
        return
    rows = []
    has_share = "share" in sens.columns
    for r in gov.itertuples():
        s = sens[(sens["item"] == r.item) & (sens["side"] == r.side)]
        s = s.assign(share_v=sensitivity_share(s))
        s = s.sort_values("share_v", ascending=False, kind="mergesort").head(3)
        first = True
        for x in s.itertuples():
            rho = _f(getattr(x, "spearman", np.nan))
            rows.append((I.text(gov.loc[r.Index], "interface") or "internal" if first else "",
                         r.item if first else "", r.side if first else "", str(x.input),
                         str(getattr(x, "kind", "") or "numeric"),
                         num(100.0 * x.share_v) if np.isfinite(x.share_v) else "—",
                         f"{rho:+.3f}" if np.isfinite(rho) else "—"))
            first = False
    if not rows:
        sec.blocks.append(Para("sensitivity.parquet holds no rows of the governing items.",
                               "note"))
        return
    how = ("share of variance (sensitivity.parquet share: rho^2 for numeric inputs, eta^2 "
           "for categorical ones)" if has_share else "share of variance estimated as ρ²")
    doc.table(sec, f"Top three inputs per governing item (interface items first) by {how} "
                   "[%], with the input's kind (numeric, categorical, derived) and its "
                   "Spearman rank correlation ρ [-] where numeric ('—' for categorical "
                   "inputs).",
              ["Interface", "Item", "Side", "Driver", "Kind", "Share [%]", "ρ [-]"], rows,
              ["l", "l", "l", "l", "l", "r", "r"],
              widths=[0.9, 1.9, 0.4, 2.8, 0.9, 0.75, 0.65])


def sensitivity_share(s: pd.DataFrame) -> pd.Series:
    """Share of variance per sensitivity row: column ``share`` where given, else ``eta2``
    (categorical), else the squared Spearman ρ."""
    out = pd.Series(np.nan, index=s.index, dtype=float)
    for c in ("share", "eta2"):
        if c in s.columns:
            out = out.fillna(pd.to_numeric(s[c], errors="coerce"))
    if "spearman" in s.columns:
        out = out.fillna(pd.to_numeric(s["spearman"], errors="coerce") ** 2)
    return out


ELLIPSE_POINTS = [("xpos", "max x"), ("xneg", "min x"), ("ypos", "max y"), ("yneg", "min y"),
                  ("maxres", "max resultant")]


def _ellipse_rows(el: pd.DataFrame, pairs: pd.DataFrame):
    """``(pair, side, ellipses.parquet row)`` for each pair and side the table holds."""
    for p in pairs.itertuples():
        for side in ("max", "min"):
            rr = el[(el["item_x"] == p.item_x) & (el["item_y"] == p.item_y)
                    & (el["side"] == side)]
            if len(rr):
                yield p, side, rr.iloc[0]


def _ellipse_table(doc, sec, el: pd.DataFrame, pairs: pd.DataFrame):
    """The design points of the load ellipses (ellipses.parquet), one row per point."""
    rows = []
    probs = set()
    for p, side, row in _ellipse_rows(el, pairs):
        probs.add(str(row.get("probability")))
        ux, uy = row.get("unit_x") or "-", row.get("unit_y") or "-"
        for k, label in ELLIPSE_POINTS:
            x, y = row.get(f"{k}_x"), row.get(f"{k}_y")
            if x is None or y is None:
                continue
            res = float(np.hypot(float(x), float(y)))
            rows.append((f"{p.item_x} / {p.item_y}", side, label, num(x), num(y),
                         num(row.get("maxres") if k == "maxres" else res),
                         f"{ux} / {uy}"))
    if not rows:
        return
    pr = ", ".join(sorted(probs))
    sec.blocks.append(Para(
        f"Ellipses: P = {pr} probability content of the bivariate normal fitted to the "
        "per-case extremes (mean and sample covariance; Mahalanobis radius "
        "sqrt(-2 ln(1 - P))). No confidence level: the ellipse uses the "
        "sample moments as if exact. Design points: the ellipse's extreme x and y and "
        "the point of largest resultant."))
    doc.table(sec, f"Design points of the P = {pr} load ellipses (ellipses.parquet "
                   "xpos/xneg/ypos/yneg/maxres; no confidence level; values in the units "
                   "of the Unit column, x / y).",
              ["Pair (x / y)", "Side", "Point", "x", "y", "|(x, y)|", "Unit"], rows,
              ["l", "l", "l", "r", "r", "r", "l"], widths=[2.6, 0.45, 1.0, 1.0, 1.0, 1.0, 1.1])


# -- interface design loads (issue 12: the summary the report opens with) ------------------
BASIS_TEXT = {"order-statistic": "order statistic (distribution-free)",
              "fitted": "fitted rule", "small-n": "small-N fallback",
              "observed-extreme": "observed extreme (rule was less extreme)",
              "component": "raised to a component's design value", "none": "no value"}
FLAG_TEXT = {I.BEYOND: "BEYOND 10x: |design - mean| > 10 |observed extreme - mean|",
             "zero-item": "numerically zero item", "duplicate": "duplicate item"}


def _basis_of(row, side: str) -> str:
    b = I.text(row, f"design_basis_{side}")
    if not b:
        return "—" if not np.isfinite(_f(row.get(f"design_{side}"))) else "not recorded"
    return b


def _flag_cell(row, side: str) -> str:
    return "; ".join(FLAG_TEXT.get(f, f) for f in I.flags(row, side))


def _design_cell(row, side: str) -> str:
    """The design value; a 'beyond-10x' value is never shown plain."""
    v = num(row.get(f"design_{side}"))
    return f"FLAGGED {v}" if I.is_flagged(row, side) else v


def _pc(data: CampaignData) -> tuple[str, str]:
    st = data.statistics_meta
    cfg = data.config.get("statistics", {}) if isinstance(data.config, dict) else {}
    return (str(st.get("probability", cfg.get("probability", 0.99865))),
            str(st.get("confidence", cfg.get("confidence", 0.90))))


def _item_label(row, prefix: str = "") -> str:
    """'short label (item)': the items.parquet label without the block's common prefix
    and its details (parenthesis, text after ':'), else the item name."""
    lab = _short_label(I.text(row, "label"), prefix)
    return f"{lab} ({row['item']})" if lab else str(row["item"])


def _short_label(lab: str, prefix: str = "") -> str:
    if prefix and lab.startswith(prefix):
        lab = lab[len(prefix):]
    return re.split(r" \(|:", lab, maxsplit=1)[0].strip(" ,")


def _common_prefix(labels) -> str:
    """The common leading words of the labels ('Atlas/Centaur Sta 412 ')."""
    labels = [x for x in labels if x]
    if len(labels) < 2:
        return ""
    pre = os.path.commonprefix(labels)
    return pre[:pre.rfind(" ") + 1] if " " in pre else ""


def _interface_title(summary: pd.DataFrame, name: str) -> str:
    """The vehicle's label of the interface (the common start of its items' labels, e.g.
    "Atlas/Centaur Sta 412") with its name, else the name and station."""
    d = I.interface_items(summary, name)
    label = _common_prefix([I.text(r, "label") for _, r in d.iterrows()]).strip() \
        if len(d) else ""
    if label:
        return f"{label} ({name})"
    st = pd.to_numeric(d.loc[d["kind"] != "N", "station"], errors="coerce").dropna() \
        if len(d) else pd.Series(dtype=float)
    return name + (f" (Sta {num(st.mode().iloc[0])} in)" if len(st) else "")


INTERFACE_COLUMNS = ["Load", "Item", "Side", "Design value", "Unit", "Basis", "Method",
                     "Flags", "Observed extreme", "Case", "Time [s]", "N"]


def interface_table_rows(summary: pd.DataFrame, name: str) -> tuple[list, list[bool]]:
    """The rows of interface ``name``'s design-load table (INTERFACE_COLUMNS) and which
    are flagged."""
    rows, flagged = [], []
    irows = I.interface_rows(summary, name)
    pre = _common_prefix([I.text(r, "label") for r, _ in irows])
    for row, side in irows:
        k = row["kind"]
        rows.append((I.load_text(k, row, side), _item_label(row, pre), I.side_text(k, side, row),
                     _design_cell(row, side), row.get("unit") or "-", _basis_of(row, side),
                     _method_of(row, side), _flag_cell(row, side), num(row.get(side)),
                     integer(row.get(f"{side}_case")), num(row.get(f"t_{side}")),
                     integer(row.get("n"))))
        flagged.append(bool(I.flags(row, side)))
    return rows, flagged


def _campaign_lines(data: CampaignData, summary: pd.DataFrame) -> list[str]:
    """The campaign in three lines: what ran, the design rule, the flags."""
    rec, st = data.record, data.statistics_meta
    done, failed = _case_counts(data)
    planned = rec.get("cases", data.config.get("campaign", {}).get("cases"))
    title = data.event_label("title") or data.event
    first = (f"{data.name}: {title} campaign on {_vehicle_text(data.config)}; "
             f"{integer(done)} of {integer(planned)} cases done, {integer(failed)} failed; "
             f"seed {rec.get('seed', '?')}, config {str(rec.get('config_hash', '?'))[:12]}; "
             f"units {data.units or '?'}.")
    p, c = _pc(data)
    rule = _design_text(st["design"], p, c) if "design" in st else "design rule not recorded"
    second = f"Design values: the P = {p} / C = {c} bound of the per-case extremes, {rule}."
    d = I.distinct(summary)
    n_flag = sum(I.is_flagged(r, side) for _, r in d.iterrows() for side in ("max", "min"))
    n_warn = sum(bool(item_warnings(r)) for _, r in d.iterrows())
    third = (("SMOKE RUN: not for design use. " if data.smoke else "")
             + f"{integer(n_flag)} design value(s) flagged beyond 10x; {integer(n_warn)} "
             "of " + integer(len(d)) + " distinct items carry statistics warnings "
             "(Section 'Statistics warnings')"
             + ("; the event's own load combination is compared with these values in "
                "Section 'Load combination (T96 App. A)'." if data.combination is not None
                else "."))
    n_os = order_statistic_cases(float(p), float(c))
    second += _order_statistic_text(st.get("order_statistic"))
    if 0 < done < n_os and not data.smoke:
        third += (f" {integer(done)} cases is below the {integer(n_os)} of the "
                  "distribution-free bound: the design values are model-based (Basis column)"
                  + ("; where drop-back cases make a load's tail they cover less than stated "
                     "(Section 'Drop-back')." if _drop_back_cases(data) else "."))
        n_obs = sum(I.text(r, f"design_basis_{side}") == "observed-extreme"
                    for _, r in d.iterrows() for side in ("max", "min"))
        if n_obs:
            conf = 100 * (1 - float(p) ** done)
            third += (f" {integer(n_obs)} design value(s) of distinct items are the observed "
                      f"extreme (basis observed-extreme: the rule's value was less extreme, "
                      f"e.g. an item with a point mass): as a P{p} bound, the largest of "
                      f"{integer(done)} cases has a confidence of only 1 - P^N = {conf:.0f} %.")
    return [first, second, third]


def _order_statistic_text(os_meta) -> str:
    """The campaign line's sentence on the distribution-free bound where N allows it: which
    order statistic of the N per-case extremes it is, and the confidence it reaches
    (statistics.parquet metadata ``order_statistic``: rank m of N, P(X_(m) >= x_P))."""
    if not isinstance(os_meta, dict) or not os_meta.get("rank") or not os_meta.get("of"):
        return ""
    m, n, conf = int(os_meta["rank"]), int(os_meta["of"]), os_meta.get("confidence")
    k = n + 1 - m
    got = f" (confidence {100 * float(conf):.1f} %)" if conf is not None else ""
    if k == 1:
        return (f" At {integer(n)} cases that bound is the most extreme of the {integer(n)} "
                f"per-case extremes, X_({integer(m)}){got}: a row with basis order-statistic "
                "is a load of one case, whose case and time it gives.")
    return (f" At {integer(n)} cases that bound is the {_ordinal(k)} most extreme of the "
            f"{integer(n)} per-case extremes, X_({integer(m)}){got}; a design value is never "
            "less extreme than the observed extreme, so where X_(m) is less extreme the row "
            "gives the observed extreme (basis observed-extreme): a row with either basis is "
            "a load of one case, whose case and time it gives.")


def _ordinal(k: int) -> str:
    return f"{k}{'th' if 10 <= k % 100 <= 20 else {1: 'st', 2: 'nd', 3: 'rd'}.get(k % 10, 'th')}"


def _recontact_counts(data: CampaignData, ev: pd.DataFrame | None = None) -> pd.Series | None:
    """Recontacts per case id (the events table's 'recontacts' rows; ``ev``: that table
    when already read), or None when the event records no such row."""
    ev = data.events() if ev is None else ev
    if not len(ev) or "recontacts" not in set(ev["event"].astype(str)):
        return None
    return ev[ev["event"] == "recontacts"].drop_duplicates("case_id").set_index("case_id")["time"]


def _drop_back_cases(data: CampaignData) -> set:
    """Case ids with at least one recontact (empty without a 'recontacts' event row)."""
    rc = _recontact_counts(data)
    return set() if rc is None else set(rc.index[rc.to_numpy(float) > 0].astype(int))


def _interfaces_section(doc, data: CampaignData, summary):
    """Section 1, what a reviewer reads first: the campaign in three lines and the
    interface design-load tables with their flags."""
    sec = doc.section("interfaces", "Summary and interface design loads")
    if data.smoke:
        sec.blocks.append(Para("SMOKE RUN — reduced cases and settings; not for design use",
                               "banner"))
    for line in _campaign_lines(data, summary):
        sec.blocks.append(Para(line))
    names = I.interface_names(I.distinct(summary))
    if not names:
        sec.blocks.append(Para(
            "No interface items recorded (items.parquet has no interface column, or no "
            "item names an interface): the governing tables below rank all items.", "note"))
        return
    sec.blocks.append(Para(
        "Each side is a load sign (compression negative); a tension side that stays at "
        "or below zero, design value included, reads 'least compression' (the member is "
        "in compression in every case; 'least tension' likewise). The Basis and Method "
        "columns say which part of the design rule above gave each row. Observed extreme: the "
        "largest (max side) or smallest (min side) per-case extreme, with its case and "
        "time. Units in the Unit column; load factors in g."))
    for name in names:
        rows, flagged = interface_table_rows(summary, name)
        if not rows:
            continue
        title = _interface_title(summary, name)
        sub = doc.subsection("interface-" + re.sub(r"[^\w-]+", "-", name), title)
        cols = list(INTERFACE_COLUMNS)
        align = ["l", "l", "l", "r", "l", "l", "l", "l", "r", "r", "r", "r"]
        widths = [1.3, 2.4, 0.8, 0.95, 0.55, 0.75, 0.9, 1.2, 0.95, 0.45, 0.55, 0.4]
        if data.steady_state():   # every extreme a steady state: no time of the extreme
            k = cols.index("Time [s]")
            rows = [r[:k] + r[k + 1:] for r in rows]
            del cols[k], align[k], widths[k]
        doc.table(sub, f"Design loads at interface {title}: axial force, resultant and "
                       "per-plane shear and moment, equivalent axial loads and load factors "
                       "(values in the unit of the Unit column; Basis: "
                       "statistics.parquet design_basis_*; Method: design_method_*; "
                       "highlighted rows carry a flag"
                       + ("; steady-state extremes, no time" if data.steady_state() else "")
                       + ").", cols, rows, align, widths=widths, flagged=flagged)
        _label_notes(sub, summary, name)
        flagged_rows = [f"{r[1]} {r[2]}: {r[7]}" for r, fl in zip(rows, flagged) if fl]
        if flagged_rows:
            sub.blocks.append(Para(
                "Flagged design values (shown with FLAGGED; not a plain design value, "
                "review the item before use): " + "; ".join(flagged_rows) + ".", "warn"))
        if not data.steady_state():
            _concurrent_table(doc, sub, data, summary, name, title)


def _concurrent_table(doc, sub, data: CampaignData, summary, name: str, title: str):
    """The interface's concurrent load sets (:func:`concurrent_rows`) after its design
    table: what a stress check combines is the loads of one instant, not each load's own
    extreme."""
    columns, rows, missing, mismatched = concurrent_rows(data, summary, name)
    if len(columns) < 2 or not (rows or missing):  # one load (an axial-only event): no set
        return
    if not rows:
        sub.blocks.append(Para(
            f"Concurrent loads at {title}: no governing history holds them (cases "
            f"{', '.join(map(str, missing))}); `mcloads rerun DIR CASE` writes one.", "note"))
        return
    cols = ["Load", "Side", "Case", "Time [s]"] + [h for _, h in columns]
    body = [(load, side, integer(case), num(t))
            + tuple(num(got.get(c)) if c in got else "-" for c, _ in columns)
            for load, _item, _side, side, case, t, got in rows]
    n_val = len(columns)
    doc.table(sub, f"Concurrent loads at interface {title}: every load of the interface at "
                   "the instant of each headline row's observed extreme (its case and time "
                   "in the table above), from that case's governing rerun: the load set a "
                   "stress check combines. The governing load's own column is its observed "
                   "extreme; the other loads are what acted with it, not their own extremes "
                   "(values in the column's unit).",
              cols, body, ["l", "l", "r", "r"] + ["r"] * n_val,
              widths=[1.3, 0.85, 0.45, 0.55] + [round(6.9 / n_val, 2)] * n_val)
    notes = []
    if missing:
        notes.append(f"cases {', '.join(map(str, missing))} have no history at their "
                     "instant (rows left out; `mcloads rerun DIR CASE` writes one)")
    if mismatched:
        notes.append("the governing history does not reproduce the observed extreme for "
                     + "; ".join(f"{i} in case {c} ({num(v)} against {num(x)})"
                                 for i, c, v, x in mismatched)
                     + ": the rerun differs from the campaign, do not use these rows")
    if notes:
        sub.blocks.append(Para("Concurrent loads: " + "; ".join(notes) + ".",
                               "warn" if mismatched else "note"))


def _interface_detail_section(doc, data: CampaignData, summary, html, pdf):
    """Section 3: per interface, the exceedance of its headline loads; then the
    distributions (histogram, probability plot) of the governing items, the interface
    design values against N, and the governing cases' histories."""
    doc.section("interface-detail", "Interface loads: exceedance, distributions, "
                                    "convergence, histories")
    for name in I.interface_names(I.distinct(summary)):
        sub = doc.subsection("interface-exceedance-" + re.sub(r"[^\w-]+", "-", name),
                             f"Exceedance at {_interface_title(summary, name)}")
        _interface_exceedance(doc, sub, data, summary, name, html, pdf)
    _peak_phase_table(doc, data, summary)
    shown = I.distinct(summary)
    _distributions(doc, data, shown, html, pdf)
    _interface_convergence(doc, data, shown, html, pdf)
    _governing_histories(doc, data, summary, html, pdf)


def _interface_exceedance(doc, sec, data: CampaignData, summary, name: str, html, pdf):
    """Exceedance of the interface's headline loads (P both sides, resultant V and M, PEQ):
    the cases, the chosen fit and the design value against the target exceedance."""
    heads = I.headline_items(summary, name)
    if not len(heads):
        return
    ext = data.extrema_for(list(heads["item"]))
    if not len(ext):
        return
    p = float(_pc(data)[0])
    panels = []
    for i in heads.index:
        row = heads.loc[i]
        for side in I.sides_of(row["kind"], row):
            vals = ext.loc[ext["item"] == row["item"], side].to_numpy(float)
            panels.append((f"{I.load_text(row['kind'], row, side)} ({row['item']}, "
                           f"{I.side_text(row['kind'], side, row)})", row.get("unit", ""), vals,
                           row, side))
    _fig(doc, sec, F.exceedance(panels, p),
         f"Interface {_interface_title(summary, name)}: exceedance probability of the "
         "per-case extremes (max side P[X > x], min side P[X < x], log scale; Hazen "
         "plotting positions), the chosen fit's exceedance curve where statistics.parquet "
         f"holds its parameters, the design value (dashed) and the target exceedance 1 - P "
         f"= {1 - p:.3g} (dotted): the design value sits where the fit crosses the target "
         "for a fitted basis, beyond it by the confidence margin.", html, pdf)


PEAK_PHASES = (("buildup", "Pad buildup (before release)"),
               ("release", "Release to liftoff"),
               ("free", "After liftoff"),
               ("recontact", "Recontact (on the launcher again until re-liftoff)"))
"""Phases of a liftoff case, from its events (``release``, ``liftoff``, ``recontact:k`` /
``reliftoff:k``): where each case's peak of a load falls."""


def event_times(events: pd.DataFrame) -> pd.DataFrame:
    """events.parquet rows as one row per case, one column per event [s]."""
    return events.pivot_table(index="case_id", columns="event", values="time",
                              aggfunc="first")


def peak_phases(ext: pd.DataFrame, ev: pd.DataFrame, side: str) -> pd.Series:
    """The phase (a :data:`PEAK_PHASES` key) of each row's ``t_{side}`` in its case
    (``ev``: :func:`event_times`); None where the case lacks a ``release`` or ``liftoff``
    event."""
    if "release" not in ev.columns or "liftoff" not in ev.columns:
        return pd.Series([None] * len(ext), index=ext.index, dtype=object)
    cid = ext["case_id"].to_numpy()
    t = ext[f"t_{side}"].to_numpy(float)
    rel = ev["release"].reindex(cid).to_numpy(float)
    lift = ev["liftoff"].reindex(cid).to_numpy(float)
    out = np.where(t < rel, "buildup", np.where(t < lift, "release", "free")).astype(object)
    for c in ev.columns:
        if str(c).startswith("recontact:"):
            k = str(c).split(":", 1)[1]
            on = ev[c].reindex(cid).to_numpy(float)
            off = ev[f"reliftoff:{k}"].reindex(cid).to_numpy(float) \
                if f"reliftoff:{k}" in ev.columns else np.full(len(cid), np.inf)
            off = np.where(np.isfinite(off), off, np.inf)
            out[(t >= on) & (t < off)] = "recontact"
    out[~(np.isfinite(rel) & np.isfinite(lift) & np.isfinite(t))] = None
    return pd.Series(out, index=ext.index, dtype=object)


def _count_share(k: int, n: int) -> str:
    """'k (s %)' with s rounded, '< 1 %' for a few cases of many."""
    share = 100.0 * k / n if n else 0.0
    return f"{integer(k)} ({'< 1' if 0 < share < 0.5 else f'{share:.0f}'} %)"


def _peak_phase_table(doc, data: CampaignData, summary):
    """Where the interface peaks happen (liftoff): per headline load and side, the cases
    whose peak falls in each phase, and the phase of the governing case."""
    names = I.interface_names(I.distinct(summary))
    events = data.events()
    if not names or not len(events) or not {"release", "liftoff"} <= set(events["event"]):
        return
    heads = pd.concat([I.headline_items(summary, n) for n in names])
    ext = data.extrema_for(list(heads["item"]))
    if not len(ext):
        return
    rows, times = [], event_times(events)
    for i in heads.index:
        row = heads.loc[i]
        e = ext[ext["item"] == row["item"]]
        for side in I.sides_of(row["kind"], row):
            ph = peak_phases(e, times, side)
            if ph.isna().all():
                continue
            counts = ph.value_counts()
            n = int(ph.notna().sum())
            gov = e.loc[e[side].idxmax() if side == "max" else e[side].idxmin()]
            gph = dict(PEAK_PHASES).get(ph.loc[gov.name], "—")
            rows.append([f"{I.load_text(row['kind'], row, side)} ({row['item']})",
                         I.side_text(row["kind"], side, row)]
                        + [_count_share(int(counts.get(k, 0)), n) for k, _ in PEAK_PHASES]
                        + [f"{gph}, case {integer(gov['case_id'])} at {num(gov[f't_{side}'])}"])
    if not rows:
        return
    sub = doc.subsection("interface-phases", "Where the interface peaks happen")
    doc.table(sub, "Cases whose peak of each interface load falls in each phase of the "
                   "liftoff (events.parquet: before release, from release to liftoff, after "
                   "liftoff, or on the launcher again between a recontact and its "
                   "re-liftoff), and the phase, case and time [s] of the observed extreme.",
              ["Load (item)", "Side"] + [label for _k, label in PEAK_PHASES]
              + ["Observed extreme in"], rows,
              ["l", "l", "r", "r", "r", "r", "l"],
              widths=[2.6, 0.8, 1.0, 1.0, 1.0, 1.1, 1.9])


def _label_notes(sec, summary: pd.DataFrame, name: str):
    """The items.parquet labels the table shortened, once each, in a note."""
    d = I.interface_items(summary, name)
    labs = [(str(r["item"]), I.text(r, "label")) for _, r in d.iterrows()]
    pre = _common_prefix([x for _, x in labs])
    full = [(i, x[len(pre):] if pre and x.startswith(pre) else x) for i, x in labs if x]
    full = [(i, x) for i, x in full if x != _short_label(x)]
    if full:
        sec.blocks.append(Para(f"Item definitions ({pre.strip() or name}; items.parquet "
                               "label): " + "; ".join(f"{i}: {x}" for i, x in full) + ".",
                               "note"))


ENVELOPE_TABLE_DIRS = (0, 45, 90, 135, 180, 225, 270, 315)


def _envelope_points(env: pd.DataFrame) -> pd.DataFrame:
    """The rows nearest 0, 45, ..., 315 deg (one each, distinct)."""
    d = pd.to_numeric(env["direction_deg"], errors="coerce").to_numpy(float) % 360.0
    idx = []
    for a in ENVELOPE_TABLE_DIRS:
        if not np.isfinite(d).any():
            break
        diff = np.abs((d - a + 180.0) % 360.0 - 180.0)
        k = int(np.nanargmin(diff))
        if diff[k] <= 22.5 and env.index[k] not in idx:
            idx.append(env.index[k])
    return env.loc[idx]


def _envelopes_section(doc, data: CampaignData, summary, html, pdf):
    env = data.envelopes()
    if env is None or not len(env) or "base" not in env.columns:
        return
    sec = doc.subsection("interface-envelopes", "Time-consistent design envelopes")
    p, c = _pc(data)
    sec.blocks.append(Para(
        "Bivariate design envelopes (envelopes.parquet): for each direction the load "
        "component along it, pitch cos(theta) + yaw sin(theta) (theta from pitch toward "
        "yaw), is taken at each time step of "
        "each case (time-consistent: both components at the same instant), its per-case "
        f"maximum bounded by the design rule (P = {p} / C = {c}); the design envelope joins "
        "the design points (point_x = pitch, point_y = yaw: the vertex of the envelope "
        "on each direction's support line) in order of direction, the observed envelope "
        "the maxima over cases."))
    groups = [(f"{b}" + (f" (interface {I.text(e.iloc[0], 'interface')})"
                         if I.text(e.iloc[0], "interface") else ""),
               e.sort_values("direction_deg", kind="mergesort"))
              for b, e in env.groupby("base", sort=False)]
    _fig(doc, sec, F.design_envelopes(groups),
         "Design envelopes (solid; the design points point_x, point_y in order of "
         "direction) and observed envelopes (dashed; maximum over cases) per base, in the "
         "unit of each panel's axes; + the origin.", html, pdf)
    for title, e in groups:
        base = str(e["base"].iloc[0])
        unit = str(e["unit"].iloc[0]) if "unit" in e.columns else ""
        rows = []
        for r in _envelope_points(e).itertuples():
            rows.append((f"{float(r.direction_deg):g}", num(getattr(r, "design", np.nan)),
                         str(getattr(r, "design_basis", "") or "—"),
                         num(getattr(r, "observed", np.nan)),
                         integer(getattr(r, "observed_case", np.nan)),
                         num(getattr(r, "observed_time", np.nan)),
                         num(getattr(r, "point_x", np.nan)),
                         num(getattr(r, "point_y", np.nan)), integer(getattr(r, "n", np.nan))))
        if rows:
            u = unit_label(unit)
            doc.table(sec, f"{title}: design points at 45 deg steps (envelopes.parquet; "
                           f"values {u}).",
                      ["Direction [deg]", f"Design {u}", "Basis", f"Observed {u}", "Case",
                       "Time [s]", f"Point pitch {u}", f"Point yaw {u}", "N"], rows,
                      ["r", "r", "l", "r", "r", "r", "r", "r", "r"],
                      widths=[0.9, 1.0, 1.1, 1.0, 0.5, 0.6, 1.0, 1.0, 0.5])
        ws = [str(w) for w in e.get("warnings", pd.Series(dtype=str)).dropna()
              if str(w).strip()]
        if ws:
            sec.blocks.append(Para(f"{base}: " + "; ".join(dict.fromkeys(ws)), "warn"))


def _interface_convergence(doc, data: CampaignData, summary, html, pdf):
    """Design value against N with its band, one small-multiple figure per interface."""
    names = I.interface_names(I.distinct(summary))
    if not names:
        return
    heads = {n: I.headline_items(summary, n) for n in names}
    items = sorted({str(i) for h in heads.values() for i in h["item"]})
    conv = data.convergence_for(items) if items else None
    if conv is None or not len(conv) or "statistic" not in conv.columns:
        return
    conv = conv[conv["statistic"] == "design"]
    if not len(conv):
        return
    sec = doc.subsection("statistics-interface-convergence",
                         "Convergence of the interface design values")
    for name in names:
        panels = []
        for i in heads[name].index:
            row = heads[name].loc[i]
            for side in I.sides_of(row["kind"], row):
                cc = conv[(conv["item"] == row["item"]) & (conv["side"] == side)]
                if len(cc):
                    panels.append((f"{I.load_text(row['kind'], row, side)} "
                                   f"({row['item']}, {side})", row.get("unit", ""), cc))
        if panels:
            _fig(doc, sec, F.design_convergence(panels),
                 f"Interface {_interface_title(summary, name)}: design value against the "
                 "number of cases N (convergence.parquet statistic 'design'; band: lo-hi), "
                 "one line per part of the design rule (basis: small-n normal bound below "
                 "100 cases, fitted GEV pivot or normal bound, order statistic from the "
                 "order-statistic N): a change of basis is a step of the rule, not a "
                 "trend. Prefixes of 100-399 cases other than the last are not computed "
                 "(each needs its own GEV pivot tables).",
                 html, pdf)


def _folded_note(sec, summary: pd.DataFrame, show: int = 8):
    """Zero and duplicate items, once, compactly (they appear in no table)."""
    zero, dup = I.folded(summary)
    n_dir = int(I.is_directional(summary).sum())
    parts = []
    if zero:
        parts.append(f"{integer(len(zero))} numerically zero items (no fit, no table): "
                     + ", ".join(zero[:show]) + (f", and {integer(len(zero) - show)} more"
                                                 if len(zero) > show else ""))
    if dup:
        parts.append(f"{integer(len(dup))} exact duplicates folded into the item they "
                     "duplicate: " + ", ".join(f"{a} = {b}" for a, b in dup[:show])
                     + (f", and {integer(len(dup) - show)} more" if len(dup) > show else ""))
    if n_dir:
        parts.append(f"{integer(n_dir)} directional :dirNNN items (in the design envelopes, "
                     "not in per-item tables)")
    if parts:
        sec.blocks.append(Para("Items left out of the tables: " + "; ".join(parts)
                               + " (all in statistics.parquet).", "note"))


# -- event-specific sections ------------------------------------------------------------------
COMBINATION_COLUMNS = [
    # (column, label, unit or None for the station unit, one-sentence meaning)
    ("node", "Node", "-", "Model node of the interface station."),
    ("station", "Station", "in", "Vehicle station of the interface (nose at the low station)."),
    ("n_cases", "N", "-", "Number of cases N the maneuvering statistics are taken over."),
    ("factor", "k(N)", "-",
     "Two-sided small-sample tolerance factor k(N) for the campaign's probability and "
     "confidence (4.597 for N = 10, T96's 4.6)."),
    ("mean_man_yaw", "Mbar_m yaw", None,
     "Mean over cases of each case's absolute maximum yaw maneuvering moment (T96's "
     "'mean', Eq A1)."),
    ("mean_man_pitch", "Mbar_m pitch", None,
     "Mean over cases of each case's absolute maximum pitch maneuvering moment (Eq A1)."),
    ("sigma_man_yaw", "sigma_m yaw", None,
     "Sample standard deviation over cases of the yaw maneuvering peaks."),
    ("sigma_man_pitch", "sigma_m pitch", None,
     "Sample standard deviation over cases of the pitch maneuvering peaks."),
    ("dispersed_yaw", "Mtil yaw", None,
     "Dispersed part k(N) sigma_m in yaw, root-sum-squared over the dynamic components "
     "(only the maneuver here, Eqs A2-A4)."),
    ("dispersed_pitch", "Mtil pitch", None,
     "Dispersed part k(N) sigma_m in pitch, root-sum-squared over the dynamic components."),
    ("stel_yaw", "STEL yaw", None,
     "Yaw static-elastic (balanced STEL) moment: the campaign mean of the STEL peaks "
     "(ASSUMPTION: stands for the launch-day STEL)."),
    ("stel_pitch", "STEL pitch", None,
     "Pitch static-elastic (balanced STEL) moment: the campaign mean of the STEL peaks."),
    ("point_yaw", "Design point yaw", None,
     "Yaw component of the point of the ellipse farthest from the origin (Eq A5)."),
    ("point_pitch", "Design point pitch", None,
     "Pitch component of the point of the ellipse farthest from the origin (Eq A5)."),
    ("total_moment", "M_T", None,
     "Total design bending moment: the largest resultant |M_stel + Mhat| over the ellipse "
     "centred on the STEL point with semi-axes Mbar + Mtil per plane (Eq A5)."),
]
COMBINATION_CHUNK = 4      # stations per table


def _combination_section(doc, data: CampaignData, summary, html, pdf):
    comb = data.combination
    if comb is None:
        return
    sec = doc.section("combination", "Load combination (T96 App. A)")
    meta = data.combination_meta
    how = str(meta.get("method", "T96 App. A"))
    pc = (f"P = {meta['probability']}, confidence {meta['confidence']}"
          if "probability" in meta and "confidence" in meta else "")
    sec.blocks.append(Para(
        f"Titan IV combination per interface station (combination.parquet: {how}"
        + (f"; {pc}" if pc else "") + "). Means of the dynamic components add, their "
        "dispersed parts k(N) sigma root-sum-square (Eqs A1-A4); the total moment M_T is "
        "the largest resultant over the ellipse centred on the static-elastic (STEL) "
        "point with semi-axes mean + dispersed in each plane (Eq A5). The maneuver is the "
        "only dynamic component this event computes."))
    if not len(comb):
        sec.blocks.append(Para("combination.parquet has no rows (no interface stations "
                               "with maneuvering and STEL items).", "note"))
        return
    comb = comb.sort_values("station", kind="mergesort") if "station" in comb.columns \
        else comb
    _combination_design_values(doc, data, summary, comb)
    cols = [c for c in COMBINATION_COLUMNS if c[0] in comb.columns]
    tab = doc.subsection("combination-table", "Combination per station")
    for k in range(0, len(comb), COMBINATION_CHUNK):
        part = comb.iloc[k:k + COMBINATION_CHUNK]
        rows = []
        for c, label, unit, _m in cols:
            cells = []
            for r in part.itertuples():
                v = getattr(r, c)
                cells.append(integer(v) if c == "n_cases" else
                             str(v) if c == "node" else num(v))
            u = unit or (part["unit"].iloc[0] if "unit" in part.columns else "")
            rows.append([label, u or "-"] + cells)
        doc.table(tab, "T96 App. A load combination, one column per interface station "
                       "(combination.parquet; values in the unit of the Unit column).",
                  ["Quantity", "Unit"] + [str(x) for x in part["item"]], rows,
                  ["l", "l"] + ["r"] * len(part),
                  widths=[1.6, 0.6] + [1.4] * len(part))
    doc.table(tab, "Columns of combination.parquet.", ["Column", "Shown as", "Meaning"],
              [(c, label, m) for c, label, _u, m in cols], ["l", "l", "l"],
              widths=[1.0, 1.0, 8])
    fig_sec = doc.subsection("combination-planes", "Pitch/yaw moment plane per station")
    _fig(doc, fig_sec, F.combination_planes(comb),
         "T96 App. A in the yaw/pitch bending-moment plane, per interface station: the "
         "STEL point (dot), the ellipse centred on it with semi-axes mean + dispersed "
         "maneuvering moment per plane (solid), the design point farthest from the origin "
         "(star, joined to the origin) and the circle |M| = M_T through it (dashed).",
         html, pdf)


def combination_rows(comb: pd.DataFrame, summary: pd.DataFrame, ext: pd.DataFrame) -> list:
    """Per station: the statistical design value of the total resultant moment beside the
    T96 M_T. ``ext``: the per-case extrema of the resultant items. Each row: (station
    row, statistics row or None, observed per-case maxima, cases above M_T)."""
    st = summary.set_index("item")
    out = []
    for r in comb.itertuples():
        res = f"{r.item}:res"
        row = st.loc[res] if res in st.index else None
        peaks = ext.loc[ext["item"] == res, "max"].to_numpy(float) if len(ext) else np.zeros(0)
        out.append((r, row, peaks, int(np.sum(peaks > float(r.total_moment)))))
    return out


def _combination_design_values(doc, data: CampaignData, summary, comb: pd.DataFrame):
    """Which of the two values is the design value, and why (issue: one design value per
    load)."""
    sub = doc.subsection("combination-design", "Design value per station: statistical "
                                               "vs T96 M_T")
    ext = data.extrema_for([f"{i}:res" for i in comb["item"]])
    rows = combination_rows(comb, summary, ext if ext is not None else pd.DataFrame())
    p, c = _pc(data)
    cells, above = [], []
    for r, row, peaks, n_above in rows:
        design = _design_cell(row, "max") if row is not None else "—"
        basis = _basis_of(row, "max") if row is not None else "—"
        obs = num(row["max"]) if row is not None else "—"
        case = integer(row["max_case"]) if row is not None else "—"
        dv = _f(row["design_max"]) if row is not None else np.nan
        ratio = num(100.0 * r.total_moment / dv) if np.isfinite(dv) and dv > 0 else "—"
        cells.append((f"{r.item}:res", num(r.station), str(r.unit), design, basis, obs, case,
                      num(r.total_moment), ratio, f"{integer(n_above)} of {integer(peaks.size)}"))
        if n_above:
            above.append(f"{r.item} ({integer(n_above)} of {integer(peaks.size)} cases, "
                         f"largest {num(np.max(peaks))} against M_T {num(r.total_moment)})")
    sub.blocks.append(Para(
        f"The design value is the statistical one: the P = {p} / C = {c} bound, by the "
        "design rule of every other load, of each case's largest total resultant bending "
        "moment (pseudostatic plus maneuvering, pitch and yaw at the same instant: the "
        "':res' item of Section 1). The T96 App. A total moment M_T is shown beside it for "
        "comparison, not as a design value: it combines the maneuvering part's mean and "
        "k(N) sigma with the static-elastic (STEL) moment held at the campaign mean, which "
        "stands for the STEL of one launch-day wind. It therefore leaves out the "
        "wind-to-wind dispersion of the quasi-static load that the campaign samples; the "
        "statistical value covers it. M_T is the day-of-launch check, where the measured "
        "wind's STEL replaces the campaign mean."))
    doc.table(sub, "Design value (statistical, statistics.parquet) and the T96 combination "
                   "(combination.parquet) per interface station, resultant bending moment "
                   "(values in the unit of the Unit column; Cases above M_T: cases whose "
                   "observed resultant exceeds M_T).",
              ["Item", "Station [in]", "Unit", "Design value", "Basis", "Observed max",
               "Case", "T96 M_T", "M_T / design [%]", "Cases above M_T"], cells,
              ["l", "r", "l", "r", "l", "r", "r", "r", "r", "r"],
              widths=[1.6, 0.7, 0.6, 1.0, 0.9, 1.0, 0.5, 1.0, 0.9, 0.9])
    if above:
        sub.blocks.append(Para("M_T does not bound the campaign's own cases at " +
                               "; ".join(above) + ": it is not a design value for the "
                               "sampled winds.", "warn"))


BASE_MOMENT_LABEL = "Base moment (launcher spring moment)"  # = mcloads.campaign.store's (tested)

GROUND_PLANES = [("drag", None, "Drag", "steady drag plus the 3-sigma gust, along the wind"),
                 ("lift", None, "Lift", "harmonic vortex-shedding load, across the wind"),
                 ("resultant", "combined", "Resultant (combined probability)",
                  "farthest point of the P ellipse, r = 3.44"),
                 ("resultant", "equal_probability", "Resultant (equal probability)",
                  "hypot(|steady| + 3 sigma_D, vortex)")]


def _ground_winds_section(doc, data: CampaignData, summary):
    if "base" not in summary.columns:
        return
    if "label" not in summary.columns:
        return
    s = summary[summary["label"].fillna("").astype(str).str.startswith(BASE_MOMENT_LABEL)]
    if not len(s):
        return
    base = str(s["base"].iloc[0])
    sec = doc.section("ground-winds", "Ground winds: base moment")
    has_bounds = np.isfinite(s["design_max"]).any()
    sec.blocks.append(Para(
        f"Design values of the base moment {base} (launcher spring moment) on the "
        "pad, per component: drag and lift, and the two resultants of S66 3.3.3 (see "
        "docs/winds.md). Steady-state loads: no time of the extreme. "
        + ("Design bound: the statistics' P/confidence bound of the per-case extremes."
           "" if has_bounds else
           "No statistics: the maximum over cases is shown instead of a design bound.")))
    rows = []
    for plane, part, label, meaning in GROUND_PLANES:
        m = s[s["plane"] == plane]
        if part is not None:
            m = m[m["part"].fillna("") == part]
        if not len(m):
            continue
        r = m.iloc[0]
        side = r["side"]
        rows.append((label, r["item"], r["unit"] or "-",
                     num(r.get(f"design_{side}")) if has_bounds else "—",
                     _method_of(r, side) if has_bounds else "—",
                     num(r.get(side)), integer(r.get(f"{side}_case")),
                     num(r.get(f"mean_{side}")), meaning))
    if not rows:
        return
    doc.table(sec, f"Base moment {base}: design values per component (governing "
                   "side; values in the unit of the Unit column; resultants are "
                   "magnitudes, max side only).",
              ["Component", "Item", "Unit", "Design bound", "Bound method",
               "Max over cases", "Case", "Mean", "Meaning"], rows,
              ["l", "l", "l", "r", "l", "r", "r", "r", "l"],
              widths=[1.6, 1.7, 0.55, 0.9, 0.9, 0.9, 0.45, 0.8, 2.6])


DROP_BACK_PLANES = ("axial", "resultant", "combined")
"""Interface items the drop-back table shows: axial forces, resultants, equivalent axial
loads and the axial load factors (per-plane items are in the interface tables)."""


def _drop_back_section(doc, data: CampaignData, summary):
    """Cases that fall back onto the launcher (``recontacts`` > 0 in the events table):
    how many, and the interface loads over all cases, without and with recontact."""
    ev = data.events()
    rc = _recontact_counts(data, ev)
    if rc is None:
        return
    back = set(rc.index[rc.to_numpy(float) > 0].astype(int))
    n_all = int(rc.size)
    sec = doc.section("drop-back", "Drop-back: cases that fall back onto the launcher")
    if not back:
        sec.blocks.append(Para(f"No case of the {integer(n_all)} falls back onto the launcher "
                               "after liftoff (no recontact).", "note"))
        return
    s = summary
    if "interface" in s.columns:
        s = s[(s["interface"].fillna("").astype(str) != "")
              & (s["part"].fillna("total") == "total")
              & s["plane"].isin(DROP_BACK_PLANES)]
    s = I.one_sided(I.distinct(s))  # the interface table's side where a load has one
    extra = {}
    for name in ("impact_velocity", "launcher_force_peak"):
        v = ev[ev["event"].astype(str).str.startswith(name + ":")]["time"].to_numpy(float)
        if v.size:
            extra[name] = v
    vel = system_unit("velocity", data.units) or ""
    force = system_unit("force", data.units) or ""
    detail = "".join(
        f" Largest {what}: {num(np.max(np.abs(v)))} {unit_label(u)} over {integer(v.size)} "
        "recontacts."
        for what, v, u in (("impact (closing) velocity", extra.get("impact_velocity"), vel),
                           ("launcher force at a recontact", extra.get("launcher_force_peak"),
                            force))
        if v is not None)
    sec.blocks.append(Para(
        f"{integer(len(back))} of {integer(n_all)} cases ({100 * len(back) / max(n_all, 1):.1f} "
        "%) fall back onto the launcher after liftoff (at least one recontact, events table "
        "'recontacts'). Their loads are part of every statistic above; the table shows the "
        "interface loads' observed extremes over all cases, over the cases without "
        "recontact, and over those with one, so a reviewer sees whether the drop-back "
        "cases govern." + detail, "warn"))
    if not len(s):
        return
    ext = data.extrema_for(list(s["item"]))
    if not len(ext):
        return
    ext["back"] = ext["case_id"].astype(int).isin(back)
    cond = data.dropback
    cond = (cond.set_index(["item", "side", "subset"]) if cond is not None and len(cond)
            else None)

    def design(item, side, subset):
        if cond is None or (item, side, subset) not in cond.index:
            return "—"
        v = cond.loc[(item, side, subset)]
        v = v.iloc[0] if isinstance(v, pd.DataFrame) else v
        return num(v["design"]) if np.isfinite(_f(v["design"])) else "—"
    n_of = ({sub: int(g["n"].iloc[0]) for sub, g in data.dropback.groupby("subset")}
            if cond is not None else {})
    rows = []
    m_tail = max(3, int(np.ceil(TAIL_SHARE_FRACTION * n_all)))
    for r in s.itertuples():
        side = getattr(r, "side", "max")
        e = ext[ext["item"] == r.item].sort_values("case_id", kind="stable")
        col = e[side].to_numpy(float)
        pick = np.nanmax if side == "max" else np.nanmin
        vals = []
        for mask in (np.ones(len(e), bool), ~e["back"].to_numpy(), e["back"].to_numpy()):
            vals.append(num(pick(col[mask])) if mask.any() else "—")
        k = int(np.nanargmax(col) if side == "max" else np.nanargmin(col))
        gov = int(e["case_id"].iloc[k])
        share = tail_share(col, e["back"].to_numpy(), side, m_tail)
        row = [r.item, f'{_short_label(str(getattr(r, "label", "") or ""))} {unit_label(str(r.unit))}', side,
               *vals, f"{gov}{' (drop-back)' if gov in back else ''}",
               f"{100 * share:.0f} %" if np.isfinite(share) else "—"]
        if cond is not None:
            row += [design(r.item, side, sub) for sub in ("all", "no_recontact", "recontact")]
        rows.append(row)
    pc = _pc(data)
    cols = ["Item", "Label [unit]", "Side", "All cases", "No recontact", "Recontact",
            "Governing case", "Drop-back in tail"]
    align = ["l", "l", "l", "r", "r", "r", "l", "r"]
    widths = [2.0, 3.4, 0.55, 1.0, 1.05, 1.05, 1.2, 0.9]
    if cond is not None:
        cols += [f"Design, all (n = {integer(n_of.get('all'))})",
                 f"Design, no recontact (n = {integer(n_of.get('no_recontact'))})",
                 f"Design, recontact (n = {integer(n_of.get('recontact'))})"]
        align += ["r", "r", "r"]
        widths = [1.5, 2.5, 0.55, 0.85, 0.95, 0.95, 1.0, 0.8, 1.05, 1.05, 1.05]
    doc.table(sec, "Interface loads over all cases, without and with recontact: observed "
                   "extremes of the per-case extremes (the side of the interface table: PEQ "
                   "compression min, PEQ tension and resultants max; a signed load its "
                   "governing side); drop-back in tail: the "
                   f"share of the side's {integer(m_tail)} most extreme cases ({100 * TAIL_SHARE_FRACTION:g} "
                   "% of the cases, at least 3) that fall back; and, where the "
                   f"statistics wrote dropback.parquet, the P{pc[0]}/{pc[1]} design value of "
                   "the same rule over each subset (n: its case count; a conditional value: "
                   "the recontact subset is a small sample); values in the unit in brackets after "
                   "the label.",
              cols, rows, align, widths=widths)
    n_os = order_statistic_cases(float(pc[0]), float(pc[1]))
    if n_all < n_os:
        sec.blocks.append(Para(
            f"{integer(n_all)} cases is below the {integer(n_os)} of the distribution-free "
            f"P{pc[0]}/{pc[1]} bound, so the design values above are model-based (basis "
            "fitted or small-n), fitted to every case. Where the drop-back cases make the "
            "tail of a load, the tail is a sub-population such a fit does not represent: on "
            "the embedded default vehicle, the sides whose most extreme cases of a "
            "10,000-case campaign were all drop-back cases (both interfaces' axial "
            "compression, the axial load factors) were covered by the rule in 70-95 % of "
            f"100- to 500-case campaigns instead of the stated {100 * float(pc[1]):g} % "
            "(docs/statistics.md, 'Coverage on the default vehicle'); the drop-back share "
            "column above is this campaign's own indication (noisy: a few cases). For "
            f"sign-off, run at least {integer(n_os)} cases.", "warn"))


TAIL_SHARE_FRACTION = 0.02
"""The drop-back table's tail: the 2 % most extreme cases of a side (at least 3)."""


def tail_share(values, back, side: str, m: int) -> float:
    """Share of the ``m`` most extreme of ``values`` (per-case extremes of one side, case-id
    order; NaN = missing) whose case is flagged in ``back``; ties go to the lower case id.
    NaN when no value is finite."""
    v = np.asarray(values, float)
    ok = np.isfinite(v)
    if not ok.any():
        return float("nan")
    u = np.where(ok, v if side == "max" else -v, -np.inf)
    top = np.argsort(-u, kind="stable")[:min(m, int(ok.sum()))]
    return float(np.mean(np.asarray(back, bool)[top]))


def order_statistic_cases(p: float, confidence: float) -> int:
    """The smallest N whose sample maximum is a P/C upper bound: 1 - p^N >= confidence (the
    campaign's ``tolerance.min_cases_for_max``; 1,705 at P99.865/90)."""
    return int(np.ceil(np.log1p(-confidence) / np.log(p) - 1e-9))


WORST_SETTINGS_ROWS = 8
"""Deterministic cases whose settings are listed (the most often governing first)."""


def worst_excursion(design: float, nominal: float, worst: float) -> float:
    """(design - nominal) / (worst - nominal): the statistical design value's excursion
    from the nominal case as a fraction of the worst-on-worst one (NaN when the worst does
    not move from nominal)."""
    span = worst - nominal
    if not (np.isfinite(span) and abs(span) > 1e-9 * max(abs(worst), abs(nominal))):
        return float("nan")
    return (design - nominal) / span


def _worst_section(doc, data: CampaignData, summary):
    """Worst-on-worst reference (``worst_case.parquet``) against the statistical design
    values of the interface items."""
    t, meta = data.worst_case, data.worst_case_meta
    if t is None:
        if data.smoke:
            sec = doc.section("worst-on-worst", "Worst-on-worst reference")
            sec.blocks.append(Para("Not run for a smoke campaign (a full run writes "
                                   "worst_case.parquet with its statistics).", "note"))
        return
    sec = doc.section("worst-on-worst", "Worst-on-worst reference vs statistical design values")
    if meta.get("not_built"):
        sec.blocks.append(Para(f"Not built: {meta['not_built']}.", "note"))
        return
    p_lim = float(meta.get("probability", 0.99865))
    facs = meta.get("factors", []) or []
    n_dir = int(meta.get("directions", 16))
    n1, n2 = int(meta.get("stage1_cases", 0)), int(meta.get("combined_cases", 0))
    pc = _pc(data)
    n_inputs = sum(len(f.get("names", [])) for f in facs)
    sec.blocks.append(Para(
        "S66 Sec. 4.5 recommends checking the statistical loads against the deterministic "
        "combination of the dispersions. Each sampled input is set at its limits — the "
        f"P{100 * (1 - p_lim):.4g} and P{100 * p_lim:.6g} quantiles of its marginal (the "
        "campaign's design probability; 3 sigma for a normal), every choice of a discrete "
        f"input (the booster curves jointly: the pairing is itself a driver), {n_dir} "
        "directions of a cyclic angle — one at a time from the nominal case (medians, most "
        f"probable choices): {integer(n1)} cases. Then, per interface item and side, every "
        "input takes its most adverse limit for that load and the combined case runs "
        f"({integer(n2)} distinct combined cases). 'Worst-on-worst' is the most adverse "
        "value over all these deterministic cases; 'superposed' adds the one-at-a-time "
        "increments to the nominal value (S66 4.5.3; exact for a linear response). Rank "
        "correlations between inputs are not applied. The last two columns give the "
        f"statistical design value's (P{pc[0]}/{pc[1]}) excursion from nominal as a "
        "percentage of the worst-on-worst and of the superposed excursion: far below 100 % "
        "means the statistical value is well inside the deterministic combination of all "
        "limits at once (all limits together are far rarer than the design probability); "
        "near or above 100 % means the deterministic combination does not bound the "
        "response (not monotone in the inputs) or the small-sample bound is wide. "
        f"{integer(n_inputs)} inputs varied (every sampled input but the constants; the "
        "settings of the governing deterministic cases follow the tables).", "note"))
    st = summary.drop_duplicates("item").set_index("item") if summary is not None and len(summary) else None
    itf = (st["interface"].fillna("").astype(str) if st is not None and "interface" in st.columns
           else pd.Series(dtype=object))
    cases, beyond, blocks = {}, [], {}
    for r in t.itertuples():
        design = observed = float("nan")
        design_txt, flagged = "—", False
        if st is not None and r.item in st.index:
            srow = st.loc[r.item]
            design = _f(srow.get(f"design_{r.side}"))
            observed = _f(srow.get(r.side))
            flagged = I.is_flagged(srow, r.side)
            design_txt = _design_cell(srow, r.side) if np.isfinite(design) else "—"
        # a flagged (beyond-10x) value is not a design value: no ratio
        ratio = float("nan") if flagged else worst_excursion(design, r.nominal, r.worst)
        r_sup = float("nan") if flagged else worst_excursion(design, r.nominal, r.superposed)
        sign = 1.0 if r.side == "max" else -1.0
        if np.isfinite(observed) and sign * observed > sign * r.worst:
            beyond.append(f"{r.item} {r.side} (observed {num(observed)}, worst-on-worst "
                          f"{num(r.worst)} {unit_label(str(r.unit))})")
        cases[int(r.worst_case)] = cases.get(int(r.worst_case), 0) + 1
        nominal = 0.0 if abs(r.nominal) <= 1e-9 * abs(r.worst) else r.nominal  # round-off zero
        blocks.setdefault(str(itf.get(r.item, "")), []).append(
            (r, [r.side, unit_label(str(r.unit)), num(nominal),
                 num(observed) if np.isfinite(observed) else "—", design_txt,
                 f"{num(r.worst)} ({integer(r.worst_case)})", num(r.superposed),
                 f"{100 * ratio:.0f}" if np.isfinite(ratio) else "—",
                 f"{100 * r_sup:.0f}" if np.isfinite(r_sup) else "—"]))
    if beyond:
        sec.blocks.append(Para(
            f"{integer(len(beyond))} interface load(s) have an observed campaign case beyond "
            "the worst-on-worst value: the response is not monotone in the inputs "
            "(timing interactions), so combining limits does not bound it: "
            + "; ".join(beyond) + ".", "warn"))
    for name, rows in blocks.items():
        pre = _common_prefix([str(r.label) for r, _ in rows])
        title = _interface_title(summary, name) if name else "Items"
        doc.table(sec, f"{title}: nominal case, observed extreme and statistical design "
                       f"value (P{pc[0]}/{pc[1]}) of the campaign, worst-on-worst (its "
                       "deterministic case id), superposed estimate; values in the unit of "
                       "the Unit column.",
                  ["Load (item)", "Side", "Unit", "Nominal", "Observed", "Design",
                   "Worst-on-worst (case)", "Superposed", "Design / worst-on-worst [%]",
                   "Design / superposed [%]"],
                  [[_item_label({"label": r.label, "item": r.item}, pre), *cells]
                   for r, cells in rows],
                  ["l", "l", "l", "r", "r", "r", "r", "r", "r", "r"],
                  widths=[3.0, 0.5, 0.7, 1.0, 1.0, 1.0, 1.3, 1.0, 1.0, 1.0])
    settings = meta.get("cases", {}) or {}
    top = sorted(cases, key=lambda c: (-cases[c], c))[:WORST_SETTINGS_ROWS]
    srows = [(integer(c), integer(cases[c]),
              str("; ".join(settings.get(str(c), []) or ["nominal"])))
             for c in top]
    doc.table(sec, "Settings of the deterministic cases that give the worst-on-worst values "
                   "(inputs not listed are nominal).",
              ["Case", "Rows it governs", "Inputs at a limit"], srows, ["r", "r", "l"],
              widths=[0.6, 0.9, 9.0])


# -- entry point -----------------------------------------------------------------------------
def build_document(data: CampaignData, html: bool = True, pdf: bool = True,
                   figures: bool = True, drawer: bool = True) -> Document:
    """The report's document; ``figures=False`` replaces every figure by a note (a quick
    text-only report: tables, warnings and provenance are the same). ``drawer``: draw the
    figures in a helper process too where a second core exists
    (:mod:`mcloads.reports.drawing`; the same pixels), else in this process only."""
    summary = data.item_summary()
    rec = data.record
    sub = (f"{data.description}  |  event {data.event}  |  "
           f"{'SMOKE RUN  |  ' if data.smoke else ''}"
           f"config {str(rec.get('config_hash', '?'))[:12]}  |  seed {rec.get('seed', '?')}"
           f"  |  units {data.units or '?'}")
    doc = Document(title=f"Load report: {data.name}", subtitle=sub,
                   footer=f"mcloads load report — {data.name}"
                          + (" — SMOKE RUN" if data.smoke else ""))
    doc.draw_figures = bool(figures)
    if figures and drawer:
        from .drawing import FigureDrawer

        doc.drawer = FigureDrawer(html, pdf)
    try:
        _build_sections(doc, data, summary, html, pdf)
    finally:
        if doc.drawer is not None:
            doc.drawer.finish()
            doc.drawer = None
    return doc


def _build_sections(doc, data: CampaignData, summary, html, pdf):
    # a reviewer's order: (1) summary and interface design loads, (2) dispersions, (3) per
    # interface: exceedance, distributions, convergence, histories, and the event's own
    # views of them (drop-back, load combination, ground-wind base moment), (4) envelopes
    # along station, (5) bivariate design loads, (6) sensitivity, (7) worst-on-worst, (8)
    # internal items, warnings, model with units and sign conventions, provenance
    _interfaces_section(doc, data, summary)
    _inputs(doc, data, html, pdf)
    _interface_detail_section(doc, data, summary, html, pdf)
    _drop_back_section(doc, data, summary)
    _combination_section(doc, data, summary, html, pdf)
    _ground_winds_section(doc, data, summary)
    shown = I.distinct(summary)          # per-item tables: distinct, non-zero items
    _station_envelopes(doc, data, shown, html, pdf)
    _bivariate_section(doc, data, summary, html, pdf)
    _sensitivity_section(doc, data, shown)
    _worst_section(doc, data, summary)
    gov = _governing(summary, GOVERNING_PER_Q, headline="table")
    _governing_section(doc, data, summary, gov, html, pdf)
    _extrema_section(doc, data, shown, html, pdf)
    _statistics_section(doc, data, shown, html, pdf)
    wsec = doc.section("warnings", "Statistics warnings")
    _warnings_box(doc, wsec, data, summary)
    if not wsec.blocks:
        wsec.blocks.append(Para("No statistics warnings.", "note"))
    _model(doc, data, html, pdf)
    _provenance(doc, data, summary)


def build_report(out_dir, html: bool = True, pdf: bool = True,
                 figures: bool = True, on_phase=None) -> dict[str, Path]:
    """Write ``out_dir/report.html`` and/or ``out_dir/report.pdf``, and the interfaces'
    concurrent load sets ``out_dir/concurrent_loads.csv`` (:mod:`.loadsets`; when there
    are any); returns their paths.

    Reads only the files of the campaign directory ``out_dir``. Missing optional files
    (statistics, histories, ellipses, ...) produce a note in the report, not an error.
    ``figures=False``: a text-only report (every figure replaced by a note; about a third
    of the time). ``on_phase(name)``, optional: called with ``"HTML"`` before the document
    (its figures, shared by both) and the HTML are made, with ``"PDF"`` before the PDF is
    rendered (a progress display; with ``html=False`` the document counts as the PDF's).
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise FileNotFoundError(f"campaign directory not found: {out_dir}")
    phase = on_phase or (lambda name: None)
    phase("HTML" if html else "PDF")
    data = load_campaign(out_dir)
    doc = build_document(data, html=html, pdf=pdf, figures=figures)
    paths: dict[str, Path] = {}
    if html:
        p = out_dir / FILES["report_html"]
        _named(p, write_atomic, p, render_html(doc).encode("utf-8"))  # atomic, fsync'd
        paths["html"] = p
    if pdf:
        if html:
            phase("PDF")
        p = out_dir / FILES["report_pdf"]
        _named(p, render_pdf, doc, p)  # atomic too (a temporary file renamed)
        paths["pdf"] = p
    p = _write_load_sets(out_dir, data)
    if p is not None:
        paths["concurrent"] = p
    record_report_identity(out_dir, data, paths)
    return paths


def _write_load_sets(out_dir: Path, data: CampaignData) -> Path | None:
    """``concurrent_loads.csv`` (:func:`.loadsets.write_concurrent_csv`) with the
    interfaces' titles of the report; its path, or None when there is none."""
    summary = data.item_summary()
    titles = {n: _interface_title(summary, n) for n in I.interface_names(I.distinct(summary))}
    p = out_dir / FILES["concurrent"]
    return _named(p, write_concurrent_csv, out_dir, data, summary, titles)


REPORT_RECORD = FILES["report_record"]


def record_report_identity(out_dir, data: CampaignData, paths: dict) -> None:
    """Record in ``out_dir/report.json`` what each report file written was made from: the
    campaign's config hash, the extrema parts read (``completed_batches``, part numbers),
    the cases and batches of the statistics shown. ``mcloads status`` calls a report
    "stale" when these are not the directory's now. Written atomically; entries of report
    files not written this time are kept."""
    import json

    out_dir = Path(out_dir)
    st = data.statistics_meta or {}
    parts = sorted(int(m.group(1)) for f in data.extrema_files
                   if (m := re.fullmatch(r"part-(\d+)\.parquet", Path(f).name)))
    entry = {"config_hash": data.record.get("config_hash"), "completed_batches": parts,
             "statistics": {k: st.get(k) for k in ("config_hash", "n_cases",
                                                   "completed_batches")} if st else None}
    path = out_dir / REPORT_RECORD
    try:
        old = json.loads(path.read_text()) if path.exists() else {}
    except (OSError, ValueError):
        old = {}
    old = old if isinstance(old, dict) else {}
    for p in paths.values():
        old[Path(p).name] = entry
    _named(path, write_atomic, path, json.dumps(old, indent=1, sort_keys=True).encode())


def _named(path: Path, fn, *args):
    """``fn(*args)``; an OSError without a file name gets ``path`` (the CLI names it)."""
    try:
        return fn(*args)
    except OSError as exc:
        if not exc.filename:
            exc.filename = str(path)
        raise
