"""The IEEE 39-bus (New England) system with classical machines, as PSS/E RAW + DYR files.

ANDES ships the IEEE 39-bus case twice, and neither copy can be imported as it is:

* ``ieee39/ieee39.raw`` (PSS/E v33, "updated by Jose Conto") has no DYR, four wind plants the
  standard case does not have (buses 2, 10, 20, 25), and two reactive loads ten times the
  standard's (840 Mvar for 84 at bus 7, 323 for 32.3 at bus 16);
* ``ieee39/ieee39_full.xlsx`` (ANDES' own format) has the standard loads and dispatch and
  dynamic data, but its GENROU have x''d below the leakage reactance xl for 9 of the 10
  machines (x''d 0.0026-0.47 pu: the RAW's source reactances), which GENROU cannot have
  (xl < x''d <= x'd); the classic data of the case (Athay et al., 1979) has no subtransient
  values to put instead.

This module writes a pair the importer (:mod:`interarea.design.grid.psse`) takes and ANDES reads
back: the RAW's network as it is (buses, branches, transformers, its two switched shunts, areas,
zones), its load and generator blocks written from the spreadsheet (the wind plants left out),
and a DYR of what the data supports: every machine a **GENCLS** (a voltage behind x'd; H = M/2
and D from the spreadsheet's GENROU, x'd as the generator's source reactance ZX, both on the
machine's MBASE), and its TGOV1N governor written as **TGOV1** (TGOV1N adds its set points
after the droop; with constant set points the two are the same equations). The exciters and
stabilizers of the spreadsheet (IEEEX1, IEEEST) drive a field winding, which GENCLS does not
have: they are left out. The result is a benchmark case of the bench's scaling rows
(``bench/scaling.py``), not a study grid: no exciters, every D is 0, and its swing modes are
damped by the governors and the network's resistance alone.

The RAW is edited as text, by hand: no maintained package writes PSS/E RAW from ANDES' data, and
the edit is two blocks of an existing file whose every other line is kept as it is. The written
RAW is read back by ANDES and checked against the spreadsheet: loads, dispatch,
voltage set points, bases and source impedances to 1e-9 (``CHECK_TOL``); a difference raises.
``python -m interarea.design.grid.ieee39`` rewrites the shipped files and the imported case
(``design/grid/cases/ieee39_classical.toml``) from ANDES' copies.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from interarea.core.errors import UserError
from interarea.core.fileio import write_atomic
from interarea.design.grid.casegen import CASES_DIR

#: ANDES' copies (``andes/cases/``): the network and the spreadsheet of loads, dispatch and dynamics.
IEEE39_RAW, IEEE39_XLSX = "ieee39/ieee39.raw", "ieee39/ieee39_full.xlsx"
#: The written pair, the FACTS devices the benchmark appends, and the imported case.
SOURCE_DIR = CASES_DIR / "source"
CLASSICAL_RAW = SOURCE_DIR / "ieee39_classical.raw"
CLASSICAL_DYR = SOURCE_DIR / "ieee39_classical.dyr"
IEEE39_FACTS = SOURCE_DIR / "ieee39_facts.toml"
IEEE39_CASE = CASES_DIR / "ieee39_classical.toml"
IEEE39_NAME = "IEEE 39-bus New England system, classical machines"
IEEE39_SOURCE = ("ANDES case library (andes/cases/ieee39/): ieee39.raw (network) and ieee39_full.xlsx "
                 "(loads, dispatch, H, D, x'd, TGOV1N), written as GENCLS + TGOV1 by "
                 "interarea.design.grid.ieee39")
#: How closely ANDES' reading of the written RAW must give the spreadsheet's values (pu, s).
CHECK_TOL = 1e-9

_LOAD_BLOCK = "BEGIN LOAD DATA"
_GEN_BLOCK = "BEGIN GENERATOR DATA"


def andes_sources() -> tuple[Path, Path]:
    """ANDES' own ieee39.raw and ieee39_full.xlsx (needs andes installed)."""
    try:
        from andes.utils.paths import get_case  # andes is a test dependency: imported when needed
    except ImportError:
        raise UserError("the IEEE 39-bus files come with the andes package: pip install 'andes>=2.0,<3'") from None
    return Path(get_case(IEEE39_RAW)), Path(get_case(IEEE39_XLSX))


def _spreadsheet(xlsx: Path):
    """ANDES' system of the spreadsheet (input values: on each device's own base, as written)."""
    import andes

    from interarea.design.grid.psse import quiet_andes

    with quiet_andes() as said:
        ss = andes.load(str(xlsx), no_output=True, default_config=True)
    if ss is None:
        raise UserError(f"{xlsx.name}: ANDES could not read it: {said.why()}")
    return ss


