"""What ``interarea design`` writes: the controller file, the report, its figures.

The controller file follows :mod:`interarea.controllers.spec` (the format the
ROS 2 nodes read). The report is Markdown with PNG figures: the paper's Table
I (residues), Fig. 8 (full and reduced plant), Fig. 9 (closed loop with the
full and the reduced controller), Tables II-IV (modes after each stage,
pre- and post-fault, beside the paper's numbers) and the final transfer
functions.
"""

from __future__ import annotations

import datetime as _dt
import hashlib
import math
from pathlib import Path

import control as ct
import numpy as np
import yaml

from interarea.core.fileio import write_atomic
from interarea.core.lti import damping_ratio, frequency_hz
from interarea.design.linear.closedloop import close_loop
from interarea.design.linear.plant import (
    DEVICE_INPUT,
    PAPER_SIGNALS,
    REDUCTION_BAND_HZ,
    device_plant,
    frequency_response,
)
from interarea.design.linear.reduction import balanced_truncation
from interarea.design.procedure.plots import plot_sigma
from interarea.design.procedure.sequential import DesignResult
from interarea.design.robustness.fault_transient import SETTLING_RECORD_S

#: The paper's Tables II-IV: per stage, per mode, (pre open zeta, f, pre closed zeta, f,
#: post open zeta, f, post closed zeta, f). Source: Chaudhuri et al. 2003, Tables II-IV.
PAPER_STAGE_TABLES = {
    "csc": [(0.0626, 0.3945, 0.1544, 0.3434, 0.0513, 0.3759, 0.1310, 0.3288),
            (0.0434, 0.5105, 0.0545, 0.4991, 0.0422, 0.5094, 0.0543, 0.5002),
            (0.0560, 0.6269, 0.0656, 0.6191, 0.0476, 0.5978, 0.0618, 0.5841),
            (0.0499, 0.7923, 0.0502, 0.7918, 0.0499, 0.7920, 0.0502, 0.7914)],
    "svc": [(0.1544, 0.3434, 0.1795, 0.3158, 0.1310, 0.3288, 0.1464, 0.3060),
            (0.0545, 0.4991, 0.1031, 0.4549, 0.0543, 0.5002, 0.1091, 0.4536),
            (0.0656, 0.6191, 0.0643, 0.6184, 0.0618, 0.5841, 0.0584, 0.5835),
            (0.0502, 0.7918, 0.0603, 0.7864, 0.0502, 0.7914, 0.0603, 0.7860)],
    "cps": [(0.1795, 0.3158, 0.3140, 0.2682, 0.1464, 0.3060, 0.2784, 0.2709),
            (0.1031, 0.4549, 0.2266, 0.4444, 0.1091, 0.4536, 0.2060, 0.4091),
            (0.0643, 0.6184, 0.1105, 0.4585, 0.0584, 0.5835, 0.1076, 0.4539),
            (0.0603, 0.7864, 0.0600, 0.7858, 0.0603, 0.7860, 0.0601, 0.7848)],
}

def _mat(m) -> list:
    m = np.atleast_2d(np.asarray(m, dtype=float))
    return [[float(x) for x in row] for row in m]


def controller_file_dict(result: DesignResult, op, provenance: dict, retuned=None) -> dict:
    """The controller file (format ``interarea-controllers`` version 1) as a mapping.

    ``retuned`` (a :class:`~interarea.design.procedure.retune.RetuneResult`): its controllers replace the
    sequential design's.
    """
    entries = {}
    for st in result.stages:
        K = retuned.controllers[st.device][1] if retuned is not None else st.controller
        n = K.nstates
        lo, hi = op.case.supplementary_limits(st.device, op.devices)
        entries[st.device] = {
            "input": st.signal,
            "output": DEVICE_INPUT[st.device],
            "A": _mat(K.A) if n else [],
            "B": _mat(K.B) if n else [],
            "C": _mat(K.C) if n else [],
            "D": _mat(K.D),
            "input_bias": "first",
            "limits": {"min": float(lo), "max": float(hi)},
            "sample_time": float(result.options.step_size),
            "made_by": (f"interarea design: {synthesis_words(result.options)[0]} S/KS H-infinity (paper's weights, "
                        f"input disturbance "
                        f"{result.options.input_disturbance:g}), gamma {st.hinf_norm:.4g}; plant "
                        f"{st.plant_order_full} -> {st.plant_order} states; controller "
                        f"{st.controller_order_lmi} -> {st.controller_order} ({st.reduction_method}); "
                        f"gain x{st.gain:.4g}; target mode {st.target_mode}"
                        + ("" if retuned is None else "; then " + retune_text(retuned.parameters[st.device]))),
        }
    return {"format": "interarea-controllers", "version": 1,
            "created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
            "provenance": provenance, "controllers": entries}


