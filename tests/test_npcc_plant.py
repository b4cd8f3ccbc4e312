"""The C plant on the NPCC 140-bus, 48-machine case, against ANDES on the same PSS/E files.

ANDES 2.0 (tests/andes_npcc.py) is the oracle: it reads npcc.raw + npcc_full.dyr itself, solves
its own power flow and forms its own small-signal model and time-domain run; the plant FMU is
built from the project's import of the same files (design/grid/cases/npcc_140.toml) without the
FACTS devices the study appends (``source_network``), with constant-impedance loads as ANDES
converts them at TDS and EIG initialization.

What is compared (the tolerances of issue 17):

* the electromechanical modes of 0.1-2 Hz (ANDES' participation test, ``MECH_SHARE_MIN``),
  matched to the FMU's by assignment (not sorted order: close modes swap), within 1e-3 Hz and
  0.002 in damping ratio; with the data as shipped (no GENROU saturation) and on a variant where
  every GENROU saturates (S10 = 0.02, S12 = 0.1), whose electromechanical modes move by more
  than twice the frequency tolerance (a plant that ignored the saturation would fail);
* a bolted three-phase fault (bus 85, 0.1-0.2 s) simulated for 5 s: every rotor angle relative to
  the machine at the slack bus within 1 deg of ANDES' TDS (Newton tolerance 1e-6, step 1/120 s);
* the two pairs of machines that share a bus (23 and 54): each machine's reactive power at t = 0
  equal to what ANDES gives each generator (with ANDES' 1e-8 added to every series r and x, its
  one difference of the network, the two agree to rounding), and the initialized FMU at rest;
* capacity from the case: a case beyond the default 256 buses builds with a larger ``MAX_BUS``
  and has the same modes (radial stubs that carry no current change nothing: an exact oracle).

Module fixtures: one FMU build, two ANDES EIG runs and one ANDES fault run (about 40 s on one
core, plus one compile of the larger build).
"""

from __future__ import annotations

import copy
import dataclasses
from collections import Counter

import numpy as np
import pytest
from fmpy import read_model_description
from scipy.optimize import linear_sum_assignment

from interarea.design.grid.case import Branch, Bus, load_case
from interarea.design.grid.powerflow import solve_power_flow
from interarea.design.grid.psse import NPCC_CASE, source_network
from interarea.design.linear.linearize import linearize_fmu
from interarea.plant_fmu.builder import build_fmu, capacity_defines, default_capacity
from interarea.plant_fmu.instance import FmuInstance

import andes_npcc as oracle  # imports andes only when a function runs

pytest.importorskip("andes", reason="andes (the NPCC dynamics oracle) is not installed")

#: Issue 17's bars.
FREQ_TOL_HZ = 1e-3
ZETA_TOL = 2e-3
ANGLE_TOL_DEG = 1.0
#: The saturated variant: every GENROU's saturation at 1.0 and 1.2 pu flux.
SATURATION = (0.02, 0.1)
#: The FMU's communication interval of the fault run, s (its RK4 step is its default, 5 ms).
FAULT_OUTPUT_STEP = 0.01
#: What ANDES adds to every series r and x, pu (tests/test_psse_import.py).
ANDES_LINE_OFFSET = 1e-8
#: The machine at the slack bus 78 (oracle.reference_machine): the angle reference.
REFERENCE = 27


def _case_ci():
    return source_network(load_case(NPCC_CASE)).with_load_model("ci")


def _eigenvalues(case, path):
    fmu = build_fmu(solve_power_flow(case), path)
    lin = linearize_fmu(fmu, ["bus_85.V"], inputs=[])
    return fmu, np.linalg.eigvals(lin.a)


def _matched(reference, eigenvalues):
    """``eigenvalues`` matched one to one to ``reference`` (least total distance in the s-plane)."""
    candidates = eigenvalues[eigenvalues.imag > 0]
    rows, cols = linear_sum_assignment(np.abs(reference[:, None] - candidates[None, :]))
    assert np.array_equal(rows, np.arange(len(reference)))
    return candidates[cols]


