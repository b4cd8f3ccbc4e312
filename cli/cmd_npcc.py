"""``interarea npcc``: the NPCC 140-bus study (design, validation sample, the plant for the fault run)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

#: Where the study's outputs are committed.
DEFAULT_OUT = Path("docs/npcc")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "npcc", help="the NPCC 140-bus study: design on an imported grid, validation sample, fault run",
        description="The design procedure of `interarea design` on the NPCC 140-bus, 48-machine case imported "
                    "from PSS/E (design/grid/cases/npcc_140.toml, with the FACTS devices of "
                    "cases/source/npcc_facts.toml): residue-chosen signals, the sequential CSC -> SVC -> CPS "
                    "H-infinity design on the pre- and post-fault models, and the controllers judged on a "
                    "sample of operating points the design did not see (loading x0.9 to x1.1, every single "
                    "outage of an inter-area branch). What the study changes in the data and why: "
                    "design/procedure/npcc_study.py and docs/cases.md.",
        epilog="example: interarea npcc design && interarea npcc fmu && interarea run docs/npcc/fault_scenario.yaml")
    steps = p.add_subparsers(dest="step", metavar="STEP", required=True)
    d = steps.add_parser("design", help="design the controllers and evaluate them on the validation sample "
                                        "(about 5 minutes)",
                         description="Write controllers.yaml, report.md, study.json and fault_scenario.yaml "
                                     "into the output folder.")
    d.add_argument("--out-dir", type=Path, default=DEFAULT_OUT, metavar="DIR",
                   help="output folder (default %(default)s; created)")
    d.add_argument("--no-sample", action="store_true", help="design only, no validation sample")
    d.set_defaults(func=run_design)
    f = steps.add_parser("fmu", help="build the plant FMU of the study's operating point (what the fault "
                                     "scenario names)")
    f.add_argument("-o", "--output", type=Path, default=DEFAULT_OUT / "plant.fmu", metavar="PATH",
                   help="the .fmu to write (default %(default)s)")
    f.set_defaults(func=run_fmu)


def run_design(args: argparse.Namespace) -> int:
    from interarea.design.procedure.npcc_study import run_study, write_study

    t0 = time.perf_counter()

    def say(msg: str) -> None:
        print(f"  [{time.perf_counter() - t0:7.1f} s] {msg}", file=sys.stderr, flush=True)

    result = run_study(progress=say, sample=not args.no_sample)
    cfile = write_study(result, args.out_dir)
    met = sum(p.passed for p in result.sample)
    evaluated = sum(not p.left_out for p in result.sample)
    print(f"{cfile}: {len(result.design.stages)} controllers; validation sample: {met} of {evaluated} points "
          f"meet every criterion; report {args.out_dir / 'report.md'}")
    return 0


def run_fmu(args: argparse.Namespace) -> int:
    from interarea.core.errors import UserError
    from interarea.design.procedure.npcc_study import build_study_fmu

    if not args.output.parent.is_dir():
        raise UserError(f"cannot write {args.output}: folder {args.output.parent} does not exist")
    path = build_study_fmu(args.output)
    print(path)
    return 0
