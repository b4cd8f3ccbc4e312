"""``interarea fmu build``: the nonlinear plant as an FMI 2.0 FMU (Model Exchange + Co-Simulation)."""

from __future__ import annotations

import argparse
import sys

from interarea.oparg import add_operating_point_args, operating_point_from_args
from interarea.plant_fmu.layout import STEP_SIZE_MAX


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``fmu`` (with its ``build`` subcommand) to the ``interarea`` subparsers."""
    p = sub.add_parser(
        "fmu", help="build the plant FMU (FMI 2.0, Model Exchange and Co-Simulation)",
        description="The nonlinear 68-bus plant in C, packaged as an FMI 2.0 FMU.")
    fsub = p.add_subparsers(dest="fmu_command", metavar="SUBCOMMAND")
    b = fsub.add_parser(
        "build", help="compile the C model and pack the .fmu for an operating point",
        description="Solve the operating point named by the options, compile the C model with the "
                    "machine's C compiler at -O2 (cached by source hash under ~/.cache/interarea, "
                    "or $INTERAREA_CACHE) and write one FMI 2.0 FMU with Model Exchange and "
                    "Co-Simulation. The FMU initializes its states from the operating point in its "
                    "resources.")
    add_operating_point_args(b)
    b.add_argument("-o", "--output", required=True, metavar="PATH.fmu", help="FMU file to write")
    b.add_argument("--step-size", type=float, default=None, metavar="S",
                   help="default of the co-simulation step parameter solver.step_size "
                        f"(default 0.005 s, see the step-size study in docs/plant.md; at most {STEP_SIZE_MAX:g} s, "
                        "the largest stable step of the plant's RK4 integrator)")
    b.set_defaults(func=run_build)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])


def run_build(args: argparse.Namespace) -> int:
    """Solve the operating point, build the FMU, print one summary line; 0 on success."""
    from interarea.core.errors import UserError
    from interarea.plant_fmu.builder import build_fmu, check_step_size

    if not args.output.endswith(".fmu"):
        raise UserError(f"output {args.output} must end in .fmu")
    check_step_size(args.step_size)   # before the power flow: a bad step is refused at once

    def progress(msg):
        print(f"  {msg}", file=sys.stderr)

    def pf_progress(it, err_mw):
        print(f"  flow targets: iteration {it}, largest error {err_mw:.3g} MW", file=sys.stderr)

    op = operating_point_from_args(args, progress=pf_progress)
    path = build_fmu(op, args.output, step_size=args.step_size, progress=progress)
    print(f"{path}: NETS->NYPS {op.nets_to_nyps_mw:.1f} MW, kc = {op.devices.kc:.3f}, "
          f"phi = {op.devices.phi_deg:.2f} deg, SVC {op.devices.svc_q_mvar:.1f} MVAr")
    return 0
