"""Closing damping-controller loops around the linear plant model.

A decentralized controller ``K_d`` of device d measures one plant output
``y_s`` and adds its output to the device's supplementary input, positive
feedback as in the paper (``S = (1 - G K)^-1``, ``u_d = u_ext,d + K_d y_s``;
the sign convention of :mod:`.mixsens`)::

    plant       x'  = A x + B u,            y   = C x + D u
    controller  xk' = Ak xk + Bk y_s,       u_k = Ck xk + Dk y_s
    loop        u   = u_ext + e_d u_k       (e_d: the device's input column)

With ``y_s = c_s x + d_s u`` the algebraic loop ``u_k = Ck xk + Dk (c_s x +
d_s (u_ext + e_d u_k))`` is solved exactly (``alpha = 1 / (1 - Dk d_s e_d)``).
The closed loop keeps the plant's inputs (now external additions to the
supplementary signals) and outputs, and appends the controller's states,
named ``K_<device>.x<i>``; the plant's state names (and so its speed and
angle states) are unchanged.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from interarea.core.errors import UserError
from interarea.design.linear.linearize import LinearModel


def close_loop(lin: LinearModel, device_input: str, signal: str, k_ss, name: str) -> LinearModel:
    """Close one SISO controller loop around a (possibly already closed) linear model.

    Parameters
    ----------
    lin : LinearModel
    device_input : str
        The input it drives, e.g. ``csc.u_ss``.
    signal : str
        The output it measures, e.g. ``line_50_51.P``.
    k_ss : control.StateSpace (SISO)
        The controller, continuous time.
    name : str
        Prefix of the controller's state names (``K_csc`` ...).

    Returns
    -------
    LinearModel
        The closed loop, with ``lin``'s inputs and outputs.
    """
    if device_input not in lin.input_names:
        raise UserError(f"the linear model has no input '{device_input}'")
    if signal not in lin.output_names:
        raise UserError(f"the linear model has no output '{signal}'")
    ak, bk, ck, dk = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (k_ss.A, k_ss.B, k_ss.C, k_ss.D))
    if dk.shape != (1, 1):
        raise UserError(f"controller {name} must be SISO, got D of shape {dk.shape}")
    nk = ak.shape[0] if ak.size else 0
    if nk == 0:
        ak, bk, ck = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0))
    j = lin.input_names.index(device_input)
    s = lin.output_names.index(signal)
    a, b, c, d = lin.a, lin.b, lin.c, lin.d
    m = b.shape[1]
    e = np.zeros((m, 1))
    e[j, 0] = 1.0
    c_s, d_s = c[[s], :], d[[s], :]          # (1, n), (1, m)
    loop = 1.0 - (dk @ d_s @ e).item()
    if abs(loop) < 1e-12:
        raise UserError(f"controller {name}: the loop with its feedthrough is singular (1 - Dk d_s = 0)")
    alpha = 1.0 / loop
    # u_k = alpha (Dk c_s x + Ck xk + Dk d_s u_ext)
    ukx = alpha * (dk @ c_s)                 # (1, n)
    ukk = alpha * ck                         # (1, nk)
    uku = alpha * (dk @ d_s)                 # (1, m)
    a_cl = np.block([[a + b @ e @ ukx, b @ e @ ukk],
                     [bk @ (c_s + d_s @ e @ ukx), ak + bk @ d_s @ e @ ukk]])
    b_cl = np.vstack([b + b @ e @ uku, bk @ (d_s + d_s @ e @ uku)])
    c_cl = np.hstack([c + d @ e @ ukx, d @ e @ ukk])
    d_cl = d + d @ e @ uku
    names = lin.state_names + [f"{name}.x{i + 1}" for i in range(nk)]
    return replace(lin, a=a_cl, b=b_cl, c=c_cl, d=d_cl, state_names=names,
                   x0=np.concatenate([lin.x0, np.zeros(nk)]),
                   notes=lin.notes + [f"loop closed: {name} ({nk} states) from {signal} to {device_input}, "
                                      f"positive feedback"])


def close_loops(lin: LinearModel, controllers: dict) -> LinearModel:
    """Close several loops: ``controllers`` maps device -> (signal, control.StateSpace)."""
    out = lin
    for dev, (signal, k_ss) in controllers.items():
        out = close_loop(out, f"{dev}.u_ss", signal, k_ss, f"K_{dev}")
    return out
