"""The paper's sequential decentralized design: CSC, then SVC, then CPS.

For each device in turn (the paper's Section V):

1. the SISO plant from the device's supplementary input to its feedback
   signal, taken from the current model — the open-loop plant for the CSC,
   the plant with the controllers designed so far for the next devices —
   is reduced by balanced truncation to ``plant_order`` (10);
2. the S/KS generalized plant of the paper's Fig. 7 is built with the
   paper's weights (20)-(21), and an LMI H-infinity controller is
   synthesized (:mod:`.lmi_hinf`), gamma found by bisection on feasibility
   (the problem is singular: W2 is strictly proper), the controller taken at
   ``(1 + backoff)`` times the smallest feasible gamma;
3. the controller is reduced to ``controller_order`` (5) by balanced
   truncation (DC-matching first, then plain truncation); when the reduced
   controller destabilizes the full plant (pre- or post-fault) or keeps less
   than ``REDUCTION_KEEP`` of the full controller's damping gain on its
   target mode, the order is raised until it does, and the report says so;
4. modes faster than the co-simulation step can represent (|p| h above
   ``RESIDUALIZE_PH`` at ``step_size``) are residualized (singular
   perturbation), so that the controller in the file is the one the ROS 2
   nodes run; "stable" in 3 and 5 also means stable when sampled as the
   co-simulation runs the loop (plant by zero-order hold, controller by
   Tustin, at ``step_size``) with every eigenvalue beyond a quarter of the
   sampling rate inside ``|z| <= NYQUIST_MARGIN`` (0.95);
5. the controller's gain (not its structure) is scaled (the paper: to settle
   the oscillations in 10-12 s): the gain in ``gain_range`` with stable pre-
   and post-fault loops that minimizes the damping shortfall of every pole
   of 0.1-2 Hz below ``4 / (settling_time |lambda|)``, nearest 1 among equals;
6. the loop is closed on the full-order models (pre- and post-fault) and the
   next device is designed on the result.

One departure from the paper, needed on this model and stated in every
report: the generalized plant carries, besides the paper's output
disturbance, a disturbance at the plant input with weight
``input_disturbance`` (seen through W1). With the output disturbance alone
the S/KS optimum is pinned at DC (W2's integrator forces ``K(0) = 0``, so
``S(0) = 1`` and gamma_opt = W1(0) whatever K does in the inter-area band),
and the optimal controllers only cancel the lightly damped modes (no
inter-area damping gain for the CSC and the SVC, and unstable controllers
once a pole region forces damping: docs/design.md, decision D2). The input disturbance adds
``W1 S G`` to T_zd, which peaks at every undamped mode.

A device's target mode is the inter-area mode its controller damps most
(largest damping gain at unit gain) among the modes not yet taken by an
earlier device — the paper's "the sequence improves the damping of modes #1,
#2 and #3 in that order". The common scale factor of W1 and W2 does not
change the optimal controller (``||s T|| = s ||T||``); the factor that makes
the achieved ``||T_zd||_inf`` equal to 1, the paper's design requirement (1),
is reported for each device.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import control as ct
import numpy as np

from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio, frequency_hz
from interarea.core.parallel import InProcessPool
from interarea.design.linear.closedloop import close_loop
from interarea.design.linear.continuation import track_eigenvalues
from interarea.design.linear.discretize import residualize_for_step
from interarea.design.linear.linearize import LinearModel
from interarea.design.linear.modal import eigen_decomposition
from interarea.design.linear.plant import DEVICE_INPUT, PAPER_SIGNALS, band_error, device_plant, modes_of
from interarea.design.linear.reduction import balanced_truncation, kept_modes
from interarea.design.robustness.evaluate import sampled_check
from interarea.design.synthesis.lmi_hinf import lmi_hinf_bisection
from interarea.design.synthesis.mixsens import PAPER_SCALE, mixsens_plant, paper_weights
from interarea.design.synthesis.riccati_hinf import REGULARIZATION, central_hinf

#: A reduced controller must keep this share of the full controller's damping
#: gain on its target mode, and keep the full-plant loop stable.
REDUCTION_KEEP = 0.8
#: Largest |p| h of a controller pole kept as a dynamic mode at the co-simulation step,
#: tried in this order: the node's refusal bound (Tustin turns a real pole negative beyond
#: it), then its warning bound (2 % frequency warping), whichever gives a controller that
#: keeps the full plant stable.
RESIDUALIZE_PH = (2.0, 0.5)


@dataclass
class DesignOptions:
    """Settings of :func:`sequential_design` (defaults: the paper's procedure)."""

    sequence: tuple[str, ...] = ("csc", "svc", "cps")
    signals: dict[str, str] = field(default_factory=lambda: dict(PAPER_SIGNALS))
    plant_order: int = 10
    plant_order_max: int = 12
    controller_order: int = 5
    weight_scale: float = PAPER_SCALE
    min_damping: float | None = None
    backoff: float = 0.1
    settling_time: float = 12.0
    step_size: float = 0.01
    gain_range: tuple[float, float] = (0.05, 5.0)
    input_disturbance: float = 1.0
    effort_scales: tuple[float, ...] = (1.0, 10.0, 100.0)
    #: Follow the sequential design by the multi-model retuning of :mod:`.retune` (beyond the paper).
    retune: bool = True
    #: ``"lmi"`` (:mod:`.lmi_hinf`, the paper's singular problem, gamma by bisection) or ``"riccati"``
    #: (:mod:`.riccati_hinf`: the central controller of the problem with W2 regularized; D24).
    synthesis: str = "riccati"

    def to_json(self) -> dict:
        return {"sequence": list(self.sequence), "signals": dict(self.signals),
                "plant_order": self.plant_order, "plant_order_max": self.plant_order_max,
                "controller_order": self.controller_order,
                "weight_scale": self.weight_scale, "min_damping": self.min_damping,
                "backoff": self.backoff, "settling_time": self.settling_time,
                "step_size": self.step_size, "gain_range": list(self.gain_range),
                "input_disturbance": self.input_disturbance,
                "effort_scales": list(self.effort_scales), "retune": self.retune, "synthesis": self.synthesis}


@dataclass
class StageResult:
    """What the design of one device produced."""

    device: str
    signal: str
    target_mode: int                 # 1-based inter-area mode number
    plant_order_full: int
    plant_order: int
    plant_hsv: list[float]
    plant_band_error: float
    gamma_opt: float
    hinf_norm: float
    unit_norm_scale: float           # weight scale factor giving ||T_zd|| = 1
    controller_order_lmi: int
    controller_order: int
    reduction_method: str
    residualized: int
    gain: float
    target_damping: float
    damping_reached: float           # smallest damping of the inter-area modes after the stage
    controller: ct.StateSpace        # the final controller (gain included)
    controller_full: ct.StateSpace   # the LMI controller before reduction (gain included)
    synthesis_seconds: float
    notes: list[str] = field(default_factory=list)
    effort_scale: float = 1.0
    modes_pre: list[complex] = field(default_factory=list)    # tracked inter-area modes after this stage
    modes_post: list[complex] = field(default_factory=list)


@dataclass
class DesignResult:
    options: DesignOptions
    open_modes_pre: list[complex]
    open_modes_post: list[complex]
    mode_descriptions: list[str]
    stages: list[StageResult]
    closed_pre: LinearModel
    closed_post: LinearModel
    seconds: float

    def controllers(self) -> dict[str, tuple[str, ct.StateSpace]]:
        return {s.device: (s.signal, s.controller) for s in self.stages}


def _loop_eigs(G: ct.StateSpace, K: ct.StateSpace) -> np.ndarray:
    return np.linalg.eigvals(np.asarray(ct.feedback(G, K, sign=+1).A))


def track_siso_modes(G: ct.StateSpace, K: ct.StateSpace, start) -> np.ndarray:
    """Eigenvalues of G followed into the positive-feedback loop with K by continuation in the gain
    (:func:`interarea.design.linear.continuation.track_eigenvalues`)."""
    res = track_eigenvalues(lambda k: np.asarray(ct.feedback(G, k * K, sign=+1).A), np.asarray(start))
    return res.end


def _sampled_stable(G: ct.StateSpace, K: ct.StateSpace, device: str, signal: str, step: float) -> bool:
    """The loop as the co-simulation runs it — plant held over each step (ZOH), controller by
    Tustin — is stable, with every eigenvalue beyond a quarter of the sampling rate inside
    |z| <= ``NYQUIST_MARGIN`` (:func:`interarea.design.robustness.evaluate.sampled_check`, the common-speed
    eigenvalue left out)."""

    lin = LinearModel(a=np.asarray(G.A), b=np.asarray(G.B), c=np.asarray(G.C), d=np.asarray(G.D),
                      state_names=[f"x{i}" for i in range(G.nstates)], input_names=[DEVICE_INPUT[device]],
                      output_names=[signal], x0=np.zeros(G.nstates), u0=np.zeros(1), y0=np.zeros(1))
    # A margin, not just |z| < 1: a loop at |z| ~ 0.99 near the Nyquist rate turns into a limit
    # cycle of the device output once its limits and the plant's nonlinearity act (seen in the
    # fault run with kc chattering at 50 Hz).
    return sampled_check(lin, {device: (signal, K)}, step).within_margin


def _follow(G: ct.StateSpace, K: ct.StateSpace, lam0: complex) -> complex:
    """Where the plant eigenvalue lam0 goes when the SISO loop with K closes (continuation)."""
    return complex(track_siso_modes(G, K, np.array([lam0]))[0])


def _stable(G: ct.StateSpace, K: ct.StateSpace) -> bool:
    return bool(np.max(_loop_eigs(G, K).real) <= 1e-9)


def _reduce(K: ct.StateSpace, plants: list, modes: list, target: int, order: int, step: float,
            notes: list[str], device: str, signal: str):
    """Lowest order >= ``order`` whose controller, fast modes residualized, keeps every loop in
    ``plants`` stable and at least ``REDUCTION_KEEP`` of the full controller's damping gain on
    the target mode of the first plant.

    Returns (controller, method, modes residualized).
    """

    G = plants[0]
    lam0 = modes[target]
    full_gain = damping_ratio(_follow(G, K, lam0)) - damping_ratio(lam0)
    n = K.nstates
    n_kept = len(kept_modes(np.asarray(K.A)))
    # the best share of the damping gain among the stable candidates turned down (the margin of the choice)
    turned_down = []
    for o in range(max(order, n_kept), n + 1):
        for method, bound in [(m, b) for m in (("matchdc", "truncate") if o < n else ("none",))
                              for b in RESIDUALIZE_PH]:
            try:
                Kr = balanced_truncation(K, o, method=method).sys if o < n else K
                Kr, n_res = _residualize(Kr, step, bound)
            except (UserError, ValueError):
                continue
            if not all(_stable(P, Kr) and _sampled_stable(P, Kr, device, signal, step) for P in plants):
                continue
            gain = damping_ratio(_follow(G, Kr, lam0)) - damping_ratio(lam0)
            if full_gain > 0 and gain < REDUCTION_KEEP * full_gain:
                turned_down.append(gain / full_gain)
            if full_gain <= 0 or gain >= REDUCTION_KEEP * full_gain:
                if full_gain > 0:
                    notes.append(_reduction_choice_note(o, method, n_res, gain / full_gain, turned_down))
                if o > order:
                    notes.append(f"controller reduced to order {o}, not {order}: the lower orders "
                                 f"destabilized the full plant or kept less than {REDUCTION_KEEP:.0%} "
                                 f"of the damping gain on the target mode")
                if n_res:
                    notes.append(f"{n_res} controller mode(s) faster than {bound / step:.0f} rad/s "
                                 f"residualized (|p| h > {bound:g} at the {step * 1e3:.0f} ms "
                                 f"co-simulation step)")
                return Kr, method, n_res
    raise UserError(f"no reduction of the order-{n} controller keeps the full plant stable once its "
                    f"fast modes are residualized for a {step * 1e3:.0f} ms step")


def _reduction_choice_note(order: int, method: str, n_res: int, share: float, turned_down: list[float]) -> str:
    """The reduction's choice against its threshold (issue 14: the report says by what margin each
    discrete choice won): the share kept by the chosen controller, and the best share of the stable
    candidates of lower order or earlier method that were turned down."""
    text = (f"reduction: order {order} ({method}, then {n_res} fast mode(s) residualized: "
            f"{order - n_res} states) keeps {share:.1%} of the full controller's damping gain "
            f"on the target mode (at least {REDUCTION_KEEP:.0%} needed: margin {share - REDUCTION_KEEP:+.1%})")
    if turned_down:
        text += (f"; the best stable candidate turned down kept {max(turned_down):.1%} "
                 f"({max(turned_down) - REDUCTION_KEEP:+.1%})")
    return text


def _residualize(K: ct.StateSpace, step: float, bound: float) -> tuple[ct.StateSpace, int]:

    a, b, c, d, nf = residualize_for_step(K.A, K.B, K.C, K.D, step, bound)
    return (ct.ss(a, b, c, d) if a.size else ct.ss([], [], [], d)), nf


#: Gains tried by the gain scaling (a log grid; 1 included).
GAIN_GRID_POINTS = 41


def electromechanical_band_modes(a: np.ndarray, mech: list[int], band_hz=(0.1, 1.0),
                                 mech_share_min: float = 0.5) -> np.ndarray:
    """Eigenvalues (Im > 0) in the band with at least ``mech_share_min`` of their participation
    in the rotor angle and speed states ``mech`` (the test of :mod:`.modal`)."""

    lam, v, w = eigen_decomposition(a)
    f = frequency_hz(lam)
    out = []
    for i in np.flatnonzero((f >= band_hz[0]) & (f <= band_hz[1])):
        p = np.abs(v[:, i] * np.conj(w[:, i]))
        if p[mech].sum() >= mech_share_min * p.sum():
            out.append(lam[i])
    return np.array(out)


#: Poles counted by the damping shortfall (Hz).
SHORTFALL_BAND_HZ = (0.1, 2.0)


def band_poles(a: np.ndarray, band_hz=SHORTFALL_BAND_HZ) -> np.ndarray:
    """Eigenvalues of ``a`` with frequency in the band (Im > 0)."""
    ev = np.linalg.eigvals(a)
    f = frequency_hz(ev)
    return ev[(f >= band_hz[0]) & (f <= band_hz[1])]


def damping_shortfall(modes: np.ndarray, settling_time: float) -> float:
    """Sum over modes of max(0, zeta_i* - zeta_i), zeta_i* = 4 / (T_s |lambda_i|): how far the
    modes are from settling (2 % envelope) within T_s."""
    return float(sum(max(0.0, min(0.5, 4.0 / (settling_time * abs(m))) - damping_ratio(m)) for m in modes))


def _gain_choice_margin(scores: np.ndarray, near: np.ndarray, best: float) -> str:
    """How far the gain choice is from flipping, in words (issue 14: the report says by what margin
    each discrete choice won).

    The gains whose shortfall lies within 1e-3 of the best are the candidates and the one nearest
    1 wins; the choice holds while no candidate's shortfall leaves that band and no other gain's
    enters it: the margin is the smallest such distance.
    """
    edge = best + 1e-3
    finite = np.flatnonzero(np.isfinite(scores))
    inside = [edge - scores[i] for i in near]
    outside = [scores[i] - edge for i in finite if i not in set(near.tolist())]
    margin = min(inside + outside)
    return (f"{len(near)} gain(s) within 1e-3 of the best shortfall; the choice holds while no shortfall "
            f"moves by {margin:.2g}")


def _scale_gain(G: ct.StateSpace, Gpost: ct.StateSpace, K: ct.StateSpace, mech: list[int],
                settling_time: float, gain_range, notes, device: str, signal: str,
                step: float) -> tuple[float, float, float]:
    """Scale the controller's gain (step 5 of the module docstring).

    For each gain k of a logarithmic grid over ``gain_range`` (k = 1 included), every pole of
    the pre- and post-fault loops in ``SHORTFALL_BAND_HZ`` is taken — inter-area, local and
    controller modes alike, since any of them can ring (no mode tracking: the criterion does
    not depend on which mode is which) — and the *shortfall*
    ``sum max(0, zeta_i* - zeta_i)`` with ``zeta_i* = 4 / (T_s |lambda_i|)`` (settling in
    ``settling_time``) is computed. The gain with the smallest shortfall, both loops stable
    (continuous and sampled at the co-simulation step),
    is taken; gains within 1e-3 of the best count as equal and the one nearest 1 wins (the
    paper: "the change of gain required was small").

    Returns
    -------
    (gain, smallest damping ratio of the pre-fault electromechanical band modes, shortfall)
    """
    lo, hi = gain_range
    grid = np.unique(np.concatenate([np.geomspace(lo, hi, GAIN_GRID_POINTS), [1.0]]))
    scores = []
    for k in grid:
        loops = [np.asarray(ct.feedback(P, k * K, sign=+1).A) for P in (G, Gpost)]
        if any(np.max(np.linalg.eigvals(A).real) > 1e-9 for A in loops) or not all(
                _sampled_stable(P, k * K, device, signal, step) for P in (G, Gpost)):
            scores.append(math.inf)
            continue
        scores.append(sum(damping_shortfall(band_poles(A), settling_time) for A in loops))
    scores = np.array(scores)
    if not np.isfinite(scores).any():
        raise UserError(f"no gain in {lo:g}..{hi:g} keeps the pre- and post-fault loops stable")
    best = np.min(scores)
    near = np.flatnonzero(scores <= best + 1e-3)
    k = float(grid[near[np.argmin(np.abs(np.log(grid[near])))]])
    i1 = int(np.argmin(np.abs(grid - 1.0)))
    notes.append(f"gain {k:.3g}: damping shortfall of the inter-area modes (pre + post fault) "
                 f"{scores[i1]:.4f} at gain 1, {best:.4f} at the chosen gain; "
                 f"{_gain_choice_margin(scores, near, best)}")
    pre_modes = electromechanical_band_modes(np.asarray(ct.feedback(G, k * K, sign=+1).A), mech)
    zmin = float(min(damping_ratio(m) for m in pre_modes)) if pre_modes.size else 1.0
    return k, zmin, float(scores[int(np.flatnonzero(grid == k)[0])])


def synthesize(Gr: ct.StateSpace, opts: DesignOptions, effort: float = 1.0, progress=None):
    """The LMI H-infinity controller for a reduced SISO plant (step 2 of the module docstring).

    ``effort`` multiplies W2: the per-unit scaling of the device's input relative to the paper's
    (a plant input in degrees instead of radians, or in percent instead of per unit, scales the
    weight on K S by the same factor).
    """

    W1, W2 = paper_weights(opts.weight_scale)
    if opts.synthesis == "riccati":
        if opts.min_damping is not None:
            raise UserError("a pole region (--min-damping) needs the LMI synthesis (--synthesis lmi)")
        P = mixsens_plant(Gr, W1, effort * (W2 + REGULARIZATION), feedback="positive",
                          input_disturbance=opts.input_disturbance)
        return P, central_hinf(P, backoff=opts.backoff)
    if opts.synthesis != "lmi":
        raise UserError(f"synthesis {opts.synthesis!r}: use 'lmi' or 'riccati'")
    P = mixsens_plant(Gr, W1, effort * W2, feedback="positive", input_disturbance=opts.input_disturbance)
    region = {} if opts.min_damping is None else {"min_damping": opts.min_damping}
    return P, lmi_hinf_bisection(P, backoff=opts.backoff, progress=progress, **region)


def _design_device(G, Gpost, dev, signal, plant_order, modes_pre, taken, mech, opts, say, pool):
    """Steps 1-5 for one device at one plant order, the best of ``opts.effort_scales``.

    Each effort scale gives an H-infinity controller (:func:`synthesize`), reduced and gain-scaled; the one whose
    pre- and post-fault loops have the smallest damping shortfall is kept.
    UserError if none gives a usable controller.
    """

    say(f"{dev.upper()}: plant {DEVICE_INPUT[dev]} -> {signal}, {G.nstates} states; "
        f"balanced truncation to {plant_order}")
    red = balanced_truncation(G, plant_order)
    berr = band_error(G, red.sys)["peak_relative"]
    def candidate(effort):
        """Synthesis, target mode, reduction and gain for one W2 scale (one task of the pool)."""
        how = ("LMI synthesis (gamma by bisection)" if opts.synthesis == "lmi" else
               "central H-infinity controller (Riccati, W2 regularized)")
        say(f"{dev.upper()}: {how}, S/KS with the paper's weights, W2 x {effort:g}, input "
            f"disturbance {opts.input_disturbance:g}")
        ts = time.perf_counter()
        P, syn = synthesize(red.sys, opts, effort, progress=lambda m: say(f"{dev.upper()}: W2 x {effort:g}: {m}"))
        t_syn = time.perf_counter() - ts
        K = syn.K
        # Target: the free mode this controller damps most at unit gain.
        moved = track_siso_modes(G, K, np.array(modes_pre))
        gains = [damping_ratio(complex(b)) - damping_ratio(a) for a, b in zip(modes_pre, moved)]
        free = [i for i in range(len(modes_pre)) if i not in taken] or list(range(len(modes_pre)))
        target = max(free, key=lambda i: gains[i])
        notes: list[str] = []
        Kr, method, n_res = _reduce(K, [G, Gpost], modes_pre, target, opts.controller_order,
                                    opts.step_size, notes, dev, signal)
        k, zeta_k, score = _scale_gain(G, Gpost, Kr, mech, opts.settling_time, opts.gain_range,
                                       notes, dev, signal, opts.step_size)
        say(f"{dev.upper()}: W2 x {effort:g}: controller order {K.nstates} -> {Kr.nstates}, gain {k:.3g}, "
            f"damping shortfall {score:.4f}")
        return dict(red=red, berr=berr, P=P, syn=syn, t_syn=t_syn, K=K, target=target, Kr=Kr,
                    method=method, n_res=n_res, k=k, zeta_k=zeta_k, score=score, effort=effort,
                    notes=notes)

    # The W2 scales are independent: side by side (core/parallel.py), kept in their order.
    best = None
    failures = []
    scores = {}
    for effort, cand in zip(opts.effort_scales, pool.map(candidate, opts.effort_scales)):
        if isinstance(cand, UserError):
            failures.append(f"W2 x {effort:g}: {cand}")
            continue
        scores[effort] = cand["score"]
        if best is None or cand["score"] < best["score"] - 1e-9:
            best = cand
    if best is None:
        raise UserError("no usable controller: " + "; ".join(failures))
    best["notes"] = ([_w2_choice_note(best["effort"], scores, opts.effort_scales)] + failures + best["notes"])
    return best


def _w2_choice_note(chosen: float, scores: dict, scales) -> str:
    """The W2 choice with every candidate's shortfall and the margin to the runner-up (issue 14:
    the report says by what margin each discrete choice won)."""
    text = (f"W2 scale {chosen:g} chosen among {list(scales)} by the smallest damping shortfall ("
            + ", ".join(f"x {e:g}: {v:.4f}" for e, v in scores.items()) + ")")
    others = sorted(v for e, v in scores.items() if e != chosen)
    if others:
        margin = others[0] - scores[chosen]
        text += (f"; margin {margin:.4f} to the runner-up "
                 f"({100 * margin / max(scores[chosen], 1e-12):.0f} % of the chosen shortfall)")
    return text


def sequential_design(pre: LinearModel, post: LinearModel, case, options: DesignOptions | None = None,
                      progress=None, pool=None) -> DesignResult:
    """Design the decentralized controllers one after the other.

    Parameters
    ----------
    pre, post : LinearModel
        Open-loop plant models (relative angles) at the pre- and post-fault
        operating points, with every signal of ``options.signals`` as an output.
    case : Case
        For the areas used to find the inter-area modes.
    options : DesignOptions
    progress : callable, optional
        ``progress(message)``.
    pool : InProcessPool or DaskPool, optional
        Where the W2 scales of a stage run side by side (:func:`interarea.core.parallel.design_pool`);
        default: one after the other in this process. The result is the same.

    Returns
    -------
    DesignResult
    """

    opts = options or DesignOptions()
    say = progress or (lambda msg: None)
    pool = pool or InProcessPool()
    t0 = time.perf_counter()
    inter = modes_of(pre, case).inter_area_modes()
    inter_post = modes_of(post, case).inter_area_modes()
    if not inter:
        raise UserError("the open-loop model has no inter-area mode to damp")
    if len(inter_post) != len(inter):
        raise UserError(f"{len(inter)} inter-area modes before the fault but {len(inter_post)} after")
    modes_pre = [m.eigenvalue for m in inter]
    modes_post = [m.eigenvalue for m in inter_post]
    stage_pre, stage_post = pre, post
    taken: set[int] = set()
    stages: list[StageResult] = []
    for dev in opts.sequence:
        notes: list[str] = []
        signal = opts.signals[dev]
        G = device_plant(stage_pre, dev, signal)
        Gpost = device_plant(stage_post, dev, signal)
        for plant_order in range(opts.plant_order, max(opts.plant_order, opts.plant_order_max) + 1, 2):
            try:
                c = _design_device(G, Gpost, dev, signal, plant_order, modes_pre, taken,
                                   pre.mechanical_states(), opts, say, pool)
                break
            except UserError as exc:
                if plant_order + 2 > opts.plant_order_max:
                    raise UserError(f"{dev.upper()}: {exc}") from None
                notes.append(f"with a {plant_order}th-order plant: {exc}; retried with order {plant_order + 2}")
                say(f"{dev.upper()}: {exc}; retrying with a {plant_order + 2}th-order plant")
        red, berr, P, syn, t_syn, K, target = (c[x] for x in ("red", "berr", "P", "syn", "t_syn", "K", "target"))
        Kr, method, n_res, k, zeta_k = (c[x] for x in ("Kr", "method", "n_res", "k", "zeta_k"))
        notes += c["notes"]
        taken.add(target)
        lam0 = modes_pre[target]
        target_zeta = min(0.5, 4.0 / (opts.settling_time * abs(lam0)))
        say(f"{dev.upper()}: target mode {target + 1} ({frequency_hz(lam0):.3f} Hz, zeta "
            f"{damping_ratio(lam0):.4f}); controller order {K.nstates} -> {Kr.nstates}; gain {k:.3g}")
        Kfinal = k * Kr
        new_pre = [complex(x) for x in track_siso_modes(G, Kfinal, np.array(modes_pre))]
        new_post = [complex(x) for x in track_siso_modes(Gpost, Kfinal, np.array(modes_post))]
        stage_pre = close_loop(stage_pre, DEVICE_INPUT[dev], signal, Kfinal, f"K_{dev}")
        stage_post = close_loop(stage_post, DEVICE_INPUT[dev], signal, Kfinal, f"K_{dev}")
        modes_pre, modes_post = new_pre, new_post
        stages.append(StageResult(
            device=dev, signal=signal, target_mode=target + 1, plant_order_full=G.nstates,
            plant_order=red.order, plant_hsv=[float(h) for h in red.hsv[:20]], plant_band_error=berr,
            gamma_opt=float(syn.gamma_opt), hinf_norm=float(syn.hinf_norm),
            unit_norm_scale=float(opts.weight_scale / syn.hinf_norm),
            controller_order_lmi=K.nstates, controller_order=Kr.nstates, reduction_method=method,
            residualized=n_res, gain=k, target_damping=target_zeta, damping_reached=zeta_k,
            controller=Kfinal, controller_full=k * K, synthesis_seconds=t_syn,
            notes=notes + list(syn.notes) + list(P.notes), effort_scale=c["effort"],
            modes_pre=list(new_pre),
            modes_post=list(new_post)))
        say(f"{dev.upper()}: gain {k:.3f}; inter-area modes now "
            + ", ".join(f"{frequency_hz(m):.3f} Hz/{damping_ratio(m):.3f}" for m in new_pre))
    return DesignResult(options=opts, open_modes_pre=[m.eigenvalue for m in inter],
                        open_modes_post=[m.eigenvalue for m in inter_post],
                        mode_descriptions=[m.description for m in inter], stages=stages,
                        closed_pre=stage_pre, closed_post=stage_post,
                        seconds=time.perf_counter() - t0)
