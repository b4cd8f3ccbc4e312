"""The eigenvalues of A in the electromechanical band, by shift-invert Arnoldi (issue 17).

:mod:`.modal` takes a dense ``eig`` of the whole state matrix, ``O(n^3)``: right
for the 68-bus plant (128 states), not for grids with thousands of states.
The modes of interest lie in one region of the complex plane, though: the
electromechanical band, 0.1-2 Hz, lightly to moderately damped. This module
finds the eigenvalues of A in that region, with right and left eigenvectors
(scaled ``w^H v = 1`` as :mod:`.modal` has them, for participation factors
and residues), from sparse LU factorizations and Arnoldi iterations only.

Method
------
The **region** is ``2 pi f_lo <= Im(lambda) <= 2 pi f_hi`` and
``zeta_min <= zeta <= zeta_max`` with ``zeta = -Re(lambda) / |lambda|``: a
trapezoid bounded by two rays of constant damping and two lines of constant
frequency (the upper half plane; the conjugates are implied). A bound on the
damping is needed to make the region finite; the default ``(-0.2, 0.5)``
holds every lightly damped swing, unstable ones included.

1. **Cells and shifts**: the region is cut into cells, first about square
   ones over ``n_shifts`` strips of the band; each cell is a convex
   quadrilateral (its sides are lines of constant frequency and rays of
   constant damping). A shift ``sigma`` at the cell's centre: ARPACK
   (``scipy.sparse.linalg.eigs``, complex arithmetic, ``sigma``, ``tol = 0``:
   machine precision) finds the ``k`` eigenvalues nearest ``sigma``, so every
   eigenvalue within the distance ``r`` of the farthest of them is known (the
   shift's *trusted disk*).
2. **Coverage**: a convex cell lies in a disk when its four corners do. A
   cell inside some trusted disk is done; one that is not is split in two
   across its longer side and each half gets its own shift (unless a disk
   already holds it), down to ``max_depth`` splits or ``max_shifts`` shifts.
   A cell left uncovered is a failure: reported, never passed over.
3. **Merging**: eigenvalues found from several shifts are grouped when they
   agree to ``CLUSTER_TOL`` (relative); a group keeps as many eigenvectors as
   it has independent ones (pivoted QR), so a repeated eigenvalue keeps its
   whole eigenspace and a duplicate is dropped.
4. **Left eigenvectors** from the same LU: ARPACK runs again on its
   conjugate transpose, ``(A^H - conj(sigma) I)^-1``, and its eigenvectors
   are matched to the right ones by eigenvalue. The eigenvalue is then the
   two-sided Rayleigh quotient ``w^H A v / w^H v`` and the left vectors are
   scaled (for a repeated eigenvalue: made biorthogonal) to ``w^H v = 1``. A
   pair without a matched left vector, or one that fails the check below, is
   refined by inverse iteration instead: one LU of ``A - lambda I``, two
   solves for the left vector, one for the right.
5. **Check**: every pair's residuals ``||A v - lambda v|| / ||lambda v||`` and
   ``||A^H w - conj(lambda) w|| / ||lambda w||`` must be at most
   ``RESIDUAL_TOL``; a pair above it is listed in :attr:`BandEigs.failures`
   and left out of the result. With ``strict=True`` (the default) any failure
   raises :class:`~interarea.core.errors.UserError`.

Cost: one sparse LU and two Arnoldi runs of ``O(n k^2)`` per shift (an LU
more for a pair that needs inverse iteration). The coverage argument takes
ARPACK's ``k`` eigenvalues to be the ``k`` nearest the shift, as they are for
a generic start vector (a seeded random one). The dense path of :mod:`.modal`
stays the reference and the default of the design; :func:`band_modal_analysis`
gives the same :class:`~interarea.design.linear.modal.ModalAnalysis` for the
band's modes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio, frequency_hz
from interarea.design.linear import modal

#: The electromechanical band (Hz).
BAND_HZ = (0.1, 2.0)
#: Damping ratios searched: lightly damped swings, unstable ones included.
ZETA_RANGE = (-0.2, 0.5)
#: Largest residual ||A v - lambda v|| / ||lambda v|| (and the left one) of a returned pair.
RESIDUAL_TOL = 1e-8
#: ARPACK's tolerance on each Ritz value (relative); the pairs are then refined by inverse iteration.
ARPACK_TOL = 1e-12
#: Eigenvalues closer than this (relative to |lambda|) are one eigenvalue found twice, or a repeated one.
CLUSTER_TOL = 1e-8
#: Two eigenvectors of one group are independent if pivoted QR keeps this much of the first (relative).
RANK_TOL = 1e-6
#: Eigenvalues asked of ARPACK per shift, and the initial number of strips of the band.
K_PER_SHIFT = 30
N_SHIFTS = 8
#: Splits of a cell before it counts as not covered, and a cap on the shifts.
MAX_DEPTH = 12
MAX_SHIFTS = 2000


@dataclass
class BandEigs:
    """Eigenpairs of A in a band of the upper half plane, checked.

    Attributes
    ----------
    eigenvalues : ndarray of complex, (m,)
        ``Im > 0``, by increasing frequency.
    right, left : ndarray (n, m)
        Right eigenvectors (unit 2-norm) and left ones with ``left[:, i]^H right[:, i] = 1``.
    residual_right, residual_left : ndarray (m,)
        ``||A v - lambda v|| / ||lambda v||`` and ``||A^H w - conj(lambda) w|| / ||lambda w||``.
    residual_tol : float
    band_hz, zeta_range : tuple of float
        The region searched.
    shifts : ndarray of complex
        Every shift used.
    radii : ndarray
        Their trusted radii (0 where ARPACK did not converge).
    covered : bool
        Whether the trusted disks cover the whole region.
    failures : list of str
        What did not converge or could not be checked (empty when all is well).
    notes : list of str
    """

    eigenvalues: np.ndarray
    right: np.ndarray
    left: np.ndarray
    residual_right: np.ndarray
    residual_left: np.ndarray
    residual_tol: float
    band_hz: tuple
    zeta_range: tuple
    shifts: np.ndarray
    radii: np.ndarray
    covered: bool
    failures: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """The region is covered and every pair found passed its residual check."""
        return self.covered and not self.failures

    def check(self) -> "BandEigs":
        """Raise UserError naming the failures, if any; else return self."""
        if not self.ok:
            what = list(self.failures) + ([] if self.covered else ["the band is not covered"])
            raise UserError("band eigen-analysis did not converge: " + "; ".join(what[:6])
                            + (f" (and {len(what) - 6} more)" if len(what) > 6 else ""))
        return self


def in_region(lam, band_hz=BAND_HZ, zeta_range=ZETA_RANGE) -> np.ndarray:
    """Whether each eigenvalue lies in the band's region (upper half plane only)."""
    lam = np.atleast_1d(np.asarray(lam, complex))
    w_lo, w_hi = 2 * np.pi * band_hz[0], 2 * np.pi * band_hz[1]
    zeta = damping_ratio(lam)
    return (lam.imag >= w_lo) & (lam.imag <= w_hi) & (zeta >= zeta_range[0]) & (zeta <= zeta_range[1])


