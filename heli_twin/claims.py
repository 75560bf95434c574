"""The README's claims table, computed from the metrics that ``all`` saves (no hand typing).

    python -m heli_twin.claims renders/metrics.json renders/lab/metrics.json [--readme README.md]

prints the issue-9 targets per profile (the first file is the paper profile's, the second the
lab's) and, with ``--readme``, replaces the table between ``<!-- claims:begin -->`` and
``<!-- claims:end -->`` (:mod:`heli_twin.docblocks`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from controllers.errors import ControlError
from heli_twin import docblocks

#: (row, paper target, lab target, how to read it from one run's metrics, better is smaller)
TARGETS = (
    ("tracking: travel steps settle within 2 deg [s], worst step", 8.0, 10.0,
     "tracking", lambda m: _worst([s["settle_2deg_s"] for s in m["axes"]["travel"]["steps"]])),
    ("tracking: elevation overshoot beyond each step [deg], worst", 2.0, 3.0,
     "tracking", lambda m: max([s["overshoot_deg"] for s in m["axes"]["elevation"]["steps"]] or [0.0])),
    ("ads: max abs(eps) from 5 s after the ADS starts [deg]", 2.5, 3.0,
     "ads", lambda m: m["axes"]["elevation"]["late_offset_deg"]),
    ("regulation: elevation overshoot above 0 [deg]", 2.0, 2.5,
     "regulation", lambda m: m["axes"]["elevation"]["overshoot_deg"]),
    ("regulation: 2 % settling of the 27.5 deg step [s]", 5.0, 6.0,
     "regulation", lambda m: m["axes"]["elevation"]["settling_time_s"]),
)


def _worst(values):
    return None if any(v is None for v in values) or not values else max(values)


def _fmt(v) -> str:
    return "never" if v is None else f"{v:.2f}"


def _ok(v, target) -> bool:
    return v is not None and v <= target


def verdicts(metrics: list[dict], profile: str) -> list[dict]:
    """The claims rows that one run of ``all`` measures (``metrics`` as its metrics.json holds),
    against ``profile``'s targets (the paper's, or the lab's for every other rig): per row its
    measure, scenario, target and, per controller, (value, target held)."""
    runs = {(m["scenario"], m["controller"]): m for m in metrics}
    out = []
    for row, t_paper, t_lab, scenario, read in TARGETS:
        target = t_paper if profile == "paper" else t_lab
        values = {c: (read(m), _ok(read(m), target)) for (s, c), m in runs.items() if s == scenario}
        if values:
            out.append({"measure": row, "scenario": scenario, "target": target, "values": values})
    return out


def table(paper: list[dict], lab: list[dict]) -> str:
    """The claims table (Markdown) from the metrics of ``all`` on the paper and lab profiles."""
    runs = {"paper": paper, "lab": lab}
    find = {prof: {(m["scenario"], m["controller"]): m for m in ms} for prof, ms in runs.items()}
    lines = ["| measure | paper target | paper EMPC | paper PID | lab target | lab EMPC | lab PID |",
             "|---|---|---|---|---|---|---|"]
    held = True
    for row, t_paper, t_lab, scenario, read in TARGETS:
        cells = [row]
        for prof, target in (("paper", t_paper), ("lab", t_lab)):
            empc = find[prof].get((scenario, "empc"))
            pid = find[prof].get((scenario, "pid"))
            v_e = read(empc) if empc else None
            v_p = read(pid) if pid else None
            ok = _ok(v_e, target)
            held &= ok
            cells += [f"<= {target:g}", f"{_fmt(v_e)} {'ok' if ok else 'MISSED'}", _fmt(v_p)]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("every target holds" if held else "some targets are missed")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """The command line: print the table, and write it into a document's claims block."""
    ap = argparse.ArgumentParser(prog="python -m heli_twin.claims", description=__doc__.splitlines()[0])
    ap.add_argument("paper", help="metrics.json of `all` on the paper profile")
    ap.add_argument("lab", help="metrics.json of `all --profile lab`")
    ap.add_argument("--readme", help="replace the table between the claims markers in this file")
    args = ap.parse_args(argv)
    try:
        paper, lab = (json.loads(Path(p).read_text()) for p in (args.paper, args.lab))
    except (OSError, ValueError) as exc:
        print(f"error: cannot read the metrics: {exc} (run `python -m heli_twin.run all` first)",
              file=sys.stderr)
        return 2
    text = table(paper, lab)
    print(text)
    if args.readme:
        try:
            docblocks.write(args.readme, "claims", text)
        except (OSError, ControlError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
