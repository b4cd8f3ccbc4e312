"""``interarea design`` end to end: operating point -> models -> sequential design -> files.

Writes into the output folder: ``controllers.yaml`` (the file the ROS 2
nodes read), ``report.md`` with its PNG figures, and ``design.json`` (every
table as data). A design is reused instead of recomputed when a previous one
— in the output folder, or the committed one in ``docs/design/`` — carries
the same input hash: the case file, the operating point, the design options,
the plant model's C sources and the design package's own sources.
"""

# control: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import ast
import hashlib
import json
import shutil
from pathlib import Path

import numpy as np
import yaml

import interarea.core
from interarea.core import perturbation
from interarea.core.blas import single_blas_thread
from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio, frequency_hz
from interarea.core.parallel import design_pool
from interarea.core.resources import committed_design_dir
from interarea.core.version import __version__
from interarea.design.grid.powerflow import PowerFlowResult
from interarea.design.linear.plant import (
    PAPER_SIGNALS,
    candidate_signals,
    linear_plant,
    modes_of,
    post_fault_point,
    residue_tables,
)
from interarea.design.procedure.codehash import code_fingerprint
from interarea.design.procedure.report import (
    controller_file_dict,
    input_hash,
    plot_stage_figures,
    report_markdown,
    synthesis_words,
    write_controller_file,
)
from interarea.design.procedure.retune import VALIDATION_ROWS, RetuneOptions, check_point, model_set_rows, retune
from interarea.design.procedure.sequential import DesignOptions, sequential_design
from interarea.design.robustness.delay import design_point_margins
from interarea.design.robustness.evaluate import OperatingPointCache, operating_point_of
from interarea.design.robustness.fault_transient import paper_fault_transient
from interarea.design.synthesis.mixsens import paper_weights
from interarea.plant_fmu.builder import source_hash

#: The committed design (reused by ``make demo`` on a fresh clone when its inputs match).
COMMITTED_DESIGN = committed_design_dir()

#: Sources whose change invalidates a design: the modules of the design package and of the core
#: that the design procedure imports, directly or through each other (their code: comments and
#: docstrings do not count, see codehash).
_DESIGN_ROOT = Path(__file__).resolve().parents[1]
_CORE_ROOT = Path(interarea.core.__file__).resolve().parent
#: Where the design starts: this module.
_DESIGN_ENTRY = Path(__file__).resolve()


def _module_file(name: str, roots: dict[str, Path]) -> Path | None:
    """The source of module ``name`` under one of ``roots`` (package name -> folder), or None."""
    for package, folder in roots.items():
        if name == package or name.startswith(package + "."):
            rel = name[len(package):].lstrip(".").split(".") if name != package else []
            path = folder.joinpath(*rel)
            if path.with_suffix(".py").is_file():
                return path.with_suffix(".py")
            if (path / "__init__.py").is_file():
                return path / "__init__.py"
    return None


def imported_closure(entry: Path, roots: dict[str, Path]) -> set[Path]:
    """Every source under ``roots`` that ``entry`` imports, directly or through each other; ``entry`` too.

    Read from the sources (every ``import``, function-local ones included), not from what
    happens to be loaded, so the answer is the same in every process. A package's
    ``__init__.py`` counts for each module imported from it (Python runs it first). A module
    of the design package that the design does not use -- an importer of other grids, a
    scalable solver the 68-bus design does not call -- must not call the committed design stale;
    one it uses, even from inside a function, must. Imports by name at run time
    (``importlib``) would be missed: the design package has none.
    """
    seen: set[Path] = set()
    todo = [Path(entry).resolve()]
    while todo:
        path = todo.pop()
        if path in seen:
            continue
        seen.add(path)
        for folder in roots.values():       # the packages a module lives in run before it
            if folder in path.parents:
                parent = path.parent
                while parent != folder.parent:
                    init = parent / "__init__.py"
                    if init.is_file() and init not in seen:
                        todo.append(init)
                    parent = parent.parent
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            else:
                continue
            for name in names:
                found = _module_file(name, roots)
                if found is not None and found not in seen:
                    todo.append(found)
    return seen


