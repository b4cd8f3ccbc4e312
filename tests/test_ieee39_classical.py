"""The IEEE 39-bus classical-machine case (design/grid/ieee39.py) against ANDES on the same files.

ANDES is the oracle and the source: the shipped RAW + DYR pair is what the writer makes from
ANDES' ieee39.raw and ieee39_full.xlsx, the imported case is what the importer makes of the pair,
and ANDES reading the pair itself gives the power flow, the swing modes and a fault's rotor
angles that the project's power flow and plant FMU must reproduce (issue 17's bars, as for NPCC:
1e-6 pu; 1e-3 Hz and 0.002 in damping ratio; 1 deg for 5 s after a fault).
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment
from test_psse_import import deviations

from interarea.core.errors import UserError
from interarea.design.grid.case import load_case
from interarea.design.grid.ieee39 import (
    CLASSICAL_DYR,
    CLASSICAL_RAW,
    IEEE39_CASE,
    IEEE39_FACTS,
    IEEE39_NAME,
    IEEE39_SOURCE,
    andes_sources,
    check_against_spreadsheet,
    write_classical_files,
)
from interarea.design.grid.powerflow import solve_power_flow
from interarea.design.grid.psse import import_psse, source_network
from interarea.design.linear.linearize import linearize_fmu
from interarea.plant_fmu.builder import build_fmu, state_layout
from interarea.plant_fmu.instance import FmuInstance

import andes_npcc as oracle  # imports andes only when a function runs

FREQ_TOL_HZ = 1e-3
ZETA_TOL = 2e-3
ANGLE_TOL_DEG = 1.0
BAND_HZ = (0.1, 2.0)
#: ANDES on the classical pair, the machines named by the imported case.
IEEE39 = oracle.OracleGrid(files=lambda: (CLASSICAL_RAW, CLASSICAL_DYR), case=IEEE39_CASE)
#: A bolted fault at bus 16 (the hub between the southern generators and the rest), 0.1-0.2 s.
FAULT = (16, 0.1, 0.2)
#: The FMU's communication interval of the fault run, s (its RK4 step is its default, 5 ms).
FAULT_OUTPUT_STEP = 0.01


@pytest.fixture(scope="module")
def andes():
    return pytest.importorskip("andes", reason="andes (the IEEE 39-bus source files and oracle) is not installed")


@pytest.fixture(scope="module")
def written(andes, tmp_path_factory):
    """The pair written afresh from ANDES' copies, under the shipped files' names."""
    d = tmp_path_factory.mktemp("ieee39")
    raw, dyr = d / CLASSICAL_RAW.name, d / CLASSICAL_DYR.name
    worst = write_classical_files(raw, dyr)
    return raw, dyr, worst


def test_the_shipped_files_and_case_are_what_the_writer_and_importer_make(andes, tmp_path, capsys):
    from interarea.design.grid.ieee39 import main

    assert main(["-o", str(tmp_path / "case.toml"), "--source-dir", str(tmp_path)]) == 0
    assert (tmp_path / CLASSICAL_RAW.name).read_text() == CLASSICAL_RAW.read_text(), \
        "design/grid/cases/source/ieee39_classical.raw is stale: run python -m interarea.design.grid.ieee39"
    assert (tmp_path / CLASSICAL_DYR.name).read_text() == CLASSICAL_DYR.read_text()
    assert (tmp_path / "case.toml").read_text() == IEEE39_CASE.read_text(), \
        "design/grid/cases/ieee39_classical.toml is stale: run python -m interarea.design.grid.ieee39"
    err = capsys.readouterr().err
    said = re.search(r"ANDES reads back the spreadsheet's values to (\S+)\n", err)
    assert said and float(said.group(1)) <= 1e-9, err
    assert "39 buses, 46 branches, 10 machines, 10 GENCLS, 0 IEEEX1, 10 TGOV1" in err


def test_the_written_pair_imports_with_ten_classical_machines_and_governors(written):
    raw, dyr, worst = written
    assert worst <= 1e-9
    imported = import_psse(raw, dyr, name=IEEE39_NAME, source=IEEE39_SOURCE, facts=IEEE39_FACTS)
    assert imported.counts["GENCLS"] == 10 and imported.counts["TGOV1"] == 10 and imported.counts["IEEEX1"] == 0
    assert imported.case.csc is not None and imported.case.svc is not None and imported.case.cps is not None


def test_the_pair_keeps_the_raw_network_and_takes_the_spreadsheet_loads(andes, written):
    raw, dyr, _ = written
    source_raw, _ = andes_sources()
    written_grid = oracle.OracleGrid(files=lambda: (raw, dyr), case=IEEE39_CASE)
    ours = oracle.load_npcc(grid=written_grid)
    theirs = andes.load(str(source_raw), no_output=True, default_config=True)
    for model, keys in (("Bus", ("idx", "Vn", "area")), ("Line", ("bus1", "bus2", "r", "x", "b", "tap", "phi")),
                        ("Shunt", ("bus", "g", "b"))):
        a, b = getattr(ours, model), getattr(theirs, model)
        for k in keys:
            assert np.array_equal(np.asarray(getattr(a, k).v, dtype=float), np.asarray(getattr(b, k).v, dtype=float)), \
                (model, k)
    q7 = dict(zip(ours.PQ.bus.v, ours.PQ.q0.v))[7]
    assert q7 == pytest.approx(0.84)           # the RAW's 840 Mvar at bus 7 is the spreadsheet's 84
    assert ours.PV.n + ours.Slack.n == 10       # the RAW's four wind plants are not written


def test_a_pair_that_differs_from_the_spreadsheet_is_refused(written, tmp_path):
    raw, dyr, _ = written
    _, xlsx = andes_sources()
    edited = tmp_path / raw.name
    text = raw.read_text()
    line = next(ln for ln in text.splitlines() if ln.startswith("7,"))
    fields = line.split(",")
    fields[6] = str(float(fields[6]) + 1e-3)    # 1 kvar more at bus 7
    edited.write_text(text.replace(line, ",".join(fields)))
    with pytest.raises(UserError, match="loads at bus 7 differs"):
        check_against_spreadsheet(edited, dyr, xlsx)


def test_power_flow_equals_andes(andes):
    dv, da = deviations(source_network(load_case(IEEE39_CASE)), oracle.load_npcc(grid=IEEE39))
    assert dv < 1e-6, f"|V| differs from ANDES' PFlow by {dv:.2e} pu"
    assert da < 1e-6, f"angles differ from ANDES' PFlow by {da:.2e} rad"


def _band(lam):
    f = lam.imag / (2 * np.pi)
    return lam[(f >= BAND_HZ[0]) & (f <= BAND_HZ[1])]


def test_swing_modes_equal_andes_eig(andes, tmp_path):
    # ANDES turns the PQ loads into impedances at EIG initialization: constant-impedance loads here.
    case = source_network(load_case(IEEE39_CASE)).with_load_model("ci")
    lin = linearize_fmu(build_fmu(solve_power_flow(case), tmp_path / "ieee39.fmu"), ["bus_16.V"], inputs=[])
    eig = oracle.andes_eig(grid=IEEE39)
    assert lin.n_states == eig.n_dae_states == 40   # per machine delta, omega and TGOV1's two states
    ref, ours = _band(eig.eigenvalues), _band(np.linalg.eigvals(lin.a))
    assert len(ref) == len(ours) == 9            # one swing mode per machine but the one at rest
    rows, cols = linear_sum_assignment(np.abs(ref[:, None] - ours[None, :]))
    a, b = ref[rows], ours[cols]
    assert np.max(np.abs(a.imag - b.imag)) / (2 * np.pi) < FREQ_TOL_HZ
    assert np.max(np.abs(-a.real / np.abs(a) + b.real / np.abs(b))) < ZETA_TOL


def test_a_bolted_fault_swings_the_rotors_as_andes_tds_does(andes, tmp_path):
    case = source_network(load_case(IEEE39_CASE)).with_load_model("ci")
    fmu = build_fmu(solve_power_flow(case), tmp_path / "ieee39_fault.fmu")
    bus, t_on, t_clear = FAULT
    machines = [m["machine"] for m in case.machines]
    names = [f"G{m}.delta_abs" for m in machines]
    times, rows = [0.0], []
    with FmuInstance(fmu, "cs", "ieee39-fault") as inst:
        inst.initialize({"sched.fault_bus": bus, "sched.fault_start": t_on,
                         "sched.fault_duration": t_clear - t_on, "fault.X": 1e-4})
        rows.append(inst.get(names))
        for k in range(round(5.0 / FAULT_OUTPUT_STEP)):
            inst.do_step(k * FAULT_OUTPUT_STEP, FAULT_OUTPUT_STEP)
            times.append((k + 1) * FAULT_OUTPUT_STEP)
            rows.append(inst.get(names))
    x = np.array(rows)
    reference = oracle.reference_machine(oracle.load_npcc(grid=IEEE39), IEEE39)
    ours = np.degrees(x - x[:, [machines.index(reference)]])
    _, angles = oracle.andes_fault_run(bus, t_on, t_clear, times=times, grid=IEEE39)
    theirs = np.column_stack([angles[m] for m in machines])
    assert np.ptp(theirs, axis=0).max() > 20.0, "the fault is a test of the dynamics: rotors swing"
    err = np.abs(ours - theirs)
    k, j = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() < ANGLE_TOL_DEG, f"G{machines[j]} at {times[k]:.2f} s: {err[k, j]:.3f} deg"


def test_the_angle_reference_is_the_machine_at_the_slack_bus():
    from interarea.design.grid.psse import NPCC_CASE
    from interarea.design.linear.plant import reference_machine

    assert reference_machine(load_case()) == "G13"        # the paper's: the NYPS swing machine
    assert reference_machine(load_case(NPCC_CASE)) == "G27"
    assert reference_machine(load_case(IEEE39_CASE)) == "G10"


def test_the_analysis_commands_take_the_imported_grid(capsys, tmp_path):
    import json

    from interarea.main import main

    out = tmp_path / "modes.json"
    assert main(["modes", "--case", str(IEEE39_CASE), "--no-plots", "--json", str(out)]) == 0
    assert "angles relative to G10" in capsys.readouterr().out
    rec = json.loads(out.read_text())
    fmu_states = len(state_layout(solve_power_flow(load_case(IEEE39_CASE))))
    assert rec["n_states"] == fmu_states - 1                # less the reference machine's angle
    swings = [m for m in rec["modes"] if 0.1 <= m["freq_hz"] <= 2.0 and m["mech_share"] > 0.5]
    assert len(swings) == 9                                 # one per machine but the reference
    # No swing of 0.1-1 Hz splits WEST from EAST here: the residue ranking says so in one line.
    assert main(["residues", "--case", str(IEEE39_CASE)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("interarea residues: error: no inter-area mode at this operating point")
