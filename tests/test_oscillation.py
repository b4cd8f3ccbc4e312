"""The oscillation of a signal (its slow trend removed) and its settling, on analytic signals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from interarea.core.metrics import oscillation, signal_stats


def test_trend_is_removed_and_the_swing_kept():
    t = np.arange(0.0, 40.0, 0.01)
    swing = 0.3 * np.exp(-0.3 * t) * np.sin(2 * math.pi * 0.5 * t)
    trend = 0.6 * np.exp(-t / 12.0)                # a field-flux decay: 12 s time constant
    osc = oscillation(t, swing + trend)
    inner = (t > 5) & (t < 35)                     # away from the filter's end effects
    assert np.max(np.abs(osc[inner] - swing[inner])) < 0.01 * 0.3


def test_settling_of_the_oscillation_is_the_envelope_time():
    """A decaying swing on top of a slow trend: the plain 2 % rule waits for the trend, the
    oscillation's settles where the envelope 0.3 e^(-sigma t) falls to 2 % of its peak."""
    sigma = 0.3
    t = np.arange(0.0, 40.0, 0.01)
    y = 0.3 * np.exp(-sigma * t) * np.sin(2 * math.pi * 0.5 * t) + 0.6 * np.exp(-t / 12.0)
    plain = signal_stats(t, y).settling_time
    osc = signal_stats(t, oscillation(t, y)).settling_time
    envelope = math.log(50.0) / sigma              # 13.0 s; the peak of the swing is near t = 0.5 s
    assert osc == pytest.approx(envelope, abs=1.5)  # within a period (2 s) of the envelope time
    assert plain > 30.0


def test_non_uniform_samples_are_refused():
    t = np.array([0.0, 0.1, 0.3] + list(np.arange(0.4, 5.0, 0.1)))
    with pytest.raises(ValueError):
        oscillation(t, np.sin(t))
