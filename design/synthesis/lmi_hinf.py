"""LMI-based H-infinity output-feedback synthesis with pole-region constraints.

The LMIs
--------
The paper's (15)-(19) in the symmetric form of Gahinet & Apkarian (1994)
and Scherer, Gahinet & Chilali (1997). With ``R`` (here ``X``) and ``S``
(here ``Y``) the ``(1,1)`` blocks of the closed-loop Lyapunov matrix and its
inverse, and the change of controller variables (11)-(14)::

    A^ = N Ak M' + N Bk C2 X + Y B2 Ck M' + Y (A + B2 Dk C2) X
    B^ = N Bk + Y B2 Dk,   C^ = Ck M' + Dk C2 X,   D^ = Dk,

the closed loop is stable with ``||T_zd||_inf < gamma`` iff ``[X I; I Y] > 0``
and (with ``g2 = gamma^2``)::

    [ AX+XA'+B2C^+(B2C^)'        *                   *          *    ]
    [ A^+(A+B2D^C2)'       A'Y+YA+B^C2+(B^C2)'       *          *    ]  < 0
    [ (B1+B2D^D21)'        (YB1+B^D21)'             -I          *    ]
    [ C1X+D12C^            C1+D12D^C2          D11+D12D^D21  -g2 I   ]

which is linear in ``X, Y, A^, B^, C^, D^, g2``. (The paper prints it
normalised to ``gamma = 1``; the ``-I, -gamma^2 I`` form used here is
equivalent -- a congruence on the ``z`` rows and a scaling of all variables
by gamma -- and, measured on the test plants, gives the interior-point solver a better conditioned problem than
the ``-gamma I, -gamma I`` form.) The controller is recovered from
``M N' = I - X Y`` (an SVD split), ``Dk = D^``,
``Ck = (C^ - Dk C2 X) M'^-1``, ``Bk = N^-1 (B^ - Y B2 Dk)``,
``Ak = N^-1 (A^ - N Bk C2 X - Y B2 Ck M' - Y (A + B2 Dk C2) X) M'^-1``.

Pole regions (Chilali & Gahinet 1996) on the closed loop, with the same
Lyapunov matrix as the H-infinity constraint (as MATLAB's ``hinfmix`` does;
sufficient, so the gamma found is an upper bound of the best gamma with the
region), with ``𝒜 = [AX+B2C^, A+B2D^C2; A^, YA+B^C2]`` and ``𝒳 = [X I; I Y]``:

* ``max_real_part = -a``: ``𝒜 + 𝒜' + 2 a 𝒳 < 0`` (every pole ``Re < -a``);
* ``min_damping = zeta``, ``theta = arccos(zeta)``:
  ``[sin(theta)(𝒜+𝒜'), cos(theta)(𝒜-𝒜'); cos(theta)(𝒜'-𝒜), sin(theta)(𝒜+𝒜')] < 0``;
* ``max_frequency = r``: ``[-r𝒳, 𝒜; 𝒜', -r𝒳] < 0`` (every ``|pole| < r``).

The regions apply to every closed-loop pole, including the modes of ``P``
that no controller moves (a weight's poles are unobservable from ``y``);
those are checked before any solve and a region they violate is refused.

Two solves
----------
1. **gamma_opt.** At the optimum the LMIs are singular: their solution lies
   on the boundary of the feasible set, where an interior-point solver loses
   accuracy and the reconstruction ``M N' = I - XY`` becomes singular.
   Worse, for the output-disturbance S/KS set-up of the paper's Fig. 7
   (``D21 = I``, the disturbance does not drive the plant's states) the
   optimum is reached only as ``Y -> infinity``: when ``D21`` is square and
   invertible and ``A - B1 D21^-1 C2`` is Hurwitz (the "disturbance
   feedforward" case of Zhou, Doyle & Glover, Sec. 16.9) the ``Y``-LMI holds
   for every large ``Y`` and the coupling reduces to ``X > 0``, so
   ``gamma_opt`` is the optimum of the remaining full-information LMI in
   ``X, C^, L`` (``[AX+XA'+B2C^+(B2C^)', B1+B2L, (C1X+D12C^)'; *, -I, *;
   *, *, -g2 I] < 0``). That exact limit is solved when it applies and no
   pole region is asked for; otherwise the full LMI above is minimized.
2. **The controller** is computed from the full LMI (15)-(19) at
   ``gamma_req = (1 + backoff) gamma_opt`` (or the user's ``gamma``), a
   strictly feasible point, as a pure feasibility problem: the solver then
   returns a point inside the feasible set, which on the test plants gave
   better conditioned controllers (slower poles, smaller coefficients) than
   minimizing a norm bound on the variables did. That point is wherever the
   interior-point path stops, not one the problem defines: perturbations of
   the last bits move it (docs/design.md, decision D23).
   The back-off is what keeps the controller well conditioned: for a
   strictly proper ``W2`` (the paper's, ``D12 = 0``) the optimum is an
   infimum approached by ever faster controllers (the paper's own have
   poles near 1e5-1e6 rad/s).

Numerical care
--------------
* ``u`` and ``y`` are scaled to unit-norm columns of ``[B2; D12]`` and rows
  of ``[C2 D21]`` (the controller is scaled back). The states are scaled by
  ``t_i = ((Wc_ii + 1) / (Wo_ii + 1))^(1/4)`` from the Gramians of
  ``(A, B1)`` and ``(A, C1)`` (``A`` shifted left if not Hurwitz): the
  Lyapunov variables must dominate ``Wc`` (in ``X``) and ``Wo`` (in ``Y``)
  on the modes the controller cannot move, and a slow weight pole makes one
  of them huge (1e6 for the paper's ``W2``); the scaling balances the two.
  If a solve fails in one scaling the other is tried, and the report says
  which one was used.
* Strict inequalities are imposed with a margin ``strictness`` (1e-7 in the
  scaled problem) above the solver tolerance (1e-8).
* ``var_bound`` optionally bounds ``X, Y <= rho I`` and
  ``||[A^ B^; C^ D^]|| <= rho`` in the controller solve. It is off by
  default: on the test plants, bounds with large constants made Clarabel
  stop with numerical errors, and the analytic-centre solution is already
  moderate.
* The solver's own primal and dual residuals and gap are reported (Clarabel),
  and the LMIs are re-evaluated at the returned point (eigenvalue margins).
* The gamma_opt solve may end "AlmostSolved" (reduced tolerance) because its
  optimum is singular; that is accepted with a warning when its residuals
  are below 1e-6. The controller solve must end "Solved", or
  :class:`SolverInaccurateError` is raised. An infeasible problem raises
  :class:`LMIInfeasibleError`.
* The result is checked without the solver: closed-loop poles and the
  closed-loop H-infinity norm by SLICOT AB13DD (``control.linfnorm``), and a
  Hamiltonian-eigenvalue test at the requested gamma; a controller that does
  not stabilize or exceeds ``gamma_requested (1 + verify_tol)`` raises
  :class:`SynthesisError`.

Why not dkpy: :class:`dkpy.HinfSynLmi` solves the same unconstrained LMI
in the ``-gamma I`` form, but its problem is closed (no pole regions, no
scaling, no second solve at a backed-off gamma) and it returns ``None``
instead of a reason on failure; on three of the four S/KS plants of the
tests it returns no controller (their optimum is the ``Y -> infinity``
limit above). This module builds its
own cvxpy problems; dkpy's synthesis is used in the tests as an independent
check of gamma_opt where it succeeds.

Sign convention: the controller closes ``u = K y`` on the generalized
plant (lower LFT, ``Fl(P, K) = P11 + P12 K (I - P22 K)^-1 P21``). For a
plant built by :func:`interarea.design.synthesis.mixsens.mixsens_plant`, ``feedback``
says whether that is positive (the paper) or negative feedback around ``G``.
"""

