"""Modes of a recorded nonlinear run, beside the eigenvalues of the linear model.

What :func:`ringdown_report` does with one MCAP recording:

1. **Signals.** The tie 8-9 power and the rotor angles of G1, G14, G15, G16
   relative to G13 (the FMU's ``G<k>.delta``), or any recorded Float64
   signals, from ``start`` (default: 1 s after the scenario's last event,
   i.e. after the line opening) to the end, decimated to ``dt_fit``
   (default 0.05 s: 20 samples a second is ten per period of the fastest
   inter-area mode and keeps the Hankel matrix small). Each channel's mean
   is removed and it is scaled to unit RMS, so angles in rad and powers in
   pu weigh alike.
2. **Matrix pencil** (:func:`interarea.design.linear.matrix_pencil.estimate_modes`, all
   channels fitted together) at singular-value thresholds 1e-3 (the
   estimate) and 1e-2, 3e-3, 3e-4 (the spread: how far each mode moves when
   the model order changes). Dominant modes: oscillatory, 0.1-2 Hz, at least
   5 % of the energy of the fitted modes in that band (slow real
   exponentials, the field-flux decays, do not count).
3. **Linear model of the post-disturbance point**: the scenario's operating
   point (from the recording's metadata), with the circuits the recorded
   events left open taken out, the same dispatch (the post-fault steady
   state of :func:`interarea.design.grid.opspec.post_fault_point`); the plant
   FMU linearized there; the loops of the devices that were in the run
   closed with the recorded controller file, each entry as the node ran it
   (residualized at the run's step when the file says so); open-loop
   inter-area modes followed into that loop by continuation
   (:func:`interarea.design.robustness.evaluate.closed_loop_modes`).
4. **Matching**: each dominant estimate is paired with the nearest
   closed-loop eigenvalue in 0.1-2 Hz (relative distance in the complex
   plane); it is named by its mode number when that eigenvalue is one of the
   tracked inter-area modes. When several estimates pair with one
   eigenvalue (a large swing whose frequency drifts with its amplitude is
   fitted by two close exponentials), the most energetic one is that mode's
   estimate and the others are listed as secondary. Agreement (issue 7):
   frequency within 5 %, damping ratio within 0.02, for every estimate that
   is not secondary and is paired with an inter-area mode (the others --
   slow exciter or controller modes -- are listed for information).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from interarea.bridge.recording import read_recording
from interarea.controllers.spec import recorded_controller_file
from interarea.core.blas import single_blas_thread
from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio, frequency_hz
from interarea.design.grid.opspec import OperatingPointSpec, post_fault_point
from interarea.design.linear.matrix_pencil import estimate_modes
from interarea.wire.topics import signal_topic

#: The signals of the paper's Figs. 10-11 used by default (those present in the recording).
DEFAULT_SIGNALS = ("line_8_9.P", "G1.delta", "G14.delta", "G15.delta", "G16.delta")
#: Default sample interval of the fit, s.
DT_FIT = 0.05
#: Fewest samples in a window: what :func:`interarea.design.linear.matrix_pencil.matrix_pencil` takes.
MIN_SAMPLES = 10
#: Singular-value threshold of the estimate, and those of the spread.
SV_TOL = 1e-3
SPREAD_TOLS = (1e-2, 3e-3, 3e-4)
#: Least share of the fitted energy for a dominant mode.
MIN_ENERGY = 0.05
#: Band of the estimates and the linear matches, Hz.
BAND_HZ = (0.1, 2.0)
#: Agreement asked for by issue 7.
FREQ_TOL = 0.05
ZETA_TOL = 0.02


@dataclass
class Estimate:
    """One dominant mode of the ringdown."""

    freq_hz: float
    damping_ratio: float
    energy: float
    eigenvalue: complex
    spread_freq_hz: float = 0.0     # largest |f - f_other| over the other model orders
    spread_damping: float = 0.0
    found_in: int = 1               # fits (of 1 + len(SPREAD_TOLS)) that have it within 3 % in f


@dataclass
class Match:
    """An estimate beside the linear eigenvalue nearest to it."""

    estimate: Estimate
    linear: complex | None
    mode_number: int | None         # tracked inter-area mode number, None for another eigenvalue
    open_loop: complex | None       # that mode's open-loop eigenvalue (tracked modes only)
    description: str = ""
    secondary: bool = False         # a weaker estimate of an eigenvalue already matched

    @property
    def linear_freq(self):
        return None if self.linear is None else frequency_hz(self.linear)

    @property
    def linear_zeta(self):
        return None if self.linear is None else damping_ratio(self.linear)

    @property
    def freq_error(self):
        return None if self.linear is None else (self.estimate.freq_hz - self.linear_freq) / self.linear_freq

    @property
    def zeta_error(self):
        return None if self.linear is None else self.estimate.damping_ratio - self.linear_zeta

    @property
    def agrees(self) -> bool | None:
        if self.linear is None:
            return None
        return bool(abs(self.freq_error) <= FREQ_TOL and abs(self.zeta_error) <= ZETA_TOL)


@dataclass
class RingdownReport:
    file: str
    signals: list
    start: float
    end: float
    dt_fit: float
    residual: float
    reliable: bool
    order: int
    estimates: list
    devices: list
    outages: list
    matches: list = field(default_factory=list)
    linear_modes: list = field(default_factory=list)   # TrackedMode of the linear model
    linear_error: str | None = None
    placeholder: bool = False
    notes: list = field(default_factory=list)

    def inter_area_agreement(self) -> tuple[int, int]:
        """(agreeing, total) over the estimates paired with a tracked inter-area mode (not secondary)."""
        prim = [m for m in self.matches if m.mode_number is not None and not m.secondary]
        return sum(bool(m.agrees) for m in prim), len(prim)

    def to_json(self) -> dict:
        def cz(lam):
            return None if lam is None else {"real": float(lam.real), "imag": float(lam.imag),
                                             "freq_hz": frequency_hz(lam),
                                             "damping_ratio": damping_ratio(lam)}

        return {"file": self.file, "signals": self.signals, "start_s": self.start, "end_s": self.end,
                "dt_fit_s": self.dt_fit, "fit_residual": self.residual, "fit_reliable": self.reliable,
                "model_order": self.order, "devices": self.devices, "post_disturbance_outages": self.outages,
                "placeholder_controllers": self.placeholder,
                "tolerances": {"freq_relative": FREQ_TOL, "damping_ratio": ZETA_TOL},
                "estimates": [{"freq_hz": e.freq_hz, "damping_ratio": e.damping_ratio, "energy": e.energy,
                               "spread_freq_hz": e.spread_freq_hz, "spread_damping": e.spread_damping,
                               "found_in_fits": e.found_in} for e in self.estimates],
                "matches": [{"estimate": {"freq_hz": m.estimate.freq_hz, "damping_ratio": m.estimate.damping_ratio},
                             "linear": cz(m.linear), "mode": m.mode_number, "open_loop": cz(m.open_loop),
                             "description": m.description, "freq_error_relative": m.freq_error,
                             "damping_error": m.zeta_error, "agrees": m.agrees, "secondary": m.secondary}
                            for m in self.matches],
                "linear_inter_area_modes": [{"mode": m.number, "open_loop": cz(m.open_loop),
                                             "closed_loop": cz(m.closed_loop), "description": m.description}
                                            for m in self.linear_modes],
                "inter_area_agreement": list(self.inter_area_agreement()),
                "linear_error": self.linear_error, "notes": self.notes}


def window(t: np.ndarray, ys: np.ndarray, start: float, end: float | None, dt_fit: float):
    """Samples in [start, end], decimated to ``dt_fit`` (the recording's step must divide it).

    Raises
    ------
    UserError
        When the window holds fewer than :data:`MIN_SAMPLES` samples at that interval (saying
        which --start, --end or --dt would do), or is not uniformly sampled.
    """
    t = t_all = np.asarray(t, dtype=float)
    sel = (t >= start - 1e-9) & ((t <= end + 1e-9) if end is not None else True)
    t, ys = t[sel], ys[:, sel]
    if t.size < 2:
        raise UserError(f"the window {start:g}..{end if end is not None else 'end'} s holds {t.size} samples")
    h = float(np.median(np.diff(t)))
    if np.max(np.abs(np.diff(t) - h)) > 1e-6:
        raise UserError("the recorded samples are not uniformly spaced in the window (an event inside it?); "
                        "choose --start after the last event")
    step = max(1, int(round(dt_fit / h)))
    if len(t[::step]) < MIN_SAMPLES:
        raise UserError(_too_short(t_all, t, h, step, end))
    return t[::step], ys[:, ::step], h * step


def _too_short(t_all: np.ndarray, t: np.ndarray, h: float, step: int, end: float | None) -> str:
    """One line: the window ``t`` (recorded step ``h``, every ``step``-th sample) is too short, and what to change."""
    dt = h * step
    n = len(t[::step])
    need = (MIN_SAMPLES - 1) * dt
    fixes = []
    # an earlier start on the recorded grid, so that [start, end of window] spans MIN_SAMPLES samples
    k0 = int(np.floor((t[-1] - need - t_all[0]) / h + 1e-6))
    if k0 >= 0:
        fixes.append(f"--start {t_all[0] + k0 * h:.10g} or earlier")
    if end is not None and t[0] + need <= t_all[-1] + 1e-9:
        fixes.append(f"--end {t[0] + need:.10g} or later")
    k = int(np.floor((t[-1] - t[0]) / (MIN_SAMPLES - 1) / h + 1e-6))  # a finer dt, a multiple of the step
    if 1 <= k < step:
        fixes.append(f"--dt {k * h:.10g} or less")
    todo = ("give " + ", or ".join(fixes)) if fixes else "the recording is too short: record a longer run"
    samples = f"{n} sample{'' if n == 1 else 's'}"
    return (f"the window {t[0]:.2f}..{t[-1]:.2f} s is too short for a ringdown: {samples} at dt = {dt:g} s, "
            f"at least {MIN_SAMPLES} needed ({need:g} s at that dt); {todo}")


def estimate(t, ys, dt) -> tuple:
    """(list of Estimate, fit) of normalized channels, with the spread over model orders."""
    y = ys - ys.mean(axis=1, keepdims=True)
    rms = np.sqrt(np.mean(y ** 2, axis=1, keepdims=True))
    if np.any(rms == 0):
        raise UserError("a ringdown channel is constant over the window: nothing to fit")
    y = y / rms
    fit = estimate_modes(y, dt, band_hz=BAND_HZ, sv_tol=SV_TOL, min_energy=MIN_ENERGY)
    others = [estimate_modes(y, dt, band_hz=BAND_HZ, sv_tol=tol, min_energy=0.5 * MIN_ENERGY)
              for tol in SPREAD_TOLS]
    out = []
    for m in fit.modes:
        e = Estimate(m.freq_hz, m.damping_ratio, m.energy, m.eigenvalue)
        for f in others:
            near = [o for o in f.modes if abs(o.freq_hz - m.freq_hz) <= 0.03 * m.freq_hz]
            if not near:
                continue
            o = min(near, key=lambda o: abs(o.eigenvalue - m.eigenvalue))
            e.found_in += 1
            e.spread_freq_hz = max(e.spread_freq_hz, abs(o.freq_hz - m.freq_hz))
            e.spread_damping = max(e.spread_damping, abs(o.damping_ratio - m.damping_ratio))
        out.append(e)
    return out, fit


def open_lines_after(events: list[dict], t: float) -> list[str]:
    """FMU names of the circuits the events leave open at time ``t``; UserError if a fault is still on."""
    opened: dict[str, bool] = {}
    fault = False
    for ev in sorted(events, key=lambda e: e["time"]):
        if ev["time"] > t + 1e-9:
            break
        if ev["action"] == "open":
            opened[ev["line"]] = True
        elif ev["action"] == "close":
            opened[ev["line"]] = False
        elif ev["action"] == "fault_on":
            fault = True
        elif ev["action"] == "fault_off":
            fault = False
    if fault:
        raise UserError(f"a fault is still applied at t = {t:g} s: no steady state to linearize around")
    return [name for name, is_open in opened.items() if is_open]


def post_disturbance_point(op_spec: dict, lines: list[str]):
    """The scenario's operating point with ``lines`` (FMU names) out, dispatch and device settings kept.

    Returns
    -------
    (PowerFlowResult, list of str)
        The post-disturbance point (:func:`~interarea.design.grid.opspec.post_fault_point`)
        and the circuits taken out, as the case names them (``"1-2:1"``).
    """
    pre = OperatingPointSpec.from_mapping(op_spec).solve()
    by_name = {br.name: br for br in pre.case.branches}
    specs = []
    for name in lines:
        if name not in by_name:
            raise UserError(f"the recorded event opens {name!r}, which the case does not have")
        specs.append(by_name[name].label)
    return post_fault_point(pre, specs), specs


def match_estimates(estimates: list, loop) -> list:
    """Pair each estimate with the nearest closed-loop eigenvalue of ``loop`` (a LoopModes) in the band."""
    ev = loop.eigenvalues
    f = frequency_hz(ev)
    cand = ev[(f >= BAND_HZ[0]) & (f <= BAND_HZ[1])]
    tracked = {i: m for i, m in enumerate(loop.modes)}
    out = []
    for e in estimates:
        if cand.size == 0:
            out.append(Match(e, None, None, None))
            continue
        lam = cand[np.argmin(np.abs(cand - e.eigenvalue) / np.abs(cand))]
        num, ol, desc = None, None, "not one of the inter-area modes"
        for m in tracked.values():
            if abs(m.closed_loop - lam) <= 1e-9 * abs(lam):
                num, ol, desc = m.number, m.open_loop, m.description
        seen = any(m.linear is not None and abs(m.linear - lam) <= 1e-9 * abs(lam) for m in out)
        out.append(Match(e, complex(lam), num, ol, desc, secondary=seen))
    return out


def ringdown_report(path, *, signals=None, start: float | None = None, end: float | None = None,
                    dt_fit: float = DT_FIT, linear: bool = True, say=None) -> RingdownReport:
    """Estimate the dominant modes of a recorded run and compare them with the linear model.

    Parameters
    ----------
    path : path
        MCAP recording of ``interarea run``.
    signals : list of str, optional
        FMU variable names (default :data:`DEFAULT_SIGNALS`, those recorded).
    start, end : float, optional
        Window, s (default: 1 s after the last scenario event, to the end).
    dt_fit : float
        Sample interval of the fit, s.
    linear : bool
        Also build the linear model of the post-disturbance point and match.
    say : callable, optional
        Progress lines.
    """
    with single_blas_thread():  # small dense problems: BLAS threads only cost on a shared machine
        return _ringdown_report(path, signals, start, end, dt_fit, linear, say)


def _ringdown_report(path, signals, start, end, dt_fit, linear, say) -> RingdownReport:

    rec = read_recording(path)
    run = rec.metadata.get("run", {})
    float_topics = {t for t, (typ, _md) in rec.channels.items() if typ == "std_msgs/msg/Float64"}
    if signals is None:
        names = [s for s in DEFAULT_SIGNALS if signal_topic(s) in float_topics]
        if not names:
            raise UserError(f"{path}: none of the default signals {', '.join(DEFAULT_SIGNALS)} is recorded; "
                            f"give --signals")
    else:
        names = list(signals)
        for s in names:
            if signal_topic(s) not in float_topics:
                raise UserError(f"{path}: signal {s!r} is not recorded")
    events = [json.loads(m.data) for _, m in rec.of("/scenario/events")]
    if start is None:
        start = (max(e["time"] for e in events) + 1.0) if events else 1.0
    series = [rec.series(signal_topic(s)) for s in names]
    t = series[0][0]
    n = min(len(s[0]) for s in series)
    ys = np.array([s[1][:n] for s in series])
    tw, yw, dt = window(t[:n], ys, start, end, dt_fit)
    if say:
        say(f"matrix pencil on {', '.join(names)}: {tw[0]:.2f}..{tw[-1]:.2f} s at {dt:g} s")
    ests, fit = estimate(tw, yw, dt)
    devices = [d for d in run.get("devices", "").split(",") if d]
    report = RingdownReport(file=str(path), signals=names, start=float(tw[0]), end=float(tw[-1]), dt_fit=dt,
                            residual=float(fit.residual), reliable=bool(fit.reliable), order=int(fit.order),
                            estimates=ests, devices=devices, outages=[])
    if not fit.reliable:
        report.notes.append(f"fit residual {fit.residual:.3f}: the signals are not well explained by damped "
                            f"exponentials (nonlinear, or too short a window)")
    if not linear:
        return report
    try:
        report.matches, report.linear_modes, report.outages, report.placeholder = \
            _linear_side(rec, run, events, tw[0], devices, ests, say)
    except (UserError, ValueError, np.linalg.LinAlgError) as exc:
        report.linear_error = str(exc).splitlines()[0]
    return report


def _linear_side(rec, run, events, t_start, devices, ests, say):
    # The design's libraries (python-control, scipy, slycot) only for the linear side (not --no-linear).
    from interarea.design.linear.plant import linear_plant
    from interarea.design.robustness.evaluate import EXTRA_OUTPUTS, closed_loop_modes, loop_controllers

    op_spec = {k: json.loads(v) for k, v in rec.metadata.get("operating_point", {}).items()}
    if not rec.metadata.get("operating_point") and "operating_point" not in rec.metadata:
        raise UserError("the recording has no operating_point metadata")
    lines = open_lines_after(events, t_start)
    op, specs = post_disturbance_point(op_spec, lines)
    ctrls, placeholder = {}, False
    if devices:
        cfile = recorded_controller_file(rec.metadata)
        if cfile is None:
            raise UserError("the recording has no controller file to rebuild the loop (and did not run the "
                            "committed design)")
        placeholder = cfile.is_placeholder
        step = float(run.get("step_size", "0.01"))
        ctrls = loop_controllers(cfile, devices, step=step)
    if say:
        say(f"linear model: {op_spec}, {', '.join(specs) or 'no outage'}, loops: {', '.join(devices) or 'none'}")
    outputs = list(dict.fromkeys([s for s, _ in ctrls.values()] + list(EXTRA_OUTPUTS)))
    lin = linear_plant(op, outputs)
    loop = closed_loop_modes(lin, op.case, ctrls)
    return match_estimates(ests, loop), loop.modes, specs, placeholder


def format_report(r: RingdownReport) -> str:
    """The report as text."""
    lines = [f"{r.file}: {len(r.signals)} channels ({', '.join(r.signals)}), {r.start:.2f}..{r.end:.2f} s "
             f"at {r.dt_fit:g} s; matrix pencil order {r.order}, fit residual {r.residual:.4f}"
             f"{'' if r.reliable else ' (UNRELIABLE)'}",
             f"loops in the run: {', '.join(r.devices) or 'none (open loop)'}"
             + ("  -- PLACEHOLDER controllers" if r.placeholder else "")]
    if r.linear_error:
        lines.append(f"linear model: not available ({r.linear_error})")
    else:
        lines.append(f"linear model: post-disturbance point ({', '.join(r.outages) or 'no outage'} out, same "
                     f"dispatch), {'closed' if r.devices else 'open'} loop")
    lines.append(f"{'':2}{'ringdown estimate':^34}  {'linear eigenvalue':^26}  {'error':^15}")
    lines.append(f"{'':2}{'f (Hz)':>8}{'zeta':>8}{'energy':>8}{'spread':>10}  {'mode':>4}{'f (Hz)':>8}{'zeta':>8}"
                 f"{'open z':>8}  {'df':>7}{'dzeta':>8}")
    for m in r.matches or [None] * 0:
        e = m.estimate
        sp = f"{e.spread_damping:.3f}"
        if m.linear is None:
            lines.append(f"  {e.freq_hz:8.4f}{e.damping_ratio:8.4f}{e.energy:8.2f}{sp:>10}  (no linear eigenvalue)")
            continue
        num = str(m.mode_number) if m.mode_number else "-"
        oz = f"{damping_ratio(m.open_loop):8.4f}" if m.open_loop is not None else f"{'':8}"
        ok = ("ok" if m.agrees else "DIFFERS") + (" (secondary)" if m.secondary else "")
        lines.append(f"  {e.freq_hz:8.4f}{e.damping_ratio:8.4f}{e.energy:8.2f}{sp:>10}  {num:>4}{m.linear_freq:8.4f}"
                     f"{m.linear_zeta:8.4f}{oz}  {m.freq_error:+7.1%}{m.zeta_error:+8.4f}  {ok}"
                     + ("" if m.mode_number else f"  ({m.description})"))
    if not r.matches:
        for e in r.estimates:
            lines.append(f"  {e.freq_hz:8.4f}{e.damping_ratio:8.4f}{e.energy:8.2f}{e.spread_damping:>10.3f}")
    if r.linear_modes:
        lines.append("linear inter-area modes (open -> " + ("closed" if r.devices else "open") + " loop): " +
                     "; ".join(f"{m.number}: {m.open_freq:.4f} Hz {m.open_zeta:.4f} -> {m.closed_freq:.4f} Hz "
                               f"{m.closed_zeta:.4f}" for m in r.linear_modes))
    if r.matches:
        ok, n = r.inter_area_agreement()
        lines.append(f"inter-area modes: {ok} of {n} estimates agree with their eigenvalue")
    lines.append(f"agreement asked for: frequency within {FREQ_TOL:.0%}, damping ratio within {ZETA_TOL:g}; "
                 f"spread = largest change of zeta over model orders "
                 f"(sv thresholds {', '.join(map(str, SPREAD_TOLS))})")
    lines += [f"note: {n}" for n in r.notes]
    return "\n".join(lines)
