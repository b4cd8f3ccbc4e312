"""Balanced truncation that keeps the unstable and near-imaginary-axis modes.

General purpose: used for the 68-bus plant (order ~138 to ~10, issue 4)
and for the LMI controllers (order n + weights to 5, :mod:`.ctrlreduce`).

Method
------
The state space is split at the stability boundary ``Re(s) = -stability_margin``:

* **kept part**: every mode with ``Re(s) >= -stability_margin`` -- unstable
  modes, modes on the imaginary axis (a rotor-angle reference mode at
  ``s = 0``, an integrator) and stable modes closer to the axis than the
  margin. Balanced truncation is not defined for them (their Gramians do
  not exist, or are so large that truncating next to them is meaningless),
  so they are carried over exactly;
* **stable part**: the rest, reduced by square-root balanced truncation
  (``method="truncate"``, SLICOT AB09MD) or by singular perturbation
  approximation (``method="matchdc"``, SLICOT AB09ND, which matches the
  stable part's DC gain).

Both SLICOT routines do the split themselves (a real Schur form ordered at
the boundary ``alpha = -stability_margin`` and a block diagonalization),
equilibrate the system first (``equilibrate=True``) and return the Hankel
singular values of the stable part. ``order`` is the order of the result,
kept part included (as in MATLAB's ``balred``); it must be at least the
number of kept modes. For either method the error of the stable part obeys
the classical bound ``||G - Gr||_inf <= 2 sum(hsv[k:])`` (``k`` = retained
stable order), reported as :attr:`Reduction.error_bound`; the kept part is
exact, so the bound holds for the whole system.

A lightly damped but stable mode (an inter-area mode, ``Re ~ -0.05``) lies
in the stable part; balanced truncation keeps it when it is controllable
and observable, because such a mode has a large Hankel singular value.
"""

# slycot: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

from dataclasses import dataclass, field

import control as ct
import numpy as np

from interarea.core.errors import UserError

#: Default stability boundary (rad/s): modes with Re(s) >= -1e-5 are kept
#: as they are. Far below any physical mode of interest (a time constant of
#: 1e5 s) and far above the rounding of a zero eigenvalue of a 138-state
#: power-system matrix (about 1e-12 ||A||).
DEFAULT_STABILITY_MARGIN = 1e-5

METHODS = ("truncate", "matchdc")


@dataclass
class Reduction:
    """A reduced model and what was done to get it.

    Attributes
    ----------
    sys : control.StateSpace
        The reduced model (kept part first, then the reduced stable part).
    order : int
        Its order.
    order_full : int
        Order of the original model.
    n_kept : int
        Modes carried over unreduced (``Re >= -stability_margin``).
    kept_poles : ndarray
        Their eigenvalues.
    hsv : ndarray
        Hankel singular values of the stable part, decreasing (SLICOT).
    n_stable_kept : int
        Stable-part order retained (``order - n_kept``).
    error_bound : float
        ``2 sum(hsv[n_stable_kept:])``, a bound on ``||G - Gr||_inf``.
    method : str
    stability_margin : float
    notes : list of str
    """

    sys: ct.StateSpace
    order: int
    order_full: int
    n_kept: int
    kept_poles: np.ndarray
    hsv: np.ndarray
    n_stable_kept: int
    error_bound: float
    method: str
    stability_margin: float
    notes: list[str] = field(default_factory=list)


def kept_modes(A, stability_margin: float = DEFAULT_STABILITY_MARGIN) -> np.ndarray:
    """Eigenvalues of ``A`` with ``Re >= -stability_margin`` (the modes kept exactly)."""
    ev = np.linalg.eigvals(np.asarray(A, float)) if np.size(A) else np.zeros(0, complex)
    return np.sort_complex(ev[ev.real >= -stability_margin])


def hankel_singular_values(sys, stability_margin: float = DEFAULT_STABILITY_MARGIN) -> np.ndarray:
    """Hankel singular values of the part of ``sys`` with ``Re < -stability_margin``.

    Parameters
    ----------
    sys : LTI system (continuous time)
    stability_margin : float

    Returns
    -------
    ndarray
        Decreasing; empty if there is no stable part.
    """
    ss = _as_ss(sys)
    margin = _margin(stability_margin)
    n = ss.nstates
    if n == 0:
        return np.zeros(0)
    nk = len(kept_modes(ss.A, margin))
    if nk == n:
        return np.zeros(0)
    _, _, _, _, ns, hsv = _ab09md(ss, n, margin, "S")
    return np.asarray(hsv[:ns], float)


