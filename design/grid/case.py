"""The case: network, machines, controls and FACTS devices of a power system.

:func:`load_case` reads the project's TOML case file (format in the header of
``design/grid/cases/nets_nyps_68.toml``; the optional tables and fields of a case
imported from PSS/E -- GENROU and GENCLS machines, IEEEX1 exciters, TGOV1
governors, bus names and kV bases -- in the header of
``design/grid/cases/npcc_140.toml`` and ``docs/cases.md``) and checks it; every
problem is reported as one :class:`~interarea.core.errors.UserError` line that
names the item and the value. :class:`Case` is immutable in spirit:
contingencies and load-model changes return modified copies
(:meth:`Case.with_outages`, :meth:`Case.with_load_model`).

The FACTS devices, the induction motor and the dispatch are the 68-bus study's:
a case without them (an imported one) has ``None`` there (no dispatch buses).
"""

from __future__ import annotations

import copy
import hashlib
import math
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from interarea.core.errors import UserError
from interarea.core.perturbation import dispatch_factor
from interarea.design.grid.casegen import DEFAULT_CASE

BUS_TYPES = ("slack", "PV", "PQ")

#: Load models selectable for every bus at once: name -> ((Z, I, P) of the active load, (Z, I, P) of
#: the reactive load). ci, cc and cp are the paper's Table VI. pst is the mix of the Power System
#: Toolbox's 68-bus data (Chow and Rogers; data16m.m, its ``load_con`` on every load bus: 0.5 of the
#: active load constant current, no constant power, no constant reactive current): active 50 %
#: constant current and 50 % constant impedance, reactive all constant impedance.
LOAD_MODELS = {
    "ci": ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),  # constant impedance
    "cc": ((0.0, 1.0, 0.0), (0.0, 1.0, 0.0)),  # constant current
    "cp": ((0.0, 0.0, 1.0), (0.0, 0.0, 1.0)),  # constant power
    "pst": ((0.5, 0.5, 0.0), (1.0, 0.0, 0.0)),  # PST's data16m.m mix
}


@dataclass
class Bus:
    number: int
    type: str
    area: int
    v_pu: float
    angle_deg: float
    p_gen_pu: float
    q_gen_pu: float
    p_load_pu: float
    q_load_pu: float
    g_shunt_pu: float
    b_shunt_pu: float
    load_p_mix: tuple[float, float, float]  # (Z, I, P) fractions of the active load
    load_q_mix: tuple[float, float, float]  # (Z, I, P) fractions of the reactive load
    name: str = ""                           # the source's bus name, where it has one
    base_kv: float | None = None             # the source's voltage base, where it has one


@dataclass
class Branch:
    from_bus: int
    to_bus: int
    circuit: int
    r_pu: float
    x_pu: float
    b_pu: float
    tap: float
    shift_deg: float
    in_service: bool = True
    parallel_count: int = 1  # circuits between the same two buses, set by the case

    @property
    def name(self) -> str:
        """FMU-style name: ``line_50_52``, or ``line_1_2_1`` for one of parallel circuits."""
        base = f"line_{self.from_bus}_{self.to_bus}"
        return f"{base}_{self.circuit}" if self.parallel_count > 1 else base

    @property
    def label(self) -> str:
        """Human label ``50-52`` or ``1-2:1``."""
        base = f"{self.from_bus}-{self.to_bus}"
        return f"{base}:{self.circuit}" if self.parallel_count > 1 else base


@dataclass
class Csc:
    from_bus: int
    to_bus: int
    circuit: int
    kc: float
    T_csc: float
    kc_min: float
    kc_max: float


@dataclass
class Svc:
    bus: int
    q_mvar: float
    T_m: float
    K_r: float
    T_v1: float
    T_v2: float
    T_svc: float
    B_min: float
    B_max: float


@dataclass
class Cps:
    from_bus: int
    to_bus: int
    circuit: int
    phi_deg: float
    T_cps: float
    phi_min_deg: float
    phi_max_deg: float


@dataclass
class InductionMotor:
    enabled: bool
    bus: int
    p_fraction: float
    loading: float
    r_s: float
    x_s: float
    x_m: float
    r_r: float
    x_r: float
    H: float


#: The FACTS devices' outputs (FMU variables) that their limits bound.
DEVICE_OUTPUTS = ("csc.kc", "svc.B", "cps.phi")
#: The signals whose oscillation must settle after the paper's fault (issue 7; FMU names,
#: ``G<k>.delta`` relative to G13): the demo measures them, the design predicts them.
SETTLING_SIGNALS = ("line_8_9.P", "G1.delta", "G14.delta", "G15.delta", "G16.delta")
#: Limit of the SVC's supplementary signal, pu on its voltage reference (the paper gives none;
#: the controllers' limits are written from it).
SVC_SUPPLEMENTARY_LIMIT_PU = 0.1

