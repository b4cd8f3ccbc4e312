"""Variables of the plant FMU: state table, value references, modelDescription.xml.

The value references come from ``src/vrefs.h`` and the integrator's limits
(largest stable step, internal steps per communication step) from
``src/model.h`` (both parsed here, so the C code and the XML share one
definition). The state layout depends on the case (which exciters have a
transducer, whether the motor is on), and the C model computes it at run
time: its table (``src/states.c``) is the one definition, and
:func:`state_table` asks the compiled model for it, so that the XML cannot
disagree with the binary it ships with. The FMU checks the state names its
resources list against its own layout at instantiation.

The model description also declares what each output depends on
(``ModelStructure/Outputs``, :func:`output_dependencies`, derived from the
equations of ``src/``) and the display units users read angles and powers in
(degrees, MW, Mvar: :func:`unit_definitions`).
"""

from __future__ import annotations

import ctypes
import math
import re
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

from interarea.core.errors import UserError
from interarea.design.grid.case import machine_model
from interarea.plant_fmu.opfile import reference_machine

SRC = Path(__file__).with_name("src")
MODEL_IDENTIFIER = "NetsNyps68"


def value_references() -> dict[str, int]:
    """The ``VR_*`` constants of ``src/vrefs.h``."""
    text = (SRC / "vrefs.h").read_text()
    return {m.group(1): int(m.group(2)) for m in re.finditer(r"#define\s+(VR_\w+)\s+(\d+)", text)}


def _model_h_constant(name: str) -> float:
    text = (SRC / "model.h").read_text()
    m = re.search(rf"^#define\s+{name}\s+([0-9.eE+-]+)\s*$", text, re.M)
    if not m:
        raise RuntimeError(f"src/model.h defines no numeric {name}")
    return float(m.group(1))


#: Largest internal RK4 step ``solver.step_size`` (s): ``STEP_SIZE_MAX`` of
#: ``src/model.h``, where its derivation is (RK4's stability bound for the
#: plant's fastest eigenvalue, 27.6 ms, with at least a factor-2 margin).
STEP_SIZE_MAX = _model_h_constant("STEP_SIZE_MAX")
#: Largest number of internal steps in one communication step:
#: ``COMM_MAX_SUBSTEPS`` of ``src/model.h``; a longer ``fmi2DoStep`` is refused.
COMM_MAX_SUBSTEPS = int(_model_h_constant("COMM_MAX_SUBSTEPS"))


def step_size_description() -> str:
    """Description of the ``solver.step_size`` parameter: its maximum and why, and the step bound."""
    return (f"internal fixed step of the co-simulation's RK4 integrator, in (0, {STEP_SIZE_MAX:g}] s: "
            f"{STEP_SIZE_MAX:g} s is the largest stable step with at least a factor-2 margin (RK4 is "
            f"stable while |R(h lambda)| <= 1; the plant's fastest eigenvalue, the SVC's at about -100 +- 21j 1/s, "
            f"puts the bound at 27.6 ms at every operating point, fault and outage analysed), and larger "
            f"values are refused at fmi2ExitInitializationMode. A communication step is cut into equal "
            f"sub-steps of at most this length; one needing more than {COMM_MAX_SUBSTEPS} sub-steps "
            f"(longer than {COMM_MAX_SUBSTEPS} x step_size) is refused with fmi2Error: split it into "
            f"shorter fmi2DoStep calls")


@dataclass
class Var:
    """One ScalarVariable of modelDescription.xml."""

    name: str
    vr: int
    type: str                 # Real, Integer, Boolean, String
    causality: str            # parameter, input, output, local
    variability: str          # fixed, tunable, discrete, continuous
    description: str
    unit: str | None = None
    start: object = None
    initial: str | None = None
    derivative_of: str | None = None   # name of the state
    attrs: dict = field(default_factory=dict)   # more attributes of the type element, e.g. max
    display_unit: str | None = None    # default: DEFAULT_DISPLAY_UNITS[unit], if any


@dataclass(frozen=True)
class State:
    """One continuous state of the C model, as its state table (``src/states.c``) has it."""

    name: str
    unit: str                 # rad or pu
    description: str


#: Size of the buffer the state table is written into (about 100 bytes a state, at most
#: MAX_X = 1024 states).
_TABLE_BYTES = 1 << 20


