"""Following eigenvalues along a path of matrices: which closed-loop mode is which open-loop mode.

Closing damping loops moves the inter-area modes, sometimes past one another
in frequency, so "the closed-loop mode 1" cannot be found by sorting the
closed-loop eigenvalues. It is found by continuation: the controllers are
scaled by k (``K -> k K``) from k = 0, where the loop is open and the tracked
eigenvalues are the open-loop ones, to k = 1, the designed loop, and each
eigenvalue is followed from step to step.

Step from k to k + dk (:func:`track_eigenvalues`):

1. predict each tracked eigenvalue linearly from the last two accepted steps
   (no slope at the first step);
2. take the eigenvalue of ``A(k + dk)`` nearest to the prediction;
3. accept the step when, for every tracked eigenvalue, that nearest
   candidate is unambiguous -- closer than ``AMBIGUITY`` (0.5) times the
   second nearest -- and no two tracked eigenvalues pick the same one;
   then the step grows by 1.5 (up to ``dk_max``). Otherwise the step is
   halved and retried. At ``dk_min`` the step is taken with the candidate
   whose eigenvector is most parallel to the last one (an exact crossing or
   a defective point), and the tracking notes it.

The result at k = 1 is an exact eigenvalue of ``A(1)``; only the labelling
comes from the path.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla

#: A match is unambiguous when the nearest candidate is closer than this times the second nearest.
AMBIGUITY = 0.5


@dataclass
class TrackResult:
    """The eigenvalues followed from k = 0 to k = 1.

    Attributes
    ----------
    start, end : ndarray of complex
        Eigenvalues at k = 0 and k = 1 (same order as given).
    end_index : ndarray of int
        Index of each end eigenvalue in ``eigenvalues``.
    eigenvalues : ndarray of complex
        All eigenvalues of ``A(1)``.
    vectors : ndarray
        Right eigenvectors of ``A(1)`` (columns, as ``eigenvalues``).
    path_k : ndarray
        The accepted values of k.
    path : ndarray (steps, n_tracked)
        The tracked eigenvalues at each accepted k.
    forced : list of str
        Steps taken at ``dk_min`` by eigenvector matching.
    """

    start: np.ndarray
    end: np.ndarray
    end_index: np.ndarray
    eigenvalues: np.ndarray
    vectors: np.ndarray
    path_k: np.ndarray
    path: np.ndarray
    forced: list = field(default_factory=list)

    @property
    def steps(self) -> int:
        return len(self.path_k) - 1


def _nearest_two(cands: np.ndarray, target: complex) -> tuple[int, float, float]:
    d = np.abs(cands - target)
    order = np.argsort(d)
    second = float(d[order[1]]) if len(d) > 1 else np.inf
    return int(order[0]), float(d[order[0]]), second


def track_eigenvalues(a_of_k, start: np.ndarray, *, dk0: float = 0.02, dk_max: float = 0.05,
                      dk_min: float = 1e-5) -> TrackResult:
    """Follow eigenvalues of ``a_of_k(k)`` from k = 0 to k = 1.

    Parameters
    ----------
    a_of_k : callable
        k -> square matrix, continuous in k.
    start : array of complex
        Eigenvalues of ``a_of_k(0)`` to follow (each must be one, to 1e-6 relative).
    dk0, dk_max, dk_min : float
        First, largest and smallest step in k.

    Returns
    -------
    TrackResult

    Raises
    ------
    ValueError
        If a start value is not an eigenvalue of ``a_of_k(0)``.
    """
    start = np.asarray(start, dtype=complex).ravel()
    ev0, vec0 = sla.eig(a_of_k(0.0))
    idx = []
    for lam in start:
        j, d, _ = _nearest_two(ev0, lam)
        if d > 1e-6 * max(1.0, abs(lam)):
            raise ValueError(f"{lam:.6g} is not an eigenvalue of A(0) (nearest {ev0[j]:.6g})")
        idx.append(j)
    cur = ev0[idx].copy()
    vecs = vec0[:, idx] / np.linalg.norm(vec0[:, idx], axis=0)
    prev = None  # (k, eigenvalues) of the step before
    k, dk = 0.0, dk0
    path_k, path = [0.0], [cur.copy()]
    forced: list[str] = []
    ev, vec = ev0, vec0
    end_idx = np.array(idx)
    while k < 1.0 - 1e-12:
        dk = min(dk, 1.0 - k)
        k1 = 1.0 if dk >= 1.0 - k - 1e-12 else k + dk
        ev, vec = sla.eig(a_of_k(k1))
        pred = cur if prev is None else cur + (cur - prev[1]) * (dk / (k - prev[0]))
        picks, ok = [], True
        for lam in pred:
            j, d1, d2 = _nearest_two(ev, lam)
            picks.append(j)
            if not d1 < AMBIGUITY * d2:
                ok = False
        if ok and len(set(picks)) == len(picks):
            chosen = np.array(picks)
            dk_next = min(dk * 1.5, dk_max)
        elif dk > dk_min:
            dk /= 2.0
            continue
        else:
            # Eigenvector matching among the candidates nearest to each prediction.
            vn = vec / np.linalg.norm(vec, axis=0)
            overlap = np.abs(vecs.conj().T @ vn)  # tracked x candidates
            chosen = np.full(len(pred), -1)
            for i in np.argsort(-overlap.max(axis=1)):
                row = overlap[i].copy()
                row[[c for c in chosen if c >= 0]] = -1.0
                chosen[i] = int(np.argmax(row))
            forced.append(f"k = {k1:.5f}: eigenvector matching at the smallest step")
            dk_next = dk0
        prev = (k, cur.copy())
        cur = ev[chosen].copy()
        vecs = vec[:, chosen] / np.linalg.norm(vec[:, chosen], axis=0)
        k, dk = k1, dk_next
        end_idx = chosen
        path_k.append(k)
        path.append(cur.copy())
    return TrackResult(start=start, end=cur, end_index=np.asarray(end_idx), eigenvalues=ev, vectors=vec,
                       path_k=np.array(path_k), path=np.array(path), forced=forced)
