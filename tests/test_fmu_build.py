"""The plant FMU: packaging, variables, initialization, flat run, network equations, errors, limits.

Expected values come from the power flow (design/powerflow.py) and the
network model of design/network.py, computed independently of the C code.
"""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from interarea.design.grid.network import DeviceSettings, build_ybus

from fmu_fixtures import FAULT, Instance, fmu700, md700, op700  # noqa: F401  (fixtures)


def test_validate_fmu_reports_no_problem(fmu700):
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu700) == []


def test_package_layout(fmu700):
    with zipfile.ZipFile(fmu700) as z:
        names = set(z.namelist())
    assert "modelDescription.xml" in names
    assert "resources/operating_point.txt" in names
    assert any(n.startswith("binaries/") and n.endswith("NetsNyps68.so") for n in names)
    for src in ("sources/fmi2_glue.c", "sources/model.c", "sources/machine.c", "sources/network.c"):
        assert src in names
    assert not any(n.endswith("fmi2Functions.h") for n in names), "fmi2 headers are not copied"


def test_variable_names_and_units(md700, op700):
    from interarea.plant_fmu.builder import state_layout

    v = {x.name: x for x in md700.modelVariables}
    case = op700.case
    for br in case.branches:
        assert v[f"{br.name}.in_service"].causality == "input"
        assert v[f"{br.name}.in_service"].type == "Boolean"
        for q in ("P", "Q"):
            assert v[f"{br.name}.{q}"].causality == "output" and v[f"{br.name}.{q}"].unit == "pu"
    assert "line_1_2_1.in_service" in v and "line_1_2_2.P" in v and "line_8_9.P" in v
    for b in case.buses:
        assert v[f"bus_{b.number}.V"].causality == "output"
    for m in case.machines:
        g = f"G{m['machine']}"
        assert v[f"{g}.delta"].unit == "rad" and v[f"{g}.omega"].causality == "output"
    for name in ("csc.u_ss", "svc.u_ss", "cps.u_ss"):
        assert v[name].causality == "input" and v[name].variability == "continuous"
    assert v["fault.active"].type == "Boolean" and v["fault.bus"].type == "Integer"
    assert v["cps.phi"].unit == "rad" and v["cps.u_ss"].unit == "rad"
    assert v["solver.step_size"].causality == "parameter"
    # continuous states: named, in the layout's order, each with its derivative
    states = [u.variable.name for u in md700.derivatives]
    layout = state_layout(op700)
    assert len(states) == md700.numberOfContinuousStates == len(layout) == 129
    assert [u.variable.derivative.name for u in md700.derivatives] == [s.name for s in layout]
    assert [v[s.name].unit for s in layout] == [s.unit for s in layout]
    assert states[0] == "der(G1.delta_abs)" and states[2] == "der(G1.E_q_t)"


def test_operating_point_resource_round_trips(fmu700, op700):
    with zipfile.ZipFile(fmu700) as z:
        text = z.read("resources/operating_point.txt").decode()
    rows = [ln.split() for ln in text.splitlines() if ln.startswith("bus ")]
    v = np.array([complex(float(r[4]), float(r[5])) for r in rows])
    assert np.array_equal(v, op700.v)


def test_derivatives_vanish_at_t0(fmu700):
    inst = Instance(fmu700, "me")
    try:
        nx = inst.md.numberOfContinuousStates
        dx = np.array(inst.fmu.getReal([inst.vr(u.variable.name) for u in inst.md.derivatives]))
        assert len(dx) == nx
        assert np.max(np.abs(dx)) < 1e-8
    finally:
        inst.close()


@pytest.mark.parametrize("variant", ["motor+cp", "cc"])
def test_derivatives_vanish_at_t0_other_load_models(variant, tmp_path):
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.plant_fmu.builder import build_fmu

    case = load_case()
    case = case.with_load_model("cp").with_motor(True) if variant == "motor+cp" else case.with_load_model("cc")
    op = solve_operating_point(case, FlowTargets(tie_flow_mw=700))
    path = build_fmu(op, tmp_path / "v.fmu")
    inst = Instance(str(path), "me")
    try:
        dx = inst.get([u.variable.name for u in inst.md.derivatives])
        assert len(dx) == (132 if variant == "motor+cp" else 129)
        assert np.max(np.abs(dx)) < 1e-8
        # and the network it solves (with the load iteration) gives the power-flow voltages
        got = inst.get([f"bus_{b.number}.V" for b in op.case.buses])
        assert np.max(np.abs(got - np.abs(op.v))) < 1e-8
    finally:
        inst.close()


