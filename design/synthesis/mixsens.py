"""Mixed-sensitivity S/KS weights and the generalized plant of the paper's Fig. 7.

Output-disturbance rejection (Chaudhuri et al. 2003, Section IV): a
disturbance ``d`` adds to the plant output, the controller measures the
disturbed output, and the regulated outputs are the weighted output and the
weighted control::

    y  = G u + d              (measured, the controller's input)
    z1 = W1 y                 (z1 = W1 S d)
    z2 = W2 u                 (z2 = W2 K S d)

Sign convention
---------------
The controller always closes the loop as ``u = K y``. With
``feedback="positive"`` (the default, the paper's convention) ``y = G u + d``,
so ``S = (I - G K)^-1``; with ``feedback="negative"`` (python-control's
``augw``, Skogestad & Postlethwaite) ``y = d - G u``, so ``S = (I + G K)^-1``.
The choice is stored in :attr:`GeneralizedPlant.feedback`, carried into every
synthesis result, and every helper that closes a loop between ``G`` and ``K``
(:func:`plant_loop`, :func:`interarea.design.synthesis.ctrlreduce.scale_gain_for_damping`)
takes the same argument. A controller designed for one convention is turned
into the other by changing its sign.

Weight poles on the imaginary axis
----------------------------------
A weight's states are driven by the signals it weighs but are not seen by
the measurement ``y``: they are modes of the closed loop that no controller
can move. A pure integrator in a weight (the paper's W2 has one) is
therefore an undetectable mode on the imaginary axis and no stabilizing
controller exists for the generalized plant (the Riccati and the LMI
conditions both fail). :func:`mixsens_plant` moves every weight pole on the
imaginary axis (``|Re(p)| <= 1e-9 max(1, |p|)``) to ``Re(p) = -eps``
(``s -> s + eps`` on those factors of the denominator; other poles are not
touched) and says so in :attr:`GeneralizedPlant.notes`. The weight then
differs from the requested one only below about ``eps`` rad/s.
"""

# scipy, slycot: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import control as ct
import numpy as np

from interarea.core.errors import UserError

#: The paper's scale factor on both weights (Section V, eqs. (20)-(21)).
PAPER_SCALE = 0.8475
#: Default shift of imaginary-axis weight poles (rad/s): two decades below
#: the inter-area band (1-5 rad/s), so the shifted weight is the paper's
#: weight there; why not smaller: docs/design.md, decision D18.
DEFAULT_EPS = 1e-2
#: A weight pole with |Re(p)| <= this * max(1, |p|) is on the imaginary axis
#: (shifted); one with Re(p) above it is unstable (refused).
_AXIS_TOL = 1e-9

FEEDBACK_CONVENTIONS = ("positive", "negative")


@dataclass
class WeightShift:
    """One weight pole moved off the imaginary axis."""

    weight: str
    channel: int
    pole: complex
    shifted_to: complex


@dataclass
class GeneralizedPlant:
    """The S/KS generalized plant ``P`` with its partition and provenance.

    Attributes
    ----------
    P : control.StateSpace
        Inputs ``[d; u]``, outputs ``[z1; z2; y]``; states ``[x_G; x_W1; x_W2]``.
    nmeas : int
        Number of measurements ``y`` (the last outputs of ``P``).
    ncon : int
        Number of controls ``u`` (the last inputs of ``P``).
    G, W1, W2 : control.StateSpace
        The plant and the weights as used (after any integrator shift);
        ``W1`` is ``p x p`` and ``W2`` is ``m x m`` block diagonal.
    feedback : str
        ``"positive"`` (``S = (I - G K)^-1``) or ``"negative"``
        (``S = (I + G K)^-1``); the controller is always ``u = K y``.
    eps : float
        The integrator shift used (rad/s).
    shifts : list of WeightShift
        Every weight pole that was moved.
    notes : list of str
        Human-readable statements about the set-up (shifts, singularity of
        the problem); carried into the synthesis report.
    """

    P: ct.StateSpace
    nmeas: int
    ncon: int
    G: ct.StateSpace
    W1: ct.StateSpace
    W2: ct.StateSpace
    feedback: str = "positive"
    eps: float = DEFAULT_EPS
    shifts: list[WeightShift] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def nstates(self) -> tuple[int, int, int]:
        """State counts ``(n_G, n_W1, n_W2)``."""
        return self.G.nstates, self.W1.nstates, self.W2.nstates


