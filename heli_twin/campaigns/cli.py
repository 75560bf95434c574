"""``python -m heli_twin.run campaign robustness|design [options]``: argument parsing and the run."""

from __future__ import annotations

import math
from pathlib import Path

DESIGN_FLAGS = ("design", "horizon", "blocks", "constraint_horizon", "block_offsets", "preview", "soft")


def add_parser(sub) -> None:
    """Add the ``campaign`` subcommand to the CLI's subparsers ``sub``."""
    from heli_twin import design_cli
    from heli_twin.campaigns import CAMPAIGNS
    from heli_twin.params import PROFILES

    p = sub.add_parser("campaign", help="what-if campaigns on Dask: robustness Monte Carlo, the Ts/N grid")
    p.add_argument("campaign", choices=CAMPAIGNS.names())
    p.add_argument("--cases", type=int, default=None,
                   help="robustness: sampled plants (default 100); design: the first K laws of the grid")
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default one per core)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler, tcp://HOST:PORT")
    p.add_argument("--seed", type=int, default=0,
                   help="campaign seed; a case's randomness is (seed, case id)")
    p.add_argument("--out", default=None, help="output folder (default renders/campaign_NAME)")
    p.add_argument("--resume", action="store_true", help="keep the finished cases in --out, run the rest")
    p.add_argument("--profile", choices=sorted(PROFILES), default=None,
                   help="nominal rig (default: lab for robustness, paper for design)")
    p.add_argument("--params", default=None, metavar="FILE",
                   help="a rig file as the nominal rig (over --profile): the campaign designs on it")
    p.add_argument("--duration", type=float, default=None, help="simulated seconds per run (default each "
                                                                 "scenario's own)")
    p.add_argument("--scenarios", default=None, help="robustness: comma-separated scenarios (default all)")
    p.add_argument("--controllers", default=None,
                   help="robustness: comma-separated controllers (default empc,pid,lqr,mpc)")
    p.add_argument("--spreads", default=None,
                   help="robustness: how far the sampled rigs lie from nominal: wide (default; masses "
                        "+-10 %%, lengths +-2 %%, K_f +-10 %%, lag 0-0.15 s) or realistic (what a careful "
                        "lab's calibration leaves: +-1 %%, +-0.5 %%, +-5 %%, 0.05-0.15 s)")
    p.add_argument("--calibrate", action="store_true",
                   help="robustness: also design on the rig identified from each case's own excitation log "
                        "(heli-twin excite and identify on the case's twin)")
    p.add_argument("--oracle", action="store_true",
                   help="robustness: also design on each case's true rig (what perfect identification could "
                        "reach)")
    p.add_argument("--limit", type=float, default=None, help="design: seconds a law's solve may take")
    p.add_argument("--horizons", default=None, help="design: comma-separated horizons N (default 1,2,3)")
    p.add_argument("--ts", default=None,
                   help="design: comma-separated sampling times [s] (default 0.1,0.2,0.5,1)")
    p.add_argument("--blockings", default=None,
                   help="design: comma-separated move blockings: none, first (blocks 1 and N-1), or a "
                        "pattern like 1+2+3 (default none)")
    p.add_argument("--previews", default=None,
                   help="design: comma-separated reference previews of the tracking laws: none, window, ramp "
                        "(default none)")
    p.add_argument("--constraint-horizons", default=None, dest="constraint_horizons",
                   help="design: comma-separated constraint horizons: all (the bounds at every stage) or "
                        "a number of stages (default all)")
    p.add_argument("--progress", action="store_true", default=None, help="a progress bar even off a terminal")
    # robustness: the design of its MPC laws (--ts: one sampling time; the grid's axis above)
    design_cli.add_arguments(p, ts=False)


