"""The ``interarea`` command line: one entry point, one subcommand per job.

Each subcommand module registers itself with :func:`register` style
``add_parser`` functions below. User errors (:class:`interarea.errors.UserError`)
print one line to stderr and exit with status 2; anything else is a bug and
keeps its traceback.
"""

from __future__ import annotations

import argparse
import sys

from interarea import __version__
from interarea.errors import UserError


def _cmd_powerflow(args: argparse.Namespace) -> int:
    from interarea.design.pfreport import summary_text, to_json

    from .fileio import write_json
    from .oparg import operating_point_from_args

    def progress(it, err_mw):
        print(f"  flow targets: iteration {it}, largest error {err_mw:.3g} MW", file=sys.stderr)

    res = operating_point_from_args(args, progress=progress)
    print(summary_text(res))
    if args.json:
        write_json(args.json, to_json(res))
        print(f"wrote {args.json}", file=sys.stderr)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from .oparg import add_operating_point_args

    parser = argparse.ArgumentParser(
        prog="interarea",
        description="Damping of inter-area oscillations in the 16-machine 68-bus NETS-NYPS "
                    "system with CSC, SVC and CPS: power flow, FMI plant, H-infinity design, "
                    "ROS 2 controller nodes and co-simulation.",
        epilog="Per-unit values are on the 100 MVA base; run 'interarea COMMAND --help' for details.",
    )
    parser.add_argument("--version", action="version", version=f"interarea {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("powerflow", help="solve the AC power flow with the FACTS devices",
                       description="Newton-Raphson power flow of the 68-bus case with the CSC "
                                   "(reduced series reactance), SVC (reactive injection) and CPS "
                                   "(phase shift); optional NETS->NYPS dispatch, line-flow targets "
                                   "and outages. Prints ties, area interchanges, device operating "
                                   "points and the voltage range.")
    add_operating_point_args(p)
    p.add_argument("--json", metavar="PATH", help="also write buses, branches, ties, areas and "
                                                  "convergence data as JSON")
    p.set_defaults(func=_cmd_powerflow)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UserError as exc:
        print(f"interarea {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interarea {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
