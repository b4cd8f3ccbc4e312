"""Discretization (Tustin), pole checks, limits with anti-windup, non-finite samples."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import signal

from interarea.controllers.discrete import DiscreteController, StepTooLongError, check_step
from interarea.controllers.spec import ControllerSpec, load_controller_file
from interarea.wire.topics import FLAG_ANTIWINDUP, FLAG_NONFINITE, FLAG_REPEAT, FLAG_SATURATED


def spec(A, B, C, D, lim=(-1e9, 1e9), bias=0.0):
    A, B, C, D = (np.atleast_2d(np.asarray(m, float)) for m in (A, B, C, D))
    return ControllerSpec("csc", "line_50_51.P", "csc.u_ss", A, B.reshape(-1, 1), C.reshape(1, -1), D, bias,
                          lim[0], lim[1], 0.01, "test")


def run(ctrl, ys, h):
    return np.array([ctrl.step(k, k * h, h, y)[0] for k, y in enumerate(ys)])


def test_constant_step_equals_scipy_bilinear():
    """For a constant step the trapezoidal update is the bilinear transform (scipy as the oracle)."""
    s = load_controller_file().spec("csc")
    s = ControllerSpec(**{**s.__dict__, "input_bias": 0.0, "u_min": -1e9, "u_max": 1e9})
    h = 0.01
    rng = np.random.default_rng(1)
    ys = rng.standard_normal(400)
    # scipy's realization starts from w0 = 0, i.e. from rest *before* the first sample: a leading
    # zero sample puts ours in the same initial condition (ours starts from x0 = 0 at the first sample).
    ours = run(DiscreteController(s, h), np.concatenate([[0.0], ys]), h)[1:]
    Ad, Bd, Cd, Dd, _ = signal.cont2discrete((s.A, s.B, s.C, s.D), h, method="bilinear")
    _, ref, _ = signal.dlsim((Ad, Bd, Cd, Dd, h), ys)
    np.testing.assert_allclose(ours, ref[:, 0], rtol=1e-10, atol=1e-13)


def test_dc_gain_and_stability_preserved():
    # 5 / (s + 2): DC gain 2.5, stable at any step
    for h in (0.001, 0.01, 0.5):
        c = DiscreteController(spec([[-2.0]], [1.0], [5.0], [[0.0]]), h, allow_fast_poles=True)
        u = run(c, np.ones(max(400, int(20 / h))), h)
        assert abs(u[-1] - 2.5) < 1e-9


def test_pole_checks():
    s = spec([[-100.0]], [1.0], [1.0], [[0.0]])
    assert check_step(s, 0.001).warnings == []           # |p|h = 0.1
    w = check_step(s, 0.01).warnings                      # |p|h = 1: warp warning
    assert len(w) == 1 and "frequency warp" in w[0]
    with pytest.raises(StepTooLongError, match=r"\|p\|h = 3 > 2.*shorten the step below 0.02 s"):
        check_step(s, 0.03)
    assert "allowed by request" in check_step(s, 0.03, allow_fast_poles=True).warnings[0]
    # a complex pair beyond the bound, as the paper's un-reduced controllers would have at 10 ms
    osc = spec([[0.0, 1.0], [-1e6, -100.0]], [0.0, 1.0], [1.0, 0.0], [[0.0]])
    with pytest.raises(StepTooLongError):
        DiscreteController(osc, 0.01)


def test_saturation_does_not_wind_up():
    """Integrator 1/s, limits +-1: while saturated the state does not wind up."""
    h = 0.01
    c = DiscreteController(spec([[0.0]], [1.0], [1.0], [[0.0]], lim=(-1.0, 1.0)), h)
    us, flags = [], []
    ys = [10.0] * 100 + [-10.0] * 10
    for k, y in enumerate(ys):
        u, f = c.step(k, k * h, h, y)
        us.append(u)
        flags.append(f)
    assert max(us) == pytest.approx(1.0, abs=1e-12) and all(abs(u) <= 1.0 for u in us)
    assert flags[50] & FLAG_SATURATED and flags[50] & FLAG_ANTIWINDUP
    assert c.n_saturated > 0
    # The state stayed at the limit (about 1): one step of reversed error leaves saturation at once.
    assert us[101] < 1.0
    # without anti-windup the state would be 10 * 1 s = 10 and the output would stay pinned at 1
    assert us[102] < us[101]


def test_a_band_pass_controller_leaves_the_limit_under_a_constant_input():
    """10 s / (s^2 + 0.5 s + 1), limits +-1, a unit step: the unclipped output peaks near 10 and
    decays to K(0) = 0. Withheld updates (conditional integration) froze this controller at the
    limit for good, since the same outward update was proposed at every step; the projected
    state must leave the limit and settle at 0, as the unclipped controller does."""
    h = 0.01
    s = spec([[0.0, 1.0], [-1.0, -0.5]], [0.0, 1.0], [0.0, 10.0], [[0.0]], lim=(-1.0, 1.0))
    u = run(DiscreteController(s, h), [1.0] * 6000, h)
    assert u.max() == pytest.approx(1.0, abs=1e-12)
    saturated = np.flatnonzero(np.abs(u) >= 1.0 - 1e-12)
    assert saturated.size and saturated[-1] * h < 20.0       # off the limit well before 60 s
    assert abs(u[-1]) < 1e-3                                   # at the unclipped steady state, 0


def test_anti_windup_converges_to_the_steady_state_under_a_constant_input():
    """Random stable controllers, random limits, a constant input whose unclipped steady output lies
    within the limits, started far from it: the output ends at that steady output, inside the limits,
    and while the held output is beyond a limit the distance |x - x_eq|_P never grows (the argument
    of controllers/discrete.py's docstring)."""
    from scipy.linalg import solve_continuous_lyapunov

    rng = np.random.default_rng(3)
    h = 0.01
    for _ in range(40):
        n = int(rng.integers(1, 6))
        A = rng.normal(size=(n, n))
        A -= (np.max(np.linalg.eigvals(A).real) + rng.uniform(0.3, 2.0)) * np.eye(n)
        b, cvec, d = rng.normal(size=n), rng.normal(size=n) * 5, float(rng.normal())
        e = float(rng.normal())
        x_eq = np.linalg.solve(A, -b * e)
        u_eq = float(cvec @ x_eq) + d * e
        lim = (u_eq - rng.uniform(0.05, 1.0), u_eq + rng.uniform(0.05, 1.0))
        c = DiscreteController(spec(A.tolist(), b.tolist(), cvec.tolist(), [[d]], lim=lim), h)
        P = solve_continuous_lyapunov(A.T, -np.eye(n))
        c.step(0, 0.0, h, e)
        c.x = rng.normal(size=n) * 3 + x_eq            # start far from the steady state
        u = None
        for k in range(1, 8000):
            x_old = c.x.copy()
            held_beyond = not (lim[0] <= float(cvec @ x_old) + d * e <= lim[1])
            u, _ = c.step(k, k * h, h, e)
            if held_beyond and k > 1:
                before = float((x_old - x_eq) @ P @ (x_old - x_eq))
                after = float((c.x - x_eq) @ P @ (c.x - x_eq))
                assert after <= before * (1 + 1e-9) + 1e-12
        # 80 s (5 s of them frozen, STALL_S) at a slowest decay of at least 0.3 1/s: within 1e-3 of the range
        assert u == pytest.approx(u_eq, abs=1e-3 * (lim[1] - lim[0]))


def test_nonfinite_sample_holds_and_integrates_the_gap():
    h = 0.01
    s = spec([[-2.0]], [1.0], [5.0], [[0.1]])
    a, b = DiscreteController(s, h), DiscreteController(s, h)
    ys = [0.0, 1.0, 2.0, math.nan, 3.0, 4.0]
    ua = []
    for k, y in enumerate(ys):
        u, f = a.step(k, k * h, h, y)
        ua.append((u, f))
    assert ua[3][1] & FLAG_NONFINITE and ua[3][0] == ua[2][0]      # held
    assert a.n_nonfinite == 1
    # b never sees the NaN: steps 0, 1, 2 then a 2h step to the sample at t = 0.04
    for k, y in [(0, 0.0), (1, 1.0)]:
        b.step(k, k * h, h, y)
    b.step(2, 2 * h, 2 * h, 2.0)
    ub = b.step(4, 4 * h, h, 3.0)[0]
    assert ua[4][0] == pytest.approx(ub, abs=1e-15)


def test_variable_step_uses_its_own_matrices():
    """A shortened step (landing on an event) integrates over its own length exactly."""
    s = spec([[-3.0]], [2.0], [1.0], [[0.0]])
    c = DiscreteController(s, 0.01)
    c.step(0, 0.0, 0.004, 1.0)                        # next step is 4 ms long
    u1 = c.step(1, 0.004, 0.01, 1.0)[0]
    x1 = (2 * 0.002 * (1.0 + 1.0)) / (1 + 3 * 0.002)  # (I - A h/2) x1 = (h/2) B (e0 + e1), h = 4 ms
    assert u1 == pytest.approx(x1, rel=1e-14)


def test_bias_first_and_repeat():
    s = spec([[-1.0]], [1.0], [1.0], [[2.0]], bias=None)
    c = DiscreteController(s, 0.01)
    assert c.step(0, 0.0, 0.01, 11.5) == (0.0, 0)     # first sample defines the bias
    assert c.bias == 11.5
    u1, _ = c.step(1, 0.01, 0.01, 12.5)
    u1b, f = c.step(1, 0.01, 0.01, 99.0)               # the same step again: same answer, flagged
    assert u1b == u1 and f & FLAG_REPEAT


def test_residualizing_the_papers_csc_controller():
    """The paper's K_CSC as printed has poles at 747 and 2.1e5 rad/s: unusable at 10 ms unless the
    fast modes are residualized, which keeps the DC gain and the response in the inter-area band."""
    import dataclasses
    import warnings

    from interarea.controllers.discrete import residualize_fast_modes

    num = 1.05 * np.array([-4.88e5, -2.33e8, -2.76e9, -1.55e10, 1.56e9])
    den = np.array([1, 2.14e5, 1.77e8, 1.32e10, 6.51e9, 2.38e10])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")      # scipy finds the printed coefficients badly scaled
        A, B, C, D = signal.tf2ss(num, den)
    s = spec(A, B, C, D)
    with pytest.raises(StepTooLongError, match="2.132e\\+05"):
        DiscreteController(s, 0.01)
    s = dataclasses.replace(s, fast_poles="residualize")
    red, n_fast = residualize_fast_modes(s, 0.01)
    assert n_fast == 2 and red.order == 3
    assert np.max(np.abs(np.linalg.eigvals(red.A))) * 0.01 <= 2.0
    dc = lambda m: (m.D - m.C @ np.linalg.solve(m.A, m.B))[0, 0]  # noqa: E731
    assert dc(red) == pytest.approx(dc(s), rel=1e-7)     # the printed coefficients span 1e-1..1e10
    w = np.linspace(0.5, 5.0, 10)                      # 0.08 .. 0.8 Hz: the inter-area band
    def freq(m):
        return np.array([(m.C @ np.linalg.solve(1j * x * np.eye(m.order) - m.A, m.B) + m.D)[0, 0] for x in w])

    h_full, h_red = freq(s), freq(red)
    assert np.max(np.abs(h_red / h_full - 1)) < 0.03   # complex error: about 1 % in gain, 1.5 deg
    c = DiscreteController(s, 0.01)
    assert "2 fast mode(s) residualized" in c.describe()
    u = [c.step(k, k * 0.01, 0.01, 1.0)[0] for k in range(10000)]   # 100 s: slow pair at -0.24 rad/s
    assert u[-1] == pytest.approx(dc(s), rel=1e-3)     # settles to the DC gain
