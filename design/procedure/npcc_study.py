"""The NPCC 140-bus study: the design procedure on a grid imported from PSS/E.

The 68-bus design (:mod:`.design_run`) is the project's reference; this module runs the same
sequential decentralized H-infinity procedure (:func:`.sequential.sequential_design`) on the
NPCC 140-bus, 48-machine case (``design/grid/cases/npcc_140.toml``, imported from ANDES' copies
of npcc.raw + npcc_full.dyr, with the FACTS devices of ``cases/source/npcc_facts.toml``), and
judges the controllers on a sample of operating points the design did not see.

What the study takes as its plant (:func:`study_case`):

* **constant-impedance loads**, what ANDES' TDS and EIG use (the plant agrees with them there,
  tests/test_npcc_plant.py);
* **KE = 0.2 for the two exciters of bus 23** (machines 3 and 4; the data has KE = -0.05). Two
  self-excited IEEEX1 exciters regulating one bus voltage, with no reactive-current
  compensation, cannot tell their field voltages apart: the difference drifts, a real
  eigenvalue of +0.0112 1/s (89 s) that ANDES' EIG has too. No damping controller can or should
  act on it, and the design procedure requires a stable loop. KE = 1 (separately excited, as
  the pair at bus 54 has) needs a regulator output of 1.9 pu, beyond the data's VRMAX = 1;
  KE = 0 leaves the drift at exactly zero. KE = 0.2 is the smallest round value that lets the
  drift decay within a co-simulation run (-0.043 1/s, 23 s) while its regulator stays inside
  its limits. It is a change of data, named here and in the report, not a tuning: nothing
  else in the study depends on it.

The design point is the case as scheduled; the post-fault model opens circuit 54-102:1 (the
twin of the CSC's line 54-103, from bus 54 into IESO). The feedback signals follow the residue rule of the
68-bus design (``--signals residues``: per device, the candidate branch flow at its buses with
the largest normalized residues of the inter-area modes). The multi-model retuning of the
68-bus design is not run: its model set is the paper's Tables V-VII, which name 68-bus points.

The validation sample (:func:`validation_points`): the case with every load and every
generator's scheduled output scaled by 0.9, 0.95, 1.05 and 1.1 (the heavier two start beyond
governor limits and are left out, :func:`scaled_loading`), and every single outage of a branch
between two areas but the design's own (an outage that islands the grid or whose power flow
fails is listed as left out, with the reason).
"""

from __future__ import annotations

import copy
import datetime as _dt
import json
import time
from dataclasses import dataclass, field
from pathlib import Path

from interarea.core.blas import single_blas_thread
from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio, frequency_hz
from interarea.core.version import __version__
from interarea.design.grid.case import Case, load_case
from interarea.design.grid.opspec import post_fault_point
from interarea.design.grid.powerflow import PowerFlowResult, solve_power_flow
from interarea.design.grid.psse import NPCC_CASE
from interarea.design.linear.plant import (
    candidate_signals,
    linear_plant,
    modes_of,
    reference_machine,
    residue_tables,
)
from interarea.design.procedure.report import controller_file_dict, write_controller_file
from interarea.design.procedure.sequential import DesignOptions, DesignResult, sequential_design
from interarea.design.robustness.evaluate import LoopController, closed_loop_modes, sampled_check
from interarea.plant_fmu.builder import build_fmu

#: The study's changes to the exciter data: machine -> KE (see the module docstring).
EXCITER_KE = {3: 0.2, 4: 0.2}
#: The design's post-fault outage: 54-102, the twin of the CSC's line 54-103 (same reactance, both from
#: bus 54 in NYISO into IESO).
POST_FAULT_OUTAGE = "54-102:1"
#: The loading factors of the validation sample.
LOADING_FACTORS = (0.9, 0.95, 1.05, 1.1)
#: A mode "loses damping" when its closed-loop damping ratio is below the open loop's by more.
DAMPING_LOSS_TOL = 0.01
#: The co-simulation step the sampled loop is checked at, s.
STEP = 0.01


def study_case(case_path: str | Path = NPCC_CASE) -> Case:
    """The NPCC case as the study designs on it: constant-impedance loads, :data:`EXCITER_KE`."""
    case = load_case(case_path).with_load_model("ci")
    changed = set()
    for exc in case.exciters:
        if exc["machine"] in EXCITER_KE:
            exc["KE"] = EXCITER_KE[exc["machine"]]
            changed.add(exc["machine"])
    missing = sorted(set(EXCITER_KE) - changed)
    if missing:
        raise UserError(f"case {case.name!r} has no exciter on machine(s) {missing} that the NPCC study changes")
    if case.csc is None or case.svc is None or case.cps is None:
        raise UserError(f"case {case.name!r} lacks a FACTS device: the NPCC study designs for CSC, SVC and CPS "
                        "(interarea case-import --facts)")
    case.notes.append("NPCC study: KE = 0.2 for the exciters of machines 3 and 4 (bus 23)")
    return case