def design_source_files() -> list[tuple[str, Path]]:
    """(name relative to its package folder's parent, path) of every source the design depends on, sorted."""
    roots = {"interarea.design": _DESIGN_ROOT, "interarea.core": _CORE_ROOT}
    out = []
    for p in imported_closure(_DESIGN_ENTRY, roots):
        folder = _DESIGN_ROOT if _DESIGN_ROOT in p.parents else _CORE_ROOT
        out.append((f"{folder.name}/{p.relative_to(folder).as_posix()}", p))
    return sorted(out)


def _tf_coefficients(w) -> dict:
    """A SISO transfer function as {num, den}: coefficients, highest power of s first."""
    import control as ct

    tf = ct.tf(w)
    return {"num": [float(x) for x in np.atleast_1d(np.squeeze(tf.num[0][0]))],
            "den": [float(x) for x in np.atleast_1d(np.squeeze(tf.den[0][0]))]}


def canonical_targets(targets) -> str:
    """The flow targets as text that does not depend on how they were typed (700 == 700.0)."""
    fields = ("tie_flow_mw", "csc_flow_mw", "cps_flow_mw")
    get = targets.get if isinstance(targets, dict) else (lambda f: getattr(targets, f, None))
    vals = {f: get(f) for f in fields}
    return json.dumps({f: None if v is None else repr(float(v)) for f, v in vals.items()}, sort_keys=True)


def design_input_hash(op: PowerFlowResult, options: DesignOptions) -> str:
    """Hash of the design's *inputs*: the same on every machine for the same inputs.

    Only what the user and the sources decide goes in: the case file, its
    modifications, the flow targets (as numbers, not as typed), the design
    options, the model's C sources and the code of the design package and the
    core (:func:`interarea.design.procedure.codehash.code_fingerprint`). Nothing
    computed goes in (a dispatch factor, a compiler's version): a value that
    differs in its last bits on another machine would call the committed
    design stale there.
    """

    src = hashlib.sha256()
    for name, path in design_source_files():
        src.update(name.encode() + b"\0" + code_fingerprint(path) + b"\0")
    inputs = {
        "case_sha256": op.case.sha256, "case_notes": op.case.notes, "targets": canonical_targets(op.targets),
        "options": json.dumps(options.to_json(), sort_keys=True),
        "plant_sources": source_hash(), "design_sources": src.hexdigest(),
    }
    if perturbation.current():
        # a perturbed design (the reproducibility check's) is never taken for the real one
        inputs["perturbation"] = json.dumps(perturbation.current(), sort_keys=True)
    return input_hash(inputs)


def _reusable(folder: Path, digest: str) -> bool:
    f = folder / "controllers.yaml"
    if not f.is_file():
        return False
    try:
        doc = yaml.safe_load(f.read_text())
    except yaml.YAMLError:
        return False
    return isinstance(doc, dict) and (doc.get("provenance") or {}).get("input_hash") == digest


def choose_signals(how: str, op: PowerFlowResult, lin_candidates=None) -> dict[str, str]:
    """Feedback signals: ``paper`` (the paper's choice) or ``residues`` (the residue rule)."""
    if how == "paper":
        return dict(PAPER_SIGNALS)
    if how == "residues":
        cands, lin = lin_candidates
        tables = residue_tables(lin, modes_of(lin, op.case), cands)
        return {dev: tab.best for dev, tab in tables.items()}
    raise UserError(f"--signals {how!r}: use 'paper' or 'residues'")


