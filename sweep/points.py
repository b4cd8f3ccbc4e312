"""The linear space of the robustness sweep: operating points, and each one classified.

A *point* is a plain dict (JSON-ready, picklable: it travels to the Dask
workers and into the cache key)::

    {"name": "outage 8-9", "kind": "outage", "tie_flow_mw": 700.0,
     "load_model": None, "motor": False, "outages": ["8-9"]}

``kind`` is ``base``, ``outage``, ``loading``, ``load_model``, ``motor``,
``sample`` or ``user``; ``outages`` are named as ``interarea powerflow
--outage`` takes them (``"8-9"`` every circuit between the buses, ``"1-2:1"``
one circuit). A point is solved as
:class:`~interarea.design.grid.opspec.OperatingPointSpec` names it: the load
model, the motor and the outages applied to the case, then the power flow
with the NETS->NYPS interchange as its target -- an outage point is the
network with that branch out *dispatched* to the interchange (the planning
view of N-1), not the post-fault state of the paper's Table VII.

:func:`default_points` is the space an engineer checks (every single-branch
outage, each circuit of a double circuit on its own, the ties included, at
the 700 MW dispatch; 100-1000 MW; every load model of the case and the
induction motor; a seeded random sample of combinations).
:func:`load_points_file` reads a user's list. :func:`evaluate_point` runs one
point and classifies it:

* ``no_power_flow``: the network islands (found before any solution), or the
  power flow fails; ``reason`` is the diagnosis in words
  (:mod:`interarea.design.grid.pfdiagnosis`: a bus left without a feasible
  supply, voltage collapse with the weakest buses, a dispatch out of reach);
* ``open_loop_unstable``: the plant alone has an eigenvalue with a positive
  real part (the common-speed zero left out); ``unstable`` gives it and the
  five states that take part most (participation factors,
  :mod:`interarea.design.linear.modal`). The loop is still closed: whether the
  controllers make it worse is a criterion;
* ``evaluated``: the closed loop as ``interarea evaluate`` computes it
  (:mod:`interarea.design.robustness.evaluate`: the inter-area modes numbered
  by open-loop frequency and followed into the closed loop by continuation,
  stability continuous and sampled at the co-simulation step), and every
  other mode of 0.1-2 Hz followed the same way.

A point's own trouble is classified, never raised. Everything after a solved
power flow is expected to work at every point, so a failure there (the FMU or
the linearization refusing, a controller signal the plant lacks) is raised:
a bug or a bad controller file, not a property of the point.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from interarea.controllers.spec import parse_controller_text
from interarea.core.blas import single_blas_thread
from interarea.core.errors import ConvergenceError, UserError
from interarea.core.lti import damping_ratio, frequency_hz
from interarea.design.grid.case import LOAD_MODELS, Case, load_case
from interarea.design.grid.network import check_connected
from interarea.design.grid.opspec import OperatingPointSpec
from interarea.design.linear.plant import linear_plant, modes_of
from interarea.design.robustness.delay import delay_steps, follow_delay
from interarea.design.robustness.evaluate import (
    BAND_HZ,
    EXTRA_OUTPUTS,
    SAMPLED_STEP,
    closed_loop_modes,
    loop_controllers,
    sampled_check,
)
from interarea.sweep.userfile import read_yaml_list

#: The dispatch of the outage, load-model and motor points: NETS->NYPS, MW (the paper's base case).
BASE_TIE_FLOW_MW = 700.0
#: The loadings of the space, MW: 100 to 1000 in 100 MW steps.
DEFAULT_LOADINGS = tuple(float(mw) for mw in range(100, 1001, 100))
#: The load models of the space (every one of the case's :data:`~interarea.design.grid.case.LOAD_MODELS`).
DEFAULT_LOAD_MODELS = ("ci", "cc", "cp", "pst")
#: Random combinations (outage x loading x load model) of the default space, and the seed that draws them.
DEFAULT_SAMPLE = 20
DEFAULT_SEED = 1
#: States named for an unstable open-loop eigenvalue (largest participation first).
UNSTABLE_STATES_SHOWN = 5
#: Keys of a point (the JSON and the ``--points`` file).
POINT_KEYS = ("name", "kind", "tie_flow_mw", "load_model", "motor", "outages")
#: Keys a ``--points`` file entry may have (``name`` and ``tie_flow_mw`` required).
USER_POINT_KEYS = ("name", "tie_flow_mw", "load_model", "motor", "outages")
#: The classes of a point result.
CLASSES = ("no_power_flow", "open_loop_unstable", "evaluated")


def make_point(name: str, kind: str, tie_flow_mw: float, *, load_model: str | None = None,
               motor: bool = False, outages=()) -> dict:
    """A point dict (the keys of :data:`POINT_KEYS`)."""
    return {"name": str(name), "kind": kind, "tie_flow_mw": float(tie_flow_mw),
            "load_model": load_model or None, "motor": bool(motor), "outages": [str(o) for o in outages]}


def point_spec(point: dict) -> OperatingPointSpec:
    """The :class:`~interarea.design.grid.opspec.OperatingPointSpec` a point names."""
    return OperatingPointSpec(tie_flow_mw=point["tie_flow_mw"], outages=tuple(point["outages"]),
                              load_model=point["load_model"], motor=point["motor"])


def single_outages(case: Case) -> list[str]:
    """Every in-service circuit of the case as an outage name, in the case's branch order.

    A circuit of a double circuit is named on its own (``"1-2:1"``, ``"1-2:2"``), so each
    outage takes exactly one circuit out; the ties are branches like any other.
    """
    return [br.label for br in case.branches if br.in_service]


def keeps_connected(case: Case, outage: str) -> bool:
    """True when the network without ``outage`` (``"8-9"``, ``"1-2:1"``) is still one island."""
    try:
        check_connected(case.with_outages([outage]))
    except UserError:
        return False
    return True


def _same_loads(case: Case, load_model: str) -> bool:
    """True when every load of ``case`` already is ``load_model`` (the point would repeat the base)."""
    return case.load_mix(load_model) == case.load_mix()


def default_points(case: Case | None = None, *, loadings=DEFAULT_LOADINGS, load_models=DEFAULT_LOAD_MODELS,
                   sample: int = DEFAULT_SAMPLE, seed: int = DEFAULT_SEED, outages=None,
                   motor: bool = True) -> list[dict]:
    """The default linear space, in a fixed order.

    Parameters
    ----------
    case : Case, optional
        Default: the shipped case.
    loadings : sequence of float
        NETS->NYPS interchanges, MW; :data:`BASE_TIE_FLOW_MW` among them is the base point.
    load_models : sequence of str
        Names of :data:`~interarea.design.grid.case.LOAD_MODELS`, each a point at the base dispatch.
    sample : int
        Random combinations outage x loading x load model (drawn without repetition among the
        outages that keep the network connected, leaving out those equal to a point above).
    seed : int
        Seed of the sample (:func:`numpy.random.default_rng`).
    outages : sequence of str, optional
        The outages (default :func:`single_outages`: every circuit of the case).
    motor : bool
        Include the induction-motor point (the case's motor, at its bus).

    Returns
    -------
    list of dict
        The base point, the outages, the other loadings, the load models, the motor, the sample.

    Raises
    ------
    UserError
        An unknown load model, a negative sample, a sample larger than the combinations.
    """
    case = case if case is not None else load_case()
    unknown = [m for m in load_models if m not in LOAD_MODELS]
    if unknown:
        raise UserError(f"load model {unknown[0]!r} is not one of {', '.join(LOAD_MODELS)}")
    if sample < 0:
        raise UserError(f"--sample {sample}: must not be negative")
    outages = list(single_outages(case) if outages is None else outages)
    base = BASE_TIE_FLOW_MW
    points = [make_point(f"{base:g} MW", "base", base)]
    points += [make_point(f"outage {o}", "outage", base, outages=[o]) for o in outages]
    points += [make_point(f"{mw:g} MW", "loading", mw) for mw in loadings if float(mw) != base]
    points += [make_point(f"loads {m.upper()}", "load_model", base, load_model=m) for m in load_models]
    if motor:
        points.append(make_point(f"motor at bus {case.motor.bus}", "motor", base, motor=True))
    if sample:
        points += _sample_points(case, outages, loadings, load_models, sample, seed)
    return points


def _sample_points(case: Case, outages, loadings, load_models, sample: int, seed: int) -> list[dict]:
    connected = [o for o in outages if keeps_connected(case, o)]
    # A combination at the base dispatch with the case's own loads is just an outage point.
    combos = [(o, float(mw), m) for o in connected for mw in loadings for m in load_models
              if not (float(mw) == BASE_TIE_FLOW_MW and _same_loads(case, m))]
    if sample > len(combos):
        raise UserError(f"--sample {sample}: the space has only {len(combos)} combinations")
    rng = np.random.default_rng(seed)
    picks = rng.choice(len(combos), size=sample, replace=False)
    out = []
    for i, k in enumerate(picks):
        o, mw, m = combos[int(k)]
        out.append(make_point(f"sample {i + 1}: outage {o}, {mw:g} MW, loads {m.upper()}", "sample", mw,
                              load_model=m, outages=[o]))
    return out


def load_points_file(path: str | Path, case: Case | None = None) -> list[dict]:
    """A user's points: a YAML list, each entry with ``name``, ``tie_flow_mw`` and optionally
    ``load_model`` (default none: the case's loads), ``motor`` (false) and ``outages`` ([]).

    Parameters
    ----------
    path : str or Path
    case : Case, optional
        For checking the outages (default: the shipped case).

    Returns
    -------
    list of dict
        The points, in the file's order, of kind ``user``.

    Raises
    ------
    UserError
        An unreadable file, and one line naming the entry for any bad entry: not a mapping, an
        unknown or missing key, a duplicate name, a non-finite flow, an unknown load model, an
        outage that names no branch of the case.
    """
    path = Path(path)
    doc = read_yaml_list(path, f"--points {path}", f"points (each with {', '.join(USER_POINT_KEYS)})")
    case = case if case is not None else load_case()
    points, names = [], set()
    for k, entry in enumerate(doc):
        where = f"--points {path}: entry {k + 1}"
        if not isinstance(entry, dict):
            raise UserError(f"{where}: expected a mapping with {', '.join(USER_POINT_KEYS)}")
        if "name" in entry:
            where += f" ({entry['name']!r})"
        unknown = sorted(set(map(str, entry)) - set(USER_POINT_KEYS))
        if unknown:
            raise UserError(f"{where}: unknown key {unknown[0]!r} (expected {', '.join(USER_POINT_KEYS)})")
        for key in ("name", "tie_flow_mw"):
            if entry.get(key) is None:
                raise UserError(f"{where}: missing {key!r}")
        name = str(entry["name"])
        if name in names:
            raise UserError(f"{where}: the name {name!r} is used twice")
        names.add(name)
        mw = entry["tie_flow_mw"]
        if isinstance(mw, bool) or not isinstance(mw, (int, float)) or not math.isfinite(mw):
            raise UserError(f"{where}: tie_flow_mw = {mw!r} is not a finite number (MW)")
        model = entry.get("load_model")
        if model is not None and model not in LOAD_MODELS:
            raise UserError(f"{where}: load_model {model!r} is not one of {', '.join(LOAD_MODELS)} (or null)")
        motor = entry.get("motor", False)
        if not isinstance(motor, bool):
            raise UserError(f"{where}: motor = {motor!r} is not true or false")
        outs = entry.get("outages") or []
        if not isinstance(outs, list) or not all(isinstance(o, str) for o in outs):
            raise UserError(f"{where}: outages must be a list of branches such as \"8-9\" or \"1-2:1\"")
        for o in outs:
            try:
                case.resolve_branch_spec(o)
            except UserError as exc:
                raise UserError(f"{where}: {exc}") from None
        points.append(make_point(name, "user", mw, load_model=model, motor=motor, outages=outs))
    return points


def _no_power_flow(point: dict) -> tuple[object, dict | None]:
    """Solve the point: ``(op, None)``, or ``(None, {"reason", "cause", "buses"})`` when there is no power flow.

    ``cause`` is ``islanding`` (found by a graph search before any solution), the diagnosis's
    own (``supply``, ``dispatch``, ``collapse``, ``unknown``: :class:`~.pfdiagnosis.PowerFlowFailure`),
    ``unknown`` for an undiagnosed non-convergence, ``refused`` for a target out of reach.
    """
    spec = point_spec(point)
    try:
        check_connected(spec.case())
    except UserError as exc:
        return None, {"reason": str(exc), "cause": "islanding", "buses": []}
    try:
        return spec.solve(), None
    except ConvergenceError as exc:
        return None, {"reason": str(exc), "cause": getattr(exc, "reason", None) or "unknown",
                      "buses": [int(b) for b in getattr(exc, "buses", [])]}
    except UserError as exc:
        return None, {"reason": str(exc), "cause": "refused", "buses": []}


def _mode_json(m, number: bool = True) -> dict:
    out = {"number": m.number} if number else {}
    out.update({"freq_hz": float(m.closed_freq), "damping_ratio": float(m.closed_zeta),
                "open_loop_freq_hz": float(m.open_freq), "open_loop_damping_ratio": float(m.open_zeta),
                "description": m.description})
    return out


def _open_loop(ma) -> tuple[float, dict | None]:
    """Largest real part of the plant (the common-speed zero left out) and, when it is positive,
    the eigenvalue with the states that take part most."""
    lam = ma.eigenvalues
    common = int(np.argmin(np.abs(lam)))
    rest = np.array([i for i in range(len(lam)) if i != common and lam[i].imag >= 0])
    i = int(rest[np.argmax(lam[rest].real)])
    max_real = float(lam[i].real)
    if not max_real > 0.0:
        return max_real, None
    part = ma.participation[:, i]
    top = np.argsort(-part, kind="stable")[:UNSTABLE_STATES_SHOWN]
    return max_real, {"eigenvalue": [float(lam[i].real), float(lam[i].imag)],
                      "freq_hz": float(frequency_hz(lam[i])), "damping_ratio": float(damping_ratio(lam[i])),
                      "states": [ma.state_names[k] for k in top],
                      "participation": [float(part[k]) for k in top]}


def empty_result(point: dict) -> dict:
    """A point result with every key and nothing computed (the point's fields first)."""
    out = {k: point[k] for k in POINT_KEYS}
    out.update({"class": None, "reason": None, "cause": None, "buses": [], "unstable": None,
                "stable": None, "sampled_stable": None, "sampled_max_abs_z": None,
                "open_loop_max_real": None, "closed_loop_max_real": None, "nets_to_nyps_mw": None,
                "n_states": None, "modes": [], "other_modes": [], "max_damping_loss": None,
                "notes": [], "seconds": 0.0})
    return out


def evaluate_point(task: dict) -> dict:
    """Solve, linearize and classify one point; the Dask task of the linear sweep.

    Parameters
    ----------
    task : dict
        ``{"point": point, "controllers_yaml": text of the controller file, "step": s}``
        (``step``: the co-simulation step of the sampled-loop check, default 0.01 s; 0 or None
        skips it).

    Returns
    -------
    dict
        The point's fields plus ``class`` (:data:`CLASSES`), ``reason``, ``cause`` and ``buses``
        (no power flow), ``unstable`` (open-loop unstable: ``eigenvalue`` [re, im], ``states``,
        ``participation``), ``stable``, ``sampled_stable``, ``sampled_max_abs_z``,
        ``open_loop_max_real``, ``closed_loop_max_real`` (common-speed mode left out),
        ``nets_to_nyps_mw``, ``n_states``, ``modes`` (the inter-area modes numbered 1.. by open-loop
        frequency: ``number``, ``freq_hz``, ``damping_ratio``, ``open_loop_freq_hz``,
        ``open_loop_damping_ratio``, ``description``), ``other_modes`` (every other open-loop mode
        of 0.1-2 Hz, the same keys but ``number``, by open-loop frequency), ``max_damping_loss``
        (largest open- minus closed-loop damping ratio over both lists), ``notes`` and ``seconds``.
        JSON-ready; the same on every worker but for ``seconds``.
    """
    t0 = time.perf_counter()
    point = task["point"]
    out = empty_result(point)
    step = task.get("step", SAMPLED_STEP) or None
    delay_s = float(task.get("delay_s", 0.0))
    cfile = parse_controller_text(task["controllers_yaml"])
    # One BLAS thread: the results then do not depend on how many threads a worker's BLAS has,
    # and many small eigenproblems run faster without threads on shared cores.
    with single_blas_thread():
        op, failure = _no_power_flow(point)
        if op is None:
            out.update(failure)
            out["class"] = "no_power_flow"
        else:
            _evaluate_loop(out, op, cfile, step, delay_s)
    out["seconds"] = round(time.perf_counter() - t0, 3)
    return out


def _evaluate_loop(out: dict, op, cfile, step: float | None, delay_s: float = 0.0) -> None:
    """Fill ``out`` with the open- and closed-loop analysis of a solved point."""
    ctrls = loop_controllers(cfile)
    outputs = list(dict.fromkeys([sig for sig, _ in ctrls.values()] + list(EXTRA_OUTPUTS)))
    lin = linear_plant(op, outputs)
    ma = modes_of(lin, op.case)
    out["nets_to_nyps_mw"] = float(op.nets_to_nyps_mw)
    out["open_loop_max_real"], out["unstable"] = _open_loop(ma)
    out["class"] = "evaluated" if out["unstable"] is None else "open_loop_unstable"
    lm = closed_loop_modes(lin, op.case, ctrls, band_hz=BAND_HZ, ma=ma)
    out["stable"], out["closed_loop_max_real"], out["n_states"] = lm.stable, float(lm.max_real), lm.n_states
    out["modes"] = [_mode_json(m) for m in lm.modes]
    out["other_modes"] = [_mode_json(m, number=False) for m in lm.band_modes]
    losses = [m["open_loop_damping_ratio"] - m["damping_ratio"] for m in out["modes"] + out["other_modes"]]
    out["max_damping_loss"] = float(max(losses)) if losses else None
    if len(lm.modes) != 4:
        out["notes"].append(f"{len(lm.modes)} open-loop inter-area modes found (the paper has 4)")
    if lm.forced:
        out["notes"].append(f"continuation: {len(lm.forced)} step(s) decided by eigenvector matching")
    if step:
        sc = sampled_check(lin, loop_controllers(cfile, step=step), step)
        out["sampled_stable"], out["sampled_max_abs_z"] = sc.stable, float(sc.max_abs)
    if step and delay_s:
        # The sampled loop with delay_s on every link, modes 1-3 followed from the undelayed loop.
        d = delay_steps(delay_s, step)
        sampled = loop_controllers(cfile, step=step)
        *_, (_n, track, max_abs) = follow_delay(lin, sampled, step, [m.closed_loop for m in lm.modes[:3]],
                                                list(sampled), 2 * d, stop_unstable=False)
        out["delayed"] = {"link_delay_s": delay_s, "steps_each_way": d, "max_abs_z": max_abs,
                          "stable": bool(max_abs < 1.0),
                          "modes_zeta": [damping_ratio(x) for x in track]}