def band_eigs(a, band_hz: tuple[float, float] = BAND_HZ, zeta_range: tuple[float, float] = ZETA_RANGE, *,
              k: int = K_PER_SHIFT, n_shifts: int = N_SHIFTS, tol: float = RESIDUAL_TOL,
              max_depth: int = MAX_DEPTH, max_shifts: int = MAX_SHIFTS, seed: int = 0,
              strict: bool = True) -> BandEigs:
    """Eigenvalues of ``a`` in the band, with right and left eigenvectors (module docstring).

    Parameters
    ----------
    a : ndarray or scipy sparse matrix (n, n), real or complex
    band_hz : (float, float)
        Frequencies (Hz), ``0 < f_lo < f_hi``.
    zeta_range : (float, float)
        Damping ratios, ``-1 < zeta_min < zeta_max < 1``.
    k : int
        Eigenvalues asked per shift (at most n - 2).
    n_shifts : int
        Strips of the band for the first cells.
    tol : float
        Residual tolerance of a returned pair.
    max_depth, max_shifts : int
        Splits of a cell, and shifts in all, before the region counts as not covered.
    seed : int
        Seed of ARPACK's start vectors (the result does not depend on it beyond rounding).
    strict : bool
        Raise UserError on any failure (default); else return them in ``failures``.

    Returns
    -------
    BandEigs
    """
    op = _Operator(a)
    n = op.n
    f_lo, f_hi = (float(x) for x in band_hz)
    z_lo, z_hi = (float(x) for x in zeta_range)
    if not 0 < f_lo < f_hi:
        raise UserError(f"band_hz must be 0 < f_lo < f_hi, not {band_hz}")
    if not -1 < z_lo < z_hi < 1:
        raise UserError(f"zeta_range must be -1 < zeta_min < zeta_max < 1, not {zeta_range}")
    if n < 4:
        raise UserError(f"band_eigs needs at least 4 states (ARPACK), not {n}; use modal.eigen_decomposition")
    k = int(min(max(k, 1), n - 2))
    rng = np.random.default_rng(seed)
    region = _Region(f_lo, f_hi, z_lo, z_hi)
    failures: list[str] = []
    notes: list[str] = []
    shifts: list[complex] = []
    radii: list[float] = []
    cand: list[tuple] = []

    cells = region.initial_cells(n_shifts)
    uncovered = []
    while cells:
        cell = cells.pop(0)
        corners = region.corners(cell)
        if any(np.all(np.abs(corners - sh) <= r) for sh, r in zip(shifts, radii)):
            continue
        if len(shifts) >= max_shifts or cell[4] > max_depth:
            uncovered.append(cell)
            continue
        sigma = region.centre(cell)
        lam, vec, radius, msg = _shift_invert(op, sigma, k, rng)
        shifts.append(sigma)
        radii.append(radius)
        if msg:   # its disk is not trusted (radius 0): the cell is split and covered by others, or not
            notes.append(msg)
        cand.append((lam, vec))
        if not np.all(np.abs(corners - sigma) <= radius):
            cells.extend(region.split(cell, 0.8 * radius))
    covered = not uncovered
    if covered:
        notes.append(f"{len(shifts)} shifts, k = {k}: the region is covered")
    else:
        worst = max(uncovered, key=lambda c: c[1] - c[0])
        notes.append(f"{len(uncovered)} cells of the region not covered after {len(shifts)} shifts (one at "
                     f"{_fmt(region.centre(worst))}); raise k (now {k}), max_depth or max_shifts")

    merged = _concat(cand, n)
    # Only what lies in the region, with a margin (the refined value decides), upper half plane.
    wide_band, wide_zeta = (f_lo * (1 - 1e-6), f_hi * (1 + 1e-6)), (z_lo - 1e-6, z_hi + 1e-6)
    near = in_region(merged[0], wide_band, wide_zeta)

    def wide(lam):
        return in_region(lam, wide_band, wide_zeta)[0]

    out_lam, out_v, out_w, res_r, res_l = _checked_pairs(
        op, (merged[0][near], merged[1][:, near]), wide, tol, None, failures)
    inside = [i for i, x in enumerate(out_lam) if in_region(x, (f_lo, f_hi), (z_lo, z_hi))[0]]
    out_lam, out_v, out_w = [out_lam[i] for i in inside], [out_v[i] for i in inside], [out_w[i] for i in inside]
    res_r, res_l = [res_r[i] for i in inside], [res_l[i] for i in inside]
    order = np.argsort(np.array([x.imag for x in out_lam])) if out_lam else np.zeros(0, int)
    res = BandEigs(eigenvalues=np.array(out_lam, complex)[order], right=_columns(out_v, n)[:, order],
                   left=_columns(out_w, n)[:, order],
                   residual_right=np.array(res_r)[order], residual_left=np.array(res_l)[order],
                   residual_tol=float(tol), band_hz=(f_lo, f_hi), zeta_range=(z_lo, z_hi),
                   shifts=np.array(shifts, complex), radii=np.array(radii), covered=covered,
                   failures=failures, notes=notes)
    if strict:
        res.check()
    return res