def test_t0_line_flows_equal_power_flow(fmu700, op700):
    inst = Instance(fmu700, "cs")
    try:
        case = op700.case
        for k, i in enumerate(op700.branch_index):
            br = case.branches[i]
            p, q = inst.get([f"{br.name}.P", f"{br.name}.Q"])
            assert abs(p - op700.s_from[k].real) < 1e-6, br.name
            assert abs(q - op700.s_from[k].imag) < 1e-6, br.name
        vm = inst.get([f"bus_{b.number}.V" for b in case.buses])
        assert np.max(np.abs(vm - np.abs(op700.v))) < 1e-9
        kc, b, phi = inst.get(["csc.kc", "svc.B", "cps.phi"])
        assert kc == pytest.approx(0.5) and phi == pytest.approx(math.radians(10.0))
        assert b == pytest.approx(op700.svc_b_pu, rel=1e-12)
    finally:
        inst.close()


def test_flat_run_10s_stays_at_operating_point(fmu700, md700, op700):
    from fmpy import simulate_fmu

    names = [v.name for v in md700.modelVariables if v.name.startswith("G") and v.name.endswith(".delta")]
    lines = [f"{br.name}.P" for br in op700.case.branches]
    r = simulate_fmu(fmu700, fmi_type="CoSimulation", stop_time=10.0, output_interval=0.5,
                     output=names + lines)
    for n in names:
        assert np.max(np.abs(r[n] - r[n][0])) < 1e-6, n
    for n in lines:
        assert np.max(np.abs(r[n] - r[n][0])) < 1e-6, n


def test_model_exchange_flat_run_with_cvode(fmu700):
    from fmpy import simulate_fmu

    r = simulate_fmu(fmu700, fmi_type="ModelExchange", solver="CVode", stop_time=2.0,
                     output_interval=0.5, output=["G1.delta", "line_8_9.P"])
    assert np.ptp(r["G1.delta"]) < 1e-6 and np.ptp(r["line_8_9.P"]) < 1e-6


def test_network_equations_hold_during_transient(fmu700, op700):
    """Mid-swing after the fault, the FMU's bus voltages satisfy Kirchhoff's current law of the
    Ybus built by design/network.py at the FMU's own kc and phi, with its loads and SVC."""
    inst = Instance(fmu700, "cs", FAULT)
    try:
        inst.step(3.0)
        case = op700.case.with_outages(["1-2:1"])
        vm = inst.get([f"bus_{b.number}.V" for b in case.buses])
        va = inst.get([f"bus_{b.number}.angle" for b in case.buses])
        v = vm * np.exp(1j * va)
        kc, bsvc, phi = inst.get(["csc.kc", "svc.B", "cps.phi"])
        assert abs(kc - 0.5) < 1e-3 and abs(bsvc - op700.svc_b_pu) > 1e-3  # the SVC is regulating
        ybus, _ = build_ybus(case, DeviceSettings(kc=kc, phi_deg=math.degrees(phi), svc_q_mvar=0.0))
        idx = case.bus_index()
        v0 = np.abs(op700.v)
        yload = np.array([complex(b.p_load_pu, -b.q_load_pu) for b in case.buses]) / v0**2
        i_net = ybus @ v + yload * v
        i_net[idx[case.svc.bus]] += 1j * bsvc * v[idx[case.svc.bus]]
        gen_rows = {idx[m["bus"]]: f"G{m['machine']}" for m in case.machines}
        for i in range(len(case.buses)):
            if i in gen_rows:
                pe, qe = inst.get([f"{gen_rows[i]}.Pe", f"{gen_rows[i]}.Qe"])
                s = v[i] * np.conj(i_net[i])
                assert abs(s - complex(pe, qe)) < 1e-8, gen_rows[i]
            else:
                assert abs(i_net[i]) < 1e-8, case.buses[i].number
        # line flows recomputed from those voltages
        ba_y, ba = build_ybus(case, DeviceSettings(kc=kc, phi_deg=math.degrees(phi), svc_q_mvar=0.0))
        for k, bi in enumerate(ba.index):
            br = case.branches[bi]
            sf = v[ba.f[k]] * np.conj(ba.yff[k] * v[ba.f[k]] + ba.yft[k] * v[ba.t[k]])
            p, q = inst.get([f"{br.name}.P", f"{br.name}.Q"])
            assert abs(complex(p, q) - sf) < 1e-9, br.name
        assert inst.get(["line_1_2_1.P"])[0] == 0.0
    finally:
        inst.close()


