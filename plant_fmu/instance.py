"""One instance of the plant FMU through fmpy: the project's one way into an FMU.

:class:`FmuInstance` opens a ``.fmu`` as Co-Simulation (``kind="cs"``) or
Model Exchange (``kind="me"``) and gives what every user of the FMU needs
and fmpy leaves to each:

* variables by name, from the model description: :meth:`FmuInstance.vr`
  (a :class:`~interarea.core.errors.UserError` naming an unknown variable and
  its neighbours), typed setting (:meth:`FmuInstance.set`);
* the FMU's log messages kept in :attr:`FmuInstance.messages`, nothing printed;
* a refused call -- fmpy's ``FMICallException`` -- raised as a ``UserError``
  that says what was asked and ends with the FMU's own error messages of that
  call (:meth:`FmuInstance.refusals`);
* the FMI 2.0 life cycle: initialization with start values, Model Exchange's
  continuous-time mode, the Co-Simulation step, and :meth:`FmuInstance.close`
  (terminate, free, remove the unpacked folder).

The fmpy object stays reachable as :attr:`FmuInstance.fmu`, for hot paths
that read and write value-reference lists every step and for the tests of
the FMU's own refusals (which expect fmpy's exception).

fmpy (about 0.3 s to import) is imported only when an instance is opened, so
that the commands that never touch an FMU do not pay for it.
"""

# fmpy: imported inside the functions that use them, for start-up time (the commands
# and nodes that never call those functions do not load them).
from __future__ import annotations

import ctypes
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from interarea.core.errors import UserError

#: The interfaces, by the ``kind`` argument.
KINDS = {"cs": "Co-Simulation", "me": "Model Exchange"}
#: Log statuses that count as errors in a message: fmi2Discard, fmi2Error, fmi2Fatal.
ERROR_STATUS = 2


