"""Modal residues of transfer functions and the choice of feedback signal.

For ``G(s) = C (sI - A)^-1 B + D`` with distinct eigenvalues, the residue of
mode i is ``R_i = (C v_i)(w_i^H B)`` (``w_i^H v_i = 1``), so that near
``lambda_i``, ``G(s) ~ R_i / (s - lambda_i)``. A large |R_i| means the mode is
both controllable from the input and observable in the output: a supplementary
controller of gain K shifts the eigenvalue by about ``R_i K`` (to first order,
for positive feedback u = K y).

Normalization, as in the paper's Table I: for each device and mode, the
residue magnitudes over the candidate signals are divided by the largest, so
the best signal of a device scores 1.00.

Signal choice rule (stated, since the paper only shows the outcome): a
device's signal is the candidate with the largest normalized residue summed
over the inter-area modes, each mode's residues normalized by that mode's
largest residue over all candidates of the device.
"""

from __future__ import annotations

import numpy as np

from interarea.design.linear.modal import eigen_decomposition


def residues(a: np.ndarray, b: np.ndarray, c: np.ndarray, eig_index=None,
             decomposition=None) -> np.ndarray:
    """Residues ``R[i]`` of the SISO system (A, b, c) at the chosen eigenvalues.

    Parameters
    ----------
    a : ndarray (n, n)
    b : ndarray (n,) or (n, 1)
    c : ndarray (n,) or (1, n)
    eig_index : sequence of int, optional
        Which eigenvalues (indices into the decomposition); all by default.
    decomposition : (lam, v, w), optional
        Reuse an eigen-decomposition of A (``w_i^H v_i = 1``).

    Returns
    -------
    ndarray of complex
    """
    lam, v, w = decomposition if decomposition is not None else eigen_decomposition(a)
    idx = np.arange(len(lam)) if eig_index is None else np.asarray(eig_index)
    b = np.asarray(b, dtype=float).reshape(-1)
    c = np.asarray(c, dtype=float).reshape(-1)
    return (c @ v[:, idx]) * (np.conj(w[:, idx]).T @ b)


def normalized(res: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Divide each mode's residue magnitudes by the largest over the candidates."""
    names = list(res)
    mags = np.array([np.abs(res[n]) for n in names])  # candidates x modes
    top = np.maximum(mags.max(axis=0), 1e-300)
    return {n: mags[k] / top for k, n in enumerate(names)}


def best_signal(norm: dict[str, np.ndarray]) -> str:
    """The candidate with the largest normalized residue summed over the modes."""
    return max(norm, key=lambda n: float(np.sum(norm[n])))
