"""The NPCC study (design/procedure/npcc_study.py, ``interarea npcc``) and its committed controllers.

The design itself takes minutes and is not rerun here; what is checked:

* the study's one change of data (KE of the bus-23 exciters) removes the drift the data has,
  and changes nothing else of the case;
* the committed controllers (docs/npcc/controllers.yaml), read as the nodes read them, close a
  stable loop on the study's plant, continuous and sampled at 10 ms, and raise the least damping
  ratio of its inter-area modes, at the design point and at an operating point of the validation
  sample (loading x0.95) -- computed here from the FMU, not read from the report;
* the fault scenario runs through the three ROS 2 nodes (lockstep) and equals the in-process
  reference run, with the controllers acting after the fault.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from interarea.bridge.recording import read_recording
from interarea.controllers.spec import load_controller_file
from interarea.core.lti import damping_ratio
from interarea.design.grid.case import load_case
from interarea.design.grid.powerflow import solve_power_flow
from interarea.design.grid.psse import NPCC_CASE
from interarea.design.linear.plant import linear_plant
from interarea.design.procedure import npcc_study
from interarea.design.robustness.evaluate import closed_loop_modes, loop_controllers, sampled_check

from ros_helpers import REPO, assert_matches_reference, domain_id, interarea

COMMITTED = REPO / "docs" / "npcc" / "controllers.yaml"


def _largest_real(case) -> float:
    lin = linear_plant(solve_power_flow(case), ["line_54_103.P"])
    return float(np.linalg.eigvals(lin.a).real.max())


def test_the_study_changes_only_the_bus_23_exciters_and_removes_their_drift():
    shipped = load_case(NPCC_CASE).with_load_model("ci")
    study = npcc_study.study_case()
    changed = [(a["machine"], k) for a, b in zip(shipped.exciters, study.exciters) for k in a if a[k] != b[k]]
    assert changed == [(3, "KE"), (4, "KE")]
    assert study.machines == shipped.machines and study.branches == shipped.branches
    assert _largest_real(shipped) > 1e-3          # the data's drift, in ANDES' EIG too
    assert _largest_real(study) < -1e-3


@pytest.fixture(scope="module")
def committed():
    cfile = load_controller_file(COMMITTED)
    assert sorted(cfile.controllers) == ["cps", "csc", "svc"]
    return cfile


@pytest.mark.parametrize("factor", [1.0, 0.95])
def test_committed_controllers_stabilize_and_damp_the_study_plant(committed, factor):
    case = npcc_study.study_case()
    if factor != 1.0:
        case = npcc_study.scaled_loading(case, factor)
    signals = [committed.spec(d).input for d in committed.controllers]
    lin = linear_plant(solve_power_flow(case), signals)
    loops = loop_controllers(committed, step=npcc_study.STEP)
    lm = closed_loop_modes(lin, case, loops)
    assert lm.stable and lm.max_real < 0
    open_min = min(damping_ratio(m.open_loop) for m in lm.modes)
    closed_min = min(damping_ratio(m.closed_loop) for m in lm.modes)
    assert closed_min > open_min + 0.005, (open_min, closed_min)
    assert sampled_check(lin, loops, npcc_study.STEP).within_margin


def test_the_fault_runs_through_the_ros_nodes_as_the_reference_does(committed, tmp_path):
    dom = domain_id()
    fmu = tmp_path / "plant.fmu"
    r = interarea("npcc", "fmu", "-o", fmu, dom=dom)
    assert r.returncode == 0 and fmu.is_file(), r.stderr
    signals = {d: committed.spec(d).input for d in committed.controllers}
    sc = tmp_path / "npcc_fault.yaml"
    sc.write_text(npcc_study.fault_scenario_text(str(fmu), str(COMMITTED), signals, duration=2.0))
    assert yaml.safe_load(sc.read_text())["devices"] == ["csc", "svc", "cps"]
    ros = interarea("run", sc, "-o", tmp_path / "ros.mcap", "--domain-id", dom, "--no-progress", dom=dom,
                    timeout=300)
    assert ros.returncode == 0, ros.stderr
    ref = interarea("run", sc, "--no-ros", "-o", tmp_path / "ref.mcap", "--no-progress", dom=dom)
    assert ref.returncode == 0, ref.stderr
    a, b = read_recording(tmp_path / "ros.mcap"), read_recording(tmp_path / "ref.mcap")
    assert a.metadata["run"]["link"] == "ros2 lockstep"
    assert_matches_reference(a, b)
    for dev in ("csc", "svc", "cps"):
        t, u = a.series(f"/{dev}/command")
        before = np.abs(u[t < npcc_study.FAULT_TIME])
        after = np.abs(u[t > npcc_study.FAULT_TIME + npcc_study.FAULT_DURATION])
        assert before.max() < 1e-6 and after.max() > 1e-4, dev


def test_the_committed_report_names_the_data_change_and_the_sample():
    text = (REPO / "docs" / "npcc" / "report.md").read_text()
    assert "KE = 0.2" in text and "Validation sample" in text
    assert Path(REPO / "docs" / "npcc" / "fault_scenario.yaml").is_file()