def _freq_zeta(lam):
    lam = np.asarray(lam)
    return lam.imag / (2 * np.pi), -lam.real / np.abs(lam)


def _electromechanical(table):
    return np.array([m.eigenvalue for m in table if m.mech_share >= oracle.MECH_SHARE_MIN])


@pytest.fixture(scope="module")
def plain(tmp_path_factory):
    """(FMU, our eigenvalues, ANDES' electromechanical modes of 0.1-2 Hz) for the data as shipped."""
    fmu, lam = _eigenvalues(_case_ci(), tmp_path_factory.mktemp("npcc") / "npcc.fmu")
    return fmu, lam, oracle.andes_mode_table(eig=oracle.andes_eig())


@pytest.fixture(scope="module")
def saturated(tmp_path_factory):
    case = copy.deepcopy(_case_ci())
    for m in case.machines:
        if m["model"] == "genrou":
            m["S10"], m["S12"] = SATURATION
    _, lam = _eigenvalues(case, tmp_path_factory.mktemp("npcc-sat") / "npcc_sat.fmu")
    return lam, oracle.andes_mode_table(eig=oracle.andes_eig(oracle.load_npcc(genrou_saturation=SATURATION)))


def _assert_modes_agree(lam, table):
    ref = _electromechanical(table)
    assert len(ref) >= 30, "ANDES' electromechanical modes of 0.1-2 Hz"
    f_ref, z_ref = _freq_zeta(ref)
    f, z = _freq_zeta(_matched(ref, lam))
    worst = int(np.argmax(np.abs(f - f_ref)))
    assert np.max(np.abs(f - f_ref)) < FREQ_TOL_HZ, f"{f[worst]:.5f} Hz against ANDES' {f_ref[worst]:.5f} Hz"
    assert np.max(np.abs(z - z_ref)) < ZETA_TOL


def test_every_oscillatory_mode_of_the_band_is_there_once(plain):
    _, lam, table = plain
    f, _ = _freq_zeta(lam[lam.imag > 0])
    assert int(np.sum((f >= 0.1) & (f <= 2.0))) == len(table)


def test_electromechanical_modes_equal_andes_eig(plain):
    _, lam, table = plain
    _assert_modes_agree(lam, table)


def test_electromechanical_modes_with_genrou_saturation_equal_andes_eig(plain, saturated):
    lam_sat, table_sat = saturated
    _assert_modes_agree(lam_sat, table_sat)
    # The variant is a different model: a plant without saturation would fail the bar.
    ref = _electromechanical(plain[2])
    f_plain, _ = _freq_zeta(ref)
    f_sat, _ = _freq_zeta(_matched(ref, lam_sat))
    assert np.max(np.abs(f_sat - f_plain)) > 2 * FREQ_TOL_HZ


def test_a_bolted_fault_swings_the_rotors_as_andes_tds_does(plain):
    fmu = plain[0]
    bus, t_on, t_clear = oracle.NPCC_TEST_FAULT
    machines = [m["machine"] for m in load_case(NPCC_CASE).machines]
    names = [f"G{m}.delta_abs" for m in machines]
    n = round(5.0 / FAULT_OUTPUT_STEP)
    times, rows = [0.0], []
    with FmuInstance(fmu, "cs", "npcc-fault") as inst:
        inst.initialize({"sched.fault_bus": bus, "sched.fault_start": t_on,
                         "sched.fault_duration": t_clear - t_on, "fault.X": 1e-4})
        rows.append(inst.get(names))
        for k in range(n):
            inst.do_step(k * FAULT_OUTPUT_STEP, FAULT_OUTPUT_STEP)
            times.append((k + 1) * FAULT_OUTPUT_STEP)
            rows.append(inst.get(names))
    x = np.array(rows)
    ours = np.degrees(x - x[:, [machines.index(REFERENCE)]])
    _, andes = oracle.andes_fault_run(bus, t_on, t_clear, times=times)
    theirs = np.column_stack([andes[m] for m in machines])
    assert np.ptp(theirs, axis=0).max() > 20.0, "the fault is a test of the dynamics: rotors swing"
    err = np.abs(ours - theirs)
    k, j = np.unravel_index(np.argmax(err), err.shape)
    assert err.max() < ANGLE_TOL_DEG, f"G{machines[j]} at {times[k]:.2f} s: {err[k, j]:.3f} deg"


