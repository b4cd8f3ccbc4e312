"""The paper's fault as a linear transient: how far the devices swing after the clearing.

The damping tables say nothing about how hard the controllers drive the
devices after a large disturbance; the co-simulation does, but it is far too
slow to sit inside a tuning loop. This module makes the fault a linear
initial-value problem that is cheap to evaluate for any set of controllers:

1. the plant FMU runs the paper's fault open loop (Co-Simulation through
   fmpy, the fault and the circuit opening scheduled inside the FMU by its
   ``sched.*`` parameters) to the clearing time ``t_c``;
2. the FMU's states at ``t_c`` minus the post-fault equilibrium, in the
   relative-angle coordinates of the post-fault linear model, are the
   initial deviation ``dz`` (the controllers start at rest: they act for
   80 ms of the fault only);
3. with the controllers' loops closed on that linear model, the response
   ``z(t) = exp(A_cl t) z(0)`` over ``horizon`` seconds gives every device
   output (``csc.kc``, ``svc.B``, ``cps.phi``) and every supplementary
   command ``u = C_k x_k + D_k y``; :func:`limit_violation` compares them
   with the device limits (less a margin) and the command limits.

Measured on the committed design before this stage existed: the linear
prediction put the SVC command above its 0.1 pu limit for 3.1 s and the
CSC's kc down to 0.17 (limit 0.2); the nonlinear fault run saturated the SVC
command from 1.0 to 6.4 s and kc at its limit for about 1 s.

The linear model does not know the limits themselves (it is the unlimited
loop), so a prediction beyond a limit is a warning that the real device
would saturate, not the size of the saturated swing.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from interarea.errors import UserError

from .case import DEVICE_OUTPUTS
from .closedloop import close_loops
from .linearize import relative_state

#: The paper's fault (Sec. VI): three-phase at bus 1 for 80 ms from 1 s, circuit 1 of 1-2 opened.
PAPER_FAULT = {"bus": 1, "start": 1.0, "duration": 0.08, "line": "line_1_2_1", "outage": "1-2:1"}


@dataclass
class FaultTransient:
    """A post-fault linear model and the deviation it starts from.

    Attributes
    ----------
    name : str
    lin : LinearModel
        The post-fault plant (relative angles) with the controllers' signals
        and :data:`~interarea.design.case.DEVICE_OUTPUTS` among its outputs.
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


def clearing_state(fmu_path, names: list[str], fault: dict = PAPER_FAULT) -> np.ndarray:
    """FMU variables ``names`` at the fault's clearing, open loop (fmpy, Co-Simulation)."""
    from fmpy import simulate_fmu

    t_c = fault["start"] + fault["duration"]
    res = simulate_fmu(str(fmu_path), fmi_type="CoSimulation", stop_time=t_c, output_interval=0.01,
                       start_values={"sched.fault_bus": fault["bus"], "sched.fault_start": fault["start"],
                                     "sched.fault_duration": fault["duration"], "sched.trip_line": fault["line"],
                                     "sched.trip_time": t_c},
                       output=names)
    if abs(float(res["time"][-1]) - t_c) > 1e-9:
        raise UserError(f"the fault simulation ended at {float(res['time'][-1]):.6g} s, not at the clearing {t_c:g} s")
    return np.array([float(res[n][-1]) for n in names])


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
        The induction motor is in the case (:func:`~interarea.design.linearize.relative_state`
        does not map its EMF), or the simulation failed.
    """
    from interarea.plant_fmu.builder import build_fmu

    from .analysis import linear_plant, post_fault_point
    from .report import output_limits

    say = progress or (lambda m: None)
    post = post_fault_point(op, fault["outage"])
    lin = linear_plant(post, list(dict.fromkeys(list(signals) + list(DEVICE_OUTPUTS))))
    say(f"fault transient: bus {fault['bus']} for {fault['duration'] * 1e3:g} ms, {fault['line']} opened; "
        f"post-fault model {lin.n_states} states")
    with tempfile.TemporaryDirectory(prefix="interarea-fault-") as tmp:
        fmu = build_fmu(op, Path(tmp) / "plant.fmu")
        z = relative_state(lin, lambda names: clearing_state(fmu, names, fault))
    cmd = {d: max(abs(v) for v in output_limits(op.case, d, op)) for d in ("csc", "svc", "cps")}
    return FaultTransient(name=f"fault at bus {fault['bus']}, {fault['line']} opened", lin=lin, dz=z - lin.x0,
                          output_limits=op.case.device_output_limits(), command_limits=cmd,
                          notes=[f"clearing state from the FMU at {fault['start'] + fault['duration']:g} s"])


def transient_peaks(tr: FaultTransient, controllers: dict, horizon: float = 8.0, dt: float = 0.02) -> TransientPeaks:
    """Extremes of the device outputs and commands after the clearing, loops closed.

    Parameters
    ----------
    controllers : dict
        ``device -> (signal, controller)``, controllers with A, B, C, D.
    horizon, dt : float
        Span and sampling of the response, s (exact: ``exp(A dt)`` steps).
    """
    lin = tr.lin
    cl = close_loops(lin, controllers)
    n = lin.n_states
    step = sla.expm(cl.a * dt)
    z = np.concatenate([tr.dz, np.zeros(cl.n_states - n)])
    traj = np.empty((int(round(horizon / dt)) + 1, z.size))
    traj[0] = z
    for k in range(1, traj.shape[0]):
        traj[k] = step @ traj[k - 1]
    outs = {}
    for o in DEVICE_OUTPUTS:
        j = cl.output_names.index(o)
        y = cl.y0[j] + traj @ cl.c[j]
        outs[o] = (float(y.min()), float(y.max()))
    cmds, off = {}, n
    for d, (sig, k) in controllers.items():
        nk = np.asarray(k.A).shape[0]
        y = traj[:, :n] @ lin.c[lin.output_names.index(sig)]
        u = np.asarray(k.D)[0, 0] * y
        if nk:
            u = u + traj[:, off:off + nk] @ np.asarray(k.C)[0]
        off += nk
        cmds[d] = float(np.max(np.abs(u)))
    return TransientPeaks(outputs=outs, commands=cmds)


def limit_violation(tr: FaultTransient, peaks: TransientPeaks, margin: float) -> float:
    """Sum of squared violations, each relative to its range: the device outputs against their limits
    less ``margin`` of the span, the commands against ``(1 - margin)`` of their limit. 0 = within."""
    v = 0.0
    for o, (lo, hi) in tr.output_limits.items():
        ymin, ymax = peaks.outputs[o]
        span = hi - lo
        v += (max(0.0, lo + margin * span - ymin) / span) ** 2 + (max(0.0, ymax - hi + margin * span) / span) ** 2
    for d, umax in peaks.commands.items():
        lim = tr.command_limits[d]
        v += (max(0.0, umax - (1.0 - margin) * lim) / lim) ** 2
    return v
