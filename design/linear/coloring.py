"""Finite-difference Jacobians with column colouring (Curtis, Powell and Reid, 1974), issue 17.

:func:`interarea.design.linear.linearize.linearize_fmu` perturbs one state at a
time: ``2 n`` evaluations of the FMU (``4 n`` with the step-halving check).
When the Jacobian has a known sparsity pattern, columns that share no row
(*structurally independent*) can be perturbed together: the central
difference along ``sum_j h_j e_j`` over such a group gives every column of
the group at once, each row seeing only its own column. The evaluations
fall to ``2 g`` for ``g`` groups (colours), ``g >= `` the largest number of
nonzeros in a row.

What the 68-bus FMU has (measured, docs/scaling.md): the network is solved
algebraically inside ``fmi2GetDerivatives``, so every state that sets a
machine's or device's injection (rotor angle, the four EMF and flux states,
the CSC/SVC/CPS states) reaches every other such state's derivative: the
Jacobian ``[A; C]`` is 45 % structural nonzeros, a dense block among those
about 85 states plus sparse local columns (speeds, exciters, PSS), and
colours to 88 groups of 129 columns. The FMU declares no dependencies of its
derivatives (``ModelStructure/Derivatives``), so a pattern has to be measured:
:func:`fmu_jacobian_pattern` takes it from one dense linearization, to be
reused at other operating points of the same grid (a sweep). Colouring is
therefore not in the design path; it pays on models whose network stays
sparse (a structure-preserving, DAE-form model).

Every colored Jacobian is checked on a random direction (a *probe*): the
central difference along it must agree with ``J r`` to ``PROBE_TOL``; a
pattern that misses an entry (a limit that binds at one operating point and
not another, an output with another dependency) shows there, and the call
raises instead of returning a wrong matrix.

The colouring is greedy first-fit over the columns by decreasing count of
nonzeros (largest first), written here: scipy's ``group_columns`` (in
``scipy.optimize._numdiff``) is private and networkx's ``greedy_color`` is not
a dependency of the project; the algorithm is a dozen lines and the tests
check its result (no group shares a row) independently.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from interarea.core.errors import UserError
from interarea.design.linear.linearize import (
    DEVICE_INPUTS,
    REL_STEP,
    STEP_CHECK_TOL,
    ZERO_BLOCK,
    LinearModel,
    _open_model_exchange,
)

#: Largest max|d - J r| / max|J r| of the probe: the central difference along a random direction
#: ``d`` against the colored Jacobian's ``J r``. Central differences at the default steps agree
#: with the exact derivative to ~1e-9; a missing pattern entry larger than this shows.
PROBE_TOL = 1e-6


@dataclass
class ColoredJacobian:
    """A Jacobian by colored central differences, with how it was made.

    Attributes
    ----------
    jac : scipy.sparse.csc_matrix (p, n)
    groups : ndarray of int (n,)
        Colour of each column.
    n_groups : int
    evaluations : int
        Function evaluations spent (the probe's two included).
    probe_error : float
        ``max|d - J r| / max|J r|`` on the probe direction.
    """

    jac: sp.csc_matrix
    groups: np.ndarray
    n_groups: int
    evaluations: int
    probe_error: float
    notes: list = field(default_factory=list)


def jacobian_pattern(jac, rel_tol: float = 0.0) -> sp.csc_matrix:
    """The structural nonzeros of a measured Jacobian: ``|J_ij| > rel_tol * max|J|`` (boolean, sparse).

    With ``rel_tol = 0`` every entry that is not exactly zero counts: central differences of a
    function that does not depend on ``x_j`` give exactly zero.
    """
    j = jac.toarray() if sp.issparse(jac) else np.asarray(jac, float)
    if j.ndim != 2:
        raise UserError(f"a Jacobian must be a matrix, not of shape {j.shape}")
    top = float(np.max(np.abs(j))) if j.size else 0.0
    return sp.csc_matrix(np.abs(j) > rel_tol * top, dtype=bool)


def color_columns(pattern) -> np.ndarray:
    """Groups of structurally independent columns: greedy first-fit, largest column first.

    Parameters
    ----------
    pattern : array_like or sparse (p, n), nonzero where the Jacobian may be nonzero

    Returns
    -------
    ndarray of int (n,)
        ``groups[j]``: the colour of column j, ``0 .. g-1``; two columns of one colour share no row.
    """
    pat = sp.csc_matrix(pattern, dtype=bool).astype(np.int32)
    pat.eliminate_zeros()
    n = pat.shape[1]
    # Columns that share a row: the off-diagonal nonzeros of P^T P (the column intersection graph).
    inter = (pat.T @ pat).tocsr()
    nnz = np.diff(pat.indptr)
    groups = np.full(n, -1, dtype=int)
    for j in np.argsort(-nnz, kind="stable"):
        neigh = groups[inter.indices[inter.indptr[j]:inter.indptr[j + 1]]]
        used = np.zeros(len(neigh) + 2, bool)
        used[neigh[(neigh >= 0) & (neigh < len(used))]] = True
        groups[j] = int(np.argmin(used))          # the smallest colour no neighbour has
    return groups


def coloring_is_valid(pattern, groups) -> bool:
    """No row has two nonzeros in columns of one group."""
    pat = sp.csr_matrix(pattern, dtype=bool).astype(int)
    groups = np.asarray(groups)
    if groups.shape != (pat.shape[1],):
        return False
    g = int(groups.max()) + 1 if groups.size else 0
    member = sp.csr_matrix((np.ones(len(groups)), (np.arange(len(groups)), groups)), shape=(len(groups), g))
    return bool((pat @ member).max() <= 1) if pat.nnz else True


def colored_jacobian(fun, x0, pattern, steps, *, groups=None, probe: bool = True,
                     probe_tol: float = PROBE_TOL, seed: int = 0) -> ColoredJacobian:
    """Central-difference Jacobian of ``fun`` at ``x0`` on a known pattern, columns grouped.

    Parameters
    ----------
    fun : callable
        ``fun(x) -> ndarray (p,)``.
    x0 : ndarray (n,)
    pattern : array_like or sparse (p, n)
        Where the Jacobian may be nonzero (a superset is fine; a missing entry is an error the probe
        catches).
    steps : float or ndarray (n,)
        Step of each column.
    groups : ndarray, optional
        A colouring (default :func:`color_columns`).
    probe : bool
        Check on a random direction (module docstring); raises UserError above ``probe_tol``.

    Returns
    -------
    ColoredJacobian
    """
    x0 = np.asarray(x0, float)
    n = x0.size
    pat = sp.csc_matrix(pattern, dtype=bool)
    if pat.shape[1] != n:
        raise UserError(f"the pattern has {pat.shape[1]} columns for {n} variables")
    h = np.broadcast_to(np.asarray(steps, float), (n,)).copy()
    if np.any(h <= 0):
        raise UserError("every step must be positive")
    groups = color_columns(pat) if groups is None else np.asarray(groups, int)
    if not coloring_is_valid(pat, groups):
        raise UserError("the colouring puts two columns that share a row in one group")
    ng = int(groups.max()) + 1 if n else 0
    diffs = np.empty((pat.shape[0], ng))
    for g in range(ng):
        d = np.where(groups == g, h, 0.0)
        diffs[:, g] = (np.asarray(fun(x0 + d), float) - np.asarray(fun(x0 - d), float)) / 2.0
    # Entry (i, j) of the pattern: row i of its column's group difference, over that column's step.
    col = np.repeat(np.arange(n), np.diff(pat.indptr))
    jac = sp.csc_matrix((diffs[pat.indices, groups[col]] / h[col], pat.indices.copy(), pat.indptr.copy()),
                        shape=pat.shape)
    evaluations = 2 * ng
    err = 0.0
    notes = [f"{ng} groups for {n} columns ({pat.nnz / max(pat.shape[0] * n, 1):.1%} structural nonzeros)"]
    if probe and n:
        r = np.random.default_rng(seed).choice([-1.0, 1.0], size=n) * h
        d = (np.asarray(fun(x0 + r), float) - np.asarray(fun(x0 - r), float)) / 2.0
        jr = jac @ r
        evaluations += 2
        err = float(np.max(np.abs(d - jr)) / max(float(np.max(np.abs(jr))), 1e-300))
        notes.append(f"probe: max|d - J r| / max|J r| = {err:.1e}")
        if err > probe_tol:
            raise UserError(f"the colored Jacobian misses dependencies: the probe differs by {err:.1e} "
                            f"(tolerance {probe_tol:g}); the pattern lacks entries")
    return ColoredJacobian(jac=jac, groups=groups, n_groups=ng, evaluations=evaluations, probe_error=err,
                           notes=notes)


def fmu_jacobian_pattern(lin: LinearModel, rel_tol: float = 0.0) -> sp.csc_matrix:
    """The pattern of ``[A; C]`` (states as columns) of a dense linearization, in the FMU's own states.

    For :func:`linearize_fmu_colored` at other operating points of the same grid and outputs.
    """
    return jacobian_pattern(np.vstack([lin.a, lin.c]), rel_tol)


def linearize_fmu_colored(fmu_path: str | Path, outputs: list[str], inputs: list[str] = DEVICE_INPUTS, *,
                          pattern, groups=None, start_values: dict | None = None, rel_step: float = REL_STEP,
                          check: bool = True, probe_tol: float = PROBE_TOL
                          ) -> tuple[LinearModel, ColoredJacobian]:
    """:func:`~interarea.design.linear.linearize.linearize_fmu` with the state columns colored.

    The same steps, state save/restore, step-halving check (``STEP_CHECK_TOL``, ``ZERO_BLOCK``) and
    result; the states' columns of ``[A; C]`` are perturbed in groups (:func:`color_columns` on
    ``pattern``), the inputs' one at a time as there, and each colored Jacobian is probed.

    Parameters
    ----------
    pattern : array_like or sparse (n_states + n_outputs, n_states)
        Of ``[A; C]`` (:func:`fmu_jacobian_pattern`).
    groups : ndarray, optional
        Its colouring, when computed once for many calls (default :func:`color_columns`).

    Returns
    -------
    (LinearModel, ColoredJacobian)
        The model in the FMU's own states, and the colored ``[A; C]`` of the last step size.
    """
    inst = _open_model_exchange(Path(fmu_path), start_values)
    try:
        out_vr = [inst.vr(nm) for nm in outputs]
        in_vr = [inst.vr(nm) for nm in inputs]
        nx, ny = inst.n_states, len(outputs)
        pat = sp.csc_matrix(pattern, dtype=bool)
        if pat.shape != (nx + ny, nx):
            raise UserError(f"the pattern is {pat.shape}, not ({nx} states + {ny} outputs, {nx} states)")
        x0 = inst.states()
        u0 = inst.get_reals(in_vr)
        y0 = inst.get_reals(out_vr)
        saved = inst.fmu.getFMUstate()
        scale = np.maximum(np.abs(x0), np.abs(inst.nominals()))
        scale_u = np.maximum(np.abs(u0), 1.0)
        groups = color_columns(pat) if groups is None else np.asarray(groups, int)

        def fx(x):
            inst.fmu.setFMUstate(saved)
            inst.set_states(x)
            return np.concatenate([inst.derivatives(), inst.get_reals(out_vr)])

        def jacobians(step):
            cj = colored_jacobian(fx, x0, pat, step * scale, groups=groups, probe_tol=probe_tol)
            ac = cj.jac.toarray()
            b = np.empty((nx, len(inputs)))
            d = np.empty((ny, len(inputs)))
            for j, vr in enumerate(in_vr):
                h = step * scale_u[j]
                cols = []
                for sign in (+1.0, -1.0):
                    inst.fmu.setFMUstate(saved)
                    inst.fmu.setReal([vr], [u0[j] + sign * h])
                    cols.append(np.concatenate([inst.derivatives(), inst.get_reals(out_vr)]))
                col = (cols[0] - cols[1]) / (2 * h)
                b[:, j], d[:, j] = col[:nx], col[nx:]
            inst.fmu.setFMUstate(saved)
            return (ac[:nx], b, ac[nx:], d), cj

        (a, b, c, d), cj = jacobians(rel_step)
        step_check = {}
        if check:
            halves, cj = jacobians(rel_step / 2)
            for name, full, half in zip("ABCD", (a, b, c, d), halves):
                top = float(np.max(np.abs(half))) if half.size else 0.0
                if half.size == 0 or max(top, float(np.max(np.abs(full)))) < ZERO_BLOCK:
                    step_check[name] = 0.0
                    continue
                step_check[name] = float(np.max(np.abs(full - half)) / top)
            a, b, c, d = halves
            bad = {k: v for k, v in step_check.items() if v > STEP_CHECK_TOL}
            if bad:
                raise UserError(f"linearization did not converge under step halving: relative "
                                f"change {bad} above {STEP_CHECK_TOL:g} (step {rel_step:g})")
        inst.fmu.freeFMUstate(saved)
        notes = [f"colored central differences, h = {rel_step / (2 if check else 1):g} * max(|x|, nominal), "
                 f"{cj.n_groups} groups for {nx} states"] + cj.notes
        lin = LinearModel(a=a, b=b, c=c, d=d, state_names=inst.state_names, input_names=list(inputs),
                          output_names=list(outputs), x0=x0, u0=u0, y0=y0, step_check=step_check, notes=notes)
        return lin, cj
    finally:
        inst.close()