def scaled_loading(case: Case, factor: float) -> Case:
    """Every load and every non-slack generator's scheduled output times ``factor``.

    The NPCC data runs close to its limits: at x1.05 machine 22's TGOV1 valve would start at
    2.04 pu, beyond its VMAX of 2 (and with that machine held at its limit, machine 5's exciter
    beyond its VRMAX), so the plant FMU refuses the heavier points and the sample lists them as
    left out, with the reason.
    """
    new = copy.deepcopy(case)
    slack = {b.number for b in new.buses if b.type == "slack"}
    for b in new.buses:
        b.p_load_pu *= factor
        b.q_load_pu *= factor
        if b.number not in slack:
            b.p_gen_pu *= factor
    for m in new.machines:               # a machine's own share of its bus's schedule, where it has one
        if "p_gen_pu" in m and m["bus"] not in slack:
            m["p_gen_pu"] *= factor
    new.notes.append(f"loads and scheduled generation x {factor:g}")
    return new


def inter_area_branches(case: Case) -> list[str]:
    """Outage names (``"a-b:c"``) of the in-service branches between two areas, in case order."""
    area = {b.number: b.area for b in case.buses}
    return [f"{br.from_bus}-{br.to_bus}:{br.circuit}" for br in case.branches
            if br.in_service and area[br.from_bus] != area[br.to_bus]]


@dataclass
class SamplePoint:
    """One operating point of the validation sample and how the controllers do there."""

    name: str
    states: int = 0
    open_min_zeta: float = float("nan")
    closed_min_zeta: float = float("nan")
    worst_loss: float = float("nan")         # largest drop of an inter-area mode's damping ratio
    stable: bool = False
    sampled_abs: float = float("nan")        # largest |z| of the loop sampled at STEP
    sampled_ok: bool = False
    left_out: str = ""                       # why the point could not be evaluated

    @property
    def passed(self) -> bool:
        return not self.left_out and self.stable and self.sampled_ok and self.worst_loss <= DAMPING_LOSS_TOL


@dataclass
class StudyResult:
    """The design, its signals and residue tables, and the validation sample."""

    op: PowerFlowResult
    design: DesignResult
    signals: dict
    sample: list[SamplePoint]
    seconds: dict = field(default_factory=dict)


def validation_points(case: Case) -> list[tuple[str, object]]:
    """``(name, solve)`` of every point of the validation sample; ``solve()`` gives its operating point."""
    pre = []
    for f in LOADING_FACTORS:
        pre.append((f"loading x{f:g}", lambda f=f: solve_power_flow(scaled_loading(case, f))))
    base = None

    def outage(name):
        nonlocal base
        base = base or solve_power_flow(case)
        return post_fault_point(base, [name])

    for name in inter_area_branches(case):
        if name != POST_FAULT_OUTAGE:
            pre.append((f"outage {name}", lambda n=name: outage(n)))
    return pre


def evaluate_point(name: str, solve, case: Case, controllers: dict, outputs: list[str]) -> SamplePoint:
    """The controllers at one operating point: tracked inter-area modes, stability, sampled loop."""
    point = SamplePoint(name)
    try:
        op = solve()
        lin = linear_plant(op, outputs)
    except UserError as exc:
        point.left_out = str(exc).splitlines()[0]
        return point
    loops = {d: (sig, LoopController.of(k)) for d, (sig, k) in controllers.items()}
    try:
        lm = closed_loop_modes(lin, case, loops)
    except UserError as exc:
        point.left_out = str(exc).splitlines()[0]
        return point
    if any(m.closed_loop is None for m in lm.modes):
        point.left_out = "an inter-area mode could not be followed into the closed loop"
        return point
    point.states = lin.n_states
    point.open_min_zeta = min(damping_ratio(m.open_loop) for m in lm.modes)
    point.closed_min_zeta = min(damping_ratio(m.closed_loop) for m in lm.modes)
    point.worst_loss = max(damping_ratio(m.open_loop) - damping_ratio(m.closed_loop) for m in lm.modes)
    point.stable = lm.stable
    check = sampled_check(lin, loops, STEP)
    point.sampled_abs, point.sampled_ok = check.max_abs, check.within_margin
    return point