def run_design(op: PowerFlowResult, options: DesignOptions, out_dir: Path, *, signals: str = "paper",
               force: bool = False, progress=None) -> tuple[Path, bool]:
    """Design the controllers (or reuse a matching design) and write the outputs.

    Returns
    -------
    (controller file path, reused)
    """
    say = progress or (lambda m: None)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cands = candidate_signals(op.case)
    outputs = sorted({n for names in cands.values() for n in names} | set(PAPER_SIGNALS.values()))
    say("linearizing the plant FMU pre-fault")
    pre = linear_plant(op, outputs)
    options.signals = choose_signals(signals, op, (cands, pre))
    digest = design_input_hash(op, options)
    if not force:
        for folder in (out_dir, COMMITTED_DESIGN):
            if _reusable(folder, digest):
                if folder != out_dir:
                    for f in folder.iterdir():
                        if f.suffix in (".yaml", ".md", ".png", ".json"):
                            shutil.copy2(f, out_dir / f.name)
                say(f"reusing the design in {folder} (same input hash {digest[:12]})")
                return out_dir / "controllers.yaml", True
    say("linearizing the plant FMU post-fault (circuit 1-2:1 out)")
    post = linear_plant(post_fault_point(op), outputs)
    tables = residue_tables(pre, modes_of(pre, op.case), cands)
    # One BLAS thread: faster for these small dense problems on a shared machine, and the
    # design's path (which W2 scale and reduction pass the checks) depends on rounding
    # (docs/design.md, decision D8). One pool (a Dask cluster unless INTERAREA_DESIGN_WORKERS=1)
    # for the whole run: its widest step is a stage's W2 scales.
    with single_blas_thread(), design_pool(widest=len(options.effort_scales)) as pool:
        result = sequential_design(pre, post, op.case, options, progress=say, pool=pool)
        rt = run_retune(result, op, progress=say, pool=pool) if options.retune else None

    W1, W2 = paper_weights(options.weight_scale)
    provenance = {
        "method": f"interarea sequential decentralized {synthesis_words(options)[0]} mixed-sensitivity "
                  "H-infinity design (Chaudhuri et al. 2003, with an input-disturbance channel)",
        "input_hash": digest, "case_sha256": op.case.sha256, "plant_source_hash": source_hash(),
        "operating_point": {"nets_to_nyps_mw": round(op.nets_to_nyps_mw, 3),
                            "dispatch_scale": op.dispatch_scale, "notes": op.case.notes},
        "options": options.to_json(),
        "weights": {name: _tf_coefficients(w) for name, w in (("W1", W1), ("W2", W2))},
        "gamma": {s.device: s.hinf_norm for s in result.stages},
        "orders": {s.device: {"plant": s.plant_order, "lmi_controller": s.controller_order_lmi,
                              "controller": s.controller_order} for s in result.stages},
        "gains": {s.device: s.gain for s in result.stages},
        "retune": None if rt is None else {
            "options": rt.options.to_json(), "parameters": rt.parameters, "objective": [rt.objective_start,
                                                                                        rt.objective_end],
            "objective_full_models": rt.objective_end_full,
            "evaluations": rt.evaluations, "converged": rt.converged,
            "model_set": [p.name for p in rt.points if p.in_model_set]},
        "project_version": __version__,
    }
    if perturbation.current():
        provenance["perturbation"] = perturbation.current()
    # Plain Python types only (numpy scalars do not serialize to YAML).
    provenance = json.loads(json.dumps(provenance, default=float))
    data = controller_file_dict(result, op, provenance, rt)
    cfile = out_dir / "controllers.yaml"
    write_controller_file(cfile, data)
    say("delay margins of the sampled loops")
    with single_blas_thread():
        final = rt.controllers if rt is not None else result.controllers()
        margins = design_point_margins({"pre-fault": pre, "post-fault": post}, op.case, final, options.step_size)
    say("drawing the figures")
    figs = plot_stage_figures(result, out_dir, pre)
    (out_dir / "report.md").write_text(report_markdown(result, op, tables, figs, provenance, out_dir, rt,
                                                       margins))
    doc = design_json(result, rt)
    doc["delay_margins"] = [{k: v for k, v in m.items() if k != "text"} for m in margins]
    (out_dir / "design.json").write_text(json.dumps(doc, indent=1) + "\n")
    return cfile, False


