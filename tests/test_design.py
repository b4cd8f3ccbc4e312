"""The sequential design: its pieces, one stage on the plant FMU, and the committed design."""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest
import yaml

from interarea.core.lti import damping_ratio
from interarea.design.grid.case import load_case
from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
from interarea.design.synthesis.mixsens import mixsens_plant, paper_weights


def test_input_disturbance_adds_w1_s_g_to_t_zd():
    """With the input disturbance, the channel d_i -> z1 is w_i W1 S G (checked by python-control
    algebra on an arbitrary stabilizing controller, independently of the generalized plant)."""
    G = ct.tf([1.0, 0.5], [1.0, 0.2, 4.0])
    W1, W2 = paper_weights()
    wi = 0.7
    gp = mixsens_plant(G, W1, W2, input_disturbance=wi, eps=1e-2)
    K = ct.ss(ct.tf([-0.3], [1.0, 3.0]))
    # Close u = K y on the generalized plant (inputs [d, d_i, u], outputs [z1, z2, y]) at each
    # frequency: T = P11 + P12 K (1 - P22 K)^-1 P21 (positive feedback).

    def closed(w):
        Pw = np.asarray(gp.P(1j * w))
        k = np.asarray(K(1j * w)).item()
        return Pw[:2, :2] + Pw[:2, [2]] * k / (1 - Pw[2, 2] * k) @ Pw[[2], :2]

    def val(sys, w):
        return np.asarray(sys(1j * w)).item()

    for w in (0.3, 2.0, 6.0):
        s_w = 1.0 / (1.0 - val(G, w) * val(K, w))
        T = closed(w)
        assert T[0, 1] == pytest.approx(wi * val(gp.W1, w) * s_w * val(G, w), rel=1e-8)  # w_i W1 S G
        assert T[0, 0] == pytest.approx(val(gp.W1, w) * s_w, rel=1e-8)                  # W1 S


def test_gamma_bisection_brackets_the_lmi_optimum():
    """On a regular problem (W2 + constant), bisection on feasibility lands within its tolerance
    above the directly minimized gamma."""
    from interarea.design.synthesis.lmi_hinf import lmi_hinf, lmi_hinf_bisection

    G = ct.tf([2.0], [1.0, 0.4, 9.0])
    W1, W2 = paper_weights()
    gp = mixsens_plant(G, W1, W2 + 1e-2)
    direct = lmi_hinf(gp, backoff=0.01)
    bis = lmi_hinf_bisection(gp, rel_tol=0.01, backoff=0.01)
    assert direct.gamma_opt <= bis.gamma_opt * (1 + 1e-6)
    assert bis.gamma_opt <= direct.gamma_opt * 1.02
    assert bis.hinf_norm <= bis.gamma_opt * 1.01 * (1 + 1e-3)


def test_damping_shortfall_definition():
    from interarea.design.procedure.sequential import damping_shortfall

    lam = complex(-0.1, 3.0)  # zeta ~ 0.0333, |lambda| ~ 3.0017
    target = 4.0 / (12.0 * abs(lam))
    assert damping_shortfall(np.array([lam]), 12.0) == pytest.approx(target - 0.1 / abs(lam))
    well = complex(-1.0, 3.0)
    assert damping_shortfall(np.array([well]), 12.0) == 0.0


@pytest.fixture(scope="module")
def one_stage():
    """The CSC stage of the design on the 700 MW plant, one W2 scale (fast settings)."""
    from interarea.design.linear.plant import PAPER_SIGNALS, linear_plant, post_fault_point
    from interarea.design.procedure.sequential import DesignOptions, sequential_design

    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    outs = sorted(set(PAPER_SIGNALS.values()))
    pre = linear_plant(op, outs, check=False)
    post = linear_plant(post_fault_point(op), outs, check=False)
    opts = DesignOptions(sequence=("csc",), effort_scales=(1.0,))
    return op, pre, post, sequential_design(pre, post, op.case, opts)


