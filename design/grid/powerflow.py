"""Newton-Raphson power flow with the FACTS devices, tie-flow dispatch and line-flow targets.

Equations (polar form, all per unit on the system base)::

    S_i = V_i * conj(sum_k Y_ik V_k) = (P_gen,i - P_load,i) + j (Q_gen,i - Q_load,i + Q_svc,i)

solved for the angles of PV and PQ buses and the magnitudes of PQ buses by
Newton's method on sparse matrices. The Jacobian uses the complex
derivatives of S = diag(V) conj(Y V), assembled entry by entry on the
sparsity pattern of Y::

    dS/dVa = j diag(V) conj(diag(I) - Y diag(V))
    dS/dVm = diag(V) conj(Y diag(V/|V|)) + conj(diag(I)) diag(V/|V|)

The CSC and the CPS enter the admittance matrix (:mod:`.network`); the SVC
is a fixed reactive injection ``q_mvar`` at its bus. A case without them (an
imported one) is solved as its network alone. Loads are constant power
at the solved voltage: the load-model mix of the case only matters to the
dynamic model, which converts each load at the solved voltage.

Two outer problems sit on top of the NR solution, each solved by Newton's
method on a few scalar unknowns with a central-difference Jacobian (every
evaluation is one converged NR solution, about a millisecond here):

* tie-flow dispatch: one common factor on the scheduled active power of the
  case's ``[dispatch]`` generators (G1..G9) so that the NETS->NYPS
  interchange meets a target, G13 (swing) balancing;
* line-flow targets: the CSC compensation and/or the CPS angle that meet
  specified active-power flows on their own branches, within device limits.

Reactive-power limits of the generators are not enforced: the data's limits
(+-999 pu) mean none.

When NR or an outer problem fails, :mod:`.pfdiagnosis` looks for the reason
(a transfer bottleneck, voltage collapse, a dispatch that cannot reach its
target) before the error is raised; a converging solution never runs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from interarea.core.errors import ConvergenceError, UserError
from interarea.design.grid.case import Case
from interarea.design.grid.network import BranchAdmittances, DeviceSettings, build_ybus, check_connected

#: NR stops when the largest |P| or |Q| mismatch is below this (pu on 100 MVA).
NR_TOLERANCE_PU = 1e-10
NR_MAX_ITERATIONS = 30
#: Outer (dispatch / line-flow) problems stop below this flow error (pu = 1e-4 MW).
TARGET_TOLERANCE_PU = 1e-6
TARGET_MAX_ITERATIONS = 25
#: Smallest dispatch factor of the outer problem: the dispatch generators keep a positive schedule.
DISPATCH_SCALE_MIN = 1e-3
#: Central-difference steps of the outer Jacobian: dispatch factor, CSC kc (pu), CPS phi (deg).
DISPATCH_SCALE_STEP = 1e-4
KC_STEP = 1e-5
PHI_STEP_DEG = 1e-3


@dataclass
class PowerFlowResult:
    """A solved operating point.

    Attributes
    ----------
    case : Case
        The case as solved (outages and load model applied; scheduled
        generation after dispatch scaling).
    devices : DeviceSettings
        CSC kc, CPS phi and SVC Q used.
    v : ndarray of complex
        Bus voltage phasors in the order of ``case.buses`` (pu; angle rad,
        swing bus at its set angle).
    p_gen, q_gen : ndarray
        Generation per bus (pu), including the swing's and PV buses' Q.
    branch_index : ndarray of int
        Case branch index of each in-service branch row below.
    s_from, s_to : ndarray of complex
        Complex power into each in-service branch at its from / to end (pu).
    iterations : int
        NR iterations of the final solution.
    max_mismatch_pu : float
        Largest |P|/|Q| mismatch at the solution.
    dispatch_scale : float
        Common factor applied to the scheduled P of the dispatch generators.
    outer_iterations : int
        Iterations of the dispatch / line-flow target problem (0 if none).
    """

    case: Case
    devices: DeviceSettings
    v: np.ndarray
    p_gen: np.ndarray
    q_gen: np.ndarray
    branch_index: np.ndarray
    s_from: np.ndarray
    s_to: np.ndarray
    iterations: int
    max_mismatch_pu: float
    dispatch_scale: float = 1.0
    outer_iterations: int = 0
    targets: dict = field(default_factory=dict)

    # -- derived quantities ---------------------------------------------
    @property
    def vm(self) -> np.ndarray:
        return np.abs(self.v)

    @property
    def va_deg(self) -> np.ndarray:
        return np.rad2deg(np.angle(self.v))

    def branch_flow(self, from_bus: int, to_bus: int, circuit: int | None = None) -> complex:
        """Complex power (pu) leaving ``from_bus`` towards ``to_bus`` (summed over circuits if None)."""
        total = 0j
        found = False
        for k, i in enumerate(self.branch_index):
            br = self.case.branches[i]
            if circuit is not None and br.circuit != circuit:
                continue
            if (br.from_bus, br.to_bus) == (from_bus, to_bus):
                total += self.s_from[k]
                found = True
            elif (br.from_bus, br.to_bus) == (to_bus, from_bus):
                total += self.s_to[k]
                found = True
        if not found:
            raise UserError(f"no in-service branch {from_bus}-{to_bus}"
                            + (f" circuit {circuit}" if circuit is not None else ""))
        return total

    def area_flows_pu(self) -> dict[tuple[int, int], float]:
        """Active power (pu) leaving area a towards area b, measured at a's end, for each pair."""
        flows: dict[tuple[int, int], float] = {}
        for k, i in enumerate(self.branch_index):
            br = self.case.branches[i]
            af, at = self.case.area_of(br.from_bus), self.case.area_of(br.to_bus)
            if af == at:
                continue
            flows[(af, at)] = flows.get((af, at), 0.0) + self.s_from[k].real
            flows[(at, af)] = flows.get((at, af), 0.0) + self.s_to[k].real
        return flows

    def interchange_pu(self, area_from: int = 1, area_to: int = 2) -> float:
        """Active power leaving ``area_from`` towards ``area_to`` (default NETS->NYPS), pu."""
        return self.area_flows_pu().get((area_from, area_to), 0.0)

    @property
    def nets_to_nyps_mw(self) -> float:
        return self.interchange_pu(1, 2) * self.case.base_mva

    @property
    def svc_b_pu(self) -> float:
        """SVC susceptance that injects the power-flow Q at the solved voltage."""
        vm = self.vm[self.case.bus_index()[self.case.facts("svc").bus]]
        return self.devices.svc_q_mvar / self.case.base_mva / vm**2


