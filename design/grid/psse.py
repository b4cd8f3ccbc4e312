"""Import a PSS/E case (RAW network + DYR dynamic data) into the project's case format.

The files are read by ANDES (the PyPI package ``andes``, its PSS/E readers
``andes.io.psse``), not by a parser of this project: ANDES builds its system
from the RAW file (buses, loads, shunts, generators, lines, transformers,
areas, every value per unit on the system base) and keeps the DYR records as
tables with PSS/E's parameter names (``System.dyr_dict``). This module turns
those into a case file (format: ``design/grid/cases/npcc_140.toml``'s header and
``docs/cases.md``) and refuses, with one line naming the item, what the case
format or the project's models cannot hold:

* a dynamic model other than GENROU, GENCLS (machines), IEEEX1 (exciter) and
  TGOV1 (governor), naming the model and the generator;
* a generator without a machine model, or with two; an exciter or governor of
  no generator, or a second one; an IEEEX1 on a classical (GENCLS) machine;
* generators at one bus with different voltage set points, a second swing
  bus, or none;
* a branch with a shunt conductance, a transformer with a magnetizing
  admittance, a three-winding transformer (ANDES makes it a star of three).

What ANDES' RAW reader itself drops or folds cannot be seen from its output
and is listed in ``docs/cases.md`` (constant-current and -admittance loads at
the RAW voltage, line-end shunts, remote voltage regulation, DC lines).

ANDES is a test dependency of the project, imported here only when an import
runs (it takes a second, and its first use generates code under ``~/.andes``).
``python -m interarea.design.grid.psse`` rewrites the shipped NPCC case from
ANDES' own copies of its files.
"""

from __future__ import annotations

import argparse
import hashlib
import logging
import math
import re
import sys
from collections import Counter
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path

from interarea.core.errors import UserError
from interarea.core.fileio import write_atomic
from interarea.design.grid.case import IEEEX1_KEYS, TGOV1_KEYS, Case, case_from_toml
from interarea.design.grid.casegen import CASE_FORMAT_VERSION, CASES_DIR, toml_table, toml_value

#: The DYR models the importer carries, and what each becomes in the case.
SUPPORTED_MODELS = {"GENROU": "machine", "GENCLS": "machine", "IEEEX1": "exciter", "TGOV1": "governor"}
#: GENROU's columns in ANDES' DYR table (its ``psse-dyr.yaml``, PSS/E's order) -> the case's names.
GENROU_COLUMNS = {"Td10": "Td10", "Td20": "Td20", "Tq10": "Tq10", "Tq20": "Tq20", "H": "H", "D": "D",
                  "Xd": "xd", "Xq": "xq", "Xd1": "xd1", "Xq1": "xq1", "Xd2": "xd2", "Xl": "xl",
                  "S10": "S10", "S12": "S12"}
#: The ANDES models the RAW reader fills (besides the DYR's): anything else is not carried.
NETWORK_MODELS = {"Bus", "PQ", "Shunt", "PV", "Slack", "Line", "Area"}

#: The shipped NPCC case: ANDES' copies of the CURENT NPCC 140-bus, 48-machine files.
NPCC_RAW, NPCC_DYR = "npcc/npcc.raw", "npcc/npcc_full.dyr"
NPCC_CASE = CASES_DIR / "npcc_140.toml"
#: The FACTS devices of the NPCC study (candidate locations, chosen by a residue screening: the
#: file's comments), appended to the shipped case.
NPCC_FACTS = CASES_DIR / "source" / "npcc_facts.toml"
NPCC_NAME = "NPCC 140-bus, 48-machine system"
NPCC_SOURCE = ("ANDES case library (andes/cases/npcc/): CURENT NPCC 48-machine testbed, converted from "
               "PST by Bin Wang, revised by Yin Lei 2013")


@dataclass
class ImportedCase:
    """The result of :func:`import_psse`.

    Attributes
    ----------
    text : str
        The case file's TOML text.
    case : Case
        The same, read back and checked by the case loader.
    counts : dict
        ``{what: how many}`` of buses, branches, and every DYR model carried.
    notes : list of str
        What was left out on purpose (out-of-service generators).
    """

    text: str
    case: Case
    counts: dict
    notes: list[str] = field(default_factory=list)


