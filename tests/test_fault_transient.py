"""design/fault_transient.py: the linear post-fault response and its limit check.

Oracles: python-control's ``initial_response`` of the loop closed by ``feedback`` (for the
response), and the FMU read directly through fmpy (for the clearing state's mapping).
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from interarea.design.grid.case import DEVICE_OUTPUTS
from interarea.design.linear.linearize import LinearModel
from interarea.design.robustness.fault_transient import FaultTransient, TransientPeaks, limit_violation, transient_peaks


def toy_transient():
    """A 2-mode plant with one input (svc.u_ss), a signal y and the three device outputs."""
    g = ct.ss(ct.tf([1.0, 0.0], [1.0, 0.1, 9.0]) + ct.tf([0.4, 0.0], [1.0, 0.2, 25.0]))
    a, b, c = np.asarray(g.A), np.asarray(g.B), np.asarray(g.C)
    n = a.shape[0]
    rng = np.random.default_rng(5)
    c_dev = rng.normal(size=(3, n)) * 0.05
    lin = LinearModel(a=a, b=b, c=np.vstack([c, c_dev]), d=np.zeros((4, 1)), state_names=[f"x{i}" for i in range(n)],
                      input_names=["svc.u_ss"], output_names=["y", *DEVICE_OUTPUTS], x0=np.zeros(n),
                      u0=np.zeros(1), y0=np.array([0.0, 0.5, 1.0, 0.17]), step_check={}, notes=[])
    dz = rng.normal(size=n)
    tr = FaultTransient("toy", lin, dz, {"csc.kc": (0.2, 0.8), "svc.B": (-1.0, 3.0), "cps.phi": (-0.5, 0.5)},
                        {"svc": 0.1})
    return tr, g, c_dev


def test_peaks_match_python_control_initial_response():
    tr, g, c_dev = toy_transient()
    K = ct.ss(ct.tf([-0.3, 0.0], [2.0, 1.0]))            # washout-like, u = +K y (positive feedback)
    pk = transient_peaks(tr, {"svc": ("y", K)}, horizon=8.0, dt=0.01)
    # the same loop by python-control: plant with outputs [y; device outputs; u], K closed on y
    lin = tr.lin
    plant = ct.ss(lin.a, lin.b, lin.c, lin.d)
    pick_y = np.array([[1.0, 0.0, 0.0, 0.0]])              # K reads y, the first output
    K4 = ct.ss(K.A, np.asarray(K.B) @ pick_y, K.C, np.asarray(K.D) @ pick_y)
    cl = ct.feedback(plant, K4, sign=+1)                   # closed-loop states: plant then K
    t = np.arange(0.0, 8.0 + 1e-9, 0.01)
    x0 = np.concatenate([tr.dz, np.zeros(K.nstates)])
    resp = ct.initial_response(cl, T=t, X0=x0)
    y_all = np.asarray(resp.outputs)
    for i, o in enumerate(DEVICE_OUTPUTS, start=1):
        want = (lin.y0[i] + y_all[i].min(), lin.y0[i] + y_all[i].max())
        assert pk.outputs[o] == pytest.approx(want, abs=1e-9)
    xk = np.asarray(resp.states)[lin.a.shape[0]:]
    u = np.asarray(K.C) @ xk + np.asarray(K.D)[0, 0] * y_all[0]
    assert pk.commands["svc"] == pytest.approx(np.max(np.abs(u)), rel=1e-9)


def test_limit_violation_is_zero_inside_and_grows_outside():
    tr, *_ = toy_transient()
    inside = TransientPeaks({"csc.kc": (0.3, 0.7), "svc.B": (0.0, 2.0), "cps.phi": (-0.1, 0.1)}, {"svc": 0.05})
    assert limit_violation(tr, inside, 0.02) == 0.0
    # B 0.5 pu above its max less 2 % of the 4 pu span: ((3.5 - 3 + 0.08) / 4)^2; the command 0.12 of 0.1
    out = TransientPeaks({"csc.kc": (0.3, 0.7), "svc.B": (0.0, 3.5), "cps.phi": (-0.1, 0.1)}, {"svc": 0.12})
    want = ((3.5 - 3.0 + 0.02 * 4.0) / 4.0) ** 2 + ((0.12 - 0.98 * 0.1) / 0.1) ** 2
    assert limit_violation(tr, out, 0.02) == pytest.approx(want, rel=1e-12)


def test_a_diverging_response_is_an_infinite_violation_not_an_error():
    """A search's unstable candidate leaves peaks beyond what a float can square (seen on the NPCC
    case): the violation is inf, which the search can compare, instead of an OverflowError."""
    tr, *_ = toy_transient()
    huge = TransientPeaks({"csc.kc": (-1e200, 1e200), "svc.B": (0.0, 2.0), "cps.phi": (-0.1, 0.1)}, {"svc": 1e300})
    assert limit_violation(tr, huge, 0.02) == math.inf


def test_squared_excess_is_the_hinge_squared_and_inf_past_the_float_range():
    """The hinge both search objectives square (limit_violation and the retuning's sampled-loop term):
    0 at or below 0, the square above, inf where the square leaves float range (1e200 squared is
    1e400; the largest float is about 1.8e308)."""
    from interarea.design.robustness.fault_transient import squared_excess

    assert squared_excess(-3.0) == 0.0 and squared_excess(0.0) == 0.0
    assert squared_excess(0.5) == 0.25 and squared_excess(3.0) == 9.0
    assert squared_excess(1e200) == math.inf


def test_clearing_state_maps_onto_the_post_fault_model(tmp_path):
    """The 700 MW paper fault: the deviation's angle of G1 relative to G13, plus the post-fault
    equilibrium, is the FMU's own output G1.delta (relative to G13) at the clearing, run here by fmpy
    with the fault switched through the FMU's inputs rather than its schedule parameters."""
    from fmpy import simulate_fmu

    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.design.robustness.fault_transient import paper_fault_transient
    from interarea.plant_fmu.builder import build_fmu

    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    tr = paper_fault_transient(op, ["line_52_68.P"])
    lin = tr.lin
    assert set(DEVICE_OUTPUTS) <= set(lin.output_names) and tr.dz.shape == (lin.n_states,)
    fmu = build_fmu(op, tmp_path / "p.fmu")
    signals = np.array([(0.0, 1, False), (1.0, 1, True)],
                       dtype=[("time", float), ("fault.bus", np.int32), ("fault.active", np.bool_)])
    res = simulate_fmu(str(fmu), fmi_type="CoSimulation", stop_time=1.08, output_interval=0.01, input=signals,
                       output=["G1.delta", "G5.delta"])
    for g in ("G1", "G5"):
        k = lin.state_names.index(f"{g}.delta_rel_G13")
        assert tr.dz[k] + lin.x0[k] == pytest.approx(float(res[f"{g}.delta"][-1]), abs=1e-9)
        assert abs(tr.dz[k]) > 1e-4                       # the fault has moved it
    assert lin.y0[lin.output_names.index("csc.kc")] == pytest.approx(0.5, abs=1e-9)
    pk = transient_peaks(tr, {}, horizon=2.0)           # open loop: finite, no commands
    assert all(np.isfinite(v).all() for v in pk.outputs.values()) and pk.commands == {}
    # the search's balanced truncation (order 50 of ~130) against this full model, one loop closed
    from interarea.design.robustness.fault_transient import reduced_transient

    small, bound = reduced_transient(tr, 50, ["line_52_68.P"])
    assert small.lin.n_states == 50 and bound < 0.05
    K = {"svc": ("line_52_68.P", 0.05 * ct.ss(ct.tf([10.0, 0.0], [10.0, 1.0])) * ct.ss(ct.tf([1.0], [0.05, 1.0])))}
    full_pk = transient_peaks(tr, K, settle_by=13.0)
    small_pk = transient_peaks(small, K, settle_by=13.0)
    # tolerance: twice the truncation's H-infinity bound (kc, untouched by this loop, is exactly
    # 0.5 on the full model and off by a few 1e-3 on the reduced one)
    tol = 2.0 * bound
    assert tol < 0.02
    for o in DEVICE_OUTPUTS:
        assert small_pk.outputs[o] == pytest.approx(full_pk.outputs[o], abs=tol)
    assert small_pk.commands["svc"] == pytest.approx(full_pk.commands["svc"], rel=0.02)
    assert set(small_pk.settling) == set(full_pk.settling) == {"line_8_9.P", "G1.delta", "G14.delta",
                                                               "G15.delta", "G16.delta"}
    for name, (t_full, tail_full) in full_pk.settling.items():
        t_small, tail_small = small_pk.settling[name]
        assert (t_full is None) == (t_small is None)
        if t_full is not None:
            assert t_small == pytest.approx(t_full, abs=0.2)
        assert tail_small == pytest.approx(tail_full, abs=2e-3)


def test_relative_state_maps_by_name_and_refuses_the_motor():
    from dataclasses import replace

    from interarea.design.linear.linearize import relative_state

    tr, *_ = toy_transient()
    values = {"G1.delta_abs": 1.5, "G1.omega": 1.01, "G2.delta_abs": 0.25, "x3": 7.0, "G13.delta_abs": 0.5}
    plain = replace(tr.lin, state_names=["G1.delta_rel_G13", "G1.omega", "G2.delta_rel_G13", "x3"])
    z = relative_state(plain, lambda names: [values[n] for n in names])
    assert list(z) == [1.0, 1.01, -0.25, 7.0]               # angles minus G13's, the rest as read
    with_motor = replace(tr.lin, state_names=["G1.delta_rel_G13", "motor.E_re", "x2", "x3"])
    with pytest.raises(Exception, match="induction motor"):
        relative_state(with_motor, lambda names: np.zeros(len(names)))


def test_settling_prediction_of_a_damped_swing_matches_its_envelope():
    """One swing y = e^{-s t} cos(w t) on the tie 8-9 output (no loops): it last leaves the 2 % band
    within half a period before the envelope reaches 2 %, t = ln(50) / s; after ``settle_by`` its
    largest |value| relative to the first peak lies between the envelope there and half a period later."""
    from interarea.design.robustness.fault_transient import transient_peaks

    sigma, w = 0.3, 2 * math.pi * 0.5
    a = np.array([[-sigma, w], [-w, -sigma]])
    lin = LinearModel(a=a, b=np.zeros((2, 1)), c=np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]]),
                      d=np.zeros((4, 1)), state_names=["x1", "x2"], input_names=["svc.u_ss"],
                      output_names=["line_8_9.P", *DEVICE_OUTPUTS], x0=np.zeros(2), u0=np.zeros(1),
                      y0=np.array([7.0, 0.5, 1.0, 0.17]), step_check={}, notes=[])
    tr = FaultTransient("swing", lin, np.array([1.0, 0.0]), {"csc.kc": (0.2, 0.8), "svc.B": (-1.0, 3.0),
                                                              "cps.phi": (-0.5, 0.5)}, {})
    pk = transient_peaks(tr, {}, settle_by=6.0, dt=0.01)
    assert list(pk.settling) == ["line_8_9.P"]           # the only settling signal this model has
    t_settle, tail = pk.settling["line_8_9.P"]
    t_env, half = math.log(50.0) / sigma, math.pi / w
    assert t_env - half - 0.05 <= t_settle <= t_env + 0.05
    assert math.exp(-sigma * (6.0 + half)) * 0.97 <= tail <= math.exp(-sigma * 6.0) * 1.03