# ---------------------------------------------------------------------------
# Newton-Raphson
# ---------------------------------------------------------------------------

def _scheduled_injections(case: Case, dev: DeviceSettings, gen_scale: float) -> np.ndarray:
    idx = case.bus_index()
    scaled = set(case.dispatch_buses)
    s = np.zeros(len(case.buses), dtype=complex)
    for i, b in enumerate(case.buses):
        pg = b.p_gen_pu * (gen_scale if b.number in scaled else 1.0)
        s[i] = complex(pg - b.p_load_pu, b.q_gen_pu - b.q_load_pu)
    if case.svc is not None:
        s[idx[case.svc.bus]] += 1j * dev.svc_q_mvar / case.base_mva
    return s


def _initial_voltages(case: Case) -> np.ndarray:
    return np.array([b.v_pu * np.exp(1j * np.deg2rad(b.angle_deg)) if b.type != "PQ"
                     else np.exp(1j * np.deg2rad(b.angle_deg)) for b in case.buses])


def newton_raphson(ybus: sp.csr_matrix, sbus: np.ndarray, v0: np.ndarray,
                   pv: np.ndarray, pq: np.ndarray,
                   tol: float = NR_TOLERANCE_PU, max_iter: int = NR_MAX_ITERATIONS
                   ) -> tuple[np.ndarray, int, float]:
    """Solve the AC power-flow equations by Newton's method (polar, sparse).

    Parameters
    ----------
    ybus : sparse matrix
        Bus admittance matrix.
    sbus : ndarray of complex
        Scheduled net injections (pu).
    v0 : ndarray of complex
        Initial voltages; magnitudes of PV and slack buses are held.
    pv, pq : ndarray of int
        Row indices of PV and PQ buses (the rest are the slack).
    tol : float
        Convergence tolerance on the largest mismatch (pu).
    max_iter : int
        Iteration limit.

    Returns
    -------
    v : ndarray of complex
    iterations : int
    max_mismatch : float

    Raises
    ------
    ConvergenceError
        When the mismatch is not below ``tol`` after ``max_iter`` iterations
        or becomes non-finite (the message says the last mismatch and count).
    """
    v = v0.astype(complex).copy()
    va = np.angle(v)
    vm = np.abs(v)
    pvpq = np.concatenate([pv, pq])
    npv, npq = len(pv), len(pq)
    nb = len(v)
    # The Jacobian is assembled entry by entry on the sparsity pattern of Y
    # (plus the diagonal), which is much cheaper than sparse matrix products:
    #   dS_i/dVa_k = j V_i (conj(I_i) delta_ik - conj(Y_ik V_k))
    #   dS_i/dVm_k = V_i conj(Y_ik V_k / |V_k|) + conj(I_i) V_i/|V_i| delta_ik
    ycoo = ybus.tocoo()
    yr, yc, yv = ycoo.row, ycoo.col, ycoo.data
    diag = np.arange(nb)
    rows_all = np.concatenate([yr, diag])
    cols_all = np.concatenate([yc, diag])
    ang_pos = np.full(nb, -1)   # column of each bus angle in the reduced system
    ang_pos[pvpq] = np.arange(npv + npq)
    mag_pos = np.full(nb, -1)   # column of each PQ magnitude
    mag_pos[pq] = npv + npq + np.arange(npq)
    p_row = ang_pos            # P equations for PV and PQ buses, same order
    q_row = mag_pos            # Q equations for PQ buses
    blocks = []
    for eq_row, var_col, part in ((p_row, ang_pos, "P_a"), (p_row, mag_pos, "P_m"),
                                  (q_row, ang_pos, "Q_a"), (q_row, mag_pos, "Q_m")):
        keep = (eq_row[rows_all] >= 0) & (var_col[cols_all] >= 0)
        blocks.append((part, keep, eq_row[rows_all[keep]], var_col[cols_all[keep]]))
    jac_rows = np.concatenate([blk[2] for blk in blocks])
    jac_cols = np.concatenate([blk[3] for blk in blocks])
    size = npv + 2 * npq

    def mismatch(v):
        mis = v * np.conj(ybus @ v) - sbus
        return np.concatenate([mis[pvpq].real, mis[pq].imag])

    f = mismatch(v)
    norm = float(np.max(np.abs(f))) if f.size else 0.0
    it = 0
    while norm > tol:
        if it >= max_iter or not math.isfinite(norm):
            raise ConvergenceError(
                f"power flow did not converge: largest mismatch {norm:.3e} pu after {it} "
                f"iterations (tolerance {tol:.0e})", iterations=it, mismatch=norm)
        it += 1
        i_bus = ybus @ v
        vn = v / np.abs(v)
        d_va = np.concatenate([-1j * v[yr] * np.conj(yv * v[yc]), 1j * v * np.conj(i_bus)])
        d_vm = np.concatenate([v[yr] * np.conj(yv * vn[yc]), np.conj(i_bus) * vn])
        vals = []
        for part, keep, _, _ in blocks:
            src = d_va if part.endswith("a") else d_vm
            vals.append(src[keep].real if part.startswith("P") else src[keep].imag)
        jac = sp.csc_matrix((np.concatenate(vals), (jac_rows, jac_cols)), shape=(size, size))
        try:
            dx = spla.spsolve(jac, -f)
        except RuntimeError as exc:  # singular Jacobian
            raise ConvergenceError(f"power flow: singular Jacobian at iteration {it} ({exc})",
                                   iterations=it, mismatch=norm) from None
        if not np.all(np.isfinite(dx)):
            raise ConvergenceError(f"power flow: singular Jacobian at iteration {it}",
                                   iterations=it, mismatch=norm)
        va[pvpq] += dx[: npv + npq]
        vm[pq] += dx[npv + npq:]
        v = vm * np.exp(1j * va)
        f = mismatch(v)
        norm = float(np.max(np.abs(f)))
    return v, it, norm


