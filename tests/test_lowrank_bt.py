"""Balanced truncation from low-rank Gramians (design/linear/lowrank_bt.py).

Oracles: the dense path, design/linear/reduction.py's balanced truncation
(SLICOT AB09MD through slycot), on the 68-bus plant channel the design reduces
first (CSC input to ``line_50_51.P``) and on a sparse synthetic swing network;
scipy's dense Lyapunov solver; frequency responses by direct evaluation.
"""

from __future__ import annotations

import control as ct
import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from interarea.core.errors import UserError
from interarea.design.linear.lowrank_bt import (
    BACKWARD_TOL,
    RESIDUAL_TOL,
    kept_part,
    lowrank_balanced_truncation,
    lyap_lowrank,
)
from interarea.design.linear.reduction import balanced_truncation

#: The Hankel singular values that matter (the first 20) agree with SLICOT's to this, relative to
#: the largest.
HSV_TOL = 1e-6
#: The reduced models (low-rank and dense) agree to this, relative to the full model's peak gain.
REDUCED_TOL = 1e-6


@pytest.fixture(autouse=True)
def one_blas_thread():
    from interarea.core.blas import single_blas_thread

    with single_blas_thread():
        yield


def response(sys, w):
    """c (jw I - A)^-1 b + d by direct solves (SISO)."""
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    eye = np.eye(a.shape[0])
    return np.array([(c @ np.linalg.solve(1j * x * eye - a, b) + d).item() for x in w])


def converged(g):
    return g.converged and (g.residual <= RESIDUAL_TOL or g.backward_error <= BACKWARD_TOL)


@pytest.fixture(scope="module")
def csc_channel():
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.design.linear.plant import device_plant, linear_plant

    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    lin = linear_plant(op, ["line_50_51.P"])
    return device_plant(lin, "csc", "line_50_51.P")


def test_the_68_bus_csc_channel_against_slicot(csc_channel):
    G = csc_channel
    dense = balanced_truncation(G, 10)
    low = lowrank_balanced_truncation(G, 10)
    # The common-speed mode near zero, kept exactly by both.
    assert dense.n_kept == low.n_kept == 1
    assert abs(low.kept_poles[0] - dense.kept_poles[0]) < 1e-10
    assert low.order == dense.order == 10 and low.sys.nstates == 10
    assert converged(low.controllability) and converged(low.observability)
    k = 20
    assert np.max(np.abs(low.hsv[:k] - dense.hsv[:k])) <= HSV_TOL * dense.hsv[0]
    assert low.error_bound == pytest.approx(dense.error_bound, rel=1e-5)
    # H-infinity error on a grid through the band, away from s = 0 where the kept mode's pieces cancel.
    w = np.concatenate([np.logspace(-2, 3, 500), 2 * np.pi * np.linspace(0.1, 2.0, 400)])
    g, gl, gd = response(G, w), response(low.sys, w), response(dense.sys, w)
    err_low, err_dense = np.max(np.abs(g - gl)), np.max(np.abs(g - gd))
    assert err_low <= dense.error_bound and err_low <= low.error_bound
    assert err_low == pytest.approx(err_dense, rel=1e-5)
    assert np.max(np.abs(gl - gd)) <= REDUCED_TOL * np.max(np.abs(g))


def test_lyap_lowrank_against_the_dense_solution():
    rng = np.random.default_rng(1)
    n = 60
    a = rng.standard_normal((n, n))
    a -= (np.max(np.linalg.eigvals(a).real) + 0.5) * np.eye(n)
    b = rng.standard_normal((n, 2))
    p = sla.solve_continuous_lyapunov(a, -b @ b.T)
    g = lyap_lowrank(a, b)
    assert converged(g)
    pz = g.z @ g.z.T
    assert np.linalg.norm(pz - p, 2) <= 1e-8 * np.linalg.norm(p, 2)
    # the reported residual is the residual (computed here on the n x n matrix)
    r = np.linalg.norm(a @ pz + pz @ a.T + b @ b.T, 2) / np.linalg.norm(b, 2) ** 2
    assert g.residual == pytest.approx(r, rel=1e-3, abs=1e-14)
    # a sparse A gives the same factor's product
    gs = lyap_lowrank(sp.csc_matrix(a), b)
    assert np.linalg.norm(gs.z @ gs.z.T - p, 2) <= 1e-8 * np.linalg.norm(p, 2)