def test_bolted_fault_grounds_the_bus_and_impedance_fault_does_not(fmu700, tmp_path):
    inst = Instance(fmu700, "cs")
    try:
        inst.set("fault.bus", 1)
        inst.set("fault.active", True)
        assert inst.get(["bus_1.V"])[0] == 0.0
        assert 0.0 < inst.get(["bus_2.V"])[0] < 0.9
        inst.step(0.05)
        inst.set("fault.active", False)
        assert inst.get(["bus_1.V"])[0] > 0.8
    finally:
        inst.close()
    inst = Instance(fmu700, "cs", {"fault.X": 0.05})
    try:
        inst.set("fault.active", True)
        v = inst.get(["bus_1.V"])[0]
        assert 0.05 < v < 0.9
    finally:
        inst.close()


def test_device_limits_hold_under_absurd_commands(fmu700, op700):
    case = op700.case
    inst = Instance(fmu700, "cs")
    try:
        lines = [f"{br.name}.P" for br in case.branches]
        for sign, (kc_lim, b_lim, phi_lim) in ((1.0, (case.csc.kc_max, case.svc.B_max, case.cps.phi_max_deg)),
                                              (-1.0, (case.csc.kc_min, case.svc.B_min, case.cps.phi_min_deg))):
            for n in ("csc.u_ss", "svc.u_ss", "cps.u_ss"):
                inst.set(n, sign * 1e6)
            for _ in range(20):
                inst.step(0.05)
                kc, b, phi = inst.get(["csc.kc", "svc.B", "cps.phi"])
                assert case.csc.kc_min <= kc <= case.csc.kc_max
                assert case.svc.B_min <= b <= case.svc.B_max
                assert math.radians(case.cps.phi_min_deg) <= phi <= math.radians(case.cps.phi_max_deg)
                assert np.all(np.isfinite(inst.get(lines)))
            assert kc == kc_lim and b == b_lim and phi == pytest.approx(math.radians(phi_lim), abs=1e-15)
    finally:
        inst.close()


def test_non_finite_input_is_an_error_with_a_message(fmu700):
    inst = Instance(fmu700, "cs")
    try:
        with pytest.raises(FMICallException):
            inst.set("csc.u_ss", float("nan"))
        assert "csc.u_ss" in inst.last_error() and "not finite" in inst.last_error()
        with pytest.raises(FMICallException):
            inst.set("svc.u_ss", float("inf"))
        assert "svc.u_ss" in inst.last_error()
        # the instance is still usable and unchanged
        inst.step(0.1)
        assert np.isfinite(inst.get(["G1.delta"])[0])
        assert inst.get(["csc.u_ss"])[0] == 0.0
    finally:
        inst.close()


@pytest.mark.parametrize("name,value,needle", [
    ("solver.step_size", -0.01, "solver.step_size"),
    ("solver.step_size", 5.0, "solver.step_size"),
    ("fault.R", -1.0, "fault.R"),
    ("sched.fault_duration", -0.1, "sched.fault_duration"),
])
def test_bad_parameters_are_errors(fmu700, name, value, needle):
    inst = Instance(fmu700, "cs", {name: value}, init=False)
    try:
        with pytest.raises(FMICallException):
            inst.fmu.exitInitializationMode()
        assert needle in inst.last_error()
    finally:
        inst.close()


