"""Numbers read off a recorded signal: range, final value, 2 % settling time."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SignalStats:
    """Summary of one sampled signal.

    Attributes
    ----------
    n : int
    t_start, t_end : float
        s.
    minimum, maximum, final : float
        ``final`` is the mean over the last ``tail_s`` seconds.
    settling_time : float or None
        Time (s, on the recording's clock) after which the signal stays within
        ``band`` of its final value for good; None when it never does before
        the end (still oscillating), 0-ish for a flat signal.
    band : float
        Half-width of the settling band: 2 % of the largest deviation from
        the final value.
    """

    n: int
    t_start: float
    t_end: float
    minimum: float
    maximum: float
    final: float
    settling_time: float | None
    band: float


def signal_stats(t, y, fraction: float = 0.02, tail_s: float = 1.0) -> SignalStats:
    """Range, final value and settling time of a signal.

    The band is ``fraction`` (2 %) of the peak deviation ``max |y - y_final|``
    -- the usual definition for a disturbance response, whose initial and
    final values are close, so a band relative to the final value itself
    would say nothing about the oscillation. The signal is "settled" from
    the first sample after its last excursion outside the band; if the last
    sample is outside, it has not settled within the record.

    Parameters
    ----------
    t, y : array_like
        Times (s) and values; non-finite values are ignored.
    fraction : float
    tail_s : float
        Window at the end over which the final value is averaged.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(y)
    t, y = t[ok], y[ok]
    if y.size == 0:
        return SignalStats(0, np.nan, np.nan, np.nan, np.nan, np.nan, None, np.nan)
    tail = t >= t[-1] - tail_s
    final = float(np.mean(y[tail]))
    dev = np.abs(y - final)
    peak = float(dev.max())
    band = fraction * peak
    if peak == 0.0:
        settle = float(t[0])
    else:
        outside = np.nonzero(dev > band)[0]
        last = int(outside[-1])
        settle = None if last == y.size - 1 else float(t[last + 1])
    return SignalStats(int(y.size), float(t[0]), float(t[-1]), float(y.min()), float(y.max()), final, settle, band)