#: Machine models of ``[[machine]] model``: the PST subtransient model (the default, the 68-bus
#: case's columns) and PSS/E's GENROU and GENCLS, with their parameter names (machine base).
#: Each value: (parameters that must be positive, parameters that must not be negative).
MACHINE_MODELS = {
    "subtransient": (("base_mva", "x_d", "x_d_t", "x_d_st", "x_q", "x_q_t", "x_q_st",
                      "T_d0_t", "T_d0_st", "T_q0_t", "T_q0_st", "H"),
                     ("x_l", "r_a", "d_0", "d_1")),
    # PSS/E GENROU: one subtransient reactance (x''q = x''d), quadratic saturation through
    # S(1.0) and S(1.2); ra is the source impedance's R of the RAW generator record.
    "genrou": (("base_mva", "H", "xd", "xq", "xd1", "xq1", "xd2", "Td10", "Tq10", "Td20", "Tq20"),
               ("D", "ra", "xl", "S10", "S12")),
    # PSS/E GENCLS: the classical model, a voltage behind xd1 (the RAW generator's source X).
    "gencls": (("base_mva", "H", "xd1"), ("D", "ra")),
}
#: Optional fields of every ``[[machine]]``: the source's machine id and the machine's own part of
#: its bus's schedule and reactive limits (pu on the system base). The limits are data: the power
#: flow does not enforce them.
MACHINE_OPTIONAL = ("p_gen_pu", "q_gen_pu", "q_max_pu", "q_min_pu")
#: PSS/E IEEEX1 parameters of ``[[exciter]] type = "ieeex1"`` (pu on the machine base, s).
IEEEX1_KEYS = ("TR", "KA", "TA", "TB", "TC", "VRMAX", "VRMIN", "KE", "TE", "KF1", "TF1",
               "E1", "SE1", "E2", "SE2")
#: PSS/E TGOV1 parameters of ``[[governor]] type = "tgov1"`` (pu on the machine base, s).
TGOV1_KEYS = ("R", "T1", "VMAX", "VMIN", "T2", "T3", "Dt")


def machine_model(machine: dict) -> str:
    """The model of a ``Case.machines`` entry: ``"subtransient"`` (the default), ``"genrou"`` or ``"gencls"``."""
    return machine.get("model", "subtransient")