class FmuInstance:
    """One instance of an FMI 2.0 FMU (Co-Simulation or Model Exchange), instantiated.

    Parameters
    ----------
    path : str or Path
        The ``.fmu``.
    kind : {"cs", "me"}
    instance_name : str

    Attributes
    ----------
    path : Path
    kind : str
    model_description : fmpy.model_description.ModelDescription
    variables : dict
        Variable name -> fmpy ``ScalarVariable``.
    fmu : fmpy.fmi2.FMU2Slave or fmpy.fmi2.FMU2Model
        The fmpy instance (its calls raise fmpy's ``FMICallException``).
    messages : list of (int, str)
        The FMU's log messages (fmi2Status, text) in order.

    Raises
    ------
    UserError
        Not a readable FMU, no such interface, or the FMU refused to instantiate
        (ending with its messages).
    """

    def __init__(self, path, kind: str = "cs", instance_name: str = "instance"):
        from fmpy import extract, read_model_description
        from fmpy.fmi1 import FMICallException
        from fmpy.fmi2 import FMU2Model, FMU2Slave

        if kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, not {kind!r}")
        self.path = Path(path)
        self.kind = kind
        self.messages: list[tuple[int, str]] = []
        self._call_error = FMICallException
        self._initialized = False
        self._closed = True
        try:
            md = read_model_description(str(self.path))
        except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for a bad file
            raise UserError(f"{self.path} is not a readable FMU: {exc}") from None
        interface = md.coSimulation if kind == "cs" else md.modelExchange
        if interface is None:
            raise UserError(f"{self.path} has no {KINDS[kind]} interface")
        self.model_description = md
        self.variables = {v.name: v for v in md.modelVariables}
        self._dir = tempfile.mkdtemp(prefix="interarea-fmu-")
        try:
            extract(str(self.path), unzipdir=self._dir)
            self._callbacks = self._make_callbacks()
            cls = FMU2Slave if kind == "cs" else FMU2Model
            self.fmu = cls(guid=md.guid, unzipDirectory=self._dir, modelIdentifier=interface.modelIdentifier,
                           instanceName=instance_name)
        except Exception:
            shutil.rmtree(self._dir, ignore_errors=True)
            raise
        try:
            self.fmu.instantiate(callbacks=self._callbacks)
        except Exception as exc:  # noqa: BLE001 - fmpy raises Exception when fmi2Instantiate returns NULL
            why = self.errors_since(0, exc)
            self.fmu.freeLibrary()
            shutil.rmtree(self._dir, ignore_errors=True)
            raise UserError(f"{self.path}: the plant FMU could not be instantiated{why}") from None
        self._closed = False

    def _make_callbacks(self):
        """fmi2CallbackFunctions whose logger appends to :attr:`messages` (fmpy formats the message)."""
        from fmpy import calloc, free
        from fmpy.fmi2 import (
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
        )
        from fmpy.logging import addLoggerProxy

        def logger(_env, _name, status, _category, message):
            self.messages.append((int(status), message.decode("utf-8", "replace")))

        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(cb))
        return cb

    # -- errors -----------------------------------------------------------------
    def errors_since(self, mark: int, exc: Exception | None = None) -> str:
        """``": <the FMU's error messages after message number mark>"``, or fmpy's exception text."""
        errs = [m for st, m in self.messages[mark:] if st >= ERROR_STATUS]
        if errs:
            return ": " + "; ".join(errs)
        return f": {exc}" if exc is not None else ""

    @contextmanager
    def refusals(self, what: str, since: int | None = None):
        """Run FMU calls; a refused one (fmpy's ``FMICallException``) becomes ``UserError(what + its messages)``.

        Parameters
        ----------
        what : str
            What was asked, as the error's start (``"the plant FMU refused event ..."``).
        since : int, optional
            Number of the first message the error quotes (default: the first of these calls).
        """
        mark = len(self.messages) if since is None else since
        try:
            yield
        except self._call_error as exc:
            raise UserError(f"{what}{self.errors_since(mark, exc)}") from None

    # -- variables ----------------------------------------------------------------
    def variable(self, name: str, causality: str | None = None):
        """The model description's variable ``name``; UserError naming it if absent or of the wrong causality."""
        v = self.variables.get(name)
        if v is None:
            close = sorted(n for n in self.variables if n.split(".")[0] == name.split(".")[0])[:6]
            raise UserError(f"the plant FMU has no variable {name!r}"
                            + (f" (same prefix: {', '.join(close)})" if close else ""))
        if causality and v.causality != causality:
            raise UserError(f"FMU variable {name!r} is {v.causality}, not {causality}")
        return v

    def vr(self, name: str, causality: str | None = None) -> int:
        """Value reference of a variable (:meth:`variable`)."""
        return self.variable(name, causality).valueReference

    def set_raw(self, name: str, value) -> None:
        """Set a variable by its declared type (Real, Integer, Boolean, String), as fmpy does it:
        a refusal raises fmpy's ``FMICallException`` (for the tests of the FMU's own refusals)."""
        v = self.variable(name)
        vr = [v.valueReference]
        if v.type == "Real":
            self.fmu.setReal(vr, [float(value)])
        elif v.type == "Integer":
            self.fmu.setInteger(vr, [int(value)])
        elif v.type == "Boolean":
            self.fmu.setBoolean(vr, [bool(value)])
        else:
            self.fmu.setString(vr, [str(value)])

    def set(self, name: str, value) -> None:
        """Set a variable by its declared type; UserError with the FMU's message if refused."""
        with self.refusals(f"the plant FMU refused {name} = {value!r}"):
            self.set_raw(name, value)

    def get_reals(self, vrs) -> np.ndarray:
        """Real values by value reference (an empty list gives an empty array)."""
        vrs = list(vrs)
        return np.array(self.fmu.getReal(vrs)) if vrs else np.zeros(0)

    def get(self, names) -> np.ndarray:
        """Real values by name."""
        return self.get_reals([self.vr(n) for n in names])

    def reader(self, names):
        """A function returning the current Real values of ``names`` (a list of floats): for a hot loop."""
        vrs = [self.vr(n) for n in names]
        get = self.fmu.getReal
        return lambda: get(vrs)

    def writer(self, names, causality: str | None = "input"):
        """A function setting the Real variables ``names`` from a list of floats: for a hot loop."""
        vrs = [self.vr(n, causality) for n in names]
        fmu = self.fmu
        return lambda values: fmu.setReal(vrs, values)

    # -- life cycle ---------------------------------------------------------------
    def enter_initialization(self, start_values: dict | None = None, start_time: float = 0.0) -> None:
        """``fmi2SetupExperiment`` at ``start_time``, initialization mode, then the start values.

        Raises
        ------
        UserError
            A refused call or start value, with the FMU's message.
        """
        # since=0: what the FMU said at instantiation explains a refused initialization too
        with self.refusals(f"{self.path}: the plant FMU failed to initialize", since=0):
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()
        for name, value in (start_values or {}).items():
            self.set(name, value)

    def exit_initialization(self) -> None:
        """Leave initialization mode (the FMU checks its parameters here)."""
        with self.refusals(f"{self.path}: the plant FMU failed to initialize", since=0):
            self.fmu.exitInitializationMode()
        self._initialized = True

    def initialize(self, start_values: dict | None = None, start_time: float = 0.0) -> None:
        """:meth:`enter_initialization` and :meth:`exit_initialization`."""
        self.enter_initialization(start_values, start_time)
        self.exit_initialization()

    def enter_continuous_time_mode(self, t: float = 0.0) -> None:
        """Model Exchange, initialized: settle the discrete states, continuous-time mode at ``t``."""
        with self.refusals("the plant FMU refused continuous-time mode"):
            while self.fmu.newDiscreteStates()[0]:
                pass
            self.fmu.enterContinuousTimeMode()
            self.fmu.setTime(t)

    def do_step(self, t: float, h: float) -> None:
        """Co-Simulation: advance from ``t`` by ``h``.

        Raises
        ------
        UserError
            On fmi2Discard/fmi2Error: names t and h and ends with the FMU's message.
        """
        mark = len(self.messages)
        try:
            status = self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        except self._call_error as exc:
            raise UserError(f"the plant FMU failed to step from t = {t:.6g} s by {h:g} s"
                            f"{self.errors_since(mark, exc)}") from None
        if status not in (0, 1, None):
            raise UserError(f"the plant FMU failed to step from t = {t:.6g} s by {h:g} s (status {status})"
                            f"{self.errors_since(mark)}")

    # -- Model Exchange: the continuous states ----------------------------------------
    @property
    def n_states(self) -> int:
        return self.model_description.numberOfContinuousStates

    @property
    def state_names(self) -> list[str]:
        """Names of the continuous states, in the FMU's order (the variables whose derivatives it lists)."""
        return [d.variable.derivative.name for d in self.model_description.derivatives]

    def _vector(self, call, x: np.ndarray | None = None) -> np.ndarray:
        out = np.zeros(self.n_states) if x is None else np.ascontiguousarray(x, dtype=float)
        call(out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), self.n_states)
        return out

    def states(self) -> np.ndarray:
        """The continuous states (a new array)."""
        return self._vector(self.fmu.getContinuousStates)

    def set_states(self, x) -> None:
        """Set the continuous states."""
        self._vector(self.fmu.setContinuousStates, x)

    def derivatives(self) -> np.ndarray:
        """The state derivatives at the current states and inputs (a new array)."""
        return self._vector(self.fmu.getDerivatives)

    def nominals(self) -> np.ndarray:
        """The nominal values of the continuous states."""
        return self._vector(self.fmu.getNominalsOfContinuousStates, np.ones(self.n_states))

    # -- the end --------------------------------------------------------------------
    def close(self) -> None:
        """Terminate (when initialized), free the instance, remove the unpacked folder; idempotent."""
        if self._closed:
            return
        self._closed = True
        if self._initialized:
            try:
                self.fmu.terminate()
            except Exception:  # noqa: BLE001 - closing after a failed call must not hide that error
                pass
        self.fmu.freeInstance()
        shutil.rmtree(self._dir, ignore_errors=True)

    def __enter__(self) -> "FmuInstance":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