@dataclass
class _Gen:
    """One generator of the RAW file as ANDES read it (PV or Slack), values as the case wants them."""

    number: int          # ANDES' idx: the generator's place in the RAW file, 1, 2, ...
    bus: int
    id: str
    in_service: bool
    swing: bool
    base_mva: float
    p_pu: float
    q_pu: float
    v_pu: float
    q_max_pu: float
    q_min_pu: float
    ra: float            # the RAW's source impedance ZSORCE on the machine base
    xs: float
    angle_rad: float = 0.0

    @property
    def label(self) -> str:
        return f"generator at bus {self.bus} (id {self.id})"


# ---------------------------------------------------------------------------
# Reading through ANDES
# ---------------------------------------------------------------------------

class AndesLog(logging.Handler):
    """Keeps ANDES' error messages so that a failure can say what ANDES said, in one line."""

    def __init__(self):
        super().__init__(logging.ERROR)
        self.messages: list[str] = []

    def emit(self, record):
        self.messages.append(record.getMessage())

    def why(self) -> str:
        """The last two errors ANDES logged, or that it gave none."""
        return "; ".join(self.messages[-2:]) if self.messages else "ANDES gave no reason"


@contextmanager
def quiet_andes():
    """ANDES logs its progress at INFO and its data corrections at WARNING, through its logger: none
    of it is printed inside this block; its errors are kept (the :class:`AndesLog` yielded) for the
    caller's own error message, and the logger is put back as it was."""
    log = logging.getLogger("andes")
    level, propagate = log.level, log.propagate
    grab = AndesLog()
    log.addHandler(grab)
    log.setLevel(logging.ERROR)
    log.propagate = False
    try:
        yield grab
    finally:
        log.removeHandler(grab)
        log.setLevel(level)
        log.propagate = propagate


def _readable(path: Path, what: str) -> None:
    try:
        with path.open("rb") as fh:
            fh.read(1)
    except OSError as exc:
        raise UserError(f"{what} file {path}: {exc.strerror or exc}") from None


def read_with_andes(raw: Path, dyr: Path):
    """ANDES' system of a RAW + DYR pair, set up (every network value per unit on the system base).

    Parameters
    ----------
    raw, dyr : Path
        The PSS/E files (RAW v32/v33/v34, DYR).

    Returns
    -------
    andes.System
        With ``dyr_dict``, the DYR records per model with PSS/E's parameter names.

    Raises
    ------
    UserError
        If andes is not installed, a file cannot be read, or ANDES cannot parse it (with what it said).
    """
    _readable(raw, "RAW")
    _readable(dyr, "DYR")
    try:
        import andes  # heavy (about a second): imported only when an import runs
    except ImportError:
        raise UserError("importing a PSS/E case needs the andes package: pip install 'andes>=2.0,<3' "
                        "(a dependency of the project: reinstall it)") from None
    with quiet_andes() as said:
        # The system itself is ANDES' models (generated code on first use): an error there is no
        # fault of the files and keeps its traceback.
        system = andes.System(case=str(raw), addfile=str(dyr), input_format="psse", add_format="psse",
                              no_output=True, default_config=True)
        try:
            parsed = andes.io.parse(system)
        except Exception as exc:  # noqa: BLE001 - whatever ANDES' parser trips on is bad input here
            raise UserError(f"ANDES could not read {raw.name} + {dyr.name} (PSS/E RAW v32-v34 and DYR?): "
                            f"{type(exc).__name__}: {exc}") from None
        # The DYR's own checks come first: they name the record, ANDES' failure only the file.
        if hasattr(system, "dyr_dict"):
            _check_dyr_records(system.dyr_dict, dyr.name, _gen_keys(system))
        if not parsed:
            raise UserError(f"ANDES could not read {raw.name} + {dyr.name}: {said.why()}")
        try:
            ok = system.setup()
        except Exception as exc:  # noqa: BLE001 - as above: ANDES' setup checks the data it read
            raise UserError(f"ANDES could not set up {raw.name} + {dyr.name}: {type(exc).__name__}: {exc}") from None
        if ok is False:
            why = said.messages[-1] if said.messages else "no reason given"
            raise UserError(f"ANDES could not set up {raw.name} + {dyr.name}: {why}")
    return system


