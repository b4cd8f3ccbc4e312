"""Is the design reproducible? The same design again under perturbations of its numerics (issue 14).

``interarea design --check-reproducible`` runs, after the design itself, the
same ``interarea design --force`` once per perturbation of
:data:`PERTURBATIONS`, each in a child process whose environment carries it
(:mod:`interarea.core.perturbation`): two BLAS threads instead of one, every
scheduled generation and load times 1 ± 1e-9, the conic solver's tolerances
×10 and ÷10. A result that changes under these is decided by rounding, not by
the problem.

Each design, the unperturbed one included, is judged in this (unperturbed)
process on what the issue asks of the product:

* the robustness sweep's linear space (:func:`linear_validation`), its
  criteria L1–L4 counted per set of the design/validation split
  (:func:`interarea.sweep.report.summarize`);
* the paper's Tables V–VII (:func:`interarea.design.robustness.evaluate.evaluate`).

and compared with the unperturbed design (:func:`compare_designs`): its
discrete choices (signals, W2 scale, orders) must be equal, its controllers'
frequency responses over 0.1–2 Hz within :data:`RESPONSE_RTOL`, and every
criterion's count equal. The fault sweep is not rerun: it judges the same
controllers, and it costs ten times as much.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from interarea.core.errors import UserError
from interarea.core.perturbation import ENV

#: Largest relative difference of two controllers' frequency responses over 0.1-2 Hz that still
#: counts as the same controller. The retuning stops at a relative parameter step of 1e-3
#: (``RetuneOptions.xtol``): two runs that end in the same minimum differ by about that much.
RESPONSE_RTOL = 1e-2
#: Band of the response comparison, Hz (the band whose modes the criteria judge).
RESPONSE_BAND_HZ = (0.1, 2.0)
#: Criteria the issue asks of every design, and on which sets of the split.
REQUIRED = (("L1", ("validation",)), ("L2", ("validation",)), ("L3", ("validation",)),
            ("L4", ("design", "validation")))


@dataclass(frozen=True)
class Perturbation:
    """One perturbed re-run: its name (a folder name), what it perturbs, and in words."""

    name: str
    settings: dict
    text: str


#: The perturbations of the issue, in the order they run.
PERTURBATIONS: tuple[Perturbation, ...] = (
    Perturbation("blas-2", {"blas_threads": 2}, "two OpenBLAS threads instead of one"),
    Perturbation("dispatch+1e-9", {"dispatch_relative": 1e-9}, "every scheduled generation and load × (1 + 1e-9)"),
    Perturbation("dispatch-1e-9", {"dispatch_relative": -1e-9}, "every scheduled generation and load × (1 − 1e-9)"),
    Perturbation("solver-tol-x10", {"solver_tol_scale": 10.0}, "the conic solver's tolerances × 10"),
    Perturbation("solver-tol-div10", {"solver_tol_scale": 0.1}, "the conic solver's tolerances ÷ 10"),
)


def linear_validation(controller_path: Path, *, progress: bool = False) -> dict:
    """The controllers over the robustness sweep's default linear space (no faults): the sweep document.

    The sweep runs on a local Dask cluster with its per-point cache (docs/robustness.md).
    """
    from interarea.controllers.spec import load_controller_file
    from interarea.sweep.engine import SweepConfig, default_cache_dir, run_sweep
    from interarea.sweep.points import DEFAULT_SAMPLE, DEFAULT_SEED, default_points

    return run_sweep(SweepConfig(controllers=load_controller_file(controller_path), points=default_points(),
                                 ros_sample=0, options={"points_file": None, "faults_file": None,
                                                        "sample": DEFAULT_SAMPLE, "seed": DEFAULT_SEED},
                                 cache_dir=default_cache_dir(), progress=progress))


def require_effective(perturbation: Perturbation) -> None:
    """UserError when ``perturbation`` could not act in this installation: a thread count for
    OpenBLAS where no OpenBLAS is loaded would leave the child unperturbed, and the check would
    report a reproduction it never tested."""
    from interarea.core.blas import _openblas_libs

    if "blas_threads" in perturbation.settings and not _openblas_libs():
        raise UserError(f"perturbation {perturbation.name}: no OpenBLAS in this installation, so its thread "
                        "count cannot be changed; the reproducibility check would not be perturbed")


def design_in_child(perturbation: Perturbation, design_args: list[str], out_dir: Path, say) -> Path:
    """``interarea design --force --no-validation`` under ``perturbation`` in a child process.

    Its output (progress included) goes to ``out_dir/design.log``; a failure is raised with the
    log's last lines.

    Returns
    -------
    Path
        The child's controller file.
    """
    require_effective(perturbation)
    out_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ)
    env[ENV] = json.dumps(perturbation.settings, sort_keys=True)
    cmd = [sys.executable, "-m", "interarea", "design", *design_args, "--out-dir", str(out_dir), "--force",
           "--no-validation"]
    log = out_dir / "design.log"
    t0 = time.perf_counter()
    with log.open("w", encoding="utf-8") as fh:
        rc = subprocess.run(cmd, env=env, stdout=fh, stderr=subprocess.STDOUT, check=False).returncode
    if rc != 0:
        tail = "\n".join(log.read_text(encoding="utf-8").splitlines()[-15:])
        raise UserError(f"the design under perturbation {perturbation.name} failed (exit {rc}); "
                        f"the end of {log}:\n{tail}")
    say(f"reproducibility: {perturbation.name}: designed in {time.perf_counter() - t0:.0f} s")
    return out_dir / "controllers.yaml"


def judge(controller_path: Path, say, sweep_doc: dict | None = None) -> dict:
    """The issue's criteria for one controller file.

    Parameters
    ----------
    controller_path : Path
    say : callable
        Progress in words.
    sweep_doc : dict, optional
        The linear sweep's document if it was already run for this file (:func:`linear_validation`).

    Returns
    -------
    dict
        ``criteria``: per criterion of :data:`REQUIRED` and per set, ``meets``/``applies``/``share``;
        ``required_met`` (every criterion of :data:`REQUIRED` on its sets: L1 at its goal share,
        the others on every point); ``paper_rows``: ``meets`` of ``rows``; ``lowest_zeta_1_3``
        over the validation set's evaluated points.
    """
    from interarea.controllers.spec import load_controller_file
    from interarea.design.robustness.evaluate import evaluate
    from interarea.sweep.report import least_damped_1_3, summarize

    doc = sweep_doc if sweep_doc is not None else linear_validation(controller_path)
    summary = summarize(doc)
    by_id = {c["id"]: c for c in summary["criteria"]}
    criteria, met = {}, True
    for cid, sets in REQUIRED:
        c = by_id[cid]
        criteria[cid] = {}
        for name in sets:
            row = c["by_set"][name]
            goal = c["goal"] if c["goal"] is not None else 1.0
            ok = row["applies"] == 0 or (row["share"] is not None and row["share"] >= goal)
            criteria[cid][name] = {"meets": row["meets"], "applies": row["applies"], "share": row["share"],
                                   "goal": goal, "goal_met": ok}
            met = met and ok
    ev = evaluate(load_controller_file(controller_path))
    rows = {"meets": sum(r.passed() for r in ev.rows), "rows": len(ev.rows)}
    worst = [least_damped_1_3(p) for p in doc["points"] if p.get("set") == "validation" and p["class"] == "evaluated"]
    zetas = [w[1] for w in worst if w is not None]
    out = {"criteria": criteria, "required_met": met and rows["meets"] == rows["rows"], "paper_rows": rows,
           "lowest_zeta_1_3": min(zetas) if zetas else None}
    say(f"reproducibility: judged {controller_path}: paper rows {rows['meets']} of {rows['rows']}, "
        + ", ".join(f"{cid} {r[s]['meets']}/{r[s]['applies']} ({s})" for cid, r in criteria.items() for s in r))
    return out


def discrete_choices(doc: dict) -> dict:
    """Per device: its signal, W2 scale and orders (plant, H-infinity controller, controller), from a
    design's ``design.json`` document."""
    return {s["device"]: {"signal": s["signal"], "w2_scale": s.get("effort_scale"), "plant_order": s["plant_order"],
                          "lmi_controller_order": s["controller_order_lmi"], "controller_order": s["controller_order"]}
            for s in doc["stages"]}


