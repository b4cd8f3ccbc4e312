"""The plant side of the bridge: the NETS-NYPS FMU stepped through fmpy Co-Simulation.

:class:`FmuPlant` is the whole interface the co-simulation loop uses
(``outputs``, ``set_inputs``, ``apply_event``, ``do_step``), so the loop can
be unit-tested against any object with the same methods.

:func:`ensure_fmu` gives the FMU of a scenario: the scenario's own file, or
one built by :func:`interarea.plant_fmu.builder.build_fmu` for the scenario's
operating point and cached by (model sources, operating point).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path

from interarea.core.errors import UserError


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _cache_root() -> Path:
    return Path(os.environ.get("INTERAREA_CACHE") or Path.home() / ".cache" / "interarea")


def operating_point(op_spec: dict):
    """Solve the power flow a scenario's ``operating_point`` names."""
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point

    case = load_case()
    if op_spec.get("load_model"):
        case = case.with_load_model(op_spec["load_model"])
    if op_spec.get("outages"):
        case = case.with_outages(list(op_spec["outages"]))
    targets = FlowTargets(tie_flow_mw=op_spec.get("tie_flow_mw"), csc_flow_mw=op_spec.get("csc_flow_mw"),
                          cps_flow_mw=op_spec.get("cps_flow_mw"))
    return solve_operating_point(case, targets)


def ensure_fmu(scenario, progress=None) -> Path:
    """Path of the plant FMU for ``scenario`` (built and cached when the scenario names none).

    Raises
    ------
    UserError
        Missing FMU file, unsolvable operating point, failed build.
    """
    if scenario.fmu is not None:
        if not Path(scenario.fmu).is_file():
            raise UserError(f"scenario {scenario.path}: FMU {scenario.fmu} does not exist")
        return Path(scenario.fmu)
    from interarea.plant_fmu.builder import binary_hash, build_fmu

    key = hashlib.sha256((binary_hash() + json.dumps(scenario.operating_point, sort_keys=True)).encode()).hexdigest()
    out = _cache_root() / "fmu" / f"NetsNyps68-{key[:16]}.fmu"
    if out.is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    if progress:
        progress(f"building the plant FMU for operating point {scenario.operating_point}")
    op = operating_point(scenario.operating_point)
    tmp = out.with_suffix(f".{os.getpid()}.tmp")
    try:
        build_fmu(op, tmp, progress=progress)
        os.replace(tmp, out)
    finally:
        if tmp.exists():
            tmp.unlink()
    return out


