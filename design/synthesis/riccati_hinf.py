"""The central H-infinity controller of the regularized S/KS problem, by Riccati equations (SLICOT SB10AD).

Why (docs/design.md, decisions D23 and D24): the LMI synthesis of
:mod:`.lmi_hinf` returns *a* strictly feasible point of the LMIs at
``gamma_requested``, wherever the interior-point path stops, and its gamma
comes from a bisection whose verdicts near the optimum are the solver's
accuracy, not the problem's. On the CPS stage's problem both moved the
controller by 17-28 % under perturbations of the last bits (BLAS threads,
data x (1 +- 1e-9), solver tolerances). The central controller of the
Glover-Doyle formulas is the one controller that the problem defines at a
given gamma, and SB10AD's gamma iteration is decided by Riccati solvability,
which is crisp: on the same problem both moved by less than 1e-6.

The paper's W2 is strictly proper, so its problem is singular (``D12 = 0``)
and SB10AD refuses it (decision D1). :data:`REGULARIZATION` adds a constant to
W2 (``W2 + eps``), which makes ``D12`` full rank. That is a small penalty on
the control effort above the weight's own roll-off, where W2 is below eps
(above about 90 rad/s for the paper's W2). It is a physical one: it keeps the
controller's high-frequency gain finite. The controller is computed at
``(1 + backoff)`` times that problem's optimum, as the LMI path does.

Checked independently of SB10AD: the closed loop ``Fl(P, K)`` (python-control's
``StateSpace.lft``, Skogestad's convention ``u = K y``) must be stable and its H-infinity norm
(:func:`.lmi_hinf.hinf_norm`) within ``gamma_requested (1 + verify_tol)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control as ct
import numpy as np

from interarea.core.errors import ConvergenceError
from interarea.design.synthesis.lmi_hinf import SynthesisError, hinf_norm
from interarea.design.synthesis.mixsens import GeneralizedPlant

#: The constant added to W2 (per unit of the device input, before the W2 scale).
REGULARIZATION = 1e-3
#: The closed-loop norm may exceed gamma_requested by this relative amount (numerical slack of the check).
VERIFY_TOL = 1e-3


@dataclass
class CentralHinfResult:
    """The central controller and its check (the fields the sequential design reads, as :class:`.HinfResult`)."""

    K: ct.StateSpace
    gamma_opt: float
    gamma_requested: float
    hinf_norm: float
    rcond: tuple
    gamma_opt_accurate: bool = True
    notes: list[str] = field(default_factory=list)


def central_hinf(P: GeneralizedPlant, *, backoff: float = 0.1, verify_tol: float = VERIFY_TOL) -> CentralHinfResult:
    """The central H-infinity controller of ``P`` at ``(1 + backoff)`` times its optimal gamma.

    Parameters
    ----------
    P : GeneralizedPlant
        A nonsingular problem (``D12`` and ``D21`` of full rank): the regularized S/KS plant.
    backoff : float
        Relative back-off above the optimum (> 0).
    verify_tol : float
        Relative slack of the independent norm check.

    Raises
    ------
    ConvergenceError
        SB10AD found no gamma (the problem is singular, or not stabilizable).
    SynthesisError
        The controller fails the independent check.
    """
    from slycot import sb10ad
    from slycot.exceptions import SlycotError

    if not (backoff > 0 and math.isfinite(backoff)):
        raise SynthesisError(f"backoff must be a positive number, not {backoff!r}")
    S = P.P
    A, B, C, D = (np.asarray(m, dtype=float) for m in (S.A, S.B, S.C, S.D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    _require_nonsingular(D, P.nmeas, P.ncon)
    args = (n, m, p, P.ncon, P.nmeas)
    try:
        gamma_opt = float(sb10ad(*args, 1e100, A, B, C, D, job=1)[0])
        gamma_req = (1.0 + backoff) * gamma_opt
        out = sb10ad(*args, gamma_req, A, B, C, D, job=4)
    except SlycotError as exc:
        raise ConvergenceError(f"SB10AD found no H-infinity controller: {exc}") from None
    K = ct.ss(out[1], out[2], out[3], out[4])
    cl = S.lft(K, ny=P.nmeas, nu=P.ncon)
    poles = np.linalg.eigvals(np.asarray(cl.A))
    if poles.size and np.max(poles.real) >= 0:
        raise SynthesisError(f"the central controller does not stabilize P (closed-loop pole with Re = "
                             f"{np.max(poles.real):.3g})")
    norm = hinf_norm(cl)[0]
    if norm > gamma_req * (1 + verify_tol):
        raise SynthesisError(f"the central controller gives a closed-loop norm {norm:.6g} above gamma "
                             f"{gamma_req:.6g}")
    notes = [f"central H-infinity controller (Riccati, SLICOT SB10AD) of the regularized problem "
             f"(W2 + {REGULARIZATION:g}): gamma_opt {gamma_opt:.6g}, controller at {1 + backoff:.3g} times it, "
             f"closed-loop norm {norm:.6g}"]
    return CentralHinfResult(K=K, gamma_opt=gamma_opt, gamma_requested=gamma_req, hinf_norm=norm,
                             rcond=tuple(float(x) for x in out[9]), notes=notes)


def _require_nonsingular(D: np.ndarray, nmeas: int, ncon: int) -> None:
    """D12 of full column rank and D21 of full row rank, or a SynthesisError at once.

    SB10AD needs both; on a singular problem its gamma iteration runs for minutes before it fails.
    """
    p, m = D.shape
    d12, d21 = D[:p - nmeas, m - ncon:], D[p - nmeas:, :m - ncon]
    for name, M, rank in (("D12", d12, ncon), ("D21", d21, nmeas)):
        sv = np.linalg.svd(M, compute_uv=False)
        if sv.size < rank or sv[rank - 1] <= 1e-12 * max(1.0, float(np.max(np.abs(D)))):
            raise SynthesisError(f"the problem is singular ({name} is rank deficient): the central controller "
                                 f"needs a nonsingular problem (give W2 a feedthrough, e.g. W2 + "
                                 f"{REGULARIZATION:g}), or use the LMI synthesis")
