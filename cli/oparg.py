"""Operating-point options shared by every command that needs a solved power flow.

``interarea powerflow``, ``fmu build``, ``modes``, ``residues`` ... all accept
the same options, so one operating point is named the same way everywhere.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from interarea.design.grid.case import LOAD_MODELS, Case, load_case
from interarea.design.grid.powerflow import FlowTargets, PowerFlowResult, solve_operating_point


def add_operating_point_args(parser: argparse.ArgumentParser, default_tie_flow: float | None = None) -> None:
    """Add --case, --tie-flow, --outage, --load-model, --motor, --csc-flow, --cps-flow.

    Parameters
    ----------
    parser : argparse.ArgumentParser
    default_tie_flow : float, optional
        Default of --tie-flow in MW (None: the scheduled generation unchanged).
    """
    tie_default = ("default: the scheduled generation unchanged (about 100 MW)" if default_tie_flow is None
                   else f"default: {default_tie_flow:g} MW, the paper's base case")
    g = parser.add_argument_group("operating point")
    g.add_argument("--case", type=Path, default=None, metavar="FILE",
                   help="case file (TOML); default: the shipped 68-bus case")
    g.add_argument("--tie-flow", type=float, default=default_tie_flow, metavar="MW",
                   help=f"NETS->NYPS interchange to reach by scaling G1..G9 (G13 balances); {tie_default}")
    g.add_argument("--outage", action="append", default=[], metavar="BR",
                   help="take a branch out of service before solving: 8-9 (all circuits), "
                        "1-2:1 (one circuit); repeatable")
    g.add_argument("--load-model", choices=sorted(LOAD_MODELS), default=None,
                   help="every load constant impedance (ci), current (cc) or power (cp); "
                        "default: the case's per-bus mix (all ci). The power flow itself "
                        "is unchanged; the dynamic model converts loads at the solved voltage")
    g.add_argument("--motor", nargs="?", const=-1, type=int, default=None, metavar="BUS",
                   help="add the case's induction-motor load (at its bus, 41, or at BUS)")
    g.add_argument("--csc-flow", type=float, default=None, metavar="MW",
                   help="solve the CSC compensation kc that gives this flow on its branch")
    g.add_argument("--cps-flow", type=float, default=None, metavar="MW",
                   help="solve the CPS angle phi that gives this flow on its branch")


def case_from_args(args: argparse.Namespace) -> Case:
    """The case named by the options, with outages, load model and motor applied."""
    case = load_case(args.case)
    if args.load_model:
        case = case.with_load_model(args.load_model)
    if args.motor is not None:
        case = case.with_motor(True, None if args.motor == -1 else args.motor)
    if args.outage:
        case = case.with_outages(args.outage)
    return case


def targets_from_args(args: argparse.Namespace) -> FlowTargets:
    return FlowTargets(tie_flow_mw=args.tie_flow, csc_flow_mw=args.csc_flow,
                       cps_flow_mw=args.cps_flow)


def operating_point_from_args(args: argparse.Namespace, progress=None) -> PowerFlowResult:
    """Solve the operating point the options name."""
    return solve_operating_point(case_from_args(args), targets_from_args(args), progress=progress)
