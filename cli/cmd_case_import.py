"""``interarea case-import``: a PSS/E RAW + DYR pair as a case file of the project."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "case-import", help="import a PSS/E case (RAW + DYR) as a case file, read by ANDES",
        description="Read a PSS/E network (RAW, v32/v33/v34) and its dynamic data (DYR) with ANDES' PSS/E "
                    "readers and write them as one case file (TOML) of this project: buses with their "
                    "numbers, names and kV bases, branches, loads, shunts and generators per unit on the "
                    "system base; machines (GENROU, GENCLS), exciters (IEEEX1) and governors (TGOV1) on "
                    "each machine's own MVA base, with PSS/E's parameters. Anything else -- another DYR "
                    "model, a generator without a machine model, a three-winding transformer -- is "
                    "refused in one line that names it. Reads with the andes package (a dependency); its "
                    "first use generates code under ~/.andes (some seconds). The format and what ANDES' "
                    "reader leaves out: docs/cases.md.",
        epilog="example: interarea case-import npcc.raw npcc_full.dyr -o npcc.toml --name 'NPCC 140-bus'")
    p.add_argument("raw", type=Path, metavar="RAW", help="PSS/E network data (.raw)")
    p.add_argument("dyr", type=Path, metavar="DYR", help="PSS/E dynamic data (.dyr)")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="OUT.toml",
                   help="case file to write (written whole or not at all)")
    p.add_argument("--name", default=None, help="the case's name (default: from the file names)")
    p.add_argument("--source", default=None, metavar="TEXT",
                   help="where the files come from, written into the case's header")
    p.add_argument("--facts", type=Path, default=None, metavar="FACTS.toml",
                   help="[facts.csc], [facts.svc], [facts.cps] tables (the 68-bus case's format) to append: "
                        "the FACTS devices of a study, which PSS/E data has none of "
                        "(e.g. design/grid/cases/source/npcc_facts.toml)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from interarea.core.errors import UserError
    from interarea.design.grid.psse import import_psse, write_case

    if args.output.suffix != ".toml":
        raise UserError(f"output {args.output} must end in .toml")
    if not args.output.parent.is_dir():  # before the import: its seconds are not wasted
        raise UserError(f"cannot write {args.output}: folder {args.output.parent} does not exist")

    def progress(line: str) -> None:
        print(f"  {line}", file=sys.stderr)

    imported = import_psse(args.raw, args.dyr, name=args.name, source=args.source, facts=args.facts,
                           progress=progress)
    for note in imported.notes:
        progress(f"note: {note}")
    path = write_case(imported, args.output)
    case = imported.case
    print(f"{path}: {len(case.buses)} buses, {len(case.branches)} branches, {len(case.machines)} machines, "
          f"{len(case.exciters)} exciters, {len(case.governors)} governors (swing bus {case.slack_bus().number})")
    return 0
