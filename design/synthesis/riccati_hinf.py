"""The central H-infinity controller of the regularized S/KS problem, by Riccati equations (SLICOT SB10AD).

Why (docs/design.md, decisions D23 and D24): the LMI synthesis of
:mod:`.lmi_hinf` returns *a* strictly feasible point of the LMIs at
``gamma_requested``, wherever the interior-point path stops, and its gamma
comes from a bisection whose verdicts near the optimum are the solver's
accuracy, not the problem's. On the CPS stage's problem both moved the
controller by 17-28 % under perturbations of the last bits (BLAS threads,
data x (1 +- 1e-9), solver tolerances). The central controller of the
Glover-Doyle formulas is the one controller that the problem defines at a
given gamma: on the same problem it moved by less than 1e-6.

SB10AD's own gamma iteration is not trusted for gamma_opt. On the SVC stage's
problem (a closed-loop pole at -0.002 that no controller moves: the
near-integrator of W1) its Riccati test passes, with a condition estimate of
0, at gammas where the controller it returns gives a closed-loop norm *above*
gamma (4.05-4.35 against a norm of 5.4-6.3), and where that band starts
flipped under a perturbation of the data by 1e-9 (4.2865 or 4.0375, the one
controller of the reproducibility check that moved). So gamma_opt here is the
smallest gamma whose central controller passes the independent check below
(stable, norm within gamma), found by bisection between SB10AD's estimate and
a gamma that passes; a decision on computed closed-loop norms, which do not
flip on the last bits.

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
from interarea.design.synthesis.lmi_hinf import SynthesisError, closed_loop_bound
from interarea.design.synthesis.mixsens import GeneralizedPlant

#: The constant added to W2 (per unit of the device input, before the W2 scale).
REGULARIZATION = 1e-3
#: The closed-loop norm may exceed gamma_requested by this relative amount (numerical slack of the check).
VERIFY_TOL = 1e-3
#: Relative width at which the bisection for gamma_opt stops (the value reported is its upper end).
GAMMA_RTOL = 1e-6
#: Factor by which the upper bracket grows while it does not pass, and how many times at most.
_GROW, _MAX_GROWTHS = 1.25, 60


@dataclass
class CentralHinfResult:
    """The central controller and its check (the fields the sequential design reads, as :class:`.HinfResult`)."""

    K: ct.StateSpace
    gamma_opt: float
    gamma_requested: float
    hinf_norm: float
    #: SB10AD's own gamma iteration (job 1), for the report: gamma_opt is at or above it.
    gamma_sb10ad: float = math.nan
    notes: list[str] = field(default_factory=list)


@dataclass
class _Checked:
    """One central controller and its independent check (:func:`.lmi_hinf.closed_loop_bound`)."""

    K: ct.StateSpace | None
    norm: float
    passes: bool
    why: str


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

    def checked(gamma: float) -> _Checked:
        """The central controller at ``gamma`` (SB10AD job 4) and whether it passes the check."""
        try:
            out = sb10ad(*args, gamma, A, B, C, D, job=4)
        except SlycotError as exc:
            return _Checked(None, math.inf, False, f"SB10AD: {str(exc).strip().splitlines()[-1]}")
        K = ct.ss(out[1], out[2], out[3], out[4])
        chk = closed_loop_bound(S, K, P.nmeas, P.ncon, gamma, verify_tol)
        return _Checked(K, chk.hinf_norm, chk.failure is None, chk.failure or "")

    try:
        gamma_sb = float(sb10ad(*args, 1e100, A, B, C, D, job=1)[0])
    except SlycotError as exc:
        raise ConvergenceError(f"SB10AD found no H-infinity controller: {exc}") from None
    gamma_opt, bisection = _verified_gamma_opt(gamma_sb, checked)
    gamma_req = (1.0 + backoff) * gamma_opt
    final = checked(gamma_req)
    if not final.passes:
        raise SynthesisError(f"the central controller at gamma {gamma_req:.6g} fails the check: {final.why}")
    notes = [f"central H-infinity controller (Riccati, SLICOT SB10AD) of the regularized problem "
             f"(W2 + {REGULARIZATION:g}): gamma_opt {gamma_opt:.6g} ({bisection}), controller at "
             f"{1 + backoff:.3g} times it, closed-loop norm {final.norm:.6g}"]
    return CentralHinfResult(K=final.K, gamma_opt=gamma_opt, gamma_requested=gamma_req, hinf_norm=final.norm,
                             gamma_sb10ad=gamma_sb, notes=notes)


def _verified_gamma_opt(gamma_sb: float, checked) -> tuple[float, str]:
    """The smallest gamma whose central controller passes ``checked``, to :data:`GAMMA_RTOL`.

    Starts at SB10AD's estimate ``gamma_sb``: when its controller passes, that is gamma_opt (a lower
    gamma makes SB10AD fail); otherwise an upper bracket that passes is found by growing ``gamma_sb``
    and the gap is bisected. Returns (gamma_opt, how it was found, in words).

    Raises
    ------
    ConvergenceError
        No gamma up to ``gamma_sb * 1.25**60`` passes.
    """
    if checked(gamma_sb).passes:
        return gamma_sb, "SB10AD's gamma iteration; its controller passes the check"
    lo, hi = gamma_sb, gamma_sb
    for _ in range(_MAX_GROWTHS):
        hi *= _GROW
        if checked(hi).passes:
            break
        lo = hi
    else:
        raise ConvergenceError(f"no central controller up to gamma {hi:.3g} passes the check (SB10AD's gamma "
                               f"iteration gave {gamma_sb:.6g})")
    steps = 0
    while hi - lo > GAMMA_RTOL * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if checked(mid).passes else (mid, hi)
        steps += 1
    return hi, (f"SB10AD's gamma iteration gave {gamma_sb:.6g}, whose controller fails the check; "
                f"the smallest gamma that passes, by {steps} bisection steps to {GAMMA_RTOL:g}")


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
