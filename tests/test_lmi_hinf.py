"""LMI H-infinity synthesis against the Riccati solution (SLICOT SB10AD) and dkpy.

Expected values come from independent computations in the test itself:
python-control's ``hinfsyn`` (Riccati equations with gamma iteration),
dkpy's LMI synthesis (a different LMI code, on cvxpy), closed-loop norms by
SLICOT AB13DD and by a dense frequency sweep, and analytic bounds.
"""

from __future__ import annotations

import functools
import warnings

import control as ct
import numpy as np
import pytest

from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio
from interarea.design.synthesis.lmi_hinf import (
    LMIInfeasibleError,
    NotStabilizableError,
    SolverInaccurateError,
    SynthesisError,
    fixed_modes,
    hamiltonian_norm_below,
    lmi_hinf,
)
from interarea.design.synthesis.mixsens import mixsens_plant, modal_plant, paper_weights

VERIFY = 1e-3  # the library's claim: ||T_zd|| <= gamma_requested (1 + 1e-3)


# ---------------------------------------------------------------- plants


def two_mode():
    """Lightly damped two-mode plant (0.3 Hz, 2 %; 0.7 Hz, 4 %)."""
    G = modal_plant([(0.3, 0.02, 1 + 0.5j), (0.7, 0.04, 0.5 - 0.2j)])
    return mixsens_plant(G, ct.tf([0.5, 5.0], [1.0, 0.05]), ct.tf([1.0, 0.5], [0.01, 1.0]))


def random_10th_order():
    """Random stable 10th-order plant (fixed seed), poles shifted left of -0.5."""
    rng = np.random.default_rng(3)
    A = rng.standard_normal((10, 10))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(10)
    G = ct.ss(A, rng.standard_normal((10, 1)), rng.standard_normal((1, 10)), 0.0)
    return mixsens_plant(G, ct.tf([0.5, 2.0], [1.0, 0.02]), ct.tf([1.0, 1.0], [0.05, 1.0]))


def rhp_zero():
    """Non-minimum-phase plant: zero at s = +2."""
    G = ct.tf([-1.0, 2.0], [1.0, 3.0, 2.0]) * ct.tf([1.0], [0.1, 1.0])
    return mixsens_plant(G, ct.tf([0.5, 0.5], [1.0, 0.005]), ct.tf([1.0, 0.2], [0.02, 1.0]))


def skogestad_2_11():
    """Skogestad & Postlethwaite, Multivariable Feedback Control, Example 2.11 (S/KS)."""
    G = ct.tf([200.0], [10.0, 1.0]) * ct.tf([1.0], [0.05, 1.0]) ** 2
    M, wb, A = 1.5, 10.0, 1e-4
    return mixsens_plant(G, ct.tf([1 / M, wb], [1.0, wb * A]), 1.0)


PLANTS = {"two-mode": two_mode, "random-10": random_10th_order, "rhp-zero": rhp_zero,
          "skogestad-2.11": skogestad_2_11}


def _riccati_gamma(gp):
    return ct.hinfsyn(gp.P, gp.nmeas, gp.ncon)[2]


@functools.lru_cache(maxsize=None)
def _riccati_gamma_of(name):
    return _riccati_gamma(PLANTS[name]())


_W = np.logspace(-4, 4, 1500)


def _sweep_peak(sys, w=_W):
    """Largest singular value on a frequency grid: a lower bound of the H-inf norm."""
    resp = sys(1j * w)  # (p, m, len(w))
    resp = np.asarray(resp).reshape(sys.noutputs, sys.ninputs, -1)
    return max(np.linalg.norm(resp[:, :, k], 2) for k in range(resp.shape[2]))


def _check_result(r, gp):
    assert np.all(r.closed_loop_poles.real < 0)
    assert r.hinf_norm <= r.gamma_requested * (1 + VERIFY)
    assert r.hamiltonian_ok
    # AB13DD's norm agrees with a dense sweep (which can only under-estimate it).
    peak = _sweep_peak(gp.P.lft(r.K, nu=gp.ncon, ny=gp.nmeas))
    assert peak <= r.hinf_norm * (1 + 1e-6) and peak >= 0.99 * r.hinf_norm


# ---------------------------------------------------------------- Riccati


@pytest.mark.parametrize("name", list(PLANTS))
def test_gamma_opt_matches_riccati_hinfsyn(name):
    gp = PLANTS[name]()
    g_ric = _riccati_gamma_of(name)
    r = lmi_hinf(gp)
    assert abs(r.gamma_opt / g_ric - 1) < 0.01, (r.gamma_opt, g_ric)
    assert r.gamma_requested == pytest.approx(1.01 * r.gamma_opt)
    _check_result(r, gp)
    assert r.feedback == "positive" and r.solves[-1].status == "optimal"


