"""``interarea design``: the paper's sequential H-infinity design of the three damping controllers."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from interarea.oparg import add_operating_point_args, operating_point_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "design", help="sequential H-infinity design of the CSC, SVC and CPS damping controllers",
        description="The paper's procedure on the plant FMU: linearize at the operating point "
                    "(default: the 700 MW base case), then for the CSC, the SVC and the CPS in turn: "
                    "reduce the device's plant by balanced truncation, synthesize a mixed-sensitivity "
                    "H-infinity controller with the paper's weights (--synthesis), reduce it, scale its "
                    "gain for the target damping, close the loop and go on. Then (beyond the paper; "
                    "--no-retune skips it) retune each controller's gain, a lead-lag, a washout and the "
                    "damping of its own complex poles together "
                    "over the operating points of Tables V-VII. Writes the controller file "
                    "the ROS 2 nodes read, a Markdown report with figures, and design.json. Reuses a "
                    "previous design (in the output folder or the committed docs/design/) whose inputs "
                    "are unchanged, unless --force.")
    add_operating_point_args(p, default_tie_flow=700.0)
    p.add_argument("--out-dir", type=Path, default=Path("out/design"), metavar="DIR",
                   help="output folder (default: out/design)")
    p.add_argument("--signals", choices=("paper", "residues"), default="paper",
                   help="feedback signals: the paper's (P 50-51, P 52-68, P 37-65; default) or the "
                        "residue rule's choice")
    p.add_argument("--input-disturbance", type=float, default=1.0, metavar="W",
                   help="weight of the plant-input disturbance added to the S/KS set-up (default 1; "
                        "see the report for why)")
    p.add_argument("--synthesis", choices=("lmi", "riccati"), default="riccati",
                   help="H-infinity synthesis of each device: riccati (the central controller of the problem "
                        "with W2 regularized by a constant 1e-3, SLICOT SB10AD: the one controller that problem "
                        "defines, reproducible; default) or lmi (the paper's singular problem by LMIs, gamma by "
                        "bisection: not reproducible, docs/design.md D23-D24)")
    p.add_argument("--plant-order", type=int, default=10, help="reduced plant order (default 10)")
    p.add_argument("--controller-order", type=int, default=5, help="reduced controller order (default 5)")
    p.add_argument("--settling-time", type=float, default=12.0, metavar="S",
                   help="settling time the gain scaling aims at for each target mode (default 12 s)")
    p.add_argument("--min-damping", type=float, default=None, metavar="ZETA",
                   help="also impose a conic pole region on the LMI design (slow: about 1 min per solve)")
    p.add_argument("--step-size", type=float, default=0.01, metavar="S",
                   help="co-simulation step the controllers must run at (default 0.01 s)")
    p.add_argument("--no-retune", action="store_true",
                   help="stop after the paper's sequential design: no multi-model retuning of each "
                        "controller's gain, lead-lag, washout and pole damping over the operating points of "
                        "Tables V-VII (beyond the paper; about 60 s; see design/procedure/retune.py)")
    p.add_argument("--force", action="store_true", help="design again even if a matching design exists")
    p.add_argument("--no-validation", action="store_true",
                   help="do not evaluate the new controllers over the design and validation sets of the "
                        "robustness sweep's linear space (by default the report ends with both, side by side)")
    p.add_argument("--check-reproducible", action="store_true",
                   help="then design again under five perturbations of the numerics (two BLAS threads; every "
                        "generation and load x (1 +- 1e-9); the conic solver's tolerances x10 and /10), each "
                        "in its own process, judge every design on the validation set and the paper's tables, "
                        "and say whether the outcome changed (reproducibility.json and a report section; "
                        "about 4 min per perturbation)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from interarea.core.errors import UserError
    from interarea.design.procedure.design_run import run_design
    from interarea.design.procedure.sequential import DesignOptions

    for name in ("plant_order", "controller_order"):
        if getattr(args, name) < 1:
            raise UserError(f"--{name.replace('_', '-')} must be at least 1")
    for name in ("input_disturbance", "settling_time", "step_size"):
        v = getattr(args, name)
        if not (v > 0 and v < float("inf")):
            raise UserError(f"--{name.replace('_', '-')} {v}: must be a positive number")
    t0 = time.perf_counter()

    def say(msg):
        print(f"  [{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    op = operating_point_from_args(args)
    say(f"operating point: NETS->NYPS {op.nets_to_nyps_mw:.1f} MW")
    opts = DesignOptions(plant_order=args.plant_order, plant_order_max=max(args.plant_order, 12),
                         controller_order=args.controller_order, input_disturbance=args.input_disturbance,
                         settling_time=args.settling_time, min_damping=args.min_damping,
                         step_size=args.step_size, retune=not args.no_retune, synthesis=args.synthesis)
    cfile, reused = run_design(op, opts, args.out_dir, signals=args.signals, force=args.force, progress=say)
    sweep_doc = None
    if not reused and not args.no_validation:
        sweep_doc = _validate(cfile, args.out_dir, say)
    if args.check_reproducible:
        _check_reproducible(args, sweep_doc, say)
    print(f"controller file: {cfile}" + (" (reused)" if reused else ""))
    print(f"report: {args.out_dir / 'report.md'}")
    return 0


def _validate(cfile_path: Path, out_dir: Path, say) -> dict:
    """The new controllers over the linear space of the robustness sweep, the design set and the
    validation set side by side at the end of the report (issue 14), the points in validation.json.

    The sweep runs on a local Dask cluster with its per-point cache (docs/robustness.md); no fault
    runs (``interarea robustness`` makes them). Returns the sweep document.
    """
    from interarea.core.fileio import write_json
    from interarea.sweep.points import default_points
    from interarea.sweep.report import split_markdown
    from interarea.sweep.reproducibility import linear_validation

    say(f"validation: the controllers over {len(default_points())} points of the robustness sweep's linear "
        f"space (design and validation sets)")
    doc = linear_validation(cfile_path)
    write_json(out_dir / "validation.json", doc)
    report = out_dir / "report.md"
    _put_section(report, split_markdown(doc))
    say(f"validation: {doc['seconds']:.0f} s; the two sets side by side at the end of {report}")
    return doc


def _put_section(report: Path, section: str) -> None:
    """``section`` (a Markdown text starting with its ``## `` heading) at the end of ``report``,
    in place of a section with the same heading (a second run does not add a second copy)."""
    from interarea.core.fileio import write_atomic

    heading = section.lstrip().splitlines()[0]
    text = report.read_text(encoding="utf-8")
    if "\n" + heading + "\n" in text:
        start = text.index("\n" + heading + "\n")
        nxt = text.find("\n## ", start + 1)
        text = text[:start] + (text[nxt:] if nxt >= 0 else "")
    write_atomic(report, text.rstrip("\n") + "\n\n" + section)


def _design_args(args: argparse.Namespace) -> list[str]:
    """The options of this design (not where it goes), for a child ``interarea design``."""
    out = []
    for flag, value in (("--case", args.case), ("--tie-flow", args.tie_flow), ("--load-model", args.load_model),
                        ("--csc-flow", args.csc_flow), ("--cps-flow", args.cps_flow),
                        ("--min-damping", args.min_damping)):
        if value is not None:
            out += [flag, repr(value) if isinstance(value, float) else str(value)]
    for br in args.outage:
        out += ["--outage", br]
    if args.motor is not None:
        out += ["--motor"] + ([] if args.motor == -1 else [str(args.motor)])
    out += ["--signals", args.signals, "--synthesis", args.synthesis,
            "--input-disturbance", repr(args.input_disturbance),
            "--plant-order", str(args.plant_order), "--controller-order", str(args.controller_order),
            "--settling-time", repr(args.settling_time), "--step-size", repr(args.step_size)]
    if args.no_retune:
        out.append("--no-retune")
    return out


def _check_reproducible(args: argparse.Namespace, sweep_doc: dict | None, say) -> None:
    from interarea.core.fileio import write_json
    from interarea.sweep.reproducibility import PERTURBATIONS, check_reproducible, markdown

    say(f"reproducibility: the design again under {len(PERTURBATIONS)} perturbations, each in its own process")
    doc = check_reproducible(args.out_dir, _design_args(args), args.out_dir / "reproducibility", say,
                             base_sweep=sweep_doc)
    write_json(args.out_dir / "reproducibility.json", doc)
    _put_section(args.out_dir / "report.md", markdown(doc))
    say(f"reproducibility: reproduced under every perturbation: {'yes' if doc['all_reproduced'] else 'NO'}; "
        f"every design meets every criterion: {'yes' if doc['all_required_met'] else 'NO'}")
