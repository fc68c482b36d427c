"""``mcloads status DIR``: what a running or finished campaign has done so far."""

from __future__ import annotations

from pathlib import Path

from mcloads.models.errors import InputError

from .store import FILES, CampaignStore, read_campaign_record


def campaign_status(out_dir: Path) -> list[str]:
    """Lines describing the campaign in ``out_dir`` (cases done, failed, liftoff times)."""
    store = CampaignStore(out_dir)
    record = read_campaign_record(out_dir)  # InputError: no directory, no or bad record
    meta = record["mcloads"]
    camp = record.get("campaign")
    name = camp.get("name", "?") if isinstance(camp, dict) else "?"
    total = meta.get("cases")
    if isinstance(total, bool) or not isinstance(total, int) or total < 0:
        raise InputError(f"{store.config_path}: [mcloads] cases", "the campaign's case count "
                         "(an integer >= 0, written by mcloads run)", total)
    stopped = store.case_limit()  # an early stop: the campaign is the prefix [0, N_stop)
    if stopped is not None:
        total = min(total, stopped)
    # resume works by case ids: count the ids of this campaign (an extension may be pending).
    # The ids come from the batch records: no part is read, whatever the number of cases
    done = sum(1 for c in store.case_ids(("extrema",)) if c < total)
    failed = sum(1 for c in store.case_ids(("failures",)) if c < total)
    finished = done + failed >= total
    lines = [
        f"campaign: {name}{'  (SMOKE RUN)' if meta.get('smoke') else ''}",
        f"directory: {out_dir}",
        f"config hash: {str(meta.get('config_hash', '?'))[:12]}  seed: {meta.get('seed')}  "
        f"units: {meta.get('units')}",
        f"cases: {done} done, {failed} failed, {max(total - done - failed, 0)} to go "
        f"of {total} ({'finished' if finished else 'running or interrupted'})",
        f"batches complete: {len(store.completed_batches())}",
    ]
    if stopped is not None:
        lines.append(f"early stop at N = {stopped}: {store.read_stop().get('reason', '')} "
                     f"(cases with id >= {stopped} are not part of the results)")
    lift = store.event_times("liftoff")
    if lift is not None:
        lines.append(f"liftoff time [s]: mean {lift['mean']:.3f}, min {lift['min']:.3f}, "
                     f"max {lift['max']:.3f}")
    lines += output_lines(out_dir, store, meta.get("config_hash"), done)
    return lines


def output_lines(out_dir: Path, store: CampaignStore, config_hash, done: int) -> list[str]:
    """``statistics.parquet`` / ``report.html`` / ``report.pdf`` / ``concurrent_loads.csv``:
    "current" when made from the batches the directory holds now under its recorded config
    hash, else "stale" (fewer or other cases, another identity), with what they were made
    from."""
    out_dir = Path(out_dir)
    batches = sorted(store.completed_batches())
    now = f"the directory holds {done} cases, config hash {str(config_hash)[:12]}"
    out = []
    st_path = out_dir / FILES["statistics"]
    if st_path.exists():
        why = _stale_statistics(_statistics_meta(st_path), config_hash, batches)
        out.append(f"statistics.parquet: {why} (run `mcloads stats {out_dir}`; {now})"
                   if why else "statistics.parquet: current")
    record = _report_record(out_dir)
    for name in (FILES["report_html"], FILES["report_pdf"], FILES["concurrent"]):
        if not (out_dir / name).exists():
            continue
        entry = record.get(name)
        if not isinstance(entry, dict):
            out.append(f"{name}: present, coverage not recorded (no report.json entry: made "
                       f"by an older mcloads); run `mcloads report {out_dir}` to be sure")
            continue
        why = ""
        if entry.get("config_hash") != config_hash:
            why = f"stale: made for config hash {str(entry.get('config_hash'))[:12]}"
        elif entry.get("completed_batches") != batches:
            why = (f"stale: made from {len(entry.get('completed_batches') or [])} of the "
                   f"{len(batches)} batches held now")
        else:
            st = entry.get("statistics")
            why = ("stale: made without statistics" if not isinstance(st, dict) else
                   _stale_statistics(st, config_hash, batches))
        out.append(f"{name}: {why} (run `mcloads report {out_dir}`; {now})" if why
                   else f"{name}: current")
    return out


def _statistics_meta(path: Path) -> dict:
    from .store import read_metadata

    try:
        return read_metadata(path)
    except (OSError, ValueError) as exc:  # pyarrow's ArrowInvalid is a ValueError
        return {"unreadable": str(exc)}


def _stale_statistics(meta: dict, config_hash, batches: list) -> str:
    """Why statistics made from ``meta`` are stale ("" when current)."""
    if "unreadable" in meta:
        return f"stale: unreadable ({meta['unreadable']})"
    n = meta.get("n_cases")
    if meta.get("config_hash") != config_hash:
        return (f"stale: made from {n} cases of config hash "
                f"{str(meta.get('config_hash'))[:12]}")
    if meta.get("completed_batches") != batches:
        return (f"stale: made from {n} cases ({len(meta.get('completed_batches') or [])} of "
                f"the {len(batches)} batches held now)")
    return ""


def _report_record(out_dir: Path) -> dict:
    """``DIR/report.json`` (written by the report builder), {} when absent or unreadable."""
    import json

    try:
        rec = json.loads((Path(out_dir) / FILES["report_record"]).read_text())
    except (OSError, ValueError):
        return {}
    return rec if isinstance(rec, dict) else {}