@dataclass
class Case:
    name: str
    base_mva: float
    frequency_hz: float
    areas: dict[int, str]
    buses: list[Bus]
    branches: list[Branch]
    machines: list[dict]
    exciters: list[dict]
    pss: list[dict]
    csc: Csc | None
    svc: Svc | None
    cps: Cps | None
    motor: InductionMotor | None
    dispatch_buses: list[int]
    source: str = ""
    sha256: str = ""
    notes: list[str] = field(default_factory=list)
    governors: list[dict] = field(default_factory=list)

    def facts(self, device: str):
        """The FACTS device ``"csc"``, ``"svc"`` or ``"cps"``; a UserError if the case has none."""
        found = getattr(self, device)
        if found is None:
            raise UserError(f"case {self.name!r} has no [facts.{device}] device")
        return found

    # -- lookups ---------------------------------------------------------
    @property
    def bus_numbers(self) -> list[int]:
        return [b.number for b in self.buses]

    def bus_index(self) -> dict[int, int]:
        """Map bus number -> row in :attr:`buses`."""
        return {b.number: i for i, b in enumerate(self.buses)}

    def bus(self, number: int) -> Bus:
        for b in self.buses:
            if b.number == number:
                return b
        raise UserError(f"bus {number} is not in the case")

    def slack_bus(self) -> Bus:
        return next(b for b in self.buses if b.type == "slack")

    def area_of(self, bus_number: int) -> int:
        return self.bus(bus_number).area

    def circuits(self, a: int, b: int) -> list[int]:
        """Indices of the branches between buses a and b, either direction."""
        return [i for i, br in enumerate(self.branches)
                if {br.from_bus, br.to_bus} == {a, b}]

    def branch_index(self, from_bus: int, to_bus: int, circuit: int = 1) -> int:
        for i, br in enumerate(self.branches):
            if br.circuit == circuit and {br.from_bus, br.to_bus} == {from_bus, to_bus}:
                return i
        raise UserError(f"branch {from_bus}-{to_bus} circuit {circuit} is not in the case")

    def tie_branches(self, area_a: int = 1, area_b: int = 2) -> list[int]:
        """Indices of the branches joining two areas (default NETS and NYPS)."""
        out = []
        for i, br in enumerate(self.branches):
            areas = {self.area_of(br.from_bus), self.area_of(br.to_bus)}
            if areas == {area_a, area_b}:
                out.append(i)
        return out

    # -- modified copies -------------------------------------------------
    def with_outages(self, specs: list[str]) -> "Case":
        """Copy of the case with the named circuits out of service.

        ``"8-9"`` takes every circuit between buses 8 and 9 out, ``"1-2:1"``
        only circuit 1. Bus order does not matter.
        """
        new = copy.deepcopy(self)
        for spec in specs:
            for i in new.resolve_branch_spec(spec):
                new.branches[i].in_service = False
            new.notes.append(f"outage {spec}")
        return new

    def resolve_branch_spec(self, spec: str) -> list[int]:
        """Branch indices named by ``F-T`` or ``F-T:C``; a clear error otherwise."""
        m = re.fullmatch(r"\s*(\d+)\s*-\s*(\d+)\s*(?::\s*(\d+))?\s*", spec)
        if not m:
            raise UserError(f"branch '{spec}' is not of the form FROM-TO or FROM-TO:CIRCUIT (e.g. 8-9, 1-2:1)")
        a, b = int(m.group(1)), int(m.group(2))
        found = self.circuits(a, b)
        if not found:
            raise UserError(f"branch '{spec}': there is no branch between buses {a} and {b}")
        if m.group(3) is not None:
            c = int(m.group(3))
            found = [i for i in found if self.branches[i].circuit == c]
            if not found:
                raise UserError(f"branch '{spec}': buses {a}-{b} have no circuit {c}")
        return found

    def device_output_limits(self) -> dict[str, tuple[float, float]]:
        """``FMU output -> (min, max)`` of the FACTS devices' outputs (:data:`DEVICE_OUTPUTS`; phi in rad)."""
        csc, svc, cps = self.facts("csc"), self.facts("svc"), self.facts("cps")
        return {"csc.kc": (csc.kc_min, csc.kc_max), "svc.B": (svc.B_min, svc.B_max),
                "cps.phi": (math.radians(cps.phi_min_deg), math.radians(cps.phi_max_deg))}

    def supplementary_limits(self, device: str, settings) -> tuple[float, float]:
        """(min, max) of a device's supplementary input: the span of its own limits around its setting.

        Parameters
        ----------
        device : {"csc", "svc", "cps"}
        settings : DeviceSettings
            The operating point's device settings (``kc``, ``phi_deg``).

        Returns
        -------
        (float, float)
            pu of kc (CSC), pu on the voltage reference (SVC: +-:data:`SVC_SUPPLEMENTARY_LIMIT_PU`),
            rad (CPS). The FMU enforces the device limits themselves whatever the input.
        """
        if device == "csc":
            csc = self.facts("csc")
            return csc.kc_min - settings.kc, csc.kc_max - settings.kc
        if device == "cps":
            cps = self.facts("cps")
            return (math.radians(cps.phi_min_deg - settings.phi_deg),
                    math.radians(cps.phi_max_deg - settings.phi_deg))
        self.facts("svc")  # a UserError if the case has no SVC
        return -SVC_SUPPLEMENTARY_LIMIT_PU, SVC_SUPPLEMENTARY_LIMIT_PU

    def load_mix(self, model: str | None = None) -> tuple:
        """The (Z, I, P) mix of every bus's active and reactive load, with ``model`` applied (None:
        the case's own): two operating points with the same mix have the same loads, whatever
        the model is called (the case's all-constant-impedance loads and ``ci``)."""
        buses = self.with_load_model(model).buses if model else self.buses
        return tuple((tuple(b.load_p_mix), tuple(b.load_q_mix)) for b in buses)

    def with_load_model(self, model: str) -> "Case":
        """Copy with every load of one model of :data:`LOAD_MODELS`: ``ci``, ``cc``, ``cp`` or ``pst``."""
        if model not in LOAD_MODELS:
            raise UserError(f"load model '{model}' is not one of {', '.join(LOAD_MODELS)}")
        new = copy.deepcopy(self)
        p_mix, q_mix = LOAD_MODELS[model]
        for b in new.buses:
            b.load_p_mix = p_mix
            b.load_q_mix = q_mix
        new.notes.append(f"load model {model}")
        return new

    def with_motor(self, enabled: bool = True, bus: int | None = None) -> "Case":
        """Copy with the induction-motor load switched on (optionally at another bus)."""
        if self.motor is None:
            raise UserError(f"case {self.name!r} has no [induction_motor] to switch on")
        new = copy.deepcopy(self)
        new.motor.enabled = enabled
        if bus is not None:
            new.bus(bus)  # validates
            if new.bus(bus).p_load_pu <= 0.0:
                raise UserError(f"induction motor at bus {bus}: the bus has no active load to serve")
            new.motor.bus = bus
        if enabled:
            new.notes.append(f"induction motor at bus {new.motor.bus}")
        return new