def _gen_keys(system) -> dict[tuple[int, str], str]:
    """``(bus, id) -> label`` of the RAW's generators."""
    out = {}
    for mdl in (system.PV, system.Slack):
        for bus, sub in zip(mdl.bus.v, mdl.subidx.v):
            out[(int(bus), _machine_id(sub))] = f"generator at bus {int(bus)} (id {_machine_id(sub)})"
    return out


def _machine_id(value) -> str:
    """A PSS/E machine id as text: ANDES reads ``'1 '`` (RAW) and ``1`` (DYR) both as the number 1."""
    if isinstance(value, float) and value.is_integer():
        value = int(value)
    return str(value.item() if hasattr(value, "item") else value).strip()


def _records(table) -> list[tuple[int | None, str, dict]]:
    """``(bus, id, {column: value})`` of each row of a DYR table (bus and id its first two columns).

    A record that is not a generator's -- ANDES' own extensions, e.g. ``Line 'Toggle' Line_8 2.0 /``
    (a line switching event in ANDES' Kundur file) -- has no bus number there: its bus is None and
    its "id" is what stands in those two columns, for the refusal to name it.
    """
    out = []
    for row in table.to_dict(orient="records"):
        values = list(row.values())
        try:
            bus = int(values[0])
        except (TypeError, ValueError):
            out.append((None, " ".join(str(v) for v in values[:2]), row))
            continue
        out.append((bus, _machine_id(values[1]), row))
    return out


def _check_dyr_records(dyr_dict: dict, dyr_name: str, gens: dict) -> None:
    """Refuse the first DYR record of a model the project does not support, naming it and its
    generator; then the first record of a generator the RAW file does not have."""
    records = [(model, bus, mid) for model, table in dyr_dict.items() for bus, mid, _ in _records(table)]
    unsupported = [r for r in records if r[0] not in SUPPORTED_MODELS]
    if unsupported:
        model, bus, mid = unsupported[0]
        what = (f"record {mid!r} (not a generator's)" if bus is None
                else gens.get((bus, mid), f"record at bus {bus} (id {mid})"))
        more = f"; {len(unsupported) - 1} more records of unsupported models" if len(unsupported) > 1 else ""
        raise UserError(f"{dyr_name}: {what}: model {model} is not supported "
                        f"(supported: {', '.join(SUPPORTED_MODELS)}){more}")
    for model, bus, mid in records:
        if (bus, mid) not in gens:
            raise UserError(f"{dyr_name}: {model} at bus {bus} (id {mid}): the RAW file has no such generator")


# ---------------------------------------------------------------------------
# ANDES' system -> the case's rows
# ---------------------------------------------------------------------------

def _values(param) -> list:
    """A parameter's values as plain Python numbers and strings."""
    return [v.item() if hasattr(v, "item") else v for v in param.v]


def _in_service_sums_by_bus(model, first: str, second: str) -> dict[int, list[float]]:
    """``bus -> [sum of first, sum of second]`` over the in-service rows of an ANDES model (loads, shunts)."""
    out: dict[int, list[float]] = {}
    for bus, u, a, b in zip(*(_values(getattr(model, k)) for k in ("bus", "u", first, second))):
        if u:
            acc = out.setdefault(int(bus), [0.0, 0.0])
            acc[0] += a
            acc[1] += b
    return out


def _generators(system) -> list[_Gen]:
    gens = []
    for mdl, swing in ((system.PV, False), (system.Slack, True)):
        cols = {k: _values(getattr(mdl, k)) for k in ("idx", "bus", "subidx", "u", "Sn", "p0", "q0", "v0",
                                                      "qmax", "qmin", "ra", "xs")}
        angles = _values(mdl.a0) if swing else [0.0] * mdl.n
        for i in range(mdl.n):
            gens.append(_Gen(number=int(cols["idx"][i]), bus=int(cols["bus"][i]),
                             id=_machine_id(cols["subidx"][i]), in_service=cols["u"][i] != 0, swing=swing,
                             base_mva=float(cols["Sn"][i]), p_pu=float(cols["p0"][i]), q_pu=float(cols["q0"][i]),
                             v_pu=float(cols["v0"][i]), q_max_pu=float(cols["qmax"][i]),
                             q_min_pu=float(cols["qmin"][i]), ra=float(cols["ra"][i]), xs=float(cols["xs"][i]),
                             angle_rad=float(angles[i])))
    return sorted(gens, key=lambda g: g.number)  # the RAW's order


