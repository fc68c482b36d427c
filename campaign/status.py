"""``mcloads status DIR``: what a running or finished campaign has done so far."""

from __future__ import annotations

from pathlib import Path

from mcloads.models.errors import InputError

from .config import read_campaign_record
from .store import CampaignStore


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
    ext = store.read_extrema()
    # resume works by case ids: count the ids of this campaign (an extension may be pending)
    done = int(ext["case_id"][ext["case_id"] < total].nunique()) if len(ext) else 0
    fails = store.read_failures()
    failed = int((fails["case_id"] < total).sum()) if len(fails) else 0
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
    ev = store.read_events()
    lift = ev[ev["event"] == "liftoff"]["time"] if len(ev) else []
    if len(lift):
        lines.append(f"liftoff time [s]: mean {lift.mean():.3f}, min {lift.min():.3f}, "
                     f"max {lift.max():.3f}")
    for extra in ("statistics.parquet", "report.html", "report.pdf"):
        if (Path(out_dir) / extra).exists():
            lines.append(f"{extra}: present")
    return lines