def test_bad_names_and_buses_are_errors(fmu700):
    inst = Instance(fmu700, "cs", init=False)
    try:
        with pytest.raises(FMICallException):
            inst.set("sched.trip_line", "line_1_99")
        assert "line_1_99" in inst.last_error()
        with pytest.raises(FMICallException):
            inst.set("sched.fault_bus", 999)
        assert "999" in inst.last_error()
        inst.fmu.exitInitializationMode()
        with pytest.raises(FMICallException):
            inst.set("fault.bus", 0)
        assert "fault.bus" in inst.last_error()
        with pytest.raises(FMICallException):
            inst.fmu.doStep(0.0, -1.0)
        with pytest.raises(FMICallException):
            inst.set("solver.step_size", 0.001)   # parameters are fixed after initialization
    finally:
        inst.close()


def test_islanding_opening_is_an_error(fmu700):
    inst = Instance(fmu700, "cs")
    try:
        with pytest.raises(FMICallException):
            inst.set("line_52_68.in_service", False)
        msg = inst.last_error()
        assert "line_52_68" in msg and "68" in msg and "G16" in msg
        # refused: the branch stays in service and the run goes on
        assert inst.fmu.getBoolean([inst.vr("line_52_68.in_service")]) == [True]
        inst.step(0.1)
        assert abs(inst.get(["line_52_68.P"])[0]) > 1.0
        # a non-islanding opening is accepted, and its flow goes to zero
        inst.set("line_8_9.in_service", False)
        inst.step(0.1)
        assert inst.get(["line_8_9.P"])[0] == 0.0
    finally:
        inst.close()


def test_scheduled_islanding_is_a_step_error(fmu700):
    inst = Instance(fmu700, "cs", {"sched.trip_line": "line_52_68", "sched.trip_time": 0.05})
    try:
        with pytest.raises(FMICallException):
            inst.step(0.1)
        assert "line_52_68" in inst.last_error() and "G16" in inst.last_error()
    finally:
        inst.close()


def test_fmu_state_save_restore_and_serialize(fmu700):
    inst = Instance(fmu700, "cs", FAULT)
    try:
        inst.step(0.9)
        saved = inst.fmu.getFMUstate()
        blob = inst.fmu.serializeFMUstate(saved)
        inst.step(0.5)
        a = inst.get(["G1.delta", "line_8_9.P"])
        inst.fmu.setFMUstate(saved)
        inst.t = 0.9
        inst.step(0.5)
        b = inst.get(["G1.delta", "line_8_9.P"])
        assert np.array_equal(a, b)
        restored = inst.fmu.deSerializeFMUstate(blob)
        inst.fmu.setFMUstate(restored)
        inst.t = 0.9
        inst.step(0.5)
        assert np.array_equal(a, inst.get(["G1.delta", "line_8_9.P"]))
        inst.fmu.freeFMUstate(saved)
        inst.fmu.freeFMUstate(restored)
    finally:
        inst.close()


def test_derivatives_are_smooth_for_finite_differences(fmu700):
    """Central differences at two step sizes agree: no inner iteration noise."""
    from ctypes import c_double

    inst = Instance(fmu700, "me")
    try:
        nx = inst.md.numberOfContinuousStates
        x0 = (c_double * nx)()
        inst.fmu.getContinuousStates(x0, nx)
        x0 = np.array(x0)

        def f(x):
            inst.fmu.setContinuousStates((c_double * nx)(*x), nx)
            out = (c_double * nx)()
            inst.fmu.getDerivatives(out, nx)
            return np.array(out)

        for j in (0, 2, 7, nx - 1):   # G1 angle, G1 E'q, G2 speed, CPS angle
            cols = []
            for h in (1e-5, 1e-6):
                e = np.zeros(nx)
                e[j] = h
                cols.append((f(x0 + e) - f(x0 - e)) / (2 * h))
            scale = max(1.0, np.max(np.abs(cols[0])))
            assert np.max(np.abs(cols[0] - cols[1])) < 1e-5 * scale
    finally:
        inst.close()


def test_compiled_binary_is_cached(op700, tmp_path):
    from interarea.plant_fmu.builder import compile_model

    lib = compile_model()
    mtime = lib.stat().st_mtime_ns
    assert compile_model() == lib and lib.stat().st_mtime_ns == mtime