def _bus_rows(system, gens: list[_Gen], raw_name: str) -> list[dict]:
    """One row per bus: type from its in-service generators, schedule, loads and shunts summed."""
    gens = [g for g in gens if g.in_service]
    at: dict[int, list[_Gen]] = {}
    for g in gens:
        at.setdefault(g.bus, []).append(g)
    swings = [g for g in gens if g.swing]
    if len(swings) != 1:
        raise UserError(f"{raw_name}: {len(swings)} swing (type 3) buses with an in-service generator; "
                        f"the case needs exactly one")
    load = _in_service_sums_by_bus(system.PQ, "p0", "q0")
    shunt = _in_service_sums_by_bus(system.Shunt, "g", "b")
    rows = []
    for number, name, kv, area, v0, a0 in zip(*(_values(getattr(system.Bus, k))
                                                 for k in ("idx", "name", "Vn", "area", "v0", "a0"))):
        number = int(number)
        name = str(name).strip()
        if kv == 1.0 and re.fullmatch(r"\d+_\d+_\d+", name):
            raise UserError(f"{raw_name}: three-winding transformer {name.replace('_', '-')} is not "
                            f"supported (ANDES models it as a star of three branches around bus {number})")
        mine = at.get(number, [])
        kind = "slack" if any(g.swing for g in mine) else "PV" if mine else "PQ"
        # ANDES holds angles in rad; 10 decimals of a degree give back the RAW's own numbers.
        v_pu, angle = float(v0), round(math.degrees(a0), 10)
        if mine:
            setpoints = sorted({g.v_pu for g in mine})
            if setpoints[-1] - setpoints[0] > 1e-9:
                raise UserError(f"{raw_name}: bus {number}: its generators hold different voltages "
                                f"({', '.join(f'{v:g}' for v in setpoints)} pu); one bus has one set point")
            v_pu = mine[0].v_pu
            if kind == "slack":
                angle = round(math.degrees(next(g for g in mine if g.swing).angle_rad), 10)
        pl, ql = load.get(number, (0.0, 0.0))
        gs, bs = shunt.get(number, (0.0, 0.0))
        rows.append({
            "bus": number, "name": name, "base_kv": float(kv), "type": kind, "area": int(area),
            "v_pu": v_pu, "angle_deg": angle,
            "p_gen_pu": float(sum(g.p_pu for g in mine)), "q_gen_pu": float(sum(g.q_pu for g in mine)),
            "p_load_pu": float(pl), "q_load_pu": float(ql), "g_shunt_pu": float(gs), "b_shunt_pu": float(bs),
            # PSS/E's PL, QL are constant MVA; the power flow is constant power whatever the mix.
            "load_p_z": 0.0, "load_p_i": 0.0, "load_p_p": 1.0,
            "load_q_z": 0.0, "load_q_i": 0.0, "load_q_p": 1.0,
        })
    return rows


def _branch_rows(system, raw_name: str) -> list[dict]:
    """Lines and two-winding transformers; parallel circuits numbered 1, 2, ... in the file's order
    (ANDES keeps no PSS/E circuit id)."""
    cols = {k: _values(getattr(system.Line, k)) for k in ("bus1", "bus2", "u", "r", "x", "b", "g", "b1", "g1",
                                                          "b2", "g2", "tap", "phi", "trans")}
    rows = []
    seen: Counter = Counter()
    for i in range(system.Line.n):
        c = {k: v[i] for k, v in cols.items()}
        f, t = int(c["bus1"]), int(c["bus2"])
        where = f"{raw_name}: {'transformer' if c['trans'] else 'branch'} {f}-{t}"
        if c["g"] or c["g1"] or c["g2"] or c["b1"] or c["b2"]:
            raise UserError(f"{where}: a shunt conductance or a one-ended susceptance is not supported "
                            f"(the case's b_pu is charging split between the two ends)")
        if c["trans"] and c["b"]:
            raise UserError(f"{where}: a magnetizing admittance is not supported (it sits at one winding; "
                            f"the case's b_pu is charging split between the two ends)")
        seen[(min(f, t), max(f, t))] += 1
        rows.append({"from": f, "to": t, "circuit": seen[(min(f, t), max(f, t))],
                     "r_pu": float(c["r"]), "x_pu": float(c["x"]), "b_pu": float(c["b"]),
                     "tap": float(c["tap"]), "shift_deg": math.degrees(c["phi"]),
                     "in_service": bool(c["u"])})
    return rows


