"""The plant side of the bridge: the NETS-NYPS FMU stepped through fmpy Co-Simulation.

:class:`FmuPlant` is the whole interface the co-simulation loop uses
(``output_reader``, ``input_writer``, ``apply_event``, ``do_step``), so the
loop can be unit-tested against any object with the same methods; it runs on
the project's one FMU instance, :class:`interarea.plant_fmu.instance.FmuInstance`.

:func:`ensure_fmu` gives the FMU of a scenario: the scenario's own file, or
the one built and cached for its operating point
(:func:`interarea.plant_fmu.fmucache.operating_point_fmu`).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from interarea.core.errors import UserError
from interarea.plant_fmu.instance import FmuInstance


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def ensure_fmu(scenario, progress=None) -> Path:
    """Path of the plant FMU for ``scenario``: its own file, else the cached one of its operating point.

    Raises
    ------
    UserError
        Missing FMU file, unsolvable operating point, failed build.
    """
    if scenario.fmu is not None:
        if not Path(scenario.fmu).is_file():
            raise UserError(f"scenario {scenario.path}: FMU {scenario.fmu} does not exist")
        return Path(scenario.fmu)
    # Function-local: the power flow and the builder (scipy, ~0.4 s) only when an FMU is looked up.
    from interarea.plant_fmu.fmucache import operating_point_fmu

    return operating_point_fmu(scenario.operating_point, progress=progress)


class FmuPlant:
    """One Co-Simulation instance of the plant FMU, initialized at t = 0.

    Parameters
    ----------
    path : str or Path
        The ``.fmu``.
    instance_name : str

    Attributes
    ----------
    instance : interarea.plant_fmu.instance.FmuInstance
    vars : dict
        Variable name -> fmpy ``ScalarVariable``.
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
        self.path = Path(path)
        self.instance = FmuInstance(self.path, "cs", instance_name)
        try:
            self.instance.initialize()
        except UserError:
            self.instance.close()
            raise
        self.model_description = self.instance.model_description
        self.vars = self.instance.variables
        self.messages = self.instance.messages

    def vr(self, name: str, causality: str | None = None) -> int:
        """Value reference of a variable; UserError naming it if absent or of the wrong causality."""
        return self.instance.vr(name, causality)

    def output_reader(self, names):
        """A function returning the current values of ``names`` (a list of floats)."""
        return self.instance.reader(names)

    def input_writer(self, names):
        """A function setting Real inputs ``names`` from a list of floats."""
        return self.instance.writer(names, "input")

    def apply_event(self, ev) -> None:
        """Apply a scenario event (fault on/off, circuit open/close) through the FMU inputs.

        Raises
        ------
        UserError
            The FMU refused it: names the event and ends with the FMU's message.
        """
        fmu = self.instance.fmu
        with self.instance.refusals(f"the plant FMU refused event {ev.describe()}"):
            if ev.action == "fault_on":
                fmu.setInteger([self.vr("fault.bus", "input")], [int(ev.bus)])
                fmu.setBoolean([self.vr("fault.active", "input")], [True])
            elif ev.action == "fault_off":
                fmu.setBoolean([self.vr("fault.active", "input")], [False])
            elif ev.action in ("open", "close"):
                fmu.setBoolean([self.vr(f"{ev.line}.in_service", "input")], [ev.action == "close"])

    def do_step(self, t: float, h: float) -> None:
        """Advance from t by h.

        Raises
        ------
        UserError
            On fmi2Discard/fmi2Error: names t and h and ends with the FMU's message.
        """
        self.instance.do_step(t, h)

    def close(self) -> None:
        self.instance.close()
