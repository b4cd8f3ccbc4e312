"""The multi-model retuning (design/retune.py) on plants whose answer can be checked by hand.

Expected values are computed independently of the code under test: closed-loop poles by
python-control's ``feedback``, the retuned controller's frequency response from the formula
of the module docstring evaluated with complex arithmetic.
"""

from __future__ import annotations

import math

import control as ct
import numpy as np
import pytest

from interarea.design.linear.linearize import LinearModel
from interarea.design.procedure.retune import VALIDATION_ROWS, RetuneOptions, model_set_rows, retune
from interarea.design.robustness.paper_tables import ALL_ROWS


def two_mode_plant(f1: float, z1: float, f2: float, z2: float) -> tuple[LinearModel, ct.StateSpace]:
    """G(s) = s / (s^2 + 2 z1 w1 s + w1^2) + 0.5 s / (s^2 + 2 z2 w2 s + w2^2): two lightly damped modes
    that velocity feedback (u = -k y) damps, from the input svc.u_ss to the output y."""
    w1, w2 = 2 * math.pi * f1, 2 * math.pi * f2
    g = ct.tf([1, 0], [1, 2 * z1 * w1, w1 ** 2]) + ct.tf([0.5, 0], [1, 2 * z2 * w2, w2 ** 2])
    s = ct.ss(g)
    n = s.nstates
    lin = LinearModel(a=np.asarray(s.A), b=np.asarray(s.B), c=np.asarray(s.C), d=np.asarray(s.D),
                      state_names=[f"x{i}" for i in range(n)], input_names=["svc.u_ss"], output_names=["y"],
                      x0=np.zeros(n), u0=np.zeros(1), y0=np.zeros(1), step_check={}, notes=[])
    return lin, s


def band_damping(poles, band=(0.1, 1.0)):
    f = np.abs(np.imag(poles)) / (2 * math.pi)
    sel = (f >= band[0]) & (f <= band[1])
    return -np.real(poles[sel]) / np.abs(poles[sel])


@pytest.fixture(scope="module")
def tuned():
    models = [two_mode_plant(0.45, 0.02, 0.7, 0.03), two_mode_plant(0.5, 0.01, 0.8, 0.02)]
    base = {"svc": ("y", ct.ss([], [], [], [[-0.05]]))}   # u = +K y: negative velocity feedback
    o = RetuneOptions(zeta_target=0.15, washout=5.0)
    return models, base, o, retune(base, [(f"p{i}", m[0]) for i, m in enumerate(models)], o)


def test_retuning_reaches_the_target_damping_on_every_model(tuned):
    models, base, o, rt = tuned
    assert rt.converged, rt.message
    assert rt.objective_end < 0.05 * rt.objective_start
    K = rt.controllers["svc"][1]
    for _, g in models:
        poles = ct.feedback(g, K, sign=+1).poles()
        assert np.max(poles.real) < 0
        assert band_damping(poles).min() >= o.zeta_target - 0.01


def test_retuned_controller_is_gain_lead_lag_washout_times_the_base(tuned):
    models, base, o, rt = tuned
    p = rt.parameters["svc"]
    lo, hi = o.lead_lag_range
    assert lo <= p["t_lead"] <= hi and lo <= p["t_lag"] <= hi and p["washout"] == o.washout
    K = rt.controllers["svc"][1]
    for w in (0.01, 0.5, 3.0, 30.0):
        s = 1j * w
        want = p["gain"] * (1 + s * p["t_lead"]) / (1 + s * p["t_lag"]) * (s * o.washout / (1 + s * o.washout)) * -0.05
        assert complex(np.asarray(K(s)).item()) == pytest.approx(want, rel=1e-9)
    assert abs(ct.dcgain(K)) < 1e-12                 # the washout: no steady-state action


def test_an_evaluation_budget_stop_says_so():
    lin, _ = two_mode_plant(0.45, 0.02, 0.7, 0.03)
    rt = retune({"svc": ("y", ct.ss([], [], [], [[-0.05]]))}, [("p", lin)],
                RetuneOptions(max_evaluations=5, starts=((1.0, 1.0, 1.0),), probe_evaluations=5))
    assert not rt.converged and "stopped after" in rt.message