# slycot: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import control as ct
import cvxpy as cp
import numpy as np
import scipy.linalg as sla

from interarea.core.errors import ConvergenceError, UserError
from interarea.core.lti import damping_ratio
from interarea.core.perturbation import solver_tol_scale
from interarea.design.synthesis.mixsens import GeneralizedPlant

#: Clarabel tolerances (gap abs/rel, feasibility) used unless overridden.
SOLVER_TOL = 1e-8
#: Duality-gap tolerance of the controller (feasibility) solve.
FEAS_GAP_TOL = 1e-6
#: Clarabel iteration limit.
SOLVER_MAX_ITER = 300
#: Margin of the strict LMIs in the scaled problem (above SOLVER_TOL).
DEFAULT_STRICTNESS = 1e-7
#: Default relative back-off of the controller solve above gamma_opt.
DEFAULT_BACKOFF = 0.01
#: Closed-loop norm may exceed the requested gamma by this relative amount.
DEFAULT_VERIFY_TOL = 1e-3
#: An "AlmostSolved" gamma_opt solve is accepted when both residuals are below this.
ALMOST_SOLVED_RESIDUAL = 1e-6
#: Relative PBH tolerance: a mode is uncontrollable (unobservable) when the
#: smallest singular value of [A - lam I, B2] ([A - lam I; C2]) is below this
#: times the norm of [A, B2] ([A; C2]).
PBH_TOL = 1e-8
#: State scalings tried, in order, for each kind of solve (see the module
#: docstring; measured on the test plants: the Gramian scaling is needed for
#: the controller solve with slow weight poles, the plain one is the more
#: accurate for the full-information gamma_opt solve).
_SCALINGS = {"fi": ("none", "gramian"), "min": ("gramian", "none"), "feas": ("gramian", "none")}


class SynthesisError(UserError):
    """The synthesis could not produce a controller that meets its claim."""


class NotStabilizableError(SynthesisError):
    """(A, B2) is not stabilizable or (C2, A) not detectable."""


class LMIInfeasibleError(SynthesisError):
    """The LMI problem is infeasible (with the requested gamma or pole region)."""


class SolverInaccurateError(ConvergenceError, SynthesisError):
    """The SDP solver stopped without meeting its tolerances."""


@dataclass
class SolveReport:
    """One SDP solve.

    Attributes
    ----------
    stage : str
        ``"gamma-opt (full information, Y -> inf)"``, ``"gamma-opt (full LMI)"``
        or ``"controller"``.
    scaling : str
        State scaling used (``"gramian"`` or ``"none"``).
    status : str
        cvxpy status (``"optimal"`` when the solver met its tolerances,
        ``"optimal_inaccurate"`` for Clarabel's AlmostSolved).
    gamma : float
        The gamma of the solution (the optimum, or the imposed value).
    iterations : int or None
    solve_time, setup_time : float
        Solver time and cvxpy compile time (s).
    primal_residual, dual_residual, gap : float or None
        The solver's own residuals and duality gap (Clarabel only).
    lmi_margin : float
        Smallest strictness of the LMIs re-evaluated at the returned point
        (min over constraints of ``-max eig(F)`` for ``F < 0``), scaled units.
    attempts : list of str
        Failed attempts before this one (scaling and reason).
    """

    stage: str
    scaling: str
    status: str
    gamma: float
    iterations: int | None
    solve_time: float
    setup_time: float
    primal_residual: float | None
    dual_residual: float | None
    gap: float | None
    lmi_margin: float
    attempts: list[str] = field(default_factory=list)


@dataclass
class HinfResult:
    """An H-infinity synthesis and its independent check.

    Attributes
    ----------
    K : control.StateSpace
        The controller, ``u = K y`` on the generalized plant.
    gamma_opt : float
        Smallest gamma of the LMIs (with the pole region, if any); ``nan``
        when a fixed gamma was requested.
    gamma_opt_accurate : bool
        False when the gamma_opt solve ended at Clarabel's reduced accuracy.
    gamma_requested : float
        Bound imposed in the controller solve: ``(1 + backoff) gamma_opt``
        or the user's ``gamma``.
    hinf_norm : float
        ``||T_zd||_inf`` of the closed loop of ``P`` and ``K``, computed by
        SLICOT AB13DD, not by the SDP solver.
    peak_frequency : float
        Frequency of that peak (rad/s).
    closed_loop : control.StateSpace
        ``Fl(P, K)``.
    closed_loop_poles : ndarray
        All its poles (plant, weights, controller).
    min_damping, max_real_part : float
        Over ``closed_loop_poles``.
    controller_poles : ndarray
    controller_pole_range : (float, float)
        Smallest and largest ``|pole|`` of ``K`` (rad/s).
    controller_max_coefficient : float
        Largest entry magnitude of ``K``'s matrices (TB01ID-balanced).
    reconstruction_cond : float
        Condition number of ``I - X Y`` (= ``M N'``).
    solves : list of SolveReport
    hamiltonian_ok : bool
        Hamiltonian test: no imaginary-axis eigenvalue at
        ``gamma_requested (1 + verify_tol)``.
    feedback : str or None
        Loop convention of the plant when ``P`` was a :class:`GeneralizedPlant`.
    region : dict
        The pole-region options used.
    solver : str
    notes, warnings : list of str
    """

    K: ct.StateSpace
    gamma_opt: float
    gamma_opt_accurate: bool
    gamma_requested: float
    hinf_norm: float
    peak_frequency: float
    closed_loop: ct.StateSpace
    closed_loop_poles: np.ndarray
    min_damping: float
    max_real_part: float
    controller_poles: np.ndarray
    controller_pole_range: tuple[float, float]
    controller_max_coefficient: float
    reconstruction_cond: float
    solves: list[SolveReport]
    hamiltonian_ok: bool
    feedback: str | None
    region: dict
    solver: str
    notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    @property
    def solve_time(self) -> float:
        """Total time of all solves including cvxpy compilation (s)."""
        return sum(s.solve_time + s.setup_time for s in self.solves)

    def report(self) -> str:
        """A plain-text report of the synthesis."""
        lines = ["H-infinity synthesis (LMI, %s)" % self.solver]
        lines += ["  note: " + n for n in self.notes]
        if math.isnan(self.gamma_opt):
            g_opt = "n/a (fixed gamma)"
        else:
            g_opt = f"{self.gamma_opt:.6g}" + ("" if self.gamma_opt_accurate else " (reduced accuracy)")
        lines.append(f"  gamma: optimum {g_opt}, requested {self.gamma_requested:.6g}, achieved "
                     f"||T_zd||_inf = {self.hinf_norm:.6g} at {self.peak_frequency:.4g} rad/s "
                     f"(AB13DD; Hamiltonian test {'passed' if self.hamiltonian_ok else 'FAILED'})")
        for s in self.solves:
            res = ""
            if s.primal_residual is not None:
                res = (f", residuals primal {s.primal_residual:.1e} dual {s.dual_residual:.1e}"
                       f" gap {s.gap:.1e}")
            lines.append(f"  solve {s.stage} [{s.scaling} scaling]: {s.status}, gamma {s.gamma:.6g}, "
                         f"{s.iterations} iterations, {s.setup_time:.2f} s compile + "
                         f"{s.solve_time:.2f} s solve{res}, LMI margin {s.lmi_margin:.1e}")
            for a in s.attempts:
                lines.append(f"    (earlier attempt: {a})")
        if self.region:
            lines.append("  pole region: " + ", ".join(f"{k} = {v:g}" for k, v in self.region.items()))
        lines.append(f"  closed loop: {len(self.closed_loop_poles)} poles, max Re = "
                     f"{self.max_real_part:.4g}, min damping = {self.min_damping:.4f}")
        lo, hi = self.controller_pole_range
        lines.append(f"  controller: order {self.K.nstates}, |poles| in [{lo:.3g}, {hi:.3g}] rad/s, "
                     f"largest coefficient {self.controller_max_coefficient:.3g}, "
                     f"cond(I - XY) = {self.reconstruction_cond:.3g}")
        lines += ["  WARNING: " + w for w in self.warnings]
        return "\n".join(lines)