def response_difference(path_a: Path, path_b: Path, n: int = 200) -> dict:
    """Per device: max over 0.1-2 Hz of |K_b(jw) - K_a(jw)| / |K_a(jw)| of two controller files.

    The frequency response, not the matrices: two equal controllers can be written in different
    state coordinates.
    """
    from interarea.controllers.spec import load_controller_file

    fa, fb = load_controller_file(path_a), load_controller_file(path_b)
    w = 2 * np.pi * np.geomspace(*RESPONSE_BAND_HZ, n)
    out = {}
    for dev in fa.controllers:
        if dev not in fb.controllers:
            out[dev] = None
            continue
        ka, kb = (_response(f.spec(dev), w) for f in (fa, fb))
        out[dev] = float(np.max(np.abs(kb - ka) / np.maximum(np.abs(ka), 1e-300)))
    return out


def _response(spec, w: np.ndarray) -> np.ndarray:
    """SISO frequency response at each w (rad/s), by python-control."""
    import control as ct

    sys = ct.ss(*(np.atleast_2d(np.asarray(m, dtype=float)) for m in (spec.A, spec.B, spec.C, spec.D)))
    return np.asarray(sys(1j * w)).reshape(-1)


def compare_designs(base: dict, other: dict) -> dict:
    """How a perturbed design's outcome differs from the unperturbed one's.

    Parameters
    ----------
    base, other : dict
        Each with ``choices`` (:func:`discrete_choices`), ``judgement`` (:func:`judge`); ``other``
        also with ``response_difference`` (:func:`response_difference` against the base).

    Returns
    -------
    dict
        ``choices_equal``, ``choices_differing`` (device -> choice -> [base, other]),
        ``responses_within`` (every device within :data:`RESPONSE_RTOL`), ``counts_equal`` (every
        criterion's count and the paper rows equal) and ``reproduced`` (all three).
    """
    differing = {}
    for dev, ch in base["choices"].items():
        och = other["choices"].get(dev, {})
        diff = {k: [v, och.get(k)] for k, v in ch.items() if och.get(k) != v}
        if diff:
            differing[dev] = diff
    resp = other.get("response_difference") or {}
    within = bool(resp) and all(v is not None and v <= RESPONSE_RTOL for v in resp.values())
    jb, jo = base["judgement"], other["judgement"]
    counts_equal = jb["paper_rows"] == jo["paper_rows"] and all(
        jb["criteria"][cid][s]["meets"] == jo["criteria"][cid][s]["meets"]
        and jb["criteria"][cid][s]["applies"] == jo["criteria"][cid][s]["applies"]
        for cid in jb["criteria"] for s in jb["criteria"][cid])
    return {"choices_equal": not differing, "choices_differing": differing, "responses_within": within,
            "counts_equal": counts_equal, "reproduced": not differing and within and counts_equal}