def swing_network(n_mach, seed=0):
    """A sparse swing network: per machine angle, speed and a washout stabilizer; a ring with chords.
    Its Laplacian makes a common-angle zero mode (kept); input a torque, output a line's flow."""
    rng = np.random.default_rng(seed)
    i = np.arange(n_mach)
    chords = rng.integers(0, n_mach, (n_mach // 3, 2))
    chords = chords[chords[:, 0] != chords[:, 1]]
    ii, jj = np.r_[i, chords[:, 0]], np.r_[(i + 1) % n_mach, chords[:, 1]]
    k = rng.uniform(5, 20, len(ii))
    kk = sp.coo_matrix((k, (ii, jj)), shape=(n_mach, n_mach))
    kk = (kk + kk.T).tocsr()
    lap = sp.diags(np.asarray(kk.sum(axis=1)).ravel()) - kk
    m, d = rng.uniform(3, 10, n_mach), rng.uniform(0.2, 1.0, n_mach)
    t, kp = rng.uniform(1, 5, n_mach), rng.uniform(5, 15, n_mach)
    z, eye = sp.csr_matrix((n_mach, n_mach)), sp.identity(n_mach)
    a = sp.bmat([[z, eye, z], [-sp.diags(1 / m) @ lap, -sp.diags(d / m), -sp.diags(1 / m)],
                 [z, sp.diags(kp / t), -sp.diags(1 / t)]], format="csc")
    b = np.zeros((3 * n_mach, 1))
    b[n_mach + 1, 0] = 1.0
    c = np.zeros((1, 3 * n_mach))
    c[0, ii[0]], c[0, jj[0]] = k[0], -k[0]
    return a, b, c


def test_a_sparse_swing_network_against_slicot():
    a, b, c = swing_network(150)                       # 450 states
    low = lowrank_balanced_truncation((a, b, c, np.zeros((1, 1))), 12)
    G = ct.ss(a.toarray(), b, c, 0.0)
    dense = balanced_truncation(G, 12)
    assert low.n_kept == dense.n_kept == 1
    assert converged(low.controllability) and converged(low.observability)
    assert np.max(np.abs(low.hsv[:20] - dense.hsv[:20])) <= HSV_TOL * dense.hsv[0]
    w = np.logspace(-1.5, 2, 300)
    g, gl = response(G, w), response(low.sys, w)
    assert np.max(np.abs(g - gl)) <= dense.error_bound
    assert np.max(np.abs(gl - response(dense.sys, w))) <= REDUCED_TOL * np.max(np.abs(g))


def stable_plus(unstable_blocks, seed=3):
    rng = np.random.default_rng(seed)
    n = 30
    a = rng.standard_normal((n, n))
    a -= (np.max(np.linalg.eigvals(a).real) + 0.4) * np.eye(n)
    full = sla.block_diag(a, *unstable_blocks)
    m = full.shape[0]
    t = np.eye(m) + 0.1 * rng.standard_normal((m, m))       # couple the parts (same eigenvalues)
    full = t @ full @ np.linalg.inv(t)
    return ct.ss(full, rng.standard_normal((m, 1)), rng.standard_normal((1, m)), 0.0)


def test_unstable_and_zero_modes_are_kept_like_the_dense_path():
    # an unstable swing 0.05 +- 3j (0.48 Hz) and a zero mode
    G = stable_plus([np.array([[0.05, 3.0], [-3.0, 0.05]]), np.zeros((1, 1))])
    dense = balanced_truncation(G, 9)
    low = lowrank_balanced_truncation(G, 9)
    assert dense.n_kept == low.n_kept == 3
    for p in (0.05 + 3j, 0.05 - 3j, 0.0):
        assert np.min(np.abs(low.kept_poles - p)) < 1e-9
        assert np.min(np.abs(np.linalg.eigvals(low.sys.A) - p)) < 1e-8
    assert np.max(np.abs(low.hsv[:10] - dense.hsv[:10])) <= HSV_TOL * dense.hsv[0]
    w = np.logspace(-1, 3, 400)
    assert np.max(np.abs(response(low.sys, w) - response(dense.sys, w))) <= 1e-6 * np.max(np.abs(response(G, w)))


def test_a_search_near_zero_only_misses_an_unstable_swing_and_says_so():
    G = stable_plus([np.array([[0.05, 3.0], [-3.0, 0.05]]), np.zeros((1, 1))])
    kp = kept_part(np.asarray(G.A), certify=False)
    assert len(kp.eigenvalues) == 1            # the zero mode only
    with pytest.raises(UserError, match="did not converge"):
        lowrank_balanced_truncation(G, 9, certify=False)


def test_a_gramian_that_does_not_converge_is_reported():
    a, b, c = swing_network(60)
    with pytest.raises(UserError, match="did not converge"):
        lowrank_balanced_truncation((a, b, c, np.zeros((1, 1))), 8, max_solves=3)
    red = lowrank_balanced_truncation((a, b, c, np.zeros((1, 1))), 8, max_solves=3, strict=False)
    assert not red.controllability.converged
    assert any("not converged" in n for n in red.notes)


def test_order_below_the_kept_modes_is_refused():
    G = stable_plus([np.array([[0.05, 3.0], [-3.0, 0.05]]), np.zeros((1, 1))])
    with pytest.raises(UserError, match="order 2 is below the 3 modes"):
        lowrank_balanced_truncation(G, 2)


def test_bad_input_refused():
    with pytest.raises(UserError, match="sizes do not match"):
        lowrank_balanced_truncation((np.eye(5), np.ones((4, 1)), np.ones((1, 5)), 0.0), 2)
    with pytest.raises(UserError, match="continuous-time"):
        lowrank_balanced_truncation(ct.tf([1.0], [1.0, -0.5], dt=0.1), 1)
