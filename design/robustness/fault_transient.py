"""The paper's fault as a linear transient: how far the devices swing after the clearing.

The damping tables say nothing about how hard the controllers drive the
devices after a large disturbance; the co-simulation does, but it is far too
slow to sit inside a tuning loop. This module makes the fault a linear
initial-value problem that is cheap to evaluate for any set of controllers:

1. the plant FMU runs the paper's fault open loop (Co-Simulation through
   :class:`~interarea.plant_fmu.instance.FmuInstance`, the fault and the
   circuit opening scheduled inside the FMU by its ``sched.*`` parameters)
   to the clearing time ``t_c``;
2. the FMU's states at ``t_c`` minus the post-fault equilibrium, in the
   relative-angle coordinates of the post-fault linear model, are the
   initial deviation ``dz`` (the controllers start at rest: they act for
   80 ms of the fault only);
3. with the controllers' loops closed on that linear model, the response
   ``z(t) = exp(A_cl t) z(0)`` over ``horizon`` seconds gives every device
   output (``csc.kc``, ``svc.B``, ``cps.phi``) and every supplementary
   command ``u = C_k x_k + D_k y``; :func:`limit_violation` compares them
   with the device limits (less a margin) and the command limits;
4. over the length of the co-simulated record after the clearing, the
   response of the tie 8-9 power and of the relative angles of G1, G14, G15
   and G16 (:data:`SETTLING_SIGNALS`) gives their 2 % settling by the rule
   the demo applies to the recordings (:func:`interarea.core.metrics.settling_after`
   with the trend removed: the oscillation, its trend below 0.15 Hz removed,
   within 2 % of its largest deviation);
   the report gives them beside the tail left after ``settle_by`` seconds.

Why the retuning needs it, and how well the linear prediction matched the
nonlinear fault run before and after: docs/design.md, decisions D11 and
D14 (what was measured on the committed designs of those stops).

The linear model does not know the limits themselves (it is the unlimited
loop), so a prediction beyond a limit is a warning that the real device
would saturate, not the size of the saturated swing.
"""

# control: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from interarea.core.errors import UserError
from interarea.core.metrics import settling_after
from interarea.design.grid.case import DEVICE_OUTPUTS, SETTLING_SIGNALS
from interarea.design.grid.opspec import post_fault_point
from interarea.design.linear.closedloop import close_loops
from interarea.design.linear.linearize import relative_state
from interarea.design.linear.plant import linear_plant
from interarea.design.linear.reduction import balanced_truncation
from interarea.plant_fmu.builder import build_fmu
from interarea.plant_fmu.instance import FmuInstance

#: The paper's fault (Sec. VI): three-phase at bus 1 for 80 ms from 1 s, circuit 1 of 1-2 opened.
PAPER_FAULT = {"bus": 1, "start": 1.0, "duration": 0.08, "line": "line_1_2_1", "outage": "1-2:1"}
#: The paper's nonlinear run lasts 30 s (Sec. VI; the bridge's scenario paper_fault.yaml too), so
#: the record after the clearing is this long (s).
SETTLING_RECORD_S = 30.0 - (PAPER_FAULT["start"] + PAPER_FAULT["duration"])
#: Communication step of the open-loop run from t = 0 to the clearing, s.
CLEARING_STEP = 0.01


@dataclass
class FaultTransient:
    """A post-fault linear model and the deviation it starts from.

    Attributes
    ----------
    name : str
    lin : LinearModel
        The post-fault plant (relative angles) with the controllers' signals
        and :data:`~interarea.design.grid.case.DEVICE_OUTPUTS` among its outputs.
    dz : ndarray
        State deviation at the clearing from ``lin``'s equilibrium.
    output_limits : dict
        ``output -> (min, max)``, absolute (device limits).
    command_limits : dict
        ``device -> max |u|`` of the supplementary command.
    notes : list of str
    """

    name: str
    lin: object
    dz: np.ndarray
    output_limits: dict
    command_limits: dict
    notes: list = field(default_factory=list)


@dataclass
class TransientPeaks:
    """Extremes of the linear post-fault response over the horizon."""

    outputs: dict        # output -> (min, max), absolute
    commands: dict       # device -> max |u|
    #: signal -> (settling time after the clearing or None, largest |oscillation| after
    #: ``settle_by`` as a fraction of its peak); empty when not asked for.
    settling: dict = field(default_factory=dict)


