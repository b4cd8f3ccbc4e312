"""Multi-model retuning of the decentralized controllers (beyond the paper).

Status: on by default (``interarea design --no-retune`` skips it). On the
committed design it moves ``interarea evaluate`` from 2 to 11 of the 11 rows
meeting the robustness criteria, every row stable, keeps the devices off
their limits in the paper's fault and lets its oscillation settle within
15 s; what it costs and what it does not reach is in docs/design.md (the
retuning and its decision records).

The sequential H-infinity design (:mod:`.sequential`) sees one operating point,
the 700 MW base case (and checks the post-fault one). On this model its
controllers do not hold the damping over the operating points of the paper's
Tables V-VII: mode 3 ends just below 0.10 at six of them, mode 2 well below at
constant-current and constant-power loads (``interarea design --no-retune``
then ``interarea evaluate``).
This stage keeps each H-infinity controller's zeros and real poles and adds,
per device, a gain, one lead-lag and a washout in series, and a factor ``r_i``
on the damping ratio of the controller's own complex pole pairs
(:func:`with_pole_damping`)::

    K_i'(s) = g_i * (1 + s T1_i) / (1 + s T2_i) * (s Tw / (1 + s Tw)) * K_i(s; r_i)

The washout (``Tw``, fixed) makes every controller's DC gain exactly zero: a
damping controller must not move the steady state, and the CPS on 37-65, the
only branch of the swing bus, would otherwise turn every relative angle. The
pole-damping factor is there because the SVC's reduced H-infinity controller
is a resonance of its own: in closed loop it rang in G14's angle, the
slowest part of the fault run, and no gain or lead-lag in series damps it
(more SVC gain made it ring longer; docs/design.md, decision D11). The
4 x 3 parameters minimize, over a set of linearized operating points (the
*model set*),

    J = sum_points [ sum_{lambda: f in band} max(0, zeta_t - zeta(lambda))^2
                     + w_f sum_{lambda: f in floor band} max(0, zeta_f - zeta(lambda))^2
                     + w_s * sum_lambda max(0, Re(lambda) + sigma_min)^2
                     + w_s * sum_{lambda: f in band} max(0, Re(lambda) + sigma_osc)^2
                     + w_s * max(0, |z|_fast - z_max)^2 ]
        + w_e * sum_transients violation


(the common-speed eigenvalue left out): every oscillatory pole in the band
(0.02-1 Hz: the slow swings a CPS loop can make by turning the swing bus are
in it) is pushed to a damping of at least ``zeta_t``, and much harder (``w_f``)
every one of the floor band (0.02-0.75 Hz) below the floor ``zeta_f`` (the 0.10
of the robustness criteria, with a margin). The floor band stops below mode 4
(0.79 Hz, G14-G16): the criteria ask it only not to lose damping, and only the
SVC reaches it, with B far beyond its limits, so with the floor on it the
search spent the SVC's range on mode 4 and left 900 MW's mode 2 below 0.10
(docs/design.md, decision D15). Every pole is
kept to the left of ``-sigma_min`` and every oscillatory one to the left of
``-sigma_osc``, and the loop sampled as the co-simulation runs it (zero-order-
hold plant, Tustin controllers, :func:`~interarea.design.robustness.evaluate.sampled_check`)
keeps its eigenvalues beyond a quarter of the sampling rate inside
``|z| <= z_max``: a large high-frequency controller gain that continuous time
tolerates rings at the Nyquist rate in the co-simulation. Poles no controller
can move (the local modes) add a constant. The last term keeps the devices off their limits
after the paper's fault: its linear post-fault response from the state at the clearing
(:mod:`interarea.design.robustness.fault_transient`) must keep kc, B and phi ``limit_margin`` of
their range inside their limits
and each supplementary command below ``1 - limit_margin`` of its limit (why 4 %: docs/design.md,
decision D14). The minimizer
is Powell's method (scipy): derivative-free, since J
has kinks where eigenvalues cross; its convergence is reported, and a run that
stops on its evaluation budget says so. The starts are probed side by side, and
the continued search splits each evaluation's terms with a worker that keeps its share
(:mod:`interarea.core.parallel`; the same result with any number of workers). T1, T2 are kept inside
``lead_lag_range`` by a smooth map, the gain and the pole-damping factor are on a log scale.

The search runs on reduced models: each point's plant, from the three
supplementary inputs to the controllers' signals, is cut by balanced
truncation (:func:`~interarea.design.linear.reduction.balanced_truncation`, modes
with Re >= -1e-3 kept exactly) to ``model_order`` states (default 50 of
about 128), which makes an evaluation several times cheaper at a damping
error far below the criteria's resolution (docs/design.md, decision D13,
says what was measured). What is dropped is
what the three channels neither excite nor see (local modes), which no
controller moves. The fault transient is reduced the same way
(:func:`~interarea.design.robustness.fault_transient.reduced_transient`). The result
reports J on the full models beside J on the reduced ones, and every check
afterwards uses the full models.

Afterwards every point of the model set and every point of a *validation set*
(operating points not in the model set) is checked: closed-loop stability,
stability sampled at the co-simulation step with the Nyquist margin of
:func:`interarea.design.robustness.evaluate.sampled_check`, and the tracked inter-area
modes. The model set defaults to the distinct operating points of Tables
V-VII, so ``interarea evaluate`` on the retuned controllers is an in-sample
check; the validation set is the out-of-sample one.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import control as ct
import numpy as np
from scipy.optimize import minimize
from scipy.signal import ss2tf, tf2ss

from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio
from interarea.core.parallel import InProcessPool
from interarea.design.grid.case import load_case
from interarea.design.linear.closedloop import close_loops
from interarea.design.linear.linearize import LinearModel
from interarea.design.linear.reduction import balanced_truncation
from interarea.design.robustness.evaluate import (
    LoopController,
    SampledCheck,
    closed_loop_modes,
    sampled_check,
    zoh_plant,
)
from interarea.design.robustness.fault_transient import (
    FaultTransient,
    limit_violation,
    reduced_transient,
    squared_excess,
    transient_peaks,
)
from interarea.design.robustness.paper_tables import ALL_ROWS, TableRow


@dataclass
class RetuneOptions:
    """Settings of :func:`retune`."""

    zeta_target: float = 0.15
    zeta_floor: float = 0.125
    floor_weight: float = 300.0
    band_hz: tuple[float, float] = (0.02, 1.0)
    #: Band of the floor term (None: ``band_hz``): below mode 4 (0.79 Hz), which the criteria ask
    #: only not to lose damping and which only the SVC reaches (see the module docstring).
    floor_band_hz: tuple[float, float] | None = (0.02, 0.75)
    sigma_min: float = 0.05
    sigma_osc: float = 0.1
    stability_weight: float = 100.0
    #: Bound on |z| beyond a quarter of the sampling rate (below the evaluation's NYQUIST_MARGIN).
    sampled_fast_max: float = 0.9
    washout: float = 10.0
    lead_lag_range: tuple[float, float] = (0.02, 30.0)
    gain_range: tuple[float, float] = (1e-3, 1e4)
    #: Range of the factor on the damping ratio of each controller's complex poles
    #: (:func:`with_pole_damping`); None keeps the controllers' poles.
    pole_damping_range: tuple[float, float] | None = (0.5, 10.0)
    max_evaluations: int = 2500
    #: Starting points, per device (gain, T1, T2[, pole-damping factor, default 1]): Powell finds
    #: local minima, so each start is probed with ``probe_evaluations`` and the best continued.
    #: (1, 1, 1) is the sequential design itself (the lead-lag is 1); (10, 0.1, 10) adds phase lag
    #: in the band. Two, one per core here: a third, (1, 1, 0.1) (phase lead), never won and
    #: cost a second round of probes.
    starts: tuple = ((1.0, 1.0, 1.0), (10.0, 0.1, 10.0))
    probe_evaluations: int = 300
    #: Powell's stopping tolerances: on the (log) parameters and on J (relative); and J below
    #: ``j_met`` ends the search (every target met to about 1e-3 in damping ratio).
    xtol: float = 1e-3
    ftol: float = 3e-3
    j_met: float = 1e-6
    step_size: float = 0.01
    #: Order of each point's reduced plant in the search (0: the full models).
    model_order: int = 50
    #: Weight of the fault transient's limit violation (:mod:`interarea.design.robustness.fault_transient`), its margin
    #: (fraction of each device's range kept free) and its horizon, s.
    effort_weight: float = 100.0
    limit_margin: float = 0.04
    transient_horizon: float = 8.0
    #: The report's settling prediction: the tail of each settling signal's oscillation after this
    #: time after the clearing (s), relative to its peak (:func:`~.fault_transient.transient_peaks`).
    settle_by: float = 13.0

    def to_json(self) -> dict:
        return {"zeta_target": self.zeta_target, "zeta_floor": self.zeta_floor,
                "floor_weight": self.floor_weight, "band_hz": list(self.band_hz),
                "floor_band_hz": None if self.floor_band_hz is None else list(self.floor_band_hz),
                "sigma_min": self.sigma_min,
                "sigma_osc": self.sigma_osc,
                "stability_weight": self.stability_weight, "sampled_fast_max": self.sampled_fast_max,
                "washout": self.washout,
                "lead_lag_range": list(self.lead_lag_range), "gain_range": list(self.gain_range),
                "pole_damping_range": None if self.pole_damping_range is None else list(self.pole_damping_range),
                "max_evaluations": self.max_evaluations,
                "starts": [list(s) for s in self.starts], "probe_evaluations": self.probe_evaluations,
                "xtol": self.xtol, "ftol": self.ftol, "j_met": self.j_met, "step_size": self.step_size,
                "model_order": self.model_order, "effort_weight": self.effort_weight,
                "limit_margin": self.limit_margin, "transient_horizon": self.transient_horizon,
                "settle_by": self.settle_by}


#: Operating points outside the model set, for the out-of-sample check.
VALIDATION_ROWS = (
    TableRow("validation", "300 MW", "-", 300.0, None, False, None, ()),
    TableRow("validation", "600 MW", "-", 600.0, None, False, None, ()),
    TableRow("validation", "800 MW", "-", 800.0, None, False, None, ()),
    TableRow("validation", "CP, 500 MW", "-", 500.0, "cp", False, None, ()),
    TableRow("validation", "CC, 900 MW", "-", 900.0, "cc", False, None, ()),
    TableRow("validation", "outage 1-27, 900 MW", "-", 900.0, None, False, "1-27", ()),
)


def model_set_rows(rows=ALL_ROWS, case=None) -> list[TableRow]:
    """The distinct operating points of ``rows``: Tables V-VII give 10 of 11.

    Two rows are the same point when they have the same tie flow, motor and outage and every
    bus has the same load mix -- compared on the case (default: the shipped one), so the
    700 MW row (the case's own mix, all constant impedance) and the CI row coincide.
    """
    base = case if case is not None else load_case()

    seen, out = set(), []
    for r in rows:
        key = (r.tie_flow_mw, base.load_mix(r.load_model), r.motor, r.outage)
        if key not in seen:
            seen.add(key)
            out.append(r)
    return out


@dataclass
class PointCheck:
    """One operating point with the retuned controllers."""

    name: str
    in_model_set: bool
    stable: bool
    max_real: float
    sampled: SampledCheck
    modes: list          # tracked inter-area modes: (open-loop eigenvalue, closed-loop eigenvalue)
    lowest_band_zeta: float


@dataclass
class RetuneResult:
    """The retuned controllers and how they were found."""

    controllers: dict            # device -> (signal, StateSpace)
    parameters: dict             # device -> {gain, t_lead, t_lag, washout}
    objective_start: float
    objective_end: float          # on the models the search used (reduced, see model_order)
    objective_end_full: float     # the same controllers on the full models
    evaluations: int
    converged: bool
    message: str
    points: list = field(default_factory=list)       # PointCheck, model set then validation set
    transients: list = field(default_factory=list)   # (FaultTransient, TransientPeaks) at the end
    seconds: float = 0.0
    options: RetuneOptions = field(default_factory=RetuneOptions)


def search_model(lin, signals, order: int):
    """``lin`` cut to its supplementary inputs -> ``signals`` channel, reduced to ``order`` states.

    Balanced truncation (SLICOT through :func:`~interarea.design.linear.reduction.balanced_truncation`)
    with the modes at Re >= -1e-3 (the common-speed mode) carried over exactly. ``order`` 0 or
    at least the plant's order returns the channel unreduced.

    Returns
    -------
    (LinearModel, float)
        The model (same input and signal names) and the truncation's error bound
        on ``||G - Gr||_inf`` (0 when unreduced).
    """
    rows = [lin.output_names.index(s) for s in signals]
    channel = replace(lin, c=lin.c[rows], d=lin.d[rows], output_names=list(signals), y0=lin.y0[rows])
    if order <= 0 or order >= lin.n_states:
        return channel, 0.0
    red = balanced_truncation(channel.state_space(), order, method="truncate", stability_margin=1e-3)
    r = red.sys
    n = r.nstates
    return replace(channel, a=np.asarray(r.A), b=np.asarray(r.B), c=np.asarray(r.C), d=np.asarray(r.D),
                   state_names=[f"balanced.x{i + 1}" for i in range(n)], x0=np.zeros(n),
                   notes=channel.notes + [f"balanced truncation to {n} states for the retuning search "
                                          f"(error bound {red.error_bound:.3g})"]), red.error_bound


def _washout_lead_lag(gain: float, t_lead: float, t_lag: float, washout: float) -> tuple:
    """(A, B, C, D) of ``gain (1 + s T1) / (1 + s T2) * s Tw / (1 + s Tw)`` (scipy ``tf2ss``)."""
    return tf2ss(gain * np.array([t_lead * washout, washout, 0.0]),
                 np.array([t_lag * washout, t_lag + washout, 1.0]))


def _series(first: tuple, second: tuple) -> tuple:
    """(A, B, C, D) of ``second(first(u))``, state ``[x_first, x_second]``.

    By hand rather than python-control's ``*``: the search builds the controllers some
    10^4 times, and the StateSpace objects cost more than the whole eigen-analysis."""
    a1, b1, c1, d1 = first
    a2, b2, c2, d2 = second
    n1, n2 = a1.shape[0], a2.shape[0]
    a = np.block([[a1, np.zeros((n1, n2))], [b2 @ c1, a2]])
    return a, np.vstack([b1, b2 @ d1]), np.hstack([d2 @ c1, c2]), d2 @ d1


#: Largest damping ratio :func:`with_pole_damping` gives a controller pole pair.
POLE_ZETA_MAX = 0.95


def _is_complex(p: complex) -> bool:
    return abs(p.imag) > 1e-9 * max(1.0, abs(p))


def has_complex_poles(k) -> bool:
    """Whether controller ``k`` (anything with A) has a complex pole pair to damp."""
    a = np.asarray(k.A, dtype=float)
    return a.size > 0 and any(_is_complex(p) for p in np.linalg.eigvals(a))


def with_pole_damping(k, factor: float) -> LoopController:
    """The controller with the damping ratio of each complex pole pair times ``factor``.

    Each pair ``|p| (-zeta +- j sqrt(1 - zeta^2))`` moves to ``zeta' = min(factor * zeta,
    POLE_ZETA_MAX)`` at the same natural frequency ``|p|``; real poles, zeros and the
    leading coefficients stay. ``k`` is anything with A, B, C, D (a control.StateSpace, a
    LoopController); the result is its matrices, unchanged when ``factor == 1`` or ``k`` has no
    complex poles.

    Why: an H-infinity controller reduced to a few states can keep a lightly damped
    resonance of its own (the SVC's: 0.42 Hz, zeta 0.10), which in closed loop rings as
    a slow, poorly damped mode that no gain or lead-lag in series can damp (more gain
    only makes it ring longer). The transfer function is rebuilt from its poles (scipy
    ``ss2tf``/``tf2ss``, numpy ``poly``): exact enough for the 2-5 states of a reduced controller.
    """
    m = LoopController.of(k)
    if factor == 1.0 or not has_complex_poles(m):
        return m
    num, den = ss2tf(m.A, m.B, m.C, m.D)
    poles = []
    for p in np.roots(den):
        if _is_complex(p):
            w = abs(p)
            z = min(factor * damping_ratio(p), POLE_ZETA_MAX)
            p = w * complex(-z, math.copysign(math.sqrt(1.0 - z * z), p.imag))
        poles.append(p)
    num = np.trim_zeros(num[0], "f") if np.any(num[0]) else np.array([0.0])
    return LoopController(*tf2ss(num, den[0] * np.real(np.poly(poles))))


def _band(eigs: np.ndarray, band_hz) -> tuple[np.ndarray, np.ndarray]:
    """Damping ratios of ``eigs`` and the mask of those whose frequency lies in the band."""
    f = np.abs(eigs.imag) / (2 * math.pi)
    z = damping_ratio(eigs, at_origin=0.0)
    return z, (f >= band_hz[0]) & (f <= band_hz[1])


def _band_objective(eigs: np.ndarray, o: RetuneOptions) -> float:
    z, sel = _band(eigs, o.band_hz)
    floor = sel if o.floor_band_hz is None else _band(eigs, o.floor_band_hz)[1]
    return float(np.sum(np.maximum(0.0, o.zeta_target - z[sel]) ** 2)
                 + o.floor_weight * np.sum(np.maximum(0.0, o.zeta_floor - z[floor]) ** 2)
                 + o.stability_weight * np.sum(np.maximum(0.0, eigs.real + o.sigma_min) ** 2)
                 + o.stability_weight * np.sum(np.maximum(0.0, eigs.real[sel] + o.sigma_osc) ** 2))


def _without_common_mode(a: np.ndarray) -> np.ndarray:
    ev = np.linalg.eigvals(a)
    return np.delete(ev, np.argmin(np.abs(ev)))


class _Parametrization:
    """x (4 per device: log gain, T1 and T2 through a logistic map, log pole-damping factor) <-> controllers."""

    def __init__(self, base: dict, o: RetuneOptions):
        self.base, self.o = base, o
        lo, hi = o.lead_lag_range
        if not (0 < lo < hi):
            raise UserError(f"lead_lag_range {o.lead_lag_range}: need 0 < low < high")
        self._lo, self._span = lo, math.log(hi / lo)
        # only controllers with a complex pole pair have a damping to change
        self._resonant = {d for d, (_, k) in base.items() if has_complex_poles(k)}

    def time_constant(self, v: float) -> float:
        return self._lo * math.exp(self._span / (1.0 + math.exp(-v)))

    def variable(self, t: float) -> float:
        """The inverse of :meth:`time_constant` (``t`` clipped into the range)."""
        r = math.log(min(max(t, self._lo * 1.0001), self._lo * math.exp(self._span) * 0.9999) / self._lo)
        return -math.log(self._span / r - 1.0)

    def start(self, gain: float, t_lead: float, t_lag: float, pole_damping: float = 1.0) -> np.ndarray:
        """x of the same (gain, T1, T2, pole-damping factor) for every device."""
        return np.tile([math.log(gain), self.variable(t_lead), self.variable(t_lag), math.log(pole_damping)],
                       len(self.base))

    def parameters(self, x: np.ndarray) -> dict:
        return {d: {"gain": math.exp(x[4 * i]), "t_lead": self.time_constant(x[4 * i + 1]),
                    "t_lag": self.time_constant(x[4 * i + 2]),
                    "pole_damping": (math.exp(x[4 * i + 3]) if self.o.pole_damping_range is not None
                                     and d in self._resonant else 1.0),
                    "washout": self.o.washout}
                for i, d in enumerate(self.base)}

    def controllers(self, x: np.ndarray, state_space: bool = True) -> dict:
        """``device -> (signal, K_i')``: control.StateSpace, or (``state_space=False``, for the
        search) :class:`~interarea.design.robustness.evaluate.LoopController` matrices."""
        out = {}
        for d, p in self.parameters(x).items():
            sig, k = self.base[d]
            k = with_pole_damping(k, p["pole_damping"])
            m = _series((k.A, k.B, k.C, k.D), _washout_lead_lag(p["gain"], p["t_lead"], p["t_lag"], p["washout"]))
            out[d] = (sig, ct.ss(*m) if state_space else LoopController(*m))
        return out


class _LoopCache:
    """The controllers at the last ``x`` asked for: every term of one evaluation closes the same
    loops, so they are built once per ``x``."""

    def __init__(self, par: _Parametrization):
        self.par = par
        self.key: bytes | None = None
        self.loops: dict = {}

    def __call__(self, x) -> dict:
        key = np.asarray(x, dtype=float).tobytes()
        if self.key != key:
            self.key, self.loops = key, self.par.controllers(x, state_space=False)
        return self.loops


@dataclass
class _TransientTerm:
    """J's term of one fault transient: the weighted limit violation of its linear response."""

    loops: _LoopCache
    transient: FaultTransient
    o: RetuneOptions

    def __call__(self, x) -> float:
        o = self.o
        peaks = transient_peaks(self.transient, self.loops(x), o.transient_horizon)
        return o.effort_weight * limit_violation(self.transient, peaks, o.limit_margin)


@dataclass
class _PointTerm:
    """J's term of one operating point: the band and stability terms of its closed loop, and the
    bound on the sampled loop's fast ``|z|``."""

    loops: _LoopCache
    lin: LinearModel
    zoh: object            # the plant's part of the sampled loop (zoh_plant)
    o: RetuneOptions

    def __call__(self, x) -> float:
        o = self.o
        loops = self.loops(x)
        fast = sampled_check(self.lin, loops, o.step_size, self.zoh).fast_abs
        return (_band_objective(_without_common_mode(close_loops(self.lin, loops).a), o)
                + o.stability_weight * squared_excess(fast - o.sampled_fast_max))


def _objective_terms(loops: _LoopCache, plants: list, transients, o: RetuneOptions) -> list:
    """J's terms, one per fault transient, then one per operating point; J is their sum in this
    order (the same with any split over processes, core/parallel.py: DaskPool.split_terms).

    ``plants`` holds each point's model with its sampled-loop part, :func:`_with_zoh`."""
    return ([_TransientTerm(loops, tr, o) for tr in transients]
            + [_PointTerm(loops, lin, zoh, o) for lin, zoh in plants])


def _with_zoh(models, step: float) -> list:
    """``(model, the plant's part of its sampled loop)`` for each model: computed once per point."""
    return [(lin, zoh_plant(lin, step)) for lin in models]


def _search_bounds(o: RetuneOptions, n_devices: int) -> list:
    """Bounds on x, four per device: they keep the line searches finite.

    The log gain within ``gain_range``, the logistic variables of T1 and T2 within +-12 (the time
    constants then lie within 1e-5 of the range ends), the log pole-damping factor within
    ``pole_damping_range`` (held at 0 without one).
    """
    pd = (0.0, 0.0) if o.pole_damping_range is None else tuple(math.log(v) for v in o.pole_damping_range)
    log_gain = (math.log(o.gain_range[0]), math.log(o.gain_range[1]))
    return [b for _ in range(n_devices) for b in (log_gain, (-12.0, 12.0), (-12.0, 12.0), pd)]


class _TargetsMet(Exception):
    """J fell to ``j_met``: raised by the objective to end scipy's Powell run at that evaluation.

    scipy offers no other way out of a minimization from inside the objective (its callback runs
    once per iteration, evaluations later). It never leaves :meth:`_Search.minimize`, which turns
    it into a :class:`_PowellRun` with ``targets_met`` set.
    """


@dataclass
class _PowellRun:
    """One Powell minimization of J."""

    fun: float
    x: np.ndarray
    #: J reached ``j_met``, which ended the run; ``fun`` and ``x`` are then the search's best point.
    targets_met: bool
    #: scipy's OptimizeResult (None when the targets ended the run).
    result: object = None


@dataclass
class _Probe:
    """One start's probe run as it comes back from its worker."""

    fun: float
    x: np.ndarray
    targets_met: bool
    #: Evaluations the probe made.
    evaluations: int
    #: The best point the probing process had seen at the probe's end (the evaluations before the
    #: probe included).
    best_j: float
    best_x: np.ndarray


def _targets_met_message(o: RetuneOptions) -> str:
    """How :func:`retune` reports a search that J <= ``j_met`` ended."""
    return f"every target met (J <= {o.j_met:g})"


class _Search:
    """The minimization of J over x: the starts probed side by side, then the best one continued.

    Attributes
    ----------
    terms : list of callable
        J's terms (:func:`_objective_terms`): ``J(x) = sum(f(x) for f in terms)``.
    evaluations : int
        Evaluations of J so far, those of the probes in other processes included.
    best_j, best_x : float, numpy.ndarray or None
        The lowest J evaluated and its x (``best_x`` None before the first evaluation).
    """

    def __init__(self, par: _Parametrization, terms: list, bounds: list, o: RetuneOptions, say):
        self.par, self.terms, self.bounds, self.o, self.say = par, terms, bounds, o, say
        self.evaluations = 0
        self.best_j = math.inf
        self.best_x: np.ndarray | None = None

    def values_here(self, x) -> list:
        """J's terms at x, computed in this process."""
        return [f(x) for f in self.terms]

    def evaluate(self, x, term_values) -> float:
        """J at x from ``term_values(x)`` (:meth:`values_here`, or a split's ``values``), counted and
        kept when it is the lowest so far."""
        self.evaluations += 1
        j = float(sum(term_values(x)))
        if self.evaluations % 250 == 0:
            self.say(f"retuning: {self.evaluations} evaluations, J = {j:.4g}")
        if self.best_x is None or j < self.best_j:
            self.best_j, self.best_x = j, np.array(x, dtype=float)
        return j

    def _objective(self, x, term_values) -> float:
        j = self.evaluate(x, term_values)
        if j <= self.o.j_met:
            raise _TargetsMet
        return j

    def minimize(self, x0, budget: int, term_values) -> _PowellRun:
        """Powell's method from ``x0`` with at most ``budget`` evaluations."""
        o = self.o
        try:
            r = minimize(self._objective, x0, args=(term_values,), method="Powell", bounds=self.bounds,
                         options={"maxfev": budget, "xtol": o.xtol, "ftol": o.ftol})
        except _TargetsMet:
            return _PowellRun(fun=self.best_j, x=self.best_x, targets_met=True)
        return _PowellRun(fun=float(r.fun), x=np.array(r.x, dtype=float), targets_met=False, result=r)

    def probe(self, start) -> _Probe:
        """One start's Powell run on ``probe_evaluations`` (a task of :meth:`probe_starts`)."""
        before = self.evaluations
        run = self.minimize(self.par.start(*start), self.o.probe_evaluations, self.values_here)
        made = self.evaluations - before
        self.say(f"retuning: start (gain, T1, T2) = {start}: J = {run.fun:.4g} after {made} evaluations")
        return _Probe(fun=run.fun, x=run.x, targets_met=run.targets_met, evaluations=made,
                      best_j=self.best_j, best_x=self.best_x)

    def probe_starts(self, pool) -> list[_Probe]:
        """Every start probed, side by side on ``pool`` (core/parallel.py).

        In another process the evaluation count and the best point move in that process only, so
        both are merged here from what the probes send back (in this process they already moved:
        the merge gives the same).
        """
        before = self.evaluations
        probes = pool.map(self.probe, self.o.starts)
        for p in probes:
            if isinstance(p, UserError):
                raise p
        self.evaluations = before + sum(p.evaluations for p in probes)
        self.best_j, self.best_x = min([(self.best_j, self.best_x)] + [(p.best_j, p.best_x) for p in probes],
                                       key=lambda b: b[0])
        return probes

    def continue_best(self, probes: list[_Probe], pool) -> tuple[bool, str]:
        """The best probe continued on ``max_evaluations``: one Powell run whose evaluations are split
        over ``pool`` instead. Returns (converged, message)."""
        o = self.o
        used = self.evaluations
        with pool.split_terms(self.terms) as split:
            run = self.minimize(min(probes, key=lambda p: p.fun).x, o.max_evaluations, split.values)
        if run.targets_met:
            return True, _targets_met_message(o)
        res = run.result
        if bool(res.success) and self.evaluations - used < o.max_evaluations:
            return True, str(res.message)
        return False, (f"stopped after {self.evaluations} evaluations without meeting the tolerances "
                       f"(xtol {o.xtol:g}, ftol {o.ftol:g}): {res.message}")

    def run(self, pool) -> tuple[bool, str]:
        """Probes, then the continued search unless a probe met every target: (converged, message)."""
        probes = self.probe_starts(pool)
        if any(p.targets_met for p in probes):
            return True, _targets_met_message(self.o)
        return self.continue_best(probes, pool)


def retune(base_controllers: dict, models: list, options: RetuneOptions | None = None,
           progress=None, transients=(), pool=None) -> RetuneResult:
    """Tune gain, lead-lag, washout and pole damping of each controller over a model set.

    Parameters
    ----------
    base_controllers : dict
        ``device -> (signal, StateSpace)``: the sequential design's controllers.
    models : list of (str, LinearModel)
        The model set: linear plants (relative angles) whose outputs include
        every controller's signal.
    options : RetuneOptions
    progress : callable, optional
        ``progress(message)``.
    transients : list of FaultTransient, optional
        Large disturbances whose linear response must keep the devices
        within their limits (:func:`~interarea.design.robustness.fault_transient.limit_violation`,
        weighted by ``effort_weight``).
    pool : InProcessPool or DaskPool, optional
        Where the starts are probed side by side and the continued search's terms are split
        (:func:`interarea.core.parallel.design_pool`); default: all in this process. The result
        is the same.

    Returns
    -------
    RetuneResult
        ``points`` is left empty; see :func:`check_point`. J at the sequential design
        already at or below ``j_met`` ends the search there (converged).
    """
    o = options or RetuneOptions()
    say = progress or (lambda m: None)
    if not models:
        raise UserError("retuning needs at least one linear model")
    par = _Parametrization(dict(base_controllers), o)
    t0 = time.perf_counter()
    signals = sorted({sig for sig, _ in base_controllers.values()})
    searched = [search_model(lin, signals, o.model_order) for _, lin in models]
    if o.model_order > 0:
        say(f"retuning: plants reduced to {o.model_order} states for the search (largest error bound "
            f"{max(b for _, b in searched):.3g})")
    # the transients on balanced truncations of their models too (accurate enough: docs/design.md,
    # decision D13); the result's are on the full models
    searched_transients = [reduced_transient(tr, o.model_order, signals)[0] for tr in transients]
    loops = _LoopCache(par)
    terms = _objective_terms(loops, _with_zoh([lin for lin, _ in searched], o.step_size), searched_transients, o)
    search = _Search(par, terms, _search_bounds(o, len(base_controllers)), o, say)

    j0 = search.evaluate(par.start(1.0, 1.0, 1.0), search.values_here)      # the sequential design itself
    say(f"retuning {', '.join(d.upper() for d in base_controllers)} over {len(models)} operating points: "
        f"J = {j0:.4g} at the sequential design (washout {o.washout:g} s)")
    converged, msg = (True, _targets_met_message(o)) if j0 <= o.j_met else search.run(pool or InProcessPool())

    x, j = search.best_x, search.best_j
    if o.model_order > 0:
        full_terms = _objective_terms(loops, _with_zoh([lin for _, lin in models], o.step_size), transients, o)
        j_full = float(sum(f(x) for f in full_terms))
    else:
        j_full = j
    say(f"retuning: J = {j:.4g} after {search.evaluations} evaluations" + ("" if converged else " (NOT converged)")
        + (f"; on the full models J = {j_full:.4g}" if o.model_order > 0 else ""))
    final = par.controllers(x)
    peaks = [(tr, transient_peaks(tr, final, o.transient_horizon, settle_by=o.settle_by)) for tr in transients]
    return RetuneResult(controllers=final, parameters=par.parameters(x), transients=peaks,
                        objective_start=j0, objective_end=j, objective_end_full=j_full,
                        evaluations=search.evaluations, converged=converged, message=msg,
                        seconds=time.perf_counter() - t0, options=o)


def check_point(name: str, lin, case, controllers: dict, in_model_set: bool, o: RetuneOptions) -> PointCheck:
    """Stability (continuous and sampled) and the tracked inter-area modes at one point."""
    lm = closed_loop_modes(lin, case, {d: (sig, LoopController.of(K)) for d, (sig, K) in controllers.items()})
    eigs = np.delete(lm.eigenvalues, np.argmin(np.abs(lm.eigenvalues - lm.common_mode)))
    zeta, sel = _band(eigs, o.band_hz)
    return PointCheck(name=name, in_model_set=in_model_set, stable=lm.stable, max_real=lm.max_real,
                      sampled=sampled_check(lin, controllers, o.step_size),
                      modes=[(m.open_loop, m.closed_loop) for m in lm.modes],
                      lowest_band_zeta=float(zeta[sel].min()) if sel.any() else math.nan)