def paper_weights(scale: float = PAPER_SCALE, integrator_shift: float | None = None):
    """The paper's weights (20)-(21).

    ``W1(s) = scale (99 s + 11400) / (s^2 + 156 s + 12504)`` (low-pass on
    the disturbed output) and
    ``W2(s) = scale (0.1055 s^2 + 0.037 s + 0.0094) / (s (s + 0.002)^2)``
    (on the control; it has a pure integrator and is strictly proper, so
    the problem is singular: ``D12 = 0``).

    Parameters
    ----------
    scale : float
        The common scale factor; the paper's is 0.8475.
    integrator_shift : float, optional
        If given, W2's integrator ``1/s`` becomes ``1/(s + integrator_shift)``.
        By default the weights are returned exactly as printed and
        :func:`mixsens_plant` does the shift (and records it).

    Returns
    -------
    W1, W2 : control.TransferFunction
    """
    scale = _positive_finite(scale, "weight scale")
    W1 = ct.tf([99.0 * scale, 11400.0 * scale], [1.0, 156.0, 12504.0])
    den2 = np.polymul([1.0, 0.0], np.polymul([1.0, 0.002], [1.0, 0.002]))
    W2 = ct.tf(scale * np.array([0.1055, 0.037, 0.0094]), den2)
    if integrator_shift is not None:
        eps = _positive_finite(integrator_shift, "integrator_shift")
        W2, _ = _shift_siso(W2, eps, "W2", 0)
    return W1, W2


def shift_weight_poles(W, eps: float = DEFAULT_EPS, name: str = "W"):
    """Move the imaginary-axis poles of a SISO weight to ``Re(p) = -eps``.

    Parameters
    ----------
    W : SISO LTI system or scalar
        The weight.
    eps : float
        The shift (rad/s), > 0.
    name : str
        Used in messages.

    Returns
    -------
    W_shifted : control.TransferFunction
    shifts : list of WeightShift

    Raises
    ------
    UserError
        If the weight is unstable (a pole with ``Re(p) > 0`` that is not a
        numerical zero) or not SISO.
    """
    eps = _positive_finite(eps, "eps")
    tf = _as_siso_tf(W, name)
    return _shift_siso(tf, eps, name, 0)