def test_csc_stage_damps_its_target_mode_on_the_full_plant(one_stage):
    from interarea.design.linear.closedloop import close_loop

    op, pre, post, res = one_stage
    st = res.stages[0]
    K = st.controller
    # Independent closed loop: the plant model with the loop closed by close_loop, eigenvalues
    # by numpy; compare with the open loop's target mode.
    for lin in (pre, post):
        cl = close_loop(lin, "csc.u_ss", st.signal, K, "K_csc")
        ev = np.linalg.eigvals(cl.a)
        assert np.max(ev.real) < 1e-8, "closed loop unstable"
    lam_open = res.open_modes_pre[st.target_mode - 1]
    lam_closed = st.modes_pre[st.target_mode - 1]
    assert damping_ratio(lam_closed) > damping_ratio(lam_open) + 0.02
    # The continued eigenvalue is an eigenvalue of the closed loop.
    cl = close_loop(pre, "csc.u_ss", st.signal, K, "K_csc")
    assert np.min(np.abs(np.linalg.eigvals(cl.a) - lam_closed)) < 1e-6 * abs(lam_closed)


def test_csc_stage_controller_runs_at_the_co_simulation_step(one_stage):
    """The controller the design writes passes the node's own pole check at 10 ms, and the
    file it writes is read by the nodes' loader."""
    from interarea.controllers.discrete import REFUSE_PH, check_step
    from interarea.controllers.spec import parse_controller_text
    from interarea.design.procedure.report import controller_file_dict

    op, pre, post, res = one_stage
    st = res.stages[0]
    poles = np.linalg.eigvals(np.asarray(st.controller.A)) if st.controller.nstates else np.zeros(0)
    assert np.all(np.abs(poles) * 0.01 <= REFUSE_PH + 1e-9)
    data = controller_file_dict(res, op, {"method": "test"})
    cf = parse_controller_text(yaml.safe_dump(data), "<test>")
    spec = cf.spec("csc")
    assert spec.input == "line_50_51.P" and spec.output == "csc.u_ss"
    check_step(spec, 0.01)  # raises if a pole is beyond the step
    # The file's state space is the designed controller (same frequency response).
    Kf = ct.ss(spec.A, spec.B, spec.C, spec.D)
    for w in (0.5, 3.0, 20.0):
        assert np.asarray(Kf(1j * w)).item() == pytest.approx(np.asarray(st.controller(1j * w)).item(), rel=1e-9)


def test_committed_design_is_current_and_its_claims_hold():
    """docs/design/controllers.yaml matches the current sources (so make demo reuses it), and its
    closed loop, recomputed here from a fresh linearization, has the modes design.json reports."""
    import json

    from interarea.controllers.spec import load_controller_file
    from interarea.design.linear.closedloop import close_loops
    from interarea.design.linear.plant import linear_plant
    from interarea.design.procedure.design_run import COMMITTED_DESIGN, design_input_hash
    from interarea.design.procedure.sequential import DesignOptions

    cf = load_controller_file(COMMITTED_DESIGN / "controllers.yaml")
    prov = cf.provenance
    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    opts = DesignOptions(**{k: (tuple(v) if isinstance(v, list) else v)
                            for k, v in prov["options"].items()})
    assert prov["input_hash"] == design_input_hash(op, opts), \
        "docs/design is stale: run `interarea design --out-dir docs/design --force`"
    signals = sorted({s.input for s in cf.controllers.values()})
    lin = linear_plant(op, signals, check=False)
    ctrls = {d: (s.input, ct.ss(s.A, s.B, s.C, s.D) if s.order else ct.ss([], [], [], s.D))
             for d, s in cf.controllers.items()}
    cl = close_loops(lin, ctrls)
    ev = np.linalg.eigvals(cl.a)
    assert np.max(ev.real) < 1e-8
    rec = json.loads((COMMITTED_DESIGN / "design.json").read_text())
    # The file holds the retuned controllers when the design retuned, else the last stage's.
    if rec.get("retune"):
        final = next(p for p in rec["retune"]["points"] if p["scenario"] == "700 MW")["modes"]
    else:
        final = rec["stages"][-1]["pre_fault"]
    for m in final:
        lam = complex(m["real"], m["imag"])
        assert np.min(np.abs(ev - lam)) < 1e-5 * abs(lam)
    # And the damping the design claims: every reported inter-area mode of the final loop
    # better damped than the least damped open-loop inter-area mode.
    worst_open = min(x["damping_ratio"] for x in rec["open_loop"]["pre_fault"])
    assert min(m["damping_ratio"] for m in final) > worst_open
    assert math.isfinite(rec["seconds"])