def hook_library(lib: str | Path) -> Path:
    """The builder's copy of a compiled model, next to it: the FMU's library plus the state-table hook.

    The FMU's library exports the FMI 2.0 functions only, so the hook
    (``interarea_state_table``, ``src/states.c``) is called in this copy,
    linked from the same object files (:func:`interarea.plant_fmu.builder.compile_model`).
    """
    lib = Path(lib)
    return lib.with_name(f"{lib.stem}_builder{lib.suffix}")


def state_table(lib: str | Path, op_text: str) -> list[State]:
    """The continuous states of the compiled model for an operating point, in the model's order.

    Parameters
    ----------
    lib : str or Path
        The compiled model (:func:`interarea.plant_fmu.builder.compile_model`); the table is read
        from its builder's copy (:func:`hook_library`).
    op_text : str
        An operating-point resource (:func:`~interarea.plant_fmu.opfile.write_operating_point`;
        its state records are not needed).

    Returns
    -------
    list of State

    Raises
    ------
    UserError
        If the model refuses the operating point (its message included).
    """
    hook = hook_library(lib)
    if not hook.is_file():
        raise UserError(f"{lib} has no builder's copy {hook.name} beside it: compile it with compile_model()")
    model = ctypes.CDLL(str(hook))
    fn = model.interarea_state_table
    fn.argtypes = [ctypes.c_char_p, ctypes.c_char_p, ctypes.c_size_t]
    fn.restype = ctypes.c_int
    buf = ctypes.create_string_buffer(_TABLE_BYTES)
    with tempfile.TemporaryDirectory(prefix="interarea-states-") as tmp:
        path = Path(tmp) / "operating_point.txt"
        path.write_text(op_text)
        n = fn(str(path).encode(), buf, len(buf))
    text = buf.value.decode()
    if n < 0:
        raise UserError(f"the plant model refuses the operating point: {text}")
    states = [State(*line.split("\t")) for line in text.splitlines()]
    if len(states) != n:
        raise RuntimeError(f"the state table lists {len(states)} states, the model says {n}")
    return states