def _floor_band(o) -> str:
    lo, hi = o.band_hz if o.floor_band_hz is None else o.floor_band_hz
    return f"{lo:g}-{hi:g}"


def retune_text(p: dict) -> str:
    """One line on a device's retuning parameters."""
    return (f"retuned over the model set: gain x{p['gain']:.4g}, lead-lag (1 + {p['t_lead']:.3g} s)/"
            f"(1 + {p['t_lag']:.3g} s), washout {p['washout']:g} s, damping of its complex poles "
            f"x{p.get('pole_damping', 1.0):.3g}")


def write_controller_file(path: Path, data: dict) -> str:
    """Write the controller file (YAML) atomically; returns its text."""

    header = ("# interarea controller file, written by `interarea design`: one decentralized\n"
              "# damping controller per FACTS device (continuous-time state space, u = K (y - bias),\n"
              "# positive feedback on the supplementary input). Regenerate, do not edit.\n")
    text = header + yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=120)
    write_atomic(path, text)
    return text


def transfer_function_text(K: ct.StateSpace) -> str:
    """K(s) = k N(s)/D(s) with monic D, coefficients to 3 significant digits (the paper's form)."""
    tf = ct.tf(K)
    num = np.atleast_1d(np.squeeze(tf.num[0][0])).astype(float)
    den = np.atleast_1d(np.squeeze(tf.den[0][0])).astype(float)
    lead = den[0]
    num, den = num / lead, den / lead
    while num.size > 1 and abs(num[0]) < 1e-12 * max(np.max(np.abs(num)), 1e-300):
        num = num[1:]

    def poly(c):
        n = len(c) - 1
        terms = []
        for i, x in enumerate(c):
            p = n - i
            s = f"{x:.3g}" + (f" s^{p}" if p > 1 else (" s" if p == 1 else ""))
            terms.append(s)
        return " + ".join(terms).replace("+ -", "- ")

    return f"N(s) = {poly(num)}\n\nD(s) = {poly(den)}"


def other_modes(lin, tracked, band_hz=(0.1, 1.0), below: float = 0.1) -> list[complex]:
    """Closed-loop poles in the band with damping below ``below`` that are not the tracked modes."""
    out = []
    for lam in np.linalg.eigvals(lin.a):
        if band_hz[0] <= frequency_hz(lam) <= band_hz[1] and damping_ratio(lam) < below and \
                min([abs(lam - t) for t in tracked] + [math.inf]) > 1e-6 * abs(lam):
            out.append(complex(lam))
    return sorted(out, key=lambda z: z.imag)


