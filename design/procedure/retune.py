"""Multi-model retuning of the decentralized controllers (beyond the paper).

Status: on by default (``interarea design --no-retune`` skips it). On the
committed design it moves ``interarea evaluate`` from 2 to 11 of the 11 rows
meeting the robustness criteria, every row stable, keeps the devices off
their limits in the paper's fault and lets its oscillation settle within
15 s; what it costs and what it does not reach is in the README (*The
sequential decentralized design*).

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
is a resonance of its own (0.42 Hz, zeta 0.10): in closed loop it rang as a
0.415 Hz mode with zeta 0.07 in G14's angle, the slowest part of the fault
run (measured: G14's oscillation settled 17.9 s after the clearing), and no
gain or lead-lag in series damps it (more SVC gain made it ring longer). The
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
SVC reaches it (measured: zeta 0.037 -> 0.062 as the SVC gain goes x10 ->
x200, with B far beyond its limits), so with the floor on it the search spent
the SVC's range on mode 4 and left 900 MW's mode 2 below 0.10. Every pole is
kept to the left of ``-sigma_min`` and every oscillatory one to the left of
``-sigma_osc``, and the loop sampled as the co-simulation runs it (zero-order-
hold plant, Tustin controllers, :func:`~interarea.design.robustness.evaluate.sampled_check`)
keeps its eigenvalues beyond a quarter of the sampling rate inside
``|z| <= z_max``: a large high-frequency controller gain that continuous time
tolerates rings at the Nyquist rate in the co-simulation. Poles no controller
can move (the local modes) add a constant. The last term keeps the devices off their limits
after the paper's fault: its linear post-fault response from the state at the clearing
(:mod:`.fault_transient`) must keep kc, B and phi ``limit_margin`` of their range inside their limits
and each supplementary command below ``1 - limit_margin`` of its limit (4 %: with 2 % the
nonlinear run's B touched its limit where the linear response kept 2 % off it). The minimizer
is Powell's method (scipy): derivative-free, since J
has kinks where eigenvalues cross; its convergence is reported, and a run that
stops on its evaluation budget says so. The starts are probed side by side, and
the continued search splits each evaluation's terms over a forked helper
(:mod:`.parallel`; the same result with any number of workers). T1, T2 are kept inside
``lead_lag_range`` by a smooth map, the gain and the pole-damping factor are on a log scale.

The search runs on reduced models: each point's plant, from the three
supplementary inputs to the controllers' signals, is cut by balanced
truncation (:func:`~interarea.design.linear.reduction.balanced_truncation`, modes
with Re >= -1e-3 kept exactly) to ``model_order`` states (default 50 of
about 128), which makes an evaluation about four times cheaper. Measured on
the model set with the committed controllers and random retunings of them:
at order 50 the lowest band damping ratios differ from the full model's by
at most 2e-5 and the sampled loop's fast |z| by 1e-6. What is dropped is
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
from dataclasses import dataclass, field

import control as ct
import numpy as np
from scipy.optimize import minimize

from interarea.core.errors import UserError

from interarea.design.linear.closedloop import close_loops
from interarea.design.robustness.evaluate import LoopController, SampledCheck, closed_loop_modes, sampled_check, zoh_plant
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
    #: Weight of the fault transient's limit violation (:mod:`.fault_transient`), its margin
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
                "floor_band_hz": None if self.floor_band_hz is None else list(self.floor_band_hz), "sigma_min": self.sigma_min,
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
    from interarea.design.grid.case import load_case

    base = case if case is not None else load_case()

    def mixes(r):
        c = base.with_load_model(r.load_model) if r.load_model else base
        return tuple((tuple(b.load_p_mix), tuple(b.load_q_mix)) for b in c.buses)

    seen, out = set(), []
    for r in rows:
        key = (r.tie_flow_mw, mixes(r), r.motor, r.outage)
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
    from dataclasses import replace

    from interarea.design.linear.reduction import balanced_truncation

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
    from scipy.signal import tf2ss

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
    from scipy.signal import ss2tf, tf2ss

    m = LoopController.of(k)
    if factor == 1.0 or not has_complex_poles(m):
        return m
    num, den = ss2tf(m.A, m.B, m.C, m.D)
    poles = []
    for p in np.roots(den):
        if _is_complex(p):
            w = abs(p)
            z = min(factor * (-p.real / w), POLE_ZETA_MAX)
            p = w * complex(-z, math.copysign(math.sqrt(1.0 - z * z), p.imag))
        poles.append(p)
    num = np.trim_zeros(num[0], "f") if np.any(num[0]) else np.array([0.0])
    return LoopController(*tf2ss(num, den[0] * np.real(np.poly(poles))))


def _band(eigs: np.ndarray, band_hz) -> tuple[np.ndarray, np.ndarray]:
    """Damping ratios of ``eigs`` and the mask of those whose frequency lies in the band."""
    f = np.abs(eigs.imag) / (2 * math.pi)
    z = -eigs.real / np.maximum(np.abs(eigs), 1e-300)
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


def retune(base_controllers: dict, models: list, options: RetuneOptions | None = None,
           progress=None, transients=()) -> RetuneResult:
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

    Returns
    -------
    RetuneResult
        ``points`` is left empty; see :func:`check_point`.
    """
    o = options or RetuneOptions()
    say = progress or (lambda m: None)
    if not models:
        raise UserError("retuning needs at least one linear model")
    par = _Parametrization(dict(base_controllers), o)
    t0 = time.perf_counter()
    count = [0]
    best: dict = {}

    class _TargetsMet(Exception):
        pass

    signals = sorted({sig for sig, _ in base_controllers.values()})
    searched = [search_model(lin, signals, o.model_order) for _, lin in models]
    if o.model_order > 0:
        say(f"retuning: plants reduced to {o.model_order} states for the search (largest error bound "
            f"{max(b for _, b in searched):.3g})")

    from interarea.design.robustness.fault_transient import limit_violation, reduced_transient, transient_peaks

    # the transients on balanced truncations of their models too (measured at order 50: device
    # ranges within 1.4e-4 and commands within 1e-5 of the full model's with the committed
    # controllers, ranges within 4.3e-3 with one SVC loop alone); the result's are on the full models
    searched_transients = [reduced_transient(tr, o.model_order, signals)[0] for tr in transients]

    last: dict = {}

    def loops_of(x) -> dict:
        # every term of one evaluation closes the same loops: built once per x
        key = np.asarray(x, dtype=float).tobytes()
        if last.get("key") != key:
            last.update(key=key, loops=par.controllers(x, state_space=False))
        return last["loops"]

    def terms(plants, trs) -> list:
        """J's terms, one per fault transient, then one per operating point; J is their sum in
        this order (the same with any split over processes, design/parallel.py: ForkedTerms)."""
        def transient_term(x, tr):
            return o.effort_weight * limit_violation(tr, transient_peaks(tr, loops_of(x), o.transient_horizon),
                                                     o.limit_margin)

        def point_term(x, lin, zoh):
            loops = loops_of(x)
            fast = sampled_check(lin, loops, o.step_size, zoh).fast_abs
            return (_band_objective(_without_common_mode(close_loops(lin, loops).a), o)
                    + o.stability_weight * max(0.0, fast - o.sampled_fast_max) ** 2)

        return ([lambda x, tr=tr: transient_term(x, tr) for tr in trs]
                + [lambda x, lin=lin, zoh=zoh: point_term(x, lin, zoh) for lin, zoh in plants])

    # the plants' part of the sampled loop, once per point
    plants = [(lin, zoh_plant(lin, o.step_size)) for lin, _ in searched]
    search_terms = terms(plants, searched_transients)

    def evaluate(x):                    # rebound to a ForkedTerms' values after the probes
        return [f(x) for f in search_terms]

    def objective(x: np.ndarray) -> float:
        count[0] += 1
        j = float(sum(evaluate(x)))
        if count[0] % 250 == 0:
            say(f"retuning: {count[0]} evaluations, J = {j:.4g}")
        if not best or j < best["j"]:
            best.update(j=j, x=np.array(x, dtype=float))
        if j <= o.j_met:
            raise _TargetsMet
        return j

    # Bounds keep the line searches finite: log gain within gain_range, the logistic variables
    # of T1 and T2 within +-12 (the time constants then lie within 1e-5 of the range ends).
    pd = (0.0, 0.0) if o.pole_damping_range is None else tuple(math.log(v) for v in o.pole_damping_range)
    bounds = [b for _ in base_controllers
              for b in ((math.log(o.gain_range[0]), math.log(o.gain_range[1])), (-12.0, 12.0), (-12.0, 12.0), pd)]

    def powell(x, budget):
        return minimize(objective, x, method="Powell", bounds=bounds,
                        options={"maxfev": budget, "xtol": o.xtol, "ftol": o.ftol})

    j0 = objective(par.start(1.0, 1.0, 1.0))      # the sequential design itself
    say(f"retuning {', '.join(d.upper() for d in base_controllers)} over {len(models)} operating points: "
        f"J = {j0:.4g} at the sequential design (washout {o.washout:g} s)")
    def probe(start):
        """One start's Powell run; its evaluation count and best point go back with it (from a fork)."""
        n_before, met = count[0], False
        try:
            r = powell(par.start(*start), o.probe_evaluations)
            fun, x = float(r.fun), np.array(r.x, dtype=float)
        except _TargetsMet:
            met, fun, x = True, best["j"], best["x"]
        say(f"retuning: start (gain, T1, T2) = {start}: J = {fun:.4g} after {count[0] - n_before} evaluations")
        return {"fun": fun, "x": x, "evaluations": count[0] - n_before, "best": dict(best), "met": met}

    try:
        # The starts are independent: side by side (design/parallel.py). In a fork the counter and
        # the best point move in the child only, so both are merged here (in process they already are).
        from interarea.core.parallel import map_forked

        n0 = count[0]
        probes = map_forked(probe, o.starts)
        for p in probes:
            if isinstance(p, UserError):
                raise p
        count[0] = n0 + sum(p["evaluations"] for p in probes)
        best.update(min([dict(best)] + [p["best"] for p in probes], key=lambda b: b["j"]))
        if any(p["met"] for p in probes):
            raise _TargetsMet
        used = count[0]
        # The continued search is one Powell run: its evaluations are split over processes instead.
        from interarea.core.parallel import ForkedTerms

        with ForkedTerms(search_terms) as forked:
            evaluate = forked.values
            res = powell(min(probes, key=lambda p: p["fun"])["x"], o.max_evaluations)
        converged = bool(res.success) and count[0] - used < o.max_evaluations
        msg = str(res.message) if converged else (
            f"stopped after {count[0]} evaluations without meeting the tolerances (xtol {o.xtol:g}, "
            f"ftol {o.ftol:g}): {res.message}")
    except _TargetsMet:
        converged, msg = True, f"every target met (J <= {o.j_met:g})"
    x, j = best["x"], best["j"]
    j_full = (float(sum(f(x) for f in terms([(lin, zoh_plant(lin, o.step_size)) for _, lin in models], transients)))
              if o.model_order > 0 else j)
    say(f"retuning: J = {j:.4g} after {count[0]} evaluations" + ("" if converged else " (NOT converged)")
        + (f"; on the full models J = {j_full:.4g}" if o.model_order > 0 else ""))
    final = par.controllers(x)
    peaks = [(tr, transient_peaks(tr, final, o.transient_horizon, settle_by=o.settle_by)) for tr in transients]
    return RetuneResult(controllers=final, parameters=par.parameters(x), transients=peaks,
                        objective_start=j0, objective_end=j, objective_end_full=j_full, evaluations=count[0],
                        converged=converged, message=msg, seconds=time.perf_counter() - t0, options=o)


def check_point(name: str, lin, case, controllers: dict, in_model_set: bool, o: RetuneOptions) -> PointCheck:
    """Stability (continuous and sampled) and the tracked inter-area modes at one point."""
    lm = closed_loop_modes(lin, case, {d: (sig, LoopController.of(K)) for d, (sig, K) in controllers.items()})
    eigs = np.delete(lm.eigenvalues, np.argmin(np.abs(lm.eigenvalues - lm.common_mode)))
    zeta, sel = _band(eigs, o.band_hz)
    return PointCheck(name=name, in_model_set=in_model_set, stable=lm.stable, max_real=lm.max_real,
                      sampled=sampled_check(lin, controllers, o.step_size),
                      modes=[(m.open_loop, m.closed_loop) for m in lm.modes],
                      lowest_band_zeta=float(zeta[sel].min()) if sel.any() else math.nan)
