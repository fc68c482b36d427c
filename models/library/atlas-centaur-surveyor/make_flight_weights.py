"""Write ``flight_weights.csv``: the node weights [lbf] of the ``flight`` condition (S66
Table 5.1, t = 60 s). Run once; not imported by mcloads (the product reads the CSV).

The report does not give the t = 60 s masses. ASSUMPTION: the propellant of each Atlas
tank node 26-46 is its Table 4.3 weight less the empty-tank station weight (the mean of the
tank-top nodes 22-25, 2.327 hundred lb); that propellant and the Atlas slosh masses 78/79
are scaled by (1 - BURN_FRACTION). BURN_FRACTION = 0.2825 puts elastic mode 5 (first
bending) at 2.470 Hz against Table 5.1's 2.47 cps (vehicle weight 235,000 lb).

Only the changed nodes are written (the others keep their ``vehicle.toml`` weight); values
with ``repr`` so they read back bit for bit. Usage (from anywhere)::

    python make_flight_weights.py            # writes flight_weights.csv next to this file
    python make_flight_weights.py --check    # exit 1 if the shipped file differs
"""

from __future__ import annotations

import csv
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
NODES = HERE / "atlas_centaur_surveyor_nodes.csv"
OUT = HERE / "flight_weights.csv"
BURN_FRACTION = 0.2825
PROPELLANT_NODES = tuple(str(n) for n in range(26, 47))
SLOSH_NODES = ("78", "79")
STRUCTURE_NODES = ("22", "23", "24", "25")


def flight_weights(burn_fraction: float = BURN_FRACTION, nodes_csv: Path = NODES) -> dict:
    """Node weights [lbf] of every node with the Atlas propellant burned by
    ``burn_fraction`` (the arithmetic of the former ``flight_masses``, operation for
    operation)."""
    with open(nodes_csv, newline="", encoding="utf-8") as fh:
        w = {r["node"]: 100.0 * float(r["weight_hundreds_lb"]) for r in csv.DictReader(fh)}
    empty = sum(w[n] for n in STRUCTURE_NODES) / len(STRUCTURE_NODES)
    for n in PROPELLANT_NODES:
        w[n] -= burn_fraction * max(w[n] - empty, 0.0)
    for n in SLOSH_NODES:
        w[n] *= 1.0 - burn_fraction
    return w


def text() -> str:
    w = flight_weights()
    lines = ["node,weight"] + [f"{n},{w[n]!r}" for n in (*PROPELLANT_NODES, *SLOSH_NODES)]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    if "--check" in sys.argv[1:]:
        sys.exit(0 if OUT.read_text(encoding="utf-8") == text() else 1)
    OUT.write_text(text(), encoding="utf-8")
    print(f"wrote {OUT}")