def stage_table(result: DesignResult, index: int) -> str:
    """The paper's Table II/III/IV for stage ``index``: modes before and after, pre and post fault."""
    st = result.stages[index]
    before_pre = result.open_modes_pre if index == 0 else result.stages[index - 1].modes_pre
    before_post = result.open_modes_post if index == 0 else result.stages[index - 1].modes_post
    paper = PAPER_STAGE_TABLES.get(st.device)
    lines = ["| mode | pre open ζ | f (Hz) | pre closed ζ | f (Hz) | post open ζ | f (Hz) | post closed ζ "
             "| f (Hz) | paper pre open → closed ζ | paper post open → closed ζ |",
             "| --- " * 11 + "|"]
    for i in range(len(st.modes_pre)):
        row = [before_pre[i], st.modes_pre[i], before_post[i], st.modes_post[i]]
        cells = " | ".join(f"{damping_ratio(m):.4f} | {frequency_hz(m):.4f}" for m in row)
        mark = "**" if i + 1 == st.target_mode else ""
        p = paper[i] if paper and i < len(paper) else None
        pp = f"{p[0]:.4f} → {p[2]:.4f}" if p else "-"
        pq = f"{p[4]:.4f} → {p[6]:.4f}" if p else "-"
        lines.append(f"| {mark}{i + 1}{mark} | {cells} | {pp} | {pq} |")
    return "\n".join(lines)


def plot_stage_figures(result: DesignResult, out_dir: Path, pre_open) -> dict[str, list[Path]]:
    """Fig. 8 (plant, full vs reduced) and Fig. 9 (closed loop, full vs reduced controller)."""

    f = np.logspace(-2, 1, 600)
    figs: dict[str, list[Path]] = {}
    stage = pre_open
    for st in result.stages:
        G = device_plant(stage, st.device, st.signal)
        Gr = balanced_truncation(G, st.plant_order).sys
        p8 = out_dir / f"fig8_{st.device}_plant.png"
        plot_sigma([(f"full ({G.nstates} states)", f, np.abs(frequency_response(G, f)), "--"),
                    (f"reduced ({Gr.nstates} states)", f, np.abs(frequency_response(Gr, f)), "-")],
                   f"Fig. 8 analogue: {st.device.upper()} plant {st.signal} / {DEVICE_INPUT[st.device]}",
                   p8, band_hz=REDUCTION_BAND_HZ)
        p9 = out_dir / f"fig9_{st.device}_closed_loop.png"
        curves = []
        for label, K, style in ((f"full-order controller ({st.controller_order_lmi} states)", st.controller_full, "--"),
                                (f"reduced controller ({st.controller_order} states)", st.controller, "-")):
            S = ct.feedback(ct.ss([], [], [], [[1.0]]), G * K, sign=+1)  # S = 1/(1 - G K)
            curves.append((label, f, np.abs(frequency_response(S, f)), style))
        plot_sigma(curves, f"Fig. 9 analogue: {st.device.upper()} loop, |S| = |1/(1 - G K)| on the full plant",
                   p9, band_hz=REDUCTION_BAND_HZ)
        figs[st.device] = [p8, p9]
        stage = close_loop(stage, DEVICE_INPUT[st.device], st.signal, st.controller, f"K_{st.device}")
    return figs


