"""Running a continuous controller at the co-simulation step: Tustin, limits, anti-windup.

Discretization
--------------
The trapezoidal rule (Tustin / bilinear transform) integrates the controller
state in its original coordinates:

    (I - A h/2) x_k = (I + A h/2) x_{k-1} + (h/2) B (e_{k-1} + e_k),
    u_k = C x_k + D e_k,           e_k = y_k - bias,

with h = t_k - t_{k-1} (the step length the bridge announced with the
previous measurement). For a constant h this is exactly the bilinear
transform ``s = (2/h)(z-1)/(z+1)``, the usual emulation of an analogue
controller: it maps the stable half plane onto the unit disc (a stable design
stays stable at any step), keeps the DC gain, and has no extra delay (u_k
uses y_k, which the lockstep protocol provides). Because the update is
written per step, a step of a different length (the bridge shortens a step to
land on an event time) is handled exactly, with the matrices for that h.

What a step can represent: the bilinear map sends a real pole -a to
z = (1 - a h/2)/(1 + a h/2), negative once a h > 2 -- a sign-alternating mode
at the Nyquist rate that the continuous controller does not have -- and warps
frequencies by tan(w h/2)/(w h/2) (2 % at |p| h = 0.5). So every pole p of A
is checked against the step: |p| h > :data:`WARN_PH` gives a warning,
|p| h > :data:`REFUSE_PH` a refusal (:class:`StepTooLongError`) unless the
controller file says otherwise for that entry (``fast_poles``): ``warn``
runs it anyway, ``residualize`` replaces the modes beyond the bound by their
steady-state contribution (singular perturbation: the fast subsystem,
separated by an ordered Schur form and a Sylvester equation, becomes the
static gain -C_f A_f^-1 B_f added to D), which keeps the DC gain and the
slow dynamics -- the usual way to run a controller whose fastest modes the
sampling cannot resolve.

Limits and anti-windup
----------------------
The output is clipped to [u_min, u_max]. Anti-windup by conditional
integration: when the unclipped output lies beyond a limit and this step's
state update Δ would push it further out (c Δ has the sign of the
violation), the update is withheld (x_k = x_{k-1}) and the output is the
limit. An inward update is taken whole. The state therefore never winds up,
and the output leaves the limit as soon as the update would bring it back.

A freeze that lasts :data:`STALL_S` (5 s: longer than the freezes of a
clipped swing, which the robustness sweep's faults keep below it) is a
stall: with a constant input the withheld update is proposed again, the
same, at every step, so a controller whose output was still rising when it
hit the limit stays frozen there for good (in the robustness sweep's fault
at bus 48, cleared by 48-40, the SVC's and the CPS's commands stayed pinned
from the first swing to the end of the 30 s run that way; with the rule
below they leave their limits within the run). From then on only
the part of Δ that moves the output is withheld,

    x_k = x_{k-1} + Δ - P^-1 c^T (c Δ) / (c P^-1 c^T),

taken out along the shortest way in the metric of a Lyapunov matrix P of the
controller (A^T P + P A = -I, scipy), and the rest of the state goes on.
That cannot stall: under a constant input e whose unconstrained steady
output u_eq = K(0) e lies inside the limits, while the held output is beyond
the limit the distance |x - x_eq|_P to that steady state decreases at every
step (the Tustin map contracts in the P-metric, because the bilinear
transform keeps the Lyapunov inequality, and the P-orthogonal projection onto
the half-space {c z <= c x_{k-1}}, which holds x_eq, does not increase it),
so the state converges until the update turns inward and the output leaves
the limit. Why not that from the first clipped step, or the state projected onto the
limit itself: on the robustness sweep's faults both let more of them fail
to settle within 15 s (the state keeps moving while clipped in a swing), and
so did a 2 s stall limit (the freezes of the largest swings last longer);
docs/design.md, D26, has the counts. A controller
with a pole in the closed right half-plane has no such P: the identity
stands in and the guarantee is void (such a controller is warned about
anyway). Works for any state-space controller without a design-specific
back-calculation gain.

Non-finite measurements
-----------------------
A NaN or infinite y_k is ignored: the last command is held, the state is not
touched, and the next finite sample is integrated over the whole gap.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from interarea.controllers.spec import ControllerSpec
from interarea.core.errors import UserError
from interarea.design.linear.discretize import REFUSE_PH, WARN_PH, format_pole, residualize_abcd
from interarea.wire.topics import FLAG_ANTIWINDUP, FLAG_NONFINITE, FLAG_REPEAT, FLAG_SATURATED

#: A freeze of the anti-windup this long is a stall (module docstring), s.
STALL_S = 5.0
METHOD = "tustin (trapezoidal, original coordinates), conditional-integration anti-windup, stalls broken by projection"


class StepTooLongError(UserError):
    """A controller pole the step cannot represent."""


@dataclass(frozen=True)
class PoleCheck:
    """Result of :func:`check_step`.

    Attributes
    ----------
    worst_ph : float
        Largest |p| h over the controller's poles (0 for a static gain).
    worst_pole : complex or None
    warnings : list of str
    """

    worst_ph: float
    worst_pole: complex | None
    warnings: list


def check_step(spec: ControllerSpec, h: float, allow_fast_poles: bool = False) -> PoleCheck:
    """Check the controller's poles against the step ``h``.

    Parameters
    ----------
    spec : ControllerSpec
    h : float
        Step size, s.
    allow_fast_poles : bool
        Turn the refusal into a warning.

    Returns
    -------
    PoleCheck

    Raises
    ------
    StepTooLongError
        If a pole has |p| h > REFUSE_PH and ``allow_fast_poles`` is false, or
        if I - A h/2 is singular.
    """
    if not (math.isfinite(h) and h > 0):
        raise UserError(f"step size {h!r} s is invalid: it must be positive")
    if spec.order == 0:
        return PoleCheck(0.0, None, [])
    poles = np.linalg.eigvals(spec.A)
    ph = np.abs(poles) * h
    i = int(np.argmax(ph))
    worst, pole = float(ph[i]), complex(poles[i])
    warnings = []
    what = f"{spec.device} controller pole {format_pole(pole)} rad/s at step {h:g} s: |p|h = {worst:.3g}"
    if worst > REFUSE_PH:
        msg = (f"{what} > {REFUSE_PH:g}; the bilinear map cannot represent it (z < 0 or frequency "
               f"beyond what the step resolves); shorten the step below {REFUSE_PH / abs(pole):.3g} s "
               f"or reduce the controller")
        if not allow_fast_poles:
            raise StepTooLongError(msg)
        warnings.append(msg + " (allowed by request)")
    elif worst > WARN_PH:
        warnings.append(f"{what} > {WARN_PH:g}: frequency warp {_warp(worst):.1%} at that pole")
    if np.any(np.isclose(poles * h / 2, 1.0)):
        raise StepTooLongError(f"{spec.device} controller: I - A h/2 is singular at step {h:g} s")
    return PoleCheck(worst, pole, warnings)


def residualize_fast_modes(spec: ControllerSpec, h: float, bound: float = REFUSE_PH):
    """Replace the modes with |p| h > ``bound`` by their DC contribution (singular perturbation).

    Parameters
    ----------
    spec : ControllerSpec
    h : float
        Step size, s.
    bound : float

    Returns
    -------
    (ControllerSpec, int)
        The reduced controller and the number of modes removed.

    Raises
    ------
    StepTooLongError
        If a fast mode is not asymptotically stable (it cannot be replaced by its steady state).
    """

    if spec.order == 0:
        return spec, 0
    try:
        a, b, c, d, n_fast = residualize_abcd(spec.A, spec.B, spec.C, spec.D, bound / h)
    except ValueError as exc:
        raise StepTooLongError(f"{spec.device} controller: {exc}") from None
    if n_fast == 0:
        return spec, 0
    n_slow = a.shape[0]
    red = dataclasses.replace(spec, A=a, B=b.reshape(n_slow, 1), C=c.reshape(1, n_slow), D=d.reshape(1, 1))
    return red, n_fast


def _warp(ph: float) -> float:
    x = min(ph / 2, 1.5)
    return math.tan(x) / x - 1.0


def antiwindup_direction(A: np.ndarray, c: np.ndarray) -> np.ndarray | None:
    """The direction ``P^-1 c^T / (c P^-1 c^T)`` along which anti-windup takes out an update's outward part
    (module docstring).

    ``P`` solves ``A^T P + P A = -I`` (scipy) when every eigenvalue of ``A`` has a negative real part;
    otherwise the identity stands in for it (no convergence guarantee). None when the output does
    not depend on the state (``c = 0``): there is nothing to project.
    """
    from scipy.linalg import solve_continuous_lyapunov

    A = np.asarray(A, dtype=float)
    c = np.asarray(c, dtype=float)
    if not np.any(c):
        return None
    w = c
    if np.all(np.linalg.eigvals(A).real < 0):
        P = solve_continuous_lyapunov(A.T, -np.eye(A.shape[0]))
        w = np.linalg.solve((P + P.T) / 2, c)
    return w / float(c @ w)


class DiscreteController:
    """One SISO controller stepped at the measurement instants.

    Parameters
    ----------
    spec : ControllerSpec
    h : float
        Nominal step size (checked with :func:`check_step`; other step
        lengths are accepted at run time, with their own matrices).
    allow_fast_poles : bool

    Notes
    -----
    The same object runs inside a ROS node and inside the in-process
    reference run, so the two compute bit-identical commands.
    """

    def __init__(self, spec: ControllerSpec, h: float, allow_fast_poles: bool = False):
        self.h = float(h)
        self.residualized = 0
        if spec.fast_poles == "residualize":
            spec, self.residualized = residualize_fast_modes(spec, self.h)
        self.spec = spec
        self.pole_check = check_step(spec, self.h, allow_fast_poles or spec.fast_poles == "warn")
        n = spec.order
        self._A = spec.A
        self._b = spec.B[:, 0] if n else np.zeros(0)
        self._c = spec.C[0, :] if n else np.zeros(0)
        self._d = float(spec.D[0, 0])
        self._projection = antiwindup_direction(spec.A, self._c) if n else None
        self._cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self.reset()

    def reset(self) -> None:
        """Back to the state before the first sample (x = 0, bias unknown if 'first')."""
        self.x = np.zeros(self.spec.order)
        self.bias = self.spec.input_bias
        self.u = 0.0            # last command (held on a non-finite sample)
        self.flags = 0
        self.k_last: int | None = None   # step of the last answered measurement
        self._k_good: int | None = None  # step / time / error / h of the last finite sample
        self._t_good = 0.0
        self._e_good = 0.0
        self._h_good = 0.0
        self.n_nonfinite = 0
        self.n_saturated = 0
        self.n_steps = 0
        self._frozen_s = 0.0     # how long the update has been withheld without a break, s

    def _matrices(self, h: float) -> tuple[np.ndarray, np.ndarray]:
        """(P, q) with x_k = P x_{k-1} + q (e_{k-1} + e_k) for a step h."""
        m = self._cache.get(h)
        if m is None:
            n = self.spec.order
            eye = np.eye(n)
            left = eye - self._A * (h / 2)
            P = np.linalg.solve(left, eye + self._A * (h / 2))
            q = np.linalg.solve(left, self._b * (h / 2))
            if len(self._cache) > 32:  # gap steps of odd lengths must not grow it without bound
                self._cache.clear()
            self._cache[h] = m = (P, q)
        return m

    def step(self, k: int, t: float, h_next: float, y: float) -> tuple[float, int]:
        """Answer the measurement of step k.

        Parameters
        ----------
        k : int
            Step index (consecutive in normal operation).
        t : float
            Time of the measurement, s.
        h_next : float
            Length of the step that follows, s (used at the next call).
        y : float
            Raw measured value (pu); NaN/inf is ignored and the command held.

        Returns
        -------
        u : float
            Supplementary signal for the step starting at t.
        flags : int
            Bit set of FLAG_* (topics module).
        """
        if self.k_last is not None and k == self.k_last:
            return self.u, self.flags | FLAG_REPEAT
        self.k_last = k
        self.n_steps += 1
        if not math.isfinite(y):
            self.n_nonfinite += 1
            self.flags = FLAG_NONFINITE
            return self.u, self.flags
        flags = 0
        if self.bias is None:
            self.bias = float(y)
        e = float(y) - self.bias
        c, d = self._c, self._d
        h = 0.0
        if self._k_good is None or self.spec.order == 0:
            x_new = self.x
        else:
            # The announced step when consecutive, else the whole gap since the last finite sample.
            h = self._h_good if k == self._k_good + 1 else float(t - self._t_good)
            P, q = self._matrices(h)
            x_new = P @ self.x + q * (self._e_good + e)
        u = float(c @ x_new) + d * e if self.spec.order else d * e
        lo, hi = self.spec.u_min, self.spec.u_max
        frozen = False
        if (u > hi or u < lo) and self._projection is not None:
            du = float(c @ (x_new - self.x))
            if (u > hi and du > 0) or (u < lo and du < 0):
                if self._frozen_s < STALL_S:
                    x_new = self.x              # conditional integration: the update withheld
                else:
                    # a stall: only the outward part withheld (module docstring)
                    x_new = x_new - self._projection * du
                frozen = True
                flags |= FLAG_ANTIWINDUP
        self._frozen_s = self._frozen_s + h if frozen else 0.0
        if u > hi or u < lo:
            u = hi if u > hi else lo
            flags |= FLAG_SATURATED
            self.n_saturated += 1
        self.x = x_new
        self._k_good, self._t_good, self._e_good, self._h_good = k, float(t), e, float(h_next)
        self.u, self.flags = u, flags
        return u, flags

    def describe(self) -> str:
        """One line: order, step, method, worst |p|h."""
        res = f", {self.residualized} fast mode(s) residualized" if self.residualized else ""
        return (f"{self.spec.device}: order {self.spec.order}{res}, step {self.h:g} s, {METHOD}, "
                f"max |p|h = {self.pole_check.worst_ph:.3g}")
