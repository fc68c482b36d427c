"""Where the interface peaks happen: the liftoff phase of each case's peak (issue 17)."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from report_text import table_after

from mcloads.reports.build import PEAK_PHASES, event_times, load_campaign, peak_phases
from mcloads.reports.fmt import integer


def test_peak_phases_by_hand():
    events = pd.DataFrame(
        [(0, "release", 0.8), (0, "liftoff", 0.9), (1, "release", 0.7), (1, "liftoff", 0.85),
         (1, "recontact:1", 1.2), (1, "reliftoff:1", 1.3), (2, "release", 0.5)],
        columns=["case_id", "event", "time"])
    ext = pd.DataFrame({"case_id": [0, 0, 0, 1, 1, 1, 1, 2],
                        "t_max": [0.1, 0.85, 2.0, 0.7, 1.2, 1.3, 1.25, 0.1]})
    got = peak_phases(ext, event_times(events), "max").tolist()
    # release starts its phase; liftoff ends it; [recontact, re-liftoff) is recontact;
    # case 2 has no liftoff event: no phase
    assert got == ["buildup", "release", "free", "release", "recontact", "free",
                   "recontact", None]


def test_phase_table_recomputed_from_the_directory(smoke_report):
    d, paths = smoke_report
    page = paths["html"].read_text(encoding="utf-8")
    rows = table_after(page, "interface-phases")
    assert rows
    data = load_campaign(d)
    ev = data.events()
    n_cases = len(data.case_ids_done())
    for r in rows:
        item = re.search(r"\(([^()]+)\)$", r[0]).group(1)
        side = {"compression": "min", "tension": "max", "least compression": "max",
                "least tension": "min"}.get(r[1], r[1])
        e = data.extrema_for([item])
        # an independent count: loop over the cases with their own event times
        want = dict.fromkeys([k for k, _ in PEAK_PHASES], 0)
        for _, x in e.iterrows():
            mine = ev[ev["case_id"] == x["case_id"]].set_index("event")["time"]
            t = x[f"t_{side}"]
            k = "buildup" if t < mine["release"] else "release" if t < mine["liftoff"] \
                else "free"
            for j in range(1, 10):
                if f"recontact:{j}" in mine.index and mine[f"recontact:{j}"] <= t \
                        < mine.get(f"reliftoff:{j}", np.inf):
                    k = "recontact"
            want[k] += 1
        counts = [int(c.split(" ")[0].replace(",", "")) for c in r[2:6]]
        assert counts == [want[k] for k, _ in PEAK_PHASES], (item, side)
        assert sum(counts) == n_cases
        gov = e.loc[e[side].idxmax() if side == "max" else e[side].idxmin()]
        assert f"case {integer(gov['case_id'])} at" in r[6]