@dataclass
class PowerFlowProblem:
    """The NR equations of a case at given settings: what :func:`newton_raphson` takes.

    Attributes
    ----------
    case : Case
    devices : DeviceSettings
    gen_scale : float
        Factor on the scheduled active power of ``case.dispatch_buses``.
    ybus : sparse matrix
    branches : BranchAdmittances
    sbus : ndarray of complex
        Scheduled net injections (pu).
    pv, pq : ndarray of int
        Row indices of the PV and PQ buses.
    v_flat : ndarray of complex
        Flat start: set-point magnitudes at PV/slack buses, the case's angles.
    """

    case: Case
    devices: DeviceSettings
    gen_scale: float
    ybus: sp.csr_matrix
    branches: BranchAdmittances
    sbus: np.ndarray
    pv: np.ndarray
    pq: np.ndarray
    v_flat: np.ndarray

    @property
    def held(self) -> np.ndarray:
        """Mask of the buses whose voltage magnitude is held (PV and slack)."""
        mask = np.ones(len(self.v_flat), dtype=bool)
        mask[self.pq] = False
        return mask

    def start(self, v_init: np.ndarray | None = None) -> np.ndarray:
        """Initial voltages: the flat start, or ``v_init`` with held magnitudes at their set points."""
        if v_init is None:
            return self.v_flat
        return np.where(self.held, np.abs(self.v_flat) * np.exp(1j * np.angle(v_init)), v_init)

    def result(self, v: np.ndarray, iterations: int, max_mismatch: float) -> PowerFlowResult:
        """The :class:`PowerFlowResult` of a solution ``v`` of these equations."""
        return _result(self.case, self.devices, self.ybus, self.branches, v, iterations,
                       max_mismatch, self.gen_scale)