# ---------------------------------------------------------------------------
# Loading and validation
# ---------------------------------------------------------------------------

def _num(where: str, key: str, raw: dict, positive: bool = False, nonneg: bool = False) -> float:
    if key not in raw:
        raise UserError(f"{where}: missing '{key}'")
    v = raw[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise UserError(f"{where}: '{key}' = {v!r} is not a number")
    v = float(v)
    if not math.isfinite(v):
        raise UserError(f"{where}: '{key}' = {v} is not finite")
    if positive and v <= 0.0:
        raise UserError(f"{where}: '{key}' = {v} must be positive")
    if nonneg and v < 0.0:
        raise UserError(f"{where}: '{key}' = {v} must not be negative")
    return v


def _int(where: str, key: str, raw: dict) -> int:
    if key not in raw:
        raise UserError(f"{where}: missing '{key}'")
    v = raw[key]
    if isinstance(v, bool) or not isinstance(v, int):
        raise UserError(f"{where}: '{key}' = {v!r} is not an integer")
    return v


def _mix(where: str, raw: dict, prefix: str) -> tuple[float, float, float]:
    z = _num(where, f"{prefix}_z", raw, nonneg=True)
    i = _num(where, f"{prefix}_i", raw, nonneg=True)
    p = _num(where, f"{prefix}_p", raw, nonneg=True)
    if abs(z + i + p - 1.0) > 1e-9:
        raise UserError(f"{where}: load mix {prefix}_z + {prefix}_i + {prefix}_p = {z + i + p:g}, must be 1")
    return (z, i, p)


def _limits(where: str, lo_key: str, lo: float, hi_key: str, hi: float) -> None:
    if lo > hi:
        raise UserError(f"{where}: {lo_key} = {lo:g} is above {hi_key} = {hi:g}")


def load_case(path: str | Path | None = None) -> Case:
    """Read and validate a TOML case file (default: the shipped 68-bus case).

    Parameters
    ----------
    path : str or Path, optional
        Case file; ``None`` means ``design/grid/cases/nets_nyps_68.toml``.

    Returns
    -------
    Case

    Raises
    ------
    UserError
        For a missing or unreadable file and for any inconsistent data: an
        unknown or duplicate bus, a branch to a missing bus, a non-positive
        series reactance, a non-finite number, limits in the wrong order, a
        FACTS device on a missing branch, more or less than one slack bus, a
        machine model's parameter missing or out of its range, an exciter or
        governor of a missing machine.
    """
    path = Path(path) if path is not None else DEFAULT_CASE
    try:
        raw_bytes = path.read_bytes()
    except OSError as exc:
        raise UserError(f"case file {path}: {exc.strerror or exc}") from None
    try:
        doc = tomllib.loads(raw_bytes.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"case file {path}: not valid TOML ({exc})") from None
    case = _case_from_doc(doc, path.name)
    case.source = str(path)
    case.sha256 = hashlib.sha256(raw_bytes).hexdigest()
    factor = dispatch_factor()  # 1, unless the design's reproducibility check perturbs it
    if factor != 1.0:
        for b in case.buses:
            b.p_gen_pu *= factor
            b.p_load_pu *= factor
            b.q_load_pu *= factor
        for m in case.machines:
            if "p_gen_pu" in m:  # a machine's own part of its bus's schedule, where the case gives it
                m["p_gen_pu"] *= factor
        case.notes.append(f"dispatch perturbed: every scheduled generation and load x (1 {factor - 1.0:+.3g}) "
                          "(reproducibility check)")
    return case


def case_from_toml(text: str, fname: str) -> Case:
    """Read and validate case-file text that is not (yet) a file, e.g. an importer's output.

    Parameters
    ----------
    text : str
        The TOML text of a case file.
    fname : str
        The name its messages give it.

    Returns
    -------
    Case
        Without ``source`` and ``sha256``, which belong to a file.
    """
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{fname}: not valid TOML ({exc})") from None
    return _case_from_doc(doc, fname)


def _case_from_doc(doc: dict, fname: str) -> Case:
    if doc.get("format_version") != 1:
        raise UserError(f"{fname}: format_version = {doc.get('format_version')!r}, this program reads version 1")
    base_mva = _num(fname, "base_mva", doc, positive=True)
    freq = _num(fname, "frequency_hz", doc, positive=True)
    areas = {int(k): str(v) for k, v in doc.get("areas", {}).items()}

    buses: list[Bus] = []
    seen: set[int] = set()
    for k, rb in enumerate(doc.get("bus", [])):
        where = f"{fname} [[bus]] #{k + 1}"
        n = _int(where, "bus", rb)
        where = f"{fname} bus {n}"
        if n in seen:
            raise UserError(f"{where}: duplicate bus number {n}")
        seen.add(n)
        btype = rb.get("type")
        if btype not in BUS_TYPES:
            raise UserError(f"{where}: type = {btype!r} is not one of {', '.join(BUS_TYPES)}")
        area = _int(where, "area", rb)
        if areas and area not in areas:
            raise UserError(f"{where}: area {area} is not in [areas]")
        buses.append(Bus(
            number=n, type=btype, area=area,
            v_pu=_num(where, "v_pu", rb, positive=True), angle_deg=_num(where, "angle_deg", rb),
            p_gen_pu=_num(where, "p_gen_pu", rb), q_gen_pu=_num(where, "q_gen_pu", rb),
            p_load_pu=_num(where, "p_load_pu", rb), q_load_pu=_num(where, "q_load_pu", rb),
            g_shunt_pu=_num(where, "g_shunt_pu", rb), b_shunt_pu=_num(where, "b_shunt_pu", rb),
            load_p_mix=_mix(where, rb, "load_p"), load_q_mix=_mix(where, rb, "load_q"),
            name=_str(where, "name", rb) if "name" in rb else "",
            base_kv=_num(where, "base_kv", rb, positive=True) if "base_kv" in rb else None,
        ))
    if not buses:
        raise UserError(f"{fname}: no [[bus]] entries")
    slacks = [b.number for b in buses if b.type == "slack"]
    if len(slacks) != 1:
        raise UserError(f"{fname}: {len(slacks)} slack buses ({slacks}); exactly one is needed")

    branches: list[Branch] = []
    keys: set[tuple[int, int, int]] = set()
    for k, rr in enumerate(doc.get("branch", [])):
        where = f"{fname} [[branch]] #{k + 1}"
        f, t = _int(where, "from", rr), _int(where, "to", rr)
        c = _int(where, "circuit", rr) if "circuit" in rr else 1
        where = f"{fname} branch {f}-{t}:{c}"
        for end in (f, t):
            if end not in seen:
                raise UserError(f"{where}: names bus {end}, which is not in [[bus]]")
        if f == t:
            raise UserError(f"{where}: both ends at bus {f}")
        x = _num(where, "x_pu", rr)
        if x <= 0.0:
            raise UserError(f"{where}: x_pu = {x:g} must be positive (a series capacitor is "
                            f"the [facts.csc] device, not negative line data)")
        tap = _num(where, "tap", rr, positive=True)
        key = (min(f, t), max(f, t), c)
        if key in keys:
            raise UserError(f"{where}: duplicate circuit {c} between buses {f} and {t}")
        keys.add(key)
        in_service = rr.get("in_service", True)
        if not isinstance(in_service, bool):
            raise UserError(f"{where}: in_service = {in_service!r} is not true/false")
        branches.append(Branch(
            from_bus=f, to_bus=t, circuit=c,
            r_pu=_num(where, "r_pu", rr, nonneg=True), x_pu=x,
            b_pu=_num(where, "b_pu", rr, nonneg=True), tap=tap,
            shift_deg=_num(where, "shift_deg", rr), in_service=in_service,
        ))
    for br in branches:
        br.parallel_count = sum(1 for o in branches if {o.from_bus, o.to_bus} == {br.from_bus, br.to_bus})

    gen_buses = {b.number for b in buses if b.type in ("slack", "PV")}
    machines = _machines(fname, doc, gen_buses, buses)
    models = {m["machine"]: machine_model(m) for m in machines}
    exciters = []
    for k, e in enumerate(doc.get("exciter", [])):
        where = f"{fname} [[exciter]] #{k + 1}"
        mid = _machine_ref(where, e, models, exciters)
        if e.get("type") not in ("dc1", "static", "ieeex1"):
            raise UserError(f"{where}: type = {e.get('type')!r} is not 'dc1', 'static' or 'ieeex1'")
        ee = {"machine": mid, "type": e["type"]}
        if e["type"] == "ieeex1":
            ee.update(_ieeex1(where, e))
        else:
            for key in e:
                if key not in ("machine", "type"):
                    ee[key] = _num(where, key, e)
            _limits(where, "V_Rmin", ee["V_Rmin"], "V_Rmax", ee["V_Rmax"])
        exciters.append(ee)
    pss = []
    for k, p in enumerate(doc.get("pss", [])):
        where = f"{fname} [[pss]] #{k + 1}"
        mid = _int(where, "machine", p)
        if mid not in models:
            raise UserError(f"{where}: machine {mid} is not in [[machine]]")
        pp = {"machine": mid}
        for key in ("gain", "T_w", "T_n1", "T_d1", "T_n2", "T_d2", "v_max", "v_min"):
            pp[key] = _num(where, key, p)
        _limits(where, "v_min", pp["v_min"], "v_max", pp["v_max"])
        pss.append(pp)
    governors = []
    for k, g in enumerate(doc.get("governor", [])):
        where = f"{fname} [[governor]] #{k + 1}"
        mid = _machine_ref(where, g, models, governors, field_winding=False)
        if g.get("type") != "tgov1":
            raise UserError(f"{where}: type = {g.get('type')!r} is not 'tgov1'")
        governors.append({"machine": mid, "type": "tgov1", **_tgov1(where, g)})

    facts = doc.get("facts", {})
    unknown = sorted(set(facts) - {"csc", "svc", "cps"})
    if unknown:
        raise UserError(f"{fname}: [facts.{unknown[0]}] is not a known device (csc, svc, cps)")
    csc = _csc(fname, facts["csc"], keys) if "csc" in facts else None
    svc = _svc(fname, facts["svc"], seen) if "svc" in facts else None
    cps = _cps(fname, facts["cps"], keys) if "cps" in facts else None
    motor = _motor(fname, doc["induction_motor"], seen) if "induction_motor" in doc else None

    dispatch = doc.get("dispatch", {}).get("scaled_generator_buses", [])
    for n in dispatch:
        if n not in gen_buses:
            raise UserError(f"{fname} [dispatch]: bus {n} is not a generator (PV) bus")

    return Case(name=str(doc.get("name", fname)), base_mva=base_mva, frequency_hz=freq,
                areas=areas, buses=buses, branches=branches, machines=machines,
                exciters=exciters, pss=pss, csc=csc, svc=svc, cps=cps, motor=motor,
                dispatch_buses=[int(n) for n in dispatch], governors=governors)


def _str(where: str, key: str, raw: dict) -> str:
    v = raw[key]
    if not isinstance(v, str):
        raise UserError(f"{where}: '{key}' = {v!r} is not a string")
    return v


def _machines(fname: str, doc: dict, gen_buses: set[int], buses: list[Bus]) -> list[dict]:
    """The ``[[machine]]`` entries, each checked against its model (:data:`MACHINE_MODELS`).

    A machine without ``model`` is the subtransient model and its dict has no ``model`` key (the
    68-bus case reads as it always did); the optional fields appear only where the file has them.
    """
    machines: list[dict] = []
    numbers: set[int] = set()
    for k, m in enumerate(doc.get("machine", [])):
        where = f"{fname} [[machine]] #{k + 1}"
        bus = _int(where, "bus", m)
        if bus not in gen_buses:
            raise UserError(f"{where}: bus {bus} is not a PV or slack bus")
        mm = {"machine": _int(where, "machine", m), "bus": bus}
        if mm["machine"] in numbers:
            raise UserError(f"{where}: duplicate machine number {mm['machine']}")
        numbers.add(mm["machine"])
        model = m.get("model", "subtransient")
        if model not in MACHINE_MODELS:
            raise UserError(f"{where}: model = {model!r} is not one of {', '.join(MACHINE_MODELS)}")
        if "model" in m:
            mm["model"] = model
        if "id" in m:
            mm["id"] = _str(where, "id", m)
        positive, nonneg = MACHINE_MODELS[model]
        for key in positive:
            mm[key] = _num(where, key, m, positive=True)
        for key in nonneg:
            mm[key] = _num(where, key, m, nonneg=True)
        for key in MACHINE_OPTIONAL:
            if key in m:
                mm[key] = _num(where, key, m)
        known = {"machine", "bus", "model", "id", *positive, *nonneg, *MACHINE_OPTIONAL}
        extra = sorted(set(m) - known)
        if extra and model != "subtransient":  # the subtransient rows never were checked for extras
            raise UserError(f"{where}: '{extra[0]}' is not a parameter of the {model} model")
        if model == "genrou":
            _check_genrou(where, mm)
        if "q_max_pu" in mm and "q_min_pu" in mm:
            _limits(where, "q_min_pu", mm["q_min_pu"], "q_max_pu", mm["q_max_pu"])
        machines.append(mm)
    # Where every machine of a bus gives its part of the schedule, the parts add up to the bus's.
    for b in buses:
        at = [m for m in machines if m["bus"] == b.number]
        if at and all("p_gen_pu" in m for m in at) and b.type != "slack":
            total = sum(m["p_gen_pu"] for m in at)
            if abs(total - b.p_gen_pu) > 1e-9:
                raise UserError(f"{fname} bus {b.number}: its machines' p_gen_pu add up to {total:g}, "
                                f"the bus's p_gen_pu is {b.p_gen_pu:g}")
    return machines


def _check_genrou(where: str, m: dict) -> None:
    """The orderings GENROU's equations need (PSS/E's own checks of its data)."""
    if not m["xl"] < m["xd2"] <= m["xd1"] <= m["xd"]:
        raise UserError(f"{where}: GENROU needs xl < xd2 <= xd1 <= xd, got xl = {m['xl']:g}, "
                        f"xd2 = {m['xd2']:g}, xd1 = {m['xd1']:g}, xd = {m['xd']:g}")
    if not m["xd2"] <= m["xq1"] <= m["xq"]:
        raise UserError(f"{where}: GENROU needs xd2 <= xq1 <= xq, got xd2 = {m['xd2']:g}, "
                        f"xq1 = {m['xq1']:g}, xq = {m['xq']:g}")
    for sub, tr in (("Td20", "Td10"), ("Tq20", "Tq10")):
        if not m[sub] < m[tr]:
            raise UserError(f"{where}: GENROU needs {sub} < {tr}, got {sub} = {m[sub]:g}, {tr} = {m[tr]:g}")
    if m["S12"] < m["S10"]:
        raise UserError(f"{where}: saturation S12 = {m['S12']:g} is below S10 = {m['S10']:g}")


def _machine_ref(where: str, raw: dict, models: dict[int, str], taken: list[dict],
                 field_winding: bool = True) -> int:
    """The machine an exciter or governor belongs to: one that exists, has no other such
    controller and, for an exciter, has a field winding (not a classical machine)."""
    mid = _int(where, "machine", raw)
    if mid not in models:
        raise UserError(f"{where}: machine {mid} is not in [[machine]]")
    if any(t["machine"] == mid for t in taken):
        raise UserError(f"{where}: machine {mid} has another one already")
    if field_winding and models[mid] == "gencls":
        raise UserError(f"{where}: machine {mid} is a classical (gencls) machine, which has no field "
                        f"winding to excite")
    return mid


def _exact(where: str, raw: dict, keys: tuple[str, ...], what: str) -> dict:
    """``{key: number}`` of exactly ``keys`` (plus machine and type): a missing or unknown key is an error."""
    extra = sorted(set(raw) - {"machine", "type", *keys})
    if extra:
        raise UserError(f"{where}: '{extra[0]}' is not a parameter of {what}")
    return {key: _num(where, key, raw) for key in keys}


def _ieeex1(where: str, raw: dict) -> dict:
    e = _exact(where, raw, IEEEX1_KEYS, "IEEEX1")
    for key in ("TR", "TB", "TC", "KF1"):
        if e[key] < 0.0:
            raise UserError(f"{where}: '{key}' = {e[key]} must not be negative")
    for key in ("KA", "TA", "TE", "TF1"):
        if e[key] <= 0.0:
            raise UserError(f"{where}: '{key}' = {e[key]} must be positive")
    _limits(where, "VRMIN", e["VRMIN"], "VRMAX", e["VRMAX"])
    if e["SE1"] < 0.0 or e["SE2"] < 0.0:
        raise UserError(f"{where}: saturation SE1 = {e['SE1']:g}, SE2 = {e['SE2']:g} must not be negative")
    if (e["SE1"] or e["SE2"]) and not 0.0 < e["E1"] < e["E2"]:
        raise UserError(f"{where}: saturation points need 0 < E1 < E2, got E1 = {e['E1']:g}, E2 = {e['E2']:g}")
    return e


def _tgov1(where: str, raw: dict) -> dict:
    g = _exact(where, raw, TGOV1_KEYS, "TGOV1")
    for key in ("R", "T1", "T3"):
        if g[key] <= 0.0:
            raise UserError(f"{where}: '{key}' = {g[key]} must be positive")
    for key in ("T2", "Dt"):
        if g[key] < 0.0:
            raise UserError(f"{where}: '{key}' = {g[key]} must not be negative")
    _limits(where, "VMIN", g["VMIN"], "VMAX", g["VMAX"])
    return g


def _csc(fname: str, rc: dict, keys: set) -> Csc:
    where = f"{fname} [facts.csc]"
    csc = Csc(from_bus=_int(where, "from", rc), to_bus=_int(where, "to", rc),
              circuit=_int(where, "circuit", rc), kc=_num(where, "kc", rc),
              T_csc=_num(where, "T_csc", rc, positive=True),
              kc_min=_num(where, "kc_min", rc), kc_max=_num(where, "kc_max", rc))
    _limits(where, "kc_min", csc.kc_min, "kc_max", csc.kc_max)
    if not (0.0 <= csc.kc_min and csc.kc_max < 1.0):
        raise UserError(f"{where}: kc limits [{csc.kc_min:g}, {csc.kc_max:g}] must lie in [0, 1) "
                        f"(kc = 1 would cancel the line reactance)")
    if not (csc.kc_min <= csc.kc <= csc.kc_max):
        raise UserError(f"{where}: kc = {csc.kc:g} is outside [kc_min, kc_max] = [{csc.kc_min:g}, {csc.kc_max:g}]")
    _branch_exists(where, keys, csc.from_bus, csc.to_bus, csc.circuit)
    return csc


def _svc(fname: str, rs: dict, seen: set[int]) -> Svc:
    where = f"{fname} [facts.svc]"
    svc = Svc(bus=_int(where, "bus", rs), q_mvar=_num(where, "q_mvar", rs),
              T_m=_num(where, "T_m", rs, positive=True), K_r=_num(where, "K_r", rs, positive=True),
              T_v1=_num(where, "T_v1", rs, nonneg=True), T_v2=_num(where, "T_v2", rs, positive=True),
              T_svc=_num(where, "T_svc", rs, positive=True),
              B_min=_num(where, "B_min", rs), B_max=_num(where, "B_max", rs))
    if svc.bus not in seen:
        raise UserError(f"{where}: bus {svc.bus} is not in [[bus]]")
    _limits(where, "B_min", svc.B_min, "B_max", svc.B_max)
    return svc


def _cps(fname: str, rp: dict, keys: set) -> Cps:
    where = f"{fname} [facts.cps]"
    cps = Cps(from_bus=_int(where, "from", rp), to_bus=_int(where, "to", rp),
              circuit=_int(where, "circuit", rp), phi_deg=_num(where, "phi_deg", rp),
              T_cps=_num(where, "T_cps", rp, positive=True),
              phi_min_deg=_num(where, "phi_min_deg", rp), phi_max_deg=_num(where, "phi_max_deg", rp))
    _limits(where, "phi_min_deg", cps.phi_min_deg, "phi_max_deg", cps.phi_max_deg)
    if not (cps.phi_min_deg <= cps.phi_deg <= cps.phi_max_deg):
        raise UserError(f"{where}: phi_deg = {cps.phi_deg:g} is outside "
                        f"[{cps.phi_min_deg:g}, {cps.phi_max_deg:g}]")
    _branch_exists(where, keys, cps.from_bus, cps.to_bus, cps.circuit)
    return cps


def _motor(fname: str, rm: dict, seen: set[int]) -> InductionMotor:
    where = f"{fname} [induction_motor]"
    motor = InductionMotor(
        enabled=bool(rm.get("enabled", False)), bus=_int(where, "bus", rm),
        p_fraction=_num(where, "p_fraction", rm, positive=True),
        loading=_num(where, "loading", rm, positive=True),
        r_s=_num(where, "r_s", rm, nonneg=True), x_s=_num(where, "x_s", rm, positive=True),
        x_m=_num(where, "x_m", rm, positive=True), r_r=_num(where, "r_r", rm, positive=True),
        x_r=_num(where, "x_r", rm, positive=True), H=_num(where, "H", rm, positive=True))
    if motor.bus not in seen:
        raise UserError(f"{where}: bus {motor.bus} is not in [[bus]]")
    if motor.p_fraction > 1.0:
        raise UserError(f"{where}: p_fraction = {motor.p_fraction:g} must not exceed 1")
    return motor


def _branch_exists(where: str, keys: set, f: int, t: int, c: int) -> None:
    if (min(f, t), max(f, t), c) not in keys:
        raise UserError(f"{where}: there is no branch {f}-{t} circuit {c} to install the device in")
