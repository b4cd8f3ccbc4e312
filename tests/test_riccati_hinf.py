"""The central H-infinity controller of a nonsingular problem (design/synthesis/riccati_hinf.py).

Its gamma is checked against the LMI optimum of :mod:`lmi_hinf` on the same
plants (a different method: an SDP, not Riccati equations); its bound against
a dense frequency sweep of the closed loop built here; and its reason to be,
uniqueness, by perturbing the data in the last bits.
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import control as ct
import numpy as np
import pytest
from test_lmi_hinf import PLANTS, _sweep_peak

from interarea.core.errors import UserError
from interarea.design.synthesis.lmi_hinf import SynthesisError, hamiltonian_norm_below, lmi_hinf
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


#: The SVC stage's regularized S/KS problem of the design (14 states; W2 x 1 + 1e-3), where SB10AD's
#: own gamma iteration stops in a band of gammas whose controllers break the bound (riccati_hinf docstring).
_SVC_STAGE = Path(__file__).parent / "data" / "svc_stage_regularized_plant.npz"


def _svc_stage(b_factor=1.0):
    d = np.load(_SVC_STAGE)
    return SimpleNamespace(P=ct.ss(d["A"], d["B"] * b_factor, d["C"], d["D"]), nmeas=int(d["nmeas"]),
                           ncon=int(d["ncon"]))


def _closed_loop(gp, K):
    return gp.P.lft(K, nu=gp.ncon, ny=gp.nmeas)


def test_gamma_opt_is_where_the_central_controller_meets_the_bound_not_where_sb10ad_stops():
    from slycot import sb10ad

    gp = _svc_stage()
    r = central_hinf(gp, backoff=0.1)
    A, B, C, D = (np.asarray(m) for m in (gp.P.A, gp.P.B, gp.P.C, gp.P.D))
    args = (A.shape[0], B.shape[1], C.shape[0], gp.ncon, gp.nmeas)

    def controller(gamma):
        out = sb10ad(*args, gamma, A, B, C, D, job=4)
        return ct.ss(out[1], out[2], out[3], out[4])

    # SB10AD stops well below; its controller there breaks the bound: a frequency sweep, a lower
    # bound of the closed-loop norm and not SLICOT's AB13DD, is already above gamma
    assert r.gamma_sb10ad < 0.99 * r.gamma_opt
    assert _sweep_peak(_closed_loop(gp, controller(r.gamma_sb10ad))) > 1.05 * r.gamma_sb10ad
    # 1 % below gamma_opt the controller breaks it too; just above gamma_opt it meets it (the Hamiltonian
    # test, independent of SLICOT), and so does the design's controller at 1.1 gamma_opt
    below = 0.99 * r.gamma_opt
    assert _sweep_peak(_closed_loop(gp, controller(below))) > below * (1 + 1e-3)
    above = r.gamma_opt * (1 + 1e-5)
    cl = _closed_loop(gp, controller(above))
    assert np.all(np.linalg.eigvals(np.asarray(cl.A)).real < 0)
    assert hamiltonian_norm_below(cl, above * (1 + 1e-3))
    assert hamiltonian_norm_below(_closed_loop(gp, r.K), r.gamma_requested * (1 + 1e-3))


@pytest.mark.parametrize("problem, k_tol", [
    # the slow weight poles make this problem ill-conditioned: 1e-9 in the data moves K by about 1e-5
    # (measured), where the LMI feasibility point moved by 0.2-0.3 on the CPS stage (D24)
    ("power_system_like", 1e-4),
    # SB10AD's own iteration moved by 6 % here under the design's dispatch perturbation of this size (D25)
    ("svc_stage", 1e-3),
])
def test_the_controller_moves_with_the_data_not_with_rounding(problem, k_tol):
    """Data x (1 +- 1e-9): gamma_opt and the central controller move by rounding-level amounts, as a
    unique solution does."""
    make = {"power_system_like": _power_system_like, "svc_stage": _svc_stage}[problem]
    base = central_hinf(make(), backoff=0.1)
    for f in (1 + 1e-9, 1 - 1e-9):
        other = central_hinf(make(f), backoff=0.1)
        # bisected to GAMMA_RTOL (1e-6); the last verdicts sit where the edge controller is ill-conditioned
        assert other.gamma_opt == pytest.approx(base.gamma_opt, rel=1e-5)
        ka, kb = _response(base.K), _response(other.K)
        assert np.max(np.abs(kb - ka) / np.abs(ka)) < k_tol