def mixsens_plant(
    G,
    W1=None,
    W2=None,
    *,
    eps: float = DEFAULT_EPS,
    feedback: str = "positive",
    minimal: bool = True,
    input_disturbance: float | None = None,
) -> GeneralizedPlant:
    """Build the S/KS generalized plant of the paper's Fig. 7.

    Parameters
    ----------
    G : LTI system (``p`` outputs, ``m`` inputs)
        The plant, continuous time.
    W1 : SISO LTI, scalar, or sequence of ``p`` SISO weights, optional
        Weight on the disturbed output (``z1 = W1 S d``); a single SISO
        weight is used on every output. Default: the paper's (20).
    W2 : SISO LTI, scalar, or sequence of ``m`` SISO weights, optional
        Weight on the control (``z2 = W2 K S d``). Default: the paper's (21).
    eps : float
        Shift (rad/s) for weight poles on the imaginary axis; see the module
        docstring. Default 1e-2.
    feedback : {"positive", "negative"}
        Sign convention of the loop (module docstring). Default "positive",
        the paper's ``S = (I - G K)^-1``.
    minimal : bool
        Remove the modes of ``G`` with ``Re >= -1e-5`` that ``u`` does not
        excite or ``y`` does not see (PBH test, relative tolerance 1e-8),
        and list them in the notes. Such a mode does not change ``G(s)``
        but is a fixed mode of the loop on the imaginary axis, which makes
        the H-infinity problem unsolvable. Example: the reduced 68-bus plant
        keeps the common-speed mode at ``s = 0`` exactly
        (:mod:`.reduction`), and its residue in a line flow is ~1e-13.
        Other modes are left alone. Default True.
    input_disturbance : float, optional
        Weight ``w_i`` of a second disturbance ``d_i`` entering at the plant
        input (``G (u + w_i d_i)``), seen through the same W1. It adds the
        term ``w_i W1 S G`` to ``T_zd``, which peaks at every lightly damped
        plant mode that the loop does not damp: with output disturbances
        alone the S/KS optimum simply cancels such modes (their poles become
        zeros of S), which is the classic failure of S/KS on lightly damped
        plants (Skogestad and Postlethwaite, Multivariable Feedback Control,
        2nd ed., sec. 9.3). Default None: the paper's set-up, ``d`` only.

    Returns
    -------
    GeneralizedPlant
        ``P`` with inputs ``[d (p); u (m)]`` and outputs
        ``[z1 (p); z2 (m); y (p)]``.

    Raises
    ------
    UserError
        A plant that is not continuous time or not finite, weights of the
        wrong size, an unstable weight.
    """
    if feedback not in FEEDBACK_CONVENTIONS:
        raise UserError(f"feedback must be 'positive' or 'negative', not {feedback!r}")
    eps = _positive_finite(eps, "eps")
    Gs = _as_ss(G, "G")
    p, m = Gs.noutputs, Gs.ninputs
    removed_note = None
    if minimal and Gs.nstates:
        Gs, removed, resid = drop_hidden_axis_modes(Gs)
        if removed:
            removed_note = (f"plant: {len(removed)} mode(s) on or near the imaginary axis that u does "
                            f"not excite or y does not see removed (G(s) changes by a residue of "
                            f"{resid:.1e} at most): " + ", ".join(_fmt_c(z) for z in removed[:6])
                            + (" ..." if len(removed) > 6 else ""))
    if W1 is None or W2 is None:
        pw1, pw2 = paper_weights()
        W1 = pw1 if W1 is None else W1
        W2 = pw2 if W2 is None else W2

    shifts: list[WeightShift] = []
    W1s = _diag_weight(W1, p, "W1", eps, shifts)
    W2s = _diag_weight(W2, m, "W2", eps, shifts)

    sg = 1.0 if feedback == "positive" else -1.0
    Ag, Bg, Cg, Dg = (np.asarray(x, float) for x in (Gs.A, Gs.B, Gs.C, Gs.D))
    A1, B1w, C1w, D1w = (np.asarray(x, float) for x in (W1s.A, W1s.B, W1s.C, W1s.D))
    A2, B2w, C2w, D2w = (np.asarray(x, float) for x in (W2s.A, W2s.B, W2s.C, W2s.D))
    ng, n1, n2 = Ag.shape[0], A1.shape[0], A2.shape[0]
    Z = np.zeros
    # y = d + sg (Cg xg + Dg u); W1 is driven by y, W2 by u.
    A = np.block([
        [Ag, Z((ng, n1)), Z((ng, n2))],
        [sg * B1w @ Cg, A1, Z((n1, n2))],
        [Z((n2, ng)), Z((n2, n1)), A2],
    ])
    Bd = np.vstack([Z((ng, p)), B1w, Z((n2, p))])
    Bu = np.vstack([Bg, sg * B1w @ Dg, B2w])
    Cz1 = np.hstack([sg * D1w @ Cg, C1w, Z((p, n2))])
    Cz2 = np.hstack([Z((m, ng)), Z((m, n1)), C2w])
    Cy = np.hstack([sg * Cg, Z((p, n1)), Z((p, n2))])
    D = np.block([
        [D1w, sg * D1w @ Dg],
        [Z((m, p)), D2w],
        [np.eye(p), sg * Dg],
    ])
    if input_disturbance is not None:
        wi = _positive_finite(input_disturbance, "input_disturbance")
        # d_i enters like u into G (and so into W1 through y), but not into W2.
        Bdi = wi * np.vstack([Bg, sg * B1w @ Dg, Z((n2, m))])
        Ddi = wi * np.vstack([sg * D1w @ Dg, Z((m, m)), sg * Dg])
        Bd = np.hstack([Bd, Bdi])
        D = np.hstack([D[:, :p], Ddi, D[:, p:]])
    P = ct.ss(A, np.hstack([Bd, Bu]), np.vstack([Cz1, Cz2, Cy]), D)

    notes = [
        f"S/KS output-disturbance rejection (Fig. 7): y = d {'+' if sg > 0 else '-'} G u, "
        f"z1 = W1 y, z2 = W2 u; controller u = K y, "
        f"S = (I {'-' if sg > 0 else '+'} G K)^-1 ({feedback} feedback)",
        f"states: {ng} plant + {n1} W1 + {n2} W2 = {A.shape[0]}",
    ]
    if input_disturbance is not None:
        notes.append(f"input disturbance d_i (weight {input_disturbance:g}) at the plant input: "
                     f"T_zd gains the term W1 S G, so lightly damped plant modes must be damped, "
                     f"not cancelled")
    if removed_note:
        notes.append(removed_note)
    for s in shifts:
        notes.append(
            f"{s.weight}[{s.channel}] pole {_fmt_c(s.pole)} shifted to {_fmt_c(s.shifted_to)} "
            f"(eps = {eps:g} rad/s): a weight pole on the imaginary axis is a fixed, "
            f"undetectable mode that no controller can stabilize"
        )
    D12 = D[: p + m, -m:]
    if np.linalg.matrix_rank(D12) < m:
        notes.append(
            "D12 has rank < m (a strictly proper W2): singular H-infinity problem; the "
            "optimal gamma is an infimum approached by ever faster, larger controllers, "
            "so back off gamma (lmi_hinf(..., backoff=...)); Riccati hinfsyn does not apply"
        )
    return GeneralizedPlant(P=P, nmeas=p, ncon=m, G=Gs, W1=W1s, W2=W2s,
                            feedback=feedback, eps=eps, shifts=shifts, notes=notes)