def test_small_backoff_reaches_the_optimum():
    gp = rhp_zero()
    g_ric = _riccati_gamma_of("rhp-zero")
    r = lmi_hinf(gp, backoff=1e-3)
    _check_result(r, gp)
    assert r.hinf_norm <= g_ric * (1 + 3e-3)


def test_general_plant_against_dkpy_and_riccati():
    """Scherer, Gahinet & Chilali (1997) p. 907 example: not an S/KS plant (full LMI path)."""
    dkpy = pytest.importorskip("dkpy")
    ex = dkpy.example_scherer1997_p907()
    P, ny, nu = ex["P"], ex["n_y"], ex["n_u"]
    g_ric = ct.hinfsyn(P, ny, nu)[2]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        g_dk = dkpy.HinfSynLmi().synthesize(P, ny, nu)[2]
    r = lmi_hinf(P, ny, nu)
    assert "full LMI" in r.solves[0].stage
    assert abs(r.gamma_opt / g_ric - 1) < 0.01
    assert abs(r.gamma_opt / g_dk - 1) < 0.01
    assert np.all(r.closed_loop_poles.real < 0)
    assert r.hinf_norm <= r.gamma_requested * (1 + VERIFY)


def test_against_dkpy_on_mixed_sensitivity_plants():
    """dkpy's single LMI solves the two-mode plant; its bisection the RHP-zero one.

    (dkpy's plain LMI returns no controller on the other S/KS plants: their
    optimum is reached only as Y -> infinity, see the lmi_hinf docstring.)
    """
    dkpy = pytest.importorskip("dkpy")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        gp = two_mode()
        g_dk = dkpy.HinfSynLmi().synthesize(gp.P, 1, 1)[2]
        assert abs(lmi_hinf(gp).gamma_opt / g_dk - 1) < 0.01
        gp = rhp_zero()
        g_dk = dkpy.HinfSynLmiBisection().synthesize(gp.P, 1, 1)[2]
        assert abs(lmi_hinf(gp).gamma_opt / g_dk - 1) < 0.01


def test_biproper_plant_d22():
    """D22 != 0 (a plant with feedthrough): the inner loop is closed correctly."""
    G = modal_plant([(0.3, 0.02, 1 + 0.5j), (0.7, 0.04, 0.5 - 0.2j)], d=0.2)
    gp = mixsens_plant(G, ct.tf([0.5, 5.0], [1.0, 0.05]), ct.tf([1.0, 0.5], [0.01, 1.0]))
    assert np.any(np.asarray(gp.P.D)[2:, 1:])
    r = lmi_hinf(gp)
    assert abs(r.gamma_opt / _riccati_gamma(gp) - 1) < 0.01
    _check_result(r, gp)


def test_both_sign_conventions_give_the_same_optimum():
    Gs = rhp_zero().G
    W1, W2 = ct.tf([0.5, 0.5], [1.0, 0.005]), ct.tf([1.0, 0.2], [0.02, 1.0])
    rp = lmi_hinf(mixsens_plant(Gs, W1, W2, feedback="positive"))
    rn = lmi_hinf(mixsens_plant(Gs, W1, W2, feedback="negative"))
    assert rn.feedback == "negative"
    assert rp.gamma_opt == pytest.approx(rn.gamma_opt, rel=1e-3)
    # Negative feedback with K is positive feedback with -K: the loop of G and
    # -K_neg is the same loop, and it is stable.
    assert np.all(ct.feedback(Gs, -rn.K, sign=1).poles().real < 0)
    assert np.all(ct.feedback(Gs, rp.K, sign=1).poles().real < 0)


# ---------------------------------------------------------------- the paper's case


def test_paper_weights_on_a_10th_order_power_system_like_plant():
    """The issue-7 set-up: singular (D12 = 0), DF structure, slow weight poles."""
    G = modal_plant([(0.25, 0.03, 0.5 + 0.2j), (0.5, 0.05, -0.3 + 0.4j),
                     (0.65, 0.04, 0.2 - 0.1j), (0.8, 0.08, 0.3j)],
                    real_poles=[(-2.0, 1.0), (-20.0, 5.0)])
    W1, W2 = paper_weights()
    gp = mixsens_plant(G, W1, W2)
    r = lmi_hinf(gp)
    assert any("singular" in n for n in r.notes) and any("shifted" in n for n in r.notes)
    _check_result(r, gp)
    # Independent bounds on gamma_opt: W2 is 2e5 at DC, so K(0) ~ 0, S(0) ~ 1
    # and ||W1 S|| >= |W1(0)|; and adding a feedthrough 1e-3 to W2 (a regular
    # problem the Riccati solver handles) can only raise the optimum.
    w1_dc = abs(complex(np.squeeze(W1(0))))
    g_reg = _riccati_gamma(mixsens_plant(G, W1, W2 + 1e-3))
    assert w1_dc * (1 - 1e-3) <= r.gamma_opt <= g_reg * (1 + 1e-3)