# --------------------------------------------------------------------------
# public helpers


def hinf_norm(sys) -> tuple[float, float]:
    """``(||sys||_inf, peak frequency)`` by SLICOT AB13DD; ``inf`` if unstable.

    Parameters
    ----------
    sys : control.StateSpace (continuous time)

    Returns
    -------
    norm, omega : float
    """
    sys = ct.ss(sys)
    if sys.nstates and np.max(np.linalg.eigvals(np.asarray(sys.A, float)).real) >= 0:
        return math.inf, math.nan
    gpeak, fpeak = ct.linfnorm(sys, tol=1e-10)
    return float(gpeak), float(fpeak)


def hamiltonian_norm_below(sys, gamma: float, rtol: float = 1e-6) -> bool:
    """Hamiltonian test: is ``||sys||_inf < gamma`` for a stable ``sys``?

    Independent of SLICOT: for ``gamma > sigma_max(D)`` the norm reaches
    ``gamma`` iff the Hamiltonian
    ``[[A + B R^-1 D'C, B R^-1 B'], [-C'(I + D R^-1 D')C, -(A + B R^-1 D'C)']]``,
    ``R = gamma^2 I - D'D``, has an eigenvalue ``j w`` on the imaginary
    axis, and then ``sigma_max(sys(j w)) = gamma``. Eigenvalues with
    ``|Re| <= rtol |lambda| + 1e-12 ||H||`` are candidates (rounding moves
    them off the axis); a candidate counts only if the frequency response at
    its ``w`` confirms ``sigma_max >= gamma (1 - rtol)``, so slow stable
    closed-loop poles (e.g. a shifted weight pole at -1e-3) that appear in
    ``H`` as a pair ``+-p`` are not mistaken for axis crossings.

    Parameters
    ----------
    sys : control.StateSpace
    gamma : float
    rtol : float

    Returns
    -------
    bool
    """
    sys = ct.ss(sys)
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    if A.size and np.max(np.linalg.eigvals(A).real) >= 0:
        return False
    if np.linalg.norm(D, 2) >= gamma:
        return False
    if not A.size:
        return True
    R = gamma**2 * np.eye(D.shape[1]) - D.T @ D
    Ri = np.linalg.inv(R)
    Ah = A + B @ Ri @ D.T @ C
    H = np.block([[Ah, B @ Ri @ B.T],
                  [-C.T @ (np.eye(D.shape[0]) + D @ Ri @ D.T) @ C, -Ah.T]])
    ev = np.linalg.eigvals(H)
    hn = np.linalg.norm(H, 2)
    n = A.shape[0]
    for lam in ev:
        if abs(lam.real) <= rtol * abs(lam) + 1e-12 * hn:
            w = abs(lam.imag)
            G = C @ np.linalg.solve(1j * w * np.eye(n) - A, B) + D
            if np.linalg.norm(G, 2) >= gamma * (1 - rtol):
                return False
    return True


def fixed_modes(A, B2, C2, tol: float = PBH_TOL):
    """Modes of ``A`` that no controller ``u = K y`` can move.

    A mode is fixed when it is uncontrollable from ``u`` or unobservable
    from ``y`` (PBH rank test, relative tolerance ``tol``).

    Returns
    -------
    list of (eigenvalue, uncontrollable: bool, unobservable: bool)
    """
    A = np.asarray(A, float)
    n = A.shape[0]
    if n == 0:
        return []
    B2 = np.asarray(B2, float).reshape(n, -1)
    C2 = np.asarray(C2, float).reshape(-1, n)
    nb = max(np.linalg.norm(np.hstack([A, B2]), 2), 1e-300)
    nc = max(np.linalg.norm(np.vstack([A, C2]), 2), 1e-300)
    out = []
    for lam in np.linalg.eigvals(A):
        Ml = A - lam * np.eye(n)
        sb = np.linalg.svd(np.hstack([Ml, B2]), compute_uv=False)[-1]
        sc = np.linalg.svd(np.vstack([Ml, C2]), compute_uv=False)[-1]
        unc, uno = sb < tol * nb, sc < tol * nc
        if unc or uno:
            out.append((complex(lam), bool(unc), bool(uno)))
    return out


# --------------------------------------------------------------------------
# synthesis


def lmi_hinf(
    P,
    nmeas: int | None = None,
    ncon: int | None = None,
    *,
    gamma: float | None = None,
    backoff: float = DEFAULT_BACKOFF,
    min_damping: float | None = None,
    max_real_part: float | None = None,
    max_frequency: float | None = None,
    var_bound: float | None = None,
    strictness: float = DEFAULT_STRICTNESS,
    solver: str = "CLARABEL",
    solver_options: dict | None = None,
    verify_tol: float = DEFAULT_VERIFY_TOL,
    probe: bool = False,
) -> HinfResult:
    """H-infinity output-feedback synthesis by LMIs.

    Parameters
    ----------
    P : GeneralizedPlant or control.StateSpace
        Generalized plant with inputs ``[w; u]`` and outputs ``[z; y]``
        (``u``, ``y`` last). A :class:`~interarea.design.synthesis.mixsens.GeneralizedPlant`
        brings its own ``nmeas``, ``ncon``, notes and loop convention.
    nmeas, ncon : int
        Number of measurements ``y`` and controls ``u`` (required for a
        plain StateSpace).
    gamma : float, optional
        Compute a controller for this bound instead of minimizing gamma
        (one feasibility solve).
    backoff : float
        Relative back-off ``b > 0``: the controller is computed at
        ``(1 + b) gamma_opt`` (module docstring). Default 0.01; larger
        values (0.05-0.2) give slower, smaller controllers.
    min_damping : float, optional
        Minimum damping ratio (0 < zeta < 1) of every closed-loop pole.
    max_real_part : float, optional
        Every closed-loop pole has ``Re < max_real_part`` (< 0).
    max_frequency : float, optional
        Every closed-loop pole has ``|p| < max_frequency`` (rad/s).
    var_bound : float, optional
        Bound on ``X``, ``Y`` and ``||[A^ B^; C^ D^]||`` in the controller
        solve (scaled problem). Off by default (module docstring).
    strictness : float
        Margin of the strict LMIs (scaled problem). Default 1e-7.
    solver : str
        A cvxpy SDP solver name; default ``"CLARABEL"`` (residuals are
        reported for Clarabel only).
    solver_options : dict, optional
        Passed to the solver (default for Clarabel: tolerances 1e-8,
        ``max_iter`` 300).
    verify_tol : float
        The independently computed closed-loop norm must not exceed
        ``gamma_requested (1 + verify_tol)``. Default 1e-3.
    probe : bool
        A feasibility probe at a fixed ``gamma`` (what
        :func:`lmi_hinf_bisection` does at each step): a solve that fails in
        both state scalings is not followed by a gamma-opt solve to tell
        infeasible from inaccurate. Measured on the 68-bus design's problems
        (singular, strictly proper W2): no infeasible point ended with a
        certificate, each ended in a numerical error in both scalings and
        the gamma-opt diagnosis failed too (two more solves that told
        nothing). The second scaling is still tried: it does find points the
        first misses (the CPS stage's path changed without it). A probe that
        succeeds is verified like any other result.

    Returns
    -------
    HinfResult

    Raises
    ------
    NotStabilizableError
        ``(A, B2)`` not stabilizable or ``(C2, A)`` not detectable (the
        message names the mode and which test failed).
    LMIInfeasibleError
        No solution: the requested gamma is too small, the pole region
        cannot be met (e.g. by a weight pole), or ``var_bound`` is too tight.
    SolverInaccurateError
        The solver stopped without meeting its tolerances in every scaling.
    SynthesisError
        Bad options, or the reconstructed controller fails the independent
        check (unstable closed loop, norm above the requested gamma).
    """
    plant = _read_plant(P, nmeas, ncon)
    region = _check_options(min_damping, max_real_part, max_frequency, backoff=backoff, gamma=gamma,
                            var_bound=var_bound, strictness=strictness, verify_tol=verify_tol)
    _check_fixed_modes(plant, region)
    io = _IoScaling.of(plant)
    lmi = _Lmi(io.lmi_data(plant), region, strictness, solver, solver_options)
    gammas = _solve_lmis(lmi, plant, region, gamma=gamma, backoff=backoff, var_bound=var_bound, probe=probe)
    K, cond_mn = _reconstructed_controller(lmi, plant, io)
    check = _verify(plant, K, cond_mn, gammas.gamma_requested, region, verify_tol)
    kp, pole_range, coef = _controller_summary(K)
    return HinfResult(
        K=K, gamma_opt=gammas.gamma_opt, gamma_opt_accurate=gammas.gamma_opt_accurate,
        gamma_requested=gammas.gamma_requested, hinf_norm=check.hinf_norm,
        peak_frequency=check.peak_frequency, closed_loop=check.closed_loop, closed_loop_poles=check.poles,
        min_damping=check.min_damping, max_real_part=check.max_real_part, controller_poles=kp,
        controller_pole_range=pole_range, controller_max_coefficient=coef, reconstruction_cond=cond_mn,
        solves=gammas.solves, hamiltonian_ok=check.hamiltonian_ok, feedback=plant.feedback,
        region=dict(region), solver=solver, notes=plant.notes, warnings=gammas.warnings + check.warnings)


