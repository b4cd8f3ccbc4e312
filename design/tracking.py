"""Following modes from the open loop into the closed loop.

Closing a loop moves every eigenvalue; to say what became of "mode 2" the
eigenvalue is followed continuously while every controller's gain grows from
0 to 1 (``u = k K y``, k in [0, 1]). At each step the tracked eigenvalues
are matched to the new spectrum by a minimum-cost assignment (scipy's
``linear_sum_assignment``) on the distance; a step is halved when a match is
ambiguous (the nearest and second-nearest candidates closer than
``AMBIGUITY`` in ratio) or jumps by more than ``MAX_JUMP`` of the mode's
modulus. At k = 0 the controller states add their own eigenvalues (the
controllers' poles), which are never confused with the plant's modes because
the tracking starts from the plant's eigenvalues themselves.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linear_sum_assignment

from .closedloop import close_loops
from .linearize import LinearModel

AMBIGUITY = 0.5
MAX_JUMP = 0.05
MIN_STEP = 1e-4


def track_modes(a_of_k, start: np.ndarray, *, steps: int = 40) -> np.ndarray:
    """Follow eigenvalues of ``a_of_k(0)`` to ``a_of_k(1)`` by continuation in k.

    Parameters
    ----------
    a_of_k : callable
        ``a_of_k(k)`` -> state matrix of the loop with every gain scaled by k.
    start : ndarray of complex
        Eigenvalues at k = 0 to follow (Im >= 0; conjugates are implied).
    steps : int
        Initial number of uniform gain steps; refined where ambiguous.

    Returns
    -------
    ndarray of complex
        The followed eigenvalues at k = 1, in the order of ``start``.
    """
    cur = np.asarray(start, dtype=complex).copy()
    k, dk = 0.0, 1.0 / steps
    while k < 1.0 - 1e-12:
        step = min(dk, 1.0 - k)
        ev = np.linalg.eigvals(a_of_k(k + step))
        ev = ev[ev.imag >= -1e-9]
        dist = np.abs(cur[:, None] - ev[None, :])
        rows, cols = linear_sum_assignment(dist)
        new = ev[cols[np.argsort(rows)]]
        srt = np.sort(dist, axis=1)
        ambiguous = bool(np.any(srt[:, 0] > AMBIGUITY * srt[:, 1])) if ev.size > 1 else False
        jump = bool(np.any(np.abs(new - cur) > MAX_JUMP * np.maximum(np.abs(cur), 1.0)))
        if (ambiguous or jump) and step > MIN_STEP:
            dk = step / 2
            continue
        cur, k = new, k + step
        dk = min(dk * 1.5, 1.0 / steps)
    return cur


def track_loop_modes(lin: LinearModel, controllers: dict, start: np.ndarray, **kw) -> np.ndarray:
    """:func:`track_modes` for loops closed with :func:`close_loops` (device -> (signal, K))."""
    def a_of_k(k):
        return close_loops(lin, {dev: (sig, k * K) for dev, (sig, K) in controllers.items()}).a

    return track_modes(a_of_k, start, **kw)


def track_siso_modes(G, K, start: np.ndarray, **kw) -> np.ndarray:
    """:func:`track_modes` for the positive-feedback SISO loop of G and K (python-control)."""
    import control as ct

    return track_modes(lambda k: np.asarray(ct.feedback(G, k * K, sign=+1).A), start, **kw)