def power_flow_problem(case: Case, devices: DeviceSettings, gen_scale: float = 1.0) -> PowerFlowProblem:
    """Set up the power-flow equations of ``case`` (no connectivity check, no solution)."""
    ybus, ba = build_ybus(case, devices)
    sbus = _scheduled_injections(case, devices, gen_scale)
    types = np.array([b.type for b in case.buses])
    return PowerFlowProblem(case=case, devices=devices, gen_scale=gen_scale, ybus=ybus, branches=ba,
                            sbus=sbus, pv=np.flatnonzero(types == "PV"),
                            pq=np.flatnonzero(types == "PQ"), v_flat=_initial_voltages(case))


def solve_power_flow(case: Case, devices: DeviceSettings | None = None,
                     gen_scale: float = 1.0, v_init: np.ndarray | None = None,
                     diagnose: bool = True) -> PowerFlowResult:
    """Solve the AC power flow of a case at given device settings.

    Parameters
    ----------
    case : Case
        Network and schedule (outages already applied with ``with_outages``).
    devices : DeviceSettings, optional
        FACTS settings; the case's own settings by default.
    gen_scale : float
        Factor on the scheduled active power of ``case.dispatch_buses``.
    v_init : ndarray of complex, optional
        Warm start (PV/slack magnitudes are reset to their set points).
    diagnose : bool
        On failure, run :func:`~.pfdiagnosis.diagnose_power_flow` (a few
        tenths of a second) so that the error says why; False gives the bare
        NR error at once (for callers that retry, e.g. a line search).

    Returns
    -------
    PowerFlowResult

    Raises
    ------
    UserError
        If the network is islanded; ConvergenceError if NR does not converge
        (with ``diagnose``, a :class:`~.pfdiagnosis.PowerFlowFailure` whose
        message gives the likely cause).
    """
    check_connected(case)
    dev = devices or DeviceSettings.from_case(case)
    prob = power_flow_problem(case, dev, gen_scale)
    try:
        v, it, norm = newton_raphson(prob.ybus, prob.sbus, prob.start(v_init), prob.pv, prob.pq)
    except ConvergenceError as exc:
        if not diagnose:
            raise
        # Imported here: the diagnosis is only needed once something failed.
        from interarea.design.grid.pfdiagnosis import diagnose_power_flow  # imports this module: not at the top
        raise diagnose_power_flow(prob, exc) from exc
    return prob.result(v, it, norm)