def run_study(case: Case | None = None, progress=None, sample: bool = True) -> StudyResult:
    """Design the three controllers on the NPCC case and evaluate them on the validation sample.

    Parameters
    ----------
    case : Case, optional
        Default :func:`study_case`.
    progress : callable, optional
        ``progress(message)``.
    sample : bool
        Evaluate the validation sample (about 20 operating points).
    """
    say = progress or (lambda m: None)
    case = case if case is not None else study_case()
    t0 = time.perf_counter()
    op = solve_power_flow(case)
    cands = candidate_signals(case)
    outputs = sorted({n for names in cands.values() for n in names})
    say(f"linearizing the NPCC plant ({len(case.buses)} buses, {len(case.machines)} machines) pre-fault")
    pre = linear_plant(op, outputs)
    say(f"linearizing post-fault (circuit {POST_FAULT_OUTAGE} out)")
    post = linear_plant(post_fault_point(op, [POST_FAULT_OUTAGE]), outputs)
    tables = residue_tables(pre, modes_of(pre, case), cands)
    signals = {dev: tab.best for dev, tab in tables.items()}
    say("signals by the residue rule: " + ", ".join(f"{d.upper()} {s}" for d, s in signals.items()))
    options = DesignOptions(signals=signals, retune=False, step_size=STEP)
    t1 = time.perf_counter()
    with single_blas_thread():
        design = sequential_design(pre, post, case, options, progress=say)
    t2 = time.perf_counter()
    points = []
    if sample:
        todo = validation_points(case)
        for k, (name, solve) in enumerate(todo):
            say(f"validation {k + 1} of {len(todo)}: {name}")
            with single_blas_thread():
                points.append(evaluate_point(name, solve, case, design.controllers(), outputs))
    t3 = time.perf_counter()
    return StudyResult(op=op, design=design, signals=signals, sample=points,
                       seconds={"models": t1 - t0, "design": t2 - t1, "validation": t3 - t2})


def study_provenance(result: StudyResult) -> dict:
    """The controller file's provenance block for the study."""
    case = result.op.case
    return json.loads(json.dumps({
        "method": "interarea NPCC study: sequential decentralized Riccati central-controller mixed-sensitivity "
                  "H-infinity design (Chaudhuri et al. 2003, with an input-disturbance channel), no retuning",
        "case": case.name, "case_sha256": case.sha256, "case_notes": case.notes,
        "post_fault_outage": POST_FAULT_OUTAGE, "reference_machine": reference_machine(case),
        "options": result.design.options.to_json(),
        "gamma": {s.device: s.hinf_norm for s in result.design.stages},
        "orders": {s.device: {"plant": s.plant_order, "lmi_controller": s.controller_order_lmi,
                              "controller": s.controller_order} for s in result.design.stages},
        "gains": {s.device: s.gain for s in result.design.stages},
        "project_version": __version__,
    }, default=float))