def test_cli_fmu_build(tmp_path, capsys):
    from interarea.main import main

    out = tmp_path / "cli.fmu"
    assert main(["fmu", "build", "--tie-flow", "700", "-o", str(out)]) == 0
    assert zipfile.is_zipfile(out)
    assert "700.0 MW" in capsys.readouterr().out
    assert main(["fmu", "build", "-o", str(tmp_path / "x.zip")]) == 2
    assert main(["fmu", "build", "--step-size", "-1", "-o", str(tmp_path / "y.fmu")]) == 2
    assert not (tmp_path / "y.fmu").exists()


def test_parameter_start_values_match_the_c_defaults(fmu700, md700):
    inst = Instance(fmu700, "cs", init=False)
    try:
        for v in md700.modelVariables:
            if v.causality not in ("parameter", "input") or v.start is None:
                continue
            vr = [v.valueReference]
            if v.type == "Real":
                got = inst.fmu.getReal(vr)[0]
                assert got == float(v.start), v.name
            elif v.type == "Integer":
                assert inst.fmu.getInteger(vr)[0] == int(v.start), v.name
            elif v.type == "Boolean":
                assert bool(inst.fmu.getBoolean(vr)[0]) == (v.start in (True, "true")), v.name
            else:
                assert inst.fmu.getString(vr)[0].decode() == v.start, v.name
    finally:
        inst.close()


def test_reset_returns_to_the_operating_point(fmu700):
    inst = Instance(fmu700, "cs", FAULT)
    try:
        names = ["G1.delta", "G16.delta", "line_8_9.P", "svc.B"]
        before = inst.get(names)
        inst.step(2.0)
        assert np.max(np.abs(inst.get(names) - before)) > 1e-3
        inst.fmu.reset()
        inst.fmu.setupExperiment(startTime=0.0)
        inst.fmu.enterInitializationMode()
        inst.fmu.exitInitializationMode()
        assert np.array_equal(inst.get(names), before)
        assert inst.fmu.getString([inst.vr("sched.trip_line")])[0].decode() == ""
    finally:
        inst.close()