def _result(case: Case, dev: DeviceSettings, ybus, ba: BranchAdmittances, v, it, norm,
            gen_scale) -> PowerFlowResult:
    s_calc = v * np.conj(ybus @ v)
    scaled = set(case.dispatch_buses)
    idx = case.bus_index()
    p_load = np.array([b.p_load_pu for b in case.buses])
    q_load = np.array([b.q_load_pu for b in case.buses])
    q_svc = np.zeros(len(case.buses))
    if case.svc is not None:
        q_svc[idx[case.svc.bus]] = dev.svc_q_mvar / case.base_mva
    p_gen = s_calc.real + p_load
    q_gen = s_calc.imag + q_load - q_svc
    # Report the scheduled values exactly where they were held (PQ buses' P, Q
    # and PV buses' P), the computed ones elsewhere.
    for i, b in enumerate(case.buses):
        sched_p = b.p_gen_pu * (gen_scale if b.number in scaled else 1.0)
        if b.type != "slack":
            p_gen[i] = sched_p
        if b.type == "PQ":
            q_gen[i] = b.q_gen_pu
    vf, vt = v[ba.f], v[ba.t]
    s_from = vf * np.conj(ba.yff * vf + ba.yft * vt)
    s_to = vt * np.conj(ba.ytf * vf + ba.ytt * vt)
    return PowerFlowResult(case=case, devices=dev, v=v, p_gen=p_gen, q_gen=q_gen,
                           branch_index=ba.index, s_from=s_from, s_to=s_to,
                           iterations=it, max_mismatch_pu=norm, dispatch_scale=gen_scale)


# ---------------------------------------------------------------------------
# Outer problems: tie-flow dispatch and line-flow targets
# ---------------------------------------------------------------------------

@dataclass
class FlowTargets:
    """Targets for :func:`solve_operating_point` (MW; None = not imposed).

    Attributes
    ----------
    tie_flow_mw : float, optional
        NETS->NYPS interchange, reached by scaling G1..G9.
    csc_flow_mw : float, optional
        Active power on the CSC branch at its from end, reached by kc.
    cps_flow_mw : float, optional
        Active power on the CPS branch at its from end, reached by phi.
    """

    tie_flow_mw: float | None = None
    csc_flow_mw: float | None = None
    cps_flow_mw: float | None = None

    def any(self) -> bool:
        return any(x is not None for x in (self.tie_flow_mw, self.csc_flow_mw, self.cps_flow_mw))


def _check_finite(name: str, value: float | None) -> None:
    if value is not None and not math.isfinite(value):
        raise UserError(f"{name} = {value} is not a finite number")


def solve_operating_point(case: Case, targets: FlowTargets | None = None,
                          progress=None) -> PowerFlowResult:
    """Power flow with optional tie-flow dispatch and line-flow targets.

    Without targets this is :func:`solve_power_flow` with the scheduled
    generation and the case's device settings. With targets, the unknowns
    (dispatch factor, kc, phi; only those whose target is given) are found by
    Newton's method with a central-difference Jacobian, each evaluation a
    converged NR solution; the loop stops when every target is met within
    ``TARGET_TOLERANCE_PU`` (1e-4 MW).

    Parameters
    ----------
    case : Case
    targets : FlowTargets, optional
    progress : callable, optional
        Called as ``progress(iteration, max_error_mw)`` after each outer step.

    Returns
    -------
    PowerFlowResult
        With ``dispatch_scale``, ``outer_iterations`` and ``targets`` set.

    Raises
    ------
    UserError
        When a target is out of reach within the device limits (the message
        gives the reachable range) or the flow does not respond to the device.
    ConvergenceError
        When the outer Newton loop or an inner NR solution does not converge:
        a :class:`~.pfdiagnosis.PowerFlowFailure` whose message gives the
        likely cause (:func:`~.pfdiagnosis.diagnose_targets`), then the last
        mismatch and the iteration count.
    """
    targets = targets or FlowTargets()
    for name in ("tie_flow_mw", "csc_flow_mw", "cps_flow_mw"):
        _check_finite(name, getattr(targets, name))
    base = DeviceSettings.from_case(case)
    if not targets.any():
        return solve_power_flow(case, base)
    track = OuterTrack()
    try:
        return _solve_targets(case, targets, base, progress, track)
    except ConvergenceError as exc:
        if getattr(exc, "reason", None) is not None:  # already diagnosed
            raise
        from interarea.design.grid.pfdiagnosis import diagnose_targets  # imports this module: not at the top
        raise diagnose_targets(case, targets, track, exc) from exc


