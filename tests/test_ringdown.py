"""Matrix-pencil mode estimation on signals whose modes are known by construction."""

from __future__ import annotations

import numpy as np
import pytest

from interarea.design.linear.matrix_pencil import estimate_modes, matrix_pencil


def damped(t, f, zeta, amp, phase=0.0):
    wn = 2 * np.pi * f / np.sqrt(1 - zeta**2)
    return amp * np.exp(-zeta * wn * t) * np.cos(2 * np.pi * f * t + phase)


TRUE = [(0.35, 0.08, 1.0), (0.52, 0.04, 0.6), (0.79, 0.06, 0.3)]


def signal(t, channels=((1.0, 0.0), (0.4, 1.0))):
    out = []
    for gain, phase in channels:
        out.append(sum(gain * damped(t, f, z, a, phase * k) for k, (f, z, a) in enumerate(TRUE)) + 0.2)
    return np.array(out)


def test_three_modes_recovered_from_two_channels():
    dt = 0.02
    t = np.arange(0, 20, dt)
    fit = estimate_modes(signal(t), dt, order=8)
    assert fit.reliable and fit.residual < 1e-8
    got = sorted((m.freq_hz, m.damping_ratio) for m in fit.modes)
    assert len(got) == 3
    for (f, z), (ft, zt, _) in zip(got, TRUE):
        assert f == pytest.approx(ft, rel=1e-6)
        assert z == pytest.approx(zt, rel=1e-5)
    assert fit.modes[0].freq_hz == pytest.approx(0.35, rel=1e-6)  # largest energy first


def test_noise_tolerance():
    rng = np.random.default_rng(0)
    dt = 0.02
    t = np.arange(0, 20, dt)
    y = signal(t) + 1e-3 * rng.normal(size=(2, t.size))
    fit = estimate_modes(y, dt, sv_tol=1e-2)
    dominant = fit.modes[0]
    assert dominant.freq_hz == pytest.approx(0.35, abs=2e-3)
    assert dominant.damping_ratio == pytest.approx(0.08, abs=5e-3)


def test_order_from_singular_values_and_bad_input():
    dt = 0.05
    t = np.arange(0, 15, dt)
    y = damped(t, 0.5, 0.05, 1.0)
    lam, res, residual = matrix_pencil(y, dt)
    assert len(lam) == 2 and residual < 1e-9  # one real cosine = one conjugate pair
    assert np.allclose(sorted(lam.imag), [-np.pi, np.pi], rtol=1e-8)
    with pytest.raises(ValueError, match="non-finite"):
        matrix_pencil(np.array([1.0, np.nan] * 10), dt)
    with pytest.raises(ValueError, match="at least 10 samples"):
        matrix_pencil(np.ones(5), dt)


def test_an_oscillation_behind_a_large_slow_drift_is_still_dominant():
    """A slow real exponential 30 times larger than a 0.5 Hz oscillation (the field-flux decay after a
    large fault): the oscillation carries under 1 % of all the energy but all of the band's, so it is
    reported, with the frequency and damping it was built with."""
    dt = 0.05
    t = np.arange(0, 28, dt)
    y = (30.0 * np.exp(-0.1 * t) + damped(t, 0.5, 0.12, 1.0))[None, :]
    fit = estimate_modes(y, dt, min_energy=0.05, sv_tol=1e-6)
    assert len(fit.modes) == 1
    m = fit.modes[0]
    assert m.freq_hz == pytest.approx(0.5, rel=1e-4) and m.damping_ratio == pytest.approx(0.12, abs=1e-4)
    assert m.energy == pytest.approx(1.0, abs=1e-6)