# --------------------------------------------------------------------------
# the steps of lmi_hinf


@dataclass
class _Plant:
    """The generalized plant as :func:`lmi_hinf` reads it: its matrices split at ``[w; u]`` and ``[z; y]``."""

    ss: ct.StateSpace
    nmeas: int
    ncon: int
    #: The loop convention of a :class:`GeneralizedPlant` (None for a plain StateSpace).
    feedback: str | None
    #: The plant's notes (a copy: the result's notes grow).
    notes: list[str]
    A: np.ndarray
    B1: np.ndarray
    B2: np.ndarray
    C1: np.ndarray
    C2: np.ndarray
    D11: np.ndarray
    D12: np.ndarray
    D21: np.ndarray
    D22: np.ndarray
    #: ``max(1, ||A||_2)``: the scale of the tolerances on pole positions.
    scale_a: float


def _read_plant(P, nmeas: int | None, ncon: int | None) -> _Plant:
    """``P`` checked (the SynthesisErrors about the plant) and split into its blocks."""
    notes: list[str] = []
    feedback = None
    if isinstance(P, GeneralizedPlant):
        nmeas = P.nmeas if nmeas is None else nmeas
        ncon = P.ncon if ncon is None else ncon
        notes += P.notes
        feedback = P.feedback
        Pss = P.P
    else:
        if nmeas is None or ncon is None:
            raise SynthesisError("lmi_hinf needs nmeas and ncon for a plain StateSpace plant")
        Pss = P
    if not isinstance(Pss, ct.StateSpace):
        raise SynthesisError(f"P must be a control.StateSpace or GeneralizedPlant, not "
                             f"{type(Pss).__name__}")
    if Pss.dt not in (0, None):
        raise SynthesisError(f"P must be continuous time, not dt = {Pss.dt}")
    nmeas, ncon = int(nmeas), int(ncon)
    A, B, C, D = (np.array(x, float) for x in (Pss.A, Pss.B, Pss.C, Pss.D))
    n = A.shape[0]
    nw, nz = B.shape[1] - ncon, C.shape[0] - nmeas
    if n == 0:
        raise SynthesisError("P has no states: nothing to synthesize (static problem)")
    if not (0 < ncon < B.shape[1] and 0 < nmeas < C.shape[0]):
        raise SynthesisError(f"P has {B.shape[1]} inputs and {C.shape[0]} outputs: cannot "
                             f"take ncon = {ncon} controls and nmeas = {nmeas} measurements")
    for mat, name in ((A, "A"), (B, "B"), (C, "C"), (D, "D")):
        if not np.all(np.isfinite(mat)):
            raise SynthesisError(f"P: matrix {name} has a non-finite entry")
    return _Plant(ss=Pss, nmeas=nmeas, ncon=ncon, feedback=feedback, notes=notes, A=A,
                  B1=B[:, :nw], B2=B[:, nw:], C1=C[:nz, :], C2=C[nz:, :],
                  D11=D[:nz, :nw], D12=D[:nz, nw:], D21=D[nz:, :nw], D22=D[nz:, nw:],
                  scale_a=max(1.0, np.linalg.norm(A, 2)))


def _check_options(min_damping, max_real_part, max_frequency, *, backoff, gamma, var_bound,
                   strictness, verify_tol) -> dict:
    """The pole region asked for (``{constraint: value}``), every option checked (SynthesisError)."""
    region = _check_region(min_damping, max_real_part, max_frequency)
    if not (np.isfinite(backoff) and backoff > 0):
        raise SynthesisError(f"backoff must be a positive number, not {backoff!r} (the LMIs are "
                             f"singular at gamma_opt itself)")
    if gamma is not None and not (np.isfinite(gamma) and gamma > 0):
        raise SynthesisError(f"gamma must be a positive number, not {gamma!r}")
    if var_bound is not None and not (np.isfinite(var_bound) and var_bound > 0):
        raise SynthesisError(f"var_bound must be a positive number, not {var_bound!r}")
    if not (strictness > 0 and verify_tol > 0):
        raise SynthesisError("strictness and verify_tol must be positive")
    return region


def _check_fixed_modes(plant: _Plant, region: dict) -> None:
    """Stabilizability and detectability, and the pole region against the modes no controller moves."""
    fixed = fixed_modes(plant.A, plant.B2, plant.C2)
    for lam, unc, uno in fixed:
        if lam.real >= -1e-9 * plant.scale_a:
            which = []
            if unc:
                which.append("not stabilizable: the mode at s = %s is not controllable from u"
                             % _fmt_c(lam))
            if uno:
                which.append("not detectable: the mode at s = %s is not observable from y"
                             % _fmt_c(lam))
            hint = (" (a weight pole on the imaginary axis? build P with mixsens_plant, which "
                    "shifts it by eps)" if uno else "")
            raise NotStabilizableError("generalized plant " + "; ".join(which) + hint)
    for lam, unc, _uno in fixed:
        bad = _region_violation(lam, region)
        if bad:
            raise LMIInfeasibleError(
                f"pole region cannot be met: the fixed mode s = {_fmt_c(lam)} "
                f"({'uncontrollable from u' if unc else 'unobservable from y'}, e.g. a weight "
                f"pole) violates {bad}; every closed-loop pole is constrained")