def variables(case, step_size: float, states: list[State]) -> list[Var]:
    """Every variable of the FMU, in modelDescription order (``states``: :func:`state_table`)."""
    R = value_references()
    mva = case.base_mva
    v: list[Var] = [
        Var("solver.step_size", R["VR_STEP_SIZE"], "Real", "parameter", "fixed",
            step_size_description(), "s", step_size, attrs={"max": repr(STEP_SIZE_MAX)}),
        Var("fault.R", R["VR_FAULT_R"], "Real", "parameter", "fixed",
            f"fault resistance, pu on {mva:g} MVA (R = X = 0: bolted fault, the bus grounded)", "pu", 0.0),
        Var("fault.X", R["VR_FAULT_X"], "Real", "parameter", "fixed", "fault reactance, pu", "pu", 0.0),
        Var("sched.fault_bus", R["VR_SF_BUS"], "Integer", "parameter", "fixed",
            "bus of the fault scheduled inside the FMU (0 = none)", None, 0),
        Var("sched.fault_start", R["VR_SF_START"], "Real", "parameter", "fixed",
            "start of the scheduled fault", "s", 1.0),
        Var("sched.fault_duration", R["VR_SF_DUR"], "Real", "parameter", "fixed",
            "duration of the scheduled fault", "s", 0.08),
        Var("sched.trip_line", R["VR_ST_LINE"], "String", "parameter", "fixed",
            "branch opened inside the FMU at sched.trip_time, e.g. line_1_2_1 ('' = none)", None, ""),
        Var("sched.trip_time", R["VR_ST_TIME"], "Real", "parameter", "fixed",
            "time of the scheduled opening", "s", 1.08),
    ]
    # the FACTS devices' inputs, each where the case has the device
    inputs = {"csc": Var("csc.u_ss", R["VR_U_CSC"], "Real", "input", "continuous",
                         "CSC supplementary signal, added to the compensation reference (pu of kc)", "pu", 0.0),
              "svc": Var("svc.u_ss", R["VR_U_SVC"], "Real", "input", "continuous",
                         "SVC supplementary signal, added to its voltage reference (pu voltage)", "pu", 0.0),
              "cps": Var("cps.u_ss", R["VR_U_CPS"], "Real", "input", "continuous",
                         "CPS supplementary signal, added to its angle reference", "rad", 0.0)}
    v += [var for dev, var in inputs.items() if getattr(case, dev) is not None]
    v += [
        Var("fault.active", R["VR_FAULT_ACTIVE"], "Boolean", "input", "discrete",
            "three-phase fault at bus fault.bus while true (impedance fault.R + j fault.X)", None, False),
        Var("fault.bus", R["VR_FAULT_BUS"], "Integer", "input", "discrete",
            "bus of the input-driven fault (a bus number of the case)", None, case.buses[0].number),
    ]
    for k, br in enumerate(case.branches):
        v.append(Var(f"{br.name}.in_service", R["VR_INSERVICE0"] + k, "Boolean", "input", "discrete",
                     f"branch {br.label} in service (false = opened at both ends); an opening that "
                     f"islands the network is refused with fmi2Error", None, bool(br.in_service)))
    for i, st in enumerate(states):
        causality = "output" if st.name.endswith(".omega") else "local"
        v.append(Var(st.name, R["VR_STATE0"] + i, "Real", causality, "continuous", st.description + " (a state)",
                     st.unit, initial="calculated"))
    for i, st in enumerate(states):
        dunit = {"rad": "rad/s", "pu": "pu/s"}[st.unit]
        v.append(Var(f"der({st.name})", R["VR_DER0"] + i, "Real", "local", "continuous",
                     f"time derivative of {st.name}", dunit, initial="calculated", derivative_of=st.name))
    ref = case.machines[reference_machine(case)]["machine"]
    for g, m in enumerate(case.machines):
        n = f"G{m['machine']}"
        base = R["VR_MACH0"] + 10 * g
        v += [Var(f"{n}.delta", base, "Real", "output", "continuous",
                  f"{n} rotor angle relative to G{ref}", "rad", initial="calculated"),
              Var(f"{n}.Pe", base + 1, "Real", "output", "continuous",
                  f"{n} electrical (air-gap) power, pu on {mva:g} MVA", "pu", initial="calculated",
                  display_unit="MW"),
              Var(f"{n}.Qe", base + 2, "Real", "output", "continuous",
                  f"{n} reactive power at its terminal, pu on {mva:g} MVA", "pu", initial="calculated",
                  display_unit="Mvar"),
              Var(f"{n}.Efd", base + 3, "Real", "output", "continuous", f"{n} field voltage", "pu",
                  initial="calculated")]
    for i, b in enumerate(case.buses):
        v.append(Var(f"bus_{b.number}.V", R["VR_BUSV0"] + i, "Real", "output", "continuous",
                     f"bus {b.number} voltage magnitude", "pu", initial="calculated"))
        v.append(Var(f"bus_{b.number}.angle", R["VR_BUSA0"] + i, "Real", "output", "continuous",
                     f"bus {b.number} voltage angle in the synchronous frame", "rad", initial="calculated"))
    for k, br in enumerate(case.branches):
        v.append(Var(f"{br.name}.P", R["VR_LINE0"] + 2 * k, "Real", "output", "continuous",
                     f"active power into branch {br.label} at bus {br.from_bus}, pu on {mva:g} MVA "
                     f"(0 when out of service)", "pu", initial="calculated", display_unit="MW"))
        v.append(Var(f"{br.name}.Q", R["VR_LINE0"] + 2 * k + 1, "Real", "output", "continuous",
                     f"reactive power into branch {br.label} at bus {br.from_bus}, pu on {mva:g} MVA",
                     "pu", initial="calculated", display_unit="Mvar"))
    if case.csc is not None:
        v.append(Var("csc.kc", R["VR_CSC_KC"], "Real", "output", "continuous",
                     f"CSC degree of compensation (series reactance x(1-kc)), within [{case.csc.kc_min:g}, "
                     f"{case.csc.kc_max:g}]", "pu", initial="calculated"))
    if case.svc is not None:
        v.append(Var("svc.B", R["VR_SVC_B"], "Real", "output", "continuous",
                     f"SVC susceptance (capacitive > 0), pu on {mva:g} MVA, within [{case.svc.B_min:g}, "
                     f"{case.svc.B_max:g}]", "pu", initial="calculated"))
    if case.cps is not None:
        v.append(Var("cps.phi", R["VR_CPS_PHI"], "Real", "output", "continuous",
                     f"CPS phase-shift angle, within [{case.cps.phi_min_deg:g}, {case.cps.phi_max_deg:g}] deg",
                     "rad", initial="calculated"))
    return v


