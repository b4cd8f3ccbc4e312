"""The plant FMU's state layout: one table in the C model, carried into modelDescription.xml and the
resources by the builder, and checked by name when the FMU is instantiated.

The expected layout is written here from the plant model's description and the case data (six
states per machine; a transducer state for an exciter with T_R > 0 and three more for a DC1; three
per PSS; the FACTS devices' five; the motor's three when it is on), independently of the C table.
"""

from __future__ import annotations

import zipfile
from ctypes import byref

import pytest

from interarea.core.errors import UserError

from fmu_fixtures import fmu700, md700, op700  # noqa: F401  (fixtures)

MACHINE_STATES = ["delta_abs", "omega", "E_q_t", "psi_kd", "E_d_t", "psi_kq"]
ANGLES = {"delta_abs", "phi_state"}          # the states in rad; every other one is in pu


def expected_states(case) -> list[str]:
    """The state vector of the plant model for a case, in order."""
    names = [f"G{m['machine']}.{s}" for m in case.machines for s in MACHINE_STATES]
    for e in case.exciters:
        g = f"G{e['machine']}.exc"
        names += [f"{g}.V_TR"] if e.get("T_R", 0.0) > 0.0 else []
        names += [f"{g}.V_R", f"{g}.E_fd", f"{g}.R_f"] if e["type"] == "dc1" else []
    names += [f"G{p['machine']}.pss.{s}" for p in case.pss for s in ("x_w", "x_1", "x_2")]
    names += ["csc.kc_state", "svc.V_m", "svc.x_reg", "svc.B_state", "cps.phi_state"]
    names += ["motor.E_re", "motor.E_im", "motor.slip"] if case.motor.enabled else []
    return names


def resource_states(fmu: str) -> list[str]:
    """The state names the FMU's resources list, checking that their indices count up from 0."""
    with zipfile.ZipFile(fmu) as z:
        rows = [ln.split() for ln in z.read("resources/operating_point.txt").decode().splitlines()
                if ln.startswith("state ")]
    assert [int(r[1]) for r in rows] == list(range(len(rows)))
    return [r[2] for r in rows]


def check_states(md, case) -> None:
    """modelDescription's states: the expected names in order, each with its unit, owner and derivative."""
    expected = expected_states(case)
    states = [u.variable.derivative for u in md.derivatives]
    assert [v.name for v in states] == expected
    assert md.numberOfContinuousStates == len(expected)
    for v in states:
        owner, _, what = v.name.rpartition(".")
        assert v.unit == ("rad" if what in ANGLES else "pu"), v.name
        assert v.description.endswith(" (a state)"), v.name
        if v.name.startswith("G"):
            assert v.description.startswith(v.name.split(".")[0] + " "), v.name
        if owner == "motor":
            assert v.description.startswith(f"induction motor (bus {case.motor.bus}) "), v.name


def test_base_case_states_follow_the_model(md700, op700, fmu700):
    check_states(md700, op700.case)
    assert len(expected_states(op700.case)) == 129
    assert resource_states(fmu700) == expected_states(op700.case)


def test_motor_and_outage_variant_states_follow_the_model(tmp_path):
    """With the induction motor on (three more states) and a branch out, the table follows the case."""
    from fmpy import read_model_description

    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.plant_fmu.builder import build_fmu, state_layout

    case = load_case().with_load_model("cp").with_motor(True).with_outages(["1-2:1"])
    op = solve_operating_point(case, FlowTargets(tie_flow_mw=700))
    fmu = str(build_fmu(op, tmp_path / "motor.fmu"))
    md = read_model_description(fmu)
    check_states(md, case)
    assert expected_states(case)[-3:] == ["motor.E_re", "motor.E_im", "motor.slip"]
    assert [s.name for s in state_layout(op)] == resource_states(fmu) == expected_states(case)