def run_retune(result, op: PowerFlowResult, progress=None, pool=None):
    """The multi-model retuning of the sequential design's controllers (:mod:`.retune`).

    Linearizes the model set (the distinct operating points of Tables V-VII)
    and the validation set, retunes (on ``pool``, :func:`~.retune.retune`), and checks every point.

    Returns
    -------
    RetuneResult
        With ``points`` filled: the model set, then the validation set.
    """

    say = progress or (lambda m: None)
    o = RetuneOptions(step_size=result.options.step_size)
    signals = sorted({sig for sig, _ in result.controllers().values()})
    cache = OperatingPointCache()

    def linearized(rows):
        out = []
        for row in rows:
            say(f"retuning: linearizing {row.describe()}")
            op_r = operating_point_of(row, cache)
            out.append((row.scenario, linear_plant(op_r, signals), op_r.case))
        return out

    models = linearized(model_set_rows())

    fault = paper_fault_transient(op, signals, progress=say)
    rt = retune(result.controllers(), [(n, lin) for n, lin, _ in models], o, progress=say, transients=[fault],
                pool=pool)
    for tr, pk in rt.transients:
        say(f"retuning: {tr.name}: linear response "
            + ", ".join(f"{k} [{lo:.3g}, {hi:.3g}] (limits [{tr.output_limits[k][0]:.3g}, "
                        f"{tr.output_limits[k][1]:.3g}])" for k, (lo, hi) in pk.outputs.items())
            + "; peak |u| " + ", ".join(f"{d} {u:.3g}/{tr.command_limits[d]:.3g}" for d, u in pk.commands.items()))
    validation = linearized(VALIDATION_ROWS)
    rt.points = ([check_point(n, lin, case, rt.controllers, True, o) for n, lin, case in models]
                 + [check_point(n, lin, case, rt.controllers, False, o) for n, lin, case in validation])
    for p in rt.points:
        z = [m[1] for m in p.modes]
        say(f"retuning: {p.name}{'' if p.in_model_set else ' (validation)'}: "
            f"{'stable' if p.stable else 'UNSTABLE'}, sampled {'ok' if p.sampled.within_margin else 'NOT ok'}, "
            "inter-area zeta "
            + ", ".join(f"{damping_ratio(x):.3f}" for x in z))
    return rt


def design_json(result, rt=None) -> dict:
    """Every table of the design as data (``rt``: the retuning, if any)."""
    def modes(ms):
        return [{"freq_hz": frequency_hz(m), "damping_ratio": damping_ratio(m),
                 "real": m.real, "imag": m.imag} for m in ms]

    retune = None if rt is None else {
        "parameters": rt.parameters, "objective_start": rt.objective_start, "objective_end": rt.objective_end,
        "objective_end_full_models": rt.objective_end_full,
        "evaluations": rt.evaluations, "converged": rt.converged, "message": rt.message,
        "seconds": rt.seconds, "options": rt.options.to_json(),
        "points": [{"scenario": p.name, "in_model_set": p.in_model_set, "stable": p.stable,
                    "max_real_part": p.max_real, "sampled_max_abs_z": p.sampled.max_abs,
                    "sampled_max_abs_z_above_quarter_rate": p.sampled.fast_abs,
                    "lowest_band_damping_ratio": p.lowest_band_zeta,
                    "open_loop_modes": modes([m[0] for m in p.modes]),
                    "modes": modes([m[1] for m in p.modes])} for p in rt.points],
        "fault_transients": [{"name": tr.name, "outputs": pk.outputs, "output_limits": tr.output_limits,
                              "peak_commands": pk.commands, "command_limits": tr.command_limits}
                             for tr, pk in rt.transients]}
    return {
        "open_loop": {"pre_fault": modes(result.open_modes_pre), "post_fault": modes(result.open_modes_post),
                      "descriptions": result.mode_descriptions},
        "stages": [{"device": s.device, "signal": s.signal, "target_mode": s.target_mode,
                    "gamma": s.gamma_opt, "hinf_norm": s.hinf_norm, "unit_norm_scale": s.unit_norm_scale,
                    "plant_order": s.plant_order, "plant_band_error": s.plant_band_error,
                    "controller_order_lmi": s.controller_order_lmi, "controller_order": s.controller_order,
                    "gain": s.gain, "effort_scale": s.effort_scale, "target_damping": s.target_damping,
                    "damping_reached": s.damping_reached,
                    "pre_fault": modes(s.modes_pre), "post_fault": modes(s.modes_post), "notes": s.notes}
                   for s in result.stages],
        "retune": retune,
        "seconds": result.seconds,
    }