def test_backoff_gives_a_slower_smaller_controller():
    G = modal_plant([(0.3, 0.03, 1 + 0.5j), (0.7, 0.05, 0.5 - 0.2j)])
    gp = mixsens_plant(G, *paper_weights())
    tight = lmi_hinf(gp, backoff=0.01)
    loose = lmi_hinf(gp, backoff=0.3)
    for r in (tight, loose):
        _check_result(r, gp)
    assert loose.controller_pole_range[1] < tight.controller_pole_range[1]
    assert loose.controller_max_coefficient < tight.controller_max_coefficient


# ---------------------------------------------------------------- pole regions


def test_min_damping_region_moves_every_closed_loop_pole():
    gp = two_mode()
    free = lmi_hinf(gp)
    assert free.min_damping < 0.15  # the optimum nearly cancels the 2 % mode
    r = lmi_hinf(gp, min_damping=0.15)
    assert np.all(damping_ratio(r.closed_loop_poles, at_origin=0.0) >= 0.15)
    assert r.region == {"min_damping": 0.15}
    assert r.gamma_opt >= free.gamma_opt * (1 - 1e-3)
    assert r.hinf_norm <= r.gamma_requested * (1 + VERIFY)


def test_max_real_part_and_max_frequency_regions():
    dkpy = pytest.importorskip("dkpy")
    ex = dkpy.example_scherer1997_p907()
    P, ny, nu = ex["P"], ex["n_y"], ex["n_u"]
    free = lmi_hinf(P, ny, nu)
    assert free.max_real_part > -2.0 and np.max(abs(free.closed_loop_poles)) > 12.0
    r = lmi_hinf(P, ny, nu, max_real_part=-2.0)
    assert np.all(r.closed_loop_poles.real < -2.0)
    r = lmi_hinf(P, ny, nu, max_frequency=12.0)
    assert np.all(abs(r.closed_loop_poles) < 12.0)


def test_region_violated_by_a_fixed_weight_pole_is_refused():
    gp = rhp_zero()  # W1 has a pole at -0.005 that no controller moves
    with pytest.raises(LMIInfeasibleError, match=r"fixed mode s = -0.005") as err:
        lmi_hinf(gp, max_real_part=-0.1)
    assert "\n" not in str(err.value)


# ---------------------------------------------------------------- bad input


def _plant(A, B1, B2, C1, C2, D11, D12, D21):
    A, B1, B2, C1, C2, D11, D12, D21 = (np.asarray(x, float) for x in (A, B1, B2, C1, C2, D11, D12, D21))
    B = np.hstack([B1, B2])
    C = np.vstack([C1, C2])
    D = np.block([[D11, D12], [D21, np.zeros((C2.shape[0], B2.shape[1]))]])
    return ct.ss(A, B, C, D)


def test_not_stabilizable_names_the_mode():
    # Mode at +1 that u does not reach.
    P = _plant(np.diag([1.0, -1.0]), [[1.0], [1.0]], [[0.0], [1.0]], [[1.0, 1.0], [0, 0]],
               [[1.0, 1.0]], [[0.0], [0.0]], [[0.0], [1.0]], [[1.0]])
    with pytest.raises(NotStabilizableError, match=r"not stabilizable: the mode at s = 1 ") as err:
        lmi_hinf(P, 1, 1)
    assert "\n" not in str(err.value)


def test_unshifted_weight_integrator_is_not_detectable():
    # G = 1/(s+1); W2 = 1/s on u, not shifted: its state is unseen by y.
    P = _plant(np.array([[-1.0, 0.0], [0.0, 0.0]]), [[0.0], [0.0]], [[1.0], [1.0]],
               [[1.0, 0.0], [0.0, 1.0]], [[1.0, 0.0]], [[1.0], [0.0]], [[0.0], [0.0]], [[1.0]])
    with pytest.raises(NotStabilizableError, match=r"not detectable: the mode at s = 0 .*eps"):
        lmi_hinf(P, 1, 1)


def test_gamma_below_the_optimum_is_infeasible():
    gp = rhp_zero()
    with pytest.raises(LMIInfeasibleError, match="infeasible") as err:
        lmi_hinf(gp, gamma=0.5 * _riccati_gamma_of("rhp-zero"))
    assert "\n" not in str(err.value)


def test_solver_stopped_early_says_so():
    with pytest.raises(SolverInaccurateError, match="did not meet its tolerance") as err:
        lmi_hinf(rhp_zero(), solver_options={"max_iter": 3})
    assert isinstance(err.value, UserError) and "\n" not in str(err.value)


