"""Modal analysis and residues on systems whose answers are known independently."""

from __future__ import annotations

import numpy as np
import pytest

from interarea.core.lti import damping_ratio
from interarea.design.linear.modal import modal_analysis
from interarea.design.linear.residues import best_signal, normalized, residues


def two_mass(m1=2.0, m2=3.0, k=50.0, c=0.4):
    """x = [x1, x2, v1, v2]: m1 x1'' = -k (x1 - x2) - c x1', m2 x2'' = -k (x2 - x1) - c x2'."""
    a = np.array([[0, 0, 1, 0], [0, 0, 0, 1],
                  [-k / m1, k / m1, -c / m1, 0], [k / m2, -k / m2, 0, -c / m2]], dtype=float)
    return a


def test_eigenvalues_match_the_characteristic_polynomial():
    m1, m2, k, c = 2.0, 3.0, 50.0, 0.4
    a = two_mass(m1, m2, k, c)
    ma = modal_analysis(a, ["x1", "x2", "v1", "v2"])
    # det(s^2 M + s C + K) for M = diag(m1, m2), C = c I, K = k [[1,-1],[-1,1]], expanded by hand.
    poly = [m1 * m2, c * (m1 + m2), c * c + k * (m1 + m2), 2 * c * k, 0.0]
    expected = np.sort_complex(np.roots(poly))
    assert np.allclose(np.sort_complex(ma.eigenvalues), expected, atol=1e-9)
    osc = [m for m in ma.modes if m.freq_hz > 0]
    assert len(osc) == 1
    lam = osc[0].eigenvalue
    assert osc[0].freq_hz == pytest.approx(lam.imag / (2 * np.pi))
    assert osc[0].damping_ratio == pytest.approx(-lam.real / abs(lam))


def test_left_right_normalization_and_participation_sum():
    rng = np.random.default_rng(3)
    a = rng.normal(size=(8, 8)) - 3 * np.eye(8)
    ma = modal_analysis(a, [f"x{i}" for i in range(8)])
    # w_i^H v_j = delta_ij
    assert np.allclose(np.conj(ma.left).T @ ma.right, np.eye(8), atol=1e-9)
    # Unnormalized participations v_ki conj(w_ki) sum to 1 over the states of each mode.
    raw = ma.right * np.conj(ma.left)
    assert np.allclose(raw.sum(axis=0), 1.0, atol=1e-9)
    assert np.allclose(ma.participation.max(axis=0), 1.0)


def swing_network(tie=2.0):
    """Linearized swing equations of 6 machines: areas A (G1..G3) and B (G4..G6), weak tie G3-G4."""
    n = 6
    m = np.array([8.0, 7.0, 9.0, 8.0, 6.0, 7.0])
    k = np.zeros((n, n))
    for i, j, kij in [(0, 1, 40), (1, 2, 40), (0, 2, 30), (3, 4, 40), (4, 5, 40), (3, 5, 30),
                      (2, 3, tie)]:
        k[i, j] = k[j, i] = kij
    lap = np.diag(k.sum(axis=1)) - k
    a = np.zeros((2 * n, 2 * n))
    a[:n, n:] = np.eye(n)
    a[n:, :n] = -lap / m[:, None]
    a[n:, n:] = -0.05 * np.eye(n) / m[:, None]
    names = [f"G{i + 1}.delta" for i in range(n)] + [f"G{i + 1}.omega" for i in range(n)]
    speed = {f"G{i + 1}": n + i for i in range(n)}
    area = {f"G{i + 1}": ("A" if i < 3 else "B") for i in range(n)}
    return a, names, speed, area


def test_inter_area_mode_found_and_named():
    a, names, speed, area = swing_network()
    ma = modal_analysis(a, names, speed_states=speed, machine_area=area, band_hz=(0.01, 5.0))
    inter = ma.inter_area_modes()
    assert len(inter) == 1
    mode = inter[0]
    assert mode.description in ("A vs B", "B vs A")
    assert set(mode.groups[0]) | set(mode.groups[1]) == set(speed)
    # It is the slowest oscillatory mode, and the others are local.
    osc = sorted((m for m in ma.modes if m.freq_hz > 1e-6), key=lambda m: m.freq_hz)
    assert osc[0] is mode
    assert all(m.description.startswith("local") for m in osc[1:])


def test_inter_area_frequency_falls_with_a_weaker_tie():
    f = []
    for tie in (4.0, 1.0):
        a, names, speed, area = swing_network(tie)
        ma = modal_analysis(a, names, speed_states=speed, machine_area=area, band_hz=(0.01, 5.0))
        f.append(ma.inter_area_modes()[0].freq_hz)
    assert f[1] < f[0]
    # For a tie much weaker than the areas, each area moves as one rigid
    # body: omega^2 = K_tie (1/M_A + 1/M_B) with M_A, M_B the area inertias.
    k_tie = 1.0
    expected = np.sqrt(k_tie * (1 / 24.0 + 1 / 21.0)) / (2 * np.pi)
    assert f[1] == pytest.approx(expected, rel=0.03)


def transfer(a, b, c, s):
    """G(s) = c (sI - A)^-1 b by a direct linear solve."""
    return c @ np.linalg.solve(s * np.eye(a.shape[0]) - a, b)


def test_residues_equal_the_limit_of_s_minus_lambda_times_g():
    rng = np.random.default_rng(7)
    a, names, speed, area = swing_network()
    b = rng.normal(size=a.shape[0])
    c = rng.normal(size=a.shape[0])
    ma = modal_analysis(a, names)
    idx = [m.index for m in ma.modes if m.freq_hz > 1e-6]
    r = residues(a, b, c, idx)
    for lam_i, r_i in zip(ma.eigenvalues[idx], r):
        approx = [(eps) * transfer(a, b, c, lam_i + eps) for eps in (1e-4, 1e-6)]
        assert abs(approx[1] - r_i) < 1e-4 * abs(r_i)
        assert abs(approx[1] - r_i) < abs(approx[0] - r_i)  # converging as eps -> 0


def test_normalized_residues_and_best_signal():
    res = {"P1": np.array([2.0 + 0j, 0.1]), "P2": np.array([1.0, 0.4]), "P3": np.array([0.5j, 0.2])}
    norm = normalized(res)
    assert np.allclose(norm["P1"], [1.0, 0.25])
    assert np.allclose(norm["P2"], [0.5, 1.0])
    assert np.allclose(norm["P3"], [0.25, 0.5])
    assert best_signal(norm) == "P2"  # 1.5 > 1.25 > 0.75


def test_damping_ratio_conventions():
    assert damping_ratio(-1 + 0j) == 1.0
    assert damping_ratio(0j) == 1.0
    assert damping_ratio(complex(-0.1, 1.0)) == pytest.approx(0.1 / np.sqrt(1.01))
    assert damping_ratio(complex(0.1, 1.0)) < 0