class FmuPlant:
    """One Co-Simulation instance of the plant FMU.

    Parameters
    ----------
    path : str or Path
        The ``.fmu``.
    instance_name : str

    Attributes
    ----------
    messages : list of (int, str)
        The FMU's log messages (fmi2Status, text), in order; nothing is
        printed. Every :class:`UserError` raised here ends with the FMU's own
        error messages of the failed call.

    Notes
    -----
    ``do_step`` accepts any communication step length up to the FMU's limit
    of internal steps per call (the FMU declares
    ``canHandleVariableCommunicationStepSize``); the bridge shortens steps to
    land on event times. A step must start at the end of the previous one.
    """

    def __init__(self, path, instance_name: str = "plant"):
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.path = Path(path)
        self.messages: list[tuple[int, str]] = []
        self._closed = True
        try:
            md = read_model_description(str(self.path))
        except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for a bad file
            raise UserError(f"{self.path} is not a readable FMU: {exc}") from None
        if md.coSimulation is None:
            raise UserError(f"{self.path} has no Co-Simulation interface")
        self.model_description = md
        self.vars = {v.name: v for v in md.modelVariables}
        self._dir = extract(str(self.path))
        self._callbacks = self._make_callbacks()
        self._fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._dir,
                              modelIdentifier=md.coSimulation.modelIdentifier, instanceName=instance_name)
        try:
            self._fmu.instantiate(callbacks=self._callbacks)
        except Exception as exc:  # noqa: BLE001 - fmpy raises Exception when fmi2Instantiate returns NULL
            why = self._errors_since(0, exc)
            self._fmu.freeLibrary()
            shutil.rmtree(self._dir, ignore_errors=True)
            raise UserError(f"{self.path}: the plant FMU could not be instantiated{why}") from None
        try:
            self._fmu.setupExperiment(startTime=0.0)
            self._fmu.enterInitializationMode()
            self._fmu.exitInitializationMode()
        except Exception as exc:  # noqa: BLE001 - fmpy raises FMICallException on fmi2Error
            why = self._errors_since(0, exc)
            self._fmu.freeInstance()   # not initialized: nothing to terminate
            shutil.rmtree(self._dir, ignore_errors=True)
            raise UserError(f"{self.path}: the plant FMU failed to initialize{why}") from None
        self._closed = False

    def _make_callbacks(self):
        """fmi2CallbackFunctions whose logger appends to :attr:`messages` (fmpy formats the message)."""
        from ctypes import byref

        from fmpy import calloc, free
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy.logging import addLoggerProxy

        def logger(_env, _name, status, _category, message):
            self.messages.append((int(status), message.decode("utf-8", "replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(cb))
        return cb

    def _errors_since(self, mark: int, exc: Exception | None = None) -> str:
        """``": <the FMU's error messages after message number mark>"``, or fmpy's exception text."""
        errs = [m for st, m in self.messages[mark:] if st >= 2]   # discard, error, fatal
        if errs:
            return ": " + "; ".join(errs)
        return f": {exc}" if exc is not None else ""

    def vr(self, name: str, causality: str | None = None) -> int:
        """Value reference of a variable; UserError naming it if absent or of the wrong causality."""
        v = self.vars.get(name)
        if v is None:
            close = sorted(n for n in self.vars if n.split(".")[0] == name.split(".")[0])[:6]
            raise UserError(f"the plant FMU has no variable {name!r}"
                            + (f" (same prefix: {', '.join(close)})" if close else ""))
        if causality and v.causality != causality:
            raise UserError(f"FMU variable {name!r} is {v.causality}, not {causality}")
        return v.valueReference

    def output_reader(self, names):
        """A function returning the current values of ``names`` (a list of floats)."""
        vrs = [self.vr(n) for n in names]
        get = self._fmu.getReal
        return lambda: get(vrs)

    def input_writer(self, names):
        """A function setting Real inputs ``names`` from a list of floats."""
        vrs = [self.vr(n, "input") for n in names]
        fmu = self._fmu
        return lambda values: fmu.setReal(vrs, values)

    def apply_event(self, ev) -> None:
        """Apply a scenario event (fault on/off, circuit open/close) through the FMU inputs.

        Raises
        ------
        UserError
            The FMU refused it: names the event and ends with the FMU's message.
        """
        mark = len(self.messages)
        try:
            if ev.action == "fault_on":
                self._fmu.setInteger([self.vr("fault.bus", "input")], [int(ev.bus)])
                self._fmu.setBoolean([self.vr("fault.active", "input")], [True])
            elif ev.action == "fault_off":
                self._fmu.setBoolean([self.vr("fault.active", "input")], [False])
            elif ev.action in ("open", "close"):
                self._fmu.setBoolean([self.vr(f"{ev.line}.in_service", "input")], [ev.action == "close"])
        except UserError:
            raise
        except Exception as exc:  # noqa: BLE001 - fmpy raises Exception on fmi2Error
            raise UserError(f"the plant FMU refused event {ev.describe()}{self._errors_since(mark, exc)}") from None

    def do_step(self, t: float, h: float) -> None:
        """Advance from t by h.

        Raises
        ------
        UserError
            On fmi2Discard/fmi2Error: names t and h and ends with the FMU's message.
        """
        mark = len(self.messages)
        try:
            status = self._fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except Exception as exc:  # noqa: BLE001
            raise UserError(f"the plant FMU failed to step from t = {t:.6g} s by {h:g} s"
                            f"{self._errors_since(mark, exc)}") from None
        if status not in (0, 1, None):
            raise UserError(f"the plant FMU failed to step from t = {t:.6g} s by {h:g} s (status {status})"
                            f"{self._errors_since(mark)}")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        try:
            self._fmu.terminate()
        except Exception:  # noqa: BLE001 - closing after a failed step must not hide that error
            pass
        self._fmu.freeInstance()
        shutil.rmtree(self._dir, ignore_errors=True)