def report_markdown(result: DesignResult, op, residue_tables: dict, figs: dict, provenance: dict,
                    out_dir: Path, retuned=None, margins=None) -> str:
    """The design report (Markdown); ``retuned``: the multi-model retuning, if it ran; ``margins``:
    :func:`interarea.design.robustness.delay.design_point_margins`."""
    o = result.options
    L = ["# interarea design report", "",
         f"Operating point: NETS→NYPS {op.nets_to_nyps_mw:.1f} MW ({', '.join(op.case.notes) or 'as scheduled'}); "
         f"post-fault: circuit 1-2:1 out, same dispatch. Design time {result.seconds:.0f} s.", "",
         "Procedure (design/procedure/sequential.py): per device in the order "
         f"{' → '.join(d.upper() for d in o.sequence)}: SISO plant from the supplementary input to the "
         f"signal on the current closed-loop model; balanced truncation to {o.plant_order} states; "
         f"S/KS H∞ synthesis with the paper's weights (20)-(21) plus an input disturbance of weight "
         f"{o.input_disturbance:g} (see below), {synthesis_words(o)[1]}, controller at {1 + o.backoff:.2f}·γ; "
         f"W2 scaled by each of {list(o.effort_scales)} and the best kept; reduction to "
         f"{o.controller_order} states (raised if needed); modes too fast for the {o.step_size * 1e3:.0f} ms "
         f"step residualized; gain scaled to minimize the damping shortfall of every closed-loop pole in "
         f"0.1-2 Hz below the damping that settles it in {o.settling_time:g} s; loop closed on the "
         f"full-order pre- and post-fault models.", "",
         "**Departure from the paper.** With the output disturbance alone, the S/KS optimum with these "
         "weights is fixed at DC (W2's integrator forces K(0) = 0, so S(0) = 1 and γ_opt = W1(0) = 0.773 "
         "whatever K does in the inter-area band) and the optimal controllers cancel the lightly damped "
         "modes instead of damping them; with a pole region they became unstable controllers. A second "
         "disturbance at the plant input, seen through W1, adds W1·S·G to T_zd, which peaks at every "
         "undamped mode: the controllers then damp them.", ""]
    L += ["## Table I: normalized residues of the inter-area modes", ""]
    for dev, tab in residue_tables.items():
        L.append(f"**{dev.upper()}** (chosen by the rule: {tab.best}; paper: {PAPER_SIGNALS[dev]}; "
                 f"used: {o.signals[dev]})")
        L.append("")
        L.append("| signal | " + " | ".join(f"mode {i + 1}" for i in range(len(tab.modes))) + " |")
        L.append("| --- " * (len(tab.modes) + 1) + "|")
        for name, norm in sorted(tab.normalized.items(), key=lambda kv: -kv[1].sum()):
            L.append(f"| {name} | " + " | ".join(f"{x:.2f}" for x in norm) + " |")
        L.append("")
    L += ["## Synthesis per device", "",
          "| device | signal | target mode | plant order | band error (0.1-2 Hz) | W2 scale | "
          f"γ ({'bisection' if o.synthesis == 'lmi' else 'optimum'}) | "
          "‖T_zd‖∞ | scale for ‖T_zd‖ = 1 | H∞ controller order | final order | gain |",
          "| --- " * 12 + "|"]
    for st in result.stages:
        L.append(f"| {st.device.upper()} | {st.signal} | {st.target_mode} | {st.plant_order_full} → "
                 f"{st.plant_order} | {st.plant_band_error:.1%} | {st.effort_scale:g} | {st.gamma_opt:.4g} | "
                 f"{st.hinf_norm:.4g} | {st.unit_norm_scale:.4g} | {st.controller_order_lmi} | "
                 f"{st.controller_order} ({st.reduction_method}) | {st.gain:.4g} |")
    L.append("")
    L.append("The paper's scale factor 0.8475 multiplies both weights; it does not change the controller "
             "(‖s·T‖ = s‖T‖), so the column gives the factor that would make the achieved ‖T_zd‖∞ equal "
             "to 1, the paper's design requirement (1), in this model's per-unit scaling.")
    L.append("")
    L.append("W2 scale: the factor on W2 chosen per device among the candidates (the per-unit scaling "
             "of the device input relative to the paper's: an input in degrees rather than radians, or in "
             "percent rather than per unit, scales the weight on K·S by that factor), by the smallest "
             "damping shortfall of the closed loops.")
    L.append("")
    for st in result.stages:
        if st.notes:
            L.append(f"Notes, {st.device.upper()}:")
            L += [f"- {n}" for n in dict.fromkeys(st.notes)]  # each note once, in order
            L.append("")
    names = {"csc": "II (CSC)", "svc": "III (CSC and SVC)", "cps": "IV (CSC, SVC and CPS)"}
    for i, st in enumerate(result.stages):
        L += [f"## Table {names.get(st.device, st.device)}: inter-area modes after closing the "
              f"{st.device.upper()} loop", "",
              "Modes are numbered by frequency in the open loop and followed by continuation as the loops "
              "close; the target mode of the stage is in bold.", "", stage_table(result, i), ""]
    if retuned is not None:
        L += retune_section(retuned)
    if margins:
        L += delay_margin_section(margins, result.options.step_size)
    L += ["## Other lightly damped closed-loop modes", "",
          "Closed-loop poles of the final design in the inter-area band 0.1-1 Hz with ζ below 0.1 that are "
          "not the four followed inter-area modes (field/exciter or controller modes); the local modes at "
          "1-2 Hz (ζ 0.04-0.08 open loop) are left as they are by the three loops:", ""]
    rows = []
    if result.stages:
        last = result.stages[-1]
        for label, lin, tracked in (("pre-fault", result.closed_pre, last.modes_pre),
                                    ("post-fault", result.closed_post, last.modes_post)):
            rows += [f"| {label} | {frequency_hz(lam):.4f} | {damping_ratio(lam):.4f} |"
                     for lam in other_modes(lin, tracked)]
    L += ["| point | f (Hz) | ζ |", "| --- | --- | --- |"] + (rows or ["| - | - | - |"]) + [""]
    L += ["## Figures", ""]
    for paths in figs.values():
        for p in paths:
            L.append(f"![{p.stem}]({p.name})")
        L.append("")
    L += ["## Final transfer functions", ""]
    if retuned is not None:
        L += ["The controllers of the controller file: the sequential design's, retuned (see above).", ""]
    for st in result.stages:
        K = retuned.controllers[st.device][1] if retuned is not None else st.controller
        L += [f"**K_{st.device.upper()}(s)** ({K.nstates} states, input {st.signal} in pu, "
              f"output {DEVICE_INPUT[st.device]}):", "", "```", transfer_function_text(K), "```", ""]
    L += ["## Provenance", "", "```", yaml.safe_dump(provenance, sort_keys=False).strip(), "```", ""]
    return "\n".join(L)