def clearing_state(fmu_path, names: list[str], fault: dict = PAPER_FAULT) -> np.ndarray:
    """FMU variables ``names`` at the fault's clearing, open loop (Co-Simulation).

    The fault and the circuit opening are scheduled inside the FMU by its ``sched.*``
    parameters; the run steps on the grid ``k * CLEARING_STEP`` (the last step shortened to
    land on the clearing), the grid of fmpy's ``simulate_fmu`` at that output interval.
    """
    t_c = fault["start"] + fault["duration"]
    start = {"sched.fault_bus": fault["bus"], "sched.fault_start": fault["start"],
             "sched.fault_duration": fault["duration"], "sched.trip_line": fault["line"], "sched.trip_time": t_c}
    with FmuInstance(fmu_path, "cs", "fault-transient") as inst:
        inst.initialize(start)
        t, k = 0.0, 0
        while not (t > t_c or math.isclose(t, t_c)):
            nxt = (k + 1) * CLEARING_STEP
            if nxt > t_c and not math.isclose(nxt, t_c):
                nxt = t_c
            inst.do_step(t, nxt - t)
            t, k = nxt, k + 1
        if abs(t - t_c) > 1e-9:
            raise UserError(f"the fault simulation ended at {t:.6g} s, not at the clearing {t_c:g} s")
        return inst.get(names)


def paper_fault_transient(op, signals, fault: dict = PAPER_FAULT, progress=None) -> FaultTransient:
    """The paper's fault at operating point ``op`` as a :class:`FaultTransient`.

    Parameters
    ----------
    op : PowerFlowResult
        The pre-fault operating point.
    signals : list of str
        The controllers' input signals (outputs of the linear model).

    Raises
    ------
    UserError
        The induction motor is in the case (:func:`~interarea.design.linear.linearize.relative_state`
        does not map its EMF), or the simulation failed.
    """
    say = progress or (lambda m: None)
    post = post_fault_point(op, [fault["outage"]])
    extra = [n for n in SETTLING_SIGNALS if not _is_angle(n)]
    lin = linear_plant(post, list(dict.fromkeys(list(signals) + list(DEVICE_OUTPUTS) + extra)))
    say(f"fault transient: bus {fault['bus']} for {fault['duration'] * 1e3:g} ms, {fault['line']} opened; "
        f"post-fault model {lin.n_states} states")
    with tempfile.TemporaryDirectory(prefix="interarea-fault-") as tmp:
        fmu = build_fmu(op, Path(tmp) / "plant.fmu")
        z = relative_state(lin, lambda names: clearing_state(fmu, names, fault))
    cmd = {d: max(abs(v) for v in op.case.supplementary_limits(d, op.devices)) for d in ("csc", "svc", "cps")}
    return FaultTransient(name=f"fault at bus {fault['bus']}, {fault['line']} opened", lin=lin, dz=z - lin.x0,
                          output_limits=op.case.device_output_limits(), command_limits=cmd,
                          notes=[f"clearing state from the FMU at {fault['start'] + fault['duration']:g} s"])


def _is_angle(name: str) -> bool:
    return name.startswith("G") and name.endswith(".delta")


def _angle_state(lin, name: str) -> int | None:
    """Index of the state ``G<k>.delta_rel_G<ref>`` of the relative-angle model for ``G<k>.delta``."""
    if not _is_angle(name):
        return None
    hits = [i for i, s in enumerate(lin.state_names) if s.startswith(name + "_rel_")]
    return hits[0] if len(hits) == 1 else None


def settling_signals(lin) -> list[str]:
    """The :data:`SETTLING_SIGNALS` that ``lin`` has as an output or a relative angle."""
    return [n for n in SETTLING_SIGNALS if n in lin.output_names or _angle_state(lin, n) is not None]


def signal_row(lin, name: str) -> tuple[np.ndarray, np.ndarray, float]:
    """``(c, d, y0)`` with ``signal = y0 + c dz + d du`` on ``lin``: an output, or a relative angle
    ``G<k>.delta`` (a state of the relative-angle model: a unit row, no feedthrough)."""
    if name in lin.output_names:
        j = lin.output_names.index(name)
        return lin.c[j], lin.d[j], float(lin.y0[j])
    i = _angle_state(lin, name)
    if i is None:
        raise UserError(f"the fault transient's model has no output or relative angle '{name}'")
    row = np.zeros(lin.n_states)
    row[i] = 1.0
    return row, np.zeros(lin.b.shape[1]), float(lin.x0[i])