@dataclass
class _IoScaling:
    """The u/y normalization: unit-norm columns of ``[B2; D12]`` and rows of ``[C2 D21]``.

    Any controller for the normalized plant maps back: ``u = su u_s``, ``y = sy y_s``.
    """

    su: np.ndarray
    sy: np.ndarray

    @classmethod
    def of(cls, plant: _Plant) -> _IoScaling:
        cu = np.linalg.norm(np.vstack([plant.B2, plant.D12]), axis=0)
        su = np.where(cu > 0, 1.0 / np.where(cu > 0, cu, 1.0), 1.0)
        ry = np.linalg.norm(np.hstack([plant.C2, plant.D21]), axis=1)
        sy = np.where(ry > 0, ry, 1.0)
        return cls(su=su, sy=sy)

    def lmi_data(self, p: _Plant) -> tuple:
        """``(A, B1, B2, C1, C2, D11, D12, D21)`` of the normalized plant, what :class:`_Lmi` takes."""
        return (p.A, p.B1, p.B2 * self.su, p.C1, p.C2 / self.sy[:, None], p.D11, p.D12 * self.su,
                p.D21 / self.sy[:, None])


@dataclass
class _Gammas:
    """What the solves found: the gammas and each solve's report."""

    gamma_opt: float
    gamma_opt_accurate: bool
    gamma_requested: float
    solves: list[SolveReport]
    warnings: list[str]


def _gamma_opt_kind(plant: _Plant, region: dict) -> str:
    """The gamma_opt solve: ``"fi"``, the exact ``Y -> infinity`` limit, when it applies and no pole
    region is asked for, else ``"min"``, the full LMI (module docstring)."""
    df = _is_disturbance_feedforward(plant.A, plant.B1, plant.C2, plant.D21)
    return "fi" if (df and not region) else "min"


def _solve_lmis(lmi: _Lmi, plant: _Plant, region: dict, *, gamma, backoff, var_bound, probe) -> _Gammas:
    """gamma_opt (unless ``gamma`` is given), then the controller solve at ``gamma_requested``.

    The controller solve's point is left in ``lmi.last_solution``.
    """
    solves: list[SolveReport] = []
    warns: list[str] = []
    gamma_opt, gamma_ok = math.nan, True
    if gamma is None:
        rep = lmi.run(_gamma_opt_kind(plant, region), None)
        solves.append(rep)
        gamma_opt = rep.gamma
        gamma_ok = rep.status == cp.OPTIMAL
        if not gamma_ok:
            warns.append(f"gamma_opt solve ended at reduced accuracy ({rep.status}, residuals "
                         f"{rep.primal_residual}, {rep.dual_residual}): gamma_opt is approximate; "
                         f"the controller below is checked independently")
        gamma_req = gamma_opt * (1 + backoff)
    else:
        gamma_req = float(gamma)
    try:
        rep = lmi.run("feas", gamma_req, var_bound=var_bound)
    except SolverInaccurateError:
        if gamma is None or probe:
            raise
        _raise_if_below_gamma_opt(lmi, plant, region, gamma_req)
        raise
    solves.append(rep)
    return _Gammas(gamma_opt=gamma_opt, gamma_opt_accurate=gamma_ok, gamma_requested=gamma_req,
                   solves=solves, warnings=warns)


def _raise_if_below_gamma_opt(lmi: _Lmi, plant: _Plant, region: dict, gamma_req: float) -> None:
    """After a fixed-gamma solve that ended inaccurate: LMIInfeasibleError when the gamma is below the
    optimum. An infeasible problem often ends in a numerical error rather than an infeasibility
    certificate; gamma_opt tells which it was."""
    g_opt = lmi.run(_gamma_opt_kind(plant, region), None).gamma
    if gamma_req < g_opt * (1 - 1e-6):
        raise LMIInfeasibleError(
            f"the H-infinity LMIs at gamma = {gamma_req:.6g} are infeasible: the optimum "
            f"is gamma_opt = {g_opt:.6g}") from None


def _reconstructed_controller(lmi: _Lmi, plant: _Plant, io: _IoScaling) -> tuple[ct.StateSpace, float]:
    """The controller of the controller solve's point, for P's own u and y, and ``cond(I - XY)``.

    Reconstructed in the scaled coordinates of the solve, then mapped back through the u/y
    normalization (``u_s = K_s y_s``, ``u = su u_s``, ``y = sy y_s``) and the D22 loop.
    """
    sol, t_state = lmi.last_solution, lmi.last_scaling
    As = (plant.A * t_state) / t_state[:, None]
    B2s = (plant.B2 * io.su) / t_state[:, None]
    C2s = (plant.C2 / io.sy[:, None]) * t_state
    Ak, Bk, Ck, Dk, cond_mn = _reconstruct(sol, As, B2s, C2s)
    Bk, Ck, Dk = Bk / io.sy[None, :], Ck * io.su[:, None], (Dk * io.su[:, None]) / io.sy[None, :]
    if np.any(plant.D22):
        Ak, Bk, Ck, Dk = _d22_correction(Ak, Bk, Ck, Dk, plant.D22)
    return _balanced_ss(Ak, Bk, Ck, Dk), cond_mn


@dataclass
class _ClosedLoopCheck:
    """The closed loop of P and K checked without the solver."""

    closed_loop: ct.StateSpace
    poles: np.ndarray
    max_real_part: float
    hinf_norm: float
    peak_frequency: float
    hamiltonian_ok: bool
    min_damping: float
    warnings: list[str]


@dataclass
class ClosedLoopBound:
    """The closed loop ``Fl(P, K)`` against a norm bound: the check every synthesis's controller must pass."""

    closed_loop: ct.StateSpace
    poles: np.ndarray
    max_real_part: float
    #: AB13DD's norm (inf when the loop is unstable) and its peak frequency, rad/s.
    hinf_norm: float
    peak_frequency: float
    #: Why the controller fails the bound, in words; None when it passes.
    failure: str | None


def closed_loop_bound(P: ct.StateSpace, K: ct.StateSpace, nmeas: int, ncon: int, gamma: float,
                      verify_tol: float) -> ClosedLoopBound:
    """Is ``Fl(P, K)`` (python-control's ``lft``, ``u = K y``) stable with ``||.||_inf <= gamma (1 + verify_tol)``?

    Independent of how ``K`` was synthesized: :func:`lmi_hinf` raises on a failure, the central
    controller's gamma bisection (:mod:`.riccati_hinf`) decides on it.
    """
    CL = P.lft(K, nu=ncon, ny=nmeas)
    clp = np.linalg.eigvals(np.asarray(CL.A, float)) if CL.nstates else np.zeros(0)
    maxre = float(np.max(clp.real)) if clp.size else -math.inf
    if maxre >= 0:
        return ClosedLoopBound(CL, clp, maxre, math.inf, math.nan,
                               f"the controller does not stabilize P (closed-loop pole with Re = {maxre:.3g})")
    norm, wpk = hinf_norm(CL)
    failure = None
    if not norm <= gamma * (1 + verify_tol):
        failure = (f"closed-loop ||T_zd||_inf = {norm:.6g} exceeds gamma {gamma:.6g} by more than "
                   f"{verify_tol:g} (relative)")
    return ClosedLoopBound(CL, clp, maxre, norm, wpk, failure)