@dataclass
class OuterTrack:
    """Where the outer (dispatch / line-flow) iteration got to, for the diagnosis of a failure.

    Attributes
    ----------
    first : PowerFlowResult, optional
        The solution at the starting point (scheduled dispatch, case devices).
    last : PowerFlowResult, optional
        The last accepted iterate.
    trying : tuple, optional
        ``(devices, gen_scale)`` of the last NR solution attempted.
    """

    first: PowerFlowResult | None = None
    last: PowerFlowResult | None = None
    trying: tuple | None = None


@dataclass(frozen=True)
class OuterUnknown:
    """One unknown of the outer problem and the flow target it meets.

    Attributes
    ----------
    name : str
        ``"scale"`` (the dispatch factor, for the tie flow), ``"kc"`` (the CSC, for the flow on its
        branch) or ``"phi"`` (the CPS angle in degrees, for the flow on its branch).
    start : float
        Its value at the start: 1, or the case's device setting.
    lower, upper : float
        Its admissible range: the device's limits, a positive dispatch factor.
    step : float
        The central-difference step of the Jacobian.
    goal_pu : float
        The flow it is to meet, pu.
    """

    name: str
    start: float
    lower: float
    upper: float
    step: float
    goal_pu: float

    def flow_pu(self, case: Case, res: PowerFlowResult) -> float:
        """The flow this unknown meets, in ``res``: the NETS->NYPS interchange, or the device
        branch's active power at its from end (pu)."""
        if self.name == "scale":
            return res.interchange_pu(1, 2)
        return _device_branch_flow_pu(case, self.name, res)


def _device_branch_flow_pu(case: Case, device: str, res: PowerFlowResult) -> float:
    """Active power on the CSC (``"kc"``) or CPS (``"phi"``) branch at its from end, pu."""
    d = case.facts("csc" if device == "kc" else "cps")
    return res.branch_flow(d.from_bus, d.to_bus, d.circuit).real


def _outer_unknowns(case: Case, targets: FlowTargets, base: DeviceSettings) -> list[OuterUnknown]:
    """The unknowns of the targets given, in the order dispatch factor, kc, phi."""
    mva = case.base_mva
    unknowns = []
    if targets.tie_flow_mw is not None:
        if not case.dispatch_buses:
            raise UserError("--tie-flow needs [dispatch] scaled_generator_buses in the case")
        unknowns.append(OuterUnknown("scale", 1.0, DISPATCH_SCALE_MIN, np.inf, DISPATCH_SCALE_STEP,
                                     targets.tie_flow_mw / mva))
    if targets.csc_flow_mw is not None:
        case.facts("csc")  # a CSC flow target needs the device
        unknowns.append(OuterUnknown("kc", base.kc, case.csc.kc_min, case.csc.kc_max, KC_STEP,
                                     targets.csc_flow_mw / mva))
    if targets.cps_flow_mw is not None:
        case.facts("cps")  # a CPS flow target needs the device
        unknowns.append(OuterUnknown("phi", base.phi_deg, case.cps.phi_min_deg, case.cps.phi_max_deg,
                                     PHI_STEP_DEG, targets.cps_flow_mw / mva))
    return unknowns


