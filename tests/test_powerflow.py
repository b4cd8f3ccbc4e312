"""Power flow: PYPOWER as oracle, the reference area flows, dispatch, targets, contingencies."""

from __future__ import annotations

import numpy as np
import pytest

from interarea.core.errors import ConvergenceError, UserError
from interarea.design.grid.case import load_case
from interarea.design.grid.casegen import DEFAULT_CASE
from interarea.design.grid.network import DeviceSettings
from interarea.design.grid.pfreport import to_json
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point, solve_power_flow

from pypower_oracle import pypower_solve


@pytest.fixture(scope="module")
def case():
    return load_case()


@pytest.fixture(scope="module")
def base_700(case):
    return solve_operating_point(case, FlowTargets(tie_flow_mw=700.0))


def _compare_with_pypower(res, oracle):
    idx = res.case.bus_index()
    dv = max(abs(res.vm[idx[b]] - vm) for b, (vm, _) in oracle["buses"].items())
    da = max(abs(res.va_deg[idx[b]] - va) for b, (_, va) in oracle["buses"].items())
    assert dv < 1e-6, f"voltage magnitudes differ from PYPOWER by {dv:.2e} pu"
    assert da < 1e-4, f"angles differ from PYPOWER by {da:.2e} deg"
    # Branch flows too, at both ends (MW / MVAr).
    for k, i in enumerate(res.branch_index):
        br = res.case.branches[i]
        pf, qf, pt, qt = oracle["flows"][(br.from_bus, br.to_bus, br.circuit)]
        got = np.array([res.s_from[k].real, res.s_from[k].imag, res.s_to[k].real, res.s_to[k].imag]) * 100
        assert np.allclose(got, [pf, qf, pt, qt], atol=1e-4), f"flows on {br.label}"


def test_scheduled_case_matches_pypower(case):
    res = solve_operating_point(case)
    _compare_with_pypower(res, pypower_solve(DEFAULT_CASE))


def test_700mw_case_matches_pypower(base_700):
    oracle = pypower_solve(DEFAULT_CASE, gen_scale=base_700.dispatch_scale)
    _compare_with_pypower(base_700, oracle)


def test_outage_case_matches_pypower(case):
    res = solve_operating_point(case.with_outages(["8-9", "1-2:1"]))
    oracle = pypower_solve(DEFAULT_CASE, out_of_service=((8, 9, 1), (1, 2, 1)))
    _compare_with_pypower(res, oracle)


def test_other_device_settings_match_pypower(case):
    dev = DeviceSettings(kc=0.3, phi_deg=-12.0, svc_q_mvar=50.0)
    res = solve_power_flow(case, dev)
    _compare_with_pypower(res, pypower_solve(DEFAULT_CASE, kc=0.3, phi_deg=-12.0, svc_q_mvar=50.0))


def test_reference_area_flows_without_facts(case):
    """The reference README: area 5 -> NYPS ~1540, area 3 -> NYPS ~620, area 3 -> area 4 ~160,
    NETS -> NYPS ~100 MW with the data as given (no FACTS devices)."""
    res = solve_power_flow(case, DeviceSettings(kc=0.0, phi_deg=0.0, svc_q_mvar=0.0))
    flows = {k: v * 100 for k, v in res.area_flows_pu().items()}
    assert flows[(5, 2)] == pytest.approx(1540, abs=15)
    assert flows[(3, 2)] == pytest.approx(620, abs=15)
    assert flows[(3, 4)] == pytest.approx(160, abs=10)
    assert res.nets_to_nyps_mw == pytest.approx(100, abs=10)


def test_interchange_is_the_sum_of_the_three_ties(base_700):
    ties = to_json(base_700)["ties_mw"]
    assert set(ties) == {"1-2:1", "1-2:2", "1-27", "8-9"}
    assert sum(ties.values()) == pytest.approx(base_700.nets_to_nyps_mw, abs=1e-9)
    # Both circuits of 1-2 are identical, so they carry the same flow.
    assert ties["1-2:1"] == pytest.approx(ties["1-2:2"], rel=1e-12)


def test_tie_flow_700_reached(base_700):
    assert abs(base_700.nets_to_nyps_mw - 700.0) < 0.1
    assert base_700.dispatch_scale > 1.0
    # The factor really is a common factor on G1..G9: their P over the data's schedule.
    case = base_700.case
    idx = case.bus_index()
    ratios = [base_700.p_gen[idx[b]] / case.bus(b).p_gen_pu for b in case.dispatch_buses]
    assert np.allclose(ratios, base_700.dispatch_scale, rtol=1e-12)