def _inputs(model) -> list[dict]:
    return model.as_df(vin=True).to_dict("records")


def _governors(system, governor: str, machine: str, keys: tuple[str, ...]) -> dict[int, list[float]]:
    """A governor model's input values ``keys`` by the bus of the ``machine``-model device each drives."""
    bus_of = {r["idx"]: int(r["bus"]) for r in _inputs(getattr(system, machine))}
    return {bus_of[r["syn"]]: [float(r[k]) for k in keys] for r in _inputs(getattr(system, governor))}


#: TGOV1's DYR parameters in PSS/E's order (ANDES' TGOV1N has the same names).
TGOV1_DYR = ("R", "T1", "VMAX", "VMIN", "T2", "T3", "Dt")


def _num(x: float) -> str:
    """A number as the RAW and DYR take it: 12 significant digits (read back within ``CHECK_TOL``)."""
    return format(float(x), ".12g")


def _block(lines: list[str], begin: str) -> tuple[int, int]:
    """(first, end) line indices of the records of the block that ``begin`` opens."""
    start = next((i for i, ln in enumerate(lines) if begin in ln), None)
    if start is None:
        raise UserError(f"the RAW has no '{begin}' block")
    end = next(i for i in range(start + 1, len(lines)) if lines[i].lstrip().startswith("0 "))
    return start + 1, end


def classical_texts(raw: Path, xlsx: Path) -> tuple[str, str]:
    """The RAW and DYR texts of the classical-machine case (module docstring), not checked.

    Parameters
    ----------
    raw, xlsx : Path
        ANDES' ieee39.raw and ieee39_full.xlsx.
    """
    ss = _spreadsheet(xlsx)
    genrou = {r["gen"]: r for r in _inputs(ss.GENROU)}
    gens = _inputs(ss.PV) + _inputs(ss.Slack)
    missing = [g["idx"] for g in gens if g["idx"] not in genrou]
    if missing:
        raise UserError(f"{xlsx.name}: generator {missing[0]} has no GENROU to take H and x'd from")
    mva = float(ss.config.mva)   # the spreadsheet's per unit base, the RAW's system base (100 MVA)
    lines = raw.read_text().splitlines()
    # Line 3 of a RAW is free text: say what this file is.
    lines[2] = "CLASSICAL MACHINES: LOADS AND GENERATORS FROM ANDES IEEE39_FULL.XLSX (INTERAREA)"

    first, end = _block(lines, _LOAD_BLOCK)
    by_bus = {int(r["bus"]): r for r in _inputs(ss.PQ)}
    loads = []
    for ln in lines[first:end]:
        fields = [f.strip() for f in ln.split(",")]
        bus = int(fields[0])
        if bus not in by_bus:
            raise UserError(f"{raw.name}: the load at bus {bus} is not in {xlsx.name}")
        # PL, QL in MW and Mvar (fields 6 and 7 of a v33 load record); the rest as the RAW has it.
        fields[5], fields[6] = _num(by_bus[bus]["p0"] * mva), _num(by_bus[bus]["q0"] * mva)
        loads.append(",".join(fields))
    lines[first:end] = loads

    first, end = _block(lines, _GEN_BLOCK)
    records = []
    for g in gens:
        m = genrou[g["idx"]]
        # v33: I, ID, PG, QG, QT, QB, VS, IREG, MBASE, ZR, ZX, RT, XT, GTAP, STAT, RMPCT, PT, PB, O1, F1.
        # Powers in MW/Mvar (the spreadsheet's pu on 100 MVA), ZR + j ZX = ra + j x'd on MBASE.
        records.append(",".join([
            str(int(g["bus"])), "'1 '", _num(g["p0"] * mva), _num(g["q0"] * mva), _num(g["qmax"] * mva),
            _num(g["qmin"] * mva), _num(g["v0"]), "0", _num(g["Sn"]), _num(m["ra"]), _num(m["xd1"]),
            "0.0", "0.0", "1.0", "1", "100.0", _num(g["pmax"] * mva), _num(g["pmin"] * mva), "1", "1.0"]))
    lines[first:end] = records

    dyr = [f"/ {IEEE39_NAME}: GENCLS (H = M/2, D of ieee39_full.xlsx's GENROU) and TGOV1 (its TGOV1N)"]
    for g in gens:
        m = genrou[g["idx"]]
        dyr.append(f"{int(g['bus'])} 'GENCLS' 1 {_num(m['M'] / 2)} {_num(m['D'])} /")
    for bus, values in _governors(ss, "TGOV1N", "GENROU", TGOV1_DYR).items():
        dyr.append(f"{bus} 'TGOV1' 1 " + " ".join(_num(v) for v in values) + " /")
    return "\n".join(lines) + "\n", "\n".join(dyr) + "\n"