def check_reproducible(base_dir: Path, design_args: list[str], out_dir: Path, say, *,
                       base_sweep: dict | None = None,
                       perturbations: tuple[Perturbation, ...] = PERTURBATIONS) -> dict:
    """Design again under each perturbation, judge every design, compare each with the base.

    Parameters
    ----------
    base_dir : Path
        The unperturbed design's folder (``controllers.yaml``, ``design.json``).
    design_args : list of str
        The design's own options (operating point, orders, ...), passed to each child unchanged.
    out_dir : Path
        Each perturbed design goes to ``out_dir/<perturbation name>/``.
    say : callable
        Progress in words.
    base_sweep : dict, optional
        The base design's linear sweep document, if already run.

    Returns
    -------
    dict
        :func:`assemble`'s document.
    """
    for i, p in enumerate(perturbations, 1):
        say(f"reproducibility: {i} of {len(perturbations)}: {p.name} ({p.text})")
        design_in_child(p, design_args, Path(out_dir) / p.name, say)
    return assemble(base_dir, out_dir, say, base_sweep=base_sweep, perturbations=perturbations)


def _record(folder: Path) -> dict:
    """What a design folder says of its stages: the discrete choices and each stage's gamma, and the
    SHA-256 of its controller file (what was judged)."""
    import hashlib

    doc = json.loads((Path(folder) / "design.json").read_text(encoding="utf-8"))
    sha = hashlib.sha256((Path(folder) / "controllers.yaml").read_bytes()).hexdigest()
    return {"controllers_sha256": sha, "choices": discrete_choices(doc),
            "gammas": {s["device"]: s["gamma"] for s in doc["stages"]},
            "retune_objective": (doc.get("retune") or {}).get("objective_end")}