#: Degrees per radian: the factor of the display unit ``deg`` (FMI 2.0: display value =
#: factor * value + offset).
DEG_PER_RAD = 180.0 / math.pi
#: Display unit of a variable whose :class:`Var` names none, by its unit.
DEFAULT_DISPLAY_UNITS = {"rad": "deg", "rad/s": "deg/s"}


def unit_definitions(case) -> list[str]:
    """The ``<UnitDefinitions>`` lines: the units of the variables and their display units.

    ``deg`` for ``rad`` (and ``deg/s`` for ``rad/s``); ``MW`` and ``Mvar`` for ``pu``, with the
    case's MVA base as the factor. The powers keep the unit ``pu`` the whole model works in, so
    their display units sit under ``pu``; only the powers name them (``displayUnit``), a voltage
    in pu names none and is shown in pu.
    """
    mva = repr(float(case.base_mva))
    deg = repr(DEG_PER_RAD)
    return ['  <UnitDefinitions>',
            '    <Unit name="s"><BaseUnit s="1"/></Unit>',
            f'    <Unit name="rad"><BaseUnit rad="1"/><DisplayUnit name="deg" factor="{deg}"/></Unit>',
            f'    <Unit name="rad/s"><BaseUnit s="-1" rad="1"/><DisplayUnit name="deg/s" factor="{deg}"/></Unit>',
            f'    <Unit name="pu"><DisplayUnit name="MW" factor="{mva}"/>'
            f'<DisplayUnit name="Mvar" factor="{mva}"/></Unit>',
            '    <Unit name="pu/s"><BaseUnit s="-1"/></Unit>',
            '  </UnitDefinitions>']


#: The states the network solution depends on (``model_eval`` -> ``net_solve``): each machine's
#: Norton source E''/(ra + j x'') turned by its angle (``machine_source``: the angle and the four
#: fluxes, not the speed: the stator takes it as 1 pu), the motor's source E'/(rs + j X')
#: (``motor_source``, not the slip), and the devices' clamped outputs kc, phi, B (``csc_kc``,
#: ``cps_phi``, ``svc_B``: the SVC's measurement and regulator states only reach B through its lag).
#: A GENCLS machine's source is its constant E' turned by its angle: the angle alone.
#: No other state enters the network: not the exciters (E_fd drives the field, not the stator),
#: not the PSS, not the governors (P_m drives the rotor).
NETWORK_STATE = re.compile(r"G\d+\.(delta_abs|E_q_t|psi_kd|E_d_t|psi_kq)|csc\.kc_state|svc\.B_state|"
                           r"cps\.phi_state|motor\.E_(re|im)")

#: A known an output depends on: its variable's name and the FMI 2.0 dependency kind.
Dependency = tuple[str, str]


def _states(vs: list[Var]) -> list[str]:
    """The continuous states, in the state vector's order: the variables the derivatives name."""
    return [v.derivative_of for v in vs if v.derivative_of]


def _network_knowns(vs: list[Var], case) -> list[Dependency]:
    """What the network solution depends on: :data:`NETWORK_STATE` and the discrete inputs.

    The discrete inputs (the fault and every branch's in_service) change the network's topology,
    in event mode or at a communication point, and with it every voltage and flow at once. The
    Real inputs do not appear: they only drive the devices' derivatives (``csc_deriv``,
    ``cps_deriv``, ``svc_deriv``), never an algebraic variable.
    """
    net = [n for n in _states(vs) if NETWORK_STATE.fullmatch(n)]
    expected = (sum(1 if machine_model(m) == "gencls" else 5 for m in case.machines)
                + sum(getattr(case, dev) is not None for dev in ("csc", "svc", "cps"))
                + (2 if case.motor is not None and case.motor.enabled else 0))
    if len(net) != expected:
        # The state names of src/states.c changed: this derivation must be looked at again.
        raise RuntimeError(f"{len(net)} network states found in the state table, {expected} expected")
    discrete = [v.name for v in vs if v.causality == "input" and v.type != "Real"]
    return [(n, "dependent") for n in net + discrete]


def _pss_knowns(states: set[str], machine: str) -> list[Dependency]:
    """The PSS output's knowns, for a machine with one: its three states and the machine's speed."""
    pss = sorted(n for n in states if n.startswith(f"{machine}.pss."))
    return [(n, "dependent") for n in pss + ([f"{machine}.omega"] if pss else [])]