class _OuterProblem:
    """The outer equations ``flows(x) = goal`` over the unknowns ``x``, each evaluation a converged
    NR solution; every solution attempted is recorded in ``track``."""

    def __init__(self, case: Case, base: DeviceSettings, unknowns: list[OuterUnknown], track: OuterTrack):
        self.case, self.base, self.unknowns, self.track = case, base, unknowns, track
        self.names = [u.name for u in unknowns]
        self.start = np.array([u.start for u in unknowns])
        self.steps = np.array([u.step for u in unknowns])
        self.lower = np.array([u.lower for u in unknowns])
        self.upper = np.array([u.upper for u in unknowns])
        self.goal = np.array([u.goal_pu for u in unknowns])

    def values(self, x: np.ndarray) -> dict:
        """``{name: value}`` of ``x``."""
        return dict(zip(self.names, x))

    def solve_at(self, x: np.ndarray, v_init=None) -> PowerFlowResult:
        """The power flow at ``x`` (warm-started from ``v_init``)."""
        base, vals = self.base, self.values(x)
        dev = replace(base, kc=vals.get("kc", base.kc), phi_deg=vals.get("phi", base.phi_deg))
        if dev.kc >= 0.999:
            raise UserError(f"CSC compensation kc = {dev.kc:.3f} would cancel the line reactance")
        self.track.trying = (dev, vals.get("scale", 1.0))
        # No diagnosis here: the line search retries failed steps, and
        # solve_operating_point diagnoses the failure that ends the loop.
        return solve_power_flow(self.case, dev, gen_scale=vals.get("scale", 1.0), v_init=v_init,
                                diagnose=False)

    def flows(self, res: PowerFlowResult) -> np.ndarray:
        """Each target's flow in ``res``, pu."""
        return np.array([u.flow_pu(self.case, res) for u in self.unknowns])

    def errors(self, res: PowerFlowResult) -> np.ndarray:
        """Each target's flow in ``res`` minus its goal, pu."""
        return self.flows(res) - self.goal

    def jacobian(self, x: np.ndarray, res: PowerFlowResult) -> np.ndarray:
        """d flows / d x by central differences, warm-started from ``res``."""
        jac = np.empty((len(x), len(x)))
        for j in range(len(x)):
            dx = np.zeros(len(x))
            dx[j] = self.steps[j]
            jac[:, j] = (self.flows(self.solve_at(x + dx, res.v))
                         - self.flows(self.solve_at(x - dx, res.v))) / (2 * self.steps[j])
        return jac

    def blocked(self, x: np.ndarray, delta: np.ndarray) -> list[str]:
        """The unknowns already at a bound that the Newton step ``delta`` pushes further out."""
        return [name for name, xi, d, lo, hi in zip(self.names, x, delta, self.lower, self.upper)
                if (xi <= lo + 1e-12 and d < 0) or (xi >= hi - 1e-12 and d > 0)]

    def damped_step(self, x: np.ndarray, delta: np.ndarray, res: PowerFlowResult, err: np.ndarray,
                    it: int) -> tuple[np.ndarray, PowerFlowResult, np.ndarray]:
        """The projected, damped Newton step from ``x``: ``(x, its solution, its errors)``.

        The step is clipped into the box of admissible values and halved until the largest error
        falls (or the step is below 0.3 of Newton's); ConvergenceError when it falls below 1e-3.
        """
        lam = 1.0
        while True:
            trial = np.clip(x + lam * delta, self.lower, self.upper)
            try:
                res_trial = self.solve_at(trial, res.v)
                err_trial = self.errors(res_trial)
                if np.max(np.abs(err_trial)) < np.max(np.abs(err)) or lam < 0.3:
                    return trial, res_trial, err_trial
            except ConvergenceError:
                pass
            lam *= 0.5
            if lam < 1e-3:
                raise ConvergenceError(
                    f"flow targets: no converging step after {it} iterations, largest error "
                    f"{np.max(np.abs(err)) * self.case.base_mva:.4g} MW, last NR mismatch "
                    f"{res.max_mismatch_pu:.1e} pu", iterations=it, mismatch=float(np.max(np.abs(err))))