def plant_loop(G, K, feedback: str = "positive") -> ct.StateSpace:
    """The closed loop of ``G`` and ``u = K y`` in the given convention.

    With ``feedback="positive"`` the loop is ``y = G u``, ``u = K y``; with
    ``"negative"``, ``y = -G u`` seen by ``K`` (``u = -K y_G``). The system
    returned maps an input added at the plant input to the plant output; its
    poles are the closed-loop poles either way.

    Parameters
    ----------
    G, K : LTI systems
    feedback : {"positive", "negative"}

    Returns
    -------
    control.StateSpace
    """
    if feedback not in FEEDBACK_CONVENTIONS:
        raise UserError(f"feedback must be 'positive' or 'negative', not {feedback!r}")
    sign = 1 if feedback == "positive" else -1
    return ct.feedback(_as_ss(G, "G"), _as_ss(K, "K"), sign=sign)


def modal_plant(modes: Sequence[tuple[float, float, complex]], real_poles=(), d: float = 0.0):
    """A SISO plant from modal data: a sum of second-order and first-order terms.

    ``G(s) = sum_k (r_k / (s - l_k) + conj(r_k) / (s - conj(l_k))) + sum_j c_j / (s - p_j) + d``
    with ``l_k = 2 pi f_k (-zeta_k + j sqrt(1 - zeta_k^2))``. Useful to build
    a power-system-like plant with lightly damped modes for tests and
    benchmarks, and to check a reduced plant against its modal data.

    Parameters
    ----------
    modes : sequence of (f_hz, zeta, residue)
        Natural frequency (Hz), damping ratio (0 < zeta < 1) and complex
        residue of each oscillatory mode.
    real_poles : sequence of (pole, residue)
        Real poles (rad/s, < 0) with real residues.
    d : float
        Feedthrough.

    Returns
    -------
    control.StateSpace
        A real block-diagonal (modal) realization of order
        ``2 len(modes) + len(real_poles)``.
    """
    blocks_A, blocks_B, blocks_C = [], [], []
    for f_hz, zeta, r in modes:
        if not (f_hz > 0 and 0 < zeta < 1):
            raise UserError(f"mode (f={f_hz} Hz, zeta={zeta}) needs f > 0 and 0 < zeta < 1")
        wn = 2 * np.pi * f_hz
        sig, wd = -zeta * wn, wn * np.sqrt(1 - zeta**2)
        r = complex(r)
        # Real 2x2 block [[sig, wd], [-wd, sig]] with input [0; 1]; choose the
        # output so that the residue at sig + j wd is r.
        blocks_A.append(np.array([[sig, wd], [-wd, sig]]))
        blocks_B.append(np.array([[0.0], [1.0]]))
        # C (sI - A)^-1 B for this block: residue at l = sig + j wd equals
        # (c1 * (j/2) ... ) solved generically below.
        blocks_C.append(_residue_to_c(sig, wd, r))
    for pole, res in real_poles:
        if not pole < 0:
            raise UserError(f"real pole {pole} must be < 0")
        blocks_A.append(np.array([[float(pole)]]))
        blocks_B.append(np.array([[1.0]]))
        blocks_C.append(np.array([[float(res)]]))
    if not blocks_A:
        raise UserError("modal_plant needs at least one mode or real pole")
    from scipy.linalg import block_diag

    A = block_diag(*blocks_A)
    B = np.vstack(blocks_B)
    C = np.hstack(blocks_C)
    return ct.ss(A, B, C, [[float(d)]])