def _efd_knowns(case, states: set[str], g: int, network: list[Dependency]) -> list[Dependency]:
    """What ``G<k>.Efd`` depends on (``exc_efd`` in ``src/exciter.c``).

    No exciter: the constant E_fd0, nothing. DC1, IEEEX1: its E_fd state (a constant factor 1). Static:
    K_A (V_ref - V_TR + V_S) clamped, so the transducer state (or, with T_R = 0, the terminal
    voltage: the network) and the PSS output.
    """
    machine = f"G{case.machines[g]['machine']}"
    exc = [e for e in case.exciters if e["machine"] == case.machines[g]["machine"]]
    if not exc:
        return []
    if exc[0]["type"] in ("dc1", "ieeex1"):
        return [(f"{machine}.exc.E_fd", "constant")]
    vtr = f"{machine}.exc.V_TR"
    return ([(vtr, "dependent")] if vtr in states else network) + _pss_knowns(states, machine)


def output_dependencies(case, vs: list[Var]) -> dict[str, list[Dependency]]:
    """What every output depends on, for ``ModelStructure/Outputs`` (FMI 2.0, section 2.2.8).

    The knowns of an output are the inputs and the continuous states (and time, which no variable
    stands for: a master assumes it). Worked out from the model's equations (``src/``):

    * the network outputs -- ``bus_<n>.V``, ``.angle``, the branches' ``P``, ``Q``, the machines'
      ``Pe``, ``Qe`` -- on the network's states and the discrete inputs
      (:func:`_network_knowns`): the network couples every bus to every source;
    * ``G<k>.omega`` (a state) on itself, ``G<k>.delta`` on its angle and the reference's
      (their difference; nothing for the reference machine, always 0), both with a constant
      factor; ``G<k>.Efd`` as :func:`_efd_knowns` says;
    * ``csc.kc``, ``svc.B``, ``cps.phi`` on their own lag state (clamped: no constant factor).

    No output depends on a Real input: ``csc.u_ss``, ``svc.u_ss``, ``cps.u_ss`` reach the outputs
    only through states, so there is no direct feedthrough and no algebraic loop through them.

    Returns
    -------
    dict
        Output name -> list of (known variable name, dependency kind).

    Raises
    ------
    RuntimeError
        For an output this derivation does not cover (a new output must be classified here).
    """
    states = set(_states(vs))
    network = _network_knowns(vs, case)
    ref = f"G{case.machines[reference_machine(case)]['machine']}"
    devices = {"csc.kc": "csc.kc_state", "svc.B": "svc.B_state", "cps.phi": "cps.phi_state"}
    efd = {f"G{m['machine']}.Efd": _efd_knowns(case, states, g, network) for g, m in enumerate(case.machines)}
    out: dict[str, list[Dependency]] = {}
    for v in (v for v in vs if v.causality == "output"):
        owner, _, what = v.name.rpartition(".")
        if v.name in states:
            out[v.name] = [(v.name, "constant")]
        elif what in ("V", "angle", "P", "Q", "Pe", "Qe"):
            out[v.name] = network
        elif what == "delta":
            out[v.name] = [] if owner == ref else [(f"{owner}.delta_abs", "constant"), (f"{ref}.delta_abs", "constant")]
        elif v.name in efd:
            out[v.name] = efd[v.name]
        elif v.name in devices:
            out[v.name] = [(devices[v.name], "dependent")]
        else:
            raise RuntimeError(f"output {v.name}: its dependencies are not worked out (plant_fmu/layout.py)")
    return out


def _unknown(index: int, deps: list[Dependency], position: dict[str, int]) -> str:
    """One ``<Unknown>`` of ``Outputs``: its knowns by ScalarVariable index, smallest first.

    ``dependenciesKind`` is written only where a kind other than "dependent" occurs: without it
    every listed known is "dependent" (FMI 2.0, 2.2.8), and the network outputs' lists are long.
    """
    pairs = sorted((position[name], kind) for name, kind in deps)
    text = f'<Unknown index="{index}" dependencies="{" ".join(str(i) for i, _ in pairs)}"'
    if any(kind != "dependent" for _, kind in pairs):
        text += f' dependenciesKind="{" ".join(kind for _, kind in pairs)}"'
    return text + "/>"


def _fmt(val, typ: str) -> str:
    if typ == "Real":
        return repr(float(val))
    if typ == "Boolean":
        return "true" if val else "false"
    return str(val)


