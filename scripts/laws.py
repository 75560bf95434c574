"""Region counts and offline times of the laws `make run` uses (and their variants), both profiles.

    python scripts/laws.py [--readme docs/offset_free.md]

Solves every law afresh (no cache) and prints a markdown table; with --readme, replaces the table
between <!-- laws:begin --> and <!-- laws:end -->.
"""

from __future__ import annotations

import argparse
import logging
import time

from controllers.mpqp import solve
from heli_twin import baselines, docblocks, scenarios
from heli_twin.params import HeliParams

ROWS = (
    ("regulation", "default", baselines.MPCDesign()),
    ("ads", "default (ADS mass on the arm)", baselines.MPCDesign()),
    ("tracking", "default", baselines.MPCDesign()),
    ("tracking", "LQR terminal cost, no observer", baselines.MPCDesign(offset_free=False, lag=False)),
    ("tracking", "the paper's P = Q", baselines.MPCDesign.paper()),
    ("regulation", "soft state bounds", baselines.MPCDesign(soft_states=True)),
    ("tracking", "soft state bounds", baselines.MPCDesign(soft_states=True)),
)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--readme")
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    lines = ["| scenario | law | θ | paper: regions, s | lab: regions, s | unresolved |",
             "|---|---|---|---|---|---|"]
    for name, label, design in ROWS:
        sc = scenarios.get(name)
        cells, thetas, unresolved = [], [], []
        for prof in ("paper", "lab"):
            params = baselines.design_params(sc, HeliParams.profile(prof))
            spec = baselines.mpc_spec(sc, params, design)
            thetas.append(" + ".join(f"{n} {k}" for n, k in spec.layout))
            t0 = time.perf_counter()
            sol = solve(spec.condense(), progress=False)
            cells.append(f"{len(sol)}, {time.perf_counter() - t0:.1f}")
            unresolved.append(str(sol.info.get("unresolved", 0)))
        theta = thetas[0] if thetas[0] == thetas[1] else f"paper: {thetas[0]}; lab: {thetas[1]}"
        lines.append(f"| {name} | {label} | {theta} | {cells[0]} | {cells[1]} | {' / '.join(unresolved)} |")
        print(lines[-1], flush=True)
    text = "\n".join(lines)
    if args.readme:
        docblocks.write(args.readme, "laws", text)

if __name__ == "__main__":
    main()