def report_markdown(result: StudyResult) -> str:
    """The study's report: design point, stages, modes before and after, the validation sample."""
    d = result.design
    case = result.op.case
    lines = ["# NPCC 140-bus study: the design procedure on an imported grid", "",
             f"Case {case.name} ({len(case.buses)} buses, {len(case.machines)} machines), "
             f"{d.closed_pre.n_states - sum(s.controller_order for s in d.stages)} plant states; "
             f"post-fault model: circuit {POST_FAULT_OUTAGE} out. Study changes to the data: "
             + "; ".join(case.notes) + " (design/procedure/npcc_study.py says why). "
             f"Models {result.seconds.get('models', 0):.0f} s, design {result.seconds.get('design', 0):.0f} s, "
             f"validation {result.seconds.get('validation', 0):.0f} s.", "",
             "Written by `interarea npcc design`; regenerate, do not edit.", "",
             "## Controllers", "",
             "| device | signal | target mode | plant order | controller order | gamma | gain | W2 scale |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for s in d.stages:
        lines.append(f"| {s.device.upper()} | {s.signal} | {s.target_mode} | {s.plant_order_full} -> {s.plant_order} "
                     f"| {s.controller_order_lmi} -> {s.controller_order} | {s.hinf_norm:.4g} | {s.gain:.3g} "
                     f"| {s.effort_scale:g} |")
    lines += ["", "## Inter-area modes at the design point", "",
              "| mode | areas | open loop (Hz, zeta) | closed loop, pre-fault (Hz, zeta) | post-fault open | "
              "post-fault closed |", "| --- | --- | --- | --- | --- | --- |"]
    final_pre = d.stages[-1].modes_pre if d.stages else d.open_modes_pre
    final_post = d.stages[-1].modes_post if d.stages else d.open_modes_post
    for k, desc in enumerate(d.mode_descriptions):
        cells = [d.open_modes_pre[k], final_pre[k], d.open_modes_post[k], final_post[k]]
        lines.append(f"| {k + 1} | {desc} | " + " | ".join(f"{frequency_hz(x):.3f}, {damping_ratio(x):.4f}"
                                                         for x in cells) + " |")
    if result.sample:
        met = sum(p.passed for p in result.sample)
        evaluated = [p for p in result.sample if not p.left_out]
        lines += ["", "## Validation sample (points the design did not see)", "",
                  f"Each point: the continuous loop stable, the loop sampled at {STEP * 1e3:g} ms inside the "
                  f"project's Nyquist margin, and no inter-area mode losing more than {DAMPING_LOSS_TOL} of "
                  f"its open-loop damping ratio. **{met} of {len(evaluated)} evaluated points meet all three**"
                  f" ({len(result.sample) - len(evaluated)} left out).", "",
                  "| point | states | min zeta open | min zeta closed | largest zeta loss | stable | sampled |z| "
                  "| met |", "| --- | --- | --- | --- | --- | --- | --- | --- |"]
        for p in result.sample:
            if p.left_out:
                lines.append(f"| {p.name} | left out: {p.left_out} | | | | | | |")
            else:
                lines.append(f"| {p.name} | {p.states} | {p.open_min_zeta:.4f} | {p.closed_min_zeta:.4f} | "
                             f"{p.worst_loss:+.4f} | {'yes' if p.stable else 'NO'} | {p.sampled_abs:.4f} | "
                             f"{'yes' if p.passed else 'no'} |")
    lines += ["", "## Notes of the stages", ""]
    for s in d.stages:
        for n in s.notes:
            lines.append(f"- {s.device.upper()}: {n}")
    return "\n".join(lines) + "\n"


def sample_json(result: StudyResult) -> list[dict]:
    return [{"name": p.name, "states": p.states, "open_min_zeta": p.open_min_zeta,
             "closed_min_zeta": p.closed_min_zeta, "worst_loss": p.worst_loss, "stable": p.stable,
             "sampled_abs": p.sampled_abs, "sampled_ok": p.sampled_ok, "left_out": p.left_out,
             "passed": p.passed} for p in result.sample]


#: The fault of the study's co-simulation run (not seen by the design or the sample): a 60 ms
#: bolted three-phase fault at bus 54 (the CSC's terminal), then line 54-102 opened.
FAULT_BUS = 54
FAULT_TIME = 1.0
FAULT_DURATION = 0.06
FAULT_LINE = "line_54_102"


def fault_scenario_text(fmu: str, controllers: str, signals: dict, duration: float = 20.0) -> str:
    """The co-simulation scenario (bridge/scenario.py format) of the study's fault, through the nodes."""
    record = sorted(set(signals.values()) | {"G3.delta", "G16.delta", "G31.delta", "G44.delta",
                                             "csc.kc", "svc.B", "cps.phi", "line_54_103.P"})
    t_off = FAULT_TIME + FAULT_DURATION
    return "\n".join([
        "# The NPCC study's fault through the controller nodes; written by `interarea npcc design`.",
        "format: interarea-scenario", "version: 1", "name: npcc_fault",
        f"description: NPCC 140-bus, {FAULT_DURATION * 1e3:g} ms three-phase fault at bus {FAULT_BUS}, "
        f"{FAULT_LINE} opened",
        f"fmu: {fmu}", f"controllers: {controllers}", f"step_size: {STEP}", f"duration: {duration}",
        "mode: lockstep", "devices: [csc, svc, cps]", "events:",
        f"  - {{time: {FAULT_TIME}, action: fault_on, bus: {FAULT_BUS}}}",
        f"  - {{time: {t_off:g}, action: fault_off}}",
        f"  - {{time: {t_off:g}, action: open, line: {FAULT_LINE}}}",
        f"record: [{', '.join(record)}]", ""])


def write_study(result: StudyResult, out_dir: str | Path) -> Path:
    """Write controllers.yaml, report.md, study.json and fault_scenario.yaml; returns the controller file."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = controller_file_dict(result.design, result.op, study_provenance(result))
    cfile = out / "controllers.yaml"
    write_controller_file(cfile, data)
    (out / "report.md").write_text(report_markdown(result))
    doc = {"created": _dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"),
           "signals": result.signals, "seconds": result.seconds,
           "modes_open_pre": [[frequency_hz(x), damping_ratio(x)] for x in result.design.open_modes_pre],
           "modes_closed_pre": [[frequency_hz(x), damping_ratio(x)] for x in result.design.stages[-1].modes_pre],
           "sample": sample_json(result)}
    (out / "study.json").write_text(json.dumps(doc, indent=1, default=float) + "\n")
    (out / "fault_scenario.yaml").write_text(fault_scenario_text("plant.fmu", "controllers.yaml", result.signals))
    return cfile


def build_study_fmu(path: str | Path, case: Case | None = None) -> Path:
    """The plant FMU of the study's operating point (what the fault scenario names)."""
    case = case if case is not None else study_case()
    return build_fmu(solve_power_flow(case), Path(path))