def delay_margin_section(margins: list, step: float) -> list[str]:
    """The report's section on the transport delay each loop stands (design/robustness/delay.py)."""
    L = ["## Delay margins", "",
         "How much transport delay the final controllers stand, in the loop sampled at the co-simulation step "
         f"({step * 1e3:.0f} ms; the resolution): the loop delay, measurement plus command link, of one "
         "device's loop (the others undelayed) or of every loop at once, up to which the loop stays stable, and "
         "up to which the inter-area modes 1-3 keep ζ ≥ 0.10 (followed from the undelayed loop one step at a "
         "time). A link delay of 20 ms on both links is a loop delay of 40 ms (`interarea run --link-delay 20`; "
         "`interarea evaluate --delay 20` gives the same loop at the paper's operating points). \"≥\": the "
         "search stopped there; \"none\": not even without delay.", "",
         "| point | loop delayed | stable up to | modes 1-3 ζ ≥ 0.10 up to |", "| --- | --- | --- | --- |"]
    for m in margins:
        which = "every loop" if len(m["devices"]) > 1 else m["devices"][0].upper()
        L.append(f"| {m['point']} | {which} | {m['text'][0]} | {m['text'][1]} |")
    return L + [""]


def retune_section(rt) -> list[str]:
    """The report's section on the multi-model retuning (:mod:`interarea.design.procedure.retune`)."""
    o = rt.options
    L = ["## Multi-model retuning (beyond the paper)", "",
         "The sequential design sees one operating point. Each controller above keeps its zeros and real "
         f"poles and is given, in series, a gain, a lead-lag and a washout of {o.washout:g} s, and a factor on "
         "the damping ratio of its complex poles, tuned together over the model set "
         f"(every distinct operating point of Tables V-VII) to push every pole of {o.band_hz[0]:g}-"
         f"{o.band_hz[1]:g} Hz to a damping ratio of {o.zeta_target:g} (much harder below {o.zeta_floor:g} "
         f"in {_floor_band(o)} Hz) and left of -{o.sigma_osc:g} 1/s, every other pole left of "
         f"-{o.sigma_min:g} 1/s, the devices {o.limit_margin:.0%} of their range inside their limits in the "
         "fault transient below, and the sampled "
         f"loop's eigenvalues beyond a quarter of the sampling rate inside |z| = {o.sampled_fast_max:g} "
         "(design/procedure/retune.py; Powell's method from several starts). The points marked *validation* are not "
         "in the model set. Sampled: the loop at the co-simulation step (ZOH plant, Tustin controllers), "
         "largest |z| and largest |z| beyond a quarter of the sampling rate.", "",
         f"Objective {rt.objective_start:.4g} → {rt.objective_end:.4g} in {rt.evaluations} evaluations "
         f"({rt.seconds:.0f} s)"
         + (f" on the plants reduced to {o.model_order} states (on the full plants: {rt.objective_end_full:.4g})"
            if o.model_order > 0 else "")
         + "; " + ("converged: " if rt.converged else "**NOT converged**: ") + rt.message,
         "", "| device | gain | T1 (s) | T2 (s) | washout (s) | pole damping factor |",
         "| --- | --- | --- | --- | --- | --- |"]
    for d, p in rt.parameters.items():
        L.append(f"| {d.upper()} | {p['gain']:.4g} | {p['t_lead']:.3g} | {p['t_lag']:.3g} | {p['washout']:g} "
                 f"| {p['pole_damping']:.3g} |")
    L += ["", r"| point | set | stable | sampled max \|z\| / above f_s/4 | inter-area modes, closed loop ζ / f (Hz) "
          "| lowest ζ in band |", "| --- | --- | --- | --- | --- | --- |"]
    for p in rt.points:
        modes = "; ".join(f"{damping_ratio(c):.3f} / {frequency_hz(c):.3f}" for _, c in p.modes)
        L.append(f"| {p.name} | {'model' if p.in_model_set else 'validation'} | "
                 f"{'yes' if p.stable else '**no**'} | {p.sampled.max_abs:.4f} / {p.sampled.fast_abs:.3f}"
                 f"{'' if p.sampled.within_margin else ' **(fails)**'} | {modes} | {p.lowest_band_zeta:.3f} |")
    L.append("")
    for tr, pk in rt.transients:
        L += [f"Fault transient ({tr.name}; linear response over {o.transient_horizon:g} s from the state at "
              f"the clearing, design/robustness/fault_transient.py), with the retuned controllers:", "",
              "| quantity | range / peak | limit |", "| --- | --- | --- |"]
        for k, (lo, hi) in pk.outputs.items():
            a, b = tr.output_limits[k]
            L.append(f"| {k} | [{lo:.4g}, {hi:.4g}] | [{a:.4g}, {b:.4g}] |")
        for d, u in pk.commands.items():
            L.append(f"| {d} command \\|u\\| | {u:.4g} | {tr.command_limits[d]:.4g} |")
        L.append("")
        if pk.settling:

            L += [f"Predicted by the same linear response over the co-simulated {SETTLING_RECORD_S:g} s: the "
                  "2 % settling of each oscillation after the clearing (the rule `make demo` applies to the "
                  "recordings: trend below 0.15 Hz removed, band 2 % of the largest deviation) and its largest "
                  f"|value| after {o.settle_by:g} s relative to that deviation:", "",
                  "| signal | settles after (s) | tail after "
                  f"{o.settle_by:g} s |", "| --- | --- | --- |"]
            for name, (t_s, tail) in pk.settling.items():
                L.append(f"| {name} | {'not settled' if t_s is None else f'{t_s:.1f}'} | {tail:.3f} |")
            L.append("")
    return L


def synthesis_words(options) -> tuple[str, str]:
    """(what made the controllers, how gamma was found) in words, for the design's synthesis option."""
    if options.synthesis == "lmi":
        return "LMI", "by LMIs (the paper's singular problem), γ by bisection on feasibility"
    return ("Riccati central-controller", "by the central controller of the problem with W2 + 1e-3 "
            "(Riccati, SLICOT SB10AD; docs/design.md D24), γ its optimum")


def input_hash(parts: dict) -> str:
    """SHA-256 over everything the design depends on (reused only when it matches)."""
    h = hashlib.sha256()
    for k in sorted(parts):
        h.update(k.encode() + b"\0" + str(parts[k]).encode() + b"\0")
    return h.hexdigest()
