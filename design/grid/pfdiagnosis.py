"""Why a power flow failed: a diagnosis that runs only after Newton-Raphson gave up.

A failed NR solution says only that the mismatch did not fall. This module
looks for the reason, cheapest first, and words it as one line:

1. **Transfer bottleneck** (:func:`transfer_bottleneck`). A group of buses
   whose net injection (scheduled generation minus load; the swing bus takes
   the balance) has to cross a set of branches that cannot carry it even
   without losses: a branch carries at most ``V1 V2 / X`` of active power
   (lossless pi model, angle difference 90 deg), with ``V`` at the set point
   of generator buses and at :data:`V_BOUND_PU` elsewhere. The group is the
   minimum cut of a max-flow problem on those capacities, so a radial supply
   (one branch) and a corridor of several branches are both found.
2. **Dispatch** (tie-flow targets, :func:`diagnose_targets`): a target that
   would need negative generation on the dispatch generators (a lossless
   balance of the exporting area), or an interchange beyond the nose of the
   curve interchange vs dispatch factor, found by continuation.
3. **Voltage collapse** (:func:`follow`): continuation on a scale factor
   (all loads and generation together, or the dispatch factor) from a
   solvable point towards the requested one; the last solvable value is the
   loadability margin and the buses whose voltage falls fastest there,
   ``dV/dlambda`` at the nose, are the weakest.

Everything here is a heuristic: the bottleneck test assumes the voltage bound
above, the continuation is a natural-parameter continuation with step
halving, which stops a little before the true nose (within a step of
:data:`STEP_TOL` times the range when NR still converges there), and a
diagnosis that finds no reason says so. The continuations are bounded by
:data:`TIME_BUDGET_S` (the rest takes milliseconds); on the 68-bus case a
diagnosis takes 0.1-0.3 s, and its margins lie within 0.002 of PYPOWER's own
warm-started continuation (``tests/test_powerflow_diagnosis.py``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, maximum_flow

from interarea.core.errors import ConvergenceError
from interarea.design.grid.case import Case
from interarea.design.grid.network import device_branch
from interarea.design.grid.powerflow import OuterTrack, PowerFlowProblem, newton_raphson, power_flow_problem

#: Largest |V| assumed at buses whose voltage is not held (pu), for the transfer bound V1 V2 / X.
V_BOUND_PU = 1.1
#: Wall-clock budget of one diagnosis (s); the continuation stops when it is used up.
TIME_BUDGET_S = 3.0
#: First continuation step and largest step, as fractions of the parameter range.
FIRST_STEP = 0.25
MAX_STEP = 0.25
#: The continuation stops (at the nose) when the step falls below this fraction of the range.
STEP_TOL = 1e-3
#: NR iterations per continuation step: a warm-started NR converges in 3-6 away
#: from the nose; more would only let it wander to another solution branch.
STEP_MAX_ITER = 12
#: A continuation step whose NR correction moves a voltage magnitude by more than
#: this from the predicted one is refused (it may have jumped to the low-voltage branch).
MAX_CORRECTION_PU = 0.1
#: Hard limit on NR solutions per continuation.
MAX_SOLVES = 200
#: Resolution of the max-flow capacities (pu): scipy's max flow needs integers.
FLOW_RESOLUTION_PU = 1e-4
#: How many weakest buses a message names.
WEAKEST_SHOWN = 2


class PowerFlowFailure(ConvergenceError):
    """A power flow that did not converge, with the diagnosed reason.

    Attributes
    ----------
    reason : str
        ``"supply"`` (transfer bottleneck), ``"dispatch"`` (the tie-flow
        target needs negative generation), ``"collapse"`` (voltage collapse
        before the requested point) or ``"unknown"``.
    buses : list of int
        The buses the message names: the bottleneck group, or the weakest
        buses of the collapse (weakest first).
    branches : list of str
        Labels of the bottleneck branches (``"supply"`` only).
    transfer_mw, capacity_mw : float, optional
        Net transfer the bottleneck group needs, and the most its branches carry.
    loadable_fraction : float, optional
        Largest solvable fraction of the loads and generation (continuation on the loading).
    scale_limit : float, optional
        Dispatch factor at the nose (tie-flow continuation).
    limit_mw : float, optional
        Interchange at that factor, MW.
    required_scale : float, optional
        Lossless estimate of the dispatch factor the tie-flow target needs.
    iterations, mismatch
        As in :class:`~interarea.core.errors.ConvergenceError`, from the original failure.
    """

    def __init__(self, message: str, *, reason: str, buses=(), branches=(), iterations=None,
                 mismatch=None, transfer_mw: float | None = None, capacity_mw: float | None = None,
                 loadable_fraction: float | None = None, scale_limit: float | None = None,
                 limit_mw: float | None = None, required_scale: float | None = None):
        super().__init__(message, iterations=iterations, mismatch=mismatch)
        self.reason = reason
        self.buses = list(buses)
        self.branches = list(branches)
        self.transfer_mw = transfer_mw
        self.capacity_mw = capacity_mw
        self.loadable_fraction = loadable_fraction
        self.scale_limit = scale_limit
        self.limit_mw = limit_mw
        self.required_scale = required_scale


# ---------------------------------------------------------------------------
# Continuation on a scale factor
# ---------------------------------------------------------------------------

@dataclass
class Path:
    """Solutions along a continuation.

    Attributes
    ----------
    params : list of float
        Accepted parameter values, from the start towards the end.
    voltages : list of ndarray
        The solution at each.
    status : str
        ``"end"`` (the end value solved), ``"stop"`` (the stop test fired),
        ``"nose"`` (the step fell below ``STEP_TOL``: no solution a little
        further on), ``"budget"`` (time or solve limit), ``"start"`` (the
        start itself did not solve).
    solves : int
        NR solutions attempted.
    """

    params: list = field(default_factory=list)
    voltages: list = field(default_factory=list)
    status: str = "start"
    solves: int = 0

    @property
    def last(self) -> float:
        return self.params[-1]


def _predict(path: Path, t: float, held: np.ndarray, vm_set: np.ndarray) -> np.ndarray:
    """Secant predictor in polar coordinates; held magnitudes stay at their set points.

    Extrapolating the complex voltage instead would move PV magnitudes, which
    NR keeps from its start: the continuation would then follow another case.
    """
    v1 = path.voltages[-1]
    if len(path.params) < 2:
        vm, va = np.abs(v1), np.angle(v1)
    else:
        v0 = path.voltages[-2]
        r = (t - path.params[-1]) / (path.params[-1] - path.params[-2])
        vm = np.abs(v1) + r * (np.abs(v1) - np.abs(v0))
        # angle(v1 / v0): the step of each bus angle, wrapped to (-pi, pi].
        va = np.angle(v1) + r * np.angle(v1 / v0)
    vm = np.where(held, vm_set, vm)
    return vm * np.exp(1j * va)


def follow(prob: PowerFlowProblem, sbus_of: Callable[[float], np.ndarray], start: float, end: float,
           v_start: np.ndarray, deadline: float,
           stop: Callable[[float, np.ndarray], bool] | None = None) -> Path:
    """Natural-parameter continuation of the power flow from ``start`` towards ``end``.

    Each step solves NR at ``sbus_of(t)`` from a secant prediction (at most
    ``STEP_MAX_ITER`` iterations, tolerance as the power flow's); a failed
    step is halved, a good one grows by 1.5 (up to ``MAX_STEP`` of the
    range). The path ends at ``end``, when ``stop(t, v)`` is true, when the
    step falls below ``STEP_TOL`` of the range (the nose of the P-V curve,
    to that resolution) or when ``deadline`` (``time.monotonic``) passes.

    Parameters
    ----------
    prob : PowerFlowProblem
        Network and bus types (its ``sbus`` is not used).
    sbus_of : callable
        Parameter -> scheduled injections (pu).
    start, end : float
        Parameter range; ``start`` should be solvable.
    v_start : ndarray of complex
        Initial guess at ``start``.
    deadline : float
    stop : callable, optional

    Returns
    -------
    Path
    """
    held, vm_set = prob.held, np.abs(prob.v_flat)
    path = Path()
    path.solves = 1
    try:
        v, _, _ = newton_raphson(prob.ybus, sbus_of(start), prob.start(v_start), prob.pv, prob.pq)
    except ConvergenceError:
        return path
    path.params.append(start)
    path.voltages.append(v)
    span = end - start
    h = FIRST_STEP * span
    while True:
        if path.last == end:
            path.status = "end"
            return path
        if abs(h) < STEP_TOL * abs(span):
            path.status = "nose"
            return path
        if time.monotonic() > deadline or path.solves >= MAX_SOLVES:
            path.status = "budget"
            return path
        t = path.last + h
        if (t - end) * span > 0:
            t = end
        guess = _predict(path, t, held, vm_set)
        path.solves += 1
        try:
            v, _, _ = newton_raphson(prob.ybus, sbus_of(t), guess, prob.pv, prob.pq,
                                     max_iter=STEP_MAX_ITER)
        except ConvergenceError:
            h /= 2
            continue
        if len(path.params) >= 2 and np.max(np.abs(np.abs(v) - np.abs(guess))) > MAX_CORRECTION_PU:
            h /= 2
            continue
        path.params.append(t)
        path.voltages.append(v)
        if stop is not None and stop(t, v):
            path.status = "stop"
            return path
        h = float(np.clip(1.5 * h, -MAX_STEP * abs(span), MAX_STEP * abs(span)))


def weakest_buses(prob: PowerFlowProblem, path: Path) -> list[int]:
    """PQ bus numbers by fastest-falling voltage at the end of a path, ``dV/dt`` by the last secant.

    ``t`` is oriented towards the path's end, so a falling voltage has a
    negative slope whatever the sign of the parameter step. Near the nose the
    secant over the last (small) step is close to the tangent, whose
    direction tends to the singular vector of the Jacobian: the buses that
    collapse. Empty when the path has fewer than two points.
    """
    if len(path.params) < 2:
        return []
    dv = (np.abs(path.voltages[-1]) - np.abs(path.voltages[-2])) / abs(path.params[-1] - path.params[-2])
    pq = set(prob.pq.tolist())
    return [prob.case.buses[i].number for i in np.argsort(dv) if i in pq and dv[i] < 0]


# ---------------------------------------------------------------------------
# Transfer bottleneck: max flow / min cut on the lossless branch capacities
# ---------------------------------------------------------------------------

@dataclass
class Bottleneck:
    """A group of buses whose net transfer exceeds what the branches leaving it carry.

    Attributes
    ----------
    buses : list of int
        The group named in the message: the side of the cut without the swing
        bus, unless it is more than twice the other (then the other, without
        the swing bus itself).
    exporting : bool
        True when the named group has the surplus (it must send the transfer out).
    with_slack : bool
        True when the swing bus is in the named group.
    transfer_pu : float
        Net active power that has to cross the cut (lossless), pu.
    capacity_pu : float
        Sum of ``V1 V2 / X`` over the cut branches, pu.
    branches : list of str
        Labels of the cut branches.
    """

    buses: list
    exporting: bool
    with_slack: bool
    transfer_pu: float
    capacity_pu: float
    branches: list


def _bus_voltage_bounds(case: Case) -> np.ndarray:
    return np.array([b.v_pu if b.type != "PQ" else V_BOUND_PU for b in case.buses])


def _net_injections(prob: PowerFlowProblem) -> np.ndarray:
    """Scheduled net P per bus (pu), the swing bus balancing without losses."""
    p = prob.sbus.real.copy()
    slack = prob.case.bus_index()[prob.case.slack_bus().number]
    p[slack] = 0.0
    p[slack] = -p.sum()
    return p


def _branch_capacities(prob: PowerFlowProblem) -> tuple[np.ndarray, list]:
    """Dense matrix of V1 V2 / X between buses (parallel circuits summed) and the branch rows."""
    case, ba = prob.case, prob.branches
    nb = len(case.buses)
    vb = _bus_voltage_bounds(case)
    cap = np.zeros((nb, nb))
    rows = []
    for k, i in enumerate(ba.index):
        f, t = int(ba.f[k]), int(ba.t[k])
        # x alone, not |r + jx|: the lossless bound is the larger, so the safe
        # one; the off-nominal ratio divides the from-end voltage.
        x_eff = _series_reactance(case, prob.devices, int(i))
        c = vb[f] * vb[t] / (x_eff * case.branches[i].tap)
        cap[f, t] += c
        cap[t, f] += c
        rows.append((int(i), f, t, c))
    return cap, rows


def _series_reactance(case: Case, devices, i: int) -> float:
    """Series reactance of branch ``i`` as the network model uses it (CSC branch: x (1 - kc))."""
    br = case.branches[i]
    return br.x_pu * (1.0 - devices.kc) if i == device_branch(case, "csc") else br.x_pu


def transfer_bottleneck(prob: PowerFlowProblem) -> Bottleneck | None:
    """The group of buses whose scheduled transfer the network cannot carry even without losses.

    Max flow from the buses with surplus to those with deficit over branch
    capacities ``V1 V2 / X`` (``V`` at set points for generator buses,
    :data:`V_BOUND_PU` elsewhere). If it cannot move all the surplus, the
    source side ``A`` of the minimum cut satisfies ``net(A) > cap(A, not A)``:
    it cannot export its surplus. This is a necessary condition for a
    solution (under the voltage bound), not a sufficient one: Kirchhoff's
    voltage law and reactive power are ignored.

    Returns
    -------
    Bottleneck or None
        None when every transfer fits.
    """
    case = prob.case
    nb = len(case.buses)
    p = _net_injections(prob)
    cap_bus, rows = _branch_capacities(prob)
    supply = float(np.maximum(p, 0.0).sum())
    src, snk = nb, nb + 1
    cap = np.zeros((nb + 2, nb + 2))
    # A branch that could carry all the supply is never in a cut smaller than
    # it, so clipping there changes no answer and keeps the integers in range.
    cap[:nb, :nb] = np.minimum(cap_bus, 2.0 * supply)
    cap[src, :nb] = np.maximum(p, 0.0)
    cap[:nb, snk] = np.maximum(-p, 0.0)
    graph = sp.csr_matrix(np.round(cap / FLOW_RESOLUTION_PU).astype(np.int32))
    flow = maximum_flow(graph, src, snk)
    # Rounding: every capacity is off by at most half a unit.
    if flow.flow_value * FLOW_RESOLUTION_PU >= supply - nb * FLOW_RESOLUTION_PU:
        return None
    side = _reachable(graph - flow.flow, src)
    a = [i for i in range(nb) if side[i]]
    not_a = [i for i in range(nb) if not side[i]]
    slack = case.bus_index()[case.slack_bus().number]
    # Name the side without the swing bus (its injections are fixed, so its
    # need is definite) unless it is much the larger: "the 63 other buses"
    # says less than the pocket of 5 around the swing bus.
    fixed, free = (not_a, a) if side[slack] else (a, not_a)
    named = fixed if len(fixed) <= 2 * len(free) else free
    in_named = np.zeros(nb, dtype=bool)
    in_named[named] = True
    cut = [(i, c) for i, f, t, c in rows if in_named[f] != in_named[t]]
    transfer, capacity = float(p[a].sum()), float(sum(c for _, c in cut))
    if transfer <= capacity:  # only a rounding artefact of the integer flow
        return None
    return Bottleneck(buses=[case.buses[i].number for i in named if i != slack],
                      exporting=named is a, with_slack=slack in named, transfer_pu=transfer,
                      capacity_pu=capacity, branches=[case.branches[i].label for i, _ in cut])


def _reachable(residual: sp.spmatrix, root: int) -> np.ndarray:
    """Mask of the nodes reachable from ``root`` over edges with positive residual capacity."""
    r = sp.csr_matrix(residual)
    r.data = (r.data > 0).astype(float)
    r.eliminate_zeros()
    seen = np.zeros(r.shape[0], dtype=bool)
    seen[breadth_first_order(r, root, directed=True, return_predecessors=False)] = True
    return seen


# ---------------------------------------------------------------------------
# Wording
# ---------------------------------------------------------------------------

def _bus_list(case: Case, buses: list[int], limit: int = 12) -> str:
    """``bus 49`` / ``buses 41, 42, 52`` / ``the NETS buses (area 1)`` when it is a whole area."""
    for area, name in case.areas.items():
        if sorted(buses) == sorted(b.number for b in case.buses if b.area == area):
            return f"the {name} buses (area {area})"
    shown = ", ".join(str(b) for b in buses[:limit]) + (" ..." if len(buses) > limit else "")
    return f"bus {shown}" if len(buses) == 1 else f"buses {shown}"


def _gen_name(case: Case, bus: int) -> str:
    for m in case.machines:
        if m["bus"] == bus:
            return f"G{m['machine']}"
    return f"the generator at bus {bus}"


def _dispatch_name(case: Case) -> str:
    """``G1..G9`` for contiguous machine numbers, else a list."""
    ids = sorted(int(_gen_name(case, b)[1:]) for b in case.dispatch_buses
                 if _gen_name(case, b).startswith("G"))
    if ids and len(ids) == len(case.dispatch_buses) and ids == list(range(ids[0], ids[-1] + 1)):
        return f"G{ids[0]}..G{ids[-1]}" if len(ids) > 1 else f"G{ids[0]}"
    return "the dispatch generators"


def _network_name(case: Case) -> str:
    outages = [n for n in case.notes if n.startswith("outage ")]
    return "the network" + (f" with {', '.join(outages)}" if outages else "")


def _weakest_text(prob: PowerFlowProblem, path: Path, buses: list[int]) -> str:
    idx = prob.case.bus_index()
    v = np.abs(path.voltages[-1])
    named = ", ".join(f"{b} ({v[idx[b]]:.2f} pu)" for b in buses[:WEAKEST_SHOWN])
    return (f"the weakest buses are {named} (fastest-falling voltage)" if len(buses) > 1
            else f"the weakest bus is {named} (fastest-falling voltage)")


def _bottleneck_text(case: Case, b: Bottleneck) -> str:
    mva = case.base_mva
    what = _bus_list(case, b.buses)
    over = ", ".join(b.branches)
    bound = (f"at most {b.capacity_pu * mva:.0f} MW: sum of V1*V2/X, V at the generator set points "
             f"or {V_BOUND_PU:g} pu")
    swing = case.slack_bus().number
    their = "its" if len(b.buses) == 1 else "their"
    if not b.with_slack:
        if b.exporting:
            return (f"no feasible export from {what}: {their} net generation of "
                    f"{b.transfer_pu * mva:.0f} MW exceeds what {over} can carry ({bound})")
        return (f"no feasible supply at {what}: {their} net load of {b.transfer_pu * mva:.0f} MW "
                f"exceeds what {over} can carry ({bound})")
    if b.exporting:
        return (f"no feasible supply of the rest of the network from the swing bus {swing}: it "
                f"needs {b.transfer_pu * mva:.0f} MW from {what} and the swing bus over {over} ({bound})")
    return (f"no feasible supply at {what}: with the swing bus {swing} among them, the rest of the "
            f"network must send them {b.transfer_pu * mva:.0f} MW over {over} ({bound})")


def _tail(exc: ConvergenceError) -> str:
    """The original failure, in parentheses, for the end of the message."""
    msg = str(exc)
    if msg.startswith("power flow did not converge") and exc.iterations is not None:
        return (f"(Newton-Raphson: largest mismatch {exc.mismatch:.1e} pu after {exc.iterations} "
                f"iterations)")
    if msg.startswith("power flow: singular Jacobian"):
        return f"(Newton-Raphson: singular Jacobian at iteration {exc.iterations})"
    return f"({msg})"


def _failure(exc: ConvergenceError, text: str, **kwargs) -> PowerFlowFailure:
    return PowerFlowFailure(f"{text} {_tail(exc)}", iterations=exc.iterations,
                            mismatch=exc.mismatch, **kwargs)


# ---------------------------------------------------------------------------
# Diagnoses
# ---------------------------------------------------------------------------

def diagnose_power_flow(prob: PowerFlowProblem, exc: ConvergenceError, where: str = "",
                        deadline: float | None = None) -> PowerFlowFailure:
    """The reason a power flow at fixed settings did not converge (heuristic).

    First the transfer bottleneck test; then a continuation on the loading:
    every scheduled injection (loads, generation, the SVC's Q) times
    ``lambda`` from 0 towards 1, the swing bus balancing. A nose below 1 is
    a voltage collapse at that loadability; a path that reaches 1 means a
    solution exists and NR from the flat start missed it (no cause found).

    Parameters
    ----------
    prob : PowerFlowProblem
        The equations that failed.
    exc : ConvergenceError
        The NR failure (its numbers end the message).
    where : str
        Words placed after "the schedule" to say which point failed.
    deadline : float, optional
        ``time.monotonic()`` value to stop at; now + ``TIME_BUDGET_S`` by default.

    Returns
    -------
    PowerFlowFailure
    """
    deadline = time.monotonic() + TIME_BUDGET_S if deadline is None else deadline
    case = prob.case
    net = _network_name(case)
    bottleneck = transfer_bottleneck(prob)
    path = follow(prob, lambda lam: lam * prob.sbus, 0.0, 1.0, prob.v_flat, deadline)
    weak = weakest_buses(prob, path) if path.status == "nose" else []
    frac = path.last if path.params else None
    if bottleneck is not None:
        text = _bottleneck_text(case, bottleneck)
        if path.status == "nose":
            text += (f"; scaling all loads and generation together, {net} carries only about "
                     f"{100 * frac:.0f} % of the schedule{where}")
        return _failure(exc, text, reason="supply", buses=bottleneck.buses, branches=bottleneck.branches,
                        transfer_mw=bottleneck.transfer_pu * case.base_mva,
                        capacity_mw=bottleneck.capacity_pu * case.base_mva,
                        loadable_fraction=frac if path.status == "nose" else None)
    if path.status == "nose" and weak:
        text = (f"voltage collapse: {net} cannot carry the schedule{where}: scaling all loads and "
                f"generation together, it carries only about {100 * frac:.0f} % of it; "
                f"{_weakest_text(prob, path, weak)}")
        return _failure(exc, text, reason="collapse", buses=weak[:WEAKEST_SHOWN], loadable_fraction=frac)
    head = "power flow did not converge and no cause was found"
    if path.status == "end":
        why = (f"continuation on the loading reaches the full schedule{where}, so a solution exists "
               f"that Newton-Raphson from the flat start did not find")
    elif path.status == "start":
        why = "Newton-Raphson does not converge even with every load and generator at zero"
    elif path.status == "budget":
        why = (f"the continuation on the loading used its {TIME_BUDGET_S:g} s at "
               f"{100 * (frac or 0.0):.0f} % of the schedule")
    else:
        why = (f"the continuation on the loading stops at {100 * frac:.0f} % of the schedule with "
               f"no falling voltage")
    return _failure(exc, f"{head}: {why}", reason="unknown", loadable_fraction=frac)


def diagnose_targets(case: Case, targets, track: OuterTrack, exc: ConvergenceError) -> PowerFlowFailure:
    """The reason :func:`~.powerflow.solve_operating_point` failed with flow targets (heuristic).

    If the starting point (scheduled dispatch, the case's devices) did not
    solve, that is diagnosed as a fixed power flow. Otherwise, with a
    tie-flow target, :func:`diagnose_dispatch`; with only device-flow
    targets, the power flow that failed last.

    Parameters
    ----------
    case : Case
    targets : FlowTargets
    track : OuterTrack
        Progress of the outer iteration.
    exc : ConvergenceError
        The failure that ended it.

    Returns
    -------
    PowerFlowFailure
    """
    deadline = time.monotonic() + TIME_BUDGET_S
    if track.first is None:
        dev, scale = track.trying
        gens = _dispatch_name(case) + (" as scheduled" if scale == 1.0 else f" x{scale:.3f}")
        where = f" ({gens}, where the flow-target iteration starts)"
        return diagnose_power_flow(power_flow_problem(case, dev, scale), exc, where, deadline)
    if targets.tie_flow_mw is not None:
        return diagnose_dispatch(case, targets.tie_flow_mw, track, exc, deadline)
    if track.trying is not None:
        dev, scale = track.trying
        where = f" (kc = {dev.kc:.3f}, phi = {dev.phi_deg:.2f} deg)"
        return diagnose_power_flow(power_flow_problem(case, dev, scale), exc, where, deadline)
    return _failure(exc, "flow targets not met and no cause was found", reason="unknown")


def lossless_dispatch_scale(case: Case, tie_flow_mw: float, area_from: int = 1,
                            area_to: int = 2) -> float | None:
    """Dispatch factor that gives ``tie_flow_mw`` out of ``area_from`` if nothing were lost.

    The exporting area's balance: dispatch generation x s + other
    generation - load = interchange. Losses inside the area raise the factor
    a real solution needs, so this is an estimate, not a bound on the safe
    side. Only defined when the dispatch generators are all in ``area_from``,
    the swing bus is not, and the area borders only ``area_to``; None otherwise.
    """
    buses = [b for b in case.buses if b.area == area_from]
    numbers = {b.number for b in buses}
    if case.slack_bus().number in numbers or not set(case.dispatch_buses) <= numbers:
        return None
    for br in case.branches:
        if br.in_service and (br.from_bus in numbers) != (br.to_bus in numbers):
            other = br.to_bus if br.from_bus in numbers else br.from_bus
            if case.area_of(other) != area_to:
                return None
    scaled = set(case.dispatch_buses)
    g_disp = sum(b.p_gen_pu for b in buses if b.number in scaled)
    rest = sum(b.p_gen_pu for b in buses if b.number not in scaled) - sum(b.p_load_pu for b in buses)
    if g_disp <= 0.0:
        return None
    return (tie_flow_mw / case.base_mva - rest) / g_disp


def diagnose_dispatch(case: Case, tie_flow_mw: float, track: OuterTrack, exc: ConvergenceError,
                      deadline: float) -> PowerFlowFailure:
    """Why the tie-flow dispatch failed: negative generation, a bottleneck or voltage collapse.

    Continuation on the dispatch factor from the starting point towards the
    target, stopped when the interchange passes it (then the target is
    reachable and no other reason is claimed). Otherwise, in this order: a
    lossless dispatch factor at or below zero (negative generation), a
    transfer bottleneck at that factor, the nose of the continuation.
    Heuristic, as the module.

    Parameters
    ----------
    case : Case
    tie_flow_mw : float
        The NETS->NYPS target.
    track : OuterTrack
        Progress of the outer iteration; ``track.first`` must be set.
    exc : ConvergenceError
        The failure that ended it.
    deadline : float
        ``time.monotonic()`` value to stop the continuation at.

    Returns
    -------
    PowerFlowFailure
    """
    mva = case.base_mva
    first = track.first
    dev = (track.last or first).devices
    s0 = first.dispatch_scale
    prob = power_flow_problem(case, dev, s0)
    gens = _dispatch_name(case)
    names = case.areas.get(1, "area 1"), case.areas.get(2, "area 2")
    swing = _gen_name(case, case.slack_bus().number)
    tie0 = first.interchange_pu(1, 2) * mva
    s_need = lossless_dispatch_scale(case, tie_flow_mw)
    up = tie_flow_mw > tie0
    # Where to stop following the dispatch: twice as far as the lossless
    # estimate (losses and the curvature of the P-V curve make the real need
    # larger), never below zero generation.
    if s_need is not None:
        end = s0 + 2.0 * (s_need - s0)
    else:
        end = 3.0 * s0 if up else 0.0
    end = max(end, 0.0) if not up else max(end, s0 * 1.5)
    scaled = set(case.dispatch_buses)
    dispatch_p = np.array([b.p_gen_pu if b.number in scaled else 0.0 for b in case.buses])

    def sbus_of(s):
        return prob.sbus + (s - s0) * dispatch_p

    def tie_mw(v):
        # The interchange depends on the voltages and the network only, so the
        # problem at s0 evaluates it at any s.
        return prob.result(v, 0, float("nan")).interchange_pu(1, 2) * mva

    def passed(s, v):
        return (tie_mw(v) - tie_flow_mw) * (1 if up else -1) >= 0

    path = follow(prob, sbus_of, s0, end, first.v, deadline, stop=passed)
    nose = path.status == "nose" and len(path.params) >= 2
    weak = weakest_buses(prob, path) if nose else []
    limit = tie_mw(path.voltages[-1]) if path.params else None
    numbers = dict(required_scale=s_need, scale_limit=path.last if nose else None,
                   limit_mw=limit if nose else None)
    direction = "up" if up else "down"
    collapse = ""
    if nose:
        collapse = (f"scaling {gens} {direction} ({swing} balancing), the {names[0]}->{names[1]} "
                    f"interchange reaches {'at most' if up else 'only'} about {limit:.0f} MW "
                    f"({gens} x{path.last:.3f}) before the voltages collapse")
        if weak:
            collapse += f"; {_weakest_text(prob, path, weak)}"
    if path.status == "stop":
        why = (f"following {gens} to x{path.last:.3f} reaches {limit:.0f} MW, so the target is "
               f"reachable; the outer Newton iteration missed it")
        return _failure(exc, f"the tie-flow dispatch did not converge and no cause was found: {why}",
                        reason="unknown", **numbers)
    if s_need is not None and s_need <= 0.0:
        load = -sum(b.p_gen_pu * (b.number not in scaled) - b.p_load_pu
                    for b in case.buses if b.area == 1) * mva
        text = (f"the dispatch cannot reach the tie flow {tie_flow_mw:g} MW: it would need {gens} "
                f"scaled by about {s_need:.2f} (negative generation: importing {-tie_flow_mw:.0f} MW "
                f"is more than the {names[0]} net load of {load:.0f} MW)")
        if nose:
            text += f"; {collapse}"
        return _failure(exc, text, reason="dispatch", buses=weak[:WEAKEST_SHOWN], **numbers)
    if s_need is not None:
        bottleneck = transfer_bottleneck(power_flow_problem(case, dev, s_need))
        if bottleneck is not None:
            text = (f"{_bottleneck_text(case, bottleneck)} (at {gens} x{s_need:.3f}, the lossless "
                    f"dispatch for {tie_flow_mw:g} MW)")
            if nose:
                text += f"; {collapse}"
            return _failure(exc, text, reason="supply", buses=bottleneck.buses,
                            branches=bottleneck.branches, transfer_mw=bottleneck.transfer_pu * mva,
                            capacity_mw=bottleneck.capacity_pu * mva, **numbers)
    if nose:
        text = f"voltage collapse: {_network_name(case)} cannot carry this transfer: {collapse}"
        return _failure(exc, text, reason="collapse", buses=weak[:WEAKEST_SHOWN], **numbers)
    head = "the tie-flow dispatch did not converge and no cause was found"
    if path.status == "budget":
        why = f"the continuation on {gens} used its {TIME_BUDGET_S:g} s at x{path.last:.3f}"
    elif path.status == "start":
        why = "the starting point no longer solves"
    elif path.status == "nose":
        why = (f"no step of {gens} away from x{s0:.3f} solves ({limit:.0f} MW there), so the "
               f"starting point sits at the nose")
    else:
        why = (f"at {gens} x{path.last:.3f} the interchange is {limit:.0f} MW, still short of the "
               f"target")
    return _failure(exc, f"{head}: {why}", reason="unknown", **numbers)