@pytest.mark.parametrize("target", [100.0, 500.0, 900.0])
def test_tie_flow_sweep_of_table_v(case, target):
    res = solve_operating_point(case, FlowTargets(tie_flow_mw=target))
    assert abs(res.nets_to_nyps_mw - target) < 0.1


def test_power_balance(base_700):
    """Generation = load + losses: the sum of all branch-end flows is the loss."""
    case = base_700.case
    losses = sum(base_700.s_from.real) + sum(base_700.s_to.real)
    gen = base_700.p_gen.sum()
    load = sum(b.p_load_pu for b in case.buses)
    assert gen - load == pytest.approx(losses, abs=1e-9)


def test_csc_flow_target_met(case):
    res = solve_operating_point(case, FlowTargets(csc_flow_mw=-1200.0))
    p = res.branch_flow(50, 52).real * 100
    assert p == pytest.approx(-1200.0, abs=1e-3)
    assert case.csc.kc_min <= res.devices.kc <= case.csc.kc_max
    # Cross-check with PYPOWER at the kc the solver found.
    _compare_with_pypower(res, pypower_solve(DEFAULT_CASE, kc=res.devices.kc))


def test_csc_and_tie_targets_together(case):
    res = solve_operating_point(case, FlowTargets(tie_flow_mw=700.0, csc_flow_mw=-1250.0))
    assert res.nets_to_nyps_mw == pytest.approx(700.0, abs=1e-3)
    assert res.branch_flow(50, 52).real * 100 == pytest.approx(-1250.0, abs=1e-3)


def test_csc_target_out_of_reach(case):
    with pytest.raises(UserError, match=r"out of reach within kc limits.*reachable"):
        solve_operating_point(case, FlowTargets(csc_flow_mw=800.0))


def test_cps_target_on_radial_branch_refused(case):
    with pytest.raises(UserError, match="does not respond to the phase-shift angle"):
        solve_operating_point(case, FlowTargets(cps_flow_mw=-3000.0))


def test_cps_only_rotates_the_swing(case):
    """Branch 37-65 is bus 65's only connection: phi changes no flow, only angles."""
    a = solve_power_flow(case, DeviceSettings(kc=0.5, phi_deg=0.0, svc_q_mvar=117.0))
    b = solve_power_flow(case, DeviceSettings(kc=0.5, phi_deg=10.0, svc_q_mvar=117.0))
    assert np.allclose(a.s_from, b.s_from, atol=1e-9)
    idx = case.bus_index()
    rot = b.va_deg - a.va_deg
    others = [i for i in range(len(case.buses)) if i != idx[65]]
    assert np.allclose(rot[others], rot[others][0], atol=1e-9)
    assert rot[idx[65]] == pytest.approx(0.0, abs=1e-12)


def test_unreachable_tie_flow_reports_iterations_and_mismatch(case):
    with pytest.raises(ConvergenceError, match=r"after \d+ iterations.*largest error [\d.]+ MW") as exc:
        solve_operating_point(case, FlowTargets(tie_flow_mw=9000.0))
    assert exc.value.iterations >= 1
    assert exc.value.mismatch > 0


def test_islanding_outage_refused(case):
    with pytest.raises(UserError, match=r"islands the network: bus\(es\) 68"):
        solve_operating_point(case.with_outages(["52-68"]))


def test_outage_spec_forms(case):
    both = case.with_outages(["1-2"])
    assert [br.in_service for br in both.branches if {br.from_bus, br.to_bus} == {1, 2}] == [False, False]
    one = case.with_outages(["2-1:2"])
    assert [br.in_service for br in one.branches if {br.from_bus, br.to_bus} == {1, 2}] == [True, False]
    with pytest.raises(UserError, match="no circuit 3"):
        case.with_outages(["1-2:3"])
    with pytest.raises(UserError, match="no branch between buses 1 and 5"):
        case.with_outages(["1-5"])
    with pytest.raises(UserError, match="not of the form"):
        case.with_outages(["one-two"])


def test_post_fault_topology_lowers_the_remaining_circuit_capacity(case, base_700):
    """With one circuit of 1-2 out, the remaining circuit carries more than before."""
    post = solve_operating_point(case.with_outages(["1-2:1"]), FlowTargets(tie_flow_mw=700.0))
    assert post.nets_to_nyps_mw == pytest.approx(700.0, abs=0.1)
    before = base_700.branch_flow(2, 1, circuit=2).real
    after = post.branch_flow(2, 1, circuit=2).real
    assert after > before


def test_non_finite_target_refused(case):
    with pytest.raises(UserError, match="not a finite number"):
        solve_operating_point(case, FlowTargets(tie_flow_mw=float("nan")))