def band_modal_analysis(a, state_names: list[str], *, speed_states: dict[str, int] | None = None,
                        machine_area: dict[str, str] | None = None,
                        mechanical_states: list[int] | None = None,
                        band_hz: tuple[float, float] = BAND_HZ, zeta_range: tuple[float, float] = ZETA_RANGE,
                        inter_area_band_hz: tuple[float, float] = modal.INTER_AREA_BAND_HZ,
                        threshold: float = modal.SHAPE_THRESHOLD,
                        mech_share_min: float = modal.MECH_SHARE_MIN,
                        **kwargs) -> tuple[modal.ModalAnalysis, BandEigs]:
    """:func:`~interarea.design.linear.modal.modal_analysis` for the band's modes only.

    The same participation factors (:func:`~interarea.design.linear.modal.participation_factors`),
    mechanical share and inter-area classification, on the eigenpairs of
    :func:`band_eigs` (``kwargs`` go to it). The ``ModalAnalysis`` holds only
    those eigenpairs (``Im > 0``): ``eigenvalues``, ``right``, ``left`` and
    ``participation`` have one column per mode, and ``Mode.index`` is that column.
    """
    names = list(state_names)
    be = band_eigs(a, band_hz, zeta_range, **kwargs)
    if be.right.shape[0] != len(names):
        raise UserError(f"A has {be.right.shape[0]} states, with {len(names)} state names")
    v, w = be.right, be.left
    part = modal.participation_factors(v, w) if v.shape[1] else np.zeros((len(names), 0))
    modes = []
    for i, lam in enumerate(be.eigenvalues):
        m = modal.Mode(index=i, eigenvalue=complex(lam), damping_ratio=damping_ratio(lam),
                       freq_hz=frequency_hz(lam))
        top = np.argsort(part[:, i])[::-1][:4]
        m.dominant_states = [names[j] for j in top if part[j, i] > 0.2]
        if mechanical_states is not None:
            raw = np.abs(v[:, i] * np.conj(w[:, i]))
            m.mech_share = float(raw[list(mechanical_states)].sum() / max(raw.sum(), 1e-300))
        if speed_states and machine_area and inter_area_band_hz[0] <= m.freq_hz <= inter_area_band_hz[1]:
            # modal's own classification (a private helper of the same package: one rule, not two).
            modal._classify(m, v[:, i], speed_states, machine_area, threshold)
            if m.inter_area and m.mech_share is not None and m.mech_share < mech_share_min:
                m.inter_area = False
                m.description = (f"non-electromechanical ({m.mech_share:.0%} in angles and speeds), "
                                 f"speed shape {m.description}")
        modes.append(m)
    modes.sort(key=lambda m: (m.freq_hz, m.eigenvalue.real))
    ma = modal.ModalAnalysis(eigenvalues=be.eigenvalues, right=v, left=w, participation=part, modes=modes,
                             state_names=names)
    return ma, be


