"""Balanced truncation: Hankel singular values, the error bound, kept unstable and near-axis modes."""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla

from interarea.core.errors import UserError
from interarea.design.linear.reduction import (
    balanced_truncation,
    hankel_singular_values,
    kept_modes,
)


def _stable(n, p, m, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A -= (np.max(np.linalg.eigvals(A).real) + 0.3) * np.eye(n)
    return ct.ss(A, rng.standard_normal((n, m)), rng.standard_normal((p, n)),
                 rng.standard_normal((p, m)))


def _gramian_hsv(sys):
    """Independent: sqrt(eig(Wc Wo)) from scipy's Lyapunov solver."""
    A, B, C = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C))
    Wc = sla.solve_continuous_lyapunov(A, -B @ B.T)
    Wo = sla.solve_continuous_lyapunov(A.T, -C.T @ C)
    return np.sort(np.sqrt(np.abs(np.linalg.eigvals(Wc @ Wo))))[::-1]


_W = np.logspace(-3, 3, 3000)


def _linf_sweep(sys, w=_W):
    r = np.asarray(sys(1j * w)).reshape(sys.noutputs, sys.ninputs, -1)
    return max(np.linalg.norm(r[:, :, k], 2) for k in range(r.shape[2]))


def test_hankel_singular_values_match_the_gramians():
    G = _stable(12, 2, 3, seed=1)
    ref = _gramian_hsv(G)
    # eig(Wc Wo) loses relative accuracy on the tiny values: absolute floor.
    assert np.allclose(hankel_singular_values(G), ref, rtol=1e-7, atol=1e-9 * ref[0])
    r = balanced_truncation(G, 5)
    assert np.allclose(r.hsv, ref, rtol=1e-7, atol=1e-9 * ref[0])


@pytest.mark.parametrize("method", ["truncate", "matchdc"])
def test_error_bound_holds(method):
    G = _stable(16, 2, 2, seed=2)
    for order in (3, 6, 10):
        r = balanced_truncation(G, order, method=method)
        assert r.order == order and r.sys.nstates == order and r.n_kept == 0
        hsv = _gramian_hsv(G)
        assert r.error_bound == pytest.approx(2 * hsv[order:].sum(), rel=1e-6, abs=1e-7 * hsv[0])
        err = ct.linfnorm(G - r.sys)[0]
        assert err <= r.error_bound * (1 + 1e-8)
        assert np.all(np.linalg.eigvals(r.sys.A).real < 0)
    if method == "matchdc":
        assert np.allclose(np.squeeze(r.sys(0)), np.squeeze(G(0)), atol=1e-9)
    else:
        assert np.allclose(np.asarray(r.sys.D), np.asarray(G.D))


def test_unstable_and_near_axis_modes_are_kept_exactly():
    Gs = _stable(14, 1, 2, seed=4)
    rng = np.random.default_rng(5)
    # An unstable pair 0.5 +- 2j, a rotor-angle-like zero mode, a mode at -1e-7.
    Au = sla.block_diag([[0.5, 2.0], [-2.0, 0.5]], [[0.0]], [[-1e-7]])
    A = sla.block_diag(np.asarray(Gs.A), Au)
    B = np.vstack([Gs.B, rng.standard_normal((4, 2))])
    C = np.hstack([Gs.C, rng.standard_normal((1, 4))])
    G = ct.ss(A, B, C, Gs.D)
    assert len(kept_modes(A)) == 4
    r = balanced_truncation(G, 9)
    assert r.n_kept == 4 and r.n_stable_kept == 5 and r.order == 9
    red_poles = np.linalg.eigvals(r.sys.A)
    for p in (0.5 + 2j, 0.5 - 2j, 0.0, -1e-7):
        assert np.min(abs(red_poles - p)) < 1e-8 * max(1, abs(p)) + 1e-10
    # The stable part alone is what was reduced: its HSVs are those of Gs
    # (the block-diagonal coupling is zero here), and the bound holds on the
    # difference away from the kept poles.
    ref = _gramian_hsv(ct.ss(Gs.A, Gs.B, Gs.C, Gs.D))
    assert np.allclose(r.hsv, ref, rtol=1e-6, atol=1e-8 * ref[0])
    w = np.logspace(-1, 3, 2000)  # away from s = 0 and -1e-7, where the pieces cancel
    diff = G - r.sys
    resp = np.asarray(diff(1j * w)).reshape(1, 2, -1)
    err = max(np.linalg.norm(resp[:, :, k], 2) for k in range(len(w)))
    assert err <= r.error_bound * (1 + 1e-6)


def test_lightly_damped_mode_survives_reduction():
    """An inter-area-like mode (0.5 Hz, 3 %) among fast, weakly coupled modes."""
    from interarea.design.synthesis.mixsens import modal_plant

    G = modal_plant([(0.5, 0.03, 2.0 + 1.0j)],
                    real_poles=[(-p, 0.05) for p in (5.0, 8.0, 13.0, 21.0, 34.0, 55.0)])
    r = balanced_truncation(G, 4)
    lam = 2 * np.pi * 0.5 * (-0.03 + 1j * np.sqrt(1 - 0.03**2))
    assert np.min(abs(np.linalg.eigvals(r.sys.A) - lam)) < 1e-3 * abs(lam)


def test_order_below_kept_modes_is_refused():
    A = sla.block_diag([[0.0]], [[1.0]], [[-1.0]])
    G = ct.ss(A, np.ones((3, 1)), np.ones((1, 3)), 0.0)
    with pytest.raises(UserError, match=r"order 1 is below the 2 modes") as err:
        balanced_truncation(G, 1)
    assert "\n" not in str(err.value)


def test_full_order_and_transfer_function_input():
    G = ct.tf([1.0, 2.0], [1.0, 3.0, 5.0, 4.0])
    r = balanced_truncation(G, 5)
    assert r.order == 3 and len(r.hsv) == 3 and r.error_bound == 0.0
    assert "unreduced" in r.notes[0]


@pytest.mark.parametrize("bad, message", [
    (dict(order=-1), "order must be >= 0"),
    (dict(order=2, method="hankel"), "method must be one of"),
    (dict(order=2, stability_margin=-1.0), "stability_margin must be"),
])
def test_bad_arguments(bad, message):
    with pytest.raises(UserError, match=message):
        balanced_truncation(_stable(5, 1, 1, seed=0), **bad)


def test_discrete_system_refused():
    with pytest.raises(UserError, match="continuous-time"):
        balanced_truncation(ct.tf([1.0], [1.0, -0.5], dt=0.1), 1)