def _solve_targets(case: Case, targets: FlowTargets, base: DeviceSettings, progress,
                   track: OuterTrack) -> PowerFlowResult:
    """The outer Newton loop of :func:`solve_operating_point`, recording its progress in ``track``."""
    mva = case.base_mva
    problem = _OuterProblem(case, base, _outer_unknowns(case, targets, base), track)
    x = problem.start
    res = problem.solve_at(x)
    track.first = track.last = res
    err = problem.errors(res)
    it = 0
    while np.max(np.abs(err)) > TARGET_TOLERANCE_PU:
        if it >= TARGET_MAX_ITERATIONS:
            raise ConvergenceError(
                f"flow targets not met after {it} iterations: largest error "
                f"{np.max(np.abs(err)) * mva:.4g} MW, last NR mismatch {res.max_mismatch_pu:.1e} pu",
                iterations=it, mismatch=float(np.max(np.abs(err))))
        it += 1
        jac = problem.jacobian(x, res)
        _check_sensitivity(case, problem.names, jac)
        delta = np.linalg.solve(jac, -err)
        # A step that the limits block entirely means the target is out of reach.
        blocked = problem.blocked(x, delta)
        if blocked:
            _raise_out_of_reach(case, blocked, targets, base, problem.values(x))
        x, res, err = problem.damped_step(x, delta, res, err, it)
        track.last = res
        if progress is not None:
            progress(it, float(np.max(np.abs(err))) * mva)
    res.outer_iterations = it
    res.targets = {k: getattr(targets, k) for k in ("tie_flow_mw", "csc_flow_mw", "cps_flow_mw")
                   if getattr(targets, k) is not None}
    return res


def _check_sensitivity(case: Case, unknowns: list[str], jac: np.ndarray) -> None:
    """A device whose own-branch flow does not respond to it cannot meet a target."""
    for j, u in enumerate(unknowns):
        col = np.abs(jac[:, j]) * case.base_mva
        if u == "phi" and col[j] < 1e-6:
            raise UserError(
                f"the flow on the CPS branch {case.cps.from_bus}-{case.cps.to_bus} does not respond "
                f"to the phase-shift angle (|dP/dphi| = {col[j]:.1e} MW/deg): the branch is the only "
                f"path of its far-end bus, so its flow is set by that bus's injection; no CPS "
                f"flow target can be met here")
        if u == "kc" and col[j] < 1e-6:
            raise UserError(f"the flow on the CSC branch {case.csc.from_bus}-{case.csc.to_bus} does "
                            f"not respond to kc (|dP/dkc| = {col[j]:.1e} MW per unit kc)")


def _raise_out_of_reach(case: Case, blocked: list[str], targets: FlowTargets,
                       base: DeviceSettings, vals: dict) -> None:
    """Raise the error for a target that the device limits (or a dispatch floor) block."""
    scale = vals.get("scale", 1.0)
    if "kc" in blocked:
        dev = replace(base, phi_deg=vals.get("phi", base.phi_deg))
        lo = _flow_at(case, replace(dev, kc=case.csc.kc_min), "kc", scale)
        hi = _flow_at(case, replace(dev, kc=case.csc.kc_max), "kc", scale)
        raise UserError(
            f"CSC flow target {targets.csc_flow_mw:g} MW on {case.csc.from_bus}-{case.csc.to_bus} "
            f"(at bus {case.csc.from_bus}) is out of reach within kc limits [{case.csc.kc_min:g}, "
            f"{case.csc.kc_max:g}]: reachable {min(lo, hi):.1f} to {max(lo, hi):.1f} MW here")
    if "phi" in blocked:
        dev = replace(base, kc=vals.get("kc", base.kc))
        lo = _flow_at(case, replace(dev, phi_deg=case.cps.phi_min_deg), "phi", scale)
        hi = _flow_at(case, replace(dev, phi_deg=case.cps.phi_max_deg), "phi", scale)
        raise UserError(
            f"CPS flow target {targets.cps_flow_mw:g} MW on {case.cps.from_bus}-{case.cps.to_bus} is "
            f"out of reach within phi limits [{case.cps.phi_min_deg:g}, {case.cps.phi_max_deg:g}] deg: "
            f"reachable {min(lo, hi):.1f} to {max(lo, hi):.1f} MW here")
    raise UserError(f"tie-flow target {targets.tie_flow_mw:g} MW would need a non-positive "
                    f"dispatch factor on G1..G9")


def _flow_at(case: Case, dev: DeviceSettings, which: str, gen_scale: float = 1.0) -> float:
    """The flow on the CSC (``which="kc"``) or CPS (``"phi"``) branch at ``dev``, MW."""
    res = solve_power_flow(case, dev, gen_scale=gen_scale, diagnose=False)
    return _device_branch_flow_pu(case, which, res) * case.base_mva
