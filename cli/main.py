"""The ``interarea`` command line: one entry point, one subcommand per job.

Every subcommand lives in its own module (``cli/cmd_*.py``) that exposes
``register(subparsers)``; the list below is the whole command set. User
errors (:class:`interarea.core.errors.UserError`) print one line to stderr and
exit with status 2; anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from interarea import __version__
from interarea.core.errors import UserError

#: Modules that register subcommands, in the order ``--help`` lists them.
COMMAND_MODULES = [
    "interarea.cmd_powerflow",
    "interarea.cmd_case_import",
    "interarea.cmd_npcc",
    "interarea.cmd_analysis",
    "interarea.cmd_design",
    "interarea.cmd_fmu",
    "interarea.cmd_launch",
    "interarea.cmd_run",
    "interarea.cmd_inspect",
    "interarea.cmd_plot",
    "interarea.cmd_export",
    "interarea.cmd_replay",
    "interarea.cmd_evaluate",
    "interarea.cmd_robustness",
    "interarea.cmd_ringdown",
    "interarea.cmd_demo",
]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="interarea",
        description="Damping of inter-area oscillations in the 16-machine 68-bus NETS-NYPS "
                    "system with CSC, SVC and CPS: power flow, FMI plant, H-infinity design, "
                    "ROS 2 controller nodes and co-simulation.",
        epilog="Per-unit values are on the 100 MVA base. Run 'interarea COMMAND --help' for "
               "the options of each command.",
    )
    parser.add_argument("--version", action="version", version=f"interarea {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    import signal

    # A command started in the background of a non-interactive shell inherits SIGINT ignored, and
    # Python then installs no KeyboardInterrupt handler: `interarea run` or `launch` would not stop
    # on the SIGINT their help promises to handle (seen: a test harness beside busy loops). Restore it.
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    from interarea.jsonout import redirected

    try:
        with redirected(args):
            return int(args.func(args) or 0)
    except UserError as exc:
        print(f"interarea {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"interarea {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