def test_device_equations_against_formulas_from_the_case_data(fmu700, op700):
    """Mid-swing after the fault, the FMU's derivatives of every machine, exciter, PSS and FACTS state
    equal the model's equations evaluated here from the raw case data (machine data on each machine's
    own base, converted here) and the FMU's terminal voltages."""
    case = op700.case
    inst = Instance(fmu700, "cs", FAULT)
    try:
        inst.step(1.5)
        inst.set("csc.u_ss", 0.05)
        inst.set("svc.u_ss", -0.01)
        inst.set("cps.u_ss", 0.02)
        names = [u.variable.name for u in inst.md.derivatives]
        st = [u.variable.derivative.name for u in inst.md.derivatives]
        x = dict(zip(st, inst.get(st)))
        dx = dict(zip(st, inst.get(names)))
        wb = 2 * math.pi * case.frequency_hz
        vt = {}
        for m in case.machines:
            g, zb = f"G{m['machine']}", case.base_mva / m["base_mva"]
            xd, xdp, xdpp, xq, xqp, xqpp, xl = (m[k] * zb for k in ("x_d", "x_d_t", "x_d_st", "x_q", "x_q_t",
                                                                   "x_q_st", "x_l"))
            v = inst.get([f"bus_{m['bus']}.V"])[0] * np.exp(1j * inst.get([f"bus_{m['bus']}.angle"])[0])
            vt[m["machine"]] = abs(v)
            d, w = x[f"{g}.delta_abs"], x[f"{g}.omega"]
            eqp, psikd, edp, psikq = (x[f"{g}.{k}"] for k in ("E_q_t", "psi_kd", "E_d_t", "psi_kq"))
            epp_d = (xqpp - xl) / (xqp - xl) * edp + (xqp - xqpp) / (xqp - xl) * psikq
            epp_q = (xdpp - xl) / (xdp - xl) * eqp + (xdp - xdpp) / (xdp - xl) * psikd
            epp = (epp_d + 1j * epp_q) * np.exp(1j * (d - math.pi / 2))
            i_net = (epp - v) / (1j * xdpp)
            idq = i_net * np.exp(-1j * (d - math.pi / 2))
            i_d, i_q = idq.real, idq.imag
            pe = (epp * np.conj(i_net)).real
            assert inst.get([f"{g}.Pe"])[0] == pytest.approx(pe, abs=1e-9)
            assert dx[f"{g}.delta_abs"] == pytest.approx(wb * (w - 1), abs=1e-9)
            efd = inst.get([f"{g}.Efd"])[0]
            kd = (xdp - xdpp) / (xdp - xl) ** 2
            kq = (xqp - xqpp) / (xqp - xl) ** 2
            assert dx[f"{g}.E_q_t"] == pytest.approx(
                (efd - eqp - (xd - xdp) * (i_d - kd * (psikd + (xdp - xl) * i_d - eqp))) / m["T_d0_t"], abs=1e-8)
            assert dx[f"{g}.psi_kd"] == pytest.approx((-psikd + eqp - (xdp - xl) * i_d) / m["T_d0_st"], abs=1e-8)
            assert dx[f"{g}.E_d_t"] == pytest.approx(
                (-edp + (xq - xqp) * (i_q - kq * (-psikq + (xqp - xl) * i_q + edp))) / m["T_q0_t"], abs=1e-8)
            assert dx[f"{g}.psi_kq"] == pytest.approx((-psikq + edp + (xqp - xl) * i_q) / m["T_q0_st"], abs=1e-8)
        for e in case.exciters:
            g = f"G{e['machine']}"
            if e["type"] == "dc1":
                vr, efd, rf = x[f"{g}.exc.V_R"], x[f"{g}.exc.E_fd"], x[f"{g}.exc.R_f"]
                b = math.log(e["S_E_E2"] / e["S_E_E1"]) / (e["E_2"] - e["E_1"])
                a = e["S_E_E1"] / math.exp(b * e["E_1"])
                assert dx[f"{g}.exc.E_fd"] == pytest.approx(
                    (vr - (e["K_E"] + a * math.exp(b * efd)) * efd) / e["T_E"], abs=1e-9)
                assert dx[f"{g}.exc.R_f"] == pytest.approx((e["K_F"] / e["T_F"] * efd - rf) / e["T_F"], abs=1e-9)
            else:
                assert dx[f"{g}.exc.V_TR"] == pytest.approx((vt[e["machine"]] - x[f"{g}.exc.V_TR"]) / e["T_R"],
                                                            abs=1e-9)
        p = case.pss[0]
        g = f"G{p['machine']}"
        u = p["gain"] * (x[f"{g}.omega"] - 1.0)
        assert dx[f"{g}.pss.x_w"] == pytest.approx((u - x[f"{g}.pss.x_w"]) / p["T_w"], abs=1e-9)
        kc = x["csc.kc_state"]
        assert case.csc.kc_min < kc < case.csc.kc_max
        assert dx["csc.kc_state"] == pytest.approx((op700.devices.kc + 0.05 - kc) / case.csc.T_csc, abs=1e-9)
        phi = x["cps.phi_state"]
        assert dx["cps.phi_state"] == pytest.approx((math.radians(op700.devices.phi_deg) + 0.02 - phi)
                                                    / case.cps.T_cps, abs=1e-9)
        v52 = inst.get([f"bus_{case.svc.bus}.V"])[0]
        assert dx["svc.V_m"] == pytest.approx((v52 - x["svc.V_m"]) / case.svc.T_m, abs=1e-9)
    finally:
        inst.close()


def test_swing_equation_uses_the_power_flow_dispatch(fmu700, op700):
    """d omega/dt = (Pm - Pe)/(2H), Pm the machine's power-flow generation (no loads sit at the
    generator buses), H converted from the machine base."""
    case = op700.case
    inst = Instance(fmu700, "cs", FAULT)
    try:
        inst.step(1.3)
        idx = case.bus_index()
        for m in case.machines:
            g = f"G{m['machine']}"
            H = m["H"] * m["base_mva"] / case.base_mva
            pm = op700.p_gen[idx[m["bus"]]]
            pe = inst.get([f"{g}.Pe"])[0]
            assert inst.get([f"der({g}.omega)"])[0] == pytest.approx((pm - pe) / (2 * H), abs=1e-8), g
    finally:
        inst.close()
