"""What a controller discretized by the bilinear (Tustin) map can represent at a step h.

The controller nodes run every controller file entry through Tustin at the
co-simulation step (:mod:`interarea.controllers.discrete`); the design and
the evaluation emulate that here, so the bounds live in one place:

* |p| h > :data:`WARN_PH`: the pole is reproduced with a frequency warp of
  more than 2 %;
* |p| h > :data:`REFUSE_PH`: the bilinear map turns a real pole negative
  (z < 0), a Nyquist-rate ringing the controller does not have -- the node
  refuses it, or replaces such modes by their steady state
  (:func:`residualize_abcd`, singular perturbation) when the file asks.
"""

# scipy: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import numpy as np

#: |p| h above which a controller pole is reproduced poorly (frequency warp > 2 %): warning.
WARN_PH = 0.5
#: |p| h above which the bilinear map turns a real pole negative (z < 0): refusal.
REFUSE_PH = 2.0


def format_pole(p: complex) -> str:
    """A pole for messages: ``-20`` or ``-0.27+2.66j`` (rad/s)."""
    if abs(p.imag) < 1e-12 * max(1.0, abs(p.real)):
        return f"{p.real:.4g}"
    return f"{p.real:.4g}{p.imag:+.4g}j"


def residualize_for_step(A, B, C, D, h: float, bound: float = REFUSE_PH):
    """:func:`residualize_abcd` of the modes with |p| h > ``bound`` at step ``h`` (s)."""
    return residualize_abcd(A, B, C, D, bound / h)


def residualize_abcd(A, B, C, D, max_modulus: float):
    """Singular perturbation of a state space: modes with |p| > ``max_modulus`` become static.

    The fast subsystem, separated by an ordered real Schur form and a
    Sylvester equation, is replaced by its steady-state gain
    ``-C_f A_f^-1 B_f`` added to D; the slow dynamics and the DC gain are kept.

    Returns
    -------
    (A, B, C, D, n_fast)

    Raises
    ------
    ValueError
        If a fast mode is not asymptotically stable.
    """
    from scipy.linalg import schur, solve_sylvester

    A = np.atleast_2d(np.asarray(A, dtype=float))
    B, C, D = (np.atleast_2d(np.asarray(m, dtype=float)) for m in (B, C, D))
    n = A.shape[0] if A.size else 0
    if n == 0:
        return A, B, C, D, 0
    # Real Schur form with the slow eigenvalues first (a conjugate pair has one modulus, so its
    # 2x2 block stays together).
    T, Z, n_slow = schur(A, output="real", sort=lambda re, im: abs(complex(re, im)) <= max_modulus)
    n_fast = n - n_slow
    if n_fast == 0:
        return A, B, C, D, 0
    fast = np.linalg.eigvals(T[n_slow:, n_slow:])
    if np.any(fast.real >= 0):
        raise ValueError(f"fast pole {format_pole(complex(fast[0]))} rad/s is not stable and cannot be "
                         f"residualized")
    # Block-diagonalize T = [[T11, T12], [0, T22]]: with T11 X - X T22 = -T12, the similarity
    # [[I, X], [0, I]] decouples the slow and the fast parts.
    T11, T12, T22 = T[:n_slow, :n_slow], T[:n_slow, n_slow:], T[n_slow:, n_slow:]
    X = solve_sylvester(T11, -T22, -T12) if n_slow else np.zeros((0, n_fast))
    Bz = Z.T @ B
    Cz = C @ Z
    B1 = Bz[:n_slow] - X @ Bz[n_slow:]
    B2 = Bz[n_slow:]
    C1 = Cz[:, :n_slow]
    C2 = Cz[:, n_slow:] + C1 @ X
    Dr = D - C2 @ np.linalg.solve(T22, B2)
    return T11, B1, C1, Dr, n_fast
