"""Balanced truncation from low-rank Gramian factors, for large sparse state matrices (issue 17).

:func:`interarea.design.linear.reduction.balanced_truncation` (SLICOT AB09MD)
works on dense matrices: a real Schur form and dense Lyapunov solutions,
``O(n^3)`` time and ``O(n^2)`` memory. That stays the reference and the
design's path. For thousands of states this module solves the two Lyapunov
equations of the stable part in low-rank form and truncates from the factors.

Method
------
1. **Kept modes, separated first** (as :mod:`.reduction` does): every mode with
   ``Re(s) >= -stability_margin`` is carried over exactly. They are found by
   ARPACK on the Cayley transform ``(A - sigma I)^-1 (A + sigma I)``
   (``sigma`` = 2 pi rad/s, one real LU), whose eigenvalues
   ``mu = (lambda + sigma) / (lambda - sigma)`` of largest modulus are the
   modes nearest the imaginary axis and beyond it: ``|mu| >= 1 - 2 m / sigma``
   for every mode with ``Re >= -m``, so once the smallest ``|mu|`` found is
   below that bound none is missed, anywhere in the plane (``k`` is doubled
   until then). ``certify=False`` searches only the eigenvalues nearest
   ``s = 0`` (cheaper; an unstable swing elsewhere is then not found and the
   ADI below cannot converge, which it says). Eigenvectors are refined and
   checked by :func:`.band_eigs.refined_pairs`. With real right and left bases
   ``V``, ``W`` (``W^T V = I``) the kept part is ``(W^T A V, W^T B, C V)``
   and the stable part is the system projected by ``Pi = I - V W^T``, which
   commutes with ``A``.
2. **Low-rank Gramians** of the stable part, ``A P + P A^T + B_s B_s^T = 0``
   and ``A^T Q + Q A + C_s^T C_s = 0``, by the low-rank ADI iteration
   (:func:`lyap_lowrank`) with self-generated projection shifts (Ritz values
   of ``A`` on the latest columns of the factor), complex shifts handled in
   real arithmetic (Benner, Kuerschner and Saak, 2013/2014). It stops when the
   ADI residual estimate ``||W||^2 / ||B||^2`` is below ``tol``; the residual
   ``||A Z Z^T + Z Z^T A^T + B B^T||_2 / ||B B^T||_2`` is then computed
   independently from a QR factorization of ``[A Z, Z, B]`` and must be below
   ``tol`` too -- or, where rounding alone leaves more (a Gramian much larger
   than ``B B^T / ||A||``), its backward error below ``BACKWARD_TOL`` -- else
   the Gramian has not converged (``strict``: UserError). An estimate that
   grows past ``DIVERGED`` ends the iteration: an unstable mode was left in.
3. **Square-root truncation** from ``P ~ Zc Zc^T``, ``Q ~ Zo Zo^T``:
   ``Zo^T Zc = U S V^T``; the Hankel singular values are ``S``;
   ``T_r = Zc V_r S_r^(-1/2)``, ``T_l = Zo U_r S_r^(-1/2)``, reduced stable part
   ``(T_l^T A T_r, T_l^T B, C T_r)``, the kept part beside it, ``D`` kept.

The error bound ``2 sum(hsv[r:])`` is that of balanced truncation, here over
the Hankel singular values the factors resolve: an approximation of the
classical bound, as good as the Gramians (the residuals are reported). Only
``method="truncate"`` (what the design uses); no equilibration (the Hankel
singular values do not depend on the state scaling).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from interarea.core.errors import UserError
from interarea.design.linear import band_eigs as be
from interarea.design.linear.reduction import DEFAULT_STABILITY_MARGIN, Reduction

#: Relative Lyapunov residual ||A Z Z^T + Z Z^T A^T + B B^T||_2 / ||B B^T||_2 at convergence.
RESIDUAL_TOL = 1e-10
#: Backward error ||R||_2 / (2 ||A||_1 ||Z Z^T||_2 + ||B B^T||_2) that counts as converged to rounding
#: when the residual relative to ||B B^T|| cannot reach RESIDUAL_TOL (a Gramian much larger than
#: B B^T / ||A||: slow modes, rounding of A Z Z^T alone is then above it).
BACKWARD_TOL = 1e-13
#: A residual estimate above this (relative to ||B B^T||) means the iteration diverges.
DIVERGED = 1e8
#: Largest number of ADI linear solves per Gramian.
MAX_SOLVES = 1500
#: Columns of the factor whose Ritz values give the next shifts.
PROJECTION_COLUMNS = 24
#: Columns of the factor are truncated at this singular value relative to the largest: P = Z Z^T
#: changes by its square, ~1e-16 relative, at rounding.
COMPRESS_TOL = 1e-8
#: Eigenvalues asked first by the kept-mode search, and the most it asks.
K_KEPT = 6
K_KEPT_MAX = 96
#: Residual tolerance of a kept mode's eigenpair, relative to ||A||_1 (a backward error).
KEPT_RESIDUAL_TOL = 1e-10
#: The Cayley transform's shift (rad/s): the middle of the electromechanical band, 1 Hz.
CAYLEY_SHIFT = 2 * np.pi


@dataclass
class LowRankGramian:
    """A low-rank factor ``Z`` of a Lyapunov solution, ``P ~ Z Z^T``, with its checks.

    Attributes
    ----------
    z : ndarray (n, r)
    residual : float
        ``||A Z Z^T + Z Z^T A^T + B B^T||_2 / ||B B^T||_2``, computed independently of the iteration.
    residual_estimate : float
        The ADI's own estimate ``||W||_2^2 / ||B||_2^2`` at its last step.
    backward_error : float
        ``||R||_2 / (2 ||A||_1 ||Z Z^T||_2 + ||B B^T||_2)``: the residual against what rounding leaves.
    solves : int
        Linear solves (one per real shift or complex pair).
    shifts : ndarray of complex
    converged : bool
        The estimate at most ``tol``, and the residual at most ``tol`` or the backward error at most
        ``BACKWARD_TOL`` (converged to rounding).
    tol : float
    notes : list of str
    """

    z: np.ndarray
    residual: float
    residual_estimate: float
    backward_error: float
    solves: int
    shifts: np.ndarray
    converged: bool
    tol: float
    notes: list = field(default_factory=list)


@dataclass
class LowRankReduction(Reduction):
    """A :class:`~interarea.design.linear.reduction.Reduction` made from low-rank Gramians.

    ``hsv`` holds the Hankel singular values the factors resolve, ``error_bound``
    ``2 sum(hsv[n_stable_kept:])`` over them; ``controllability`` and
    ``observability`` are the two factors with their residuals.
    """

    controllability: LowRankGramian | None = None
    observability: LowRankGramian | None = None


# ---------------------------------------------------------------------------------------------


def lyap_lowrank(a, b, *, tol: float = RESIDUAL_TOL, max_solves: int = MAX_SOLVES,
                 projector=None, shift_floor: float | None = None, strict: bool = True) -> LowRankGramian:
    """Low-rank ADI for ``A P + P A^T + B B^T = 0``: ``P ~ Z Z^T`` (module docstring, step 2).

    Parameters
    ----------
    a : ndarray or scipy sparse matrix (n, n), real
        Stable on the range of ``projector`` (all of it when there is none).
    b : ndarray (n, m)
    tol : float
        Relative residual at convergence.
    max_solves : int
    projector : callable, optional
        ``X -> Pi X`` onto an A-invariant subspace on which A is stable (the stable part); applied
        to B and to every iterate.
    shift_floor : float, optional
        Shifts get ``Re(p) <= -shift_floor`` (away from kept modes near zero); default
        ``1e-10 ||A||_1``.
    strict : bool
        Raise UserError when the residual does not reach ``tol``.

    Returns
    -------
    LowRankGramian
    """
    op = _RealOperator(a)
    n = op.n
    bb = np.asarray(b, float).reshape(n, -1)
    proj = projector or (lambda x: x)
    bb = proj(bb)
    nb = float(np.linalg.norm(bb, 2)) ** 2
    if nb == 0.0:
        return LowRankGramian(np.zeros((n, 0)), 0.0, 0.0, 0.0, 0, np.zeros(0, complex), True, tol,
                              ["B is zero (on the stable part): P = 0"])
    floor = float(shift_floor) if shift_floor is not None else 1e-10 * op.norm1
    w = bb.copy()
    cols: list[np.ndarray] = []
    used: list[complex] = []
    pending = _ritz_shifts(op, _krylov_basis(op, bb, proj, 6), floor)
    last = 0
    est = 1.0
    solves = 0
    notes: list[str] = []
    while solves < max_solves:
        if not pending:
            zc = np.hstack(cols)
            take = zc[:, max(last, zc.shape[1] - PROJECTION_COLUMNS):] if zc.shape[1] > last else zc[:, -1:]
            last = zc.shape[1]
            pending = _ritz_shifts(op, np.linalg.qr(take)[0], floor)
            if not pending:
                notes.append("no stable Ritz value for a new shift")
                break
        p = pending.pop(0)
        solves += 1
        used.append(p)
        if p.imag == 0.0:
            v = proj(op.solve_shifted(p.real, w))
            w = w - 2.0 * p.real * v
            cols.append(np.sqrt(-2.0 * p.real) * v)
        else:
            v = proj(op.solve_shifted(p, w))
            g = 2.0 * np.sqrt(-p.real)
            d = p.real / p.imag
            vr, vi = v.real, v.imag
            w = w + g * g * (vr + d * vi)
            cols.append(g * (vr + d * vi))
            cols.append(g * np.sqrt(d * d + 1.0) * vi)
        nw = float(np.linalg.norm(w, 2))
        est = (nw / np.sqrt(nb)) ** 2 if nw < 1e100 else np.inf
        if not est < DIVERGED:
            notes.append(f"the iteration diverged (residual estimate {est:.1e} after {solves} solves): "
                         f"an unstable mode left in the stable part?")
            est = np.inf
            break
        if est <= tol:
            break
    z = _compress(np.hstack(cols)) if cols and np.isfinite(est) else np.zeros((n, 0))
    r_abs = _lyap_residual(op, z, bb) if np.isfinite(est) else np.inf
    res = r_abs / nb
    pz = float(np.linalg.norm(z, 2)) ** 2 if z.size else 0.0
    backward = r_abs / (2.0 * op.norm1 * pz + nb)
    converged = bool(est <= tol and (res <= tol or backward <= BACKWARD_TOL))
    if not converged:
        notes.append(f"not converged: residual {res:.2e} (estimate {est:.2e}, backward error {backward:.1e}) "
                     f"after {solves} solves, tolerance {tol:g}")
    elif res > tol:
        notes.append(f"residual {res:.2e} above {tol:g} but at rounding: backward error {backward:.1e} "
                     f"(||Z Z^T|| = {pz / nb:.3g} ||B B^T||)")
    out = LowRankGramian(z=z, residual=float(res), residual_estimate=est, backward_error=float(backward),
                         solves=solves,
                         shifts=np.array(used, complex), converged=converged, tol=float(tol), notes=notes)
    if strict and not converged:
        raise UserError("low-rank Lyapunov solve did not converge: " + notes[-1])
    return out


@dataclass
class KeptPart:
    """The modes with ``Re >= -stability_margin``, as a real invariant subspace.

    ``v``, ``w``: real bases (n, nk) with ``w^T v = I`` spanning the right and left invariant
    subspaces; ``eigenvalues``: the modes (conjugates included); ``residual``: the largest
    ``||A v - v (w^T A v)||`` relative to ``||A||_1``.
    """

    eigenvalues: np.ndarray
    v: np.ndarray
    w: np.ndarray
    residual: float
    notes: list = field(default_factory=list)

    def projector(self, transpose: bool = False):
        """``X -> (I - V W^T) X`` (or its transpose ``X -> (I - W V^T) X``)."""
        v, w = (self.w, self.v) if transpose else (self.v, self.w)
        if not v.shape[1]:
            return lambda x: x
        return lambda x: x - v @ (w.T @ x)


def kept_part(a, stability_margin: float = DEFAULT_STABILITY_MARGIN, *, k: int = K_KEPT,
              certify: bool = True, cayley_shift: float = CAYLEY_SHIFT) -> KeptPart:
    """Find the kept modes (module docstring, step 1) and their real invariant subspaces.

    Parameters
    ----------
    a : ndarray or scipy sparse matrix
    stability_margin : float
    k : int
        Eigenvalues asked first (doubled while the search may hold more kept modes).
    certify : bool
        Search the whole plane by the Cayley transform (default); else only the ``k`` eigenvalues
        nearest ``s = 0`` (cheaper, misses an unstable swing: the ADI then fails, saying so).
    cayley_shift : float
        The Cayley transform's ``sigma`` (rad/s), about the band's middle.

    Raises
    ------
    UserError
        A search that did not converge, or more kept modes than it can hold.
    """
    op = _RealOperator(a)
    n = op.n
    scale = op.norm1
    margin = float(stability_margin)
    notes: list[str] = []
    k = int(min(max(k, 1), n - 2))
    while True:
        if certify:
            lam0, vec0, complete = _cayley_search(op, float(cayley_shift), k, margin)
            lam, vr, wl, fails = be.refined_pairs(op.a, lam0, vec0, tol=KEPT_RESIDUAL_TOL, scale=scale)
            how = f"Cayley transform at sigma = {cayley_shift:g}, the {k} eigenvalues of largest |mu|"
        else:
            lam, vr, wl, radius, fails = be.nearest_eigenpairs(op.a, 1e-7j * max(1.0, margin), k,
                                                               tol=KEPT_RESIDUAL_TOL, scale=scale)
            complete = not (len(lam) and np.all(lam.real >= -margin))
            how = f"the {k} eigenvalues nearest s = 0 (radius {radius:.3g}; not certified elsewhere)"
        if fails:
            raise UserError("the kept-mode search did not converge: " + "; ".join(fails[:3]))
        if complete:
            break
        if k >= min(n - 2, K_KEPT_MAX):
            raise UserError(f"more than {k} modes may have Re >= -{margin:g}: the kept-mode search cannot "
                            f"hold them all")
        k = min(2 * k, n - 2, K_KEPT_MAX)
    keep = lam.real >= -margin
    notes.append(f"{int(keep.sum())} kept modes, from {how}")
    lams, vs, ws = list(lam[keep]), list(vr[:, keep].T), list(wl[:, keep].T)
    # Real bases: a real eigenvalue gives one real vector, a complex one (Im > 0 or < 0) its real and
    # imaginary parts; a conjugate pair found on both sides is taken once.
    basis_v, basis_w, eig = [], [], []
    seen: list[complex] = []
    for lam_i, v_i, w_i in zip(lams, vs, ws):
        if any(abs(lam_i - s) <= 1e-8 * max(1.0, abs(s)) or abs(np.conj(lam_i) - s) <= 1e-8 * max(1.0, abs(s))
               for s in seen):
            continue
        seen.append(lam_i)
        if abs(lam_i.imag) <= 1e-10 * max(1.0, abs(lam_i)):
            v_i = v_i * np.exp(-1j * np.angle(v_i[np.argmax(np.abs(v_i))]))
            w_i = w_i * np.exp(-1j * np.angle(w_i[np.argmax(np.abs(w_i))]))
            basis_v.append(v_i.real)
            basis_w.append(w_i.real)
            eig.append(complex(lam_i.real))
        else:
            basis_v += [v_i.real, v_i.imag]
            basis_w += [w_i.real, w_i.imag]
            eig += [complex(lam_i), complex(np.conj(lam_i))]
    n = op.n
    if not basis_v:
        return KeptPart(np.zeros(0, complex), np.zeros((n, 0)), np.zeros((n, 0)), 0.0, notes)
    v = np.array(basis_v).T
    w = np.array(basis_w).T
    m = w.T @ v
    if np.linalg.cond(m) > 1e10:
        raise UserError("the kept modes' left and right bases are (nearly) orthogonal: a defective kept mode")
    w = w @ np.linalg.inv(m).T                                  # W^T V = I
    ak = w.T @ (op.a @ v)
    res = float(np.linalg.norm(op.a @ v - v @ ak, 1) / (scale * max(np.linalg.norm(v, 1), 1e-300)))
    if res > 1e3 * KEPT_RESIDUAL_TOL:
        raise UserError(f"the kept modes do not span an invariant subspace (residual {res:.1e})")
    return KeptPart(np.array(eig, complex), v, w, res, notes)


def lowrank_balanced_truncation(sys, order: int, *, stability_margin: float = DEFAULT_STABILITY_MARGIN,
                                tol: float = RESIDUAL_TOL, max_solves: int = MAX_SOLVES,
                                certify: bool = True, strict: bool = True) -> LowRankReduction:
    """Balanced truncation from low-rank Gramians, keeping the modes with ``Re >= -stability_margin``.

    Parameters
    ----------
    sys : control.StateSpace, or a tuple (A, B, C, D)
        Continuous time; in a tuple ``A`` may be a scipy sparse matrix.
    order : int
        Order of the result, kept modes included (as in
        :func:`~interarea.design.linear.reduction.balanced_truncation`).
    stability_margin : float
    tol, max_solves : float, int
        Of each Lyapunov solve (:func:`lyap_lowrank`).
    certify : bool
        Of the kept-mode search (:func:`kept_part`): the whole plane (default) or near zero only.
    strict : bool
        Raise UserError when a Gramian does not converge (default); else return the reduction
        with ``converged`` False on the Gramian and a note.

    Returns
    -------
    LowRankReduction
        ``sys`` is a dense python-control StateSpace (kept part first).
    """
    a, b, c, d = _abcd(sys)
    n = a.shape[0]
    order = int(order)
    if order < 0:
        raise UserError(f"order must be >= 0, not {order}")
    margin = float(stability_margin)
    if not (np.isfinite(margin) and margin >= 0):
        raise UserError(f"stability_margin must be finite and >= 0, not {stability_margin!r}")
    kept = kept_part(a, margin, certify=certify)
    nk = kept.v.shape[1]
    if order < nk:
        raise UserError(f"order {order} is below the {nk} modes with Re >= -{margin:g} that are kept unreduced; "
                        f"ask for order >= {nk}")
    floor = max(10.0 * margin, 1e-10 * _RealOperator(a).norm1)
    gc = lyap_lowrank(a, b, tol=tol, max_solves=max_solves, projector=kept.projector(), shift_floor=floor,
                      strict=strict)
    at = a.T.tocsc() if sp.issparse(a) else a.T
    go = lyap_lowrank(at, c.T, tol=tol, max_solves=max_solves, projector=kept.projector(transpose=True),
                      shift_floor=floor, strict=strict)
    notes = list(kept.notes)
    notes.append(f"controllability Gramian: rank {gc.z.shape[1]}, {gc.solves} solves, residual {gc.residual:.1e}")
    notes.append(f"observability Gramian: rank {go.z.shape[1]}, {go.solves} solves, residual {go.residual:.1e}")
    notes += gc.notes + go.notes
    u, s, vt = np.linalg.svd(go.z.T @ gc.z, full_matrices=False)
    resolved = s > np.finfo(float).eps * max(n, 1) * (s[0] if len(s) else 0.0)
    hsv = s[resolved]
    ns = order - nk
    if ns > len(hsv):
        notes.append(f"order {order} asks for {ns} stable states but the factors resolve {len(hsv)} Hankel "
                     f"singular values: order {nk + len(hsv)}")
        ns = len(hsv)
    sr = hsv[:ns]
    tr = gc.z @ vt[:ns].T / np.sqrt(sr)
    tl = go.z @ u[:, :ns] / np.sqrt(sr)
    bs = kept.projector()(b)
    ar, br, cr = tl.T @ (a @ tr), tl.T @ bs, c @ tr
    ak, bk, ck = kept.w.T @ (a @ kept.v), kept.w.T @ b, c @ kept.v
    red = ct.ss(sla.block_diag(ak, ar), np.vstack([bk, br]), np.hstack([ck, cr]), d)
    if 0 < ns < len(hsv) and abs(hsv[ns - 1] - hsv[ns]) <= 1e-6 * hsv[ns - 1]:
        notes.append(f"Hankel singular values {ns} and {ns + 1} are equal ({hsv[ns]:.4g}): the truncation "
                     f"splits a pair and is not unique")
    bound = float(2.0 * np.sum(hsv[ns:]))
    return LowRankReduction(sys=red, order=nk + ns, order_full=n, n_kept=nk, kept_poles=kept.eigenvalues,
                            hsv=hsv, n_stable_kept=ns, error_bound=bound, method="truncate",
                            stability_margin=margin, notes=notes, controllability=gc, observability=go)


# ---------------------------------------------------------------------------------------------


class _RealOperator:
    """A real (dense or sparse) A: products, shifted solves ``(A + p I)^{-1}``, its 1-norm."""

    def __init__(self, a):
        if sp.issparse(a):
            self.sparse = True
            self.a = sp.csc_matrix(a, dtype=float)
            data = self.a.data
            self.norm1 = float(spla.norm(self.a, 1))
        else:
            self.sparse = False
            self.a = np.asarray(a, dtype=float)
            data = self.a
            self.norm1 = float(np.linalg.norm(self.a, 1)) if self.a.size else 0.0
        if self.a.ndim != 2 or self.a.shape[0] != self.a.shape[1]:
            raise UserError(f"A must be square, not {self.a.shape}")
        if not np.all(np.isfinite(data)):
            raise UserError("A has non-finite entries")
        self.n = self.a.shape[0]

    def __matmul__(self, x):
        return self.a @ x

    def solve_shifted(self, p, rhs):
        if self.sparse:
            m = self.a + p * sp.identity(self.n, dtype=complex if isinstance(p, complex) else float,
                                         format="csc")
            lu = spla.splu(sp.csc_matrix(m))
            return lu.solve(rhs.astype(m.dtype))
        m = self.a + p * np.eye(self.n)
        return sla.lu_solve(sla.lu_factor(m, check_finite=False), rhs.astype(m.dtype), check_finite=False)


def _cayley_search(op: _RealOperator, sigma: float, k: int, margin: float):
    """The k eigenvalues of largest |mu| of the Cayley transform ``(A - sigma I)^-1 (A + sigma I)``.

    ``mu = (lambda + sigma) / (lambda - sigma)`` has ``|mu| >= 1`` exactly when ``Re(lambda) >= 0``,
    and ``|mu| >= 1 - 2 m / sigma`` for every ``lambda`` with ``Re(lambda) >= -m``. So when the
    smallest ``|mu|`` found is below that, no eigenvalue with ``Re >= -m`` was left out: the search
    is complete (the third value returned), over the whole plane.
    """
    n = op.n
    if op.sparse:
        lu = spla.splu(sp.csc_matrix(op.a - sigma * sp.identity(n, format="csc")))
        solve = lu.solve
    else:
        f = sla.lu_factor(op.a - sigma * np.eye(n), check_finite=False)

        def solve(x):
            return sla.lu_solve(f, x, check_finite=False)

    cay = spla.LinearOperator((n, n), matvec=lambda x: solve(op.a @ x + sigma * x), dtype=float)
    v0 = np.random.default_rng(0).standard_normal(n)
    try:
        mu, vec = spla.eigs(cay, k=k, which="LM", ncv=min(n, max(2 * k + 1, 40)), tol=0.0, v0=v0)
    except spla.ArpackNoConvergence as exc:
        raise UserError(f"the kept-mode search (ARPACK on the Cayley transform) did not converge: "
                        f"{len(exc.eigenvalues)} of {k} eigenvalues") from None
    lam = sigma * (mu + 1.0) / (mu - 1.0)
    complete = bool(np.min(np.abs(mu)) < 1.0 - 2.0 * margin / sigma) or k >= n - 2
    return lam, vec, complete


def _krylov_basis(op: _RealOperator, b, proj, steps: int) -> np.ndarray:
    """An orthonormal basis of span{B, A B, ..., A^steps B} (projected), for the first shifts."""
    q, _ = np.linalg.qr(b)
    basis = [q]
    for _ in range(steps):
        x = proj(op @ basis[-1])
        for u in basis:
            x = x - u @ (u.T @ x)
        for u in basis:                       # twice is enough (Kahan-Parlett)
            x = x - u @ (u.T @ x)
        nx = np.linalg.norm(x)
        if nx < 1e-12 * np.linalg.norm(b):
            break
        basis.append(np.linalg.qr(x)[0])
    return np.hstack(basis)


def _ritz_shifts(op: _RealOperator, u: np.ndarray, floor: float) -> list[complex]:
    """Ritz values of A on span(U) as ADI shifts: in the left half plane (mirrored if not), one of each
    conjugate pair, real part at most ``-floor``."""
    r = np.linalg.eigvals(u.T @ (op @ u))
    r = r[np.isfinite(r)]
    r = np.where(r.real > 0, -np.conj(r), r)
    out = []
    for x in r:
        if x.imag < 0:
            continue
        re = min(x.real, -floor)
        out.append(complex(re, 0.0) if abs(x.imag) <= 1e-12 * abs(x) else complex(re, x.imag))
    return out


def _compress(z: np.ndarray) -> np.ndarray:
    """Z with the same Z Z^T up to rounding and independent columns (QR, then an SVD of R)."""
    q, r = np.linalg.qr(z)
    u, s, _ = np.linalg.svd(r, full_matrices=False)
    keep = s > COMPRESS_TOL * s[0] if len(s) else np.zeros(0, bool)
    return q @ (u[:, keep] * s[keep])


def _lyap_residual(op: _RealOperator, z: np.ndarray, b: np.ndarray) -> float:
    """||A Z Z^T + Z Z^T A^T + B B^T||_2, from a QR of [A Z, Z, B] (no n x n matrix formed)."""
    r, m = z.shape[1], b.shape[1]
    q, rr = np.linalg.qr(np.hstack([op @ z, z, b]))
    j = np.zeros((2 * r + m, 2 * r + m))
    j[:r, r:2 * r] = np.eye(r)
    j[r:2 * r, :r] = np.eye(r)
    j[2 * r:, 2 * r:] = np.eye(m)
    core = rr @ j @ rr.T
    return float(np.max(np.abs(np.linalg.eigvalsh(0.5 * (core + core.T)))))


def _abcd(sys):
    if isinstance(sys, (ct.StateSpace, ct.TransferFunction)):
        if sys.dt not in (0, None):
            raise UserError(f"balanced truncation here is for continuous-time systems, not dt = {sys.dt}")
        ss = ct.ss(sys)
        a, b, c, d = (np.asarray(x, float) for x in (ss.A, ss.B, ss.C, ss.D))
    else:
        try:
            a, b, c, d = sys
        except (TypeError, ValueError):
            raise UserError("expected a control.StateSpace or a tuple (A, B, C, D)") from None
        a = sp.csc_matrix(a, dtype=float) if sp.issparse(a) else np.asarray(a, float)
        b, c = np.atleast_2d(np.asarray(b, float)), np.atleast_2d(np.asarray(c, float))
        d = np.asarray(d, float).reshape(c.shape[0], b.shape[1])
    n = a.shape[0]
    if b.shape[0] != n or c.shape[1] != n:
        raise UserError(f"A is {a.shape}, B {b.shape}, C {c.shape}: sizes do not match")
    for mat, label in ((b, "B"), (c, "C"), (d, "D")):
        if not np.all(np.isfinite(mat)):
            raise UserError(f"matrix {label} has a non-finite entry")
    return a, b, c, d