# --------------------------------------------------------------------------
# helpers


#: Plant modes with Re >= -this (rad/s) are tested for being hidden (the
#: stability margin of :mod:`.reduction`).
_HIDDEN_MARGIN = 1e-5
#: Relative PBH tolerance for a hidden plant mode.
_HIDDEN_PBH_TOL = 1e-8


def drop_hidden_axis_modes(G):
    """Remove the near-axis modes of ``G`` that are uncontrollable or unobservable.

    A mode with ``Re >= -1e-5`` is hidden when the PBH test finds it
    uncontrollable from all inputs or unobservable from all outputs
    (smallest singular value of ``[A - lam I, B]`` or ``[A - lam I; C]``
    below 1e-8 times the norm of ``[A, B]`` or ``[A; C]``). The hidden
    eigenvalues are moved to the leading block of an ordered real Schur
    form, decoupled from the rest by a Sylvester equation, and that block is
    dropped, which leaves ``G(s)`` unchanged up to the dropped residues.

    Parameters
    ----------
    G : control.StateSpace

    Returns
    -------
    G_visible : control.StateSpace
        ``G`` itself when nothing is hidden.
    removed : list of complex
        The removed eigenvalues.
    residue : float
        ``||C1|| ||B1||`` of the dropped block: how much ``G(s)`` can change
        (1e-13 for the common-speed mode of the 68-bus plant).
    """
    G = ct.ss(G)
    import scipy.linalg as sla

    A, B, C, D = (np.asarray(x, float) for x in (G.A, G.B, G.C, G.D))
    n = A.shape[0]
    nb = max(np.linalg.norm(np.hstack([A, B]), 2), 1e-300)
    nc = max(np.linalg.norm(np.vstack([A, C]), 2), 1e-300)
    flagged = []
    for lam in np.linalg.eigvals(A):
        if lam.real < -_HIDDEN_MARGIN:
            continue
        M = A - lam * np.eye(n)
        sb = np.linalg.svd(np.hstack([M, B]), compute_uv=False)[-1]
        sc = np.linalg.svd(np.vstack([M, C]), compute_uv=False)[-1]
        if sb < _HIDDEN_PBH_TOL * nb or sc < _HIDDEN_PBH_TOL * nc:
            flagged.append(complex(lam))
    if not flagged or len(flagged) == n:
        return G, [], 0.0
    fl = np.array(flagged)

    def pick(x, y=0.0):
        z = complex(x, y)
        return bool(np.min(abs(fl - z)) <= 1e-9 * max(1.0, abs(z)))

    T, Z, k = sla.schur(A, output="real", sort=pick)
    if k != len(flagged) or k == n:
        return G, [], 0.0
    Bt, Ct = Z.T @ B, C @ Z
    T11, T12, T22 = T[:k, :k], T[:k, k:], T[k:, k:]
    # [I X; 0 I] block-diagonalizes: T11 X - X T22 = -T12.
    X = sla.solve_sylvester(T11, -T22, -T12)
    B1 = Bt[:k] - X @ Bt[k:]
    C2 = Ct[:, k:] + Ct[:, :k] @ X
    resid = float(np.linalg.norm(Ct[:, :k], 2) * np.linalg.norm(B1, 2))
    return ct.ss(T22, Bt[k:], C2, D), sorted(flagged, key=lambda c: (c.real, c.imag)), resid


