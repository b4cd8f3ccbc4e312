"""Eigen-analysis around the electromechanical band by shift-invert Arnoldi (design/linear/band_eigs.py).

Oracles: the dense ``scipy.linalg.eig`` of the 68-bus plant's state matrix and
the dense modal analysis (design/linear/modal.py) built on it; on a 2000-state
sparse system, eigenvalues known analytically (2 x 2 oscillator blocks); on
small cases, numpy's ``eig``.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg as sla
import scipy.sparse as sp

from interarea.core.errors import UserError
from interarea.design.linear.band_eigs import (
    band_eigs,
    band_modal_analysis,
    nearest_eigenpairs,
)

#: Agreement required with the oracle's eigenvalues (relative).
AGREE_TOL = 1e-8


@pytest.fixture(autouse=True)
def one_blas_thread():
    """Small dense LU and products: OpenBLAS threads only spin on a shared machine (core/blas.py)."""
    from interarea.core.blas import single_blas_thread

    with single_blas_thread():
        yield


def in_band(lam, band_hz, zeta_range):
    """The region, written again here from its definition: f in the band, damping ratio in the range."""
    lam = np.asarray(lam, complex)
    f = lam.imag / (2 * np.pi)
    zeta = -lam.real / np.abs(lam)
    return (f >= band_hz[0]) & (f <= band_hz[1]) & (zeta >= zeta_range[0]) & (zeta <= zeta_range[1])


def assert_same_eigenvalues(found, expected, tol=AGREE_TOL):
    found, expected = np.asarray(found), np.asarray(expected)
    assert len(found) == len(expected), f"{len(found)} found, {len(expected)} expected"
    for lam in expected:
        err = np.min(np.abs(found - lam)) / abs(lam)
        assert err <= tol, f"{lam}: nearest found differs by {err:.1e}"
    # and one-to-one: no expected eigenvalue was matched twice
    nearest = [int(np.argmin(np.abs(found - lam))) for lam in expected]
    assert len(set(nearest)) == len(expected)


@pytest.fixture(scope="module")
def plant700():
    from interarea.design.grid.case import load_case
    from interarea.design.grid.powerflow import FlowTargets, solve_operating_point
    from interarea.design.linear.plant import linear_plant

    op = solve_operating_point(load_case(), FlowTargets(tie_flow_mw=700.0))
    return op, linear_plant(op, ["line_50_51.P"])


@pytest.mark.parametrize("zeta_range", [(-0.2, 0.5), (-0.2, 0.95)], ids=["default", "whole-band"])
def test_band_agrees_with_dense_eig_on_the_68_bus_plant(plant700, zeta_range):
    _, lin = plant700
    a = lin.a
    band = (0.1, 2.0)
    dense = sla.eigvals(a)
    expected = dense[in_band(dense, band, zeta_range)]
    if zeta_range[1] == 0.95:
        # This range holds every eigenvalue of A with a frequency in 0.1-2 Hz.
        f = dense.imag / (2 * np.pi)
        assert np.sum((f >= 0.1) & (f <= 2.0)) == len(expected)
    res = band_eigs(a, band, zeta_range)
    assert res.ok and res.covered and res.failures == []
    assert_same_eigenvalues(res.eigenvalues, expected)
    assert np.all(res.residual_right <= res.residual_tol) and np.all(res.residual_left <= res.residual_tol)
    # w^H v = 1 and the pairs are eigenpairs of A (residuals computed here)
    v, w, lam = res.right, res.left, res.eigenvalues
    assert np.allclose(np.einsum("ij,ij->j", w.conj(), v), 1.0, atol=1e-10)
    r = np.linalg.norm(a @ v - v * lam, axis=0) / (np.abs(lam) * np.linalg.norm(v, axis=0))
    assert np.all(r <= AGREE_TOL)
    rl = np.linalg.norm(a.T @ w.conj() - w.conj() * lam, axis=0) / (np.abs(lam) * np.linalg.norm(w, axis=0))
    assert np.all(rl <= AGREE_TOL)


def test_band_modal_analysis_matches_the_dense_modal_analysis(plant700):
    from interarea.design.linear.plant import machine_areas, modes_of

    op, lin = plant700
    dense = modes_of(lin, op.case)
    band, _ = band_modal_analysis(lin.a, lin.state_names, speed_states=lin.speed_states(),
                                  machine_area=machine_areas(op.case),
                                  mechanical_states=lin.mechanical_states())
    inter_d, inter_b = dense.inter_area_modes(), band.inter_area_modes()
    assert len(inter_d) == len(inter_b) == 4
    for md, mb in zip(inter_d, inter_b):
        assert abs(md.eigenvalue - mb.eigenvalue) <= AGREE_TOL * abs(md.eigenvalue)
        assert md.description == mb.description
        assert set(md.groups[0]) == set(mb.groups[0]) and set(md.groups[1]) == set(mb.groups[1])
        assert md.mech_share == pytest.approx(mb.mech_share, rel=1e-8)
        assert md.dominant_states == mb.dominant_states
        # participation factors: the dense ones of the same mode
        assert np.allclose(band.participation[:, mb.index], dense.participation[:, md.index], atol=1e-8)


def oscillators(n_blocks, seed):
    """Sparse A with known eigenvalues: 2 x 2 blocks [[a, w], [-w, a]] (eigenvalues a +- jw), strictly
    block-upper-triangular couplings (non-normal, same eigenvalues), states randomly permuted."""
    rng = np.random.default_rng(seed)
    f = np.exp(rng.uniform(np.log(0.001), np.log(1000.0), n_blocks))
    zeta = rng.uniform(0.01, 0.99, n_blocks)
    w = 2 * np.pi * f
    a = -zeta / np.sqrt(1 - zeta**2) * w
    d = sp.block_diag([np.array([[ai, wi], [-wi, ai]]) for ai, wi in zip(a, w)], format="coo")
    n = 2 * n_blocks
    u = sp.random(n, n, density=3.0 / n, random_state=seed, format="coo")
    up = (u.col // 2) > (u.row // 2)
    u = sp.coo_matrix((3.0 * u.data[up], (u.row[up], u.col[up])), shape=(n, n))
    p = rng.permutation(n)
    mat = (d + u).tocsr()[p][:, p].tocsc()
    return mat, a + 1j * w


def test_a_2000_state_sparse_system_against_its_analytic_eigenvalues():
    a, lam = oscillators(1000, seed=5)
    band, zr = (0.1, 2.0), (-0.2, 0.5)
    expected = lam[in_band(lam, band, zr)]
    assert 50 <= len(expected) <= 200
    res = band_eigs(a, band, zr)
    assert res.ok
    assert_same_eigenvalues(res.eigenvalues, expected)
    # Biorthogonal: W^H V = I over every pair found (distinct eigenvalues).
    m = res.left.conj().T @ res.right
    assert np.abs(m - np.eye(len(expected))).max() < 1e-8
    lam_f = res.eigenvalues
    r = np.linalg.norm(a @ res.right - res.right * lam_f, axis=0) / np.abs(lam_f)
    assert np.all(r <= AGREE_TOL)


def test_a_repeated_eigenvalue_keeps_its_eigenspace():
    blk = np.array([[-0.2, 4.0], [-4.0, -0.2]])            # -0.2 +- 4j: 0.64 Hz, twice
    others = [np.array([[-0.5, w], [-w, -0.5]]) for w in (1.5, 6.0, 9.0, 30.0)] + [np.diag([-3.0, -7.0])]
    a = sla.block_diag(blk, blk, *others)
    rng = np.random.default_rng(2)
    t = np.eye(len(a)) + 0.3 * rng.standard_normal(a.shape)   # a similarity: not normal any more
    a = t @ a @ np.linalg.inv(t)
    res = band_eigs(a, (0.1, 2.0), (-0.2, 0.5))
    double = np.abs(res.eigenvalues - (-0.2 + 4j)) < 1e-8
    assert double.sum() == 2
    v, w = res.right[:, double], res.left[:, double]
    assert np.linalg.matrix_rank(v, tol=1e-8) == 2
    assert np.allclose(w.conj().T @ v, np.eye(2), atol=1e-10)
    others_found = res.eigenvalues[~double]
    expected = np.array([-0.5 + 1.5j, -0.5 + 6.0j, -0.5 + 9.0j])
    assert_same_eigenvalues(others_found, expected)


def test_an_uncovered_band_is_reported_not_passed_over():
    a, _ = oscillators(300, seed=1)
    res = band_eigs(a, k=4, max_shifts=2, strict=False)
    assert not res.covered and not res.ok
    assert any("not covered" in n for n in res.notes)
    with pytest.raises(UserError, match="not covered"):
        band_eigs(a, k=4, max_shifts=2)


def test_a_pair_above_the_residual_tolerance_is_reported_not_returned():
    a, lam = oscillators(100, seed=3)
    res = band_eigs(a, tol=1e-30, strict=False)
    assert len(res.eigenvalues) == 0 and res.right.shape == (a.shape[0], 0)
    expected = lam[in_band(lam, (0.1, 2.0), (-0.2, 0.5))]
    assert len(res.failures) == len(expected) > 0
    assert all("above 1e-30" in f for f in res.failures)
    with pytest.raises(UserError, match="did not converge"):
        band_eigs(a, tol=1e-30)


def test_nearest_eigenpairs_against_numpy():
    rng = np.random.default_rng(4)
    a = rng.standard_normal((40, 40))
    sigma = 0.3 + 1.0j
    lam, v, w, radius, fails = nearest_eigenpairs(a, sigma, 5)
    assert fails == []
    ref = np.linalg.eigvals(a)
    ref = ref[np.argsort(np.abs(ref - sigma))][:5]
    assert_same_eigenvalues(lam, ref)
    assert radius == pytest.approx(np.abs(ref - sigma).max(), rel=1e-10)
    assert np.allclose(w.conj().T @ v, np.eye(5), atol=1e-9)


@pytest.mark.parametrize("kwargs, message", [
    (dict(band_hz=(2.0, 0.1)), "band_hz"),
    (dict(zeta_range=(0.5, 0.2)), "zeta_range"),
    (dict(zeta_range=(-0.2, 1.0)), "zeta_range"),
])
def test_bad_arguments(kwargs, message):
    with pytest.raises(UserError, match=message):
        band_eigs(np.diag([-1.0, -2.0, -3.0, -4.0, -5.0]), **kwargs)


def test_non_finite_matrix_refused():
    a = np.diag([-1.0, -2.0, -3.0, -4.0, np.nan])
    with pytest.raises(UserError, match="non-finite"):
        band_eigs(a)
