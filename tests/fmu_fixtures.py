"""Shared fixtures of the plant-FMU tests (imported by tests/test_fmu_*.py).

The FMU of the paper's 700 MW base case is built once per session; the fault
scenario is simulated once per interface and step size and shared by the
tests that compare them.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from interarea.plant_fmu.instance import FmuInstance

#: The paper's contingency: 80 ms bolted fault at bus 1, then circuit 1 of 1-2 opens.
FAULT = {"sched.fault_bus": 1, "sched.fault_start": 1.0, "sched.fault_duration": 0.08,
         "sched.trip_line": "line_1_2_1", "sched.trip_time": 1.08}
TIES = ["line_1_2_2.P", "line_1_27.P", "line_8_9.P"]


@pytest.fixture(scope="session")
def op700():
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point

    return solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700))


@pytest.fixture(scope="session")
def fmu700(op700, tmp_path_factory):
    from interarea.plant_fmu.builder import build_fmu

    return str(build_fmu(op700, tmp_path_factory.mktemp("fmu") / "NetsNyps68.fmu"))


@pytest.fixture(scope="session")
def md700(fmu700):
    from fmpy import read_model_description

    return read_model_description(fmu700)


def angle_outputs(md) -> list[str]:
    return [v.name for v in md.modelVariables if v.name.endswith(".delta") and v.name.startswith("G")]


def post_event(res):
    """Drop the pre-event rows fmpy records at event instants (keep the last row per time)."""
    t = np.round(res["time"], 9)
    keep = np.r_[t[1:] != t[:-1], True]
    return res[keep]


@pytest.fixture(scope="session")
def fault_cs(fmu700, md700):
    """The fault scenario in co-simulation, 30 s, for steps 10, 5 and 2.5 ms (10 ms output grid)."""
    from fmpy import simulate_fmu

    outs = angle_outputs(md700) + TIES + ["csc.kc", "svc.B", "cps.phi", "bus_1.V"]
    runs = {}
    for h in (0.01, 0.005, 0.0025):
        r = simulate_fmu(fmu700, fmi_type="CoSimulation", stop_time=30.0, output_interval=0.01,
                         start_values=dict(FAULT, **{"solver.step_size": h}), output=outs)
        runs[h] = post_event(r)
    return runs


@pytest.fixture(scope="session")
def fault_me(fmu700, md700):
    """The fault scenario through Model Exchange integrated by fmpy's CVode (BDF) at rtol 1e-8, 20 s."""
    from fmpy import simulate_fmu

    outs = angle_outputs(md700) + TIES
    r = simulate_fmu(fmu700, fmi_type="ModelExchange", solver="CVode", relative_tolerance=1e-8,
                     stop_time=20.0, output_interval=0.01, start_values=FAULT, output=outs)
    return post_event(r)


class Instance(FmuInstance):
    """An FMU instance for the tests of the FMU itself, in initialization mode or initialized.

    The project's :class:`~interarea.plant_fmu.instance.FmuInstance` (its log messages in
    ``messages``) with the raw view those tests need: ``set`` and ``step`` raise fmpy's
    ``FMICallException`` as the FMU returns it, ``fmu`` is the fmpy object.
    """

    def __init__(self, path: str, kind: str = "cs", start_values: dict | None = None, init: bool = True):
        super().__init__(path, kind, "test")
        self.md = self.model_description
        self.vars = self.variables
        self.enter_initialization()
        for k, val in (start_values or {}).items():
            self.set(k, val)
        self.t = 0.0
        if init:
            self.exit_initialization()

    def set(self, name: str, value) -> None:
        self.set_raw(name, value)

    def step(self, duration: float, h: float = 0.01) -> None:
        n = int(round(duration / h))
        for _ in range(n):
            self.fmu.doStep(self.t, h)
            self.t += h

    def last_error(self) -> str:
        errs = [m for s, m in self.messages if s >= 3]
        return errs[-1] if errs else ""


def deg(x: float) -> float:
    return math.degrees(x)
