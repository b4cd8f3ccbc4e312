"""Controller reduction (closed-loop checks) and gain scaling for a target damping ratio."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla

from interarea.core.errors import UserError
from interarea.core.lti import damping_ratio
from interarea.design.synthesis.ctrlreduce import reduce_controller, scale_gain_for_damping
from interarea.design.synthesis.lmi_hinf import lmi_hinf
from interarea.design.synthesis.mixsens import mixsens_plant, modal_plant, paper_weights

sys.path.insert(0, str(Path(__file__).parent))
from test_lmi_hinf import PLANTS

_W = np.logspace(-4, 4, 1500)


def _sweep_peak(sys_, w=_W):
    r = np.asarray(sys_(1j * w)).reshape(sys_.noutputs, sys_.ninputs, -1)
    return max(np.linalg.norm(r[:, :, k], 2) for k in range(r.shape[2]))


@pytest.mark.parametrize("name", list(PLANTS))
def test_reduced_controller_keeps_the_loop_stable(name):
    gp = PLANTS[name]()
    res = lmi_hinf(gp)
    order = min(5, res.K.nstates - 1)
    cr = reduce_controller(res.K, order, P=gp, G=gp.G)
    assert cr.K.nstates == order and cr.reduction.method == "matchdc"
    assert cr.stable_P and cr.stable_G
    assert np.all(gp.P.lft(cr.K, nu=1, ny=1).poles().real < 0)
    # The reported degradation matches an independent frequency sweep.
    hf = _sweep_peak(gp.P.lft(res.K, nu=1, ny=1))
    hr = _sweep_peak(gp.P.lft(cr.K, nu=1, ny=1))
    assert cr.hinf_full == pytest.approx(hf, rel=1e-2)
    assert cr.hinf_reduced == pytest.approx(hr, rel=1e-2)
    assert cr.degradation == pytest.approx(cr.hinf_reduced / cr.hinf_full - 1)
    assert cr.linf_error <= cr.reduction.error_bound * (1 + 1e-6)
    assert "order" in cr.report()


def test_paper_case_controller_to_fifth_order():
    """10th-order power-system-like plant, the paper's weights, 15 -> 5 states."""
    G = modal_plant([(0.25, 0.03, 0.5 + 0.2j), (0.5, 0.05, -0.3 + 0.4j),
                     (0.65, 0.04, 0.2 - 0.1j), (0.8, 0.08, 0.3j)],
                    real_poles=[(-2.0, 1.0), (-20.0, 5.0)])
    gp = mixsens_plant(G, *paper_weights())
    res = lmi_hinf(gp, backoff=0.1)
    assert res.K.nstates == 15
    cr = reduce_controller(res.K, 5, P=gp, G=G)
    assert cr.stable_P and cr.stable_G
    assert abs(cr.degradation) < 0.01


def test_unstable_controller_mode_is_kept():
    rng = np.random.default_rng(7)
    A = rng.standard_normal((8, 8))
    A -= (np.max(np.linalg.eigvals(A).real) + 1.0) * np.eye(8)
    K = ct.ss(sla.block_diag(A, [[0.3]]), rng.standard_normal((9, 1)),
              rng.standard_normal((1, 9)), 0.0)
    cr = reduce_controller(K, 3)
    assert cr.reduction.n_kept == 1
    assert np.min(abs(np.linalg.eigvals(cr.K.A) - 0.3)) < 1e-9


# ---------------------------------------------------------------- gain scaling

W0, Z0, C = 2 * np.pi * 0.5, 0.02, 0.8


def _velocity_plant():
    """G = s / (s^2 + 2 z0 w0 s + w0^2): with u = -k C y the loop's damping is
    z0 + k C / (2 w0), exactly."""
    return ct.tf([1.0, 0.0], [1.0, 2 * Z0 * W0, W0**2])


@pytest.mark.parametrize("target", [0.05, 0.1, 0.2])
def test_gain_for_damping_matches_the_analytic_gain(target):
    G = _velocity_plant()
    K = ct.ss([], [], [], [[-C]])  # positive feedback u = K y = -C y
    k_exact = 2 * W0 * (target - Z0) / C
    gs = scale_gain_for_damping(G, K, target, modes=(0.3, 0.7), gain_range=(0.01, 100.0))
    assert gs.gain == pytest.approx(k_exact, rel=1e-5)
    assert gs.damping == pytest.approx(target, abs=1e-6)
    assert gs.damping_unit_gain == pytest.approx(Z0 + C / (2 * W0), rel=1e-9)
    assert gs.stable


def test_gain_for_damping_tracks_given_modes_negative_convention():
    G = _velocity_plant()
    K = ct.ss([], [], [], [[C]])  # negative feedback: u = -K y
    ref = np.linalg.eigvals(np.asarray(ct.ss(ct.feedback(G, K, sign=-1)).A))
    gs = scale_gain_for_damping(G, K, 0.1, modes=ref[ref.imag > 0], feedback="negative",
                                gain_range=(0.01, 100.0))
    assert gs.gain == pytest.approx(2 * W0 * (0.1 - Z0) / C, rel=1e-5)
    assert damping_ratio(gs.modes, at_origin=0.0) == pytest.approx([0.1], abs=1e-6)


def test_unreachable_damping_is_reported():
    G = _velocity_plant()
    K = ct.ss([], [], [], [[-C]])
    with pytest.raises(UserError, match=r"not reachable.*ranges over") as err:
        scale_gain_for_damping(G, K, 0.5, modes=(0.3, 0.7), gain_range=(0.5, 2.0))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("kw, message", [
    (dict(target_zeta=1.5), "target_zeta must be in"),
    (dict(target_zeta=0.1, gain_range=(2.0, 3.0)), "gain_range must satisfy"),
    (dict(target_zeta=0.1, modes=(5.0, 6.0)), "no closed-loop pole with frequency"),
    (dict(target_zeta=0.1, feedback="up"), "feedback must be"),
])
def test_gain_scaling_bad_arguments(kw, message):
    args = dict(modes=(0.3, 0.7))
    args.update(kw)
    with pytest.raises(UserError, match=message):
        scale_gain_for_damping(_velocity_plant(), ct.ss([], [], [], [[-C]]), **args)


def test_reduce_controller_needs_partition_for_plain_plant():
    gp = PLANTS["rhp-zero"]()
    with pytest.raises(UserError, match="needs nmeas and ncon"):
        reduce_controller(ct.rss(6, 1, 1), 3, P=gp.P)
    assert math.isfinite(reduce_controller(ct.tf([1.0], [1.0, 1.0]), 1).linf_error)