def _dynamic_rows(dyr_dict: dict, gens: list[_Gen], dyr_name: str) -> tuple[list, list, list, list[str]]:
    """Machines, exciters and governors from the DYR tables, each tied to its RAW generator."""
    by_key = {(g.bus, g.id): g for g in gens}
    models: dict[int, tuple[str, dict]] = {}
    controls: dict[str, dict[int, dict]] = {"IEEEX1": {}, "TGOV1": {}}
    for model, table in dyr_dict.items():
        for bus, mid, row in _records(table):
            g = by_key[(bus, mid)]  # every record has its generator: read_with_andes checked
            if SUPPORTED_MODELS[model] == "machine":
                if g.number in models:
                    raise UserError(f"{dyr_name}: {g.label}: two machine models ({models[g.number][0]}, {model})")
                models[g.number] = (model, row)
            else:
                if g.number in controls[model]:
                    raise UserError(f"{dyr_name}: {g.label}: two {model} records")
                controls[model][g.number] = row
    machines, exciters, governors, notes = [], [], [], []
    for g in gens:
        if not g.in_service:
            notes.append(f"{g.label} is out of service: not imported")
            continue
        if g.number not in models:
            raise UserError(f"{dyr_name}: {g.label} has no machine model (GENROU or GENCLS)")
        model, row = models[g.number]
        m = {"machine": g.number, "bus": g.bus, "id": g.id, "model": model.lower(), "base_mva": g.base_mva,
             "p_gen_pu": g.p_pu, "q_gen_pu": g.q_pu, "q_max_pu": g.q_max_pu, "q_min_pu": g.q_min_pu}
        if model == "GENROU":
            params = {name: float(row[col]) for col, name in GENROU_COLUMNS.items()}
            params["ra"] = g.ra
            m.update({k: params[k] for k in ("H", "D", "ra", "xl", "xd", "xq", "xd1", "xq1", "xd2",
                                             "Td10", "Tq10", "Td20", "Tq20", "S10", "S12")})
        else:  # GENCLS: a voltage behind the RAW's source reactance, as PSS/E (and ANDES) use it
            m.update({"H": float(row["H"]), "D": float(row["D"]), "ra": g.ra, "xd1": g.xs})
        machines.append(m)
        if g.number in controls["IEEEX1"]:
            row = controls["IEEEX1"][g.number]
            if model == "GENCLS":
                raise UserError(f"{dyr_name}: {g.label}: IEEEX1 on a GENCLS machine, which has no field winding")
            if row.get("Switch", 0.0) != 0.0:
                raise UserError(f"{dyr_name}: {g.label}: IEEEX1 with Switch = {row['Switch']:g} is not "
                                f"supported (only 0)")
            exciters.append({"machine": g.number, "type": "ieeex1",
                             **{k: float(row[k]) for k in IEEEX1_KEYS}})
        if g.number in controls["TGOV1"]:
            row = controls["TGOV1"][g.number]
            governors.append({"machine": g.number, "type": "tgov1", **{k: float(row[k]) for k in TGOV1_KEYS}})
    return machines, exciters, governors, notes


# ---------------------------------------------------------------------------
# The case file
# ---------------------------------------------------------------------------