def refined_pairs(a, eigenvalues, vectors, *, tol: float = RESIDUAL_TOL, scale: float | None = None
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Approximate eigenpairs merged, refined and checked (steps 3-5 of the module docstring).

    Parameters
    ----------
    a : ndarray or scipy sparse matrix
    eigenvalues : array (m,)
    vectors : array (n, m)
        Approximate right eigenvectors (from any method).
    tol, scale
        As for :func:`nearest_eigenpairs`.

    Returns
    -------
    eigenvalues, right, left (``left^H right = I``), failures
    """
    op = _Operator(a)
    failures: list[str] = []
    lam = np.atleast_1d(np.asarray(eigenvalues, complex))
    vec = np.asarray(vectors, complex).reshape(op.n, len(lam))
    out_lam, out_v, out_w, _, _ = _checked_pairs(op, (lam, vec), lambda lam: True, tol, scale, failures)
    return np.array(out_lam, complex), _columns(out_v, op.n), _columns(out_w, op.n), failures


def nearest_eigenpairs(a, sigma: complex, k: int, *, tol: float = RESIDUAL_TOL, scale: float | None = None,
                       seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """The ``k`` eigenvalues of ``a`` nearest ``sigma`` with right and left eigenvectors, checked.

    Shift-invert Arnoldi at ``sigma``, merged, refined and checked as in
    :func:`band_eigs` (steps 3-5 of the module docstring), any half plane.

    Parameters
    ----------
    a : ndarray or scipy sparse matrix
    sigma : complex
        Not an eigenvalue of ``a`` (the LU of ``a - sigma I`` must exist).
    k : int
    tol : float
        Residual tolerance.
    scale : float, optional
        Residuals are ``||A v - lambda v|| / (scale ||v||)``; default ``|lambda|``. Pass a scale
        of A (its 1-norm) for eigenvalues near zero, where ``|lambda|`` says nothing.
    seed : int

    Returns
    -------
    eigenvalues (m,), right (n, m), left (n, m) with ``left^H right = I``, radius, failures
        ``radius``: every eigenvalue within it of ``sigma`` is among them (0 if ARPACK failed);
        ``failures``: what did not converge (those pairs are left out).
    """
    op = _Operator(a)
    if op.n < 4:
        raise UserError(f"nearest_eigenpairs needs at least 4 states (ARPACK), not {op.n}")
    k = int(min(max(k, 1), op.n - 2))
    failures: list[str] = []
    lam, vec, radius, msg = _shift_invert(op, complex(sigma), k, np.random.default_rng(seed))
    if msg:
        failures.append(msg)
    out_lam, out_v, out_w, _, _ = _checked_pairs(op, (lam, vec), lambda lam: True, tol, scale, failures)
    return np.array(out_lam, complex), _columns(out_v, op.n), _columns(out_w, op.n), float(radius), failures


# ---------------------------------------------------------------------------------------------


class _Operator:
    """A (dense or sparse) with the few operations the method needs, in complex arithmetic."""

    def __init__(self, a):
        if sp.issparse(a):
            self.sparse = True
            self.a = sp.csc_matrix(a).astype(complex)
            data = self.a.data
        else:
            self.sparse = False
            self.a = np.asarray(a, dtype=complex)
            data = self.a
        if self.a.ndim != 2 or self.a.shape[0] != self.a.shape[1]:
            raise UserError(f"A must be square, not {self.a.shape}")
        if not np.all(np.isfinite(data)):
            raise UserError("A has non-finite entries")
        self.n = self.a.shape[0]
        self.norm1 = float(spla.norm(self.a, 1)) if self.sparse else float(np.linalg.norm(self.a, 1))
        self.eye = sp.identity(self.n, dtype=complex, format="csc") if self.sparse else np.eye(self.n)

    def matvec(self, x):
        return self.a @ x

    def rmatvec(self, x):
        """A^H x."""
        return self.a.conj().T @ x

    def lu(self, mu):
        """A factorization of A - mu I: ``solve(b, trans)`` with trans "N" or "H"."""
        m = self.a - mu * self.eye
        if self.sparse:
            f = spla.splu(sp.csc_matrix(m))
            return lambda b, trans="N": f.solve(np.asarray(b, complex), trans=trans)
        f = sla.lu_factor(m, check_finite=False)
        return lambda b, trans="N": sla.lu_solve(f, b, trans=0 if trans == "N" else 2, check_finite=False)

    def residuals(self, lam, v, w, scale=None):
        """Right and left residuals relative to ``scale`` (default ``|lam|``)."""
        d = abs(lam) if scale is None else float(scale)
        rr = np.linalg.norm(self.matvec(v) - lam * v) / (d * np.linalg.norm(v))
        rl = np.linalg.norm(self.rmatvec(w) - np.conj(lam) * w) / (d * np.linalg.norm(w))
        return float(rr), float(rl)


def _shift_invert(op: _Operator, sigma: complex, k: int, rng):
    """The k eigenpairs nearest sigma (ARPACK on one LU of ``A - sigma I``).

    Returns ``(lam, vectors, radius, message)``: ``radius`` is the trusted radius (0 if ARPACK
    did not converge), ``message`` '' or what failed.
    """
    n = op.n
    try:
        solve = op.lu(sigma)
    except RuntimeError as exc:   # sigma exactly an eigenvalue
        return np.zeros(0, complex), np.zeros((n, 0), complex), 0.0, f"shift {_fmt(sigma)}: {exc}"
    opinv = spla.LinearOperator((n, n), matvec=solve, dtype=complex)
    v0 = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    try:
        lam, vec = spla.eigs(op.a, k=k, sigma=sigma, OPinv=opinv, which="LM", tol=ARPACK_TOL, v0=v0)
    except spla.ArpackNoConvergence as exc:
        lam, vec = np.asarray(exc.eigenvalues, complex), np.asarray(exc.eigenvectors, complex).reshape(n, -1)
        return lam, vec, 0.0, f"ARPACK did not converge at shift {_fmt(sigma)} ({len(lam)} of {k} pairs)"
    return lam, vec, float(np.max(np.abs(lam - sigma))), ""


def _columns(cols: list, n: int) -> np.ndarray:
    """Vectors as the columns of an (n, m) complex array."""
    return np.array(cols, complex).T if cols else np.zeros((n, 0), complex)


def _concat(cand: list[tuple], n: int):
    """The candidates ``(lam, vectors)`` of every shift as one pair."""
    if not cand:
        return np.zeros(0, complex), np.zeros((n, 0), complex)
    return np.concatenate([c[0] for c in cand]), np.hstack([c[1] for c in cand])


def _groups(lam: np.ndarray, vec: np.ndarray):
    """Candidates grouped by eigenvalue: ``(lam, independent right vectors)``."""
    if not len(lam):
        return []
    order = np.argsort(lam.imag)
    lam, vec = lam[order], vec[:, order]
    out = []
    used = np.zeros(len(lam), bool)
    for i in range(len(lam)):
        if used[i]:
            continue
        idx = np.flatnonzero(~used & (np.abs(lam - lam[i]) <= CLUSTER_TOL * abs(lam[i])))
        used[idx] = True
        out.append((complex(np.mean(lam[idx])), _independent(vec[:, idx])))
    return out


def _independent(x: np.ndarray) -> np.ndarray:
    """The columns of x (normalized) that pivoted QR finds independent (``RANK_TOL``)."""
    xs = x / np.linalg.norm(x, axis=0)
    if xs.shape[1] == 1:
        return xs
    _, r, piv = sla.qr(xs, mode="economic", pivoting=True)
    rank = int(np.sum(np.abs(np.diag(r)) > RANK_TOL * abs(r[0, 0])))
    return xs[:, piv[:rank]]


def _biorthogonal(op: _Operator, v: np.ndarray, w: np.ndarray):
    """Eigenvalues and eigenvectors with ``W^H V = I`` from bases of one eigenvalue's right and left
    eigenspaces; the two-sided Rayleigh quotient (``W^H A V``, diagonalized for a repeated one)."""
    m = w.conj().T @ v                                       # W^H V
    if np.min(np.abs(np.linalg.svd(m, compute_uv=False))) < 1e-12:
        raise ValueError("left and right eigenvectors are (nearly) orthogonal: a defective eigenvalue")
    w = w @ np.linalg.inv(m).conj().T                        # now W^H V = I
    if v.shape[1] == 1:
        return np.array([complex(w[:, 0].conj() @ op.matvec(v[:, 0]))]), v, w
    # A repeated (or very close) eigenvalue: W^H A V = X L X^-1, then V X and W X^-H are
    # eigenvectors with (W X^-H)^H V X = I.
    lams, x = np.linalg.eig(w.conj().T @ (op.a @ v))
    v = v @ x
    w = w @ np.linalg.inv(x).conj().T
    scale = np.linalg.norm(v, axis=0)
    return lams, v / scale, w * scale


def _refine(op: _Operator, lam0: complex, vs: np.ndarray):
    """Inverse iteration at lam0 (one LU): refined right vectors, left vectors, then :func:`_biorthogonal`."""
    try:
        solve = op.lu(lam0)
    except RuntimeError:   # exactly singular: the eigenvalue is exact in floating point; move off it by
        # a rounding-sized step (inverse iteration then gains that step over the gap per solve)
        solve = op.lu(lam0 + 1e-12 * max(op.norm1, abs(lam0)) * (1 + 1j))
    v = solve(vs)
    v = v / np.linalg.norm(v, axis=0)
    w = vs.copy()
    for _ in range(2):
        w = solve(w, "H")
        w = w / np.linalg.norm(w, axis=0)
    if not (np.all(np.isfinite(v)) and np.all(np.isfinite(w))):
        raise ValueError("non-finite vectors from inverse iteration")
    return _biorthogonal(op, v, w)


def _checked_pairs(op: _Operator, cand, keep, tol, scale, failures):
    """Merge candidates ``(lam, vectors)`` (:func:`_groups`), refine each by inverse iteration with
    its left vectors (:func:`_refine`), keep those ``keep(lam)`` accepts whose residuals are within
    ``tol``; the others go to ``failures``."""
    out_lam, out_v, out_w, res_r, res_l = [], [], [], [], []
    for lam0, vs in _groups(*cand):
        if not keep(lam0):
            continue
        try:
            lams, v, w = _refine(op, lam0, vs)
        except (RuntimeError, np.linalg.LinAlgError, ValueError) as exc:
            failures.append(f"eigenvalue {_fmt(lam0)}: refinement failed ({exc})")
            continue
        for i in range(len(lams)):
            if not keep(lams[i]):
                continue
            rr, rl = op.residuals(lams[i], v[:, i], w[:, i], scale)
            if not (rr <= tol and rl <= tol):
                failures.append(f"eigenvalue {_fmt(lams[i])} ({frequency_hz(lams[i]):.4f} Hz): residual "
                                f"right {rr:.1e}, left {rl:.1e} above {tol:g}")
                continue
            out_lam.append(lams[i])
            out_v.append(v[:, i])
            out_w.append(w[:, i])
            res_r.append(rr)
            res_l.append(rl)
    return out_lam, out_v, out_w, res_r, res_l


class _Region:
    """The trapezoid of the band in the upper half plane, and its cells.

    A point is ``p(w, s) = -(t_hi + (t_lo - t_hi) s) w + j w`` for the
    frequency ``w`` (rad/s) and ``s`` in [0, 1] across the band, with
    ``t = zeta / sqrt(1 - zeta^2)`` (``Re = -t Im`` on the ray of damping
    ``zeta``). A cell is ``(w0, w1, s0, s1, depth)``: lines of constant ``s``
    are rays through the origin and lines of constant ``w`` are horizontal, so
    a cell is a convex quadrilateral with those four corners.
    """

    def __init__(self, f_lo, f_hi, z_lo, z_hi):
        self.w_lo, self.w_hi = 2 * np.pi * f_lo, 2 * np.pi * f_hi
        self.t_lo, self.t_hi = (z / np.sqrt(1 - z * z) for z in (z_lo, z_hi))

    def point(self, w, s):
        return -(self.t_hi + (self.t_lo - self.t_hi) * s) * w + 1j * w

    def corners(self, cell) -> np.ndarray:
        w0, w1, s0, s1, _ = cell
        return np.array([self.point(w, s) for w in (w0, w1) for s in (s0, s1)], complex)

    def centre(self, cell) -> complex:
        w0, w1, s0, s1, _ = cell
        return complex(self.point(0.5 * (w0 + w1), 0.5 * (s0 + s1)))

    def sizes(self, cell) -> tuple[float, float]:
        """Height (along the band) and largest width (across it) of a cell."""
        w0, w1, s0, s1, _ = cell
        return w1 - w0, (self.t_hi - self.t_lo) * (s1 - s0) * w1

    def initial_cells(self, n) -> list:
        n = max(int(n), 1)
        edges = np.linspace(self.w_lo, self.w_hi, n + 1)
        cells = []
        for w0, w1 in zip(edges[:-1], edges[1:]):
            h, width = self.sizes((w0, w1, 0.0, 1.0, 0))
            m = max(1, int(np.ceil(width / h)))
            cells += [(w0, w1, i / m, (i + 1) / m, 0) for i in range(m)]
        return cells

    def split(self, cell, radius: float) -> list:
        """Children of a cell small enough for a disk of ``radius`` (the parent's shift's, a measure
        of the eigenvalues' density there) around each one's centre; at least two."""
        w0, w1, s0, s1, d = cell
        h, width = self.sizes(cell)
        side = max(radius, 1e-12) * np.sqrt(2.0)           # a square of this side fits the disk
        p = max(1, int(np.ceil(h / side)))
        q = max(1, int(np.ceil(width / side)))
        if p * q == 1:
            p, q = (2, 1) if h >= width else (1, 2)
        p, q = min(p, 8), min(q, 8)
        ws = np.linspace(w0, w1, p + 1)
        ss = np.linspace(s0, s1, q + 1)
        return [(ws[i], ws[i + 1], ss[j], ss[j + 1], d + 1) for i in range(p) for j in range(q)]


def _fmt(z) -> str:
    z = complex(z)
    return f"{z.real:.5g}{z.imag:+.5g}j"