def _verify(plant: _Plant, K: ct.StateSpace, cond_mn: float, gamma_req: float, region: dict,
            verify_tol: float) -> _ClosedLoopCheck:
    """Stability and the norm bound (SynthesisError when either fails), the Hamiltonian test and the
    pole region (warnings when they fail)."""
    chk = closed_loop_bound(plant.ss, K, plant.nmeas, plant.ncon, gamma_req, verify_tol)
    if chk.failure:
        raise SynthesisError(f"the reconstructed controller fails the check: {chk.failure}; cond(I - XY) = "
                             f"{cond_mn:.2g}: numerical trouble, increase backoff")
    CL, clp, maxre, norm, wpk = chk.closed_loop, chk.poles, chk.max_real_part, chk.hinf_norm, chk.peak_frequency
    bound = gamma_req * (1 + verify_tol)
    warns: list[str] = []
    ham = hamiltonian_norm_below(CL, bound)
    if not ham:
        warns.append(f"Hamiltonian test does not confirm ||T_zd||_inf < {bound:.6g} "
                     f"(AB13DD gives {norm:.6g})")
    zeta = damping_ratio(clp, at_origin=0.0)
    if "min_damping" in region and np.min(zeta) < region["min_damping"] - 1e-6:
        warns.append(f"closed-loop damping {np.min(zeta):.4f} below min_damping "
                     f"{region['min_damping']:g} (reconstruction error)")
    if "max_real_part" in region and maxre > region["max_real_part"] + 1e-6 * plant.scale_a:
        warns.append(f"closed-loop max Re {maxre:.4g} above max_real_part "
                     f"{region['max_real_part']:g} (reconstruction error)")
    if "max_frequency" in region and np.max(np.abs(clp)) > region["max_frequency"] * (1 + 1e-6):
        warns.append(f"closed-loop pole magnitude {np.max(np.abs(clp)):.4g} above "
                     f"max_frequency {region['max_frequency']:g} (reconstruction error)")
    return _ClosedLoopCheck(closed_loop=CL, poles=clp, max_real_part=maxre, hinf_norm=norm,
                            peak_frequency=wpk, hamiltonian_ok=ham, min_damping=float(np.min(zeta)),
                            warnings=warns)


def _controller_summary(K: ct.StateSpace) -> tuple[np.ndarray, tuple[float, float], float]:
    """K's poles, the range of their magnitudes (rad/s) and its largest matrix entry."""
    kp = np.linalg.eigvals(np.asarray(K.A, float)) if K.nstates else np.zeros(0)
    kmag = np.abs(kp) if kp.size else np.array([0.0])
    coef = max(float(np.max(np.abs(np.asarray(M, float)))) if np.size(M) else 0.0
               for M in (K.A, K.B, K.C, K.D))
    return kp, (float(np.min(kmag)), float(np.max(kmag))), coef


# --------------------------------------------------------------------------
# internals


def lmi_hinf_bisection(P, nmeas: int | None = None, ncon: int | None = None, *,
                       rel_tol: float = 0.02, backoff: float = DEFAULT_BACKOFF,
                       gamma_start: float = 1.0, max_solves: int = 40, progress=None,
                       **kwargs) -> HinfResult:
    """H-infinity synthesis with gamma found by bisection on feasibility solves.

    For singular problems (a strictly proper W2: ``D12`` rank deficient) the
    optimal gamma is an infimum approached by unbounded LMI variables, and
    minimizing gamma directly can stop with a numerical error. Feasibility at
    a fixed gamma is well posed: this brackets the smallest feasible gamma
    (doubling from ``gamma_start``), bisects to ``rel_tol``, and returns the
    controller computed at ``(1 + backoff)`` times the smallest feasible
    gamma found. Each bisection step is a probe (``lmi_hinf(..., probe=True)``:
    no diagnosis of a failed solve); the final controller solve is not. Each
    candidate is verified by :func:`lmi_hinf` itself
    (closed-loop stability and norm, computed without the solver); a solve
    that is infeasible or inaccurate counts as "not feasible", so the gamma
    returned is an upper bound of the optimum within ``rel_tol``.

    Parameters
    ----------
    P, nmeas, ncon
        As for :func:`lmi_hinf`.
    rel_tol : float
        Relative width of the final bracket.
    backoff : float
        Relative back-off of the controller's gamma above the bracket's top.
    gamma_start : float
        First gamma tried.
    max_solves : int
        Limit on feasibility solves (raises ConvergenceError beyond it).
    progress : callable, optional
        Called with one-line messages.
    **kwargs
        Passed to :func:`lmi_hinf` (pole region, solver, ...).

    Returns
    -------
    HinfResult
        ``gamma_opt`` is the top of the final bracket (marked not accurate
        to better than ``rel_tol``).
    """
    solves = 0

    def feasible(g, probe=True):
        nonlocal solves
        solves += 1
        if solves > max_solves:
            raise ConvergenceError(f"gamma bisection: no bracket within {max_solves} solves "
                                   f"(last gamma {g:.4g})", iterations=solves)
        try:
            return lmi_hinf(P, nmeas, ncon, gamma=g, probe=probe, **kwargs)
        except (LMIInfeasibleError, SolverInaccurateError):
            return None

    lo, hi = 0.0, float(gamma_start)
    best = feasible(hi)
    while best is None:
        lo, hi = hi, 2.0 * hi
        best = feasible(hi)
    while hi - lo > rel_tol * hi:
        mid = 0.5 * (lo + hi)
        r = feasible(mid)
        if r is None:
            lo = mid
        else:
            hi, best = mid, r
        if progress:
            progress(f"gamma bisection: [{lo:.4g}, {hi:.4g}]")
    # the controller itself: not a probe (a failed solve is diagnosed)
    result = feasible((1.0 + backoff) * hi, probe=False) if backoff > 0 else best
    if result is None:  # the backed-off problem should be easier; fall back on the last feasible one
        result = best
    result.gamma_opt = hi
    result.gamma_opt_accurate = False
    result.notes.append(f"gamma by bisection on feasibility: smallest feasible gamma {hi:.5g} "
                        f"within {rel_tol:.0%} ({solves} solves); controller at {1 + backoff:.3g} times it")
    return result


def _fmt_c(z) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def _check_region(min_damping, max_real_part, max_frequency) -> dict:
    region = {}
    if min_damping is not None:
        if not (np.isfinite(min_damping) and 0 < min_damping < 1):
            raise SynthesisError(f"min_damping must be in (0, 1), not {min_damping!r}")
        region["min_damping"] = float(min_damping)
    if max_real_part is not None:
        if not (np.isfinite(max_real_part) and max_real_part < 0):
            raise SynthesisError(f"max_real_part must be a negative number, not {max_real_part!r}")
        region["max_real_part"] = float(max_real_part)
    if max_frequency is not None:
        if not (np.isfinite(max_frequency) and max_frequency > 0):
            raise SynthesisError(f"max_frequency must be a positive number, not {max_frequency!r}")
        region["max_frequency"] = float(max_frequency)
    return region


def _region_violation(lam: complex, region: dict) -> str:
    if "min_damping" in region:
        # the array form, as for the closed-loop poles in _verify: numpy's |z| of an array
        # can differ in the last bit from a scalar's
        z = damping_ratio([lam], at_origin=0.0)[0]
        if z < region["min_damping"]:
            return f"min_damping = {region['min_damping']:g} (its damping is {z:.4g})"
    if "max_real_part" in region and lam.real >= region["max_real_part"]:
        return f"max_real_part = {region['max_real_part']:g}"
    if "max_frequency" in region and abs(lam) >= region["max_frequency"]:
        return f"max_frequency = {region['max_frequency']:g} rad/s (|s| = {abs(lam):.4g})"
    return ""


def _solver_options(solver: str, user: dict | None, kind: str) -> dict:
    if solver.upper() == "CLARABEL":
        # The controller solve is a feasibility problem: only primal
        # feasibility matters (its point is re-checked with margins and the
        # controller verified independently), so its duality-gap tolerance
        # is relaxed: the sector-LMI problems otherwise stall on the gap with their primal residuals
        # already below the tolerance (docs/design.md, decision D18).
        # solver_tol_scale(): 1, unless the design's reproducibility check perturbs the
        # tolerances (core/perturbation.py)
        scale = solver_tol_scale()
        gap = (SOLVER_TOL if kind != "feas" else FEAS_GAP_TOL) * scale
        tol = SOLVER_TOL * scale
        opts = {"tol_gap_abs": gap, "tol_gap_rel": gap, "tol_feas": tol,
                "tol_infeas_abs": tol, "tol_infeas_rel": tol,
                "max_iter": SOLVER_MAX_ITER}
    else:
        opts = {}
    opts.update(user or {})
    return opts