def test_model_set_is_the_distinct_points_of_the_tables_and_validation_is_outside_it():
    # the shipped case is all constant impedance (the paper's base), so its 700 MW row is the CI row
    key = lambda r: (r.tie_flow_mw, r.load_model or "ci", r.motor, r.outage)  # noqa: E731
    ms = model_set_rows()
    assert len({key(r) for r in ms}) == len(ms) == len({key(r) for r in ALL_ROWS}) == len(ALL_ROWS) - 1
    assert [r.scenario for r in ALL_ROWS if r not in ms] == ["CI"]
    assert not {key(r) for r in VALIDATION_ROWS} & {key(r) for r in ms}
    # with a case of mixed loads, the 700 MW row is a point of its own; with an all-CP case it is the CP row
    import copy

    from interarea.design.grid.case import load_case

    mixed = copy.deepcopy(load_case())
    mixed.buses[0].load_p_mix = (0.5, 0.5, 0.0)
    assert len(model_set_rows(case=mixed)) == len(ALL_ROWS)
    cp = [r.scenario for r in ALL_ROWS if r not in model_set_rows(case=load_case().with_load_model("cp"))]
    assert cp == ["CP"]


def test_point_check_on_the_700_mw_plant_agrees_with_python_control():
    """check_point's lowest band damping and stability against the loop closed by python-control."""
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.design.linear.plant import linear_plant
    from interarea.design.procedure.retune import check_point

    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    lin = linear_plant(op, ["line_52_68.P"], check=False)
    # washout 10 s, lag 0.05 s, K = 0.05 on the SVC (raises mode 2's damping at 700 MW)
    K = 0.05 * ct.ss(ct.tf([10.0, 0.0], [10.0, 1.0])) * ct.ss(ct.tf([1.0], [0.05, 1.0]))
    o = RetuneOptions()
    p = check_point("700 MW", lin, op.case, {"svc": ("line_52_68.P", K)}, True, o)
    poles = ct.feedback(lin.state_space(["svc.u_ss"], ["line_52_68.P"]), K, sign=+1).poles()
    poles = np.delete(poles, np.argmin(np.abs(poles)))           # the common-speed mode
    assert p.stable == bool(np.max(poles.real) < 0)
    assert p.lowest_band_zeta == pytest.approx(band_damping(poles, o.band_hz).min(), abs=1e-9)
    assert p.sampled.within_margin and len(p.modes) == 4


def test_search_model_keeps_the_channel_within_its_error_bound():
    """The reduced search plant against the full one: frequency responses by python-control, the
    classical balanced-truncation bound 2 sum(hsv) as the tolerance, and the zero mode kept exactly."""
    from interarea.design.procedure.retune import search_model

    rng = np.random.default_rng(7)
    full = ct.rss(40, 4, 3, strictly_proper=True)
    a = np.asarray(full.A) - 0.2 * np.eye(40)          # comfortably stable part
    a = np.block([[a, np.zeros((40, 1))], [rng.normal(size=(1, 40)), np.zeros((1, 1))]])  # + a zero mode
    b = np.vstack([np.asarray(full.B), rng.normal(size=(1, 3))])
    c = np.hstack([np.asarray(full.C), rng.normal(size=(4, 1))])
    lin = LinearModel(a=a, b=b, c=c, d=np.zeros((4, 3)), state_names=[f"x{i}" for i in range(41)],
                      input_names=["csc.u_ss", "svc.u_ss", "cps.u_ss"], output_names=["p", "q", "y1", "y2"],
                      x0=np.zeros(41), u0=np.zeros(3), y0=np.arange(4.0), step_check={}, notes=[])
    red, bound = search_model(lin, ["y2", "p"], 20)
    assert red.n_states == 20 and red.output_names == ["y2", "p"] and list(red.y0) == [3.0, 0.0]
    assert np.min(np.abs(np.linalg.eigvals(red.a))) < 1e-9            # the zero mode carried over
    g_full = ct.ss(a, b, c[[3, 0]], np.zeros((2, 3)))
    g_red = ct.ss(red.a, red.b, red.c, red.d)
    for w in np.logspace(-1, 2, 25):                   # away from s = 0, where both have the pole
        e = np.asarray(g_full(1j * w)) - np.asarray(g_red(1j * w))
        assert np.linalg.norm(e, 2) <= bound * (1 + 1e-6) + 1e-9
    same, zero = search_model(lin, ["p"], 0)
    assert zero == 0.0 and same.n_states == 41 and np.array_equal(same.c, c[[0]])