def check_against_spreadsheet(raw: Path, dyr: Path, xlsx: Path) -> float:
    """Read the written pair with ANDES and compare it with the spreadsheet, device by device.

    Returns
    -------
    float
        The largest difference found (loads, dispatch, set points, bases, ra, x'd, M, D, governors).

    Raises
    ------
    UserError
        If a value differs by more than ``CHECK_TOL`` or a device is missing.
    """
    from interarea.design.grid.psse import read_with_andes

    ours, ref = read_with_andes(raw, dyr), _spreadsheet(xlsx)
    worst = 0.0

    def by_bus(system, model: str, keys: tuple[str, ...]) -> dict[int, list[float]]:
        rows = _inputs(getattr(system, model)) if getattr(system, model).n else []
        return {int(r["bus"]): [float(r[k]) for k in keys] for r in rows if r["u"]}

    def compare(what: str, mine: dict, theirs: dict) -> None:
        nonlocal worst
        if sorted(mine) != sorted(theirs):
            raise UserError(f"{raw.name}: {what} at buses {sorted(mine)}, {xlsx.name}: {sorted(theirs)}")
        for bus, values in theirs.items():
            for k, v in enumerate(values):
                d = abs(mine[bus][k] - v)
                worst = max(worst, d)
                if not d <= CHECK_TOL:
                    raise UserError(f"{raw.name}: {what} at bus {bus} differs from {xlsx.name} by {d:.3g}")

    compare("loads", by_bus(ours, "PQ", ("p0", "q0")), by_bus(ref, "PQ", ("p0", "q0")))
    for mdl in ("PV", "Slack"):
        keys = ("p0", "v0", "Sn", "qmax", "qmin")
        compare(f"{mdl} generators", by_bus(ours, mdl, keys), by_bus(ref, mdl, keys))
    mine = {**by_bus(ours, "PV", ("ra", "xs")), **by_bus(ours, "Slack", ("ra", "xs"))}
    compare("source impedances (ra, x'd)", mine, by_bus(ref, "GENROU", ("ra", "xd1")))
    compare("GENCLS M, D", by_bus(ours, "GENCLS", ("M", "D")), by_bus(ref, "GENROU", ("M", "D")))
    compare("TGOV1", _governors(ours, "TGOV1", "GENCLS", TGOV1_DYR), _governors(ref, "TGOV1N", "GENROU", TGOV1_DYR))
    return worst


def write_classical_files(raw_out: Path = CLASSICAL_RAW, dyr_out: Path = CLASSICAL_DYR) -> float:
    """Write the classical-machine RAW and DYR from ANDES' copies and check them (the largest difference)."""
    raw, xlsx = andes_sources()
    raw_text, dyr_text = classical_texts(raw, xlsx)
    write_atomic(raw_out, raw_text)
    write_atomic(dyr_out, dyr_text)
    return check_against_spreadsheet(Path(raw_out), Path(dyr_out), xlsx)


def main(argv: list[str] | None = None) -> int:
    from interarea.design.grid.psse import import_to_file

    parser = argparse.ArgumentParser(
        prog="python -m interarea.design.grid.ieee39",
        description="Rewrite the IEEE 39-bus classical-machine RAW + DYR (design/grid/cases/source/) from "
                    "ANDES' ieee39.raw and ieee39_full.xlsx, check them against the spreadsheet, and import "
                    "them with the benchmark's FACTS devices into design/grid/cases/ieee39_classical.toml.")
    parser.add_argument("-o", "--output", type=Path, default=IEEE39_CASE, help="case file to write")
    parser.add_argument("--source-dir", type=Path, default=SOURCE_DIR,
                        help="folder for ieee39_classical.raw and .dyr (default: design/grid/cases/source)")
    args = parser.parse_args(argv)
    raw, dyr = args.source_dir / CLASSICAL_RAW.name, args.source_dir / CLASSICAL_DYR.name
    worst = write_classical_files(raw, dyr)
    print(f"wrote {raw}, {dyr}: ANDES reads back the spreadsheet's values to {worst:.1e}", file=sys.stderr)
    import_to_file(raw, dyr, args.output, name=IEEE39_NAME, source=IEEE39_SOURCE, facts=IEEE39_FACTS)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