def _is_disturbance_feedforward(A, B1, C2, D21) -> bool:
    """D21 square invertible and A - B1 D21^-1 C2 Hurwitz (module docstring)."""
    if D21.shape[0] != D21.shape[1]:
        return False
    s = np.linalg.svd(D21, compute_uv=False)
    if s[-1] <= 1e-8 * max(1.0, s[0]):
        return False
    At = A - B1 @ np.linalg.solve(D21, C2)
    return bool(np.max(np.linalg.eigvals(At).real) < -1e-9 * max(1.0, np.linalg.norm(A, 2)))


def _gramian_scaling(A, B1, C1) -> np.ndarray:
    """Diagonal state scaling t with t_i^4 = (Wc_ii + 1) / (Wo_ii + 1) (module docstring)."""
    n = A.shape[0]
    ev = np.linalg.eigvals(A)
    shift = 0.0
    if np.max(ev.real) > -1e-9:
        # Unstable or marginal part: Gramians of a left-shifted A (a heuristic
        # for scaling only; never used as a certificate).
        shift = np.max(ev.real) + 1e-3 * max(1.0, np.max(np.abs(ev)))
    As = A - shift * np.eye(n)
    try:
        Wc = sla.solve_continuous_lyapunov(As, -B1 @ B1.T)
        Wo = sla.solve_continuous_lyapunov(As.T, -C1.T @ C1)
        t = ((np.abs(np.diag(Wc)) + 1.0) / (np.abs(np.diag(Wo)) + 1.0)) ** 0.25
    except (np.linalg.LinAlgError, ValueError):  # pragma: no cover - Hurwitz As
        return np.ones(n)
    if not np.all(np.isfinite(t)):
        return np.ones(n)
    return np.clip(t, 1e-4, 1e4)


class _Lmi:
    """The SDPs of one (u/y-normalized) plant, solved in the scalings of _SCALINGS."""

    def __init__(self, data, region, strictness, solver, user_opts):
        self.data = data
        self.region = region
        self.delta = float(strictness)
        self.solver = solver
        self.user_opts = user_opts
        self.opts = _solver_options(solver, user_opts, "min")
        A, B1, _, C1, *_ = data
        self._t = {"none": np.ones(A.shape[0]), "gramian": _gramian_scaling(A, B1, C1)}
        self.last_solution = None
        self.last_scaling = None

    def _scaled(self, name):
        t = self._t[name]
        A, B1, B2, C1, C2, D11, D12, D21 = self.data
        Ti = 1.0 / t
        return ((A * t) * Ti[:, None], B1 * Ti[:, None], B2 * Ti[:, None], C1 * t, C2 * t,
                D11, D12, D21)

    def run(self, kind: str, gamma_fixed: float | None, var_bound=None) -> SolveReport:
        stage = {"fi": "gamma-opt (full information, Y -> inf)", "min": "gamma-opt (full LMI)",
                 "feas": "controller"}[kind]
        self.opts = _solver_options(self.solver, self.user_opts, kind)
        attempts: list[str] = []
        inaccurate = None
        infeasible = None
        for name in _SCALINGS[kind]:
            data = self._scaled(name)
            try:
                prob, v, lmis = self._build(kind, data, gamma_fixed, var_bound)
                rep, raw_status = self._solve(prob, v, lmis, stage, name, gamma_fixed, kind)
            except _SolveFailed as exc:
                attempts.append(f"{name} scaling: {exc}")
                continue
            if rep.status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
                infeasible = infeasible or (name, raw_status)
                attempts.append(f"{name} scaling: infeasible ({raw_status})")
                continue
            if rep.status == cp.OPTIMAL:
                rep.attempts = attempts
                self.last_solution = {k: _value(x) for k, x in v.items()}
                self.last_scaling = self._t[name]
                return rep
            # optimal_inaccurate: keep the first, try the other scaling.
            attempts.append(f"{name} scaling: {raw_status} (residuals {rep.primal_residual}, "
                            f"{rep.dual_residual})")
            if inaccurate is None:
                inaccurate = (rep, {k: _value(x) for k, x in v.items()}, name)
        if kind != "feas" and inaccurate is not None:
            rep, sol, name = inaccurate
            small = (rep.primal_residual is None or
                     max(rep.primal_residual, rep.dual_residual) <= ALMOST_SOLVED_RESIDUAL)
            if small:
                rep.attempts = [a for a in attempts if not a.startswith(name)]
                self.last_solution, self.last_scaling = sol, self._t[name]
                return rep
        what = f" at gamma = {gamma_fixed:.6g}" if gamma_fixed is not None else ""
        reg = (" with the pole region " + ", ".join(f"{k} = {val:g}" for k, val in self.region.items())
               if self.region else "")
        if infeasible is not None and inaccurate is None:
            hint = ("; gamma is below the achievable optimum" if gamma_fixed is not None else "")
            if kind == "feas" and gamma_fixed is not None and var_bound is not None:
                hint += f" or var_bound = {var_bound:g} is too tight"
            raise LMIInfeasibleError(f"the H-infinity LMIs{what}{reg} are infeasible (solver "
                                     f"{self.solver}: {infeasible[1]}){hint}")
        raise SolverInaccurateError(
            f"LMI {stage}{what}{reg}: solver {self.solver} did not meet its tolerance "
            f"{self.opts.get('tol_feas', 'default')} in any scaling ({'; '.join(attempts)}); "
            f"no controller returned (a larger backoff gives a better conditioned problem)")

    def _build(self, kind, data, gamma_fixed, var_bound):
        A, B1, B2, C1, C2, D11, D12, D21 = data
        n, nw, nu = A.shape[0], B1.shape[1], B2.shape[1]
        nz, ny = C1.shape[0], C2.shape[0]
        d = self.delta
        In, Iw, Iz = np.eye(n), np.eye(nw), np.eye(nz)
        g2 = cp.Variable(name="g2") if gamma_fixed is None else gamma_fixed**2
        X = cp.Variable((n, n), symmetric=True, name="X")
        Ch = cp.Variable((nu, n), name="Chat")
        cons, lmis = [], []
        if kind == "fi":
            # Full-information LMI (the Y -> infinity limit of the DF case).
            L = cp.Variable((nu, nw), name="L")
            AX = A @ X + B2 @ Ch
            M21 = (B1 + B2 @ L).T
            M31 = C1 @ X + D12 @ Ch
            M32 = D11 + D12 @ L
            H = cp.bmat([[AX + AX.T, M21.T, M31.T], [M21, -Iw, M32.T], [M31, M32, -g2 * Iz]])
            cons += [(H + H.T) / 2 << -d * np.eye(H.shape[0]), X >> d * In, g2 >= 0]
            lmis += [(H, -1), (X, +1)]
            v = dict(X=X, Ch=Ch, L=L, g2=g2)
            obj = cp.Minimize(g2)
            return cp.Problem(obj, cons), v, lmis
        Y = cp.Variable((n, n), symmetric=True, name="Y")
        Ah = cp.Variable((n, n), name="Ahat")
        Bh = cp.Variable((n, ny), name="Bhat")
        Dh = cp.Variable((nu, ny), name="Dhat")
        AX = A @ X + B2 @ Ch
        AYd = Y @ A + Bh @ C2
        M21 = Ah + (A + B2 @ Dh @ C2).T
        M31 = (B1 + B2 @ Dh @ D21).T
        M32 = (Y @ B1 + Bh @ D21).T
        M41 = C1 @ X + D12 @ Ch
        M42 = C1 + D12 @ Dh @ C2
        M43 = D11 + D12 @ Dh @ D21
        H = cp.bmat([
            [AX + AX.T, M21.T, M31.T, M41.T],
            [M21, AYd + AYd.T, M32.T, M42.T],
            [M31, M32, -Iw, M43.T],
            [M41, M42, M43, -g2 * Iz],
        ])
        Xc = cp.bmat([[X, In], [In, Y]])
        cons += [(H + H.T) / 2 << -d * np.eye(H.shape[0]), (Xc + Xc.T) / 2 >> d * np.eye(2 * n)]
        lmis += [(H, -1), (Xc, +1)]
        Acl = cp.bmat([[AX, A + B2 @ Dh @ C2], [Ah, AYd]])
        if "max_real_part" in self.region:
            a = -self.region["max_real_part"]
            F = Acl + Acl.T + 2 * a * Xc
            cons.append((F + F.T) / 2 << -d * np.eye(2 * n))
            lmis.append((F, -1))
        if "min_damping" in self.region:
            th = math.acos(self.region["min_damping"])
            s, c = math.sin(th), math.cos(th)
            F = cp.bmat([[s * (Acl + Acl.T), c * (Acl - Acl.T)],
                         [c * (Acl.T - Acl), s * (Acl + Acl.T)]])
            cons.append((F + F.T) / 2 << -d * np.eye(4 * n))
            lmis.append((F, -1))
        if "max_frequency" in self.region:
            r = self.region["max_frequency"]
            F = cp.bmat([[-r * Xc, Acl], [Acl.T, -r * Xc]])
            cons.append((F + F.T) / 2 << -d * np.eye(4 * n))
            lmis.append((F, -1))
        if var_bound is not None and kind == "feas":
            rho = float(var_bound)
            Theta = cp.bmat([[Ah, Bh], [Ch, Dh]])
            Nb = cp.bmat([[rho * np.eye(n + nu), Theta], [Theta.T, rho * np.eye(n + ny)]])
            cons += [X << rho * In, Y << rho * In, (Nb + Nb.T) / 2 >> 0]
        if kind == "min":
            cons.append(g2 >= 0)
            obj = cp.Minimize(g2)
        else:
            # Pure feasibility: the interior-point solver ends at some strictly
            # feasible point, not one the problem defines (module docstring, D23).
            obj = cp.Minimize(0)
        v = dict(X=X, Y=Y, Ah=Ah, Bh=Bh, Ch=Ch, Dh=Dh, g2=g2)
        return cp.Problem(obj, cons), v, lmis

    def _solve(self, prob, v, lmis, stage, scaling, gamma_fixed, kind):
        t0 = time.perf_counter()
        r_prim = r_dual = gap = None
        iters = None
        if self.solver.upper() == "CLARABEL":
            try:
                data, chain, inv = prob.get_problem_data(cp.CLARABEL, solver_opts=self.opts)
            except cp.error.SolverError as exc:  # pragma: no cover
                raise _SolveFailed(str(exc)) from None
            t1 = time.perf_counter()
            raw = chain.solver.solve_via_data(data, False, False, self.opts)
            t2 = time.perf_counter()
            raw_status = str(raw.status)
            try:
                with warnings.catch_warnings():
                    # cvxpy warns on AlmostSolved; the status is handled here.
                    warnings.simplefilter("ignore", UserWarning)
                    prob.unpack_results(raw, chain, inv)
            except cp.error.SolverError:
                raise _SolveFailed(f"solver stopped with {raw_status}") from None
            r_prim, r_dual = float(raw.r_prim), float(raw.r_dual)
            gap = float(abs(raw.obj_val - raw.obj_val_dual))
            iters = int(raw.iterations)
            setup, solve_t = t1 - t0, t2 - t1
        else:
            t1 = time.perf_counter()
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", UserWarning)
                    prob.solve(solver=self.solver, **self.opts)
            except cp.error.SolverError as exc:
                raise _SolveFailed(str(exc)) from None
            t2 = time.perf_counter()
            st = prob.solver_stats
            iters = st.num_iters if st is not None else None
            solve_t = (st.solve_time or (t2 - t1)) if st is not None else t2 - t1
            setup = (t2 - t0) - solve_t
            raw_status = prob.status
        status = prob.status
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE, cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            raise _SolveFailed(f"solver status {raw_status}")
        if status in (cp.INFEASIBLE, cp.INFEASIBLE_INACCURATE):
            rep = SolveReport(stage, scaling, status, math.nan, iters, solve_t, setup, r_prim,
                              r_dual, gap, math.nan)
            return rep, raw_status
        margin = math.inf
        for F, sign in lmis:
            Fv = np.asarray(F.value, float)
            Fv = (Fv + Fv.T) / 2
            ev = np.linalg.eigvalsh(Fv)
            margin = min(margin, float(-ev[-1] if sign < 0 else ev[0]))
        if gamma_fixed is None:
            g = math.sqrt(max(float(v["g2"].value), 0.0))
        else:
            g = float(gamma_fixed)
        rep = SolveReport(stage, scaling, status, g, iters, solve_t, setup, r_prim, r_dual, gap,
                          margin)
        return rep, raw_status


