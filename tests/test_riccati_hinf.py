"""The central H-infinity controller of a nonsingular problem (design/synthesis/riccati_hinf.py).

Its gamma is checked against the LMI optimum of :mod:`lmi_hinf` on the same
plants (a different method: an SDP, not Riccati equations); its bound against
a dense frequency sweep of the closed loop built here; and its reason to be,
uniqueness, by perturbing the data in the last bits.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
from test_lmi_hinf import PLANTS, _sweep_peak

from interarea.core.errors import UserError
from interarea.design.synthesis.lmi_hinf import SynthesisError, lmi_hinf
from interarea.design.synthesis.mixsens import mixsens_plant, modal_plant, paper_weights
from interarea.design.synthesis.riccati_hinf import central_hinf

NONSINGULAR = ("two-mode", "random-10", "rhp-zero")


@pytest.mark.parametrize("name", NONSINGULAR)
def test_the_optimum_agrees_with_the_lmi_optimum_and_the_bound_holds(name):
    gp = PLANTS[name]()
    r = central_hinf(gp, backoff=0.1)
    lmi = lmi_hinf(gp)
    assert abs(r.gamma_opt / lmi.gamma_opt - 1) < 0.01, (r.gamma_opt, lmi.gamma_opt)
    assert r.gamma_requested == pytest.approx(1.1 * r.gamma_opt, rel=1e-12)
    cl = gp.P.lft(r.K, nu=gp.ncon, ny=gp.nmeas)
    assert np.all(np.linalg.eigvals(np.asarray(cl.A)).real < 0)
    assert _sweep_peak(cl) <= r.gamma_requested * (1 + 1e-3)


_BAND_HZ = np.geomspace(0.1, 2.0, 40)


def _response(K):
    return np.array([complex(np.squeeze(K(2j * np.pi * f))) for f in _BAND_HZ])


def _power_system_like(b_factor=1.0):
    """A 10th-order plant with the paper's weights, W2 regularized (a nonsingular problem)."""
    G = modal_plant([(0.25, 0.03, 0.5 + 0.2j), (0.5, 0.05, -0.3 + 0.4j),
                     (0.65, 0.04, 0.2 - 0.1j), (0.8, 0.08, 0.3j)],
                    real_poles=[(-2.0, 1.0), (-20.0, 5.0)])
    G = ct.ss(G.A, np.asarray(G.B) * b_factor, G.C, G.D)
    W1, W2 = paper_weights()
    return mixsens_plant(G, W1, W2 + 1e-3, input_disturbance=1.0)


def test_the_controller_moves_with_the_data_not_with_rounding():
    """Data x (1 + 1e-9): the central controller moves by rounding-level amounts, as a unique solution does."""
    base = central_hinf(_power_system_like(), backoff=0.1)
    for f in (1 + 1e-9, 1 - 1e-9):
        other = central_hinf(_power_system_like(f), backoff=0.1)
        assert other.gamma_opt == pytest.approx(base.gamma_opt, rel=1e-6)
        ka, kb = _response(base.K), _response(other.K)
        # the slow weight poles make this problem ill-conditioned: 1e-9 in the data moves K by about
        # 1e-5 (measured), where the LMI feasibility point moved by 0.2-0.3 on the CPS stage (D24)
        assert np.max(np.abs(kb - ka) / np.abs(ka)) < 1e-4


def test_the_singular_problem_is_refused_with_a_reason():
    gp = mixsens_plant(PLANTS["two-mode"]().G, *paper_weights())   # strictly proper W2: D12 = 0
    with pytest.raises(SynthesisError, match="singular .D12 is rank deficient"):
        central_hinf(gp)


def test_bad_backoff_and_options_are_refused():
    from interarea.design.procedure.sequential import DesignOptions, synthesize

    with pytest.raises(UserError, match="backoff"):
        central_hinf(PLANTS["two-mode"](), backoff=0.0)
    G = PLANTS["two-mode"]().G
    with pytest.raises(UserError, match="--min-damping"):
        synthesize(G, DesignOptions(synthesis="riccati", min_damping=0.1))
    with pytest.raises(UserError, match="synthesis 'newton'"):
        synthesize(G, DesignOptions(synthesis="newton"))


def test_the_design_step_regularizes_w2_and_names_it():
    from interarea.design.procedure.sequential import DesignOptions, synthesize
    from interarea.design.synthesis.riccati_hinf import REGULARIZATION

    G = PLANTS["two-mode"]().G
    P, syn = synthesize(G, DesignOptions(synthesis="riccati"), effort=10.0)
    W1, W2 = paper_weights(DesignOptions().weight_scale)
    # P's W2 channel is 10 (W2 + eps): its high-frequency gain is 10 eps (W2 itself is strictly proper)
    assert abs(complex(np.squeeze(P.W2(1e7j)))) == pytest.approx(10 * REGULARIZATION, rel=1e-3)
    assert syn.hinf_norm <= syn.gamma_requested * (1 + 1e-3)
    assert any("SB10AD" in n and "regularized" in n for n in syn.notes)
