"""``heli-twin excite`` and ``heli-twin identify``: argument parsing and the runs."""

from __future__ import annotations

import math
from pathlib import Path

from controllers.errors import InvalidInputError


def add_parsers(sub, add_rig) -> None:
    """Add ``excite`` and ``identify`` to the CLI's subparsers ``sub`` (``add_rig`` adds --profile
    and --params)."""
    ex = sub.add_parser("excite", help="the identification experiment: what the rig runs, and its rehearsal")
    add_rig(ex, "lab", "the nominal rig the experiment's LQR is designed on (default lab)")
    ex.add_argument("--simulate", action="store_true",
                    help="run it on the twin (of --params, else the profile) with the rig's sensors and "
                         "write log.csv")
    ex.add_argument("--duration", type=float, default=90.0, help="seconds of excitation after the lift-off")
    ex.add_argument("--seed", type=int, default=0, help="seed of the multisine phases and binary sequences")
    ex.add_argument("--out", default="excite", help="output folder (default excite/)")
    idp = sub.add_parser("identify", help="the rig's parameters from a log: writes rig.json")
    idp.add_argument("log", help="the log: CSV (NAME [UNIT] header), NPZ or MATLAB v5 .mat")
    add_rig(idp, "lab", "the nominal rig: its lengths, sensors and the fit's start (default lab)")
    idp.add_argument("--out", default="rig.json", help="the rig file to write (default rig.json)")
    idp.add_argument("--plot", default=None,
                     help="measured against simulated angles on the validation part (PNG)")
    idp.add_argument("--columns", default=None,
                     help="MAT files: the order of the rows after time (default V_f,V_b,eps,p,lambda)")
    idp.add_argument("--angle-unit", choices=("rad", "deg"), default="rad", help="MAT files: angle unit")
    idp.add_argument("--measured", action="append", metavar="NAME=VALUE", default=[],
                     help="a measured input (kg or m): m_w (the weighed counterweight; fixes the mass "
                          "scale), "
                          "l_a, l_w, l_h")


def _nominal_and_rig(args):
    from heli_twin.params import HeliParams, rig_of

    return HeliParams.profile(args.profile or "lab"), rig_of(args.profile or "lab", args.params)


def excite(args) -> int:
    """``heli-twin excite``: the schedule and step, the rehearsal, the log with --simulate; exit 1 when
    the rehearsal leaves the safe bounds."""
    from heli_twin.identify.experiment import SAFE, Experiment, rehearse, write_schedule
    from heli_twin.identify.logs import write_csv

    if not (math.isfinite(args.duration) and args.duration >= 20):
        raise InvalidInputError(f"--duration must be at least 20 s of excitation, got {args.duration}")
    nominal, rig = _nominal_and_rig(args)
    if not args.simulate:
        rig = nominal
    experiment = Experiment(duration_s=float(args.duration), seed=int(args.seed))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sched, step = write_schedule(experiment, nominal, out)
    print(f"the experiment: {sched} ({experiment.total_s:g} s at {nominal.sample_rate_hz:g} Hz) and its step "
          f"{step}")
    reh = rehearse(experiment, rig, design=nominal)
    pk = reh.peaks
    where = "the twin of " + (Path(args.params).name if args.params and args.simulate else "the nominal rig")
    print(f"rehearsal on {where}: |eps| <= {pk['eps_deg']:.1f} deg, |p| <= {pk['p_deg']:.1f} deg, "
          f"|V| <= {pk['volts']:.1f} V, lowest elevation {pk['eps_min_deg']:.1f} deg, {pk['clips']} clips "
          f"(bounds {math.degrees(SAFE['eps_rad']):g} deg, {math.degrees(SAFE['p_rad']):g} deg, "
          f"{SAFE['volts']:g} V): {'safe' if reh.safe else 'NOT SAFE'}")
    if args.simulate:
        path = write_csv(reh.log, out / "log.csv")
        print(f"log: {path} ({len(reh.log.t)} samples)")
    return 0 if reh.safe else 1


def identify(args) -> int:
    """``heli-twin identify LOG``: the fit, its report, the rig file (and the plot)."""
    from heli_twin.identify import report
    from heli_twin.identify.fit import identify as fit
    from heli_twin.identify.logs import read_log
    from heli_twin.params import save_rig

    nominal, start = _nominal_and_rig(args)
    measured = {}
    for item in args.measured:
        name, _, value = item.partition("=")
        try:
            measured[name.strip()] = float(value)
        except ValueError:
            raise InvalidInputError(f"--measured must be NAME=VALUE (e.g. m_w=1.92), got {item!r}") from None
    columns = tuple(c.strip() for c in args.columns.split(",")) if args.columns else None
    log = read_log(args.log, columns=columns, angle_unit=args.angle_unit)
    ident = fit(log, start, measured=measured)
    print(report.text(ident))
    path = save_rig(ident.params, args.out, report.as_dict(ident))
    print(f"rig: {path}")
    if args.plot:
        print(f"plot: {report.plot(ident, args.plot)}")
    return 0