class _SolveFailed(Exception):
    pass


def _value(x):
    if isinstance(x, (cp.Variable, cp.Expression)):
        return np.asarray(x.value, float)
    return x


def _reconstruct(v, A, B2, C2):
    """Controller from the LMI variables (module docstring), in the LMI's coordinates."""
    X, Y = v["X"], v["Y"]
    X, Y = (X + X.T) / 2, (Y + Y.T) / 2
    n = X.shape[0]
    Ah = np.asarray(v["Ah"], float).reshape(n, n)
    Bh = np.asarray(v["Bh"], float).reshape(n, -1)
    Ch = np.asarray(v["Ch"], float).reshape(-1, n)
    Dh = np.asarray(v["Dh"], float).reshape(Ch.shape[0], Bh.shape[1])
    IXY = np.eye(n) - X @ Y
    U, s, Vt = np.linalg.svd(IXY)
    cond = float(s[0] / s[-1]) if s[-1] > 0 else math.inf
    # M N' = I - XY with M = U sqrt(s), N = V sqrt(s): both factors equally
    # conditioned.
    rs = np.sqrt(s)
    M = U * rs
    N = Vt.T * rs
    Dk = Dh
    Ck = np.linalg.solve(M, (Ch - Dk @ C2 @ X).T).T
    Bk = np.linalg.solve(N, Bh - Y @ B2 @ Dk)
    rhs = Ah - N @ Bk @ C2 @ X - Y @ B2 @ Ck @ M.T - Y @ (A + B2 @ Dk @ C2) @ X
    Ak = np.linalg.solve(M, np.linalg.solve(N, rhs).T).T
    return Ak, Bk, Ck, Dk, cond


def _d22_correction(Ak, Bk, Ck, Dk, D22):
    # The LMI controller K0 is for y0 = y - D22 u; close that inner loop:
    # u = K0 (y - D22 u)  ->  u = (I + Dk D22)^-1 (Ck xk + Dk y).
    nu = Dk.shape[0]
    Di = np.linalg.inv(np.eye(nu) + Dk @ D22)
    A2 = Ak - Bk @ D22 @ Di @ Ck
    B2_ = Bk @ (np.eye(D22.shape[0]) - D22 @ Di @ Dk)
    return A2, B2_, Di @ Ck, Di @ Dk


def _balanced_ss(Ak, Bk, Ck, Dk) -> ct.StateSpace:
    """The controller in a TB01ID-balanced realization (same transfer function)."""
    import slycot

    n = Ak.shape[0]
    try:
        _, Ab, Bb, Cb, _ = slycot.tb01id(n, Bk.shape[1], Ck.shape[0], 0.0,
                                         Ak.copy(), Bk.copy(), Ck.copy(), job="A")
    except Exception:  # noqa: BLE001 - balancing is cosmetic: keep the unbalanced realization
        Ab, Bb, Cb = Ak, Bk, Ck
    return ct.ss(Ab, Bb, Cb, Dk)