def balanced_truncation(
    sys,
    order: int,
    *,
    method: str = "truncate",
    stability_margin: float = DEFAULT_STABILITY_MARGIN,
    equilibrate: bool = True,
) -> Reduction:
    """Reduce ``sys`` to ``order`` states, keeping unstable and near-axis modes.

    Parameters
    ----------
    sys : LTI system (continuous time)
        Any realization; MIMO is fine.
    order : int
        Order of the result, kept part included.
    method : {"truncate", "matchdc"}
        Square-root balanced truncation (keeps ``D``; exact at high
        frequency) or singular perturbation approximation (exact at DC).
    stability_margin : float
        Modes with ``Re(s) >= -stability_margin`` are kept exactly
        (module docstring). Default 1e-5 rad/s.
    equilibrate : bool
        Let SLICOT scale ``(A, B, C)`` first (recommended).

    Returns
    -------
    Reduction

    Raises
    ------
    UserError
        A discrete-time or non-finite system, an unknown method, or an
        ``order`` below the number of kept modes (the message lists them).
    """
    ss = _as_ss(sys)
    margin = _margin(stability_margin)
    if method not in METHODS:
        raise UserError(f"method must be one of {METHODS}, not {method!r}")
    n = ss.nstates
    try:
        order = int(order)
    except (TypeError, ValueError):
        raise UserError(f"order must be an integer, not {order!r}") from None
    if order < 0:
        raise UserError(f"order must be >= 0, not {order}")
    kept = kept_modes(ss.A, margin) if n else np.zeros(0, complex)
    nk = len(kept)
    notes: list[str] = []
    if order < nk:
        listed = ", ".join(_fmt_c(p) for p in kept[:8]) + (" ..." if nk > 8 else "")
        raise UserError(f"order {order} is below the {nk} modes with Re >= -{margin:g} that are "
                        f"kept unreduced ({listed}); ask for order >= {nk}")
    if n == 0:
        return Reduction(ss, 0, 0, 0, kept, np.zeros(0), 0, 0.0, method, margin, notes)
    if nk == n:
        notes.append("no stable part below the margin: nothing to reduce")
        return Reduction(ss, n, n, nk, kept, np.zeros(0), 0, 0.0, method, margin, notes)
    equil = "S" if equilibrate else "N"
    if order >= n:
        # Nothing to truncate: report the HSVs, return the system as it is.
        _, _, _, _, ns, hsv = _ab09md(ss, n, margin, equil)
        hsv = np.asarray(hsv[:ns], float)
        notes.append(f"order {order} >= {n}: system returned unreduced")
        return Reduction(ss, n, n, nk, kept, hsv, ns, 0.0, method, margin, notes)
    D = np.asarray(ss.D, float)
    if method == "truncate":
        nr, Ar, Br, Cr, ns, hsv = _ab09md(ss, order, margin, equil)
        Dr = D
    else:
        nr, Ar, Br, Cr, Dr, ns, hsv = _ab09nd(ss, order, margin, equil)
    hsv = np.asarray(hsv[:ns], float)
    nsk = nr - (n - ns)
    if nr < order:
        notes.append(f"order {nr} < {order} requested: the stable part has only {nsk} Hankel "
                     f"singular values above SLICOT's minimal-realization tolerance")
    if 0 < nsk < len(hsv) and hsv[nsk] > 0 and abs(hsv[nsk - 1] - hsv[nsk]) <= 1e-6 * hsv[nsk - 1]:
        notes.append(f"Hankel singular values {nsk} and {nsk + 1} are equal ({hsv[nsk]:.4g}): "
                     f"the truncation splits a pair and is not unique")
    red = ct.ss(Ar[:nr, :nr], Br[:nr, :], Cr[:, :nr], Dr)
    bound = float(2.0 * np.sum(hsv[nsk:]))
    return Reduction(red, nr, n, n - ns, kept, hsv, nsk, bound, method, margin, notes)


# --------------------------------------------------------------------------


def _as_ss(sys) -> ct.StateSpace:
    if not isinstance(sys, (ct.StateSpace, ct.TransferFunction)):
        raise UserError(f"expected a control.StateSpace or TransferFunction, not {type(sys).__name__}")
    if sys.dt not in (0, None):
        raise UserError(f"balanced truncation here is for continuous-time systems, not dt = {sys.dt}")
    ss = ct.ss(sys)
    for mat, label in ((ss.A, "A"), (ss.B, "B"), (ss.C, "C"), (ss.D, "D")):
        if not np.all(np.isfinite(np.asarray(mat, float))):
            raise UserError(f"matrix {label} has a non-finite entry")
    return ss


def _margin(m) -> float:
    try:
        v = float(m)
    except (TypeError, ValueError):
        raise UserError(f"stability_margin must be a number, not {m!r}") from None
    if not (np.isfinite(v) and v >= 0):
        raise UserError(f"stability_margin must be finite and >= 0, not {m!r}")
    return v


def _abcd(ss):
    return (np.array(ss.A, float, order="F"), np.array(ss.B, float, order="F"),
            np.array(ss.C, float, order="F"), np.array(ss.D, float, order="F"))


def _ab09md(ss, nr, margin, equil):
    import slycot

    A, B, C, _ = _abcd(ss)
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    try:
        return slycot.ab09md("C", "B", equil, n, m, p, A, B, C, alpha=-margin, nr=nr, tol=0.0)
    except Exception as exc:  # noqa: BLE001 - SlycotArithmeticError and friends: say which routine
        raise UserError(f"balanced truncation (SLICOT AB09MD) failed: {exc}") from None


def _ab09nd(ss, nr, margin, equil):
    import slycot

    A, B, C, D = _abcd(ss)
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    try:
        return slycot.ab09nd("C", "B", equil, n, m, p, A, B, C, D, alpha=-margin, nr=nr,
                             tol1=0.0, tol2=0.0)
    except Exception as exc:  # noqa: BLE001 - slycot raises several kinds: say which routine
        raise UserError(f"singular perturbation approximation (SLICOT AB09ND) failed: {exc}") from None


def _fmt_c(z) -> str:
    z = complex(z)
    if abs(z.imag) < 1e-12 * max(1.0, abs(z)):
        return f"{z.real:.4g}"
    return f"{z.real:.4g}{z.imag:+.4g}j"