def model_description(case, guid: str, step_size: float, states: list[State], sources: list[str],
                      description: str, generation_tool: str, timestamp: str) -> tuple[str, list[Var]]:
    """The modelDescription.xml text and the variable list.

    Parameters
    ----------
    case : Case
    guid : str
    step_size : float
        Default co-simulation step (s), also the DefaultExperiment step.
    states : list of State
        The compiled model's state table (:func:`state_table`).
    sources : list of str
        C file names under ``sources/``.
    description, generation_tool, timestamp : str

    Returns
    -------
    xml : str
    variables : list of Var
    """
    vs = variables(case, step_size, states)
    index = {v.name: i + 1 for i, v in enumerate(vs)}
    files = "".join(f'      <File name="{s}"/>\n' for s in sources if s.endswith(".c"))
    lines = ['<?xml version="1.0" encoding="UTF-8"?>',
             f'<fmiModelDescription fmiVersion="2.0" modelName="{MODEL_IDENTIFIER}" guid="{guid}"',
             f'  description={quoteattr(description)}',
             f'  generationTool={quoteattr(generation_tool)} generationDateAndTime="{timestamp}"',
             '  variableNamingConvention="structured" numberOfEventIndicators="0">',
             f'  <ModelExchange modelIdentifier="{MODEL_IDENTIFIER}" canGetAndSetFMUstate="true" '
             'canSerializeFMUstate="true" providesDirectionalDerivative="false" '
             'completedIntegratorStepNotNeeded="true">',
             f'    <SourceFiles>\n{files}    </SourceFiles>', '  </ModelExchange>',
             f'  <CoSimulation modelIdentifier="{MODEL_IDENTIFIER}" canHandleVariableCommunicationStepSize="true" '
             'canInterpolateInputs="false" maxOutputDerivativeOrder="0" canGetAndSetFMUstate="true" '
             'canSerializeFMUstate="true" providesDirectionalDerivative="false">',
             f'    <SourceFiles>\n{files}    </SourceFiles>', '  </CoSimulation>',
             *unit_definitions(case),
             '  <LogCategories>',
             '    <Category name="logEvents" description="instantiation and events"/>',
             '    <Category name="logStatusError" description="errors (always logged)"/>',
             '  </LogCategories>',
             f'  <DefaultExperiment startTime="0" stopTime="10" stepSize="{step_size!r}"/>',
             '  <ModelVariables>']
    for i, v in enumerate(vs):
        attrs = [f'name={quoteattr(v.name)}', f'valueReference="{v.vr}"', f'causality="{v.causality}"',
                 f'variability="{v.variability}"']
        if v.initial:
            attrs.append(f'initial="{v.initial}"')
        attrs.append(f'description={quoteattr(v.description)}')
        inner = []
        if v.unit and v.type == "Real":
            inner.append(f'unit="{v.unit}"')
            display = v.display_unit or DEFAULT_DISPLAY_UNITS.get(v.unit)
            if display:
                inner.append(f'displayUnit="{display}"')
        if v.derivative_of:
            inner.append(f'derivative="{index[v.derivative_of]}"')
        inner += [f'{k}={quoteattr(str(val))}' for k, val in v.attrs.items()]
        if v.start is not None:
            inner.append(f'start={quoteattr(_fmt(v.start, v.type))}')
        lines.append(f'    <!-- {i + 1} --><ScalarVariable {" ".join(attrs)}>'
                     f'<{v.type} {" ".join(inner)}/></ScalarVariable>')
    lines.append('  </ModelVariables>')
    outputs = [index[v.name] for v in vs if v.causality == "output"]
    ders = [index[v.name] for v in vs if v.derivative_of]
    initial = sorted(set(outputs + ders + [index[v.name] for v in vs if v.initial == "calculated"]))
    lines.append('  <ModelStructure>')
    deps = output_dependencies(case, vs)
    lines.append('    <Outputs>')
    lines += [f'      {_unknown(index[v.name], deps[v.name], index)}' for v in vs if v.causality == "output"]
    lines.append('    </Outputs>')
    lines.append('    <Derivatives>' + "".join(f'<Unknown index="{i}"/>' for i in ders) + '</Derivatives>')
    lines.append('    <InitialUnknowns>' + "".join(f'<Unknown index="{i}"/>' for i in initial)
                 + '</InitialUnknowns>')
    lines.append('  </ModelStructure>')
    lines.append('</fmiModelDescription>')
    return "\n".join(lines) + "\n", vs