def instantiate(fmu: str) -> tuple[bool, list[str]]:
    """Instantiate the FMU (co-simulation): whether it succeeded, and the messages it logged."""
    from fmpy import calloc, extract, free, read_model_description
    from fmpy.fmi2 import (
        FMU2Slave,
        fmi2CallbackAllocateMemoryTYPE,
        fmi2CallbackFreeMemoryTYPE,
        fmi2CallbackFunctions,
        fmi2CallbackLoggerTYPE,
    )
    from fmpy.logging import addLoggerProxy

    md = read_model_description(fmu)
    messages: list[str] = []

    def logger(env, name, status, category, message):
        messages.append(message.decode("utf-8", "replace"))

    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(logger)
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    addLoggerProxy(byref(cb))
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu), modelIdentifier="NetsNyps68",
                      instanceName="layout")
    try:
        slave.instantiate(callbacks=cb)
    except Exception as exc:            # fmpy's plain Exception when fmi2Instantiate returns NULL
        if "instantiate" not in str(exc):
            raise
        slave.freeLibrary()
        return False, messages
    slave.freeInstance()
    return True, messages


def with_resources(fmu: str, dst, edit) -> str:
    """A copy of the FMU whose resource file's lines are replaced by ``edit(lines)``."""
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == "resources/operating_point.txt":
                data = ("\n".join(edit(data.decode().splitlines())) + "\n").encode()
            zout.writestr(item, data)
    return str(dst)


def swap_states(i: int, j: int):
    def edit(lines):
        pos = {int(ln.split()[1]): k for k, ln in enumerate(lines) if ln.startswith("state ")}
        a, b = lines[pos[i]].split(), lines[pos[j]].split()
        lines[pos[i]], lines[pos[j]] = f"state {i} {b[2]}", f"state {j} {a[2]}"
        return lines
    return edit


def test_the_unedited_fmu_instantiates(fmu700):
    ok, messages = instantiate(fmu700)
    assert ok, messages


def test_instantiation_refuses_states_in_another_order(fmu700, md700, tmp_path):
    """Two states swapped in the resources (as a model description from other C sources would have
    them): fmi2Instantiate fails, naming the index and both names."""
    names = [u.variable.derivative.name for u in md700.derivatives]
    ok, messages = instantiate(with_resources(fmu700, tmp_path / "swapped.fmu", swap_states(1, 2)))
    assert not ok
    msg = messages[-1]
    assert msg.startswith("fmi2Instantiate: state layout mismatch: state 1 is ")
    assert f"state 1 is {names[2]} in the model description" in msg and f"{names[1]} in this binary" in msg


def test_instantiation_refuses_a_missing_state(fmu700, tmp_path):
    ok, messages = instantiate(with_resources(fmu700, tmp_path / "short.fmu",
                                              lambda lines: [ln for ln in lines if not ln.startswith("state 128 ")]))
    assert not ok
    assert "state layout mismatch" in messages[-1] and "lists 128 states" in messages[-1] and "has 129" in messages[-1]


def test_instantiation_refuses_the_format_without_state_names(fmu700, tmp_path):
    """A version-1 resource file (the states only counted) is refused with the version this binary reads."""
    def version_1(lines):
        out = [("interarea-operating-point 1" if ln.startswith("interarea-operating-point ") else ln)
               for ln in lines if not ln.startswith("state ")]
        return out[:-1] + ["nstates 129", out[-1]]

    ok, messages = instantiate(with_resources(fmu700, tmp_path / "v1.fmu", version_1))
    assert not ok
    from interarea.plant_fmu.opfile import FORMAT_VERSION

    assert "unsupported format version" in messages[-1] and f"version {FORMAT_VERSION}" in messages[-1]


def test_state_table_refuses_an_incomplete_operating_point():
    from interarea.plant_fmu.builder import compile_model
    from interarea.plant_fmu.layout import state_table
    from interarea.plant_fmu.opfile import FORMAT_VERSION

    with pytest.raises(UserError) as ei:
        state_table(compile_model(), f"interarea-operating-point {FORMAT_VERSION}\nend\n")
    assert "incomplete" in str(ei.value)