def test_machines_sharing_a_bus_take_andes_shares_and_start_at_rest(tmp_path):
    case = _case_ci()
    for br in case.branches:
        br.r_pu += ANDES_LINE_OFFSET
        br.x_pu += ANDES_LINE_OFFSET
    fmu = build_fmu(solve_power_flow(case), tmp_path / "npcc_offset.fmu")
    count = Counter(m["bus"] for m in case.machines)
    shared = sorted(m["machine"] for m in case.machines if count[m["bus"]] > 1)
    assert len(shared) >= 4, "NPCC has two buses with two machines each"
    system = oracle.load_npcc()
    assert system.TDS.init() is not False
    keys = oracle.machine_map(system)
    andes_q = {}
    for model in (system.GENROU, system.GENCLS):
        for k, idx in enumerate(model.idx.v):
            andes_q[keys[str(idx)].machine] = float(model.Qe.v[k])
    with FmuInstance(fmu, "me", "npcc-shares") as inst:
        inst.initialize()
        ours = dict(zip(shared, inst.get([f"G{m}.Qe" for m in shared])))
        inst.enter_continuous_time_mode(0.0)
        rest = float(np.max(np.abs(inst.derivatives())))
    for m in shared:
        assert ours[m] == pytest.approx(andes_q[m], abs=1e-9), f"G{m}"
    assert rest < 1e-8


def test_a_case_beyond_the_default_capacity_builds_larger_with_the_same_modes(plain, tmp_path):
    """A radial stub at every bus (no load, no charging: no current) doubles the buses past the
    default 256; the network's solution, so every mode, is what it was."""
    case = _case_ci()
    stubs = [Bus(number=10000 + b.number, type="PQ", area=b.area, v_pu=b.v_pu, angle_deg=b.angle_deg,
                 p_gen_pu=0.0, q_gen_pu=0.0, p_load_pu=0.0, q_load_pu=0.0, g_shunt_pu=0.0, b_shunt_pu=0.0,
                 load_p_mix=b.load_p_mix, load_q_mix=b.load_q_mix) for b in case.buses]
    lines = [Branch(b.number, 10000 + b.number, 1, 0.0, 0.01, 0.0, 1.0, 0.0) for b in case.buses]
    big = dataclasses.replace(case, buses=case.buses + stubs, branches=case.branches + lines)
    assert len(big.buses) > default_capacity()["MAX_BUS"]
    assert capacity_defines(big) == ["-DMAX_BUS=512"]
    assert capacity_defines(case) == []
    _, lam_big = _eigenvalues(big, tmp_path / "npcc_stubs.fmu")
    lam = plain[1]
    assert len(lam_big) == len(lam)
    rows, cols = linear_sum_assignment(np.abs(lam[:, None] - lam_big[None, :]))
    assert np.max(np.abs(lam[rows] - lam_big[cols])) < 1e-6


def test_a_case_without_facts_devices_builds_an_fmu_without_their_variables(plain, tmp_path):
    names_plain = {v.name for v in read_model_description(str(plain[0])).modelVariables}
    with_facts = build_fmu(solve_power_flow(load_case(NPCC_CASE)), tmp_path / "npcc_facts.fmu")
    names_facts = {v.name for v in read_model_description(str(with_facts)).modelVariables}
    for device in ("csc", "svc", "cps"):
        assert not any(n.startswith(device + ".") for n in names_plain), device
        assert f"{device}.u_ss" in names_facts, device