def options(args) -> dict:
    """The campaign's options from the command line (checked by the campaign itself)."""
    from controllers.errors import InvalidInputError

    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise InvalidInputError(f"--duration must be a positive number of seconds, got {args.duration}")
    opts: dict = {"seed": args.seed, "duration_s": args.duration}
    if args.cases is not None:
        opts["cases"] = args.cases
    if args.profile is not None:
        opts["profile"] = args.profile
    if args.params is not None:
        from heli_twin.params import rig_of

        opts["rig"] = rig_of(args.profile or ("lab" if args.campaign == "robustness" else "paper"),
                             args.params).to_dict()
    if args.campaign == "robustness":
        design = _mpc_design(args)
        if design is not None:
            opts["mpc_design"] = design
        if args.scenarios:
            opts["scenarios"] = [s.strip() for s in args.scenarios.split(",") if s.strip()]
        if args.controllers:
            opts["controllers"] = [s.strip() for s in args.controllers.split(",") if s.strip()]
        if args.spreads is not None:
            opts["spreads"] = args.spreads
        if args.calibrate or args.oracle:
            opts["designs"] = ["nominal"] + ["calibrated"] * args.calibrate + ["oracle"] * args.oracle
    elif args.scenarios or args.controllers or args.spreads or args.calibrate or args.oracle:
        raise InvalidInputError("--scenarios, --controllers, --spreads, --calibrate and --oracle are options "
                                "of the robustness campaign")
    if args.limit is not None:
        if args.campaign != "design":
            raise InvalidInputError("--limit is an option of the design campaign")
        opts["limit_s"] = args.limit
    if args.campaign == "design" and any(_given(args, f) for f in DESIGN_FLAGS):
        raise InvalidInputError("--design, --horizon, --blocks, --block-offsets, --constraint-horizon, "
                                "--preview and --soft/--hard are options of the robustness campaign (the "
                                "design campaign's grid: --horizons, --blockings, --previews, "
                                "--constraint-horizons)")
    grid = {"horizons": (args.horizons, int), "ts_s": (args.ts, float), "blockings": (args.blockings, str),
            "previews": (args.previews, str), "constraint_horizons": (args.constraint_horizons, str)}
    for key, (text, kind) in grid.items():
        if text is None:
            continue
        if key == "ts_s" and args.campaign == "robustness":
            continue  # the MPC laws' sampling time (_mpc_design)
        if args.campaign != "design":
            raise InvalidInputError("--horizons, --blockings, --previews and --constraint-horizons are "
                                    "options of the design campaign")
        try:
            opts[key] = [kind(w.strip()) for w in text.split(",") if w.strip()]
        except ValueError:
            flag = key.replace("_s", "").replace("_", "-")
            raise InvalidInputError(f"--{flag} must be a comma-separated list, got {text!r}") from None
    return opts


def _given(args, name: str) -> bool:
    value = getattr(args, name, None)
    return value is not None and not (name == "design" and value == "default")


def _mpc_design(args) -> dict | None:
    """The robustness campaign's MPC design from the design flags (None: the project's default)."""
    import argparse
    import dataclasses

    from controllers.errors import InvalidInputError
    from heli_twin import design_cli

    if not any(_given(args, f) for f in DESIGN_FLAGS) and args.ts is None:
        return None
    ts = None
    if args.ts is not None:
        try:
            ts = float(args.ts)
        except ValueError:
            raise InvalidInputError(f"--ts of the robustness campaign is one sampling time [s], got "
                                    f"{args.ts!r}") from None
    flags = argparse.Namespace(**{**vars(args), "ts": ts})
    return dataclasses.asdict(design_cli.design_of(flags))


def main(args) -> int:
    """Run the campaign the parsed ``args`` name; the exit code."""
    from heli_twin.campaigns import engine, make
    from heli_twin.campaigns.store import CSV_NAME, PARQUET_NAME, SUMMARY_NAME

    campaign = make(args.campaign, **options(args))
    out = Path(args.out or Path("renders") / f"campaign_{args.campaign}")
    summary = engine.execute(campaign, out, workers=args.workers, scheduler=args.scheduler,
                             resume=args.resume, progress=args.progress)
    print(campaign.table(summary))
    print(f"{summary['ran_now']} cases run now, {summary['from_disk']} from disk, on {summary['workers']} "
          f"workers in {summary['campaign_wall_s']:.0f} s; {out / CSV_NAME}, {out / PARQUET_NAME}, "
          f"{out / SUMMARY_NAME} and the figures in {out}/")
    print(f"page: {Path(summary['page']).resolve()}")
    return 0