def _residue_to_c(sig, wd, r):
    A = np.array([[sig, wd], [-wd, sig]])
    B = np.array([[0.0], [1.0]])
    lam = sig + 1j * wd
    # Residue of c (sI-A)^-1 B at lam is c v w^H B with right/left eigenvectors
    # normalized w^H v = 1; linear in c: r = c @ (v (w^H B)).
    ev, V = np.linalg.eig(A)
    k = int(np.argmin(abs(ev - lam)))
    W = np.linalg.inv(V)
    g = V[:, k] * (W[k, :] @ B[:, 0])  # residue = c @ g
    # c real: r = c @ g, two real equations (Re, Im) in two unknowns.
    M = np.array([g.real, g.imag])
    c = np.linalg.solve(M, np.array([r.real, r.imag]))
    return c.reshape(1, 2)


def _positive_finite(x, name):
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be a number, not {x!r}") from None
    if not np.isfinite(v) or v <= 0:
        raise UserError(f"{name} must be a finite positive number, not {x!r}")
    return v


def _as_ss(sys, name) -> ct.StateSpace:
    if np.isscalar(sys) or isinstance(sys, (int, float, np.ndarray)):
        arr = np.atleast_2d(np.asarray(sys, float))
        return ct.ss([], [], [], arr) if arr.size else ct.ss([], [], [], [[0.0]])
    if not isinstance(sys, (ct.StateSpace, ct.TransferFunction)):
        raise UserError(f"{name} must be a control.StateSpace, TransferFunction or scalar, "
                        f"not {type(sys).__name__}")
    if sys.dt not in (0, None):
        raise UserError(f"{name} must be continuous time (dt = 0), not dt = {sys.dt}")
    ss = ct.ss(sys)
    for mat, label in ((ss.A, "A"), (ss.B, "B"), (ss.C, "C"), (ss.D, "D")):
        if not np.all(np.isfinite(np.asarray(mat, float))):
            raise UserError(f"{name}: matrix {label} has a non-finite entry")
    return ss


def _as_siso_tf(W, name) -> ct.TransferFunction:
    if np.isscalar(W):
        v = float(W)
        if not np.isfinite(v):
            raise UserError(f"{name} must be finite, not {W!r}")
        return ct.tf([v], [1.0])
    if not isinstance(W, (ct.StateSpace, ct.TransferFunction)):
        raise UserError(f"{name} must be a SISO LTI system or a scalar, not {type(W).__name__}")
    if W.ninputs != 1 or W.noutputs != 1:
        raise UserError(f"{name} must be SISO (got {W.noutputs}x{W.ninputs}); "
                        f"give MIMO diagonal weights as a list of SISO weights")
    if W.dt not in (0, None):
        raise UserError(f"{name} must be continuous time (dt = 0), not dt = {W.dt}")
    return ct.tf(W)


