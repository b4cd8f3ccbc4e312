"""S/KS weights and generalized plant: the paper's (20)-(21), the integrator shift, Fig. 7's loop."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest

from interarea.core.errors import UserError
from interarea.design.synthesis.mixsens import (
    DEFAULT_EPS,
    mixsens_plant,
    modal_plant,
    paper_weights,
    plant_loop,
    shift_weight_poles,
)

W = np.array([1e-3, 0.03, 0.5, 2.0, 7.0, 40.0, 300.0])


def _resp(sys, w):
    """Frequency response of a SISO system at s = j w, as a complex array."""
    return np.array([complex(np.squeeze(sys(1j * x))) for x in w])


def test_paper_weights_are_equations_20_and_21():
    for scale in (0.8475, 1.3):
        W1, W2 = paper_weights(scale)
        s = 1j * W
        # (20), (21) typed in from the paper and evaluated with numpy.
        w1 = scale * (99 * s + 11400) / (s**2 + 156 * s + 12504)
        w2 = scale * (0.1055 * s**2 + 0.037 * s + 0.0094) / (s * (s + 0.002) ** 2)
        assert np.allclose(_resp(W1, W), w1, rtol=1e-12)
        assert np.allclose(_resp(W2, W), w2, rtol=1e-12)


def test_integrator_shift_moves_only_the_axis_pole():
    _, W2 = paper_weights()
    W2s, shifts = shift_weight_poles(W2, 0.01, "W2")
    assert len(shifts) == 1 and shifts[0].pole == 0 and shifts[0].shifted_to == -0.01
    poles = np.sort(np.real(ct.tf(W2s).poles()))
    # The double pole at -0.002 is not on the axis and stays where it is.
    assert np.allclose(poles, [-0.01, -0.002, -0.002], atol=1e-6)
    s = 1j * W
    expected = 0.8475 * (0.1055 * s**2 + 0.037 * s + 0.0094) / ((s + 0.01) * (s + 0.002) ** 2)
    assert np.allclose(_resp(W2s, W), expected, rtol=1e-9)
    # paper_weights can do the same shift itself.
    _, W2p = paper_weights(integrator_shift=0.01)
    assert np.allclose(_resp(W2p, W), expected, rtol=1e-9)


def test_generalized_plant_states_the_shift_and_the_singularity():
    G = ct.tf([2.0], [1.0, 0.4, 4.0])
    gp = mixsens_plant(G)  # the paper's weights by default
    assert gp.eps == DEFAULT_EPS
    assert any("shifted to -0.01" in n for n in gp.notes)
    assert any("singular" in n for n in gp.notes)  # W2 strictly proper: D12 = 0
    assert gp.nstates == (2, 2, 3) and gp.P.nstates == 7
    assert (gp.nmeas, gp.ncon) == (1, 1) and gp.P.ninputs == 2 and gp.P.noutputs == 3
    assert np.all(gp.P.poles().real < 0)


@pytest.mark.parametrize("feedback", ["positive", "negative"])
def test_closed_loop_is_weighted_s_and_ks(feedback):
    """Fl(P, K) equals [W1 S; W2 K S] computed directly from G, K, W1, W2."""
    G = ct.tf([1.0, 3.0], [1.0, 0.3, 2.0]) * ct.tf([1.0], [0.1, 1.0])
    W1 = ct.tf([0.5, 2.0], [1.0, 0.02])
    W2 = ct.tf([1.0, 1.0], [0.05, 1.0])
    K = ct.tf([-0.7, -0.2], [1.0, 5.0])
    gp = mixsens_plant(G, W1, W2, feedback=feedback)
    CL = gp.P.lft(ct.ss(K), nu=1, ny=1)
    g, k, w1, w2 = (_resp(x, W) for x in (G, K, W1, W2))
    S = 1 / (1 - g * k) if feedback == "positive" else 1 / (1 + g * k)
    got = np.array([np.squeeze(CL(1j * x)) for x in W])
    assert np.allclose(got[:, 0], w1 * S, rtol=1e-9)
    assert np.allclose(got[:, 1], w2 * k * S, rtol=1e-9)


@pytest.mark.filterwarnings("ignore:connect\\(\\) is deprecated:FutureWarning")
def test_negative_convention_matches_python_control_augw():
    G = ct.tf([200.0], [10.0, 1.0]) * ct.tf([1.0], [0.05, 1.0]) ** 2
    W1 = ct.tf([1 / 1.5, 10.0], [1.0, 1e-3])
    gp = mixsens_plant(G, W1, 1.0, feedback="negative")
    Pa = ct.augw(G, W1, ct.tf([1.0], [1.0]))
    for x in W:
        assert np.allclose(gp.P(1j * x), Pa(1j * x), rtol=1e-8, atol=1e-10)


def test_mimo_diagonal_weights():
    G = ct.ss(ct.rss(4, 2, 2, strictly_proper=True))
    gp = mixsens_plant(G, [ct.tf([1.0], [1.0, 0.1]), 2.0], [0.1, ct.tf([1.0, 0.0], [1.0, 10.0])])
    assert (gp.nmeas, gp.ncon) == (2, 2)
    assert gp.P.ninputs == 4 and gp.P.noutputs == 6
    assert gp.P.nstates == 4 + 1 + 1


def test_modal_plant_has_the_requested_poles_and_residues():
    lam = 2 * np.pi * 0.5 * (-0.05 + 1j * np.sqrt(1 - 0.05**2))
    G = modal_plant([(0.5, 0.05, 1 + 2j)], real_poles=[(-3.0, 2.0)], d=0.1)
    poles = G.poles()
    assert np.min(abs(poles - lam)) < 1e-9 and np.min(abs(poles + 3.0)) < 1e-9
    h = 1e-7
    res = complex(np.squeeze(G(lam + h))) * h  # residue = lim (s - lam) G(s)
    assert abs(res - (1 + 2j)) < 1e-5
    assert abs(complex(np.squeeze(G(1e6j))) - 0.1) < 1e-5


def test_plant_loop_convention():
    G = ct.tf([1.0], [1.0, 1.0])
    K = ct.tf([2.0], [1.0])
    # Positive feedback: 1/(s+1) with u = 2 y  ->  pole at s = +1.
    assert np.allclose(plant_loop(G, K, "positive").poles(), [1.0])
    assert np.allclose(plant_loop(G, K, "negative").poles(), [-3.0])


@pytest.mark.parametrize("bad, message", [
    (dict(W1=ct.tf([1.0], [1.0, -1.0])), "unstable pole"),
    (dict(W2=ct.tf([1.0, 0.0, 0.0], [1.0, 1.0])), "improper"),
    (dict(W1=[1.0, 2.0]), "2 weights given for 1 channels"),
    (dict(eps=-1.0), "eps must be a finite positive"),
    (dict(feedback="sideways"), "feedback must be"),
])
def test_bad_input_is_refused_with_one_line(bad, message):
    G = ct.tf([1.0], [1.0, 1.0])
    with pytest.raises(UserError, match=message) as err:
        mixsens_plant(G, **bad)
    assert "\n" not in str(err.value)


def test_discrete_or_nonfinite_plant_is_refused():
    with pytest.raises(UserError, match="continuous time"):
        mixsens_plant(ct.tf([1.0], [1.0, 0.5], dt=0.1))
    with pytest.raises(UserError, match="non-finite"):
        mixsens_plant(ct.ss([[-1.0]], [[np.nan]], [[1.0]], [[0.0]]))


def test_hidden_zero_mode_of_the_plant_is_removed():
    """Like the reduced 68-bus plant: a mode at s = 0 (kept by the reduction)
    that the line flow does not see. It does not change G(s), but on the
    imaginary axis it would make the H-infinity problem unsolvable."""
    from interarea.design.synthesis.mixsens import drop_hidden_axis_modes

    G0 = modal_plant([(0.5, 0.05, 1 + 2j)], real_poles=[(-3.0, 2.0)])
    A = np.block([[np.zeros((1, 1)), np.ones((1, 3))], [np.zeros((3, 1)), np.asarray(G0.A)]])
    B = np.vstack([[[1.0]], G0.B])
    C = np.hstack([[[0.0]], G0.C])  # the zero mode is unobservable
    G = ct.ss(A, B, C, G0.D)
    Gv, removed, resid = drop_hidden_axis_modes(G)
    assert Gv.nstates == 3 and len(removed) == 1 and abs(removed[0]) < 1e-12 and resid < 1e-12
    assert np.allclose(_resp(Gv, W), _resp(G, W), rtol=1e-10)
    gp = mixsens_plant(G, ct.tf([0.5, 0.5], [1.0, 0.005]), 0.1)
    assert gp.G.nstates == 3 and any("removed" in n for n in gp.notes)
    assert mixsens_plant(G, 1.0, 0.1, minimal=False).G.nstates == 4