HEADER = """\
# interarea case file: {name}.
#
# GENERATED by `interarea case-import` (design/grid/psse.py: the files read by
# ANDES' PSS/E readers, andes.io.psse) from
#   {raw}  sha256 {raw_sha}
#   {dyr}  sha256 {dyr_sha}
# Source: {source}.
# Regenerate: docs/cases.md. Edit the importer or the source files, not this file.
{notes}#
# Units: per unit on base_mva and frequency_hz, except machine, exciter and
# governor data, which are on each machine's own base_mva (PSS/E's convention);
# angles in degrees; time constants in s. The format is the 68-bus case's (its
# header: design/grid/cases/nets_nyps_68.toml) with these optional fields:
#
#   [[bus]]       name and base_kv: the RAW's bus name and voltage base (kV).
#                 Loads are the RAW's constant-MVA PL, QL (load_*_p = 1).
#   [[branch]]    circuit numbers 1, 2, ... per bus pair in the RAW's order
#                 (PSS/E's circuit ids are not kept); tap and shift_deg are
#                 the transformer's ratio and phase shift at the from bus.
#   [[machine]]   machine (the generator's place in the RAW), bus, id (PSS/E
#                 machine id), model, base_mva (MBASE), and the generator's own
#                 p_gen_pu, q_gen_pu (the RAW's PG, QG: PV buses' Q is solved),
#                 q_max_pu, q_min_pu (QT, QB: data, the power flow does not
#                 enforce them). Then by model:
#                 model = "genrou": PSS/E GENROU, H, D, ra, xl, xd, xq, xd1
#                   (x'd), xq1 (x'q), xd2 (x''d = x''q), Td10, Tq10 (T'd0,
#                   T'q0), Td20, Tq20 (T''d0, T''q0), S10, S12 (saturation at
#                   1.0 and 1.2 pu); ra is the RAW's source resistance ZR.
#                 model = "gencls": PSS/E GENCLS, H, D, ra, xd1 (the RAW's
#                   source impedance ZR + j ZX).
#                 (model = "subtransient", the default: the 68-bus case's PST columns.)
#   [[exciter]]   type = "ieeex1": PSS/E IEEEX1, TR, KA, TA, TB, TC, VRMAX,
#                 VRMIN, KE, TE, KF1 (KF), TF1, E1, SE1 (SE(E1)), E2, SE2.
#   [[governor]]  type = "tgov1": PSS/E TGOV1, R, T1, VMAX, VMIN, T2, T3, Dt.
#
# {facts_note}
"""


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _facts_text(path: Path) -> str:
    """The ``[facts.*]`` tables of a file, as its text (comments kept), checked to hold nothing else."""
    import tomllib

    _readable(path, "FACTS")
    text = path.read_text(encoding="utf-8")
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise UserError(f"{path}: not a TOML file: {e}") from None
    other = sorted(set(doc) - {"facts"}) + sorted(set(doc.get("facts", {})) - {"csc", "svc", "cps"})
    if other or not doc.get("facts"):
        raise UserError(f"{path}: a FACTS file holds [facts.csc], [facts.svc], [facts.cps] tables only"
                        + (f", not {other[0]!r}" if other else ""))
    return text


