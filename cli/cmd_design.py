"""``interarea design``: the paper's sequential H-infinity design of the three damping controllers."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from interarea.oparg import add_operating_point_args, operating_point_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "design", help="sequential LMI H-infinity design of the CSC, SVC and CPS damping controllers",
        description="The paper's procedure on the plant FMU: linearize at the operating point "
                    "(default: the 700 MW base case), then for the CSC, the SVC and the CPS in turn: "
                    "reduce the device's plant by balanced truncation, synthesize an LMI mixed-"
                    "sensitivity H-infinity controller with the paper's weights, reduce it, scale its "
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
                         step_size=args.step_size, retune=not args.no_retune)
    cfile, reused = run_design(op, opts, args.out_dir, signals=args.signals, force=args.force, progress=say)
    if not reused and not args.no_validation:
        _validate(cfile, args.out_dir, say)
    print(f"controller file: {cfile}" + (" (reused)" if reused else ""))
    print(f"report: {args.out_dir / 'report.md'}")
    return 0


def _validate(cfile_path: Path, out_dir: Path, say) -> None:
    """The new controllers over the linear space of the robustness sweep, the design set and the
    validation set side by side at the end of the report (issue 14), the points in validation.json.

    The sweep runs on a local Dask cluster with its per-point cache (docs/robustness.md); no fault
    runs (``interarea robustness`` makes them).
    """
    from interarea.controllers.spec import load_controller_file
    from interarea.core.fileio import write_atomic, write_json
    from interarea.sweep.engine import SweepConfig, default_cache_dir, run_sweep
    from interarea.sweep.points import DEFAULT_SAMPLE, DEFAULT_SEED, default_points
    from interarea.sweep.report import split_markdown

    points = default_points()
    say(f"validation: the controllers over {len(points)} points of the robustness sweep's linear space "
        f"(design and validation sets)")
    doc = run_sweep(SweepConfig(controllers=load_controller_file(cfile_path), points=points, ros_sample=0,
                                options={"points_file": None, "faults_file": None, "sample": DEFAULT_SAMPLE,
                                         "seed": DEFAULT_SEED}, cache_dir=default_cache_dir(),
                                progress=False))
    write_json(out_dir / "validation.json", doc)
    report = out_dir / "report.md"
    write_atomic(report, report.read_text(encoding="utf-8").rstrip("\n") + "\n\n" + split_markdown(doc))
    say(f"validation: {doc['seconds']:.0f} s; the two sets side by side at the end of {report}")
