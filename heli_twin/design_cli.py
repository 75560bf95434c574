"""The MPC design choices on the command line: every single experiment and ``all`` take them.

    --design default|paper   the base design: the project's offset-free laws, or the paper's laws
                             exactly as printed (P = Q for tracking, no observer, no lag, hard bounds)
    --horizon N  --ts S  --blocks 1,2,3 [--block-offsets]  --constraint-horizon NC
    --preview [window|ramp|none]  --soft | --hard  --no-ads-model  --r-diff W

Each flag replaces one field of the base :class:`heli_twin.baselines.MPCDesign`; a bad value or
combination (a preview on regulation or on the paper's design, blocks that do not sum to the
horizon) is one line and exit 2 before any simulation.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

from controllers.errors import InvalidInputError
from heli_twin.baselines import PREVIEWS, MPCDesign

BASES = {"default": MPCDesign, "paper": MPCDesign.paper}


def add_arguments(p: argparse.ArgumentParser, ts: bool = True) -> None:
    """The design flags of the MPC laws (``empc`` and ``mpc``; PID and LQR ignore them); ``ts``
    False leaves ``--ts`` to the caller (the campaigns' grid axis)."""
    g = p.add_argument_group("MPC design (empc, mpc)")
    g.add_argument("--design", choices=sorted(BASES), default="default",
                   help="default: the offset-free laws; paper: the paper's laws as printed")
    g.add_argument("--horizon", type=int, default=None, metavar="N",
                   help="prediction horizon in stages (default: 1 regulation, 2 tracking; the sum of "
                        "--blocks)")
    if ts:
        g.add_argument("--ts", type=float, default=None, metavar="S",
                       help="the laws' sampling time [s] (default 0.5 for tracking, 0.25 for the laws "
                            "that hold a set point; --ts sets both)")
    g.add_argument("--blocks", default=None, metavar="1,2,3",
                   help="move blocking: stages each move is held over, summing to the horizon")
    g.add_argument("--constraint-horizon", type=int, default=None, metavar="NC", dest="constraint_horizon",
                   help="the input and state bounds over the first NC stages only (default: all); the "
                        "regions of long horizons fall several-fold")
    g.add_argument("--block-offsets", action="store_true", default=None, dest="block_offsets",
                   help="the blocks hold each move's offset from the LQR feedback, not the move (the first "
                        "block one stage): where no bound is active the law is the LQR's")
    g.add_argument("--preview", nargs="?", const="window", default=None, choices=(*PREVIEWS, "none"),
                   help="the tracking law sees the coming set points (window, the default: each stage's; "
                        "ramp: their least-squares line, 4 parameters whatever the horizon; none: the set "
                        "point held over the horizon, as the paper)")
    g.add_argument("--r-diff", type=float, default=None, metavar="W", dest="r_diff",
                   help="weight [1/V^2] on the difference voltage U_f - U_b in the laws that hold a set "
                        "point (offset-free laws; default 0.25, the paper's 0.05)")
    g.add_argument("--no-ads-model", dest="ads_model", action="store_false", default=None,
                   help="the observer models the ADS's swing as a constant disturbance, as any other (by "
                        "default: an oscillator at the ADS's frequency where a scenario runs it)")
    soft = g.add_mutually_exclusive_group()
    soft.add_argument("--soft", dest="soft", action="store_const", const=True, default=None,
                      help="state bounds as an exact penalty (the law covers its whole box)")
    soft.add_argument("--hard", dest="soft", action="store_const", const=False, help="hard state bounds")


def _blocks(text: str | None) -> tuple[int, ...] | None:
    if text is None:
        return None
    try:
        return tuple(int(w) for w in text.split(","))
    except ValueError:
        raise InvalidInputError(f"--blocks must be whole numbers separated by commas, e.g. 1,2,3, got "
                                f"{text!r}") from None


def design_of(args) -> MPCDesign:
    """The MPCDesign the flags of ``args`` ask for (InvalidInputError, one line, when it is none)."""
    base = BASES[getattr(args, "design", "default") or "default"]()
    changes: dict = {}
    if getattr(args, "horizon", None) is not None:
        changes["horizon"] = args.horizon
    if getattr(args, "ts", None) is not None:
        if not math.isfinite(args.ts) or args.ts <= 0:
            raise InvalidInputError(f"--ts must be a positive number of seconds, got {args.ts}")
        changes["ts_s"] = args.ts
        changes["hold_ts_s"] = None  # every law at the period asked for
    blocks = _blocks(getattr(args, "blocks", None))
    if blocks is not None:
        changes["blocks"] = blocks
    if getattr(args, "block_offsets", None):
        if blocks is None:
            raise InvalidInputError("--block-offsets needs --blocks (the blocks whose offsets it holds)")
        changes["block_offsets"] = True
    if getattr(args, "constraint_horizon", None) is not None:
        changes["constraint_horizon"] = args.constraint_horizon
    if getattr(args, "preview", None) == "none":
        changes["preview"] = None
    elif getattr(args, "preview", None) is not None:
        if not base.offset_free:
            raise InvalidInputError("--preview is an option of the offset-free laws: not with --design "
                                    "paper, whose tracking law holds the set point over the horizon")
        changes["preview"] = args.preview
    if getattr(args, "soft", None) is not None:
        changes["soft_states"] = args.soft
    if getattr(args, "ads_model", None) is False:
        changes["ads_model"] = False
    if getattr(args, "r_diff", None) is not None:
        if not base.offset_free:
            raise InvalidInputError("--r-diff is an option of the offset-free laws: --design paper keeps "
                                    "the paper's R = 0.05 I")
        changes["r_diff"] = args.r_diff
    return dataclasses.replace(base, **changes) if changes else base


def for_scenario(design: MPCDesign, tracking: bool) -> MPCDesign:
    """The design of one scenario's law in ``all``: a preview only where the set point moves."""
    if tracking or design.preview in (None, "auto"):
        return design
    return dataclasses.replace(design, preview=None)