def _shift_siso(tf: ct.TransferFunction, eps: float, name: str, channel: int):
    num = np.atleast_1d(np.asarray(tf.num[0][0], float))
    den = np.atleast_1d(np.asarray(tf.den[0][0], float))
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise UserError(f"{name} has a non-finite coefficient")
    # Strip leading zeros so that np.roots sees the true degree.
    den = np.trim_zeros(den, "f")
    num = np.trim_zeros(num, "f") if np.any(num) else np.array([0.0])
    if len(num) > len(den):
        raise UserError(f"{name} is improper (numerator degree {len(num) - 1} > "
                        f"denominator degree {len(den) - 1}); a state-space weight must be proper")
    poles = np.roots(den)
    shifts: list[WeightShift] = []
    new_poles = []
    for pole in poles:
        tol = _AXIS_TOL * max(1.0, abs(pole))
        if pole.real > tol:
            raise UserError(f"{name} has an unstable pole at {_fmt_c(pole)}; weights must be stable")
        if pole.real >= -tol:
            q = complex(-eps, pole.imag)
            shifts.append(WeightShift(name, channel, complex(pole), complex(q)))
            new_poles.append(q)
        else:
            new_poles.append(pole)
    if not shifts:
        return ct.tf(num, den), shifts
    # Rebuild the denominator from the poles: only the shifted factors change
    # (s - p) -> (s - p + eps); the other roots are reused as computed.
    new_den = den[0] * np.real(np.poly(new_poles))
    return ct.tf(num, new_den), shifts


def _diag_weight(W, size, name, eps, shifts) -> ct.StateSpace:
    if isinstance(W, (list, tuple)):
        if len(W) != size:
            raise UserError(f"{name}: {len(W)} weights given for {size} channels")
        items = list(W)
    elif isinstance(W, (ct.StateSpace, ct.TransferFunction)) and (W.ninputs, W.noutputs) != (1, 1):
        if (W.ninputs, W.noutputs) != (size, size):
            raise UserError(f"{name} is {W.noutputs}x{W.ninputs}, expected {size}x{size} or SISO")
        ws = _as_ss(W, name)
        unstable = [p for p in ws.poles() if p.real >= -_AXIS_TOL * max(1.0, abs(p))]
        if unstable:
            raise UserError(f"{name} (MIMO) has a pole on or right of the imaginary axis "
                            f"({_fmt_c(unstable[0])}); "
                            f"give diagonal weights as a list of SISO weights so they can be shifted")
        return ws
    else:
        items = [W] * size
    parts = []
    for k, w in enumerate(items):
        tf, sh = _shift_siso(_as_siso_tf(w, f"{name}[{k}]"), eps, name, k)
        shifts.extend(sh)
        parts.append(_balanced_realization(tf))
    out = parts[0]
    for part in parts[1:]:
        out = ct.append(out, part)
    return out


def _balanced_realization(tf) -> ct.StateSpace:
    """A stable SISO weight in balanced coordinates (SLICOT AB09AD, no truncation).

    The companion form python-control builds from a transfer function has
    state scales that differ by the powers of the pole magnitudes (1e-3 to
    1e2 rad/s for the paper's weights); balanced states make the weight's
    Gramians equal and diagonal, which keeps the LMI variables well scaled.
    """
    import slycot

    ss = ct.ss(tf)
    n = ss.nstates
    if n == 0:
        return ss
    A, B, C = (np.array(x, float) for x in (ss.A, ss.B, ss.C))
    try:
        nr, Ar, Br, Cr, _ = slycot.ab09ad("C", "B", "N", n, 1, 1, A, B, C, nr=n, tol=0.0)
    except Exception:  # noqa: BLE001 - AB09AD only fails on unstable input: keep it as it is
        return ss
    return ct.ss(Ar[:nr, :nr], Br[:nr, :], Cr[:, :nr], np.asarray(ss.D, float))


def _fmt_c(z) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"