def import_psse(raw: str | Path, dyr: str | Path, *, name: str | None = None, source: str | None = None,
                facts: str | Path | None = None, progress=None) -> ImportedCase:
    """Read a PSS/E RAW + DYR pair with ANDES and build the project's case file from it.

    Parameters
    ----------
    raw, dyr : str or Path
        The network (RAW v32/v33/v34) and the dynamic data (DYR).
    name : str, optional
        The case's name; default from the file names.
    source : str, optional
        Where the files come from, for the header (default: "not stated").
    facts : str or Path, optional
        A TOML file of ``[facts.csc]``, ``[facts.svc]``, ``[facts.cps]`` tables (the 68-bus
        case's format): the devices appended to the case, with the file's comments. PSS/E has
        no such devices; without it the case has none.
    progress : callable, optional
        Called with one line of text at each stage.

    Returns
    -------
    ImportedCase
        The text, the case read back from it, counts and notes.

    Raises
    ------
    UserError
        For a missing or unreadable file, anything ANDES cannot parse, and what the case format
        or the project's models cannot hold (the module docstring lists it), in one line that
        names the model, generator, bus or branch.
    """
    raw, dyr = Path(raw), Path(dyr)
    _readable(raw, "RAW")
    _readable(dyr, "DYR")
    say = progress or (lambda line: None)
    say(f"reading {raw.name} + {dyr.name} with ANDES (its first use generates code under ~/.andes, "
        f"some seconds)")
    system = read_with_andes(raw, dyr)
    stray = sorted(m for m, mdl in system.models.items()
                   if mdl.n and m not in NETWORK_MODELS and m not in SUPPORTED_MODELS)
    if stray:
        raise UserError(f"{raw.name} + {dyr.name}: ANDES read {system.models[stray[0]].n} {stray[0]} "
                        f"devices, which the case format does not carry")
    gens = _generators(system)
    buses = _bus_rows(system, gens, raw.name)
    branches = _branch_rows(system, raw.name)
    machines, exciters, governors, notes = _dynamic_rows(system.dyr_dict, gens, dyr.name)
    areas = {int(k): str(n).strip() for k, n in zip(_values(system.Area.idx), _values(system.Area.name))}
    for a in sorted({b["area"] for b in buses} - set(areas)):
        areas[a] = f"Area {a}"  # a bus's area without an area record: a name of its own
    name = name or f"{raw.stem} + {dyr.stem} (PSS/E)"
    notes_text = "".join(f"# Note: {n}.\n" for n in notes)
    facts_text = _facts_text(Path(facts)) if facts is not None else ""
    facts_note = (f"FACTS devices from {Path(facts).name} (appended at the end, with its comments); no "
                  f"[dispatch] or [induction_motor]." if facts is not None else
                  "No FACTS devices, [dispatch] or [induction_motor]: those are the 68-bus study's.")
    text = HEADER.format(name=name, raw=raw.name, dyr=dyr.name, raw_sha=_sha256(raw), dyr_sha=_sha256(dyr),
                         source=source or "not stated", notes=notes_text, facts_note=facts_note) + "\n"
    head = {"format_version": CASE_FORMAT_VERSION, "name": name, "source": source or raw.name,
            "base_mva": float(system.config.mva), "frequency_hz": float(system.config.freq)}
    for k, v in head.items():
        text += f"{k} = {toml_value(v)}\n"
    text += "areas = { " + ", ".join(f"{k} = {toml_value(v)}" for k, v in sorted(areas.items())) + " }\n"
    for table, rows in (("bus", buses), ("branch", branches), ("machine", machines),
                        ("exciter", exciters), ("governor", governors)):
        if rows:
            text += "\n" + toml_table(table, rows)
    if facts_text:
        text += f"\n# ---- from {Path(facts).name} ----\n" + facts_text
    case = case_from_toml(text, f"the case imported from {raw.name} + {dyr.name}")
    counts = {"buses": len(buses), "branches": len(branches), "machines": len(machines),
              **Counter(m["model"].upper() for m in machines), "IEEEX1": len(exciters), "TGOV1": len(governors)}
    say(", ".join(f"{v} {k}" for k, v in counts.items()) + (f"; {len(notes)} notes" if notes else ""))
    return ImportedCase(text=text, case=case, counts=counts, notes=notes)


def source_network(case: Case) -> Case:
    """``case`` without the FACTS devices a study appended (``--facts``): the network as the PSS/E files have it.

    What ANDES, reading the same files, solves and simulates: the oracle's comparisons use it.
    """
    return replace(case, csc=None, svc=None, cps=None)


def write_case(imported: ImportedCase, out: str | Path) -> Path:
    """Write an imported case file whole or not at all."""
    return write_atomic(out, imported.text)


def import_to_file(raw: Path, dyr: Path, out: Path, *, name: str, source: str, facts: Path | None) -> None:
    """Import a RAW + DYR pair and write the case to ``out``, with progress on stderr (the rewrite commands)."""
    imported = import_psse(raw, dyr, name=name, source=source, facts=facts,
                           progress=lambda line: print(line, file=sys.stderr))
    write_case(imported, out)
    print(f"wrote {out}", file=sys.stderr)


def npcc_files() -> tuple[Path, Path]:
    """ANDES' own copies of the NPCC RAW and DYR files (needs andes installed)."""
    try:
        from andes.utils.paths import get_case  # andes is a test dependency: imported when needed
    except ImportError:
        raise UserError("the NPCC files come with the andes package: pip install 'andes>=2.0,<3'") from None
    return Path(get_case(NPCC_RAW)), Path(get_case(NPCC_DYR))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m interarea.design.grid.psse",
        description="Rewrite the shipped NPCC case (design/grid/cases/npcc_140.toml) from ANDES' copies of "
                    "npcc.raw and npcc_full.dyr.")
    parser.add_argument("-o", "--output", type=Path, default=NPCC_CASE, help="case file to write")
    args = parser.parse_args(argv)
    raw, dyr = npcc_files()
    import_to_file(raw, dyr, args.output, name=NPCC_NAME, source=NPCC_SOURCE, facts=NPCC_FACTS)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