def reduced_transient(tr: FaultTransient, order: int, signals=()) -> tuple[FaultTransient, float]:
    """``tr`` on a balanced truncation of its model, for a search that evaluates it thousands of times.

    The initial-value response is the impulse response of an input column ``dz``
    (``x(0+) = dz``), so the model reduced is ``(A, [B_u, dz], C)``, from the three
    supplementary inputs and that column to ``signals`` (the loops' inputs), the device outputs
    and :func:`settling_signals` (relative angles as outputs). The reduced transient starts
    from ``B_r[:, -1]``. Modes with Re >= -1e-3 (the common-speed mode) are kept exactly.

    Returns
    -------
    (FaultTransient, float)
        The reduced transient and the truncation's bound on ``||G - Gr||_inf``.
    """

    import control as ct


    lin = tr.lin
    if order <= 0 or order >= lin.n_states:
        return tr, 0.0
    names = list(dict.fromkeys(list(signals) + list(DEVICE_OUTPUTS) + settling_signals(lin)))
    rows = [signal_row(lin, n) for n in names]
    c, d_u, y0 = np.vstack([r[0] for r in rows]), np.vstack([r[1] for r in rows]), np.array([r[2] for r in rows])
    # dz at its own size: scaled to a unit column it weighs less in the balancing than the
    # inputs and the device ranges come out less accurate (docs/design.md, decision D13)
    b = np.hstack([lin.b, tr.dz[:, None]])
    red = balanced_truncation(ct.ss(lin.a, b, c, np.hstack([d_u, np.zeros((len(names), 1))])), order,
                              method="truncate", stability_margin=1e-3)
    r = red.sys
    ar, br, cr, dr = (np.asarray(m) for m in (r.A, r.B, r.C, r.D))
    n = ar.shape[0]
    small = replace(lin, a=ar, b=br[:, :-1], c=cr, d=dr[:, :-1], output_names=names, y0=y0,
                    state_names=[f"balanced.x{i + 1}" for i in range(n)], x0=np.zeros(n),
                    notes=lin.notes + [f"balanced truncation to {n} states for the search "
                                       f"(error bound {red.error_bound:.3g})"])
    return replace(tr, lin=small, dz=br[:, -1]), red.error_bound


def transient_peaks(tr: FaultTransient, controllers: dict, horizon: float = 8.0, dt: float = 0.02,
                    settle_by: float | None = None, record: float = SETTLING_RECORD_S) -> TransientPeaks:
    """Extremes of the device outputs and commands after the clearing, loops closed.

    Parameters
    ----------
    controllers : dict
        ``device -> (signal, controller)``, controllers with A, B, C, D.
    horizon, dt : float
        Span of the extremes and sampling of the response, s (exact: ``exp(A dt)`` steps).
    settle_by : float, optional
        If given, also the settling of :func:`settling_signals` over ``record``
        seconds (``TransientPeaks.settling``), with the tail measured from ``settle_by``.
    """
    lin = tr.lin
    cl = close_loops(lin, controllers)
    n = lin.n_states
    step = sla.expm(cl.a * dt)
    z = np.concatenate([tr.dz, np.zeros(cl.n_states - n)])
    n_peak = int(round(horizon / dt)) + 1
    n_all = max(n_peak, int(round(record / dt)) + 1) if settle_by is not None else n_peak
    traj = np.empty((n_all, z.size))
    traj[0] = z
    for k in range(1, n_all):
        traj[k] = step @ traj[k - 1]
    head = traj[:n_peak]
    outs = {}
    for o in DEVICE_OUTPUTS:
        j = cl.output_names.index(o)
        y = cl.y0[j] + head @ cl.c[j]
        outs[o] = (float(y.min()), float(y.max()))
    cmds, off = {}, n
    for d, (sig, k) in controllers.items():
        nk = np.asarray(k.A).shape[0]
        y = head[:, :n] @ lin.c[lin.output_names.index(sig)]
        u = np.asarray(k.D)[0, 0] * y
        if nk:
            u = u + head[:, off:off + nk] @ np.asarray(k.C)[0]
        off += nk
        cmds[d] = float(np.max(np.abs(u)))
    settling = {}
    if settle_by is not None:
        t = np.arange(n_all) * dt   # from the clearing
        for name in settling_signals(lin):
            st = settling_after(t, traj[:, :n] @ signal_row(lin, name)[0], 0.0, trend_removed=True)
            settling[name] = (st.after_s, st.tail_fraction(settle_by))
    return TransientPeaks(outputs=outs, commands=cmds, settling=settling)


def squared_excess(excess: float) -> float:
    """``max(0, excess)²``: the hinge penalty of the search objectives (here and in the retuning).

    The square is a product: past the float range it is inf (a diverging response of an unstable
    candidate), where ``** 2`` of a Python float raises OverflowError; the value is the same otherwise.
    """
    h = max(0.0, excess)
    return h * h


def limit_violation(tr: FaultTransient, peaks: TransientPeaks, margin: float) -> float:
    """Sum of squared violations, each relative to its range: the device outputs against their limits
    less ``margin`` of the span, the commands against ``(1 - margin)`` of their limit. 0 = within."""
    v = 0.0
    for o, (lo, hi) in tr.output_limits.items():
        ymin, ymax = peaks.outputs[o]
        span = hi - lo
        v += squared_excess((lo + margin * span - ymin) / span) + squared_excess((ymax - hi + margin * span) / span)
    for d, umax in peaks.commands.items():
        lim = tr.command_limits[d]
        v += squared_excess((umax - (1.0 - margin) * lim) / lim)
    return v
