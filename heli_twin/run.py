"""Command line: ``python -m heli_twin.run SUBCOMMAND ...``.

Subcommands:
  fidelity      print the physics-fidelity table (twin vs analytic model)

Errors are one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import logging
import sys

from controllers.errors import HeliTwinError
from heli_twin.params import PROFILES


class _Parser(argparse.ArgumentParser):
    """argparse that reports errors as one line and exits 2, without the usage dump."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise _UsageError(message)


class _UsageError(Exception):
    pass


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m heli_twin.run", description=__doc__,
                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("-v", "--verbose", action="count", default=0, help="log progress (-vv: debug)")
    sub = parser.add_subparsers(dest="command", metavar="SUBCOMMAND", parser_class=_Parser)
    fid = sub.add_parser("fidelity", help="physics-fidelity table of the twin")
    fid.add_argument("--profile", choices=sorted(PROFILES), default="paper")
    return parser


def _fidelity(args) -> int:
    from heli_twin.fidelity import format_table, run_all

    rows = run_all(args.profile)
    print(f"physics fidelity, profile {args.profile!r}")
    print(format_table(rows))
    failed = [r for r in rows if not r.passed]
    print(f"{len(rows) - len(failed)} of {len(rows)} checks pass")
    return 1 if failed else 0


COMMANDS = {"fidelity": _fidelity}


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        print(f"error: {exc} (valid subcommands: {', '.join(COMMANDS)}; see --help)", file=sys.stderr)
        return 2
    if args.command is None:
        print(f"error: a subcommand is required: {', '.join(COMMANDS)}", file=sys.stderr)
        return 2
    logging.basicConfig(level=[logging.WARNING, logging.INFO, logging.DEBUG][min(args.verbose, 2)],
                        format="%(levelname)s %(name)s: %(message)s")
    try:
        return COMMANDS[args.command](args)
    except HeliTwinError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
