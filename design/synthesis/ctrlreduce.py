"""Controller reduction and gain scaling for a target damping ratio.

* :func:`reduce_controller` -- balanced truncation of an H-infinity
  controller to a low order (the paper's 5), unstable and near-axis modes
  kept (:func:`interarea.design.linear.reduction.balanced_truncation`), with the
  closed loop checked against the generalized plant and/or the plant: is it
  still stable, how much did ``||T_zd||_inf`` degrade, how did the damping
  of the plant loop change.
* :func:`scale_gain_for_damping` -- the scalar ``k`` such that the loop of
  ``G`` and ``k K`` gives chosen closed-loop modes a target damping ratio
  (the paper scaled its controllers' gains by hand, Section V).

Both use the loop convention of :mod:`.mixsens`: the controller closes
``u = K y``; ``feedback="positive"`` (the paper) means ``y = G u``,
``"negative"`` means the plant output enters with a minus sign
(``u = -K y_G``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import control as ct
import numpy as np
from scipy.optimize import brentq

from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio, frequency_hz
from interarea.design.linear.reduction import DEFAULT_STABILITY_MARGIN, Reduction, balanced_truncation
from interarea.design.synthesis.lmi_hinf import hinf_norm
from interarea.design.synthesis.mixsens import FEEDBACK_CONVENTIONS, GeneralizedPlant, drop_hidden_axis_modes

#: Paper's controller order (Section V).
DEFAULT_ORDER = 5


@dataclass
class ControllerReduction:
    """A reduced controller and its effect on the closed loop.

    Attributes
    ----------
    K : control.StateSpace
        Reduced controller.
    K_full : control.StateSpace
    reduction : Reduction
        Orders, Hankel singular values, kept modes, error bound.
    linf_error : float
        ``||K_full - K||_inf`` (L-infinity, SLICOT AB13DD); ``inf`` when a
        kept mode lies on the imaginary axis.
    hinf_full, hinf_reduced : float or None
        ``||T_zd||_inf`` with the full and the reduced controller on the
        generalized plant ``P`` (``inf`` if the loop is unstable), when ``P``
        was given.
    degradation : float or None
        ``hinf_reduced / hinf_full - 1``.
    stable_P : bool or None
        Closed loop with ``P`` stable with the reduced controller.
    stable_G : bool or None
        Loop of ``G`` and the reduced controller stable, when ``G`` was given.
    min_damping_full, min_damping_reduced : float or None
        Smallest damping ratio of the ``G`` loop poles.
    warnings : list of str
    """

    K: ct.StateSpace
    K_full: ct.StateSpace
    reduction: Reduction
    linf_error: float
    hinf_full: float | None = None
    hinf_reduced: float | None = None
    degradation: float | None = None
    stable_P: bool | None = None
    stable_G: bool | None = None
    min_damping_full: float | None = None
    min_damping_reduced: float | None = None
    warnings: list[str] = field(default_factory=list)

    def report(self) -> str:
        """A plain-text summary."""
        r = self.reduction
        lines = [f"controller reduction: order {r.order_full} -> {r.order} ({r.method}), "
                 f"{r.n_kept} mode(s) kept unreduced, error bound {r.error_bound:.3g}, "
                 f"||K - Kr||_inf = {self.linf_error:.3g}"]
        if self.hinf_full is not None:
            lines.append(f"  ||T_zd||_inf: full {self.hinf_full:.5g}, reduced {self.hinf_reduced:.5g} "
                         f"({100 * self.degradation:+.2f} %), closed loop "
                         f"{'stable' if self.stable_P else 'UNSTABLE'}")
        if self.stable_G is not None:
            lines.append(f"  plant loop: {'stable' if self.stable_G else 'UNSTABLE'}, min damping "
                         f"{self.min_damping_full:.4f} (full) -> {self.min_damping_reduced:.4f} (reduced)")
        lines += ["  WARNING: " + w for w in self.warnings]
        return "\n".join(lines)


@dataclass
class GainScaling:
    """Result of :func:`scale_gain_for_damping`.

    Attributes
    ----------
    gain : float
        The scalar ``k``: use ``k K``.
    damping : float
        Damping ratio of the chosen modes at ``k`` (their minimum).
    damping_unit_gain : float
        The same at ``k = 1``.
    modes : ndarray
        The chosen closed-loop eigenvalues at ``k`` (rad/s).
    closed_loop_poles : ndarray
        All closed-loop poles at ``k``.
    stable : bool
        Whether the loop is stable at ``k``.
    """

    gain: float
    damping: float
    damping_unit_gain: float
    modes: np.ndarray
    closed_loop_poles: np.ndarray
    stable: bool


def reduce_controller(
    K,
    order: int = DEFAULT_ORDER,
    *,
    P=None,
    nmeas: int | None = None,
    ncon: int | None = None,
    G=None,
    feedback: str | None = None,
    method: str = "matchdc",
    stability_margin: float = DEFAULT_STABILITY_MARGIN,
) -> ControllerReduction:
    """Balanced truncation of a controller, with closed-loop checks.

    Parameters
    ----------
    K : LTI system
        The controller (``u = K y``).
    order : int
        Order of the reduced controller (kept modes included). Default 5.
    P : GeneralizedPlant or control.StateSpace, optional
        Generalized plant to compare ``||T_zd||_inf`` with the full and the
        reduced controller (``nmeas``/``ncon`` needed for a plain StateSpace).
    G : LTI system, optional
        The plant (e.g. the full-order one) to check the loop's stability
        and damping with both controllers. Its near-axis modes that the
        input does not excite or the output does not see (the common-speed
        mode at s = 0 of the 68-bus plant) are left out of the check: no
        controller moves them.
    feedback : {"positive", "negative"}, optional
        Convention of the ``G`` loop; default that of ``P`` if it is a
        GeneralizedPlant, else "positive".
    method : {"matchdc", "truncate"}
        Balanced singular perturbation (default) or plain balanced
        truncation (:func:`~interarea.design.linear.reduction.balanced_truncation`).
        ``"matchdc"`` is the default because mixed-sensitivity weights are
        large at low frequency (the paper's W2 is 2e5 at DC, a W1 with a
        near-integrator) and truncation's DC error is amplified by them
        (docs/design.md, decision D6, for what was measured); on the test
        plants of ``tests/test_lmi_hinf.py`` matchdc was never worse.
    stability_margin : float
        Controller modes with ``Re >= -stability_margin`` are kept.

    Returns
    -------
    ControllerReduction
        A reduced controller that destabilizes a loop is returned with
        ``stable_P``/``stable_G`` False and a warning, so the caller can
        choose another order.
    """
    Ks = ct.ss(K) if isinstance(K, (ct.StateSpace, ct.TransferFunction)) else None
    if Ks is None:
        raise UserError(f"K must be a control.StateSpace or TransferFunction, not {type(K).__name__}")
    red = balanced_truncation(Ks, order, method=method, stability_margin=stability_margin)
    Kr = red.sys
    warnings: list[str] = list(red.notes)
    try:
        lerr = float(ct.linfnorm(ct.ss(Ks) - Kr, tol=1e-8)[0])
    except Exception:  # noqa: BLE001 - python-control raises several kinds for imaginary-axis poles
        lerr = math.inf
    out = ControllerReduction(K=Kr, K_full=Ks, reduction=red, linf_error=lerr, warnings=warnings)
    if P is not None:
        if isinstance(P, GeneralizedPlant):
            Pss, ny, nu = P.P, P.nmeas, P.ncon
            feedback = feedback or P.feedback
        else:
            if nmeas is None or ncon is None:
                raise UserError("reduce_controller needs nmeas and ncon with a plain StateSpace P")
            Pss, ny, nu = P, int(nmeas), int(ncon)
        hf, _ = hinf_norm(Pss.lft(Ks, nu=nu, ny=ny))
        hr, _ = hinf_norm(Pss.lft(Kr, nu=nu, ny=ny))
        out.hinf_full, out.hinf_reduced = hf, hr
        out.stable_P = math.isfinite(hr)
        out.degradation = (hr / hf - 1.0) if (math.isfinite(hf) and math.isfinite(hr)) else math.inf
        if not out.stable_P:
            warnings.append(f"the order-{red.order} controller does not stabilize the generalized plant")
    if G is not None:
        fb = feedback or "positive"
        pf = _loop_poles(G, Ks, fb)
        pr = _loop_poles(G, Kr, fb)
        out.stable_G = bool(np.all(pr.real < 0))
        out.min_damping_full = float(np.min(damping_ratio(pf, at_origin=0.0))) if pf.size else math.nan
        out.min_damping_reduced = float(np.min(damping_ratio(pr, at_origin=0.0))) if pr.size else math.nan
        if not out.stable_G:
            warnings.append(f"the order-{red.order} controller does not stabilize the plant loop")
    return out


def scale_gain_for_damping(
    G,
    K,
    target_zeta: float,
    *,
    modes,
    feedback: str = "positive",
    gain_range: tuple[float, float] = (0.1, 10.0),
    n_grid: int = 81,
    tol: float = 1e-6,
) -> GainScaling:
    """The scalar gain ``k`` that gives chosen closed-loop modes a target damping.

    The closed loop is ``G`` with ``u = k K y`` (``feedback`` as in
    :mod:`.mixsens`); hidden near-axis modes of ``G`` are left out as in
    :func:`reduce_controller`. The damping of the chosen modes, ``zeta(k)``, is their
    smallest damping ratio. ``k`` is found by scanning a logarithmic grid
    over ``gain_range`` (``k = 1`` included) for a sign change of
    ``zeta(k) - target_zeta`` with a stable loop, taking the one nearest to
    ``k = 1``, and refining it by Brent's method to a relative tolerance
    ``tol`` on ``k``.

    Parameters
    ----------
    G, K : LTI systems
    target_zeta : float
        Target damping ratio, 0 < target < 1.
    modes : (f_lo, f_hi) or sequence of complex
        Which modes: either a frequency band in Hz (every closed-loop pole
        with ``f_lo <= Im(p) / 2 pi <= f_hi``), or eigenvalues (rad/s) of
        the closed loop at ``k = 1`` (the nearest poles are taken and
        followed continuously along ``k``).
    feedback : {"positive", "negative"}
    gain_range : (float, float)
        Search interval for ``k``, ``0 < k_min < 1 < k_max``.
    n_grid : int
        Points of the logarithmic scan.
    tol : float
        Relative tolerance on ``k``.

    Returns
    -------
    GainScaling

    Raises
    ------
    UserError
        Bad arguments; no mode in the band; the target not reachable with a
        stable loop in ``gain_range`` (the message gives the damping range
        that is reachable).
    """
    if not (0 < target_zeta < 1):
        raise UserError(f"target_zeta must be in (0, 1), not {target_zeta!r}")
    if feedback not in FEEDBACK_CONVENTIONS:
        raise UserError(f"feedback must be 'positive' or 'negative', not {feedback!r}")
    kmin, kmax = (float(x) for x in gain_range)
    if not (0 < kmin < 1 < kmax and math.isfinite(kmax)):
        raise UserError(f"gain_range must satisfy 0 < k_min < 1 < k_max, not {gain_range!r}")
    Gs, Ks = _visible(G), ct.ss(K)
    sign = 1.0 if feedback == "positive" else -1.0

    def poles(k):
        return np.linalg.eigvals(_loop_matrix(Gs, Ks, sign * k))

    band = None
    refs = None
    if (isinstance(modes, tuple) and len(modes) == 2
            and all(isinstance(x, (int, float)) for x in modes)):
        band = (float(min(modes)), float(max(modes)))
        if band[0] < 0:
            raise UserError(f"frequency band must be >= 0 Hz, not {modes!r}")
    else:
        refs = np.atleast_1d(np.asarray(modes, complex))
        if refs.size == 0:
            raise UserError("modes is empty")

    def chosen(p, prev):
        if band is not None:
            f = frequency_hz(p)
            sel = p[(f >= band[0]) & (f <= band[1])]
            return sel
        return _match(p, prev)

    p1 = poles(1.0)
    if band is None:
        m1 = _match(p1, refs)
    else:
        m1 = chosen(p1, None)
        if m1.size == 0:
            raise UserError(f"no closed-loop pole with frequency in [{band[0]:g}, {band[1]:g}] Hz at k = 1")

    def lowest_damping(sel):
        return float(np.min(damping_ratio(sel, at_origin=0.0))) if sel.size else math.nan

    # Logarithmic scan in both directions from k = 1 (continuation for refs).
    nh = max(3, n_grid // 2)
    up = np.geomspace(1.0, kmax, nh)
    down = np.geomspace(1.0, kmin, nh)
    scan = {}
    for path in (up, down):
        prev = m1
        for k in path:
            p = poles(k)
            sel = chosen(p, prev)
            if band is None:
                prev = sel
            scan[float(k)] = (lowest_damping(sel), bool(np.all(p.real < 0)), sel)
    ks = np.array(sorted(scan))
    zs = np.array([scan[k][0] for k in ks])
    st = np.array([scan[k][1] for k in ks])
    z1 = scan[1.0][0]
    target = float(target_zeta)
    brackets = []
    for i in range(len(ks) - 1):
        a, b = zs[i] - target, zs[i + 1] - target
        if np.isfinite(a) and np.isfinite(b) and a * b <= 0 and (st[i] or st[i + 1]):
            brackets.append((ks[i], ks[i + 1]))
    if not brackets:
        ok = np.isfinite(zs) & st
        rng_txt = (f"[{np.min(zs[ok]):.4f}, {np.max(zs[ok]):.4f}]" if np.any(ok) else "none (unstable)")
        raise UserError(f"target damping {target:g} not reachable with a stable loop for k in "
                        f"[{kmin:g}, {kmax:g}]: the chosen modes' damping ranges over {rng_txt} "
                        f"(it is {z1:.4f} at k = 1)")
    lo, hi = min(brackets, key=lambda ab: abs(math.log(math.sqrt(ab[0] * ab[1]))))

    def track(k):
        # Damping at k, following the modes from the nearest grid point.
        k0 = ks[np.argmin(abs(np.log(ks) - math.log(k)))]
        sel = chosen(poles(k), scan[float(k0)][2])
        return lowest_damping(sel) - target, sel

    fa = track(lo)[0]
    if fa == 0:
        k_star = lo
    else:
        k_star = brentq(lambda k: track(k)[0], lo, hi, xtol=tol * lo, rtol=4 * np.finfo(float).eps)
    zval, sel = track(k_star)
    p = poles(k_star)
    stable = bool(np.all(p.real < 0))
    if not stable:
        raise UserError(f"the gain k = {k_star:.6g} that gives damping {target:g} makes the loop "
                        f"unstable (pole with Re = {np.max(p.real):.3g})")
    return GainScaling(gain=float(k_star), damping=zval + target, damping_unit_gain=z1,
                       modes=np.sort_complex(sel), closed_loop_poles=p, stable=stable)


# --------------------------------------------------------------------------


def _loop_matrix(G: ct.StateSpace, K: ct.StateSpace, k: float) -> np.ndarray:
    """State matrix of the loop y = G u, u = k K y (positive feedback with gain k)."""
    Ag, Bg, Cg, Dg = (np.asarray(x, float) for x in (G.A, G.B, G.C, G.D))
    Ak, Bk, Ck, Dk = (np.asarray(x, float) for x in (K.A, K.B, K.C, K.D))
    Ck, Dk = k * Ck, k * Dk
    ny = Cg.shape[0]
    # y = Cg xg + Dg u, u = Ck xk + Dk y  ->  (I - Dg Dk) y = Cg xg + Dg Ck xk
    Mi = np.linalg.inv(np.eye(ny) - Dg @ Dk)
    Cy = Mi @ np.hstack([Cg, Dg @ Ck])  # y in terms of [xg; xk]
    Cu = np.hstack([np.zeros((Ck.shape[0], Ag.shape[0])), Ck]) + Dk @ Cy
    ng, nk = Ag.shape[0], Ak.shape[0]
    A = np.block([[Ag, np.zeros((ng, nk))], [np.zeros((nk, ng)), Ak]])
    A = A + np.vstack([Bg @ Cu, Bk @ Cy])
    return A


def _visible(G) -> ct.StateSpace:
    """G without its hidden near-axis modes (they are loop poles no controller
    moves: the common-speed mode at s = 0 of the 68-bus plant, for one), so
    that stability and damping are judged on the modes the loop can act on."""
    return drop_hidden_axis_modes(ct.ss(G))[0]


def _loop_poles(G, K, feedback: str) -> np.ndarray:
    if feedback not in FEEDBACK_CONVENTIONS:
        raise UserError(f"feedback must be 'positive' or 'negative', not {feedback!r}")
    sign = 1.0 if feedback == "positive" else -1.0
    return np.linalg.eigvals(_loop_matrix(_visible(G), ct.ss(K), sign))


def _match(p: np.ndarray, refs: Sequence[complex]) -> np.ndarray:
    """For each reference, the nearest pole (without reuse)."""
    p = list(np.asarray(p, complex))
    out = []
    for r in np.atleast_1d(np.asarray(refs, complex)):
        if not p:
            break
        i = int(np.argmin([abs(q - r) for q in p]))
        out.append(p.pop(i))
    return np.array(out, complex)