def assemble(base_dir: Path, out_dir: Path, say, *, base_sweep: dict | None = None,
             perturbations: tuple[Perturbation, ...] = PERTURBATIONS) -> dict:
    """Judge the base design and the perturbed designs already in ``out_dir/<name>/``, and compare them.

    Returns
    -------
    dict
        JSON-ready: ``base`` and ``runs`` (each: ``name``, ``settings``, ``text``,
        ``controllers_sha256``, ``choices``, ``gammas`` (each stage's smallest feasible gamma of
        the bisection), ``retune_objective`` (J at the end of the retuning; None without one), ``judgement``,
        ``response_difference``, ``comparison``), ``response_rtol``, ``all_reproduced`` and
        ``all_required_met`` (every design, the base included, meets every required criterion).
    """
    base_dir, out_dir = Path(base_dir), Path(out_dir)
    base_cfile = base_dir / "controllers.yaml"
    base = {**_record(base_dir), "judgement": judge(base_cfile, say, base_sweep)}
    runs = []
    for p in perturbations:
        folder = out_dir / p.name
        cfile = folder / "controllers.yaml"
        run = {"name": p.name, "settings": p.settings, "text": p.text, "folder": str(folder), **_record(folder),
               "judgement": judge(cfile, say), "response_difference": response_difference(base_cfile, cfile)}
        run["comparison"] = compare_designs(base, run)
        runs.append(run)
    return {"base": base, "runs": runs, "response_rtol": RESPONSE_RTOL,
            "all_reproduced": all(r["comparison"]["reproduced"] for r in runs),
            "all_required_met": base["judgement"]["required_met"]
            and all(r["judgement"]["required_met"] for r in runs)}


def _criteria_cell(j: dict) -> str:
    return ", ".join(f"{cid} {r[s]['meets']}/{r[s]['applies']}" + ("" if len(r) == 1 else f" ({s[0]})")
                     for cid, r in j["criteria"].items() for s in r)


def _j(rec: dict) -> str:
    j = rec.get("retune_objective")
    return "—" if j is None else f"{j:.3g}"


def _gammas(rec: dict) -> str:
    return ", ".join(f"{g:.5g}" for g in (rec.get("gammas") or {}).values()) or "—"


def markdown(doc: dict) -> str:
    """The report section of :func:`check_reproducible`'s document."""
    lines = ["## Reproducibility: the design again under five perturbations", "",
             "`interarea design --check-reproducible` designed the controllers again under each perturbation "
             "below, each in its own process, and judged every design on the validation set of the robustness "
             "sweep's linear space (L1–L3; L4 on the design set (d) and validation set (v) alike) and the paper's "
             "Tables V–VII. *Same choices*: the signals, W2 scales and orders equal to the unperturbed design's; "
             "*J retuned*: the retuning's objective at its end (0 when every target is met); "
             f"*response*: the largest relative difference of each controller's frequency response from the "
             f"unperturbed one over 0.1–2 Hz (the same controller within {doc['response_rtol']:g}).", "",
             "| design | perturbation | γ of the bisection (CSC, SVC, CPS) | same choices | J retuned | response "
             "difference (CSC, SVC, CPS) | criteria (validation set) | Tables V–VII | every criterion met | "
             "reproduced |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    b = doc["base"]["judgement"]
    lines.append(f"| unperturbed | — | {_gammas(doc['base'])} | — | {_j(doc['base'])} | — | {_criteria_cell(b)} | "
                 f"{b['paper_rows']['meets']} of {b['paper_rows']['rows']} | {'yes' if b['required_met'] else 'no'} "
                 "| — |")
    for r in doc["runs"]:
        c, j = r["comparison"], r["judgement"]
        same = "yes" if c["choices_equal"] else "no: " + "; ".join(
            f"{dev} {k} {v[0]} → {v[1]}" for dev, d in c["choices_differing"].items() for k, v in d.items())
        resp = ", ".join("—" if v is None else f"{v:.1e}" for v in r["response_difference"].values())
        lines.append(f"| {r['name']} | {r['text']} | {_gammas(r)} | {same} | {_j(r)} | {resp} | {_criteria_cell(j)} | "
                     f"{j['paper_rows']['meets']} of {j['paper_rows']['rows']} | "
                     f"{'yes' if j['required_met'] else 'no'} | {'yes' if c['reproduced'] else 'no'} |")
    lines += ["", f"Reproduced under every perturbation: **{'yes' if doc['all_reproduced'] else 'no'}**. "
              f"Every design meets every criterion: **{'yes' if doc['all_required_met'] else 'no'}**."]
    return "\n".join(lines) + "\n"