@pytest.mark.parametrize("kw, message", [
    (dict(backoff=0.0), "backoff must be a positive"),
    (dict(min_damping=1.2), "min_damping must be in"),
    (dict(max_real_part=0.5), "max_real_part must be a negative"),
    (dict(gamma=-1.0), "gamma must be a positive"),
])
def test_bad_options(kw, message):
    with pytest.raises(SynthesisError, match=message):
        lmi_hinf(rhp_zero(), **kw)


def test_plain_statespace_needs_partition():
    with pytest.raises(SynthesisError, match="needs nmeas and ncon"):
        lmi_hinf(rhp_zero().P)


# ---------------------------------------------------------------- helpers


def test_hamiltonian_test_agrees_with_ab13dd():
    sys = ct.ss(ct.rss(6, 2, 2, strictly_proper=False))
    A = np.asarray(sys.A) - (np.max(np.linalg.eigvals(sys.A).real) + 0.1) * np.eye(6)
    sys = ct.ss(A, sys.B, sys.C, sys.D)
    norm = ct.linfnorm(sys)[0]
    assert hamiltonian_norm_below(sys, norm * 1.001)
    assert not hamiltonian_norm_below(sys, norm * 0.999)


def test_fixed_modes_finds_the_weight_poles():
    gp = rhp_zero()
    nz = gp.P.noutputs - 1
    A = np.asarray(gp.P.A)
    fm = fixed_modes(A, np.asarray(gp.P.B)[:, 1:], np.asarray(gp.P.C)[nz:, :])
    lams = sorted(round(lam.real, 6) for lam, _, uno in fm if uno)
    assert lams == [-50.0, -0.005]  # W2 pole (1/0.02) and W1 pole, both unseen by y


def test_plant_with_hidden_zero_mode_is_synthesized_after_removal():
    G0 = modal_plant([(0.3, 0.02, 1 + 0.5j), (0.7, 0.04, 0.5 - 0.2j)])
    A = np.block([[np.zeros((1, 1)), np.ones((1, 4))], [np.zeros((4, 1)), np.asarray(G0.A)]])
    G = ct.ss(A, np.vstack([[[1.0]], G0.B]), np.hstack([[[0.0]], G0.C]), G0.D)
    W1, W2 = ct.tf([0.5, 5.0], [1.0, 0.05]), ct.tf([1.0, 0.5], [0.01, 1.0])
    with pytest.raises(NotStabilizableError, match="not detectable: the mode at s = 0"):
        lmi_hinf(mixsens_plant(G, W1, W2, minimal=False))
    r = lmi_hinf(mixsens_plant(G, W1, W2))
    assert r.gamma_opt == pytest.approx(_riccati_gamma_of("two-mode"), rel=0.01)


def test_mimo_two_by_two_against_riccati():
    rng = np.random.default_rng(11)
    A = rng.standard_normal((6, 6))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.5) * np.eye(6)
    G = ct.ss(A, rng.standard_normal((6, 2)), rng.standard_normal((2, 6)), 0.0)
    gp = mixsens_plant(G, [ct.tf([0.5, 1.0], [1.0, 0.01]), ct.tf([0.5, 2.0], [1.0, 0.02])],
                       [ct.tf([1.0, 1.0], [0.05, 1.0]), 0.5])
    r = lmi_hinf(gp)
    assert r.K.ninputs == 2 and r.K.noutputs == 2
    assert abs(r.gamma_opt / ct.hinfsyn(gp.P, 2, 2)[2] - 1) < 0.01
    _check_result(r, gp)


def test_var_bound_option():
    gp = rhp_zero()
    r = lmi_hinf(gp, var_bound=1e3)
    _check_result(r, gp)
    with pytest.raises(LMIInfeasibleError, match="var_bound = 0.001 is too tight"):
        lmi_hinf(gp, var_bound=1e-3)


@pytest.mark.parametrize("name", ["two-mode", "rhp-zero"])
def test_a_probe_decides_feasibility_like_the_full_solve(name):
    """probe=True (no gamma-opt diagnosis of a failed solve): below the Riccati optimum (hinfsyn, the oracle) no
    controller; 5 % above it a controller whose closed loop, checked by python-control, meets it."""
    gp = PLANTS[name]()
    g_ric = _riccati_gamma_of(name)
    with pytest.raises((LMIInfeasibleError, SolverInaccurateError)):
        lmi_hinf(gp, gamma=0.9 * g_ric, probe=True)
    r = lmi_hinf(gp, gamma=1.05 * g_ric, probe=True)
    assert len(r.solves) == 1
    cl = gp.P.lft(r.K, nu=gp.ncon, ny=gp.nmeas)
    assert np.max(cl.poles().real) < 0
    assert _sweep_peak(cl) <= 1.05 * g_ric * (1 + VERIFY)