def test_a_fault_transient_keeps_the_command_within_its_limit():
    """With a command limit the unconstrained optimum exceeds, the retuned loop's linear response
    (recomputed here with python-control's initial_response) stays within it."""
    from dataclasses import replace

    from interarea.design.grid.case import DEVICE_OUTPUTS
    from interarea.design.robustness.fault_transient import FaultTransient

    lin, g = two_mode_plant(0.45, 0.02, 0.7, 0.03)
    n = lin.n_states
    lin = replace(lin, c=np.vstack([lin.c, np.zeros((3, n))]), d=np.zeros((4, 1)),
                  output_names=["y", *DEVICE_OUTPUTS], y0=np.array([0.0, 0.5, 1.0, 0.0]))
    dz = np.linalg.lstsq(lin.c[:1], [1.0], rcond=None)[0]          # a state with y(0) = 1
    limits = {"csc.kc": (0.2, 0.8), "svc.B": (-1.0, 3.0), "cps.phi": (-0.5, 0.5)}
    base = {"svc": ("y", ct.ss([], [], [], [[-0.05]]))}
    # the limit term is a penalty weighed against the damping terms: a floor weight of 10 keeps
    # them comparable here (the default 300 would let the damping win on this toy)
    o = RetuneOptions(zeta_target=0.3, zeta_floor=0.25, floor_weight=10.0, washout=5.0)
    free = retune(base, [("p", lin)], o)
    K_free = free.controllers["svc"][1]

    def peak_u(K):
        cl = ct.feedback(ct.ss(g), K, sign=+1)
        r = ct.initial_response(cl, T=np.arange(0.0, 8.0 + 1e-9, 0.02), X0=np.concatenate([dz, np.zeros(K.nstates)]))
        xk = np.asarray(r.states)[n:]
        return float(np.max(np.abs(np.asarray(K.C) @ xk + np.asarray(K.D)[0, 0] * np.asarray(r.outputs))))

    limit = 0.5 * peak_u(K_free)                      # half of what the damping alone would use
    tr = FaultTransient("toy", lin, dz, limits, {"svc": limit})
    held = retune(base, [("p", lin)], o, transients=[tr])
    u = peak_u(held.controllers["svc"][1])
    assert u <= (1 - o.limit_margin) * limit * 1.01
    assert held.transients[0][1].commands["svc"] == pytest.approx(u, rel=1e-3)


def test_pole_damping_moves_each_complex_pair_to_the_scaled_damping_at_the_same_frequency():
    """Against the transfer function written out by hand: K = s (s + 2) / (s^2 + 2 0.1 3 s + 9) (s + 4)."""
    from interarea.design.procedure.retune import POLE_ZETA_MAX, with_pole_damping

    K = ct.ss(ct.tf([1.0, 2.0, 0.0], np.polymul([1.0, 0.6, 9.0], [1.0, 4.0])))

    def by_hand(zeta, s):
        return s * (s + 2.0) / ((s * s + 2 * zeta * 3.0 * s + 9.0) * (s + 4.0))

    def same(m, k):
        return all(np.array_equal(np.asarray(getattr(m, x)), np.asarray(getattr(k, x))) for x in "ABCD")

    for factor, zeta in ((2.0, 0.2), (0.5, 0.05), (20.0, POLE_ZETA_MAX)):
        Kd = with_pole_damping(K, factor)
        Kd = ct.ss(Kd.A, Kd.B, Kd.C, Kd.D)
        for w in (0.1, 1.0, 3.0, 10.0):
            assert complex(np.asarray(Kd(1j * w)).item()) == pytest.approx(by_hand(zeta, 1j * w), rel=1e-9)
    assert same(with_pole_damping(K, 1.0), K)
    static = ct.ss([], [], [], [[-0.05]])
    assert same(with_pole_damping(static, 3.0), static)          # nothing to damp


def test_retuned_resonant_controller_is_the_formula_with_its_pole_damping():
    """A base controller with a lightly damped resonance: the retuned one is gain, lead-lag and
    washout times the base with its pair's damping ratio scaled by the reported factor."""
    models = [two_mode_plant(0.45, 0.02, 0.7, 0.03)]
    w0, z0 = 2 * math.pi * 0.42, 0.1
    base = {"svc": ("y", ct.ss(ct.tf([-0.05, 0.0], [1.0, 2 * z0 * w0, w0 ** 2])))}
    o = RetuneOptions(zeta_target=0.15, washout=5.0, max_evaluations=300, starts=((1.0, 1.0, 1.0),),
                      probe_evaluations=100)
    rt = retune(base, [("p", models[0][0])], o)
    p = rt.parameters["svc"]
    assert o.pole_damping_range[0] <= p["pole_damping"] <= o.pole_damping_range[1]
    z = min(z0 * p["pole_damping"], 0.95)
    K = rt.controllers["svc"][1]
    for w in (0.05, 1.0, 2.6, 20.0):
        s = 1j * w
        want = (p["gain"] * (1 + s * p["t_lead"]) / (1 + s * p["t_lag"]) * (s * o.washout / (1 + s * o.washout))
                * -0.05 * s / (s * s + 2 * z * w0 * s + w0 ** 2))
        assert complex(np.asarray(K(s)).item()) == pytest.approx(want, rel=1e-8)
