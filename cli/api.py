"""The public Python API: what the command line does, as functions (``import interarea``).

One convention throughout: every argument that names a thing takes either the thing or what
names it --

* an operating point: a :class:`~interarea.design.grid.powerflow.PowerFlowResult`, an
  :class:`~interarea.design.grid.opspec.OperatingPointSpec`, a mapping of its fields
  (``{"tie_flow_mw": 900, "outages": ["1-2:1"]}``, the scenario files' ``operating_point``
  block), or None (the paper's 700 MW base case);
* controllers: a :class:`~interarea.controllers.spec.ControllerFile`, a path, or
  ``"committed"`` / ``"placeholder"``;
* a scenario: a :class:`~interarea.bridge.scenario.Scenario`, a path, or None (the paper's
  fault, ``bridge/scenarios/paper_fault.yaml``);
* files: ``str`` or :class:`pathlib.Path`.

The functions raise :class:`~interarea.core.errors.UserError` with one line for bad input, as
the commands do. Units: MW and s where the argument's name says so, per unit on the case's
100 MVA base otherwise.

A five-minute tour (each line also runs as a doctest under ``make test``):

>>> import interarea
>>> op = interarea.operating_point(tie_flow_mw=700)
>>> round(float(op.nets_to_nyps_mw), 6)        # the interchange asked for, MW
700.0
>>> inter = interarea.modes(op).inter_area_modes()
>>> len(inter), all(m.damping_ratio < 0.10 for m in inter[:3])   # the paper: four, three poorly damped
(4, True)
>>> ev = interarea.evaluate(scenarios=["700 MW"])
>>> ev.rows[0].stable and min(m.closed_zeta for m in ev.rows[0].modes[:3]) >= 0.10
True
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

__all__ = ["operating_point", "build_fmu", "modes", "load_controllers", "design", "evaluate", "run",
           "read_recording"]


def _op(point):
    """A solved operating point from any of the accepted forms (module docstring)."""
    from interarea.core.errors import UserError
    from interarea.design.grid.opspec import OperatingPointSpec
    from interarea.design.grid.powerflow import PowerFlowResult

    if point is None:
        return OperatingPointSpec(tie_flow_mw=700.0).solve()
    if isinstance(point, PowerFlowResult):
        return point
    if isinstance(point, OperatingPointSpec):
        return point.solve()
    if isinstance(point, Mapping):
        return OperatingPointSpec.from_mapping(point).solve()
    raise UserError(f"an operating point is a PowerFlowResult, an OperatingPointSpec, a mapping of its fields "
                    f"or None, not {type(point).__name__}")


def operating_point(tie_flow_mw: float | None = 700.0, *, outages=(), load_model: str | None = None,
                    motor: bool = False, csc_flow_mw: float | None = None, cps_flow_mw: float | None = None):
    """Solve the power flow of the 68-bus case with its FACTS settings.

    Parameters
    ----------
    tie_flow_mw : float or None
        NETS->NYPS interchange, MW, reached by scaling G1..G9 (G13 balances); None keeps the
        case's dispatch.
    outages : sequence of str
        Circuits out of service (``"8-9"``: every circuit, ``"1-2:1"``: one).
    load_model : {"ci", "cc", "cp", "pst"}, optional
        Every load's model (default: the case's mix).
    motor : bool
        The case's induction motor at bus 41.
    csc_flow_mw, cps_flow_mw : float, optional
        Active power to hold on the CSC's / CPS's branch, MW (reached by kc / phi).

    Returns
    -------
    PowerFlowResult
        Bus voltages, branch flows, the device settings, ``nets_to_nyps_mw``.

    Examples
    --------
    >>> op = operating_point(900, outages=["1-2:1"])
    >>> round(float(op.nets_to_nyps_mw), 6)
    900.0
    """
    from interarea.design.grid.opspec import OperatingPointSpec

    return OperatingPointSpec(tie_flow_mw=tie_flow_mw, csc_flow_mw=csc_flow_mw, cps_flow_mw=cps_flow_mw,
                              outages=tuple(outages), load_model=load_model, motor=motor).solve()


def build_fmu(point=None, path: str | Path = "out/plant.fmu", *, step_size: float | None = None) -> Path:
    """Build the plant FMU (FMI 2.0, Model Exchange and Co-Simulation) at an operating point.

    Parameters
    ----------
    point : operating point, optional
        Any accepted form (module docstring); default the 700 MW base case.
    path : str or Path
        The ``.fmu`` to write (its folder must exist).
    step_size : float, optional
        Co-simulation step the FMU's internal solver takes, s (default 0.005).

    Returns
    -------
    Path
        ``path``.

    Examples
    --------
    >>> import tempfile, fmpy
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     fmu = build_fmu({"tie_flow_mw": 700}, f"{tmp}/plant.fmu")
    ...     md = fmpy.read_model_description(str(fmu))
    >>> md.fmiVersion, md.coSimulation is not None, md.modelExchange is not None
    ('2.0', True, True)
    """
    from interarea.plant_fmu.builder import build_fmu as _build

    return _build(_op(point), Path(path), step_size=step_size)


def modes(point=None):
    """Linearize the plant FMU at an operating point and analyse its modes.

    Parameters
    ----------
    point : operating point, optional
        Any accepted form; default the 700 MW base case.

    Returns
    -------
    ModalAnalysis
        ``eigenvalues``, right and left eigenvectors, participation factors, ``modes`` (each
        with ``freq_hz``, ``damping_ratio``, ``inter_area``, ``description``) and
        ``inter_area_modes()``, lowest frequency first. Angles are relative to the machine at the
        slack bus (G13 in the 68-bus case).

    Examples
    --------
    >>> m1 = modes().inter_area_modes()[0]
    >>> 0.0 < m1.damping_ratio < 0.1          # the open loop's poorly damped inter-area mode 1
    True
    """
    from interarea.design.linear.plant import linear_plant, modes_of

    op = _op(point)
    return modes_of(linear_plant(op, []), op.case)


def load_controllers(source="committed"):
    """Read a controller file: the committed design by default.

    Parameters
    ----------
    source : ControllerFile, str or Path
        ``"committed"``, ``"placeholder"``, a path, or a file already read (returned as is).

    Returns
    -------
    ControllerFile
        ``controllers`` (device -> :class:`~interarea.controllers.spec.ControllerSpec`: input,
        output, A, B, C, D, limits), ``provenance``, ``path``, ``sha256``.

    Examples
    --------
    >>> cf = load_controllers()
    >>> sorted(cf.controllers), cf.spec("csc").input     # the paper's signal for the CSC: P 50-51
    (['cps', 'csc', 'svc'], 'line_50_51.P')
    """
    from interarea.controllers.spec import ControllerFile, load_controller_file

    if isinstance(source, ControllerFile):
        return source
    return load_controller_file(str(source))


def design(point=None, *, out_dir: str | Path = "out/design", force: bool = False, retune: bool = True,
           progress=None):
    """The sequential decentralized H-infinity design (and the multi-model retuning), as
    ``interarea design``: reuses a design whose inputs are unchanged unless ``force``.

    Parameters
    ----------
    point : operating point, optional
        The design point; default the 700 MW base case.
    out_dir : str or Path
        Where the controller file, report and figures go (created).
    force : bool
        Design again even if a matching design exists (about 2 min on 2 cores).
    retune : bool
        The multi-model retuning after the paper's procedure.
    progress : callable, optional
        Receives one line per stage.

    Returns
    -------
    ControllerFile
        The design's controller file, read.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     cf = design(out_dir=tmp)              # the committed design's inputs: reused, not redone
    >>> cf.sha256 == load_controllers("committed").sha256
    True
    """
    from interarea.design.procedure.design_run import run_design
    from interarea.design.procedure.sequential import DesignOptions

    path, _reused = run_design(_op(point), DesignOptions(retune=retune), Path(out_dir), force=force,
                               progress=progress)
    return load_controllers(path)


def evaluate(controllers=None, *, tables: str | None = None, scenarios=None, devices=None,
             step: float | None = 0.01):
    """Close the loops on the paper's Tables V-VII (linear, continuous and sampled at ``step``).

    Parameters
    ----------
    controllers : ControllerFile, str or Path, optional
        Default: the committed design.
    tables : str, optional
        ``"V"``, ``"VI"``, ``"VII"`` or ``"V,VII"`` (default: all three).
    scenarios : list of str, optional
        Rows by scenario name (``["700 MW", "1-27 out"]``).
    devices : list of str, optional
        Loops to close (default: every controller of the file).
    step : float or None
        Step of the sampled-loop check, s; None skips it.

    Returns
    -------
    Evaluation
        ``rows`` (each with ``modes``: closed-loop ``closed_freq``, ``closed_zeta``; ``stable``),
        ``to_json()``.

    Examples
    --------
    >>> ev = evaluate(scenarios=["700 MW"])
    >>> row = ev.rows[0]
    >>> row.stable, all(m.closed_zeta > 0.1 for m in row.modes[:3])
    (True, True)
    """
    from interarea.design.robustness.evaluate import evaluate as _evaluate
    from interarea.design.robustness.evaluate import select_rows

    return _evaluate(load_controllers("committed" if controllers is None else controllers),
                     select_rows(tables, scenarios), devices=devices, step=step)


def run(scenario=None, out: str | Path | None = None, *, link: str = "local", controllers=None,
        duration: float | None = None, log=None):
    """Run a scenario on the plant FMU and record it to MCAP, as ``interarea run``.

    Parameters
    ----------
    scenario : Scenario, str or Path, optional
        Default: the paper's fault (``bridge/scenarios/paper_fault.yaml``).
    out : str or Path, optional
        The recording (default ``recordings/<scenario>-<link>-<time>.mcap``).
    link : {"local", "ros"}
        The controllers in this process (the reference; no ROS 2 needed), or as ROS 2 nodes
        started for the run (set ``ROS_DOMAIN_ID`` and ``ROS_AUTOMATIC_DISCOVERY_RANGE`` first).
    controllers : ControllerFile, str or Path, optional
        Default: the scenario's, else the committed design.
    duration : float, optional
        Simulated time, s (default: the scenario's).
    log : callable, optional
        Status lines (default: stderr).

    Returns
    -------
    (RunResult, Path)
        Steps, faults, timing; and the recording.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     result, path = run(out=f"{tmp}/r.mcap", duration=2.0, log=lambda line: None)
    ...     rec = read_recording(path)
    >>> result.steps, len(result.faults), rec.metadata["run"]["link"]   # 2 s at the 10 ms step
    (200, 0, 'in-process reference')
    """
    from interarea.bridge.run import run_scenario
    from interarea.bridge.scenario import Scenario, load_scenario

    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if duration is not None:
        if not float(duration) > 0:
            from interarea.core.errors import UserError

            raise UserError(f"duration {duration!r} must be a positive number of seconds")
        sc = sc.with_changes(duration_ns=int(round(float(duration) * 1e9)))
    cf = None if controllers is None else load_controllers(controllers).path
    return run_scenario(sc, out_path=None if out is None else Path(out), link=link, controllers=cf, log=log)


def read_recording(path: str | Path):
    """Read an MCAP recording of a run (damaged files up to the damage, with ``damage`` set).

    Returns
    -------
    Recording
        ``metadata`` (run, scenario, controllers, units), ``topics()``, ``series(topic)`` ->
        (t, values), ``messages``.

    Examples
    --------
    >>> rec = read_recording("recordings/reference_short.mcap")
    >>> t, y = rec.series("/plant/line_50_51/P")
    >>> len(t) == len(y) > 0
    True
    """
    from interarea.bridge.recording import read_recording as _read

    return _read(Path(path))
