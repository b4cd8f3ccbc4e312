"""The fault sweep: three-phase faults run with and without control through the co-simulation, classified.

A *fault* (a dict, JSON-ready)::

    {"name": "bus52@700MW", "tie_flow_mw": 700.0, "bus": 52, "duration_s": 0.08,
     "open": ["line_49_52"], "load_model": None, "outages": [], "note": "..."}

-- a bolted three-phase fault at ``bus`` from :data:`FAULT_START_S` (1 s) for
``duration_s``, cleared by opening the circuits ``open`` (FMU names) at the
clearing, from the operating point of the NETS->NYPS interchange
``tie_flow_mw`` with the case's load mix (or ``load_model``) and the base-case
``outages`` (``"8-9"``, ``"1-2:1"``); ``note`` says why these circuits.

:func:`default_faults` is the default space: a fault at every bus of the case
at the 700 MW dispatch, and a seeded sample at other loadings.
:func:`load_faults_file` reads a user's list. :func:`evaluate_fault` runs one
and classifies it.

The clearing of a default fault
-------------------------------
Among the branches at the faulted bus whose opening leaves the network in one
piece (so that a post-fault network exists and the FMU accepts the opening),
the one that carried the most active power before the fault (|P| at its from
end, at that fault's own loading): that is the opening that moves the most
power onto the rest of the network, the severe case of the N-1 clearings a
protection engineer checks. Ties (the two circuits of a double line carry the
same power) go to the first branch in the case's order, so the choice is
deterministic. An opening after which the network has no power flow at the
pre-fault schedule (no post-fault operating point to settle to, the same test
:func:`evaluate_fault` makes) is passed over for the next most loaded one, and
the note names what was passed over; only when every candidate fails is the
most loaded taken (the fault is then ``no_power_flow``). A bus whose every
branch is a bridge (a generator's step-up transformer, a radial load) is
cleared without an opening, and its note says so.

A run
-----
Each fault is run twice for ``run_s`` seconds at the co-simulation step: open
loop (no device in the loop: every supplementary input 0) and with the three
damping controllers of the controller file, discretized as the nodes do it
(:class:`~interarea.controllers.discrete.DiscreteController`). ``link =
"local"`` runs the controlled run in this process
(:class:`~interarea.bridge.core.CoSimulation` with
:class:`~interarea.bridge.core.LocalLink` on
:class:`~interarea.bridge.plant.FmuPlant`, the signals kept in memory by
:class:`~interarea.bridge.memory.MemoryRecorder`): the path
tests/test_bridge_determinism.py proves equal to the ROS 2 lockstep run.
``link = "ros"`` runs it through :func:`interarea.bridge.run.run_scenario` with
the ROS 2 controller nodes in lockstep (recorded to a temporary MCAP file and
read back) and gives the same result. The open-loop run has no controllers,
so it is the in-process one for both links. The FMU is the operating point's
own, built once and cached (:func:`interarea.plant_fmu.fmucache.operating_point_fmu`).

Classification
--------------
``no_power_flow``
    The operating point has no power flow (``reason``: the power flow's own
    diagnosis), or the clearing islands the network, or the network after the
    clearing has no power flow at the pre-fault schedule (the swing machine
    taking up the difference, as for the linear space's outage points:
    :func:`~interarea.design.grid.opspec.post_fault_point`). Then there is no
    post-fault operating point to settle to or to stay synchronous about:
    the run drifts (a voltage collapse, say) with or without control, and no
    criterion counts it, as no criterion counts the same outage among the
    linear points.
``open_loop_loses_synchronism``
    The open-loop run loses synchronism: not a damping case (no criterion
    counts it). The controlled run is made all the same
    (``control_keeps_synchronism``, the controlled side of the measures):
    many of these are not first-swing losses but a post-fault network whose
    open loop oscillates with a growing amplitude until a machine slips, which
    the controllers may hold.
``control_loses_synchronism``
    The open loop keeps synchronism, the controlled run does not.
``evaluated``
    Both keep it: measured as below.

*Loss of synchronism* is a machine's rotor angle more than 180 degrees from
the reference machine's (G13, at the swing bus; the FMU's ``G<k>.delta`` are
relative to it) at any instant of the run: beyond 180 degrees the
synchronizing power reverses and the machine slips a pole -- the usual
criterion of a transient-stability study. A step the FMU stops (its
divergence guard: a rotor speed 1 pu from synchronous, or a non-finite state)
counts as lost too, with the FMU's message as the reason; the guard alone is
not the criterion because it trips only long after the slip (a machine
slipping at a few percent of synchronous speed runs for the whole run without
tripping it).

Measures
--------
Of the signals of :data:`SETTLING_SIGNALS` (the three tie powers, the angles
of G1, G14, G15 and G16), each side (with and without control) of a run that
kept synchronism:

``settling_s``
    Seconds after the clearing until the signals' oscillation in
    :data:`~interarea.core.metrics.OSCILLATION_BAND_HZ` (0.15-1.5 Hz,
    :func:`~interarea.core.metrics.band_oscillation`) stays within 2 % of
    its largest deviation (:func:`~interarea.core.metrics.settling_after`),
    the latest over the signals; None when one has not settled by the end
    (a settling counts when the run goes on for :data:`SETTLE_CONFIRM_S`,
    one period of 0.15 Hz, after it).
``raw_settling_s``
    The same for the signals themselves (the raw 2 % band about their final value).
``oscillation_at_15s``
    The band oscillation's amplitude (largest deviation over one period of
    the band's lowest frequency from 15 s after the clearing) relative to its
    peak without control, the largest over the signals; None when the run ends
    before.
``worse_than_open_loop``
    A signal whose amplitude at 15 s is larger with control than without and
    outside the 2 % band of the open loop's peak (under that, both have
    settled and the difference says nothing). True for
    ``control_loses_synchronism``, None for ``open_loop_loses_synchronism``
    and ``no_power_flow`` (nothing to compare).
``device_seconds_at_limit``, ``device_longest_at_limit_after_5s``
    Seconds each device output (``csc.kc``, ``svc.B``, ``cps.phi``) spends
    within 0.1 % of its range from a limit
    (:meth:`~interarea.design.grid.case.Case.device_output_limits`) in the
    controlled run, and its longest unbroken stretch there after the first
    5 s of the run (the first swing may well saturate a device; what counts
    is a device that stays there). ``open_loop_device_seconds_at_limit``: the
    same without control (the SVC's voltage regulator saturates on its own).
``signals``
    Per signal: the numbers behind the three above, and ``peak_oscillation``
    (the band oscillation's largest deviation after the clearing, in the
    signal's unit: how far it swings).
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

from interarea.bridge.core import CoSimulation, LocalLink, check_signals, signal_list
from interarea.bridge.memory import MemoryRecorder
from interarea.bridge.plant import FmuPlant
from interarea.bridge.recording import read_recording
from interarea.bridge.run import check_events, run_scenario
from interarea.bridge.scenario import FORMAT as SCENARIO_FORMAT
from interarea.bridge.scenario import VERSION as SCENARIO_VERSION
from interarea.bridge.scenario import parse_scenario
from interarea.controllers.discrete import DiscreteController
from interarea.controllers.spec import parse_controller_text
from interarea.core.errors import UserError
from interarea.core.metrics import OSCILLATION_BAND_HZ, settling_after
from interarea.design.grid.case import DEVICE_OUTPUTS, Case, load_case
from interarea.design.grid.network import check_connected
from interarea.design.grid.opspec import OperatingPointSpec, post_fault_point
from interarea.plant_fmu.fmucache import operating_point_fmu
from interarea.plant_fmu.opfile import reference_machine
from interarea.sweep.points import BASE_TIE_FLOW_MW, DEFAULT_LOADINGS, keeps_connected
from interarea.sweep.userfile import read_yaml_list
from interarea.wire.topics import DEVICES, signal_topic

#: The fault starts at this time of the run, s (the paper's fault, Sec. VI).
FAULT_START_S = 1.0
#: Default fault duration, s (the paper's 80 ms).
DEFAULT_DURATION_S = 0.08
#: Default run length and co-simulation step, s (the paper's nonlinear run: 30 s; the bridge's step).
DEFAULT_RUN_S = 30.0
DEFAULT_STEP_S = 0.01
#: The other loadings a sampled fault is drawn from, MW: the linear space's without the base
#: dispatch (:data:`~.points.BASE_TIE_FLOW_MW`, where every bus is faulted).
SAMPLE_LOADINGS_MW = tuple(mw for mw in DEFAULT_LOADINGS if mw != BASE_TIE_FLOW_MW)
#: The tie powers and the relative angles whose oscillation must settle (issue 13).
TIE_SIGNALS = ("line_1_2_2.P", "line_1_27.P", "line_8_9.P")
ANGLE_SIGNALS = ("G1.delta", "G14.delta", "G15.delta", "G16.delta")
SETTLING_SIGNALS = TIE_SIGNALS + ANGLE_SIGNALS
#: A rotor angle this far from the reference machine's is a lost machine (rad): 180 degrees.
LOSS_ANGLE_RAD = math.pi
#: "At a limit": within this fraction of the device's range from it.
LIMIT_FRACTION = 1e-3
#: The longest stretch at a limit counts from this time of the run, s.
LIMIT_GRACE_S = 5.0
#: The oscillation left "at 15 s" is measured this long after the clearing, s ...
LATE_AFTER_S = 15.0
#: ... over one period of the band's lowest frequency (a whole swing, whatever its phase), s.
LATE_WINDOW_S = 1.0 / OSCILLATION_BAND_HZ[0]
#: A larger oscillation at 15 s counts only outside this fraction of the open loop's peak.
WORSE_FLOOR = 0.02
#: A settling counts only when the record goes on this long after it within the band, s: one period
#: of the band's lowest frequency. A swing still going at the end of the run whose last samples
#: happen to pass near zero is inside the band there, and the plain rule would call it settled.
SETTLE_CONFIRM_S = LATE_WINDOW_S

_FILE_KEYS = ("name", "tie_flow_mw", "bus", "duration_s", "open")
_FILE_OPTIONAL = ("load_model", "outages")


# -- the space ----------------------------------------------------------------------------------

def fault_name(bus: int, tie_flow_mw: float) -> str:
    """``bus52@700MW``."""
    return f"bus{bus}@{tie_flow_mw:g}MW"


def clearing_candidates(case: Case) -> dict[int, list[int]]:
    """Per bus, the in-service branches at it (case order) whose opening keeps the network connected."""
    ok = {i: keeps_connected(case, br.label) for i, br in enumerate(case.branches) if br.in_service}
    return {b.number: [i for i, br in enumerate(case.branches)
                       if br.in_service and b.number in (br.from_bus, br.to_bus) and ok[i]]
            for b in case.buses}


def choose_clearing(case: Case, bus: int, candidates: list[int], flows_mw: dict | None,
                    settles=None) -> tuple[list[str], str]:
    """The circuit opened to clear a fault at ``bus``, and why (see the module docstring).

    Parameters
    ----------
    case : Case
    bus : int
    candidates : list of int
        Branch indices at ``bus`` whose opening keeps the network connected (:func:`clearing_candidates`).
    flows_mw : dict or None
        Branch index -> |P| (MW) before the fault; None when the operating point has no power flow
        (the first candidate is taken; the fault is then classified ``no_power_flow`` anyway).
    settles : callable, optional
        ``settles(branch index)``: whether the network after that opening has a power flow (a post-fault
        operating point). The most loaded candidate that has one is taken; default: every one has.

    Returns
    -------
    (list of str, str)
        The FMU names of the circuits opened (one, or none) and the note.
    """
    if not candidates:
        return [], (f"cleared without an opening: every branch at bus {bus} is the only path to part of "
                    f"the network (opening it would island it)")
    if flows_mw is None:
        i = candidates[0]
        return [case.branches[i].name], (f"{case.branches[i].label} opened: the first branch at bus {bus} "
                                         f"that keeps the network connected (no power flow to rank them)")
    # rounded to a milliwatt: the two circuits of a double line carry the same power up to rounding
    ranked = sorted(candidates, key=lambda k: (-round(flows_mw[k], 3), k))
    chosen = next((k for k in ranked if settles is None or settles(k)), None)
    if chosen is None:
        i, passed, extra = ranked[0], [], "; no opening at this bus leaves a post-fault power flow"
    else:
        i, passed = chosen, ranked[:ranked.index(chosen)]
        extra = ("; passed over, no power flow after their opening: "
                 + ", ".join(f"{case.branches[k].label} ({flows_mw[k]:.1f} MW)" for k in passed)) if passed else ""
    return [case.branches[i].name], (f"{case.branches[i].label} opened: of the {len(candidates)} branch(es) at "
                                     f"bus {bus} whose opening keeps the network connected, the one that "
                                     f"carried the most power before the fault ({flows_mw[i]:.1f} MW)"
                                     + (" among those that leave a post-fault power flow" if passed else "")
                                     + extra)


def post_fault_failure(op, opened: list[str]) -> str | None:
    """Why the network after opening ``opened`` (outage labels) has no power flow at the schedule of ``op``
    (:func:`~interarea.design.grid.opspec.post_fault_point`'s diagnosis); None when it has one.

    The one test of "a post-fault operating point exists": the default clearing passes over an opening
    that fails it, and :func:`evaluate_fault` classifies a fault that fails it ``no_power_flow``.
    """
    try:
        post_fault_point(op, opened)
    except UserError as exc:   # ConvergenceError included: the power flow's diagnosis says why
        return str(exc)
    return None


def branch_flows_mw(op) -> dict[int, float]:
    """Branch index -> |P| at its from end (MW) of a solved operating point."""
    mva = op.case.base_mva
    return {int(i): abs(float(s.real)) * mva for i, s in zip(op.branch_index, op.s_from)}


def default_faults(case: Case | None = None, *, duration_s: float = DEFAULT_DURATION_S, loadings_sample: int = 10,
                   seed: int = 1) -> list[dict]:
    """The default fault space: every bus at 700 MW, and a seeded sample at other loadings.

    Parameters
    ----------
    case : Case, optional
        The base case (default: the shipped one).
    duration_s : float
        Fault duration, s.
    loadings_sample : int
        Number of faults at other loadings: each a (loading, bus) pair drawn without replacement
        from :data:`SAMPLE_LOADINGS_MW` (100-1000 MW but 700) x every bus, by
        ``numpy.random.default_rng(seed)``; listed by loading, then bus. (A fault at every bus
        of every loading would be ten times the 700 MW sweep.)
    seed : int

    Returns
    -------
    list of dict
        The faults (module docstring), the 700 MW ones first in the case's bus order.
    """
    case = case if case is not None else load_case()
    if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
        raise UserError(f"fault duration {duration_s!r} s: it must be a positive number")
    buses = [b.number for b in case.buses]
    n_pairs = len(SAMPLE_LOADINGS_MW) * len(buses)
    if not (isinstance(loadings_sample, int) and 0 <= loadings_sample <= n_pairs):
        raise UserError(f"fault sample {loadings_sample!r}: it must be an integer within 0-{n_pairs} "
                        f"(the other loadings times the buses)")
    rng = np.random.default_rng(seed)
    drawn = sorted(int(k) for k in rng.choice(n_pairs, size=loadings_sample, replace=False))
    pairs = [(BASE_TIE_FLOW_MW, b) for b in buses]
    pairs += [(SAMPLE_LOADINGS_MW[k // len(buses)], buses[k % len(buses)]) for k in drawn]
    candidates = clearing_candidates(case)
    flows: dict[float, dict | None] = {}
    ops: dict = {}
    settles_cache: dict[tuple[float, int], bool] = {}

    def settles(tie: float, i: int) -> bool:
        if (tie, i) not in settles_cache:
            settles_cache[tie, i] = post_fault_failure(ops[tie], [case.branches[i].label]) is None
        return settles_cache[tie, i]

    faults = []
    for tie, bus in pairs:
        if tie not in flows:
            try:
                ops[tie] = OperatingPointSpec(tie_flow_mw=tie).solve(case)
                flows[tie] = branch_flows_mw(ops[tie])
            except UserError:
                flows[tie] = None
        opened, note = choose_clearing(case, bus, candidates[bus], flows[tie],
                                       settles=None if flows[tie] is None else (lambda i, t=tie: settles(t, i)))
        faults.append({"name": fault_name(bus, tie), "tie_flow_mw": tie, "bus": bus, "duration_s": float(duration_s),
                       "open": opened, "load_model": None, "outages": [], "note": note})
    return faults


def load_faults_file(path, case: Case | None = None) -> list[dict]:
    """A user's list of faults (YAML).

    Format: a list of mappings, each with ``name``, ``tie_flow_mw``, ``bus``,
    ``duration_s`` and ``open`` (the circuits opened at the clearing, FMU names
    such as ``line_49_52``; a list, possibly empty), and optionally
    ``load_model`` and ``outages`` (base-case outages, ``"8-9"``)::

        - {name: bus52-49, tie_flow_mw: 700, bus: 52, duration_s: 0.08, open: [line_49_52]}

    Parameters
    ----------
    path : str or Path
    case : Case, optional
        The case the buses and circuits are checked against (default: the shipped one).

    Returns
    -------
    list of dict
        The faults, in the file's order (module docstring).

    Raises
    ------
    UserError
        One line per problem, each naming the file, the entry and the key.
    """
    path = Path(path)
    doc = read_yaml_list(path, f"--faults {path}", f"faults, each {{{', '.join(_FILE_KEYS)}}} (optionally "
                         f"{', '.join(_FILE_OPTIONAL)})")
    case = case if case is not None else load_case()
    by_name = {br.name: br for br in case.branches}
    problems: list[str] = []
    faults: list[dict] = []
    seen: set = set()
    for i, entry in enumerate(doc):
        fault = _file_entry(i, entry, case, by_name, seen, problems)
        if fault is not None:
            faults.append(fault)
    if problems:
        raise UserError("\n".join(f"{path}: {p}" for p in problems))
    for f in faults:
        f["note"] = f"from {path}"
    return faults


def _file_entry(i: int, entry, case: Case, by_name: dict, seen: set, problems: list) -> dict | None:
    """One entry of a faults file, or None after adding its problems."""
    where = f"faults[{i}]"
    if not isinstance(entry, dict):
        problems.append(f"{where}: expected a mapping {{{', '.join(_FILE_KEYS)}}}, found {entry!r}")
        return None
    name = entry.get("name")
    if isinstance(name, str) and name.strip():
        where = f"{where} ({name})"
    n0 = len(problems)
    for k in sorted(set(entry) - set(_FILE_KEYS) - set(_FILE_OPTIONAL)):
        problems.append(f"{where}: {k}: unknown key (expected {', '.join(_FILE_KEYS + _FILE_OPTIONAL)})")
    for k in _FILE_KEYS:
        if k not in entry:
            problems.append(f"{where}: {k}: missing")
    if "name" in entry:
        if not isinstance(name, str) or not name.strip():
            problems.append(f"{where}: name: expected a non-empty string, found {name!r}")
        elif name in seen:
            problems.append(f"{where}: name: {name!r} is used by an earlier fault")
        else:
            seen.add(name)

    def number(key, positive):
        v = entry.get(key)
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or (positive and v <= 0):
            problems.append(f"{where}: {key}: expected a {'positive' if positive else 'finite'} number, found {v!r}")
            return None
        return float(v)

    tie = number("tie_flow_mw", False) if "tie_flow_mw" in entry else None
    dur = number("duration_s", True) if "duration_s" in entry else None
    bus = entry.get("bus")
    if "bus" in entry and (isinstance(bus, bool) or not isinstance(bus, int) or bus not in case.bus_numbers):
        problems.append(f"{where}: bus: {bus!r} is not a bus of the case (buses {min(case.bus_numbers)}-"
                        f"{max(case.bus_numbers)})")
    opened = entry.get("open")
    if "open" in entry:
        if not isinstance(opened, list) or any(not isinstance(x, str) for x in opened):
            problems.append(f"{where}: open: expected a list of circuit names such as line_49_52, found {opened!r}")
            opened = None
        else:
            for x in opened:
                if x not in by_name:
                    problems.append(f"{where}: open: {x!r} is not a circuit of the case (circuits are named "
                                    f"like line_49_52 or line_1_2_1; see interarea powerflow --json)")
            if len(set(opened)) != len(opened):
                problems.append(f"{where}: open: a circuit is named twice in {opened!r}")
    load_model = entry.get("load_model")
    if load_model is not None:
        try:
            case.with_load_model(load_model)
        except UserError as exc:
            problems.append(f"{where}: load_model: {exc}")
    outages = entry.get("outages", [])
    if outages is None:
        outages = []
    if not isinstance(outages, list) or any(not isinstance(x, str) for x in outages):
        problems.append(f"{where}: outages: expected a list of branches such as \"8-9\" or \"1-2:1\", "
                        f"found {outages!r}")
        outages = None
    else:
        for x in outages:
            try:
                case.resolve_branch_spec(x)
            except UserError as exc:
                problems.append(f"{where}: outages: {exc}")
    if len(problems) > n0:
        return None
    post = [by_name[x].label for x in opened]
    try:
        check_connected(case.with_outages(list(outages) + post))
    except UserError as exc:
        problems.append(f"{where}: open: {exc}")
        return None
    return {"name": name, "tie_flow_mw": tie, "bus": bus, "duration_s": dur, "open": list(opened),
            "load_model": load_model, "outages": list(outages)}


# -- one run --------------------------------------------------------------------------------------

def operating_point_block(fault: dict) -> dict:
    """The fault's operating point as a scenario's ``operating_point`` block (only what it sets)."""
    block = {"tie_flow_mw": fault["tie_flow_mw"]}
    if fault.get("outages"):
        block["outages"] = list(fault["outages"])
    if fault.get("load_model"):
        block["load_model"] = fault["load_model"]
    return block


def fault_scenario(fault: dict, fmu, *, run_s: float, step: float, devices=(), machines=()):
    """The scenario of one run of ``fault``: events, devices in the loop, the signals recorded.

    Parameters
    ----------
    fault : dict
    fmu : path
        The operating point's FMU.
    run_s, step : float
        Run length and co-simulation step, s.
    devices : iterable of str
        Devices in the loop (none: open loop).
    machines : iterable of str
        Machine names (``G1``...) whose angles are recorded besides :data:`SETTLING_SIGNALS`.

    Raises
    ------
    UserError
        A run that ends before the clearing, or a bad event (its validation's lines).
    """
    t_c = FAULT_START_S + fault["duration_s"]
    if not run_s > t_c:
        raise UserError(f"fault {fault['name']}: a run of {run_s:g} s ends before the clearing at {t_c:g} s")
    events = [{"time": FAULT_START_S, "action": "fault_on", "bus": int(fault["bus"])},
              {"time": t_c, "action": "fault_off"}]
    events += [{"time": t_c, "action": "open", "line": line} for line in fault["open"]]
    record = list(dict.fromkeys([f"{g}.delta" for g in machines] + list(SETTLING_SIGNALS) + list(DEVICE_OUTPUTS)))
    doc = {"format": SCENARIO_FORMAT, "version": SCENARIO_VERSION, "name": fault["name"],
           "description": f"fault {fault['name']}: {fault.get('note', '')}".strip(),
           "operating_point": operating_point_block(fault), "fmu": str(fmu), "step_size": float(step),
           "duration": float(run_s), "mode": "lockstep", "devices": list(devices), "events": events,
           "record": record}
    return parse_scenario(yaml.safe_dump(doc, sort_keys=False), f"<fault {fault['name']}>")


def run_in_process(scenario, fmu, cfile):
    """One run through the in-process loop; returns (MemoryRecorder, RunResult or None, stop message or None).

    A step the FMU refuses (its divergence guard, a singular network) ends the run: what was
    computed up to it is kept and the message returned.
    """
    specs = {d: cfile.spec(d) for d in scenario.devices}
    refs = {d: DiscreteController(specs[d], scenario.step_size) for d in scenario.devices}
    plant = FmuPlant(fmu, instance_name="fault-sweep")
    rec = MemoryRecorder()
    try:
        check_signals(plant, signal_list(scenario, specs))
        sim = CoSimulation(scenario, plant, specs, LocalLink(refs), rec)
        try:
            return rec, sim.run(), None
        except UserError as exc:   # the events were checked before: a step the FMU stopped
            return rec, None, str(exc)
    finally:
        plant.close()


def run_through_ros(scenario, controllers_yaml: str, domain_id=None):
    """The controlled run through the ROS 2 nodes in lockstep; returns (Recording, RunResult or None, stop message).

    :func:`interarea.bridge.run.run_scenario` records it to a temporary MCAP file, read back here.
    """
    with tempfile.TemporaryDirectory(prefix="interarea-fault-ros-") as tmp:
        cpath = Path(tmp) / "controllers.yaml"
        cpath.write_text(controllers_yaml, encoding="utf-8")
        out = Path(tmp) / "run.mcap"
        lines: list[str] = []
        try:
            result, _ = run_scenario(scenario, out_path=out, link="ros", controllers=cpath, domain_id=domain_id,
                                     log=lines.append)
            stopped = None
        except UserError as exc:
            # a step the FMU stopped: the recording holds the run up to it; anything else is no run at all
            if "failed to step" not in str(exc) or not out.is_file():
                raise
            result, stopped = None, str(exc)
        return read_recording(out), result, stopped


def synchronism_loss(rec, machines: list[str], reference: str, stopped: str | None) -> str | None:
    """Why a run lost synchronism (module docstring), or None when it kept it.

    Parameters
    ----------
    rec : MemoryRecorder or Recording
    machines : list of str
        Every machine but the reference (``G1``...).
    reference : str
    stopped : str or None
        The FMU's message when it stopped a step.
    """
    first = None
    for g in machines:
        t, d = rec.series(signal_topic(f"{g}.delta"))
        out = np.nonzero(~(np.abs(d) <= LOSS_ANGLE_RAD))[0]   # a non-finite angle is out too
        if out.size and (first is None or t[out[0]] < first[0]):
            first = (float(t[out[0]]), g, float(d[out[0]]))
    if first is not None:
        t0, g, d0 = first
        return (f"{g} is {math.degrees(d0):+.0f} deg from {reference} at t = {t0:.2f} s (beyond 180 deg: "
                f"it slips a pole)")
    if stopped is not None:
        return f"the plant FMU stopped the run: {stopped}"
    return None


def limit_seconds(t, y, lo: float, hi: float, *, fraction: float = LIMIT_FRACTION,
                  after: float = LIMIT_GRACE_S) -> tuple[float, float]:
    """Seconds a device output spends at a limit, and its longest unbroken stretch there after ``after``.

    A sample within ``fraction`` of the range ``hi - lo`` from either limit is at it for the
    interval to the next sample (the last sample, the end instant, lasts nothing). A stretch that
    starts before ``after`` counts from ``after``.

    Parameters
    ----------
    t, y : array_like
        Times (s) and values.
    lo, hi : float
        The limits.

    Returns
    -------
    (float, float)
        Total seconds at a limit over the run; longest stretch after ``after``, s.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 2:
        return 0.0, 0.0
    tol = fraction * (hi - lo)
    at = (y >= hi - tol) | (y <= lo + tol)
    dt = np.diff(t)
    at_k = at[:-1]
    total = float(np.sum(dt[at_k]))
    late = np.maximum(0.0, t[1:] - np.maximum(t[:-1], after))   # each interval's part after `after`
    longest = run = 0.0
    for inside, d in zip(at_k, late):
        run = run + d if inside else 0.0
        longest = max(longest, run)
    return total, float(longest)


def _uniform(t: np.ndarray, y: np.ndarray, t0: float, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Samples from ``t0`` on, on the uniform grid ``t0 + k h`` (linear interpolation where a step
    was shortened to land on an event or the end, else the samples themselves)."""
    sel = t >= t0 - 1e-9
    t, y = t[sel], y[sel]
    n = int(math.floor((t[-1] - t0) / h + 1e-6)) + 1
    grid = t0 + h * np.arange(n)
    if t.size >= n and np.allclose(t[:n], grid, rtol=0.0, atol=1e-9):
        return t[:n], y[:n]
    return grid, np.interp(grid, t, y)


def confirmed_settling(st) -> float | None:
    """``st.after_s`` when the record goes on for :data:`SETTLE_CONFIRM_S` after it, else None."""
    after = st.after_s
    if after is None or st.stats.settling_time + SETTLE_CONFIRM_S > st.t[-1] + 1e-9:
        return None
    return after


def _late_amplitude(st, t1: float) -> float | None:
    """Largest |oscillation - final| of a settling window over [t1, t1 + LATE_WINDOW_S]; None past its end."""
    if st.t[-1] < t1:
        return None
    sel = (st.t >= t1 - 1e-9) & (st.t <= t1 + LATE_WINDOW_S + 1e-9)
    return float(np.max(np.abs(st.y[sel] - st.stats.final)))


def signal_measures(with_rec, without_rec, t_c: float, step: float) -> dict:
    """Per signal of :data:`SETTLING_SIGNALS`: band and raw settling, amplitude at 15 s (module docstring).

    A run given as None (it lost synchronism) leaves its side of every measure None; the amplitudes
    at 15 s are relative to the open loop's peak, so they need the open-loop run.
    """
    out = {}
    for name in SETTLING_SIGNALS:
        entry = {"settling_s": {}, "raw_settling_s": {}, "peak_oscillation": {}, "oscillation_at_15s": {}}
        band, amp = {}, {}
        for label, rec in (("with", with_rec), ("without", without_rec)):
            if rec is None:
                entry["settling_s"][label] = entry["raw_settling_s"][label] = None
                entry["peak_oscillation"][label] = band[label] = amp[label] = None
                continue
            t, y = _uniform(*rec.series(signal_topic(name)), t_c, step)
            st = settling_after(t, y, t_c, band_hz=OSCILLATION_BAND_HZ)
            entry["settling_s"][label] = confirmed_settling(st)
            entry["raw_settling_s"][label] = confirmed_settling(settling_after(t, y, t_c))
            entry["peak_oscillation"][label] = st.peak_deviation
            band[label] = st
            amp[label] = _late_amplitude(st, t_c + LATE_AFTER_S)
        peak = band["without"].peak_deviation if band["without"] is not None else 0.0
        for label in ("with", "without"):
            entry["oscillation_at_15s"][label] = amp[label] / peak if amp[label] is not None and peak > 0 else None
        a_w, a_o = amp["with"], amp["without"]
        entry["worse_than_open_loop"] = bool(a_w is not None and a_o is not None and peak > 0
                                             and a_w > a_o and a_w > WORSE_FLOOR * peak)
        out[name] = entry
    return out


def _latest(values) -> float | None:
    """The latest settling of several signals: None when one has not settled."""
    values = list(values)
    return None if any(v is None for v in values) else max(values)


def _largest(values) -> float | None:
    values = [v for v in values if v is not None]
    return max(values) if values else None


def device_limits(rec, limits: dict) -> tuple[dict, dict]:
    """Per device output: (seconds at a limit, longest stretch after :data:`LIMIT_GRACE_S`)."""
    total, longest = {}, {}
    for o in DEVICE_OUTPUTS:
        t, y = rec.series(signal_topic(o))
        total[o], longest[o] = limit_seconds(t, y, *limits[o])
    return total, longest


def empty_result(fault: dict, link: str) -> dict:
    """A fault's result with every measure unset (the keys of the plan, all of them)."""
    none2 = {"with": None, "without": None}
    return {**fault, "class": None, "reason": None, "settling_s": dict(none2), "raw_settling_s": dict(none2),
            "device_seconds_at_limit": None, "device_longest_at_limit_after_5s": None,
            "open_loop_device_seconds_at_limit": None, "oscillation_at_15s": dict(none2),
            "worse_than_open_loop": None, "control_keeps_synchronism": None, "signals": None, "link_faults": [],
            "link": "ros2 lockstep" if link == "ros" else "in-process", "seconds": None}


def evaluate_fault(task: dict) -> dict:
    """Run one fault with and without control and classify it (module docstring).

    Parameters
    ----------
    task : dict
        ``{"fault": fault, "controllers_yaml": text, "run_s": 30.0, "step": 0.01, "link": "local" | "ros"}``;
        optionally ``"domain_id"`` (the ROS domain of ``link = "ros"``; default: as
        :func:`interarea.bridge.run.run_scenario` chooses it).

    Returns
    -------
    dict
        The fault's fields plus ``class``, ``reason``, ``settling_s``, ``raw_settling_s``,
        ``device_seconds_at_limit``, ``device_longest_at_limit_after_5s``,
        ``open_loop_device_seconds_at_limit``, ``oscillation_at_15s``, ``worse_than_open_loop``,
        ``control_keeps_synchronism``, ``signals`` (per signal), ``link_faults`` (controller faults
        the controlled run recorded: none in a healthy lockstep run), ``link`` and ``seconds`` (wall time).

    Raises
    ------
    UserError
        A bad controller file, a controller the step cannot run, a fault whose events the plant
        refuses (a bus or circuit it does not have), a ROS 2 run that could not be made.
    """
    wall0 = time.perf_counter()
    fault = task["fault"]
    run_s = float(task.get("run_s", DEFAULT_RUN_S))
    step = float(task.get("step", DEFAULT_STEP_S))
    link = task.get("link", "local")
    if link not in ("local", "ros"):
        raise UserError(f"fault link {link!r}: expected 'local' or 'ros'")
    res = empty_result(fault, link)
    cfile = parse_controller_text(task["controllers_yaml"], "<controllers>")

    def done(cls, reason=None):
        res["class"], res["reason"] = cls, reason
        res["seconds"] = time.perf_counter() - wall0
        return res

    block = operating_point_block(fault)
    try:
        op = OperatingPointSpec.from_mapping(block).solve()
    except UserError as exc:
        return done("no_power_flow", str(exc))
    case = op.case
    by_name = {br.name: br for br in case.branches}
    opened = [by_name[x].label for x in fault["open"] if x in by_name]
    try:
        check_connected(case.with_outages(opened))
    except UserError as exc:
        return done("no_power_flow", f"the clearing islands the network: {exc}")
    failure = post_fault_failure(op, opened) if opened else None
    if failure is not None:
        return done("no_power_flow", f"no operating point after the clearing ({', '.join(opened)} out): {failure}")
    fmu = operating_point_fmu(block)
    ref = case.machines[reference_machine(case)]["machine"]
    machines = [f"G{m['machine']}" for m in case.machines if m["machine"] != ref]
    open_sc = fault_scenario(fault, fmu, run_s=run_s, step=step, machines=machines)
    ctrl_sc = fault_scenario(fault, fmu, run_s=run_s, step=step, devices=DEVICES, machines=machines)
    check_events(fmu, open_sc)   # a bus or circuit the plant does not have: the fault's error, before any run
    t_c = FAULT_START_S + fault["duration_s"]
    limits = case.device_output_limits()

    open_rec, _, open_stop = run_in_process(open_sc, fmu, cfile)
    open_lost = synchronism_loss(open_rec, machines, f"G{ref}", open_stop)
    if open_lost is None:
        res["open_loop_device_seconds_at_limit"] = device_limits(open_rec, limits)[0]
    if link == "ros":
        ctrl_rec, ctrl_result, ctrl_stop = run_through_ros(ctrl_sc, task["controllers_yaml"], task.get("domain_id"))
    else:
        ctrl_rec, ctrl_result, ctrl_stop = run_in_process(ctrl_sc, fmu, cfile)
    if ctrl_result is not None:
        res["link_faults"] = [f"{f['device']} {f['kind']} at t = {f['t']:g} s: {f['detail']}"
                              for f in ctrl_result.faults]
    res["device_seconds_at_limit"], res["device_longest_at_limit_after_5s"] = device_limits(ctrl_rec, limits)
    ctrl_lost = synchronism_loss(ctrl_rec, machines, f"G{ref}", ctrl_stop)
    res["control_keeps_synchronism"] = ctrl_lost is None
    # a run that lost synchronism has no oscillation to measure: its side of every measure stays None
    per = signal_measures(None if ctrl_lost else ctrl_rec, None if open_lost else open_rec, t_c, step)
    res["signals"] = per
    for key in ("settling_s", "raw_settling_s"):
        res[key] = {label: _latest(per[n][key][label] for n in SETTLING_SIGNALS) for label in ("with", "without")}
    res["oscillation_at_15s"] = {label: _largest(per[n]["oscillation_at_15s"][label] for n in SETTLING_SIGNALS)
                                 for label in ("with", "without")}
    if open_lost is not None:
        with_control = "kept synchronism" if ctrl_lost is None else ctrl_lost
        return done("open_loop_loses_synchronism", f"open loop: {open_lost}; with control: {with_control}")
    if ctrl_lost is not None:
        res["worse_than_open_loop"] = True
        return done("control_loses_synchronism", f"with control: {ctrl_lost}")
    res["worse_than_open_loop"] = any(per[n]["worse_than_open_loop"] for n in SETTLING_SIGNALS)
    return done("evaluated")


def result_difference(a: dict, b: dict) -> float:
    """Largest absolute difference between the numbers of two results of one fault (``seconds``, ``link``
    aside); inf when their classes or the shape of their numbers differ (one is None, the other not)."""
    if a.get("class") != b.get("class"):
        return math.inf
    worst = 0.0

    def walk(x, y):
        nonlocal worst
        if isinstance(x, dict) and isinstance(y, dict):
            if set(x) != set(y):
                worst = math.inf
                return
            for k in x:
                if k not in ("seconds", "link", "link_faults"):
                    walk(x[k], y[k])
        elif isinstance(x, bool) or isinstance(y, bool):
            if x != y:
                worst = math.inf
        elif isinstance(x, (int, float)) and isinstance(y, (int, float)):
            worst = max(worst, abs(float(x) - float(y)))
        elif (x is None) != (y is None):
            worst = math.inf

    walk(a, b)
    return worst
